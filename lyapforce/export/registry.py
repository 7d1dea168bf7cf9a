"""The one table of exporters: format name -> what it writes, and the documents of this layer.

Each exporter turns a :class:`lyapforce.export.controller.ControllerExport` into the files of
one format (``{file name: text}``); ``lyapforce export --format NAME`` looks the name up here and
nowhere else. :data:`DOCUMENTS` lists this layer's other machine-readable documents
(``report.json``, written by ``tune --report`` and ``report``; each command's ``--json``
output, :mod:`lyapforce.export.command_schemas`), each with its schema.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from lyapforce.errors import SpecError
from lyapforce.export import c_header, command_schemas, parameters, python_module, vendors
from lyapforce.export.controller import ControllerExport

__all__ = ["Exporter", "EXPORTERS", "Document", "DOCUMENTS", "exporter", "export_files"]


@dataclass(frozen=True)
class Exporter:
    """One export format.

    Attributes
    ----------
    name : str
        The ``--format`` value.
    description : str
        What it writes, for ``--help`` and errors.
    files : callable
        ``ControllerExport -> {file name: text}``; raises :class:`SpecError` when refused.
    digital : bool
        The format is the digital controller itself (needs a sample period T > 0).
    refused : str or None
        Why this target is refused (no honest mapping exists); None for a real exporter.
    dimensions : tuple of int
        The operational dimensions m it writes (a 6-DOF problem's controller has m = 6).
    """

    name: str
    description: str
    files: Callable[[ControllerExport], dict[str, str]]
    digital: bool = False
    refused: str | None = None
    dimensions: tuple[int, ...] = (3, 6)

    def write(self, ctrl: ControllerExport, folder: str | Path) -> list[Path]:
        """Write this format's files into ``folder`` as one atomic unit.

        Parameters
        ----------
        ctrl : ControllerExport
        folder : str or Path

        Returns
        -------
        list of Path
        """
        from lyapforce.runtime.io import atomic_write_many

        return atomic_write_many({Path(folder) / name: text for name, text in self.files(ctrl).items()})


@dataclass(frozen=True)
class Document:
    """A machine-readable document of the export layer that is not a controller export.

    Attributes
    ----------
    name : str
        The document as a user meets it (a file name, or the command that prints it).
    module : str
        The module that builds its schema.
    schema : Path
        The shipped JSON Schema.
    description : str
        What the document is.
    """

    name: str
    module: str
    schema: Path
    description: str


def _one(name: str, fn: Callable[[ControllerExport], str]) -> Callable[[ControllerExport], dict[str, str]]:
    return lambda ctrl: {name: fn(ctrl)}


#: The exporters, by ``--format`` name, in ``--help`` order.
EXPORTERS: dict[str, Exporter] = {e.name: e for e in (
    Exporter("c", "header-only C99 controller (lyapforce_controller.h)",
             _one(c_header.FILE_NAME, c_header.c_header), digital=True),
    Exporter("python", "dependency-free Python controller (lyapforce_controller.py)",
             _one(python_module.FILE_NAME, python_module.python_module), digital=True),
    Exporter("json", "parameter set with units, scope, version and hash (lyapforce_parameters.json)",
             _one("lyapforce_parameters.json", parameters.json_text)),
    Exporter("yaml", "the same parameter set as YAML (lyapforce_parameters.yaml)",
             _one("lyapforce_parameters.yaml", parameters.yaml_text)),
    Exporter("franka", "Franka Cartesian impedance example's compliance parameters (exact k_P only)",
             _one("franka_cartesian_impedance.yaml", vendors.franka_impedance), dimensions=(3,)),
    Exporter("ros2-admittance", "ros2_controllers admittance_controller parameters (approximate)",
             _one("ros2_admittance_controller.yaml", vendors.ros2_admittance), dimensions=(3,)),
    Exporter("fzi-compliance", "FZI cartesian_controllers compliance stiffness (approximate)",
             _one("fzi_cartesian_compliance.yaml", vendors.fzi_compliance), dimensions=(3,)),
    Exporter("ur-force-mode", "refused: UR force_mode exposes no gain of the law",
             _one("ur_force_mode.txt", vendors.ur_force_mode), refused=vendors.UR_FORCE_MODE_REASON),
)}

#: The other documents of this layer.
DOCUMENTS: dict[str, Document] = {
    "report.json": Document("report.json", "lyapforce.export.report_json",
                            Path(__file__).resolve().parents[1] / "data" / "report.schema.json",
                            "the main job's machine-readable result (tune --report, report)"),
    "parameters": Document("lyapforce_parameters.json/.yaml", "lyapforce.export.parameters",
                           parameters.SCHEMA_PATH, "an exported controller's parameter set"),
    **{f"{name} --json": Document(f"lyapforce {name} --json", "lyapforce.export.command_schemas",
                                  command_schemas.schema_path(name), what)
       for name, (_, what) in command_schemas.COMMANDS.items()},
}


def exporter(name: str) -> Exporter:
    """The exporter of ``--format name``.

    Parameters
    ----------
    name : str
        A key of :data:`EXPORTERS`.

    Returns
    -------
    Exporter

    Raises
    ------
    SpecError
        For an unknown name, listing the known ones.
    """
    try:
        return EXPORTERS[name]
    except KeyError:
        raise SpecError("--format", f"unknown format {name!r}; choose one of {', '.join(EXPORTERS)}.") from None


def export_files(name: str, ctrl: ControllerExport) -> dict[str, str]:
    """The files of format ``name`` for ``ctrl`` (``{file name: text}``), without writing them.

    Parameters
    ----------
    name : str
        A key of :data:`EXPORTERS`.
    ctrl : ControllerExport

    Returns
    -------
    dict of str to str
    """
    return exporter(name).files(ctrl)

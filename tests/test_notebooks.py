"""Every committed notebook executes top to bottom (nbclient), outputs cleared in the repository.

Generic: picks up every ``notebooks/*.ipynb``. Makes sure a Jupyter kernel spec exists for
this interpreter first (a fresh virtual environment created by ``.ci/run`` has none until
``python -m ipykernel install --sys-prefix`` runs).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))

pytestmark = pytest.mark.notebook


@pytest.fixture(scope="module")
def kernel_name() -> str:
    """A kernel spec running this interpreter, installed into sys.prefix when missing."""
    from jupyter_client.kernelspec import KernelSpecManager

    # jupyter_client replaces a bare "python"/"python3" argv[0] by sys.executable at launch
    bare = {"python", f"python{sys.version_info[0]}", "python{}.{}".format(*sys.version_info[:2])}
    ksm = KernelSpecManager()
    for name in ksm.find_kernel_specs():
        spec = ksm.get_kernel_spec(name)
        exe = spec.argv[0] if spec.argv else ""
        if spec.language == "python" and (exe in bare or Path(exe).resolve() == Path(sys.executable).resolve()):
            return name
    name = "lyapforce-python"
    subprocess.run(
        [sys.executable, "-m", "ipykernel", "install", "--sys-prefix", "--name", name],
        check=True, capture_output=True,
    )
    return name


def test_there_are_notebooks():
    assert NOTEBOOKS, f"no notebooks in {NOTEBOOK_DIR}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_committed_clean(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.outputs, f"{path.name}: commit notebooks with outputs cleared"
            assert cell.execution_count is None


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, kernel_name, tmp_path):
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name=kernel_name, resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors

"""Matplotlib figures from lyapforce results (Agg backend; no computation here).

Every function returns a :class:`matplotlib.figure.Figure` and, when given ``path``,
also saves it (PNG or SVG, chosen by the file suffix). Figures are built with the
object-oriented API (no ``pyplot`` state), so they are safe in worker processes and
in tests.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

from matplotlib.figure import Figure  # noqa: E402

from .errors import SpecError  # noqa: E402

__all__ = ["save_figure"]

#: File suffixes :func:`save_figure` accepts.
FIGURE_SUFFIXES = (".png", ".svg")


def save_figure(fig: Figure, path: str | Path, *, dpi: int = 120) -> Path:
    """Save ``fig`` as PNG or SVG, chosen by the suffix of ``path``.

    Parameters
    ----------
    fig : Figure
        The figure.
    path : str or Path
        Target file; its suffix must be ``.png`` or ``.svg``.
    dpi : int
        Resolution of PNG output.

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    SpecError
        If the suffix is neither ``.png`` nor ``.svg``.
    """
    p = Path(path)
    if p.suffix.lower() not in FIGURE_SUFFIXES:
        raise SpecError("plot", f"cannot write {str(p)!r}: use a .png or .svg file name.")
    kwargs: dict[str, Any] = {"format": p.suffix.lower().lstrip(".")}
    if kwargs["format"] == "png":
        kwargs["dpi"] = dpi
    fig.savefig(p, **kwargs)
    return p

"""Notebooks are committed with outputs cleared, and each .ipynb matches its jupytext .py source."""

from __future__ import annotations

from pathlib import Path

import jupytext
import nbformat
import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 4


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_outputs_cleared(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{path.name}: a code cell has outputs"
            assert cell.execution_count is None, f"{path.name}: a code cell has an execution count"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_ipynb_matches_its_py_source(path):
    source = path.with_suffix(".py")
    assert source.is_file(), f"{path.name} has no jupytext source {source.name}"
    from_py = jupytext.read(source)
    committed = nbformat.read(path, as_version=4)
    cells_py = [(c.cell_type, c.source.strip()) for c in from_py.cells]
    cells_nb = [(c.cell_type, c.source.strip()) for c in committed.cells]
    assert cells_py == cells_nb, f"{path.name} is out of date: run jupytext --to ipynb {source.name}"


#: Wordings that call a linearised, frozen-parameter decay rate a certificate for the robot.
OVERCLAIMS = ("certified decay rate", "certifies a decay rate", "polytopic certificate: certified")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_decay_rates_name_their_scope(path):
    """A printed SDP decay rate α says it is the linearised loop's with frozen isotropic B = βI
    and k, not a rate for the robot; no cell calls it a certified rate."""
    nb = jupytext.read(path.with_suffix(".py"))
    for cell in nb.cells:
        text = cell.source
        for claim in OVERCLAIMS:
            assert claim not in text, f"{path.name}: {claim!r}"
        if cell.cell_type == "code" and ".alpha" in text and "print(" in text:
            assert "not a rate for the robot" in text and "frozen isotropic B = βI" in text, (
                f"{path.name}: a cell prints a decay rate without its scope"
            )

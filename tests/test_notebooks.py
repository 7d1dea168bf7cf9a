"""Every committed notebook executes top to bottom (nbclient) and shows the figures it draws.

Generic: picks up every ``notebooks/*.ipynb``. A code cell that draws a figure says so with
one ``# figure: <what it shows>`` comment line per figure (:data:`FIGURE_MARKER`); after
execution each such cell must hold exactly that many image outputs (PNG or SVG), and no
unmarked cell may hold one. A figure that comes out as the text ``<Figure size ...>`` (a bare
matplotlib ``Figure`` with no display formatter) therefore fails, and so does one shown twice.

Makes sure a Jupyter kernel spec exists for this interpreter first (a fresh virtual
environment created by ``.ci/run`` has none until ``python -m ipykernel install --sys-prefix``
runs).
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

#: Start of the comment line that announces one figure in a code cell.
FIGURE_MARKER = "# figure:"
#: Output MIME types that are a rendered figure.
IMAGE_MIMES = ("image/png", "image/svg+xml")


def figures_announced(source: str) -> int:
    """Number of ``# figure:`` comment lines in a code cell's source."""
    return sum(line.strip().startswith(FIGURE_MARKER) for line in source.splitlines())


def images_shown(outputs: list) -> int:
    """Number of outputs of a code cell that carry a PNG or SVG image."""
    return sum(any(m in o.get("data", {}) for m in IMAGE_MIMES) for o in outputs)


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
    code = [c for c in nb.cells if c.cell_type == "code"]
    shown = [(i, figures_announced(c.source), images_shown(c.get("outputs", []))) for i, c in enumerate(code)]
    wrong = [(i, want, got) for i, want, got in shown if want != got]
    assert not wrong, (
        f"{path.name}: code cells (index, figures announced, images shown) differ: {wrong}; "
        "a bare matplotlib Figure needs a display formatter (%matplotlib inline) and must end its cell"
    )
    announced = sum(want for _, want, _ in shown)
    source_markers = figures_announced(path.with_suffix(".py").read_text(encoding="utf-8"))
    assert announced == source_markers, f"{path.name}: {announced} figure markers, its .py source has {source_markers}"


def test_figure_counting_sees_a_bare_figure_as_text():
    """The counters above: a marked cell whose figure printed as text shows no image."""
    text_only = [{"output_type": "execute_result", "data": {"text/plain": "<Figure size 800x900 with 5 Axes>"}}]
    image = [{"output_type": "display_data", "data": {"image/png": "iVBOR", "text/plain": "<Figure>"}}]
    assert figures_announced("x = 1\n# figure: a plot\nplot(x)\n# figures are drawn below\n") == 1
    assert images_shown(text_only) == 0
    assert images_shown(image + text_only) == 1

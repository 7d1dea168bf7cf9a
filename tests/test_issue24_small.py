"""The small items of issue 24, each as a person sees it."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from lyapforce.cli import app

ROOT = Path(__file__).resolve().parents[1]
POINT = str(ROOT / "examples" / "point_mass.toml")


def test_simulate_takes_the_surface_stiffness():
    r = CliRunner().invoke(app, ["simulate", POINT, "--stiffness", "30000", "--duration", "0.2", "-q"])
    assert r.exit_code == 0, r.output
    assert r.output.splitlines()[0].startswith("contact scenario, paper controller, robot point, "
                                               "k = 30000 N/m, T = 0.001 s")
    # the run's digital loop in one sentence, beside the run
    assert r.output.splitlines()[1].startswith("digital loop: ZOH at T = 1 ms (1000 Hz), no force filter")


def test_simulate_refuses_a_stiffness_outside_the_certified_range():
    r = CliRunner().invoke(app, ["simulate", POINT, "--stiffness", "1e6", "-q"])
    assert r.exit_code == 2
    assert "Traceback" not in r.output
    assert ("--stiffness: 1e+06 N/m lies outside the problem's stiffness range [10000, 40000] N/m"
            in r.output)


def test_simulation_figure_title_is_not_clipped():
    """simulate --plot's default title is wrapped inside the figure: its drawn extent lies
    within the canvas (it was clipped at both ends)."""
    from lyapforce.presentation.plots import plot_simulation
    from lyapforce.simulation.simulate import simulate, simulation_problem
    from lyapforce.spec import Gains, load_problem

    prob = simulation_problem(load_problem(POINT))[0]
    res = simulate(prob, Gains(4000.0, 375.44, 0.0, 16.2995), duration=0.05,
                   compute_lyapunov=False, engine="python")
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = plot_simulation(res)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    box = fig._suptitle.get_window_extent(canvas.get_renderer())
    assert box.x0 >= 0 and box.x1 <= fig.bbox.width
    assert "k_I=16.2995" in fig._suptitle.get_text().replace("\n", " ")


def test_report_summary_prints_numbers_in_one_style():
    """The envelope's line in a report uses the report's number style (3.58 × 10⁷), never
    the command line's (3.58e+07) beside it."""
    from lyapforce.runtime.numfmt import fmt

    assert "e+" not in fmt(3.581e7, 3) and fmt(3.581e7, 3, plain=True) == "3.58e+07"
    from lyapforce.gains.envelope import Envelope

    src = Envelope.summary.__doc__ or ""
    assert "plain" in src


def test_docs_say_how_to_run_a_notebook_by_hand():
    page = (ROOT / "docs" / "notebooks.rst").read_text(encoding="utf-8")
    assert "jupyter execute notebooks/01_derivation.ipynb" in page
    assert (ROOT / "notebooks" / "01_derivation.ipynb").exists()
    assert "nbconvert`` is\nnot installed" in page or "nbconvert`` is not installed" in page


def test_docs_cli_lists_the_exit_codes():
    page = (ROOT / "docs" / "cli.rst").read_text(encoding="utf-8")
    for code, meaning in (("0", "met / certified"), ("1", "not met or not certified"),
                          ("2", "bad input"), ("3", "incomplete"), ("130", "interrupted"),
                          ("143", "terminated")):
        assert f"{code:<6}  {meaning}" in page, code

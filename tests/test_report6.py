"""The main job and its report on a 6-DOF problem (issue 21): ``lyapforce tune PROBLEM --report DIR``
on the whole 6-joint arm, x = (p, L·φ).

One quick job on the example (``examples/ur5_6dof.toml``) is shared by the tests: its terminal
output, report.json against the shipped schema and against the run it reports, the HTML and the
PDF say "6-DOF: position and orientation, coordinates …" and show the orientation of the run.
"""

from __future__ import annotations

import html as html_lib
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lyapforce.cli import app

runner = CliRunner()
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ur5_6dof.toml"
SIX = "6-DOF: position and orientation, coordinates x = (p, L·φ)"


def _number(text: str) -> float:
    """A report's number (``4.177 × 10⁻⁵``, ``−0.5``) as a float."""
    sup = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-")
    text = text.replace("−", "-").strip()
    if "×" in text:
        mant, exp = text.split("×")
        return float(mant) * 10.0 ** int(exp.strip()[2:].translate(sup))
    return float(text)


@pytest.fixture(scope="module")
def six_report(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    """``tune examples/ur5_6dof.toml --report DIR -q``, the job in quick mode: (result, DIR, job)."""
    import lyapforce.cli.tune as tune_cli

    out = tmp_path_factory.mktemp("six") / "rep"
    real, jobs = tune_cli.write_tune_report, []

    def quick(run, out_dir, **kw):  # noqa: ANN001, ANN202 - the job in quick mode (fast)
        files, job = real(run, out_dir, **{**kw, "quick": True})
        jobs.append(job)
        return files, job

    mp = pytest.MonkeyPatch()
    mp.setattr(tune_cli, "write_tune_report", quick)
    try:
        res = runner.invoke(app, ["tune", str(EXAMPLE), "--report", str(out), "-q"])
    finally:
        mp.undo()
    assert res.exit_code in (0, 1), res.output  # 1: an answer of the first block fails (not met)
    (job,) = jobs
    return res, out, job


@pytest.mark.slow  # one quick main job on the 6-joint arm (about 40 s on two cores)
def test_first_block_names_the_model_and_its_rotational_stiffness(six_report) -> None:  # noqa: ANN001
    res, _, job = six_report
    kp = job.design.gains.kp
    lines = res.stdout.splitlines()
    head = lines[: lines.index(next(s for s in lines if s.startswith("  what each answer covers")) ) + 1]
    assert len(head) <= 8
    model = next(s for s in head if s.startswith("  model: "))
    assert SIX in model
    assert "L = 0.1 m" in model and "R₀ = rotation vector (3.14159, 0, 0) rad" in model
    m = re.search(r"k_P·L² = ([0-9.e+]+) N·m/rad", model)
    assert m is not None and float(m.group(1)) == pytest.approx(kp * 0.1 ** 2, rel=1e-5)
    # the example's guaranteed region is empty (its integral state alone is above the largest
    # level set in the 1 cm ball): the headline and the first line say no start is guaranteed
    roa = job.beyond.attraction
    assert roa is not None and roa.empty
    assert "no initial condition is guaranteed" in head[0]
    assert "no start is guaranteed" in next(s for s in head if "stable in contact" in s)


@pytest.mark.slow
def test_report_json_is_six_dimensional_and_matches_its_schema(six_report) -> None:  # noqa: ANN001
    import jsonschema

    from lyapforce.export.report_json import SCHEMA_PATH

    _, out, job = six_report
    doc = json.loads((out / "report.json").read_text(encoding="utf-8"))
    schema = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    jsonschema.validate(doc, schema, cls=jsonschema.Draft202012Validator)
    assert doc["dof"] == 6
    six = doc["six_dof"]
    assert SIX in six["text"]
    assert six["length_scale"] == 0.1
    assert six["rotational_stiffness"] == pytest.approx(doc["gains"]["kp"] * 0.01, rel=1e-12)
    # the whole arm in contact under law (16) and under full compensation (9)+(11), and from free space
    assert [(s["scenario"], s["controller"]) for s in doc["simulations"]] == [
        ("contact", "paper"), ("contact", "full"), ("unplanned", "paper")]
    assert doc["simulations"][1]["six_dof"]["desired_mass"] > 0
    sim = doc["simulations"][0]
    s6 = sim["six_dof"]
    assert len(s6["x_final"]) == len(s6["x_inf"]) == 6
    # the reported distance to the 6-D equilibrium is ‖x_final − x∞‖ in x = (p, L·φ), and the
    # orientation error ‖φ_final − φ_d‖: recomputed here from the run's own vectors
    d = float(np.linalg.norm(np.subtract(s6["x_final"], s6["x_inf"])))
    assert sim["metrics"]["distance_to_equilibrium"] == pytest.approx(d, rel=1e-12)
    assert s6["orientation_error"] == pytest.approx(
        float(np.linalg.norm(np.subtract(s6["phi_final"], s6["phi_d"]))), rel=1e-12)
    # x∞'s last three coordinates are L·φ_d (12) in 6-D; f∞ = f_dn n with no moment
    assert s6["x_inf"][3:] == pytest.approx([0.1 * v for v in s6["phi_d"]], abs=1e-15)
    assert s6["f_inf"][3:] == [0.0, 0.0, 0.0]
    # the campaign runs the whole arm too (lyapforce.simulation.campaign6), its runs and the
    # peak force the first block quotes
    camp = doc["campaign"]
    assert camp["summary"]["runs"] == len(job.campaign.runs) == 4  # quick mode
    assert SIX in camp["summary"]["coordinates"]
    assert camp["peak_force"] == max(r.metrics.peak_force for r in job.campaign.runs if r.metrics is not None)
    assert any("its campaign samples stiffness, plane tilt and the start" in n for n in doc["notes"])
    unplanned = doc["simulations"][2]["six_dof"]
    assert unplanned["scenario"] == "unplanned"
    assert job.runs[0].six_dof


@pytest.mark.slow
def test_html_says_what_it_covers_in_six_dof(six_report) -> None:  # noqa: ANN001
    _, out, job = six_report
    page = html_lib.unescape((out / "report.html").read_text(encoding="utf-8"))
    covers = page[page.index('id="covers"'):page.index('id="problem"')]
    assert SIX in covers  # in the verdict of "What this covers"
    assert 'id="six-dof-model"' in page
    assert "Orientation (6-DOF: position and orientation)" in page
    assert "sum in (28) runs over i = 1…6" in page
    assert "these linearised results are those of the 3-coordinate loop" in page  # Beyond the paper
    assert "At m = 6 each (ẋ, e) block below is ⊗ I₆ (12×12)" in page
    cert = page[page.index('<section id="certificate">'):page.index('<section id="simulations">')]
    assert "<code>Q₃₈ ⊗ I₆</code>" in cert and "bound of −dV/dt (38), (ẋ, e) block ⊗ I₆ at λ_M and Φ (12×12)" in cert
    assert "⊗ I₃ at" not in cert and "(6×6)" not in cert
    sims = page[page.index('<section id="simulations">'):page.index('<section id="region">')]
    assert "The whole 6-joint arm" in sims
    assert "IK branch of every run and of the campaign" in sims
    assert "the whole 6-joint arm, scenario 'contact'" in sims  # what the campaign sampled
    assert "<td>final orientation error ‖φ − φ_d‖</td>" in sims[sims.index("worst over the campaign"):]
    assert "final orientation error ‖φ − φ_d‖" in sims
    assert "orientation error ‖φ − φ_d‖ (φ the rotation vector of R R₀ᵀ)" in sims  # the caption
    row = re.search(r"final orientation error ‖φ − φ_d‖ \(rad\)</td>(.*?)</tr>", sims)
    assert row is not None
    cells = re.findall(r'<td class="num">([^<]+)</td>', row.group(1))
    assert len(cells) == len(job.runs) == 3  # one column per run
    for cell, r in zip(cells, job.runs, strict=True):
        assert _number(cell) == pytest.approx(r.summary.orientation_error, rel=1e-3)


@pytest.mark.slow
def test_pdf_says_six_dof(six_report) -> None:  # noqa: ANN001
    from pypdf import PdfReader

    _, out, _ = six_report
    text = " ".join(p.extract_text() for p in PdfReader(out / "report.pdf").pages)
    text = re.sub(r"\s+", " ", text)
    assert "6-DOF: position and orientation" in text
    assert "whole 6-joint arm" in text
    assert "the same eigenvalues, each twice as often" in text  # the certificate's blocks at m = 6


@pytest.mark.slow
def test_the_run_figure_draws_the_orientation_error(six_report) -> None:  # noqa: ANN001
    from lyapforce.report.figures import runs_figure

    _, _, job = six_report
    runs = [r for r in job.runs if r.scenario == "contact"]
    assert [r.controller for r in runs] == ["paper", "full"]
    fig = runs_figure(runs)  # the report's contact figure: both laws overlaid
    ax = fig.axes[3]
    assert ax.get_ylabel() == "orientation\nerror (mrad)"
    lines = ax.get_lines()
    assert len(lines) == 2
    for line, r in zip(lines, runs, strict=True):
        np.testing.assert_allclose(line.get_ydata(), 1e3 * r.trace.orientation_error, rtol=0, atol=0)
    run = runs[0]
    # and it is the orientation of the run: ‖φ − φ_d‖ from x = (p, L·φ) at the trace's first sample
    assert run.trace.orientation_error[0] == pytest.approx(
        math.hypot(0.03, -0.02, 0.02), rel=1e-9)  # the run starts at φ_d + the default offset
    # the next panel is V(t) of the whole arm (m = 6), the traces' own values, non-increasing
    # under the paper's law in continuous time with the certificate's ρ
    ax_v = fig.axes[4]
    assert ax_v.get_ylabel() == "V (J)" and "m = 6" in ax_v.get_title()
    paper = runs[0]
    assert paper.trace.lyapunov is not None and paper.trace.rho == job.design.rho
    v_line = ax_v.get_lines()[0]
    np.testing.assert_allclose(v_line.get_ydata(), paper.trace.lyapunov, rtol=0, atol=0)
    assert paper.summary.metrics.v_nonincreasing is True


def test_trace_of6_against_the_run_arrays() -> None:
    """The 6-DOF trace from an independent evaluation of the run's arrays (a short Python run)."""
    from lyapforce.simulation.arm6 import simulate_arm6
    from lyapforce.simulation.traces import trace_of6
    from lyapforce.spec import Gains, load_problem

    p = load_problem(EXAMPLE)
    r = simulate_arm6(p, Gains(2000.0, 200.0, 1.0, 5.0), duration=0.05, engine="python", record_every=1)
    tr = trace_of6(r)
    n, x0 = np.asarray(p.environment.n), np.asarray(p.environment.x0)
    p_ = r.x[:, :3]
    pen = p_ @ n - n @ x0
    np.testing.assert_allclose(tr.penetration, pen, rtol=0, atol=1e-15)
    np.testing.assert_allclose(tr.force, r.f[:, :3] @ n, rtol=0, atol=1e-12)
    x_inf = np.asarray(r.summary.x_inf)
    np.testing.assert_allclose(tr.normal_error, (p_ - x_inf[:3]) @ n, rtol=0, atol=1e-15)
    e = p_ - x_inf[:3]
    np.testing.assert_allclose(tr.tangential_error, np.linalg.norm(e - np.outer(e @ n, n), axis=1), atol=1e-15)
    np.testing.assert_allclose(tr.orientation_error,
                               np.linalg.norm(r.x[:, 3:] / 0.1 - np.asarray(r.summary.phi_d), axis=1), atol=1e-15)
    m = r.summary.metrics
    assert m is not None
    assert m.peak_force == pytest.approx(max(0.0, float(np.max(r.f[:, :3] @ n))), rel=1e-15)
    assert m.max_penetration == pytest.approx(max(0.0, float(np.max(pen))), rel=1e-15)
    assert m.distance_to_equilibrium == r.summary.distance_to_equilibrium
    assert m.v_nonincreasing is None and r.V is None  # no ρ given: V(t) is not evaluated


def test_V6_of_a_run_against_an_independent_evaluation() -> None:
    """V(t) of a continuous 6-joint run given ρ, against V = ½ zᵀPz built here from the run's
    arrays: ẋ by central differences of x, w = ∫(f_d − f) by the trapezoid rule, B(x) from
    :meth:`Arm6.operational` and s_n from (22) written out (rtol 2e-3: the differences are
    O(h²) at h = 1 ms); under the paper's law it never increases."""
    from lyapforce.analysis.closedloop import lyapunov_value
    from lyapforce.plant.operational import load_arm6
    from lyapforce.simulation.arm6 import simulate_arm6
    from lyapforce.spec import Gains, load_problem

    p = load_problem(EXAMPLE)
    g, rho = Gains(5000.0, 500.0, 0.0, 4.16), 4.3
    r = simulate_arm6(p, g, duration=0.3, engine="python", record_every=1, rho=rho)
    assert r.V is not None and r.V.shape == r.t.shape and r.rho == rho
    arm = load_arm6(p.robot, p.pose_box().coordinates)
    s = r.summary
    n, x0, k = np.asarray(s.normal), np.asarray(s.point), s.stiffness
    x_inf, f_dn = np.asarray(s.x_inf), float(np.asarray(s.f_inf)[:3] @ n)
    x_d = np.asarray(p.pose_box().x_of(p.task.position, p.task.orientation))
    h = r.t[1] - r.t[0]
    xdot = (r.x[2:] - r.x[:-2]) / (2 * h)
    df = np.asarray(s.f_inf)[None, :3] - r.f[:, :3]
    w = np.concatenate([[np.zeros(3)], np.cumsum(0.5 * h * (df[1:] + df[:-1]), axis=0)])
    s_n = (w @ n - g.kp * (f_dn / k + n @ (x0 - x_d[:3])) / g.ki) / k  # (22) with d of (19)
    for i in range(1, len(r.t) - 1, 37):
        B = arm.operational(r.q[i]).B
        z = np.concatenate([xdot[i - 1], x_inf - r.x[i], [s_n[i]]])
        assert r.V[i] == pytest.approx(lyapunov_value(g, B, k, rho, z, n), rel=2e-3)
    assert np.all(np.diff(r.V) <= 1e-9 * r.V.max())


@pytest.mark.slow
def test_the_bounds_note_of_a_6_dof_tune_does_not_advise_what_a_6_dof_problem_refuses(six_report) -> None:  # noqa: ANN001
    """New-user trial: the NOTE advised workspace.method = "proven", which a 6-DOF problem refuses."""
    res, _, _ = six_report
    (note,) = [ln for ln in res.output.splitlines() if ln.startswith("NOTE: these bounds")]
    assert 'workspace.method = "proven"' not in note
    assert "lyapforce bounds --dof 6 --proof" in note and "cannot use them yet" in note


def test_the_sampled_hint_differs_for_3_and_6_dof_only_where_the_proof_is_named() -> None:
    from lyapforce.status import PROVEN_HINT, PROVEN_HINT_6DOF, BoundsKind

    three, six = BoundsKind.SAMPLED.describe_for(False), BoundsKind.SAMPLED.describe_for(True)
    assert PROVEN_HINT in three and PROVEN_HINT_6DOF not in three
    assert PROVEN_HINT_6DOF in six and PROVEN_HINT not in six
    assert three.replace(PROVEN_HINT, PROVEN_HINT_6DOF) == six
    assert BoundsKind.GIVEN.describe_for(True) == BoundsKind.GIVEN.describe()


def test_the_6_dof_line_states_the_rotational_damping_with_its_unit() -> None:
    """New-user trial: k_P·L² (N·m/rad) was stated everywhere, k_D·L² (N·m·s/rad) nowhere."""
    from lyapforce.plant.bounds import six_dof_document, six_dof_text

    coords = {"length_scale": 0.1, "reference_orientation": [3.14159, 0.0, 0.0],
              "orientation_box": {"lower": [-0.1] * 3, "upper": [0.1] * 3}}
    text = six_dof_text(coords, 5000.0, 500.0)
    assert "rotational stiffness k_P·L² = 50 N·m/rad" in text
    assert "rotational damping k_D·L² = 5 N·m·s/rad" in text and "k_D N·s/m" in text
    assert "rotational damping" not in six_dof_text(coords, 5000.0)
    doc = six_dof_document(coords, 5000.0, 500.0)
    assert doc["rotational_damping"] == pytest.approx(5.0, rel=1e-15) and doc["rotational_damping_unit"] == "N·m·s/rad"
    assert "rotational_damping" not in six_dof_document(coords, 5000.0)


@pytest.mark.slow
def test_a_continuous_6_dof_report_does_not_speak_of_its_digital_loop(six_report) -> None:  # noqa: ANN001
    """New-user trial: ur5_6dof.toml (T = 0) reported 'largest stable sample period T of this
    digital loop'; a continuous law's figure is what it would be, run as a digital loop."""
    _, out, job = six_report
    assert job.problem.simulation.sample_period == 0
    html = (out / "report.html").read_text()
    assert "of this digital loop" not in html
    assert "were this continuous law run as a digital loop" in html

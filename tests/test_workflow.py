"""The one workflow (problem → bounds → gains): every command and the job name the same gains and ρ.

For the built-in default problem and every file in ``examples/``, ``tune --json``,
``simulate --json``, ``campaign --json`` and the main job behind ``report`` must agree on the
gains and on ρ exactly (they all come from :func:`lyapforce.gains.workflow.design`, so any
difference is a second copy of the design steps). Runs are kept short: the simulations are
not what is tested here.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

import lyapforce.job as job_module
from lyapforce.cli import app
from lyapforce.errors import InfeasibleError
from lyapforce.gains.workflow import design, problem_bounds
from lyapforce.spec import Gains, Range, SimulationSpec, default_problem, load_problem
from lyapforce.status import BoundsKind, GainSource, SamplePeriodStatus, Verdict

ROOT = Path(__file__).resolve().parents[1]
#: The 6-DOF example is left out: campaign and report do not run 6-joint arms yet (they refuse
#: it, tests/test_sixdof_problem.py); tune, check and simulate on it are tested there and in
#: tests/test_sim_arm6.py.
#: ``ur5_6dof_region`` is ``ur5_6dof`` over a wider pose box (its region: tests/test_region6.py).
EXAMPLES = sorted(p for p in (ROOT / "examples").glob("*.toml") if p.stem not in ("ur5_6dof", "ur5_6dof_region"))
POINT = ROOT / "examples" / "point_mass.toml"

runner = CliRunner()

#: The job's quick settings cut further: the test compares gains, not trajectories.
TINY = dataclasses.replace(job_module.QUICK, duration=0.05, campaign_runs=1, region_points=5, trace_points=20)
SHORT = ["--duration", "0.05"]


def _json(args: list[str]) -> dict:
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def _outputs(file: Path | None, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> dict[str, tuple[dict, float]]:
    """``{command: (gains, rho)}`` from tune, simulate, campaign and the report's job."""
    arg = [] if file is None else [str(file)]
    out = {}
    d = _json(["tune", *arg, "--json", "-q"])
    out["tune"] = (d["gains"], d["rho"])
    d = _json(["simulate", *arg, "--json", "-q", *SHORT])
    out["simulate"] = (d["gains"], d["rho"])
    d = _json(["campaign", *arg, "--json", "-q", "--runs", "1", "--workers", "0", *SHORT])
    out["campaign"] = (d["gains"], d["rho"])

    jobs = []
    real = job_module.run_job

    def recording(*a, **k):
        jobs.append(real(*a, **k))
        return jobs[-1]

    monkeypatch.setattr(job_module, "QUICK", TINY)
    monkeypatch.setattr(job_module, "run_job", recording)
    html = tmp_path / "r.html"
    result = runner.invoke(app, ["report", *arg, "--html", str(html), "--quick"])
    assert result.exit_code == 0, result.output
    (job,) = jobs
    g = job.design.gains
    out["report"] = (dataclasses.asdict(g), job.design.rho)
    out["report certificate"] = (dataclasses.asdict(g), job.check.certificate.rho)
    # What the report command prints is the job's design.
    assert (
        f"gains k_P = {g.kp:.6g} N/m, k_D = {g.kd:.6g} N·s/m, k_F = {g.kf:.6g}, k_I = {g.ki:.6g} 1/s "
        f"({job.design.source}, certified)"
        in result.stdout
    )
    return out


def _assert_same(out: dict[str, tuple[dict, float]]) -> None:
    gains, rho = out["tune"]
    assert rho is not None and rho > 0
    for name, (g, r) in out.items():
        assert g == gains, f"{name} names other gains than tune: {g} != {gains}"
        assert r == rho, f"{name} names another ρ than tune: {r} != {rho}"


#: A UR5 file runs four bound searches and four designs (about 11 s): marked slow. The point-mass
#: example (raw bounds, about 7 s) is the one left in the quick suite.
_CASES = [pytest.param(p, marks=() if p == POINT else pytest.mark.slow, id=p.stem) for p in EXAMPLES]


@pytest.mark.parametrize("file", _CASES)
def test_every_command_names_the_same_gains_and_rho(file, monkeypatch, tmp_path):
    _assert_same(_outputs(file, monkeypatch, tmp_path))


@pytest.mark.slow
def test_every_command_names_the_same_gains_and_rho_for_the_built_in_default(monkeypatch, tmp_path):
    _assert_same(_outputs(None, monkeypatch, tmp_path))


@pytest.mark.slow
def test_a_binding_sample_period_rule_reaches_every_command(monkeypatch, tmp_path):
    """When the T-constrained design differs from plain tune, every command runs the former.

    The sampled-data design step is replaced by one that tunes within a tighter k_P limit
    (a genuinely different certified design). Before the workflow, ``simulate`` and
    ``campaign`` called plain ``tune`` and would have run the unconstrained gains.
    """
    import lyapforce.gains.sampled_design as sampled_design

    real = sampled_design.tune_sampled

    def tighter(bounds, limits, **kw):
        return real(bounds, dataclasses.replace(limits, kp=Range(limits.kp.lo, 0.5 * limits.kp.hi, "limits.kp")), **kw)

    plain = design(load_problem(POINT), sample_period=False)
    monkeypatch.setattr(sampled_design, "tune_sampled", tighter)
    out = _outputs(POINT, monkeypatch, tmp_path)
    _assert_same(out)
    assert out["tune"][0]["kp"] <= 0.5 * load_problem(POINT).limits.kp.hi
    assert out["tune"][0] != dataclasses.asdict(plain.gains)


def test_design_holds_the_library_results_and_says_where_they_came_from():
    prob = load_problem(POINT)
    d = design(prob)
    assert d.source is GainSource.TUNED and d.tuned is not None
    assert d.bounds.kind is BoundsKind.GIVEN and d.plant == prob.bounds  # the table as given
    assert d.check is d.tuned.check and d.gains == d.tuned.gains and d.rho == d.tuned.rho
    assert d.verdict is Verdict.CERTIFIED and d.certified and d.note == ""
    assert prob.simulation.sample_period > 0 and d.sample_period is SamplePeriodStatus.MET
    assert d.sampled is d.sampled_tune.verdict and d.sampled.stable

    # Given gains: checked, not designed; a partial set replaces only those gains.
    part = design(prob, {"ki": 5.0}, bounds=d.bounds)
    assert part.source is GainSource.GIVEN and part.tuned is None
    assert part.gains == dataclasses.replace(d.gains, ki=5.0)
    full = design(prob, part.gains, bounds=d.bounds)
    assert (full.gains, full.rho, full.source) == (part.gains, part.rho, GainSource.GIVEN)
    table = design(dataclasses.replace(prob, gains=part.gains), bounds=d.bounds)
    assert table.source is GainSource.PROBLEM and table.gains == part.gains


def test_uncertified_given_gains_have_no_rho_and_say_what_to_try():
    prob = load_problem(POINT)
    d = design(prob, Gains(kp=100.0, kd=10.0, kf=0.0, ki=50.0))
    assert not d.certified and d.verdict is Verdict.NOT_CERTIFIED and d.rho is None
    assert "not certified" in d.note
    assert "lyapforce repair" in d.verdict.describe()


def test_given_gains_unstable_at_the_sample_period_are_reported_violated():
    # Continuous-time certified gains (k_D large, k_P at its limit) checked at a period far
    # beyond their sampled-data limit (≈ 9 ms for the point-mass example's tuned gains).
    prob = load_problem(POINT)
    gains = design(prob).gains
    slow = dataclasses.replace(prob, simulation=SimulationSpec(duration=1.0, sample_period=0.05))
    d = design(slow, gains)
    assert d.certified and d.sample_period is SamplePeriodStatus.VIOLATED and not d.sample_period.ok
    assert d.sampled is not None and d.sampled.spectral_radius > 1.0
    assert "unstable at T" in d.note
    # Tuned gains at that period: the rule makes it a constraint, which no gains meet.
    with pytest.raises(InfeasibleError, match="sample_period"):
        design(slow)
    # Continuous time, or the rule switched off.
    cont = dataclasses.replace(prob, simulation=SimulationSpec(duration=1.0, sample_period=0.0))
    assert design(cont, gains).sample_period is SamplePeriodStatus.CONTINUOUS
    assert design(slow, gains, sample_period=False).sample_period is SamplePeriodStatus.IGNORED


def test_partial_gains_with_an_unknown_name_are_a_spec_error():
    from lyapforce.errors import SpecError

    with pytest.raises(SpecError, match="unknown gain"):
        design(load_problem(POINT), {"kx": 1.0})


@pytest.mark.parametrize("enum", [BoundsKind, GainSource, Verdict, SamplePeriodStatus], ids=lambda e: e.__name__)
def test_every_kind_and_status_is_json_text_and_says_what_it_means(enum):
    for member in enum:
        assert json.loads(json.dumps(member)) == member.value == str(member)
        assert enum(member.value) is member
        text = member.describe()
        assert text.startswith(member.meaning) and len(member.meaning) > 20
    # Statuses that call for action say what to try.
    for member in (Verdict.NOT_CERTIFIED, SamplePeriodStatus.VIOLATED, BoundsKind.SAMPLED, GainSource.PROBLEM):
        assert member.hint and member.hint in member.describe()


def test_raw_bounds_have_one_name():
    from lyapforce.plant.bounds import USER, plant_bounds_for

    prob = load_problem(POINT)
    assert USER is BoundsKind.GIVEN
    assert plant_bounds_for(prob).kind is BoundsKind.GIVEN
    assert problem_bounds(prob).kind == "given"
    assert problem_bounds(default_problem(), show_progress=False).kind is BoundsKind.SAMPLED


def _package_imports(module: str) -> set[str]:
    """Modules of lyapforce that ``lyapforce.<module>`` imports, at top level or lazily (grimp)."""
    import grimp

    graph = grimp.build_graph("lyapforce", cache_dir=None)
    return {m.removeprefix("lyapforce.") for m in graph.find_modules_directly_imported_by(f"lyapforce.{module}")}


def test_imports_flow_one_way_through_the_workflow():
    above = {"simulation.simulate", "simulation.campaign", "job", "cli", "presentation.plots"}
    used = _package_imports("gains.workflow")
    assert not {m for m in used if m in above or m.startswith(("report", "cli", "simulation"))}
    assert "gains.workflow" not in _package_imports("simulation.simulate")
    assert "job" not in _package_imports("simulation.simulate")
    assert {"gains.workflow", "simulation.simulate"} <= _package_imports("job")
    for command in ("tune", "simulate", "campaign", "repair"):
        used = _package_imports(f"cli.{command}")
        assert "plant.bounds" not in used and "analysis.sampled" not in used, f"cli/{command} bypasses the workflow"
        # repair calls synthesis.repair (the nearest certified gains), not the design steps.
        assert "gains.synthesis" not in used or command == "repair", f"cli/{command} bypasses the workflow"
    assert "gains.workflow" in _package_imports("cli.tune") and "gains.workflow" in _package_imports("cli.repair")
    # simulate and campaign choose their gains through the shared resolve_gains, over the workflow
    assert "cli._shared" in _package_imports("cli.simulate")
    assert "gains.workflow" in _package_imports("cli._shared")


def test_the_job_refuses_a_design_made_for_another_problem():
    from lyapforce.errors import SpecError
    from lyapforce.job import run_job

    made = design(load_problem(POINT))
    other = dataclasses.replace(load_problem(POINT), name="another")
    with pytest.raises(SpecError, match="another problem"):
        run_job(other, designed=made, show_progress=False, quick=True)


@pytest.mark.parametrize(("floor", "leaves"), [(0.0975, False), (0.0985, True), (0.10, True)])
def test_bounds_over_a_box_that_leaves_out_the_error_ball_say_so(floor, leaves):
    """(28) and (37) must hold wherever ‖x − x∞‖ ≤ e_max can take the arm: a box that does
    not hold that ball (x∞ at z = 0.148 m for k_min, e_max = 0.05 m: lowest point 0.098 m)
    gives a warning and a note, on either side of the edge; the built-in default holds it."""
    import warnings

    from lyapforce.errors import BoundsCoverageWarning

    base = default_problem()
    point = dataclasses.replace(base, robot=dataclasses.replace(base.robot, name="point"))
    lower = (*point.workspace.lower[:2], floor)
    prob = dataclasses.replace(point, workspace=dataclasses.replace(point.workspace, lower=lower))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pb = problem_bounds(prob, show_progress=False)
    said = [w for w in caught if issubclass(w.category, BoundsCoverageWarning)]
    assert bool(said) is leaves
    assert any("error ball" in n and "leaves the workspace box" in n for n in pb.result.notes) is leaves
    if leaves:
        mm = (floor - 0.098) * 1e3  # the equilibrium at k_min is the lower one
        assert f"by up to {mm:.3g} mm" in str(said[0].message)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        problem_bounds(dataclasses.replace(base, robot=point.robot), show_progress=False)
    assert not [w for w in caught if issubclass(w.category, BoundsCoverageWarning)]


def test_partial_gains_say_which_gains_were_completed_and_from_where():
    """A partial mapping of gains is completed from the base design; the design records which
    gains were not given and where they came from, and the command line's gains text says so."""
    from lyapforce.cli._common import design_gains_text
    from lyapforce.gains.workflow import design
    from lyapforce.spec import load_problem

    problem = load_problem(Path(__file__).resolve().parents[1] / "examples" / "point_mass.toml")
    base = design(problem, show_progress=False)
    part = design(problem, {"kp": 150.0}, show_progress=False)
    assert part.gains.kp == 150.0 and (part.gains.kd, part.gains.ki) == (base.gains.kd, base.gains.ki)
    assert part.completed_from == (("kd", str(base.source)), ("kf", str(base.source)), ("ki", str(base.source)))
    assert f"(given, with k_D, k_F, k_I from the {base.source} design, " in design_gains_text(part)
    full = design(problem, base.gains, show_progress=False)
    assert full.completed_from == () and "(given, " in design_gains_text(full)
    assert base.completed_from == ()


def test_an_integral_setting_that_cannot_reach_f_d_is_refused_on_both_sides() -> None:
    """in_contact with a threshold at or above f_d, and a clamp at or below the equilibrium's
    integral ‖w∞‖ (12)-(13) for the gains, would settle away from f_d: refused (exit 2) naming
    the field; just below / above the limit each passes."""
    import numpy as np

    from lyapforce.analysis.closedloop import equilibrium_integral
    from lyapforce.errors import SpecError
    from lyapforce.spec import ControllerSpec

    base = default_problem()
    f_d = base.task.force
    with pytest.raises(SpecError, match="controller.contact_threshold"):
        dataclasses.replace(base, controller=ControllerSpec(integral="in_contact", contact_threshold=f_d))
    dataclasses.replace(base, controller=ControllerSpec(integral="in_contact", contact_threshold=0.99 * f_d))
    gains = Gains(kp=5000.0, kd=500.0, kf=0.0, ki=4.83)
    env, task = base.environment, base.task
    need = max(float(np.linalg.norm(equilibrium_integral(gains, n=env.n, x0=env.x0, k=k, x_d=task.position,
                                                          f_dn=task.force)))
               for k in (env.stiffness_min, env.stiffness, env.stiffness_max))
    assert need > 1.0  # the default's set point lies 2 cm behind the surface
    pb = problem_bounds(base, show_progress=False)
    low = dataclasses.replace(base, controller=ControllerSpec(integral="clamped", integral_limit=0.999 * need))
    with pytest.raises(SpecError, match="controller.integral_limit") as exc:
        design(low, gains, bounds=pb, sample_period=False)
    assert f"{need:.4g} N s" in str(exc.value)
    high = dataclasses.replace(base, controller=ControllerSpec(integral="clamped", integral_limit=1.001 * need))
    assert design(high, gains, bounds=pb, sample_period=False).certified
    res = runner.invoke(app, ["simulate", "-q", "--integral", "clamped", "--integral-limit", "0.5",
                              "--kp", "5000", "--kd", "500", "--kf", "0", "--ki", "4.83"])
    assert res.exit_code == 2 and "integral_limit" in res.output

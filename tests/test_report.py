"""The stability report: HTML parses and has every section, the PDF has the sections and
numbers, user strings are escaped in both, and nothing is fetched from the network.

The renderers are tested on a hand-built :class:`~lyapforce.job.JobResult` (fast: the library's
result objects built by hand with distinctive digits, the check of the made-up gains by
:func:`lyapforce.analysis.conditions.check`) and on a real quick job of the point-mass example.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from lyapforce.analysis.attraction import RegionOfAttraction
from lyapforce.analysis.conditions import check
from lyapforce.analysis.grid import GainGrid
from lyapforce.analysis.linear import LinearizedVerdict, RegionComparison
from lyapforce.analysis.polytopic import PolytopicCertificate
from lyapforce.analysis.sampled import SamplePeriodLimit
from lyapforce.derivation.symbolic import EquationCheck
from lyapforce.export.report_json import job_document
from lyapforce.gains.workflow import Design, ProblemBounds
from lyapforce.job import Beyond, DerivationSummary, JobResult, RegionGrid, Run, collect_versions
from lyapforce.plant.bounds import BoundsResult
from lyapforce.plant.bounds import Extremum as BoundsExtremum
from lyapforce.report import SECTIONS, render_html, render_pdf, write_report_files, write_reports
from lyapforce.report._format import MINUS, fmt, fmt_interval
from lyapforce.report.pdf import typst_inputs
from lyapforce.simulation.campaign import (
    CampaignResult,
    CampaignRun,
    CampaignSample,
    CampaignSummary,
    Uncertainty,
)
from lyapforce.simulation.simulate import SimulationMetrics, SimulationSummary
from lyapforce.simulation.traces import Trace
from lyapforce.spec import Gains, load_problem
from lyapforce.status import BoundsKind, GainSource, SamplePeriodStatus

ROOT = Path(__file__).resolve().parents[1]
POINT_MASS = ROOT / "examples" / "point_mass.toml"

#: A problem name that is hostile to HTML (a script) and to typst (``#``, ``]``, ``$``, ``*``).
HOSTILE = '<script>alert(1)</script> #panic("x")] $x$ *b* & "q"'


def _trace(t: np.ndarray, rate: float, contact_from: float, controller: str = "paper") -> Trace:
    return Trace(
        t=t,
        force=5.0 * (1.0 - np.exp(-rate * t)),
        force_desired=5.0,
        normal_error=-0.01 * np.exp(-rate * t),
        tangential_error=0.02 * np.exp(-0.7 * rate * t),
        lyapunov=np.exp(-2.0 * rate * t),
        in_contact=t >= contact_from,
        controller=controller,
    )


def synthetic_metrics(**changes) -> SimulationMetrics:
    """Made-up metrics of a run that converged, with distinctive digits."""
    base = SimulationMetrics(
        final_force_error=1.5e-4, final_force_rel_error=3e-5, final_tangential_error=1e-6,
        distance_to_equilibrium=2e-7, force_overshoot=0.375, settling_time=0.81, contact_losses=0,
        max_penetration=5e-4, in_contact_at_end=True, v_nonincreasing=True, v_max_increase=0.0,
        diverged=False, divergence_reason=None, divergence_time=None, converged=True,
        peak_force=5.375, contact_loss_time=0.0,
    )
    return dataclasses.replace(base, **changes)


def _run(scenario: str, controller: str, trace: Trace, gains: Gains, **metrics) -> Run:
    summary = SimulationSummary(
        scenario=scenario, controller=controller, robot="point", gains=gains, rho=5.125,
        stiffness=2e4, normal=[0.0, 0.0, 1.0], point=[0.0, 0.0, 0.0], x_d=[0.0, 0.0, 0.01],
        f_d=[0.0, 0.0, 5.0], x_inf=[0.0, 0.0, 2.5e-4], f_inf=[0.0, 0.0, 5.0],
        x_final=[0.0, 0.0, 2.5e-4], f_final=[0.0, 0.0, 5.0], duration=2.0, sample_period=0.001,
        step=0.001, integrator="rk4", wall_time=0.1, metrics=synthetic_metrics(**metrics),
    )
    return Run(summary=summary, trace=trace)


def synthetic_campaign(problem, gains: Gains, peak: float = 7.25) -> CampaignResult:
    """Four made-up campaign runs, three successes; the worst peak force is ``peak``."""
    runs = tuple(
        CampaignRun(
            sample=CampaignSample(index=i, stiffness=2e4, tilt_deg=1.0, normal=(0.0, 0.0, 1.0), payload=0.0,
                                  start_offset=1.0, tangential_offset=0.0),
            metrics=synthetic_metrics(peak_force=peak if i == 2 else 5.5, converged=i != 3),
            success=i != 3,
            wall_time=0.25,
        )
        for i in range(4)
    )
    summary = CampaignSummary(
        runs=4, successes=3, diverged=0, errors=0, success_rate=0.75, criteria="converged",
        worst_final_force_error=2e-3, worst_final_force_rel_error=4e-4, worst_distance_to_equilibrium=1e-6,
        worst_final_tangential_error=1e-6, worst_force_overshoot=2.25, worst_settling_time=0.9,
        unsettled=1, max_contact_losses=0, runs_lost_contact=0, worst_max_penetration=6e-4, worst_run=3,
    )
    return CampaignResult(
        problem=problem.name, gains=gains, rho=5.125, scenario="contact", controller="paper",
        duration=2.0, sample_period=0.001, uncertainty=Uncertainty(), seed=0, runs=runs,
        summary=summary, wall_time=1.5, workers=0, scheduler="in-process",
    )


def synthetic_job(name: str = "point-mass", description: str = "a test problem") -> JobResult:
    """A JobResult with made-up numbers where they are not the check's, every section filled.

    The library's own result objects are built by hand (bounds, simulations, campaign, the
    beyond-the-paper results); the check is :func:`lyapforce.analysis.conditions.check` of the made-up
    gains (numpy only, milliseconds), so the report prints what the check says.
    """
    problem = dataclasses.replace(load_problem(POINT_MASS), name=name, description=description)
    gains = Gains(kp=2345.6, kd=312.25, kf=2.5, ki=12.75)
    problem = dataclasses.replace(problem, gains=gains)
    t = np.linspace(0.0, 2.0, 201)
    kp = np.geomspace(10.0, 1e5, 31)
    kd = np.geomspace(1.0, 2e3, 29)
    plant = problem.bounds
    result = BoundsResult(
        lambda_min=plant.lambda_min, lambda_max=plant.lambda_max, phi=plant.phi, sigma_min_J=None,
        kind=BoundsKind.GIVEN, robot="point", workspace=None,
        lambda_max_at=BoundsExtremum(6.0, x=(0.1, 0.0, -0.02), q=(0.1, 0.0, -0.02)),
    )
    chk = check(gains, plant, rho=5.125, stiffness=(problem.environment.stiffness_min, problem.environment.stiffness_max))
    assert chk.certified
    design = Design(
        problem=problem, bounds=ProblemBounds(plant=plant, kind=BoundsKind.GIVEN, result=result),
        gains=gains, source=GainSource.PROBLEM, check=chk, rho=5.125,
        sample_period=SamplePeriodStatus.IGNORED,
    )
    return JobResult(
        problem=problem,
        source="examples/point_mass.toml",
        command="lyapforce report examples/point_mass.toml --html r.html --pdf r.pdf",
        created="2026-12-14T03:00:00Z",
        quick=True,
        versions=collect_versions(),
        design=design,
        derivation=DerivationSummary(
            conditions=(("41", r"k_{D} - \rho \lambda_{M} > 0"), ("43", r"k_{P} > \rho^{2} \lambda_{M}")),
            rho_window=(("lower", "42", r"\frac{k_{I}}{k_{F} + 1}"),),
            equations=(
                EquationCheck("43", False, "k_P > rho^2 lambda_M^2", "k_P > rho^2 lambda_M", "units", ""),
                EquationCheck("27", True, "F = ...", "F = ...", "", "C in Christoffel form"),
            ),
        ),
        decay_rate=None,
        force_rate=gains.ki / (1.0 + gains.kf),
        certificate_failures=(),
        runs=(
            _run("contact", "paper", _trace(t, 3.0, 0.0), gains),
            _run("contact", "full", _trace(t, 5.0, 0.0, "full"), gains),
            _run("unplanned", "paper", _trace(t, 3.0, 0.3), gains),
        ),
        campaign=synthetic_campaign(problem, gains),
        region=RegionGrid(
            grid=GainGrid(kp, kd, kf=2.5, ki=12.75),
            certified=np.add.outer(np.log(kd), -0.5 * np.log(kp)) > 0.0,
            robustness=np.exp(np.add.outer(np.log(kd), -0.5 * np.log(kp))),
            bounds=plant,
            chosen=(2345.6, 312.25),
            limits=(50.0, 4000.0, 5.0, 400.0),
        ),
        beyond=synthetic_beyond(name),
        timings=(("bounds", 0.01), ("design", 0.2)),
        notes=("a note",),
    )


def synthetic_beyond(name: str = "") -> Beyond:
    """Made-up results beyond the paper, with distinctive digits; a note carries ``name``."""
    grid = tuple(tuple(False for _ in range(31)) for _ in range(29))
    return Beyond(
        comparison=RegionComparison(
            grid=GainGrid(np.geomspace(10.0, 1e5, 31), np.geomspace(1.0, 2e3, 29), kf=2.5, ki=12.75),
            stable=grid, certified=grid, certified_linear=grid, stable_count=640, certified_count=120,
            certified_linear_count=160, certified_share=0.184, certified_linear_share=0.25,
            certified_unstable=0, lambda_max=6.0, phi=4.0, k_max=4e4,
        ),
        linearized=LinearizedVerdict(
            stable=True, max_real_part=-7.125, worst_B=((6.0, 0.0, 0.0), (0.0, 6.0, 0.0), (0.0, 0.0, 6.0)),
            worst_k=4e4, isotropic_exact=True, lambda_range=(2.0, 6.0), stiffness_range=(1e4, 4e4),
            lambda_min_assumed=False, samples=255,
        ),
        polytopic=PolytopicCertificate(
            certified=True, alpha=6.875, vertices="isotropic", lyapunov="parameter", n_constraints=8,
            status="optimal", solver="CLARABEL", solve_time_s=0.1, recheck_min_eig_P=0.003125,
            recheck_max_eig_lmi=-4.5e-5, condition_number=1e3,
        ),
        attraction=RegionOfAttraction(
            rho=16.25, rho_window=(3.5, 21.25), level=3.125, e_max=0.05, guaranteed_error=0.0125,
            guaranteed_error_tangential=0.03625, guaranteed_speed=0.9375, tradeoff=(), sigma=(),
            stiffness_grid=(1e4, 4e4), lambda_range=(2.0, 6.0), phi=4.0,
        ),
        e_max=0.05,
        e_max_assumed=True,
        sample_period=0.001,
        period_limit=SamplePeriodLimit(max_period=0.009125, inside=None, outside=None, delay=False,
                                       bracket=(0.009125, 0.0092)),
        period_limit_delay=SamplePeriodLimit(max_period=0.003875, inside=None, outside=None, delay=True,
                                             bracket=(0.003875, 0.0039)),
        polytopic_region="not computed by the job (too slow)",
        notes=(f"region of attraction for {name}",),
    )


#: Values of :func:`synthetic_beyond` and how the report prints them.
BEYOND_PRINTED = (
    "18.4 %",  # certified share, with Φ
    "25 %",  # with Φ = 0
    "640 points",
    "120 points: 18.4 % of the stable set",
    f"{MINUS}7.125",  # largest real part
    "6.875",  # SDP decay rate
    "0.003125",
    "0.0125",  # guaranteed ‖e(0)‖, any direction
    "0.03625",
    "0.9375",
    "0.009125",  # largest T
    "0.003875",  # with a delay
)


class _Collector(HTMLParser):
    """Collects ids, tags and attributes; fails on nothing (html.parser is lenient)."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.tags: list[str] = []
        self.attrs: list[tuple[str, str, str | None]] = []
        self.text: list[str] = []
        self._in_title = False
        self.title = ""

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append(tag)
        for k, v in attrs:
            self.attrs.append((tag, k, v))
            if k == "id" and v:
                self.ids.add(v)
        self._in_title = tag == "title"

    def handle_endtag(self, tag: str) -> None:
        self._in_title = False

    def handle_data(self, data: str) -> None:
        self.text.append(data)
        if self._in_title:
            self.title += data


def _parse(html: str) -> _Collector:
    p = _Collector()
    p.feed(html)
    p.close()
    return p


def _pdf_text(pdf: bytes) -> str:
    from pypdf import PdfReader

    reader = PdfReader(io.BytesIO(pdf))
    return "\n".join(page.extract_text() or "" for page in reader.pages)


@pytest.fixture(scope="module")
def job() -> JobResult:
    return synthetic_job()


@pytest.fixture(scope="module")
def hostile_job() -> JobResult:
    return synthetic_job(name=HOSTILE, description="desc with <b>tags</b> & #let x = 1")


@pytest.fixture(scope="module")
def html(job: JobResult) -> str:
    return render_html(job)


@pytest.fixture(scope="module")
def pdf(job: JobResult) -> bytes:
    return render_pdf(job)


# --------------------------------------------------------------------------- formatting
@pytest.mark.parametrize(
    ("value", "text"),
    [
        (2500.0, "2500"),
        (387.25, "387.2"),
        (12.3456, "12.35"),
        (0.5, "0.5"),
        (-3.2e-5, f"{MINUS}3.2 × 10⁻⁵"),
        (1.23456e7, "1.235 × 10⁷"),
        (123456.0, "123456"),
        (0.0, "0"),
        (None, "—"),
        (True, "yes"),
        (math.nan, "—"),
        (math.inf, "∞"),
    ],
    ids=["int", "round", "four-digits", "half", "tiny-negative", "huge", "big-int", "zero",
         "none", "bool", "nan", "inf"],
)
def test_fmt(value, text):
    assert fmt(value) == text


# --------------------------------------------------------------------------- MathML
@pytest.mark.parametrize(
    ("latex", "text"),
    [
        (r"\text{<script>alert(1)</script>}", r"<code>\text{&lt;script&gt;alert(1)&lt;/script&gt;}</code>"),
        (r"\frac{", r"<code>\frac{</code>"),
        (r"a < b & c", "<code>a &lt; b &amp; c</code>"),
    ],
    ids=["script-in-text", "unbalanced", "unescaped-ampersand"],
)
def test_to_mathml_refuses_unsafe_or_broken_output(latex: str, text: str):
    from lyapforce.report.math import to_mathml

    assert str(to_mathml(latex)) == text


def test_fixed_equations_convert_to_mathml():
    from lyapforce.report.math import EQUATIONS, to_mathml

    for key, latex in EQUATIONS.items():
        out = str(to_mathml(latex, display=True))
        assert out.startswith("<math") and 'display="block"' in out, key


# --------------------------------------------------------------------------- HTML
def test_html_parses_and_has_every_section(html: str):
    p = _parse(html)
    assert html.startswith("<!DOCTYPE html>")
    for sid, title in SECTIONS:
        assert sid in p.ids, f"section {sid!r} missing"
        assert title in html.replace("&amp;", "&"), f"title {title!r} missing"
    # The same structure is well-formed enough for an XML parser once the doctype and
    # void elements are accounted for: check the SVG figures alone parse as XML.
    import xml.etree.ElementTree as ET

    svgs = re.findall(r"<svg\b.*?</svg>", html, flags=re.DOTALL)
    assert len(svgs) == 3  # contact, unplanned, region
    for svg in svgs:
        ET.fromstring(svg)


def test_html_has_mathml_and_the_numbers(html: str, job: JobResult):
    assert html.count("<math") >= 10
    g = job.design.gains
    p = _parse(html)
    for key in ("kp", "kd", "kf", "ki"):
        assert f"gain-{key}" in p.ids
        assert f">{fmt(getattr(g, key))}<" in html
    assert fmt(job.design.rho) in html
    assert fmt_interval(job.check.rho_interval) in html  # the ρ window as printed
    assert "ERRATUM" in html
    for label in ("lyapforce", "CVXPY", "Clarabel", "Pinocchio (pin)", "NumPy", "SymPy"):
        assert f"<td>{label}</td>" in html, f"version of {label} missing"
    assert job.command in html


def test_html_is_self_contained(html: str):
    p = _parse(html)
    assert "script" not in p.tags
    assert "link" not in p.tags
    assert "iframe" not in p.tags
    for tag, key, value in p.attrs:
        if key in ("src", "href") and value:
            assert not re.match(r"^(https?:)?//", value), f"<{tag} {key}={value!r}> fetches from the network"
    assert "@import" not in html and "url(http" not in html
    assert "math { font-family: 'Latin Modern Math', math; }" in html


def test_html_escapes_user_strings(hostile_job: JobResult):
    html = render_html(hostile_job)
    p = _parse(html)
    assert "script" not in p.tags
    assert "<script>alert(1)</script>" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "<b>tags</b>" not in html
    assert HOSTILE in p.title
    # The beyond section's notes are escaped too (the synthetic note quotes the name).
    assert "region of attraction for &lt;script&gt;" in html  # the parser decodes the escapes back to the literal name


def test_html_beyond_section_has_the_numbers(html: str):
    p = _parse(html)
    for tid in ("beyond-share", "beyond-exact", "beyond-polytopic", "beyond-roa", "beyond-sampled"):
        assert tid in p.ids, f"{tid} missing"
    section = html[html.index('<section id="beyond">'):html.index('<section id="reproduce">')]
    assert "9. Beyond the paper" in section
    for text in BEYOND_PRINTED:
        assert text in section, f"{text!r} missing from the HTML section"
    assert '<strong id="beyond-share">18.4 %</strong>' in section
    assert "assumed: the problem gives raw bounds" in section
    assert "not computed by the job (too slow)" in section


# --------------------------------------------------------------------------- PDF
def test_pdf_has_sections_and_numbers(pdf: bytes, job: JobResult):
    assert pdf.startswith(b"%PDF-")
    text = _pdf_text(pdf)
    for _, title in SECTIONS:
        assert title in text, f"section {title!r} missing from the PDF text"
    g = job.design.gains
    for key in ("kp", "kd", "kf", "ki"):
        assert fmt(getattr(g, key)) in text, f"gain {key} = {fmt(getattr(g, key))} not printed"
    assert fmt(job.design.rho) in text
    assert "ERRATUM" in text
    for label in ("CVXPY", "Clarabel", "Pinocchio (pin)", "NumPy", "SymPy"):
        assert label in text
    # typst swallows a ';' right after an embedded expression unless it is escaped.
    assert f"{job.design.source.origin}; certified" in text
    flat = re.sub(r"\s+", " ", text)
    section = flat[flat.rindex("Beyond the paper"):flat.rindex("Versions and reproduction")]
    for printed in BEYOND_PRINTED:
        assert printed in section, f"{printed!r} missing from the PDF section"
    # The SDP's rate is labelled as what it is: a rate of the frozen, isotropic, linearised loop.
    assert (
        "decay rate α of the linearised loop with frozen isotropic B = βI, β ∈ [λ_m, λ_M], "
        "k ∈ [k_min, k_max] (dV/dt ≤ −2αV; not a rate for the robot) (1/s) 6.875"
    ) in section
    assert "certified decay rate" not in flat


def test_pdf_takes_user_strings_as_text(hostile_job: JobResult):
    text = _pdf_text(render_pdf(hostile_job))
    # typst read the name as data: the markup characters are printed, not interpreted.
    flat = re.sub(r"\s+", " ", text)
    assert '<script>alert(1)</script> #panic("x")] $x$ *b*' in flat
    assert "#let x = 1" in flat


def test_typst_inputs_are_json_data(hostile_job: JobResult):
    inputs = typst_inputs(hostile_job, [])
    data = json.loads(inputs["data"])
    assert data["name"] == HOSTILE
    assert {s["id"] for s in data["sections"]} == {sid for sid, _ in SECTIONS}


def test_write_reports(tmp_path: Path, job: JobResult):
    files = write_reports(job, tmp_path / "out")
    assert files.html == tmp_path / "out" / "report.html"
    assert files.pdf == tmp_path / "out" / "report.pdf"
    assert files.html.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert files.pdf.read_bytes().startswith(b"%PDF-")
    only_html = write_report_files(job, html=tmp_path / "a" / "x.html")
    assert only_html.pdf is None and only_html.html.exists()


def test_report_without_campaign_or_region(job: JobResult):
    bare = dataclasses.replace(job, campaign=None, region=None, runs=(), beyond=None)
    html = render_html(bare)
    assert "No campaign was run." in html
    assert "The region was not computed." in html
    assert "The analyses beyond the paper were not computed." in html
    text = _pdf_text(render_pdf(bare))
    assert "No campaign was run." in text
    assert "The analyses beyond the paper were not computed." in text


# --------------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def cli_reports(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    """``lyapforce report`` (quick) on the point-mass example renamed with a hostile name."""
    from typer.testing import CliRunner

    from lyapforce.cli import app

    tmp = tmp_path_factory.mktemp("cli")
    text = POINT_MASS.read_text(encoding="utf-8")
    text = re.sub(r'^name = ".*"$', f"name = '{HOSTILE}'", text, count=1, flags=re.MULTILINE)
    text = re.sub(r'^description = ".*"$', "description = '</p><img src=x onerror=alert(2)>'", text, count=1, flags=re.MULTILINE)
    problem = tmp / "hostile.toml"
    problem.write_text(text, encoding="utf-8")
    (tmp / "out").mkdir()
    html, pdf = tmp / "out" / "r.html", tmp / "out" / "r.pdf"
    result = CliRunner().invoke(
        app, ["report", str(problem), "--html", str(html), "--pdf", str(pdf), "--quick", "--quiet"]
    )
    assert result.exit_code == 0, result.output
    return problem, html, pdf


def test_cli_report_end_to_end(cli_reports: tuple[Path, Path, Path]):
    problem, html_path, pdf_path = cli_reports
    html = html_path.read_text(encoding="utf-8")
    p = _parse(html)
    assert "script" not in p.tags and "img" not in p.tags
    assert HOSTILE in p.title
    for sid, _ in SECTIONS:
        assert sid in p.ids
    # The gains printed in the HTML are printed, identically, in the PDF.
    gains = {k: re.search(rf'id="gain-{k}">([^<]+)<', html).group(1) for k in ("kp", "kd", "kf", "ki")}
    text = _pdf_text(pdf_path.read_bytes())
    for key, value in gains.items():
        assert value in text, f"{key} = {value} missing from the PDF"
    # So is the real job's certified share of the stable grid (section "Beyond the paper").
    share = re.search(r'id="beyond-share">([^<]+)<', html).group(1)
    assert share.endswith(" %") and f"certify {share} of it" in re.sub(r"\s+", " ", text)
    flat = re.sub(r"\s+", " ", text)
    assert '<script>alert(1)</script> #panic("x")]' in flat
    assert "</p><img src=x onerror=alert(2)>" in flat
    assert f"lyapforce report {problem}" in flat.replace("\u00ad", "")  # the reproducing command


@pytest.mark.parametrize(
    ("args", "message"),
    [
        # no output option: the folder lyapforce-report/ (tests/test_cli_grammar.py); a named
        # folder is checked before the job runs
        (["report", "--out", "no/such/folder/rep"], "does not exist"),
        (["report", "no/such/file.toml", "--html", "x.html"], "not found"),
        (["report", "--html", "report.txt"], "ending in .html or .htm"),
        (["report", "--pdf", "no/such/folder/r.pdf"], "does not exist"),
    ],
    ids=["no-output", "missing-problem", "bad-suffix", "missing-folder"],
)
def test_cli_report_errors(args: list[str], message: str):
    from typer.testing import CliRunner

    from lyapforce.cli import app

    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2
    assert message in result.output
    assert "Traceback" not in result.output


# --------------------------------------------------------------------------- scope and headline
def _flat_html_text(html: str) -> str:
    return re.sub(r"\s+", " ", " ".join(_parse(html).text))


@pytest.mark.parametrize("fmt_name", ["html", "pdf"])
def test_summary_groups_statements_by_scope(job: JobResult, html: str, pdf: bytes, fmt_name: str):
    """Both formats sort the summary into theorem / linearised / simulations, each with its scope,
    and never call a linearised or frozen-parameter result a certificate for the robot."""
    text = _flat_html_text(html) if fmt_name == "html" else re.sub(r"\s+", " ", _pdf_text(pdf))
    summary = text[text.index("Summary"):text.index("Problem", text.index("(c) What the simulations showed"))]
    order = [summary.index(t) for t in (
        "(a) The theorem, for the nonlinear loop",
        "(b) The linearised loop, B and k frozen in time",
        "(c) What the simulations showed",
    )]
    assert order == sorted(order)
    assert "Scope of the verdict: proved" in summary and "for the bounds given" in summary
    theorem = summary[order[0]:order[1]]
    # The guaranteed region of initial conditions sits in the theorem group, with its numbers.
    assert "‖e(0)‖ ≤ 0.0125 m at rest (in the plane ≤ 0.03625 m), ‖ẋ(0)‖ ≤ 0.9375 m/s" in theorem
    assert "contact permanent" in theorem and "B and k frozen in time" in theorem
    linear = summary[order[1]:order[2]]
    assert "frozen isotropic B = βI" in linear and "6.875" in linear
    assert "certified decay rate" not in text


def test_summary_shows_peak_force_and_says_converged_only_when_it_did(tmp_path: Path):
    """A run that lost contact and did not converge says so, with its peak force; the campaign's
    worst peak is shown next to the verdict."""
    from lyapforce.report.wording import run_outcome
    from lyapforce.simulation.simulate import SimulationMetrics

    base = synthetic_job()
    bounced = SimulationMetrics(
        final_force_error=3.0, final_force_rel_error=0.6, final_tangential_error=1e-4,
        distance_to_equilibrium=2e-3, force_overshoot=119.0, settling_time=None, contact_losses=2,
        max_penetration=0.01, in_contact_at_end=True, v_nonincreasing=None, v_max_increase=None,
        diverged=False, divergence_reason=None, divergence_time=None, converged=False,
        peak_force=124.0, contact_loss_time=0.625,
    )
    runs = list(base.runs)
    runs[1] = dataclasses.replace(runs[1], summary=dataclasses.replace(runs[1].summary, metrics=bounced))
    campaign = synthetic_campaign(base.problem, base.design.gains, peak=218.0)
    campaign = dataclasses.replace(
        campaign, summary=dataclasses.replace(campaign.summary, max_contact_losses=2, runs_lost_contact=3)
    )
    job = dataclasses.replace(base, runs=tuple(runs), campaign=campaign)
    outcome = run_outcome(job.runs[1])
    assert outcome.startswith("did not converge within the run; lost contact 2 times (0.625 s out of contact)")
    assert "peak force 124 N (24.8 × f_d)" in outcome and "overshoot 119 N (23.8 × f_d)" in outcome
    text = _flat_html_text(render_html(job))
    sims = text[text.index("(c) What the simulations showed"):text.index("2. Problem")]
    assert "full compensation (9)+(11) did not converge within the run; lost contact 2 times" in sims
    assert "converged to x∞ and f_d" in sims  # the other runs, which did converge (made-up)
    assert "worst peak force 218 N (43.6 × f_d)" in sims
    # how many runs lost contact, not only the most losses in one run
    assert "3 of 4 runs succeeded; 3 lost contact at least once; worst peak force" in sims
    pdf_text = re.sub(r"\s+", " ", _pdf_text(render_pdf(job)))
    assert "lost contact 2 times (0.625 s out of contact)" in pdf_text
    assert "worst peak force 218 N" in pdf_text
    assert "3 lost contact at least once" in pdf_text
    assert job_document(job)["campaign"]["summary"]["runs_lost_contact"] == 3


def test_not_certified_summary_gives_the_linearised_verdict_and_the_repair_command(job: JobResult):
    bad_gains = Gains(kp=100.0, kd=10.0, kf=0.0, ki=5.0)
    chk = check(bad_gains, job.bounds.plant)
    assert not chk.certified
    design = dataclasses.replace(job.design, gains=bad_gains, check=chk, rho=None)
    lv = dataclasses.replace(job.beyond.linearized, stable=False, max_real_part=2.5)
    beyond = dataclasses.replace(job.beyond, linearized=lv, attraction=None)
    bad = dataclasses.replace(job, design=design, beyond=beyond, certificate_failures=("Q38 not positive",))
    text = _flat_html_text(render_html(bad))
    theorem = text[text.index("(a) The theorem"):text.index("(b) The linearised loop")]
    assert "NOT CERTIFIED" in text
    assert "linearised loop over the ranges UNSTABLE (max Re λ = 2.5 1/s" in theorem
    assert "nearest certified gains, found by running lyapforce repair examples/point_mass.toml --kp 100 --kd 10 --kf 0 --ki 5" in theorem
    assert "guaranteed region of initial conditions none (no ρ window)" in theorem


def test_certificate_and_simulation_sections_state_their_scope(html: str, job: JobResult):
    text = _flat_html_text(html)
    cert = text[text.index("6. Certificate"):text.index("7. Simulations")]
    assert f"Scope: {job.scope.describe()}" in cert
    sims = text[text.index("7. Simulations"):text.index("8. Certified region")]
    assert "Scope: observed in simulation of particular runs, not a proof" in sims


# --------------------------------------------------------------------------- math as a reader sees it
@pytest.fixture(scope="module")
def derived_job(job: JobResult) -> JobResult:
    """The synthetic job with the real derivation's errata table (sympy, about 2 s once)."""
    from lyapforce.job import _derivation_stage

    return dataclasses.replace(job, derivation=_derivation_stage())


@pytest.fixture(scope="module")
def derived_reports(derived_job: JobResult) -> tuple[str, str]:
    """(PDF text, HTML) of the job with the real derivation."""
    from lyapforce.report.figures import report_figures

    figs = report_figures(derived_job)
    return _pdf_text(render_pdf(derived_job, figures=figs)), render_html(derived_job, figures=figs)


#: Code notation that must never reach a reader of either report.
RAW_NOTATION = ("**", "^T", "sdot_", "Vdot", "n^T(", "Q38", "P40_", "lambda_max", "lambda_min", "(x) I")


@pytest.mark.parametrize("fmt_name", ["pdf", "html"])
def test_reports_show_math_not_code(derived_reports: tuple[str, str], fmt_name: str):
    pdf_text, html = derived_reports
    text = pdf_text if fmt_name == "pdf" else _flat_html_text(html)
    found = {raw: text[max(0, text.find(raw) - 40):text.find(raw) + 20] for raw in RAW_NOTATION if raw in text}
    assert not found, found


def test_pdf_errata_table_is_typeset(derived_reports: tuple[str, str], derived_job: JobResult):
    """The errata table's formulas are typst math (italic math letters, ⊗, ≤), not plain text."""
    text = derived_reports[0]
    start = text.index("The printed equations against the derivation")
    table = text[start:text.index("Gains, ρ window and margins", start)]
    for eq in derived_job.derivation.equations:
        assert f"({eq.eq})" in table
    # Mathematical italic ρ, λ, k (U+1D70C, U+1D706, U+1D458): letters set in math mode.
    for symbol in ("𝜌", "𝜆", "𝑘", "⊗", "≤"):
        assert symbol in table, symbol
    assert "rho" not in table and "lambda_M" not in table and "xdot" not in table


def test_every_derivation_formula_converts_to_typst(derived_job: JobResult):
    """Each printed and derived LaTeX of the errata table converts and typesets (typst compiles it)."""
    import typst

    from lyapforce.report.math import to_typst

    forms = [t for e in derived_job.derivation.equations for t in (e.printed_latex, e.derived_latex) if t]
    assert len(forms) >= 2 * len(derived_job.derivation.equations) - 2
    source = b'#for s in json(bytes(sys.inputs.data)) [#math.equation(eval(s, mode: "math")) \\ ]\n'
    pdf = typst.compile(source, format="pdf", sys_inputs={"data": json.dumps([to_typst(t) for t in forms])})
    assert "𝜌" in _pdf_text(pdf)


@pytest.mark.parametrize(
    ("latex", "typst_math"),
    [
        (r"k_P > \rho^{2} \lambda_M", "k _(P) > rho ^(2) lambda _(M)"),
        (r"\tfrac12 \dot V", "frac( 1 , 2 ) dot( V )"),
        (r"\frac{\rho \Phi}{2} \le \infty", "frac( rho Phi , 2 ) <= infinity"),
        (r"\begin{pmatrix} a & b \\ c & d \end{pmatrix}", 'mat(delim: "(", a, b; c, d)'),
        (r"\text{diag}(0, 1/k)", '"diag" (0\\, 1 \\/ k )'),
        (r'\text{a"b\#c}', r'"a\"b\\#c"'),
        (r"\left. x \right|_{0}", "x |_(0)"),
    ],
    ids=["scripts", "tfrac-digits", "frac", "matrix", "text-comma-slash", "text-quoted", "left-dot"],
)
def test_to_typst(latex: str, typst_math: str):
    from lyapforce.report.math import to_typst

    assert re.sub(r"\s+", "", to_typst(latex)) == re.sub(r"\s+", "", typst_math)


@pytest.mark.parametrize("latex", [r"\input{x}", r"\frac{a", "a # b", r"\begin{align} a \end{align}"],
                         ids=["unknown-command", "unbalanced", "hash", "environment"])
def test_to_typst_refuses_what_it_does_not_know(latex: str):
    from lyapforce.report.math import MathConversionError, to_typst

    with pytest.raises(MathConversionError):
        to_typst(latex)


@pytest.mark.parametrize(
    ("text", "shown"),
    [
        ("prints s_n^2; the derivation gives sdot_n^2 = (n^T e)^2", "prints sₙ²; the derivation gives ṡₙ² = (nᵀ e)²"),
        ("f = 0 when n^T(x - x0) < 0", "f = 0 when nᵀ(x − x₀) < 0"),
        ("Schur complement of Q38 (Vdot <= 0)", "Schur complement of Q₃₈ (dV/dt ≤ 0)"),
        ("k_D - rho*lambda_M > k_D**2*rho/(4*k_P)", "k_D − ρ λ_M > k_D² ρ/(4 k_P)"),
        ("P40_xe(lambda_max)", "P₄₀ (ẋ, e) block at λ_M"),
        ("k*P40_s(k=5000)", "k·P₄₀ (sₙ, ṡₙ) block at k = 5000 N/m"),
        ("Q38 (x) I3", "Q₃₈ ⊗ I₃"),
    ],
    ids=["sdot", "normal-gap", "vdot", "sympy-str", "block-xe", "block-s", "kron"],
)
def test_prose(text: str, shown: str):
    from lyapforce.report.math import prose

    assert prose(text) == shown


def test_certificate_block_names_follow_m(html: str):
    from lyapforce.presentation.format import certificate_block_name
    from lyapforce.report.wording import block_description

    assert certificate_block_name("Q38 (x) I3") == "Q₃₈ ⊗ I₃"
    assert certificate_block_name("Q38 (x) I3", 6) == "Q₃₈ ⊗ I₆"
    assert block_description("Q38 (x) I3", 6) == "bound of −dV/dt (38), (ẋ, e) block ⊗ I₆ at λ_M and Φ (12×12)"
    assert block_description("P40_xe(lambda_max)", 6).endswith("B = λ_M I (12×12)")
    assert block_description("k*P40_s(k=5000)", 6).endswith("(2×2)")
    # a 3-coordinate report keeps ⊗ I₃ and 6×6
    assert "<code>Q₃₈ ⊗ I₃</code>" in html and "block ⊗ I₃ at λ_M and Φ (6×6)" in html and "⊗ I₆" not in html


def test_html_vdot_has_a_real_accent(html: str):
    """V̇ is MathML <mover> (a dot accent over V), not V followed by an invisible combining dot."""
    assert "\u0307" not in html
    sentence = html[html.index("With the bounds (28) and (37)"):html.index("hold when the following")]
    assert re.search(r"<mover><mrow><mi>V</mi></mrow><mo>&#x002D9;</mo></mover>", sentence)


# --------------------------------------------------------------------------- the envelope
@pytest.fixture(scope="module")
def envelope_job() -> tuple[JobResult, list[dict[str, str]]]:
    """The synthetic job holding a real envelope: the point-mass example's tuned gains, a 100 Hz
    force filter, each approach followed 0.5 s after its impact, confirmed either side."""
    from lyapforce.gains.envelope import envelope
    from lyapforce.gains.workflow import design
    from lyapforce.report.figures import report_figures
    from lyapforce.spec import SensorSpec

    base = load_problem(POINT_MASS)
    problem = dataclasses.replace(
        base, sensor=SensorSpec(cutoff_hz=100.0),
        simulation=dataclasses.replace(base.simulation, duration=0.5),
    )
    made = design(problem, show_progress=False)
    env = envelope(problem, design=made, confirm=True, figure=True)
    assert env.checks and env.approach.speed_max is not None  # a limit, confirmed either side
    job = dataclasses.replace(synthetic_job(), envelope=env)
    return job, report_figures(job)


def _envelope_numbers(env) -> tuple[str, str, str]:
    """The three numbers as the report prints them (None: the loop is stable at every k)."""
    kc = env.k_max_continuous
    return (
        "none: stable at every k > 0" if kc is None else fmt(kc),
        fmt(env.k_max_sampled.k_max),
        fmt(env.approach.speed_max),
    )


def test_html_envelope_section_has_the_numbers_scope_summary_and_figure(envelope_job):
    job, figures = envelope_job
    env = job.envelope
    html = render_html(job, figures=figures)
    p = _parse(html)
    for tid in ("envelope", "envelope-summary", "envelope-numbers", "envelope-checks", "fig-envelope"):
        assert tid in p.ids, f"{tid} missing"
    text = _flat_html_text(html)
    section = text[text.index("10. Envelope"):text.index("11. Versions and reproduction")]
    line = env.summary(plain=False)  # the report's number style, as the section prints it
    assert line.startswith("stable on surfaces up to ") and (
        " at T = 1 ms with a 100 Hz first-order digital (on the samples) low-pass filter; "
        "bounce-free approach on a scan of set-point speeds up to ") in line
    assert line in section
    for printed in _envelope_numbers(env):
        assert printed in section, f"{printed!r} missing from the envelope section"
    # Each number is labelled in words, not with its JSON key.
    for label in ("largest stiffness, continuous loop", f"largest stiffness, {env.loop.describe()[:-1]}: ",
                  "largest approach speed without bounce"):
        assert label in section
    for key in ("k_max_continuous", "k_max_sampled", "approach_speed_max"):
        assert key not in section, f"the JSON key {key!r} is shown to the reader"
    # Its scope: linearised, frozen, isotropic B, confirmed by nonlinear point-mass simulation.
    assert "Scope: the loop (27) linearised at the equilibrium" in section
    assert "only B = βI, β in [λ_m, λ_M]" in section and "B and k constant in time" in section
    assert "confirmed by nonlinear simulation of a point mass" in section and "both agree" in section
    for c in env.checks:
        assert fmt(c.speed) in section and fmt(c.peak_force) in section
    # The summary line sits in the summary, in the linearised group.
    summary = text[text.index("(b) The linearised loop"):text.index("(c) What the simulations showed")]
    assert "envelope: which surfaces, how fast (linearised loop, isotropic B = βI" in summary
    assert line in summary
    # The figure is the envelope's, inline, and one more than without it.
    import xml.etree.ElementTree as ET

    fig = html[html.index('<figure id="fig-envelope">'):]
    ET.fromstring(re.search(r"<svg\b.*?</svg>", fig, flags=re.DOTALL).group(0))
    assert len(re.findall(r"<svg\b", html)) == 4  # contact, unplanned, region, envelope
    sims = html[html.index('<section id="simulations">'):html.index('<section id="region">')]
    assert "fig-envelope" not in sims  # not drawn among the simulations


def test_pdf_envelope_section_has_the_numbers_scope_summary_and_figure(envelope_job):
    job, figures = envelope_job
    env = job.envelope
    pdf = render_pdf(job, figures=figures)
    # Lines may break after "/" or a hyphen ("N/ m", "bounce- free" once the break is a space).
    text = re.sub(r"([/-]) ", r"\1", re.sub(r"\s+", " ", _pdf_text(pdf)))
    section = text[text.rindex("Envelope Conditions (41)–(43)"):text.rindex("Versions and reproduction")]
    line = env.summary(plain=False)  # the report's number style
    assert line in section
    summary = text[text.index("(b) The linearised loop"):text.index("(c) What the simulations showed")]
    assert line in summary
    for printed in _envelope_numbers(env):
        assert printed in section, f"{printed!r} missing from the PDF's envelope section"
    assert "confirmed by nonlinear simulation of a point mass" in section and "both agree" in section
    assert "only B = βI, β in [λ_m, λ_M]" in section
    for label in ("largest stiffness, continuous loop", "largest approach speed without bounce"):
        assert label in section
    for key in ("k_max_continuous", "k_max_sampled", "approach_speed_max"):
        assert key not in section, f"the JSON key {key!r} is shown to the reader"
    assert "Peak normal force (left) and overshoot ratio" in section  # the figure's caption
    assert re.search(r"Figure \d+: Peak normal force \(left\)", section)  # typeset as a figure
    # The figure typst embeds is the envelope's SVG, the one the HTML inlines.
    inputs = typst_inputs(job, figures)
    assert inputs["fig_envelope"] == next(f["svg"] for f in figures if f["id"] == "envelope")
    assert "envelope" in [f["id"] for f in json.loads(inputs["data"])["figures"]]


def _longest_one_word_run(lines: list[str]) -> int:
    """The most consecutive lines that hold a single word (a column squeezed to one word a line)."""
    best = run = 0
    for line in lines:
        run = run + 1 if len(line.split()) == 1 else 0
        best = max(best, run)
    return best


def _lines_spanned(text: str, sentence: str, limit: int = 80) -> int | None:
    """The fewest consecutive lines of ``text`` whose joined words hold ``sentence`` (None: none)."""
    lines = text.splitlines()
    best = None
    for i in range(len(lines)):
        for j in range(i + 1, min(i + limit, len(lines)) + 1):
            if sentence in re.sub(r"([/-]) ", r"\1", re.sub(r"\s+", " ", " ".join(lines[i:j]))):
                best = j - i if best is None else min(best, j - i)
                break
    return best


def test_pdf_label_value_tables_give_long_text_a_wide_column(envelope_job):
    """The summary's, the beyond-the-paper and the envelope's label/value tables wrap long labels
    and values in columns of sensible width: a long value is never set one word a line (as an
    `auto` label column with long labels once squeezed it). Lines come from pypdf's extraction,
    one per typeset line."""
    job, figures = envelope_job
    text = _pdf_text(render_pdf(job, figures=figures))
    sections = {
        "summary": text[text.index("(a) The theorem"):text.index("(c) What the simulations showed")],
        "beyond": text[text.index("Beyond the paper"):text.rindex("Envelope\nConditions")],
        "envelope": text[text.rindex("Envelope\nConditions"):text.rindex("Versions and reproduction")],
    }
    for name, section in sections.items():
        lines = section.splitlines()
        # Before the fix: runs of 26, 13 and 12 one-word lines; a formula or a short value
        # alone on its line gives 1 or 2.
        assert _longest_one_word_run(lines) <= 3, f"{name}: a column set one word a line"
        single = sum(len(line.split()) == 1 for line in lines)
        assert single <= 0.15 * len(lines), f"{name}: {single} of {len(lines)} lines hold one word"
    # The envelope's one-line verdict (23 words), a value in summary (b): a few lines, not 26.
    line = job.envelope.summary(plain=False)  # the report's number style
    assert len(line.split()) > 15
    assert _lines_spanned(sections["summary"], line) <= 3


def test_report_without_envelope_says_so(job: JobResult):
    assert job.envelope is None
    html = _flat_html_text(render_html(job))
    assert "The envelope was not computed (the notes in section 11 say why)." in html
    text = re.sub(r"\s+", " ", _pdf_text(render_pdf(job)))
    assert "The envelope was not computed" in text


def test_report_names_the_ik_branch_of_the_simulations_and_of_each_bound():
    """The simulations section, the summary and report.json say which IK branch the runs used
    (the branch of the worst λ_M for "worst"); the plant-bounds table names each extreme's."""
    from lyapforce.spec import Workspace

    base = synthetic_job()
    ws = Workspace((0.3, -0.1, 0.0), (0.5, 0.1, 0.2), 0.05, "worst")
    result = dataclasses.replace(
        base.design.bounds.result,
        lambda_min_at=BoundsExtremum(2.0, x=(0.3, 0.1, 0.0), q=(0.1, 0.2, 0.3), branch="left_up"),
        lambda_max_at=BoundsExtremum(6.0, x=(0.5, 0.0, 0.2), q=(0.4, 0.5, 0.6), branch="right_down"),
    )
    design = dataclasses.replace(base.design, bounds=dataclasses.replace(base.design.bounds, result=result))
    job = dataclasses.replace(base, problem=dataclasses.replace(base.problem, workspace=ws), design=design,
                              simulation_branch="right_down")
    text = _flat_html_text(render_html(job))
    summary = text[text.index("(c) What the simulations showed"):text.index("2. Problem")]
    assert ("IK branch the simulations and the campaign ran on right_down (the branch of the largest "
            "λ_M over the box; workspace branch \"worst\")") in summary
    sims = text[text.index("7. Simulations"):]
    assert "IK branch of every run and of the campaign: right_down (the branch of the largest λ_M" in sims
    bounds = text[text.index("3. Plant bounds"):text.index("4. ")]
    assert "IK branch" in bounds and "left_up" in bounds and "right_down" in bounds
    pdf_text = re.sub(r"\s+", " ", _pdf_text(render_pdf(job)))
    assert "IK branch of every run and of the campaign: right_down" in pdf_text
    assert "left_up" in pdf_text
    doc = job_document(job)
    assert {s["branch"] for s in doc["simulations"]} == {"right_down"}
    assert doc["campaign"]["branch"] == "right_down"
    assert doc["bounds"]["lambda_max_at"]["branch"] == "right_down"
    # a named workspace branch is said to be the workspace's
    named = dataclasses.replace(job, problem=dataclasses.replace(job.problem, workspace=dataclasses.replace(
        ws, branch="left_up")), simulation_branch="left_up")
    assert "IK branch the simulations and the campaign ran on left_up (the workspace's branch)" in (
        _flat_html_text(render_html(named)))


def test_pdf_certificate_table_is_not_set_one_word_a_line(job: JobResult):
    """Issue 24: the certificate table of the PDF wrapped its description one word a line (its
    `auto` name column took the width). Lines come from pypdf's extraction, one per typeset line."""
    text = _pdf_text(render_pdf(job))
    i = text.index("Each matrix")
    lines = text[i:text.index("Simulations", i)].splitlines()
    assert _longest_one_word_run(lines) <= 1
    assert sum(len(line.split()) == 1 for line in lines) <= 0.15 * len(lines)
    # each block's description stays on at most two lines
    desc = "P (40), (ẋ, e) block at the worst-case inertia B = λ_M I (6×6)"
    assert _lines_spanned("\n".join(lines), desc) <= 2


def test_report_json_gains_the_rates_and_the_spectral_radius_the_terminal_prints():
    from lyapforce.export.report_json import job_document, job_document_schema

    schema = job_document_schema()
    margins = schema["properties"]["margins"]["properties"]
    assert {"force_rate_max", "decay_rate", "decay_rate_samples"} <= set(margins)
    sp = schema["properties"]["linearised"]["anyOf"][0] if "anyOf" in schema["properties"]["linearised"] \
        else schema["properties"]["linearised"]
    assert {"spectral_radius", "digital_loop"} <= set(sp["properties"]["sample_period"]["properties"])
    doc = job_document(synthetic_job())
    assert "force_rate_max" in doc["margins"] and "decay_rate_samples" in doc["margins"]


def test_report_json_envelope_names_the_loop_of_the_other_digital_figures(envelope_job):
    """k_max_sampled and the approach speed in report.json carry the loop they are of, the same
    one the sample-period figures carry (issue 24: every digital figure names the same loop)."""
    import jsonschema

    from lyapforce.export.report_json import job_document_schema

    job, _ = envelope_job
    doc = job_document(job)
    loop = doc["envelope"]["digital_loop"]
    assert loop == job.envelope.loop.document()
    assert loop["description"].startswith("digital loop: ZOH at T = 1 ms")
    if doc["linearised"] is not None and doc["linearised"]["sample_period"]["digital_loop"] is not None:
        assert doc["linearised"]["sample_period"]["digital_loop"]["description"] == loop["description"]
    jsonschema.validate(json.loads(json.dumps(doc)), job_document_schema())


def test_simulations_section_names_the_digital_loop_they_ran():
    """Issue 24: the simulations are a digital figure too; their section names the loop in the
    one sentence the sample-period and envelope figures use (HTML and PDF)."""
    from lyapforce.analysis.digital_loop import DigitalLoop
    from lyapforce.job import run_job

    problem = load_problem(Path(__file__).resolve().parents[1] / "examples" / "ur5_sensor.toml")
    job = run_job(problem, show_progress=False, quick=True)
    sentence = DigitalLoop.from_problem(problem).describe()
    assert job.beyond.digital_loop.describe() == sentence
    text = _flat_html_text(render_html(job))
    sims = text[text.index("7. Simulations"):text.index("8. ")]
    assert f"Each run's {sentence}" in sims
    pdf = " ".join(_pdf_text(render_pdf(job)).split())
    assert "Each run's digital loop: ZOH at T = 1 ms (1000 Hz)" in pdf


# --------------------------------------------------------------------------- the design's sentences
def _tuned_job(job: JobResult, status_counts: dict[str, int]) -> JobResult:
    """``job`` as if its gains had been tuned with solves ending as ``status_counts`` (and its
    bounds computed for an arm, σ_min(J) = 0.06118 m/rad)."""
    import types

    from lyapforce.gains.synthesis import SolveStats

    stats = SolveStats(solver="CLARABEL", status="optimal", solves=sum(status_counts.values()), inaccurate=0,
                       failures=0, solver_time=0.2, wall_time=0.33, status_counts=status_counts)
    tuned = types.SimpleNamespace(stats=stats, objective="the fastest certified force rate", active_limits=(),
                                  force_rate_max=5.0, decay_rate=None)
    d = job.design
    bounds = dataclasses.replace(d.bounds, result=dataclasses.replace(d.bounds.result, sigma_min_J=0.06118))
    design = dataclasses.replace(d, tuned=tuned, bounds=bounds, sample_period=SamplePeriodStatus.CONTINUOUS,
                                 sampled=None)
    return dataclasses.replace(job, design=design)


def test_report_solver_line_is_the_terminals_in_words(job: JobResult):
    counts = {"infeasible": 13, "optimal": 39, "user_limit": 1}
    text = _flat_html_text(render_html(_tuned_job(job, counts)))
    assert ("Solver: CLARABEL; 53 SDP solves: 39 solved, 13 proved infeasible, 1 stopped at its iteration or "
            'time limit (treated as "no certified design there"); the last solved, in 0.33 s.') in text
    assert "status optimal" not in text and "user_limit" not in text and "0 inaccurate, 0 failed" not in text
    # solves that all answered are not said to be treated as anything
    text = _flat_html_text(render_html(_tuned_job(job, {"infeasible": 14, "optimal": 39})))
    assert "Solver: CLARABEL; 53 SDP solves: 39 solved, 14 proved infeasible; the last solved, in 0.33 s." in text
    assert "treated as" not in text


def test_report_design_and_bounds_sentences_read_cleanly(job: JobResult):
    tuned = _tuned_job(job, {"optimal": 2})
    text = _flat_html_text(render_html(tuned))
    assert ("Digital controller: The controller is continuous (simulation.sample_period = 0): "
            "no sampled-data constraint.") in text
    assert "constraint.." not in text and ".." not in text.replace("...", "")
    assert "over the workspace 0.06118 m/rad" in text
    pdf = re.sub(r"\s+", " ", _pdf_text(render_pdf(tuned)))
    assert "no sampled-data constraint." in pdf and "constraint.." not in pdf
    assert "0.06118 m/rad" in pdf

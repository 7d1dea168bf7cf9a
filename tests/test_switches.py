"""The switches of a simulation are enumerations whose values are the strings callers pass.

``Controller``, ``Scenario`` and ``Engine`` (:mod:`lyapforce.status`) are ``StrEnum``s: the
validation constants of :func:`lyapforce.simulation.simulate.simulate` are their members, a
plain string equals its member (so ``controller="paper"`` keeps working), every member says
what it means, and the CLI's help for ``--controller`` and ``--scenario`` is that text.
"""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from lyapforce.cli import app
from lyapforce.simulation import campaign
from lyapforce.simulation.simulate import CONTROLLERS, ENGINES, SCENARIOS
from lyapforce.status import Controller, Engine, Scenario


def test_values_and_order_are_the_strings_of_before() -> None:
    assert list(CONTROLLERS) == ["paper", "full"]
    assert list(SCENARIOS) == ["contact", "unplanned", "setpoint"]
    assert list(ENGINES) == ["auto", "compiled", "python"]
    assert "paper" == Controller.PAPER and Controller("full") is Controller.FULL
    assert "unplanned" in SCENARIOS and "bogus" not in SCENARIOS
    assert json.dumps({"c": Controller.PAPER, "s": Scenario.SETPOINT}) == '{"c": "paper", "s": "setpoint"}'
    assert f"{Engine.COMPILED}" == "compiled"
    with pytest.raises(ValueError):
        Scenario("Contact")  # case matters, as the strings did


@pytest.mark.parametrize("enum", [Controller, Scenario, Engine])
def test_every_member_says_what_it_means(enum: type) -> None:
    texts = [m.describe() for m in enum]
    assert all(t and t != m.value for t, m in zip(texts, enum, strict=True))
    assert len(set(texts)) == len(texts)
    assert enum.choices_text() == "; ".join(f"{m.value}: {m.meaning}" for m in enum)


def test_campaign_defaults_are_members() -> None:
    opts = campaign.CampaignOptions()
    assert opts.scenario is Scenario.UNPLANNED and opts.controller is Controller.PAPER
    assert opts.scenario == "unplanned" and opts.controller == "paper"


@pytest.mark.parametrize("command", ["simulate", "campaign"])
def test_cli_help_reads_the_meanings(command: str) -> None:
    out = CliRunner().invoke(app, [command, "--help"], env={"COLUMNS": "400", "TERM": "dumb"})
    assert out.exit_code == 0, out.output
    text = " ".join(out.output.split())
    for m in (*Controller, *Scenario):
        assert f"{m.value}: {m.meaning}" in text


@pytest.mark.parametrize(("flag", "value", "name"), [("--controller", "pd", "controller"),
                                                     ("--scenario", "free", "scenario")])
def test_an_unknown_switch_names_the_choices(flag: str, value: str, name: str) -> None:
    out = CliRunner().invoke(app, ["simulate", flag, value, "--duration", "0.01"])
    assert out.exit_code == 2, out.output
    choices = CONTROLLERS if name == "controller" else SCENARIOS
    assert value in out.output and all(c in out.output for c in choices)


# --------------------------------------------------------------------------- typed switches
from lyapforce.errors import SpecError  # noqa: E402
from lyapforce.runtime.cache import cache_key  # noqa: E402
from lyapforce.simulation.arm6 import Arm6RunOptions  # noqa: E402
from lyapforce.simulation.simulate import SimulationOptions  # noqa: E402
from lyapforce.spec import (  # noqa: E402
    ControllerSpec,
    IntegralVariant,
    SensorFilter,
    SensorSpec,
    load_problem,
    problem_from_dict,
    to_dict,
)

POINT = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples" / "point_mass.toml"


@pytest.mark.parametrize(("made", "field", "expected"), [
    (lambda: ControllerSpec(integral="clamped", integral_limit=2.0), "integral", IntegralVariant.CLAMPED),
    (lambda: ControllerSpec(integral="in_contact"), "integral", IntegralVariant.IN_CONTACT),
    (lambda: ControllerSpec(), "integral", IntegralVariant.ALWAYS),
    (lambda: SensorSpec(filter="analog", cutoff_hz=50.0), "filter", SensorFilter.ANALOG),
    (lambda: SensorSpec(), "filter", SensorFilter.DIGITAL),
    (lambda: SimulationOptions(controller="full"), "controller", Controller.FULL),
    (lambda: SimulationOptions(scenario="setpoint"), "scenario", Scenario.SETPOINT),
    (lambda: SimulationOptions(engine="python"), "engine", Engine.PYTHON),
    (lambda: campaign.CampaignOptions(scenario="contact", controller="full"), "scenario", Scenario.CONTACT),
    (lambda: campaign.CampaignOptions(controller="full"), "controller", Controller.FULL),
    (lambda: Arm6RunOptions(scenario="unplanned"), "scenario", Scenario.UNPLANNED),
    (lambda: Arm6RunOptions(engine="compiled"), "engine", Engine.COMPILED),
], ids=["integral-clamped", "integral-in-contact", "integral-default", "filter-analog", "filter-default",
        "sim-controller", "sim-scenario", "sim-engine", "campaign-scenario", "campaign-controller",
        "arm6-scenario", "arm6-engine"])
def test_a_switch_given_as_a_string_is_its_member(made, field: str, expected) -> None:  # noqa: ANN001
    value = getattr(made(), field)
    assert value is expected and type(value) is type(expected)


@pytest.mark.parametrize(("made", "field", "message"), [
    (lambda: ControllerSpec(integral="windup"), "controller.integral",
     "unknown variant 'windup'; choose one of always, in_contact, clamped."),
    (lambda: SensorSpec(filter="optical"), "sensor.filter", "unknown filter 'optical'; choose one of digital, analog"),
    (lambda: SimulationOptions(controller="pd"), "controller", "unknown controller 'pd'; choose one of paper, full."),
    (lambda: SimulationOptions(scenario="free"), "scenario",
     "unknown scenario 'free'; choose one of contact, unplanned, setpoint."),
    (lambda: SimulationOptions(engine="gpu"), "engine", "unknown engine 'gpu'; choose one of auto, compiled, python."),
    (lambda: campaign.CampaignOptions(controller=3), "controller", "unknown controller 3; choose one of paper, full."),
    # the 6-joint run offers two of the three scenarios: a member outside them is named by its string
    (lambda: Arm6RunOptions(scenario=Scenario.SETPOINT), "scenario",
     "unknown scenario 'setpoint'; choose one of contact, unplanned."),
], ids=["integral", "filter", "controller", "scenario", "engine", "campaign-not-text", "arm6-setpoint"])
def test_an_unknown_switch_is_refused_naming_the_field(made, field: str, message: str) -> None:  # noqa: ANN001
    with pytest.raises(SpecError) as info:
        made()
    assert info.value.field == field
    assert message in info.value.message
    assert "<" not in info.value.message and "Scenario." not in info.value.message  # no internal names


def test_documents_hold_the_same_strings(tmp_path) -> None:  # noqa: ANN001
    """A problem with switches set: its document, its round trip, its cache key and what
    ``validate --json`` prints hold the strings, exactly as a problem built from plain strings."""
    text = POINT.read_text(encoding="utf-8") + (
        '\n[controller]\nintegral = "clamped"\nintegral_limit = 3.0\n'
        '\n[sensor]\nfilter = "analog"\ncutoff_hz = 50.0\n'
    )
    path = tmp_path / "switches.toml"
    path.write_text(text, encoding="utf-8")
    prob = load_problem(path)
    assert prob.controller.integral is IntegralVariant.CLAMPED and prob.sensor.filter is SensorFilter.ANALOG
    doc = to_dict(prob)
    assert doc["controller"]["integral"] == "clamped" and type(doc["controller"]["integral"]) is str
    assert doc["sensor"]["filter"] == "analog" and type(doc["sensor"]["filter"]) is str
    # the tables round-trip through their documents, and the file through the strict loader
    assert ControllerSpec(**doc["controller"]) == prob.controller and SensorSpec(**doc["sensor"]) == prob.sensor
    import tomllib

    assert problem_from_dict({**tomllib.loads(text), "name": prob.name}) == prob
    plain = json.loads(json.dumps(doc))
    assert cache_key(doc) == cache_key(plain)
    out = CliRunner().invoke(app, ["validate", str(path), "--json"])
    assert out.exit_code == 0, out.output
    printed = json.loads(out.stdout)
    assert printed["controller"]["integral"] == "clamped" and printed["sensor"]["filter"] == "analog"
    assert '"integral": "clamped"' in out.stdout and "IntegralVariant" not in out.stdout

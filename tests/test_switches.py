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

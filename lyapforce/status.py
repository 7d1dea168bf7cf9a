"""Kinds and statuses: enumerations whose text says what they mean and what to try.

Each member is a ``str`` (:class:`enum.StrEnum`), so JSON and templates show its short value
(``"given"``, ``"sampled estimate"``); :meth:`Described.describe` gives the sentence a person
can act on, in the manner of diffrax's ``RESULTS`` and cvxpy's status handling. This module
imports nothing from the package, so every layer may use it.
"""

from __future__ import annotations

from enum import StrEnum

__all__ = ["Described", "BoundsKind", "GainSource", "Verdict", "SamplePeriodStatus"]


class Described(StrEnum):
    """A str-valued enumeration whose members carry a meaning and a hint.

    Members are declared as ``NAME = (value, meaning, hint)``; ``hint`` may be ``""``.
    """

    meaning: str
    hint: str

    def __new__(cls, value: str, meaning: str = "", hint: str = "") -> Described:
        obj = str.__new__(cls, value)
        obj._value_ = value
        obj.meaning = meaning
        obj.hint = hint
        return obj

    def describe(self) -> str:
        """What the member means and, where there is one, what to try.

        Returns
        -------
        str
        """
        return self.meaning if not self.hint else f"{self.meaning} {self.hint}"


class BoundsKind(Described):
    """How the plant bounds λ_m, λ_M, Φ of (28), (37) were obtained."""

    GIVEN = (
        "given",
        "Raw bounds given in the problem file's [bounds] table: the certificate holds for the "
        "robot only as far as its true λ_m, λ_M and Φ lie within them.",
        "To compute them from an arm model instead, drop [bounds] and give [robot] and [workspace].",
    )
    SAMPLED = (
        "sampled estimate",
        "Bounds found by sampling the workspace and refining locally: an estimate, not a proof. "
        "The certificate holds for the robot only if its true λ_m, λ_M and Φ lie within them, "
        "and the true extremes may lie slightly beyond the values found.",
        "Keep a margin: design.robustness_min > 1 certifies the gains for λ_M and Φ that much larger.",
    )
    GUARANTEED = (
        "guaranteed",
        "Bounds proved in closed form over the workspace.",
        "",
    )

    @property
    def proved(self) -> bool:
        """Whether the bounds are given or proved (not an estimate)."""
        return self is not BoundsKind.SAMPLED


class GainSource(Described):
    """Where the gains of a design come from."""

    GIVEN = (
        "given",
        "Gains given by the caller (command-line flags or the gains argument): checked against "
        "the bounds, not designed.",
        "If they are not certified, `lyapforce repair` finds the nearest certified gains.",
    )
    PROBLEM = (
        "problem",
        "Gains given in the problem file's [gains] table: checked against the bounds, not designed.",
        "If they are not certified, `lyapforce repair` finds the nearest certified gains; drop "
        "[gains] to have them designed.",
    )
    TUNED = (
        "tuned",
        "Gains designed by lyapforce (tune) for the problem's bounds, gain limits and stiffness "
        "range: maximal force-loop rate, then dissipation margin.",
        "",
    )

    @property
    def origin(self) -> str:
        """A short phrase for reports, e.g. ``"given in the problem file"``."""
        return {
            GainSource.GIVEN: "given on the command line",
            GainSource.PROBLEM: "given in the problem file",
            GainSource.TUNED: "tuned by lyapforce (tune)",
        }[self]


class Verdict(Described):
    """The verdict of the numeric certificate (conditions (41)–(43) and the matrices (38), (40))."""

    CERTIFIED = (
        "certified",
        "Conditions (41)-(43) hold for some ρ and the numeric re-check of P (40) and of the "
        "bound (38) passes: the paper's theorem applies to the nonlinear loop under the stated "
        "bounds (locally: within the error ball over which Φ holds).",
        "",
    )
    NOT_CERTIFIED = (
        "not certified",
        "No ρ satisfies (41)-(43) for these gains and bounds, or the re-check of the certificate "
        "failed: the paper's proof does not cover them (the loop may still be stable).",
        "Run `lyapforce repair` with these gains for the nearest certified set, or `lyapforce "
        "tune` to design certified gains.",
    )


class SamplePeriodStatus(Described):
    """What the design says about the controller's sample period T (``simulation.sample_period``)."""

    CONTINUOUS = (
        "continuous",
        "The controller is continuous (simulation.sample_period = 0): no sampled-data constraint.",
        "",
    )
    IGNORED = (
        "ignored",
        "Designed for continuous time although the controller runs at period T: the sampled-data "
        "loop was not checked.",
        "Drop --continuous (or pass sample_period=True) to require stability at T.",
    )
    MET = (
        "met",
        "The sampled-data loop (zero-order hold) at T is stable over the checked (B, k) vertices.",
        "",
    )
    MET_KF_CAPPED = (
        "met, k_F capped",
        "The sampled-data loop at T is stable after the k_F ceiling was lowered and the gains "
        "designed again.",
        "A faster controller (smaller simulation.sample_period) allows a larger k_F.",
    )
    VIOLATED = (
        "violated",
        "The sampled-data loop at T is unstable for these gains: the continuous-time "
        "certificate does not carry over to the digital controller.",
        "Lower simulation.sample_period, lower k_F or raise k_D; `lyapforce tune` designs with "
        "T as a constraint.",
    )

    @property
    def ok(self) -> bool:
        """Whether the gains may run at T (met, or no constraint asked for)."""
        return self is not SamplePeriodStatus.VIOLATED

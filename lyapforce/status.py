"""Kinds and statuses: enumerations whose text says what they mean and what to try.

Each member is a ``str`` (:class:`enum.StrEnum`), so JSON and templates show its short value
(``"given"``, ``"sampled estimate"``); :meth:`Described.describe` gives the sentence a person
can act on, in the manner of diffrax's ``RESULTS`` and cvxpy's status handling. This module
imports nothing from the package, so every layer may use it.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from enum import StrEnum

__all__ = [
    "EnvelopeStatus",
    "Controller",
    "Scenario",
    "Engine",
    "ErrorKind",
    "solver_status_text",
    "solve_counts_text",
    "ANSWERED_SOLVER_STATUSES",

    "Described",
    "BoundsKind",
    "GainSource",
    "Verdict",
    "SamplePeriodStatus",
    "Loop",
    "InertiaSet",
    "Parameters",
    "TimeModel",
    "Evidence",
    "ScopeGroup",
    "Scope",
    "theorem_scope",
    "LINEAR_EXACT_ISOTROPIC",
    "LINEAR_SEARCH_ANY_SPD",
    "POLYTOPIC_ISOTROPIC",
    "POLYTOPIC_ALIGNED",
    "SAMPLED_DATA_ISOTROPIC",
    "SIMULATED",
    "ENVELOPE_ISOTROPIC",
]


#: Words for the conic solvers' status codes (cvxpy's names, which Clarabel's are mapped to), for
#: text output and messages; JSON documents keep the codes.
SOLVER_STATUS_TEXT = {
    "optimal": "solved",
    "optimal_inaccurate": "solved to reduced accuracy",
    "infeasible": "proved infeasible",
    "infeasible_inaccurate": "infeasible to reduced accuracy",
    "unbounded": "unbounded",
    "unbounded_inaccurate": "unbounded to reduced accuracy",
    "user_limit": "stopped at its iteration or time limit",
    "solver_error": "failed inside the solver",
}


#: The statuses that answer the question a solve asks: a solution or a proof of infeasibility
#: (to reduced accuracy or not). A design treats any other one in a bisection or sweep as "no
#: certified design there", and any other one where it decides the outcome as an error.
ANSWERED_SOLVER_STATUSES = ("optimal", "optimal_inaccurate", "infeasible", "infeasible_inaccurate")


def solver_status_text(status: str) -> str:
    """Words for a solver status code.

    Parameters
    ----------
    status : str
        A conic solver's status as cvxpy names it (``"optimal"``, ``"user_limit"``, …).

    Returns
    -------
    str
        E.g. "stopped at its iteration or time limit" for ``"user_limit"``; an unknown code is
        returned as given, quoted.
    """
    return SOLVER_STATUS_TEXT.get(status, repr(status))


def solve_counts_text(counts: dict[str, int]) -> str:
    """How many solves ended with each status, count first, in words:
    ``"39 solved, 14 proved infeasible"``.

    Parameters
    ----------
    counts : dict of str to int
        Solves by status code (``SolveStats.status_counts``).

    Returns
    -------
    str
        The statuses in the order of :data:`SOLVER_STATUS_TEXT` (solved first), unknown codes
        last; ``""`` when ``counts`` is empty.
    """
    order = {code: i for i, code in enumerate(SOLVER_STATUS_TEXT)}
    codes = sorted(counts, key=lambda c: (order.get(c, len(order)), c))
    return ", ".join(f"{counts[c]} {solver_status_text(c)}" for c in codes)


#: The sampled estimate's hint to prove the bounds (3-coordinate problems) …
PROVEN_HINT = '; or prove the bounds: workspace.method = "proven" (`lyapforce bounds --proof`)'
#: … and what a 6-DOF problem is told instead (its problem file cannot use proven bounds yet).
PROVEN_HINT_6DOF = ("; proven 6-DOF bounds (`lyapforce bounds --dof 6 --proof`) reach small pose boxes only, "
                    "and a 6-DOF problem file cannot use them yet")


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

    @classmethod
    def choices_text(cls) -> str:
        """Every member with its meaning, ``"a: …; b: …"``, for a flag's help.

        Returns
        -------
        str
        """
        return "; ".join(f"{m.value}: {m.meaning}" for m in cls)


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
        "For a margin: design.robustness_min > 1 in the problem file (default 1.5; `lyapforce "
        "repair --robustness`) certifies the gains for λ_M and Φ that much larger, and `lyapforce "
        "bounds --safety-factor` inflates the estimate itself; or prove the bounds: "
        "workspace.method = \"proven\" (`lyapforce bounds --proof`).",
    )
    GUARANTEED = (
        "guaranteed",
        "Bounds exact in closed form over the workspace (the analytic point model): the "
        "certificate holds for that model over the whole box.",
        "",
    )
    PROVEN = (
        "proven",
        "Bounds proved by branch and bound in validated (outward-rounded ball) arithmetic: "
        "λ_m ≤ eig B(x) ≤ λ_M and Φ ≥ ‖Σ e_i ∂B/∂x_i‖ for every point x of the workspace box "
        "and ‖e‖ ≤ e_max, on the IK branch(es) named, for the arm model. No proven number rests "
        "on a sample, and that every point of the box is reachable on the branch is proved too "
        "(the joint box's faces map outside the workspace, J is proved nonsingular wherever "
        "the workspace's preimage lies, and one solution maps inside: the forward kinematics "
        "is then onto). What is assumed is the meaning of a branch, \"a continuous IK "
        "solution over the box\". The certificate then holds for the arm over the box, "
        "while ‖x − x∞‖ ≤ e_max stays inside it.",
        "",
    )

    @property
    def proved(self) -> bool:
        """Whether the bounds are given, exact or proven (not an estimate)."""
        return self is not BoundsKind.SAMPLED

    def describe_for(self, six_dof: bool = False) -> str:
        """:meth:`describe` for a 3-coordinate or a 6-DOF problem: a 6-DOF problem cannot use
        ``workspace.method = "proven"``, so its hint names the command that proves 6-DOF bounds,
        on small pose boxes only, instead.

        Parameters
        ----------
        six_dof : bool
            The problem is 6-DOF (``[robot] dof = 6``).

        Returns
        -------
        str
        """
        text = self.describe()
        return text.replace(PROVEN_HINT, PROVEN_HINT_6DOF) if six_dof else text

    @property
    def scope_phrase(self) -> str:
        """How a verdict resting on bounds of this kind names them, e.g. ``"for the bounds given"``."""
        return {
            BoundsKind.GIVEN: "for the bounds given",
            BoundsKind.SAMPLED: "for bounds that are a sampled estimate",
            BoundsKind.GUARANTEED: "for bounds proved over the workspace (exact, closed form)",
            BoundsKind.PROVEN: "for bounds proven over the workspace box (validated arithmetic)",
        }[self]

    @property
    def assumption(self) -> str:
        """The bounds premise as a report's list of assumptions states it."""
        return {
            BoundsKind.GIVEN: "bounds given in the problem (taken as true)",
            BoundsKind.SAMPLED: "bounds a sampled estimate over the workspace (not proved)",
            BoundsKind.GUARANTEED: "bounds exact in closed form over the workspace",
            BoundsKind.PROVEN: "bounds proven over the workspace box on the IK branch(es) "
                               "(validated arithmetic; a branch is a continuous IK solution)",
        }[self]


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
        "The sampled-data loop (zero-order hold) at T, with the problem's sensor chain and "
        "computation delay, loses no stability on the first-loss scan in k over [k_min, k_max] "
        "(that of k_max_sampled): a scan, not a proof for every (β, k).",
        "",
    )
    MET_KF_CAPPED = (
        "met, k_F capped",
        "The sampled-data loop at T is stable after gain ceilings were lowered (k_F, or k_D and "
        "k_I) and the gains designed again.",
        "A faster controller (smaller simulation.sample_period) allows larger gains.",
    )
    VIOLATED = (
        "violated",
        "The sampled-data loop at T is unstable for these gains: the continuous-time "
        "certificate does not carry over to the digital controller.",
        "Lower simulation.sample_period, or let `lyapforce tune` design with T as a constraint "
        "(it lowers k_F, or k_D and k_I when a light inertia at a slow T needs less damping).",
    )

    @property
    def ok(self) -> bool:
        """Whether the gains may run at T (met, or no constraint asked for)."""
        return self is not SamplePeriodStatus.VIOLATED


# --------------------------------------------------------------------------- scope of a verdict
class Loop(Described):
    """Which closed loop a result is about."""

    NONLINEAR = ("nonlinear", "the nonlinear closed loop (26) of the arm in contact")
    LINEARISED = (
        "linearised",
        "the loop (27) linearised at the equilibrium (12)–(13), constant B, no Coriolis term",
    )


class InertiaSet(Described):
    """Which operational-space inertias B a result covers."""

    BOUNDS = (
        "bounds",
        "every B(x) along the motion with λ_m I ⪯ B(x) ⪯ λ_M I (37) and its derivative bounded by "
        "Φ (28) over ‖e‖ ≤ e_max",
    )
    ISOTROPIC = ("isotropic", "only B = βI, β in [λ_m, λ_M] (an isotropic arm)")
    ALIGNED = (
        "aligned",
        "only B diagonal in the plane frame (p₁, p₂, n) of (7), eigenvalues in [λ_m, λ_M]",
    )
    ANY_SPD = ("any SPD", "any symmetric B with λ_m I ⪯ B ⪯ λ_M I, in any orientation")
    ROBOT = ("robot", "the robot model's own B(x) along each simulated motion")


class Parameters(Described):
    """Whether B and k may change while the loop runs."""

    FROZEN = (
        "frozen",
        "B and k constant in time (not valid for B, k that vary along the motion: periodic "
        "switching between values it covers can destabilise the loop)",
    )
    VARYING = ("varying", "B = B(x) varies along the motion as the bounds allow; k constant")


class TimeModel(Described):
    """Continuous-time controller or a digital one."""

    CONTINUOUS = ("continuous", "continuous-time controller")
    SAMPLED = ("sampled", "digital controller: zero-order hold at period T")


class Evidence(Described):
    """How strong a result is."""

    PROVEN = ("proven", "proved: a certificate re-checked numerically")
    NOT_PROVED = (
        "not proved",
        "checked, nothing proved: conditions (41)-(43) and the numeric re-check of the "
        "certificate were evaluated and fail",
    )
    EXACT = ("exact", "exact: a closed-form test")
    SEARCH = ("sampled search", "a search over samples of the set, not a proof")
    SIMULATED = ("simulated", "observed in simulation of particular runs, not a proof")


class ScopeGroup(Described):
    """The three groups a report sorts its statements into."""

    THEOREM = (
        "theorem",
        "The paper's theorem for the nonlinear loop under the stated bounds (conditions "
        "(41)–(43), re-checked).",
    )
    LINEARISED = (
        "linearised",
        "Results for the linearised loop, each for the inertias and stiffnesses it names, with B "
        "and k frozen in time: not a certificate for the robot's nonlinear motion.",
    )
    SIMULATION = ("simulation", "What the simulations showed (evidence, not proof).")


@dataclass(frozen=True)
class Scope:
    """What a verdict covers: loop, inertias, time variation, controller timing, contact.

    Parameters
    ----------
    loop : Loop
        Nonlinear loop (26) or its linearisation (27).
    inertia : InertiaSet
        The set of B the result holds for.
    parameters : Parameters
        Whether B and k may vary in time.
    time : TimeModel
        Continuous or sampled-data controller.
    evidence : Evidence
        Proof, exact test, sampled search or simulation.
    bounds : BoundsKind, optional
        How the bounds the result rests on were obtained (theorem results).
    contact : str
        The contact assumption: ``"permanent"`` (the plane never releases the arm) or
        ``"as simulated"``.
    """

    loop: Loop
    inertia: InertiaSet
    parameters: Parameters
    time: TimeModel
    evidence: Evidence
    bounds: BoundsKind | None = None
    contact: str = "permanent"

    @property
    def group(self) -> ScopeGroup:
        """The report group of the result: theorem, linearised or simulation."""
        if self.evidence is Evidence.SIMULATED:
            return ScopeGroup.SIMULATION
        return ScopeGroup.THEOREM if self.loop is Loop.NONLINEAR else ScopeGroup.LINEARISED

    @property
    def covers_robot(self) -> bool:
        """Whether the result holds for the robot's inertia set as it moves (not a subset, not frozen).

        Only a nonlinear-loop result under the bounds does; a linearised result over isotropic or
        aligned B, or with B and k frozen, never does, nor does a check that failed (nothing proved).
        It holds for the robot only as far as the bounds do: :attr:`bounds_proven` says whether
        they are proved (a sampled estimate is not).
        """
        return (
            self.loop is Loop.NONLINEAR
            and self.inertia is InertiaSet.BOUNDS
            and self.parameters is Parameters.VARYING
            and self.evidence not in (Evidence.SIMULATED, Evidence.NOT_PROVED)
        )

    @property
    def bounds_proven(self) -> bool | None:
        """Whether the bounds the result rests on are given, exact or proven (None: it rests on none)."""
        return None if self.bounds is None else self.bounds.proved

    def document(self) -> dict[str, str | bool | None]:
        """The scope as JSON-ready data, the one form of ``report.json`` and every ``--json``.

        Returns
        -------
        dict
            The fields (as text), ``group``, ``covers_robot``, ``bounds_proven`` and ``text``
            (:meth:`describe`).
        """
        doc: dict[str, str | bool | None] = {
            f.name: None if getattr(self, f.name) is None else str(getattr(self, f.name))
            for f in fields(self)
        }
        doc.update(group=str(self.group), covers_robot=self.covers_robot,
                   bounds_proven=self.bounds_proven, text=self.describe())
        return doc

    def short(self) -> str:
        """A compact label, e.g. ``"linearised loop, isotropic B = βI, B and k frozen in time"``.

        Returns
        -------
        str
        """
        inertia = {
            InertiaSet.BOUNDS: "B(x) within the bounds",
            InertiaSet.ISOTROPIC: "isotropic B = βI, β ∈ [λ_m, λ_M]",
            InertiaSet.ALIGNED: "B aligned with n, eigenvalues in [λ_m, λ_M]",
            InertiaSet.ANY_SPD: "any SPD B with λ_m ⪯ B ⪯ λ_M",
            InertiaSet.ROBOT: "the robot model's B(x)",
        }[self.inertia]
        varying = "B and k frozen in time" if self.parameters is Parameters.FROZEN else "B varying"
        timing = ", zero-order hold at T" if self.time is TimeModel.SAMPLED else ""
        return f"{self.loop} loop, {inertia}, {varying}{timing} ({self.evidence})"

    def describe(self) -> str:
        """One sentence saying exactly what the result covers.

        Returns
        -------
        str
        """
        parts = [f"{self.evidence.meaning}", f"for {self.loop.meaning}", self.inertia.meaning]
        if self.evidence is not Evidence.SIMULATED:
            parts.append("k in [k_min, k_max]")
            parts.append(self.parameters.meaning)
        parts.append(self.time.meaning)
        parts.append(
            "contact assumed permanent" if self.contact == "permanent" else f"contact {self.contact}"
        )
        if self.bounds is not None:
            parts.append(self.bounds.scope_phrase)
        return "; ".join(parts) + "."


def theorem_scope(kind: BoundsKind, *, certified: bool = True) -> Scope:
    """The scope of the paper's theorem (and of results derived from V (29)) for bounds of ``kind``.

    Parameters
    ----------
    kind : BoundsKind
        How λ_m, λ_M and Φ were obtained.
    certified : bool
        Whether the certificate passed. When it did not, the scope says what was checked and
        that nothing is proved (evidence :attr:`Evidence.NOT_PROVED`, not ``"proven"``).

    Returns
    -------
    Scope
    """
    return Scope(Loop.NONLINEAR, InertiaSet.BOUNDS, Parameters.VARYING, TimeModel.CONTINUOUS,
                 Evidence.PROVEN if certified else Evidence.NOT_PROVED, bounds=kind)


#: The Routh–Hurwitz region of the linearised loop (:func:`lyapforce.analysis.linear.region_comparison`).
LINEAR_EXACT_ISOTROPIC = Scope(
    Loop.LINEARISED, InertiaSet.ISOTROPIC, Parameters.FROZEN, TimeModel.CONTINUOUS, Evidence.EXACT
)
#: The eigenvalue verdict over sampled SPD inertias (:func:`lyapforce.analysis.linear.linearized_verdict`).
LINEAR_SEARCH_ANY_SPD = Scope(
    Loop.LINEARISED, InertiaSet.ANY_SPD, Parameters.FROZEN, TimeModel.CONTINUOUS, Evidence.SEARCH
)
#: The polytopic Lyapunov SDP over B = βI (:func:`lyapforce.analysis.polytopic.max_decay_rate`).
POLYTOPIC_ISOTROPIC = Scope(
    Loop.LINEARISED, InertiaSet.ISOTROPIC, Parameters.FROZEN, TimeModel.CONTINUOUS, Evidence.PROVEN
)
#: The polytopic Lyapunov SDP over B aligned with the plane frame.
POLYTOPIC_ALIGNED = Scope(
    Loop.LINEARISED, InertiaSet.ALIGNED, Parameters.FROZEN, TimeModel.CONTINUOUS, Evidence.PROVEN
)
#: The sampled-data loop over the isotropic (B, k) grid (:func:`lyapforce.analysis.sampled.max_sample_period`).
SAMPLED_DATA_ISOTROPIC = Scope(
    Loop.LINEARISED, InertiaSet.ISOTROPIC, Parameters.FROZEN, TimeModel.SAMPLED, Evidence.SEARCH
)
#: A simulation of the robot model.
SIMULATED = Scope(
    Loop.NONLINEAR, InertiaSet.ROBOT, Parameters.VARYING, TimeModel.CONTINUOUS, Evidence.SIMULATED,
    contact="as simulated",
)
#: The envelope (:func:`lyapforce.gains.envelope.envelope`): stiffness limits and the approach-speed limit
#: of the linearised normal loop over frozen B = βI, by scan and bisection (its approach limit is
#: then confirmed by nonlinear point-mass simulations either side of it).
ENVELOPE_ISOTROPIC = Scope(
    Loop.LINEARISED, InertiaSet.ISOTROPIC, Parameters.FROZEN, TimeModel.SAMPLED, Evidence.SEARCH,
    contact="made at the impact, and a loss of contact after it fails the approach",
)


class EnvelopeStatus(StrEnum):
    """What an envelope number means; the text says what to try."""

    BOUNDED = "bounded"
    UNBOUNDED = "unbounded"
    UNSTABLE = "unstable at every stiffness"
    NOT_APPLICABLE = "not applicable"
    FAILS_SLOWEST = "fails at the slowest speed"
    ABOVE_RANGE = "passes at every speed scanned"
    STABLE_OVER_RANGE = "stable over the stiffness range scanned"

    def describe(self) -> str:
        """One sentence for a person."""
        return {
            "bounded": "the limit is finite: stiffer surfaces (or faster approaches) fail.",
            "unbounded": "stable at every stiffness k > 0 (k'_F k_D >= λ_M k_I).",
            "unstable at every stiffness": "the loop is unstable even on the softest surface "
            "scanned: lower the gains or the sample period.",
            "not applicable": "continuous-time controller: no sampled-data limit.",
            "fails at the slowest speed": "even the slowest approach scanned bounces or exceeds "
            "design.max_force; with integral = 'always' the integral winds up in free space "
            "(try 'in_contact' or 'clamped').",
            "passes at every speed scanned": "no speed in the scanned range fails.",
            "stable over the stiffness range scanned": "the digital loop is stable up to the "
            "stiffest surface scanned.",
        }[self.value]


class Controller(Described):
    """The control law a simulation runs."""

    PAPER = ("paper", "the paper's parallel force/position law (16)")
    FULL = ("full", "full compensation (9)+(11) of the arm's dynamics")


class Scenario(Described):
    """Where a simulated run starts and what it asks of the loop."""

    CONTACT = ("contact", "from rest on the plane")
    UNPLANNED = ("unplanned", "from free space, approaching the plane until it meets it")
    SETPOINT = ("setpoint", "x_d steps along the plane while in contact")


class Engine(Described):
    """Which implementation integrates a simulated run."""

    AUTO = (
        "auto",
        "a compiled core when one covers the robot (the C core when a C compiler exists, else the numba "
        "core when its kernels are compiled), else the Python loop",
    )
    COMPILED = (
        "compiled",
        "always the compiled core",
        "(a robot it does not cover is refused: use engine 'auto' or 'python').",
    )
    PYTHON = ("python", "the Python loop (every robot; slower)")


class ErrorKind(Described):
    """What ended a command without its answer: the ``error.kind`` of the error document that
    ``--json`` prints on stdout (``{"error": {...}, "exit_code": ...}``)."""

    USAGE = ("usage", "the command line cannot be parsed: an unknown option, a value that is not "
                      "a number, a missing or extra argument (exit code 2)")
    INPUT = ("input", "bad input: a problem-file field, a flag's value or a combination of flags "
                      "the command refuses, a robot model that cannot be built (exit code 2)")
    FILE = ("file", "a file or folder that cannot be read or written (exit code 2)")
    INFEASIBLE = ("infeasible", "no gains within the limits meet the requirements (exit code 1)")
    NUMERICAL = ("numerical", "the computation broke down numerically: inputs far outside physical "
                              "magnitudes (exit code 1)")
    INCOMPLETE = ("incomplete", "a budget ran out before the answer was complete (exit code 3)")
    INTERRUPTED = ("interrupted", "stopped by Ctrl-C (exit code 130) or by SIGTERM (exit code 143) before "
                                  "the answer; nothing partial is reported")

"""How lyapforce prints numbers: one formatter for the command line and the reports.

Two styles of the same rule:

- ``plain`` (the command line): ``%g`` with ``sig`` significant digits, ASCII ``-`` and
  ``inf``, so that a printed value can be pasted back as a flag (``--kp 1234.5``);
- typographic (the HTML and PDF reports): fixed notation in [1e-3, 1e6), otherwise
  ``m × 10ⁿ``, a true minus sign (U+2212), ``∞``.

In both, a vector component whose magnitude is at most :data:`ZERO_RTOL` times the vector's
largest prints as ``0`` (a coordinate that is 0 up to rounding, e.g. 5.6e-13 m beside 0.5 m,
is 0), and a scalar at most ``zero_below`` in magnitude prints as ``0``.
"""

from __future__ import annotations

import functools
import re
from typing import Any

from lyapforce.runtime.numfmt import _SUPERSCRIPT, fmt

__all__ = ["gain_flags_text", "sampled_verdict_text", "linearized_verdict_text", "guaranteed_region_text", "sensor_text", "prose",
           "certificate_block_name"]


def gain_flags_text(gains: object) -> str:
    """``--kp … --kd … --kf … --ki …`` for a command line (6 digits: they paste back exactly).

    The one spelling of a gain set as flags, used by ``check``'s and the report's suggested
    ``lyapforce repair`` command.

    Parameters
    ----------
    gains : Gains
        :class:`lyapforce.spec.Gains` (``kp, kd, kf, ki``).

    Returns
    -------
    str
    """
    return " ".join(f"--{k} {fmt(getattr(gains, k), 6, plain=True)}" for k in ("kp", "kd", "kf", "ki"))


def sensor_text(sensor: object, *, plain: bool = False) -> str:
    """The force sensor in words: ``a 50 Hz low-pass force filter of order 1 and a 2-sample delay``.

    Parameters
    ----------
    sensor : SensorSpec
        :class:`lyapforce.spec.SensorSpec` (``cutoff_hz`` in Hz or None, ``filter_order``,
        ``delay_samples``).
    plain : bool
        The command line's number style (see :func:`fmt`).

    Returns
    -------
    str
    """
    s: Any = sensor
    if s.cutoff_hz is None:
        return f"an unfiltered force signal delayed by {s.delay_samples} sample{'s' if s.delay_samples > 1 else ''}" if s.delay_samples \
            else "no force filter"
    text = f"a {fmt(s.cutoff_hz, plain=plain)} Hz low-pass force filter of order {s.filter_order}"
    if s.delay_samples:
        text += f" and a {s.delay_samples}-sample delay"
    return text


def sampled_verdict_text(verdict: object, capped: object = None, *, plain: bool = False) -> str:
    """The sampled-data verdict of a design in one sentence, as ``tune`` and the report say it.

    Parameters
    ----------
    verdict : SampledVerdict
        :class:`lyapforce.analysis.sampled.SampledVerdict` (``sample_period`` in s, ``delay``,
        ``sensor``, ``stable``, ``spectral_radius``, ``samples``); a filter or delay of the
        sensor is said.
    capped : SampledTuneResult, optional
        Given when gain ceilings were lowered to meet the sample period
        (:attr:`lyapforce.status.SamplePeriodStatus.MET_KF_CAPPED`): its ``lowered`` ceilings
        (else ``kf_max_used``) and ``rounds`` are said.
    plain : bool
        The command line's number style (see :func:`fmt`).

    Returns
    -------
    str
    """
    v: Any = verdict
    delay = " with a one-sample command delay" if v.delay else ""
    sensor = getattr(v, "sensor", None)
    if sensor is not None and (sensor.cutoff_hz is not None or sensor.delay_samples):
        delay += f" and {sensor_text(sensor, plain=plain)}" if delay else f" with {sensor_text(sensor, plain=plain)}"
    method = getattr(v, "method", "")
    loop = getattr(v, "loop", None)
    if method:  # tune's constraint: the stiffness scan of k_max_sampled, said as a scan
        loss = getattr(v, "first_loss", None)
        head = (f"{loop.describe()[:-1]}: " if loop is not None else
                f"T = {fmt(v.sample_period, 4, unit='s', plain=plain)}{delay} (zero-order hold): ")
        if v.stable:
            text = (head + f"sampled-data loop stable on a scan of {v.samples} (β, k) points, largest "
                    f"spectral radius {fmt(v.spectral_radius, 6, plain=plain)} ({method})")
        else:
            k_loss = loss[0] if loss is not None and loss[0] is not None else v.worst_k
            where = (f"already unstable at the range's k_min = {fmt(loss[1], 4, plain=plain)} N/m"
                     if loss is not None and not k_loss else
                     f"stability is first lost at k = {fmt(k_loss, 4, plain=plain)} N/m")
            text = (head + f"sampled-data loop UNSTABLE: {where} (spectral radius "
                    f"{fmt(v.spectral_radius, 6, plain=plain)} at β = "
                    f"{fmt(v.worst_B[0][0], 4, plain=plain)} kg; {method})")
    else:
        text = (
            f"T = {fmt(v.sample_period, 4, unit='s', plain=plain)}{delay} (zero-order hold): sampled-data loop "
            f"{'stable' if v.stable else 'UNSTABLE'}, spectral radius {fmt(v.spectral_radius, 6, plain=plain)} "
            f"over {v.samples} (B, k) vertices"
        )
    if capped is not None:
        c: Any = capped
        units = {"kf": ("k_F", ""), "kd": ("k_D", " N·s/m"), "ki": ("k_I", " 1/s")}
        lowered = getattr(c, "lowered", ()) or (("kf", c.kf_max_used),)
        caps = ", ".join(f"{units[g][0]} <= {fmt(v, 4, plain=plain)}{units[g][1]}" for g, v in lowered)
        text += f"; gain limits lowered to meet it: {caps} ({c.rounds} designs)"
    return text


def linearized_verdict_text(verdict: object, detail: str = "", *, plain: bool = False) -> str:
    """The linearised loop's eigenvalue verdict: ``stable (max Re λ = -0.5 1/s; <detail>)``.

    Parameters
    ----------
    verdict : LinearizedVerdict
        :func:`lyapforce.analysis.linear.linearized_verdict` (``stable``, ``max_real_part`` in 1/s).
    detail : str
        Said after the rate, inside the brackets: what the verdict covers (a scope's
        :meth:`~lyapforce.status.Scope.short`) or how it was searched.
    plain : bool
        The command line's number style, 6 digits (see :func:`fmt`); else the reports', 4.

    Returns
    -------
    str
    """
    v: Any = verdict
    rate = fmt(v.max_real_part, 6 if plain else 4, unit="1/s", plain=plain)
    return f"{'stable' if v.stable else 'UNSTABLE'} (max Re λ = {rate}{'; ' + detail if detail else ''})"


def guaranteed_region_text(region: object, *, plain: bool = False) -> str:
    """The initial conditions a region of attraction guarantees, in one sentence.

    An empty region (:attr:`lyapforce.analysis.attraction.RegionOfAttraction.empty`) is said to be
    empty, with why and what to try, not printed as bounds of 0.

    Parameters
    ----------
    region : RegionOfAttraction
        :func:`lyapforce.analysis.attraction.region_of_attraction` (``guaranteed_error``,
        ``guaranteed_error_tangential`` in m, ``guaranteed_speed`` in m/s, ``empty``,
        ``rest_value`` and ``level`` in J).
    plain : bool
        The command line's number style, 6 digits (see :func:`fmt`); else the reports', 4.

    Returns
    -------
    str
    """
    r: Any = region
    sig = 6 if plain else 4
    if r.empty:
        return (
            "empty: with the force integral starting at zero, the integral state alone gives "
            f"V = {fmt(r.rest_value, sig, unit='J', plain=plain)} at zero error and zero velocity, "
            "at or above the largest level set of V inside the error ball "
            f"(c* = {fmt(r.level, sig, unit='J', plain=plain)}, growing as e_max²), so no initial "
            "condition is guaranteed. Try a larger e_max (workspace.e_max), with the bounds taken "
            "over a box that contains the larger ball."
        )
    return (
        f"‖e(0)‖ ≤ {fmt(r.guaranteed_error, sig, unit='m', plain=plain)} at rest (in the plane ≤ "
        f"{fmt(r.guaranteed_error_tangential, sig, unit='m', plain=plain)}), ‖ẋ(0)‖ ≤ "
        f"{fmt(r.guaranteed_speed, sig, unit='m/s', plain=plain)} at zero error"
    )


# --------------------------------------------------------------------------- prose
_SUBSCRIPT = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")


def _entry(match: re.Match[str]) -> str:
    # Q38[0,1] (0-based, as sympy indexes) is the entry (Q₃₈)₁₂ (1-based, as the paper writes).
    i, j = (str(int(g) + 1).translate(_SUBSCRIPT) for g in match.groups())
    return f"(Q₃₈){i}{j}"


def _power(match: re.Match[str]) -> str:
    return match.group(1).translate(_SUPERSCRIPT)


#: Plain-text notation of the derivation (lyapforce.derivation.symbolic) and how a reader sees it.
_PROSE: tuple[tuple[str, Any], ...] = (
    (r"\bVdot\b", "dV/dt"),
    (r"\bQ38\[(\d+), ?(\d+)\]", _entry),
    (r"\bQ38\b", "Q₃₈"),
    (r"\bk\*P40_s\(k=([^)]*)\)", r"k·P₄₀ (sₙ, ṡₙ) block at k = \1 N/m"),
    (r"\bP40_xe\(([^)]*)\)", r"P₄₀ (ẋ, e) block at \1"),
    (r"\bP40_xe\b", "P₄₀ (ẋ, e) block"),
    (r"\bP40_s\b", "P₄₀ (sₙ, ṡₙ) block"),
    (r"\blambda_max\b", "λ_M"),
    (r"\blambda_min\b", "λ_m"),
    (r"\(x\) I3?\b", "⊗ I₃"),
    (r"\bsdot_n\b", "ṡₙ"),
    (r"\bxdot\b", "ẋ"),
    (r"\bzdot\b", "ż"),
    (r"\bedot\b", "ė"),
    (r"\bwdot\b", "ẇ"),
    (r"\bBdot\b", "Ḃ"),
    (r"\bPdot\b", "Ṗ"),
    (r"\bs_n\b", "sₙ"),
    (r"\bf_dn\b", "f_dn"),
    (r"\bx_inf\b", "x∞"),
    (r"\bf_inf\b", "f∞"),
    (r"\bx0\b", "x₀"),
    (r"\bx_d\b", "x_d"),
    (r"\blambda_M\b", "λ_M"),
    (r"\blambda_m\b", "λ_m"),
    (r"\blambda\b", "λ"),
    (r"\brho\b", "ρ"),
    (r"\bPhi\b", "Φ"),
    (r"\bbeta\b", "β"),
    (r"\bdtau\b", "dτ"),
    (r"\bepsilon_i\b", "εᵢ"),
    (r"\bomega\b", "ω"),
    (r"\bsqrt\(", "√("),
    (r"\|\|([^|]+)\|\|", r"‖\1‖"),
    (r"\bint_0\^t\b", "∫₀ᵗ"),
    (r"\^T\b", "ᵀ"),
    (r"\^-1/2", "^(−1/2)"),
    (r"\^-1\b", "⁻¹"),
    (r"\^-(?![\w(])", "⁻"),  # K^-, the generalised inverse
    (r"\^(\d)\b", _power),
    (r"\*\*(\d+)\b", _power),
    (r"\s*\*\s*", " "),
    (r"\s+-\s+", " − "),
    (r"(^|[\s(\[,])-(?=[^\W\d])", r"\1−"),  # a unary minus before a symbol (not a number)
    (r"<=", "≤"),
    (r">=", "≥"),
    (r"\b2x2\b", "2×2"),
)


@functools.lru_cache(maxsize=512)
def prose(text: str) -> str:
    """Write the derivation's plain-text notation with Unicode symbols, for a reader.

    ``sdot_n^2`` becomes ``ṡₙ²``, ``n^T(x - x0)`` becomes ``nᵀ(x − x₀)``, ``rho`` ``ρ``;
    ``Vdot`` becomes ``dV/dt`` (a combining dot over V is invisible in some browsers, and V
    has no precomposed dotted form). The result is plain text: callers still escape it.

    Parameters
    ----------
    text : str
        A note of :class:`lyapforce.derivation.symbolic.EquationCheck` or another plain-text sentence.

    Returns
    -------
    str
    """
    for pattern, repl in _PROSE:
        text = re.sub(pattern, repl, text)
    return text


def certificate_block_name(name: str, m: int = 3) -> str:
    """A certificate matrix's name for a reader, its Kronecker factor following m:
    ``Q38 (x) I3`` is ``Q₃₈ ⊗ I₃`` at m = 3 and ``Q₃₈ ⊗ I₆`` at m = 6.

    Parameters
    ----------
    name : str
        A key of :attr:`lyapforce.analysis.conditions.Certificate.eigenvalues` (computed at
        m = 3; at m = 6 each (ẋ, e) block is the same 2×2 matrix ⊗ I₆, the same eigenvalues).
    m : int
        The number of operational coordinates, 3 or 6.

    Returns
    -------
    str
    """
    text = prose(name)
    return text.replace("⊗ I₃", "⊗ I₆") if m == 6 else text

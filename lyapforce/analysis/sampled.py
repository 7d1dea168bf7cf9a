r"""Digital implementation: the sampled-data loop with zero-order hold.

The control law (16) runs on a computer at period T: it samples ``x``, ``ẋ`` and the
force at ``t_j = jT``, computes ``u_j`` and holds it until the next sample (ZOH),
optionally one sample later (a one-sample computation/communication delay). The
plant — manipulator and elastic contact — stays continuous.

Linearised at the equilibrium (``ẋ = 0``, ``C = 0``, ``B = B(x∞)``, gravity compensated)
and written in the error coordinates of (17)–(25), the plant state ``p = (ẋ, e)`` obeys

.. math::

    B \ddot x = w + k\,n n^T e, \qquad \dot e = -\dot x,

where ``w = u - g - f_d`` is the held controller output and ``k n nᵀ e = f_d - f`` is the
contact force error (continuous: the spring is physical). The controller computes

.. math::

    w_j = -k_D \dot x_j + (k_P I + k_F k\,n n^T) e_j + k_I k\, n\, σ_j,
    \qquad σ_{j+1} = σ_j + T\, n^T e_j,

the force integral by forward Euler (``σ`` is ``s_n`` of (22)); in continuous time this
is exactly (27). The plant is discretised exactly, ``Φ = e^{A_p T}``,
``Γ = ∫_0^T e^{A_p s} ds B_p`` (in closed form, since ``A_p⁴ = −ω² A_p²`` with
``ω² = k nᵀB⁻¹n``; ``scipy.linalg.expm`` of the augmented matrix for any other A), and

* no delay, state ``(p, σ)`` (7): ``A_cl = [[Φ + Γ K_p, Γ K_σ], [T c_e, 1]]``;
* one-sample delay, state ``(p, σ, w_{j-1})`` (10):
  ``A_cl = [[Φ, 0, Γ], [T c_e, 1, 0], [K_p, K_σ, 0]]``.

With the force sensor of ``[sensor]`` (:func:`sensor_chain`: low-pass filter and transport
delay) the force feedback and the force integral use the measured force instead, and the
sensor's states follow σ (``discrete_closed_loop(..., sensor=)``; either delay case).

The loop is stable iff the spectral radius of ``A_cl`` is below 1. The verdict is taken
over the inertia/stiffness vertices and an isotropic grid (spectral radius is not convex in
the parameters, so the grid densifies the check; it is not a proof for the interior).

Wiring into ``tune`` (for the lead). The spectral-radius condition is not convex in the
gains, so it cannot enter tune's SDP. Use :class:`lyapforce.analysis.stiffness.SamplePeriodConstraint` as an
acceptance test on tune's candidates: ``c = SamplePeriodConstraint.from_problem(problem,
T)``; after the convex solve, ``c.satisfied(gains)``; if it fails, shrink the gain limit
that sets the limit — k_F: lower ``limits.kf.max`` to ``c.largest_kf(gains)``, the largest
k_F meeting the T constraint with the other gains fixed — and re-solve (k_D helps: more
damping raises T_max). ``max_sample_period(gains, ...)`` reports the limit itself.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from lyapforce.analysis.closedloop import (
    StiffnessLike,
    contact_parts,
    inertia_matrix,
    inertia_range,
    inertia_samples,
    loop_rows,
    open_loop_matrix,
    stiffness_range,
    unit_normal,
)
from lyapforce.analysis.digital_loop import DigitalLoop
from lyapforce.analysis.scan import SCAN_RATIO, first_loss, scan_method
from lyapforce.errors import SpecError
from lyapforce.runtime.options import merged_options
from lyapforce.spec import Gains, PlantBounds, SensorFilter
from lyapforce.tolerances import (
    SAMPLED_BISECTION_RTOL,
    SAMPLED_CLOSED_FORM_RTOL,
    SAMPLED_SPECTRAL_RTOL,
)

__all__ = [
    "PeriodSearch",
    "SampledVerdict",
    "SamplePeriodLimit",
    "plant_matrices",
    "discretize",
    "discrete_closed_loop",
    "spectral_radius",
    "sampled_verdict",
    "max_sample_period",
]


def _period(T: Any) -> float:
    t = float(T)
    if not np.isfinite(t) or t <= 0:
        raise SpecError(
            "sample_period", f"the sample period must be a positive time in s, got {T!r}."
        )
    return t


def plant_matrices(
    B: Any, stiffness: float, normal: Any = (0.0, 0.0, 1.0)
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous linearised plant ``ṗ = A_p p + B_p w`` on ``p = (ẋ, e)``.

    Parameters
    ----------
    B : float or (3, 3) array
        Inertia at the equilibrium, kg.
    stiffness : float
        k, N/m.
    normal : (3,) array
        Unit normal n.

    Returns
    -------
    A_p : (6, 6) ndarray
        ``[[0, k B⁻¹ n nᵀ], [-I, 0]]``.
    B_p : (6, 3) ndarray
        ``[[B⁻¹], [0]]``.
    """
    A, Bp, _ = _plant(B, stiffness, normal)
    return A, Bp


def _plant(B: Any, stiffness: float, normal: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``A_p``, ``B_p`` and ``c_e`` (``ṡ_n = c_e p``, (24)) from F₀ of (27) with every gain 0."""
    F = open_loop_matrix(B, stiffness, normal)
    Bp = np.zeros((6, 3))
    Bp[:3] = np.linalg.inv(inertia_matrix(B))
    return F[:6, :6], Bp, F[6:7, :6]


#: Below this |ωT| the functions of :func:`_zoh_coefficients` are summed as Taylor series
#: (their closed forms lose digits to cancellation there); 12 terms reach 1e-23 at |ωT| = 1.
_SERIES_BELOW = 1.0
_SERIES_TERMS = 12


def _zoh_coefficients(a: float) -> tuple[float, float, float]:
    """``f₂ = (1 − cos a)/a²``, ``f₃ = (a − sin a)/a³``, ``f₄ = (a²/2 − 1 + cos a)/a⁴``.

    The power-series coefficients of ``cos`` and ``sin`` with the first terms removed:
    ``f_p(a) = Σ_j (−1)^j a^{2j} / (2j + p)!``, summed directly for ``|a| < 1``.
    """
    if abs(a) < _SERIES_BELOW:
        a2 = a * a
        out = []
        for p in (2, 3, 4):
            term, total = 1.0 / math.factorial(p), 0.0
            for j in range(_SERIES_TERMS):
                total += term
                term *= -a2 / ((2 * j + p + 1) * (2 * j + p + 2))
            out.append(total)
        return out[0], out[1], out[2]
    h = math.sin(0.5 * a)
    return (
        2.0 * h * h / (a * a),
        (a - math.sin(a)) / a**3,
        (0.5 * a * a - 2.0 * h * h) / a**4,
    )


def _zoh_terms(A: np.ndarray, Bp: np.ndarray) -> tuple[Any, ...] | None:
    r"""The T-independent part of the closed-form ZOH of :func:`_zoh_at` (``None``: no closed form).

    The linearised contact plant ``A_p = [[0, G], [−I, 0]]``, ``G = k B⁻¹ n nᵀ``, has
    ``S = A_p² = −diag(G, G)`` and ``G² = ω² G`` with ``ω² = k nᵀ B⁻¹ n`` (rank one), so
    every power of ``A_p`` above the first is ``(−ω²)^{m−1} S`` or ``A_p`` times it. ω² is
    read off ``tr S = −2ω²`` and the identity ``S² + ω² S = 0`` is checked on ``A`` itself to
    :data:`~lyapforce.tolerances.SAMPLED_CLOSED_FORM_RTOL`, so a matrix without this
    structure gets ``None`` (and ``expm``).
    """
    S = A @ A
    w2 = -0.5 * float(np.trace(S))
    s_norm = float(np.linalg.norm(S))
    if not (w2 > 0.0 and np.isfinite(s_norm) and s_norm > 0.0):
        return None
    if not np.linalg.norm(S @ S + w2 * S) <= SAMPLED_CLOSED_FORM_RTOL * w2 * s_norm:
        return None
    AS = A @ S
    return math.sqrt(w2), np.eye(A.shape[0]), A, S, AS, Bp, A @ Bp, S @ Bp, AS @ Bp


def _zoh_at(terms: tuple[Any, ...], t: float) -> tuple[np.ndarray, np.ndarray]:
    r"""``Φ = e^{At}`` and ``Γ = ∫₀ᵗ e^{As} ds B_p`` from :func:`_zoh_terms`, with no ``expm``.

    Summing the series of ``e^{At}`` and of its integral, with ``a = ωt``:

    .. math::

        Φ = I + tA + t^2 f_2(a)\,S + t^3 f_3(a)\,AS, \qquad
        Γ = \bigl(tI + \tfrac{t^2}{2} A + t^3 f_3(a)\,S + t^4 f_4(a)\,AS\bigr) B_p

    (:func:`_zoh_coefficients`).
    """
    w, eye, A, S, AS, Bp, ABp, SBp, ASBp = terms
    f2, f3, f4 = _zoh_coefficients(w * t)
    t2, t3 = t * t, t * t * t
    Phi = eye + t * A + (t2 * f2) * S + (t3 * f3) * AS
    Gam = t * Bp + (0.5 * t2) * ABp + (t3 * f3) * SBp + (t3 * t * f4) * ASBp
    return Phi, Gam


def discretize(A: np.ndarray, Bp: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: ``Φ = e^{AT}``, ``Γ = ∫₀ᵀ e^{As} ds B``.

    For the contact plant (``A⁴ = −ω² A²``, checked) by the closed form of
    :func:`_zoh_at`, with no matrix exponential; otherwise from one ``expm`` of the
    augmented matrix ``[[A, B], [0, 0]] T`` (Van Loan).

    Parameters
    ----------
    A : (n, n) ndarray
        Continuous state matrix.
    Bp : (n, m) ndarray
        Continuous input matrix.
    T : float
        Sample period, s.

    Returns
    -------
    Phi, Gamma : ndarray
        The discrete state and input matrices.
    """
    t = _period(T)
    A = np.asarray(A, dtype=float)
    Bp = np.asarray(Bp, dtype=float)
    terms = _zoh_terms(A, Bp)
    if terms is not None:
        return _zoh_at(terms, t)
    n, m = Bp.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = Bp
    import scipy.linalg  # here: the closed forms above cover the usual plants (scipy.linalg costs 0.1-0.2 s)

    E = scipy.linalg.expm(M * t)
    return E[:n, :n], E[:n, n:]


#: Longest sensor delay the eigenvalue analysis takes, samples: the closed loop carries one state
#: per delayed sample, and each spectral radius is a dense eigenvalue problem of that size (a
#: scan evaluates thousands). Longer delays are refused with this estimate, not attempted.
MAX_ANALYSED_DELAY = 200


def check_analysed_delay(delay_samples: int, field_name: str = "sensor.delay_samples") -> None:
    """Refuse a delay whose closed loop is too large for the eigenvalue scans, with an estimate.

    Parameters
    ----------
    delay_samples : int
        d, samples.
    field_name : str
        Where d comes from, for the message.
    """
    d = int(delay_samples)
    if d > MAX_ANALYSED_DELAY:
        n = d + 12
        raise SpecError(
            field_name,
            f"a {d:,}-sample delay makes each spectral radius a {n:,} x {n:,} eigenvalue problem "
            f"(about {10 * n**3 / 1e9:.3g} Gflop, {8 * n * n / 1e6:.3g} MB, and a stiffness scan "
            f"solves thousands); the digital-loop analysis takes delays up to "
            f"{MAX_ANALYSED_DELAY} samples. A real sensor delays by a few samples: check the value.",
        )


def filter_state_space(sensor: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    r"""The continuous low-pass filter ``ẋ = A_f x + B_f u``, ``y = C_f x`` of ``[sensor]``.

    ``ω_c/(s + ω_c)`` (order 1) or ``ω_c²/(s² + 2ζω_c s + ω_c²)`` (order 2), ``ω_c = 2π f_c``;
    None without a cut-off. The digital filter is its ZOH equivalent on the samples; the
    analog one runs in continuous time before the sampler (:mod:`lyapforce.analysis.digital_loop`).
    """
    fc = None if sensor is None else sensor.cutoff_hz
    if fc is None:
        return None
    w = 2.0 * np.pi * float(fc)
    if sensor.filter_order == 1:
        return np.array([[-w]]), np.array([[w]]), np.array([[1.0]])
    z = float(sensor.damping)
    return (np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]]), np.array([[0.0], [w * w]]),
            np.array([[1.0, 0.0]]))


def _is_analog(sensor: Any) -> bool:
    return sensor is not None and sensor.cutoff_hz is not None and getattr(sensor, "filter", SensorFilter.DIGITAL) == SensorFilter.ANALOG


def sensor_chain(sensor: Any, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""The discrete part of the force sensor as a state space ``m_j = C s_j + D r_j``.

    The raw sample ``r_j`` is delayed by ``d = sensor.delay_samples`` samples (a shift
    register), then, for a digital filter, filtered. The digital filter is the exact ZOH
    equivalent ``(Φ_f, Γ_f)`` of :func:`filter_state_space`, updated with the current sample
    and read after the update, ``x_j = Φ_f x_{j-1} + Γ_f u_j``, ``m_j = C_f x_j`` (order 1:
    ``m_j = m_{j-1} + a (u_j - m_{j-1})``, ``a = 1 - e^{-ω_c T}``). An analog filter
    (``filter = "analog"``) is not part of this chain: it acts before the sampler, in the
    plant (:func:`discrete_closed_loop`), and ``r_j`` is its output.

    Parameters
    ----------
    sensor : SensorSpec or None
        Filter and delay (None: an ideal sensor, ``m_j = r_j``).
    T : float
        Sample period, s.

    Returns
    -------
    A, B, C, D : ndarray
        ``s_{j+1} = A s_j + B r_j``, ``m_j = C s_j + D r_j``; the state is the delay line
        ``(r_{j-1}, …, r_{j-d})`` followed by the digital filter state ``x_{j-1}`` (0, 1 or 2
        entries).
    """
    t = _period(T)
    d = 0 if sensor is None else int(sensor.delay_samples)
    check_analysed_delay(d)
    ss = None if _is_analog(sensor) else filter_state_space(sensor)
    nf = 0 if ss is None else ss[0].shape[0]
    ns = d + nf
    A = np.zeros((ns, ns))
    B = np.zeros((ns, 1))
    # Delayed sample u_j = Cu s_j + Du r_j: the oldest entry of the line (or r_j when d = 0).
    Cu = np.zeros((1, ns))
    Du = np.zeros((1, 1))
    if d:
        idx = np.arange(1, d)
        A[idx, idx - 1] = 1.0  # shift the line (companion structure, set entry by entry)
        B[0, 0] = 1.0
        Cu[0, d - 1] = 1.0
    else:
        Du[0, 0] = 1.0
    if ss is None:
        return A, B, Cu, Du
    Af, Bf, Cf = ss
    Pf, Gf = discretize(Af, Bf, t)
    # x_j = Φ_f x_{j-1} + Γ_f u_j;  m_j = C_f x_j.
    A[d:, d:] = Pf
    A[d:, :] += Gf @ Cu
    B[d:] += Gf @ Du
    C = Cf @ A[d:, :]
    D = Cf @ B[d:]
    return A, B, C, D


def nyquist_band_period(kd: float, beta: float, stiffness: float) -> tuple[float, float] | None:
    r"""The periods T at which the contact mode sits in its band of instability below Nyquist.

    For the normal channel under sampled PD with an ideal sensor (``k_I → 0``), with
    ``ω² = k/β`` and ``θ = ωT``, Jury's ``P(−1) > 0`` is ``k_D \tan(θ/2) < βω`` (whatever
    ``k_P`` and ``k_F``): the loop is unstable for ``θ`` in ``(θ₁, π)``,
    ``θ₁ = 2 \arctan(βω/k_D)``, where the contact resonance nears the Nyquist frequency
    ``π/T``. This band is narrow, relative width about ``2k_D/(πβω)``, so a geometric scan can
    step over it; :func:`max_sample_period` also checks its middle.

    Parameters
    ----------
    kd : float
        k_D, N s/m.
    beta : float
        Inertia along n, kg.
    stiffness : float
        k, N/m.

    Returns
    -------
    (float, float) or None
        ``(θ₁/ω, π/ω)``, s; None when ``k_D <= 0`` or ``k <= 0``.
    """
    if not (kd > 0.0 and beta > 0.0 and stiffness > 0.0):
        return None
    w = math.sqrt(stiffness / beta)
    return 2.0 * math.atan(beta * w / kd) / w, math.pi / w


def nyquist_band_stiffness(kd: float, beta: float, T: float) -> tuple[float, float] | None:
    r"""The stiffnesses at which the contact mode sits in its band of instability below Nyquist.

    The band of :func:`nyquist_band_period` at a fixed T, in k: from the root ``θ₁`` of
    ``k_D T \tan(θ/2) = βθ`` in ``(0, π)`` to the resonance at Nyquist, ``k = β(π/T)²``.
    :func:`lyapforce.analysis.stiffness.k_max_sampled` checks its middle.

    Parameters
    ----------
    kd : float
        k_D, N s/m.
    beta : float
        Inertia along n, kg.
    T : float
        Sample period, s.

    Returns
    -------
    (float, float) or None
        ``(β(θ₁/T)², β(π/T)²)``, N/m; None when there is no such root (``k_D T >= 2β``: the
        free mass is already unstable under sampled damping) or ``k_D <= 0``.
    """
    if not (kd > 0.0 and beta > 0.0 and T > 0.0) or kd * T >= 2.0 * beta:
        return None
    c = kd * T / beta
    lo, hi = 0.0, math.pi  # c tan(θ/2) - θ: < 0 just above 0 (c < 2), → +∞ at π
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if c * math.tan(0.5 * mid) - mid < 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-15 * math.pi:
            break
    return beta * (hi / T) ** 2, beta * (math.pi / T) ** 2


def _controller(
    gains: Gains, stiffness: float, n: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``w = K_p p + K_σ σ`` of the sampled law (16): the rows H of (27) minus the contact's.

    Also ``K_f``, the force-feedback part of ``K_p`` (H less the same law with ``k_F = 0``):
    the term ``k_F k n nᵀ e`` through which a measured force enters (:func:`_closed_loop_at`).
    """
    H = loop_rows(gains.kp, gains.kd, gains.kf, gains.ki, stiffness, n)
    H0 = contact_parts(float(stiffness), tuple(float(v) for v in n))[1]  # the spring k n nᵀ e, part of the plant
    Hf = loop_rows(gains.kp, gains.kd, 0.0, gains.ki, stiffness, n)  # no force feedback
    K = H - H0
    return K[:, :6], K[:, 6:7], (H - Hf)[:, :6]


def _loop(gains: Gains, B: Any, stiffness: float, n: np.ndarray, sensor: Any = None,
          controller: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> tuple[Any, ...]:
    """The T-independent parts of :func:`discrete_closed_loop` at one ``(B, k)``.

    ``controller`` is :func:`_controller` at the same gains, k and n when the caller has it
    (it does not depend on B: a scan over β at one k builds it once).

    Plant, controller and the closed-form ZOH terms (:func:`_zoh_terms`), computed once per
    vertex and reused for every T of a scan or bisection. ``G_f`` is the column through which
    the normal error ``c_e p = nᵀe`` enters the force feedback: ``K_f = G_f c_e``
    (:func:`_controller`), so ``G_f = K_f c_eᵀ`` since ``c_e c_eᵀ = nᵀn = 1``.

    With an analog filter (``sensor.filter = "analog"``) its state ``x_a`` joins the plant,
    ``ẋ_a = A_f x_a + B_f c_e p`` (it filters the normal force error, k c_e p, over k), and
    the sampler reads ``r = C_f x_a`` (``c_r``) instead of ``c_e p``; the ZOH then discretises
    plant and filter together (``expm``). Otherwise ``c_r = c_e``.
    """
    A, Bp, ce = _plant(B, stiffness, n)
    Kp, Ks, Kf = _controller(gains, stiffness, n) if controller is None else controller
    Gf = Kf @ ce.T
    ss = filter_state_space(sensor) if _is_analog(sensor) else None
    if ss is None:
        return A, Bp, ce, ce, Kp, Ks, Gf, _zoh_terms(A, Bp)
    Af, Bf, Cf = ss
    na = Af.shape[0]
    Aa = np.zeros((6 + na, 6 + na))
    Aa[:6, :6] = A
    Aa[6:, :6] = Bf @ ce
    Aa[6:, 6:] = Af
    Ba = np.zeros((6 + na, Bp.shape[1]))
    Ba[:6] = Bp
    cea = np.zeros((1, 6 + na))
    cea[0, :6] = ce[0]
    cra = np.zeros((1, 6 + na))
    cra[0, 6:] = Cf[0]
    Kpa = np.zeros((Kp.shape[0], 6 + na))
    Kpa[:, :6] = Kp
    return Aa, Ba, cea, cra, Kpa, Ks, Gf, None


def _loops(gains: Gains, pts: list[tuple[Any, float]], n: np.ndarray, sensor: Any) -> list[tuple[Any, ...]]:
    """:func:`_loop` at each ``(B, k)`` of ``pts``, the controller built once per distinct k."""
    ctrl: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    out = []
    for B, k in pts:
        kk = float(k)
        if kk not in ctrl:
            ctrl[kk] = _controller(gains, kk, n)
        out.append(_loop(gains, B, kk, n, sensor, ctrl[kk]))
    return out


def _closed_loop_at(
    loop: tuple[Any, ...], t: float, delay: bool, chain: tuple[np.ndarray, ...]
) -> np.ndarray:
    """``A_cl`` (module docstring) from :func:`_loop` at period ``t`` (s, already checked).

    ``chain`` is :func:`sensor_chain` at ``t`` (the discrete sensor state ``s``; for an ideal
    sensor, no state and ``D = 1``). The controller sees the measured normal error
    ``μ = C s + D c_r p`` instead of ``c_e p = nᵀe`` (the normal force error over k; ``c_r``
    reads the analog filter's output when there is one, else ``c_r = c_e``):
    ``w = K_p p + K_σ σ + G_f (μ − c_e p)``, ``σ⁺ = σ + t μ``, ``s⁺ = A_s s + B_s c_r p``. An
    ideal sensor (no state, ``D = 1``) gives the loop of the module docstring exactly. State
    ``(p, σ, s)`` (``p`` with the analog filter's state), then ``w_{j-1}`` with ``delay``
    (the computation delay: the command of sample j is applied over ``[t_{j+1}, t_{j+2})``).
    """
    A, Bp, ce, cr, Kp, Ks, Gf, terms = loop
    if terms is not None:
        Phi, Gam = _zoh_at(terms, t)
    else:
        Phi, Gam = discretize(A, Bp, t)
    As, Bs, Cs, Ds = chain
    npl = A.shape[0]
    ns, d = As.shape[0], float(Ds[0, 0])
    m = npl + 1 + ns  # (p, σ, s)
    W = np.empty((3, m))  # w = W (p, σ, s)
    W[:, :npl] = Kp + Gf @ (d * cr - ce)  # 0 for an ideal sensor (d = 1, c_r = c_e)
    W[:, npl:npl + 1] = Ks
    W[:, npl + 1:] = Gf @ Cs
    Acl = np.zeros((m + 3, m + 3) if delay else (m, m))
    if delay:
        Acl[:npl, :npl] = Phi
        Acl[:npl, m:] = Gam
        Acl[m:, :m] = W
    else:
        Acl[:npl, :m] = Gam @ W
        Acl[:npl, :npl] += Phi
    Acl[npl, :npl] = (t * d) * cr[0]
    Acl[npl, npl] = 1.0
    Acl[npl, npl + 1:m] = t * Cs[0]
    if ns:
        Acl[npl + 1:m, :npl] = Bs @ cr
        Acl[npl + 1:m, npl + 1:m] = As
    return Acl


def _parts(loop: DigitalLoop | None, sensor: Any, delay: bool) -> tuple[Any, bool]:
    """``(sensor, computation delay)`` of a call: from ``loop`` when given (the one
    specification of the digital loop), else the ``sensor=``/``delay=`` arguments."""
    if loop is not None:
        return loop.sensor, loop.delay
    return sensor, bool(delay)


def discrete_closed_loop(
    gains: Gains,
    B: Any,
    stiffness: float,
    T: float,
    *,
    delay: bool = False,
    normal: Any = (0.0, 0.0, 1.0),
    sensor: Any = None,
    loop: DigitalLoop | None = None,
) -> np.ndarray:
    """The sampled-data closed-loop matrix ``A_cl`` (module docstring), sensor in the loop.

    With a force sensor (:func:`sensor_chain`: filter and transport delay of ``[sensor]``)
    the force feedback and the force integral use the measured force (:func:`_closed_loop_at`);
    its delay is on the force signal (a streamed sensor), ``delay`` is on the whole command.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    B : float or (3, 3) array
        Inertia at the equilibrium, kg.
    stiffness : float
        k, N/m.
    T : float
        Sample period, s.
    delay : bool
        One-sample delay between sampling and applying the control.
    normal : (3,) array
        Unit normal n.
    sensor : SensorSpec, optional
        Filter and delay of the force signal (None: ideal).
    loop : DigitalLoop, optional
        The digital loop (sensor and computation delay); given, it replaces ``sensor`` and
        ``delay`` (T stays the argument's).

    Returns
    -------
    ndarray
        (7, 7) on ``(ẋ, e, σ)``, or (10, 10) on ``(ẋ, e, σ, w_{j-1})`` with ``delay``; an
        analog filter adds its order's states after e, a sensor's delay line and digital
        filter their ``d + order`` states after σ.
    """
    t = _period(T)
    n = unit_normal(normal)
    sensor, delay = _parts(loop, sensor, delay)
    return _closed_loop_at(_loop(gains, B, stiffness, n, sensor), t, bool(delay), sensor_chain(sensor, t))


def spectral_radius(
    gains: Gains,
    B: Any,
    stiffness: float,
    T: float,
    *,
    delay: bool = False,
    normal: Any = (0.0, 0.0, 1.0),
    sensor: Any = None,
    loop: DigitalLoop | None = None,
) -> float:
    """Spectral radius of :func:`discrete_closed_loop` (stable iff < 1).

    Parameters
    ----------
    gains : Gains
        Controller gains.
    B : float or (3, 3) array
        Inertia, kg.
    stiffness : float
        k, N/m.
    T : float
        Sample period, s.
    delay : bool
        One-sample delay.
    normal : (3,) array
        Unit normal n.
    sensor : SensorSpec, optional
        Filter and delay of the force signal.
    loop : DigitalLoop, optional
        The whole digital loop (sensor chain and computation delay,
        :class:`lyapforce.analysis.digital_loop.DigitalLoop`), as in :func:`discrete_closed_loop`.

    Returns
    -------
    float
    """
    A = discrete_closed_loop(gains, B, stiffness, T, delay=delay, normal=normal, sensor=sensor,
                             loop=loop)
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def _samples(
    bounds: PlantBounds,
    stiffness: StiffnessLike,
    n: np.ndarray,
    vertices: str,
    n_grid: int,
) -> list[tuple[np.ndarray, float]]:
    lam_min, lam_max, _ = inertia_range(bounds)
    k_min, k_max = stiffness_range(stiffness)
    if vertices not in ("isotropic", "aligned"):
        raise SpecError("vertices", f"expected 'isotropic' or 'aligned', got {vertices!r}.")
    g = max(int(n_grid), 2)
    Bs = inertia_samples(lam_min, lam_max, n, n_isotropic=g, n_random=0)
    betas = np.unique([B[0, 0] for B in Bs[:g]])  # the isotropic grid
    ks = np.unique(np.geomspace(k_min, k_max, g))
    out = [(b * np.eye(3), float(k)) for b in betas for k in ks]
    if vertices == "aligned":
        for B in Bs[g:]:  # the aligned anisotropic vertices
            for k in sorted({k_min, k_max}):
                out.append((B, float(k)))
    return out


@dataclass(frozen=True)
class SampledVerdict:
    """Sampled-data stability over the inertia/stiffness samples.

    Attributes
    ----------
    stable : bool
        Every sample has spectral radius ``< 1 - SAMPLED_SPECTRAL_RTOL``.
    spectral_radius : float
        The largest spectral radius found.
    worst_B : tuple of tuple of float
        The inertia (kg) attaining it.
    worst_k : float
        The stiffness (N/m) attaining it.
    sample_period : float
        T, s.
    delay : bool
        One-sample delay modelled.
    samples : int
        Number of ``(B, k)`` evaluated.
    lambda_min_assumed : bool
        λ_m was not given and :func:`~lyapforce.analysis.closedloop.assumed_lambda_min` (1 % of λ_M)
        stood in for it.
    sensor : SensorSpec or None
        The force sensor (filter, delay) in the loop; None: ideal.
    method : str
        How the points were chosen ("" : the (β, k) grid of :func:`sampled_verdict`; tune's
        constraint: the stiffness scan of :func:`lyapforce.analysis.stiffness.k_max_sampled`).
    first_loss : (float, float) or None
        The bracket ``(last stable k, first unstable k)`` of the scan, N/m (None: no loss found
        or not a scan).
    loop : DigitalLoop or None
        The digital loop the verdict is of.
    """

    stable: bool
    spectral_radius: float
    worst_B: tuple[tuple[float, ...], ...]
    worst_k: float
    sample_period: float
    delay: bool
    samples: int
    lambda_min_assumed: bool = False
    sensor: Any = None
    method: str = ""
    first_loss: tuple[float | None, float] | None = None
    loop: Any = None


def _verdict_over(
    loops: list[tuple[Any, ...]],
    pts: list[tuple[np.ndarray, float]],
    bounds: PlantBounds,
    t: float,
    delay: bool,
    sensor: Any = None,
) -> SampledVerdict:
    """:func:`sampled_verdict` at period ``t`` from the vertices' :func:`_loop` parts."""
    worst = (-1.0, np.eye(3), 0.0)
    chain = sensor_chain(sensor, t)
    for loop, (B, k) in zip(loops, pts, strict=True):
        r = float(np.max(np.abs(np.linalg.eigvals(_closed_loop_at(loop, t, delay, chain)))))
        if not np.isfinite(r):
            r = math.inf  # a non-finite radius is unstable, never skipped as "not larger"
        if r > worst[0]:
            worst = (r, B, k)
    return SampledVerdict(
        stable=bool(worst[0] < 1.0 - SAMPLED_SPECTRAL_RTOL),
        spectral_radius=float(worst[0]),
        worst_B=tuple(tuple(float(v) for v in row) for row in worst[1]),
        worst_k=float(worst[2]),
        sample_period=t,
        delay=bool(delay),
        samples=len(pts),
        lambda_min_assumed=inertia_range(bounds).assumed,
        sensor=sensor,
    )


def sampled_verdict(
    gains: Gains,
    bounds: PlantBounds,
    stiffness: StiffnessLike,
    T: float,
    *,
    delay: bool = False,
    vertices: Literal["isotropic", "aligned"] = "isotropic",
    n_grid: int = 3,
    normal: Any = None,
    sensor: Any = None,
    loop: DigitalLoop | None = None,
) -> SampledVerdict:
    """Stability of the sampled-data loop at period T over the polytope.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    bounds : PlantBounds
        λ_m, λ_M (kg).
    stiffness : Environment, (float, float) or float
        Stiffness range, N/m.
    T : float
        Sample period, s.
    delay : bool
        Model a one-sample delay.
    vertices : {"isotropic", "aligned"}
        Isotropic grid only, or also the aligned anisotropic vertices.
    n_grid : int
        Points per axis of the geometric (β, k) grid, endpoints included (>= 2).
    normal : (3,) array, optional
        Plane normal; default the environment's or ``(0, 0, 1)``.
    sensor : SensorSpec, optional
        Force sensor filter and delay in the loop (:func:`discrete_closed_loop`).
    loop : DigitalLoop, optional
        The whole digital loop (sensor chain and computation delay,
        :class:`lyapforce.analysis.digital_loop.DigitalLoop`), as in :func:`discrete_closed_loop`.

    Returns
    -------
    SampledVerdict
    """
    t = _period(T)
    sensor, delay = _parts(loop, sensor, delay)
    n = unit_normal(normal, stiffness)
    pts = _samples(bounds, stiffness, n, vertices, n_grid)
    loops = _loops(gains, pts, n, sensor)
    return _verdict_over(loops, pts, bounds, t, bool(delay), sensor)


def verdict_in_stiffness(
    gains: Gains,
    bounds: PlantBounds,
    T: float,
    *,
    delay: bool = False,
    n_grid: int = 3,
    normal: Any = None,
    sensor: Any = None,
    loop: DigitalLoop | None = None,
) -> Callable[[float], SampledVerdict]:
    """:func:`sampled_verdict` at a single stiffness, as a function of that stiffness.

    ``verdict_in_stiffness(g, b, T, ...)(k)`` is ``sampled_verdict(g, b, k, T, ...)`` (the
    isotropic β grid at the one k); the inertia samples and the normal are built once, so a
    stiffness scan builds only the loops at each k.

    Parameters
    ----------
    gains, bounds, T, delay, n_grid, normal, sensor
        As for :func:`sampled_verdict`.

    Returns
    -------
    callable
        ``k -> SampledVerdict``, k in N/m.
    """
    t = _period(T)
    sensor, delay = _parts(loop, sensor, delay)
    n = unit_normal(normal, None)
    inertias = [B for B, _ in _samples(bounds, 1.0, n, "isotropic", n_grid)]

    def at(k: float) -> SampledVerdict:
        kk = float(k)
        pts = [(B, kk) for B in inertias]
        return _verdict_over(_loops(gains, pts, n, sensor), pts, bounds, t,
                             bool(delay), sensor)

    return at


@dataclass(frozen=True)
class SamplePeriodLimit:
    """The largest sample period keeping the sampled-data loop stable.

    Attributes
    ----------
    max_period : float
        T_max, s: stable for the samples at every scanned T below it (0 if not even at
        ``t_min``).
    inside : SampledVerdict
        Verdict at the stable end of the final bracket.
    outside : SampledVerdict or None
        Verdict at the unstable end (None if stable up to ``t_max``).
    delay : bool
        One-sample delay modelled.
    bracket : (float, float)
        Final bisection bracket, s.
    method : str
        How it was found (:func:`lyapforce.analysis.scan.scan_method`): the first loss on a geometric
        scan, so a band of instability narrower than the scan's ratio can be missed.
    """

    max_period: float
    inside: SampledVerdict | None
    outside: SampledVerdict | None
    delay: bool
    bracket: tuple[float, float]
    method: str = ""


@dataclass(frozen=True)
class PeriodSearch:
    """How the largest stable sample period is searched: the settings of :func:`max_sample_period`, each with its default.

    Parameters
    ----------
    vertices : {"isotropic", "aligned"}
        Inertia samples (see :func:`sampled_verdict`).
    n_grid : int
        Grid points per axis.
    normal : (3,) array, optional
        Plane normal.
    t_min, t_max : float
        Scan range, s.
    rtol : float
        Relative width of the final bracket.
    ratio : float
        Ratio of the geometric scan (> 1).
    """

    vertices: Literal["isotropic", "aligned"] = "isotropic"
    n_grid: int = 3
    normal: Any = None
    t_min: float = 1e-6
    t_max: float = 1.0
    rtol: float = SAMPLED_BISECTION_RTOL
    ratio: float = SCAN_RATIO


def max_sample_period(
    gains: Gains,
    bounds: PlantBounds,
    stiffness: StiffnessLike,
    options: PeriodSearch | None = None,
    *,
    delay: bool = False,
    sensor: Any = None,
    loop: DigitalLoop | None = None,
    **settings: Any,
) -> SamplePeriodLimit:
    """The largest T for which :func:`sampled_verdict` is stable, by scan and bisection.

    T is scanned upward from ``t_min`` geometrically by ``ratio`` (default 2^(1/16)), and at
    the middle of each sample's band of instability next to Nyquist
    (:func:`nyquist_band_period`, narrower than the ratio when k_D is small), until the loop
    is unstable; then the bracket is bisected to relative width ``rtol``
    (:func:`lyapforce.analysis.scan.first_loss`). Stability need not be monotone in T: this is the
    first loss on the scan, and a band of instability narrower than the ratio elsewhere can
    be missed.

    Parameters
    ----------
    gains : Gains
        Controller gains.
    bounds : PlantBounds
        λ_m, λ_M, kg.
    stiffness : Environment, (float, float) or float
        Stiffness range, N/m.
    delay : bool
        One-sample delay.
    sensor : SensorSpec, optional
        Force sensor filter and delay in the loop.
    loop : DigitalLoop, optional
        The digital loop whose sensor chain and computation delay are kept while T is
        scanned (the delay stays in samples); given, it replaces ``sensor`` and ``delay``.
        A filter's cut-off caps the scan below its Nyquist period ``1/(2 f_c)``.
    options : PeriodSearch, optional
        How the largest stable sample period is searched; default ``PeriodSearch()``.
    **settings
        Fields of :class:`PeriodSearch`, each overriding ``options``.

    Returns
    -------
    SamplePeriodLimit
    """
    _opts = merged_options(PeriodSearch, options, settings, owner='max_sample_period')
    vertices, n_grid, normal, t_min = _opts.vertices, _opts.n_grid, _opts.normal, _opts.t_min
    t_max, rtol, ratio = _opts.t_max, _opts.rtol, _opts.ratio
    sensor, delay = _parts(loop, sensor, delay)
    capped = ""
    if sensor is not None and sensor.cutoff_hz is not None:
        t_nyq = 0.5 / float(sensor.cutoff_hz) * (1.0 - 1e-9)
        if t_nyq < float(t_max):
            t_max = t_nyq
            capped = (f"; the scan ends at T = 1/(2 f_c) = {t_nyq:.4g} s, where the filter's "
                      f"cut-off reaches the Nyquist frequency")
    lo_t, hi_t = _period(t_min), _period(t_max)
    if lo_t >= hi_t:
        raise SpecError("t_min", f"t_min = {lo_t!r} must be below t_max = {hi_t!r}.")

    n = unit_normal(normal, stiffness)
    pts = _samples(bounds, stiffness, n, vertices, n_grid)
    loops = _loops(gains, pts, n, sensor)  # once: only T changes below

    def verdict(t: float) -> SampledVerdict:
        return _verdict_over(loops, pts, bounds, _period(t), bool(delay), sensor)

    def stable(t: float) -> tuple[bool, SampledVerdict]:
        v = verdict(t)
        return v.stable, v

    extra = []
    for B, k in pts:  # ω² = k nᵀB⁻¹n: the inertia along n is 1/(nᵀB⁻¹n)
        band = nyquist_band_period(gains.kd, 1.0 / float(n @ np.linalg.solve(B, n)), k)
        if band is not None:
            extra.append(math.sqrt(band[0] * band[1]))
    # The one geometric-scan-then-bisection search (shared with envelope.k_max_sampled).
    good, good_v, bad, bad_v = first_loss(stable, lo_t, hi_t, rtol, ratio=ratio, extra=extra)
    how = scan_method(ratio) + capped
    if good is None:
        return SamplePeriodLimit(0.0, None, bad_v, bool(delay), (0.0, lo_t), how)
    if bad is None:
        return SamplePeriodLimit(good, good_v, None, bool(delay), (good, good), how)
    return SamplePeriodLimit(good, good_v, bad_v, bool(delay), (good, bad), how)


#: The names the envelope work gave the sensor loop and its verdict: :func:`discrete_closed_loop`
#: and :func:`sampled_verdict` take ``sensor=`` themselves (one code path with and without it).
sensor_closed_loop = discrete_closed_loop
sensor_verdict = sampled_verdict

__all__ += ["sensor_chain", "sensor_closed_loop", "sensor_verdict", "nyquist_band_period",
            "nyquist_band_stiffness"]

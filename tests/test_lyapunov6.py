"""V = ½ zᵀ P z of (29)-(30) for the whole arm (m = 6): the shipped form, an independent
block evaluation, and the equilibrium (V(t) of a 6-joint run)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from lyapforce.analysis.closedloop import (
    EquilibriumInputs,
    equilibrium_integral,
    lyapunov_value,
    lyapunov_values,
)
from lyapforce.spec import Gains

GAINS = Gains(kp=5000.0, kd=500.0, kf=0.3, ki=4.0)
RHO, K = 4.8, 2.0e4


def _spd(rng: np.random.Generator, m: int) -> np.ndarray:
    A = rng.standard_normal((m, m))
    return A @ A.T + m * np.eye(m)


def _unit(rng: np.random.Generator) -> np.ndarray:
    n = rng.standard_normal(3)
    return n / np.linalg.norm(n)


def test_shipped_P6_is_the_m6_derivations_P_at_random_points(rng: np.random.Generator) -> None:
    """The lambdified form against the symbolic P of :func:`derive_general` evaluated by sympy
    (rtol 1e-12 of the largest entry)."""
    from lyapforce.analysis.closedloop import forms
    from lyapforce.derivation.general import derive_general

    d = derive_general(6)
    P, Bs = d.objects["P"], d.objects["B"]
    syms = {str(s): s for s in P.free_symbols}
    for _ in range(3):
        B, n = _spd(rng, 6), _unit(rng)
        sub = {Bs[i, j]: B[i, j] for i in range(6) for j in range(6)}
        sub.update({syms["k_P"]: GAINS.kp, syms["k_F"]: GAINS.kf, syms["k_I"]: GAINS.ki, syms["rho"]: RHO,
                    syms["k"]: K, syms["n_1"]: n[0], syms["n_2"]: n[1], syms["n_3"]: n[2]})
        ref = np.array(P.xreplace(sub).evalf(), dtype=float)
        got = forms()["P6"](kp=GAINS.kp, kd=GAINS.kd, kf=GAINS.kf, ki=GAINS.ki, rho=RHO, k=K, B6=B, n=n)
        assert got.shape == (13, 13)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_V6_with_a_block_diagonal_B_is_V3_plus_the_orientation_block(rng: np.random.Generator) -> None:
    """Independent evaluation: with n = (n_p, 0) and B = blockdiag(B_p, B_o), (30) splits into
    the m = 3 P on (ẋ_p, e_p, s_n) and, on (ẋ_o, e_o), [[B_o, −ρB_o], [−ρB_o, k_P I]] (the
    tangential stiffness k_P of the e-block): V6 = V3 + ½ ẋ_oᵀB_oẋ_o − ρ ẋ_oᵀB_o e_o + ½ k_P |e_o|²."""
    for _ in range(20):
        Bp, Bo, n = _spd(rng, 3), _spd(rng, 3), _unit(rng)
        B = np.zeros((6, 6))
        B[:3, :3], B[3:, 3:] = Bp, Bo
        v, e, s = rng.standard_normal(6), rng.standard_normal(6) * 0.01, rng.standard_normal() * 1e-3
        V6 = lyapunov_value(GAINS, B, K, RHO, np.concatenate([v, e, [s]]), n)
        V3 = lyapunov_value(GAINS, Bp, K, RHO, np.concatenate([v[:3], e[:3], [s]]), n)
        vo, eo = v[3:], e[3:]
        extra = 0.5 * vo @ Bo @ vo - RHO * vo @ Bo @ eo + 0.5 * GAINS.kp * eo @ eo
        assert V6 == pytest.approx(V3 + extra, rel=1e-12, abs=1e-12 * (abs(V3) + abs(extra)))


def test_V6_vanishes_at_the_6d_equilibrium_and_is_positive_off_it(rng: np.random.Generator) -> None:
    """Along made-up 6-D states: V = 0 at x = x∞ (position of (12), orientation at x_d's), ẋ = 0
    and the equilibrium force integral; V > 0 for states off it (P ≻ 0 at these gains)."""
    n, x0 = np.array([0.0, 0.0, -1.0]), np.array([0.4, 0.0, 0.15])
    x_d = np.array([0.4, 0.0, 0.13, 0.01, -0.02, 0.005])
    at = EquilibriumInputs(n, x0, K, x_d, 10.0)
    w_inf = equilibrium_integral(GAINS, n=n, x0=x0, k=K, x_d=x_d[:3], f_dn=10.0)
    x_inf_p = x0 + n * 10.0 / K + (np.eye(3) - np.outer(n, n)) @ (x_d[:3] - x0)
    x_inf = np.concatenate([x_inf_p, x_d[3:]])
    B = np.stack([_spd(rng, 6) for _ in range(30)])
    x = x_inf + np.vstack([np.zeros(6), 1e-3 * rng.standard_normal((29, 6))])
    xdot = np.vstack([np.zeros(6), 1e-2 * rng.standard_normal((29, 6))])
    w = np.tile(np.concatenate([w_inf, np.zeros(3)]), (30, 1))
    V = lyapunov_values(B, xdot, x, w, gains=GAINS, rho=RHO, at=at)
    assert V.shape == (30,)
    assert abs(V[0]) <= 1e-12 * np.abs(V[1:]).max()
    assert np.all(V[1:] > 0)


def test_a_mismatched_B_is_refused_naming_it() -> None:
    from lyapforce.errors import SpecError

    with pytest.raises(SpecError, match="B must be 6×6"):
        lyapunov_value(GAINS, np.eye(3), K, RHO, np.zeros(13), (0.0, 0.0, 1.0))


def test_the_m6_derivation_proves_what_V_of_the_whole_arm_uses() -> None:
    from lyapforce.derivation.general import derive_general

    proofs = {p.name: p for p in derive_general(6).proofs}
    assert proofs["22_position"].holds and proofs["12_orientation"].holds
    assert sp.sympify(proofs["22_position"].residual) == 0


def test_deriving_in_place_runs_the_m6_derivation_only_for_an_m6_form(rng: np.random.Generator) -> None:
    """Without valid shipped results the forms are derived in the process; the m = 6
    derivation then runs only when an m = 6 form is first evaluated, and its P6 equals the
    shipped one (rtol 1e-12)."""
    from lyapforce.derivation import codegen, general
    from lyapforce.derivation.results import numeric_forms

    codegen.derived_forms.cache_clear()
    general.derive_general.cache_clear()
    forms = codegen.derived_forms()
    assert "P6" in forms.forms and general.derive_general.cache_info().currsize == 0
    kw = dict(kp=GAINS.kp, kd=GAINS.kd, kf=GAINS.kf, ki=GAINS.ki, rho=RHO, k=K, B6=_spd(rng, 6), n=_unit(rng))
    got = forms["P6"](**kw)
    assert general.derive_general.cache_info().currsize == 1
    assert forms["P6"].args == numeric_forms()["P6"].args and forms["P6"].shape == (13, 13)
    np.testing.assert_allclose(got, numeric_forms()["P6"](**kw), rtol=1e-12, atol=1e-12)

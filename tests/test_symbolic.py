"""lyapforce.derivation.symbolic: proofs by residual, numeric cross-checks at random points, errata verdicts.

Every sympy result is evaluated at random points (random SPD B, random symmetric dB/dx_k,
random unit n, random gains) and compared with an independent numpy computation: the
closed loop against the plant (2) + contact (6) + control law (16) integrated state by
state, V-dot against a finite-difference derivative of V along the flow, the conditions
against hand-written slacks and against the eigenvalues of their blocks.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy as sp

from lyapforce.derivation import paper
from lyapforce.derivation.results import numeric_forms
from lyapforce.derivation.symbolic import SYMBOLS, derive, reduce_unit_normal
from lyapforce.errors import SpecError
from lyapforce.tolerances import FINITE_DIFFERENCE_RTOL, SYMBOLIC_NUMERIC_RTOL

D = derive()
EXPECTED_ERRATA = {"36", "38", "39", "43"}
ALL_EQS = [str(i) for i in range(12, 44)]
SEEDS = [1, 2, 3, 4, 5]


# --------------------------------------------------------------------------- proofs
@pytest.mark.parametrize("proof", D.proofs, ids=[p.name for p in D.proofs])
def test_every_identity_reduces_to_zero(proof):
    assert proof.holds, f"{proof.statement}: residual {proof.residual}"
    assert proof.residual == "0"


def test_derive_is_cached():
    assert derive() is D


def test_isotropic_channels_are_proven_for_every_unit_normal():
    """The channels of F0(beta I) rest on proofs (invariance, factorisation, Routh, k limit), which hold."""
    wanted = {"iso_F0", "iso_normal_channel", "iso_tangential_channel", "iso_channel_polynomials", "iso_factorises",
              "iso_coefficients_positive", "iso_tangential_hurwitz", "iso_routh", "iso_margin", "iso_k_limit"}
    held = {p.name: p.holds for p in D.proofs_for("27")}
    assert wanted <= set(held) and all(held[name] for name in wanted)
    # the coefficients hold only the gains, beta, k and lambda_M: neither n nor B is left in them
    allowed = {SYMBOLS[name] for name in ("kp", "kd", "kf", "ki", "beta", "k", "lambda_max")}
    for key in ("charpoly_normal", "charpoly_tangential", "hurwitz_normal", "routh_margin", "routh_k_limit"):
        assert sp.sympify(D.objects[key]).free_symbols <= allowed, key


def test_every_equation_12_to_43_is_reported():
    assert [c.eq for c in D.equations] == ALL_EQS
    for c in D.equations:
        assert c.printed == paper.PRINTED[c.eq].text
        assert c.derived and c.note


def test_errata_verdicts():
    differs = {c.eq for c in D.equations if not c.agrees}
    assert differs == EXPECTED_ERRATA


@pytest.mark.parametrize(
    ("name", "holds"),
    [("27_printed", True), ("30_printed", True), ("32_printed", True), ("33_printed", True),
     ("34_printed", True), ("36_printed", False), ("36_read_sdot", True), ("39_printed", False),
     ("40_printed", True)],
    ids=lambda v: str(v),
)
def test_comparisons_with_the_print(name, holds):
    comp = {p.name: p for p in D.comparisons}[name]
    assert comp.holds is holds


def test_s_n_erratum_is_exactly_the_sdot_term():
    """(36) printed minus derived = -k(rho k'_F - k_I)(s_n^2 - (n^T e)^2): nothing else differs."""
    s = D.symbols
    n, e = s["n"], s["e"]
    ns = _ns()
    printed = paper.build_printed("36", ns)
    derived = D.objects["Vdot_36"].subs(s["sdot_n"], (n.T * e)[0, 0])
    diff = reduce_unit_normal(printed - derived, n)
    expected = reduce_unit_normal(-D.sdot_coefficient * (s["s_n"] ** 2 - (n.T * e)[0, 0] ** 2), n)
    assert sp.expand(diff - expected) == 0


def test_conditions_are_derived_not_transcribed():
    kp, kd, kf, ki, rho, lam, phi = (SYMBOLS[k] for k in ("kp", "kd", "kf", "ki", "rho", "lambda_max", "phi"))
    c = D.conditions
    assert sp.simplify(c["41"].lhs - c["41"].rhs - (kd - rho * lam - rho * phi / 2 - rho * kd**2 / (4 * kp))) == 0
    assert sp.simplify(c["42"].lhs - c["42"].rhs - (rho * (1 + kf) - ki)) == 0
    assert sp.simplify(c["43"].lhs - c["43"].rhs - (kp - rho**2 * lam)) == 0
    assert D.condition_checks["41"].agrees and D.condition_checks["42"].agrees
    assert not D.condition_checks["43"].agrees
    assert D.condition_checks["43"].dimensionally_consistent == (True, False)
    for eq in ("41", "42"):
        assert D.condition_checks[eq].dimensionally_consistent == (True, True)


def test_sdot_coefficient():
    k, kf, ki, rho = (SYMBOLS[n] for n in ("k", "kf", "ki", "rho"))
    assert sp.expand(D.sdot_coefficient - k * (rho * (1 + kf) - ki)) == 0


def test_reduce_unit_normal():
    n = D.symbols["n"]
    n1, n2, n3 = n
    assert reduce_unit_normal(n1**2 + n2**2 + n3**2 - 1, n) == 0
    assert sp.expand(reduce_unit_normal(n3**3, n) - n3 * (1 - n1**2 - n2**2)) == 0
    assert reduce_unit_normal(n3, n) == n3


def test_document_is_json():
    doc = json.loads(json.dumps(D.to_document()))
    assert {e["eq"] for e in doc["equations"]} == set(ALL_EQS)
    assert doc["all_proofs_hold"] is True


# --------------------------------------------------------------------------- numeric forms
def _random_params(rng: np.random.Generator, size: int) -> dict[str, np.ndarray]:
    return {
        "kp": rng.uniform(10, 1e4, size),
        "kd": rng.uniform(1, 500, size),
        "kf": rng.uniform(0.01, 5, size),
        "ki": rng.uniform(0.01, 50, size),
        "rho": rng.uniform(1e-3, 5, size),
        "lambda_max": rng.uniform(0.1, 20, size),
        "lambda_min": rng.uniform(0.05, 0.1, size),
        "phi": rng.uniform(0, 20, size),
        "beta": rng.uniform(0.1, 20, size),
        "k": rng.uniform(1e2, 1e6, size),
    }


def _hand_slacks(p: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {
        "41": p["kd"] - p["rho"] * p["lambda_max"] - p["rho"] * p["phi"] / 2 - p["rho"] * p["kd"] ** 2 / (4 * p["kp"]),
        "42": p["rho"] * (1 + p["kf"]) - p["ki"],
        "43": p["kp"] - p["rho"] ** 2 * p["lambda_max"],
    }


def _hand_scale(p: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {
        "41": p["kd"] + p["rho"] * p["lambda_max"] + p["rho"] * p["phi"] / 2 + p["rho"] * p["kd"] ** 2 / (4 * p["kp"]),
        "42": p["rho"] * (1 + p["kf"]) + p["ki"],
        "43": p["kp"] + p["rho"] ** 2 * p["lambda_max"],
    }


@pytest.mark.parametrize("eq", ["41", "42", "43"], ids=lambda e: f"eq{e}")
def test_slack_and_condition_match_hand_numpy(rng, eq):
    p = _random_params(rng, 2000)
    nf = numeric_forms()
    slack = nf.slack[eq](**p)
    hand = _hand_slacks(p)[eq]
    scale = _hand_scale(p)[eq]  # sum of |terms|: the size rounding errors are relative to
    assert np.all(np.abs(slack - hand) <= SYMBOLIC_NUMERIC_RTOL * scale)
    clear = np.abs(hand) > 1e-6 * scale
    assert np.array_equal(nf.conditions[eq](**p)[clear], (hand > 0)[clear])
    assert nf.conditions[eq](**p).dtype == bool


def _hand_blocks(p: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    r, kp, kd, kf, ki = p["rho"], p["kp"], p["kd"], p["kf"], p["ki"]
    lam, phi, beta = p["lambda_max"], p["phi"], p["beta"]
    q = np.empty(r.shape + (2, 2))
    q[..., 0, 0] = kd - r * lam - r * phi / 2
    q[..., 0, 1] = q[..., 1, 0] = -r * kd / 2
    q[..., 1, 1] = r * kp
    pxe = np.empty_like(q)
    pxe[..., 0, 0] = beta
    pxe[..., 0, 1] = pxe[..., 1, 0] = -r * beta
    pxe[..., 1, 1] = kp
    ps = np.empty_like(q)
    ps[..., 0, 0] = r * ki
    ps[..., 0, 1] = ps[..., 1, 0] = ki
    ps[..., 1, 1] = 1 + kf
    return {"Q38": q, "P40_xe": pxe, "P40_s": ps}


@pytest.mark.parametrize("name", ["Q38", "P40_xe", "P40_s"])
def test_blocks_match_hand_numpy(rng, name):
    p = _random_params(rng, 500)
    got = numeric_forms().blocks[name](**p)
    want = _hand_blocks(p)[name]
    assert got.shape == (500, 2, 2)
    np.testing.assert_allclose(got, want, rtol=SYMBOLIC_NUMERIC_RTOL, atol=0)


@pytest.mark.parametrize(("eq", "block", "beta_is"), [("41", "Q38", None), ("42", "P40_s", None), ("43", "P40_xe", "lambda_max")])
def test_condition_iff_block_positive_definite(rng, eq, block, beta_is):
    """Each condition holds exactly where its 2x2 block is positive definite (away from the boundary)."""
    p = _random_params(rng, 3000)
    if beta_is:
        p["beta"] = p[beta_is]
    nf = numeric_forms()
    eig_min = np.linalg.eigvalsh(nf.blocks[block](**p))[..., 0]
    slack = nf.slack[eq](**p)
    clear = np.abs(slack) > 1e-6 * (np.abs(slack).max())
    assert clear.sum() > 2500
    assert np.array_equal((eig_min > 0)[clear], nf.conditions[eq](**p)[clear])


def test_rho_window_is_where_all_conditions_hold(rng):
    nf = numeric_forms()
    p = _random_params(rng, 200)
    lo = nf.rho_lower["42"](**p)
    hi = np.minimum(nf.rho_upper["41"](**p), nf.rho_upper["43"](**p))
    np.testing.assert_allclose(lo, p["ki"] / (1 + p["kf"]), rtol=SYMBOLIC_NUMERIC_RTOL)
    hand41 = p["kd"] / (p["lambda_max"] + p["phi"] / 2 + p["kd"] ** 2 / (4 * p["kp"]))
    np.testing.assert_allclose(nf.rho_upper["41"](**p), hand41, rtol=SYMBOLIC_NUMERIC_RTOL)
    np.testing.assert_allclose(nf.rho_upper["43"](**p), np.sqrt(p["kp"] / p["lambda_max"]), rtol=SYMBOLIC_NUMERIC_RTOL)
    rhos = np.geomspace(1e-4, 1e3, 400)[:, None]
    q = {**{k: v[None, :] for k, v in p.items()}, "rho": rhos}
    all_hold = nf.conditions["41"](**q) & nf.conditions["42"](**q) & nf.conditions["43"](**q)
    inside = (rhos > lo[None, :]) & (rhos < hi[None, :])
    edge = np.minimum(np.abs(rhos / lo[None, :] - 1), np.abs(rhos / hi[None, :] - 1)) < 1e-9
    assert np.array_equal(all_hold[~edge], inside[~edge])


def test_numeric_form_keywords():
    nf = numeric_forms()
    with pytest.raises(SpecError, match="ki"):
        nf.conditions["42"](rho=1.0, kf=1.0)
    out = nf.slack["42"](rho=np.ones((2, 3)), kf=1.0, ki=np.zeros(3), unused=5)
    assert out.shape == (2, 3)
    np.testing.assert_allclose(out, 2.0)
    assert nf.blocks["P40_s"](rho=1.0, kf=1.0, ki=1.0).shape == (2, 2)


def test_printed_43_alone_admits_an_indefinite_lyapunov_function():
    """lambda_M = 0.5 kg, rho = 1/s, k_P = 0.3 N/m: the printed (43) alone holds, V is not positive definite."""
    lam, rho, kp = 0.5, 1.0, 0.3
    assert kp > rho**2 * lam**2  # printed (43)
    assert not numeric_forms().conditions["43"](kp=kp, rho=rho, lambda_max=lam)
    B = np.diag([lam, 0.3, 0.2])  # lambda_M along a tangential direction (n = e_3)
    Pxe = np.block([[B, -rho * B], [-rho * B, kp * np.eye(3)]])
    assert np.linalg.eigvalsh(Pxe)[0] < 0


# --------------------------------------------------------------------------- random plants
def _random_point(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(3, 3))
    B = a @ a.T + 3 * np.eye(3)
    dB = np.array([(lambda m: (m + m.T) / 2)(rng.normal(size=(3, 3))) for _ in range(3)])  # dB/dx_k
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    gains = dict(kp=rng.uniform(50, 500), kd=rng.uniform(5, 50), kf=rng.uniform(0.1, 2), ki=rng.uniform(0.1, 5),
                 rho=rng.uniform(0.05, 1), k=rng.uniform(10, 1000))
    return dict(B=B, dB=dB, n=n, v=rng.normal(size=3), e=rng.normal(size=3), s=rng.normal(), x=rng.normal(size=3),
                x_d=rng.normal(size=3), x0=rng.normal(size=3), f_dn=rng.uniform(1, 20), g=rng.normal(size=3), **gains)


def _christoffel(dB: np.ndarray, v: np.ndarray) -> np.ndarray:
    return 0.5 * (np.einsum("kij,k->ij", dB, v) + np.einsum("jik,k->ij", dB, v) - np.einsum("ijk,k->ij", dB, v))


def _subs(pt: dict, C: np.ndarray | None = None) -> dict:
    s = D.symbols
    m: dict = {}
    for i in range(3):
        for j in range(3):
            m[s["B"][i, j]] = pt["B"][i, j]
            m[s["Binv"][i, j]] = np.linalg.inv(pt["B"])[i, j]
            m[s["C"][i, j]] = (C if C is not None else _christoffel(pt["dB"], pt["v"]))[i, j]
            for kk in range(3):
                m[s["dB"][kk][i, j]] = pt["dB"][kk][i, j]
        m[s["n"][i]] = pt["n"][i]
        m[s["xdot"][i]] = pt["v"][i]
        m[s["e"][i]] = pt["e"][i]
    m[s["s_n"]] = pt["s"]
    m[s["sdot_n"]] = float(pt["n"] @ pt["e"])
    for name in ("kp", "kd", "kf", "ki", "rho", "k"):
        m[SYMBOLS[name]] = pt[name]
    return m


def _num(expr, m: dict) -> np.ndarray:
    syms = sorted(expr.free_symbols, key=str)
    missing = [s_ for s_ in syms if s_ not in m]
    assert not missing, missing
    return np.array(sp.lambdify(syms, expr, "numpy")(*[m[s_] for s_ in syms]), dtype=float)


def _rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-300))


@pytest.mark.parametrize("seed", SEEDS, ids=[f"seed{s}" for s in SEEDS])
def test_christoffel_matches_numpy_and_is_skew(seed):
    pt = _random_point(seed)
    m = _subs(pt)
    C = _christoffel(pt["dB"], pt["v"])
    assert _rel(_num(D.objects["christoffel"], m), C) < SYMBOLIC_NUMERIC_RTOL
    Bdot = np.einsum("kij,k->ij", pt["dB"], pt["v"])
    S = Bdot - 2 * C
    assert np.max(np.abs(S + S.T)) < SYMBOLIC_NUMERIC_RTOL * np.max(np.abs(S))
    grad = np.array([pt["v"] @ pt["dB"][i] @ pt["v"] for i in range(3)])
    lhs = (C - Bdot) @ pt["v"]
    assert _rel(lhs, -grad / 2) < SYMBOLIC_NUMERIC_RTOL  # (35)


@pytest.mark.parametrize("seed", SEEDS, ids=[f"seed{s}" for s in SEEDS])
def test_closed_loop_matches_plant_contact_and_control_law(seed):
    """F z (27) equals the acceleration of (2) under (6) and (16), computed from scratch in numpy."""
    pt = _random_point(seed)
    n, k, B = pt["n"], pt["k"], pt["B"]
    C = _christoffel(pt["dB"], pt["v"])
    F = _num(D.objects["F"], _subs(pt, C))
    z = np.concatenate([pt["v"], pt["e"], [pt["s"]]])
    # original coordinates
    nn = np.outer(n, n)
    x_inf = n * pt["f_dn"] / k + nn @ pt["x0"] + (np.eye(3) - nn) @ pt["x_d"]
    x = x_inf - pt["e"]
    d = pt["kp"] * nn @ (n * pt["f_dn"] + k * nn @ (pt["x0"] - pt["x_d"])) / k
    omega = k * (pt["s"] + n @ (nn @ d / k) / pt["ki"])  # invert (22): s_n = omega/k - n^T K^- d / k_I
    f = k * nn @ (x - pt["x0"])
    f_d = pt["f_dn"] * n
    u = (-pt["kd"] * pt["v"] + pt["kp"] * (pt["x_d"] - x) + pt["g"] + f_d + pt["kf"] * (f_d - f)
         + pt["ki"] * n * omega)
    xddot = np.linalg.solve(B, u - f - C @ pt["v"] - pt["g"])
    zdot = F @ z
    assert _rel(zdot[:3], xddot) < SYMBOLIC_NUMERIC_RTOL
    assert _rel(zdot[3:6], -pt["v"]) < SYMBOLIC_NUMERIC_RTOL
    assert abs(zdot[6] - n @ pt["e"]) <= SYMBOLIC_NUMERIC_RTOL * max(1.0, abs(n @ pt["e"]))
    # at the equilibrium the force error vanishes (13)
    assert _rel(k * nn @ (x_inf - pt["x0"]), f_d) < SYMBOLIC_NUMERIC_RTOL


@pytest.mark.parametrize("seed", SEEDS, ids=[f"seed{s}" for s in SEEDS])
def test_P_and_Vdot_match_numpy(seed):
    pt = _random_point(seed)
    n, k, B, r = pt["n"], pt["k"], pt["B"], pt["rho"]
    kp, kd, kf, ki = pt["kp"], pt["kd"], pt["kf"], pt["ki"]
    C = _christoffel(pt["dB"], pt["v"])
    m = _subs(pt, C)
    Ks = kp * np.eye(3) + (1 + kf) * k * np.outer(n, n)
    P = np.zeros((7, 7))
    P[:3, :3], P[:3, 3:6], P[3:6, :3], P[3:6, 3:6] = B, -r * B, -r * B, Ks
    P[3:6, 6] = P[6, 3:6] = ki * k * n
    P[6, 6] = r * ki * k
    assert _rel(_num(D.objects["P"], m), P) < SYMBOLIC_NUMERIC_RTOL
    F = np.zeros((7, 7))
    Binv = np.linalg.inv(B)
    F[:3, :3], F[:3, 3:6], F[:3, 6] = -Binv @ (C + kd * np.eye(3)), Binv @ Ks, ki * k * Binv @ n
    F[3:6, :3] = -np.eye(3)
    F[6, 3:6] = n
    Bdot = np.einsum("kij,k->ij", pt["dB"], pt["v"])
    Pdot = np.zeros((7, 7))
    Pdot[:3, :3], Pdot[:3, 3:6], Pdot[3:6, :3] = Bdot, -r * Bdot, -r * Bdot
    z = np.concatenate([pt["v"], pt["e"], [pt["s"]]])
    vdot = z @ (P @ F + Pdot / 2) @ z
    scale = np.abs(z) @ (np.abs(P) @ np.abs(F) + np.abs(Pdot)) @ np.abs(z)  # size of the summed terms
    for name in ("Vdot_31", "Vdot_34", "Vdot_36"):
        assert abs(float(_num(D.objects[name], m)) - vdot) <= SYMBOLIC_NUMERIC_RTOL * scale, name
    V = 0.5 * z @ P @ z
    for name in ("V_39", "V_40"):
        assert abs(float(_num(D.objects[name], m)) - V) <= SYMBOLIC_NUMERIC_RTOL * abs(V)


@pytest.mark.parametrize("seed", SEEDS, ids=[f"seed{s}" for s in SEEDS])
def test_Vdot_is_the_derivative_of_V_along_the_flow(seed):
    """Central finite difference of V = 1/2 z^T P(x) z along the flow, B(x) = B0 + sum x_k B_k."""
    pt = _random_point(seed)
    n, k, r = pt["n"], pt["k"], pt["rho"]
    kp, kd, kf, ki = pt["kp"], pt["kd"], pt["kf"], pt["ki"]
    B0, dB = pt["B"] + 5 * np.eye(3), 0.2 * pt["dB"]
    x_inf = pt["x"]

    def Bx(x):
        return B0 + np.einsum("kij,k->ij", dB, x)

    Ks = kp * np.eye(3) + (1 + kf) * k * np.outer(n, n)

    def P_of(x):
        B = Bx(x)
        P = np.zeros((7, 7))
        P[:3, :3], P[:3, 3:6], P[3:6, :3], P[3:6, 3:6] = B, -r * B, -r * B, Ks
        P[3:6, 6] = P[6, 3:6] = ki * k * n
        P[6, 6] = r * ki * k
        return P

    def V(state):
        x, v, s = state[:3], state[3:6], state[6]
        z = np.concatenate([v, x_inf - x, [s]])
        return 0.5 * z @ P_of(x) @ z

    def flow(state):
        x, v, s = state[:3], state[3:6], state[6]
        e = x_inf - x
        C = _christoffel(dB, v)
        a = np.linalg.solve(Bx(x), -(C + kd * np.eye(3)) @ v + Ks @ e + ki * k * n * s)
        return np.concatenate([v, a, [n @ e]])

    x = x_inf - pt["e"]
    state = np.concatenate([x, pt["v"], [pt["s"]]])
    h = 1e-6
    fd = (V(state + h * flow(state)) - V(state - h * flow(state))) / (2 * h)
    ptx = {**pt, "B": Bx(x), "dB": dB}
    sym = float(_num(D.objects["Vdot_34"], _subs(ptx)))
    assert abs(sym - fd) <= FINITE_DIFFERENCE_RTOL * max(abs(fd), 1.0)


@pytest.mark.parametrize("seed", SEEDS, ids=[f"seed{s}" for s in SEEDS])
def test_bound_38_dominates_Vdot(seed):
    """With lambda_M >= eig(B) and Phi >= ||sum e_i dB_i||, Vdot <= bound (38)."""
    pt = _random_point(seed)
    m = _subs(pt)
    lam = np.linalg.eigvalsh(pt["B"]).max()
    phi = np.linalg.norm(np.einsum("k,kij->ij", pt["e"], pt["dB"]), 2)
    m[SYMBOLS["lambda_max"]] = lam * 1.01
    m[SYMBOLS["phi"]] = phi * 1.01
    vdot = float(_num(D.objects["Vdot_36"], m))
    bound = float(_num(D.objects["Vdot_38_bound"], m))
    assert vdot <= bound
    Q = numeric_forms().blocks["Q38"](rho=pt["rho"], kp=pt["kp"], kd=pt["kd"], lambda_max=lam * 1.01, phi=phi * 1.01)
    w = np.concatenate([pt["v"], pt["e"]])
    coef = numeric_forms().sdot_coefficient(k=pt["k"], rho=pt["rho"], kf=pt["kf"], ki=pt["ki"])
    want = -w @ np.kron(Q, np.eye(3)) @ w - coef * (pt["n"] @ pt["e"]) ** 2
    scale = np.abs(w) @ np.kron(np.abs(Q), np.eye(3)) @ np.abs(w) + abs(coef) * (pt["n"] @ pt["e"]) ** 2
    assert abs(bound - want) <= SYMBOLIC_NUMERIC_RTOL * scale


def _ns():
    s = D.symbols
    from types import SimpleNamespace

    k = SYMBOLS["k"]
    n = s["n"]
    ns = SimpleNamespace(
        **{name: SYMBOLS[key] for name, key in (("kp", "kp"), ("kd", "kd"), ("kf", "kf"), ("ki", "ki"), ("rho", "rho"),
                                                ("k", "k"), ("lam_M", "lambda_max"), ("phi", "phi"))}
    )
    ns.B, ns.Binv, ns.C, ns.n, ns.I3 = s["B"], s["Binv"], s["C"], n, sp.eye(3)
    ns.xdot, ns.e, ns.s_n, ns.sdot_n = s["xdot"], s["e"], s["s_n"], s["sdot_n"]
    ns.Bdot, ns.S_e = D.objects["Bdot"], D.objects["S_e"]
    ns.K, ns.Kminus = k * n * n.T, n * n.T / k
    ns.x_d, ns.x0, ns.f_dn = s["x_d"], s["x0"], s["f_dn"]
    return ns


def test_41_implies_43_is_proven_and_holds_numerically(rng):
    """Derived (43) is redundant given (41): checked symbolically and at random points."""
    d = derive()
    assert any(p.name == "41_implies_43" and p.holds for p in d.proofs)
    nf = numeric_forms()
    n = 200_000
    pts = dict(
        kp=10 ** rng.uniform(-2, 5, n), kd=10 ** rng.uniform(-2, 4, n), rho=10 ** rng.uniform(-3, 2, n),
        lambda_max=10 ** rng.uniform(-2, 2, n), phi=10 ** rng.uniform(-3, 2, n) * rng.integers(0, 2, n),
    )
    holds41 = nf.conditions["41"](**pts)
    assert holds41.sum() > 1000  # the sample reaches the region where (41) holds
    assert np.all(nf.conditions["43"](**pts)[holds41])


def test_printed_43_never_widens_the_paper_set_but_can_shrink_it(rng):
    """With (41), the misprinted (43) admits nothing unsafe; for lambda_M > 1 kg it rejects safe gains."""
    nf = numeric_forms()
    n = 200_000
    kp, kd = 10 ** rng.uniform(-1, 4, n), 10 ** rng.uniform(-1, 3, n)
    rho, lam = 10 ** rng.uniform(-2, 1, n), 10 ** rng.uniform(-1, 1.5, n)
    pts = dict(kp=kp, kd=kd, rho=rho, lambda_max=lam, phi=0.0)
    printed_set = nf.conditions["41"](**pts) & (kp > rho**2 * lam**2)
    derived_set = nf.conditions["41"](**pts) & nf.conditions["43"](**pts)
    assert not np.any(printed_set & ~derived_set)
    lost = derived_set & ~printed_set
    assert lost.any() and np.all(lam[lost] > 1.0)

"""lyapforce.derivation.general: the proof rebuilt at m = 6 (and m = 3), every identity by
residual, the blocks of (41)-(43) equal to the shipped m = 3 ones; and a numeric property
check at m = 6 on random 6×6 SPD B, random ∂B/∂x_i with ‖Σ e_i ∂B/∂x_i‖ <= Φ, the
Christoffel C and unit n = (n_p, 0): for gains satisfying (41)-(43), P > 0 and V̇ <= 0 on
5000 instances, and an optimiser finds no counterexample — while it does find V̇ > 0 when
(41) fails, so the check can fail."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from lyapforce.derivation.general import derive_general
from lyapforce.derivation.results import numeric_forms
from lyapforce.derivation.symbolic import SYMBOLS, derive
from lyapforce.errors import SpecError

M = 6
GAINS = ("kp", "kd", "kf", "ki", "rho", "k")


@pytest.fixture(scope="module")
def d6():
    return derive_general(M)


@pytest.mark.parametrize("m", [3, 6])
def test_every_identity_holds_and_the_blocks_are_m3s(m: int) -> None:
    d = derive_general(m)
    bad = [(p.name, p.residual) for p in d.proofs if not p.holds]
    assert not bad
    assert len(d.proofs) >= 20
    assert d.same_as_m3 == dict.fromkeys(("Q38", "P40_xe", "P40_s", "sdot_coefficient", "41", "42", "43"), True)
    names = {p.name for p in d.proofs}
    assert {"skew", "35", "27_linear", "36", "38", "40", "40_congruence", "40_eigen"} <= names
    if m == 6:
        assert "12_orientation" in names
    # the conditions are the shipped ones, relation for relation
    for eq, rel in d.conditions.items():
        ref = derive().conditions[eq]
        assert sp.simplify((rel.lhs - rel.rhs) - (ref.lhs - ref.rhs)) == 0


def test_m_below_three_is_refused() -> None:
    with pytest.raises(SpecError, match="m >= 3"):
        derive_general(2)


def _numeric(d6):
    """P(params) and core(params, xdot) as numpy functions of the derivation's own matrices."""
    o = d6.objects
    B, dB, n_p, v = o["B"], o["dB"], o["n_p"], o["xdot"]
    b_syms = sorted(B.free_symbols, key=str)
    db_syms = sorted(set().union(*(m.free_symbols for m in dB)), key=str)
    g_syms = [SYMBOLS[g] for g in GAINS]
    args = [b_syms, db_syms, list(n_p), g_syms, list(v)]
    P = sp.lambdify(args[:4], o["P"], "numpy")
    core = sp.lambdify(args, o["core"], "numpy")
    idx_b = [tuple(int(c) - 1 for c in str(s).split("_")[1:3]) for s in b_syms]
    idx_db = []
    for s in db_syms:
        ij, kk = str(s)[2:].split(",")
        i, j = (int(c) - 1 for c in ij.split("_"))
        idx_db.append((int(kk) - 1, i, j))
    return P, core, idx_b, idx_db


def _instance(rng: np.random.Generator):
    A = rng.standard_normal((M, M))
    Bm = A @ A.T / M + 10 ** rng.uniform(-1.5, 0.5) * np.eye(M)
    Bm *= 10 ** rng.uniform(-0.5, 1.5)
    D = rng.standard_normal((M, M, M)) * 10 ** rng.uniform(-1, 1.5)
    D = 0.5 * (D + np.transpose(D, (0, 2, 1)))
    n_p = rng.standard_normal(3)
    n_p /= np.linalg.norm(n_p)
    e = rng.standard_normal(M) * 10 ** rng.uniform(-2.5, -0.5)
    lam_M = np.linalg.eigvalsh(Bm)[-1] * (1 + rng.uniform(0, 0.3))
    phi = np.linalg.norm(np.einsum("i,ijk->jk", e, D), 2) * (1 + rng.uniform(0, 0.3))
    return Bm, D, n_p, e, lam_M, phi


def _gains(rng: np.random.Generator, lam_M: float, phi: float, satisfy: bool) -> dict[str, float] | None:
    nf = numeric_forms()
    for _ in range(50):
        c = 4000
        # a quarter with k_F = 0: the derivation covers k_F >= 0 (its assumption), so must the check
        kf = np.where(rng.uniform(size=c) < 0.25, 0.0, 10 ** rng.uniform(-2, 1, c))
        g = dict(kp=10 ** rng.uniform(1, 5, c), kd=10 ** rng.uniform(0, 3.5, c), kf=kf,
                 ki=10 ** rng.uniform(-2, 2, c), rho=10 ** rng.uniform(-2, 1.5, c), k=10 ** rng.uniform(2, 6, c))
        p = dict(lambda_max=np.full(c, lam_M), phi=np.full(c, phi))
        ok41 = nf.conditions["41"](kp=g["kp"], kd=g["kd"], rho=g["rho"], **p)
        ok42 = nf.conditions["42"](rho=g["rho"], kf=g["kf"], ki=g["ki"])
        ok43 = nf.conditions["43"](kp=g["kp"], rho=g["rho"], lambda_max=p["lambda_max"])
        want = (ok41 & ok42 & ok43) if satisfy else (~ok41 & ok42 & ok43)
        hit = np.flatnonzero(want)
        if len(hit):
            return {key: float(val[hit[0]]) for key, val in g.items()}
    return None


def _pack(Bm, D, idx_b, idx_db):
    return [Bm[i, j] for i, j in idx_b], [D[k, i, j] for k, i, j in idx_db]


def test_the_derivation_assumes_k_F_nonnegative_only() -> None:
    """k_F is a nonnegative symbol (not a positive one): every sign the derivation decides, and
    so its errata table's assumption "k_F >= 0", holds at k_F = 0 too."""
    from lyapforce.derivation.symbolic import SYMBOLS

    kf = SYMBOLS["kf"]
    assert kf.is_nonnegative and kf.is_positive is None
    assert all(SYMBOLS[k].is_positive for k in ("kp", "kd", "ki", "rho", "k"))


def test_P_positive_and_Vdot_nonpositive_on_5000_instances(d6) -> None:
    """V̇ = zᵀ core(ẋ) z <= 1e-9·scale and λ_min(P) > 0 for gains satisfying (41)-(43), random
    z = (ẋ, e, s_n) with the e that (28) bounds; scale = Σ|z_i core_ij z_j|; a quarter of the
    gains have k_F = 0."""
    P, core, idx_b, idx_db = _numeric(d6)
    rng = np.random.default_rng(2026)
    done = worst = kf_zero = 0
    while done < 5000:
        Bm, D, n_p, e, lam_M, phi = _instance(rng)
        g = _gains(rng, lam_M, phi, satisfy=True)
        assert g is not None
        b, db = _pack(Bm, D, idx_b, idx_db)
        gl = [g[k] for k in GAINS]
        kf_zero += g["kf"] == 0.0
        Pm = np.array(P(b, db, n_p, gl), dtype=float)
        assert np.allclose(Pm, Pm.T)
        assert np.linalg.eigvalsh(Pm)[0] > 0, (g, lam_M, phi)
        for _ in range(4):
            v = rng.standard_normal(M) * 10 ** rng.uniform(-2, 1)
            z = np.concatenate([v, e * rng.uniform(0, 1), [rng.standard_normal() * 10 ** rng.uniform(-3, 0)]])
            ee = z[M:2 * M]
            # (28) at this e: ‖Σ e_i ∂B/∂x_i‖ <= Φ (e scaled inside the ball the bound was set on)
            assert np.linalg.norm(np.einsum("i,ijk->jk", ee, D), 2) <= phi
            C = np.array(core(b, db, n_p, gl, v), dtype=float)
            vdot = z @ C @ z
            scale = np.abs(z) @ np.abs(C) @ np.abs(z)
            assert vdot <= 1e-9 * scale, (vdot, scale, g)
            worst = max(worst, vdot / scale)
            done += 1
    assert done >= 5000
    assert kf_zero >= 100  # instances, 4 z each


def _search(core, P, b, db, n_p, gl, e_dir, D, phi, rng, starts=6):
    """Maximise V̇(z)/‖z‖² over ẋ, s_n and e in the ball where (28) holds (L-BFGS-B, random starts)."""
    from scipy.optimize import minimize

    e_max = phi / np.linalg.norm(np.einsum("i,ijk->jk", e_dir, D), 2)  # ‖S_e‖ <= Φ for |t| <= 1

    def f(y):
        v, t, s = y[:M], np.tanh(y[M]), y[M + 1]
        e = e_max * t * e_dir
        z = np.concatenate([v, e, [s]])
        C = np.array(core(b, db, n_p, gl, v), dtype=float)
        return -(z @ C @ z) / (z @ z + 1e-300)

    best = -np.inf
    for _ in range(starts):
        y0 = np.concatenate([rng.standard_normal(M), [rng.standard_normal()], [rng.standard_normal()]])
        r = minimize(f, y0, method="L-BFGS-B", options={"maxiter": 200})
        best = max(best, -float(r.fun))
    return best


def test_an_optimiser_finds_no_counterexample_and_finds_one_when_41_fails(d6) -> None:
    """On 12 instances satisfying (41)-(43) the search's best V̇/‖z‖² stays <= 1e-9 (relative);
    on instances whose gains violate (41) (with (42), (43) kept) it finds V̇ > 0 in most."""
    P, core, idx_b, idx_db = _numeric(d6)
    rng = np.random.default_rng(7)
    found_bad = 0
    tried_bad = 0
    for i in range(12):
        Bm, D, n_p, e, lam_M, phi = _instance(rng)
        b, db = _pack(Bm, D, idx_b, idx_db)
        e_dir = e / np.linalg.norm(e)
        g = _gains(rng, lam_M, phi, satisfy=True)
        gl = [g[k] for k in GAINS]
        best = _search(core, P, b, db, n_p, gl, e_dir, D, phi, rng)
        scale = max(abs(v) for v in gl) * max(1.0, np.abs(Bm).max())
        assert best <= 1e-9 * scale, (i, best, g)
        if i < 8:
            bad = _gains(rng, lam_M, phi, satisfy=False)
            if bad is None:
                continue
            tried_bad += 1
            # (41) is sufficient, not necessary: make the violation blunt (k_D far too small)
            bad["kd"] = 0.05 * bad["rho"] * lam_M
            glb = [bad[k] for k in GAINS]
            if _search(core, P, b, db, n_p, glb, e_dir, D, phi, rng) > 0:
                found_bad += 1
    assert tried_bad >= 6 and found_bad >= tried_bad - 1

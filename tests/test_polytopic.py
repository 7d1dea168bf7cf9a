"""The polytopic Lyapunov SDP: certificates re-checked numerically, away from the solver."""

from __future__ import annotations

import numpy as np
import pytest

from lyapforce.analysis import linear as L
from lyapforce.analysis import polytopic as P
from lyapforce.analysis.grid import GainGrid
from lyapforce.errors import CertificateError, SpecError
from lyapforce.spec import Gains, PlantBounds

BOUNDS = PlantBounds(lambda_max=5.0, phi=2.0, lambda_min=1.0)
K = (5.0e3, 5.0e4)
N = np.array([0.0, 0.0, -1.0])

#: A Lyapunov inequality counts as strict when its largest eigenvalue is below
#: -RECHECK_RTOL times its largest absolute eigenvalue (numpy eigvalsh, ~1e-15 accurate).
RECHECK_RTOL = 1e-10


def _strictly_negative(M: np.ndarray) -> bool:
    ev = np.linalg.eigvalsh(0.5 * (M + M.T))
    return bool(ev[-1] < -RECHECK_RTOL * np.abs(ev).max())


def _strictly_positive(M: np.ndarray) -> bool:
    return _strictly_negative(-M)


@pytest.mark.parametrize("vertices", ["isotropic", "aligned"], ids=["isotropic", "aligned"])
def test_parameter_dependent_certificate_holds_inside_the_box(rng, vertices):
    """P(B, k) from the SDP is a Lyapunov matrix at random interior (B, k), F_0 from (27)."""
    g = Gains(1000.0, 100.0, 1.0, 5.0)
    cert = P.polytopic_certificate(g, BOUNDS, K, vertices=vertices, normal=N)
    assert cert.certified and cert.status == "optimal"
    R = np.array(cert.frame)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.allclose(R[:, 2], N)
    for _ in range(40):
        k = rng.uniform(*K)
        if vertices == "isotropic":
            B = rng.uniform(1.0, 5.0) * np.eye(3)
        else:
            B = R @ np.diag(rng.uniform(1.0, 5.0, 3)) @ R.T
        Pm = cert.lyapunov_matrix(B, k)
        F = L.closed_loop_matrix(g, B, k, N)
        assert _strictly_positive(Pm)
        assert _strictly_negative(F.T @ Pm + Pm @ F)


def test_wide_inertia_range_is_certified(rng):
    """λ_m absent (fallback 1% of λ_M): a 100:1 inertia box, interior points re-checked."""
    g = Gains(1000.0, 100.0, 1.0, 5.0)
    wide = PlantBounds(lambda_max=5.0, phi=2.0)
    cert = P.polytopic_certificate(g, wide, K, normal=N)
    assert cert.certified
    for beta in np.geomspace(0.05, 5.0, 9):
        k = rng.uniform(*K)
        Pm = cert.lyapunov_matrix(beta, k)
        F = L.closed_loop_matrix(g, beta, k, N)
        assert _strictly_positive(Pm) and _strictly_negative(F.T @ Pm + Pm @ F)


def test_sdp_certifies_every_paper_certified_gain_and_more():
    """(41)–(43) at Φ = 0 ⊂ SDP-certified ⊂ stable, and the SDP adds gains (41)–(43) miss."""
    reg = P.polytopic_region(
        BOUNDS, K, GainGrid(np.geomspace(100, 5000, 6), np.geomspace(10, 500, 6), 0.0, 20.0), normal=N
    )
    sdp = np.array(reg.sdp_certified)
    pap0 = np.array(reg.paper_certified_linear)
    stable = np.array(reg.stable)
    assert not np.any(pap0 & ~sdp), "the paper's P (30) is in the SDP's family"
    assert not np.any(sdp & ~stable)
    assert reg.counts["sdp_only"] >= 3
    for kp, kd in reg.sdp_only:
        assert not L.paper_certified(kp, kd, 0.0, 20.0, 5.0, 0.0)
        assert L.isotropic_stable(kp, kd, 0.0, 20.0, 5.0, 5e4)


def test_unstable_gains_are_not_certified():
    g = Gains(1000.0, 10.0, 0.0, 5.0)  # k_D (k_P/k_max + 1) < λ_M k_I
    assert not L.isotropic_stable(g.kp, g.kd, g.kf, g.ki, 5.0, 5e4)
    cert = P.polytopic_certificate(g, BOUNDS, K, normal=N)
    assert not cert.certified
    with pytest.raises(CertificateError, match="did not certify"):
        cert.lyapunov_matrix(1.0, 1e4)


def test_decay_rate_is_certified_and_below_the_slowest_pole():
    g = Gains(1000.0, 100.0, 1.0, 5.0)
    best = P.max_decay_rate(g, BOUNDS, K, normal=N, rtol=1e-2)
    assert best.certified and best.alpha > 0
    slowest = min(
        -np.linalg.eigvals(L.closed_loop_matrix(g, b, k, N)).real.max()
        for b in (1.0, 5.0)
        for k in K
    )
    assert best.alpha <= slowest * (1 + 1e-9)
    for b in (1.0, 3.0, 5.0):
        for k in (K[0], 2e4, K[1]):
            Pm = best.lyapunov_matrix(b, k)
            F = L.closed_loop_matrix(g, b, k, N)
            assert _strictly_negative(F.T @ Pm + Pm @ F + 2 * best.alpha * Pm)


def test_common_and_full_certificates_on_a_narrow_box(rng):
    """One X for all B and k: also for unaligned B (Petersen multiplier), checked on samples."""
    g = Gains(1000.0, 100.0, 1.0, 5.0)
    narrow = PlantBounds(lambda_max=5.0, phi=2.0, lambda_min=4.5)
    ks = (9e3, 1.1e4)
    for vertices in ("isotropic", "full"):
        cert = P.polytopic_certificate(
            g, narrow, ks, vertices=vertices, lyapunov="common", normal=N
        )
        assert cert.certified, cert
        X = cert.lyapunov_matrix(5.0, 1e4)
        assert _strictly_positive(X)
        for _ in range(20):
            Q, _r = np.linalg.qr(rng.normal(size=(3, 3)))
            eig = (
                rng.uniform(4.5, 5.0, 3)
                if vertices == "full"
                else np.full(3, rng.uniform(4.5, 5.0))
            )
            B = Q @ np.diag(eig) @ Q.T
            F = L.closed_loop_matrix(g, B, rng.uniform(*ks), N)
            assert _strictly_negative(F.T @ X + X @ F)
    # the wide box has no common X for these gains (it must cover arbitrary time variation)
    assert not P.polytopic_certificate(g, BOUNDS, K, lyapunov="common", normal=N).certified


def test_clarabel_and_scs_agree():
    g = Gains(1000.0, 100.0, 1.0, 5.0)
    a = P.polytopic_certificate(g, BOUNDS, K, normal=N, solver="CLARABEL")
    b = P.polytopic_certificate(g, BOUNDS, K, normal=N, solver="SCS")
    assert a.certified and b.certified


def test_vertices_cover_the_parameter_box():
    iso = P.polytope_vertices(BOUNDS, K)
    assert len(iso) == 4
    assert {(B[0, 0], k) for B, k in iso} == {(1.0, 5e3), (1.0, 5e4), (5.0, 5e3), (5.0, 5e4)}
    al = P.polytope_vertices(BOUNDS, K, vertices="aligned", normal=N)
    assert len(al) == 16
    for B, _k in al:
        assert np.allclose(np.linalg.eigvalsh(B)[[0, -1]], [1.0, 5.0]) or np.allclose(
            np.ptp(np.linalg.eigvalsh(B)), 0.0
        )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"vertices": "cube"}, "vertices"),
        ({"lyapunov": "quartic"}, "lyapunov"),
        ({"vertices": "full", "lyapunov": "parameter"}, "common"),
    ],
    ids=["bad-vertices", "bad-lyapunov", "full-needs-common"],
)
def test_bad_modes_raise_spec_error(kwargs, match):
    with pytest.raises(SpecError, match=match):
        P.PolytopicProblem(BOUNDS, K, **kwargs)


def test_negative_alpha_is_refused():
    with pytest.raises(SpecError, match="decay rate"):
        P.polytopic_certificate(Gains(1000, 100, 1, 5), BOUNDS, K, alpha=-1.0)


def test_polytopic_region_holds_its_grid_and_matches_region_comparison():
    """The SDP map and the exact comparison on one GainGrid: same grid, same exact and (41)–(43) sets."""
    grid = GainGrid(np.geomspace(100, 5000, 3), np.geomspace(10, 500, 2), 1.0, 5.0)
    reg = P.polytopic_region(BOUNDS, K, grid, solver="SCS", show_progress=False)
    rc = L.region_comparison(BOUNDS, K, grid)
    assert reg.grid is grid and rc.grid is grid
    assert np.shape(reg.stable) == grid.shape == (2, 3)
    assert reg.stable == rc.stable
    assert reg.paper_certified == rc.certified and reg.paper_certified_linear == rc.certified_linear
    assert reg.counts["points"] == grid.size

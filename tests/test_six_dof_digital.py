"""A 6-DOF problem's digital loop: ZOH at T, the sensor chain and the integral variants.

The sampled-data figures of a 6-DOF problem are the 3-coordinate analysis with the 6×6 bounds.
That rests on one fact, checked here against an independent model: for B aligned with n =
(n_p, 0) (n an eigenvector of B, which includes B = βI), the linearised 6-D loop with the
rectangle-rule integral splits into the normal channel and one tangential channel per other
eigenvector of B, exactly as the 3-D loop does, so its spectral radius is the 3-D one at the
matching inertias; a B that couples n with another direction does not split (and differs).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from lyapforce.analysis.sampled import spectral_radius
from lyapforce.errors import SpecError
from lyapforce.spec import Gains, problem_from_dict

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ur5_6dof.toml"
#: Spectral radii of two models of the same discrete loop (eigenvalues of 13×13 and 7×7 maps).
RHO_RTOL = 1e-9


def _rho_6d(gains: Gains, B: np.ndarray, k: float, T: float, n_p: np.ndarray) -> float:
    """Spectral radius of the 6-D loop built here: state (x - x∞, ẋ, σ), σ = nᵀw.

    Plant B ẍ = u − K (x − x∞) + const, K = k n nᵀ, n = (n_p, 0); the command held over T
    (ZOH), u_j = −k_D ẋ_j − k_P (x_j − x∞) − k_F K (x_j − x∞) + k_I n σ_j + const; the
    integral σ_{j+1} = σ_j − T nᵀK (x_j − x∞) + const (the tangential part of w never moves).
    """
    m = 6
    n = np.concatenate([n_p, np.zeros(3)])
    K = k * np.outer(n, n)
    Binv = np.linalg.inv(B)
    A = np.zeros((2 * m, 2 * m))
    A[:m, m:] = np.eye(m)
    A[m:, :m] = -Binv @ K
    Bu = np.zeros((2 * m, m))
    Bu[m:] = Binv
    M = np.zeros((3 * m, 3 * m))  # ZOH: exp([[A, Bu], [0, 0]] T)
    M[:2 * m, :2 * m], M[:2 * m, 2 * m:] = A, Bu
    E = expm(M * T)
    Phi, Gam = E[:2 * m, :2 * m], E[:2 * m, 2 * m:]
    kp, kd, kf, ki = gains.kp, gains.kd, gains.kf, gains.ki
    Ku = np.hstack([-kp * np.eye(m) - kf * K, -kd * np.eye(m)])  # u on (x, ẋ)
    A_cl = np.zeros((2 * m + 1, 2 * m + 1))
    A_cl[:2 * m, :2 * m] = Phi + Gam @ Ku
    A_cl[:2 * m, 2 * m] = Gam @ (ki * n)
    A_cl[2 * m, :m] = -T * (n @ K)
    A_cl[2 * m, 2 * m] = 1.0
    return float(np.max(np.abs(np.linalg.eigvals(A_cl))))


def _frame(n_p: np.ndarray) -> np.ndarray:
    """An orthonormal basis of R⁶ whose first vector is n = (n_p, 0)."""
    Q, _ = np.linalg.qr(np.column_stack([np.concatenate([n_p, np.zeros(3)]),
                                         np.random.default_rng(0).normal(size=(6, 5))]))
    return Q * np.sign(Q[:3, 0] @ n_p)


@pytest.mark.parametrize("T", [1e-3, 4e-3])
def test_aligned_6d_loop_splits_into_the_3d_channels(T):
    gains = Gains(5000.0, 500.0, 0.5, 4.0)
    n_p = np.array([0.0, 0.3, -1.0]) / np.sqrt(1.09)
    for beta_n, beta_t, k in ((3.0, 3.0, 2e4), (2.0, 40.0, 5e3), (40.0, 2.0, 5e4), (10.0, 10.0, 1e5)):
        Q = _frame(n_p)
        B6 = Q @ np.diag([beta_n] + [beta_t] * 5) @ Q.T  # n an eigenvector, eigenvalue beta_n
        t = np.cross(n_p, [1.0, 0.0, 0.0])
        t /= np.linalg.norm(t)
        s = np.cross(n_p, t)
        B3 = beta_n * np.outer(n_p, n_p) + beta_t * (np.outer(t, t) + np.outer(s, s))
        want = spectral_radius(gains, B3, k, T, normal=n_p)
        assert _rho_6d(gains, B6, k, T, n_p) == pytest.approx(want, rel=RHO_RTOL)


def test_a_coupling_b_does_not_split():
    """The check can fail: a B coupling n with a rotational direction changes the radius."""
    gains = Gains(5000.0, 500.0, 0.5, 4.0)
    n_p = np.array([0.0, 0.0, -1.0])
    T, k = 4e-3, 1e5
    B6 = 10.0 * np.eye(6)
    B6[2, 3] = B6[3, 2] = 9.0  # couples the normal with the first orientation coordinate
    iso = spectral_radius(gains, 10.0 * np.eye(3), k, T, normal=n_p)
    assert abs(_rho_6d(gains, B6, k, T, n_p) - iso) > 1e-4


def _six_dof(**changes) -> dict:
    import tomllib

    d = tomllib.loads(EXAMPLE.read_text())
    d["simulation"]["sample_period"] = 0.001
    for table, values in changes.items():
        d[table] = {**d.get(table, {}), **values}
    return d


def test_a_six_dof_problem_takes_a_sample_period():
    p = problem_from_dict(_six_dof())
    assert p.six_dof and p.simulation.sample_period == 0.001


@pytest.mark.parametrize(("table", "values", "field"), [
    ("sensor", {"cutoff_hz": 100.0}, "sensor"),
    ("sensor", {"delay_samples": 1}, "sensor"),
    ("controller", {"integral": "in_contact"}, "controller.integral"),
    ("controller", {"approach_speed_limit": 0.02}, "controller.approach_speed_limit"),
])
def test_a_continuous_six_dof_loop_refuses_what_only_the_digital_loop_models(table, values, field):
    # the 6-joint continuous-time run has the printed integral, a stepped set point, no sampler
    d = _six_dof(**{table: values})
    d["simulation"]["sample_period"] = 0.0
    with pytest.raises(SpecError, match=field.replace(".", r"\.")) as info:
        problem_from_dict(d)
    assert "6-DOF" in info.value.message and "sample_period" in info.value.message


@pytest.mark.parametrize(("table", "values"), [
    ("sensor", {"cutoff_hz": 100.0}),
    ("sensor", {"cutoff_hz": 100.0, "filter": "analog", "filter_order": 2}),
    ("sensor", {"delay_samples": 1}),
    ("controller", {"integral": "in_contact"}),
    ("controller", {"integral": "clamped", "integral_limit": 0.5}),
    ("controller", {"approach_speed_limit": 0.02}),
    ("controller", {"computation_delay": 1}),
], ids=["digital-filter", "analog-filter", "delay", "in-contact", "clamped", "ramp", "computation-delay"])
def test_a_digital_six_dof_loop_takes_the_sensor_chain_and_the_variants(table, values):
    p = problem_from_dict(_six_dof(**{table: values}))
    assert p.six_dof and p.simulation.sample_period == 0.001


@pytest.mark.parametrize("period", [0.001, 0.0], ids=["digital", "continuous"])
def test_sensor_noise_is_refused_on_a_six_dof_problem(period):
    d = _six_dof(sensor={"noise_std": 0.1})
    d["simulation"]["sample_period"] = period
    with pytest.raises(SpecError, match=r"sensor\.noise_std") as info:
        problem_from_dict(d)
    assert "6-joint" in info.value.message

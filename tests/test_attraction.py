"""Region of attraction: the level set of V is checked by brute force and by simulation.

The simulations integrate the nonlinear closed loop (27) — B(x) and the Christoffel
C(x, ẋ) of the analytic :class:`lyapforce.plant.robots.PointRobot`, gravity compensated,
permanent elastic contact — with scipy ``solve_ivp``, started on the boundary of the
guaranteed set.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lyapforce.analysis import attraction as A
from lyapforce.errors import InfeasibleError, SpecError
from lyapforce.plant.robots import PointRobot
from lyapforce.spec import Environment, Gains, PlantBounds, Task, Workspace

E_MAX = 0.05
ENV = Environment(
    normal=(0.0, 0.0, -1.0),
    point=(0.4, 0.0, 0.15),
    stiffness=1e4,
    stiffness_min=5e3,
    stiffness_max=5e4,
)
TASK = Task(position=(0.4, 0.0, 0.13), force=10.0)
GAINS = Gains(kp=2000.0, kd=150.0, kf=2.0, ki=15.0)
ROBOT = PointRobot()

#: Relative slack accepted on V(t) being non-increasing along a simulated trajectory
#: (solve_ivp at rtol 1e-9).
V_MONOTONE_RTOL = 1e-6


def _x_inf(k: float) -> np.ndarray:
    n, x0, xd = ENV.n, ENV.x0, np.array(TASK.position)
    return n * TASK.force / k + np.outer(n, n) @ x0 + (np.eye(3) - np.outer(n, n)) @ xd  # (12)


def _bounds() -> PlantBounds:
    """Exact bounds of the point model over every x with ||x - x∞(k)|| <= e_max, k in range."""
    lo = np.minimum(_x_inf(5e3), _x_inf(5e4)) - E_MAX
    hi = np.maximum(_x_inf(5e3), _x_inf(5e4)) + E_MAX
    lm, lM, phi = ROBOT.exact_bounds(Workspace(lower=tuple(lo), upper=tuple(hi), e_max=E_MAX))
    return PlantBounds(lambda_max=lM, phi=phi, lambda_min=lm, source="point model, exact")


BOUNDS = _bounds()


def _simulate(k: float, e0: np.ndarray, v0: np.ndarray, s0: float, duration: float = 2.0):
    """Nonlinear loop (27): B ẍ + C ẋ = -k_D ẋ + (k_P I + k'_F k nnᵀ) e + k_I k n s_n."""
    g, n = GAINS, ENV.n
    xinf = _x_inf(k)
    stiff = g.kp * np.eye(3) + (1 + g.kf) * k * np.outer(n, n)

    def rhs(_t, y):
        x, xd, s = y[:3], y[3:6], y[6]
        e = xinf - x
        Bx = ROBOT.mass_matrix(x)
        C = ROBOT.coriolis_matrix(x, xd)
        xdd = np.linalg.solve(Bx, -(C + g.kd * np.eye(3)) @ xd + stiff @ e + g.ki * k * n * s)
        return np.concatenate([xd, xdd, [n @ e]])

    y0 = np.concatenate([xinf - e0, v0, [s0]])
    t = np.linspace(0.0, duration, 1500)
    sol = solve_ivp(rhs, (0.0, duration), y0, method="RK45", rtol=1e-9, atol=1e-12, t_eval=t)
    assert sol.success, sol.message
    return sol, xinf


def _V(sol, xinf, k, rho) -> np.ndarray:
    out = []
    for y in sol.y.T:
        x, xd, s = y[:3], y[3:6], y[6]
        z = np.concatenate([xd, xinf - x, [s]])
        out.append(A.lyapunov_value(GAINS, ROBOT.mass_matrix(x), k, rho, z, ENV.n))
    return np.array(out)


def test_initial_integral_state_matches_the_control_law(rng):
    """(16) with a zero integral equals (27) with s_n(0) = -k_P nᵀ(x∞ - x_d)/(k_I k) (residual)."""
    g, n = GAINS, ENV.n
    for k in (5e3, 2e4, 5e4):
        s0 = A.initial_integral_state(g, ENV, TASK, k)
        xinf = _x_inf(k)
        for _ in range(5):
            x = xinf + rng.normal(scale=0.01, size=3)
            xd = rng.normal(size=3)
            f = k * np.outer(n, n) @ (x - ENV.x0)  # (6), (8)
            fd = TASK.force * n
            law = -g.kd * xd + g.kp * (np.array(TASK.position) - x) + fd + g.kf * (fd - f)
            e = xinf - x
            paper = (
                -g.kd * xd
                + (g.kp * np.eye(3) + (1 + g.kf) * k * np.outer(n, n)) @ e
                + g.ki * k * n * s0
            )
            # the plant sees u - f - g; the law's g cancels gravity
            assert np.allclose(law - f, paper, rtol=1e-10, atol=1e-9 * np.abs(paper).max())


def test_level_bound_is_the_minimum_of_V_on_the_sphere(rng):
    """c* = min over ||e|| = e_max, ẋ, s_n and admissible B of V: never undercut, and attained."""
    roa = A.region_of_attraction(GAINS, BOUNDS, ENV, E_MAX)
    rho, c = roa.rho, roa.level
    lm, lM = BOUNDS.lambda_min, BOUNDS.lambda_max
    mins = []
    for i in range(60):
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        B = lM * np.eye(3) if i == 0 else Q @ np.diag(rng.uniform(lm, lM, 3)) @ Q.T
        k = rng.uniform(5e3, 5e4)
        P = A.lyapunov_matrix(GAINS, B, k, rho, ENV.n)
        # min over u = (ẋ, s_n) of ½zᵀPz at fixed e: Schur complement on the e block
        ie, iu = np.r_[3:6], np.r_[0:3, 6]
        S = P[np.ix_(ie, ie)] - P[np.ix_(ie, iu)] @ np.linalg.solve(
            P[np.ix_(iu, iu)], P[np.ix_(iu, ie)]
        )
        mins.append(0.5 * np.linalg.eigvalsh(S)[0] * E_MAX**2)
    mins = np.array(mins)
    assert np.all(mins >= c * (1 - 1e-9))
    assert mins[0] == pytest.approx(c, rel=1e-9)  # B = λ_M I, e tangential


def test_worst_case_value_bounds_V(rng):
    """V̄(a, b) >= V for every direction and admissible B; equal at rest with e along n."""
    rho = 8.0
    lm, lM = BOUNDS.lambda_min, BOUNDS.lambda_max
    n = ENV.n
    for _ in range(200):
        a, b, s, k = (
            rng.uniform(0, 0.05),
            rng.uniform(0, 1),
            rng.normal(scale=1e-3),
            rng.uniform(5e3, 5e4),
        )
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        B = Q @ np.diag(rng.uniform(lm, lM, 3)) @ Q.T
        e = rng.normal(size=3)
        v = rng.normal(size=3)
        z = np.concatenate([b * v / np.linalg.norm(v), a * e / np.linalg.norm(e), [s]])
        V = A.lyapunov_value(GAINS, B, k, rho, z, n)
        assert V <= A.worst_case_value(GAINS, BOUNDS, k, rho, a, b, s) * (1 + 1e-12)
    a, s, k = 0.01, 1e-3, 2e4
    z = np.concatenate([np.zeros(3), a * n, [s]])
    V = A.lyapunov_value(GAINS, 3.0 * np.eye(3), k, rho, z, n)
    assert V == pytest.approx(
        float(A.worst_case_value(GAINS, BOUNDS, k, rho, a, 0.0, s)), rel=1e-12
    )


def _starts(roa):
    """Boundary points of the guaranteed set: (label, e0, v0)."""
    n = ENV.n
    p1 = np.array([1.0, 0.0, 0.0])
    a_n, a_t = roa.guaranteed_error, roa.guaranteed_error_tangential
    b, a_b = roa.tradeoff[len(roa.tradeoff) // 2]
    return [
        ("normal+", a_n * n, np.zeros(3)),
        ("normal-", -a_n * n, np.zeros(3)),
        ("tangential", a_t * p1, np.zeros(3)),
        ("moving", a_b * n, -b * n),
        ("speed-only", np.zeros(3), roa.guaranteed_speed * p1),
    ]


@pytest.mark.parametrize("k", [5e3, 5e4], ids=["k_min", "k_max"])
def test_simulations_from_the_boundary_converge_inside_e_max(k):
    roa = A.region_of_attraction(GAINS, BOUNDS, ENV, E_MAX, task=TASK)
    assert 0 < roa.guaranteed_error < roa.guaranteed_error_tangential < E_MAX
    s0 = A.initial_integral_state(GAINS, ENV, TASK, k)
    for label, e0, v0 in _starts(roa):
        sol, xinf = _simulate(k, e0, v0, s0)
        V = _V(sol, xinf, k, roa.rho)
        assert V[0] <= roa.level * (1 + 1e-9), f"{label}: the start is outside the level set"
        err = np.linalg.norm(xinf[:, None] - sol.y[:3], axis=0)
        assert err.max() <= E_MAX, f"{label}: ||e|| left the ball"
        assert np.all(np.diff(V) <= V_MONOTONE_RTOL * V[0]), f"{label}: V increased"
        assert err[-1] <= 1e-2 * max(np.linalg.norm(e0), 1e-3), f"{label}: no convergence"
        assert abs(sol.y[6, -1]) <= 1e-2 * max(abs(s0), 1e-6)


def test_tradeoff_curve_is_monotone_and_ends_at_the_speed_limit():
    roa = A.region_of_attraction(GAINS, BOUNDS, ENV, E_MAX, task=TASK)
    speeds, errors = np.array(roa.tradeoff).T
    assert speeds[0] == 0 and errors[0] == pytest.approx(roa.guaranteed_error)
    assert np.all(np.diff(errors) <= 1e-15)
    assert speeds[-1] == pytest.approx(roa.guaranteed_speed) and errors[-1] == pytest.approx(
        0, abs=1e-9
    )
    # each point lies on the boundary V̄ = c* at the worst stiffness
    for b, a in roa.tradeoff[1:-1]:
        worst = max(
            float(A.worst_case_value(GAINS, BOUNDS, k, roa.rho, a, b, s))
            for k, s in zip(roa.stiffness_grid, roa.sigma, strict=True)
        )
        assert worst == pytest.approx(roa.level, rel=1e-9)


def test_no_region_without_the_conditions():
    bad = Gains(kp=2000.0, kd=150.0, kf=0.0, ki=50.0)  # ρ > k_I/(1 + k_F) = 50 is out of reach
    with pytest.raises(InfeasibleError, match="No ρ"):
        A.region_of_attraction(bad, BOUNDS, ENV, E_MAX)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"e_max": -1.0}, "positive radius"),
        ({"rho": 1e6}, "outside the window"),
        ({"stiffness": (5e3, 5e4), "task": TASK}, "Environment"),
    ],
    ids=["e_max", "rho", "task-needs-env"],
)
def test_bad_input_raises_spec_error(kwargs, match):
    args = {"stiffness": ENV, "e_max": E_MAX} | kwargs
    stiffness, e_max = args.pop("stiffness"), args.pop("e_max")
    with pytest.raises(SpecError, match=match):
        A.region_of_attraction(GAINS, BOUNDS, stiffness, e_max, **args)


@pytest.mark.parametrize("side", [-1, 1], ids=["just-below", "just-above"])
def test_the_region_is_empty_exactly_when_the_integral_state_alone_exceeds_the_level(side):
    """V̄(0, 0) = (k/2) ρ k_I σ² (module docstring, typed here independently of the module) against
    c* at a fixed ρ: σ a relative 1e-3 either side of the σ where the two meet. Below, the region
    has positive extent and reads as bounds; above, it is ``empty`` (every extent 0) and its text
    says so, why, and what to try, in both number styles."""
    from lyapforce.presentation.format import guaranteed_region_text

    win = A.rho_window(GAINS, BOUNDS)
    rho = 0.5 * (win[0] + win[1])
    c = A.level_set_bound(GAINS, BOUNDS, E_MAX, rho)
    k_max = ENV.stiffness_max
    sigma_crit = np.sqrt(2.0 * c / (k_max * rho * GAINS.ki))
    sigma = sigma_crit * (1.0 + side * 1e-3)
    roa = A.region_of_attraction(GAINS, BOUNDS, (ENV.stiffness_min, k_max), E_MAX, sigma=sigma, rho=rho)
    assert roa.level == pytest.approx(c, rel=1e-12)
    assert roa.rest_value == pytest.approx(0.5 * k_max * rho * GAINS.ki * sigma**2, rel=1e-9)
    extents = (roa.guaranteed_error, roa.guaranteed_error_tangential, roa.guaranteed_speed)
    for plain in (True, False):
        text = guaranteed_region_text(roa, plain=plain)
        if side < 0:
            assert not roa.empty and min(extents) > 0.0
            assert text.startswith("‖e(0)‖ ≤ ") and "empty" not in text
        else:
            assert roa.empty and extents == (0.0, 0.0, 0.0)
            assert text.startswith("empty: ") and "larger e_max" in text and "workspace.e_max" in text
            assert "‖e(0)‖ ≤" not in text


def test_an_integrator_preset_to_equilibrium_never_gives_an_empty_region():
    roa = A.region_of_attraction(GAINS, BOUNDS, ENV, E_MAX, sigma=0.0)
    assert roa.rest_value == 0.0 and not roa.empty and roa.guaranteed_error > 0.0

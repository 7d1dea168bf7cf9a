# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 04 — Beyond the paper: how conservative is it, and what more can be certified
#
# Notebook 02 ends with a short summary of these results on the point-mass example; this is
# the full walk-through. The paper's conditions (41)–(43) are *sufficient*. This notebook
# measures, on the default problem (UR5 pressing 10 N on a table, bounds estimated over the
# workspace, gains from `tune`):
#
# 1. the **exact** stability region of the linearised loop (Routh–Hurwitz, and eigenvalues
#    for B anywhere within its bounds) beside the region (41)–(43) certify;
# 2. a **less conservative certificate**: an SDP for a Lyapunov function of the linearised
#    loop valid over the whole inertia/stiffness box, and the gains it certifies that
#    (41)–(43) do not;
# 3. the **region of attraction** the paper's V guarantees inside ‖e‖ ≤ e_max;
# 4. the **digital implementation**: sampled-data stability with zero-order hold and the
#    largest sample period.
#
# Every number below is computed by `lyapforce` (`linear`, `polytopic`, `attraction`,
# `sampled`); the notebook holds no logic.

# %%
import matplotlib.pyplot as plt
import numpy as np

from lyapforce.analysis import attraction, linear, polytopic, sampled, stiffness
from lyapforce.analysis.grid import GainGrid
from lyapforce.gains.synthesis import tune
from lyapforce.plant.bounds import plant_bounds_for
from lyapforce.spec import default_problem
from lyapforce.status import POLYTOPIC_ISOTROPIC

problem = default_problem()
env = problem.environment
bounds = plant_bounds_for(problem).to_plant_bounds()
gains = tune(bounds, problem.limits, stiffness=env, design=problem.design).gains
print(bounds)
print(gains)
print(f"stiffness range: [{env.stiffness_min:g}, {env.stiffness_max:g}] N/m")

# %% [markdown]
# ## 1. Exact against certified
# Linearised at the equilibrium (ẋ = 0, so C = 0, and B = B(x∞) constant) the loop is
# ż = F₀ z. For B = βI it splits into the normal channel
# β s³ + k_D s² + (k_P + (1+k_F)k) s + k_I k and two tangential ones β s² + k_D s + k_P, so
# it is stable iff k_D (k_P + (1+k_F) k) > β k_I k — tightest at β = λ_M, k = k_max.
# `linearized_verdict` adds eigenvalues (python-control state-space objects) for isotropic,
# aligned and random unaligned B within [λ_m, λ_M] and k within its range.

# %%
verdict = linear.linearized_verdict(gains, bounds, env)
print(
    f"stable: {verdict.stable}, max Re λ = {verdict.max_real_part:.3f} 1/s over {verdict.samples} (B, k)"
)
print(
    f"worst k = {verdict.worst_k:g} N/m, worst B eigenvalues = {np.linalg.eigvalsh(verdict.worst_B).round(3)} kg"
)

# %% [markdown]
# The (k_P, k_D) plane over the problem's limits, with k_F and k_I fixed at the tuned
# values and at two other choices. "certified" uses the workspace's Φ; "certified, Φ = 0"
# is what (41)–(43) give for the linearised loop itself.

# %%
kp_grid = np.geomspace(problem.limits.kp.lo, problem.limits.kp.hi, 60)
kd_grid = np.geomspace(problem.limits.kd.lo, problem.limits.kd.hi, 60)
cases = [(gains.kf, gains.ki), (1.0, 5.0), (2.0, 20.0)]
comparisons = [linear.region_comparison(bounds, env, GainGrid(kp_grid, kd_grid, kf, ki)) for kf, ki in cases]
for rc in comparisons:
    print(
        f"k_F = {rc.grid.kf:.3g}, k_I = {rc.grid.ki:.3g}: stable {rc.stable_count}/{rc.grid.size}, "
        f"certified share {rc.certified_share:.1%} (Φ = {rc.phi:.3g} kg), "
        f"{rc.certified_linear_share:.1%} at Φ = 0, certified-but-unstable {rc.certified_unstable}"
    )

# %%
# figure: stable, certified at Φ = 0 and certified regions for each (k_F, k_I)
fig, axes = plt.subplots(1, len(comparisons), figsize=(13, 4), sharey=True)
for ax, rc in zip(axes, comparisons, strict=True):
    a = rc.arrays()
    level = a["stable"].astype(int) + a["certified_linear"].astype(int) + a["certified"].astype(int)
    ax.contourf(
        a["kp"],
        a["kd"],
        level,
        levels=[-0.5, 0.5, 1.5, 2.5, 3.5],
        colors=["#eee", "#9ecae1", "#4292c6", "#08519c"],
    )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("k_P (N/m)")
    ax.set_title(f"k_F = {rc.grid.kf:.3g}, k_I = {rc.grid.ki:.3g}")
axes[0].set_ylabel("k_D (N s/m)")
fig.suptitle("light: stable only · medium: + certified at Φ = 0 · dark: + certified with Φ")
fig.tight_layout()

# %% [markdown]
# ## 2. A less conservative certificate
# The paper's P (30) has a fixed shape. `polytopic` searches, by SDP, a Lyapunov matrix
# P(B, k) = [[B, BW], [WᵀB, S(B, k)]] (W free, S affine in (β, k)); the B⁻¹ of F₀ cancels,
# so the Lyapunov inequality is affine in (β, k) and holds on the whole box once it holds
# at the 4 vertices. The paper's P is the member W = [−ρI, 0]. Every certificate is
# re-checked in numpy before it counts.

# %%
cert = polytopic.polytopic_certificate(gains, bounds, env)
best = polytopic.max_decay_rate(gains, bounds, env)
print(f"tuned gains: SDP feasible {cert.certified} ({cert.status}, {cert.solve_time_s * 1e3:.1f} ms)")
print(
    f"decay rate α of the linearised loop with frozen isotropic B = βI and k: {best.alpha:.3f} 1/s "
    f"(slowest pole: {-verdict.max_real_part:.3f} 1/s); not a rate for the robot"
)
print("scope:", POLYTOPIC_ISOTROPIC.describe())

# %%
region = polytopic.polytopic_region(
    bounds, env, GainGrid(np.geomspace(100, 5000, 8), np.geomspace(10, 500, 8), kf=1.0, ki=5.0),
    show_progress=False,
)
print(region.counts)
print("certified by the SDP, not by (41)–(43) (k_P, k_D):")
for kp, kd in region.sdp_only:
    print(f"  ({kp:7.1f}, {kd:6.1f})")

# %% [markdown]
# A single constant X (`lyapunov="common"`) must also cover B and k varying arbitrarily in
# time; over this wide box it finds nothing, which is why the default is parameter-dependent.

# %%
common = polytopic.polytopic_certificate(gains, bounds, env, lyapunov="common")
print(f"common X over the whole box: SDP feasible {common.certified}")

# %% [markdown]
# ## 3. Region of attraction
# Φ bounds ‖Σ eᵢ ∂B/∂xᵢ‖ only for ‖e‖ ≤ e_max, so the proof holds only there. The largest
# level set of V inside that ball, worst case over B, is c* = ½(k_P − ρ²λ_M) e_max²; the
# initial conditions whose worst-case V is below c* converge without leaving the ball.
# With the integral of (16) starting at zero, s_n(0) = −k_P nᵀ(x∞ − x_d)/(k_I k).

# %%
roa = attraction.region_of_attraction(
    gains, bounds, env, problem.workspace.e_max, task=problem.task
)
print(
    f"ρ = {roa.rho:.4g} 1/s in window ({roa.rho_window[0]:.4g}, {roa.rho_window[1]:.4g}), c* = {roa.level:.4g} J"
)
print(
    f"guaranteed ‖e(0)‖ at rest: {roa.guaranteed_error * 1e3:.2f} mm any direction, "
    f"{roa.guaranteed_error_tangential * 1e3:.2f} mm in the plane (e_max = {roa.e_max * 1e3:g} mm)"
)
print(f"guaranteed ‖ẋ(0)‖ at e(0) = 0: {roa.guaranteed_speed:.3f} m/s")

# %%
# figure: guaranteed initial error against initial speed
speeds, errors = np.array(roa.tradeoff).T
fig, ax = plt.subplots(figsize=(5, 3.5))
ax.plot(speeds, errors * 1e3)
ax.set_xlabel("‖ẋ(0)‖ (m/s)")
ax.set_ylabel("largest guaranteed ‖e(0)‖ (mm)")
ax.set_title("guaranteed initial conditions (any direction)")
fig.tight_layout()

# %% [markdown]
# ## 4. Digital implementation
# Zero-order hold at period T, optional one-sample delay, force integral by forward Euler;
# the plant (arm + contact spring) discretised exactly. Stable iff the spectral radius is
# below 1 at every vertex and grid point of the box.

# %%
T = problem.simulation.sample_period
for delay in (False, True):
    v = sampled.sampled_verdict(gains, bounds, env, T, delay=delay)
    lim = sampled.max_sample_period(gains, bounds, env, delay=delay)
    print(
        f"delay={delay}: at T = {T * 1e3:g} ms spectral radius {v.spectral_radius:.5f} (stable {v.stable}); "
        f"largest T = {lim.max_period * 1e3:.3f} ms"
    )

# %%
constraint = stiffness.SamplePeriodConstraint.from_problem(problem, bounds, delay=True)
print(
    f"tune's gains meet T = {constraint.sample_period * 1e3:g} ms with a delay: {constraint.satisfied(gains)}"
)

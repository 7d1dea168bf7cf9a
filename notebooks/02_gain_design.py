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
# # 02 — Gain design: the certified region, `tune` and `repair`
#
# The paper's sufficient conditions (41)–(43) (with the erratum `k_P > ρ²λ_M` in (43)) hold
# for *some* ρ exactly when the ρ window `k_I/(1+k_F) < ρ < min(ρ_41, ρ_43)` is non-empty.
# This notebook draws the certified set in the (k_P, k_D) plane for fixed k_F, k_I, shows how
# it shrinks as the bound Φ of (28) grows, and then designs and repairs gains on the
# point-mass example (`examples/point_mass.toml`: raw bounds, no robot model needed).
#
# The notebook holds no logic: every number comes from `lyapforce.analysis.conditions` and
# `lyapforce.gains.synthesis`; the figure from `lyapforce.presentation.plots`.

# %%
# %matplotlib inline
from pathlib import Path

import lyapforce
from lyapforce import Gains, PlantBounds, load_problem
from lyapforce.analysis.attraction import region_of_attraction
from lyapforce.analysis.conditions import certified_region, check
from lyapforce.analysis.grid import GainGrid
from lyapforce.analysis.linear import region_comparison
from lyapforce.analysis.polytopic import max_decay_rate
from lyapforce.analysis.sampled import max_sample_period
from lyapforce.gains.synthesis import OBJECTIVE, repair, tune
from lyapforce.presentation.plots import plot_certified_region
from lyapforce.status import POLYTOPIC_ISOTROPIC


def find_examples() -> Path:
    """The repository's examples/ folder: above the working directory or beside the package."""
    here = Path.cwd()
    for base in (here, *here.parents, Path(lyapforce.__file__).resolve().parents[1]):
        if (base / "examples" / "point_mass.toml").is_file():
            return base / "examples"
    raise FileNotFoundError("examples/point_mass.toml not found (run from a lyapforce checkout)")


problem = load_problem(find_examples() / "point_mass.toml")
bounds = problem.bounds
print(bounds)
print("stiffness range:", problem.environment.stiffness_min, "to", problem.environment.stiffness_max, "N/m")

# %% [markdown]
# ## 1. One gain set, checked
# `check` reports the ρ window, each condition's slack at the chosen ρ, the dissipation
# margin μ (smallest eigenvalue of the −V̇ bound matrix of (38)) and the robustness factor γ*
# (how much λ_M and Φ may both grow). The verdict is the numeric certificate: eigenvalues of
# the blocks of P (40) at the worst-case inertia and of the (38) matrix.

# %%
r = check(Gains(kp=2000, kd=200, kf=1, ki=5), bounds, stiffness=problem.environment)
print("certified:", r.certified, "| ρ window:", r.rho_interval, "| ρ:", round(r.rho, 4))
for eq, c in r.conditions.items():
    print(f"  ({eq}) holds={c.holds}  slack={c.slack:.4g}  relative={c.relative_slack:.3f}")
print(r.margins)
for name, ev in r.certificate.eigenvalues.items():
    print(f"  {name:<22} λ_min = {ev[0]:.4g}")

# %% [markdown]
# ## 2. The certified region in the (k_P, k_D) plane, and how it moves with Φ
# For fixed k_F = 0 and k_I = 5 1/s. Growing Φ charges (41) with ρΦ/2: the region recedes
# towards large k_P and a band of k_D around the critical-damping-like value
# `k_D ≈ 2√((λ_M + Φ/2) k_P)`.

# %%
phis = (0.0, 4.0, 16.0, 64.0)
regions = [
    certified_region(
        GainGrid.spaced(0.0, 5.0, kp_range=(50, 4000), kd_range=(5, 400), n_kp=160, n_kd=160),
        PlantBounds(lambda_max=bounds.lambda_max, phi=phi, lambda_min=bounds.lambda_min),
    )
    for phi in phis
]
for phi, reg in zip(phis, regions, strict=True):
    print(f"Φ = {phi:5.1f} kg: {100 * reg.fraction:5.1f} % of the grid certified")
# figure: the certified (k_P, k_D) region for four values of Φ
plot_certified_region(regions)

# %% [markdown]
# ## 3. `tune`: the design
# What is maximised, exactly:

# %%
print(OBJECTIVE)

# %%
design = tune(bounds, problem.limits, stiffness=problem.environment, design=problem.design)
print(design.gains)
print(f"ρ = {design.rho:.4g} 1/s, force-loop rate ω = {design.force_rate:.4g} 1/s "
      f"(largest certified {design.force_rate_max:.4g} 1/s)")
print("margins:", design.margins)
print("worst-case linearised decay rate:", round(design.decay_rate.rate, 3), "1/s,", design.decay_rate.note)
print("active limits:", design.active_limits)
print("solver:", design.stats)

# %% [markdown]
# The tuned point on the region of its own k_F, k_I (at the nominal Φ):

# %%
g = design.gains
here = certified_region(GainGrid.spaced(g.kf, g.ki, kp_range=(50, 4000), kd_range=(5, 400), n_kp=160, n_kd=160), bounds)
# figure: the tuned gains on their certified region
plot_certified_region(here, points={"tuned": (g.kp, g.kd)})

# %% [markdown]
# ## 4. `repair`: the nearest certified gains
# A gain set with too much integral action: the window is empty. `repair` finds the nearest
# certified set in relative distance (k_F measured as 1 + k_F); with the 1-norm few gains move.

# %%
bad = Gains(kp=200, kd=20, kf=0, ki=50)
print("given gains certified:", check(bad, bounds).certified)
for norm in ("l1", "l2"):
    fix = repair(bad, bounds, problem.limits, norm=norm, stiffness=problem.environment)
    moved = ", ".join(f"{c.name}: {c.before:.4g} → {c.after:.4g} ({100 * c.relative_change:+.1f} %)"
                      for c in fix.changes if c.changed)
    print(f"{norm}: distance {fix.distance:.3f}; {moved}; γ* = {fix.margins.robustness:.3f}")

# %%
fix = repair(bad, bounds, problem.limits, robustness=1.5, stiffness=problem.environment)
print("with γ >= 1.5:", fix.gains, "| γ* =", round(fix.margins.robustness, 3))
# figure: the given and the repaired gains on the repaired gains' region
plot_certified_region(
    certified_region(GainGrid.spaced(fix.gains.kf, fix.gains.ki, kp_range=(50, 4000), kd_range=(5, 400)), bounds),
    points={"given": (bad.kp, bad.kd), "repaired (γ ≥ 1.5)": (fix.gains.kp, fix.gains.kd)},
)

# %% [markdown]
# ## 5. How conservative are (41)–(43)? (more in notebook 04)
# The linearised loop (27) at the equilibrium has an exact stable region (Routh–Hurwitz for
# B = βI, eigenvalues otherwise). The share of it that the paper's conditions certify, on a
# (k_P, k_D) grid at the tuned k_F, k_I:

# %%
stiffness = (problem.environment.stiffness_min, problem.environment.stiffness_max)
grid = GainGrid.spaced(g.kf, g.ki, kp_range=(50, 4000), kd_range=(5, 400), n_kp=40, n_kd=40)
cmp = region_comparison(bounds, stiffness, grid)
print(f"certified share of the stable grid: {cmp.certified_share:.1%} "
      f"(with Φ = 0: {cmp.certified_linear_share:.1%}); certified but unstable points: {cmp.certified_unstable}")
# figure: the exact stable set of the linearised loop beneath the certified set, same grid
plot_certified_region(
    certified_region(grid, bounds),
    stable=cmp, points={"tuned": (g.kp, g.kd)},
)

# %% [markdown]
# A parameter-dependent quadratic Lyapunov function over the inertia/stiffness polytope,
# found by an SDP and re-checked in numpy, gives a decay rate α of the *linearised* loop with
# an isotropic inertia B = βI and a stiffness k, both frozen in time: not a rate for the robot,
# whose B(x) is neither isotropic nor constant. The region of attraction expresses the
# theorem's local result as guaranteed initial errors; the largest controller period keeps the
# sampled-data loop (again linearised, B = βI) stable.

# %%
cert = max_decay_rate(g, bounds, stiffness)
print(f"polytopic SDP feasible: {cert.certified} ({cert.status}); decay rate α = {cert.alpha:.4g} 1/s "
      "of the linearised loop with frozen isotropic B = βI and k (not a rate for the robot)")
print("scope:", POLYTOPIC_ISOTROPIC.describe())
roa = region_of_attraction(g, bounds, problem.environment, e_max=0.05, task=problem.task)
print(f"guaranteed |e(0)| at rest: {1e3 * roa.guaranteed_error:.3g} mm "
      f"(in the plane {1e3 * roa.guaranteed_error_tangential:.3g} mm); |xdot(0)| at zero error: "
      f"{roa.guaranteed_speed:.3g} m/s")
for delay in (False, True):
    lim = max_sample_period(g, bounds, stiffness, delay=delay)
    print(f"largest sample period{' with one-sample delay' if delay else ''}: {1e3 * lim.max_period:.3g} ms")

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
# # 05 — The envelope: which surfaces these gains can touch, and how fast
#
# The paper's conditions (41)–(43) do not involve the surface stiffness k: in continuous
# time they certify the gains on every surface, from foam to steel. A real loop is digital,
# often with a low-pass filter on the force signal and a delay, and it is stable only up to
# some stiffness. And the force integral of law (16) runs in free space too, so the arm
# arrives at the surface with a wound-up integral: what bounces is the approach, not the
# steady state.
#
# This notebook computes, for the tuned gains of the point-mass example
# (`examples/point_mass.toml`: inertia between 2 and 6 kg, surfaces between 1e4 and 4e4 N/m,
# 5 N desired force, a 1 ms digital controller), the three numbers of its envelope:
#
# 1. the largest stiffness for which the linearised **continuous** loop is stable;
# 2. the largest stiffness for which the **digital** loop (zero-order hold at T, with the
#    sensor's filter and delay) is stable;
# 3. the largest **approach speed** of the position set point for which, after the impact,
#    the arm never leaves the surface (and the peak force stays within a limit, when one is
#    set), worst case over the stiffness range and the inertia bounds;
#
# then checks the approach limit by nonlinear simulation either side of it, draws the peak
# force over approach speed and stiffness, and compares two ways of running the integral.
#
# Scope, once for all: these are results for the *linearised* loop with a *frozen*,
# *isotropic* inertia B = βI, β in [λ_m, λ_M], and a frozen k; they are not a certificate for
# an arm whose inertia changes as it moves. Every number is computed by `lyapforce`; the
# notebook holds no logic.

# %%
# %matplotlib inline
import dataclasses
from pathlib import Path

import numpy as np

import lyapforce
from lyapforce.analysis.sampled import sensor_closed_loop
from lyapforce.gains.envelope import envelope
from lyapforce.gains.workflow import design
from lyapforce.presentation.plots import plot_envelope
from lyapforce.simulation.approach import approach_runs, approach_task
from lyapforce.spec import ControllerSpec, SensorSpec, load_problem

# The repository's examples/ folder: above the working directory, or beside the package.
here = Path.cwd()
bases = (here, *here.parents, Path(lyapforce.__file__).resolve().parents[1])
examples = next(b / "examples" for b in bases if (b / "examples" / "point_mass.toml").is_file())
problem = load_problem(examples / "point_mass.toml")
made = design(problem, show_progress=False)
gains, plant = made.gains, made.plant
env = problem.environment
print(gains)
print(f"inertia in [{plant.lambda_min:g}, {plant.lambda_max:g}] kg, "
      f"surfaces in [{env.stiffness_min:g}, {env.stiffness_max:g}] N/m, "
      f"T = {problem.simulation.sample_period * 1e3:g} ms, certified: {made.certified}")

# %%
result = envelope(problem, design=made)
print(result.summary())

# %% [markdown]
# ## 1. How stiff a surface
#
# Linearised in contact, with B = βI, the loop along the normal has the characteristic
# polynomial β s³ + k_D s² + (k_P + (1 + k_F) k) s + k_I k. Routh's condition
# k_D (k_P + (1 + k_F) k) > β k_I k is affine in k: the loop is stable on every surface when
# (1 + k_F) k_D ≥ λ_M k_I, which gains certified by (41)–(43) always satisfy, and otherwise up
# to k_D k_P / (λ_M k_I − (1 + k_F) k_D). The digital loop has no such closed form: its
# limit is found by scanning k and bisecting on the largest spectral radius of the exact
# zero-order-hold loop over the inertia range.

# %%
k_cont = result.k_max_continuous
print("continuous loop:", "stable on every surface" if k_cont is None else f"stable up to {k_cont:.4g} N/m")
limit = result.k_max_sampled
print(f"digital loop at T = {limit.sample_period * 1e3:g} ms: stable up to {limit.k_max:.4g} N/m "
      f"({limit.status}); the inertia that fails first is {limit.worst_beta:.3g} kg")

# %% [markdown]
# Either side of the digital limit, the largest spectral radius of the sampled loop over the
# inertias checked: below 1 just under the limit, above 1 just over it.

# %%
for factor in (0.98, 1.02):
    k = factor * limit.k_max
    radius = max(
        np.max(np.abs(np.linalg.eigvals(sensor_closed_loop(gains, beta, k, limit.sample_period,
                                                           sensor=problem.sensor))))
        for beta in limit.betas
    )
    print(f"k = {k:.4g} N/m: largest spectral radius {radius:.6f}")

# %% [markdown]
# A force filter and a delay move that limit. The same gains with a 100 Hz first-order
# low-pass on the force signal, and then also with a delay of one sample:

# %%
for sensor in (SensorSpec(cutoff_hz=100.0), SensorSpec(cutoff_hz=100.0, delay_samples=1)):
    other = envelope(dataclasses.replace(problem, sensor=sensor), design=made, confirm=False, figure=False)
    print(other.summary())

# %% [markdown]
# ## 2. How fast an approach
#
# The arm starts at rest 2 cm off the surface, and the set point moves into the surface at a
# constant speed. The approach limit comes from the exact response of the linearised normal
# loop (a point mass β along the normal, the digital law with its zero-order hold, the
# integral accumulated in free space, the exact impact instant, then the linear spring),
# worst case over a 3 × 3 grid of inertia and stiffness. A run fails when it loses contact
# after the impact, or when its peak force exceeds `design.max_force` (not set in this
# problem, so only a bounce counts).

# %%
a = result.approach
print(f"largest bounce-free approach speed: {a.speed_max:.4g} m/s ({a.integral} integral)")
print(f"worst peak force there: {a.peak_force:.4g} N ({a.peak_force / problem.task.force:.3g} × f_d), "
      f"impact speed {a.impact_speed:.3g} m/s")
print(f"just above it, β = {a.worst_beta:g} kg on k = {a.worst_stiffness:g} N/m {a.failure}")

# %% [markdown]
# The linearised limit is then checked on the nonlinear model: a point mass with unilateral
# contact, integrated with RK4 under the same digital law, sensor and integral, at 5 % below
# and 5 % above the limit, on the inertia and stiffness that fail first.

# %%
for check in result.checks:
    expected = "no bounce" if check.predicted_ok else "a bounce"
    print(f"{check.speed:.4g} m/s: expected {expected}; simulated peak {check.peak_force:.4g} N, "
          f"{check.contact_losses} contact loss(es); agrees: {check.agrees}")

# %% [markdown]
# ## 3. Peak force over approach speed and stiffness
#
# The peak normal force after the impact (left) and its ratio to the desired force (right),
# at the largest inertia, over surfaces from foam (1e3 N/m) to steel (1e7 N/m). Hatched cells
# lose contact; the dotted lines bound the problem's stiffness range and the horizontal line
# is the approach limit.

# %%
# figure: peak force and overshoot ratio over approach speed and stiffness
plot_envelope(result)

# %% [markdown]
# ## 4. The integral in free space: always, or only in contact
#
# As printed, law (16) integrates f_d − f in free space too: the integral grows at f_d
# newton-seconds per second until the impact. Gating it on contact (`integral = "in_contact"`,
# held while the measured force is below a tenth of f_d) removes that wind-up. In contact both
# are the law (16), with the same equilibrium (12)–(13), so the stiffness limits do not
# change; only the approach does.

# %%
gated = dataclasses.replace(problem, controller=ControllerSpec(integral="in_contact"))
result_gated = envelope(gated, design=made, confirm=False, figure=False)
for r in (result, result_gated):
    print(f"{r.approach.integral:>10}: {r.summary()}")

# %% [markdown]
# At one common approach speed, on the stiffest surface and the largest inertia, the integral
# each variant carries into the impact and the peak force that follows:

# %%
speed = 0.1
for spec in (problem, gated):
    runs = approach_runs(gains, plant.lambda_max, env.stiffness_max, speed, task=approach_task(spec))
    print(f"{spec.controller.integral:>10} at {speed:g} m/s: integral at impact "
          f"{runs.impact_integral[0]:.4g} N s, peak force {runs.peak_force[0]:.4g} N, "
          f"lost contact: {bool(runs.lost_contact[0])}")

# %% [markdown]
# The gated integral enters contact with nothing wound up, so at a given speed its peak force
# is lower; the printed law's wound-up integral, for its part, keeps pressing into the surface
# after the impact, which works against a bounce. Without a force limit only a bounce counts.
# With `design.max_force` set, the peak
# force counts too, and `lyapforce tune` then chooses gains that meet it, or says which limit
# blocks. The command `lyapforce envelope PROBLEM --json` prints the same three numbers, and
# the stability report of `lyapforce report` has an Envelope section with this figure.

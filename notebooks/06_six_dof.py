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
# # 06 — The whole arm: position and orientation (m = n = 6)
#
# The paper writes its model for any m = n and restricts itself to m = n = 3 "for the purpose
# of the present work". Every arm users run has six joints and a controller that holds the
# tool's orientation while it pushes. This notebook carries the theorem to the whole UR5 in
# the coordinates
#
# x = (p, L·φ),  R = exp([φ]×) R₀,
#
# p the tool frame's origin (m), φ the rotation vector of R R₀ᵀ (rad), R₀ a nominal
# orientation (here: the tool pointing down) and L a length (m) that makes the six
# coordinates commensurable. These are Lagrangian coordinates (x is a function of the
# configuration), so B(x) is a true 6×6 inertia and the proof goes through: lyapforce rebuilds
# it at m = 6 (`lyapforce.derivation.general`), with the same conditions (41)–(43). The contact
# is the paper's frictionless plane at the tool frame's origin, n = (n_p, 0): it exerts no
# moment.
#
# The problem is `examples/ur5_6dof.toml`: the UR5 pressing 10 N on a table, the tool pointing
# down and its orientation held. Every number is computed by `lyapforce`; the notebook holds
# no logic.

# %%
# %matplotlib inline
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

import lyapforce
from lyapforce.gains.workflow import design
from lyapforce.plant.bounds import six_dof_text
from lyapforce.plant.operational import load_arm6
from lyapforce.presentation.plots import simulation_figure
from lyapforce.simulation.arm6 import simulate_arm6
from lyapforce.simulation.traces import trace_of6
from lyapforce.spec import load_problem

# The repository's examples/ folder: above the working directory, or beside the package.
here = Path.cwd()
bases = (here, *here.parents, Path(lyapforce.__file__).resolve().parents[1])
examples = next(b / "examples" for b in bases if (b / "examples" / "ur5_6dof.toml").is_file())
problem = load_problem(examples / "ur5_6dof.toml")
box = problem.pose_box()
print(f"position box {problem.workspace.lower} .. {problem.workspace.upper} m")
print(f"orientation box of φ: {problem.workspace.orientation_box} rad, L = {box.coordinates.length_scale} m")

# %% [markdown]
# ## 1. The 6×6 inertia over the pose box
#
# The conditions need λ_m and λ_M, the extreme eigenvalues of B(x) = T(x)ᵀ Λ(q) T(x) over the
# pose box (Λ the 6×6 operational-space inertia of the tool frame, T the map from ẋ to the
# twist), and Φ (28), the bound of its derivative along the error. The UR5 reaches the box on
# up to eight inverse-kinematics branches (shoulder × elbow × wrist); "worst" takes the
# extremes over every branch that reaches the whole box. These are sampled estimates (a grid
# of the box, refined locally), not proven bounds.

# %%
made = design(problem, show_progress=False)
result = made.bounds.result
for b in result.branches:
    print(f"{b.name:18s} λ_m = {b.lambda_min:7.4g} kg   λ_M = {b.lambda_max:7.4g} kg   Φ = {b.phi:7.4g} kg")
print(f"worst case: λ_m = {result.lambda_min:.4g} kg, λ_M = {result.lambda_max:.4g} kg, Φ = {result.phi:.4g} kg")

# %% [markdown]
# Each branch's bounds, and the eigenvalues of B(x) at a few hundred poses of the box on the
# branch of the largest λ_M (the arm the simulations below run on): every eigenvalue lies
# between the worst-case λ_m and λ_M. The spread is wide: B is far from isotropic, which is
# what the theorem allows and what the analyses that take B = βI (the exact region, the
# polytopic SDP, the sampled-data and envelope figures) do not cover.

# %%
arm = load_arm6(problem.robot, box.coordinates)
branch = result.lambda_max_at.branch
rng = np.random.default_rng(0)
lo = np.array([*problem.workspace.lower, *(r[0] for r in problem.workspace.orientation_box)])
hi = np.array([*problem.workspace.upper, *(r[1] for r in problem.workspace.orientation_box)])
eigs = []
for u in rng.uniform(lo, hi, size=(300, 6)):
    q = arm.ik(box.x_of(u[:3], u[3:]), branch=branch)
    eigs.append(np.linalg.eigvalsh(arm.operational(q).B))
eigs = np.array(eigs)
print(f"sampled eigenvalues of B on {branch}: {eigs.min():.4g} .. {eigs.max():.4g} kg "
      f"(bounds {result.lambda_min:.4g} .. {result.lambda_max:.4g} kg)")

# figure: each branch's λ_m, λ_M, Φ and the eigenvalues of B(x) over the pose box
fig = Figure(figsize=(11, 4), layout="constrained")
ax_b, ax_e = fig.subplots(1, 2)
names = [b.name for b in result.branches]
pos = np.arange(len(names))
ax_b.bar(pos - 0.25, [b.lambda_min for b in result.branches], 0.25, label="λ_m")
ax_b.bar(pos, [b.lambda_max for b in result.branches], 0.25, label="λ_M")
ax_b.bar(pos + 0.25, [b.phi for b in result.branches], 0.25, label="Φ")
ax_b.set_xticks(pos, names, rotation=45, ha="right", fontsize=8)
ax_b.set_yscale("log")
ax_b.yaxis.set_minor_formatter(NullFormatter())
ax_b.set_ylabel("kg")
ax_b.set_title("bounds of the 6×6 B on each IK branch")
ax_b.legend(frameon=False)
for i in range(6):
    ax_e.plot(np.sort(eigs[:, i]), np.linspace(0, 1, len(eigs)), lw=1.2, label=f"eigenvalue {i + 1}")
ax_e.axvline(result.lambda_min, color="0.3", ls="--", lw=0.9)
ax_e.axvline(result.lambda_max, color="0.3", ls="--", lw=0.9)
ax_e.set_xscale("log")
ax_e.xaxis.set_minor_formatter(NullFormatter())
ax_e.set_xlabel("eigenvalue of B(x) (kg); dashed: λ_m and λ_M")
ax_e.set_ylabel("share of the sampled poses")
ax_e.set_title(f"eigenvalues of B over the pose box ({branch})")
ax_e.legend(frameon=False, fontsize=7)
fig  # noqa: B018 - the cell shows its figure

# %% [markdown]
# ## 2. Gains for the whole arm
#
# `tune` designs the paper's scalar gains for these bounds. In x = (p, L·φ) the same k_P acts
# on orientation as the rotational stiffness k_P·L² N·m/rad near φ_d: every 6-DOF output says
# so, with the coordinates it covers.

# %%
gains = made.gains
print(gains, "certified:", made.certified)
print(six_dof_text(result.coordinates, gains.kp))

# %% [markdown]
# ## 3. The whole 6-joint arm in contact
#
# Pinocchio's dynamics of the six joints, the plane acting at the tool frame's origin, and the
# law (16) in x = (p, L·φ) (the derivation's generated component law): the run starts at rest
# on the undeformed table, 1 cm from x_d along it and 41 mrad off φ_d. For comparison, full
# compensation (9)+(11) on the same arm, with m_d the largest eigenvalue of B at the start.
# Both should reach the equilibrium (12)–(13) in 6-D: x∞ = (p∞, L·φ_d), f∞ = f_d along n.
# Given the certificate's ρ, the run under law (16) also evaluates the Lyapunov function
# V = ½ zᵀPz of (29)–(30) at m = 6 along the way: the theorem says it never increases.

# %%
paper = simulate_arm6(problem, gains, duration=3.0, engine="python", rho=made.rho)
full = simulate_arm6(problem, gains, duration=3.0, controller="full")
print(f"V(t) along law (16)'s run: from {paper.V[0]:.4g} J to {paper.V[-1]:.3g} J, non-increasing: "
      f"{paper.summary.metrics.v_nonincreasing} (ρ = {paper.rho:.4g} 1/s)")
for r in (paper, full):
    s = r.summary
    print(f"{s.controller:5s}: distance to x∞ {s.distance_to_equilibrium:.3g} m, orientation error "
          f"{s.orientation_error:.3g} rad, force error {s.final_force_error:.3g} N, peak force "
          f"{s.metrics.peak_force:.4g} N, contact losses {s.contact_losses}, converged {s.metrics.converged}")
m_d, k = full.summary.desired_mass, full.summary.stiffness
print(f"full compensation's normal loop: k_D (k_P + k_F k) = {gains.kd * (gains.kp + gains.kf * k):.4g} "
      f"against m_d k_I k = {m_d * gains.ki * k:.4g} (m_d = {m_d:.4g} kg, k = {k:g} N/m): "
      f"{'stable' if gains.kd * (gains.kp + gains.kf * k) > m_d * gains.ki * k else 'unstable'}")

# figure: normal force, normal and tangential error, orientation error, V(t) of law (16) and penetration of both runs
simulation_figure([trace_of6(paper), trace_of6(full)], title="UR5, six joints: law (16) and full compensation")

# %% [markdown]
# Under full compensation the arm obeys m_d ẍ = ũ: the orientation settles as a linear
# mass–spring–damper and never feels the contact, but the normal loop
# m_d s³ + k_D s² + (k_P + k_F k) s + k_I k (stable here by Routh's condition printed above,
# but lightly damped) is slower and overshoots more than law (16)'s β s³ + k_D s² + (k_P + (1 + k_F) k) s
# + k_I k, where the uncancelled contact force adds k; with these gains the force overshoots
# and the arm loses contact once before it settles. The gains were certified for law (16) only. The stability report of this problem (`lyapforce report
# examples/ur5_6dof.toml`, or `reports/ur5-6dof-table.html`) holds these runs, the region, the
# beyond-the-paper results and the envelope, each with what it covers.

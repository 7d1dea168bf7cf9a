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
# # 03 — The certified gains on the arm, in contact
#
# A certificate is a promise about a model. This notebook runs the UR5 of the default
# problem (wrist locked, pressing 10 N on a table) under the paper's law (16) with gains
# designed by `lyapforce.gains.synthesis.tune`, and checks what the paper claims. The default
# problem runs the practice lyapforce recommends: the force integral only while the arm
# presses (`[controller] integral = "in_contact"`) and the set point moving at 2 cm/s
# (`approach_speed_limit`); in contact that is the law (16) itself. Claims:
#
# * the force error goes to zero, at the expense of a position error along the normal n:
#   the arm settles at the predicted equilibrium x∞ of eq. (12), with f∞ = f_d (13);
# * the tangential position error goes to zero (x_d is reachable along the plane);
# * the same holds after an *unplanned* contact, from free space, with x_d behind a
#   surface the controller does not know;
# * in continuous time and in contact, the proof's function V of (29)–(30) never grows.
#
# Everything shown is computed by `lyapforce.simulation.simulate`, `lyapforce.simulation.campaign` and drawn by
# `lyapforce.presentation.plots`; the notebook holds no logic.

# %%
# %matplotlib inline
from lyapforce.gains.workflow import choose_gains
from lyapforce.plant.robots import load_robot
from lyapforce.presentation.plots import plot_campaign, plot_simulation
from lyapforce.simulation.campaign import run_campaign
from lyapforce.simulation.simulate import simulate
from lyapforce.spec import ControllerSpec, Gains, default_problem, to_dict

problem = default_problem()
robot = load_robot(problem.robot)
choice = choose_gains(problem, show_progress=False)
print(choice.source, "gains:", choice.gains, "certified:", choice.certified, "rho =", choice.rho)
print("plant bounds:", choice.bounds)

# %% [markdown]
# ## Contact from rest
#
# The arm starts at rest on the undeformed table (zero force), 1 cm from x_d along the
# table. The controller is digital: T = 1 ms with zero-order hold, the plant integrated
# with fixed-step RK4 sample by sample.

# %%
contact = simulate(problem, choice.gains, scenario="contact", rho=choice.rho, robot=robot)
m = contact.metrics
print("predicted x_inf:", contact.summary.x_inf, " final x:", contact.summary.x_final)
print("f_d:", contact.summary.f_d, " final f:", contact.summary.f_final)
print(f"force error {m.final_force_error:.2e} N, tangential error {m.final_tangential_error:.2e} m, "
      f"|x - x_inf| = {m.distance_to_equilibrium:.2e} m, overshoot {m.force_overshoot:.1f} N, "
      f"settling {m.settling_time} s, wall {contact.summary.wall_time:.2f} s")
# figure: contact from rest
plot_simulation(contact)

# %% [markdown]
# ## Unplanned contact
#
# Start 2 cm off the table (`simulation.start_offset`), in free space. The set point moves
# towards x_d (2 cm below the table top) at 2 cm/s and the integral is held until the arm
# presses, so nothing winds up before the impact; the run still ends at x∞. The overshoot on
# impact is the price of the approach. (The integral as printed in (16) winds up in free
# space at f_d N s per second; notebook 05 and the report compare the two.)

# %%
unplanned = simulate(problem, choice.gains, scenario="unplanned", rho=choice.rho, robot=robot)
print(to_dict(unplanned.metrics))
# figure: unplanned contact from free space
plot_simulation(unplanned)

# %% [markdown]
# ## V(t) in continuous time
#
# The proof is a continuous-time argument; with the certificate's ρ and the arm in
# contact throughout, V must not increase (checked to a stated relative tolerance, set in `lyapforce.tolerances`)
# once the set point is still: x∞ moves with x_d during the ramp, so V is judged from its end.

# %%
cont = simulate(problem, choice.gains, scenario="contact", rho=choice.rho, robot=robot,
                sample_period=0.0, duration=2.0)
print("V non-increasing:", cont.metrics.v_nonincreasing, " largest relative increase:", cont.metrics.v_max_increase)
# figure: the continuous-time run and V(t)
plot_simulation(cont)

# %% [markdown]
# ## A set-point change along the table, and full compensation for comparison
#
# From the exact equilibrium, x_d moves 5 cm along the table, at 2 cm/s, from a third of a
# 7 s run. The full-compensation law (9)+(11) reaches the same equilibrium: the paper's point
# is that (16) needs no model beyond gravity to get there.

# %%
for controller in ("paper", "full"):
    r = simulate(problem, choice.gains, scenario="setpoint", controller=controller, rho=choice.rho, robot=robot,
                 duration=7.0)
    mm = r.metrics
    print(f"{controller:5s}: |x - x_inf| = {mm.distance_to_equilibrium:.2e} m, force error "
          f"{mm.final_force_error:.2e} N, bounces {mm.contact_losses}, settling {mm.settling_time} s")

# %% [markdown]
# ## Gains far outside the certified region
#
# Almost no damping and a strong force integral violate (41)–(42). With the integral as
# printed in (16) (`ControllerSpec()`, which keeps integrating when contact is lost) the run
# diverges; it is stopped there, and the reason is reported.

# %%
bad = simulate(problem, Gains(kp=5000.0, kd=1.0, kf=0.0, ki=100.0), scenario="contact", robot=robot,
               controller_spec=ControllerSpec())
print(bad.metrics.diverged, bad.metrics.divergence_reason, "at t =", bad.metrics.divergence_time, "s")
# figure: the diverging run with uncertified gains
plot_simulation(bad)

# %% [markdown]
# ## A small campaign
#
# Eight unplanned-contact runs over sampled stiffness (log-uniform in [k_min, k_max]),
# plane tilt, payload and start, on a pool of two local worker processes. The
# command line runs larger ones: `lyapforce campaign --runs 100`.

# %%
camp = run_campaign(problem, choice.gains, rho=choice.rho, runs=8, workers=2, duration=5.0, show_progress=False)
print(to_dict(camp.summary))
# figure: the campaign's runs
plot_campaign(camp, force_desired=problem.task.force)

"""Named numerical tolerances, one per kind of check, in one place.

Modules and tests import these names instead of writing literals, so that a
tolerance is stated once and can be found. Add new constants under the heading
of the module that owns them.
"""

from __future__ import annotations

# --- certificates (conditions, synthesis) ---------------------------------------------
#: A certificate matrix M counts as positive definite when the smallest eigenvalue (numpy
#: ``eigvalsh``) of its Jacobi-scaled form D^-1/2 M D^-1/2, D = diag(M) > 0, is at least this.
#: The scaled matrix is unit-free, so the verdict does not depend on the units of the gains.
CERTIFICATE_EIG_RTOL = 1e-9

#: Primal feasibility tolerance requested from conic solvers (Clarabel, SCS).
SOLVER_FEAS_TOL = 1e-8

# --- symbolic cross-checks -------------------------------------------------------------
#: Relative residual accepted when a sympy identity is evaluated in floating point.
SYMBOLIC_NUMERIC_RTOL = 1e-9

# --- robot models ------------------------------------------------------------------------
#: Relative error accepted between an analytic derivative and central finite differences.
FINITE_DIFFERENCE_RTOL = 1e-5

#: Absolute residual accepted for the skew-symmetry of Bdot - 2C, eq. (5).
SKEW_SYMMETRY_ATOL = 1e-8

#: Configurations with sigma_min(J) below this (metres per radian) are refused as singular.
SIGMA_MIN_J_THRESHOLD = 0.02

# --- simulation --------------------------------------------------------------------------
#: Relative force error |f - f_d| / |f_d| accepted at the end of a converging run.
FINAL_FORCE_RTOL = 1e-2

#: Distance (m) to the predicted equilibrium x_inf, eq. (12), accepted at the end of a run.
FINAL_POSITION_ATOL = 1e-3

# --- linear, polytopic, attraction, sampled (beyond the paper) ---------------------------
#: The linearised loop counts as stable when max Re(eig) < -this * max |eig| (continuous time).
LINEAR_STABILITY_RTOL = 1e-9

#: An inertia matrix counts as symmetric when |B - B^T| <= this * max |B| (``lyapforce.analysis.linear``).
LINEAR_SYMMETRY_RTOL = 1e-12

#: When bounds give no lambda_min, every inertia box of (37) (linearised verdict, decay rate,
#: polytopic SDP, sampled-data verdict) uses lambda_max times this fraction as the smallest
#: eigenvalue of B (``lyapforce.analysis.closedloop.assumed_lambda_min`` says why).
LAMBDA_MIN_FALLBACK_FRACTION = 1e-2

#: The former name of ``LAMBDA_MIN_FALLBACK_FRACTION`` (kept for callers that import it).
LINEAR_LAMBDA_MIN_FALLBACK_FRACTION = LAMBDA_MIN_FALLBACK_FRACTION

#: An SDP Lyapunov certificate is accepted when, re-checked in numpy, P's smallest
#: eigenvalue and -(F^T P + P F + 2 alpha P)'s smallest eigenvalue both exceed this fraction
#: of the respective largest absolute eigenvalue (eigvalsh is accurate to ~1e-15 of it).
POLYTOPIC_RECHECK_RTOL = 1e-10

#: The SDP maximises gamma in F^T P + P F + 2 alpha P <= -gamma ||F||_2 I; a solution
#: with gamma at or below this counts as infeasible (balanced coordinates).
POLYTOPIC_LMI_MARGIN = 1e-9

#: SCS's eps_abs and eps_rel when it solves the polytopic SDP (its defaults are far looser;
#: the certificate is re-checked in numpy either way).
POLYTOPIC_SCS_EPS = 1e-7

#: The SDP's Lyapunov matrices satisfy I <= P <= POLYTOPIC_COND_MAX I (balanced coordinates).
POLYTOPIC_COND_MAX = 1e6

#: The sampled-data loop counts as stable when its spectral radius is below 1 - this.
SAMPLED_SPECTRAL_RTOL = 1e-9

#: Relative width at which the bisection for the largest sample period T stops.
SAMPLED_BISECTION_RTOL = 1e-4

#: The closed-form zero-order-hold discretisation (no ``expm``) is used when the state
#: matrix satisfies ``A⁴ + ω² A² = 0`` (the linearised contact plant does, exactly) to this
#: relative residual, ``‖S² + ω² S‖ <= tol · ω² ‖S‖`` with ``S = A²``; otherwise
#: ``scipy.linalg.expm`` of the augmented matrix is used.
SAMPLED_CLOSED_FORM_RTOL = 1e-12

# --- simulate (closed-loop runs) ---------------------------------------------------------
#: Relative band around f_dn within which the normal force counts as settled.
SETTLING_FORCE_RTOL = 2e-2

#: Absolute floor of the settling band, N (used when f_dn is small or zero).
SETTLING_FORCE_ATOL = 1e-2

#: Penetration (m) down to which a sample still counts as "in contact" for the V(t) check
#: (a run that starts touching the undeformed plane has penetration exactly 0).
CONTACT_DEPTH_ATOL = 1e-9

#: Largest increase of V between consecutive samples, relative to max |V| over the run, still
#: accepted as "V non-increasing" (integration error of a continuous-time RK4 run).
V_INCREASE_RTOL = 1e-6

#: A run is stopped as diverged when the operational point leaves this ball around x_inf, m.
DIVERGENCE_DISTANCE = 0.5

#: ... or when the operational point moves faster than this, m/s.
DIVERGENCE_SPEED = 10.0

# --- printing (lyapforce.presentation.format) --------------------------------------------------------
#: Lengths (m) at most this print as 0 in the command line's text, with the tolerance said
#: ("0 (below 1e-09 m)"): an arm-sized problem (workspace 0.1-1 m) that reaches its
#: equilibrium does so to 1e-13-1e-11 m with RK4 at 1 kHz, which is integrator and rounding
#: noise, not an error. ``--json`` keeps the computed value.
DISPLAY_LENGTH_ATOL = 1e-9

#: Forces (N) at most this print as 0 in the command line's text, as for lengths: with
#: k <= 1e6 N/m, a rounding-level position error of 1e-15 m is 1e-9 N.
DISPLAY_FORCE_ATOL = 1e-9

# --- robots (lyapforce.plant.robots) -------------------------------------------------------------
#: Position residual (m) at which the inverse kinematics counts as converged.
IK_POSITION_ATOL = 1e-11

#: Slack (rad or m) accepted when a joint value is compared with its limits.
JOINT_LIMIT_ATOL = 1e-9

# --- synthesis (tune, repair) ------------------------------------------------------------
#: Relative margin imposed on every LMI of the design SDPs, ``M ⪰ ε Diag(M)`` (invariant
#: under diagonal rescaling), so that the numpy certificate has room to pass.
SYNTHESIS_LMI_MARGIN = 1e-3

#: Relative (geometric) width at which the bisections on the rate ω and on ρ stop.
SYNTHESIS_BISECTION_RTOL = 1e-4

#: A designed gain within this relative distance of a limit counts as sitting on it (and a
#: repaired gain that moved by less counts as unchanged).
SYNTHESIS_ACTIVE_LIMIT_RTOL = 1e-5

#: Duality-gap tolerance (absolute and relative) asked of the design solvers; feasibility uses
#: SOLVER_FEAS_TOL. Near-degenerate design SDPs stall just above 1e-8; every answer is
#: re-checked by the numpy certificate, so the optimum need not be tighter than this.
SYNTHESIS_SOLVER_GAP_TOL = 1e-7

#: ``lyapforce.analysis.attraction`` searches ρ in the open window of (41)-(43) shrunk at each end
#: by this fraction of its width (the conditions are strict).
ATTRACTION_RHO_EDGE = 1e-3

# --- conditions (certificate verdict) -----------------------------------------------------
# The design margin SYNTHESIS_LMI_MARGIN (M ⪰ ε Diag M, i.e. a scaled eigenvalue >= ε)
# implies the certificate test with CERTIFICATE_EIG_RTOL above.

# --- synthesis (diagnosis of infeasible designs) ----------------------------------------
#: When a design is infeasible, it is re-solved with this (much smaller) LMI margin: if that
#: is feasible and the gains pass the numpy certificate (CERTIFICATE_EIG_RTOL), the limits do
#: admit certified gains and the blocker is the design margin SYNTHESIS_LMI_MARGIN itself.
SYNTHESIS_DIAGNOSE_MARGIN = 1e-6

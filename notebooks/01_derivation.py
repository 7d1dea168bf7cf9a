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
# # 01 — The stability proof, rebuilt symbolically
#
# S. Chiaverini and B. Siciliano, *On the stability of a force/position control scheme for
# robot manipulators*. This notebook walks through `lyapforce.derivation.symbolic.derive()`, which
# rebuilds the proof of the paper's Theorem from three inputs only — the operational-space
# model (2), the elastic contact (6)/(8) and the control law (16) — and compares every
# result with the printed equation (transcribed once, in `lyapforce.derivation.paper`).
#
# The notebook holds no logic: every object shown is computed by the library.

# %%
import numpy as np
import sympy as sp

from lyapforce.derivation import paper
from lyapforce.derivation.results import numeric_forms
from lyapforce.derivation.symbolic import SYMBOLS, derive, rho_window_text

d = derive()
o, s = d.objects, d.symbols
print(f"derivation: {d.seconds:.2f} s, {len(d.proofs)} identities, all reduce to zero: {d.all_proofs_hold}")

# %% [markdown]
# ## 1. Inertia, Christoffel C, skew-symmetry (5) and identity (35)
# B(x) is a general symmetric 3×3 matrix of unknown functions of x; each entry and each
# partial derivative ∂B_ij/∂x_k becomes a symbol. C is the Christoffel-form Coriolis matrix.

# %%
s["B"], o["christoffel"][0, 0]

# %%
d.proofs_for("5", "35")

# %% [markdown]
# ## 2. Equilibrium (12)–(15)
# With a general unit normal n (nᵀn = 1 applied by reduction) and f_d = f_dn n:

# %%
o["x_inf"]

# %%
print("determinant of the (linear) equilibrium equations:", o["equilibrium_determinant"])
d.proofs_for("12", "13", "14", "15")

# %% [markdown]
# ## 3. Coordinates (17)–(24) and the closed loop (26)/(27)
# The force integral w stays on n; s_n is (22)'s normal component. Substituting
# x = x∞ − e and w = n ω(s_n) into (2) + (16) gives M ż = G z with M = diag(B, I, 1):
# the constant offsets cancel.

# %%
d.proofs_for("18", "19", "20", "21", "22", "23", "24", "26", "27")

# %%
o["G"][0:3, :]

# %% [markdown]
# F = M⁻¹G, written with the symbols of B⁻¹, equals the printed (27):

# %%
o["F"][0:3, 3:7]

# %% [markdown]
# ## 4. P (30), PF (32), ½Ṗ (33), V̇ (31)/(34)

# %%
o["P"]

# %%
d.proofs_for("29", "30", "31", "32", "34")

# %% [markdown]
# ## 5. (36): using (35) and ṡ_n = nᵀe
# The e–e block of the symmetric core is −ρk_P I − k(ρk'_F − k_I) nnᵀ, so the last term of
# (36) is in ṡ_n² = (nᵀe)², **not** s_n² as printed.

# %%
o["Vdot_36"]

# %%
[(p.statement, p.holds) for p in d.comparisons if "36" in p.eqs]

# %% [markdown]
# ## 6. The bound (38) with (37) and (28)
# Adding ρẋᵀ(λ_M I − B)ẋ ≥ 0 and (ρ/2)ẋᵀ(Φ I + Σ e_i ∂B/∂x_i)ẋ ≥ 0 to V̇ gives an
# isotropic quadratic form; its 2×2 matrix is read off by coefficient extraction:

# %%
d.blocks["Q38"], d.sdot_coefficient

# %% [markdown]
# ## 7. V (39) and its compact form (40)

# %%
d.blocks["P40_xe"], d.blocks["P40_s"]

# %%
d.proofs_for("39", "40", "43")

# %% [markdown]
# ## 8. The conditions (41)–(43), from Schur complements, and the ρ window

# %%
for eq, cc in d.condition_checks.items():
    print(f"({eq}) derived: {sp.sstr(cc.derived)}   printed: {sp.sstr(cc.printed)}   "
          f"agree: {cc.agrees}   units consistent (derived, printed): {cc.dimensionally_consistent}")
    print(f"      from {cc.origin}")
print("rho window:", rho_window_text(d.rho_window))

# %% [markdown]
# The numeric forms evaluate these conditions vectorised; for example the paper's
# suspicious (43) on a light arm (λ_M = 0.5 kg):

# %%
nf = numeric_forms()
light = {"kp": 0.3, "rho": 1.0, "lambda_max": 0.5, "beta": 0.5}
printed43 = d.condition_checks["43"].printed
print("derived (43) holds:", bool(nf.conditions["43"](**light)),
      "| printed (43) holds:", printed43.subs({SYMBOLS[k]: v for k, v in light.items()}))
print("eigenvalues of P40_xe at beta = lambda_M:", np.linalg.eigvalsh(nf.blocks["P40_xe"](**light)))

# %% [markdown]
# ## 9. Errata table

# %%
for c in d.equations:
    flag = "agrees " if c.agrees else "DIFFERS"
    print(f"({c.eq}) {flag} {c.note}")
    if c.assumption:
        print(f"          assumes: {c.assumption}")

# %%
print(paper.PRINTED["43"].latex, "  vs  ", sp.latex(d.conditions["43"]))

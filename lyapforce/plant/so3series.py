r"""The exact series coefficients of the rotation log and of ``J_l(φ)⁻¹`` (one home for both engines).

:mod:`lyapforce.plant.proof6` (ball arithmetic) and :mod:`lyapforce.plant.mrforms6`
(second-order forms) enclose ``φ = log(R R₀ᵀ) = g(|s|²) s`` with
``g(t) = asin(√t)/√t = Σ_k c_k t^k`` and ``J_l(φ)⁻¹ = I − ½[φ]_× + c(θ²)[φ]_×²`` with
``c(u) = 1/u − (1 + cos θ)/(2θ sin θ) = Σ_j a_j u^j``; both take the coefficients from here.
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import cache

from flint import fmpq

__all__ = ["COS_THETA_MIN", "asinc_coeffs", "jlinv_coeffs"]

#: ``cos θ`` must be proved above this over a joint box for its φ to be enclosed (θ < 84°):
#: ``θ = asin|s|`` is the branch θ < π/2, and ``t = sin²θ = 1 − cos²θ`` stays away from 1.
COS_THETA_MIN = 0.1


@cache
def asinc_coeffs(n: int) -> tuple[Fraction, ...]:
    """``c_k = C(2k, k) / (4^k (2k + 1))``, ``k = 0..n`` (asin(√t)/√t = Σ c_k t^k; positive, decreasing)."""
    out, c = [], Fraction(1)
    for k in range(n + 1):
        if k:
            c = c * Fraction((2 * k) * (2 * k - 1), 4 * k * k)
        out.append(c / (2 * k + 1))
    return tuple(out)


@cache
def jlinv_coeffs(n: int) -> tuple[Fraction, ...]:
    """``a_j = |B_{2j+2}| / (2j + 2)!``, ``j = 0..n-1`` (c(θ²) = Σ a_j θ^{2j}; ``B`` the Bernoulli
    numbers; ``a_j ≤ 4/(2π)^{2j+2}`` as ``|B_{2n}|/(2n)! = 2ζ(2n)/(2π)^{2n}``)."""
    out = []
    for j in range(n):
        b = fmpq.bernoulli(2 * j + 2)
        out.append(abs(Fraction(int(b.p), int(b.q))) / math.factorial(2 * j + 2))
    return tuple(out)

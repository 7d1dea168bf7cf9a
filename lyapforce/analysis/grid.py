"""The (k_P, k_D) grid at fixed k_F, k_I that every region map is computed on.

One frozen type, :class:`GainGrid`, with one validation: the certified region of (41)–(43)
(:func:`lyapforce.analysis.conditions.certified_region`), the exact-against-certified comparison
(:func:`lyapforce.analysis.linear.region_comparison`), the polytopic SDP map
(:func:`lyapforce.analysis.polytopic.polytopic_region`) and the job's region
(:class:`lyapforce.job.RegionGrid`) all hold the grid they were computed on, and the plots read
the axes from it. Verdict arrays on a grid have shape :attr:`GainGrid.shape`: rows k_D, columns k_P.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lyapforce.errors import SpecError
from lyapforce.spec import Gains

__all__ = ["GainGrid"]


def _axis(name: str, values: Any, what: str) -> np.ndarray:
    """A read-only, non-empty 1-D float axis of positive finite values (else :class:`SpecError`)."""
    try:
        a = np.array(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise SpecError(name, f"give a grid of positive {what} values; got {values!r}.") from None
    if a.size == 0 or np.any(a <= 0) or not np.all(np.isfinite(a)):
        raise SpecError(name, f"give a non-empty grid of positive, finite {what} values.")
    a.flags.writeable = False
    return a


def _fixed(name: str, value: Any, *, allow_zero: bool, unit: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SpecError(name, f"expected a number{unit}; got {value!r}.") from None
    if not math.isfinite(v) or v < 0.0 or (v == 0.0 and not allow_zero):
        need = ">= 0" if allow_zero else "> 0"
        raise SpecError(name, f"must be finite and {need}{unit}; got {v!r}.")
    return v


def _range(name: str, value: Any, unit: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise SpecError(name, f"give (low, high){unit}; got {value!r}.") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo > 0.0 and hi > 0.0):
        raise SpecError(name, f"both ends must be finite and > 0{unit}; got {value!r}.")
    return lo, hi


@dataclass(frozen=True, eq=False)
class GainGrid:
    """A grid of (k_P, k_D) at fixed k_F and k_I: the ground of every region map.

    The axes are stored as read-only float arrays; construction validates every field
    (the single check of a region's grid).

    Parameters
    ----------
    kp : array_like, shape (n_kp,)
        k_P axis, N/m (the columns of a verdict array). Non-empty, positive, finite.
    kd : array_like, shape (n_kd,)
        k_D axis, N s/m (the rows). Non-empty, positive, finite.
    kf : float
        The fixed k_F, dimensionless, >= 0 (as in :class:`lyapforce.spec.Gains`).
    ki : float
        The fixed k_I, 1/s, > 0.

    Raises
    ------
    SpecError
        Naming ``grid.kp``, ``grid.kd``, ``grid.kf`` or ``grid.ki``.
    """

    kp: np.ndarray
    kd: np.ndarray
    kf: float
    ki: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", _axis("grid.kp", self.kp, "k_P (N/m)"))
        object.__setattr__(self, "kd", _axis("grid.kd", self.kd, "k_D (N s/m)"))
        object.__setattr__(self, "kf", _fixed("grid.kf", self.kf, allow_zero=True, unit=""))
        object.__setattr__(self, "ki", _fixed("grid.ki", self.ki, allow_zero=False, unit=", 1/s"))

    @classmethod
    def spaced(
        cls,
        kf: float,
        ki: float,
        *,
        kp_range: Sequence[float],
        kd_range: Sequence[float],
        n_kp: int = 200,
        n_kd: int = 200,
        log: bool = True,
    ) -> GainGrid:
        """A grid spaced over two ranges.

        Parameters
        ----------
        kf, ki : float
            The fixed k_F (dimensionless) and k_I (1/s).
        kp_range : (float, float)
            k_P range, N/m (both ends positive).
        kd_range : (float, float)
            k_D range, N s/m (both ends positive).
        n_kp, n_kd : int
            Grid points along k_P and k_D (default 200 each, at least 1).
        log : bool
            Geometric (default) or linear spacing.

        Returns
        -------
        GainGrid
        """
        space = np.geomspace if log else np.linspace
        kp_lo, kp_hi = _range("kp_range", kp_range, ", N/m")
        kd_lo, kd_hi = _range("kd_range", kd_range, ", N s/m")
        counts = {}
        for name, n in (("n_kp", n_kp), ("n_kd", n_kd)):
            if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
                raise SpecError(name, f"give a whole number of grid points, at least 1; got {n!r}.")
            counts[name] = int(n)
        return cls(
            kp=space(kp_lo, kp_hi, counts["n_kp"]),
            kd=space(kd_lo, kd_hi, counts["n_kd"]),
            kf=kf,
            ki=ki,
        )

    @property
    def shape(self) -> tuple[int, int]:
        """``(n_kd, n_kp)``: the shape of a verdict array on this grid (rows k_D)."""
        return (int(self.kd.size), int(self.kp.size))

    @property
    def size(self) -> int:
        """Number of grid points."""
        return int(self.kd.size * self.kp.size)

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """``(KP, KD)``, each of :attr:`shape` (``np.meshgrid(kp, kd)``)."""
        KP, KD = np.meshgrid(self.kp, self.kd)
        return KP, KD

    def gains(self, i: int, j: int) -> Gains:
        """The gains at row ``i`` (``kd[i]``) and column ``j`` (``kp[j]``).

        Parameters
        ----------
        i, j : int
            Row (k_D) and column (k_P) index.

        Returns
        -------
        Gains
        """
        return Gains(float(self.kp[j]), float(self.kd[i]), self.kf, self.ki)

    def points(self, mask: Any) -> tuple[tuple[float, float], ...]:
        """The ``(k_P, k_D)`` where ``mask`` is true, row by row.

        Parameters
        ----------
        mask : array_like of bool, shape :attr:`shape`
            A verdict array on this grid.

        Returns
        -------
        tuple of (float, float)
        """
        rows, cols = np.nonzero(np.asarray(mask, dtype=bool).reshape(self.shape))
        return tuple((float(self.kp[j]), float(self.kd[i])) for i, j in zip(rows, cols, strict=True))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GainGrid):
            return NotImplemented
        return (
            self.kf == other.kf
            and self.ki == other.ki
            and np.array_equal(self.kp, other.kp)
            and np.array_equal(self.kd, other.kd)
        )

    __hash__ = None  # type: ignore[assignment]

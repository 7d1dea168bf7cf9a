"""The scrambled Sobol points of the sampled bounds search, shipped for the default sizes.

:func:`lyapforce.plant.bounds.compute_bounds` samples its box at the points of
``scipy.stats.qmc.Sobol(d, scramble=True, seed=seed).random_base2(m)``. Importing
``scipy.stats`` costs 1-1.5 s on the 2-core machine (it parses every distribution's
docstring), more than half of a default sampled search and a tenth of a proof. The points
themselves depend only on ``(d, seed)`` and the count, so those of the default search
(``d`` = 3 and 6, seed 0, the first 512) are shipped in ``lyapforce/data/sobol.npz``, written
by scipy itself (``python -m lyapforce.plant.sobol``), and a test checks them against the
installed scipy, entry for entry. Any other request is computed by scipy, as before.

The first ``2^k`` points of ``random_base2(m)`` (``k ≤ m``) are ``random_base2(k)`` (the same
scrambling, a prefix of the same sequence; tested), so every count up to 512 is served
from the file.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np

__all__ = ["DATA_PATH", "SHIPPED_DIMENSIONS", "SHIPPED_LOG2", "SHIPPED_SEED", "unit_points", "write"]

#: The shipped points.
DATA_PATH = Path(__file__).resolve().parents[1] / "data" / "sobol.npz"
#: The dimensions shipped (the 3-D position box and the 6-D pose box).
SHIPPED_DIMENSIONS = (3, 6)
#: ``m`` of ``random_base2(m)`` shipped: 2⁹ = 512 points, the default sample count.
SHIPPED_LOG2 = 9
#: The seed shipped (the default).
SHIPPED_SEED = 0


@cache
def _shipped() -> dict[int, np.ndarray]:
    try:
        with np.load(DATA_PATH, allow_pickle=False) as data:
            out = {d: np.array(data[f"d{d}"], dtype=float) for d in SHIPPED_DIMENSIONS if f"d{d}" in data}
    except (OSError, ValueError, KeyError):
        return {}  # a missing or damaged file: scipy computes them
    return {d: a for d, a in out.items() if a.shape == (2**SHIPPED_LOG2, d) and np.all((a >= 0) & (a < 1))}


def _from_scipy(d: int, m: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc  # imported here: scipy.stats costs 1-1.5 s at import

    return qmc.Sobol(d=d, scramble=True, seed=seed).random_base2(m)


def unit_points(d: int, count: int, seed: int) -> np.ndarray:
    """The first ``count`` points of the scrambled Sobol sequence in ``[0, 1)^d``.

    Parameters
    ----------
    d : int
        The dimension.
    count : int
        How many points (≥ 1): those of ``random_base2(ceil(log2(count)))``, the first ``count``.
    seed : int
        The scrambling's seed.

    Returns
    -------
    numpy.ndarray
        ``(count, d)``, equal to scipy's entry for entry.
    """
    m = int(math.ceil(math.log2(max(count, 1))))
    shipped = _shipped().get(d) if seed == SHIPPED_SEED and m <= SHIPPED_LOG2 else None
    if shipped is not None:
        return shipped[:count].copy()
    return _from_scipy(d, m, seed)[:count]


def write(path: Path = DATA_PATH) -> Path:
    """Write the shipped points with scipy (atomically).

    Parameters
    ----------
    path : Path
        The target (default :data:`DATA_PATH`).

    Returns
    -------
    Path
    """
    import io

    from lyapforce.runtime.io import atomic_write

    buf = io.BytesIO()
    np.savez_compressed(buf, **{f"d{d}": _from_scipy(d, SHIPPED_LOG2, SHIPPED_SEED) for d in SHIPPED_DIMENSIONS})
    _shipped.cache_clear()
    return atomic_write(path, buf.getvalue())


if __name__ == "__main__":
    print(write())

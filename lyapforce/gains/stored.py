"""Tuned designs kept on disk, so that a command which only runs the gains does not tune again.

``simulate``, ``envelope`` and ``campaign`` of a problem without ``[gains]`` run the gains
:func:`lyapforce.gains.workflow.design` tunes: 0.5 s of a one-second ``simulate`` on the
default problem, and the same answer every time, since tuning is deterministic (the same
problem, bounds, solver and code give the same gains). This module keeps what a later
process needs to rebuild that answer in the disk cache of :mod:`lyapforce.runtime.cache`
(kind ``design``): the gains, the certificate's ρ, the sample-period status, the envelope
requirement's outcome and the warnings the design raised.

What a design read back rests on:

* The key is a SHA-256 of the whole problem, the plant bounds the certificate rests on, the
  solver, whether the sample-period rule applied, the versions of lyapforce, numpy, scipy,
  cvxpy and Clarabel, and the source of every module of the packages that compute a design
  (``gains``, ``analysis``, ``derivation``, ``plant``, ``simulation``) and of ``spec``,
  ``status`` and ``tolerances``: any edit there is a new key.
* The entry is JSON, checked as every cache entry is (key, checksum, types, finiteness).
* **The certificate and the sample-period verdict are not read back: they are computed
  again** from the stored gains (:func:`lyapforce.analysis.conditions.check` at the stored ρ,
  and :meth:`lyapforce.analysis.stiffness.SamplePeriodConstraint.verdict` when T constrained
  the design), and the entry is used only when they pass exactly as stored. The envelope
  requirement's outcome (a scan of approach runs, seconds) is read back as stored.
* Only tuned, certified designs are kept (by every design that tunes:
  :func:`lyapforce.gains.workflow.design` with ``keep=True``, its default); given gains are
  checked every time (it is cheap).

What a design read back lacks: the tuning's own record (``Design.tuned``, ``Design.sampled_tune``:
the solver's steps, the active limits, the decay rate), so the commands that show those
(``tune``, the main job and its report, ``export``) always tune.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from dataclasses import dataclass
from typing import Any

from lyapforce.errors import BoundsCoverageWarning, SolverInaccurateWarning
from lyapforce.runtime import cache as _cache
from lyapforce.spec import Gains, PlantBounds, Problem, to_dict
from lyapforce.status import SamplePeriodStatus

__all__ = ["StoredDesign", "design_key", "load", "store", "reissue"]

#: The packages and modules whose source is in the key (relative to lyapforce).
SOURCE_PACKAGES = ("gains", "analysis", "derivation", "plant", "simulation")
SOURCE_MODULES = ("spec", "status", "tolerances")
#: Warning categories a stored design may re-issue (anything else is not stored).
_CATEGORIES: dict[str, type[Warning]] = {
    "SolverInaccurateWarning": SolverInaccurateWarning,
    "BoundsCoverageWarning": BoundsCoverageWarning,
    "UserWarning": UserWarning,
}


@dataclass(frozen=True)
class StoredDesign:
    """What a tuned design keeps on disk (module docstring).

    Attributes
    ----------
    gains : Gains
        The tuned gains of (16).
    rho : float
        ρ of the certificate, 1/s.
    sample_period : SamplePeriodStatus
        ``continuous``, ``ignored``, ``met`` or ``met (k_F capped)``.
    envelope_requirement : object or None
        The :class:`lyapforce.gains.requirement.EnvelopeRequirement` of a problem with
        ``design.max_force`` / ``design.approach_speed``; None otherwise.
    warned : tuple of (str, str)
        The warnings the design raised: category name and message.
    """

    gains: Gains
    rho: float
    sample_period: SamplePeriodStatus
    envelope_requirement: Any
    warned: tuple[tuple[str, str], ...]


def design_key(problem: Problem, plant: PlantBounds, result: Any, *, solver: str, sample_period: bool) -> str | None:
    """The cache key of the design of ``problem`` on ``plant``; None when the cache is off.

    Parameters
    ----------
    problem : Problem
        The whole problem (every field is in the key).
    plant : PlantBounds
        The bounds the certificate rests on.
    result : BoundsResult
        The search behind them (its arm, extremes and locations are in the key too).
    solver : str
        The SDP solver of the tuning.
    sample_period : bool
        Whether the sample-period rule applied.

    Returns
    -------
    str or None
    """
    if _cache.cache_dir() is None:
        return None
    from importlib import metadata

    import numpy
    import scipy

    from lyapforce import __version__

    def version(dist: str) -> str:  # without importing it (cvxpy costs 0.8 s at import)
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:  # pragma: no cover - both are core dependencies
            return "-"

    return _cache.cache_key({
        "problem": to_dict(problem),
        "bounds": to_dict(plant),
        "search": to_dict(result),
        "solver": str(solver),
        "sample_period_rule": bool(sample_period),
        "versions": [__version__, numpy.__version__, scipy.__version__, version("cvxpy"), version("clarabel")],
        "source": _cache.source_digest(*SOURCE_MODULES, *_cache.package_modules(*SOURCE_PACKAGES)),
    })


def store(key: str, stored: StoredDesign) -> None:
    """Keep ``stored`` under ``key`` (nothing when it would not read back exactly).

    Parameters
    ----------
    key : str
        :func:`design_key`.
    stored : StoredDesign
    """
    if any(cat not in _CATEGORIES for cat, _ in stored.warned):
        return
    value = {
        "gains": to_dict(stored.gains),
        "rho": float(stored.rho),
        "sample_period": stored.sample_period.value,
        "envelope_requirement": None if stored.envelope_requirement is None else to_dict(stored.envelope_requirement),
        "warned": [list(w) for w in stored.warned],
    }
    if _rebuild(value) != stored:  # a field that does not round-trip: not kept
        return
    _cache.store("design", key, value)


def load(key: str) -> StoredDesign | None:
    """The design kept under ``key``, or None (a miss, or an entry that does not rebuild).

    Parameters
    ----------
    key : str
        :func:`design_key`.

    Returns
    -------
    StoredDesign or None
        Its certificate and sample-period verdict are still to be re-checked by the caller.
    """
    hit = _cache.load("design", key)
    if hit is None:
        return None
    with contextlib.suppress(ValueError, TypeError, KeyError, OverflowError, RecursionError):
        return _rebuild(hit)
    return None


def _rebuild(value: Any) -> StoredDesign:
    if not isinstance(value, dict) or set(value) != {"gains", "rho", "sample_period", "envelope_requirement", "warned"}:
        raise ValueError("not a stored design")
    warned = value["warned"]
    if not isinstance(warned, list) or not all(
            isinstance(w, list) and len(w) == 2 and w[0] in _CATEGORIES and isinstance(w[1], str) for w in warned):
        raise ValueError("warnings")
    env = value["envelope_requirement"]
    if env is not None:  # imported only here: its approach runs import scipy
        from lyapforce.gains.requirement import EnvelopeRequirement
    return StoredDesign(
        gains=_cache.from_dict(Gains, value["gains"]),
        rho=_finite(value["rho"]),
        sample_period=SamplePeriodStatus(value["sample_period"]),
        envelope_requirement=None if env is None else _cache.from_dict(EnvelopeRequirement, env),
        warned=tuple((w[0], w[1]) for w in warned),
    )


def _finite(v: Any) -> float:
    """A stored number: a finite float (no bool, string or null)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"not a finite number: {v!r}")
    return float(v)


def reissue(stored: StoredDesign) -> None:
    """Issue the stored design's warnings again (the gains still rest on what they say).

    Parameters
    ----------
    stored : StoredDesign
    """
    for cat, msg in stored.warned:
        warnings.warn(msg, _CATEGORIES[cat], stacklevel=3)

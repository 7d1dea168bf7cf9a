"""Shared pytest fixtures."""

from __future__ import annotations

import os

# The suite is dominated by small-matrix linear algebra; on a 2-core machine OpenBLAS threads
# only contend (measured 2-5x slower). Set before numpy is imported; a caller's value wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# The disk cache of bounds (lyapforce.runtime.cache) would make a test's outcome depend on what an
# earlier run left in the user's cache folder: off for the suite (subprocesses inherit it);
# the tests of the cache turn it on in a temporary folder (the fixture `disk_cache`).
os.environ["LYAPFORCE_CACHE"] = "off"

import numpy as np  # noqa: E402
import pytest


@pytest.fixture
def disk_cache(tmp_path, monkeypatch):  # noqa: ANN001, ANN201 - pytest fixtures
    """The disk cache (lyapforce.runtime.cache) on, in a fresh temporary folder (returned)."""
    from lyapforce.runtime import cache as _cache

    monkeypatch.setenv(_cache.ENV_SWITCH, "on")
    monkeypatch.setenv(_cache.ENV_DIR, str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so that every random check is reproducible."""
    return np.random.default_rng(20261214)

"""Shared pytest fixtures."""

from __future__ import annotations

import os

# The suite is dominated by small-matrix linear algebra; on a 2-core machine OpenBLAS threads
# only contend (measured 2-5x slower). Set before numpy is imported; a caller's value wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# The disk cache of bounds (lyapforce.runtime.cache) would make a test's outcome depend on what an
# earlier run left in the user's cache folder: off for the suite (subprocesses inherit it);
# tests/test_cache.py turns it on in a temporary folder.
os.environ["LYAPFORCE_CACHE"] = "off"

import numpy as np  # noqa: E402
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so that every random check is reproducible."""
    return np.random.default_rng(20261214)

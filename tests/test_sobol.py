"""The shipped Sobol points of the sampled bounds search (lyapforce.plant.sobol)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.stats import qmc

from lyapforce.plant import sobol


@pytest.mark.parametrize("d", sobol.SHIPPED_DIMENSIONS)
def test_the_shipped_points_are_scipys_entry_for_entry(d: int) -> None:
    shipped = sobol._shipped()[d]
    ref = qmc.Sobol(d=d, scramble=True, seed=sobol.SHIPPED_SEED).random_base2(sobol.SHIPPED_LOG2)
    # exact: the file is written by scipy (python -m lyapforce.plant.sobol regenerates it)
    assert np.array_equal(shipped, ref), "the shipped points differ from scipy's: run python -m lyapforce.plant.sobol"


@pytest.mark.parametrize("d", sobol.SHIPPED_DIMENSIONS)
@pytest.mark.parametrize("count", [1, 2, 3, 100, 256, 300, 512])
def test_every_count_up_to_the_shipped_one_is_scipys_prefix(d: int, count: int) -> None:
    m = int(np.ceil(np.log2(count)))
    ref = qmc.Sobol(d=d, scramble=True, seed=0).random_base2(m)[:count]
    assert np.array_equal(sobol.unit_points(d, count, 0), ref)


@pytest.mark.parametrize(("d", "count", "seed"), [(3, 513, 0), (3, 64, 7), (4, 16, 0)])
def test_other_requests_are_computed_by_scipy(d: int, count: int, seed: int, monkeypatch) -> None:
    calls = []
    real = sobol._from_scipy
    monkeypatch.setattr(sobol, "_from_scipy", lambda *a: calls.append(a) or real(*a))
    m = int(np.ceil(np.log2(count)))
    got = sobol.unit_points(d, count, seed)
    assert calls == [(d, m, seed)]
    assert np.array_equal(got, qmc.Sobol(d=d, scramble=True, seed=seed).random_base2(m)[:count])


def test_a_damaged_file_falls_back_to_scipy(tmp_path, monkeypatch) -> None:
    bad = tmp_path / "sobol.npz"
    bad.write_bytes(b"not an npz")
    monkeypatch.setattr(sobol, "DATA_PATH", bad)
    sobol._shipped.cache_clear()
    try:
        assert sobol._shipped() == {}
        ref = qmc.Sobol(d=3, scramble=True, seed=0).random_base2(4)
        assert np.array_equal(sobol.unit_points(3, 16, 0), ref)
    finally:
        sobol._shipped.cache_clear()


def test_write_regenerates_the_same_file_content(tmp_path) -> None:
    out = sobol.write(tmp_path / "s.npz")
    with np.load(out, allow_pickle=False) as a, np.load(sobol.DATA_PATH, allow_pickle=False) as b:
        assert sorted(a.files) == sorted(b.files)
        for k in a.files:
            assert np.array_equal(a[k], b[k])


def test_the_default_sampled_search_does_not_import_scipy_stats() -> None:
    code = (
        "import sys\n"
        "from lyapforce.plant.robots import ur5\n"
        "from lyapforce.plant.bounds import compute_bounds\n"
        "from lyapforce.spec import default_problem\n"
        "compute_bounds(ur5(), default_problem().workspace, show_progress=False)\n"
        "print('scipy.stats' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "LYAPFORCE_CACHE": "off"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "False"

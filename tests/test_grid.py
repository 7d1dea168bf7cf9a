"""The (k_P, k_D) grid every region map is computed on (lyapforce.analysis.grid.GainGrid)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lyapforce import Gains, PlantBounds, SpecError
from lyapforce.analysis.conditions import certified_region, check
from lyapforce.analysis.grid import GainGrid
from lyapforce.analysis.linear import region_comparison

BOUNDS = PlantBounds(lambda_max=5.0, phi=2.0, lambda_min=1.0)


@pytest.mark.parametrize(
    "kp, kd, kf, ki, field",
    [([np.inf, 100.0], [10.0], 1.0, 5.0, "grid.kp"), ([100.0], [np.nan], 1.0, 5.0, "grid.kd"),
     ([], [10.0], 1.0, 5.0, "grid.kp"), ([100.0], [-1.0], 1.0, 5.0, "grid.kd"),
     ([100.0], [0.0], 1.0, 5.0, "grid.kd"), (["a"], [10.0], 1.0, 5.0, "grid.kp"),
     ([100.0], [10.0], -1e-9, 5.0, "grid.kf"), ([100.0], [10.0], 1.0, 0.0, "grid.ki"),
     ([100.0], [10.0], 1.0, np.inf, "grid.ki"), ([100.0], [10.0], "x", 5.0, "grid.kf")],
    ids=["kp-inf", "kd-nan", "kp-empty", "kd-negative", "kd-zero", "kp-text", "kf-negative",
         "ki-zero", "ki-inf", "kf-text"],
)
def test_bad_grid_is_refused_naming_the_field(kp, kd, kf, ki, field):
    """One validation for every region map: the grid's own, naming the field."""
    with pytest.raises(SpecError, match=field.replace(".", r"\.")) as err:
        GainGrid(kp, kd, kf, ki)
    assert err.value.field == field


def test_limits_of_the_fixed_gains_match_gains():
    """k_F = 0 is admitted (as by Gains), any k_I > 0 is; the smallest positive k_I too."""
    GainGrid([1.0], [1.0], 0.0, 5.0)
    tiny = np.nextafter(0.0, 1.0)
    assert GainGrid([1.0], [1.0], 1.0, tiny).ki == tiny
    assert Gains(1.0, 1.0, 0.0, tiny).ki == tiny  # the same limit as the gains themselves


def test_axes_are_read_only_float_copies():
    kp = [100, 200, 400]
    g = GainGrid(kp, np.array([[10.0, 20.0]]), 1, 5)
    assert g.kp.dtype == float and g.kd.shape == (2,)  # a 2-D axis is flattened
    with pytest.raises(ValueError):
        g.kp[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.kf = 2.0  # type: ignore[misc]
    src = np.array([1.0, 2.0])
    g2 = GainGrid(src, src, 1, 5)
    src[0] = 99.0
    assert g2.kp[0] == 1.0  # a copy: changing the caller's array does not move the grid


def test_shape_mesh_gains_and_points_agree():
    g = GainGrid([100.0, 200.0, 400.0], [10.0, 20.0], 0.5, 5.0)
    assert g.shape == (2, 3) and g.size == 6
    KP, KD = g.mesh()
    assert KP.shape == KD.shape == g.shape
    rng = np.random.default_rng(1)
    for _ in range(5):
        i, j = int(rng.integers(2)), int(rng.integers(3))
        assert g.gains(i, j) == Gains(KP[i, j], KD[i, j], 0.5, 5.0)
    mask = np.zeros(g.shape, dtype=bool)
    mask[1, 0] = mask[0, 2] = True
    assert g.points(mask) == ((400.0, 10.0), (100.0, 20.0))  # row by row: k_D = 10 first


def test_spaced_grid_ends_spacing_and_errors():
    g = GainGrid.spaced(1.0, 5.0, kp_range=(50, 4000), kd_range=(5, 400), n_kp=7, n_kd=5)
    assert g.shape == (5, 7)
    assert g.kp[0] == pytest.approx(50.0, rel=1e-12) and g.kp[-1] == pytest.approx(4000.0, rel=1e-12)
    ratios = g.kp[1:] / g.kp[:-1]
    np.testing.assert_allclose(ratios, ratios[0], rtol=1e-12)  # geometric
    lin = GainGrid.spaced(1.0, 5.0, kp_range=(50, 4000), kd_range=(5, 400), n_kp=7, n_kd=5, log=False)
    np.testing.assert_allclose(np.diff(lin.kp), np.diff(lin.kp)[0], rtol=1e-12)  # linear
    assert GainGrid.spaced(1.0, 5.0, kp_range=(1, 2), kd_range=(1, 2)).shape == (200, 200)
    for kw, field in [(dict(kp_range=(0, 10)), "kp_range"), (dict(kd_range=(1, np.inf)), "kd_range"),
                      (dict(kp_range=(1, 2, 3)), "kp_range"), (dict(n_kp=0), "n_kp"),
                      (dict(n_kd=2.5), "n_kd"), (dict(n_kd=True), "n_kd")]:
        args = {"kp_range": (1, 2), "kd_range": (1, 2), **kw}
        with pytest.raises(SpecError) as err:
            GainGrid.spaced(1.0, 5.0, **args)
        assert err.value.field == field


def test_equality_compares_values():
    a = GainGrid([1.0, 2.0], [3.0], 1.0, 5.0)
    assert a == GainGrid(np.array([1.0, 2.0]), (3.0,), 1, 5)
    assert a != GainGrid([1.0, 2.5], [3.0], 1.0, 5.0)
    assert a != GainGrid([1.0, 2.0], [3.0], 1.0, 6.0)


def test_region_results_hold_the_grid_they_were_computed_on():
    """The certified region and the exact comparison hold the same grid and agree on (41)–(43)."""
    grid = GainGrid.spaced(1.0, 5.0, kp_range=(100, 5000), kd_range=(10, 500), n_kp=9, n_kd=8)
    cr = certified_region(grid, BOUNDS)
    rc = region_comparison(BOUNDS, (5e3, 5e4), grid)
    assert cr.grid is grid and rc.grid is grid
    assert cr.certified.shape == cr.robustness.shape == grid.shape
    assert np.array_equal(cr.certified, np.asarray(rc.certified))
    assert 0 < cr.certified.sum() < grid.size
    i, j = np.argwhere(cr.certified)[0]
    assert check(grid.gains(i, j), BOUNDS).certified

"""Medians ignoring NaN (calibrate.estimation.median): numpy's values bit for bit, over either kind of axis."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from calibrate.estimation.median import median, nanmedian


def _numpy(values, axis):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)      # all-NaN columns
        return np.nanmedian(values, axis=axis)


@pytest.mark.parametrize("shape, axis", [((1001, 4, 3), 0), ((1000, 5), 0), ((700, 11, 11), 2), ((9, 7), 1),
                                         ((8, 6, 2), 1), ((1, 3), 0), ((2, 3), 0)])
@pytest.mark.parametrize("missing", [0.0, 0.1, 0.6])
def test_nanmedian_equals_numpy_bitwise(shape, axis, missing):
    rng = np.random.default_rng(len(shape) + int(10 * missing))
    values = rng.normal(size=shape) * 10.0 ** rng.integers(-6, 3, size=shape)
    values[rng.random(shape) < missing] = np.nan
    values.flat[:3] = 0.25                                   # ties
    expected = _numpy(values, axis)
    assert np.array_equal(nanmedian(values, axis=axis), expected, equal_nan=True)


def test_nanmedian_all_missing_column_is_nan():
    values = np.array([[1.0, np.nan], [3.0, np.nan], [2.0, np.nan], [4.0, np.nan]])
    assert np.array_equal(nanmedian(values, axis=0), [2.5, np.nan], equal_nan=True)
    assert nanmedian(np.zeros((0, 3)), axis=0).shape == (3,) and np.isnan(nanmedian(np.zeros((0, 3)), axis=0)).all()


@pytest.mark.parametrize("missing", [1, 2, 5])
def test_nanmedian_with_as_many_missing_in_every_column_equals_numpy(missing):
    """The single-selection branch with NaN taken as +inf (genuine infinities and ties included)."""
    rng = np.random.default_rng(missing)
    values = rng.choice([0.5, 1.0, 2.0, np.inf], size=(40, 13)) + rng.normal(size=(40, 13)) * (rng.random((40, 13)) < 0.5)
    for row in values:
        row[rng.permutation(13)[:missing]] = np.nan
    assert np.array_equal(nanmedian(values, axis=1), _numpy(values, 1), equal_nan=True)


@pytest.mark.parametrize("shape, axis", [((1001,), None), ((1000,), None), ((40, 3), 0), ((9, 7, 3), 1), ((6, 5), None)])
@pytest.mark.parametrize("missing", [0.0, 0.05])
def test_median_equals_numpy_bitwise_nan_where_numpy_gives_nan(shape, axis, missing):
    rng = np.random.default_rng(len(shape) + int(100 * missing))
    values = rng.normal(size=shape) * 10.0 ** rng.integers(-6, 3, size=shape)
    values[rng.random(shape) < missing] = np.nan
    if missing:
        values.flat[1] = np.nan
    expected = np.median(values, axis=axis)
    got = median(values, axis=axis)
    assert isinstance(got, float) == (axis is None)
    assert np.array_equal(got, expected, equal_nan=True)
    if missing:
        assert np.isnan(got).any()
    assert median([3, 1, 2, 10]) == 2.5 and np.isnan(median([])) and median(np.zeros((0, 2)), axis=0).shape == (2,)


@pytest.mark.skipif(int(np.__version__.split(".")[0]) < 2, reason="numpy 1 imports numpy.ma with numpy itself")
def test_median_does_not_import_numpy_masked_arrays():
    """numpy 2's median imports numpy.ma on its first call (5-10 ms of a command's start); ours does not."""
    import subprocess
    import sys

    code = ("import sys, numpy as np\nfrom calibrate.estimation.median import median\nmedian(np.arange(5.0))\n"
            "assert 'numpy.ma' not in sys.modules\nnp.median(np.arange(5.0))\nassert 'numpy.ma' in sys.modules\n")
    subprocess.run([sys.executable, "-c", code], check=True)

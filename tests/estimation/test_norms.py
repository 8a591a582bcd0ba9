"""Lengths of 3-vectors (calibrate.estimation.norms): np.linalg.norm's numbers, bit for bit, on any layout."""

from __future__ import annotations

import numpy as np
import pytest

from calibrate.estimation.norms import norms


def test_norms_equal_numpy_bitwise_on_every_layout():
    rng = np.random.default_rng(11)
    vectors = rng.normal(size=(2000, 7, 3)) * 10.0 ** rng.integers(-9, 4, size=(2000, 7, 3))
    vectors[rng.random((2000, 7)) < 0.05] = np.nan
    vectors[0, 0] = [np.inf, 1.0, 0.0]
    vectors[0, 1] = [5e-324, 0.0, -0.0]
    for layout in (vectors, np.asfortranarray(vectors), vectors[::3, 1:], vectors.transpose(1, 0, 2),
                   vectors[:, 2], vectors[:, [4, 1, 2]]):
        assert np.array_equal(norms(layout), np.linalg.norm(layout, axis=-1), equal_nan=True)


def test_norms_refuse_other_than_three_coordinates():
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\), got \(4, 2\)"):
        norms(np.zeros((4, 2)))

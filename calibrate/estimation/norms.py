"""Lengths of 3-vectors: the numbers of ``np.linalg.norm(vectors, axis=-1)``, several times faster.

``np.linalg.norm`` over a last axis of length 3 squares the array and reduces along that short
axis, which numpy does slowly (a few times the cost of the arithmetic). Its reduction of three
terms adds them in order, ``(x^2 + y^2) + z^2``; so does :func:`norms`, from the three coordinate
planes, so the results are the same bit for bit (``tests/estimation/test_norms.py`` holds it to
that on every layout, and would tell if numpy changed its order).
"""

from __future__ import annotations

import numpy as np


def norms(vectors) -> np.ndarray:
    """Euclidean length of each 3-vector.

    Parameters
    ----------
    vectors : array-like, shape (..., 3)
        Any leading shape (a difference of marker paths, m); NaN propagates.

    Returns
    -------
    ndarray, shape (...)
    """
    vectors = np.asarray(vectors, dtype=float)
    if vectors.shape[-1:] != (3,):
        raise ValueError(f"vectors must have shape (..., 3), got {vectors.shape}")
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    return np.sqrt((x * x + y * y) + z * z)

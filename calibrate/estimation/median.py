"""Medians over one axis of arrays with missing samples (NaN), equal to numpy's (the same values; a median of zeros may be 0.0 where numpy gives -0.0), computed at once.

``np.nanmedian`` over an axis of 600 or more samples calls ``np.median`` once per column
(``apply_along_axis``), and over a shorter one goes through masked arrays; both are slow on the
``(n_frames, n_markers, ...)`` arrays of a capture. Here every column is sorted (partitioned when
nothing is missing) at once and its middle values taken: the median of the n valid values is the
middle one (n odd) or the half sum of the middle two (n even), which is what numpy computes, so the
results are numpy's bit for bit. A column with no valid value gives NaN, without a warning.
"""

from __future__ import annotations

import numpy as np


def nanmedian(values, axis: int = 0) -> np.ndarray:
    """The median over ``axis`` of the values that are not NaN; NaN where there is none.

    Parameters
    ----------
    values : array-like of float
        Any shape; NaN where missing.
    axis : int
        The axis to take the median over (it is removed from the result).

    Returns
    -------
    ndarray of float
        ``values.shape`` without ``axis``: what ``np.nanmedian(values, axis=axis)`` returns.
    """
    values = np.ascontiguousarray(np.moveaxis(np.asarray(values, dtype=float), axis, -1))   # rows: faster selections
    size = values.shape[-1]
    if size == 0:
        return np.full(values.shape[:-1], np.nan)
    missing = np.isnan(values)
    count = size - np.count_nonzero(missing, axis=-1)
    same = int(count.flat[0]) if count.size else 0
    if same > 0 and (count == same).all():
        # as many values in every column (all, most often): one selection, NaN taken as +inf, which sorts after
        # them (numpy's two selections, for an even count, cost several times one): the upper middle value, and
        # the lower one is the largest of those below it
        if same < size:
            values = np.where(missing, np.inf, values)
        ordered = np.partition(values, same // 2, axis=-1)
        high = ordered[..., same // 2]
        return high.copy() if same % 2 == 1 else (ordered[..., :same // 2].max(axis=-1) + high) / 2
    ordered = np.sort(values, axis=-1)                       # NaN sort last
    low = np.take_along_axis(ordered, np.maximum((count - 1) // 2, 0)[..., None], axis=-1)[..., 0]
    high = np.take_along_axis(ordered, np.minimum(count // 2, size - 1)[..., None], axis=-1)[..., 0]
    middle = np.where(count % 2 == 1, low, (low + high) / 2)
    return np.where(count > 0, middle, np.nan)


def median(values, axis: int | None = None):
    """``np.median(values, axis)`` (the same values; NaN where a NaN is among them), without its import.

    numpy 2's median asks ``np.ma`` whether its input is a masked array, which imports
    ``numpy.ma`` on the first call of a process (10 ms of a command's start). Arrays of float,
    any shape; ``axis`` None for the median of every value. A float (``axis`` None) or an array.
    """
    values = np.asarray(values, dtype=float)
    if axis is None:
        values, axis = values.ravel(), 0
    out = nanmedian(values, axis)
    if values.shape[axis]:
        out = np.where(np.isnan(values).any(axis=axis), np.nan, out)
    return float(out) if out.ndim == 0 else out

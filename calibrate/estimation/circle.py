"""Circle fits in the plane: Kasa, Pratt, Taubin, Hyper and the geometric (orthogonal distance) fit.

All fits take points ``(n, 2)`` in metres (NaN rows are dropped and counted) and return a
:class:`CircleFit` with the centre, the radius, the geometric residuals ``|p - c| - r`` of the
samples used, and how many samples that was.

- Kasa (1976): linear least squares on ``x^2 + y^2 + D x + E y + F``; the seed thesis' choice.
  Cheap but biased towards small radii on short arcs.
- Pratt (1987), Taubin (1991), Hyper (Al-Sharadqah & Chernov 2009): algebraic fits
  ``A z + B x + C y + D = 0`` (``z = x^2 + y^2``) under a quadratic constraint, solved as a
  generalised eigenproblem. Hyper has no essential bias to second order.
- Geometric: minimises the orthogonal distances with Levenberg-Marquardt, started from Hyper;
  the maximum-likelihood fit under isotropic Gaussian noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import FitError

METHODS = ("kasa", "pratt", "taubin", "hyper", "geometric")


@dataclass(frozen=True, eq=False)
class CircleFit:
    """A circle fitted to planar points.

    Attributes
    ----------
    center : ndarray, shape (2,)
    radius : float
    residuals : ndarray, shape (n_used,)
        Signed orthogonal distances ``|p - center| - radius`` of the samples used, m.
    n_used : int
        Samples used (finite rows of the input).
    method : str
    """

    center: np.ndarray
    radius: float
    residuals: np.ndarray
    n_used: int
    method: str

    @property
    def mse(self) -> float:
        """Mean square geometric residual, m^2 (the seed's MSE of eq. 5.13); NaN when no sample was used
        (a marker whose every sample a robust fit left out): callers report it as not determined."""
        return float(np.mean(self.residuals ** 2)) if self.residuals.size else math.nan

    @property
    def rms(self) -> float:
        return float(np.sqrt(self.mse))


def _clean(points) -> np.ndarray:
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must have shape (n, 2), got {points.shape}")
    points = points[np.isfinite(points).all(axis=1)]
    if points.shape[0] < 3:
        raise FitError(f"a circle needs at least 3 valid samples, found {points.shape[0]}")
    return points


def _finish(points: np.ndarray, center: np.ndarray, radius: float, method: str) -> CircleFit:
    residuals = np.linalg.norm(points - center, axis=1) - radius
    return CircleFit(center=np.asarray(center, dtype=float), radius=float(radius), residuals=residuals,
                     n_used=points.shape[0], method=method)


def fit_kasa(points) -> CircleFit:
    """Kasa's linear fit (the seed thesis' ``circle_fitting``)."""
    points = _clean(points)
    mean = points.mean(axis=0)
    xy = points - mean
    design = np.column_stack([xy, np.ones(len(xy))])
    rhs = -(xy ** 2).sum(axis=1)
    singular = np.linalg.svd(design / np.abs(design).max(axis=0).clip(1e-300), compute_uv=False)
    if singular[-1] < 1e-10 * singular[0]:
        raise FitError("Kasa fit failed: the points lie on a line (infinite radius)")
    (d, e, f), *_ = np.linalg.lstsq(design, rhs, rcond=None)
    center = np.array([-d / 2, -e / 2])
    radius_sq = center @ center - f
    if not radius_sq > 0:
        raise FitError("Kasa fit failed: the points do not determine a circle (collinear?)")
    return _finish(points, center + mean, np.sqrt(radius_sq), "kasa")


def _algebraic(points: np.ndarray, method: str) -> CircleFit:
    mean = points.mean(axis=0)
    xy = points - mean
    z = (xy ** 2).sum(axis=1)
    scale = np.sqrt(z.mean())
    if not scale > 0:
        raise FitError(f"{method} fit failed: all samples coincide")
    xy, z = xy / scale, z / scale ** 2  # well-conditioned moments
    design = np.column_stack([z, xy, np.ones(len(z))])
    moments = design.T @ design / len(z)
    center, radius = algebraic_circle(moments, z.mean(), method)
    return _finish(points, center * scale + mean, radius * scale, method)


def algebraic_circle(moments: np.ndarray, z_mean: float, method: str) -> tuple[np.ndarray, float]:
    """Centre (2,) and radius of the Pratt, Taubin or Hyper fit from the moments of its design.

    ``moments`` (4, 4): the mean of d d^T over the points, d = (z, x, y, 1), of points centred
    and scaled (``z = x^2 + y^2``); ``z_mean``: the mean of z. The circle is in those coordinates.
    """
    pratt = np.array([[0, 0, 0, -2], [0, 1, 0, 0], [0, 0, 1, 0], [-2, 0, 0, 0]], dtype=float)
    taubin = np.array([[4 * z_mean, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 0]], dtype=float)
    constraint = {"pratt": pratt, "taubin": taubin, "hyper": 2 * taubin - pratt}[method]
    # M A = eta N A: the admissible solution is the smallest non-negative finite eta. Pratt's and
    # Hyper's N are invertible (det -4), so numpy's eig of N^-1 M gives the same pairs without
    # importing scipy (most of a second); Taubin's N is singular and needs the generalised solver.
    if method == "taubin":
        import scipy.linalg

        eta, vectors = scipy.linalg.eig(moments, constraint)
    else:
        eta, vectors = np.linalg.eig(np.linalg.solve(constraint, moments))
    eta = np.real_if_close(eta, tol=1e6)
    finite = np.isfinite(eta) & (np.abs(np.imag(eta)) < 1e-9)
    values = np.real(eta)
    tolerance = 1e-12 * max(1.0, np.abs(values[finite]).max(initial=0.0))
    candidates = np.flatnonzero(finite & (values > -tolerance))
    if candidates.size == 0:
        raise FitError(f"{method} fit failed: no admissible solution (collinear points?)")
    best = candidates[np.argmin(values[candidates])]
    a, b, c, d = np.real(vectors[:, best])
    if abs(a) < 1e-14 * np.abs([b, c, d]).max():
        raise FitError(f"{method} fit failed: the points lie on a line (infinite radius)")
    center = np.array([-b / (2 * a), -c / (2 * a)])
    radius_sq = (b * b + c * c - 4 * a * d) / (4 * a * a)
    if not radius_sq > 0:
        raise FitError(f"{method} fit failed: negative squared radius")
    return center, np.sqrt(radius_sq)


def fit_pratt(points) -> CircleFit:
    return _algebraic(_clean(points), "pratt")


def fit_taubin(points) -> CircleFit:
    return _algebraic(_clean(points), "taubin")


def fit_hyper(points) -> CircleFit:
    """Al-Sharadqah & Chernov's hyper-accurate algebraic fit (no essential bias)."""
    return _algebraic(_clean(points), "hyper")


def fit_geometric(points) -> CircleFit:
    """Orthogonal-distance fit (Levenberg-Marquardt from the Hyper fit)."""
    points = _clean(points)
    start = _algebraic(points, "hyper")

    def residual(params):
        return np.hypot(points[:, 0] - params[0], points[:, 1] - params[1]) - params[2]

    def jacobian(params):
        delta = points - params[:2]
        distance = np.maximum(np.hypot(delta[:, 0], delta[:, 1]), 1e-300)
        return np.column_stack([-delta / distance[:, None], -np.ones(len(points))])

    import scipy.optimize

    solution = scipy.optimize.least_squares(residual, np.append(start.center, start.radius), jac=jacobian,
                                            method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    center, radius = solution.x[:2], solution.x[2]
    return _finish(points, center, abs(radius), "geometric")


def fit_circle(points, method: str = "hyper") -> CircleFit:
    """Fit a circle with the named method (one of :data:`METHODS`)."""
    fits = {"kasa": fit_kasa, "pratt": fit_pratt, "taubin": fit_taubin, "hyper": fit_hyper, "geometric": fit_geometric}
    if method not in fits:
        raise ValueError(f"unknown circle fit '{method}'; expected one of {', '.join(METHODS)}")
    return fits[method](points)

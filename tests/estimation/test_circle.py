"""Circle fits: exact on exact data, Kasa's short-arc bias, and the unbiased fits, over seeded trials."""

from __future__ import annotations

import numpy as np
import pytest

from calibrate.errors import FitError
from calibrate.estimation.circle import METHODS, fit_circle


def _arc(center, radius, degrees, n=400, start=0.3):
    t = start + np.linspace(0.0, np.radians(degrees), n)
    return np.asarray(center) + radius * np.column_stack([np.cos(t), np.sin(t)])


@pytest.mark.parametrize("method", METHODS)
def test_fit_circle_exact_data_exact_result(method):
    points = _arc([0.31, -0.27], 0.123, 35.0)
    fit = fit_circle(points, method)
    assert np.abs(fit.center - [0.31, -0.27]).max() < 1e-10
    assert abs(fit.radius - 0.123) < 1e-10
    assert fit.n_used == 400 and fit.rms < 1e-10 and fit.method == method


@pytest.mark.parametrize("method", METHODS)
def test_fit_circle_drops_nan_rows_and_counts_them(method):
    points = _arc([0.0, 0.0], 0.1, 90.0, n=50)
    points[[3, 7, 11]] = np.nan
    fit = fit_circle(points, method)
    assert fit.n_used == 47 and fit.residuals.shape == (47,)


def test_kasa_is_biased_on_short_arcs_and_hyper_geometric_are_not():
    rng = np.random.default_rng(0)
    exact = _arc([0.2, 0.1], 0.12, 40.0, n=500)
    bias = {}
    for method in ("kasa", "hyper", "geometric"):
        errors = [fit_circle(exact + rng.normal(0, 1e-3, exact.shape), method).radius - 0.12 for _ in range(100)]
        bias[method] = np.mean(errors)
        standard_error = np.std(errors) / np.sqrt(len(errors))
        if method != "kasa":
            assert abs(bias[method]) < 4 * standard_error, method
    assert bias["kasa"] < -0.01  # shrinks the radius by over 10 mm on a 40 deg arc at 1 mm noise


def test_geometric_fit_is_the_least_squares_circle():
    """At the geometric fit the orthogonal residuals are stationary (mean 0, no pull on the centre) and
    their sum of squares is below every algebraic fit's: it iterates, it does not stop at its Hyper start."""
    rng = np.random.default_rng(3)
    points = _arc([0.2, 0.1], 0.12, 40.0, n=300) + rng.normal(0, 1e-3, (300, 2))
    fits = {method: fit_circle(points, method) for method in METHODS}
    geometric = fits["geometric"]
    radial = points - geometric.center
    unit = radial / np.linalg.norm(radial, axis=1, keepdims=True)
    assert abs(geometric.residuals.mean()) < 1e-12
    assert np.abs((geometric.residuals[:, None] * unit).mean(axis=0)).max() < 1e-12
    for method, fit in fits.items():
        if method != "geometric":
            assert (geometric.residuals ** 2).sum() < (fit.residuals ** 2).sum(), method
    hyper = fits["hyper"]
    radial = points - hyper.center
    unit = radial / np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.abs((hyper.residuals[:, None] * unit).mean(axis=0)).max() > 1e-9  # the start is not stationary


def test_fit_circle_refuses_too_few_or_collinear_points():
    with pytest.raises(FitError, match="at least 3 valid samples, found 2"):
        fit_circle(np.array([[0.0, 0.0], [1.0, 1.0], [np.nan, 0.0]]), "hyper")
    line = np.column_stack([np.linspace(0, 1, 20), np.linspace(0, 2, 20)])
    for method in METHODS:
        with pytest.raises(FitError):
            fit_circle(line, method)
    with pytest.raises(ValueError, match="unknown circle fit"):
        fit_circle(_arc([0, 0], 1, 90), "best")


def _chernov_svd(points, method):
    """Chernov's published SVD algorithms (HyperSVD, PrattSVD, TaubinSVD; "Circular and linear regression",
    2010, and his MATLAB files), written here independently of calibrate.estimation.circle: centre and radius."""
    centroid = points.mean(axis=0)
    x, y = (points - centroid).T
    z = x * x + y * y
    if method == "taubin":
        z_mean = z.mean()
        _, _, vt = np.linalg.svd(np.column_stack([(z - z_mean) / (2 * np.sqrt(z_mean)), x, y]), full_matrices=False)
        a = vt[-1].copy()
        a[0] /= 2 * np.sqrt(z_mean)
        a = np.append(a, -z_mean * a[0])
    else:
        design = np.column_stack([z, x, y, np.ones_like(z)])
        _, s, vt = np.linalg.svd(design, full_matrices=False)
        v = vt.T
        r = design.mean(axis=0)
        n = (np.array([[8 * r[0], 4 * r[1], 4 * r[2], 2], [4 * r[1], 1, 0, 0], [4 * r[2], 0, 1, 0], [2, 0, 0, 0]])
             if method == "hyper" else
             np.array([[0, 0, 0, -2], [0, 1, 0, 0], [0, 0, 1, 0], [-2, 0, 0, 0]], dtype=float))
        w = v @ np.diag(s) @ v.T
        eigenvalues, vectors = np.linalg.eig(w @ np.linalg.inv(n) @ w)
        order = np.argsort(np.real(eigenvalues))
        a = np.linalg.solve(w, np.real(vectors[:, order[1]]))   # the smallest positive one (N has one negative)
    centre = -a[1:3] / a[0] / 2 + centroid
    return centre, np.sqrt(a[1] ** 2 + a[2] ** 2 - 4 * a[0] * a[3]) / abs(a[0]) / 2


@pytest.mark.parametrize("method", ["hyper", "pratt", "taubin"])
def test_the_algebraic_fits_equal_chernovs_svd_algorithms_on_a_noisy_short_arc(method):
    """A reference value from an independent computation: on a noisy 30 deg arc (where the fits differ from one
    another by about 0.1 mm) each algebraic fit equals Chernov's SVD algorithm for it to rounding."""
    rng = np.random.default_rng(11)
    points = _arc([0.2, -0.1], 0.15, 30.0, n=60) + rng.normal(0, 2e-3, (60, 2))
    centre, radius = _chernov_svd(points, method)
    fit = fit_circle(points, method)
    assert np.abs(fit.center - centre).max() < 1e-9 and abs(fit.radius - radius) < 1e-9
    others = [fit_circle(points, m) for m in ("hyper", "pratt", "taubin", "kasa") if m != method]
    assert min(abs(other.radius - radius) for other in others) > 1e-5      # the check can tell the fits apart


def test_the_geometric_fit_equals_a_plain_least_squares_solution():
    """Orthogonal distances minimised by scipy from a far start with numerical derivatives: the same circle."""
    import scipy.optimize

    rng = np.random.default_rng(5)
    points = _arc([0.2, -0.1], 0.15, 50.0, n=80) + rng.normal(0, 2e-3, (80, 2))
    reference = scipy.optimize.least_squares(lambda p: np.hypot(*(points - p[:2]).T) - p[2], [0.25, -0.05, 0.1],
                                             xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    fit = fit_circle(points, "geometric")
    assert np.abs(fit.center - reference[:2]).max() < 1e-8 and abs(fit.radius - reference[2]) < 1e-8

"""Estimation that knows nothing of arms or hands: circle fits, one sweep's axis line, noise, Schur/LM, bounds."""

from .axis import AxisFit, angles_about_line, fit_axis_fused, fit_axis_thesis, pca_frame
from .circle import CircleFit, fit_circle
from .noise import capture_noise, correlation_factor, is_moving, motion_spread, noise_level
from .threads import one_blas_thread

__all__ = ["AxisFit", "CircleFit", "angles_about_line", "capture_noise", "correlation_factor", "fit_axis_fused",
           "fit_axis_thesis", "fit_circle", "is_moving", "motion_spread", "noise_level", "one_blas_thread", "pca_frame"]

from ..lazy import submodule_getattr  # noqa: E402

__getattr__ = submodule_getattr(__name__)

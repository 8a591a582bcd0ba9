"""What ``calibrate track`` needs from a calibration, and its reader of ``hand.json``.

:class:`TrackModel`: per finger the calibrated :class:`~calibrate.hand.model.Finger` (base, a2-a4,
marker coordinates, marker labels) and its glove curves (:class:`GloveCurve`, voltage -> angle,
with the calibrated voltage noise and hysteresis band); the dorsum labels and shape; the
calibration's marker noise and verdict.
SI units here; ``hand.json`` holds mm and degrees. A simulated person's true model comes from
:func:`calibrate.simulate.trial.true_track_model`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ModelError
from ..io.files import sha256_of
from ..kinematics.geometry import is_rigid
from ..hand.model import RANGES, Finger
from ..hand.outputs import read_hand_document
from ..hand.sensors import curve_angle, curve_slope


@dataclass(frozen=True, eq=False)
class GloveCurve:
    """A calibrated glove sensor: ``angle = sum c_i x**i`` with ``x = (v - centre) / half`` (rad, V)."""

    channel: str
    joint: int                      #: 2, 3 or 4
    centre: float
    half: float
    coefficients: np.ndarray        #: rad, ascending powers of x
    voltage_range: tuple            #: V, the range the calibration covered
    voltage_noise: float            #: V, per sample
    hysteresis: float = 0.0         #: width of the hysteresis band, rad: the sensor reads angle - width/2
    #: flexing, angle + width/2 extending (the curve is the band's middle); 0: not modelled

    def angle(self, voltage) -> np.ndarray:
        return curve_angle(self.coefficients, self.centre, self.half, voltage)

    def slope(self, voltage) -> np.ndarray:
        return curve_slope(self.coefficients, self.centre, self.half, voltage)


@dataclass(frozen=True, eq=False)
class TrackFinger:
    """A calibrated finger (its marker labels in ``finger.labels``) and its glove curves (None: no sensor)."""

    finger: Finger
    sensors: tuple = (None, None, None)


@dataclass(frozen=True, eq=False)
class TrackModel:
    """Everything the tracker needs from a calibration (SI units)."""

    fingers: tuple
    dorsum_labels: tuple
    dorsum_shape: np.ndarray        #: (3, 3) l, r, u in w, m
    marker_noise: float             #: per coordinate, m
    source: str = ""
    source_sha256: str = ""
    verdict: str | None = None      #: the calibration's verdict (ok, suspect, failed; None: not given)
    verdict_reasons: tuple = ()


# ---------------------------------------------------------------------------------------------
# the model from hand.json


def _field(document: dict, path: str, where: Path):
    value = document
    for key in path.split("."):
        if not isinstance(value, dict) or key not in value:
            raise ModelError(f"{where}: no '{path}' (expected in a hand.json of calibrate hand)")
        value = value[key]
    return value


def _array(document: dict, path: str, shape, where: Path, scale: float = 1.0) -> np.ndarray:
    value = _field(document, path, where)
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != tuple(shape) or not np.isfinite(array).all():
        raise ModelError(f"{where}: '{path}' must be {' x '.join(map(str, shape))} finite numbers, found {value!r}")
    return array * scale


def _curve(sensor: dict, where: str, path: Path) -> GloveCurve:
    try:
        scaled = sensor["scaled"]
        coefficients = np.radians(np.array(scaled["coefficients_deg"], dtype=float))
        curve = GloveCurve(channel=str(sensor["channel"]), joint=int(sensor["joint"]), centre=float(scaled["centre_v"]),
                           half=float(scaled["half_v"]), coefficients=coefficients,
                           voltage_range=tuple(float(v) for v in sensor["voltage_range_v"]),
                           voltage_noise=float(sensor.get("voltage_noise_v") or 0.0),
                           hysteresis=float(np.radians(sensor.get("hysteresis_deg") or 0.0)))
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"{path}: {where}: a sensor curve needs channel, joint, scaled.centre_v, scaled.half_v, "
                         f"scaled.coefficients_deg and voltage_range_v ({exc})") from None
    numbers = np.array([curve.centre, curve.half, curve.voltage_noise, curve.hysteresis, *curve.voltage_range])
    if not (np.isfinite(numbers).all() and curve.half > 0 and np.isfinite(curve.coefficients).all()
            and curve.coefficients.ndim == 1 and curve.coefficients.size and len(curve.voltage_range) == 2):
        raise ModelError(f"{path}: {where}: sensor '{curve.channel}' has no usable curve (expected finite numbers, "
                         "half_v above 0, a list of coefficients, a voltage range of two values)")
    span = max(abs(curve.voltage_range[1] - curve.voltage_range[0]), 2 * curve.half)
    if not 0 <= curve.voltage_noise <= span or abs(curve.hysteresis) >= math.pi / 2:
        raise ModelError(f"{path}: {where}: sensor '{curve.channel}': expected voltage_noise_v from 0 to the "
                         f"calibrated range's {span:g} V and a hysteresis "
                         f"band below 90 deg, found {curve.voltage_noise!r} V and "
                         f"{math.degrees(curve.hysteresis):g} deg")
    with np.errstate(all="ignore"):
        reach = curve.angle(np.linspace(*curve.voltage_range, 9))
    if not (np.isfinite(reach).all() and np.abs(reach).max() < 2 * math.pi):
        raise ModelError(f"{path}: {where}: sensor '{curve.channel}': its curve gives angles beyond 360 deg (or none) "
                         f"over its voltage range {curve.voltage_range[0]:g}..{curve.voltage_range[1]:g} V")
    return curve


def _noise(document: dict, path: Path) -> float:
    value = _field(document, "fit.noise_mm", path)
    try:
        noise = float(value)
    except (TypeError, ValueError):
        noise = math.nan
    if isinstance(value, bool) or not (math.isfinite(noise) and 0 <= noise < 100):
        raise ModelError(f"{path}: 'fit.noise_mm' must be the marker noise, a number of mm in [0, 100), "
                         f"found {value!r}")
    return noise * 1e-3


def _check_finger(document: dict, name: str, path: Path, base, lengths, markers) -> None:
    """What a hand.json's finger must mean, as hand.toml's reader requires it (:data:`calibrate.hand.model.RANGES`):
    mm units, phalanx lengths in (0, 300] mm, markers within 300 mm, a rigid base, stds >= 0, and each sensor on
    its joint with an increasing voltage range."""
    for key in ("dh.meas_unit", "markers.meas_unit", "base.tr_meas_unit"):
        if _field(document, f"{name}.{key}", path) != "mm":
            raise ModelError(f"{path}: '{name}.{key}' is {_field(document, f'{name}.{key}', path)!r}; expected 'mm'")
    low, high = RANGES["a_mm"]
    if not (np.all(lengths > low * 1e-3) and np.all(lengths <= high * 1e-3)):
        raise ModelError(f"{path}: '{name}.dh.values' {np.round(lengths * 1e3, 3).tolist()} mm; expected phalanx lengths "
                         f"in ({low:g}, {high:g}] mm")
    if np.abs(markers).max() > RANGES["m_mm"][1] * 1e-3:
        raise ModelError(f"{path}: '{name}.markers.values' lie beyond {RANGES['m_mm'][1]:g} mm of their phalanx")
    if not (is_rigid(base) and np.abs(base[:3, 3]).max() <= 0.5):
        raise ModelError(f"{path}: '{name}.base.values' is not a rigid transform within 500 mm of the dorsum")
    spread = document[name]["dh"].get("std")
    if spread is not None and any(v is not None and not (isinstance(v, (int, float)) and v >= 0) for v in spread):
        raise ModelError(f"{path}: '{name}.dh.std' is {spread!r}; expected standard deviations (>= 0) or null")
    for j, sensor in enumerate(document[name]["sensors"]):
        if sensor is not None and (sensor.get("joint") != j + 2 or not sensor["voltage_range_v"][0]
                                   < sensor["voltage_range_v"][1]):
            raise ModelError(f"{path}: '{name}.sensors[{j}]' must be joint {j + 2}'s curve over an increasing "
                             f"voltage range, found joint {sensor.get('joint')!r}, {sensor.get('voltage_range_v')!r} V")


def track_model_from_document(document: dict, path: Path, sha256: str = "") -> TrackModel:
    """The :class:`TrackModel` of a ``hand.json`` document (mm and degrees there, SI here)."""
    names = _field(document, "fingers", path)
    if not isinstance(names, list) or not names:
        raise ModelError(f"{path}: 'fingers' must list the calibrated fingers")
    if len(set(names)) != len(names):
        raise ModelError(f"{path}: 'fingers' names {sorted({n for n in names if names.count(n) > 1})} twice")
    labels = _field(document, "dorsum.labels", path)
    if not isinstance(labels, dict) or set(labels) != {"l", "r", "u"}:
        raise ModelError(f"{path}: 'dorsum.labels' must give the labels of l, r and u")
    fingers = []
    for name in names:
        base = _array(document, f"{name}.base.values", (4, 4), path)
        base[:3, 3] *= 1e-3
        lengths = _array(document, f"{name}.dh.values", (3,), path, 1e-3)
        markers = _array(document, f"{name}.markers.values", (3, 3), path, 1e-3)
        marker_labels = _field(document, f"{name}.markers.labels", path)
        if not isinstance(marker_labels, list) or len(marker_labels) != 3:
            raise ModelError(f"{path}: '{name}.markers.labels' must be the labels of m1, m2, m3")
        sensors = _field(document, f"{name}.sensors", path)
        if not isinstance(sensors, list) or len(sensors) != 3:
            raise ModelError(f"{path}: '{name}.sensors' must hold one entry (or null) per joint 2, 3, 4")
        _check_finger(document, name, path, base, lengths, markers)
        curves = tuple(None if s is None else _curve(s, f"finger '{name}', joint {j + 2}", path)
                       for j, s in enumerate(sensors))
        fingers.append(TrackFinger(finger=Finger(name=name, base=base, lengths=lengths, markers=markers,
                                                 labels=tuple(str(v) for v in marker_labels)), sensors=curves))
    noise = _noise(document, path)
    verdict = document.get("verdict") if isinstance(document.get("verdict"), dict) else {}
    reasons = verdict.get("reasons") or ()
    reasons = reasons if isinstance(reasons, list) else [reasons]
    status = verdict.get("status")
    return TrackModel(fingers=tuple(fingers), dorsum_labels=tuple(str(labels[k]) for k in "lru"),
                      dorsum_shape=_array(document, "dorsum.values", (3, 3), path, 1e-3), marker_noise=noise,
                      source=str(path), source_sha256=sha256, verdict=status if isinstance(status, str) else None,
                      verdict_reasons=tuple(str(r) for r in reasons))


def read_track_model(hand_out) -> TrackModel:
    """Read the calibrated model from the output folder of ``calibrate hand`` (or its ``hand.json``)."""
    path, document = read_hand_document(hand_out, error=ModelError)
    return track_model_from_document(document, path, sha256_of(path))

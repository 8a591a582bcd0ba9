"""The output folder of ``calibrate hand`` (a contract: scripts read it; see docs/hand.md, "Outputs").

``hand.json`` follows the seed's data structure of section 3.3.3 for the model part: one
top-level key per finger (as named in ``hand.toml``) with ``dh.values`` (a2, a3, a4) and
``dh.meas_unit``, ``base.values`` (T^w_0, 4x4) and ``base.tr_meas_unit``, ``angles.values``
(theta1..theta4 per frame) and ``angles.meas_unit``; we add the marker coordinates, the sensor
curves and the standard deviations. Lengths are in mm and angles in degrees in this file (the
edge of the program); ``null`` only where the contract allows it (a frame's angles or the
dorsum pose where the markers do not determine them, standard deviations not computed): any
other non-finite number is an internal error caught before a file is written. ``hand.urdf``,
``dh.md`` and ``report.html`` are made from the same calibration; all four are moved into place
only when all are complete, and the output folder is replaced as a whole.
"""

from __future__ import annotations

import json
import math
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ..errors import CalibrationError
from ..io.files import atomic_directory, check_finite, json_text, output_lock, read_json_document
from ..io.session import HandSession
from ..io.shape import NUMBER, Each, Length, Nullable, Optional, check_shape
from ..io.text import markdown_code, markdown_text, visible
from ..kinematics.geometry import xyz_from_matrix
from ..version import __version__
from .pipeline import HandCalibration, HandOptions, calibrate_hand
from .urdf import hand_urdf_text

FORMAT = 1
KIND = "hand"
#: the JSON Schemas of hand.json and of ``calibrate hand --json`` (``calibrate/schemas/``, their ``$id``)
SCHEMA = f"urn:calibrate:schema:hand:{FORMAT}"
SUMMARY_SCHEMA = "urn:calibrate:schema:hand-summary:1"
RPY_CONVENTION = "R = Rx(phi) Ry(theta) Rz(psi), (phi, theta, psi) as in the seed's Table 3.4"
_PLOT_POINTS = 400


def _list(values, scale: float = 1.0, digits: int = 9, *, nullable: bool = False):
    """Nested lists, scaled and rounded; NaN becomes None only where the contract allows ``null``.

    Elsewhere a NaN stays a NaN, which :func:`calibrate.io.files.check_finite` refuses before
    anything is written.
    """
    array = np.asarray(values, dtype=float) * scale
    out = np.round(array, digits).astype(object)
    if nullable:
        out[~np.isfinite(array)] = None
    return out.tolist()


def _rotation_std_to_rpy(rotation, std) -> list:
    """Standard deviations of (phi, theta, psi) from those of small rotations about the w axes."""
    from ..kinematics.geometry import rotation_about

    if std is None:
        return None
    jacobian = np.zeros((3, 3))
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1e-7
        turned = rotation_about(e, 1e-7) @ rotation
        jacobian[:, k] = (xyz_from_matrix(turned) - xyz_from_matrix(rotation)) / 1e-7
    return np.sqrt((jacobian ** 2) @ (np.asarray(std) ** 2)).tolist()


def _decimate(points: np.ndarray, limit: int = _PLOT_POINTS) -> np.ndarray:
    step = max(1, int(math.ceil(len(points) / limit)))
    return points[::step]


def _sensor_dict(curve) -> dict | None:
    if curve is None:
        return None
    deg = 180.0 / math.pi
    return {"joint": curve.joint, "channel": curve.channel, "degree": curve.degree,
            "coefficients": _list(curve.power_coefficients(), deg, 12),
            "coefficients_unit": "deg / V^i, ascending powers of the voltage",
            "scaled": {"centre_v": curve.centre, "half_v": curve.half, "coefficients_deg": _list(curve.coefficients, deg, 12),
                       "note": "angle = sum c_i x^i with x = (v - centre_v) / half_v (better conditioned)"},
            "voltage_range_v": list(curve.voltage_range), "angle_range_deg": _list(curve.angle_range, deg),
            "residual_deg": curve.residual_rms * deg, "cv_rms_deg": {str(k): v * deg for k, v in curve.cv_rms.items()},
            "monotonic": curve.monotonic, "turning_voltages_v": list(curve.turning_voltages),
            "explained_variance": curve.explained, "samples": curve.samples, "voltage_noise_v": curve.voltage_noise}


def _finger_dict(fc) -> dict:
    finger, std = fc.finger, fc.std
    base = np.array(finger.base, dtype=float)
    values = base.copy()
    values[:3, 3] *= 1e3
    return {
        "dh": {"values": _list(finger.lengths, 1e3), "meas_unit": "mm",
               "std": _list(std["lengths"], 1e3) if std else None},
        "base": {"values": _list(values), "tr_meas_unit": "mm",
                 "position": _list(base[:3, 3], 1e3), "position_std": _list(std["position"], 1e3) if std else None,
                 "rpy": _list(np.degrees(xyz_from_matrix(base[:3, :3]))), "rpy_meas_unit": "deg",
                 "rpy_convention": RPY_CONVENTION,
                 "rpy_std": _list(np.degrees(_rotation_std_to_rpy(base[:3, :3], std["rotation"]))) if std else None},
        "markers": {"labels": list(fc.spec.markers), "frames": [2, 3, 4], "values": _list(finger.markers, 1e3),
                    "meas_unit": "mm", "std": _list(std["markers"], 1e3) if std else None,
                    "note": "m1 in DH frame 2, m2 in frame 3, m3 in frame 4 (the fingertip); (l_i, h_i) of eqs. "
                            "3.31-3.32 are x, y; z is the sideways offset (the seed takes it as 0)"},
        "angles": {"values": _list(fc.angles, 180 / math.pi, 6, nullable=True), "meas_unit": "deg",
                   "std": _list(fc.angle_std, 180 / math.pi, 6, nullable=True) if fc.angle_std is not None else None,
                   "source": "the calibration fit: markers" + (" and the glove sensors marked 'joined_fit'"
                                                               if any(fc.fused_sensors) else "")},
        "angles_rik": {"values": _list(fc.rik_angles if fc.rik_angles is not None else fc.angles, 180 / math.pi, 6,
                                       nullable=True),
                       "meas_unit": "deg",
                       "source": "recursive inverse kinematics: the markers alone, with the calibrated model"},
        "sensors": [None if curve is None else _sensor_dict(curve) | {
            "joined_fit": joined, "hysteresis_deg": None if band is None else math.degrees(band),
            "hysteresis_note": None if band is None else "the sensor reads angle - width/2 flexing, angle + width/2 "
                                                        "extending; the curve is the band's middle"}
                    for curve, joined, band in zip(fc.sensors, fc.fused_sensors, fc.hysteresis)],
        "fit": {"rms_mm": fc.rms * 1e3, "frames_used": fc.frames_used, "plane_rms_mm": fc.plane_rms * 1e3},
        "warnings": list(fc.warnings),
    }


def _plots(fc) -> dict:
    circles = [{"points_mm": _list(_decimate(c["points"]), 1e3, 4, nullable=True), "center_mm": _list(c["center"], 1e3),
                "radius_mm": c["radius"] * 1e3} for c in fc.circles]
    sensors = []
    for curve in fc.sensors:
        if curve is None:
            sensors.append(None)
            continue
        pairs = _decimate(np.column_stack([curve.voltages, np.degrees(curve.angles)]))
        grid = np.linspace(*curve.voltage_range, 100)
        sensors.append({"pairs": _list(pairs, 1.0, 5), "curve": _list(np.column_stack([grid, np.degrees(curve.angle(grid))]), 1.0, 5)})
    return {"circles": circles, "sensors": sensors}


def dorsum_orientations_deg(poses: np.ndarray) -> np.ndarray:
    """Per frame the dorsum's RPY (:data:`RPY_CONVENTION`) in degrees, (T, 3); NaN where the pose is unknown."""
    orientation = np.full((len(poses), 3), np.nan)
    for k in np.flatnonzero(np.isfinite(poses).all(axis=(1, 2))):
        orientation[k] = np.degrees(xyz_from_matrix(poses[k, :3, :3]))
    return orientation


def hand_dict(cal: HandCalibration) -> dict:
    """Everything ``hand.json`` holds."""
    poses = cal.dorsum_poses
    orientation = dorsum_orientations_deg(poses)
    document = {
        "format": FORMAT, "kind": KIND, "schema": SCHEMA,
        "software": {"name": "calibrate", "version": __version__},
        "created_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "session": str(cal.session.path), "capture": {"file": cal.capture_file, "sha256": cal.capture_sha256},
        "method": cal.method,
        "model": {"dh_table": [["link", "a", "d", "theta", "alpha"], [1, 0, 0, "theta1", 90], [2, "a2", 0, "theta2", 0],
                               [3, "a3", 0, "theta3", 0], [4, "a4", 0, "theta4", 0]],
                  "convention": "A_i = Rz(theta_i) Tx(a_i) Rx(alpha_i) (seed Table 3.1); base = T^w_0; "
                                "theta = 0 is the finger in the session's first frame (extended, eq. 3.33)"},
        "dorsum": {"labels": dict(zip("lru", cal.session.dorsum)), "values": _list(cal.dorsum_shape, 1e3),
                   "meas_unit": "mm", "note": "l, r, u in the dorsum frame w (eq. 3.1)"},
        "time": {"values": _list(cal.times, 1.0, 6), "meas_unit": "s"},
        "hand_position": {"values": _list(poses[:, :3, 3], 1e3, 4, nullable=True), "meas_unit": "mm"},
        "hand_orientation": {"values": _list(orientation, 1.0, 5, nullable=True), "meas_unit": "deg",
                             "convention": RPY_CONVENTION},
        "fingers": [fc.spec.name for fc in cal.fingers],
        "fit": {"rms_mm": cal.rms * 1e3, "noise_mm": cal.noise * 1e3, "iterations": cal.iterations,
                "correlation_factor": cal.correlation_factor,
                "options": {"circle_fit": cal.options.circle_fit, "degree": cal.options.degree,
                            "max_degree": cal.options.max_degree}},
        "warnings": list(cal.warnings),
        "verdict": cal.verdict.to_dict(),
        "swaps": [{"markers": [a, b], "frames": [first + 1, last + 1]} for a, b, first, last in cal.cleaning.swaps],
        "rejected": [{"marker": label, "spikes": int(len(frames))} for label, frames in cal.cleaning.spikes.items()],
    }
    for fc in cal.fingers:
        document[fc.spec.name] = _finger_dict(fc)
    document["plots"] = {fc.spec.name: _plots(fc) for fc in cal.fingers}
    return document


def _fmt(value, digits: int = 2, std=None) -> str:
    if value is None:
        return "-"
    text = f"{value:.{digits}f}"
    return text + (f" ± {std:.{digits}f}" if std is not None else "")


def _base_rows(document: dict, key: str, std_key: str) -> list[str]:
    rows = []
    for name in document["fingers"]:
        base = document[name]["base"]
        std = base[std_key] or [None] * 3
        rows.append(f"| {markdown_text(name)} | " + " | ".join(_fmt(v, 2, s) for v, s in zip(base[key], std)) + " |")
    return rows


def hand_markdown_text(document: dict) -> str:
    """``dh.md``: the seed's Tables 3.2-3.4 for this hand, the markers and the sensor curves.

    Every text from the session or the capture (names, labels, channels, warnings) is escaped.
    """
    md = markdown_text
    fingers = document["fingers"]
    lines = [f"# Hand model ({md(document['method'])} method)", "",
             f"Capture {markdown_code(document['capture']['file'])}; lengths in mm, angles in degrees, ± one standard deviation.", "",
             "## Kinematic parameters (Table 3.2 layout)", "", "| Finger | a2 [mm] | a3 [mm] | a4 [mm] |", "|---|---|---|---|"]
    for name in fingers:
        dh = document[name]["dh"]
        std = dh["std"] or [None] * 3
        lines.append(f"| {md(name)} | " + " | ".join(_fmt(v, 2, s) for v, s in zip(dh["values"], std)) + " |")
    lines += ["", "## Position of each finger in the palm-fixed frame w (Table 3.3 layout)", "",
              "| Finger | c_x^w [mm] | c_y^w [mm] | c_z^w [mm] |", "|---|---|---|---|"]
    lines += _base_rows(document, "position", "position_std")
    lines += ["", "## Orientation of the fingers in w as RPY angles (Table 3.4 layout)", "",
              f"Convention: {RPY_CONVENTION}.", "", "| Finger | phi [deg] | theta [deg] | psi [deg] |", "|---|---|---|---|"]
    lines += _base_rows(document, "rpy", "rpy_std")
    lines += ["", "## Markers in their link frames (eqs. 3.31-3.32; z: sideways offset)", "",
              "| Finger | marker | frame | x = l [mm] | y = h [mm] | z [mm] |", "|---|---|---|---|---|---|"]
    for name in fingers:
        markers = document[name]["markers"]
        std = markers["std"] or [[None] * 3] * 3
        for label, frame, values, spread in zip(markers["labels"], markers["frames"], markers["values"], std):
            lines.append(f"| {md(name)} | {md(label)} | {md(frame)} | "
                         + " | ".join(_fmt(v, 2, s) for v, s in zip(values, spread)) + " |")
    lines += ["", "## Glove sensor curves (voltage -> angle)", "",
              "| Finger | joint | channel | degree | voltage range [V] | angle range [deg] | residual [deg] | monotonic |",
              "|---|---|---|---|---|---|---|---|"]
    for name in fingers:
        for sensor in document[name]["sensors"]:
            if sensor is None:
                continue
            v0, v1 = sensor["voltage_range_v"]
            a0, a1 = sensor["angle_range_deg"]
            lines.append(f"| {md(name)} | {md(sensor['joint'])} | {md(sensor['channel'])} | {md(sensor['degree'])} | "
                         f"{v0:.3f}-{v1:.3f} | "
                         f"{a0:.1f}-{a1:.1f} | {sensor['residual_deg']:.2f} | {'yes' if sensor['monotonic'] else 'NO'} |")
    lines += ["", "## DH table of every finger (Table 3.1)", "", "| link | a | d | theta | alpha |", "|---|---|---|---|---|",
              "| 1 | 0 | 0 | theta1 | 90 deg |", "| 2 | a2 | 0 | theta2 | 0 |", "| 3 | a3 | 0 | theta3 | 0 |",
              "| 4 | a4 | 0 | theta4 | 0 |", "", "## Notes", ""]
    lines += [f"- {md(document['model']['convention'])}."]
    lines += [f"- {md(w)}" for w in document["warnings"]]
    return "\n".join(lines) + "\n"


_MAYBE = Nullable(NUMBER)
_FINGER = {
    "dh": {"values": Length(3, _MAYBE), "std": Nullable(Length(3, _MAYBE))},
    "base": {"position": Length(3, _MAYBE), "position_std": Nullable(Length(3, _MAYBE)), "rpy": Length(3, _MAYBE),
             "rpy_std": Nullable(Length(3, _MAYBE)), "rpy_convention": str},
    "markers": {"labels": Length(3, str), "frames": Length(3, int), "values": Length(3, Length(3, _MAYBE)),
                "std": Nullable(Length(3, Length(3, _MAYBE)))},
    "sensors": [Nullable({"joint": int, "channel": str, "degree": int, "voltage_range_v": Length(2, NUMBER),
                          "angle_range_deg": Length(2, NUMBER), "residual_deg": NUMBER, "monotonic": bool,
                          "joined_fit": Optional(bool)})],
    "fit": {"rms_mm": NUMBER, "frames_used": int},
}
_PLOTS = {"circles": [{"points_mm": [Length(2, _MAYBE)], "center_mm": Length(2, NUMBER), "radius_mm": NUMBER}],
          "sensors": [Nullable({"pairs": [Length(2, NUMBER)], "curve": [Length(2, NUMBER)]})]}
#: what a hand.json must hold for ``calibrate report`` (see :mod:`calibrate.io.shape`); plus one
#: key of :data:`_FINGER` shape and one ``plots`` entry per name in ``fingers``
SHAPE = {"format": int, "kind": str, "method": str, "created_utc": str, "capture": {"file": str},
         "fit": {"rms_mm": NUMBER, "noise_mm": NUMBER}, "model": {"convention": str}, "fingers": [str],
         "warnings": [str], "plots": Each(dict)}


def check_hand_document(document, name: str, *, error=CalibrationError) -> None:
    """Refuse a ``hand.json`` document that its readers cannot use, saying where and why."""
    if document.get("format") != FORMAT or document.get("kind") != KIND:
        raise error(f"{name}: not a hand calibration of format {FORMAT} (format {document.get('format')!r}, "
                    f"kind {document.get('kind')!r})")
    if document.get("schema", SCHEMA) != SCHEMA:      # as calibration.json's reader (an older file may have none)
        raise error(f"{name}: schema {document['schema']!r}; this version reads {SCHEMA!r}")
    check_shape(document, SHAPE, name, error=error)
    if not document["fingers"]:
        raise error(f"{name}: fingers is empty; expected the names of the calibrated fingers")
    for finger in document["fingers"]:
        for where, shape, value in ((finger, _FINGER, document.get(finger)),
                                    (f"plots.{finger}", _PLOTS, document["plots"].get(finger))):
            if value is None:
                raise error(f"{name}: fingers names '{visible(finger)}' but {where} is missing; expected an object")
            check_shape(value, shape, name, error=error, at=tuple(where.split(".")))


def read_hand_document(out, *, error=CalibrationError) -> tuple[Path, dict]:
    """Read ``hand.json`` (or the folder holding it); refuse it with ``error`` when unreadable or malformed."""
    path, document = read_json_document(out, "hand.json", "calibrate hand", error=error)
    check_hand_document(document, str(path), error=error)
    return path, document


def write_hand_report(out) -> Path:
    """Rewrite ``report.html`` in ``out`` from its ``hand.json`` alone."""
    from .report import hand_report_html

    out = Path(out)
    _, document = read_hand_document(out)
    text = hand_report_html(document)
    with atomic_directory(out) as staging:
        (staging / "report.html").write_text(text, encoding="utf-8")
    return out


def _hand_json(cal: HandCalibration) -> tuple[str, dict]:
    """The text of ``hand.json`` and the document it reads back as (JSON types only)."""
    text = json_text(hand_dict(cal), "hand.json")
    return text, json.loads(text)


def hand_document(cal: HandCalibration) -> dict:
    """``hand.json`` as written (JSON types only), every number checked finite first."""
    return _hand_json(cal)[1]


def hand_output_texts(cal: HandCalibration, document: dict | None = None) -> dict[str, str]:
    """The text of every file of the output folder, every number checked finite first.

    ``document`` is :func:`hand_document` of ``cal`` when the caller already has it.

    Raises
    ------
    InternalError
        When a NaN or an infinity would be written, naming the file and the key path.
    """
    from .report import hand_report_html

    if document is None:   # the text as encoded once (encoding its read-back gives the same text)
        text, document = _hand_json(cal)
    else:
        text = json_text(document, "hand.json")
    fingers = [fc.finger for fc in cal.fingers]
    check_finite({f.name: {"lengths": f.lengths, "base": f.base, "markers": f.markers} for f in fingers}, "hand.urdf")
    return {"hand.json": text,
            "hand.urdf": hand_urdf_text(fingers, name="hand_calibrated"),
            "dh.md": hand_markdown_text(document),
            "report.html": hand_report_html(document)}


def write_hand_outputs(cal: HandCalibration, out, *, document: dict | None = None) -> Path:
    """Write hand.json, hand.urdf, dh.md and report.html into ``out`` atomically (nothing unless all could be made;
    ``document``: :func:`hand_document`)."""
    out = Path(out)
    texts = hand_output_texts(cal, document)
    with atomic_directory(out) as staging:
        for name, text in texts.items():
            (staging / name).write_text(text, encoding="utf-8")
    return out


def run_hand(session: HandSession, options: HandOptions, out, *, progress=None) -> HandCalibration:
    """Calibrate ``session`` and write the output folder ``out``: what ``calibrate hand`` does.

    ``out`` is checked and locked against other runs before the computing (see
    :func:`calibrate.arm.outputs.run_arm`).
    """
    with output_lock(out):
        calibration = calibrate_hand(session, options, progress=progress)
        if progress:
            progress(f"writing {out}")
        write_hand_outputs(calibration, out)
    return calibration


def hand_summary_dict(document: dict) -> dict:
    """What ``calibrate hand --json`` prints: per finger a2-a4, the base position, the fit and the sensor
    curves, from a ``hand.json`` document (mm and degrees, as in the file); the verdict of the fit when
    the document carries one."""
    fingers = []
    for name in document["fingers"]:
        finger = document[name]
        fingers.append({"name": name, "a_mm": finger["dh"]["values"], "a_std_mm": finger["dh"]["std"],
                        "base_position_mm": finger["base"]["position"], "base_rpy_deg": finger["base"]["rpy"],
                        "rms_mm": finger["fit"]["rms_mm"], "frames_used": finger["fit"]["frames_used"],
                        "sensors": [None if c is None else {"joint": c["joint"], "channel": c["channel"],
                                                            "degree": c["degree"], "residual_deg": c["residual_deg"],
                                                            "monotonic": c["monotonic"]} for c in finger["sensors"]],
                        "warnings": finger["warnings"]})
    verdict = document.get("verdict")
    return {"format": 1, "schema": SUMMARY_SCHEMA, "method": document["method"], "capture": document["capture"],
            "software": document["software"], "rms_mm": document["fit"]["rms_mm"], "noise_mm": document["fit"]["noise_mm"],
            "fingers": fingers, "warnings": document["warnings"],
            "verdict": None if not verdict else {"status": verdict.get("status"),
                                                 "reasons": list(verdict.get("reasons") or [])}}


def summary_lines(cal: HandCalibration, *, ascii: bool = False) -> list[str]:
    """A few lines for the terminal (``ascii``: ± spelled +-)."""
    pm, deg = (" +- ", " deg") if ascii else (" ± ", "°")
    lines = [f"hand calibrated ({cal.method}): {len(cal.fingers)} fingers, marker residual RMS {cal.rms * 1e3:.3f} mm "
             f"(noise {cal.noise * 1e3:.2f} mm per coordinate)"]
    # a table that fits 100 columns: the phalanx lengths (± one standard deviation), then each glove sensor's
    # curve as joint, degree and residual
    rows = []
    for fc in cal.fingers:
        spread = fc.std["lengths"] if fc.std else [None] * len(fc.finger.lengths)
        lengths = [f"{v * 1e3:.2f}" + ("" if s is None else f"{pm}{s * 1e3:.2f}") for v, s in zip(fc.finger.lengths, spread)]
        curves = [c for c in fc.sensors if c is not None]
        sensors = ", ".join(f"j{c.joint} {c.degree} {math.degrees(c.residual_rms):.2f}{deg}" for c in curves) or "-"
        rows.append([visible(fc.spec.name), *lengths, sensors])
    header = ["finger", "a2 mm", "a3 mm", "a4 mm", "sensors: joint, degree, residual"]
    widths = [max(len(cell) for cell in column) for column in zip(header, *rows)]
    for cells in [header] + rows:
        lines.append(("  " + "  ".join(cell.rjust(w) if 0 < k < 4 else cell.ljust(w)
                                      for k, (cell, w) in enumerate(zip(cells, widths)))).rstrip())
    for warning in cal.warnings:
        lines.append(f"warning: {visible(warning)}")
    lines.append(f"verdict: {cal.verdict.status}")
    lines += [f"  {visible(reason)}" for reason in cal.verdict.reasons]
    count = len(cal.warnings)
    lines.append(f"{count} warning{'' if count == 1 else 's'}")
    return lines

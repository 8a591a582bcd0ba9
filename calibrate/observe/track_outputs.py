"""The output folder of ``calibrate track`` (a contract: scripts read it; see docs/tracking.md).

- ``angles.csv``: a header, ``time`` (s), then per finger ``<finger>_theta1``, ``<finger>_theta1_std``,
  ... ``<finger>_theta4_std`` in degrees, one row per frame of the trial; a value the filter cannot
  give (before a finger's first usable frame) is an empty cell, never ``nan``.
- ``track.json``: the seed's section 3.3.3 structure: one key per finger with ``angles.values``
  (m x 4, deg, null where not given) and ``angles.meas_unit``, ``dh.values`` and ``base.values`` of
  the calibration, top-level ``time``, ``hand_position``, ``hand_orientation`` (RPY); we add the
  standard deviations, the rates, the occlusion map, the dorsum frames that were predicted, the
  innovation statistics and the noise and process intensities used. ``"format": 1, "kind": "track"``.
- ``report.html``: made from ``track.json`` alone: first the track's status (:func:`track_status`:
  ok, suspect or failed, with its reasons), the innovation statistics, and per finger the four
  angle traces (deg over s) with their 2-sigma bands, occlusions and predicted dorsum frames shaded.

All three are moved into place only when all are complete.
"""

from __future__ import annotations

import csv
import io
import json
import math
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ..errors import CalibrationError
from ..io.files import atomic_directory, read_json_document
from ..io.html import CHECK_IMAGES, page_start, status_banner
from ..io.svg import COLOURS, Panel, figure_svg, svg_base64
from ..io.text import html_text, plain_label
from ..paths import output_clash
from ..version import __version__
from ..hand.outputs import RPY_CONVENTION, dorsum_orientations_deg
from .track import Track

FORMAT = 1
KIND = "track"
SCHEMA = "urn:calibrate:schema:track:1"  #: the "schema" of track.json (calibrate/schemas/track.schema.json)
_PLOT_POINTS = 1500


def _list(values, scale: float = 1.0, digits: int = 6):
    """Nested lists with NaN as None, scaled and rounded."""
    array = np.asarray(values, dtype=float) * scale
    out = np.round(array, digits).astype(object)
    out[~np.isfinite(array)] = None
    return out.tolist()


def _runs(mask: np.ndarray) -> list[list[int]]:
    """[first, last] frame (0-based, inclusive) of each run of True in ``mask`` (F,)."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return [[int(a), int(b) - 1] for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1))]


def angles_csv_text(track: Track) -> str:
    """``angles.csv``: time (s), then per finger theta1..4 and their std (deg); empty where not given."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    header = ["time"]
    for f in track.fingers:
        for k in range(1, 5):
            header += [f"{f.name}_theta{k}", f"{f.name}_theta{k}_std"]
    writer.writerow(header)
    columns = [np.degrees(np.stack([f.angles, f.std], axis=2)).reshape(len(track.times), 8) for f in track.fingers]
    table = np.concatenate(columns, axis=1) if columns else np.zeros((len(track.times), 0))
    for t, row in zip(track.times, table):
        writer.writerow([f"{t:.6f}"] + [f"{v:.6f}" if math.isfinite(v) else "" for v in row])
    return buffer.getvalue()


def _finger_entry(track: Track, f, tf) -> dict:
    entry = {"angles": {"values": _list(np.degrees(f.angles)), "meas_unit": "deg", "std": _list(np.degrees(f.std)),
                        "rates": _list(np.degrees(f.rates), 1.0, 4), "rates_meas_unit": "deg/s",
                        "start_frame": f.start if f.start >= 0 else None},
             "occlusion": {"labels": list(f.labels), "meas_unit": "frame (0-based, inclusive)",
                           "runs": {f"m{k + 1}": _runs(f.occluded[:, k]) for k in range(3)},
                           "frames": {f"m{k + 1}": int(f.occluded[:, k].sum()) for k in range(3)}},
             "glove": {"frames_used": [int(v) for v in f.sensors_used.sum(axis=0)],
                       "voltages_out_of_range": f.voltages_out_of_range},
             "innovations": {"markers": {"nis": f.nis_markers if math.isfinite(f.nis_markers) else None,
                                         "coordinates": f.dof_markers},
                             "glove": {"nis": f.nis_sensors if math.isfinite(f.nis_sensors) else None,
                                       "coordinates": f.dof_sensors},
                             "note": "mean squared normalised innovation per measured coordinate, at the prediction "
                                     "(1 when the noise model is honest)"},
             "process_intensity": f.intensity, "process_intensity_unit": "rad^2/s^3",
             "limited_frames": f.limited_frames}
    if tf is not None:
        base = np.array(tf.finger.base, dtype=float)
        base[:3, 3] *= 1e3
        entry["dh"] = {"values": _list(tf.finger.lengths, 1e3), "meas_unit": "mm"}
        entry["base"] = {"values": _list(base), "tr_meas_unit": "mm"}
    return entry


def track_dict(track: Track) -> dict:
    """Everything ``track.json`` holds."""
    poses = track.dorsum_poses
    orientation = dorsum_orientations_deg(poses)
    by_name = {tf.finger.name: tf for tf in track.model.fingers} if track.model is not None else {}
    document = {
        "format": FORMAT, "schema": SCHEMA, "kind": KIND, "software": {"name": "calibrate", "version": __version__},
        "created_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "calibration": {"file": track.model_source, "sha256": track.model_sha256},
        "trial": {"file": track.trial, "sha256": track.trial_sha256},
        "method": track.method, "smooth": track.smooth,
        "options": {"tau_s": track.options.tau, "intensity": track.options.intensity,
                    "marker_noise_mm": None if track.options.marker_noise is None else track.options.marker_noise * 1e3},
        "noise": {"marker_mm": track.marker_noise * 1e3 if track.method == "default" else 3.0,
                  "note": "the thesis filter uses the seed's 3 mm (eq. 3.47) and eq. 3.48's voltage variances"},
        "passes": track.passes,
        "time": {"values": _list(track.times), "meas_unit": "s"},
        "hand_position": {"values": _list(poses[:, :3, 3], 1e3, 4), "meas_unit": "mm",
                          "std": _list(track.dorsum_std[:, 3:], 1e3, 4)},
        "hand_orientation": {"values": _list(orientation, 1.0, 5), "meas_unit": "deg", "convention": RPY_CONVENTION,
                             "std": _list(np.degrees(track.dorsum_std[:, :3]), 1.0, 5),
                             "std_note": "of small rotations about the x, y, z axes of the dorsum frame w"},
        "dorsum": {"seen": [int(v) for v in track.dorsum_seen],
                   "predicted": _runs(track.dorsum_predicted),
                   "note": "dorsum markers seen per frame; 'predicted': runs of frames (0-based, inclusive) with "
                           "fewer than three, whose pose is partly or wholly predicted",
                   "nis": track.dorsum_nis if math.isfinite(track.dorsum_nis) else None},
        "fingers": [f.name for f in track.fingers],
        "warnings": list(track.warnings),
    }
    for f in track.fingers:
        document[f.name] = _finger_entry(track, f, by_name.get(f.name))
    return document


def read_track_document(out, *, error=CalibrationError) -> tuple[Path, dict]:
    """Read ``track.json`` (or the folder holding it); refuse it with ``error`` when unreadable."""
    path, document = read_json_document(out, "track.json", "calibrate track", error=error)
    if document.get("format") != FORMAT or document.get("kind") != KIND:
        raise error(f"{path}: not a track of format {FORMAT}")
    if document.get("schema") != SCHEMA:
        raise error(f"{path}: schema: expected {SCHEMA!r} (a track.json of calibrate track), found "
                    f"{str(document.get('schema'))[:80]!r}")
    for key in ("calibration", "trial"):
        entry = document.get(key)
        if not (isinstance(entry, dict) and isinstance(entry.get("file"), str) and isinstance(entry.get("sha256"), str)):
            raise error(f"{path}: {key}: expected {{\"file\": ..., \"sha256\": ...}} (the {key} the track used), found "
                        f"{'nothing' if entry is None else repr(entry)[:80]}")
    return path, document


# ---------------------------------------------------------------------------------------------
# report


def _mask(runs, n: int) -> np.ndarray:
    mask = np.zeros(n, dtype=bool)
    for a, b in runs:
        mask[a:b + 1] = True
    return mask


#: share of a finger's frames with all four angles given below which the track is suspect, failed
TRACKED_SUSPECT, TRACKED_FAILED = 0.95, 0.5
#: share of frames whose dorsum pose was (partly) predicted above which the track is suspect, failed
PREDICTED_SUSPECT, PREDICTED_FAILED = 0.05, 0.5
#: mean normalised innovation squared (1 when the noise model is honest): outside NIS_SUSPECT the 2-std bands
#: are off by more than about 1.4 times; above NIS_FAILED by more than 3 times, and the angles cannot be trusted
NIS_SUSPECT, NIS_FAILED = (0.5, 2.0), 10.0
#: share of a finger's frames held at a joint limit above which the track is suspect
LIMITED_SUSPECT = 0.05
#: the tracker's warning when the calibration it used had failed its checks
_FAILED_CALIBRATION = "the calibration's verdict is 'failed'"
_SUMMARY = {"ok": "every finger tracked through the trial, the filter consistent with its noise model",
            "suspect": "read the reasons below before using these angles",
            "failed": "do not use these angles"}


def tracked_shares(document: dict) -> dict[str, float]:
    """Per finger, the share of the trial's frames with all four angles given."""
    n = len(document["time"]["values"])
    shares = {}
    for name in document["fingers"]:
        values = np.array(document[name]["angles"]["values"], dtype=float).reshape(n, 4)
        shares[name] = float(np.isfinite(values).all(axis=1).mean()) if n else 0.0
    return shares


def track_status(document: dict) -> tuple[str, list[str]]:
    """The overall status of a ``track.json`` document: ``ok``, ``suspect`` or ``failed``, with its reasons.

    Failed: the calibration it used had failed its checks, a finger has angles in fewer than
    :data:`TRACKED_FAILED` of the frames, the dorsum is predicted in more than :data:`PREDICTED_FAILED`
    of them, or a finger's markers or glove innovate more than :data:`NIS_FAILED` times what the filter
    expects. Suspect: the milder limits (:data:`TRACKED_SUSPECT`, :data:`PREDICTED_SUSPECT`,
    :data:`NIS_SUSPECT`, :data:`LIMITED_SUSPECT`) or glove samples outside the calibrated voltages.
    """
    failed, suspect = [], []
    n = len(document["time"]["values"])
    if any(str(w).startswith(_FAILED_CALIBRATION) for w in document.get("warnings", [])):
        failed.append("the calibration this track used failed its checks (see the warnings): the angles rest on it")
    for name, share in tracked_shares(document).items():
        text = f"finger '{name}': angles in {100 * share:.0f}% of the {n} frames"
        if share < TRACKED_FAILED:
            failed.append(text + f" (at least {100 * TRACKED_FAILED:.0f}% needed)")
        elif share < TRACKED_SUSPECT:
            suspect.append(text + f" (below {100 * TRACKED_SUSPECT:.0f}%)")
    predicted = sum(b - a + 1 for a, b in document["dorsum"]["predicted"])
    share = predicted / n if n else 0.0
    text = f"the dorsum pose is predicted (fewer than three dorsum markers seen) in {predicted} of {n} frames"
    if share > PREDICTED_FAILED:
        failed.append(text + f" (more than {100 * PREDICTED_FAILED:.0f}%)")
    elif share > PREDICTED_SUSPECT:
        suspect.append(text + f" (more than {100 * PREDICTED_SUSPECT:.0f}%)")
    for name in document["fingers"]:
        entry = document[name]
        for what in ("markers", "glove"):
            nis = entry["innovations"][what]["nis"]
            if nis is None:
                continue
            text = f"finger '{name}': {what} NIS {nis:.2f} (about 1 when the noise model is honest)"
            if nis > NIS_FAILED:
                failed.append(text + f"; above {NIS_FAILED:g}, the angles are off by far more than their bands")
            elif not NIS_SUSPECT[0] <= nis <= NIS_SUSPECT[1]:
                suspect.append(text + f"; outside {NIS_SUSPECT[0]:g}-{NIS_SUSPECT[1]:g}, the 2-std bands are "
                               + ("too narrow" if nis > 1 else "too wide"))
        out_of_range = entry["glove"]["voltages_out_of_range"]
        if out_of_range:
            suspect.append(f"finger '{name}': {out_of_range} glove samples outside the calibrated voltages (not used)")
        if n and entry["limited_frames"] / n > LIMITED_SUSPECT:
            suspect.append(f"finger '{name}': held at a joint limit in {entry['limited_frames']} of {n} frames")
    status = "failed" if failed else "suspect" if suspect else "ok"
    return status, failed + suspect


_JOINTS = ("theta1, abduction", "theta2, MCP flexion", "theta3, PIP flexion", "theta4, DIP flexion")


def _finger_figure(document: dict, name: str, step: int, predicted: np.ndarray) -> str:
    """Base64 SVG: one finger's four angles (deg) over time (s), with their 2-std bands and shading."""
    t = np.asarray(document["time"]["values"], dtype=float)
    ts = t[::step]
    entry = document[name]
    values = np.array(entry["angles"]["values"], dtype=float).reshape(len(t), 4)[::step]
    std = np.array(entry["angles"]["std"], dtype=float).reshape(len(t), 4)[::step]
    hidden = [_mask(entry["occlusion"]["runs"][key], len(t))[::step] for key in ("m1", "m2", "m3")]
    limits = (float(t[0]), float(t[-1])) if len(t) > 1 else None
    panels = []
    for j, joint in enumerate(_JOINTS):
        first = j == 0
        panel = Panel(title=plain_label(f"{name}: {joint}"), xlabel="time [s]", ylabel="angle [deg]", xlim=limits)
        for k, mask in enumerate(hidden):
            panel.spans(ts, mask, "#000", 0.1, label="marker occluded" if first and k == 0 and mask.any() else None)
        if predicted.any():
            panel.spans(ts, predicted, "#d62728", 0.15, label="dorsum predicted" if first else None)
        panel.band(ts, values[:, j] - 2 * std[:, j], values[:, j] + 2 * std[:, j], COLOURS[0], 0.3,
                   label="2-std band" if first else None)
        panel.line(ts, values[:, j], COLOURS[0], label="angle" if first else None, width=1.0)
        panels.append(panel)
    return svg_base64(figure_svg(panels, width=1060.0, height=250.0, columns=4))


def _fmt(value, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _flagged(text: str, severity: str | None) -> str:
    if severity is None:
        return f"<td>{text}</td>"
    mark = "&#10006;" if severity == "failed" else "&#9888;"
    return f"<td class='flag-{severity}' data-flag='{severity}'>{text} {mark}</td>"


def _nis_flag(nis) -> str | None:
    if nis is None:
        return None
    return "failed" if nis > NIS_FAILED else None if NIS_SUSPECT[0] <= nis <= NIS_SUSPECT[1] else "suspect"


def track_report_html(document: dict) -> str:
    """The self-contained HTML report of a ``track.json`` document."""
    e = html_text
    fingers = document["fingers"]
    t = document["time"]["values"]
    status, reasons = track_status(document)
    shares = tracked_shares(document)
    least = min(shares, key=shares.get) if shares else None
    facts = [f"{len(t)} frames, {t[-1] - t[0] if t else 0:.2f} s of {e(str(document['trial']['file']))}; method "
             f"{e(document['method'])}{' with RTS smoothing' if document['smooth'] else ''}"]
    if least is not None:
        facts.append(f"angles in {100 * min(shares.values()):.0f}% of the frames for the least tracked finger "
                     f"({e(least)}); {len(reasons)} reason{'' if len(reasons) == 1 else 's'} below")
    parts = [page_start("Finger tracking", status), status_banner(status, _SUMMARY[status], facts, reasons),
             f"<h1>Finger tracking</h1><p class='note'>{e(document['created_utc'])} &middot; calibration "
             f"{e(str(document['calibration']['file']))} &middot; marker noise {document['noise']['marker_mm']:.3f} mm "
             "per coordinate</p>", "<h2>Warnings</h2>"]
    parts += [f"<div class='warn'>{e(w)}</div>" for w in document["warnings"]] or ["<p class='ok'>None.</p>"]
    parts.append("<h2>Innovations</h2><p class='note'>Mean squared normalised innovation (NIS) per measured coordinate "
                 "at the prediction: about 1 when the noise model is honest; well above 1, the filter trusts its "
                 "model or its measurements more than they deserve (a wrong calibration, slipping markers, faster "
                 "motion than its process noise allows); well below 1, it trusts them less. Flagged: outside "
                 f"{NIS_SUSPECT[0]:g}-{NIS_SUSPECT[1]:g} (&#9888;), above {NIS_FAILED:g} (&#10006;).</p>"
                 "<table><tr><th class='l'>finger</th><th>angles given [% of frames]</th><th>markers NIS</th>"
                 "<th>coordinates</th><th>glove NIS</th><th>coordinates</th><th>process intensity [rad²/s³]</th>"
                 "<th>m1, m2, m3 occluded [frames]</th><th>at a joint limit [frames]</th></tr>")
    for name in fingers:
        f = document[name]
        inn, occ = f["innovations"], f["occlusion"]["frames"]
        share = shares[name]
        share_flag = "failed" if share < TRACKED_FAILED else "suspect" if share < TRACKED_SUSPECT else None
        limit_flag = "suspect" if t and f["limited_frames"] / len(t) > LIMITED_SUSPECT else None
        parts.append(f"<tr><td class='l'>{e(name)}</td>{_flagged(f'{100 * share:.1f}', share_flag)}"
                     f"{_flagged(_fmt(inn['markers']['nis']), _nis_flag(inn['markers']['nis']))}"
                     f"<td>{inn['markers']['coordinates']}</td>"
                     f"{_flagged(_fmt(inn['glove']['nis']), _nis_flag(inn['glove']['nis']))}"
                     f"<td>{inn['glove']['coordinates']}</td><td>{_fmt(f['process_intensity'], 1)}</td>"
                     f"<td>{occ['m1']}, {occ['m2']}, {occ['m3']}</td>"
                     f"{_flagged(str(f['limited_frames']), limit_flag)}</tr>")
    dorsum = document["dorsum"]
    predicted = sum(b - a + 1 for a, b in dorsum["predicted"])
    parts.append(f"</table><p class='note'>Dorsum: {predicted} of {len(t)} frames with fewer than three dorsum "
                 f"markers (pose predicted); dorsum markers NIS {_fmt(dorsum['nis'])}.</p>")
    parts.append("<h2>Angles</h2><p class='note'>Per finger, theta1-theta4 in degrees over the trial's time in "
                 "seconds: the line is the angle, the blue band its 2-std band; grey: markers of the finger "
                 "occluded (darker: more of them); red: the dorsum pose predicted.</p>")
    if t:
        step = max(1, int(math.ceil(len(t) / _PLOT_POINTS)))
        mask = _mask(dorsum["predicted"], len(t))[::step]
        for name in fingers:
            parts.append(f"<h3>{e(name)}</h3><img alt='angles of {e(name)}' "
                         f"src='data:image/svg+xml;base64,{_finger_figure(document, name, step, mask)}'>")
    parts.append(f"{CHECK_IMAGES}</body></html>")
    return "".join(parts)


def check_track_output(hand_out, trial, out) -> None:
    """Refuse an output folder that would replace what ``calibrate track`` reads: the trial, or the folder of the
    hand calibration (its report.html would become the track's), before any tracking is done."""
    clash = output_clash(out, [trial], [hand_out])
    if clash:
        raise CalibrationError(f"{out}: {clash}; expected a folder of its own for the track's outputs")


def write_track_outputs(track: Track, out) -> Path:
    """Write ``angles.csv``, ``track.json`` and ``report.html`` into ``out`` atomically."""
    out = Path(out)
    document = json.loads(json.dumps(track_dict(track)))
    texts = {"angles.csv": angles_csv_text(track), "track.json": json.dumps(document, indent=1) + "\n",
             "report.html": track_report_html(document)}
    with atomic_directory(out) as staging:
        for name, text in texts.items():
            (staging / name).write_text(text, encoding="utf-8")
    return out


def summary_lines(track: Track) -> list[str]:
    """A few lines for the terminal."""
    lines = [f"tracked {len(track.fingers)} fingers over {len(track.times)} frames ({track.method} filter"
             f"{', smoothed' if track.smooth else ''}; marker noise "
             f"{(track.marker_noise if track.method == 'default' else 3e-3) * 1e3:.2f} mm)"]
    for f in track.fingers:
        occluded = f.occluded.any(axis=1).mean() * 100
        spread = np.degrees(np.sqrt(np.nanmean(f.std ** 2, axis=0))) if np.isfinite(f.std).any() else [math.nan] * 4
        lines.append(f"  {f.name}: NIS markers {_fmt(f.nis_markers if math.isfinite(f.nis_markers) else None)}, "
                     f"glove {_fmt(f.nis_sensors if math.isfinite(f.nis_sensors) else None)}; std theta1-4 "
                     + ", ".join(f"{v:.2f}" for v in spread) + f" deg; markers occluded in {occluded:.0f}% of frames")
    for warning in track.warnings:
        lines.append(f"warning: {warning}")
    return lines


def status_lines(track: Track) -> list[str]:
    """The track's status and its reasons, for the terminal (as the report shows them)."""
    status, reasons = track_status(track_dict(track))
    return [f"status: {status}"] + [f"  {reason}" for reason in reasons]

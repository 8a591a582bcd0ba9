"""The output folder of ``calibrate track`` (a contract: scripts read it; see the README).

- ``angles.csv``: a header, ``time`` (s), then per finger ``<finger>_theta1``, ``<finger>_theta1_std``,
  ... ``<finger>_theta4_std`` in degrees, one row per frame of the trial; a value the filter cannot
  give (before a finger's first usable frame) is an empty cell, never ``nan``.
- ``track.json``: the seed's section 3.3.3 structure: one key per finger with ``angles.values``
  (m x 4, deg, null where not given) and ``angles.meas_unit``, ``dh.values`` and ``base.values`` of
  the calibration, top-level ``time``, ``hand_position``, ``hand_orientation`` (RPY); we add the
  standard deviations, the rates, the occlusion map, the dorsum frames that were predicted, the
  innovation statistics and the noise and process intensities used. ``"format": 1, "kind": "track"``.
- ``report.html``: made from ``track.json`` alone: the innovation statistics, and per finger the
  four angle traces with their 2-sigma bands, occlusions and predicted dorsum frames shaded.

All three are moved into place only when all are complete.
"""

from __future__ import annotations

import csv
import html
import io
import json
import math
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ..errors import CalibrationError
from ..io.files import atomic_directory, read_json_document
from ..io.html import CHECK_IMAGES, CSS, png_base64
from ..version import __version__
from .outputs import RPY_CONVENTION, dorsum_orientations_deg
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
    return path, document


# ---------------------------------------------------------------------------------------------
# report


def _mask(runs, n: int) -> np.ndarray:
    mask = np.zeros(n, dtype=bool)
    for a, b in runs:
        mask[a:b + 1] = True
    return mask


def _figure(document: dict) -> str:
    """One picture: a row per finger, a column per joint; angles with their 2-std bands."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fingers = document["fingers"]
    t = np.asarray(document["time"]["values"], dtype=float)
    step = max(1, int(math.ceil(len(t) / _PLOT_POINTS)))
    ts = t[::step]
    predicted = _mask(document["dorsum"]["predicted"], len(t))[::step]
    figure, axes = plt.subplots(len(fingers), 4, figsize=(13, 2.1 * len(fingers) + 0.6), sharex=True, squeeze=False)
    figure.subplots_adjust(left=0.06, right=0.99, top=1 - 0.5 / (2.1 * len(fingers) + 0.6), bottom=0.06, wspace=0.25,
                           hspace=0.15)
    for row, name in zip(axes, fingers):
        entry = document[name]
        values = np.array(entry["angles"]["values"], dtype=float).reshape(len(t), 4)[::step]
        std = np.array(entry["angles"]["std"], dtype=float).reshape(len(t), 4)[::step]
        hidden = [_mask(entry["occlusion"]["runs"][key], len(t))[::step] for key in ("m1", "m2", "m3")]
        for j, axis in enumerate(row):
            shade = axis.get_xaxis_transform()
            for mask in hidden:
                axis.fill_between(ts, 0, 1, where=mask, transform=shade, color="k", alpha=0.1, lw=0, step="mid")
            axis.fill_between(ts, 0, 1, where=predicted, transform=shade, color="tab:red", alpha=0.15, lw=0, step="mid")
            axis.fill_between(ts, values[:, j] - 2 * std[:, j], values[:, j] + 2 * std[:, j], color="tab:blue",
                              alpha=0.3, lw=0)
            axis.plot(ts, values[:, j], color="tab:blue", lw=0.8)
            axis.tick_params(labelsize=7)
            if row is axes[0]:
                axis.set_title(f"theta{j + 1} [deg]", fontsize=9)
        row[0].set_ylabel(name, fontsize=9)
    for axis in axes[-1]:
        axis.set_xlabel("time [s]", fontsize=8)
    figure.suptitle("angles with 2-std bands; grey: markers occluded (darker: more of them); red: dorsum predicted",
                    fontsize=9)
    return png_base64(figure)


def _fmt(value, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def track_report_html(document: dict) -> str:
    """The self-contained HTML report of a ``track.json`` document."""
    e = html.escape
    fingers = document["fingers"]
    t = document["time"]["values"]
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>Track</title><style>{CSS}</style>"
             "</head><body>",
             f"<h1>Finger tracking</h1><p class='note'>method {e(document['method'])}"
             f"{' with RTS smoothing' if document['smooth'] else ''} &middot; {e(document['created_utc'])} &middot; trial "
             f"{e(str(document['trial']['file']))} ({len(t)} frames, {t[-1] - t[0] if t else 0:.2f} s) &middot; calibration "
             f"{e(str(document['calibration']['file']))} &middot; marker noise {document['noise']['marker_mm']:.3f} mm</p>",
             "<h2>Warnings</h2>"]
    parts += [f"<div class='warn'>{e(w)}</div>" for w in document["warnings"]] or ["<p class='ok'>None.</p>"]
    parts.append("<h2>Innovations</h2><p class='note'>Mean squared normalised innovation per measured coordinate at "
                 "the prediction: about 1 when the noise model is honest; well above 1, the filter trusts its "
                 "model or its measurements more than they deserve (a wrong calibration, slipping markers, faster "
                 "motion than its process noise allows); well below 1, it trusts them less.</p>"
                 "<table><tr><th class='l'>finger</th><th>markers NIS</th><th>coordinates</th><th>glove NIS</th>"
                 "<th>coordinates</th><th>process intensity [rad²/s³]</th><th>m1, m2, m3 occluded [frames]</th>"
                 "<th>at a joint limit [frames]</th></tr>")
    for name in fingers:
        f = document[name]
        inn, occ = f["innovations"], f["occlusion"]["frames"]
        parts.append(f"<tr><td class='l'>{e(name)}</td><td>{_fmt(inn['markers']['nis'])}</td>"
                     f"<td>{inn['markers']['coordinates']}</td><td>{_fmt(inn['glove']['nis'])}</td>"
                     f"<td>{inn['glove']['coordinates']}</td><td>{_fmt(f['process_intensity'], 1)}</td>"
                     f"<td>{occ['m1']}, {occ['m2']}, {occ['m3']}</td><td>{f['limited_frames']}</td></tr>")
    dorsum = document["dorsum"]
    predicted = sum(b - a + 1 for a, b in dorsum["predicted"])
    parts.append(f"</table><p class='note'>Dorsum: {predicted} of {len(t)} frames with fewer than three dorsum "
                 f"markers (pose predicted); dorsum markers NIS {_fmt(dorsum['nis'])}.</p>")
    parts.append(f"<h2>Angles</h2><img alt='angles of every finger' src='data:image/png;base64,{_figure(document)}'>")
    parts.append(f"{CHECK_IMAGES}</body></html>")
    return "".join(parts)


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

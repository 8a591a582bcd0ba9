"""Accuracy reports: ``report.html`` for people, ``report.json`` for machines.

Both are made from the ``calibration.json`` document alone (so ``calibrate report OUT`` can
rewrite them), and ``report.json`` carries every number the HTML shows. The HTML is one
self-contained file: pictures are embedded SVG images (:mod:`calibrate.io.svg`: milliseconds each,
where matplotlib took a quarter of a second), there is no external resource, and it opens offline.
"""

from __future__ import annotations

import math

import numpy as np

from ..io.files import json_text
from ..io.html import CHECK_IMAGES, SPEC_STATUS, STATUSES, page_start, status_banner, worst
from ..io.svg import COLOURS, Panel, figure_svg, svg_base64
from ..io.text import fixed, html_text, plain_label
from .spec import NOT_JUDGED, Spec, judge

REPORT_FORMAT = 1
#: the JSON Schema report.json follows (``calibrate/schemas/report.schema.json``, its ``$id``)
REPORT_SCHEMA = f"urn:calibrate:schema:report:{REPORT_FORMAT}"
#: the QA record of a session, in the order the report shows it
META_LABELS = (("serial", "serial number"), ("robot_id", "robot id"), ("operator", "operator"), ("cell", "cell"),
               ("customer", "customer"), ("capture_date", "capture date"))
_KEYS = (("a", "mm", 1e3, 3), ("alpha", "deg", 180 / math.pi, 4), ("d", "mm", 1e3, 3), ("theta", "deg", 180 / math.pi, 4),
         ("beta", "deg", 180 / math.pi, 4))


def _wrap(value: float) -> float:
    return (value + math.pi) % (2 * math.pi) - math.pi


def _mm(value):
    return None if value is None else value * 1e3


def report_dict(document: dict) -> dict:
    """The figures of the report (mm and degrees), from a ``calibration.json`` document."""
    parameters = []
    for k, (joint, nominal) in enumerate(zip(document["joints"], document["nominal_joints"])):
        row = {"joint": k + 1, "name": joint["name"], "type": joint["type"], "convention": joint["convention"]}
        for key, unit, scale, _ in _KEYS:
            difference = joint[key] - nominal[key]
            if key in ("alpha", "theta", "beta"):
                difference = _wrap(difference)
            std = joint["std"].get(key)
            row[key] = {"nominal": nominal[key] * scale, "calibrated": joint[key] * scale, "difference": difference * scale,
                        "std": None if std is None else std * scale, "unit": unit,
                        "status": joint.get("status", {}).get(key, "identified")}
        parameters.append(row)
    fits = []
    for axis, plot in zip(document["axes"], document.get("plots", [])):
        mse = {label: entry.get("mse_m2") for label, entry in plot["markers"].items()}
        fits.append({"joint": axis["joint"], "name": axis["name"], "type": axis["type"], "method": axis["method"],
                     "arc_deg": axis.get("arc_deg"), "travel_mm": None if "travel_m" not in axis else axis["travel_m"] * 1e3,
                     "markers": axis["markers"], "samples": axis["samples"], "rms_mm": axis["rms_m"] * 1e3,
                     "circle_mse_m2": mse,
                     "circle_rms_mm": {label: None if value is None else math.sqrt(value) * 1e3 for label, value in mse.items()}})
    validation = None
    if document.get("validation"):
        v = document["validation"]
        validation = {"capture": v["capture"], "poses": v["poses"], "marker": v["marker"],
                      "errors_calibrated_mm": [None if e is None else e * 1e3 for e in v["errors_calibrated_m"]],
                      "errors_nominal_mm": [None if e is None else e * 1e3 for e in v["errors_nominal_m"]],
                      "calibrated_mm": {k.replace("_m", ""): x * 1e3 for k, x in v["calibrated"].items()},
                      "nominal_mm": {k.replace("_m", ""): x * 1e3 for k, x in v["nominal"].items()},
                      "improvement_percent": v["improvement_percent"]}
    spec = judge(Spec.from_dict(document["spec"]), document).to_dict() if document.get("spec") else None
    verdict = document.get("verdict")
    return {
        "format": REPORT_FORMAT,
        "schema": REPORT_SCHEMA,
        "robot": document["robot"]["nominal"],
        "session_robot": document["robot"].get("session_robot"),
        "method": document["method"],
        "created_utc": document.get("created_utc"),
        "software": document.get("software"),
        "meta": dict(document.get("meta") or {}),
        "spec": spec,
        "verdict": None if not verdict else {"status": verdict.get("status"), "reasons": list(verdict.get("reasons") or [])},
        "urdf": document.get("urdf"),
        "parameters": parameters,
        "fits": fits,
        "markers": {label: entry["link"] for label, entry in document["markers"].items()},
        "forward_check_mm": [{"joint": f["joint"], "rms_mm": f["rms_m"] * 1e3} for f in document["forward_check"]],
        "refinement": document.get("refinement"),
        "validation": validation,
        "base_std": None if not document.get("base_std") else {
            "translation_mm": [x * 1e3 for x in document["base_std"]["translation_m"]],
            "rotation_deg": [math.degrees(x) for x in document["base_std"]["rotation_rad"]]},
        "tool_std_mm": None if document.get("tool_std_m") is None else [x * 1e3 for x in document["tool_std_m"]],
        "tool_source": document.get("tool_source"),
        "warnings": document.get("warnings", []),
        "inputs": document.get("inputs", []),
        "residuals_mm": [{"joint": r["joint"], "file": r["file"], "samples": r["samples"], "rejected": r["rejected"],
                          "fit": _mm(r.get("sweep_fit_rms_m")), "model": _mm(r.get("model_rms_m")),
                          "noise": _mm(r.get("expected_rms_m")), "model_over_fit": r.get("consistency"),
                          "worst_marker": r.get("worst_marker"), "worst_marker_mm": _mm(r.get("worst_marker_rms_m"))}
                         for r in document.get("residuals", [])],
        "rejected": document.get("rejected", []),
        "swaps": document.get("swaps", []),
        "poses_mm": _poses_figures(document.get("poses")),
    }


def _poses_figures(poses: dict | None) -> dict | None:
    """The static poses' residuals (mm), flagged poses and the parameters they left at the nominal's value."""
    if not poses:
        return None
    return {"alone": poses["alone"],
            "residuals": [{"set": r["set"], "file": r["file"], "poses": r["poses"], "samples": r["samples"],
                           "rejected": r["rejected"], "model": _mm(r["model_rms_m"]), "sigma": _mm(r["model_sigma_m"]),
                           "rigid": _mm(r["rigid_sigma_m"]), "ratio": r["ratio"], "worst_pose": r["worst_pose"],
                           "worst_pose_mm": _mm(r["worst_pose_rms_m"]), "worst_marker": r["worst_marker"],
                           "worst_marker_mm": _mm(r["worst_marker_rms_m"])} for r in poses["residuals"]],
            "undetermined": [f"{u['parameter']}{u['joint']}" for u in poses["undetermined"]],
            "flagged_poses": [{"set": f["set"], "pose": f["pose"], "markers": f["markers"], "error_mm": f["error_m"] * 1e3}
                              for f in poses["flagged"] if "pose" in f]}


def _poses_html(poses: dict | None, e) -> list[str]:
    if not poses:
        return []
    parts = ["<h2>Static poses</h2><p class='note'>3D RMS in mm. <b>model</b>: what the calibration leaves at the "
             "readings; <b>sigma</b>: the noise per coordinate it implies; <b>rigid</b>: the noise per coordinate the "
             "markers of one link show by keeping their distances (empty with one marker per link); <b>ratio</b>: "
             "sigma/rigid, about 1 when one robot explains the poses.</p><table><tr><th class='l'>pose set</th>"
             "<th>poses</th><th>samples</th><th>left out</th><th>model</th><th>sigma</th><th>rigid</th><th>ratio</th>"
             "<th class='l'>worst pose, marker [mm]</th></tr>"]
    for r in poses["residuals"]:
        worst = "" if not r["worst_marker"] else (f"{e(r['worst_pose'])} {_cell(r['worst_pose_mm'], 3)}, "
                                                  f"{e(r['worst_marker'])} {_cell(r['worst_marker_mm'], 3)}")
        parts.append(f"<tr><td class='l'>{e(r['set'])} {e(r['file'])}</td><td>{e(r['poses'])}</td><td>{e(r['samples'])}</td>"
                     f"<td>{e(r['rejected'])}</td><td>{_cell(r['model'], 3)}</td><td>{_cell(r['sigma'], 3)}</td>"
                     f"<td>{_cell(r['rigid'], 3)}</td><td>{_cell(r['ratio'], 2)}</td><td class='l'>{worst}</td></tr>")
    parts.append("</table>")
    for f in poses["flagged_poses"]:
        parts.append(f"<p class='note'>Pose set {e(f['set'])}, pose {e(f['pose'])}: markers {e(', '.join(f['markers']))} "
                     f"left out (up to {f['error_mm']:.2f} mm).</p>")
    if poses["undetermined"]:
        parts.append("<p class='note'>Not determined by the poses, left at the nominal's value: "
                     f"{e(', '.join(poses['undetermined']))}.</p>")
    return parts


# ---------------------------------------------------------------------------------------------
# pictures

def _joint_figure(plot: dict) -> str:
    """Base64 SVG: the markers' decimated paths in the PCA plane with their circles, and the radial residuals."""
    paths = Panel(title=plain_label(f"joint {plot['joint']}: paths in the PCA plane, fitted circles"),
                  xlabel="PCA x [mm]", ylabel="PCA y [mm]", equal=True)
    residuals = Panel(title="residuals", xlabel="sample (decimated)", ylabel="in-plane radial residual [mm]")
    residuals.hline(0.0)
    drawn_centres = set()
    t = np.linspace(0, 2 * np.pi, 120)
    for k, (label, entry) in enumerate(plot["markers"].items()):
        colour = COLOURS[k % len(COLOURS)]
        xy = np.asarray(entry["xy"], dtype=float).reshape(-1, 2) * 1e3
        paths.points(xy[:, 0], xy[:, 1], colour, label=plain_label(label))
        if "center" in entry:
            centre = np.asarray(entry["center"]) * 1e3
            radius = entry["radius"] * 1e3
            paths.line(centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t), colour, width=0.8, dashed=True)
            key = tuple(np.round(centre, 6))
            if key not in drawn_centres:
                paths.cross(*centre)
                drawn_centres.add(key)
            radial = np.hypot(xy[:, 0] - centre[0], xy[:, 1] - centre[1]) - radius
            residuals.points(np.arange(len(radial)), radial, colour)
    return svg_base64(figure_svg([paths, residuals]))


def _validation_figure(validation: dict) -> str:
    """Base64 SVG: the TCP error of every held-out pose, nominal and calibrated model side by side."""
    nominal = np.array([np.nan if e is None else e for e in validation["errors_nominal_mm"]], dtype=float)
    calibrated = np.array([np.nan if e is None else e for e in validation["errors_calibrated_mm"]], dtype=float)
    index = np.arange(1, len(nominal) + 1)
    panel = Panel(title=f"held-out poses: {validation['improvement_percent']:.0f}% lower RMS error with the calibrated "
                  "model", xlabel="validation pose", ylabel="TCP position error [mm]")
    panel.bars(index - 0.2, nominal, 0.4, COLOURS[0], label=f"nominal (RMS {validation['nominal_mm']['rms']:.2f} mm)")
    panel.bars(index + 0.2, calibrated, 0.4, COLOURS[1],
               label=f"calibrated (RMS {validation['calibrated_mm']['rms']:.2f} mm)")
    return svg_base64(figure_svg([panel], height=304.0))


# ---------------------------------------------------------------------------------------------
# HTML

def _cell(value, digits) -> str:
    return "" if value is None else fixed(value, digits)


def report_html(document: dict) -> str:
    """The self-contained HTML report of a ``calibration.json`` document."""
    figures = report_dict(document)
    e = html_text
    status = page_status(figures)
    software = figures.get("software") or {}
    parts = [page_start(f"Calibration of {figures['robot']}", status), _banner(figures, status),
             f"<h1>Kinematic calibration of {e(figures['robot'])}</h1>", _header_table(figures, software)]
    parts += _spec_table(figures)
    validation = figures["validation"]
    parts.append("<h2>Warnings</h2>")
    parts += [f"<div class='warn'>{e(w)}</div>" for w in figures["warnings"]] or ["<p class='ok'>None.</p>"]

    parts.append("<h2>Kinematic parameters</h2><table><tr><th class='l'>joint</th><th class='l'>convention</th>")
    parts += [f"<th>{key} [{unit}]</th>" for key, unit, _, _ in _KEYS]
    parts.append("</tr>")
    for row in figures["parameters"]:
        parts.append(f"<tr><td class='l'>{e(row['joint'])} {e(row['name'])}</td><td class='l'>{e(row['convention'])}</td>")
        for key, unit, _, digits in _KEYS:
            p = row[key]
            status = p["status"]
            calibrated = f"<b>{_cell(p['calibrated'], digits)}</b>"
            if p["std"] is not None:
                calibrated += f" &plusmn; {_cell(p['std'], digits)}"
            elif status != "identified":
                calibrated = (f"<span class='g' title='not measured: {e(status)}'>{_cell(p['calibrated'], digits)} "
                              f"({e(status[:1] or '?')})</span>")
            parts.append(f"<td>{calibrated}<br><span class='note'>nominal {_cell(p['nominal'], digits)} &middot; "
                         f"&Delta; {_cell(p['difference'], digits)}</span></td>")
        parts.append("</tr>")
    parts.append("</table><p class='note'>&plusmn; one standard deviation. (c): fixed by the convention (d between "
                 "parallel axes; beta outside Hayati rows); (g): gauge, the nominal's value, which the data cannot fix "
                 "(where frame 0 sits on axis 1, and the last row). Neither is measured.</p>")
    if figures["base_std"]:
        translation = ", ".join(f"{x:.3f}" for x in figures["base_std"]["translation_mm"])
        rotation = ", ".join(f"{x:.4f}" for x in figures["base_std"]["rotation_deg"])
        parts.append(f"<p class='note'>Base (frame 0 in the capture frame): standard deviation of the translation "
                     f"({translation}) mm and of the rotation about x, y, z ({rotation}) deg.")
        if figures["tool_std_mm"]:
            parts.append(" Tool point: " + ", ".join(f"{x:.3f}" for x in figures["tool_std_mm"]) + " mm.")
        parts.append("</p>")

    parts += _poses_html(figures.get("poses_mm"), e)
    parts.append("<h2>Axis fits</h2><table><tr><th class='l'>joint</th><th>arc [deg] / travel [mm]</th><th>markers</th><th>samples</th>"
                 "<th>RMS residual [mm]</th><th>circle RMS per marker [mm]</th><th>forward check [mm]</th></tr>")
    forward = {f["joint"]: f["rms_mm"] for f in figures["forward_check_mm"]}
    for fit in figures["fits"]:
        mse = ", ".join(f"{label} {value:.3f}" for label, value in fit["circle_rms_mm"].items() if value is not None)
        arc = _cell(fit["arc_deg"], 1) if fit["arc_deg"] is not None else (
            "" if fit["travel_mm"] is None else f"{fit['travel_mm']:.1f} mm")
        parts.append(f"<tr><td class='l'>{e(fit['joint'])} {e(fit['name'])}</td><td>{arc}</td><td>{len(fit['markers'])}</td>"
                     f"<td>{e(fit['samples'])}</td><td>{fit['rms_mm']:.3f}</td><td class='l'>{e(mse)}</td>"
                     f"<td>{_cell(forward.get(fit['joint']), 3)}</td></tr>")
    if not figures["fits"]:
        parts.append("<tr><td class='l' colspan='7'>none: no sweeps (the static poses alone, a whole-model fit from the "
                     "nominal)</td></tr>")
    parts.append("</table>")
    if figures["residuals_mm"]:
        parts.append("<h3>Residuals per sweep</h3><p class='note'>3D RMS in mm. <b>fit</b>: what the sweep's own rigid "
                     "rotation leaves; <b>model</b>: what the calibration of the whole session leaves at each frame's "
                     "angle; <b>noise</b>: sqrt(3) times the noise of consecutive samples; <b>model/fit</b>: the ratio of "
                     "the noise levels the two imply, about 1 when every sweep agrees with one robot and one home.</p>"
                     "<table><tr><th class='l'>sweep</th><th>samples</th><th>left out</th><th>fit</th><th>model</th>"
                     "<th>noise</th><th>model/fit</th><th class='l'>worst marker [mm]</th></tr>")
        for r in figures["residuals_mm"]:
            worst = "" if not r["worst_marker"] else f"{e(r['worst_marker'])} {_cell(r['worst_marker_mm'], 3)}"
            parts.append(f"<tr><td class='l'>{e(r['joint'])} {e(r['file'])}</td><td>{e(r['samples'])}</td><td>{e(r['rejected'])}</td>"
                         f"<td>{_cell(r['fit'], 3)}</td><td>{_cell(r['model'], 3)}</td><td>{_cell(r['noise'], 3)}</td>"
                         f"<td>{_cell(r['model_over_fit'], 2)}</td><td class='l'>{worst}</td></tr>")
        parts.append("</table>")
    if figures["rejected"] or figures["swaps"]:
        parts.append("<h3>Samples left out and labels swapped back</h3><table><tr><th class='l'>sweep</th>"
                     "<th class='l'>marker</th><th>spikes</th><th>outliers</th><th class='l'>frames</th></tr>")
        for r in figures["rejected"]:
            parts.append(f"<tr><td class='l'>{e(r['joint'])} {e(r['file'])}</td><td class='l'>{e(r['marker'])}</td>"
                         f"<td>{e(r['spikes'])}</td><td>{e(r['outliers'])}</td><td class='l'>{e(r['frames'])}</td></tr>")
        for r in figures["swaps"]:
            parts.append(f"<tr><td class='l'>{e(r['joint'])}</td><td class='l'>{e(' and '.join(r['markers']))}</td>"
                         f"<td colspan='2'>swapped back</td><td class='l'>{e(r['frames'][0])}-{e(r['frames'][1])}</td></tr>")
        parts.append("</table>")
    if figures["refinement"]:
        r = figures["refinement"]
        parts.append(f"<p class='note'>Session-wide refinement: {e(r['iterations'])} iterations over {e(r['samples'])} samples, "
                     f"residual RMS {r['initial_rms_m'] * 1e3:.3f} &rarr; {r['rms_m'] * 1e3:.3f} mm; correlation "
                     f"factor {r['correlation_factor']:.2f}.</p>")
    compliance = document.get("compliance")
    if isinstance(compliance, dict) and (compliance.get("joints") or compliance.get("backlash")):
        def spread(value, scale=1.0, form=".1e"):
            return "-" if value is None else format(value * scale, form)

        rows = "".join(f"<tr><td class='l'>{e(j['joint'])}</td><td>c = {j['c_rad_per_Nm']:.3e} rad/(N m)</td>"
                       f"<td>{spread(j['std'])}</td><td>{math.degrees(j['max_deflection_rad']) * 1e3:.1f}</td>"
                       f"<td>{j['rms_without_m'] * 1e3:.3f}</td></tr>" for j in compliance.get("joints") or [])
        rows += "".join(f"<tr><td class='l'>{e(j['joint'])}</td><td>backlash b = {math.degrees(j['b_rad']) * 1e3:.1f} mdeg</td>"
                        f"<td>{spread(j['std'], math.degrees(1.0) * 1e3, '.1f')} mdeg</td>"
                        f"<td>{abs(math.degrees(j['b_rad'])) * 1e3 / 2:.1f}</td><td>{j['rms_without_m'] * 1e3:.3f}</td></tr>"
                        for j in compliance.get("backlash") or [])
        parts.append("<h3>Joint compliance and backlash under gravity</h3><p class='note'>Each joint listed deflects "
                     "by c times its gravity torque (from the nominal model's masses) and sits b/2 to the side that "
                     "torque pushes; the URDF cannot hold this, and robot.urdf is the rigid geometry. Residual RMS "
                     f"{compliance['rms_rigid_m'] * 1e3:.3f} mm with a rigid model, {compliance['rms_m'] * 1e3:.3f} mm "
                     "with these.</p><table><tr><th>joint</th><th>term</th><th>std</th><th>largest deflection "
                     f"[mdeg]</th><th>residual RMS without it [mm]</th></tr>{rows}</table>")
    excess = document.get("beyond_model")
    if isinstance(excess, dict):
        parts.append(f"<p class='note'>Effects beyond the model: {excess['rms_m'] * 1e3:.3f} mm RMS beyond the noise "
                     f"(or the sweeps' own fits), largest on joint {e(excess['largest_joint'])}'s sweep "
                     f"({e(excess['largest_file'])}, {excess['largest_rms_m'] * 1e3:.3f} mm).</p>")
    cross = document.get("cross_validation")
    if isinstance(cross, dict):
        parts.append(f"<p class='note'>Cross-validated TCP ({e(cross['method'])} over {e(cross['configurations'])} "
                     f"stops or poses, marker {e(cross['marker'])}): RMS {cross['tcp_rms_m'] * 1e3:.3f} mm, max "
                     f"{cross['tcp_max_m'] * 1e3:.3f} mm; in-sample {cross['in_sample_tcp_rms_m'] * 1e3:.3f} mm.</p>")
    for plot in document.get("plots", []):
        parts.append(f"<h3>Joint {e(plot['joint'])}</h3><img alt='joint {e(plot['joint'])} fit' "
                     f"src='data:image/svg+xml;base64,{_joint_figure(plot)}'>")

    if validation:
        parts.append("<h2>Validation poses</h2>"
                     f"<img alt='validation errors' src='data:image/svg+xml;base64,{_validation_figure(validation)}'>"
                     "<table><tr><th class='l'>model</th><th>mean [mm]</th><th>RMS [mm]</th><th>max [mm]</th></tr>")
        for name in ("nominal", "calibrated"):
            s = validation[f"{name}_mm"]
            parts.append(f"<tr><td class='l'>{name}</td><td>{s['mean']:.3f}</td><td>{s['rms']:.3f}</td><td>{s['max']:.3f}</td></tr>")
        parts.append(f"</table><p class='note'>{e(validation['poses'])} poses of {e(validation['capture'])}, marker "
                     f"{e(validation['marker'])}. The measured errors include the marker noise of the validation "
                     "capture. The nominal prediction is the nominal table at the identified base with the nominal tool point.</p>")

    by_link: dict[int, list[str]] = {}
    for label, link in figures["markers"].items():
        by_link.setdefault(link, []).append(label)
    parts.append("<h2>Markers</h2><table><tr><th class='l'>link</th><th class='l'>markers</th></tr>")
    for link, labels in sorted(by_link.items()):
        parts.append(f"<tr><td class='l'>{'base' if link == 0 else e(link)}</td><td class='l'>{e(', '.join(labels))}</td></tr>")
    parts.append("</table><h2>Inputs</h2><table><tr><th class='l'>file</th><th class='l'>role</th>"
                 "<th class='l'>SHA-256</th></tr>")
    parts += [f"<tr><td class='l'>{e(i['file'])}</td><td class='l'>{e(i.get('role', ''))}</td>"
              f"<td class='l'><code>{e(i['sha256'])}</code></td></tr>" for i in figures["inputs"]]
    parts.append(f"</table><p class='note'>Written by {e(str(software.get('name', 'calibrate')))} "
                 f"{e(str(software.get('version', '?')))}.</p>")
    parts.append(_signoff(figures))
    parts.append(f"{CHECK_IMAGES}</body></html>")
    return "".join(parts)


def _header_table(figures: dict, software: dict) -> str:
    """The QA record: who, which robot, where, when, with what."""
    e = html_text
    meta = figures.get("meta") or {}
    rows = [(label, meta[key]) for key, label in META_LABELS if meta.get(key)]
    rows += [("nominal model", figures["robot"]), ("method", figures["method"]),
             ("calibrated (UTC)", str(figures.get("created_utc"))),
             ("software", f"{software.get('name', 'calibrate')} {software.get('version', '?')}"),
             ("tool point", str(figures.get("tool_source")))]
    cells = "".join(f"<tr><th>{e(label)}</th><td>{e(str(value))}</td></tr>" for label, value in rows)
    return f"<table class='meta'>{cells}</table>"


def page_status(figures: dict) -> str:
    """The page's status: the worst of the fit's verdict and the spec's result (:data:`calibrate.io.html.STATUSES`)."""
    verdict = (figures.get("verdict") or {}).get("status")
    spec = figures.get("spec")
    return worst(verdict if verdict in STATUSES else None, *([SPEC_STATUS.get(spec["result"])] if spec else []))


def _criterion_text(c: dict) -> str:
    """One spec criterion as a line: its value against its limit."""
    unit = f" {c['unit']}" if c["unit"] else ""
    value = "-" if c["value"] is None else (f"{c['value']:.3f}" if isinstance(c["value"], float) else str(c["value"]))
    limit = f"{c['limit']:.3f}" if isinstance(c["limit"], float) else str(c["limit"])
    if c["status"] == "FAIL":
        detail = f" ({c['detail']})" if c["detail"] else ""
        return f"spec: {c['label']} {value}{unit}, limit {limit}{unit}: FAIL{detail}"
    return f"spec: {c['label']} not judged (limit {limit}{unit}): {c['detail']}"


def _banner(figures: dict, status: str) -> str:
    """The page's first element: the worst of the verdict and the spec, the key figure and every reason."""
    e = html_text
    verdict = figures.get("verdict")
    spec = figures.get("spec")
    verdict_status = (verdict or {}).get("status")
    if status == "failed":
        summary = ("the calibration failed its checks; do not use it" if verdict_status == "failed" else
                   f"the calibration does not meet spec {e(spec.get('name') or spec['file'])}")
    elif status == "not judged":
        summary = ("a criterion of the spec could not be judged" if spec and spec["result"] == NOT_JUDGED else
                   "this calibration carries no verdict of the fit")
    elif status == "suspect":
        summary = "usable, but read the reasons below before relying on it"
    else:
        summary = "the calibration passed its checks" + (f" and spec {e(spec.get('name') or spec['file'])}" if spec
                                                         else "")
    lines = [f"Verdict of the fit: {e(str(verdict_status)) if verdict else NOT_JUDGED.lower()}"
             + ("" if verdict else " (this calibration carries none)")]
    reasons = []
    if spec:
        title = f"{spec['name']} ({spec['file']})" if spec.get("name") else spec["file"]
        lines.append(f"<span data-spec='{e(spec['result'])}'>Spec {e(title)}: <b>{e(spec['result'])}</b></span>")
        reasons += [_criterion_text(c) for c in spec["criteria"] if c["status"] != "PASS"]
    validation = figures["validation"]
    if validation:
        better = validation["calibrated_mm"]["rms"] < validation["nominal_mm"]["rms"]
        lines.append(f"Held-out poses: TCP error RMS {validation['calibrated_mm']['rms']:.2f} mm with the calibrated "
                     f"model, {validation['nominal_mm']['rms']:.2f} mm with the nominal one "
                     f"({abs(validation['improvement_percent']):.0f}% {'lower' if better else 'higher'}), max "
                     f"{validation['calibrated_mm']['max']:.2f} mm")
    reasons += list((verdict or {}).get("reasons") or [])
    return status_banner(status, summary, lines, reasons)


def _spec_table(figures: dict) -> list[str]:
    """The spec's PASS / FAIL per criterion, under the banner."""
    e = html_text
    spec = figures.get("spec")
    if not spec:
        return []
    title = f"Spec {e(spec['name'])} ({e(spec['file'])})" if spec.get("name") else f"Spec {e(spec['file'])}"
    parts = [f"<h2>{title}: {e(spec['result'])}</h2><table><tr><th class='l'>criterion</th><th>value</th><th>limit</th>"
             "<th class='l'>result</th><th class='l'>detail</th></tr>"]
    for c in spec["criteria"]:
        value = "-" if c["value"] is None else (f"{c['value']:.3f}" if isinstance(c["value"], float) else str(c["value"]))
        limit = f"{c['limit']:.3f}" if isinstance(c["limit"], float) else str(c["limit"])
        unit = f" {c['unit']}" if c["unit"] else ""
        css = {"PASS": "PASS", "FAIL": "FAIL"}.get(c["status"], "NJ")
        parts.append(f"<tr><td class='l'>{e(c['label'])}</td><td>{e(value)}{e(unit) if c['value'] is not None else ''}"
                     f"</td><td>&le; {e(limit)}{e(unit)}</td><td class='l {css}' data-criterion='{e(c['name'])}'>"
                     f"{e(c['status'])}</td><td class='l'>{e(c['detail'])}</td></tr>")
    parts.append("</table>")
    return parts


def _signoff(figures: dict) -> str:
    """A block to sign on paper (the print layout keeps it on one page)."""
    e = html_text
    meta = figures.get("meta") or {}
    spec = figures.get("spec")
    result = f" against spec {e(spec['file'])}: <b>{e(spec['result'])}</b>" if spec else ""
    rows = [("Calibrated by", meta.get("operator", "")), ("Reviewed by", ""), ("Accepted by", meta.get("customer", ""))]
    cells = "".join(f"<tr><th class='l'>{e(role)}</th><td class='l'>{e(name)}</td><td></td><td></td></tr>"
                    for role, name in rows)
    return (f"<div class='signoff'><h2>Sign-off</h2><p>Robot {e(meta.get('serial', '') or figures['robot'])}"
            f"{result}.</p><table><tr><th class='l'>role</th><th class='l'>name</th><th class='l'>date</th>"
            f"<th class='l'>signature</th></tr>{cells}</table></div>")


def report_texts(document: dict) -> dict[str, str]:
    """``report.html`` and ``report.json`` for a ``calibration.json`` document."""
    return {"report.html": report_html(document), "report.json": json_text(report_dict(document), "report.json")}


def summary_lines(document: dict) -> list[str]:
    """A few lines for the terminal about a report."""
    figures = report_dict(document)
    count = len(figures["warnings"])
    lines = [f"report of {figures['robot']} ({figures['method']}): {len(figures['parameters'])} joints, "
             f"{count} warning{'' if count == 1 else 's'}"]
    if figures["verdict"]:
        lines.append(f"verdict: {figures['verdict']['status']}")
    if figures["validation"]:
        v = figures["validation"]
        lines.append(f"validation: TCP RMS {v['calibrated_mm']['rms']:.3f} mm calibrated vs {v['nominal_mm']['rms']:.3f} mm "
                     f"nominal ({v['improvement_percent']:.0f}% lower), max {v['calibrated_mm']['max']:.3f} mm")
    if figures["spec"]:
        lines += spec_lines(figures["spec"])
    return lines


def _figure(value, limit: bool = False) -> str:
    """A criterion's value (3 decimals, 3 digits when smaller) or limit (as the spec file wrote it)."""
    if value is None:
        return "-"
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return str(value)
    if limit:
        return f"{value:g}"
    return f"{value:.3f}" if value == 0 or abs(value) >= 0.1 else f"{value:.3g}"


def criterion_text(criterion: dict) -> str:
    """One judged criterion as people read it: what, its value and its limit with units, and why (the detail)."""
    unit = f" {criterion['unit']}" if criterion["unit"] else ""
    value = "not judged" if criterion["value"] is None else f"{_figure(criterion['value'])}{unit}"
    detail = f"; {criterion['detail']}" if criterion["detail"] else ""
    return f"{criterion['label']} {value} (limit {_figure(criterion['limit'], limit=True)}{unit}{detail})"


def spec_lines(spec: dict) -> list[str]:
    """A judged spec (``report.json``'s ``spec``) for the terminal: its result, then each criterion.

    ``calibrate arm --spec`` and ``calibrate report --spec`` both print it.
    """
    return [f"spec {spec['file']}: {spec['result']}"] + [f"  {c['status']}: {criterion_text(c)}"
                                                           for c in spec["criteria"]]


def spec_result_text(spec: dict) -> str:
    """``spec FILE RESULT``, with the criteria that made it FAIL (or NOT JUDGED): value and limit of each."""
    shown = [c for c in spec["criteria"] if c["status"] == spec["result"]] if spec["result"] != "PASS" else []
    return f"spec {spec['file']} {spec['result']}" + (": " + ", ".join(map(criterion_text, shown)) if shown else "")


def result_line(verdict: str | None, reasons: int, spec: dict | None, *, reasons_shown: bool = True) -> str:
    """The summary's last line: the worst of the fit's verdict and the spec, with the failing criteria's figures.

    It starts ``result: failed``, ``result: FAIL``, ``result: NOT JUDGED`` or the verdict (``ok``,
    ``suspect``), so the tail of a log says what the exit status says.
    """
    count = f"{reasons} reason{'' if reasons == 1 else 's'}{' above' if reasons_shown else ''}"
    if not spec:
        return f"result: {verdict or 'ok'}" + (f" ({count})" if reasons else "")
    parts = [spec_result_text(spec)]
    if verdict:
        parts.append(f"verdict {verdict}" + (f" ({count})" if reasons else ""))
    if verdict == "failed":
        word = "failed"
        parts.reverse()
    elif spec["result"] != "PASS":
        word = spec["result"]
    else:
        word = verdict or spec["result"]
    return f"result: {word}" + (" - " + "; ".join(parts) if parts else "")

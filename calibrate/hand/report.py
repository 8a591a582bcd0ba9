"""``report.html`` of ``calibrate hand``: one self-contained page made from ``hand.json`` alone.

The page opens with the verdict of the fit and its reasons (:func:`calibrate.io.html.status_banner`),
and every value a reason names is flagged where the tables show it: a length that cannot be a
phalanx, a finger whose markers leave more than the noise allows, a finger base outside the hand,
a sensor a warning says does not follow its joint. Then, per finger: the three circle fits (m1
about joint 2 in frame 1, m2 about joint 3, m3 about joint 4, each in the frame that turns with the
previous link) and the glove sensor curves over their (voltage, RIK angle) pairs, the seed's Figs.
2.10-2.12, as SVG pictures (:mod:`calibrate.io.svg`).
"""

from __future__ import annotations

import re

import numpy as np

from ..io.html import CHECK_IMAGES, page_start, status_banner
from ..io.svg import COLOURS, Panel, figure_svg, svg_base64
from ..io.text import html_text, plain_label
from .verdict import POSSIBLE, RATIO_FAILED

_CIRCLE_TITLES = ("m1 about joint 2 (frame 1)", "m2 about joint 3 (frame 2)", "m3 about joint 4 (frame 3)")
_SUMMARY = {"ok": "the hand calibration passed its checks",
            "suspect": "usable, but read the reasons below before relying on it",
            "failed": "the hand calibration failed its checks; do not use it",
            "not judged": "this hand.json carries no verdict of the fit"}


def _finger_figure(name: str, plots: dict) -> str:
    """Base64 SVG: a row of the three circle fits (mm) over a row of the three sensor curves (V, deg)."""
    panels = []
    t = np.linspace(0, 2 * np.pi, 200)
    for circle, title in zip(plots["circles"], _CIRCLE_TITLES):
        points = np.array([p for p in circle["points_mm"] if None not in p], dtype=float).reshape(-1, 2)
        centre = np.asarray(circle["center_mm"], dtype=float)
        panel = Panel(title=plain_label(f"{name}: {title}"), xlabel="x [mm]", ylabel="y [mm]", equal=True)
        panel.points(points[:, 0], points[:, 1], COLOURS[0], label="marker")
        panel.line(centre[0] + circle["radius_mm"] * np.cos(t), centre[1] + circle["radius_mm"] * np.sin(t), COLOURS[1],
                   label=f"circle, r = {circle['radius_mm']:.1f} mm", width=1.0, dashed=True)
        panel.cross(*centre)
        panels.append(panel)
    for j, sensor in enumerate(plots["sensors"], start=2):
        title = plain_label(f"{name}: sensor of joint {j}")
        if sensor is None:
            panels.append(Panel(title=title, message="no sensor"))
            continue
        pairs = np.asarray(sensor["pairs"], dtype=float).reshape(-1, 2)
        curve = np.asarray(sensor["curve"], dtype=float).reshape(-1, 2)
        panel = Panel(title=title, xlabel="voltage [V]", ylabel=f"theta{j} [deg]")
        panel.points(pairs[:, 0], pairs[:, 1], COLOURS[0], label="RIK angle")
        panel.line(curve[:, 0], curve[:, 1], COLOURS[1], label="calibration curve", width=1.4)
        panels.append(panel)
    return svg_base64(figure_svg(panels, width=1050.0, height=330.0, columns=3))


def _flags(document: dict) -> dict:
    """{(finger, cell): (severity, note)} for every value a reason of the verdict (or a warning) names.

    Cells: ``"a2"``..``"a4"``, ``"rms"`` (the finger's marker residual), ``"c_z"`` (its base's depth in
    the dorsum frame), ``("sensor", joint)`` (a sensor's residual). Severity is ``"failed"`` when the
    value alone fails the calibration (by the rules of :mod:`calibrate.hand.verdict`), else ``"suspect"``.
    """
    flags: dict = {}
    verdict = document.get("verdict") or {}
    for number, reason in enumerate(verdict.get("reasons") or [], start=1):
        note = f"reason {number}: {reason}"
        match = re.match(r"finger '(?P<finger>[^']*)': (?P<rest>.*)", reason)
        if match:
            finger, rest = match["finger"], match["rest"]
            length = re.match(r"a(?P<k>[234]) = ", rest)
            if length and finger in document:
                value = document[finger]["dh"]["values"][int(length["k"]) - 2]
                failed = value is None or not POSSIBLE[0] * 1e3 < value < POSSIBLE[1] * 1e3
                flags[(finger, f"a{length['k']}")] = ("failed" if failed else "suspect", note)
            ratio = re.match(r"its markers leave .*?, (?P<ratio>[0-9.]+) times", rest)
            if ratio:
                flags[(finger, "rms")] = ("failed" if float(ratio["ratio"]) > RATIO_FAILED else "suspect", note)
        if "outside the hand" in reason:
            severity = "failed" if "look exchanged" in reason else "suspect"
            for finger in re.findall(r"'([^']*)' \d+ mm", reason):
                flags[(finger, "c_z")] = (severity, note)
    for warning in document.get("warnings") or []:
        match = re.match(r"finger '(?P<finger>[^']*)': sensor '[^']*' \(joint (?P<joint>\d)\) does not follow", warning)
        if match:
            flags.setdefault((match["finger"], ("sensor", int(match["joint"]))), ("suspect", warning))
    return flags


def _cell(text: str, flag) -> str:
    """A table cell, marked when a reason names its value."""
    if flag is None:
        return f"<td>{text}</td>"
    severity, note = flag
    mark = "&#10006;" if severity == "failed" else "&#9888;"          # heavy X, warning sign
    return f"<td class='flag-{severity}' title='{html_text(note)}' data-flag='{severity}'>{text} {mark}</td>"


def _number(value, std=None, digits=2) -> str:
    text = "-" if value is None else f"{value:.{digits}f}"
    return text if std is None else f"{text} &plusmn; {std:.{digits}f}"


def hand_report_html(document: dict) -> str:
    """The self-contained HTML report of a ``hand.json`` document."""
    e = html_text
    fingers = document["fingers"]
    fit = document["fit"]
    verdict = document.get("verdict") or {}
    status = verdict.get("status") if verdict.get("status") in _SUMMARY else "not judged"
    flags = _flags(document)
    facts = (f"method {e(document['method'])} &middot; marker residual RMS {fit['rms_mm']:.3f} mm, noise "
             f"{fit['noise_mm']:.3f} mm per coordinate")
    if flags:
        facts += f" &middot; {len(flags)} value{'' if len(flags) == 1 else 's'} flagged in the tables below"
    parts = [page_start("Hand calibration", status),
             status_banner(status, _SUMMARY[status], [f"Verdict of the fit: <b>{e(status)}</b>", facts],
                           verdict.get("reasons") or []),
             f"<h1>Hand calibration</h1><p class='note'>{e(document['created_utc'])} &middot; capture "
             f"{e(document['capture']['file'])}</p>", "<h2>Warnings</h2>"]
    parts += [f"<div class='warn'>{e(w)}</div>" for w in document["warnings"]] or ["<p class='ok'>None.</p>"]
    parts.append("<h2>Kinematic parameters (Table 3.2)</h2><table><tr><th class='l'>finger</th><th>a2 [mm]</th>"
                 "<th>a3 [mm]</th><th>a4 [mm]</th><th>frames used</th><th>residual RMS [mm]</th></tr>")
    for name in fingers:
        f = document[name]
        std = f["dh"]["std"] or [None] * 3
        cells = "".join(_cell(_number(v, s), flags.get((name, f"a{k}")))
                        for k, (v, s) in enumerate(zip(f["dh"]["values"], std), start=2))
        parts.append(f"<tr><td class='l'>{e(name)}</td>{cells}<td>{e(f['fit']['frames_used'])}</td>"
                     f"{_cell(format(f['fit']['rms_mm'], '.3f'), flags.get((name, 'rms')))}</tr>")
    parts.append("</table><h2>Finger base frames in the dorsum frame w (Tables 3.3 and 3.4)</h2><table><tr>"
                 "<th class='l'>finger</th><th>c_x [mm]</th><th>c_y [mm]</th><th>c_z [mm]</th><th>phi [deg]</th>"
                 "<th>theta [deg]</th><th>psi [deg]</th></tr>")
    for name in fingers:
        b = document[name]["base"]
        position_std = b["position_std"] or [None] * 3
        rpy_std = b["rpy_std"] or [None] * 3
        cells = [_cell(_number(v, s), flags.get((name, key)))
                 for key, v, s in zip(("c_x", "c_y", "c_z"), b["position"], position_std)]
        cells += [_cell(_number(v, s), None) for v, s in zip(b["rpy"], rpy_std)]
        parts.append(f"<tr><td class='l'>{e(name)}</td>{''.join(cells)}</tr>")
    parts.append(f"</table><p class='note'>&plusmn; one standard deviation. RPY: {e(document[fingers[0]]['base']['rpy_convention'])}. "
                 f"{e(document['model']['convention'])}. &#10006;: a value the verdict's reasons say fails the "
                 "calibration; &#9888;: one they call suspect (hover for the reason).</p>")
    parts.append("<h2>Glove sensor curves</h2><table><tr><th class='l'>finger</th><th>joint</th><th class='l'>channel</th>"
                 "<th>degree</th><th>voltage range [V]</th><th>angle range [deg]</th><th>residual [deg]</th>"
                 "<th>monotonic</th><th>in the joint fit</th></tr>")
    for name in fingers:
        for s in document[name]["sensors"]:
            if s is None:
                continue
            parts.append(f"<tr><td class='l'>{e(name)}</td><td>{e(s['joint'])}</td><td class='l'>{e(s['channel'])}</td>"
                         f"<td>{e(s['degree'])}</td><td>{s['voltage_range_v'][0]:.3f}-{s['voltage_range_v'][1]:.3f}</td>"
                         f"<td>{s['angle_range_deg'][0]:.1f}-{s['angle_range_deg'][1]:.1f}</td>"
                         f"{_cell(format(s['residual_deg'], '.2f'), flags.get((name, ('sensor', s['joint']))))}"
                         f"<td>{'yes' if s['monotonic'] else 'NO'}</td>"
                         f"<td>{'yes' if s.get('joined_fit') else 'no'}</td></tr>")
    parts.append("</table><p class='note'>The residual is the RMS misfit to the RIK angles (the markers alone, with "
                 "the calibrated model), whose own noise it includes. Sensors in the joint fit had their curve fitted "
                 "together with the hand model and the angles of every frame.</p>")
    for name in fingers:
        parts.append(f"<h2>{e(name)}</h2><img alt='{e(name)} fits' "
                     f"src='data:image/svg+xml;base64,{_finger_figure(name, document['plots'][name])}'>")
    parts.append(f"{CHECK_IMAGES}</body></html>")
    return "".join(parts)

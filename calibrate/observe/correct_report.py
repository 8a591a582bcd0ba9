"""``report.html`` of ``calibrate correct``: the consistency before and after first, then the worst frames drawn.

Each drawn frame shows the hand's links (the dorsum origin to every finger's base, then its joint
centres to the fingertip) as tracked (grey, dashed) and corrected (blue), every pad centre (red
where its force says it touches) and the object's outline (its convex hull projected), from two
views in the corrected hand's own frame w: onto its xy plane (the dorsum's) and onto its xz plane.
Millimetres about the tracked dorsum origin.
"""

from __future__ import annotations

import numpy as np

from ..hand.model import finger_frames
from ..io.html import CHECK_IMAGES, page_start, status_banner
from ..io.svg import COLOURS, Panel, figure_svg, svg_base64
from ..io.text import html_text, plain_label

#: frames drawn: the corrected frames whose pads moved most
WORST = 3


def correct_status(summary: dict) -> tuple[str, list[str]]:
    """ok: every judged frame consistent after; suspect: frames left as measured or passed through; not judged:
    no frame could be judged."""
    reasons = []
    if not summary["judged"]:
        return "not judged", ["no frame had a hand pose, an object pose and every force"]
    if summary["not_solved"]:
        reasons.append(f"{summary['not_solved']} inconsistent frames left as measured (no correction found within "
                       "the limit of the measurement's standard deviations)")
    passed = summary["no_object_pose"] + summary["no_hand_pose"] + summary["no_force"]
    if passed:
        reasons.append(f"{passed} frames passed through unchanged: {summary['no_object_pose']} without an object pose, "
                       f"{summary['no_hand_pose']} without a hand pose, {summary['no_force']} without every force")
    return ("suspect" if reasons else "ok"), reasons


def _chains(hand, pose: np.ndarray, angles: np.ndarray) -> list[np.ndarray]:
    """Per finger the points (6, 3) in b: the dorsum origin, the finger's DH frames 0..4 origins."""
    out = []
    for f in range(len(hand.names)):
        frames = pose @ finger_frames(hand.bases[f], hand.lengths[f], angles[f][None])[0]
        out.append(np.vstack([pose[:3, 3], frames[:, :3, 3]]))
    return out


def _outline(points: np.ndarray) -> np.ndarray:
    """The closed 2D convex hull (k + 1, 2) of ``points`` (n, 2)."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(points)
    ring = points[hull.vertices]
    return np.vstack([ring, ring[:1]])


def frame_figure(run, k: int) -> str:
    """Base64 SVG of frame ``k``: two views of the tracked and corrected hand and the objects."""
    from .correct import pad_centres

    hand, result, scene = run.track.hand, run.correction, run.scene.grasp
    view = result.poses[k]
    origin = hand.poses[k][:3, 3]
    axes = view[:3, :3]

    def local(points):
        return (np.asarray(points) - origin) @ axes * 1e3

    before, after = _chains(hand, hand.poses[k], hand.angles[k]), _chains(hand, view, result.angles[k])
    pads = local(pad_centres(hand.bases, hand.lengths, scene.pads, view[None], result.angles[k][None])[0])
    panels = []
    for title, (i, j) in (("onto the dorsum plane (x, y of w)", (0, 1)), ("onto x, z of w", (0, 2))):
        panel = Panel(title=plain_label(f"frame {k}: {title}"), xlabel="mm", ylabel="mm", equal=True)
        for obj in scene.objects:
            if np.isfinite(obj.poses[k]).all():
                vertices = obj.vertices @ obj.poses[k][:3, :3].T + obj.poses[k][:3, 3]
                ring = _outline(local(vertices)[:, [i, j]])
                panel.line(ring[:, 0], ring[:, 1], COLOURS[1], label=plain_label(obj.name) if obj is scene.objects[0]
                           else None, width=1.2)
        for f, (a, b) in enumerate(zip(before, after)):
            a, b = local(a), local(b)
            panel.line(a[:, i], a[:, j], "#888", label="tracked" if f == 0 else None, width=1.0, dashed=True)
            panel.line(b[:, i], b[:, j], COLOURS[0], label="corrected" if f == 0 else None, width=1.6)
        touch = result.measured[k]
        if touch.any():
            panel.points(pads[touch, i], pads[touch, j], "#d62728", label="pad, force on", size=5.0)
        if (~touch).any():
            panel.points(pads[~touch, i], pads[~touch, j], "#444", label="pad, no force", size=4.0)
        panels.append(panel)
    return svg_base64(figure_svg(panels, width=1000.0, height=420.0, columns=2))


def correct_report_html(run, document: dict) -> str:
    e = html_text
    summary = document["summary"]
    status, reasons = correct_status(summary)

    def share(value):
        return "-" if value is None else f"{100 * value:.1f} %"

    facts = [f"{summary['judged']} of {summary['frames']} frames judged; consistent {share(summary['share_before'])} "
             f"before, {share(summary['share_after'])} after; {summary['corrected']} corrected; "
             f"{document['frames_per_second']:.0f} frames/s"]
    headline = {"ok": "every judged frame agrees with the forces", "suspect": "some frames were not made consistent",
                "not judged": "no frame could be judged"}[status]
    parts = [page_start("Grasp correction", status), status_banner(status, e(headline), facts, reasons),
             f"<h1>Grasp correction</h1><p class='note'>{e(document['created_utc'])} &middot; track "
             f"{e(document['track']['file'])} &middot; scene {e(document['scene']['file'])} &middot; force threshold "
             f"{document['threshold_n']:g} N</p>", "<h2>Frames</h2><table><tr><th class='l'>status</th><th>frames</th></tr>"]
    for key in ("consistent", "corrected", "not_solved", "no_object_pose", "no_hand_pose", "no_force"):
        parts.append(f"<tr><td class='l'>{e(key.replace('_', ' '))}</td><td>{summary[key]}</td></tr>")
    parts.append("</table>")
    result = run.correction
    corrected = np.flatnonzero([s == "corrected" for s in result.status])
    worst = corrected[np.argsort(-result.pad_shift[corrected].max(axis=1))][:WORST] if corrected.size else []
    parts.append("<h2>The frames corrected most</h2><p class='note'>The hand's links as tracked (grey, dashed) and "
                 "corrected (blue), the pads (red: the force says the finger touches) and the objects' outlines, "
                 "in mm in the corrected dorsum frame about the tracked dorsum origin.</p>")
    if not len(worst):
        parts.append("<p class='ok'>No frame needed a correction.</p>")
    for k in worst:
        fingers = document["frames"][k]["fingers"]
        moved = ", ".join(f"{e(name)} {v['pad_shift_mm']:.1f} mm" for name, v in fingers.items() if v["pad_shift_mm"])
        parts.append(f"<h3>Frame {k} ({document['frames'][k]['time_s']:.3f} s): pads moved {moved}</h3>"
                     f"<img alt='frame {k}' src='data:image/svg+xml;base64,{frame_figure(run, int(k))}'>")
    parts.append(f"{CHECK_IMAGES}</body></html>")
    return "".join(parts)

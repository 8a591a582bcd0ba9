"""The output folder of ``calibrate correct`` (a contract: docs/correct.md).

- ``angles.csv``: track's layout (``time``, per finger ``<finger>_theta1``, ``_std``, ... in degrees); a frame
  the correction left alone is TRACK_OUT's own row, byte for byte; a corrected frame has the corrected
  angles and the track's standard deviations.
- ``hand_pose.csv``: ``time``, ``x_mm``, ``y_mm``, ``z_mm`` (the dorsum frame's origin in the capture frame)
  and ``roll_deg``, ``pitch_deg``, ``yaw_deg`` (track.json's RPY convention), corrected where corrected.
- ``correct.json``: per frame its status and, per finger, the force, the measured and modelled contacts,
  the pad-object distance before and after, the pad's and the joints' change, the CLIK iterations;
  the counts and the consistency share before and after. ``"format": 1, "kind": "correct"``.
- ``report.html``: the status (ok, suspect) with the consistency before and after, the counts, and the frames
  corrected most drawn from two views (:mod:`.correct_report`).
"""

from __future__ import annotations

import csv
import io
import math
import time as clock
from dataclasses import dataclass, fields, replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ..errors import CalibrationError, SessionError
from ..io.files import atomic_directory, json_text, sha256_of
from ..kinematics.geometry import xyz_from_matrix
from ..paths import output_clash
from ..version import __version__
from .correct import CorrectOptions, Correction, GraspScene, ObservedHand, correct_grasp
from .observed import TrackInput, read_track_input
from .scene import Scene, read_scene

FORMAT, KIND = 1, "correct"
SCHEMA = "urn:calibrate:schema:correct:1"  #: the "schema" of correct.json (calibrate/schemas/correct.schema.json)


@dataclass(frozen=True, eq=False)
class CorrectRun:
    """A correction with its inputs and its speed."""

    track: TrackInput
    scene: Scene
    correction: Correction
    seconds: float

    @property
    def frames_per_second(self) -> float:
        return len(self.track.hand.times) / self.seconds if self.seconds > 0 else math.inf


#: the time guard: frames are corrected in chunks of CHUNK; past GUARD_SECONDS of the process's CPU time, a run
#: slower than GUARD_RATE frames per CPU second is stopped (a grasp's correction runs at 38-900 frames/s on a loaded
#: machine, docs/correct.md; the unit mix-ups of the review of issue 31 crawled at 3-7 and were then accepted). CPU
#: time, not wall time: a machine busy with other work must not stop a good run.
CHUNK, GUARD_SECONDS, GUARD_RATE = 50, 60.0, 10.0


def _chunk(hand: ObservedHand, grasp: GraspScene, part: slice) -> tuple[ObservedHand, GraspScene]:
    hand = replace(hand, times=hand.times[part], poses=hand.poses[part], pose_std=hand.pose_std[part],
                   angles=hand.angles[part], angle_std=hand.angle_std[part])
    objects = tuple(replace(o, poses=o.poses[part]) for o in grasp.objects)
    return hand, replace(grasp, objects=objects, forces=grasp.forces[part])


def _joined(parts: list[Correction]) -> Correction:
    """The corrections of consecutive chunks of frames as one (each frame is corrected on its own)."""
    first = parts[0]
    per_frame = {f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(Correction)
                 if f.name not in ("status", "colliding", "contact_distance", "options")}
    return replace(first, **per_frame, status=sum((p.status for p in parts), ()),
                   colliding=sum((p.colliding for p in parts), ()))


def correct_in_chunks(hand: ObservedHand, grasp: GraspScene, options: CorrectOptions, *, progress=None,
                      guard=None, clock=clock.process_time) -> Correction:
    """:func:`~calibrate.observe.correct.correct_grasp` over chunks of :data:`CHUNK` frames, stopped with a
    :class:`~calibrate.errors.SessionError` when, past ``guard[0]`` CPU seconds, fewer than ``guard[1]`` frames/s are
    done (None: :data:`GUARD_SECONDS`, :data:`GUARD_RATE`): no run takes minutes to end in a correction nobody can use."""
    guard = (GUARD_SECONDS, GUARD_RATE) if guard is None else guard
    n = len(hand.times)
    start, parts = clock(), []
    for first in range(0, n, CHUNK):
        part = slice(first, min(n, first + CHUNK))
        if progress is not None:
            progress(f"frame {first + 1} of {n}")
        parts.append(correct_grasp(*_chunk(hand, grasp, part), options))
        seconds, done = clock() - start, part.stop
        if done < n and seconds > guard[0] and done / seconds < guard[1]:
            raise SessionError(f"correct: {done} of {n} frames in {seconds:.0f} s of CPU ({done / seconds:.2g} frames/s; a "
                               f"grasp's correction runs at 38-900): stopped after {guard[0]:g} s below "
                               f"{guard[1]:g} frames/s, nothing written; almost no frame has a correction near the "
                               "measurement: are the scene's units right (objects' units and pose_units, pad "
                               "size_mm)?")
    return _joined(parts)


def run_correct(track_out, scene_path, options: CorrectOptions = CorrectOptions(), *, progress=None,
                guard=None) -> CorrectRun:
    """Read TRACK_OUT and SCENE, correct every frame (:func:`correct_in_chunks`)."""
    track = read_track_input(track_out)
    scene = read_scene(scene_path, track.hand.times, track.hand.names, trial_sha256=track.trial_sha256,
                       hand=track.hand.poses[:, :3, 3])
    start = clock.perf_counter()
    correction = correct_in_chunks(track.hand, scene.grasp, options, progress=progress, guard=guard)
    return CorrectRun(track=track, scene=scene, correction=correction, seconds=clock.perf_counter() - start)


def check_correct_output(track_out, scene, out) -> None:
    """Refuse an output folder that is TRACK_OUT's (its angles.csv would be replaced) or holds the scene."""
    clash = output_clash(out, [Path(scene)], [Path(track_out)])
    if clash:
        raise CalibrationError(f"{out}: {clash}; expected a folder of its own for the corrected outputs")


def _angles_csv(run: CorrectRun) -> str:
    lines = run.track.angles_lines            # checked against track.json when it was read (observed.py)
    hand, result = run.track.hand, run.correction
    changed = np.array([s == "corrected" for s in result.status])
    header = next(csv.reader([lines[0]]))
    out = [lines[0]]
    for k, line in enumerate(lines[1:]):
        if not changed[k]:
            out.append(line)
            continue
        cells = next(csv.reader([line]))
        for f, name in enumerate(hand.names):
            for j in range(4):
                cells[header.index(f"{name}_theta{j + 1}")] = f"{math.degrees(result.angles[k, f, j]):.6f}"
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="").writerow(cells)
        out.append(buffer.getvalue())
    return "\n".join(out) + "\n"


def _hand_pose_csv(run: CorrectRun) -> str:
    hand, result = run.track.hand, run.correction
    document = run.track.document
    changed = np.array([s == "corrected" for s in result.status])
    position, orientation = document["hand_position"]["values"], document["hand_orientation"]["values"]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["time", "x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg"])
    for k, t in enumerate(hand.times):
        if changed[k]:
            values = list(result.poses[k, :3, 3] * 1e3) + list(np.degrees(xyz_from_matrix(result.poses[k, :3, :3])))
        else:
            values = [np.nan if v is None else v for v in list(position[k]) + list(orientation[k])]
        writer.writerow([f"{t:.6f}"] + [f"{v:.4f}" if math.isfinite(v) else "" for v in values])
    return buffer.getvalue()


def _mm(value) -> float | None:
    return round(float(value) * 1e3, 4) if math.isfinite(value) else None


def colliding_frames(result: Correction) -> list[int]:
    """With ``collision_free``: the frames where a palm or phalanx is still inside an object."""
    if not result.options.collision_free:
        return []
    return [k for k, bodies in enumerate(result.colliding) if bodies]


def summary(result: Correction) -> dict:
    judged = int(result.judged.sum())
    extra = {"colliding_before": int(np.nansum(result.collision_before > 0)),
             "colliding_after": len(colliding_frames(result))} if result.options.collision_free else {}
    return {**extra, "frames": len(result.status), "judged": judged,
            "consistent_before": int(result.consistent_before.sum()), "consistent_after": int(result.consistent_after.sum()),
            "share_before": round(float(result.consistent_before.sum()) / judged, 4) if judged else None,
            "share_after": round(float(result.consistent_after.sum()) / judged, 4) if judged else None,
            **{status.replace(" ", "_"): result.count(status) for status in
               ("consistent", "corrected", "not solved", "no object pose", "no hand pose", "no force")}}


def correct_dict(run: CorrectRun) -> dict:
    result, hand, scene = run.correction, run.track.hand, run.scene
    names = [o.name for o in scene.grasp.objects]
    frames = []
    for k, status in enumerate(result.status):
        entry = {"frame": k, "time_s": round(float(hand.times[k]), 6), "status": status,
                 "iterations": int(result.iterations[k]), "sigma": round(float(result.sigmas[k]), 4)}
        if result.options.collision_free and math.isfinite(result.collision_before[k]):
            entry["collision_before_mm"] = _mm(result.collision_before[k])
            entry["collision_after_mm"] = _mm(result.collision_after[k])
            entry["colliding"] = list(result.colliding[k])
        if result.judged[k]:
            entry["hand_shift_mm"] = _mm(result.pose_shift[k, 0])
            entry["hand_turn_deg"] = round(math.degrees(result.pose_shift[k, 1]), 5)
            entry["fingers"] = {name: {
                "force_n": round(float(scene.grasp.forces[k, f]), 4), "measured_contact": bool(result.measured[k, f]),
                "modelled_before": bool(result.modelled_before[k, f]), "modelled_after": bool(result.modelled_after[k, f]),
                "distance_before_mm": _mm(result.distance_before[k, f]),
                "distance_after_mm": _mm(result.distance_after[k, f]),
                "object": names[result.nearest[k, f]] if result.nearest[k, f] >= 0 else None,
                "pad_shift_mm": _mm(result.pad_shift[k, f]),
                "joint_change_deg": round(math.degrees(result.joint_shift[k, f]), 5)} for f, name in enumerate(hand.names)}
        frames.append(entry)
    options = result.options
    return {
        "format": FORMAT, "schema": SCHEMA, "kind": KIND, "software": {"name": "calibrate", "version": __version__},
        "created_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "track": {"file": str(run.track.path), "sha256": sha256_of(run.track.path)},
        "scene": {"file": str(scene.path), "sha256": scene.sha256, "objects": names,
                  "pose_gaps": scene.pose_gaps, "force_gaps": scene.force_gaps},
        "threshold_n": scene.grasp.threshold,
        "pads": {name: {"size_mm": [round(v * 1e3, 4) for v in p.size], "centre_mm": [round(v * 1e3, 4) for v in p.centre]}
                 for name, p in zip(hand.names, scene.grasp.pads)},
        "options": {"contact_distance_mm": [round(v * 1e3, 4) for v in result.contact_distance],
                    "release_distance_mm": None if options.release_distance is None else options.release_distance * 1e3,
                    "orient": options.orient, "max_sigma": options.max_sigma, "collision_free": options.collision_free},
        "summary": summary(result), "frames_per_second": round(run.frames_per_second, 2),
        "frames": frames,
    }


def write_correct_outputs(run: CorrectRun, out) -> Path:
    """Write ``angles.csv``, ``hand_pose.csv``, ``correct.json`` and ``report.html`` into ``out`` atomically."""
    out = Path(out)
    from .correct_report import correct_report_html

    document = correct_dict(run)
    texts = {"angles.csv": _angles_csv(run), "hand_pose.csv": _hand_pose_csv(run),
             "correct.json": json_text(document, "correct.json"), "report.html": correct_report_html(run, document)}
    with atomic_directory(out) as staging:
        for name, text in texts.items():
            (staging / name).write_text(text, encoding="utf-8")
    return out


def summary_lines(run: CorrectRun) -> list[str]:
    s = summary(run.correction)
    lines = []
    gaps = s["no_object_pose"] + s["no_hand_pose"] + s["no_force"]
    if gaps:
        lines.append(f"{gaps} of {s['frames']} frames passed through unchanged: {s['no_object_pose']} without an "
                     f"object pose, {s['no_hand_pose']} without a hand pose, {s['no_force']} without every force")
    if s["not_solved"]:
        lines.append(f"{s['not_solved']} inconsistent frames left as measured (no correction within "
                     f"{run.correction.options.max_sigma:g} sigma of the measurement)")
    stuck = colliding_frames(run.correction)
    if run.correction.options.collision_free:
        shown = ", ".join(map(str, stuck[:12])) + (", ..." if len(stuck) > 12 else "")
        lines.append(f"collision-free: a palm or phalanx inside an object in {s['colliding_before']} frames before, "
                     f"{len(stuck)} after" + (f" (frames {shown}; correct.json lists them)" if stuck else ""))
    share = (lambda v: "n/a" if v is None else f"{100 * v:.1f} %")
    from .correct_report import correct_status

    lines.append(f"corrected {s['corrected']} of {s['judged']} judged frames; consistent {share(s['share_before'])} "
                 f"before, {share(s['share_after'])} after ({run.frames_per_second:.0f} frames/s); status "
                 f"{correct_status(s)[0]}")
    return lines

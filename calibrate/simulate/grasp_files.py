"""A simulated grasp on disk: the trial, its scene (``scene.toml``, the mesh, the object poses and the forces
as measured), a ``calibrate track`` folder of the hand as measured (``tracked/``), and the truth."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from ..io.c3d import write_c3d
from ..io.files import atomic_directory, sha256_of
from ..observe.contact import PAD_CENTRE, PAD_SIZE
from ..observe.track import FingerTrack, Track
from ..observe.track_outputs import angles_csv_text, track_dict, track_report_html
from .grasp import SimulatedGrasp
from .trial import trial_truth_dict, truth_angles_csv, true_track_model

SCENE = """# scene.toml of a simulated grasp (calibrate simulate trial --object {name})
format = 1
trial = "trial.c3d"

[objects.{name}]
mesh = "{name}.stl"
units = "m"
poses = "object_poses.csv"    # as measured (with the object pose error)
pose_units = "mm"

[forces]
table = "forces.csv"          # per finger, N
unit = "N"
threshold_n = 0.5

[pad]
size_mm = [{size}]
centre_mm = [{centre}]
"""


def _quaternions(rotations: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of rotation matrices (F, 3, 3), w >= 0."""
    out = np.empty((len(rotations), 4))
    for k, r in enumerate(rotations):
        w = math.sqrt(max(0.0, 1 + np.trace(r))) / 2
        x = math.copysign(math.sqrt(max(0.0, 1 + r[0, 0] - r[1, 1] - r[2, 2])) / 2, r[2, 1] - r[1, 2])
        y = math.copysign(math.sqrt(max(0.0, 1 - r[0, 0] + r[1, 1] - r[2, 2])) / 2, r[0, 2] - r[2, 0])
        z = math.copysign(math.sqrt(max(0.0, 1 - r[0, 0] - r[1, 1] + r[2, 2])) / 2, r[1, 0] - r[0, 1])
        out[k] = (w, x, y, z)
    return out


def _table(header, times, columns) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for t, row in zip(times, columns):
        writer.writerow([f"{t:.6f}"] + [f"{v:.6f}" for v in row])
    return buffer.getvalue()


def measured_track(grasp: SimulatedGrasp, trial_file: str, trial_sha256: str) -> Track:
    """The hand as measured, as a :class:`~calibrate.observe.track.Track` (the truth's model, the seed's errors)."""
    trial, options = grasp.trial, grasp.options
    n = len(trial.capture.times)
    position, rotation = options.pose_error
    fingers = []
    for f, finger in enumerate(trial.truth.hand.fingers):
        fingers.append(FingerTrack(name=finger.name, labels=trial.truth.marker_labels[finger.name],
                                   angles=grasp.measured_angles[:, f], std=np.full((n, 4), options.angle_noise),
                                   rates=np.zeros((n, 4)), occluded=np.zeros((n, 3), dtype=bool),
                                   sensors_used=np.zeros((n, 3), dtype=bool), nis_markers=math.nan,
                                   nis_sensors=math.nan, dof_markers=0, dof_sensors=0, start=0))
    return Track(method="default", smooth=False, times=trial.capture.times, fingers=tuple(fingers),
                 dorsum_poses=grasp.measured_poses, dorsum_std=np.tile([rotation] * 3 + [position] * 3, (n, 1)),
                 dorsum_seen=np.full(n, 3), marker_noise=trial.truth.noise, trial=trial_file, trial_sha256=trial_sha256,
                 model_source="truth", model_sha256="", model=true_track_model(trial.truth),
                 warnings=("simulated: the true hand with the seed's measurement errors (calibrate simulate trial "
                           "--object), not the output of a tracker",))


def grasp_truth_dict(grasp: SimulatedGrasp) -> dict:
    hand = grasp.trial.truth.hand
    poses = grasp.object_poses
    return {"format": 1, "object": grasp.options.object, "placed": list(grasp.placed),
            "options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(grasp.options).items()},
            "object_poses": {"values": np.round(np.concatenate([poses[:, :3, :3].reshape(-1, 9), poses[:, :3, 3] * 1e3],
                                                               axis=1), 6).tolist(),
                             "note": "per frame R (row-major, 9) then the origin in mm"},
            "distances_mm": {f.name: np.round(grasp.distances[:, i] * 1e3, 4).tolist() for i, f in enumerate(hand.fingers)},
            "note": "true signed pad-object distances; negative: the pad sinks into the object (in contact)"}


def write_grasp(grasp: SimulatedGrasp, directory) -> Path:
    """Write the trial (``trial.c3d``, ``truth.json``, ``truth_angles.csv``) and its scene and measured track."""
    directory = Path(directory)
    name = grasp.options.object
    hand = grasp.trial.truth.hand
    times = grasp.trial.capture.times
    with atomic_directory(directory) as staging:
        write_c3d(grasp.trial.capture, staging / "trial.c3d")
        (staging / "truth.json").write_text(json.dumps(trial_truth_dict(grasp.trial), indent=1) + "\n", encoding="utf-8")
        (staging / "truth_angles.csv").write_text(truth_angles_csv(grasp.trial), encoding="utf-8")
        (staging / "truth_grasp.json").write_text(json.dumps(grasp_truth_dict(grasp)) + "\n", encoding="utf-8")
        import trimesh

        trimesh.Trimesh(vertices=grasp.vertices, faces=grasp.faces).export(staging / f"{name}.stl")
        poses = grasp.measured_object_poses
        (staging / "object_poses.csv").write_text(_table(
            ["time", "x", "y", "z", "qw", "qx", "qy", "qz"], times,
            np.concatenate([poses[:, :3, 3] * 1e3, _quaternions(poses[:, :3, :3])], axis=1)), encoding="utf-8")
        (staging / "forces.csv").write_text(_table(["time"] + [f.name for f in hand.fingers], times, grasp.forces),
                                            encoding="utf-8")
        (staging / "scene.toml").write_text(SCENE.format(name=name, size=", ".join(f"{v * 1e3:g}" for v in PAD_SIZE),
                                                         centre=", ".join(f"{v * 1e3:g}" for v in PAD_CENTRE)),
                                            encoding="utf-8")
        track = measured_track(grasp, str(directory / "trial.c3d"), sha256_of(staging / "trial.c3d"))
        document = json.loads(json.dumps(track_dict(track)))
        (staging / "tracked").mkdir()
        (staging / "tracked" / "angles.csv").write_text(angles_csv_text(track), encoding="utf-8")
        (staging / "tracked" / "track.json").write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")
        (staging / "tracked" / "report.html").write_text(track_report_html(document), encoding="utf-8")
    return directory / "trial.c3d"

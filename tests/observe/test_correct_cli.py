"""calibrate correct end to end: a simulated grasp on disk, its scene.toml contract and the inputs it refuses."""

from __future__ import annotations

import csv
import json
import shutil

import jsonschema
import numpy as np
import pytest
from click.testing import CliRunner

from calibrate.io.c3d import write_c3d
from calibrate.io.capture import AnalogChannel, Capture
from calibrate.io.schemas import json_schema
from calibrate.kinematics.geometry import rotation_about, transform
from calibrate.observe.scene import read_scene
from cli import main


def _run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("correct")
    assert _run("simulate", "hand", "-o", root / "hand", "--frames", 200, "--cycles", 1, "--seed", 1, "--quiet").exit_code == 0
    result = _run("simulate", "trial", root / "hand", "-o", root / "trial", "--duration", 2, "--object", "bottle",
                  "--seed", 3)
    assert result.exit_code == 0, result.output
    assert "bottle.stl, scene.toml, tracked/" in result.output
    result = _run("correct", root / "trial" / "tracked", root / "trial" / "scene.toml", "-o", root / "out")
    assert result.exit_code == 0, result.output
    return root, result.output


def _copy(folders, tmp_path):
    root, _ = folders
    shutil.copytree(root / "trial", tmp_path / "trial")
    return tmp_path / "trial"


def test_correct_writes_its_contract_and_leaves_consistent_frames_byte_for_byte(folders):
    root, output = folders
    last = output.splitlines()[-1]
    assert last.startswith("corrected") and "frames/s" in last and last.endswith(("status ok", "status suspect"))
    document = json.loads((root / "out" / "correct.json").read_text())
    assert document["format"] == 1 and document["kind"] == "correct" and len(document["frames"]) == 120
    errors = list(jsonschema.Draft202012Validator(json_schema(document["schema"])).iter_errors(document))
    assert not errors, errors[:3]
    summary = document["summary"]
    assert summary["judged"] == 120 and summary["corrected"] > 5
    assert summary["share_after"] > summary["share_before"] + 0.1
    tracked = (root / "trial" / "tracked" / "angles.csv").read_text().splitlines()
    corrected = (root / "out" / "angles.csv").read_text().splitlines()
    assert len(tracked) == len(corrected) == 121 and tracked[0] == corrected[0]
    for k, frame in enumerate(document["frames"]):
        assert (tracked[k + 1] == corrected[k + 1]) == (frame["status"] != "corrected"), k
    frame = next(f for f in document["frames"] if f["status"] == "corrected")
    finger = next(v for v in frame["fingers"].values() if v["measured_contact"] != v["modelled_before"])
    assert finger["measured_contact"] == finger["modelled_after"] and frame["iterations"] > 0
    html = (root / "out" / "report.html").read_text()
    assert html.index("id='status'") < html.index("<h1>") and "consistent" in html[:html.index("<h1>")]
    assert html.count("data:image/svg+xml;base64,") == 3 and "The frames corrected most" in html
    rows = list(csv.reader((root / "out" / "hand_pose.csv").open()))
    assert rows[0] == ["time", "x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg"] and len(rows) == 121


def test_a_pose_table_with_gaps_passes_those_frames_through_and_counts_them(folders, tmp_path):
    trial = _copy(folders, tmp_path)
    lines = (trial / "object_poses.csv").read_text().splitlines()
    lines = lines[:11] + [lines[k].split(",")[0] + ",,,,,,," for k in range(11, 21)] + lines[21:]
    (trial / "object_poses.csv").write_text("\n".join(lines) + "\n")
    result = _run("correct", trial / "tracked", trial / "scene.toml", "-o", tmp_path / "out")
    assert result.exit_code == 0, result.output
    assert "10 of 120 frames passed through unchanged: 10 without an object pose" in result.output
    document = json.loads((tmp_path / "out" / "correct.json").read_text())
    assert [f["status"] for f in document["frames"][10:20]] == ["no object pose"] * 10
    assert document["summary"]["no_object_pose"] == 10 and document["scene"]["pose_gaps"] == {"bottle": 10}
    tracked = (trial / "tracked" / "angles.csv").read_text().splitlines()
    assert (tmp_path / "out" / "angles.csv").read_text().splitlines()[11:21] == tracked[11:21]


@pytest.mark.parametrize("damage, expected", [
    ("open", "bottle.stl is not a closed surface"),
    ("garbage", "bottle.stl is not a readable mesh"),
    ("force", "forces.csv: no column 'ring'"),
    ("person", "is not the trial TRACK_OUT tracked"),
])
def test_bad_scene_inputs_are_refused_naming_the_file(folders, tmp_path, damage, expected):
    import trimesh

    trial = _copy(folders, tmp_path)
    if damage == "open":
        mesh = trimesh.load(trial / "bottle.stl")
        trimesh.Trimesh(mesh.vertices, mesh.faces[:-3]).export(trial / "bottle.stl")
    elif damage == "garbage":
        (trial / "bottle.stl").write_bytes(b"solid nonsense\n facet normal x y\n")
    elif damage == "force":
        rows = list(csv.reader((trial / "forces.csv").open()))
        keep = [i for i, name in enumerate(rows[0]) if name != "ring"]
        (trial / "forces.csv").write_text("\n".join(",".join(r[i] for i in keep) for r in rows) + "\n")
    else:                                         # another trial (another person's) declared in the scene
        root, _ = folders
        other = tmp_path / "other"
        assert _run("simulate", "trial", root / "hand", "-o", other, "--duration", 1, "--seed", 9).exit_code == 0
        text = (trial / "scene.toml").read_text().replace('trial = "trial.c3d"', f'trial = "{other / "trial.c3d"}"')
        (trial / "scene.toml").write_text(text)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "keep.txt").write_text("earlier")
    result = _run("correct", trial / "tracked", trial / "scene.toml", "-o", tmp_path / "out")
    assert result.exit_code == 1, result.output
    assert expected in result.output and "Traceback" not in result.output
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["keep.txt"]


def test_a_rigid_body_of_markers_and_force_channels_in_volts_from_the_trial_c3d(tmp_path):
    """Object poses from 3 declared markers of a C3D (exact), forces from analog channels scaled from volts."""
    import trimesh

    trimesh.creation.box(extents=(0.05, 0.05, 0.05)).export(tmp_path / "box.stl")
    trimesh.creation.box(extents=(50.0, 50.0, 50.0)).export(tmp_path / "box_mm.stl")      # the same box in mm
    shape = np.array([[0.0, 20.0, 0.0], [30.0, 0.0, 0.0], [0.0, 0.0, 40.0]])          # mm, object frame
    times = np.arange(6) / 60
    poses = [transform(rotation_about([1.0, 2.0, 3.0], 0.1 * k), [0.1 * k, 0.5, 1.0]) for k in range(6)]
    points = np.stack([[p[:3, :3] @ (s * 1e-3) + p[:3, 3] for s in shape] for p in poses])
    points[4, 1] = np.nan                                                              # a hidden marker: no pose
    analogs = tuple(AnalogChannel(name=f"F{i}", unit="V", rate=60.0, samples=np.full(6, 0.1 * i)) for i in range(2))
    write_c3d(Capture(labels=("B1", "B2", "B3"), positions=points, rate=60.0, analogs=analogs), tmp_path / "t.c3d")
    (tmp_path / "scene.toml").write_text("""trial = "t.c3d"
[objects.box]
mesh = "box.stl"
units = "m"
markers = { B1 = [0, 20, 0], B2 = [30, 0, 0], B3 = [0, 0, 40] }
[forces]
channels = { thumb = "F0", index = "F1" }
unit = "V"
scale_n_per_v = 20.0
""")
    (tmp_path / "scene_mm.toml").write_text((tmp_path / "scene.toml").read_text().replace('units = "m"', 'units = "mm"')
                                            .replace('"box.stl"', '"box_mm.stl"'))
    scene = read_scene(tmp_path / "scene_mm.toml", times, ("thumb", "index"))
    got = scene.grasp.objects[0].poses
    assert np.abs(got[[0, 1, 2, 3, 5]] - np.stack(poses)[[0, 1, 2, 3, 5]]).max() < 5e-6   # the C3D's float32
    assert np.isnan(got[4]).all() and scene.pose_gaps == {"box": 1}
    assert np.allclose(scene.grasp.forces, [[0.0, 2.0]] * 6, atol=1e-5) and scene.grasp.threshold == 0.5
    (tmp_path / "scene_missing.toml").write_text((tmp_path / "scene.toml").read_text().replace('"F1"', '"F9"'))
    with pytest.raises(ValueError, match=r"t.c3d: no analog channel 'F9' \(finger index's force"):
        read_scene(tmp_path / "scene_missing.toml", times, ("thumb", "index"))


def test_collision_free_reports_every_frame_where_a_body_stays_inside(folders, tmp_path):
    root, _ = folders
    result = _run("correct", root / "trial" / "tracked", root / "trial" / "scene.toml", "-o", tmp_path / "out",
                  "--collision-free")
    assert result.exit_code == 0, result.output
    document = json.loads((tmp_path / "out" / "correct.json").read_text())
    assert not list(jsonschema.Draft202012Validator(json_schema(document["schema"])).iter_errors(document))
    stuck = [f["frame"] for f in document["frames"] if f.get("colliding")]
    summary = document["summary"]
    assert summary["colliding_after"] == len(stuck) and summary["colliding_before"] >= len(stuck) > 0
    assert f"{summary['colliding_before']} frames before, {len(stuck)} after" in result.output
    assert all(f["collision_after_mm"] > 0 for f in document["frames"] if f.get("colliding"))

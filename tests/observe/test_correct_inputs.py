"""calibrate correct refuses inputs no grasp session writes (the review of issue 31, its causes 2, 5, 6 and 11).

Each damage is one a reviewer found accepted (exit 0, "suspect", or a NaN copied into angles.csv), a traceback,
or a minutes-long crawl on main. Now: exit 1 with one line naming the file and the key or the line and column,
what was expected and what was found, and the good output folder that was there byte-identical. The gaps
docs/correct.md declares (a pose row whose cells are all empty, a row missing inside the table, one finger's
force cell empty) still pass through and are counted, and no output file holds a NaN.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from calibrate.observe.scene import read_scene
from cli import main

REPO_HAND = "samples/hand"


def _run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def grasp(tmp_path_factory):
    from conftest import REPO

    root = tmp_path_factory.mktemp("grasp")
    result = _run("simulate", "trial", REPO / REPO_HAND, "-o", root / "g", "--duration", 2, "--object", "cup", "--quiet")
    assert result.exit_code == 0, result.output
    result = _run("correct", root / "g" / "tracked", root / "g" / "scene.toml", "-o", root / "good", "--quiet")
    assert result.exit_code == 0, result.output
    return root


def _digest(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def _cell(text, line, column, value):
    lines = text.split("\n")
    cells = lines[line].split(",")
    cells[column] = value
    lines[line] = ",".join(cells)
    return "\n".join(lines)


def _short(text, line):
    lines = text.split("\n")
    lines[line] = lines[line].rsplit(",", 1)[0]
    return "\n".join(lines)


def _rows(text, transform):
    lines = text.split("\n")
    return "\n".join([lines[0]] + [transform(line) if line else line for line in lines[1:]])


def _scaled(columns, factor, shift=0.0):
    return lambda line: ",".join(repr(float(c) * factor + shift) if i in columns else c
                                 for i, c in enumerate(line.split(",")))


def _json(edit):
    def apply(text):
        document = json.loads(text)
        edit(document)
        return json.dumps(document)
    return apply


def _mesh_in_mm(folder):
    import trimesh

    mesh = trimesh.load(folder / "cup.stl")
    mesh.apply_scale(1000.0)                  # the same cup in mm, still declared units = "m": 95 m across
    mesh.export(folder / "cup.stl")


#: file of the trial folder, its edit, what the one line must say (regular expressions)
DAMAGES = {
    # cause 2
    "angles column renamed": ("tracked/angles.csv", lambda t: t.replace("index_theta2,", "index_thetaX,", 1),
                              [r"angles\.csv: line 1 \(the header\): no column 'index_theta2'"]),
    # cause 6: correct's tables
    "pose cell nan": ("object_poses.csv", lambda t: _cell(t, 5, 1, "nan"),
                      [r"object_poses\.csv: line 6, column 'x'", r"found 'nan'", r"all seven pose cells"]),
    "pose cell inf": ("object_poses.csv", lambda t: _cell(t, 5, 2, "inf"), [r"line 6, column 'y'.*found 'inf'"]),
    "pose cell 1e308": ("object_poses.csv", lambda t: _cell(t, 5, 3, "1e308"),
                        [r"line 6, column 'z': expected a number of magnitude at most 100000 \(100 m in pose_units "
                         r"'mm'.*found '1e308'"]),
    "pose cell 5000 digits": ("object_poses.csv", lambda t: _cell(t, 5, 1, "9" * 5000), [r"line 6, column 'x'.*\.\.\."]),
    "quaternion zero": ("object_poses.csv", lambda t: _rows(t, lambda line: ",".join(line.split(",")[:4] + ["0"] * 4)),
                        [r"line 2: the quaternion \(qw, qx, qy, qz\) has norm 0; expected a unit quaternion \(norm 1 "
                         r"within 0\.01\)"]),
    "quaternions x2": ("object_poses.csv", lambda t: _rows(t, _scaled(range(4, 8), 2.0)), [r"line 2: .* has norm 2;"]),
    "pose row short": ("object_poses.csv", lambda t: _short(t, 5), [r"line 6: 7 cells; the header has 8"]),
    "pose row partial": ("object_poses.csv", lambda t: _cell(t, 5, 7, ""),
                         [r"line 6: no qz but the rest of the pose; expected all seven pose cells, or none"]),
    "pose time backwards": ("object_poses.csv", lambda t: _cell(t, 6, 0, "0.0"),
                            [r"line 7, column 'time': 0 s after 0\.0666\d* s; expected times increasing"]),
    "pose 10 of 120 rows": ("object_poses.csv", lambda t: "".join(t.splitlines(True)[:11]),
                            [r"object_poses\.csv: its rows span 0\.000-0\.150 s, the track's frames 0\.000-1\.983 s"]),
    "pose file truncated": ("object_poses.csv", lambda t: t[:len(t) // 2], [r"object_poses\.csv: (line \d+|its rows)"]),
    "force cell nan": ("forces.csv", lambda t: _cell(t, 5, 1, "nan"),
                       [r"forces\.csv: line 6, column 'thumb'.*found 'nan'", r"an empty cell \(a frame without"]),
    "force cell inf": ("forces.csv", lambda t: _cell(t, 5, 2, "inf"), [r"line 6, column 'index'.*found 'inf'"]),
    "force cell 1e308": ("forces.csv", lambda t: _cell(t, 5, 3, "1e308"),
                         [r"line 6, column 'medium': expected a number of magnitude at most 1000 \(1000 N"]),
    "force 10 of 120 rows": ("forces.csv", lambda t: "".join(t.splitlines(True)[:11]), [r"forces\.csv: its rows span"]),
    "tracked angle nan": ("tracked/angles.csv", lambda t: _cell(t, 5, 1, "nan"),
                          [r"angles\.csv: line 6, column 'thumb_theta1': expected a finite number or an empty cell"]),
    "tracked angle 1e308": ("tracked/angles.csv", lambda t: _cell(t, 5, 3, "1e308"),
                            [r"line 6, column 'thumb_theta2': '1e308' where track\.json holds -?\d+\.\d{6}; expected "
                             r"TRACK_OUT's two files to agree"]),
    "tracked 10 of 120 rows": ("tracked/angles.csv", lambda t: "".join(t.splitlines(True)[:11]),
                               [r"expected a header and 120 rows \(track\.json's frames\), found 10 rows"]),
    "track.json schema unknown": ("tracked/track.json", _json(lambda d: d.update(schema="urn:x")),
                                  [r"track\.json: schema: expected 'urn:calibrate:schema:track:1'.*found 'urn:x'"]),
    "track.json calibration missing": ("tracked/track.json", _json(lambda d: d.pop("calibration")),
                                       [r"track\.json: calibration: expected .*found nothing"]),
    "track.json angle 1e308": ("tracked/track.json", _json(lambda d: d["index"]["angles"]["values"][3].__setitem__(1, 1e308)),
                               [r"'index\.angles\.values': expected values of magnitude at most 360"]),
    # cause 5: unit mix-ups (each crawled at 3-7 frames/s, then was accepted)
    "mesh units mm for a mesh in m": ("scene.toml", lambda t: t.replace('units = "m"', 'units = "mm"', 1),
                                      [r"scene\.toml: objects\.cup\.units: cup\.stl is 0\.09\d* mm across.*expected an "
                                       r"object 2 mm to 5 m across"]),
    "mesh in mm declared m": ("cup.stl", None, [r"objects\.cup\.units: cup\.stl is 9\d{4}(\.\d*)? mm across"]),
    "pose_units m for poses in mm": ("scene.toml", lambda t: t.replace('pose_units = "mm"', 'pose_units = "m"'),
                                     [r"object_poses\.csv: line 2, column '[xyz]'.*100 m in pose_units 'm'"]),
    "poses in m declared mm": ("object_poses.csv", lambda t: _rows(t, _scaled(range(1, 4), 1e-3)),
                               [r"scene\.toml: forces: a finger touches in \d+ frames but no object is within 0\.3 m of "
                                r"the hand"]),
    "object 3 m away": ("object_poses.csv", lambda t: _rows(t, _scaled([1], 1.0, 3000.0)),
                        [r"scene\.toml: objects\.cup: never within 2 m of the hand"]),
    "pad size in metres": ("scene.toml", lambda t: t.replace("size_mm = [14, 2, 12]", "size_mm = [0.014, 0.002, 0.012]"),
                           [r"scene\.toml: pad\.size_mm: expected 3 sizes in \[1, 100\] mm.*found \[0\.014, 0\.002, "
                            r"0\.012\]"]),
    "scene format true": ("scene.toml", lambda t: t.replace("format = 1", "format = true", 1),
                          [r"scene\.toml: format: expected 1, found True"]),
    "pad 150 mm": ("scene.toml", lambda t: t.replace("size_mm = [14, 2, 12]", "size_mm = [150, 2, 12]"),
                   [r"pad\.size_mm: expected 3 sizes in \[1, 100\] mm"]),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_input_is_refused_in_one_line_and_the_good_output_stays(grasp, tmp_path, damage):
    file, edit, expected = DAMAGES[damage]
    trial = tmp_path / "g"
    shutil.copytree(grasp / "g", trial)
    out = tmp_path / "out"
    shutil.copytree(grasp / "good", out)
    before = _digest(out)
    if edit is None:
        _mesh_in_mm(trial)
    else:
        (trial / file).write_text(edit((trial / file).read_text()))
    result = _run("correct", trial / "tracked", trial / "scene.toml", "-o", out)
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output and result.exception is None or isinstance(result.exception, SystemExit)
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: "), result.output
    for pattern in expected:
        assert re.search(pattern, lines[0]), lines[0]
    assert _digest(out) == before


def _accepted(grasp, tmp_path, file, edit):
    trial = tmp_path / "g"
    shutil.copytree(grasp / "g", trial)
    (trial / file).write_text(edit((trial / file).read_text()))
    result = _run("correct", trial / "tracked", trial / "scene.toml", "-o", tmp_path / "out")
    assert result.exit_code == 0, result.output
    for path in (tmp_path / "out").iterdir():
        assert not re.search(r"(?<![A-Za-z_])(NaN|nan|-?Infinity|-?inf)(?![A-Za-z_])", path.read_text()), path.name
    return result, json.loads((tmp_path / "out" / "correct.json").read_text())


def test_the_declared_gaps_pass_through_and_are_counted(grasp, tmp_path):
    """Rows 12-21 of the pose table missing inside its span: 10 frames without an object pose, as docs/correct.md
    declares (a frame without a row); one finger's force cell empty on 3 rows: 3 frames without every force."""
    def poses(text):
        lines = text.split("\n")
        return "\n".join(lines[:11] + lines[21:])

    result, document = _accepted(grasp, tmp_path, "object_poses.csv", poses)
    assert "10 of 120 frames passed through unchanged: 10 without an object pose" in result.output
    assert [f["status"] for f in document["frames"][10:20]] == ["no object pose"] * 10

    def forces(text):
        for line in (30, 31, 32):
            text = _cell(text, line, 2, "")
        return text

    shutil.rmtree(tmp_path / "g")
    shutil.rmtree(tmp_path / "out")
    result, document = _accepted(grasp, tmp_path, "forces.csv", forces)
    assert document["summary"]["no_force"] == 3 and document["scene"]["force_gaps"] == 3
    assert [f["status"] for f in document["frames"][29:32]] == ["no force"] * 3


def test_a_quaternion_within_the_tolerance_is_normalised_exactly(tmp_path):
    """A pose row whose quaternion is 0.5 % off unit (within 0.01) is the rotation of the unit quaternion, to
    1e-12, built here by scipy; 2 % off is refused naming the line."""
    import trimesh
    from scipy.spatial.transform import Rotation

    trimesh.creation.box(extents=(0.05, 0.05, 0.05)).export(tmp_path / "box.stl")
    q = np.array([0.3, -0.5, 0.2, 0.7])
    q /= np.linalg.norm(q)
    times = np.arange(4) / 60

    def table(factor):
        cells = ",".join(repr(float(v) * factor) for v in q)
        return "time,x,y,z,qw,qx,qy,qz\n" + "".join(f"{t:.6f},10,20,30,{cells}\n" for t in times)

    (tmp_path / "poses.csv").write_text(table(1.005))
    (tmp_path / "forces.csv").write_text("time,thumb\n" + "".join(f"{t:.6f},0\n" for t in times))
    (tmp_path / "scene.toml").write_text('[objects.box]\nmesh = "box.stl"\nunits = "m"\nposes = "poses.csv"\n'
                                         'pose_units = "mm"\n[forces]\ntable = "forces.csv"\n')
    scene = read_scene(tmp_path / "scene.toml", times, ("thumb",))
    truth = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    poses = scene.grasp.objects[0].poses
    assert np.abs(poses[:, :3, :3] - truth).max() < 1e-12
    assert np.abs(poses[:, :3, 3] - [0.01, 0.02, 0.03]).max() < 1e-15
    (tmp_path / "poses.csv").write_text(table(1.02))
    with pytest.raises(ValueError, match=r"poses\.csv: line 2: the quaternion .* has norm 1\.0\d+; expected a unit"):
        read_scene(tmp_path / "scene.toml", times, ("thumb",))


def test_simulate_hand_refuses_phalanges_outside_the_verdicts_possible_range(tmp_path):
    """a_mm written in metres (0.045 mm phalanges) was simulated into a session every calibration fails."""
    from conftest import REPO

    text = (REPO / "robots" / "hand_default.toml").read_text()
    (tmp_path / "hand.toml").write_text(text.replace("a_mm = [45.02, 25.53, 20.47]", "a_mm = [0.045, 0.0255, 0.0205]"))
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("earlier")
    result = _run("simulate", "hand", "--hand", tmp_path / "hand.toml", "-o", out, "--frames", 100, "--quiet")
    assert result.exit_code == 1, result.output
    line = result.output.strip()
    assert "\n" not in line and "Traceback" not in line
    assert re.search(r"hand\.toml: fingers\.index\.a_mm: expected phalanx lengths in \(5, 150\) mm .*found "
                     r"\[0\.045, 0\.0255, 0\.0205\]", line), line
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
    (tmp_path / "hand.toml").write_text(text)
    assert _run("simulate", "hand", "--hand", tmp_path / "hand.toml", "-o", tmp_path / "ok", "--frames", 100,
                "--quiet").exit_code == 0


def test_the_chunks_make_the_whole_correction_exactly(grasp, monkeypatch):
    """Frames are corrected in chunks (for the time guard); each frame is corrected on its own, so chunks of 7
    frames give the one call's correction exactly, NaN for NaN."""
    from calibrate.observe import correct_outputs
    from calibrate.observe.correct import CorrectOptions, Correction, correct_grasp
    from calibrate.observe.observed import read_track_input

    track = read_track_input(grasp / "g" / "tracked")
    scene = read_scene(grasp / "g" / "scene.toml", track.hand.times, track.hand.names)
    whole = correct_grasp(track.hand, scene.grasp, CorrectOptions())
    monkeypatch.setattr(correct_outputs, "CHUNK", 7)
    chunked = correct_outputs.correct_in_chunks(track.hand, scene.grasp, CorrectOptions(), guard=(np.inf, 0.0))
    from dataclasses import fields

    for field in fields(Correction):
        a, b = getattr(whole, field.name), getattr(chunked, field.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), field.name
        else:
            assert a == b, field.name
    assert whole.count("corrected") > 5


def test_a_correction_that_crawls_is_stopped_with_its_own_message(grasp, tmp_path, monkeypatch):
    """The guard, made to fire (any rate is below 1e12 frames/s after 0 s): exit 1, one line saying how far it got
    and why it stopped, the good output untouched."""
    from calibrate.observe import correct_outputs

    monkeypatch.setattr(correct_outputs, "CHUNK", 10)
    monkeypatch.setattr(correct_outputs, "GUARD_SECONDS", 0.0)
    monkeypatch.setattr(correct_outputs, "GUARD_RATE", 1e12)
    out = tmp_path / "out"
    shutil.copytree(grasp / "good", out)
    before = _digest(out)
    result = _run("correct", grasp / "g" / "tracked", grasp / "g" / "scene.toml", "-o", out, "--quiet")
    assert result.exit_code == 1, result.output
    line = result.output.strip()
    assert "\n" not in line and re.search(r"^Error: correct: 10 of 120 frames in \d+ s of CPU \(.* frames/s; a grasp's "
                                          r"correction runs at 38-900\): stopped after 0 s below 1e\+12 frames/s, "
                                          r"nothing written", line), line
    assert _digest(out) == before

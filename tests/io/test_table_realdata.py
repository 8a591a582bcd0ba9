"""Each file of ../shared/realdata read by a declaration alone: the declaration blocks of docs/sessions.md.

The session files are taken from docs/sessions.md (so the documentation shows what works); the data files
are linked into a temporary session folder, never copied into the repository (the links point
outside the folder, hence ``allow_outside=True``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import readme_block

from calibrate.io.reader import read_capture
from calibrate.io.session import load_arm_session

SAWYER_ROWS = {1: 1828, 2: 2162, 3: 1403, 4: 1678, 5: 976, 6: 1005, 7: 805}  # wc -l of each file
SAWYER_HOME = [90.0, -90.0, 0.0, -90.0, 0.0, 90.0, 0.0]
#: the documented ranges per joint (deg): where the data put home inside each sweep (docs/sessions.md, tests/arm/test_realsweeps.py)
SAWYER_RANGES = {1: (-35, 105), 2: (-105, 35), 3: (-70, 70), 4: (-110, 30), 5: (-70, 70), 6: (-35, 105), 7: (-52.5, 70)}
TIAGO_ROWS = {"qualisys_2021-11-30_static_postures.csv": 37, "qualisys_2021-11-26_static_postures.csv": 62}




def _session(tmp_path, block: str, files, extra: str = ""):
    for path in files:
        (tmp_path / path.name).symlink_to(path)
    (tmp_path / "session.toml").write_text(block + extra)
    return load_arm_session(tmp_path, allow_outside=True)


def test_sscanss_table_txt_by_its_declaration(realdata, tmp_path):
    (tmp_path / "sscanss_table.toml").write_text(readme_block("# sscanss_table.toml"))
    session = _session(tmp_path, readme_block("# session.toml of sscanss_table"), [realdata / "sscanss_table/table.txt"])
    assert [j.kind for j in session.model.joints] == ["prismatic", "revolute", "prismatic", "prismatic"]
    assert session.continuous == {1} and session.length_unit == "mm"
    captures = [read_capture(sweep.source) for sweep in session.sweeps]
    assert [c.n_frames for c in captures] == [11, 11, 11, 11]
    assert all(c.stops and c.labels == ("P",) and c.units_read == "mm" for c in captures)
    # the readings: stages in mm, the rotary stage in deg, as the controller reports them (SI here)
    np.testing.assert_allclose(captures[0].analog("q1").samples, np.arange(0, 501, 50) * 1e-3, atol=1e-15)
    np.testing.assert_allclose(captures[1].analog("q2").samples, np.radians(np.arange(-180, 181, 36)), atol=1e-15)
    assert (session.sweeps[1].start, session.sweeps[1].end) == (-math.pi, math.pi)
    # the arm pipeline reads per-stop readings as it reads a C3D's channels
    from calibrate.arm.pipeline import frame_readings

    np.testing.assert_array_equal(frame_readings(session, session.sweeps[1], captures[1]), captures[1].analog("q2").samples)
    np.testing.assert_array_equal(frame_readings(session, session.sweeps[3], captures[3]), captures[3].analog("q4").samples)
    assert session.sweeps[2].start == pytest.approx(-0.2) and session.sweeps[3].end == pytest.approx(0.2)
    # rows as written: axis 1's home stop at the origin, axis 2's first stop, axis 4's last stop (mm)
    np.testing.assert_array_equal(captures[0].positions[0, 0], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(captures[1].positions[0, 0], np.array([-37.702407, -100.3246853, 0.060174943]) * 1e-3,
                               rtol=1e-15)
    np.testing.assert_allclose(captures[3].positions[-1, 0], np.array([200.0948445, 0.045893343, -0.055839322]) * 1e-3,
                               rtol=1e-15)
    # -180 and +180 deg are one physical angle: the first and last stop of the rotary sweep coincide
    assert np.linalg.norm(captures[1].positions[0, 0] - captures[1].positions[-1, 0]) < 0.12e-3


@pytest.fixture(scope="module")
def tiago(realdata, tmp_path_factory):
    folder = realdata / "tiago_qualisys"
    return _session(tmp_path_factory.mktemp("tiago"), readme_block("# session.toml of tiago_qualisys"),
                    sorted(folder.glob("*.csv")))


@pytest.fixture(scope="module")
def sawyer(realdata, tmp_path_factory):
    block = readme_block("# session.toml of sawyer_sweeps")   # all seven sweeps, as docs/sessions.md declares them
    return _session(tmp_path_factory.mktemp("sawyer"), block, sorted((realdata / "sawyer_sweeps").glob("j*.csv")))


@pytest.mark.parametrize("name", sorted(TIAGO_ROWS))
def test_tiago_postures_by_their_declaration(tiago, name):
    session = tiago
    pose_set = session.poses[0] if name.startswith("qualisys_2021-11-30") else session.validation
    assert pose_set.capture.name == name and pose_set.tcp_marker == "BL"
    capture = read_capture(pose_set.source)
    assert capture.n_frames == TIAGO_ROWS[name] and capture.stops
    assert capture.labels == ("BL", "BR", "TR", "TL") and not np.isnan(capture.positions).any()
    assert pose_set.poses.shape == (TIAGO_ROWS[name], 8)
    assert session.model.joint_names[0] == "torso_lift_joint" and session.model.joints[0].kind == "prismatic"
    # the columns of one rigid body: the four points keep their distances over every posture
    sides = np.linalg.norm(np.diff(capture.positions, axis=1), axis=2)
    assert sides.std(axis=0).max() < 1e-3 and 0.05 < sides.mean() < 0.3
    first = {"qualisys_2021-11-30_static_postures.csv": ([0.3802958920597143, 0.48077710851371874, 0.33592731453656705],
                                                         [0.2370829857405383, 1.2206228533457346]),
             "qualisys_2021-11-26_static_postures.csv": ([0.7524115924540428, 0.23626637064512895, 0.7645798159636333],
                                                         [0.29591836734693666, 1.6099510582051193])}[name]
    np.testing.assert_array_equal(capture.positions[0, 0], first[0])  # metres as written
    np.testing.assert_array_equal(pose_set.poses[0, :2], first[1])    # torso (m) and arm_1 (rad) as written


@pytest.mark.parametrize("joint", sorted(SAWYER_ROWS))
def test_sawyer_sweep_by_its_declaration(realdata, sawyer, joint):
    sweep = sawyer.sweep_for(joint - 1)
    assert sweep.capture.name == f"j{joint}.csv"
    assert (sweep.start, sweep.end) == pytest.approx(np.radians(SAWYER_RANGES[joint]))
    capture = read_capture(sweep.source)
    assert capture.n_frames == SAWYER_ROWS[joint] and capture.rate == 100.0 and not capture.stops
    assert capture.labels == ("EE",) and capture.analogs == () and not np.isnan(capture.positions).any()
    raw = np.loadtxt(realdata / "sawyer_sweeps" / f"j{joint}.csv", delimiter=",")  # an independent reader
    np.testing.assert_array_equal(capture.positions[:, 0], raw)

"""The commands end to end with click's CliRunner."""

from __future__ import annotations

import pytest
from click.testing import CliRunner
from support import simulated
from test_schemas import assert_valid

from cli import main


@pytest.fixture
def runner():
    return CliRunner()


def test_inspect_reads_good_files_and_refuses_bad_ones_with_one_line_each(runner, shared_c3d, tmp_path):
    (tmp_path / "random.c3d").write_bytes(bytes(range(256)) * 4)
    files = [str(shared_c3d / "ezc3d_Vicon.c3d"), str(shared_c3d / "c3dorg_s01_Eb015sr.c3d"),
             str(tmp_path / "random.c3d"), str(shared_c3d / "c3dorg_s28_BTS_dynamic.c3d"),
             str(shared_c3d / "c3dorg_s15_FP1.c3d")]
    result = runner.invoke(main, ["inspect", *files])
    assert result.exit_code == 1
    errors = [line for line in result.stderr.splitlines() if line]
    assert len(errors) == 3
    assert errors[0].startswith("error: c3dorg_s01_Eb015sr.c3d: the file was written on an SGI/MIPS processor")
    assert errors[1].startswith("error: random.c3d: not a C3D file")
    assert errors[2].startswith("error: c3dorg_s28_BTS_dynamic.c3d: the C3D library read 0 analog channels")
    assert "51 markers, 580 frames at 100 Hz" in result.stdout
    assert "'mete' read as metres" in result.stdout  # FP1 still inspected after the bad ones


def test_inspect_json(runner, shared_c3d):
    result = runner.invoke(main, ["inspect", "--json", str(shared_c3d / "c3dorg_s04_sub_labels.c3d")])
    assert result.exit_code == 0, result.output
    (summary,) = assert_valid(result.stdout)["files"]
    assert summary["frames"] == 333 and summary["markers"] == 114 and summary["rate_hz"] == 60.0
    # the share of C7's missing samples as ezc3d itself sees them (NaN or a negative residual)
    import ezc3d
    import numpy as np

    raw = ezc3d.c3d(str(shared_c3d / "c3dorg_s04_sub_labels.c3d"))
    points, residuals = raw["data"]["points"][:3, 0], raw["data"]["meta_points"]["residuals"][0, 0]
    expected = float((np.isnan(points).any(axis=0) | (residuals < 0)).mean())
    assert 0.0 < expected < 1.0
    assert summary["marker_missing"][0] == {"label": "C7", "original": "Matt:C7",
                                            "missing_share": pytest.approx(expected, abs=1e-12)}
    assert len(summary["events"]) == 8


def test_inspect_missing_file_is_a_usage_error(runner, tmp_path):
    result = runner.invoke(main, ["inspect", str(tmp_path / "nope.c3d")])
    assert result.exit_code == 2   # a command-line path that does not exist: the command line is wrong
    assert "nope.c3d' does not exist" in result.stderr


def test_robots_lists_shipped_and_example_robot_data_arms(runner):
    result = runner.invoke(main, ["robots", "--json"])
    assert result.exit_code == 0, result.output
    rows = {row["name"]: row for row in assert_valid(result.stdout)["robots"]}
    assert rows["melfa_rv2a"]["joints"] == 6 and rows["panda"]["joints"] == 7
    assert rows["stanford_arm"]["types"] == "RRPRRR"


def test_simulate_arm_writes_a_session_that_inspect_reads(runner, tmp_path):
    out = tmp_path / "sess"
    result = runner.invoke(main, ["simulate", "arm", "ur5", "-o", str(out), "--frames", "80", "--noise-mm", "0.3",
                                  "--validation-poses", "4", "--readings", "--seed", "2"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [f"joint{i}.c3d" for i in range(1, 7)] + ["session.toml", "truth.json", "validation.c3d"])
    result = runner.invoke(main, ["inspect", "--json", str(out / "joint3.c3d")])
    (summary,) = assert_valid(result.stdout)["files"]
    assert summary["frames"] == 80 and [a["name"] for a in summary["analogs"]] == [f"q{i}" for i in range(1, 7)]


def test_simulate_arm_bad_input(runner, tmp_path):
    result = runner.invoke(main, ["simulate", "arm", "nosuchbot", "-o", str(tmp_path / "x")])
    assert result.exit_code == 1 and "unknown robot 'nosuchbot'" in result.stderr
    assert not (tmp_path / "x").exists()
    result = runner.invoke(main, ["simulate", "arm", "melfa_rv2a", "-o", str(tmp_path / "y"), "--home", "1,2"])
    assert result.exit_code == 2 and "expected 6 readings, found 2" in result.stderr
    assert not (tmp_path / "y").exists()


def test_arm_shows_progress_on_a_terminal_only(tmp_path, monkeypatch):
    import cli

    simulated(tmp_path / "s", "melfa_rv2a", seed=1, frames=120)
    session = str(tmp_path / "s")
    quiet = CliRunner().invoke(main, ["arm", session, "-o", str(tmp_path / "a")])
    assert quiet.exit_code == 0 and "..." not in quiet.stderr  # stderr is not a terminal here
    monkeypatch.setattr(cli, "_stderr_is_tty", lambda: True)
    shown = CliRunner().invoke(main, ["arm", session, "-o", str(tmp_path / "b")])
    assert "... fitting axis 3 of 6 (joint3.c3d, 120 frames)" in shown.stderr
    assert "... refining over all samples of all sweeps" in shown.stderr
    silenced = CliRunner().invoke(main, ["arm", session, "-o", str(tmp_path / "c"), "--quiet"])
    assert silenced.stderr == "" and silenced.stdout == ""


def test_arm_over_several_sessions_with_jobs(tmp_path):
    from conftest import REPO

    broken = tmp_path / "broken"
    broken.mkdir()
    for item in (REPO / "samples/ur5").iterdir():
        (broken / item.name).write_bytes(item.read_bytes())
    (broken / "joint2.c3d").write_bytes(b"junk" * 300)
    result = CliRunner().invoke(main, ["arm", str(REPO / "samples/rv2a"), str(REPO / "samples/ur5"), str(broken),
                                       "-o", str(tmp_path / "out"), "--jobs", "2"])
    assert result.exit_code == 1
    assert "2 of 3 sessions calibrated" in result.stdout
    assert "joint2.c3d: not a C3D file" in result.stderr
    assert (tmp_path / "out" / "rv2a" / "robot.urdf").is_file() and (tmp_path / "out" / "ur5" / "report.html").is_file()
    assert not (tmp_path / "out" / "broken").exists()

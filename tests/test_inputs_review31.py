"""What the second independent review of issue 31 broke, each through the command a user runs.

An output that exists as a FIFO, a device or a symbolic link to one was replaced by a regular file (``compensate -o
/dev/full`` made the machine's /dev/full a CSV); ``inspect`` waited forever on a FIFO named like a bag; a program of
100,000 columns took 290 s; a program with CR-only line ends or a cell over csv's field limit raised csv.Error; a
number option given ``nan`` or ``inf`` was taken (``validate --tol-mm nan`` passed, ``simulate arm --noise-mm
nan`` wrote NaN into truth.json).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli import main

REPO = Path(__file__).resolve().parents[1]
PROGRAM = "q1,q2,q3,q4,q5,q6\n0,45,90,0,30,0\n"


@pytest.fixture(scope="module")
def out(rv2a_out):
    return rv2a_out


def _refused(result, *pieces, code=1):
    assert result.exit_code == code, result.output
    assert "Traceback" not in result.output
    for piece in pieces:
        assert piece in result.output, (piece, result.output)


@pytest.mark.parametrize("kind", ["fifo", "device link"])
def test_an_output_that_is_a_fifo_or_a_device_is_refused_and_left_as_it_was(out, tmp_path, kind):
    target = tmp_path / "target.csv"
    if kind == "fifo":
        os.mkfifo(target)
    else:
        target.symlink_to(os.devnull)
    program = tmp_path / "p.csv"
    program.write_text(PROGRAM)
    for args in (["compensate", str(out), "--program", str(program), "-o", str(target)],
                 ["nominal", "melfa_rv2a", "-o", str(target)]):
        _refused(CliRunner().invoke(main, args), "target.csv: is a", "an output is written as a regular file")
        if kind == "fifo":
            assert target.is_fifo()
        else:
            assert target.is_symlink() and os.readlink(target) == os.devnull


def test_inspect_refuses_a_fifo_named_like_a_bag_at_once(tmp_path):
    pytest.importorskip("rosbags", reason="the optional extra 'ros' (rosbags) is not installed")
    for name in ("x.bag", "x.mcap"):
        os.mkfifo(tmp_path / name)
        _refused(CliRunner().invoke(main, ["inspect", str(tmp_path / name)]), f"{name}: is a FIFO")


def test_programs_too_wide_or_unreadable_as_csv_are_refused_and_cr_line_ends_read(out, tmp_path):
    wide = tmp_path / "wide.csv"
    wide.write_text("q1,q2,q3,q4,q5,q6," + ",".join(f"c{i}" for i in range(5000)) + "\n0,45,90,0,30,0," +
                    ",".join(["1"] * 5000) + "\n")
    _refused(CliRunner().invoke(main, ["compensate", str(out), "--program", str(wide), "-o", str(tmp_path / "w.csv")]),
             "5,006 columns", "at most 1,000")
    long = tmp_path / "long.csv"
    long.write_text("q1,q2,q3,q4,q5,q6\n0,45,90,0,30," + "0" * 200000 + "1\n")
    _refused(CliRunner().invoke(main, ["compensate", str(out), "--program", str(long), "-o", str(tmp_path / "l.csv")]),
             "long.csv: line 2: cannot be read as CSV")
    cr = tmp_path / "cr.csv"
    cr.write_bytes(PROGRAM.replace("\n", "\r").encode())
    result = CliRunner().invoke(main, ["compensate", str(out), "--program", str(cr), "-o", str(tmp_path / "c.csv")])
    assert result.exit_code == 0, result.output
    lf = tmp_path / "lf.csv"
    lf.write_text(PROGRAM)
    assert CliRunner().invoke(main, ["compensate", str(out), "--program", str(lf), "-o", str(tmp_path / "d.csv")]).exit_code == 0
    assert (tmp_path / "c.csv").read_text() == (tmp_path / "d.csv").read_text()


@pytest.mark.parametrize("args", [["validate", "{out}", "--poses", "{rv2a}", "--tol-mm", "nan"],
                                  ["validate", "{out}", "--poses", "{rv2a}", "--tol-deg", "inf"],
                                  ["simulate", "arm", "melfa_rv2a", "-o", "{tmp}/s", "--noise-mm", "nan"],
                                  ["simulate", "arm", "ur5", "-o", "{tmp}/s", "--rate", "-inf"],
                                  ["simulate", "arm", "ur5", "-o", "{tmp}/s", "--compliance", "nan,0,0,0,0,0"]])
def test_a_number_option_that_is_not_finite_is_a_usage_error(out, tmp_path, args):
    args = [a.format(out=out, rv2a=REPO / "samples" / "rv2a", tmp=tmp_path) for a in args]
    result = CliRunner().invoke(main, args)
    _refused(result, "Invalid value", code=2)
    assert not (tmp_path / "s").exists()


def test_held_out_poses_far_from_the_model_make_the_verdict_suspect_naming_them(tmp_path):
    """samples/rv2a with two [validation] poses' readings swapped: 261 mm RMS held out and `ok` before (the count
    check sees a deleted pose, not a wrong one). The sample itself stays `ok` (its poses 1-3 mm off)."""
    import shutil

    session = tmp_path / "rv2a"
    shutil.copytree(REPO / "samples" / "rv2a", session)
    text = (session / "session.toml").read_text()
    start = text.index("poses = [\n") + len("poses = [\n")
    lines = text[start:].split("\n")
    lines[1], lines[4] = lines[4], lines[1]          # poses 2 and 5
    (session / "session.toml").write_text(text[:start] + "\n".join(lines))
    result = CliRunner().invoke(main, ["arm", str(session), "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output      # suspect: usable, as the exit table says
    document = (tmp_path / "out" / "calibration.json").read_text()
    assert '"status": "suspect"' in document
    assert "held-out poses 2 (" in result.output and ", 5 (" in result.output and "check their readings" in result.output
    clean = CliRunner().invoke(main, ["arm", str(REPO / "samples" / "rv2a"), "-o", str(tmp_path / "clean")])
    assert clean.exit_code == 0 and "check their readings" not in clean.output
    assert '"status": "ok"' in (tmp_path / "clean" / "calibration.json").read_text()


def test_a_calibration_json_naming_a_key_twice_is_refused_by_every_reader(out, tmp_path):
    """Two "verdict" objects: JSON lets the last one win, so a failed calibration followed by an ok verdict was
    reported and compensated as ok."""
    import shutil

    folder = tmp_path / "dup"
    shutil.copytree(out, folder)
    text = (folder / "calibration.json").read_text()
    at = text.index('"verdict"')
    (folder / "calibration.json").write_text(text[:at] + '"verdict": {"status": "failed", "reasons": []},\n ' + text[at:])
    program = tmp_path / "p.csv"
    program.write_text(PROGRAM)
    for args in (["report", str(folder)], ["compensate", str(folder), "--program", str(program), "-o", str(tmp_path / "c.csv")],
                 ["validate", str(folder), "--poses", str(REPO / "samples" / "rv2a")]):
        _refused(CliRunner().invoke(main, args), "calibration.json", "the key 'verdict' appears twice")

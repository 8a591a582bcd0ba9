"""One exit-code scheme for every command (calibrate.errors.EXIT_STATUSES, the README's table).

0 done, 1 refused input (nothing written), 2 usage, 3 not acceptable (written for inspection),
4 not judged, 130 interrupted, 141 closed pipe. Each command is run here into each status it can
reach, in process (CliRunner) and, for Ctrl-C and a closed pipe, as the installed ``calibrate``
executable in a real pipeline. Every command's output on the samples is checked for what a
person reads: no trailing spaces, tables within 100 columns, ``-h`` and ``--quiet`` everywhere.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from cli import main
from calibrate.errors import (EXIT_CLOSED_PIPE, EXIT_DONE, EXIT_INTERRUPTED, EXIT_NOT_ACCEPTABLE, EXIT_NOT_JUDGED,
                              EXIT_REFUSED, EXIT_STATUSES, EXIT_USAGE, worst_exit)
from calibrate.estimation.verdict import Verdict

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "samples"
#: the venv's (or the installation's) calibrate executable, beside the interpreter running the tests
EXECUTABLE = Path(sys.executable).with_name("calibrate")
FAILING_SPEC = 'name = "strict"\ntcp_rms_mm = 1000.0\ntcp_max_mm = 0.0001\n'
#: a criterion the sample cannot judge: no held-out poses, so no TCP error (the session without validation.c3d)
PASSING_SPEC = 'name = "loose"\ntcp_rms_mm = 100.0\ntcp_max_mm = 100.0\n[deviation]\nlength_mm = 500.0\nangle_deg = 90.0\n'


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], prog_name="calibrate")


def command_paths(group: click.Group = main, prefix=()) -> list[tuple[str, ...]]:
    """Every command of the CLI as its words (``("simulate", "arm")``), groups included."""
    paths = []
    for name, command in sorted(group.commands.items()):
        paths.append(prefix + (name,))
        if isinstance(command, click.Group):
            paths += command_paths(command, prefix + (name,))
    return paths


# -- the table ------------------------------------------------------------------------------------------------------

def test_the_table_is_the_decided_one_and_calibrate_help_prints_it():
    assert [status for status, _ in EXIT_STATUSES] == [0, 1, 2, 3, 4, 130, 141]
    assert (EXIT_INTERRUPTED, EXIT_CLOSED_PIPE) == (128 + signal.SIGINT, 128 + signal.SIGPIPE)
    result = run("--help")
    assert result.exit_code == 0
    epilog = result.stdout[result.stdout.index("Exit status"):]
    for status, meaning in EXIT_STATUSES:
        line = next(line for line in epilog.splitlines() if line.strip().startswith(f"{status} "))
        assert meaning.split(":")[0] in line, (status, line)
    assert all(len(line) <= 100 for line in result.stdout.splitlines())


@pytest.mark.parametrize("statuses, worst", [([], 0), ([0, 0], 0), ([0, 4], 4), ([4, 3, 0], 3), ([3, 1, 4], 1), ([1], 1)])
def test_a_batch_takes_the_most_severe_in_the_order_1_3_4_0(statuses, worst):
    assert worst_exit(statuses) == worst


def test_every_command_answers_dash_h_and_names_its_exit_statuses_only_by_the_scheme():
    paths = command_paths()
    assert {("arm",), ("hand",), ("inspect",), ("validate",), ("simulate", "trial"), ("track",)} <= set(paths)
    for path in paths:
        short, long = run(*path, "-h"), run(*path, "--help")
        assert short.exit_code == 0 and short.stdout == long.stdout and "Usage: calibrate " in short.stdout, path
        # a help text that mentions an exit status names one of the table's
        for status in re.findall(r"exits? (?:status )?(\d+)", short.stdout):
            assert int(status) in dict(EXIT_STATUSES), (path, status)


@pytest.mark.parametrize("path", [p for p in command_paths() if p != ("simulate",)])
def test_an_unknown_option_and_a_missing_argument_are_usage_errors(path):
    assert run(*path, "--no-such-option").exit_code == EXIT_USAGE
    needs = [p for p in main.get_command(click.Context(main), path[0]).params if p.required] if len(path) == 1 else [1]
    if needs:
        assert run(*path).exit_code == EXIT_USAGE


def test_an_unknown_command_is_a_usage_error():
    assert run("calibrat").exit_code == EXIT_USAGE and run("simulate", "robot").exit_code == EXIT_USAGE


# -- fixtures: outputs of the samples --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def arm_out(tmp_path_factory):
    """calibrate arm samples/ur5 (ok, 20 held-out poses): the folder and its terminal output."""
    out = tmp_path_factory.mktemp("arm") / "out"
    result = run("arm", SAMPLES / "ur5", "-o", out)
    assert result.exit_code == EXIT_DONE, result.output
    return out, result


@pytest.fixture(scope="module")
def hand_out(tmp_path_factory):
    """A small simulated glove session, its calibration and a trial tracked with it."""
    root = tmp_path_factory.mktemp("hand")
    outputs = {}
    for name, args in [("simulate hand", ["simulate", "hand", "-o", root / "session", "--frames", "400"]),
                       ("hand", ["hand", root / "session", "-o", root / "out"]),
                       ("simulate trial", ["simulate", "trial", root / "session", "-o", root / "trial", "--duration", "2"]),
                       ("track", ["track", root / "out", root / "trial" / "trial.c3d", "-o", root / "track"])]:
        result = run(*args)
        assert result.exit_code == EXIT_DONE, (name, result.output)
        outputs[name] = result
    return root, outputs


# -- each command into each status it can reach ----------------------------------------------------------------------

def test_inspect(tmp_path):
    assert run("inspect", SAMPLES / "ur5" / "joint1.c3d").exit_code == EXIT_DONE
    (tmp_path / "bad.c3d").write_bytes(b"not a c3d file at all" * 40)
    refused = run("inspect", SAMPLES / "ur5" / "joint1.c3d", tmp_path / "bad.c3d")
    assert refused.exit_code == EXIT_REFUSED and "bad.c3d" in refused.stderr and "13 markers" in refused.stdout
    assert run("inspect", tmp_path / "none.c3d").exit_code == EXIT_USAGE      # a command-line path that does not exist
    assert run("inspect", tmp_path).exit_code == EXIT_USAGE                   # ... or is the wrong kind
    quiet = run("inspect", "--quiet", SAMPLES / "ur5" / "joint1.c3d", tmp_path / "bad.c3d")
    assert quiet.exit_code == EXIT_REFUSED and quiet.stdout == "" and "bad.c3d" in quiet.stderr


def test_robots_and_nominal(tmp_path):
    assert run("robots").exit_code == EXIT_DONE
    quiet = run("robots", "--quiet")
    assert quiet.exit_code == EXIT_DONE and quiet.output == ""
    assert run("nominal", "melfa_rv2a", "--quiet").exit_code == EXIT_DONE
    unknown = run("nominal", "melfa_rv9")
    assert unknown.exit_code == EXIT_REFUSED and "melfa_rv9" in unknown.stderr
    assert run("nominal", "melfa_rv2a", "-o", tmp_path).exit_code == EXIT_USAGE   # -o naming a folder


def test_arm_refused_and_usage(tmp_path):
    session = tmp_path / "session"
    shutil.copytree(SAMPLES / "rv2a", session)
    (session / "session.toml").write_text((session / "session.toml").read_text() + "\n[[[broken\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "earlier.txt").write_text("kept")
    refused = run("arm", session, "-o", out)
    assert refused.exit_code == EXIT_REFUSED and "session.toml" in refused.stderr
    assert [p.name for p in out.iterdir()] == ["earlier.txt"]                 # nothing written, OUT untouched
    assert run("arm", tmp_path / "none", "-o", out).exit_code == EXIT_USAGE
    (tmp_path / "file").write_text("")
    assert run("arm", SAMPLES / "rv2a", "-o", tmp_path / "file").exit_code == EXIT_USAGE   # -o naming a file
    wrong = run("arm", SAMPLES / "rv2a", "-o", out, "--nominal", "ur5")
    assert wrong.exit_code == EXIT_USAGE and "wrong robot" in wrong.stderr
    assert run("arm", SAMPLES / "rv2a", "-o", out, "--spec", tmp_path / "none.toml").exit_code == EXIT_USAGE
    (tmp_path / "bad.toml").write_text("tcp_rms_mm = 'x'\n")
    bad_spec = run("arm", SAMPLES / "rv2a", "-o", out, "--spec", tmp_path / "bad.toml")
    assert bad_spec.exit_code == EXIT_REFUSED and "bad.toml" in bad_spec.stderr


def test_arm_spec_fail_is_3_and_the_last_line_says_so(tmp_path):
    (tmp_path / "strict.toml").write_text(FAILING_SPEC)
    result = run("arm", SAMPLES / "ur5", "-o", tmp_path / "out", "--spec", tmp_path / "strict.toml")
    assert result.exit_code == EXIT_NOT_ACCEPTABLE, result.output
    last = result.stdout.splitlines()[-1]
    assert last.startswith("result: FAIL - spec strict.toml FAIL: ") and "(limit 0.0001 mm" in last
    assert "verdict ok" in last and (tmp_path / "out" / "calibration.json").is_file()   # written for inspection
    quiet = run("arm", SAMPLES / "ur5", "-o", tmp_path / "out", "--spec", tmp_path / "strict.toml", "--quiet")
    assert quiet.exit_code == EXIT_NOT_ACCEPTABLE and quiet.stdout == ""
    assert "spec strict.toml FAIL: " in quiet.stderr and "(limit 0.0001 mm" in quiet.stderr   # not silent


def test_arm_spec_not_judged_is_4(tmp_path):
    session = tmp_path / "session"
    shutil.copytree(SAMPLES / "ur5", session)   # without its held-out poses, a TCP criterion cannot be judged
    text = (session / "session.toml").read_text()
    (session / "session.toml").write_text(text[:text.index("\n[validation]")] + "\n")   # its last table
    (session / "validation.c3d").unlink()
    (tmp_path / "loose.toml").write_text(PASSING_SPEC)
    result = run("arm", session, "-o", tmp_path / "out", "--spec", tmp_path / "loose.toml")
    assert result.exit_code == EXIT_NOT_JUDGED, result.output
    assert result.stdout.splitlines()[-1].startswith("result: NOT JUDGED - spec loose.toml NOT JUDGED: ")


def test_a_failed_verdict_is_3_written_and_its_reasons_are_printed_once(tmp_path, monkeypatch):
    """The real failures (a marker on the wrong link, the seed's thumb) are in test_poses_session and test_hand_cli;
    here the verdict alone is forced, so every way of printing is seen."""
    import calibrate.arm.outputs as outputs

    original = outputs.calibrate_arm

    def failing(*args, **kwargs):
        return dataclasses.replace(original(*args, **kwargs), verdict=Verdict("failed", ("joint 2: forced for the test",)))

    monkeypatch.setattr(outputs, "calibrate_arm", failing)
    shown = run("arm", SAMPLES / "rv2a", "-o", tmp_path / "out")
    assert shown.exit_code == EXIT_NOT_ACCEPTABLE and (tmp_path / "out" / "calibration.json").is_file()
    assert shown.stdout.splitlines()[-1] == "result: failed (1 reason above)"
    assert "reasons above" in shown.stderr and "forced for the test" not in shown.stderr
    for flag in ("--quiet", "--json"):
        hidden = run("arm", SAMPLES / "rv2a", "-o", tmp_path / "out", flag)
        assert hidden.exit_code == EXIT_NOT_ACCEPTABLE
        assert "reasons below" in hidden.stderr and "  joint 2: forced for the test" in hidden.stderr.splitlines()
    report = run("report", tmp_path / "out")
    assert report.exit_code == EXIT_NOT_ACCEPTABLE and "forced for the test" in report.stderr


def test_report(arm_out, tmp_path):
    out, _ = arm_out
    assert run("report", out).exit_code == EXIT_DONE
    (tmp_path / "strict.toml").write_text(FAILING_SPEC)
    failing = run("report", out, "--spec", tmp_path / "strict.toml")
    assert failing.exit_code == EXIT_NOT_ACCEPTABLE
    lines = failing.stdout.splitlines()
    assert "spec strict.toml: FAIL" in lines and lines[-1].startswith("result: FAIL - spec strict.toml FAIL: ")
    # one formatter for calibrate arm and calibrate report: each criterion with its value and its limit
    assert any(line.startswith("  FAIL: ") and re.search(r" \d+\.\d+ mm \(limit 0.0001 mm", line) for line in lines)
    assert any(line.startswith("  PASS: ") and "(limit 1000 mm" in line for line in lines)
    (tmp_path / "empty").mkdir()
    refused = run("report", tmp_path / "empty")
    assert refused.exit_code == EXIT_REFUSED and "calibration.json" in refused.stderr
    assert run("report", tmp_path / "none").exit_code == EXIT_USAGE
    assert run("report", out, "--spec", tmp_path / "none.toml").exit_code == EXIT_USAGE


def test_validate(arm_out, tmp_path):
    out, _ = arm_out
    assert run("validate", out, "--against", out / "robot.urdf").exit_code == EXIT_DONE
    outside = run("validate", out, "--against", "ur5")     # the calibrated robot is off its nominal by millimetres
    assert outside.exit_code == EXIT_NOT_ACCEPTABLE and outside.stdout.startswith("FAIL")
    quiet = run("validate", out, "--against", "ur5", "--quiet")
    assert quiet.exit_code == EXIT_NOT_ACCEPTABLE and quiet.stdout == "" and "outside tolerance (" in quiet.stderr
    fails = [line for line in outside.stdout.splitlines() if line.startswith("  fails: ")]
    assert fails and [line for line in quiet.stderr.splitlines() if line.startswith("  fails: ")] == fails
    assert run("validate", out, "--poses", SAMPLES / "ur5", "--tol-mm", "5", "--quiet").output == ""
    (tmp_path / "empty").mkdir()
    assert run("validate", tmp_path / "empty", "--against", "ur5").exit_code == EXIT_REFUSED
    assert run("validate", out, "--against", "nosuchbot").exit_code == EXIT_REFUSED
    assert run("validate", out).exit_code == EXIT_USAGE                          # neither --against nor --poses
    assert run("validate", tmp_path / "none", "--against", "ur5").exit_code == EXIT_USAGE
    assert run("validate", out, "--against", "panda").exit_code == EXIT_USAGE    # another robot


def test_compensate(arm_out, tmp_path):
    out, _ = arm_out
    program = tmp_path / "program.csv"
    program.write_text("q1,q2,q3,q4,q5,q6\n10,-80,70,-60,-90,20\n20,-90,80,-70,-80,30\n")
    done = run("compensate", out, "--program", program, "-o", tmp_path / "corrected.csv")
    assert done.exit_code == EXIT_DONE, done.output
    assert run("compensate", out, "--program", program, "-o", tmp_path / "c.csv", "--quiet").output == ""
    program.write_text("q1,q2\n1,2\n")
    refused = run("compensate", out, "--program", program, "-o", tmp_path / "refused.csv")
    assert refused.exit_code == EXIT_REFUSED and "program.csv" in refused.stderr
    assert not (tmp_path / "refused.csv").exists()
    assert run("compensate", out, "-o", tmp_path / "c.csv").exit_code == EXIT_USAGE   # neither --program nor --targets
    assert run("compensate", out, "--program", tmp_path / "none.csv", "-o", tmp_path / "c.csv").exit_code == EXIT_USAGE


def test_simulate(tmp_path):
    for args in (["arm", "melfa_rv2a", "--frames", "20"], ["hand", "--frames", "200"]):
        quiet = run("simulate", *args, "-o", tmp_path / args[0], "--quiet")
        assert quiet.exit_code == EXIT_DONE and quiet.output == "" and any((tmp_path / args[0]).iterdir())
    assert run("simulate", "arm", "melfa_rv9", "-o", tmp_path / "x").exit_code == EXIT_REFUSED
    assert run("simulate", "arm", "melfa_rv2a", "-o", tmp_path / "y", "--home", "1,2").exit_code == EXIT_USAGE
    assert run("simulate", "trial", tmp_path / "none", "-o", tmp_path / "t").exit_code == EXIT_USAGE


def test_hand_track_and_their_reports(hand_out, tmp_path, monkeypatch):
    root, _ = hand_out
    assert run("report", root / "out").exit_code == EXIT_DONE
    assert run("simulate", "trial", root / "session", "-o", tmp_path / "t", "--quiet").output == ""
    (tmp_path / "empty").mkdir()
    refused = run("track", tmp_path / "empty", root / "trial" / "trial.c3d", "-o", tmp_path / "k")
    assert refused.exit_code == EXIT_REFUSED and "hand.json" in refused.stderr
    refused = run("hand", tmp_path / "empty", "-o", tmp_path / "h")
    assert refused.exit_code == EXIT_REFUSED and "hand.toml" in refused.stderr
    assert run("hand", tmp_path / "none", "-o", tmp_path / "h").exit_code == EXIT_USAGE
    assert run("track", root / "out", root / "trial" / "trial.c3d", "-o", tmp_path / "k", "--method", "thesis",
               "--smooth").exit_code == EXIT_USAGE
    # a failed verdict: 3, the outputs written; under --quiet the reasons on stderr (none was printed above)
    import calibrate.hand.outputs as outputs

    original = outputs.calibrate_hand

    def failing(*args, **kwargs):
        return dataclasses.replace(original(*args, **kwargs), verdict=Verdict("failed", ("finger 'thumb': forced",)))

    monkeypatch.setattr(outputs, "calibrate_hand", failing)
    failed = run("hand", root / "session", "-o", tmp_path / "failed", "--quiet")
    assert failed.exit_code == EXIT_NOT_ACCEPTABLE and (tmp_path / "failed" / "hand.json").is_file()
    assert failed.stdout == "" and "  finger 'thumb': forced" in failed.stderr.splitlines()
    report = run("report", tmp_path / "failed")
    assert report.exit_code == EXIT_NOT_ACCEPTABLE and "finger 'thumb': forced" in report.stderr


# -- what a person reads ---------------------------------------------------------------------------------------------

#: a table row: cells two or more spaces apart (prose has single spaces)
_TABLE_ROW = re.compile(r"\S {2,}\S")


def _check_readable(name: str, text: str, exact: bool = False) -> None:
    """``exact``: the text is a file's (calibrate nominal's DH table), whose digits are kept on purpose."""
    for number, line in enumerate(text.splitlines(), 1):
        assert line == line.rstrip(), f"{name}, line {number}: trailing spaces: {line!r}"
        if _TABLE_ROW.search(line.strip()):
            assert len(line) <= 100, f"{name}, line {number}: a table row {len(line)} columns wide: {line!r}"
        assert not re.search(r"(?<![\d.])-0\.0+(?![\d])", line), f"{name}, line {number}: a negative zero: {line!r}"
        assert exact or not re.search(r"\d\.\d*(9{7,}|0{7,}[1-9])", line), f"{name}, line {number}: unrounded: {line!r}"


def test_every_commands_output_on_the_samples_is_readable(arm_out, hand_out, tmp_path):
    out, arm = arm_out
    root, hand = hand_out
    texts = {"arm ur5": arm.stdout, **{name: result.stdout for name, result in hand.items()}}
    (tmp_path / "strict.toml").write_text(FAILING_SPEC)
    program = tmp_path / "program.csv"
    program.write_text("q1,q2,q3,q4,q5,q6\n10,-80,70,-60,-90,20\n")
    for name, args in [("arm rv2a", ["arm", SAMPLES / "rv2a", "-o", tmp_path / "rv2a"]),
                       ("arm spec", ["arm", SAMPLES / "ur5", "-o", tmp_path / "spec", "--spec", tmp_path / "strict.toml"]),
                       ("inspect", ["inspect", *sorted((SAMPLES / "ur5").glob("*.c3d")), SAMPLES / "hand" / "flexion.c3d"]),
                       ("robots", ["robots"]),
                       ("nominal", ["nominal", "ur5"]),
                       ("report", ["report", out, "--spec", tmp_path / "strict.toml"]),
                       ("validate against", ["validate", out, "--against", "ur5"]),
                       ("validate poses", ["validate", out, "--poses", SAMPLES / "ur5", "--against", out / "robot.urdf"]),
                       ("compensate", ["compensate", out, "--program", program, "-o", tmp_path / "corrected.csv"]),
                       ("simulate arm", ["simulate", "arm", "ur5", "-o", tmp_path / "sim", "--frames", "20"])]:
        result = run(*args)
        assert result.exit_code in (EXIT_DONE, EXIT_NOT_ACCEPTABLE), (name, result.output)
        texts[name] = result.stdout
    for path in command_paths():
        texts[" ".join(path) + " --help"] = run(*path, "--help").stdout
    for name, text in texts.items():
        assert text.strip(), name
        # calibrate nominal prints a DH table file: 1e-10 deg on purpose (TIAGo's reproduces its chain to 1e-11 m)
        _check_readable(name, text, exact=name == "nominal")
    inspect_lines = texts["inspect"].splitlines()
    header = next(line for line in inspect_lines if line.strip().startswith("marker"))
    first = inspect_lines[inspect_lines.index(header) + 2]
    assert header.index("marker") == first.index("L1_A") == 2                  # the header over its column
    assert header.index("missing %") + len("missing %") == len(first)          # numbers right-aligned under it


@pytest.mark.parametrize("line, bad", [("a  -0.0000 b", True), ("theta = 179.9999999997", True), ("x  0.0000", False),
                                       ("1.0000000001", True), ("-0.0001  2", False), ("2.5e-18", False)])
def test_the_readability_check_can_fail(line, bad):
    failed = False
    try:
        _check_readable("probe", line)
    except AssertionError:
        failed = True
    assert failed == bad


# -- signals: the executable in real pipelines -----------------------------------------------------------------------

needs_executable = pytest.mark.skipif(not EXECUTABLE.is_file() or os.name != "posix",
                                      reason=f"the calibrate executable ({EXECUTABLE}) and POSIX signals are needed")


@needs_executable
def test_a_closed_pipe_is_141_and_quiet():
    files = [str(SAMPLES / "ur5" / "joint1.c3d")] * 150     # more than a pipe holds: the writer meets the closed end
    shell = subprocess.run(["bash", "-c", f'"{EXECUTABLE}" inspect "$@" | head -1; exit "${{PIPESTATUS[0]}}"', "-",
                            *files], capture_output=True, text=True, timeout=120)
    assert shell.stdout == f"{files[0]}\n"
    assert shell.returncode == EXIT_CLOSED_PIPE and shell.stderr == ""
    # a reader gone before the first line: the same
    process = subprocess.Popen([str(EXECUTABLE), "inspect", files[0]], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    process.stdout.close()
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == EXIT_CLOSED_PIPE and stderr == b""


def _tree(folder: Path) -> dict:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None, p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*"))}


def test_ctrl_c_before_the_command_runs_is_130_not_clicks_aborted(monkeypatch):
    """A Ctrl-C that lands in click's parsing (the first tenths of a second of a run, before any command) is 130
    and `interrupted`, as later: click alone would print "Aborted!" and exit 1."""
    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(main, "make_context", interrupt)
    result = CliRunner().invoke(main, ["robots"])
    assert result.exit_code == EXIT_INTERRUPTED, result.output
    assert "interrupted" in result.output and "Aborted" not in result.output


@needs_executable
def test_ctrl_c_during_calibrate_arm_is_130_one_line_and_out_as_it_was(tmp_path):
    # a session slow enough to interrupt in the middle: 6000 frames per sweep take some 4 s to calibrate (3000 took
    # 2.2 s, too close to the 2 s wait: on a fast or idle machine the run had ended before the interrupt)
    session = tmp_path / "session"
    made = run("simulate", "arm", "ur5", "-o", session, "--frames", "6000", "--markers-per-link", "3", "--quiet")
    assert made.exit_code == EXIT_DONE, made.output
    out = tmp_path / "out"
    out.mkdir()
    (out / "calibration.json").write_text("an earlier run's\n")
    (out / "notes.txt").write_text("the user's\n")
    before, parent = _tree(out), sorted(p.name for p in tmp_path.iterdir())
    # SIGINT as a terminal gives it: a suite started under nohup (or as a background job) passes SIG_IGN on to its
    # children, which keep ignoring it by design (the start-up handler is installed only when SIGINT is not ignored)
    process = subprocess.Popen([str(EXECUTABLE), "arm", str(session), "-o", str(out)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(2.0)                     # past the imports, into the calibration
    assert process.poll() is None, "the calibration ended before it could be interrupted"
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == EXIT_INTERRUPTED, (stdout, stderr)
    assert stderr == "interrupted\n"                                           # one line, no traceback
    assert _tree(out) == before                                                # OUT as it was
    assert sorted(p.name for p in tmp_path.iterdir()) == parent                # no staging folder left beside it

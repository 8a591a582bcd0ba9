"""Batches: any exception in one session is that session's failure, never the batch's; summary.csv and
summary.html grow as sessions finish; a worker process that dies fails only its own session."""

from __future__ import annotations

import csv
import multiprocessing
import os
import re
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner
from test_outputs_qa import simulated_arm3

from calibrate.arm.batch import SUMMARY_COLUMNS, calibrate_sessions
from cli import main


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    directory = tmp_path_factory.mktemp("batch")
    good = simulated_arm3(directory, "good", seed=4, frames=120, validation_poses=4)
    bug = directory / "bug"
    shutil.copytree(good, bug)
    with open(bug / "session.toml", "a", encoding="utf-8") as handle:
        handle.write('\n[meta]\nserial = "SN-BUG"\n')
    broken = directory / "broken"
    shutil.copytree(good, broken)
    (broken / "session.toml").write_text((broken / "session.toml").read_text() + "\nspeed = 3\n")
    return {"good": good, "bug": bug, "broken": broken}


def _rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def test_a_session_that_raises_an_unexpected_exception_fails_alone(sessions, tmp_path, monkeypatch):
    import calibrate.arm.outputs as batch  # run_arm, which each batch session calls, computes with it

    real = batch.calibrate_arm

    def flaky(session, options, **keywords):  # a bug deep in the pipeline, for this one session only (jobs=1: here)
        if session.path.parent.name == "bug":
            raise RuntimeError("injected fault")
        return real(session, options, **keywords)

    monkeypatch.setattr(batch, "calibrate_arm", flaky)
    out = tmp_path / "out"
    order = [sessions["good"], sessions["broken"], sessions["bug"]]
    result = CliRunner().invoke(main, ["arm", *map(str, order), "-o", str(out), "--no-refine"])
    assert result.exit_code == 1, result.output
    first = result.stdout.splitlines()[0]
    assert first.startswith(f"{sessions['good']} -> {out / 'good'} (fused, verdict ") and first.endswith(")")
    assert result.stdout.splitlines()[-1] == f"1 of 3 sessions calibrated; summary in {out}/summary.csv, summary.html"
    assert f"error: {sessions['broken']}: " in result.stderr and "speed: unknown key" in result.stderr
    assert f"error: {sessions['bug']}: unexpected RuntimeError: injected fault" in result.stderr
    rows = _rows(out / "summary.csv")
    assert list(rows[0]) == list(SUMMARY_COLUMNS)
    assert [(Path(r["session"]).name, r["status"]) for r in rows] == [("good", "ok"), ("broken", "failed"), ("bug", "failed")]
    good, _, bug = rows
    assert good["verdict"] in ("ok", "suspect") and float(good["tcp_rms_mm"]) > 0 and good["worst_parameter"].startswith("joint ")
    assert good["warnings"].isdigit() and good["error"] == ""
    assert bug["serial"] == "SN-BUG" and "RuntimeError" in bug["error"]
    page = (out / "summary.html").read_text()
    assert page.count("<tr data-status='ok'>") == 1 and page.count("<tr data-status='failed'>") == 2
    assert "href='good/report.html'" in page and "1 of 3 sessions calibrated, 2 failed." in page
    assert (out / "good" / "report.html").is_file() and not (out / "bug").exists()


def test_each_session_is_reported_as_it_finishes_with_the_summary_already_on_disk(sessions, tmp_path):
    out = tmp_path / "out"
    heard = []

    def on_result(result):
        heard.append((Path(result.session).name, len(_rows(out / "summary.csv"))))

    copy = tmp_path / "broken2"
    shutil.copytree(sessions["broken"], copy)
    results = calibrate_sessions([sessions["broken"], copy], out, on_result=on_result)
    assert heard == [("broken", 1), ("broken2", 2)]
    assert all(r.failed and r.error_type == "SessionError" for r in results)


@pytest.mark.skipif(multiprocessing.get_start_method() != "fork",
                    reason="the fault is injected before the workers fork; other start methods do not inherit it")
def test_a_worker_process_that_dies_fails_only_its_own_session(sessions, tmp_path, monkeypatch):
    import calibrate.arm.outputs as batch  # run_arm, which each batch session calls, computes with it

    def dying(session, options, **keywords):  # runs in a worker, which ends at once without a Python error
        os._exit(3)

    monkeypatch.setattr(batch, "calibrate_arm", dying)
    results = calibrate_sessions([sessions["broken"], sessions["bug"]], tmp_path / "out", jobs=2)
    assert results[0].error_type == "SessionError" and "speed: unknown key" in results[0].error
    assert results[1].error_type == "BrokenProcessPool" and "died" in results[1].error
    assert [r["status"] for r in _rows(tmp_path / "out" / "summary.csv")] == ["failed", "failed"]


def test_output_folders_never_give_two_sessions_one_folder(tmp_path):
    from calibrate.arm.batch import output_folders

    sessions = [tmp_path / "a" / "good", tmp_path / "b" / "good", tmp_path / "good-2", tmp_path / "c" / "good"]
    names = [f.name for f in output_folders(sessions, tmp_path / "out")]
    assert names == ["good", "good-3", "good-2", "good-4"]


@pytest.mark.parametrize("outcomes, code", [
    ([("ok", "PASS"), ("ok", "PASS")], 0),
    ([("ok", "PASS"), ("suspect", "NOT JUDGED")], 4),
    ([("ok", "FAIL"), ("ok", "NOT JUDGED")], 3),
    ([("failed", "PASS"), ("ok", "PASS")], 3),        # a failed verdict: written, not acceptable
    ([("suspect", "NOT JUDGED"), ("failed", "PASS")], 3),
    ([("suspect", None), ("ok", None)], 0),           # suspect is usable
    ([(None, None), ("ok", "PASS")], 1),              # a refused session
    ([("failed", "FAIL"), (None, None)], 1),          # refused outranks not acceptable
])
def test_a_batch_exits_1_on_a_refused_session_else_3_for_a_failure_else_4_for_not_judged(tmp_path, monkeypatch, outcomes,
                                                                                           code):
    import calibrate.arm.batch as batch

    def fake(sessions, out_root, options, **kwargs):
        return [batch.BatchResult(s, f"{out_root}/{k}", None if verdict else "refused", method="fused",
                                  verdict=verdict, spec=spec) for k, (s, (verdict, spec)) in enumerate(zip(sessions,
                                                                                                          outcomes))]

    monkeypatch.setattr(batch, "calibrate_sessions", fake)
    result = CliRunner().invoke(main, ["arm", str(tmp_path), str(tmp_path), "-o", str(tmp_path / "out")])
    assert result.exit_code == code, result.output
    failed = sum(1 for verdict, _ in outcomes if verdict in (None, "failed"))
    assert f"{2 - failed} of 2 sessions calibrated" in result.stdout


def _hold(out, ready, release):
    from calibrate.io.files import output_lock

    with output_lock(out):
        ready.set()
        release.wait(30)


def test_a_batch_refuses_an_out_another_batch_is_writing(sessions, tmp_path):
    """summary.csv is rewritten as sessions finish: two batches into one OUT would overwrite each other's rows."""
    context = multiprocessing.get_context("fork")
    ready, release = context.Event(), context.Event()
    holder = context.Process(target=_hold, args=(tmp_path / "out", ready, release))
    holder.start()
    try:
        assert ready.wait(30)
        result = CliRunner().invoke(main, ["arm", str(sessions["good"]), str(sessions["bug"]), "-o", str(tmp_path / "out")])
        assert result.exit_code != 0
        assert f"another calibrate run (process {holder.pid}) is writing this output folder" in result.output
        assert not (tmp_path / "out" / "summary.csv").exists()
    finally:
        release.set()
        holder.join(10)


def _long_batch(root: Path):
    from calibrate.arm.batch import BatchResult

    deep = "/srv/production/line-4/2026-12-24/cell-07/robots/SN-0000000001234567/sessions/morning_shift_capture"
    return [BatchResult(f"{deep}/session.toml", str(root / "morning_shift_capture"), None, method="fused+refine",
                        serial="SN-0000000001234567", robot_id="cell4-r2-a-long-robot-identifier", verdict="ok",
                        spec="PASS", tcp_rms_mm=0.123, tcp_max_mm=0.456, worst_deviation=0.0123, worst_unit="deg",
                        worst_parameter="joint 2 (shoulder_lift_joint_with_a_long_name) alpha", warnings=3, seconds=12.3),
            BatchResult(f"{deep}-2/session.toml", str(root / "second"), None, method="fused+refine", serial="SN-2",
                        verdict="failed", spec="FAIL", tcp_rms_mm=2.1, tcp_max_mm=4.4, worst_parameter="joint 6 (j6) theta",
                        worst_deviation=1.01, worst_unit="deg", warnings=7, seconds=14.0),
            BatchResult(f"{deep}-3/session.toml", str(root / "third"), f"{deep}-3/session.toml: speed: unknown key; "
                        "expected one of capture, markers, joints, validation, home, robot, tool, meta",
                        serial="SN-3", seconds=0.1, error_type="SessionError")]


def test_summary_html_has_readable_headings_and_its_status_first(tmp_path):
    from calibrate.arm.batch import SUMMARY_HTML_COLUMNS, summary_html_text

    page = summary_html_text(_long_batch(tmp_path), tmp_path)
    headings = re.findall(r"<th>([^<]*)</th>", page)
    assert headings == [heading for heading, _ in SUMMARY_HTML_COLUMNS]
    assert "TCP RMS [mm]" in headings and "time [s]" in headings
    assert not set(headings) & {c for c in SUMMARY_COLUMNS if "_" in c}                # no raw CSV names
    assert page.index("id='status'") < page.index("<table") and "data-status='failed'" in page   # a failed spec too
    assert "joint 2 (shoulder_lift_joint_with_a_long_name) alpha: 0.0123 deg" in page
    assert "href='morning_shift_capture/report.html'>morning_shift_capture</a>" in page


def test_summary_html_fits_a_1280_px_window(tmp_path):
    import subprocess

    from support import CHROMIUM_FLAGS

    from calibrate.arm.batch import summary_html_text

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium; .ci/run installs it)")
    page = summary_html_text(_long_batch(tmp_path), tmp_path).replace("</body>", (
        "<script>window.addEventListener('load', function () { document.body.setAttribute('data-width', "
        "document.documentElement.scrollWidth); });</script></body>"))
    (tmp_path / "summary.html").write_text(page)
    dom = subprocess.run([chromium, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1280,800",
                          "--virtual-time-budget=10000", "--hide-scrollbars", "--dump-dom",
                          (tmp_path / "summary.html").as_uri()], capture_output=True, text=True, timeout=120).stdout
    width = re.search(r'data-width="(\d+)"', dom)
    assert width, "the page's script did not run"
    assert int(width[1]) <= 1280


def test_a_batch_stopped_by_ctrl_c_says_so_in_its_summary(sessions, tmp_path, monkeypatch):
    """Ctrl-C during the second of three sessions: the KeyboardInterrupt goes on (the command exits 130), and the
    summary lists the first session as it finished and the other two as interrupted; its banner is not green and
    counts the sessions not finished (before, it read "OK: 1 of 1 sessions calibrated", the rest nowhere)."""
    import calibrate.arm.batch as batch

    real, calls = batch._one, []

    def stopped(*args, **kwargs):
        calls.append(args[0])
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(batch, "_one", stopped)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        calibrate_sessions([sessions["good"], sessions["broken"], sessions["good"]], out)
    rows = _rows(out / "summary.csv")
    assert [r["status"] for r in rows] == ["ok", "interrupted", "interrupted"]
    page = (out / "summary.html").read_text()
    assert "1 of 3 sessions calibrated, 2 not finished (the batch was interrupted)" in page
    assert "data-status='not judged'" in page.split("<h1>")[0]


def test_a_summary_of_a_batch_still_running_is_not_green(sessions, tmp_path):
    """Rewritten as each session finishes: with one of two finished and it ok, the page says one is missing and
    its banner is grey, so a batch killed outright (no Ctrl-C handler runs) is not read as complete."""
    from calibrate.arm.batch import summary_html_text

    out = tmp_path / "out"
    [done] = calibrate_sessions([sessions["good"]], out)
    assert not done.failed
    page = summary_html_text([done], out, total=2)
    assert "1 of 2 sessions calibrated, 1 not finished" in page
    assert "data-status='not judged'" in page.split("<h1>")[0]
    assert "not finished" not in summary_html_text([done], out, total=1)

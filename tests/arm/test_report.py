"""report.html / report.json: made from calibration.json alone, complete, and rendered by a real browser."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from click.testing import CliRunner
from support import CHROMIUM_FLAGS, simulated

from calibrate.arm.outputs import write_arm_outputs
from calibrate.arm.pipeline import calibrate_arm
from cli import main


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    directory = tmp_path_factory.mktemp("report")
    sim, session = simulated(directory / "session", "melfa_rv2a", seed=2, noise=0.5e-3, frames=200, validation_poses=8)
    return write_arm_outputs(calibrate_arm(session, captures=sim.captures), directory / "out")


def test_report_json_carries_every_number_the_html_shows(out):
    figures = json.loads((out / "report.json").read_text())
    page = (out / "report.html").read_text()
    assert figures["validation"]["poses"] == 8
    assert f"{figures['validation']['calibrated_mm']['rms']:.2f} mm" in page
    assert f"{figures['validation']['improvement_percent']:.0f}%" in page
    for row in figures["parameters"]:
        for key in ("a", "alpha", "d", "theta", "beta"):
            digits = 3 if key in ("a", "d") else 4
            assert f"{row[key]['calibrated']:.{digits}f}" in page
            assert f"{row[key]['nominal']:.{digits}f}" in page
            if row[key]["std"] is not None:
                assert f"&plusmn; {row[key]['std']:.{digits}f}" in page
    for fit in figures["fits"]:
        assert f"{fit['rms_mm']:.3f}" in page
    for value in figures["base_std"]["translation_mm"] + figures["tool_std_mm"]:
        assert f"{value:.3f}" in page
    for check in figures["forward_check_mm"]:
        assert f"{check['rms_mm']:.3f}" in page
    assert figures["parameters"][0]["d"]["status"] == "gauge"


def test_report_html_is_self_contained(out):
    page = (out / "report.html").read_text()
    assert not re.search(r"(src|href)=['\"](https?:|//|file:)", page)
    assert page.count("data:image/svg+xml;base64,") == 7  # six joints and the validation poses


def test_calibrate_report_rewrites_from_calibration_json_alone(out, tmp_path):
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(out / "calibration.json", alone / "calibration.json")
    result = CliRunner().invoke(main, ["report", str(alone)])
    assert result.exit_code == 0, result.output
    assert "validation: TCP RMS" in result.stdout
    assert json.loads((alone / "report.json").read_text()) == json.loads((out / "report.json").read_text())


def test_calibrate_report_refuses_a_folder_without_calibration(tmp_path):
    result = CliRunner().invoke(main, ["report", str(tmp_path)])
    assert result.exit_code == 1 and "calibration.json: no such file; expected the output folder of calibrate arm (run calibrate arm first)" in result.stderr


def test_report_opens_in_headless_chromium_with_every_picture(out, tmp_path):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium; .ci/run installs it)")
    url = (out / "report.html").as_uri()
    common = [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000"]
    dom = subprocess.run([*common, "--dump-dom", url], capture_output=True, text=True, timeout=120).stdout
    images = re.search(r'data-images="(\d+)"', dom)
    loaded = re.search(r'data-images-ok="(\d+)"', dom)
    assert images and loaded, "the page's load check did not run"
    assert int(images.group(1)) == 7 and int(loaded.group(1)) == 7
    shot = tmp_path / "report.png"
    subprocess.run([*common, "--window-size=1200,2400", f"--screenshot={shot}", url], capture_output=True, timeout=120)
    from PIL import Image

    picture = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert picture.shape == (2400, 1200)
    assert picture.std() > 20  # text, tables and plots, not a blank page


def test_a_failed_verdict_outranks_a_spec_not_judged_on_the_page(out):
    """The page's status is the worst of the verdict and the spec, failed worse than not judged: a failed
    calibration whose spec could not be judged (a TCP criterion without held-out poses) shows the red FAILED
    banner, not the grey NOT JUDGED one."""
    from calibrate.arm.report import report_dict, report_html
    from calibrate.io.html import worst

    assert worst("failed", "not judged") == "failed" and worst("not judged", "failed") == "failed"
    assert worst("suspect", "not judged") == "not judged" and worst("ok", None) == "not judged"
    document = json.loads((out / "calibration.json").read_text())
    document["verdict"] = dict(document["verdict"], status="failed", reasons=["a reason"])
    document["spec"] = {"name": "loose", "file": "loose.toml", "tcp_rms_m": 1.0}
    document.pop("validation", None)
    assert report_dict(document)["spec"]["result"] == "NOT JUDGED"       # the case this test is about
    page = report_html(document)
    banner = re.search(r"<div class='banner[^>]*data-status='([^']*)'", page)
    assert banner and banner.group(1) == "failed", page[:2000]
    assert "data-status='not judged'" not in page


def test_the_backlash_row_gives_the_play_and_the_half_of_it_the_joint_sits_off(out):
    """A joint of play b sits b/2 to the side its gravity torque pushes (calibrate.arm.compliance): the report's
    row says b and, as its largest deflection, b / 2 (a hand-made compliance entry: b = 40 mdeg)."""
    from calibrate.arm.report import report_html

    document = json.loads((out / "calibration.json").read_text())
    b = np.radians(0.040)
    document["compliance"] = {"rms_rigid_m": 2e-4, "rms_m": 1e-4, "joints": [],
                              "backlash": [{"joint": 2, "b_rad": b, "std": b / 20, "rms_without_m": 1.5e-4}]}
    page = report_html(document)
    row = re.search(r"backlash b = ([0-9.]+) mdeg</td><td>([0-9.]+) mdeg</td><td>([0-9.]+)</td>", page)
    assert row, page
    assert [float(v) for v in row.groups()] == [40.0, 2.0, 20.0]

"""calibrate simulate trial / calibrate track end to end: files, formats, the report, refusals."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from click.testing import CliRunner

from calibrate.errors import ModelError
from calibrate.hand.model import load_hand
from calibrate.hand.outputs import hand_dict
from calibrate.hand.pipeline import HandOptions, calibrate_hand
from calibrate.observe.track import track_trial
from calibrate.observe.track_model import read_track_model, track_model_from_document
from calibrate.io.c3d import read_c3d, write_c3d
from calibrate.io.capture import Capture
from calibrate.simulate.hand import HandSimulationOptions, session_of, simulate_hand, write_hand_session
from cli import main

OUTPUTS = ("angles.csv", "track.json", "report.html")


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """A simulated session on disk (hand.toml, flexion.c3d, truth.json), its hand.json (the thesis
    calibration: fast), and a trial with m1 and m3 periodically occluded."""
    root = tmp_path_factory.mktemp("track")
    sim = simulate_hand(load_hand(), np.random.default_rng(5), HandSimulationOptions(frames=600, cycles=3), seed=5)
    write_hand_session(sim, root / "session")
    calibration = calibrate_hand(session_of(sim, root / "session"), HandOptions(method="thesis"), capture=sim.capture)
    (root / "hand").mkdir()
    (root / "hand" / "hand.json").write_text(json.dumps(json.loads(json.dumps(hand_dict(calibration)))), encoding="utf-8")
    result = CliRunner().invoke(main, ["simulate", "trial", str(root / "session"), "-o", str(root / "trial"), "--duration",
                                       "4", "--occlusion", "m1m3", "--seed", "2"])
    assert result.exit_code == 0, result.output
    assert "wrote" in result.output and "240 frames at 60 Hz" in result.output
    return root


def test_simulate_trial_writes_the_trial_and_its_truth(folders):
    trial = folders / "trial"
    capture = read_c3d(trial / "trial.c3d")
    assert capture.n_frames == 240 and {"L", "R", "U", "I1", "I2", "I3"} <= set(capture.labels)
    assert {"V_I2", "V_I3", "V_I4"} <= {a.name for a in capture.analogs}
    hidden = np.isnan(capture.marker("I1")).any(axis=1)
    t = capture.times
    assert np.array_equal(hidden, (t % 1.0 >= 0.5) & (t % 1.0 < 0.75))         # m1: 250 ms in every second
    assert not np.isnan(capture.marker("I2")).any() and not np.isnan(capture.marker("L")).any()
    truth = json.loads((trial / "truth.json").read_text())
    assert len(truth["fingers"]["index"]["angles"]["values"]) == 240 and truth["options"]["occlusion"] == "m1m3"
    rows = list(csv.reader((trial / "truth_angles.csv").open()))
    assert rows[0][:3] == ["time", "thumb_theta1", "thumb_theta2"] and len(rows) == 241


@pytest.fixture(scope="module")
def tracked(folders):
    out = folders / "out"
    result = CliRunner().invoke(main, ["track", str(folders / "hand"), str(folders / "trial" / "trial.c3d"), "-o", str(out)])
    assert result.exit_code == 3, result.output   # its status is failed (a failed thesis calibration): written, exit 3
    assert "tracked 5 fingers over 240 frames (default filter" in result.output and "wrote" in result.output
    return out


def test_track_writes_the_contract_files(folders, tracked):
    out = tracked
    assert all((out / name).is_file() for name in OUTPUTS)
    rows = list(csv.reader((out / "angles.csv").open()))
    header = rows[0]
    assert header[:3] == ["time", "thumb_theta1", "thumb_theta1_std"] and len(header) == 1 + 5 * 8
    assert header[-2:] == ["little_theta4", "little_theta4_std"] and len(rows) == 241
    assert not any("nan" in cell.lower() for row in rows for cell in row)
    # degrees, frame by frame against the truth (a thesis calibration: biased by degrees, but it follows)
    truth = list(csv.reader((folders / "trial" / "truth_angles.csv").open()))
    ours = np.array([float(r[header.index("index_theta3")]) for r in rows[1:]])
    true = np.array([float(r[truth[0].index("index_theta3")]) for r in truth[1:]])
    slope, _ = np.polyfit(true, ours, 1)
    assert np.corrcoef(true, ours)[0, 1] > 0.99 and 0.8 < slope < 1.25 and np.ptp(ours) > 20
    document = json.loads((out / "track.json").read_text())
    assert document["format"] == 1 and document["kind"] == "track" and document["method"] == "default"
    assert document["fingers"] == ["thumb", "index", "medium", "ring", "little"]
    index = document["index"]
    assert np.array(index["angles"]["values"], dtype=float).shape == (240, 4) and index["angles"]["meas_unit"] == "deg"
    assert np.array(index["base"]["values"]).shape == (4, 4) and index["dh"]["meas_unit"] == "mm"
    assert index["occlusion"]["runs"]["m1"][0] == [30, 44] and index["occlusion"]["runs"]["m2"] == []
    assert len(document["hand_position"]["values"]) == 240 and document["hand_orientation"]["meas_unit"] == "deg"
    assert document["dorsum"]["predicted"] == [] and 0.5 < index["innovations"]["markers"]["nis"] < 3
    html = (out / "report.html").read_text()
    assert html.count("data:image/svg+xml;base64,") == 5 and "Innovations" in html     # a picture per finger
    assert html.index("id='status'") < html.index("<h1>")                               # the status heads the page


def test_the_track_status_follows_what_track_json_holds(tracked):
    """ok, suspect, failed from the frames tracked, the dorsum predicted, the NIS and the calibration's verdict;
    the report's banner and calibrate track's last lines say the same."""
    from calibrate.observe import track_outputs as to

    document = json.loads((tracked / "track.json").read_text())
    status, reasons = to.track_status(document)
    # the fixture's calibration is the thesis method's, which fails on the thumb: the track says so
    assert status == "failed" and reasons[0].startswith("the calibration this track used failed its checks")
    assert "data-status='failed'" in (tracked / "report.html").read_text()
    document["warnings"] = [w for w in document["warnings"] if not w.startswith("the calibration's verdict")]
    for name in document["fingers"]:
        for what in ("markers", "glove"):
            document[name]["innovations"][what]["nis"] = 1.0
        document[name]["limited_frames"] = 0
    assert to.track_status(document) == ("ok", [])
    n = len(document["time"]["values"])

    def tracked_share(share):
        """The status with the index finger's angles left empty in the first 1 - share of the frames."""
        changed = json.loads(json.dumps(document))
        for k in range(int(round((1 - share) * n))):
            changed["index"]["angles"]["values"][k] = [None] * 4
        return to.track_status(changed)

    assert tracked_share(0.5 * (to.TRACKED_FAILED + to.TRACKED_SUSPECT))[0] == "suspect"
    status, reasons = tracked_share(to.TRACKED_FAILED - 0.05)
    assert status == "failed" and len(reasons) == 1 and reasons[0].startswith("finger 'index': angles in")
    document["index"]["innovations"]["markers"]["nis"] = to.NIS_SUSPECT[1] * 1.5
    assert to.track_status(document)[0] == "suspect"
    document["index"]["innovations"]["markers"]["nis"] = to.NIS_FAILED * 1.5
    assert to.track_status(document)[0] == "failed"
    document["index"]["innovations"]["markers"]["nis"] = 1.0
    document["dorsum"]["predicted"] = [[0, int(n * to.PREDICTED_SUSPECT) + 2]]
    assert to.track_status(document)[0] == "suspect"
    document["dorsum"]["predicted"] = [[0, int(n * to.PREDICTED_FAILED) + 2]]
    assert to.track_status(document)[0] == "failed"
    page = to.track_report_html(document)
    assert "FAILED: do not use these angles" in page and "the dorsum pose is predicted" in page


def test_calibrate_track_ends_with_its_status(folders, tmp_path):
    result = CliRunner().invoke(main, ["track", str(folders / "hand"), str(folders / "trial" / "trial.c3d"), "-o",
                                       str(tmp_path / "out")])
    lines = result.output.strip().splitlines()
    status = [k for k, line in enumerate(lines) if line.startswith("status: ")]
    assert status and lines[status[0]] == "status: failed" and lines[status[0] - 1].startswith("wrote ")
    assert all(line.startswith("  ") for line in lines[status[0] + 1:]) and len(lines) > status[0] + 1
    assert result.exit_code == 3   # failed: written for inspection, not acceptable
    quiet = CliRunner().invoke(main, ["track", str(folders / "hand"), str(folders / "trial" / "trial.c3d"), "-o",
                                      str(tmp_path / "quiet"), "--quiet"])
    assert quiet.exit_code == 3 and quiet.stdout == "" and "the track failed its checks" in quiet.stderr
    assert [line for line in quiet.stderr.splitlines() if line.startswith("  ")] == lines[status[0] + 1:]


def test_track_refusals_leave_earlier_outputs_untouched(folders, tracked, tmp_path):
    runner = CliRunner()
    hand, trial = str(folders / "hand"), str(folders / "trial" / "trial.c3d")
    before = {name: (tracked / name).read_bytes() for name in OUTPUTS}
    result = runner.invoke(main, ["track", hand, trial, "-o", str(tracked), "--method", "thesis", "--smooth"])
    assert result.exit_code == 2 and "--smooth applies to --method default" in result.output
    # a trial without one of the calibrated glove channels: one line, exit 1
    capture = read_c3d(trial)
    lacking = Capture(labels=capture.labels, positions=capture.positions, rate=capture.rate,
                      analogs=tuple(a for a in capture.analogs if a.name != "V_M4"))
    write_c3d(lacking, tmp_path / "lacking.c3d")
    result = runner.invoke(main, ["track", hand, str(tmp_path / "lacking.c3d"), "-o", str(tracked)])
    assert result.exit_code == 1 and "Traceback" not in result.output and len(result.output.strip().splitlines()) == 1
    assert "lacks calibrated glove channels" in result.output and "finger 'medium' joint 4 'V_M4'" in result.output
    result = runner.invoke(main, ["track", str(tmp_path), trial, "-o", str(tracked)])
    assert result.exit_code == 1 and "hand.json: no such file" in result.output
    assert {name: (tracked / name).read_bytes() for name in OUTPUTS} == before


def test_hand_json_is_read_back_as_the_calibration(folders):
    model = read_track_model(folders / "hand")
    document = json.loads((folders / "hand" / "hand.json").read_text())
    index = next(tf for tf in model.fingers if tf.finger.name == "index")
    assert index.finger.labels == ("I1", "I2", "I3") and model.dorsum_labels == ("L", "R", "U")
    assert np.allclose(index.finger.lengths * 1e3, document["index"]["dh"]["values"], atol=1e-9)
    curve = index.sensors[1]
    sensor = document["index"]["sensors"][1]
    v = np.linspace(*sensor["voltage_range_v"], 5)
    powers = np.polynomial.polynomial.polyval(v, sensor["coefficients"])       # the curve in powers of the voltage
    assert curve.channel == "V_I3" and np.allclose(np.degrees(curve.angle(v)), powers, atol=1e-6)
    assert model.marker_noise == pytest.approx(document["fit"]["noise_mm"] * 1e-3) and len(model.source_sha256) == 64
    del document["index"]["markers"]["labels"]
    with pytest.raises(ModelError, match="no 'index.markers.labels'"):
        track_model_from_document(document, folders / "hand" / "hand.json")


def test_hand_json_band_and_verdict_reach_the_tracker(folders):
    """hand.json's hysteresis_deg (a sensor's band) and verdict are read; a failed verdict is warned about."""
    document = json.loads((folders / "hand" / "hand.json").read_text())
    document["index"]["sensors"][1]["hysteresis_deg"] = 4.0
    document["verdict"] = {"status": "failed", "reasons": ["finger 'index': a2 is 3 mm off"]}
    model = track_model_from_document(document, folders / "hand" / "hand.json")
    index = next(tf for tf in model.fingers if tf.finger.name == "index")
    assert index.sensors[1].hysteresis == pytest.approx(np.radians(4.0)) and index.sensors[0].hysteresis == 0.0
    assert model.verdict == "failed" and model.verdict_reasons == ("finger 'index': a2 is 3 mm off",)
    result = track_trial(model, read_c3d(folders / "trial" / "trial.c3d"))
    assert any("verdict is 'failed' (finger 'index': a2 is 3 mm off)" in w for w in result.warnings)
    del document["verdict"]
    assert track_model_from_document(document, folders / "hand" / "hand.json").verdict is None
    document["index"]["sensors"][1]["hysteresis_deg"] = "wide"
    with pytest.raises(ModelError, match="a sensor curve needs"):
        track_model_from_document(document, folders / "hand" / "hand.json")


@pytest.mark.parametrize("change, message", [
    (lambda d: d["fit"].update(noise_mm=[1, 2]), r"'fit.noise_mm' must be the marker noise.*found \[1, 2\]"),
    (lambda d: d["fit"].update(noise_mm=None), r"'fit.noise_mm' must be the marker noise.*found None"),
    (lambda d: d["fit"].update(noise_mm=-0.5), r"'fit.noise_mm' must be .* in \[0, 100\), found -0.5"),
    (lambda d: d["index"]["sensors"][0].update(voltage_noise_v=1e308), r"sensor 'V_I2': expected voltage_noise_v from 0"),
    (lambda d: d["index"]["sensors"][0].update(hysteresis_deg=200.0), r"a hysteresis band below 90 deg, found .* 200 deg"),
    (lambda d: d["index"]["sensors"][0]["scaled"].update(coefficients_deg=[1e308, 1e308]),
     r"sensor 'V_I2': its curve gives angles beyond 360 deg"),
    (lambda d: d["index"]["sensors"][0]["scaled"].update(centre_v=float("inf")), r"sensor 'V_I2' has no usable curve"),
    # the independent review of issue 31: right types, no calibration's meaning
    (lambda d: d["index"]["dh"].update(values=[-45, 25, 20]), r"'index.dh.values' \[-45.0, 25.0, 20.0\] mm; expected"),
    (lambda d: d["index"]["dh"].update(values=[1e6, 25, 20]), r"'index.dh.values' .*expected phalanx lengths in \(0, 300\]"),
    (lambda d: d["index"]["dh"].update(meas_unit="furlong"), r"'index.dh.meas_unit' is 'furlong'; expected 'mm'"),
    (lambda d: d["index"]["base"].update(tr_meas_unit="parsec"), r"'index.base.tr_meas_unit' is 'parsec'"),
    (lambda d: d["index"]["markers"].update(meas_unit="m"), r"'index.markers.meas_unit' is 'm'"),
    (lambda d: d["index"]["base"]["values"].__setitem__(3, [1, 1, 1, 1]), r"'index.base.values' is not a rigid transform"),
    (lambda d: d["index"]["dh"].update(std=[-1, 0.1, 0.1]), r"'index.dh.std' is \[-1, 0.1, 0.1\]"),
    (lambda d: d["index"]["sensors"][0].update(joint=9), r"'index.sensors\[0\]' must be joint 2's curve"),
    (lambda d: d["index"]["sensors"][0].update(voltage_range_v=[2.0, 1.0]), r"over an increasing voltage range"),
    (lambda d: d["index"]["markers"]["values"].__setitem__(0, [-1e9, -8, 0]), r"'index.markers.values' lie beyond 300"),
    (lambda d: d.update(fingers=["index", "index"]), r"'fingers' names \['index'\] twice"),
])
def test_a_damaged_hand_json_is_refused_naming_the_key(folders, change, message):
    """Values of the right type but no calibration's (a list for a number, an infinite noise, a curve
    that overflows) are refused when hand.json is read, not turned into NaN or overflows by the filter."""
    document = json.loads((folders / "hand" / "hand.json").read_text())
    change(document)
    with pytest.raises(ModelError, match=message):
        track_model_from_document(document, folders / "hand" / "hand.json")


def test_track_on_a_cp1252_stdout_spells_symbols_in_ascii(folders, tmp_path):
    """A failed verdict's reasons (with ±, → and Δ) reach the summary; on a cp1252 stdout (a Windows
    console, some CI logs) they are spelled in ASCII instead of ending the run in a UnicodeEncodeError."""
    import os
    import subprocess
    import sys

    from conftest import REPO

    document = json.loads((folders / "hand" / "hand.json").read_text())
    document["verdict"] = {"status": "failed", "reasons": ["finger 'index': a2 3.0 ± 0.2 mm off → Δ"]}
    (tmp_path / "hand").mkdir()
    (tmp_path / "hand" / "hand.json").write_text(json.dumps(document), encoding="utf-8")
    result = subprocess.run([sys.executable, "-m", "calibrate", "track", str(tmp_path / "hand"),
                             str(folders / "trial" / "trial.c3d"), "-o", str(tmp_path / "out")], cwd=REPO,
                            env=dict(os.environ, PYTHONIOENCODING="cp1252"), capture_output=True)
    assert result.returncode == 3, result.stderr.decode("cp1252")   # a failed calibration: the track is failed
    assert "Traceback" not in result.stderr.decode("cp1252")
    assert "(finger 'index': a2 3.0 +- 0.2 mm off -> d)" in result.stdout.decode("cp1252")

"""The arm pipeline on tables, stops, sweeps that start anywhere and coupled readings (issue 12, sweeps side).

The real data sets of ../shared/realdata calibrate from the declaration blocks of docs/sessions.md (the
data files are linked into a temporary folder, never copied); a simulated laser-tracker circle
point analysis of a FANUC-type arm (stops in random order, none at home, J3's reading coupled to
J2) is built here from the simulator's true chain, independently of the pipeline, and judged
against the session-level Cramér-Rao bound.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from support import load_bench, readme_block, simulated

from calibrate.arm.pipeline import calibrate_arm
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import chain_from_dh
from calibrate.simulate.bounds import session_model_bound
from calibrate.simulate.tracker import write_tracker_session


def _session(folder, block: str, files, robot_files=()):
    for path in files:
        (folder / path.name).symlink_to(path)
    for name, text in robot_files:
        (folder / name).write_text(text)
    (folder / "session.toml").write_text(block)
    return load_arm_session(folder, allow_outside=True)


def test_sscanss_table_calibrates_within_the_authors_model_error(realdata, tmp_path):
    session = _session(tmp_path, readme_block("# session.toml of sscanss_table"), [realdata / "sscanss_table/table.txt"],
                       [("sscanss_table.toml", readme_block("# sscanss_table.toml"))])
    cal = calibrate_arm(session)
    assert cal.verdict.status != "failed", cal.verdict.reasons
    # the stages' structure beyond their own fits is 0.04-0.06 mm per sweep (issue 29): suspect at the default
    # tolerance 0, ok with --tolerance-mm 0.1 (the summary still measures it), suspect again below it
    from calibrate.arm.pipeline import ArmOptions
    from calibrate.arm.verdict import beyond_model

    assert cal.verdict.status == "suspect" and all("noise ratio" in r for r in cal.verdict.reasons)
    assert calibrate_arm(session, ArmOptions(tolerance=0.1e-3)).verdict.status == "ok"
    assert calibrate_arm(session, ArmOptions(tolerance=0.03e-3)).verdict.status == "suspect"
    excess = beyond_model(cal.residuals)
    assert excess is not None and 0.02e-3 < excess["rms_m"] < 0.1e-3
    assert not any("opposite to the nominal" in r for r in cal.verdict.reasons)
    # SScanSS-2's figure: per stop, the distance between the measured point and the model driven by
    # the stop's reading (the other axes at home); averaged over all 44 stops of the four axes
    raw = np.loadtxt(realdata / "sscanss_table/table.txt", usecols=(0, 1, 2, 3, 4))
    distances = []
    for axis in range(1, 5):
        rows = raw[raw[:, 0] == axis]
        q = np.tile(session.home, (len(rows), 1))
        q[:, axis - 1] = np.radians(rows[:, 4]) if axis == 2 else rows[:, 4] * 1e-3
        distances.append(np.linalg.norm(cal.tool_positions(q) - rows[:, 1:4] * 1e-3, axis=1))
    distances = np.concatenate(distances)
    assert distances.size == 44
    assert distances.mean() <= 0.102e-3          # measured: 0.067 mm
    # the rotary stage: one full turn (-180 .. 180 deg, the first and last stop one angle), about the vertical
    assert cal.axes[1].arc == pytest.approx(2 * math.pi, abs=math.radians(0.2))
    assert abs(cal.axes[1].direction[2]) > 0.9999
    # the stages' travel in mm (the declaration's length_unit): z 500 mm, y and x 400 mm
    assert [round(cal.axes[k].arc * 1e3) for k in (0, 2, 3)] == [500, 400, 400]


SAWYER_NOMINAL = {"a": [0.081, 0, 0, 0, 0, 0, 0], "alpha": [-90, 90, -90, 90, -90, 90, 0],
                  "d": [0.317, 0.1925, 0.4, -0.1685, 0.4, 0.1363, 0.13375]}  # SOURCES.md, their smp_sawyer.m


@pytest.mark.parametrize("line, joint", [(5, 1), (40, 4)])
def test_a_stop_reading_off_by_digits_fails_naming_its_own_sweep(realdata, tmp_path, line, joint):
    """One SScanSS stop's reading written 5000 mm (for 200 or -0.001 mm): the calibration is failed, and its first
    reason names that stop's sweep, whose own fit the reading breaks (1.4 m RMS), where before every reason named
    the other sweeps, which the model then missed by 0.1 m."""
    from click.testing import CliRunner

    from cli import main

    folder = tmp_path / "s"
    folder.mkdir()
    lines = (realdata / "sscanss_table" / "table.txt").read_text().split("\n")
    cells = lines[line - 1].split("\t")
    assert cells[0] == str(joint) and cells[5] == "prismatic"
    cells[4] = "5000"
    lines[line - 1] = "\t".join(cells)
    (folder / "table.txt").write_text("\n".join(lines))
    (folder / "session.toml").write_text(readme_block("# session.toml of sscanss_table"))
    (folder / "sscanss_table.toml").write_text(readme_block("# sscanss_table.toml"))
    result = CliRunner().invoke(main, ["arm", str(folder), "-o", str(tmp_path / "out")])
    assert result.exit_code == 3, result.output
    reasons = json.loads((tmp_path / "out" / "calibration.json").read_text())["verdict"]["reasons"]
    assert re.match(rf"sweep of joint {joint} \(table\.txt\): its own fit leaves [0-9.]+ mm RMS over 11 samples, "
                    r"beyond any marker noise \(10 mm\): a reading or a marker position of this sweep is implausible",
                    reasons[0]), reasons
    assert not any("its own fit leaves" in r for r in reasons[1:])


def test_sawyer_sweeps_calibrate_without_readings_or_home_frame(realdata, tmp_path):
    session = _session(tmp_path, readme_block("# session.toml of sawyer_sweeps"),
                       sorted((realdata / "sawyer_sweeps").glob("j*.csv")))
    assert len(session.sweeps) == 7 and all(s.table is not None for s in session.sweeps)
    cal = calibrate_arm(session)
    assert cal.verdict.status != "failed", cal.verdict.reasons
    assert cal.refinement is not None and cal.refinement.rms < 0.2e-3
    # what physics fixes: the twists between consecutive axes (a cobot's axes are built at right
    # angles), the link offsets along them and a1; the logged points are the robot's own kinematics
    # (alpha6: 89.81 deg when the refinement stopped at 8 rounds with its tests skipped, 89.79 with them run to the
    # end, 25 rounds, nine offsets freed: no sweep of this log starts at the common home, SOURCES.md says)
    for j, row in enumerate(cal.rows[:-1]):
        assert math.degrees(row.alpha) == pytest.approx(SAWYER_NOMINAL["alpha"][j], abs=0.25)
        assert row.a == pytest.approx(SAWYER_NOMINAL["a"][j], abs=2e-3)
        if cal.status[j]["d"] == "identified":
            assert row.d == pytest.approx(SAWYER_NOMINAL["d"][j], abs=2e-3)
    for r in cal.residuals:
        assert r.model_rms < 0.2e-3 and r.readings == "ends"


# --- a simulated tracker CPA of a FANUC-type arm ------------------------------------------------------------------

NOISE = 0.02e-3


def _tracker_session(folder, seed: int, **kwargs):
    """A tracker CPA written by the simulator (:func:`calibrate.simulate.write_tracker_session`), loaded."""
    written = write_tracker_session(folder, np.random.default_rng(seed), noise=NOISE, **kwargs)
    return load_arm_session(folder), written.sim, written.configurations


def _tcp_error(cal, sim, configurations) -> float:
    truth = chain_from_dh(sim.true_chain.dh, tool_point=sim.true_chain.dh_tool)
    measured = (sim.base @ truth.tool_pose(configurations))[:, :3, 3]
    return float(np.sqrt(((cal.tool_positions(configurations) - measured) ** 2).sum(axis=1).mean()))


def _errors_and_bound(folder, seed: int, **kwargs):
    """One seeded tracker session calibrated: (TCP RMS error, session bound's TCP RMS), m, over 200 test poses."""
    from calibrate.io.reader import read_capture

    session, sim, configurations = _tracker_session(folder, seed, **kwargs)
    cal = calibrate_arm(session)
    assert cal.verdict.status == "ok", (seed, cal.verdict.reasons)
    test = sim.true_chain.random_configurations(200, np.random.default_rng(7))
    captures = {sim.sweep_file(j): read_capture(s.source) for j, s in enumerate(session.sweeps)}
    bound = session_model_bound(sim, NOISE, test, captures, sweep_configurations=configurations)
    return _tcp_error(cal, sim, test), bound.tcp_rms_std, session, cal, configurations


def test_tracker_cpa_with_coupled_readings_reaches_the_session_bound(tmp_path):
    """Over six seeds, the TCP RMS within 1.25 times the bound's (measured 1.06 over seeds 1-8; per seed 0.46-1.31)."""
    errors, bounds = [], []
    for seed in range(1, 7):
        folder = tmp_path / f"s{seed}"
        folder.mkdir()
        error, bound, session, cal, _ = _errors_and_bound(folder, seed)
        errors.append(error)
        bounds.append(bound)
        assert error <= 2.0 * bound, (seed, error, bound)
    assert session.coupling is not None and session.sweeps[1].table is not None
    assert any("joint(s) 3 move with it (through the coupling)" in w for w in cal.warnings)   # J2's sweep: no circle, started from the nominal
    from calibrate.arm.coupled import physical_session

    assert physical_session(session).home == pytest.approx(cal.session.home, abs=1e-15)
    assert math.sqrt(np.mean(np.square(errors))) <= 1.25 * math.sqrt(np.mean(np.square(bounds)))


def test_continuous_joint_readings_may_wrap(tmp_path):
    from calibrate.io.reader import read_capture

    errors, bounds = [], []
    for seed in range(1, 5):
        folder = tmp_path / f"s{seed}"
        folder.mkdir()
        error, bound, session, cal, configurations = _errors_and_bound(folder, seed, wrap=True)
        written = np.degrees(read_capture(session.sweeps[5].source).analog("q6").samples)
        assert written.max() > 150 and written.min() < -150          # the stops straddle the controller's wrap
        physical = configurations[5][:, 5]                             # the true turn from the first to the last stop
        assert cal.axes[5].arc == pytest.approx(abs(physical[-1] - physical[0]), abs=math.radians(0.05))
        errors.append(error)
        bounds.append(bound)
    assert math.sqrt(np.mean(np.square(errors))) <= 1.25 * math.sqrt(np.mean(np.square(bounds)))


def test_a_declared_coupling_ratio_is_identified_from_the_stops(tmp_path):
    """True J3/J2 ratio 1.006, declared 1 with identify: the stops of J2's sweep determine it."""
    session, sim, configurations = _tracker_session(tmp_path, 3, ratio=1.006, identify=True)
    assert session.coupling.identify == ((2, 1),) and session.coupling.matrix[2, 1] == 1.0
    cal = calibrate_arm(session)
    found = [w for w in cal.warnings if w.startswith("coupling: entry (3, 2) identified")]
    assert found, cal.warnings
    value, std = map(float, re.search(r"identified as ([\d.]+) ± ([\d.]+)", found[0]).groups())
    assert 0 < std < 1e-3 and abs(value - 1.006) < 4 * std
    assert cal.session.coupling.matrix[2, 1] == pytest.approx(value, abs=1e-5)
    assert cal.verdict.status == "ok", cal.verdict.reasons
    # the same data with the ratio kept at its wrong declared value: the verdict refuses the model
    folder = tmp_path / "fixed"
    folder.mkdir()
    session, _, _ = _tracker_session(folder, 3, ratio=1.006)
    wrong = calibrate_arm(session)                              # measured: 2.8 mm TCP error
    # not a wrong session but a model that lacks a term (issue 29: kept samples, the structure named): suspect,
    # naming J2's sweep, which the ratio bends by a millimetre
    assert wrong.verdict.status == "suspect", wrong.verdict.reasons
    assert any(r.startswith("sweep of joint 2") and "a structure the model does not include" in r and
               "coupling ratio" in r for r in wrong.verdict.reasons), wrong.verdict.reasons


def test_tracker_bench_quick_catches_every_fault(tmp_path, capsys):
    """bench/tracker_cpa.py --quick runs; a swapped pair of stops and a reading 10 deg off never pass as ok."""
    import json

    bench = load_bench("tracker_cpa")
    assert bench.main(["--quick", "--json", str(tmp_path / "cpa.json")]) == 0
    assert "RMS TCP error over RMS bound" in capsys.readouterr().out
    rows = json.loads((tmp_path / "cpa.json").read_text())["rows"]
    verdicts = {(r["case"], r["seed"]): r["verdict"] for r in rows}
    assert len(verdicts) == 8
    assert all(verdicts[(case, seed)] in ("suspect", "failed", "error") for case in ("swap", "reading") for seed in (1, 2))
    # a stop left out is no fault of the result: still ok, and as accurate
    assert all(r["verdict"] == "ok" and r["ratio"] < 2.0 for r in rows if r["case"] in ("clean", "missing"))



def test_a_reading_coupled_to_an_earlier_joint_is_refused(tmp_path):
    from calibrate.errors import SessionError

    _tracker_session(tmp_path, 1)
    text = (tmp_path / "session.toml").read_text()
    # a reading that moves an earlier joint: every marker turns about two axes
    earlier = np.eye(6)
    earlier[1, 2] = 1.0
    (tmp_path / "session.toml").write_text(text + f"\n[coupling]\nmatrix = {earlier.tolist()}\n")
    with pytest.raises(SessionError, match=r"sweep of joint 3 .*the earlier joint\(s\) 2 move with it \(through the coupling\)"):
        calibrate_arm(load_arm_session(tmp_path))


@pytest.mark.parametrize("readings", ["every", "compensated"])
def test_tracker_cpa_with_every_reading_per_stop(tmp_path, readings):
    """A tracker table with every joint's reading per stop (issue 29): the configurations are the readings.

    "every": J3's reading held while J2 turns (the forearm turns with J2 through the coupling);
    "compensated": J3's reading changes with J2's so that the forearm keeps its angle (before, the
    pipeline took every other joint at home, left most of J2's stops out as outliers and failed).
    """
    errors, bounds = [], []
    for seed in (1, 2, 3):
        folder = tmp_path / f"s{seed}"
        folder.mkdir()
        written = write_tracker_session(folder, np.random.default_rng(seed), noise=NOISE, readings=readings)
        text = (folder / "session.toml").read_text()
        assert "[tables.tracker.readings]" in text and '[coupling]' not in text   # the robot file's coupling
        session = load_arm_session(folder)
        cal = calibrate_arm(session)
        assert cal.verdict.status == "ok", (readings, seed, cal.verdict.reasons)
        assert all(r.rejected == 0 for r in cal.residuals), [r.rejected for r in cal.residuals]
        assert all(math.isfinite(r.model_rms) for r in cal.residuals)
        if readings == "every":
            assert any("joint(s) 3 move with it (through the coupling)" in w for w in cal.warnings)
        else:   # the forearm kept its angle: J2's reflectors trace circles about axis 2 alone
            assert cal.axes[1].markers
        from calibrate.io.reader import read_capture

        test = written.sim.true_chain.random_configurations(200, np.random.default_rng(7))
        captures = {written.sim.sweep_file(j): read_capture(s.source) for j, s in enumerate(session.sweeps)}
        bound = session_model_bound(written.sim, NOISE, test, captures, sweep_configurations=written.configurations)
        errors.append(_tcp_error(cal, written.sim, test))
        bounds.append(bound.tcp_rms_std)
    assert math.sqrt(np.mean(np.square(errors))) <= 1.5 * math.sqrt(np.mean(np.square(bounds))), (errors, bounds)


def test_a_tracker_session_reports_a_cross_validated_tcp_error(tmp_path):
    """Issue 29: a stop session's in-sample TCP residual is what the fit made small; 10-fold over its 36 stops
    predicts each left-out stop's reflector from its readings. At 0.02 mm noise per coordinate (0.035 mm 3D) the
    cross-validated RMS lies above the in-sample one and within 1.6 x the 3D noise; a continuous sweep session
    (whose frames are no independent configurations) reports none."""
    write_tracker_session(tmp_path, np.random.default_rng(2), noise=NOISE, readings="every")
    cal = calibrate_arm(load_arm_session(tmp_path))
    cv = cal.cross_validation
    assert cv is not None and cv.configurations == 36 and cv.folds == 10 and cv.marker == "TCP"
    noise_3d = math.sqrt(3.0) * NOISE
    assert cv.in_sample_rms < cv.rms < 1.6 * noise_3d and cv.maximum >= cv.rms
    assert 0.7 * noise_3d < cv.in_sample_rms < noise_3d
    from calibrate.arm.outputs import calibration_dict

    assert calibration_dict(cal)["cross_validation"]["tcp_rms_m"] == cv.rms
    sim, session = simulated(tmp_path / "sweeps", "ur5", 1, noise=0.3e-3, readings=True)
    assert calibrate_arm(session).cross_validation is None

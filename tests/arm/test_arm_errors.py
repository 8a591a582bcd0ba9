"""Bad arm sessions: a clear error naming sweep, file and marker, exit 1, and OUT left as it was."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest
from click.testing import CliRunner
from support import simulated

from calibrate.io.c3d import read_c3d, write_c3d
from calibrate.io.capture import Capture
from cli import main


@pytest.fixture(scope="module")
def _good_calibration(tmp_path_factory):
    """One good calibration for the whole module (each test gets its own copy of the folder)."""
    folder = tmp_path_factory.mktemp("good")
    simulated(folder / "good", "melfa_rv2a", seed=0, noise=0.5e-3, frames=200)
    out = folder / "out"
    result = CliRunner().invoke(main, ["arm", str(folder / "good"), "-o", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture
def good_out(_good_calibration, tmp_path):
    """An OUT folder holding a good calibration, and a snapshot of its bytes."""
    out = tmp_path / "out"
    shutil.copytree(_good_calibration, out)
    return out, {p.name: p.read_bytes() for p in out.iterdir()}


def _fails(session_dir, out_and_snapshot, *messages):
    out, snapshot = out_and_snapshot
    result = CliRunner().invoke(main, ["arm", str(session_dir), "-o", str(out)])
    assert result.exit_code == 1, result.output
    for message in messages:
        assert message in result.stderr, result.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == snapshot
    assert not [p for p in out.parent.iterdir() if ".staging." in p.name]


def _replace(session_dir, name, change):
    capture = read_c3d(session_dir / name)
    positions = change(capture.positions.copy())
    write_c3d(Capture(labels=capture.labels, positions=positions, rate=capture.rate), session_dir / name)


def test_sweep_whose_joint_does_not_move(tmp_path, good_out):
    sim, _ = simulated(tmp_path / "s", "melfa_rv2a", seed=1, noise=0.5e-3, frames=200)
    _replace(tmp_path / "s", "joint3.c3d", lambda p: np.repeat(p[:1], len(p), axis=0) + 1e-4 * np.random.default_rng(0).normal(size=p.shape))
    _fails(tmp_path / "s", good_out, "sweep of joint 3 (joint3.c3d): no marker moves")


def test_sweep_with_all_samples_missing(tmp_path, good_out):
    simulated(tmp_path / "s", "melfa_rv2a", seed=1, noise=0.5e-3, frames=200)
    _replace(tmp_path / "s", "joint2.c3d", lambda p: np.full_like(p, np.nan))
    _fails(tmp_path / "s", good_out, "sweep of joint 2 (joint2.c3d): none of its 200 frames show a marker")


def test_sweep_with_two_frames_seen(tmp_path, good_out):
    """Two frames cannot show a turn: the message says how many frames there are, not that nothing moves."""
    simulated(tmp_path / "s", "melfa_rv2a", seed=1, noise=0.5e-3, frames=200)

    def two_seen(p):
        p[2:] = np.nan
        return p

    _replace(tmp_path / "s", "joint4.c3d", two_seen)
    _fails(tmp_path / "s", good_out, "sweep of joint 4 (joint4.c3d): only 2 of its 200 frames show a marker")


def test_arc_under_a_few_degrees(tmp_path, good_out):
    from calibrate.kinematics.chain import load_model
    from calibrate.simulate.arm import (
        ArmSimulationOptions,
        default_sweep_ends,
        simulate_arm,
        write_arm_session,
    )

    nominal = load_model("melfa_rv2a")
    ends = default_sweep_ends(nominal, nominal.home, math.radians(170))
    ends[4] = nominal.home[4] + math.radians(2.0)   # joint 5 turns 2 deg, and the session says so
    sim = simulate_arm(nominal, np.random.default_rng(1), robot="melfa_rv2a", sweep_ends=ends,
                       options=ArmSimulationOptions(noise=0.0, frames=200))
    write_arm_session(sim, tmp_path / "s")
    assert "end = -4.0" in (tmp_path / "s" / "session.toml").read_text()
    _fails(tmp_path / "s", good_out, "sweep of joint 5 (joint5.c3d): the markers turned 2.00 deg", "at least 3 deg")


def test_markers_on_the_axis(tmp_path, good_out):
    simulated(tmp_path / "s", "melfa_rv2a", seed=1, noise=0.0, frames=200, marker_radius=(0.0005, 0.001), tcp_marker=False)
    _fails(tmp_path / "s", good_out, "within", "mm of the axis (marker on the axis?)")


def test_too_few_valid_samples(tmp_path, good_out):
    simulated(tmp_path / "s", "melfa_rv2a", seed=1, noise=0.5e-3, frames=15)
    _fails(tmp_path / "s", good_out, "sweep of joint 1 (joint1.c3d): only 15 frames show a moving marker; at least 20 are needed")


def test_heavy_dropout_is_still_calibrated(tmp_path):
    """85% of samples missing: noise comes from the capture's other markers; the assignment holds, and the
    TCP error grows about as the square root of the samples lost (sqrt(1 / 0.15) = 2.6), not more."""
    from support import tcp_rms

    from calibrate.arm.pipeline import calibrate_arm
    from calibrate.simulate.arm import with_faults

    sim, session = simulated(tmp_path, "melfa_rv2a", seed=1, noise=0.5e-3, frames=600)
    sparse = with_faults(sim, np.random.default_rng(5), dropout=0.85)
    clean = calibrate_arm(session, captures=sim.captures)
    calibration = calibrate_arm(session, captures=sparse.captures)
    assert calibration.marker_links == sim.marker_links
    assert calibration.verdict.status != "failed", calibration.verdict.reasons
    assert tcp_rms(sparse, calibration) < 4.0 * tcp_rms(sim, clean)


def test_readings_that_disagree_with_the_motion(tmp_path, good_out):
    simulated(tmp_path / "s", "melfa_rv2a", seed=1, noise=0.5e-3, frames=200)
    text = (tmp_path / "s" / "session.toml").read_text().replace("end = 125.0", "end = 60.0")
    (tmp_path / "s" / "session.toml").write_text(text)
    _fails(tmp_path / "s", good_out, "sweep of joint 1 (joint1.c3d): the readings say the joint turned 101.0 deg but the markers turned")
    # the markers' arc is the true one, 166 deg (home -41, end 125), within the noise
    message = CliRunner().invoke(main, ["arm", str(tmp_path / "s"), "-o", str(tmp_path / "x")]).stderr
    turned = float(message.split("the markers turned ")[1].split(" deg")[0])
    assert turned == pytest.approx(166.0, abs=0.3)


def test_two_sweeps_of_the_same_joint(tmp_path, good_out):
    simulated(tmp_path / "s", "melfa_rv2a", seed=1, noise=0.5e-3, frames=200)
    text = (tmp_path / "s" / "session.toml").read_text().replace("joint = 4", "joint = 3")
    (tmp_path / "s" / "session.toml").write_text(text)
    _fails(tmp_path / "s", good_out, "sweep 4: joint: joint 3 (j3) is swept twice")


def test_marker_moved_by_a_later_sweep_but_not_an_earlier_one(tmp_path, good_out):
    sim, _ = simulated(tmp_path / "s", "melfa_rv2a", seed=1, noise=0.3e-3, frames=200)
    capture = read_c3d(tmp_path / "s" / "joint2.c3d")
    k = capture.index("L4_A")
    _replace(tmp_path / "s", "joint2.c3d", lambda p: _freeze(p, k))
    _fails(tmp_path / "s", good_out, "marker 'L4_A' is moved by the sweep of joint 3 but not moved by the sweep of joint 2 (joint2.c3d)")


def _freeze(positions, k):
    positions[:, k] = positions[0, k] + 3e-4 * np.random.default_rng(1).normal(size=(len(positions), 3))
    return positions


def test_a_capture_without_markers(tmp_path, good_out):
    simulated(tmp_path / "s", "melfa_rv2a", seed=1, noise=0.5e-3, frames=200)
    write_c3d(Capture(labels=(), positions=np.zeros((200, 0, 3)), rate=100.0), tmp_path / "s" / "joint6.c3d")
    _fails(tmp_path / "s", good_out, "sweep of joint 6 (joint6.c3d): the capture holds no markers")


def test_an_unreadable_capture(tmp_path, good_out):
    simulated(tmp_path / "s", "melfa_rv2a", seed=1, noise=0.5e-3, frames=200)
    (tmp_path / "s" / "joint4.c3d").write_bytes(b"not a c3d file at all" * 40)
    _fails(tmp_path / "s", good_out, "joint4.c3d: not a C3D file")


def test_short_noisy_arcs_are_calibrated_but_gross_reading_errors_are_refused(tmp_path):
    """On a 40 deg arc at 1 mm noise the fitted angle scale is loose; a factor-2 reading error is not."""
    from calibrate.arm.pipeline import calibrate_arm

    for seed in range(6):
        sim, session = simulated(tmp_path / str(seed), "ur5", seed=seed, noise=1e-3, frames=300,
                                 max_sweep=math.radians(40))
        calibrate_arm(session, captures=sim.captures)  # must not raise
    text = (tmp_path / "0" / "session.toml").read_text()
    first_end = text.split("end = ")[1].split("\n")[0]
    home_1 = float(text.split("home = [")[1].split(",")[0])
    wrong = home_1 + 2.5 * (float(first_end) - home_1)
    (tmp_path / "0" / "session.toml").write_text(text.replace(f"end = {first_end}", f"end = {wrong}", 1))
    (tmp_path / "empty_out").mkdir()
    _fails(tmp_path / "0", (tmp_path / "empty_out", {}), "sweep of joint 1 (joint1.c3d): the readings say the joint turned 100.0 deg")


def test_the_script_entry_keeps_the_exit_status(tmp_path):
    """``python -m calibrate`` (cli.run, which freezes the collector before the exit) exits as the command does."""
    import subprocess
    import sys

    version = subprocess.run([sys.executable, "-m", "calibrate", "--version"], capture_output=True, text=True)
    assert version.returncode == 0 and "calibrate" in version.stdout
    code = "import atexit, gc, cli\natexit.register(lambda: print('frozen', gc.get_freeze_count() > 0))\ncli.run(args=['--version'])"
    frozen = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert frozen.returncode == 0 and "frozen True" in frozen.stdout              # the collector frozen at the exit
    usage = subprocess.run([sys.executable, "-m", "calibrate", "arm", str(tmp_path / "missing"), "-o", str(tmp_path / "o")],
                           capture_output=True, text=True)
    assert usage.returncode == 2 and "does not exist" in usage.stderr and not (tmp_path / "o").exists()
    (tmp_path / "s").mkdir()
    refused = subprocess.run([sys.executable, "-m", "calibrate", "arm", str(tmp_path / "s"), "-o", str(tmp_path / "o")],
                             capture_output=True, text=True)
    assert refused.returncode == 1 and "session.toml" in refused.stderr and not (tmp_path / "o").exists()

"""Four gaps the mutation review of issue 26 found: a threshold or an axis no test could tell from a wrong one.

Each test sits on the boundary a user meets (a knock just worth a split, the joint a coupling composes, a pose
set's residual ratio between its limits, a drift that goes out and comes back), so that the threshold tenfold,
the wrong axis or the end-to-end displacement fails it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from calibrate.arm.coupled import coupled_joints
from calibrate.arm.drift import DRIFT_CHI2, DRIFT_FLOOR, common_trend
from calibrate.arm.posed import POSE_FAILED, POSE_SUSPECT, PoseResiduals, pose_verdict
from calibrate.arm.verdict import judge
from calibrate.kinematics.chain import load_model
from calibrate.kinematics.dh import dh_chain_rows


def test_a_fanuc_coupling_composes_joint_three_not_joint_two():
    """J3's physical value follows J2's reading (the FANUC robot file's coupling): the coupled joint is J3 (0-based
    2), whose row has an entry off the diagonal, not J2, whose column has it; a theta of J3 far off the nominal
    then fails naming joint 3, one of J2 is only far beyond assembly tolerances."""
    nominal = load_model("fanuc_lrmate200id")
    coupled = coupled_joints(nominal.coupling)
    assert coupled == (2,) and coupled_joints(None) == ()
    rows, _ = dh_chain_rows(nominal, np.zeros(6))
    status = [{} for _ in rows]

    def off(j):
        shifted = list(rows)
        shifted[j] = replace(rows[j], theta=rows[j].theta + math.radians(10.0))
        return judge([], rows=shifted, nominal_rows=rows, status=status, coupled=coupled)

    third, second = off(2), off(1)
    assert third.status == "failed" and "and a coupling composes joint 3's physical value" in third.reasons[0]
    assert second.status == "suspect" and second.reasons[0].startswith("row 2 (")
    assert "coupling" not in second.reasons[0]


def _pose_set(ratio, rigid=0.1e-3):
    sigma = ratio * rigid
    return PoseResiduals(set=1, file="poses.c3d", poses=60, samples=600, rejected=0, model_rms=math.sqrt(3) * sigma,
                         model_sigma=sigma, rigid_sigma=rigid, worst_marker="TCP", worst_marker_rms=2 * sigma,
                         worst_pose=7, worst_pose_rms=2 * sigma)


def test_a_pose_sets_residual_ratio_is_ok_suspect_and_failed_at_its_two_limits():
    """The model's noise over the rigid bodies' noise: about 1 is quiet; a few times is effects beyond the geometric
    model; tens of times is poses that do not describe this robot. The scenes are fixed ratios (a threshold moved
    tenfold changes their verdict), and each limit is checked from both sides."""
    assert 1.0 < POSE_SUSPECT < 4.5 < POSE_FAILED < 25.0                                # the scenes below are apart
    assert pose_verdict([_pose_set(1.0)], [], []) == ([], [])
    failed, suspect = pose_verdict([_pose_set(4.5)], [], [])
    assert failed == [] and len(suspect) == 1
    assert suspect[0].startswith("poses 1 (poses.c3d): the calibrated model leaves ") and "(ratio 4.50)" in suspect[0]
    assert suspect[0].endswith(": effects beyond the geometric model (elasticity, backlash) or reading errors")
    failed, suspect = pose_verdict([_pose_set(25.0)], [], [])
    assert suspect == [] and len(failed) == 1 and "(ratio 25.00)" in failed[0]
    assert failed[0].endswith(": the poses do not describe this robot at these readings")
    assert pose_verdict([_pose_set(0.98 * POSE_SUSPECT)], [], []) == ([], [])
    assert [len(reasons) for reasons in pose_verdict([_pose_set(1.02 * POSE_SUSPECT)], [], [])] == [0, 1]
    assert [len(reasons) for reasons in pose_verdict([_pose_set(0.98 * POSE_FAILED)], [], [])] == [0, 1]
    assert [len(reasons) for reasons in pose_verdict([_pose_set(1.02 * POSE_FAILED)], [], [])] == [1, 0]


def test_a_drift_that_goes_out_and_comes_back_is_found_and_reported_by_its_peak():
    """A common trend peaking mid-sweep at 0.5 mm and back where it began: the displacement is the peak, not the
    (zero) distance between the first and last frames."""
    T, sigma, peak = 201, 1e-4, 5e-4         # odd: the middle frame is the peak
    t = np.linspace(-1.0, 1.0, T)
    direction = np.array([0.6, -0.8, 0.0])
    out_and_back = (peak * (1.0 - t ** 2))[:, None] * direction                        # 0 at both ends
    still = out_and_back[:, None] + np.array([[0.0, 0.0, 0.0], [1e-3, 0, 0], [0, 2e-3, 0]])
    displacement, chi2, markers = common_trend(still, np.ones((T, 3), bool), sigma)
    assert displacement == pytest.approx(peak, rel=1e-9) and markers == 3
    assert chi2 > DRIFT_CHI2 and displacement > DRIFT_FLOOR                            # what sweep_drifts names


@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    from support import simulated

    return simulated(tmp_path_factory.mktemp("ur5"), "ur5", seed=2, noise=0.5e-3, frames=300)


def test_a_knock_just_worth_a_split_is_split_and_named_and_a_smaller_one_is_quiet(ur5):
    """The TCP marker knocked 0.6 mm (1.2 noise sigmas) in the middle of the sweep of joint 4: the refinement frees
    a shift at joint 4 and joint 5, and the best split of joint 4's sweep gains a chi-square about 110 (measured:
    4.7 times ``SPLIT_CHI2``, half of ten times it): the sweep is split at the knock and the marker's move named
    there. Knocked 0.2 mm, nothing moved is worth a reason."""
    from support import knocked_mid_sweep

    from calibrate.arm.pipeline import calibrate_arm

    sim, session = ur5
    knocked = calibrate_arm(session, captures=knocked_mid_sweep(sim, "TCP", 3, np.array([0.6e-3, 0.0, 0.0])).captures)
    names = knocked.refinement.frames.group_names
    split = [n for n in names if n.startswith("sweep of joint 4 (joint4.c3d) from frame ")]
    assert len(split) == 1 and abs(int(split[0].rsplit(" ", 1)[1]) - 150) <= 5, names
    (((label, first), (value, std)),) = knocked.refinement.shifts.items()
    assert label == "TCP" and names[first] == split[0]
    assert knocked.verdict.status == "suspect"
    (reason,) = [r for r in knocked.verdict.reasons if r.startswith("marker 'TCP' moved ")]
    assert float(reason.split()[3]) == pytest.approx(0.6, abs=0.05) and split[0] in reason, reason
    quiet = calibrate_arm(session, captures=knocked_mid_sweep(sim, "TCP", 3, np.array([0.2e-3, 0.0, 0.0])).captures)
    assert quiet.verdict.status == "ok" and not quiet.refinement.shifts, quiet.verdict.reasons
    assert len(quiet.refinement.frames.group_names) == len(sim.captures)


def test_a_drift_out_and_back_during_a_sweep_is_named_by_its_peak(ur5):
    """Every marker of the sweep of joint 2 carried 0.5 mm out and back along a seeded direction (a parabola
    peaking mid-sweep, zero at both ends): the reason names the drift, by its peak."""
    from dataclasses import replace as replaced

    from calibrate.arm.pipeline import calibrate_arm

    sim, session = ur5
    direction = np.random.default_rng(2801).normal(size=3)
    direction /= np.linalg.norm(direction)
    name = sim.sweep_file(1)
    capture = sim.captures[name]
    t = np.linspace(-1.0, 1.0, capture.n_frames)
    positions = capture.positions + (0.5e-3 * (1.0 - t ** 2))[:, None, None] * direction
    calibration = calibrate_arm(session, captures=dict(sim.captures, **{name: replaced(capture, positions=positions)}))
    (reason,) = [r for r in calibration.verdict.reasons if "drifted together" in r]
    assert reason.startswith("sweep of joint 2 (joint2.c3d): the 2 markers it does not move drifted together by ")
    assert float(reason.split(" by ")[1].split()[0]) == pytest.approx(0.5, abs=0.1), reason


@pytest.mark.parametrize("error_deg, status, ending", [
    (0.0, "ok", None),
    (0.1, "suspect", ": effects beyond the geometric model (elasticity, backlash) or reading errors"),
    (0.6, "failed", ": the poses do not describe this robot at these readings"),
])
def test_static_poses_whose_readings_are_off_are_judged_by_their_residual_ratio(tmp_path, error_deg, status, ending):
    """60 static poses of a UR5 with two markers per link (their distances give the noise, 0.1 mm), the readings
    off by seeded random errors per pose and joint: exact readings leave a ratio about 1; 0.1 deg, about 4
    (measured 4.2, between the limits); 0.6 deg, about 23 (beyond the failed limit)."""
    from support import UR5_HOME
    from test_poses_session import _session

    from calibrate.arm.pipeline import calibrate_arm
    from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, simulate_poses

    sim = simulate_arm(load_model("ur5"), np.random.default_rng(3), robot="ur5", home=UR5_HOME, seed=3,
                       options=ArmSimulationOptions(frames=50, noise=0.1e-3, markers_per_link=2, last_link_markers=2,
                                                    readings=True))
    capture, q = simulate_poses(sim, 60, np.random.default_rng(4))
    readings = np.degrees(q) + np.random.default_rng(5).normal(0.0, error_deg, q.shape)
    calibration = calibrate_arm(_session(tmp_path, sim, capture, sweeps=False, inline=readings),
                                captures={"poses.c3d": capture})
    ratio = [r for r in calibration.verdict.reasons if "where the markers of one link show" in r]
    assert calibration.verdict.status == status, calibration.verdict.reasons
    if ending is None:
        assert ratio == [] and calibration.poses.residuals[0].ratio == pytest.approx(1.0, abs=0.3)
    else:
        assert len(ratio) == 1 and ratio[0].startswith("poses 1 (poses.c3d): ") and ratio[0].endswith(ending), ratio

"""Which joints the compliance and backlash terms are tried on (issue 26): a compliance where the gravity torque
spans more than ``MIN_TORQUE_SPAN``; a backlash only where the torque changes side over the frames that show the
joint (elsewhere the play is a constant offset of the joint, which theta already holds: the term cannot be told
from it and would be listed as dropped for nothing)."""

from __future__ import annotations

import numpy as np

from calibrate.arm.compliance import MIN_TORQUE_SPAN, SIDE_TORQUE, backlash_candidates, candidates
from calibrate.kinematics.chain import load_model


def _torques(frames: int, joints: int) -> np.ndarray:
    t = np.linspace(-1.0, 1.0, frames)
    torques = np.zeros((frames, joints))
    torques[:, 1] = 40.0 * t                                # crosses zero: both terms
    torques[:, 2] = 20.0 + 30.0 * t ** 2                    # spans 30 N m on one side: a compliance, no backlash
    torques[:, 3] = 0.4 * MIN_TORQUE_SPAN * t               # within the span limit: neither
    # TIAGo's wrist: the load on one side in all frames but two, beyond SIDE_TORQUE: both terms
    torques[:, 4] = np.where(np.arange(frames) < 2, 0.3, -0.6 - 0.8 * (t + 1) / 2)
    # the same, but the two frames on the other side within SIDE_TORQUE (a sign the masses do not set): no backlash
    torques[:, 5] = np.where(np.arange(frames) < 2, 0.5 * SIDE_TORQUE, -0.6 - 0.8 * (t + 1) / 2)
    return torques


def test_backlash_is_tried_only_where_the_load_changes_side_and_compliance_where_it_spans():
    chain = load_model("ur5")
    torques = _torques(200, chain.n_joints)
    pinned = np.ones(200, dtype=bool)
    moving = np.full(200, -1)
    assert candidates(chain, torques, pinned, moving) == [1, 2, 4, 5]
    assert backlash_candidates(chain, torques, pinned, moving) == [1, 4]
    # the frames whose free angle is the joint's own cannot show its deflection
    free = ~pinned
    assert candidates(chain, torques, free, np.full(200, 1)) == [2, 4, 5]
    assert backlash_candidates(chain, torques, free, np.full(200, 1)) == [4]


def test_a_joint_off_home_during_one_sweep_is_not_taken_for_a_compliance(tmp_path):
    """Panda (URDF inertials, no true compliance), joint 2 0.2 deg off home during the sweep of joint 4. The
    selection ran without the offsets the assumption tests free, so a compliance of joint 2 took up part of the
    offset (1.3e-5 rad/(N m), 0.02 % of the RMS) and was kept beside it: 0.374 mm at the tool against 0.055 mm
    clean. Selected again with the offsets freed it is dropped, and the offset alone is found."""
    from support import simulated, tcp_rms

    from calibrate.arm.pipeline import calibrate_arm

    sim, session = simulated(tmp_path, "panda", seed=2, frames=300, off_home=((3, 1, np.radians(0.2)),))
    calibration = calibrate_arm(session, captures=sim.captures)
    assert calibration.compliance is None or 1 not in calibration.compliance.kept, calibration.compliance.kept
    value, std = calibration.refinement.offsets[(3, 1)]
    assert abs(value - np.radians(0.2)) < 4 * std + 2e-5, (np.degrees(value), np.degrees(std))
    assert tcp_rms(sim, calibration) < 0.1e-3, tcp_rms(sim, calibration)     # clean: 0.055 mm


def test_a_compliance_the_data_make_negative_is_dropped_not_kept(tmp_path, monkeypatch):
    """A joint does not stiffen against its load. The UR10 deflects its shoulder and elbow (c = 1.5e-5 and 1e-5
    rad/(N m)); the selection is handed the torques with their sign flipped (a nominal model whose gravity points
    up), so the data make both compliances negative at many sigmas: both are dropped, listed with their negative
    values, and none is kept (a step may be negative, a compliance may not; the elbow's step, which explains part
    of the misread load, is kept, and is not asserted on)."""
    from support import simulated

    import calibrate.arm.compliance as compliance_module
    from calibrate.arm.pipeline import calibrate_arm

    sim, session = simulated(tmp_path, "ur10", 1, compliance=(0.0, 1.5e-5, 1.0e-5, 0.0, 0.0, 0.0), noise=5e-5)
    real = compliance_module.gravity_torques
    monkeypatch.setattr(compliance_module, "gravity_torques", lambda *args: -real(*args))
    found = calibrate_arm(session).compliance
    assert found is not None and not found.kept
    for j, truth in ((1, 1.5e-5), (2, 1.0e-5)):
        value, std = found.dropped[("c", j)]
        assert value < 0 and abs(value + truth) < 0.1 * truth and abs(value) > 20 * std

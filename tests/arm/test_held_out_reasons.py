"""The held-out poses' verdict reason: a pose more than 20 mm from the calibrated model is named, one within is not
(a robot calibrated to a millimetre predicts its own poses to a few; two poses' readings swapped give hundreds)."""

from __future__ import annotations

from calibrate.arm.validate import held_out_reasons


def _validation(errors_mm):
    return {"capture": "validation.c3d", "poses": len(errors_mm),
            "errors_calibrated_m": [None if e is None else e * 1e-3 for e in errors_mm]}


def test_a_held_out_pose_beyond_20_mm_is_named_with_its_error_and_one_within_is_not():
    reasons = held_out_reasons(_validation([1.2, 19.9, None, 20.5, 261.0]))
    assert reasons == ["held-out poses 4 (20.5 mm), 5 (261.0 mm) of 5 in validation.c3d lie more than 20 mm from the "
                       "calibrated model: check their readings in [validation] (order, unit) against the capture's "
                       "frames"]


def test_held_out_poses_within_20_mm_or_none_give_no_reason():
    assert held_out_reasons(_validation([0.4, 19.99, 3.0])) == []
    assert held_out_reasons(None) == [] and held_out_reasons({}) == []

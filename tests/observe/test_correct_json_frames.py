"""correct.json's per-finger figures of a frame are that frame's, each from its own array (issue 26, mutant
r6-correct-distance-after).

The Correction here is built by hand with distinct numbers in every array (the distances before and after
differ by construction), so a field copied from its neighbour shows; the expected values are the arrays' own,
rounded as the file's mm with four decimals.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from calibrate.observe.correct import CorrectOptions, Correction
from calibrate.observe.correct_outputs import correct_dict


def test_each_finger_entry_holds_its_own_frame_and_finger(tmp_path):
    rng = np.random.default_rng(21)
    frames, names = 4, ("thumb", "index")
    shape = (frames, len(names))
    before = rng.uniform(0.0, 0.02, shape)
    after = before + rng.uniform(0.001, 0.005, shape)
    correction = Correction(
        angles=np.zeros(shape + (4,)), poses=np.tile(np.eye(4), (frames, 1, 1)), measured=rng.random(shape) > 0.5,
        modelled_before=rng.random(shape) > 0.5, modelled_after=rng.random(shape) > 0.5, distance_before=before,
        distance_after=after, nearest=np.zeros(shape, dtype=int), status=("corrected", "consistent", "corrected",
                                                                           "not solved"),
        iterations=np.array([5, 0, 7, 60]), sigmas=np.array([1.5, 0.0, 2.5, 12.0]), pad_shift=rng.uniform(0, 0.01, shape),
        pose_shift=np.column_stack([rng.uniform(0, 0.01, frames), rng.uniform(0, 0.05, frames)]),
        joint_shift=rng.uniform(0, 0.1, shape), contact_distance=np.array([0.002, 0.002]), options=CorrectOptions())
    track = tmp_path / "track.json"
    track.write_text("{}", encoding="utf-8")
    pad = SimpleNamespace(size=(0.015, 0.012, 0.002), centre=(0.0, 0.0, 0.001))
    run = SimpleNamespace(correction=correction, frames_per_second=50.0,
                          track=SimpleNamespace(path=track, hand=SimpleNamespace(times=np.arange(frames) / 100.0,
                                                                                 names=names)),
                          scene=SimpleNamespace(path=tmp_path / "scene.toml", sha256="0" * 64, pose_gaps=0, force_gaps=0,
                                                grasp=SimpleNamespace(objects=[SimpleNamespace(name="bottle")],
                                                                      forces=rng.uniform(0, 3, shape), threshold=0.5,
                                                                      pads=[pad, pad])))
    document = correct_dict(run)
    assert [f["status"] for f in document["frames"]] == list(correction.status)
    for k, frame in enumerate(document["frames"]):
        assert frame["hand_shift_mm"] == round(correction.pose_shift[k, 0] * 1e3, 4)
        assert frame["hand_turn_deg"] == round(math.degrees(correction.pose_shift[k, 1]), 5)
        for f, name in enumerate(names):
            entry = frame["fingers"][name]
            assert entry["distance_before_mm"] == round(before[k, f] * 1e3, 4)
            assert entry["distance_after_mm"] == round(after[k, f] * 1e3, 4)
            assert entry["pad_shift_mm"] == round(correction.pad_shift[k, f] * 1e3, 4)
            assert entry["joint_change_deg"] == round(math.degrees(correction.joint_shift[k, f]), 5)
            assert entry["measured_contact"] == bool(correction.measured[k, f])
            assert entry["modelled_after"] == bool(correction.modelled_after[k, f])

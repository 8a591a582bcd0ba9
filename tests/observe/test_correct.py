"""calibrate correct's maths (the seed's Algorithms 1-3) on simulated grasps of a cup, a plate and a bottle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibrate.hand.model import load_hand
from calibrate.hand.urdf import HAND_LIMITS
from calibrate.kinematics.geometry import rotation_about
from calibrate.observe.contact import Pad, check_contact, convex_shape, default_pad, pad_shape
from calibrate.observe.correct import CorrectOptions, GraspScene, ObservedHand, SceneObject, correct_grasp, pad_centres
from calibrate.simulate.grasp import OBJECTS, GraspOptions, simulate_grasp
from calibrate.simulate.hand import HandSimulationOptions, simulate_hand
from calibrate.simulate.trial import TrialOptions, hand_truth_of, simulate_trial


def _observed(grasp) -> ObservedHand:
    hand = grasp.trial.truth.hand
    n_frames = len(grasp.trial.capture.times)
    position, rotation = grasp.options.pose_error
    return ObservedHand(names=tuple(f.name for f in hand.fingers), times=grasp.trial.capture.times,
                        poses=grasp.measured_poses, pose_std=np.tile([rotation] * 3 + [position] * 3, (n_frames, 1)),
                        angles=grasp.measured_angles, angle_std=np.full(grasp.measured_angles.shape, grasp.options.angle_noise),
                        bases=np.stack([f.base for f in hand.fingers]), lengths=np.stack([f.lengths for f in hand.fingers]))


def _scene(grasp) -> GraspScene:
    objects = (SceneObject(grasp.options.object, grasp.vertices, grasp.measured_object_poses),)
    return GraspScene(objects=objects, forces=grasp.forces, pads=(default_pad(),) * 5)


@pytest.fixture(scope="module")
def grasps():
    sim = simulate_hand(load_hand(), np.random.default_rng(1), HandSimulationOptions(frames=200, cycles=1), seed=1)
    truth = hand_truth_of(sim)
    out = {}
    for name in OBJECTS:
        trial = simulate_trial(truth, np.random.default_rng(3), TrialOptions(duration=4.0))
        grasp = simulate_grasp(trial, np.random.default_rng(4), GraspOptions(object=name))
        observed, scene = _observed(grasp), _scene(grasp)
        out[name] = (grasp, observed, scene, correct_grasp(observed, scene))
    return out


def test_check_contact_gives_the_seeds_distance_points_and_normal_exactly():
    """A pad facing a cube's face: the signed distance, p0 on the pad, p = p0 + d n on the face, outside and inside."""
    import trimesh

    cube = convex_shape(trimesh.creation.box(extents=(0.1, 0.1, 0.1)).vertices)
    pad = Pad(size=np.array([0.014, 0.002, 0.012]), centre=np.zeros(3))
    for gap in (0.004, -0.0007):
        pose = np.eye(4)
        pose[:3, 3] = [0.0, 0.05 + 0.001 + gap, 0.0]       # the pad's lower face 'gap' above the cube's top face
        check = check_contact(pad_shape(pad), pose, cube, np.eye(4))
        assert check.distance == pytest.approx(gap, abs=1e-9)
        assert np.allclose(check.normal, [0.0, -1.0, 0.0], atol=1e-9)
        assert check.object_point[1] == pytest.approx(0.05, abs=1e-9) and check.colliding == (gap < 0)


def test_a_consistent_frame_is_returned_exactly_as_measured(grasps):
    for name, (grasp, observed, _, result) in grasps.items():
        same = np.array([s == "consistent" for s in result.status])
        assert same.sum() > 50, name
        assert np.array_equal(result.angles[same], observed.angles[same])
        assert np.array_equal(result.poses[same], observed.poses[same])
        assert np.all(result.sigmas[same] == 0.0)


def test_touching_fingers_are_consistent_after_the_correction(grasps):
    """Every pad-frame where the true pad touches the object and the force says so is modelled in contact (pad-object
    distance within the pad's thickness) after the correction; the share of consistent frames rises."""
    for name, (grasp, _, _, result) in grasps.items():
        touching = (grasp.distances < 0) & result.measured
        assert touching.sum() > 100, name
        after = result.distance_after[touching] <= default_pad().thickness
        assert after.all(), (name, after.mean(), result.count("not solved"))
        corrected = np.array([s == "corrected" for s in result.status])
        assert np.all(result.consistent_after[corrected])
        assert result.consistent_after.mean() > result.consistent_before.mean() + 0.1, name


def test_corrected_fingertips_are_closer_to_the_truth(grasps):
    """RMS of the pad centres against the truth over the pad-frames where the true pad touches and the force says
    so, and over the fingers the correction sent onto the object (at least 15 % closer)."""
    pads = (default_pad(),) * 5
    for name, entry in grasps.items():
        grasp, observed, result = entry[0], entry[1], entry[3]
        true = pad_centres(observed.bases, observed.lengths, pads, grasp.trial.dorsum_poses, grasp.true_angles)
        tracked = pad_centres(observed.bases, observed.lengths, pads, observed.poses, observed.angles)
        corrected = pad_centres(observed.bases, observed.lengths, pads, result.poses, result.angles)
        touching = (grasp.distances < 0) & result.measured
        rms = [math.sqrt(np.mean(np.sum((p[touching] - true[touching]) ** 2, axis=1))) for p in (tracked, corrected)]
        assert rms[1] < rms[0], (name, rms)
        changed = (result.measured != result.modelled_before) & np.array([s == "corrected" for s in result.status])[:, None]
        fixed = changed & result.measured & (grasp.distances < 0)
        before = np.linalg.norm(tracked[fixed] - true[fixed], axis=1)
        after = np.linalg.norm(corrected[fixed] - true[fixed], axis=1)
        assert np.sqrt(np.mean(after ** 2)) < 0.85 * np.sqrt(np.mean(before ** 2)), name


def test_joint_limits_hold_and_corrections_stay_plausible(grasps):
    abduction, flexion = HAND_LIMITS["abduction"], HAND_LIMITS["flexion"]
    for name, (grasp, observed, _, result) in grasps.items():
        corrected = np.array([s == "corrected" for s in result.status])
        assert corrected.sum() > 10, name
        angles = result.angles[corrected]
        assert np.all(angles[..., 0] >= abduction[0] - 1e-12) and np.all(angles[..., 0] <= abduction[1] + 1e-12)
        assert np.all(angles[..., 1:] >= flexion[0] - 1e-12) and np.all(angles[..., 1:] <= flexion[1] + 1e-12)
        assert np.all(result.sigmas[corrected] <= result.options.max_sigma) and np.all(result.pose_shift[corrected, 0] < 0.01)


def test_frames_without_an_object_pose_pass_through_and_are_counted(grasps):
    grasp, observed, scene, _ = grasps["cup"]
    poses = scene.objects[0].poses.copy()
    poses[10:25] = np.nan
    cut = ObservedHand(observed.names, observed.times[:40], observed.poses[:40], observed.pose_std[:40],
                       observed.angles[:40], observed.angle_std[:40], observed.bases, observed.lengths)
    gappy = GraspScene(objects=(SceneObject("cup", scene.objects[0].vertices, poses[:40]),), forces=scene.forces[:40],
                       pads=scene.pads)
    result = correct_grasp(cut, gappy)
    assert result.count("no object pose") == 15 and result.status[10:25] == ("no object pose",) * 15
    assert np.array_equal(result.angles[10:25], cut.angles[10:25]) and not result.judged[10:25].any()


def test_one_finger_is_sent_onto_the_surface_with_its_pad_normal_aligned():
    """A single frame: the index's pad 3 mm off a small box's face and tilted 5 deg from it, its force 2 N. The
    correction puts the pad's nearest point on the face (the seed's p = p0 + d n) and its normal along the face's."""
    import trimesh

    from calibrate.hand.model import finger_frames
    from calibrate.kinematics.geometry import orthonormal_basis

    hand = load_hand()
    bases, lengths = np.stack([f.base for f in hand.fingers]), np.stack([f.lengths for f in hand.fingers])
    angles = np.tile([0.0, 0.5, 0.6, 0.4], (1, 5, 1))
    pad = default_pad()
    tip = finger_frames(bases[1], lengths[1], angles[0, 1][None])[0, 4] @ pad.pose_in_phalanx()
    x, y = orthonormal_basis(tip[:3, 1])
    face = rotation_about(x, np.radians(5.0)) @ tip[:3, 1]                 # the face's outward normal is -face
    box = trimesh.creation.box(extents=(0.04, 0.04, 0.012))             # wider than the pad: face to face
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, np.cross(face, x), face])
    pose[:3, 3] = tip[:3, 3] + tip[:3, 1] * (pad.thickness / 2 + 0.003 + 0.006)
    observed = ObservedHand(tuple(f.name for f in hand.fingers), np.zeros(1), np.eye(4)[None],
                            np.array([[0.01] * 3 + [0.001] * 3]), angles, np.full((1, 5, 4), 0.05), bases, lengths)
    forces = np.array([[0.0, 2.0, 0.0, 0.0, 0.0]])
    scene = GraspScene((SceneObject("box", np.asarray(box.vertices), pose[None]),), forces, (pad,) * 5)
    result = correct_grasp(observed, scene, CorrectOptions(tolerance=1e-9))
    assert result.distance_before[0, 1] > pad.thickness and np.all(np.delete(result.distance_before[0], 1) > 2 * pad.thickness)
    assert result.status == ("corrected",) and abs(result.distance_after[0, 1]) < 1e-6
    after = finger_frames(bases[1], lengths[1], result.angles[0, 1][None])[0, 4]
    normal = result.poses[0, :3, :3] @ after[:3, 1]
    assert normal @ face == pytest.approx(1.0, abs=1e-9)
    assert np.array_equal(result.angles[0, [0, 2, 3, 4]], angles[0, [0, 2, 3, 4]])   # no other finger's joint moved


def test_collision_free_moves_the_palm_out_of_an_object_in_the_null_space():
    """The seed's eq. 4.7: a cube 3 mm into the palm, no finger touching. Without the option the (consistent) frame
    stays as measured; with it, the palm leaves the cube by a move of a few standard deviations."""
    import trimesh

    from calibrate.observe.collision_free import hand_bodies

    hand = load_hand()
    bases, lengths = np.stack([f.base for f in hand.fingers]), np.stack([f.lengths for f in hand.fingers])
    angles = np.tile([0.0, 0.05, 0.05, 0.05], (1, 5, 1))
    observed = ObservedHand(tuple(f.name for f in hand.fingers), np.zeros(1), np.eye(4)[None],
                            np.array([[np.radians(0.5)] * 3 + [0.001] * 3]), angles, np.full((1, 5, 4), np.radians(2.0)),
                            bases, lengths)
    palm = hand_bodies(observed)[0].shape
    cube = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    shape = convex_shape(cube.vertices)
    pose = np.eye(4)
    pose[:3, 3] = [0.03, 0.02, 0.2]
    for _ in range(20):                                   # lower the cube until it is 3 mm into the palm
        pose[2, 3] -= check_contact(palm, np.eye(4), shape, pose).distance + 0.003
    assert check_contact(palm, np.eye(4), shape, pose).distance == pytest.approx(-0.003, abs=1e-6)
    scene = GraspScene((SceneObject("cube", np.asarray(cube.vertices), pose[None]),), np.zeros((1, 5)), (default_pad(),) * 5)
    plain = correct_grasp(observed, scene)
    assert plain.status == ("consistent",) and np.array_equal(plain.poses, observed.poses)
    freed = correct_grasp(observed, scene, CorrectOptions(collision_free=True))
    assert freed.status == ("corrected",) and freed.collision_before[0] == pytest.approx(0.003, abs=1e-6)
    assert freed.collision_after[0] == 0.0 and freed.colliding == ((),)
    assert 0 < freed.sigmas[0] < 10 and freed.consistent_after.all()


def test_the_hands_shift_and_turn_are_the_distance_and_angle_between_the_measured_and_corrected_poses(grasps):
    """correct.json's hand_shift_mm and hand_turn_deg: the angle of R_corrected R_measured^T as scipy's rotation
    magnitude gives it, the shift as the origins' distance."""
    from scipy.spatial.transform import Rotation

    turns = []
    for _, observed, _, correction in grasps.values():
        for k in np.flatnonzero([s == "corrected" for s in correction.status]):
            turn = correction.poses[k, :3, :3] @ observed.poses[k, :3, :3].T
            angle = Rotation.from_matrix(turn).magnitude()
            shift = np.linalg.norm(correction.poses[k, :3, 3] - observed.poses[k, :3, 3])
            assert correction.pose_shift[k] == pytest.approx([shift, angle], rel=1e-6, abs=1e-7), k   # acos near 0
            turns.append(angle)
    assert len(turns) >= 5 and max(turns) > math.radians(0.05)


def _two_box_frame(pose_std, angle_std):
    """One frame: the index's pad 0.5 mm beside a box's face across its width (touching, its force 2 N: consistent)
    and the middle finger's pad 4 mm off a second box's face in front of it (its force 2 N: inconsistent)."""
    import trimesh

    from calibrate.hand.model import finger_frames

    hand = load_hand()
    bases, lengths = np.stack([f.base for f in hand.fingers]), np.stack([f.lengths for f in hand.fingers])
    angles = np.tile([0.0, 0.5, 0.6, 0.4], (1, 5, 1))
    pad = default_pad()
    tips = [finger_frames(bases[f], lengths[f], angles[0, f][None])[0, 4] @ pad.pose_in_phalanx() for f in range(5)]
    index, middle = tips[1], tips[2]
    away = -np.sign((middle[:3, 3] - index[:3, 3]) @ index[:3, 2]) * index[:3, 2]   # across the index, off the middle
    cube = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    beside = np.eye(4)
    beside[:3, :3] = index[:3, :3]
    beside[:3, 3] = index[:3, 3] + away * (pad.size[2] / 2 + 0.0005 + 0.01)
    plate = trimesh.creation.box(extents=(0.016, 0.012, 0.016))
    front = np.eye(4)
    front[:3, :3] = middle[:3, :3]
    front[:3, 3] = middle[:3, 3] + middle[:3, 1] * (pad.thickness / 2 + 0.004 + 0.006)
    observed = ObservedHand(tuple(f.name for f in hand.fingers), np.zeros(1), np.eye(4)[None],
                            np.array([pose_std]), angles, np.full((1, 5, 4), angle_std), bases, lengths)
    objects = (SceneObject("beside", np.asarray(cube.vertices), beside[None]),
               SceneObject("front", np.asarray(plate.vertices), front[None]))
    scene = GraspScene(objects, np.array([[0.0, 2.0, 2.0, 0.0, 0.0]]), (pad,) * 5)
    return observed, scene, away


def test_a_consistent_pad_slides_on_its_surface_when_holding_it_in_place_would_need_an_implausible_correction(monkeypatch):
    """The hand pose is uncertain (3 mm), the joints are not (0.003 rad): the middle finger reaches its box when the
    hand moves 4 mm, which the index's pad can follow by sliding along the face beside it. Held in place (the seed's
    goal), the index would need its joints 30+ standard deviations away: that frame used to be left 'not solved'."""
    import calibrate.observe.correct as correct_module

    observed, scene, away = _two_box_frame([0.002] * 3 + [0.003] * 3, 0.003)
    result = correct_grasp(observed, scene, CorrectOptions(tolerance=1e-9))
    before = result.distance_before[0]
    assert before[1] <= default_pad().thickness and before[2] == pytest.approx(0.004, abs=1e-6)
    assert result.status == ("corrected",) and result.consistent_after.all()
    assert abs(result.distance_after[0, 2]) < 1e-4                             # onto its face (p0 + d n)
    assert result.distance_after[0, 1] == pytest.approx(before[1], abs=1e-5)   # the index's height kept ...
    assert result.pad_shift[0, 1] > 0.003 and abs(away @ (result.poses[0, :3, 3] - observed.poses[0, :3, 3])) < 1e-4
    assert result.sigmas[0] < 3 and result.pose_shift[0, 0] == pytest.approx(0.004, rel=0.2)
    monkeypatch.setattr(correct_module, "SLIDE_LAST", False)
    held = correct_grasp(observed, scene, CorrectOptions(tolerance=1e-9))
    assert held.status == ("not solved",) and np.array_equal(held.angles, observed.angles)

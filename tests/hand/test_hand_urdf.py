"""hand.urdf is written without yourdfpy (its import was most of a second): the text must be the one
yourdfpy writes for the same model, built here through yourdfpy's own classes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from calibrate.hand.model import load_hand
from calibrate.hand.urdf import HAND_LIMITS, hand_urdf_text
from calibrate.io.urdf import EFFORT, VELOCITY, urdf_xml
from calibrate.kinematics.geometry import rot_x, transform

yourdfpy = pytest.importorskip("yourdfpy")


def _through_yourdfpy(fingers, name):
    from yourdfpy import URDF, Joint, Limit, Link, Robot

    links, joints = [Link(name="palm")], []
    for finger in fingers:
        f, (a2, a3, a4), m = finger.name, (float(v) for v in finger.lengths), np.asarray(finger.markers)
        names = [f"{f}_base"] + [f"{f}_link{i}" for i in range(1, 5)]
        links += [Link(name=n) for n in names]
        joints.append(Joint(name=f"{f}_base_joint", type="fixed", parent="palm", child=names[0], origin=finger.base))
        origins = [np.eye(4), transform(rot_x(np.pi / 2)), transform(translation=[a2, 0, 0]), transform(translation=[a3, 0, 0])]
        for i in range(4):
            lower, upper = HAND_LIMITS["abduction" if i == 0 else "flexion"]
            joints.append(Joint(name=f"{f}_j{i + 1}", type="revolute", parent=names[i], child=names[i + 1], origin=origins[i],
                                axis=np.array([0.0, 0.0, 1.0]),
                                limit=Limit(effort=EFFORT, velocity=VELOCITY, lower=lower, upper=upper)))
        links.append(Link(name=f"{f}_tip"))
        joints.append(Joint(name=f"{f}_tip_joint", type="fixed", parent=names[4], child=f"{f}_tip",
                            origin=transform(translation=[a4, 0, 0])))
        for k, (parent, a) in enumerate(((names[2], a2), (names[3], a3), (names[4], a4)), start=1):
            links.append(Link(name=f"{f}_m{k}"))
            joints.append(Joint(name=f"{f}_m{k}_joint", type="fixed", parent=parent, child=f"{f}_m{k}",
                                origin=transform(translation=[a + m[k - 1, 0], m[k - 1, 1], m[k - 1, 2]])))
    return urdf_xml(URDF(robot=Robot(name=name, links=links, joints=joints), build_scene_graph=False, load_meshes=False))


def test_hand_urdf_text_is_what_yourdfpy_writes_for_random_hands_and_a_gimbal_locked_base():
    rng = np.random.default_rng(7)
    hand = load_hand()
    cases = [list(hand.fingers)]
    for _ in range(3):
        fingers = []
        for finger in hand.fingers:
            q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            q[:, 0] *= np.sign(np.linalg.det(q))
            fingers.append(dataclasses.replace(finger, base=transform(q, rng.normal(size=3) * 0.05),
                                               lengths=finger.lengths + rng.normal(size=3) * 1e-3,
                                               markers=finger.markers + rng.normal(size=(3, 3)) * 1e-3))
        cases.append(fingers)
    # pitch +-90 deg: the other branch of the angles
    cases.append([dataclasses.replace(hand.fingers[0], base=transform(np.array([[0, 0, 1.0], [0, 1, 0], [-1, 0, 0]]), [0, 0, 0])),
                  dataclasses.replace(hand.fingers[1], base=transform(np.array([[0, 0, -1.0], [0, 1, 0], [1, 0, 0]]), [1e-3, 0, 0]))])
    for fingers in cases:
        assert hand_urdf_text(fingers, name="hand_calibrated") == _through_yourdfpy(fingers, "hand_calibrated")

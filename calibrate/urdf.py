"""URDF writer: a calibrated chain as a URDF whose forward kinematics is the calibrated model's.

Root link ``world`` is the capture frame; a fixed joint places link ``base`` (DH frame 0); each
joint carries the identified placement (offsets folded in, so FK at controller readings gives the
real pose), the nominal joint names and limits; a final fixed joint leads to link ``tcp`` (tool
point from the TCP marker) or ``flange``. The only module that writes URDF (through yourdfpy).
"""

from __future__ import annotations

import os

import numpy as np

from .files import atomic_path
from .models import REVOLUTE, SerialChain

#: effort and velocity are not identified by a kinematic calibration; URDF requires them on limits
_EFFORT, _VELOCITY = 100.0, 1.0


def urdf_model(chain: SerialChain, base: np.ndarray, *, name: str, tip_link: str = "tcp"):
    """The yourdfpy URDF of ``chain`` placed at ``base`` (4x4, chain root in the world frame)."""
    from yourdfpy import URDF, Joint, Limit, Link, Robot

    links = [Link(name="world"), Link(name="base")]
    joints = [Joint(name="base_joint", type="fixed", parent="world", child="base", origin=np.asarray(base, dtype=float))]
    parent = "base"
    for i, joint in enumerate(chain.joints, start=1):
        child = f"link{i}"
        links.append(Link(name=child))
        joints.append(Joint(name=joint.name, type="revolute" if joint.kind == REVOLUTE else "prismatic",
                            parent=parent, child=child, origin=joint.origin.copy(), axis=joint.axis.copy(),
                            limit=Limit(effort=_EFFORT, velocity=_VELOCITY, lower=float(joint.limits[0]),
                                        upper=float(joint.limits[1]))))
        parent = child
    links.append(Link(name=tip_link))
    joints.append(Joint(name=f"{tip_link}_joint", type="fixed", parent=parent, child=tip_link, origin=chain.tool.copy()))
    return URDF(robot=Robot(name=name, links=links, joints=joints), build_scene_graph=False, load_meshes=False)


def urdf_text(chain: SerialChain, base: np.ndarray, *, name: str, tip_link: str = "tcp") -> str:
    """URDF XML of ``chain`` at ``base``."""
    from xml.dom import minidom

    text = urdf_model(chain, base, name=name, tip_link=tip_link).write_xml_string()
    text = text.decode("utf-8") if isinstance(text, bytes) else text
    return minidom.parseString(text).toprettyxml(indent="  ")


def write_urdf(chain: SerialChain, base: np.ndarray, path: str | os.PathLike, *, name: str, tip_link: str = "tcp") -> None:
    """Write the URDF of ``chain`` at ``base`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(urdf_text(chain, base, name=name, tip_link=tip_link), encoding="utf-8")


#: joint limits of the hand URDF (not identified by the calibration; anatomical ranges), rad
HAND_LIMITS = {"abduction": (-0.6, 0.6), "flexion": (-0.5, 2.1)}


def hand_urdf_model(fingers, *, name: str):
    """The yourdfpy URDF of a hand: link ``palm`` is the dorsum frame w; per finger the DH chain of
    the seed's Table 3.1 (``<f>_j1`` abduction, ``<f>_j2..j4`` flexion), the fingertip ``<f>_tip``
    (DH frame 4) and one fixed link per marker ``<f>_m1..m3``."""
    from yourdfpy import URDF, Joint, Limit, Link, Robot

    from .geometry import rot_x, transform

    links, joints = [Link(name="palm")], []

    def limit(kind):
        lower, upper = HAND_LIMITS[kind]
        return Limit(effort=_EFFORT, velocity=_VELOCITY, lower=lower, upper=upper)

    for finger in fingers:
        f = finger.name
        a2, a3, a4 = (float(v) for v in finger.lengths)
        names = [f"{f}_base", f"{f}_link1", f"{f}_link2", f"{f}_link3", f"{f}_link4"]
        links += [Link(name=n) for n in names]
        joints.append(Joint(name=f"{f}_base_joint", type="fixed", parent="palm", child=names[0],
                            origin=np.asarray(finger.base, dtype=float)))
        origins = [np.eye(4), transform(rot_x(np.pi / 2)), transform(translation=[a2, 0, 0]),
                   transform(translation=[a3, 0, 0])]
        for i in range(4):
            joints.append(Joint(name=f"{f}_j{i + 1}", type="revolute", parent=names[i], child=names[i + 1],
                                origin=origins[i], axis=np.array([0.0, 0.0, 1.0]),
                                limit=limit("abduction" if i == 0 else "flexion")))
        links.append(Link(name=f"{f}_tip"))
        joints.append(Joint(name=f"{f}_tip_joint", type="fixed", parent=names[4], child=f"{f}_tip",
                            origin=transform(translation=[a4, 0, 0])))
        m = np.asarray(finger.markers, dtype=float)
        places = [(names[2], [a2 + m[0, 0], m[0, 1], m[0, 2]]), (names[3], [a3 + m[1, 0], m[1, 1], m[1, 2]]),
                  (names[4], [a4 + m[2, 0], m[2, 1], m[2, 2]])]
        for k, (parent, position) in enumerate(places, start=1):
            links.append(Link(name=f"{f}_m{k}"))
            joints.append(Joint(name=f"{f}_m{k}_joint", type="fixed", parent=parent, child=f"{f}_m{k}",
                                origin=transform(translation=position)))
    return URDF(robot=Robot(name=name, links=links, joints=joints), build_scene_graph=False, load_meshes=False)


def hand_urdf_text(fingers, *, name: str) -> str:
    """URDF XML of a hand (see :func:`hand_urdf_model`)."""
    from xml.dom import minidom

    text = hand_urdf_model(fingers, name=name).write_xml_string()
    text = text.decode("utf-8") if isinstance(text, bytes) else text
    return minidom.parseString(text).toprettyxml(indent="  ")

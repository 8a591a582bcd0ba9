"""The hand's URDF: the palm (dorsum frame w) and five DH finger chains with marker links.

Written with the standard library's XML, not through a yourdfpy model: importing yourdfpy (and
with it trimesh) took 0.5-0.9 s of the ``calibrate hand`` command, for a file of fixed structure.
The text is the one yourdfpy wrote (its attribute order, numbers as Python's shortest repr, the
``rpy`` of trimesh's ``euler_from_matrix``, static axes ``sxyz``), indented by :func:`indented_xml`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from ..io.urdf import EFFORT, VELOCITY, check_xml_names
from ..kinematics.geometry import rot_x, transform

#: joint limits of the hand URDF (not identified by the calibration; anatomical ranges), rad
HAND_LIMITS = {"abduction": (-0.6, 0.6), "flexion": (-0.5, 2.1)}
#: below this cos(pitch) the static-xyz angles are taken as gimbal-locked (trimesh's ``_EPS``)
_EPS = np.finfo(float).eps * 4.0


def rpy(pose) -> tuple:
    """The roll, pitch, yaw (static x, y, z) of a pose's rotation, as yourdfpy writes them (its
    ``euler_from_matrix(matrix, "sxyz")``, the same operations)."""
    m = np.asarray(pose, dtype=np.float64)[:3, :3]
    cy = np.sqrt(m[0, 0] * m[0, 0] + m[1, 0] * m[1, 0])
    if cy > _EPS:
        return np.arctan2(m[2, 1], m[2, 2]), np.arctan2(-m[2, 0], cy), np.arctan2(m[1, 0], m[0, 0])
    return np.arctan2(-m[1, 2], m[1, 1]), np.arctan2(-m[2, 0], cy), 0.0


def _numbers(values) -> str:
    return " ".join(map(str, values))


def _joint(robot, name: str, kind: str, parent: str, child: str, origin, limit=None) -> None:
    joint = ET.SubElement(robot, "joint", {"name": name, "type": kind})
    ET.SubElement(joint, "parent", {"link": parent})
    ET.SubElement(joint, "child", {"link": child})
    origin = np.asarray(origin, dtype=float)
    ET.SubElement(joint, "origin", {"xyz": _numbers(origin[:3, 3]), "rpy": _numbers(rpy(origin))})
    if limit is not None:
        ET.SubElement(joint, "axis", {"xyz": _numbers(np.array([0.0, 0.0, 1.0]))})
        lower, upper = HAND_LIMITS[limit]
        ET.SubElement(joint, "limit", {"effort": str(EFFORT), "velocity": str(VELOCITY), "lower": str(lower),
                                       "upper": str(upper)})


def hand_urdf_element(fingers, *, name: str) -> ET.Element:
    """The ``<robot>`` element of a hand: link ``palm`` is the dorsum frame w; per finger the DH chain
    of the seed's Table 3.1 (``<f>_j1`` abduction, ``<f>_j2..j4`` flexion), the fingertip ``<f>_tip``
    (DH frame 4) and one fixed link per marker ``<f>_m1..m3``. Links first, then joints."""
    check_xml_names([("the hand", name)] + [("a finger", finger.name) for finger in fingers], "the hand model")
    links, joints = ["palm"], []
    for finger in fingers:
        f = finger.name
        a2, a3, a4 = (float(v) for v in finger.lengths)
        names = [f"{f}_base", f"{f}_link1", f"{f}_link2", f"{f}_link3", f"{f}_link4"]
        links += names
        joints.append((f"{f}_base_joint", "fixed", "palm", names[0], finger.base, None))
        origins = [np.eye(4), transform(rot_x(np.pi / 2)), transform(translation=[a2, 0, 0]),
                   transform(translation=[a3, 0, 0])]
        for i in range(4):
            joints.append((f"{f}_j{i + 1}", "revolute", names[i], names[i + 1], origins[i],
                           "abduction" if i == 0 else "flexion"))
        links.append(f"{f}_tip")
        joints.append((f"{f}_tip_joint", "fixed", names[4], f"{f}_tip", transform(translation=[a4, 0, 0]), None))
        m = np.asarray(finger.markers, dtype=float)
        places = [(names[2], [a2 + m[0, 0], m[0, 1], m[0, 2]]), (names[3], [a3 + m[1, 0], m[1, 1], m[1, 2]]),
                  (names[4], [a4 + m[2, 0], m[2, 1], m[2, 2]])]
        for k, (parent, position) in enumerate(places, start=1):
            links.append(f"{f}_m{k}")
            joints.append((f"{f}_m{k}_joint", "fixed", parent, f"{f}_m{k}", transform(translation=position), None))
    robot = ET.Element("robot", {"name": name})
    for link in links:
        ET.SubElement(robot, "link", {"name": link})
    for joint in joints:
        _joint(robot, *joint)
    return robot


def indented_xml(element: ET.Element) -> str:
    """``element`` as indented XML text with its declaration (as :func:`calibrate.io.urdf.urdf_xml` writes)."""
    from xml.dom import minidom

    return minidom.parseString(ET.tostring(element, encoding="unicode")).toprettyxml(indent="  ")


def hand_urdf_text(fingers, *, name: str) -> str:
    """URDF XML of a hand (see :func:`hand_urdf_element`)."""
    return indented_xml(hand_urdf_element(fingers, name=name))

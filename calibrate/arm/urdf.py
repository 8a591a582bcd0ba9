"""``robot.urdf``: the calibrated robot as a URDF whose forward kinematics is the calibrated model's.

Two layouts, chosen by the nominal model:

- **URDF nominal** (UR5, Panda, a robot's own description): the nominal file itself, with every
  link, joint name, visual, collision (mesh references untouched), inertial, limit, transmission
  and comment kept. Only the origins of the chain's moving joints change: they carry the
  identified geometry in the nominal's own link frames (:mod:`calibrate.arm.origins`), as the
  ROS drivers apply a factory calibration to a description. Added: link ``tcp`` (fixed to the
  nominal's tip link at the tool point, when a TCP marker gave one) and, rooted at ``world``,
  the base mount.
- **DH-table nominal**: link ``base`` (DH frame 0), ``link1..n`` in DH frames, the nominal joint
  names and limits, and a final fixed link ``tcp`` (or ``flange`` without a TCP marker).

``root="world"`` roots the model at the capture frame (link ``world``; a nominal's own ``world``
link becomes the capture frame), ``root="base"`` at the robot's base link (the chain's root link;
what a nominal has above it stays as it was).
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ModelError
from ..io.files import atomic_path
from ..io.urdf import EFFORT, VELOCITY, check_xml_names, origin_of, read_urdf_tree, set_origin, urdf_tree_text, urdf_xml
from ..kinematics.chain import EXAMPLE_ROBOTS, REVOLUTE, SerialChain, chain_from_dh, example_robot_data_dir
from ..kinematics.geometry import invert_transform
from ..version import __version__
from .origins import calibrated_origins

ROOTS = ("world", "base")


def check_urdf_names(chain: SerialChain, name: str) -> None:
    """Refuse a robot or joint name a URDF cannot hold (before the computing, not after it)."""
    check_xml_names([("the robot", name)] + [(f"joint {i}", joint.name) for i, joint in enumerate(chain.joints, 1)],
                    chain.source or chain.name)


def urdf_model(chain: SerialChain, base: np.ndarray, *, name: str, tip_link: str = "tcp", root: str = "world"):
    """The yourdfpy URDF of ``chain`` (a DH chain) placed at ``base`` (4x4, chain root in the world frame)."""
    from yourdfpy import URDF, Joint, Limit, Link, Robot

    _check_root(root)
    check_urdf_names(chain, name)
    links, joints = [Link(name="base")], []
    if root == "world":
        links.insert(0, Link(name="world"))
        joints.append(Joint(name="base_joint", type="fixed", parent="world", child="base",
                            origin=np.asarray(base, dtype=float)))
    parent = "base"
    for i, joint in enumerate(chain.joints, start=1):
        child = f"link{i}"
        links.append(Link(name=child))
        joints.append(Joint(name=joint.name, type="revolute" if joint.kind == REVOLUTE else "prismatic",
                            parent=parent, child=child, origin=joint.origin.copy(), axis=joint.axis.copy(),
                            limit=Limit(effort=EFFORT, velocity=VELOCITY, lower=float(joint.limits[0]),
                                        upper=float(joint.limits[1]))))
        parent = child
    links.append(Link(name=tip_link))
    joints.append(Joint(name=f"{tip_link}_joint", type="fixed", parent=parent, child=tip_link, origin=chain.tool.copy()))
    return URDF(robot=Robot(name=name, links=links, joints=joints), build_scene_graph=False, load_meshes=False)


#: an origin's number below this (m or rad) is the rounding of a rotation (2.5e-18 rad of an rpy): written as 0.
#: 1e-13 m is 1e-10 mm, 1e-13 rad moves a point 1 m away by as little: the URDF stays exact to 1e-9 mm.
ORIGIN_NOISE = 1e-13
_ORIGIN = re.compile(r'\b(xyz|rpy)="([^"]*)"')


def _tidy_number(text: str) -> str:
    try:
        value = float(text)
    except ValueError:
        return text
    noise = abs(value) < ORIGIN_NOISE and (value != 0.0 or text.startswith("-"))
    return "0.0" if noise else text


def _tidy(values: str) -> str:
    return " ".join(_tidy_number(v) for v in values.split())


def tidy_origins(text: str) -> str:
    """URDF text whose ``xyz`` and ``rpy`` say 0.0 where they held rounding noise (``2.5e-18``, ``-0.0``);
    every other number is left exactly as written."""
    return _ORIGIN.sub(lambda m: f'{m.group(1)}="{_tidy(m.group(2))}"', text)


def _set_origin(element: ET.Element, pose) -> None:
    """:func:`set_origin`, rounding noise written as 0.0 (the nominal's own elements are left as they are)."""
    set_origin(element, pose)
    origin = element.find("origin")
    for key in ("xyz", "rpy"):
        origin.set(key, _tidy(origin.get(key)))


def urdf_text(chain: SerialChain, base: np.ndarray, *, name: str, tip_link: str = "tcp", root: str = "world") -> str:
    """URDF XML of a DH ``chain`` at ``base``."""
    return tidy_origins(urdf_xml(urdf_model(chain, base, name=name, tip_link=tip_link, root=root)))


def write_urdf(chain: SerialChain, base: np.ndarray, path: str | os.PathLike, *, name: str, tip_link: str = "tcp",
               root: str = "world") -> None:
    """Write the URDF of a DH ``chain`` at ``base`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(urdf_text(chain, base, name=name, tip_link=tip_link, root=root), encoding="utf-8")


def model_file(chain: SerialChain) -> Path | None:
    """The file a nominal model was read from (a DH table or URDF; example-robot-data resolved), if any."""
    source = chain.source or ""
    if source.startswith("example-robot-data:"):
        name = source.split(":", 1)[1]
        if name in EXAMPLE_ROBOTS:
            try:
                return example_robot_data_dir() / EXAMPLE_ROBOTS[name][0]
            except ModelError:
                return None
        return None
    path = Path(source) if source else None
    return path if path is not None and path.is_file() else None


def keeps_nominal_structure(cal) -> bool:
    """True when ``robot.urdf`` is the nominal's own URDF with calibrated joint origins."""
    path = model_file(cal.nominal)
    return cal.nominal.dh is None and path is not None and path.suffix.lower() == ".urdf"


def robot_urdf_text(cal, *, root: str = "world") -> str:
    """``robot.urdf`` of a calibration (see the module docstring for the two layouts)."""
    _check_root(root)
    if keeps_nominal_structure(cal):
        return structured_urdf_text(cal, root=root)
    tip = "tcp" if cal.tool_from_marker else "flange"
    return urdf_text(cal.chain(), cal.base, name=f"{cal.nominal.name}_calibrated", tip_link=tip, root=root)


@dataclass(frozen=True, eq=False)
class JointOrigin:
    """One joint of ``robot.urdf`` as written: its origin in the parent link frame (SI), and the nominal's."""

    name: str
    kind: str                    #: "revolute", "prismatic" or "fixed"
    parent: str
    child: str
    origin: np.ndarray           #: (4, 4)
    nominal: np.ndarray | None   #: (4, 4), None where the nominal has no such joint (the mount, the tcp)
    axis: np.ndarray | None      #: (3,) in the joint frame, None for fixed joints


def joint_origins(cal, *, root: str = "world") -> tuple[JointOrigin, ...]:
    """The joints of ``robot.urdf`` that carry the calibration: the mount, the chain's joints, the tcp."""
    _check_root(root)
    if keeps_nominal_structure(cal):
        return _structured(cal, root)[1]
    chain, nominal = cal.chain(), chain_from_dh(cal.nominal_rows, tool_point=cal.nominal_tool_point)
    out = [JointOrigin("base_joint", "fixed", "world", "base", np.asarray(cal.base, dtype=float), None, None)] \
        if root == "world" else []
    for i, (joint, reference) in enumerate(zip(chain.joints, nominal.joints), start=1):
        out.append(JointOrigin(joint.name, joint.kind, "base" if i == 1 else f"link{i - 1}", f"link{i}", joint.origin,
                               reference.origin, joint.axis))
    tip = "tcp" if cal.tool_from_marker else "flange"
    out.append(JointOrigin(f"{tip}_joint", "fixed", f"link{chain.n_joints}", tip, chain.tool, nominal.tool, None))
    return tuple(out)


def structured_urdf_text(cal, *, root: str = "world") -> str:
    """The nominal's URDF with the calibrated joint origins, a ``tcp`` link and (``root="world"``) the mount."""
    return urdf_tree_text(_structured(cal, root)[0])


def _structured(cal, root: str):
    """The edited nominal URDF tree and the joints that changed or were added."""
    nominal = cal.nominal
    path = model_file(nominal)
    origins = calibrated_origins(cal)
    tree = read_urdf_tree(path)
    robot = tree.getroot()
    joints = {element.get("name"): element for element in robot.findall("joint")}
    links = {element.get("name") for element in robot.findall("link")}
    changed = []
    for k, joint in enumerate(nominal.joints):
        element = joints.get(joint.name)
        if element is None:
            raise ModelError(f"{path}: no joint '{joint.name}' (the nominal chain's joint {k + 1})")
        written = origin_of(element)
        folded = joint.origin @ invert_transform(written)   # fixed joints between the previous moving joint and this one
        _set_origin(element, invert_transform(folded) @ origins.origins[k])
        changed.append(JointOrigin(joint.name, joint.kind, element.find("parent").get("link"),
                                   element.find("child").get("link"), origin_of(element), written, joint.axis))
    tcp = "tcp" if "tcp" not in links else "tcp_calibrated"
    if cal.tool_from_marker:
        element = _add_fixed(robot, parent=nominal.tip_link, child=tcp, joint=f"{tcp}_joint",
                             origin=invert_transform(nominal.tool) @ origins.tool, joints=joints)
        changed.append(JointOrigin(element.get("name"), "fixed", nominal.tip_link, tcp, origin_of(element), None, None))
    if root == "world":
        element = _mount(robot, path, nominal.root_link, origins.root, joints, links)
        changed.insert(0, JointOrigin(element.get("name"), "fixed", element.find("parent").get("link"),
                                      element.find("child").get("link"), origin_of(element), None, None))
    robot.insert(0, ET.Comment(
        f" Calibrated by calibrate {__version__} ({cal.method}) from {cal.session.path}: the origins of "
        f"{', '.join(nominal.joint_names)} carry the identified geometry"
        + (", link world is the capture frame" if root == "world" else "")
        + (f", link {tcp} is the tool point" if cal.tool_from_marker else "")
        + f"; everything else is as in {path.name}. "))
    return tree, tuple(changed)


def write_robot_urdf(cal, path: str | os.PathLike, *, root: str = "world") -> None:
    """Write ``robot.urdf`` of a calibration atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(robot_urdf_text(cal, root=root), encoding="utf-8")


def _check_root(root: str) -> None:
    if root not in ROOTS:
        raise ValueError(f"unknown URDF root '{root}'; expected one of {', '.join(ROOTS)}")


def _add_fixed(robot: ET.Element, *, parent: str, child: str, joint: str, origin, joints: dict) -> ET.Element:
    name = joint
    while name in joints:
        name = f"{name}_"
    link = ET.SubElement(robot, "link", {"name": child})
    link.tail = "\n"
    element = ET.SubElement(robot, "joint", {"name": name, "type": "fixed"})
    ET.SubElement(element, "parent", {"link": parent})
    ET.SubElement(element, "child", {"link": child})
    _set_origin(element, origin)
    joints[name] = element
    return element


def _mount(robot: ET.Element, path: Path, base_link: str, mount: np.ndarray, joints: dict, links: set):
    """Make link ``world`` the capture frame: ``base_link`` at ``mount`` (4x4) in it.

    Returns the joint that carries the mount.
    """
    above = {element.find("child").get("link"): element for element in joints.values()}
    tree_roots = [name for name in links if name not in above]
    if len(tree_roots) != 1:
        raise ModelError(f"{path}: {len(tree_roots)} root links ({', '.join(sorted(tree_roots))}); a URDF has one")
    tree_root = tree_roots[0]

    def pose_in_root(link: str) -> np.ndarray:
        pose = np.eye(4)
        while link != tree_root:
            element = above[link]
            if element.get("type") != "fixed":
                raise ModelError(f"{path}: the base link '{base_link}' hangs below the moving joint "
                                 f"'{element.get('name')}', so it cannot be mounted in the capture frame; write the "
                                 "URDF rooted at the base (--urdf-root base)")
            pose = origin_of(element) @ pose
            link = element.find("parent").get("link")
        return pose

    if tree_root == "world" and base_link != "world":
        joint = above[base_link]
        parent = joint.find("parent").get("link")
        _set_origin(joint, invert_transform(pose_in_root(parent)) @ mount)
        return joint
    if "world" in links:
        raise ModelError(f"{path}: has a link 'world' that is not its root, so the capture frame cannot be added as "
                         "'world'; write the URDF rooted at the base (--urdf-root base)")
    world = ET.Element("link", {"name": "world"})
    robot.insert(0, world)
    name = "world_joint"
    while name in joints:
        name = f"{name}_"
    element = ET.Element("joint", {"name": name, "type": "fixed"})
    ET.SubElement(element, "parent", {"link": "world"})
    ET.SubElement(element, "child", {"link": tree_root})
    _set_origin(element, mount @ invert_transform(pose_in_root(base_link)))
    robot.insert(1, element)
    return element

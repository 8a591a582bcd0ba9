"""Joint origins that carry a calibrated geometry in a nominal description's own link frames.

A description of a serial robot (a URDF, a controller's kinematics file) puts one frame on each
link, with its origin on the link's joint axis and the axis direction fixed in it; the joint
origins then follow. A calibration identifies the axes (the DH/Hayati table, SI) but says nothing
about where a description chose its link frames. This module keeps that choice, so meshes stay on
their links and files written for the nominal (SRDF, MoveIt, ros2_control) still fit:

    link frame i = calibrated DH link frame i @ X_i,    X_i = (nominal DH link frame i)^-1 @ (nominal link frame i),

that is, each link frame sits relative to its calibrated joint axis exactly as the nominal's sits
relative to the nominal axis (a slide along the axis and a turn about it: the only freedom that
keeps the joint axis fixed in the frame). ``X_0`` places the root link relative to DH frame 0
the same way. The joint origins that follow make the description's forward kinematics equal the
calibrated model's at every configuration, with the nominal's joint axis directions (in their own
frames) and the nominal's zero readings.

A DH link frame i is DH frame i-1 turned by the reading of joint i (:func:`calibrate.kinematics.chain.chain_from_dh`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import ModelError
from ..kinematics.chain import REVOLUTE, SerialChain, chain_from_dh
from ..kinematics.dh import dh_from_axes
from ..kinematics.geometry import invert_transform

#: how far (m, or rad-scaled matrix entries) a description may differ from the nominal robot and still be it
SAME_ROBOT = 1e-6


@dataclass(frozen=True, eq=False)
class CalibratedOrigins:
    """A description's joints with the calibrated geometry (SI units).

    Attributes
    ----------
    structure : SerialChain
        The description whose link frames are kept (its own origins are the nominal ones).
    origins : ndarray, shape (n, 4, 4)
        Per joint, its frame in the previous link frame at zero reading, calibrated.
    root : ndarray, shape (4, 4)
        The description's root link frame in the capture frame (the base mount).
    tool : ndarray, shape (4, 4)
        The calibrated tool point in the last link frame, oriented as the description's tip frame.
    placements : ndarray, shape (n + 1, 4, 4)
        ``X_0 .. X_n``: each link frame in its (calibrated or nominal) DH link frame.
    """

    structure: SerialChain
    origins: np.ndarray
    root: np.ndarray
    tool: np.ndarray
    placements: np.ndarray

    @property
    def nominal_origins(self) -> np.ndarray:
        """The description's own joint origins, shape (n, 4, 4)."""
        return np.stack([joint.origin for joint in self.structure.joints])

    def chain(self) -> SerialChain:
        """The description with the calibrated origins, from its root link to the tool point."""
        joints = tuple(replace(joint, origin=origin.copy()) for joint, origin in zip(self.structure.joints, self.origins))
        return replace(self.structure, name=f"{self.structure.name} (calibrated)", joints=joints, tool=self.tool.copy(),
                       dh=None, dh_tool=None)


def nominal_frame0(nominal: SerialChain, home) -> np.ndarray:
    """DH frame 0 of the nominal table in the nominal's root link frame, shape (4, 4).

    The same construction as :func:`calibrate.kinematics.dh.dh_chain_rows` (frame 0 following the
    root frame); a chain built from a DH table is rooted at frame 0 itself.
    """
    if nominal.dh is not None:
        return np.eye(4)
    q = np.asarray(home, dtype=float)
    key = (id(nominal), q.tobytes())
    kept = _FRAME0.get(key)
    if kept is not None and kept[0] is nominal:          # the writers ask for it several times per calibration
        return kept[1].copy()
    points, directions = nominal.axis_lines(q)
    result = dh_from_axes(points, directions, [j.kind for j in nominal.joints], q, names=nominal.joint_names,
                          limits=[j.limits for j in nominal.joints], root_pose=np.eye(4),
                          tool_pose=nominal.tool_pose(q)[0])
    if len(_FRAME0) > 16:
        _FRAME0.clear()
    _FRAME0[key] = (nominal, result.base.copy())
    return result.base


#: the last few answers of :func:`nominal_frame0`: (id of the chain, home) -> (the chain, frame 0)
_FRAME0: dict = {}


def calibrated_origins(cal, structure: SerialChain | None = None, structure_root=None) -> CalibratedOrigins:
    """The joint origins of ``structure`` (default: the nominal itself) that carry the calibrated geometry.

    Parameters
    ----------
    cal : ArmCalibration
    structure : SerialChain, optional
        A description of the nominal robot with the same joints (same zero readings, same senses
        of motion), in its own link frames. Default ``cal.nominal``.
    structure_root : array-like, shape (4, 4), optional
        The structure's root link frame in the nominal's root link frame (default identity).

    Raises
    ------
    ModelError
        When ``structure`` does not describe the nominal robot: another joint count, or a link
        frame that does not move rigidly with the nominal's link (checked at two configurations).
    """
    nominal = cal.nominal
    structure = nominal if structure is None else structure
    structure_root = np.eye(4) if structure_root is None else np.asarray(structure_root, dtype=float)
    n = nominal.n_joints
    if structure.n_joints != n or [j.kind for j in structure.joints] != [j.kind for j in nominal.joints]:
        raise ModelError(f"{structure.name}: {structure.n_joints} joints ({_kinds(structure)}); the nominal "
                         f"{nominal.name} has {n} ({_kinds(nominal)})")
    frame0 = nominal_frame0(nominal, cal.session.home)
    nominal_dh = chain_from_dh(cal.nominal_rows, tool_point=cal.nominal_tool_point)
    configurations = np.stack([np.zeros(n), np.asarray(cal.session.home, dtype=float)])
    dh_links = frame0 @ nominal_dh.link_poses(configurations)                  # (2, n+1, 4, 4) in the nominal root
    links = structure_root @ structure.link_poses(configurations)
    placements = invert_transform(dh_links) @ links                           # X_i, twice
    for i in range(n + 1):
        spread = np.abs(placements[0, i] - placements[1, i]).max()
        if spread > SAME_ROBOT:
            raise ModelError(f"{structure.name} does not describe the nominal robot {nominal.name}: link {i} "
                             f"('{_link_name(structure, i)}') does not move with the nominal's ({spread:.3g} apart "
                             "between two configurations)")
    placements = placements[0]
    for i, joint in enumerate(structure.joints, start=1):
        turned = placements[i][:3, :3] @ joint.axis
        off_axis = np.hypot(*placements[i][:2, 3]) if joint.kind == REVOLUTE else 0.0
        if np.abs(turned - [0.0, 0.0, 1.0]).max() > SAME_ROBOT or off_axis > SAME_ROBOT:
            raise ModelError(f"{structure.name}: the frame of joint '{joint.name}' is not on the nominal's axis "
                             f"{i} (axis off by {np.abs(turned - [0.0, 0.0, 1.0]).max():.3g}, origin {off_axis:.3g} m)")
    calibrated_dh = cal.chain()
    frames = calibrated_dh.link_poses(np.zeros(n))[0] @ placements             # link frames in calibrated frame 0
    origins = invert_transform(frames[:-1]) @ frames[1:]
    tool_point = calibrated_dh.tool_pose(np.zeros(n))[0][:, 3]
    tool = np.eye(4)
    tool[:3, :3] = structure.tool[:3, :3]
    tool[:3, 3] = (invert_transform(frames[-1]) @ tool_point)[:3]
    return CalibratedOrigins(structure=structure, origins=origins, root=np.asarray(cal.base) @ placements[0],
                             tool=tool, placements=placements)


def _kinds(chain: SerialChain) -> str:
    return "".join(j.kind[0].upper() for j in chain.joints)


def _link_name(chain: SerialChain, i: int) -> str:
    return chain.root_link if i == 0 else f"child of {chain.joints[i - 1].name}"

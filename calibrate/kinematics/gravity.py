"""Gravity torques of a serial chain from its links' masses: what makes a real arm's joints deflect.

A real arm is not rigid: its joints (gears, bearings, the links themselves, lumped at the joints)
give way under the torque of gravity. The deflection of joint j is modelled, as in elastostatic
calibration of industrial robots (Klimchik, Pashkevich et al.), as ``c_j * tau_j(q)``: a compliance
``c_j`` (rad/(N m)) times the generalised gravity force on joint j at configuration ``q``::

    tau_j(q) = a_j . sum_{i >= j} (p_i(q) - o_j(q)) x (m_i g)        (revolute; prismatic: a_j . sum m_i g)

``a_j`` and ``o_j`` the joint's axis and origin, ``m_i`` and ``p_i`` the mass and centre of mass of
link i (moved by joint i), ``g`` the gravity vector in the chain's root frame. The torques come from
the nominal model: its masses are the only ones known, and the calibrated geometry differs from it
by millimetres, which changes a torque by parts in a thousand. Only the products ``c_j m`` are
identifiable: a mass wrong by a factor scales the identified compliance by its inverse.

:class:`LinkMasses` holds the masses; :func:`chain_masses` finds them for a chain: a DH table's
``mass``/``centre`` per ``[[joint]]`` (and ``gravity``, ``[payload]``), or a URDF's ``<inertial>``
elements (read through Pinocchio, every link below a chain joint included, branches off the chain
at their zero configuration).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ModelError
from .chain import PRISMATIC, SerialChain
from .rating import rated_payload_value

#: standard gravity in the root frame of a robot standing on the floor (its z axis up), m/s^2
STANDARD_GRAVITY = (0.0, 0.0, -9.80665)


@dataclass(frozen=True, eq=False)
class LinkMasses:
    """The masses a chain's joints carry.

    Attributes
    ----------
    masses : ndarray, shape (n,)
        Mass of link i (the body joint i moves, with everything fixed to it), kg.
    centres : ndarray, shape (n, 3)
        Its centre of mass in the link frame of :meth:`SerialChain.link_poses` (index i + 1), m.
    gravity : ndarray, shape (3,)
        Gravity in the chain's root frame, m/s^2.
    source : str
        Where the masses were declared (for reports).
    """

    masses: np.ndarray
    centres: np.ndarray
    gravity: np.ndarray
    source: str = ""
    payload: tuple | None = None      #: (kg, centre (3,) in the last link frame, m) added by :meth:`with_payload`

    def with_payload(self, mass: float, centre) -> "LinkMasses":
        """These masses with a payload of ``mass`` (kg) at ``centre`` (m, last link frame) added to the last link."""
        masses, centres = self.masses.copy(), self.centres.copy()
        total = masses[-1] + mass
        if total > 0:
            centres[-1] = (masses[-1] * centres[-1] + mass * np.asarray(centre, dtype=float)) / total
        masses[-1] = total
        return LinkMasses(masses=masses, centres=centres, gravity=self.gravity, source=self.source,
                          payload=(float(mass), np.asarray(centre, dtype=float).copy()))


def gravity_torques(chain: SerialChain, masses: LinkMasses, q) -> np.ndarray:
    """The generalised gravity force on every joint at configurations ``q`` (m, n) (or (n,)): (m, n), N m or N.

    The force gravity exerts (the negative of the holding torque a controller's gravity
    compensation applies): a joint of compliance c > 0 deflects by ``c * tau``.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    poses = chain.link_poses(q)                                             # (m, n + 1, 4, 4)
    n = chain.n_joints
    centres = np.einsum("mnij,nj->mni", poses[:, 1:, :3, :3], masses.centres) + poses[:, 1:, :3, 3]
    forces = masses.masses[:, None] * masses.gravity[None, :]               # (n, 3)
    out = np.empty((q.shape[0], n))
    for j, joint in enumerate(chain.joints):
        frame = poses[:, j] @ joint.origin
        axis = frame[:, :3, :3] @ joint.axis
        if joint.kind == PRISMATIC:
            out[:, j] = axis @ forces[j:].sum(axis=0)
            continue
        arms = centres[:, j:] - frame[:, None, :3, 3]                        # (m, n - j, 3)
        moment = np.cross(arms, forces[None, j:]).sum(axis=1)
        out[:, j] = (moment * axis).sum(axis=1)
    return out


#: a gravity torque at most this (N m) is no load: the rounding of a zero moment (a link whose centre lies on its
#: joint's axis: a flange, a vertical first axis) is about 1e-13 N m, any real load on an arm millions of times more
UNLOADED = 1e-9


def load_side(torques) -> np.ndarray:
    """The side gravity pushes each joint to (+1, -1), 0 where it exerts no torque (within ``UNLOADED``).

    A gear's play is taken up on that side, ``b sign(tau) / 2`` (:mod:`calibrate.arm.compliance`); where no torque
    loads the joint the play's position is not set by gravity and the model leaves it centred. ``np.sign`` of a
    rounded zero would instead throw the joint by half its play to a side chosen by the last bit.
    """
    torques = np.asarray(torques, dtype=float)
    return np.where(np.abs(torques) > UNLOADED, np.sign(torques), 0.0)


def _number_list(value, count: int, where: str) -> np.ndarray:
    if not (isinstance(value, list) and len(value) == count and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
        raise ModelError(f"{where}: expected {count} finite numbers, found {value!r}"[:300])
    return np.array(value, dtype=float)


#: the largest link or payload mass (kg), centre offset (m) and gravity (m/s^2) a robot file may declare: far
#: beyond any arm, but finite values such as 1e300 overflow the torques
MASS_BOUND, CENTRE_BOUND, GRAVITY_BOUND = 1e6, 1e3, 1e3


def _within(values: np.ndarray, bound: float, where: str, what: str) -> np.ndarray:
    if np.abs(values).max(initial=0.0) > bound:
        raise ModelError(f"{where}: {np.abs(values).max():g} is beyond {bound:g}; expected {what}")
    return values


def _mass(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ModelError(f"{where}: expected a mass in kg (a finite number >= 0), found {value!r}"[:300])
    return float(value)


def _link_mass(value, where: str) -> float:
    """A mass a robot file declares: :func:`_mass`, at most :data:`MASS_BOUND`."""
    return float(_within(np.array([_mass(value, where)]), MASS_BOUND, where, "a mass in kg")[0])


def payload_from_toml(table, where: str, to_m: float = 1.0) -> tuple[float, np.ndarray]:
    """``[payload]``: ``mass`` (kg) and ``centre`` ([x, y, z] in the last link frame, file length unit) -> (kg, m)."""
    if not isinstance(table, dict) or set(table) - {"mass", "centre"} or "mass" not in table:
        raise ModelError(f"{where}: expected a table with mass (kg) and centre ([x, y, z], last link frame), "
                         f"found {table!r}"[:300])
    return _mass(table["mass"], f"{where}: mass"), _number_list(table.get("centre", [0.0, 0.0, 0.0]), 3,
                                                                 f"{where}: centre") * to_m


def _dh_masses(chain: SerialChain, path: Path) -> LinkMasses | None:
    """The masses of a DH table file, or None when it declares none.

    Per ``[[joint]]``: ``mass`` (kg) of the link the joint moves and ``centre`` ([x, y, z], the file's length
    unit) in the DH frame at that row's end (standard DH: frame i, at the link's far end, as Corke's
    toolbox takes ``r``); ``[payload]``'s centre in the last DH frame (the flange); ``gravity`` in frame 0.
    """
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError):
        return None
    entries = doc.get("joint") or []
    if not any(isinstance(e, dict) and "mass" in e for e in entries):
        if "payload" in doc or "gravity" in doc:
            raise ModelError(f"{path}: [payload] or gravity is declared but no joint has a mass: declare mass "
                             "(kg) and centre per [[joint]] for the gravity torques")
        return None
    to_m = {"m": 1.0, "mm": 1e-3, "cm": 1e-2}.get(doc.get("length_unit", "m"), 1.0)
    n = chain.n_joints
    masses, centres = np.zeros(n), np.zeros((n, 3))
    for k, entry in enumerate(entries[:n]):
        if "mass" not in entry:
            raise ModelError(f"{path}: joint {k + 1}: mass: missing; a table that declares masses declares one per "
                             "joint (kg, the link the joint moves; 0 for a massless link)")
        masses[k] = _link_mass(entry["mass"], f"{path}: joint {k + 1}: mass")
        centre = _within(_number_list(entry.get("centre", [0.0, 0.0, 0.0]), 3, f"{path}: joint {k + 1}: centre") * to_m,
                         CENTRE_BOUND, f"{path}: joint {k + 1}: centre", "a centre within a kilometre of its frame (m)")
        centres[k] = _from_dh_frame(chain, k, centre)
    gravity = _within(_number_list(doc.get("gravity", list(STANDARD_GRAVITY)), 3, f"{path}: gravity"), GRAVITY_BOUND,
                      f"{path}: gravity", "an acceleration in m/s^2")
    out = LinkMasses(masses=masses, centres=centres, gravity=gravity, source=str(path))
    if "payload" in doc:
        mass, centre = payload_from_toml(doc["payload"], f"{path}: [payload]", to_m)
        _link_mass(mass, f"{path}: [payload]: mass")
        _within(centre, CENTRE_BOUND, f"{path}: [payload]: centre", "a centre within a kilometre of the flange (m)")
        out = out.with_payload(mass, _from_dh_frame(chain, n - 1, centre))
    return out


def _from_dh_frame(chain: SerialChain, k: int, point: np.ndarray) -> np.ndarray:
    """A point given in DH frame k + 1 (where row k ends: the frame a DH table's user knows) in link k's frame."""
    pose = chain.dh[k].constant_pose()
    return pose[:3, :3] @ point + pose[:3, 3]


def _urdf_masses(chain: SerialChain, path: Path) -> LinkMasses | None:
    """The masses of a URDF's links below each chain joint (branches at zero): read directly
    (:func:`calibrate.kinematics.urdf_chain.direct_masses`, no Pinocchio import, 0.2 s) where the file is
    plain enough to be sure, else Pinocchio's inertias."""
    from .urdf_chain import direct_masses

    direct = direct_masses(path, [joint.name for joint in chain.joints], chain.root_link)
    if direct is not None:
        masses, centres, rotation = direct
        if not masses.any():
            return None
        return LinkMasses(masses=masses, centres=centres, gravity=rotation.T @ np.asarray(STANDARD_GRAVITY),
                          source=f"{path} (URDF inertials)")
    return _pinocchio_masses(chain, path)


def _pinocchio_masses(chain: SerialChain, path: Path) -> LinkMasses | None:
    """:func:`_urdf_masses` through Pinocchio's inertias (the reference reader)."""
    import pinocchio as pin

    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError):
        return None
    ids = {model.names[i]: i for i in range(1, model.njoints)}
    if not all(joint.name in ids for joint in chain.joints):
        return None
    chain_ids = [ids[joint.name] for joint in chain.joints]
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    masses, centres = np.zeros(chain.n_joints), np.zeros((chain.n_joints, 3))
    owner = {}
    for jid in range(1, model.njoints):      # each joint's bodies go to the last chain joint above it
        k, parent = None, jid
        while parent > 0 and k is None:
            if parent in chain_ids:
                k = chain_ids.index(parent)
            parent = model.parents[parent]
        owner[jid] = k
    for jid, k in owner.items():
        inertia = model.inertias[jid]
        if k is None or inertia.mass <= 0:
            continue
        # the body's centre in chain joint k's frame, the branch between them at its neutral configuration
        relative = data.oMi[chain_ids[k]].inverse() * data.oMi[jid]
        centre = relative.act(np.asarray(inertia.lever))
        total = masses[k] + inertia.mass
        centres[k] = (masses[k] * centres[k] + inertia.mass * centre) / total
        masses[k] = total
    if not masses.any():
        return None
    # gravity (the URDF's world z down) in the chain's root frame: the root link's placement at zero
    root = model.getFrameId(chain.root_link) if model.existFrame(chain.root_link) else None
    pin.updateFramePlacements(model, data)
    rotation = np.eye(3) if root is None else np.asarray(data.oMf[root].rotation)
    gravity = rotation.T @ np.asarray(STANDARD_GRAVITY)
    return LinkMasses(masses=masses, centres=centres, gravity=gravity, source=f"{path} (URDF inertials)")


def rated_payload(chain: SerialChain) -> float | None:
    """The rated payload (kg) a DH table declares (``rated_payload``), or None (not declared, or a URDF)."""
    path = Path(chain.source)
    if path.suffix.lower() != ".toml" or not path.is_file():
        return None
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError):
        return None
    if "rated_payload" not in doc:
        return None
    return rated_payload_value(doc["rated_payload"], f"{path}: rated_payload")


def flange_payload(chain: SerialChain, masses: LinkMasses, mass: float, centre) -> LinkMasses:
    """``masses`` with a payload of ``mass`` (kg) whose centre is given in the chain's tool frame (the flange
    for a tool point at the flange), m."""
    point = chain.tool[:3, :3] @ np.asarray(centre, dtype=float) + chain.tool[:3, 3]
    return masses.with_payload(mass, point)


def chain_masses(chain: SerialChain) -> LinkMasses | None:
    """The masses of ``chain``'s links from the file it was loaded from, or None when the file declares none."""
    source = chain.source
    if source.startswith("example-robot-data:"):
        from .chain import EXAMPLE_ROBOTS, example_robot_data_dir

        name = source.split(":", 1)[1]
        if name not in EXAMPLE_ROBOTS:
            return None
        path = example_robot_data_dir() / EXAMPLE_ROBOTS[name][0]
    else:
        path = Path(source)
    if not path.is_file():
        return None
    if path.suffix.lower() == ".toml":
        return _dh_masses(chain, path)
    if path.suffix.lower() == ".urdf":
        return _urdf_masses(chain, path)
    return None

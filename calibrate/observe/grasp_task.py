"""The direct kinematics ``x = k(q)`` of the seed's section 4.3 for a tracked hand, as a task of :func:`calibrate.ik.solve_ik`.

``q`` is the hand pose and every finger's joints: ``(dp (3), dr (3), theta_1..4 of each finger)``,
where the hand pose is ``T^b_w(q) = [exp([dr]x) R0, o0 + dp]`` about the measured pose ``(R0, o0)``
(the dorsum frame w in the capture frame b; ``dr`` a rotation vector in b, rad; ``dp`` in m).
``x`` stacks, for each finger asked for, the capture-frame position of a point fixed in its last
phalanx (the pad's point nearest the object, m) and, where its orientation is asked for too, the
two components of its pad's normal (the phalanx frame's +y) across the goal normal ``n``, whose
goal is 0 (the seed's ``n(1:2)``: two rows, the rank of a direction; three rows of rank 2 would
leave the pseudo-inverse a singular value of rounding noise to amplify).

The Jacobian is numerical (central differences), as the seed's: ``k`` is the only thing a new
hand model would change. The class has the members :func:`~calibrate.ik.solve_ik` uses of a
:class:`~calibrate.ik.Task` (``chain.joints``, ``chain.limits``, ``rows``, ``jacobian``, ``error``);
its "tool" is the stacked ``k(q)`` itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..hand.model import finger_frames
from ..hand.urdf import HAND_LIMITS
from ..kinematics.chain import PRISMATIC, REVOLUTE

#: central-difference step of the numerical Jacobian (m and rad)
STEP = 1e-6


def rotations_from_vectors(vectors: np.ndarray) -> np.ndarray:
    """Rodrigues: rotation matrices (B, 3, 3) of rotation vectors (B, 3) (axis times angle, rad)."""
    v = np.asarray(vectors, dtype=float)
    angle = np.linalg.norm(v, axis=1)
    safe = np.where(angle > 1e-12, angle, 1.0)
    k = v / safe[:, None]
    skew = np.zeros((len(v), 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    skew = skew - np.swapaxes(skew, 1, 2)
    s, c = np.sin(angle)[:, None, None], (1 - np.cos(angle))[:, None, None]
    out = np.eye(3) + s * skew + c * skew @ skew
    small = angle <= 1e-12
    if small.any():  # first order: I + [v]x
        vs = v[small]
        first = np.repeat(np.eye(3)[None], small.sum(), axis=0)
        first[:, 0, 1], first[:, 0, 2], first[:, 1, 2] = -vs[:, 2], vs[:, 1], -vs[:, 0]
        first[:, 1, 0], first[:, 2, 0], first[:, 2, 1] = vs[:, 2], -vs[:, 1], vs[:, 0]
        out[small] = first
    return out


@dataclass(frozen=True)
class _Joint:
    kind: str


@dataclass(frozen=True, eq=False)
class _Variables:
    """What :func:`calibrate.ik.solve_ik` reads of a chain: joint kinds (for whole turns), limits, a name."""

    joints: tuple
    limits: np.ndarray
    name: str = "the hand (pose and finger joints)"

    @property
    def n_joints(self) -> int:
        return len(self.joints)


def hand_variables(n_fingers: int) -> _Variables:
    """The 6 pose variables (unlimited) and 4 joints per finger (the anatomical ranges of ``hand.urdf``)."""
    abduction, flexion = HAND_LIMITS["abduction"], HAND_LIMITS["flexion"]
    limits = [(-np.inf, np.inf)] * 6 + [abduction, flexion, flexion, flexion] * n_fingers
    joints = tuple(_Joint(PRISMATIC) for _ in range(6)) + tuple(_Joint(REVOLUTE) for _ in range(4 * n_fingers))
    return _Variables(joints=joints, limits=np.array(limits, dtype=float))


@dataclass(frozen=True, eq=False)
class GraspTask:
    """Pad points (and normals) of some fingers of a hand at a measured pose.

    Attributes
    ----------
    bases, lengths : ndarray, shapes (n_fingers, 4, 4) and (n_fingers, 3)
        Every finger's T^w_0 and a2..a4 (m).
    pose : ndarray, shape (4, 4)
        The measured hand pose T^b_w (the origin of ``dr`` and ``dp``).
    fingers : tuple of int
        Fingers whose pad point is asked for, in the order of ``points`` and ``goals``.
    points : ndarray, shape (k, 3)
        The point in each finger's last phalanx frame (DH frame 4), m.
    aligned : tuple of bool
        Per finger asked for, whether its pad normal is asked for too.
    across : ndarray, shape (a, 2, 3)
        Per aligned finger two unit vectors normal to its goal normal (the normal's rows are these
        components of the pad normal; their goal is 0).
    goal : ndarray, shape (rows,)
        ``x_goal``: the points' goal positions (m; one number for a sliding finger: its goal's height along
        its normal) then zeros for the aligned fingers' normals.
    sliding : tuple of bool
        Per finger asked for, whether only its point's height along ``normals`` is asked (one row: the
        point may slide across the normal, on the surface it touches); empty: none slides.
    normals : ndarray, shape (k, 3)
        The unit normal of each sliding finger (rows of the others unused).
    """

    bases: np.ndarray
    lengths: np.ndarray
    pose: np.ndarray
    fingers: tuple
    points: np.ndarray
    aligned: tuple
    across: np.ndarray
    goal: np.ndarray
    sliding: tuple = ()
    normals: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "chain", hand_variables(len(self.bases)))
        sliding = tuple(self.sliding) or (False,) * len(self.fingers)
        if len(sliding) != len(self.fingers):
            raise ValueError(f"sliding has {len(sliding)} entries for {len(self.fingers)} fingers")
        object.__setattr__(self, "sliding", sliding)

    @property
    def rows(self) -> tuple:
        points = sum(1 if s else 3 for s in self.sliding)
        return tuple(range(points + 2 * sum(self.aligned)))

    @property
    def n_rows(self) -> int:
        return len(self.rows)

    @property
    def n_joints(self) -> int:
        return 6 + 4 * len(self.bases)

    def hand_poses(self, q: np.ndarray) -> np.ndarray:
        """T^b_w (B, 4, 4) at ``q`` (B, n)."""
        poses = np.repeat(np.eye(4)[None], len(q), axis=0)
        poses[:, :3, :3] = rotations_from_vectors(q[:, 3:6]) @ self.pose[:3, :3]
        poses[:, :3, 3] = self.pose[:3, 3] + q[:, :3]
        return poses

    def phalanx_frames(self, q: np.ndarray, fingers) -> np.ndarray:
        """DH frame 4 in b (B, len(fingers), 4, 4) of the given fingers at ``q`` (B, n)."""
        hand = self.hand_poses(q)
        out = np.empty((len(q), len(fingers), 4, 4))
        for i, f in enumerate(fingers):
            tip = finger_frames(self.bases[f], self.lengths[f], q[:, 6 + 4 * f:10 + 4 * f])[:, 4]
            out[:, i] = hand @ tip
        return out

    def values(self, q: np.ndarray) -> np.ndarray:
        """``k(q)`` (B, rows)."""
        q = np.atleast_2d(q)
        frames = self.phalanx_frames(q, self.fingers)
        points = np.einsum("bfij,fj->bfi", frames[..., :3, :3], self.points) + frames[..., :3, 3]
        parts = [points[:, i] if not s else points[:, i] @ self.normals[i][:, None]
                 for i, s in enumerate(self.sliding)]
        aligned = [i for i, a in enumerate(self.aligned) if a]
        if aligned:
            normals = frames[:, aligned][..., :3, 1]                                # (B, a, 3)
            parts.append(np.einsum("aki,bai->bak", self.across, normals).reshape(len(q), -1))
        return np.concatenate(parts, axis=1) if parts else np.zeros((len(q), 0))

    def jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        """The numerical Jacobian (B, rows, n) and ``k(q)`` (B, rows) at ``q`` (B, n)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n = q.shape[1]
        steps = np.eye(n) * STEP
        probes = np.concatenate([q[:, None] + steps[None], q[:, None] - steps[None], q[:, None]], axis=1)
        values = self.values(probes.reshape(-1, n)).reshape(len(q), 2 * n + 1, -1)
        jacobian = (values[:, :n] - values[:, n:2 * n]).transpose(0, 2, 1) / (2 * STEP)
        return jacobian, values[:, -1]

    def error(self, values, targets) -> np.ndarray:
        """``x_goal - k(q)`` (B, rows); ``targets`` (solve_ik's, unused: the goal is the task's own)."""
        return self.goal[None] - np.asarray(values, dtype=float)

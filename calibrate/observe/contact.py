"""The collision checker of the seed's Algorithm 2: a finger's tactile pad against an object, with coal.

A pad is the seed's "thin plate modelling the expected contact area" of a finger: a box in the
last phalanx's frame (DH frame 4: origin at the fingertip, x along the phalanx, y towards the
palm, z sideways). An object is the convex hull of its mesh (coal's GJK/EPA give a signed
distance, and a penetration depth, between convex shapes; a concave object such as a cup's
inside is handled as its hull).

:func:`check_contact` returns the seed's ``(n, coll, d, p0)``: ``d`` the signed distance (m,
negative in penetration), ``p0`` the point of the pad nearest the object (deepest inside it in
penetration), ``n`` the unit normal from the pad towards the object, such that
``p = p0 + d n`` lies on the object's surface in both cases (the seed's section 4.2). Units: m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: the seed names its tactile sensor (Pressure Profile FingerTPS) but gives no size: these defaults are ours, a
#: fingertip pad of 14 mm along the phalanx, 12 mm across, 2 mm thick, centred 9 mm behind the tip on the palmar
#: side (7 mm below the phalanx's axis), m
PAD_SIZE = (0.014, 0.002, 0.012)          #: along x (the phalanx), y (thickness, the pad's normal), z (across)
PAD_CENTRE = (-0.009, 0.007, 0.0)         #: in DH frame 4


@dataclass(frozen=True, eq=False)
class Pad:
    """A finger's tactile pad: a box of ``size`` (3,) (x, y = thickness, z; m) centred at ``centre`` (3,)
    of the last phalanx frame; its normal is that frame's +y (towards the palm side, where it touches)."""

    size: np.ndarray
    centre: np.ndarray

    @property
    def thickness(self) -> float:
        return float(self.size[1])

    def pose_in_phalanx(self) -> np.ndarray:
        """T^4_pad (4, 4)."""
        pose = np.eye(4)
        pose[:3, 3] = self.centre
        return pose


def default_pad() -> Pad:
    return Pad(size=np.array(PAD_SIZE), centre=np.array(PAD_CENTRE))


@dataclass(frozen=True, eq=False)
class ContactCheck:
    """Algorithm 2's answer for one pad and one object (capture frame, m)."""

    distance: float            #: signed: negative is a penetration depth
    pad_point: np.ndarray      #: p0 (3,)
    object_point: np.ndarray   #: p = p0 + d n (3,)
    normal: np.ndarray         #: n (3,), unit, from the pad towards the object

    @property
    def colliding(self) -> bool:
        return self.distance < 0.0


def pad_shape(pad: Pad):
    """The coal box of a pad."""
    import coal

    return coal.Box(*(float(v) for v in pad.size))


def convex_shape(vertices):
    """The coal convex hull of mesh vertices (k, 3), m."""
    import coal

    points = coal.StdVec_Vec3s()
    points.extend([np.asarray(v, dtype=float) for v in np.asarray(vertices, dtype=float)])
    return coal.Convex.convexHull(points, False, "")


def check_contact(pad_geometry, pad_pose: np.ndarray, object_geometry, object_pose: np.ndarray) -> ContactCheck:
    """Algorithm 2 for a pad at ``pad_pose`` (4, 4) and an object at ``object_pose`` (4, 4), both in the
    capture frame: signed distance, nearest (or deepest) points and the normal, with coal."""
    import coal

    request, result = coal.DistanceRequest(), coal.DistanceResult()
    a = coal.Transform3s(np.ascontiguousarray(pad_pose[:3, :3]), np.ascontiguousarray(pad_pose[:3, 3]))
    b = coal.Transform3s(np.ascontiguousarray(object_pose[:3, :3]), np.ascontiguousarray(object_pose[:3, 3]))
    distance = float(coal.distance(pad_geometry, a, object_geometry, b, request, result))
    p0 = np.array(result.getNearestPoint1(), dtype=float)
    p = np.array(result.getNearestPoint2(), dtype=float)
    normal = np.array(result.normal, dtype=float)
    length = float(np.linalg.norm(normal))
    if not (math.isfinite(length) and length > 0.5):  # touching exactly: the direction of the points, else the pad's
        gap = p - p0
        normal = gap / np.linalg.norm(gap) if np.linalg.norm(gap) > 0 else pad_pose[:3, 1].copy()
    else:
        normal = normal / length
    return ContactCheck(distance=distance, pad_point=p0, object_point=p0 + distance * normal, normal=normal)

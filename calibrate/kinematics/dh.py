"""Joint axis lines to Denavit-Hartenberg (or Hayati) rows, in closed form (seed, section 5.3.4-5.3.6).

Input: the n joint axis lines (point, unit direction) at the home configuration, in any frame
(the capture frame for a calibration). Joint j turns about (slides along) ``z_{j-1}``. For each
consecutive pair of axes, ``par = | |v_j . v_{j+1}| - 1 |`` decides the construction:

- ``par > near_parallel`` (default 1e-3): standard DH. ``x_j`` along the common normal, ``O_j``
  its foot on axis j+1; ``d_j`` and ``a_j`` the distances along ``z_{j-1}`` and ``x_j``.
- ``par <= near_parallel``: Hayati. ``O_j`` is where axis j+1 meets the plane normal to axis j
  through ``O_{j-1}`` (eq. 5.22), so ``d_j = 0`` (the convention fixes it; the data cannot),
  ``x_j`` points from ``O_{j-1}`` to ``O_j``, and ``alpha_j``, ``beta_j`` turn ``z_{j-1}`` onto
  ``z_j`` (``Rx(alpha) Ry(beta)``). Below ``parallel`` (1e-6) the row is labelled a parallel DH
  row; ``beta`` is kept there too, so the row reproduces the two lines exactly.

The joint offset of a revolute joint is the frame's ``theta`` at home minus the home reading; of
a prismatic joint, ``d`` at home minus the reading. A prismatic axis has no location of its own:
its line is taken through the point where the neighbouring axes' projections along it cross, so
that ``a`` of both neighbouring rows is as small as the geometry allows (section 5.3.3).

The gauge the data cannot fix is set by a reference table (the nominal model): frame 0 sits on
axis 1 so that ``d_1`` and the offset ``theta_1`` equal the reference's, and the last row
(``a_n``, ``alpha_n``, ``d_n``, ``theta_n``: frame n has no axis after it) is the reference's. Where
the sign of ``x_j`` is free (intersecting axes) or flips ``a_j``, it is chosen to lie closest to
the reference row, so the calibrated table lines up with the nominal one row by row (``a`` may be
negative). Without a reference, frames 0 and n follow given root and tool poses instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import FitError
from .chain import PRISMATIC, REVOLUTE, DHRow, SerialChain
from .geometry import orthonormal_basis, rot_x, rot_y, rot_z, rotation_about, transform


@dataclass(frozen=True)
class ParallelThresholds:
    """Thresholds on ``| |v1.v2| - 1 |`` (the seed's values, chosen there by simulation)."""

    parallel: float = 1e-6
    near_parallel: float = 1e-3


@dataclass(frozen=True, eq=False)
class DHResult:
    """A DH table identified from axis lines, with the frames it implies.

    Attributes
    ----------
    rows : tuple of DHRow
    base : ndarray, shape (4, 4)
        DH frame 0 in the frame of the input lines.
    frames : ndarray, shape (n + 1, 4, 4)
        DH frames 0..n at the home configuration, in the frame of the input lines.
    parallelism : ndarray, shape (n - 1,)
        ``| |v_j . v_{j+1}| - 1 |`` for each consecutive pair.
    kinds : tuple of str
        Per row: "DH", "DH-parallel" or "Hayati".
    """

    rows: tuple[DHRow, ...]
    base: np.ndarray
    frames: np.ndarray
    parallelism: np.ndarray
    kinds: tuple[str, ...]


def _wrap(angle: float) -> float:
    return float((angle + math.pi) % (2 * math.pi) - math.pi)


def _angle_about(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> float:
    """Signed angle turning unit vector ``a`` onto ``b`` about ``axis``."""
    return math.atan2(float(np.cross(a, b) @ axis), float(a @ b))


def common_normal(p1, v1, p2, v2) -> tuple[np.ndarray, np.ndarray]:
    """Feet of the common normal of two non-parallel lines (eq. 5.20-5.21): on line 1, on line 2."""
    c = float(v1 @ v2)
    r = p1 - p2
    t1, t2 = np.linalg.solve(np.array([[-1.0, c], [-c, 1.0]]), np.array([r @ v1, r @ v2]))
    return p1 + t1 * v1, p2 + t2 * v2


def parallelism(v1, v2) -> float:
    """``| |v1 . v2| - 1 |`` of two unit vectors (0 for parallel lines)."""
    return abs(abs(float(v1 @ v2)) - 1.0)


def _frame(rotation: np.ndarray, origin: np.ndarray) -> np.ndarray:
    return transform(rotation, origin)


def _row_hayati(previous: np.ndarray, point: np.ndarray, direction: np.ndarray, flip: bool, d: float = 0.0):
    """Hayati construction of frame j from frame j-1 and axis j+1; returns (theta, a, alpha, beta, d, frame).

    The plane normal to axis j passes through ``O_{j-1} + d z_{j-1}``: ``d = 0`` for a revolute
    joint (the seed's convention); a prismatic joint's ``d`` at home, which the lines cannot fix.
    """
    z_prev, x_prev, origin_prev = previous[:3, 2], previous[:3, 0], previous[:3, 3]
    origin_prev = origin_prev + d * z_prev
    t = float((origin_prev - point) @ z_prev) / float(direction @ z_prev)
    origin = point + t * direction
    delta = origin - origin_prev
    delta = delta - (delta @ z_prev) * z_prev
    a = float(np.linalg.norm(delta))
    x_dir = delta / a if a > 1e-12 else x_prev
    if flip:
        x_dir, a = -x_dir, -a
    theta = _angle_about(x_prev, x_dir, z_prev)
    turned = previous[:3, :3] @ rot_z(theta)
    zx, zy, zz = turned.T @ direction
    beta = math.atan2(zx, math.hypot(zy, zz))
    alpha = math.atan2(-zy, zz)
    rotation = turned @ rot_x(alpha) @ rot_y(beta)
    return theta, a, alpha, beta, d, _frame(rotation, origin_prev + a * (turned[:, 0]))


def _row_dh(previous: np.ndarray, point: np.ndarray, direction: np.ndarray, flip: bool, d: float = 0.0):
    """Standard DH construction of frame j; returns (theta, a, alpha, beta=0, d, frame)."""
    z_prev, x_prev, origin_prev = previous[:3, 2], previous[:3, 0], previous[:3, 3]
    foot_prev, foot = common_normal(origin_prev, z_prev, point, direction)
    normal = foot - foot_prev
    a = float(np.linalg.norm(normal))
    if a > 1e-12:
        x_dir = normal / a
    else:
        x_dir = np.cross(z_prev, direction)
        x_dir /= np.linalg.norm(x_dir)
    if flip:
        x_dir, a = -x_dir, -a
    d = float((foot_prev - origin_prev) @ z_prev)
    theta = _angle_about(x_prev, x_dir, z_prev)
    alpha = _angle_about(z_prev, direction, x_dir)
    rotation = np.column_stack([x_dir, np.cross(direction, x_dir), direction])
    return theta, a, alpha, 0.0, d, _frame(rotation, foot_prev + a * x_dir)


def _joint_home_value(kind: str, home: float) -> tuple[float, float]:
    """(added to theta, added to d) by the home reading."""
    return (home, 0.0) if kind == REVOLUTE else (0.0, home)


def _place_prismatic_lines(points, directions, kinds, near_parallel: float) -> np.ndarray:
    """Give each prismatic axis a location (section 5.3.3: the motion alone has none).

    Parallel to the next axis: on that axis (the thesis' "axis of the first following revolute
    joint"), through its foot of the common normal with the previous axis. Otherwise through the point where the neighbouring axes, projected along the
    prismatic direction, cross, so both neighbouring ``a`` are as small as the geometry allows.
    A last prismatic joint keeps its point (the mean of a marker on the last link).
    """
    points = points.copy()
    n = len(points)
    for j in range(n):
        if kinds[j] != PRISMATIC:
            continue
        v = directions[j]
        if j + 1 < n and parallelism(v, directions[j + 1]) <= near_parallel:
            # on axis j+1, at a point the lines fix: its foot of the common normal with axis j-1
            nxt, nxt_dir = points[j + 1], directions[j + 1]
            if j > 0 and parallelism(directions[j - 1], nxt_dir) > near_parallel:
                _, points[j] = common_normal(points[j - 1], directions[j - 1], nxt, nxt_dir)
            else:
                points[j] = nxt + ((points[j] - nxt) @ nxt_dir) * nxt_dir
            continue
        u, w = orthonormal_basis(v)
        lines2d = []
        for k in (j - 1, j + 1):
            if 0 <= k < n:
                p = np.array([points[k] @ u, points[k] @ w])
                d = np.array([directions[k] @ u, directions[k] @ w])
                lines2d.append((p, d / np.linalg.norm(d)))
        if len(lines2d) == 2 and abs(lines2d[0][1][0] * lines2d[1][1][1] - lines2d[0][1][1] * lines2d[1][1][0]) > 1e-9:
            (p1, d1), (p2, d2) = lines2d
            s = np.linalg.solve(np.column_stack([d1, -d2]), p2 - p1)[0]
            crossing = p1 + s * d1
            points[j] = crossing[0] * u + crossing[1] * w + (points[j] @ v) * v
    return points


def dh_from_axes(points, directions, kinds, home, *, names=None, limits=None, reference=None,
                 root_pose=None, tool_pose=None, sign_reference=None,
                 thresholds: ParallelThresholds = ParallelThresholds()) -> DHResult:
    """DH/Hayati rows from joint axis lines at the home configuration.

    Parameters
    ----------
    points, directions : array-like, shape (n, 3)
        A point on each axis and its unit direction (oriented: positive readings turn
        right-handed about it), in one frame.
    kinds : sequence of str
        "revolute" or "prismatic" per joint.
    home : array-like, shape (n,)
        Readings at which the lines were observed (rad or m).
    reference : sequence of DHRow, optional
        The nominal table that sets the gauge (see module docstring).
    root_pose, tool_pose : ndarray, shape (4, 4), optional
        Without a reference: the frame whose origin (projected on axis 1) and x axis fix frame 0,
        and the tool frame that fixes frame n in the same way.
    sign_reference : sequence of DHRow, optional
        With root and tool poses: a table whose rows choose the sign of each ``x`` (not the
        gauge), so two descriptions of one robot line up row by row.
    """
    points = np.asarray(points, dtype=float)
    directions = np.asarray(directions, dtype=float)
    directions = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    home = np.asarray(home, dtype=float)
    n = len(points)
    kinds = tuple(kinds)
    names = list(names) if names is not None else [f"joint{j + 1}" for j in range(n)]
    limits = list(limits) if limits is not None else [(-math.pi, math.pi)] * n
    if reference is None and (root_pose is None or tool_pose is None):
        raise ValueError("dh_from_axes needs a reference table or both root_pose and tool_pose")
    if reference is not None and len(reference) != n:
        raise FitError(f"the reference table has {len(reference)} rows for {n} axes")
    points = _place_prismatic_lines(points, directions, kinds, thresholds.near_parallel)
    par = np.array([parallelism(directions[j], directions[j + 1]) for j in range(n - 1)])

    # frame 0: z0 along axis 1, origin on it, x0 from the gauge
    z0 = directions[0]
    if reference is not None:
        first = reference[0]
        add_theta, add_d = _joint_home_value(kinds[0], home[0])
        if n > 1 and par[0] > thresholds.near_parallel:
            foot, _ = common_normal(points[0], z0, points[1], directions[1])
        else:
            foot = points[0]
        origin0 = foot - (first.d + add_d) * z0
        # x1 does not depend on x0 in the DH case; find it with a provisional x0, then turn
        provisional = _orthonormal_x(z0, np.array([1.0, 0.0, 0.0]))
        frame0 = _frame(np.column_stack([provisional, np.cross(z0, provisional), z0]), origin0)
        if n > 1:  # theta_1 = angle from x0 to x1 about z0 must equal the reference's
            x1 = _next_frame(frame0, points[1], directions[1], par[0], thresholds, first, 0, kinds, home,
                             use_theta=False)[5][:3, 0]
            x0 = _orthonormal_x(z0, rotation_about(z0, -(first.theta + add_theta)) @ x1)
        else:
            x0 = provisional
        frame0 = _frame(np.column_stack([x0, np.cross(z0, x0), z0]), origin0)
    else:
        root_pose = np.asarray(root_pose, dtype=float)
        origin0 = points[0] + ((root_pose[:3, 3] - points[0]) @ z0) * z0
        x0 = _orthonormal_x(z0, root_pose[:3, 0], fallback=root_pose[:3, 1])
        frame0 = _frame(np.column_stack([x0, np.cross(z0, x0), z0]), origin0)

    frames = [frame0]
    rows = []
    row_kinds = []
    for j in range(n - 1):
        ref = reference[j] if reference is not None else (sign_reference[j] if sign_reference is not None else None)
        theta, a, alpha, beta, d, frame = _next_frame(frames[-1], points[j + 1], directions[j + 1], par[j],
                                                     thresholds, ref, j, kinds, home,
                                                     use_theta=reference is not None or j > 0)
        frames.append(frame)
        add_theta, add_d = _joint_home_value(kinds[j], home[j])
        row_kind = "Hayati" if thresholds.parallel <= par[j] <= thresholds.near_parallel else (
            "DH-parallel" if par[j] < thresholds.parallel else "DH")
        row_kinds.append(row_kind)
        rows.append(DHRow(name=names[j], kind=kinds[j], a=a, alpha=alpha, d=d - add_d, theta=_wrap(theta - add_theta),
                          beta=beta, limits=tuple(limits[j]), convention="Hayati" if row_kind == "Hayati" else "DH"))

    # last row: from the reference, or from the tool pose
    last = n - 1
    add_theta, add_d = _joint_home_value(kinds[last], home[last])
    previous = frames[-1]
    if reference is not None:
        ref = reference[last]
        rows.append(DHRow(name=names[last], kind=kinds[last], a=ref.a, alpha=ref.alpha, d=ref.d, theta=ref.theta,
                          beta=ref.beta, limits=tuple(limits[last]), convention=ref.convention))
        row_kinds.append("reference")
    else:
        tool_pose = np.asarray(tool_pose, dtype=float)
        z_prev, origin_prev = previous[:3, 2], previous[:3, 3]
        d_home = float((tool_pose[:3, 3] - origin_prev) @ z_prev)
        x_n = _orthonormal_x(z_prev, tool_pose[:3, 0], fallback=tool_pose[:3, 1])
        theta_home = _angle_about(previous[:3, 0], x_n, z_prev)
        rows.append(DHRow(name=names[last], kind=kinds[last], a=0.0, alpha=0.0, d=d_home - add_d,
                          theta=_wrap(theta_home - add_theta), limits=tuple(limits[last])))
        row_kinds.append("tool")
    row = rows[-1]
    frames.append(previous @ _row_pose(row, kinds[last], home[last]))
    return DHResult(rows=tuple(rows), base=frame0, frames=np.stack(frames), parallelism=par, kinds=tuple(row_kinds))


def _row_pose(row: DHRow, kind: str, reading: float) -> np.ndarray:
    add_theta, add_d = _joint_home_value(kind, reading)
    return transform(rot_z(row.theta + add_theta)) @ transform(translation=[0, 0, row.d + add_d]) @ \
        transform(translation=[row.a, 0, 0]) @ transform(rot_x(row.alpha)) @ transform(rot_y(row.beta))


def _orthonormal_x(z: np.ndarray, hint: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
    x = hint - (hint @ z) * z
    if np.linalg.norm(x) < 1e-9:
        if fallback is None:
            fallback = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([0.0, 0.0, 1.0])
        x = fallback - (fallback @ z) * z
    return x / np.linalg.norm(x)


def _next_frame(previous, point, direction, par, thresholds, ref, j, kinds, home, use_theta=True):
    """Frame j+1 (0-based row j) by the construction its parallelism calls for, sign chosen by ``ref``.

    The sign of ``x`` is the one whose ``alpha`` (and ``theta``, unless ``use_theta`` is off)
    lies closest to the reference row; a tie (parallel axes) goes to the sign of ``a``.
    """
    build = _row_hayati if par <= thresholds.near_parallel else _row_dh
    add_theta, add_d = _joint_home_value(kinds[j], home[j])
    d_home = (ref.d if ref is not None else 0.0) + add_d if kinds[j] == PRISMATIC else 0.0
    options = [build(previous, point, direction, flip, d_home) for flip in (False, True)]
    if ref is None:
        return options[0] if options[0][1] >= 0 else options[1]

    def distance(option):
        theta, a, alpha, beta, d, _ = option
        mismatch = abs(_wrap(alpha - ref.alpha)) + (abs(_wrap(theta - add_theta - ref.theta)) if use_theta else 0.0)
        return mismatch + (1e-6 if a * ref.a < 0 else 0.0)

    return min(options, key=distance)


PARAMETERS = ("a", "alpha", "d", "theta", "beta")
_ANGLE = np.array([False, True, False, True, True])


def rows_vector(rows) -> np.ndarray:
    """The parameters of DH rows as one vector, row by row in the order of :data:`PARAMETERS`."""
    return np.array([[getattr(row, key) for key in PARAMETERS] for row in rows]).ravel()


def line_jacobian(points, directions, bases, evaluate, *, joints=None, angles=None, step: float = 1e-7) -> np.ndarray:
    """Forward-difference Jacobian of ``evaluate(points, directions)`` with respect to axis lines.

    Each line has four parameters: offsets of its point along ``bases[j][0]`` and ``bases[j][1]``
    (m) and tilts of its direction towards them (rad), the parametrisation of the axis fits'
    covariances. ``joints`` limits the lines perturbed (default all); ``angles`` is a boolean mask
    of the entries of ``evaluate``'s vector that are angles, whose differences are wrapped.

    Returns
    -------
    ndarray, shape (len(evaluate(...)), 4 * len(joints))
    """
    points, directions = np.asarray(points, dtype=float), np.asarray(directions, dtype=float)
    joints = range(len(points)) if joints is None else joints
    reference = evaluate(points, directions)
    columns = []
    for j in joints:
        u, w = bases[j]
        for k, delta in enumerate((u, w, u, w)):
            p, d = points.copy(), directions.copy()
            if k < 2:
                p[j] = p[j] + step * delta
            else:
                d[j] = d[j] + step * delta
                d[j] /= np.linalg.norm(d[j])
            difference = evaluate(p, d) - reference
            if angles is not None:
                difference[angles] = (difference[angles] + math.pi) % (2 * math.pi) - math.pi
            columns.append(difference / step)
    return np.column_stack(columns)


def row_angle_mask(n_rows: int) -> np.ndarray:
    """Which entries of :func:`rows_vector` of ``n_rows`` rows are angles."""
    return np.tile(_ANGLE, n_rows)


def dh_chain_rows(chain: SerialChain, q=None, sign_reference=None) -> tuple[tuple[DHRow, ...], np.ndarray]:
    """The DH table of a chain and its tool point in the last DH frame.

    A chain built from a DH table returns that table; any other chain (a URDF) is converted
    from its axis lines with frame 0 following the chain's root frame and frame n its tool (the
    signs of ``x`` following ``sign_reference`` when given).
    """
    if chain.dh is not None:
        return chain.dh, chain.dh_tool
    q = np.zeros(chain.n_joints) if q is None else np.asarray(q, dtype=float)
    points, directions = chain.axis_lines(q)
    result = dh_from_axes(points, directions, [j.kind for j in chain.joints], q, names=chain.joint_names,
                          limits=[j.limits for j in chain.joints], root_pose=np.eye(4), tool_pose=chain.tool_pose(q)[0],
                          sign_reference=sign_reference)
    tool_point = np.linalg.solve(result.frames[-1], chain.tool_pose(q)[0][:, 3])[:3]
    return result.rows, tool_point


def parameter_status(rows, directions, thresholds: ParallelThresholds) -> list[dict[str, str]]:
    """Per row and parameter: "identified", "convention" or "gauge".

    Gauge (the data cannot fix it; the nominal's value is used): ``d1`` and ``theta1`` (where frame
    0 sits on axis 1) and the whole last row (no axis follows it). Convention: ``d`` between
    (near-)parallel axes, fixed at 0 (or at the nominal's for a prismatic joint); ``beta`` on
    rows that are not Hayati rows; and every parameter that the placement of a prismatic axis
    decides (its motion has a direction but no line of its own): ``a`` and ``d`` of the row
    before it, its own row, ``d`` and ``theta`` of the row after it.
    """
    n = len(rows)
    status = [{key: "identified" for key in ("a", "alpha", "d", "theta", "beta")} for _ in range(n)]
    status[0]["d"] = status[0]["theta"] = "gauge"
    status[-1] = {key: "gauge" for key in status[-1]}
    for j in range(n - 1):
        par = parallelism(directions[j], directions[j + 1])
        if par <= thresholds.near_parallel:
            status[j]["d"] = "convention" if j > 0 else "gauge"
        if rows[j].convention != "Hayati" and par >= thresholds.parallel:
            status[j]["beta"] = "convention"
    for k, key in _placement(rows, status):
        status[k][key] = "convention"
    return status


def _placement(rows, status) -> list[tuple[int, str]]:
    """The still identified parameters that the placement of a prismatic axis touches, most natural convention first."""
    n, found = len(rows), []
    for j, row in enumerate(rows):
        if row.kind != PRISMATIC:
            continue
        placed = [(j, "d"), (j, "a"), (j - 1, "a"), (j - 1, "d"), (j + 1, "d"), (j + 1, "theta"), (j, "theta"),
                  (j, "alpha"), (j, "beta")]
        found += [(k, key) for k, key in placed if 0 <= k < n and status[k][key] == "identified"
                  and (k, key) not in found]
    return found


def placement_parameters(rows, directions, thresholds: ParallelThresholds) -> list[tuple[int, str]]:
    """The parameters :func:`parameter_status` calls convention only because a prismatic axis has no line of its
    own, in the order they are best kept as the convention (the prismatic row's ``d`` at home first).

    Three of them per prismatic joint are undetermined (the line's two placement coordinates and the point on it
    that ``d`` counts from); which others the data determine depends on the chain (Stanford arm: five of
    eight). :func:`calibrate.arm.placement.determined_placement` frees those the session's information fixes.
    """
    before = parameter_status([replace(row, kind=REVOLUTE) for row in rows], directions, thresholds)
    return _placement(rows, before)


def fixed_parameters(rows, directions, thresholds: ParallelThresholds) -> set[tuple[int, str]]:
    """(row, parameter) pairs the data cannot determine (see :func:`parameter_status`)."""
    return {(j, key) for j, entry in enumerate(parameter_status(rows, directions, thresholds))
            for key, value in entry.items() if value != "identified"}

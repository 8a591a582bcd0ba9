"""The cell a calibration is planned for: ``cell.toml`` (issue 25).

What the capture system sees and the operator may do::

    noise_mm = 0.5                 # marker noise, standard deviation per coordinate
    readings = false               # whether every frame carries the joints' readings
    markers_per_link = 3           # markers the plan places on each link (besides TCP)
    max_sweep_deg = 170            # the largest revolute sweep from home
    home = [0, -90, 0, -90, 0, 0]  # optional: the sweeps' start (deg; m for prismatic), default the robot's
    ranges = [[-170, 170], ...]    # optional: per joint, what the cell allows (deg; m), within the robot's limits

    [budget]
    frames = 3000                  # frames of sweeping in all, or seconds = 30 (with rate_hz)
    rate_hz = 100

    [field_of_view]                # optional: a box in the robot's base frame, mm; markers outside are not seen
    min = [-1000, -1000, -200]
    max = [1000, 1000, 1500]

    [[link]]                       # candidate marker positions on a link, in its frame of the robot file, mm
    link = 3
    candidates_mm = [[100, 0, 50], [0, 120, 30]]
    # or: sample = 12, radius_mm = 150: that many on a sphere of that radius about the link's origin

    [working]                      # where accuracy matters: poses (deg; m), or count random ones in the ranges
    count = 100

A link without a ``[[link]]`` table gets 12 candidates sampled on a 150 mm sphere. Every refusal
names the file and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..documents import TOML_LIMIT, loads_toml
from ..errors import SessionError
from ..kinematics.chain import REVOLUTE
from ..paths import read_text

#: a marker candidate farther than this from its link's origin is not on the link, m
MAX_CANDIDATE_DISTANCE = 2.0
DEFAULT_SAMPLE, DEFAULT_RADIUS = 12, 0.15
KNOWN = {"noise_mm", "readings", "markers_per_link", "max_sweep_deg", "home", "ranges", "budget", "field_of_view",
         "link", "working", "seed", "poses"}
BUDGET_KEYS = {"frames", "seconds", "rate_hz", "poses"}
POSES_KEYS = {"candidates"}
#: the default count of random candidate configurations the static poses are chosen from
DEFAULT_POSE_CANDIDATES = 200
MAX_POSE_CANDIDATES = 5000


@dataclass(frozen=True, eq=False)
class Cell:
    """A cell's declaration in SI units (joint values rad, or m for prismatic joints)."""

    noise: float                     #: m per coordinate
    readings: bool
    markers_per_link: int
    max_sweep: float                 #: rad
    home: np.ndarray                 #: (n,)
    ranges: np.ndarray               #: (n, 2)
    frames: int                      #: the budget: frames of sweeping in all
    rate: float                      #: Hz
    field_of_view: tuple | None      #: ((3,), (3,)) m, robot base frame
    candidates: tuple                #: per link 1..n: (k, 3) points in the robot file's link frame, m
    working: np.ndarray              #: (m, n) working poses
    poses: int = 0                   #: the budget's static poses, besides the sweeps' frames
    pose_candidates: np.ndarray | None = None  #: (K, n) configurations the poses are chosen from


def _fail(path, key, expected, found) -> None:
    raise SessionError(f"{path}: {key}: expected {expected}, found {found!r}")


def _number(path, key, value, *, low=-math.inf, high=math.inf, integer=False):
    ok = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok or not math.isfinite(value) or not low <= value <= high:
        _fail(path, key, f"{'an integer' if integer else 'a number'} in [{low:g}, {high:g}]", value)
    return value


def _vectors(path, key, value, length):
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.ndim != 2 or array.shape[1] != length or not len(array) or not np.isfinite(array).all():
        _fail(path, key, f"a list of lists of {length} finite numbers", value)
    return array


def _to_si(chain, values, column=None):
    factor = np.array([math.pi / 180 if j.kind == REVOLUTE else 1.0 for j in chain.joints])
    return values * (factor if column is None else factor[:, None])


#: the keys of the tables below the top level (issue 31: a line appended to the sample's cell.toml lands in its
#: last table, [working], and was ignored); [budget]'s are checked where it is read
TABLE_KEYS = {"working": {"count", "poses"}, "link": {"link", "candidates_mm", "sample", "radius_mm"}}


def _check_keys(path, data) -> None:
    """Refuse a key ``cell.toml`` does not know, at the top level or in [working] and [[link]], naming it and the
    keys known there."""
    tables = [("", data, KNOWN)]
    if isinstance(data.get("working"), dict):
        tables.append(("working.", data["working"], TABLE_KEYS["working"]))
    if isinstance(data.get("link"), list):
        tables += [(f"link[{k}].", table, TABLE_KEYS["link"]) for k, table in enumerate(data["link"])
                   if isinstance(table, dict)]
    for where, table, known in tables:
        unknown = sorted(set(table) - known)
        if unknown:
            _fail(path, where + unknown[0], f"one of {', '.join(sorted(known))}", unknown[0])


def read_cell(path, nominal) -> Cell:
    """``cell.toml`` at ``path`` for the robot ``nominal`` (a SerialChain); :class:`SessionError` naming the key."""
    data = loads_toml(read_text(path, error=SessionError, what="a cell.toml", limit=TOML_LIMIT), path,
                      error=SessionError, what="a cell.toml")
    _check_keys(path, data)
    n, limits = nominal.n_joints, nominal.limits
    noise = _number(path, "noise_mm", data.get("noise_mm", 0.5), low=1e-6, high=100.0) * 1e-3
    readings = data.get("readings", False)
    if not isinstance(readings, bool):
        _fail(path, "readings", "true or false", readings)
    per_link = _number(path, "markers_per_link", data.get("markers_per_link", 3), low=1, high=10, integer=True)
    max_sweep = math.radians(_number(path, "max_sweep_deg", data.get("max_sweep_deg", 170.0), low=1.0, high=360.0))
    home = nominal.home if nominal.home is not None else limits.mean(axis=1)
    if "home" in data:
        home = _to_si(nominal, _vectors(path, "home", [data["home"]], n)[0])
    ranges = limits.copy()
    if "ranges" in data:
        ranges = _to_si(nominal, _vectors(path, "ranges", data["ranges"], 2), column=True)
        if len(ranges) != n:
            _fail(path, "ranges", f"{n} [low, high] pairs (one per joint)", data["ranges"])
        for j, ((low, high), (lo, hi)) in enumerate(zip(ranges, limits)):
            if not (lo - 1e-9 <= low < high <= hi + 1e-9):
                _fail(path, f"ranges[{j}]", f"low < high within the robot's limits of joint {j + 1} "
                      f"{_shown(nominal, j, lo, hi)}", data["ranges"][j])
    for j in range(n):
        if not ranges[j, 0] - 1e-9 <= home[j] <= ranges[j, 1] + 1e-9:
            _fail(path, "home", f"joint {j + 1} within its range {_shown(nominal, j, *ranges[j])}",
                  data.get("home", "the robot's home"))
    budget = data.get("budget")
    if not isinstance(budget, dict):
        _fail(path, "budget", "a table with frames (or seconds and rate_hz)", budget)
    unknown = sorted(set(budget) - BUDGET_KEYS)
    if unknown:
        _fail(path, f"budget.{unknown[0]}", f"one of {', '.join(sorted(BUDGET_KEYS))}", unknown[0])
    rate = _number(path, "budget.rate_hz", budget.get("rate_hz", 100.0), low=1.0, high=10000.0)
    if "frames" in budget:
        frames = _number(path, "budget.frames", budget["frames"], low=1, high=10 ** 7, integer=True)
    elif "seconds" in budget:
        frames = int(round(_number(path, "budget.seconds", budget["seconds"], low=0.01, high=1e5) * rate))
    else:
        _fail(path, "budget", "frames or seconds", budget)
    box = data.get("field_of_view")
    if box is not None:
        if not isinstance(box, dict) or set(box) != {"min", "max"}:
            _fail(path, "field_of_view", "a table with min and max (mm)", box)
        low, high = _vectors(path, "field_of_view.min", [box["min"]], 3)[0], _vectors(path, "field_of_view.max", [box["max"]], 3)[0]
        if not (low < high).all():
            _fail(path, "field_of_view", "min < max in every coordinate", box)
        box = (low * 1e-3, high * 1e-3)
    rng = np.random.default_rng(_number(path, "seed", data.get("seed", 0), low=0, high=2 ** 32, integer=True))
    candidates = _candidates(path, data.get("link", []), n, rng)
    working = _working(path, data, nominal, ranges, rng)
    poses, pose_candidates = _poses(path, data, budget, nominal, ranges, rng)     # drawn last: the rest as before
    return Cell(noise=noise, readings=readings, markers_per_link=int(per_link), max_sweep=max_sweep, home=np.asarray(home, float),
                ranges=ranges, frames=int(frames), rate=float(rate), field_of_view=box, candidates=candidates,
                working=working, poses=poses, pose_candidates=pose_candidates)


def _shown(chain, j, low, high) -> str:
    if chain.joints[j].kind == REVOLUTE:
        return f"[{math.degrees(low):.6g}, {math.degrees(high):.6g}] deg"
    return f"[{low:.6g}, {high:.6g}] m"


def sphere(count: int, radius: float) -> np.ndarray:
    """``count`` points spread evenly on a sphere (a Fibonacci lattice), m."""
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    azimuth = math.pi * (3.0 - math.sqrt(5.0)) * i
    r = np.sqrt(1.0 - z * z)
    return radius * np.stack([r * np.cos(azimuth), r * np.sin(azimuth), z], axis=1)


def _candidates(path, tables, n, rng) -> tuple:
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        _fail(path, "link", "[[link]] tables", tables)
    out = [sphere(DEFAULT_SAMPLE, DEFAULT_RADIUS) for _ in range(n)]
    for k, table in enumerate(tables):
        link = _number(path, f"link[{k}].link", table.get("link"), low=1, high=n, integer=True)
        if "candidates_mm" in table:
            points = _vectors(path, f"link[{k}].candidates_mm", table["candidates_mm"], 3) * 1e-3
        else:
            count = _number(path, f"link[{k}].sample", table.get("sample", DEFAULT_SAMPLE), low=1, high=500, integer=True)
            radius = _number(path, f"link[{k}].radius_mm", table.get("radius_mm", DEFAULT_RADIUS * 1e3), low=1.0,
                             high=MAX_CANDIDATE_DISTANCE * 1e3) * 1e-3
            points = sphere(count, radius)
        far = np.linalg.norm(points, axis=1) > MAX_CANDIDATE_DISTANCE
        if far.any():
            _fail(path, f"link[{k}].candidates_mm", f"points within {MAX_CANDIDATE_DISTANCE * 1e3:.0f} mm of link "
                  f"{link}'s origin (a marker on the link)", (points[far][0] * 1e3).tolist())
        out[link - 1] = points
    return tuple(out)


def _working(path, data, nominal, ranges, rng) -> np.ndarray:
    working = data.get("working", {"count": 100})
    if not isinstance(working, dict):
        _fail(path, "working", "a table with poses or count", working)
    if "poses" in working:
        poses = _to_si(nominal, _vectors(path, "working.poses", working["poses"], nominal.n_joints))
        outside = ~((poses >= ranges[:, 0] - 1e-9) & (poses <= ranges[:, 1] + 1e-9)).all(axis=1)
        if outside.any():
            _fail(path, f"working.poses[{int(np.flatnonzero(outside)[0])}]", "a pose within the cell's ranges",
                  working["poses"][int(np.flatnonzero(outside)[0])])
        return poses
    count = _number(path, "working.count", working.get("count", 100), low=1, high=10000, integer=True)
    return ranges[:, 0] + rng.random((count, nominal.n_joints)) * (ranges[:, 1] - ranges[:, 0])


def _poses(path, data, budget, nominal, ranges, rng) -> tuple[int, np.ndarray | None]:
    """``[budget] poses`` and ``[poses] candidates``: a count of random configurations within the ranges, or the
    configurations themselves (deg; m), each within the ranges; at least as many candidates as poses."""
    table = data.get("poses", {})
    if not isinstance(table, dict):
        _fail(path, "poses", "a [poses] table with candidates", table)
    unknown = sorted(set(table) - POSES_KEYS)
    if unknown:
        _fail(path, f"poses.{unknown[0]}", f"one of {', '.join(sorted(POSES_KEYS))}", unknown[0])
    given = table.get("candidates", DEFAULT_POSE_CANDIDATES)
    if isinstance(given, list):
        candidates = _to_si(nominal, _vectors(path, "poses.candidates", given, nominal.n_joints))
        outside = ~((candidates >= ranges[:, 0] - 1e-9) & (candidates <= ranges[:, 1] + 1e-9)).all(axis=1)
        if outside.any():
            i = int(np.flatnonzero(outside)[0])
            _fail(path, f"poses.candidates[{i}]", "a configuration within the cell's ranges", given[i])
    else:
        count = _number(path, "poses.candidates", given, low=1, high=MAX_POSE_CANDIDATES, integer=True)
        candidates = None if "poses" not in budget else ranges[:, 0] + rng.random((count, nominal.n_joints)) * (
            ranges[:, 1] - ranges[:, 0])
    if "poses" not in budget:
        return 0, None
    available = len(candidates)
    poses = _number(path, "budget.poses", budget["poses"], low=0, high=MAX_POSE_CANDIDATES, integer=True)
    if poses > available:
        _fail(path, "budget.poses", f"at most the {available} poses.candidates to choose them from", poses)
    return int(poses), candidates

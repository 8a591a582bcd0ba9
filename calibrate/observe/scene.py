"""The scene of ``calibrate correct``: ``scene.toml``, its objects, fingertip forces and pads (a contract: docs/correct.md).

::

    format = 1
    trial = "trial.c3d"            # the trial TRACK_OUT tracked (checked by its sha256); needed by C3D sources

    [objects.cup]
    mesh = "cup.stl"               # STL, OBJ or PLY, a closed surface, read with trimesh
    units = "m"                    # of the mesh and the markers: m, cm or mm
    poses = "object_poses.csv"     # a table: time (s), x, y, z (in pose_units), qw, qx, qy, qz; or
    pose_units = "mm"
    # markers = { C1 = [0, 40, 0], C2 = [40, 0, 0], C3 = [0, 0, 50] }   # 3+ markers of the trial C3D, object frame

    [forces]
    table = "forces.csv"           # time (s) and one column per finger; or
    # channels = { thumb = "F1", index = "F2" }   # analog channels of the trial C3D, one per finger
    unit = "N"                     # or "V", with scale_n_per_v
    threshold_n = 0.5              # the seed's

    [pad]                          # every finger's pad (the defaults), in its last phalanx's frame
    size_mm = [14, 2, 12]          # along the phalanx, thickness, across
    centre_mm = [-9, 7, 0]
    [pad.fingers.thumb]            # one finger's own
    size_mm = [16, 2, 14]

Rows of a table are matched to the track's frames by time (within half a frame period); a frame
without a row, or with an empty cell, has no pose (or force) there: it is passed through and
counted. Units here: SI out (m, N), the file's declared units in.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..documents import TOML_LIMIT, loads_toml
from ..errors import SessionError
from ..io.files import sha256_of
from ..io.numbers import number_from_text
from ..io.table import WORKSPACE
from ..kinematics.geometry import transform_from_points
from ..paths import read_text
from .contact import PAD_CENTRE, PAD_SIZE, Pad
from .correct import GraspScene, SceneObject

LENGTHS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
MESHES = (".stl", ".obj", ".ply")
TABLE_LIMIT = 200_000_000
POSE_COLUMNS = ("x", "y", "z", "qw", "qx", "qy", "qz")
#: a table's quaternion is unit within this (a quaternion written to 4 decimals is within 2e-4 of unit; one
#: scaled by 2, or all zero, is not a rotation)
QUATERNION_TOLERANCE = 0.01
#: a fingertip force beyond this (N) is a corrupt cell or a unit mix-up: a human pinch reaches about 100 N, the
#: tactile sensors of the seed's glove a few tens
FORCE_LIMIT = 1000.0
#: a pad's sizes (m): under 1 mm no sensor, over 100 mm no fingertip (a size_mm written in metres is 0.014)
PAD_RANGE = (1e-3, 0.1)
#: an object's mesh across (m): a hand grasps objects 2 mm to 5 m across (a mesh in m declared in mm is 1000
#: times smaller, in mm declared in m 1000 times larger)
MESH_RANGE = (2e-3, 5.0)
#: an object never this near the hand (m, its surface from the dorsum frame's origin) is not in its scene
FAR = 2.0
#: where a force says a finger touches, some object is this near the hand (m): the dorsum frame's origin is at
#: most about 0.2 m from a fingertip
REACH = 0.3


@dataclass(frozen=True, eq=False)
class Scene:
    """A read scene: the objects and forces at the track's frames (:class:`GraspScene`) and their evidence."""

    grasp: GraspScene
    path: Path
    sha256: str
    trial: Path | None
    pose_gaps: dict            #: object -> frames without a pose
    force_gaps: int            #: frames without every finger's force


def _fail(path: Path, key: str, expected: str, found) -> SessionError:
    shown = repr(found) if len(repr(found)) <= 80 else repr(found)[:77] + "..."
    return SessionError(f"{path}: {key}: expected {expected}, found {shown}")


def _numbers(path, key, value, count) -> np.ndarray:
    if (not isinstance(value, list) or len(value) != count or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
        raise _fail(path, key, f"{count} finite numbers", value)
    return np.array(value, dtype=float)


def _unit(path, key, value) -> float:
    if value not in LENGTHS:
        raise _fail(path, key, f"one of {', '.join(LENGTHS)}", value)
    return LENGTHS[value]


def _file(path: Path, key: str, value) -> Path:
    if not isinstance(value, str) or not value:
        raise _fail(path, key, "a file name (beside scene.toml or a path)", value)
    target = (path.parent / value) if not Path(value).is_absolute() else Path(value)
    if not target.is_file():
        raise SessionError(f"{path}: {key}: no file {target}")
    return target


def read_mesh(path: Path, key: str, file: Path, scale: float) -> np.ndarray:
    """The vertices (k, 3) of a closed mesh, m; refused when unreadable or not closed."""
    import trimesh

    if file.suffix.lower() not in MESHES:
        raise SessionError(f"{path}: {key}: {file.name}: expected an STL, OBJ or PLY mesh")
    try:
        mesh = trimesh.load(file, force="mesh", process=True)
    except Exception as exc:  # trimesh raises many kinds on a damaged file; name it, never a traceback
        raise SessionError(f"{path}: {key}: {file} is not a readable mesh ({type(exc).__name__}: {exc})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) < 4:
        raise SessionError(f"{path}: {key}: {file} is not a readable mesh (no triangles found; expected a closed "
                           "triangle mesh)")
    if not mesh.is_watertight:
        raise SessionError(f"{path}: {key}: {file} is not a closed surface (its edges are not each shared by two "
                           "faces); expected a closed mesh of the object")
    vertices = np.asarray(mesh.vertices, dtype=float) * scale
    if not np.isfinite(vertices).all():
        raise SessionError(f"{path}: {key}: {file} has non-finite vertices")
    across = float(np.max(vertices.max(axis=0) - vertices.min(axis=0)))
    if not MESH_RANGE[0] <= across <= MESH_RANGE[1]:
        raise SessionError(f"{path}: {key.rsplit('.', 1)[0]}.units: {file.name} is {across * 1e3:.6g} mm across in "
                           f"these units; expected an object {MESH_RANGE[0] * 1e3:g} mm to {MESH_RANGE[1]:g} m across "
                           "(one a hand grasps): are its units right (m, cm or mm)?")
    return vertices


def _table(path: Path, key: str, file: Path, columns, times: np.ndarray, bound, *, what: str, gap: str):
    """The time column and the named ``columns`` of a CSV table (an empty cell: NaN, the declared gap).

    Refused naming the file, the line and the column: a header without 'time' or a column, a row of another
    width, a time that is missing or not after the previous row's, a cell that is not a plain number (``nan``
    and ``inf`` are not gaps: a gap is an empty cell, ``gap`` says which), a value beyond ``bound(column)``
    ((limit in the file's units, why)), and a table whose rows do not span the track's frames (cut short)."""
    text = read_text(file, error=SessionError, what=f"a table (CSV text) of {what}", limit=TABLE_LIMIT)
    rows = [(number, row) for number, row in enumerate(csv.reader(io.StringIO(text)), start=1) if row]
    if not rows or "time" not in [c.strip() for c in rows[0][1]]:
        raise SessionError(f"{file}: expected a header with a 'time' column (s), found "
                           f"{rows[0][1][:10] if rows else 'nothing'} ({path}: {key})")
    header = [c.strip() for c in rows[0][1]]
    missing = [c for c in columns if c not in header]
    if missing:
        raise SessionError(f"{file}: no column {', '.join(repr(c) for c in missing)} ({path}: {key}); its columns: "
                           f"{', '.join(header)[:200]}")
    wanted = ["time", *columns]
    index = [header.index(c) for c in wanted]
    values = np.full((len(rows) - 1, len(wanted)), np.nan)
    lines = np.array([number for number, _ in rows[1:]], dtype=int)
    for r, (number, row) in enumerate(rows[1:]):
        if len(row) != len(header):
            raise SessionError(f"{file}: line {number}: {len(row)} cells; the header has {len(header)} (a short or cut "
                               f"row?) ({path}: {key})")
        for c, (name, column) in enumerate(zip(wanted, index)):
            cell = row[column].strip()
            if not cell and name != "time":
                continue
            try:
                value = number_from_text(cell)
            except ValueError:
                value = math.nan
            limit, why = (math.inf, "") if name == "time" else bound(name)
            if not (math.isfinite(value) and abs(value) <= limit):
                shown = cell if len(cell) <= 20 else cell[:17] + "..."
                expected = "a time in s on every row" if name == "time" else \
                    f"a number of magnitude at most {limit:g} ({why}), or {gap}"
                raise SessionError(f"{file}: line {number}, column '{name}': expected {expected}, found {shown!r} "
                                   f"({path}: {key})")
            values[r, c] = value
    t = values[:, 0]
    back = np.flatnonzero(np.diff(t) <= 0)
    if len(back):
        raise SessionError(f"{file}: line {lines[back[0] + 1]}, column 'time': {t[back[0] + 1]:g} s after "
                           f"{t[back[0]]:g} s; expected times increasing row by row ({path}: {key})")
    half = (float(np.median(np.diff(times))) if len(times) > 1 else 1.0) / 2
    if not len(t) or t[0] > times[0] + half or t[-1] < times[-1] - half:
        span = f"{t[0]:.3f}-{t[-1]:.3f} s" if len(t) else "no rows"
        raise SessionError(f"{file}: its rows span {span}, the track's frames {times[0]:.3f}-{times[-1]:.3f} s; "
                           f"expected rows over the whole trial (a frame without a value is a row with empty cells): "
                           f"is the file cut short? ({path}: {key})")
    return t, {c: values[:, k + 1] for k, c in enumerate(columns)}, lines


def _at_frames(times: np.ndarray, table_times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Each track frame's row (within half a frame period), NaN where there is none. ``values`` (rows, ...)."""
    period = float(np.median(np.diff(times))) if len(times) > 1 else 1.0
    out = np.full((len(times),) + values.shape[1:], np.nan)
    ok = np.isfinite(table_times)
    order = np.argsort(table_times[ok])
    t, v = table_times[ok][order], values[ok][order]
    if not len(t):
        return out
    index = np.clip(np.searchsorted(t, times), 1, len(t) - 1) if len(t) > 1 else np.zeros(len(times), dtype=int)
    if len(t) > 1:
        left = index - 1
        index = np.where(np.abs(t[left] - times) <= np.abs(t[index] - times), left, index)
    close = np.abs(t[index] - times) <= period / 2
    out[close] = v[index[close]]
    return out


def _quaternion_poses(file: Path, key: str, columns: dict, lines: np.ndarray, scale: float) -> np.ndarray:
    """The object poses (rows, 4, 4) m of a pose table; a row whose seven pose cells are all empty has none (NaN).
    Refused: a row with some of them empty, a quaternion that is not unit within :data:`QUATERNION_TOLERANCE`."""
    values = np.stack([columns[c] for c in POSE_COLUMNS], axis=1)
    given = np.isfinite(values)
    partial = np.flatnonzero(given.any(axis=1) & ~given.all(axis=1))
    if len(partial):
        r = partial[0]
        empty = [c for c, ok in zip(POSE_COLUMNS, given[r]) if not ok]
        raise SessionError(f"{file}: line {lines[r]}: no {', '.join(empty)} but the rest of the pose; expected all "
                           f"seven pose cells, or none (a frame without a pose) ({key})")
    q = values[:, 3:]
    norm = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(given.all(axis=1) & (np.abs(norm - 1.0) > QUATERNION_TOLERANCE))
    if len(bad):
        r = bad[0]
        raise SessionError(f"{file}: line {lines[r]}: the quaternion (qw, qx, qy, qz) has norm {norm[r]:.6g}; expected "
                           f"a unit quaternion (norm 1 within {QUATERNION_TOLERANCE:g}) ({key})")
    w, x, y, z = (q / np.where(norm > 0, norm, np.nan)[:, None]).T
    poses = np.zeros((len(q), 4, 4))
    poses[:, 0] = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), columns["x"] * scale], 1)
    poses[:, 1] = np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), columns["y"] * scale], 1)
    poses[:, 2] = np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y), columns["z"] * scale], 1)
    poses[:, 3, 3] = 1.0
    poses[~np.isfinite(poses).all(axis=(1, 2))] = np.nan
    return poses


def _marker_poses(path, key, markers, scale, capture, n_frames) -> np.ndarray:
    if not isinstance(markers, dict) or len(markers) < 3:
        raise _fail(path, key, "3 or more markers {label = [x, y, z]} in the object frame", markers)
    shape = np.stack([_numbers(path, f"{key}.{label}", value, 3) for label, value in markers.items()]) * scale
    missing = [label for label in markers if label not in set(capture.labels) | set(capture.original_labels)]
    if missing:
        raise SessionError(f"{capture.name}: no marker {', '.join(missing)} ({path}: {key}); its markers: "
                           f"{', '.join(capture.labels) or 'none'}")
    points = np.stack([capture.marker(label) for label in markers], axis=1)[:n_frames]
    poses = np.full((n_frames, 4, 4), np.nan)
    for k in range(min(n_frames, len(points))):
        seen = np.isfinite(points[k]).all(axis=1)
        if seen.sum() >= 3:
            poses[k] = transform_from_points(shape[seen], points[k][seen])
    return poses


def read_scene(scene_path, times: np.ndarray, fingers: tuple, *, trial_sha256: str = "",
               hand: np.ndarray | None = None) -> Scene:
    """Read ``scene.toml`` at the track's frame ``times`` (F,) for its ``fingers``.

    ``hand`` (F, 3) m, NaN where missing: the track's hand positions; an object never within :data:`FAR` of
    them, or none within :data:`REACH` where a force says a finger touches, is refused (a unit mix-up).

    ``trial_sha256``: the track's trial; a scene whose ``trial`` is another file (another person's, another
    session's) is refused.
    """
    path = Path(scene_path)
    if path.is_dir():
        path = path / "scene.toml"
    data = loads_toml(read_text(path, error=SessionError, what="a scene (TOML text)", limit=TOML_LIMIT), path,
                      error=SessionError, what="a scene (TOML text)")
    unknown = sorted(set(data) - {"format", "trial", "objects", "forces", "pad"})
    if unknown:
        raise _fail(path, "keys", "format, trial, objects, forces, pad", unknown)
    if data.get("format", 1) != 1 or isinstance(data.get("format"), bool):   # true == 1 in Python
        raise _fail(path, "format", "1", data.get("format"))
    capture, trial = None, None
    if "trial" in data:
        trial = _file(path, "trial", data["trial"])
        if trial_sha256 and sha256_of(trial) != trial_sha256:
            raise SessionError(f"{path}: trial: {trial} is not the trial TRACK_OUT tracked (its sha256 differs from "
                               "track.json's): the forces and objects must come from the same trial, of the same "
                               "person, as the tracked hand")
    n = len(times)

    def trial_capture(key):
        nonlocal capture
        if trial is None:
            raise SessionError(f"{path}: {key}: reads the trial C3D; expected 'trial = \"<the trial>.c3d\"'")
        if capture is None:
            from ..io.reader import read_capture

            capture = read_capture(trial)
        return capture

    objects_table = data.get("objects")
    if not isinstance(objects_table, dict) or not objects_table:
        raise _fail(path, "objects", "one [objects.<name>] table or more", objects_table)
    objects, gaps = [], {}
    for name, entry in objects_table.items():
        key = f"objects.{name}"
        if not isinstance(entry, dict):
            raise _fail(path, key, "a table", entry)
        scale = _unit(path, f"{key}.units", entry.get("units"))
        vertices = read_mesh(path, f"{key}.mesh", _file(path, f"{key}.mesh", entry.get("mesh")), scale)
        if ("poses" in entry) == ("markers" in entry):
            raise _fail(path, key, "either 'poses' (a table) or 'markers' (a rigid body of the trial C3D)",
                        sorted(entry))
        if "poses" in entry:
            file = _file(path, f"{key}.poses", entry["poses"])
            pose_scale = _unit(path, f"{key}.pose_units", entry.get("pose_units", "m"))
            units = entry.get("pose_units", "m")
            bound = (lambda c, s=pose_scale, u=units: (WORKSPACE / s, f"{WORKSPACE:g} m in pose_units '{u}': no "
                                                       "capture volume is larger") if c in "xyz" else
                     (1e3, "a quaternion's component"))
            t, columns, lines = _table(path, f"{key}.poses", file, POSE_COLUMNS, times, bound,
                                       what=f"object {name}'s poses",
                                       gap="all seven pose cells of the row empty (a frame without a pose)")
            poses = _at_frames(times, t, _quaternion_poses(file, f"{path}: {key}.poses", columns, lines, pose_scale))
        else:
            poses = _marker_poses(path, f"{key}.markers", entry["markers"], scale, trial_capture(f"{key}.markers"), n)
        gaps[name] = int((~np.isfinite(poses).all(axis=(1, 2))).sum())
        objects.append(SceneObject(name=name, vertices=vertices, poses=poses))
    forces, threshold = _forces(path, data.get("forces"), times, fingers, trial_capture)
    pads = _pads(path, data.get("pad", {}), fingers)
    if hand is not None:
        _within_reach(path, objects, hand, forces > threshold)
    grasp = GraspScene(objects=tuple(objects), forces=forces, pads=pads, threshold=threshold)
    return Scene(grasp=grasp, path=path, sha256=sha256_of(path), trial=trial, pose_gaps=gaps,
                 force_gaps=int((~np.isfinite(forces).all(axis=1)).sum()))


def _within_reach(path: Path, objects, hand: np.ndarray, touching: np.ndarray) -> None:
    """Refuse objects the hand never comes near, or none near where the forces say it touches."""
    gaps = []
    for o in objects:
        radius = float(np.linalg.norm(o.vertices, axis=1).max())
        gaps.append(np.linalg.norm(o.poses[:, :3, 3] - hand, axis=1) - radius)    # NaN without either pose
    gaps = np.array(gaps)
    units = "are the pose units (pose_units) and the mesh's (units) right?"
    for o, gap in zip(objects, gaps):
        if np.isfinite(gap).any() and np.nanmin(gap) > FAR:
            k = int(np.nanargmin(gap))
            raise SessionError(f"{path}: objects.{o.name}: never within {FAR:g} m of the hand (nearest {gap[k]:.3g} m, "
                               f"frame {k}); expected an object of the hand's scene: {units}")
    nearest = np.where(np.isfinite(gaps).any(axis=0), np.nanmin(np.where(np.isfinite(gaps), gaps, np.inf), axis=0),
                       np.nan)
    frames = np.flatnonzero(touching.any(axis=1) & np.isfinite(nearest))
    if len(frames) and nearest[frames].min() > REACH:
        k = int(frames[np.argmin(nearest[frames])])
        raise SessionError(f"{path}: forces: a finger touches in {len(frames)} frames but no object is within "
                           f"{REACH:g} m of the hand in any of them (nearest {nearest[k]:.3g} m, frame {k}); expected "
                           f"the objects in the hand's reach where it touches: {units}")


def _forces(path, table, times, fingers, trial_capture):
    if not isinstance(table, dict):
        raise _fail(path, "forces", "a [forces] table (table = ... or channels = {...})", table)
    unit = table.get("unit", "N")
    if unit not in ("N", "V"):
        raise _fail(path, "forces.unit", "'N' or 'V'", unit)
    scale = 1.0
    if unit == "V":
        scale = table.get("scale_n_per_v")
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not (math.isfinite(scale) and scale > 0):
            raise _fail(path, "forces.scale_n_per_v", "the sensors' scale, a positive number of N per V", scale)
    threshold = table.get("threshold_n", 0.5)
    if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or not (
            math.isfinite(threshold) and threshold > 0):
        raise _fail(path, "forces.threshold_n", "a positive number of N", threshold)
    if ("table" in table) == ("channels" in table):
        raise _fail(path, "forces", "either 'table' or 'channels'", sorted(table))
    if "table" in table:
        file = _file(path, "forces.table", table["table"])
        t, columns, _ = _table(path, "forces.table", file, fingers, times,
                               lambda c: (FORCE_LIMIT / scale, f"{FORCE_LIMIT:g} N: a human pinch reaches about 100"),
                               what="the fingertip forces", gap="an empty cell (a frame without the finger's force)")
        forces = _at_frames(times, t, np.stack([columns[f] for f in fingers], axis=1))
    else:
        channels = table["channels"]
        if not isinstance(channels, dict) or sorted(channels) != sorted(fingers):
            raise _fail(path, "forces.channels", f"one channel per finger ({', '.join(fingers)})",
                        sorted(channels) if isinstance(channels, dict) else channels)
        capture = trial_capture("forces.channels")
        forces = np.full((len(times), len(fingers)), np.nan)
        for i, finger in enumerate(fingers):
            try:
                samples = capture.analog_at_frames(channels[finger])
            except KeyError:
                raise SessionError(f"{capture.name}: no analog channel '{channels[finger]}' (finger {finger}'s force, "
                                   f"{path}: forces.channels); its channels: "
                                   f"{', '.join(a.name for a in capture.analogs) or 'none'}") from None
            forces[:min(len(times), len(samples)), i] = samples[:len(times)]
    forces = forces * scale
    forces[~np.isfinite(forces)] = np.nan
    if (np.abs(forces[np.isfinite(forces)]) > FORCE_LIMIT).any():
        raise _fail(path, "forces", f"fingertip forces of at most {FORCE_LIMIT:g} N (a human pinch reaches about "
                    "100 N): is the unit or scale_n_per_v right?", f"{float(np.nanmax(np.abs(forces))):.6g} N")
    return forces, float(threshold)


def _pad(path, key, entry, base: Pad) -> Pad:
    if not isinstance(entry, dict) or set(entry) - {"size_mm", "centre_mm", "fingers"}:
        raise _fail(path, key, "size_mm and centre_mm", entry)
    size = _numbers(path, f"{key}.size_mm", entry["size_mm"], 3) * 1e-3 if "size_mm" in entry else base.size
    centre = _numbers(path, f"{key}.centre_mm", entry["centre_mm"], 3) * 1e-3 if "centre_mm" in entry else base.centre
    if not np.all(size >= PAD_RANGE[0]) or np.any(size > PAD_RANGE[1]):
        raise _fail(path, f"{key}.size_mm", f"3 sizes in [{PAD_RANGE[0] * 1e3:g}, {PAD_RANGE[1] * 1e3:g}] mm (a "
                    "fingertip's pad; sizes in metres?)", (size * 1e3).tolist())
    if np.linalg.norm(centre) > PAD_RANGE[1]:
        raise _fail(path, f"{key}.centre_mm", f"a centre within {PAD_RANGE[1] * 1e3:g} mm of the last phalanx's "
                    "frame", (centre * 1e3).tolist())
    return Pad(size=size, centre=centre)


def _pads(path, table, fingers) -> tuple:
    base = _pad(path, "pad", table, Pad(size=np.array(PAD_SIZE), centre=np.array(PAD_CENTRE)))
    own = table.get("fingers", {}) if isinstance(table, dict) else {}
    unknown = sorted(set(own) - set(fingers))
    if unknown:
        raise _fail(path, "pad.fingers", f"fingers of the track ({', '.join(fingers)})", unknown)
    return tuple(_pad(path, f"pad.fingers.{f}", own[f], base) if f in own else base for f in fingers)

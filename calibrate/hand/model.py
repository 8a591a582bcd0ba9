"""The hand model of the seed's section 3.1.1: a rigid palm and 4-DoF fingers (Table 3.1).

Each finger is the DH chain

    link  a    d  theta   alpha
    1     0    0  theta1  pi/2     abduction
    2     a2   0  theta2  0        flexion (metacarpophalangeal)
    3     a3   0  theta3  0        flexion (proximal interphalangeal)
    4     a4   0  theta4  0        flexion (distal interphalangeal)

with ``A_i = Rz(theta_i) Tx(a_i) Rx(alpha_i)``. Its frame 0 sits in the dorsum frame w at
``base`` (4x4, T^w_0); its origin is the first flexion joint centre c1 (eq. 3.33). Frame i has its
origin at the joint centre c_(i+1) (frame 4 at the fingertip marker) and its x axis along the
phalanx. Marker m1 is fixed in frame 2, m2 in frame 3, m3 in frame 4 (at its origin, up to a
sideways offset along z). The seed assumes every marker in the plane of the finger (z = 0, its
eqs. 3.31-3.32); :class:`Finger` keeps the z offsets, which the default fit estimates.

Angles are ``theta1..theta4`` per frame, radians; theta = 0 is the extended finger.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..documents import TOML_LIMIT, loads_toml
from ..errors import ModelError
from ..kinematics.geometry import matrix_from_xyz, transform
from ..names import did_you_mean, missing_file_hint
from ..paths import read_text

ALPHA = (math.pi / 2, 0.0, 0.0, 0.0)
#: links that carry m1, m2, m3 (their DH frame: 2, 3, 4)
MARKER_LINKS = (2, 3, 4)
#: the seed's finger names (Tables 3.2-3.4), in its order
SEED_FINGERS = ("thumb", "index", "medium", "ring", "little")


@dataclass(frozen=True, eq=False)
class Finger:
    """One calibrated (or true) finger.

    Attributes
    ----------
    name : str
    base : ndarray, shape (4, 4)
        DH frame 0 in the dorsum frame w (T^w_0), m.
    lengths : ndarray, shape (3,)
        a2, a3, a4, m.
    markers : ndarray, shape (3, 3)
        m1 in frame 2, m2 in frame 3, m3 in frame 4 (x, y, z), m. ``markers[2, :2]`` is zero.
    labels : tuple of str
        Marker labels m1, m2, m3.
    """

    name: str
    base: np.ndarray
    lengths: np.ndarray
    markers: np.ndarray
    labels: tuple[str, str, str] = ("m1", "m2", "m3")

    def frames(self, angles) -> np.ndarray:
        """DH frames 0..4 in w for ``angles`` (F, 4), shape (F, 5, 4, 4)."""
        return finger_frames(self.base, self.lengths, angles)

    def marker_positions(self, angles) -> np.ndarray:
        """m1, m2, m3 in w for ``angles`` (F, 4), shape (F, 3, 3)."""
        frames = self.frames(angles)
        linked = frames[:, list(MARKER_LINKS)]
        return np.einsum("fmij,mj->fmi", linked[..., :3, :3], self.markers) + linked[..., :3, 3]


def dh_matrices(lengths, angles) -> np.ndarray:
    """``A_1..A_4`` of Table 3.1 for ``angles`` (F, 4), shape (F, 4, 4, 4)."""
    angles = np.atleast_2d(np.asarray(angles, dtype=float))
    a = np.concatenate([[0.0], np.asarray(lengths, dtype=float)])
    c, s = np.cos(angles), np.sin(angles)
    ca, sa = np.cos(ALPHA), np.sin(ALPHA)
    out = np.zeros(angles.shape + (4, 4))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2], out[..., 0, 3] = c, -s * ca, s * sa, a * c
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2], out[..., 1, 3] = s, c * ca, -c * sa, a * s
    out[..., 2, 1], out[..., 2, 2] = sa, ca
    out[..., 3, 3] = 1.0
    return out


def finger_frames(base, lengths, angles) -> np.ndarray:
    """DH frames 0..4 of a finger in w, shape (F, 5, 4, 4)."""
    matrices = dh_matrices(lengths, angles)
    frames = np.empty((5, matrices.shape[0], 4, 4))   # frame-major: each product writes one contiguous block
    frames[0] = base
    for i in range(4):
        np.matmul(frames[i], matrices[:, i], out=frames[i + 1])
    return np.ascontiguousarray(frames.transpose(1, 0, 2, 3))


@dataclass(frozen=True, eq=False)
class HandModel:
    """A hand: the dorsum markers and the fingers.

    Attributes
    ----------
    name : str
    dorsum : ndarray, shape (3, 3)
        Markers l, r, u in w, m (l at the origin, r on +x, u in the xy plane).
    fingers : tuple of Finger
    flexion : dict
        Finger name -> largest simulated flexion of joints 2, 3, 4, rad (simulation only).
    """

    name: str
    dorsum: np.ndarray
    fingers: tuple[Finger, ...]
    flexion: dict

    def finger(self, name: str) -> Finger:
        for finger in self.fingers:
            if finger.name == name:
                return finger
        raise KeyError(name)


def base_from_seed(position, angles) -> np.ndarray:
    """T^w_0 from the seed's Table 3.3 position (m) and Table 3.4 angles (rad)."""
    return transform(matrix_from_xyz(angles), position)


#: the plausible range of each value of a hand description, in the file's units (mm, deg): a hand is a
#: few hundred millimetres across; flexion limits lie in (0, 180] deg (a sensor curve divides by them)
RANGES = {"dorsum": (-500.0, 500.0), "a_mm": (0.0, 300.0), "position_mm": (-500.0, 500.0),
          "rpy_deg": (-360.0, 360.0), "m_mm": (-300.0, 300.0), "flexion_deg": (0.0, 180.0)}
#: the dorsum markers l, r, u must span a plane: r at least this far from l, u this far off the line l-r (mm)
DORSUM_SPREAD_MM = 5.0


def _numbers(path: Path, key: str, value, count: int, bounds: tuple[float, float], *, open_low=False) -> np.ndarray:
    if (not isinstance(value, list) or len(value) != count
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
        shown = repr(value) if len(repr(value)) <= 80 else repr(value)[:77] + "..."
        raise ModelError(f"{path}: {key}: expected {count} finite numbers, found {shown}")
    low, high = bounds
    for v in value:
        if v > high or v < low or open_low and v <= low:
            raise ModelError(f"{path}: {key}: {v:.6g} is out of range; expected values in "
                             f"{'(' if open_low else '['}{low:g}, {high:g}]")
    return np.array(value, dtype=float)


#: two markers of a hand description closer than this (m) in the extended hand are one marker given twice
COINCIDENT = 1e-3


def _distinct_markers(path: Path, dorsum: np.ndarray, fingers) -> None:
    """Refuse two markers (the dorsum's l, r, u, every finger's m1-m3) within :data:`COINCIDENT` of each other in
    the extended hand: a simulated capture would hold one point under two labels."""
    keys = [f"dorsum.{k}_mm" for k in "lru"] + [f"fingers.{f.name}.m{i}_mm" for f in fingers for i in (1, 2, 3)]
    points = np.concatenate([dorsum] + [f.marker_positions(np.zeros((1, 4)))[0] for f in fingers])
    gaps = np.linalg.norm(points[:, None] - points[None], axis=2)
    np.fill_diagonal(gaps, np.inf)
    first, second = np.unravel_index(np.argmin(gaps), gaps.shape)
    if gaps[first, second] < COINCIDENT:
        first, second = sorted((first, second))
        raise ModelError(f"{path}: {keys[first]} and {keys[second]}: the two markers lie {gaps[first, second] * 1e3:.3g} mm "
                         f"apart in the extended hand; expected markers at least {COINCIDENT * 1e3:g} mm apart")


def load_hand_toml(path) -> HandModel:
    """Read a hand description (``robots/hand_default.toml`` is the format's example).

    Lengths in mm and angles in degrees in the file; SI in the returned model.
    """
    path = Path(path)
    what = "a hand description (TOML text)"
    data = loads_toml(read_text(path, error=ModelError, what=what, limit=TOML_LIMIT), path, error=ModelError, what=what)
    dorsum = data.get("dorsum")
    if not isinstance(dorsum, dict) or set(dorsum) != {"l_mm", "r_mm", "u_mm"}:
        raise ModelError(f"{path}: [dorsum]: expected l_mm, r_mm, u_mm")
    markers = np.stack([_numbers(path, f"dorsum.{k}", dorsum[k], 3, RANGES["dorsum"]) for k in ("l_mm", "r_mm", "u_mm")])
    across = np.linalg.norm(markers[1] - markers[0])
    off = np.linalg.norm(np.cross(markers[1] - markers[0], markers[2] - markers[0])) / across if across else 0.0
    if across < DORSUM_SPREAD_MM or off < DORSUM_SPREAD_MM:
        raise ModelError(f"{path}: [dorsum]: l, r, u span no plane (r {across:.3g} mm from l, u {off:.3g} mm off the "
                         f"line l-r); expected both at least {DORSUM_SPREAD_MM:g} mm")
    markers = markers * 1e-3
    tables = data.get("fingers")
    if not isinstance(tables, dict) or not tables:
        raise ModelError(f"{path}: expected [fingers.<name>] tables")
    fingers, flexion = [], {}
    required = {"a_mm", "position_mm", "rpy_deg", "m1_mm", "m2_mm", "m3_mm", "flexion_deg"}
    for name, table in tables.items():
        if not isinstance(table, dict) or set(table) != required:
            found = sorted(table) if isinstance(table, dict) else table
            raise ModelError(f"{path}: [fingers.{name}]: expected keys {', '.join(sorted(required))}, found {found}")
        where = f"fingers.{name}"
        lengths = _numbers(path, f"{where}.a_mm", table["a_mm"], 3, RANGES["a_mm"], open_low=True) * 1e-3
        base = base_from_seed(_numbers(path, f"{where}.position_mm", table["position_mm"], 3, RANGES["position_mm"]) * 1e-3,
                              np.radians(_numbers(path, f"{where}.rpy_deg", table["rpy_deg"], 3, RANGES["rpy_deg"])))
        m = np.stack([_numbers(path, f"{where}.m{i}_mm", table[f"m{i}_mm"], 3, RANGES["m_mm"]) for i in (1, 2, 3)]) * 1e-3
        if m[0, 2] != 0.0 or m[2, 0] != 0.0 or m[2, 1] != 0.0:
            raise ModelError(f"{path}: {where}: m1 must have z = 0 (it defines the finger plane) and m3 must be "
                             f"(0, 0, z) (it defines the fingertip)")
        fingers.append(Finger(name=name, base=base, lengths=lengths, markers=m))
        flexion[name] = np.radians(_numbers(path, f"{where}.flexion_deg", table["flexion_deg"], 3, RANGES["flexion_deg"],
                                            open_low=True))
    _distinct_markers(path, markers, fingers)
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name.strip() or any(ord(c) < 32 for c in name) or len(name) > 200:
        shown = repr(name) if len(repr(name)) <= 60 else repr(name)[:57] + "..."
        raise ModelError(f"{path}: name: expected the hand's name (text of at most 200 characters, no control "
                         f"characters), found {shown}")
    return HandModel(name=name, dorsum=markers, fingers=tuple(fingers), flexion=flexion)


def shipped_hands() -> list[str]:
    """The names of the hand descriptions shipped in ``robots/`` (``hand_*.toml``)."""
    folder = resources.files("calibrate.robots")
    return sorted(Path(e.name).stem for e in folder.iterdir() if e.name.startswith("hand") and e.name.endswith(".toml"))


def load_hand(name_or_path: str = "hand_default") -> HandModel:
    """A shipped hand (``robots/<name>.toml``) or a hand TOML file."""
    path = Path(name_or_path)
    folder = resources.files("calibrate.robots")
    if not path.suffix:
        path = Path(str(folder / f"{name_or_path}.toml"))
    if not path.is_file():
        hint = did_you_mean(str(name_or_path), shipped_hands()) if not Path(name_or_path).suffix else \
            missing_file_hint(path.parent, path.name)
        raise ModelError(f"no hand description '{name_or_path}'{hint} (shipped: {', '.join(shipped_hands()) or 'none'})")
    return load_hand_toml(path)

"""Coupled joints: the physical joint values a chain moves by, from the controller's readings.

On some arms a controller reading is not the angle between two links: on FANUC arms the J3
reading is the forearm's angle to the horizontal, so the physical elbow angle is J3 + J2. A
:class:`Coupling` states the map once, in SI units::

    physical = matrix @ readings + offset        (readings and physical values: rad or m)

A chain's forward kinematics (:meth:`SerialChain.link_poses`) takes physical values; a session's
readings (``home``, ``start``, ``end``, poses, per-frame channels) are controller readings. The
map is declared in a robot's DH table or in ``session.toml`` (``[coupling]``, docs/sessions.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..names import key_hint

_KEYS = {"matrix", "offset", "identify"}
#: the largest coupling offset (rad or m) and matrix entry (SI) taken: a kilometre, a thousand radians (the robot
#: file's bound on any length and angle; calibration.json's reader refuses beyond it too)
OFFSET_BOUND = 1e3


@dataclass(frozen=True, eq=False)
class Coupling:
    """physical = ``matrix @ readings + offset``, SI units.

    Attributes
    ----------
    matrix : ndarray, shape (n, n)
        Entry (i, j) in units of joint i per unit of joint j (dimensionless between two revolute
        or two prismatic joints; rad/m or m/rad between kinds).
    offset : ndarray, shape (n,)
        Physical value at zero readings, rad or m.
    identify : tuple of (int, int)
        0-based (row, column) entries of ``matrix`` whose value the calibration should identify
        (a coupling ratio known only nominally); empty when all are taken as given.
    source : str
        Where it was declared (a file path).
    """

    matrix: np.ndarray
    offset: np.ndarray
    identify: tuple[tuple[int, int], ...] = ()
    source: str = ""

    @property
    def n_joints(self) -> int:
        return self.matrix.shape[0]

    def physical(self, readings) -> np.ndarray:
        """Physical joint values for readings of shape (n,) or (m, n), same shape, SI."""
        readings = np.asarray(readings, dtype=float)
        return readings @ self.matrix.T + self.offset

    def readings(self, physical) -> np.ndarray:
        """Controller readings for physical values of shape (n,) or (m, n), same shape, SI."""
        physical = np.asarray(physical, dtype=float)
        return np.linalg.solve(self.matrix, (physical - self.offset).T).T


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _finite(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


def coupling_from_toml(table, scales, *, where: str, error: type[Exception], source: str = "") -> Coupling:
    """A :class:`Coupling` from a ``[coupling]`` TOML table written in file units.

    Parameters
    ----------
    table : object
        The parsed TOML value (validated here: a table with ``matrix``, optional ``offset`` and
        ``identify``).
    scales : sequence of float, length n
        SI units per file unit of each joint's reading (rad per deg, m per mm ...).
    where : str
        Prefix of messages (the file and key).
    error : exception class
        Raised on anything malformed, naming what was expected and what was found.
    """
    scales = np.asarray(scales, dtype=float)
    n = scales.size
    if not isinstance(table, dict):
        raise error(f"{where}: expected a [coupling] table with matrix (and optional offset, identify), "
                    f"found {_shown(table)}")
    unknown = set(table) - _KEYS
    if unknown:
        raise error(f"{where}: {', '.join(sorted(unknown))}: unknown key{key_hint(unknown, _KEYS)}; "
                    f"expected {', '.join(sorted(_KEYS))}")
    if "matrix" not in table:
        raise error(f"{where}: matrix: missing (required): {n} rows of {n} numbers, physical = matrix @ readings + offset")
    rows = table["matrix"]
    if not (isinstance(rows, list) and len(rows) == n and all(isinstance(r, list) and len(r) == n for r in rows)):
        raise error(f"{where}: matrix: expected {n} rows of {n} numbers (one per joint), found {_shown(rows)}")
    if not all(_finite(v) for r in rows for v in r):
        raise error(f"{where}: matrix: every entry must be a finite number, found {_shown(rows)}")
    given = np.array(rows, dtype=float)
    if np.linalg.cond(given) > 1e12:
        raise error(f"{where}: matrix: singular (some physical joint would not follow the readings); expected an "
                    "invertible matrix, e.g. the identity with the coupling ratios off the diagonal")
    matrix = given * scales[:, None] / scales[None, :]
    offset_value = table.get("offset", [0.0] * n)
    if not (isinstance(offset_value, list) and len(offset_value) == n and all(_finite(v) for v in offset_value)):
        raise error(f"{where}: offset: expected {n} finite numbers (one per joint), found {_shown(offset_value)}")
    offset = np.array(offset_value, dtype=float) * scales
    if np.abs(offset).max(initial=0.0) > OFFSET_BOUND or np.abs(matrix).max() > OFFSET_BOUND:
        raise error(f"{where}: {'offset' if np.abs(offset).max(initial=0.0) > OFFSET_BOUND else 'matrix'}: beyond "
                    f"+-{OFFSET_BOUND:g} (rad or m, SI, once in the file's units); expected a joint value's offset and "
                    "ratios of a real coupling (a typing or unit error overflows every joint value)")
    identify_value = table.get("identify", False)
    if isinstance(identify_value, bool):
        identify = tuple((i, j) for i in range(n) for j in range(n) if i != j and given[i, j] != 0.0) if identify_value else ()
        if identify_value and not identify:
            raise error(f"{where}: identify = true, but the matrix couples no joints (no off-diagonal entry); "
                        "expected [[row, column], ...] or a matrix with the nominal ratios")
    else:
        if not isinstance(identify_value, list):
            raise error(f"{where}: identify: expected true, false or a list of [row, column] pairs (1-based), found "
                        f"{_shown(identify_value)}")
        pairs = []
        for pair in identify_value:
            if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(v, int) and not isinstance(v, bool)
                                                                     and 1 <= v <= n for v in pair)):
                raise error(f"{where}: identify: expected [row, column] pairs of joint numbers 1..{n}, found {_shown(pair)}")
            if (pair[0] - 1, pair[1] - 1) in pairs:
                raise error(f"{where}: identify: entry {pair} is listed twice")
            if pair[0] == pair[1] or given[pair[0] - 1, pair[1] - 1] == 0.0:
                raise error(f"{where}: identify: entry {pair} is {'on the diagonal' if pair[0] == pair[1] else 'zero'}; "
                            "expected an off-diagonal non-zero entry of the matrix (a coupling ratio to identify)")
            pairs.append((pair[0] - 1, pair[1] - 1))
        identify = tuple(pairs)
    return Coupling(matrix=matrix, offset=offset, identify=identify, source=source)

"""The DH table of any chain (a URDF's, an example-robot-data arm's), as a ``robots/`` TOML file.

:func:`dh_table` converts a chain's joint axis lines at zero readings into standard DH rows (or
Hayati rows where consecutive axes are near parallel, :mod:`calibrate.kinematics.dh`), with
DH frame 0 placed on axis 1 under the chain's root frame (written as ``[base]``, the pose of
frame 0 in the root frame) and the chain's tool point in the last DH frame. The text is parsed
back and its forward kinematics compared with the chain's at random configurations, so every
table carries the evidence that it is the same robot (``fk_error``). A DH table holds the tool
point, not the tool frame's orientation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .chain import REVOLUTE, DHRow, SerialChain, dh_chain_from_text
from .coupling import Coupling
from .dh import dh_from_axes
from .geometry import rpy_from_matrix

_LENGTH_DIGITS, _ANGLE_DIGITS = 12, 10  #: decimals written: 1e-12 m, 1e-10 deg


@dataclass(frozen=True, eq=False)
class NominalTable:
    """The DH table of a chain and the evidence that it reproduces the chain.

    Attributes
    ----------
    chain : SerialChain
        The chain converted.
    rows : tuple of DHRow
        Its DH/Hayati rows (SI), as written.
    base : ndarray, shape (4, 4)
        DH frame 0 in the chain's root frame.
    tool_point : ndarray, shape (3,)
        The chain's tool point in the last DH frame, m.
    text : str
        The table as a ``robots/`` TOML file (m, deg).
    fk_error : float
        Largest distance between the chain's tool point and the parsed table's, m, over
        ``configurations`` random readings within the limits.
    configurations : int
    """

    chain: SerialChain
    rows: tuple[DHRow, ...]
    base: np.ndarray
    tool_point: np.ndarray
    text: str
    fk_error: float
    configurations: int


def _length(value: float) -> float:
    return round(float(value), _LENGTH_DIGITS) + 0.0


def _angle(value: float) -> float:
    return round(math.degrees(float(value)), _ANGLE_DIGITS) + 0.0


def _reading(kind: str, value: float) -> float:
    return _angle(value) if kind == REVOLUTE else _length(value)


def _limit(kind: str, value: float) -> float:
    """Limits need no more than 1e-6 deg or 1e-9 m (they bound a configuration, not a pose)."""
    return round(math.degrees(value), 6) + 0.0 if kind == REVOLUTE else round(float(value), 9) + 0.0


def _list(values) -> str:
    return "[" + ", ".join(repr(v) for v in values) + "]"


def _quoted(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    return '"' + "".join(c if c >= " " and c != "\x7f" else f"\\u{ord(c):04x}" for c in escaped) + '"'


def dh_toml_text(rows, *, name: str, tool_point, base=None, home=None, coupling: Coupling | None = None,
                 description: str = "", comment: str = "") -> str:
    """A DH table file (the format of docs/robots.md; lengths in m, angles in deg) from SI rows.

    Parameters
    ----------
    rows : sequence of DHRow
    tool_point : array-like, shape (3,)
        Tool point in the last DH frame, m.
    base : array-like, shape (4, 4), optional
        DH frame 0 in the root frame; omitted when the identity.
    home : array-like, shape (n,), optional
        Home readings, SI.
    coupling : Coupling, optional
        Written as ``[coupling]`` in the file's units.
    comment : str
        Lines written as ``#`` comments at the top (sources, how it was made).
    """
    rows = tuple(rows)
    lines = [f"# {line}".rstrip() for line in comment.splitlines()]
    lines += [f"name = {_quoted(name)}"]
    if description:
        lines.append(f"description = {_quoted(description)}")
    lines += ['length_unit = "m"', 'angle_unit = "deg"']
    if home is not None:
        lines.append(f"home = {_list(_reading(row.kind, v) for row, v in zip(rows, home))}")
    for row in rows:
        lines += ["", "[[joint]]", f"name = {_quoted(row.name)}", f'type = "{row.kind}"', f"a = {_length(row.a)!r}",
                  f"alpha = {_angle(row.alpha)!r}", f"d = {_length(row.d)!r}", f"theta = {_angle(row.theta)!r}"]
        if row.convention == "Hayati" or abs(row.beta) > 1e-9:
            lines.append(f"beta = {_angle(row.beta)!r}")
        lines.append(f"limits = {_list(_limit(row.kind, v) for v in row.limits)}")
    lines += ["", "[tool]", f"point = {_list(_length(v) for v in tool_point)}"]
    if base is not None and not np.allclose(base, np.eye(4), rtol=0.0, atol=1e-15):
        base = np.asarray(base, dtype=float)
        lines += ["", "[base]  # DH frame 0 in the chain's root frame: xyz (m), rpy (deg, URDF roll-pitch-yaw)",
                  f"xyz = {_list(_length(v) for v in base[:3, 3])}",
                  f"rpy = {_list(_angle(v) for v in rpy_from_matrix(base[:3, :3]))}"]
    if coupling is not None:
        scales = np.array([math.pi / 180.0 if row.kind == REVOLUTE else 1.0 for row in rows])
        matrix = coupling.matrix * scales[None, :] / scales[:, None]
        lines += ["", "[coupling]  # physical = matrix @ readings + offset"]
        lines.append("matrix = [" + ", ".join(_list(round(float(v), 12) + 0.0 for v in r) for r in matrix) + "]")
        lines.append(f"offset = {_list(_reading(row.kind, v) for row, v in zip(rows, coupling.offset))}")
        if coupling.identify:
            lines.append(f"identify = {_list([i + 1, j + 1] for i, j in coupling.identify)}")
    return "\n".join(lines) + "\n"


def dh_table(chain: SerialChain, rng: np.random.Generator, *, configurations: int = 1000, name: str | None = None,
             description: str = "", comment: str = "") -> NominalTable:
    """The DH table of ``chain`` (see the module docstring) with its forward-kinematics check.

    Parameters
    ----------
    chain : SerialChain
    rng : numpy.random.Generator
        Draws the check's configurations (uniform within the joint limits).
    configurations : int
        How many configurations the check compares.
    """
    zero = np.zeros(chain.n_joints)
    points, directions = chain.axis_lines(zero)
    tool = chain.tool_pose(zero)[0]
    result = dh_from_axes(points, directions, [j.kind for j in chain.joints], zero, names=chain.joint_names,
                          limits=[j.limits for j in chain.joints], root_pose=np.eye(4), tool_pose=tool)
    tool_point = np.linalg.solve(result.frames[-1], tool[:, 3])[:3]
    text = dh_toml_text(result.rows, name=name or chain.name, tool_point=tool_point, base=result.base,
                        home=chain.home, coupling=chain.coupling, description=description, comment=comment)
    parsed = dh_chain_from_text(text, f"<DH table of {chain.name}>")
    q = chain.random_configurations(configurations, rng)
    error = np.linalg.norm(parsed.tool_pose(q)[:, :3, 3] - chain.tool_pose(q)[:, :3, 3], axis=1)
    return NominalTable(chain=chain, rows=parsed.dh, base=result.base, tool_point=parsed.dh_tool, text=text,
                        fk_error=float(error.max()), configurations=configurations)


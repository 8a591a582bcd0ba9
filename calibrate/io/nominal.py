"""``calibrate nominal``: a chain's DH table as a ``robots/`` file, checked against a session's sweeps.

The table comes from :func:`calibrate.kinematics.nominal.dh_table` (with its forward-kinematics
evidence). With a session, each sweep's declared travel (``end - start``, the controller's sense)
is set beside the model's joint: its axis at home, its limits, and whether the sweep's first and
last configurations lie within every joint's limits. That is all a declaration can tell: whether
the markers really turned the way the readings say needs the fitted axes, which the arm pipeline
checks (a reading sense opposite to the model's shows there as a flipped axis).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SessionError
from ..kinematics.chain import REVOLUTE, load_model
from ..kinematics.nominal import NominalTable, dh_table
from .files import write_text_atomic
from .declaration import before_capturing
from .session import ArmSession, load_arm_session


@dataclass(frozen=True, eq=False)
class SweepSense:
    """One sweep of a session beside the model's joint.

    Attributes
    ----------
    joint : int
        0-based joint.
    start, end : float
        The sweep's declared readings, rad or m.
    axis : ndarray, shape (3,)
        The joint's axis direction at home in the model's root frame (positive readings turn
        right-handed about it).
    outside : tuple of str
        The joints (names) whose value leaves its limits at the sweep's start or end.
    """

    joint: int
    name: str
    kind: str
    start: float
    end: float
    axis: np.ndarray
    limits: tuple[float, float]
    outside: tuple[str, ...]

    @property
    def sense(self) -> int:
        """+1 when the readings increase over the sweep, -1 when they decrease."""
        return 1 if self.end > self.start else -1


@dataclass(frozen=True, eq=False)
class NominalReport:
    """What ``calibrate nominal`` prints: the table, and the session's sweeps beside it."""

    table: NominalTable
    senses: tuple[SweepSense, ...] = ()
    session: ArmSession | None = None
    written: Path | None = None


def _senses(session: ArmSession, table: NominalTable) -> tuple[SweepSense, ...]:
    chain = table.chain
    if session.model.n_joints != chain.n_joints:
        raise SessionError(f"{session.path}: the session's robot has {session.model.n_joints} joints, "
                           f"{chain.name} has {chain.n_joints}; expected the same robot")
    coupling = session.coupling or chain.coupling
    physical = (lambda q: coupling.physical(q)) if coupling is not None else (lambda q: q)
    _, directions = chain.axis_lines(physical(session.home))
    lower, upper = chain.limits.T
    out = []
    for sweep in session.sweeps:
        outside = set()
        for reading in (sweep.start, sweep.end):
            q = session.home.copy()
            q[sweep.joint] = reading
            value = physical(q)
            outside |= {chain.joint_names[k] for k in np.flatnonzero((value < lower - 1e-12) | (value > upper + 1e-12))}
        joint = chain.joints[sweep.joint]
        out.append(SweepSense(joint=sweep.joint, name=joint.name, kind=joint.kind, start=sweep.start, end=sweep.end,
                              axis=directions[sweep.joint], limits=joint.limits,
                              outside=tuple(name for name in chain.joint_names if name in outside)))
    return tuple(out)


def nominal_report(spec: str, rng: np.random.Generator, *, root: str | None = None, tip: str | None = None,
                   session=None, output: str | os.PathLike | None = None, allow_outside: bool = False,
                   configurations: int = 1000) -> NominalReport:
    """The DH table of a robot (a URDF with root and tip, a robots/ or example-robot-data name).

    Parameters
    ----------
    spec : str
        The robot: path to a .urdf or .toml (relative to the working directory), or a name.
    rng : numpy.random.Generator
        Draws the configurations of the forward-kinematics check.
    session : path-like, optional
        A session folder whose sweeps are set beside the joints (:class:`SweepSense`).
    output : path-like, optional
        Where to write the table (atomically); nothing is written when anything fails.
    """
    chain = load_model(spec, root=root, tip=tip, base_dir=".")
    source = chain.source or str(spec)
    comment = (f"DH table of {source} ({chain.root_link} -> {chain.tip_link}), written by calibrate nominal.\n"
               "Frame 0 lies on axis 1 under the chain's root frame ([base]: its pose there); the tool point is\n"
               "the tip link's origin (its orientation is not part of a DH table).")
    table = dh_table(chain, rng, configurations=configurations, name=Path(str(spec)).stem, comment=comment)
    senses = ()
    loaded = None
    if session is not None:
        with before_capturing():          # the sweeps are planned before they are recorded
            loaded = load_arm_session(session, allow_outside=allow_outside)
        senses = _senses(loaded, table)
    written = None
    if output is not None:
        written = Path(output)
        write_text_atomic(written, table.text)
    return NominalReport(table=table, senses=senses, session=loaded, written=written)


def sense_lines(report: NominalReport) -> list[str]:
    """The sweeps beside the joints as ``#`` comment lines (stdout then stays a valid TOML file)."""
    if report.session is None:
        return []
    lines = [f"# sweeps of {report.session.path} beside the joints (readings as declared; axis at home, root frame):"]
    for s in report.senses:
        unit, scale = ("deg", 180.0 / math.pi) if s.kind == REVOLUTE else ("mm", 1e3)
        flag = f"  OUTSIDE the limits of {', '.join(s.outside)}" if s.outside else ""
        lines.append(f"#   joint {s.joint + 1} {s.name}: {s.start * scale:+.4g} -> {s.end * scale:+.4g} {unit} "
                     f"(sense {'+' if s.sense > 0 else '-'}), axis [{', '.join(f'{v:+.3f}' for v in s.axis)}], "
                     f"limits [{s.limits[0] * scale:.4g}, {s.limits[1] * scale:.4g}] {unit}{flag}")
    swept = {s.joint for s in report.senses}
    missing = [str(k + 1) for k in range(report.table.chain.n_joints) if k not in swept]
    if missing:
        lines.append(f"#   no sweep of joint(s) {', '.join(missing)}")
    lines.append("# not checked here: whether the markers turned the way the readings say (that needs the axes "
                 "fitted by calibrate arm)")
    return lines

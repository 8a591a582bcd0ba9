"""A laser tracker's circle point analysis of a FANUC-type arm, written as one table and its declaration.

The tracker case of issue 12: every joint stops a few times (default 6) at readings spread over
60-100 deg either side of home, in random order and none within 5 deg of home; reflectors on the
flange (the ``TCP`` and two more); the controller's J3 reading coupled to J2 (physical J3 = J3 +
ratio * J2). The truth is the simulator's own: :func:`calibrate.simulate.arm.simulate_arm` makes
the true chain, base and reflectors, and the physical configuration of every stop is the coupling
matrix applied here to the written readings; nothing of the arm pipeline is used. Faults on request
(a stop left out, two stops written with each other's readings, one reading wrong by 10 deg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..kinematics.chain import load_model
from .arm import ArmSimulationOptions, SimulatedArm, simulate_arm

#: the default home readings (deg) of :func:`write_tracker_session`
TRACKER_HOME_DEG = (10.0, -20.0, 30.0, 20.0, -40.0, 30.0)
FAULTS = ("missing", "swap", "reading")
#: what the table holds of the readings: the moving joint's only, or every joint's per stop ("every": the
#: J3 reading held while J2 turns, so the forearm turns with J2 through the coupling; "compensated": the J3
#: reading changed with J2's so that the forearm keeps its angle, as an operator jogging in world mode)
READINGS = ("moving", "every", "compensated")


@dataclass(frozen=True, eq=False)
class TrackerSession:
    """A written tracker session and its truth.

    Attributes
    ----------
    folder : Path
        Holds ``session.toml`` and ``cpa.csv`` (mm and deg, one row per stop, column ``sweep``).
    sim : SimulatedArm
        The true chain, base (capture frame) and reflectors on the last link.
    configurations : dict
        Joint (0-based) -> (stops, 6) physical joint values of that sweep's stops as measured, rad.
    matrix : ndarray, shape (6, 6)
        The true coupling: physical = matrix @ readings.
    """

    folder: Path
    sim: SimulatedArm
    configurations: dict
    matrix: np.ndarray


def write_tracker_session(folder, rng: np.random.Generator, *, stops: int = 6, noise: float = 0.02e-3,
                          ratio: float = 1.0, identify: bool = False, wrap: bool = False,
                          fault: str | None = None, readings: str = "moving", robot: str = "fanuc_lrmate200id",
                          compliance: tuple = (), backlash: tuple = (), home_deg=TRACKER_HOME_DEG) -> TrackerSession:
    """Simulate a tracker CPA of a FANUC-type arm (default ``fanuc_lrmate200id``) and write it into ``folder``.

    Parameters
    ----------
    folder : path-like
        An existing directory; ``session.toml`` and ``cpa.csv`` are written into it.
    rng : numpy.random.Generator
        The only source of randomness (robot, reflectors, stops, noise).
    stops : int
        Stops per joint.
    noise : float
        Reflector noise, standard deviation per coordinate, m.
    ratio : float
        True J3/J2 coupling entry; the session declares the robot file's (1) unless ``identify``
        adds a ``[coupling]`` with ``identify = [[3, 2]]``.
    wrap : bool
        Joint 6 homed at 170 deg, its readings written wrapped to -180..180, declared continuous.
    readings : str
        One of :data:`READINGS`: "moving" (a column ``reading``, the moving joint's), "every" or
        "compensated" (columns ``q1..q6``, every joint's reading at every stop).
    fault : str or None
        "missing" (joint 5's third stop left out), "swap" (joint 3's second and fifth stops written
        with each other's readings), "reading" (joint 2's fourth reading written 10 deg off).
    robot : str
        A robots/ arm whose file declares the FANUC J2/J3 coupling (``fanuc_r2000ic165f``: a heavy one).
    compliance : tuple
        Per joint c_j, rad/(N m): the arm deflects under gravity (:attr:`ArmSimulationOptions.compliance`;
        the robot file must declare masses).
    backlash : tuple
        Per joint b_j, rad: the joint sits b_j / 2 to the side its gravity torque pushes.
    home_deg : sequence of float
        Home readings, deg.
    """
    if readings not in READINGS:
        raise ValueError(f"unknown readings '{readings}'; expected one of {', '.join(READINGS)}")
    if fault is not None and fault not in FAULTS:
        raise ValueError(f"unknown fault '{fault}'; expected one of {', '.join(FAULTS)}")
    folder = Path(folder)
    nominal = load_model(robot)
    options = ArmSimulationOptions(markers_per_link=0, last_link_markers=2, noise=noise, frames=stops,
                                   compliance=tuple(compliance), backlash=tuple(backlash))
    home = np.radians(np.asarray(home_deg, dtype=float))
    if wrap:
        home[5] = math.radians(170.0)
    sim = simulate_arm(nominal, rng, robot=robot, options=options, home=home)
    matrix = np.eye(6)
    matrix[2, 1] = ratio
    home_readings = np.linalg.solve(matrix, sim.home)      # sim.home is physical
    labels = tuple(sim.marker_links)
    every = readings != "moving"
    columns = ",".join(f"q{k + 1}" for k in range(6)) if every else "reading"
    lines = [f"sweep,{columns}," + ",".join(f"{m}_{a}" for m in labels for a in "xyz")]
    configurations = {}
    for j in range(6):
        span = math.radians(rng.uniform(60.0, 100.0))
        values = home_readings[j] + np.linspace(-span, span, stops)
        values = values + np.where(np.abs(values - home_readings[j]) < math.radians(5), math.radians(8), 0.0)
        values = rng.permutation(values)                   # any order, none at home
        raw = np.tile(home_readings, (stops, 1))
        raw[:, j] = values
        if readings == "compensated":   # the other readings keep every physical joint but j where it was
            physical = np.tile(sim.home, (stops, 1))
            physical[:, j] = sim.home[j] + matrix[j, j] * (values - home_readings[j])
            raw = np.linalg.solve(matrix, physical.T).T
        physical = raw @ matrix.T
        true = np.stack([sim.true_marker_positions(physical)[m] for m in labels], axis=1)
        written = values.copy()
        if fault == "swap" and j == 2:
            written[[1, 4]] = written[[4, 1]]
        if fault == "reading" and j == 1:
            written[3] += math.radians(10.0)
        if fault == "missing" and j == 4:
            keep = np.arange(stops) != 2
            written, true, physical, raw = written[keep], true[keep], physical[keep], raw[keep]
        if wrap and j == 5:
            written = (written + math.pi) % (2 * math.pi) - math.pi      # the controller's -180..180
        configurations[j] = physical
        measured = true + rng.normal(0.0, noise, true.shape)
        for k in range(len(written)):
            shown = raw[k].copy()
            shown[j] = written[k]
            cells = [str(j + 1)] + ([repr(float(math.degrees(v))) for v in shown] if every else
                                    [repr(float(math.degrees(written[k])))])
            cells += [repr(float(v * 1e3)) for v in measured[k].ravel()]
            lines.append(",".join(cells))
    (folder / "cpa.csv").write_text("\n".join(lines) + "\n")
    markers = "\n".join(f'{m} = ["{m}_x", "{m}_y", "{m}_z"]' for m in labels)
    sweeps = "\n".join(f'[[sweep]]\njoint = {j + 1}\ncapture = "cpa.csv"\ntable = "tracker"\n' for j in range(6))
    text = (f'robot = "{robot}"\njoint_units = "deg"\nhome = {np.degrees(home_readings).tolist()}\n'
            + ("continuous = [6]\n" if wrap else "")
            + 'tcp_marker = "TCP"\n\n[tables.tracker]\nrows = "stops"\nlength_unit = "mm"\nsweep_column = "sweep"\n'
            + ("[tables.tracker.readings]\n" + "".join(f'{k + 1} = "q{k + 1}"\n' for k in range(6)) if every
               else 'reading = "reading"\n') + f'[tables.tracker.markers]\n{markers}\n\n{sweeps}'
            + (f"\n[coupling]\nmatrix = {nominal.coupling.matrix.tolist()}\nidentify = [[3, 2]]\n" if identify else ""))
    (folder / "session.toml").write_text(text)
    return TrackerSession(folder=folder, sim=sim, configurations=configurations, matrix=matrix)

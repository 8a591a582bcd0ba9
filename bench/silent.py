"""No silent wrong answer (issue 27): faults a cell really makes, and whether the verdict says so.

Per robot (ur5, ur10, panda, kuka_kr6_r900, abb_irb120, stanford_arm), seed (1, 2, 3) and dwell (0 and
0.5 s: ``DWELLS``, the arm at rest for 50 of the 300 frames at both ends of each sweep, as an operator
pauses, or the cosine profile alone), a clean simulated session (``simulate_arm``, 300 frames per sweep,
the simulator's default 0.5 mm noise and placement errors, the model's home) is written, loaded and
calibrated with the default method (``fused``) and with ``thesis``; then each fault below is applied to
a copy (``dataclasses.replace``, nothing mutated) and calibrated again. A result is scored by its tool-point RMS over 500 random
configurations against the simulator's truth (as ``bench/compliance.py``'s ``_tcp``; in the capture
frame, so a scale error also moves the base) and by ``calibration.verdict.status`` (``ok``,
``suspect``, ``failed``), or ``refused`` when ``calibrate_arm`` raises a
``calibrate.errors.CalibrationError``. A case is SILENT when its status is ``ok`` and its error
exceeds both 1.5 times the clean session's (same robot, seed, method, dwell and setup: plain, readings,
end-effector only, bar) and 0.2 mm. A false alarm is a clean session whose status is not ``ok``.

Clean sessions (the false-alarm count): 8 robots (the six above, melfa_rv2a and xarm7), seeds 1-3,
each in three setups: ``plain`` (two markers per link and TCP), ``readings`` (per-frame readings,
``ArmSimulationOptions(readings=True)``) and ``end-effector only`` (markers only on the last link:
``markers_per_link=0, last_link_markers=2`` and TCP), 72 sessions; and the scale bar family's clean
session with the bar (18). A clean session that the library refuses by design (a
``CalibrationError``) is counted apart as ``refused``, with its reason.

Faults (joint and sweep numbers 1-based, as calibrate's messages write them):

- ``home typo``: ``session.home[k]`` and that joint's sweep ``start`` both off by 0.1, 0.3, 0.8 or
  3.0 deg, for joints 2, 3 and 5; a prismatic joint (stanford_arm's joint 3) by 0.1, 0.3, 0.8 or
  3.0 mm instead;
- ``tcp knock``: the TCP marker moved 3 mm (its link frame, x) from the middle of the sweep of joint
  4 on (and in every later sweep), the captures edited after the fact;
- ``link knock``: a link marker moved 2 mm (a seeded random direction, its link frame) between
  sweeps, by the simulator's ``knocks`` (same seed, so the same truth): the last link's ``L<n>_A``
  from the sweep of joint 4 on, and ``L3_A`` from the sweep of joint 2 on;
- ``off home``: joint 2 sits 0.2, 0.5 or 2.0 deg off home during the sweep of joint 4 (the
  simulator's ``off_home=((3, 1, offset),)``, as ``tests/arm/test_faults.py``);
- ``drift``: every marker of the sweep of joint 2 drifts linearly from 0 to 0.2, 0.5 or 1.0 mm (one
  seeded random direction) over that sweep, and is back in the next;
- ``scale``: every capture's positions multiplied by 1.005 or 1.01 (about the capture origin);
- ``scale bar``: the same scale errors with a 500 mm scale bar in every capture (BAR1 at
  (0.6, -0.4, 0) m, BAR2 0.5 m along x from it, static, with the simulation's noise, added before
  the scale, as ``with_bar`` in tests/arm/test_scale_bar.py) and the session declaring it
  (``[scale_bar] markers = ["BAR1", "BAR2"], length_mm = 500.0, std_mm = 0.01`` appended to the
  written session.toml, loaded again with ``load_arm_session``); its clean reference is the bar
  session at scale 1 (``clean (bar)``), which also checks that the bar causes no false alarm;
- ``readings``: the home typos again with per-frame readings (``ArmSimulationOptions(readings=True)``;
  their clean reference is the clean family's ``readings`` setup, the same simulation).

A fault that does not apply to a robot (e.g. an angle offset of a prismatic joint) is a row
``n/a`` with the reason. Each family prints a markdown table (errors RMS over the seeds that were
not refused; ratio: the worst seed's faulty over clean error; verdicts ok/suspect/failed/refused
over the seeds), then a summary: silent cases per family, method and robot, false alarms on
clean sessions per setup, method and dwell, the end check's precision on the clean sessions (std, frames
of the final dwell, |error| / std per dwell and joint), the end check of the typed joint for every silent
home typo of the default method (error, std, frames of the final dwell), and the scale bar's factor
against the truth. An exception that is not a ``CalibrationError`` is a row ``crashed`` (counted and printed,
never hidden). Worker processes: ``--jobs`` (default 2), each with one refinement thread.
Measured on a 2-core machine with other work on it (load average about 7), 2026-12-25: the full run
with both dwells (336 jobs, 3024 calibrations) 1475 s, ``--quick`` 146 s (without the dwell sessions,
at lighter loads: 225-397 s and 16-38 s); every seed of every robot fits the budget, none is
dropped. ``--families`` runs some families only. docs/silent.md has the results.
The per-seed rows (scenario, status, errors, reasons, warnings, end checks, scale bar factor, seconds) are in
``--json``.

    python bench/silent.py                  # 6 robots (clean: 8), seeds 1-3
    python bench/silent.py --quick          # ur5 and stanford_arm, seed 1 (clean too)
    python bench/silent.py --json out.json  # also every row (one per seed) as JSON
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

import numpy as np

ROBOTS = ("ur5", "ur10", "panda", "kuka_kr6_r900", "abb_irb120", "stanford_arm")
SEEDS = (1, 2, 3)
#: the clean family's robots (the fault families' and two more) and seeds
CLEAN_ROBOTS = ROBOTS + ("melfa_rv2a", "xarm7")
CLEAN_SEEDS = SEEDS
QUICK_ROBOTS, QUICK_SEEDS = ("ur5", "stanford_arm"), (1,)
METHODS = ("fused", "thesis")
FRAMES = 300
#: every session with and without an operator's rest at both ends of each sweep (s; 50 of the 300 frames each)
DWELLS = (0.0, 0.5)
TYPO_JOINTS = (1, 2, 4)                       #: 0-based
TYPO_SIZES = (0.1, 0.3, 0.8, 3.0)             #: deg, or mm for a prismatic joint
TCP_KNOCK = np.array([3e-3, 0.0, 0.0])        #: m, in the TCP's link frame
TCP_KNOCK_SWEEP = 3                           #: 0-based: from the middle of the sweep of joint 4
LINK_KNOCK = 2e-3                             #: m
OFF_HOME_SWEEP, OFF_HOME_JOINT, OFF_HOME_DEG = 3, 1, (0.2, 0.5, 2.0)
DRIFT_SWEEP, DRIFT_MM = 1, (0.2, 0.5, 1.0)
SCALES = (0.005, 0.01)
#: the scale bar: two static markers 500 mm apart (tests/arm/test_scale_bar.py's ``with_bar``), as declared
BAR_MARKERS, BAR_A, BAR_LENGTH = ("BAR1", "BAR2"), np.array([0.6, -0.4, 0.0]), 0.5
BAR_TOML = '\n[scale_bar]\nmarkers = ["BAR1", "BAR2"]\nlength_mm = 500.0\nstd_mm = 0.01\n'
#: the clean family's setups: simulator options beside frames (end-effector only: the last link's two markers and TCP)
SETUPS = {"plain": {}, "readings": {"readings": True},
          "end-effector only": {"markers_per_link": 0, "last_link_markers": 2}}
#: a case is silent when ok and its TCP error exceeds both of these
SILENT_RATIO, SILENT_FLOOR_MM = 1.5, 0.2
FAMILIES = ("clean", "home typo", "tcp knock", "link knock", "off home", "drift", "scale", "scale bar", "readings")


class NotApplicable(Exception):
    """A fault that does not apply to this robot (the reason is the message)."""


# --- the faults: pure functions (sim, session) -> (sim2, session2), edited copies -------------------------------------

def _resimulated(sim, **changes):
    """The same seed's session simulated again with ``changes`` to its options (knocks and off_home draw nothing)."""
    from calibrate.simulate.arm import simulate_arm

    again = simulate_arm(sim.nominal, np.random.default_rng(sim.seed), robot=sim.robot, seed=sim.seed,
                         options=replace(sim.options, **changes))
    same = (np.allclose(again.base, sim.base) and again.marker_points.keys() == sim.marker_points.keys()
            and all(np.allclose(again.marker_points[k], sim.marker_points[k]) for k in sim.marker_points)
            and np.allclose(again.true_chain.tool, sim.true_chain.tool))
    if not same:
        raise RuntimeError(f"{sim.robot} seed {sim.seed}: simulating again with {changes} changed the truth")
    return again


def home_typo(joint: int, size: float):
    """``session.home[joint]`` and that joint's sweep start off by ``size`` (deg; mm for a prismatic joint)."""
    def scenario(sim, session):
        from calibrate.kinematics.chain import REVOLUTE

        if joint >= session.model.n_joints:
            raise NotApplicable(f"no joint {joint + 1}")
        revolute = session.model.joints[joint].kind == REVOLUTE
        delta = math.radians(size) if revolute else size * 1e-3
        home = session.home.copy()
        home[joint] += delta
        sweeps = tuple(replace(s, start=s.start + delta) if s.joint == joint else s for s in session.sweeps)
        return sim, replace(session, home=home, sweeps=sweeps)
    scenario.typed_joint = joint          # its sweep's end check is the typo's one redundancy: kept in the row
    return scenario


def tcp_knock(sim, session):
    """The TCP marker moved by TCP_KNOCK from the middle of sweep TCP_KNOCK_SWEEP on (tests/arm/test_rounds.py's logic).

    ``true_marker_positions`` applies the arm's deflection itself, so it is given the readings."""
    label = session.tcp_marker
    if label is None or label not in sim.marker_points:
        raise NotApplicable("no TCP marker")
    captures = dict(sim.captures)
    points = {label: sim.marker_points[label] + TCP_KNOCK}
    for i in range(TCP_KNOCK_SWEEP, sim.nominal.n_joints):
        q = sim.sweep_readings(i)
        moved = sim.true_marker_positions(q, points)[label] - sim.true_marker_positions(q)[label]
        name = sim.sweep_file(i)
        m = list(captures[name].labels).index(label)
        positions = captures[name].positions.copy()
        first = len(q) // 2 if i == TCP_KNOCK_SWEEP else 0
        positions[first:, m] += moved[first:]
        captures[name] = replace(captures[name], positions=positions)
    return replace(sim, captures=captures), session


def link_knock(link: int | None, first_sweep: int):
    """Marker ``L<link>_A`` (None: the last link's) knocked LINK_KNOCK from sweep ``first_sweep`` (0-based) on."""
    def scenario(sim, session):
        n = sim.nominal.n_joints
        label = f"L{n if link is None else link}_A"
        if label not in sim.marker_points:
            raise NotApplicable(f"no marker {label}")
        if sim.marker_links[label] <= first_sweep:
            raise NotApplicable(f"{label} does not move from the sweep of joint {first_sweep + 1} on")
        direction = np.random.default_rng(2700 + sim.seed).normal(size=3)
        shift = LINK_KNOCK * direction / np.linalg.norm(direction)
        return _resimulated(sim, knocks=((label, first_sweep, tuple(shift)),)), session
    return scenario


def off_home(degrees: float):
    """Joint OFF_HOME_JOINT sits ``degrees`` off home during sweep OFF_HOME_SWEEP (0-based both)."""
    def scenario(sim, session):
        from calibrate.kinematics.chain import REVOLUTE

        if sim.nominal.joints[OFF_HOME_JOINT].kind != REVOLUTE:
            raise NotApplicable(f"joint {OFF_HOME_JOINT + 1} is prismatic: an angle offset does not apply")
        return _resimulated(sim, off_home=((OFF_HOME_SWEEP, OFF_HOME_JOINT, math.radians(degrees)),)), session
    return scenario


def drift(millimetres: float):
    """Every marker of sweep DRIFT_SWEEP drifts linearly from 0 to ``millimetres`` over it (a seeded direction)."""
    def scenario(sim, session):
        direction = np.random.default_rng(2800 + sim.seed).normal(size=3)
        direction /= np.linalg.norm(direction)
        name = sim.sweep_file(DRIFT_SWEEP)
        capture = sim.captures[name]
        ramp = np.linspace(0.0, millimetres * 1e-3, capture.positions.shape[0])
        positions = capture.positions + ramp[:, None, None] * direction
        return replace(sim, captures=dict(sim.captures, **{name: replace(capture, positions=positions)})), session
    return scenario


def scale(s: float):
    """Every capture's positions times (1 + s), about the capture origin."""
    def scenario(sim, session):
        captures = {name: replace(c, positions=c.positions * (1.0 + s)) for name, c in sim.captures.items()}
        return replace(sim, captures=captures), session
    return scenario


def with_bar(sim, factor: float):
    """The captures as a capture system off by ``factor`` records them, the bar lying still in each.

    BAR1 at BAR_A, BAR2 BAR_LENGTH along x from it, both with the simulation's noise (drawn from a
    generator of their own seeded by the seed and the robot, so the robot's captures are untouched and
    each robot's bar draws its own noise), appended to every capture before the positions are
    multiplied by ``factor`` (``with_bar`` of tests/arm/test_scale_bar.py)."""
    rng = np.random.default_rng([2900 + sim.seed, CLEAN_ROBOTS.index(sim.robot)])
    noise = sim.options.noise
    captures = {}
    for name, capture in sorted(sim.captures.items()):
        frames = capture.n_frames
        bar = np.stack([np.tile(BAR_A, (frames, 1)), np.tile(BAR_A + [BAR_LENGTH, 0.0, 0.0], (frames, 1))], axis=1)
        positions = np.concatenate([capture.positions, bar + rng.normal(0.0, noise, bar.shape)], axis=1)
        captures[name] = replace(capture, labels=capture.labels + BAR_MARKERS, positions=positions * factor)
    return replace(sim, captures=captures)


def scale_bar(s: float):
    """The bar in every capture, then every capture's positions times (1 + s); the session declares the bar."""
    def scenario(sim, session):
        if session.scale_bar is None:
            raise RuntimeError("the scale bar family needs the session with [scale_bar]")
        return with_bar(sim, 1.0 + s), session
    return scenario


def _typo_name(robot_joints, joint: int, size: float) -> str:
    unit = "deg" if robot_joints[joint] == "revolute" else "mm"
    return f"home typo j{joint + 1} +{size:g} {unit}"


def scenarios(family: str, kinds: tuple[str, ...]) -> list[tuple[str, object]]:
    """(name, scenario) of a family; ``kinds`` the robot's joint kinds (for the names of the typos).

    A scenario None is the clean session itself; the clean family's setups and the scale bar
    family's clean session are named in CLEAN_NAMES."""
    if family in ("clean",):
        return [("clean", None)]
    if family == "home typo":
        return [(_typo_name(kinds, k, size), home_typo(k, size)) for k in TYPO_JOINTS if k < len(kinds)
                for size in TYPO_SIZES]
    if family == "readings":       # the clean session with readings is the clean family's (setup "readings")
        return [(_typo_name(kinds, k, size) + " (readings)", home_typo(k, size))
                for k in TYPO_JOINTS if k < len(kinds) for size in TYPO_SIZES]
    if family == "scale bar":
        return [("clean (bar)", scale_bar(0.0))] + [(f"scale +{s * 100:g} % (bar)", scale_bar(s)) for s in SCALES]
    if family == "tcp knock":
        return [(f"TCP 3 mm x from mid sweep {TCP_KNOCK_SWEEP + 1}", tcp_knock)]
    if family == "link knock":
        return [(f"L{len(kinds)}_A 2 mm from sweep 4", link_knock(None, 3)),
                ("L3_A 2 mm from sweep 2", link_knock(3, 1))]
    if family == "off home":
        return [(f"j{OFF_HOME_JOINT + 1} +{d:g} deg in sweep {OFF_HOME_SWEEP + 1}", off_home(d)) for d in OFF_HOME_DEG]
    if family == "drift":
        return [(f"ramp {mm:g} mm in sweep {DRIFT_SWEEP + 1}", drift(mm)) for mm in DRIFT_MM]
    if family == "scale":
        return [(f"scale +{s * 100:g} %", scale(s)) for s in SCALES]
    raise ValueError(f"unknown family {family!r}")


# --- one job: a robot, a seed, a family -------------------------------------------------------------------------------

def _tcp(sim, calibration) -> float:
    q = sim.true_chain.random_configurations(500, np.random.default_rng(9))
    true = (sim.base @ sim.true_chain.tool_pose(sim.deflected(q)))[:, :3, 3]
    return float(np.sqrt(((calibration.tool_positions(q) - true) ** 2).sum(axis=1).mean()))


def _calibrate(sim, session, method: str) -> dict:
    from calibrate.arm.pipeline import ArmOptions, calibrate_arm
    from calibrate.errors import CalibrationError

    options = ArmOptions() if method == "fused" else ArmOptions(method=method)
    start = time.perf_counter()
    try:
        calibration = calibrate_arm(session, options, captures=sim.captures)
    except CalibrationError as exc:
        return {"status": "refused", "tcp_mm": None, "reasons": [f"{type(exc).__name__}: {exc}"],
                "seconds": time.perf_counter() - start}
    except Exception as exc:            # a defect of the library: recorded as such, printed in the summary
        return {"status": "crashed", "tcp_mm": None, "reasons": [f"{type(exc).__name__}: {exc}"],
                "seconds": time.perf_counter() - start}
    seconds = time.perf_counter() - start
    bar = calibration.scale_bar
    # each sweep's end check (sweeps without per-frame readings): joint (1-based), end error, its std (rad or m), frames,
    # the joint's kind
    kinds = [j.kind for j in calibration.session.model.joints]
    ends = [[r.joint, r.end_error, r.end_std, r.end_frames, kinds[r.joint - 1]] for r in calibration.residuals
            if r.end_error is not None]
    return {"status": calibration.verdict.status, "tcp_mm": _tcp(sim, calibration) * 1e3,
            "reasons": list(calibration.verdict.reasons), "warnings": list(calibration.warnings), "seconds": seconds,
            "scale_factor": None if bar is None else [bar.factor, bar.factor_std], "ends": ends}


#: the clean sessions' scenario names: the clean family's setups, and the scale bar family's clean session
CLEAN_NAMES = {"clean": "plain", "clean (readings)": "readings", "clean (end-effector only)": "end-effector only",
               "clean (bar)": "bar"}


def _setup(family: str) -> str:
    """The setup a fault family's sessions share with their clean reference."""
    return {"readings": "readings", "scale bar": "bar"}.get(family, "plain")


def run_job(job) -> list[dict]:
    """Every scenario of one family on one simulated session, both methods (the clean family: each setup).

    ``job`` is (robot, seed, family) or (robot, seed, family, dwell s); the dwell defaults to 0."""
    robot, seed, family, *rest = job
    dwell = float(rest[0]) if rest else 0.0
    if family == "clean":
        return [row for setup, changes in SETUPS.items() for row in _run(robot, seed, family, setup, changes, dwell)]
    return _run(robot, seed, family, _setup(family), SETUPS.get(_setup(family), {}), dwell)


def _run(robot: str, seed: int, family: str, setup: str, changes: dict, dwell: float = 0.0) -> list[dict]:
    from calibrate.io.session import load_arm_session
    from calibrate.kinematics.chain import load_model
    from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, write_arm_session

    nominal = load_model(robot)
    options = ArmSimulationOptions(frames=FRAMES, dwell=dwell, **changes)
    sim = simulate_arm(nominal, np.random.default_rng(seed), robot=robot, seed=seed, options=options)
    kinds = tuple(j.kind for j in nominal.joints)
    named = scenarios(family, kinds)
    if family == "clean":          # one clean session per setup, named by it
        named = [(name if setup == "plain" else f"clean ({setup})", scenario) for name, scenario in named]
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        toml = write_arm_session(sim, folder)
        if setup == "bar":         # the session declares the bar: appended to session.toml, loaded again
            toml.write_text(toml.read_text() + BAR_TOML)
        session = load_arm_session(folder)
        for name, scenario in named:
            base = {"robot": robot, "seed": seed, "family": family, "scenario": name, "setup": setup, "dwell": dwell,
                    "readings": options.readings, "clean": name in CLEAN_NAMES}
            try:
                sim2, session2 = (sim, session) if scenario is None else scenario(sim, session)
            except NotApplicable as exc:
                rows += [dict(base, method=m, status="n/a", tcp_mm=None, reasons=[str(exc)], seconds=0.0)
                         for m in METHODS]
                continue
            for method in METHODS:
                row = dict(base, method=method, **_calibrate(sim2, session2, method))
                typed = getattr(scenario, "typed_joint", None)
                if typed is not None:     # the typed joint's end check, deg or mm (None with per-frame readings)
                    unit = 180.0 / math.pi if kinds[typed] == "revolute" else 1e3
                    found = [e for e in row.get("ends", []) if e[0] == typed + 1]
                    row["typo_end"] = None if not found else {
                        "error": found[0][1] * unit, "std": None if found[0][2] is None else found[0][2] * unit,
                        "frames": found[0][3], "unit": "deg" if kinds[typed] == "revolute" else "mm"}
                rows.append(row)
    return rows


def _worker_init() -> None:
    from calibrate.parallel import set_workers

    set_workers(1)       # the processes already use the cores


# --- tables -----------------------------------------------------------------------------------------------------------

def mark_silent(rows: list[dict]) -> None:
    """Each row's clean error (same robot, seed, method, setup) and whether it is silent, in place."""
    clean = {(r["robot"], r["seed"], r["method"], r["setup"], r.get("dwell", 0.0)): r["tcp_mm"]
             for r in rows if r["clean"]}
    for r in rows:
        c = clean.get((r["robot"], r["seed"], r["method"], r["setup"], r.get("dwell", 0.0)))
        r["clean_tcp_mm"] = c
        r["ratio"] = None if c is None or r["tcp_mm"] is None else r["tcp_mm"] / c
        r["silent"] = bool(r["status"] == "ok" and c is not None and r["tcp_mm"] is not None and not r["clean"]
                           and r["tcp_mm"] > SILENT_RATIO * c and r["tcp_mm"] > SILENT_FLOOR_MM)


def _rms(values):
    values = [v for v in values if v is not None]
    return float(np.sqrt(np.mean(np.square(values)))) if values else None


def _mm(value):
    return "-" if value is None else f"{value:.3f}"


def grouped(rows: list[dict]) -> list[dict]:
    """One line per family, robot, scenario, method and dwell, over the seeds."""
    order = {f: i for i, f in enumerate(FAMILIES)}
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["family"], r["robot"], r["scenario"], r["method"], r.get("dwell", 0.0)), []).append(r)
    keys = sorted(groups, key=lambda k: (order[k[0]], CLEAN_ROBOTS.index(k[1]), k[4], METHODS.index(k[3])))
    out = []
    for family, robot, scenario, method, dwell in keys:
        group = groups[(family, robot, scenario, method, dwell)]
        counts = {s: sum(r["status"] == s for r in group)
                  for s in ("ok", "suspect", "failed", "refused", "crashed", "n/a")}
        ratios = [r["ratio"] for r in group if r["ratio"] is not None]
        out.append({"family": family, "robot": robot, "scenario": scenario, "method": method, "dwell": dwell,
                    "seeds": len(group),
                    "clean_tcp_mm": _rms([r["clean_tcp_mm"] for r in group]),
                    "tcp_mm": _rms([r["tcp_mm"] for r in group]), "worst_ratio": max(ratios) if ratios else None,
                    "counts": counts, "silent": sum(r["silent"] for r in group),
                    "why_na": sorted({r["reasons"][0] for r in group if r["status"] == "n/a"})})
    return out


def print_tables(lines: list[dict]) -> None:
    header = ("robot", "scenario", "method", "dwell s", "clean TCP mm", "faulty TCP mm", "ratio (worst seed)",
              "ok/suspect/failed/refused", "silent")
    for family in FAMILIES:
        mine = [t for t in lines if t["family"] == family]
        if not mine:
            continue
        print(f"\n### {family}\n")
        print("| " + " | ".join(header) + " |")
        print("|" + "---|" * len(header))
        for t in mine:
            c = t["counts"]
            if c["n/a"] == t["seeds"]:
                why = "; ".join(t["why_na"])
                print(f"| {t['robot']} | {t['scenario']} | {t['method']} | {t['dwell']:g} | n/a | n/a | n/a | n/a: {why} | - |")
                continue
            verdicts = f"{c['ok']}/{c['suspect']}/{c['failed']}/{c['refused']}"
            if c["crashed"]:
                verdicts += f" ({c['crashed']} crashed)"
            ratio = "-" if t["worst_ratio"] is None else f"{t['worst_ratio']:.2f}"
            print(f"| {t['robot']} | {t['scenario']} | {t['method']} | {t['dwell']:g} | {_mm(t['clean_tcp_mm'])} | "
                  f"{_mm(t['tcp_mm'])} | "
                  f"{ratio} | {verdicts} | {t['silent']} |")


def print_end_precision(rows: list[dict], dwells) -> None:
    """The end check on the clean sessions without readings (fused): per dwell and joint, its std (deg, or mm for a
    prismatic joint), the frames of its final dwell, and |error| / std (RMS and largest): its precision and its
    margin to the 5-sigma limit."""
    print("\nend check on clean sessions without readings (fused): std, frames averaged, |error| / std")
    for dwell in dwells:
        clean = [r for r in rows if r["clean"] and r["method"] == "fused" and r.get("dwell", 0.0) == dwell
                 and r["setup"] in ("plain", "end-effector only", "bar") and r.get("ends")]
        joints = sorted({e[0] for r in clean for e in r["ends"]})
        for joint in joints:
            found = [(r, e) for r in clean for e in r["ends"] if e[0] == joint and e[2]]
            if not found:
                continue
            z = np.array([abs(e[1]) / e[2] for _, e in found])
            frames = [e[3] for _, e in found]
            single = sum(f == 1 for f in frames)
            texts = []
            for kind, unit, scale in (("revolute", "deg", 180.0 / math.pi), ("prismatic", "mm", 1e3)):
                stds = np.array([e[2] for _, e in found if e[4] == kind]) * scale
                if stds.size:
                    texts.append(f"std {stds.min():.4f}-{stds.max():.4f} {unit} (median {np.median(stds):.4f})")
            std_text = ", ".join(texts)
            print(f"- dwell {dwell:g} s, joint {joint}: {len(found)} sweeps, {std_text}; frames median "
                  f"{np.median(frames):.0f}, single-frame {single}; |error|/std RMS {np.sqrt(np.mean(z ** 2)):.2f}, "
                  f"max {z.max():.2f}")


#: the families whose fault the model can hold (an offset of one sweep, a marker's shift): their result must be
#: corrected, not only named (issue 27: within 1.5x clean)
CORRECTABLE = ("tcp knock", "link knock", "off home")


def print_corrected(faulty: list[dict], robots, dwells) -> None:
    """Per correctable family and robot: the cases within SILENT_RATIO x clean (or under SILENT_FLOOR_MM)."""
    mine = [r for r in faulty if r["family"] in CORRECTABLE and r["method"] == "fused" and r.get("ratio") is not None]
    if not mine:
        return
    print(f"\ncorrected (fused): cases within {SILENT_RATIO:g}x clean or under {SILENT_FLOOR_MM:g} mm / cases; "
          "worst ratio")
    print("| family | dwell s | " + " | ".join(robots) + " | all |")
    print("|" + "---|" * (len(robots) + 3))
    for family in CORRECTABLE:
        for dwell in dwells:
            cells = []
            for robot in (*robots, None):
                sub = [r for r in mine if r["family"] == family and r.get("dwell", 0.0) == dwell
                       and (robot is None or r["robot"] == robot)]
                good = sum(r["ratio"] <= SILENT_RATIO or r["tcp_mm"] <= SILENT_FLOOR_MM for r in sub)
                cells.append(f"{good}/{len(sub)}; {max(r['ratio'] for r in sub):.2f}" if sub else "-")
            if any(c != "-" for c in cells):
                print(f"| {family} | {dwell:g} | " + " | ".join(cells) + " |")


def print_summary(rows: list[dict], robots) -> None:
    faulty = [r for r in rows if not r["clean"] and r["status"] != "n/a"]
    print(f"\n### summary\n\n{len(faulty)} faulty cases (scenario x seed x method), "
          f"{sum(r['silent'] for r in faulty)} silent; "
          f"{sum(r['status'] == 'n/a' for r in rows)} n/a; {sum(r['status'] == 'crashed' for r in rows)} crashed\n")
    dwells = sorted({r.get("dwell", 0.0) for r in rows})
    header = ("family", "method", "dwell s", *robots, "all")
    print("| silent / cases | " + " | ".join(header[1:]) + " |")
    print("|" + "---|" * len(header))
    for family in FAMILIES[1:]:
        for method in METHODS:
            for dwell in dwells:
                mine = [r for r in faulty if r["family"] == family and r["method"] == method
                        and r.get("dwell", 0.0) == dwell]
                if not mine:
                    continue
                cells = []
                for robot in (*robots, None):
                    sub = [r for r in mine if robot is None or r["robot"] == robot]
                    cells.append(f"{sum(r['silent'] for r in sub)}/{len(sub)}" if sub else "-")
                print(f"| {family} | {method} | {dwell:g} | " + " | ".join(cells) + " |")
    print_corrected(faulty, robots, dwells)
    print("\nfalse alarms (clean sessions not ok; refused counted apart):")
    for setup, method, dwell in [(setup, method, dwell) for setup in (*SETUPS, "bar") for method in METHODS
                                 for dwell in dwells]:
        clean = [r for r in rows if r["clean"] and r["setup"] == setup and r["method"] == method
                 and r.get("dwell", 0.0) == dwell]
        if not clean:
            continue
        alarms = [r for r in clean if r["status"] not in ("ok", "refused")]
        refused = [r for r in clean if r["status"] == "refused"]
        sessions = len({(r["robot"], r["seed"]) for r in clean})
        robots_seen = len({r["robot"] for r in clean})
        print(f"- {setup}, {method}, dwell {dwell:g} s: {len(alarms)} of {len(clean)} ({robots_seen} robots, "
              f"{sessions} sessions)"
              + (f", {len(refused)} refused" if refused else "")
              + "".join(f"\n  - {r['robot']} seed {r['seed']}: {r['status']}: {'; '.join(r['reasons'])[:200]}"
                        for r in alarms + refused))
    for method, dwell in [(method, dwell) for method in METHODS for dwell in dwells]:
        clean = [r for r in rows if r["clean"] and r["method"] == method and r.get("dwell", 0.0) == dwell]
        if clean:
            print(f"- every clean session, {method}, dwell {dwell:g} s: "
                  f"{sum(r['status'] not in ('ok', 'refused') for r in clean)} of "
                  f"{len(clean)} not ok, {sum(r['status'] == 'refused' for r in clean)} refused")
    print_end_precision(rows, dwells)
    typos = [r for r in rows if r["silent"] and r.get("typo_end") and r["method"] == "fused"]
    if typos:
        print("\nsilent home typos (fused): the typed joint's end check (error, std, sigmas, frames of its final "
              "dwell; suspect beyond max(0.05 deg or 0.05 mm, 5 sigma))")
        for r in typos:
            e = r["typo_end"]
            sigmas = "-" if not e["std"] else f"{abs(e['error']) / e['std']:.1f}"
            std = "-" if e["std"] is None else f"{e['std']:.3f}"
            print(f"- {r['robot']} seed {r['seed']}, dwell {r.get('dwell', 0.0):g} s: {r['scenario']}: TCP {r['tcp_mm']:.3f} mm "
                  f"(clean {r['clean_tcp_mm']:.3f}); end {e['error']:+.3f} +- {std} {e['unit']} ({sigmas} sigma), "
                  f"{e['frames']} frame(s)")
    barred = [r for r in rows if r["setup"] == "bar" and r.get("scale_factor")]
    if barred:
        plain = {(r["robot"], r["seed"], r["method"], r.get("dwell", 0.0)): r["tcp_mm"] for r in rows
                 if r["clean"] and r["setup"] == "plain"}
        print("\nscale bar: the factor found against the truth 1 / (1 + s), in its sigmas; the clean session with the "
              "bar against the one without (same robot, seed, method):")
        for name in dict.fromkeys(r["scenario"] for r in barred):
            mine = [r for r in barred if r["scenario"] == name]
            s = 0.0 if name == "clean (bar)" else float(name.split("+")[1].split()[0]) / 100
            z = [(r["scale_factor"][0] - 1 / (1 + s)) / r["scale_factor"][1] for r in mine]
            sd = [r["scale_factor"][1] for r in mine]
            print(f"- {name}: (factor - truth) / sigma {min(z):+.2f} to {max(z):+.2f}, sigma {min(sd):.2e} to "
                  f"{max(sd):.2e} ({len(mine)} calibrations)")
        for method in METHODS:
            ratios = [r["tcp_mm"] / plain[(r["robot"], r["seed"], method, r.get("dwell", 0.0))] for r in barred
                      if r["clean"] and r["method"] == method
                      and plain.get((r["robot"], r["seed"], method, r.get("dwell", 0.0))) and r["tcp_mm"] is not None]
            if ratios:
                print(f"- clean (bar) / clean TCP, {method}: {min(ratios):.2f} to {max(ratios):.2f}")
    crashed = [r for r in rows if r["status"] == "crashed"]
    if crashed:
        print("\ncrashed:")
        for r in crashed:
            print(f"- {r['robot']} seed {r['seed']} {r['method']}: {r['scenario']}: {r['reasons'][0][:300]}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="ur5 and stanford_arm, seed 1")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--json", type=Path, default=None, help="also write every row (one per seed) as JSON")
    parser.add_argument("--families", default=None,
                        help="comma-separated families to run (default all), e.g. 'clean,home typo'")
    args = parser.parse_args(argv)
    chosen = set(FAMILIES) if args.families is None else {f.strip() for f in args.families.split(",")}
    if not chosen <= set(FAMILIES):
        parser.error(f"--families: unknown {sorted(chosen - set(FAMILIES))}; expected some of {', '.join(FAMILIES)}")
    robots, seeds = (QUICK_ROBOTS, QUICK_SEEDS) if args.quick else (ROBOTS, SEEDS)
    clean_robots, clean_seeds = (QUICK_ROBOTS, QUICK_SEEDS) if args.quick else (CLEAN_ROBOTS, CLEAN_SEEDS)
    # the long families first, so the two workers finish together
    jobs = [(robot, seed, family, dwell) for family in ("readings", "home typo", "off home", "drift", "link knock",
                                                        "scale", "scale bar", "tcp knock")
            for dwell in DWELLS for robot in robots for seed in seeds if family in chosen]
    jobs += [(robot, seed, "clean", dwell) for dwell in DWELLS for robot in clean_robots for seed in clean_seeds
             if "clean" in chosen]
    start = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(max_workers=args.jobs, initializer=_worker_init) as pool:
        futures = {pool.submit(run_job, job): job for job in jobs}
        for done, future in enumerate(as_completed(futures), 1):
            rows += future.result()
            robot, seed, family, dwell = futures[future]
            print(f"[{done}/{len(jobs)} {time.perf_counter() - start:6.0f} s] {robot} seed {seed}: {family}, dwell {dwell:g} s",
                  file=sys.stderr, flush=True)
    mark_silent(rows)
    rows.sort(key=lambda r: (FAMILIES.index(r["family"]), CLEAN_ROBOTS.index(r["robot"]), r["scenario"], r["dwell"],
                             r["seed"], METHODS.index(r["method"])))
    lines = grouped(rows)
    elapsed = time.perf_counter() - start
    print(f"robots {', '.join(robots)}; seeds {', '.join(map(str, seeds))}; clean sessions: robots "
          f"{', '.join(clean_robots)}, seeds {', '.join(map(str, clean_seeds))}, setups {', '.join(SETUPS)}; "
          f"{FRAMES} frames per sweep, each with a dwell of {' and '.join(f'{d:g}' for d in DWELLS)} s at both ends; "
          f"{args.jobs} workers; {elapsed:.0f} s")
    print_tables(lines)
    print_summary(rows, robots)
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "table": lines, "seconds": elapsed}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Helpers shared by the tests: simulated sessions on disk and the truth to score against."""

from __future__ import annotations

import importlib.util
import math
import re
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import load_model
from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, true_dh_table, write_arm_session

UR5_HOME = np.radians([20.0, -70.0, 80.0, -100.0, -90.0, 30.0])
#: headless Chromium for the report tests (no network, no first-run work)
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run"]


def simulated(tmp_path, robot="melfa_rv2a", seed=0, *, nominal=None, home=None, **options):
    """A simulated session written to ``tmp_path``: (simulation, loaded session)."""
    nominal = nominal or load_model(robot)
    if home is None and robot == "ur5":
        home = UR5_HOME
    sim = simulate_arm(nominal, np.random.default_rng(seed), robot=robot, options=ArmSimulationOptions(**options),
                       home=home, seed=seed)
    write_arm_session(sim, tmp_path)
    return sim, load_arm_session(tmp_path)


def knocked_mid_sweep(sim, label, sweep, shift):
    """The captures with ``label`` moved by ``shift`` (its link's frame) from the middle of ``sweep`` (0-based) on."""
    captures = dict(sim.captures)
    points = dict(sim.marker_points, **{label: sim.marker_points[label] + shift})
    for i in range(sweep, sim.nominal.n_joints):
        q = sim.sweep_readings(i)                  # as the simulator moved the arm (its dwells included)
        moved = sim.true_marker_positions(q, points)[label] - sim.true_marker_positions(q)[label]
        name = sim.sweep_file(i)
        m = list(captures[name].labels).index(label)
        positions = captures[name].positions.copy()
        first = len(q) // 2 if i == sweep else 0
        positions[first:, m] += moved[first:]
        captures[name] = replace(captures[name], positions=positions)
    return replace(sim, captures=captures)


def truth_table(sim):
    """The true robot's DH table in this project's conventions (nominal gauge), and its frames."""
    return true_dh_table(sim)


def wrap(angle):
    return (angle + math.pi) % (2 * math.pi) - math.pi


def row_errors(rows, truth_rows):
    """Per row: (a, alpha, d, theta, beta) calibrated minus true, angles wrapped."""
    return np.array([[r.a - t.a, wrap(r.alpha - t.alpha), r.d - t.d, wrap(r.theta - t.theta), wrap(r.beta - t.beta)]
                     for r, t in zip(rows, truth_rows)])


def tcp_rms(sim, calibration, count=1000, seed=9):
    """RMS over random configurations of the calibrated tool point minus the true one, m."""
    q = sim.true_chain.random_configurations(count, np.random.default_rng(seed))
    true = (sim.base @ sim.true_chain.tool_pose(sim.deflected(q)))[:, :3, 3]  # a compliant arm's deflection included
    return float(np.sqrt(((calibration.tool_positions(q) - true) ** 2).sum(axis=1).mean()))


def hand_simulated(seed=0, **options):
    """A simulated hand session in memory: (simulation, session, calibrate_hand keyword arguments)."""
    from calibrate.hand.model import load_hand
    from calibrate.simulate.hand import HandSimulationOptions, session_of, simulate_hand

    sim = simulate_hand(load_hand(), np.random.default_rng(seed), HandSimulationOptions(**options), seed=seed)
    return sim, session_of(sim), {"capture": sim.capture}


def doc_pages() -> list[Path]:
    """The documentation: README.md and every docs/*.md, in that order."""
    root = Path(__file__).resolve().parents[1]
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def readme_block(first_line: str) -> str:
    """The ```toml block of README.md or docs/*.md whose first line is ``first_line`` (declarations are tested as documented)."""
    for page in doc_pages():
        for block in re.findall(r"```toml\n(.*?)```", page.read_text(encoding="utf-8"), flags=re.S):
            if block.startswith(first_line + "\n"):
                return block
    raise AssertionError(f"neither README.md nor docs/*.md has a ```toml block starting with {first_line!r}")


def load_bench(name: str):
    """The module bench/<name>.py, registered as ``bench_<name>`` (worker processes find its functions by it)."""
    spec = importlib.util.spec_from_file_location(f"bench_{name}", Path(__file__).resolve().parents[1] / "bench" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[f"bench_{name}"] = module
    spec.loader.exec_module(module)
    return module

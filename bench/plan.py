"""calibrate plan (issue 25): the predicted TCP std against what calibrate arm achieves on simulated sessions of the
plan, the naive plan's prediction at the same budget, and the planning time.

For each robot: the plan of a cell (0.5 mm noise, 3 markers per link from 12 candidates on a 150 mm sphere about
each link's origin, 3000 frames, 50 random working poses), its CPU seconds (the target: under 10 s for a 6-axis
robot), then ``--seeds`` sessions simulated from the plan (``simulate_plan``: perturbed truth, the plan's markers,
sweeps and frames) calibrated by ``calibrate_arm``, and the RMS TCP error at the working poses against the
prediction (the Done-when: within 20 % over 10 seeds).

    python bench/plan.py [--seeds 10] [--robots ur5,panda,fanuc_lrmate200id,stanford_arm]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time

import numpy as np

from calibrate.arm.pipeline import ArmOptions, calibrate_arm
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import load_model
from calibrate.plan.cell import read_cell
from calibrate.plan.outputs import plan_document, simulate_plan
from calibrate.plan.pipeline import make_plan
from calibrate.simulate.arm import write_arm_session

CELL = "noise_mm = 0.5\nmarkers_per_link = 3\n[budget]\nframes = 3000\nrate_hz = 100\n[working]\ncount = 50\n"


def run(robot: str, seeds: int) -> dict:
    nominal = load_model(robot)
    with tempfile.TemporaryDirectory() as folder:
        path = f"{folder}/cell.toml"
        with open(path, "w", encoding="utf-8") as handle:
            handle.write(CELL)
        cell = read_cell(path, nominal)
    start = time.process_time()
    result = make_plan(robot, nominal, cell)
    seconds = time.process_time() - start
    document = plan_document(result)
    squares = []
    for seed in range(seeds):
        sim = simulate_plan(document, nominal, robot, seed)
        with tempfile.TemporaryDirectory() as folder:
            write_arm_session(sim, folder)
            calibration = calibrate_arm(load_arm_session(folder), ArmOptions(), captures=sim.captures)
        true_tcp = (sim.base @ sim.true_chain.tool_pose(cell.working))[:, :3, 3]
        squares.append(((calibration.tool_positions(cell.working) - true_tcp) ** 2).sum(axis=1).mean())
    achieved = math.sqrt(np.mean(squares))
    return {"robot": robot, "seconds": seconds, "predicted": result.prediction.tcp_rms_std, "achieved": achieved,
            "naive": result.naive_prediction.tcp_rms_std, "evaluations": result.evaluations}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--robots", default="ur5,panda,fanuc_lrmate200id,stanford_arm")
    args = parser.parse_args(argv)
    print(f"{'robot':<20}{'plan CPU s':>11}{'evals':>7}{'predicted mm':>14}{'achieved mm':>13}{'ratio':>7}"
          f"{'naive mm':>10}{'factor':>8}   ({args.seeds} seeds)")
    for robot in args.robots.split(","):
        row = run(robot, args.seeds)
        print(f"{robot:<20}{row['seconds']:>11.1f}{row['evaluations']:>7}{row['predicted'] * 1e3:>14.4f}"
              f"{row['achieved'] * 1e3:>13.4f}{row['achieved'] / row['predicted']:>7.2f}{row['naive'] * 1e3:>10.4f}"
              f"{row['naive'] / row['predicted']:>8.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

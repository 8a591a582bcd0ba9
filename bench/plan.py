"""calibrate plan (issue 25): the predicted TCP std against what calibrate arm achieves on simulated sessions of the
plan, the naive plan's prediction at the same budget, and the planning time.

For each robot: the plan of a cell (0.5 mm noise, 3 markers per link from 12 candidates on a 150 mm sphere about
each link's origin, 3000 frames, 50 random working poses), its CPU seconds (the target: under 10 s for a 6-axis
robot), then ``--seeds`` sessions simulated from the plan (``simulate_plan``: perturbed truth, the plan's markers,
sweeps and frames) calibrated by ``calibrate_arm``, and the RMS TCP error at the working poses against the
prediction (the Done-when: within 20 % over 10 seeds).

    python bench/plan.py [--seeds 10] [--robots ur5,panda,fanuc_lrmate200id,stanford_arm]

With ``--poses N`` the same cell adds ``[budget] poses = N`` among 200 random candidates: per robot the
predicted TCP std with and without the poses, and predicted and achieved for the plan's poses, for N random
candidates (the first drawn) and, where FIGAROH's environment is there (``--figaroh PYTHON``, default
``/work/venv-figaroh/bin/python``; example-robot-data robots only), for FIGAROH's D-optimal selection on the
same candidates (``bench/figaroh_poses_peer.py``, its SOCP weights, the N heaviest), all with the plan's sweeps
and markers. ``--selection`` measures the pose selection against better optimisers: exhaustive on 3 of 20
candidates, and the best of 20 random restarts of exchange on N of 200.

    python bench/plan.py --poses 20 [--frames 3000] [--seeds 10] [--robots ...] [--figaroh PYTHON]
    python bench/plan.py --selection [--poses 20] [--frames 3000] [--robots ur5]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from calibrate.arm.pipeline import ArmOptions, calibrate_arm
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import EXAMPLE_ROBOTS, REVOLUTE, example_robot_data_dir, load_model
from calibrate.plan.cell import read_cell
from calibrate.plan.outputs import plan_document, simulate_plan
from calibrate.plan.pipeline import make_plan
from calibrate.plan.predict import predict
from calibrate.simulate.arm import write_arm_session

CELL = "noise_mm = 0.5\nmarkers_per_link = 3\n[budget]\nframes = 3000\nrate_hz = 100\n[working]\ncount = 50\n"
POSES = "[poses]\ncandidates = 200\n"
FIGAROH_PYTHON = Path("/work/venv-figaroh/bin/python")
POSES_PEER = Path(__file__).with_name("figaroh_poses_peer.py")


def _cell(nominal, text: str):
    with tempfile.TemporaryDirectory() as folder:
        path = f"{folder}/cell.toml"
        with open(path, "w", encoding="utf-8") as handle:
            handle.write(text)
        return read_cell(path, nominal)


def achieved(document: dict, nominal, robot: str, working, seeds: int) -> float:
    """RMS TCP error at ``working`` of calibrate arm over ``seeds`` simulated sessions of the plan ``document``, m."""
    squares = []
    for seed in range(seeds):
        sim = simulate_plan(document, nominal, robot, seed)
        with tempfile.TemporaryDirectory() as folder:
            write_arm_session(sim, folder)
            calibration = calibrate_arm(load_arm_session(folder), ArmOptions(), captures=sim.captures)
        true_tcp = (sim.base @ sim.true_chain.tool_pose(working))[:, :3, 3]
        squares.append(((calibration.tool_positions(working) - true_tcp) ** 2).sum(axis=1).mean())
    return math.sqrt(np.mean(squares))


def run(robot: str, seeds: int) -> dict:
    nominal = load_model(robot)
    cell = _cell(nominal, CELL)
    start = time.process_time()
    result = make_plan(robot, nominal, cell)
    seconds = time.process_time() - start
    document = plan_document(result)
    return {"robot": robot, "seconds": seconds, "predicted": result.prediction.tcp_rms_std,
            "achieved": achieved(document, nominal, robot, cell.working, seeds),
            "naive": result.naive_prediction.tcp_rms_std, "evaluations": result.evaluations}


def _with_poses(document: dict, nominal, q) -> dict:
    readings = [[math.degrees(v) if j.kind == REVOLUTE else float(v) for v, j in zip(pose, nominal.joints)] for pose in q]
    return {**document, "poses": {**document["poses"], "count": len(q), "readings": readings}}


def figaroh_selection(python: Path, robot: str, nominal, candidates, count: int) -> dict:
    """FIGAROH's D-optimal selection of ``count`` of ``candidates`` (K, n) in its environment: indices, or an error."""
    urdf, _, tip = EXAMPLE_ROBOTS[robot]
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        (work / "job.json").write_text(json.dumps({"urdf": str(example_robot_data_dir() / urdf), "tool_frame": tip,
                                                   "joints": list(nominal.joint_names), "count": count}))
        np.savetxt(work / "candidates.csv", candidates, delimiter=",")
        done = subprocess.run([str(python), str(POSES_PEER), str(work)], capture_output=True, text=True, timeout=1800)
        if done.returncode != 0:
            return {"error": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else f"exit {done.returncode}"}
        return json.loads((work / "result.json").read_text())


def _pose_cell(nominal, poses: int, frames: int):
    return _cell(nominal, CELL.replace("frames = 3000", f"frames = {frames}").replace("rate_hz = 100", f"rate_hz = 100\n"
                                                                                     f"poses = {poses}") + POSES)


def run_poses(robot: str, seeds: int, poses: int, python: Path | None, frames: int = 3000) -> dict:
    """The plan with ``poses`` static poses, against random ones and FIGAROH's D-optimal ones with its sweeps."""
    nominal = load_model(robot)
    cell = _pose_cell(nominal, poses, frames)
    start = time.process_time()
    result = make_plan(robot, nominal, cell)
    seconds = time.process_time() - start
    document = plan_document(result)
    row = {"robot": robot, "seconds": seconds, "without": result.without_poses.tcp_rms_std,
           "plan": (result.prediction.tcp_rms_std, achieved(document, nominal, robot, cell.working, seeds))}
    random = cell.pose_candidates[:poses]
    predicted = predict(result.geo, replace(result.plan, poses=tuple(map(tuple, random))), cell.noise, cell.working,
                        cell.readings).tcp_rms_std
    row["random"] = (predicted, achieved(_with_poses(document, nominal, random), nominal, robot, cell.working, seeds))
    if python is not None and robot in EXAMPLE_ROBOTS:
        peer = figaroh_selection(python, robot, nominal, cell.pose_candidates, poses)
        if "error" in peer:
            row["figaroh_error"] = peer["error"]
        else:
            chosen = cell.pose_candidates[peer["chosen"]]
            predicted = predict(result.geo, replace(result.plan, poses=tuple(map(tuple, chosen))), cell.noise,
                                cell.working, cell.readings).tcp_rms_std
            row["figaroh"] = (predicted, achieved(_with_poses(document, nominal, chosen), nominal, robot, cell.working,
                                                  seeds))
            row["figaroh_seconds"] = peer["seconds"]
    return row


def selection(robot: str, poses: int, frames: int = 3000) -> list[str]:
    """The pose selection against exhaustive search (3 of 20 candidates) and 20 random restarts (``poses`` of 200)."""
    from calibrate.plan.pipeline import visible_candidates
    from calibrate.plan.poses import (candidate_informations, criterion_for, exhaustive_poses, restarted_poses,
                                      select_poses)
    from calibrate.plan.predict import sweep_information, sweeps_information, tool_weight

    nominal = load_model(robot)
    cell = _pose_cell(nominal, poses, frames)
    result = make_plan(robot, nominal, cell)
    geo, plan = result.geo, result.plan
    labels, links, local = plan.labelled(geo)
    infos = [sweep_information(geo, j, plan.ends[j], links, local, cell.readings, plan.start(geo, j)) if plan.frames[j]
             else 0.0 for j in range(geo.n)]
    criterion = criterion_for(geo, sweeps_information(infos, plan.frames), labels, cell.noise, tool_weight(geo, cell.working))
    candidates = visible_candidates(geo, cell.pose_candidates)
    pose_infos = candidate_informations(geo, candidates, links, local)
    lines = []
    for name, count, pool in (("3 of 20", 3, 20), (f"{poses} of {len(candidates)}", poses, len(candidates))):
        start = time.process_time()
        _, greedy, evaluations = select_poses(criterion, pose_infos[:pool], count)
        spent = time.process_time() - start
        start = time.process_time()
        if pool <= 20:
            _, better, other = exhaustive_poses(criterion, pose_infos[:pool], count)
            how = "exhaustive"
        else:
            _, better, other = restarted_poses(criterion, pose_infos[:pool], count, 20, np.random.default_rng(0))
            how = "20 restarts"
        lines.append(f"{robot:<20}{name:>12}{greedy * 1e3:>12.5f}{evaluations:>8}{spent:>8.2f}  {how:<12}{better * 1e3:>11.5f}"
                     f"{other:>9}{time.process_time() - start:>8.2f}{greedy / better:>9.4f}")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--robots", default="ur5,panda,fanuc_lrmate200id,stanford_arm")
    parser.add_argument("--poses", type=int, default=0, help="static poses in the budget (0: sweeps only)")
    parser.add_argument("--selection", action="store_true", help="the pose selection against better optimisers")
    parser.add_argument("--frames", type=int, default=3000, help="with --poses: the cell's frames of sweeping")
    parser.add_argument("--figaroh", type=Path, default=FIGAROH_PYTHON, help="Python of FIGAROH's environment")
    args = parser.parse_args(argv)
    if args.selection:
        print(f"{'robot':<20}{'poses':>12}{'greedy mm':>12}{'evals':>8}{'CPU s':>8}  {'against':<12}{'better mm':>11}"
              f"{'evals':>9}{'CPU s':>8}{'ratio':>9}")
        for robot in args.robots.split(","):
            for line in selection(robot, args.poses or 20, args.frames):
                print(line, flush=True)
        return 0
    if args.poses:
        python = args.figaroh if args.figaroh.is_file() else None
        print(f"{'robot':<20}{'plan CPU s':>11}{'sweeps only':>12}  {'plan pred/ach mm':>18}  {'random pred/ach mm':>19}"
              f"  {'FIGAROH D-opt pred/ach mm':>26}   ({args.frames} frames, {args.poses} poses of 200, {args.seeds} seeds)")
        for robot in args.robots.split(","):
            row = run_poses(robot, args.seeds, args.poses, python, args.frames)
            cells = [f"{row[k][0] * 1e3:.4f}/{row[k][1] * 1e3:.4f}" if k in row else row.get(f"{k}_error", "-")
                     for k in ("plan", "random", "figaroh")]
            print(f"{robot:<20}{row['seconds']:>11.1f}{row['without'] * 1e3:>12.4f}  {cells[0]:>18}  {cells[1]:>19}"
                  f"  {cells[2]:>26}", flush=True)
        return 0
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

"""One simulated session as C3D files, as ROS 1 bags and as ROS 2 bags: the same calibration, the latency found.

Per seed, ``simulate_arm`` makes a UR5 session (sweeps of 500 frames at 120 Hz with 0.5 s rests at both
ends, 0.5 mm marker noise, 8 held-out poses). ``write_arm_session`` writes it as C3D files (the
readings as channels at the frames); ``calibrate.simulate.bag.write_bag_session`` as ROS 1 and ROS 2
bags (joint states at 100 Hz, one PointStamped topic per marker at 120 Hz stamped 15 ms late, the
held-out poses as one bag of 1 s rests, the session declaring ``latency_ms = "estimate"``). Each is
calibrated from its session file alone. Columns: the latency estimated per sweep (the worst of the six
against the true 15 ms), the RMS TCP error against the true robot over 1000 random configurations
per format and the bags' ratio to the C3D one, the held-out TCP RMS each calibration reports (the
C3D poses are single frames, the bags' the medians of their still windows), the verdicts, and the
seconds to load and calibrate each.

    python bench/bags.py                # seeds 1-5
    python bench/bags.py --quick        # seed 1, shorter sweeps (for the tests)
    python bench/bags.py --json out.json
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from calibrate.arm.pipeline import calibrate_arm
from calibrate.io.reader import read_capture
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import load_model
from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, write_arm_session
from calibrate.simulate.bag import write_bag_session

LATENCY = 0.015
FORMATS = ("c3d", "ros1", "ros2")


def _tcp_rms(sim, calibration, count=1000, seed=9) -> float:
    q = sim.true_chain.random_configurations(count, np.random.default_rng(seed))
    true = (sim.base @ sim.true_chain.tool_pose(q))[:, :3, 3]
    return float(np.sqrt(((calibration.tool_positions(q) - true) ** 2).sum(axis=1).mean()))


def _latencies(session) -> list[float]:
    out = []
    for sweep in session.sweeps:
        note = next(w for w in read_capture(sweep.source).warnings if "estimated" in w)
        out.append(float(note.split("markers ")[1].split(" ms")[0]) * 1e-3)
    return out


def run(seed: int, frames: int) -> dict:
    options = ArmSimulationOptions(frames=frames, rate=120.0, dwell=0.5, readings=True, validation_poses=8)
    sim = simulate_arm(load_model("ur5"), np.random.default_rng(seed), robot="ur5", options=options, seed=seed)
    row = {"seed": seed}
    with tempfile.TemporaryDirectory() as folder:
        write_arm_session(sim, Path(folder) / "c3d")
        for ros in (1, 2):
            write_bag_session(sim, Path(folder) / f"ros{ros}", np.random.default_rng([seed, 7]), ros=ros, latency=LATENCY)
        for name in FORMATS:
            started = time.perf_counter()
            session = load_arm_session(Path(folder) / name)
            calibration = calibrate_arm(session)
            seconds = time.perf_counter() - started
            row[name] = {"tcp_rms_m": _tcp_rms(sim, calibration), "held_out_rms_m": calibration.validation["calibrated"]["rms_m"],
                         "verdict": calibration.verdict.status, "seconds": seconds}
            if name != "c3d":
                latencies = _latencies(session)
                row[name]["latency_s"] = latencies
                row[name]["worst_latency_error_s"] = max(abs(v - LATENCY) for v in latencies)
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    seeds, frames = (range(1, 2), 240) if args.quick else (range(1, args.seeds + 1), 500)
    rows = [run(seed, frames) for seed in seeds]
    print(f"UR5, {frames} frames per sweep at 120 Hz, joint states at 100 Hz, markers {LATENCY * 1e3:g} ms late")
    header = ["seed", "latency ms", "worst err ms", "TCP c3d mm", "ros1 mm", "ros2 mm", "ros1/c3d", "ros2/c3d",
              "held-out c3d mm", "bags mm", "verdicts", "s c3d/ros1/ros2"]
    table = []
    for row in rows:
        latencies = row["ros1"]["latency_s"] + row["ros2"]["latency_s"]
        tcp = [row[name]["tcp_rms_m"] * 1e3 for name in FORMATS]
        table.append([str(row["seed"]), f"{min(latencies) * 1e3:.2f}..{max(latencies) * 1e3:.2f}",
                      f"{max(row[n]['worst_latency_error_s'] for n in ('ros1', 'ros2')) * 1e3:.2f}",
                      *(f"{v:.4f}" for v in tcp), f"{tcp[1] / tcp[0]:.3f}", f"{tcp[2] / tcp[0]:.3f}",
                      f"{row['c3d']['held_out_rms_m'] * 1e3:.3f}", f"{row['ros1']['held_out_rms_m'] * 1e3:.3f}",
                      "/".join(row[n]["verdict"] for n in FORMATS),
                      "/".join(format(row[n]["seconds"], ".1f") for n in FORMATS)])
    widths = [max(len(r[k]) for r in table + [header]) for k in range(len(header))]
    for line in [header] + table:
        print("  ".join(cell.rjust(width) for cell, width in zip(line, widths)))
    worst = max(max(row[n]["worst_latency_error_s"] for n in ("ros1", "ros2")) for row in rows)
    ratio = max(row[n]["tcp_rms_m"] / row["c3d"]["tcp_rms_m"] for row in rows for n in ("ros1", "ros2"))
    print(f"worst latency error {worst * 1e3:.2f} ms; worst TCP ratio bag/c3d {ratio:.3f}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

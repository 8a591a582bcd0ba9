"""Accuracy of the calibration methods on simulated sessions with known truth.

Prints, per scenario and method, the RMS error over seeded sessions of the identified `a` and
`d` (all rows but the gauge row), of `alpha`, and of the tool point over 1000 random
configurations within the joint limits. Methods: the seed's procedure (`thesis`), the fused
per-sweep fit (`fused`, closed form) and the fused fit with the session-wide refinement
(`fused+refine`, the default).

    python bench/accuracy.py            # full run
    python bench/accuracy.py --quick    # 2 seeds per scenario (under a minute)
    python bench/accuracy.py --json out.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from calibrate.arm import ArmOptions, calibrate_arm
from calibrate.models import load_model
from calibrate.session import load_arm_session
from calibrate.simulate import ArmSimulationOptions, simulate_arm, true_dh_table, write_arm_session

SCENARIOS = {
    "seed setup: melfa_rv2a, 1 mm, 2 markers/link (1 on the last), 500 frames": dict(
        robot="melfa_rv2a", home=None, seeds=20,
        options=dict(noise=1e-3, last_link_markers=1, frames=500)),
    "ur5, 0.3 mm, 2 markers/link + TCP, 500 frames": dict(
        robot="ur5", home=[20.0, -70.0, 80.0, -100.0, -90.0, 30.0], seeds=10,
        options=dict(noise=0.3e-3, frames=500)),
}
METHODS = {"thesis": ArmOptions(method="thesis"), "fused": ArmOptions(refine=False), "fused+refine": ArmOptions()}


def _wrap(angle):
    return (angle + math.pi) % (2 * math.pi) - math.pi


def run_scenario(spec: dict, seeds: int) -> dict:
    nominal = load_model(spec["robot"])
    home = None if spec["home"] is None else np.radians(spec["home"])
    errors = {name: {"ad": [], "alpha": [], "tcp": [], "seconds": []} for name in METHODS}
    for seed in range(seeds):
        sim = simulate_arm(nominal, np.random.default_rng(seed), robot=spec["robot"], home=home,
                           options=ArmSimulationOptions(**spec["options"]))
        with tempfile.TemporaryDirectory() as folder:
            write_arm_session(sim, folder)
            session = load_arm_session(folder)
            truth = true_dh_table(sim)
            q = sim.true_chain.random_configurations(1000, np.random.default_rng(10_000 + seed))
            true_tcp = (sim.base @ sim.true_chain.tool_pose(q))[:, :3, 3]
            for name, options in METHODS.items():
                start = time.perf_counter()
                calibration = calibrate_arm(session, options, captures=sim.captures)
                errors[name]["seconds"].append(time.perf_counter() - start)
                rows = list(zip(calibration.rows, truth.rows))[:-1]
                errors[name]["ad"] += [r.a - t.a for r, t in rows] + [r.d - t.d for r, t in rows]
                errors[name]["alpha"] += [_wrap(r.alpha - t.alpha) for r, t in rows]
                errors[name]["tcp"].append(float(np.sqrt(((calibration.tool_positions(q) - true_tcp) ** 2).sum(axis=1).mean())))
    return {name: {"rms_a_d_mm": float(np.sqrt(np.mean(np.square(e["ad"])))) * 1e3,
                   "rms_alpha_deg": math.degrees(float(np.sqrt(np.mean(np.square(e["alpha"]))))),
                   "rms_tcp_mm": float(np.sqrt(np.mean(np.square(e["tcp"])))) * 1e3,
                   "mean_seconds": float(np.mean(e["seconds"])), "seeds": seeds}
            for name, e in errors.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="2 seeds per scenario")
    parser.add_argument("--json", type=Path, help="also write the table as JSON")
    args = parser.parse_args(argv)
    results = {}
    for title, spec in SCENARIOS.items():
        results[title] = run_scenario(spec, 2 if args.quick else spec["seeds"])
    header = f"{'method':<14}{'a,d RMS mm':>12}{'alpha RMS deg':>15}{'TCP RMS mm':>12}{'s/robot':>9}"
    for title, table in results.items():
        print(f"\n{title} ({next(iter(table.values()))['seeds']} seeds)")
        print(header)
        for name, row in table.items():
            print(f"{name:<14}{row['rms_a_d_mm']:>12.4f}{row['rms_alpha_deg']:>15.4f}{row['rms_tcp_mm']:>12.4f}"
                  f"{row['mean_seconds']:>9.2f}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

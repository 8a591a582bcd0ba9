"""Joint compliance under gravity: false alarms on rigid arms, recovery on deflecting ones (issue 29).

Simulated sweep sessions (``calibrate.simulate.simulate_arm``, the simulator's placement errors) of
example-robot-data arms whose URDFs carry inertials, calibrated by ``calibrate_arm`` with the
default (compliance tested) and ``--geometric-only``. Rows:

- ``rigid``: a rigid arm; a false alarm is a kept compliance or backlash, and the verdict's share of
  ``suspect``/``failed`` is counted too (the fault bench's clean sessions must stay ``ok``);
- ``compliant``: the shoulder and elbow deflect (c given per robot, a few mm at the tool); per
  kept joint the error of c in its own sigmas, and the TCP RMS over 500 random configurations
  against the deflected truth, with and without compliance.

    python bench/compliance.py                 # 30 seeds per rigid robot and noise, 10 per compliant case
    python bench/compliance.py --quick         # 3 and 2
    python bench/compliance.py --json out.json
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROBOTS = {"ur5": (0.0, 2e-5, 1.5e-5, 0.0, 0.0, 0.0), "ur10": (0.0, 1.5e-5, 1e-5, 0.0, 0.0, 0.0),
          "panda": (0.0, 4e-5, 0.0, 3e-5, 0.0, 0.0, 0.0)}
UR5_HOME = np.radians([20.0, -70.0, 80.0, -100.0, -90.0, 30.0])
NOISES = (0.05e-3, 0.5e-3)


def _tcp(sim, calibration) -> float:
    q = sim.true_chain.random_configurations(500, np.random.default_rng(9))
    true = (sim.base @ sim.true_chain.tool_pose(sim.deflected(q)))[:, :3, 3]
    return float(np.sqrt(((calibration.tool_positions(q) - true) ** 2).sum(axis=1).mean()))


def one(case) -> dict:
    """One simulated session calibrated both ways."""
    from calibrate.arm.pipeline import ArmOptions, calibrate_arm
    from calibrate.io.session import load_arm_session
    from calibrate.kinematics.chain import load_model
    from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, write_arm_session

    robot, kind, noise, seed = case
    compliance = ROBOTS[robot] if kind == "compliant" else ()
    nominal = load_model(robot)
    sim = simulate_arm(nominal, np.random.default_rng(seed), robot=robot, seed=seed,
                       home=UR5_HOME if robot == "ur5" else None,
                       options=ArmSimulationOptions(noise=noise, compliance=compliance))
    with tempfile.TemporaryDirectory() as folder:
        write_arm_session(sim, folder)
        session = load_arm_session(folder)
        start = time.perf_counter()
        default = calibrate_arm(session, captures=sim.captures)
        middle = time.perf_counter()
        rigid = calibrate_arm(session, ArmOptions(compliance=False), captures=sim.captures)
        end = time.perf_counter()
    found = default.compliance
    sigmas = {}
    if found is not None and compliance:
        sigmas = {j + 1: float((found.values[j] - compliance[j]) / found.std[j]) for j in found.kept}
    return {"robot": robot, "kind": kind, "noise_mm": noise * 1e3, "seed": seed,
            "kept": [] if found is None else [j + 1 for j in found.kept],
            "kept_backlash": [] if found is None else [j + 1 for j in found.kept_backlash],
            "truth": [j + 1 for j, c in enumerate(compliance) if c > 0],
            "verdict": default.verdict.status, "verdict_rigid": rigid.verdict.status, "sigmas": sigmas,
            "tcp_mm": _tcp(sim, default) * 1e3, "tcp_rigid_mm": _tcp(sim, rigid) * 1e3,
            "seconds": middle - start, "seconds_rigid": end - middle}


def summary(rows) -> list[dict]:
    out = []
    keys = sorted({(r["robot"], r["kind"], r["noise_mm"]) for r in rows}, key=lambda k: (k[1], k[0], k[2]))
    for robot, kind, noise in keys:
        group = [r for r in rows if (r["robot"], r["kind"], r["noise_mm"]) == (robot, kind, noise)]
        sigmas = [abs(s) for r in group for s in r["sigmas"].values()]
        out.append({"robot": robot, "kind": kind, "noise_mm": noise, "sessions": len(group),
                    "kept_any": sum(bool(r["kept"]) for r in group),
                    "backlash_any": sum(bool(r["kept_backlash"]) for r in group),
                    "kept_true": sum(r["kept"] == r["truth"] for r in group),
                    "not_ok": sum(r["verdict"] != "ok" for r in group),
                    "not_ok_rigid": sum(r["verdict_rigid"] != "ok" for r in group),
                    "max_sigma": max(sigmas) if sigmas else None,
                    "tcp_mm": float(np.sqrt(np.mean([r["tcp_mm"] ** 2 for r in group]))),
                    "tcp_rigid_mm": float(np.sqrt(np.mean([r["tcp_rigid_mm"] ** 2 for r in group]))),
                    "seconds": float(np.mean([r["seconds"] for r in group])),
                    "seconds_rigid": float(np.mean([r["seconds_rigid"] for r in group]))})
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="3 rigid and 2 compliant seeds per case")
    parser.add_argument("--seeds", type=int, default=30, help="rigid sessions per robot and noise (default 30)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    rigid_seeds = 3 if args.quick else args.seeds
    compliant_seeds = 2 if args.quick else 10
    cases = [(robot, "rigid", noise, seed) for robot in ROBOTS for noise in NOISES for seed in range(rigid_seeds)]
    cases += [(robot, "compliant", noise, seed) for robot in ROBOTS for noise in NOISES
              for seed in range(100, 100 + compliant_seeds)]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(one, cases))
    table = summary(rows)
    header = ("robot", "kind", "noise mm", "sessions", "kept any", "kept = truth", "backlash any", "not ok", "not ok rigid",
              "max |err|/sigma", "TCP mm", "TCP mm rigid", "s", "s rigid")
    print(" | ".join(header))
    for t in table:
        print(" | ".join([t["robot"], t["kind"], f"{t['noise_mm']:g}", str(t["sessions"]), str(t["kept_any"]),
                          str(t["kept_true"]), str(t["backlash_any"]), str(t["not_ok"]), str(t["not_ok_rigid"]),
                          "-" if t["max_sigma"] is None else f"{t['max_sigma']:.1f}", f"{t['tcp_mm']:.3f}",
                          f"{t['tcp_rigid_mm']:.3f}", f"{t['seconds']:.2f}", f"{t['seconds_rigid']:.2f}"]))
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "summary": table}, indent=1))
    rigid = [r for r in rows if r["kind"] == "rigid"]
    print(f"\nfalse alarms: {sum(bool(r['kept'] or r['kept_backlash']) for r in rigid)} of {len(rigid)} rigid sessions "
          "kept a compliance or a backlash")
    return 0


if __name__ == "__main__":
    sys.exit(main())

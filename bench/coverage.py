"""Coverage of the reported standard deviations: do 95 % intervals hold the truth 95 % of the time?

Seeded simulated sessions of the Melfa RV-2A (one marker per link, 0.5 mm noise), calibrated with
the default method; per kind of quantity (each DH parameter, the base translation and rotation,
the tool point, the predicted TCP at 5 random configurations) the share of errors inside
1.96 standard deviations, and the mean correlation factor of the refinement. White noise, then
AR(1) noise with rho = 0.8 (the effective-sample correction must widen the intervals), the closed
form without the refinement (``--no-refine``: its DH stds only, propagated from the axis fits), and
an end-effector-only session (the tool point and one marker on the last link, as a tracker sees an
arm: every sweep's axis from one or two markers).

    python bench/coverage.py             # 200 sessions per scenario, 50 correlated
    python bench/coverage.py --quick     # 30 per scenario, 12 correlated
    python bench/coverage.py --scenario "end-effector only"
    python bench/coverage.py --json out.json

The truth comes from the simulator (calibrate.simulate.arm.true_dh_table), not from the
calibration's code; tests/arm/test_uncertainty.py runs the quick counts with binomial bounds.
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

from calibrate.arm.pipeline import ArmOptions, calibrate_arm
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import load_model
from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, true_dh_table, write_arm_session

KINDS = ("a", "alpha", "d", "theta", "beta", "base translation", "base rotation", "tool", "predicted TCP")


def _rotation_vector(rotation):
    angle = math.acos(max(-1.0, min(1.0, (np.trace(rotation) - 1.0) / 2.0)))
    if angle < 1e-15:
        return np.zeros(3)
    axis = np.array([rotation[2, 1] - rotation[1, 2], rotation[0, 2] - rotation[2, 0], rotation[1, 0] - rotation[0, 1]])
    return axis / np.linalg.norm(axis) * angle


def _wrap(angle):
    return (angle + math.pi) % (2 * math.pi) - math.pi


def coverage(folder, sessions: int, *, robot: str = "melfa_rv2a", arm_options: ArmOptions = ArmOptions(),
             **options) -> tuple[dict, float]:
    """Per kind, (share of errors within 1.96 sigma, count); and the mean correlation factor (NaN without the
    refinement). Quantities a calibration gives no standard deviation for (the closed form's base, tool and
    TCP) are left out of their kind."""
    hits = {kind: [] for kind in KINDS}
    factors = []
    nominal = load_model(robot)
    simulated = {"markers_per_link": 1, **options}
    for seed in range(sessions):
        sim = simulate_arm(nominal, np.random.default_rng(seed), robot=robot, seed=seed,
                           options=ArmSimulationOptions(**simulated))
        write_arm_session(sim, Path(folder) / str(seed))
        calibration = calibrate_arm(load_arm_session(Path(folder) / str(seed)), arm_options, captures=sim.captures)
        factors.append(calibration.refinement.correlation_factor if calibration.refinement is not None else math.nan)
        truth = true_dh_table(sim)
        for row, true, spread in zip(calibration.rows, truth.rows, calibration.std):
            if row.convention != true.convention:  # a row on the other side of a threshold: not comparable
                continue
            for key in ("a", "alpha", "d", "theta", "beta"):
                if spread[key] is not None:
                    error = getattr(row, key) - getattr(true, key)
                    error = _wrap(error) if key in ("alpha", "theta", "beta") else error
                    hits[key].append(abs(error) < 1.96 * spread[key])
        if calibration.base_std is None or calibration.tool_std is None:     # the closed form: DH stds only
            continue
        hits["base translation"] += list(np.abs(calibration.base[:3, 3] - truth.base[:3, 3])
                                         < 1.96 * calibration.base_std["translation_m"])
        rotation_error = _rotation_vector(calibration.base[:3, :3] @ truth.base[:3, :3].T)
        hits["base rotation"] += list(np.abs(rotation_error) < 1.96 * calibration.base_std["rotation_rad"])
        true_tool = np.linalg.solve(truth.frames[-1], (sim.base @ sim.true_chain.tool_pose(sim.home)[0])[:, 3])[:3]
        hits["tool"] += list(np.abs(calibration.tool_point - true_tool) < 1.96 * calibration.tool_std)
        q = sim.true_chain.random_configurations(5, np.random.default_rng(1000 + seed))
        covariance = calibration.tool_covariance(q)
        error = calibration.tool_positions(q) - (sim.base @ sim.true_chain.tool_pose(q))[:, :3, 3]
        hits["predicted TCP"] += list((np.abs(error) < 1.96 * np.sqrt(np.einsum("mii->mi", covariance))).ravel())
    return ({kind: (float(np.mean(v)) if v else math.nan, len(v)) for kind, v in hits.items()},
            float(np.mean(factors)))


#: name -> (simulation options, calibration options); every one a sigma path of its own (issue 26)
SCENARIOS = {"white noise": ({"noise": 0.5e-3, "frames": 150}, ArmOptions()),
             "AR(1) noise, rho 0.8": ({"noise": 0.5e-3, "frames": 300, "noise_correlation": 0.8}, ArmOptions()),
             "no refinement (--no-refine)": ({"noise": 0.5e-3, "frames": 150}, ArmOptions(refine=False)),
             "end-effector only": ({"noise": 0.5e-3, "frames": 150, "markers_per_link": 0, "last_link_markers": 1},
                                   ArmOptions())}
COUNTS = {"white noise": (200, 30), "AR(1) noise, rho 0.8": (50, 12), "no refinement (--no-refine)": (200, 30), "end-effector only": (200, 30)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="30 sessions per scenario, 12 correlated")
    parser.add_argument("--scenario", action="append", choices=list(SCENARIOS), help="run only these (repeatable)")
    parser.add_argument("--json", type=Path, help="write the table as JSON")
    args = parser.parse_args(argv)
    counts = {name: full_quick[1 if args.quick else 0] for name, full_quick in COUNTS.items()}
    results = {}
    with tempfile.TemporaryDirectory() as folder:
        for k, (name, (options, arm_options)) in enumerate(SCENARIOS.items()):
            if args.scenario and name not in args.scenario:
                continue
            started = time.perf_counter()
            shares, factor = coverage(Path(folder) / str(k), counts[name], arm_options=arm_options, **options)
            results[name] = {"sessions": counts[name], "correlation_factor": factor,
                             "seconds": time.perf_counter() - started,
                             "coverage": {kind: {"share": s, "count": c} for kind, (s, c) in shares.items()}}
    print(f"{'quantity':<18}" + "".join(f"{name:>26}" for name in results))
    for kind in KINDS:
        print(f"{kind:<18}" + "".join(f"{r['coverage'][kind]['share']:>19.3f} of {r['coverage'][kind]['count']:<4}"
                                      for r in results.values()))
    print(f"{'sessions':<18}" + "".join(f"{r['sessions']:>26}" for r in results.values()))
    print(f"{'correlation factor':<18}" + "".join(f"{r['correlation_factor']:>26.2f}" for r in results.values()))
    print(f"{'seconds':<18}" + "".join(f"{r['seconds']:>26.1f}" for r in results.values()))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())

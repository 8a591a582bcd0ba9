"""Accuracy of the calibration methods against the physical limit, on simulated sessions.

Per scenario and method: RMS over seeded sessions of the error of each joint axis line (direction
in deg, position perpendicular to the axis in mm at the markers), of the identified a, alpha, d
and offsets theta, and of the tool point over 300 random configurations within the limits; and
two Cramér-Rao bounds for the same quantities: the per-sweep measurement model's
(calibrate.simulate.bounds.session_bound: each sweep alone, markers rigid on the moving link, one
angle per frame), the yardstick of the per-sweep methods, and the session model's
(session_model_bound: the refinement's own model, shared home and markers fixed on their links),
the yardstick of the default. Each method's error is given as a ratio to its yardstick. Methods:
the seed's procedure (`thesis`, Kasa), the same with each other circle fit, the fused per-sweep
fit (`fused`) and the default `fused+refine`.

Scenarios vary one factor at a time around a UR5 base case, then other robots, then the faults of
real captures added to the same sessions afterwards (calibrate.simulate.arm.with_faults): 5 %
of samples missing plus one 20-60 frame burst per marker per sweep, 0.5 % spikes of 20-80 mm,
one label swap of 60 frames per sweep.

    python bench/accuracy.py              # all scenarios, 10 seeds each
    python bench/accuracy.py --quick      # the base scenario and the gaps, 2 seeds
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

from calibrate.arm.pipeline import ArmOptions, calibrate_arm
from calibrate.errors import FitError
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import load_model
from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, true_dh_table, with_faults, write_arm_session
from calibrate.simulate.bounds import session_bound, session_model_bound

UR5_HOME = [20.0, -70.0, 80.0, -100.0, -90.0, 30.0]
BASE = dict(robot="ur5", home=UR5_HOME, options=dict(noise=1e-3, frames=500, markers_per_link=2,
                                                      max_sweep=math.radians(170)))


def _variant(**changes):
    spec = {"robot": BASE["robot"], "home": BASE["home"], "options": dict(BASE["options"]), "faults": {}}
    for key, value in changes.items():
        if key in ("robot", "home", "faults"):
            spec[key] = value
        else:
            spec["options"][key] = value
    return spec


GAPS = dict(dropout=0.05, bursts=1, burst_length=(20, 60))


#: one factor at a time around a base scenario (UR5, 170 deg sweeps, 2 markers/link + TCP, 500 frames, 1 mm)
SCENARIOS = {
    "base: ur5, 170 deg, 2 markers/link, 500 frames, 1 mm": _variant(),
    "sweep 90 deg": _variant(max_sweep=math.radians(90)),
    "sweep 40 deg": _variant(max_sweep=math.radians(40)),
    "1 marker/link": _variant(markers_per_link=1),
    "4 markers/link": _variant(markers_per_link=4),
    "3000 frames": _variant(frames=3000),
    "noise 0.1 mm": _variant(noise=0.1e-3),
    "melfa_rv2a (Table 5.4 ranges)": _variant(robot="melfa_rv2a", home=None),
    "seed Table 5.3: melfa, 1 marker/link, 1 mm": _variant(robot="melfa_rv2a", home=None, markers_per_link=1,
                                                           tcp_marker=False),
    "panda (7 axes)": _variant(robot="panda", home=None),
    "kinova": _variant(robot="kinova", home=None),
    "gaps: 5 % missing + a 20-60 frame burst per marker and sweep": _variant(faults=GAPS),
    "gaps, panda": _variant(robot="panda", home=None, faults=GAPS),
    "gaps, kinova": _variant(robot="kinova", home=None, faults=GAPS),
    "spikes: 0.5 % of samples, 20-80 mm": _variant(faults=dict(spikes=0.005)),
    "label swaps: one of 60 frames per sweep": _variant(faults=dict(swaps=1)),
}
#: the seed's Table 5.3 (section 5.4): errors of one simulated run, mm and deg, rows 1..6
SEED_TABLE_5_3 = {"a": [0.2, 0.2, 0.1, 0.1, 0.1, 0.0], "alpha": [0.0, 0.0057, 0.0172, 0.0115, 0.0115, 0.0],
                  "d": [0.0, 0.0, 0.0, 0.2, 0.1, 0.0]}
METHODS = {"thesis": ArmOptions(method="thesis"),
           **{f"thesis-{fit}": ArmOptions(method="thesis", circle_fit=fit) for fit in ("pratt", "taubin", "hyper", "geometric")},
           "fused": ArmOptions(refine=False), "fused+refine": ArmOptions()}
METRICS = ("dir", "pos", "a", "alpha", "d", "theta", "tcp")


def _wrap(angle):
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _axis_errors(lines, bound):
    """Direction (rad) and position (m, at the bound's reference point) errors of estimated lines."""
    out = []
    for (point, direction), true_point, true_direction in zip(lines, bound.points, bound.directions):
        angle = math.acos(max(-1.0, min(1.0, float(direction @ true_direction))))
        on_line = point + ((true_point - point) @ direction) * direction
        offset = on_line - true_point
        out.append((angle, float(np.linalg.norm(offset - (offset @ true_direction) * true_direction))))
    return out


def _calibrated_lines(calibration):
    """Axis lines at home in the capture frame: the refined model's, else the per-sweep fits'."""
    if calibration.refinement is None:
        return [(fit.point, fit.direction) for fit in calibration.axes]
    points, directions = calibration.chain().axis_lines(calibration.session.home)
    rotation, origin = calibration.base[:3, :3], calibration.base[:3, 3]
    return [(rotation @ p + origin, rotation @ d) for p, d in zip(points, directions)]


def run_scenario(spec: dict, seeds: int) -> dict:
    """Errors of every method and the Cramér-Rao bound, squared and summed over seeds."""
    nominal = load_model(spec["robot"])
    home = None if spec["home"] is None else np.radians(spec["home"])
    sums = {name: {metric: [] for metric in METRICS} | {"seconds": []} for name in METHODS}
    bound_sums = {metric: [] for metric in METRICS}
    model_sums = {metric: [] for metric in ("a", "alpha", "d", "theta", "tcp")}
    per_row = {name: {key: [] for key in ("a", "alpha", "d")} for name in METHODS}
    # each method's yardstick over exactly the entries its errors have (a refused seed, a row in another
    # convention leave both out)
    yard = {name: {metric: [] for metric in METRICS} for name in METHODS}
    failures = {name: [] for name in METHODS}
    for seed in range(seeds):
        sim = simulate_arm(nominal, np.random.default_rng(seed), robot=spec["robot"], home=home,
                           options=ArmSimulationOptions(**spec["options"]))
        if spec.get("faults"):
            sim = with_faults(sim, np.random.default_rng(20_000 + seed), **spec["faults"])
        sigma = spec["options"]["noise"]
        q = sim.true_chain.random_configurations(300, np.random.default_rng(10_000 + seed))
        bound = session_bound(sim, sigma, q)
        model_bound = session_model_bound(sim, sigma, q)
        with tempfile.TemporaryDirectory() as folder:
            write_arm_session(sim, folder)
            session = load_arm_session(folder)
            truth = true_dh_table(sim)
            true_tcp = (sim.base @ sim.true_chain.tool_pose(q))[:, :3, 3]
            # the parameters the session determines (the session bound's): a Hayati row's d and the gauge are fixed
            # by convention, and counting their zero errors beside the bound's omitted entries made ratios below 1
            identified = [(j, key) for j in range(len(truth.rows) - 1) for key in ("a", "alpha", "d", "theta")
                          if model_bound.row_std[j][key] is not None]
            for (j, key) in identified:
                bound_sums[key].append(bound.row_std[j][key] ** 2)
                model_sums[key].append(model_bound.row_std[j][key] ** 2)
            bound_sums["dir"] += list(bound.direction_std ** 2)
            bound_sums["pos"] += list(bound.position_std ** 2)
            bound_sums["tcp"].append(bound.tcp_rms_std ** 2)
            model_sums["tcp"].append(model_bound.tcp_rms_std ** 2)
            for name, options in METHODS.items():
                start = time.perf_counter()
                try:
                    calibration = calibrate_arm(session, options, captures=sim.captures)
                except FitError as exc:
                    failures[name].append(f"seed {seed}: {exc}")
                    continue
                sums[name]["seconds"].append(time.perf_counter() - start)
                session_yardstick = name == "fused+refine"
                for k, (angle, offset) in enumerate(_axis_errors(_calibrated_lines(calibration), bound)):
                    sums[name]["dir"].append(angle ** 2)
                    sums[name]["pos"].append(offset ** 2)
                    yard[name]["dir"].append(bound.direction_std[k] ** 2)
                    yard[name]["pos"].append(bound.position_std[k] ** 2)
                for j, key in identified:
                    row, true = calibration.rows[j], truth.rows[j]
                    error = getattr(row, key) - getattr(true, key)
                    error = _wrap(error) if key in ("alpha", "theta") else error
                    if row.convention == true.convention:
                        sums[name][key].append(error ** 2)
                        yard[name][key].append((model_bound if session_yardstick else bound).row_std[j][key] ** 2)
                        if key in per_row[name]:
                            per_row[name][key].append((j, abs(error)))
                error = calibration.tool_positions(q) - true_tcp
                sums[name]["tcp"].append(float((error ** 2).sum(axis=1).mean()))
                yard[name]["tcp"].append((model_bound if session_yardstick else bound).tcp_rms_std ** 2)
    table = {}
    bound_rms = {metric: float(np.sqrt(np.mean(values))) for metric, values in bound_sums.items()}
    model_rms = {metric: float(np.sqrt(np.mean(values))) if values else float("nan") for metric, values in model_sums.items()}
    for name, values in sums.items():
        rms = {metric: float(np.sqrt(np.mean(values[metric]))) if values[metric] else float("nan") for metric in METRICS}
        yardstick = {metric: float(np.sqrt(np.mean(v))) if v else float("nan") for metric, v in yard[name].items()}
        table[name] = {"rms": rms, "ratio": {metric: rms[metric] / yardstick[metric] for metric in METRICS},
                       "yardstick": "session" if name == "fused+refine" else "per-sweep",
                       "mean_seconds": float(np.mean(values["seconds"])), "seeds": seeds, "failures": failures[name],
                       "per_row_rms": {key: [float(np.sqrt(np.mean([e ** 2 for k, e in per_row[name][key] if k == j] or [np.nan])))
                                             for j in range(len(nominal.joints) - 1)] for key in ("a", "alpha", "d")}}
    table["bound"] = {"rms": bound_rms}
    table["session_bound"] = {"rms": model_rms}
    return table


_UNITS = {"dir": ("deg", 180 / math.pi), "pos": ("mm", 1e3), "a": ("mm", 1e3), "alpha": ("deg", 180 / math.pi),
          "d": ("mm", 1e3), "theta": ("deg", 180 / math.pi), "tcp": ("mm", 1e3)}


def _print(title: str, table: dict, tcp_marker: bool = True) -> None:
    seeds = table["fused"]["seeds"]
    print(f"\n{title} ({seeds} seeds)" + ("" if tcp_marker else
          "; no TCP marker: every method keeps the nominal tool point, so its TCP error is not the method's"))
    head = "".join(f"{m + ' ' + _UNITS[m][0]:>12}" for m in METRICS)
    print(f"{'method':<18}{head}   ratio to its bound: {'pos':>5}{'a':>6}{'d':>6}{'tcp':>6}{'s':>7}")
    bound = table["bound"]["rms"]
    print(f"{'bound, per sweep':<18}" + "".join(f"{bound[m] * _UNITS[m][1]:>12.5f}" for m in METRICS))
    session = table["session_bound"]["rms"]
    print(f"{'bound, session':<18}" + "".join(f"{session[m] * _UNITS[m][1]:>12.5f}" if m in session else f"{'-':>12}"
                                              for m in METRICS) + "   (the default's yardstick)")
    for name in METHODS:
        row = table[name]
        print(f"{name:<18}" + "".join(f"{row['rms'][m] * _UNITS[m][1]:>12.5f}" for m in METRICS) +
              f"   {'':20}{row['ratio']['pos']:>5.2f}{row['ratio']['a']:>6.2f}{row['ratio']['d']:>6.2f}"
              f"{row['ratio']['tcp']:>6.2f}{row['mean_seconds']:>7.2f}" +
              (f"  ({len(row['failures'])} sessions refused)" if row["failures"] else ""))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="the base scenario and the gaps, 2 seeds each")
    parser.add_argument("--seeds", type=int, default=10, help="seeds per scenario (default 10)")
    parser.add_argument("--json", type=Path, help="also write the tables as JSON")
    args = parser.parse_args(argv)
    quick = [name for name in SCENARIOS if name.startswith(("base", "gaps:"))]
    chosen = {name: SCENARIOS[name] for name in quick} if args.quick else SCENARIOS
    seeds = 2 if args.quick else args.seeds
    results = {}
    for title, spec in chosen.items():
        results[title] = run_scenario(spec, seeds)
        _print(title, results[title], spec["options"].get("tcp_marker", True))
    seed_row = [title for title in results if title.startswith("seed Table 5.3")]
    if seed_row:
        ours = results[seed_row[0]]
        print("\nseed Table 5.3 (one run) beside ours (RMS over seeds), per row 1..5:")
        for key, unit, scale in (("a", "mm", 1e3), ("alpha", "deg", 180 / math.pi), ("d", "mm", 1e3)):
            print(f"  {key} [{unit}] seed   " + " ".join(f"{v:8.4f}" for v in SEED_TABLE_5_3[key][:5]))
            for name in ("thesis", "fused+refine"):
                print(f"  {key} [{unit}] {name:<12}" + " ".join(f"{v * scale:8.4f}" for v in ours[name]["per_row_rms"][key]))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

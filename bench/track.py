"""Tracking accuracy, consistency and speed of ``calibrate track`` on simulated manipulation trials.

Per seed: a simulated glove calibration session of the default hand (``simulate_hand``, 1200
frames at 60 Hz, 0.3 mm marker noise, eq. 3.48 glove noise) is calibrated with ``calibrate hand``'s
default method, its ``hand.json`` document read back as the tracker reads it, and three trials of
the same person (``simulate_trial``: grasps, holds, releases; 20 s at 60 Hz) tracked in the
seed's three occlusion cases (none; m1 and m3 of every finger gone 250 ms in every second; every
finger marker gone 1.5 s in every 4 s) with the thesis filter, the default filter and the default
with RTS smoothing. ``--model truth`` tracks with the true model instead (the filters alone).

Tables: RMS angle error per joint (deg) over fingers, frames and seeds; the share of frames whose
error is within the reported standard deviation (nominal 68.3 %); the normalised innovations of
the markers and of the glove (1 for an honest noise model); during the full-occlusion gaps: the
RMS error per joint and what each filter does with the unobserved abduction theta1 (how much its
estimate moves over a gap, against how much the truth moves); speed against real time (CPU and
wall time of ``track_trial`` on 12 s and 60 s trials, after one untimed call per method on a 1 s
trial that pays the imports; the load average is printed: the machine may be shared).

    python bench/track.py                 # 3 seeds, calibrated models (minutes: each calibration is a joint fit)
    python bench/track.py --model truth   # the true model
    python bench/track.py --quick         # the true model, one seed, 4 s trials, no RTS (for the tests)
    python bench/track.py --json out.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from calibrate.hand.model import load_hand
from calibrate.observe.track import TrackOptions, track_trial
from calibrate.simulate.hand import HandSimulationOptions, session_of, simulate_hand
from calibrate.simulate.trial import TrialOptions, hand_truth_of, occlusion_mask, simulate_trial, true_track_model

CASES = ("none", "m1m3", "all")
METHODS = {"thesis": TrackOptions(method="thesis"), "default": TrackOptions(), "default + RTS": TrackOptions(smooth=True)}


def _blas_limits():
    """One BLAS thread for every BLAS library, scipy's own included (what ``calibrate track`` runs with)."""
    from calibrate.estimation.threads import one_blas_thread

    return one_blas_thread()


def calibrated_model(sim):
    """The tracker's model from ``calibrate hand``'s default method on a simulated session, through its hand.json document."""
    from calibrate.hand.outputs import hand_dict
    from calibrate.hand.pipeline import HandOptions, calibrate_hand
    from calibrate.observe.track_model import track_model_from_document

    calibration = calibrate_hand(session_of(sim), HandOptions(), capture=sim.capture)
    document = json.loads(json.dumps(hand_dict(calibration)))
    return track_model_from_document(document, Path("hand.json"))


def _scores(trial, result) -> dict:
    err = np.stack([f.angles - trial.angles[f.name] for f in result.fingers])          # (N, F, 4)
    std = np.stack([f.std for f in result.fingers])
    gaps = occlusion_mask(trial.capture.times, "all").all(axis=1)
    return {"err": err, "std": std, "gaps": gaps,
            "nis_m": [(f.nis_markers, f.dof_markers) for f in result.fingers],
            "nis_s": [(f.nis_sensors, f.dof_sensors) for f in result.fingers],
            "theta1": np.stack([f.angles[:, 0] for f in result.fingers]),
            "rate1": np.stack([f.rates[:, 0] for f in result.fingers]),
            "truth1": np.stack([trial.angles[f.name][:, 0] for f in result.fingers])}


def _pool(entries: list[dict]) -> dict:
    err = np.concatenate([e["err"].reshape(-1, 4) for e in entries])
    std = np.concatenate([e["std"].reshape(-1, 4) for e in entries])
    ok = np.isfinite(err) & np.isfinite(std)
    nis = {}
    for key in ("nis_m", "nis_s"):
        pairs = [(v, n) for e in entries for v, n in e[key] if n and math.isfinite(v)]
        nis[key] = float(sum(v * n for v, n in pairs) / sum(n for _, n in pairs)) if pairs else float("nan")
    return {"rms_deg": [float(np.degrees(np.sqrt(np.mean(err[ok[:, j], j] ** 2)))) for j in range(4)],
            "coverage": float(np.mean(np.abs(err[ok]) <= std[ok])), "nis_markers": nis["nis_m"], "nis_glove": nis["nis_s"]}


def _gap_behaviour(entries: list[dict]) -> dict:
    """During the full-occlusion gaps: RMS per joint, and per gap how far theta1's estimate and the truth move."""
    inside, moved, truth_moved, extrapolated = [], [], [], []
    for e in entries:
        gaps = e["gaps"]
        inside.append(e["err"][:, gaps].reshape(-1, 4))
        edges = np.diff(np.concatenate([[0], gaps.astype(int), [0]]))
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
            if a == 0:
                continue
            moved += list(np.abs(e["theta1"][:, b - 1] - e["theta1"][:, a - 1]))
            extrapolated += list(np.abs(e["rate1"][:, a - 1]) * (b - a) / 60.0)
            truth_moved += list(np.abs(e["truth1"][:, b - 1] - e["truth1"][:, a - 1]))
    inside = np.concatenate(inside)
    ok = np.isfinite(inside)
    return {"rms_in_gaps_deg": [float(np.degrees(np.sqrt(np.mean(inside[ok[:, j], j] ** 2)))) for j in range(4)],
            "theta1_moved_deg": float(np.degrees(np.mean(moved))), "truth_theta1_moved_deg": float(np.degrees(np.mean(truth_moved))),
            "rate_times_gap_deg": float(np.degrees(np.mean(extrapolated)))}


def run_accuracy(seeds: int, duration: float, model_kind: str, quick: bool, say, methods=tuple(METHODS)) -> dict:
    hand = load_hand()
    collected = {case: {method: [] for method in methods} for case in CASES}
    for seed in range(seeds):
        options = HandSimulationOptions(frames=300 if quick else 1200)
        sim = simulate_hand(hand, np.random.default_rng(100 + seed), options, seed=100 + seed)
        truth = hand_truth_of(sim)
        if model_kind == "truth":
            model = true_track_model(truth)
        else:
            say(f"seed {seed}: calibrating the simulated session")
            model = calibrated_model(sim)
        for case in CASES:
            trial = simulate_trial(truth, np.random.default_rng(200 + seed), TrialOptions(duration=duration, occlusion=case))
            for method in methods:
                collected[case][method].append(_scores(trial, track_trial(model, trial.capture, METHODS[method])))
    table = {case: {method: _pool(entries) for method, entries in methods.items()} for case, methods in collected.items()}
    gaps = {method: _gap_behaviour(entries) for method, entries in collected["all"].items()}
    return {"table": table, "gaps": gaps, "seeds": seeds, "duration_s": duration, "model": model_kind}


def run_speed(durations, say, methods=tuple(METHODS)) -> list[dict]:
    hand = load_hand()
    sim = simulate_hand(hand, np.random.default_rng(7), HandSimulationOptions(frames=300), seed=7)
    truth = hand_truth_of(sim)
    model = true_track_model(truth)
    rows = []
    warm = simulate_trial(truth, np.random.default_rng(9), TrialOptions(duration=1.0, occlusion="m1m3"))
    for method in methods:   # the first call pays for imports (scipy.linalg) a command pays once: not timed
        track_trial(model, warm.capture, METHODS[method])
    for duration in durations:
        trial = simulate_trial(truth, np.random.default_rng(8), TrialOptions(duration=duration, occlusion="m1m3"))
        for method in methods:
            options = METHODS[method]
            say(f"speed: {method}, {duration:g} s trial")
            cpu0, wall0 = time.process_time(), time.perf_counter()
            track_trial(model, trial.capture, options)
            cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
            rows.append({"method": method, "duration_s": duration, "frames": trial.capture.n_frames, "cpu_s": cpu,
                         "wall_s": wall, "realtime_cpu": duration / cpu, "realtime_wall": duration / wall})
    return rows


def _print(accuracy: dict, speed: list[dict], load: tuple) -> None:
    print(f"\nAccuracy ({accuracy['seeds']} seeds, {accuracy['duration_s']:g} s trials at 60 Hz, model: "
          f"{accuracy['model']}; RMS over fingers, frames and seeds)")
    header = ["case", "method", "theta1", "theta2", "theta3", "theta4", "within 1 std", "NIS markers", "NIS glove"]
    rows = []
    for case, methods in accuracy["table"].items():
        for method, r in methods.items():
            rows.append([case, method] + [f"{v:.2f}" for v in r["rms_deg"]] +
                        [f"{100 * r['coverage']:.1f}%", f"{r['nis_markers']:.2f}", f"{r['nis_glove']:.2f}"])
    _table(header, rows)
    print("\nDuring the full-occlusion gaps (case 'all'): RMS per joint (deg); theta1: mean change of the estimate "
          "over a gap, of the truth, and the estimated rate at the gap's start times its length (deg)")
    rows = [[method, *[f"{v:.2f}" for v in g["rms_in_gaps_deg"]], f"{g['theta1_moved_deg']:.2f}",
             f"{g['truth_theta1_moved_deg']:.2f}", f"{g['rate_times_gap_deg']:.2f}"] for method, g in accuracy["gaps"].items()]
    _table(["method", "theta1", "theta2", "theta3", "theta4", "theta1 moved", "truth moved", "rate x gap"], rows)
    print(f"\nSpeed (track_trial, five fingers at 60 Hz, case m1m3; load average {load[0]:.1f}, {load[1]:.1f}, "
          f"{load[2]:.1f} on {os.cpu_count()} cores)")
    _table(["method", "trial [s]", "CPU [s]", "wall [s]", "x real time (CPU)", "x real time (wall)"],
           [[r["method"], f"{r['duration_s']:g}", f"{r['cpu_s']:.3f}", f"{r['wall_s']:.3f}", f"{r['realtime_cpu']:.0f}",
             f"{r['realtime_wall']:.0f}"] for r in speed])


def _table(header, rows) -> None:
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header))]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)))
    for row in rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(row, widths)))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="the true model, one seed, 4 s trials, no RTS (for the tests)")
    parser.add_argument("--seeds", type=int, default=3, help="seeds (default 3)")
    parser.add_argument("--model", choices=("calibrated", "truth"), default="calibrated",
                        help="track with the model calibrate hand makes (default) or the true one")
    parser.add_argument("--json", type=Path, help="also write the tables as JSON")
    args = parser.parse_args(argv)
    say = (lambda message: print(f"... {message}", file=sys.stderr)) if sys.stderr.isatty() else (lambda message: None)
    with _blas_limits():
        if args.quick:
            accuracy = run_accuracy(1, 4.0, "truth", True, say, methods=("thesis", "default"))
            speed = run_speed((4.0,), say, methods=("default",))
        else:
            accuracy = run_accuracy(args.seeds, 20.0, args.model, False, say)
            speed = run_speed((12.0, 60.0), say)
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    _print(accuracy, speed, load)
    if args.json:
        args.json.write_text(json.dumps({"accuracy": accuracy, "speed": speed, "load_average": list(load)}, indent=1) + "\n",
                             encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())

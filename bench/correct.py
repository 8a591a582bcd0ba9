"""Consistency, accuracy and speed of ``calibrate correct`` on simulated grasps of a cup, a plate and a bottle.

Per object and seed: a simulated person (``simulate_hand``, the default hand), a trial of its grasps
(``simulate_trial``, 60 Hz) with the object placed in each grasp (``simulate_grasp``: the thumb's
and index's pads 2 mm into it, forces from the true penetration at 1 N/mm, the seed's measurement
errors: hand pose 1 mm / 0.5 deg, object pose 0.5 mm / 0.5 deg, angles 2 deg), corrected with the
seed's default (the pad normal aligned for two fingers), with positions only (``orient`` 0) and, but in
``--quick``, collision-free (eq. 4.7: the frames with a palm or phalanx inside the object before and after).

Table per object: frames judged, consistent before and after (%), frames corrected and left as
measured ("not solved"); over the frames where the true pad touches and the force says so, the
share modelled in contact after (pad within its thickness) and the RMS of the pad centres against
the truth, tracked and corrected; last, the correction's speed in frames per second on one core
(one BLAS thread) against the capture's 60 Hz (the seed's on-line requirement). The load average
is printed: the machine may be shared.

    python bench/correct.py               # 3 seeds, 12 s trials
    python bench/correct.py --quick       # 1 seed, 3 s trials (for the tests)
    python bench/correct.py --json out.json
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

from calibrate.estimation.threads import one_blas_thread
from calibrate.hand.model import load_hand
from calibrate.observe.contact import default_pad
from calibrate.observe.correct import CorrectOptions, GraspScene, ObservedHand, SceneObject, correct_grasp, pad_centres
from calibrate.simulate.grasp import OBJECTS, GraspOptions, simulate_grasp
from calibrate.simulate.hand import HandSimulationOptions, simulate_hand
from calibrate.simulate.trial import TrialOptions, hand_truth_of, simulate_trial

RATE = 60.0


def _inputs(grasp):
    hand = grasp.trial.truth.hand
    n = len(grasp.trial.capture.times)
    position, rotation = grasp.options.pose_error
    observed = ObservedHand(names=tuple(f.name for f in hand.fingers), times=grasp.trial.capture.times,
                            poses=grasp.measured_poses, pose_std=np.tile([rotation] * 3 + [position] * 3, (n, 1)),
                            angles=grasp.measured_angles,
                            angle_std=np.full(grasp.measured_angles.shape, grasp.options.angle_noise),
                            bases=np.stack([f.base for f in hand.fingers]),
                            lengths=np.stack([f.lengths for f in hand.fingers]))
    scene = GraspScene(objects=(SceneObject(grasp.options.object, grasp.vertices, grasp.measured_object_poses),),
                       forces=grasp.forces, pads=(default_pad(),) * 5)
    return observed, scene


VARIANTS = {"orient 2 (seed)": CorrectOptions(), "orient 0": CorrectOptions(orient=0),
            "collision-free": CorrectOptions(collision_free=True)}


def run(seeds: int, duration: float, variants=tuple(VARIANTS)) -> dict:
    pads = (default_pad(),) * 5
    table = {}
    for name in OBJECTS:
        rows = {variant: [] for variant in variants}
        for seed in range(seeds):
            sim = simulate_hand(load_hand(), np.random.default_rng(seed), HandSimulationOptions(frames=200, cycles=1))
            trial = simulate_trial(hand_truth_of(sim), np.random.default_rng(100 + seed),
                                   TrialOptions(duration=duration, rate=RATE))
            grasp = simulate_grasp(trial, np.random.default_rng(200 + seed), GraspOptions(object=name))
            observed, scene = _inputs(grasp)
            true = pad_centres(observed.bases, observed.lengths, pads, trial.dorsum_poses, grasp.true_angles)
            tracked = pad_centres(observed.bases, observed.lengths, pads, observed.poses, observed.angles)
            for variant in variants:
                with one_blas_thread():
                    start = time.process_time()
                    result = correct_grasp(observed, scene, VARIANTS[variant])
                    cpu = time.process_time() - start
                corrected = pad_centres(observed.bases, observed.lengths, pads, result.poses, result.angles)
                touching = (grasp.distances < 0) & result.measured
                rows[variant].append({
                    "judged": int(result.judged.sum()), "before": int(result.consistent_before.sum()),
                    "after": int(result.consistent_after.sum()), "corrected": result.count("corrected"),
                    "not_solved": result.count("not solved"), "touching": int(touching.sum()),
                    "touching_after": int((result.distance_after[touching] <= default_pad().thickness).sum()),
                    "sq_tracked": float(np.sum((tracked[touching] - true[touching]) ** 2)),
                    "sq_corrected": float(np.sum((corrected[touching] - true[touching]) ** 2)),
                    "frames": len(result.status), "cpu_s": cpu,
                    "colliding_before": int(np.nansum(result.collision_before > 0)) if result.collision_before is not None else 0,
                    "colliding_after": sum(bool(b) for b in result.colliding)})
        table[name] = {label: _totals(entries) for label, entries in rows.items()}
    return table


def _totals(entries: list[dict]) -> dict:
    total = {k: sum(e[k] for e in entries) for k in entries[0]}
    touching = max(total["touching"], 1)
    return {"judged": total["judged"], "consistent_before_pct": 100 * total["before"] / max(total["judged"], 1),
            "consistent_after_pct": 100 * total["after"] / max(total["judged"], 1), "corrected": total["corrected"],
            "not_solved": total["not_solved"], "touching": total["touching"],
            "touching_consistent_pct": 100 * total["touching_after"] / touching,
            "rms_tracked_mm": 1e3 * math.sqrt(total["sq_tracked"] / touching),
            "rms_corrected_mm": 1e3 * math.sqrt(total["sq_corrected"] / touching),
            "frames_per_second": total["frames"] / total["cpu_s"] if total["cpu_s"] > 0 else math.inf,
            "colliding_before": total["colliding_before"], "colliding_after": total["colliding_after"]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    seeds, duration = (1, 3.0) if args.quick else (args.seeds, 12.0)
    print(f"calibrate correct on simulated grasps: {seeds} seed(s), {duration:g} s trials at {RATE:g} Hz; "
          f"load average {os.getloadavg()[0]:.2f}")
    table = run(seeds, duration, ("orient 2 (seed)", "orient 0") if args.quick else tuple(VARIANTS))
    header = (f"{'object':<8} {'goals':<16} {'judged':>6} {'cons. before':>12} {'after':>7} {'corrected':>9} "
              f"{'not solved':>10} {'touching':>8} {'in contact':>10} {'RMS tracked':>11} {'corrected':>9} {'frames/s':>9}")
    print(header)
    for name, variants in table.items():
        for label, row in variants.items():
            print(f"{name:<8} {label:<16} {row['judged']:>6} {row['consistent_before_pct']:>11.1f}% "
                  f"{row['consistent_after_pct']:>6.1f}% {row['corrected']:>9} {row['not_solved']:>10} {row['touching']:>8} "
                  f"{row['touching_consistent_pct']:>9.1f}% {row['rms_tracked_mm']:>8.2f} mm {row['rms_corrected_mm']:>6.2f} mm "
                  f"{row['frames_per_second']:>9.0f}"
                  + (f"   palm/phalanx inside an object: {row['colliding_before']} frames before, {row['colliding_after']} "
                     "after" if label == "collision-free" else ""))
    print(f"(touching: pad-frames where the true pad touches and the force says so; 'in contact': of those, modelled "
          f"within the pad's thickness after; RMS of the pad centres against the truth over them; frames/s on one core, "
          f"capture {RATE:g} Hz)")
    if args.json:
        Path(args.json).write_text(json.dumps(table, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())

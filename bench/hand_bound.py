"""How small can a hand session's worst length error be? The fit's precision at the truth (issue 28).

Issue 28 asks for a worst |a error| of at most 0.35 mm over the 15 phalanx lengths of an 1800-frame
session at 0.3 mm of marker noise. That is a question about the data as much as the estimator: the
worst of 15 errors is about 2.5-3 of their standard deviations. This bench measures the standard
deviations the data allow and the worst error they imply.

For each seed of ``bench/glove_sessions.py`` (written independently of ``calibrate.simulate``):

- the session as the bench writes it (0.3 mm, the seed's glove noise) is calibrated: the errors
  against the truth and the stated stds;
- the same session (same motion, occlusions and draws) with every noise scaled by ``k = 1e-3`` is
  calibrated: at that noise the fit is linear about the truth, so its stds divided by ``k`` are the
  first-order precision of the maximum-likelihood fit at the truth (the Cramér-Rao bound of this
  model, the weights' ratio being the same at both noises);
- from those bound stds, the worst of 15 independent normal errors is drawn 20,000 times: its median
  and 90th percentile are what the best unbiased estimator would show as that session's worst.

Run: ``python bench/hand_bound.py --seeds 10 [--pattern together] [--frames 1800]`` (about 20 s a seed).
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np

from calibrate.hand.pipeline import HandOptions, calibrate_hand

SCALE = 1e-3
#: the Done-when's limit on a session's worst |a error|, m
LIMIT = 0.35e-3


def _glove_sessions():
    spec = importlib.util.spec_from_file_location("glove_sessions", Path(__file__).with_name("glove_sessions.py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("glove_sessions", module)
    spec.loader.exec_module(module)
    return module


def _fit(session):
    cal = calibrate_hand(session.session, HandOptions(), capture=session.capture)
    errors = np.array([f.finger.lengths - session.lengths[f.spec.name] for f in cal.fingers])
    stds = np.array([f.std["lengths"] for f in cal.fingers])
    return errors, stds


def run(seeds, pattern: str, frames: int, noise: float) -> list[dict]:
    glove = _glove_sessions()
    rng = np.random.default_rng(2026)
    rows = []
    for seed in seeds:
        errors, stds = _fit(glove.glove_session(seed, pattern=pattern, noise=noise, frames=frames))
        _, scaled = _fit(glove.glove_session(seed, pattern=pattern, noise=noise * SCALE, frames=frames,
                                             glove_noise=SCALE))
        bound = scaled.ravel() / SCALE
        worst = np.abs(rng.normal(size=(20000, bound.size)) * bound).max(axis=1)
        rows.append({"seed": seed, "worst_mm": float(np.abs(errors).max() * 1e3),
                     "stated_mm": float(stds.mean() * 1e3), "bound_mm": float(bound.mean() * 1e3),
                     "stated_over_bound": float(np.mean(stds.ravel() / bound)),
                     "z_rms": float(np.sqrt(np.mean((errors.ravel() / bound) ** 2))),
                     "bound_worst_median_mm": float(np.median(worst) * 1e3),
                     "bound_worst_p90_mm": float(np.quantile(worst, 0.9) * 1e3),
                     "bound_over_limit": float(np.mean(worst > LIMIT))})
        print(f"seed {seed} done", file=sys.stderr, flush=True)
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--pattern", default="together")
    parser.add_argument("--frames", type=int, default=1800)
    parser.add_argument("--noise", type=float, default=0.3, help="marker noise, mm")
    args = parser.parse_args(argv)
    rows = run(range(args.seeds), args.pattern, args.frames, args.noise * 1e-3)
    print(f"{args.pattern}, {args.frames} frames, {args.noise} mm: per session, the worst |a error| of 15 and what the "
          "bound implies (mm)\n")
    print("| seed | worst error | mean stated std | mean bound std | stated / bound | error / bound, RMS "
          "| bound's worst: median | 90 % | P(bound's worst > 0.35 mm) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['seed']} | {r['worst_mm']:.3f} | {r['stated_mm']:.3f} | {r['bound_mm']:.3f} | "
              f"{r['stated_over_bound']:.2f} | {r['z_rms']:.2f} | {r['bound_worst_median_mm']:.3f} | "
              f"{r['bound_worst_p90_mm']:.3f} | {r['bound_over_limit']:.2f} |")
    worst = np.array([r["worst_mm"] for r in rows])
    median = np.array([r["bound_worst_median_mm"] for r in rows])
    print(f"\nworst error: {worst.min():.3f}-{worst.max():.3f} mm; the bound's median worst "
          f"{median.min():.3f}-{median.max():.3f} mm; sessions whose bound's median worst exceeds 0.35 mm: "
          f"{int((median > 0.35).sum())} of {len(rows)}; error / bound RMS over all "
          f"{math.sqrt(np.mean([r['z_rms'] ** 2 for r in rows])):.2f}")
    print(f"sessions whose worst error exceeds {LIMIT * 1e3:.2f} mm: {int((worst > LIMIT * 1e3).sum())} of {len(rows)}; "
          f"the share the bound predicts (an unbiased estimator at the bound's precision): "
          f"{np.mean([r['bound_over_limit'] for r in rows]):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

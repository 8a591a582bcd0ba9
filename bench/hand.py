"""Accuracy of the hand calibration methods on simulated glove sessions.

Per scenario and method, over seeded sessions of the default hand (the seed's Tables 3.2-3.4; the
scenarios use the simulator's motion patterns: ``cycles``, and ``together`` and ``partial``, the
joints at once at their own rates, issue 28):
RMS error of a2-a4 (mm), of the finger base positions (mm), of the marker coordinates (mm), of
the joint angles theta2-theta4 of every frame (deg; the RIK angles of the calibration), and of
the sensor curves over the voltage range covered (deg); the RMS of the default's errors in units
of its own standard deviations (1 when they are honest); the time per session. Methods:

- ``thesis``: the seed's procedure (Kasa circle fits, as in the seed), and ``thesis+hyper``;
- ``finger ML``: each finger alone by maximum likelihood in the dorsum frame (the default's start);
- ``joint, markers only``: the whole hand in one maximum-likelihood fit in the capture frame;
- ``default``: the same with the glove sensors in the fit.

The angles column scores each method's own angles (the default's use markers and glove; the
others' are the RIK angles of the markers alone); ``RIK`` scores the markers-only angles of
the calibrated model for every method.

    python bench/hand.py              # all scenarios, 8 seeds each
    python bench/hand.py --quick      # one short scenario, one seed
    python bench/hand.py --json out.json
    python bench/hand.py --independent --seeds 20   # bias and coverage per parameter (issue 28)
    python bench/hand.py --seeds 5 --methods "joint, markers only" default   # only the methods that changed

``--independent`` runs the glove sessions of ``bench/glove_sessions.py`` (written independently of
the project's simulator: 1800 frames, all flexion joints at once at their own rates, partial
flexions, slow wrist motion; occlusion bursts; an asinh glove characteristic sampled 4x faster)
and reports, per motion pattern and marker noise, for a2, a3, a4 over every finger of every
session: the mean error (the bias) with its standard error, the mean error over the mean
reported std, the share of 95 % intervals that cover the truth (with the binomial band), the
worst error, and the thesis procedure's RMS error beside it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from calibrate.hand.model import load_hand
from calibrate.hand.pipeline import HandOptions, calibrate_hand
from calibrate.simulate.hand import HandSimulationOptions, session_of, simulate_hand

SCENARIOS = {
    "base: 0.3 mm, 1200 frames at 60 Hz, 5 cycles": {},
    "noise 0.1 mm": {"noise": 0.1e-3},
    "noise 1 mm": {"noise": 1e-3},
    "abduction 4 deg": {"abduction": math.radians(4.0)},
    "slip 1 mm": {"slip": 1e-3},
    "occlusions (5 bursts per marker)": {"occlusions": 5},
    "3600 frames, 15 cycles": {"frames": 3600, "cycles": 15},
    "together: all joints at once, 1800 frames, 3 occlusion bursts": {"motion": "together", "frames": 1800, "occlusions": 3},
    "partial: 30-100 % flexions, 1800 frames": {"motion": "partial", "frames": 1800},
}
QUICK = ("quick: 0.3 mm, 600 frames, 3 cycles",)
SCENARIOS_QUICK = {"quick: 0.3 mm, 600 frames, 3 cycles": {"frames": 600, "cycles": 3}}
METHODS = {"thesis": HandOptions(method="thesis"),
           "thesis+hyper": HandOptions(method="thesis", circle_fit="hyper"),
           "finger ML": HandOptions(method="fused", joint=False),
           "joint, markers only": HandOptions(fuse_sensors=False),
           "default": HandOptions()}
KEYS = ("a_mm", "base_mm", "markers_mm", "angles_deg", "rik_deg", "curves_deg", "z_a")


def _rik_bound(sim) -> float:
    """RMS over frames and fingers of the per-frame Cramer-Rao bound of theta2-theta4 from the
    markers alone (true model and angles, dorsum known exactly: a lower bound), deg."""
    from calibrate.hand.finger import marker_model

    spreads = []
    for finger in sim.hand.fingers:
        _, jl, _ = marker_model(finger.base, finger.lengths, finger.markers, sim.angles[finger.name], True)
        jl = jl.reshape(len(jl), 9, 4)
        covariance = np.linalg.pinv(np.matmul(jl.transpose(0, 2, 1), jl), hermitian=True) * sim.options.noise ** 2
        spreads.append(np.diagonal(covariance, axis1=1, axis2=2)[:, 1:])
    return float(np.degrees(np.sqrt(np.mean(np.concatenate(spreads)))))


def _errors(sim, cal) -> dict:
    a, base, markers, angles, rik, curves, z = [], [], [], [], [], [], []
    for fc in cal.fingers:
        truth = sim.hand.finger(fc.spec.name)
        error = fc.finger.lengths - truth.lengths
        a += list(error * 1e3)
        if fc.std is not None:
            z += list(error / fc.std["lengths"])
        base += list((fc.finger.base[:3, 3] - truth.base[:3, 3]) * 1e3)
        markers += list((fc.finger.markers[:2, :2] - truth.markers[:2, :2]).ravel() * 1e3)
        q = sim.angles[fc.spec.name][:, 1:]
        for own, store in ((fc.angles[:, 1:], angles), (fc.rik_angles[:, 1:], rik)):
            ok = np.isfinite(own)
            store.append(np.degrees(own[ok] - q[ok]))
        for curve, sensor in zip(fc.sensors, sim.sensors[fc.spec.name] or ()):
            if curve is not None:
                grid = np.linspace(*curve.voltage_range, 200)
                curves.append(np.degrees(curve.angle(grid) - sensor.angle(grid)))
    rms = lambda values: float(np.sqrt(np.mean(np.square(np.concatenate([np.ravel(v) for v in values]))))) if len(values) else float("nan")
    return {"a_mm": rms([a]), "base_mm": rms([base]), "markers_mm": rms([markers]), "angles_deg": rms(angles),
            "rik_deg": rms(rik), "curves_deg": rms(curves), "z_a": rms([z]) if z else float("nan")}


def _pooled(values) -> float:
    """RMS over sessions of per-session RMS values (NaN when none is known)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(values ** 2))) if len(values) else float("nan")


def run(scenarios, seeds: int, methods=tuple(METHODS)) -> dict:
    hand = load_hand()
    chosen = {method: METHODS[method] for method in methods}
    results = {}
    for name in scenarios:
        options = HandSimulationOptions(**(SCENARIOS | SCENARIOS_QUICK)[name])
        table = {method: {key: [] for key in KEYS} | {"seconds": []} for method in chosen}
        bounds = []
        for seed in range(seeds):
            sim = simulate_hand(hand, np.random.default_rng(seed), options, seed=seed)
            session = session_of(sim)
            bounds.append(_rik_bound(sim))
            for method, method_options in chosen.items():
                start = time.perf_counter()
                cal = calibrate_hand(session, method_options, capture=sim.capture)
                table[method]["seconds"].append(time.perf_counter() - start)
                for key, value in _errors(sim, cal).items():
                    table[method][key].append(value)
        results[name] = {method: {key: _pooled(values) if key != "seconds" else float(np.mean(values))
                                  for key, values in entry.items()} | {"seeds": seeds}
                         for method, entry in table.items()}
        results[name]["rik_bound_deg"] = _pooled(bounds)
    return results


def _print(results: dict) -> None:
    header = ["method", "a2-a4 [mm]", "base [mm]", "markers [mm]", "theta2-4 [deg]", "RIK [deg]", "curves [deg]", "z(a)",
              "s/session"]
    for name, table in results.items():
        table = dict(table)
        bound = table.pop("rik_bound_deg")
        print(f"\n{name} ({table['default']['seeds']} seeds; RMS over sessions and fingers)")
        rows = [[method, f"{t['a_mm']:.3f}", f"{t['base_mm']:.3f}", f"{t['markers_mm']:.3f}", f"{t['angles_deg']:.2f}",
                 f"{t['rik_deg']:.2f}", f"{t['curves_deg']:.2f}", "-" if math.isnan(t["z_a"]) else f"{t['z_a']:.2f}", f"{t['seconds']:.2f}"]
                for method, t in table.items()]
        widths = [max(len(r[i]) for r in rows + [header]) for i in range(len(header))]
        print("  ".join(h.ljust(w) for h, w in zip(header, widths)))
        for row in rows:
            print("  ".join(c.ljust(w) for c, w in zip(row, widths)))
        if "thesis" in table:
            print(f"default / thesis on a2-a4: {table['default']['a_mm'] / table['thesis']['a_mm']:.3f}")
        print(f"per-frame bound of the markers-only (RIK) angles: {bound:.2f} deg")


def _glove_sessions():
    import importlib.util

    spec = importlib.util.spec_from_file_location("glove_sessions", Path(__file__).with_name("glove_sessions.py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("glove_sessions", module)   # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def run_independent(seeds: int, noises=(0.3e-3,), patterns=None, frames: int = 1800) -> dict:
    """Bias and coverage per parameter on the independent sessions (see the module docstring)."""
    glove = _glove_sessions()
    results = {}
    for noise in noises:
        for pattern in patterns or glove.PATTERNS:
            errors, stds, thesis, seconds = [], [], [], []
            for seed in range(seeds):
                s = glove.glove_session(seed, pattern=pattern, noise=noise, frames=frames)
                start = time.perf_counter()
                cal = calibrate_hand(s.session, HandOptions(), capture=s.capture)
                seconds.append(time.perf_counter() - start)
                old = calibrate_hand(s.session, HandOptions(method="thesis"), capture=s.capture)
                for fc, ft in zip(cal.fingers, old.fingers):
                    errors.append(fc.finger.lengths - s.lengths[fc.spec.name])
                    stds.append(fc.std["lengths"])
                    thesis.append(ft.finger.lengths - s.lengths[ft.spec.name])
            e, sd, t = np.array(errors), np.array(stds), np.array(thesis)
            covered = (np.abs(e) <= 1.96 * sd).mean(axis=0)
            n = len(e)
            band = 1.96 * math.sqrt(0.95 * 0.05 / n)
            results[f"{pattern}, {noise * 1e3:.1f} mm"] = {
                "fingers": n, "seconds": float(np.mean(seconds)),
                "bias_mm": (e.mean(axis=0) * 1e3).tolist(), "bias_se_mm": (e.std(axis=0) / math.sqrt(n) * 1e3).tolist(),
                "bias_over_std": (e.mean(axis=0) / sd.mean(axis=0)).tolist(), "std_mm": (sd.mean(axis=0) * 1e3).tolist(),
                "coverage": covered.tolist(), "band": [0.95 - band, 0.95 + band],
                "worst_mm": (np.abs(e).max(axis=0) * 1e3).tolist(),
                "thesis_rms_mm": (np.sqrt((t ** 2).mean(axis=0)) * 1e3).tolist()}
    return results


def _print_independent(results: dict) -> None:
    print("independent glove sessions (bench/glove_sessions.py): per parameter a2 / a3 / a4")
    header = ["pattern, noise", "fingers", "bias [mm]", "bias/std", "std [mm]", "coverage 95%", "worst [mm]",
              "thesis RMS [mm]", "s/session"]
    rows = []
    for name, r in results.items():
        triple = lambda values, f: " / ".join(format(v, f) for v in values)  # noqa: E731
        rows.append([name, str(r["fingers"]),
                     " / ".join(f"{b:+.3f}±{se:.3f}" for b, se in zip(r["bias_mm"], r["bias_se_mm"])),
                     triple(r["bias_over_std"], "+.2f"), triple(r["std_mm"], ".3f"),
                     triple(r["coverage"], ".2f") + f" (band {r['band'][0]:.2f}-{r['band'][1]:.2f})",
                     triple(r["worst_mm"], ".3f"), triple(r["thesis_rms_mm"], ".2f"), f"{r['seconds']:.2f}"])
    widths = [max(len(row[i]) for row in rows + [header]) for i in range(len(header))]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)))
    for row in rows:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="one short scenario, one seed (for the tests)")
    parser.add_argument("--seeds", type=int, default=8, help="seeds per scenario (default 8)")
    parser.add_argument("--json", type=Path, help="also write the tables as JSON")
    parser.add_argument("--independent", action="store_true",
                        help="bias and coverage per parameter on bench/glove_sessions.py's sessions")
    parser.add_argument("--noise", type=float, nargs="+", default=[0.3], help="marker noise(s) for --independent, mm")
    parser.add_argument("--methods", nargs="+", choices=tuple(METHODS), default=tuple(METHODS),
                        help="the methods to run (default all; 'default' must be among them)")
    args = parser.parse_args(argv)
    if "default" not in args.methods:
        parser.error("--methods: 'default' must be among them (the tables are the default's)")
    if args.independent:
        frames = 600 if args.quick else 1800
        results = run_independent(1 if args.quick else args.seeds, tuple(v * 1e-3 for v in args.noise),
                                  patterns=("together",) if args.quick else None, frames=frames)
        _print_independent(results)
        if args.json:
            args.json.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
        return 0
    scenarios = QUICK if args.quick else tuple(SCENARIOS)
    results = run(scenarios, 1 if args.quick else args.seeds, args.methods)
    _print(results)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Speed of ``calibrate hand`` on the issue's hardest session (issue 28: at most 5 s on an idle 2-core machine).

The session: ``calibrate simulate hand --frames 1800 --motion together --occlusions 3 --seed S``
(all flexion joints of every finger at once, each at its own rate, three occlusion bursts per
finger marker, the glove sensors, the wrist drifting). Per seed:

- the whole command, ``python -m calibrate hand SESSION -o OUT --quiet``, in a new process: wall
  and CPU time (the child's user + system), the median of ``--repeat`` runs, after one untimed run
  (modules byte-compiled, the file in the page cache);
- the process start and the imports the command needs (``python -c 'import cli, calibrate.hand.outputs'``);
- in this process, the stages as the progress messages delimit them: the BLAS limit (it imports
  scipy.linalg), reading and cleaning the capture, the five finger fits, the whole-hand fit with
  everything after it; then the output texts (hand.json, hand.urdf, dh.md, report.html) and their
  writing. Wall and CPU time, the median of ``--repeat`` runs.

The load average is printed with every table: the machine is shared, and the CPU time is the
figure a busy machine inflates least. No number here is asserted by a test.

    python bench/hand_speed.py                     # seeds 0-2, 3 repeats
    python bench/hand_speed.py --seeds 0 --repeat 5
    python bench/hand_speed.py --json out.json
    python bench/hand_speed.py --seeds 0 --repeat 1 --frames 300   # a quick run (the tests')
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TARGET = 5.0   #: the issue's limit for the whole command on an idle 2-core machine, s
REPO = Path(__file__).resolve().parents[1]


def _cpu(who=resource.RUSAGE_SELF) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


def _load() -> str:
    return "load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def _env() -> dict:
    # as an installed tool runs: its modules byte-compiled (the untimed first run writes them)
    return {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}


def _child(args, repeat: int) -> tuple[float, float]:
    """Median wall and CPU time of a new process running ``args`` (after one untimed run)."""
    walls, cpus = [], []
    for k in range(-1, repeat):
        start, cpu = time.perf_counter(), _cpu(resource.RUSAGE_CHILDREN)
        done = subprocess.run(args, capture_output=True, text=True, env=_env(), cwd=REPO)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(map(str, args))} failed: {done.stderr.strip()}")
        if k >= 0:
            walls.append(time.perf_counter() - start)
            cpus.append(_cpu(resource.RUSAGE_CHILDREN) - cpu)
    return float(np.median(walls)), float(np.median(cpus))


def session(folder: Path, seed: int, frames: int = 1800) -> Path:
    done = subprocess.run([sys.executable, "-m", "calibrate", "simulate", "hand", "-o", str(folder), "--frames", str(frames),
                           "--motion", "together", "--occlusions", "3", "--seed", str(seed), "--quiet"],
                          capture_output=True, text=True, cwd=REPO)
    if done.returncode != 0:
        raise RuntimeError(done.stderr.strip())
    return folder


_STAGES = (("BLAS limit (imports scipy.linalg)", "reading "), ("read and clean the capture", "fitting finger"),
           ("finger fits (5, side by side on the cores)", "fitting the whole hand"), ("whole-hand fit and what follows it", None))


def stages(folder: Path, repeat: int) -> dict:
    """Median wall and CPU time of each stage in this process (see the module docstring)."""
    from calibrate.hand.outputs import hand_output_texts, write_hand_outputs
    from calibrate.hand.pipeline import HandOptions, calibrate_hand
    from calibrate.io.session import load_hand_session

    loaded = load_hand_session(folder)
    rows: dict[str, list] = {name: [] for name, _ in _STAGES}
    rows |= {"calibrate_hand, all stages": [], "output texts (hand.json encoded once, urdf, dh.md, report)": [],
             "outputs written (atomic folder)": []}
    calibration = None
    for _ in range(repeat):
        marks = []
        start = (time.perf_counter(), _cpu())
        calibration = calibrate_hand(loaded, HandOptions(), progress=lambda m: marks.append((m, time.perf_counter(), _cpu())))
        end = (time.perf_counter(), _cpu())
        bounds = [start] + [next((t, c) for m, t, c in marks if m.startswith(prefix)) for _, prefix in _STAGES[:-1]] + [end]
        for (name, _), t0, t1 in zip(_STAGES, bounds, bounds[1:]):
            rows[name].append((t1[0] - t0[0], t1[1] - t0[1]))
        rows["calibrate_hand, all stages"].append((end[0] - start[0], end[1] - start[1]))
        t0 = (time.perf_counter(), _cpu())
        hand_output_texts(calibration)
        t1 = (time.perf_counter(), _cpu())
        rows["output texts (hand.json encoded once, urdf, dh.md, report)"].append((t1[0] - t0[0], t1[1] - t0[1]))
        with tempfile.TemporaryDirectory() as out:
            t0 = (time.perf_counter(), _cpu())
            write_hand_outputs(calibration, Path(out, "hand"))
            t1 = (time.perf_counter(), _cpu())
        rows["outputs written (atomic folder)"].append((t1[0] - t0[0], t1[1] - t0[1]))
    table = {name: tuple(float(v) for v in np.median(np.array(values), axis=0)) for name, values in rows.items()}
    table["(iterations of the whole-hand fit)"] = (float(calibration.iterations), float("nan"))
    return table


def run(seeds, repeat: int, frames: int = 1800) -> dict:
    results = {}
    with tempfile.TemporaryDirectory() as root:
        for seed in seeds:
            folder = session(Path(root, f"session{seed}"), seed, frames)
            table = {"load before": _load()}
            table |= stages(folder, repeat)
            table["process start and imports (python -c 'import cli, calibrate.hand.outputs')"] = _child(
                [sys.executable, "-c", "import cli, calibrate.hand.outputs"], repeat)
            table["whole command: calibrate hand SESSION -o OUT (a new process)"] = _child(
                [sys.executable, "-m", "calibrate", "hand", str(folder), "-o", str(Path(root, f"out{seed}")), "--quiet"], repeat)
            table["load after"] = _load()
            table["frames"] = frames
            results[f"seed {seed}"] = table
    return results


def _print(results: dict) -> None:
    for name, table in results.items():
        print(f"\n{name}: {table['frames']} frames, --motion together --occlusions 3 ({table['load before']}; after: {table['load after']})")
        print("| stage | wall [s] | CPU [s] |\n|---|---|---|")
        for key, value in table.items():
            if key.startswith("load") or key == "frames":
                continue
            wall, cpu = value
            if key.startswith("("):
                print(f"| {key} | {wall:.0f} | |")
            else:
                print(f"| {key} | {wall:.2f} | {cpu:.2f} |")
        wall, cpu = table["whole command: calibrate hand SESSION -o OUT (a new process)"]
        print(f"whole command {wall:.2f} s wall, {cpu:.2f} s CPU; target {TARGET:.0f} s on an idle 2-core machine: "
              f"{'met' if wall <= TARGET else 'not met'} by wall time at this load, "
              f"{'met' if cpu <= TARGET else 'not met'} by CPU time")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--frames", type=int, default=1800, help="frames of the session (the issue's: 1800)")
    parser.add_argument("--json", type=Path, help="also write the tables as JSON")
    args = parser.parse_args(argv)
    results = run(args.seeds, max(args.repeat, 1), args.frames)
    _print(results)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())

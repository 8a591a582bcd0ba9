"""Speed and scale of `calibrate arm`.

1. Stages of ``calibrate arm`` on the issue's session (UR5, 6 sweeps x 3000 frames x 11 moving
   markers, C3D files on disk): the in-process read first (the floor no calibration can beat,
   cold and warm file cache), the isolated reader, each stage of the calibration as its
   progress messages delimit it, the output texts and the report, the whole command in a new
   process; wall and CPU time, the median of ``--repeat`` runs; the ratios to the warm read that
   the issue sets as targets. Then a glove session (1800 frames x 5 fingers).
2. Scaling: in-memory UR5 sessions whose total samples (frames x moving markers, summed over the
   sweeps) run from 1e4 to 1e7, each simulated and calibrated in a process of its own; the
   calibration's wall and CPU time, time per sample, the fitted exponent of time vs samples, that
   process's peak memory and the simulator's share of it.
3. Batch: many simulated sessions calibrated by worker processes (--jobs); robots per hour.

    python bench/speed.py            # full run (1e7 samples needs several GB and minutes)
    python bench/speed.py --quick    # about a minute
    python bench/speed.py --json out.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from calibrate.arm.outputs import write_arm_outputs
from calibrate.arm.pipeline import calibrate_arm
from calibrate.io.c3d import read_c3d
from calibrate.io.reader import read_captures
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import load_model
from calibrate.parallel import set_workers, workers
from calibrate.simulate.arm import ArmSimulationOptions, simulate_arm, write_arm_session

REPO = Path(__file__).resolve().parents[1]
UR5_HOME = np.radians([20.0, -70.0, 80.0, -100.0, -90.0, 30.0])


def _cpu() -> float:
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _evict(paths) -> bool:
    """Drop ``paths`` from the page cache (the next read is cold); False where the system cannot."""
    try:
        for path in paths:
            with open(path, "rb") as handle:
                os.fsync(handle.fileno())           # dirty pages (a file just written) are not dropped
                os.posix_fadvise(handle.fileno(), 0, 0, os.POSIX_FADV_DONTNEED)
    except (AttributeError, OSError):
        return False
    return True


def _timed(function, repeat: int):
    """(median wall, median CPU, result of the last call) over ``repeat`` calls."""
    walls, cpus, result = [], [], None
    for _ in range(repeat):
        start, cpu = time.perf_counter(), _cpu()
        result = function()
        walls.append(time.perf_counter() - start)
        cpus.append(_cpu() - cpu)
    return float(np.median(walls)), float(np.median(cpus)), result


#: the stage rows, in order, each with the progress message of calibrate_arm that starts it
_MARKS = (("cleaning, motion, marker assignment to links", "cleaning"),
          ("per-sweep axis fits (+ contradiction checks)", "fitting"),
          ("closed form: DH rows, tool point", "closed form"),
          ("session-wide refinement (+ assumption tests)", "refining"),
          ("residuals, verdict, validation, plot data", "residuals"))


def stages(session_dir: Path, repeat: int = 3) -> dict:
    """Wall and CPU time (median of ``repeat`` runs) of each stage of ``calibrate arm`` on a session.

    The in-process read (the floor) is timed first: once cold (the files dropped from the page
    cache first) and warm. Every other row reads warm files.
    """
    from calibrate.arm.outputs import arm_output_texts
    from calibrate.arm.report import report_texts

    session = load_arm_session(session_dir)
    paths = [sweep.capture for sweep in session.sweeps]
    out = {}
    cold = _evict(paths)
    start, cpu = time.perf_counter(), _cpu()
    for path in paths:
        read_c3d(path, isolate=False)
    out["read, ezc3d in-process, " + ("cold cache" if cold else "cache state unknown")] = (
        time.perf_counter() - start, _cpu() - cpu)
    # the floor is the fastest of several reads (on this machine one read in three took 1.5 times as long):
    # a slow read in the denominator would make every ratio look better than it is
    walls, cpus = [], []
    for _ in range(max(repeat, 5)):
        start, cpu = time.perf_counter(), _cpu()
        for path in paths:
            read_c3d(path, isolate=False)
        walls.append(time.perf_counter() - start)
        cpus.append(_cpu() - cpu)
    out["read, ezc3d in-process, warm cache (the floor: the fastest of 5)"] = (min(walls), min(cpus))
    wall, cpu, captures = _timed(lambda: {c.name: c for c in read_captures(paths)}, repeat)
    out["read, isolated reader (warm)"] = (wall, cpu)
    calibrate_arm(session, captures=captures)      # untimed: the first calibration of a process pays its pages
    rows = {name: [] for name, _ in _MARKS}
    totals = []
    calibration = None
    for _ in range(repeat):
        marks = []
        start, cpu = time.perf_counter(), _cpu()
        calibration = calibrate_arm(session, captures=captures,
                                    progress=lambda m: marks.append((m, time.perf_counter())))
        end = time.perf_counter()
        totals.append((end - start, _cpu() - cpu))
        times = [next(t for m, t in marks if m.startswith(prefix)) for _, prefix in _MARKS] + [end]
        for (name, _), t0, t1 in zip(_MARKS, times, times[1:]):
            rows[name].append(t1 - t0)
    for name, values in rows.items():
        out[name] = (float(np.median(values)), None)
    out[f"calibration, all stages (captures in memory), up to {workers()} threads"] = (
        float(np.median([t[0] for t in totals])), float(np.median([t[1] for t in totals])))
    set_workers(1)                   # what one thread does (a batch worker's case)
    try:
        wall, cpu, _ = _timed(lambda: calibrate_arm(session, captures=captures), repeat)
    finally:
        set_workers(None)
    out["calibration, all stages, one thread"] = (wall, cpu)
    texts = arm_output_texts(calibration)
    document = json.loads(texts["calibration.json"])
    wall, cpu, _ = _timed(lambda: arm_output_texts(calibration), repeat)
    report_wall, report_cpu, _ = _timed(lambda: report_texts(document), repeat)
    out["output texts except the report (json, tables, urdf, exports)"] = (wall - report_wall, cpu - report_cpu)
    out["report (report.html with its pictures, report.json)"] = (report_wall, report_cpu)
    with tempfile.TemporaryDirectory() as folder:
        wall, cpu, _ = _timed(lambda: write_arm_outputs(calibration, Path(folder, "out")), repeat)
    out["all outputs written (atomic folder)"] = (wall, cpu)
    walls, cpus = [], []
    # as an installed tool runs: its modules byte-compiled (pip compiles them at install; an untimed
    # first run writes them here, whatever PYTHONDONTWRITEBYTECODE this shell has)
    compiled = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
    with tempfile.TemporaryDirectory() as folder:
        for k in range(-1, repeat):
            start, cpu = time.perf_counter(), _cpu()
            done = subprocess.run([sys.executable, "-m", "calibrate", "arm", str(session_dir), "-o",
                                   str(Path(folder, f"out{k}")), "--quiet"], capture_output=True, text=True, env=compiled)
            if k < 0:
                continue
            walls.append(time.perf_counter() - start)
            cpus.append(_cpu() - cpu)                # the child's CPU time (and its reader's)
            if done.returncode != 0:
                raise RuntimeError(f"calibrate arm failed: {done.stderr.strip()}")
        wall, cpu, _ = _timed(lambda: subprocess.run([sys.executable, "-c", "import cli, calibrate.arm.outputs"],
                                                     check=True, env=compiled), repeat)
    out["process start and imports (python -c 'import cli, ...')"] = (wall, cpu)
    out["whole command: calibrate arm SESSION -o OUT (a new process)"] = (float(np.median(walls)),
                                                                           float(np.median(cpus)))
    return out


def targets(rows: dict) -> dict:
    """The issue's ratios to the warm in-process read: whole command <= 6, computation <= 3.

    By wall time (the issue's measure) and by CPU time (what a shared machine does not inflate).
    """
    floor, floor_cpu = next(value for key, value in rows.items() if key.startswith("read, ezc3d in-process, warm"))
    whole, whole_cpu = rows["whole command: calibrate arm SESSION -o OUT (a new process)"]
    compute, compute_cpu = next(value for key, value in rows.items() if key.startswith("calibration, all stages (captures"))
    return {"floor_seconds": floor, "whole_over_read": whole / floor, "compute_over_read": compute / floor,
            "floor_cpu_seconds": floor_cpu, "whole_over_read_cpu": whole_cpu / floor_cpu,
            "compute_over_read_cpu": compute_cpu / floor_cpu, "whole_target": 6.0, "compute_target": 3.0,
            "whole_met": whole / floor <= 6.0, "compute_met": compute / floor <= 3.0}


def arm_session(folder: Path, frames: int = 3000) -> Path:
    """The issue's session: UR5, 6 sweeps x ``frames`` frames, 11 moving markers (2 on each of links 1-5, 1 on link 6).

    No TCP marker: with 2 markers per link and a TCP marker on the last link (11 markers too), the
    TCP marker sits about 2 mm from axis 6, the only marker sweep 6 moves, and that sweep's angles
    are barely determined (the pipeline warns, the verdict says suspect, the refinement converges
    slowly); that is a bad session, not the one to time.
    """
    sim = simulate_arm(load_model("ur5"), np.random.default_rng(0), robot="ur5", home=UR5_HOME,
                       options=ArmSimulationOptions(noise=0.3e-3, frames=frames, markers_per_link=2,
                                                    last_link_markers=1, tcp_marker=False))
    return write_arm_session(sim, folder)


def glove(frames: int = 1800, seed: int = 0) -> dict:
    """Wall and CPU time of calibrate_hand on a simulated glove session (capture in memory)."""
    from calibrate.hand.model import load_hand
    from calibrate.hand.pipeline import calibrate_hand
    from calibrate.simulate.hand import HandSimulationOptions, session_of, simulate_hand

    sim = simulate_hand(load_hand(), np.random.default_rng(seed), HandSimulationOptions(frames=frames), seed=seed)
    start, cpu = time.perf_counter(), _cpu()
    calibrate_hand(session_of(sim), capture=sim.capture)
    return {"frames": frames, "fingers": len(sim.hand.fingers), "seconds": time.perf_counter() - start,
            "cpu_seconds": _cpu() - cpu, "omp_num_threads": os.environ.get("OMP_NUM_THREADS", "unset")}


def _session(frames: int, markers_per_link: int, seed: int = 0):
    sim = simulate_arm(load_model("ur5"), np.random.default_rng(seed), robot="ur5", home=UR5_HOME,
                       options=ArmSimulationOptions(noise=0.3e-3, frames=frames, markers_per_link=markers_per_link))
    return sim


def _samples(sim) -> int:
    total = 0
    for j in range(sim.true_chain.n_joints):
        moving = sum(1 for link in sim.marker_links.values() if link > j)
        total += moving * sim.options.frames
    return total


def _rss_mb() -> float:
    """This process's resident set now, MB (Linux; NaN elsewhere)."""
    try:
        return int(Path("/proc/self/statm").read_text().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20
    except (OSError, ValueError, IndexError):
        return float("nan")


def _peak_mb() -> float:
    """This process's peak resident set so far, MB (ru_maxrss is KB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def scaling_point(target: float) -> dict:
    """One scaling point, in this process (run it in a fresh one: ``--scaling-point``, see :func:`scaling`).

    Simulates a session of about ``target`` samples, then calibrates it (captures in memory).
    Peak memory is this process's: ``sim_peak_mb`` after the simulation (the simulator's own
    footprint), ``sim_rss_mb`` what stays resident of it, ``peak_rss_mb`` at the end, so the
    calibration adds ``peak_rss_mb - sim_rss_mb`` at most.
    """
    markers = 2 if target <= 1e6 else 3
    per_frame = markers * 21 + 6  # moving markers summed over the 6 sweeps (+TCP in each)
    frames = max(20, int(round(target / per_frame)))
    sim = _session(frames, markers)
    sim_peak, sim_rss = _peak_mb(), _rss_mb()
    with tempfile.TemporaryDirectory() as folder:
        write_arm_session(sim, folder) if frames <= 65535 else _write_session_toml_only(sim, folder)
        session = load_arm_session(folder)
        start, cpu = time.perf_counter(), time.process_time()
        calibrate_arm(session, captures=sim.captures)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    samples = _samples(sim)
    return {"samples": samples, "frames_per_sweep": frames, "markers_per_link": markers, "seconds": wall,
            "cpu_seconds": cpu, "us_per_sample": wall / samples * 1e6, "sim_peak_mb": sim_peak, "sim_rss_mb": sim_rss,
            "peak_rss_mb": _peak_mb(), "omp_num_threads": os.environ.get("OMP_NUM_THREADS", "unset")}


def scaling(targets) -> list[dict]:
    """Compute time and peak memory of calibrate_arm (captures in memory) against total samples.

    Each point runs in a child process of its own (:func:`scaling_point`), so its peak memory is
    its own, not the bench's earlier stages'; its time is the calibration's alone (CPU: that child's
    ``process_time`` over the calibration).
    """
    rows = []
    for target in targets:
        done = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--scaling-point", repr(float(target))],
                              capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"scaling point {target:g} failed: {done.stderr.strip()}")
        rows.append(json.loads(done.stdout.strip().splitlines()[-1]))
    if len(rows) >= 2:
        slope = np.polyfit(np.log([r["samples"] for r in rows]), np.log([r["seconds"] for r in rows]), 1)[0]
        cpu_slope = np.polyfit(np.log([r["samples"] for r in rows]), np.log([r["cpu_seconds"] for r in rows]), 1)[0]
        for r in rows:
            r["fitted_exponent"] = float(slope)
            r["fitted_exponent_cpu"] = float(cpu_slope)
    return rows


def _write_session_toml_only(sim, folder):
    """Sessions too long for one C3D file: session.toml plus tiny stand-in files (captures stay in memory)."""
    from calibrate.io.c3d import write_c3d
    from calibrate.io.capture import Capture
    from calibrate.io.session import session_toml_text

    sweeps = [(j + 1, sim.sweep_file(j), math.degrees(sim.sweep_ends[j])) for j in range(sim.true_chain.n_joints)]
    Path(folder, "session.toml").write_text(session_toml_text(robot=sim.robot, home=np.degrees(sim.home), sweeps=sweeps,
                                                              tcp_marker="TCP"))
    for j in range(sim.true_chain.n_joints):
        write_c3d(Capture(labels=("X",), positions=np.ones((2, 1, 3)), rate=100.0), Path(folder, sim.sweep_file(j)))


def _calibrate_one(folder: str) -> float:
    start = time.perf_counter()
    calibration = calibrate_arm(load_arm_session(folder))
    with tempfile.TemporaryDirectory() as out:
        write_arm_outputs(calibration, out)
    return time.perf_counter() - start


def batch(count: int, jobs: int) -> dict:
    """Calibrate ``count`` simulated sessions (500 frames, files on disk) with ``jobs`` processes."""
    with tempfile.TemporaryDirectory() as root:
        folders = []
        for seed in range(count):
            folder = Path(root, f"robot{seed:03d}")
            write_arm_session(_session(500, 2, seed), folder)
            folders.append(str(folder))
        start = time.perf_counter()
        # as calibrate_sessions does: the worker processes use the cores, each calibrates on one thread
        with ProcessPoolExecutor(max_workers=jobs, initializer=set_workers, initargs=(1,)) as pool:
            seconds = list(pool.map(_calibrate_one, folders))
        wall = time.perf_counter() - start
    return {"robots": count, "jobs": jobs, "wall_seconds": wall, "robots_per_hour": count / wall * 3600,
            "mean_seconds_per_robot": float(np.mean(seconds))}


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.1f} / {five:.1f} / {fifteen:.1f} (1 / 5 / 15 min) on {os.cpu_count()} cores"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="small scaling range and batch, one repeat (about a minute)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes for the batch")
    parser.add_argument("--max-samples", type=float, default=1e7, help="largest scaling point (default 1e7)")
    parser.add_argument("--robots", type=int, default=40, help="sessions in the batch (default 40)")
    parser.add_argument("--repeat", type=int, help="runs per stage row, the median shown (default 3, --quick 1)")
    parser.add_argument("--json", type=Path, help="also write the results as JSON")
    parser.add_argument("--scaling-point", type=float, metavar="SAMPLES",
                        help="only one scaling point, in this process: print its row as JSON (what scaling() runs)")
    args = parser.parse_args(argv)
    if args.scaling_point is not None:
        print(json.dumps(scaling_point(args.scaling_point)))
        return 0
    repeat = args.repeat or (1 if args.quick else 3)
    results = {"machine": {"cores": os.cpu_count(), "load_before": _load(),
                           "omp_num_threads": os.environ.get("OMP_NUM_THREADS", "unset")}}
    print(f"load average before: {results['machine']['load_before']}")
    with tempfile.TemporaryDirectory() as folder:
        frames = 1000 if args.quick else 3000
        session = arm_session(Path(folder, "ur5"), frames)
        results["stages"] = stages(session, repeat)
        results["stages_session"] = {"robot": "ur5", "sweeps": 6, "frames_per_sweep": frames, "moving_markers": 11}
    results["targets"] = targets(results["stages"])
    print(f"\nstages of calibrate arm, UR5 6 sweeps x {frames} frames x 11 moving markers, files on disk "
          f"(median of {repeat})")
    print(f"{'stage':<64}{'wall s':>9}{'cpu s':>9}")
    for name, (wall, cpu) in results["stages"].items():
        print(f"{name:<64}{wall:>9.3f}{'' if cpu is None else f'{cpu:9.3f}'}")
    parts = [wall for name, (wall, _) in results["stages"].items() if name in dict(_MARKS)]
    whole = next(wall for name, (wall, _) in results["stages"].items() if name.startswith("calibration, all stages (captures"))
    results["stages_partition"] = sum(parts) / whole if whole > 0 else None
    # the stage rows partition the calibration (each timed from its own start to the next one's): their medians sum
    # to the median whole within a few % on a quiet machine; a timing check, so here and not in the test suite
    if results["stages_partition"] is not None:
        share = results["stages_partition"]
        print(f"the stage rows sum to {100 * share:.1f} % of the whole calibration"
              + ("" if abs(share - 1.0) < 0.05 else " (more than 5 % off: the machine was busy, or a stage is untimed)"))
    t = results["targets"]
    print(f"whole command / warm read: {t['whole_over_read']:.1f} (target <= 6: {'met' if t['whole_met'] else 'not met'}); "
          f"computation / warm read: {t['compute_over_read']:.1f} (target <= 3: {'met' if t['compute_met'] else 'not met'})")
    print(f"by CPU time: whole command / read {t['whole_over_read_cpu']:.1f}, computation / read "
          f"{t['compute_over_read_cpu']:.1f}")
    results["glove"] = glove(600 if args.quick else 1800)
    g = results["glove"]
    print(f"\nglove session, {g['frames']} frames x {g['fingers']} fingers (capture in memory, OMP_NUM_THREADS="
          f"{g['omp_num_threads']}): {g['seconds']:.1f} s wall, {g['cpu_seconds']:.1f} s CPU (target <= 10 s at 1800)")
    targets_ = [1e4, 1e5] if args.quick else [t for t in (1e4, 1e5, 1e6, 1e7) if t <= args.max_samples]
    results["scaling"] = scaling(targets_)
    print("\nscaling (UR5, captures in memory)")
    print("(each point in its own process: peak MB is that process's, the simulator's own peak beside it)")
    print(f"{'samples':>10}{'frames/sweep':>14}{'wall s':>9}{'cpu s':>9}{'us/sample':>11}{'sim peak MB':>13}"
          f"{'peak MB':>9}")
    for r in results["scaling"]:
        print(f"{r['samples']:>10}{r['frames_per_sweep']:>14}{r['seconds']:>9.2f}{r['cpu_seconds']:>9.2f}"
              f"{r['us_per_sample']:>11.3f}{r['sim_peak_mb']:>13.0f}{r['peak_rss_mb']:>9.0f}")
    if results["scaling"] and "fitted_exponent" in results["scaling"][0]:
        print(f"fitted exponent of time vs samples: {results['scaling'][0]['fitted_exponent']:.2f} wall, "
              f"{results['scaling'][0]['fitted_exponent_cpu']:.2f} CPU (1 is linear)")
    count = 4 if args.quick else args.robots
    results["batch"] = batch(count, args.jobs)
    b = results["batch"]
    print(f"\nbatch: {b['robots']} robots with {b['jobs']} jobs in {b['wall_seconds']:.1f} s: "
          f"{b['robots_per_hour']:.0f} robots per hour ({b['mean_seconds_per_robot']:.2f} s each in a worker)")
    results["machine"]["load_after"] = _load()
    print(f"load average after: {results['machine']['load_after']}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

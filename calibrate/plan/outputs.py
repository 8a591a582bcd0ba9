"""A plan's folder: ``session.toml`` (the sweeps to follow), ``markers.csv`` (where to put the markers) and
``plan.json`` (the prediction), and simulating a plan's session with known truth (issue 25)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..documents import JSON_LIMIT, loads_json
from ..errors import InternalError, SessionError
from ..io.files import atomic_directory
from ..io.session import session_toml_text
from ..kinematics.chain import REVOLUTE
from ..paths import read_text
from .optimise import MAX_PASSES, RANGES
from .poses import POSE_SELECTION
from .predict import KEYS

PLAN_FORMAT = 1
CRITERION = ("predicted RMS over the working poses of the TCP standard deviation (sqrt of the trace of its "
             "Cramér-Rao covariance from the session model's Fisher information at the nominal robot)")


def _reading(chain, j, value) -> float:
    return round(math.degrees(value), 9) if chain.joints[j].kind == REVOLUTE else round(float(value), 12)


def _si(chain, j, value) -> float:
    """A reading of joint ``j`` as plan.json gives it (deg; m) in SI."""
    return math.radians(value) if chain.joints[j].kind == REVOLUTE else float(value)


def _std_table(geo, prediction) -> list:
    out = []
    for j, row in enumerate(prediction.row_std):
        out.append({key: (None if row[key] is None else (row[key] * 1e3 if key in ("a", "d") else math.degrees(row[key])))
                    for key in KEYS} | {"joint": geo.nominal.joints[j].name})
    return out


def plan_document(result) -> dict:
    geo, plan, cell = result.geo, result.plan, result.cell
    chain = geo.nominal
    tcp, naive = result.prediction.tcp_rms_std, result.naive_prediction.tcp_rms_std
    document = {
        "format": PLAN_FORMAT, "robot": result.robot, "criterion": CRITERION,
        "optimiser": f"greedy exchange (markers per link, sweep ranges {list(RANGES)}, frames split), "
                     f"at most {MAX_PASSES} passes from the naive plan",
        "units": {"length": "mm", "angle": "deg", "prismatic readings": "m"},
        "noise_mm": cell.noise * 1e3, "readings": cell.readings,
        "budget": {"frames": cell.frames, "rate_hz": cell.rate, "frames_used": int(sum(plan.frames)),
                   "seconds_used": sum(plan.frames) / cell.rate},
        "field_of_view_mm": None if cell.field_of_view is None else [(v * 1e3).tolist() for v in cell.field_of_view],
        "home": [_reading(chain, j, v) for j, v in enumerate(geo.home)],
        "sweeps": [{"joint": j + 1, "start": _reading(chain, j, plan.start(geo, j)), "end": _reading(chain, j, end),
                    "frames": f} for j, (end, f) in enumerate(zip(plan.ends, plan.frames))],
        "markers": [{"label": label, "link": link, "position_mm": (geo.from_link_dh(link, point) * 1e3).tolist(),
                     "dh_position_m": list(point)} for label, link, point in plan.markers],
        "working_poses": len(cell.working),
        "poses": {"count": len(plan.poses), "candidates": 0 if cell.pose_candidates is None else len(cell.pose_candidates),
                  "selection": POSE_SELECTION,
                  "readings": [[_reading(chain, j, v) for j, v in enumerate(q)] for q in plan.poses]},
        "predicted": {"tcp_rms_std_mm": tcp * 1e3, "dh_std": _std_table(geo, result.prediction),
                      "without_poses_tcp_rms_std_mm": (tcp if result.without_poses is None
                                                       else result.without_poses.tcp_rms_std) * 1e3},
        "naive": {"description": "every sweep over its whole range, equal frames, 3 markers per link by farthest-point "
                                 "selection" + (", the first poses.candidates drawn as its static poses (random poses)"
                                                if plan.poses else ""),
                  "tcp_rms_std_mm": naive * 1e3, "factor": naive / tcp},
        "search": {"evaluations": result.evaluations, "cpu_seconds": result.seconds},
    }
    _finite(document)
    return document


def _finite(value, where="plan.json") -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise InternalError(f"{where}: a non-finite number reached the plan")
    if isinstance(value, dict):
        for key, item in value.items():
            _finite(item, f"{where}.{key}")
    elif isinstance(value, list):
        for item in value:
            _finite(item, where)


def write_plan(result, directory) -> Path:
    """Write ``session.toml``, ``markers.csv`` and ``plan.json`` into ``directory`` (atomically)."""
    document = plan_document(result)
    chain = result.geo.nominal
    sweeps = [{"joint": s["joint"], "capture": f"joint{s['joint']}.c3d", "start": s["start"], "end": s["end"]}
              for s in document["sweeps"]]
    comment = (f"Planned by calibrate plan: record each sweep from start to end in the frames plan.json gives "
               f"({', '.join(str(s['frames']) for s in document['sweeps'])} at {result.cell.rate:g} Hz);\n"
               f"markers as markers.csv places them; predicted TCP std {document['predicted']['tcp_rms_std_mm']:.4f} mm.")
    poses = None
    if document["poses"]["count"]:
        from ..simulate.arm import POSES_FILE

        by_link: dict[int, list[str]] = {}
        for m in document["markers"]:
            by_link.setdefault(m["link"], []).append(m["label"])
        by_link.setdefault(chain.n_joints, []).append("TCP")
        poses = [{"capture": POSES_FILE, "readings": document["poses"]["readings"],
                  "markers": {f"link{k}": v for k, v in sorted(by_link.items())}}]
        comment += f"\nthen the {document['poses']['count']} static poses of [[poses]], one frame each, in order."
    text = session_toml_text(robot=result.robot, home=document["home"], sweeps=sweeps, tcp_marker="TCP", comment=comment,
                             poses=poses)
    lines = ["label,link,x_mm,y_mm,z_mm,frame"]
    lines += [f"{m['label']},{m['link']},{m['position_mm'][0]:.3f},{m['position_mm'][1]:.3f},{m['position_mm'][2]:.3f},"
              f"link {m['link']} of the robot file" for m in document["markers"]]
    lines.append(f"TCP,{chain.n_joints},,,,the tool point")
    with atomic_directory(directory) as staging:
        (staging / "session.toml").write_text(text, encoding="utf-8")
        (staging / "markers.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
        (staging / "plan.json").write_text(json.dumps(document, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
    return Path(directory)


def read_plan(directory) -> dict:
    path = Path(directory) / "plan.json"
    document = loads_json(read_text(path, error=SessionError, what="a plan.json of calibrate plan", limit=JSON_LIMIT),
                          path, error=SessionError, what="a plan.json of calibrate plan")
    if not isinstance(document, dict) or document.get("format") != PLAN_FORMAT:
        raise SessionError(f"{path}: format: expected {PLAN_FORMAT} (a plan.json of calibrate plan), found "
                           f"{document.get('format') if isinstance(document, dict) else document!r}")
    return document


def simulation_of(document: dict, nominal):
    """(options, home, ends, base) for :func:`calibrate.simulate.arm.simulate_arm` of a plan: its markers, sweeps and
    frames, its noise; the base at the capture frame's origin when the plan has a field of view (its box is in it)."""
    from ..simulate.arm import ArmSimulationOptions

    def si(j, value):
        return _si(nominal, j, value)

    options = ArmSimulationOptions(noise=document["noise_mm"] * 1e-3, readings=document["readings"],
                                   markers=tuple((m["label"], m["link"], tuple(m["dh_position_m"])) for m in document["markers"]),
                                   sweep_frames=tuple(s["frames"] for s in document["sweeps"]),
                                   sweep_starts=tuple(si(s["joint"] - 1, s["start"]) for s in document["sweeps"]))
    home = np.array([si(j, v) for j, v in enumerate(document["home"])])
    ends = np.array([si(s["joint"] - 1, s["end"]) for s in document["sweeps"]])
    base = np.eye(4) if document["field_of_view_mm"] is not None else None
    return options, home, ends, base


def field_of_view(sim, document: dict):
    """The simulated session with the samples outside the plan's field of view missing (none without one)."""
    from dataclasses import replace

    if document["field_of_view_mm"] is None:
        return sim
    low, high = (np.asarray(v) * 1e-3 for v in document["field_of_view_mm"])
    captures = {}
    for name, capture in sim.captures.items():
        positions = capture.positions.copy()
        positions[~((positions >= low) & (positions <= high)).all(axis=2)] = np.nan
        captures[name] = replace(capture, positions=positions)
    return replace(sim, captures=captures)


def summary_lines(result, directory) -> list[str]:
    """What ``calibrate plan`` prints: the sweeps, the markers, the prediction against the naive plan."""
    document = plan_document(result)
    lines = [f"plan for {result.robot}: {document['budget']['frames_used']} frames of {document['budget']['frames']} "
             f"({document['budget']['seconds_used']:.1f} s at {result.cell.rate:g} Hz), noise {document['noise_mm']:g} mm, "
             f"{document['working_poses']} working poses"]
    lines += [f"  sweep joint {s['joint']}: {s['start']:g} -> {s['end']:g}, {s['frames']} frames" for s in document["sweeps"]]
    lines += [f"  marker {m['label']} on link {m['link']}: " + ", ".join(f"{v:.1f}" for v in m["position_mm"]) + " mm"
              for m in document["markers"]]
    lines.append(f"criterion: {CRITERION}")
    random = ", random poses" if document["poses"]["count"] else ""
    lines.append(f"predicted TCP std {document['predicted']['tcp_rms_std_mm']:.4f} mm; naive plan (full-range sweeps, "
                 f"equal frames, 3 markers per link spread{random}) {document['naive']['tcp_rms_std_mm']:.4f} mm: "
                 f"factor {document['naive']['factor']:.2f}")
    if document["poses"]["count"]:
        lines.append(f"static poses: {document['poses']['count']} of {document['poses']['candidates']} candidates; "
                     f"without them the predicted TCP std would be {document['predicted']['without_poses_tcp_rms_std_mm']:.4f} mm")
    lines.append(f"search: {result.evaluations} evaluations, {result.seconds:.1f} s CPU")
    lines.append(f"wrote {Path(directory) / 'session.toml'}, markers.csv, plan.json")
    return lines


def simulate_plan(document: dict, nominal, robot: str, seed: int, options=None):
    """A simulated session of the plan ``document`` (:func:`read_plan`) on a perturbed ``nominal``: the plan's markers,
    sweeps, frames, noise and field of view; ``options`` (default the simulator's) give everything else (placement
    errors, validation poses)."""
    from dataclasses import replace

    from ..simulate.arm import ArmSimulationOptions, simulate_arm, with_static_poses

    planned, home, ends, base = simulation_of(document, nominal)
    options = replace(options or ArmSimulationOptions(), noise=planned.noise, readings=planned.readings,
                      markers=planned.markers, sweep_frames=planned.sweep_frames, sweep_starts=planned.sweep_starts,
                      tcp_marker=True)
    if len(document["sweeps"]) != nominal.n_joints:
        raise SessionError(f"plan.json: sweeps: expected {nominal.n_joints} (one per joint of {robot}), found "
                           f"{len(document['sweeps'])}")
    sim = simulate_arm(nominal, np.random.default_rng(seed), robot=robot, options=options, home=home, sweep_ends=ends,
                       base=base, seed=seed)
    readings = document.get("poses", {}).get("readings", [])
    if readings:
        q = np.array([[_si(nominal, j, v) for j, v in enumerate(pose)] for pose in readings])
        sim = with_static_poses(sim, q, np.random.default_rng([seed, 2]))
    return field_of_view(sim, document)

"""The output folder of ``calibrate arm`` (a contract: scripts read it; see docs/outputs.md).

``calibration.json`` (SI units, ``"format": 1``), ``dh.csv``, ``dh.md``, ``robot.urdf``,
``joint_origins.csv`` (and ``calibration.yaml`` for a Universal Robot), ``report.html`` and
``report.json`` are all made in memory, every number in them checked finite, then written into a
staging folder that replaces the output folder as a whole (see
:func:`calibrate.io.files.atomic_directory`), so a failed run leaves the output folder as it was.
:func:`run_arm` checks the output folder and the names a URDF must hold before the computing,
and keeps other runs out of the folder while it works.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ..io.files import atomic_directory, check_finite, json_text, output_lock, sha256_of
from ..io.session import ArmSession
from ..io.text import fixed, visible
from ..kinematics.geometry import transform
from ..version import __version__
from .crossval import cross_validation_lines
from .document import FORMAT, SCHEMA, read_calibration_document
from .exports import export_texts
from .pipeline import ArmCalibration, ArmOptions, calibrate_arm
from .report import report_texts, spec_lines
from .spec import Spec
from .tables import dh_csv_text, dh_markdown_text
from .urdf import check_urdf_names, keeps_nominal_structure, model_file, robot_urdf_text
from .scale import common_scale
from .verdict import beyond_model


def _spread(std) -> float | None:
    """A standard deviation as calibration.json holds it: null where the fit could not determine it (a singular
    system leaves the extras' spread NaN, and no NaN reaches a file)."""
    return float(std) if math.isfinite(std) else None


def _line_std(fit) -> dict:
    if fit.covariance is None:
        return {"point_m": None, "direction_rad": None}
    variances = np.diag(fit.covariance)
    return {"point_m": np.sqrt(variances[:2]).tolist(), "direction_rad": np.sqrt(variances[2:]).tolist()}


def _coupling_dict(coupling, declared) -> dict:
    """The coupling the calibration used (identified entries at their values) and the one declared (what the
    controller computes with: ``calibrate compensate`` maps the program's readings through it)."""
    out = {"matrix": np.asarray(coupling.matrix).tolist(), "offset": np.asarray(coupling.offset).tolist()}
    if declared is not None:
        out["declared"] = {"matrix": np.asarray(declared.matrix).tolist(), "offset": np.asarray(declared.offset).tolist()}
    return out


def _absolute(source: str) -> str:
    """A nominal model's source as calibration.json keeps it: a file's absolute path (a path relative to the folder
    ``calibrate arm`` ran in could not be found from anywhere else: compensate and validate of a compliance, whose
    masses come from that file, were refused from another folder), else the name as given."""
    path = Path(source)
    return str(path.resolve()) if source and path.is_file() else source


def calibration_dict(cal: ArmCalibration) -> dict:
    """Everything ``calibration.json`` holds (SI units)."""
    session = cal.session
    joints = []
    for k, (row, spread) in enumerate(zip(cal.rows, cal.std)):
        joints.append({"name": row.name, "type": row.kind, "convention": row.convention, "a": row.a, "alpha": row.alpha,
                       "d": row.d, "theta": row.theta, "beta": row.beta, "limits": list(row.limits),
                       "std": spread if spread is not None else {key: None for key in ("a", "alpha", "d", "theta", "beta")},
                       "status": cal.status[k],
                       "construction": cal.dh.kinds[k]})
    axes = []
    for fit, joint in zip(cal.axes, cal.nominal.joints):
        entry = {"joint": fit.joint + 1, "name": joint.name, "type": fit.kind, "direction": fit.direction.tolist(),
                 "point": fit.point.tolist(), "markers": list(fit.markers), "samples": fit.samples,
                 "method": fit.method, "rms_m": fit.rms, "std": _line_std(fit)}
        if fit.kind == "revolute":
            entry["arc_deg"] = math.degrees(fit.arc)
            used = [c.mse for c in fit.circles.values() if c.n_used]    # a marker the fit left out entirely has none
            entry["circle_rms_m"] = float(np.sqrt(np.mean(used))) if used else fit.rms
            entry["radii_m"] = {label: float(r) for label, r in fit.radii.items()}
        else:
            entry["travel_m"] = fit.arc
        axes.append(entry)
    return {
        "format": FORMAT,
        "schema": SCHEMA,
        "software": {"name": "calibrate", "version": __version__},
        "created_utc": datetime.now(timezone.utc).replace(microsecond=0).isoformat(),
        "method": cal.method,
        "units": {"length": "m", "angle": "rad"},
        "robot": {"session_robot": session.robot, "nominal": cal.nominal.name, "nominal_source": _absolute(cal.nominal.source),
                  "joints": cal.nominal.n_joints},
        "home": session.home.tolist(),
        "joint_units": session.joint_units,
        # physical joint values = matrix @ readings + offset (SI); every joint value in this file is physical
        "coupling": None if session.coupling is None else _coupling_dict(session.coupling,
                                                                          getattr(cal, "declared_coupling", None)),
        "gauge": ("frame 0 lies on axis 1 with d1 and theta1 of the nominal table; the last row (a, alpha, d, theta) "
                  "is the nominal's: the data cannot fix them"),
        "joints": joints,
        "nominal_joints": [{"name": r.name, "type": r.kind, "convention": r.convention, "a": r.a, "alpha": r.alpha,
                            "d": r.d, "theta": r.theta, "beta": r.beta} for r in cal.nominal_rows],
        "base": cal.base.tolist(),
        "base_std": None if cal.base_std is None else {key: np.asarray(value).tolist() for key, value in cal.base_std.items()},
        "tool_std_m": None if cal.tool_std is None else cal.tool_std.tolist(),
        "tool": transform(translation=cal.tool_point).tolist(),
        "tool_source": f"marker {session.tcp_marker}" if cal.tool_from_marker else "nominal model",
        "axes": axes,
        "markers": {label: _marker_entry(cal, label, link) for label, link in cal.marker_links.items()},
        "forward_check": [{"joint": s.joint + 1, "file": s.capture.name, "rms_m": rms}
                          for s, rms in zip(cal.session.sweeps, cal.forward_rms)],
        "refinement": None if cal.refinement is None else {
            "iterations": cal.refinement.iterations, "converged": cal.refinement.converged,
            "samples": cal.refinement.samples, "initial_rms_m": cal.refinement.initial_rms,
            "rms_m": cal.refinement.rms, "correlation_factor": cal.refinement.correlation_factor},
        "validation": cal.validation,
        "verdict": cal.verdict.to_dict(),
        "residuals": [r.to_dict() for r in cal.residuals],
        "rejected": list(cal.rejected),
        "swaps": [{"joint": joint, "markers": [a, b], "frames": [first + 1, last + 1]}
                  for joint, a, b, first, last in cal.swaps],
        "offsets": [] if cal.refinement is None else [
            {"sweep_joint": cal.refinement_group_joint(group), "joint": joint + 1, "value": value, "std": _spread(std)}
            for (group, joint), (value, std) in cal.refinement.offsets.items()],
        "marker_shifts": [] if cal.refinement is None else [
            {"marker": label, "from_sweep_joint": cal.refinement_group_joint(first), "shift_m": list(map(float, shift)),
             "std_m": list(map(_spread, std))} for (label, first), (shift, std) in cal.refinement.shifts.items()],
        "plots": cal.plots,
        # joint compliance under gravity the data supported (issue 29); null: none identified or not tested
        "compliance": None if getattr(cal, "compliance", None) is None else cal.compliance.to_dict(),
        # the residual beyond the consecutive samples' noise, a measured quantity; null: within 1.2 x the noise
        "beyond_model": beyond_model(cal.residuals),
        # the TCP error at configurations left out of the fit (stops, poses); null: not such a session
        "cross_validation": None if getattr(cal, "cross_validation", None) is None else cal.cross_validation.to_dict(),
        "length_scale": length_scale(cal),
        "poses": None if cal.poses is None else cal.poses.to_dict(),
        "warnings": list(cal.warnings),
        "inputs": _inputs(cal),
        "meta": dict(getattr(session, "meta", {}) or {}),
    }


def compliance_lines(compliance) -> list[str]:
    """The terminal lines of the joint compliances a calibration identified (none: no line)."""
    if compliance is None:
        return []
    lines = [f"compliance under gravity (joint deflection = c x gravity torque of the nominal's masses): residual RMS "
             f"{compliance.rms_rigid * 1e3:.3f} mm rigid -> {compliance.rms * 1e3:.3f} mm"]
    for j in compliance.kept:
        lines.append(f"  joint {j + 1}: c = {compliance.values[j]:.3e} ± {compliance.std[j]:.1e} rad/(N m), deflection up "
                     f"to {math.degrees(compliance.max_deflection[j]) * 1e3:.1f} mdeg; without it the residual RMS is "
                     f"{compliance.shares.get(j, compliance.rms) * 1e3:.3f} mm")
    for j in compliance.kept_backlash:
        lines.append(f"  joint {j + 1}: backlash b = {math.degrees(compliance.backlash[j]) * 1e3:.1f} ± "
                     f"{math.degrees(compliance.backlash_std[j]) * 1e3:.1f} mdeg (the joint sits b/2 to the side its "
                     f"gravity torque pushes{', negative: the other side' if compliance.backlash[j] < 0 else ''}); "
                     "without it the residual RMS is "
                     f"{compliance.backlash_shares.get(j, compliance.rms) * 1e3:.3f} mm")
    for (term, j), (value, std) in sorted(compliance.dropped.items()):
        shown = (f"c = {value:.2e} ± {std:.1e} rad/(N m)" if term == "c" else
                 f"backlash b = {math.degrees(value) * 1e3:.1f} ± {math.degrees(std) * 1e3:.1f} mdeg")
        why = "not positive, significant or large enough" if term == "c" else "not significant or large enough"
        lines.append(f"  joint {j + 1}: {shown} tested, not supported ({why}): kept rigid")
    return lines


def length_scale(cal) -> dict:
    """The identified lengths' common scale to the nominal's (null with fewer than three) and the scale bar's reading."""
    return {"nominal": common_scale(cal.rows, cal.nominal_rows, cal.status),
            "scale_bar": None if getattr(cal, "scale_bar", None) is None else cal.scale_bar.to_dict()}


def length_scale_lines(cal, ascii: bool = False) -> list[str]:
    """The summary's lines on scale: the lengths against the nominal's, and the scale bar."""
    plus = "+-" if ascii else "±"
    found = common_scale(cal.rows, cal.nominal_rows, cal.status)
    lines = []
    if found is not None:
        lines.append(f"lengths / nominal: {found['to_nominal']:.5f} {plus} {found['std']:.5f} (common scale of the "
                     f"{found['lengths']} identified lengths of {found['shortest_m'] * 1e3:.0f} mm or more"
                     + ("" if getattr(cal, "scale_bar", None) is not None else
                        "; a capture system off in scale shows only here: declare a [scale_bar] to fix it") + ")")
    if getattr(cal, "scale_bar", None) is not None:
        lines += [line.replace("±", plus) for line in cal.scale_bar.lines()]
    return lines


def beyond_model_lines(cal) -> list[str]:
    """The line that measures what the model leaves beyond the noise (none when within it)."""
    excess = beyond_model(cal.residuals)
    if excess is None:
        return []
    line = (f"effects beyond the model: {excess['rms_m'] * 1e3:.3f} mm RMS beyond the noise (or the sweep's own fit), "
            f"largest on joint {excess['largest_joint']}'s sweep ({excess['largest_file']}, {excess['largest_rms_m'] * 1e3:.3f} mm)")
    if cal.compliance is None and not cal.options.compliance and cal.refinement is not None:
        line += "; joint compliance was not tested (--geometric-only)"
    return [line]


def _marker_entry(cal: ArmCalibration, label: str, link: int) -> dict:
    """A marker's link, the sweeps that moved it and, when the refinement placed it, its position on its link (m)."""
    entry = {"link": link, "moved_by": cal.moved_by.get(label, [])}
    if cal.refinement is not None and label in cal.refinement.local and np.isfinite(cal.refinement.local[label]).all():
        entry["local_m"] = np.asarray(cal.refinement.local[label], dtype=float).tolist()
    return entry


def _inputs(cal: ArmCalibration, spec: Spec | None = None) -> list[dict]:
    """Every input file with its SHA-256: the session, the sweeps, the validation capture, the nominal model, the spec."""
    session = cal.session
    files = [(session.path, "session")] + [(Path(path), "sweep") for path in cal.inputs]
    files += [(Path(pose_set.capture), "poses") for pose_set in session.poses]
    if session.validation is not None:
        files.append((Path(session.validation.capture), "validation"))
    nominal = model_file(cal.nominal)
    if nominal is not None:
        files.append((nominal, "nominal model"))
    entries, seen = [], set()
    for path, role in files:
        if path.is_file() and path.resolve() not in seen:
            seen.add(path.resolve())
            entries.append({"file": path.name, "role": role, "sha256": sha256_of(path)})
    if spec is not None and spec.file:
        entries.append({"file": spec.file, "role": "spec", "sha256": spec.sha256})
    return entries


def _notes(cal: ArmCalibration) -> list[str]:
    notes = [f"Method: {cal.method}. Nominal: {cal.nominal.name}. Tool point from "
             f"{'marker ' + cal.session.tcp_marker if cal.tool_from_marker else 'the nominal model'}.",
             "Gauge: frame 0 lies on axis 1 with d1 and theta1 of the nominal table; the last row is the nominal's "
             "(no axis follows it). These are not measured.",
             "Standard DH: T_i = Rz(q_i + theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i); Hayati rows (near-parallel axes): "
             "T_i = Rz(q_i + theta_i) Tx(a_i) Rx(alpha_i) Ry(beta_i) with d_i = 0."]
    return notes + list(cal.warnings)


def _urdf_numbers(cal: ArmCalibration) -> dict:
    chain = cal.chain()
    return {"base": cal.base, "tool": chain.tool,
            "joints": [{"name": j.name, "origin": j.origin, "axis": j.axis, "limits": list(j.limits)} for j in chain.joints]}


@dataclass(frozen=True)
class ArmOutputs:
    """What :func:`write_arm_results` wrote: the folder, its files and the report's figures (``report.json``)."""

    out: Path
    files: tuple[str, ...]
    report: dict
    calibration: ArmCalibration | None = None   #: what was written, when :func:`run_arm` computed it

    @property
    def spec_result(self) -> str | None:
        """The spec's result, "PASS", "FAIL" or "NOT JUDGED", when a spec was given; else None."""
        return (self.report.get("spec") or {}).get("result")


def arm_output_texts(cal: ArmCalibration, *, spec: Spec | None = None, urdf_root: str = "world") -> dict[str, str]:
    """The text of every file of the output folder, by name, every number checked finite first.

    Raises
    ------
    InternalError
        When a NaN or an infinity would be written, naming the file and the key path.
    """
    document = calibration_dict(cal)
    check_finite(document, "calibration.json")           # before anything is built from it (json_text checks it again
    check_finite(_urdf_numbers(cal), "robot.urdf")        # with what is added below); dh.csv's numbers are the document's
    document["urdf"] = {"root": urdf_root, "layout": "nominal" if keeps_nominal_structure(cal) else "dh"}
    if spec is not None:
        document["spec"] = spec.to_dict()
        document["inputs"] = _inputs(cal, spec)
    texts = {
        "calibration.json": json_text(document, "calibration.json"),
        "dh.csv": dh_csv_text(list(cal.rows), list(cal.nominal_rows), cal.std),
        "dh.md": dh_markdown_text(list(cal.rows), list(cal.nominal_rows), cal.std, status=cal.status,
                                  title=f"DH table of {cal.nominal.name}, calibrated", notes=_notes(cal)),
        "robot.urdf": robot_urdf_text(cal, root=urdf_root),
    }
    texts.update(export_texts(cal, root=urdf_root, created=document["created_utc"]))
    texts.update(report_texts(json.loads(texts["calibration.json"])))
    return texts


def write_arm_results(cal: ArmCalibration, out, *, spec: Spec | None = None, urdf_root: str = "world") -> ArmOutputs:
    """Write the output folder atomically (see the module docstring); the report's figures come back."""
    out = Path(out)
    texts = arm_output_texts(cal, spec=spec, urdf_root=urdf_root)
    with atomic_directory(out) as staging:
        for name, text in texts.items():
            (staging / name).write_text(text, encoding="utf-8")
    return ArmOutputs(out=out, files=tuple(texts), report=json.loads(texts["report.json"]))


def write_arm_outputs(cal: ArmCalibration, out, *, spec: Spec | None = None, urdf_root: str = "world") -> Path:
    """Write calibration.json, dh.csv, dh.md, robot.urdf, the exports, report.html and report.json into ``out`` atomically."""
    return write_arm_results(cal, out, spec=spec, urdf_root=urdf_root).out


def run_arm(session: ArmSession, options: ArmOptions, out, *, nominal=None, progress=None, spec: Spec | None = None,
            urdf_root: str = "world") -> ArmOutputs:
    """Calibrate ``session`` and write the output folder ``out``: what ``calibrate arm`` does.

    Before the computing, ``out`` is checked (not under a file, writable) and locked against
    other runs, and the names the URDF must hold are checked, so these fail at once rather
    than after the work.

    Raises
    ------
    CalibrationError
        OutputError for the folder, ModelError for a name, or whatever the calibration raises;
        ``out`` is then as it was.
    """
    with output_lock(out):
        model = nominal if nominal is not None else session.model
        check_urdf_names(model, f"{model.name}_calibrated")
        calibration = calibrate_arm(session, options, nominal=nominal, progress=progress)
        if progress:
            progress(f"writing {out}")
        written = write_arm_results(calibration, out, spec=spec, urdf_root=urdf_root)
    return replace(written, calibration=calibration)


def write_report(out, *, spec: Spec | None = None) -> Path:
    """Rewrite ``report.html`` and ``report.json`` in ``out`` from its ``calibration.json`` alone.

    With ``spec``, the report judges the calibration against it (``calibration.json`` keeps the spec
    it was written with).
    """
    out = Path(out)
    _, document = read_calibration_document(out)
    if spec is not None:
        document = dict(document, spec=spec.to_dict())
    texts = report_texts(document)
    with atomic_directory(out) as staging:
        for name, text in texts.items():
            (staging / name).write_text(text, encoding="utf-8")
    return out


_SYMBOLS = {"delta": ("Δ", "d"), "deg": ("°", " deg"), "pm": (" ± ", " +- ")}
_MARK = {"gauge": " (g)", "convention": " (c)", "undetermined": " (u)", "identified": ""}


def _table(header: list[str], rows: list[list[str]], left: int = 1) -> list[str]:
    """Text table: the first ``left`` columns left-aligned, the others right-aligned, every column as wide as it needs."""
    widths = [max(len(cell) for cell in column) for column in zip(header, *rows)]

    def line(cells):
        return "  ".join(cell.ljust(w) if k < left else cell.rjust(w) for k, (cell, w) in enumerate(zip(cells, widths)))

    return [line(header)] + [line(row) for row in rows]


def summary_lines(cal: ArmCalibration, *, report: dict | None = None, ascii: bool = False) -> list[str]:
    """The terminal summary: the calibrated table beside the nominal (± one standard deviation), the fits,
    the held-out validation, the verdict and the spec (from ``report``, the figures of ``report.json``), warnings.

    ``ascii`` spells Δ, ° and ± as d, deg and +- (for a terminal whose encoding lacks them).
    """
    delta, deg, pm = (_SYMBOLS[key][1 if ascii else 0] for key in ("delta", "deg", "pm"))
    poses = sum(r.poses for r in cal.poses.residuals) if cal.poses is not None else 0
    lines = [f"{cal.nominal.name}: {cal.method} calibration from {len(cal.axes)} sweeps"
             + (f" and {poses} static poses" if poses else "")]
    # two tables, so each fits 100 columns: the calibrated values (± one standard deviation), then the change
    # from the nominal beside the joints' names
    header = ["joint", "a mm", f"alpha{deg}", "d mm", f"theta{deg}", f"beta{deg}"]
    changes_header = ["joint", f"{delta}a mm", f"{delta}alpha{deg}", f"{delta}d mm", f"{delta}theta{deg}"]
    rows, changes = [], []
    for k, (row, ref) in enumerate(zip(cal.rows, cal.nominal_rows)):
        spread = (cal.std[k] if k < len(cal.std) else None) or {}
        status = cal.status[k] if k < len(cal.status) else {}
        cells, moved = [str(k + 1)], [f"{k + 1} {visible(row.name)}"]
        for name in ("a", "alpha", "d", "theta", "beta"):
            angle = name != "a" and name != "d"
            scale, digits = (180 / math.pi, 4) if angle else (1e3, 3)
            value = getattr(row, name)
            suffix = f"{pm}{fixed(spread[name] * scale, digits)}" if spread.get(name) is not None else ""
            cells.append((fixed(value * scale, digits), suffix + _MARK.get(status.get(name, "identified"), "")))
            if name != "beta":
                difference = value - getattr(ref, name)
                if angle:
                    difference = (difference + math.pi) % (2 * math.pi) - math.pi
                moved.append(fixed(difference * scale, digits))
        rows.append(cells)
        changes.append(moved)
    for column in range(1, len(header)):   # values aligned on their decimal point, "± 0.007" or "(g)" after them
        value_width = max(len(row[column][0]) for row in rows)
        suffix_width = max(len(row[column][1]) for row in rows)
        name = header[column]   # over the values; a longer one (ASCII's "alpha deg") from the cell's start
        header[column] = (name.rjust(value_width) if len(name) <= value_width else name).ljust(value_width + suffix_width)
        for row in rows:
            row[column] = row[column][0].rjust(value_width) + row[column][1].ljust(suffix_width)
    lines += [line.rstrip() for line in _table(header, rows, left=1)]
    lines.append(f"{pm.strip()} one standard deviation; (g) gauge, (c) convention: not measured, the nominal's value")
    if cal.poses is not None and cal.poses.undetermined:
        lines.append("(u) undetermined: the poses do not determine it, the nominal's value")
    lines += _table(changes_header, changes, left=1)
    fits = []
    for fit in cal.axes:
        arc = f"{math.degrees(fit.arc):.1f}{deg}" if fit.kind == "revolute" else f"{fit.arc * 1e3:.1f} mm"
        fits.append([f"{fit.joint + 1} {visible(cal.nominal.joints[fit.joint].name)}", arc, f"{fit.rms * 1e3:.3f}",
                     str(len(fit.markers))])
    if fits:
        lines += _table(["axis fit", "arc", "rms mm", "markers"], fits)
    else:
        lines.append("axis fits: none (no sweeps; the static poses alone, a whole-model fit from the nominal)")
    by_link: dict[int, list[str]] = {}
    for label, link in cal.marker_links.items():
        by_link.setdefault(link, []).append(label)
    lines.append("markers: " + "; ".join(f"{'base' if link == 0 else 'link' + str(link)}: {visible(', '.join(labels))}"
                                          for link, labels in sorted(by_link.items())))
    if cal.refinement is not None:
        r = cal.refinement
        lines.append(f"refinement: {r.iterations} iterations over {r.samples} samples, residual RMS "
                     f"{r.initial_rms * 1e3:.3f} -> {r.rms * 1e3:.3f} mm")
    lines += compliance_lines(getattr(cal, "compliance", None))
    lines += beyond_model_lines(cal)
    lines += length_scale_lines(cal, ascii)
    lines += cross_validation_lines(getattr(cal, "cross_validation", None))
    if cal.residuals:
        lines += residual_lines(cal.residuals)
    if cal.poses is not None:
        from .posed import pose_lines

        lines += pose_lines(cal.poses)
    if cal.validation:
        v = cal.validation
        lines.append(f"validation: TCP error at {v.get('seen', v['poses'])} held-out poses RMS "
                     f"{v['calibrated']['rms_m'] * 1e3:.3f} mm calibrated, {v['nominal']['rms_m'] * 1e3:.3f} mm nominal "
                     f"({v['improvement_percent']:.0f}% lower), max {v['calibrated']['max_m'] * 1e3:.3f} mm")
    report = report or {}
    spec = report.get("spec")
    if spec:
        lines += spec_lines(spec)
    lines += [f"warning: {visible(w)}" for w in cal.warnings]
    count = len(cal.warnings)
    lines.append(f"{count} warning{'' if count == 1 else 's'}")
    lines.append(f"verdict: {cal.verdict.status}" + ("" if not cal.verdict.reasons else " (" + str(len(cal.verdict.reasons))
                                                       + (" reason)" if len(cal.verdict.reasons) == 1 else " reasons)")))
    lines += [f"  {visible(reason)}" for reason in cal.verdict.reasons]
    return lines


def residual_lines(residuals) -> list[str]:
    """The per-sweep residual table for the terminal (what each figure means is in its header)."""
    def mm(value):
        return "-" if value is None else f"{value * 1e3:.3f}"

    lines = ["residuals per sweep, 3D RMS in mm: 'fit' the sweep's own rigid rotation; 'model' the calibration at "
             "each frame's angle; 'noise' sqrt(3) x the noise of consecutive samples; 'model/fit' their noise levels' "
             "ratio (about 1 when every sweep agrees with one robot)",
             f"{'sweep':<8}{'samples':>9}{'left out':>10}{'fit':>9}{'model':>9}{'noise':>9}{'model/fit':>11}  worst marker"]
    for r in residuals:
        ratio = "-" if r.consistency is None else f"{r.consistency:.2f}"
        worst = f"{r.worst_marker} {mm(r.worst_marker_rms)}" if r.worst_marker else "-"
        lines.append(f"{'j' + str(r.joint):<8}{r.samples:>9}{r.rejected:>10}{mm(r.sweep_fit_rms):>9}{mm(r.model_rms):>9}"
                     f"{mm(r.expected_rms):>9}{ratio:>11}  {worst}")
    return lines

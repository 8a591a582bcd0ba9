"""Many arm sessions at once (a day of a production line), in worker processes.

Each session is calibrated and written on its own, exactly as a single ``calibrate arm`` run
would. Whatever goes wrong in one session (a refused input, or any other exception: a bug, a
worker process that died) is that session's failure, reported with its error; the others go on.
A worker that dies takes its pool down with the sessions still in it; those are run again, each
in a pool of its own, so only the session that kills its worker fails.
As each session finishes, ``on_result`` hears of it and ``OUT/summary.csv`` and
``OUT/summary.html`` are rewritten (atomically) with one row per session finished so far:
serial, verdict of the fit, spec result, TCP RMS at the held-out poses, the worst parameter,
the warnings and the error.
"""

from __future__ import annotations

import csv
import html
import io
import math
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path

from ..errors import CalibrationError
from ..io.files import output_lock, write_text_atomic
from ..io.html import SPEC_STATUS, STATUSES, page_start, status_banner, worst
from ..parallel import set_workers
from .pipeline import ArmOptions
from .spec import Spec

#: without a spec, the worst parameter is the largest deviation from the nominal relative to these (m, rad)
DEFAULT_LENGTH, DEFAULT_ANGLE = 1e-3, math.radians(0.1)
SUMMARY_COLUMNS = ("session", "output", "status", "serial", "robot_id", "method", "verdict", "spec", "tcp_rms_mm",
                   "tcp_max_mm", "worst_parameter", "worst_deviation", "worst_unit", "warnings", "seconds", "error")


@dataclass(frozen=True)
class BatchResult:
    """One session of a batch: where it went and how it came out (the row of ``summary.csv``)."""

    session: str
    out: str
    error: str | None                #: the error message when the session failed, else None
    method: str | None = None
    serial: str = ""
    robot_id: str = ""
    verdict: str | None = None       #: the fit's verdict ("ok", "suspect", "failed"); None: not judged
    spec: str | None = None          #: "PASS", "FAIL" or "NOT JUDGED" with a spec, else None
    tcp_rms_mm: float | None = None  #: at the held-out poses, when the session has them
    tcp_max_mm: float | None = None
    worst_parameter: str = ""        #: e.g. "joint 2 (shoulder_lift_joint) a"
    worst_deviation: float | None = None
    worst_unit: str = ""
    warnings: int = 0
    seconds: float = 0.0
    error_type: str | None = None    #: the exception's class name when the session failed

    @property
    def failed(self) -> bool:
        return self.error is not None


def _worst(report: dict, spec: Spec | None) -> tuple[str, float | None, str]:
    """The identified parameter farthest from the nominal, relative to its limit (the spec's, else 1 mm / 0.1 deg)."""
    limits = dict(spec.deviation) if spec is not None else {}
    best = None
    for row in report["parameters"]:
        for key in ("a", "alpha", "d", "theta", "beta"):
            entry = row[key]
            if entry["status"] != "identified":
                continue
            angle = entry["unit"] == "deg"
            limit = limits.get(key, DEFAULT_ANGLE if angle else DEFAULT_LENGTH) * (180 / math.pi if angle else 1e3)
            ratio = abs(entry["difference"]) / limit if limit > 0 else math.inf
            if best is None or ratio > best[0]:
                best = (ratio, f"joint {row['joint']} ({row['name']}) {key}", entry["difference"], entry["unit"])
    return ("", None, "") if best is None else best[1:]


def _one(session: str, out: str, options: ArmOptions, spec: Spec | None = None, urdf_root: str = "world",
         ) -> BatchResult:
    from ..io.session import load_arm_session
    from .outputs import run_arm

    started = time.perf_counter()
    meta: dict = {}

    def failure(exc: BaseException, unexpected: bool) -> BatchResult:
        text = str(exc) if not unexpected else f"unexpected {type(exc).__name__}: {exc} (a bug; please report it " \
                                               "with the session)"
        return BatchResult(session, out, text, serial=meta.get("serial", ""), robot_id=meta.get("robot_id", ""),
                           seconds=time.perf_counter() - started, error_type=type(exc).__name__)

    try:
        loaded = load_arm_session(session)
        meta = dict(getattr(loaded, "meta", {}) or {})
        written = run_arm(loaded, options, out, spec=spec, urdf_root=urdf_root)
        calibration = written.calibration
    except CalibrationError as exc:
        return failure(exc, unexpected=False)
    except Exception as exc:  # noqa: BLE001 - one session's bug must not end the batch; it is reported, not hidden
        return failure(exc, unexpected=True)
    report = written.report
    validation = report.get("validation") or {}
    worst = _worst(report, spec)
    return BatchResult(session, out, None, method=calibration.method, serial=meta.get("serial", ""),
                       robot_id=meta.get("robot_id", ""), verdict=(report.get("verdict") or {}).get("status"),
                       spec=written.spec_result,
                       tcp_rms_mm=(validation.get("calibrated_mm") or {}).get("rms"),
                       tcp_max_mm=(validation.get("calibrated_mm") or {}).get("max"),
                       worst_parameter=worst[0], worst_deviation=worst[1], worst_unit=worst[2],
                       warnings=len(report.get("warnings", [])), seconds=time.perf_counter() - started)


def output_folders(sessions, out_root) -> list[Path]:
    """OUT/<session folder name> per session; names that repeat get -2, -3 ... (never a name another session has)."""
    names = [(Path(s).parent if Path(s).name == "session.toml" else Path(s)).resolve().name for s in sessions]
    taken = set(names)
    used: set[str] = set()
    folders = []
    for name in names:
        candidate, k = name, 1
        while candidate in used or (candidate != name and candidate in taken):
            k += 1
            candidate = f"{name}-{k}"
        used.add(candidate)
        folders.append(Path(out_root) / candidate)
    return folders


def _cells(result: BatchResult, out_root: Path) -> dict[str, str]:
    def number(value, digits=3):
        return "" if value is None else f"{value:.{digits}f}"

    try:
        output = str(Path(result.out).relative_to(out_root))
    except ValueError:
        output = result.out
    status = ("interrupted" if result.error_type == INTERRUPTED else "failed") if result.failed else "ok"
    return {"session": result.session, "output": output, "status": status,
            "serial": result.serial, "robot_id": result.robot_id, "method": result.method or "",
            "verdict": "" if result.failed else (result.verdict or "not judged"), "spec": result.spec or "",
            "tcp_rms_mm": number(result.tcp_rms_mm), "tcp_max_mm": number(result.tcp_max_mm),
            "worst_parameter": result.worst_parameter, "worst_deviation": number(result.worst_deviation, 4),
            "worst_unit": result.worst_unit, "warnings": "" if result.failed else str(result.warnings),
            "seconds": f"{result.seconds:.1f}", "error": result.error or ""}


#: the error_type of a session a Ctrl-C stopped before it finished (its row says "interrupted", not "failed")
INTERRUPTED = "KeyboardInterrupt"


def summary_csv_text(results, out_root) -> str:
    """``summary.csv``: one row per session (columns :data:`SUMMARY_COLUMNS`)."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for result in results:
        writer.writerow(_cells(result, Path(out_root)))
    return buffer.getvalue()


#: summary.html's columns: (heading, the summary.csv columns it shows); the session's output folder is its link
SUMMARY_HTML_COLUMNS = (("session", ("session",)), ("run", ("status",)), ("serial", ("serial",)),
                        ("robot id", ("robot_id",)), ("method", ("method",)), ("verdict of the fit", ("verdict",)),
                        ("spec", ("spec",)), ("TCP RMS [mm]", ("tcp_rms_mm",)), ("TCP max [mm]", ("tcp_max_mm",)),
                        ("largest deviation from the nominal", ("worst_parameter", "worst_deviation", "worst_unit")),
                        ("warnings", ("warnings",)), ("time [s]", ("seconds",)), ("error", ("error",)))
#: summary.html's own style: the table fits a 1280 px window (long paths and errors wrap anywhere)
_SUMMARY_CSS = ("table.summary{width:100%} table.summary td{vertical-align:top;overflow-wrap:anywhere} "
                "table.summary td.n{white-space:nowrap} table.summary th{text-align:left;vertical-align:bottom} "
                "table.summary td.err{min-width:16em}")
#: summary.html's columns that never wrap (short words and numbers)
_NOWRAP = ("run", "method", "verdict of the fit", "spec", "TCP RMS [mm]", "TCP max [mm]", "warnings", "time [s]")


def _row_status(row: dict) -> str:
    """A session's status on the page: failed (not calibrated, verdict failed or spec FAIL) ... ok; not judged for
    one a Ctrl-C stopped."""
    if row["status"] == "interrupted":
        return "not judged"
    if row["status"] == "failed":
        return "failed"
    return worst(row["verdict"] if row["verdict"] in STATUSES else None,
                 *([SPEC_STATUS.get(row["spec"], "not judged")] if row["spec"] else []))


def summary_html_text(results, out_root, total: int | None = None) -> str:
    """``summary.html``: the same table for people, each row linking to the session's report.

    ``total``: the batch's number of sessions; while fewer have finished (a batch still running, or killed) the
    banner says how many are missing and is never green."""
    e = html.escape
    rows = [_cells(result, Path(out_root)) for result in results]
    total = len(rows) if total is None else total
    failed = sum(1 for r in rows if r["status"] == "failed")
    stopped = sum(1 for r in rows if r["status"] == "interrupted")
    missing = total - len(rows) + stopped
    statuses = [_row_status(r) for r in rows] + (["not judged"] if missing else [])
    status = worst(*statuses) if statuses else "not judged"
    rejected = sum(1 for r, status_ in zip(rows, statuses) if status_ == "failed" and r["status"] != "failed")
    lines = [f"{rejected} calibrated session{'' if rejected == 1 else 's'} not acceptable (verdict failed or spec "
             "FAIL)"] if rejected else []
    unfinished = ""
    if missing:
        unfinished = f", {missing} not finished" + (" (the batch was interrupted)" if stopped else
                                                    " (still running, or the batch was stopped)")
    calibrated = len(rows) - failed - stopped
    parts = [page_start("Batch summary", status, _SUMMARY_CSS),
             status_banner(status, f"{calibrated} of {total} sessions calibrated"
                           f"{f', {failed} failed' if failed else ''}{unfinished}.", lines),
             "<h1>Batch summary</h1><table class='summary'><tr>"]
    parts += [f"<th>{e(heading)}</th>" for heading, _ in SUMMARY_HTML_COLUMNS]
    parts.append("</tr>")
    for row in rows:
        parts.append(f"<tr data-status='{e(row['status'])}'>")
        for heading, columns in SUMMARY_HTML_COLUMNS:
            if heading == "session":
                path = Path(row["session"])
                name = (path.parent if path.name == "session.toml" else path).name or row["session"]
                value = e(name) if row["status"] != "ok" else f"<a href='{e(row['output'])}/report.html'>{e(name)}</a>"
                parts.append(f"<td class='l' title='{e(row['session'])}'>{value}</td>")
                continue
            value = " ".join(row[c] for c in columns if row[c])
            if heading.startswith("largest") and row["worst_deviation"]:
                value = f"{row['worst_parameter']}: {row['worst_deviation']} {row['worst_unit']}".strip()
            bad = ((heading == "run" and row["status"] == "failed") or (heading == "verdict of the fit" and
                   row["verdict"] == "failed") or (heading == "spec" and row["spec"] == "FAIL"))
            css = ("" if heading.endswith("]") or heading == "warnings" else "l") + (" FAIL" if bad else "")
            css += " n" if heading in _NOWRAP else ""
            css += " err" if heading == "error" and value else ""
            parts.append(f"<td class='{css.strip()}'>{e(value)}</td>")
        parts.append("</tr>")
    parts.append("</table><p class='note'>The session's name links to its report; hover it for its path. "
                 "summary.csv holds the same rows with the raw values.</p></body></html>\n")
    return "".join(parts)


def write_summary(results, out_root, total: int | None = None) -> None:
    """Write ``summary.csv`` and ``summary.html`` into ``out_root`` (each atomically); ``total`` sessions in all."""
    out_root = Path(out_root)
    write_text_atomic(out_root / "summary.csv", summary_csv_text(results, out_root))
    write_text_atomic(out_root / "summary.html", summary_html_text(results, out_root, total))


def calibrate_sessions(sessions, out_root, options: ArmOptions = ArmOptions(), *, jobs: int = 1,
                       spec: Spec | None = None, urdf_root: str = "world", on_result=None) -> list[BatchResult]:
    """Calibrate every session into ``out_root/<session name>`` with ``jobs`` worker processes.

    Parameters
    ----------
    on_result : callable, optional
        Called with each :class:`BatchResult` as its session finishes (in the order they finish).

    Returns
    -------
    list of BatchResult
        In the order of ``sessions``. ``summary.csv`` and ``summary.html`` list them in that order too.

    Raises
    ------
    OutputError
        When another process holds ``out_root``'s lock (another batch or run writing it).
    """
    with output_lock(out_root):    # two batches into one OUT would overwrite each other's summary rows
        return _calibrate_sessions([str(s) for s in sessions], out_root, options, jobs, spec, urdf_root, on_result)


def _calibrate_sessions(sessions, out_root, options, jobs, spec, urdf_root, on_result) -> list[BatchResult]:
    folders = [str(f) for f in output_folders(sessions, out_root)]
    results: dict[int, BatchResult] = {}

    def finished(index: int, result: BatchResult) -> None:
        results[index] = result
        write_summary([results[k] for k in sorted(results)], out_root, len(sessions))
        if on_result is not None:
            on_result(result)

    try:
        _run_all(sessions, folders, options, jobs, spec, urdf_root, finished)
    except KeyboardInterrupt:
        # the summary says which sessions a Ctrl-C stopped, not a complete-looking batch of the finished ones
        stopped = {k: BatchResult(sessions[k], folders[k], "interrupted before it finished (Ctrl-C)",
                                  error_type=INTERRUPTED) for k in range(len(sessions)) if k not in results}
        write_summary([{**results, **stopped}[k] for k in range(len(sessions))], out_root, len(sessions))
        raise
    return [results[k] for k in range(len(sessions))]


def _run_all(sessions, folders, options, jobs, spec, urdf_root, finished) -> None:
    if jobs <= 1:
        for index, (session, folder) in enumerate(zip(sessions, folders)):
            finished(index, _one(session, folder, options, spec, urdf_root))
    else:
        broken = _pool(range(len(sessions)), jobs, sessions, folders, options, spec, urdf_root, finished)
        # a worker that died took the pool down with every session still in it: each gets a pool of its own
        for index in broken:
            for lost in _pool([index], 1, sessions, folders, options, spec, urdf_root, finished):
                finished(lost, BatchResult(sessions[lost], folders[lost], "the worker process calibrating this session "
                                           "died (the process ended without a Python error)",
                                           error_type="BrokenProcessPool"))


def _pool(indices, jobs, sessions, folders, options, spec, urdf_root, finished) -> list[int]:
    """Run sessions ``indices`` in a pool of ``jobs`` workers; the indices lost to a broken pool come back."""
    from concurrent.futures.process import BrokenProcessPool

    lost = []
    # the workers already use the cores: each calibrates on its own thread (calibrate.parallel)
    with ProcessPoolExecutor(max_workers=jobs, initializer=set_workers, initargs=(1,)) as pool:
        futures = {pool.submit(_one, sessions[i], folders[i], options, spec, urdf_root): i for i in indices}
        for future in as_completed(futures):
            index = futures[future]
            try:
                result = future.result()
            except BrokenProcessPool:
                lost.append(index)
                continue
            except Exception as exc:  # noqa: BLE001 - e.g. a result that cannot be sent back: that session's failure
                result = BatchResult(sessions[index], folders[index], f"the worker process failed: "
                                     f"{type(exc).__name__}: {exc}", error_type=type(exc).__name__)
            finished(index, result)
    return sorted(lost)


def batch_rows(results) -> list[dict]:
    """The batch as plain dicts (``calibrate arm S1 S2 ... --json``)."""
    return [asdict(result) for result in results]

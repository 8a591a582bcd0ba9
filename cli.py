"""The ``calibrate`` command line: each command parses, calls one library function, prints.

Library errors (:class:`calibrate.errors.CalibrationError`) become one clear line on stderr and
exit status 1. Heavy imports happen inside the commands so ``--help`` stays fast. Every line goes
out through :func:`_echo`, which spells the few non-ASCII symbols of the summaries in ASCII when
the terminal's encoding lacks them (a Windows console, a cp1252 CI log).

Every command exits with one scheme (:data:`calibrate.errors.EXIT_STATUSES`, printed by
``calibrate --help``): 0 done, 1 refused input, 2 usage, 3 not acceptable (written, but the
verdict failed, a spec criterion FAILED or validate is outside tolerance), 4 a spec criterion not
judged, 130 interrupted (Ctrl-C: one line ``interrupted``), 141 a closed pipe (quiet).
"""

from __future__ import annotations

import os
import signal
import sys


def _interrupted_while_starting(signum, frame) -> None:       # pragma: no cover - the process ends here
    """Ctrl-C before the command runs (the imports below, click's parsing): nothing is written yet."""
    os.write(2, b"interrupted\n")
    os._exit(130)


# the installed script and python -m calibrate (not a test importing cli), unless SIGINT is ignored (nohup, a script's
# background job): that stays so
if __name__ == "calibrate_cli.cli" and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
    signal.signal(signal.SIGINT, _interrupted_while_starting)

import json  # noqa: E402
import math  # noqa: E402

import click  # noqa: E402

from calibrate.errors import (EXIT_CLOSED_PIPE, EXIT_DONE, EXIT_INTERRUPTED, EXIT_NOT_ACCEPTABLE, EXIT_NOT_JUDGED,
                             EXIT_REFUSED, EXIT_STATUSES, worst_exit)
from calibrate.version import __version__

#: ASCII spellings of the symbols the summaries use
_ASCII = str.maketrans({"Δ": "d", "±": "+-", "°": " deg", "²": "^2", "→": "->", "—": "-", "–": "-", "≤": "<=",
                        "≥": ">=", "·": ".", "…": "...", "σ": "sigma", "µ": "u"})


def _stream_encoding(err: bool = False) -> str:
    return getattr(sys.stderr if err else sys.stdout, "encoding", None) or "utf-8"


def _encodable(text: str, err: bool = False) -> bool:
    try:
        text.encode(_stream_encoding(err))
    except (UnicodeEncodeError, LookupError):
        return False
    return True


def _safe(text: str, err: bool = False) -> str:
    """``text`` as the stream can write it: ASCII spellings, then '?' for anything else it lacks."""
    if _encodable(text, err):
        return text
    encoding = _stream_encoding(err)
    try:
        return text.translate(_ASCII).encode(encoding, errors="replace").decode(encoding)
    except LookupError:
        return text.translate(_ASCII).encode("ascii", errors="replace").decode("ascii")


def _echo(text: str = "", err: bool = False, nl: bool = True) -> None:
    click.echo(_safe(text, err), err=err, nl=nl)


def _ascii_terminal() -> bool:
    """True when stdout cannot write the summaries' symbols (they are then spelled d, deg, +-)."""
    return not _encodable("Δ±°²")


def _closed_pipe() -> None:
    """The reader of stdout went away (``calibrate inspect F | head -1``): exit 141 with nothing on stderr.

    stdout is pointed at the null device first, so the interpreter's last flush of what is still
    buffered cannot fail again and print its own complaint.
    """
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, sys.stdout.fileno())
        os.close(null)
    except (OSError, ValueError, AttributeError):   # a stream without a descriptor (a test's): nothing to redirect
        pass
    sys.exit(EXIT_CLOSED_PIPE)


def _interrupted() -> None:
    """Ctrl-C: one line on stderr and exit 130 (an output folder being written is left as it was)."""
    try:
        click.echo("interrupted", err=True)
    except OSError:
        pass
    sys.exit(EXIT_INTERRUPTED)


class _LibraryErrors(click.Group):
    """Turn the library's own errors into a one-line message and exit status 1, Ctrl-C into 130 and a closed
    pipe into 141 (click's own handling would make both a 1, "Aborted!" or silence)."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        """click's standalone handling, but a Ctrl-C that reaches click (its parsing, before a command runs) is
        130 and ``interrupted`` too, not click's "Aborted!" and 1."""
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, False, **extra)
        try:
            code = super().main(args, prog_name, complete_var, False, **extra)
        except (click.exceptions.Abort, KeyboardInterrupt):
            _interrupted()
        except click.ClickException as exc:
            exc.show()
            sys.exit(exc.exit_code)
        sys.exit(code if isinstance(code, int) else 0)

    def invoke(self, ctx):
        try:
            from calibrate.errors import CalibrationError
            from calibrate.io.text import one_line
        except KeyboardInterrupt:
            _interrupted()
        try:
            return super().invoke(ctx)
        except CalibrationError as exc:
            raise click.ClickException(_safe(one_line(exc), err=True)) from exc
        except KeyboardInterrupt:
            _interrupted()
        except BrokenPipeError:
            _closed_pipe()


class _FiniteCommand(click.Command):
    """A command whose number options are finite: click's float types take 'nan' and 'inf', which reached files as
    NaN (``simulate arm --noise-mm nan``) or passed every check (``validate --tol-mm nan``)."""

    def parse_args(self, ctx, args):
        rest = super().parse_args(ctx, args)
        for param in self.params:
            value = ctx.params.get(param.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise click.BadParameter(f"expected a finite number, found {value}", ctx=ctx, param=param)
        return rest


class _Commands(click.Group):
    """A group of :class:`_FiniteCommand` (the ``simulate`` commands)."""

    command_class = _FiniteCommand


_LibraryErrors.command_class = _FiniteCommand


def _exit_table() -> str:
    """The epilog of ``calibrate --help``: the exit statuses, wrapped to fit 100 columns."""
    import textwrap

    lines = ["Exit status (every command):"]
    for status, meaning in EXIT_STATUSES:
        lines += textwrap.wrap(meaning, width=90, initial_indent=f"{status:>3}  ", subsequent_indent=" " * 5)
    return "\b\n" + "\n".join(lines)


@click.group(cls=_LibraryErrors, epilog=_exit_table(), context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(version=__version__, prog_name="calibrate")   # not looked up by distribution name
def main() -> None:
    """Calibrate robot arms and human hands from motion-capture recordings."""


def run(**options) -> None:
    """The ``calibrate`` script and ``python -m calibrate``: :func:`main`, then the process's exit.

    Before the interpreter shuts down, every object is moved out of the garbage collector's reach
    (``gc.freeze``): its last full collection would examine the ~30000 objects a calibration
    leaves (10 ms of a 0.36 s command) only to free memory the system takes back at once. Every
    output is written, closed and renamed into place by then; ``atexit`` handlers still run.
    """
    import gc

    if signal.getsignal(signal.SIGINT) is _interrupted_while_starting:
        signal.signal(signal.SIGINT, signal.default_int_handler)   # from here on Ctrl-C unwinds (OUT left as it was)
    try:
        main(**options)
    finally:
        gc.freeze()
        try:
            sys.stdout.flush()       # a reader gone during the last write: 141 as any other closed pipe
        except BrokenPipeError:
            _closed_pipe()


def _stderr_is_tty() -> bool:
    return sys.stderr.isatty()


def _progress(quiet: bool):
    """A progress printer for stderr on a terminal; None in scripts or with --quiet."""
    if quiet or not _stderr_is_tty():
        return None
    return lambda message: _echo(f"... {message}", err=True)


def _fmt(value: float, digits: int = 3) -> str:
    from calibrate.io.text import fixed

    return fixed(value, digits)   # never -0.000


#: the width terminal tables keep to
_WIDTH = 100


def _table_lines(rows: list[list[str]], header: list[str], *, indent: str = "", right: tuple[int, ...] = (),
                 width: int = _WIDTH, units: list[str] | None = None) -> list[str]:
    """A table for the terminal: columns two spaces apart (``right``: right-aligned), no trailing spaces;
    ``units``, a second header row under the names (so a column is as wide as its numbers, not its title).

    A last column that would pass ``width`` wraps onto continuation lines of its own (at least 24
    characters wide, so a long name is never cut into letters).
    """
    import textwrap

    rows = [[str(cell) for cell in row] for row in rows]
    heads = [header] + ([units] if units else [])
    widths = [max(len(cell) for cell in column) for column in zip(*heads, *rows)]
    start = len(indent) + sum(widths[:-1]) + 2 * (len(widths) - 1)
    if start + widths[-1] > width:
        widths[-1] = max(width - start, 24, len(header[-1]))

    def line(cells):
        return (indent + "  ".join(cell.rjust(w) if k in right else cell.ljust(w)
                                   for k, (cell, w) in enumerate(zip(cells, widths)))).rstrip()

    lines = [line(head) for head in heads] + [line(["-" * w for w in widths])]
    for row in rows:
        pieces = textwrap.wrap(row[-1], width=widths[-1], break_on_hyphens=False) or [""]
        lines.append(line(row[:-1] + pieces[:1]))
        lines += [line([""] * (len(row) - 1) + [piece]) for piece in pieces[1:]]
    return lines


def _print_table(rows: list[list[str]], header: list[str], **layout) -> None:
    for line in _table_lines(rows, header, **layout):
        _echo(line)


@main.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(exists=True, dir_okay=False))
@click.option("--json", "as_json", is_flag=True,
              help="Print one JSON document (schema urn:calibrate:schema:inspect:1) instead of tables.")
@click.option("--allow-truncated", is_flag=True, help="Read the whole frames of truncated files instead of refusing them.")
@click.option("--quiet", is_flag=True, help="Print nothing but errors (the exit status says whether every file reads).")
def inspect(files, as_json, allow_truncated, quiet):
    """Summarise C3D files (markers, frames, rate, units, missing samples, analogs, events) and ROS bags (topics,
    types, counts, rates, duration, and a draft of their [bags.<name>] declaration)."""
    from calibrate.errors import CaptureFormatError
    from calibrate.io.bag_layout import BAG_SUFFIXES
    from calibrate.io.c3d import read_c3d
    from calibrate.io.capture import describe
    from calibrate.io.text import one_line

    summaries, failed = [], 0
    for path in files:
        try:
            if path.lower().endswith(BAG_SUFFIXES):
                from calibrate.io.bag_inspect import bag_summary

                summaries.append(bag_summary(path))
                continue
            summaries.append(describe(read_c3d(path, allow_truncated=allow_truncated)))
        except CaptureFormatError as exc:
            failed += 1
            _echo(f"error: {one_line(exc)}", err=True)
            if as_json:
                summaries.append({"file": path, "error": str(exc)})
    if quiet:
        pass
    elif as_json:
        from calibrate.io.schemas import tagged

        _echo(json.dumps(tagged("inspect", {"files": summaries}), indent=1))
    else:
        for summary in summaries:
            (_print_bag_summary if "topics" in summary else _print_capture_summary)(summary)
    sys.exit(EXIT_REFUSED if failed else EXIT_DONE)


def _visible(value):
    """Every string in ``value`` with control characters shown as \\xNN (never sent to the terminal raw)."""
    from calibrate.io.text import visible

    if isinstance(value, str):
        return visible(value)
    if isinstance(value, dict):
        return {key: _visible(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_visible(item) for item in value]
    return value


def _print_bag_summary(s: dict) -> None:
    s = _visible(s)
    _echo(f"{s['file']}")
    _echo(f"  ROS {s['ros']} bag, {len(s['topics'])} topics, {s['duration_s']:.2f} s")
    rows = [[t["topic"], t["type"], str(t["count"]), f"{t['rate_hz']:.1f}"] for t in s["topics"]]
    if rows:
        _print_table(rows, ["topic", "type", "messages", "rate Hz"], indent="  ", right=(2, 3))
    for warning in s["warnings"]:
        _echo(f"  warning: {warning}")
    _echo("  a declaration for session.toml (put the joint names in the robot's order):")
    for line in s["declaration"].splitlines():
        _echo(f"    {line}".rstrip())


def _print_capture_summary(s: dict) -> None:
    s = _visible(s)
    _echo(f"{s['file']}")
    _echo(f"  {s['markers']} markers, {s['frames']} frames at {s['rate_hz']:g} Hz "
               f"({s['duration_s']:.2f} s from frame {s['first_frame']}); units '{s['units_read']}' -> m; "
               f"{100 * s['missing_share']:.1f}% samples missing")
    renamed = any(m["original"] != m["label"] for m in s["marker_missing"])
    rows = [[m["label"]] + ([m["original"] if m["original"] != m["label"] else ""] if renamed else [])
            + [f"{100 * m['missing_share']:.1f}"] for m in s["marker_missing"]]
    if rows:
        _print_table(rows, ["marker"] + (["as written"] if renamed else []) + ["missing %"], indent="  ",
                     right=(len(rows[0]) - 1,))
    if s["analogs"]:
        _echo(f"  {len(s['analogs'])} analog channels: " + ", ".join(
            f"{a['name']} [{a['unit'] or '-'}] {a['rate_hz']:g} Hz" for a in s["analogs"]))
    if s["events"]:
        _echo("  events: " + ", ".join(f"{e['label']}{' (' + e['context'] + ')' if e['context'] else ''} "
                                            f"{e['time_s']:.3f} s" for e in s["events"]))
    for warning in s["warnings"]:
        _echo(f"  warning: {warning}")
    _echo("")


@main.command()
@click.option("--json", "as_json", is_flag=True, help="Print one JSON document (schema urn:calibrate:schema:robots:1).")
@click.option("--quiet", is_flag=True, help="Print nothing but errors (every model is still loaded).")
def robots(as_json, quiet):
    """List the models available: shipped DH tables, example-robot-data arms and the shipped hand models."""
    from calibrate.errors import ModelError
    from calibrate.hand.model import load_hand, shipped_hands
    from calibrate.kinematics.chain import EXAMPLE_ROBOTS, load_model, shipped_robots

    rows = []
    for name in sorted(shipped_robots()):
        chain = load_model(name)
        rows.append({"name": name, "kind": "arm", "source": "robots/ (DH table" + (", coupled readings)" if chain.coupling else ")"),
                     "joints": chain.n_joints, "types": "".join(j.kind[0].upper() for j in chain.joints),
                     "coupled": chain.coupling is not None})
    for name in EXAMPLE_ROBOTS:
        try:
            chain = load_model(name)
            rows.append({"name": name, "kind": "arm", "source": f"example-robot-data ({chain.root_link} -> {chain.tip_link})",
                         "joints": chain.n_joints, "types": "".join(j.kind[0].upper() for j in chain.joints),
                         "coupled": False})
        except ModelError as exc:
            rows.append({"name": name, "kind": "arm", "source": f"unavailable: {exc}", "joints": 0, "types": "", "coupled": False})
    for name in shipped_hands():
        hand_model = load_hand(name)
        rows.append({"name": name, "kind": "hand", "source": f"robots/ (hand model: {len(hand_model.fingers)} fingers of "
                     "4 revolute joints; calibrate hand, simulate hand --hand)", "joints": 4 * len(hand_model.fingers),
                     "types": "R" * 4 * len(hand_model.fingers), "coupled": False})
    if quiet:
        return
    if as_json:
        from calibrate.io.schemas import tagged

        _echo(json.dumps(tagged("robots", {"robots": rows}), indent=1))
    else:
        # (a long run of one joint type, a hand's 20 R, as "20 x R": the source keeps its room)
        _print_table([[r["name"], r["kind"], str(r["joints"]), r["types"] if len(set(r["types"])) != 1 or
                       len(r["types"]) <= 8 else f"{len(r['types'])} x {r['types'][0]}", r["source"]] for r in rows],
                     ["name", "kind", "joints", "types", "source"], right=(2,))


def _outcome(verdict: str | None, spec_result: str | None) -> int:
    """The exit status of a written calibration: 3 for a failed verdict or a FAILED spec, 4 for a criterion not
    judged, else 0 (``ok`` and ``suspect`` are usable)."""
    if verdict == "failed" or spec_result == "FAIL":
        return EXIT_NOT_ACCEPTABLE
    return EXIT_NOT_JUDGED if spec_result == "NOT JUDGED" else EXIT_DONE


def _not_acceptable(verdict: str | None, reasons, spec: dict | None, document: str, shown: bool,
                    what: str = "the calibration failed its checks (verdict 'failed'") -> None:
    """On stderr, why a written calibration is not usable (exit 3 or 4): the failed verdict, the spec's failing
    criteria. ``shown``: the summary above printed the reasons; else (``--quiet``, ``--json``) they follow here."""
    from calibrate.arm.report import spec_result_text
    from calibrate.io.text import one_line

    if verdict == "failed":
        where = "above" if shown else "below"
        _echo(f"error: {what}; reasons {where} and in {document}); the outputs are written for inspection", err=True)
        if not shown:
            for reason in reasons:
                _echo(f"  {one_line(reason)}", err=True)
    if not shown and spec and spec["result"] != "PASS":
        _echo(f"error: {one_line(spec_result_text(spec))}; the outputs are written for inspection", err=True)


@main.command()
@click.argument("robot")
@click.option("--root", default=None, help="URDF: the first link of the chain (default: the URDF's root).")
@click.option("--tip", default=None, help="URDF: the last link of the chain (default: the deepest link).")
@click.option("-o", "--output", default=None, type=click.Path(dir_okay=False), help="Write the DH table to this file.")
@click.option("--session", default=None, type=click.Path(), help="Set this session's sweeps beside the joints.")
@click.option("--allow-outside", is_flag=True, help="With --session: accept captures outside the session folder.")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def nominal(robot, root, tip, output, session, allow_outside, quiet):
    """Print (and with -o write) the DH table of ROBOT in the robots/ format.

    ROBOT is a URDF (with --root and --tip), a .toml DH table, a robots/ name or an
    example-robot-data name. The table is parsed back and its tool point compared with the
    chain's at 1000 random configurations; the largest difference is printed. With --session,
    each sweep's declared sense and range is printed beside the joint it moves (as # comments,
    so the output stays a valid DH table file).
    """
    import numpy as np

    from calibrate.io.nominal import nominal_report, sense_lines

    report = nominal_report(robot, np.random.default_rng(0), root=root, tip=tip, session=session, output=output,
                            allow_outside=allow_outside)
    if quiet:
        return
    _echo(report.table.text, nl=False)
    _echo(f"# forward kinematics of this table vs {report.table.chain.source or robot}: largest tool point "
               f"difference {report.table.fk_error:.1e} m over {report.table.configurations} random configurations")
    for line in sense_lines(report):
        _echo(line)
    if report.written:
        _echo(f"# wrote {report.written}")


@main.command()
@click.argument("sessions", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Folder for the results (with several sessions: one sub-folder per session, and summary.csv/.html).")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Worker processes when several sessions are given.")
@click.option("--method", type=click.Choice(["fused", "thesis"]), default="fused", show_default=True,
              help="fused: all markers of a sweep in one maximum-likelihood fit; thesis: the seed's procedure.")
@click.option("--circle-fit", type=click.Choice(["kasa", "pratt", "taubin", "hyper", "geometric"]), default=None,
              help="With --method thesis: the circle fit per marker (default kasa, the seed's).")
@click.option("--nominal", default=None, help="Nominal model for the gauge and the comparison (default: the session's "
              "robot); another robot (other joints, or geometry off by more than 50 mm / 10 deg) is refused, exit 2.")
@click.option("--parallel", type=float, default=1e-6, show_default=True, help="| |cos| - 1 | below which axes are parallel.")
@click.option("--near-parallel", type=float, default=1e-3, show_default=True,
              help="| |cos| - 1 | up to which axes are near parallel (Hayati rows).")
@click.option("--refine/--no-refine", default=True, show_default=True,
              help="fused only: refine everything at once over all samples of all sweeps.")
@click.option("--tolerance-mm", type=click.FloatRange(min=0.0), default=0.0, show_default=True,
              help="A sweep's structure beyond its own fit (or its fit's beyond the noise) up to this RMS is reported "
                   "as 'effects beyond the model', not a reason for a suspect verdict (failed is never tolerated).")
@click.option("--geometric-only", is_flag=True,
              help="fused+refine: a rigid model only (no joint compliance under gravity, which is otherwise identified "
                   "where the nominal declares masses and the data support it).")
@click.option("--allow-outside", is_flag=True,
              help="Accept captures outside the session folder (one session at a time; docs/sessions.md, 'Paths in session files').")
@click.option("--spec", "spec_file", default=None, type=click.Path(exists=True, dir_okay=False),
              help="Tolerance spec (spec.toml): PASS/FAIL per criterion in the report; exit 3 on FAIL, 4 when a "
                   "criterion cannot be judged.")
@click.option("--urdf-root", type=click.Choice(["world", "base"]), default="world", show_default=True,
              help="Root robot.urdf at the capture frame (world) or at the robot's base link (base).")
@click.option("--json", "as_json", is_flag=True,
              help="Print report.json's document (several sessions: JSON Lines, one object per session as it "
                   "finishes) instead of the summary.")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def arm(sessions, output, jobs, method, circle_fit, nominal, parallel, near_parallel, refine, tolerance_mm,
        geometric_only, allow_outside, spec_file, urdf_root, as_json, quiet):
    """Calibrate an arm from SESSION folders (session.toml + one C3D file per joint sweep).

    One session writes into OUTPUT; several write into OUTPUT/<session folder name> each plus
    OUTPUT/summary.csv and summary.html, a line per session as it finishes, a failing session
    (whatever the error) does not stop the others, and the exit status is the most severe of
    theirs (1, then 3, then 4). Exit status: 0 done, 1 refused, 2 usage, 3 verdict failed or spec
    FAIL (written for inspection), 4 a spec criterion not judged.
    """
    from calibrate.arm.outputs import run_arm, summary_lines
    from calibrate.io.text import wrapped
    from calibrate.arm.pipeline import ArmOptions
    from calibrate.arm.report import result_line
    from calibrate.arm.spec import load_spec
    from calibrate.arm.validate import WrongRobotError, check_same_robot
    from calibrate.io.session import load_arm_session
    from calibrate.kinematics.chain import load_model
    from calibrate.kinematics.dh import ParallelThresholds

    if circle_fit and method != "thesis":
        raise click.BadParameter("--circle-fit applies to --method thesis (the fused fit needs no circle fit)",
                                 param_hint="--circle-fit")
    options = ArmOptions(method=method, circle_fit=circle_fit, refine=refine, compliance=not geometric_only,
                         tolerance=tolerance_mm * 1e-3, thresholds=ParallelThresholds(parallel=parallel, near_parallel=near_parallel))
    spec = load_spec(spec_file) if spec_file else None
    if len(sessions) > 1:
        if nominal:
            raise click.BadParameter("--nominal applies to one session at a time", param_hint="--nominal")
        if allow_outside:
            raise click.BadParameter("--allow-outside applies to one session at a time", param_hint="--allow-outside")
        from calibrate.arm.batch import batch_rows, calibrate_sessions

        def finished(result):
            if result.error:
                _echo(f"error: {result.session}: {result.error}", err=True)
            if as_json:                             # JSON Lines: one object per session, as it finishes
                from calibrate.io.schemas import tagged

                _echo(json.dumps(tagged("batch", batch_rows([result])[0])))
            elif not quiet and not result.error:
                spec_text = f", spec {result.spec}" if result.spec else ""
                _echo(f"{result.session} -> {result.out} ({result.method}, verdict {result.verdict}{spec_text})")

        results = calibrate_sessions(sessions, output, options, jobs=jobs, spec=spec, urdf_root=urdf_root,
                                     on_result=finished)
        failed = sum(1 for r in results if r.error or r.verdict == "failed")
        if not quiet and not as_json:
            _echo(f"{len(results) - failed} of {len(results)} sessions calibrated; summary in {output}/summary.csv, "
                  "summary.html")
        # the most severe session decides: refused (1), then not acceptable (3), then not judged (4)
        sys.exit(worst_exit(EXIT_REFUSED if r.error else _outcome(r.verdict, r.spec) for r in results))
    loaded = load_arm_session(sessions[0], allow_outside=allow_outside)
    nominal_model = load_model(nominal, base_dir=".") if nominal else None
    if nominal_model is not None:
        try:
            check_same_robot(loaded.model, nominal_model, loaded.home)
        except WrongRobotError as exc:
            raise click.BadParameter(_safe(str(exc), err=True), param_hint="--nominal") from exc
    written = run_arm(loaded, options, output, nominal=nominal_model, progress=_progress(quiet or as_json), spec=spec,
                      urdf_root=urdf_root)
    calibration = written.calibration
    verdict, spec_figures = calibration.verdict, written.report.get("spec")
    if as_json:
        _echo(json.dumps(written.report, indent=1))
    elif not quiet:
        for line in wrapped(summary_lines(calibration, report=written.report, ascii=_ascii_terminal())):
            _echo(_visible(line))
        _echo(f"wrote {written.out}/" + ", ".join(written.files))
        _echo(_visible(result_line(verdict.status, len(verdict.reasons), spec_figures)))   # the last line: the truth
    status = _outcome(verdict.status, written.spec_result)
    if status != EXIT_DONE:
        _not_acceptable(verdict.status, verdict.reasons, spec_figures, f"{output}/calibration.json",
                        shown=not (quiet or as_json))
    sys.exit(status)


@main.command()
@click.argument("session", type=click.Path(exists=True))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False), help="Folder for the results.")
@click.option("--method", type=click.Choice(["fused", "thesis"]), default="fused", show_default=True,
              help="fused: the whole hand and the glove sensors in one maximum-likelihood fit; thesis: the seed's "
                   "recursive circle fits.")
@click.option("--circle-fit", type=click.Choice(["kasa", "pratt", "taubin", "hyper", "geometric"]), default=None,
              help="Circle fit of the recursion (default: kasa for thesis, the seed's; hyper for the fused start).")
@click.option("--degree", type=click.IntRange(1, 9), default=None,
              help="Degree of every sensor curve (default: cross-validated up to --max-degree; the sensors in "
                   "the joint fit take --max-degree).")
@click.option("--max-degree", type=click.IntRange(1, 9), default=5, show_default=True,
              help="Largest degree the cross-validation tries.")
@click.option("--allow-outside", is_flag=True, help="Accept a capture outside the session folder (docs/sessions.md, 'Paths in session files').")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as one JSON document instead of text.")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def hand(session, output, method, circle_fit, degree, max_degree, allow_outside, as_json, quiet):
    """Calibrate a glove user's hand model and glove sensors from SESSION (hand.toml + one C3D file).

    Writes hand.json, hand.urdf, dh.md and report.html into OUTPUT. A failed verdict exits 3 with
    the outputs written for inspection; input that cannot be used exits 1, nothing written.
    """
    from calibrate.hand.outputs import hand_summary_dict, run_hand, summary_lines
    from calibrate.io.text import wrapped
    from calibrate.hand.pipeline import HandOptions
    from calibrate.io.session import load_hand_session

    from calibrate.hand.heap import kept_heap

    loaded = load_hand_session(session, allow_outside=allow_outside)
    with kept_heap():   # this process's malloc keeps freed blocks meanwhile: a process-wide setting, so here only
        calibration = run_hand(loaded, HandOptions(method=method, circle_fit=circle_fit, degree=degree,
                                                   max_degree=max_degree), output, progress=_progress(quiet or as_json))
    if as_json:
        from calibrate.hand.outputs import hand_document

        _echo(json.dumps(hand_summary_dict(hand_document(calibration)), indent=1))
    elif not quiet:
        for line in wrapped(summary_lines(calibration, ascii=_ascii_terminal())):
            _echo(_visible(line))
        _echo(f"wrote {output}/hand.json, hand.urdf, dh.md, report.html")
    if calibration.verdict.status == "failed":
        _not_acceptable("failed", calibration.verdict.reasons, None, f"{output}/hand.json", shown=not (quiet or as_json))
        sys.exit(EXIT_NOT_ACCEPTABLE)


@main.command()
@click.argument("out", type=click.Path(exists=True, file_okay=False))
@click.option("--spec", "spec_file", default=None, type=click.Path(exists=True, dir_okay=False),
              help="Judge the arm calibration against this tolerance spec (default: the spec it was calibrated with).")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def report(out, spec_file, quiet):
    """Rewrite the report of OUT from its calibration.json (arm) or hand.json (hand) alone.

    Exit status as calibrate arm's: 3 when the verdict is failed or the spec FAILS, 4 when a
    criterion cannot be judged (the report is rewritten all the same).
    """
    from pathlib import Path

    from calibrate.arm.document import read_calibration_document
    from calibrate.arm.outputs import write_report
    from calibrate.arm.report import report_dict, result_line, summary_lines
    from calibrate.io.text import wrapped
    from calibrate.arm.spec import load_spec

    if (Path(out) / "hand.json").is_file() and not (Path(out) / "calibration.json").is_file():
        if spec_file:
            raise click.BadParameter("a spec judges arm calibrations only", param_hint="--spec")
        from calibrate.hand.outputs import read_hand_document, write_hand_report

        folder = write_hand_report(out)
        verdict = read_hand_document(folder)[1].get("verdict") or {}
        if not quiet:
            _echo(f"wrote {folder}/report.html")
            _echo(result_line(verdict.get("status"), len(verdict.get("reasons") or []), None, reasons_shown=False))
        status = _outcome(verdict.get("status"), None)
        if status != EXIT_DONE:
            _not_acceptable(verdict.get("status"), verdict.get("reasons") or [], None, f"{folder}/hand.json", shown=False)
        sys.exit(status)
    spec = load_spec(spec_file) if spec_file else None
    folder = write_report(out, spec=spec)
    _, document = read_calibration_document(folder)
    if spec is not None:
        document = dict(document, spec=spec.to_dict())
    figures = report_dict(document)
    verdict, spec_figures = figures["verdict"] or {}, figures["spec"]
    if not quiet:
        for line in wrapped(summary_lines(document)):
            _echo(_visible(line))
        _echo(f"wrote {folder}/report.html, report.json")
        _echo(_visible(result_line(verdict.get("status"), len(verdict.get("reasons") or []), spec_figures,
                                   reasons_shown=False)))
    status = _outcome(verdict.get("status"), (spec_figures or {}).get("result"))
    if status != EXIT_DONE:
        # the reasons: the summary above names none; the spec's failing criteria: only when it was not printed
        _not_acceptable(verdict.get("status"), verdict.get("reasons") or [], spec_figures if quiet else None,
                        f"{folder}/calibration.json", shown=False)
    sys.exit(status)


@main.command("track")
@click.argument("hand_out", type=click.Path(exists=True))
@click.argument("trial", type=click.Path(exists=True, dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False), help="Folder for the results.")
@click.option("--method", type=click.Choice(["default", "thesis"]), default="default", show_default=True,
              help="default: iterated EKF, occluded markers dropped, joint limits, the calibration's noise; "
                   "thesis: the seed's switching EKF as written (section 3.2).")
@click.option("--smooth", is_flag=True, help="default method: Rauch-Tung-Striebel smoothing after the filter "
              "(uses the whole trial; for offline analysis).")
@click.option("--noise-mm", type=click.FloatRange(min=0.0), default=None,
              help="Marker noise per coordinate (default: the calibration's estimate).")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def track_command(hand_out, trial, output, method, smooth, noise_mm, quiet):
    """Track a calibrated glove user's finger angles through TRIAL (a C3D) with the calibration HAND_OUT.

    HAND_OUT is the output folder of calibrate hand (its hand.json); TRIAL must hold the same marker
    labels and glove channels. Writes angles.csv, track.json and report.html into OUTPUT; nothing
    is written when tracking fails.
    """
    from calibrate.observe.track import TrackOptions, track_hand
    from calibrate.observe.track_outputs import (check_track_output, status_lines, summary_lines, track_dict, track_status,
                                              write_track_outputs)
    from calibrate.io.text import wrapped

    if smooth and method == "thesis":
        raise click.BadParameter("the seed's filter is causal; --smooth applies to --method default",
                                 param_hint="--smooth")
    check_track_output(hand_out, trial, output)
    progress = _progress(quiet)
    result = track_hand(hand_out, trial, TrackOptions(method=method, smooth=smooth,
                                                 marker_noise=None if noise_mm is None else noise_mm * 1e-3),
                   progress=progress)
    if progress:
        progress(f"writing {output}")
    out = write_track_outputs(result, output)
    if not quiet:
        for line in wrapped(summary_lines(result)):
            _echo(line)
        _echo(f"wrote {out}/angles.csv, track.json, report.html")
        for line in status_lines(result):      # last, so the tail of a log says how the track came out
            _echo(line)
    status, reasons = track_status(track_dict(result))
    if status == "failed":                      # written for inspection, not acceptable: 3
        if quiet:                               # (else the status and its reasons are the output's last lines)
            _not_acceptable("failed", reasons, None, f"{out}/track.json", shown=False,
                            what="the track failed its checks (status 'failed'")
        sys.exit(EXIT_NOT_ACCEPTABLE)


@main.command("correct")
@click.argument("track_out", type=click.Path(exists=True))
@click.argument("scene", type=click.Path(exists=True))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False), help="Folder for the results.")
@click.option("--orient", type=click.IntRange(min=0, max=5), default=2, show_default=True,
              help="How many inconsistent touching fingers also get their pad normal aligned with the object's "
                   "(the seed's 2: its solver was faster and steadier with the orientation of one or two fingers).")
@click.option("--max-sigma", type=click.FloatRange(min=0.0, min_open=True), default=10.0, show_default=True,
              help="A correction farther from the measurement (in its own standard deviations) is refused: the frame "
                   "stays as measured.")
@click.option("--collision-free", is_flag=True,
              help="Also move the palm and the proximal and middle phalanges out of the objects, in the null space of "
                   "the fingertips' task (the seed's eq. 4.7); every frame where one stays inside is reported.")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def correct_command(track_out, scene, output, orient, max_sigma, collision_free, quiet):
    """Make the hand of TRACK_OUT (a calibrate track folder) consistent with the fingertip forces of SCENE.

    SCENE is a scene.toml (docs/correct.md): the objects' meshes and poses, the forces, the pads. Per frame and
    finger the measured contact (force above the threshold) is compared with the modelled one (the pad within its
    thickness of an object); where they disagree the hand pose and finger joints are corrected (the seed's
    Algorithm 1). Writes angles.csv, hand_pose.csv, correct.json and report.html into OUTPUT.
    """
    from calibrate.observe.correct import CorrectOptions
    from calibrate.observe.correct_outputs import check_correct_output, run_correct, summary_lines, write_correct_outputs

    check_correct_output(track_out, scene, output)
    options = CorrectOptions(orient=orient, max_sigma=max_sigma, collision_free=collision_free)
    result = run_correct(track_out, scene, options, progress=_progress(quiet))
    out = write_correct_outputs(result, output)
    if not quiet:
        _echo(f"wrote {out}/angles.csv, hand_pose.csv, correct.json, report.html")
        for line in summary_lines(result):
            _echo(line)


@main.command("validate")
@click.argument("out", type=click.Path(exists=True))
@click.option("--against", default=None, help="Nominal model: a robots/ name, an example-robot-data name, a URDF or DH file.")
@click.option("--poses", default=None, type=click.Path(exists=True), help="Held-out poses: a session folder or a C3D with channels "
              "q1..qn (with --against: both checks, exit 0 only when both pass).")
@click.option("--tol-mm", type=click.FloatRange(min=0.0), default=1.0, show_default=True,
              help="Tolerance of lengths: DH a and d, axis positions, the tool point, the TCP at each pose (mm).")
@click.option("--tol-deg", type=click.FloatRange(min=0.0), default=0.1, show_default=True,
              help="Tolerance of angles: DH alpha, theta and beta, axis directions (degrees).")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON (mm and degrees, keys name their units).")
@click.option("--allow-outside", is_flag=True,
              help="Accept held-out captures outside the --poses session's folder (docs/sessions.md, 'Paths in session files').")
@click.option("--quiet", is_flag=True, help="Print nothing but errors (the exit status says pass or fail).")
def validate_command(out, against, poses, tol_mm, tol_deg, as_json, allow_outside, quiet):
    """Check a calibration (OUT of calibrate arm): exit 0 within tolerance, 3 outside it, 1 on input that cannot be
    used, 2 on a usage error or an --against that is another robot."""
    from calibrate.arm.validate import WrongRobotError, validate

    if against is None and poses is None:
        raise click.UsageError("give --against (a nominal model), --poses (a session or C3D file), or both")
    try:
        result = validate(out, against=against, poses=poses, tol_mm=tol_mm, tol_deg=tol_deg, allow_outside=allow_outside)
    except WrongRobotError as exc:
        raise click.BadParameter(_safe(str(exc), err=True), param_hint="--against") from exc
    if quiet:
        pass
    elif as_json:
        _echo(json.dumps(result.to_dict(), indent=1))
    else:
        _print_validation(result)
    if not result.passed and (quiet or as_json):   # the failures were not printed above: here, one a line
        _echo(f"error: outside tolerance ({len(result.failures)} failing):", err=True)
        for failure in result.failures:
            _echo(f"  fails: {_visible(failure)}", err=True)
    sys.exit(EXIT_DONE if result.passed else EXIT_NOT_ACCEPTABLE)


_NOT_JUDGED = {"gauge": "gauge", "convention": "conv."}


def _print_validation(result) -> None:
    import math

    tolerance = result.tolerance
    limits = f"tolerance {tolerance.length * 1e3:g} mm, {math.degrees(tolerance.angle):g} deg"
    kinds = " and ".join(check.kind for check in result.checks)
    _echo(f"{'PASS' if result.passed else 'FAIL'}: {kinds} check{'s' if len(result.checks) > 1 else ''} ({limits})")
    nominal = result.nominal
    if nominal is not None:
        _echo(f"{'PASS' if nominal.passed else 'FAIL'}: nominal check against {nominal.against}")

        def cell(joint, key, digits):
            status = joint.status.get(key, "identified")
            if status != "identified":
                return f"({_NOT_JUDGED.get(status, status)})"
            value = joint.differences[key]
            return _fmt(math.degrees(value) if key in ("alpha", "theta", "beta") else value * 1e3, digits)

        rows = [[str(j.joint), j.name, _fmt(math.degrees(j.direction_rad), 4),
                 "-" if j.position_m is None else _fmt(j.position_m * 1e3, 3),
                 cell(j, "a", 3), cell(j, "alpha", 4), cell(j, "d", 3), cell(j, "theta", 4), cell(j, "beta", 4),
                 "ok" if j.passed else "FAIL"] for j in nominal.joints]
        _print_table(rows, ["joint", "name", "axis dir", "axis pos", "da", "dalpha", "dd", "dtheta", "dbeta", "verdict"],
                     units=["", "", "deg", "mm", "mm", "deg", "mm", "deg", "deg", ""], right=tuple(range(2, 9)))
        if any(v != "identified" for j in nominal.joints for v in j.status.values()):
            _echo("(gauge): gauge, not judged (set by the nominal: frame 0 on axis 1, the last row)")
            _echo("(conv.): fixed by the convention, not judged")
        _echo(f"base alignment removed: {nominal.alignment['translation_m'] * 1e3:.3f} mm, "
              f"{math.degrees(nominal.alignment['rotation_rad']):.4f} deg")
        tcp = nominal.tcp
        _echo(f"TCP deviation over {tcp['configurations']} configurations: mean {tcp['mean_m'] * 1e3:.3f} mm, "
              f"RMS {tcp['rms_m'] * 1e3:.3f} mm, max {tcp['max_m'] * 1e3:.3f} mm")
    check = result.poses
    if check is not None:
        _echo(f"{'PASS' if check.passed else 'FAIL'}: poses check against {check.against}")
        if check.fitted:
            _echo(f"not held out: the calibration fitted {', '.join(_safe(f) for f in check.fitted)} (calibration.json's "
                  "inputs): these errors are in-sample, not a prediction")
        else:
            _echo("held out: no capture checked is one the calibration fitted")
        tcp = check.tcp
        _echo(f"TCP error at {tcp['poses']} poses: mean {tcp['mean_m'] * 1e3:.3f} mm, RMS {tcp['rms_m'] * 1e3:.3f} mm, "
              f"max {tcp['max_m'] * 1e3:.3f} mm")
        for label, m in check.markers.items():
            _echo(f"  marker {_safe(label)}: {m['samples']} samples, RMS {m['rms_m'] * 1e3:.3f} mm, "
                  f"max {m['max_m'] * 1e3:.3f} mm")
    for failure in result.failures:
        _echo(f"  fails: {failure}")


@main.command()
@click.argument("out", type=click.Path(exists=True))
@click.option("--program", type=click.Path(exists=True, dir_okay=False), default=None,
              help="CSV of joint configurations q1..qn written with the nominal model (session joint units).")
@click.option("--targets", type=click.Path(exists=True, dir_okay=False), default=None,
              help="CSV of tool targets x, y, z (mm) and rx, ry, rz (deg, URDF rpy) in the nominal base frame.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="The corrected table (CSV).")
@click.option("--position-only", is_flag=True, help="Compensate the tool point only; the orientation is free.")
@click.option("--null-space", type=click.Choice(["none", "mid-range", "nearest"]), default="none", show_default=True,
              help="Secondary task of redundant problems (7 joints, or --position-only).")
@click.option("--tool", type=click.Choice(["auto", "marker", "nominal"]), default="auto", show_default=True,
              help="The tool point: the calibrated one (the TCP marker), the nominal one on the calibrated last link, "
                   "or auto: the marker unless it lies more than 10 mm from the nominal tool point.")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def compensate(out, program, targets, output, position_only, null_space, tool, quiet):
    """Joint commands (or targets) that bring the calibrated robot of OUT to where the nominal model meant."""
    from calibrate.arm.compensate import compensate as compensate_table
    from calibrate.arm.compensate import summary_lines
    from calibrate.io.text import wrapped

    if (program is None) == (targets is None):
        raise click.UsageError("give exactly one of --program or --targets")
    result = compensate_table(out, program=program, targets=targets, output=output, position_only=position_only,
                              null_space=None if null_space == "none" else null_space, tool=tool)
    if not quiet:
        for line in wrapped(summary_lines(result, output)):
            _echo(line)


@main.command("plan")
@click.argument("robot")
@click.option("--cell", "cell_file", required=True, type=click.Path(exists=True, dir_okay=False), help="The cell's cell.toml.")
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False), help="Plan directory to write.")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def plan_command(robot, cell_file, output, quiet):
    """Plan a calibration of ROBOT in a cell: the sweeps, frames and markers minimising the predicted TCP error."""
    from calibrate.kinematics.chain import load_model
    from calibrate.plan.cell import read_cell
    from calibrate.plan.outputs import summary_lines, write_plan
    from calibrate.plan.pipeline import make_plan

    nominal = load_model(robot)
    result = make_plan(robot, nominal, read_cell(cell_file, nominal))
    write_plan(result, output)
    if not quiet:
        for line in summary_lines(result, output):
            _echo(line)


@main.group(cls=_Commands)
def simulate():
    """Make synthetic calibration sessions with known truth."""


def _floats(text: str | None, what: str) -> list[float] | None:
    if text is None:
        return None
    try:
        if any(not part.strip() for part in text.split(",")) and "," in text:
            raise ValueError("an empty entry")          # '1,,2' or a trailing comma: not silently one fewer
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise click.BadParameter(f"expected numbers separated by commas, found '{text}'", param_hint=what)
    if not all(math.isfinite(v) for v in values):
        raise click.BadParameter(f"expected finite values, found '{text}'", param_hint=what)
    return values


@simulate.command("arm")
@click.argument("robot")
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False), help="Session directory to write.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of every random choice.")
@click.option("--frames", type=click.IntRange(10, 65535), default=500, show_default=True, help="Frames per sweep.")
@click.option("--rate", type=click.FloatRange(min=1.0), default=100.0, show_default=True, help="Frame rate, Hz.")
@click.option("--dwell-s", type=click.FloatRange(min=0.0), default=0.0, show_default=True,
              help="Seconds the arm rests at home before each sweep and at its end after it, within --frames.")
@click.option("--markers-per-link", type=click.IntRange(0, 20), default=2, show_default=True,
              help="Markers on each link (besides TCP).")
@click.option("--last-link-markers", type=click.IntRange(0, 20), default=None,
              help="Markers on the last link besides TCP (default: --markers-per-link).")
@click.option("--tcp/--no-tcp", default=True, show_default=True, help="A marker 'TCP' at the tool point.")
@click.option("--noise-mm", type=click.FloatRange(min=0.0), default=0.5, show_default=True, help="Marker noise per coordinate.")
@click.option("--placement-mm", type=click.FloatRange(min=0.0), default=2.0, show_default=True, help="Joint placement error (std).")
@click.option("--placement-deg", type=click.FloatRange(min=0.0), default=0.5, show_default=True, help="Joint placement rotation error (std).")
@click.option("--max-sweep-deg", type=click.FloatRange(min=1.0, max=360.0), default=170.0, show_default=True,
              help="Largest sweep of a joint from home towards its farther limit, degrees.")
@click.option("--dropout", type=click.FloatRange(0.0, 0.9), default=0.0, show_default=True, help="Share of samples missing at random.")
@click.option("--occlusions", type=click.IntRange(0, 100), default=0, show_default=True, help="Occlusion bursts per marker per sweep.")
@click.option("--frame-offset-mm", default=None, help="Constant offset of the capture frame, 'x,y,z'.")
@click.option("--validation-poses", type=click.IntRange(0, 10000), default=0, show_default=True,
              help="Held-out static poses to record in validation.c3d (needs --tcp).")
@click.option("--readings", is_flag=True, help="Record per-frame joint readings as analog channels q1..qn.")
@click.option("--home", default=None, help="Home readings, comma-separated (deg; m for prismatic joints).")
@click.option("--compliance", default=None,
              help="Joint compliance under gravity, comma-separated, one per joint, rad/(N m): each joint deflects by "
                   "c times its gravity torque from the robot file's masses (URDF inertials or DH mass/centre).")
@click.option("--backlash-deg", default=None,
              help="Joint backlash, comma-separated, one per joint, degrees: each joint sits half of it to the side its "
                   "gravity torque pushes, a negative value to the other side (needs the robot file's masses, as --compliance).")
@click.option("--root", default=None, help="URDF only: first link of the chain.")
@click.option("--tip", default=None, help="URDF only: last link of the chain.")
@click.option("--bag", type=click.Choice(["ros1", "ros2"]), default=None,
              help="Write the captures as ROS bags (joint states and one PointStamped topic per marker at --rate) "
                   "instead of C3D files; needs the extra 'ros'.")
@click.option("--latency-ms", type=click.FloatRange(-100.0, 100.0), default=15.0, show_default=True,
              help="With --bag: how much later the markers are stamped than the joint states.")
@click.option("--joint-rate", type=click.FloatRange(min=1.0), default=100.0, show_default=True,
              help="With --bag: rate of the joint states, Hz.")
@click.option("--plan", "plan_dir", default=None, type=click.Path(exists=True, file_okay=False),
              help="A folder of calibrate plan: its sweeps, frames, markers, noise and field of view replace those options.")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def simulate_arm_command(robot, output, seed, frames, rate, dwell_s, markers_per_link, last_link_markers, tcp, noise_mm, placement_mm,
                         placement_deg, max_sweep_deg, dropout, occlusions, frame_offset_mm, validation_poses,
                         readings, home, compliance, backlash_deg, root, tip, bag, latency_ms, joint_rate, plan_dir, quiet):
    """Simulate a one-joint-at-a-time session of a perturbed ROBOT and write it with its truth."""
    import math

    import numpy as np

    from calibrate.kinematics.chain import load_model
    from calibrate.simulate.arm import ArmSimulationOptions, OptionError, dwell_frames, simulate_arm, write_arm_session

    nominal = load_model(robot, root=root, tip=tip)
    offset = _floats(frame_offset_mm, "--frame-offset-mm") or [0.0, 0.0, 0.0]
    if len(offset) != 3:
        raise click.BadParameter("expected three numbers x,y,z", param_hint="--frame-offset-mm")
    home_values = _floats(home, "--home")
    if home_values is not None:
        if len(home_values) != nominal.n_joints:
            raise click.BadParameter(f"expected {nominal.n_joints} readings, found {len(home_values)}", param_hint="--home")
        home_values = [math.radians(v) if j.kind == "revolute" else v for v, j in zip(home_values, nominal.joints)]
    options = ArmSimulationOptions(frames=frames, rate=rate, dwell=dwell_s, markers_per_link=markers_per_link,
                                   last_link_markers=last_link_markers, tcp_marker=tcp,
                                   noise=noise_mm * 1e-3, placement_translation=placement_mm * 1e-3,
                                   placement_rotation=math.radians(placement_deg),
                                   max_sweep=math.radians(max_sweep_deg), dropout=dropout,
                                   occlusion_bursts=occlusions, frame_offset=tuple(v * 1e-3 for v in offset),
                                   validation_poses=validation_poses, readings=readings,
                                   compliance=tuple(_floats(compliance, "--compliance") or ()),
                                   backlash=tuple(math.radians(v) for v in _floats(backlash_deg, "--backlash-deg") or ()))
    flags = {"dwell": "--dwell-s", "compliance": "--compliance", "backlash": "--backlash-deg"}
    command = " ".join(["calibrate"] + sys.argv[1:]) if sys.argv and sys.argv[0].endswith("calibrate") else ""
    if plan_dir is not None:
        from calibrate.plan.outputs import read_plan, simulate_plan

        sim = simulate_plan(read_plan(plan_dir), nominal, robot, seed, options)
        comment, what = f"Simulated by calibrate from the plan {plan_dir} (seed {seed}).", "the plan's"
    else:
        try:
            dwell_frames(options)        # dwells that leave a sweep no motion, before any work
            sim = simulate_arm(nominal, np.random.default_rng(seed), robot=robot, options=options, home=home_values,
                               seed=seed)
        except OptionError as exc:       # a count that is not the robot's, a robot without masses (the file's own: ModelError)
            raise click.BadParameter(str(exc), param_hint=flags[exc.option]) from None
        comment = f"Simulated by calibrate (seed {seed}). {command}".strip()
        what = f"{frames} frames per sweep, noise {noise_mm:g} mm"
    if bag is None:
        path = write_arm_session(sim, output, comment=comment)
    else:
        from calibrate.simulate.bag import write_bag_session

        path = write_bag_session(sim, output, np.random.default_rng([seed, 1]), ros=int(bag[-1]), latency=latency_ms * 1e-3,
                                 joint_rate=joint_rate, comment=comment)
    if not quiet:
        _echo(f"wrote {path} with {len(sim.captures)} captures, {len(sim.marker_links)} markers ({what})")


@simulate.command("hand")
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False), help="Session directory to write.")
@click.option("--hand", "hand_name", default="hand_default", show_default=True, help="A robots/ hand or a hand TOML file.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of every random choice.")
@click.option("--frames", type=click.IntRange(100, 65535), default=1200, show_default=True,
              help="Frames of the capture.")
@click.option("--rate", type=click.FloatRange(min=1.0), default=60.0, show_default=True, help="Frame rate, Hz (the glove's too).")
@click.option("--cycles", type=click.IntRange(1, 1000), default=5, show_default=True, help="Flexion cycles.")
@click.option("--motion", type=click.Choice(["cycles", "together", "partial"]), default="cycles", show_default=True,
              help="cycles: --cycles flexions of every finger; together: after the hold every flexion joint at once, "
                   "each at its own rate (0.35, 0.38, 0.41 Hz) over its range; partial: the same, each cycle 30-100 % "
                   "of the range.")
@click.option("--noise-mm", type=click.FloatRange(min=0.0), default=0.3, show_default=True, help="Marker noise per coordinate.")
@click.option("--slip-mm", type=click.FloatRange(min=0.0), default=0.0, show_default=True,
              help="Largest slip of a marker along its phalanx (grows with the flexion of its joint).")
@click.option("--abduction-deg", type=click.FloatRange(min=0.0), default=0.0, show_default=True,
              help="Amplitude of abduction during flexion.")
@click.option("--occlusions", type=click.IntRange(0, 100), default=0, show_default=True, help="Occlusion bursts per finger marker.")
@click.option("--dorsum-gaps", type=click.IntRange(min=0), default=0, show_default=True, help="Frames without dorsum marker U.")
@click.option("--characteristic", type=click.Choice(["exponential", "polynomial", "nonmonotonic", "constant"]),
              default="exponential", show_default=True, help="Voltage characteristic of the glove sensors.")
@click.option("--sensor-noise", type=click.FloatRange(min=0.0), default=1.0, show_default=True,
              help="Multiplies the sensor noise standard deviations of the seed's eq. 3.48.")
@click.option("--sensors/--no-sensors", default=True, show_default=True, help="Record the glove channels.")
@click.option("--wrist-motion/--no-wrist-motion", default=True, show_default=True, help="Let the back of the hand drift.")
@click.option("--still", multiple=True, help="A finger that never flexes (repeatable).")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def simulate_hand_command(output, hand_name, seed, frames, rate, cycles, motion, noise_mm, slip_mm, abduction_deg, occlusions,
                          dorsum_gaps, characteristic, sensor_noise, sensors, wrist_motion, still, quiet):
    """Simulate a glove calibration session of a hand and write it with its truth."""
    import math

    import numpy as np

    from calibrate.simulate.hand import HandSimulationOptions, load_simulated_hand, simulate_hand, write_hand_session

    model = load_simulated_hand(hand_name)
    unknown = [name for name in still if name not in [f.name for f in model.fingers]]
    if unknown:
        raise click.BadParameter(f"no finger {', '.join(unknown)} in {model.name} "
                                 f"({', '.join(f.name for f in model.fingers)})", param_hint="--still")
    options = HandSimulationOptions(frames=frames, rate=rate, cycles=cycles, motion=motion, noise=noise_mm * 1e-3,
                                    slip=slip_mm * 1e-3,
                                    abduction=math.radians(abduction_deg), occlusions=occlusions, dorsum_gaps=dorsum_gaps,
                                    wrist_motion=wrist_motion, sensors=sensors, characteristic=characteristic,
                                    sensor_noise=sensor_noise, still_fingers=tuple(still))
    sim = simulate_hand(model, np.random.default_rng(seed), options, seed=seed)
    command = " ".join(["calibrate"] + sys.argv[1:]) if sys.argv and sys.argv[0].endswith("calibrate") else ""
    path = write_hand_session(sim, output, comment=f"Simulated by calibrate (seed {seed}). {command}".strip())
    if not quiet:
        _echo(f"wrote {path} with {len(model.fingers)} fingers, {frames} frames at {rate:g} Hz "
               f"(noise {noise_mm:g} mm{', glove sensors ' + characteristic if sensors else ''})")


@simulate.command("trial")
@click.argument("hand_truth", type=click.Path(exists=True))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False), help="Directory to write.")
@click.option("--occlusion", type=click.Choice(["none", "m1m3", "all"]), default="none", show_default=True,
              help="The seed's cases: none; m1 and m3 of every finger gone 250 ms in every second; every finger "
                   "marker gone 1.5 s in every 4 s (dorsum and glove stay).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of every random choice.")
@click.option("--duration", type=click.FloatRange(min=1.0, max=1000.0), default=12.0, show_default=True,
              help="Trial length, s.")
@click.option("--rate", type=click.FloatRange(min=1.0), default=60.0, show_default=True, help="Frame rate, Hz (the glove's too).")
@click.option("--noise-mm", type=click.FloatRange(min=0.0), default=None,
              help="Marker noise per coordinate (default: the session's).")
@click.option("--sensor-noise", type=click.FloatRange(min=0.0), default=1.0, show_default=True,
              help="Multiplies the sensor noise standard deviations of the seed's eq. 3.48.")
@click.option("--object", "grasped", type=click.Choice(["cup", "plate", "bottle"]), default=None,
              help="Grasp this object: also write its mesh, scene.toml (object poses and fingertip forces as measured) "
                   "and tracked/ (the hand with the seed's measurement errors) for calibrate correct.")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def simulate_trial_command(hand_truth, output, occlusion, seed, duration, rate, noise_mm, sensor_noise, grasped, quiet):
    """Simulate a manipulation trial of the person of HAND_TRUTH (a folder of calibrate simulate hand).

    Writes trial.c3d, truth.json and truth_angles.csv (the true angles, in the layout of angles.csv);
    with --object also <object>.stl, object_poses.csv, forces.csv, scene.toml, tracked/ and truth_grasp.json.
    """
    import numpy as np

    from calibrate.simulate.trial import TrialOptions, load_hand_truth, simulate_trial, write_trial

    person = load_hand_truth(hand_truth)
    options = TrialOptions(duration=duration, rate=rate, occlusion=occlusion,
                           noise=None if noise_mm is None else noise_mm * 1e-3, sensor_noise=sensor_noise)
    rng = np.random.default_rng(seed)
    sim = simulate_trial(person, rng, options, seed=seed)
    extra = "truth.json and truth_angles.csv"
    if grasped is None:
        path = write_trial(sim, output)
    else:
        from calibrate.simulate.grasp import GraspOptions, simulate_grasp
        from calibrate.simulate.grasp_files import write_grasp

        path = write_grasp(simulate_grasp(sim, rng, GraspOptions(object=grasped)), output)
        extra = f"{grasped}.stl, scene.toml, tracked/ and the truth"
    if not quiet:
        _echo(f"wrote {path} ({sim.capture.n_frames} frames at {rate:g} Hz, {len(sim.grasps)} grasps, occlusion "
               f"'{occlusion}') with {extra}")


if __name__ == "__main__":
    main()

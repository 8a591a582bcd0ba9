"""The exceptions of calibrate.

One root, :class:`CalibrationError`; each child also subclasses the builtin it stands for, so
callers that only know Python's own exceptions still catch them (``except OSError`` catches a
capture that cannot be read). Messages name the file, joint or marker, what was expected and
what was found: they are shown to the user as they are.
"""

from __future__ import annotations


class CalibrationError(Exception):
    """Root of every error calibrate raises on purpose."""


class CaptureFormatError(CalibrationError, OSError):
    """A capture file (C3D) that cannot be read or written as asked."""


class SessionError(CalibrationError, ValueError):
    """A session description (``session.toml``) that is malformed or inconsistent."""


class ModelError(CalibrationError, ValueError):
    """A robot model (DH table, URDF, example-robot-data name) that cannot be built."""


class FitError(CalibrationError, ValueError):
    """Data that cannot support a fit (too few samples, no motion, degenerate geometry)."""


class OutputError(CalibrationError, OSError):
    """An output folder or file that cannot be written (a file in the way, no permission, another run writing it)."""


class InternalError(CalibrationError, RuntimeError):
    """A defect of calibrate itself caught before it reached a file (e.g. a non-finite number at a writer)."""


#: The exit status of every ``calibrate`` command (the README's table, ``calibrate --help``'s epilog).
EXIT_DONE = 0            #: the result is usable
EXIT_REFUSED = 1         #: an input file cannot be used; nothing written
EXIT_USAGE = 2           #: the command line itself is wrong
EXIT_NOT_ACCEPTABLE = 3  #: written for inspection, but the verdict failed, a spec criterion FAILED or validate is outside tolerance
EXIT_NOT_JUDGED = 4      #: no spec criterion failed, but one could not be judged
EXIT_INTERRUPTED = 130   #: Ctrl-C (SIGINT): 128 + 2, as a shell reports it
EXIT_CLOSED_PIPE = 141   #: the reader of stdout went away: 128 + 13 (SIGPIPE), as a shell reports it

EXIT_STATUSES = (
    (EXIT_DONE, "done: the result is usable (verdict ok or suspect, every spec criterion PASS, validate within "
                "tolerance)"),
    (EXIT_REFUSED, "refused input: a file named on the command line or inside a session cannot be used; nothing is "
                   "written"),
    (EXIT_USAGE, "usage: unknown command or option, a missing argument, a command-line path that does not exist or "
                 "is the wrong kind, a --nominal/--against that is another robot"),
    (EXIT_NOT_ACCEPTABLE, "not acceptable: the outputs are written for inspection, but the verdict is failed, a spec "
                          "criterion FAILED or validate is outside tolerance"),
    (EXIT_NOT_JUDGED, "not judged: no spec criterion failed, but one could not be judged"),
    (EXIT_INTERRUPTED, "interrupted (Ctrl-C): 'interrupted' on stderr, the output folder as it was (a batch: the "
                       "sessions finished stay, its summary lists the others as interrupted)"),
    (EXIT_CLOSED_PIPE, "closed pipe (the reader of stdout went away): quiet"),
)

#: a batch exits with the most severe status of its sessions: refused, then not acceptable, then not judged
_SEVERITY = (EXIT_REFUSED, EXIT_NOT_ACCEPTABLE, EXIT_NOT_JUDGED, EXIT_DONE)


def worst_exit(statuses) -> int:
    """The most severe of ``statuses`` in the order 1 > 3 > 4 > 0 (a batch's exit status); 0 for none."""
    found = set(statuses)
    return next((status for status in _SEVERITY if status in found), EXIT_DONE)

"""Files named by users' files: what kind of file a path is, where it lies, and reading it safely.

Session files, DH tables and URDFs name other files. Before one is opened it must be a regular
file (never a directory, FIFO, device, socket or a symbolic-link loop: opening a FIFO or
``/dev/zero`` would hang or exhaust memory), and its size must be within a stated limit.
Messages say what the path is and what was expected; they never quote the file's content
(a session could point at a file its user may not read).

Rank 0 with :mod:`calibrate.errors`: both ``kinematics`` (robot files) and ``io`` (sessions,
captures) use it. Functions take the error class to raise, so each caller keeps its own.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

MIB = 1 << 20


def file_problem(path: str | os.PathLike) -> str | None:
    """Why ``path`` is not an existing, readable regular file (None when it is one).

    Returns
    -------
    str or None
        A phrase to follow the path in a message, e.g. ``"is a directory"``.
    """
    path = Path(path)
    try:
        info = os.stat(path)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "is a symbolic link loop (it never reaches a file)"
        if exc.errno == errno.ENOTDIR:
            return "does not exist (a part of the path before its last name is a file, not a folder)"
        if exc.errno == errno.EACCES:
            return "cannot be reached (permission denied on a folder of the path)"
        if exc.errno == errno.ENAMETOOLONG:
            return "is not a usable path (name too long)"
        if os.path.islink(path):
            return "is a symbolic link to a file that does not exist"
        return "does not exist"
    except ValueError:  # an embedded NUL byte
        return "is not a usable path (it contains a NUL character)"
    kind = _not_regular(info.st_mode)
    if kind:
        return kind
    if not os.access(path, os.R_OK):
        return "cannot be read (permission denied)"
    return None


def _not_regular(mode: int) -> str | None:
    """What a file of ``mode`` is when it is no regular file, as a phrase to follow its path (None: regular)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a directory, not a file"
    if stat.S_ISFIFO(mode):
        return "is a FIFO (named pipe), not a regular file"
    if stat.S_ISCHR(mode):
        return "is a character device, not a regular file"
    if stat.S_ISBLK(mode):
        return "is a block device, not a regular file"
    if stat.S_ISSOCK(mode):
        return "is a socket, not a regular file"
    return "is not a regular file"


def not_a_file_to_write(target: str | os.PathLike) -> str | None:
    """Why an output cannot be written at ``target`` (None when nothing is there yet or a regular file is):
    followed through symbolic links, a folder, FIFO, device or socket there would be replaced by the rename
    of an atomic write (``-o /dev/null`` made /dev/null a CSV)."""
    try:
        mode = os.stat(target).st_mode
    except (OSError, ValueError):
        return None                # nothing there yet (or a dangling link): the new file takes its place
    kind = _not_regular(mode)
    return None if kind is None else f"{kind}; an output is written as a regular file (give a file name)"


def is_inside(path: str | os.PathLike, folder: str | os.PathLike) -> bool:
    """Whether ``path`` lies inside ``folder`` once every symbolic link of both is resolved."""
    try:
        Path(path).resolve(strict=False).relative_to(Path(folder).resolve(strict=False))
    except (ValueError, RuntimeError, OSError):
        return False
    return True


def read_text(path: str | os.PathLike, *, error: type[Exception], what: str, limit: int) -> str:
    """The UTF-8 text of a regular file of at most ``limit`` bytes (a leading BOM is dropped).

    Raises
    ------
    error
        Not a readable regular file, larger than ``limit``, or not UTF-8 text. The message
        names the path and ``what`` it should be, never its content.
    """
    path = Path(path)
    problem = file_problem(path)
    if problem:
        raise error(f"{path}: {problem}; expected {what}")
    size = path.stat().st_size
    if size > limit:
        raise error(f"{path}: {size / MIB:.1f} MiB; expected {what} of at most {limit / MIB:.0f} MiB")
    try:
        with open(path, "rb") as handle:
            data = handle.read(limit + 1)
    except OSError as exc:
        raise error(f"{path}: cannot be read ({exc.strerror or type(exc).__name__}); expected {what}") from None
    if len(data) > limit:
        raise error(f"{path}: larger than {limit / MIB:.0f} MiB; expected {what} of at most that")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text (an invalid byte at offset {exc.start}); expected {what}") from None
    return text[1:] if text.startswith("\ufeff") else text


def output_clash(output: str | os.PathLike, inputs=(), folders=()) -> str | None:
    """Why writing ``output`` would destroy what the command reads, or None: it is one of ``inputs`` (the table
    being corrected), one of ``folders`` (another command's output folder, whose files belong together), or a
    file or folder that already exists inside one of them (it would be replaced). A new name inside such a folder
    is allowed. Paths are compared after resolving links (a loop compares as written)."""
    target = os.path.realpath(output)
    for path in inputs:
        if target == os.path.realpath(path):
            return f"is the input {path}"
    for folder in folders:
        if target == os.path.realpath(folder):
            return "is the folder the command reads"
        if is_inside(target, folder) and os.path.lexists(output):
            return f"would replace a file of {folder}, the folder the command reads (whose files belong together)"
    return None

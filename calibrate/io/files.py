"""Atomic file output: a failed run never leaves a half-written file or folder where a good one stood.

Files are written to a temporary file beside their target and renamed into place when complete
(``os.replace`` is atomic on POSIX and Windows). An output folder OUT is written as a whole: the run
writes a staging folder beside OUT (in OUT's parent), puts in every entry of the old OUT it does not
produce as it was (files hard-linked, symbolic links and folders, empty ones too, made anew with
their mode, owner and times: :func:`_keep_old_files`), and exchanges the two folders in one step
(``renameat2(RENAME_EXCHANGE)`` on Linux; elsewhere two renames a few microseconds apart). An old
entry under a name the run writes is replaced only when it is of the kind the run writes there (a
regular file, or a symbolic link to one, for a file; a folder for a folder): anything else, a
folder named ``report.html`` say, is the user's, and the run is refused before OUT is touched
(:func:`_refuse_replacing`). A lock
file beside OUT keeps two runs from writing one OUT at once. :func:`check_output_folder` says before
any computing whether OUT can be written at all, and :func:`check_finite` refuses a NaN or an
infinity before any file is written, naming where in the document it sits.
"""

from __future__ import annotations

import contextlib
import errno
import glob
import hashlib
import json
import math
import numbers
import os
import re
import shutil
import stat
import tempfile
from pathlib import Path
from typing import Iterator

import numpy as np

from ..documents import JSON_LIMIT, loads_json
from ..errors import CalibrationError, InternalError, OutputError
from ..names import folder_kind
from ..paths import not_a_file_to_write, read_text


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; move it onto ``target`` if the block succeeds.

    The temporary file keeps the target's suffix, so libraries that choose a format from the
    file name (ezc3d, yourdfpy) behave as they would on the target itself.
    """
    target = Path(target)
    _make_folder(target.parent)
    problem = not_a_file_to_write(target)
    if problem:
        raise OutputError(f"{target}: {problem}")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix or ".tmp", dir=target.parent)
    except OSError as exc:
        raise OutputError(f"{target}: cannot be written ({exc.strerror or exc})") from exc
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes 0600; give what open() would
        try:
            os.replace(tmp_path, target)
        except OSError as exc:
            raise OutputError(f"{target}: cannot be written ({exc.strerror or exc})") from exc
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_text_atomic(target: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``target`` atomically."""
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")


# ---------------------------------------------------------------------------------------------
# output folders

def _make_folder(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError) as exc:
        raise OutputError(f"{folder}: cannot be created as a folder: {_blocker(folder)} is a file") from exc
    except OSError as exc:
        raise OutputError(f"{folder}: cannot be created ({exc.strerror or exc})") from exc


def _blocker(folder: Path) -> Path:
    """The first path on the way to ``folder`` that exists and is not a folder."""
    for part in [*reversed(folder.parents), folder]:
        if part.exists() and not part.is_dir():
            return part
    return folder


def _nearest_existing(folder: Path) -> Path:
    for part in [folder, *folder.parents]:
        if part.exists() or part.is_symlink():
            return part
    return Path(folder.anchor or ".")


def _resolved(target: str | os.PathLike) -> Path:
    """OUT as an absolute path with symlinks resolved (a symlinked OUT is written where it points)."""
    return Path(os.path.realpath(os.path.abspath(os.fspath(target))))


def _writable(folder: Path) -> bool:
    return os.access(folder, os.W_OK | os.X_OK)


def _swap_possible(target: Path) -> bool:
    """True when OUT can be exchanged as a whole: its parent is writable, and OUT is neither the
    working folder (or one of its ancestors) nor a mount point."""
    if not _writable(target.parent):
        return False
    if target.exists():
        cwd = Path(os.getcwd())
        if target == cwd or target in cwd.parents or os.path.ismount(target):
            return False
    return True


def check_output_folder(target: str | os.PathLike) -> Path:
    """Say before any computing whether the output folder ``target`` can be written.

    Returns
    -------
    Path
        The folder, absolute, symlinks resolved.

    Raises
    ------
    OutputError
        When ``target`` exists and is not a folder, lies under a file, cannot be created for
        lack of permission, or is not writable.
    """
    path = _resolved(target)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{target}: exists and is not a folder; expected an output folder")
    existing = _nearest_existing(path)
    if not existing.is_dir():
        raise OutputError(f"{target}: cannot be created as a folder: {existing} is a file")
    if existing == path:
        if not _writable(path):
            raise OutputError(f"{target}: the output folder is read-only (no permission to write in it)")
    elif not _writable(existing):
        raise OutputError(f"{target}: cannot be created: no permission to write in {existing}")
    return path


try:
    import fcntl
except ImportError:  # Windows: no advisory locks; concurrent runs are not detected there
    fcntl = None

_HELD: dict[Path, tuple[int, Path, int]] = {}  #: locks this process holds: folder -> (fd, lock file, depth)


def _lock_file(target: Path) -> Path:
    if _writable(target.parent):
        return target.parent / f".{target.name}.lock"
    return target / ".calibrate.lock"


@contextlib.contextmanager
def output_lock(target: str | os.PathLike) -> Iterator[Path]:
    """Hold the lock of output folder ``target`` (re-entrant within this process).

    The lock is ``.<OUT>.lock`` beside OUT (inside OUT when its parent is read-only), an
    advisory ``flock`` the system releases when the process ends, so a killed run never leaves
    a stale lock. Yields the folder (absolute, symlinks resolved).

    Raises
    ------
    OutputError
        When another process holds the lock, or the folder cannot be written (see
        :func:`check_output_folder`).
    """
    path = check_output_folder(target)
    if path in _HELD:
        fd, lock, depth = _HELD[path]
        _HELD[path] = (fd, lock, depth + 1)
        try:
            yield path
        finally:
            fd, lock, depth = _HELD[path]
            _HELD[path] = (fd, lock, depth - 1)
        return
    if fcntl is None:
        yield path
        return
    if not path.parent.exists():
        _make_folder(path.parent)
    lock = _lock_file(path)
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
        except OSError as exc:
            raise OutputError(f"{target}: cannot create the lock file {lock} ({exc.strerror or exc})") from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise OutputError(f"{target}: another calibrate run (process {holder}) is writing this output "
                                  f"folder; wait for it to finish (lock file {lock})") from exc
            raise OutputError(f"{target}: cannot lock {lock} ({exc.strerror or exc})") from exc
        try:  # the previous holder may have removed the file between our open and our lock: retry
            if os.fstat(fd).st_ino == os.stat(lock).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
    _HELD[path] = (fd, lock, 1)
    try:
        yield path
    finally:
        del _HELD[path]
        with contextlib.suppress(OSError):
            os.unlink(lock)
        os.close(fd)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2); False where the system cannot."""
    import ctypes  # only here: ctypes.util's import costs every command's start 4 ms
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _same_owner(source_stat: os.stat_result, dest: Path) -> None:
    """Give ``dest`` (not followed when a symlink) the owner and group of ``source_stat`` where allowed."""
    if hasattr(os, "chown"):
        with contextlib.suppress(OSError):              # another user's entry: only root may keep its owner
            os.chown(dest, source_stat.st_uid, source_stat.st_gid, follow_symlinks=False)


def _keep_old_files(old: Path, staging: Path) -> None:
    """Put into ``staging`` every entry of ``old`` the run did not write, as it was.

    Files (FIFOs too) are hard-linked (copied with their metadata where a link is impossible), so
    their mode, owner and times are theirs; symbolic links are made anew with the same target
    (never followed: what they point to is not read or touched) and their owner and times; folders,
    empty ones too, are made with the old folder's mode, owner, times and extended attributes
    (``shutil.copystat``), set after their content so that adding it does not change them. A folder
    the run wrote too keeps the old folder's mode and owner (its times are the run's). An old entry
    under a name the run wrote as a file is left out with that name.
    """
    written = {Path(folder) for folder, _, _ in os.walk(staging)}
    made: list[tuple[Path, Path]] = []                  # (old folder, staging folder), parents first
    for folder, dirs, files in os.walk(old):
        folder = Path(folder)
        relative = folder.relative_to(old)
        if not relative.parts:
            dirs[:] = [d for d in dirs if not d.startswith(".calibrate-staging")]
            files = [f for f in files if f != ".calibrate.lock"]
        target = staging / relative
        if target != staging and (target.is_symlink() or not target.is_dir()):
            dirs.clear()                                # the run wrote a file (or made it a folder's name): its own
            continue
        made.append((folder, target))
        for name in dirs + files:
            source, dest = folder / name, target / name
            if dest.exists() or dest.is_symlink():
                continue
            if source.is_symlink():
                os.symlink(os.readlink(source), dest)
                stat = os.lstat(source)
                _same_owner(stat, dest)
                if os.utime in os.supports_follow_symlinks:
                    os.utime(dest, ns=(stat.st_atime_ns, stat.st_mtime_ns), follow_symlinks=False)
            elif source.is_dir():
                dest.mkdir()                            # filled by the walk below it; its metadata at the end
            else:
                try:
                    os.link(source, dest, follow_symlinks=False)
                except OSError:
                    shutil.copy2(source, dest, follow_symlinks=False)
                    _same_owner(os.lstat(source), dest)
        dirs[:] = [d for d in dirs if not (folder / d).is_symlink()]
    for source, dest in reversed(made):                 # children before parents: setting a time is the last change
        if dest == staging:
            continue
        stat = os.lstat(source)
        _same_owner(stat, dest)
        if dest in written:
            os.chmod(dest, stat.st_mode & 0o7777)
        else:
            shutil.copystat(source, dest, follow_symlinks=False)


def _kind(path: Path) -> str:
    """What ``path`` is, in words (a symbolic link not followed)."""
    if path.is_symlink():
        return "a link to a folder" if path.is_dir() else "a link to nothing (dangling)" if not path.exists() \
            else "a link to a special file" if not path.is_file() else "a link to a file"
    if path.is_dir():
        return "a folder"
    return "a file" if path.is_file() else "a FIFO" if stat.S_ISFIFO(os.lstat(path).st_mode) else "a special file"


def _refuse_replacing(old: Path, staging: Path, target) -> None:
    """Refuse the run when an entry of ``old`` under a name it wrote in ``staging`` is not of the kind
    it wrote: a file may replace a regular file or a link to one, a folder only a folder (not a link
    to one); anything else would be dropped from OUT with everything in it."""
    for folder, dirs, files in os.walk(staging):
        folder = Path(folder)
        relative = folder.relative_to(staging)
        for name in sorted(dirs):
            if (folder / name).is_symlink():
                files.append(name)                      # a link the run made: judged as a file below
                continue
            before = old / relative / name
            if os.path.lexists(before) and (before.is_symlink() or not before.is_dir()):
                raise OutputError(f"{target}: {relative / name} is {_kind(before)}, and the run writes a folder of that "
                                  "name (replacing it would lose it); move or rename it, or choose another output "
                                  "folder (nothing was written)")
        dirs[:] = [d for d in dirs if not (folder / d).is_symlink()]
        for name in sorted(files):
            before = old / relative / name
            if os.path.lexists(before) and not before.is_file():
                raise OutputError(f"{target}: {relative / name} is {_kind(before)}, and the run writes a file of that "
                                  "name (replacing it would lose it); move or rename it, or choose another output "
                                  "folder (nothing was written)")


def _remove_tree(folder: Path) -> None:
    """Remove ``folder`` and everything in it, also where a kept read-only sub-folder holds entries."""
    shutil.rmtree(folder, ignore_errors=True)
    if not os.path.lexists(folder) or os.path.islink(folder):
        return
    def open_to_owner(path: str) -> None:
        with contextlib.suppress(OSError):
            if not os.path.islink(path):
                os.chmod(path, os.lstat(path).st_mode | 0o700)

    open_to_owner(str(folder))
    for root, dirs, _ in os.walk(folder):      # each folder opened before the walk lists it
        for name in dirs:
            open_to_owner(os.path.join(root, name))
    shutil.rmtree(folder, ignore_errors=True)


def _move_in_one_by_one(staging: Path, target: Path) -> None:
    for path in sorted(staging.rglob("*")):
        if path.is_file() or path.is_symlink():
            dest = target / path.relative_to(staging)
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.replace(path, dest)


def _remove_stale_staging(path: Path) -> None:
    """Staging folders left by a run that was killed (this process holds the lock, so none is live)."""
    stale = []
    if path.parent.is_dir() and _writable(path.parent):
        prefix = glob.escape(f".{path.name}")
        stale += list(path.parent.glob(f"{prefix}.staging.*")) + list(path.parent.glob(f"{prefix}.old.*"))
    if path.is_dir():
        stale += list(path.glob(".calibrate-staging.*"))
    for folder in stale:
        if folder.is_dir() and not folder.is_symlink():
            _remove_tree(folder)


@contextlib.contextmanager
def atomic_directory(target: str | os.PathLike) -> Iterator[Path]:
    """Yield a fresh staging folder; when the block succeeds it replaces ``target`` as a whole.

    The staging folder lies beside ``target``; the entries of the old ``target`` that the run does
    not write are put into it as they were (:func:`_keep_old_files`), then the two folders are
    exchanged, so a run that fails or is killed at any moment leaves ``target`` either as it was or
    complete. Where ``target`` cannot be exchanged (its parent is read-only, or it is the working
    folder or a mount point) the files are staged inside it and moved in one by one (each file
    atomic). The folder's lock (:func:`output_lock`) is held throughout.

    Raises
    ------
    OutputError
        When ``target`` cannot be written (checked before the block runs), is being written by
        another run, or the final exchange fails.
    """
    with output_lock(target) as path:
        swap = _swap_possible(path)
        _remove_stale_staging(path)
        try:
            if not swap:
                _make_folder(path)
            staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.staging." if swap else ".calibrate-staging.",
                                            dir=path.parent if swap else path))
        except OSError as exc:
            raise OutputError(f"{target}: cannot create a staging folder ({exc.strerror or exc})") from exc
        try:
            yield staging
            if path.is_dir():
                _refuse_replacing(path, staging, target)
            try:
                if not swap:
                    _move_in_one_by_one(staging, path)
                elif path.is_dir():
                    _keep_old_files(path, staging)
                    kept = os.stat(path)
                    os.chmod(staging, kept.st_mode & 0o7777)
                    _same_owner(kept, staging)
                    if not _exchange(staging, path):
                        old = Path(tempfile.mkdtemp(prefix=f".{path.name}.old.", dir=path.parent))
                        os.replace(path, old / "out")
                        os.replace(staging, path)
                        os.replace(old / "out", staging)
                        old.rmdir()
                else:
                    os.chmod(staging, 0o777 & ~_umask())
                    os.replace(staging, path)
            except OSError as exc:
                raise OutputError(f"{target}: the results could not be moved into place ({exc.strerror or exc}); "
                                  f"the folder is as it was before the run") from exc
        finally:
            _remove_tree(staging)


# ---------------------------------------------------------------------------------------------
# the numbers of a document

def _key_path(parts: list) -> str:
    text = ""
    for part in parts:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _finite_numbers(values) -> bool:
    """True when ``values`` (a list, maybe nested) converts to a float array with every entry finite.

    False means "look element by element" (strings, dicts, ``None``, which the conversion would make
    NaN, or a number that is not finite): the walk then finds what it is.
    """
    if isinstance(values[0], (dict, str)) or values[0] is None:
        return False
    try:
        with np.errstate(all="ignore"):
            array = np.asarray(values, dtype=float)
    except (TypeError, ValueError, OverflowError):
        return False
    return bool(np.isfinite(array).all())


def first_non_finite(document) -> tuple[str, float] | None:
    """The key path and value of the first NaN or infinity in ``document`` (depth first), or None.

    ``document`` is nested dicts, lists, tuples, numbers, numpy arrays and strings; ``None``
    (JSON ``null``) is not a number and passes.
    """
    stack = [([], document)]
    while stack:
        parts, value = stack.pop()
        if isinstance(value, dict):
            stack += [(parts + [str(k)], v) for k, v in reversed(list(value.items()))]
        elif isinstance(value, (list, tuple)):
            if value and _finite_numbers(value):      # a list of numbers (a picture's points): one check
                continue
            stack += [(parts + [i], v) for i, v in reversed(list(enumerate(value)))]
        elif isinstance(value, np.ndarray):
            if value.dtype.kind in "fc" and not np.isfinite(value).all():
                index = tuple(int(i) for i in np.argwhere(~np.isfinite(value))[0])
                return _key_path(parts + list(index)) or "the value", complex(value[index]).real
            if value.dtype.kind == "O":
                stack.append((parts, value.tolist()))
        elif isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_, numbers.Integral)):
            if not math.isfinite(float(value)):                         # (an integer, however large, is finite)
                return _key_path(parts) or "the value", float(value)
    return None


def check_finite(document, name: str) -> None:
    """Refuse a NaN or an infinity anywhere in ``document`` before it is written.

    ``None`` (JSON ``null``) is allowed: the contracts use it for what was not determined.

    Raises
    ------
    InternalError
        Naming the file and the key path of the first non-finite value, e.g.
        ``calibration.json: joints[2].std.a is nan``.
    """
    found = first_non_finite(document)
    if found is not None:
        where, value = found
        raise InternalError(f"{name}: {where} is {value}: a non-finite number reached the writer (a defect of "
                            "calibrate; nothing was written; please report it with the input files)")


def json_text(document, name: str) -> str:
    """``document`` as indented JSON text, after :func:`check_finite` (strict JSON: no NaN).

    Objects and lists of objects are indented, one key per line; a list of numbers (or of lists of
    numbers: a picture's points, a pose matrix) is written on one line, as the C encoder writes it,
    instead of one number per line (a third of the size of calibration.json, and a third of the time).

    The encoder (``allow_nan=False``) refuses a NaN or an infinity itself; only then is the document
    walked, for the key path :func:`check_finite` names (one walk per failure, not per document).
    """
    rows: list[str] = []
    try:
        try:
            folded = _fold_number_lists(document, rows)
        except _MarkerInText:                             # a text holding the marker character: as it is
            return json.dumps(document, indent=1, allow_nan=False) + "\n"
        text = json.dumps(folded, indent=1, allow_nan=False)
    except (ValueError, TypeError):
        check_finite(document, name)
        raise
    return _ROW.sub(lambda match: rows[int(match.group(1))], text) + "\n"


_ROW = re.compile(r'"\\u0000(\d+)\\u0000"')


class _MarkerInText(Exception):
    """A key or text of the document holds NUL, the character marking a folded list."""


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _numbers_only(values) -> bool:
    """Every item a number, or a non-empty list of such items (plain floats and ints checked first, the common case)."""
    for v in values:
        kind = type(v)
        if kind is float or kind is int:
            continue
        if isinstance(v, (list, tuple)):
            if not v or not _numbers_only(v):
                return False
        elif not _is_number(v):
            return False
    return True


def _fold_number_lists(value, rows: list[str]):
    """``value`` with every non-empty list of numbers replaced by a marker string naming its compact text in
    ``rows``; raises :class:`_MarkerInText` when a key or text of the document holds the marker character."""
    if isinstance(value, dict):
        if any(isinstance(key, str) and "\x00" in key for key in value):
            raise _MarkerInText
        return {key: _fold_number_lists(item, rows) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        if value and _numbers_only(value):
            rows.append(json.dumps(value, allow_nan=False, separators=(", ", ": ")))
            return f"\x00{len(rows) - 1}\x00"
        return [_fold_number_lists(item, rows) for item in value]
    if isinstance(value, str) and "\x00" in value:
        raise _MarkerInText
    return value


def sha256_of(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes, as hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_json_document(out, name: str, producer: str, *, error=CalibrationError) -> tuple[Path, dict]:
    """Read the JSON object ``name`` of an output folder (or the file itself); ``error`` when unreadable.

    Refuses a file that is missing, not a regular file (a FIFO would hang the reader), over
    :data:`calibrate.documents.JSON_LIMIT`, not UTF-8, not JSON (nesting and huge integers included:
    :func:`calibrate.documents.loads_json`), JSON whose top level is not an object, or one holding a
    NaN or an infinity anywhere (the writers never write one: :func:`check_finite`), naming its key.
    """
    path = Path(out)
    if path.is_dir() or not path.suffix:
        path = path / name
    if not path.exists() and not path.is_symlink():
        kind = folder_kind(path.parent) if path.parent.is_dir() else None   # the hint: what was given instead
        found = f"; {path.parent} is {kind}" if kind else ""
        raise error(f"{path}: no such file; expected the output folder of {producer} (run {producer} first){found}")
    what = f"the {name} written by {producer}"
    document = loads_json(read_text(path, error=error, what=what, limit=JSON_LIMIT), path, error=error, what=what)
    if not isinstance(document, dict):
        raise error(f"{path}: expected a JSON object (the {name} written by {producer}), found a JSON "
                    f"{type(document).__name__.replace('list', 'array').replace('str', 'string')}")
    found = first_non_finite(document)
    if found is not None:
        raise error(f"{path}: {found[0]}: expected a finite number, found {found[1]} (never written by {producer}: "
                    "the file was altered)")
    return path, document

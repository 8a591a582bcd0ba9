"""Output folders and files (issue 17, item 5; issue 11, point 2): checked before the work, replaced as a
whole, locked against concurrent runs, and never given a non-finite number."""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import re
import shutil
import signal
import stat
import subprocess
import time

import numpy as np
import pytest
from click.testing import CliRunner

from calibrate.errors import CalibrationError, InternalError, OutputError
from calibrate.io import files
from calibrate.io.files import (
    atomic_directory,
    check_finite,
    check_output_folder,
    json_text,
    output_lock,
    read_json_document,
)
from cli import main


def _tree(folder):
    return {str(p.relative_to(folder)): p.read_text() for p in sorted(folder.rglob("*")) if p.is_file()}


def _leftovers(parent):
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


# --- checked before the work ------------------------------------------------------------------

def test_check_output_folder_refuses_out_under_a_file(tmp_path):
    (tmp_path / "plain").write_text("x")
    with pytest.raises(OutputError, match=r"cannot be created as a folder: .*plain is a file"):
        check_output_folder(tmp_path / "plain" / "out")
    with pytest.raises(OutputError, match="exists and is not a folder"):
        check_output_folder(tmp_path / "plain")


def test_check_output_folder_refuses_folders_without_permission(tmp_path, monkeypatch):
    # the tests run as root, for whom chmod does not stop writes: the permission is what os.access says
    locked = tmp_path / "locked"
    locked.mkdir()
    real = os.access
    monkeypatch.setattr(files.os, "access", lambda path, mode: real(path, mode) and "locked" not in str(path))
    with pytest.raises(OutputError, match=r"cannot be created: no permission to write in .*locked"):
        check_output_folder(locked / "new")
    with pytest.raises(OutputError, match="the output folder is read-only"):
        check_output_folder(locked)
    assert check_output_folder(tmp_path / "fine" / "deep") == (tmp_path / "fine" / "deep").resolve()


def test_atomic_directory_refuses_before_the_block_runs(tmp_path):
    (tmp_path / "plain").write_text("x")
    ran = []
    with pytest.raises(OutputError, match="plain is a file"):
        with atomic_directory(tmp_path / "plain" / "out"):
            ran.append(True)
    assert not ran and isinstance(OutputError("x"), CalibrationError) and isinstance(OutputError("x"), OSError)


# --- replaced as a whole ----------------------------------------------------------------------

def test_atomic_directory_replaces_out_and_keeps_what_the_run_does_not_write(tmp_path):
    out = tmp_path / "out"
    (out / "sub").mkdir(parents=True)
    (out / "a.txt").write_text("old a")
    (out / "notes.txt").write_text("mine")
    (out / "sub" / "b.txt").write_text("old b")
    old_inode = out.stat().st_ino
    with atomic_directory(out) as staging:
        assert staging.parent == tmp_path and staging != out
        (staging / "a.txt").write_text("new a")
        assert _tree(out) == {"a.txt": "old a", "notes.txt": "mine", "sub/b.txt": "old b"}  # untouched meanwhile
    assert _tree(out) == {"a.txt": "new a", "notes.txt": "mine", "sub/b.txt": "old b"}
    assert out.stat().st_ino != old_inode  # a new folder took its place
    assert _leftovers(tmp_path) == []      # no staging folder, no lock file left


def _entries(folder):
    """Every entry under ``folder`` (not following links): kind, mode, owner, mtime, link target or inode."""
    out = {}
    for path in sorted(folder.rglob("*")):
        st = path.lstat()
        kind = "link" if path.is_symlink() else "dir" if path.is_dir() else "file"
        identity = os.readlink(path) if kind == "link" else st.st_ino if kind == "file" else None
        out[str(path.relative_to(folder))] = (kind, stat.S_IMODE(st.st_mode), st.st_uid, st.st_gid, st.st_mtime_ns,
                                              identity)
    return out


def test_replacing_out_keeps_every_entry_the_run_does_not_write_as_it_was(tmp_path):
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (outside / "target.txt").write_text("not mine to touch")
    os.utime(outside / "target.txt", ns=(1_000_000_000, 1_000_000_000))
    out = tmp_path / "out"
    (out / "private" / "deep").mkdir(parents=True)
    (out / "empty").mkdir()
    (out / "empty_private").mkdir(mode=0o700)
    (out / "plots").mkdir()
    (out / "private" / "deep" / "secret.txt").write_text("s")
    (out / "plots" / "old.svg").write_text("<svg/>")
    (out / "read_only.txt").write_text("r")
    os.chmod(out / "read_only.txt", 0o444)
    os.chmod(out / "plots", 0o750)
    (out / "link_to_file").symlink_to(outside / "target.txt")
    (out / "link_to_folder").symlink_to(outside)
    (out / "dangling").symlink_to(tmp_path / "nowhere")
    (out / "report.html").symlink_to(outside / "target.txt")     # the run writes this name: a file of its own
    os.chmod(out / "private", 0o700)
    os.chmod(out / "private" / "deep", 0o711)
    if os.geteuid() == 0:                                          # only root may give an entry another owner
        os.chown(out / "private" / "deep", 1234, 5678)
        os.chown(out / "link_to_file", 4321, 8765, follow_symlinks=False)
    for i, path in enumerate(sorted(out.rglob("*"), reverse=True)):  # distinct times, deepest first
        os.utime(path, ns=(10**18 + i * 10**9, 10**18 + i * 10**9), follow_symlinks=False)
    before = _entries(out)
    with atomic_directory(out) as staging:
        (staging / "plots").mkdir()
        (staging / "plots" / "new.svg").write_text("<svg/>")
        (staging / "report.html").write_text("<html/>")
    after = _entries(out)
    written = {"plots/new.svg", "report.html"}
    assert set(after) == set(before) | {"plots/new.svg"}
    for name, entry in before.items():
        if name == "plots":                # written into by the run: mode and owner kept, its times the run's
            assert after[name][:4] == entry[:4]
        elif name not in written:
            assert after[name] == entry, name
    assert after["report.html"][0] == "file" and (out / "report.html").read_text() == "<html/>"
    assert (outside / "target.txt").read_text() == "not mine to touch"
    assert (outside / "target.txt").stat().st_mtime_ns == 1_000_000_000
    assert sorted(os.listdir(outside)) == ["target.txt"]
    assert _leftovers(tmp_path) == []


def _fifo(path):
    os.mkfifo(path)


_NOT_A_FILE = {"a folder": lambda p: (p.mkdir(), (p / "x").write_text("mine")),
               "a link to a folder": lambda p: p.symlink_to(p.parents[2] / "elsewhere"),
               "a link to nothing (dangling)": lambda p: p.symlink_to(p.parent / "nowhere"),
               "a FIFO": _fifo}
_NOT_A_FOLDER = {"a file": lambda p: p.write_text("mine"),
                 "a link to a folder": lambda p: p.symlink_to(p.parents[2] / "elsewhere"),
                 "a link to a file": lambda p: p.symlink_to(p.parents[2] / "elsewhere" / "kept.txt")}


@pytest.mark.parametrize("read_only_parent", [False, True], ids=["exchanged", "moved in one by one"])
@pytest.mark.parametrize("written, kind", [("file", k) for k in _NOT_A_FILE] + [("folder", k) for k in _NOT_A_FOLDER])
def test_an_entry_the_run_would_replace_by_another_kind_is_refused_and_out_left_alone(tmp_path, monkeypatch, written,
                                                                                       kind, read_only_parent):
    if kind == "a FIFO" and not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this platform")
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "kept.txt").write_text("not mine to touch")
    out = tmp_path / "out"
    (out / "plots").mkdir(parents=True)
    (out / "a.txt").write_text("old a")
    name = "plots/report.html" if written == "file" else "plots/figures"
    (_NOT_A_FILE if written == "file" else _NOT_A_FOLDER)[kind](out / name)
    if read_only_parent:
        real = os.access
        monkeypatch.setattr(files.os, "access", lambda path, mode: real(path, mode) and os.fspath(path) != str(tmp_path))
    before = _entries(out)
    with pytest.raises(OutputError, match=rf"out: {name} is {re.escape(kind)}, and the run writes a {written} of that "
                                          r"name .*\(nothing was written\)$"):
        with atomic_directory(out) as staging:
            (staging / "a.txt").write_text("new a")
            (staging / "plots").mkdir()
            if written == "file":
                (staging / name).write_text("<html/>")
            else:
                (staging / name).mkdir()
                (staging / name / "j1.svg").write_text("<svg/>")
    assert _entries(out) == before and (out / "a.txt").read_text() == "old a"
    assert _leftovers(tmp_path) == [] and _leftovers(out) == []
    assert sorted(os.listdir(tmp_path / "elsewhere")) == ["kept.txt"]


def test_a_file_the_run_writes_replaces_a_file_or_a_link_to_one(tmp_path):
    (tmp_path / "target.txt").write_text("not mine to touch")
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.html").write_text("old")
    (out / "dh.md").symlink_to(tmp_path / "target.txt")
    with atomic_directory(out) as staging:
        (staging / "report.html").write_text("new")
        (staging / "dh.md").write_text("new dh")
    assert _tree(out) == {"report.html": "new", "dh.md": "new dh"} and not (out / "dh.md").is_symlink()
    assert (tmp_path / "target.txt").read_text() == "not mine to touch"


def test_a_failed_run_leaves_kept_folders_and_no_staging_even_when_they_are_read_only(tmp_path, monkeypatch):
    out = tmp_path / "out"
    (out / "locked").mkdir(parents=True)
    (out / "locked" / "a.txt").write_text("a")
    os.chmod(out / "locked", 0o500)
    before = _entries(out)

    def refuse(a, b):
        raise PermissionError(13, "Permission denied", str(b))

    monkeypatch.setattr(files, "_exchange", refuse)
    try:
        with pytest.raises(OutputError, match="as it was before"):
            with atomic_directory(out) as staging:
                (staging / "new.txt").write_text("new")
        assert _entries(out) == before and _leftovers(tmp_path) == []
    finally:
        os.chmod(out / "locked", 0o700)


@pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")
def test_a_git_repository_used_as_out_still_passes_git_fsck(tmp_path):
    out = tmp_path / "repo"
    env = dict(os.environ, GIT_AUTHOR_NAME="t", GIT_AUTHOR_EMAIL="t@t", GIT_COMMITTER_NAME="t",
               GIT_COMMITTER_EMAIL="t@t", GIT_CONFIG_GLOBAL=os.devnull, GIT_CONFIG_NOSYSTEM="1")

    def git(*args):
        return subprocess.run(["git", "-C", str(out), *args], env=env, capture_output=True, text=True, check=True)

    subprocess.run(["git", "init", "-q", str(out)], env=env, check=True)
    (out / "notes.txt").write_text("mine")
    git("add", "notes.txt")
    git("commit", "-q", "-m", "notes")
    empty = [p for p in (out / ".git").rglob("*") if p.is_dir() and not any(p.iterdir())]
    assert (out / ".git" / "refs" / "tags") in empty and (out / ".git" / "objects" / "pack") in empty
    before = _entries(out / ".git")
    result = CliRunner().invoke(main, ["simulate", "arm", "ur5", "--frames", "10", "-o", str(out)])   # a whole run
    assert result.exit_code == 0, result.output
    assert _entries(out / ".git") == before
    git("fsck", "--strict")
    assert sorted(git("status", "--porcelain", "-uall").stdout.split()[1::2]) == sorted(
        ["session.toml", "truth.json"] + [f"joint{k}.c3d" for k in range(1, 7)])


def test_atomic_directory_failure_leaves_out_as_it_was(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("old")
    with pytest.raises(RuntimeError, match="computing failed"):
        with atomic_directory(out) as staging:
            (staging / "a.txt").write_text("half")
            raise RuntimeError("computing failed")
    assert _tree(out) == {"a.txt": "old"} and _leftovers(tmp_path) == []


def test_atomic_directory_new_folder_gets_the_usual_permissions(tmp_path):
    with atomic_directory(tmp_path / "fresh") as staging:
        (staging / "x.txt").write_text("x")
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "fresh").stat().st_mode & 0o777 == 0o777 & ~mask


def test_atomic_directory_a_failed_exchange_is_one_clear_error(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("old")

    def refuse(a, b):
        raise PermissionError(13, "Permission denied", str(b))

    monkeypatch.setattr(files, "_exchange", refuse)
    with pytest.raises(OutputError, match="could not be moved into place .*Permission denied.*as it was before"):
        with atomic_directory(out) as staging:
            (staging / "a.txt").write_text("new")
    assert _tree(out) == {"a.txt": "old"}


def test_atomic_directory_without_renameat2_still_swaps(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("keep")
    monkeypatch.setattr(files, "_exchange", lambda a, b: False)
    with atomic_directory(out) as staging:
        (staging / "new.txt").write_text("new")
    assert _tree(out) == {"keep.txt": "keep", "new.txt": "new"} and _leftovers(tmp_path) == []


def test_atomic_directory_with_a_read_only_parent_moves_files_in_one_by_one(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("old")
    real = os.access
    monkeypatch.setattr(files.os, "access", lambda path, mode: real(path, mode) and os.fspath(path) != str(tmp_path))
    with atomic_directory(out) as staging:
        assert staging.parent == out  # staged inside OUT: its parent cannot hold a staging folder
        (staging / "a.txt").write_text("new")
    assert _tree(out) == {"a.txt": "new"} and _leftovers(out) == []


def _killed_while_writing(out, ready):
    with atomic_directory(out) as staging:
        (staging / "a.txt").write_text("half")
        ready.set()
        time.sleep(60)


def test_a_run_killed_while_writing_leaves_out_intact_and_the_next_run_cleans_up(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("old")
    context = multiprocessing.get_context("fork")
    ready = context.Event()
    child = context.Process(target=_killed_while_writing, args=(out, ready))
    child.start()
    assert ready.wait(30)
    os.kill(child.pid, signal.SIGKILL)
    child.join(10)
    assert _tree(out) == {"a.txt": "old"}
    with atomic_directory(out) as staging:  # the lock died with the process
        (staging / "a.txt").write_text("new")
    assert _tree(out) == {"a.txt": "new"} and _leftovers(tmp_path) == []


# --- one run at a time ------------------------------------------------------------------------

def _hold_lock(out, ready, release):
    with output_lock(out):
        ready.set()
        release.wait(30)


def test_output_lock_keeps_a_second_run_out(tmp_path):
    out = tmp_path / "out"
    context = multiprocessing.get_context("fork")
    ready, release = context.Event(), context.Event()
    holder = context.Process(target=_hold_lock, args=(out, ready, release))
    holder.start()
    try:
        assert ready.wait(30)
        with pytest.raises(OutputError, match=rf"another calibrate run \(process {holder.pid}\) is writing this output"):
            with atomic_directory(out):
                pass
    finally:
        release.set()
        holder.join(10)
    with atomic_directory(out) as staging:
        (staging / "x.txt").write_text("x")
    assert _tree(out) == {"x.txt": "x"}


def test_output_lock_is_reentrant_in_one_process(tmp_path):
    with output_lock(tmp_path / "out") as folder:
        with atomic_directory(tmp_path / "out") as staging:
            (staging / "x.txt").write_text("x")
        assert (folder / "x.txt").read_text() == "x"
    assert _leftovers(tmp_path) == []


# --- no non-finite number reaches a file ------------------------------------------------------

@pytest.mark.parametrize("document, where", [
    ({"joints": [{"a": 1.0}, {"a": 2.0}, {"std": {"a": float("nan")}}]}, r"joints\[2\]\.std\.a is nan"),
    ({"base": np.array([[1.0, 2.0], [np.inf, 0.0]])}, r"base\[1\]\[0\] is inf"),
    ({"plots": [{"xy": [[0.0, 1.0], [np.float32("-inf"), 2.0]]}]}, r"plots\[0\]\.xy\[1\]\[0\] is -inf"),
    ([1.0, math.nan], r"\[1\] is nan"),
    ({"xy": [1.0, None, math.inf]}, r"xy\[2\] is inf"),                      # a null beside it: element by element
    ({"xy": [[float(i), 0.5] for i in range(5000)] + [[1.0, math.nan]]}, r"xy\[5000\]\[1\] is nan"),
])
def test_check_finite_names_the_key_path(document, where):
    with pytest.raises(InternalError, match=rf"^report.json: {where}: a non-finite number reached the writer"):
        check_finite(document, "report.json")


def test_check_finite_allows_null_and_what_is_not_a_number():
    document = {"std": {"a": None}, "ok": [1, 2.5, np.float64(3.0), True], "name": "nan", "arr": np.zeros((2, 2)),
                "nulls": [1.0, None], "names": ["nan", "inf"], "big": [10 ** 400, 2]}
    check_finite(document, "calibration.json")
    assert json.loads(json_text(document | {"arr": None}, "calibration.json"))["std"] == {"a": None}


def test_json_text_writes_strict_json():
    with pytest.raises(InternalError, match="hand.json: fit.rms_mm is nan"):
        json_text({"fit": {"rms_mm": float("nan")}}, "hand.json")


@pytest.mark.parametrize("content, message", [
    ("[1, 2]", "expected a JSON object .* found a JSON array"),
    ('"text"', "found a JSON string"),
    ("{not json", "not valid JSON"),
])
def test_read_json_document_refuses_what_is_not_an_object(tmp_path, content, message):
    (tmp_path / "calibration.json").write_text(content)
    with pytest.raises(CalibrationError, match=message):
        read_json_document(tmp_path, "calibration.json", "calibrate arm")


def test_json_text_writes_lists_of_numbers_on_one_line_and_the_same_document():
    document = {"xy": [[0.5, 1.0], [2.0, -3.25]], "q": [1, 2.5, np.float64(3.0)], "flags": [True, False],
                "names": ["a", "b"], "none": [1.0, None], "rows": [{"v": [0.0, 1.0]}], "empty": [], "text": "x"}
    text = json_text(document, "calibration.json")
    assert json.loads(text) == json.loads(json.dumps(document, default=float))
    assert '"xy": [[0.5, 1.0], [2.0, -3.25]],' in text and '"q": [1, 2.5, 3.0],' in text and '"v": [0.0, 1.0]' in text
    assert '"flags": [\n' in text and '"none": [\n' in text                  # not numbers only: indented as before
    nul = json_text(document | {"label": "a\x00b"}, "calibration.json")       # the marker character in a text
    assert json.loads(nul)["label"] == "a\x00b" and json.loads(nul)["xy"] == document["xy"]


def test_json_text_writes_lists_of_numbers_on_one_line_and_anything_else_indented():
    from collections import namedtuple

    from calibrate.io.files import json_text

    point = namedtuple("point", "x y")
    text = json_text({"a": [1.5, 2, -0.0], "b": [[1, 2], [3, 4.25]], "c": [[1, 2], []], "d": [point(1, 2)], "e": []},
                     "x.json")
    assert '"a": [1.5, 2, -0.0]' in text and '"b": [[1, 2], [3, 4.25]]' in text and '"d": [[1, 2]]' in text
    assert '"c": [\n' in text and '"e": []' in text                 # an empty list among them: not a list of numbers
    assert json.loads(text) == {"a": [1.5, 2, -0.0], "b": [[1, 2], [3, 4.25]], "c": [[1, 2], []], "d": [[1, 2]], "e": []}

"""Every ```sh block of README.md and docs/*.md runs as written and exits as the page says.

Each block runs in a fresh temporary folder holding a copy of the repository's ``samples/`` (and,
beside it, ``../shared`` when the real one exists), one command line at a time through bash, with
the ``calibrate`` of the environment running the tests first on PATH. A line exits 0 unless its
comment says otherwise (``# exits 3: ...``). A block that cannot run in a test (the install line
itself, the whole suite, a long benchmark) carries ``<!-- not run: reason -->`` on the line above.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from support import doc_pages

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
NOT_RUN = re.compile(r"<!-- not run: (.+?) -->")
EXITS = re.compile(r"#\s*exits (\d+)\b")


@dataclass(frozen=True)
class Block:
    page: str
    line: int              # 1-based line of the opening fence
    commands: tuple        # (command text, expected status)
    not_run: str | None    # the reason, when marked


def parse(text: str, page: str) -> list[Block]:
    lines = text.splitlines()
    blocks, i = [], 0
    while i < len(lines):
        if lines[i].strip() == "```sh":
            start, body = i, []
            i += 1
            while lines[i].strip() != "```":
                body.append(lines[i])
                i += 1
            above = next((lines[k] for k in range(start - 1, -1, -1) if lines[k].strip()), "")
            marker = NOT_RUN.search(above)
            blocks.append(Block(page, start + 1, tuple(_commands(body)), marker.group(1) if marker else None))
        i += 1
    return blocks


def _commands(body):
    joined, current = [], ""
    for line in body:
        if line.rstrip().endswith("\\"):
            current += line.rstrip()[:-1] + " "
            continue
        joined.append(current + line)
        current = ""
    for line in joined:
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        expected = EXITS.search(line)
        yield line, int(expected.group(1)) if expected else 0


def all_blocks() -> list[Block]:
    return [b for page in doc_pages() for b in parse(page.read_text(encoding="utf-8"), page.relative_to(ROOT).as_posix())]


def test_the_parser_reads_continuations_expected_statuses_and_markers():
    text = ("x\n<!-- not run: too long -->\n```sh\nbench\n```\n\n```sh\n# a comment\ncalibrate a \\\n  b\n"
            "calibrate validate x   # exits 3: outside tolerance\n```\n")
    first, second = parse(text, "p.md")
    assert first.not_run == "too long" and first.line == 3
    assert second.not_run is None
    assert second.commands == (("calibrate a    b", 0), ("calibrate validate x   # exits 3: outside tolerance", 3))


def test_not_run_blocks_are_few_and_each_says_why():
    marked = [b for b in all_blocks() if b.not_run]
    assert len(marked) <= 5, [f"{b.page}:{b.line}" for b in marked]
    assert all(len(b.not_run) >= 10 for b in marked)
    assert len(all_blocks()) - len(marked) >= 4   # the pages do show commands that run


def _calibrate_bin() -> Path:
    here = Path(sys.executable).parent
    found = here / "calibrate" if (here / "calibrate").exists() else shutil.which("calibrate")
    if not found:
        pytest.skip("no calibrate command installed beside this Python")
    return Path(found).parent


@pytest.mark.parametrize("block", [b for b in all_blocks() if not b.not_run], ids=lambda b: f"{b.page}:{b.line}")
def test_the_block_runs_and_exits_as_documented(block, tmp_path):
    if any("../shared" in c for c, _ in block.commands) and not SHARED.is_dir():
        pytest.skip(f"{block.page}:{block.line} reads ../shared, which is absent")
    work = tmp_path / "repo"
    shutil.copytree(ROOT / "samples", work / "samples")
    if SHARED.is_dir():
        (tmp_path / "shared").symlink_to(SHARED)
    env = dict(os.environ, PATH=f"{_calibrate_bin()}{os.pathsep}{os.environ.get('PATH', '')}")
    for command, expected in block.commands:
        done = subprocess.run(["bash", "-c", command], cwd=work, env=env, capture_output=True, text=True, timeout=600)
        if done.returncode == expected:
            continue
        tail = (done.stderr or done.stdout).strip().splitlines()[-5:]
        pytest.fail(f"{block.page}:{block.line}: `{command}` exited {done.returncode}, documented {expected}: "
                    + " | ".join(tail))


def test_a_command_that_exits_otherwise_than_documented_fails_its_block(tmp_path):
    block = Block("p.md", 1, (("true", 0), ("exit 5", 0)), None)
    with pytest.raises(pytest.fail.Exception, match="exited 5, documented 0"):
        test_the_block_runs_and_exits_as_documented(block, tmp_path)

"""A [meta] value over 1 KiB is refused (issue 31, the independent review's cause 12).

A session whose ``[meta] serial`` was 10 MB long was calibrated and the serial copied into calibration.json,
report.json and report.html. A QA record's value is a line: at most 1024 bytes of UTF-8 now, refused beyond
with one line naming the file, the key, the limit and the size found; a good output already there stays.
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from calibrate.io.meta import META_VALUE_LIMIT
from calibrate.io.session import load_arm_session
from cli import main

REPO = Path(__file__).resolve().parents[2]


def _session(folder: Path, key: str, value: str) -> Path:
    shutil.copytree(REPO / "samples" / "rv2a", folder)
    with open(folder / "session.toml", "a", encoding="utf-8") as handle:
        handle.write(f'\n[meta]\n{key} = "{value}"\n')
    return folder


def _digests(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.mark.parametrize("key, value, size", [("serial", "A" * 10_000_000, "10,000,000"),
                                              ("operator", "A" * (META_VALUE_LIMIT + 1), "1,025"),
                                              ("customer", "\u00e9" * 513, "1,026")])    # bytes, not characters
def test_a_meta_value_over_1_kib_is_refused_and_the_good_output_stays(rv2a_out, tmp_path, key, value, size):
    session = _session(tmp_path / "s", key, value)
    before = _digests(rv2a_out)
    result = CliRunner().invoke(main, ["arm", str(session), "-o", str(rv2a_out)])
    assert result.exit_code == 1, result.output[-2000:]
    assert result.stderr == (f"Error: {session / 'session.toml'}: meta: {key}: expected text of at most 1024 bytes "
                             f"(1 KiB), found {size} bytes\n"), result.stderr[:500]
    assert _digests(rv2a_out) == before


def test_a_meta_value_of_1_kib_is_kept_whole(tmp_path):
    value = "S" * (META_VALUE_LIMIT - 2) + "\u00e9"                                 # 1024 bytes
    assert load_arm_session(_session(tmp_path / "s", "serial", value)).meta == {"serial": value}

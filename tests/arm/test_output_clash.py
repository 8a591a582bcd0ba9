"""An output that would destroy what the command reads is refused before any work (the independent review of
issue 31): `compensate -o` naming its own program or a file of the calibration folder, `track -o` naming the
hand calibration's folder; and a program or targets table beyond its row cap."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from calibrate.arm.program_tables import ROW_LIMIT
from cli import main

REPO = Path(__file__).resolve().parents[2]
PROGRAM = "name,q1,q2,q3,q4,q5,q6\np,-41,64,74,14,-6,-3\n"


def _digests(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def out(rv2a_out):
    return rv2a_out


@pytest.mark.parametrize("target, message", [("{out}/calibration.json", "would replace a file of .*the folder the command"),
                                             ("{out}/report.html", "would replace a file of .*the folder the command"),
                                             ("{program}", "is the input")])
def test_compensate_refuses_an_output_over_what_it_reads(out, tmp_path, target, message):
    program = tmp_path / "p.csv"
    program.write_text(PROGRAM)
    before, text = _digests(out), program.read_text()
    result = CliRunner().invoke(main, ["compensate", str(out), "--program", str(program), "-o",
                                       target.format(out=out, program=program)])
    assert result.exit_code == 1, result.output
    assert re.search(message, result.output), result.output
    assert _digests(out) == before and program.read_text() == text
    for own in (tmp_path / "c.csv", out / f"corrected-{tmp_path.name}.csv"):   # an output of its own works, also in OUT
        ok = CliRunner().invoke(main, ["compensate", str(out), "--program", str(program), "-o", str(own)])
        assert ok.exit_code == 0, ok.output
        own.unlink()


def test_a_program_beyond_the_row_cap_is_refused_with_the_count(out, tmp_path):
    program = tmp_path / "long.csv"
    program.write_text("name,q1,q2,q3,q4,q5,q6\n" + "p,-41,64,74,14,-6,-3\n" * (ROW_LIMIT + 1))
    result = CliRunner().invoke(main, ["compensate", str(out), "--program", str(program), "-o", str(tmp_path / "c.csv")])
    assert result.exit_code == 1 and f"more than {ROW_LIMIT:,} rows" in result.output, result.output
    assert not (tmp_path / "c.csv").exists()


def test_track_refuses_the_hand_calibration_folder_as_its_output(tmp_path):
    hand = tmp_path / "hand"
    result = CliRunner().invoke(main, ["hand", str(REPO / "samples" / "hand"), "-o", str(hand), "--quiet"])
    assert result.exit_code == 0, result.output
    before = _digests(hand)
    result = CliRunner().invoke(main, ["track", str(hand), str(REPO / "samples" / "hand" / "flexion.c3d"), "-o", str(hand)])
    assert result.exit_code == 1 and "is the folder the command reads" in result.output, result.output
    assert _digests(hand) == before

"""A key cell.toml does not know is refused, wherever it is (issue 31, the independent review's cause 10).

``echo 'foo = 1' >> cell.toml`` on the shipped sample put ``foo`` into its last table, [working], and ``calibrate
plan`` went on without a word. Now it is refused: exit 1, one line naming the file, the key with its table and the
keys known there; a plan already written in the output folder stays as it was.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli import main

REPO = Path(__file__).resolve().parents[2]
SAMPLE = (REPO / "samples" / "cell.toml").read_text()


@pytest.fixture(scope="module")
def plan_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "p"
    result = CliRunner().invoke(main, ["plan", "melfa_rv2a", "--cell", str(REPO / "samples" / "cell.toml"), "-o",
                                       str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    return out


def _digests(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.mark.parametrize("text, key, known", [
    (SAMPLE + "foo = 1\n", "working.foo", "count, poses"),                          # the review's case
    (SAMPLE.replace("[[link]]", "[[link]]\nradius = 150", 1), "link[0].radius", "candidates_mm, link, radius_mm, sample"),
    ("noise = 0.5\n" + SAMPLE, "noise", "budget, field_of_view, home"),
])
def test_an_unknown_key_is_refused_naming_it_and_the_known_ones(plan_out, tmp_path, text, key, known):
    assert SAMPLE.rstrip().endswith("count = 50") and "[[link]]" in SAMPLE    # where the keys land
    cell = tmp_path / "cell.toml"
    cell.write_text(text)
    before = _digests(plan_out)
    result = CliRunner().invoke(main, ["plan", "melfa_rv2a", "--cell", str(cell), "-o", str(plan_out)])
    assert result.exit_code == 1, result.output
    assert result.stderr.startswith(f"Error: {cell}: {key}: expected one of ") and result.stderr.count("\n") == 1
    assert known in result.stderr and f"found '{key.split('.')[-1]}'" in result.stderr, result.stderr
    assert _digests(plan_out) == before

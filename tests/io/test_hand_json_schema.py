"""hand.json with an unknown ``schema`` is refused by track and report, as calibration.json's is (issue 31, cause 9).

The independent review changed ``schema`` to another URN: ``calibrate track`` and ``calibrate report`` read the
file as this version's hand calibration, exit 0. Now both refuse it: exit 1, one line naming hand.json, the value
found and the schema this version reads; nothing is written, the folder is left as it was. A hand.json without a
``schema`` (older files) is still read, as calibration.json's reader does.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from calibrate.hand.outputs import SCHEMA
from cli import main

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def hand_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("hand") / "out"
    result = CliRunner().invoke(main, ["hand", str(REPO / "samples" / "hand"), "-o", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    return out


def _digests(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def _with_schema(hand_out: Path, folder: Path, schema) -> Path:
    shutil.copytree(hand_out, folder)
    document = json.loads((folder / "hand.json").read_text())
    if schema is None:
        del document["schema"]
    else:
        document["schema"] = schema
    (folder / "hand.json").write_text(json.dumps(document))
    return folder


@pytest.mark.parametrize("schema", ["urn:x", "urn:calibrate:schema:hand:2", "urn:calibrate:schema:calibration:1", 7])
def test_an_unknown_schema_is_refused_by_track_and_report(hand_out, tmp_path, schema):
    folder = _with_schema(hand_out, tmp_path / "h", schema)
    before = _digests(folder)
    for argv in (["track", str(folder), str(REPO / "samples" / "hand" / "flexion.c3d"), "-o", str(tmp_path / "t")],
                 ["report", str(folder)]):
        result = CliRunner().invoke(main, argv)
        assert result.exit_code == 1, (argv[0], result.output)
        assert result.stderr == f"Error: {folder / 'hand.json'}: schema {schema!r}; this version reads {SCHEMA!r}\n"
    assert _digests(folder) == before and not (tmp_path / "t").exists()


def test_a_hand_json_without_a_schema_is_read_and_its_own_is_the_one_this_version_reads(hand_out, tmp_path):
    assert json.loads((hand_out / "hand.json").read_text())["schema"] == SCHEMA
    folder = _with_schema(hand_out, tmp_path / "h", None)
    result = CliRunner().invoke(main, ["report", str(folder), "--quiet"])
    assert result.exit_code in (0, 3), result.output                 # the verdict's status: the document was read
    assert (folder / "report.html").stat().st_mtime >= (folder / "hand.json").stat().st_mtime

"""A seeded fuzz test of the documents a command reads besides captures (issue 31, "keep the fuzz cases").

Two parts. Mutants of the shipped sample's session.toml, of a spec file and of a calibration.json (values
swapped for huge, non-finite, negative, wrong-typed or deeply nested ones, keys deleted or duplicated, text
cut short, brackets doubled) go through their readers: each must load, or raise one of the tool's own
errors (:class:`calibrate.errors.CalibrationError`) with a one-line message naming the file; never another
exception. Then a fast subset of ``bench/fuzz_documents.py``'s campaign goes through the commands
themselves (``arm``, ``hand``, ``simulate hand``, ``track``, ``report``, ``validate``, ``compensate``, ``correct``), each
in a forked process with a time limit: three cases per surface, a FIFO or a folder in the file's place,
deep nesting or junk; a non-finite or huge number (or a bad path, a pose row deleted); a BOM or CRLF. None may end in a
traceback or a hang, accept a plainly wrong file, change the good output that was there when it refuses,
refuse a BOM or CRLF line ends, or write a NaN. The surfaces of the fifth review's curated mutations
(``REVIEW31E``: a URDF robot file, calibration.json's compliance, hand.json's schema, cell.toml, [meta]) run whole.
"""

from __future__ import annotations

import json
import random
import shutil
import sys
from pathlib import Path

import pytest

from calibrate.arm.document import read_calibration_document
from calibrate.arm.spec import load_spec
from calibrate.errors import CalibrationError
from calibrate.io.session import load_arm_session

sys.path.insert(0, str(Path(__file__).resolve().parent))
from support import load_bench  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SEED, COUNT = 31, 40
VALUES = ["1e308", "-1e308", "nan", "inf", "-1", "0", '"x"', "[]", "{}", "true", "9" * 5000, "[" * 3000 + "]" * 3000,
          '"' + "a" * 10000 + '"', "1.5"]
SPEC = "name = \"fuzz\"\ntcp_rms_mm = 0.5\ntcp_max_mm = 1.0\n[deviation]\nlength_mm = 20.0\n"


def _mutant(text: str, rng: random.Random) -> str:
    kind = rng.choice(["value", "value", "value", "cut", "delete_line", "duplicate_line", "brackets"])
    lines = text.splitlines(True)
    if kind == "cut":
        return text[:rng.randrange(len(text))]
    if kind == "delete_line":
        del lines[rng.randrange(len(lines))]
        return "".join(lines)
    if kind == "duplicate_line":
        k = rng.randrange(len(lines))
        return "".join(lines[:k + 1] + lines[k:])
    if kind == "brackets":
        k = rng.randrange(len(text))
        return text[:k] + rng.choice(["[[", "]]", "{", "}", '"', "=", ","]) + text[k:]
    numbers = [i for i, ch in enumerate(text) if ch.isdigit() and (i == 0 or not text[i - 1].isalnum())]
    if not numbers:
        return text
    start = rng.choice(numbers)
    end = start
    while end < len(text) and (text[end].isdigit() or text[end] in ".e-+"):
        end += 1
    return text[:start] + rng.choice(VALUES) + text[end:]


def _refused_in_one_line(call, name: str):
    try:
        call()
    except CalibrationError as exc:
        message = str(exc)
        assert name in message and "\n" not in message.strip(), message[:300]
    # any other exception propagates and fails the test, with its traceback


@pytest.mark.parametrize("seed", range(COUNT))
def test_mutated_session_spec_and_calibration_documents_are_read_or_refused(tmp_path, seed, calibration_text):
    rng = random.Random(SEED * 1000 + seed)
    folder = tmp_path / "rv2a"
    shutil.copytree(REPO / "samples" / "rv2a", folder)
    session = folder / "session.toml"
    session.write_text(_mutant(session.read_text(), rng))
    _refused_in_one_line(lambda: load_arm_session(folder), "session.toml")
    spec = tmp_path / "spec.toml"
    spec.write_text(_mutant(SPEC, rng))
    _refused_in_one_line(lambda: load_spec(spec), "spec.toml")
    out = tmp_path / "out"
    out.mkdir()
    (out / "calibration.json").write_text(_mutant(calibration_text, rng))
    _refused_in_one_line(lambda: read_calibration_document(out), "calibration.json")


@pytest.fixture(scope="module")
def calibration_text(tmp_path_factory):
    from support import simulated

    from calibrate.arm.outputs import calibration_dict
    from calibrate.arm.pipeline import ArmOptions, calibrate_arm

    _, session = simulated(tmp_path_factory.mktemp("arm") / "s", frames=40, markers_per_link=1)
    return json.dumps(calibration_dict(calibrate_arm(session, ArmOptions(refine=False))), indent=1)


def test_the_good_spec_of_the_mutants_loads(tmp_path):
    """The mutants start from a spec that loads (a mutant of a refused file tests nothing)."""
    (tmp_path / "spec.toml").write_text(SPEC)
    assert load_spec(tmp_path / "spec.toml").tcp_rms == pytest.approx(0.5e-3)


BENCH = load_bench("fuzz_documents")
PER_SURFACE = 3


SURFACES = [s for s in BENCH.SURFACES if s not in BENCH.NEEDS_SHARED or BENCH.SHARED.is_dir()]


@pytest.fixture(scope="module")
def fixtures(tmp_path_factory):
    work = tmp_path_factory.mktemp("fuzz_documents")
    BENCH.prepare(work / "fixtures", set(SURFACES))
    return work


@pytest.fixture(scope="module")
def campaign(fixtures):
    return BENCH.campaign(SURFACES, PER_SURFACE, fixtures, fast=True, fixtures=fixtures / "fixtures")


def test_every_mutation_of_the_fourth_review_is_refused_through_correct_and_simulate_hand(fixtures):
    """The review of issue 31 found each accepted (exit 0, "suspect", a NaN copied into angles.csv), a traceback, or
    a crawl of minutes: calibrate correct's scene, tables, tracked angles and track.json, simulate hand's a_mm in
    metres. Every one of bench/fuzz_documents.py's PLAUSIBILITY mutations of those surfaces, not a drawn share."""
    surfaces = [*BENCH.CORRECT_SURFACES, "hand_file"]
    outcomes = BENCH.campaign(surfaces, 0, fixtures, plausibility=True, fixtures=fixtures / "fixtures")
    assert len(outcomes) == sum(len(BENCH.PLAUSIBILITY[s]) for s in surfaces) >= 25
    bad = [f"{o.case.surface} {o.case.mutation}: {o.kind} {', '.join(BENCH.defects(o))}: {o.message[:200]}"
           for o in outcomes if o.kind != "refused" or BENCH.defects(o)]
    assert not bad, "\n".join(bad)
    assert all(o.code == 1 and o.message.startswith("Error: ") for o in outcomes)


def test_the_fast_campaign_covers_every_surface_and_the_special_files(campaign):
    surfaces = {o.case.surface for o in campaign}
    assert surfaces >= set(BENCH.SURFACES) - BENCH.NEEDS_SHARED
    mutations = [o.case.mutation for o in campaign]
    assert any(m in ("fifo", "folder") for m in mutations) and any(m in ("deep", "junk", "empty") for m in mutations)
    assert sum(o.case.wrong for o in campaign) >= len(surfaces)      # the oracle has plainly wrong cases to judge
    assert any(o.kind == "refused" for o in campaign) and any(o.kind == "accepted" for o in campaign)


def test_no_mutant_through_the_commands_crashes_hangs_is_wrongly_accepted_or_changes_a_good_output(campaign):
    bad = [f"{o.case.surface} {o.case.index} ({o.case.mutation[:30]}): {', '.join(BENCH.defects(o))}: {o.message[:200]}"
           for o in campaign if BENCH.defects(o)]
    assert not bad, "\n".join(bad)
    refused = [o for o in campaign if o.kind == "refused"]
    assert all(o.message.startswith("Error: ") and "\n" not in o.message for o in refused)


def test_the_oracle_sees_a_traceback_a_hang_a_changed_folder_and_a_written_nan(tmp_path):
    """The campaign's judge must be able to fail: each kind of defect, made on purpose, is counted."""
    case = BENCH.Case("report", 0, "value nan", True, b"{}")
    assert BENCH.defects(BENCH.Outcome(case, "accepted", 0, "", False, [])) == ["wrong accepted"]
    assert BENCH.defects(BENCH.Outcome(case, "refused", 1, "", True, ["report.json"])) == ["folder changed", "NaN written"]
    hang = BENCH.run_command(["--version"], tmp_path, timeout=0.0)
    assert hang == {"hang": True}
    crash = BENCH.run_command(["report", str(tmp_path / "nothing")], tmp_path)
    assert crash["code"] in (1, 2) and crash["traceback"] is None

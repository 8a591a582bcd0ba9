"""A seeded fuzz test of the documents a command reads besides captures (issue 31, "keep the fuzz cases").

Mutants of the shipped sample's session.toml, of a spec file and of a calibration.json (values swapped
for huge, non-finite, negative, wrong-typed or deeply nested ones, keys deleted or duplicated, text cut
short, brackets doubled) go through their readers: each must load, or raise one of the tool's own errors
(:class:`calibrate.errors.CalibrationError`) with a one-line message naming the file; never another
exception. The whole campaign is ``bench/`` work; this is the fast subset.
"""

from __future__ import annotations

import json
import random
import shutil
from pathlib import Path

import pytest

from calibrate.arm.document import read_calibration_document
from calibrate.arm.spec import load_spec
from calibrate.errors import CalibrationError
from calibrate.io.session import load_arm_session

REPO = Path(__file__).resolve().parents[1]
SEED, COUNT = 31, 40
VALUES = ["1e308", "-1e308", "nan", "inf", "-1", "0", '"x"', "[]", "{}", "true", "9" * 5000, "[" * 3000 + "]" * 3000,
          '"' + "a" * 10000 + '"', "1.5"]
SPEC = "[tolerances]\ntcp_rms_mm = 0.5\nheld_out_max_mm = 1.0\n"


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

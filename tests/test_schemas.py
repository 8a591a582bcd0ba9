"""The JSON Schemas shipped in calibrate/schemas: valid schemas, named by every document, able to refuse.

The outputs themselves are checked where they are made, with :func:`assert_valid`: the shipped samples
in tests/arm/test_outputs.py (calibration.json, report.json, calibrate arm --json) and
tests/hand/test_hand_cli.py (hand.json, calibrate hand --json), a spec and a [meta] table in
tests/arm/test_outputs_qa.py, calibrate validate --json in tests/arm/test_validate.py, calibrate
inspect --json and robots --json in tests/arm/test_arm_cli.py; and here: track.json, calibrate
inspect --json with a refused file, calibrate robots --json, the lines of a batch's --json and the
three simulators' truth.json.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from click.testing import CliRunner

from calibrate.arm.document import SCHEMA as CALIBRATION_SCHEMA
from calibrate.arm.report import REPORT_SCHEMA
from calibrate.arm.validate import VALIDATION_SCHEMA
from calibrate.hand.outputs import SCHEMA as HAND_SCHEMA
from calibrate.hand.outputs import SUMMARY_SCHEMA as HAND_SUMMARY_SCHEMA
from calibrate.observe.correct_outputs import SCHEMA as CORRECT_SCHEMA
from calibrate.observe.track_outputs import SCHEMA as TRACK_SCHEMA
from calibrate.io.schemas import SCHEMAS, json_schema, schema_id
from calibrate.kinematics.truth import _OTHER_TRUTHS as OTHER_TRUTHS
from calibrate.kinematics.truth import ARM_TRUTH_SCHEMA as LOADED_TRUTH_SCHEMA
from calibrate.simulate.arm import TRUTH_SCHEMA as ARM_TRUTH_SCHEMA
from calibrate.simulate.hand import TRUTH_SCHEMA as HAND_TRUTH_SCHEMA
from calibrate.simulate.trial import TRUTH_SCHEMA as TRIAL_TRUTH_SCHEMA
from cli import main


def _no_constants(name):
    raise ValueError(f"{name} in a JSON output (NaN and Infinity are not JSON)")


def assert_valid(document, name: str | None = None) -> dict:
    """Parse (text or a path: NaN and Infinity refused) and validate a document against its schema, or ``name``'s."""
    if isinstance(document, Path):
        document = document.read_text(encoding="utf-8")
    if isinstance(document, str):
        document = json.loads(document, parse_constant=_no_constants)
    schema = json_schema(name or document["schema"])
    assert document["schema"] == schema["$id"]
    errors = sorted(jsonschema.Draft202012Validator(schema).iter_errors(document), key=lambda e: list(e.path))
    assert not errors, "\n".join(f"{list(e.path)}: {e.message[:300]}" for e in errors[:10])
    return document


def test_every_schema_is_a_valid_2020_12_schema_with_a_versioned_id():
    for name in SCHEMAS:
        schema = json_schema(name)
        jsonschema.Draft202012Validator.check_schema(schema)
        assert schema["$id"] == f"urn:calibrate:schema:{name}:1"
        assert json_schema(schema["$id"]) == schema


def test_the_documents_name_the_schemas_that_ship():
    printed = {schema_id(name) for name in ("inspect", "robots", "batch")}   # the CLI's documents, by name
    assert {CALIBRATION_SCHEMA, REPORT_SCHEMA, VALIDATION_SCHEMA, HAND_SCHEMA, HAND_SUMMARY_SCHEMA, TRACK_SCHEMA,
            ARM_TRUTH_SCHEMA, HAND_TRUTH_SCHEMA, TRIAL_TRUTH_SCHEMA, CORRECT_SCHEMA} | printed == \
        {json_schema(name)["$id"] for name in SCHEMAS}
    assert ARM_TRUTH_SCHEMA == LOADED_TRUTH_SCHEMA and {HAND_TRUTH_SCHEMA, TRIAL_TRUTH_SCHEMA} <= set(OTHER_TRUTHS)


def test_an_unknown_schema_is_refused():
    with pytest.raises(KeyError, match="no schema 'tracks'"):
        json_schema("tracks")


MINIMAL_VALIDATION = {"format": 1, "schema": VALIDATION_SCHEMA, "passed": True,
                      "tolerance": {"length_mm": 1.0, "angle_deg": 0.1}, "failures": [], "nominal": None,
                      "poses": {"kind": "poses", "against": "s", "passed": True, "failures": [],
                                "tcp": {"mean_mm": 0.1, "rms_mm": 0.1, "max_mm": 0.2, "poses": 2}, "poses_mm": [0.1, None]}}


@pytest.mark.parametrize("change, where", [
    (lambda d: d.update(format=2), "format"),
    (lambda d: d.update(nominal=None, poses=None), "neither check"),
    (lambda d: d["poses"]["tcp"].update(rms_mm=-1.0), "a negative RMS"),
    (lambda d: d["poses"].update(poses_mm=["0.1"]), "a number as text"),
    (lambda d: d.pop("tolerance"), "a missing key"),
])
def test_a_schema_refuses_a_document_that_breaks_it(change, where):
    assert_valid(json.loads(json.dumps(MINIMAL_VALIDATION)))
    document = json.loads(json.dumps(MINIMAL_VALIDATION))
    change(document)
    with pytest.raises(AssertionError):
        assert_valid(document, "validation")


def test_nan_in_an_output_is_refused():
    with pytest.raises(ValueError, match="NaN in a JSON output"):
        assert_valid(json.dumps(MINIMAL_VALIDATION).replace("0.2", "NaN"))


# --- the documents without a home of their own: validated here ----------------------------------

@pytest.fixture(scope="module")
def hand_run(tmp_path_factory):
    """A simulated glove session (hand.toml, truth.json), its thesis calibration (fast), a trial of the person
    (truth.json) and the track of that trial (the document track.json holds)."""
    from calibrate.hand.model import load_hand
    from calibrate.hand.outputs import hand_dict
    from calibrate.hand.pipeline import HandOptions, calibrate_hand
    from calibrate.observe.track import TrackOptions, track_hand
    from calibrate.observe.track_outputs import track_dict
    from calibrate.simulate.hand import HandSimulationOptions, session_of, simulate_hand, write_hand_session

    root = tmp_path_factory.mktemp("hand_documents")
    sim = simulate_hand(load_hand(), np.random.default_rng(5), HandSimulationOptions(frames=600, cycles=3), seed=5)
    write_hand_session(sim, root / "session")
    calibration = calibrate_hand(session_of(sim, root / "session"), HandOptions(method="thesis"), capture=sim.capture)
    (root / "hand").mkdir()
    (root / "hand" / "hand.json").write_text(json.dumps(hand_dict(calibration)), encoding="utf-8")
    result = CliRunner().invoke(main, ["simulate", "trial", str(root / "session"), "-o", str(root / "trial"),
                                       "--duration", "2", "--occlusion", "m1m3"])
    assert result.exit_code == 0, result.output
    track = track_hand(root / "hand", root / "trial" / "trial.c3d", TrackOptions())
    return root, json.dumps(track_dict(track), allow_nan=False)


def test_track_json_follows_its_schema(hand_run):
    _, text = hand_run
    document = assert_valid(text, "track")
    assert document["fingers"] and all(name in document for name in document["fingers"])
    broken = json.loads(text)
    broken[broken["fingers"][0]]["angles"]["meas_unit"] = "rad"
    with pytest.raises(AssertionError):
        assert_valid(broken)


def test_the_hand_and_trial_simulators_truths_follow_their_schemas(hand_run):
    root, _ = hand_run
    hand = assert_valid(root / "session" / "truth.json", "hand-truth")
    trial = assert_valid(root / "trial" / "truth.json", "trial-truth")
    assert set(hand["fingers"]) == set(trial["fingers"])


def test_the_arm_simulators_truth_follows_its_schema(tmp_path):
    result = CliRunner().invoke(main, ["simulate", "arm", "stanford_arm", "--frames", "10", "--validation-poses", "2",
                                       "-o", str(tmp_path / "s")])
    assert result.exit_code == 0, result.output
    truth = assert_valid(tmp_path / "s" / "truth.json", "arm-truth")
    assert [row["type"] for row in truth["dh"]["joints"]] == ["revolute", "revolute", "prismatic"] + ["revolute"] * 3
    truth["dh"]["joints"][0]["convention"] = "MDH"
    with pytest.raises(AssertionError):
        assert_valid(truth)


def test_inspect_json_is_one_document_with_a_refused_file_in_its_place(tmp_path):
    CliRunner().invoke(main, ["simulate", "arm", "ur5", "--frames", "10", "--readings", "-o", str(tmp_path / "s")])
    (tmp_path / "broken.c3d").write_bytes(b"not a c3d")
    result = CliRunner().invoke(main, ["inspect", "--json", str(tmp_path / "s" / "joint1.c3d"),
                                       str(tmp_path / "broken.c3d")])
    assert result.exit_code == 1 and "broken.c3d" in result.stderr
    document = assert_valid(result.stdout, "inspect")
    good, bad = document["files"]
    assert good["frames"] == 10 and [a["name"] for a in good["analogs"]] == [f"q{k}" for k in range(1, 7)]
    assert bad["file"] == str(tmp_path / "broken.c3d") and "error" in bad


def test_robots_json_follows_its_schema():
    result = CliRunner().invoke(main, ["robots", "--json"])
    assert result.exit_code == 0, result.output
    robots = {row["name"]: row for row in assert_valid(result.stdout, "robots")["robots"]}
    assert robots["stanford_arm"]["types"] == "RRPRRR" and robots["hand_default"]["kind"] == "hand"


def test_a_batch_prints_json_lines_one_object_per_session_as_it_finishes(tmp_path):
    import calibrate.arm.batch as batch

    good, broken = tmp_path / "good", tmp_path / "broken"
    result = CliRunner().invoke(main, ["simulate", "arm", "ur5", "--frames", "60", "--validation-poses", "3", "-o",
                                       str(good)])
    assert result.exit_code == 0, result.output
    shutil.copytree(good, broken)
    (broken / "session.toml").write_text((good / "session.toml").read_text() + "\nspeed = 3\n")
    lines = []
    real = batch._calibrate_sessions

    def spy(sessions, out_root, options, jobs, spec, urdf_root, on_result):   # what was printed when each finished
        def heard(result):
            on_result(result)
            sys.stdout.flush()
            lines.append((result.session, sys.stdout.buffer.getvalue().decode().count("\n")))
        return real(sessions, out_root, options, jobs, spec, urdf_root, heard)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(batch, "_calibrate_sessions", spy)
        result = CliRunner().invoke(main, ["arm", str(good), str(broken), "-o", str(tmp_path / "out"), "--json",
                                           "--no-refine"])
    assert result.exit_code == 1, result.output
    rows = [assert_valid(line, "batch") for line in result.stdout.splitlines()]
    assert [row["session"] for row in rows] == [str(good), str(broken)]
    assert lines == [(str(good), 1), (str(broken), 2)]                    # each line out as its session finished
    assert rows[0]["error"] is None and rows[0]["verdict"] in ("ok", "suspect")
    assert rows[1]["error_type"] == "SessionError" and "speed: unknown key" in rows[1]["error"]


def test_no_finger_name_can_take_a_key_of_hand_json_or_track_json(hand_run):
    from calibrate.io.hand_session import RESERVED_FINGER_NAMES

    root, text = hand_run
    for document in (json.loads((root / "hand" / "hand.json").read_text()), json.loads(text)):
        assert set(document) - set(document["fingers"]) <= RESERVED_FINGER_NAMES


@pytest.mark.parametrize("path", sorted((Path(__file__).resolve().parents[1] / "samples").glob("*/*.json")),
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_json_file_of_the_samples_names_and_meets_its_schema(path):
    """The shipped samples are outputs too (the simulators' truth.json): each names a shipped schema and meets it
    (they were written before truths carried one; an independent review found them failing their own schemas)."""
    assert_valid(path)

"""Static poses whose positions are read in the wrong length unit are refused when the session is loaded.

The TIAGo postures declared in mm (they are in m) reached the fit with every position 1000 times too small and
took 20 s (idle; 40-74 s at load 10) to end `failed`. The markers' spread over the poses is now set against the
nominal robot's at their readings, a factor of 5 either way refused naming the unit."""

from __future__ import annotations

import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from calibrate.errors import SessionError
from calibrate.io.pose_spread import SPREAD_FACTOR, spread, spread_problem
from calibrate.io.reader import read_capture
from calibrate.io.session import load_arm_session

REPO = Path(__file__).resolve().parents[2]
TIAGO = REPO.parent / "shared" / "realdata" / "tiago_qualisys"


def test_spread_is_the_rms_distance_from_the_centre_of_the_finite_rows():
    points = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 2.0, 0], [0, -2.0, 0], [np.nan, 0, 0]])
    assert spread(points) == pytest.approx(math.sqrt((1 + 1 + 4 + 4) / 4), rel=1e-15)
    assert math.isnan(spread(points[:2]))


def test_spread_problem_only_beyond_the_factor_either_way():
    assert spread_problem(0.3, 0.25) is None and spread_problem(0.3 / 1000, 0.25) == "small"
    assert spread_problem(0.25 / (SPREAD_FACTOR * 1.01), 0.25) == "small"
    assert spread_problem(0.25 / (SPREAD_FACTOR * 0.99), 0.25) is None
    assert spread_problem(0.001, 0.05) is None                   # poses close together: too small says nothing
    assert spread_problem(10 * 0.3, 0.3) == "large" and spread_problem(1.6, 0.3) is None


def _table_session(tmp_path, unit: str) -> Path:
    """samples/rv2a's 20 validation poses as one CSV (TCP in m, readings in deg), declared in ``unit``."""
    folder = tmp_path / unit
    shutil.copytree(REPO / "samples" / "rv2a", folder)
    session = load_arm_session(folder)
    tcp = read_capture(session.validation.source).marker("TCP")
    rows = [",".join(f"{v:.9g}" for v in list(p) + list(np.degrees(q))) for p, q in zip(tcp, session.validation.poses)]
    (folder / "held_out.csv").write_text("x,y,z,q1,q2,q3,q4,q5,q6\n" + "\n".join(rows) + "\n")
    text = (folder / "session.toml").read_text()
    text = text[:text.index("[validation]")] + (
        f'[tables.held]\nrows = "stops"\nlength_unit = "{unit}"\nreadings = {{1 = "q1", 2 = "q2", 3 = "q3", '
        f'4 = "q4", 5 = "q5", 6 = "q6"}}\n[tables.held.markers]\nTCP = ["x", "y", "z"]\n\n'
        '[validation]\ncapture = "held_out.csv"\ntable = "held"\n')
    (folder / "session.toml").write_text(text)
    return folder


def test_held_out_poses_in_the_wrong_length_unit_are_refused_naming_it(tmp_path):
    good = load_arm_session(_table_session(tmp_path, "m"))
    assert good.validation.poses.shape == (20, 6)
    for unit, word in (("mm", "small by"), ("cm", "small by")):
        folder = _table_session(tmp_path, unit)
        with pytest.raises(SessionError) as caught:
            load_arm_session(folder)
        message = str(caught.value)
        assert message.startswith(f"{folder / 'session.toml'}: validation: capture: the markers of 'held_out.csv' "
                                  "spread ") and "\n" not in message, message
        assert word in message and f'tables.held: length_unit = "{unit}"' in message, message


@pytest.mark.skipif(not TIAGO.is_dir(), reason="the third-party TIAGo postures are not here (../shared/realdata)")
def test_the_tiago_postures_declared_in_mm_are_refused_at_once(tmp_path):
    sys.path.insert(0, str(REPO / "tests"))
    from support import readme_block

    block = readme_block("# session.toml of tiago_qualisys")
    for path in sorted(TIAGO.glob("*.csv")):
        (tmp_path / path.name).symlink_to(path)
    (tmp_path / "session.toml").write_text(block)
    assert load_arm_session(tmp_path, allow_outside=True).poses[0].poses.shape[0] == 37     # as documented: fine
    (tmp_path / "session.toml").write_text(block.replace('length_unit = "m"', 'length_unit = "mm"'))
    with pytest.raises(SessionError, match=r"spread 0\.3\d* mm about their centre over the \d+ poses, where the nominal "
                                           r"tiago moves link8 2\d\d mm .*tables\.qualisys: length_unit = \"mm\""):
        load_arm_session(tmp_path, allow_outside=True)

"""A session that leaves out joint_units is read in degrees; one whose revolute readings are radians is refused.

issue 31 (review 2): joint_units is optional, and a session in radians that omitted it was read as degrees, every
joint within 6.3 deg of zero. Refused, not warned of (calibrate/io/joint_units.py says why)."""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import pytest

from calibrate.errors import SessionError
from calibrate.io.session import load_arm_session

REPO = Path(__file__).resolve().parents[2]


def _rv2a(tmp_path, radians: bool) -> Path:
    """samples/rv2a without its joint_units line, its readings kept in degrees or turned into radians."""
    folder = tmp_path / ("rad" if radians else "deg")
    shutil.copytree(REPO / "samples" / "rv2a", folder)
    text = (folder / "session.toml").read_text().replace('joint_units = "deg"\n', "")
    if radians:
        def turned(line):   # the readings: home, the sweeps' ends, the validation poses' rows
            if not re.match(r"(home|start|end) =|  \[", line):
                return line
            return re.sub(r"-?\d+(\.\d+)?", lambda m: repr(math.radians(float(m.group()))), line)
        text = "\n".join(turned(line) for line in text.split("\n"))
    (folder / "session.toml").write_text(text)
    return folder


def test_omitted_joint_units_on_degree_readings_is_the_default(tmp_path):
    session = load_arm_session(_rv2a(tmp_path, radians=False))
    assert session.joint_units == "deg"
    assert session.home.tolist() == pytest.approx([math.radians(v) for v in (-41.0, 64.0, 74.0, 14.0, -6.0, -3.0)])


def test_omitted_joint_units_on_radian_readings_is_refused_naming_the_key(tmp_path):
    folder = _rv2a(tmp_path, radians=True)
    with pytest.raises(SessionError) as caught:
        load_arm_session(folder)
    message = str(caught.value)
    assert message.startswith(f"{folder / 'session.toml'}: joint_units: missing, so the readings are degrees"), message
    assert "the largest 2.793" in message and 'expected joint_units = "rad"' in message, message
    text = (folder / "session.toml").read_text()
    (folder / "session.toml").write_text(text.replace('robot = "melfa_rv2a"\n', 'robot = "melfa_rv2a"\njoint_units = "rad"\n'))
    assert load_arm_session(folder).home[0] == pytest.approx(math.radians(-41.0))

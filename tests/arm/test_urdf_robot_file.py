"""A URDF robot file checked at load as a DH table is (issue 31, the independent review's causes 1 and 8).

A URDF nested 2,000 deep ran the whole calibration and then raised RecursionError writing robot.urdf; inverted
limits, NaN limits and a joint origin of 1e308 were taken (the last refused only after 32 lines of numpy
warnings, as a defect). Each goes through ``calibrate arm`` on a copy of samples/ur5 whose robot is
example-robot-data's ur5_robot.urdf: exit 1, one line naming the file, the joint and the key, nothing on stderr
before it, and the good output folder that was there byte-identical. Limits the file gives are the chain's.
"""

from __future__ import annotations

import copy
import hashlib
import math
import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from click.testing import CliRunner

from calibrate.errors import ModelError
from calibrate.io.urdf import _indent, read_urdf_tree
from calibrate.kinematics.chain import example_robot_data_dir, load_urdf
from calibrate.kinematics.urdf_checks import MAX_DEPTH
from cli import main

REPO = Path(__file__).resolve().parents[2]
PAN = 'lower="-6.28318530718" upper="6.28318530718"'


@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    """samples/ur5 with its robot as a URDF file beside the session, and its good output."""
    folder = tmp_path_factory.mktemp("ur5urdf")
    session = folder / "s"
    shutil.copytree(REPO / "samples" / "ur5", session)
    shutil.copy(example_robot_data_dir() / "ur_description/urdf/ur5_robot.urdf", session / "ur5.urdf")
    text = (session / "session.toml").read_text()
    (session / "session.toml").write_text(text.replace('robot = "ur5"', 'robot = "ur5.urdf"\nroot = "base_link"\n'
                                                                         'tip = "tool0"', 1))
    assert PAN in (session / "ur5.urdf").read_text()
    result = CliRunner().invoke(main, ["arm", str(session), "-o", str(folder / "out"), "--quiet"])
    assert result.exit_code == 0, result.output
    return session, folder / "out"


def _digests(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


MUTATIONS = {
    "nested 2000 deep": (lambda t: t.replace("</robot>", "<x>" * 2000 + "</x>" * 2000 + "</robot>"),
                         f"elements nested more than {MAX_DEPTH} deep"),
    "first limit inverted": (lambda t: t.replace(PAN, 'lower="6.28318530718" upper="-6.28318530718"', 1),
                             "joint 'shoulder_pan_joint' <limit>: lower 6.28319 and upper -6.28319 are not increasing"),
    "second limit inverted": (lambda t: re.sub(r'lower="(-?[\d.]+)" upper="(-?[\d.]+)"', r'lower="\2" upper="\1"', t,
                                               count=2), "joint 'shoulder_pan_joint' <limit>: lower 6.28319"),
    "limits equal": (lambda t: t.replace(PAN, 'lower="0.5" upper="0.5"', 1), "are not increasing"),
    "lower nan": (lambda t: t.replace(PAN, 'lower="nan" upper="6.28318530718"', 1), "lower is 'nan'; expected a finite"),
    "upper inf": (lambda t: t.replace(PAN, 'lower="-1" upper="inf"', 1), "upper is 'inf'; expected a finite"),
    "origin 1e308": (lambda t: t.replace('xyz="0.0 0.0 0.089159"', 'xyz="0.0 0.0 1e308"'),
                     "joint 'shoulder_pan_joint' <origin> xyz holds '0.0 0.0 1e308'; expected finite values within"),
    "origin rpy nan": (lambda t: re.sub(r'rpy="[^"]*"', 'rpy="0 nan 0"', t, count=3), "<origin> rpy holds '0 nan 0'"),
}


@pytest.mark.parametrize("mutation", sorted(MUTATIONS))
def test_a_bad_urdf_is_refused_at_load_in_one_line_and_the_good_output_stays(ur5, tmp_path, mutation):
    good_session, good_out = ur5
    edit, words = MUTATIONS[mutation]
    session, out = tmp_path / "s", tmp_path / "out"
    shutil.copytree(good_session, session)
    shutil.copytree(good_out, out)
    urdf = session / "ur5.urdf"
    urdf.write_text(edit(urdf.read_text()))
    before = _digests(out)
    result = CliRunner().invoke(main, ["arm", str(session), "-o", str(out)])
    assert result.exit_code == 1, result.output + result.stderr
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("Error: "), result.stderr[:2000]
    assert "ur5.urdf" in result.stderr and words in result.stderr, result.stderr
    assert _digests(out) == before


def _urdf(tmp_path, limit: str, kind: str = "revolute") -> Path:
    path = tmp_path / "one.urdf"
    path.write_text(f'<robot name="one"><link name="a"/><link name="b"/><joint name="j" type="{kind}"><parent link="a"/>'
                    f'<child link="b"/><axis xyz="0 0 1"/><limit effort="1" velocity="1" {limit}/></joint></robot>')
    return path


@pytest.mark.parametrize("limit, kind, expected", [
    ('lower="-0.1" upper="0.1"', "revolute", (-0.1, 0.1)),          # the file's, however narrow
    ('lower="-0.25" upper="0.5"', "prismatic", (-0.25, 0.5)),
    ('', "revolute", (-2 * math.pi, 2 * math.pi)),                   # none given: urdfdom's 0, 0
    ('lower="0" upper="0"', "prismatic", (-1.0, 1.0)),
    ('lower="-1e16" upper="1e16"', "revolute", (-2 * math.pi, 2 * math.pi)),   # sdformat's unbounded
])
def test_the_limits_a_urdf_gives_are_the_chains(tmp_path, limit, kind, expected):
    chain = load_urdf(_urdf(tmp_path, limit, kind))
    assert chain.joints[0].limits == pytest.approx(expected, abs=1e-12)


def test_the_urdf_tree_reader_refuses_a_deep_file_and_the_indenting_does_not_recurse(tmp_path):
    path = tmp_path / "deep.urdf"
    path.write_text('<robot name="r">' + "<x>" * (MAX_DEPTH + 1) + "</x>" * (MAX_DEPTH + 1) + "</robot>")
    with pytest.raises(ModelError, match=f"deep.urdf: elements nested more than {MAX_DEPTH} deep"):
        read_urdf_tree(path)
    deep = root = ET.Element("robot")
    for _ in range(20000):                              # far beyond Python's recursion limit
        deep = ET.SubElement(deep, "x")
    _indent(root)
    assert deep.tail == "\n" + "  " * 19999
    shallow = ET.parse(example_robot_data_dir() / "ur_description/urdf/ur5_robot.urdf").getroot()
    theirs, ours = copy.deepcopy(shallow), copy.deepcopy(shallow)
    ET.indent(theirs, space="  ")
    _indent(ours)
    assert ET.tostring(ours) == ET.tostring(theirs)      # the same whitespace as ElementTree's own


def test_a_home_outside_the_urdfs_limits_is_warned_of_as_a_dh_tables_is(ur5, tmp_path):
    """Limits of +-0.1 rad and a home of 20 deg (the review's case): the session's home is checked against the
    robot file's limits as its poses are, a warning (a robot file's limits may be narrower than the arm's), for a
    URDF and a DH table alike; the limits of the URDF are the chain's, not +-2 pi."""
    from calibrate.io.session import load_arm_session

    session = tmp_path / "s"
    shutil.copytree(ur5[0], session)
    urdf = session / "ur5.urdf"
    urdf.write_text(urdf.read_text().replace(PAN, 'lower="-0.1" upper="0.1"', 1))
    result = CliRunner().invoke(main, ["arm", str(session), "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    assert "warning: home: joint 1 (shoulder_pan_joint)'s reading is 20 deg, outside its limits [-5.72958," in result.output
    dh = tmp_path / "rv2a"
    shutil.copytree(REPO / "samples" / "rv2a", dh)
    table = (REPO / "robots" / "melfa_rv2a.toml").read_text()
    first = re.search(r"^limits = \[[^]]*\]", table, flags=re.M)
    (dh / "robot.toml").write_text(table[:first.start()] + "limits = [-5.0, 5.0]" + table[first.end():])
    text = (dh / "session.toml").read_text()
    (dh / "session.toml").write_text(text.replace('robot = "melfa_rv2a"', 'robot = "robot.toml"', 1))
    warnings = [w for w in load_arm_session(dh).warnings if w.startswith("home:")]
    assert len(warnings) == 1 and warnings[0].startswith("home: joint 1 (j1)'s reading is -41 deg, outside its limits "
                                                         "[-5, 5] deg"), warnings

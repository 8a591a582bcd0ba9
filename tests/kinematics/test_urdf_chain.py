"""The direct URDF reader gives Pinocchio's chain on every URDF of example-robot-data it accepts,
and leaves to Pinocchio what it is not sure of."""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest

from calibrate.errors import ModelError
from calibrate.kinematics import chain as chains
from calibrate.kinematics.urdf_chain import direct_chain
from calibrate.kinematics.urdf_checks import checked_limits


def _same(direct, reference):
    assert [j.name for j in direct.joints] == [j.name for j in reference.joints]
    assert [j.kind for j in direct.joints] == [j.kind for j in reference.joints]
    for ours, theirs in zip(direct.joints, reference.joints):
        np.testing.assert_allclose(ours.origin, theirs.origin, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ours.axis, theirs.axis, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ours.limits, theirs.limits, rtol=0, atol=1e-12)
    np.testing.assert_allclose(direct.tool, reference.tool, rtol=0, atol=1e-12)
    assert (direct.root_link, direct.tip_link) == (reference.root_link, reference.tip_link)


def _leaves(path):
    robot = ElementTree.parse(path).getroot()
    parents = {joint.find("parent").get("link") for joint in robot.findall("joint")}
    return [link.get("name") for link in robot.findall("link") if link.get("name") not in parents]


def test_every_example_robot_urdf_it_reads_equals_pinocchios_chain():
    try:
        folder = chains.example_robot_data_dir()
    except ModelError as exc:
        pytest.skip(str(exc))
    compared = fell_back = 0
    for path in sorted(folder.rglob("*.urdf")):
        for tip in [None] + _leaves(path)[:3]:
            if direct_chain(path, None, tip) is None:
                fell_back += 1
                continue
            try:
                reference = checked_limits(chains._pinocchio_chain(path, None, tip, None), path)   # (both readers'
                # limits go through it: the file's, or +-2 pi where it gives none or an unbounded +-1e16)
            except ModelError:
                continue                      # Pinocchio's tree has no such chain (its message stays)
            _same(chains.load_urdf(path, None, tip), reference)
            compared += 1
    for name, (relative, root, tip) in chains.EXAMPLE_ROBOTS.items():
        assert direct_chain(folder / relative, root, tip) is not None, name
        _same(chains.load_urdf(folder / relative, root, tip),
              checked_limits(chains._pinocchio_chain(folder / relative, root, tip, None), folder / relative))
        compared += 1
    assert compared > 100 and fell_back > 0, (compared, fell_back)


URDF = """<robot name="r">
  <link name="base"/><link name="a"/><link name="b"/><link name="t1"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.1" rpy="0.1 0.2 0.3"/><axis xyz="0 0 2"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j2" type="{kind}"><parent link="a"/><child link="b"/>
    <origin xyz="0.2 0 0"/><axis xyz="0 1 0"/>{limit}{mimic}</joint>
  <joint name="f1" type="fixed"><parent link="b"/><child link="t1"/><origin xyz="0 0 0.05"/></joint>
  {other}
</robot>"""


def _write(tmp_path, **parts):
    values = {"kind": "continuous", "limit": "", "mimic": "", "other": ""}
    values.update(parts)
    path = tmp_path / "r.urdf"
    path.write_text(URDF.format(**values))
    return path


def test_a_small_urdf_by_hand(tmp_path):
    path = _write(tmp_path)
    joints, tool, root, tip = direct_chain(path, None, None)
    assert (root, tip) == ("base", "t1")                     # the one deepest link (t1 beyond b by a fixed joint)
    assert [j[0] for j in joints] == ["j1", "j2"] and [j[1] for j in joints] == ["revolute", "revolute"]
    np.testing.assert_allclose(joints[0][3], [0, 0, 1])                  # the axis made unit
    assert joints[1][4] == (-2 * np.pi, 2 * np.pi)                       # continuous
    np.testing.assert_allclose(tool[:3, 3], [0, 0, 0.05])
    _same(chains.load_urdf(path), chains._pinocchio_chain(path, None, None, None))


@pytest.mark.parametrize("parts", [
    {"other": '<link name="t2"/><joint name="f2" type="fixed"><parent link="b"/><child link="t2"/></joint>'},   # two tips to choose
    {"kind": "floating"},
    {"kind": "revolute"},                                                                     # no limit: urdfdom's case
    {"mimic": '<mimic joint="j1"/>'},
    {"other": '<link name="t2"/><joint name="j1" type="fixed"><parent link="b"/><child link="t2"/></joint>'},   # a name twice
])
def test_what_it_is_not_sure_of_goes_to_pinocchio(tmp_path, parts):
    assert direct_chain(_write(tmp_path, **parts), None, None) is None


def test_broken_xml_goes_to_pinocchio_and_its_message(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text("<robot><link name='a'/>")
    assert direct_chain(path, None, None) is None
    with pytest.raises(ModelError, match="not a valid URDF"):
        chains.load_urdf(path)


@pytest.mark.parametrize("change", [
    ("<robot name=\"r\">", "<!DOCTYPE robot [<!ATTLIST origin xyz CDATA \"0 0 5\">]>\n<robot name=\"r\">"),  # defaults
    ("<robot name=\"r\">", "<robot>"),                                                  # urdfdom wants a name
    ('xyz="0.2 0 0"', 'xyz="0.2\t0 0"'),                                                # urdfdom splits on spaces
    ('xyz="0.2 0 0"', 'xyz="0.2 0 1_0"'),                                               # Python's float() only
    ('xyz="0.2 0 0"', 'xyz="0.2 0 \u0661"'),                                            # an Arabic-Indic digit
    ('effort="1" velocity="1"', 'velocity="1"'),                                        # a limit without effort
    ('<axis xyz="0 0 2"/>', '<axis xyz="0 0 2"/><dynamics damping="x"/>'),              # a number urdfdom reads
    ('<axis xyz="0 0 2"/>', '<axis/>'),                                                 # an axis without xyz
])
def test_a_file_urdfdom_reads_otherwise_goes_to_pinocchio(tmp_path, change):
    old, new = change
    text = URDF.format(kind="continuous", limit="", mimic="", other="")
    assert old in text
    path = tmp_path / "r.urdf"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    assert direct_chain(path, None, None) is None


def test_utf16_and_a_detached_cycle_go_to_pinocchio_at_once(tmp_path):
    text = URDF.format(kind="continuous", limit="", mimic="", other="")
    path = tmp_path / "u16.urdf"
    path.write_text(text.replace("<robot", '<?xml version="1.0" encoding="utf-16"?>\n<robot', 1), encoding="utf-16")
    assert direct_chain(path, None, None) is None
    cycle = ('<link name="c1"/><link name="c2"/>'
             '<joint name="x1" type="fixed"><parent link="c1"/><child link="c2"/></joint>'
             '<joint name="x2" type="fixed"><parent link="c2"/><child link="c1"/></joint>')
    path = tmp_path / "cycle.urdf"
    path.write_text(URDF.format(kind="continuous", limit="", mimic="", other=cycle))
    assert direct_chain(path, None, None) is None


def test_a_root_given_without_a_tip_takes_pinocchios_tip(tmp_path):
    """Without a tip Pinocchio takes the deepest link of the whole tree; a root not above it is its error."""
    other = ('<link name="side"/><link name="deep"/>'
             '<joint name="s1" type="revolute"><parent link="base"/><child link="side"/>'
             '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
             '<joint name="s2" type="revolute"><parent link="side"/><child link="deep"/>'
             '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
             '<link name="deeper"/><joint name="s3" type="revolute"><parent link="deep"/><child link="deeper"/>'
             '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')
    path = tmp_path / "tree.urdf"
    path.write_text(URDF.format(kind="continuous", limit="", mimic="", other=other))
    assert direct_chain(path, None, None)[3] == "deeper"
    assert direct_chain(path, "a", None) is None                 # 'a' is not above 'deeper'
    with pytest.raises(ModelError, match="not an ancestor"):
        chains.load_urdf(path, "a", None)


def test_a_long_chain_is_read(tmp_path):
    """3000 joints in a line (the walks are linear: the first version's took minutes here)."""
    links = "".join(f'<link name="l{i}"/>' for i in range(3001))
    joints = "".join(f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
                     f'<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
                     for i in range(3000))
    path = tmp_path / "long.urdf"
    path.write_text(f'<robot name="long">{links}{joints}</robot>')
    joints_, _, _, tip = direct_chain(path, None, None)
    assert len(joints_) == 3000 and tip == "l3000"

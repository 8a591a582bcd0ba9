"""The direct URDF reader gives Pinocchio's chain on every URDF of example-robot-data it accepts,
and leaves to Pinocchio what it is not sure of."""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest

from calibrate.errors import ModelError
from calibrate.kinematics import chain as chains
from calibrate.kinematics.urdf_chain import direct_chain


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
                reference = chains._pinocchio_chain(path, None, tip, None)
            except ModelError:
                continue                      # Pinocchio's tree has no such chain (its message stays)
            _same(chains.load_urdf(path, None, tip), reference)
            compared += 1
    for name, (relative, root, tip) in chains.EXAMPLE_ROBOTS.items():
        assert direct_chain(folder / relative, root, tip) is not None, name
        _same(chains.load_urdf(folder / relative, root, tip), chains._pinocchio_chain(folder / relative, root, tip, None))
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

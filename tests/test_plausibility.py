"""The URDF plausibility check's reader: the standard library's, pinned to yourdfpy's.

The check (:func:`fttpnn_pin.model.plausibility.inspect_urdf`) reads URDFs with
``xml.etree.ElementTree`` so that loading an arm does not import yourdfpy (and trimesh,
scipy, networkx). These tests hold it to what yourdfpy, an independent reader, extracts: on
every URDF of example-robot-data, on the tests' own arms, and on damaged copies of the
paper's, both must read the same masses, inertias, axes and limits, or both refuse.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from fttpnn_pin import ModelError, paper_urdf
from fttpnn_pin.model.plausibility import (
    Inertial,
    JointBody,
    Limit,
    UrdfBody,
    inspect_urdf,
    read_urdf_body,
    read_urdf_body_yourdfpy,
)
from fttpnn_pin.model.urdf import parse_urdf, robot_data_dir

PAPER = paper_urdf().read_text()


def _same(a: UrdfBody | str, b: UrdfBody | str) -> bool:
    """Both refuse (each in its words), or both read the same numbers (NaN equal to NaN)."""
    if isinstance(a, str) or isinstance(b, str):
        return isinstance(a, str) and isinstance(b, str)
    return repr(a) == repr(b)  # repr: nan == nan, and every field compared


def test_both_readers_read_every_example_robot_data_urdf_alike(spatial_3r_urdf: Path) -> None:
    files = [paper_urdf(), spatial_3r_urdf, *sorted(robot_data_dir().rglob("*.urdf"))]
    assert len(files) > 60  # the installed example-robot-data, not an empty folder
    read = 0
    for path in files:
        ours, theirs = read_urdf_body(path), read_urdf_body_yourdfpy(path)
        assert _same(ours, theirs), f"{path}: {ours!r:.300} != {theirs!r:.300}"
        read += not isinstance(ours, str)
    assert read > 60  # they agree on bodies, not only on refusing


# (id, old text of the paper's URDF, new text): each one read by both readers
VARIANTS = [
    ("mass abc", 'mass value="2.6"', 'mass value="abc"'),
    ("mass 2.6abc", 'mass value="2.6"', 'mass value="2.6abc"'),
    ("mass with underscore", 'mass value="2.6"', 'mass value="2_6"'),
    ("mass in blanks", 'mass value="2.6"', 'mass value=" 2.6 "'),
    ("mass empty", 'mass value="2.6"', 'mass value=""'),
    ("mass nan", 'mass value="2.6"', 'mass value="nan"'),
    ("mass without value", '<mass value="2.6"/>', "<mass/>"),
    ("no mass", '<mass value="2.6"/>', ""),
    ("two masses", '<mass value="2.6"/>', '<mass value="2.6"/><mass value="-1"/>'),
    ("ixx abc", 'ixx="0.01"', 'ixx="abc"'),
    ("ixx missing", 'ixx="0.01"', ""),
    ("ixy missing", 'ixy="0"', ""),
    ("ixx empty", 'ixx="0.01"', 'ixx=""'),
    ("no inertia", '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.51" iyz="0" izz="0.51"/>', ""),
    (
        "no inertial",
        '<inertial>\n      <origin xyz="0.5 0 0" rpy="0 0 0"/>\n      <mass '
        'value="2.6"/>\n      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.51" iyz="0" izz="0.51"/>'
        "\n    </inertial>",
        "",
    ),
    ("axis abc", '<axis xyz="0 0 1"/>', '<axis xyz="0 0 a"/>'),
    ("axis of two", '<axis xyz="0 0 1"/>', '<axis xyz="0 1"/>'),
    ("axis empty", '<axis xyz="0 0 1"/>', '<axis xyz=""/>'),
    ("axis without xyz", '<axis xyz="0 0 1"/>', "<axis/>"),
    ("no axis", '<axis xyz="0 0 1"/>', ""),
    ("effort abc", 'effort="100000"', 'effort="abc"'),
    ("no effort", 'effort="100000"', ""),
    ("lower -inf", 'lower="-6.2832"', 'lower="-inf"'),
    ("no limit", '<limit lower="-6.2832" upper="6.2832" effort="100000" velocity="100"/>', ""),
    ("origin abc", '<origin xyz="0.5 0 0" rpy="0 0 0"/>', '<origin xyz="0.5 0 a" rpy="0 0 0"/>'),
    ("origin of two", '<origin xyz="0.5 0 0" rpy="0 0 0"/>', '<origin xyz="0.5 0"/>'),
    ("origin of one", '<origin xyz="0.5 0 0" rpy="0 0 0"/>', '<origin xyz="0.5"/>'),
    ("rpy of two", '<origin xyz="0.5 0 0" rpy="0 0 0"/>', '<origin rpy="0 0"/>'),
    ("box abc", 'size="0.25 0.25 0.04"', 'size="0.25 0.25 x"'),
    ("box with commas", 'size="0.25 0.25 0.04"', 'size="0.25,0.25,0.04"'),
    ("cylinder abc", 'radius="0.04"', 'radius="r"'),
    ("no geometry", '<geometry><box size="0.25 0.25 0.04"/></geometry>', ""),
    ("unknown shape", '<box size="0.25 0.25 0.04"/>', '<cone size="1"/>'),
    ("rgba abc", 'rgba="0.35 0.35 0.38 1"', 'rgba="0.35 0.35 0.38 x"'),
    ("link without name", '<link name="link1">', "<link>"),
    ("joint without name", '<joint name="joint1" type="revolute">', '<joint type="revolute">'),
    ("robot without name", '<robot name="planar_2r">', "<robot>"),
    ("joint without type", '<joint name="joint1" type="revolute">', '<joint name="joint1">'),
    ("joint without parent", '<parent link="base"/>', ""),
    ("mimic abc", '<axis xyz="0 0 1"/>', '<axis xyz="0 0 1"/><mimic joint="j" multiplier="x"/>'),
    ("dynamics abc", '<axis xyz="0 0 1"/>', '<axis xyz="0 0 1"/><dynamics damping="x"/>'),
    (
        "xacro namespace",
        '<robot name="planar_2r">',
        '<robot name="planar_2r" xmlns:xacro="http://ros.org/wiki/xacro">',
    ),
]


def test_both_readers_agree_on_damaged_copies(tmp_path: Path) -> None:
    refused = 0
    for name, old, new in VARIANTS:
        assert old in PAPER, name
        path = tmp_path / "variant.urdf"
        path.write_text(PAPER.replace(old, new, 1))
        ours, theirs = read_urdf_body(path), read_urdf_body_yourdfpy(path)
        assert _same(ours, theirs), f"{name}: {ours!r:.300} != {theirs!r:.300}"
        refused += isinstance(ours, str)
    assert 15 < refused < len(VARIANTS)  # both outcomes were tried


def _body(tmp_path: Path, old: str, new: str) -> UrdfBody:
    path = tmp_path / "arm.urdf"
    path.write_text(PAPER.replace(old, new, 1))
    body = read_urdf_body(path)
    assert isinstance(body, UrdfBody), body
    return body


def test_what_is_absent_reads_as_yourdfpy_reads_it(tmp_path: Path) -> None:
    link1 = _body(tmp_path, '<mass value="2.6"/>', "").links[1]
    assert link1.name == "link1" and link1.inertial is not None and link1.inertial.mass is None
    tensor = _body(tmp_path, 'ixx="0.01" ixy="0"', "").links[1].inertial
    assert tensor == Inertial(2.6, ((1.0, 0.0, 0.0), (0.0, 0.51, 0.0), (0.0, 0.0, 0.51)))
    joint1 = _body(tmp_path, '<axis xyz="0 0 1"/>', "").joints[0]
    assert joint1 == JointBody("joint1", "revolute", (1.0, 0.0, 0.0), joint1.limit)
    assert _body(tmp_path, '<axis xyz="0 0 1"/>', "<axis/>").joints[0].axis == (1.0, 0.0, 0.0)
    limit = _body(tmp_path, 'effort="100000" velocity="100"', "").joints[0].limit
    assert limit == Limit(effort=None, velocity=None, lower=-6.2832, upper=6.2832)
    assert math.isnan(_body(tmp_path, 'value="2.6"', 'value="nan"').links[1].inertial.mass)


def test_a_number_the_check_cannot_read_is_refused_in_one_line(tmp_path: Path) -> None:
    # urdfdom reads a box's size loosely: Pinocchio builds the arm, the check cannot read it
    path = tmp_path / "box.urdf"
    path.write_text(PAPER.replace('size="0.25 0.25 0.04"', 'size="0.25 0.25 x"', 1))
    with pytest.raises(ModelError) as caught:
        parse_urdf(path, with_visuals=False)
    assert str(caught.value) == (
        f"cannot check URDF {path}: link 'base': <box size=\"0.25 0.25 x\"> is not a number; "
        "fix the file"
    )


def test_a_file_that_is_not_well_formed_xml_goes_to_yourdfpy(tmp_path: Path) -> None:
    # an unescaped '&': expat refuses it, lxml (through yourdfpy) recovers it, as before
    path = tmp_path / "amp.urdf"
    path.write_text(PAPER.replace('<robot name="planar_2r">', '<robot name="planar&2r">', 1))
    with pytest.raises(ET.ParseError):
        read_urdf_body(path)
    assert not isinstance(read_urdf_body_yourdfpy(path), str)
    assert inspect_urdf(path) is None
    bad = tmp_path / "negative.urdf"
    bad.write_text(path.read_text().replace('mass value="2.6"', 'mass value="-1"', 1))
    with pytest.raises(ModelError, match=r"link 'link1' has mass -1\.0"):
        inspect_urdf(bad)

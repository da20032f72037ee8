"""Every plausibility check at its boundary (issue 22): the value just inside, exactly on and
just outside each bound of :mod:`fttpnn_pin.model.plausibility`, through its public checks
on a copy of the paper's URDF (link1, joint1) with one number changed.

The boundaries, as the module states them: a mass >= 0 (0 only without inertia); a
principal moment > TRIANGLE_TOL times the largest (a zero moment is refused); I1 + I2 >=
I3 (1 - TRIANGLE_TOL) (equality: a flat body, accepted); a non-zero finite axis; effort and
velocity limits >= 0; finite position limits with lower <= upper (equal: a joint that
cannot move, accepted); at most MAX_JOINTS joints and MAX_JOINTS + 1 links; a mass matrix
whose smallest eigenvalue is > 1e-12 max(1, the largest).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from fttpnn_pin import ModelError, paper_urdf
from fttpnn_pin.model.plausibility import (
    MAX_JOINTS,
    TRIANGLE_TOL,
    check_mass_matrix,
    check_urdf_size,
    inspect_urdf,
)

PAPER = paper_urdf().read_text()
INERTIA = '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.51" iyz="0" izz="0.51"/>'
MASS = '<mass value="2.6"/>'
LIMIT = '<limit lower="-6.2832" upper="6.2832" effort="100000" velocity="100"/>'
AXIS = '<axis xyz="0 0 1"/>'


def _inspect(tmp_path: Path, old: str, new: str) -> str | None:
    """inspect_urdf of the paper's URDF with the first ``old`` (link1's, joint1's) replaced:
    None when accepted, "refused: <message>" when refused."""
    assert old in PAPER
    path = tmp_path / "arm.urdf"
    path.write_text(PAPER.replace(old, new, 1))
    try:
        assert inspect_urdf(path) is None
    except ModelError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc)
        return f"refused: {exc}"
    return None


def _tensor(ixx: float, iyy: float, izz: float) -> str:
    return f'<inertia ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" izz="{izz!r}"/>'


# --- mass ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("mass", "inertia", "refused"),
    [
        ("1e-300", INERTIA, None),  # just inside: any positive mass
        ("0", '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>', None),  # a frame
        ("0", INERTIA, "inertia but mass 0"),  # on the bound, but with inertia
        ("-1e-300", INERTIA, "a mass must be a finite number >= 0"),  # just outside
        ("-1e-300", '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>', ">= 0"),
        ("inf", INERTIA, "a mass must be a finite number >= 0"),
        ("2.6", '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>', None),  # a point
        ("2.6", '<inertia ixx="1e-300" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>',
         "not positive definite"),  # the smallest non-zero tensor is no point mass
    ],
)  # fmt: skip
def test_the_mass_bound(tmp_path: Path, mass: str, inertia: str, refused: str | None) -> None:
    got = _inspect(tmp_path, MASS + "\n      " + INERTIA, f'<mass value="{mass}"/>{inertia}')
    assert got is None if refused is None else (got is not None and refused in got), got


# --- principal moments -----------------------------------------------------------------------


def _moments(ixx: float, iyy: float, izz: float) -> list[float]:
    return np.linalg.eigvalsh(np.diag([ixx, iyy, izz])).tolist()


def test_a_zero_principal_moment_is_refused(tmp_path: Path) -> None:
    assert "not positive definite" in str(_inspect(tmp_path, INERTIA, _tensor(0.0, 0.51, 0.51)))


def test_the_smallest_moment_at_the_tolerance(tmp_path: Path) -> None:
    """A moment > TRIANGLE_TOL x the largest passes; exactly that, or less, is refused."""
    on = TRIANGLE_TOL * 0.51
    assert _moments(on, 0.51, 0.51)[0] == on  # the check sees exactly the bound
    assert "not positive definite" in str(_inspect(tmp_path, INERTIA, _tensor(on, 0.51, 0.51)))
    inside = np.nextafter(on, 1.0)
    assert _inspect(tmp_path, INERTIA, _tensor(float(inside), 0.51, 0.51)) is None
    assert _inspect(tmp_path, INERTIA, _tensor(2 * on, 0.51, 0.51)) is None
    assert "not positive definite" in str(_inspect(tmp_path, INERTIA, _tensor(-1e-6, 0.51, 0.51)))


def test_the_triangle_inequality_at_equality_and_past_it(tmp_path: Path) -> None:
    """I1 + I2 = I3 is a flat body (a lamina): accepted; so is I3 up to (I1 + I2) / (1 -
    TRIANGLE_TOL), the rounding of a URDF's digits; beyond that, refused."""
    i1, i2 = 0.125, 0.25  # dyadic: I1 + I2 = 0.375 exactly
    assert _inspect(tmp_path, INERTIA, _tensor(i1, i2, i1 + i2)) is None
    # the largest I3 the tolerance lets through: I1 + I2 >= I3 (1 - TRIANGLE_TOL) exactly
    top = (i1 + i2) / (1 - TRIANGLE_TOL)
    while not i1 + i2 >= top * (1 - TRIANGLE_TOL):
        top = float(np.nextafter(top, 0.0))
    while i1 + i2 >= float(np.nextafter(top, 1.0)) * (1 - TRIANGLE_TOL):
        top = float(np.nextafter(top, 1.0))
    assert _moments(i1, i2, top) == [i1, i2, top]
    assert _inspect(tmp_path, INERTIA, _tensor(i1, i2, top)) is None  # on the bound
    beyond = float(np.nextafter(top, 1.0))
    assert "triangle inequality" in str(_inspect(tmp_path, INERTIA, _tensor(i1, i2, beyond)))
    assert "triangle inequality" in str(_inspect(tmp_path, INERTIA, _tensor(i1, i2, 0.376)))
    # every permutation: the check sorts the moments
    assert "triangle inequality" in str(_inspect(tmp_path, INERTIA, _tensor(0.376, i1, i2)))


# --- joints ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("axis", "refused"),
    [("0 0 1", False), ("0 0 1e-100", False), ("0 0 0", True), ("0 0 -0", True),
     ("0 nan 1", True), ("0 0 inf", True), ("0 1", True), ("0 0 1 0", True)],
)  # fmt: skip
def test_the_axis_bound(tmp_path: Path, axis: str, refused: bool) -> None:
    got = _inspect(tmp_path, AXIS, f'<axis xyz="{axis}"/>')
    assert (got is not None and "give a finite, non-zero axis" in got) if refused else got is None


def test_a_fixed_joints_axis_is_not_judged(tmp_path: Path) -> None:
    fixed = '<joint name="tip_joint" type="fixed">'
    assert _inspect(tmp_path, fixed, fixed + '<axis xyz="0 0 0"/>') is None


def _limit(**values: str) -> str:
    attrs = {"lower": "-6.2832", "upper": "6.2832", "effort": "100000", "velocity": "100"}
    attrs.update(values)
    return "<limit " + " ".join(f'{k}="{v}"' for k, v in attrs.items()) + "/>"


@pytest.mark.parametrize("name", ["effort", "velocity"])
@pytest.mark.parametrize(
    ("value", "refused"),
    [("1e-300", False), ("0", False), ("-0", False), ("-1e-300", True), ("inf", True),
     ("nan", True)],
)  # fmt: skip
def test_the_effort_and_velocity_bound(tmp_path: Path, name: str, value: str, refused: bool):
    got = _inspect(tmp_path, LIMIT, _limit(**{name: value}))
    want = f"{name} limit"
    assert (got is not None and want in got and ">= 0" in got) if refused else got is None


@pytest.mark.parametrize(
    ("lower", "upper", "refused"),
    [("0.5", "0.5", None),  # equal: a joint that cannot move, accepted
     ("0.4999999999999999", "0.5", None),  # just inside
     ("0.5000000000000001", "0.5", "above its upper limit"),  # just outside
     ("-inf", "1", "must be finite"), ("0", "inf", "must be finite"),
     ("nan", "1", "must be finite")],
)  # fmt: skip
def test_the_position_limits_bound(tmp_path: Path, lower: str, upper: str, refused) -> None:
    got = _inspect(tmp_path, LIMIT, _limit(lower=lower, upper=upper))
    assert got is None if refused is None else (got is not None and refused in got), got


# --- the file's size ---------------------------------------------------------------------------


def _chain(path: Path, joints: int, extra_links: int = 0) -> Path:
    """A serial chain of ``joints`` revolute joints (joints + 1 links, plus loose ones)."""
    link = ('<link name="l{i}"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" '
            'iyy="1" iyz="0" izz="1"/></inertial></link>')  # fmt: skip
    joint = ('<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{n}"/>'
             '<axis xyz="0 0 1"/></joint>')  # fmt: skip
    parts = [link.format(i=i) for i in range(joints + 1 + extra_links)]
    parts += [joint.format(i=i, n=i + 1) for i in range(joints)]
    path.write_text('<robot name="chain">' + "".join(parts) + "</robot>")
    return path


@pytest.mark.parametrize(
    ("joints", "extra", "refused"),
    [(MAX_JOINTS, 0, False),  # on the bound: MAX_JOINTS joints, MAX_JOINTS + 1 links
     (MAX_JOINTS + 1, 0, True),  # one joint (and link) more
     (MAX_JOINTS - 1, 1, False),  # MAX_JOINTS + 1 links, one of them loose
     (MAX_JOINTS, 1, True)],  # MAX_JOINTS + 2 links
)  # fmt: skip
def test_the_size_bound(tmp_path: Path, joints: int, extra: int, refused: bool) -> None:
    path = _chain(tmp_path / "chain.urdf", joints, extra)
    if refused:
        with pytest.raises(ModelError, match=f"at most {MAX_JOINTS} joints"):
            check_urdf_size(path)
    else:
        check_urdf_size(path)


# --- the mass matrix -------------------------------------------------------------------------


def _one_joint(izz: float) -> pin.Model:
    """One revolute joint about z carrying a body of moment izz about the axis (at it)."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j")
    model.appendBodyToJoint(j, pin.Inertia(1.0, np.zeros(3), np.diag([1.0, 1.0, izz])),
                            pin.SE3.Identity())  # fmt: skip
    return model


@pytest.mark.parametrize(
    ("izz", "refused"),
    [(2e-12, False), (float(np.nextafter(1e-12, 1.0)), False), (1e-12, True), (0.0, True)],
)
def test_the_mass_matrix_bound(izz: float, refused: bool) -> None:
    """M = izz for the one joint (< 1: the bound is 1e-12 absolute); exactly 1e-12 is
    singular by the check's definition, a hair above is not."""
    model = _one_joint(izz)
    assert pin.crba(model, model.createData(), np.zeros(1))[0, 0] == izz
    if refused:
        with pytest.raises(ModelError, match="mass matrix is singular"):
            check_mass_matrix(model, Path("one.urdf"))
    else:
        check_mass_matrix(model, Path("one.urdf"))

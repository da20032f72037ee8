"""P, l1, l2, g derived from a URDF, and what the analytic form cannot express."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fttpnn_pin import ModelError, load_arm
from fttpnn_pin.cli.validate import validate_arm
from fttpnn_pin.model.analytic import PAPER_PARAMS
from fttpnn_pin.model.params import analytic_form_gaps, derive_paper_params, planar_geometry

J1, J2, TIP = '<joint name="joint1"', '<joint name="joint2"', '<joint name="tip_joint"'
L1, L2 = '<link name="link1"', '<link name="link2"'
ORIGIN_J = '<origin xyz="1 0 0" rpy="0 0 0"/>'
ORIGIN_COM = '<origin xyz="0.5 0 0" rpy="0 0 0"/>'
PAPER_GRAVITY = (0.0, -9.8, 0.0)


def lumped(m1, lc1, i1, m2, lc2, i2, l1):
    """The paper's P from physical parameters (paper-notes.md)."""
    return (
        m1 * lc1**2 + i1 + m2 * l1**2,
        m2 * lc2**2 + i2,
        m2 * l1 * lc2,
        m1 * lc1 + m2 * l1,
        m2 * lc2,
    )


def assert_params(params, p, l1=1.0, l2=1.0, g=9.8):
    np.testing.assert_allclose(params.p, p, rtol=1e-12, atol=1e-15)
    assert params.l1 == pytest.approx(l1, rel=1e-12)
    assert params.l2 == pytest.approx(l2, rel=1e-12)
    assert params.g == pytest.approx(g, rel=1e-12)


def test_shipped_arm_gives_the_papers_params():
    arm = load_arm()
    derived = derive_paper_params(arm)
    assert_params(derived, PAPER_PARAMS.p)
    # what docs/model.md says: P comes back to 1e-15 relative (measured: 5.8e-16)
    np.testing.assert_allclose(derived.p, PAPER_PARAMS.p, rtol=1e-15, atol=0)
    assert analytic_form_gaps(arm) == []
    # the URDF comment's physical parameters reproduce P exactly
    np.testing.assert_allclose(lumped(2.6, 0.5, 0.51, 1.74, 0.5, 0.325, 1.0), PAPER_PARAMS.p)


def test_changed_mass(paper_variant):
    arm = load_arm(paper_variant((L2, '<mass value="1.74"/>', '<mass value="1.80"/>')), None,
                   PAPER_GRAVITY)  # fmt: skip
    assert_params(derive_paper_params(arm), lumped(2.6, 0.5, 0.51, 1.80, 0.5, 0.325, 1.0))
    assert analytic_form_gaps(arm) == []


def test_changed_lengths(paper_variant):
    path = paper_variant(
        (J2, ORIGIN_J, '<origin xyz="1.1 0 0" rpy="0 0 0"/>'),
        (TIP, ORIGIN_J, '<origin xyz="0.8 0 0" rpy="0 0 0"/>'),
    )
    arm = load_arm(path, None, PAPER_GRAVITY)
    expected = lumped(2.6, 0.5, 0.51, 1.74, 0.5, 0.325, 1.1)
    assert_params(derive_paper_params(arm), expected, l1=1.1, l2=0.8)
    assert analytic_form_gaps(arm) == []


def test_inertia_is_taken_about_the_joint_axis_whatever_the_inertial_frame(paper_variant):
    """Rotating link 1's inertial frame by 90 deg about x puts its iyy on the joint axis.

    ixx = 0.31 keeps the body physical (0.31 + 0.2 >= 0.51: the triangle inequality).
    """
    path = paper_variant(
        (L1, ORIGIN_COM, '<origin xyz="0.5 0 0" rpy="1.5707963267948966 0 0"/>'),
        (L1, 'ixx="0.01"', 'ixx="0.31"'),
        (L1, 'iyy="0.51" iyz="0" izz="0.51"', 'iyy="0.51" iyz="0" izz="0.2"'),
    )
    arm = load_arm(path, None, PAPER_GRAVITY)
    assert_params(derive_paper_params(arm), PAPER_PARAMS.p)


def test_gravity_along_the_axis_does_no_work():
    arm = load_arm(gravity=(0.0, -9.8, 3.0))
    assert derive_paper_params(arm).g == pytest.approx(9.8)
    assert analytic_form_gaps(arm) == []
    assert derive_paper_params(load_arm(gravity=(0.0, 0.0, -9.81))).g == 0.0


def test_arm_in_the_x_z_plane(paper_variant):
    """Joint axes along -y make x-z a right-handed (x1, x2) plane; gravity -z is -x2.

    ixx and izz differ from iyy here, so only the inertia about the joint axis gives P.
    """
    minus_y = '<axis xyz="0 -1 0"/>'
    path = paper_variant(
        (J1, '<axis xyz="0 0 1"/>', minus_y),
        (L1, 'ixx="0.01"', 'ixx="0.3"'),
        (L1, 'izz="0.51"', 'izz="0.3"'),
        (J2, '<axis xyz="0 0 1"/>', minus_y),
        (L2, 'ixx="0.01"', 'ixx="0.2"'),
        (L2, 'izz="0.325"', 'izz="0.2"'),
    )
    arm = load_arm(path)  # Pinocchio's default gravity (0, 0, -9.81)
    assert arm.rows == (0, 2)
    geometry = planar_geometry(arm)
    assert geometry.axis_sign == (1, 1)
    assert geometry.inertias == pytest.approx((0.51, 0.325))  # iyy, about the y axes
    assert_params(derive_paper_params(arm), PAPER_PARAMS.p, g=9.81)
    assert analytic_form_gaps(arm) == []
    assert validate_arm(arm, derive_paper_params(arm), samples=100).passed


GAP_CASES = {
    "damping": ((J2, '<axis xyz="0 0 1"/>', '<axis xyz="0 0 1"/><dynamics damping="0.2"/>'),),
    "friction": ((J1, '<axis xyz="0 0 1"/>', '<axis xyz="0 0 1"/><dynamics friction="0.1"/>'),),
    "off the line": ((L2, ORIGIN_COM, '<origin xyz="0.5 0.05 0" rpy="0 0 0"/>'),),
    "not at the origin": ((J1, '<origin xyz="0 0 0"', '<origin xyz="0.2 0.1 0"'),),
    "link 1 points": ((J1, 'rpy="0 0 0"', 'rpy="0 0 0.4"'),),
    "link 2 (joint 2 to tip)": ((J2, ORIGIN_J, '<origin xyz="1 0 0" rpy="0 0 -0.3"/>'),),
    "clockwise": ((J2, '<axis xyz="0 0 1"/>', '<axis xyz="0 0 -1"/>'),),
}


@pytest.mark.parametrize("case", sorted(GAP_CASES))
def test_gaps_are_reported(paper_variant, case):
    arm = load_arm(paper_variant(*GAP_CASES[case]), None, PAPER_GRAVITY)
    gaps = analytic_form_gaps(arm)
    assert len(gaps) >= 1
    assert any(case in gap for gap in gaps), gaps


@pytest.mark.parametrize("case", ["off the line", "link 2 (joint 2 to tip)", "clockwise"])
def test_geometric_gaps_are_real_mismatches(paper_variant, case):
    """Not false alarms: even with P derived from the URDF, the closed forms disagree."""
    arm = load_arm(paper_variant(*GAP_CASES[case]), None, PAPER_GRAVITY)
    report = validate_arm(arm, derive_paper_params(arm), samples=50, seed=1)
    assert not all(row.passed for row in report.rows)


def test_rotated_joint_frame_without_a_gap_is_exact(paper_variant):
    """Joint 2 rotated by 0.3 rad with link 2's geometry rotated back: same arm, no gap."""
    c, s = math.cos(0.3), math.sin(0.3)
    path = paper_variant(
        (J2, ORIGIN_J, '<origin xyz="1 0 0" rpy="0 0 0.3"/>'),
        (L2, ORIGIN_COM, f'<origin xyz="{0.5 * c} {-0.5 * s} 0" rpy="0 0 0"/>'),
        (TIP, ORIGIN_J, f'<origin xyz="{c} {-s} 0" rpy="0 0 0"/>'),
    )
    arm = load_arm(path, None, PAPER_GRAVITY)
    assert analytic_form_gaps(arm) == []
    assert_params(derive_paper_params(arm), PAPER_PARAMS.p)
    assert validate_arm(arm, derive_paper_params(arm), samples=50).passed


def test_gravity_along_x1_is_a_gap():
    gaps = analytic_form_gaps(load_arm(gravity=(-9.8, 0.0, 0.0)))
    assert any("along x1" in gap for gap in gaps)


def test_armature_is_a_gap():
    arm = load_arm()
    arm.model.armature[:] = [0.0, 0.05]
    assert any("armature" in gap for gap in analytic_form_gaps(arm))


def test_three_joints_are_rejected(spatial_3r_urdf):
    arm = load_arm(spatial_3r_urdf)
    for function in (derive_paper_params, analytic_form_gaps):
        with pytest.raises(ModelError, match="exactly two revolute joints"):
            function(arm)


def test_tip_frame_on_joint_2_is_rejected():
    with pytest.raises(ModelError, match="link lengths"):
        derive_paper_params(load_arm(tip_frame="link2"))
    # and a run refuses it before its first step: joint 2 cannot move a tip on its axis
    from fttpnn_pin.model import check_task_rank

    with pytest.raises(ModelError, match=r"has rank 1 < 2 .*another tip frame"):
        check_task_rank(load_arm(tip_frame="link2"))

"""The paper's parameters P, l1, l2, g read back from a loaded planar two-joint arm.

Everything is measured in the world at q = 0, in the arm's plane (the workspace rows
``arm.rows``, x1 = first row, x2 = second), so the URDF's choice of link frames does not
matter: l1 is the in-plane distance from joint 1 to joint 2, l2 from joint 2 to the tip,
lc_i the centre of mass's distance along the link, I_i the inertia about the centre of mass
about the joint axis. Then, as in the paper (docs/model.md):

    p1 = m1 |c1|^2 + I1 + m2 l1^2,  p2 = m2 |c2|^2 + I2,  p3 = m2 l1 lc2,
    p4 = m1 lc1 + m2 l1,  p5 = m2 lc2,  g = -(gravity . x2)

with |c_i| the full in-plane centre-of-mass distance, so p1 and p2 stay the true inertias
about the joints even when a centre of mass is off the link line (which
:func:`analytic_form_gaps` reports, because (54)-(56) then miss sin terms).

Gravity's component along the joint axes does no work on the joints, so it is no gap;
only an in-plane component along x1 is (eq. (56) has no term for it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import ModelError
from .analytic import PaperParams
from .arm import Arm

__all__ = ["PlanarGeometry", "analytic_form_gaps", "derive_paper_params", "planar_geometry"]

# Geometry and gravity below these are rounding, not design: URDF numbers have a few
# significant digits and Pinocchio composes placements in double precision.
_LENGTH_TOL = 1e-9  # [m]
_ANGLE_TOL = 1e-9  # [rad]
_GRAVITY_TOL = 1e-9  # [m/s^2]


@dataclass(frozen=True)
class PlanarGeometry:
    """The in-plane numbers of a planar two-joint arm at q = 0 (world frame).

    Attributes:
        base: joint 1's position in the plane [m].
        axis_sign: for each joint, +1 when its axis is +x1 x x2 (the paper's positive
            direction), -1 when opposite.
        l1: in-plane distance joint 1 to joint 2 [m].
        l2: in-plane distance joint 2 to the tip [m].
        link_angles: angle of link 1 from x1, and of link 2 from link 1 [rad].
        masses: m1, m2 [kg].
        com_along: lc1, lc2, centre of mass along each link from its joint [m].
        com_across: the centre of mass's offset across each link (left positive) [m].
        inertias: I1, I2 about each centre of mass, about the joint axis [kg m^2].
        gravity: world gravity in the plane, (along x1, along x2) [m/s^2].
    """

    base: tuple[float, float]
    axis_sign: tuple[int, int]
    l1: float
    l2: float
    link_angles: tuple[float, float]
    masses: tuple[float, float]
    com_along: tuple[float, float]
    com_across: tuple[float, float]
    inertias: tuple[float, float]
    gravity: tuple[float, float]


def planar_geometry(arm: Arm) -> PlanarGeometry:
    """Measure an arm's in-plane geometry and inertia (see :class:`PlanarGeometry`).

    Raises:
        ModelError: the arm does not have exactly two joints, or a link length is zero.
    """
    model = arm.model
    if model.nv != 2 or model.njoints != 3 or arm.m != 2:
        raise ModelError(
            f"{arm.urdf_path} has {model.nv} joints; the paper's model needs exactly two "
            "revolute joints moving in a plane"
        )
    data = model.createData()
    q0 = pin.neutral(model)
    pin.computeJointJacobians(model, data, q0)
    pin.framesForwardKinematics(model, data, q0)
    e1, e2 = np.eye(3)[arm.rows[0]], np.eye(3)[arm.rows[1]]
    normal = np.cross(e1, e2)

    def flat(point: np.ndarray) -> np.ndarray:
        return np.array([point @ e1, point @ e2])

    placements = [data.oMi[1], data.oMi[2]]
    points = [flat(placements[0].translation), flat(placements[1].translation)]
    points.append(flat(data.oMf[arm.tip_frame_id].translation))
    links = [points[1] - points[0], points[2] - points[1]]
    l1, l2 = (float(np.hypot(*v)) for v in links)
    if min(l1, l2) <= _LENGTH_TOL:
        raise ModelError(
            f"{arm.urdf_path}: tip frame '{arm.tip_frame}' gives link lengths {l1:.6g} m and "
            f"{l2:.6g} m; both must be positive (choose the frame at the end of link 2)"
        )
    units = [v / np.hypot(*v) for v in links]
    heading = [math.atan2(u[1], u[0]) for u in units]
    signs, masses, along, across, inertias = [], [], [], [], []
    for k, (placement, unit) in enumerate(zip(placements, units, strict=True)):
        jid = k + 1
        axis = pin.getJointJacobian(model, data, jid, pin.WORLD)[3:, model.joints[jid].idx_v]
        signs.append(1 if float(axis @ normal) > 0 else -1)
        inertia = model.inertias[jid]
        rel = flat(placement.act(inertia.lever)) - points[k]
        rot = placement.rotation
        masses.append(float(inertia.mass))
        along.append(float(rel @ unit))
        across.append(float(unit[0] * rel[1] - unit[1] * rel[0]))
        inertias.append(float(normal @ rot @ inertia.inertia @ rot.T @ normal))
    return PlanarGeometry(
        base=(float(points[0][0]), float(points[0][1])),
        axis_sign=(signs[0], signs[1]),
        l1=l1,
        l2=l2,
        link_angles=(heading[0], _wrap(heading[1] - heading[0])),
        masses=(masses[0], masses[1]),
        com_along=(along[0], along[1]),
        com_across=(across[0], across[1]),
        inertias=(inertias[0], inertias[1]),
        gravity=(float(arm.gravity @ e1), float(arm.gravity @ e2)),
    )


def derive_paper_params(arm: Arm) -> PaperParams:
    """P, l1, l2 and g of eqs. (54)-(58) for this arm.

    Exact when :func:`analytic_form_gaps` is empty; otherwise the closest the paper's
    form can get (true inertias about the joints, centres of mass projected on the links).

    Raises:
        ModelError: not a planar two-joint arm, or the tip frame gives a zero link length.
    """
    geo = planar_geometry(arm)
    m1, m2 = geo.masses
    lc1, lc2 = geo.com_along
    r1_sq = lc1**2 + geo.com_across[0] ** 2
    r2_sq = lc2**2 + geo.com_across[1] ** 2
    i1, i2 = geo.inertias
    p = (
        m1 * r1_sq + i1 + m2 * geo.l1**2,
        m2 * r2_sq + i2,
        m2 * geo.l1 * lc2,
        m1 * lc1 + m2 * geo.l1,
        m2 * lc2,
    )
    # 0.0 - x rather than -x: no "-0" in reports when gravity is normal to the plane
    return PaperParams(p=p, l1=geo.l1, l2=geo.l2, g=0.0 - geo.gravity[1])


def analytic_form_gaps(arm: Arm) -> list[str]:
    """What in this arm eqs. (1)-(5), (54)-(58) cannot express, one sentence each.

    Empty means the paper's closed forms with :func:`derive_paper_params` describe the
    arm exactly (up to rounding), with phi = Pinocchio's q.

    Raises:
        ModelError: not a planar two-joint arm.
    """
    geo = planar_geometry(arm)
    model = arm.model
    gaps: list[str] = []
    for k in range(2):
        name = model.names[k + 1]
        for attr, what in (("damping", "damping"), ("friction", "friction")):
            value = float(getattr(model, attr)[k])
            if value != 0.0:
                gaps.append(f"joint '{name}' has {what} {value:.6g}; (54)-(56) have none")
        if float(model.armature[k]) != 0.0:
            gaps.append(f"joint '{name}' has armature {float(model.armature[k]):.6g} kg m^2")
        if geo.axis_sign[k] < 0:
            gaps.append(f"joint '{name}' turns clockwise in the x1-x2 plane (axis along -normal)")
        if abs(geo.com_across[k]) > _LENGTH_TOL:
            gaps.append(
                f"link {k + 1}'s centre of mass is {geo.com_across[k]:.6g} m off the line "
                "from its joint to the next joint/tip; (54)-(56) assume it on that line"
            )
    if np.hypot(*geo.base) > _LENGTH_TOL:
        gaps.append(
            f"joint 1 is at {np.round(geo.base, 9).tolist()} m in the plane, not at the "
            "origin; (1)-(2) put the base at x = 0"
        )
    if abs(geo.link_angles[0]) > _ANGLE_TOL:
        gaps.append(
            f"at q = 0 link 1 points {math.degrees(geo.link_angles[0]):.6g} deg from x1; "
            "(1)-(2) measure phi1 from x1"
        )
    if abs(geo.link_angles[1]) > _ANGLE_TOL:
        gaps.append(
            f"at q = 0 link 2 (joint 2 to tip) is at {math.degrees(geo.link_angles[1]):.6g} "
            "deg from link 1 (joint 1 to joint 2); (1)-(2) need them aligned"
        )
    if abs(geo.gravity[0]) > _GRAVITY_TOL:
        gaps.append(
            f"gravity has {geo.gravity[0]:.6g} m/s^2 along x1 in the plane; (56) has "
            "gravity along -x2 only"
        )
    return gaps


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))

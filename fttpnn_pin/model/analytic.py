"""The paper's closed forms for its planar two-link arm: eqs. (1)-(5) and (54)-(58).

Conventions (docs/model.md): the workspace coordinates x1, x2 are world x, y; phi1 is the
angle of link 1 from x1, phi2 the angle of link 2 from link 1, both positive counter-
clockwise (about +x1 x x2); gravity g acts along -x2. For the shipped URDF, phi is
Pinocchio's q.

These are what a controller may know about the arm (its model), and the reference that
``fttpnn-pin validate`` compares with Pinocchio. They are written for one state at a time:
the simulator and the controllers call them every control period.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, UnreachableError

__all__ = [
    "PAPER_PARAMS",
    "PaperParams",
    "Vector",
    "coriolis_matrix",
    "forward_kinematics",
    "gravity_vector",
    "inverse_kinematics",
    "jacobian",
    "jacobian_dot",
    "mass_matrix",
    "reachable_annulus",
]

Vector = np.ndarray | Sequence[float]
"""A 1-D array or sequence of floats (joint angles, rates or a tip position)."""

# Points whose cos(phi2) from eq. (4) exceeds 1 by no more than this are taken as on the
# boundary of the annulus: FK at phi2 = 0 or pi rounds |cos phi2| to 1 +- a few ulp.
_REACH_SLACK = 1e-10


@dataclass(frozen=True)
class PaperParams:
    """The paper's lumped parameters of the planar two-link arm.

    Attributes:
        p: (p1, p2, p3, p4, p5) of eqs. (54)-(56): p1 = m1 lc1^2 + I1 + m2 l1^2 [kg m^2],
            p2 = m2 lc2^2 + I2 [kg m^2], p3 = m2 l1 lc2 [kg m^2], p4 = m1 lc1 + m2 l1 [kg m],
            p5 = m2 lc2 [kg m] (I about each link's centre of mass).
        l1: length of link 1, joint 1 to joint 2 [m].
        l2: length of link 2, joint 2 to the tip [m].
        g: gravitational acceleration along -x2 [m/s^2] (may be 0 or negative).

    Raises:
        ConfigError: a non-finite value, p not of length 5, or a non-positive length.
    """

    p: tuple[float, float, float, float, float]
    l1: float
    l2: float
    g: float

    def __post_init__(self) -> None:
        p = tuple(float(v) for v in self.p)
        if len(p) != 5 or not all(math.isfinite(v) for v in p):
            raise ConfigError(f"P must be 5 finite numbers, got {list(self.p)}", key="p")
        object.__setattr__(self, "p", p)
        for key in ("l1", "l2", "g"):
            value = float(getattr(self, key))
            if not math.isfinite(value):
                raise ConfigError(f"{key} must be finite, got {value}", key=key)
            if key != "g" and value <= 0.0:
                raise ConfigError(f"{key} must be a positive length [m], got {value}", key=key)
            object.__setattr__(self, key, value)


PAPER_PARAMS = PaperParams(p=(2.90, 0.76, 0.87, 3.04, 0.87), l1=1.0, l2=1.0, g=9.8)
"""The paper's values (Section 4): P = [2.90 0.76 0.87 3.04 0.87], l1 = l2 = 1 m, g = 9.8."""


def reachable_annulus(params: PaperParams) -> tuple[float, float]:
    """Inner and outer reachable radii [m]: |l1 - l2| and l1 + l2 (domain of eq. (4))."""
    return abs(params.l1 - params.l2), params.l1 + params.l2


def forward_kinematics(phi: Vector, params: PaperParams) -> np.ndarray:
    """Tip position, eqs. (1)-(2).

    Args:
        phi: joint angles (phi1, phi2) [rad].
        params: arm parameters (only l1, l2 are used).

    Returns:
        x = (x1, x2) [m].
    """
    a, b = float(phi[0]), float(phi[0]) + float(phi[1])
    return np.array(
        [
            params.l1 * math.cos(a) + params.l2 * math.cos(b),
            params.l1 * math.sin(a) + params.l2 * math.sin(b),
        ]
    )


def inverse_kinematics(x: Vector, params: PaperParams, elbow: int = 1) -> np.ndarray:
    """Joint angles reaching a tip position, eqs. (3)-(5) written with atan2.

    Eq. (4) gives phi2 = arccos(c) in [0, pi]; the other solution is -phi2. The two
    branches of (5) are the two signs:

    * ``elbow=+1``: phi2 = +arccos(c) >= 0 and phi1 = q1 - q2 (the first case of (5));
      with x2 up, the elbow is to the right of the base-tip line ("elbow down" for a
      tip in the first quadrant).
    * ``elbow=-1``: phi2 = -arccos(c) <= 0 and phi1 = q1 + q2 (the second case of (5)).

    Here q1 = atan2(x2, x1) (the paper's arctan(x2/x1), which is wrong outside the first
    and fourth quadrants) and q2 = atan2(l2 sin|phi2|, l1 + l2 cos phi2), the angle that
    (5)'s arccos expression defines, without dividing by |x| (so x = 0 works when
    l1 = l2). Results lie in (-pi, pi] for phi1 and [-pi, pi] for phi2.

    Args:
        x: tip position (x1, x2) [m].
        params: arm parameters (only l1, l2 are used).
        elbow: +1 or -1, the branch above.

    Returns:
        phi = (phi1, phi2) [rad] with forward_kinematics(phi) == x.

    Raises:
        UnreachableError: |x| is outside the annulus [|l1 - l2|, l1 + l2].
        ConfigError: elbow is not +1 or -1.
    """
    if elbow not in (1, -1):
        raise ConfigError(f"elbow must be +1 or -1, got {elbow!r}", key="elbow")
    x1, x2 = float(x[0]), float(x[1])
    l1, l2 = params.l1, params.l2
    r2 = x1 * x1 + x2 * x2
    cos2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)  # eq. (3) solved for cos(phi2)
    if not abs(cos2) <= 1.0 + _REACH_SLACK:  # also catches NaN
        raise UnreachableError((x1, x2), math.sqrt(r2), reachable_annulus(params))
    cos2 = min(1.0, max(-1.0, cos2))
    sin2 = math.sqrt(1.0 - cos2 * cos2)
    phi2 = elbow * math.atan2(sin2, cos2)  # eq. (4), both signs
    q1 = math.atan2(x2, x1)
    q2 = math.atan2(l2 * sin2, l1 + l2 * cos2)
    phi1 = q1 - elbow * q2  # eq. (5)
    phi1 = math.atan2(math.sin(phi1), math.cos(phi1))
    return np.array([phi1, phi2])


def mass_matrix(phi: Vector, params: PaperParams) -> np.ndarray:
    """Joint-space inertia H(phi), eq. (54) [kg m^2]."""
    p1, p2, p3, _, _ = params.p
    c2 = math.cos(float(phi[1]))
    off = p2 + p3 * c2
    return np.array([[p1 + p2 + 2.0 * p3 * c2, off], [off, p2]])


def coriolis_matrix(phi: Vector, dphi: Vector, params: PaperParams) -> np.ndarray:
    """Coriolis/centrifugal matrix C(phi, dphi), eq. (55) [kg m^2/s].

    It is the Christoffel-consistent factorisation (dH/dt = C + C^T), the one Pinocchio's
    computeCoriolisMatrix returns; Property 2 relies on that choice.
    """
    h = params.p[2] * math.sin(float(phi[1]))
    d1, d2 = float(dphi[0]), float(dphi[1])
    return np.array([[-h * d2, -h * (d1 + d2)], [h * d1, 0.0]])


def gravity_vector(phi: Vector, params: PaperParams) -> np.ndarray:
    """Gravity torques g(phi), eq. (56) [N m]."""
    _, _, _, p4, p5 = params.p
    c1 = math.cos(float(phi[0]))
    c12 = math.cos(float(phi[0]) + float(phi[1]))
    return np.array([p4 * params.g * c1 + p5 * params.g * c12, p5 * params.g * c12])


def jacobian(phi: Vector, params: PaperParams) -> np.ndarray:
    """Tip Jacobian J(phi) = dx/dphi, eq. (57) [m/rad]."""
    a, b = float(phi[0]), float(phi[0]) + float(phi[1])
    s1, c1, s12, c12 = math.sin(a), math.cos(a), math.sin(b), math.cos(b)
    l1, l2 = params.l1, params.l2
    return np.array(
        [
            [-l1 * s1 - l2 * s12, -l2 * s12],
            [l1 * c1 + l2 * c12, l2 * c12],
        ]
    )


def jacobian_dot(phi: Vector, dphi: Vector, params: PaperParams) -> np.ndarray:
    """Time derivative of J along the motion, eq. (58) [m/(rad s)].

    (58) is dJ/dphi1 * dphi1 + dJ/dphi2 * dphi2; collected here as
    -[[x1, l2 c12], [x2, l2 s12]] dphi1 - l2 [[c12, c12], [s12, s12]] dphi2.
    """
    a, b = float(phi[0]), float(phi[0]) + float(phi[1])
    s1, c1, s12, c12 = math.sin(a), math.cos(a), math.sin(b), math.cos(b)
    l1, l2 = params.l1, params.l2
    d1, d2 = float(dphi[0]), float(dphi[1])
    d12 = d1 + d2
    return np.array(
        [
            [-l1 * c1 * d1 - l2 * c12 * d12, -l2 * c12 * d12],
            [-l1 * s1 * d1 - l2 * s12 * d12, -l2 * s12 * d12],
        ]
    )

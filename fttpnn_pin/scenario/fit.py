"""A complete scenario for any arm: the paper's, fitted to its size (``fttpnn-pin scale``).

The gain-scaling rule of docs/your-arm.md (:func:`~fttpnn_pin.scenario.scaling.scale_scenario`)
needs a reference circle on the arm and two ratios: s, the circle's size against the paper's
0.5 m, and mu, the arm's workspace inertia at x(0) against the paper arm's
(:func:`~fttpnn_pin.scenario.scaling.workspace_inertia_scale`, measured on Pinocchio's model
of the URDF). :func:`fit_scenario` finds a circle the arm can follow away from singularities
when none is given, measures mu there, scales funnel and gains, and takes the torque limits
from the URDF's effort limits when it has them.

A whole arm (more joints than task coordinates, or a pose task: :func:`whole_arm`) gets its
start from a configuration well inside its joint limits (:func:`_choose_whole`), not from
the whole joint range a 2- or 3-joint slice is sampled in: the tip's chain is long enough
that most random configurations fold it through the floor or into a wrist singularity.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin

from ..control.nullspace import Nullspace
from ..errors import ConfigError
from ..model.arm import Arm, load_arm
from ..model.ik import solve_position
from .core import Scenario, paper_scenario
from .parts import ArmConfig, InitialState
from .path_check import check_path, joint_path
from .resolve import load_arm_config
from .scaling import scale_scenario, workspace_inertia_scale
from .trajectory import Circle

__all__ = ["Fit", "fit_scenario", "has_angle_limits", "whole_arm"]

PAPER_RADIUS = 0.5
"""The paper's circle [m]: the length scale of its gains."""

NULLSPACE_RATE = 2 * math.pi
"""omega_n [rad/s] of a redundant arm's posture term as :func:`fit_scenario` sets it (1 Hz,
below the task loop's): kp = omega_n^2 h, kd = 2 omega_n h with h the largest eigenvalue of
H(q(0)), critically damped on the heaviest joint motion. On the shipped Panda under FTTP-NN,
one 4 s lap: the defaults kp = 10 N m/rad, kd = 2 N m s/rad let the posture drift 1.85 rad,
this rule's kp = 72.2, kd = 23 kept it to 0.16 rad (docs/your-arm.md, "Whole arms")."""

INNER_SHARE = 0.2
"""A whole arm's start is drawn from each joint's range (clipped to one turn) less this share
at either end (the middle 60 %): well inside the limits, so the circle and the null-space
motion have room."""


@dataclass(frozen=True)
class Fit:
    """How a scenario was fitted to an arm.

    Attributes:
        scenario: the complete scenario.
        length: s, the circle's radius over the paper's 0.5 m [-].
        mass: mu, the workspace-inertia ratio at x(0) [-].
        effort: the URDF's effort limits [N m] (None where it gives none).
        chosen: whether the circle was chosen here (not given).
        on_path: whether the scenario starts on the circle (``initial.on_path``).
        arm: the arm as loaded (its task, tip frame, position rows, locked joints).
        orientation: a pose task's desired orientation, the tip's at the start, as a
            rotation vector [rad] (``trajectory.orientation_rpy`` is left empty: the run
            takes the same); empty for a position task.
    """

    scenario: Scenario
    length: float
    mass: float
    effort: tuple[float | None, ...]
    chosen: bool
    on_path: bool = False
    arm: Arm | None = None
    orientation: tuple[float, ...] = ()


def has_angle_limits(arm: Arm) -> bool:
    """Whether the URDF bounds any of the arm's joint angles (a finite lower < upper)."""
    lower, upper = np.array(arm.model.lowerPositionLimit), np.array(arm.model.upperPositionLimit)
    return bool(np.any((lower < upper) & np.isfinite(lower) & np.isfinite(upper)))


def whole_arm(arm: Arm) -> bool:
    """Whether ``arm`` is a whole arm to :func:`fit_scenario`: more joints than task
    coordinates (n > m, redundant: the ``[nullspace]`` term holds the rest), or a pose task."""
    return arm.pose or arm.n > arm.m


def _plane(m: int) -> tuple[tuple[float, ...] | None, tuple[float, ...] | None]:
    """The circle's in-plane directions: the workspace's own two axes, or x and y in 3-D."""
    return (None, None) if m == 2 else ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))


def _within_limits(arm: Arm, path: np.ndarray, speed: np.ndarray, margin: float = 0.2) -> bool:
    """Whether following the circle keeps every joint ``margin`` [rad] inside its URDF angle
    limits and under half its URDF speed limit (the start from the centre needs the rest)."""
    m = arm.model
    lower, upper = np.array(m.lowerPositionLimit), np.array(m.upperPositionLimit)
    bounded = (lower < upper) & np.isfinite(lower) & np.isfinite(upper)
    inside = (path >= lower + margin) & (path <= upper - margin)
    velocity = np.array(m.velocityLimit)
    capped = (velocity > 0) & (velocity < 1e300)
    slow = np.abs(speed) <= 0.5 * np.where(capped, velocity, np.inf)
    return bool(np.all(inside | ~bounded) and np.all(slow))


def _choose_circle(
    arm: Arm, radius: float | None, samples: int = 300, seed: int = 0
) -> tuple[np.ndarray, float, np.ndarray]:
    """A centre, a radius and the joint angles there: a circle the arm follows well (away
    from singularities, inside its URDF joint limits)."""
    rng = np.random.default_rng(seed)
    lower = np.clip(np.array(arm.model.lowerPositionLimit), -math.pi, math.pi)
    upper = np.clip(np.array(arm.model.upperPositionLimit), -math.pi, math.pi)
    unset = lower >= upper
    lower, upper = np.where(unset, -math.pi, lower), np.where(unset, math.pi, upper)
    data, zero = arm.new_data(), np.zeros(arm.n)
    found = []
    for _ in range(samples):
        q = rng.uniform(lower, upper)
        x, _dx, J, _Jd = arm.kinematics(data, q, zero)
        sv = np.linalg.svd(J, compute_uv=False)
        found.append((float(sv[-1] / sv[0]), x, q))
    span = float(np.ptp(np.array([x for _, x, _ in found]), axis=0).max())
    # a chosen radius shrinks until the circle fits the joints' angle and speed limits
    radii = [radius] if radius is not None else [round(0.12 * span / 2**k, 4) for k in range(4)]
    u, v = _plane(arm.m)
    best = sorted(found, key=lambda f: -f[0])[:60]

    def lap(circle: Circle, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return joint_path(arm, circle, q, 2 * math.pi / abs(circle.angular_rate))

    chosen = _first_circle(arm, best, radii, u, v, lap)
    if chosen is not None:
        return chosen
    raise ConfigError(
        f"no circle of radius {' or '.join(f'{r:g}' for r in radii)} m found that "
        f"{arm.urdf_path.name} follows away from singularities and inside its URDF joint "
        "limits; give --centre and --radius",
        key="trajectory",
    )


def _inner_box(arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    """Where a whole arm's start is drawn [rad]: each joint's URDF range, clipped to one turn
    [-pi, pi] (an unbounded joint gets all of it), less :data:`INNER_SHARE` at either end."""
    lower = np.clip(np.array(arm.model.lowerPositionLimit), -math.pi, math.pi)
    upper = np.clip(np.array(arm.model.upperPositionLimit), -math.pi, math.pi)
    unset = ~(lower < upper)
    lower, upper = np.where(unset, -math.pi, lower), np.where(unset, math.pi, upper)
    cut = INNER_SHARE * (upper - lower)
    return lower + cut, upper - cut


def _above_base(arm: Arm, data: pin.Data, q: np.ndarray) -> bool:
    """Whether every joint and the tip are at or above the base (the world origin) against
    gravity at q: an arm standing on a floor, not reaching through it."""
    g = arm.gravity
    if not np.any(g):
        return True
    up = -g / np.linalg.norm(g)
    pin.framesForwardKinematics(arm.model, data, q)
    heights = [data.oMi[j].translation @ up for j in range(1, arm.model.njoints)]
    return min([*heights, data.oMf[arm.tip_frame_id].translation @ up]) >= 0.0


def _condition(arm: Arm, data: pin.Data, q: np.ndarray) -> tuple[float, np.ndarray]:
    """sigma_min / sigma_max of the task Jacobian at q (what check_path bounds) and the tip's
    position coordinates there [m]."""
    x, _dx, J, _Jd = arm.kinematics(data, q, np.zeros(arm.n))
    sv = np.linalg.svd(J, compute_uv=False)
    return float(sv[-1] / sv[0]), x[: len(arm.rows)]


def _start_orientation(arm: Arm, circle: Circle, q: np.ndarray) -> np.ndarray | None:
    """A pose task's desired orientation when ``trajectory.orientation_rpy`` is empty: the
    tip's where inverse kinematics from q puts it on the circle's start (as the run takes it,
    ``fttpnn_pin.sim.setup.desired_orientation``), a rotation vector [rad]; None otherwise."""
    if not arm.pose:
        return None
    start = circle.evaluate(np.zeros(1))[0][0]
    q0 = solve_position(arm, start, q)
    return np.asarray(arm.tip_coordinates(arm.new_data(), q0)[3:], dtype=float)


def _whole_path(arm: Arm, circle: Circle, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A whole arm's joint angles [rad] and speeds [rad/s] along one lap from q, a pose task's
    orientation held at the start's (:func:`joint_path` leaves it free).

    Raises:
        ConfigError: the circle leaves the workspace or passes near a singularity.
    """
    lap = 2 * math.pi / abs(circle.angular_rate)
    samples = 400
    path: list[np.ndarray] = []
    orientation = _start_orientation(arm, circle, q)
    check_path(arm, circle, q, lap, samples, path=path, orientation=orientation)
    angles = np.array(path)
    return angles, np.gradient(angles, lap / (samples - 1), axis=0)


def _first_circle(
    arm: Arm,
    best: list[tuple[float, np.ndarray, np.ndarray]],
    radii: list[float],
    u: tuple[float, ...] | None,
    v: tuple[float, ...] | None,
    lap: Callable[[Circle, np.ndarray], tuple[np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, float, np.ndarray] | None:
    """The first (centre, radius, q) whose circle, followed for a lap by ``lap``, stays inside
    the URDF's joint limits: radii in order, the best-conditioned starts first; None if none."""
    for r in radii:
        for _, x, q in best:
            circle = Circle(centre=tuple(x.tolist()), radius=r, u=u, v=v)
            try:
                path, speed = lap(circle, q)
            except ConfigError:
                continue
            if _within_limits(arm, path, speed):
                return x, r, q
    return None


def _choose_whole(
    arm: Arm, radius: float | None, samples: int = 300, seed: int = 0
) -> tuple[np.ndarray, float, np.ndarray]:
    """A centre, a radius and the joint angles there for a whole arm: the start drawn inside
    the middle of every joint's range (:func:`_inner_box`), standing above its base, the
    task Jacobian best conditioned first; the circle, centred at the tip there, keeps inside
    the joint angle and speed limits (a pose task's orientation held)."""
    rng = np.random.default_rng(seed)
    lower, upper = _inner_box(arm)
    data = arm.new_data()
    found, standing = [], []
    for _ in range(samples):
        q = rng.uniform(lower, upper)
        ratio, x = _condition(arm, data, q)
        found.append((ratio, x, q))
        if _above_base(arm, data, q):
            standing.append((ratio, x, q))
    span = float(np.ptp(np.array([x for _, x, _ in found]), axis=0).max())
    radii = [radius] if radius is not None else [round(0.12 * span / 2**k, 4) for k in range(4)]
    u, v = _plane(len(arm.rows))
    best = sorted(standing or found, key=lambda f: -f[0])[:60]
    chosen = _first_circle(arm, best, radii, u, v, lambda c, q: _whole_path(arm, c, q))
    if chosen is not None:
        return chosen
    raise ConfigError(
        f"no circle of radius {' or '.join(f'{r:g}' for r in radii)} m found that "
        f"{arm.urdf_path.name} follows from the middle of its joint ranges, away from "
        f"singularities and inside its URDF joint limits ({arm.task} task); give --centre "
        "and --radius",
        key="trajectory",
    )


def _nullspace(arm: Arm, q: np.ndarray) -> Nullspace:
    """A redundant arm's ``[nullspace]``: the posture gains of :data:`NULLSPACE_RATE` on its
    joint inertia at q, 3 significant digits (the posture left empty: q(0))."""
    H, _C, _g = arm.joint_dynamics(arm.new_data(), q, np.zeros(arm.n))
    h = float(np.linalg.eigvalsh(0.5 * (H + H.T))[-1])
    w = NULLSPACE_RATE
    return Nullspace(kp=float(f"{w * w * h:.3g}"), kd=float(f"{2 * w * h:.3g}"))


def _reach(arm: Arm, x: np.ndarray, samples: int = 300, seed: int = 0) -> np.ndarray:
    """Joint angles placing the tip at ``x``: Newton from the sampled poses nearest to it,
    the best-conditioned solution first (a whole arm's poses from :func:`_inner_box`, those
    standing above the base first)."""
    rng = np.random.default_rng(seed)
    data, zero = arm.new_data(), np.zeros(arm.n)
    if whole_arm(arm):
        lower, upper = _inner_box(arm)
        drawn = rng.uniform(lower, upper, (samples, arm.n))
        poses = [q for q in drawn if _above_base(arm, data, q)] or list(drawn)
    else:
        poses = list(rng.uniform(-math.pi, math.pi, (samples, arm.n)))
    rows = len(arm.rows)

    def distance(q: np.ndarray) -> float:
        return float(np.linalg.norm(arm.kinematics(data, q, zero)[0][:rows] - x))

    near = sorted(poses, key=distance)
    solutions = []
    for q0 in near[:20]:
        try:
            q = solve_position(arm, x, q0)
        except ConfigError:
            continue
        solutions.append((_condition(arm, data, q)[0], q))
    if not solutions:
        nearest = distance(near[0])
        raise ConfigError(
            f"--centre {np.round(x, 6).tolist()} is not reachable by {arm.urdf_path.name} (the "
            f"nearest sampled tip position is {nearest:.3g} m away); move it into the workspace",
            key="centre",
        )
    return max(solutions, key=lambda found: found[0])[1]


def fit_scenario(
    config: ArmConfig,
    *,
    centre: Sequence[float] | None = None,
    radius: float | None = None,
    on_path: bool | None = None,
    torque_limit: str | float = "auto",
    name: str | None = None,
    actuator_preset: str | None = None,
) -> Fit:
    """The paper's scenario on the arm ``config`` names, with funnel and gains scaled to it.

    A whole arm (:func:`whole_arm`) starts from :func:`_choose_whole`'s configuration, gets
    ``arm.task`` written out, ``[nullspace]`` gains of :data:`NULLSPACE_RATE` when n > m, and
    for a pose task holds the start's orientation (``trajectory.orientation_rpy`` empty) and
    measures mu on the position rows.

    Args:
        config: the arm (URDF, tip frame, gravity, ...).
        centre: the reference circle's centre [m] in the position rows; None: chosen.
        radius: its radius [m]; None: chosen (12 % of the workspace's span, halved up to
            three times until the joints stay 0.2 rad inside their URDF angle limits and
            under half their URDF speed limits along it).
        on_path: start on the circle (no initial error) instead of at its centre (the
            paper's start); None: on the circle when the URDF bounds a joint angle (the
            centre start's transient drives a real arm past its limits: docs/your-arm.md).
        torque_limit: ``auto`` (the URDF's effort limits when it gives one for every joint),
            ``urdf``, ``none`` or a number [N m].
        name: the scenario's name (default: the URDF's file name).
        actuator_preset: ``actuator.preset`` (:data:`~fttpnn_pin.scenario.presets.PRESETS`):
            a real actuator's speed-torque envelope; None for none.

    Raises:
        ConfigError: a circle the arm cannot follow, limits the URDF does not give, or an
            unknown preset.
    """
    arm = load_arm_config(config)
    whole = whole_arm(arm)
    if on_path is None:
        on_path = has_angle_limits(arm)
    if centre is None:
        x, r, q_guess = (_choose_whole if whole else _choose_circle)(arm, radius)
        chosen = True
    else:
        if len(centre) != len(arm.rows):
            raise ConfigError(
                f"--centre has {len(centre)} numbers but the arm's {arm.task} task has "
                f"{len(arm.rows)} position coordinates (world axes {list(arm.rows)})",
                key="centre",
            )
        x = np.asarray(centre, dtype=float)
        r = radius if radius is not None else 0.1
        q_guess = _reach(arm, x)
        chosen = False
    u, v = _plane(len(arm.rows))
    circle = Circle(centre=tuple(round(float(c), 4) for c in x), radius=float(r), u=u, v=v)
    orientation = _start_orientation(arm, circle, q_guess)
    check_path(
        arm, circle, q_guess, 2 * math.pi / abs(circle.angular_rate), orientation=orientation
    )
    paper = paper_scenario()
    paper_arm = load_arm()
    q_paper = solve_position(
        paper_arm, np.asarray(paper.initial.x0), np.asarray(paper.initial.q_guess)
    )
    # mu compares inertias in kg: a pose task's is measured on its position rows (the
    # rotational rows' is in kg m^2, another unit; the scalar gains act on both)
    position = load_arm_config(dataclasses.replace(config, task="position")) if arm.pose else arm
    mu = workspace_inertia_scale(position, q_guess, paper_arm, q_paper)
    s = float(r) / PAPER_RADIUS
    effort = [float(e) if 0 < e < 1e300 else None for e in arm.model.effortLimit]
    limit: Literal["urdf"] | float | None
    if torque_limit == "auto":
        limit = "urdf" if all(e is not None for e in effort) else None
    elif torque_limit == "none":
        limit = None
    elif torque_limit == "urdf":
        limit = "urdf"
    elif isinstance(torque_limit, str):
        raise ConfigError(f"torque limit {torque_limit!r}: expected auto, urdf, none or a number")
    else:
        limit = float(torque_limit)
    if whole and not config.task:  # written out: a whole arm's task is a choice to see
        config = dataclasses.replace(config, task=arm.task)
    base = dataclasses.replace(
        paper,
        name=name or arm.urdf_path.stem,
        arm=config,
        trajectory=circle,
        initial=InitialState(
            x0=circle.centre,
            dx0=(0.0,) * len(arm.rows),
            q_guess=tuple(float(a) for a in np.round(q_guess, 6)),
            on_path=on_path,
        ),
        actuator=dataclasses.replace(paper.actuator, torque_limit=limit, preset=actuator_preset),
        nullspace=_nullspace(arm, q_guess) if arm.n > arm.m else paper.nullspace,
    )
    held = () if orientation is None else tuple(float(a) for a in orientation)
    return Fit(scale_scenario(base, s, mu), s, mu, tuple(effort), chosen, on_path, arm, held)

"""The scenario's real-arm models made concrete for one arm and one run (docs/robustness.md).

:func:`realise` turns ``[actuator]``, ``[sensor]``, ``[disturbance]`` and ``[plant]``
(:mod:`fttpnn_pin.scenario.faults`) into what both engines consume: per-joint limit vectors,
the plant's Pinocchio model, and the seeded noise and disturbance torques on the control grid
(generated here, once, from the scenario's ``seed``: both engines, and every worker of a
study, see the same numbers). The controllers keep the nominal arm.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pinocchio as pin

from ..errors import ConfigError
from ..model.arm import Arm
from ..scenario.core import Scenario
from ..scenario.faults import FRICTION_VELOCITY, Actuator, per_joint
from ..scenario.presets import PRESETS

__all__ = [
    "Friction",
    "JointInertias",
    "JointLimits",
    "RealArm",
    "joint_inertias",
    "joint_limits",
    "plant_model",
    "realise",
]

# Pinocchio's defaults where a URDF gives no limit (0 or numbers no arm reaches) mean "none".
_NO_LIMIT = 1e300

_KEPT_LIMITS = 8
"""Arms whose URDF limits a process keeps read (:func:`joint_limits`), as many as it keeps
loaded arms (:data:`fttpnn_pin.scenario.resolve.ARMS`)."""


@dataclasses.dataclass(frozen=True, eq=False)
class JointLimits:
    """The URDF's joint limits as Pinocchio read them (inf where the URDF gives none).

    Attributes:
        lower: lowest angle [rad], (n,).
        upper: highest angle [rad], (n,).
        velocity: largest |dq_i| [rad/s], (n,).
        effort: largest |tau_i| [N m], (n,).
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def joint_limits(arm: Arm) -> JointLimits:
    """The arm's URDF limits, per joint; a zero or absent limit is none (inf), and a
    continuous joint has no angle limit. The caller's own arrays: read once per arm object
    (:func:`_kept_limits`; 0.05 ms a study run), copied for each call."""
    kept = _kept_limits(arm)
    return JointLimits(kept.lower.copy(), kept.upper.copy(), kept.velocity.copy(),
                       kept.effort.copy())  # fmt: skip


@functools.lru_cache(maxsize=_KEPT_LIMITS)
def _kept_limits(arm: Arm) -> JointLimits:
    """:func:`_read_limits` once per arm object (an :class:`~fttpnn_pin.model.arm.Arm` is
    frozen and nothing changes its model in place: :mod:`fttpnn_pin.scenario.resolve`),
    read-only: only :func:`joint_limits`' copies leave this module."""
    limits = _read_limits(arm)
    for values in (limits.lower, limits.upper, limits.velocity, limits.effort):
        values.setflags(write=False)
    return limits


def _read_limits(arm: Arm) -> JointLimits:
    """The arm's URDF limits read from its Pinocchio model (:func:`joint_limits`)."""
    m = arm.model

    def clean(values: np.ndarray, absent: float) -> np.ndarray:
        v = np.array(values, dtype=float)
        return np.where((v == 0) | ~np.isfinite(v) | (np.abs(v) > _NO_LIMIT), absent, v)

    lower, upper = arm.angle_limits()  # per joint: a continuous joint has none (inf)
    unset = (lower == 0) & (upper == 0)  # a revolute joint with no <limit> angles
    lower = np.where(unset | ~np.isfinite(lower), -np.inf, lower)
    upper = np.where(unset | ~np.isfinite(upper), np.inf, upper)
    return JointLimits(lower, upper, clean(m.velocityLimit, np.inf), clean(m.effortLimit, np.inf))


def plant_model(arm: Arm, scenario: Scenario) -> pin.Model:
    """The true plant: the arm's model with ``[plant]``'s mass scale and centre-of-mass shifts,
    and the actuator's armature as its ``model.armature``.

    Each joint's body (the links it carries, lumped by Pinocchio) has its mass and rotational
    inertia multiplied by ``mass_scale`` and its centre of mass moved by ``com_shift`` in the
    joint's frame. The armature [kg m^2] — ``actuator.armature``, or the reflected rotor
    inertia N^2 J_rotor of ``actuator.gear_ratio`` and ``actuator.rotor_inertia``
    (:meth:`~fttpnn_pin.scenario.faults.Actuator.armature_per_joint`) — replaces the model's
    (a URDF has none); Pinocchio's ABA and CRBA add it to the joint-space inertia's diagonal.
    Both engines read it from this model (:func:`fttpnn_pin.sim.engine.native_arm`).
    """
    error = scenario.plant
    model = pin.Model(arm.model)
    armature = scenario.actuator.armature_per_joint(arm.n)
    if armature is not None:
        values = np.array(model.armature, dtype=float)
        for j in range(1, model.njoints):
            values[model.joints[j].idx_v] = armature[j - 1]
        model.armature = values
    if not error.active:
        return model
    scale = per_joint(error.mass_scale, arm.n, "plant.mass_scale", 1.0)
    shifts = np.array(error.com_shift, dtype=float).reshape(-1, 3) if error.com_shift else None
    if shifts is not None and shifts.shape[0] != arm.n:
        raise ConfigError(
            f"plant.com_shift has {shifts.shape[0]} shifts of 3 numbers but the arm has "
            f"{arm.n} joints; give [dx, dy, dz] for each",
            key="plant.com_shift",
        )
    for j in range(1, model.njoints):
        body = model.inertias[j]
        lever = np.array(body.lever) + (shifts[j - 1] if shifts is not None else 0.0)
        model.inertias[j] = pin.Inertia(
            scale[j - 1] * body.mass, lever, scale[j - 1] * np.array(body.inertia)
        )
    return model


@dataclasses.dataclass(frozen=True, eq=False)
class JointInertias:
    """What each joint's motion weighs at one configuration: the links' share and the
    armature's (``validate`` and ``scale`` print it, :func:`joint_inertias`).

    Attributes:
        names: the joints, in the model's order.
        q: the configuration they are taken at (Pinocchio's, nq numbers).
        at: what ``q`` is, in words (``"the neutral configuration"``, ``"the start q(0)"``).
        links: H_ii of the arm's links alone [kg m^2], (n,): the diagonal of Pinocchio's
            ``crba`` joint-space inertia H(q) with the armature taken out.
        armature: each joint's armature [kg m^2], (n,), zeros for none.
        source: where the armature comes from (``"actuator.armature"``, ``"gear_ratio^2
            rotor_inertia"``, ``"the URDF's"``, ``"none"``).
    """

    names: tuple[str, ...]
    q: np.ndarray
    at: str
    links: np.ndarray
    armature: np.ndarray
    source: str

    @property
    def total(self) -> np.ndarray:
        """H_ii with the armature [kg m^2], (n,): what the plant's ABA accelerates."""
        return self.links + self.armature

    def to_dict(self) -> dict[str, object]:
        """JSON-friendly form (``validate --json``)."""
        return {
            "at": self.at,
            "q": self.q.tolist(),
            "joints": list(self.names),
            "links": self.links.tolist(),
            "armature": self.armature.tolist(),
            "total": self.total.tolist(),
            "armature_source": self.source,
        }


def joint_inertias(
    arm: Arm,
    armature: tuple[float, ...] | None = None,
    q: np.ndarray | None = None,
    *,
    source: str | None = None,
    at: str | None = None,
) -> JointInertias:
    """Each joint's H_ii at ``q`` without and with the armature.

    Args:
        arm: the arm (its URDF's model, joints locked as loaded).
        armature: each joint's armature [kg m^2] (e.g.
            :meth:`~fttpnn_pin.scenario.faults.Actuator.armature_per_joint`); None: the
            model's own ``model.armature`` (a URDF has none: zeros).
        q: the configuration (nq numbers); None: Pinocchio's neutral one.
        source: what ``armature`` is, in words (default: said from ``armature``).
        at: what ``q`` is, in words (default: said from ``q``).

    Raises:
        ConfigError: an armature whose length is not the arm's joints.
    """
    model = pin.Model(arm.model)
    idx = [model.joints[j].idx_v for j in range(1, model.njoints)]
    own = np.array([model.armature[i] for i in idx], dtype=float)
    if armature is None:
        values, said = own, "the URDF's" if np.any(own) else "none"
    else:
        if len(armature) != arm.n:
            raise ConfigError(
                f"an armature of {len(armature)} numbers for an arm of {arm.n} joints",
                key="actuator.armature",
            )
        values, said = np.array(armature, dtype=float), "actuator"
    config = pin.neutral(model) if q is None else np.asarray(q, dtype=float)
    model.armature = np.zeros(model.nv)  # the links alone; the armature is added back below
    H = pin.crba(model, model.createData(), config)
    links = np.array([H[i, i] for i in idx], dtype=float)
    return JointInertias(
        names=tuple(model.names[1:]),
        q=np.array(config, dtype=float),
        at=at or ("the neutral configuration" if q is None else "the given q"),
        links=links,
        armature=values,
        source=source or said,
    )


@dataclasses.dataclass(frozen=True, eq=False)
class Friction:
    """The joints' friction on the plant beyond the URDF's damping, per joint.

    The torque on the plant at joint velocity dq [rad/s], at every integrator stage:
    -coulomb * tanh(dq / velocity) - viscous * dq [N m].

    Attributes:
        coulomb: F_c [N m], (n,), or None for none.
        velocity: v_s [rad/s] of the tanh.
        viscous: b [N m s/rad], (n,), or None for none.
    """

    coulomb: np.ndarray | None
    velocity: float
    viscous: np.ndarray | None


@dataclasses.dataclass(frozen=True, eq=False)
class RealArm:
    """What one run's plant and measurements are.

    Attributes:
        plant: the true plant's model (before any payload lands).
        torque_limit: |tau_i| limit [N m], (n,), inf for none.
        rate_limit: |dtau_i/dt| limit [N m/s], (n,), inf for none.
        stall_torque: the envelope's stall torque [N m], (n,), inf for none.
        no_load_speed: the envelope's no-load speed [rad/s], (n,), inf for none.
        bandwidth: the torque lag's bandwidth [Hz], or None.
        lag: the lag's a = 1 - exp(-2 pi bandwidth Ts) [-], 0 for none.
        friction: Coulomb and extra viscous friction on the plant, or None for none.
        armature: the plant's armature [kg m^2], (n,), or None when the scenario sets none.
        q_noise: noise added to the measured q [rad], (N, n), or None.
        dq_noise: noise added to the measured dq [rad/s], (N, n), or None.
        delay: measurement delay [control periods].
        q_quantum: encoder step [rad] (0: none).
        disturbance: external joint torque held over each period [N m], (N, n), or None.
        limits: the URDF's joint limits (monitored).
    """

    plant: pin.Model
    torque_limit: np.ndarray
    rate_limit: np.ndarray
    stall_torque: np.ndarray
    no_load_speed: np.ndarray
    bandwidth: float | None
    lag: float
    friction: Friction | None
    armature: np.ndarray | None
    q_noise: np.ndarray | None
    dq_noise: np.ndarray | None
    delay: int
    q_quantum: float
    disturbance: np.ndarray | None
    limits: JointLimits

    @property
    def sensed(self) -> bool:
        """Whether the controller measures something other than the true state."""
        return (
            self.q_noise is not None
            or self.dq_noise is not None
            or self.delay > 0
            or self.q_quantum > 0
        )


def _torque_limit(arm: Arm, scenario: Scenario, limits: JointLimits) -> np.ndarray:
    value = scenario.actuator.torque_limit
    if value == "urdf":
        if not np.all(np.isfinite(limits.effort)):
            missing = [
                arm.model.names[1 + int(i)] for i in np.flatnonzero(~np.isfinite(limits.effort))
            ]
            raise ConfigError(
                f"actuator.torque_limit = 'urdf' but {arm.urdf_path} gives no effort limit for "
                f"joint(s) {', '.join(missing)}; give the limits as numbers [N m]",
                key="actuator.torque_limit",
            )
        return limits.effort.copy()
    if isinstance(value, str):  # only "urdf" passes the section's own check
        raise ConfigError(f"actuator.torque_limit = {value!r}", key="actuator.torque_limit")
    return np.array(per_joint(value, arm.n, "actuator.torque_limit", math.inf))


def _friction(arm: Arm, scenario: Scenario) -> Friction | None:
    actuator, n = scenario.actuator, arm.n
    coulomb: np.ndarray | None = None
    if actuator.friction == "urdf":
        coulomb = np.array(arm.model.friction, dtype=float)
        if not np.any(coulomb):
            raise ConfigError(
                f"actuator.friction = 'urdf' but {arm.urdf_path} gives no <dynamics friction> "
                "for any joint; give the friction as numbers [N m]",
                key="actuator.friction",
            )
    elif isinstance(actuator.friction, str):  # only "urdf" passes the section's own check
        raise ConfigError(f"actuator.friction = {actuator.friction!r}", key="actuator.friction")
    elif actuator.friction is not None:
        coulomb = np.array(per_joint(actuator.friction, n, "actuator.friction", 0.0))
    viscous = (
        None
        if actuator.viscous is None
        else np.array(per_joint(actuator.viscous, n, "actuator.viscous", 0.0))
    )
    if coulomb is None and viscous is None:
        return None
    velocity = actuator.friction_velocity
    return Friction(coulomb, FRICTION_VELOCITY if velocity is None else float(velocity), viscous)


def _disturbance(scenario: Scenario, n: int, rng: np.random.Generator) -> np.ndarray | None:
    d = scenario.disturbance
    if not d.active:
        return None
    timing = scenario.timing
    t = np.arange(timing.steps + 1) * timing.control_period
    amplitude = np.array(per_joint(d.amplitude, n, "disturbance.amplitude", 0.0))
    on = (t >= d.time)[:, None]
    if d.kind in ("constant", "step"):
        shape = np.ones((t.size, 1))
    elif d.kind == "sinusoid":
        shape = np.sin(2 * np.pi * d.frequency * t)[:, None]
    else:  # noise: white Gaussian through a first-order low-pass at the bandwidth
        alpha = 1.0 - math.exp(-2 * math.pi * d.bandwidth * timing.control_period)
        white = rng.standard_normal((t.size, n))
        shape = np.empty_like(white)
        acc = np.zeros(n)
        for k in range(t.size):
            acc += alpha * (white[k] - acc)
            shape[k] = acc
        # the filtered noise has variance alpha / (2 - alpha): rescale it to unit variance
        shape /= math.sqrt(alpha / (2.0 - alpha))
    return np.ascontiguousarray(np.where(on, amplitude * shape, 0.0))


def _check_preset(arm: Arm, actuator: Actuator) -> None:
    """A preset of one arm's joints (``franka_panda``) on an arm with another number of
    joints: refused, naming the keys still the preset's, before they meet ``per_joint``."""
    if actuator.preset is None:
        return
    preset = PRESETS[actuator.preset]
    if preset.joints is None or preset.joints == arm.n:
        return
    kept = [
        key
        for key, value in preset.values.items()
        if isinstance(value, tuple) and getattr(actuator, key) == value
    ]
    if kept:
        raise ConfigError(
            f"actuator.preset = {preset.name!r} gives {', '.join(kept)} for the "
            f"{preset.joints} joints of its arm but {arm.urdf_path} has {arm.n}; set "
            f"{' and '.join(f'actuator.{k}' for k in kept)} beside it (one number, or {arm.n}) "
            "or choose a drive's preset (docs/robustness.md, Actuator presets)",
            key="actuator.preset",
        )


def realise(scenario: Scenario, arm: Arm) -> RealArm:
    """The run's plant model, limit vectors and seeded noises (see the module docstring).

    Raises:
        ConfigError: a limit or list that does not fit the arm (a per-joint preset of an arm
            with another number of joints among them), an effort limit asked of a
            URDF that has none (effort, friction), or a sampled-only model in continuous
            mode (sensors, rate limit, envelope, lag, disturbance).
    """
    n, timing = arm.n, scenario.timing
    _check_preset(arm, scenario.actuator)
    limits = joint_limits(arm)
    sensor = scenario.sensor
    rows = timing.steps + 1
    q_sd = np.array(per_joint(sensor.q_noise, n, "sensor.q_noise", 0.0))
    dq_sd = np.array(per_joint(sensor.dq_noise, n, "sensor.dq_noise", 0.0))
    q_stream, dq_stream, d_stream = np.random.SeedSequence(scenario.seed).spawn(3)
    q_noise = (
        np.ascontiguousarray(np.random.default_rng(q_stream).standard_normal((rows, n)) * q_sd)
        if np.any(q_sd > 0)
        else None
    )
    dq_noise = (
        np.ascontiguousarray(np.random.default_rng(dq_stream).standard_normal((rows, n)) * dq_sd)
        if np.any(dq_sd > 0)
        else None
    )
    actuator = scenario.actuator
    plant = plant_model(arm, scenario)
    bandwidth = actuator.bandwidth
    real = RealArm(
        plant=plant,
        torque_limit=_torque_limit(arm, scenario, limits),
        rate_limit=np.array(per_joint(actuator.rate_limit, n, "actuator.rate_limit", math.inf)),
        stall_torque=np.array(
            per_joint(actuator.stall_torque, n, "actuator.stall_torque", math.inf)
        ),
        no_load_speed=np.array(
            per_joint(actuator.no_load_speed, n, "actuator.no_load_speed", math.inf)
        ),
        bandwidth=bandwidth,
        lag=0.0
        if bandwidth is None
        else -math.expm1(-2.0 * math.pi * bandwidth * timing.control_period),
        friction=_friction(arm, scenario),
        armature=None
        if actuator.armature_per_joint(n) is None
        else np.array([plant.armature[plant.joints[j].idx_v] for j in range(1, plant.njoints)]),
        q_noise=q_noise,
        dq_noise=dq_noise,
        delay=sensor.delay,
        q_quantum=sensor.q_quantum,
        disturbance=_disturbance(scenario, n, np.random.default_rng(d_stream)),
        limits=limits,
    )
    if timing.mode == "continuous":
        sampled_only = []
        if real.sensed:
            sampled_only.append("[sensor] noise, quantisation or delay")
        if np.any(np.isfinite(real.rate_limit)):
            sampled_only.append("actuator.rate_limit")
        if np.any(np.isfinite(real.stall_torque)):
            sampled_only.append("actuator.stall_torque (the envelope needs dq at the sample)")
        if real.bandwidth is not None:
            sampled_only.append("actuator.bandwidth (a lag of the sampled torque)")
        if real.disturbance is not None:
            sampled_only.append("a [disturbance]")
        if sampled_only:
            raise ConfigError(
                f"timing.mode = 'continuous' cannot model {', '.join(sampled_only)} (they are "
                "sampled-data models); use timing.mode = 'sampled'",
                key="timing.mode",
            )
    return real

"""The bridge to the compiled module (:mod:`fttpnn_pin.sim.native`, built from src/native):
which engine is asked for (:func:`select`), and the module's view of a run — the arms rebuilt
from the loaded ``pin.Model`` (:func:`native_arm`), the controller's parameters
(:func:`control_spec`), the loop's settings, the log's arrays — for both compiled engines.

Why a module of its own, not part of :mod:`~fttpnn_pin.sim.engine.compiled`: the compiled
sampled engine and the compiled continuous one (:mod:`~fttpnn_pin.sim.engine.continuous`)
both speak to the module with these same pieces, and no engine module imports another
(tests/test_architecture.py); this is not an engine (it steps nothing), it is what the two
share, as :mod:`~fttpnn_pin.sim.engine.base` is what all three share. Not ``native.py``: that
is the compiled module's own name one package up.

The compiled engine runs the whole step loop in C++ — kinematics, the control law, the
actuator, ZOH + RK4 on Pinocchio's ABA, recording — with no Python in between: it is
Pinocchio's own ABA (its headers, compiled into the module) on a model rebuilt joint by joint
from the loaded ``pin.Model`` (:func:`native_arm`). The Python loop of
:mod:`fttpnn_pin.sim.engine.python` is the reference it is tested against
(tests/test_native.py: every law and every Pinocchio call on random states, and whole runs).

If the module cannot be imported (the package was installed where it could not be built, or
``FTTPNN_PIN_ENGINE=python`` asks for the reference), runs use the Python loop and
:func:`select` says so once per process on stderr.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import sys
from types import ModuleType
from typing import Any

import numpy as np
import pinocchio as pin

from ...control.base import Reference
from ...control.nullspace import NullSpaceTerm
from ...control.registry import controller_info
from ...errors import ConfigError, SimulationDiverged
from ...model.arm import Arm
from ...model.configuration import is_continuous
from ...scenario.core import Scenario
from ...scenario.parts import Guard
from ..plant import with_tip_mass
from ..recorder import Recorder
from ..setup import Prepared

__all__ = [
    "ENGINES",
    "arm_refusal",
    "control_spec",
    "engine_divergence",
    "engine_fits",
    "native_arm",
    "native_arms",
    "native_buffers",
    "native_module",
    "native_settings",
    "select",
]

ENGINES = ("auto", "compiled", "python")
"""``auto``: the compiled engine when it is installed, else the Python loop (said once)."""

_JOINT_TYPES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2,
                "JointModelRUBX": 4, "JointModelRUBY": 5, "JointModelRUBZ": 6}  # fmt: skip
"""The engine's joint types (src/native/arm.hpp); 3 and 7 are revolute and continuous about
an axis (JointModelRevoluteUnaligned, JointModelRevoluteUnboundedUnaligned)."""
_said: set[str] = set()

_NOMINAL_SPECS = 8
"""Arms whose own model's engine description a process keeps (:func:`_own_spec`), as many
as it keeps loaded arms (:data:`fttpnn_pin.scenario.resolve.ARMS`)."""


def native_module() -> tuple[ModuleType | None, str]:
    """The compiled module, or None and why it is not there."""
    if os.environ.get("FTTPNN_PIN_ENGINE", "").lower() == "python":
        return None, "FTTPNN_PIN_ENGINE=python asks for the Python reference loop"
    try:
        from .. import native  # type: ignore[attr-defined]
    except ImportError as exc:
        return None, f"the compiled engine is not installed ({exc})"
    return native, ""


def select(engine: str = "auto") -> ModuleType | None:
    """The compiled module to run with, or None for the Python reference loop.

    Args:
        engine: ``auto`` (the compiled engine if installed), ``compiled`` (required),
            ``python`` (the reference loop).

    Raises:
        ConfigError: an unknown engine, or ``compiled`` when it is not installed.
    """
    if engine not in ENGINES:
        raise ConfigError(
            f"engine = {engine!r}: expected one of {', '.join(ENGINES)}", key="engine"
        )
    if engine == "python":
        return None
    module, why = native_module()
    if module is None:
        if engine == "compiled":
            raise ConfigError(f"engine 'compiled' is not available: {why}", key="engine")
        if why not in _said:
            _said.add(why)
            print(
                f"fttpnn-pin: {why}; running the Python reference loop (10-50x slower)",
                file=sys.stderr,
            )
    return module


def native_arm(module: ModuleType, arm: Arm, model: pin.Model | None = None) -> Any:
    """The engine's copy of ``model`` (default: the arm's own), with the arm's tip, rows and
    task (a pose: x = [p; log3(R)], all six Jacobian rows, the log3 task error).

    Every joint's placement and the body it carries (mass, centre of mass, rotational
    inertia, armature) are read from the Pinocchio model, so the engine's ABA is Pinocchio's
    on the same numbers. A new engine arm each call (it holds the Pinocchio ``Data`` its run
    writes as it steps); the description of the arm's own model is read once per arm object
    (:func:`_own_spec`).
    """
    spec = _own_spec(module, arm) if model is None else _arm_spec(module, arm, model)
    return module.Arm(spec)


@functools.lru_cache(maxsize=_NOMINAL_SPECS)
def _own_spec(module: ModuleType, arm: Arm) -> Any:
    """:func:`_arm_spec` of the arm's own model, once per arm object (and module): an
    :class:`~fttpnn_pin.model.arm.Arm` is frozen and nothing changes its model in place
    (:mod:`fttpnn_pin.scenario.resolve`), and ``module.Arm`` copies the spec it is given, so
    every run's nominal engine arm is built from the same numbers as a fresh read (0.1 ms a
    study run). Kept only here: nothing else holds or changes it."""
    return _arm_spec(module, arm, arm.model)


def _arm_spec(module: ModuleType, arm: Arm, model: pin.Model) -> Any:
    """The engine's ``ArmSpec`` of ``model`` with ``arm``'s tip, rows and task."""
    spec = module.ArmSpec()
    joints = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        js = module.JointSpec()
        js.parent = int(model.parents[j])
        short = joint.shortname()
        if short in _JOINT_TYPES:
            js.type = _JOINT_TYPES[short]
        elif is_continuous(joint):  # JointModelRevoluteUnboundedUnaligned
            js.type = 7
            js.axis = _joint_axis(joint)
        else:  # JointModelRevoluteUnaligned (check_joints admits nothing else)
            js.type = 3
            js.axis = np.asarray(joint.extract().axis, dtype=float)
        placement = model.jointPlacements[j]
        js.rotation = np.array(placement.rotation)
        js.translation = np.array(placement.translation)
        inertia = model.inertias[j]
        js.mass = float(inertia.mass)
        js.lever = np.array(inertia.lever)
        js.inertia = np.array(inertia.inertia)
        js.armature = float(model.armature[joint.idx_v])
        joints.append(js)
    spec.joints = joints
    frame = model.frames[arm.tip_frame_id]
    spec.tip_parent = int(frame.parentJoint)
    spec.tip_rotation = np.array(frame.placement.rotation)
    spec.tip_translation = np.array(frame.placement.translation)
    spec.gravity = np.array(model.gravity.linear)
    spec.rows = list(arm.rows)
    spec.pose = arm.pose
    return spec


def _joint_axis(joint: pin.JointModel) -> np.ndarray:
    """A continuous joint's axis in its own frame: the angular part of its motion subspace
    (Pinocchio's Python binding of JointModelRevoluteUnboundedUnaligned has no ``axis``)."""
    data = joint.createData()
    joint.calc(data, np.array([1.0, 0.0]), np.ones(1))  # at angle 0, unit speed
    return np.array(np.asarray(data.S).reshape(6, -1)[3:, 0], dtype=float)


def control_spec(
    module: ModuleType,
    name: str,
    scenario: Scenario,
    arm: Arm,
    torque_limit: np.ndarray | None = None,
    nullspace: NullSpaceTerm | None = None,
) -> Any:
    """The engine's parameters of controller ``name``, from the scenario's sections (and, for
    the saturation-aware ``fttpnn_aw``, the actuator's torque limits [N m]; for a redundant
    arm, the null-space term the loop adds to every law's torque)."""
    info = controller_info(name)
    spec = module.ControlSpec()
    # a plugin's torque comes from its Python law (compiled._python_law): the engine adds
    # the rest
    section = "external" if info.plugin is not None else info.section
    spec.kind = getattr(module.Kind, section)
    if info.name == "fttpnn_aw" and torque_limit is not None and np.any(np.isfinite(torque_limit)):
        spec.freeze_limit = np.asarray(torque_limit, dtype=float).tolist()
    if info.section == "fttpnn":
        from ...control.fttpnn import EPS_LIMIT
        from ...control.funnel import Funnel
        from ...control.rbf import node_centres

        g = scenario.fttpnn
        funnel = Funnel(scenario.funnel)
        spec.K, spec.Es, spec.Lambda = g.K, g.Es, g.Lambda
        spec.A, spec.B, spec.C = g.A, g.B, g.C
        spec.width, spec.leakage = g.width, g.leakage
        spec.centres = node_centres(g.nodes, g.centre_min, g.centre_max).tolist()
        spec.transform = g.transform
        spec.eps_limit = EPS_LIMIT
        spec.funnel_a, spec.funnel_c = funnel.a, funnel.c
        if g.implicit or g.command_filter_hz is not None or g.boundary_layer is not None:
            if not hasattr(spec, "implicit"):
                raise ConfigError(
                    "the installed compiled engine predates fttpnn's variants "
                    "(discretization, command_filter_hz, boundary_layer): rebuild it "
                    "(pip install -e .) or use --engine python",
                    key="engine",
                )
            spec.implicit = g.implicit
            spec.inertia_floor, spec.filter_inertia = g.floor, g.compensator_inertia
            spec.filter_gain = g.filter_gain(scenario.timing.control_period)
            spec.boundary_layer = 0.0 if g.boundary_layer is None else g.boundary_layer
    elif info.section == "pid":
        spec.kp, spec.ki, spec.kd = scenario.pid.kp, scenario.pid.ki, scenario.pid.kd
    elif info.section == "robust":
        spec.K, spec.Lambda, spec.Es = scenario.robust.K, scenario.robust.Lambda, scenario.robust.Es
    elif info.section == "ctc":
        spec.kp, spec.kd = scenario.ctc.kp, scenario.ctc.kd
        spec.damping = np.array(arm.model.damping, dtype=float).tolist()
    if nullspace is not None:
        p = nullspace.params
        spec.nullspace_kp, spec.nullspace_kd, spec.nullspace_damping = p.kp, p.kd, p.damping
        spec.posture = np.asarray(nullspace.posture, dtype=float).tolist()
    return spec


def engine_fits(module: ModuleType, arm: Arm) -> bool:
    """Whether the compiled engine holds this arm: its joints within ``MAX_DOF``, and a pose
    or redundant task only on an engine built for whole arms."""
    whole = arm.pose or arm.n != arm.m
    if whole and not hasattr(module.ArmSpec(), "pose"):
        return False
    return arm.n <= int(getattr(module, "MAX_DOF", 6))


def arm_refusal(module: ModuleType, arm: Arm) -> str | None:
    """Why the compiled engine ``module`` cannot run ``arm`` (None: it can, :func:`engine_fits`):
    the one line of the ConfigError when the compiled engine was asked for by name."""
    if engine_fits(module, arm):
        return None
    # an engine built before whole arms (n = m position tasks only), or a longer arm than its
    # fixed-size matrices hold
    return (
        f"the installed compiled engine cannot run this arm ({arm.n} joints, a "
        f"{arm.task} task; it holds up to {getattr(module, 'MAX_DOF', 6)} joints"
        + ("" if hasattr(module.ArmSpec(), "pose") else " and n = m position tasks")
        + "): rebuild it (pip install -e .) or use --engine python"
    )


def engine_divergence(
    code: int,
    step: int,
    value: float,
    ref: Reference,
    guard: Guard,
    time_at: float | None = None,
) -> SimulationDiverged:
    """The divergence a compiled run reported (status codes of engine.hpp: 2 the torque
    guard, 3 the speed guard, 4 a singular Jacobian, 5 the integrator's step underflowed)
    at instant ``step`` (``time_at`` [s]: the continuous mode's own time)."""
    t = float(ref.t[min(step, ref.t.size - 1)]) if time_at is None else time_at
    if code == 2:
        reason = guard.torque_reason(value)
    elif code == 3:
        reason = guard.speed_reason(value)
    elif code == 4:
        reason = "the Jacobian is singular"
    else:
        reason = f"the integrator's step fell to {value:.3g} s"
    return SimulationDiverged(t, step, reason)


def native_settings(module: ModuleType, run: Prepared, log: Recorder) -> Any:
    """The compiled loop's settings both of its modes share."""
    timing, guard, arm = run.scenario.timing, run.scenario.guard, run.arm
    loop = module.Loop()
    loop.steps, loop.dt = timing.steps, timing.control_period
    loop.model_every = log.model_every
    loop.max_torque, loop.max_speed = guard.max_torque, guard.max_joint_speed
    loop.damping = np.array(arm.model.damping, dtype=float)
    loop.torque_limit = run.real.torque_limit
    friction = run.real.friction
    if friction is not None:  # the plant's friction, at every integrator stage
        loop.friction_velocity = friction.velocity
        if friction.viscous is not None:
            loop.viscous = friction.viscous
        if friction.coulomb is not None:
            loop.coulomb = friction.coulomb
    return loop


def native_arms(module: ModuleType, run: Prepared) -> dict[str, Any]:
    """The compiled arms (the plant, its payload-carrying twin, the controller's nominal
    model) and the controller, as keyword arguments of both compiled modes."""
    scenario, arm, real = run.scenario, run.arm, run.real
    mass = scenario.payload.mass
    plant_arm = dataclasses.replace(arm, model=real.plant)
    heavier = native_arm(module, arm, with_tip_mass(plant_arm, mass).model) if mass > 0 else None
    return {
        "plant": native_arm(module, arm, real.plant),
        "nominal": native_arm(module, arm),
        "payload": heavier,
        "control": control_spec(
            module, run.controller_name, scenario, arm, real.torque_limit, run.nullspace
        ),
    }


def native_buffers(log: Recorder) -> dict[str, np.ndarray | None]:
    """The log's arrays the compiled loop writes into, as keyword arguments."""
    model, state = log.model, log.state
    return {
        "q": state["q"],
        "dq": state["dq"],
        "tau": state["tau"],
        "x": state["x"],
        "dx": state["dx"],
        "hx_true": model.get("Hx_true"),
        "cx_true": model.get("Cx_true"),
        "gx_true": model.get("gx_true"),
        "tau_cmd": state["tau_cmd"],
        "eps": log.eps,
        "hx_hat": model.get("Hx_hat"),
        "cx_hat": model.get("Cx_hat"),
        "gx_hat": model.get("gx_hat"),
    }

"""A run's result: the :class:`~fttpnn_pin.sim.results.Run` of a finished loop and its meta.

The third of a run's three steps — prepare (:func:`~fttpnn_pin.sim.setup.prepare`), run (an
engine of :mod:`fttpnn_pin.sim.engine`), result (:func:`finish`) — and the same for every
engine: what an engine leaves (its :class:`~fttpnn_pin.sim.engine.LoopResult`: the logs, the
plant's damping, when the payload landed, the wall time, the engine's own meta) becomes the
run's arrays, its meta (everything that reproduces it: the scenario, the arm, the actuator's
resolved values, the version) and the task arrays a saved run leaves out to be rebuilt.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

import numpy as np

from .._version import __version__
from ..control.registry import controller_info
from ..model.arm import Arm
from ..model.configuration import continuous_joints
from ..scenario.core import scenario_to_dict
from .derive import DeferredArrays, same_bits
from .engine import LoopResult
from .real_arm import RealArm
from .results import Run
from .setup import Prepared

__all__ = ["finish", "nullspace_drift"]


def finish(run: Prepared, looped: LoopResult, saved: bool = True) -> Run:
    """The :class:`Run` of a finished loop: its arrays and the meta that reproduces it.

    Args:
        saved: the run may be saved. False: its ``derived`` keeps a controller's own eps
            without comparing it with the funnel's transform (:func:`_derived`), a cost only
            a file's size repays, and a controller without its own eps gets none (the
            funnel's transform of its e, which a file leaves out and no summary reads).
    """
    scenario, arm, ref = run.scenario, run.arm, run.reference
    timing, payload, payload_step = scenario.timing, scenario.payload, looped.payload_step
    meta: dict[str, Any] = {
        "controller": run.controller_name,
        "control_period": ref.control_period,
        "plant_substeps": timing.plant_substeps,
        "plant_integrator": "rk4",
        "plant_joint_damping": [] if looped.damping is None else looped.damping.tolist(),
        "plant_payload": {"mass": payload.mass, "time": float(ref.t[payload_step])}
        if 0 <= payload_step <= timing.steps
        else None,
        "model_log_period": looped.log.model_every * ref.control_period,
        "urdf": str(arm.urdf_path),
        "tip_frame": arm.tip_frame,
        "gravity": arm.gravity.tolist(),
        "workspace_rows": list(arm.rows),
        "task": arm.task,
        "locked_joints": list(arm.locked_joints),
        "n": arm.n,
        **_configuration_meta(arm),
        "m": arm.m,
        "duration": float(ref.t[-1]),
        "scenario": scenario_to_dict(scenario),
        "version": __version__,
        "actuator": _actuator_meta(run.real, scenario.actuator.chain),
        "joint_limits": {
            name: _finite_or_none(getattr(run.real.limits, name))
            for name in ("lower", "upper", "velocity", "effort")
        },
        "plant_model_error": scenario.plant.active,
        **looped.engine,
    }
    beta, _rate = ref.axes()  # once: the recorder's bounds and eps, and _derived
    arrays = dict(looped.log.arrays(ref, run.funnel, arm.task_error, beta, transformed=saved))
    if run.nullspace is not None:
        arrays["nullspace_drift"] = nullspace_drift(arm, arrays["q"][looped.log.k_model],
                                                    run.nullspace.posture)  # fmt: skip
        meta["nullspace_posture"] = run.nullspace.posture.tolist()
    if run.real.disturbance is not None:
        arrays["tau_ext"] = run.real.disturbance  # on the plant with tau, held the same way
    info = controller_info(run.controller_name)
    if info.plugin is not None:  # where it came from (run ids take the same), its own signals
        meta["plugin"] = info.plugin.meta(info.label)
        logged = getattr(run.controller, "logged", None)
        if logged is not None:
            arrays.update(logged())
    derived = _derived(run, arrays, beta, own_eps=looped.log.eps is not None, saved=saved)
    made: Mapping[str, np.ndarray] = arrays
    if "eps" not in arrays:  # unsaved, no eps of its own: the funnel's transform, if read
        transform = functools.partial(run.funnel.transform, arrays["e"], beta)
        made = DeferredArrays(arrays, {"eps": (arrays["e"].shape, transform)})
    return Run(arrays=made, meta=meta, wall_time=looped.wall_time, derived=derived,
               own_meta=True)  # fmt: skip


def _derived(
    run: Prepared,
    arrays: dict[str, np.ndarray],
    beta: np.ndarray,
    own_eps: bool,
    saved: bool = True,
) -> tuple[str, ...]:
    """The task arrays a saved run leaves out, as :mod:`~fttpnn_pin.sim.derive` rebuilds
    them: all but a controller's own eps (``own_eps``) where it is not the funnel's
    transformation of the true e (FTTP-NN's comes from the measured state: noise, delay,
    quantisation). Another controller's eps is that transformation already (the recorder's)."""
    names: tuple[str, ...] = ("x", "dx", "xd", "dxd", "e", "bound_lo", "bound_hi")
    if not own_eps:
        return (*names, "eps")
    if saved and same_bits(arrays["eps"], run.funnel.transform(arrays["e"], beta)):
        names += ("eps",)
    return names


def nullspace_drift(arm: Arm, q: np.ndarray, posture: np.ndarray) -> np.ndarray:
    """|(I - J^+ J)(q_k - q_p)| [rad] at each row of ``q`` (K, nq): the posture error along
    the joint directions the task leaves free (J^+ the exact pseudo-inverse at q_k), the
    self-motion a kinematic null-space term lets drift (docs/your-arm.md); q_k - q_p is
    ``pin.difference`` on an arm with continuous joints."""
    data, zero = arm.new_data(), np.zeros(arm.n)
    J = np.array([arm.kinematics(data, qk, zero)[2] for qk in q])
    free = np.eye(arm.n) - np.linalg.pinv(J) @ J  # stacked: one call for the whole run
    away = arm.difference(posture, q)  # q - posture on a revolute arm
    return np.linalg.norm(np.einsum("kij,kj->ki", free, away), axis=1)


def _configuration_meta(arm: Arm) -> dict[str, Any]:
    """``meta["nq"]``, q's width, and ``meta["continuous_joints"]``, the joints whose q is
    (cos, sin): written only for an arm with continuous joints (an arm without them has
    q n wide, and its run keeps its bytes)."""
    if not arm.continuous:
        return {}
    turning = np.flatnonzero(continuous_joints(arm.model)).tolist()
    return {"nq": arm.nq, "continuous_joints": turning}


def _actuator_meta(real: RealArm, chain: bool) -> dict[str, Any]:
    """``meta["actuator"]``: every resolved value of the actuator chain and the joints'
    friction and armature, enough to re-integrate the run with Pinocchio alone (per-joint
    lists, None where a joint has no limit; None for a model that is off). The keys beyond
    the two limits are written only when one of their models is on (``chain``), so a run
    without them keeps its bytes; a reader takes an absent key as None."""
    meta: dict[str, Any] = {
        "torque_limit": _finite_or_none(real.torque_limit),
        "rate_limit": _finite_or_none(real.rate_limit),
    }
    if not chain:
        return meta
    friction = real.friction

    def listed(values: np.ndarray | None) -> list[float] | None:
        return None if values is None else [float(v) for v in values]

    enveloped = bool(np.any(np.isfinite(real.stall_torque)))
    meta.update(
        stall_torque=_finite_or_none(real.stall_torque) if enveloped else None,
        no_load_speed=_finite_or_none(real.no_load_speed) if enveloped else None,
        bandwidth=real.bandwidth,
        armature=listed(real.armature),
        friction=None if friction is None else listed(friction.coulomb),
        friction_velocity=None
        if friction is None or friction.coulomb is None
        else friction.velocity,
        viscous=None if friction is None else listed(friction.viscous),
    )
    return meta


def _finite_or_none(values: np.ndarray) -> list[float | None]:
    """A limit vector for JSON: None where there is no limit (inf)."""
    return [float(v) if np.isfinite(v) else None for v in values]

"""Simulation: the plant (``pinocchio.aba`` + RK4 under held torque), the sampled-data loop,
what a run records, the :class:`Run` it returns, and its metrics."""

from __future__ import annotations

from .batch import batchable, simulate_batch
from .derive import DeferredArrays, RunArrays
from .diagnosis import PAPER_CIRCLE_RADIUS, PAPER_PERIOD, divergence_hint
from .engine import (
    ENGINES,
    METHOD,
    Engine,
    LoopResult,
    control_spec,
    engine_for,
    native_arm,
    native_module,
    python_continuous,
    reference_point,
    run_loop,
    select,
)
from .export import ARRAY_UNITS, EXPORT_FORMATS, array_units, export_name, export_run
from .finish import finish
from .metrics import (
    BAND,
    Divergence,
    EstimateErrors,
    RunSummary,
    limit_metrics,
    scenario_divergence,
    settling_time,
    summarize,
)
from .outcome import WILSON_Z, funnel_held, row_status, wilson_interval
from .plant import Plant, joint_damping, rk4_step, with_tip_mass
from .real_arm import (
    JointInertias,
    JointLimits,
    RealArm,
    joint_inertias,
    joint_limits,
    plant_model,
    realise,
)
from .recorder import Recorder
from .results import REQUIRED_ARRAYS, Run, check_layout, load_run
from .run import run_prepared, simulate
from .setup import (
    Prepared,
    available_memory,
    check_memory,
    initial_state,
    make_reference,
    memory_needed,
    one_lap,
    prepare,
)

__all__ = [
    "ARRAY_UNITS",
    "BAND",
    "ENGINES",
    "EXPORT_FORMATS",
    "METHOD",
    "PAPER_CIRCLE_RADIUS",
    "PAPER_PERIOD",
    "REQUIRED_ARRAYS",
    "WILSON_Z",
    "DeferredArrays",
    "Divergence",
    "Engine",
    "EstimateErrors",
    "JointInertias",
    "JointLimits",
    "LoopResult",
    "Plant",
    "Prepared",
    "RealArm",
    "Recorder",
    "Run",
    "RunArrays",
    "RunSummary",
    "array_units",
    "available_memory",
    "batchable",
    "check_layout",
    "check_memory",
    "control_spec",
    "divergence_hint",
    "engine_for",
    "export_name",
    "export_run",
    "finish",
    "funnel_held",
    "initial_state",
    "joint_damping",
    "joint_inertias",
    "joint_limits",
    "limit_metrics",
    "load_run",
    "make_reference",
    "memory_needed",
    "native_arm",
    "native_module",
    "one_lap",
    "plant_model",
    "prepare",
    "python_continuous",
    "realise",
    "reference_point",
    "rk4_step",
    "row_status",
    "run_loop",
    "run_prepared",
    "scenario_divergence",
    "select",
    "settling_time",
    "simulate",
    "simulate_batch",
    "summarize",
    "wilson_interval",
    "with_tip_mass",
]

"""Simulation: the plant (``pinocchio.aba`` + RK4 under held torque), the sampled-data loop,
what a run records, the :class:`Run` it returns, and its metrics."""

from __future__ import annotations

from .continuous import METHOD, check_continuous, python_continuous, reference_point
from .diagnosis import PAPER_CIRCLE_RADIUS, PAPER_PERIOD, divergence_hint
from .engine import ENGINES, control_spec, native_arm, native_module, select
from .loop import LoopResult, finish, run_loop, run_prepared, simulate
from .metrics import (
    BAND,
    Divergence,
    EstimateErrors,
    RunSummary,
    scenario_divergence,
    settling_time,
    summarize,
)
from .path_check import MIN_CONDITION, check_path
from .plant import Plant, rk4_step, with_tip_mass
from .recorder import Recorder
from .results import REQUIRED_ARRAYS, Run, check_layout, load_run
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
    "BAND",
    "ENGINES",
    "METHOD",
    "MIN_CONDITION",
    "PAPER_CIRCLE_RADIUS",
    "PAPER_PERIOD",
    "REQUIRED_ARRAYS",
    "Divergence",
    "EstimateErrors",
    "LoopResult",
    "Plant",
    "Prepared",
    "Recorder",
    "Run",
    "RunSummary",
    "available_memory",
    "check_continuous",
    "check_layout",
    "check_memory",
    "check_path",
    "control_spec",
    "divergence_hint",
    "finish",
    "initial_state",
    "load_run",
    "make_reference",
    "memory_needed",
    "native_arm",
    "native_module",
    "one_lap",
    "prepare",
    "python_continuous",
    "reference_point",
    "rk4_step",
    "run_loop",
    "run_prepared",
    "scenario_divergence",
    "select",
    "settling_time",
    "simulate",
    "summarize",
    "with_tip_mass",
]

"""Simulation: the plant (``pinocchio.aba`` + RK4 under held torque), the sampled-data loop,
what a run records, the :class:`Run` it returns, and its metrics."""

from __future__ import annotations

from .loop import Prepared, finish, make_reference, prepare, run_loop, simulate
from .metrics import BAND, EstimateErrors, RunSummary, settling_time, summarize
from .path_check import MIN_CONDITION, check_path
from .plant import Plant, rk4_step, with_tip_mass
from .recorder import Recorder
from .results import REQUIRED_ARRAYS, Run, load_run

__all__ = [
    "BAND",
    "MIN_CONDITION",
    "REQUIRED_ARRAYS",
    "EstimateErrors",
    "Plant",
    "Prepared",
    "Recorder",
    "Run",
    "RunSummary",
    "check_path",
    "finish",
    "load_run",
    "make_reference",
    "prepare",
    "rk4_step",
    "run_loop",
    "settling_time",
    "simulate",
    "summarize",
    "with_tip_mass",
]

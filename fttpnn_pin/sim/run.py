"""One run, start to end: the sampled-data closed loop (or the continuous one) of a controller
on Pinocchio forward dynamics.

Every control period Ts the controller reads (q, dq) and the arm's kinematics, returns a
joint torque, and that torque is held (zero-order hold) while the plant, ``pinocchio.aba``
on the loaded URDF, is integrated by fixed-step RK4 (:mod:`fttpnn_pin.sim.plant`). The
controller's own state (network weights, integrators) advances once per period. A
non-finite or absurd torque or joint speed stops the run with :class:`SimulationDiverged`
naming the time.

:func:`simulate` is three steps: :func:`~fttpnn_pin.sim.setup.prepare` (everything that can
be refused is checked there, before the first step), :func:`~fttpnn_pin.sim.engine.run_loop`
(the engine :func:`~fttpnn_pin.sim.engine.engine_for` picks steps it),
:func:`~fttpnn_pin.sim.finish.finish` (the :class:`~fttpnn_pin.sim.results.Run` and its
meta). A divergence gets a hint from :func:`~fttpnn_pin.sim.diagnosis.divergence_hint`.
"""

from __future__ import annotations

from ..errors import SimulationDiverged
from ..model.arm import Arm
from ..scenario.core import Scenario
from .diagnosis import divergence_hint
from .engine import ProgressFn, run_loop
from .finish import finish
from .results import Run
from .setup import Prepared, prepare

__all__ = ["run_prepared", "simulate"]


def simulate(
    scenario: Scenario,
    controller: str = "fttpnn",
    *,
    arm: Arm | None = None,
    progress: ProgressFn | None = None,
    engine: str = "auto",
) -> Run:
    """Run one controller on one scenario.

    Args:
        scenario: what to run (arm, reference, funnel, gains, timing).
        controller: a name of :data:`fttpnn_pin.control.CONTROLLERS` (``fttpnn``, ``pid``,
            ``robust``, ``ctc``).
        arm: an already loaded arm (saves reloading in sweeps); default: the scenario's.
        progress: called with the completed fraction, about a hundred times a run.
        engine: ``auto`` (the compiled engine, or the Python loop if it is not installed),
            ``compiled`` or ``python`` (the reference loop):
            :func:`fttpnn_pin.sim.engine.engine_for`.

    Returns:
        the :class:`Run` (``wall_time`` set); its meta holds everything to reproduce it.

    Raises:
        ConfigError: an unknown controller; the reference leaves the workspace or nears a
            singularity.
        FunnelViolationError: FTTP-NN and e(0) breaks (14).
        SimulationDiverged: non-finite or absurd torque or state, with the time.
    """
    return run_prepared(prepare(scenario, controller, arm), progress, engine)


def run_prepared(run: Prepared, progress: ProgressFn | None = None, engine: str = "auto") -> Run:
    """Step a :func:`~fttpnn_pin.sim.setup.prepare`-d run and finish it.

    Raises:
        SimulationDiverged: with a hint from what was tried (the period, gains, arm scale).
    """
    try:
        looped = run_loop(run, progress, engine)
    except SimulationDiverged as exc:
        raise exc.with_hint(divergence_hint(run, exc)) from None
    return finish(run, looped)

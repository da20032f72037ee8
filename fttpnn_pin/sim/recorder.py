"""What a run records, one row per control instant, and its assembly into run arrays."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..control.base import Controller, Reference
from ..control.funnel import Funnel

__all__ = ["Recorder", "TaskError", "error_arrays", "reference_arrays"]

TaskError = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(x_d, x) -> e, row by row: the arm's task error."""

_MODEL = ("Hx", "Cx", "gx")


class Recorder:
    """Preallocated logs of a run (layout: :mod:`fttpnn_pin.sim.results`).

    Args:
        rows: control instants, N.
        n: joints (the width of dq, tau).
        m: workspace coordinates.
        model_every: log H_x, C_x, g_x every this many instants.
        estimates: also log the networks' estimates and the controller's eps.
        nq: the width of q, Pinocchio's configuration (n, plus one per continuous joint:
            its cos and sin); None for n.
        truth: also log Pinocchio's H_x, C_x, g_x. Without estimates only a saved file's
            plots read them (the summary compares them with estimates alone), so a run
            whose file is not kept may leave them out (:func:`fttpnn_pin.sim.simulate_batch`);
            with estimates they are always logged.
    """

    def __init__(
        self,
        rows: int,
        n: int,
        m: int,
        model_every: int,
        estimates: bool,
        nq: int | None = None,
        truth: bool = True,
    ) -> None:
        self.state = {k: np.empty((rows, n)) for k in ("q", "dq", "tau", "tau_cmd")}
        if nq is not None and nq != n:
            self.state["q"] = np.empty((rows, nq))
        self.state.update({k: np.empty((rows, m)) for k in ("x", "dx")})
        self.eps = np.empty((rows, m)) if estimates else None
        self.model_every = model_every
        self.k_model = np.arange(0, rows, model_every)
        kinds = ("true", "hat") if estimates else ("true",) if truth else ()
        self.model = {
            f"{name}_{kind}": np.empty((self.k_model.size, *shape))
            for kind in kinds
            for name, shape in zip(_MODEL, ((m, m), (m, m), (m,)), strict=True)
        }

    def record(
        self,
        k: int,
        q: np.ndarray,
        dq: np.ndarray,
        tau: np.ndarray,
        x: np.ndarray,
        dx: np.ndarray,
        ctrl: Controller,
        tau_cmd: np.ndarray | None = None,
    ) -> None:
        """Row k of the state logs (and eps, read from the controller).

        Args:
            tau: the torque the plant receives [N m] (after the actuator).
            tau_cmd: the controller's command [N m]; None when it is ``tau`` itself.
        """
        s = self.state
        s["q"][k], s["dq"][k], s["tau"][k], s["x"][k], s["dx"][k] = q, dq, tau, x, dx
        s["tau_cmd"][k] = tau if tau_cmd is None else tau_cmd
        if self.eps is not None:
            self.eps[k] = ctrl.transformed_error()

    def record_model(
        self, k: int, truth: tuple[np.ndarray, ...], estimate: tuple[np.ndarray, ...] | None
    ) -> None:
        """Pinocchio's H_x, C_x, g_x at instant k (a multiple of ``model_every``), and estimates."""
        j = k // self.model_every
        for name, value in zip(_MODEL, truth, strict=True):
            self.model[f"{name}_true"][j] = value
        if estimate is not None and self.eps is not None:
            for name, value in zip(_MODEL, estimate, strict=True):
                self.model[f"{name}_hat"][j] = value

    def arrays(
        self,
        ref: Reference,
        funnel: Funnel,
        error: TaskError | None = None,
        beta: np.ndarray | None = None,
        transformed: bool = True,
    ) -> dict[str, np.ndarray]:
        """The run's arrays: logs plus reference, error e, funnel bounds and eps.

        Args:
            error: the task error of (x_d, x) (the arm's :meth:`task_error
                <fttpnn_pin.model.arm.Arm.task_error>`); None for x_d - x.
            beta: ``ref.axes()[0]`` when the caller has it (None: made here).
            transformed: whether a controller without its own eps gets the funnel's
                transformation of its error (False: no eps; see :func:`error_arrays`).

        For controllers without their own eps, eps is the scenario funnel's transformation
        of their error (NaN outside the funnel), for comparison.
        """
        if beta is None:
            beta, _rate = ref.axes()
        return {
            "t": ref.t,
            **self.state,
            **reference_arrays(ref, funnel, beta),
            **error_arrays(ref.xd, self.state["x"], beta, funnel, error, self.eps, transformed),
            "t_model": ref.t[self.k_model],
            **self.model,
        }


def reference_arrays(ref: Reference, funnel: Funnel, beta: np.ndarray) -> dict[str, np.ndarray]:
    """A run's ``xd``, ``dxd`` and the funnel's ``bound_lo``, ``bound_hi`` (13) on e.

    Args:
        beta: ``ref.axes()[0]``, beta per task coordinate (N, m) [m, rad].
    """
    lo, hi = funnel.bounds(beta)
    return {"xd": ref.xd, "dxd": ref.dxd, "bound_lo": lo, "bound_hi": hi}


def error_arrays(
    xd: np.ndarray,
    x: np.ndarray,
    beta: np.ndarray,
    funnel: Funnel,
    error: TaskError | None = None,
    eps: np.ndarray | None = None,
    transformed: bool = True,
) -> dict[str, np.ndarray]:
    """A run's task error ``e`` and ``eps``: the controller's own ``eps`` when given, else
    the funnel's transformation (17) of e (NaN outside the funnel).

    Args:
        xd: desired task coordinates (N, m); x: the tip's (N, m); beta: per coordinate (N, m).
        error: the arm's task error of (x_d, x); None for x_d - x.
        transformed: False: no ``eps`` when the controller has none of its own — the
            transformation is what a file leaves out and :mod:`~fttpnn_pin.sim.derive`
            rebuilds, and no summary reads it (1.2 ms a 1 s PID run: a tan of every e).
    """
    e = xd - x if error is None else error(xd, x)
    if eps is not None:
        return {"e": e, "eps": eps}
    return {"e": e, "eps": funnel.transform(e, beta)} if transformed else {"e": e}

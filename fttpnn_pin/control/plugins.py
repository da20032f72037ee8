"""Your own controller beside the package's: the plugin protocol and its adapter.

A plugin is a class with a registry ``name``, an optional ``label``, a constructor taking its
scenario table ``[controllers.<name>]`` as a plain dict, ``start(setup)`` and
``torque(m) -> tau`` (:class:`PluginController`; docs/your-controller.md). It is called once
per control period with the one :class:`~fttpnn_pin.control.base.Measurement` record every
built-in law reads, and returns the joint torque to hold over the period: nothing in it
knows which loop calls it: the compiled plant loop calls the same object between its C++
periods (:mod:`fttpnn_pin.sim.loop`), the Python loop between its Python ones.

:class:`PluginAdapter` makes one a :class:`~fttpnn_pin.control.base.Controller` the loops
run: it checks every torque (shape (n,), finite), turns anything the plugin raises into a
:class:`PluginError` naming the plugin (its own traceback kept as the cause, which
``--debug`` prints), and collects the optional named signals a run logs.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, NoReturn, Protocol, runtime_checkable

import numpy as np

from ..errors import FttpnnError
from .base import Measurement, Reference

__all__ = [
    "PLUGIN_COLOURS",
    "PluginAdapter",
    "PluginController",
    "PluginError",
    "PluginSource",
    "Setup",
    "plugin_colour",
]

PLUGIN_COLOURS = ("#8c564b", "#e377c2", "#bcbd22", "#17becf", "#393b79", "#637939",
                  "#8c6d31", "#843c39")  # fmt: skip
"""Colours a plugin's lines take (none of the built-in controllers'): :func:`plugin_colour`."""


class PluginError(FttpnnError):
    """A plugin controller failed: it did not import, raised, or returned a bad torque.

    The message names the plugin and the problem in one line; the plugin's own exception,
    when there is one, is the ``__cause__`` (``--debug`` prints its traceback).
    """


@dataclass(frozen=True, eq=False)
class Setup:
    """What a plugin learns once, before the first period (:meth:`PluginController.start`).

    Attributes:
        n: joints the torque has [-].
        m: task coordinates of x, x_d [-] (2 planar, 3 position, 6 pose).
        control_period: T_s, the time between two calls of ``torque`` [s].
        reference: x_d, its derivatives and the funnel's beta (12) at every control instant.
        q0: the initial joint angles [rad], (n,).
        task: ``planar``, ``position`` or ``pose``.
    """

    n: int
    m: int
    control_period: float
    reference: Reference
    q0: np.ndarray
    task: str


@runtime_checkable
class PluginController(Protocol):
    """A user's controller, as docs/your-controller.md writes one.

    Required: ``name``, ``__init__(params)``, :meth:`start`, :meth:`torque`. Optional:
    ``label`` (legends and tables; default: the name), ``signals()`` (a mapping of names to
    numbers or arrays of fixed shape, read after every ``torque``, saved in ``run.npz`` as
    ``signal_<name>``), and a continuous-time form for ``timing.mode = "continuous"``:
    ``state_size() -> int`` and ``continuous(m, state) -> (tau, dstate/dt)``.
    """

    name: str

    def __init__(self, params: dict[str, Any]) -> None: ...

    def start(self, setup: Setup) -> None:
        """Reset internal state before a run."""

    def torque(self, m: Measurement) -> np.ndarray:
        """Joint torque [N m] to hold over [t_k, t_k + T_s), shape (n,); advance own state."""
        ...


@dataclass(frozen=True)
class PluginSource:
    """Where a plugin comes from, for run meta and run ids.

    Attributes:
        distribution: the installed distribution providing it ("none": registered in a
            notebook or script with ``register_controller``).
        version: that distribution's version ("none" likewise).
        target: ``module:Class`` of its class.
    """

    distribution: str = "none"
    version: str = "none"
    target: str = ""

    def identity(self, name: str) -> str:
        """The controller's part of a run id: name, distribution and version."""
        return f"{name} {self.distribution} {self.version}"

    def meta(self, label: str) -> dict[str, str]:
        """``meta["plugin"]`` of its runs."""
        return {"distribution": self.distribution, "version": self.version,
                "target": self.target, "label": label}  # fmt: skip


def plugin_colour(name: str) -> str:
    """A plugin's colour, picked from :data:`PLUGIN_COLOURS` by the sha256 of its name: the
    same in every process and every figure."""
    digest = hashlib.sha256(name.encode()).digest()
    return PLUGIN_COLOURS[int.from_bytes(digest[:4], "little") % len(PLUGIN_COLOURS)]


class PluginAdapter:
    """A plugin as a :class:`~fttpnn_pin.control.base.Controller`.

    Args:
        name: its registry name (in every message).
        factory: the plugin class (or a callable taking the params dict).
        params: its scenario table ``[controllers.<name>]``, plain scalars and lists.
        n: joints; m: task coordinates; task: the arm's task.
    """

    def __init__(self, name: str, factory: Callable[[dict[str, Any]], Any],
                 params: dict[str, Any], n: int, m: int, task: str) -> None:  # fmt: skip
        self.name = name
        self.n, self.m, self.task = n, m, task
        self.plugin = self._call("its constructor", factory, dict(params))
        self._signals: Callable[[], Mapping[str, Any]] | None = getattr(
            self.plugin, "signals", None
        )
        self._logged: dict[str, list[np.ndarray]] = {}
        self._k = 0

    def _call(self, what: str, fn: Callable[..., Any], *args: Any) -> Any:
        try:
            return fn(*args)
        except FttpnnError:
            raise
        except Exception as exc:
            raise PluginError(
                f"controller plugin '{self.name}': {what} raised {type(exc).__name__}: {exc}"
            ) from exc

    def start(self, reference: Reference, q0: np.ndarray) -> None:
        """Build the :class:`Setup` and start the plugin."""
        setup = Setup(self.n, self.m, reference.control_period, reference,
                      np.array(q0, dtype=float), self.task)  # fmt: skip
        self._logged, self._k = {}, 0
        self._call("start()", self.plugin.start, setup)

    def torque(self, s: Measurement) -> np.ndarray:
        """The plugin's torque at ``s``, checked (shape (n,), finite) [N m].

        The Python loop's call; the compiled loop (``fttpnn_pin.sim.native.PythonLaw``) calls
        the plugin's own ``torque`` and the same pieces, :meth:`failed`, :meth:`checked` and
        :meth:`log_signals`, checking a float64 array of shape (n,) itself.
        """
        try:
            value = self.plugin.torque(s)
        except Exception as exc:
            self.failed(exc, s.t)
        tau = self.checked(value, s.t)
        if self._signals is not None:
            self.log_signals(s.t)
        return tau

    @property
    def has_signals(self) -> bool:
        """Whether the plugin gives ``signals()`` to log after every torque."""
        return self._signals is not None

    def failed(self, exc: BaseException, t: float) -> NoReturn:
        """Raise what the plugin's ``torque()`` raising ``exc`` at ``t`` [s] becomes: a
        :class:`PluginError` naming the plugin (``exc`` its cause); the package's own errors
        and what is not an ``Exception`` (KeyboardInterrupt) as they are."""
        if isinstance(exc, FttpnnError) or not isinstance(exc, Exception):
            raise exc
        raise PluginError(
            f"controller plugin '{self.name}': torque() at t = {t:.6g} s raised "
            f"{type(exc).__name__}: {exc}"
        ) from exc

    def checked(self, value: Any, t: float) -> np.ndarray:
        """``torque()``'s ``value`` at ``t`` [s] as a new float array (the plugin may reuse
        its own), or a :class:`PluginError`."""
        return self._checked(value, t, "torque()")

    def log_signals(self, t: float) -> None:
        """Read the plugin's ``signals()`` after its torque at ``t`` [s] and log them."""
        assert self._signals is not None, "log_signals() of a plugin without signals()"
        self._log(self._call("signals()", self._signals), t)

    def _checked(self, value: Any, t: float, what: str) -> np.ndarray:
        """``value`` as a new float array (the plugin may reuse its own), or a PluginError."""
        try:
            tau = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise PluginError(
                f"controller plugin '{self.name}': {what} at t = {t:.6g} s returned "
                f"{type(value).__name__}, not {self.n} numbers; return a numpy array of shape "
                f"({self.n},)"
            ) from None
        if tau.shape != (self.n,):
            raise PluginError(
                f"controller plugin '{self.name}': {what} at t = {t:.6g} s returned shape "
                f"{tau.shape}; the arm has {self.n} joints: return shape ({self.n},)"
            )
        # for n <= 7 numbers, math on a list is 4x faster than np.isfinite(tau).all()
        if not all(map(math.isfinite, tau.tolist())):
            raise PluginError(
                f"controller plugin '{self.name}': {what} at t = {t:.6g} s returned a "
                f"non-finite torque {tau.tolist()}"
            )
        return tau

    def _log(self, values: Mapping[str, Any], t: float) -> None:
        if not isinstance(values, Mapping):
            raise PluginError(
                f"controller plugin '{self.name}': signals() returned "
                f"{type(values).__name__}; return a dict of name -> number or array"
            )
        if self._k == 0:
            self._logged = {str(k): [] for k in values}
        for key, rows in self._logged.items():
            row = np.array(values.get(key, math.nan), dtype=float)  # a copy: it may be reused
            if rows and row.shape != rows[0].shape:
                raise PluginError(
                    f"controller plugin '{self.name}': signal '{key}' changed shape from "
                    f"{rows[0].shape} to {row.shape} at t = {t:.6g} s"
                )
            rows.append(row)
        self._k += 1

    def logged(self) -> dict[str, np.ndarray]:
        """The signals the plugin gave, one row per control instant: ``signal_<name>``."""
        return {f"signal_{k}": np.array(v) for k, v in self._logged.items() if v}

    def state_size(self) -> int:
        """The plugin's own state length for the continuous mode (refused without one)."""
        fn = getattr(self.plugin, "state_size", None)
        if fn is None or not hasattr(self.plugin, "continuous"):
            raise PluginError(
                f"controller plugin '{self.name}' has no continuous-time form "
                '(state_size() and continuous(m, state)); use timing.mode = "sampled"'
            )
        return int(self._call("state_size()", fn))

    def continuous(self, s: Measurement, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The plugin's continuous form: (tau [N m], d state/dt), the torque checked."""
        what = f"continuous() at t = {s.t:.6g} s"
        tau, rate = self._call(what, self.plugin.continuous, s, state)
        return self._checked(tau, s.t, "continuous()"), np.asarray(rate, dtype=float)

    def estimates(self) -> None:
        """A plugin logs no H_x, C_x, g_x estimates (its ``signals()`` may carry its own)."""
        return None

    def transformed_error(self) -> None:
        """A plugin has no eps of its own: the run's eps is the funnel's transformation."""
        return None

"""Your own controller beside the package's: the plugin protocol and its adapter.

A plugin is a class with a registry ``name``, an optional ``label``, a constructor taking its
scenario table ``[controllers.<name>]`` as a plain dict, ``start(setup)`` and
``torque(m) -> tau`` (:class:`PluginController`; docs/your-controller.md). It is called once
per control period with the one :class:`~fttpnn_pin.control.base.Measurement` record every
built-in law reads, and returns the joint torque to hold over the period: nothing in it
knows which loop calls it: the compiled plant loop calls the same object between its C++
periods (:mod:`fttpnn_pin.sim.engine.compiled`), the Python loop between its Python ones.

:class:`PluginAdapter` makes one a :class:`~fttpnn_pin.control.base.Controller` the loops
run: it checks every torque (shape (n,), finite), turns anything the plugin raises into a
:class:`PluginError` naming the plugin (its own traceback kept as the cause, which
``--debug`` prints), and collects the optional named signals a run logs.

A plugin cannot break the command or fake a result (issue 29): its code runs inside
:class:`PluginCall`, which turns ``sys.exit`` into a :class:`PluginError`, ends at once a
child process it forks, puts the working directory back, and notes the non-daemon threads
it leaves (:func:`plugin_notices`, :func:`plugin_threads`); it is handed read-only copies of
the reference (:func:`sealed`) and fresh copies of the measured state, so nothing it writes
reaches the plant, the log or the reference the scores are computed from.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import operator
import os
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, NoReturn, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin

from ..errors import ConfigError, FttpnnError
from ..values import TASKS
from .base import Measurement, Reference
from .measurement import ReferenceRows

if TYPE_CHECKING:  # annotations only: the layers above control are not imported here
    from ..model.arm import Arm
    from ..scenario.faults import Actuator
    from ..sim.real_arm import RealArm

__all__ = [
    "PLUGIN_COLOURS",
    "PluginAdapter",
    "PluginCall",
    "PluginController",
    "PluginError",
    "PluginSource",
    "Setup",
    "exit_text",
    "plugin_colour",
    "plugin_notices",
    "plugin_threads",
    "sealed",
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

    The arm is here as the package knows it: ``model`` is a copy of the reduced Pinocchio
    model both engines' plant starts from (the URDF's, the joints off ``joints`` locked,
    ``gravity`` set, no ``[plant]`` mass error, actuator armature or payload: the nominal
    model the built-in computed-torque law uses too). It is the plugin's own: changing it, or
    ``data``, changes neither the plant, the kinematics the loop measures, nor the next run.

    Attributes:
        n: joints the torque has [-].
        m: task coordinates of x, x_d [-] (2 planar, 3 position, 6 pose).
        control_period: T_s, the time between two calls of ``torque`` [s].
        reference: x_d, its derivatives and the funnel's beta (12) at every control
            instant; read-only (:func:`sealed`).
        q0: the initial configuration, (nq,): the joint angles [rad], (n,), on an arm of
            revolute joints; a continuous joint's (cos, sin) in them.
        task: ``planar``, ``position`` or ``pose``.
        model: a copy of the arm's reduced ``pinocchio.Model`` (lengths [m], masses [kg],
            inertias [kg m^2], ``model.gravity`` [m/s^2]); nv = n, nq = len(q0).
        data: a ``pinocchio.Data`` of ``model`` to compute in.
        urdf_path: the URDF file the arm was loaded from (a ``package://`` path resolved).
        urdf_text: that file's text, as the run read it.
        gravity: world gravity [m/s^2], (3,) (``model.gravity.linear``).
        joints: the joints kept (the model's, in its order), n names.
        locked_joints: the URDF's joints locked at loading (off the tip's chain, or not in
            ``arm.joints``), in model order.
        locked_q: the angles [rad] they are locked at, one per locked joint, in the order of
            ``locked_joints``: ``arm.locked_q``, or 0 each (Pinocchio's neutral) when it is
            empty; what ``model``'s fixed placements were built from.
        tip_frame: the controlled frame's name in ``model``.
        tip_frame_id: its index in ``model.frames``.
        tip_offset: the controlled point [m] in the coordinates of the URDF frame
            ``tip_frame`` was added to; zeros: ``tip_frame``'s origin.
        lower: each joint's URDF lower angle limit [rad], (n,); -inf for none.
        upper: each joint's URDF upper angle limit [rad], (n,); inf for none.
        velocity_limit: each joint's URDF velocity limit [rad/s], (n,); inf for none.
        effort_limit: each joint's URDF effort limit [N m], (n,); inf for none.
        torque_limit: the actuator's resolved saturation |tau_i| [N m], (n,) (``actuator.
            torque_limit``, ``"urdf"`` read as ``effort_limit``); inf for none.
        rate_limit: the actuator's resolved |d tau_i/dt| limit [N m/s], (n,); inf for none.
        actuator: the scenario's ``[actuator]`` section with its preset filled in
            (:class:`~fttpnn_pin.scenario.faults.Actuator`: the lag, envelope, armature,
            friction the plant is given).

    The arrays are the plugin's own copies (``reference``'s are read-only): nothing reads
    them after ``start``.

    Raises:
        ConfigError: a field that does not fit the others (a shape, a count, a name).
    """

    n: int
    m: int
    control_period: float
    reference: Reference
    q0: np.ndarray
    task: str
    model: pin.Model
    data: pin.Data
    urdf_path: Path
    urdf_text: str
    gravity: np.ndarray
    joints: tuple[str, ...]
    locked_joints: tuple[str, ...]
    locked_q: tuple[float, ...]
    tip_frame: str
    tip_frame_id: int
    tip_offset: tuple[float, float, float]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    effort_limit: np.ndarray
    torque_limit: np.ndarray
    rate_limit: np.ndarray
    actuator: Actuator

    def __post_init__(self) -> None:
        n, model = self.n, self.model

        def refuse(name: str, problem: str) -> NoReturn:
            raise ConfigError(f"Setup.{name} {problem}", key=f"Setup.{name}")

        for name in ("n", "m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                refuse(name, f"= {value!r}: expected a whole number >= 1")
        if not (math.isfinite(self.control_period) and self.control_period > 0):
            refuse("control_period", f"= {self.control_period!r}: expected a period > 0 [s]")
        if self.task not in TASKS or TASKS[self.task] != self.m:
            refuse("task", f"= {self.task!r} does not fit m = {self.m}")
        if not isinstance(model, pin.Model) or model.nv != n:
            refuse("model", f"has nv = {getattr(model, 'nv', '?')}; the arm has n = {n} joints")
        if not isinstance(self.data, pin.Data):
            refuse("data", f"is a {type(self.data).__name__}, not a pinocchio.Data")
        if np.shape(self.q0) != (model.nq,):
            refuse("q0", f"has shape {np.shape(self.q0)}; the model has nq = {model.nq}")
        if np.shape(self.reference.xd)[1:] != (self.m,):
            refuse("reference", f"has x_d of shape {np.shape(self.reference.xd)}; m = {self.m}")
        if np.shape(self.gravity) != (3,) or not np.all(np.isfinite(self.gravity)):
            refuse("gravity", f"= {self.gravity!r}: expected 3 finite numbers [m/s^2]")
        if tuple(self.joints) != tuple(model.names[1:]):
            refuse("joints", f"= {self.joints!r} are not the model's {tuple(model.names[1:])}")
        if len(self.locked_q) != len(self.locked_joints) or not all(
            math.isfinite(a) for a in self.locked_q
        ):
            refuse("locked_q", f"= {self.locked_q!r}: expected one finite angle [rad] per "
                   f"locked joint ({len(self.locked_joints)})")  # fmt: skip
        frames = model.nframes
        if not (0 <= self.tip_frame_id < frames and
                model.frames[self.tip_frame_id].name == self.tip_frame):  # fmt: skip
            refuse("tip_frame_id", f"= {self.tip_frame_id} is not frame '{self.tip_frame}'")
        if len(self.tip_offset) != 3:
            refuse("tip_offset", f"= {self.tip_offset!r}: expected 3 numbers [m]")
        for name in ("lower", "upper", "velocity_limit", "effort_limit", "torque_limit",
                     "rate_limit"):  # fmt: skip
            if np.shape(getattr(self, name)) != (n,):
                refuse(name, f"has shape {np.shape(getattr(self, name))}; expected ({n},)")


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


def sealed(values: np.ndarray) -> np.ndarray:
    """A float copy of ``values`` that nobody can make writeable again.

    Its memory is an immutable ``bytes`` object's: NumPy refuses ``setflags(write=True)``
    on an array, or any view of it, whose memory is read-only at its root, whereas a
    read-only copy that owns its memory (or a view of one, through ``.base``) can be made
    writeable by anyone holding it.
    """
    array = np.ascontiguousarray(values, dtype=float)
    return np.frombuffer(array.tobytes(), dtype=float).reshape(array.shape)


def _sealed_reference(reference: Reference) -> Reference:
    """A copy of ``reference`` whose arrays are :func:`sealed` (the one a plugin is given)."""
    arrays: dict[str, Any] = {
        k: sealed(v) for k, v in vars(reference).items() if isinstance(v, np.ndarray)
    }
    return dataclasses.replace(reference, **arrays)


def exit_text(exc: SystemExit) -> str:
    """How a plugin's ``SystemExit`` is named in its error: ``sys.exit(0)``."""
    return "sys.exit()" if exc.code is None else f"sys.exit({exc.code!r})"


class _Watch:
    """The plugin code in progress (:class:`PluginCall`) and what plugins did so far."""

    def __init__(self) -> None:
        self.name: str | None = None  # whose code runs now (None: the package's)
        self.forked = False
        self.notices: list[str] = []
        self.said: set[tuple[str, str]] = set()
        self.threads: dict[threading.Thread, str] = {}
        self.before: set[threading.Thread] | None = None  # alive when the first call began


_WATCH = _Watch()


def _after_fork_in_child() -> None:
    # A child of a plugin's fork would go on running the command (writing its results a
    # second time, flushing the parent's buffered output): it ends here, unflushed.
    if _WATCH.name is not None:
        os._exit(1)


def _after_fork_in_parent() -> None:
    if _WATCH.name is not None:
        _WATCH.forked = True


os.register_at_fork(after_in_child=_after_fork_in_child, after_in_parent=_after_fork_in_parent)


class PluginCall:
    """The context a plugin's code runs in (its import, constructor, ``start``, ``torque``,
    ``signals`` and continuous form; the compiled loop's advance, which calls ``torque``).

    On the way out it puts the working directory back where it was (a relative path the
    command holds stays the command's) and notes that once (:func:`plugin_notices`), notes
    the non-daemon threads the code started (:func:`plugin_threads`), and raises a
    :class:`PluginError` if the code forked: the child ended at once, in the fork
    (``os.register_at_fork``). A call inside another is the outer one's.

    Args:
        name: the plugin's registry name.
        what: what runs, for messages (``start()``).
    """

    __slots__ = ("_count", "_cwd", "_outer", "name", "what")

    def __init__(self, name: str, what: str) -> None:
        self.name, self.what = name, what

    def __enter__(self) -> PluginCall:
        self._outer = _WATCH.name is not None
        if not self._outer:
            try:
                self._cwd: str | None = os.getcwd()
            except OSError:  # a working directory that is gone: nothing to put back
                self._cwd = None
            if _WATCH.before is None:
                _WATCH.before = set(threading.enumerate())
            # a count, not the threads: a set of them costs a Python loop's step 2 us
            self._count = threading.active_count()
            _WATCH.name, _WATCH.forked = self.name, False
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if self._outer:
            return
        _WATCH.name = None
        self._restore_cwd()
        if threading.active_count() != self._count:  # a thread started (or ended) in there
            for thread in threading.enumerate():
                known = thread in _WATCH.threads or thread in (_WATCH.before or ())
                if not (thread.daemon or known):
                    _WATCH.threads[thread] = self.name
        if _WATCH.forked:
            _WATCH.forked = False
            raise PluginError(
                f"controller plugin '{self.name}': {self.what} called os.fork(); its child "
                "process was ended at once (it would have run the command a second time): a "
                "plugin may start a program with subprocess, not fork the command"
            ) from exc

    def _restore_cwd(self) -> None:
        if self._cwd is None:
            return
        try:
            now = os.getcwd()
        except OSError:
            now = "a folder that no longer exists"
        if now == self._cwd:
            return
        os.chdir(self._cwd)
        key = (self.name, self.what)
        if key not in _WATCH.said:
            _WATCH.said.add(key)
            _WATCH.notices.append(
                f"controller plugin '{self.name}' changed the working directory to '{now}' "
                f"in {self.what}; it was changed back to '{self._cwd}' (the command's paths "
                "stay where they were given)"
            )


def plugin_notices() -> list[str]:
    """What plugins did that the package undid, one line each, since the last call (a
    command prints them as warnings)."""
    notices, _WATCH.notices = _WATCH.notices, []
    _WATCH.said.clear()  # the next run's say it again
    return notices


def plugin_threads() -> list[str]:
    """One line per plugin that started non-daemon threads still running: a command that
    waited for them at its exit would never end."""
    running: dict[str, list[str]] = {}
    for thread, name in _WATCH.threads.items():
        if thread.is_alive():
            running.setdefault(name, []).append(thread.name)
    return [
        f"controller plugin '{name}' left {len(threads)} thread"
        f"{'s' if len(threads) > 1 else ''} running ({', '.join(map(repr, threads))}); the "
        "command ended without waiting for "
        + ("them" if len(threads) > 1 else "it")
        + " (make a plugin's threads daemon threads, or end them)"
        for name, threads in running.items()
    ]


class PluginAdapter:
    """A plugin as a :class:`~fttpnn_pin.control.base.Controller`.

    The plugin is handed read-only reference arrays (:attr:`reference`, :attr:`rows`: its
    ``Setup.reference`` and the rows of its records) and fresh copies of the measured state:
    what it writes into either reaches neither the loop, nor the log, nor the package's own
    reference, from which a run's scores come.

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
        self._size: int | None = None
        self._torque_call = PluginCall(name, "torque()")  # one for every period's call
        self.reference: Reference | None = None
        self.rows: ReferenceRows | None = None

    def _call(self, what: str, fn: Callable[..., Any], *args: Any) -> Any:
        with PluginCall(self.name, what):
            try:
                return fn(*args)
            except FttpnnError:
                raise
            except Exception as exc:
                raise PluginError(
                    f"controller plugin '{self.name}': {what} raised {type(exc).__name__}: {exc}"
                    + _read_only_hint(exc)
                ) from exc
            except SystemExit as exc:
                raise PluginError(_exit_message(self.name, what, exc)) from exc

    def running(self, what: str = "torque()") -> PluginCall:
        """The context of a loop that calls the plugin itself (the compiled one's advance)."""
        return PluginCall(self.name, what)

    def start(
        self,
        reference: Reference,
        q0: np.ndarray,
        *,
        arm: Arm | None = None,
        real: RealArm | None = None,
        actuator: Actuator | None = None,
        locked_q: Sequence[float] = (),
    ) -> None:
        """Build the :class:`Setup` (a :func:`sealed` copy of ``reference``, a copy of the
        arm's model) and start the plugin.

        Args:
            reference: the run's reference (copied: the plugin's is read-only).
            q0: the initial configuration (nq,).
            arm: the run's arm (its model is copied); ``real``: the run's real-arm models
                (the URDF's limits, the resolved torque and rate limits); ``actuator``: the
                scenario's ``[actuator]``. :func:`fttpnn_pin.sim.prepare` passes all three.
            locked_q: the locked joints' angles [rad] (``arm.locked_q``); empty: neutral, 0
                each.

        Raises:
            ConfigError: one of them missing (the protocol's ``start(reference, q0)`` alone
                cannot tell the plugin its arm).
        """
        if arm is None or real is None or actuator is None:
            raise ConfigError(
                f"controller plugin '{self.name}': PluginAdapter.start needs the run's arm, "
                "real arm and actuator (arm=, real=, actuator=); fttpnn_pin.sim.prepare "
                "passes them"
            )
        self.reference = _sealed_reference(reference)
        self.rows = ReferenceRows(self.reference)
        self.rows.beta, self.rows.beta_dot = sealed(self.rows.beta), sealed(self.rows.beta_dot)
        model = pin.Model(arm.model)  # a deep copy: the plant's and the loop's stay theirs
        limits = real.limits
        setup = Setup(
            n=self.n, m=self.m, control_period=reference.control_period,
            reference=self.reference, q0=np.array(q0, dtype=float), task=self.task,
            model=model, data=model.createData(), urdf_path=Path(arm.urdf_path),
            urdf_text=Path(arm.urdf_path).read_text(encoding="utf-8"),
            gravity=np.array(model.gravity.linear, dtype=float),
            joints=tuple(model.names[1:]), locked_joints=tuple(arm.locked_joints),
            locked_q=tuple(float(a) for a in locked_q) or (0.0,) * len(arm.locked_joints),
            tip_frame=arm.tip_frame, tip_frame_id=int(arm.tip_frame_id),
            tip_offset=(float(arm.tip_offset[0]), float(arm.tip_offset[1]),
                        float(arm.tip_offset[2])),
            lower=np.array(limits.lower, dtype=float), upper=np.array(limits.upper, dtype=float),
            velocity_limit=np.array(limits.velocity, dtype=float),
            effort_limit=np.array(limits.effort, dtype=float),
            torque_limit=np.array(real.torque_limit, dtype=float),
            rate_limit=np.array(real.rate_limit, dtype=float), actuator=actuator,
        )  # fmt: skip
        self._logged, self._k = {}, 0
        self._call("start()", self.plugin.start, setup)

    def handed(self, s: Measurement) -> Measurement:
        """The record the plugin is given for ``s``: fresh copies of the measured state and
        its kinematics (it may keep or change them; the loop's stay the loop's), the reference
        rows read-only (the loops' rows of :attr:`rows` as they are, others :func:`sealed`)."""

        def ref(row: np.ndarray) -> np.ndarray:
            return row if not row.flags.writeable else sealed(row)

        # q, dq may be the plant's state, x, dx are logged and J is the null-space term's
        # after the call: copies (Jdot with J: 0.3 us each, against the loop's 250 us
        # step). e, de are new arrays of each measure(), which nothing reads again.
        # the frozen dataclass's fields straight into a new record's __dict__ (what its
        # __init__ does, at a third of its cost; the compiled loop builds it so too)
        record = object.__new__(Measurement)
        vars(record).update(
            t=s.t, q=s.q.copy(), dq=s.dq.copy(), x=s.x.copy(), dx=s.dx.copy(), J=s.J.copy(),
            Jdot=s.Jdot.copy(), xd=ref(s.xd), dxd=ref(s.dxd), ddxd=ref(s.ddxd), beta=ref(s.beta),
            beta_dot=ref(s.beta_dot), e=s.e, de=s.de,
        )  # fmt: skip
        return record

    def torque(self, s: Measurement) -> np.ndarray:
        """The plugin's torque at ``s``, checked (shape (n,), finite) [N m].

        The Python loop's call; the compiled loop (``fttpnn_pin.sim.native.PythonLaw``) calls
        the plugin's own ``torque`` and the same pieces, :meth:`failed`, :meth:`checked` and
        :meth:`log_signals`, checking a float64 array of shape (n,) itself, inside
        :meth:`running`.
        """
        handed = self.handed(s)
        with self._torque_call:
            try:
                value = self.plugin.torque(handed)
            except BaseException as exc:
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
        :class:`PluginError` naming the plugin (``exc`` its cause; ``sys.exit`` too, which
        must not end the command); the package's own errors and what is neither
        (KeyboardInterrupt) as they are."""
        what = f"torque() at t = {t:.6g} s"
        if isinstance(exc, SystemExit):
            raise PluginError(_exit_message(self.name, what, exc)) from exc
        if isinstance(exc, FttpnnError) or not isinstance(exc, Exception):
            raise exc
        raise PluginError(
            f"controller plugin '{self.name}': {what} raised {type(exc).__name__}: {exc}"
            + _read_only_hint(exc)
        ) from exc

    def checked(self, value: Any, t: float) -> np.ndarray:
        """``torque()``'s ``value`` at ``t`` [s] as a new float array (the plugin may reuse
        its own), or a :class:`PluginError`."""
        return self._checked(value, t, "torque()")

    def log_signals(self, t: float) -> None:
        """Read the plugin's ``signals()`` after its torque at ``t`` [s] and log them."""
        assert self._signals is not None, "log_signals() of a plugin without signals()"
        values = self._call("signals()", self._signals)
        self._call("signals()", self._log, values, t)  # reading its values may run its code

    def _checked(self, value: Any, t: float, what: str) -> np.ndarray:
        """``value`` as a new float array (the plugin may reuse its own), or a PluginError."""
        try:
            tau = np.array(value, dtype=float)
        except SystemExit as exc:  # a hostile __float__ or __array__
            raise PluginError(_exit_message(self.name, f"{what} at t = {t:.6g} s", exc)) from exc
        except Exception:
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
        where = f"controller plugin '{self.name}': signals() at t = {t:.6g} s"
        if not isinstance(values, Mapping):
            raise PluginError(
                f"{where} returned {type(values).__name__}; return a dict of name -> number "
                "or array"
            )
        if self._k == 0:
            for key in values:
                if not isinstance(key, str):
                    raise PluginError(
                        f"{where} named a signal with a {type(key).__name__}; name each with a str"
                    )
            self._logged = {key: [] for key in values}
        for key, rows in self._logged.items():
            value = values.get(key, math.nan)  # a missing value is logged as NaN
            try:
                found = np.asarray(value)
            except Exception:  # a ragged list, an object refusing conversion
                found = np.empty(0, dtype=object)
            if found.dtype.kind not in "biuf":  # bool, integers, floats: numbers
                shown = "None" if value is None else f"a value of type {type(value).__name__}"
                raise PluginError(
                    f"{where} gave signal '{key}' {shown}; a signal is a number or an array "
                    "of numbers (of one shape for the whole run)"
                )
            row = np.array(found, dtype=float)  # a copy: it may be reused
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
        value = self._call("state_size()", fn)
        try:
            size = operator.index(value)
        except TypeError:
            size = -1
        if isinstance(value, bool) or size < 0:
            raise PluginError(
                f"controller plugin '{self.name}': state_size() returned "
                f"{type(value).__name__}; return a whole number >= 0 (0: no state of its own)"
            )
        self._size = size
        return size

    def continuous(self, s: Measurement, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The plugin's continuous form: (tau [N m], d state/dt), both checked."""
        what = f"continuous() at t = {s.t:.6g} s"
        with PluginCall(self.name, "continuous()"):
            out = self._call(what, self.plugin.continuous, self.handed(s),
                             np.array(state, dtype=float))  # fmt: skip
            if not isinstance(out, tuple | list) or len(out) != 2:
                shown = type(out).__name__
                if isinstance(out, tuple | list):
                    shown += f" of {len(out)}"
                raise PluginError(
                    f"controller plugin '{self.name}': {what} returned {shown}; return a "
                    "pair (tau, dstate/dt)"
                )
            return self._checked(out[0], s.t, "continuous()"), self._rate(out[1], what, state)

    def _rate(self, value: Any, what: str, state: np.ndarray) -> np.ndarray:
        """The state rate ``continuous()`` returned, checked against its state's length."""
        size = self._size if self._size is not None else int(np.size(state))
        where = f"controller plugin '{self.name}': {what}"
        try:
            rate = np.array(value, dtype=float)
        except SystemExit as exc:
            raise PluginError(_exit_message(self.name, what, exc)) from exc
        except Exception:
            raise PluginError(
                f"{where} returned a state rate {type(value).__name__}, not {size} numbers; "
                f"return a numpy array of shape ({size},)"
            ) from None
        if rate.shape != (size,):
            raise PluginError(
                f"{where} returned a state rate of shape {rate.shape}; its state has {size} "
                f"numbers (state_size()): return shape ({size},)"
            )
        bad = np.flatnonzero(~np.isfinite(rate))
        if bad.size:
            raise PluginError(
                f"{where} returned a non-finite state rate ({bad.size} of {size} numbers, the "
                f"first at index {bad[0]}: {rate[bad[0]]})"
            )
        return rate

    def estimates(self) -> None:
        """A plugin logs no H_x, C_x, g_x estimates (its ``signals()`` may carry its own)."""
        return None

    def transformed_error(self) -> None:
        """A plugin has no eps of its own: the run's eps is the funnel's transformation."""
        return None


def _exit_message(name: str, what: str, exc: SystemExit) -> str:
    return (
        f"controller plugin '{name}': {what} called {exit_text(exc)}; a plugin cannot end "
        "the command: raise an exception instead"
    )


def _read_only_hint(exc: BaseException) -> str:
    """What to do about a write into the read-only reference (NumPy's ValueError)."""
    if isinstance(exc, ValueError) and "read-only" in str(exc):
        return (
            "; the reference it is given (setup.reference, m.xd, m.dxd, m.ddxd, m.beta, "
            "m.beta_dot) is read-only: change a copy (np.array(m.xd))"
        )
    return ""

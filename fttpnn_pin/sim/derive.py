"""The arrays a v2 run file leaves out, rebuilt from what it keeps (lazily, row by row).

A run's tip coordinates, its reference, error, eps and funnel bounds are functions of its
joint state, its scenario and its arm: a v2 ``run.npz`` (:mod:`fttpnn_pin.sim.results`)
keeps q, dq, the torques and the model logs and rebuilds the rest here, with the very
functions the run used, so the values are those of the run to the bit:

- ``t`` = t0 + k Ts (k = 0 .. N-1), the grid :func:`~fttpnn_pin.sim.setup.make_reference`
  builds (t0 = 0: ``np.arange(N) * Ts``);
- ``x``, ``dx``: :meth:`Arm.kinematics <fttpnn_pin.model.arm.Arm.kinematics>` at each row's
  true (q, dq), as the Python loop records them (x alone: ``Arm.tip_coordinates``, the same
  forward kinematics and bits at a quarter of the cost; the compiled engine's x is the same
  to the bit; its dx, Eigen's J dq, differs from numpy's by about 1e-15 m/s);
- ``xd``, ``dxd``, ``bound_lo``, ``bound_hi``: :func:`~fttpnn_pin.sim.setup.make_reference`
  on the saved scenario (a pose task's orientation as saved) and
  :func:`~fttpnn_pin.sim.recorder.reference_arrays`;
- ``e``, ``eps``: :func:`~fttpnn_pin.sim.recorder.error_arrays` (the arm's task error, the
  funnel's transformation (17)); a controller's own eps (FTTP-NN's, from the measured state)
  is kept in the file whenever it differs from that;
- ``tau_cmd``: ``tau`` itself when the file leaves it out (no actuator stage changed it).

The arm is reloaded from ``meta["urdf"]`` when that file still holds the URDF the run used,
else from the copy of it the run file carries.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable, Collection, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..control.funnel import Funnel
from ..errors import ConfigError, FttpnnError, RunFileError
from ..model.arm import Arm
from ..scenario.core import scenario_from_dict
from ..scenario.resolve import arm_from_meta
from .recorder import error_arrays, reference_arrays
from .setup import make_reference

__all__ = [
    "DERIVABLE",
    "ROW_ARRAYS",
    "TASK_DERIVED",
    "ArrayHeader",
    "DeferredArrays",
    "LazyArrays",
    "RunArrays",
    "arm_of_run",
    "grid",
    "joint_angles",
    "same_bits",
]

ROW_ARRAYS = ("t", "q", "dq", "tau", "tau_cmd", "tau_ext", "x", "dx", "xd", "dxd", "e",
              "bound_lo", "bound_hi", "eps")  # fmt: skip
"""The arrays with one row per control instant (the others are the model log's)."""
TASK_DERIVED = ("x", "dx", "xd", "dxd", "e", "bound_lo", "bound_hi", "eps")
"""The task-space arrays a v2 file may leave out (shape (N, m) each)."""
DERIVABLE = ("t", "tau_cmd", *TASK_DERIVED)
"""Every array a v2 file may leave out."""


class ArrayHeader(NamedTuple):
    """What a ``.npy`` member's header claims, read before any of its data (or the shape a
    left-out array will have once rebuilt).

    Attributes:
        shape: the array's shape.
        dtype: its element type.
    """

    shape: tuple[int, ...]
    dtype: np.dtype[Any]

    @property
    def ndim(self) -> int:
        """Number of dimensions (as ``np.ndim`` asks)."""
        return len(self.shape)

    @property
    def nbytes(self) -> int:
        """Bytes the array takes once loaded."""
        return math.prod(self.shape) * self.dtype.itemsize


def joint_angles(q: np.ndarray, continuous: Sequence[int] = ()) -> np.ndarray:
    """A run's joint angles [rad], (N, n), from its configurations q, (N, nq): q itself with
    no continuous joint; else atan2(sin, cos) at each continuous joint (``continuous``: their
    joint indices, ``meta["continuous_joints"]``), whose two columns (cos, sin) follow the
    columns of the joints before it, in joint order (Pinocchio's ``idx_q``), unwrapped along
    the rows (from (-pi, pi] at the first, on past +-pi as the joint turns)."""
    if not continuous:
        return q
    n = q.shape[1] - len(continuous)
    turns = np.zeros(n, dtype=bool)
    turns[list(continuous)] = True
    first = np.arange(n) + np.concatenate([[0], np.cumsum(turns)[:-1]])
    out = q[:, first]  # a copy (fancy indexing)
    out[:, turns] = np.unwrap(np.arctan2(q[:, first[turns] + 1], q[:, first[turns]]), axis=0)
    return out


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two arrays are the same shape, type and bytes (NaNs included)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def grid(rows: int, period: float, t0: float = 0.0) -> np.ndarray:
    """The control instants t0 + k Ts, k = 0 .. rows-1 [s] (make_reference's for t0 = 0)."""
    t = np.arange(rows) * period
    return t if t0 == 0.0 else t0 + t


def arm_of_run(meta: Mapping[str, Any], urdf_text: str | None = None) -> Arm:
    """The arm a run used, without visuals: from ``meta["urdf"]`` if that file still holds
    ``urdf_text`` (or no copy is given), else from the copy.

    Raises:
        RunFileError: the URDF is gone (or changed) and the run carries no copy, or the arm
            no longer loads.
    """
    path = Path(str(meta.get("urdf", "")))
    try:
        current = path.read_text(encoding="utf-8") if path.is_file() else None
    except (OSError, UnicodeDecodeError):
        current = None
    if current is not None and (urdf_text is None or current == urdf_text):
        return arm_from_meta(dict(meta), with_visuals=False)
    if urdf_text is None:
        raise RunFileError(
            f"the run's URDF {str(path)!r} is gone and the file carries no copy of it; "
            "restore it or re-run the simulation"
        )
    with tempfile.TemporaryDirectory(prefix="fttpnn-urdf-") as folder:
        copy = Path(folder) / (path.name or "arm.urdf")
        copy.write_text(urdf_text, encoding="utf-8")
        return arm_from_meta({**meta, "urdf": str(copy)}, with_visuals=False)


class LazyArrays(Mapping[str, np.ndarray]):
    """A run's arrays, some held (``stored``) and some made on first read and kept: the
    mapping :class:`DeferredArrays` and :class:`RunArrays` share. Its keys never change
    (made ones go to ``_cache``), so a caller may read each while iterating them.

    A subclass names its lazy arrays (:meth:`_lazy`), makes one on first read (:meth:`_make`,
    which may make others with it) and gives one's shape without making it (:meth:`_shape`).
    """

    stored: dict[str, np.ndarray]
    _cache: dict[str, np.ndarray]

    def _lazy(self) -> Collection[str]:
        raise NotImplementedError

    def _make(self, name: str) -> Mapping[str, np.ndarray]:
        raise NotImplementedError

    def _shape(self, name: str) -> tuple[int, ...]:
        raise NotImplementedError

    def __contains__(self, name: object) -> bool:
        return name in self.stored or name in self._lazy()

    def __iter__(self) -> Iterator[str]:
        yield from self.stored
        yield from (name for name in self._lazy() if name not in self.stored)

    def __len__(self) -> int:
        return len(self.stored) + sum(1 for name in self._lazy() if name not in self.stored)

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.stored:
            return self.stored[name]
        if name not in self._lazy():
            raise KeyError(name)
        if name not in self._cache:
            self._cache.update(self._make(name))
        return self._cache[name]

    def shapes(self) -> dict[str, Any]:
        """name -> array, or for one not made yet its :class:`ArrayHeader` (its shape,
        without computing it)."""
        out: dict[str, Any] = dict(self.stored)
        for name in self._lazy():
            if name in self._cache:
                out[name] = self._cache[name]
            elif name not in out:
                out[name] = ArrayHeader(self._shape(name), np.dtype(float))
        return out


class DeferredArrays(LazyArrays):
    """A run's arrays made in this process, some of them only when first read (then kept).

    An unsaved run's eps where the controller has none of its own: the funnel's
    transformation (17) of its e, which no summary reads and a file leaves out (1.2 ms a 1 s
    PID run, a tan of every e). Read, it is what :func:`~fttpnn_pin.sim.recorder.
    error_arrays` makes at once, to the bit (the same call on the same arrays).

    Args:
        made: the arrays made.
        deferred: name -> (its shape, the call that makes it), for names not in ``made``.
    """

    def __init__(
        self,
        made: Mapping[str, np.ndarray],
        deferred: Mapping[str, tuple[tuple[int, ...], Callable[[], np.ndarray]]],
    ) -> None:
        self.stored = dict(made)
        self.deferred = {k: v for k, v in deferred.items() if k not in self.stored}
        self._cache = {}

    def _lazy(self) -> Collection[str]:
        return self.deferred.keys()

    def _make(self, name: str) -> Mapping[str, np.ndarray]:
        return {name: self.deferred[name][1]()}

    def _shape(self, name: str) -> tuple[int, ...]:
        return tuple(self.deferred[name][0])


class RunArrays(LazyArrays):
    """A run's arrays, the left-out ones rebuilt on first access and kept.

    Args:
        stored: the arrays the file holds (those with one row per instant already cut to
            ``index``'s rows).
        derived: the names left out (a subset of :data:`DERIVABLE`).
        meta: the run's meta (scenario, urdf, control_period, m).
        info: the file's own entries (``meta["run_file"]``: rows, t0, orientation, urdf).
        index: the rows of the full grid this mapping holds (None: all of them).
    """

    def __init__(
        self,
        stored: Mapping[str, np.ndarray],
        derived: tuple[str, ...],
        meta: Mapping[str, Any],
        info: Mapping[str, Any],
        index: np.ndarray | None = None,
    ) -> None:
        self.stored = dict(stored)
        self.derived = tuple(derived)
        self.meta = meta
        self.info = info
        self.index = index
        self._cache = {}
        self._arm: Arm | None = None
        self._ref: tuple[dict[str, np.ndarray], np.ndarray, Funnel] | None = None

    @property
    def rows(self) -> int:
        """Rows this mapping holds."""
        full = int(self.info["rows"])
        return full if self.index is None else int(self.index.size)

    def _lazy(self) -> Collection[str]:
        return self.derived

    def _shape(self, name: str) -> tuple[int, ...]:
        if name == "t":
            return (self.rows,)
        if name == "tau_cmd":
            return (self.rows, *(np.shape(self.stored["dq"])[1:] if "dq" in self.stored else ()))
        return (self.rows, int(self.meta.get("m", 0)))

    def at(self, rows: slice | np.ndarray) -> RunArrays:
        """The same arrays at the rows ``rows`` (a slice, or increasing row indices); those
        rebuilt so far are cut, not recomputed."""
        full = np.arange(int(self.info["rows"])) if self.index is None else self.index
        cut = {name: _cut(name, value, rows) for name, value in self.stored.items()}
        out = RunArrays(cut, self.derived, self.meta, self.info, full[rows])
        out._cache = {name: value[rows] for name, value in self._cache.items()}
        out._arm = self._arm
        if self._ref is not None:
            arrays, beta, funnel = self._ref
            out._ref = ({name: value[rows] for name, value in arrays.items()}, beta[rows], funnel)
        return out

    # -- the rebuilding ------------------------------------------------------------------

    def _pick(self, full: np.ndarray) -> np.ndarray:
        return full if self.index is None else full[self.index]

    def arm(self) -> Arm:
        """The run's arm (loaded once)."""
        if self._arm is None:
            urdf = self.info.get("urdf_text")
            self._arm = arm_of_run(self.meta, urdf if isinstance(urdf, str) else None)
        return self._arm

    def _reference(self) -> tuple[dict[str, np.ndarray], np.ndarray, Funnel]:
        """(xd, dxd and the bounds; beta per coordinate; the funnel) at this mapping's rows."""
        if self._ref is not None:
            return self._ref
        try:
            scenario = scenario_from_dict(dict(self.meta["scenario"]))
        except (ConfigError, KeyError, TypeError, ValueError) as exc:
            raise RunFileError(
                f"the run's meta.scenario no longer builds a scenario ({exc}); its reference "
                "cannot be rebuilt: re-run the simulation"
            ) from None
        funnel = Funnel(scenario.funnel)
        orientation = self.info.get("orientation")
        held = None if orientation is None else np.asarray(orientation, dtype=float)
        ref = make_reference(scenario, funnel, held)
        if ref.t.size != int(self.info["rows"]):
            raise RunFileError(
                f"the run's scenario makes {ref.t.size} instants, its file holds "
                f"{self.info['rows']}; the file is damaged: re-run the simulation"
            )
        beta, _rate = ref.axes()
        arrays = {k: self._pick(v) for k, v in reference_arrays(ref, funnel, beta).items()}
        self._ref = (arrays, self._pick(beta), funnel)
        return self._ref

    def _make(self, name: str) -> dict[str, np.ndarray]:
        """The group of arrays ``name`` is rebuilt with (all of them kept)."""
        if name == "t":
            t0 = float(self.info.get("t0", 0.0))
            period = float(self.meta["control_period"])
            return {"t": self._pick(grid(int(self.info["rows"]), period, t0))}
        if name == "tau_cmd":
            return {"tau_cmd": self["tau"]}
        try:
            if name in ("x", "dx"):
                return self._kinematics(name)
            arrays, beta, funnel = self._reference()
            if name in arrays:
                return {k: v for k, v in arrays.items() if k in self.derived}
            stored_e = None if "e" in self.derived else self["e"]  # eps alone: stored e's

            def error(xd: np.ndarray, x: np.ndarray) -> np.ndarray:
                return self.arm().task_error(xd, x) if stored_e is None else stored_e

            made = error_arrays(arrays["xd"], self["x"], beta, funnel, error)
            return {k: v for k, v in made.items() if k in self.derived}
        except RunFileError:
            raise
        except FttpnnError as exc:
            raise RunFileError(f"the run's {name} cannot be rebuilt: {exc}") from None

    def _kinematics(self, name: str) -> dict[str, np.ndarray]:
        """x alone by :meth:`Arm.tip_coordinates <fttpnn_pin.model.arm.Arm.tip_coordinates>`
        (Pinocchio's forward kinematics: the same bits as the loop's ``Arm.kinematics`` x, at
        a quarter of its cost, 4 against 16 us a row); dx by ``Arm.kinematics`` itself (x too,
        from the same pass, when it is still to be built)."""
        arm = self.arm()
        q, dq = self["q"], self["dq"]
        if arm.nq != q.shape[1] or arm.n != dq.shape[1] or arm.m != int(self.meta.get("m", arm.m)):
            raise RunFileError(
                f"the run's arm now has {arm.n} joints and {arm.m} task coordinates, its file "
                f"{dq.shape[1]} and {self.meta.get('m')}"
                + ("" if arm.nq == q.shape[1] else f" (q {q.shape[1]} wide, the arm's {arm.nq})")
                + "; restore its URDF or re-run it"
            )
        data = arm.new_data()
        x = np.empty((q.shape[0], arm.m))
        if name == "x":
            for k in range(q.shape[0]):
                x[k] = arm.tip_coordinates(data, q[k])
            return {"x": x}
        dx = np.empty((q.shape[0], arm.m))
        for k in range(q.shape[0]):  # the Python loop's computation, row by row
            x[k], dx[k], _jac, _jdot = arm.kinematics(data, q[k], dq[k])
        made = {"dx": dx}
        if "x" in self.derived and "x" not in self._cache:
            made["x"] = x
        return made


def _cut(name: str, value: np.ndarray, rows: slice | np.ndarray) -> np.ndarray:
    """The rows ``rows`` of a per-instant array; the model log's arrays whole."""
    return value[rows] if name in ROW_ARRAYS else value

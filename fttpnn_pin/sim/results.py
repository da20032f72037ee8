"""A simulation run: its arrays and metadata, saved as ``run.npz`` + ``summary.json``.

The arrays of a run (:class:`Run`; one row per control instant t_k = t0 + k Ts, k = 0 .. N-1,
t0 = 0):

- ``t`` (N,) [s]; ``q`` (N, nq), ``dq`` (N, n) the true joint state at t_k [rad, rad/s]:
  q is Pinocchio's configuration, each joint's angle, and for a continuous joint (a URDF
  ``type="continuous"``) its (cos, sin), two columns where a revolute joint has one, in
  joint order (``meta["nq"]`` and ``meta["continuous_joints"]``, their joint indices, are
  written only for such an arm: elsewhere nq = n and q is the angles; :attr:`Run.joint_angles`
  gives the angles, (N, n), either way);
  ``tau`` (N, n) the joint torque the plant received [N m], held over [t_k, t_k + Ts)
  (zero-order hold), after the actuator chain (rate limit, saturation, speed-torque envelope,
  lag: docs/robustness.md); ``tau_cmd`` (N, n) the controller's command (the same as
  ``tau`` without an ``[actuator]`` stage); ``tau_ext``
  (N, n) the external disturbance torque held with it, when ``[disturbance]`` is on;
- ``x``, ``dx``, ``xd``, ``dxd``, ``e`` (N, m) tip and desired position/velocity [m, m/s],
  e = xd - x (a pose task's last three columns: the orientation as log3(R) [rad], the
  angular velocity [rad/s], and e = log3(R_d R^T)); ``bound_lo``, ``bound_hi`` (N, m) the
  scenario's funnel on e at t_k (13);
- ``eps`` (N, m) transformed error (17), NaN where e is outside the funnel;
- ``t_model`` (K,) [s] and, every ``model_log_period``: ``Hx_true``, ``Cx_true`` (K, m, m),
  ``gx_true`` (K, m) from Pinocchio; ``Hx_hat``, ``Cx_hat``, ``gx_hat`` the networks'
  estimates (FTTP-NN runs only); for a redundant arm (n > m), ``nullspace_drift`` (K,)
  [rad], |(I - J^+ J)(q - q_p)| at the true q: how far the joints have moved from the
  posture q_p along the directions the task leaves free;
- ``meta``: a JSON string (controller, control_period, plant_substeps, plant_integrator,
  urdf, tip_frame, gravity, workspace_rows, scenario, version, engine, mode, actuator,
  joint_limits, ...).

The file, layout v2 (:data:`FORMAT`; :meth:`Run.save`): an npz (``np.load(...,
allow_pickle=False)`` reads it) of uncompressed (``ZIP_STORED``) ``.npy`` members with fixed
dates (the same run gives the same bytes), every array float64 (:func:`load_run` refuses any
other type but float64's other byte order, which it converts exactly). It keeps q, dq, tau,
tau_cmd only where it is not tau, tau_ext, eps only where it is the controller's own (not
the funnel's transformation of the rebuilt e: FTTP-NN's from the measured state), the model
log and meta; the meta's ``run_file`` entry (:data:`RUN_FILE_KEY`, taken off on load) says
``format`` (2), ``rows`` (N), ``t0`` [s] (0: every reference starts there), ``derived`` (the
arrays left out), a pose task's held orientation ``orientation`` [rad] and ``urdf_text``,
the URDF the run used. The arrays left out are rebuilt on first access by the functions the
run used (:mod:`fttpnn_pin.sim.derive`: the grid, ``Arm.kinematics`` row by row,
``make_reference``, the task error, the funnel), to the bit; the compiled engine's dx
(Eigen's J dq) differs from the rebuilt one (numpy's) by about 1e-15 m/s. :func:`load_run`
also reads layout 1 (every array stored, deflated; no ``run_file`` entry) as stored.

Re-integrating ``tau[k]`` (+ ``tau_ext[k]``) from ``(q[k], dq[k])`` over one period with RK4
on ``pinocchio.aba`` (``plant_substeps`` steps, each stage's q moved by ``pin.integrate(model,
q, h v)``, which is q + h v on revolute joints; joint torque ``tau[k] - d * dq`` at each
stage when ``meta["plant_joint_damping"]`` lists a URDF damping d; the plant's model is the
URDF's (``run_file.urdf_text``, or ``meta["urdf"]``; reduced to ``meta["scenario"]["arm"]
["joints"]`` with the others locked at ``locked_q`` when it names joints) with
``meta["scenario"]["plant"]``'s mass scale and centre-of-mass shifts when
``meta["plant_model_error"]``, :func:`fttpnn_pin.sim.real_arm.plant_model`, with
``meta["actuator"]["armature"]`` as its ``model.armature`` and, when ``meta["actuator"]``
lists them, ``- viscous * dq - friction * tanh(dq / friction_velocity)`` added to each
stage's torque after the damping; from
``meta["plant_payload"]["time"]`` on, that model with the point mass added at the tip frame)
lands on ``(q[k+1], dq[k+1])`` (sampled mode); docs/controller.md, "The run file", has the
dozen lines of numpy and Pinocchio that do it.
"""

from __future__ import annotations

import json
import math
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigError, RunFileError
from ..files import atomic_write, atomic_write_text, json_safe, json_text
from ..scenario.core import SECTIONS, scenario_from_dict
from ..values import MAX_DEPTH, check_depth, normalise, type_hints
from .derive import (
    DERIVABLE,
    ROW_ARRAYS,
    TASK_DERIVED,
    ArrayHeader,
    LazyArrays,
    RunArrays,
    grid,
    joint_angles,
    same_bits,
)
from .setup import available_memory

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .metrics import RunSummary

__all__ = [
    "FORMAT",
    "MAX_MEMBERS",
    "REQUIRED_ARRAYS",
    "RUN_FILE_KEY",
    "ArrayHeader",
    "Run",
    "check_headers",
    "check_layout",
    "check_meta",
    "load_run",
    "read_npz_headers",
]

REQUIRED_ARRAYS: tuple[str, ...] = (
    "t",
    "q",
    "dq",
    "tau",
    "x",
    "dx",
    "xd",
    "dxd",
    "e",
    "bound_lo",
    "bound_hi",
    "eps",
)


FORMAT = 2
"""The run-file layout :meth:`Run.save` writes (1: every array stored, zlib; 2: this module's)."""
RUN_FILE_KEY = "run_file"
"""The entry of a v2 file's meta JSON that describes the file, not the run (taken off on load)."""


@dataclass(frozen=True, eq=False)
class Run:
    """The recorded arrays and metadata of one closed-loop simulation.

    Arrays are reachable as attributes (``run.t``, ``run.e``) or by key (``run["e"]``); a
    run loaded from a v2 file rebuilds the ones it left out on first access
    (:class:`~fttpnn_pin.sim.derive.RunArrays`).

    Attributes:
        arrays: name -> array, see the module docstring for names, shapes and units.
        meta: JSON-serialisable metadata.
        wall_time: wall-clock time the simulation took [s] (not saved: it would make the
            same run's files differ).
        derived: names of arrays that are what the meta and the kept arrays rebuild
            (:mod:`fttpnn_pin.sim.derive`), so :meth:`save` leaves them out: set by
            :func:`~fttpnn_pin.sim.finish.finish` and by loading a v2 file; () keeps every array.
        own_meta: the package wrote ``meta`` itself from a validated scenario
            (:func:`~fttpnn_pin.sim.finish.finish`), so the forms :func:`check_meta` checks
            are not checked again (0.5 ms a run of a study); the arrays' layout still is.
    """

    arrays: Mapping[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)
    wall_time: float | None = field(default=None, compare=False)
    derived: tuple[str, ...] = field(default=(), compare=False)
    own_meta: bool = field(default=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        arrays = self.arrays
        shapes = arrays.shapes() if isinstance(arrays, LazyArrays) else arrays
        check_layout(shapes, self.meta, meta_forms=not self.own_meta)
        unknown = sorted(set(self.derived) - set(TASK_DERIVED))
        if unknown:
            raise RunFileError(f"Run.derived names {unknown}, which are not rebuilt from a run")

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    def __contains__(self, name: str) -> bool:
        return name in self.arrays

    @property
    def controller(self) -> str:
        """Name of the controller that produced the run."""
        return str(self.meta.get("controller", "?"))

    @property
    def urdf_text(self) -> str | None:
        """The URDF the run used, as its v2 file carries it (``run_file.urdf_text``); None
        when it carries none (a layout-1 file, a run made in this process)."""
        arrays = self.arrays
        text = arrays.info.get("urdf_text") if isinstance(arrays, RunArrays) else None
        return text if isinstance(text, str) else None

    @property
    def control_period(self) -> float:
        """Control period Ts [s]."""
        return float(self.meta["control_period"])

    @property
    def joint_angles(self) -> np.ndarray:
        """The joint angles [rad], (N, n): ``q`` itself on an arm of revolute joints, and
        atan2(sin, cos) of a continuous joint's (cos, sin) (``meta["continuous_joints"]``),
        unwrapped along the run (:func:`~fttpnn_pin.sim.derive.joint_angles`)."""
        return joint_angles(self["q"], self.meta.get("continuous_joints") or ())

    def every(self, k: int) -> Run:
        """The run at every k-th control instant, for drawing.

        Rows 0, k, 2k, ... of every per-instant array (t, q, dq, the torques, x, ..., eps);
        the model log (``t_model``, H_x, C_x, g_x, ``nullspace_drift``) is kept whole. A run
        loaded from a v2 file rebuilds its left-out arrays for those rows only (at k = 20, a
        twentieth of the kinematics; the reference is built whole and cut). The meta gains
        ``"every": k``; metrics want the full run, and :meth:`save` refuses a cut one.

        Args:
            k: the stride, >= 1 (1: this run).

        Raises:
            ValueError: k < 1.
        """
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ValueError(f"Run.every needs a whole stride k >= 1, not {k!r}")
        if k == 1:
            return self
        meta = {**self.meta, "every": k * int(self.meta.get("every", 1))}
        return self._cut(slice(None, None, k), meta)

    def at_rows(self, rows: np.ndarray) -> Run:
        """The run at the control instants ``rows``, for drawing (as :meth:`every`, at chosen
        rows: a figure keeps a transient whole and each stretch's extremes).

        A v2 run rebuilds its left-out arrays for those rows only. The meta gains
        ``"drawn_rows"``: the number kept; :meth:`save` refuses the result.

        Args:
            rows: increasing row indices, each in 0 .. N-1.

        Raises:
            ValueError: rows that are not increasing indices of this run.
        """
        rows = np.asarray(rows)
        count = int(np.shape(self.arrays["dq"])[0])
        if rows.ndim != 1 or rows.dtype.kind not in "iu" or (rows.size and (
                rows[0] < 0 or rows[-1] >= count or np.any(np.diff(rows) <= 0))):  # fmt: skip
            raise ValueError(f"Run.at_rows needs increasing row indices in 0 .. {count - 1}")
        if rows.size == count:
            return self
        return self._cut(rows, {**self.meta, "drawn_rows": int(rows.size)})

    def _cut(self, rows: slice | np.ndarray, meta: dict[str, Any]) -> Run:
        arrays = self.arrays
        if isinstance(arrays, RunArrays):
            return Run(arrays.at(rows), meta, self.wall_time)
        cut = {name: v[rows] if name in ROW_ARRAYS else v for name, v in arrays.items()}
        return Run(cut, meta, self.wall_time)

    def summary(self) -> RunSummary:
        """The metrics of :func:`fttpnn_pin.sim.metrics.summarize` (as ``summary.json`` holds)."""
        from .metrics import summarize

        return summarize(self)

    def plot(self, kind: str = "axis", axis: int = 0) -> Figure:
        """A Matplotlib Figure of this run: :func:`fttpnn_pin.viz.plot_run` (nothing is shown).

        Args:
            kind: ``path``, ``axis``, ``torque``, ``estimates`` or ``errors``.
            axis: workspace coordinate for ``kind="axis"``.
        """
        from ..viz.run_plot import plot_run

        return plot_run(self, kind, axis)

    def save(self, directory: str | Path, summary: Mapping[str, Any] | None = None) -> Path:
        """Write ``run.npz`` (layout v2, uncompressed) and ``summary.json`` if given.

        The arrays the run's meta rebuilds (:attr:`derived`, ``t`` on its grid, ``tau_cmd``
        equal to ``tau``) are left out. Files are written to a temporary name and renamed,
        so a failure leaves no half-written file behind. The bytes depend only on the
        run's content.

        Returns:
            the path of ``run.npz``.

        Raises:
            RunFileError: a run cut by :meth:`every` or :meth:`at_rows` (save the full run).
        """
        if "every" in self.meta or "drawn_rows" in self.meta:
            held = (f"every {self.meta['every']}th instant (Run.every)" if "every" in self.meta
                    else f"{self.meta['drawn_rows']} of its instants (Run.at_rows)")  # fmt: skip
            raise RunFileError(f"this run holds {held}, for drawing; save the full run")
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        npz = out / "run.npz"
        stored, info = _file_content(self)
        payload = {k: np.ascontiguousarray(v) for k, v in sorted(stored.items())}
        payload["meta"] = np.array(
            json.dumps(
                json_safe({**self.meta, RUN_FILE_KEY: info}), sort_keys=True, allow_nan=False
            )
        )
        atomic_write(npz, lambda fh: _write_npz(fh, payload))
        if summary is not None:
            atomic_write_text(out / "summary.json", json_text(summary))
        return npz


def _file_content(run: Run) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays a v2 file keeps, and its ``run_file`` entry (what it left out and what
    rebuilding that needs: the rows, the grid's start, a pose's held orientation, the URDF)."""
    arrays, meta = run.arrays, run.meta
    if isinstance(arrays, RunArrays):  # loaded from a v2 file: what it kept, nothing rebuilt
        stored, left = dict(arrays.stored), set(arrays.derived)
        info = {k: v for k, v in arrays.info.items() if k not in ("format", "derived")}
    else:
        stored = dict(arrays)
        left = {name for name in run.derived if stored.pop(name, None) is not None}
        info = {"rows": int(np.shape(arrays["t"])[0])}
        if left:
            if meta.get("task") == "pose" and "xd" in left:
                info["orientation"] = [float(v) for v in np.asarray(arrays["xd"])[0, 3:]]
            text = _urdf_text(meta.get("urdf"))
            if text is not None:
                info["urdf_text"] = text
    rows = int(info["rows"])
    period = meta.get("control_period")
    if "t" in stored and isinstance(period, float) and same_bits(stored["t"], grid(rows, period)):
        del stored["t"]
        left.add("t")
        info["t0"] = 0.0
    if "tau_cmd" in stored and same_bits(stored["tau_cmd"], stored["tau"]):
        del stored["tau_cmd"]
        left.add("tau_cmd")
    info.update(format=FORMAT, derived=sorted(left))
    return stored, info


def _urdf_text(urdf: Any) -> str | None:
    """The run's URDF, to carry in its file (None when it cannot be read)."""
    try:
        return Path(str(urdf)).read_text(encoding="utf-8") if urdf else None
    except (OSError, UnicodeDecodeError):
        return None


_JOINT_ARRAYS = ("q", "dq", "tau")
_TASK_ARRAYS = ("x", "dx", "xd", "dxd", "e", "bound_lo", "bound_hi", "eps")
_MODEL_ARRAYS = {"Hx": 2, "Cx": 2, "gx": 1}  # name -> trailing dimensions of size m


def check_layout(arrays: Mapping[str, Any], meta: Any, meta_forms: bool = True) -> None:
    """Refuse run arrays and meta that are not a run's: every shape is checked against ``t``.

    ``arrays`` may hold arrays or :class:`ArrayHeader` s (anything with a ``shape``): the
    shapes are checked alike, the values (``t`` runs forwards) only of arrays. Without
    ``meta_forms``, the meta's entries are not checked one by one (:func:`check_meta`): for
    a meta the package wrote itself.

    Raises:
        RunFileError: naming the first array (or meta entry) that does not fit, and its shape.
    """
    if not isinstance(meta, dict):
        raise RunFileError(f"the run's meta is {type(meta).__name__}, not an object; re-run it")
    missing = [k for k in REQUIRED_ARRAYS if k not in arrays]
    if missing:
        raise RunFileError(f"run is missing arrays {missing}")
    t_shape = np.shape(arrays["t"])
    if len(t_shape) != 1 or t_shape[0] == 0:
        raise RunFileError(f"the run's t has shape {t_shape}; it needs one or more instants")
    rows = t_shape[0]

    def bad(name: str, want: str) -> RunFileError:
        return RunFileError(
            f"the run's {name} has shape {np.shape(arrays[name])}, expected {want} "
            f"(t has {rows} instants); the file is damaged: re-run the simulation"
        )

    joints = np.shape(arrays["dq"])[1:] if np.ndim(arrays["dq"]) == 2 else None
    task = np.shape(arrays["x"])[1:] if np.ndim(arrays["x"]) == 2 else None
    optional = tuple(k for k in ("tau_cmd", "tau_ext") if k in arrays)
    # q is Pinocchio's configuration: n wide, or meta.nq with continuous joints (cos, sin)
    nq = meta.get("nq") if "nq" in meta else None
    if nq is not None and not (isinstance(nq, int) and not isinstance(nq, bool) and nq > 0):
        raise RunFileError(f"the run's meta nq = {nq!r} is not a count of coordinates; re-run it")
    config = joints if nq is None or joints is None else (nq,)
    turning = meta.get("continuous_joints") or []
    n = joints[0] if joints else 0
    if (nq is not None or turning) and not (
        isinstance(turning, list)
        and all(isinstance(j, int) and not isinstance(j, bool) and 0 <= j < n for j in turning)
        and len(set(turning)) == len(turning) == (nq or n) - n
    ):
        raise RunFileError(
            f"the run's meta continuous_joints = {turning!r} does not fit its nq = {nq!r} and "
            f"{n} joints; the file is damaged: re-run the simulation"
        )
    for names, width, label in (
        (("q",), config, "n" if nq is None else "nq"),
        ((*_JOINT_ARRAYS[1:], *optional), joints, "n"),
        (_TASK_ARRAYS, task, "m"),
    ):
        for name in names:
            shape = np.shape(arrays[name])
            if width is None or len(shape) != 2 or shape[0] != rows or shape[1:] != width:
                raise bad(name, f"({rows}, {label})")
    if "t_model" in arrays:
        k = np.shape(arrays["t_model"])
        m = task[0] if task else 0
        if len(k) != 1:
            raise bad("t_model", "(K,)")
        for name, dims in _MODEL_ARRAYS.items():
            for kind in ("true", "hat"):
                key = f"{name}_{kind}"
                if key in arrays and np.shape(arrays[key]) != (k[0], *([m] * dims)):
                    raise bad(key, f"({k[0]}{', m' * dims})")
        if "nullspace_drift" in arrays and np.shape(arrays["nullspace_drift"]) != k:
            raise bad("nullspace_drift", f"({k[0]},)")
    if "controller" in meta and not isinstance(meta["controller"], str):
        raise RunFileError(f"the run's meta controller = {meta['controller']!r} is not a name")
    period = meta.get("control_period", 1.0)
    if not (_finite(period) and period > 0):
        raise RunFileError(f"the run's meta control_period = {period!r} is not a period [s]")
    if meta_forms:
        check_meta(meta)
    times = {k: arrays[k] for k in ("t", "t_model") if k in arrays}
    _check_times({k: v for k, v in times.items() if not isinstance(v, ArrayHeader)})


def _finite(value: Any) -> bool:
    """Whether ``value`` is a finite real number of JSON's (an int too large for a float,
    or NaN and infinities, which Python's json reads, are not)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _check_times(arrays: Mapping[str, Any]) -> None:
    """t (and t_model) must be finite and run forwards: every plot and metric assumes it
    (headers have shapes, not yet values: those are checked once loaded)."""
    for name in ("t", "t_model"):
        if name not in arrays:
            continue
        values = np.asarray(arrays[name])
        if values.dtype.kind not in "fiu" or not np.all(np.isfinite(values)):
            raise RunFileError(
                f"the run's {name} holds values that are not finite times; the file is damaged: "
                "re-run the simulation"
            )
        steps = np.diff(values)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0))
            raise RunFileError(
                f"the run's {name} does not run forwards ({name}[{k + 1}] = "
                f"{float(values[k + 1]):.6g} s after {float(values[k]):.6g} s); the file is "
                "damaged: re-run the simulation"
            )


_LIMITS = tuple[float | None, ...]  # a limit per joint, None where there is none
_META_FORMS: dict[str, Any] = {
    "controller": str, "control_period": float, "plant_substeps": int, "plant_integrator": str,
    "plant_joint_damping": tuple[float, ...], "model_log_period": float, "urdf": str,
    "tip_frame": str, "gravity": tuple[float, ...], "workspace_rows": tuple[int, ...], "task": str,
    "nullspace_posture": tuple[float, ...], "locked_joints": tuple[str, ...],
    "n": int, "nq": int, "m": int, "duration": float, "version": str, "engine": str, "mode": str,
    "plant_model_error": bool, "continuous_joints": tuple[int, ...],
}  # fmt: skip
"""What each top-level entry of a run's meta must be when present (the forms of values.py)."""
_META_TABLES: dict[str, Any] = {"actuator": _LIMITS | None, "joint_limits": _LIMITS,
                                "plant_payload": float}  # fmt: skip
"""Entries of meta that are tables (or null), and what each of their values must be."""
_META_TABLE_KEYS: dict[str, dict[str, Any]] = {
    "actuator": {"bandwidth": float | None, "friction_velocity": float | None},
}
"""Keys of those tables whose values have another form than the table's own."""


def check_meta(meta: Mapping[str, Any]) -> None:
    """Refuse a run's meta whose entries have the wrong form (a string where a number belongs).

    Checks each entry present of :data:`_META_FORMS` and :data:`_META_TABLES`, and each key of
    the saved scenario's sections against the section's own type hints (form only: the
    ranges were the run's business). Entries not known here are left alone.

    Raises:
        RunFileError: naming the meta key (``meta.gravity``, ``meta.scenario.funnel.T``).
    """
    checks: list[tuple[Any, Any, str]] = [
        (hint, meta[key], f"meta.{key}") for key, hint in _META_FORMS.items() if key in meta
    ]
    for key, hint in _META_TABLES.items():
        table = meta.get(key)
        if table is None:
            continue
        if not isinstance(table, dict):
            raise RunFileError(f"the run's meta.{key} is not a table; the file is damaged")
        forms = _META_TABLE_KEYS.get(key, {})
        checks += [(forms.get(k, hint), v, f"meta.{key}.{k}") for k, v in table.items()]
    scenario = meta.get("scenario", {})
    if not isinstance(scenario, dict):
        raise RunFileError("the run's meta.scenario is not a table; the file is damaged")
    for section, cls in SECTIONS.items():
        table = scenario.get(section)
        if table is None:
            continue
        if not isinstance(table, dict):
            raise RunFileError(
                f"the run's meta.scenario.{section} is not a table; the file is damaged"
            )
        hints = type_hints(cls)
        checks += [
            (hints[k], v, f"meta.scenario.{section}.{k}") for k, v in table.items() if k in hints
        ]
    for hint, value, key in checks:
        try:
            normalise(hint, value, key)
        except ConfigError as exc:
            raise RunFileError(
                f"the run's {exc}; the file is damaged: re-run the simulation"
            ) from None


MAX_MEMBERS = 256
"""Most ``.npy`` members a run file may hold (a run has about twenty)."""
_MEMORY_SHARE = 0.5
"""A run file's arrays may take at most this share of the memory available [-]."""


def read_npz_headers(path: Path) -> dict[str, ArrayHeader]:
    """Every ``.npy`` member's header of an npz file, read without decompressing its data.

    Any loader of run files calls this first, then :func:`check_headers`: a 2.5 MB file can
    hold a 1 GB array of zeros, and np.load decompresses a member whole before its shape can
    be seen.

    Returns:
        member name (without ``.npy``) -> its header.

    Raises:
        RunFileError: not a zip, too many members, a member that is not ``.npy`` format 1 or
            2, or a header that does not parse.
    """
    try:
        with zipfile.ZipFile(path) as zf:
            names = [n for n in zf.namelist() if n.endswith(".npy")]
            if len(names) > MAX_MEMBERS:
                raise RunFileError(
                    f"{path} holds {len(names):,} arrays, more than a run's {MAX_MEMBERS}; "
                    "it was not written by fttpnn-pin"
                )
            headers = {}
            for name in names:
                with zf.open(name) as member:
                    version = np.lib.format.read_magic(member)
                    if version == (1, 0):
                        shape, _fortran, dtype = np.lib.format.read_array_header_1_0(member)
                    elif version == (2, 0):
                        shape, _fortran, dtype = np.lib.format.read_array_header_2_0(member)
                    else:
                        raise ValueError(f"npy format {version}")
                headers[name[: -len(".npy")]] = ArrayHeader(tuple(shape), dtype)
    except RunFileError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, RuntimeError) as exc:
        raise RunFileError(
            f"{path} is not a readable run file ({type(exc).__name__}); re-run the simulation"
        ) from None
    return headers


def check_headers(
    headers: Mapping[str, ArrayHeader],
    memory: int | None = None,
    derived: Mapping[str, ArrayHeader] | None = None,
    meta: Mapping[str, Any] | None = None,
) -> None:
    """Refuse, before any data is read, headers that are not a run's or would not fit in memory.

    Args:
        headers: from :func:`read_npz_headers`.
        memory: bytes available (default: the machine's, now); None or unknown skips that bound.
        derived: the shapes of the arrays a v2 file left out (:func:`load_run` makes them
            from its meta); they count against memory and complete the layout. None checks
            the members only (their types and memory, not the layout).
        meta: the run's meta, for q's width (``nq``, ``continuous_joints``: an arm with
            continuous joints); None for q as wide as dq.

    Raises:
        RunFileError: a ``meta`` that is not one string, an array that is not float64 (of
            either byte order: :func:`load_run` converts a big-endian one, exactly), a shape
            that does not fit ``t`` (:func:`check_layout`'s rules), or arrays larger than half
            the memory available.
    """
    member = headers.get("meta")
    if member is None:
        raise RunFileError("no 'meta' entry; it was not written by fttpnn-pin")
    if member.dtype.kind != "U" or member.shape != ():
        raise RunFileError(
            f"its meta is {member.dtype} of shape {member.shape}, not one JSON string"
        )
    for name, header in headers.items():
        if name == "meta":
            continue
        if header.dtype.hasobject or header.dtype.kind not in "fiub":
            raise RunFileError(
                f"the run's {name} holds {header.dtype}, not real numbers; re-run the simulation"
            )
        if header.dtype.kind != "f" or header.dtype.itemsize != 8:
            # fttpnn-pin writes float64 only: float16/32 values were rounded by whoever wrote
            # them, a long double does not reach Pinocchio (it takes doubles), integers and
            # booleans are not a run's; only float64's other byte order converts exactly.
            raise RunFileError(
                f"the run's {name} holds {header.dtype.name} ({header.dtype.str}), not the "
                "float64 fttpnn-pin writes; store it as float64 (numpy .astype('<f8')) or "
                "re-run the simulation"
            )
    have = available_memory() if memory is None else memory
    extra = {} if derived is None else derived
    need = sum(h.nbytes for h in headers.values()) + sum(h.nbytes for h in extra.values())
    if have is not None and need > _MEMORY_SHARE * have:
        raise RunFileError(
            f"its arrays claim {need / 2**30:.3g} GiB, more than half the {have / 2**30:.3g} GiB "
            "available; the file is damaged or not a run: re-run the simulation"
        )
    if derived is not None:
        widths = {k: v for k, v in (meta or {}).items() if k in ("nq", "continuous_joints")}
        check_layout({**{k: v for k, v in headers.items() if k != "meta"}, **derived}, widths)


def _write_npz(handle: IO[bytes], payload: Mapping[str, np.ndarray]) -> None:
    # Stored, not deflated: zlib took 1.26 s of a 10 s run's 2.75 s command for a third
    # off; a v2 file keeps no array that can be rebuilt instead. np.savez stamps the current
    # time into each zip member; a fixed date keeps the same run byte-identical (determinism).
    with zipfile.ZipFile(handle, "w", compression=zipfile.ZIP_STORED) as zf:
        for name, value in payload.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_STORED
            with zf.open(info, "w", force_zip64=True) as member:
                array = np.asanyarray(value)
                if array.dtype.kind in "fiub" and array.flags.c_contiguous and array.ndim:
                    # write_array's bytes without its copy of the data (tobytes per chunk)
                    header = np.lib.format.header_data_from_array_1_0(array)
                    np.lib.format.write_array_header_1_0(member, header)
                    member.write(array.reshape(-1).view(np.uint8).data)
                else:
                    np.lib.format.write_array(member, array, allow_pickle=False)


def _too_deep(path: Path) -> RunFileError:
    return RunFileError(
        f"{path}: its meta nests tables or lists deeper than {MAX_DEPTH} levels; it was not "
        "written by fttpnn-pin"
    )


def load_run(path: str | Path) -> Run:
    """Load a ``run.npz`` (or the directory holding one), of layout v1 or v2.

    Every member's header is read and checked first (:func:`read_npz_headers`,
    :func:`check_headers`): nothing is read that does not fit ``t`` and memory, the arrays a
    v2 file left out counted as if they were there. Those are rebuilt on first access
    (:mod:`fttpnn_pin.sim.derive`); what rebuilding needs is checked here.

    Raises:
        RunFileError: missing file, not an npz, no ``meta`` object, missing arrays, an array
            that is not float64 or whose shape does not fit ``t`` (:func:`check_layout`) or
            memory, a ``t`` that does not run forwards, meta entries of the wrong form
            (:func:`check_meta`), or a v2 file whose ``run_file`` entry does not say how to
            rebuild what it left out (a grid t0 + k Ts that is not the run's among them).
    """
    p = Path(path)
    if p.is_dir():
        p = p / "run.npz"
    if not p.is_file():
        raise RunFileError(
            f"run file not found: {p}; give a run.npz written by `fttpnn-pin simulate`"
        )
    headers = read_npz_headers(p)
    try:
        check_headers(headers)  # the members alone, before the meta is read
        meta = _read_meta(p)
        info = meta.pop(RUN_FILE_KEY, None)
        check_headers(headers, derived=_derived_headers(info, headers, meta), meta=meta)
        with np.load(p, allow_pickle=False) as data:  # only the members whose headers passed
            # native byte order, C order: Pinocchio's bindings take a big-endian row's bytes
            # as if they were native (a wrong x, silently); both conversions are exact
            arrays = {k: np.ascontiguousarray(data[k], dtype=np.float64) for k in headers
                      if k != "meta"}  # fmt: skip
    except RunFileError as exc:
        text = str(exc)
        raise RunFileError(text if text.startswith(str(p)) else f"{p}: {text}") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise RunFileError(
            f"{p} is not a readable run file ({type(exc).__name__}); re-run the simulation"
        ) from None
    try:
        if info is None:  # v1: every array stored
            return Run(arrays=arrays, meta=meta)
        names = tuple(info["derived"])
        lazy = RunArrays(arrays, names, meta, info)
        return Run(lazy, meta, derived=tuple(n for n in names if n in TASK_DERIVED))
    except RunFileError as exc:
        raise RunFileError(f"{p}: {exc}") from None


def _read_meta(p: Path) -> dict[str, Any]:
    """The meta JSON of a run file (its header already checked: one string within memory).

    Raises:
        RunFileError: not JSON, not an object, or nested too deep.
    """
    try:
        with zipfile.ZipFile(p) as zf, zf.open("meta.npy") as member:
            text = str(np.lib.format.read_array(member, allow_pickle=False))
        meta = json.loads(text)
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
        raise RunFileError(
            f"{p} is not a readable run file ({type(exc).__name__}); re-run the simulation"
        ) from None
    except RecursionError:  # json recursed past Python's stack: nested thousands deep
        raise _too_deep(p) from None
    if not isinstance(meta, dict):
        raise RunFileError(f"{p}: its meta is not a JSON object; it was not written by fttpnn-pin")
    try:
        check_depth(meta, "its meta")  # what reads the meta recurses into it
    except ConfigError:
        raise _too_deep(p) from None
    return meta


def _check_grid(info: Mapping[str, Any], meta: Mapping[str, Any], rows: int,
                scenario: Any) -> None:  # fmt: skip
    """Refuse a left-out ``t`` whose grid t0 + k Ts is not the run's: t0 must be 0 (what
    :meth:`Run.save` writes, and where every reference starts), Ts a finite period, the
    ``scenario``'s ``timing.control_period`` when one is given (the file rebuilds its
    reference, on that period), and the grid finite and rising (a huge Ts overflows, a tiny
    one against t0 rounds to a constant t).

    Raises:
        RunFileError: naming the entry (``meta.run_file t0``, ``meta control_period``).
    """
    t0 = info.get("t0", 0.0)
    if not _finite(t0):
        raise RunFileError(
            f"its meta.{RUN_FILE_KEY} t0 = {t0!r} is not a time [s]; the file is damaged: "
            "re-run the simulation"
        )
    if t0 != 0:
        raise RunFileError(
            f"its meta.{RUN_FILE_KEY} t0 = {t0!r} s, but a run's grid starts at t = 0 s (its "
            "reference is built from there); the file is damaged: re-run the simulation"
        )
    if "control_period" not in meta:
        raise RunFileError(
            "it leaves out t but its meta has no control_period to rebuild it from; re-run "
            "the simulation"
        )
    period = meta["control_period"]
    if not (_finite(period) and period > 0):
        raise RunFileError(
            f"its meta control_period = {period!r} is not a period [s], so t cannot be rebuilt; "
            "the file is damaged: re-run the simulation"
        )
    if scenario is not None and scenario.timing.control_period != period:
        raise RunFileError(
            f"its meta control_period = {period!r} s, but its meta.scenario.timing."
            f"control_period = {scenario.timing.control_period!r} s; the file is damaged: "
            "re-run the simulation"
        )
    with np.errstate(over="ignore", invalid="ignore"):
        t = grid(rows, float(period))
        rising = bool(np.isfinite(t[-1]) and np.all(np.diff(t) > 0))
    if not rising:
        raise RunFileError(
            f"its meta control_period = {period!r} s makes a t over {rows:,} instants that is "
            "not finite or does not rise; the file is damaged: re-run the simulation"
        )


def _derived_headers(
    info: Any, headers: Mapping[str, ArrayHeader], meta: Mapping[str, Any]
) -> dict[str, ArrayHeader]:
    """The shapes of the arrays a v2 file left out, once its ``run_file`` entry is checked
    (v1: none); a rebuild's needs are checked here, before any array is read.

    Raises:
        RunFileError: an entry of the wrong form, or what a left-out array needs is missing.
    """
    if info is None:
        return {}

    def bad(what: str) -> RunFileError:
        return RunFileError(
            f"its meta.{RUN_FILE_KEY} {what}; the file is damaged: re-run the simulation"
        )

    if not isinstance(info, dict) or info.get("format") != FORMAT:
        got = info.get("format") if isinstance(info, dict) else info
        raise RunFileError(
            f"its meta.{RUN_FILE_KEY} says format {got!r}; this fttpnn-pin reads formats 1 and "
            f"{FORMAT}: update fttpnn-pin or re-run the simulation"
        )
    rows, names = info.get("rows"), info.get("derived")
    if isinstance(rows, bool) or not isinstance(rows, int) or rows < 1:
        raise bad(f"rows = {rows!r} is not a count of instants")
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise bad("derived is not a list of names")
    unknown = sorted(set(names) - set(DERIVABLE))
    if unknown:
        raise bad(f"leaves out {unknown}, which are not rebuilt (only {list(DERIVABLE)})")
    stored = set(headers) & set(names)
    if stored:
        raise bad(f"leaves out {sorted(stored)}, which the file also holds")
    if "q" in headers and headers["q"].shape[:1] != (rows,):
        raise bad(f"rows = {rows} but q has {headers['q'].shape[:1]} rows")
    task = [n for n in names if n in TASK_DERIVED]
    scenario = None
    if isinstance(meta.get("scenario"), dict) and ("t" in names or task):
        try:
            scenario = scenario_from_dict(dict(meta["scenario"]))
        except ConfigError as exc:
            if task:
                raise RunFileError(
                    f"its meta.scenario no longer builds a scenario ({exc}), so {task} cannot "
                    "be rebuilt: re-run the simulation"
                ) from None
    if "t" in names:  # the reference of the task arrays it rebuilds runs on the scenario's Ts
        _check_grid(info, meta, rows, scenario if task else None)
    if task:
        if scenario is None:
            raise RunFileError(
                f"it leaves out {task} but its meta has no scenario to rebuild them from; "
                "re-run the simulation"
            )
        steps = scenario.timing.steps
        if steps + 1 != rows:
            raise bad(f"rows = {rows} but its scenario runs {steps + 1:,} instants")
        m = meta.get("m")
        if isinstance(m, bool) or not isinstance(m, int) or m < 1:
            raise RunFileError(
                f"its meta.m = {m!r} is not a count of task coordinates; re-run the simulation"
            )
        orientation = info.get("orientation")
        if meta.get("task") == "pose" and "xd" in names and (
            not isinstance(orientation, list) or len(orientation) != 3
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in orientation)
        ):  # fmt: skip
            raise bad(f"orientation = {orientation!r} is not a pose's rotation vector [rad]")
        text = info.get("urdf_text")
        if text is not None and not isinstance(text, str):
            raise bad("urdf_text is not the URDF's text")
        if text is None and not Path(str(meta.get("urdf", ""))).is_file():
            raise RunFileError(
                f"its URDF {meta.get('urdf')!r} is gone and the file carries no copy of it, so "
                f"{task} cannot be rebuilt; restore the URDF or re-run the simulation"
            )
    n = headers["dq"].shape[1:] if "dq" in headers and headers["dq"].ndim == 2 else (0,)
    m = int(meta.get("m", 0)) if task else 0
    shapes = {"t": (rows,), "tau_cmd": (rows, *n)}
    return {k: ArrayHeader(shapes.get(k, (rows, m)), np.dtype(float)) for k in names}

"""A simulation run: its arrays and metadata, saved as ``run.npz`` + ``summary.json``.

Layout of ``run.npz`` (load with ``allow_pickle=False``); one row per control instant
t_k = k Ts, k = 0 .. N-1:

- ``t`` (N,) [s]; ``q``, ``dq`` (N, n) the true joint state at t_k [rad, rad/s];
  ``tau`` (N, n) the joint torque the plant received [N m], held over [t_k, t_k + Ts)
  (zero-order hold), after the actuator's rate limit and saturation; ``tau_cmd`` (N, n) the
  controller's command (the same as ``tau`` without an ``[actuator]`` limit); ``tau_ext``
  (N, n) the external disturbance torque held with it, when ``[disturbance]`` is on;
- ``x``, ``dx``, ``xd``, ``dxd``, ``e`` (N, m) tip and desired position/velocity [m, m/s],
  e = xd - x; ``bound_lo``, ``bound_hi`` (N, m) the scenario's funnel on e at t_k (13);
- ``eps`` (N, m) transformed error (17), NaN where e is outside the funnel;
- ``t_model`` (K,) [s] and, every ``model_log_period``: ``Hx_true``, ``Cx_true`` (K, m, m),
  ``gx_true`` (K, m) from Pinocchio; ``Hx_hat``, ``Cx_hat``, ``gx_hat`` the networks'
  estimates (FTTP-NN runs only);
- ``meta``: a JSON string (controller, control_period, plant_substeps, plant_integrator,
  urdf, tip_frame, gravity, workspace_rows, scenario, version, engine, mode, actuator,
  joint_limits, ...).

Re-integrating ``tau[k]`` (+ ``tau_ext[k]``) from ``(q[k], dq[k])`` over one period with RK4
on ``pinocchio.aba`` (``plant_substeps`` steps; joint torque ``tau[k] - d * dq`` at each
stage when ``meta["plant_joint_damping"]`` lists a URDF damping d; the plant's model is the
URDF's with ``meta["scenario"]["plant"]``'s mass scale and centre-of-mass shifts when
``meta["plant_model_error"]``, :func:`fttpnn_pin.sim.real_arm.plant_model`; from
``meta["plant_payload"]["time"]`` on, that model with the point mass added at the tip frame)
lands on ``(q[k+1], dq[k+1])`` (sampled mode).
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from ..errors import RunFileError
from ..files import atomic_write, atomic_write_text, json_safe, json_text

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .metrics import RunSummary

__all__ = ["REQUIRED_ARRAYS", "Run", "check_layout", "load_run"]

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


@dataclass(frozen=True, eq=False)
class Run:
    """The recorded arrays and metadata of one closed-loop simulation.

    Arrays are reachable as attributes (``run.t``, ``run.e``) or by key (``run["e"]``).

    Attributes:
        arrays: name -> array, see the module docstring for names, shapes and units.
        meta: JSON-serialisable metadata.
        wall_time: wall-clock time the simulation took [s] (not saved: it would make the
            same run's files differ).
    """

    arrays: Mapping[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)
    wall_time: float | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        check_layout(self.arrays, self.meta)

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
    def control_period(self) -> float:
        """Control period Ts [s]."""
        return float(self.meta["control_period"])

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
        """Write ``run.npz`` (and ``summary.json`` if given) into ``directory``.

        Files are written to a temporary name and renamed, so a failure leaves no
        half-written file behind. The bytes depend only on the run's content.

        Returns:
            the path of ``run.npz``.
        """
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        npz = out / "run.npz"
        payload = {k: np.ascontiguousarray(v) for k, v in sorted(self.arrays.items())}
        payload["meta"] = np.array(
            json.dumps(json_safe(self.meta), sort_keys=True, allow_nan=False)
        )
        atomic_write(npz, lambda fh: _write_npz(fh, payload))
        if summary is not None:
            atomic_write_text(out / "summary.json", json_text(summary))
        return npz


_JOINT_ARRAYS = ("q", "dq", "tau")
_TASK_ARRAYS = ("x", "dx", "xd", "dxd", "e", "bound_lo", "bound_hi", "eps")
_MODEL_ARRAYS = {"Hx": 2, "Cx": 2, "gx": 1}  # name -> trailing dimensions of size m


def check_layout(arrays: Mapping[str, np.ndarray], meta: Any) -> None:
    """Refuse run arrays and meta that are not a run's: every shape is checked against ``t``.

    Raises:
        RunFileError: naming the first array (or meta entry) that does not fit, and its shape.
    """
    if not isinstance(meta, dict):
        raise RunFileError(f"the run's meta is {type(meta).__name__}, not an object; re-run it")
    missing = [k for k in REQUIRED_ARRAYS if k not in arrays]
    if missing:
        raise RunFileError(f"run is missing arrays {missing}")
    t = np.asarray(arrays["t"])
    if t.ndim != 1 or t.size == 0:
        raise RunFileError(f"the run's t has shape {t.shape}; it needs one or more instants")
    rows = t.size

    def bad(name: str, want: str) -> RunFileError:
        return RunFileError(
            f"the run's {name} has shape {np.shape(arrays[name])}, expected {want} "
            f"(t has {rows} instants); the file is damaged: re-run the simulation"
        )

    joints = np.shape(arrays["q"])[1:] if np.ndim(arrays["q"]) == 2 else None
    task = np.shape(arrays["x"])[1:] if np.ndim(arrays["x"]) == 2 else None
    optional = tuple(k for k in ("tau_cmd", "tau_ext") if k in arrays)
    for names, width, label in (
        ((*_JOINT_ARRAYS, *optional), joints, "n"),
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
    if "controller" in meta and not isinstance(meta["controller"], str):
        raise RunFileError(f"the run's meta controller = {meta['controller']!r} is not a name")
    period = meta.get("control_period", 1.0)
    if isinstance(period, bool) or not isinstance(period, (int, float)) or not period > 0:
        raise RunFileError(f"the run's meta control_period = {period!r} is not a period [s]")


def _write_npz(handle: IO[bytes], payload: Mapping[str, np.ndarray]) -> None:
    # np.savez stamps the current time into each zip member; a fixed date keeps the
    # same run byte-identical (determinism).
    with zipfile.ZipFile(handle, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, value in payload.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with zf.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


def load_run(path: str | Path) -> Run:
    """Load a ``run.npz`` (or the directory holding one).

    Raises:
        RunFileError: missing file, not an npz, no ``meta`` object, missing arrays, or an
            array whose shape does not fit ``t`` (:func:`check_layout`).
    """
    p = Path(path)
    if p.is_dir():
        p = p / "run.npz"
    if not p.is_file():
        raise RunFileError(
            f"run file not found: {p}; give a run.npz written by `fttpnn-pin simulate`"
        )
    try:
        with np.load(p, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files if k != "meta"}
            if "meta" not in data.files:
                raise RunFileError(f"{p} has no 'meta' entry; it was not written by fttpnn-pin")
            meta = json.loads(str(data["meta"]))
            meta_ok = isinstance(meta, dict)
    except RunFileError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, json.JSONDecodeError, EOFError) as exc:
        raise RunFileError(
            f"{p} is not a readable run file ({type(exc).__name__}); re-run the simulation"
        ) from None
    if not meta_ok:
        raise RunFileError(f"{p}: its meta is not a JSON object; it was not written by fttpnn-pin")
    try:
        return Run(arrays=arrays, meta=meta)
    except RunFileError as exc:
        raise RunFileError(f"{p}: {exc}") from None

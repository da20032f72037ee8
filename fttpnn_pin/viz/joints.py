"""Joint space against the arm's limits: q, q̇ and τ of every joint over the run, with the
URDF's position, velocity and effort limits and the actuator's torque limit drawn as lines,
and the speed-torque envelope (τ against q̇) when the actuator has one.

The feasibility verdict (:func:`fttpnn_pin.sim.metrics.feasibility`: ``velocity x1.24``,
``position +0.1 rad``, ``torque x2``) is read off these panels: each run's worst sample past
a limit is marked and labelled with the same number, so a verdict always has a figure that
shows it. The lines are thinned by :func:`~fttpnn_pin.viz.style.thin`, which keeps every
bucket's extremes: a one-sample excess stays drawn.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..sim.results import Run
from .style import (
    MAX_POINTS,
    PALETTE,
    draw_line,
    label_for,
    present,
    symlog_axis,
    symlog_threshold,
    zero_line,
)

__all__ = ["LIMIT_LABELS", "joint_limits_of", "plot_joints"]

LIMIT_LABELS = {
    "position": "URDF position limit",
    "velocity": "URDF velocity limit",
    "effort": "URDF effort limit",
    "torque_limit": "actuator torque limit",
    "envelope": "actuator speed-torque envelope",
}
"""The legend label of each limit line (the tests find the lines by them)."""

_URDF: dict[str, Any] = {"color": "#000000", "ls": "--", "lw": 1.0}
_ACTUATOR: dict[str, Any] = {"color": "#d62728", "ls": "-.", "lw": 1.0}


def _per_joint(values: Any, n: int, absent: float) -> np.ndarray:
    """A per-joint list from a run's meta as floats (``absent`` where None or not given)."""
    if not isinstance(values, list) or len(values) != n:
        return np.full(n, absent)
    return np.array([absent if v is None else float(v) for v in values])


def joint_limits_of(run: Run) -> dict[str, np.ndarray]:
    """The limits a run's meta records, per joint (inf, or -inf for ``lower``, where none).

    Returns:
        ``lower``, ``upper`` [rad], ``velocity`` [rad/s], ``effort`` [N m] (the URDF's:
        ``meta["joint_limits"]``), ``torque_limit`` [N m], ``stall_torque`` [N m] and
        ``no_load_speed`` [rad/s] (the actuator's: ``meta["actuator"]``).
    """
    n = run.dq.shape[1]
    urdf = run.meta.get("joint_limits") or {}
    actuator = run.meta.get("actuator") or {}
    return {
        "lower": _per_joint(urdf.get("lower"), n, -np.inf),
        "upper": _per_joint(urdf.get("upper"), n, np.inf),
        "velocity": _per_joint(urdf.get("velocity"), n, np.inf),
        "effort": _per_joint(urdf.get("effort"), n, np.inf),
        "torque_limit": _per_joint(actuator.get("torque_limit"), n, np.inf),
        "stall_torque": _per_joint(actuator.get("stall_torque"), n, np.inf),
        "no_load_speed": _per_joint(actuator.get("no_load_speed"), n, np.inf),
    }


def _level(ax: Axes, values: Sequence[float], what: str, style: dict[str, Any]) -> None:
    """Horizontal lines at each finite value, labelled ``LIMIT_LABELS[what]`` (the first)."""
    for k, value in enumerate(v for v in values if np.isfinite(v)):
        ax.axhline(value, label=LIMIT_LABELS[what] if k == 0 else None, **style)


def _mark(ax: Axes, run: Run, key: str, t: float, y: float, text: str, row: int) -> None:
    """The run's worst sample past a limit: circled in its colour, and the verdict's number
    in the panel's upper left corner (one line per run, in the run's colour)."""
    colour = PALETTE.get(key, key)
    ax.plot([t], [y], marker="o", ms=7, mfc="none", mec=colour, mew=1.5, ls="none")
    box = {"facecolor": "white", "edgecolor": "none", "alpha": 0.75, "pad": 1.0}
    ax.text(0.01, 0.98 - 0.09 * row, f"{label_for(key, run)}: {text}", transform=ax.transAxes,
            ha="left", va="top", fontsize=7, color=colour, bbox=box)  # fmt: skip


def _worst_past(values: np.ndarray, low: float, high: float) -> tuple[int, float] | None:
    """(index, distance) of the sample furthest past [low, high], None when none is."""
    past = np.maximum(values - high, low - values)
    k = int(np.argmax(past))
    return (k, float(past[k])) if past[k] > 0 else None


def _envelope(ax: Axes, stall: float, no_load: float) -> None:
    """The speed-torque envelope in the (q̇, τ) plane: driving (τ q̇ > 0) |τ| <= stall
    (1 - |q̇| / no_load), braking |τ| <= stall (fttpnn_pin.sim.engine.python.actuate)."""
    w = np.linspace(0.0, 1.2 * no_load, 50)
    driving = stall * np.maximum(0.0, 1.0 - w / no_load)
    ax.plot(w, driving, label=LIMIT_LABELS["envelope"], **_ACTUATOR)
    ax.plot(-w, -driving, **_ACTUATOR)
    ax.plot([-w[-1], 0.0], [stall, stall], **_ACTUATOR)  # braking: the stall torque
    ax.plot([0.0, w[-1]], [-stall, -stall], **_ACTUATOR)


def plot_joints(
    runs: Mapping[str, Run], title: str | None = None, keys: Sequence[str] | None = None
) -> Figure:
    """Every joint's q, q̇ and τ over the run against the arm's limits, one row per joint.

    Columns: the angle q_j [rad] with the URDF's position limits; the speed q̇_j [rad/s] with
    ± the URDF's velocity limit; the applied torque τ_j [N m] (symmetric log, a tick at each
    decade; the command dotted where the actuator changed it) with ± the URDF's effort limit
    and ± the actuator's torque limit; and, when the actuator has a speed-torque envelope, τ_j
    against q̇_j with the envelope. A run's worst sample past a limit is circled and
    labelled as the verdict says it (``velocity x1.24``, ``position +0.1 rad``,
    ``torque x2``: the applied torque over the effort limit); the title lists them. Limits
    the URDF does not give are not drawn.

    Args:
        runs: controller -> run, of one scenario (the limits are the first run's).
        title: the figure's title (default: what it shows, and what went past a limit).
        keys: the controllers to draw, in order (default:
            :func:`~fttpnn_pin.viz.style.present`'s choice; ``compare`` passes all).
    """
    ref = next(iter(runs.values()))
    shown = present(runs, keys)
    n = ref.dq.shape[1]
    limits = joint_limits_of(ref)
    enveloped = np.isfinite(limits["stall_torque"]) & np.isfinite(limits["no_load_speed"])
    cols = 4 if enveloped.any() else 3
    fig = Figure(figsize=(4.6 * cols, 2.9 * n + 1.2), layout="constrained")
    axes = fig.subplots(n, cols, squeeze=False)
    names = (ref.meta.get("scenario") or {}).get("arm", {}).get("joints") or []
    # per run and reason, its worst over the joints: (value, joint), as the verdict's number
    past: dict[str, dict[str, tuple[float, int]]] = {}

    def note(key: str, reason: str, value: float, joint: int) -> None:
        worst = past.setdefault(key, {})
        if reason not in worst or value > worst[reason][0]:
            worst[reason] = (value, joint)

    # the joint angles: Pinocchio's q on a revolute arm, a continuous joint's (cos, sin) turned
    # back into its angle (unwrapped along the run)
    angles = {key: runs[key].joint_angles for key in shown}
    for j in range(n):
        joint = f"joint {j + 1}" + (f" ({names[j]})" if len(names) == n else "")
        a_q, a_dq, a_tau = axes[j, :3]
        lower, upper = limits["lower"][j], limits["upper"][j]
        velocity, effort = limits["velocity"][j], limits["effort"][j]
        torque_limit = limits["torque_limit"][j]
        marks = {"q": 0, "dq": 0, "tau": 0}
        for key in shown:
            run = runs[key]
            label = label_for(key, run)
            angle = angles[key][:, j]  # q itself; a continuous joint's atan2(sin, cos)
            draw_line(a_q, run.t, angle, key, label=label)
            worst = _worst_past(angle, lower, upper)
            if worst is not None:
                k, excess = worst
                _mark(a_q, run, key, run.t[k], angle[k], f"position +{excess:.3g} rad",
                      marks["q"])  # fmt: skip
                marks["q"] += 1
                note(key, "position", excess, j)
            draw_line(a_dq, run.t, run.dq[:, j], key, label=label)
            if np.isfinite(velocity) and velocity > 0:
                k = int(np.argmax(np.abs(run.dq[:, j])))
                ratio = abs(float(run.dq[k, j])) / velocity
                if ratio > 1:
                    _mark(a_dq, run, key, run.t[k], run.dq[k, j], f"velocity x{ratio:.3g}",
                          marks["dq"])  # fmt: skip
                    marks["dq"] += 1
                    note(key, "velocity", ratio, j)
            cmd = run.arrays.get("tau_cmd")
            if cmd is not None and not np.array_equal(cmd[:, j], run.tau[:, j]):
                draw_line(a_tau, run.t, cmd[:, j], key, label=f"{label}, commanded", ls=":",
                          lw=0.8)  # fmt: skip
            draw_line(a_tau, run.t, run.tau[:, j], key, label=label)
            if np.isfinite(effort) and effort > 0:
                k = int(np.argmax(np.abs(run.tau[:, j])))
                ratio = abs(float(run.tau[k, j])) / effort
                if ratio > 1:
                    _mark(a_tau, run, key, run.t[k], run.tau[k, j], f"torque x{ratio:.3g}",
                          marks["tau"])  # fmt: skip
                    marks["tau"] += 1
                    note(key, "torque", ratio, j)
            if cols == 4 and enveloped[j]:
                step = max(1, run.t.size // MAX_POINTS)
                axes[j, 3].plot(run.dq[::step, j], run.tau[::step, j], ls="none", marker=".",
                                ms=1.5, color=PALETTE.get(key, key), label=label)  # fmt: skip
        _level(a_q, (lower, upper), "position", _URDF)  # a continuous joint has none
        a_q.set(ylabel=f"$q_{{{j + 1}}}$ [rad]")
        _level(a_dq, (velocity, -velocity), "velocity", _URDF)
        _level(a_tau, (effort, -effort), "effort", _URDF)
        _level(a_tau, (torque_limit, -torque_limit), "torque_limit", _ACTUATOR)
        symlog_axis(a_tau, symlog_threshold([runs[key].tau[:, j] for key in shown]))
        for ax in (a_q, a_dq, a_tau):
            ax.margins(y=0.08)  # a limit or a peak at the edge stays inside the frame
        zero_line(a_dq)
        zero_line(a_tau)
        a_q.set(xlabel="t [s]", title=f"{joint}: angle")
        a_dq.set(xlabel="t [s]", ylabel=rf"$\dot q_{{{j + 1}}}$ [rad/s]", title=f"{joint}: speed")
        a_tau.set(xlabel="t [s]", ylabel=rf"$\tau_{{{j + 1}}}$ [N m] (symlog)",
                  title=f"{joint}: applied torque")  # fmt: skip
        if cols == 4:
            a_env = axes[j, 3]
            if enveloped[j]:
                _envelope(a_env, limits["stall_torque"][j], limits["no_load_speed"][j])
                if np.isfinite(velocity):
                    for v in (velocity, -velocity):
                        a_env.axvline(v, **_URDF)
                a_env.set(xlabel=rf"$\dot q_{{{j + 1}}}$ [rad/s]",
                          ylabel=rf"$\tau_{{{j + 1}}}$ [N m]",
                          title=f"{joint}: torque against speed")  # fmt: skip
            else:
                a_env.set_axis_off()
    _legend(fig)
    if title is None:
        title = "joint space: q, $\\dot q$ and $\\tau$ of every joint against the arm's limits"
    words = {"position": "position +{:.3g} rad", "velocity": "velocity x{:.3g}",
             "torque": "torque x{:.3g}"}  # fmt: skip
    lines = [  # each run's reasons in the verdict's order
        f"{label_for(key, runs[key])} past a limit: "
        + ", ".join(
            f"{words[r].format(worst[r][0])} (joint {worst[r][1] + 1})" for r in words if r in worst
        )
        for key, worst in past.items()
    ]
    fig.suptitle("\n".join([title, *lines] if lines else [title, "within every limit drawn"]),
                 fontsize=10)  # fmt: skip
    return fig


def _legend(fig: Figure) -> None:
    """One legend under the panels: each label once (the limits drawn in every row too), the
    URDF's three limits (one style) as one entry."""
    handles: dict[str, Any] = {}
    urdf = {LIMIT_LABELS[k] for k in ("position", "velocity", "effort")}
    for ax in fig.axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            name = "URDF limits (position, velocity, effort)" if label in urdf else label
            handles.setdefault(name, handle)
    if handles:
        fig.legend(list(handles.values()), list(handles), loc="outside lower center",
                   ncols=min(len(handles), 4), fontsize=8)  # fmt: skip

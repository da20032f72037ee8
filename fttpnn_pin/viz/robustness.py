"""Figures 13-15, beyond the paper: the method on a real arm (docs/robustness.md).

Figure 13 is the saturation sweep, Figure 14 the sensor, model-error and disturbance cases,
both drawn from the runs' summaries; Figure 15 the example arms' error over time from their
runs. Same conventions as :mod:`fttpnn_pin.viz.paper`: functions return a Figure.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure

from ..sim.results import Run
from .style import LABELS, PALETTE, draw_line

if TYPE_CHECKING:  # the paper layer sits above: its record type names the argument only
    from ..paper.robustness import RobustCase

__all__ = ["plot_example_arms", "plot_faults", "plot_saturation"]


def _value(s: dict[str, Any] | None, key: str, scale: float = 1.0) -> float:
    """A summary's number, NaN where the run diverged or the metric is undefined (None)."""
    v = None if s is None else s.get(key)
    return np.nan if v is None else scale * float(v)


def _log_or_note(ax: Any, values: Sequence[float], note: str) -> None:
    """A log y axis when something positive is drawn, else a note on the empty axes."""
    if np.any(np.asarray(values, dtype=float) > 0):
        ax.set_yscale("log")
    else:
        ax.text(0.5, 0.5, note, transform=ax.transAxes, ha="center", va="center")


def _ok(summaries: Mapping[str, Any], run: str) -> dict[str, Any] | None:
    s = summaries.get(run)
    return s if s is not None and not s.get("diverged") else None


def plot_saturation(cases: Sequence[RobustCase], summaries: Mapping[str, Any]) -> Figure:
    """Figure 13: time outside the funnel and the error after T against the torque limit,
    one line per controller (a diverged run is a cross at the top)."""
    fig = Figure(figsize=(13, 4.8), layout="constrained")
    a_out, a_err, a_sat = fig.subplots(1, 3)
    chosen = [c for c in cases if c.group == "saturation"]
    errors: list[float] = []
    for controller in dict.fromkeys(c.controller for c in chosen):
        mine = sorted(
            (c for c in chosen if c.controller == controller), key=lambda c: c.value or 0.0
        )
        limits = np.array([c.value for c in mine], dtype=float)
        found = [_ok(summaries, c.run) for c in mine]
        style = {"color": PALETTE[controller], "marker": "o", "label": LABELS[controller]}
        out = [_value(s, "time_outside_funnel") for s in found]
        err = [_value(s, "max_abs_error_after_T") for s in found]
        sat = [_value(s, "saturated_fraction", 100.0) for s in found]
        errors += err
        a_out.plot(limits, out, **style)
        a_err.plot(limits, err, **style)
        a_sat.plot(limits, sat, **style)
        gone = [lim for lim, s in zip(limits, found, strict=True) if s is None]
        if gone:
            a_err.plot(gone, [1.0] * len(gone), "x", color=PALETTE[controller], ms=9)
    a_out.set(xscale="log", xlabel="torque limit [N m]", ylabel="time outside (13) [s]",
              title="time outside the funnel (0: it held)")  # fmt: skip
    a_err.set(xscale="log", xlabel="torque limit [N m]", ylabel="max |e_i| after T [m]",
              title="error after T (x at 1 m: diverged)")  # fmt: skip
    _log_or_note(a_err, errors, "no run reached T")
    a_sat.set(xscale="log", xlabel="torque limit [N m]", ylabel="saturated samples [%]",
              title="how often the actuator clipped the command")  # fmt: skip
    a_out.legend(fontsize=8)
    fig.suptitle("Figure 13 (beyond the paper): the paper's arm with |tau_i| limited")
    return fig


def plot_faults(
    cases: Sequence[RobustCase], summaries: Mapping[str, Any], bound: float | None = None
) -> Figure:
    """Figure 14: the error after T of each sensor, mass-error and disturbance case (bars,
    log scale), with the funnel's final width ``bound`` = eta * beta_inf [m] if given."""
    groups = ("noise", "encoder", "delay", "mass error", "disturbance")
    chosen = [c for c in cases if c.group in groups]
    fig = Figure(figsize=(13, 5.5), layout="constrained")
    ax = fig.subplots()
    names, heights, colours = [], [], []
    for c in chosen:
        s = _ok(summaries, c.run)
        names.append(f"{c.setting}\n{c.controller}")
        heights.append(_value(s, "max_abs_error_after_T"))
        colours.append(PALETTE[c.controller])
    x = np.arange(len(names))
    ax.bar(x, heights, color=colours)
    for k, h in enumerate(heights):
        if np.isnan(h) and _ok(summaries, chosen[k].run) is None:
            ax.text(x[k], 0.0, "diverged", rotation=90, ha="center", va="bottom", fontsize=7,
                    transform=ax.get_xaxis_transform())  # fmt: skip
    if bound is not None and np.any(np.asarray(heights) > 0):
        ax.axhline(bound, color=PALETTE["funnel"], ls="--", lw=1, label="final funnel width")
        ax.legend(fontsize=8)
    ax.set_xticks(x, names, rotation=70, ha="right", fontsize=7)
    ax.set(ylabel="max |e_i| after T [m]")
    _log_or_note(ax, heights, "no run reached T")
    fig.suptitle("Figure 14 (beyond the paper): sensor noise, encoder, delay, plant mass error "
                 "and disturbances on the paper's arm")  # fmt: skip
    return fig


def plot_example_arms(runs: Mapping[str, Mapping[str, Run]]) -> Figure:
    """Figure 15: max_i |e_i| over time on each example arm with its URDF's effort limits,
    every controller; one panel per case (``runs``: case title -> controller -> run)."""
    cases = list(runs)
    fig = Figure(figsize=(6.5 * len(cases), 4.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(cases), squeeze=False)[0])
    for ax, case in zip(axes, cases, strict=True):
        first = None
        for controller, run in runs[case].items():
            first = first or run
            draw_line(ax, run.t, np.abs(run.e).max(axis=1), controller)
        if first is not None:
            t, bound = first.t, first.bound_hi.min(axis=1)
            draw_line(ax, t, bound, "funnel", ls="--", lw=1)
        ax.set(yscale="log", xlabel="t [s]", ylabel="max_i |e_i| [m]", title=case)
        ax.legend(fontsize=7)
    fig.suptitle("Figure 15 (beyond the paper): example arms with their URDF's effort limits")
    return fig

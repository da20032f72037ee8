"""Figures 3-8 of the paper's Section 4, drawn from recorded runs (Figures 9-11:
:mod:`fttpnn_pin.plots_studies`).

Every function takes :class:`~fttpnn_pin.results.Run` objects, keyed by controller name
where several are compared, and returns a Matplotlib Figure; :func:`save` writes it. Nothing
here opens a window: the Agg backend is selected on import and ``plt.show`` is never called.
Each controller has one colour in every figure (:data:`PALETTE`). Where the interesting part
of a signal would vanish on a 10 s axis (the first second, the steady-state band, a 6e4 N m
torque spike next to tens of N m), a second panel or a log scale shows it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .results import Run

# Figures are built on Figure objects (no pyplot state) and only ever written to files.
matplotlib.use("Agg")

__all__ = [
    "COMPARED",
    "LABELS",
    "PALETTE",
    "plot_axis",
    "plot_estimates",
    "plot_path",
    "plot_torque",
    "plot_velocity",
    "save",
    "spans",
    "thin",
]

# Fixed salt: SVG element ids are then the same on every run (deterministic files).
matplotlib.rcParams["svg.hashsalt"] = "fttpnn-pin"

PALETTE: dict[str, str] = {
    "fttpnn": "#1f77b4",
    "pid": "#ff7f0e",
    "robust": "#2ca02c",
    "ctc": "#7f7f7f",
    "desired": "#000000",
    "funnel": "#d62728",
}
LABELS: dict[str, str] = {
    "fttpnn": "FTTP-NN",
    "pid": "PID",
    "robust": "robust",
    "ctc": "CTC (true model, reference)",
    "desired": "desired $x_d$",
    "funnel": r"preset bounds $\pm\eta\beta(t)$",
}
COMPARED = ("fttpnn", "pid", "robust")
"""The controllers the paper compares; CTC is drawn thin where it reads well."""

_MAX_POINTS = 4000
Span = tuple[float, float]


def save(fig: Figure, path: str | Path, dpi: int = 110) -> Path:
    """Write ``fig`` as PNG (or by suffix) with no version or date stamped in the file."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, metadata={"Software": None} if out.suffix == ".png" else None)
    return out


def thin(t: np.ndarray, y: np.ndarray, points: int = _MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Reduce a long series to about ``2 points`` samples keeping each bucket's min and max.

    A stride would skip the millisecond torque spikes; the min/max envelope keeps them and
    draws the same picture as the full series at figure resolution.
    """
    if t.size <= 2 * points or np.isnan(y).any():
        step = max(1, t.size // (2 * points))
        return t[::step], y[::step]
    k = t.size // points
    m = k * points
    tb, yb = t[:m].reshape(points, k), y[:m].reshape(points, k)
    lo, hi = yb.argmin(axis=1), yb.argmax(axis=1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    rows = np.arange(points)
    tt = np.column_stack([tb[rows, first], tb[rows, second]]).ravel()
    yy = np.column_stack([yb[rows, first], yb[rows, second]]).ravel()
    return np.concatenate([tt, t[m:]]), np.concatenate([yy, y[m:]])


def spans(run: Run) -> tuple[Span, Span]:
    """(transient, steady) time windows [s]: [0, 1.2 T] and [T, end] (the last half of a run
    shorter than T)."""
    T, end = float(run.meta["scenario"]["funnel"]["T"]), float(run.t[-1])
    steady = (T, end) if end > T else (0.5 * end, end)
    return (0.0, min(1.2 * T, end)), steady


def _window(t: np.ndarray, span: Span) -> np.ndarray:
    return (t >= span[0]) & (t <= span[1])


def _line(
    ax: Axes,
    t: np.ndarray,
    y: np.ndarray,
    key: str,
    span: Span | None = None,
    label: str | None = None,
    **kw: Any,
) -> None:
    sel = slice(None) if span is None else _window(t, span)
    tt, yy = thin(t[sel], y[sel])
    thin_line = key == "ctc"
    kw.setdefault("lw", 0.8 if thin_line else 1.3)
    ax.plot(tt, yy, color=PALETTE.get(key, key), label=label or LABELS.get(key, key), **kw)


def _funnel(
    ax: Axes,
    run: Run,
    axis: int,
    span: Span | None = None,
    absolute: bool = False,
    color: str | None = None,
    label: str | None = None,
) -> None:
    """Draw the bounds (13) of ``run`` on ``axis``; ``absolute``: the bound on |e_i|."""
    sel = slice(None) if span is None else _window(run.t, span)
    t, lo, hi = run.t[sel], run.bound_lo[sel, axis], run.bound_hi[sel, axis]
    color = color or PALETTE["funnel"]
    label = LABELS["funnel"] if label is None else label
    sides = (np.minimum(-lo, hi),) if absolute else (hi, lo)
    for k, side in enumerate(sides):
        ax.plot(*thin(t, side), color=color, ls="--", lw=1.0, label=label if k == 0 else None)


def _present(runs: Mapping[str, Run], keys: tuple[str, ...] = COMPARED) -> list[str]:
    return [k for k in keys if k in runs]


def plot_path(runs: Mapping[str, Run], title: str | None = None) -> Figure:
    """Figure 3: the tip's path in the plane against the desired circle, and a zoom on the end
    of the run where the controllers' steady-state offsets differ by millimetres."""
    fig = Figure(figsize=(12, 6), layout="constrained")
    ax, zoom = fig.subplots(1, 2)
    ref = next(iter(runs.values()))
    xd, keys = ref.xd, _present(runs, (*COMPARED, "ctc"))
    _, steady = spans(ref)
    for axes, span in ((ax, None), (zoom, steady)):
        axes.plot(
            xd[:, 0], xd[:, 1], color=PALETTE["desired"], ls="--", lw=1.2, label=LABELS["desired"]
        )
        for key in keys:
            sel = slice(None) if span is None else _window(runs[key].t, span)
            x = runs[key].x[sel]
            axes.plot(
                x[:, 0],
                x[:, 1],
                color=PALETTE[key],
                lw=0.8 if key == "ctc" else 1.3,
                label=LABELS[key],
            )
        axes.set(xlabel="$x_1$ [m]", ylabel="$x_2$ [m]", aspect="equal")
    ax.plot(*ref.x[0], "ko", ms=5, label="start $x(0)$")
    ax.set(title=f"tip path over {ref.t[-1]:.3g} s")
    ax.legend(loc="upper left", fontsize=8)
    # Zoom on the last desired point, a few times the largest final error wide.
    centre = xd[-1]
    half = float(np.clip(2.0 * max(np.abs(runs[k].e[-1]).max() for k in keys), 0.005, 0.15))
    zoom.plot(*centre, "k+", ms=10, label=f"$x_d$ at t = {ref.t[-1]:.3g} s")
    zoom.set(
        xlim=(centre[0] - half, centre[0] + half),
        ylim=(centre[1] - half, centre[1] + half),
        title=f"zoom: path for t in [{steady[0]:.3g}, {steady[1]:.3g}] s near the final $x_d$",
    )
    zoom.legend(loc="upper left", fontsize=8)
    ax.indicate_inset_zoom(zoom, edgecolor="0.4")
    fig.suptitle(title or "Figure 3: end-effector path, desired circle vs. each controller")
    return fig


def plot_axis(runs: Mapping[str, Run], axis: int, title: str | None = None) -> Figure:
    """Figures 4 and 5: x_i and the error e_i = x_di - x_i of each controller, with the funnel;
    zooms on the transient (first 1.2 T) and on the steady-state band."""
    ref = next(iter(runs.values()))
    i = axis + 1
    transient, steady = spans(ref)
    fig = Figure(figsize=(10, 8.5), layout="constrained")
    grid = fig.add_gridspec(3, 2)
    ax_x, ax_e = fig.add_subplot(grid[0, :]), fig.add_subplot(grid[1, :])
    ax_t, ax_s = fig.add_subplot(grid[2, 0]), fig.add_subplot(grid[2, 1])
    _line(ax_x, ref.t, ref.xd[:, axis], "desired", ls="--")
    for key in _present(runs):
        run = runs[key]
        _line(ax_x, run.t, run.x[:, axis], key)
        _line(ax_e, run.t, np.abs(run.e[:, axis]), key)
        for ax, span in ((ax_t, transient), (ax_s, steady)):
            _line(ax, run.t, run.e[:, axis], key, span)
    _funnel(ax_e, ref, axis, absolute=True)
    for ax, span in ((ax_t, transient), (ax_s, steady)):
        _funnel(ax, ref, axis, span)
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set(xlabel="t [s]", ylabel=f"$e_{i} = x_{{d{i}}} - x_{i}$ [m]")
    ax_x.set(xlabel="t [s]", ylabel=f"$x_{i}$ [m]", title=f"$x_{i}$: desired and tracked")
    ax_e.set(
        yscale="log",
        xlabel="t [s]",
        ylabel=f"$|e_{i}|$ [m] (log)",
        title=f"$|e_{i}|$ over the whole run against the preset bound (above it = outside)",
    )
    # Three decades under the final bound: e_2(0) = 0 would stretch the axis to 1e-16.
    ax_e.set_ylim(bottom=1e-3 * float(np.min(ref.bound_hi[:, axis])))
    ax_t.set(title=f"transient, t in [{transient[0]:g}, {transient[1]:.3g}] s")
    sel = _window(ref.t, steady)
    band = float(np.abs(ref.bound_hi[sel, axis]).max())
    worst = max(float(np.abs(runs[k].e[sel, axis]).max()) for k in _present(runs))
    lim = 1.15 * max(band, min(worst, 3 * band))
    ax_s.set(ylim=(-lim, lim), title=f"steady state, t in [{steady[0]:.3g}, {steady[1]:.3g}] s")
    ax_x.legend(fontsize=8, ncols=4, loc="upper right")
    ax_e.legend(fontsize=8, ncols=4, loc="upper right")
    fig.suptitle(title or f"Figure {4 + axis}: trajectory and error in the $x_{i}$ direction")
    return fig


def plot_estimates(run: Run, title: str | None = None) -> Figure:
    """Figure 6: every element of the networks' H_x, C_x, g_x against Pinocchio's true values,
    and their relative errors over time."""
    m = run.gx_true.shape[1]
    t = run.t_model
    cols = max(m * m, m + 1)
    fig = Figure(figsize=(3.0 * cols, 8.5), layout="constrained")
    grid = fig.add_gridspec(3, cols)
    units = {"Hx": "kg", "Cx": "kg/s", "gx": "N"}
    names = {"Hx": "H_x", "Cx": "C_x", "gx": "g_x"}
    for row, name in enumerate(("Hx", "Cx")):
        true, est = run[f"{name}_true"], run[f"{name}_hat"]
        for j in range(m * m):
            a, b = divmod(j, m)
            ax = fig.add_subplot(grid[row, j])
            ax.plot(t, true[:, a, b], color=PALETTE["desired"], lw=1.0, label="Pinocchio (ideal)")
            ax.plot(t, est[:, a, b], color=PALETTE["fttpnn"], lw=1.0, label="network estimate")
            ax.set(
                title=f"${names[name]}[{a + 1},{b + 1}]$", xlabel="t [s]", ylabel=f"[{units[name]}]"
            )
    for a in range(m):
        ax = fig.add_subplot(grid[2, a])
        ax.plot(t, run.gx_true[:, a], color=PALETTE["desired"], lw=1.0, label="Pinocchio (ideal)")
        ax.plot(t, run.gx_hat[:, a], color=PALETTE["fttpnn"], lw=1.0, label="network estimate")
        ax.set(title=f"$g_x[{a + 1}]$", xlabel="t [s]", ylabel="[N]")
    ax.legend(fontsize=8)
    ax = fig.add_subplot(grid[2, m:])
    for name, style in (("Hx", "-"), ("Cx", "--"), ("gx", ":")):
        true, est = run[f"{name}_true"], run[f"{name}_hat"]
        axes = tuple(range(1, true.ndim))
        scale = np.sqrt(np.sum(true**2, axis=axes))
        err = np.sqrt(np.sum((est - true) ** 2, axis=axes))
        # C_x is zero at rest (t = 0): no relative error is defined there.
        rel = np.divide(err, scale, out=np.full_like(err, np.nan), where=scale > 0)
        ax.plot(t, rel, color=PALETTE["fttpnn"], ls=style, lw=1.2, label=f"${names[name]}$")
    ax.axhline(1.0, color="0.6", lw=0.6)
    ax.set(
        yscale="log",
        xlabel="t [s]",
        ylabel=r"$\|\hat{M} - M\|_F / \|M\|_F$ [-]",
        title="relative estimate error",
    )
    ax.legend(fontsize=8)
    fig.suptitle(
        title or "Figure 6: FTTP-NN network estimates of $H_x$, $C_x$, $g_x$ vs. true values"
    )
    return fig


def plot_velocity(runs: Mapping[str, Run]) -> Figure:
    """Figure 7: tip velocity dx against dx_d: the first 0.1 s at full scale (FTTP-NN's start
    reaches tens of m/s), the whole run clipped to the desired range, and the steady-state
    velocity error."""
    ref = next(iter(runs.values()))
    m = ref.dx.shape[1]
    _, steady = spans(ref)
    start = (0.0, min(0.1, float(ref.t[-1])))
    fig = Figure(figsize=(13, 3.6 * m), layout="constrained")
    axes = fig.subplots(m, 3, squeeze=False)
    amp = float(np.abs(ref.dxd).max())
    for i in range(m):
        a0, a1, a2 = axes[i]
        for ax, span in ((a0, start), (a1, None)):
            _line(ax, ref.t, ref.dxd[:, i], "desired", span, ls="--")
        for key in _present(runs):
            run = runs[key]
            _line(a0, run.t, run.dx[:, i], key, start)
            _line(a1, run.t, run.dx[:, i], key)
            _line(a2, run.t, run.dxd[:, i] - run.dx[:, i], key, steady)
        label = f"$\\dot x_{i + 1}$ [m/s]"
        a0.set(xlabel="t [s]", ylabel=label, title=f"$\\dot x_{i + 1}$, first {start[1]:.3g} s")
        a1.set(
            xlabel="t [s]",
            ylabel=label,
            ylim=(-2.0 * amp, 2.0 * amp),
            title=f"$\\dot x_{i + 1}$, whole run (clipped to 2 x desired amplitude)",
        )
        a2.set(
            xlabel="t [s]",
            ylabel=f"$\\dot e_{i + 1}$ [m/s]",
            title=f"velocity error, t in [{steady[0]:.3g}, {steady[1]:.3g}] s",
        )
    axes[0, 1].legend(fontsize=8, ncols=2)
    fig.suptitle("Figure 7: velocity tracking $\\dot x$ vs. $\\dot x_d$")
    return fig


def plot_torque(runs: Mapping[str, Run], title: str | None = None) -> Figure:
    """Figure 8: joint torques on a symmetric log scale (FTTP-NN's ~6e4 N m start next to
    steady tens of N m): the first 0.1 s and the whole run."""
    ref = next(iter(runs.values()))
    n = ref.tau.shape[1]
    start = (0.0, min(0.1, float(ref.t[-1])))
    fig = Figure(figsize=(12, 3.8 * n), layout="constrained")
    axes = fig.subplots(n, 2, squeeze=False)
    for j in range(n):
        for ax, span, where in (
            (axes[j, 0], start, f"first {start[1]:.3g} s"),
            (axes[j, 1], None, "whole run"),
        ):
            for key in _present(runs, (*COMPARED, "ctc")):
                _line(ax, runs[key].t, runs[key].tau[:, j], key, span)
            ax.set_yscale("symlog", linthresh=10.0)
            ax.axhline(0.0, color="0.6", lw=0.6)
            ax.set(
                xlabel="t [s]",
                ylabel=rf"$\tau_{j + 1}$ [N m] (symlog)",
                title=f"joint {j + 1} torque, {where}",
            )
    axes[0, 1].legend(fontsize=8, ncols=2)
    fig.suptitle(title or "Figure 8: control inputs of joint 1 and joint 2")
    return fig

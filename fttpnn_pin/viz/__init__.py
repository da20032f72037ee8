"""Figures: the paper's Figures 3-11, any arm's figures and one run's figure by kind
(:func:`plot_run`). Built on Figure objects: nothing here changes a backend or rcParams.
The meshcat replay is :mod:`fttpnn_pin.viz.replay`."""

from __future__ import annotations

from .any_arm import plot_path_3d, write_figures
from .paper import plot_axis, plot_estimates, plot_path, plot_torque, plot_velocity
from .run_plot import PLOT_KINDS, plot_run
from .studies import SWEEP_COLOURS, plot_errors, plot_sweep
from .style import (
    LABELS,
    MAX_POINTS,
    PALETTE,
    SVG_HASH_SALT,
    Span,
    abs_error_axes,
    draw_funnel,
    draw_line,
    line_width,
    present,
    save,
    spans,
    start_span,
    thin,
    window,
    zero_line,
)

__all__ = [
    "LABELS",
    "MAX_POINTS",
    "PALETTE",
    "PLOT_KINDS",
    "SVG_HASH_SALT",
    "SWEEP_COLOURS",
    "Span",
    "abs_error_axes",
    "draw_funnel",
    "draw_line",
    "line_width",
    "plot_axis",
    "plot_errors",
    "plot_estimates",
    "plot_path",
    "plot_path_3d",
    "plot_run",
    "plot_sweep",
    "plot_torque",
    "plot_velocity",
    "present",
    "save",
    "spans",
    "start_span",
    "thin",
    "window",
    "write_figures",
    "zero_line",
]

"""Run.plot(kind) delegates to viz.plot_run, and each figure draws the run's own numbers."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from fttpnn_pin import apply_overrides, paper_scenario, simulate
from fttpnn_pin.sim.results import Run
from fttpnn_pin.viz import LABELS, PLOT_KINDS, plot_run


@pytest.fixture(scope="module")
def fttpnn_run() -> Run:
    return simulate(apply_overrides(paper_scenario(), ["timing.duration=0.05"]), "fttpnn")


def _line(fig: Figure, label: str, panel: int = 0) -> tuple[np.ndarray, np.ndarray]:
    (line,) = [ln for ln in fig.axes[panel].lines if ln.get_label() == label]
    return np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float)


def _on_series(t: np.ndarray, y: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> None:
    """Every drawn point (xs, ys) is a sample (t_k, y_k) of the run, and both ends are drawn."""
    k = np.searchsorted(t, xs)
    assert np.array_equal(t[k], xs) and np.array_equal(y[k], ys)
    assert xs[0] == t[0] and xs[-1] == t[-1]


def test_axis_figure_draws_x_and_the_funnel_of_the_run(fttpnn_run: Run) -> None:
    fig = fttpnn_run.plot("axis", axis=1)
    xs, ys = _line(fig, LABELS["fttpnn"], panel=0)
    _on_series(fttpnn_run.t, fttpnn_run.x[:, 1], xs, ys)
    xs, ys = _line(fig, LABELS["desired"], panel=0)
    _on_series(fttpnn_run.t, fttpnn_run.xd[:, 1], xs, ys)
    xs, ys = _line(fig, LABELS["funnel"], panel=1)  # |e_2| against the bound on it
    _on_series(fttpnn_run.t, fttpnn_run.bound_hi[:, 1], xs, ys)


def test_torque_figure_draws_every_joints_torque(fttpnn_run: Run) -> None:
    fig = fttpnn_run.plot("torque")
    drawn = [
        np.asarray(ln.get_ydata(), dtype=float)
        for ax in fig.axes
        for ln in ax.lines
        if ln.get_label() == LABELS["fttpnn"]
    ]
    for joint in range(fttpnn_run.tau.shape[1]):
        assert any(d.size and np.isin(d, fttpnn_run.tau[:, joint]).all() for d in drawn), (
            f"joint {joint + 1}'s torque is not drawn"
        )


def test_run_plot_is_plot_run(fttpnn_run: Run) -> None:
    for kind in PLOT_KINDS:
        mine, theirs = fttpnn_run.plot(kind), plot_run(fttpnn_run, kind)
        assert [ax.get_title() for ax in mine.axes] == [ax.get_title() for ax in theirs.axes]
        assert mine.get_suptitle() == theirs.get_suptitle()


def test_unknown_kinds_and_missing_estimates_are_refused(fttpnn_run: Run) -> None:
    with pytest.raises(ValueError, match="unknown plot kind 'bode'; choose one of path, axis"):
        fttpnn_run.plot("bode")
    pid = simulate(apply_overrides(paper_scenario(), ["timing.duration=0.02"]), "pid")
    with pytest.raises(ValueError, match="no network estimates"):
        pid.plot("estimates")

"""Figures from short real runs: written, not blank, deterministic, one colour per controller."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
from matplotlib.figure import Figure

from fttpnn_pin.scenario import apply_overrides, paper_scenario
from fttpnn_pin.sim.results import Run
from fttpnn_pin.sim.run import simulate
from fttpnn_pin.viz import paper as plots
from fttpnn_pin.viz import studies as plots_studies
from fttpnn_pin.viz import style


@pytest.fixture(scope="module")
def runs() -> dict[str, Run]:
    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.12"])
    return {c: simulate(scenario, c) for c in ("fttpnn", "pid", "robust", "ctc")}


@pytest.fixture(scope="module")
def sweep() -> dict[float, Run]:
    base = paper_scenario()
    return {
        T: simulate(apply_overrides(base, ["timing.duration=0.12", f"funnel.T={T}"]), "fttpnn")
        for T in (0.5, 1.0, 2.0)
    }


def _figures(runs: dict[str, Run], sweep: dict[float, Run]) -> dict[str, Figure]:
    return {
        "path": plots.plot_path(runs),
        "x1": plots.plot_axis(runs, 0),
        "x2": plots.plot_axis(runs, 1),
        "estimates": plots.plot_estimates(runs["fttpnn"]),
        "velocity": plots.plot_velocity(runs),
        "torque": plots.plot_torque(runs),
        "errors": plots_studies.plot_errors(runs),
        "T": plots_studies.plot_sweep(sweep, "T", "s", note="a note"),
    }


def test_every_figure_is_written_non_trivial_and_deterministic(
    runs: dict[str, Run], sweep: dict[float, Run], tmp_path: Path
) -> None:
    first = _figures(runs, sweep)
    for name, fig in first.items():
        path = style.save(fig, tmp_path / f"{name}.png")
        assert path.stat().st_size > 20_000, name
        pixels = mpimg.imread(path)[..., :3]
        assert pixels.std() > 0.05, f"{name} is (nearly) one colour"
        assert fig.get_suptitle(), f"{name} has no title"
        for ax in fig.axes:
            if ax.lines:
                assert ax.get_xlabel() and ax.get_ylabel(), f"{name}: an axis lacks labels"
    again = _figures(runs, sweep)
    for name, fig in again.items():
        path = style.save(fig, tmp_path / f"{name}_again.png")
        assert path.read_bytes() == (tmp_path / f"{name}.png").read_bytes(), name


def test_png_carries_no_software_stamp(runs: dict[str, Run], tmp_path: Path) -> None:
    data = style.save(plots.plot_torque(runs), tmp_path / "t.png").read_bytes()
    assert b"matplotlib" not in data.lower()


def test_each_controller_has_one_colour_everywhere(
    runs: dict[str, Run], sweep: dict[float, Run]
) -> None:
    seen: dict[str, set[str]] = {}
    for fig in _figures(runs, sweep).values():
        for ax in fig.axes:
            for line in ax.lines:
                seen.setdefault(line.get_label(), set()).add(line.get_color())
    for key in ("fttpnn", "pid", "robust"):
        assert seen[style.LABELS[key]] == {style.PALETTE[key]}, key
    assert len({style.PALETTE[k] for k in ("fttpnn", "pid", "robust", "ctc")}) == 4


def test_estimates_figure_has_a_panel_per_element(runs: dict[str, Run]) -> None:
    fig = plots.plot_estimates(runs["fttpnn"])
    titles = {ax.get_title() for ax in fig.axes}
    for name in ("H_x", "C_x"):
        for a in (1, 2):
            for b in (1, 2):
                assert f"${name}[{a},{b}]$" in titles
    assert {"$g_x[1]$", "$g_x[2]$"} <= titles


def test_sweep_draws_each_member_with_its_own_funnel(sweep: dict[float, Run]) -> None:
    fig = plots_studies.plot_sweep(sweep, "T", "s")
    ax = fig.axes[0]
    labelled = [line.get_label() for line in ax.lines if not line.get_label().startswith("_")]
    assert labelled == ["$T = 0.5$ s", "$T = 1$ s", "$T = 2$ s"]
    colours = {line.get_color() for line in ax.lines if line.get_linestyle() == "--"}
    assert len(colours) == 3  # one funnel colour per member


def test_thin_keeps_extremes_and_order() -> None:
    rng = np.random.default_rng(0)
    t = np.linspace(0, 10, 200_001)
    y = rng.normal(size=t.size)
    y[12345] = 1e4  # a one-sample spike, like FTTP-NN's first-ms torque
    tt, yy = style.thin(t, y, points=1000)
    assert tt.size <= 2 * 1000 + 1000
    assert yy.max() == y.max() and yy.min() == y.min()
    assert np.all(np.diff(tt) >= 0)
    short_t, short_y = style.thin(t[:100], y[:100])
    assert np.array_equal(short_t, t[:100]) and np.array_equal(short_y, y[:100])


def test_spans_fall_back_to_the_last_half_of_a_short_run(runs: dict[str, Run]) -> None:
    transient, steady = style.spans(runs["fttpnn"])
    end = float(runs["fttpnn"].t[-1])
    assert transient == (0.0, end) and steady == (0.5 * end, end)

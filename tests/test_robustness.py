"""The robustness cases of reproduce: each a valid scenario, and the figures drawn from them."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from fttpnn_pin import apply_overrides, load_scenario, paper_scenario
from fttpnn_pin.control.registry import REGISTRY
from fttpnn_pin.paper.robustness import TORQUE_LIMITS, robustness_cases, robustness_table
from fttpnn_pin.viz.robustness import plot_faults, plot_saturation

CASES, RUNS = robustness_cases()


def test_every_case_is_one_valid_run() -> None:
    names = [r.name for r in RUNS]
    assert len(names) == len(set(names)) == len(CASES)
    assert [c.run for c in CASES] == names
    for spec in RUNS:
        base = paper_scenario() if spec.base == "paper" else load_scenario(spec.base)
        apply_overrides(base, list(spec.overrides))  # raises on a bad override
        assert spec.controller in REGISTRY
    saturated = {c.run: c.value for c in CASES if c.group == "saturation"}
    assert sorted(set(saturated.values())) == sorted(TORQUE_LIMITS)
    # arrays are kept only where Figure 15 draws them
    assert {s.name for s in RUNS if s.keep} == {
        c.run for c in CASES if c.group == "example arm" and "centre" in c.setting
    }


def _summary(outside: float, error: float | None, saturated: float) -> dict[str, Any]:
    return {
        "diverged": None, "settling_time": None, "max_abs_error_after_T": error,
        "max_error_norm_after_T": None if error is None else 1.25 * error,
        "time_outside_funnel": outside, "peak_torque_cmd": 1e4, "peak_torque": 100.0,
        "saturated_fraction": saturated,
        "velocity_limit_violations": 3, "worst_velocity_ratio": 2.5,
        "position_limit_violations": 0, "worst_position_excess": 0.0,
        "extra": {"estimate_growth": 12.0},
    }  # fmt: skip


def test_the_table_reads_each_number_from_its_summary() -> None:
    summaries: dict[str, Any] = {c.run: _summary(1.5, 0.02, 0.25) for c in CASES}
    first = CASES[0]
    summaries[first.run] = {"diverged": {"time": 0.5, "step": 1, "reason": "x"}}
    table = robustness_table(CASES, summaries)
    head = table.headers
    rows = [dict(zip(head, r, strict=True)) for r in table.rows]
    assert rows[0]["status"] == "diverged at t = 0.5 s"
    assert rows[1]["time outside funnel [s]"] == "1.5"
    assert rows[1]["saturated [%]"] == "25"
    assert rows[1]["max ||e|| t>=T [m]"] == "0.025"  # the Euclidean max, not the per-axis 0.02
    assert rows[1]["peak |tau_cmd| [N m]"] == "1e+04" and rows[1]["peak |tau| [N m]"] == "100"
    assert rows[1]["joint limits exceeded"] == "speed x2.5"
    assert rows[1]["max |H_hat| / |H| [-]"] == "12"


@pytest.mark.parametrize("error", [0.02, None])
def test_figures_draw_with_or_without_errors_after_T(error: float | None) -> None:
    summaries = {c.run: _summary(1.0, error, 0.5) for c in CASES}
    for fig in (plot_saturation(CASES, summaries), plot_faults(CASES, summaries, 0.03)):
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        pixels = np.asarray(canvas.buffer_rgba())[..., :3] / 255.0
        assert pixels.std() > 0.05
    saturation = plot_saturation(CASES, summaries)
    scale = saturation.axes[1].get_yscale()
    assert scale == ("log" if error is not None else "linear")
    assert math.isfinite(saturation.axes[0].get_ylim()[1])

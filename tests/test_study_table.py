"""results.csv and the Wilson interval."""

from __future__ import annotations

import csv
import io

import pytest

from fttpnn_pin.study.study_table import (
    METRICS,
    funnel_held,
    results_csv,
    row_status,
    wilson_interval,
)


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [(0, 10, 0.0, 0.2775), (5, 10, 0.2366, 0.7634), (10, 10, 0.7225, 1.0), (1, 1, 0.2065, 1.0),
     (45, 50, 0.7864, 0.9565)],
)  # fmt: skip
def test_wilson_interval_matches_the_textbook(k: int, n: int, low: float, high: float) -> None:
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=1e-4) and hi == pytest.approx(high, abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_status_and_funnel_held() -> None:
    assert row_status({"diverged": None, "failed": None}) == "ok"
    assert row_status({"diverged": {"time": 1.0}, "failed": None}) == "diverged"
    assert row_status({"diverged": None, "failed": "boom"}) == "failed"
    assert funnel_held({"diverged": None, "time_outside_funnel": 0.0})
    assert not funnel_held({"diverged": None, "time_outside_funnel": 0.1})
    assert not funnel_held({"diverged": {"time": 1.0}, "time_outside_funnel": 0.0})


def test_results_csv_has_a_row_per_run_in_order(tmp_path) -> None:
    from test_study_file import GOOD

    from fttpnn_pin.study.expand import expand
    from fttpnn_pin.study.study_file import load_study

    path = tmp_path / "s.toml"
    path.write_text(GOOD)
    runs = expand(load_study(path))[:3]
    summaries = {
        runs[0].id: {"diverged": None, "failed": None, "time_outside_funnel": 0.0,
                     "settling_time": None, "peak_torque": 12.5},
        runs[1].id: {"diverged": {"time": 0.25, "reason": "|tau| big"}, "failed": None},
        runs[2].id: {"diverged": None, "failed": "refused"},
    }  # fmt: skip
    text = results_csv(runs, summaries, {runs[0].id: 0.5})
    rows = list(csv.DictReader(io.StringIO(text)))
    assert [r["run_id"] for r in rows] == [r.id for r in runs]
    assert set(METRICS) <= set(rows[0])
    assert rows[0]["status"] == "ok" and rows[0]["funnel_held"] == "1"
    assert rows[0]["peak_torque"] == "12.5" and rows[0]["settling_time"] == ""
    assert rows[0]["wall_time"] == "0.5" and rows[1]["wall_time"] == ""
    assert rows[1]["diverged_time"] == "0.25" and rows[1]["diverged_reason"] == "|tau| big"
    assert rows[2]["status"] == "failed" and rows[2]["failed_reason"] == "refused"
    assert rows[0]["plant.mass_scale"] == repr(dict(runs[0].drawn)["plant.mass_scale"])
    assert rows[0]["seed"] == str(runs[0].scenario.seed)

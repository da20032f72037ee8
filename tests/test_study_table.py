"""results.csv: a row per run, in the study's order, in a fixed form."""

from __future__ import annotations

import csv
import io

from fttpnn_pin.study.study_table import METRICS, results_csv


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

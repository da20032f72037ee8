"""One definition of each metric: the registry covers the summary, the tables' headers come
from it, and docs/metrics.md is generated from it (``scripts/metric_docs.py --check``)."""

from __future__ import annotations

import subprocess
import sys
import typing
from pathlib import Path

import pytest

from fttpnn_pin.cli.simulate import format_table
from fttpnn_pin.sim.metric_defs import METRIC_DEFS, MetricDef, any_limited, label
from fttpnn_pin.sim.metrics import RunSummary

ROOT = Path(__file__).resolve().parent.parent


def test_metrics_page_is_current() -> None:
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "metric_docs.py"), "--check"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr


def test_every_summary_key_has_one_definition() -> None:
    """Optional keys (a pose's, a redundant arm's, the feasibility verdict) included."""
    assert set(METRIC_DEFS) == set(typing.get_type_hints(RunSummary))


def test_the_readme_links_the_page() -> None:
    assert "docs/metrics.md" in (ROOT / "README.md").read_text()


def _summary(**extra: object) -> dict[str, object]:
    """Every key a summary has, each a number (the headers are what is checked)."""
    s: dict[str, object] = {k: 0.0 for k in METRIC_DEFS}
    s.update(controller="x", funnel_violations=0, feasible=True, infeasible=[],
             actuator_limits=[])  # fmt: skip
    s.update(extra)
    return s


def test_the_compare_table_takes_every_header_from_the_registry() -> None:
    rich = _summary(actuator_limits=["torque_limit"])  # a pose task, a redundant arm, a limit
    head = format_table([rich]).splitlines()[0]
    labels = {d.label for d in METRIC_DEFS.values()}
    shown = [cell.strip() for cell in head.split("  ") if cell.strip()]
    assert set(shown) <= labels, set(shown) - labels
    for key in (
        "max_error_norm_after_T",
        "rms_error_after_T",
        "max_rot_error_norm_after_T",
        "peak_torque_cmd",
        "peak_torque",
        "saturated_fraction",
        "nullspace_drift_max",
    ):
        assert label(key) in shown, key  # fmt: skip


@pytest.mark.parametrize(
    ("rows", "shown"),
    [
        ([{"actuator_limits": ["torque_limit"], "saturated_fraction": 0.0}], True),
        ([{"actuator_limits": [], "saturated_fraction": 0.0}], False),
        ([{"saturated_fraction": 0.2}], True),  # a summary from before actuator_limits
        ([{"diverged": {"time": 0.1}}, {"actuator_limits": []}], False),
        ([None, {"actuator_limits": ["bandwidth"]}], True),
    ],
)
def test_the_saturated_column_follows_the_actuator_not_the_outcome(rows, shown) -> None:
    assert any_limited(rows) is shown


def test_a_definition_names_a_known_norm_and_group() -> None:
    from fttpnn_pin.errors import ConfigError

    with pytest.raises(ConfigError, match=r"METRIC_DEFS\['x'\]\.norm"):
        MetricDef("x", "-", "f", "L2", "m", "-", "error")
    with pytest.raises(ConfigError, match=r"METRIC_DEFS\['x'\]\.group"):
        MetricDef("x", "-", "f", "Euclidean", "m", "-", "errors")

"""Write docs/metrics.md's table of every summary metric from the one registry in code.

    .venv/bin/python scripts/metric_docs.py [--check]

Each key of ``summary.json`` has one :class:`~fttpnn_pin.sim.metric_defs.MetricDef` (its
table header, formula, norm, unit and window) in :data:`fttpnn_pin.sim.metric_defs.METRIC_DEFS`,
the same the tables take their headers from; this script turns them into the tables between
the GENERATED markers. ``--check`` exits 1 when the page is stale (tests/test_metric_docs.py
runs it), so the definitions cannot drift from the code.
"""

from __future__ import annotations

import sys
from pathlib import Path

import generated_region

from fttpnn_pin.sim.metric_defs import GROUPS, METRIC_DEFS

PAGE = Path(__file__).resolve().parent.parent / "docs" / "metrics.md"
BEGIN, END = "<!-- BEGIN GENERATED metrics -->", "<!-- END GENERATED metrics -->"


def _cell(text: str) -> str:
    """A Markdown cell: ``|`` escaped (a norm's bars would end the cell)."""
    return text.replace("|", "\\|")


def generate() -> str:
    """The generated block: a table per group of :data:`GROUPS`."""
    parts = [BEGIN]
    for group, heading in GROUPS.items():
        parts += ["", f"### {heading}", ""]
        parts += ["| key | table header | formula | norm | unit | window |",
                  "|---|---|---|---|---|---|"]  # fmt: skip
        for d in METRIC_DEFS.values():
            if d.group == group:
                header = "(not shown)" if d.label == "-" else f"`{d.label}`"
                cells = (f"`{d.key}`", header, d.formula, d.norm, d.unit, d.window)
                parts.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    parts += ["", END]
    return "\n".join(parts)


def main() -> int:
    return generated_region.main(PAGE, BEGIN, END, generate, __doc__.splitlines()[0])


if __name__ == "__main__":
    sys.exit(main())

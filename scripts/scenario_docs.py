"""Write docs/scenarios.md's key reference from the scenario dataclasses themselves.

    .venv/bin/python scripts/scenario_docs.py [--check]

Every section of a scenario TOML is a frozen dataclass whose Google-style ``Attributes:``
docstring says what each key means and in which unit; this script turns them, with the
paper scenario's values, into the tables between the GENERATED markers. ``--check`` exits 1
when the page is stale (tests/test_docs.py runs it), so the reference cannot drift.
"""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path

import generated_region

from fttpnn_pin import paper_scenario
from fttpnn_pin.scenario import SECTIONS

PAGE = Path(__file__).resolve().parent.parent / "docs" / "scenarios.md"
BEGIN, END = "<!-- BEGIN GENERATED keys -->", "<!-- END GENERATED keys -->"


def attributes(cls: type) -> dict[str, str]:
    """name -> description from the ``Attributes:`` block of ``cls``'s docstring."""
    doc = cls.__doc__ or ""
    block = doc.split("Attributes:", 1)[1] if "Attributes:" in doc else ""
    out: dict[str, str] = {}
    current = None
    for line in block.splitlines():
        m = re.match(r"^\s{4,8}(\w+): (.*)$", line)
        if m and m.group(1) in {f.name for f in dataclasses.fields(cls)}:
            current = m.group(1)
            out[current] = m.group(2).strip()
        elif current and line.strip():
            out[current] += " " + line.strip()
    return out


def _value(v: object, key: str = "") -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if v is None:
        return "(first/second axis)" if key in {"u", "v"} else "(none)"
    return repr(v)


def generate() -> str:
    """The generated block, tables of every section."""
    paper = paper_scenario()
    parts = [BEGIN]
    for section, cls in SECTIONS.items():
        summary = (cls.__doc__ or "").strip().splitlines()[0]
        parts += ["", f"### `[{section}]` — {summary}", ""]
        parts += ["| key | paper scenario | meaning |", "|---|---|---|"]
        docs = attributes(cls)
        for f in dataclasses.fields(cls):
            value = _value(getattr(getattr(paper, section), f.name), f.name)
            text = docs.get(f.name, "").replace("|", "\\|")
            parts.append(f"| `{f.name}` | `{value}` | {text} |")
    parts += ["", END]
    return "\n".join(parts)


def main() -> int:
    return generated_region.main(PAGE, BEGIN, END, generate, __doc__.splitlines()[0])


if __name__ == "__main__":
    sys.exit(main())

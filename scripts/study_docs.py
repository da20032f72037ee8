"""Run the shipped studies and write their tables, figures and timings into docs/studies.md.

    .venv/bin/python scripts/study_docs.py [--jobs 2] [--out results/studies]

Each study runs with ``fttpnn-pin study NAME --jobs N`` from a fresh folder (so the wall time
is the whole study's); its ``study.md`` table and figures are copied between the
``BEGIN MEASURED`` / ``END MEASURED`` markers of docs/studies.md and into docs/figures/.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "studies.md"
FIGURES = ROOT / "docs" / "figures"
BEGIN, END = "<!-- BEGIN MEASURED -->", "<!-- END MEASURED -->"
STUDIES = ("robustness", "gains", "period")


def _cpu() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown CPU"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "studies")
    args = parser.parse_args()
    parts = [BEGIN, "", "## The shipped studies, as measured", ""]
    parts.append(
        f"Run by `scripts/study_docs.py --jobs {args.jobs}` on {date.today().isoformat()}: "
        f"{os.cpu_count()} cores ({_cpu()}); each study from an empty folder, wall time of the "
        "whole command."
    )
    for name in STUDIES:
        out = args.out / name
        shutil.rmtree(out, ignore_errors=True)
        started = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "fttpnn_pin", "study", name, "--out", str(out),
             "--jobs", str(args.jobs)],
            check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        wall = time.perf_counter() - started
        report = (out / "study.md").read_text()
        runs = (out / "results.csv").read_text().count("\n") - 1
        table = report.split("## Funnel held, per grid point and controller\n", 1)[1]
        table = table.split("\n![", 1)[0].strip()
        parts += ["", f"### `{name}`: {runs} runs in {wall:.0f} s on {args.jobs} processes", ""]
        parts += [table, ""]
        for png in sorted(out.glob("*.png")):
            target = FIGURES / f"study_{name}_{png.name}"
            shutil.copyfile(png, target)
            parts += [f"![{name}: {png.stem}](figures/{target.name})", ""]
        print(f"{name}: {runs} runs in {wall:.1f} s", file=sys.stderr)
    parts.append(END)
    text = PAGE.read_text()
    block = "\n".join(parts)
    PAGE.write_text(re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _m: block, text,
                           flags=re.DOTALL))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())

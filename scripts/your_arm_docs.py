"""Regenerate the worked examples of docs/your-arm.md: runs, figures and tables.

    .venv/bin/python scripts/your_arm_docs.py [--reuse]

Runs `compare --plot` on the shipped `double_pendulum` and `ur5_3dof` scenarios into
results/your-arm/<name>/ (``--reuse``: keep runs already there), copies two figures of each
into docs/figures/, and rewrites the tables between the GENERATED markers of the page from
the runs' summary.json files.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
from pathlib import Path

from fttpnn_pin.cli import main as cli
from fttpnn_pin.sim.metric_defs import any_limited, label

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "your-arm.md"
EXAMPLES = {"double_pendulum": ("double_pendulum", 2), "ur5_3dof": ("ur5", 3)}
CONTROLLERS = ("fttpnn", "pid", "robust", "ctc")


def _fmt(v: object) -> str:
    if v is None:
        return "never"
    if isinstance(v, int):
        return str(v)
    return f"{v:.3g}"


COLUMNS = ("settling_time", "max_error_norm_after_T", "rms_error_after_T", "peak_torque_cmd",
           "peak_torque", "funnel_violations", "estimate_errors_after_T")  # fmt: skip
"""The table's summary keys; headers: :func:`fttpnn_pin.sim.metric_defs.label`."""


def table(folder: Path) -> str:
    """Markdown metrics table of the runs in ``folder`` (one sub-folder per controller);
    ``saturated [%]`` after the applied peak when a run's actuator is limited."""
    summaries = [json.loads((folder / n / "summary.json").read_text()) for n in CONTROLLERS]
    keys = list(COLUMNS)
    if any_limited(summaries):
        keys.insert(keys.index("peak_torque") + 1, "saturated_fraction")
    heads = [label("controller"), *(label(k) for k in keys)]
    rows = ["| " + " | ".join(h.replace("|", "\\|") for h in heads) + " |",
            "|" + "---|" * len(heads)]  # fmt: skip
    for name, s in zip(CONTROLLERS, summaries, strict=True):
        cells = [name]
        for key in keys:
            if key == "estimate_errors_after_T":
                est = s[key]
                cells.append(
                    "-" if est is None else ", ".join(f"{est[k]:.2g}" for k in ("Hx", "Cx", "gx"))
                )
            elif key == "saturated_fraction":
                cells.append(_fmt(100 * s[key]))
            else:
                cells.append(_fmt(s[key]))
        rows.append("| " + " | ".join(cells) + " |")
    rows.append("")
    rows.append(
        f"Band: {summaries[-1]['band']} m (the paper's 0.03 scaled by s); 10 s runs at "
        "Ts = 0.05 ms. Definitions: [metrics.md](metrics.md)."
    )
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reuse", action="store_true", help="keep runs already in results/")
    args = parser.parse_args()
    text = PAGE.read_text()
    for config, (short, axis) in EXAMPLES.items():
        out = ROOT / "results" / "your-arm" / config
        fresh = not (args.reuse and (out / "path.png").is_file())
        if fresh and cli(["compare", "--config", config, "--out", str(out), "--plot"]) != 0:
            raise SystemExit(f"compare --config {config} failed")
        shutil.copyfile(out / "path.png", ROOT / "docs" / "figures" / f"your_arm_{short}_path.png")
        shutil.copyfile(
            out / f"axis_{axis}.png",
            ROOT / "docs" / "figures" / f"your_arm_{short}_axis_{axis}.png",
        )
        begin = f"<!-- BEGIN GENERATED {config} -->"
        end = f"<!-- END GENERATED {config} -->"
        block = f"{begin}\n{table(out)}\n{end}"
        pattern = re.compile(re.escape(begin) + ".*?" + re.escape(end), re.DOTALL)
        found = pattern.search(text)
        if found is None:
            raise SystemExit(f"{PAGE} has no {begin} ... {end} block")
        text = text[: found.start()] + block + text[found.end() :]
    PAGE.write_text(text)
    print(f"updated {PAGE}")


if __name__ == "__main__":
    main()

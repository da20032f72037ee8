"""Simulate a short run and write its meshcat replay as one self-contained HTML page.

    python examples/replay_page.py [--duration S] [--out FILE.html]

Open the page in any browser; it plays offline (the arm, the desired path, the tip's trail
and the funnel box around the target).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fttpnn_pin import apply_overrides, paper_scenario, simulate
from fttpnn_pin.viz.replay import write_html_replay


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time [s]")
    parser.add_argument("--out", type=Path, default=Path("results/example_replay.html"))
    args = parser.parse_args()

    scenario = apply_overrides(paper_scenario(), [f"timing.duration={args.duration}"])
    run = simulate(scenario, "fttpnn")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    size = write_html_replay(run, args.out, fps=30.0)
    print(f"wrote {args.out} ({size / 1e6:.2f} MB); open it in a browser")


if __name__ == "__main__":
    main()

"""Run FTTP-NN on the paper's scenario, print its metrics and save three figures.

python examples/run_and_plot.py [--duration S] [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fttpnn_pin import apply_overrides, paper_scenario, simulate
from fttpnn_pin.viz import save


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time [s]")
    parser.add_argument("--out", type=Path, default=Path("results/example_run"))
    args = parser.parse_args()

    scenario = apply_overrides(paper_scenario(), [f"timing.duration={args.duration}"])
    run = simulate(scenario, "fttpnn")  # Pinocchio's ABA plant, 20 kHz controller
    summary = run.summary()
    print(f"{args.duration:g} s simulated in {run.wall_time:.2f} s")
    print(f"settling time into {summary['band']} m: {summary['settling_time']} s")
    print(f"max |e| after T = {summary['preset_time']} s: {summary['max_abs_error_after_T']}")
    print(f"funnel violations: {summary['funnel_violations']}")

    args.out.mkdir(parents=True, exist_ok=True)
    for kind in ("path", "axis", "torque"):
        print("wrote", save(run.plot(kind), args.out / f"{kind}.png"))
    run.save(args.out)  # run.npz, re-integrable with Pinocchio alone


if __name__ == "__main__":
    main()

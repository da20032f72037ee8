"""FTTP-NN against PID, robust and computed-torque control on one scenario, side by side.

    python examples/compare_controllers.py [--duration S] [--set KEY=VALUE ...]

Any scenario value can be changed with --set, e.g. --set funnel.T=0.5.
"""

from __future__ import annotations

import argparse

from fttpnn_pin import CONTROLLERS, SimulationDiverged, apply_overrides, paper_scenario, simulate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time [s]")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()

    scenario = apply_overrides(paper_scenario(), [f"timing.duration={args.duration}", *args.set])
    heads = ("controller", "settle [s]", "max |e_i| t>=T [m]", "peak |tau| [N m]")
    print(" ".join(h.rjust(w) for h, w in zip(heads, (10, 10, 19, 16), strict=True)))
    for name in CONTROLLERS:
        try:
            s = simulate(scenario, name).summary()
        except SimulationDiverged as exc:  # a divergence is a result, not a crash
            print(f"{name:>10} diverged at t = {exc.time:.4g} s ({exc.reason})")
            continue
        settle = "never" if s["settling_time"] is None else f"{s['settling_time']:.3f}"
        after = s["max_abs_error_after_T"]
        after_text = "-" if after is None else f"{after:.2e}"
        print(f"{name:>10} {settle:>10} {after_text:>19} {s['peak_torque']:>16.4g}")


if __name__ == "__main__":
    main()

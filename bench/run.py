"""Speed of the closed loop on the paper scenario: wall time, real-time factor, cost per step.

    .venv/bin/python bench/run.py [--duration S] [--controllers fttpnn pid ...] [--repeat N]

Prints, per controller: wall time of the simulated duration, real-time factor (simulated s
per wall s), cost per control step, ABA calls, and the bare-ABA floor: the time the same
number of `pinocchio.aba` calls take alone, in a plain Python loop. A warm-up run first
absorbs numba's compilation (cached on disk after the first process).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

from fttpnn_pin import apply_overrides, paper_scenario, simulate
from fttpnn_pin.scenario.resolve import arm_for


def aba_floor(calls: int) -> float:
    """Wall time [s] of ``calls`` bare ABA calls on the paper arm from Python."""
    arm = arm_for(paper_scenario())
    model, data = arm.model, arm.new_data()
    q, v, tau = np.array([0.1, 1.5]), np.array([0.2, -0.1]), np.array([1.0, 2.0])
    start = time.perf_counter()
    for _ in range(calls):
        pin.aba(model, data, q, v, tau)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--controllers", nargs="+", default=["fttpnn", "pid", "robust", "ctc"])
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    scenario = apply_overrides(paper_scenario(), [f"timing.duration={args.duration!r}"])
    warm = apply_overrides(scenario, ["timing.duration=0.01"])
    t0 = time.perf_counter()
    for name in args.controllers:
        simulate(warm, name)
    print(f"warm-up (imports done; numba compile or cache load): {time.perf_counter() - t0:.2f} s")
    steps = scenario.timing.steps
    aba_calls = steps * 4 * scenario.timing.plant_substeps
    floor = aba_floor(aba_calls)
    print(
        f"scenario: {args.duration:g} s at Ts = {scenario.timing.control_period * 1e3:g} ms "
        f"-> {steps} control steps, {aba_calls} aba calls; bare-aba floor {floor:.2f} s "
        f"({floor / aba_calls * 1e6:.2f} us/call)"
    )
    print(f"{'controller':>10}  {'wall [s]':>8}  {'RTF':>6}  {'us/step':>8}  {'x floor':>7}")
    for name in args.controllers:
        walls = []
        for _ in range(args.repeat):
            run = simulate(scenario, name)
            walls.append(run.wall_time)
        wall = min(walls)
        print(
            f"{name:>10}  {wall:8.2f}  {args.duration / wall:6.2f}  "
            f"{wall / steps * 1e6:8.1f}  {wall / floor:7.1f}"
        )


if __name__ == "__main__":
    main()

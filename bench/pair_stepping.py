"""Whether the compiled engine steps slower when both cores step: one process alone, then two
at once, alternated.

    .venv/bin/python bench/pair_stepping.py STUDY.toml [--runs 150] [--rounds 3]

Each process prepares the study's first runs, steps a warm-up batch, then steps the rest in
batches of 10 on one thread (``simulate_batch``, their files not kept, as a study's worker
does) and prints its runs' mean engine time (``Run.wall_time``) and mean wall time a run. A
study's floor in the run is the same engine time summed in its workers: if two processes at
once stepped slower than one alone, that floor would be above the floor alone for a reason no
overhead cut could remove. docs/controller.md, section 6, quotes it.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time


def child(study: str, runs: int) -> None:
    """Step ``runs`` of the study's runs (after 10 warm-up ones) and print the means."""
    from fttpnn_pin.sim import prepare, simulate_batch
    from fttpnn_pin.study.expand import expand
    from fttpnn_pin.study.study_file import load_study

    plan = expand(load_study(study))[: runs + 10]
    prepared = [prepare(run.scenario, run.controller) for run in plan]
    simulate_batch(prepared[:10], 1, [False] * 10)
    loop, started = 0.0, time.perf_counter()
    for k in range(10, len(prepared), 10):
        done = simulate_batch(prepared[k : k + 10], 1, [False] * len(prepared[k : k + 10]))
        loop += sum(getattr(run, "wall_time", 0.0) or 0.0 for run in done)
    count = len(prepared) - 10
    wall = time.perf_counter() - started
    print(f"{1e3 * loop / count:.2f} {1e3 * wall / count:.2f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study")
    parser.add_argument("--runs", type=int, default=150)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.study, args.runs)
        return
    command = [sys.executable, __file__, args.study, "--runs", str(args.runs), "--child"]
    print("engine time / wall time a run [ms]")
    for round_ in range(args.rounds):
        alone = subprocess.run(command, check=True, capture_output=True, text=True).stdout
        pair = [subprocess.Popen(command, stdout=subprocess.PIPE, text=True) for _ in range(2)]
        both = [p.communicate()[0].strip() for p in pair]
        print(f"round {round_ + 1}: alone {alone.strip()}; two at once {both[0]} and {both[1]}")


if __name__ == "__main__":
    main()

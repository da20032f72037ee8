"""Speed of the closed loop, as ratios measured in one run (docs/controller.md#speed).

    .venv/bin/python bench/run.py [--duration S] [--controllers fttpnn pid ...] [--repeat N]
                                  [--no-scipy] [--reproduce] [--study] [--study-only]
                                  [--chain-controller NAME] [--chain-only] [--whole-only]
                                  [--plugin-only] [--variants] [--tune] [--batch]
                                  [--goals]

Prints, in one run:

1. sampled mode (the default 20 kHz loop): wall time of the paper scenario per controller on
   the compiled engine, its real-time factor and cost per step, against the floor of the same
   number of bare ``pinocchio.aba`` calls made from Python (timed here, now), and the Python
   reference loop for FTTP-NN on a tenth of the duration;
2. continuous mode: the compiled Dormand-Prince run against scipy's ``solve_ivp`` RK45 on a
   plain numpy right-hand side of the same loop (the package's reference laws, no recording),
   at the same tolerances, with both runs' max |e| after T;
3. the actuator chain: the cost per step of every chain stage (rate limit, saturation,
   speed-torque envelope, lag) with the plant's armature and friction on, against the same
   run with them off, compiled, PID (``--chain-controller``) on the paper arm;
   then the whole arms (``--whole-only`` alone): the shipped UR5 (position + null space,
   pose) and Panda, compiled and Python cost per step against their own Python-ABA floor;
4. the command: ``fttpnn-pin simulate`` of 0.01 s and of ``--duration`` in a fresh process,
   its wall time split into importing Pinocchio, the package's imports, prepare, the
   engine's loop, finish, the summary, saving and the rest, and the run file's size;
5. with ``--reproduce``: the wall time of ``fttpnn-pin reproduce --jobs 2`` against its
   floor (its runs' engine stepping, measured in it, over 2 cores);
6. with ``--study`` (``--study-only``: that alone): a 20-run study on 1 and 2 local
   processes and a 2-worker Dask LocalCluster (``--repeat`` rounds, the three alternated,
   the fastest of each kept), and the speed-ups: of the whole command (imports, starting the
   workers, the figures and report included) and of its run phase (the time the command
   reports for running the runs, worker start-up included), and the serial remainder; then
   a worker's per-run overhead: a warm process's ``run_task`` of the study's first run
   against the compiled loop's own time in it, and its phases one by one (prepare, the
   loop, finish, the summary, the file);
7. a plugin controller's loop (``--plugin-only``: that alone; issue 23's goal: at most
   15 us a step beyond the plugin's own code): a trivial plugin (zero torque, its own time
   clocked inside it) on the compiled plant loop and on the Python one, against the built-in
   PID on both; the compiled plugin loop's step beyond the plugin, and beyond the compiled
   PID's (the call into Python and the record it gets);
8. with ``--variants`` (that alone; issue 31's goal: at most 1.1x): the cost per step of each
   of FTTP-NN's variants (docs/controller.md, "Variants a real drive could run") on the
   compiled engine against plain FTTP-NN's, the runs alternated in one process, the fastest
   of ``--repeat`` each;
9. with ``--tune`` (that alone; issue 32's goal: the tuner's own overhead at most 10 % of
   the runs' time): a 16-trial TPE tune of PID on the paper arm under 200 N m (2 seeds, 2 s
   runs, batches of 4, 2 local processes), its trials per second and runs per second, against
   the study runner's runs per second on the very same runs (one run_runs call, 2 local
   processes); the tuner's own share of its loop (asks, tells, the journal: the loop's time
   outside the runner) and the loop's time beyond the study's (the batches' barriers too).
10. with ``--batch`` (that alone; issue 34): runs per second per core of 0.5 s and 2 s
   paper-arm runs and of 0.5 s runs of the 6-joint UR5 (position + null space), FTTP-NN and
   PID alternated with drawn mass errors: today's single runs one after the other in this
   process (``run_prepared``) against one ``simulate_batch`` of the same runs on 1 and on 2
   threads; each prepared, stepped and finished (prepare and finish in the calling thread,
   counted in every column), the fastest of ``--repeat``; and the stepping alone (the runs'
   own engine times) per core, the floor the batch approaches. The machine is printed first.
11. with ``--goals`` (that alone; issue 34's "must show"): the floor — one 1 s paper-arm
   run's engine time (FTTP-NN and PID alternated, mass drawn in [0.8, 1.2], each run alone in
   this process, the mean of 8 of each, timed just before and just after each command: the
   machine's speed drifts), times the runs, over 2 cores — and against it, each from a fresh
   process (whose runs, their files not kept, skip what only a file holds: the true model log
   of a law without estimates, sim.batch.simulate_batch): the
   whole ``fttpnn-pin study`` of 400 such runs on ``--jobs 2``, on ``--dask local:1`` and
   ``--dask local:2``; and the whole ``fttpnn-pin tune`` of 200 PID trials x 4 seeds of 1 s
   runs (TPE, batches of 8) on ``--jobs 2`` (each with the package's bytecode cached, as an
   installed package has it). For each: its wall time, its ratio to its
   floor, and the workers' share of it (their runs' own wall times over workers x the
   command). Each case's best ratio over ``--repeat`` rounds, the commands alternated
   within a round, then every round's, for the spread the best one hides; and Dask's
   speed-up from each case's best round and round by round (a round's two commands
   run one after the other, where the best rounds may be minutes apart).
"""

from __future__ import annotations

import argparse
import compileall
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import fttpnn_pin
from fttpnn_pin import Scenario, apply_overrides, paper_scenario, simulate
from fttpnn_pin.control import REGISTRY
from fttpnn_pin.control.measurement import measure
from fttpnn_pin.scenario.resolve import arm_for
from fttpnn_pin.sim.engine import reference_point
from fttpnn_pin.sim.setup import prepare
from fttpnn_pin.study.executors import Task


def aba_floor(calls: int, scenario: Scenario | None = None) -> float:
    """Wall time [s] of ``calls`` bare ABA calls from Python on the scenario's arm (default:
    the paper's)."""
    arm = arm_for(scenario or paper_scenario())
    model, data = arm.model, arm.new_data()
    rng = np.random.default_rng(0)
    q, v, tau = (rng.uniform(-1, 1, arm.n) for _ in range(3))
    start = time.perf_counter()
    for _ in range(calls):
        pin.aba(model, data, q, v, tau)
    return time.perf_counter() - start


def scipy_rk45(
    duration: float, rtol: float, atol: float, max_step: float
) -> tuple[float, float, int]:
    """(wall [s], max |e| after T [m], evaluations) of scipy RK45 on the same closed loop."""
    from scipy.integrate import solve_ivp

    scenario = apply_overrides(paper_scenario(), [f"timing.duration={duration!r}"])
    run = prepare(scenario, "fttpnn")
    arm, ctrl, n = run.arm, run.controller, run.arm.n
    data, kin = arm.new_data(), arm.new_data()

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        q, dq = y[:n], y[n : 2 * n]
        s = measure(arm, kin, t, q, dq, reference_point(scenario, run.funnel, t))
        tau, dstate = ctrl.continuous(s, y[2 * n :])
        return np.concatenate([dq, pin.aba(arm.model, data, q, dq, tau), dstate])

    y0 = np.concatenate([run.q0, run.dq0, np.zeros(ctrl.state_size())])
    started = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, duration), y0, method="RK45", rtol=rtol, atol=atol,
                    max_step=max_step, dense_output=True)  # fmt: skip
    wall = time.perf_counter() - started
    T = scenario.funnel.T
    t = np.linspace(T, duration, 20001)
    q = sol.sol(t)[:n]
    xd, _, _ = scenario.trajectory.evaluate(t)
    x = np.array([arm.tip_position(data, qk) for qk in q.T])
    return wall, float(np.abs(xd - x).max()), int(sol.nfev)


# Every stage of the actuator chain and every plant model on, each sized to bind on the paper
# arm under PID (tests/test_actuator_chain.py's FULL settings).
CHAIN = [
    "actuator.rate_limit=[4e4, 3e4]",
    "actuator.torque_limit=[400, 150]",
    "actuator.stall_torque=[300, 200]",
    "actuator.no_load_speed=[3, 4]",
    "actuator.bandwidth=800",
    "actuator.armature=[0.3, 0.1]",
    "actuator.friction=[4, 2]",
    "actuator.friction_velocity=0.05",
    "actuator.viscous=[1.5, 0.5]",
]


def chain_cost(scenario: Scenario, controller: str, repeat: int) -> None:
    """Print the compiled loop's cost per step with the whole actuator chain on and off (the
    two alternated, the fastest of ``repeat`` each: the machine's other load cancels)."""
    steps = scenario.timing.steps
    runs = {"off": scenario, "on": apply_overrides(scenario, CHAIN)}
    walls: dict[str, list[float]] = {"off": [], "on": []}
    for _ in range(repeat):
        for label, run in runs.items():
            walls[label].append(simulate(run, controller, engine="compiled").wall_time or 0.0)
    off, on = min(walls["off"]) / steps * 1e6, min(walls["on"]) / steps * 1e6
    print(
        f"== actuator chain ({controller}, {steps} steps, best of {repeat}): off {off:.3f} "
        f"us/step, on {on:.3f} us/step: {on - off:+.3f} us/step, {100 * (on - off) / off:+.1f} %"
    )


class _Trivial:
    """The bench's plugin: zero torque, and the time spent inside its own calls."""

    name = "bench_trivial"
    label = "trivial plugin (bench)"
    last: _Trivial | None = None  # the instance the last run built (its clock is read after)

    def __init__(self, params: dict) -> None:
        self.own = 0.0

    def start(self, setup: object) -> None:
        self.zero = np.zeros(2)
        _Trivial.last = self

    def torque(self, m: object) -> np.ndarray:
        started = time.perf_counter()
        out = self.zero
        self.own += time.perf_counter() - started
        return out


def plugin_loop(duration: float, repeat: int) -> None:
    """Print a trivial plugin's cost per step beyond its own code on both engines, against
    PID on both (fastest of ``repeat``, the four alternated)."""
    from fttpnn_pin.control import register_controller

    if "bench_trivial" not in REGISTRY:
        register_controller(_Trivial)
    scenario = apply_overrides(paper_scenario(), [f"timing.duration={duration!r}"])
    steps = scenario.timing.steps
    cost: dict[str, list[float]] = {}
    for _ in range(repeat):
        for engine in ("compiled", "python"):
            run = simulate(scenario, "bench_trivial", engine=engine)
            assert _Trivial.last is not None and run.meta["engine"] == engine
            own = _Trivial.last.own / steps * 1e6
            cost.setdefault(f"plugin {engine}", []).append((run.wall_time or 0.0) / steps * 1e6)
            cost.setdefault(f"own {engine}", []).append(own)
            wall = simulate(scenario, "pid", engine=engine).wall_time or 0.0
            cost.setdefault(f"pid {engine}", []).append(wall / steps * 1e6)
    best = {k: min(v) for k, v in cost.items()}
    beyond = best["plugin compiled"] - best["own compiled"]
    print(f"== plugin loop ({steps} steps, best of {repeat})")
    print(
        f"trivial plugin, compiled plant loop {best['plugin compiled']:.2f} us/step, its own "
        f"code {best['own compiled']:.2f}: {beyond:.2f} us/step beyond it (goal <= 15: "
        f"{'met' if beyond <= 15 else 'NOT met'}); {beyond - best['pid compiled']:.2f} beyond "
        f"the compiled PID's {best['pid compiled']:.2f} (the call into Python and its record)"
    )
    print(
        f"trivial plugin, Python loop {best['plugin python']:.1f} us/step "
        f"({best['plugin python'] / best['plugin compiled']:.0f}x); PID on the Python loop "
        f"{best['pid python']:.1f}"
    )


VARIANTS = {
    "implicit (V1)": ["fttpnn.discretization='implicit'"],
    "command filter 100 Hz (V2)": ["fttpnn.command_filter_hz=100"],
    "boundary layer 0.01 m/s (V3)": ["fttpnn.boundary_layer=0.01"],
    "V1 + V2": ["fttpnn.discretization='implicit'", "fttpnn.command_filter_hz=100"],
}


def variant_cost(scenario: Scenario, repeat: int) -> None:
    """Print each FTTP-NN variant's compiled cost per step against plain FTTP-NN's (the runs
    alternated, the fastest of ``repeat`` each: the machine's other load cancels)."""
    steps = scenario.timing.steps
    runs = {"FTTP-NN (37), explicit": scenario}
    runs.update({label: apply_overrides(scenario, sets) for label, sets in VARIANTS.items()})
    walls: dict[str, list[float]] = {label: [] for label in runs}
    for _ in range(repeat):
        for label, run in runs.items():
            walls[label].append(simulate(run, "fttpnn", engine="compiled").wall_time or 0.0)
    base = min(walls["FTTP-NN (37), explicit"]) / steps * 1e6
    print(f"== FTTP-NN's variants, compiled ({steps} steps, best of {repeat}; goal <= 1.1x)")
    for label, wall in walls.items():
        cost = min(wall) / steps * 1e6
        print(f"{label:>30}: {cost:6.3f} us/step  {cost / base:5.3f}x")


BATCH_CASES = (("paper", 0.5, 8), ("paper", 2.0, 4), ("ur5", 0.5, 4))
"""(scenario, duration [s], runs) of ``--batch``."""


def machine() -> str:
    """The CPU model, the cores this process may use, the platform, Python, numpy and the
    load average over the last minute."""
    import os
    import platform

    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            named = (line for line in fh if line.startswith("model name"))
            model = next(named).split(":", 1)[1].strip()
    except (OSError, StopIteration):
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (f"{model}, {cores} cores for this process, {platform.system()} {platform.machine()}, "
            f"Python {platform.python_version()}, numpy {np.__version__}; load average "
            f"{load:.2f} now (another process's load halves what 2 threads can show)")  # fmt: skip


def batch_throughput(repeat: int) -> None:
    """Item 10 of the module docstring."""
    from fttpnn_pin import load_scenario
    from fttpnn_pin.sim import Run, run_prepared, simulate_batch

    print(f"== batch (issue 34): runs per second per core, best of {repeat}; machine: {machine()}")
    print(f"{'runs of':>20}  {'K':>2}  {'single':>8}  {'batch T=1':>9}  {'batch T=2':>9}  "
          f"{'T=2 / single':>12}  {'stepping alone':>14}")  # fmt: skip
    for name, duration, count in BATCH_CASES:
        base = paper_scenario() if name == "paper" else load_scenario(name)
        base = apply_overrides(base, [f"timing.duration={duration!r}"])
        rng = np.random.default_rng(34)
        scenarios = [apply_overrides(base, [f"plant.mass_scale={float(s)!r}"])
                     for s in rng.uniform(0.8, 1.2, count)]  # fmt: skip
        controllers = ["fttpnn" if i % 2 == 0 else "pid" for i in range(count)]
        prepare(scenarios[0], controllers[0])  # the arm, its reference and checks, kept
        rates: dict[str, float] = {}
        stepping = np.inf
        for _ in range(repeat):
            for label, threads in (("single", 0), ("batch T=1", 1), ("batch T=2", 2)):
                started = time.perf_counter()
                runs = [prepare(s, c) for s, c in zip(scenarios, controllers, strict=True)]
                if threads == 0:
                    done: list = [run_prepared(r) for r in runs]
                else:
                    done = simulate_batch(runs, threads=threads)
                wall = time.perf_counter() - started
                assert all(isinstance(r, Run) for r in done)
                per_core = count / wall / max(threads, 1)
                rates[label] = max(rates.get(label, 0.0), per_core)
                if threads == 0:
                    stepping = min(stepping, sum(r.wall_time or 0.0 for r in done))
        arm = "paper arm" if name == "paper" else f"{name} (6 joints)"
        print(f"{arm + f' {duration:g} s':>20}  {count:>2}  {rates['single']:8.2f}  "
              f"{rates['batch T=1']:9.2f}  {rates['batch T=2']:9.2f}  "
              f"{rates['batch T=2'] / rates['single']:11.2f}x  "
              f"{count / stepping:14.2f}")  # fmt: skip
    print(
        "(runs/s/core: K runs over the whole call's wall time, over the threads stepping "
        "them (single: 1); stepping alone: K over the single runs' own engine times)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--controllers", nargs="+", default=["fttpnn", "pid", "robust", "ctc"])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--chain-controller", default="pid", help="the actuator chain's run")
    parser.add_argument("--chain-only", action="store_true", help="only the actuator chain")
    parser.add_argument("--no-scipy", action="store_true", help="skip the scipy comparison")
    parser.add_argument("--reproduce", action="store_true", help="also time reproduce --jobs 2")
    parser.add_argument(
        "--study", action="store_true", help="also time a 20-run study on 1, 2 and Dask workers"
    )
    parser.add_argument("--whole-only", action="store_true", help="only the whole arms")
    parser.add_argument("--study-only", action="store_true", help="only the study speed-ups")
    parser.add_argument("--plugin-only", action="store_true", help="only the plugin loop")
    parser.add_argument(
        "--variants", action="store_true", help="only FTTP-NN's variants against FTTP-NN"
    )
    parser.add_argument("--tune", action="store_true", help="only the tuner against the study")
    parser.add_argument("--batch", action="store_true", help="only the batch's throughput")
    parser.add_argument("--goals", action="store_true", help="only issue 34's study and tune")
    args = parser.parse_args()
    if args.goals:
        with tempfile.TemporaryDirectory() as tmp:
            goals(Path(tmp), args.repeat)
        return
    if args.batch:
        simulate(apply_overrides(paper_scenario(), ["timing.duration=0.01"]), "fttpnn")  # imports
        batch_throughput(args.repeat)
        return
    if args.tune:
        with tempfile.TemporaryDirectory() as tmp:
            tune_overhead(Path(tmp), min(args.duration, 2.0))
        return
    scenario = apply_overrides(paper_scenario(), [f"timing.duration={args.duration!r}"])
    simulate(apply_overrides(scenario, ["timing.duration=0.01"]), "fttpnn")  # imports
    steps = scenario.timing.steps
    aba_calls = steps * 4 * scenario.timing.plant_substeps
    if args.chain_only:
        chain_cost(scenario, args.chain_controller, args.repeat)
        return
    if args.whole_only:
        whole_arms(args.duration, args.repeat)
        return
    if args.plugin_only:
        plugin_loop(min(args.duration, 1.0), args.repeat)
        return
    if args.variants:
        variant_cost(scenario, args.repeat)
        return
    if args.study_only:
        with tempfile.TemporaryDirectory() as tmp:
            study_speedup(Path(tmp), args.duration, args.repeat)
        return

    print(f"== sampled mode: {args.duration:g} s at Ts = 0.05 ms, {steps} steps, {aba_calls} ABA")
    floor = aba_floor(aba_calls)
    print(f"bare pin.aba floor from Python: {floor:.3f} s ({floor / aba_calls * 1e6:.3f} us/call)")
    print(f"{'controller':>10}  {'wall [s]':>8}  {'RTF':>6}  {'us/step':>8}  {'/ floor':>7}")
    for name in args.controllers:
        wall = min(simulate(scenario, name, engine="compiled").wall_time or 0.0
                   for _ in range(args.repeat))  # fmt: skip
        print(f"{name:>10}  {wall:8.3f}  {args.duration / wall:6.1f}  "
              f"{wall / steps * 1e6:8.2f}  {wall / floor:7.2f}")  # fmt: skip
    short = apply_overrides(scenario, [f"timing.duration={args.duration / 10!r}"])
    py = simulate(short, "fttpnn", engine="python").wall_time or 0.0
    print(f"Python reference loop, FTTP-NN, {args.duration / 10:g} s: {py:.2f} s "
          f"({py / (steps / 10) * 1e6:.1f} us/step)")  # fmt: skip

    tol = scenario.timing
    print(f"== continuous mode: rtol {tol.rtol:g}, atol {tol.atol:g}, max_step {tol.max_step:g} s")
    cont = apply_overrides(scenario, ['timing.mode="continuous"'])
    runs = [simulate(cont, "fttpnn", engine="compiled") for _ in range(args.repeat)]
    wall = min(r.wall_time or 0.0 for r in runs)
    summary = runs[0].summary()
    meta = runs[0].meta
    print(
        f"compiled DOPRI5: {wall:.3f} s ({meta['steps_accepted']} steps, "
        f"{meta['steps_rejected']} rejected, {meta['evaluations']} evaluations, recorded on "
        f"{steps + 1} grid instants); max |e| after T {summary['max_abs_error_after_T']:.4g} m"
    )
    if not args.no_scipy:
        s_wall, s_err, s_nfev = scipy_rk45(args.duration, tol.rtol, tol.atol, tol.max_step)
        print(
            f"scipy RK45 (numpy right-hand side, no recording): {s_wall:.2f} s "
            f"({s_nfev} evaluations); max |e| after T {s_err:.4g} m"
        )
        print(f"compiled / scipy: {s_wall / wall:.1f}x faster")

    chain_cost(scenario, args.chain_controller, args.repeat)
    whole_arms(args.duration, args.repeat)
    plugin_loop(min(args.duration, 1.0), args.repeat)

    with tempfile.TemporaryDirectory() as tmp:
        command_split(Path(tmp), args.duration)
        if args.reproduce:
            reproduce_floor(Path(tmp))
        if args.study:
            study_speedup(Path(tmp), args.duration, args.repeat)


SPLIT = r"""
import json, sys, time
started = time.perf_counter()
import pinocchio  # noqa: F401
pinocchio_done = time.perf_counter()
from fttpnn_pin.cli.main import main
import fttpnn_pin.commands.comparison as command
import fttpnn_pin.sim.run as run
import fttpnn_pin.sim.results as results
ready = time.perf_counter()
spent = dict.fromkeys(("prepare", "loop", "finish", "summary", "save"), 0.0)

def timed(name, fn):
    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[name] += time.perf_counter() - t
    return wrapper

# the command's own functions, each timed where the command calls it
command.prepare = timed("prepare", command.prepare)
run.run_loop = timed("loop", run.run_loop)  # as run_prepared looks them up
run.finish = timed("finish", run.finish)
command.summarize = timed("summary", command.summarize)
results.Run.save = timed("save", results.Run.save)
code = main(["simulate", *sys.argv[2:], "--out", sys.argv[1]])
print(json.dumps({"code": code, "total": time.perf_counter() - started, "ready": ready - started,
                  "pinocchio": pinocchio_done - started, **spent}), file=sys.stderr)
"""


def command_split(tmp: Path, duration: float) -> None:
    """``fttpnn-pin simulate`` in a fresh process, its time split where it goes: importing
    Pinocchio, the package's imports, prepare (the arm, the reference, its checks), the
    engine's loop, finish (the run's arrays and meta), the summary, writing the run file,
    the rest (argument parsing, staging, printing); then the file's size. The package's
    bytecode is compiled first (an installed package has it; this checkout's environment
    may set PYTHONDONTWRITEBYTECODE)."""
    import json
    import os

    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    script = tmp / "split.py"
    script.write_text(SPLIT)
    print("== the command: fttpnn-pin simulate (fresh process, bytecode cached), best of 3")
    print(f"{'duration':>8}  {'process':>7}  {'pin':>5}  {'package':>7}  {'prepare':>7}  "
          f"{'loop':>6}  {'finish':>6}  {'summary':>7}  {'save':>5}  {'rest':>5}  "
          f"{'file [MB]':>9}")  # fmt: skip
    for seconds in (0.01, duration):
        rounds = []
        out = tmp / f"split_{seconds:g}"
        for _ in range(4):  # the first compiles the bytecode: not counted
            started = time.perf_counter()
            done = subprocess.run(
                [sys.executable, str(script), str(out), "--duration", repr(seconds)],
                env=env, check=True, capture_output=True, text=True,
            )  # fmt: skip
            times = json.loads(done.stderr.strip().splitlines()[-1])
            rounds.append({**times, "process": time.perf_counter() - started})
        best = min(rounds[1:], key=lambda r: r["process"])
        steps = sum(best[k] for k in ("prepare", "loop", "finish", "summary", "save"))
        rest = best["total"] - best["ready"] - steps
        size = (out / "run.npz").stat().st_size / 1e6
        print(f"{seconds:8g}  {best['process']:7.3f}  {best['pinocchio']:5.2f}  "
              f"{best['ready'] - best['pinocchio']:7.3f}  {best['prepare']:7.3f}  "
              f"{best['loop']:6.3f}  {best['finish']:6.3f}  {best['summary']:7.3f}  "
              f"{best['save']:5.3f}  {rest:5.3f}  {size:9.2f}")  # fmt: skip
    print(
        "(seconds; process: the whole fresh process, interpreter start included; pin: "
        "`import pinocchio`)"
    )


def reproduce_floor(tmp: Path) -> None:
    """``fttpnn-pin reproduce --jobs 2`` against its compute floor: the engines' own stepping
    time of its runs (each run's ``loop_time`` in ``wall.json``, measured in this
    reproduction), summed, over the 2 workers."""
    import json

    out = tmp / "repro"
    started = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", "reproduce", "--jobs", "2", "--out", str(out)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    wall = time.perf_counter() - started
    loops = [json.loads(p.read_text()).get("loop_time") for p in out.glob("runs/*/wall.json")]
    stepping = sum(v for v in loops if isinstance(v, (int, float)))
    floor = stepping / 2
    drawing = re.search(r"replay page, in ([0-9.]+) s", done.stderr)
    report = re.search(r"report: ([0-9.]+) s", done.stderr)
    split = "" if drawing is None or report is None else (
        f"; figures and replay page {float(drawing.group(1)):.1f} s, report "
        f"{float(report.group(1)):.1f} s, the runs and start-up the other "
        f"{wall - float(drawing.group(1)) - float(report.group(1)):.1f} s")  # fmt: skip
    print(
        f"== reproduce --jobs 2: {wall:.1f} s, {wall / floor:.2f}x its floor ({len(loops)} "
        f"runs; their engines' stepping {stepping:.1f} s, over 2 cores {floor:.1f} s){split}"
    )


WHOLE = ("ur5", "ur5_pose", "panda")
"""The shipped whole arms: UR5 (6 joints, position + null space; pose) and Panda (7)."""


def whole_arms(duration: float, repeat: int) -> None:
    """Cost per step of the whole arms' loops, compiled and Python, against the floor of as
    many bare ``pinocchio.aba`` calls on the same arm from Python, at each scenario's own
    period (its URDF limits on, the start on the path)."""
    from fttpnn_pin import load_scenario

    print("== whole arms (compiled vs the Python loop vs the Python-ABA floor, FTTP-NN and PID)")
    print(f"{'scenario':>9} {'n':>2} {'m':>2} {'controller':>10}  {'us/step':>8}  "
          f"{'python':>8}  {'floor':>7}  {'/ floor':>7}  {'python /':>8}")  # fmt: skip
    for name in WHOLE:
        base = load_scenario(name)
        scenario = apply_overrides(base, [f"timing.duration={duration!r}"])
        steps = scenario.timing.steps
        calls = steps * 4 * scenario.timing.plant_substeps
        floor = aba_floor(calls, scenario) / steps * 1e6
        arm = arm_for(scenario)
        short = apply_overrides(scenario, [f"timing.duration={duration / 20!r}"])
        for controller in ("fttpnn", "pid"):
            wall = min(simulate(scenario, controller, engine="compiled").wall_time or 0.0
                       for _ in range(repeat)) / steps * 1e6  # fmt: skip
            py = simulate(short, controller, engine="python").wall_time or 0.0
            py = py / short.timing.steps * 1e6
            print(f"{name:>9} {arm.n:>2} {arm.m:>2} {controller:>10}  {wall:8.2f}  {py:8.1f}  "
                  f"{floor:7.2f}  {wall / floor:7.2f}  {py / wall:8.1f}")  # fmt: skip


STUDY = """[study]
name = "bench"
controllers = ["fttpnn", "pid"]
seeds = 5
duration = {duration!r}
[grid]
"actuator.torque_limit" = [200.0, 1000.0]
[random]
"sensor.q_noise" = {{ uniform = [0.0, 1e-4] }}
"""


def study_speedup(tmp: Path, duration: float, repeat: int = 1) -> None:
    """A 20-run study (summaries only) on 1 and 2 local processes and a 2-worker Dask
    LocalCluster, each from a fresh process, ``repeat`` rounds of the three alternated (the
    fastest of each kept: the machine's other load cancels): wall times and the speed-ups,
    measured now; then the per-run overhead of a warm worker (:func:`run_overhead`)."""
    path = tmp / "bench_study.toml"
    path.write_text(STUDY.format(duration=duration))
    where = {"1 process": ["--jobs", "1"], "2 processes": ["--jobs", "2"],
             "Dask local:2": ["--dask", "local:2"]}  # fmt: skip
    walls: dict[str, tuple[float, float]] = {}
    busy: dict[str, float] = {}
    for round_ in range(max(1, repeat)):
        for label, options in where.items():
            out = tmp / f"study_{round_}_{label.replace(' ', '_').replace(':', '')}"
            started = time.perf_counter()
            done = subprocess.run(
                [sys.executable, "-m", "fttpnn_pin", "study", str(path), "--out", str(out),
                 *options],
                check=True, capture_output=True, text=True,
            )  # fmt: skip
            whole = time.perf_counter() - started
            ran = re.search(r"(\d+) runs in ([0-9.]+) s", done.stdout + done.stderr)
            if ran is None:
                raise SystemExit(f"the study printed no run time: {done.stderr[-500:]!r}")
            best = walls.get(label, (np.inf, np.inf))
            if float(ran.group(2)) < best[1]:
                busy[label] = _busy(out, int(options[-1].rpartition(":")[2]), float(ran.group(2)))
            walls[label] = (min(best[0], whole), min(best[1], float(ran.group(2))))
    one, one_runs = walls["1 process"]
    print(f"== study of 20 runs of {duration:g} s (wall time of the whole command; of its runs; "
          f"best of {max(1, repeat)})")  # fmt: skip
    for label, (whole, runs) in walls.items():
        print(f"{label:>14}: {whole:6.1f} s  speed-up {one / whole:4.2f}x;  runs {runs:6.1f} s  "
              f"speed-up {one_runs / runs:4.2f}x;  the rest {whole - runs:4.1f} s;  workers "
              f"busy {100 * busy[label]:3.0f} %")  # fmt: skip
    print(
        "(workers busy: the runs' own wall times over workers x the run phase; the rest of "
        "the run phase is starting, sending, waiting; on a shared machine the runs' own "
        "times grow with the load, so a low speed-up with busy workers is the machine's)"
    )
    run_overhead(tmp, path, max(1, repeat))


def _busy(out: Path, workers: int, run_phase: float) -> float:
    """The share of the run phase the workers spent in runs: the sum of results.csv's
    wall_time (each run's own, in its worker) over workers x the run phase [-]."""
    import csv

    with open(out / "results.csv", newline="") as fh:
        total = sum(float(row["wall_time"]) for row in csv.DictReader(fh) if row["wall_time"])
    return total / (workers * run_phase)


def run_overhead(tmp: Path, study: Path, repeat: int) -> None:
    """Print a warm worker's per-run overhead: what :func:`run_task` spends on the study's
    first run (fttpnn) besides the compiled loop — prepare, finishing the
    logs, the summary, summary.json — as a share of the loop's own time (the fastest of
    ``repeat`` after one run that warms the worker's kept checks)."""
    from fttpnn_pin.study.executors import Task, run_task
    from fttpnn_pin.study.expand import expand
    from fttpnn_pin.study.study_file import load_study

    first = expand(load_study(study))[0]
    task = Task(first.id, first.controller, first.scenario,
                str(tmp / "overhead" / first.id))  # fmt: skip
    run_task(task)  # the worker's first run of this scenario: its checks, kept
    best = min((run_task(task) for _ in range(repeat)), key=lambda r: r["wall_time"])
    wall, loop = best["wall_time"], best["loop_time"]
    print(f"per-run overhead of a warm worker ({first.controller}, {first.scenario.timing.steps}"
          f" steps): task {wall:.3f} s, loop {loop:.3f} s: {wall - loop:.3f} s, "
          f"{100 * (wall - loop) / loop:.1f} % of the loop")  # fmt: skip
    print(
        "  of which, per phase (the fastest of "
        + f"{max(1, repeat)}): "
        + ", ".join(
            f"{name} {1e3 * seconds:.2f} ms" for name, seconds in _phases(task, repeat).items()
        )
    )


def _phases(task: Task, repeat: int) -> dict[str, float]:
    """The phases of a warm worker's run of ``task`` [s], each the fastest of ``repeat``:
    prepare, the engine's loop, finish (the Run and its meta), the summary, and writing
    ``summary.json``."""
    from fttpnn_pin.files import atomic_write_text, json_text
    from fttpnn_pin.sim import finish, run_loop, summarize

    best: dict[str, float] = {}
    folder = Path(task.folder)
    folder.mkdir(parents=True, exist_ok=True)
    for _ in range(max(1, repeat)):
        marks = [time.perf_counter()]
        run = prepare(task.scenario, task.controller)
        marks.append(time.perf_counter())
        looped = run_loop(run)
        marks.append(time.perf_counter())
        result = finish(run, looped)
        marks.append(time.perf_counter())
        summary = summarize(result)
        marks.append(time.perf_counter())
        atomic_write_text(folder / "summary.json", json_text(summary))
        marks.append(time.perf_counter())
        names = ("prepare", "loop", "finish", "summary", "file")
        for name, start, end in zip(names, marks, marks[1:], strict=False):
            best[name] = min(best.get(name, np.inf), end - start)
    return best


TUNE = """
[tune]
name = "bench"
base = "paper"
controller = "pid"
trials = 16
batch = 4
sampler = "tpe"
seed = 1
seeds = 2
duration = {duration!r}
reevaluate = 0
objectives = ["rms_error_after_T"]
constraints = ["feasible"]
[fixed]
"actuator.torque_limit" = 200.0
[space]
"pid.kp" = {{ log_uniform = [10.0, 5000.0] }}
"pid.kd" = {{ log_uniform = [1.0, 300.0] }}
"pid.ki" = {{ log_uniform = [1.0, 5000.0] }}
[random]
"plant.mass_scale" = {{ uniform = [0.9, 1.1] }}
"""


def tune_overhead(tmp: Path, duration: float) -> None:
    """Item 9 of the module docstring."""
    import io

    from fttpnn_pin.study.campaign import run_runs
    from fttpnn_pin.study.executors import LocalPool
    from fttpnn_pin.tune import run_tune, trial_runs

    path = tmp / "bench.toml"
    path.write_text(TUNE.format(duration=duration))
    pool = LocalPool(2)
    try:
        pool.start()  # warm workers for both: neither pays their start
        result = run_tune(path, tmp / "tune", executor=pool, stream=io.StringIO(), report=False)
        runs = [r for t in result.trials for r in trial_runs(result.spec, t.params)]
        started = time.perf_counter()
        run_runs(runs, tmp / "study" / "runs", pool, title="bench", stream=io.StringIO())
        study = time.perf_counter() - started
    finally:
        pool.close()
    trials, loop = len(result.trials), result.loop_wall
    print(f"== tune: {trials} trials x 2 seeds of {duration:g} s (PID, TPE, batches of 4, "
          "2 local processes)")  # fmt: skip
    print(f"tune: {loop:.2f} s, {trials / loop:.2f} trials/s, {len(runs) / loop:.2f} runs/s; "
          f"its runner: {result.runs_wall:.2f} s")  # fmt: skip
    print(f"study runner, the same {len(runs)} runs at once: {study:.2f} s, "
          f"{len(runs) / study:.2f} runs/s")  # fmt: skip
    print(f"tuner's own overhead (loop outside the runner): {100 * result.overhead:.1f} % "
          f"(goal <= 10 %); beyond the study: {100 * (loop / study - 1):.1f} %")  # fmt: skip


GOAL_STUDY = """[study]
name = "goal400"
controllers = ["fttpnn", "pid"]
seeds = 200
duration = 1.0
[random]
"plant.mass_scale" = { uniform = [0.8, 1.2] }
"""

GOAL_TUNE = """[tune]
name = "goal800"
base = "paper"
controller = "pid"
trials = 200
batch = 8
sampler = "tpe"
seed = 1
seeds = 4
duration = 1.0
reevaluate = 0
objectives = ["rms_error"]
constraints = ["feasible"]
[fixed]
"actuator.torque_limit" = 200.0
[space]
"pid.kp" = { log_uniform = [10.0, 5000.0] }
"pid.kd" = { log_uniform = [1.0, 300.0] }
"pid.ki" = { log_uniform = [1.0, 5000.0] }
[random]
"plant.mass_scale" = { uniform = [0.8, 1.2] }
"""


def engine_time(controllers: tuple[str, ...], repeat: int) -> dict[str, float]:
    """One 1 s paper-arm run's engine time per controller [s]: the mean of ``8 * repeat``
    runs each, alternated, each alone in this process (``Run.wall_time``: the compiled
    loop's own time), the mass drawn as the goals' study draws it."""
    from fttpnn_pin.sim import run_prepared

    base = apply_overrides(paper_scenario(), ["timing.duration=1.0"])
    rng = np.random.default_rng(34)
    times: dict[str, list[float]] = {c: [] for c in controllers}
    for scale in rng.uniform(0.8, 1.2, 8 * max(1, repeat)):
        scenario = apply_overrides(base, [f"plant.mass_scale={float(scale)!r}"])
        for controller in controllers:
            times[controller].append(run_prepared(prepare(scenario, controller)).wall_time or 0.0)
    return {c: float(np.mean(v)) for c, v in times.items()}


def _command(args: list[str]) -> tuple[float, str]:
    """A ``fttpnn-pin`` command in a fresh process: its whole wall time [s] and its stderr.

    With Python's bytecode cache, as an installed package has it (pip compiles it) and as
    Python writes it by default: this checkout's environment may set
    PYTHONDONTWRITEBYTECODE, which makes every command compile the package's modules anew
    (0.15-0.2 s of a study's serial time, and as much again in each Dask worker)."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "fttpnn_pin", *args], check=True,
                          capture_output=True, text=True, env=env)  # fmt: skip
    return time.perf_counter() - started, done.stderr


def goals(tmp: Path, repeat: int) -> None:
    """Item 11 of the module docstring."""
    study, tune = tmp / "goal400.toml", tmp / "goal800.toml"
    study.write_text(GOAL_STUDY)
    tune.write_text(GOAL_TUNE)
    print(f"== issue 34's goals; machine: {machine()}")
    cases = {
        "study 400, --jobs 2": (["study", str(study), "--jobs", "2"], 2, ("fttpnn", "pid")),
        "study 400, --dask local:1": (["study", str(study), "--dask", "local:1"], 1,
                                      ("fttpnn", "pid")),
        "study 400, --dask local:2": (["study", str(study), "--dask", "local:2"], 2,
                                      ("fttpnn", "pid")),
        "tune 200 x 4, --jobs 2": (["tune", str(tune), "--jobs", "2"], 2, ("pid",)),
    }  # fmt: skip
    # The machine's speed drifts by 20 % within minutes here, so each command has two
    # floors: its runs timed alone just before it, and its runs' own engine times in their
    # workers (timed in the same minutes, both cores busy); each case keeps its best round
    best: dict[str, tuple[float, float, float, float]] = {}  # wall, alone, in-run, busy
    rounds: dict[str, list[tuple[float, float, float, float]]] = {}  # every round, in order
    engine_time(("fttpnn", "pid"), 1)  # this process's first runs load the arm: not a floor
    # the package's bytecode, which the commands then read as an installed package's
    # (compileall writes it whatever PYTHONDONTWRITEBYTECODE says)
    compileall.compile_dir(Path(fttpnn_pin.__file__).parent, quiet=1)
    for round_ in range(max(1, repeat)):
        for case, (label, (args, workers, controllers)) in enumerate(cases.items()):
            before = engine_time(controllers, 1)
            runs = 400 if args[0] == "study" else 800
            out = tmp / f"round{round_}_case{case}"
            wall, _err = _command([*args, "--out", str(out)])
            after = engine_time(controllers, 1)  # the machine's speed in the command's minutes
            each = float(np.mean([*before.values(), *after.values()]))
            alone = runs * each / 2  # over the 2 cores
            walls, loops = _run_walls(out)
            in_run = sum(loops) / 2
            figures = (wall, alone, in_run, sum(walls) / (workers * wall))
            rounds.setdefault(label, []).append(figures)
            if label not in best or wall / in_run < best[label][0] / best[label][2]:
                best[label] = figures
    print(f"{'':>26}  {'wall':>6}  {'floor alone':>16}  {'floor in the run':>21}  busy")
    for label, (wall, alone, in_run, busy) in best.items():
        print(
            f"{label:>26}: {wall:5.1f} s  {alone:5.1f} s  {wall / alone:4.2f}x  "
            f"{in_run:10.1f} s  {wall / in_run:4.2f}x  {100 * busy:3.0f} %"
        )
    if max(map(len, rounds.values())) > 1:  # the spread the best round hides
        print("every round (wall, / floor alone, / floor in the run):")
        for label, measured in rounds.items():
            cells = "; ".join(f"{w:.1f} s {w / a:.2f}x {w / r:.2f}x" for w, a, r, _b in measured)
            print(f"{label:>26}: {cells}")
    one = best["study 400, --dask local:1"]
    two = best["study 400, --dask local:2"]
    pool = best["study 400, --jobs 2"]
    print(
        f"Dask local:2 against local:1: {one[0] / two[0]:.2f}x the wall time, "
        f"{(one[0] / one[2]) / (two[0] / two[2]):.2f}x on the runs' own engine times (goal >= "
        f"1.8x); --jobs 2 against Dask local:2: {two[0] / pool[0]:.2f}x, "
        f"{(two[0] / two[2]) / (pool[0] / pool[2]):.2f}x (each case's best round)"
    )
    # the best rounds of the two may be different rounds, minutes apart on a drifting host:
    # each round's pair too, the commands run one after the other
    pairs = zip(rounds["study 400, --dask local:1"], rounds["study 400, --dask local:2"],
                strict=True)  # fmt: skip
    print(
        "Dask local:2 against local:1, round by round (wall; engine times): "
        + "; ".join(f"{a[0] / b[0]:.2f}x, {(a[0] / a[2]) / (b[0] / b[2]):.2f}x" for a, b in pairs)
    )
    print(
        "(floor alone: the runs x one run's engine time alone in this process (FTTP-NN and PID "
        "alternated, the mean of 8 each, a full run as simulate makes it), timed just before and "
        "just after the command, / 2 cores; in the "
        "run: the sum of the runs' own engine times in their workers / 2; goals: the study "
        "within 1.2x, the tune within 1.3x; busy: the runs' own wall times over workers x the "
        "whole command; each case's round with the least wall / floor in the run)"
    )


def _run_walls(out: Path) -> tuple[list[float], list[float]]:
    """Each run's own wall time and engine time in its worker [s] (``runs/<id>/wall.json``)."""
    import json

    walls, loops = [], []
    for path in sorted((out / "runs").glob("*/wall.json")):
        times = json.loads(path.read_text())
        if isinstance(times.get("wall_time"), (int, float)):
            walls.append(float(times["wall_time"]))
        if isinstance(times.get("loop_time"), (int, float)):
            loops.append(float(times["loop_time"]))
    return walls, loops


if __name__ == "__main__":
    main()

"""Where a ``fttpnn-pin study`` command's wall time goes, stage by stage (no profiler).

    .venv/bin/python bench/study_timeline.py STUDY.toml --jobs 2 --out DIR [other options]

Runs the command in this process with its stages wrapped (the imports, the announcement and
its timed estimate, the resume check, the pool's start and run, the figures, the report,
closing the pool) and prints, after the command's own output, when each stage started, how
long it took and the CPU time this process spent in it (the pool's run: what the command
itself costs the cores while its workers run), then the runs' own figures from their
``wall.json`` files: the workers' busy time, the stepping alone (the goals' "floor in the
run") and the Python a run beyond its stepping; on Linux, each thread's CPU time as the
executor closes (a Dask cluster's event loop, the recording of the runs in the main
thread). docs/controller.md, section 6, quotes it.
"""

from __future__ import annotations

import time

STARTED = time.perf_counter()

import contextlib  # noqa: E402
import functools  # noqa: E402
import importlib  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

cli = importlib.import_module("fttpnn_pin.cli.main")
campaign = importlib.import_module("fttpnn_pin.study.campaign")
executors = importlib.import_module("fttpnn_pin.study.executors")
IMPORTS = time.perf_counter() - STARTED

stages: dict[str, list[float]] = {}  # name -> [first start, wall, cpu, calls]


def wrap(owner: Any, name: str) -> None:
    """Time every call of ``owner.name`` (wall from this script's start, and CPU)."""
    original: Callable[..., Any] = getattr(owner, name)

    @functools.wraps(original)
    def timed(*args: Any, **kwargs: Any) -> Any:
        wall, cpu = time.perf_counter(), time.process_time()
        try:
            return original(*args, **kwargs)
        finally:
            entry = stages.setdefault(name, [wall - STARTED, 0.0, 0.0, 0])
            entry[1] += time.perf_counter() - wall
            entry[2] += time.process_time() - cpu
            entry[3] += 1

    setattr(owner, name, timed)


threads_at_close: list[tuple[str, float]] = []  # (thread, its CPU [s]) as the executor closes


def thread_times() -> None:
    """Record each thread's CPU time so far, by name (Linux: /proc/self/task): called as the
    executor closes, when a Dask cluster's threads still run; a thread that has ended (the
    figures' import) is counted in the total only."""
    import os
    import threading

    names = {t.native_id: t.name for t in threading.enumerate()}
    tick = os.sysconf("SC_CLK_TCK")
    with contextlib.suppress(OSError):
        for task in Path("/proc/self/task").iterdir():
            fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
            cpu = (int(fields[11]) + int(fields[12])) / tick  # utime + stime
            threads_at_close.append((names.get(int(task.name), f"thread {task.name}"), cpu))


def main() -> None:
    for name in ("announce", "run_runs", "finished_summary", "_figures", "_report"):
        wrap(campaign, name)
    for owner in (executors.LocalPool, executors.DaskExecutor):
        close: Callable[..., Any] = owner.close

        def recorded(self: Any, close: Callable[..., Any] = close) -> None:
            if not threads_at_close:
                thread_times()
            close(self)

        owner.close = recorded
    for name in ("start", "run", "close"):
        wrap(executors.LocalPool, name)
        wrap(executors.DaskExecutor, name)
    with contextlib.suppress(SystemExit):  # the command's exit code: its own output says
        cli.main(["study", *sys.argv[1:]])
    end = time.perf_counter() - STARTED
    print(f"{'imports':>18}: starts   0.00 s, {IMPORTS:6.2f} s", file=sys.stderr)
    for name, (start, wall, cpu, calls) in sorted(stages.items(), key=lambda kv: kv[1][0]):
        print(f"{name:>18}: starts {start:6.2f} s, {wall:6.2f} s in {calls} calls, "
              f"this process's CPU {cpu:.2f} s", file=sys.stderr)  # fmt: skip
    print(f"{'end':>18}: {end:6.2f} s", file=sys.stderr)
    if threads_at_close:
        print("this process's threads as the executor closed (CPU so far): " + ", ".join(
            f"{name} {cpu:.2f} s" for name, cpu in threads_at_close if cpu >= 0.005),
            file=sys.stderr)  # fmt: skip
    out = Path(sys.argv[sys.argv.index("--out") + 1]) if "--out" in sys.argv else None
    if out is None:
        return
    walls, loops = [], []
    for path in sorted((out / "runs").glob("*/wall.json")):
        times = json.loads(path.read_text())
        if isinstance(times.get("loop_time"), (int, float)):
            walls.append(float(times["wall_time"]))
            loops.append(float(times["loop_time"]))
    if walls:
        workers = 2 if "--jobs" not in sys.argv else int(sys.argv[sys.argv.index("--jobs") + 1])
        python = 1e3 * (sum(walls) - sum(loops)) / len(walls)
        print(f"{len(walls)} runs: busy {sum(walls) / workers:.2f} s a worker, stepping alone "
              f"{sum(loops) / workers:.2f} s a worker, Python {python:.2f} ms a run beyond its "
              "stepping", file=sys.stderr)  # fmt: skip


if __name__ == "__main__":
    main()

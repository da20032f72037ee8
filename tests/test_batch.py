"""Many runs per native call (issue 34, fttpnn_pin.sim.batch): a batch's runs are the single
runs' bytes, on any number of threads and in any order; a diverging run is reported in its
place and the others finish; a Ctrl-C stops the batch within a period and raises."""

from __future__ import annotations

import os
import random
import signal
import threading
import time

import pytest

from fttpnn_pin import apply_overrides, load_scenario, paper_scenario
from fttpnn_pin.errors import ConfigError, SimulationDiverged
from fttpnn_pin.sim import (
    DeferredArrays,
    Run,
    batchable,
    native_module,
    prepare,
    run_prepared,
    simulate_batch,
)

pytestmark = pytest.mark.skipif(native_module()[0] is None, reason="no compiled engine")

# (controller, overrides) of the mixed batch: every built-in law and variant, mass errors
# ([plant]), seeded sensor noise, a torque limit binding, a payload, and a continuous-mode
# run (routed around the batch, on today's single path)
MIXED = [
    ("fttpnn", ["plant.mass_scale=1.2", "seed=1", "sensor.q_noise=1e-4"]),
    ("pid", ["actuator.torque_limit=200.0", "plant.mass_scale=0.9"]),
    ("robust", ["seed=2", "sensor.dq_noise=1e-3", "sensor.delay=1"]),
    ("ctc", ["plant.mass_scale=[1.1, 0.8]"]),
    ("fttpnn_aw", ["actuator.torque_limit=150.0", "seed=3", "sensor.q_noise=2e-4"]),
    ("fttpnn", ["fttpnn.discretization='implicit'", "fttpnn.command_filter_hz=100"]),
    ("fttpnn", ["fttpnn.boundary_layer=0.01", "payload.mass=0.5", "payload.time=0.1"]),
    ("pid", ["seed=4", "sensor.q_noise=1e-4", "actuator.rate_limit=2e4"]),
    ("pid", ['timing.mode="continuous"']),
]


def _prepared(cases: list[tuple[str, list[str]]], duration: float = 0.2) -> list:
    base = apply_overrides(paper_scenario(), [f"timing.duration={duration!r}"])
    return [prepare(apply_overrides(base, sets), name) for name, sets in cases]


def _same_run(a: Run, b: Run) -> bool:
    """The same run to the bit: meta, derived names, every array's dtype, shape and bytes."""
    return (
        a.meta == b.meta
        and a.derived == b.derived
        and a.arrays.keys() == b.arrays.keys()
        and all(
            a.arrays[k].dtype == b.arrays[k].dtype
            and a.arrays[k].shape == b.arrays[k].shape
            and a.arrays[k].tobytes() == b.arrays[k].tobytes()
            for k in a.arrays
        )
    )


@pytest.fixture(scope="module")
def singles() -> list[Run]:
    return [run_prepared(p) for p in _prepared(MIXED)]


@pytest.mark.parametrize("threads", [1, 2])
def test_a_mixed_batch_is_its_single_runs_to_the_bit(singles: list[Run], threads: int) -> None:
    runs = _prepared(MIXED)
    # all but the continuous run go through the compiled batch
    assert [batchable(p, native_module()[0]) for p in runs] == [True] * 8 + [False]
    batch = simulate_batch(runs, threads=threads)
    assert len(batch) == len(MIXED)
    for (name, sets), single, got in zip(MIXED, singles, batch, strict=True):
        assert isinstance(got, Run), (name, sets, got)
        assert _same_run(single, got), (name, sets)
        assert got.wall_time is not None and got.wall_time > 0
    # the batch really ran different runs: no two logs alike
    assert len({r.arrays["tau"].tobytes() for r in batch if isinstance(r, Run)}) == len(MIXED)


def test_a_shuffled_batch_gives_each_run_the_same_bytes(singles: list[Run]) -> None:
    order = list(range(len(MIXED)))
    random.Random(34).shuffle(order)
    assert order != sorted(order)
    batch = simulate_batch(_prepared([MIXED[i] for i in order]), threads=2)
    for position, i in enumerate(order):
        got = batch[position]
        assert isinstance(got, Run) and _same_run(singles[i], got), MIXED[i]


def test_a_diverging_run_is_reported_in_its_place_and_the_others_finish() -> None:
    cases = [
        ("pid", []),
        # FTTP-NN's first transient peaks near 5.7e4 N m at t = 4 ms: the guard trips there
        ("fttpnn", ["guard.max_torque=1e4"]),
        ("fttpnn", ["plant.mass_scale=1.1"]),
    ]
    with pytest.raises(SimulationDiverged) as single:
        run_prepared(_prepared(cases)[1])
    assert single.value.step > 0  # not at the first instant: it ran a while
    batch = simulate_batch(_prepared(cases), threads=2)
    bad = batch[1]
    assert isinstance(bad, SimulationDiverged)
    assert (bad.time, bad.step, bad.reason, bad.hint) == (
        single.value.time, single.value.step, single.value.reason, single.value.hint
    )  # fmt: skip
    assert str(bad) == str(single.value)
    for i in (0, 2):
        got = batch[i]
        assert isinstance(got, Run) and _same_run(run_prepared(_prepared(cases)[i]), got)


def test_ctrl_c_stops_a_batch_within_a_period_and_raises() -> None:
    # eight 10 s runs: more than 4 s of stepping on 2 threads, stopped after 0.3 s
    runs = _prepared([("fttpnn", [f"seed={i}", "sensor.q_noise=1e-5"]) for i in range(8)], 10.0)
    sent: list[float] = []

    def press() -> None:
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(0.3, press)
    started = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            simulate_batch(runs, threads=2)
    finally:
        timer.cancel()
    stopped = time.perf_counter()
    assert sent, "the timer never pressed Ctrl-C"
    assert stopped - sent[0] < 0.25, f"stopped {stopped - sent[0]:.3f} s after Ctrl-C"
    assert stopped - started < 1.5
    # the interpreter goes on: a fresh batch runs to its end
    again = simulate_batch(_prepared([("pid", [])], 0.05), threads=1)
    assert isinstance(again[0], Run)


def test_the_whole_ur5_with_its_null_space_is_its_single_runs() -> None:
    base = apply_overrides(load_scenario("ur5"), ["timing.duration=0.1"])
    cases = [
        ("fttpnn", []),
        ("pid", ["seed=5", "sensor.q_noise=1e-4"]),
        ("ctc", ["plant.mass_scale=1.1"]),
        ("robust", []),
    ]

    def made() -> list:
        return [prepare(apply_overrides(base, sets), name) for name, sets in cases]

    singles = [run_prepared(p) for p in made()]
    assert singles[0].meta["n"] == 6 and singles[0].meta["m"] == 3
    assert "nullspace_drift" in singles[0].arrays
    for threads in (1, 2):
        runs = made()
        assert all(batchable(p, native_module()[0]) for p in runs)
        batch = simulate_batch(runs, threads=threads)
        for case, single, got in zip(cases, singles, batch, strict=True):
            assert isinstance(got, Run) and _same_run(single, got), (case, threads)


def test_a_run_not_to_be_saved_has_the_same_arrays_and_summary() -> None:
    """``saved=False`` leaves out only what a file alone holds: the true H_x, C_x, g_x log of
    a law without estimates (every built-in one but FTTP-NN's), and finish's look at whether
    FTTP-NN's own eps could be left out of a file. Every other array, the meta and the
    summary are the single run's to the bit; FTTP-NN keeps its model log (its estimate
    errors compare with it); its derived names keep eps (stored, not rebuilt)."""
    from fttpnn_pin.sim import summarize

    # pid, robust, ctc (limit, noise, delay, mass errors), FTTP-NN without noise: eps derivable
    cases = [MIXED[1], MIXED[2], MIXED[3], (MIXED[0][0], []), MIXED[4]]
    runs = simulate_batch(_prepared(cases), saved=[False] * len(cases))
    alone = [run_prepared(p) for p in _prepared(cases)]
    assert "eps" in alone[3].derived and "eps" not in runs[3].derived
    # pid's eps, the funnel's transform of its e, is made when first read, not before
    assert isinstance(runs[0].arrays, DeferredArrays) and "eps" not in runs[0].arrays._cache
    assert "eps" in runs[0].arrays and runs[0].arrays.shapes()["eps"].shape == runs[0].e.shape
    assert not isinstance(runs[3].arrays, DeferredArrays)  # FTTP-NN's own eps is made
    assert not any(isinstance(run.arrays, DeferredArrays) for run in alone)
    truth = {"Hx_true", "Cx_true", "gx_true"}
    for (name, _sets), lean, full in zip(cases, runs, alone, strict=True):
        assert isinstance(lean, Run) and lean.meta == full.meta
        left_out = set(full.arrays) - set(lean.arrays)
        assert left_out == (set() if name.startswith("fttpnn") else truth), name
        assert all(lean.arrays[k].tobytes() == full.arrays[k].tobytes() for k in lean.arrays)
        assert summarize(lean) == summarize(full)
    assert runs[0].derived == alone[0].derived  # pid's eps is the recorder's: derived anyway
    saved = simulate_batch(_prepared(cases[:1]), saved=[True])[0]
    assert isinstance(saved, Run) and truth <= set(saved.arrays)  # a kept run logs it all
    with pytest.raises(ConfigError, match="saved has 1 entries for 2 runs"):
        simulate_batch(_prepared(cases[:2]), saved=[True])


def test_a_whole_arm_s_unsaved_run_keeps_its_summary_and_null_space_drift() -> None:
    """The UR5 (6 joints, position task, null-space posture term) with PID: its unsaved run
    leaves out the true model log and nothing else; the null-space drift, taken at the model
    log's instants, is still there, and the summary is the single run's."""
    from fttpnn_pin.sim import summarize

    scenario = apply_overrides(load_scenario("ur5"), ["timing.duration=0.05"])
    lean = simulate_batch([prepare(scenario, "pid")], saved=[False])[0]
    full = run_prepared(prepare(scenario, "pid"))
    assert isinstance(lean, Run)
    assert set(full.arrays) - set(lean.arrays) == {"Hx_true", "Cx_true", "gx_true"}
    assert "nullspace_drift" in lean.arrays and "t_model" in lean.arrays
    assert all(lean.arrays[k].tobytes() == full.arrays[k].tobytes() for k in lean.arrays)
    assert summarize(lean) == summarize(full)


def test_bad_threads_and_a_run_given_twice_are_refused_in_one_line() -> None:
    runs = _prepared([("pid", [])], 0.01)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ConfigError, match=r"^threads = .*expected a whole number >= 1$"):
            simulate_batch(runs, threads=bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="given twice") as twice:
        simulate_batch(runs * 2)
    assert "\n" not in str(twice.value)
    assert simulate_batch([]) == []
    assert isinstance(simulate_batch(runs, threads=64)[0], Run)  # at most the cores


def test_the_batch_runs_on_threads_with_the_gil_released() -> None:
    # while a batch steps, another Python thread keeps running (the GIL is free)
    runs = _prepared([("pid", [f"seed={i}"]) for i in range(4)], 2.0)
    ticks = 0
    done = threading.Event()

    def count() -> None:
        nonlocal ticks
        while not done.is_set():
            ticks += 1
            time.sleep(0.001)

    counter = threading.Thread(target=count)
    counter.start()
    started = time.perf_counter()
    try:
        simulate_batch(runs, threads=1)
    finally:
        done.set()
        counter.join()
    assert time.perf_counter() - started > 0.2
    assert ticks > 50


def test_the_engine_refuses_estimates_without_the_true_model_log(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The compiled run takes the true H_x, C_x, g_x log whole or not at all, and not at all
    only without estimates: a log that drops it beside FTTP-NN's estimates is refused in one
    line before a step (the summary's estimate errors would have nothing to compare with)."""
    from fttpnn_pin.sim.engine import native_stepper
    from fttpnn_pin.sim.setup import Prepared

    run = _prepared([("fttpnn", [])], 0.01)[0]
    made = Prepared.new_log

    def without_truth(self: Prepared, truth: bool = True) -> object:
        log = made(self, truth)
        for name in ("Hx_true", "Cx_true", "gx_true"):
            log.model.pop(name)
        return log

    monkeypatch.setattr(Prepared, "new_log", without_truth)
    with pytest.raises(ValueError, match="true model log is Hx_true, Cx_true and gx_true"):
        native_stepper(run, native_module()[0])

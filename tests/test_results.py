"""Run files: round trip, determinism, corrupt input, atomic writes."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from fttpnn_pin.errors import RunFileError
from fttpnn_pin.sim.results import REQUIRED_ARRAYS, Run, load_run


def _run() -> Run:
    rng = np.random.default_rng(0)
    arrays = {k: rng.normal(size=(6, 2)) for k in REQUIRED_ARRAYS}
    arrays["t"] = np.arange(6) * 0.1
    return Run(arrays, {"controller": "pid", "control_period": 0.1, "scenario": {"x": [1, 2]}})


def test_round_trip(tmp_path) -> None:
    run = _run()
    path = run.save(tmp_path, {"rms": 1.5})
    back = load_run(path)
    assert back.meta == run.meta and back.controller == "pid"
    for k in REQUIRED_ARRAYS:
        assert np.array_equal(back[k], run[k])
    assert json.loads((tmp_path / "summary.json").read_text()) == {"rms": 1.5}
    assert load_run(tmp_path).t.shape == (6,)  # a folder works too
    with np.load(path, allow_pickle=False) as data:  # no pickles inside
        assert "meta" in data.files
    umask = os.umask(0)
    os.umask(umask)
    assert os.stat(path).st_mode & 0o777 == 0o666 & ~umask  # what open() would have made


def test_bytes_do_not_depend_on_time(tmp_path, monkeypatch) -> None:
    import time

    a = _run().save(tmp_path / "a").read_bytes()
    later = time.time() + 3 * 365 * 86400  # zip members stamp the local time unless told not to
    monkeypatch.setattr(time, "time", lambda: later)
    monkeypatch.setattr(time, "localtime", lambda secs=None: time.gmtime(later))
    b = _run().save(tmp_path / "b").read_bytes()
    assert a == b


def test_missing_arrays_rejected() -> None:
    with pytest.raises(RunFileError, match="missing arrays"):
        Run({"t": np.zeros(3)}, {})


def test_a_meta_of_the_wrong_form_is_refused_unless_the_package_wrote_it() -> None:
    """Run checks its meta's forms (a string for the funnel's T), except a meta ``finish``
    wrote from a validated scenario (``own_meta``); the arrays' layout is checked either way.
    A run's own Run says so and passes the full check too."""
    from fttpnn_pin import apply_overrides, paper_scenario, simulate

    good = _run()
    bad = {**good.meta, "scenario": {"funnel": {"T": "soon"}}}
    with pytest.raises(RunFileError, match=r"meta\.scenario\.funnel\.T"):
        Run(good.arrays, bad)
    Run(good.arrays, bad, own_meta=True)  # the package's own: not checked again
    with pytest.raises(RunFileError, match="missing arrays"):
        Run({"t": good.t}, good.meta, own_meta=True)
    run = simulate(apply_overrides(paper_scenario(), ["timing.duration=0.01"]), "pid")
    assert run.own_meta
    Run(run.arrays, run.meta)  # what finish wrote passes the check it skipped


def test_bad_files(tmp_path) -> None:
    with pytest.raises(RunFileError, match="not found"):
        load_run(tmp_path / "nope.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip at all")
    with pytest.raises(RunFileError, match="not a readable run file"):
        load_run(junk)
    nometa = tmp_path / "nometa.npz"
    np.savez(nometa, t=np.zeros(2))
    with pytest.raises(RunFileError, match="no 'meta'"):
        load_run(nometa)


def test_failed_write_leaves_nothing(tmp_path, monkeypatch) -> None:
    import fttpnn_pin.sim.results as results

    def boom(handle, payload):
        handle.write(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(results, "_write_npz", boom)
    with pytest.raises(OSError, match="disk full"):
        _run().save(tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_summary_helper_is_summarize() -> None:
    from fttpnn_pin import apply_overrides, paper_scenario, simulate, summarize

    run = simulate(apply_overrides(paper_scenario(), ["timing.duration=0.05"]), "fttpnn")
    assert run.summary() == summarize(run) and run.summary()["controller"] == "fttpnn"

"""Bad input, each class tried as a new user would: one line on stderr, exit 2, no traceback,
nothing left behind — checked in a fresh process per case, before any work is done.

Also: Ctrl-C at any moment (exit 130, one line), a closed stdout pipe, a compare in which one
controller diverges (a result, exit 0), a compare that fails into a used folder (the folder
is left as it was), and a save killed outright (its temporary file is not a result and is
cleaned up by the next command).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from study_helpers import TINY

from fttpnn_pin import paper_urdf
from fttpnn_pin.files import MARKER, STAGE_SUFFIX, TEMP_SUFFIX

PAPER = paper_urdf().read_text()
SHORT = ["--duration", "0.01"]


def _urdf(tmp: Path, old: str, new: str, name: str = "bad.urdf") -> str:
    assert old in PAPER, old
    path = tmp / name
    path.write_text(PAPER.replace(old, new, 1))
    return str(path)


PARALLEL_3R = (
    """<?xml version="1.0"?>
<robot name="parallel_3r"><link name="base"/>
"""
    + "".join(
        f"""<joint name="j{i}" type="revolute"><parent link="{p}"/><child link="l{i}"/>
  <origin xyz="{0 if i == 1 else 0.4} 0 0"/><axis xyz="0 0 1"/>
  <limit lower="-3" upper="3" effort="100" velocity="10"/></joint>
<link name="l{i}"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>
  <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
"""
        for i, p in ((1, "base"), (2, "l1"), (3, "l2"))
    )
    + """<joint name="tj" type="fixed"><parent link="l3"/><child link="tip"/>
  <origin xyz="0.4 0 0"/></joint><link name="tip"/></robot>
"""
)


def _damaged_run(tmp: Path, edit: Callable[[dict[str, np.ndarray]], None], meta: str) -> str:
    """A run.npz whose arrays ``edit`` damages, with ``meta`` as its meta text."""
    t = np.arange(5) * 1e-3
    arrays = {k: np.zeros((5, 2)) for k in ("q", "dq", "tau", "x", "dx", "xd", "dxd", "e", "eps")}
    arrays.update(t=t, bound_lo=-np.ones((5, 2)), bound_hi=np.ones((5, 2)))
    edit(arrays)
    path = tmp / "damaged.npz"
    np.savez(path, meta=np.array(meta), **arrays)
    return str(path)


GOOD_META = json.dumps({"controller": "pid", "control_period": 1e-3, "scenario": {"arm": {}}})

# (id, arguments built from the temporary folder and the output path, words of the message)
CASES: list[tuple[str, Callable[[Path, Path], list[str]], str]] = [
    # 1. wrong types, named by their full key
    ("gain as text", lambda t, o: ["simulate", *SHORT, "--set", "fttpnn.K=abc", "--out", str(o)],
     "fttpnn.K = 'abc' (a string): expected a real number"),
    ("gain as boolean", lambda t, o: ["compare", *SHORT, "--set", "fttpnn.K=true", "--out", str(o)],
     "booleans are not numbers"),
    ("pid gain as text", lambda t, o: ["simulate", "--controller", "pid", *SHORT, "--set",
     "pid.kp='3'", "--out", str(o)], "pid.kp = '3' (a string)"),
    ("robust gain as list", lambda t, o: ["simulate", "--controller", "robust", *SHORT, "--set",
     "robust.K=[1]", "--out", str(o)], "robust.K = [1] (a list)"),
    ("ctc gain as boolean", lambda t, o: ["simulate", "--controller", "ctc", *SHORT, "--set",
     "ctc.kp=false", "--out", str(o)], "ctc.kp = false (a boolean)"),
    ("timing type", lambda t, o: ["simulate", *SHORT, "--set", "timing.plant_substeps=1.5",
     "--out", str(o)], "timing.plant_substeps = 1.5: expected an integer"),
    ("gain as text in TOML", lambda t, o: ["simulate", "--config", _toml(t, 'K = "12.7"'), *SHORT,
     "--out", str(o)], "fttpnn.K = '12.7' (a string)"),
    # 2. output paths that cannot be written, refused before the simulation
    ("out under a file", lambda t, o: ["simulate", *SHORT, "--out", str(_file(t) / "run")],
     "is a file, not a folder"),
    ("out in /proc", lambda t, o: ["compare", *SHORT, "--out", "/proc/fttpnn-pin-out"],
     "is not writable"),
    ("out is a file", lambda t, o: ["reproduce", "--duration", "0.01", "--out", str(_file(t))],
     "is a file, not a folder"),
    ("out holds other files", lambda t, o: ["simulate", *SHORT, "--out", str(_user_folder(t))],
     "holds files fttpnn-pin did not write"),
    ("reproduce figures in /proc", lambda t, o: ["reproduce", "--duration", "0.01", "--out",
     str(o), "--figures", "/proc/fttpnn-figures"], "cannot write --figures"),
    # 3. physically invalid URDFs, named by link
    ("negative mass", lambda t, o: ["simulate", "--urdf", _urdf(t, 'mass value="2.6"',
     'mass value="-1"'), *SHORT, "--out", str(o)], "link 'link1' has mass -1.0"),
    ("nan mass", lambda t, o: ["simulate", "--urdf", _urdf(t, 'mass value="2.6"',
     'mass value="nan"'), *SHORT, "--out", str(o)], "link 'link1' has mass nan"),
    ("triangle inequality", lambda t, o: ["validate", "--urdf", _urdf(t, 'iyy="0.51" iyz="0" '
     'izz="0.51"', 'iyy="0.51" iyz="0" izz="0.9"')], "breaks the triangle inequality"),
    ("not positive definite", lambda t, o: ["simulate", "--urdf", _urdf(t, 'ixx="0.01" ixy="0" '
     'ixz="0" iyy="0.51"', 'ixx="-0.01" ixy="0" ixz="0" iyy="0.51"'), *SHORT, "--out", str(o)],
     "not positive definite"),
    ("mass 0 with inertia", lambda t, o: ["simulate", "--urdf", _urdf(t, 'mass value="1.74"',
     'mass value="0"'), *SHORT, "--out", str(o)], "has inertia but mass 0"),
    # 4. singular starts
    ("singular x0", lambda t, o: ["simulate", *SHORT, "--set", "initial.x0=[2.0, 0.0]", "--set",
     "trajectory.centre=[1.5, 0.0]", "--out", str(o)], "cond(J) = "),
    ("three parallel axes", lambda t, o: ["simulate", "--urdf", _write(t, "par.urdf", PARALLEL_3R),
     *SHORT, "--out", str(o)], "has rank 2 < 3 at every configuration"),
    # 5. sizes beyond the machine
    ("huge step count", lambda t, o: ["simulate", "--duration", "1e5", "--out", str(o)],
     "GiB for the run's arrays"),
    ("tiny period", lambda t, o: ["compare", "--duration", "10", "--set",
     "timing.control_period=1e-12", "--out", str(o)],
     "timing.duration / timing.control_period = 10 s / 1e-12 s = 1e+13 periods: expected at most"),
    ("replay speed", lambda t, o: ["replay", _saved_run(t), "--speed", "1e-9", "--html",
     str(o / "p.html")], "raise --speed or lower --fps"),
    ("validate samples", lambda t, o: ["validate", "--samples", str(10**12)],
     "--samples 1000000000000 must be in 1 .. 1,000,000"),
    # 6. damaged run files
    ("meta not an object", lambda t, o: ["replay", _damaged_run(t, lambda a: None, "[1, 2]"),
     "--html", str(o / "p.html")], "meta is not a JSON object"),
    ("unequal arrays", lambda t, o: ["replay", _damaged_run(t, lambda a: a.update(q=np.zeros(
     (4, 2))), GOOD_META), "--html", str(o / "p.html")], "the run's q has shape (4, 2)"),
    ("zero-length run", lambda t, o: ["replay", _damaged_run(t, lambda a: a.update({k: v[:0]
     for k, v in a.items()}), GOOD_META), "--html", str(o / "p.html")], "t has shape (0,)"),
    # 7. small ones
    ("non-UTF-8 TOML", lambda t, o: ["simulate", "--config", _write(t, "latin.toml",
     b'name = "caf\xe9"\n'), "--out", str(o)], "is not UTF-8 text"),
    ("unknown section", lambda t, o: ["simulate", *SHORT, "--set", "actuators.limit=1", "--out",
     str(o)], "unknown scenario section 'actuators'"),
    ("unknown key", lambda t, o: ["simulate", *SHORT, "--set", "fttpnn.gain=1", "--out", str(o)],
     "unknown key 'fttpnn.gain'"),
    # 8. the real arm
    ("urdf limits that are not there", lambda t, o: ["simulate", "--urdf", _urdf(t,
     'effort="100000"', 'effort="0"'), *SHORT, "--set", "actuator.torque_limit=urdf", "--out",
     str(o)], "gives no effort limit for joint(s) joint1"),
    ("noise per joint of another arm", lambda t, o: ["simulate", *SHORT, "--set",
     "sensor.q_noise=[1e-4, 1e-4, 1e-4]", "--out", str(o)], "one number per joint (2)"),
    ("noise in continuous time", lambda t, o: ["simulate", *SHORT, "--set",
     "timing.mode=continuous", "--set", "sensor.dq_noise=0.01", "--out", str(o)],
     "cannot model [sensor] noise"),
    ("scale beyond reach", lambda t, o: ["scale", "--centre", "5,5", "--radius", "0.1"],
     "is not reachable by planar_2r.urdf"),
    # 9. hostile but fair (tests/test_hostile_input.py has each class in full)
    ("TOML nested 10,000 deep", lambda t, o: ["simulate", "--config", _write(t, "deep.toml",
     "x = " + "[" * 10_000 + "]" * 10_000 + "\n"), *SHORT, "--out", str(o)],
     "nests tables or lists deeper than 16 levels"),
    ("URDF of 2,000 joints", lambda t, o: ["validate", "--urdf", _write(t, "big.urdf",
     '<?xml version="1.0"?><robot name="big"><link name="l0"/>' + "".join(f'<joint name="j{i}" '
     f'type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/><axis xyz="0 0 1"/></joint>'
     f'<link name="l{i}"/>' for i in range(1, 2001)) + "</robot>")],
     "has 2,000 joints and 2,001 links; fttpnn-pin loads arms of at most 256 joints"),
    ("step count overflows", lambda t, o: ["simulate", *SHORT, "--set",
     "timing.control_period=1e-320", "--out", str(o)], "periods: expected at most 2,147,483,647"),
    ("key under a top-level value", lambda t, o: ["simulate", *SHORT, "--set", "seed.x=1",
     "--out", str(o)], "seed is a single value, not a section of keys"),
    ("run whose t runs backwards", lambda t, o: ["replay", _damaged_run(t, lambda a: a.update(
     t=a["t"][::-1].copy()), GOOD_META), "--html", str(o / "p.html")], "t does not run forwards"),
    ("run meta with text for a number", lambda t, o: ["replay", _damaged_run(t, lambda a: None,
     json.dumps({**json.loads(GOOD_META), "gravity": "down"})), "--html", str(o / "p.html")],
     "meta.gravity = 'down' (a string)"),
    ("gains absurd at t = 0", lambda t, o: ["simulate", *SHORT, "--set", "fttpnn.K=1e308",
     "--out", str(o)], "so the period plays no part: fttpnn.K = 1e+308"),
    ("reference overflows", lambda t, o: ["simulate", *SHORT, "--set",
     "trajectory.angular_rate=1e308", "--out", str(o)], "is not finite at t = 0 s: trajectory.*"),
]  # fmt: skip


def _write(tmp: Path, name: str, text: str | bytes) -> str:
    path = tmp / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return str(path)


def _toml(tmp: Path, line: str) -> str:
    return _write(tmp, "gains.toml", f"[fttpnn]\n{line}\n")


def _file(tmp: Path) -> Path:
    path = tmp / "a_file"
    path.write_text("not a folder")
    return path


def _user_folder(tmp: Path) -> Path:
    folder = tmp / "mine"
    folder.mkdir(exist_ok=True)
    (folder / "notes.txt").write_text("the user's")
    return folder


def _saved_run(tmp: Path) -> str:
    from fttpnn_pin import apply_overrides, paper_scenario, simulate

    run = simulate(apply_overrides(paper_scenario(), ["timing.duration=0.01"]), "pid")
    return str(run.save(tmp / "saved"))


def _fttpnn_pin(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
    )


def _left_behind(out: Path) -> list[str]:
    """What a refused command left: the output path itself, or a staging folder beside it."""
    found = [out.name] if out.exists() else []
    return found + [p.name for p in out.parent.glob(f".{out.name}.*{STAGE_SUFFIX}")]


@pytest.mark.parametrize(
    ("args", "words"), [(c[1], c[2]) for c in CASES], ids=[c[0] for c in CASES]
)
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(
    tmp_path: Path, args: Callable[[Path, Path], list[str]], words: str
) -> None:
    out = tmp_path / "out"
    argv = args(tmp_path, out)
    proc = _fttpnn_pin(*argv, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"fttpnn-pin {argv[0]}: error: "), lines[0]
    assert words in lines[0], lines[0]
    assert _left_behind(out) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_output_folder_is_refused_up_front(tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        proc = _fttpnn_pin("simulate", *SHORT, "--out", str(locked / "out"), cwd=tmp_path)
    finally:
        locked.chmod(0o755)
    assert proc.returncode == 2 and "is not writable" in proc.stderr
    assert list(locked.iterdir()) == []


def test_compare_reports_a_divergence_as_a_row_and_runs_the_others(tmp_path: Path) -> None:
    out = tmp_path / "cmp"
    proc = _fttpnn_pin(
        "compare", "--duration", "0.9", "--set", "timing.control_period=1e-4", "--out", str(out),
        cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    row = next(line for line in proc.stdout.splitlines() if line.strip().startswith("fttpnn "))
    assert "diverged at t = 0.75" in row and "guard.max_torque" in row
    summary = json.loads((out / "fttpnn" / "summary.json").read_text())
    assert summary["diverged"]["time"] == pytest.approx(0.7578, abs=1e-3)
    assert "shorten it" in summary["diverged"]["hint"]
    assert not (out / "fttpnn" / "run.npz").exists()
    for name in ("pid", "robust", "ctc"):
        assert (out / name / "run.npz").is_file()
        assert json.loads((out / name / "summary.json").read_text())["controller"] == name


def test_divergence_hints_follow_from_what_was_tried(tmp_path: Path) -> None:
    paper = _fttpnn_pin("simulate", "--duration", "0.05", "--set", "timing.control_period=1e-3",
                        "--out", str(tmp_path / "a"), cwd=tmp_path)  # fmt: skip
    assert paper.returncode == 2 and "tried T_s = 1 ms" in paper.stderr
    assert "needs timing.control_period <= 5e-05 s" in paper.stderr
    assert "scale_scenario" not in paper.stderr
    other = _fttpnn_pin(
        "simulate", "--config", "double_pendulum", "--duration", "1", "--set", "fttpnn.K=30",
        "--set", "fttpnn.Lambda=15", "--set", "funnel.beta0=0.5", "--out", str(tmp_path / "b"),
        cwd=tmp_path,
    )  # fmt: skip
    assert other.returncode == 2, other.stderr
    assert "scale the paper's gains to the arm first" in other.stderr
    assert "docs/your-arm.md" in other.stderr
    assert _left_behind(tmp_path / "a") == [] and _left_behind(tmp_path / "b") == []


def test_a_failed_compare_leaves_the_earlier_folder_untouched(tmp_path: Path) -> None:
    out = tmp_path / "cmp"
    limited = ["--set", "actuator.torque_limit=1000"]  # adds the fttpnn_aw run
    first = _fttpnn_pin("compare", *SHORT, *limited, "--out", str(out), cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert Path(MARKER) in before and Path("fttpnn_aw/run.npz") in before
    # a scenario that fails at its second controller's setup: nothing may change
    failed = _fttpnn_pin(
        "compare", *SHORT, "--set", "initial.x0=[2.0, 0.0]", "--set",
        "trajectory.centre=[1.5, 0.0]", "--out", str(out), cwd=tmp_path,
    )  # fmt: skip
    assert failed.returncode == 2
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before
    # one that succeeds replaces the folder whole: no run of the earlier scenario survives
    again = _fttpnn_pin("compare", *SHORT, "--out", str(out), cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "ctc", "fttpnn", "pid", "robust"]


def test_summary_json_is_strict_json(tmp_path: Path) -> None:
    # a horizontal arm: the true g_x is 0, so the g_x estimate error is undefined
    out = tmp_path / "flat"
    proc = _fttpnn_pin("simulate", "--duration", "1.2", "--gravity=0,0,-9.81", "--out", str(out),
                       cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    text = (out / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text

    def refuse(name: str) -> None:
        raise ValueError(name)

    summary = json.loads(text, parse_constant=refuse)
    assert summary["estimate_errors_after_T"]["gx"] is None


@pytest.mark.parametrize("delay", [0.3, 1.0, 3.0])
def test_ctrl_c_at_any_moment_is_one_line_exit_130(tmp_path: Path, delay: float) -> None:
    """0.3 s: the heavy imports; 1 s: the run's setup or its first steps; 3 s: the loop."""
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "fttpnn_pin", "compare", "--duration", "30", "--out", str(out)],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err == "fttpnn-pin compare: interrupted\n"
    assert _left_behind(out) == []


HALF_IMPORTED = """
import os, signal, sys, time, types
from fttpnn_pin.cli.interrupt import exit_on_interrupt
exit_on_interrupt("fttpnn-pin study")
# each module the handler reads, as a signal in the middle of its import leaves it: in
# sys.modules, with nothing defined yet
for name in ["fttpnn_pin.study.executors", "multiprocessing",
             "multiprocessing.resource_tracker", "logging"]:
    sys.modules[name] = types.ModuleType(name)
os.kill(os.getpid(), signal.SIGINT)
time.sleep(30)
"""


def test_ctrl_c_while_a_module_is_half_imported_is_one_line_exit_130(tmp_path: Path) -> None:
    """CI of stop 43: a Ctrl-C 0.5 s into a ``--dask`` study arrived while
    ``study.executors`` imported ``multiprocessing``; the handler called the half-imported
    module's ``stop_restarts`` and printed an AttributeError's traceback (exit 1). Timing
    cannot hit that moment every time; planting the half-imported modules can."""
    proc = subprocess.run([sys.executable, "-c", HALF_IMPORTED], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)  # fmt: skip
    assert (proc.returncode, proc.stderr) == (130, "fttpnn-pin study: interrupted\n")


def test_ctrl_c_during_reproduce_stops_the_workers(tmp_path: Path) -> None:
    out = tmp_path / "repro"
    proc = subprocess.Popen(
        [sys.executable, "-m", "fttpnn_pin", "reproduce", "--jobs", "2", "--out", str(out)],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    time.sleep(6.0)  # the workers are running
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal does: the whole process group
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.splitlines()[-1] == "fttpnn-pin reproduce: interrupted"
    assert "Traceback" not in err
    assert _left_behind(out) == []
    # the workers get SIGTERM
    assert _still_running(proc.pid, 60) == [], "worker processes outlived the command"


@pytest.mark.parametrize("moment", ["starting", "running"])
def test_ctrl_c_during_a_dask_study_is_one_line_and_leaves_no_process(
    tmp_path: Path, moment: str
) -> None:
    """Issue 34: the local cluster's fork server printed its imports' traceback on a Ctrl-C
    while it started, and its nannies restarted the stopped workers, with warnings, while
    the command exited (1-2 in 6-8 Ctrl-Cs during the runs)."""
    study = tmp_path / "long.toml"  # 80 runs of 0.5 s: still running when one has finished
    study.write_text(TINY.replace("seeds = 2", "seeds = 20").replace("0.01", "0.5"))
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "fttpnn_pin", "study", str(study), "--dask", "local:2",
         "--out", str(out)],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    if moment == "starting":
        time.sleep(0.5)  # the fork server imports
    else:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not list(out.glob("runs/*/summary.json")):
            time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal does: the whole process group
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    said = [line for line in err.splitlines() if not line.startswith(("[", "study tiny"))]
    assert said == ["fttpnn-pin study: interrupted"], err
    # nothing of the session outlives the command: workers, server, trackers
    assert _still_running(proc.pid, 30) == [], "processes outlived the command"


def _still_running(session: int, wait: float) -> list[str]:
    """The states of the processes of ``session`` not exited, once none is or ``wait``
    seconds have passed."""
    deadline = time.monotonic() + wait
    while True:
        ps = subprocess.run(["ps", "-o", "stat=", "-s", str(session)], capture_output=True)
        running = [s for s in ps.stdout.decode().split() if not s.startswith("Z")]  # Z: exited
        if not running or time.monotonic() > deadline:
            return running
        time.sleep(0.2)


def test_a_closed_stdout_pipe_ends_quietly(tmp_path: Path) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "fttpnn_pin", "validate", "--samples", "200"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    assert proc.stdout is not None
    proc.stdout.read(10)
    proc.stdout.close()  # the reader leaves, as `| head -c 10` does
    _, err = proc.communicate(timeout=120)
    assert err == b"" and proc.returncode in (0, 1, 141)


def test_a_killed_save_leaves_no_result_and_is_cleaned_up(tmp_path: Path) -> None:
    out = tmp_path / "run"
    stage = tmp_path / f".run.999999999.abc{STAGE_SUFFIX}"  # a dead writer's staging folder
    stage.mkdir()
    (stage / "run.npz").write_bytes(b"half")
    out.mkdir()
    (out / MARKER).write_text("fttpnn-pin simulate\n")
    (out / f".summary.json.x{TEMP_SUFFIX}").write_text("{")
    from fttpnn_pin import RunFileError, load_run

    with pytest.raises(RunFileError, match="not found"):
        load_run(out)  # a temporary file is never taken for the run
    proc = _fttpnn_pin("simulate", *SHORT, "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert not stage.exists()
    assert not list(out.glob(f"*{TEMP_SUFFIX}"))
    assert load_run(out).controller == "fttpnn"

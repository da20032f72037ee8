"""Hostile conditions around a command (issue 29), each through a fresh process as a user
meets it (tests/test_hostile_input.py's way): the machine's limits — an address space too
small to load, to import Pinocchio, or to hold a run's arrays; a full disk; too few file
descriptors for the workers —, two studies on one folder, damaged kept runs on resume, and
SIGTERM. Each ends in one line naming the resource or the folder and the fix, with exit 2
(143 for SIGTERM), no traceback, nothing half-written, and nothing of the user's lost: a
rerun resumes.
"""

from __future__ import annotations

import errno
import io
import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from study_helpers import TINY

from fttpnn_pin.limits import ResourceError, resource_error
from fttpnn_pin.sim.results import load_run
from fttpnn_pin.study.campaign import finished_summary, run_file_problem
from fttpnn_pin.study.expand import expand
from fttpnn_pin.study.study_file import load_study

MiB = 2**20
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux limits")


def _limited(limits: dict[int, int]):  # type: ignore[no-untyped-def]
    def apply() -> None:  # in the child, before it runs Python
        for which, value in limits.items():
            resource.setrlimit(which, (value, resource.getrlimit(which)[1]))

    return apply


def _fttpnn_pin(
    *args: str, cwd: Path, limits: dict[int, int] | None = None, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", *args], cwd=cwd, capture_output=True, text=True,
        timeout=600, env={**os.environ, **(env or {})},
        preexec_fn=_limited(limits) if limits else None,
    )  # fmt: skip


def _error_line(proc: subprocess.CompletedProcess[str], command: str) -> str:
    """The one error line of a command that exited 2: no traceback, no other error; the
    lines before it are the command's own progress (a study's plan)."""
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    assert "OpenBLAS error" not in proc.stderr, proc.stderr[-3000:]  # its own exit, from C
    lines = proc.stderr.splitlines()
    errors = [line for line in lines if "error" in line.lower()]
    assert errors == lines[-1:], proc.stderr[-3000:]
    assert lines[-1].startswith(f"fttpnn-pin {command}: error: "), lines[-1]
    return lines[-1]


def _temporaries(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.name.endswith((".fttpnn-tmp", ".fttpnn-stage"))]


def _write_study(folder: Path, name: str, text: str) -> Path:
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def _tiny(duration: float, seeds: int = 2) -> str:
    return TINY.replace("duration = 0.01", f"duration = {duration}").replace(
        "seeds = 2", f"seeds = {seeds}"
    )


def _check_finished_runs(out: Path, study: Path, keep: bool) -> int:
    """Every file of a study that stopped is whole: a summary there validates, a run.npz
    there (kept) loads, and a finished kept run has its run.npz. Returns how many runs are
    finished."""
    spec = load_study(study)
    finished = 0
    for run in expand(spec):
        folder = out / "runs" / run.id
        summary, problem = finished_summary(folder, run)
        assert problem is None, (run.id, problem)
        finished += summary is not None
        if (folder / "run.npz").exists() or (keep and summary is not None):
            assert run_file_problem(folder / "run.npz", run) is None
    return finished


# --- class 4: the machine's limits ------------------------------------------------------------


def test_an_address_space_too_small_to_load_numpy_is_refused_before_it_loads(
    tmp_path: Path,
) -> None:
    """Below what loading takes, OpenBLAS would exit the process itself while numpy loads
    ("OpenBLAS error: Memory allocation still failed"): refused before, in one line."""
    proc = _fttpnn_pin("simulate", "--out", str(tmp_path / "out"), cwd=tmp_path,
                       limits={resource.RLIMIT_AS: 100 * MiB})  # fmt: skip
    line = _error_line(proc, "simulate")
    assert "out of memory: the address-space limit (ulimit -v) is 100 MiB, less than" in line
    fixes = ("; raise it, or set OPENBLAS_NUM_THREADS=1", "(with 1 OpenBLAS thread); raise it")
    assert line.endswith(fixes), line
    assert list(tmp_path.iterdir()) == []


def test_an_address_space_that_loads_numpy_but_not_pinocchio_is_one_line(tmp_path: Path) -> None:
    """205 MiB with one OpenBLAS thread: numpy loads (132 MB), Pinocchio's libraries do not map
    (measured: ``failed to map segment from shared object`` up to 230 MB)."""
    proc = _fttpnn_pin("simulate", "--out", str(tmp_path / "out"), cwd=tmp_path,
                       limits={resource.RLIMIT_AS: 205 * MiB},
                       env={"OPENBLAS_NUM_THREADS": "1"})  # fmt: skip
    line = _error_line(proc, "simulate")
    assert re.search(r"out of memory (loading \S+ \(.+\) )?under the address-space limit of 205 "
                     r"MiB \(ulimit -v\); raise the limit", line), line  # fmt: skip
    assert list(tmp_path.iterdir()) == []


def test_an_import_that_cannot_map_its_library_names_it(monkeypatch) -> None:
    """The ImportError a library that cannot be mapped raises (numpy wraps its own in a long
    message) is the one line; without a limit, or for any other ImportError, none is made."""
    from fttpnn_pin import limits

    text = ("\n\nIMPORTANT: PLEASE READ THIS FOR ADVICE ON HOW TO SOLVE THIS ISSUE!\n\n"
            "Original error was: /x/numpy.libs/libscipy_openblas64_-32a4.so: failed to map "
            "segment from shared object\n")  # fmt: skip
    broken = ImportError(text, name="numpy._core._multiarray_umath")
    monkeypatch.setattr(limits, "address_space_limit", lambda: 300 * MiB)
    error = resource_error(broken)
    assert isinstance(error, ResourceError)
    assert str(error) == (
        "out of memory loading numpy._core._multiarray_umath (libscipy_openblas64_-32a4.so: "
        "failed to map segment from shared object) under the address-space limit of 300 MiB "
        "(ulimit -v); raise the limit"
    )
    assert resource_error(ImportError("No module named 'pinocchio'")) is None  # a real one
    monkeypatch.setattr(limits, "address_space_limit", lambda: None)
    assert resource_error(broken) is None
    assert resource_error(OSError(errno.EPIPE, "Broken pipe")) is None
    assert resource_error(ValueError("a bug")) is None


@pytest.mark.parametrize("command", ["simulate", "study"])
def test_an_address_space_that_loads_the_package_but_not_the_runs_arrays(
    tmp_path: Path, command: str
) -> None:
    """768 MiB loads everything; a 200 s run's arrays do not fit: in the command, or in a
    study's worker process (whose MemoryError comes back to the command, not as a failed
    run)."""
    out = tmp_path / "out"
    if command == "simulate":
        argv = ["simulate", "--duration", "200", "--out", str(out)]
    else:
        study = _write_study(tmp_path, "huge", _tiny(200.0, seeds=1))
        argv = ["study", str(study), "--jobs", "2", "--yes", "--out", str(out)]
    proc = _fttpnn_pin(*argv, cwd=tmp_path, limits={resource.RLIMIT_AS: 768 * MiB})
    line = _error_line(proc, command)
    assert line.endswith("out of memory under the address-space limit of 768 MiB (ulimit -v); "
                         "raise the limit, or shorten the run"), line  # fmt: skip
    if command == "simulate":
        assert sorted(p.name for p in tmp_path.iterdir()) == []  # no folder, no stage
    else:
        assert _temporaries(out) == [] and not (out / "results.csv").exists()
        assert _check_finished_runs(out, study, keep=False) == 0


@pytest.fixture
def full_disk(tmp_path: Path) -> Iterator[Path]:
    """A 2 MiB tmpfs (root only: mount), unmounted after the test."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("a full disk needs a tmpfs mounted as root")
    where = tmp_path / "full"
    where.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(where)],
                             capture_output=True, text=True, check=False)  # fmt: skip
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def _free(folder: Path) -> int:
    found = os.statvfs(folder)
    return found.f_bavail * found.f_frsize


@pytest.mark.parametrize("command", ["simulate", "study", "reproduce", "replay"])
def test_a_full_disk_is_one_line_and_leaves_nothing_half_written(
    full_disk: Path, tmp_path: Path, command: str
) -> None:
    out = full_disk / "out"
    if command == "simulate":  # a 10 s run's run.npz is larger than the disk
        argv, written = ["simulate", "--out", str(out)], out / "run.npz"
    elif command == "study":  # 1.4 MB a kept run: a third does not fit on 3 MiB
        # two workers may write their first runs at once: on 2 MiB both could fail, and no
        # run would have finished to resume; on 3 MiB the first two always fit, no third
        subprocess.run(["mount", "-o", "remount,size=3m", str(full_disk)], check=True)
        study = _write_study(tmp_path, "mid", _tiny(1.0))
        argv, written = ["study", str(study), "--keep-runs", "--jobs", "2", "--out", str(out)], None
    elif command == "reproduce":
        argv, written = ["reproduce", "--duration", "0.1", "--jobs", "2", "--out", str(out)], None
    else:
        made = _fttpnn_pin("simulate", "--duration", "1", "--out", str(tmp_path / "run"),
                           cwd=tmp_path)  # fmt: skip
        assert made.returncode == 0, made.stderr
        (full_disk / "filler").write_bytes(b"\0" * (_free(full_disk) - 100_000))
        out = full_disk / "page.html"
        argv, written = ["replay", str(tmp_path / "run" / "run.npz"), "--html", str(out)], out
    proc = _fttpnn_pin(*argv, cwd=tmp_path)
    line = _error_line(proc, command)
    if command == "replay":  # checked where the page is written, in its own words
        assert line == f"fttpnn-pin replay: error: cannot write --html {out}: No space left on " + (
            "device"
        )
    else:
        assert "no space left on device writing " in line, line
        assert line.endswith("; free space there, or choose another --out"), line
        named = Path(line.split(" writing ", 1)[1].split(";", 1)[0])
        assert named == written if written else out in named.parents, line  # the user's path
    assert _temporaries(full_disk) == []
    if command in ("simulate", "replay"):  # nothing of the command is left
        assert sorted(p.name for p in full_disk.iterdir()) == (["filler"] if written == out
                                                                else [])  # fmt: skip
    elif command == "study":  # the finished runs stay, whole, and resume on a larger disk
        finished = _check_finished_runs(out, study, keep=True)
        assert 2 <= finished < 8
        moved = tmp_path / "moved"
        shutil.copytree(out, moved)
        rerun = _fttpnn_pin("study", str(study), "--keep-runs", "--jobs", "2", "--out",
                            str(moved), cwd=tmp_path)  # fmt: skip
        assert rerun.returncode == 0, rerun.stderr
        assert f"8 runs, {finished} finished earlier, {8 - finished} to run" in rerun.stderr
    else:  # reproduce: --out is not made; what finished stays in its resumable stage
        assert not out.exists()
        assert (full_disk / ".out.fttpnn-resume" / "runs").is_dir()


def test_too_few_descriptors_for_the_workers_is_one_line_and_fewer_workers_run(
    tmp_path: Path,
) -> None:
    study = _write_study(tmp_path, "tiny", TINY)
    out = tmp_path / "out"
    few = {resource.RLIMIT_NOFILE: 12}
    proc = _fttpnn_pin("study", str(study), "--jobs", "2", "--out", str(out), cwd=tmp_path,
                       limits=few)  # fmt: skip
    line = _error_line(proc, "study")
    assert line.endswith("too many open files (limit 12, ulimit -n); raise `ulimit -n` or use "
                         "--jobs 1"), line  # fmt: skip
    assert _temporaries(out) == []
    finished = _check_finished_runs(out, study, keep=False)
    fewer = _fttpnn_pin("study", str(study), "--jobs", "1", "--out", str(out), cwd=tmp_path,
                        limits=few)  # fmt: skip
    assert fewer.returncode == 0, fewer.stderr  # the fix the line names
    assert f"8 runs, {finished} finished earlier" in fewer.stderr


# --- class 6: two commands on one folder -----------------------------------------------------


def _wait_for(path: Path, pattern: str, proc: subprocess.Popen[str], seconds: float = 120) -> None:
    deadline = time.monotonic() + seconds
    while not re.search(pattern, path.read_text(errors="replace"), re.M):
        assert proc.poll() is None, path.read_text()
        assert time.monotonic() < deadline, path.read_text()
        time.sleep(0.05)


def test_a_second_study_on_a_folder_in_use_is_one_line_and_changes_nothing(
    tmp_path: Path,
) -> None:
    first_study = _write_study(tmp_path, "first", _tiny(5.0, seeds=4))
    second_study = _write_study(tmp_path, "second", _tiny(0.01, seeds=3))
    out = tmp_path / "out"
    log = tmp_path / "first.log"
    with open(log, "w") as err:
        first = subprocess.Popen(
            [sys.executable, "-m", "fttpnn_pin", "study", str(first_study), "--jobs", "1",
             "--out", str(out)], cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=err, text=True,
        )  # fmt: skip
        try:
            _wait_for(log, r"to run on this process", first)
            second = _fttpnn_pin("study", str(second_study), "--jobs", "1", "--out", str(out),
                                 cwd=tmp_path)  # fmt: skip
            assert first.poll() is None, "the first study ended before the second was refused"
            assert second.stderr.splitlines() == [
                f"fttpnn-pin study: error: --out {out} is in use by another fttpnn-pin command "
                f"(pid {first.pid}); wait for it to end, or choose another folder"
            ]
            assert second.returncode == 2
            assert first.wait(timeout=600) == 0, log.read_text()
        finally:
            first.kill()
    plan = json.loads((out / "study.json").read_text())
    ids = {run.id for run in expand(load_study(first_study))}
    assert {run["id"] for run in plan["runs"]} == ids  # the first's plan and its results only
    assert {p.name for p in (out / "runs").iterdir()} == ids


# --- class 7: damaged kept runs on resume ----------------------------------------------------


def _members(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def _flip_a_byte(path: Path) -> None:
    """One byte of the stored q array's data flipped (its CRC no longer holds)."""
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo("q.npy")
    data = bytearray(path.read_bytes())
    data[info.header_offset + 30 + len(info.filename) + info.compress_size // 2 + 20] ^= 0xFF
    path.write_bytes(bytes(data))


def _nest_the_meta(path: Path) -> None:
    """A meta that is a JSON object nesting a list 100,000 deep (json recurses past Python's
    stack on it)."""
    members = _members(path)
    meta = io.BytesIO()
    np.lib.format.write_array(meta, np.array('{"a": ' + "[" * 100_000 + "]" * 100_000 + "}"))
    members["meta.npy"] = meta.getvalue()
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 3])


DAMAGES = {"flipped byte": _flip_a_byte, "meta nested 100,000 deep": _nest_the_meta,
           "truncated": _truncate}  # fmt: skip


def test_a_study_redoes_kept_runs_whatever_their_damage(tmp_path: Path) -> None:
    study = _write_study(tmp_path, "tiny", TINY)
    out = tmp_path / "out"
    argv = ["study", str(study), "--keep-runs", "--jobs", "1", "--out", str(out)]
    made = _fttpnn_pin(*argv, cwd=tmp_path)
    assert made.returncode == 0, made.stderr
    before = {p.relative_to(out): p.read_bytes() for p in out.glob("runs/*/*.*")
              if p.name != "wall.json"}  # fmt: skip
    runs = sorted((out / "runs").iterdir())
    for folder, damage in zip(runs, DAMAGES.values(), strict=False):
        damage(folder / "run.npz")
        assert run_file_problem(folder / "run.npz") is not None
    (runs[3] / "summary.json").write_text('{"id": ' * 100_000)  # a summary nested too deep
    for _ in range(2):  # redone once, then finished
        rerun = _fttpnn_pin(*argv, cwd=tmp_path)
        assert rerun.returncode == 0, rerun.stderr
        assert "Traceback" not in rerun.stderr
    assert "8 runs, 8 finished earlier, 0 to run" in rerun.stderr
    assert {p.relative_to(out): p.read_bytes() for p in out.glob("runs/*/*.*")
            if p.name != "wall.json"} == before  # fmt: skip  # the same bytes, redone
    for folder in runs:
        load_run(folder)


def test_a_study_that_fails_its_first_rerun_says_how_many_it_redoes(tmp_path: Path) -> None:
    study = _write_study(tmp_path, "tiny", TINY)
    out = tmp_path / "out"
    argv = ["study", str(study), "--keep-runs", "--jobs", "1", "--out", str(out)]
    assert _fttpnn_pin(*argv, cwd=tmp_path).returncode == 0
    for folder, damage in zip(sorted((out / "runs").iterdir()), DAMAGES.values(), strict=False):
        damage(folder / "run.npz")
    rerun = _fttpnn_pin(*argv, cwd=tmp_path)
    assert rerun.returncode == 0, rerun.stderr
    assert ("8 runs, 5 finished earlier, 3 to run on this process; 3 redone (run.npz missing, "
            "damaged or another run's)") in rerun.stderr  # fmt: skip


# --- class 9: SIGTERM ------------------------------------------------------------------------


def _children(pid: int) -> list[int]:
    found = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in found.read_text().split()] if found.exists() else []


def _gone(pids: list[int], seconds: float = 10) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        alive = []
        for pid in pids:
            try:
                state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            except OSError:
                continue
            if state != "Z":
                alive.append(pid)
        if not alive:
            return True
        time.sleep(0.05)
    return False


def _terminated(argv: list[str], cwd: Path, after: str) -> tuple[int, str, list[int]]:
    """Start ``fttpnn-pin argv``, send it SIGTERM once its stderr matches ``after``: (exit
    code, stderr, the worker processes it had)."""
    log = cwd / "terminated.log"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "fttpnn_pin", *argv], cwd=cwd,
                                stdout=subprocess.DEVNULL, stderr=err)  # fmt: skip
        try:
            _wait_for(log, after, proc)
            workers = _children(proc.pid)
            proc.send_signal(signal.SIGTERM)
            code = proc.wait(timeout=60)
        finally:
            proc.kill()
    return code, log.read_text(), workers


def test_sigterm_stops_a_study_like_ctrl_c_and_a_rerun_resumes(tmp_path: Path) -> None:
    study = _write_study(tmp_path, "term", _tiny(3.0, seeds=4))
    out = tmp_path / "out"
    argv = ["study", str(study), "--keep-runs", "--jobs", "2", "--out", str(out)]
    code, err, workers = _terminated(argv, tmp_path, r"^\[1/16\] ")
    assert code == 143, err
    assert err.splitlines()[-1] == "fttpnn-pin study: terminated" and "Traceback" not in err
    assert workers and _gone(workers), "the workers outlived the command"
    assert _temporaries(out) == [] and not (out / "results.csv").exists()
    finished = _check_finished_runs(out, study, keep=True)
    assert 1 <= finished < 16
    rerun = _fttpnn_pin(*argv, cwd=tmp_path)
    assert rerun.returncode == 0, rerun.stderr
    assert f"16 runs, {finished} finished earlier, {16 - finished} to run" in rerun.stderr


def test_sigterm_stops_reproduce_and_a_rerun_redoes_its_damaged_kept_runs(tmp_path: Path) -> None:
    """A terminated reproduce leaves --out as it was (absent here) and its resumable stage;
    two kept runs damaged in the stage (the file a rerun takes up) are redone, not trusted
    (they were 'finished' forever, every rerun failing on them while drawing)."""
    out = tmp_path / "out"
    argv = ["reproduce", "--duration", "0.01", "--jobs", "2", "--out", str(out)]
    code, err, workers = _terminated(argv, tmp_path, r"^\[45/113\] ")
    assert code == 143, err
    assert err.splitlines()[-1] == "fttpnn-pin reproduce: terminated" and "Traceback" not in err
    assert workers and _gone(workers), "the workers outlived the command"
    stage = tmp_path / ".out.fttpnn-resume"
    assert not out.exists() and _temporaries(stage) == []
    kept = sorted(p for p in stage.glob("runs/*/run.npz"))
    assert len(kept) >= 2, kept
    _flip_a_byte(kept[0])
    _nest_the_meta(kept[1])
    finished = len(list(stage.glob("runs/*/summary.json")))
    rerun = _fttpnn_pin(*argv, cwd=tmp_path)
    assert rerun.returncode == 0, rerun.stderr
    assert (f"reproduce: 113 runs, {finished - 2} finished earlier, {113 - finished + 2} to run "
            "on 2 local processes; 2 redone (run.npz missing, damaged or another run's)"
            ) in rerun.stderr  # fmt: skip
    for path in kept[:2]:
        load_run(out / "runs" / path.parent.name)

"""Tests of the live replay: a loopback meshcat server, bounded playback, no process left."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import meshcat
import meshcat.geometry as mg
import numpy as np
import pytest
from meshcat.commands import Delete, SetObject, SetTransform
from meshcat.path import Path as MeshcatPath
from replay_helpers import PAPER_VISUALS, scene_commands, synthetic_run

from fttpnn_pin.viz.replay import play as replay
from fttpnn_pin.viz.replay import scene
from fttpnn_pin.viz.replay.server import start_server, stop_server


def wait_until(predicate: Callable[[], bool], timeout: float, what: str) -> None:
    """Poll ``predicate`` until true; fail after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.05)


def process_gone(pid: int) -> bool:
    """True when ``pid`` has exited (a zombie counts: it no longer runs)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ("Z", "X")


def servers_of(parent_pid: int) -> list[int]:
    """Our meshcat server processes started by ``parent_pid`` that are still running."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            argv = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        ours = b"fttpnn_pin.viz.replay.server" in argv and str(parent_pid).encode() in argv
        if ours and not process_gone(int(proc.name)):
            found.append(int(proc.name))
    return found


def test_static_window_exports_what_the_server_would() -> None:
    # the same command objects (same uuids) through a real server and through StaticWindow
    box = MeshcatPath(("meshcat", "box"))
    commands = [
        SetObject(mg.Mesh(mg.Box([0.1, 0.2, 0.3]), mg.MeshPhongMaterial(color=0xFF0000)), path=box),
        SetObject(
            mg.Line(mg.PointsGeometry(np.eye(3, dtype=np.float32)), mg.LineBasicMaterial()),
            path=MeshcatPath(("meshcat", "line")),
        ),
        SetTransform(np.diag([1.0, 2.0, 3.0, 1.0]), box),
        Delete(MeshcatPath(("meshcat", "line"))),
    ]
    server = start_server()
    try:
        live = replay._LiveWindow(server.zmq_url, server.web_url)
        offline = scene.StaticWindow()
        for window in (live, offline):
            for command in commands:
                window.send(command)
        exported = live.get_scene()
        live.close()
    finally:
        stop_server(server)
    assert exported == offline.get_scene()
    assert [c["type"] for c in scene_commands(exported)] == ["set_object", "set_transform"]


# --- the live server -----------------------------------------------------------------------


def listening_addresses(port: int) -> list[str]:
    """Local addresses of LISTEN sockets on ``port`` (IPv4 and IPv6) in this namespace."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hexport = local.split(":")
            if state == "0A" and int(hexport, 16) == port:
                found.append(address)
    return found


def test_server_listens_on_loopback_only_and_stops() -> None:
    server = start_server()
    try:
        assert server.web_url.startswith("http://127.0.0.1:")
        assert server.zmq_url.startswith("tcp://127.0.0.1:")
        for url in (server.web_url, server.zmq_url):
            port = int(re.search(r":(\d+)", url.split("//")[1]).group(1))
            assert listening_addresses(port) == ["0100007F"], url  # 127.0.0.1, no IPv6
    finally:
        stop_server(server)
    assert process_gone(server.process.pid)


def test_server_dies_with_its_parent(tmp_path: Path) -> None:
    starter = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import time\nfrom fttpnn_pin.viz.replay.server import start_server\n"
            "print(start_server().process.pid, flush=True)\ntime.sleep(120)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    pid = int(starter.stdout.readline())
    try:
        starter.kill()  # no cleanup runs: the server must notice on its own
        starter.wait(10)
        wait_until(lambda: process_gone(pid), 10, "the orphaned server to exit")
    finally:
        starter.stdout.close()
        if not process_gone(pid):
            os.kill(pid, signal.SIGKILL)


def test_live_replay_sends_the_arm_and_every_frame() -> None:
    short = synthetic_run(duration=2.0)
    seen: dict[str, list[dict]] = {}
    lines: list[str] = []
    started = time.monotonic()

    def keep_scene(vis: meshcat.Visualizer) -> None:
        seen["c"] = scene_commands(vis.static_html())

    result = replay.play_live(short, speed=4.0, fps=30.0, echo=lines.append, before_stop=keep_scene)
    assert time.monotonic() - started < 300  # a hang guard, not a speed check
    # 2 s at speed 4 is 0.5 s of paced replay: never faster; slower only on a busy machine
    assert result.frames == 16 and result.seconds >= 0.5 * (15 / 16)
    assert result.url.startswith("http://127.0.0.1:") and result.url in lines[0]
    paths = {c["path"] for c in seen["c"] if c["type"] == "set_object"}
    assert {f"/meshcat/arm/visuals/{name}" for name in PAPER_VISUALS} <= paths
    assert sum(p.startswith("/meshcat/trail/") for p in paths) == result.frames - 1
    tip = [
        c
        for c in seen["c"]
        if c["type"] == "set_transform" and c["path"] == "/meshcat/arm/visuals/tip_0"
    ][-1]
    last = np.array(tip["matrix"]).reshape(4, 4, order="F")
    assert np.allclose(last[:2, 3], short.x[-1], atol=1e-6)  # the final frame was shown
    assert process_gone(result.server_pid)


def test_live_cli_exits_and_leaves_no_server(tmp_path: Path) -> None:
    run_file = synthetic_run(duration=1.0).save(tmp_path)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "fttpnn_pin.cli",
            "replay",
            str(run_file),
            "--no-open",
            "--speed",
            "4",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert re.search(r"open http://127\.0\.0\.1:\d+/static/", out)
    assert "meshcat server stopped" in out
    assert servers_of(proc.pid) == []

"""A meshcat server that listens on 127.0.0.1 only and dies with the process that started it.

meshcat-python 0.3.2 binds its ZeroMQ socket to 127.0.0.1, but its web server calls
``tornado.web.Application.listen(port)`` with no address, i.e. on every interface, and
``meshcat.servers.zmqserver`` has no ``--host`` option. This module runs meshcat's own
``ZMQWebSocketBridge`` with the web server bound to loopback, and stops it when its parent
is gone (so a killed replay leaves no server behind).

Run as ``python -m fttpnn_pin.viz.replay.server --parent-pid PID``; it prints ``zmq_url=...``
and ``web_url=...`` lines like meshcat's server. :func:`start_server` does that and waits for
both lines with a timeout; :func:`stop_server` ends it.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import selectors
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["LOOPBACK", "MeshcatServer", "main", "start_server", "stop_server"]

LOOPBACK = "127.0.0.1"
_PARENT_POLL_MS = 500


@dataclass(frozen=True)
class MeshcatServer:
    """A running loopback meshcat server.

    Attributes:
        process: the server process.
        zmq_url: where to send meshcat commands (tcp://127.0.0.1:PORT).
        web_url: the page to open in a browser (http://127.0.0.1:PORT/static/).
    """

    process: subprocess.Popen[bytes]
    zmq_url: str
    web_url: str


def _loopback_bridge() -> Any:
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class LoopbackBridge(ZMQWebSocketBridge):
        def make_app(self) -> Any:
            app = super().make_app()
            listen: Callable[..., Any] = app.listen
            app.listen = lambda port, **kw: listen(port, address=LOOPBACK, **kw)
            return app

    return LoopbackBridge(host=LOOPBACK)


def main(argv: Sequence[str] | None = None) -> None:
    """Serve until the parent process exits (or SIGTERM)."""
    import tornado.ioloop

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parent-pid", type=int, default=None)
    args = parser.parse_args(argv)
    bridge = _loopback_bridge()
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    if args.parent_pid is not None:
        # Re-parenting means the starter died without stopping us: do not linger.
        def check_parent() -> None:
            if os.getppid() != args.parent_pid:
                bridge.ioloop.stop()

        tornado.ioloop.PeriodicCallback(check_parent, _PARENT_POLL_MS).start()
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()


def _read_handshake(proc: subprocess.Popen[bytes], timeout: float) -> dict[str, str]:
    assert proc.stdout is not None
    fd = proc.stdout.fileno()
    found: dict[str, str] = {}
    buffer = b""
    deadline = time.monotonic() + timeout
    with selectors.DefaultSelector() as sel:
        sel.register(fd, selectors.EVENT_READ)
        while len(found) < 2:
            left = deadline - time.monotonic()
            if left <= 0 or not sel.select(left):
                raise TimeoutError(f"no meshcat server address within {timeout:g} s")
            chunk = os.read(fd, 4096)
            if not chunk:
                raise RuntimeError(f"meshcat server exited with code {proc.wait()}")
            buffer += chunk
            *lines, buffer = buffer.split(b"\n")
            for line in lines:
                key, _, value = line.decode().strip().partition("=")
                if key in ("zmq_url", "web_url"):
                    found[key] = value
    return found


def start_server(timeout: float = 20.0) -> MeshcatServer:
    """Start a loopback meshcat server and wait (bounded) until it prints its addresses.

    Raises:
        RuntimeError: the server did not start within ``timeout`` seconds; its stderr is
            in the message.
    """
    env = dict(os.environ)
    package_root = str(Path(__file__).resolve().parents[3])  # holds fttpnn_pin/viz/replay/
    env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH")) if p)
    # stderr goes to a file, not a pipe nobody reads: meshcat logs every websocket.
    log = tempfile.TemporaryFile()  # noqa: SIM115 - lives as long as the server process
    proc = subprocess.Popen(
        [
            sys.executable,
            "-u",
            "-m",
            "fttpnn_pin.viz.replay.server",
            "--parent-pid",
            str(os.getpid()),
        ],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=log,
        env=env,
        start_new_session=True,  # Ctrl-C reaches only us; we stop the server ourselves
    )
    try:
        found = _read_handshake(proc, timeout)
    except (TimeoutError, RuntimeError) as exc:
        stop_server(proc)
        log.seek(0)
        tail = log.read().decode(errors="replace").strip().splitlines()[-1:]
        raise RuntimeError(f"{exc}{': ' + tail[0] if tail else ''}") from None
    finally:
        log.close()
    return MeshcatServer(process=proc, zmq_url=found["zmq_url"], web_url=found["web_url"])


def stop_server(server: MeshcatServer | subprocess.Popen[bytes], timeout: float = 5.0) -> None:
    """Terminate the server process and reap it (kill if it does not stop in time)."""
    proc = server.process if isinstance(server, MeshcatServer) else server
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout)
    if proc.stdout is not None:
        proc.stdout.close()


if __name__ == "__main__":
    main()

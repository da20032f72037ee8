"""Ctrl-C on the command line: one line, exit code 130, nothing half-written left as a result.

Python turns SIGINT into a KeyboardInterrupt raised wherever the interpreter happens to be:
inside an import of a C extension (which then reports an ImportError), inside a compiled
dispatcher (a SystemError), or inside library code that catches it. So the command line
installs its own handler (:func:`exit_on_interrupt`), which runs between two bytecodes of
the main thread, never inside a C call: it removes the results folders being staged
(:func:`fttpnn_pin.files.abandon_staged`), stops worker processes, prints one line and exits
with 130. A folder from an earlier run is left as it was; a temporary file a worker was
writing is removed by the next command (:func:`fttpnn_pin.files.remove_stale_temporaries`).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from types import FrameType

from ..files import abandon_staged

__all__ = ["exit_on_interrupt"]


def _stop_resource_tracker() -> None:
    """Stop multiprocessing's resource tracker, if a pool started one, before it notices that
    the pool's semaphores were never released and prints a warning for each: the process is
    about to end, and the operating system frees them."""
    resource_tracker = sys.modules.get("multiprocessing.resource_tracker")
    tracker = getattr(resource_tracker, "_resource_tracker", None)
    pid = getattr(tracker, "_pid", None)
    if isinstance(pid, int):
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)


def exit_on_interrupt(label: str) -> None:
    """From now on, Ctrl-C prints ``<label>: interrupted`` and exits the process with 130."""

    def handler(signum: int, frame: FrameType | None) -> None:
        abandon_staged()
        # multiprocessing as the command imported it: no pool, no module, no children to stop
        # (importing it for every command costs its start-up, and in a handler, more)
        multiprocessing = sys.modules.get("multiprocessing")
        for child in multiprocessing.active_children() if multiprocessing else ():
            child.terminate()
        _stop_resource_tracker()
        with contextlib.suppress(OSError, ValueError):  # a closed or broken stdout
            sys.stdout.flush()
        os.write(2, f"{label}: interrupted\n".encode())
        os._exit(130)

    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:  # a background job keeps ignoring
        signal.signal(signal.SIGINT, handler)

"""Ctrl-C and SIGTERM on the command line: one line, exit code 130 or 143, nothing
half-written left as a result.

Python turns SIGINT into a KeyboardInterrupt raised wherever the interpreter happens to be:
inside an import of a C extension (which then reports an ImportError), inside a compiled
dispatcher (a SystemError), or inside library code that catches it; and SIGTERM (what
``kill``, ``timeout`` and batch schedulers send) ends the process at once, outside Python,
leaving staging folders and worker processes behind. So the command line installs its own
handler for both (:func:`exit_on_interrupt`), which runs between two bytecodes of the main
thread, never inside a C call: it stops worker processes (and waits briefly for them to go),
removes the results folders being staged and the temporary files of a folder written in
place (:func:`fttpnn_pin.files.abandon_staged`), prints one line (``<label>: interrupted``,
``<label>: terminated``) and exits with 128 + the signal's number: 130 for SIGINT, 143 for
SIGTERM, as a shell reports a process the signal ended. A folder from an earlier run is left
as it was, a study's finished runs stay (a rerun resumes); a temporary file a worker killed
outright (SIGKILL) was writing is removed by the next command
(:func:`fttpnn_pin.files.remove_stale_temporaries`).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import time
from types import FrameType
from typing import Any

from ..files import abandon_staged

__all__ = ["STOP_WAIT", "exit_on_interrupt"]

STOP_WAIT = 2.0
"""How long the handler waits for the stopped workers to go before it kills them [s]: a
worker writes into the results folder, and its temporary file is removed after it is gone."""
_SAYS: dict[int, str] = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}


def _loaded(module: str, name: str) -> Any:
    """The module ``module`` if it is imported and has got as far as defining ``name``, else
    None. A signal can arrive while a module is being imported: it is in ``sys.modules``
    then, partly run, and the handler must not fail on what it has not defined yet (a
    Ctrl-C 0.5 s into a ``--dask`` study, while ``study.executors`` imported
    ``multiprocessing``, printed an AttributeError's traceback and exited 1)."""
    found = sys.modules.get(module)
    return found if hasattr(found, name) else None


def _stop_resource_tracker() -> None:
    """Stop multiprocessing's resource tracker, if a pool started one, before it notices that
    the pool's semaphores were never released and prints a warning for each: the process is
    about to end, and the operating system frees them."""
    resource_tracker = _loaded("multiprocessing.resource_tracker", "_resource_tracker")
    tracker = resource_tracker._resource_tracker if resource_tracker is not None else None
    pid = getattr(tracker, "_pid", None)
    if isinstance(pid, int):
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)


def _quiet_logging() -> None:
    """No log record from now on, from any thread: a local Dask cluster's scheduler and
    nannies run in this process's event-loop thread, and warned, between the workers' stop
    and the exit, that the workers it stops had died and were being restarted, and that
    their computed results were lost (2 of 6 Ctrl-Cs of a 400-run ``--dask local:2``
    study)."""
    logging = _loaded("logging", "disable")  # not imported: nothing logs
    if logging is not None:  # CRITICAL comes before disable in the module
        logging.disable(logging.CRITICAL)


def _stop_children() -> None:
    """Terminate every worker process, then wait up to :data:`STOP_WAIT` for them to go
    (a SIGKILL for any still there)."""
    # multiprocessing as the command imported it: no pool, no module, no children to stop
    # (importing it for every command costs its start-up, and in a handler, more)
    multiprocessing = _loaded("multiprocessing", "active_children")
    children = multiprocessing.active_children() if multiprocessing is not None else []
    for child in children:
        with contextlib.suppress(OSError, ValueError):
            child.terminate()
    deadline = time.monotonic() + STOP_WAIT
    for child in children:
        with contextlib.suppress(OSError, ValueError, AssertionError):
            child.join(max(0.0, deadline - time.monotonic()))
            if child.is_alive():
                child.kill()
                child.join(STOP_WAIT)


def exit_on_interrupt(label: str) -> None:
    """From now on, Ctrl-C prints ``<label>: interrupted`` and exits the process with 130,
    SIGTERM ``<label>: terminated`` and 143."""

    def handler(signum: int, frame: FrameType | None) -> None:
        # a second signal while this one is handled (a scheduler's repeated TERM, a held
        # Ctrl-C) must not start the handler again halfway through
        for each in _SAYS:
            signal.signal(each, signal.SIG_IGN)
        _quiet_logging()
        executors = _loaded("fttpnn_pin.study.executors", "stop_restarts")
        if executors is not None:
            executors.stop_restarts()  # a local Dask cluster's nannies: not after the stop
        _stop_children()  # first: a worker writes into the folders removed next
        abandon_staged()
        _stop_resource_tracker()
        with contextlib.suppress(OSError, ValueError):  # a closed or broken stdout
            sys.stdout.flush()
        os.write(2, f"{label}: {_SAYS.get(signum, 'interrupted')}\n".encode())
        os._exit(128 + signum)

    for signum in _SAYS:
        if signal.getsignal(signum) is not signal.SIG_IGN:  # a background job keeps ignoring
            signal.signal(signum, handler)

"""What the machine's limits do to a command: one line naming the resource and the fix.

A command can run out of memory (an address-space limit, ``ulimit -v``, or the machine's
own), of disk space (``ENOSPC``, or a quota: ``EDQUOT``) or of file descriptors (``EMFILE``:
``ulimit -n``; ``ENFILE``: the system's table). None of these is the package's to raise:
Python's ``MemoryError`` and ``OSError`` come up from wherever they happen (numpy, zipfile, a
pipe to a worker process), and the command line turns them into a :class:`ResourceError`
(:func:`resource_error`), one line; any other ``OSError`` keeps its traceback (it is a bug's,
or a case not met yet). Every file is written whole or not at all
(:func:`fttpnn_pin.files.atomic_write`), so a full disk leaves no half-written file.

One shortage ends the process from C, where no Python code can catch it: OpenBLAS, numpy's
BLAS, maps a work buffer for each of its threads when numpy loads, and one for the calling
thread at its first matrix product; when it cannot, it prints ``OpenBLAS error: Memory
allocation still failed`` and exits the process. So under an address-space limit the
command line first refuses a limit below what loading takes (:func:`check_address_space`,
before numpy loads), then makes numpy's first product at once (:func:`claim_blas_buffer`),
while the address space is still free: a later shortage is a ``MemoryError``, or an
``ImportError`` of Pinocchio's libraries, which it reports in one line.
"""

from __future__ import annotations

import errno
import os
import re

from .errors import FttpnnError

__all__ = [
    "BLAS_THREAD",
    "LOAD_FLOOR",
    "RESOURCE_ERRNOS",
    "ResourceError",
    "address_space_limit",
    "check_address_space",
    "claim_blas_buffer",
    "is_resource_error",
    "resource_error",
    "usable_cores",
]

RESOURCE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EMFILE, errno.ENFILE})
"""The ``OSError`` codes that are the machine's limits, not a bug: disk, quota, descriptors."""
LOAD_FLOOR = 200 * 2**20
"""Address space below which no command loads [bytes], with one OpenBLAS thread: numpy
alone takes 132 MB (OpenBLAS exits below about 135 MB), ``validate`` and a 0.01 s
``simulate`` 230-240 MB (measured 2026-12, Linux x86-64, ``ulimit -v``)."""
BLAS_THREAD = 40 * 2**20
"""Address space each further OpenBLAS thread takes when numpy loads [bytes]: its work
buffer and its stack (measured: 132 MB with one thread, 173 MB with two)."""
_BLAS_MAX_THREADS = 64  # the MAX_THREADS of numpy's OpenBLAS wheels
_MAPPING_FAILED = re.compile(r"failed to map segment|cannot allocate memory|out of memory", re.I)


class ResourceError(FttpnnError):
    """The machine ran out of something a command needs: memory, disk space, descriptors."""


def address_space_limit() -> int | None:
    """This process's address-space limit (the soft ``RLIMIT_AS``) [bytes]; None: none."""
    try:
        import resource
    except ImportError:  # not POSIX: no such limit to meet
        return None
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    return None if soft == resource.RLIM_INFINITY else int(soft)


def usable_cores() -> int:
    """The CPUs this process may run on: its CPU affinity where the system has one (a
    cluster's job pinned to 4 of a node's 64 cores has 4; ``taskset``, cgroups' cpusets), else
    the machine's count. Every count of cores the package makes is this one: the default
    ``--jobs``, the most workers, the study estimate's parallel speed-up, the batch's
    threads, OpenBLAS's threads."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # no affinity here (macOS, Windows)
        return os.cpu_count() or 1


def _blas_threads() -> int:
    """The threads OpenBLAS starts with (the variables it reads, in its order; else every
    CPU this process may run on)."""
    for name in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS"):
        value = os.environ.get(name, "")
        if value.strip().isdigit() and int(value) > 0:
            return min(int(value), _BLAS_MAX_THREADS)
    return min(usable_cores(), _BLAS_MAX_THREADS)


def _mib(size: int) -> str:
    return f"{size / 2**20:.0f} MiB"


def check_address_space() -> None:
    """Refuse an address-space limit below what loading numpy and Pinocchio takes, before
    numpy loads (below it OpenBLAS may exit the process itself).

    Raises:
        ResourceError: the limit is below :data:`LOAD_FLOOR` plus :data:`BLAS_THREAD` for
            each OpenBLAS thread after the first.
    """
    limit = address_space_limit()
    if limit is None:
        return
    threads = _blas_threads()
    need = LOAD_FLOOR + BLAS_THREAD * (threads - 1)
    if limit < need:
        fix = "raise it" + (", or set OPENBLAS_NUM_THREADS=1" if threads > 1 else "")
        raise ResourceError(
            f"out of memory: the address-space limit (ulimit -v) is {_mib(limit)}, less than "
            f"the {_mib(need)} loading numpy and Pinocchio takes (with {threads} OpenBLAS "
            f"thread{'s' if threads > 1 else ''}); {fix}"
        )


def claim_blas_buffer() -> None:
    """Under an address-space limit, make numpy's first matrix product now, so that OpenBLAS
    maps its buffer while the address space is free (the module docstring); nothing
    without a limit."""
    if address_space_limit() is None:
        return
    import numpy as np

    square = np.ones((2, 2))
    square @ square


def is_resource_error(exc: BaseException) -> bool:
    """Whether ``exc`` is the machine's limit (:func:`resource_error` has a line for it)."""
    if isinstance(exc, MemoryError):
        return True
    if isinstance(exc, ImportError):
        return address_space_limit() is not None and _MAPPING_FAILED.search(str(exc)) is not None
    return isinstance(exc, OSError) and exc.errno in RESOURCE_ERRNOS


def resource_error(
    exc: BaseException, out_option: str = "--out", jobs: bool = False
) -> ResourceError | None:
    """The one line for a machine's limit ``exc`` ran into, or None when it is not one.

    Args:
        exc: a ``MemoryError``, an ``OSError`` of :data:`RESOURCE_ERRNOS`, or an
            ``ImportError`` of a library that could not be mapped under an address-space
            limit; anything else gives None.
        out_option: the option naming where the command writes (for a full disk).
        jobs: whether the command takes ``--jobs`` (fewer workers hold fewer descriptors).
    """
    if not is_resource_error(exc):
        return None
    limit = address_space_limit()
    if isinstance(exc, ImportError):
        assert limit is not None  # is_resource_error: only under a limit
        lines = [line.strip() for line in str(exc).splitlines()]
        reason = next(line for line in lines if _MAPPING_FAILED.search(line))
        reason = reason.removeprefix("Original error was: ").rpartition("/")[2]
        return ResourceError(
            f"out of memory loading {exc.name or 'a library'} ({reason}) under the "
            f"address-space limit of {_mib(limit)} (ulimit -v); raise the limit"
        )
    if isinstance(exc, MemoryError):
        if limit is not None:
            return ResourceError(
                f"out of memory under the address-space limit of {_mib(limit)} (ulimit -v); "
                "raise the limit, or shorten the run"
            )
        fewer = ", or use fewer --jobs" if jobs else ""
        return ResourceError(f"out of memory; free memory, shorten the run{fewer}")
    assert isinstance(exc, OSError)
    where = f" writing {exc.filename}" if exc.filename else ""
    if exc.errno == errno.ENOSPC:
        return ResourceError(
            f"no space left on device{where}; free space there, or choose another {out_option}"
        )
    if exc.errno == errno.EDQUOT:
        return ResourceError(
            f"disk quota exceeded{where}; free space in your quota, or choose another {out_option}"
        )
    fewer = " or use --jobs 1" if jobs else ""
    if exc.errno == errno.EMFILE:
        try:
            import resource

            held = f" (limit {resource.getrlimit(resource.RLIMIT_NOFILE)[0]}, ulimit -n)"
        except ImportError:  # pragma: no cover - not POSIX
            held = ""
        return ResourceError(f"too many open files{held}; raise `ulimit -n`{fewer}")
    return ResourceError(
        f"the system's table of open files is full (ENFILE); close other programs' files{fewer}"
    )

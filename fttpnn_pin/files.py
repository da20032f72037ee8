"""Every file the package writes goes through here: written whole, or not at all.

:func:`atomic_write` writes to a hidden temporary name in the target's folder and renames it
into place (``os.replace`` is atomic on one file system), so a reader never sees a
half-written ``run.npz``, ``summary.json``, figure, report or HTML page, and a failure (or
Ctrl-C) mid-write leaves the previous file as it was. The temporary names share one pattern
(:data:`TEMP_PATTERN`); a save killed outright (SIGKILL) can leave one behind, and
:func:`remove_stale_temporaries` clears them.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

__all__ = [
    "TEMP_PATTERN",
    "TEMP_SUFFIX",
    "atomic_write",
    "atomic_write_text",
    "copy_file",
    "json_text",
    "remove_stale_temporaries",
]

TEMP_SUFFIX = ".fttpnn-tmp"
TEMP_PATTERN = f".*{TEMP_SUFFIX}"
"""Glob of the temporary files :func:`atomic_write` creates (never a result)."""


def atomic_write(path: str | Path, write: Callable[[IO[bytes]], Any]) -> Path:
    """Write a file through ``write(handle)`` and move it into place whole.

    Args:
        path: the file to create or replace (its folder must exist).
        write: writes the content to the binary handle it is given.

    Returns:
        the path written.
    """
    target = Path(path)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=TEMP_SUFFIX)
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 is not what a results file should be
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def atomic_write_text(path: str | Path, text: str) -> Path:
    """:func:`atomic_write` of a UTF-8 text."""
    data = text.encode("utf-8")
    return atomic_write(path, lambda handle: handle.write(data))


def copy_file(source: str | Path, target: str | Path) -> Path:
    """Copy ``source`` to ``target`` through :func:`atomic_write`."""
    with open(source, "rb") as src:
        return atomic_write(target, lambda handle: shutil.copyfileobj(src, handle))


def json_text(data: Any) -> str:
    """The package's JSON layout: sorted keys, two-space indent, a final newline."""
    return json.dumps(data, indent=2, sort_keys=True, allow_nan=True) + "\n"


def remove_stale_temporaries(folder: str | Path) -> int:
    """Delete the temporary files a killed save left under ``folder``; returns how many."""
    root = Path(folder)
    if not root.is_dir():
        return 0
    removed = 0
    for stale in root.rglob(TEMP_PATTERN):
        if stale.is_file():
            stale.unlink(missing_ok=True)
            removed += 1
    return removed

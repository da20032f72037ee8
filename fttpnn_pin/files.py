"""Every file and results folder the package writes goes through here: whole, or not at all.

:func:`atomic_write` writes to a hidden temporary name in the target's folder and renames it
into place (``os.replace`` is atomic on one file system), so a reader never sees a
half-written ``run.npz``, ``summary.json``, figure, report or HTML page, and a failure (or
Ctrl-C) mid-write leaves the previous file as it was. The temporary names share one pattern
(:data:`TEMP_PATTERN`); a save killed outright (SIGKILL) can leave one behind, and
:func:`remove_stale_temporaries` clears them.

A results folder (``simulate --out``, ``compare --out``, ``reproduce --out``) is written
under a hidden staging name beside it (:func:`staged_folder`) and moved into place whole when
the command succeeds: a folder from an earlier run is replaced whole, or left untouched if the
command fails or is interrupted, never mixed. The folder is checked writable before any work
starts (:func:`check_output_folder`), and only an empty folder or one the package wrote (it
holds :data:`MARKER`) is ever replaced.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from ._version import __version__
from .errors import ConfigError

__all__ = [
    "MARKER",
    "STAGE_SUFFIX",
    "TEMP_PATTERN",
    "TEMP_SUFFIX",
    "abandon_staged",
    "atomic_write",
    "atomic_write_text",
    "check_output_folder",
    "check_writable_folder",
    "copy_file",
    "json_safe",
    "json_text",
    "remove_stale_temporaries",
    "staged_folder",
]

TEMP_SUFFIX = ".fttpnn-tmp"
TEMP_PATTERN = f".*{TEMP_SUFFIX}"
"""Glob of the temporary files :func:`atomic_write` creates (never a result)."""
STAGE_SUFFIX = ".fttpnn-stage"
"""Suffix of a results folder being written (hidden, beside its target)."""
MARKER = ".fttpnn-pin"
"""The file every results folder holds: which command wrote it, and the package version."""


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
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 is not what a results file should be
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


def json_safe(data: Any) -> Any:
    """``data`` with every NaN or infinite number replaced by None (JSON ``null``)."""
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {k: json_safe(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [json_safe(v) for v in data]
    return data


def json_text(data: Any) -> str:
    """The package's JSON: strict (undefined numbers are ``null``, never ``NaN``), sorted
    keys, two-space indent, a final newline."""
    return json.dumps(json_safe(data), indent=2, sort_keys=True, allow_nan=False) + "\n"


def remove_stale_temporaries(folder: str | Path) -> int:
    """Delete what a killed save left under ``folder`` (temporary files) and beside it (its
    staging folders); returns how many were removed."""
    root = Path(folder)
    removed = 0
    if root.is_dir():
        for stale in root.rglob(TEMP_PATTERN):
            if stale.is_file():
                stale.unlink(missing_ok=True)
                removed += 1
    if root.parent.is_dir():
        for stage in root.parent.glob(f".{root.name}.*{STAGE_SUFFIX}"):
            if _writer_alive(stage):  # another command is writing this folder right now
                continue
            shutil.rmtree(stage, ignore_errors=True)
            removed += 1
    return removed


def _writer_alive(stage: Path) -> bool:
    """Whether the process named in a staging folder's name (``.<name>.<pid>...``) runs."""
    try:
        pid = int(stage.name.split(".")[2])
    except (IndexError, ValueError):
        return False
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


_STAGED: set[Path] = set()
"""Staging folders this process is writing (removed by :func:`abandon_staged`)."""


def abandon_staged() -> None:
    """Remove every staging folder this process is writing (on Ctrl-C): targets stay as they
    were."""
    for stage in list(_STAGED):
        shutil.rmtree(stage, ignore_errors=True)
        _STAGED.discard(stage)


def _ours(folder: Path) -> bool:
    """Whether replacing ``folder`` loses nothing a user put there: empty, or written by us."""
    return not any(folder.iterdir()) or (folder / MARKER).is_file()


def check_output_folder(folder: str | Path, option: str) -> Path:
    """Refuse, before any work, a results folder that cannot be written or must not be replaced.

    Args:
        folder: the folder a command will (re)create.
        option: how the user gave it, for the message (``--out``).

    Raises:
        ConfigError: it is a file, lies under a file, sits where nothing can be written, or
            holds files the package did not write.
    """
    target = Path(folder)
    if target.exists() and not target.is_dir():
        raise ConfigError(f"{option} {target} is a file, not a folder; choose another path")
    if target.is_dir() and not _ours(target):
        raise ConfigError(
            f"{option} {target} holds files fttpnn-pin did not write (no {MARKER} in it); "
            "choose an empty or new folder, so nothing of yours is replaced"
        )
    check_writable_folder(target.resolve().parent, option, shown=target)
    return target


def check_writable_folder(folder: str | Path, option: str, shown: Path | None = None) -> Path:
    """Refuse a folder that files cannot be written into (or created under), before any work.

    The nearest existing folder on the way is probed by creating (and removing) a file in
    it: permissions, read-only and special file systems (``/proc``) all answer truthfully.

    Raises:
        ConfigError: a file stands in the way, or nothing can be written there.
    """
    shown = Path(folder) if shown is None else shown
    where = Path(folder).resolve()
    if where.exists() and not where.is_dir():
        raise ConfigError(f"{option} {shown}: {where} is a file, not a folder; fix the path")
    while not where.exists():
        where = where.parent
    if not where.is_dir():
        raise ConfigError(f"{option} {shown}: {where} is a file, not a folder; fix the path")
    try:
        fd, probe = tempfile.mkstemp(dir=where, prefix=".fttpnn-probe.", suffix=TEMP_SUFFIX)
    except OSError as exc:
        raise ConfigError(
            f"cannot write {option} {shown}: {where} is not writable ({exc.strerror}); "
            "choose a folder you can write to"
        ) from None
    os.close(fd)
    os.unlink(probe)
    return Path(folder)


@contextmanager
def staged_folder(target: str | Path, command: str) -> Iterator[Path]:
    """Write a results folder under a staging name beside ``target``, then move it in whole.

    On success the staged folder replaces ``target`` (an earlier run's folder goes whole); on
    any exception, Ctrl-C included, the staged folder is removed and ``target`` is untouched.

    Args:
        target: the results folder (checked by :func:`check_output_folder` first).
        command: what writes it, recorded in its :data:`MARKER`.

    Yields:
        the staging folder to write into.
    """
    final = Path(target).resolve()
    final.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(final)
    stage = Path(
        tempfile.mkdtemp(
            dir=final.parent, prefix=f".{final.name}.{os.getpid()}.", suffix=STAGE_SUFFIX
        )
    )
    _STAGED.add(stage)
    try:
        yield stage
        (stage / MARKER).write_text(f"{command}\nfttpnn-pin {__version__}\n")
        os.chmod(stage, 0o777 & ~_umask())  # mkdtemp's 0700 is not what a results folder is
        if final.is_dir():
            if not _ours(final):  # something was put there meanwhile: leave it be
                raise ConfigError(f"{final} gained files fttpnn-pin did not write; not replaced")
            old = final.with_name(f".{final.name}.{os.getpid()}.old{STAGE_SUFFIX}")
            os.replace(final, old)
            try:
                os.replace(stage, final)
            except BaseException:
                os.replace(old, final)
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(stage, final)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    finally:
        _STAGED.discard(stage)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask

"""Every file and results folder the package writes goes through here: whole, or not at all.

:func:`atomic_write` writes to a hidden temporary name in the target's folder and renames it
into place (``os.replace`` is atomic on one file system), so a reader never sees a
half-written ``run.npz``, ``summary.json``, figure, report or HTML page, and a failure (or
Ctrl-C) mid-write leaves the previous file as it was. It replaces only a regular file: a
FIFO, a device, a socket, a folder or a symbolic link at the target is refused, never turned
into a file. The temporary names share one pattern (:data:`TEMP_PATTERN`); a save killed
outright (SIGKILL) can leave one behind, and :func:`remove_stale_temporaries` clears them.

A results folder (``simulate --out``, ``compare --out``, ``reproduce --out``) is written
under a hidden staging name beside it (:func:`staged_folder`) and moved into place whole when
the command succeeds: a folder from an earlier run is replaced whole, or left untouched if the
command fails or is interrupted, never mixed. ``study --out`` is written in place over time
(:func:`writing_in_place`: on Ctrl-C or SIGTERM its temporary files go, its finished files
stay). A full disk's ``OSError`` names the user's path, not a temporary or staging name
(:func:`atomic_write`, :func:`as_written_to`).

Ownership. Every results folder holds :data:`MARKER`, a short text naming the command that
wrote it, the package version, the folder's KIND (:data:`KINDS`: run, comparison,
reproduction, study) and, for a staged folder, the manifest of every file it was written
with. A command replaces (or, for a study, writes into and resumes) a folder only if it is
empty, or of the command's own kind and holding nothing but the package's files: those of
the manifest, or, for a study (written file by file, by worker processes) and for a marker
of an earlier version (the command's name on its first line, no manifest), the files the
kind's rule (:data:`KIND_RULES`) names. Anything else is refused before any work starts
(:func:`check_output_folder`), naming the first foreign files and how many there are.

Paths. Every output path the user names is checked before any work: a results folder or a
folder to write into must be a folder or absent, an output file a regular file or absent
(:func:`check_output_file`), and the last component of either must not be a symbolic link
(replacing a link would break it, writing through it would write where the path does not
say); the folder it goes into must be writable, each new name short enough for the file
system, and any other ``OSError`` on the way (a name too long, a loop of links, a
permission) is one line naming the path and the system's reason. An output file must not
be one of the command's inputs (:func:`check_not_input`: the same path once links are
resolved, or the same file by device and inode).
"""

from __future__ import annotations

import errno
import fnmatch
import hashlib
import json
import math
import os
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import IO, Any

from ._version import __version__
from .errors import ConfigError

__all__ = [
    "IN_PLACE_KINDS",
    "KINDS",
    "KIND_RULES",
    "MARKER",
    "STAGE_SUFFIX",
    "TEMP_PATTERN",
    "TEMP_SUFFIX",
    "abandon_staged",
    "as_written_to",
    "atomic_write",
    "atomic_write_text",
    "check_not_input",
    "check_not_inside",
    "check_output_dir",
    "check_output_file",
    "check_output_folder",
    "check_writable_folder",
    "copy_file",
    "folder_kind",
    "hidden_name",
    "json_safe",
    "json_text",
    "kind_of_command",
    "remove_stale_temporaries",
    "replace_folder",
    "staged_folder",
    "write_marker",
    "writing_in_place",
]

TEMP_SUFFIX = ".fttpnn-tmp"
TEMP_PATTERN = f".*{TEMP_SUFFIX}"
"""Glob of the temporary files :func:`atomic_write` creates (never a result)."""
STAGE_SUFFIX = ".fttpnn-stage"
"""Suffix of a results folder being written (hidden, beside its target)."""
MARKER = ".fttpnn-pin"
"""The file every results folder holds: which command wrote it, the package version, the
folder's kind and (staged folders) the manifest of the files written."""

KINDS: dict[str, str] = {
    "simulate": "run",
    "compare": "comparison",
    "reproduce": "reproduction",
    "study": "study",
    "tune": "tune",
}
"""The kind of results folder each command writes."""
IN_PLACE_KINDS = frozenset({"study", "tune"})
"""Kinds written in place (not staged): the folder itself must be writable."""

_ID = "[0-9a-f]" * 16  # a study run's id (fttpnn_pin.study.expand)
_FIGURES = ("path.png", "axis_*.png", "torque.png", "estimates.png")  # viz.any_arm
KIND_RULES: dict[str, tuple[str, ...]] = {
    "run": ("run.npz", "summary.json", *_FIGURES),
    "comparison": ("*/run.npz", "*/summary.json", *_FIGURES),
    "reproduction": (
        "runs/*/run.npz",
        "runs/*/summary.json",
        "runs/*/wall.json",
        "fig*.png",
        "report.md",
        "report.html",
        "replay_*.html",
    ),
    "study": (
        "study.json",
        "results.csv",
        "study.md",
        "distributions.png",
        "held_*.png",
        f"runs/{_ID}/summary.json",
        f"runs/{_ID}/run.npz",
        f"runs/{_ID}/wall.json",
        f"runs/.{_ID}.killed",
    ),
    "tune": (  # fttpnn_pin.tune: Optuna's journal (and its lock, left by a kill), the runs
        "tune.json",
        "optuna.journal",
        "optuna.journal.lock",
        "trials.csv",
        "pareto.csv",
        "best.toml",
        "best/trial_*.toml",
        "tune.md",
        "*.png",
        f"runs/{_ID}/summary.json",
        f"runs/{_ID}/run.npz",
        f"runs/{_ID}/wall.json",
        f"runs/.{_ID}.killed",
    ),
}
"""Per kind, the files (``/``-separated globs, one per path segment) its command writes: the
ownership rule of a study folder, which grows run by run, and of a marker without manifest."""

_MARKER_LIMIT = 1 << 22  # a marker longer than this was not written by the package
_SHOWN = 3  # foreign files named in a refusal


def hidden_name(name: str) -> str:
    """``name``, shortened (with a digest, so distinct names stay distinct) where it is the
    prefix of a hidden name beside it, so that a name near the file system's limit still
    leaves room for the temporary and staging names."""
    if len(name) <= 64:
        return name
    return f"{name[:48]}-{hashlib.sha256(name.encode('utf-8', 'surrogateescape')).hexdigest()[:8]}"


def _mode(path: Path) -> int | None:
    """``lstat``'s mode of ``path`` (a link is not followed), or None if nothing is there."""
    try:
        return os.lstat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):  # a file on the way: nothing is there
        return None


def _node(mode: int) -> str:
    """What kind of file system node ``mode`` is, in words."""
    for test, words in (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISREG, "a file"),
        (stat.S_ISLNK, "a symbolic link"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return words
    return "a special file"


def _check_node(path: Path, option: str, folder: bool) -> bool:
    """Refuse ``path`` unless it is absent or (not through a link) a folder / regular file.

    Returns:
        whether it exists.
    """
    mode = _mode(path)
    if mode is None:
        return False
    wanted = stat.S_ISDIR(mode) if folder else stat.S_ISREG(mode)
    if wanted:
        return True
    expected = "folder" if folder else "regular file"
    if stat.S_ISLNK(mode):
        raise ConfigError(
            f"{option} {path} is a symbolic link (to {os.readlink(path)}); fttpnn-pin writes "
            f"only to a {expected} or a new path, never through a link: give the path it "
            "points to, or another one"
        )
    raise ConfigError(
        f"{option} {path} is {_node(mode)}, not a {expected}; fttpnn-pin replaces only a "
        f"{expected}: choose a new path or a {expected}"
    )


@contextmanager
def _path_errors(option: str, shown: Path) -> Iterator[None]:
    """Any ``OSError`` of a path check as one line naming the path and the system's reason."""
    try:
        yield
    except OSError as exc:
        reason = exc.strerror or str(exc)
        code = errno.errorcode.get(exc.errno or 0, "")
        raise ConfigError(
            f"cannot use {option} {shown}: {reason}{f' ({code})' if code else ''}; "
            "choose another path"
        ) from None


def _check_new_names(path: Path, option: str) -> Path:
    """The nearest existing folder above (or at) ``path``, after checking that every name
    still to be created there fits the file system (its ``NAME_MAX``, its ``PATH_MAX``)."""
    where = path.absolute()
    missing: list[str] = []
    while _mode(where) is None:
        missing.append(where.name)
        where = where.parent
    if missing:
        name_max = os.pathconf(where, "PC_NAME_MAX")
        path_max = os.pathconf(where, "PC_PATH_MAX")
        long = [n for n in missing if len(os.fsencode(n)) > name_max]
        if long:
            raise ConfigError(
                f"cannot use {option} {path}: the name {long[-1][:40]}... is "
                f"{len(os.fsencode(long[-1]))} bytes, more than the {name_max} the file system "
                "allows; choose a shorter name"
            )
        if len(os.fsencode(str(path.absolute()))) >= path_max:
            raise ConfigError(
                f"cannot use {option} {path}: the path is longer than the {path_max} bytes the "
                "file system allows; choose a shorter one"
            )
    return where


def atomic_write(path: str | Path, write: Callable[[IO[bytes]], Any]) -> Path:
    """Write a file through ``write(handle)`` and move it into place whole.

    Args:
        path: the file to create or replace (its folder must exist).
        write: writes the content to the binary handle it is given.

    Returns:
        the path written.

    Raises:
        ConfigError: something other than a regular file (a FIFO, a device, a folder, a
            symbolic link) is at ``path``; it is left as it is.
        OSError: as the system raised it; a full disk or quota (``ENOSPC``, ``EDQUOT``)
            names ``path`` as its ``filename`` (a write names no file), and the temporary
            file is gone.
    """
    target = Path(path)
    _check_node(target, "output file", folder=False)
    try:
        fd, tmp = tempfile.mkstemp(
            dir=target.parent, prefix=f".{hidden_name(target.name)}.", suffix=TEMP_SUFFIX
        )
    except OSError as exc:
        raise _naming(exc, target) from None
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 is not what a results file should be
        os.replace(tmp, target)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        named = _naming(exc, target)
        if named is exc:
            raise
        raise named from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def _naming(exc: OSError, target: Path) -> OSError:
    """A full disk's or quota's ``exc`` with the file being written as its filename (the
    user's path, not the temporary name); any other as it is."""
    if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
        return exc
    return OSError(exc.errno, exc.strerror, str(target))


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


def _stage_glob(root: Path) -> str:
    return f".{hidden_name(root.name)}.*{STAGE_SUFFIX}"


def remove_stale_temporaries(folder: str | Path) -> int:
    """Delete what a killed save left under ``folder`` (temporary files) and beside it (its
    staging folders); returns how many were removed."""
    root = Path(folder)
    removed = 0
    if root.is_dir() and not root.is_symlink():
        for stale in root.rglob(TEMP_PATTERN):
            if stale.is_file() and not stale.is_symlink():
                stale.unlink(missing_ok=True)
                removed += 1
    if root.parent.is_dir():
        for stage in root.parent.glob(_stage_glob(root)):
            if _writer_alive(stage):  # another command is writing this folder right now
                continue
            shutil.rmtree(stage, ignore_errors=True)
            removed += 1
    return removed


def _writer_alive(stage: Path) -> bool:
    """Whether the process named in a staging folder's name (``.<name>.<pid>.<tag>`` and the
    suffix) runs; read from the end, since the folder's own name may hold dots."""
    try:
        pid = int(stage.name.removesuffix(STAGE_SUFFIX).split(".")[-2])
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


_IN_PLACE: set[Path] = set()
"""Folders this process writes in place (a study's, a resumable stage): on Ctrl-C their
temporary files go, their finished files stay (:func:`abandon_staged`)."""


def abandon_staged() -> None:
    """Remove every staging folder this process is writing, and the temporary files of the
    folders it writes in place (on Ctrl-C or SIGTERM, its workers stopped first): targets
    stay as they were, and a folder written in place keeps what it finished."""
    for stage in list(_STAGED):
        shutil.rmtree(stage, ignore_errors=True)
        _STAGED.discard(stage)
    for folder in list(_IN_PLACE):
        with suppress(OSError):
            remove_stale_temporaries(folder)


@contextmanager
def writing_in_place(folder: str | Path) -> Iterator[Path]:
    """Mark ``folder`` as written in place by this command (and its workers) while the block
    runs, so that :func:`abandon_staged` clears the temporary files a stopped worker left
    there; and clear them when the block ends by an exception: a local pool ends its
    workers when one of them fails (a full disk), and another may have been saving a run.
    The caller holds the folder's lock: no other command writes it."""
    path = Path(folder).resolve()
    _IN_PLACE.add(path)
    try:
        yield path
    except BaseException:
        with suppress(OSError):
            remove_stale_temporaries(path)
        raise
    finally:
        _IN_PLACE.discard(path)


def kind_of_command(command: str) -> str | None:
    """The folder kind of a marker's first line or a command (``fttpnn-pin reproduce
    --duration 1``, and the study's old ``written by fttpnn-pin study``), or None."""
    words = command.split()
    for k, word in enumerate(words[:-1]):
        if word == "fttpnn-pin" and words[k + 1] in KINDS:
            return KINDS[words[k + 1]]
    return None


def _marker_text(command: str, kind: str, files: list[str] | None) -> str:
    lines = [command, f"fttpnn-pin {__version__}", f"kind: {kind}"]
    if files is None:
        lines.append(f"files: by the {kind} rule (written in place; see fttpnn_pin.files)")
    else:
        lines += ["files:", *(f"  {name}" for name in files)]
    return "\n".join(lines) + "\n"


def write_marker(
    folder: str | Path, command: str, kind: str, files: list[str] | None = None
) -> Path:
    """Write ``folder``'s :data:`MARKER` (atomically): the command, the version, the kind and
    the manifest ``files`` (relative ``/`` paths; None: the kind's rule covers them)."""
    if kind not in KIND_RULES:
        raise ValueError(f"unknown results folder kind {kind!r}")
    return atomic_write_text(Path(folder) / MARKER, _marker_text(command, kind, files))


def _read_marker(
    folder: Path, option: str = "folder"
) -> tuple[str, str, frozenset[str] | None] | None:
    """(first line, kind, manifest or None) of ``folder``'s marker; None if it has none.

    Raises:
        ConfigError: the marker is not a regular file, too long, or names no kind.
    """
    marker = folder / MARKER
    mode = _mode(marker)
    if mode is None:
        return None
    bad = f"{option} {folder}: its {MARKER} is not a marker fttpnn-pin wrote"
    fix = "choose another folder, or remove it if the folder is yours to replace"
    if not stat.S_ISREG(mode):  # never read a FIFO or a device: it may never answer
        raise ConfigError(f"{bad} ({_node(mode)}); {fix}")
    with open(marker, "rb") as handle:
        data = handle.read(_MARKER_LIMIT + 1)
    lines = data.decode("utf-8", "replace").splitlines() if len(data) <= _MARKER_LIMIT else []
    fields = dict(line.split(": ", 1) for line in lines[1:] if ": " in line)
    kind = fields.get("kind") or (kind_of_command(lines[0]) if lines else None)
    if kind not in KIND_RULES:
        raise ConfigError(f"{bad} (it names no kind of results folder); {fix}")
    manifest = None
    if "files:" in lines:
        manifest = frozenset(
            line.strip() for line in lines[lines.index("files:") + 1 :] if line.startswith("  ")
        )
    return lines[0], kind, manifest


def folder_kind(folder: str | Path) -> str | None:
    """The kind recorded in ``folder``'s marker, or None if it has none (or is no folder)."""
    path = Path(folder)
    if _mode(path) is None or not path.is_dir():
        return None
    found = _read_marker(path)
    return None if found is None else found[1]


def _entries(folder: Path, prefix: str = "") -> Iterator[tuple[str, os.DirEntry[str]]]:
    """Every entry under ``folder`` (relative ``/`` path, entry), links not followed, sorted
    (so a refusal names the same files every time)."""
    with os.scandir(folder) as listing:
        entries = sorted(listing, key=lambda e: e.name)
    for entry in entries:
        rel = f"{prefix}{entry.name}"
        yield rel, entry
        if entry.is_dir(follow_symlinks=False):
            yield from _entries(Path(entry.path), f"{rel}/")


def _covered(rel: str, patterns: frozenset[str] | tuple[str, ...], folder: bool) -> bool:
    """Whether ``rel`` is one of the patterns' files (or, for a folder, on the way to one)."""
    parts = rel.split("/")
    for pattern in patterns:
        segments = pattern.split("/")
        deep = len(segments) > len(parts) if folder else len(segments) == len(parts)
        if deep and all(fnmatch.fnmatchcase(p, s) for p, s in zip(parts, segments, strict=False)):
            return True
    return False


def _foreign(folder: Path, kind: str, manifest: frozenset[str] | None) -> list[str]:
    """The entries of a package folder that the package did not write: not in its manifest
    (or its kind's rule), or no longer a regular file / folder."""
    rule = KIND_RULES[kind] if manifest is None else manifest
    found = []
    for rel, entry in _entries(folder):
        if rel == MARKER:
            continue
        if entry.is_dir(follow_symlinks=False):
            ours = _covered(rel, rule, folder=True)
        else:
            regular = entry.is_file(follow_symlinks=False)
            temporary = fnmatch.fnmatchcase(entry.name, TEMP_PATTERN)  # a killed save's
            ours = regular and (temporary or _covered(rel, rule, folder=False))
        if not ours:
            found.append(rel + ("/" if entry.is_dir(follow_symlinks=False) else ""))
    return found


def _listing(names: list[str]) -> str:
    shown = ", ".join(names[:_SHOWN])
    more = f" and {len(names) - _SHOWN} more" if len(names) > _SHOWN else ""
    return f"{len(names)} {'entry' if len(names) == 1 else 'entries'}: {shown}{more}"


def _check_owned(target: Path, option: str, kind: str | None) -> None:
    """Refuse an existing folder unless it is empty, or the package's, of ``kind`` (None:
    any kind), holding only files the package wrote."""
    found = _read_marker(target, option)
    if found is None:
        top = sorted(os.listdir(target))  # without a marker, never walk (it may be a home)
        if top:
            raise ConfigError(
                f"{option} {target} holds files fttpnn-pin did not write ({_listing(top)}; no "
                f"{MARKER} marker); choose an empty or new folder, so nothing of yours is "
                "replaced"
            )
        return
    command, other, manifest = found
    if kind is not None and other != kind:
        verb = "writes into" if kind in IN_PLACE_KINDS else "replaces"
        raise ConfigError(
            f"{option} {target} is a {other} folder (written by {command}), not a {kind} "
            f"folder; a command {verb} only a folder of its own kind: choose another folder"
        )
    foreign = _foreign(target, other, manifest)
    if foreign:
        raise ConfigError(
            f"{option} {target} is a {other} folder but holds files fttpnn-pin did not write "
            f"({_listing(foreign)}); move them out or choose another folder, so nothing of "
            "yours is replaced"
        )


def check_output_folder(folder: str | Path, option: str, kind: str | None = None) -> Path:
    """Refuse, before any work, a results folder that cannot be written or must not be replaced.

    Args:
        folder: the folder a command will (re)create, or (a study) write into.
        option: how the user gave it, for the message (``--out``).
        kind: the kind of folder the command writes (:data:`KINDS`); None accepts a package
            folder of any kind (:func:`staged_folder` checks its own kind again).

    Returns:
        ``folder`` as a path.

    Raises:
        ConfigError: it is not a folder (a file, a FIFO, a device, a symbolic link), is of
            another kind, holds files the package did not write, or cannot be written (or
            created); or any ``OSError`` while looking (a name too long).
    """
    target = Path(folder)
    with _path_errors(option, target):
        if _check_node(target, option, folder=True):
            _check_owned(target, option, kind)
        if kind in IN_PLACE_KINDS and _mode(target) is not None:
            check_writable_folder(target, option, shown=target)  # written into, not beside
        check_writable_folder(target.absolute().parent, option, shown=target)
        _check_new_names(target, option)
    return target


def check_output_file(path: str | Path, option: str) -> Path:
    """Refuse, before any work, an output file path that is not a regular file or absent.

    Args:
        path: the file a command will create or replace (``--html``, ``--docs``).
        option: how the user gave it, for the message.

    Returns:
        ``path`` as a path.

    Raises:
        ConfigError: a FIFO, device, socket, folder or symbolic link is there, its folder
            cannot be written (or created), its name is too long, or any ``OSError``.
    """
    target = Path(path)
    with _path_errors(option, target):
        _check_node(target, option, folder=False)
        check_writable_folder(target.absolute().parent, option, shown=target)
        _check_new_names(target, option)
    return target


def check_output_dir(folder: str | Path, option: str) -> Path:
    """Refuse, before any work, a folder files will be written into (not replaced, no
    marker: ``--figures DIR``) unless it is a folder or absent, and writable.

    Raises:
        ConfigError: a file, FIFO, device or symbolic link is there, it cannot be written
            (or created), its name is too long, or any ``OSError``.
    """
    target = Path(folder)
    with _path_errors(option, target):
        _check_node(target, option, folder=True)
        check_writable_folder(target, option, shown=target)
        _check_new_names(target, option)
    return target


def _real(path: Path) -> Path:
    try:
        return path.resolve()
    except (OSError, RuntimeError):  # a loop of links (RuntimeError before Python 3.13)
        return path.absolute()


def _inode(path: Path) -> tuple[int, int] | None:
    try:
        found = os.stat(path)  # follows links: a hard link or a link to it is the same file
    except (OSError, ValueError):
        return None
    return found.st_dev, found.st_ino


def check_not_input(path: str | Path, option: str, inputs: Mapping[str, str | Path]) -> None:
    """Refuse, before any work, an output file that is one of the command's inputs: the
    same path once links and ``..`` are resolved, or the same file (``st_dev`` and
    ``st_ino``: a hard link, a link to it).

    Args:
        path: the file the command will write.
        option: how the user gave it, for the message.
        inputs: what each input is, in words (``"the run file"``) -> its path; absent
            inputs are compared by path only.

    Raises:
        ConfigError: it is one of them.
    """
    target = Path(path)
    real, inode = _real(target), _inode(target)
    for what, source in inputs.items():
        src = Path(source)
        if _real(src) == real or (inode is not None and _inode(src) == inode):
            raise ConfigError(
                f"{option} {path} is {what} ({source}); writing there would destroy it: choose "
                "another path"
            )


def check_not_inside(path: str | Path, option: str, folder: str | Path, folder_option: str) -> None:
    """Refuse ``path`` if it lies in (or is) ``folder``, which the command replaces whole.

    Raises:
        ConfigError: it does.
    """
    inner, outer = Path(path).resolve(), Path(folder).resolve()
    if inner == outer or outer in inner.parents:
        raise ConfigError(
            f"{option} {path} lies inside {folder_option} {folder}, which is replaced whole; "
            "choose a path outside it"
        )


def check_writable_folder(folder: str | Path, option: str, shown: Path | None = None) -> Path:
    """Refuse a folder that files cannot be written into (or created under), before any work.

    The nearest existing folder on the way is probed by creating (and removing) a file in
    it: permissions, read-only and special file systems (``/proc``) all answer truthfully.

    Raises:
        ConfigError: a file stands in the way, nothing can be written there, or any
            ``OSError`` while looking.
    """
    shown = Path(folder) if shown is None else shown
    with _path_errors(option, shown):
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


def _manifest(stage: Path) -> list[str]:
    """Every file written into a staging folder (relative ``/`` paths, sorted)."""
    return [rel for rel, entry in _entries(stage) if not entry.is_dir(follow_symlinks=False)]


def replace_folder(stage: Path, final: Path) -> None:
    """Put the folder ``stage`` where ``final`` is, whole: an existing ``final`` is moved
    aside first (a hidden name beside it), put back if the move fails, then removed. The
    caller checks that ``final`` is the package's to replace."""
    if not final.is_dir():
        os.replace(stage, final)
        return
    old = final.with_name(f".{hidden_name(final.name)}.{os.getpid()}.old{STAGE_SUFFIX}")
    os.replace(final, old)
    try:
        os.replace(stage, final)
    except BaseException:
        os.replace(old, final)
        raise
    shutil.rmtree(old, ignore_errors=True)


@contextmanager
def staged_folder(target: str | Path, command: str, kind: str | None = None) -> Iterator[Path]:
    """Write a results folder under a staging name beside ``target``, then move it in whole.

    On success the staged folder, with its :data:`MARKER` (kind and manifest), replaces
    ``target`` (an earlier run's folder goes whole); on any exception, Ctrl-C included, the
    staged folder is removed and ``target`` is untouched. ``target`` is checked again (its
    kind, its files) on entry, and just before it is replaced.

    Args:
        target: the results folder (checked by :func:`check_output_folder` first).
        command: what writes it, recorded in its :data:`MARKER`.
        kind: the folder's kind (default: the one of ``command``'s subcommand).

    Yields:
        the staging folder to write into.
    """
    kind = kind or kind_of_command(command)
    if kind is None or kind in IN_PLACE_KINDS:
        raise ValueError(f"no staged kind of results folder for {command!r}")
    check_output_folder(target, "--out", kind)
    final = Path(target).resolve()
    final.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(final)
    stage = Path(
        tempfile.mkdtemp(
            dir=final.parent,
            prefix=f".{hidden_name(final.name)}.{os.getpid()}.",
            suffix=STAGE_SUFFIX,
        )
    )
    _STAGED.add(stage)
    try:
        yield stage
        write_marker(stage, command, kind, _manifest(stage))
        os.chmod(stage, 0o777 & ~_umask())  # mkdtemp's 0700 is not what a results folder is
        if final.is_dir():
            # something may have been put there meanwhile: leave it be
            _check_owned(final, "--out", kind)
        replace_folder(stage, final)
    except OSError as exc:
        shutil.rmtree(stage, ignore_errors=True)
        named = as_written_to(exc, stage, final)
        if named is exc:
            raise
        raise named from None
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    finally:
        _STAGED.discard(stage)


def as_written_to(exc: OSError, stage: Path, final: Path) -> OSError:
    """A full disk's or quota's ``exc`` raised writing into ``stage`` (a hidden folder the
    user never named) with the path the file would have had in ``final``; any other as it
    is."""
    name = exc.filename
    if exc.errno not in (errno.ENOSPC, errno.EDQUOT) or not isinstance(name, str):
        return exc
    try:
        inside = Path(name).relative_to(stage)
    except ValueError:
        return exc
    return OSError(exc.errno, exc.strerror, str(final / inside))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask

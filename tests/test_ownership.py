"""Ownership of outputs: a results folder is replaced (a study's written into) only when it is
of the command's own kind and holds nothing but the package's files; every output path is a
regular file / folder or absent, never a link; path errors are one line.

Library-level tables first (fast, every case), then the hostile user's commands in a fresh
process each: one line on stderr, exit 2, and the user's files exactly as they were.
"""

from __future__ import annotations

import errno
import os
import socket
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import pytest

from fttpnn_pin import files
from fttpnn_pin.errors import ConfigError
from fttpnn_pin.files import (
    MARKER,
    STAGE_SUFFIX,
    TEMP_SUFFIX,
    atomic_write_text,
    check_output_dir,
    check_output_file,
    check_output_folder,
    folder_kind,
    remove_stale_temporaries,
    staged_folder,
    write_marker,
)

RUN_ID = "0123456789abcdef"  # the shape of a study run's id


def _snapshot(folder: Path) -> dict[str, bytes | str]:
    """Every entry under ``folder``: a file's bytes, a link's target, else its kind."""
    found: dict[str, bytes | str] = {}
    for path in sorted(folder.rglob("*")):
        rel = str(path.relative_to(folder))
        if path.is_symlink():
            found[rel] = f"-> {os.readlink(path)}"
        elif path.is_file():
            found[rel] = path.read_bytes()
        else:
            found[rel] = "dir" if path.is_dir() else "special"
    return found


def _staged(folder: Path, command: str, names: dict[str, str]) -> Path:
    """A results folder written the package's way, holding ``names`` (path -> text)."""
    with staged_folder(folder, command) as stage:
        for name, text in names.items():
            (stage / name).parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(stage / name, text)
    return folder


def _run(tmp: Path) -> Path:
    return _staged(tmp / "res", "fttpnn-pin simulate", {"run.npz": "npz", "summary.json": "{}"})


def _comparison(tmp: Path) -> Path:
    names = {f"{c}/{f}": c for c in ("fttpnn", "pid") for f in ("run.npz", "summary.json")}
    return _staged(tmp / "res", "fttpnn-pin compare", names)


def _study(tmp: Path) -> Path:
    folder = tmp / "res"
    (folder / "runs" / RUN_ID).mkdir(parents=True)
    write_marker(folder, "fttpnn-pin study", "study")
    for name in ("study.json", "results.csv", "study.md", "held_1_seed.png",
                 f"runs/{RUN_ID}/summary.json", f"runs/{RUN_ID}/wall.json"):  # fmt: skip
        (folder / name).write_text("x")
    (folder / "runs" / RUN_ID / f".summary.json.x{TEMP_SUFFIX}").write_text("{")  # killed save
    return folder


def _legacy(first_line: str, names: tuple[str, ...]) -> Callable[[Path], Path]:
    """A folder of the earlier version: the command on the marker's first line, no kind."""

    def make(tmp: Path) -> Path:
        folder = tmp / "res"
        folder.mkdir()
        (folder / MARKER).write_text(f"{first_line}\nfttpnn-pin 0.1.0\n")
        for name in names:
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            (folder / name).write_text(name)
        return folder

    return make


def _add(rel: str, how: str = "file") -> Callable[[Path], None]:
    def change(folder: Path) -> None:
        path = folder / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if how == "file":
            path.write_text("the user's")
        elif how == "dir":
            path.mkdir()
        elif how == "link":
            path.unlink()
            path.symlink_to("/etc/hostname")
        elif how == "fifo":
            path.unlink(missing_ok=True)
            os.mkfifo(path)

    return change


def _nothing(folder: Path) -> None:
    del folder


def _marker(text: str) -> Callable[[Path], None]:
    def change(folder: Path) -> None:
        (folder / MARKER).write_text(text)

    return change


def _marker_fifo(folder: Path) -> None:
    (folder / MARKER).unlink()
    os.mkfifo(folder / MARKER)


def _many(folder: Path) -> None:
    for name in "abcde":
        (folder / f"{name}.txt").write_text(name)


# (id, folder maker, change, the command's kind, words of the refusal or None: accepted)
OWNERSHIP = [
    ("run, as written", _run, _nothing, "run", None),
    ("run + notes.txt", _run, _add("notes.txt"), "run",
     "is a run folder but holds files fttpnn-pin did not write (1 entry: notes.txt)"),
    ("run + five files", _run, _many, "run", "(5 entries: a.txt, b.txt, c.txt and 2 more)"),
    ("run + empty folder", _run, _add("mine", "dir"), "run", "(1 entry: mine/)"),
    ("run.npz made a link", _run, _add("run.npz", "link"), "run", "(1 entry: run.npz)"),
    ("run.npz made a FIFO", _run, _add("run.npz", "fifo"), "run", "(1 entry: run.npz)"),
    ("a FIFO in a new folder", _run, _add("x/p", "fifo"), "run", "(2 entries: x/, x/p)"),
    ("run for compare", _run, _nothing, "comparison",
     "is a run folder (written by fttpnn-pin simulate), not a comparison folder"),
    ("run for study", _run, _nothing, "study",
     "not a study folder; a command writes into only a folder of its own kind"),
    ("comparison, as written", _comparison, _nothing, "comparison", None),
    ("comparison + pid/notes", _comparison, _add("pid/notes.md"), "comparison",
     "(1 entry: pid/notes.md)"),
    ("comparison for simulate", _comparison, _nothing, "run", "is a comparison folder"),
    ("study, as written", _study, _nothing, "study", None),
    ("study, a later run", _study, _add("runs/fedcba9876543210/summary.json"), "study", None),
    ("study + notes", _study, _add(f"runs/{RUN_ID}/notes.txt"), "study",
     f"(1 entry: runs/{RUN_ID}/notes.txt)"),
    ("study + a foreign run folder", _study, _add("runs/mine/summary.json"), "study",
     "(2 entries: runs/mine/, runs/mine/summary.json)"),
    ("study for simulate", _study, _nothing, "run",
     "is a study folder (written by fttpnn-pin study), not a run folder; a command replaces"),
    ("study for reproduce", _study, _nothing, "reproduction", "not a reproduction folder"),
    ("old run", _legacy("fttpnn-pin simulate", ("run.npz", "summary.json", "axis_1.png")),
     _nothing, "run", None),
    ("old run + notes", _legacy("fttpnn-pin simulate", ("run.npz",)), _add("notes.txt"), "run",
     "(1 entry: notes.txt)"),
    ("old study", _legacy("written by fttpnn-pin study", ("study.json",)), _nothing, "study",
     None),
    ("old study for simulate", _legacy("written by fttpnn-pin study", ()), _nothing, "run",
     "is a study folder"),
    ("old reproduction", _legacy("fttpnn-pin reproduce --duration 0.05",
     ("report.md", "runs/pid/summary.json", "fig03_path.png")), _nothing, "reproduction", None),
    ("old reproduction for compare", _legacy("fttpnn-pin reproduce --duration 0.05", ()),
     _nothing, "comparison", "is a reproduction folder"),
    ("marker of no kind", _run, _marker("hello\n"), "run",
     "is not a marker fttpnn-pin wrote (it names no kind of results folder)"),
    ("marker of an unknown kind", _run, _marker("fttpnn-pin simulate\nkind: mine\n"), "run",
     "names no kind"),
    ("marker is a FIFO", _run, _marker_fifo, "run", "is not a marker fttpnn-pin wrote (a FIFO"),
    ("no marker", _legacy("x", ()), lambda f: (f / MARKER).unlink(), "run", None),
    ("no marker, a file", _legacy("x", ("mine.txt",)), lambda f: (f / MARKER).unlink(), "run",
     "holds files fttpnn-pin did not write (1 entry: mine.txt; no .fttpnn-pin marker)"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("make", "change", "kind", "words"),
    [c[1:] for c in OWNERSHIP],
    ids=[c[0] for c in OWNERSHIP],
)
def test_a_folder_is_replaced_only_by_its_own_kind_holding_only_the_packages_files(
    tmp_path: Path,
    make: Callable[[Path], Path],
    change: Callable[[Path], None],
    kind: str,
    words: str | None,
) -> None:
    folder = make(tmp_path)
    change(folder)
    before = _snapshot(folder)
    if words is None:
        assert check_output_folder(folder, "--out", kind) == folder
    else:
        with pytest.raises(ConfigError) as info:
            check_output_folder(folder, "--out", kind)
        message = str(info.value)
        assert "\n" not in message and message.startswith(f"--out {folder}")
        assert words in message, message
        if kind != "study":  # the staged writer refuses as well, before anything is written
            command = {"run": "simulate", "comparison": "compare", "reproduction": "reproduce"}
            refusal = pytest.raises(ConfigError, match=r"did not write|folder \(|marker")
            with refusal, staged_folder(folder, f"fttpnn-pin {command[kind]}"):
                raise AssertionError("the staged writer must refuse before the work")
    assert _snapshot(folder) == before
    assert not list(tmp_path.glob(f".*{STAGE_SUFFIX}"))


def test_the_marker_records_kind_and_manifest_and_a_rerun_replaces_the_folder_whole(
    tmp_path: Path,
) -> None:
    folder = _comparison(tmp_path)
    text = (folder / MARKER).read_text()
    lines = text.splitlines()
    assert lines[0] == "fttpnn-pin compare" and lines[2] == "kind: comparison"
    assert lines[lines.index("files:") + 1 :] == [
        "  fttpnn/run.npz", "  fttpnn/summary.json", "  pid/run.npz", "  pid/summary.json",
    ]  # fmt: skip
    assert folder_kind(folder) == "comparison"
    again = _staged(tmp_path / "again", "fttpnn-pin compare", {
        f"{c}/{f}": c for c in ("fttpnn", "pid") for f in ("run.npz", "summary.json")})  # fmt: skip
    assert (again / MARKER).read_bytes() == text.encode()  # same inputs, same bytes
    _staged(folder, "fttpnn-pin compare", {"ctc/summary.json": "{}"})
    assert sorted(p.name for p in folder.iterdir()) == [MARKER, "ctc"]


def test_files_put_there_while_the_command_ran_stop_the_replacement(tmp_path: Path) -> None:
    folder = _run(tmp_path)
    refusal = pytest.raises(ConfigError, match=r"did not write \(1 entry: late.txt\)")
    with refusal, staged_folder(folder, "fttpnn-pin simulate") as stage:
        atomic_write_text(stage / "run.npz", "new")
        (folder / "late.txt").write_text("the user's, meanwhile")
    assert (folder / "late.txt").is_file() and (folder / "run.npz").read_text() == "npz"
    assert not list(tmp_path.glob(f".*{STAGE_SUFFIX}"))


def _fifo(tmp: Path) -> Path:
    os.mkfifo(tmp / "pipe")
    return tmp / "pipe"


def _socket(tmp: Path) -> Path:
    here = os.getcwd()
    os.chdir(tmp)  # a socket's address is at most 107 bytes: bind it by its short name
    try:
        server = socket.socket(socket.AF_UNIX)
        server.bind("sock")
        server.close()  # the node stays
    finally:
        os.chdir(here)
    return tmp / "sock"


def _dir(tmp: Path) -> Path:
    (tmp / "d").mkdir()
    return tmp / "d"


def _file(tmp: Path) -> Path:
    (tmp / "f.html").write_text("mine")
    return tmp / "f.html"


def _link(to: Callable[[Path], Path]) -> Callable[[Path], Path]:
    def make(tmp: Path) -> Path:
        target = to(tmp)
        (tmp / "link").symlink_to(target)
        return tmp / "link"

    return make


def _dangling(tmp: Path) -> Path:
    (tmp / "link").symlink_to(tmp / "nowhere")
    return tmp / "link"


def _long(tmp: Path) -> Path:
    return tmp / ("a" * 300)


def _long_in_new(tmp: Path) -> Path:
    return tmp / "new" / ("a" * 300)


def _under_file(tmp: Path) -> Path:
    return _file(tmp) / "x"


def _ok(name: str) -> Callable[[Path], Path]:
    return lambda tmp: tmp / name


CHECKS: dict[str, Callable[[Path, str], Path]] = {
    "file": check_output_file,
    "folder": lambda p, o: check_output_folder(p, o, "run"),
    "dir": check_output_dir,
}

# (id, path maker, which check, words of the refusal or None: accepted)
PATHS = [
    ("file: new", _ok("new.html"), "file", None),
    ("file: regular", _file, "file", None),
    ("file: 250 bytes", _ok("b" * 250), "file", None),
    ("file: FIFO", _fifo, "file", "is a FIFO (named pipe), not a regular file"),
    ("file: socket", _socket, "file", "is a socket, not a regular file"),
    ("file: device", lambda t: Path("/dev/null"), "file", "is a character device"),
    ("file: folder", _dir, "file", "is a folder, not a regular file"),
    ("file: link to a file", _link(_file), "file", "is a symbolic link (to "),
    ("file: dangling link", _dangling, "file", "never through a link"),
    ("file: name too long", _long, "file", "File name too long (ENAMETOOLONG)"),
    ("file: too long, new folder", _long_in_new, "file", "is 300 bytes, more than the 255"),
    ("file: under a file", _under_file, "file", "is a file, not a folder"),
    ("folder: new", _ok("new"), "folder", None),
    ("folder: 250 bytes", _ok("b" * 250), "folder", None),
    ("folder: a file", _file, "folder", "is a file, not a folder"),
    ("folder: FIFO", _fifo, "folder", "is a FIFO (named pipe), not a folder"),
    ("folder: link to a folder", _link(_dir), "folder", "is a symbolic link (to "),
    ("folder: name too long", _long, "folder", "(ENAMETOOLONG)"),
    ("folder: too long, new folder", _long_in_new, "folder", "more than the 255"),
    ("dir: new", _ok("figs"), "dir", None),
    ("dir: existing", _dir, "dir", None),
    ("dir: a file", _file, "dir", "is a file, not a folder"),
    ("dir: link to a folder", _link(_dir), "dir", "never through a link"),
    ("dir: socket", _socket, "dir", "is a socket, not a folder"),
]


@pytest.mark.parametrize(
    ("make", "check", "words"), [c[1:] for c in PATHS], ids=[c[0] for c in PATHS]
)
def test_output_paths_are_a_regular_file_or_folder_or_absent(
    tmp_path: Path, make: Callable[[Path], Path], check: str, words: str | None
) -> None:
    path = make(tmp_path)
    before = _snapshot(tmp_path)
    if words is None:
        assert CHECKS[check](path, "--opt") == path
    else:
        with pytest.raises(ConfigError) as info:
            CHECKS[check](path, "--opt")
        assert "\n" not in str(info.value) and "--opt" in str(info.value)
        assert words in str(info.value), str(info.value)
    assert _snapshot(tmp_path) == before  # a check writes nothing


@pytest.mark.parametrize("make", [_fifo, _socket, _dir, _link(_file)], ids=lambda m: m.__name__)
def test_the_writer_never_turns_another_node_into_a_file(
    tmp_path: Path, make: Callable[[Path], Path]
) -> None:
    path = make(tmp_path)
    before = _snapshot(tmp_path)
    with pytest.raises(ConfigError, match="output file"):
        atomic_write_text(path, "page")
    assert _snapshot(tmp_path) == before


def test_names_near_the_limit_leave_room_for_the_hidden_names(tmp_path: Path) -> None:
    name = "c" * 255
    folder = _staged(tmp_path / name, "fttpnn-pin simulate", {"run.npz": "npz"})
    assert (folder / "run.npz").read_text() == "npz"
    atomic_write_text(tmp_path / ("d" * 255), "page")
    assert sorted(p.name for p in tmp_path.iterdir()) == [name, "d" * 255]


def test_a_study_folder_that_cannot_be_written_into_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    folder = _study(tmp_path)
    real = tempfile.mkstemp

    def read_only(*args: object, dir: str | Path, **kwargs: object) -> tuple[int, str]:
        if Path(dir) == folder.resolve():
            raise OSError(errno.EROFS, os.strerror(errno.EROFS))
        return real(*args, dir=dir, **kwargs)  # type: ignore[call-overload]

    monkeypatch.setattr(files.tempfile, "mkstemp", read_only)
    with pytest.raises(ConfigError, match="is not writable \\(Read-only file system\\)"):
        check_output_folder(folder, "--out", "study")
    check_output_folder(folder.parent / "other", "--out", "run")  # its parent is writable


@pytest.mark.parametrize(
    ("name", "alive"),
    [("res", True), ("res", False), ("res.v2", True), ("res.v2", False)],
)
def test_a_live_writers_staging_folder_is_kept_whatever_the_folders_name(
    tmp_path: Path, name: str, alive: bool
) -> None:
    pid = os.getppid() if alive else 999_999_999  # the parent runs; no process has that id
    stage = tmp_path / f".{name}.{pid}.abc{STAGE_SUFFIX}"
    stage.mkdir()
    remove_stale_temporaries(tmp_path / name)
    assert stage.exists() == alive


# --- the hostile user's commands, each in a fresh process --------------------------------

STUDY = '[study]\nname = "tiny"\ncontrollers = ["pid"]\nseeds = 1\nduration = 0.01\n'


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", *args], cwd=cwd, capture_output=True, text=True,
        timeout=300,
    )  # fmt: skip


def _refused(proc: subprocess.CompletedProcess[str], words: str) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert words in lines[0], lines[0]


def _docs(tmp: Path) -> Path:
    (tmp / "doc.md").write_text("<!-- BEGIN GENERATED -->\n<!-- END GENERATED -->\n")
    return tmp / "doc.md"


def _compare_onto_run(tmp: Path) -> list[str]:
    _add("notes.txt")(_run(tmp))
    return ["compare", "--duration", "0.01", "--out", str(tmp / "res")]


def _study_with_notes(tmp: Path) -> Path:
    folder = _study(tmp)
    _many(folder)
    return folder


def _study_onto(make: Callable[[Path], Path]) -> Callable[[Path], list[str]]:
    def setup(tmp: Path) -> list[str]:
        (tmp / "s.toml").write_text(STUDY)
        return ["study", str(tmp / "s.toml"), "--out", str(make(tmp))]

    return setup


# (id, setup returning the arguments, words)
COMMANDS: list[tuple[str, Callable[[Path], list[str]], str]] = [
    ("simulate onto a study", lambda t: ["simulate", "--duration", "0.01", "--out",
     str(_study(t))], "is a study folder"),
    ("compare onto a run + notes", _compare_onto_run, "is a run folder (written by"),
    ("study onto a run", _study_onto(_run), "not a study folder; a command writes into only"),
    ("study onto its own + notes", _study_onto(_study_with_notes), "(5 entries: a.txt, b.txt"),
    ("reproduce onto a comparison", lambda t: ["reproduce", "--out", str(_comparison(t))],
     "is a comparison folder"),
    ("replay --html FIFO", lambda t: ["replay", "missing.npz", "--html", str(_fifo(t))],
     "is a FIFO (named pipe), not a regular file"),
    ("replay --html socket", lambda t: ["replay", "missing.npz", "--html", str(_socket(t))],
     "is a socket"),
    ("replay --html link", lambda t: ["replay", "missing.npz", "--html", str(_link(_file)(t))],
     "is a symbolic link"),
    ("replay --html too long", lambda t: ["replay", "missing.npz", "--html", str(_long(t))],
     "(ENAMETOOLONG)"),
    ("simulate --out too long", lambda t: ["simulate", "--out", str(_long(t))], "(ENAMETOOLONG)"),
    ("reproduce --docs FIFO", lambda t: ["reproduce", "--out", str(t / "o"), "--docs",
     str(_fifo(t))], "is a FIFO (named pipe), not a regular file"),
    ("reproduce --docs link", lambda t: ["reproduce", "--out", str(t / "o"), "--docs",
     str(_link(_docs)(t))], "is a symbolic link"),
    ("reproduce --figures a file", lambda t: ["reproduce", "--out", str(t / "o"), "--figures",
     str(_file(t))], "f.html is a file, not a folder"),
    ("reproduce --figures inside --out", lambda t: ["reproduce", "--out", str(t / "o"),
     "--figures", str(t / "o" / "figs")], "lies inside --out"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("setup", "words"), [c[1:] for c in COMMANDS], ids=[c[0] for c in COMMANDS]
)
def test_a_hostile_users_command_is_one_line_exit_2_and_touches_nothing(
    tmp_path: Path, setup: Callable[[Path], list[str]], words: str
) -> None:
    work = tmp_path / "w"
    work.mkdir()
    argv = setup(work)
    before = _snapshot(work)
    proc = _cli(*argv, cwd=work)
    _refused(proc, words)
    assert proc.stderr.startswith(f"fttpnn-pin {argv[0]}: error: ")
    assert _snapshot(work) == before


def test_simulate_twice_keeps_the_users_notes(tmp_path: Path) -> None:
    first = _cli("simulate", "--duration", "0.01", "--out", "res", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    (tmp_path / "res" / "notes.txt").write_text("the user's")
    before = _snapshot(tmp_path)
    again = _cli("simulate", "--duration", "0.01", "--out", "res", cwd=tmp_path)
    _refused(again, "holds files fttpnn-pin did not write (1 entry: notes.txt)")
    assert _snapshot(tmp_path) == before
    (tmp_path / "res" / "notes.txt").unlink()
    third = _cli("simulate", "--duration", "0.01", "--out", "res", cwd=tmp_path)
    assert third.returncode == 0, third.stderr
    assert folder_kind(tmp_path / "res") == "run"


@pytest.mark.parametrize("node", ["fifo", "folder", "link"])
def test_the_library_replay_writer_refuses_what_the_cli_refuses(tmp_path: Path, node: str) -> None:
    """write_html_replay, called from Python, checks its path as `replay --html` does, before
    it reads the run (a FIFO would otherwise be replaced by a regular file)."""
    from fttpnn_pin.viz.replay import write_html_replay

    target = tmp_path / "page.html"
    if node == "fifo":
        os.mkfifo(target)
    elif node == "folder":
        target.mkdir()
    else:
        (tmp_path / "real.html").write_text("mine")
        target.symlink_to(tmp_path / "real.html")
    with pytest.raises(ConfigError, match="--html"):
        write_html_replay(None, target)  # type: ignore[arg-type]  # refused before the run
    assert (tmp_path / "real.html").read_text() == "mine" if node == "link" else True
    assert not target.is_file() or target.is_symlink()


def test_a_folder_written_in_place_loses_its_temporaries_when_the_block_fails(
    tmp_path: Path,
) -> None:
    """A block that fails (a pool's worker met a full disk, the pool ended the others) leaves
    no temporary file a stopped worker was saving; what it finished stays; a block that ends
    normally is not swept (it leaves none)."""
    from fttpnn_pin.files import writing_in_place

    run = tmp_path / "runs" / "abc"
    run.mkdir(parents=True)
    (run / "summary.json").write_text("{}")
    stale = run / f".run.npz.x1y2{TEMP_SUFFIX}"
    with pytest.raises(OSError, match="No space"), writing_in_place(tmp_path):
        stale.write_bytes(b"half a run")
        raise OSError(errno.ENOSPC, "No space left on device")
    assert not stale.exists()
    assert (run / "summary.json").read_text() == "{}"
    with writing_in_place(tmp_path):
        stale.write_bytes(b"a save under way")
    assert stale.exists()

"""Read README.md and docs/*.md as Markdown and find every command, output and exit code in them.

The runner behind ``tests/test_docs_commands.py``. It parses the pages with markdown-it-py
(CommonMark: fenced and indented code blocks carry their info string and line map, so a
command's place is ``file:line`` and a ``$`` inside a table or an HTML comment is never taken
for one) and classifies what it finds:

- ``bash`` / ``sh`` blocks: commands, each run in a scratch folder; its exit code is 0 unless
  its line ends with the comment ``# exit N``, which the reader sees too.
- ``console`` blocks: ``$ command`` lines, each followed by the output it prints (stdout and
  stderr, merged as a terminal shows them); the output is compared with the command's real
  one after :func:`normalise`.
- a ``toml`` block whose first line is ``# NAME.toml: ...`` is a file later commands of the same
  page use (written into their scratch folder before they run).
- ``<!-- docs: after COMMAND -->`` just before a block: a command that made the files the block
  reads (``results/simulate/run.npz``); it runs first, in the same folder, and must exit 0.
- a block line ``fttpnn-pin ...`` holding ``[`` is a synopsis, and every inline
  `` `fttpnn-pin ...` `` is a mention: neither is run, both are checked against the
  command-line parser (the subcommand, every option, every listed choice).

Why a runner of our own, not sybil or pytest-examples: pytest-examples runs and formats Python
code blocks only; sybil's value is doctest-style Python examples (its shell support is a
parser we would still write). Our blocks are shell commands that need a scratch folder with
the repository's files beside them, an exit code other than 0 when the text says so, output
compared after normalising wall times and paths, and per-command slow marks; what is left
once those are written is the ~50 lines of markdown-it traversal below.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import os
import re
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from markdown_it import MarkdownIt

ROOT = Path(__file__).resolve().parent.parent
PAGES = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))

EXIT_NOTE = re.compile(r"\s+#\s*exit\s+(\d+)\s*$")
AFTER_NOTE = re.compile(r"<!--\s*docs:\s*after\s+(.+?)\s*-->")
FILE_NOTE = re.compile(r"#\s*([\w.-]+\.toml)\s*:")


@dataclass(frozen=True)
class Block:
    """One fenced or indented code block of a page."""

    page: Path
    line: int  # 1-based line of the fence (or of the first indented line)
    info: str  # the fence's info string's first word; "" for an indented block
    text: str
    fenced: bool = True
    after: tuple[str, ...] = ()  # the <!-- docs: after ... --> commands before it


@dataclass(frozen=True)
class Command:
    """A command of a ``bash`` or ``console`` block, as a shell line."""

    page: Path
    line: int  # 1-based line of the command in the page
    text: str  # continuation lines joined, the exit note removed
    exit_code: int
    output: str | None  # what a console block shows it printing; None in a bash block
    before: tuple[str, ...] = ()  # the commands of the same block before it (run first)
    block: Block | None = field(default=None, compare=False)

    @property
    def id(self) -> str:
        page = self.page.relative_to(ROOT) if self.page.is_relative_to(ROOT) else self.page
        return f"{page}:{self.line}"


def _tokens(page: Path) -> list:
    return MarkdownIt("commonmark").parse(page.read_text())


def blocks(page: Path) -> list[Block]:
    """Every code block of ``page`` with the ``docs: after`` notes just before it."""
    out: list[Block] = []
    previous = None
    for tok in _tokens(page):
        if tok.type in ("fence", "code_block"):
            info = tok.info.split()[0] if tok.info.strip() else ""
            notes = (
                AFTER_NOTE.findall(previous.content)
                if previous and previous.type == "html_block"
                else []
            )
            out.append(
                Block(page, tok.map[0] + 1, info, tok.content, tok.type == "fence", tuple(notes))
            )
        previous = tok
    return out


def inline_code(page: Path) -> list[tuple[int, str]]:
    """(line, text) of every inline code span of ``page``, tables included."""
    out: list[tuple[int, str]] = []
    for tok in _tokens(page):
        if tok.type == "inline" and tok.children:
            for child in tok.children:
                if child.type == "code_inline":
                    out.append((tok.map[0] + 1, child.content))
    return out


def _logical_lines(text: str, first: int) -> list[tuple[int, str]]:
    """(line number, line) with backslash continuations joined."""
    out: list[tuple[int, str]] = []
    pending: tuple[int, str] | None = None
    for i, raw in enumerate(text.splitlines()):
        if pending is not None:
            start, acc = pending
            acc = acc + " " + raw.strip()
        else:
            start, acc = first + i, raw
        if acc.endswith("\\"):
            pending = (start, acc[:-1].rstrip())
            continue
        pending = None
        out.append((start, acc))
    if pending is not None:
        out.append(pending)
    return out


def _split_exit(line: str) -> tuple[str, int]:
    found = EXIT_NOTE.search(line)
    if found is None:
        return line.strip(), 0
    return line[: found.start()].strip(), int(found.group(1))


def commands(block: Block) -> list[Command]:
    """The commands of a ``bash``/``sh`` or ``console`` block, in order."""
    # the block's text starts on the line after its fence; an indented block on its own line
    first = block.line + (1 if block.fenced else 0)
    out: list[Command] = []
    if block.info in ("bash", "sh"):
        for line_no, line in _logical_lines(block.text, first):
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            text, code = _split_exit(line)
            out.append(Command(block.page, line_no, text, code, None, _needs(text, out), block))
    elif block.info == "console":
        current: tuple[int, str, int] | None = None
        shown: list[str] = []
        for line_no, line in _logical_lines(block.text, first):
            if line.startswith("$ "):
                if current is not None:
                    out.append(_console(block, current, shown, out))
                text, code = _split_exit(line[2:])
                current, shown = (line_no, text, code), []
            else:
                shown.append(line)
        if current is not None:
            out.append(_console(block, current, shown, out))
    return out


def _console(
    block: Block, current: tuple[int, str, int], shown: list[str], earlier: list[Command]
) -> Command:
    line_no, text, code = current
    # a console block is one terminal session: every earlier command runs first
    before = tuple(c.text for c in earlier)
    return Command(block.page, line_no, text, code, "\n".join(shown), before, block)


def _needs(text: str, earlier: list[Command]) -> tuple[str, ...]:
    """The earlier commands of a block that write a file or folder ``text`` names.

    A command writes what it redirects stdout to (``> so101.toml``) and its ``--out``; each
    earlier command comes with what it needs in turn.
    """
    out: list[str] = []
    for c in earlier:
        written = re.findall(r"(?:>|--out)\s+(\S+)", c.text)
        if any(re.search(rf"(?<![\w/.-]){re.escape(w)}(?![\w/.-])", text) for w in written):
            out.extend(x for x in (*c.before, c.text) if x not in out)
    return tuple(out)


def files(page: Path) -> dict[str, str]:
    """The ``# NAME.toml: ...`` blocks of ``page``: name -> text."""
    out: dict[str, str] = {}
    for block in blocks(page):
        first = block.text.splitlines()[0] if block.text else ""
        found = FILE_NOTE.match(first)
        if block.info == "toml" and found:
            out[found.group(1)] = block.text
    return out


def all_commands() -> list[Command]:
    return [c for page in PAGES for b in blocks(page) for c in commands(b)]


# -- the command line's parser ------------------------------------------------------------


def parsers() -> dict[str, argparse.ArgumentParser]:
    """Every subcommand's parser, configured as ``fttpnn-pin`` configures it."""
    main = importlib.import_module("fttpnn_pin.cli.main")
    _parser, subparsers = main._build_parser()
    for name, (module, _help) in main.COMMANDS.items():
        importlib.import_module(module).configure_parser(subparsers[name], name)
    return subparsers


def mentions(text: str) -> list[str]:
    """Each ``fttpnn-pin ...`` invocation in one shell line, synopsis or inline span.

    It ends at a pipe (`` | ``), ``&&``, ``;`` or a comment; an error message
    (``fttpnn-pin simulate: error: ...``) or a placeholder (``fttpnn-pin <command>``) is
    not an invocation.
    """
    text = text.replace("\\|", "|")
    out = []
    for part in re.split(r"\s\|\s|&&|;|\s#\s", text):
        found = re.search(r"(?:^|\s|/)(fttpnn-pin(?:\s+\S+)*)", part)
        if found is None:
            continue
        words = found.group(1).split()
        if len(words) > 1 and (words[1].endswith(":") or words[1].startswith("<")):
            continue
        out.append(found.group(1).strip())
    return out


def invocations(page: Path) -> list[tuple[int, str]]:
    """(line, text) of every ``fttpnn-pin ...`` invocation of ``page``: in its inline code
    spans, its run blocks' commands, and its other blocks' lines (synopses: a line starting
    ``fttpnn-pin`` with the indented lines under it)."""
    out: list[tuple[int, str]] = []
    for line, span in inline_code(page):
        if span.removeprefix(".venv/bin/").startswith("fttpnn-pin"):
            out += [(line, m) for m in mentions(span)]
    for block in blocks(page):
        if block.info in ("bash", "sh", "console"):
            out += [(c.line, m) for c in commands(block) for m in mentions(c.text)]
            continue
        first = block.line + (1 if block.fenced else 0)
        current: tuple[int, str] | None = None
        for i, raw in enumerate(block.text.splitlines()):
            if current is not None and raw.startswith((" ", "\t")) and raw.strip():
                current = (current[0], current[1] + " " + raw.strip().rstrip("\\"))
                continue
            if current is not None:
                out += _synopsis(*current)
                current = None
            if raw.lstrip().startswith("fttpnn-pin"):
                current = (first + i, raw.strip().rstrip("\\"))
        if current is not None:
            out += _synopsis(*current)
    return out


def _synopsis(line: int, text: str) -> list[tuple[int, str]]:
    """A block line that starts with an invocation: that one, nothing later in the line."""
    found = mentions(text)[:1]
    return (
        [(line, found[0])]
        if found and text.startswith(found[0].split()[0]) and text.split()[1] == found[0].split()[1]
        else []
    )


def prose(page: Path) -> list[tuple[int, str]]:
    """(first line, text) of every paragraph, list item and table cell of ``page``."""
    return [
        (t.map[0] + 1, " ".join(t.content.split()))
        for t in _tokens(page)
        if t.type == "inline" and t.map
    ]


def check_invocation(text: str, subparsers: dict[str, argparse.ArgumentParser]) -> list[str]:
    """What in one ``fttpnn-pin ...`` text the parser does not know (empty: all of it).

    Its subcommand must exist, every ``--option`` must be one of that subcommand's (exactly:
    argparse's prefix matching is not accepted), and where an option lists alternatives
    (``--engine auto|compiled|python``) or takes a concrete value, each must be in its
    choices. Placeholders (PATH, NAME, ``...``) are values, not checked. A text without
    placeholders or brackets is parsed whole, as the command would be.
    """
    text = text.split(">", 1)[0].strip()  # a redirection ends the command
    words = text.split()
    if len(words) < 2:
        return []  # "fttpnn-pin" alone, in prose
    name = words[1].strip("[]`")
    if name not in subparsers:
        return [f"unknown subcommand {name!r}"]
    parser = subparsers[name]
    options = parser._option_string_actions  # argparse's own table of option strings
    problems = []
    tokens = [w.strip("[]()") for w in re.split(r"\s+", text)[2:]]
    for i, tok in enumerate(tokens):
        for alt in tok.split("|"):
            if alt.startswith("--"):
                opt, _, value = alt.partition("=")
                if opt not in options:
                    problems.append(f"{name}: no option {opt}")
                    continue
                action = options[opt]
                nxt = value or (tokens[i + 1] if i + 1 < len(tokens) else "")
                if action.choices and nxt and not nxt.startswith("-"):
                    for choice in nxt.split("|"):
                        if choice.isupper() or choice in ("N", "...") or "<" in choice:
                            continue  # a placeholder
                        if choice.strip("'\"") not in map(str, action.choices):
                            problems.append(f"{name} {opt}: {choice!r} is not a choice")
    # a bare "fttpnn-pin replay" names the command; one with arguments is a command line
    concrete = len(words) > 2 and not re.search(r"[\[\]<>]|\.\.\.|…|\b[A-Z][A-Z0-9_.]*\b", text)
    if concrete and not problems:
        try:
            argv = shlex.split(text)[2:]
        except ValueError:  # a span cut inside a quoted value: its options were checked above
            return problems
        try:
            with contextlib.redirect_stderr(io.StringIO()):
                parser.parse_args(argv)
        except SystemExit:
            problems.append(f"argparse refuses {text!r}")
    return problems


# -- running ------------------------------------------------------------------------------

# The checkout the pages' console outputs were recorded in: its paths and this checkout's are
# put in the same neutral form before comparing.
DOC_ROOT = "/work/main"
DOC_SITE = f"{DOC_ROOT}/.venv/lib/python3.11/site-packages"
LINKED = (".venv", "urdf", "scripts", "examples", "bench")


def env() -> dict[str, str]:
    """The environment of a documented command: ``.venv/bin`` first on PATH, no display."""
    out = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out["PATH"] = f"{ROOT / '.venv' / 'bin'}{os.pathsep}{out.get('PATH', '')}"
    out["PYTHONUNBUFFERED"] = "1"  # stdout and stderr interleave as on a terminal
    out["MPLBACKEND"] = "Agg"
    out["COLUMNS"] = "100"
    return out


def scratch(folder: Path, command: Command) -> Path:
    """A fresh folder for ``command``: the repository's read-only parts symlinked (LINKED),
    ``docs/`` copied when the command names it, the page's ``# NAME.toml`` files written."""
    folder.mkdir()
    for name in LINKED:
        (folder / name).symlink_to(ROOT / name)
    if any("docs/" in t for t in (*command.before, command.text)):
        shutil.copytree(ROOT / "docs", folder / "docs")
    for name, text in files(command.page).items():
        (folder / name).write_text(text)
    return folder


def run(text: str, cwd: Path, timeout: float = 900) -> subprocess.CompletedProcess[str]:
    """``text`` run by bash in ``cwd``; stdout and stderr merged, as a terminal shows them."""
    return subprocess.run(
        ["bash", "-c", text],
        cwd=cwd,
        env=env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=timeout,
        check=False,
    )


def replacements(folder: Path) -> list[tuple[str, str]]:
    """This checkout's varying paths -> their neutral form (site-packages first: it is
    usually inside the repository)."""
    site = sysconfig.get_paths()["purelib"]
    return [(site, "<site-packages>"), (str(ROOT), "<repo>"), (str(folder), "<scratch>")]


DOC_REPLACEMENTS = [(DOC_SITE, "<site-packages>"), (DOC_ROOT, "<repo>")]


def update(page: Path, tmp: Path) -> int:
    """Rewrite the outputs of ``page``'s console blocks from fresh runs; returns how many
    changed. Commands, their order and their exit notes stay as written; paths are written
    in the DOC_ROOT checkout's form."""
    lines = page.read_text().splitlines(keepends=True)
    changed = 0
    # bottom up, so that a block's new length does not move the blocks still to do
    for i, block in reversed(list(enumerate(b for b in blocks(page) if b.info == "console"))):
        session = commands(block)
        folder = scratch(tmp / f"{page.stem}_{i}", session[-1])
        for note in block.after:
            run(note, folder)
        raw = block.text.splitlines(keepends=True)
        starts = [c.line - block.line - 1 for c in session] + [len(raw)]
        new: list[str] = []
        for c, start, end in zip(session, starts, starts[1:], strict=False):
            stop = start
            while raw[stop].rstrip().endswith("\\"):
                stop += 1
            real = run(c.text, folder).stdout
            site, repo = replacements(folder)[:2]
            real = real.replace(site[0], DOC_SITE).replace(repo[0], DOC_ROOT)
            fresh = [ln.rstrip() + "\n" for ln in real.splitlines()]
            changed += fresh != [ln.rstrip() + "\n" for ln in raw[stop + 1 : end]]
            new += raw[start : stop + 1] + fresh
        lines[block.line : block.line + len(raw)] = new
    page.write_text("".join(lines))
    return changed


# -- output -------------------------------------------------------------------------------


def normalise(text: str, replacements: list[tuple[str, str]]) -> str:
    """``text`` with what truly varies between runs put in a fixed form.

    Only these: the ``replacements`` (the repository's and site-packages' paths, the scratch
    folder); a meshcat URL's port (a free one is taken); the wall time in ``played N frames
    in X s`` and ``N s simulated in X s`` (measured, not computed). Trailing spaces and a
    final newline are ignored.
    """
    for old, new in replacements:
        text = text.replace(old, new)
    text = re.sub(r"(127\.0\.0\.1:)\d+", r"\g<1><port>", text)
    text = re.sub(r"(frames in )\d+\.\d+( s)", r"\g<1><wall>\2", text)
    text = re.sub(r"(simulated in )\d+\.\d+( s)", r"\g<1><wall>\2", text)
    return "\n".join(line.rstrip() for line in text.strip("\n").splitlines())


if __name__ == "__main__":
    # python tests/docs_runner.py docs/model.md ...: rewrite those pages' console outputs
    with tempfile.TemporaryDirectory() as tmp:
        for name in sys.argv[1:]:
            print(f"{name}: {update(Path(name).resolve(), Path(tmp))} outputs changed")

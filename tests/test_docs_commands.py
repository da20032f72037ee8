"""Every command README.md and docs/ show is run, and does what the text says it does.

One test per command (id ``page:line``): it runs with bash in a scratch folder of its own, with
``.venv/bin`` first on PATH, so ``results/...``, ``mine.toml`` and ``so101.toml`` land there; the
repository's ``.venv``, ``urdf``, ``scripts``, ``examples`` and ``bench`` are symlinked into the
folder (the commands read them, never write them) and ``docs/`` is copied when a command
names it (``reproduce --docs docs/reproduction.md`` rewrites the copy, not the page). Its exit
code must be the one written on its line (``# exit 3``; 0 without), and a ``console`` block's
output must be the command's, normalised as ``docs_runner.normalise`` says, its numbers to
their printed precision (``portable.printed_difference``: the pages were written on another
CPU; the tests that compare numbers so are marked ``stored``, which ``.ci/run`` runs again
under numpy's shifted bits: :func:`_compares_numbers`). The parsing and
the reasons for a runner of our own (not sybil, not pytest-examples) are in
``tests/docs_runner.py``.

Commands too long for every CI run are in ``NOT_RUN`` with the reason and the test that runs
them in miniature; ``FTTPNN_DOCS_ALL=1`` runs them too (the reproductions and the so101 study),
but for those in ``NEVER`` (installs, this suite). A few ``compare`` lines run shorter in CI
(``CI_VARIANT``, with the reason). A command another one of its block needs is run as that
one's step, and skipped on its own. Commands of more than a few seconds
are marked ``slow`` (which CI runs). The inline mentions (`` `fttpnn-pin ... --opt` ``) and
synopses are checked against the command-line parser; prose may not state a command's exit
code outside a checked block (``GENERAL_EXIT_RULES`` lists the rules stated in prose and the
tests that check them).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import docs_runner as dr
import pytest
from portable import printed_difference

ROOT = dr.ROOT
COMMANDS = dr.all_commands()

# substring of a command -> why it is not run by default (and what runs it in miniature)
NOT_RUN: dict[str, str] = {
    "pip install": "creates a virtual environment and installs the package (minutes, and the "
    "network); tests/test_install.py runs both steps in miniature",
    "fttpnn-pin reproduce": "the full reproduction: 77-159 s wall, 105-216 s of stepping "
    "on 2 cores "
    "(docs/reproduction.md); tests/test_reproduce.py runs the same command at --duration 0.3 "
    "with --jobs 1 and 2, --figures and --docs",
    "fttpnn-pin study so101": "432 runs, about a minute of wall on 2 cores; "
    "tests/test_campaign.py runs study (and resumes it) on small files",
    "dask ": "needs a Dask scheduler and workers on other hosts; tests/test_executors.py runs "
    "a study on a local Dask cluster",
    "apt-get": "installs a system package",
    "pytest -m browser": "the suite's own browser tests (tests/test_replay_browser.py)",
    "scripts/tuning_table.py --run": "the finding's eight tunes (384 trials, 768 runs of 3 s, "
    "about 4 min on 2 cores; docs/tuning.md); tests/test_tune.py and tests/test_tune_resume.py "
    "run tune on small files",
}
# substring -> (replaced by, why): a cheaper command that checks what the page claims. Only
# `compare` lines whose output the page does not show: a compare exits 0 whether a controller
# holds, loses its funnel or diverges (a divergence is a result), so a shorter run checks the
# same exit code, the scenario loading and every controller's setup, for a fifth of the time.
_SHORT = "the page claims the exit code only; compare's is the same for a shorter run"
CI_VARIANT: dict[str, tuple[str, str]] = {
    "--duration 4 --engine python": (
        "--duration 1 --engine compiled",
        "the Python loop takes about 68 s a run on a whole UR5; the page says the compiled "
        "engine gives the same figures (in 2.4 s); " + _SHORT,
    ),
    "compare --config asr.toml": ("compare --config asr.toml --duration 2", _SHORT),
    "--set initial.on_path=false": ("--set initial.on_path=false --duration 2", _SHORT),
    "--plot --out results/mine": ("--plot --out results/mine --duration 2", _SHORT),
}
# substrings of commands that take more than ~5 s of CPU here
SLOW = (
    "compare --config",
    "--task pose",
    "torque_limit=1000 --plot",
    "scale --urdf",
    "replay results/simulate/run.npz",
)
# never run, not even with FTTPNN_DOCS_ALL=1: they install into an environment (the scratch
# folder's .venv is the repository's own, symlinked), are this suite itself, or wait for
# other hosts (a Dask scheduler)
NEVER = ("pip install", "apt-get", "pytest -m browser", "dask ")
ALL = os.environ.get("FTTPNN_DOCS_ALL") == "1"
TIMEOUT = 900


def _compares_numbers(command: dr.Command) -> bool:
    """Whether ``command``'s test compares what it computes here with the page, written on
    another CPU: an output shown (its own or a step's), a generated table checked after it,
    or ``validate``'s exit code (its verdict on the model's numbers). Those are ``stored``
    (tests/portable.py: .ci/run runs them again under numpy's shifted bits); a command the
    page claims only an exit code of compares nothing numpy computes (a ``compare``, a
    ``scale`` or a ``simulate`` exits 0 whatever its numbers, a bad input 2)."""
    texts = [command.text, *command.before]
    return (
        command.output is not None
        or any(step.output is not None for step in _steps(command))
        or any(key in command.text for key in AFTER_CHECKS)
        or any(text.startswith("fttpnn-pin validate") for text in texts)
    )


def _params() -> list:
    out = []
    for c in COMMANDS:
        marks = []
        if any(s in c.text or any(s in b for b in c.before) for s in SLOW):
            marks.append(pytest.mark.slow)
        if _compares_numbers(c):
            marks.append(pytest.mark.stored)
        out.append(pytest.param(c, id=c.id, marks=marks))
    return out


def _not_run(command: dr.Command) -> str | None:
    for text in (*command.before, command.text):
        for key, why in NOT_RUN.items():
            if key in text:
                return why
    return None


def _variant(text: str) -> str:
    for key, (new, _why) in CI_VARIANT.items():
        text = text.replace(key, new)
    return text


def _generated_table(config: str) -> str:
    page = (ROOT / "docs" / "your-arm.md").read_text()
    begin, end = f"<!-- BEGIN GENERATED {config} -->", f"<!-- END GENERATED {config} -->"
    return page.split(begin, 1)[1].split(end, 1)[0].strip()


def _your_arm_tables(folder: Path, text: str) -> None:
    """docs/your-arm.md's generated tables are these runs' (scripts/your_arm_docs.py)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    import your_arm_docs

    for config in your_arm_docs.EXAMPLES:
        if f"--config {config} " in text:
            fresh = your_arm_docs.table(folder / "results" / "your-arm" / config).strip()
            difference = printed_difference(_generated_table(config), fresh)
            assert difference is None, (
                f"docs/your-arm.md's {config} table is stale ({difference}): "
                "run .venv/bin/python scripts/your_arm_docs.py"
            )


# substring of a command -> a check of the files it wrote, against a page's generated block
AFTER_CHECKS = {"--out results/your-arm/": _your_arm_tables}


def _steps(command: dr.Command) -> list[dr.Command]:
    """The commands of ``command``'s block it needs, in order (a console session: all before
    it; a bash block: those that write what it reads)."""
    session = dr.commands(command.block) if command.block else []
    return [c for c in session if c.text in command.before and c.line < command.line]


def _checked_in(command: dr.Command) -> str | None:
    """The id of the later command of the same block whose test runs ``command`` as one of
    its steps, checking its exit code and output (so it is not run twice)."""
    later = [c for c in dr.commands(command.block) if command in _steps(c)] if command.block else []
    return later[-1].id if later else None


def _check(command: dr.Command, done: subprocess.CompletedProcess[str], folder: Path) -> None:
    assert done.returncode == command.exit_code, (
        f"{command.id}: `{command.text}` exited {done.returncode}, the page says "
        f"{command.exit_code}:\n{done.stdout[-3000:]}"
    )
    if command.output is not None:
        shown = dr.normalise(command.output, dr.DOC_REPLACEMENTS)
        real = dr.normalise(done.stdout, dr.replacements(folder))
        # the page was written on another CPU: numbers to their printed precision
        difference = printed_difference(shown, real)
        assert difference is None, (
            f"{command.id}: the output shown is not the command's ({difference}; python "
            f"tests/docs_runner.py {command.page} rewrites it):\n{real}"
        )


@pytest.mark.parametrize("command", _params())
def test_documented_command(command: dr.Command, tmp_path: Path) -> None:
    why = _not_run(command)
    if why and any(n in command.text for n in NEVER):
        pytest.skip(f"never run here: {why}")
    if why and not ALL:
        pytest.skip(f"not run by default (FTTPNN_DOCS_ALL=1 runs it): {why}")
    if (later := _checked_in(command)) and not ALL:
        pytest.skip(f"run as a step of {later}, which checks its exit code and output")
    folder = dr.scratch(tmp_path / "work", command)
    for text in command.block.after if command.block else ():
        done = dr.run(_variant(text), folder)
        assert done.returncode == 0, f"{command.id}: {text!r} exited {done.returncode}"
    for step in [*_steps(command), command]:
        _check(step, dr.run(_variant(step.text), folder), folder)
    for key, check in AFTER_CHECKS.items():
        if key in command.text:
            check(folder, command.text + " ")


def test_the_exceptions_name_documented_commands() -> None:
    """Each NOT_RUN, CI_VARIANT and SLOW entry still matches a command of the pages."""
    texts = [t for c in COMMANDS for t in (c.text, *c.before)]
    for key in (*NOT_RUN, *CI_VARIANT, *SLOW, *NEVER):
        assert any(key in t for t in texts), f"{key!r} matches no documented command"


@pytest.mark.parametrize("page", dr.PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_mention_of_the_command_line_parses(page: Path) -> None:
    """Inline `fttpnn-pin ...` spans, synopses and every command name a real subcommand and
    real options (a renamed or removed option fails here)."""
    subparsers = dr.parsers()
    problems = []
    for line, text in dr.invocations(page):
        problems += [f"{page.name}:{line}: {p}" for p in dr.check_invocation(text, subparsers)]
    assert not problems, "\n".join(problems)


def test_the_parser_check_catches_a_wrong_option() -> None:
    subparsers = dr.parsers()
    assert dr.check_invocation("fttpnn-pin simulate --duration 3", subparsers) == []
    assert dr.check_invocation("fttpnn-pin simulate --durations 3", subparsers)
    assert dr.check_invocation("fttpnn-pin simulate --dur 3", subparsers)  # no prefixes
    assert dr.check_invocation("fttpnn-pin validate [--params paper|urdf|other]", subparsers)
    assert dr.check_invocation("fttpnn-pin simulates", subparsers)


def test_every_block_is_of_a_known_kind() -> None:
    """A block is run (bash, console), a file (toml, python), a synopsis, or text that shows
    no command's output; output without its command is refused (put it in a console block)."""
    looks_like_output = re.compile(
        r"^(fttpnn-pin \w+: |warning: |wrote |meshcat: |played |result: )", re.M
    )
    problems = []
    for page in dr.PAGES:
        for block in dr.blocks(page):
            where = f"{page.relative_to(ROOT)}:{block.line}"
            if block.info in ("bash", "sh", "console", "toml", "python"):
                continue
            if block.info not in ("", "text"):
                problems.append(f"{where}: unknown block kind {block.info!r}")
            elif looks_like_output.search(block.text) and not _message_example(
                str(page.relative_to(ROOT)), block
            ):
                problems.append(f"{where}: shows output without its command")
            elif re.search(r"^\s*(\$ )?fttpnn-pin \w+(?!:)", block.text, re.M) and "[" not in (
                block.text
            ):
                problems.append(f"{where}: a command in a block that is not run (make it bash)")
    assert not problems, "\n".join(problems)


# Blocks of example messages for a situation the page describes but does not build (another
# user's files): (page, the block's first words) -> the shape of each line, and parts of its
# text the code must still hold.
_LEFT_OUT = (
    r"warning: the replay leaves out (mesh|texture) \S+, (named by \S+|visual \S+ of \S+): "
    r"it is outside the URDF's folder \S+; move it there to include it"
)
_LEFT_OUT_PARTS = (  # fttpnn_pin/viz/replay/resources.py composes the line from these
    "the replay leaves out",
    'f"it is outside {where}; move it {there} to include it"',
    'f"named by {mesh}"',
)
MESSAGE_EXAMPLES = {
    ("docs/replay.md", "warning: the replay leaves out"): (_LEFT_OUT, _LEFT_OUT_PARTS),
    ("docs/errors.md", "warning: the replay leaves out"): (_LEFT_OUT, _LEFT_OUT_PARTS),
}


def _message_example(page: str, block: dr.Block) -> bool:
    return any(page == p and block.text.lstrip().startswith(w) for p, w in MESSAGE_EXAMPLES)


def test_message_examples_are_what_the_code_prints() -> None:
    source = "\n".join(p.read_text() for p in (ROOT / "fttpnn_pin").rglob("*.py"))
    for (page, words), (shape, parts) in MESSAGE_EXAMPLES.items():
        found = [b for b in dr.blocks(ROOT / page) if b.text.lstrip().startswith(words)]
        assert found, f"{page} has no block starting {words!r}"
        for block in found:
            for text in block.text.strip().splitlines():
                assert re.fullmatch(shape, text.strip()), f"{page}:{block.line}: {text}"
        for part in parts:
            assert part in source, f"{page}: the code no longer says {part!r}"


# Exit codes stated in prose as rules of every command (not of one command line), each with
# the test that checks it: (page, words of the sentence) -> the test.
GENERAL_EXIT_RULES: dict[tuple[str, str], str] = {
    ("README.md", "exit 0 both, 3 usable"): "tests/test_validate.py (validate's exit codes)",
    ("README.md", "the problem and the fix, and exit code 2"): "tests/test_cli_errors.py",
    ("README.md", "Ctrl-C prints one line and exits with 130"): "tests/test_cli_errors.py",
    ("docs/errors.md", "the problem and the fix, **exit code 2**"): "tests/test_cli_errors.py",
    ("docs/errors.md", "the command still exits 0"): "tests/test_replay_resources.py",
    ("docs/errors.md", "and exits with 130"): "tests/test_cli_errors.py",
    ("docs/errors.md", "as one line and exits with 2"): "tests/test_cli_errors.py",
    ("docs/errors.md", "checks: exit 2, one line"): "tests/test_cli_errors.py",
    ("docs/model.md", "Exit codes (`fttpnn_pin.validate.EXIT_CODES`"): "tests/test_validate.py",
    ("docs/replay.md", "one line on stderr and exits with code 2"): "tests/test_cli_errors.py",
    ("docs/studies.md", "one line naming the key, exit 2"): "tests/test_study_file.py",
    ("docs/studies.md", "Ctrl-C (one line, exit 130)"): "tests/test_cli_errors.py",
    ("docs/studies.md", "is one line, exit 2, before the study file"): "tests/test_executors.py",
    ("docs/studies.md", "and `pass --yes`, exit 2"): "tests/test_study_file.py",
    ("docs/errors.md", "and exit code **143**"): "tests/test_hostile_input_process.py",
    ("docs/your-arm.md", "one line per reason, exit 0"): "tests/test_scale_period.py "
    "(test_a_check_that_fails_says_why_in_one_line_per_reason)",
    ("docs/errors.md", "naming it and the fix, exit code 2"): "tests/test_hostile_input_process.py",
    ("docs/studies.md", "a batch scheduler: one line, exit 143"): (
        "tests/test_hostile_input_process.py"
    ),
    ("docs/references.md", "must pass or `scale` refuses in one line, exit 2"): (
        "tests/test_scale_kinds.py"
    ),
    ("README.md", "one that fails is a `failed:` row, the others run, exit 1"): (
        "tests/test_plugins.py (test_compare_keeps_going_past_a_failing_plugin)"
    ),
    ("docs/your-controller.md", "the command ends with exit code 1 when one failed"): (
        "tests/test_plugins.py (test_compare_keeps_going_past_a_failing_plugin)"
    ),
}
EXIT_WORDS = re.compile(  # not sys.exit(0), a call in a quoted message
    r"(?<!\.)\bexit(?:s|ed|ing)?\b(?:\s+with)?(?:\s+codes?)?(?:\s+(?:is|of|are|was))?[\s*(]*\d+"
    r"|\bexit codes?\b",
    re.I,
)


def test_prose_states_no_exit_code_outside_a_checked_block() -> None:
    """An exit code of one command sits on its line in a bash or console block (``# exit 3``),
    where this file runs it; prose may state only the general rules above."""
    found = []
    used = set()
    for page in dr.PAGES:
        name = str(page.relative_to(ROOT))
        for line, text in dr.prose(page):
            for match in EXIT_WORDS.finditer(text):
                rule = [k for k in GENERAL_EXIT_RULES if k[0] == name and _near(k[1], text, match)]
                if rule:
                    used.update(rule)
                    continue
                found.append(f"{name}:{line}: ...{text[max(0, match.start() - 80) : match.end()]}")
    assert not found, "exit codes stated in prose, outside a checked block:\n" + "\n".join(found)
    assert used == set(GENERAL_EXIT_RULES), (
        f"rules no page states: {set(GENERAL_EXIT_RULES) - used}"
    )


def _near(words: str, text: str, match: re.Match[str]) -> bool:
    at = text.find(words)
    return at != -1 and at <= match.start() < at + len(words) + 40


@pytest.mark.stored  # the page's messages were written on another machine
def test_the_error_catalogue_lists_the_cases_as_they_are(tmp_path: Path) -> None:
    """docs/errors.md's table (scripts/error_catalogue.py) holds tests/test_cli_errors.py's
    cases in order: each one's command as it builds it, exit 2, and the words that test
    finds in the real message. The message column is the script's run of each command; the
    rest of the line is not compared (it names this machine's memory and folders)."""
    import test_cli_errors

    page = (ROOT / "docs" / "errors.md").read_text()
    table = page.split("| case | command | exit | what it prints |\n|---|---|---|---|\n", 1)[1]
    rows = [r for r in table.split("\n\n", 1)[0].splitlines() if r.startswith("| ")]
    assert len(rows) == len(test_cli_errors.CASES), "run scripts/error_catalogue.py"
    for i, ((name, build, words), row) in enumerate(zip(test_cli_errors.CASES, rows, strict=True)):
        folder = tmp_path / str(i)
        folder.mkdir()
        argv = build(folder, folder / "out")
        shown = " ".join(a.replace(str(folder), "…") for a in argv)
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", row)[1:-1]]
        assert cells[:3] == [name, f"`fttpnn-pin {shown}`", "2"], (
            row,
            "run scripts/error_catalogue.py",
        )
        assert words.replace("|", "\\|") in cells[3], (name, words, cells[3])


PYTHON_CHECKED_ELSEWHERE = {
    # page -> the test that runs its Python block
    "docs/controller.md": "tests/test_run_file_v2.py (the re-integration, on a real run file)",
}


def _python_blocks() -> list:
    out = []
    for page in dr.PAGES:
        name = str(page.relative_to(ROOT))
        for block in dr.blocks(page):
            if block.info == "python" and name not in PYTHON_CHECKED_ELSEWHERE:
                out.append(pytest.param(block, id=f"{name}:{block.line}", marks=pytest.mark.slow))
    return out


@pytest.mark.parametrize("block", _python_blocks())
def test_documented_python_runs(block: dr.Block, tmp_path: Path) -> None:
    """Each Python example runs as a script in a scratch folder, after its ``docs: after``
    commands (a live replay in it serves on a free loopback port)."""
    command = dr.Command(block.page, block.line, "python example.py", 0, None, (), block)
    folder = dr.scratch(tmp_path / "work", command)
    (folder / "example.py").write_text(block.text)
    for text in block.after:
        assert dr.run(text, folder).returncode == 0, text
    done = dr.run(".venv/bin/python example.py", folder)
    assert done.returncode == 0, done.stdout[-3000:]


# Every generated region of the pages -> the test that fails when it is stale. A region added
# without an entry here fails test_every_generated_region_is_checked.
GENERATED_REGIONS: dict[tuple[str, str], str] = {
    ("docs/api.md", "BEGIN GENERATED api"): "tests/test_api_docs.py",
    ("docs/controller.md", "BEGIN GENERATED"): "tests/test_paper_claims.py (slow)",
    ("docs/metrics.md", "BEGIN GENERATED metrics"): "tests/test_metric_docs.py",
    ("docs/robustness.md", "BEGIN GENERATED chatter"): "tests/test_chatter_diagnosis.py (slow)",
    ("docs/scenarios.md", "BEGIN GENERATED keys"): "tests/test_docs.py",
    ("docs/studies.md", "BEGIN MEASURED"): "tests/test_campaign.py: the gains and period "
    "studies' tables (slow); the robustness study's (450 runs) is not rerun",
    ("docs/your-arm.md", "BEGIN GENERATED double_pendulum"): "this file, after the page's "
    "compare command (AFTER_CHECKS)",
    ("docs/your-arm.md", "BEGIN GENERATED ur5_3dof"): "this file (AFTER_CHECKS)",
    ("docs/reproduction.md", "BEGIN GENERATED"): "NOT in CI: written by the full reproduction "
    "(fttpnn-pin reproduce --docs, NOT_RUN above); tests/test_reproduce.py checks that --docs "
    "writes the report's tables there",
}


def test_every_generated_region_is_checked() -> None:
    found = set()
    for page in dr.PAGES:
        for marker in re.findall(
            r"<!-- (BEGIN (?:GENERATED|MEASURED)[^>]*?) -->", page.read_text()
        ):
            found.add((str(page.relative_to(ROOT)), marker.strip()))
    assert found == set(GENERATED_REGIONS), (
        f"unregistered: {found - set(GENERATED_REGIONS)}; gone: {set(GENERATED_REGIONS) - found}"
    )
    for (page, marker), test in GENERATED_REGIONS.items():
        checker = test.split(" ", 1)[0].rstrip(":")
        if checker.startswith("tests/"):
            assert (ROOT / checker).is_file(), (page, marker, checker)

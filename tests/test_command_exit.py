"""The ``fttpnn-pin`` executable's exit (``fttpnn_pin.cli.main.command``): main's code, the
streams flushed and every atexit handler run, the interpreter's teardown skipped."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

SCRIPT = """
import atexit, importlib, sys
cli = importlib.import_module("fttpnn_pin.cli.main")  # the package re-exports main

class Noisy:
    def __del__(self):  # runs only in the interpreter's teardown
        sys.stderr.write("torn down\\n")

KEPT = Noisy()

def fake_main():
    atexit.register(lambda: open(sys.argv[1], "w").write("handler ran"))
    sys.stdout.write("no newline, still buffered")
    {body}

cli.main = fake_main
cli.command()
"""


def _run(tmp_path: Path, body: str) -> tuple[subprocess.CompletedProcess[str], Path]:
    marker = tmp_path / "marker.txt"
    code = textwrap.dedent(SCRIPT).replace("{body}", body)
    done = subprocess.run([sys.executable, "-c", code, str(marker)], capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    return done, marker


def test_the_command_ends_with_mains_code_its_output_and_handlers_but_no_teardown(
    tmp_path: Path,
) -> None:
    done, marker = _run(tmp_path, "return 3")
    assert done.returncode == 3
    assert done.stdout == "no newline, still buffered"
    assert marker.read_text() == "handler ran"
    assert "torn down" not in done.stderr


def test_a_command_ending_by_an_exception_ends_as_python_ends_it(tmp_path: Path) -> None:
    done, marker = _run(tmp_path, "raise RuntimeError('a bug')")
    assert done.returncode == 1
    assert "RuntimeError: a bug" in done.stderr
    assert marker.read_text() == "handler ran"
    assert "torn down" in done.stderr  # the teardown ran: nothing was cut short


def test_python_m_fttpnn_pin_is_the_command() -> None:
    done = subprocess.run([sys.executable, "-m", "fttpnn_pin", "--version"], capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    assert done.returncode == 0 and done.stdout.startswith("fttpnn-pin ")

"""Print every bad-input case of tests/test_cli_errors.py: the command and the line it prints.

    .venv/bin/python scripts/error_catalogue.py > /tmp/errors.md

Each case runs in a fresh process (as the test does) in a temporary folder; the output is a
Markdown table for docs/errors.md and the closing notes.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    sys.path.insert(0, str(ROOT / "tests"))
    spec = importlib.util.spec_from_file_location("cases", ROOT / "tests" / "test_cli_errors.py")
    assert spec is not None and spec.loader is not None
    cases = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cases)
    print("| case | command | exit | what it prints |")
    print("|---|---|---|---|")
    for name, build, _words in cases.CASES:
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            argv = build(folder, folder / "out")
            proc = subprocess.run(
                [sys.executable, "-m", "fttpnn_pin", *argv],
                cwd=folder, capture_output=True, text=True, timeout=300,
            )  # fmt: skip
            shown = " ".join(a.replace(tmp, "…") for a in argv)
            line = proc.stderr.strip().replace(tmp, "…").replace("|", "\\|")
            print(f"| {name} | `fttpnn-pin {shown}` | {proc.returncode} | {line} |")


if __name__ == "__main__":
    main()

"""The one way a docs generator rewrites its page: the text between a ``BEGIN`` and an ``END``
marker is replaced by what the generator makes now; ``--check`` only compares (a test runs
it, so the page cannot drift from the code). Used by scripts/metric_docs.py and
scripts/scenario_docs.py."""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from pathlib import Path


def main(page: Path, begin: str, end: str, generate: Callable[[], str], description: str) -> int:
    """Rewrite (or, with ``--check``, compare) ``page``'s region from ``generate()``.

    Returns:
        0 when written or current; 1 when ``--check`` finds the page stale; 2 when the page
        has no such region (a one-line message says which markers to add).
    """
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--check", action="store_true", help="exit 1 if the page is stale")
    args = parser.parse_args()
    script = Path(sys.argv[0]).name
    text = page.read_text()
    pattern = re.compile(re.escape(begin) + ".*?" + re.escape(end), re.DOTALL)
    if not pattern.search(text):
        print(f"{page}: no {begin} ... {end} block; add the two markers", file=sys.stderr)
        return 2
    new = pattern.sub(lambda _m: generate(), text, count=1)
    if args.check:
        if new != text:
            print(f"{page} is stale: run scripts/{script}", file=sys.stderr)
            return 1
        return 0
    page.write_text(new)
    print(f"updated {page}")
    return 0

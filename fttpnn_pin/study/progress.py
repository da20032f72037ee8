"""How many runs are done: a tqdm bar with ETA on a terminal, a line per finished run in a
log. One printer for ``reproduce`` and ``study``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, TextIO

from .measure import status

__all__ = ["RunProgress"]


class RunProgress:
    """Counts finished runs on ``stream``.

    Args:
        total: runs in all.
        stream: where it goes; a terminal gets a progress bar, anything else a line per run.
        done: runs finished before this started (a resumed study).
    """

    def __init__(self, total: int, stream: TextIO, done: int = 0) -> None:
        self.total, self.stream, self.count = total, stream, done
        self.walls: dict[str, float] = {}
        self.bar: Any = None
        if stream.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, file=stream, unit="run", dynamic_ncols=True)

    def __call__(self, label: str, summary: Mapping[str, Any], wall: float | None) -> None:
        """One run finished: ``label`` names it, ``summary`` is its summary.json."""
        self.count += 1
        if wall is not None:
            self.walls[label] = wall
        if self.bar is not None:
            self.bar.set_postfix_str(label, refresh=False)
            self.bar.update(1)
            return
        if summary.get("failed"):
            what = f"failed: {summary['failed']}"
        elif summary.get("diverged"):
            what = status(summary)
        else:
            what = f"{summary['duration']:.4g} s simulated"
        took = "" if wall is None else f" in {wall:.1f} s"
        print(f"[{self.count}/{self.total}] {label}: {what}{took}", file=self.stream, flush=True)

    def skip(self, runs: int) -> None:
        """``runs`` of the plan were finished earlier (a plan made in parts): counted, not
        shown."""
        self.count += runs
        if self.bar is not None and runs:
            self.bar.update(runs)

    def close(self) -> None:
        """End the bar (a terminal's line is left as it was)."""
        if self.bar is not None:
            self.bar.close()

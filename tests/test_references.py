"""Every module path, ``module.name`` and source file that docs/ and README.md name exists."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

from fttpnn_pin.control.registry import ENTRY_POINT_GROUP

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted(
    [
        ROOT / "README.md",
        ROOT / "CHANGELOG.md",
        *(ROOT / "docs").glob("*.md"),
        *(ROOT / "fttpnn_pin").rglob("*.py"),  # docstrings and comments name modules too
        *(ROOT / "examples").glob("*.py"),
        *(ROOT / "bench").glob("*.py"),
        *(ROOT / "scripts").glob("*.py"),
    ]
)
DOTTED = re.compile(r"\bfttpnn_pin(?:\.[A-Za-z_][A-Za-z0-9_]*)+")
FILES = re.compile(r"\b(?:fttpnn_pin|bench|scripts|examples|tests)/[A-Za-z0-9_/.-]*[A-Za-z0-9_]")


NOT_MODULES = {ENTRY_POINT_GROUP}
"""Dotted names that are not modules: the entry-point group plugins declare themselves in."""


def _resolves(dotted: str) -> bool:
    """Whether ``dotted`` is a module, or a module followed by attribute names (or one of
    :data:`NOT_MODULES`)."""
    if dotted in NOT_MODULES:
        return True
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attr in parts[cut:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def _references(pattern: re.Pattern[str]) -> list[tuple[str, str]]:
    found = set()
    for page in PAGES:
        text = page.read_text()
        if page.name == "CHANGELOG.md":  # history names what was, not what is
            text = text.split("\n## [0.1.0]")[0]
        if page.suffix == ".py":  # import lines fail on their own; prose is what drifts
            text = "\n".join(
                ln for ln in text.splitlines() if not ln.lstrip().startswith(("from ", "import "))
            )
        for match in pattern.finditer(text):
            found.add((page.relative_to(ROOT).as_posix(), match.group(0).rstrip(".")))
    return sorted(found)


@pytest.mark.parametrize(("page", "name"), _references(DOTTED))
def test_dotted_name_resolves(page: str, name: str) -> None:
    assert _resolves(name), f"{page} names {name}, which does not exist"


@pytest.mark.parametrize(("page", "path"), _references(FILES))
def test_file_exists(page: str, path: str) -> None:
    assert (ROOT / path).exists(), f"{page} names {path}, which does not exist"


def test_the_check_can_fail() -> None:
    assert _resolves("fttpnn_pin.sim.loop.simulate")
    assert not _resolves("fttpnn_pin.sim.loop.simulate_everything")
    assert not _resolves("fttpnn_pin.sim.loop.Prepared.no_such_field")
    assert not _resolves("fttpnn_pin.plots_style")
    assert not _resolves(ENTRY_POINT_GROUP + "s")

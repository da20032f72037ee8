"""The docs say what the code does: the scenario reference is current, its examples run."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

from fttpnn_pin import apply_overrides, scenario_from_dict, simulate
from fttpnn_pin.scenario import SECTIONS

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))
import scenario_docs  # noqa: E402

PAGE = ROOT / "docs" / "scenarios.md"


def test_scenario_reference_is_current() -> None:
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "scenario_docs.py"), "--check"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr


def test_every_scenario_key_is_documented() -> None:
    for section, cls in SECTIONS.items():
        described = scenario_docs.attributes(cls)
        for field in dataclasses.fields(cls):
            assert described.get(field.name), f"[{section}] {field.name} has no docstring entry"


def test_the_example_scenario_runs(tmp_path: Path) -> None:
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib

    text = PAGE.read_text()
    example = re.search(r"```toml\n(.*?)```", text, re.S).group(1)
    scenario = scenario_from_dict(tomllib.loads(example))
    assert scenario.name == "mine" and scenario.funnel.T == 0.5
    run = simulate(apply_overrides(scenario, ["timing.duration=0.05"]), "fttpnn")
    assert run.summary()["funnel_violations"] == 0
    python = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    compile(python, "scenarios.md", "exec")  # the sweep example is valid Python

"""fttpnn-pin scale: a complete scenario on stdout that runs as written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

from fttpnn_pin import load_scenario, scenario_from_dict
from fttpnn_pin.scenario.fit import fit_scenario
from fttpnn_pin.scenario.parts import ArmConfig

URDF = "package://example-robot-data/robots/asr_twodof_description/urdf/TwoDofs.urdf"


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", *args], capture_output=True, text=True, check=False
    )


def test_scale_prints_the_fitted_scenario(tmp_path: Path) -> None:
    result = _cli("scale", "--urdf", URDF, "--tip-frame", "EE", "--on-path", "--name", "asr")
    assert result.returncode == 0, result.stderr
    written = scenario_from_dict(tomllib.loads(result.stdout))
    fit = fit_scenario(ArmConfig(urdf=URDF, tip_frame="EE"), on_path=True, name="asr")
    assert written == fit.scenario
    assert (
        f"mu = {fit.mass:.4g}" in result.stdout and "effort limits [N m]: 30, 30" in result.stdout
    )
    path = tmp_path / "asr.toml"
    path.write_text(result.stdout)
    assert load_scenario(str(path)) == written
    run = _cli("simulate", "--config", str(path), "--duration", "0.2", "--out", str(tmp_path / "r"))
    assert run.returncode == 0, run.stderr


def test_the_shipped_asr_scenario_is_what_scale_writes() -> None:
    result = _cli("scale", "--urdf", URDF, "--tip-frame", "EE", "--on-path", "--name", "asr_twodof")
    assert scenario_from_dict(tomllib.loads(result.stdout)) == load_scenario("asr_twodof")


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--centre", "0.1"], "--centre has 1 numbers"),
        (["--centre", "a,b"], "--centre must be finite numbers"),
        (["--radius", "-1", "--centre", "0.07,0.1"], "--radius -1.0 must be"),
        (["--torque-limit", "0"], "--torque-limit 0.0 must be > 0"),
        (["--tip-frame", "nope"], "nope"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(args: list[str], words: str) -> None:
    base = ["scale", "--urdf", URDF]
    if "--tip-frame" not in args:
        base += ["--tip-frame", "EE"]
    result = _cli(*base, *args)
    assert result.returncode == 2
    assert words in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
    assert result.stdout == ""

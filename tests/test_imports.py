"""Start-up: a command imports only what it uses.

In a fresh interpreter (the test process has imported everything already), import the
command line, run ``simulate`` on a 0.01 s run in that process, and list ``sys.modules``:
no mesh, plotting, cluster, viewer or table library may be among them. The positive
control runs what does need one (the continuous mode's Python reference: scipy's
``solve_ivp``), so the detector is seen to detect.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

HEAVY = (
    "trimesh",
    "yourdfpy",
    "scipy",
    "matplotlib",
    "distributed",
    "dask",
    "meshcat",
    "zmq",
    "umsgpack",
    "networkx",
    "lxml",
    "pandas",
)

_PROBE = """
import contextlib, io, json, sys
before = set(sys.modules)
from fttpnn_pin.cli.main import main
after_import = sorted(set(sys.modules) - before)
with contextlib.redirect_stdout(io.StringIO()):
    code = main(json.loads(sys.argv[1]))
print(json.dumps({"code": code, "import": after_import, "run": sorted(sys.modules)}))
"""


def _modules(args: list[str]) -> dict[str, object]:
    """Run ``main(args)`` in a fresh interpreter: its exit code and the modules it imported."""
    done = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps(args)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    found: dict[str, object] = json.loads(done.stdout.splitlines()[-1])
    return found


def _heavy(modules: object) -> list[str]:
    assert isinstance(modules, list)
    return sorted({name.split(".")[0] for name in modules} & set(HEAVY))


def test_simulate_imports_nothing_heavy(tmp_path: Path) -> None:
    found = _modules(["simulate", "--duration", "0.01", "--out", str(tmp_path / "run")])
    assert found["code"] == 0
    assert "fttpnn_pin.cli.main" in found["import"]  # type: ignore[operator]
    assert _heavy(found["import"]) == []  # the command line itself
    assert "pinocchio" in found["run"] and "fttpnn_pin.sim.engine" in found["run"]  # type: ignore[operator]
    assert _heavy(found["run"]) == []  # and the whole command: arm, plausibility, run, save


def test_the_detector_sees_what_a_command_does_import(tmp_path: Path) -> None:
    continuous = _modules(
        ["simulate", "--duration", "0.01", "--engine", "python", "--set",
         "timing.mode=continuous", "--out", str(tmp_path / "run")]
    )  # fmt: skip
    assert continuous["code"] == 0
    assert _heavy(continuous["run"]) == ["scipy"]  # solve_ivp, the reference integrator

"""The README's two commands in order, in miniature: a non-editable install that runs a
simulation, then an editable install into the same environment, used from elsewhere.

The environment is a fresh venv whose dependencies come from the test's own environment (a
``.pth`` line), so nothing is downloaded; only this package is installed into it. The two
installs share one build folder and build without isolation (the build requirements are the
test environment's, which the ``test`` extra provides): the engine is compiled once, and the
editable install reuses it (its one Pinocchio translation unit takes 1-2 min to compile;
CI's own Quick start commands do the isolated builds from the registries).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SKIP = shutil.ignore_patterns(
    ".venv", ".git", "build", "dist", "*.egg-info", "__pycache__", ".*_cache", ".hypothesis",
    "results",
)  # fmt: skip

pytestmark = pytest.mark.slow


def _files(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}


def _pip(venv_python: Path, *args: str, env: dict[str, str] | None = None) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(venv_python), "install", "--quiet",
         "--no-deps", *args],
        env=env, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]


def _fresh_venv(tmp_path: Path) -> tuple[Path, Path, Path, Path]:
    """A copy of the source, an empty venv that sees this environment's dependencies, and a
    folder elsewhere to run from: (src, venv, its site-packages, elsewhere)."""
    src, venv, elsewhere = tmp_path / "src", tmp_path / "venv", tmp_path / "elsewhere"
    shutil.copytree(REPO, src, symlinks=True, ignore=SKIP)  # keeps data/ as a symlink
    elsewhere.mkdir()
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", venv], check=True)
    site = Path(
        subprocess.run(
            [venv / "bin" / "python", "-c",
             "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            check=True, capture_output=True, text=True,
        ).stdout.strip()
    )  # fmt: skip
    deps = Path(sysconfig.get_paths()["purelib"])
    # the dependencies' own .pth hooks too (pinocchio lives under cmeel.prefix), not ours
    hooks = [p.read_text() for p in sorted(deps.glob("*.pth")) if "fttpnn" not in p.name]
    (site / "deps.pth").write_text("\n".join([str(deps), *hooks]) + "\n")
    return src, venv, site, elsewhere


def test_non_editable_then_editable_install(tmp_path: Path) -> None:
    src, venv, site, elsewhere = _fresh_venv(tmp_path)
    python = venv / "bin" / "python"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    command = venv / "bin" / "fttpnn-pin"
    simulate = [str(command), "simulate", "--duration", "0.01"]

    shared = ("--no-build-isolation", f"--config-settings=build-dir={tmp_path / 'build'}")
    _pip(python, *shared, str(src))  # the first Quick start command: pip install .
    installed = site / "fttpnn_pin"
    before = _files(installed)
    urdf = installed / "data" / "planar_2r.urdf"
    assert urdf.is_file() and not urdf.is_symlink()
    assert urdf.read_bytes() == (REPO / "urdf" / "planar_2r.urdf").read_bytes()
    first = subprocess.run(
        [*simulate, "--out", "one"], cwd=elsewhere, env=env, capture_output=True, text=True,
        timeout=900,
    )  # fmt: skip
    assert first.returncode == 0, first.stderr
    assert (elsewhere / "one" / "run.npz").is_file()
    assert _files(installed) == before  # nothing written into the install location
    assert any(name.startswith("sim/native") for name in before), "the engine was not built"

    _pip(python, *shared, "-e", str(src))  # the second: pip install -e ., same environment
    # what stays in site-packages is the compiled engine alone (scikit-build-core's redirect
    # serves every Python file from the source tree, and its finder comes first)
    left = _files(installed) if installed.exists() else set()
    assert all(name.startswith("sim/native") for name in left), left
    second = subprocess.run(
        [*simulate, "--out", "two"], cwd=elsewhere, env=env, capture_output=True, text=True,
        timeout=900,
    )  # fmt: skip
    assert second.returncode == 0, second.stderr
    where = subprocess.run(
        [python, "-c", "import fttpnn_pin; print(fttpnn_pin.__file__)"],
        cwd=elsewhere, env=env, capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    assert Path(where).resolve() == (src / "fttpnn_pin" / "__init__.py").resolve()
    engine = subprocess.run(
        [python, "-c", "from fttpnn_pin.sim.engine import native_module; print(native_module())"],
        cwd=elsewhere, env=env, capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    assert "native" in engine and "None" not in engine, engine


def test_without_a_compiler_the_package_installs_and_runs_slower(tmp_path: Path) -> None:
    """The engine cannot be built (no working C++ compiler): the build falls back to a
    pure-Python wheel, which installs and runs the reference loop, and says so once."""
    src, venv, site, elsewhere = _fresh_venv(tmp_path)
    python = venv / "bin" / "python"
    broken = {**os.environ, "CMAKE_ARGS": "-DCMAKE_CXX_COMPILER=/bin/false"}
    _pip(python, str(src), env=broken)
    assert not list((site / "fttpnn_pin" / "sim").glob("native*")), "the engine was built"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "FTTPNN_PIN_ENGINE")}
    run = subprocess.run(
        [str(venv / "bin" / "fttpnn-pin"), "compare", "--duration", "0.005", "--out", "cmp"],
        cwd=elsewhere, env=env, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    notes = [line for line in run.stderr.splitlines() if "Python reference loop" in line]
    assert len(notes) == 1, run.stderr  # four controllers ran; the note came once
    assert "the compiled engine is not installed" in notes[0]

"""``simulate`` and ``compare`` from the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fttpnn_pin.cli import main
from fttpnn_pin.sim.results import load_run


def test_simulate_writes_run_and_summary(tmp_path, capsys) -> None:
    out = tmp_path / "r"
    assert (
        main(
            [
                "simulate",
                "--controller",
                "pid",
                "--duration",
                "0.05",
                "--out",
                str(out),
                "--set",
                "pid.kp=500",
            ]
        )
        == 0
    )
    run = load_run(out / "run.npz")
    summary = json.loads((out / "summary.json").read_text())
    assert run.controller == "pid" and run.meta["scenario"]["pid"]["kp"] == 500.0
    assert summary["controller"] == "pid" and summary["duration"] == pytest.approx(0.05)
    assert np.isclose(run.t[-1], 0.05)
    assert "settle [s]" in capsys.readouterr().out


def test_compare_runs_every_controller(tmp_path, capsys) -> None:
    assert main(["compare", "--duration", "0.02", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    for name in ("fttpnn", "pid", "robust", "ctc"):
        assert (tmp_path / name / "run.npz").is_file()
        assert f"\n{name.rjust(10)}" in text or f"{name}  " in text


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["simulate", "--config", "/no/such.toml"], "scenario file not found"),
        (["simulate", "--set", "fttpnn.K=-1"], "fttpnn.K"),
        (["simulate", "--set", "funnel.beta0=0.2", "--duration", "0.01"], "condition (14)"),
        (["simulate", "--set", "timing.control_period=1e-3", "--duration", "1"], "diverged at t ="),
        (["simulate", "--set", "arm.urdf=/no/arm.urdf"], "URDF file not found"),
        (["simulate", "--duration", "-1"], "timing.duration"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, args, match) -> None:
    out = tmp_path / "out"
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (out / "run.npz").exists()


def test_out_is_a_file(tmp_path, capsys) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["simulate", "--duration", "0.01", "--out", str(f)]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_usage_error_exit_2(capsys) -> None:
    assert main(["simulate", "--controller", "lqr"]) == 2
    assert "unknown controller 'lqr'; choose one of fttpnn, pid" in capsys.readouterr().err
    assert main(["simulate", "--engine", "gpu"]) == 2
    assert "invalid choice" in capsys.readouterr().err
    assert main(["--version"]) == 0


@pytest.mark.parametrize(("config", "axes"), [("paper", 2), ("ur5_3dof", 3)])
def test_plot_writes_the_figure_set(tmp_path, capsys, config, axes) -> None:
    from matplotlib.image import imread

    out = tmp_path / config
    assert (
        main(["compare", "--config", config, "--duration", "0.05", "--out", str(out), "--plot"])
        == 0
    )
    names = ["path.png", *(f"axis_{i + 1}.png" for i in range(axes)), "torque.png", "estimates.png"]
    for name in names:
        image = imread(out / name)
        assert image.shape[0] > 200 and image[..., :3].std() > 0.01, name  # drawn, not blank
    assert not (out / f"axis_{axes + 1}.png").exists()


def test_urdf_tip_frame_and_gravity_options(tmp_path, capsys) -> None:
    urdf = (
        "package://example-robot-data/robots/double_pendulum_description/urdf/double_pendulum.urdf"
    )
    out = tmp_path / "dp"
    args = [
        "simulate",
        "--config",
        "double_pendulum",
        "--urdf",
        urdf,
        "--tip-frame",
        "link2",
        "--gravity=0,0,-9.81",
        "--duration",
        "0.02",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    run = load_run(out)
    assert run.meta["scenario"]["arm"]["urdf"] == urdf
    assert run.meta["gravity"] == [0.0, 0.0, -9.81] and run.meta["workspace_rows"] == [1, 2]
    assert main([*args[:-2], "--out", str(tmp_path / "bad"), "--gravity=0,1"]) == 2
    assert "arm.gravity" in capsys.readouterr().err


def _table(stdout: str) -> tuple[list[str], dict[str, dict[str, str]]]:
    """(headers, controller -> header -> cell) of the table ``compare`` prints: the dashes
    under the headers give each column's span (a header and a cell may hold single spaces)."""
    lines = stdout.splitlines()
    at = next(k for k, line in enumerate(lines) if line.startswith("-"))
    spans, start = [], 0
    for dashes in lines[at].split("  "):
        spans.append((start, start + len(dashes)))
        start += len(dashes) + 2
    heads = [lines[at - 1][a:b].strip() for a, b in spans]
    rows = {}
    for line in lines[at + 1 :]:
        if line.startswith(" ") or line[:1].isalpha():
            cells = [line[a:b].strip() for a, b in spans]
            rows[cells[0]] = dict(zip(heads, cells, strict=True))
    return heads, rows


def _compare(out, *sets: str) -> str:
    import subprocess
    import sys

    args = [a for s in sets for a in ("--set", s)]
    result = subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", "compare", "--duration", "0.05", *args, "--out",
         str(out)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_compare_with_a_torque_limit_adds_the_variant_and_a_saturation_column(
    tmp_path,
) -> None:
    out = tmp_path / "out"
    heads, rows = _table(_compare(out, "actuator.torque_limit=100"))
    at = heads.index("peak |tau| [N m]")
    assert heads[at - 1] == "peak |tau_cmd| [N m]" and heads[at + 1] == "saturated [%]"
    assert "fttpnn_aw" in rows and (out / "fttpnn_aw" / "run.npz").is_file()
    assert float(rows["fttpnn"]["saturated [%]"]) > 0 and rows["ctc"]["saturated [%]"] == "0.0"
    # the peaks are the run file's: commanded above the limit, applied at it
    run = load_run(out / "fttpnn")
    cmd, applied = np.abs(run.tau_cmd).max(), np.abs(run.tau).max()
    assert cmd > applied == pytest.approx(100.0)
    assert float(rows["fttpnn"]["peak |tau_cmd| [N m]"]) == pytest.approx(cmd, rel=5e-4)
    assert float(rows["fttpnn"]["peak |tau| [N m]"]) == pytest.approx(applied, rel=5e-4)


def test_a_limit_that_never_clips_still_shows_the_saturated_column(tmp_path) -> None:
    """A limit is set, nothing saturates: the column says 0.0 (it is not left out), and the
    commanded and applied peaks agree."""
    heads, rows = _table(_compare(tmp_path / "out", "actuator.torque_limit=1e9"))
    assert "saturated [%]" in heads and set(rows) == {"fttpnn", "pid", "robust", "ctc",
                                                     "fttpnn_aw"}  # fmt: skip
    for name, row in rows.items():
        assert row["saturated [%]"] == "0.0", name
        assert row["peak |tau_cmd| [N m]"] == row["peak |tau| [N m]"], name


def test_without_an_actuator_limit_the_table_has_no_saturated_column(tmp_path) -> None:
    heads, rows = _table(_compare(tmp_path / "out"))
    assert "saturated [%]" not in heads and set(rows) == {"fttpnn", "pid", "robust", "ctc"}
    assert {"peak |tau_cmd| [N m]", "peak |tau| [N m]", "max ||e|| t>=T [m]",
            "RMS ||e|| t>=T [m]"} <= set(heads)  # fmt: skip

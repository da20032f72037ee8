"""Joint-space figures against the arm's limits, every controller in every figure of a compare
under its label, readable symlog torque ticks, and what ran named in the table and summary.

The limits a figure must draw are read from the URDF with Pinocchio (not from the run's meta,
which the figure reads): a figure that drew the meta's numbers wrongly, or not at all, fails.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from fttpnn_pin.cli.main import main
from fttpnn_pin.cli.simulate import what_ran_line
from fttpnn_pin.control.registry import REGISTRY, register_controller
from fttpnn_pin.model.urdf import resolve_urdf_path
from fttpnn_pin.scenario import Scenario, apply_overrides, load_scenario
from fttpnn_pin.sim.engine import native_module
from fttpnn_pin.sim.metrics import summarize
from fttpnn_pin.sim.outcome import feasibility_text
from fttpnn_pin.sim.results import Run, load_run
from fttpnn_pin.sim.run import simulate
from fttpnn_pin.viz import any_arm, style
from fttpnn_pin.viz.joints import LIMIT_LABELS, plot_joints
from fttpnn_pin.viz.paper import plot_torque

PENDULUM = (
    "package://example-robot-data/robots/double_pendulum_description/urdf/double_pendulum.urdf"
)
LIMITS = {"lower": -3.0, "upper": 3.0, "effort": 0.5, "velocity": 1.2}
"""The double pendulum's URDF says 0 for every limit (none); these make it one with limits
that FTTP-NN's start and the baselines' transients exceed."""
COMPILED = native_module()[0] is not None


@pytest.fixture(scope="module")
def limited_urdf(tmp_path_factory: pytest.TempPathFactory) -> Path:
    text = resolve_urdf_path(PENDULUM).read_text()
    for key, value in LIMITS.items():
        text = text.replace(f'{key}="0"', f'{key}="{value}"')
    path = tmp_path_factory.mktemp("urdf") / "double_pendulum_limited.urdf"
    path.write_text(text)
    return path


def _pendulum(urdf: Path, *extra: str) -> Scenario:
    return apply_overrides(
        load_scenario("double_pendulum"),
        [f'arm.urdf="{urdf}"', "timing.duration=0.3", *extra],
    )


@pytest.fixture(scope="module")
def two(limited_urdf: Path) -> dict[str, Run]:
    """A 2-joint compare past its URDF limits (fttpnn, pid, ctc, fttpnn_aw)."""
    scenario = _pendulum(limited_urdf)
    return {c: simulate(scenario, c) for c in ("fttpnn", "pid", "ctc", "fttpnn_aw")}


@pytest.fixture(scope="module")
def six() -> dict[str, Run]:
    """The whole UR5 (6 joints, actuator.torque_limit = its URDF's efforts), briefly."""
    scenario = apply_overrides(load_scenario("ur5"), ["timing.duration=0.05"])
    return {c: simulate(scenario, c) for c in ("fttpnn", "pid", "robust", "ctc")}


def _urdf_limits(run: Run) -> dict[str, np.ndarray]:
    """The URDF's limits, parsed by Pinocchio (every arm here: 1-DOF joints, nq = nv)."""
    model = pin.buildModelFromUrdf(str(resolve_urdf_path(run.meta["scenario"]["arm"]["urdf"])))
    return {"lower": model.lowerPositionLimit, "upper": model.upperPositionLimit,
            "velocity": model.velocityLimit, "effort": model.effortLimit}  # fmt: skip


def _levels(ax: object) -> list[float]:
    """The y of every horizontal line across the panel (axhline: x from 0 to 1 of the axes)."""
    return [
        float(line.get_ydata()[0])
        for line in ax.lines  # type: ignore[attr-defined]
        if list(line.get_xdata()) == [0, 1] and line.get_ydata()[0] == line.get_ydata()[1]
    ]


def _labelled(ax: object, label: str) -> list[Line2D]:
    return [line for line in ax.lines if line.get_label() == label]  # type: ignore[attr-defined]


@pytest.mark.parametrize("which", ["two", "six"])
def test_a_row_per_joint_with_the_urdfs_limits_drawn(
    which: str, request: pytest.FixtureRequest
) -> None:
    runs = request.getfixturevalue(which)
    ref = next(iter(runs.values()))
    n = ref.dq.shape[1]
    assert n == (2 if which == "two" else 6)
    limits = _urdf_limits(ref)
    fig = plot_joints(runs, keys=list(runs))  # fttpnn_aw too, as compare draws it
    axes = np.array(fig.axes).reshape(n, -1)
    for j in range(n):
        a_q, a_dq, a_tau = axes[j, :3]
        assert {float(limits["lower"][j]), float(limits["upper"][j])} <= set(_levels(a_q))
        assert {float(limits["velocity"][j]), -float(limits["velocity"][j])} <= set(_levels(a_dq))
        assert {float(limits["effort"][j]), -float(limits["effort"][j])} <= set(_levels(a_tau))
        assert _labelled(a_q, LIMIT_LABELS["position"])
        assert _labelled(a_dq, LIMIT_LABELS["velocity"])
        assert _labelled(a_tau, LIMIT_LABELS["effort"])
        # each run's own q, dq and applied tau of joint j, every drawn point one of its samples
        for key, run in runs.items():
            for ax, values in ((a_q, run.q[:, j]), (a_dq, run.dq[:, j]), (a_tau, run.tau[:, j])):
                (line,) = _labelled(ax, style.label_for(key, run))
                assert np.isin(np.asarray(line.get_ydata()), values).all()
    if which == "six":  # the UR5's actuator saturates at its URDF efforts: drawn too
        a_tau = axes[0, 2]
        assert _labelled(a_tau, LIMIT_LABELS["torque_limit"])
        assert 150.0 in _levels(a_tau) and -150.0 in _levels(a_tau)
        assert _labelled(axes[5, 2], LIMIT_LABELS["torque_limit"])
        assert 28.0 in _levels(axes[5, 2])


def test_a_run_over_its_velocity_limit_shows_the_verdicts_number(two: dict[str, Run]) -> None:
    """The table says "velocity x43.2"; the figure has the line at the limit, the run's curve
    above it by that factor, the sample circled and the same words in the panel."""
    run = two["fttpnn"]
    summary = summarize(run)
    ratio = summary["worst_velocity_ratio"]
    assert ratio is not None and ratio > 1 and not summary["feasible"]
    words = f"velocity x{ratio:.3g}"
    assert words in feasibility_text(summary)
    limit = LIMITS["velocity"]
    j = int(np.argmax(np.abs(run.dq).max(axis=0)))  # the joint of the worst ratio
    fig = plot_joints(two)
    a_dq = np.array(fig.axes).reshape(2, -1)[j, 1]
    assert limit in _levels(a_dq) and -limit in _levels(a_dq)
    (line,) = _labelled(a_dq, style.LABELS["fttpnn"])
    drawn = np.abs(np.asarray(line.get_ydata(), dtype=float))
    assert (drawn > limit).any()  # a point past the line
    assert drawn.max() / limit == ratio  # the worst sample itself is drawn (thin keeps it)
    circled = [ln for ln in a_dq.lines if ln.get_marker() == "o"
               and abs(float(ln.get_ydata()[0])) / limit == ratio]  # fmt: skip
    assert len(circled) == 1
    assert any(words in t.get_text() for t in a_dq.texts)
    assert words in fig.get_suptitle()


def test_a_run_within_every_limit_says_so(six: dict[str, Run]) -> None:
    fig = plot_joints({"ctc": six["ctc"]})
    assert "within every limit drawn" in fig.get_suptitle()
    assert not any(t.get_text() for ax in fig.axes for t in ax.texts)


def test_the_speed_torque_envelope_is_drawn_when_the_actuator_has_one(limited_urdf: Path) -> None:
    stall, no_load = 0.3, 4.0
    scenario = _pendulum(limited_urdf, f"actuator.stall_torque={stall}",
                         f"actuator.no_load_speed={no_load}", "timing.duration=0.05")  # fmt: skip
    runs = {"pid": simulate(scenario, "pid")}
    fig = plot_joints(runs)
    axes = np.array(fig.axes).reshape(2, 4)
    (edge,) = _labelled(axes[0, 3], LIMIT_LABELS["envelope"])
    w, tau = np.asarray(edge.get_xdata()), np.asarray(edge.get_ydata())
    np.testing.assert_allclose(tau, stall * np.maximum(0.0, 1.0 - w / no_load))
    assert tau[0] == stall  # driving at rest: the stall torque


def _figures(runs: dict[str, Run], monkeypatch: pytest.MonkeyPatch, tmp: Path) -> dict[str, Figure]:
    """What write_figures draws (compare --plot's figures), by file name, without the PNGs."""
    drawn: dict[str, Figure] = {}

    def keep(fig: Figure, path: Path) -> Path:
        drawn[Path(path).name] = fig
        return Path(path)

    monkeypatch.setattr(any_arm, "save", keep)
    any_arm.write_figures(runs, tmp)
    return drawn


@pytest.mark.parametrize("which", ["two", "six"])
def test_every_controller_of_a_compare_is_in_every_figure(
    which: str, request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """CTC and fttpnn_aw included (the axis figures left CTC out), each once per panel."""
    runs = request.getfixturevalue(which)
    drawn = _figures(runs, monkeypatch, tmp_path)
    m = next(iter(runs.values())).x.shape[1]
    names = {"path.png", "torque.png", "joints.png", *(f"axis_{i + 1}.png" for i in range(m))}
    assert names <= set(drawn)
    labels = {style.label_for(k, r) for k, r in runs.items()}
    for name, fig in drawn.items():
        if name == "estimates.png":  # FTTP-NN's networks only
            continue
        seen: set[str] = set()
        for ax in fig.axes:
            mine = [ln.get_label() for ln in ax.lines if ln.get_label() in labels]
            if mine:
                assert sorted(mine) == sorted(labels), (name, ax.get_title(), mine)
                seen |= set(mine)
        assert seen == labels, name


def test_the_paper_figures_draw_ctc_by_default(six: dict[str, Run]) -> None:
    """Figures 3-9 called on the paper's four: computed torque in each (4, 5, 7, 9 left it out)."""
    from fttpnn_pin.viz.paper import plot_axis, plot_velocity
    from fttpnn_pin.viz.studies import plot_errors

    for fig in (plot_axis(six, 0), plot_velocity(six), plot_errors(six), plot_torque(six),
                any_arm.plot_path_3d(six), plot_joints(six)):  # fmt: skip
        labels = {ln.get_label() for ax in fig.axes for ln in ax.lines}
        assert {style.LABELS[k] for k in six} <= labels, fig.get_suptitle()


def test_the_torque_axis_has_short_labels_at_every_decade(two: dict[str, Run], six) -> None:
    """At least 3 labelled ticks per symlog torque panel, each at most 8 characters and at 0
    or a power of ten (Matplotlib's default wrote 3.72718x10^0 at the axis' two ends)."""
    for fig in (plot_torque(two), plot_torque(six), plot_joints(six)):
        fig.draw_without_rendering()
        panels = [ax for ax in fig.axes if ax.get_yscale() == "symlog"]
        assert panels
        for ax in panels:
            ticks = [(v, t.get_text()) for v, t in zip(ax.get_yticks(), ax.get_yticklabels(),
                     strict=True) if t.get_text()]  # fmt: skip
            low, high = ax.get_ylim()
            shown = [(v, text) for v, text in ticks if low <= v <= high]
            assert len(shown) >= 3, (ax.get_title(), shown)
            for v, text in shown:
                assert len(text) <= 8 and "10^" not in text and "times" not in text, text
                assert v == 0 or math.isclose(10 ** round(math.log10(abs(v))), abs(v)), v


def test_decade_text() -> None:
    cases = {0.0: "0", 1.0: "1", -10.0: "\N{MINUS SIGN}10", 100.0: "100", 1e3: "1e3",
             -1e4: "\N{MINUS SIGN}1e4", 0.01: "0.01", 1e-3: "1e-3", 3.72718: "3.73"}  # fmt: skip
    for value, text in cases.items():
        assert style.decade_text(value) == text


class _Sliding:
    """A plugin whose label is mathtext (drawn as math) — the figure uses it, not the name."""

    name = "smc_fig"
    label = r"sliding mode, $\lambda$ = 5"

    def __init__(self, params: dict) -> None:
        self.k = float(params.get("k", 50.0))

    def start(self, setup: object) -> None:
        pass

    def torque(self, m: object) -> np.ndarray:
        return m.J.T @ (self.k * (m.xd - m.x) + 5.0 * (m.dxd - m.dx))  # type: ignore[attr-defined]


def test_a_plugins_label_names_it_in_every_figure(
    two: dict[str, Run], limited_urdf: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    register_controller(_Sliding)
    try:
        mine = simulate(_pendulum(limited_urdf), "smc_fig")  # the compare's scenario
        drawn = _figures({"pid": two["pid"], "smc_fig": mine}, monkeypatch, tmp_path)
        for name in ("path.png", "axis_1.png", "torque.png", "joints.png"):
            labels = {ln.get_label() for ax in drawn[name].axes for ln in ax.lines}
            assert _Sliding.label in labels and "smc_fig" not in labels, name
    finally:
        REGISTRY.pop("smc_fig", None)
    # where the plugin is not installed, its run's recorded label; one Matplotlib cannot parse
    # as mathtext is drawn as written, and the figure still saves
    assert mine.meta["plugin"]["label"] == _Sliding.label
    assert style.label_for("smc_fig", mine) == _Sliding.label
    mine.meta["plugin"]["label"] = r"broken $\frac$ law"
    assert style.label_for("smc_fig", mine) == r"broken \$\frac\$ law"
    fig = plot_joints({"smc_fig": mine})
    assert r"broken \$\frac\$ law" in {ln.get_label() for ax in fig.axes for ln in ax.lines}
    style.save(fig, tmp_path / "joints.png")


@pytest.mark.parametrize(
    ("engine", "extra", "line"),
    [
        ("python", [], "engine: python (the reference loop), sampled time (RK4, 1 substep per "
         "period); control rate: 20 kHz (Ts = 0.05 ms)"),
        pytest.param(
            "compiled", ["--set", "timing.control_period=1e-3", "--set", "timing.plant_substeps=4"],
            "engine: compiled (C++), sampled time (RK4, 4 substeps per period); control rate: "
            "1 kHz (Ts = 1 ms)",
            marks=pytest.mark.skipif(not COMPILED, reason="the compiled engine is not installed"),
        ),
        pytest.param(
            "compiled", ["--set", 'timing.mode="continuous"'],
            "engine: compiled (C++), continuous time (DOPRI5, rtol 1e-05, atol 1e-08); control "
            "rate: 20 kHz (Ts = 0.05 ms)",
            marks=pytest.mark.skipif(not COMPILED, reason="the compiled engine is not installed"),
        ),
        ("python", ["--set", 'timing.mode="continuous"'],
         "engine: python (the reference loop), continuous time (scipy RK45 (the Python "
         "reference), rtol 1e-05, atol 1e-08); control rate: 20 kHz (Ts = 0.05 ms)"),
    ],
)  # fmt: skip
def test_the_table_and_summary_name_the_engine_and_rate(
    engine: str, extra: list[str], line: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    args = ["simulate", "--controller", "pid", "--duration", "0.01", "--engine", engine,
            "--out", str(out), *extra]  # fmt: skip
    assert main(args) == 0
    printed = capsys.readouterr().out.splitlines()
    at = next(k for k, text in enumerate(printed) if text.startswith("controller "))
    assert printed[at - 1] == line  # the line right above the table
    summary = json.loads((out / "summary.json").read_text())
    period = 1e-3 if "timing.control_period=1e-3" in extra else 5e-5
    continuous = any("continuous" in part for part in extra)
    assert summary["engine"] == engine
    assert summary["mode"] == ("continuous" if continuous else "sampled")
    assert summary["control_rate"] == 1.0 / period and summary["control_period"] == period
    assert summary["integrator"] in line
    assert load_run(out).meta["engine"] == summary["engine"]  # as the run file records it


def test_auto_names_the_engine_it_chose(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "--controllers", "pid,ctc", "--duration", "0.01",
                 "--out", str(tmp_path / "c")]) == 0  # fmt: skip
    chosen = "compiled" if COMPILED else "python"
    text = capsys.readouterr().out
    assert re.search(rf"^engine: {re.escape(chosen)} ", text, re.MULTILINE), text
    for name in ("pid", "ctc"):
        assert json.loads((tmp_path / "c" / name / "summary.json").read_text())["engine"] == chosen


def test_the_line_names_each_engine_when_rows_differ_and_skips_a_diverged_row() -> None:
    row = {"mode": "continuous", "control_period": 1e-3, "integrator": "DOPRI5, rtol 1e-05, "
           "atol 1e-08"}  # fmt: skip
    summaries = [
        {**row, "controller": "fttpnn", "engine": "compiled"},
        {**row, "controller": "smc", "engine": "python",
         "integrator": "scipy RK45 (the Python reference), rtol 1e-05, atol 1e-08"},
        {"controller": "pid", "control_period": 1e-3, "mode": "continuous", "control_rate": 1e3,
         "diverged": {"time": 0.1, "reason": "guard"}},
    ]  # fmt: skip
    assert what_ran_line(summaries) == (
        "engines: compiled (C++), continuous time (DOPRI5, rtol 1e-05, atol 1e-08) for fttpnn; "
        "python (the reference loop), continuous time (scipy RK45 (the Python reference), "
        "rtol 1e-05, atol 1e-08) for smc; control rate: 1 kHz (Ts = 1 ms)"
    )
    assert what_ran_line(summaries[2:]) == (
        "engine: none ran to the end; control rate: 1 kHz (Ts = 1 ms)"
    )

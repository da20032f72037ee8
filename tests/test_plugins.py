"""Plugin controllers (issue 23): the protocol as the issue writes it, the registry, the
scenario's [controllers.<name>] tables, the command line, the errors, and the example package
examples/plugin installed and run through simulate (on both engines), compare, a study and
replay. tests/test_plugin_engine.py holds the compiled plant loop to the Python one.

The example is installed with ``pip install --no-deps --target <tmp>`` (a real build of its
pyproject: the entry point is the one pip writes) and put on PYTHONPATH for the commands this
file runs, so it is never left installed in .venv: an installed plugin joins ``compare``'s
default list, and the documented outputs elsewhere would change.
"""

from __future__ import annotations

import dataclasses
import json
import os
import runpy
import subprocess
import sys
from collections.abc import Iterator
from importlib.metadata import Distribution
from pathlib import Path

import numpy as np
import pytest

from fttpnn_pin import load_run
from fttpnn_pin.control import REGISTRY, Measurement, register_controller
from fttpnn_pin.control.measurement import ReferenceRows, measure
from fttpnn_pin.control.plugins import PLUGIN_COLOURS, PluginError, PluginSource, plugin_colour
from fttpnn_pin.control.registry import CONTROLLERS, controller_info
from fttpnn_pin.errors import ConfigError
from fttpnn_pin.scenario.core import (
    apply_overrides,
    paper_scenario,
    scenario_from_dict,
    scenario_to_dict,
)
from fttpnn_pin.scenario.resolve import arm_for
from fttpnn_pin.sim.engine import native_module
from fttpnn_pin.sim.run import simulate
from fttpnn_pin.sim.setup import prepare
from fttpnn_pin.study.expand import expand, run_id, scenario_hash
from fttpnn_pin.study.study_file import load_study

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "plugin"
CLI = [sys.executable, "-m", "fttpnn_pin.cli"]
SHORT = ("--duration", "0.02")
# what --engine auto runs a plugin on: the compiled plant loop, when it is installed
ENGINE = "compiled" if native_module()[0] is not None else "python"


@pytest.fixture
def mypd() -> Iterator[type]:
    """The issue's WorkspacePD (examples/plugin/workspace_pd.py) registered, then removed."""
    scope = runpy.run_path(str(PLUGIN / "workspace_pd.py"), run_name="workspace_pd")
    yield scope["WorkspacePD"]
    REGISTRY.pop("mypd", None)


def test_the_issue_form_runs_and_its_table_reaches_the_constructor(mypd: type) -> None:
    info = controller_info("mypd")
    assert info.label == "workspace PD (mine)" and info.plugin is not None
    assert info.plugin.distribution == "none" and info.plugin.version == "none"
    scenario = apply_overrides(
        paper_scenario(),
        ["timing.duration=0.005", "controllers.mypd.kp=900", "controllers.mypd.kd=7.5"],
    )
    run = simulate(scenario, "mypd")
    assert run.meta["engine"] == ENGINE
    assert run.meta["plugin"]["distribution"] == "none"
    assert run.meta["scenario"]["controllers"] == {"mypd": {"kp": 900, "kd": 7.5}}
    # every command is J^T (kp e + kd de) with the table's gains, at the logged state
    arm = arm_for(scenario)
    data = arm.new_data()
    for k in (0, 1, 50, run.t.size - 1):
        _x, _dx, J, _Jd = arm.kinematics(data, run.q[k], run.dq[k])
        want = J.T @ (900 * (run.xd[k] - run.x[k]) + 7.5 * (run.dxd[k] - run.dx[k]))
        np.testing.assert_allclose(run.tau_cmd[k], want, rtol=1e-12, atol=1e-9)


def test_measurement_has_the_issues_names() -> None:
    scenario = paper_scenario()
    prepared = prepare(apply_overrides(scenario, ["timing.duration=0.001"]), "pid")
    arm = prepared.arm
    s = measure(arm, arm.new_data(), 0.0, prepared.q0, prepared.dq0 + 0.3,
                ReferenceRows(prepared.reference).at(0))  # fmt: skip
    assert isinstance(s, Measurement)
    assert s.dJ is s.Jdot and np.any(s.dJ != 0)
    for name in ("t", "q", "dq", "x", "dx", "J", "dJ", "xd", "dxd", "ddxd", "beta", "beta_dot"):
        assert hasattr(s, name), name


def test_registration_refuses_builtin_names_and_picks_a_fixed_colour(mypd: type) -> None:
    class Pid:
        name = "pid"

    with pytest.raises(ConfigError, match="'pid' is a built-in controller"):
        register_controller(Pid)
    with pytest.raises(ConfigError, match="needs a name attribute"):
        register_controller(type("NoName", (), {}))
    colour = controller_info("mypd").colour
    assert colour == plugin_colour("mypd") and colour in PLUGIN_COLOURS
    assert colour not in {REGISTRY[c].colour for c in CONTROLLERS}
    with pytest.raises(ConfigError, match="unknown controller 'nope'; choose one of fttpnn, pid"):
        controller_info("nope")


def test_controller_tables_are_checked_and_merged() -> None:
    base = paper_scenario()
    assert "controllers" not in scenario_to_dict(base)  # hashes and meta as before plugins
    s = apply_overrides(base, ["controllers.x.kp=1", "controllers.x.K=[[1, 2], [3, 4.5]]"])
    assert s.controllers.params("x") == {"K": [[1, 2], [3, 4.5]], "kp": 1}
    assert scenario_from_dict(scenario_to_dict(s)) == s
    s2 = apply_overrides(s, ["controllers.x.kp=2"])
    assert s2.controllers.params("x")["kp"] == 2 and s2.controllers.params("x")["K"][0] == [1, 2]
    for bad, key in (
        ("controllers.x.kp=inf", "controllers.x.kp = inf"),
        ("controllers.x.kp={a = 1}", "controllers.x.kp = {'a': 1}"),
        ("controllers.x=3", "controllers.x = 3"),
        ('controllers.x.v=[1, "a"]', "controllers.x.v = 'a'"),
    ):
        with pytest.raises(ConfigError, match=key.replace("[", r"\[").replace("{", r"\{")):
            apply_overrides(base, [bad])
    # the tables enter the hash; without any the hash is the sections' alone
    assert scenario_hash(s) != scenario_hash(base) != scenario_hash(s2) != scenario_hash(s)


def test_run_ids_take_the_plugins_distribution_and_version(mypd: type) -> None:
    scenario = paper_scenario()
    first = run_id(scenario, "mypd")
    info = REGISTRY["mypd"]
    REGISTRY["mypd"] = dataclasses.replace(info, plugin=PluginSource("mine", "2.0", "m:C"))
    assert run_id(scenario, "mypd") != first
    assert run_id(scenario, "pid") != first


@pytest.mark.parametrize(
    "grid", ['"pid.kp" = [400.0, 500.0]', '"controllers.mypd.kp" = [400.0, 500.0]']
)
def test_both_expansions_hash_a_plugin_table_as_scenario_hash(
    mypd: type, tmp_path: Path, grid: str
) -> None:
    # the first grid takes the fast path (section digests and the base's plugin tables), the
    # second the general one (a key of a plugin table): both must be the scenario's own hash
    (tmp_path / "base.toml").write_text("[controllers.mypd]\nkd = 55.0\n")
    (tmp_path / "s.toml").write_text(
        '[study]\nname = "h"\nbase = "base.toml"\ncontrollers = ["mypd", "pid"]\n'
        f"seeds = 2\n\n[grid]\n{grid}\n"
    )
    runs = expand(load_study(tmp_path / "s.toml"))
    assert len(runs) == 8
    for run in runs:
        scenario = run.scenario
        assert scenario.controllers.params("mypd")["kd"] == 55.0
        assert run.scenario_hash == scenario_hash(scenario)
        assert run.id == run_id(scenario, run.controller)


# -- the example package, installed ------------------------------------------------------


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """examples/plugin built and installed by pip into a temporary target; the environment
    the commands below run in (PYTHONPATH: that target)."""
    target = tmp_path_factory.mktemp("plugin-target")
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target",
         str(target), str(PLUGIN)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    dist = Distribution.at(next(target.glob("fttpnn_ge_nn-*.dist-info")))
    (ep,) = dist.entry_points.select(group="fttpnn_pin.controllers")
    assert (ep.name, ep.value) == ("ge_nn", "fttpnn_ge_nn:GeHangWoon")
    return {**os.environ, "PYTHONPATH": str(target)}


def _cli(env: dict[str, str], cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], env=env, cwd=cwd, capture_output=True, text=True,
                          timeout=600)  # fmt: skip


def test_the_example_runs_through_simulate(installed: dict[str, str], tmp_path: Path) -> None:
    done = _cli(installed, tmp_path, "simulate", "--controller", "ge_nn", *SHORT,
                "--set", "controllers.ge_nn.K=45", "--out", "one")  # fmt: skip
    assert done.returncode == 0, done.stderr
    run = load_run(tmp_path / "one" / "run.npz")
    meta = run.meta
    assert meta["controller"] == "ge_nn" and meta["engine"] == ENGINE
    assert meta["plugin"]["distribution"] == "fttpnn-ge-nn"
    assert meta["plugin"]["version"] == "0.1.0"
    assert meta["scenario"]["controllers"] == {"ge_nn": {"K": 45}}
    assert run.arrays["signal_s"].shape == run.x.shape  # its own signals, one row per instant
    # the law at t = 0, weights zero: tau = J^T (K s + ks sgn s), s = de + Lambda e
    arm = arm_for(paper_scenario())
    _x, _dx, J, _Jd = arm.kinematics(arm.new_data(), run.q[0], run.dq[0])
    s = (run.dxd[0] - run.dx[0]) + 15.0 * run.e[0]
    np.testing.assert_allclose(run.arrays["signal_s"][0], s, rtol=1e-12)
    np.testing.assert_allclose(run.tau_cmd[0], J.T @ (45 * s + 0.5 * np.sign(s)), rtol=1e-12)
    # the outside re-integration of docs/controller.md holds for its run
    text = (ROOT / "docs" / "controller.md").read_text()
    snippet = text.split("<!-- re-integrate: tests/test_run_file_v2.py -->", 1)[1]
    snippet = snippet.split("```python", 1)[1].split("```", 1)[0]
    scope: dict[str, object] = {"path": str(tmp_path / "one" / "run.npz"), "k": 200}
    exec(compile(snippet, "docs/controller.md", "exec"), scope)
    np.testing.assert_allclose(scope["q1"], run.q[201], rtol=0, atol=1e-12)
    np.testing.assert_allclose(scope["dq1"], run.dq[201], rtol=0, atol=1e-9)
    # and replay draws it
    page = _cli(installed, tmp_path, "replay", "one/run.npz", "--html", "one.html")
    assert page.returncode == 0, page.stderr
    assert "ge_nn run" in page.stdout and (tmp_path / "one.html").stat().st_size > 10_000


def test_compare_runs_every_plugin_and_controllers_chooses(
    installed: dict[str, str], tmp_path: Path
) -> None:
    chosen = _cli(installed, tmp_path, "compare", "--controllers", "ge_nn,pid", *SHORT,
                  "--out", "two")  # fmt: skip
    assert chosen.returncode == 0, chosen.stderr
    assert sorted(p.name for p in (tmp_path / "two").iterdir() if p.is_dir()) == ["ge_nn", "pid"]
    rows = [line.split()[0] for line in chosen.stdout.splitlines()[-2:]]
    assert rows == ["ge_nn", "pid"]
    every = _cli(installed, tmp_path, "compare", *SHORT, "--out", "all")
    assert every.returncode == 0, every.stderr
    ran = {p.name for p in (tmp_path / "all").iterdir() if p.is_dir()}
    assert ran == {"fttpnn", "pid", "robust", "ctc", "ge_nn"}
    unknown = _cli(installed, tmp_path, "compare", "--controllers", "ge_nn,mine", *SHORT)
    assert unknown.returncode == 2
    assert unknown.stderr.strip().splitlines() == [
        "fttpnn-pin compare: error: unknown controller 'mine'; choose one of fttpnn, pid, "
        "robust, ctc, fttpnn_aw, ge_nn"
    ]


def test_a_two_run_study_over_a_plugin_key(installed: dict[str, str], tmp_path: Path) -> None:
    (tmp_path / "ge.toml").write_text(
        '[study]\nname = "ge"\nbase = "paper"\ncontrollers = ["ge_nn"]\nseeds = 1\n'
        'duration = 0.02\n\n[grid]\n"controllers.ge_nn.K" = [20.0, 40.0]\n'
    )
    done = _cli(installed, tmp_path, "study", "ge.toml", "--out", "st", "--jobs", "2")
    assert done.returncode == 0, done.stderr
    rows = (tmp_path / "st" / "results.csv").read_text().splitlines()
    assert len(rows) == 3 and all(",ge_nn," in r and ",ok," in r for r in rows[1:])
    summaries = sorted((tmp_path / "st" / "runs").glob("*/summary.json"))
    torques = set()
    for path in summaries:
        summary = json.loads(path.read_text())
        assert summary["id"] == path.parent.name and summary["failed"] is None
        torques.add(summary["peak_torque_cmd"])
    assert len(summaries) == 2 and len(torques) == 2  # K reached each run's constructor
    again = _cli(installed, tmp_path, "study", "ge.toml", "--out", "st", "--jobs", "1")
    assert again.returncode == 0 and "2 finished earlier, 0 to run" in again.stdout + again.stderr


# -- errors ------------------------------------------------------------------------------

_BAD = """
import numpy as np

class _Base:
    def __init__(self, params):
        pass
    def start(self, setup):
        self.n = setup.n

class Shape(_Base):
    name = "shape"
    def torque(self, m):
        return np.zeros(self.n + 1)

class Nan(_Base):
    name = "nan"
    def torque(self, m):
        return np.full(self.n, np.nan) if m.t > 0.001 else np.zeros(self.n)

class Raises(_Base):
    name = "raises"
    def torque(self, m):
        return self.helper(m)
    def helper(self, m):
        raise RuntimeError("my bug")
"""


@pytest.fixture(scope="module")
def bad(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """Plugins that fail each way, declared by a dist-info on PYTHONPATH (what pip writes)."""
    where = tmp_path_factory.mktemp("bad-plugins")
    (where / "badplug.py").write_text(_BAD)
    info = where / "badplug-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: badplug\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[fttpnn_pin.controllers]\nbroken = badplug_missing:Nothing\nshape = badplug:Shape\n"
        "nan = badplug:Nan\nraises = badplug:Raises\nmisnamed = badplug:Nan\npid = badplug:Nan\n"
    )
    return {**os.environ, "PYTHONPATH": str(where)}


@pytest.mark.parametrize(
    ("name", "line"),
    [
        ("broken", "controller plugin 'broken' (badplug_missing:Nothing from badplug 0.1) failed "
         "to import: ModuleNotFoundError: No module named 'badplug_missing' (--debug shows its "
         "traceback)"),
        ("shape", "controller plugin 'shape': torque() at t = 0 s returned shape (3,); the arm "
         "has 2 joints: return shape (2,)"),
        ("nan", "controller plugin 'nan': torque() at t = 0.00105 s returned a non-finite torque "
         "[nan, nan]"),
        ("raises", "controller plugin 'raises': torque() at t = 0 s raised RuntimeError: my bug "
         "(--debug shows its traceback)"),
        ("misnamed", "controller plugin 'misnamed' (badplug:Nan from badplug 0.1): its class says "
         "name = 'nan'; make the entry point's name and the class's name the same"),
    ],
)  # fmt: skip
def test_a_failing_plugin_is_one_line_and_exit_2(
    bad: dict[str, str], tmp_path: Path, name: str, line: str
) -> None:
    done = _cli(bad, tmp_path, "simulate", "--controller", name, *SHORT)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [f"fttpnn-pin simulate: error: {line}"]


def test_debug_shows_the_plugins_traceback(bad: dict[str, str], tmp_path: Path) -> None:
    done = _cli(bad, tmp_path, "simulate", "--controller", "raises", *SHORT, "--debug")
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert lines[0] == "Traceback (most recent call last):"
    assert any("badplug.py" in x and "in helper" in x for x in lines)
    assert lines[-2] == "RuntimeError: my bug"
    assert lines[-1] == (
        "fttpnn-pin simulate: error: controller plugin 'raises': torque() at t = 0 s raised "
        "RuntimeError: my bug"
    )


@pytest.mark.skipif(ENGINE == "python", reason="the compiled engine is not installed")
def test_the_installed_example_runs_alike_on_both_engines(
    installed: dict[str, str], tmp_path: Path
) -> None:
    runs = {}
    for engine in ("compiled", "python"):
        done = _cli(installed, tmp_path, "simulate", "--controller", "ge_nn", "--engine", engine,
                    *SHORT, "--out", engine)  # fmt: skip
        assert done.returncode == 0, done.stderr
        runs[engine] = load_run(tmp_path / engine / "run.npz")
    a, b = runs["python"], runs["compiled"]
    assert (a.meta["engine"], b.meta["engine"]) == ("python", "compiled")
    for key in ("q", "dq", "tau", "signal_s", "signal_gx_hat"):
        scale = float(np.abs(a.arrays[key]).max())
        assert float(np.abs(a.arrays[key] - b.arrays[key]).max()) <= 1e-12 * scale, key


def test_a_failing_plugin_is_a_failed_row_of_a_study(bad: dict[str, str], tmp_path: Path) -> None:
    (tmp_path / "bad.toml").write_text(
        '[study]\nname = "bad"\nbase = "paper"\ncontrollers = ["raises", "broken", "pid"]\n'
        "seeds = 1\nduration = 0.01\n"
    )
    done = _cli(bad, tmp_path, "study", "bad.toml", "--out", "st", "--jobs", "1")
    assert done.returncode == 1, done.stderr  # the study's code for failed runs
    status = {r.split(",")[1]: r.split(",")[4]
              for r in (tmp_path / "st" / "results.csv").read_text().splitlines()[1:]}  # fmt: skip
    assert status == {"raises": "failed", "broken": "failed", "pid": "ok"}


def test_a_table_for_no_controller_is_refused(tmp_path: Path) -> None:
    done = subprocess.run([*CLI, "simulate", *SHORT, "--set", "controllers.mpyd.kp=1"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip() == (
        "fttpnn-pin simulate: error: [controllers.mpyd]: no controller is called 'mpyd'; "
        "known: fttpnn, pid, robust, ctc, fttpnn_aw"
    )


def test_an_adapter_error_is_a_plugin_error() -> None:
    from fttpnn_pin.control.plugins import PluginAdapter

    class Bad:
        def __init__(self, params: dict) -> None:
            raise KeyError("kp")

    with pytest.raises(PluginError, match="controller plugin 'bad': its constructor raised"):
        PluginAdapter("bad", Bad, {}, 2, 2, "planar")


def test_the_adapter_copies_the_torque_and_logs_signals() -> None:
    from fttpnn_pin.control.plugins import PluginAdapter

    class Held:
        def __init__(self, params: dict) -> None:
            self.tau = np.zeros(2)

        def start(self, setup: object) -> None:
            pass

        def torque(self, m: Measurement) -> np.ndarray:
            self.tau += 1.0  # its own buffer, changed in place every period
            return self.tau

        def signals(self) -> dict:
            return {"count": self.tau[0], "both": self.tau}

    prepared = prepare(apply_overrides(paper_scenario(), ["timing.duration=0.001"]), "pid")
    adapter = PluginAdapter("held", Held, {}, 2, 2, "planar")
    adapter.start(prepared.reference, prepared.q0, arm=prepared.arm, real=prepared.real,
                  actuator=prepared.scenario.actuator)  # fmt: skip
    rows = ReferenceRows(prepared.reference)
    arm = prepared.arm
    s = measure(arm, arm.new_data(), 0.0, prepared.q0, prepared.dq0, rows.at(0))
    first = adapter.torque(s)
    second = adapter.torque(s)
    assert first.tolist() == [1.0, 1.0] and second.tolist() == [2.0, 2.0]
    logged = adapter.logged()
    assert logged["signal_count"].tolist() == [1.0, 2.0]
    assert logged["signal_both"].tolist() == [[1.0, 1.0], [2.0, 2.0]]


def test_a_plugin_without_a_continuous_form_is_refused_in_continuous_mode(mypd: type) -> None:
    scenario = apply_overrides(
        paper_scenario(), ["timing.duration=0.001", 'timing.mode="continuous"']
    )
    with pytest.raises(PluginError, match="'mypd' has no continuous-time form"):
        simulate(scenario, "mypd")


def test_a_plugin_with_a_continuous_form_runs_in_continuous_mode(mypd: type) -> None:
    class ContinuousPD(mypd):
        name = "cpd"

        def state_size(self) -> int:
            return 1  # an integrator of ||e||, to see the state advance

        def continuous(self, m: Measurement, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return self.torque(m), np.array([np.linalg.norm(m.e)])

    register_controller(ContinuousPD)
    try:
        scenario = apply_overrides(
            paper_scenario(), ["timing.duration=0.002", 'timing.mode="continuous"']
        )
        run = simulate(scenario, "cpd")
    finally:
        REGISTRY.pop("cpd", None)
    assert run.meta["mode"] == "continuous" and run.meta["engine"] == "python"
    assert np.all(np.isfinite(run.tau)) and run.t.size > 1


def test_an_entry_point_cannot_shadow_a_builtin_and_names_must_be_distinct(
    bad: dict[str, str], tmp_path: Path
) -> None:
    # badplug declares pid = badplug:Nan: the built-in PID runs, a finite torque at every step
    done = _cli(bad, tmp_path, "simulate", "--controller", "pid", *SHORT, "--out", "pid")
    assert done.returncode == 0, done.stderr
    assert "plugin" not in load_run(tmp_path / "pid" / "run.npz").meta
    twice = _cli(bad, tmp_path, "compare", "--controllers", "pid,pid", *SHORT)
    assert twice.returncode == 2
    assert twice.stderr.strip() == (
        "fttpnn-pin compare: error: --controllers must be distinct controller names separated "
        "by commas, got 'pid,pid'"
    )


def test_figures_draw_a_plugin_alone_and_beside_the_paper_controllers(
    mypd: type, tmp_path: Path
) -> None:
    """A plugin's run is drawn in every figure, with its label and its own colour (looked up
    when drawn: it was registered after the figures' module was imported); a figure of a
    plugin alone, or of fttpnn_aw alone, draws that run rather than failing."""
    from fttpnn_pin.viz import LABELS, PALETTE
    from fttpnn_pin.viz.any_arm import write_figures
    from fttpnn_pin.viz.paper import plot_path

    scenario = apply_overrides(paper_scenario(), ["timing.duration=0.02"])
    mine, paper, aw = (simulate(scenario, c) for c in ("mypd", "fttpnn", "fttpnn_aw"))
    assert LABELS["mypd"] == "workspace PD (mine)"
    assert PALETTE.get("#08519c", "#08519c") == "#08519c"  # a colour passed for a key stays
    assert PALETTE["mypd"] == REGISTRY["mypd"].colour not in {PALETTE["fttpnn"], PALETTE["pid"]}
    for runs in ({"mypd": mine}, {"fttpnn_aw": aw}, {"fttpnn": paper, "mypd": mine}):
        legend = [t.get_text() for t in plot_path(runs).legends[0].get_texts()]
        assert all(LABELS[k] in legend for k in runs), (list(runs), legend)
        written = write_figures(runs, tmp_path / "_".join(runs))
        assert all(p.stat().st_size > 10_000 for p in written)
    # the paper's figures keep the anti-windup variant out beside the paper's controllers
    legend = [
        t.get_text() for t in plot_path({"fttpnn": paper, "fttpnn_aw": aw}).legends[0].get_texts()
    ]
    assert LABELS["fttpnn_aw"] not in legend


def test_compare_keeps_going_past_a_failing_plugin(bad: dict[str, str], tmp_path: Path) -> None:
    done = _cli(bad, tmp_path, "compare", "--controllers", "raises,pid,broken,nan", *SHORT,
                "--out", "cmp")  # fmt: skip
    assert done.returncode == 1, done.stderr  # a controller failed; the others ran
    rows = {line.split()[0]: line for line in done.stdout.splitlines()[-4:]}
    assert list(rows) == ["raises", "pid", "broken", "nan"]
    assert "failed: controller plugin 'raises': torque() at t = 0 s raised" in rows["raises"]
    assert "failed: controller plugin 'broken'" in rows["broken"]
    assert "failed: controller plugin 'nan': torque() at t = 0.00105 s" in rows["nan"]
    assert "failed" not in rows["pid"] and rows["pid"].split()[-1] == "yes"
    for name in ("raises", "broken", "nan"):
        summary = json.loads((tmp_path / "cmp" / name / "summary.json").read_text())
        assert summary["failed"].startswith(f"controller plugin '{name}'")
        assert not (tmp_path / "cmp" / name / "run.npz").exists()
    assert (tmp_path / "cmp" / "pid" / "run.npz").exists()
    # every run failed: the rows say so, exit 1
    both = _cli(bad, tmp_path, "compare", "--controllers", "broken,raises", *SHORT,
                "--out", "both")  # fmt: skip
    assert both.returncode == 1
    assert [line.split()[:2] for line in both.stdout.splitlines()[-2:]] == [
        ["broken", "failed:"], ["raises", "failed:"]]  # fmt: skip
    # none could even start: nothing to compare, the failure is the error (one line, exit 2)
    none = _cli(bad, tmp_path, "compare", "--controllers", "broken", *SHORT, "--out", "none")
    assert none.returncode == 2 and not (tmp_path / "none").exists()
    assert none.stderr.strip().splitlines() == [
        "fttpnn-pin compare: error: controller plugin 'broken' (badplug_missing:Nothing from "
        "badplug 0.1) failed to import: ModuleNotFoundError: No module named 'badplug_missing' "
        "(--debug shows its traceback)"
    ]


def test_compare_leaves_out_what_it_is_told(installed: dict[str, str], tmp_path: Path) -> None:
    done = _cli(installed, tmp_path, "compare", "--controllers=-ctc,-robust", *SHORT,
                "--out", "some")  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in (tmp_path / "some").iterdir() if p.is_dir()) == [
        "fttpnn", "ge_nn", "pid"]  # fmt: skip
    paper = _cli(installed, tmp_path, "compare", "--no-plugins", *SHORT, "--out", "paper")
    assert paper.returncode == 0, paper.stderr
    assert sorted(p.name for p in (tmp_path / "paper").iterdir() if p.is_dir()) == [
        "ctc", "fttpnn", "pid", "robust"]  # fmt: skip
    for args, line in [
        (("--controllers=-ctc,pid",), "--controllers '-ctc,pid' mixes names and -names"),
        (("--controllers=-mine",), "--controllers: '-mine' leaves out a controller that is not "
         "among the defaults here (fttpnn, pid, robust, ctc, ge_nn); name one of them"),
        (("--controllers=-fttpnn,-pid,-robust,-ctc", "--no-plugins"),
         "--controllers '-fttpnn,-pid,-robust,-ctc' leaves no controller to run"),
    ]:  # fmt: skip
        refused = _cli(installed, tmp_path, "compare", *args, *SHORT, "--out", "x")
        assert refused.returncode == 2
        (shown,) = refused.stderr.strip().splitlines()
        assert shown.startswith(f"fttpnn-pin compare: error: {line}"), shown
        assert not (tmp_path / "x").exists()

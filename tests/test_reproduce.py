"""``fttpnn-pin reproduce`` on shortened runs: files, report numbers, determinism, bad input."""

from __future__ import annotations

import contextlib
import io
import json
import re
from pathlib import Path
from typing import Any

import matplotlib.image as mpimg
import numpy as np
import pytest

from fttpnn_pin import paper as rep
from fttpnn_pin.cli import main
from fttpnn_pin.paper import compare_metrics, evaluate_claims
from fttpnn_pin.scenario import apply_overrides, paper_scenario
from fttpnn_pin.sim.metric_defs import label
from fttpnn_pin.study import BEGIN, END, Table, splice_generated, to_html, to_markdown
from fttpnn_pin.study.execute import RunSpec, execute
from fttpnn_pin.study.progress import RunProgress

DURATION = "0.3"
FIGURES = (
    "fig03_path.png",
    "fig04_x1.png",
    "fig05_x2.png",
    "fig06_estimates.png",
    "fig07_velocity.png",
    "fig08_torque.png",
    "fig09_errors.png",
    "fig10_eta.png",
    "fig11_T.png",
    "fig12_payload.png",
    "fig13_saturation.png",
    "fig14_faults.png",
    "fig15_arms.png",
)
PLAN = rep.paper_plan(paper_scenario())


def _reproduce(out: Path, jobs: int, *extra: str) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(
            ["reproduce", "--out", str(out), "--duration", DURATION, "--jobs", str(jobs), *extra]
        )
    return code, err.getvalue()


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str, Path, Path]:
    root = tmp_path_factory.mktemp("serial")
    docs = root / "reproduction.md"
    docs.write_text(f"# Doc\n\nhand-written\n\n{BEGIN}\nold tables\n{END}\n\ntail\n")
    code, err = _reproduce(root / "out", 1, "--figures", str(root / "figs"), "--docs", str(docs))
    assert code == 0, err
    return root / "out", err, root / "figs", docs


@pytest.fixture(scope="module")
def parallel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("parallel") / "out"
    code, err = _reproduce(out, 2)
    assert code == 0, err
    return out


def _summaries(out: Path) -> dict[str, dict[str, Any]]:
    return {
        s.name: json.loads((out / "runs" / s.name / "summary.json").read_text()) for s in PLAN.runs
    }


def _table(md: str, title: str) -> list[dict[str, str]]:
    """Rows of the Markdown table under heading ``title``, as header -> cell (unescaped)."""
    block = md.split(f"## {title}\n", 1)[1].lstrip("\n").split("\n\n", 1)[0]
    lines = [ln for ln in block.splitlines() if ln.startswith("|")]
    split = [
        [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", ln)[1:-1]] for ln in lines
    ]
    head = split[0]
    return [dict(zip(head, row, strict=True)) for row in split[2:]]


def test_every_run_and_figure_is_written(serial: tuple[Path, str, Path, Path]) -> None:
    out, _, figs, _ = serial
    for spec in PLAN.runs:
        summary = json.loads((out / "runs" / spec.name / "summary.json").read_text())
        assert summary["run"]["name"] == spec.name
        kept = spec.keep and not summary["diverged"]
        assert (out / "runs" / spec.name / "run.npz").is_file() == kept
    for name in FIGURES:
        path = out / name
        assert path.stat().st_size > 30_000, name
        pixels = mpimg.imread(path)[..., :3]
        assert pixels.std() > 0.05, f"{name} is (nearly) one colour"
        assert (figs / name).read_bytes() == path.read_bytes()
    html = (out / "report.html").read_text()
    assert html.count("<table>") == 6 and all(f'src="{n}"' in html for n in FIGURES)


def test_robustness_table_holds_the_summaries_numbers(
    serial: tuple[Path, str, Path, Path],
) -> None:
    out = serial[0]
    rows = _table((out / "report.md").read_text(), "Robustness: the method on a real arm")
    summaries = _summaries(out)
    assert len(rows) == len(PLAN.robustness)
    for case, row in zip(PLAN.robustness, rows, strict=True):
        s = summaries[case.run]
        assert (row["model"], row["controller"]) == (case.group, case.controller)
        if s["diverged"]:
            assert row["status"].startswith("diverged at t = ")
            continue
        assert float(row["saturated [%]"]) == pytest.approx(100 * s["saturated_fraction"], rel=1e-3)
        assert float(row[label("peak_torque_cmd")]) == pytest.approx(s["peak_torque_cmd"], rel=1e-3)
        assert float(row[label("peak_torque")]) == pytest.approx(s["peak_torque"], rel=1e-3)
        assert float(row["time outside funnel [s]"]) == pytest.approx(
            s["time_outside_funnel"], rel=1e-3, abs=1e-12
        )
    limited = [c for c in PLAN.robustness if c.group == "saturation"]
    for case in limited:
        s = summaries[case.run]
        if not s["diverged"]:
            assert s["peak_torque"] <= case.value


def test_whole_arm_table_holds_the_summaries_numbers(
    serial: tuple[Path, str, Path, Path],
) -> None:
    """Every joint of the UR5 (position and pose) and the Panda: the table is the summaries'."""
    out = serial[0]
    title = "Whole arms: every joint, redundancy and the pose task"
    rows = _table((out / "report.md").read_text(), title)
    summaries = _summaries(out)
    assert len(rows) == len(PLAN.whole_arms) == 12
    for case, row in zip(PLAN.whole_arms, rows, strict=True):
        s = summaries[case.run]
        assert (row["arm and task"], row["controller"]) == (case.arm, case.controller)
        if s["diverged"]:
            assert row["status"].startswith("diverged at t = ")
            continue
        assert float(row[label("peak_torque_cmd")]) == pytest.approx(s["peak_torque_cmd"], rel=1e-3)
        pose = "pose" in case.arm
        assert (row[label("max_rot_error_norm_after_T")] != "-") == (pose and s["duration"] > 1.0)
        assert (row["null drift [rad]"] != "-") == (not pose)


def test_replay_page_is_written_next_to_the_figures(serial: tuple[Path, str, Path, Path]) -> None:
    out = serial[0]
    assert (out / "replay_fttpnn.html").stat().st_size > 100_000
    assert "[replay_fttpnn.html](replay_fttpnn.html)" in (out / "report.md").read_text()


def test_metrics_table_holds_the_summaries_numbers(serial: tuple[Path, str, Path, Path]) -> None:
    out = serial[0]
    summaries = _summaries(out)
    rows = {r["run"]: r for r in _table((out / "report.md").read_text(), "Metrics of every run")}
    assert set(rows) == set(summaries)
    columns = {
        "settle [s]": "settling_time",
        label("rms_error"): "rms_error",
        "IAE [m s]": "iae",
        label("peak_torque"): "peak_torque",
        label("peak_torque_cmd"): "peak_torque_cmd",
        "violations": "funnel_violations",
    }
    checked = 0
    for name, s in summaries.items():
        row = rows[name]
        if s["diverged"]:
            assert row["status"].startswith(f"diverged at t = {s['diverged']['time']:.4g} s (")
            continue
        for header, key in columns.items():
            cell, value = row[header], s[key]
            if value is None:
                assert cell == "never"
            else:
                assert float(cell) == pytest.approx(value, rel=5e-4, abs=0), (name, header)
                checked += 1
        tau1 = s["rms_torque_per_joint"][0]
        assert float(row["RMS tau_1 [N m]"]) == pytest.approx(tau1, rel=5e-4)
        # the plan limits some runs' torque: the column is there for every row, 0 included
        saturated = 100 * s["saturated_fraction"]
        assert float(row["saturated [%]"]) == pytest.approx(saturated, rel=5e-4, abs=0)
    assert checked > 40


def test_convergence_table_holds_the_measured_q_difference(
    serial: tuple[Path, str, Path, Path],
) -> None:
    out = serial[0]
    rows = _table((out / "report.md").read_text(), "Convergence of the recorded trajectory")
    runs, summaries = out / "runs", _summaries(out)
    for controller in ("fttpnn", "pid"):
        row = next(
            r for r in rows if r["controller"] == controller and "substeps" in r["comparison"]
        )
        with (
            np.load(runs / controller / "run.npz") as a,
            np.load(runs / f"{controller}_substeps2" / "run.npz") as b,
        ):
            dq = float(np.abs(a["q"] - b["q"]).max())
        assert float(row["max|dq| [rad]"]) == pytest.approx(dq, rel=5e-4)
        change = max(
            compare_metrics(summaries[f"{controller}_substeps2"], summaries[controller]).values()
        )
        ok = dq < rep.DQ_LIMIT and change < rep.METRIC_LIMIT
        assert row["verdict"] == ("converged" if ok else "NOT converged")


def test_claims_table_is_the_claims_code_on_the_saved_summaries(
    serial: tuple[Path, str, Path, Path],
) -> None:
    out = serial[0]
    summaries = _summaries(out)
    claims = evaluate_claims(summaries, PLAN.eta_sweep, PLAN.T_sweep)
    continuous = evaluate_claims(
        PLAN.continuous_summaries(summaries), PLAN.eta_sweep_continuous, PLAN.T_sweep_continuous
    )
    rows = _table((out / "report.md").read_text(), "The paper's claims, as measured")
    assert [
        (r["claim"], r["measured (sampled, 20 kHz)"], r["verdict (sampled)"]) for r in rows
    ] == [(c.claim, c.measured, c.verdict) for c in claims]
    assert [(r["measured (continuous time)"], r["verdict (continuous)"]) for r in rows] == [
        (c.measured, c.verdict) for c in continuous
    ]
    # the two columns come from different runs
    assert [r["measured (sampled, 20 kHz)"] for r in rows] != [
        r["measured (continuous time)"] for r in rows
    ]


def test_docs_block_is_rewritten_between_the_markers(serial: tuple[Path, str, Path, Path]) -> None:
    text = serial[3].read_text()
    assert text.startswith("# Doc\n\nhand-written\n\n") and text.endswith(f"{END}\n\ntail\n")
    assert "old tables" not in text
    block = text.split(BEGIN)[1].split(END)[0]
    assert "### The paper's claims, as measured" in block and "### Metrics of every run" in block


def test_progress_lines_name_each_run_once_when_it_finishes(
    serial: tuple[Path, str, Path, Path],
) -> None:
    err, n = serial[1], len(PLAN.runs)
    lines = re.findall(r"^\[(\d+)/(\d+)\] (\S+): (0\.3 s simulated|diverged at t = )", err, re.M)
    assert sorted(name for *_, name, _ in lines) == sorted(s.name for s in PLAN.runs)
    assert [int(k) for k, *_ in lines] == list(range(1, n + 1))  # counted as they finish
    assert all(int(total) == n for _, total, *_ in lines)
    assert re.search(r"total wall time \d+\.\d s", err)
    assert "\r" not in err  # not a terminal: no progress bar


def _run_files(out: Path) -> list[Path]:
    """Every file under runs/ but the wall times (wall.json: how long a run took here)."""
    return sorted(
        p.relative_to(out)
        for p in (out / "runs").rglob("*")
        if p.is_file() and p.name != "wall.json"
    )


def test_jobs_do_not_change_any_file(serial: tuple[Path, str, Path, Path], parallel: Path) -> None:
    out = serial[0]
    files = _run_files(out)
    assert files == _run_files(parallel)
    kept = sum(spec.keep for spec in PLAN.runs)
    assert len(files) >= len(PLAN.runs) + kept - 2  # summaries, and the kept runs' arrays
    for rel in files:
        assert (out / rel).read_bytes() == (parallel / rel).read_bytes(), rel
    for name in FIGURES:
        assert (out / name).read_bytes() == (parallel / name).read_bytes(), name


def test_a_rerun_redoes_only_the_missing_and_damaged_runs(
    parallel: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The runs of an earlier out are taken (hard links), not rerun; a missing summary, a
    damaged one and a damaged run.npz are redone; a failure after the runs leaves the earlier
    out as it was, and the rerun after it runs nothing."""
    import shutil

    from fttpnn_pin.paper import reproduction

    out = tmp_path / "out"
    shutil.copytree(parallel, out)
    (out / "runs" / "pid" / "summary.json").unlink()
    (out / "runs" / "fttpnn_T2" / "summary.json").write_text('{"id": "trunc')
    (out / "runs" / "ctc" / "run.npz").write_bytes(b"not a zip")
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}

    def broken(*args: Any, **kwargs: Any) -> Any:
        raise RuntimeError("the figures broke")

    monkeypatch.setattr(reproduction, "_render", broken)
    err = io.StringIO()
    with pytest.raises(RuntimeError, match="the figures broke"), contextlib.redirect_stderr(err):
        main(["reproduce", "--out", str(out), "--duration", DURATION, "--jobs", "1"])
    n = len(PLAN.runs)
    # the damaged ones are not taken from the earlier out: they run (into the stage)
    assert f"{n} runs, {n - 3} finished earlier, 3 to run on this process\n" in err.getvalue()
    ran = re.findall(r"^\[\d+/\d+\] (\S+):", err.getvalue(), re.M)
    assert sorted(ran) == ["ctc", "fttpnn_T2", "pid"]
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    monkeypatch.undo()
    code, log = _reproduce(out, 1)
    assert code == 0, log
    assert f"reproduce: {n} runs, {n} finished earlier, 0 to run on this process" in log
    assert not list(tmp_path.glob(".*"))  # the stage became out
    assert _run_files(out) == _run_files(parallel)
    for rel in _run_files(out):
        assert (out / rel).read_bytes() == (parallel / rel).read_bytes(), rel
    for name in FIGURES:
        assert (out / name).read_bytes() == (parallel / name).read_bytes(), name


def test_a_diverging_run_is_recorded_not_raised(tmp_path: Path) -> None:
    base = paper_scenario()
    # Any torque exceeds a 1 N m guard: the run stops at the first step, deterministically.
    spec = RunSpec("boom", "pid", ("guard.max_torque=1.0", "timing.duration=0.01"), "tiny guard")
    (tmp_path / "boom").mkdir()
    (tmp_path / "boom" / "run.npz").write_text("stale")
    err = io.StringIO()
    out = execute(
        (spec,),
        {"boom": apply_overrides(base, list(spec.overrides))},
        tmp_path,
        1,
        RunProgress(1, err),
    )
    div = out["boom"]["diverged"]
    assert div["time"] == 0.0 and "guard.max_torque" in div["reason"]
    assert not (tmp_path / "boom" / "run.npz").exists()
    assert json.loads((tmp_path / "boom" / "summary.json").read_text()) == out["boom"]
    assert "[1/1] boom: diverged at t = 0 s (" in err.getvalue()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--jobs", "0"], "--jobs 0 must be >= 1"),
        (["--duration", "-1"], "--duration -1.0 must be a finite number > 0"),
        (["--out", "FILE"], "is a file, not a folder"),
        (["--docs", "FILE"], "--docs"),
    ],
)
def test_bad_input_exits_2_with_one_line(
    args: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    args = [str(a_file) if a == "FILE" else a for a in args]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "out")]
    assert main(["reproduce", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and err.startswith("fttpnn-pin reproduce: error:")
    assert not (tmp_path / "out" / "runs").exists()


def test_compare_metrics_counts_time_outside_not_samples() -> None:
    a = {
        "settling_time": None,
        "max_abs_error_after_T": 2e-3,
        "rms_error": 1.0,
        "rms_error_after_T": 0.0,
        "iae": 0.5,
        "peak_torque": 10.0,
        "funnel_violations": 200,
        "control_period": 5e-5,
        "peak_torque_per_joint": [10.0, 5.0],
        "rms_torque_per_joint": [1.0, 2.0],
    }
    b = {
        **a,
        "funnel_violations": 100,
        "control_period": 1e-4,
        "max_abs_error_after_T": 1e-3,
        "rms_error_after_T": 1e-4,
    }
    change = compare_metrics(a, b)
    assert change["time_outside"] == 0.0  # 200 x 0.05 ms = 100 x 0.1 ms
    assert change["settling_time"] == 0.0  # never settled in both
    assert change["max_abs_error_after_T"] == pytest.approx(1.0)
    assert change["rms_error_after_T"] == pytest.approx(1.0)
    assert change["peak_torque_j2"] == 0.0 and "funnel_violations" not in change
    assert compare_metrics({**a, "settling_time": 0.2}, a)["settling_time"] == float("inf")


def test_markdown_escapes_pipes_and_splice_needs_markers() -> None:
    table = Table("T", ("a|b", "c"), (("|e|", "1"),))
    md = to_markdown(table)
    assert "| a\\|b | c |" in md and "| \\|e\\| | 1 |" in md
    assert "<td>|e|</td>" in to_html(table)
    with pytest.raises(ValueError, match="BEGIN GENERATED"):
        splice_generated("no markers here", "x")
    assert splice_generated(f"a\n{BEGIN}\nold\n{END}\nb", "new") == f"a\n{BEGIN}\nnew\n{END}\nb"


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_on_a_terminal_is_one_bar_with_its_eta() -> None:
    stream = _Tty()
    progress = RunProgress(2, stream)
    progress("a", {"duration": 10.0, "diverged": None}, 1.25)
    progress("b", {"duration": 10.0, "diverged": {"time": 0.5, "reason": "r"}}, 0.5)
    progress.close()
    text = stream.getvalue()
    assert "2/2" in text and "\r" in text and ("run/s" in text or "s/run" in text)
    assert "[1/2] a:" not in text  # no log lines on a terminal
    assert progress.walls == {"a": 1.25, "b": 0.5}


def test_progress_in_a_log_says_each_fate() -> None:
    stream = io.StringIO()
    progress = RunProgress(3, stream, done=1)
    progress("a", {"duration": 10.0, "diverged": None, "failed": None}, 1.25)
    progress("b", {"diverged": None, "failed": "refused: x"}, None)
    assert stream.getvalue() == ("[2/3] a: 10 s simulated in 1.2 s\n[3/3] b: failed: refused: x\n")


def test_a_figure_s_runs_keep_the_transient_and_every_velocity_peak(tmp_path: Path) -> None:
    """The rows a figure is drawn from (paper.reproduction.drawn_together): every row up to
    1.2 T, the last, each bucket's joint-velocity extremes, the same rows for every run; the
    arrays a v2 file rebuilds are the full run's at those rows, to the bit."""
    from fttpnn_pin.paper.reproduction import DRAWN_BUCKETS, drawn_together
    from fttpnn_pin.sim import simulate
    from fttpnn_pin.sim.results import load_run

    base = paper_scenario()
    runs = {}
    for name in ("fttpnn", "pid"):
        scenario = apply_overrides(base, ["timing.duration=3.0"])
        simulate(scenario, name).save(tmp_path / name)
        runs[name] = load_run(tmp_path / name)
    cut = drawn_together(runs)
    rows = np.flatnonzero(np.isin(runs["fttpnn"].t, cut["fttpnn"].t))
    n = runs["fttpnn"].t.size
    assert np.array_equal(cut["pid"].t, cut["fttpnn"].t) and rows.size < n / 2
    head = int(np.floor(1.2 * base.funnel.T / base.timing.control_period)) + 2
    assert set(range(head)) <= set(rows) and rows[-1] == n - 1
    size = n // DRAWN_BUCKETS
    for run in runs.values():
        dq = run.dq[head : head + (n - head) // size * size].reshape(-1, size, run.dq.shape[1])
        starts = head + size * np.arange(dq.shape[0])
        for j in range(dq.shape[2]):
            assert set(starts + dq[:, :, j].argmax(axis=1)) <= set(rows)
            assert set(starts + dq[:, :, j].argmin(axis=1)) <= set(rows)
    for name, run in runs.items():
        for key in ("x", "dx", "e", "eps", "bound_hi", "tau"):
            assert np.array_equal(cut[name][key], run[key][rows], equal_nan=True), (name, key)


def test_the_longest_runs_go_first_and_none_is_lost() -> None:
    from fttpnn_pin.paper.reproduction import longest_first, paper_runs

    plan = rep.paper_plan(paper_scenario())
    runs = paper_runs(plan)
    order = longest_first(plan, runs)
    assert sorted(r.id for r in order) == sorted(r.id for r in runs)
    whole = {case.run for case in plan.whole_arms}
    assert whole and {r.id for r in order[: len(whole)]} == whole
    rest = [r.scenario.timing.steps * r.scenario.timing.plant_substeps for r in order[len(whole) :]]
    assert rest == sorted(rest, reverse=True) and len(set(rest)) > 1

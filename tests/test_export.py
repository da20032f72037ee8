"""``fttpnn-pin export`` and :func:`fttpnn_pin.sim.export_run` (issue 33): every array of a run,
stored and rebuilt, with its unit, as CSV or MAT; read back, each equals the run's to the bit.
Bad input: one line, exit 2, nothing written, in a fresh process.
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.io

from fttpnn_pin import load_run
from fttpnn_pin.control import REGISTRY, Measurement, register_controller
from fttpnn_pin.files import TEMP_SUFFIX
from fttpnn_pin.scenario.core import apply_overrides, paper_scenario
from fttpnn_pin.sim import ARRAY_UNITS, array_units, export_name, export_run
from fttpnn_pin.sim import export as export_module
from fttpnn_pin.sim.derive import ROW_ARRAYS, same_bits
from fttpnn_pin.sim.results import _MODEL_ARRAYS, Run
from fttpnn_pin.sim.run import simulate


class Falls:
    """No torque (the arm falls out of its funnel: eps is NaN there), with odd signals."""

    name = "falls_export"

    def __init__(self, params: dict[str, Any]) -> None:
        pass

    def start(self, setup: Any) -> None:
        self.n, self.k = setup.n, 0

    def torque(self, m: Measurement) -> np.ndarray:
        self.k += 1
        return np.zeros(self.n)

    def signals(self) -> dict[str, Any]:
        return {"count, mine": self.k, "grid": np.arange(6.0).reshape(2, 3) * self.k}


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Path]]:
    """Run files: FTTP-NN's (estimates, a 20 kHz grid) and a plugin's that falls."""
    root = tmp_path_factory.mktemp("runs")
    register_controller(Falls)
    try:
        short = apply_overrides(paper_scenario(), ["timing.duration=0.2"])
        fttpnn = simulate(short, "fttpnn")
        fttpnn.save(root / "fttpnn")
        falls = simulate(apply_overrides(paper_scenario(), ["timing.duration=0.5"]), Falls.name)
        falls.save(root / "falls")
        yield {"fttpnn": root / "fttpnn" / "run.npz", "falls": root / "falls" / "run.npz"}
    finally:
        REGISTRY.pop(Falls.name, None)


def _read_csv(path: Path) -> tuple[list[str], dict[str, list[str]]]:
    """The '#' lines, and each column's cells, of an exported CSV (the csv module alone)."""
    lines = path.read_text(encoding="utf-8").splitlines()
    comments = [line for line in lines if line.startswith("#")]
    table = list(csv.reader(line for line in lines if not line.startswith("#")))
    header, rows = table[0], table[1:]
    return comments, {name: [row[i] for row in rows] for i, name in enumerate(header)}


def test_the_unit_table_names_every_array_a_run_records() -> None:
    model_log = {f"{name}_{kind}" for name in _MODEL_ARRAYS for kind in ("true", "hat")}
    assert set(ARRAY_UNITS) == {*ROW_ARRAYS, "t_model", "nullspace_drift", *model_log}


@pytest.mark.parametrize("which", ["fttpnn", "falls"])
def test_csv_reads_back_to_the_bit(saved: dict[str, Path], which: str, tmp_path: Path) -> None:
    run = load_run(saved[which])
    assert set(run.derived) >= {"x", "xd", "e", "eps"}  # rebuilt on access, exported too
    out = export_run(run, tmp_path / "run.csv", "csv", source=str(saved[which]))
    comments, columns = _read_csv(out)
    units = array_units(run)
    assert "unknown" not in units.values()
    for name in run.arrays:
        assert f"# {export_name(name)} [{units[name]}] {np.shape(run[name])}" in comments
    rows = len(run.t)
    expected = set()
    for name in run.arrays:
        array = np.asarray(run[name])
        key = export_name(name)
        for index in np.ndindex(*array.shape[1:]):
            column = "_".join([key, *map(str, index)])
            expected.add(column)
            cells = columns[column]
            values = array[(slice(None), *index)]
            assert len(cells) == rows and all(c == "" for c in cells[len(values) :]), column
            back = np.array([float(c) for c in cells[: len(values)]])
            assert same_bits(back, values), column  # NaN, -0.0 and the last bit included
    assert set(columns) == expected
    if which == "falls":
        assert np.isnan(run.eps).any() and "signal_count__mine" in columns
        assert "signal_grid_1_2" in columns


@pytest.mark.parametrize("which", ["fttpnn", "falls"])
def test_mat_reads_back_to_the_bit(saved: dict[str, Path], which: str, tmp_path: Path) -> None:
    run = load_run(saved[which])
    export_run(run, tmp_path / "run.mat", "mat")
    mat = scipy.io.loadmat(tmp_path / "run.mat")
    units = array_units(run)
    for name in run.arrays:
        key = export_name(name)
        array = np.asarray(run[name])
        back = mat[key]
        assert back.shape == (array.shape if array.ndim > 1 else (array.size, 1)), name
        assert same_bits(back.reshape(array.shape), array), name
        assert str(mat["units"][key][0, 0][0]) == units[name]
    assert json.loads(str(mat["meta"][0])) == json.loads(json.dumps(run.meta))


def test_a_run_made_in_this_process_exports_its_arrays(tmp_path: Path) -> None:
    run = simulate(apply_overrides(paper_scenario(), ["timing.duration=0.01"]), "pid")
    _comments, columns = _read_csv(export_run(run, tmp_path / "pid.csv", "csv"))
    assert [float(c) for c in columns["e_1"]] == run.e[:, 1].tolist()


def test_a_failed_export_leaves_the_old_file_and_no_temporary(
    saved: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "run.csv"
    target.write_text("before\n")

    def broken(*args: Any) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(export_module, "_write_csv", broken)
    with pytest.raises(OSError, match="No space left"):
        export_run(load_run(saved["fttpnn"]), target, "csv")
    assert target.read_text() == "before\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]


def test_an_unknown_format_is_refused(saved: dict[str, Path], tmp_path: Path) -> None:
    with pytest.raises(Exception, match="export format 'xlsx': choose one of csv, mat"):
        export_run(load_run(saved["fttpnn"]), tmp_path / "x", "xlsx")


def _export(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    return subprocess.run([sys.executable, "-m", "fttpnn_pin", "export", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=120, env=env)  # fmt: skip


def test_export_writes_what_it_says(saved: dict[str, Path], tmp_path: Path) -> None:
    proc = _export(str(saved["fttpnn"].parent), "--mat", "out/run.mat", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    run = load_run(saved["fttpnn"])
    assert proc.stdout == (f"wrote out/run.mat ({len(run.arrays)} arrays, {len(run.t)} control "
                           "instants, mat)\n")  # fmt: skip
    assert same_bits(scipy.io.loadmat(tmp_path / "out" / "run.mat")["x"], run.x)


BAD: list[tuple[str, list[str], str]] = [
    ("missing run", ["missing.npz", "--csv", "a.csv"],
     "run file not found: missing.npz; give a run.npz written by `fttpnn-pin simulate`"),
    ("not a run", ["notes.txt", "--csv", "a.csv"],
     "notes.txt is not a readable run file (BadZipFile); re-run the simulation"),
    ("output is the input", ["RUN", "--csv", "RUN"],
     "--csv RUN is the run being exported (RUN); writing there would destroy it"),
    ("output is the summary", ["RUN", "--mat", "SUMMARY"],
     "--mat SUMMARY is the run's summary (SUMMARY); writing there would destroy it"),
    ("output is a folder", ["RUN", "--csv", "folder"],
     "--csv folder is a folder, not a regular file; fttpnn-pin replaces only a regular file"),
    ("unwritable", ["RUN", "--csv", "/proc/fttpnn.csv"],
     "cannot write --csv /proc/fttpnn.csv: /proc is not writable"),
    ("both", ["RUN", "--csv", "a.csv", "--mat", "a.mat"],
     "argument --mat: not allowed with argument --csv"),
    ("neither", ["RUN"], "one of the arguments --csv --mat is required"),
]  # fmt: skip


@pytest.mark.parametrize(("case", "args", "words"), BAD, ids=[c[0] for c in BAD])
def test_bad_input_is_one_line_exit_2_and_nothing_written(
    saved: dict[str, Path], tmp_path: Path, case: str, args: list[str], words: str
) -> None:
    run_file, summary = saved["fttpnn"], saved["fttpnn"].parent / "summary.json"
    summary.write_text("{}\n")
    (tmp_path / "folder").mkdir()
    (tmp_path / "notes.txt").write_text("not a run\n")
    before = {p: p.read_bytes() for p in (run_file, summary)}
    swap = {"RUN": str(run_file), "SUMMARY": str(summary)}
    proc = _export(*[swap.get(a, a) for a in args], cwd=tmp_path)
    for key, value in swap.items():
        words = words.replace(key, value)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == "" and proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith("fttpnn-pin export: error: ") and words in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder", "notes.txt"]
    assert not list((tmp_path / "folder").iterdir())
    assert {p: p.read_bytes() for p in before} == before
    assert not list(run_file.parent.glob(f"*{TEMP_SUFFIX}"))


def test_the_csv_header_says_how_to_read_it(saved: dict[str, Path], tmp_path: Path) -> None:
    run: Run = load_run(saved["fttpnn"])
    comments, columns = _read_csv(export_run(run, tmp_path / "r.csv", "csv", "R"))
    assert comments[0] == (f"# fttpnn-pin export of R: controller fttpnn, {len(run.t)} control "
                           f"instants (t), the model log's {len(run.t_model)} rows (t_model) in "
                           "the first rows of its columns")  # fmt: skip
    assert comments[1] == "# read: pandas.read_csv(path, comment='#', float_precision='round_trip')"
    assert math.isclose(float(columns["t"][-1]), 0.2)

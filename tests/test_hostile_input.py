"""Hostile but fair input: every class that once gave a traceback is one line and exit 2.

Each table is one class of input, run through the CLI in a fresh process as a user would
(tests/test_cli_errors.py's way): files nested thousands deep, arms of thousands of joints,
numbers whose step counts overflow, keys set under a top-level value, frames Pinocchio cannot
choose, damaged run files, gains absurd from the first step, references that overflow. A
hypothesis test then draws ``--set key=value`` from the scenario's real keys and junk values:
exit 0 or 2, never a traceback, nothing written outside the run's folder.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fttpnn_pin import ModelError, RunFileError, load_run, paper_urdf
from fttpnn_pin.model.urdf import pinocchio_refusals, robot_data_dir
from fttpnn_pin.scenario.core import SECTIONS
from fttpnn_pin.sim import results
from fttpnn_pin.values import MAX_DEPTH, check_depth

Build = Callable[[Path, Path], list[str]]
SHORT = ["--duration", "0.01"]


def _fttpnn_pin(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "fttpnn_pin", *args],
        cwd=cwd, capture_output=True, text=True, timeout=300,
    )  # fmt: skip


def _refused(tmp: Path, build: Build, words: str) -> None:
    """The command of ``build`` prints one line holding ``words`` and exits 2."""
    argv = build(tmp, tmp / "out")
    proc = _fttpnn_pin(*argv, cwd=tmp)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr[-2000:]
    assert lines[0].startswith(f"fttpnn-pin {argv[0]}: error: "), lines[0]
    assert words in lines[0], lines[0]
    assert not (tmp / "out").exists()


def _write(tmp: Path, name: str, text: str | bytes) -> str:
    path = tmp / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return str(path)


def _nested(depth: int, open_: str = "[", close: str = "]") -> str:
    return open_ * depth + close * depth


# 1. nesting: tomllib (and json) recurse; 10,000 deep exhausted the stack
DEPTH: list[tuple[str, Build, str]] = [
    ("scenario list 10,000 deep", lambda t, o: ["simulate", "--config", _write(t, "d.toml",
     f"x = {_nested(10_000)}\n"), *SHORT, "--out", str(o)], "d.toml nests tables or lists deeper"),
    ("scenario inline tables 10,000 deep", lambda t, o: ["simulate", "--config", _write(t,
     "i.toml", "x = " + "{a = " * 10_000 + "1" + "}" * 10_000 + "\n"), *SHORT, "--out", str(o)],
     "i.toml nests tables or lists deeper"),
    ("a key 20 deep, parseable", lambda t, o: ["simulate", "--config", _write(t, "k.toml",
     f"[fttpnn]\nK = {_nested(20)}\n"), *SHORT, "--out", str(o)],
     f"deeper than {MAX_DEPTH} levels (under fttpnn.K)"),
    ("--set value 5,000 deep", lambda t, o: ["simulate", *SHORT, "--set",
     f"fttpnn.K={_nested(5_000)}", "--out", str(o)], "--set fttpnn.K nests tables or lists"),
    ("study grid 10,000 deep", lambda t, o: ["study", _write(t, "s.toml", "[study]\nname = 's'\n"
     f"[grid]\n'fttpnn.K' = {_nested(10_000)}\n"), "--out", str(o)], "s.toml nests tables"),
]  # fmt: skip


def _chain(joints: int) -> str:
    body = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
        '<origin xyz="0.01 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-3" upper="3" effort="100" velocity="10"/></joint>'
        f'<link name="l{i}"><inertial><origin xyz="0.005 0 0"/><mass value="0.1"/>'
        '<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>\n'
        for i in range(1, joints + 1)
    )
    return f'<?xml version="1.0"?>\n<robot name="chain"><link name="l0"/>\n{body}</robot>\n'


# 2. arm size: 2,000 joints ran Pinocchio out of memory, 20,000 crashed its parser
SIZE: list[tuple[str, Build, str]] = [
    ("validate 2,000 joints", lambda t, o: ["validate", "--urdf", _write(t, "big.urdf",
     _chain(2000))], "big.urdf has 2,000 joints and 2,001 links; fttpnn-pin loads arms of at "
     "most 256 joints"),
    ("simulate 257 joints", lambda t, o: ["simulate", "--urdf", _write(t, "b.urdf", _chain(257)),
     *SHORT, "--out", str(o)], "b.urdf has 257 joints"),
]  # fmt: skip

# 3. step counts: ratios that overflow or exceed the engine's 32-bit counts
COUNTS: list[tuple[str, Build, str]] = [
    (f"{key}={value}", (lambda k, v, x: lambda t, o: ["simulate", *SHORT, "--set", f"{k}={v}",
     *x, "--out", str(o)])(key, value, extra), words)
    for key, value, extra, words in (
        ("timing.control_period", "1e-320", [], "timing.duration / timing.control_period = "
         "0.01 s / 9.99989e-321 s = more than 1.8e308 periods: expected at most 2,147,483,647"),
        ("timing.model_log_period", "1e308", [], "timing.model_log_period / "
         "timing.control_period = 1e+308 s / 5e-05 s"),
        ("timing.plant_substeps", "1000000000000", [], "timing.plant_substeps = 1000000000000: "
         "expected an integer in 1 .. 2,147,483,647"),
        ("payload.time", "1e6", ["--set", "payload.mass=1"], "payload.time / "
         "timing.control_period = 1e+06 s / 5e-05 s = 2e+10 periods"),
    )
] + [
    ("timing.duration=1e308", lambda t, o: ["simulate", "--set", "timing.duration=1e308", "--out",
     str(o)], "timing.duration / timing.control_period = 1e+308 s / 5e-05 s"),
]  # fmt: skip

# 4. a key under a top-level value (seed and name are values, not sections)
SCALAR_SECTIONS: list[tuple[str, Build, str]] = [
    (key, (lambda k: lambda t, o: ["simulate", *SHORT, "--set", f"{k}.x=1", "--out", str(o)])(key),
     f"override '{key}.x=1': {key} is a single value, not a section of keys; write {key}=VALUE")
    for key in ("seed", "name")
]  # fmt: skip

# 5. frames: a link and the tip offset's frame sharing a name
PAPER = paper_urdf().read_text()
FRAMES: list[tuple[str, Build, str]] = [
    ("offset frame name taken", lambda t, o: ["validate", "--urdf", _write(t, "o.urdf",
     PAPER.replace("</robot>", '<joint name="extra" type="fixed"><parent link="tip"/>'
     '<child link="tip_offset"/></joint><link name="tip_offset"/></robot>')), "--tip-offset",
     "0.1,0,0"], "o.urdf already has a frame 'tip_offset'"),
    ("unknown tip frame", lambda t, o: ["validate", "--tip-frame", "nope"], "has no frame 'nope'"),
]  # fmt: skip


def _run_file(tmp: Path, edit: Callable[[dict[str, np.ndarray], dict], None]) -> str:
    """A valid small run.npz with ``edit`` applied to its arrays and meta."""
    n = 6
    arrays = {k: np.zeros((n, 2)) for k in ("q", "dq", "tau", "x", "dx", "xd", "dxd", "e", "eps")}
    arrays.update(t=np.arange(n) * 1e-3, bound_lo=-np.ones((n, 2)), bound_hi=np.ones((n, 2)))
    meta: dict = {"controller": "pid", "control_period": 1e-3, "scenario": {"arm": {}},
                  "urdf": str(paper_urdf()), "gravity": [0.0, -9.8, 0.0]}  # fmt: skip
    edit(arrays, meta)
    path = tmp / "run.npz"
    np.savez(path, meta=np.array(json.dumps(meta)), **arrays)
    return str(path)


def _claimed(tmp: Path, name: str, shape: tuple[int, ...], zeros: int = 0) -> str:
    """A run file whose member ``name`` claims ``shape`` (followed by ``zeros`` bytes)."""
    good = Path(_run_file(tmp, lambda a, m: None))
    out = tmp / "claimed.npz"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for member in src.namelist():
            if member != f"{name}.npy":
                dst.writestr(member, src.read(member))
                continue
            with dst.open(member, "w", force_zip64=True) as fh:
                header = {"descr": "<f8", "fortran_order": False, "shape": shape}
                np.lib.format.write_array_header_1_0(fh, header)
                chunk = bytes(1 << 20)
                for _ in range(zeros >> 20):
                    fh.write(chunk)
    return str(out)


def _meta_scenario(edit: dict) -> Callable[[dict[str, np.ndarray], dict], None]:
    return lambda a, m: m["scenario"].update(edit)


# 6. run files: t backwards, strings for numbers, headers that claim too much
RUN_FILES: list[tuple[str, Build, str]] = [
    ("t backwards", lambda t, o: ["replay", _run_file(t, lambda a, m: a.update(t=a["t"][::-1]
     .copy())), "--html", str(o / "p.html")], "the run's t does not run forwards"),
    ("t not finite", lambda t, o: ["replay", _run_file(t, lambda a, m: a["t"].__setitem__(2,
     np.nan)), "--html", str(o / "p.html")], "the run's t holds values that are not finite"),
    ("meta gravity as text", lambda t, o: ["replay", _run_file(t, lambda a, m: m.update(
     gravity="abc")), "--html", str(o / "p.html")], "meta.gravity = 'abc' (a string)"),
    ("meta urdf as a number", lambda t, o: ["replay", _run_file(t, lambda a, m: m.update(urdf=5)),
     "--html", str(o / "p.html")], "meta.urdf = 5: expected a string"),
    ("meta funnel.T as text", lambda t, o: ["replay", _run_file(t, _meta_scenario(
     {"funnel": {"T": "1"}})), "--html", str(o / "p.html")], "meta.scenario.funnel.T = '1'"),
    ("meta 900 deep", lambda t, o: ["replay", _run_file(t, lambda a, m: m.update(x=json.loads(
     _nested(900)))), "--html", str(o / "p.html")], "its meta nests tables or lists deeper"),
    ("header claims 10^12 values", lambda t, o: ["replay", _claimed(t, "q", (10**12, 2)),
     "--html", str(o / "p.html")], "its arrays claim 1.49e+04 GiB"),
    ("a 64 MB array in a small file", lambda t, o: ["replay", _claimed(t, "q", (4 << 20, 2),
     64 << 20), "--html", str(o / "p.html")], "q has shape (4194304, 2), expected (6, n)"),
    ("text array", lambda t, o: ["replay", _run_file(t, lambda a, m: a.update(q=np.full((6, 2),
     "a"))), "--html", str(o / "p.html")], "the run's q holds <U1, not real numbers"),
]  # fmt: skip

# 7. a divergence at t = 0 with absurd gains: the hint names the gains, not the period
HINTS: list[tuple[str, Build, str]] = [
    ("fttpnn.K=1e308", lambda t, o: ["simulate", *SHORT, "--set", "fttpnn.K=1e308", "--out",
     str(o)], "so the period plays no part: fttpnn.K = 1e+308 is 3.33e+306x the default 30"),
    ("pid.kp=1e300", lambda t, o: ["simulate", "--controller", "pid", *SHORT, "--set",
     "pid.kp=1e300", "--out", str(o)], "pid.kp = 1e+300 is 2.22e+297x the default 450"),
]  # fmt: skip

# 8. the same family, found by trying
OTHERS: list[tuple[str, Build, str]] = [
    ("reference overflows", lambda t, o: ["simulate", *SHORT, "--set",
     "trajectory.angular_rate=1e308", "--out", str(o)], "the reference (x_d and its "
     "derivatives) is not finite at t = 0 s: trajectory.*"),
    ("funnel overflows", lambda t, o: ["simulate", *SHORT, "--set", "funnel.T=1e-320", "--out",
     str(o)], "the funnel (beta and its derivative) is not finite at t = 0 s: funnel.*"),
    ("nan in TOML", lambda t, o: ["simulate", "--config", _write(t, "n.toml",
     "[fttpnn]\nK = nan\n"), *SHORT, "--out", str(o)], "fttpnn.K = nan: expected a real number"),
    ("inf in TOML", lambda t, o: ["simulate", "--config", _write(t, "n.toml",
     "[timing]\nduration = inf\n"), "--out", str(o)], "timing.duration = inf"),
    ("int64 substeps in TOML", lambda t, o: ["simulate", "--config", _write(t, "b.toml",
     "[timing]\nplant_substeps = 9223372036854775807\n"), *SHORT, "--out", str(o)],
     "timing.plant_substeps = 9223372036854775807"),
    ("empty URDF", lambda t, o: ["validate", "--urdf", _write(t, "e.urdf", "")],
     "cannot parse URDF"),
    ("URDF is a directory", lambda t, o: ["validate", "--urdf", str(t)], "is a directory"),
    ("empty run file", lambda t, o: ["replay", _write(t, "e.npz", b""), "--html",
     str(o / "p.html")], "is not a readable run file"),
    ("huge node count", lambda t, o: ["simulate", *SHORT, "--set", "fttpnn.nodes=10001",
     "--out", str(o)], "fttpnn.nodes = 10001: expected an integer in 1 .. 10,000"),
    ("huge delay", lambda t, o: ["simulate", *SHORT, "--set",
     "sensor.delay=100000000000000000000", "--out", str(o)], "sensor.delay = 1000000000000"),
    ("huge encoder", lambda t, o: ["simulate", *SHORT, "--set",
     "sensor.counts_per_rev=4294967296", "--out", str(o)], "sensor.counts_per_rev = 4294967296"),
    ("config is a folder", lambda t, o: ["simulate", "--config", str(t), "--out", str(o)],
     "is a folder; give a TOML file"),
]  # fmt: skip

TABLES = {"depth": DEPTH, "size": SIZE, "counts": COUNTS, "scalar": SCALAR_SECTIONS,
          "frames": FRAMES, "run_files": RUN_FILES, "hints": HINTS, "others": OTHERS}  # fmt: skip


def _cases(table: list[tuple[str, Build, str]]) -> pytest.MarkDecorator:
    return pytest.mark.parametrize(
        ("build", "words"), [(b, w) for _, b, w in table], ids=[c[0] for c in table]
    )


@_cases(DEPTH)
def test_nesting_is_bounded(tmp_path: Path, build: Build, words: str) -> None:
    _refused(tmp_path, build, words)


@_cases(SIZE)
def test_arm_size_is_bounded(tmp_path: Path, build: Build, words: str) -> None:
    _refused(tmp_path, build, words)


@_cases(COUNTS)
def test_step_counts_are_checked(tmp_path: Path, build: Build, words: str) -> None:
    _refused(tmp_path, build, words)


@_cases(SCALAR_SECTIONS)
def test_a_top_level_value_is_no_section(tmp_path: Path, build: Build, words: str) -> None:
    _refused(tmp_path, build, words)


@_cases(FRAMES)
def test_frames_pinocchio_cannot_use(tmp_path: Path, build: Build, words: str) -> None:
    _refused(tmp_path, build, words)


@_cases(RUN_FILES)
def test_damaged_run_files(tmp_path: Path, build: Build, words: str) -> None:
    _refused(tmp_path, build, words)


@_cases(HINTS)
def test_first_step_divergence_blames_the_gains(tmp_path: Path, build: Build, words: str) -> None:
    _refused(tmp_path, build, words)


@_cases(OTHERS)
def test_the_rest_of_the_family(tmp_path: Path, build: Build, words: str) -> None:
    _refused(tmp_path, build, words)


def test_a_link_and_a_joint_sharing_the_tip_frames_name(tmp_path: Path) -> None:
    """The Unitree Z1's gripperStator: the link's frame is the tip (Pinocchio refused to pick)."""
    z1 = robot_data_dir() / "z1_description" / "urdf" / "z1.urdf"
    args = ["validate", "--urdf", str(z1), "--tip-frame", "gripperStator", "--joints",
            "joint1,joint2,joint3", "--params", "urdf", "--samples", "20", "--json"]  # fmt: skip
    proc = _fttpnn_pin(*args, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["tip_frame"] == "gripperStator"


def test_pinocchio_refusals_become_one_model_error() -> None:
    for raised in (
        ValueError("Several frames match\nsecond line"),
        RuntimeError("x"),
        IndexError(),
    ):
        with pytest.raises(ModelError) as caught, pinocchio_refusals(Path("arm.urdf")):
            raise raised
        assert str(caught.value).startswith("Pinocchio cannot use arm.urdf as an arm: ")
        assert "\n" not in str(caught.value)


def test_run_file_headers_are_checked_before_any_data_is_read(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    big = _claimed(tmp_path, "q", (4 << 20, 2), 64 << 20)

    def no_load(*args: object, **kwargs: object) -> None:
        raise AssertionError("np.load was called before the headers were checked")

    monkeypatch.setattr(results.np, "load", no_load)
    with pytest.raises(RunFileError, match=r"q has shape \(4194304, 2\)"):
        load_run(big)
    headers = results.read_npz_headers(Path(big))
    assert headers["q"].shape == (4 << 20, 2) and headers["t"].shape == (6,)
    assert headers["q"].nbytes == 64 << 20
    with pytest.raises(RunFileError, match=r"more than half the 0\.0312 GiB available"):
        results.check_headers(headers, memory=2**25)


@pytest.mark.parametrize("depth", [MAX_DEPTH - 1, MAX_DEPTH])
def test_check_depth_bound(depth: int) -> None:
    value: object = 1
    for _ in range(depth):
        value = [value]
    if depth < MAX_DEPTH:
        check_depth({"k": value}, "x")  # the table adds one level: depth MAX_DEPTH in all
    else:
        with pytest.raises(Exception, match=f"deeper than {MAX_DEPTH} levels"):
            check_depth({"k": value}, "x")


KEYS = sorted(
    {f"{s}.{f}" for s, cls in SECTIONS.items() for f in cls.__dataclass_fields__}
    | {"seed", "name", "seed.x", "fttpnn", "nosuch.key", "timing.", ".K", "a.b.c"}
)
JUNK = ["1e308", "-1e308", "1e-320", "nan", "inf", "-inf", "0", "-1", "99999999999999999999",
        "true", "'x'", '"\\u00e9"', "[]", "[1, 2, 3]", _nested(40), "{a = 1}", "", "=", "[",
        "1.5", "2", "'urdf'", "'continuous'"]  # fmt: skip


@settings(
    max_examples=12,
    deadline=None,
    database=None,  # nothing written outside the test's folder
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(st.lists(st.tuples(st.sampled_from(KEYS), st.sampled_from(JUNK)), min_size=1, max_size=3))
def test_random_overrides_never_give_a_traceback(
    tmp_path: Path, overrides: list[tuple[str, str]]
) -> None:
    # a folder per call: hypothesis replays a failing example, which must not find its own
    work = Path(tempfile.mkdtemp(prefix="w", dir=tmp_path))
    sets = [a for key, value in overrides for a in ("--set", f"{key}={value}")]
    proc = _fttpnn_pin("simulate", "--duration", "0.002", *sets, "--out", str(work / "out"),
                       cwd=work)  # fmt: skip
    assert proc.returncode in (0, 2), proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr
    if proc.returncode == 2:
        assert len(proc.stderr.splitlines()) == 1, proc.stderr
    assert {p.name for p in work.iterdir()} <= {"out"}

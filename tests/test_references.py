"""Reference kinds beyond the circle (issue 33): min_jerk, lissajous, waypoints, a pose's
moving orientation. Each against its closed form, its derivatives by central differences,
both engines alike, the run file's rebuild, the path check over the reference's whole length,
and bad keys refused in one line with exit 2 through a fresh process."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from fttpnn_pin.errors import ConfigError
from fttpnn_pin.scenario import apply_overrides, load_scenario, scenario_to_dict
from fttpnn_pin.scenario.trajectory import Trajectory, min_jerk_law
from fttpnn_pin.sim import load_run, simulate
from fttpnn_pin.sim.engine import select

SHORT = ["timing.duration=0.2"]
# each starts off the tip's start x0 = (1, 1): an initial error, as the paper's runs have (on
# the path, e(0) is a rounding's 1e-17 whose sign the two engines' kinematics may differ on,
# and FTTP-NN's switching term sign(eps) then parts them at the first step)
MIN_JERK = ['trajectory.kind="min_jerk"', "trajectory.start=[1.05,1.0]",
            "trajectory.goal=[1.25,1.1]", "trajectory.move_time=0.15"]  # fmt: skip
LISSAJOUS = ['trajectory.kind="lissajous"', "trajectory.centre=[1.0,1.0]",
             "trajectory.amplitudes=[0.1,0.05]", "trajectory.rates=[3.0,6.0]",
             "trajectory.phases=[0.5,0.0]"]  # fmt: skip
WAYPOINTS = ['trajectory.kind="waypoints"', "trajectory.times=[0.0,0.08,0.2]",
             "trajectory.points=[[1.04,1.0],[1.05,1.04],[1.1,1.0]]"]  # fmt: skip
KINDS = {"min_jerk": MIN_JERK, "lissajous": LISSAJOUS, "waypoints": WAYPOINTS}


def _kind(name: str, *more: str) -> object:
    return apply_overrides(load_scenario(None), [*SHORT, *KINDS[name], *more])


# --- closed forms ---------------------------------------------------------------------


def test_min_jerk_quintic_at_hand_points() -> None:
    """s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 worked by hand: s(1/2) = 10/8 - 15/16 + 6/32
    = 1/2, s(1/4) = 10/64 - 15/256 + 6/1024 = 0.103515625; ds/dt(1/2) = 30/16 / T,
    d2s/dt2(1/4) = 60 (1/4)(3/4)(1/2) / T^2 = 5.625 / T^2; held outside [0, T]."""
    T = 2.0
    traj = Trajectory(kind="min_jerk", start=(1.0, 2.0), goal=(3.0, -2.0), move_time=T)
    t = np.array([-1.0, 0.0, 0.25 * T, 0.5 * T, T, 5.0])
    x, dx, ddx = traj.evaluate(t)
    s = np.array([0.0, 0.0, 0.103515625, 0.5, 1.0, 1.0])
    d = np.array([2.0, -4.0])
    assert np.allclose(x, np.array([1.0, 2.0]) + s[:, None] * d, rtol=0, atol=1e-15)
    assert dx[3] == pytest.approx(30 / 16 / T * d, abs=1e-15)
    assert ddx[2] == pytest.approx(5.625 / T**2 * d, abs=1e-14)
    for row in (0, 1, 4, 5):  # at rest at both ends and outside
        assert np.all(dx[row] == 0) and np.all(ddx[row] == 0)


def test_lissajous_formula() -> None:
    traj = Trajectory(kind="lissajous", centre=(0.1, 0.2, 0.3), amplitudes=(0.3, 0.15),
                      rates=(2.0, 4.0), phases=(0.4, -0.1), u=(0.0, 1.0, 0.0),
                      v=(0.0, 0.0, 1.0))  # fmt: skip
    t = np.linspace(0, 4, 41)
    x, _, _ = traj.evaluate(t)
    assert np.allclose(x[:, 0], 0.1, rtol=0, atol=1e-15)
    assert np.allclose(x[:, 1], 0.2 + 0.3 * np.sin(2.0 * t + 0.4), rtol=0, atol=1e-15)
    assert np.allclose(x[:, 2], 0.3 + 0.15 * np.sin(4.0 * t - 0.1), rtol=0, atol=1e-15)
    assert traj.span(100.0) == pytest.approx(math.pi)  # the figure-eight's period 2 pi / 2


def test_waypoints_pass_through_the_knots_at_their_times() -> None:
    times = (0.5, 1.0, 1.7, 3.0)
    points = ((1.0, 1.0), (1.2, 0.9), (1.3, 1.2), (1.0, 1.1))
    traj = Trajectory(kind="waypoints", times=times, points=points)
    x, dx, ddx = traj.evaluate(np.array(times))
    assert np.allclose(x, np.array(points), rtol=0, atol=1e-14)
    for end in (0, -1):  # rest to rest: no velocity, no acceleration at the ends
        assert np.allclose(dx[end], 0, atol=1e-12) and np.allclose(ddx[end], 0, atol=1e-11)
    before, after = traj.evaluate(np.array([0.0, 4.0]))[0]
    assert np.array_equal(before, x[0]) and np.array_equal(after, x[-1])


def test_two_waypoints_are_the_min_jerk_move() -> None:
    """A quintic at rest at both ends through two points is the min-jerk move itself."""
    a = Trajectory(kind="waypoints", times=(0.0, 1.5), points=((1.0, 1.0), (1.2, 0.7)))
    b = Trajectory(kind="min_jerk", start=(1.0, 1.0), goal=(1.2, 0.7), move_time=1.5)
    t = np.linspace(-0.5, 2.0, 51)
    for u, v in zip(a.evaluate(t), b.evaluate(t), strict=True):
        assert np.allclose(u, v, rtol=0, atol=1e-13)


@pytest.mark.parametrize(
    "traj",
    [
        Trajectory(kind="min_jerk", start=(1.0, 1.0), goal=(1.3, 0.8), move_time=0.7),
        Trajectory(kind="lissajous", amplitudes=(0.4, 0.2), rates=(1.5, 3.0)),
        Trajectory(
            kind="waypoints",
            times=(0.0, 0.3, 0.5, 0.9),
            points=((1.0, 1.0), (1.1, 1.0), (1.1, 1.1), (1.0, 1.2)),
        ),
    ],
    ids=["min_jerk", "lissajous", "waypoints"],
)
def test_derivatives_by_central_differences(traj: Trajectory) -> None:
    """dx_d and ddx_d against (f(t + h) - f(t - h)) / 2h, h = 1e-5 s: the error is
    h^2 |f'''| / 6 ~ 1e-8 for these (|f'''| < 1e3) plus rounding 1e-16 / h = 1e-11, so
    1e-6 absolute holds with room and catches a wrong factor of any size."""
    t = np.linspace(0.01, 0.69, 69)  # inside the moves: their jerk jumps at the ends
    h = 1e-5
    _, dxd, ddxd = traj.evaluate(t)
    xp, dp, _ = traj.evaluate(t + h)
    xm, dm, _ = traj.evaluate(t - h)
    assert np.allclose(dxd, (xp - xm) / (2 * h), rtol=0, atol=1e-6)
    assert np.allclose(ddxd, (dp - dm) / (2 * h), rtol=0, atol=1e-6)
    assert np.abs(ddxd).max() > 0.1  # a reference that moves


def test_orientation_moves_on_the_log_map_with_the_quintic() -> None:
    """R_d(t) = exp3(s(t) w) R_s: at s = 1 the goal's rpy; omega_d = ds/dt w matches the
    finite difference of R_d (log3(R(t + h) R(t - h)^T) / 2h); at t = 0 the start itself."""
    traj = Trajectory(kind="min_jerk", start=(0.4, 0.0, 0.4), goal=(0.5, 0.1, 0.4),
                      move_time=1.0, orientation_goal_rpy=(0.3, -0.2, 1.0))  # fmt: skip
    r0 = np.array(pin.log3(pin.rpy.rpyToMatrix(0.1, 0.2, 0.3)))
    t = np.array([0.0, 0.3, 0.6, 1.0, 2.0])
    rot, omega, domega = traj.orientation(t, r0)
    assert np.array_equal(rot[0], r0)
    assert np.allclose(pin.rpy.matrixToRpy(pin.exp3(rot[3])), (0.3, -0.2, 1.0), atol=1e-12)
    h = 1e-6
    for k in (1, 2):
        rp = traj.orientation(np.array([t[k] + h]), r0)[0][0]
        rm = traj.orientation(np.array([t[k] - h]), r0)[0][0]
        fd = pin.log3(pin.exp3(rp) @ pin.exp3(rm).T) / (2 * h)
        assert np.allclose(omega[k], fd, rtol=0, atol=1e-7)
        op = traj.orientation(np.array([t[k] + h]), r0)[1][0]
        om = traj.orientation(np.array([t[k] - h]), r0)[1][0]
        assert np.allclose(domega[k], (op - om) / (2 * h), rtol=0, atol=1e-6)
    s, _, _ = min_jerk_law(t, 1.0)
    assert np.allclose(np.linalg.norm(omega, axis=1)[1:3], np.linalg.norm(omega[1]) /
                       min_jerk_law(t[1:2], 1.0)[1][0] * min_jerk_law(t[1:3], 1.0)[1])  # fmt: skip
    assert s[-1] == 1.0 and np.all(omega[-1] == 0)


# --- runs: both engines alike, the run file's rebuild ---------------------------------


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_sampled_engines_alike_and_rebuilt(kind: str, tmp_path: Path) -> None:
    scenario = _kind(kind)
    python = simulate(scenario, "fttpnn", engine="python")
    want = scenario.resolved_trajectory.evaluate(python.t)[0]
    assert np.array_equal(python.xd, want)
    if select("auto") is not None:
        compiled = simulate(scenario, "fttpnn", engine="compiled")
        assert np.array_equal(compiled.xd, python.xd)
        for name in ("q", "tau", "e"):
            a, b = getattr(compiled, name), getattr(python, name)
            assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max()), name
    back = load_run(python.save(tmp_path))
    for name in ("xd", "dxd", "e", "bound_lo"):
        assert np.array_equal(getattr(back, name), getattr(python, name)), name


def test_pose_orientation_goal_run_and_rebuild(tmp_path: Path) -> None:
    base = load_scenario("ur5_pose")
    scenario = apply_overrides(base, ["timing.duration=0.2", 'trajectory.kind="min_jerk"',
                                      "trajectory.goal=[0.47,-0.22,0.405]",
                                      "trajectory.move_time=0.15",
                                      "trajectory.orientation_rpy=[3.1258,0.2821,-0.8977]",
                                      "trajectory.orientation_goal_rpy=[3.1,0.3,-0.85]"],
                             )  # fmt: skip
    run = simulate(scenario, "fttpnn", engine="auto")
    end = pin.rpy.matrixToRpy(pin.exp3(run.xd[-1, 3:]))
    assert np.allclose(end, (3.1, 0.3, -0.85), atol=1e-12)
    assert np.abs(run.dxd[:, 3:]).max() > 0.1  # the orientation moves
    back = load_run(run.save(tmp_path))
    for name in ("xd", "dxd", "e"):
        assert np.array_equal(getattr(back, name), getattr(run, name)), name


def test_circle_section_written_as_before() -> None:
    """A circle's [trajectory] has no kind key and no other kind's keys: hashes unchanged."""
    plain = scenario_to_dict(load_scenario(None))["trajectory"]
    assert plain == {"centre": [1.0, 1.0], "radius": 0.5, "angular_rate": 0.5 * math.pi,
                     "phase": 0.0, "orientation_rpy": [], "check": True}  # fmt: skip
    written = scenario_to_dict(_kind("min_jerk"))["trajectory"]
    assert set(written) == {"kind", "start", "goal", "move_time", "orientation_rpy", "check"}


# --- refusals ---------------------------------------------------------------------------


def _cli(tmp: Path, *sets: str, config: str = "paper") -> subprocess.CompletedProcess[str]:
    args = [sys.executable, "-m", "fttpnn_pin", "simulate", "--config", config,
            "--out", str(tmp / "out")]  # fmt: skip
    for s in sets:
        args += ["--set", s]
    return subprocess.run(args, capture_output=True, text=True, timeout=120)


def _one_line(proc: subprocess.CompletedProcess[str], *words: str) -> str:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def test_reference_past_the_speed_limit_refused_naming_the_sample(tmp_path: Path) -> None:
    """A 0.3 m move in 4 ms turns the paper arm's joints past 80 % of its URDF's 100 rad/s:
    refused before the run, naming the first sample's time, the joint, speed and limit."""
    proc = _cli(tmp_path, *SHORT, 'trajectory.kind="min_jerk"', "trajectory.goal=[1.3,1.0]",
                "trajectory.move_time=0.004")  # fmt: skip
    line = _one_line(proc, "t = ", "joint '", "rad/s", "URDF velocity limit 100 rad/s",
                     "trajectory.move_time")  # fmt: skip
    assert not (tmp_path / "out").exists(), line


@pytest.mark.parametrize(
    ("sets", "words"),
    [
        (["trajectory.move_time=0"], ["trajectory.move_time", "> 0"]),
        (["trajectory.move_time=-1"], ["trajectory.move_time", "> 0"]),
        (["trajectory.goal=[1.0,1.0,1.0]"], ["trajectory.start", "3 numbers"]),
        (["trajectory.goal=[1.0]"], ["trajectory.goal", "2 or 3 numbers"]),
        (["trajectory.radius=0.3"], ["trajectory.radius", 'kind = "circle"', "min_jerk"]),
        (['trajectory.kind="spiral"'], ["trajectory.kind", "min_jerk, lissajous, waypoints"]),
    ],
    ids=[
        "move_time_zero",
        "move_time_negative",
        "goal_3d",
        "goal_short",
        "circle_key",
        "unknown_kind",
    ],
)
def test_bad_min_jerk_keys(tmp_path: Path, sets: list[str], words: list[str]) -> None:
    base = [s for s in MIN_JERK if s.split("=")[0] not in {x.split("=")[0] for x in sets}]
    if any(s.startswith("trajectory.kind") for s in sets):
        base = []
    _one_line(_cli(tmp_path, *SHORT, *base, *sets), *words)


def test_circle_keys_in_a_file_refused(tmp_path: Path) -> None:
    """A key of the circle written in another kind's table, at the circle's default value."""
    text = Path(load_scenario.__code__.co_filename).parent / "scenarios" / "paper.toml"
    body = text.read_text().replace(
        "[trajectory]", '[trajectory]\nkind = "min_jerk"\ngoal = [1.2, 1.0]\nmove_time = 0.1'
    )
    path = tmp_path / "s.toml"
    path.write_text(body)
    _one_line(_cli(tmp_path, "timing.duration=0.01", config=str(path)),
              "trajectory.centre", 'kind = "min_jerk"')  # fmt: skip


@pytest.mark.parametrize(
    ("csv_text", "words"),
    [
        (None, ["trajectory.file", "not found"]),
        ("t,x,y\n0,1,1\n0.1,1.1,oops\n", ["trajectory.file", "line 3", "not numbers"]),
        ("0,1,1\n0.1,1.1\n", ["trajectory.file", "line 2"]),
        ("0,1,1\n", ["trajectory.file", "at least 2"]),
    ],
    ids=["missing", "not_numbers", "short_row", "one_row"],
)
def test_bad_waypoint_files(tmp_path: Path, csv_text: str | None, words: list[str]) -> None:
    path = tmp_path / "w.csv"
    if csv_text is not None:
        path.write_text(csv_text)
    sets = ['trajectory.kind="waypoints"', f'trajectory.file="{path}"']
    _one_line(_cli(tmp_path, *SHORT, *sets), *words)


def test_unsorted_waypoint_times(tmp_path: Path) -> None:
    sets = ['trajectory.kind="waypoints"', "trajectory.times=[0.0,0.2,0.1]",
            "trajectory.points=[[1.0,1.0],[1.1,1.0],[1.2,1.0]]"]  # fmt: skip
    _one_line(_cli(tmp_path, *SHORT, *sets), "trajectory.times", "times[2]", "sort")


def test_waypoints_from_csv_equal_the_toml_ones(tmp_path: Path) -> None:
    path = tmp_path / "w.csv"
    path.write_text("t,x1,x2\n0.0,1.04,1.0\n0.08,1.05,1.04\n0.2,1.1,1.0\n")
    a = _kind("waypoints").resolved_trajectory
    b = Trajectory(kind="waypoints", file=str(path))
    assert b.file is None and b.times == a.times and b.points == a.points


def test_bad_keys_in_python() -> None:
    with pytest.raises(ConfigError, match=r"trajectory\.amplitudes"):
        Trajectory(kind="lissajous", amplitudes=(0.1,), rates=(1.0, 2.0))
    with pytest.raises(ConfigError, match=r"trajectory\.points"):
        Trajectory(kind="waypoints", times=(0.0, 1.0), points=((1.0, 1.0),))
    with pytest.raises(ConfigError, match='not a key of kind = "waypoints"'):
        Trajectory(kind="waypoints", times=(0.0, 1.0), points=((1, 1), (2, 2)), goal=(1, 1))


# --- continuous mode: the compiled reference of time --------------------------------------

CONTINUOUS = ["timing.duration=0.2", 'timing.mode="continuous"', "timing.control_period=1e-3"]


@pytest.mark.skipif(select("auto") is None, reason="compiled engine not installed")
@pytest.mark.parametrize("kind", sorted(KINDS))
def test_compiled_reference_of_time_equals_the_python_one(kind: str) -> None:
    """The engine's own evaluation at any t (the continuous loop's), off the grid and past
    both ends, against :meth:`Trajectory.evaluate`: 1e-15 of the reference's scale (the
    same formulas; Horner's rule on the same coefficients for waypoints)."""
    from fttpnn_pin.sim.engine import native_reference

    scenario = apply_overrides(load_scenario(None), [*CONTINUOUS, *KINDS[kind]])
    ref = native_reference(select("compiled"), scenario)
    t = np.linspace(-0.1, 0.35, 91) + 1e-4 * np.pi
    got = np.array([np.concatenate(ref.at(float(x))[:3]) for x in t])
    want = np.column_stack(scenario.resolved_trajectory.evaluate(t))
    assert np.abs(got - want).max() <= 1e-15 * np.abs(want).max()


@pytest.mark.skipif(select("auto") is None, reason="compiled engine not installed")
@pytest.mark.parametrize("kind", sorted(KINDS))
def test_continuous_engines_alike(kind: str, tmp_path: Path) -> None:
    """The compiled DOPRI5 against scipy's RK45 on the same laws (as
    tests/test_actuator_chain.py holds them: 1e-9 of the scale, the same evaluations), and
    the run file's x_d rebuilt to the bit."""
    scenario = apply_overrides(load_scenario(None), [*CONTINUOUS, *KINDS[kind]])
    a = simulate(scenario, "fttpnn", engine="python")
    b = simulate(scenario, "fttpnn", engine="compiled")
    assert a.meta["evaluations"] == b.meta["evaluations"]
    for key in ("q", "dq", "tau"):
        scale = float(np.abs(a[key]).max())
        assert float(np.abs(a[key] - b[key]).max()) <= 1e-9 * scale, key
    assert np.array_equal(b.xd, scenario.resolved_trajectory.evaluate(b.t)[0])
    back = load_run(b.save(tmp_path))
    assert np.array_equal(back.xd, b.xd) and np.array_equal(back.e, b.e)


@pytest.mark.parametrize("name", ["paper_min_jerk", "paper_figure8"])
def test_shipped_reference_scenarios_run(name: str) -> None:
    """The shipped scenarios of the new kinds: the paper's initial error (0.5, 0), then the
    move or the figure-eight, FTTP-NN inside its funnel for 0.3 s."""
    scenario = apply_overrides(load_scenario(name), ["timing.duration=0.3"])
    assert scenario.trajectory.kind in ("min_jerk", "lissajous")
    run = simulate(scenario, "fttpnn")
    assert np.allclose(run.e[0], (0.5, 0.0), atol=1e-9)
    assert np.all(run.e >= run.bound_lo) and np.all(run.e <= run.bound_hi)

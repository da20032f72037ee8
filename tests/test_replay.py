"""Tests of `fttpnn-pin replay`: the replay plan, the exported page's scene, bad input."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from replay_helpers import (
    PAPER_VISUALS,
    clip_track,
    double_pendulum_urdf,
    positions,
    scene_commands,
    synthetic_run,
)

from fttpnn_pin import apply_overrides, paper_scenario, simulate
from fttpnn_pin.cli import main
from fttpnn_pin.errors import ConfigError
from fttpnn_pin.sim.results import Run
from fttpnn_pin.viz.replay import plan as replay_plan
from fttpnn_pin.viz.replay import play as replay

ROOT = Path(__file__).resolve().parent.parent


# --- the plan and the exported scene -------------------------------------------------------


@pytest.mark.parametrize(
    ("fps", "speed", "frames", "end"),
    [(30, 1, 181, 6.0), (30, 2, 91, 3.0), (7, 1, 43, 6.0), (30, 0.5, 361, 12.0)],
)
def test_frames_span_the_run_at_fps_and_speed(
    paper_run: Run, fps: float, speed: float, frames: int, end: float
) -> None:
    plan = replay_plan.plan_replay(paper_run, fps=fps, speed=speed)
    assert plan.frames == frames
    assert plan.play_time[-1] == pytest.approx(end)
    assert plan.index[0] == 0 and plan.index[-1] == paper_run.t.size - 1
    shown = paper_run.t[plan.index]
    assert np.allclose(shown, plan.play_time * speed, atol=paper_run.control_period / 2 + 1e-12)


def test_camera_faces_the_paper_plane_with_y_up(paper_run: Run) -> None:
    plan = replay_plan.plan_replay(paper_run)
    rotated = plan.camera_rotation[:3, :3] @ np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    assert np.allclose(rotated, np.eye(3))  # x right, y up (against g), camera on +z
    assert 2.0 < plan.camera_distance < 10.0


def test_page_holds_arm_paths_funnel_and_animation(paper_page: Path, paper_run: Run) -> None:
    commands = scene_commands(paper_page.read_text())
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    assert {f"/meshcat/arm/visuals/{name}" for name in PAPER_VISUALS} <= objects
    assert {"/meshcat/desired", "/meshcat/funnel"} <= objects
    assert sum(p.startswith("/meshcat/trail/") for p in objects) == 100
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    assert anim["options"] == {"play": True, "repetitions": 1}
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    tip = clips["/meshcat/arm/visuals/tip_0"]
    position = next(t for t in tip["tracks"] if t["name"] == ".position")
    assert len(position["keys"]) == 181
    assert position["keys"][-1]["time"] / tip["fps"] == pytest.approx(6.0)
    # the animated tip sphere ends where the run's tip ends (paper arm: rows x, y; z = 0)
    end = np.array(position["keys"][-1]["value"])
    assert np.allclose(end[:2], paper_run.x[-1], atol=1e-9) and abs(end[2]) < 1e-9


def _world(run: Run, rows_values: np.ndarray) -> np.ndarray:
    """Workspace coordinates (K, m) placed in world (K, 3) coordinates (0 off the rows)."""
    out = np.zeros((len(rows_values), 3))
    out[:, list(run.meta["workspace_rows"])] = rows_values
    return out


def _page_content(run: Run, page: Path) -> None:
    """The page draws this run: desired path, the funnel box around each target, the trail."""
    commands = scene_commands(page.read_text())
    objects = {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}
    plan = replay_plan.plan_replay(run)
    # the desired path: x_d itself, every sample or an even stride of it (float32 on the page)
    desired = positions(objects["/meshcat/desired"])
    step = max(1, run.t.size // 2000)
    assert np.allclose(desired, _world(run, run.xd[::step]), atol=1e-6)
    # the funnel box: centred where (13) lets the tip be, xd - (lo + hi)/2, as wide as hi - lo
    frames = plan.index
    centre = run.xd[frames] - 0.5 * (run.bound_lo[frames] + run.bound_hi[frames])
    width = run.bound_hi[frames] - run.bound_lo[frames]
    assert np.allclose(clip_track(commands, "/meshcat/funnel", ".position"), _world(run, centre))
    scale = clip_track(commands, "/meshcat/funnel", ".scale")
    assert np.allclose(scale[:, list(run.meta["workspace_rows"])], width)
    # the trail: points of the run's own tip path, from x(0) to x(end), in order of time
    trail = sorted(p for p in objects if p.startswith("/meshcat/trail/"))
    points = np.vstack([positions(objects[p]) for p in trail])
    tip = _world(run, run.x)
    nearest = np.abs(points[:, None, :] - tip[None, :, :]).max(axis=2).min(axis=1)
    assert nearest.max() < 1e-6  # float32 on the page
    assert np.allclose(points[0], tip[0], atol=1e-6) and np.allclose(points[-1], tip[-1], atol=1e-6)


def test_page_draws_the_runs_path_funnel_and_trail(paper_page: Path, paper_run: Run) -> None:
    _page_content(paper_run, paper_page)


def test_page_content_check_catches_a_wrong_funnel(paper_run: Run, tmp_path: Path) -> None:
    shifted = Run({**paper_run.arrays, "bound_hi": paper_run.bound_hi * 1.5}, paper_run.meta)
    page = tmp_path / "p.html"
    replay.write_html_replay(shifted, page)
    with pytest.raises(AssertionError):
        _page_content(paper_run, page)


def test_a_three_joint_arm_replays_in_three_dimensions(
    spatial_3r_urdf: Path, tmp_path: Path
) -> None:
    run = synthetic_run(duration=2.0, urdf=spatial_3r_urdf, gravity=(0.0, 0.0, -9.81))
    assert run.x.shape[1] == 3 and run.q.shape[1] == 3
    page = tmp_path / "three.html"
    replay.write_html_replay(run, page)
    _page_content(run, page)
    commands = scene_commands(page.read_text())
    objects = {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}
    assert len(positions(objects["/meshcat/funnel"])) == 24  # a cube's 12 edges, not a square's 4
    assert np.ptp(run.x[:, 2]) > 0.05  # the tip really leaves a plane


def test_page_loads_nothing_from_outside_statically(paper_page: Path) -> None:
    html = paper_page.read_text()
    assert not re.search(r"<(script|link|img|iframe)\b[^>]*\b(src|href)\s*=", html, re.I)
    assert not re.search(r"@import|url\(\s*['\"]?(https?:)?//", html, re.I)
    # the scene script after meshcat's inlined bundle fetches only its own data: URLs
    commands = html[html.index("new MeshCat.Viewer(") :]
    assert commands.count("fetch(") == commands.count('fetch("data:application/octet-binary;')


def test_ten_second_run_page_size(tmp_path: Path) -> None:
    page = tmp_path / "ten.html"
    size = replay.write_html_replay(synthetic_run(duration=10.0), page)
    assert size == page.stat().st_size
    assert 0.9e6 < size < 2.0e6, size  # meshcat's inlined viewer is 0.85 MB of it
    assert [p.name for p in tmp_path.iterdir()] == ["ten.html"]


def test_double_pendulum_meshes_are_inlined(tmp_path: Path) -> None:
    run = synthetic_run(urdf=double_pendulum_urdf(), gravity=(0.0, 0.0, -9.81), amplitude=0.7)
    plan = replay_plan.plan_replay(run)
    assert plan.arm.rows == (1, 2)
    # meshcat's camera sits on the local z axis of "rotated" = default . Rx(90 deg), y up
    rotated = plan.camera_rotation[:3, :3] @ np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    assert np.allclose(rotated[:, 1], [0, 0, 1])  # up: against gravity
    assert np.allclose(rotated[:, 2], [1, 0, 0])  # looking down -x, at the y-z plane
    page = tmp_path / "dp.html"
    replay.write_html_replay(run, page)
    meshes = [
        c
        for c in scene_commands(page.read_text())
        if c["type"] == "set_object" and c["path"].startswith("/meshcat/arm/visuals/")
    ]
    assert len(meshes) == 3
    assert all(
        g["type"] == "_meshfile" and g["format"] == "stl"
        for c in meshes
        for g in c["object"]["geometries"]
    )


def test_failed_write_leaves_no_file(
    tmp_path: Path, paper_run: Run, monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken_replace(src: str, dst: str) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(replay.os, "replace", broken_replace)
    with pytest.raises(ConfigError, match="No space left"):
        replay.write_html_replay(paper_run, tmp_path / "out.html")
    assert list(tmp_path.iterdir()) == []


# --- bad input -----------------------------------------------------------------------------


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    code = main(["replay", *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("fttpnn-pin replay: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


def test_missing_and_corrupt_run_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert "run file not found" in run_cli(capsys, str(tmp_path / "nope.npz"))
    corrupt = tmp_path / "run.npz"
    corrupt.write_bytes(b"PK\x03\x04 definitely not a zip")
    err = run_cli(capsys, str(corrupt), "--html", str(tmp_path / "a.html"))
    assert "not a readable run file" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]


def test_run_whose_urdf_is_gone(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    urdf = tmp_path / "arm.urdf"
    shutil.copyfile(ROOT / "fttpnn_pin" / "data" / "planar_2r.urdf", urdf)
    run_file = synthetic_run(duration=1.0, urdf=urdf).save(tmp_path / "run")
    urdf.unlink()
    err = run_cli(capsys, str(run_file), "--html", str(tmp_path / "a.html"))
    assert "arm.urdf' is gone" in err
    assert not (tmp_path / "a.html").exists()
    assert "is gone" in run_cli(capsys, str(run_file), "--no-open")


@pytest.mark.parametrize("where", ["file.txt/deeper/out.html", "file.txt/out.html", "."])
def test_unwritable_html_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], where: str
) -> None:
    run_file = synthetic_run(duration=0.5).save(tmp_path / "run")
    (tmp_path / "file.txt").write_text("not a directory")
    before = sorted(tmp_path.rglob("*"))
    assert "--html" in run_cli(capsys, str(run_file), "--html", str(tmp_path / where))
    assert sorted(tmp_path.rglob("*")) == before


@pytest.mark.parametrize(
    "option",
    [
        ["--speed", "0"],
        ["--speed", "-1"],
        ["--speed", "nan"],
        ["--fps", "0"],
        ["--fps", "inf"],
        ["--hold", "-2"],
    ],
)
def test_bad_rates(tmp_path: Path, capsys: pytest.CaptureFixture[str], option: list[str]) -> None:
    run_file = synthetic_run(duration=0.5).save(tmp_path)
    err = run_cli(capsys, str(run_file), "--no-open", *option)
    assert option[0].lstrip("-") in err


def test_a_short_simulated_run_replays(tmp_path: Path) -> None:
    paper = apply_overrides(paper_scenario(), ["timing.duration=0.5"])
    run_file = simulate(paper, "fttpnn").save(tmp_path / "run")
    page = tmp_path / "real.html"
    assert main(["replay", str(run_file), "--html", str(page), "--speed", "0.5"]) == 0
    (anim,) = [c for c in scene_commands(page.read_text()) if c["type"] == "set_animation"]
    tip = next(a["clip"] for a in anim["animations"] if a["path"].endswith("/tip_0"))
    assert len(tip["tracks"][0]["keys"]) == 31  # 1 s of replay at 30 fps, both ends


def subset(run: Run, stop: int) -> Run:
    return Run({k: np.array(v[:stop]) for k, v in run.arrays.items()}, dict(run.meta))


def test_single_sample_run_is_one_frame(tmp_path: Path, paper_run: Run) -> None:
    plan = replay_plan.plan_replay(subset(paper_run, 1))
    assert plan.frames == 1 and plan.play_time.tolist() == [0.0]
    assert replay.write_html_replay(subset(paper_run, 1), tmp_path / "one.html") > 0


def test_diverged_run_replays_up_to_the_first_nan(
    tmp_path: Path, paper_run: Run, capsys: pytest.CaptureFixture[str]
) -> None:
    arrays = {k: np.array(v, dtype=float) for k, v in paper_run.arrays.items()}
    arrays["q"][3000:] = np.nan
    run_file = Run(arrays, dict(paper_run.meta)).save(tmp_path / "run")
    plan = replay_plan.plan_replay(Run(arrays, dict(paper_run.meta)))
    assert plan.truncated_at == pytest.approx(3.0)
    assert plan.play_time[-1] == pytest.approx(2.999) and np.all(np.isfinite(plan.q))
    assert main(["replay", str(run_file), "--html", str(tmp_path / "d.html")]) == 0
    assert "non-finite values from t = 3 s" in capsys.readouterr().err


def test_html_into_a_new_folder_creates_it(tmp_path: Path, capsys) -> None:
    run_file = synthetic_run(duration=0.5).save(tmp_path / "run")
    page = tmp_path / "new" / "dir" / "out.html"
    assert main(["replay", str(run_file), "--html", str(page)]) == 0
    assert page.is_file() and "wrote" in capsys.readouterr().out

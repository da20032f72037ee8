"""Every frame of the replay page poses the arm at the run's q of that frame's sample.

The page's animation is decoded (each visual's position and quaternion track) and every key
is checked against Pinocchio's forward kinematics of ``run.q`` at the sample the frame
shows: the one nearest the frame's run time, ``t0 + (key / fps) * speed`` (the module
docstring of :mod:`fttpnn_pin.viz.replay.plan`), found here from ``run.t`` alone. The tip is
then put together from the page alone (a visual on the tip's joint as the page places it,
times the model's fixed offset from that visual to the tip frame) and checked against the
run's recorded x at that sample. Before issue 22 only the frame count and the last pose were
checked: a page posing frame k with frame k+1's q passed every replay test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from replay_helpers import double_pendulum_urdf, scene_commands, synthetic_run

from fttpnn_pin import apply_overrides, paper_scenario, simulate
from fttpnn_pin.sim.results import Run
from fttpnn_pin.viz.replay import play as replay
from fttpnn_pin.viz.replay.plan import load_run_arm

_PREFIX = "/meshcat/arm/visuals/"


def page_poses(html: str) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Each animated visual of the page: (key times [frames], positions (K, 3) [m],
    rotations (K, 3, 3)), from its ``.position`` and ``.quaternion`` tracks."""
    (anim,) = [c for c in scene_commands(html) if c["type"] == "set_animation"]
    out = {}
    for item in anim["animations"]:
        if not item["path"].startswith(_PREFIX):
            continue
        tracks = {t["name"]: t["keys"] for t in item["clip"]["tracks"]}
        times = np.array([k["time"] for k in tracks[".position"]], dtype=float)
        assert times.tolist() == [k["time"] for k in tracks[".quaternion"]]
        position = np.array([k["value"] for k in tracks[".position"]], dtype=float)
        rotation = np.array([  # three.js quaternions are (x, y, z, w)
            pin.Quaternion(k["value"][3], *k["value"][:3]).normalized().matrix()
            for k in tracks[".quaternion"]
        ])  # fmt: skip
        out[item["path"].removeprefix(_PREFIX)] = (times / item["clip"]["fps"], position, rotation)
    return out


def shown_samples(t: np.ndarray, play_time: np.ndarray, speed: float) -> np.ndarray:
    """The sample nearest each frame's run time (the earlier one on a tie)."""
    target = t[0] + play_time * speed
    gaps = np.abs(t[None, :] - target[:, None])
    return np.argmin(gaps + 1e-12 * np.arange(t.size)[None, :] / t.size, axis=1)


def assert_frames_follow_the_run(run: Run, page: Path, speed: float) -> int:
    """Every key of every visual against FK of run.q at its sample; the tip against run.x.
    Returns the number of frames checked."""
    arm = load_run_arm(run)
    model, geoms = arm.model, arm.visual_model
    assert geoms is not None
    data, gdata = model.createData(), geoms.createData()
    poses = page_poses(page.read_text())
    names = [g.name for g in geoms.geometryObjects]
    assert poses and set(poses) <= set(names)
    (times, *_), *_ = poses.values()
    assert all(np.array_equal(p[0], times) for p in poses.values())
    samples = shown_samples(np.asarray(run.t, dtype=float), times, speed)
    assert samples[0] == 0 and samples[-1] == run.t.size - 1
    # a drawn visual on the tip frame's joint: the page's tip is its placement times this
    tip = model.frames[arm.tip_frame_id]
    carrier = next(
        n for n in poses if geoms.geometryObjects[names.index(n)].parentJoint == tip.parentJoint
    )
    carrier_id = names.index(carrier)
    carrier_to_tip = geoms.geometryObjects[carrier_id].placement.inverse() * tip.placement
    rows = list(arm.rows)
    for k, s in enumerate(samples):
        pin.forwardKinematics(model, data, run.q[s])
        pin.updateGeometryPlacements(model, data, geoms, gdata)
        for name, (_, position, rotation) in poses.items():
            expected = gdata.oMg[names.index(name)]
            assert np.allclose(position[k], expected.translation, atol=1e-9), (name, k, s)
            assert np.allclose(rotation[k], expected.rotation, atol=1e-9), (name, k, s)
        _, position, rotation = poses[carrier]
        page_tip = pin.SE3(rotation[k], position[k]) * carrier_to_tip
        assert np.allclose(page_tip.translation[rows], run.x[s, : len(rows)], atol=1e-9), (k, s)
    return len(samples)


@pytest.mark.parametrize(("fps", "speed"), [(30.0, 1.0), (7.0, 2.0)])
def test_every_frame_of_the_paper_arm_page(tmp_path: Path, fps: float, speed: float) -> None:
    run = synthetic_run(duration=6.0)
    page = tmp_path / "paper.html"
    replay.write_html_replay(run, page, fps=fps, speed=speed)
    frames = assert_frames_follow_the_run(run, page, speed)
    assert frames == int(6.0 / speed * fps) + 1


def test_every_frame_of_a_simulated_run(tmp_path: Path) -> None:
    """x recorded by the simulator, not made from q here."""
    run = simulate(apply_overrides(paper_scenario(), ["timing.duration=1.0"]), "fttpnn")
    page = tmp_path / "sim.html"
    replay.write_html_replay(run, page, speed=0.5)
    assert assert_frames_follow_the_run(run, page, 0.5) == 61


def test_every_frame_of_a_meshed_arm(tmp_path: Path) -> None:
    """The double pendulum: STL meshes, the world y-z plane."""
    run = synthetic_run(duration=2.0, urdf=double_pendulum_urdf(), gravity=(0.0, 0.0, -9.81))
    page = tmp_path / "dp.html"
    replay.write_html_replay(run, page)
    assert assert_frames_follow_the_run(run, page, 1.0) == 61


def test_the_check_sees_a_frame_posed_one_frame_late(tmp_path: Path, monkeypatch) -> None:
    """The mutant of issue 22 (frame k posed with frame k+1's q, the last one right) fails."""
    from fttpnn_pin.viz.replay import scene

    original = scene.make_animation

    def late(vis, viz, plan, fps):
        shifted = np.vstack([plan.q[1:], plan.q[-1:]])
        return original(vis, viz, type(plan)(**{**plan.__dict__, "q": shifted}), fps)

    monkeypatch.setattr(replay, "make_animation", late)
    run = synthetic_run(duration=2.0)
    page = tmp_path / "late.html"
    replay.write_html_replay(run, page)
    with pytest.raises(AssertionError):
        assert_frames_follow_the_run(run, page, 1.0)


def test_every_frame_of_the_live_replay(monkeypatch) -> None:
    """The live replay's frames, in the order it sends them, against FK of the run's q at
    each frame's sample: the placements Pinocchio's visualizer computed and sent."""
    run = synthetic_run(duration=2.0)
    sent: list[tuple[float, list[pin.SE3]]] = []
    original = replay.show_frame

    def recording(vis, viz, plan, k):
        original(vis, viz, plan, k)
        sent.append((float(plan.play_time[k]), [pin.SE3(m) for m in viz.visual_data.oMg]))

    monkeypatch.setattr(replay, "show_frame", recording)
    replay.play_live(run, speed=4.0, fps=30.0, echo=lambda line: None)
    arm = load_run_arm(run)
    model, geoms = arm.model, arm.visual_model
    assert geoms is not None
    data, gdata = model.createData(), geoms.createData()
    times = np.array([t for t, _ in sent])
    samples = shown_samples(np.asarray(run.t, dtype=float), times, 4.0)
    assert len(sent) == 16 and np.all(np.diff(times) > 0) and samples[-1] == run.t.size - 1
    for (_, placements), s in zip(sent, samples, strict=True):
        pin.forwardKinematics(model, data, run.q[s])
        pin.updateGeometryPlacements(model, data, geoms, gdata)
        for got, expected in zip(placements, gdata.oMg, strict=True):
            assert np.allclose(got.homogeneous, expected.homogeneous, atol=1e-9), s

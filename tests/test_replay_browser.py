"""The HTML replay rendered in headless Chromium: the arm is drawn, moves, loads nothing."""

from __future__ import annotations

import os
from pathlib import Path

import meshcat
import numpy as np
import pytest
from browser import (
    CHROMIUM,
    BlankPageError,
    arm_mask,
    assert_drawn,
    foreground_mask,
    load_png,
    page_requests,
    regenerate_docs_screenshot,
    render,
    render_until,
    trail_mask,
)
from replay_helpers import double_pendulum_urdf, synthetic_run

from fttpnn_pin.sim.results import Run
from fttpnn_pin.viz.replay import plan as replay_plan
from fttpnn_pin.viz.replay import play as replay
from fttpnn_pin.viz.replay import scene

browser = pytest.mark.browser
# CI sets FTTPNN_REQUIRE_BROWSER=1 (and installs chromium): there a missing browser fails
# the tests instead of skipping them.
needs_chromium = pytest.mark.skipif(
    not CHROMIUM.exists() and not os.environ.get("FTTPNN_REQUIRE_BROWSER"),
    reason="no /usr/bin/chromium",
)


# --- in a real browser ---------------------------------------------------------------------


def moved_pixels(a: np.ndarray, b: np.ndarray) -> int:
    """Pixels of the arm (in either shot) whose colour changed between the shots."""
    region = arm_mask(a) | arm_mask(b)
    return int((np.abs(a - b).max(axis=2) > 0.15)[region].sum())


@browser
@needs_chromium
def test_page_plays_the_arm_offline(paper_page: Path, tmp_path: Path) -> None:
    early = render(paper_page, tmp_path / "early.png", 1500, net_log=tmp_path / "net.json")
    late = render(paper_page, tmp_path / "late.png", 4500)
    assert page_requests(tmp_path / "net.json") == []
    for shot in (early, late):
        assert_drawn(arm_mask(shot))
    moved = moved_pixels(early, late)
    assert moved > 0.3 * min(arm_mask(early).sum(), arm_mask(late).sum()), moved
    # the trail grows: more of its purple late than early (all the foreground need not:
    # 10,546 pixels at 0.5 s, 10,074 at 1.5 s; the trail's 42, 83, 150, 249 at 0.5-4.5 s)
    assert trail_mask(late).sum() > trail_mask(early).sum()


@browser
@needs_chromium
def test_blank_pages_are_caught(tmp_path: Path, paper_run: Run) -> None:
    empty = meshcat.Visualizer(window=scene.StaticWindow())
    for node in ("/Grid", "/Axes"):
        empty[node].set_property("visible", False)
    for key in ("top_color", "bottom_color"):
        empty["/Background"].set_property(key, list(scene.BACKGROUND_RGB))
    (tmp_path / "empty.html").write_text(empty.static_html())
    with pytest.raises(BlankPageError):
        assert_drawn(foreground_mask(render(tmp_path / "empty.html", tmp_path / "e.png", 1500)))
    # the same replay with the arm deleted: paths still drawn, arm check fails
    plan = replay_plan.plan_replay(paper_run)
    vis = meshcat.Visualizer(window=scene.StaticWindow())
    viz = scene.build_scene(vis, plan)
    vis.set_animation(scene.make_animation(vis, viz, plan, 30.0))
    vis["arm"].delete()
    (tmp_path / "armless.html").write_text(vis.static_html())
    shot = render(tmp_path / "armless.html", tmp_path / "a.png", 1500)
    assert_drawn(foreground_mask(shot), min_fraction=0.001, what="the paths")
    with pytest.raises(BlankPageError):
        assert_drawn(arm_mask(shot))


@browser
@needs_chromium
def test_network_detector_sees_external_loads(tmp_path: Path) -> None:
    page = tmp_path / "ext.html"
    page.write_text(
        '<html><head><script src="https://cdn.example.com/x.js"></script></head>'
        '<body><img src="http://example.org/i.png"></body></html>'
    )
    render(page, tmp_path / "x.png", 500, net_log=tmp_path / "net.json")
    assert sorted(page_requests(tmp_path / "net.json")) == [
        "http://example.org/i.png",
        "https://cdn.example.com/x.js",
    ]


@browser
@needs_chromium
def test_double_pendulum_page_draws_and_moves(tmp_path: Path) -> None:
    run = synthetic_run(urdf=double_pendulum_urdf(), gravity=(0.0, 0.0, -9.81), amplitude=0.7)
    page = tmp_path / "dp.html"
    replay.write_html_replay(run, page)
    # 1.5 s apart: the sweep's joints (periods 6 s and 3 s) never repeat their pose across
    # 1.5 s, whatever the delay before the animation starts; 3 s apart they do (t = 0 and 3)
    early = render(page, tmp_path / "early.png", 1500)
    late = render(page, tmp_path / "late.png", 3000)
    for shot in (early, late):
        assert_drawn(foreground_mask(shot), min_fraction=0.01, what="the meshes")
    # the links themselves must move: the funnel box and the trail change with time alone
    # (they changed 0.996 % of the frame when the links stood still)
    links = [_warm_grey(shot) for shot in (early, late)]
    moved = (links[0] ^ links[1]).mean() / max(links[0].mean(), links[1].mean())
    assert moved > 0.3, moved  # measured: 1.2-1.6 across 1.5 s, 0.70 across 70 ms


def _warm_grey(image: np.ndarray) -> np.ndarray:
    """Pixels of the double pendulum's links (its meshes' warm grey, shaded), not the
    funnel box's neutral grey, the green path or the purple trail."""
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    return (np.abs(r - g) < 0.06) & (r > 0.35) & (r < 0.7) & (r - b > 0.04) & (r - b < 0.2)


@browser
@needs_chromium
def test_a_page_with_shared_meshes_draws_every_link(tmp_path: Path) -> None:
    """The ASR arm reuses one Collada file three times: embedded once, drawn three times."""
    from fttpnn_pin.model import robot_data_dir

    urdf = robot_data_dir() / "asr_twodof_description" / "urdf" / "TwoDofs.urdf"
    page = tmp_path / "asr.html"
    replay.write_html_replay(synthetic_run(duration=2.0, period=0.01, urdf=urdf), page)
    assert "var fttpnnMeshes = " in page.read_text()

    def drawn(shot: np.ndarray) -> bool:
        return bool(foreground_mask(shot).mean() >= 0.02)

    # real time: Chromium's virtual time hangs at random under a page of this size
    shot = render_until(page, tmp_path / "asr.png", drawn, net_log=tmp_path / "net.json")
    assert page_requests(tmp_path / "net.json") == []
    assert_drawn(foreground_mask(shot), min_fraction=0.02, what="the meshes")


@browser
@needs_chromium
def test_live_page_shows_the_arm(tmp_path: Path) -> None:
    shots: list[np.ndarray] = []

    def drawn(shot: np.ndarray) -> bool:
        return bool(arm_mask(shot).mean() >= 0.004)

    def screenshot(vis: meshcat.Visualizer) -> None:  # the server is still up here
        shots.append(render_until(vis.url(), tmp_path / "live.png", drawn))

    run = synthetic_run(duration=1.0)
    replay.play_live(run, speed=4.0, echo=lambda line: None, before_stop=screenshot)
    (shot,) = shots
    assert_drawn(arm_mask(shot))
    assert_drawn(foreground_mask(shot) & ~arm_mask(shot), min_fraction=0.001, what="the paths")


@browser
@needs_chromium
def test_docs_screenshot_is_rendered_fresh_and_shows_the_arm(tmp_path: Path) -> None:
    # what docs/figures/replay_screenshot.png is regenerated from, rendered now
    out = regenerate_docs_screenshot(tmp_path / "replay_screenshot.png")
    assert_drawn(arm_mask(load_png(out)))

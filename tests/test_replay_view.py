"""The replay's camera and the path plot show the task from the same side (issue 22).

The plot of x_2 against x_1 (``path.png``, ``Run.plot("path")``) and the replay's camera both
take :func:`fttpnn_pin.model.task_view`. Checked here without that function: a plane seen
head-on by a perspective camera is a similarity of the plane (a scale, a shift, no turn, no
mirror), and so is a plot with equal aspect; the camera's projection of points of the plane,
composed from the plan's matrices as meshcat composes them, must be the plot's display
coordinates up to a positive scale and a shift. The old camera (looking at a plane from the
side of the axis missing from its rows, up against gravity) drew the SO-101's x-z slice
mirrored: base right of the circle on the page, left of it in the plot.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from browser import CHROMIUM, render
from matplotlib.backends.backend_agg import FigureCanvasAgg
from replay_helpers import double_pendulum_urdf, synthetic_run
from scipy import ndimage

from fttpnn_pin.model import robot_data_dir
from fttpnn_pin.sim.results import Run
from fttpnn_pin.viz.any_arm import plot_path_3d
from fttpnn_pin.viz.replay import plan as replay_plan
from fttpnn_pin.viz.replay import play as replay
from fttpnn_pin.viz.replay.plan import ReplayPlan
from fttpnn_pin.viz.run_plot import plot_run

needs_chromium = pytest.mark.skipif(
    not CHROMIUM.exists() and not os.environ.get("FTTPNN_REQUIRE_BROWSER"),
    reason="no /usr/bin/chromium",
)
_ROTATED = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # meshcat's "rotated": Rx(+90 deg)
_FOV_DEG = 75.0  # meshcat's default PerspectiveCamera (vertical field of view)
XZ_EDITS = (  # the paper's arm stood up in the world x-z plane, its base plate facing -y
    ('<link name="base">', '<origin xyz="0 0 -0.06" rpy="0 0 0"/>',
     '<origin xyz="0 0.06 0" rpy="1.5707963267948966 0 0"/>'),
    ('<joint name="joint1"', '<origin xyz="0 0 0" rpy="0 0 0"/>',
     '<origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>'),
)  # fmt: skip


def screen(plan: ReplayPlan, points: np.ndarray) -> np.ndarray:
    """World points (N, 3) [m] on meshcat's screen: (N, 2), x right, y up, in units of the
    screen's half height (so [-4/3, 4/3] x [-1, 1] is the window).

    As the viewer composes the page: the scene under ``/meshcat`` shifted by -center, the
    camera at (0, 0, distance) of ``/Cameras/default/rotated`` (that node is Rx(+90 deg) of
    ``/Cameras/default``, whose transform is the plan's), looking down its local -z, y up.
    """
    rotation = plan.camera_rotation[:3, :3] @ _ROTATED
    eye = rotation @ np.array([0.0, 0.0, plan.camera_distance])
    local = (points - plan.center - eye) @ rotation  # rows: R^T (p - eye)
    depth = -local[:, 2]
    assert np.all(depth > 0), "every point in front of the camera"
    tan = np.tan(np.radians(_FOV_DEG) / 2)
    return np.column_stack([local[:, 0], local[:, 1]]) / (depth * tan)[:, None]


def plot_display(run: Run, points: np.ndarray) -> np.ndarray:
    """Plane points (N, 2) in the path plot's data coordinates -> display pixels, y up."""
    fig = plot_run(run, "path")
    FigureCanvasAgg(fig).draw()  # aspect="equal" is applied on drawing
    return fig.axes[0].transData.transform(points)


def base_in_plane(plan: ReplayPlan) -> np.ndarray:
    """The arm's base (the root joint's origin) in world coordinates, moved into the plane
    the replay draws in (its off-plane coordinate: the tip's at the first frame)."""
    model = plan.arm.model
    data = model.createData()
    pin.forwardKinematics(model, data, plan.q[0])
    base = data.oMi[1].translation.copy()
    off = [k for k in range(3) if k not in plan.arm.rows]
    base[off] = plan.tip[0, off]
    return base


def similarity(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Best b ~ s a + t (s a scalar, t a shift): (s, worst residual over b's spread)."""
    da, db = a - a.mean(axis=0), b - b.mean(axis=0)
    s = float(np.sum(da * db) / np.sum(da * da))
    return s, float(np.abs(db - s * da).max() / np.abs(db).max())


def assert_plot_and_camera_agree(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """The camera shows the plane as the plot does; returns (plot, page) coordinates of the
    base and the circle's centre, in the plot's and the page's own units."""
    plan = replay_plan.plan_replay(run)
    rows = list(plan.arm.rows)
    base = base_in_plane(plan)
    centre = plan.desired.mean(axis=0)
    world = np.vstack([base, centre, plan.desired[::25], plan.tip[::250]])
    page = screen(plan, world)
    plot = plot_display(run, world[:, rows])
    scale, residual = similarity(plot, page)
    assert scale > 0 and residual < 1e-6, (scale, residual)  # no mirror, no turn
    return plot[:2], page[:2]


@pytest.fixture
def xz_paper_run(paper_variant) -> Run:
    return synthetic_run(urdf=paper_variant(*XZ_EDITS, name="xz"), gravity=(0.0, 0.0, -9.81))


def test_an_x_z_arm_is_seen_from_the_plots_side(xz_paper_run: Run) -> None:
    assert xz_paper_run.meta["workspace_rows"] == [0, 2]
    plot, page = assert_plot_and_camera_agree(xz_paper_run)
    (base, centre), (base_page, centre_page) = plot, page
    assert base[0] < centre[0] and base_page[0] < centre_page[0]  # base left of the circle


@pytest.mark.parametrize("arm", ["paper", "so101-slice", "double-pendulum"])
def test_planar_replays_are_seen_from_the_plots_side(arm: str) -> None:
    if arm == "paper":
        run = synthetic_run(duration=2.0)
    elif arm == "so101-slice":
        urdf = robot_data_dir() / "so_arm_description" / "urdf" / "so101.urdf"
        run = synthetic_run(duration=2.0, period=0.01, urdf=urdf, gravity=(0.0, 0.0, -9.81),
                            joints=("shoulder_lift", "elbow_flex"), amplitude=0.5)  # fmt: skip
        assert run.meta["workspace_rows"] == [0, 2]
    else:
        run = synthetic_run(duration=2.0, urdf=double_pendulum_urdf(), gravity=(0, 0, -9.81))
        assert run.meta["workspace_rows"] == [1, 2]
    assert_plot_and_camera_agree(run)


def test_the_check_sees_a_mirrored_camera(xz_paper_run: Run) -> None:
    """The camera before issue 22 (from +y for an x-z plane) fails the comparison."""
    plan = replay_plan.plan_replay(xz_paper_run)
    before = np.eye(4)  # screen right = up x back = z x y = -x, up z, back +y
    before[:3, :3] = np.column_stack([[-1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]]) @ _ROTATED.T
    flipped = dataclasses.replace(plan, camera_rotation=before)
    world = np.vstack([plan.desired[::25], plan.tip[::250]])
    scale, residual = similarity(
        plot_display(xz_paper_run, world[:, [0, 2]]), screen(flipped, world)
    )
    assert not (scale > 0 and residual < 1e-6)


def test_a_three_d_plot_is_turned_as_the_camera(spatial_3r_urdf: Path) -> None:
    """Small steps along world x, y, z from the view's centre go the same ways on screen in
    the 3-D path plot as in the replay (equal aspect in both)."""
    run = synthetic_run(duration=2.0, urdf=spatial_3r_urdf, gravity=(0.0, 0.0, -9.81))
    plan = replay_plan.plan_replay(run)
    step = 1e-4 * np.eye(3)
    page = screen(plan, plan.center + step) - screen(plan, plan.center[None, :])
    fig = plot_path_3d({run.controller: run})
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    middle = np.array(
        [np.mean(ax.get_xlim3d()), np.mean(ax.get_ylim3d()), np.mean(ax.get_zlim3d())]
    )
    from mpl_toolkits.mplot3d import proj3d

    def project(p: np.ndarray) -> np.ndarray:
        x, y, _ = proj3d.proj_transform(*p.T, ax.get_proj())
        return np.column_stack([x, y])

    plot = project(middle + step) - project(middle[None, :])
    cosines = (
        np.sum(plot * page, axis=1) / np.linalg.norm(plot, axis=1) / np.linalg.norm(page, axis=1)
    )
    assert np.all(cosines > np.cos(np.radians(3))), cosines


# --- in a real browser ---------------------------------------------------------------------


def _largest(mask: np.ndarray) -> np.ndarray:
    """(column, row) centre of the largest connected region of ``mask``."""
    labels, count = ndimage.label(mask)
    assert count > 0, "nothing of that colour on the page"
    sizes = ndimage.sum(mask, labels, range(1, count + 1))
    rows, cols = np.nonzero(labels == 1 + int(np.argmax(sizes)))
    return np.array([cols.mean(), rows.mean()])


@pytest.mark.browser
@needs_chromium
def test_rendered_page_draws_the_base_where_the_plot_does(
    xz_paper_run: Run, tmp_path: Path
) -> None:
    """The x-z arm's page in Chromium: its grey base plate left of (and below) the green
    circle, as the base is left of (and below) the circle in the path plot's data."""
    page = tmp_path / "xz.html"
    replay.write_html_replay(xz_paper_run, page)
    shot = render(page, tmp_path / "xz.png", 1500)
    saturation = shot.max(axis=2) - shot.min(axis=2)
    value = shot.mean(axis=2)
    grey = (saturation < 0.06) & (value > 0.3) & (value < 0.5)  # base_grey, lit: ~0.39
    green = (shot[..., 1] - shot[..., 0] > 0.25) & (shot[..., 1] - shot[..., 2] > 0.1)
    grey[:24] = green[:24] = False  # meshcat's controls bar
    base_px = _largest(grey)
    rows, cols = np.nonzero(green)
    circle_px = np.array([(cols.min() + cols.max()) / 2, (rows.min() + rows.max()) / 2])
    plan = replay_plan.plan_replay(xz_paper_run)
    (base, centre), _ = assert_plot_and_camera_agree(xz_paper_run)
    assert base[0] < centre[0] and base[1] < centre[1]  # the plot: base left of and below it
    assert base_px[0] < circle_px[0] and base_px[1] > circle_px[1]  # the page (rows go down)
    # and where the camera's projection puts them, to a few pixels (800 x 600 window)
    expected = screen(plan, np.vstack([base_in_plane(plan), plan.desired.mean(axis=0)]))
    height, width = shot.shape[:2]
    pixels = expected * [height / 2, -height / 2] + [width / 2, height / 2]
    assert np.abs(pixels[0] - base_px).max() < 10 and np.abs(pixels[1] - circle_px).max() < 5

"""The meshcat scene of a replayed run: the arm, the desired path, the tip's trail, the funnel.

:func:`build_scene` sends the static part of a :class:`~fttpnn_pin.viz.replay.plan.ReplayPlan`
to any ``meshcat.Visualizer``; :func:`show_frame` poses one frame live, and
:func:`make_animation` records every frame as a meshcat animation for the static page.
:class:`StaticWindow` lets a ``meshcat.Visualizer`` export that page without a server.

The arm is drawn by Pinocchio's ``MeshcatVisualizer``, held to the plan's
:class:`~fttpnn_pin.viz.replay.resources.ArmFiles`: a visual whose mesh file is left out is not
sent, the mesh files are read from the resolved paths that were checked, and a Collada file
carries the textures decided there instead of every file its ``<init_from>`` names. The live
replay and the page send the same scene, so both embed the same files.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import meshcat
import meshcat.animation as mga
import meshcat.geometry as mg
import numpy as np
import umsgpack
from meshcat.servers.tree import SceneTree
from meshcat.servers.zmqserver import ZMQWebSocketBridge
from pinocchio.visualize import MeshcatVisualizer
from pinocchio.visualize import meshcat_visualizer as pin_meshcat

from ...model.arm import Arm
from .plan import ReplayPlan
from .resources import ArmFiles, MeshFile

__all__ = [
    "BACKGROUND_RGB",
    "StaticWindow",
    "build_scene",
    "make_animation",
    "show_frame",
]

BACKGROUND_RGB = (1.0, 1.0, 1.0)  # meshcat's bundled viewer takes 0..1
PATH_COLOR = 0x1A9850  # desired path xd: green
TRAIL_COLOR = 0x7B3294  # recorded tip position x: purple (the tip sphere is red)
FUNNEL_COLOR = 0x333333
_TRAIL_CHUNKS = 100  # the page's trail grows in this many steps
_CHUNK_POINTS = 40


def draw_line(points: np.ndarray, color: int, kind: type = mg.Line) -> mg.Object:
    geometry = mg.PointsGeometry(np.ascontiguousarray(points.T, dtype=np.float32))
    return kind(geometry, mg.LineBasicMaterial(color=color))


def _funnel_outline(arm: Arm) -> mg.Object:
    """A unit square (planar arm) or unit cube (3-D arm) in the workspace rows (a pose task's
    position rows: the funnel of its orientation is not drawn)."""
    m = len(arm.rows)
    corners = np.array(np.meshgrid(*[[-0.5, 0.5]] * m, indexing="ij")).reshape(m, -1).T
    edges = [
        (a, b)
        for a in range(len(corners))
        for b in range(a + 1, len(corners))
        if np.sum(corners[a] != corners[b]) == 1
    ]
    segments = np.zeros((2 * len(edges), 3))
    segments[:, list(arm.rows)] = corners[np.array(edges).reshape(-1)]
    return draw_line(segments, FUNNEL_COLOR, mg.LineSegments)


class _Collada(pin_meshcat.DaeMeshGeometry):
    """Pinocchio's Collada object (its ``lower`` and material handling), with the textures
    :func:`~fttpnn_pin.viz.replay.resources.arm_files` decided: Pinocchio's own constructor
    reads every file the Collada names."""

    def __init__(self, mesh: MeshFile) -> None:
        mg.ReferenceSceneElement.__init__(self)
        self.path = None
        self.material = None
        self.intrinsic_transform = mg.tf.identity_matrix()
        self.dae_raw = mesh.path.read_text(encoding="utf-8", errors="replace")
        self.img_resources = dict(mesh.textures)


class _ArmVisualizer(MeshcatVisualizer):
    """Pinocchio's visualizer, drawing only what ``files`` embeds."""

    def __init__(self, arm: Arm, files: ArmFiles) -> None:
        super().__init__(arm.model, None, arm.visual_model)
        self._files = files

    def loadViewerGeometryObject(  # Pinocchio's names, overridden
        self, geometry_object: Any, geometry_type: Any, color: Any = None
    ) -> None:
        """Send one visual, unless its mesh file is left out (warned about by the caller)."""
        if self._files.draws(geometry_object):
            super().loadViewerGeometryObject(geometry_object, geometry_type, color)

    def loadMeshFromFile(self, geometry_object: Any) -> Any:
        """The meshcat object of an embedded mesh file, read from its checked path."""
        mesh = self._files.meshes[geometry_object.meshPath]
        kind = Path(geometry_object.meshPath).suffix.lower()  # as Pinocchio dispatches
        if kind == ".dae":
            return _Collada(mesh)
        if kind == ".obj":
            return mg.ObjMeshGeometry.from_file(str(mesh.path))
        return mg.StlMeshGeometry.from_file(str(mesh.path))  # the only other kind it calls for


def build_scene(vis: meshcat.Visualizer, plan: ReplayPlan) -> MeshcatVisualizer:
    """Send the static scene: background, camera, arm geometry, desired path, funnel outline.

    The arm's geometry is what ``plan.files`` embeds (see the module docstring).

    Returns:
        Pinocchio's visualizer, bound to ``vis``, which poses the arm.
    """
    for node in ("/Grid", "/Axes"):  # they sit at the viewer origin, which is moved below
        vis[node].set_property("visible", False)
    for key in ("top_color", "bottom_color"):
        vis["/Background"].set_property(key, list(BACKGROUND_RGB))
    vis["/Cameras/default"].set_transform(plan.camera_rotation)
    vis["/Cameras/default/rotated/<object>"].set_property("position", [0, 0, plan.camera_distance])
    shift = np.eye(4)
    shift[:3, 3] = -plan.center
    vis.set_transform(shift)
    viz = _ArmVisualizer(plan.arm, plan.files)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName="arm")
    viz.display(plan.q[0])
    if len(plan.desired) > 1:
        step = max(1, len(plan.desired) // 2000)  # a smooth line needs no more points
        vis["desired"].set_object(draw_line(plan.desired[::step], PATH_COLOR))
    if plan.funnel_center is not None:
        vis["funnel"].set_object(_funnel_outline(plan.arm))
        vis["funnel"].set_transform(_funnel_matrix(plan, 0))
    return viz


def _funnel_matrix(plan: ReplayPlan, k: int) -> np.ndarray:
    assert plan.funnel_scale is not None and plan.funnel_center is not None
    matrix: np.ndarray = np.eye(4)
    matrix[:3, :3] = np.diag(plan.funnel_scale[k])
    matrix[:3, 3] = plan.funnel_center[k]
    return matrix


def _trail_points(plan: ReplayPlan, k0: int, k1: int) -> np.ndarray:
    i0, i1 = int(plan.index[k0]), int(plan.index[k1])
    picks = np.unique(np.linspace(i0, i1, min(_CHUNK_POINTS, i1 - i0 + 1)).round().astype(int))
    return plan.tip[picks]


def show_frame(vis: meshcat.Visualizer, viz: MeshcatVisualizer, plan: ReplayPlan, k: int) -> None:
    """Pose frame ``k`` live: the arm, the funnel and the trail up to this frame."""
    viz.display(plan.q[k])
    if plan.funnel_center is not None:
        vis["funnel"].set_transform(_funnel_matrix(plan, k))
    if k > 0 and plan.index[k] > plan.index[k - 1]:
        vis[f"trail/{k:06d}"].set_object(draw_line(_trail_points(plan, k - 1, k), TRAIL_COLOR))


def make_animation(
    vis: meshcat.Visualizer, viz: MeshcatVisualizer, plan: ReplayPlan, fps: float
) -> mga.Animation:
    """Record every frame as a meshcat animation (and send the trail's pieces to ``vis``).

    The trail is cut into at most 100 pieces, each hidden until the replay reaches its end.
    """
    anim = mga.Animation(default_framerate=fps)
    key = plan.play_time * fps  # animation keys count frames at the clip's fps
    for k in range(plan.frames):
        frame = anim.at_frame(vis, float(key[k]))
        viz.viewer = frame  # Pinocchio's own placement code, recorded instead of sent
        try:
            viz.display(plan.q[k])
        finally:
            viz.viewer = vis
        if plan.funnel_center is not None and plan.funnel_scale is not None:
            frame["funnel"].set_property("position", "vector3", plan.funnel_center[k].tolist())
            frame["funnel"].set_property("scale", "vector3", plan.funnel_scale[k].tolist())
    pieces = min(_TRAIL_CHUNKS, plan.frames - 1)
    ends = np.unique(np.linspace(0, plan.frames - 1, pieces + 1).round().astype(int))
    for j, (k0, k1) in enumerate(itertools.pairwise(ends)):
        node = f"trail/{j:04d}"
        vis[node].set_object(draw_line(_trail_points(plan, k0, k1), TRAIL_COLOR))
        anim.at_frame(vis, 0.0)[node].set_property("visible", "boolean", False)
        anim.at_frame(vis, float(key[k1]))[node].set_property("visible", "boolean", True)
    return anim


class _Reply:
    def __init__(self) -> None:
        self.data = b""

    def send(self, data: bytes) -> None:
        self.data = data


class _Bridge:
    """What meshcat's server keeps: the scene tree, a reply slot, no websockets."""

    def __init__(self) -> None:
        self.tree = SceneTree()
        self.zmq_socket = _Reply()

    def forward_to_websockets(self, frames: list[bytes]) -> None:
        """No browser is connected to an export."""


class StaticWindow:
    """An in-process stand-in for meshcat's server window, for static export.

    Commands go through meshcat's own server code (``ZMQWebSocketBridge.handle_zmq``), so
    ``static_html()`` gives the page a server would, without a process or an open port.
    """

    def __init__(self) -> None:
        self._bridge = _Bridge()
        self.web_url = ""

    def send(self, command: object) -> None:
        """Apply one meshcat command to the scene tree."""
        data = command.lower()  # type: ignore[attr-defined]
        frames = [data["type"].encode(), data["path"].encode(), umsgpack.packb(data)]
        ZMQWebSocketBridge.handle_zmq(self._bridge, frames)

    def get_scene(self) -> str:
        """The self-contained HTML page of the current scene."""
        ZMQWebSocketBridge.handle_zmq(self._bridge, [b"get_scene"])
        return self._bridge.zmq_socket.data.decode("utf-8")

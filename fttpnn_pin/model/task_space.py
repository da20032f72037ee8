"""What a task's coordinates x are, and the one view every picture of them takes.

:class:`TaskSpace` names the world axes of x, a planar task's plane and normal, and the
controlled point (tip frame and offset): ``validate`` and ``scale`` print it
(:meth:`TaskSpace.what`, :meth:`TaskSpace.tip`, :meth:`TaskView.describe`; ``validate
--json``: :meth:`TaskSpace.to_dict`), from :attr:`fttpnn_pin.model.Arm.task_space`.

:func:`task_view` is the view of the task the path plot and the replay's camera share
(:mod:`fttpnn_pin.viz.any_arm`, :mod:`fttpnn_pin.viz.replay.plan`), so the two cannot show the
arm from opposite sides. A planar task is drawn as its coordinates are ordered, the way a
plot of x_2 against x_1 shows them: world axis ``rows[0]`` to the right, ``rows[1]`` up, and
the viewer on the side of right x up (a right-handed frame, its third axis toward the
reader). The paper's arm (x, y) is seen from +z; the SO-101's x-z slice from -y; the double
pendulum's y-z plane from +x. A 3-D task is seen obliquely, world z up, from the front right
and slightly above (the direction (1, -0.8, 0.6)), as Matplotlib's 3-D axes are turned to.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["AXIS_NAMES", "OBLIQUE_VIEW", "TaskSpace", "TaskView", "task_view"]

AXIS_NAMES = ("x", "y", "z")
"""World axis names by index (0 = x, 1 = y, 2 = z)."""

OBLIQUE_VIEW = (1.0, -0.8, 0.6)
"""Direction from the scene toward the viewer of a 3-D task (world frame, not normalised)."""


def _signed_axis(v: np.ndarray) -> str:
    """``+x``, ``-y``, ... for a unit world axis, else the vector to 3 decimals."""
    k = int(np.argmax(np.abs(v)))
    if abs(abs(v[k]) - 1.0) < 1e-12:
        return ("+" if v[k] > 0 else "-") + AXIS_NAMES[k]
    return "(" + ", ".join(f"{c:.3f}" for c in v) + ")"


@dataclass(frozen=True)
class TaskView:
    """How a picture of the task is turned: three orthonormal world directions.

    Attributes:
        right: world direction drawn to the right on screen (unit).
        up: world direction drawn up (unit).
        toward: world direction from the scene toward the viewer (unit); the viewer looks
            along -toward. right x up = toward (right-handed, as a plot's axes are).
    """

    right: tuple[float, float, float]
    up: tuple[float, float, float]
    toward: tuple[float, float, float]

    def __post_init__(self) -> None:
        basis = self.basis
        if not np.allclose(basis.T @ basis, np.eye(3), atol=1e-12) or np.linalg.det(basis) < 0:
            raise ValueError(f"a view needs orthonormal right-handed right, up, toward: {self}")

    @property
    def basis(self) -> np.ndarray:
        """The 3x3 matrix of columns right, up, toward (screen to world rotation)."""
        return np.column_stack([self.right, self.up, self.toward])

    @property
    def elevation_azimuth(self) -> tuple[float, float]:
        """Matplotlib's ``view_init(elev, azim)`` [deg] that puts its eye along ``toward``
        (its vertical axis being world z)."""
        t = np.asarray(self.toward)
        return float(np.degrees(np.arcsin(t[2]))), float(np.degrees(np.arctan2(t[1], t[0])))

    def describe(self) -> str:
        """One line: e.g. ``world x to the right, z up, seen from -y``."""
        right, up = _signed_axis(np.asarray(self.right)), _signed_axis(np.asarray(self.up))
        toward = _signed_axis(np.asarray(self.toward))
        if right.startswith("("):  # an oblique view: say where the eye is and what is upward
            return f"seen from {toward}, world z upward"
        return (
            f"world {right.removeprefix('+')} to the right, {up.removeprefix('+')} up, "
            f"seen from {_signed_axis(np.asarray(self.toward))}"
        )


def task_view(rows: tuple[int, ...] | list[int]) -> TaskView:
    """The view the path plot and the replay share, from the task's world axes (module doc).

    Args:
        rows: the world axes of the position coordinates (:attr:`Arm.rows`): two for a
            planar task, (0, 1, 2) for a 3-D one.
    """
    eye = np.eye(3)
    if len(rows) == 2:
        right, up = eye[rows[0]], eye[rows[1]]
        toward = np.cross(right, up)
    else:
        toward = np.asarray(OBLIQUE_VIEW) / np.linalg.norm(OBLIQUE_VIEW)
        up = eye[2] - (eye[2] @ toward) * toward
        up /= np.linalg.norm(up)
        right = np.cross(up, toward)
    return TaskView(
        right=tuple(float(v) for v in right),  # type: ignore[arg-type]
        up=tuple(float(v) for v in up),  # type: ignore[arg-type]
        toward=tuple(float(v) for v in toward),  # type: ignore[arg-type]
    )


@dataclass(frozen=True)
class TaskSpace:
    """What the task's coordinates x are (:attr:`fttpnn_pin.model.Arm.task_space`).

    Attributes:
        task: ``planar``, ``position`` or ``pose``.
        rows: world axes (0 = x, 1 = y, 2 = z) of the position coordinates.
        tip_frame: the controlled frame (``<frame>_offset`` for an ``arm.tip_offset``).
        tip_base: the URDF frame the controlled point is given in (``tip_frame`` itself
            without an offset).
        tip_offset: the controlled point in ``tip_base``'s coordinates [m].
    """

    task: str
    rows: tuple[int, ...]
    tip_frame: str
    tip_base: str
    tip_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def axes(self) -> tuple[str, ...]:
        """The world axes' names of the position coordinates, e.g. ``("x", "z")``."""
        return tuple(AXIS_NAMES[r] for r in self.rows)

    @property
    def normal(self) -> str | None:
        """A planar task's plane normal (the joint axes' world axis), None off a plane."""
        if self.task != "planar":
            return None
        return next(AXIS_NAMES[k] for k in range(3) if k not in self.rows)

    @property
    def coordinates(self) -> tuple[str, ...]:
        """x's coordinates in order: world positions [m], then a pose's rotation vector
        log3(R) about world x, y, z [rad] (``rx``, ``ry``, ``rz``)."""
        if self.task == "pose":
            return (*self.axes, "rx", "ry", "rz")
        return self.axes

    @property
    def units(self) -> tuple[str, ...]:
        """The unit of each coordinate: ``m`` or ``rad``."""
        return tuple("rad" if c.startswith("r") else "m" for c in self.coordinates)

    @property
    def view(self) -> TaskView:
        """The view the path plot and the replay take of it (:func:`task_view`)."""
        return task_view(self.rows)

    def what(self) -> str:
        """One clause: what x is, in world axes."""
        axes = ", ".join(self.axes)
        if self.task == "planar":
            return (
                f"x = ({axes}) [m], the tip's position in the world {'-'.join(self.axes)} plane "
                f"(its normal: world {self.normal}, the joint axes)"
            )
        if self.task == "pose":
            return (
                f"x = ({axes}) [m], the tip's position along world {axes}, then (rx, ry, rz) "
                "[rad], its orientation: the rotation vector log3(R) of the tip frame's rotation"
                " R, in the world frame"
            )
        return f"x = ({axes}) [m], the tip's position along world {axes}"

    def tip(self) -> str:
        """One clause: the controlled point."""
        if self.tip_base == self.tip_frame:
            return f"{self.tip_frame} (its origin)"
        offset = ", ".join(f"{v:g}" for v in self.tip_offset)
        return f"{self.tip_frame}: the point ({offset}) m in frame {self.tip_base}'s coordinates"

    def to_dict(self) -> dict:
        """Plain JSON-ready form, the derived names included."""
        view = self.view
        return {
            "task": self.task,
            "rows": list(self.rows),
            "axes": list(self.axes),
            "plane_normal": self.normal,
            "coordinates": list(self.coordinates),
            "units": list(self.units),
            "tip_frame": self.tip_frame,
            "tip_base": self.tip_base,
            "tip_offset": list(self.tip_offset),
            "view": {"right": list(view.right), "up": list(view.up), "toward": list(view.toward)},
        }

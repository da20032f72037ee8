"""Load an arm from a URDF into Pinocchio: tip frame, plane of motion, gravity.

The plant of every simulation is :func:`pinocchio.aba` on the model loaded here. A URDF
carries no gravity, so :func:`load_arm` sets ``model.gravity`` explicitly: the paper's
shipped arm gets the paper's g = 9.8 m/s^2 along -y, in its plane of motion (eq. (56));
any other URDF gets Pinocchio's default (0, 0, -9.81) unless the caller gives one.

Workspace coordinates x follow the arm's task (``arm.task``): ``planar`` (m = 2), the two
world axes of the tip's position spanning the plane normal to its (parallel) joint axes;
``position`` (m = 3), all three; ``pose`` (m = 6), the position and the orientation, whose
coordinates are the rotation vector log3(R) of the tip frame and whose error is
log3(R_d R^T) in the world frame (:meth:`Arm.task_error`). J is the matching rows of the tip's
LOCAL_WORLD_ALIGNED Jacobian: linear, then (pose) angular. An arm may have more joints than
task coordinates (n > m): the redundancy is the null-space term's
(:mod:`fttpnn_pin.control.nullspace`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ModelError
from .configuration import angle_limits, difference, integrate, to_angles, to_configuration
from .plausibility import check_mass_matrix
from .task_space import TaskSpace
from .urdf import (
    add_offset_frame,
    chain_joints,
    check_joints,
    frame_id,
    joint_axes_world,
    lock_joints,
    parse_gravity,
    parse_urdf,
    pinocchio_refusals,
    resolve_urdf_path,
    task_rows,
)

__all__ = [
    "PAPER_GRAVITY",
    "PAPER_TIP_FRAME",
    "Arm",
    "check_task_rank",
    "load_arm",
    "paper_urdf",
    "rotation_exp",
    "rotation_log",
]

PAPER_GRAVITY: tuple[float, float, float] = (0.0, -9.8, 0.0)
"""Gravity of the paper's arm [m/s^2]: g = 9.8 in the plane of motion, along -x2 (eq. (56))."""

PAPER_TIP_FRAME = "tip"


def paper_urdf() -> Path:
    """Path of the shipped URDF of the paper's arm (works from a checkout and an install)."""
    return _shipped_urdf()


@functools.cache  # importlib.resources takes 0.1 ms, and every run of a study asks
def _shipped_urdf() -> Path:
    return Path(str(resources.files("fttpnn_pin") / "data" / "planar_2r.urdf"))


@dataclass(frozen=True, eq=False)
class Arm:
    """A Pinocchio model with the choices that make it a workspace-controlled arm.

    Attributes:
        model: the Pinocchio model, gravity already set.
        urdf_path: the URDF it was loaded from.
        tip_frame: name of the controlled frame.
        tip_frame_id: its Pinocchio frame index.
        rows: world axes (0 = x, 1 = y, 2 = z) forming the position coordinates.
        visual_model: visual geometry, when loaded with ``with_visuals=True``.
        package_dirs: folders used to resolve ``package://`` mesh paths.
        task: ``planar``, ``position`` or ``pose`` (the orientation's three coordinates
            follow the position's).
        locked_joints: the URDF's joints locked on loading (off the tip's chain, or not in
            ``arm.joints``), in model order.
        tip_offset: the controlled point [m] in the coordinates of the URDF frame
            ``tip_frame`` was added to (``arm.tip_offset``); zeros: ``tip_frame``'s origin.
    """

    model: pin.Model
    urdf_path: Path
    tip_frame: str
    tip_frame_id: int
    rows: tuple[int, ...]
    visual_model: pin.GeometryModel | None = None
    package_dirs: tuple[str, ...] = ()
    task: str = "position"
    locked_joints: tuple[str, ...] = ()
    tip_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    _rows: slice = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # Any subset of {0, 1, 2} in increasing order is a slice; slicing is a view, which
        # keeps the kinematics call cheap in a loop that runs 20 000 times a second.
        rows = self.rows
        step = rows[1] - rows[0] if len(rows) > 1 else 1
        if list(rows) != list(range(rows[0], rows[-1] + 1, step)):
            raise ModelError(f"workspace rows {rows} must be increasing world axes")
        object.__setattr__(self, "_rows", slice(rows[0], rows[-1] + 1, step))

    @property
    def n(self) -> int:
        """Number of joints (degrees of freedom)."""
        return int(self.model.nv)

    @property
    def nq(self) -> int:
        """Entries of the configuration q: n, plus one per continuous joint (cos, sin)."""
        return int(self.model.nq)

    @property
    def continuous(self) -> bool:
        """Whether some joint is continuous, so that q (nq) is not the joint angles (n)."""
        return self.model.nq != self.model.nv

    def angle_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Each joint's URDF angle limits [rad], (lower (n,), upper (n,)); a continuous
        joint's are -inf, inf."""
        return angle_limits(self.model)

    def configuration(self, angles: np.ndarray) -> np.ndarray:
        """Pinocchio's q (..., nq) from joint angles (..., n) [rad] (:mod:`.configuration`)."""
        return to_configuration(self.model, angles)

    def angles(self, q: np.ndarray) -> np.ndarray:
        """Joint angles (..., n) [rad] of configurations (..., nq); atan2(sin, cos) on a
        continuous joint."""
        return to_angles(self.model, q)

    def integrate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """q moved by v [rad] (n,): ``pin.integrate`` (q + v on a revolute arm)."""
        return integrate(self.model, q, v)

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """The motion [rad] (n,) from q0 to q1: ``pin.difference`` (q1 - q0 on a revolute arm)."""
        return difference(self.model, q0, q1)

    @property
    def m(self) -> int:
        """Number of controlled workspace coordinates (6 for a pose task)."""
        return 6 if self.pose else len(self.rows)

    @property
    def pose(self) -> bool:
        """Whether the orientation is controlled too (``task = "pose"``)."""
        return self.task == "pose"

    @property
    def task_space(self) -> TaskSpace:
        """What x is: its world axes, a planar task's plane, the controlled point."""
        base = self.tip_frame
        if any(self.tip_offset):  # add_offset_frame's frame hangs from the frame it offsets
            base = self.model.frames[self.model.frames[self.tip_frame_id].parentFrame].name
        return TaskSpace(self.task, self.rows, self.tip_frame, base, self.tip_offset)

    @property
    def gravity(self) -> np.ndarray:
        """World gravity vector [m/s^2]."""
        return np.array(self.model.gravity.linear, dtype=float)

    def new_data(self) -> pin.Data:
        """A fresh Pinocchio workspace; plant and controller each own one."""
        return self.model.createData()

    def kinematics(
        self, data: pin.Data, q: np.ndarray, dq: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Tip position, velocity, Jacobian and its time variation in workspace rows.

        What a real controller knows: the arm's geometry, not its inertia.

        Args:
            data: Pinocchio data to compute in.
            q: the configuration, shape (nq,): the joint angles [rad] (n,) on a revolute
                arm, a continuous joint's (cos, sin) in them (:mod:`.configuration`).
            dq: joint velocities [rad/s], shape (n,).

        Returns:
            x [m] (m,), dx [m/s] (m,), J [m/rad] (m, n), Jdot [m/(rad s)] (m, n), so that
            ddx = J ddq + Jdot dq (the relation behind eq. (50)). A pose task's x ends with
            the rotation vector log3(R) [rad], its dx with the angular velocity omega [rad/s]
            in the world frame, and J with the geometric Jacobian's angular rows.
        """
        model, fid = self.model, self.tip_frame_id
        pin.computeJointJacobiansTimeVariation(model, data, q, dq)
        pin.updateFramePlacements(model, data)
        jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        jdot = pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        placement = data.oMf[fid]
        if self.pose:
            x = np.concatenate([placement.translation, pin.log3(placement.rotation)])
            return x, jac @ dq, jac, jdot
        rows = self._rows
        jac, jdot = jac[rows], jdot[rows]
        # .translation is a view into data, which the next call overwrites: copy it.
        x = placement.translation[rows].copy()
        return x, jac @ dq, jac, jdot

    def task_error(self, xd: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The task error e a controller drives to zero: x_d - x for a position task.

        A pose task's rotational rows are log3(R_d R^T) [rad], R_d = exp3(x_d[3:]) and
        R = exp3(x[3:]): the rotation that takes the tip's orientation to the desired one,
        in the world frame (a difference of rotation vectors is no rotation). Its rate is
        taken as omega_d - omega (``Measurement.de``, :class:`fttpnn_pin.control.Measurement`), the
        geometric Jacobian's: the true rate is -Jlog3(R_d R^T) omega = -omega - e x omega / 2
        + O(|e|^2) (a fixed R_d), so the choice is exact at e = 0 and off it only turns the
        error's direction: e . de/dt = -e . omega exactly, |e| moves at the chosen rate
        (docs/your-arm.md, "The pose task"; tests/test_whole_arms.py).

        Args:
            xd: the desired coordinates, (m,) or (N, m).
            x: the measured ones, the same shape.
        """
        e = xd - x
        if not self.pose:
            return e
        if e.ndim == 1:
            e[3:] = pin.log3(pin.exp3(xd[3:]) @ pin.exp3(x[3:]).T)
            return e
        # a whole run's rows at once (pin.log3 row by row took 2 s of a 6 s pose run)
        e[:, 3:] = rotation_log(rotation_exp(xd[:, 3:]) @ np.swapaxes(rotation_exp(x[:, 3:]), 1, 2))
        return e

    def tip_position(self, data: pin.Data, q: np.ndarray) -> np.ndarray:
        """Tip position in workspace rows [m] (forward kinematics only)."""
        pin.framesForwardKinematics(self.model, data, q)
        return data.oMf[self.tip_frame_id].translation[self._rows].copy()

    def tip_coordinates(self, data: pin.Data, q: np.ndarray) -> np.ndarray:
        """The task coordinates x at q (the position, then for a pose log3(R)) [m, rad]."""
        pin.framesForwardKinematics(self.model, data, q)
        placement = data.oMf[self.tip_frame_id]
        if self.pose:
            return np.concatenate([placement.translation, pin.log3(placement.rotation)])
        return placement.translation[self._rows].copy()

    def joint_dynamics(
        self, data: pin.Data, q: np.ndarray, dq: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The plant's true joint-space H, C, g (eqs. (54)-(56) for the paper's arm).

        Ground truth for plots and the ideal computed-torque reference only: adaptive and
        baseline controllers never call this.

        Returns:
            H [kg m^2] (n, n) symmetrised crba; C [kg m^2/s] (n, n) with dH = C + C^T;
            g [N m] (n,).
        """
        mass = pin.crba(self.model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        cor = pin.computeCoriolisMatrix(self.model, data, q, dq).copy()
        grav = pin.computeGeneralizedGravity(self.model, data, q).copy()
        return mass, cor, grav

    def forward_dynamics(
        self, data: pin.Data, q: np.ndarray, dq: np.ndarray, tau: np.ndarray
    ) -> np.ndarray:
        """Joint accelerations [rad/s^2] from torques [N m]: Pinocchio's ABA."""
        return pin.aba(self.model, data, q, dq, tau)


def rotation_exp(v: np.ndarray) -> np.ndarray:
    """exp3 of rotation vectors [rad], (N, 3) -> (N, 3, 3): Rodrigues' formula, its
    coefficients by their series below 1e-4 rad (where the closed forms lose digits)."""
    theta2 = np.einsum("ij,ij->i", v, v)
    theta = np.sqrt(theta2)
    small = theta < 1e-4
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    K = np.zeros((v.shape[0], 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return np.eye(3) + a[:, None, None] * K + b[:, None, None] * (K @ K)


def rotation_log(R: np.ndarray) -> np.ndarray:
    """log3 of rotation matrices, (N, 3, 3) -> rotation vectors (N, 3) [rad], angle in [0, pi].

    Through the unit quaternion (Shepperd's method: the largest of its four components is
    computed first, so no division loses digits) and 2 atan2(|v|, w) v / |v|, which holds up
    near pi, where the arccos of the trace does not; below 1e-8 of |v| its series 2 v / w.
    """
    tr = np.trace(R, axis1=1, axis2=2)
    diag = np.stack([R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    q = np.empty((R.shape[0], 4))  # w, x, y, z
    pick = np.argmax(np.column_stack([tr, diag]), axis=1)
    for k in range(4):
        rows = pick == k
        if not rows.any():
            continue
        r = R[rows]
        if k == 0:
            s = 2.0 * np.sqrt(1.0 + tr[rows])
            q[rows] = np.column_stack([0.25 * s, (r[:, 2, 1] - r[:, 1, 2]) / s,
                                       (r[:, 0, 2] - r[:, 2, 0]) / s,
                                       (r[:, 1, 0] - r[:, 0, 1]) / s])  # fmt: skip
            continue
        i = k - 1
        j, m = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[:, i, i] - r[:, j, j] - r[:, m, m])
        out = np.empty((r.shape[0], 4))
        out[:, 0] = (r[:, m, j] - r[:, j, m]) / s
        out[:, 1 + i] = 0.25 * s
        out[:, 1 + j] = (r[:, j, i] + r[:, i, j]) / s
        out[:, 1 + m] = (r[:, m, i] + r[:, i, m]) / s
        q[rows] = out
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)  # w >= 0: the angle in [0, pi]
    w, vec = q[:, 0], q[:, 1:]
    norm = np.linalg.norm(vec, axis=1)
    small = norm < 1e-8
    scale = np.where(small, 2.0 / np.where(w == 0, 1.0, w),
                     2.0 * np.arctan2(norm, w) / np.where(small, 1.0, norm))  # fmt: skip
    return scale[:, None] * vec


def load_arm(
    urdf: str | Path | None = None,
    tip_frame: str | None = None,
    gravity: tuple[float, ...] | np.ndarray | None = None,
    with_visuals: bool = False,
    *,
    tip_offset: tuple[float, ...] | None = None,
    joints: tuple[str, ...] | None = None,
    locked_q: tuple[float, ...] | None = None,
    task: str | None = None,
) -> Arm:
    """Load a URDF as a workspace-controlled arm.

    Args:
        urdf: path of the URDF (``package://example-robot-data/robots/...`` is found in
            the installed example-robot-data); None for the paper's arm shipped here.
        tip_frame: the frame whose position is controlled; None for "tip" when the model
            has one, else the last frame of the model.
        gravity: world gravity [m/s^2]; None for the paper's (0, -9.8, 0) on the shipped
            arm and Pinocchio's (0, 0, -9.81) on any other URDF.
        with_visuals: also load the visual geometry (for meshcat).
        tip_offset: a point [m] in ``tip_frame``'s coordinates to control instead of its
            origin (a new frame ``<tip_frame>_offset`` is added there), e.g. the end of a
            link whose URDF has no frame at its tip.
        joints: names of the joints to keep; the others are locked (pinocchio's
            buildReducedModel), e.g. the first three joints of a 6-joint arm. None: the
            movable joints on the chain from the root to the tip frame (a gripper's joints,
            off it, are locked; :attr:`Arm.locked_joints` names them).
        locked_q: angles [rad] of the locked joints, in model order; None for neutral.
        task: ``planar``, ``position`` or ``pose``; None for planar with 2 joints and
            position with more (:func:`fttpnn_pin.model.urdf.task_rows`).

    Raises:
        ModelError: missing or malformed file, unsupported joints, unknown tip frame.
    """
    shipped = urdf is None
    path = paper_urdf() if urdf is None else resolve_urdf_path(urdf)
    model, visual, package_dirs = parse_urdf(path, with_visuals)
    with pinocchio_refusals(path):  # every lookup of a joint or frame below: one ModelError
        names = list(model.names)[1:]
        if not joints:
            if tip_frame is None:
                has_tip = model.existFrame(PAPER_TIP_FRAME)
                tip_frame = PAPER_TIP_FRAME if has_tip else model.frames[-1].name
            joints = chain_joints(model, frame_id(model, tip_frame, path))
            if len(joints) == len(names):
                joints = None
        if joints:
            model, visual = lock_joints(model, visual, joints, locked_q, path)
        locked = tuple(name for name in names if name not in model.names)
        check_joints(model, path)
        check_mass_matrix(model, path)
        if tip_frame is None:
            has_tip = model.existFrame(PAPER_TIP_FRAME)
            tip_frame = PAPER_TIP_FRAME if has_tip else model.frames[-1].name
        tip_id = frame_id(model, tip_frame, path)
        offset = (0.0, 0.0, 0.0)
        if tip_offset is not None and any(tip_offset):
            tip_frame = add_offset_frame(model, tip_frame, tip_offset, path)
            tip_id = frame_id(model, tip_frame, path)
            offset = (float(tip_offset[0]), float(tip_offset[1]), float(tip_offset[2]))
        if gravity is None:
            gravity = PAPER_GRAVITY if shipped else tuple(model.gravity.linear)
        model.gravity.linear = parse_gravity(gravity)
        task, rows = task_rows(model, task, path)
        return Arm(
            model=model,
            urdf_path=path.resolve(),
            tip_frame=tip_frame,
            tip_frame_id=tip_id,
            rows=rows,
            visual_model=visual,
            package_dirs=package_dirs,
            task=task,
            locked_joints=locked,
            tip_offset=offset,
        )


def check_task_rank(arm: Arm, samples: int = 16, seed: int = 0) -> None:
    """Refuse an arm whose workspace Jacobian is rank-deficient at every configuration tried.

    A workspace controller divides by J (eqs. (51)-(53)); an arm that cannot move its tip in
    some direction anywhere (three parallel joint axes for a 3-D task, a tip frame on the
    last joint's axis) is no arm for it. Checked before a run, not on loading: such an arm
    can still be drawn or replayed.

    Raises:
        ModelError: with the rank found, the task's rows and the joint axes.
    """
    data = arm.new_data()
    rng = np.random.default_rng(seed)
    zero = np.zeros(arm.n)
    best = 0
    for _ in range(samples):
        q = arm.configuration(rng.uniform(-np.pi, np.pi, arm.n))
        _x, _dx, J, _Jd = arm.kinematics(data, q, zero)
        sv = np.linalg.svd(J, compute_uv=False)
        rank = int(np.sum(sv > 1e-9 * max(1.0, float(sv[0]))))
        best = max(best, rank)
        if rank == arm.m:
            return
    axes = np.round(joint_axes_world(arm.model), 6).tolist()
    rows = ", ".join("xyz"[r] for r in arm.rows)
    what = "pose" if arm.pose else f"{arm.m}-D position"
    also = " and rotation" if arm.pose else ""
    raise ModelError(
        f"{arm.urdf_path}: the tip's workspace Jacobian (rows {rows}{also})"
        f" has rank {best} < {arm.m} at every configuration tried (joint axes {axes}); a "
        f"{what} task needs joints that move the tip in {arm.m} directions: choose "
        "another tip frame (arm.tip_frame, arm.tip_offset), other joints (arm.joints) or "
        "another arm.task"
    )

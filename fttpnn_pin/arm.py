"""Load an arm from a URDF into Pinocchio: tip frame, plane of motion, gravity.

The plant of every simulation is :func:`pinocchio.aba` on the model loaded here. A URDF
carries no gravity, so :func:`load_arm` sets ``model.gravity`` explicitly: the paper's
shipped arm gets the paper's g = 9.8 m/s^2 along -y, in its plane of motion (eq. (56));
any other URDF gets Pinocchio's default (0, 0, -9.81) unless the caller gives one.

Workspace coordinates x are rows of the tip frame's position in the world (the linear rows
of its LOCAL_WORLD_ALIGNED Jacobian): for a planar 2-joint arm, the two world axes spanning
the plane normal to its (parallel) joint axes; for a 3-joint arm, all three.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import ModelError

__all__ = [
    "PAPER_GRAVITY",
    "PAPER_TIP_FRAME",
    "Arm",
    "load_arm",
    "paper_urdf",
    "robot_data_dir",
]

PAPER_GRAVITY: tuple[float, float, float] = (0.0, -9.8, 0.0)
"""Gravity of the paper's arm [m/s^2]: g = 9.8 in the plane of motion, along -x2 (eq. (56))."""

PAPER_TIP_FRAME = "tip"

_AXIS_TOL = 1e-9


def paper_urdf() -> Path:
    """Path of the shipped URDF of the paper's arm (works from a checkout and an install)."""
    return Path(str(resources.files("fttpnn_pin") / "data" / "planar_2r.urdf"))


def robot_data_dir() -> Path:
    """The ``robots`` folder of the installed example-robot-data package (no download).

    Raises:
        ModelError: when example-robot-data is not installed.
    """
    import sysconfig

    for key in ("purelib", "platlib"):
        share = Path(sysconfig.get_paths()[key]) / "cmeel.prefix" / "share" / "example-robot-data"
        if (share / "robots").is_dir():
            return share / "robots"
    raise ModelError("example-robot-data's robot files were not found; pip install example-robot-data")


@dataclass(frozen=True, eq=False)
class Arm:
    """A Pinocchio model with the choices that make it a workspace-controlled arm.

    Attributes:
        model: the Pinocchio model, gravity already set.
        urdf_path: the URDF it was loaded from.
        tip_frame: name of the controlled frame.
        tip_frame_id: its Pinocchio frame index.
        rows: world axes (0 = x, 1 = y, 2 = z) forming the workspace coordinates.
        visual_model: visual geometry, when loaded with ``with_visuals=True``.
        package_dirs: folders used to resolve ``package://`` mesh paths.
    """

    model: pin.Model
    urdf_path: Path
    tip_frame: str
    tip_frame_id: int
    rows: tuple[int, ...]
    visual_model: pin.GeometryModel | None = None
    package_dirs: tuple[str, ...] = ()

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
    def m(self) -> int:
        """Number of controlled workspace coordinates."""
        return len(self.rows)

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
            q: joint angles [rad], shape (n,).
            dq: joint velocities [rad/s], shape (n,).

        Returns:
            x [m] (m,), dx [m/s] (m,), J [m/rad] (m, n), Jdot [m/(rad s)] (m, n), so that
            ddx = J ddq + Jdot dq (the relation behind eq. (50)).
        """
        model, fid, rows = self.model, self.tip_frame_id, self._rows
        pin.computeJointJacobiansTimeVariation(model, data, q, dq)
        pin.updateFramePlacements(model, data)
        jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[rows]
        jdot = pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[rows]
        # .translation is a view into data, which the next call overwrites: copy it.
        x = data.oMf[fid].translation[rows].copy()
        return x, jac @ dq, jac, jdot

    def tip_position(self, data: pin.Data, q: np.ndarray) -> np.ndarray:
        """Tip position in workspace rows [m] (forward kinematics only)."""
        pin.framesForwardKinematics(self.model, data, q)
        return data.oMf[self.tip_frame_id].translation[self._rows].copy()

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


def _parse_gravity(gravity: tuple[float, ...] | np.ndarray) -> np.ndarray:
    vec = np.asarray(gravity, dtype=float).reshape(-1)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)):
        raise ModelError(f"gravity must be 3 finite numbers [m/s^2], got {list(np.ravel(gravity))}")
    return vec


def _joint_axes_world(model: pin.Model) -> np.ndarray:
    """Each joint's rotation axis in the world frame at the neutral configuration."""
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    axes = []
    for jid in range(1, model.njoints):
        jac = pin.getJointJacobian(model, data, jid, pin.WORLD)
        axes.append(jac[3:, model.joints[jid].idx_v])
    return np.array(axes)


def _workspace_rows(model: pin.Model, urdf: Path) -> tuple[int, ...]:
    if model.nv == 3:
        return (0, 1, 2)
    if model.nv != 2:
        raise ModelError(
            f"{urdf} has {model.nv} joints; workspace position control needs 2 (planar) or 3; "
            "lock the others with pinocchio.buildReducedModel"
        )
    axes = _joint_axes_world(model)
    normal = axes[0] / np.linalg.norm(axes[0])
    if np.linalg.norm(np.cross(normal, axes[1])) > 1e-6 * np.linalg.norm(axes[1]):
        raise ModelError(f"{urdf}: the two joint axes are not parallel, so the arm is not planar")
    aligned = np.flatnonzero(np.abs(np.abs(normal) - 1.0) < _AXIS_TOL)
    if aligned.size != 1:
        raise ModelError(
            f"{urdf}: the joint axes {np.round(normal, 6).tolist()} are not along a world axis; "
            "rotate the base so the plane of motion is a world coordinate plane"
        )
    return tuple(int(i) for i in range(3) if i != aligned[0])


def _check_joints(model: pin.Model, urdf: Path) -> None:
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        short = joint.shortname()
        if joint.nq != 1 or joint.nv != 1 or not short.startswith("JointModelR") or "UB" in short:
            raise ModelError(
                f"{urdf}: joint '{model.names[jid]}' is {short}; only 1-DOF revolute joints "
                "are supported (make continuous joints revolute with limits)"
            )


def load_arm(
    urdf: str | Path | None = None,
    tip_frame: str | None = None,
    gravity: tuple[float, ...] | np.ndarray | None = None,
    with_visuals: bool = False,
) -> Arm:
    """Load a URDF as a workspace-controlled arm.

    Args:
        urdf: path of the URDF; None for the paper's arm shipped with the package.
        tip_frame: the frame whose position is controlled; None for "tip" when the model
            has one, else the last frame of the model.
        gravity: world gravity [m/s^2]; None for the paper's (0, -9.8, 0) on the shipped
            arm and Pinocchio's (0, 0, -9.81) on any other URDF.
        with_visuals: also load the visual geometry (for meshcat).

    Raises:
        ModelError: missing or malformed file, unsupported joints, unknown tip frame.
    """
    shipped = urdf is None
    path = paper_urdf() if shipped else Path(urdf)
    if not path.is_file():
        raise ModelError(f"URDF file not found: {path}; give an existing file with --urdf")
    package_dirs: tuple[str, ...] = ()
    try:
        if with_visuals:
            try:
                package_dirs = (str(robot_data_dir().parent.parent),)
            except ModelError:
                package_dirs = ()
            model, _collision, visual = pin.buildModelsFromUrdf(
                str(path), package_dirs=list(package_dirs) + [str(path.parent)],
                geometry_types=[pin.GeometryType.COLLISION, pin.GeometryType.VISUAL],
            )
        else:
            model, visual = pin.buildModelFromUrdf(str(path)), None
    except (RuntimeError, ValueError, OSError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"cannot parse URDF {path}: {first}") from None
    if model.nv == 0:
        raise ModelError(f"{path} has no movable joint; an arm needs revolute joints")
    _check_joints(model, path)
    if tip_frame is None:
        tip_frame = PAPER_TIP_FRAME if model.existFrame(PAPER_TIP_FRAME) else model.frames[-1].name
    if not model.existFrame(tip_frame):
        names = ", ".join(f.name for f in model.frames[1:])
        raise ModelError(f"{path} has no frame '{tip_frame}'; choose one of: {names}")
    if gravity is None:
        gravity = PAPER_GRAVITY if shipped else tuple(model.gravity.linear)
    model.gravity.linear = _parse_gravity(gravity)
    rows = _workspace_rows(model, path)
    return Arm(
        model=model,
        urdf_path=path.resolve(),
        tip_frame=tip_frame,
        tip_frame_id=int(model.getFrameId(tip_frame)),
        rows=rows,
        visual_model=visual,
        package_dirs=package_dirs,
    )

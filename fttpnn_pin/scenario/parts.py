"""The small sections of a scenario: arm, initial state, timing, guard, evaluation, payload.

Each is a frozen dataclass validated on construction; :class:`fttpnn_pin.scenario.Scenario`
holds one of each (with the funnel, the trajectory and the gains).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ConfigError

__all__ = ["ArmConfig", "Evaluation", "Guard", "InitialState", "Payload", "Timing"]


@dataclass(frozen=True)
class ArmConfig:
    """Which arm to load.

    Attributes:
        urdf: URDF path; "" for the shipped paper arm.
        tip_frame: controlled frame; "" for the default (``tip``, else the last frame).
        gravity: world gravity [m/s^2]; empty for the arm's default (see arm.load_arm).
        tip_offset: point [m] in the tip frame's coordinates to control; empty for its origin.
        joints: joints to keep (the others are locked); empty for all.
        locked_q: angles [rad] of the locked joints, in model order; empty for neutral.
    """

    urdf: str = ""
    tip_frame: str = ""
    gravity: tuple[float, ...] = ()
    tip_offset: tuple[float, ...] = ()
    joints: tuple[str, ...] = ()
    locked_q: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.gravity and (len(self.gravity) != 3 or not all(map(math.isfinite, self.gravity))):
            raise ConfigError(
                f"arm.gravity must be 3 finite numbers, got {list(self.gravity)}", key="arm.gravity"
            )


@dataclass(frozen=True)
class InitialState:
    """Initial condition, given in the workspace as the paper does.

    Attributes:
        x0: initial tip position [m].
        dx0: initial tip velocity [m/s].
        q_guess: joint angles [rad] where inverse kinematics starts; it picks the elbow
            branch (the paper's arm: phi2 > 0 from (0, 1)).
    """

    x0: tuple[float, ...] = (1.0, 1.0)
    dx0: tuple[float, ...] = (0.0, 0.0)
    q_guess: tuple[float, ...] = (0.0, 1.0)

    def __post_init__(self) -> None:
        if len(self.dx0) != len(self.x0):
            raise ConfigError(
                "initial.dx0 must have as many components as initial.x0", key="initial.dx0"
            )
        if not all(map(math.isfinite, (*self.x0, *self.dx0, *self.q_guess))):
            raise ConfigError("initial.x0, dx0 and q_guess must be finite", key="initial")


@dataclass(frozen=True)
class Timing:
    """Sampled-data timing.

    Attributes:
        duration: simulated time [s].
        control_period: Ts, the controller's period [s]; torque held over each period.
        plant_substeps: RK4 steps of the plant per control period (numerics, not control).
        model_log_period: how often H_x, C_x, g_x (true and estimated) are logged [s].
    """

    duration: float = 10.0
    control_period: float = 5e-5
    plant_substeps: int = 1
    model_log_period: float = 1e-3

    def __post_init__(self) -> None:
        for name in ("duration", "control_period", "model_log_period"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"timing.{name} = {value} must be > 0 [s]", key=f"timing.{name}")
        if self.control_period > self.duration:
            raise ConfigError(
                "timing.control_period must not exceed timing.duration", key="timing.control_period"
            )
        if not isinstance(self.plant_substeps, int) or self.plant_substeps < 1:
            raise ConfigError(
                f"timing.plant_substeps = {self.plant_substeps} must be an integer >= 1",
                key="timing.plant_substeps",
            )

    @property
    def steps(self) -> int:
        """Number of control periods in the run."""
        return round(self.duration / self.control_period)


@dataclass(frozen=True)
class Guard:
    """Limits past which a run is declared diverged (no real arm gets there).

    Attributes:
        max_torque: largest |tau_i| accepted [N m].
        max_joint_speed: largest |dq_i| accepted [rad/s].
    """

    max_torque: float = 1e8
    max_joint_speed: float = 1e4

    def __post_init__(self) -> None:
        if not (self.max_torque > 0 and self.max_joint_speed > 0):
            raise ConfigError("guard limits must be > 0", key="guard")


@dataclass(frozen=True)
class Evaluation:
    """How runs are scored (metrics.summarize).

    Attributes:
        band: the steady-state error band [m]; the paper's claim (2) is 0.03 on its 2 m arm.
    """

    band: float = 0.03

    def __post_init__(self) -> None:
        if not (math.isfinite(self.band) and self.band > 0):
            raise ConfigError(
                f"evaluation.band = {self.band} must be > 0 [m]", key="evaluation.band"
            )


@dataclass(frozen=True)
class Payload:
    """A point mass that lands on the tip during the run (a robustness case, not the paper's).

    The plant's model gains the mass at the tip frame from ``time`` on; no controller is
    told (the computed-torque reference keeps the nominal model too).

    Attributes:
        mass: added mass [kg]; 0 for none.
        time: when it is added [s].
    """

    mass: float = 0.0
    time: float = 4.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass) and self.mass >= 0):
            raise ConfigError(f"payload.mass = {self.mass} must be >= 0 [kg]", key="payload.mass")
        if not (math.isfinite(self.time) and self.time >= 0):
            raise ConfigError(f"payload.time = {self.time} must be >= 0 [s]", key="payload.time")

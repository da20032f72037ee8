"""A scenario: arm, reference, initial state, funnel, gains and timing, read from TOML.

The shipped default (``scenarios/paper.toml``) is the paper's Section 4. Every value can be
overridden with dotted keys (``--set fttpnn.K=40``), and :func:`scenario_to_dict` gives the
plain dict stored in each run's metadata.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import ConfigError
from .funnel import FunnelParams
from .gains import CtcGains, FttpnnGains, PidGains, RobustGains
from .trajectory import Circle

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "ArmConfig",
    "Evaluation",
    "Guard",
    "InitialState",
    "Scenario",
    "Timing",
    "apply_overrides",
    "load_scenario",
    "paper_scenario",
    "scenario_from_dict",
    "scenario_to_dict",
    "shipped_scenarios",
]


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
class Scenario:
    """Everything a run needs besides the choice of controller."""

    name: str = "paper"
    arm: ArmConfig = field(default_factory=ArmConfig)
    trajectory: Circle = field(default_factory=Circle)
    initial: InitialState = field(default_factory=InitialState)
    timing: Timing = field(default_factory=Timing)
    funnel: FunnelParams = field(default_factory=FunnelParams)
    fttpnn: FttpnnGains = field(default_factory=FttpnnGains)
    pid: PidGains = field(default_factory=PidGains)
    robust: RobustGains = field(default_factory=RobustGains)
    ctc: CtcGains = field(default_factory=CtcGains)
    guard: Guard = field(default_factory=Guard)
    evaluation: Evaluation = field(default_factory=Evaluation)

    def __post_init__(self) -> None:
        if len(self.initial.x0) != self.trajectory.dim:
            raise ConfigError(
                f"initial.x0 has {len(self.initial.x0)} components but the trajectory has "
                f"{self.trajectory.dim}",
                key="initial.x0",
            )


_SECTIONS: dict[str, type] = {
    "arm": ArmConfig,
    "trajectory": Circle,
    "initial": InitialState,
    "timing": Timing,
    "funnel": FunnelParams,
    "fttpnn": FttpnnGains,
    "pid": PidGains,
    "robust": RobustGains,
    "ctc": CtcGains,
    "guard": Guard,
    "evaluation": Evaluation,
}


def _coerce(cls: type, key: str, value: Any) -> Any:
    """TOML value -> dataclass field value (lists to tuples, ints to floats where due)."""
    default = next(f for f in dataclasses.fields(cls) if f.name == key).default
    if isinstance(value, list) and value and all(isinstance(v, str) for v in value):
        return tuple(value)
    if isinstance(value, list):
        try:
            return tuple(float(v) for v in value)
        except (TypeError, ValueError):
            raise ConfigError(f"{cls.__name__}.{key} must be a list of numbers", key=key) from None
    if isinstance(default, bool) or isinstance(value, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{key} must be true or false, got {value!r}", key=key)
        return value
    if isinstance(default, float) and isinstance(value, int):
        return float(value)
    return value


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Build a :class:`Scenario` from a TOML-shaped dict; unknown keys are errors."""
    kwargs: dict[str, Any] = {}
    for section, value in data.items():
        if section == "name":
            kwargs["name"] = str(value)
            continue
        if section not in _SECTIONS:
            raise ConfigError(
                f"unknown scenario section '{section}'; known: name, {', '.join(_SECTIONS)}",
                key=section,
            )
        if not isinstance(value, dict):
            raise ConfigError(f"scenario section '{section}' must be a table", key=section)
        cls = _SECTIONS[section]
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(value) - names)
        if unknown:
            raise ConfigError(
                f"unknown key '{section}.{unknown[0]}'; "
                f"known in [{section}]: {', '.join(sorted(names))}",
                key=f"{section}.{unknown[0]}",
            )
        try:
            kwargs[section] = cls(**{k: _coerce(cls, k, v) for k, v in value.items()})
        except TypeError as exc:
            raise ConfigError(f"[{section}]: {exc}", key=section) from None
    return Scenario(**kwargs)


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """Plain, JSON- and TOML-friendly dict of a scenario (tuples become lists)."""

    def plain(obj: Any) -> Any:
        if isinstance(obj, tuple):
            return [plain(v) for v in obj]
        if isinstance(obj, dict):
            return {k: plain(v) for k, v in obj.items() if v is not None}
        return obj

    return plain(dataclasses.asdict(scenario))


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package (``--config NAME`` loads one)."""
    folder = resources.files("fttpnn_pin") / "scenarios"
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Read a scenario TOML file, or a shipped one by name; None for the paper's.

    Args:
        path: a TOML file, or the name of a shipped scenario (``paper``,
            ``double_pendulum``, ``ur5_3dof``: :func:`shipped_scenarios`).

    Raises:
        ConfigError: missing file, TOML syntax error, unknown key or invalid value.
    """
    name = "paper" if path is None else str(path)
    if name in shipped_scenarios() and not Path(name).is_file():
        text = (resources.files("fttpnn_pin") / "scenarios" / f"{name}.toml").read_text()
        where = f"{name}.toml"
    else:
        p = Path(name)
        if not p.is_file():
            raise ConfigError(
                f"scenario file not found: {p}; give a TOML file or one of: "
                f"{', '.join(shipped_scenarios())}"
            )
        text, where = p.read_text(), str(p)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where} is not valid TOML: {exc}") from None
    return scenario_from_dict(data)


def paper_scenario() -> Scenario:
    """The paper's Section 4 scenario as shipped."""
    return load_scenario(None)


def apply_overrides(scenario: Scenario, overrides: list[str]) -> Scenario:
    """Apply ``section.key=value`` overrides (value in TOML syntax, e.g. ``fttpnn.K=40``).

    Raises:
        ConfigError: malformed override, unknown key, or invalid value.
    """
    data = scenario_to_dict(scenario)
    for item in overrides:
        key, sep, raw = item.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot or not name:
            raise ConfigError(
                f"override '{item}' must look like section.key=value, e.g. fttpnn.K=40"
            )
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()  # a bare string such as a path
        data.setdefault(section, {})[name] = value
    return scenario_from_dict(data)

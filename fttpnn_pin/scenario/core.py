"""A scenario: arm, reference, initial state, funnel, gains and timing, read from TOML.

The shipped default (``scenarios/paper.toml``) is the paper's Section 4. Every value can be
overridden with dotted keys (``--set fttpnn.K=40``), and :func:`scenario_to_dict` gives the
plain dict stored in each run's metadata.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ..control.funnel import FunnelParams
from ..control.gains import CtcGains, FttpnnGains, PidGains, RobustGains
from ..control.nullspace import Nullspace
from ..errors import ConfigError
from ..values import MAX_DEPTH, check_depth, describe, normalise, period_count
from .faults import Actuator, Disturbance, PlantError, Sensor
from .parts import ArmConfig, ControllerTables, Evaluation, Guard, InitialState, Payload, Timing
from .trajectory import Trajectory, check_keys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "SECTIONS",
    "Scenario",
    "apply_overrides",
    "load_scenario",
    "paper_scenario",
    "read_toml",
    "scenario_from_dict",
    "scenario_to_dict",
    "shipped_scenarios",
]


@dataclass(frozen=True)
class Scenario:
    """Everything a run needs besides the choice of controller."""

    name: str = "paper"
    seed: int = 0
    arm: ArmConfig = field(default_factory=ArmConfig)
    trajectory: Trajectory = field(default_factory=Trajectory)
    initial: InitialState = field(default_factory=InitialState)
    timing: Timing = field(default_factory=Timing)
    funnel: FunnelParams = field(default_factory=FunnelParams)
    fttpnn: FttpnnGains = field(default_factory=FttpnnGains)
    pid: PidGains = field(default_factory=PidGains)
    robust: RobustGains = field(default_factory=RobustGains)
    ctc: CtcGains = field(default_factory=CtcGains)
    guard: Guard = field(default_factory=Guard)
    evaluation: Evaluation = field(default_factory=Evaluation)
    payload: Payload = field(default_factory=Payload)
    actuator: Actuator = field(default_factory=Actuator)
    sensor: Sensor = field(default_factory=Sensor)
    disturbance: Disturbance = field(default_factory=Disturbance)
    plant: PlantError = field(default_factory=PlantError)
    nullspace: Nullspace = field(default_factory=Nullspace)
    controllers: ControllerTables = field(default_factory=ControllerTables)
    """Plugin controllers' ``[controllers.<name>]`` tables (docs/your-controller.md)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "name", normalise(str, self.name, "name"))
        object.__setattr__(self, "seed", normalise(int, self.seed, "seed"))
        if self.seed < 0:
            raise ConfigError(f"seed = {self.seed}: expected an integer >= 0", key="seed")
        if len(self.initial.x0) != self.trajectory.dim:
            raise ConfigError(
                f"initial.x0 has {len(self.initial.x0)} components but the trajectory has "
                f"{self.trajectory.dim}",
                key="initial.x0",
            )
        # a min_jerk's empty start is the tip's start: kept resolved, the section as given
        object.__setattr__(self, "_resolved", self.trajectory.with_start(self.initial.x0))
        if self.payload.mass > 0:  # the step the payload lands at must be a count the run has
            period_count(
                self.payload.time, self.timing.control_period, "payload.time",
                "timing.control_period",
            )  # fmt: skip

    @property
    def resolved_trajectory(self) -> Trajectory:
        """The reference the run follows: ``trajectory`` with a min_jerk's empty ``start``
        set to ``initial.x0`` (:meth:`~fttpnn_pin.scenario.trajectory.Trajectory.with_start`)."""
        found: Trajectory = self.__dict__["_resolved"]
        return found


SECTIONS: dict[str, type] = {
    "arm": ArmConfig,
    "trajectory": Trajectory,
    "initial": InitialState,
    "timing": Timing,
    "funnel": FunnelParams,
    "fttpnn": FttpnnGains,
    "pid": PidGains,
    "robust": RobustGains,
    "ctc": CtcGains,
    "guard": Guard,
    "evaluation": Evaluation,
    "payload": Payload,
    "actuator": Actuator,
    "sensor": Sensor,
    "disturbance": Disturbance,
    "plant": PlantError,
    "nullspace": Nullspace,
}
"""Scenario section name -> the frozen dataclass it is read into (its keys are its fields).
The plugins' ``[controllers.<name>]`` tables are not among them: their keys are the plugins'
own (:class:`~fttpnn_pin.scenario.parts.ControllerTables`), and a scenario without any writes
no ``controllers`` entry (its hash and its run meta are what they were before plugins)."""


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Build a :class:`Scenario` from a TOML-shaped dict; unknown keys are errors."""
    kwargs: dict[str, Any] = {}
    for section, value in data.items():
        if section in ("name", "seed"):
            kwargs[section] = value  # checked by Scenario itself
            continue
        if section == "controllers":
            kwargs[section] = ControllerTables.from_dict(value)
            continue
        if section not in SECTIONS:
            raise ConfigError(
                f"unknown scenario section '{section}'; known: name, seed, "
                f"{', '.join(SECTIONS)}, controllers",
                key=section,
            )
        if not isinstance(value, dict):
            raise ConfigError(
                f"{section} = {describe(value)}: expected a table [{section}] of keys "
                f"(e.g. {section}.{dataclasses.fields(SECTIONS[section])[0].name} = ...)",
                key=section,
            )
        cls = SECTIONS[section]
        if section == "trajectory":  # a kind's keys: another kind's are refused by name
            check_keys(value)
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(value) - names)
        if unknown:
            raise ConfigError(
                f"unknown key '{section}.{unknown[0]}'; "
                f"known in [{section}]: {', '.join(sorted(names))}",
                key=f"{section}.{unknown[0]}",
            )
        try:
            kwargs[section] = cls(**value)
        except TypeError as exc:
            raise ConfigError(f"[{section}]: {exc}", key=section) from None
    return Scenario(**kwargs)


_FIELD_NAMES: dict[type, tuple[str, ...]] = {}
"""Each section class's field names, looked up once (``dataclasses.fields`` is slow)."""


_LEAVES = frozenset({float, int, str, bool})
"""The leaf types a scenario holds, returned by :func:`_plain` as they are."""


def _plain(obj: Any) -> Any:
    """``obj`` as plain data: a dataclass as a dict of its fields and a dict without its None
    values (both recursively), a tuple or list as a list; anything else as it is.

    What ``dataclasses.asdict`` followed by that cleaning gives, without ``asdict``'s deep
    copies of the leaves (floats, strings, booleans: immutable): 0.2 ms a scenario against
    1 ms, paid for every run a study or a tune hands a worker."""
    if type(obj) in _LEAVES:  # most of a scenario: no dataclass look-up for them
        return obj
    if isinstance(obj, (tuple, list)):
        return [_plain(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items() if v is not None}
    names = _FIELD_NAMES.get(type(obj))
    if names is None:
        if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
            return obj
        names = _FIELD_NAMES[type(obj)] = tuple(f.name for f in dataclasses.fields(obj))
    plain = {}
    for name in names:
        value = getattr(obj, name)
        if value is not None:
            plain[name] = _plain(value)
    return plain


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """Plain, JSON- and TOML-friendly dict of a scenario (tuples become lists)."""
    data: dict[str, Any] = _plain(scenario)
    data.pop("controllers", None)
    if scenario.controllers.tables:  # absent when empty: hashes and meta as before plugins
        data["controllers"] = scenario.controllers.as_dict()
    if scenario.actuator.cleared:
        # a preset's key set to none: write the resolved keys without the preset, which
        # would fill it again when read back
        del data["actuator"]["preset"]
    return data


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package (``--config NAME`` loads one)."""
    folder = resources.files("fttpnn_pin.scenario") / "scenarios"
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
        shipped = resources.files("fttpnn_pin.scenario") / "scenarios"
        text = (shipped / f"{name}.toml").read_text()
        where, folder = f"{name}.toml", Path(str(shipped))
    else:
        p = Path(name)
        if not p.is_file():
            what = "is a folder" if p.is_dir() else "is not a regular file" if p.exists() else None
            if what:  # a FIFO could block the read forever; a folder is no scenario
                raise ConfigError(f"scenario file {p} {what}; give a TOML file")
            raise ConfigError(
                f"scenario file not found: {p}; give a TOML file or one of: "
                f"{', '.join(shipped_scenarios())}"
            )
        try:
            text, where, folder = p.read_bytes().decode("utf-8"), str(p), p.parent
        except UnicodeDecodeError as exc:
            raise ConfigError(
                f"{p} is not UTF-8 text (byte {exc.start}); save the scenario as UTF-8 TOML"
            ) from None
        except OSError as exc:
            raise ConfigError(f"cannot read scenario file {p}: {exc.strerror}") from None
    data = read_toml(text, where)
    table = data.get("trajectory")
    if isinstance(table, dict) and isinstance(table.get("file"), str):
        # a waypoints file beside the scenario: its path is taken from the scenario's folder
        given = Path(table["file"]).expanduser()
        table["file"] = str(given if given.is_absolute() else folder / given)
    return scenario_from_dict(data)


def read_toml(text: str, where: str) -> dict[str, Any]:
    """Parse TOML text (a scenario, a study, a ``--set`` value), its nesting bounded.

    Args:
        text: the TOML document.
        where: the file or option it came from, for the messages.

    Raises:
        ConfigError: a syntax error, or tables or lists nested deeper than
            :data:`fttpnn_pin.values.MAX_DEPTH` (tomllib recurses into them: a file nested
            thousands deep would exhaust Python's stack before any check).
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where} is not valid TOML: {exc}") from None
    except RecursionError:
        raise _too_deep(where) from None
    check_depth(data, where)
    return data


def _too_deep(where: str) -> ConfigError:
    # tomllib recursed past Python's stack: certainly deeper than the bound
    return ConfigError(
        f"{where} nests tables or lists deeper than {MAX_DEPTH} levels; no scenario key takes "
        "that: flatten it"
    )


def paper_scenario() -> Scenario:
    """The paper's Section 4 scenario as shipped."""
    return load_scenario(None)


def apply_overrides(scenario: Scenario, overrides: list[str]) -> Scenario:
    """Apply ``section.key=value`` overrides (value in TOML syntax, e.g. ``fttpnn.K=40``);
    the top-level keys ``name`` and ``seed`` take no section (``seed=3``).

    Raises:
        ConfigError: malformed override, unknown key, or invalid value.
    """
    data = scenario_to_dict(scenario)
    if any(item.partition("=")[0].strip() == "trajectory.kind" for item in overrides):
        # another kind: the base's own keys would be refused as foreign to it
        data["trajectory"] = {
            k: v for k, v in data["trajectory"].items() if k in ("orientation_rpy", "check")
        }
    for item in overrides:
        key, sep, raw = item.partition("=")
        section, dot, name = key.strip().partition(".")
        top = not dot and section in ("name", "seed")
        if not sep or not (top or (dot and name)):
            raise ConfigError(
                f"override '{item}' must look like section.key=value, e.g. fttpnn.K=40 "
                "(or seed=N, name=TEXT)"
            )
        where = f"--set {key.strip()}"
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()  # a bare string such as a path
        except RecursionError:
            raise _too_deep(where) from None
        check_depth({section: {name: value}}, where)
        if top:
            data[section] = value
        elif not isinstance(data.setdefault(section, {}), dict):  # e.g. seed.x=1
            raise ConfigError(
                f"override '{item}': {section} is a single value, not a section of keys; "
                f"write {section}=VALUE",
                key=section,
            )
        else:
            data[section][name] = value
    return scenario_from_dict(data)

"""``compare`` (and ``simulate``'s saving run) as functions: controllers on one scenario, each
run saved, summarised, a row of one table.

:func:`compare` is the Python API of ``fttpnn-pin compare``; :func:`run_controllers` is the
work both ``compare`` and ``simulate`` do (the command line parses its options into these
arguments and prints what they return). Everything that can be refused is refused before
the first step: the controllers' names, the scenario, the output folder, each controller's
setup (reach, singularities, (14)), the memory the runs need.
"""

from __future__ import annotations

import contextlib
import dataclasses
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, TextIO

from ..control.plugins import PluginError, plugin_notices
from ..control.registry import PAPER_CONTROLLERS, controller_info, known_controllers, plugin_names
from ..errors import ConfigError, SimulationDiverged
from ..files import KINDS, atomic_write_text, check_output_folder, json_text, staged_folder
from ..scenario.core import Scenario, apply_overrides, load_scenario
from ..scenario.resolve import arm_for
from ..sim.engine import ENGINES
from ..sim.metrics import scenario_divergence, summarize
from ..sim.results import Run
from ..sim.run import run_prepared
from ..sim.setup import check_memory, prepare
from .tables import format_table, limit_warnings, what_ran_line

__all__ = [
    "Comparison",
    "Progress",
    "check_tables",
    "compare",
    "compare_with",
    "controller_names",
    "run_controllers",
]

Progress = Callable[[str, float], None]
"""``progress(controller, fraction)``: called as each run advances (fraction in 0 .. 1)."""


@dataclass(frozen=True)
class Comparison:
    """What :func:`compare` ran and found: one row per controller, in the order run.

    Attributes:
        scenario: the scenario every controller ran on (overrides and tuned values applied).
        controllers: the controllers' names, in the order run.
        summaries: one summary per controller, in that order: a finished run's
            :class:`~fttpnn_pin.sim.RunSummary`; a diverged run's, with ``diverged``
            (``time`` [s], ``reason``); a controller that failed to import, start or run,
            ``{"controller", "diverged": None, "failed": message}``.
        runs: controller -> its :class:`~fttpnn_pin.sim.Run`, for the finished runs kept
            (``keep_runs`` or ``plot``); empty otherwise.
        out: the results folder written (``OUT/<controller>/``), as given; None: nothing
            written.
        figures: the figure files written into ``out`` (``plot=True``).
        warnings: one line per run past the URDF's joint limits
            (:func:`~fttpnn_pin.commands.tables.limit_warnings`).

    Raises:
        ValueError: rows that do not match ``controllers``, or a kept run that is not a
            finished row's.
    """

    scenario: Scenario
    controllers: tuple[str, ...]
    summaries: tuple[Mapping[str, Any], ...]
    runs: Mapping[str, Run] = field(default_factory=dict)
    out: Path | None = None
    figures: tuple[Path, ...] = ()
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        rows = tuple(str(s.get("controller")) for s in self.summaries)
        if rows != self.controllers:
            raise ValueError(f"Comparison: rows {rows} do not match controllers {self.controllers}")
        finished = set(self.controllers) - set(self.failed) - set(self.diverged)
        if not set(self.runs) <= finished:
            raise ValueError(
                f"Comparison: kept runs {sorted(set(self.runs) - finished)} are not finished rows"
            )
        object.__setattr__(self, "runs", MappingProxyType(dict(self.runs)))
        object.__setattr__(
            self, "summaries", tuple(MappingProxyType(dict(s)) for s in self.summaries)
        )

    @property
    def failed(self) -> dict[str, str]:
        """Controller -> why it failed (to import, to start, or mid-run), for the failed rows."""
        return {str(s["controller"]): str(s["failed"]) for s in self.summaries if s.get("failed")}

    @property
    def diverged(self) -> dict[str, Mapping[str, Any]]:
        """Controller -> its divergence (``time`` [s], ``reason``), for the diverged rows."""
        return {
            str(s["controller"]): s["diverged"]
            for s in self.summaries
            if s.get("diverged") and not s.get("failed")
        }

    def summary(self, controller: str) -> Mapping[str, Any]:
        """The row of ``controller``.

        Raises:
            KeyError: ``controller`` did not run here.
        """
        for s in self.summaries:
            if s["controller"] == controller:
                return s
        raise KeyError(f"{controller!r} is not one of {', '.join(self.controllers)}")

    def table(self) -> str:
        """The text ``fttpnn-pin compare`` prints on stdout after the runs: the line saying
        which engine ran at which control rate, then the table
        (:func:`~fttpnn_pin.commands.tables.format_table`)."""
        return what_ran_line(self.summaries) + "\n" + format_table(self.summaries)

    def plot(self, out: str | Path) -> list[Path]:
        """Write the figure set of the kept runs into ``out``
        (:func:`fttpnn_pin.viz.any_arm.write_figures`); returns the paths.

        Raises:
            ConfigError: no run was kept (``compare(..., keep_runs=True)``).
        """
        if not self.runs:
            raise ConfigError(
                "Comparison.plot: no run was kept; call compare(..., keep_runs=True)",
                key="keep_runs",
            )
        from ..viz.any_arm import write_figures  # matplotlib only when asked for

        return write_figures(self.runs, out)


def controller_names(
    controllers: str | Sequence[str] | None,
    scenario: Callable[[], Scenario],
    no_plugins: bool = False,
) -> list[str]:
    """The controllers ``compare`` runs.

    By default the paper's controllers (with the saturation-aware ``fttpnn_aw`` when the
    torque is limited), then every plugin registered or installed; ``"A,B"`` (or a list)
    names them; ``"-A,-B"`` takes every default but A and B (all names negated, or none);
    ``no_plugins`` leaves the plugins out of the default. A plugin that fails to import is
    kept: it is a row of the table.

    Args:
        controllers: ``None``, a comma list as ``--controllers`` takes it, or a sequence.
        scenario: the scenario, built when the defaults are needed (they depend on its
            torque limit); called after an explicit list's names are checked.
        no_plugins: leave the plugins out of the default.

    Raises:
        ConfigError: an empty or repeated name, an unknown one (listing the known ones), a
            list that mixes names and ``-names``, or a ``-name`` that is not a default.
    """
    if controllers is None:
        text, names = "", None
    elif isinstance(controllers, str):
        text, names = controllers, [p.strip() for p in controllers.split(",")]
    else:
        text, names = ",".join(controllers), [str(p).strip() for p in controllers]
    if names is not None and (not all(names) or len(set(names)) != len(names)):
        raise ConfigError(
            f"--controllers must be distinct controller names separated by commas, got '{text}'",
            key="controllers",
        )
    if names is not None and not any(name.startswith("-") for name in names):
        for name in names:
            with contextlib.suppress(PluginError):  # it fails to import: a row of the table
                controller_info(name)
        return names
    defaults = list(PAPER_CONTROLLERS)
    if scenario().actuator.torque_limit is not None:
        defaults.append("fttpnn_aw")
    if not no_plugins:
        defaults += plugin_names()
    if names is None:
        return defaults
    if not all(name.startswith("-") for name in names):
        raise ConfigError(
            f"--controllers '{text}' mixes names and -names; give the controllers "
            "to run (A,B) or the defaults to leave out (-A,-B), not both",
            key="controllers",
        )
    left_out = [name[1:].strip() for name in names]
    for name in left_out:
        if name not in defaults:
            raise ConfigError(
                f"--controllers: '-{name}' leaves out a controller that is not among the "
                f"defaults here ({', '.join(defaults)}); name one of them",
                key="controllers",
            )
    kept = [name for name in defaults if name not in left_out]
    if not kept:
        raise ConfigError(f"--controllers '{text}' leaves no controller to run", key="controllers")
    return kept


def check_tables(scenario: Scenario, names: Sequence[str]) -> None:
    """Refuse a ``[controllers.<name>]`` table no controller of the run reads and none known
    has (a misspelt plugin name would leave its parameters unread).

    Raises:
        ConfigError: naming the table and the known controllers.
    """
    for table in scenario.controllers.names():
        if table not in names and table not in known_controllers():
            raise ConfigError(
                f"[controllers.{table}]: no controller is called '{table}'; known: "
                f"{', '.join(known_controllers())}",
                key=f"controllers.{table}",
            )


class _Say:
    """Where the command's lines go: two streams, or nowhere (the API's default)."""

    def __init__(self, stdout: TextIO | None, stderr: TextIO | None) -> None:
        self.stdout, self.stderr = stdout, stderr

    def out(self, line: str) -> None:
        if self.stdout is not None:
            print(line, file=self.stdout)

    def err(self, line: str) -> None:
        if self.stderr is not None:
            print(line, file=self.stderr)

    def notices(self) -> None:
        """What plugins did that the package undid (a changed working directory)."""
        for line in plugin_notices():  # drained either way: the next run's are its own
            self.err(f"warning: {line}")


def run_controllers(
    scenario: Callable[[], Scenario],
    names: Sequence[str],
    *,
    per_controller: bool,
    out: str | Path | None,
    command: str = "compare",
    engine: str = "auto",
    plot: bool = False,
    keep_runs: bool = False,
    debug: bool = False,
    where: Path | None = None,
    stdout: TextIO | None = None,
    stderr: TextIO | None = None,
    progress: Progress | None = None,
) -> Comparison:
    """Simulate each controller of ``names`` on ``scenario()``, save each run, summarise.

    The checks come first, in this order: each name (an unknown one refused, a plugin that
    fails to import a failed row), the scenario, its ``[controllers.*]`` tables, the output
    folder, each controller's setup, the memory. The results folder is written under a
    staging name and moved into place whole.

    Args:
        scenario: builds the scenario (called once, after the names are checked).
        names: controllers to run, in order.
        per_controller: ``compare``: each run in ``OUT/<controller>/``, and a controller
            that fails or a run that diverges is a row (its folder holds only
            ``summary.json``); else ``simulate``: one run in ``OUT``, and either is raised.
        out: the results folder (relative: to ``where``); None: nothing is written.
        command: the command whose folder kind and marker are written.
        engine: ``compiled``, ``python`` or ``auto`` (:data:`fttpnn_pin.sim.engine.ENGINES`).
        plot: also write the figures into ``out`` (keeps the runs).
        keep_runs: keep the finished runs in the result (memory is checked for them all).
        debug: a plugin's failure also prints its traceback on ``stderr``.
        where: the working directory the command started in, taken before any plugin
            code ran (default: now).
        stdout: the command's progress lines (each run's, a divergence's); None: silent.
        stderr: its warnings, failures and the locked joints' line; None: silent.
        progress: called as each run advances.

    Returns:
        the :class:`Comparison`.

    Raises:
        ConfigError: bad input, before any run (``plot`` without ``out`` too).
        PluginError: ``simulate``'s plugin failed; ``compare``'s: every controller failed
            (the first failure).
        SimulationDiverged: ``simulate``'s run diverged.
    """
    where = Path.cwd() if where is None else where
    if engine not in ENGINES:
        raise ConfigError(f"engine {engine!r}: expected one of {', '.join(ENGINES)}", key="engine")
    say = _Say(stdout, stderr)
    failed: dict[str, PluginError] = {}
    for name in names:  # an unknown name or a plugin that fails to import: refused first
        try:
            controller_info(name)
        except PluginError as exc:  # compare: a plugin's own failure is its row, not an abort
            if not per_controller:
                raise
            failed[name] = exc
    built = scenario()
    check_tables(built, [name for name in names if name not in failed])
    if plot and out is None:
        raise ConfigError("plot needs an output folder (out)", key="out")
    target = None if out is None else check_output_folder(out, "--out", KINDS[command])
    arm = arm_for(built)
    prepared = {}
    for name in names:
        if name in failed:
            continue
        try:
            prepared[name] = prepare(built, name, arm)
        except PluginError as exc:  # its start() raised or refused the arm: likewise
            if not per_controller:
                raise
            failed[name] = exc
    if failed and not prepared:  # nothing would run: the first failure is the answer
        raise next(iter(failed.values()))
    say.notices()  # a constructor's or start()'s
    check_memory(built, arm, runs=len(names) if plot or keep_runs else 1)
    if arm.locked_joints:  # what was not simulated, said before the runs
        say.err(
            f"arm: {arm.n} joints, a {arm.task} task (m = {arm.m}) of {arm.tip_frame}; locked: "
            f"{', '.join(arm.locked_joints)}"
        )
    summaries: list[Mapping[str, Any]] = []
    runs: dict[str, Run] = {}
    figures: list[Path] = []

    def one(name: str, stage: Path | None) -> None:
        folder = None if stage is None else stage / name if per_controller else stage
        shown = None if target is None or folder is None or stage is None else (
            target / folder.relative_to(stage))  # fmt: skip
        try:
            if name in failed:
                raise failed[name]
            report = None if progress is None else _bound(progress, name)
            result = run_prepared(prepared[name], report, engine)
        except PluginError as exc:
            if not per_controller:
                raise
            if debug and exc.__cause__ is not None and say.stderr is not None:
                traceback.print_exception(exc.__cause__, file=say.stderr)
            summary: Mapping[str, Any] = {"controller": name, "diverged": None,
                                          "failed": str(exc)}  # fmt: skip
            _save_summary(folder, summary)
            say.err(f"{name}: failed: {exc}")
            summaries.append(summary)
            return
        except SimulationDiverged as exc:
            say.notices()
            if not per_controller:
                raise
            summary = scenario_divergence(built, name, exc)
            _save_summary(folder, summary)
            say.out(f"{name}: diverged at t = {exc.time:.4g} s ({exc.reason})")
            summaries.append(summary)
            return
        say.notices()
        summary = summarize(result)
        if folder is not None:
            result.save(folder, summary)
        summaries.append(summary)
        if plot or keep_runs:
            runs[name] = result
        to = "" if shown is None else f" -> {shown / 'run.npz'}"
        say.out(
            f"{name}: {result.meta['duration']:.4g} s simulated in {result.wall_time:.2f} s{to}"
        )

    if target is None:
        for name in names:
            one(name, None)
    else:
        with staged_folder(where / target, f"fttpnn-pin {command}") as stage:
            for name in names:
                one(name, stage)
            if plot and runs:
                from ..viz.any_arm import write_figures  # matplotlib only when asked for

                figures = [target / p.relative_to(stage) for p in write_figures(runs, stage)]
    return Comparison(
        scenario=built,
        controllers=tuple(names),
        summaries=tuple(summaries),
        runs=runs,
        out=target,
        figures=tuple(figures),
        warnings=tuple(limit_warnings(summaries)),
    )


def _bound(progress: Progress, name: str) -> Callable[[float], None]:
    return lambda fraction: progress(name, fraction)


def _save_summary(folder: Path | None, summary: Mapping[str, Any]) -> None:
    """A row without a run: its folder holds only ``summary.json`` (nothing without ``out``)."""
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_text(folder / "summary.json", json_text(summary))


def compare_with(
    scenario: Callable[[Sequence[str]], Scenario],
    controllers: str | Sequence[str] | None = None,
    *,
    overrides: Sequence[str] = (),
    tuned: Sequence[str | Path] = (),
    no_plugins: bool = False,
    **options: Any,
) -> Comparison:
    """:func:`compare` on a scenario built by ``scenario(overrides)`` (the command line's
    ``--config``, arm options and ``--duration``, then the given ``KEY=VALUE`` overrides).

    The order of the checks is the command's: the tuned folders (on the scenario with the
    overrides), the controllers' names, then :func:`run_controllers`' (``options``).
    """
    sets = list(overrides)
    if tuned:
        from ..scenario.toml_text import toml_value
        from ..tune import tuned_settings

        tuned_names, settings = tuned_settings(list(tuned), scenario(sets))
        # the tuned values first: an override given here still wins
        sets = [f"{k}={toml_value(v)}" for k, v in settings.items()] + sets
        if controllers is None:
            controllers = ",".join(tuned_names)

    def built() -> Scenario:
        return scenario(sets)

    names = controller_names(controllers, built, no_plugins)
    return run_controllers(built, names, per_controller=True, **options)


def compare(
    scenario: Scenario | str | Path | None = None,
    controllers: str | Sequence[str] | None = None,
    *,
    overrides: Sequence[str] = (),
    tuned: Sequence[str | Path] = (),
    duration: float | None = None,
    out: str | Path | None = None,
    engine: str = "auto",
    no_plugins: bool = False,
    plot: bool = False,
    keep_runs: bool = False,
    debug: bool = False,
    stdout: TextIO | None = None,
    stderr: TextIO | None = None,
    progress: Progress | None = None,
) -> Comparison:
    """Run every controller on one scenario, side by side: ``fttpnn-pin compare`` in Python.

    A controller that fails to import, to start or mid-run, and a run that diverges, are
    rows of the result (``failed``, ``diverged``); the others run.

    Example:
        >>> c = compare("paper", ["fttpnn", "pid"], duration=0.2)
        >>> print(c.table())  # the command's own table
        >>> c.summary("pid")["iae"]

    Args:
        scenario: a :class:`~fttpnn_pin.scenario.Scenario`, a scenario file or a shipped
            scenario's name (default: ``paper``).
        controllers: the controllers, in order (a list or ``"A,B"``); ``"-A,-B"`` (or
            ``["-A", "-B"]``): every default but these; default: the paper's, ``fttpnn_aw``
            when the torque is limited, then every plugin (:func:`controller_names`).
        overrides: ``KEY=VALUE`` scenario overrides, applied last (they win).
        tuned: ``fttpnn-pin tune`` results folders: each tune's controller at its best
            trial's values (:func:`fttpnn_pin.tune.tuned_settings`); default controllers:
            the tuned ones.
        duration: simulated time [s] (``timing.duration``; before ``overrides``).
        out: a results folder to write (``OUT/<controller>/run.npz`` and ``summary.json``,
            moved into place whole); None: nothing is written.
        engine: ``compiled``, ``python`` or ``auto`` (compiled if installed).
        no_plugins: leave the plugin controllers out of the default.
        plot: also write the figures into ``out`` (path, per-axis error, torque, joints).
        keep_runs: keep each finished :class:`~fttpnn_pin.sim.Run` in the result.
        debug: print a failed plugin's traceback on ``stderr``.
        stdout: a stream for the command's per-run lines (default: silent).
        stderr: a stream for its warnings and failures (default: silent).
        progress: ``progress(controller, fraction)`` as each run advances.

    Returns:
        the :class:`Comparison` (its :meth:`~Comparison.table` is the command's text).

    Raises:
        ConfigError: bad input (a name, an override, the folder, a tuned folder), before
            any run.
        PluginError: no controller could start (the first one's failure).
    """
    base = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if duration is not None:
        base = dataclasses.replace(base, timing=dataclasses.replace(base.timing, duration=duration))

    def build(sets: Sequence[str]) -> Scenario:
        return apply_overrides(base, list(sets)) if sets else base

    return compare_with(
        build, controllers, overrides=overrides, tuned=tuned, no_plugins=no_plugins,
        out=out, engine=engine, plot=plot, keep_runs=keep_runs, debug=debug,
        stdout=stdout, stderr=stderr, progress=progress,
    )  # fmt: skip

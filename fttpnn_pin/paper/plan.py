"""The runs of ``fttpnn-pin reproduce``, as data.

:func:`paper_plan` lists every simulation once: the four controllers on the paper's
scenario, the FTTP-NN sweeps over the preset boundary eta and the preset time T (Figures
10-11), the control-period study (FTTP-NN and PID at half and double the period, and
with twice the plant substeps), and, beyond the paper, the four controllers with a payload
landing on the tip, the paper's continuous-time setting and the real-arm robustness cases
(:mod:`fttpnn_pin.paper.robustness`), the whole arms (:mod:`fttpnn_pin.paper.whole_arms`);
and says how the studies use them. Nothing here runs.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..control.registry import COMPARED, PAPER_CONTROLLERS, REGISTRY
from ..scenario.core import Scenario
from ..study.execute import RunSpec
from .robustness import RobustCase, robustness_cases
from .whole_arms import WholeArmCase, whole_arm_cases

__all__ = [
    "CONTINUOUS",
    "ETA_VALUES",
    "PAYLOAD",
    "PERIODS",
    "PERIOD_CONTROLLERS",
    "T_VALUES",
    "Plan",
    "paper_plan",
]

ETA_VALUES = (0.75, 1.0, 1.5, 2.0)
"""Preset boundaries eta [-] of Figure 10; (14) with beta0 = 1, |e(0)| = 0.5 needs eta > 0.5.
Four values: the loop at 0.05 ms diverges for eta = 0.75, and three must remain."""
T_VALUES = (0.5, 1.0, 2.0)
"""Preset times T [s] of Figure 11."""
PERIODS = (2.5e-5, 1e-4)
"""Control periods [s] besides the default 0.05 ms: halved and doubled."""
PAYLOAD = (0.5, 4.0)
"""(mass [kg], time [s]) of the robustness case: the paper's source example adds 0.5 kg at
the tip at t = 4 s. Not in the paper's Section 4; reported beside it."""
PERIOD_CONTROLLERS = ("fttpnn", "pid")
"""The controllers of the control-period study."""

CONTINUOUS = ('timing.mode="continuous"',)
"""The override that runs a plan member in the paper's continuous-time setting."""
_LABELS = {name: REGISTRY[name].label for name in PAPER_CONTROLLERS}
"""Every registered controller runs once on the paper's scenario, labelled as in the figures."""


@dataclass(frozen=True)
class Plan:
    """All runs of the reproduction and how the studies use them.

    Attributes:
        runs: every simulation, each once.
        eta_sweep: (eta [-], run name), the default eta sharing the paper run.
        T_sweep: (T [s], run name).
        period_cases: (run name, controller, Ts [s], substeps, reference run name).
        payload_runs: (controller, run name) of the payload robustness case.
        continuous: (claims name, run name) of the continuous-time runs.
        eta_sweep_continuous: the eta sweep in continuous time.
        T_sweep_continuous: the T sweep in continuous time.
        robustness: the real-arm cases (:mod:`fttpnn_pin.paper.robustness`).
        whole_arms: the whole-arm cases (:mod:`fttpnn_pin.paper.whole_arms`).
    """

    runs: tuple[RunSpec, ...]
    eta_sweep: tuple[tuple[float, str], ...]
    T_sweep: tuple[tuple[float, str], ...]
    period_cases: tuple[tuple[str, str, float, int, str], ...]
    payload_runs: tuple[tuple[str, str], ...] = ()
    continuous: tuple[tuple[str, str], ...] = ()
    eta_sweep_continuous: tuple[tuple[float, str], ...] = ()
    T_sweep_continuous: tuple[tuple[float, str], ...] = ()
    robustness: tuple[RobustCase, ...] = ()
    whole_arms: tuple[WholeArmCase, ...] = ()

    def continuous_summaries(self, summaries: Mapping[str, Any]) -> dict[str, Any]:
        """The continuous-time runs' summaries under the names the claims read: ``fttpnn``,
        ``pid``, ``robust`` and the sweeps' members."""
        renamed = {claim: summaries.get(run) for claim, run in self.continuous}
        for _, name in (*self.eta_sweep_continuous, *self.T_sweep_continuous):
            renamed.setdefault(name, summaries.get(name))
        return renamed


def paper_plan(base: Scenario) -> Plan:
    """The runs of Section 4 (Figures 3-11) plus the control-period study, on ``base``.

    Args:
        base: the paper's scenario; a sweep value equal to its own shares the paper run.

    Returns:
        the plan; run names are unique and are the folders under ``runs/``.
    """
    runs = [RunSpec(c, c, (), f"{label}, paper scenario") for c, label in _LABELS.items()]
    eta_sweep, T_sweep = [], []
    for eta in ETA_VALUES:
        default = eta == base.funnel.eta_lo == base.funnel.eta_hi
        name = "fttpnn" if default else f"fttpnn_eta{eta:g}"
        if not default:
            sets: tuple[str, ...] = (f"funnel.eta_lo={eta!r}", f"funnel.eta_hi={eta!r}")
            runs.append(RunSpec(name, "fttpnn", sets, f"FTTP-NN, eta = {eta:g}"))
        eta_sweep.append((eta, name))
    for T in T_VALUES:
        name = "fttpnn" if T == base.funnel.T else f"fttpnn_T{T:g}"
        if name != "fttpnn":
            runs.append(RunSpec(name, "fttpnn", (f"funnel.T={T!r}",), f"FTTP-NN, T = {T:g} s"))
        T_sweep.append((T, name))
    ts0, sub0 = base.timing.control_period, base.timing.plant_substeps
    cases = []
    for c in PERIOD_CONTROLLERS:
        label = _LABELS[c]
        cases.append((c, c, ts0, sub0, c))
        for ts in PERIODS:
            name = f"{c}_Ts{ts * 1e3:g}ms"
            sets = (f"timing.control_period={ts!r}",)
            runs.append(RunSpec(name, c, sets, f"{label}, Ts = {ts * 1e3:g} ms"))
            cases.append((name, c, ts, sub0, c))
        name = f"{c}_substeps{2 * sub0}"
        sets = (f"timing.plant_substeps={2 * sub0}",)
        runs.append(RunSpec(name, c, sets, f"{label}, {2 * sub0} plant substeps"))
        cases.append((name, c, ts0, 2 * sub0, c))
    mass, when = PAYLOAD
    payload = []
    for c, label in _LABELS.items():
        sets = (f"payload.mass={mass!r}", f"payload.time={when!r}")
        text = f"{label}, {mass:g} kg payload at t = {when:g} s"
        runs.append(RunSpec(f"{c}_payload", c, sets, text))
        payload.append((c, f"{c}_payload"))
    # The paper's continuous-time setting: the compared controllers and both sweeps again.
    continuous = []
    for c in COMPARED:
        name = f"{c}_continuous"
        runs.append(RunSpec(name, c, CONTINUOUS, f"{_LABELS[c]}, continuous time"))
        continuous.append((c, name))
    by_name = {spec.name: spec for spec in runs}
    sweeps: list[list[tuple[float, str]]] = [[], []]
    for target, sweep in zip(sweeps, (eta_sweep, T_sweep), strict=True):
        for value, name in sweep:
            if name == "fttpnn":
                target.append((value, "fttpnn"))  # the continuous paper run, by its claims name
                continue
            cont = f"{name}_continuous"
            if cont not in by_name:
                spec = by_name[name]
                by_name[cont] = RunSpec(cont, "fttpnn", (*spec.overrides, *CONTINUOUS),
                                        f"{spec.label}, continuous time")  # fmt: skip
                runs.append(by_name[cont])
            target.append((value, cont))
    robust, robust_runs = robustness_cases()
    runs.extend(robust_runs)
    whole, whole_runs = whole_arm_cases()
    runs.extend(whole_runs)
    return Plan(
        tuple(runs), tuple(eta_sweep), tuple(T_sweep), tuple(cases), tuple(payload),
        tuple(continuous), tuple(sweeps[0]), tuple(sweeps[1]), robust, whole,
    )  # fmt: skip

"""The robustness section of ``fttpnn-pin reproduce``: the paper's method on a real arm.

One group of runs per real-arm model (docs/robustness.md): torque saturation over a range
of limits on the paper's arm (every controller, the paper's FTTP-NN beside our saturation-aware
variant ``fttpnn_aw``), sensor noise, encoder quantisation, measurement delay, plant mass
error, external disturbances, and the example arms with their URDF's effort limits, started
at the circle's centre (the paper's start) and on the path. Nothing here runs: the cases are
data, the report reads them back from the runs' summaries.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..control.registry import REGISTRY
from ..sim.metric_defs import label
from ..sim.outcome import feasibility_text
from ..study.execute import RunSpec
from ..study.measure import usable
from ..study.render import Table
from .report import fmt

__all__ = [
    "ARM_CASES",
    "DELAYS",
    "DISTURBANCES",
    "ENCODER_COUNTS",
    "MASS_SCALES",
    "NOISE_LEVELS",
    "TORQUE_LIMITS",
    "RobustCase",
    "robustness_cases",
    "robustness_table",
]

TORQUE_LIMITS = (100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0)
"""|tau_i| limits [N m] on the paper's arm; its unlimited FTTP-NN run peaks at about 6e4."""
SATURATED = ("fttpnn", "fttpnn_aw", "pid", "robust", "ctc")
"""The controllers of the saturation sweep and of the example arms."""
NOISE_LEVELS = (1e-5, 1e-4, 1e-3)
"""Standard deviations of the angle noise [rad]; the velocity noise is 10 times it [rad/s]."""
ENCODER_COUNTS = (4096, 65536)
"""Encoder counts per revolution (12 and 16 bits)."""
DELAYS = (1, 5)
"""Measurement delays [control periods] (0.05 and 0.25 ms)."""
MASS_SCALES = (0.5, 0.8, 1.5, 2.0)
"""The plant's links' mass and inertia over the URDF's [-]."""
DISTURBANCES: dict[str, tuple[str, ...]] = {
    "constant": ("disturbance.kind='step'", "disturbance.amplitude=20.0", "disturbance.time=4.0"),
    "sinusoid": ("disturbance.kind='sinusoid'", "disturbance.amplitude=20.0",
                 "disturbance.frequency=2.0"),
    "noise": ("disturbance.kind='noise'", "disturbance.amplitude=20.0",
              "disturbance.bandwidth=20.0"),
}  # fmt: skip
"""External joint torques [N m] on the paper's arm (its steady torques are a few tens)."""
ARM_CASES: dict[str, tuple[str, tuple[str, ...]]] = {
    "asr_centre": ("asr_twodof", ("initial.on_path=false",)),
    "asr_path": ("asr_twodof", ()),
    "ur5_centre": ("ur5_3dof", ("actuator.torque_limit='urdf'",)),
    "ur5_path": ("ur5_3dof", ("actuator.torque_limit='urdf'", "initial.on_path=true")),
}
"""Example arms with their URDF's effort limits: (shipped scenario, overrides)."""


@dataclass(frozen=True)
class RobustCase:
    """One run of the robustness section.

    Attributes:
        group: the real-arm model it tests (``saturation``, ``noise``, ...).
        setting: what was set, for the table (e.g. ``|tau| <= 500 N m``).
        value: the swept number (the limit, the noise level, ...) or None.
        run: the run's name (its folder under ``runs/``).
        controller: the controller's registry name.
    """

    group: str
    setting: str
    value: float | None
    run: str
    controller: str


def robustness_cases() -> tuple[tuple[RobustCase, ...], tuple[RunSpec, ...]]:
    """Every case and its run (``RunSpec.base`` names the shipped scenario it starts from)."""
    cases: list[RobustCase] = []
    runs: list[RunSpec] = []

    def add(group: str, setting: str, value: float | None, controller: str, name: str,
            sets: tuple[str, ...], base: str = "paper") -> None:  # fmt: skip
        label = f"{REGISTRY[controller].label}, {setting}"
        cases.append(RobustCase(group, setting, value, name, controller))
        # arrays only where a figure draws them: 10 s at 20 kHz is 28 MB a run
        keep = group == "example arm" and "centre" in setting
        runs.append(RunSpec(name, controller, sets, label, base, keep))

    for limit in TORQUE_LIMITS:
        for c in SATURATED:
            add("saturation", f"|tau| <= {limit:g} N m", limit, c, f"{c}_sat{limit:g}",
                (f"actuator.torque_limit={limit!r}",))  # fmt: skip
    for sd in NOISE_LEVELS:
        for c in ("fttpnn", "pid"):
            sets = (f"sensor.q_noise={sd!r}", f"sensor.dq_noise={10 * sd!r}")
            add("noise", f"q noise {sd:g} rad, dq noise {10 * sd:g} rad/s", sd, c,
                f"{c}_noise{sd:g}", sets)  # fmt: skip
    for counts in ENCODER_COUNTS:
        add("encoder", f"{counts} counts/rev", counts, "fttpnn", f"fttpnn_enc{counts}",
            (f"sensor.counts_per_rev={counts}",))  # fmt: skip
    for delay in DELAYS:
        add("delay", f"delay {delay} periods", delay, "fttpnn", f"fttpnn_delay{delay}",
            (f"sensor.delay={delay}",))  # fmt: skip
    for scale in MASS_SCALES:
        for c in ("fttpnn", "ctc"):
            add("mass error", f"plant mass x {scale:g}", scale, c, f"{c}_mass{scale:g}",
                (f"plant.mass_scale={scale!r}",))  # fmt: skip
    for kind, torque in DISTURBANCES.items():
        for c in ("fttpnn", "pid"):
            add("disturbance", f"{kind} 20 N m", None, c, f"{c}_dist_{kind}", torque)
    for case, (scenario, arm_sets) in ARM_CASES.items():
        start = "from the centre" if case.endswith("centre") else "on the path"
        for c in SATURATED:
            add("example arm", f"{scenario}, URDF limits, {start}", None, c, f"{c}_{case}",
                arm_sets, scenario)  # fmt: skip
    return tuple(cases), tuple(runs)


def robustness_table(cases: Sequence[RobustCase], summaries: Mapping[str, Any]) -> Table:
    """One row per case: funnel held? settling, steady error, saturation, joint limits, and
    whether a real arm could have performed the run (a funnel that held is no verdict alone)."""
    headers = (
        "model", "setting", "controller", "status", label("settling_time"),
        label("max_error_norm_after_T"), label("time_outside_funnel"), label("peak_torque_cmd"),
        label("peak_torque"), label("saturated_fraction"), "max |H_hat| / |H| [-]",
        "joint limits exceeded", label("feasible"),
    )  # fmt: skip
    rows = []
    for case in cases:
        s = summaries.get(case.run)
        head = (case.group, case.setting, case.controller)
        if not usable(s):
            reason = "missing" if s is None else f"diverged at t = {s['diverged']['time']:.4g} s"
            rows.append((*head, reason, *("-" for _ in headers[4:])))
            continue
        extra = s.get("extra") or {}
        limits = []
        if s.get("velocity_limit_violations"):
            limits.append(f"speed x{s['worst_velocity_ratio']:.3g}")
        if s.get("position_limit_violations"):
            limits.append(f"angle +{s['worst_position_excess']:.3g} rad")
        rows.append(
            (
                *head,
                "ok",
                fmt(s["settling_time"], "never"),
                fmt(s["max_error_norm_after_T"]),
                fmt(s["time_outside_funnel"]),
                fmt(s["peak_torque_cmd"]),
                fmt(s["peak_torque"]),
                fmt(100 * s["saturated_fraction"]),
                fmt(extra.get("estimate_growth")),
                ", ".join(limits) or "no",
                feasibility_text(s),
            )
        )
    note = (
        "Every run 10 s, sampled at 20 kHz. ||e||: the Euclidean norm of the error "
        "(docs/metrics.md). time outside funnel: total time with some |e_i| "
        "outside (13); 0 means the prescribed performance held. tau_cmd: the controller's "
        "command, tau: the torque applied after the actuator; saturated: share of samples "
        "at which the plant got another torque than commanded. max |H_hat| / |H|: the largest "
        "Frobenius norm of the network's inertia estimate over the true one's (FTTP-NN only), "
        "how far the weights drift. Joint limits: the URDF's, monitored, not enforced. "
        "feasible: within the URDF's velocity, position and effort limits and no torque "
        "chatter (no: the reasons with their worst values; docs/robustness.md)."
    )
    return Table("Robustness: the method on a real arm", headers, tuple(rows), note)

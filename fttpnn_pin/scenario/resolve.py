"""Which arm a scenario, or a saved run, means."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import ModelError, RunFileError
from ..model.arm import Arm, load_arm
from .core import Scenario
from .parts import ArmConfig

__all__ = ["arm_for", "arm_from_meta", "load_arm_config"]


def arm_for(scenario: Scenario, with_visuals: bool = False) -> Arm:
    """Load the arm a scenario names (the shipped paper arm when ``arm.urdf`` is empty)."""
    return load_arm_config(scenario.arm, with_visuals)


def load_arm_config(cfg: ArmConfig, with_visuals: bool = False) -> Arm:
    """Load the arm an :class:`ArmConfig` describes (empty fields: the defaults of load_arm)."""
    return load_arm(
        cfg.urdf or None,
        tip_frame=cfg.tip_frame or None,
        gravity=cfg.gravity or None,
        with_visuals=with_visuals,
        tip_offset=cfg.tip_offset or None,
        joints=cfg.joints or None,
        locked_q=cfg.locked_q or None,
        task=cfg.task or None,
    )


def arm_from_meta(meta: dict[str, Any], with_visuals: bool = True) -> Arm:
    """Reload the arm a saved run used, from its metadata (for replay and re-integration).

    Raises:
        RunFileError: the run's URDF is gone or no longer loads.
    """
    scenario = meta.get("scenario")
    arm_table = scenario.get("arm") if isinstance(scenario, dict) else None
    if not isinstance(arm_table, dict):
        raise RunFileError(
            "the run's meta has no scenario.arm table; it was not written by fttpnn-pin"
        )
    urdf = meta.get("urdf", "")
    if not Path(urdf).is_file():
        raise RunFileError(f"the run's URDF {urdf!r} is gone; restore it or re-run the simulation")
    try:
        return load_arm(
            urdf,
            tip_frame=arm_table.get("tip_frame") or None,
            gravity=meta.get("gravity") or None,
            with_visuals=with_visuals,
            tip_offset=tuple(arm_table.get("tip_offset") or ()) or None,
            joints=tuple(arm_table.get("joints") or ()) or None,
            locked_q=tuple(arm_table.get("locked_q") or ()) or None,
            task=arm_table.get("task") or None,
        )
    except ModelError as exc:
        raise RunFileError(f"the run's arm no longer loads: {exc}") from None

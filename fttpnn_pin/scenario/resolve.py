"""Which arm a scenario, or a saved run, means.

A process keeps the last :data:`ARMS` arms a scenario named (:func:`load_arm_config`): the
runs of a study load their arm once per worker, and the path checks kept by
:func:`fttpnn_pin.sim.setup.prepare` key on the arm object. The key is the arm section's
exact ``repr`` and the URDF file's bytes, so an edited URDF is loaded afresh. An
:class:`~fttpnn_pin.model.arm.Arm` is frozen and nothing changes its model in place (the
plant's variants copy it: :mod:`fttpnn_pin.sim.real_arm`), so runs may share one.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path
from typing import Any

from ..errors import ModelError, RunFileError
from ..model.arm import Arm, load_arm, paper_urdf
from ..model.urdf import resolve_urdf_path
from .core import Scenario
from .parts import ArmConfig

__all__ = ["ARMS", "arm_for", "arm_from_meta", "load_arm_config"]

ARMS = 8
"""Arms a process keeps loaded (:func:`load_arm_config`)."""


def arm_for(scenario: Scenario, with_visuals: bool = False) -> Arm:
    """Load the arm a scenario names (the shipped paper arm when ``arm.urdf`` is empty)."""
    return load_arm_config(scenario.arm, with_visuals)


def load_arm_config(cfg: ArmConfig, with_visuals: bool = False) -> Arm:
    """Load the arm an :class:`ArmConfig` describes (empty fields: the defaults of load_arm),
    or return the one loaded earlier in this process from the same section and URDF bytes."""
    try:
        path = paper_urdf() if not cfg.urdf else resolve_urdf_path(cfg.urdf)
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except (OSError, ModelError):  # load_arm says what is wrong, in its words
        return _load(cfg, with_visuals)
    return _kept_arm(repr(cfg), cfg, with_visuals, digest)


@functools.lru_cache(maxsize=ARMS)
def _kept_arm(key: str, cfg: ArmConfig, with_visuals: bool, urdf_sha256: str) -> Arm:
    """:func:`_load`, once per exact arm section (``key``) and URDF content."""
    return _load(cfg, with_visuals)


def _load(cfg: ArmConfig, with_visuals: bool) -> Arm:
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

"""Synthetic runs for the replay tests, and a decoder for meshcat's exported scenes.

The runs are kinematically honest (x is the arm's forward kinematics of q) but need no
simulator: the arm sweeps smoothly while xd goes round a circle, and the funnel narrows
exponentially, like the paper's bounds (13).
"""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import umsgpack

from fttpnn_pin.model import PAPER_GRAVITY, Arm, load_arm, paper_urdf, robot_data_dir
from fttpnn_pin.sim.results import Run

__all__ = [
    "PAPER_VISUALS",
    "clip_track",
    "double_pendulum_urdf",
    "positions",
    "save_run",
    "scene_commands",
    "synthetic_run",
]


PAPER_VISUALS = ("base_0", "link1_0", "link1_1", "link2_0", "link2_1", "tip_0")
"""Pinocchio's names for the paper URDF's visual geometry."""


def double_pendulum_urdf() -> Path:
    """example-robot-data's double pendulum (STL meshes behind package:// paths)."""
    return robot_data_dir() / "double_pendulum_description" / "urdf" / "double_pendulum.urdf"


def synthetic_run(
    duration: float = 6.0,
    period: float = 0.001,
    urdf: Path | None = None,
    gravity: tuple[float, float, float] = PAPER_GRAVITY,
    controller: str = "fttpnn",
    amplitude: float = 0.9,
    joints: tuple[str, ...] | None = None,
) -> Run:
    """A smooth sweep of the arm with a circular desired path and a narrowing funnel.

    Args:
        duration: run length [s].
        period: control period Ts [s] (one sample per period).
        urdf: the arm's URDF; None for the paper's arm.
        gravity: world gravity stored in the meta [m/s^2].
        controller: name stored in the meta.
        amplitude: joint sweep amplitude [rad].
        joints: the joints kept (``arm.joints``); None for the tip's chain.
    """
    path = paper_urdf() if urdf is None else Path(urdf)
    arm: Arm = load_arm(path, None, gravity, joints=joints)
    t = np.arange(round(duration / period) + 1) * period
    phase = 2 * np.pi * t / duration
    sweeps = [amplitude * np.sin(phase), 1.2 + amplitude * 0.6 * np.sin(2 * phase)]
    sweeps += [0.5 + 0.3 * amplitude * np.cos(phase)] * (arm.n - 2)  # a 3-joint arm's third
    q = np.column_stack(sweeps[: arm.n])
    dq = np.gradient(q, t, axis=0)
    data = arm.new_data()
    x = np.array([arm.tip_position(data, qk) for qk in q])
    dx = np.gradient(x, t, axis=0)
    center = x.mean(axis=0)
    radius = 0.3 * float(np.ptp(x, axis=0).max())
    circle = [np.cos(phase), np.sin(phase), np.zeros_like(phase)][: arm.m]
    xd = center + radius * np.column_stack(circle)
    dxd = np.gradient(xd, t, axis=0)
    e = xd - x
    beta = (float(np.abs(e).max()) * 1.5 - 0.02) * np.exp(-t / (duration / 4)) + 0.02
    hi = np.repeat(beta[:, None], arm.m, axis=1)
    arrays = {
        "t": t,
        "q": q,
        "dq": dq,
        "tau": np.zeros_like(q),
        "x": x,
        "dx": dx,
        "xd": xd,
        "dxd": dxd,
        "e": e,
        "bound_lo": -hi,
        "bound_hi": hi,
        "eps": np.zeros_like(e),
    }
    meta: dict[str, Any] = {
        "controller": controller,
        "control_period": period,
        "plant_substeps": 1,
        "plant_integrator": "rk4",
        "urdf": str(path),
        "tip_frame": arm.tip_frame,
        "gravity": list(gravity),
        "workspace_rows": list(arm.rows),
        "scenario": {
            "name": "synthetic",
            "arm": {"urdf": str(path), "joints": list(joints or ())},
            "funnel": {"T": duration / 2},  # what the plots' steady window needs
        },
        "version": "test",
    }
    return Run(arrays=arrays, meta=meta)


def save_run(run: Run, directory: Path) -> Path:
    """Save ``run`` into ``directory`` and return the run.npz path."""
    return run.save(directory)


def positions(geometry_object: dict[str, Any]) -> np.ndarray:
    """The (N, 3) vertex positions [m] of a meshcat line object's first geometry."""
    array = geometry_object["geometries"][0]["data"]["attributes"]["position"]["array"]
    return np.frombuffer(array.data, dtype=np.float32).reshape(-1, 3).astype(float)


def clip_track(commands: list[dict[str, Any]], path: str, track: str) -> np.ndarray:
    """The values of one animation track (e.g. ``/meshcat/funnel``, ``.position``), (K, 3)."""
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    clip = next(a["clip"] for a in anim["animations"] if a["path"] == path)
    keys = next(t["keys"] for t in clip["tracks"] if t["name"] == track)
    return np.array([k["value"] for k in keys], dtype=float)


_COMMAND = re.compile(
    r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)'
    r'|fttpnnCommand\((\{.*\}), "([0-9a-f]{64})"\)\);$',
    re.MULTILINE,
)
_MESHES = re.compile(r"^var fttpnnMeshes = (\{.*\});$", re.MULTILINE)


def scene_commands(html: str) -> list[dict[str, Any]]:
    """Decode the meshcat commands embedded in a static page (or a server's scene), in
    order; a command whose mesh file the page shares (``share_meshes``) gets it back."""
    found = _MESHES.search(html)
    meshes = json.loads(found.group(1)) if found else {}
    commands = []
    for packed, command, key in _COMMAND.findall(html):
        if packed:
            commands.append(umsgpack.unpackb(base64.b64decode(packed)))
            continue
        decoded = json.loads(command)
        decoded["object"]["object"].update(meshes[key])
        commands.append(decoded)
    return commands

"""Write the v1 run files of tests/data/run_v1/ (tests/test_run_file_v2.py).

They were written by the run-file v1 code (``Run.save`` at commit 1701b7c: a zlib-compressed
npz holding every array) with::

    .venv/bin/python scripts/run_v1_fixtures.py tests/data/run_v1

Each is a short run (a few ms to 0.05 s, under 300 kB) of one case the v2 layout must
rebuild to the bit: the paper arm's FTTP-NN on both engines, PID on a saturating torque
limit (``tau_cmd`` differs from ``tau``), sensor noise (the controller's eps is not the
funnel's transform of the true e), a disturbance (``tau_ext``), the whole UR5's pose task
and the redundant whole UR5 (``nullspace_drift``). Run with the current code it writes the
current format: the committed v1 files are kept as they were made.
"""

from __future__ import annotations

import sys
from pathlib import Path

from fttpnn_pin import apply_overrides, load_scenario, simulate, summarize

CASES: dict[str, tuple[str, str, str, list[str]]] = {
    # name: (scenario, controller, engine, overrides)
    "paper_fttpnn_python": ("paper", "fttpnn", "python", ["timing.duration=0.05"]),
    "paper_fttpnn_compiled": ("paper", "fttpnn", "compiled", ["timing.duration=0.05"]),
    "paper_pid_saturated": (
        "paper", "pid", "compiled", ["timing.duration=0.05", "actuator.torque_limit=20.0"],
    ),
    "paper_fttpnn_noise": (
        "paper", "fttpnn", "python", ["timing.duration=0.02", "sensor.q_noise=1e-4",
                                      "sensor.dq_noise=1e-3"],
    ),
    "paper_fttpnn_disturbance": (
        "paper", "fttpnn", "compiled", ["timing.duration=0.05", 'disturbance.kind="sinusoid"',
                                        "disturbance.amplitude=5.0", "disturbance.frequency=20.0"],
    ),
    "ur5_pose_fttpnn": ("ur5_pose", "fttpnn", "python", ["timing.duration=0.005"]),
    "ur5_pose_pid_compiled": ("ur5_pose", "pid", "compiled", ["timing.duration=0.005"]),
    "ur5_fttpnn_nullspace": ("ur5", "fttpnn", "python", ["timing.duration=0.01"]),
}  # fmt: skip


def main(out: Path) -> None:
    for name, (scenario_name, controller, engine, overrides) in CASES.items():
        scenario = apply_overrides(load_scenario(scenario_name), overrides)
        run = simulate(scenario, controller, engine=engine)
        path = run.save(out / name, summarize(run))
        print(f"{name}: {path.stat().st_size / 1e3:.0f} kB")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "tests/data/run_v1"))

"""Check a URDF before controlling it: does Pinocchio's model of it have what FTTP-NN needs?

    python examples/check_my_urdf.py [URDF] [--tip-frame NAME] [--tip-offset X Y Z]

With no URDF, checks example-robot-data's double pendulum as the shipped ``double_pendulum``
scenario loads it (its URDF has no frame at the end of link 2, so the scenario controls a
point 0.2 m along it). The checks are the model-independent ones the controller relies on:
Pinocchio's J and Jdot against finite differences of its own kinematics, Properties 1-2 and
eq. (50) on its own motion. Whether the paper's closed forms (54)-(58) describe the arm too
is a different question: ``fttpnn-pin validate --urdf ... --params urdf``.
"""

from __future__ import annotations

import argparse

from fttpnn_pin import arm_for, load_arm, load_scenario
from fttpnn_pin.validate import format_report, validate_arm


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("urdf", nargs="?", help="default: the double_pendulum scenario's arm")
    parser.add_argument("--tip-frame", default=None)
    parser.add_argument("--tip-offset", type=float, nargs=3, metavar=("X", "Y", "Z"))
    parser.add_argument("--samples", type=int, default=200)
    args = parser.parse_args()

    if args.urdf is None:
        arm = arm_for(load_scenario("double_pendulum"))
    else:
        arm = load_arm(args.urdf, tip_frame=args.tip_frame, tip_offset=args.tip_offset)
    print(
        f"{arm.urdf_path.name}: {arm.n} joints, tip frame '{arm.tip_frame}', "
        f"workspace rows {arm.rows}, gravity {arm.gravity.tolist()}"
    )
    report = validate_arm(arm, None, samples=args.samples, seed=0, params_label="none")
    print(format_report(report))


if __name__ == "__main__":
    main()

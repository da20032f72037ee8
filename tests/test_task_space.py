"""``validate`` and ``scale`` say what the task's coordinates x are: world axes, plane, tip.

Each statement is checked against Pinocchio's kinematics, not against the text that prints
it: the named world axes are the tip's world coordinates x is made of, a planar task's
normal is the world axis along which the tip never moves (and the joint axes lie), a pose's
last three coordinates are log3 of the named frame's rotation, and an offset tip is the named
point of the named frame.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from fttpnn_pin.cli import main
from fttpnn_pin.model import joint_axes_world, load_arm, task_view
from fttpnn_pin.model.arm import Arm

SO101 = "package://example-robot-data/robots/so_arm_description/urdf/so101.urdf"
SO101_SLICE = ["--urdf", SO101, "--joints", "shoulder_lift,elbow_flex"]
UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
UR5_THREE = ["--urdf", UR5, "--tip-frame", "tool0",
             "--joints", "shoulder_pan_joint,shoulder_lift_joint,elbow_joint"]  # fmt: skip
PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
PANDA_POSE = ["--urdf", PANDA, "--tip-frame", "panda_hand", "--task", "pose"]
AXES = "xyz"


def validate(capfd: pytest.CaptureFixture[str], *argv: str) -> tuple[dict, list[str]]:
    """``validate --json`` and the text report of the same arm (few states: the header)."""
    params = [] if "--params" in argv else ["--params", "urdf"]
    args = ["validate", *argv, *params, "--samples", "5"]
    main([*args, "--json"])
    report = json.loads(capfd.readouterr().out)
    main(args)
    return report, capfd.readouterr().out.splitlines()


def arm_of(argv: list[str]) -> Arm:
    """The arm the command line names, loaded here directly."""
    opts = dict(zip(argv[::2], argv[1::2], strict=True))
    offset = opts.get("--tip-offset")
    return load_arm(
        opts["--urdf"],
        opts.get("--tip-frame"),
        tip_offset=None if offset is None else tuple(float(v) for v in offset.split(",")),
        joints=tuple(opts["--joints"].split(",")) if "--joints" in opts else None,
        task=opts.get("--task"),
    )


def assert_says_what_x_is(arm: Arm, space: dict) -> None:
    """The JSON's task space against Pinocchio's forward kinematics at random states."""
    data = arm.new_data()
    base = arm.model.getFrameId(space["tip_base"])
    worlds = []
    for q in np.random.default_rng(3).uniform(-np.pi, np.pi, (20, arm.n)):
        x = arm.tip_coordinates(data, q)
        placement = data.oMf[base]
        world = placement.act(np.asarray(space["tip_offset"], dtype=float))
        worlds.append(world)
        assert len(space["coordinates"]) == len(space["units"]) == x.size
        for value, name, unit in zip(x, space["coordinates"], space["units"], strict=True):
            if name in AXES:
                assert unit == "m" and value == pytest.approx(world[AXES.index(name)], abs=1e-12)
        if arm.pose:
            assert (
                space["coordinates"][3:] == ["rx", "ry", "rz"] and space["units"][3:] == ["rad"] * 3
            )
            assert np.allclose(x[3:], pin.log3(placement.rotation), atol=1e-12)
    spread = np.ptp(np.array(worlds), axis=0)
    if space["plane_normal"] is None:
        assert space["task"] != "planar" and np.all(spread > 1e-3)
        return
    k = AXES.index(space["plane_normal"])
    # the tip stays in the plane: to 1e-4 of its sweep (the SO-101's joint axes are 7e-6 rad
    # off world y, from the pi its URDF writes as 3.14159; it leaves the plane by 5 um)
    in_plane = np.delete(spread, k)
    assert spread[k] < 1e-4 * in_plane.min() and np.all(in_plane > 1e-3)
    axes = joint_axes_world(arm.model)
    assert np.allclose(np.abs(axes[:, k]), np.linalg.norm(axes, axis=1))  # the joint axes: normal


def header(lines: list[str], key: str) -> str:
    return next(line for line in lines if line.startswith(f"{key:<12}"))[12:]


@pytest.mark.parametrize(
    ("argv", "axes", "normal", "seen"),
    [
        ([], ["x", "y"], "z", "world x to the right, y up, seen from +z"),
        (SO101_SLICE, ["x", "z"], "y", "world x to the right, z up, seen from -y"),
    ],
    ids=["paper-arm", "so101-slice"],
)
def test_validate_names_the_plane_and_its_normal(
    capfd: pytest.CaptureFixture[str], argv: list[str], axes: list[str], normal: str, seen: str
) -> None:
    report, lines = validate(capfd, *argv, *([] if argv else ["--params", "paper"]))
    space = report["task_space"]
    assert (space["task"], space["axes"], space["plane_normal"]) == ("planar", axes, normal)
    assert_says_what_x_is(arm_of(argv) if argv else load_arm(), space)
    plane = "-".join(axes)
    assert header(lines, "task").startswith(
        f"planar: x = ({', '.join(axes)}) [m], the tip's position in the world {plane} plane "
        f"(its normal: world {normal}, the joint axes); m = 2 coordinates"
    )
    assert header(lines, "view") == f"path plot and replay: {seen}"
    assert header(lines, "tip frame") == f"{report['tip_frame']} (its origin)"


def test_validate_names_a_three_d_position_task(capfd: pytest.CaptureFixture[str]) -> None:
    report, lines = validate(capfd, *UR5_THREE)
    space = report["task_space"]
    assert (space["task"], space["coordinates"], space["plane_normal"]) == (
        "position", ["x", "y", "z"], None)  # fmt: skip
    assert_says_what_x_is(arm_of(UR5_THREE), space)
    assert header(lines, "task").startswith(
        "position: x = (x, y, z) [m], the tip's position along world x, y, z; m = 3"
    )
    assert header(lines, "tip frame") == "tool0 (its origin)"


def test_validate_names_a_pose_tasks_coordinates(capfd: pytest.CaptureFixture[str]) -> None:
    report, lines = validate(capfd, *PANDA_POSE)
    space = report["task_space"]
    assert space["coordinates"] == ["x", "y", "z", "rx", "ry", "rz"]
    assert space["units"] == ["m"] * 3 + ["rad"] * 3
    assert_says_what_x_is(arm_of(PANDA_POSE), space)
    assert "then (rx, ry, rz) [rad], its orientation: the rotation vector log3(R)" in header(
        lines, "task"
    )


def test_validate_names_an_offset_tip(capfd: pytest.CaptureFixture[str]) -> None:
    argv = [*SO101_SLICE, "--tip-offset", "0.01,-0.02,0.03"]
    report, lines = validate(capfd, *argv)
    space = report["task_space"]
    assert (space["tip_frame"], space["tip_base"]) == (
        "gripper_frame_link_offset", "gripper_frame_link")  # fmt: skip
    assert space["tip_offset"] == [0.01, -0.02, 0.03]
    assert_says_what_x_is(arm_of(argv), space)
    assert header(lines, "tip frame") == (
        "gripper_frame_link_offset: the point (0.01, -0.02, 0.03) m in frame "
        "gripper_frame_link's coordinates"
    )


def test_the_check_catches_a_wrong_normal_or_offset() -> None:
    """The oracle above fails on a task space that misnames the plane or the point."""
    arm = arm_of(SO101_SLICE)
    good = arm.task_space.to_dict()
    assert_says_what_x_is(arm, good)
    for wrong in ({"plane_normal": "z"}, {"coordinates": ["z", "x"]}, {"tip_offset": [0, 0, 0.01]}):
        with pytest.raises(AssertionError):
            assert_says_what_x_is(arm, {**good, **wrong})


@pytest.mark.parametrize("rows", [(0, 1), (0, 2), (1, 2), (0, 1, 2)])
def test_the_view_is_right_handed_and_draws_x1_right_x2_up(rows: tuple[int, ...]) -> None:
    view = task_view(rows)
    basis = view.basis
    assert np.allclose(basis.T @ basis, np.eye(3)) and np.linalg.det(basis) == pytest.approx(1)
    if len(rows) == 2:  # what a plot of x_2 against x_1 shows
        assert np.allclose(view.right, np.eye(3)[rows[0]])
        assert np.allclose(view.up, np.eye(3)[rows[1]])
    else:  # oblique, world z upward on screen
        assert view.up[2] > 0.8 and view.toward[2] > 0


@pytest.mark.parametrize("argv", [[], SO101_SLICE, PANDA_POSE], ids=["paper", "so101", "pose"])
def test_scale_and_validate_say_the_same(
    capfd: pytest.CaptureFixture[str], argv: list[str]
) -> None:
    """One source: scale's header and stderr carry validate's task clause, tip and view."""
    report, lines = validate(capfd, *argv, *([] if argv else ["--params", "paper"]))
    assert main(["scale", *argv, "--no-check"]) == 0
    out, err = capfd.readouterr()
    comments = [line.removeprefix("# ") for line in out.splitlines() if line.startswith("# ")]
    task = next(line for line in comments if line.startswith("Task: "))
    what = task.split("): ", 1)[1].removesuffix(".")
    assert header(lines, "task").startswith(f"{report['task']}: {what}")
    assert f"Tip frame: {header(lines, 'tip frame')}." in comments
    assert f"View (path plot and replay): {header(lines, 'view').split(': ', 1)[1]}." in comments
    assert f", {what}, of tip frame {report['tip_frame']} " in err

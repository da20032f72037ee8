"""Scenario files, overrides and validation."""

from __future__ import annotations

import dataclasses

import pytest

from fttpnn_pin.errors import ConfigError
from fttpnn_pin.scenario import (
    apply_overrides,
    load_scenario,
    paper_scenario,
    scenario_from_dict,
    scenario_to_dict,
)


def test_paper_scenario_has_the_papers_values() -> None:
    s = paper_scenario()
    g = s.fttpnn
    assert (g.K, g.Es, g.Lambda, g.A, g.B, g.C, g.nodes, g.width) == (
        30,
        0.5,
        15,
        2.0,
        0.10,
        5.0,
        7,
        10,
    )
    assert (g.centre_min, g.centre_max) == (-1.5, 1.5)
    assert s.trajectory.centre == (1.0, 1.0) and s.trajectory.radius == 0.5
    assert s.initial.x0 == (1.0, 1.0) and s.initial.dx0 == (0.0, 0.0)
    assert s.funnel.T == 1.0 and s.timing.duration == 10.0
    assert s.arm.gravity == (0.0, -9.8, 0.0)


def test_dict_round_trip_and_replace() -> None:
    s = paper_scenario()
    assert scenario_from_dict(scenario_to_dict(s)) == s
    t = dataclasses.replace(s, funnel=dataclasses.replace(s.funnel, T=0.5))
    assert t.funnel.T == 0.5 and s.funnel.T == 1.0


def test_overrides() -> None:
    s = apply_overrides(
        paper_scenario(),
        ["fttpnn.K=40", "funnel.T=2", "arm.urdf=/a b.urdf", "fttpnn.transform=false"],
    )
    assert s.fttpnn.K == 40.0 and isinstance(s.fttpnn.K, float)
    assert s.funnel.T == 2.0 and s.arm.urdf == "/a b.urdf" and s.fttpnn.transform is False


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("fttpnn.K", "section.key=value"),
        ("K=3", "section.key=value"),
        ("fttpnn.Kp=3", "unknown key 'fttpnn.Kp'"),
        ("nosuch.K=3", "unknown scenario section"),
        ("timing.control_period=0", "timing.control_period"),
        ("timing.plant_substeps=1.5", "plant_substeps"),
        ("fttpnn.transform=2", "true or false"),
        ("initial.x0=[1.0]", "initial.x0"),
        ("trajectory.radius=-1", "trajectory.radius"),
        ("arm.gravity=[0, 1]", "arm.gravity"),
    ],
)
def test_bad_overrides_name_the_problem(override: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match) as info:
        apply_overrides(paper_scenario(), [override])
    assert "\n" not in str(info.value)


def test_files(tmp_path) -> None:
    good = tmp_path / "s.toml"
    good.write_text('name = "mine"\n[funnel]\nT = 2\n[timing]\nduration = 3.0\n')
    s = load_scenario(good)
    assert s.name == "mine" and s.funnel.T == 2.0 and s.timing.duration == 3.0
    assert s.fttpnn == paper_scenario().fttpnn.__class__()  # unspecified sections: defaults
    bad = tmp_path / "bad.toml"
    bad.write_text("[funnel\nT = 2\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_scenario(bad)
    with pytest.raises(ConfigError, match="not found"):
        load_scenario(tmp_path / "missing.toml")


def test_shipped_scenarios_by_name() -> None:
    from fttpnn_pin.scenario import shipped_scenarios

    assert {"paper", "double_pendulum", "ur5_3dof"} <= set(shipped_scenarios())
    assert load_scenario("paper") == paper_scenario()
    assert load_scenario("ur5_3dof").trajectory.dim == 3
    with pytest.raises(ConfigError, match="one of: asr_twodof, double_pendulum"):
        load_scenario("nonesuch")

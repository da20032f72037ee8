"""Expanding a study: paired draws, ids from content, seeds that do not depend on order."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from test_study_file import GOOD

from fttpnn_pin.errors import ConfigError
from fttpnn_pin.scenario.core import scenario_to_dict
from fttpnn_pin.study.expand import expand, run_id
from fttpnn_pin.study.study_file import load_study


@pytest.fixture
def spec(tmp_path: Path):
    path = tmp_path / "s.toml"
    path.write_text(GOOD)
    return load_study(path)


def test_every_run_once_in_order(spec) -> None:
    runs = expand(spec)
    assert len(runs) == spec.runs == 48
    assert [r.index for r in runs] == list(range(48))
    assert len({r.id for r in runs}) == 48
    # point, then repetition, then controller
    assert [r.controller for r in runs[:4]] == ["fttpnn", "pid", "fttpnn", "pid"]
    assert [r.repetition for r in runs[:4]] == [0, 0, 1, 1]
    for r in runs:
        assert r.scenario.actuator.torque_limit == dict(r.point)["actuator.torque_limit"]
        assert dict(r.point)["fttpnn.K"] == r.scenario.fttpnn.K
        assert r.scenario.plant.mass_scale == dict(r.drawn)["plant.mass_scale"]
        assert r.id == run_id(r.scenario, r.controller)


def test_controllers_see_the_same_draws(spec) -> None:
    runs = expand(spec)
    for a, b in zip(runs[::2], runs[1::2], strict=True):
        assert (a.point, a.repetition, a.drawn) == (b.point, b.repetition, b.drawn)
        assert scenario_to_dict(a.scenario) == scenario_to_dict(b.scenario)
        assert a.id != b.id


def test_draws_follow_their_distributions(spec) -> None:
    many = expand(dataclasses.replace(spec, seeds=400, controllers=("pid",)))
    masses = [dict(r.drawn)["plant.mass_scale"] for r in many]
    assert min(masses) >= 0.7 and max(masses) < 1.3
    assert abs(sum(masses) / len(masses) - 1.0) < 0.02
    kinds = {dict(r.drawn)["disturbance.kind"] for r in many}
    assert kinds == {"none", "sinusoid"}
    seeds = [r.scenario.seed for r in many]
    assert len(set(seeds)) == len(seeds)  # every repetition its own noise seed


def test_more_seeds_keep_the_first_runs(spec) -> None:
    few = {r.id for r in expand(spec)}
    more = expand(dataclasses.replace(spec, seeds=6))
    assert few <= {r.id for r in more}  # a rerun with more seeds resumes the earlier ones
    assert [r.id for r in expand(spec)] == [r.id for r in expand(spec)]
    other = expand(dataclasses.replace(spec, seed=1))
    assert not few & {r.id for r in other}


def test_a_drawn_value_the_scenario_refuses_is_named(spec) -> None:
    from fttpnn_pin.study.study_file import Distribution

    bad = dataclasses.replace(
        spec, random=(("sensor.q_noise", Distribution("normal", (0.0, 1.0))),)
    )
    with pytest.raises(ConfigError, match=r"repetition \d+ of grid point .* draws") as info:
        expand(bad)
    assert info.value.key == "sensor.q_noise"

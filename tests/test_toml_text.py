"""A scenario written as TOML reads back as the same scenario."""

from __future__ import annotations

import math

import pytest
import tomllib
from hypothesis import given, settings
from hypothesis import strategies as st

from fttpnn_pin import apply_overrides, load_scenario, paper_scenario, scenario_from_dict
from fttpnn_pin.scenario import shipped_scenarios
from fttpnn_pin.scenario.toml_text import scenario_to_toml, toml_value


@pytest.mark.parametrize("name", sorted(shipped_scenarios()))
def test_every_shipped_scenario_round_trips(name: str) -> None:
    scenario = load_scenario(name)
    text = scenario_to_toml(scenario, "a header\n\nover lines")
    assert text.startswith("# a header\n#\n# over lines\n")
    assert scenario_from_dict(tomllib.loads(text)) == scenario


def test_real_arm_sections_round_trip() -> None:
    scenario = apply_overrides(
        paper_scenario(),
        ["actuator.torque_limit=[10.5, 3]", "sensor.q_noise=1e-4", "disturbance.kind='noise'",
         "disturbance.amplitude=[1, 2]", "plant.com_shift=[0, 0, 0.01, 0, 0, 0]", "seed=42"],
    )  # fmt: skip
    assert scenario_from_dict(tomllib.loads(scenario_to_toml(scenario))) == scenario


@settings(max_examples=200, deadline=None)
@given(
    st.one_of(
        st.floats(allow_nan=False),
        st.integers(-(2**62), 2**62),
        st.booleans(),
        st.text(max_size=20),
        st.lists(st.floats(allow_nan=False), max_size=4),
    )
)
def test_values_read_back_exactly(value) -> None:
    read = tomllib.loads(f"v = {toml_value(value)}")["v"]
    if isinstance(value, float) and math.isinf(value):
        assert read == value
    else:
        assert read == value and type(read) is type(value)


def test_an_unwritable_value_is_an_error() -> None:
    with pytest.raises(TypeError, match="no TOML form for dict"):
        toml_value({"a": 1})

"""Errors: one line each, typed diagnostics, and they survive a trip to a worker process."""

from __future__ import annotations

import pickle

import pytest

from fttpnn_pin.errors import (
    ConfigError,
    FttpnnError,
    FunnelViolationError,
    ModelError,
    RunFileError,
    SimulationDiverged,
    UnreachableError,
    ViewerError,
)

CASES = [
    ConfigError("bad value", key="fttpnn.K"),
    ModelError("no such frame"),
    RunFileError("gone"),
    ViewerError("no server"),
    UnreachableError((3.0, 0.0), 3.0, (0.0, 2.0)),
    FunnelViolationError(0, 0.5, 0.4, 0.5, 1.25),
    SimulationDiverged(0.75, 15000, "|tau| too large"),
]


@pytest.mark.parametrize("error", CASES, ids=lambda e: type(e).__name__)
def test_one_line_and_picklable(error: FttpnnError) -> None:
    assert isinstance(error, FttpnnError)
    assert "\n" not in str(error)
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is type(error) and str(back) == str(error)
    assert back.__dict__ == error.__dict__


def test_diagnostics() -> None:
    err = SimulationDiverged(0.75, 15000, "|tau| too large")
    assert "t = 0.75 s" in str(err) and err.step == 15000
    err = UnreachableError((3.0, 0.0), 3.0, (0.0, 2.0))
    assert "outside the reachable annulus [0, 2] m" in str(err)

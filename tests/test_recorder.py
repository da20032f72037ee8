"""The recorder assembles run arrays: shapes, e = xd - x, funnel bounds, eps for baselines."""

from __future__ import annotations

import numpy as np

from fttpnn_pin.control import Reference
from fttpnn_pin.control.funnel import Funnel, FunnelParams
from fttpnn_pin.sim.recorder import Recorder
from fttpnn_pin.sim.results import REQUIRED_ARRAYS


class _Baseline:
    def transformed_error(self) -> None:
        return None


def _reference(rows: int) -> Reference:
    t = np.arange(rows) * 0.1
    xd = np.column_stack([np.ones(rows), np.zeros(rows)])
    beta = np.linspace(1.0, 0.1, rows)
    return Reference(t, xd, 0 * xd, 0 * xd, beta, 0 * beta, 0.1)


def test_arrays_for_a_baseline() -> None:
    rows = 5
    rec = Recorder(rows, n=2, m=2, model_every=2, estimates=False)
    ref = _reference(rows)
    for k in range(rows):
        x = np.array([1.0 - 0.3 * k, 0.0])
        rec.record(k, np.zeros(2), np.zeros(2), np.ones(2) * k, x, np.zeros(2), _Baseline())
        if k % 2 == 0:
            rec.record_model(k, (np.eye(2) * k, np.zeros((2, 2)), np.ones(2)), None)
    arrays = rec.arrays(ref, Funnel(FunnelParams()))
    assert set(REQUIRED_ARRAYS) <= set(arrays)
    assert "Hx_hat" not in arrays
    assert np.allclose(arrays["e"][:, 0], 0.3 * np.arange(rows))
    assert np.allclose(arrays["bound_hi"][:, 1], ref.beta)
    # eps is the funnel's transform of e, NaN where e has left the funnel
    inside = arrays["e"][:, 0] < ref.beta
    assert np.all(np.isfinite(arrays["eps"][inside, 0]))
    assert np.all(np.isnan(arrays["eps"][~inside, 0])) and (~inside).any()
    assert arrays["t_model"].tolist() == [0.0, 0.2, 0.4]
    assert arrays["Hx_true"][2, 0, 0] == 4.0

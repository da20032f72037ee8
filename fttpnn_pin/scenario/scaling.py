"""Carry the paper's tuning to an arm of another size: scale funnel and gains.

The paper's gains are tuned for a 2 m arm with a 0.5 m circle and a workspace inertia of
~1.5 kg. For a reference ``s`` times that size (lengths) on an arm ``mu`` times as heavy
(workspace inertia), the closed loop keeps the same time constants — and so the same
stable control period — when

- the funnel and the error band scale with s: beta0, beta_inf, evaluation.band;
- Lambda of FTTP-NN scales with s: eps is dimensionless, so Lambda eps in (27) is a
  velocity only through Lambda, and the loop's stiffness Lambda pi / (2 eta beta_inf)
  stays put when Lambda and beta_inf scale together;
- forces scale with mu s: K and the baselines' gains with mu, Es with mu s;
- the adaptive gains keep the weights' time scale: A, B with mu / s^2 (the laws (42),
  (43) multiply two velocities or accelerations, each ~ s), C with mu / s ((44) has one r);
- the raw-error baselines keep Lambda (e itself scales with s).

Gravity does not scale, so the rule is a starting point, not an identity: docs/your-arm.md.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ConfigError
from ..model.arm import Arm
from ..model.workspace import pinocchio_workspace_dynamics
from .core import Scenario

__all__ = ["scale_scenario", "workspace_inertia_scale"]


def scale_scenario(scenario: Scenario, length: float, mass: float) -> Scenario:
    """The scenario with funnel, band and all gains scaled for a ``length`` x, ``mass`` x arm.

    Args:
        scenario: the scenario to scale (trajectory and initial state are left as they are).
        length: s, the reference's size relative to the paper's 0.5 m circle [-].
        mass: mu, the arm's workspace inertia relative to the paper's [-]
            (see :func:`workspace_inertia_scale`).
    """
    if not (length > 0 and mass > 0):
        raise ConfigError(f"scale factors must be > 0, got length {length}, mass {mass}")
    s, mu = length, mass
    f, g, p, r, c = scenario.funnel, scenario.fttpnn, scenario.pid, scenario.robust, scenario.ctc
    return dataclasses.replace(
        scenario,
        funnel=dataclasses.replace(f, beta0=f.beta0 * s, beta_inf=f.beta_inf * s),
        evaluation=dataclasses.replace(scenario.evaluation, band=scenario.evaluation.band * s),
        fttpnn=dataclasses.replace(
            g,
            K=g.K * mu,
            Es=g.Es * mu * s,
            Lambda=g.Lambda * s,
            A=g.A * mu / s**2,
            B=g.B * mu / s**2,
            C=g.C * mu / s,
        ),
        pid=dataclasses.replace(p, kp=p.kp * mu, ki=p.ki * mu, kd=p.kd * mu),
        robust=dataclasses.replace(r, K=r.K * mu, Es=r.Es * mu * s),
        ctc=c,  # ideal computed torque commands accelerations: nothing to scale
    )


def workspace_inertia_scale(
    arm: Arm, q: np.ndarray, reference: Arm, q_reference: np.ndarray
) -> float:
    """mu: geometric-mean eigenvalue of H_x(q) over that of ``reference`` at ``q_reference``.

    For the paper's arm at its x(0) the reference value is 1.48 kg (eigenvalues 0.76, 2.9).
    """

    def size(a: Arm, qq: np.ndarray) -> float:
        hx, _cx, _gx = pinocchio_workspace_dynamics(a, a.new_data(), qq, np.zeros(a.n))
        eig = np.linalg.eigvalsh(0.5 * (hx + hx.T))
        return float(np.exp(np.mean(np.log(eig))))

    return size(arm, q) / size(reference, q_reference)

"""The fixed-time prescribed-performance funnel, eqs. (12)-(19).

beta(t) (12) falls from beta0 to beta_inf in exactly T seconds with a time-varying exponent
rho/(1 - rho), rho(t) = L1 - L2 cos(pi t / T); the error is kept inside
-eta_lo beta(t) < e_i(t) < eta_hi beta(t) (13), starting inside it (14). The tangent-type
transformation (17)-(19) maps that open interval onto the real line:

    psi(eps) = a atan(eps) + c,   a = (eta_hi + eta_lo) / pi,   c = (eta_hi - eta_lo) / 2,
    eps = Z(e / beta) = tan((e / beta - c) / a),

which is the paper's psi(eps) = (2 eta / pi) atan(eps) (18) when eta_lo = eta_hi = eta, and
keeps properties (1)-(3) of Section 2.3 for unequal bounds. The paper's (20)-(21)
differentiate eta, a constant; what varies is z = e / beta, so here

    d eps / dt = (1 + eps^2) / a * dz/dt,   dz/dt = (de/dt - z dbeta/dt) / beta.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, FunnelViolationError
from ..values import check_fields, require_positive

__all__ = ["Funnel", "FunnelParams"]


@dataclass(frozen=True)
class FunnelParams:
    """Parameters of the performance function (12) and its bounds (13).

    Attributes:
        T: preset time at which the funnel reaches beta_inf [s].
        beta0: beta(0), half-width scale at the start [m].
        beta_inf: beta(t >= T), final half-width scale [m].
        L1: mean of rho(t) [-].
        L2: oscillation amplitude of rho(t) [-].
        eta_lo: lower bound factor, e > -eta_lo beta [-].
        eta_hi: upper bound factor, e < eta_hi beta [-].
        beta_0_rot: a pose task's rotational funnel: beta(0) of its orientation
            coordinates [rad] (the same T, L1, L2, eta).
        beta_inf_rot: its final half-width scale [rad].
    """

    T: float = 1.0
    beta0: float = 1.0
    beta_inf: float = 0.03
    L1: float = 0.5
    L2: float = 0.3
    eta_lo: float = 1.0
    eta_hi: float = 1.0
    beta_0_rot: float = 0.5
    beta_inf_rot: float = 0.05

    def __post_init__(self) -> None:
        check_fields(self, "funnel")
        require_positive(self, "funnel", "T")
        if not self.beta0 > self.beta_inf > 0:
            raise ConfigError(
                f"funnel needs beta0 > beta_inf > 0 (12), got beta0 = {self.beta0}, "
                f"beta_inf = {self.beta_inf}",
                key="funnel.beta0",
            )
        if not self.beta_0_rot > self.beta_inf_rot > 0:
            raise ConfigError(
                f"funnel needs beta_0_rot > beta_inf_rot > 0 (12), got beta_0_rot = "
                f"{self.beta_0_rot}, beta_inf_rot = {self.beta_inf_rot}",
                key="funnel.beta_0_rot",
            )
        lo, hi = self.L1 - abs(self.L2), self.L1 + abs(self.L2)
        if not (lo > 0 and hi < 1):
            raise ConfigError(
                f"rho(t) = L1 - L2 cos(pi t/T) spans [{lo:.6g}, {hi:.6g}]; it must stay in (0, 1): "
                "choose L1 - |L2| > 0 and L1 + |L2| < 1",
                key="funnel.L1",
            )
        if self.L1 + self.L2 <= 0.5:
            # rho(T) = L1 + L2; below 1/2 the exponent rho/(1 - rho) < 1 at t = T and
            # dbeta/dt -> -infinity there, which the reference velocity would inherit.
            raise ConfigError(
                f"rho(T) = L1 + L2 = {self.L1 + self.L2:.6g} must exceed 0.5, else dbeta/dt is "
                "unbounded at t = T",
                key="funnel.L2",
            )
        require_positive(self, "funnel", "eta_lo", "eta_hi")


class Funnel:
    """Evaluates (12)-(19) for one set of :class:`FunnelParams`, the same on every axis."""

    def __init__(self, params: FunnelParams) -> None:
        self.params = params
        self.a = (params.eta_hi + params.eta_lo) / math.pi
        self.c = (params.eta_hi - params.eta_lo) / 2.0

    def rotational(self) -> Funnel:
        """The funnel of a pose task's orientation coordinates: beta from beta_0_rot to
        beta_inf_rot [rad] on the same T, L1, L2 and bounds eta."""
        p = self.params
        return Funnel(dataclasses.replace(p, beta0=p.beta_0_rot, beta_inf=p.beta_inf_rot))

    def rho(self, t: float) -> float:
        """rho(t) = L1 - L2 cos(pi t / T) [-], eq. (12)."""
        p = self.params
        return p.L1 - p.L2 * math.cos(math.pi * t / p.T)

    def beta(self, t: float) -> float:
        """Performance function beta(t) [m], eq. (12)."""
        p = self.params
        if t >= p.T:
            return p.beta_inf
        u = 1.0 - max(t, 0.0) / p.T
        rho = self.rho(t)
        return math.exp(rho / (1.0 - rho) * math.log(u)) * (p.beta0 - p.beta_inf) + p.beta_inf

    def beta_dot(self, t: float) -> float:
        """d beta / dt [m/s], analytic derivative of (12), exponent included."""
        p = self.params
        if t >= p.T:
            return 0.0
        t = max(t, 0.0)
        u = 1.0 - t / p.T
        rho = self.rho(t)
        k = rho / (1.0 - rho)
        rho_dot = p.L2 * math.pi / p.T * math.sin(math.pi * t / p.T)
        k_dot = rho_dot / (1.0 - rho) ** 2
        uk = math.exp(k * math.log(u))
        return (p.beta0 - p.beta_inf) * uk * (k_dot * math.log(u) - k / (p.T * u))

    def schedule(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """beta and d beta/dt at every time of ``t`` [s] (for the simulation's timeline)."""
        p = self.params
        t = np.asarray(t, dtype=float)
        before = t < p.T
        tb = np.clip(t[before], 0.0, None)
        u = 1.0 - tb / p.T
        rho = p.L1 - p.L2 * np.cos(np.pi * tb / p.T)
        k = rho / (1.0 - rho)
        k_dot = p.L2 * np.pi / p.T * np.sin(np.pi * tb / p.T) / (1.0 - rho) ** 2
        uk = np.exp(k * np.log(u))
        beta = np.full(t.shape, p.beta_inf)
        beta_dot = np.zeros(t.shape)
        beta[before] = uk * (p.beta0 - p.beta_inf) + p.beta_inf
        beta_dot[before] = (p.beta0 - p.beta_inf) * uk * (k_dot * np.log(u) - k / (p.T * u))
        return beta, beta_dot

    def bounds(self, beta: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds on e (13) [m] for the given beta values."""
        beta = np.asarray(beta, dtype=float)
        return -self.params.eta_lo * beta, self.params.eta_hi * beta

    def transform(self, e: np.ndarray, beta: float | np.ndarray) -> np.ndarray:
        """eps = Z(e / beta) (17)-(19); NaN where e is not strictly inside the funnel."""
        z = np.asarray(e, dtype=float) / beta
        p = self.params
        inside = (z > -p.eta_lo) & (z < p.eta_hi)
        with np.errstate(invalid="ignore"):
            eps = np.tan((z - self.c) / self.a)
        return np.where(inside, eps, np.nan)

    def untransform(self, eps: np.ndarray, beta: float | np.ndarray) -> np.ndarray:
        """e = beta psi(eps) (15), the inverse of :meth:`transform` [m]."""
        return np.asarray(beta) * (self.a * np.arctan(np.asarray(eps, dtype=float)) + self.c)

    def transform_rate(
        self, eps: np.ndarray, e: np.ndarray, de: np.ndarray, beta: float, beta_dot: float
    ) -> np.ndarray:
        """d eps / dt [1/s] from the error and its rate: (1 + eps^2)/a * (de - z dbeta)/beta."""
        z = np.asarray(e) / beta
        return (1.0 + np.asarray(eps) ** 2) / self.a * (np.asarray(de) - z * beta_dot) / beta

    def check_initial(self, e0: np.ndarray) -> None:
        """Check condition (14) for the initial error e(0) [m].

        Raises:
            FunnelViolationError: naming the axis and bound broken, and the smallest beta0
                (or eta on that side) that would satisfy (14).
        """
        p = self.params
        # Python floats: a denormal eta or beta0 makes the suggestion inf, without numpy's
        # overflow warning on stderr before the one-line error
        for i, err in enumerate(np.asarray(e0, dtype=float).tolist()):
            eta = float(p.eta_hi if err > 0 else p.eta_lo)
            bound = eta * p.beta0 * (1.0 if err > 0 else -1.0)
            if abs(err) >= eta * p.beta0:
                raise FunnelViolationError(
                    axis=i,
                    error=err,
                    bound=bound,
                    smallest_beta0=abs(err) / eta,
                    smallest_eta=abs(err) / p.beta0,
                )

"""Exceptions raised by fttpnn-pin.

Every error the package raises on purpose derives from :class:`FttpnnError`, so a caller
(and the CLI, which maps it to exit code 2 or 1) can catch one type. Each message is one
line that names the problem and, where there is one, the fix.
"""

from __future__ import annotations

import math

__all__ = [
    "ConfigError",
    "FttpnnError",
    "FunnelViolationError",
    "ModelError",
    "RunFileError",
    "SimulationDiverged",
    "UnreachableError",
    "ViewerError",
]


class FttpnnError(Exception):
    """Root of every error raised on purpose by fttpnn-pin."""


class ModelError(FttpnnError):
    """The URDF cannot be used: missing, malformed, wrong joints, unknown frame."""


class ConfigError(FttpnnError):
    """A parameter or scenario value is invalid.

    Attributes:
        key: dotted name of the offending parameter, when known.
    """

    def __init__(self, message: str, key: str | None = None) -> None:
        super().__init__(message)
        self.key = key

    def __reduce__(self) -> tuple:  # typed fields must survive worker processes
        return (type(self), (str(self), self.key))


class UnreachableError(FttpnnError):
    """A workspace point lies outside the arm's reachable annulus, eq. (4).

    Attributes:
        point: the workspace point [m].
        radius: its distance from the base [m].
        annulus: (inner, outer) reachable radii [m].
    """

    def __init__(
        self, point: tuple[float, ...], radius: float, annulus: tuple[float, float]
    ) -> None:
        inner, outer = annulus
        super().__init__(
            f"point {tuple(round(p, 6) for p in point)} is at radius {radius:.6g} m, outside the "
            f"reachable annulus [{inner:.6g}, {outer:.6g}] m; move it inside"
        )
        self.point = point
        self.radius = radius
        self.annulus = annulus

    def __reduce__(self) -> tuple:
        return (type(self), (self.point, self.radius, self.annulus))


class FunnelViolationError(FttpnnError):
    """The initial error breaks condition (14): it does not start inside the funnel.

    Attributes:
        axis: index of the offending workspace coordinate.
        error: the initial error e_i(0) [m].
        bound: the bound it breaks [m].
        smallest_beta0: the smallest beta0 that would satisfy (14) with the given eta.
        smallest_eta: the smallest eta (on the broken side) that would do with the given beta0.
    """

    def __init__(
        self, axis: int, error: float, bound: float, smallest_beta0: float, smallest_eta: float
    ) -> None:
        side = "upper" if error > 0 else "lower"
        # a suggestion past the floats (a denormal eta or beta0) is no suggestion: left out
        fixes = [f"beta0 > {smallest_beta0:.6g}"] * math.isfinite(smallest_beta0)
        fixes += [f"eta ({side}) > {smallest_eta:.6g}"] * math.isfinite(smallest_eta)
        super().__init__(
            f"initial error e[{axis}](0) = {error:.6g} m is outside the funnel's {side} bound "
            f"{bound:.6g} m (condition (14)); use " + (" or ".join(fixes) or "a larger funnel")
        )
        self.axis = axis
        self.error = error
        self.bound = bound
        self.smallest_beta0 = smallest_beta0
        self.smallest_eta = smallest_eta

    def __reduce__(self) -> tuple:
        args = (self.axis, self.error, self.bound, self.smallest_beta0, self.smallest_eta)
        return (type(self), args)


class SimulationDiverged(FttpnnError):
    """The closed loop left the numbers a real arm could have (non-finite or absurd).

    Attributes:
        time: simulated time at which it was detected [s].
        step: control step index.
        reason: what was found.
        hint: what to try, from what was tried (the period, the gains, the arm's scale).
    """

    GENERIC_HINT = "try a shorter control period or smaller gains"

    def __init__(self, time: float, step: int, reason: str, hint: str = GENERIC_HINT) -> None:
        super().__init__(
            f"simulation diverged at t = {time:.6g} s (control step {step}): {reason}; {hint}"
        )
        self.time = time
        self.step = step
        self.reason = reason
        self.hint = hint

    def with_hint(self, hint: str) -> SimulationDiverged:
        """The same divergence, with a hint that knows the run."""
        return SimulationDiverged(self.time, self.step, self.reason, hint)

    def __reduce__(self) -> tuple:
        return (type(self), (self.time, self.step, self.reason, self.hint))


class ViewerError(FttpnnError):
    """The meshcat server could not be started or stopped answering."""


class RunFileError(FttpnnError):
    """A saved run (run.npz) is missing, corrupt or refers to a URDF that is gone."""

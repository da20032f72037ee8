"""The paper's claims (Sections 3.1, 4 and 5), checked by code against measured runs.

Each claim becomes a :class:`Claim` row: the paper's words and where they stand, what was
measured, and a verdict, ``holds``, ``partly``, ``does not hold`` or ``not measured`` (the
runs were too short to say, e.g. a ``--duration`` shorter than the preset time T).

Rules that the paper leaves to the reader, decided here once:

- *initial phase*: the funnel's transient, t < T. A baseline "exceeds the boundaries during
  the initial phase" when its first funnel violation happens before T.
- *torque peak reduced quickly*: the fall time is the first instant in [0, T] after which
  every |tau_i| stays within ``TORQUE_FACTOR`` x its steady RMS (RMS over t >= T) until T;
  quickly means within T. *Stable thereafter*: after T, max |tau_i| stays within the same
  factor of the RMS (crest factor).
- *estimates consistent with the ideal values*: relative RMS error after T below
  ``ESTIMATE_TOL`` for Hx, Cx and gx.
- *eta (T) adjusts speed and accuracy*: the settling time (speed) and the IAE over the
  whole run (accuracy, the same window for every member) are strictly monotone across the
  sweep members that ran through (at least 3) and spread by at least ``SWEEP_SPREAD``; a
  member that diverged makes it "partly" at best.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .metrics import BAND
from .results import Run

__all__ = ["ESTIMATE_TOL", "SWEEP_SPREAD", "TORQUE_FACTOR", "VERDICTS", "Claim", "evaluate_claims",
           "reduce_run"]

TORQUE_FACTOR = 10.0
"""A torque within an order of magnitude of its steady RMS counts as steady [-]."""
ESTIMATE_TOL = 0.10
"""Largest relative RMS estimate error after T that counts as consistent [-]."""
SWEEP_SPREAD = 0.05
"""Smallest relative spread (max/min - 1) of a metric that counts as adjusted [-]."""
VERDICTS = ("holds", "partly", "does not hold", "not measured")

Summary = Mapping[str, Any]
_TRIO = ("fttpnn", "pid", "robust")


@dataclass(frozen=True)
class Claim:
    """One row of the claims table.

    Attributes:
        claim: the paper's words (paraphrased where long).
        where: section or figure of the paper.
        measured: what was measured, with numbers.
        verdict: one of :data:`VERDICTS`.
    """

    claim: str
    where: str
    measured: str
    verdict: str


def reduce_run(run: Run) -> dict[str, Any]:
    """Numbers from a run's arrays that the claims need beyond :func:`metrics.summarize`.

    Returns:
        ``torque_fall_time`` [s], ``torque_crest_after_T`` [-], ``torque_peak_time`` [s],
        ``velocity_rms_error_after_T`` and ``velocity_max_error_after_T`` [m/s],
        ``bound_at_first_violation`` [m], ``fraction_outside_after_T`` [-]; None where the
        run does not reach T.
    """
    t, tau = run.t, np.abs(run.tau)
    T = float(run.meta["scenario"]["funnel"]["T"])
    after = t >= T
    outside = np.any((run.e <= run.bound_lo) | (run.e >= run.bound_hi), axis=1)
    first = int(np.argmax(outside)) if outside.any() else None
    out: dict[str, Any] = dict.fromkeys(
        ("torque_fall_time", "torque_crest_after_T", "velocity_rms_error_after_T",
         "velocity_max_error_after_T", "fraction_outside_after_T"))
    out["torque_peak_time"] = float(t[np.argmax(tau.max(axis=1))])
    out["bound_at_first_violation"] = None if first is None else float(run.bound_hi[first].max())
    if not after.any():
        return out
    steady = np.sqrt(np.mean(run.tau[after] ** 2, axis=0))
    high = np.flatnonzero(np.any(tau[~after] > TORQUE_FACTOR * steady, axis=1))
    # Last sample above the threshold before T; the next one starts the steady stretch.
    out["torque_fall_time"] = float(t[0]) if high.size == 0 else float(t[high[-1] + 1])
    out["torque_crest_after_T"] = float(np.max(tau[after].max(axis=0) / steady))
    dv = run.dxd[after] - run.dx[after]
    out["velocity_rms_error_after_T"] = float(np.sqrt(np.mean(np.sum(dv**2, axis=1))))
    out["velocity_max_error_after_T"] = float(np.abs(dv).max())
    out["fraction_outside_after_T"] = float(outside[after].mean())
    return out


def _ok(s: Summary | None) -> bool:
    return s is not None and not s.get("diverged")


def _verdict(flags: Sequence[bool]) -> str:
    if not flags:
        return "not measured"
    return "holds" if all(flags) else "partly" if any(flags) else "does not hold"


def _num(value: float | None, spec: str = ".3g") -> str:
    return "never" if value is None or math.isinf(value) else f"{value:{spec}}"


def _status(name: str, s: Summary | None) -> str:
    if s is None:
        return f"{name}: missing"
    return f"{name}: diverged at t = {s['diverged']['time']:.4g} s"


def _short(s: Summary) -> bool:
    return not s["duration"] > s["preset_time"]


def _key(s: Summary | None, key: str, section: str | None = None) -> float:
    """A metric (in ``s[section]`` if given), with never / diverged / missing as +inf."""
    if not _ok(s):
        return math.inf
    source = (s.get(section) or {}) if section else s
    value = source.get(key)
    return math.inf if value is None else float(value)


def _precheck(words: str, where: str, s: Summary | None, name: str = "fttpnn") -> Claim | None:
    """The row to return at once when the head run is missing, diverged or too short."""
    if not _ok(s):
        return Claim(words, where, _status(name, s), "does not hold")
    if _short(s):
        return Claim(words, where, "run shorter than T", "not measured")
    return None


def _settle_claim(runs: Mapping[str, Summary | None]) -> Claim:
    words, where = "Settling time below 1 s (the preset time T)", "Sec. 3.1 (1), Sec. 4"
    main = runs.get("fttpnn")
    if early := _precheck(words, where, main):
        return early
    parts, ok = [], []
    for name, s in runs.items():
        if not _ok(s):
            parts.append(_status(name, s))
            ok.append(False)
        elif _short(s):
            parts.append(f"{name}: run shorter than its T = {s['preset_time']:g} s")
        else:
            ok.append(_key(s, "settling_time") < s["preset_time"])
            st, T = _num(s["settling_time"], ".4g"), s["preset_time"]
            parts.append(f"{name}: {st} s (T = {T:g} s)")
    verdict = _verdict(ok) if _key(main, "settling_time") < main["preset_time"] else "does not hold"
    return Claim(words, where, f"into |e| < {BAND:g} m: " + "; ".join(parts), verdict)


def _steady_claim(s: Summary | None) -> Claim:
    words, where = f"Steady-state tracking error below {BAND:g}", "Sec. 3.1 (2)"
    if early := _precheck(words, where, s):
        return early
    m = s["max_abs_error_after_T"]
    text = f"max |e_i| over t >= T = {m:.3g} m; RMS ||e|| = {s['rms_error_after_T']:.3g} m"
    return Claim(words, where, text, _verdict([m < BAND]))


def _inside_claim(runs: Mapping[str, Summary | None]) -> Claim:
    words = "FTTP-NN keeps the error inside the preset bounds at all times"
    where = "Sec. 3.1 (3), Sec. 4, Fig. 9"
    main = runs.get("fttpnn")
    if not _ok(main):
        return Claim(words, where, _status("fttpnn", main), "does not hold")
    parts, held = [], []
    for name, s in runs.items():
        if not _ok(s):
            parts.append(_status(name, s))
            held.append(False)
            continue
        held.append(s["funnel_violations"] == 0)
        first = s["first_violation_time"]
        parts.append(f"{name}: {s['funnel_violations']} violations"
                     + ("" if first is None else f" (first at {first:.4g} s)"))
    verdict = _verdict(held) if main["funnel_violations"] == 0 else "does not hold"
    return Claim(words, where, "; ".join(parts), verdict)


def _better_claim(runs: Mapping[str, Summary | None]) -> Claim:
    words = "FTTP-NN tracks faster and more accurately than PID and robust control"
    where = "Sec. 4 (Figs. 3-5), Sec. 5"
    if early := _precheck(words, where, runs.get("fttpnn")):
        return early
    keys = (("settling_time", "settling [s]"), ("max_abs_error_after_T", "max |e| t >= T [m]"),
            ("rms_error_after_T", "RMS e t >= T [m]"))
    f = runs.get("fttpnn")
    wins = [_key(f, k) < _key(runs.get(r), k) for k, _ in keys for r in ("pid", "robust")]
    parts = [f"{label}: " + ", ".join(f"{n} {_num(_key(runs.get(n), k))}" for n in _TRIO)
             for k, label in keys]
    return Claim(words, where, "; ".join(parts), _verdict(wins))


def _velocity_claim(runs: Mapping[str, Summary | None]) -> Claim:
    words, where = "FTTP-NN has the smallest steady-state velocity error", "Sec. 4, Fig. 7"
    if early := _precheck(words, where, runs.get("fttpnn")):
        return early
    vals = {n: _key(runs.get(n), "velocity_rms_error_after_T", "extra") for n in _TRIO}
    text = "RMS ||dxd - dx|| over t >= T [m/s]: " + ", ".join(
        f"{n} {_num(v)}" for n, v in vals.items()
    )
    return Claim(words, where, text, _verdict([vals["fttpnn"] < vals[n] for n in _TRIO[1:]]))


def _exceed_claim(runs: Mapping[str, Summary | None]) -> Claim:
    words = "PID and robust control exceed the bounds during the initial phase (t < T)"
    where = "Sec. 4 (Fig. 3)"
    parts, hits = [], []
    for name in ("pid", "robust"):
        s = runs.get(name)
        if not _ok(s):
            parts.append(_status(name, s))
            hits.append(False)
            continue
        first, extra = s["first_violation_time"], s.get("extra") or {}
        hits.append(first is not None and first < s["preset_time"])
        if first is None:
            parts.append(f"{name}: never leaves" + (" (run shorter than T)" if _short(s) else ""))
            if _short(s):
                hits.pop()  # the initial phase was not seen to its end
            continue
        frac = extra.get("fraction_outside_after_T")
        parts.append(f"{name}: first leaves at {first:.4g} s (bound "
                     f"{_num(extra.get('bound_at_first_violation'))} m)"
                     + ("" if frac is None else f", outside {100 * frac:.3g} % of t >= T"))
    return Claim(words, where, "; ".join(parts), _verdict(hits))


def _torque_claim(s: Summary | None) -> Claim:
    words = "FTTP-NN quickly reduces the initial torque peak and keeps a stable torque thereafter"
    where = "Sec. 4, Fig. 8"
    if early := _precheck(words, where, s):
        return early
    extra = s["extra"]
    fall, crest = extra["torque_fall_time"], extra["torque_crest_after_T"]
    text = (f"peak {s['peak_torque']:.3g} N m at t = {extra['torque_peak_time']:.3g} s; within "
            f"{TORQUE_FACTOR:g} x steady RMS from t = {fall:.3g} s; after T max/RMS = {crest:.3g}")
    return Claim(words, where, text, _verdict([fall < s["preset_time"], crest <= TORQUE_FACTOR]))


def _estimate_claim(s: Summary | None) -> Claim:
    words = "The networks' estimates of Hx, Cx, gx are consistent with the ideal values"
    where = "Sec. 4, Fig. 6"
    if early := _precheck(words, where, s):
        return early
    errs = s["estimate_errors_after_T"]
    text = "relative RMS error over t >= T: " + ", ".join(
        f"{k} {100 * v:.3g} %" for k, v in errs.items()
    )
    return Claim(words, where, text, _verdict([v < ESTIMATE_TOL for v in errs.values()]))


def _trend(values: Sequence[float]) -> tuple[bool, float]:
    """(strictly monotone, relative spread max/min - 1); a non-finite value breaks both."""
    if len(values) < 2 or not all(math.isfinite(v) and v > 0 for v in values):
        return False, math.nan
    d = np.diff(values)
    return bool(np.all(d > 0) or np.all(d < 0)), max(values) / min(values) - 1.0


def _sweep_claim(symbol: str, where: str, sweep: Sequence[tuple[float, str]],
                 runs: Mapping[str, Summary | None]) -> Claim:
    """Trends over the members that ran through; a member that diverged caps it at partly."""
    words = f"The preset {symbol} adjusts convergence speed and accuracy"
    members = sorted(sweep)
    failed = [f"{symbol} = {v:g}: {_status(n, runs.get(n)).split(': ', 1)[1]}"
              for v, n in members if not _ok(runs.get(n))]
    stable = [(v, runs[n]) for v, n in members if _ok(runs.get(n))]
    if len(stable) < 3:
        text = f"{len(stable)} of {len(members)} values of {symbol} ran through; need 3"
        return Claim(words, where, "; ".join([text, *failed]), "not measured")
    if any(_short(s) for _, s in stable):
        return Claim(words, where, "runs shorter than T", "not measured")
    parts, moved = [f"{symbol} = [{', '.join(f'{v:g}' for v, _ in stable)}]"], []
    # Speed: settling time; accuracy: IAE, whose window (the whole run) is the same for every
    # member. max |e| after T is listed too, but its window moves with T.
    for key, label, judged in (("settling_time", "settling [s]", True), ("iae", "IAE [m s]", True),
                               ("max_abs_error_after_T", "max |e| t >= T [m]", False)):
        vals = [_key(s, key) for _, s in stable]
        text = f"{label} [{', '.join(_num(v) for v in vals)}]"
        if judged:
            mono, spread = _trend(vals)
            moved.append(mono and spread >= SWEEP_SPREAD)
            text += f" ({'monotone' if mono else 'not monotone'}, spread {100 * spread:.3g} %)"
        parts.append(text)
    verdict = _verdict(moved)
    if failed and verdict == "holds":
        verdict = "partly"
    return Claim(words, where, "; ".join(parts + failed), verdict)


def evaluate_claims(
    summaries: Mapping[str, Summary | None],
    eta_sweep: Sequence[tuple[float, str]],
    T_sweep: Sequence[tuple[float, str]],
) -> list[Claim]:
    """Check every claim against the run summaries.

    Args:
        summaries: run name -> summary (``metrics.summarize`` plus ``extra`` from
            :func:`reduce_run`; a ``diverged`` entry {time, step, reason} for a run that blew
            up). Names used: ``fttpnn``, ``pid``, ``robust`` and the sweeps' members.
        eta_sweep: (eta [-], run name) of the FTTP-NN preset-boundary sweep.
        T_sweep: (T [s], run name) of the FTTP-NN preset-time sweep.

    Returns:
        one :class:`Claim` per claim, in the paper's order.
    """
    fttpnn_runs = {"fttpnn": summaries.get("fttpnn")}
    for _, name in (*eta_sweep, *T_sweep):
        fttpnn_runs.setdefault(name, summaries.get(name))
    main = summaries.get("fttpnn")
    return [
        _settle_claim(fttpnn_runs),
        _steady_claim(main),
        _inside_claim(fttpnn_runs),
        _better_claim(summaries),
        _velocity_claim(summaries),
        _exceed_claim(summaries),
        _torque_claim(main),
        _estimate_claim(main),
        _sweep_claim("boundary eta", "Sec. 4, Fig. 10", eta_sweep, summaries),
        _sweep_claim("time T", "Sec. 4, Fig. 11; Sec. 1, contribution 2", T_sweep, summaries),
    ]

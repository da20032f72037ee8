"""What every figure shares: one colour and label per controller, the time windows, thinning,
the funnel and line drawing, and :func:`save`.

Figures are built on :class:`matplotlib.figure.Figure` objects, never through pyplot, so
nothing here selects a backend, opens a window or changes a global setting: importing the
package in a notebook leaves its backend and rcParams as they were. The one setting the
package's files need (:data:`SVG_HASH_SALT`) applies inside :func:`save`, with ``rc_context``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib import cbook
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.mathtext import MathTextParser
from matplotlib.ticker import FuncFormatter, NullFormatter, SymmetricalLogLocator

from ..control.plugins import plugin_colour
from ..control.registry import COMPARED, REGISTRY
from ..files import atomic_write
from ..sim.results import Run

__all__ = [
    "DRAWN",
    "LABELS",
    "MAX_POINTS",
    "PALETTE",
    "SVG_HASH_SALT",
    "Span",
    "abs_error_axes",
    "decade_text",
    "draw_funnel",
    "draw_line",
    "label_for",
    "line_width",
    "present",
    "save",
    "spans",
    "start_span",
    "symlog_axis",
    "symlog_threshold",
    "thin",
    "warm_up",
    "window",
    "zero_line",
]

SVG_HASH_SALT = "fttpnn-pin"
"""The ``svg.hashsalt`` rcParam in force while a figure is written: a fixed salt keeps SVG
element ids the same on every run (deterministic files)."""


class _PerController(Mapping[str, str]):
    """A controller's colour or label, looked up when a figure is drawn: the fixed entries,
    then the registry as it is then — a plugin registered after this module was imported, in
    a notebook, is drawn like a built-in. A name the registry does not hold (a saved plugin
    run plotted where the plugin is not installed) gets :func:`plugin_colour`'s colour and
    its own name: plotting never imports a user's code. A key that is no controller name (not
    an identifier, as every registered name is) is missing, so ``PALETTE.get(c, c)`` still
    passes a colour through."""

    def __init__(self, fixed: dict[str, str], field: str, fallback: Callable[[str], str]) -> None:
        self._fixed, self._field, self._fallback = fixed, field, fallback

    def __getitem__(self, key: str) -> str:
        if key in self._fixed:
            return self._fixed[key]
        info = REGISTRY.get(key)
        if info is not None:
            return str(getattr(info, self._field))
        if not key.isidentifier():  # a colour given for a key ("#08519c": a sweep's member)
            raise KeyError(key)
        return self._fallback(key)

    def __iter__(self) -> Iterator[str]:
        return iter({**dict.fromkeys(REGISTRY), **dict.fromkeys(self._fixed)})

    def __len__(self) -> int:
        return len(set(REGISTRY) | set(self._fixed))


PALETTE: Mapping[str, str] = _PerController(
    {"desired": "#000000", "funnel": "#d62728"}, "colour", plugin_colour
)
LABELS: Mapping[str, str] = _PerController(
    {"desired": "desired $x_d$", "funnel": r"preset bounds $\pm\eta\beta(t)$"},
    "label",
    str,
)


def label_for(key: str, run: Run | None = None) -> str:
    """The legend label of controller ``key``: its registered ``label`` (:data:`LABELS`), or
    for a plugin that is not registered here the label its run recorded
    (``meta["plugin"]["label"]``), else its name.

    A label is its author's text: one Matplotlib would take for mathtext (``$`` in pairs)
    but cannot parse is drawn as written, its ``$`` escaped (else saving the figure fails);
    ``$\\lambda$`` stays math.
    """
    label = LABELS.get(key, key)
    if key not in REGISTRY and run is not None:
        recorded = (run.meta.get("plugin") or {}).get("label")
        if isinstance(recorded, str) and recorded:
            label = recorded
    if cbook.is_math_text(label):
        try:
            MathTextParser("path").parse(label)
        except ValueError:
            return label.replace("$", r"\$")
    return label


MAX_POINTS = 4000
"""Samples per drawn line, about (see :func:`thin`): figure resolution, not the run's."""
Span = tuple[float, float]


def save(fig: Figure, path: str | Path, dpi: int = 110) -> Path:
    """Write ``fig`` as PNG (or by suffix) with no version or date stamped in the file.

    The file is written whole or not at all (:func:`fttpnn_pin.files.atomic_write`), with
    :data:`SVG_HASH_SALT` in force.

    Args:
        fig: the figure.
        path: the file; its folder is created.
        dpi: resolution [dots per inch].

    Returns:
        the path written.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    metadata = {"Software": None} if out.suffix == ".png" else None
    with matplotlib.rc_context({"svg.hashsalt": SVG_HASH_SALT}):
        atomic_write(
            out,
            lambda fh: fig.savefig(
                fh, format=out.suffix.lstrip(".") or "png", dpi=dpi, metadata=metadata
            ),
        )
    return out


def warm_up() -> None:
    """Draw a small figure with a title, labels, a legend, a box plot on a log axis and
    constrained layout into memory.

    A process's first figure pays for loading the fonts and for the renderer's and text
    layout's first use (0.1 s here); a command can pay that in a thread while its runs run
    (:class:`fttpnn_pin.study.campaign.Prefetch`). The box plot is there because
    Matplotlib's ``boxplot`` reads every rc setting, the backend's too, which resolves the
    default backend by importing pyplot (0.08 s): a study's distributions figure paid that
    after its runs. Nothing else global changes: the figures drawn afterwards are the same
    bytes.
    """
    import io

    fig = Figure(figsize=(2.0, 1.5), layout="constrained")
    line, box = fig.subplots(1, 2)
    line.plot([0.0, 1.0], [0.0, 1.0], label="$e_1$")
    line.set(xlabel="t [s]", ylabel="|e| [m]", title="warm-up")
    line.legend()
    box.boxplot([[1e-3, 1e-2, 1e-1]], tick_labels=["a"])
    box.set_yscale("log")
    fig.savefig(io.BytesIO(), format="png", dpi=50)


def thin(t: np.ndarray, y: np.ndarray, points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Reduce a long series to about ``2 points`` samples keeping each bucket's min and max.

    A stride would skip the millisecond torque spikes; the min/max envelope keeps them and
    draws the same picture as the full series at figure resolution.
    """
    if t.size <= 2 * points or np.isnan(y).any():
        step = max(1, t.size // (2 * points))
        return t[::step], y[::step]
    k = t.size // points
    m = k * points
    tb, yb = t[:m].reshape(points, k), y[:m].reshape(points, k)
    lo, hi = yb.argmin(axis=1), yb.argmax(axis=1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    rows = np.arange(points)
    tt = np.column_stack([tb[rows, first], tb[rows, second]]).ravel()
    yy = np.column_stack([yb[rows, first], yb[rows, second]]).ravel()
    return np.concatenate([tt, t[m:]]), np.concatenate([yy, y[m:]])


def spans(run: Run) -> tuple[Span, Span]:
    """(transient, steady) time windows [s]: [0, 1.2 T] and [T, end] (the last half of a run
    shorter than T)."""
    T, end = float(run.meta["scenario"]["funnel"]["T"]), float(run.t[-1])
    steady = (T, end) if end > T else (0.5 * end, end)
    return (0.0, min(1.2 * T, end)), steady


def start_span(run: Run) -> Span:
    """The first 0.1 s [s], where FTTP-NN's start (tens of m/s, ~6e4 N m) happens."""
    return 0.0, min(0.1, float(run.t[-1]))


def window(t: np.ndarray, span: Span) -> np.ndarray:
    return (t >= span[0]) & (t <= span[1])


def line_width(key: str) -> float:
    # CTC is a reference, not a contender: thinner, so it does not hide the compared three.
    return 0.8 if key == "ctc" else 1.3


def draw_line(
    ax: Axes,
    t: np.ndarray,
    y: np.ndarray,
    key: str,
    span: Span | None = None,
    label: str | None = None,
    **kw: Any,
) -> None:
    """Plot y(t) of controller ``key`` (or a colour) in its colour, optionally within ``span``."""
    sel = slice(None) if span is None else window(t, span)
    tt, yy = thin(t[sel], y[sel])
    kw.setdefault("lw", line_width(key))
    ax.plot(tt, yy, color=PALETTE.get(key, key), label=label or LABELS.get(key, key), **kw)


def draw_funnel(
    ax: Axes,
    run: Run,
    axis: int,
    span: Span | None = None,
    absolute: bool = False,
    color: str | None = None,
    label: str | None = None,
) -> None:
    """Draw the bounds (13) of ``run`` on ``axis``; ``absolute``: the bound on |e_i|."""
    sel = slice(None) if span is None else window(run.t, span)
    t, lo, hi = run.t[sel], run.bound_lo[sel, axis], run.bound_hi[sel, axis]
    color = color or PALETTE["funnel"]
    label = LABELS["funnel"] if label is None else label
    sides = (np.minimum(-lo, hi),) if absolute else (hi, lo)
    for k, side in enumerate(sides):
        ax.plot(*thin(t, side), color=color, ls="--", lw=1.0, label=label if k == 0 else None)


def zero_line(ax: Axes) -> None:
    """A light horizontal line at 0: which side of zero an error or torque is on."""
    ax.axhline(0.0, color="0.6", lw=0.6)


def abs_error_axes(ax: Axes, i: int, title: str, bound: float) -> None:
    """Dress a panel of |e_i| over the whole run: log scale, labels, and a floor.

    Args:
        ax: the panel.
        i: the workspace coordinate, from 1.
        title: the panel's title.
        bound: the smallest bound drawn in it [m]; the axis ends three decades under it,
            else an error that starts at exactly 0 (e_2(0) = 0) stretches it to 1e-16.
    """
    ax.set(yscale="log", xlabel="t [s]", ylabel=f"$|e_{i}|$ [m] (log)", title=title)
    ax.set_ylim(bottom=1e-3 * bound)


DRAWN: tuple[str, ...] = (*COMPARED, "ctc")
"""The built-in controllers the paper's figures draw, in this order: the compared three and
computed torque (a reference, drawn thinner: :func:`line_width`)."""


def present(runs: Mapping[str, Run], keys: Sequence[str] | None = None) -> list[str]:
    """The runs a comparison figure draws: ``keys`` (default :data:`DRAWN`) in their order,
    then every plugin's run (a name no built-in controller has), in the runs' order; all
    the runs when none of those is there (one fttpnn_aw run's figures). A built-in left out
    of ``keys`` (the anti-windup variant beside the paper's four) stays out; ``compare``'s
    figures pass every run's name (:func:`fttpnn_pin.viz.any_arm.write_figures`)."""
    keys = DRAWN if keys is None else tuple(keys)
    shown = [k for k in keys if k in runs]
    shown += [
        k for k in runs if k not in keys and not (k in REGISTRY and REGISTRY[k].plugin is None)
    ]
    return shown or list(runs)


def decade_text(value: float, _pos: int | None = None) -> str:
    """A symlog tick's label: ``0``, ``1``, ``-10``, ``100``, ``1e3``, ``-1e4``, ``0.01``,
    ``1e-3`` (a decade; anything else its 3 significant digits): at most 6 characters, where
    Matplotlib's default wrote ``3.72718×10⁰``."""
    if value == 0 or not math.isfinite(value):
        return "0" if value == 0 else ""
    sign = "\N{MINUS SIGN}" if value < 0 else ""
    size = abs(value)
    exponent = round(math.log10(size))
    if not math.isclose(size, 10.0**exponent, rel_tol=1e-9):
        return sign + f"{size:.3g}"
    return sign + (f"{size:g}" if -2 <= exponent <= 2 else f"1e{exponent}")


def symlog_threshold(values: Sequence[np.ndarray]) -> float:
    """The linear range of a symlog torque axis [N m]: a decade under the decade of the
    median nonzero |value| (the torque the arm holds most of the time, 0.9 to 2 decades up
    the log part, where its changes show; the start's spikes take the decades further up);
    1 when all are zero. The paper's arm: 1 N m (its steady torques are tens of N m)."""
    parts = [np.abs(np.asarray(v, dtype=float)).ravel() for v in values]
    data = np.concatenate(parts) if parts else np.zeros(0)
    data = data[np.isfinite(data) & (data > 0)]
    if data.size == 0:
        return 1.0
    return float(10.0 ** (math.floor(math.log10(float(np.median(data)))) - 1))


def symlog_axis(ax: Axes, linthresh: float) -> None:
    """A symmetric log y axis with a labelled tick at 0 and at every decade from ``linthresh``
    up, each label short (:func:`decade_text`); the minor ticks unlabelled.

    Call it after the lines are drawn: the view is widened to hold ±``linthresh`` too, so
    that it shows at least three labelled ticks (-linthresh, 0, linthresh) however narrow
    the data's range (a torque from 5 to 14 N m had one tick, at 10).
    """
    ax.set_yscale("symlog", linthresh=linthresh)
    ax.yaxis.set_major_locator(SymmetricalLogLocator(base=10, linthresh=linthresh, subs=[1.0]))
    ax.yaxis.set_major_formatter(FuncFormatter(decade_text))
    ax.yaxis.set_minor_formatter(NullFormatter())
    if np.all(np.isfinite(ax.dataLim.intervalx)):  # something is drawn: widen its y range
        x = float(ax.dataLim.x0)
        ax.update_datalim([(x, -linthresh), (x, linthresh)], updatex=False)
        ax.autoscale_view(scalex=False)

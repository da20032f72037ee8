"""Every parameter value is checked for its type here, on construction, naming its full key.

Each frozen dataclass of a scenario section (``[fttpnn]``, ``[timing]``, ...) calls
:func:`check_fields` first thing in ``__post_init__``: the field's type hint says what the
value must be (a real number, an integer, true/false, a string, a list of numbers or of
names, or one of several of these), and a wrong value is refused with one line naming the
key, the value given and the form expected. Booleans are not numbers here (TOML's ``true``
is not a gain), integers are accepted where a real number is expected (and stored as
floats), lists become tuples, and real numbers must be finite. The ranges of each value are
the section's own ``__post_init__``'s business, after this.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import types
import typing
from typing import Any

from .errors import ConfigError

__all__ = [
    "MAX_COUNT",
    "MAX_DEPTH",
    "TASKS",
    "check_depth",
    "check_fields",
    "describe",
    "normalise",
    "period_count",
    "require",
    "require_positive",
    "type_hints",
]

_FORMS = {
    float: "a real number",
    int: "an integer",
    bool: "true or false",
    str: "a string",
}


def describe(value: Any) -> str:
    """``'abc' (a string)``: a value as a message shows it, with what it is."""
    if isinstance(value, bool):
        return f"{str(value).lower()} (a boolean)"
    if isinstance(value, str):
        return f"{value!r} (a string)"
    if isinstance(value, (list, tuple)):
        shown = "[" + ", ".join(describe(v).split(" (")[0] for v in value[:6])
        return shown + (", ...]" if len(value) > 6 else "]") + " (a list)"
    if isinstance(value, dict):
        return "a table"
    if value is None:
        return "nothing"
    return repr(value)


def _form(hint: Any) -> str:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_form(h) for h in typing.get_args(hint) if h is not type(None))
    if origin is tuple:
        inner = typing.get_args(hint)[0]
        return "a list of " + {float: "numbers", str: "names", int: "integers"}.get(inner, "values")
    if typing.get_origin(hint) is typing.Literal:
        return " or ".join(repr(a) for a in typing.get_args(hint))
    return _FORMS.get(hint, str(hint))


class _Refused(Exception):
    """The value does not have the form of the hint (internal: becomes a ConfigError)."""


def _one(hint: Any, value: Any) -> Any:
    origin = typing.get_origin(hint)
    if origin is typing.Literal:
        if isinstance(value, str) and value in typing.get_args(hint):
            return value
        raise _Refused
    if origin in (typing.Union, types.UnionType):
        for member in typing.get_args(hint):
            if member is type(None):
                if value is None:
                    return None
                continue
            try:
                return _one(member, value)
            except _Refused:
                continue
        raise _Refused
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise _Refused
        inner = typing.get_args(hint)[0]
        return tuple(_one(inner, v) for v in value)
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise _Refused
    if hint is int:
        if isinstance(value, numbers.Integral) and not isinstance(value, bool):
            return int(value)
        raise _Refused
    if hint is float:
        if isinstance(value, numbers.Real) and not isinstance(value, bool):
            number = float(value)
            if not math.isfinite(number):
                raise _Refused
            return number
        raise _Refused
    if hint is str:
        if isinstance(value, str):
            return value
        raise _Refused
    return value  # a nested dataclass or anything else: its own checks apply


def normalise(hint: Any, value: Any, key: str) -> Any:
    """``value`` in the form ``hint`` asks for (ints to floats, lists to tuples).

    Raises:
        ConfigError: the value does not have that form; the message names ``key``.
    """
    try:
        return _one(hint, value)
    except _Refused:
        expected = _form(hint)
        if "number" in expected:
            expected += " (finite)"
        if isinstance(value, bool) and "true or false" not in expected:
            expected += "; booleans are not numbers"
        raise ConfigError(f"{key} = {describe(value)}: expected {expected}", key=key) from None


_HINTS: dict[type, dict[str, Any]] = {}


def type_hints(cls: type) -> dict[str, Any]:
    """A class's resolved hints, once: ``get_type_hints`` compiles every string annotation
    on each call, the larger part of checking a section (a study checks thousands)."""
    found = _HINTS.get(cls)
    if found is None:
        found = _HINTS[cls] = typing.get_type_hints(cls)
    return found


def check_fields(obj: Any, section: str) -> None:
    """Check (and normalise in place) every field of a frozen dataclass against its hint.

    Args:
        obj: the dataclass instance, from its ``__post_init__``.
        section: its scenario section, e.g. ``fttpnn``: keys read ``fttpnn.K``.

    Raises:
        ConfigError: the first field whose value has the wrong form.
    """
    hints = type_hints(type(obj))
    for field in dataclasses.fields(obj):
        if not field.init:
            continue
        value = getattr(obj, field.name)
        checked = normalise(hints[field.name], value, f"{section}.{field.name}")
        if checked is not value:
            object.__setattr__(obj, field.name, checked)


def require(ok: bool, key: str, value: Any, expected: str) -> None:
    """Refuse ``value`` of ``key`` unless ``ok``: ``key = value: expected <expected>``.

    Raises:
        ConfigError: naming the key, the value and the expected range.
    """
    if not ok:
        raise ConfigError(f"{key} = {describe(value)}: expected {expected}", key=key)


def require_positive(obj: Any, section: str, *names: str, allow_zero: bool = False) -> None:
    """Each named field of ``obj`` must be > 0 (>= 0 with ``allow_zero``)."""
    for name in names:
        value = getattr(obj, name)
        ok = value >= 0 if allow_zero else value > 0
        require(ok, f"{section}.{name}", value, "a number >= 0" if allow_zero else "a number > 0")


TASKS: dict[str, int] = {"planar": 2, "position": 3, "pose": 6}
"""The workspace tasks ``arm.task`` names, and their coordinate counts m: the tip's position
in a plane, its position in space, its position and orientation (docs/your-arm.md)."""


MAX_DEPTH = 16
"""Deepest nesting of tables and lists a scenario, study or run's metadata may have. The
deepest real one is 4 (``[random]`` -> key -> ``{ uniform = [...] }`` -> list); parsers and
checkers recurse, and a file nested thousands deep must be refused before they do."""


def check_depth(data: Any, where: str, limit: int = MAX_DEPTH) -> None:
    """Refuse tables and lists nested deeper than ``limit`` (walked without recursion).

    Args:
        data: parsed TOML or JSON (dicts, lists, scalars).
        where: the file or option it came from, for the message.

    Raises:
        ConfigError: naming ``where``, the first key path that is too deep and the bound.
    """
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        value, path, depth = stack.pop()
        if not isinstance(value, (dict, list)):
            continue
        if depth >= limit:
            key = ".".join(path.split(".")[:2])  # the key it is under, not the whole descent
            raise ConfigError(
                f"{where} nests tables or lists deeper than {limit} levels (under {key}); no "
                "scenario key takes that: flatten it",
                key=key,
            )
        items = value.items() if isinstance(value, dict) else enumerate(value)
        for k, v in items:
            stack.append((v, f"{path}.{k}" if path else str(k), depth + 1))


MAX_COUNT = 2**31 - 1
"""Most control steps, model-log intervals or plant substeps a run may count: the compiled
engine counts them in 32-bit integers (and no machine holds that many logged steps)."""


def period_count(span: float, period: float, span_key: str, period_key: str) -> int:
    """``round(span / period)``, the number of periods in a span, checked: finite and at most
    :data:`MAX_COUNT`. Both values are finite and > 0 (the sections check that first), but
    their ratio can still overflow (``1e308 / 5e-5``) or exceed any integer the run can use.

    Raises:
        ConfigError: naming both keys, their values and the ratio, and which to change.
    """
    ratio = span / period
    if math.isfinite(ratio) and ratio <= MAX_COUNT:
        return round(ratio)
    shown = f"{ratio:.3g}" if math.isfinite(ratio) else "more than 1.8e308"
    raise ConfigError(
        f"{span_key} / {period_key} = {span:g} s / {period:g} s = {shown} periods: expected at "
        f"most {MAX_COUNT:,}; shorten {span_key} or lengthen {period_key}",
        key=period_key,
    )

"""Validation helpers with scikit-learn-style messages: one line naming the parameter, the problem and the fix.

Every check in the package raises :class:`ScenarioError` (a ``ValueError``), which the CLI prints as
``error: <key>: <problem>; <fix>`` with exit status 2. This module imports only the standard library,
so the CLI can import it at start-up.

Example
-------
>>> check_choice("scheme", "2D", ("proposed", "2d"))
Traceback (most recent call last):
...
uav_secrecy.validation.ScenarioError: scheme: unknown value '2D'; choose one of 'proposed', '2d' (did you mean '2d'?)
>>> check_number("tol", 1e-5, minimum=0.0)
1e-05
"""

from __future__ import annotations

import difflib
import math
import numbers
from typing import Any, Iterable, Sequence

__all__ = ["PicklableError", "ScenarioError", "check_choice", "check_integer", "check_number", "did_you_mean"]


def _rebuild_error(cls: type, args: tuple, state: dict) -> BaseException:
    exc = cls.__new__(cls, *args)
    exc.args = args
    exc.__dict__.update(state)
    return exc


class PicklableError:
    """Mixin for exception classes whose ``__init__`` does not take their ``args``: they pickle (to and from
    worker processes) by their ``args`` and fields, without calling ``__init__`` again. Default exception
    pickling calls ``cls(*args)``, which fails or garbles the message for such classes.
    """

    def __reduce__(self):
        return _rebuild_error, (type(self), self.args, dict(vars(self)))


class ScenarioError(PicklableError, ValueError):
    """Invalid input. ``str(err)`` is a single line naming the key and the fix."""

    def __init__(self, key: str | None, message: str):
        self.key = key
        text = f"{key}: {message}" if key else message
        super().__init__(" ".join(text.split()))


def did_you_mean(value: str, allowed: Iterable[str], *, quote: str = "'") -> str:
    """``"did you mean 'x'?"`` for the closest allowed value, or ``""`` when none is close."""
    allowed = [str(a) for a in allowed]
    lower = {a.lower(): a for a in allowed}
    close = difflib.get_close_matches(str(value).lower(), list(lower), n=1)
    return f"did you mean {quote}{lower[close[0]]}{quote}?" if close else ""


def check_choice(key: str, value: Any, choices: Sequence[str]) -> str:
    """``value`` if it is one of ``choices``, else a :class:`ScenarioError` listing them (with a hint)."""
    if isinstance(value, str) and value in choices:
        return value
    hint = did_you_mean(value, choices) if isinstance(value, str) else ""
    listed = ", ".join(repr(c) for c in choices)
    raise ScenarioError(key, f"unknown value {value!r:.40}; choose one of {listed}" + (f" ({hint})" if hint else ""))


def check_number(key: str, value: Any, *, minimum: float | None = None, maximum: float | None = None,
                 strict_minimum: bool = False, unit: str = "") -> float:
    """``value`` as a finite float within ``[minimum, maximum]`` (``> minimum`` with ``strict_minimum``)."""
    what = f"a number{f' in {unit}' if unit else ''}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ScenarioError(key, f"expected {what}, got {type(value).__name__} {value!r:.40}; pass a plain number")
    try:
        v = float(value)
    except OverflowError:
        raise ScenarioError(key, "is too large for a float; give a realistic number") from None
    if not math.isfinite(v):
        raise ScenarioError(key, f"must be finite, got {v}; give a real number")
    if minimum is not None and (v <= minimum if strict_minimum else v < minimum):
        op = ">" if strict_minimum else ">="
        raise ScenarioError(key, f"must be {op} {minimum:g}, got {v:g}; pass {what} {op} {minimum:g}")
    if maximum is not None and v > maximum:
        raise ScenarioError(key, f"must be <= {maximum:g}, got {v:g}; pass {what} <= {maximum:g}")
    return v


def check_integer(key: str, value: Any, *, minimum: int | None = None) -> int:
    """``value`` as an int (bools refused) that is at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ScenarioError(key, f"expected an integer, got {value!r:.40}; pass a whole number")
    if minimum is not None and value < minimum:
        raise ScenarioError(key, f"must be >= {minimum}, got {value}; pass an integer >= {minimum}")
    return int(value)

"""Result objects: plain dataclasses that serialise to JSON (SciPy ``OptimizeResult`` in spirit).

Conventions shared by every result (``StaticResult``, ``MobileResult``, ``BoundResult``,
``PowerAllocation``, ...):

* ``status``: an integer with documented meanings in the class docstring; ``0`` is the normal outcome
  (optimal / converged / tolerance reached), positive values name another outcome.
* ``message``: one line saying what happened (never a traceback).
* ``success``: whether the returned solution answers the request (a field or a property).
* ``to_dict()`` / ``to_json()``: strict JSON (non-finite floats become ``null``).
* ``plot(ax=None, *, save=None)``: draws into ``ax`` (or new axes), writes the figure to ``save`` when
  given, and returns the matplotlib Figure (``.savefig()`` works on every result's plot).
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import numpy as np

__all__ = ["OMIT_NONE", "ROBUST_FIELD", "ResultBase", "save_figure", "to_jsonable"]

#: dataclass field metadata of optional fields (serialised only when set)
OMIT_NONE = {"omit_none": True}
#: the robust-design fields (serialised only when set)
ROBUST_FIELD = OMIT_NONE


def to_jsonable(value: Any) -> Any:
    """Convert numpy arrays/scalars, dataclasses and nested containers to JSON-safe Python objects.

    Non-finite floats become ``None`` so the output is strict JSON.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        if hasattr(value, "to_dict"):
            return value.to_dict()
        return {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    return value


class ResultBase:
    """Mixin for result dataclasses: ``to_dict()``, ``to_json()``.

    Fields whose dataclass metadata has ``{"json": False}`` are left out of the dict; fields with
    ``{"omit_none": True}`` are left out while they are None (e.g. the robust-design fields of a
    scenario without location uncertainty, so that the paper's results keep their exact JSON).
    """

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if f.metadata.get("json", True) is False:
                continue
            if f.metadata.get("omit_none") and getattr(self, f.name) is None:
                continue
            out[f.name] = to_jsonable(getattr(self, f.name))
        return out

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)


def save_figure(artist: Any, save: Any = None) -> Any:
    """The Figure of ``artist`` (an Axes or a Figure), written to ``save`` when given."""
    fig = artist if not hasattr(artist, "get_figure") or artist.get_figure() is None else artist.get_figure()
    if save is not None:
        fig.savefig(save)
    return fig

"""Shared plotting conventions: one look for ground nodes and mission end points in every figure."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .scenario import Scenario

__all__ = ["draw_nodes"]


def draw_nodes(ax, scenario: Scenario, *, start_end: bool = False, start_m: Sequence[float] | None = None,
               end_m: Sequence[float] | None = None, scale: float = 1.0, eavesdropper_label: str = "eavesdropper"):
    """Mark GRs (blue triangles), eavesdroppers (red crosses) and, with ``start_end``, the mission start
    (open circle) and end (filled square) on a horizontal map ``ax``.

    ``start_m``/``end_m`` default to the scenario's mission; ``scale`` multiplies the marker sizes.
    """
    s2 = scale * scale
    r = scenario.nodes.receivers
    ax.scatter(r[:, 0], r[:, 1], marker="^", s=28 * s2, color="tab:blue", edgecolor="k", linewidths=0.5, zorder=5,
               label="GR")
    e = scenario.nodes.eavesdroppers
    if len(e):
        ax.scatter(e[:, 0], e[:, 1], marker="X", s=30 * s2, color="tab:red", edgecolor="k", linewidths=0.5, zorder=5,
                   label=eavesdropper_label)
    if start_end:
        mission = scenario.mission
        s = np.asarray(start_m if start_m is not None else mission.start_m, dtype=float)
        t = np.asarray(end_m if end_m is not None else mission.end_m, dtype=float)
        ax.scatter([s[0]], [s[1]], marker="o", s=30 * s2, facecolor="white", edgecolor="k", linewidths=1.0, zorder=6,
                   label="start")
        ax.scatter([t[0]], [t[1]], marker="s", s=30 * s2, facecolor="k", edgecolor="k", zorder=6, label="end")

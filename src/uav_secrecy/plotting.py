"""Shared plotting conventions: one look for ground nodes and mission end points, one colour per scheme and per
eavesdropper mode, in every figure (the paper's figures, the study figures, ``MobileResult.plot``)."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .results import save_figure
from .scenario import Scenario

__all__ = ["JAMMER_COLOUR", "MODE_COLOURS", "SCHEME_STYLE", "draw_nodes", "plot_bound_result", "plot_mobile_result"]

#: each scheme's colour, marker and line style: distinct, so coinciding curves stay distinguishable
SCHEME_STYLE: dict[str, dict] = {
    "proposed": dict(color="C3", marker="o", ls="-"),
    "2d": dict(color="C0", marker="s", ls="--"),
    "fhf-adaptive": dict(color="C2", marker="^", ls="-", ms=4.5),
    "fhf-constant": dict(color="k", marker="x", ls=":", ms=3.5),
    "jammer-hover": dict(color="C1", marker="v", ls="-.", ms=4.5),
    "jammer-straight": dict(color="C9", marker="D", ls="--", ms=3.5),
    "no-jammer": dict(color="0.45", marker="s", ls=":", ms=3.5),
}
#: the jammer's colour in every figure (its path, its power) and in the explorer
JAMMER_COLOUR = "#e377c2"
#: each eavesdropper mode's colour (placement and robust-design figures, study CDFs)
MODE_COLOURS: dict[str, str] = {"non-colluding": "C2", "colluding": "C4"}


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


def plot_mobile_result(result, ax=None, *, save=None):
    """The 2x2 figure of a mobile plan (``MobileResult.plot``): horizontal trajectory with the nodes, start and
    end, altitude, power and per-slot secrecy rate versus time. ``ax``: optional 2x2 array of axes; ``save``:
    optional file name. Returns the figure."""
    import matplotlib.pyplot as plt  # lazy: heavy and optional for solving

    if ax is None:
        fig, axes = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    else:
        axes = np.asarray(ax)
        fig = axes.flat[0].figure
    ax_xy, ax_z, ax_p, ax_r = np.asarray(axes).ravel()[:4]
    full = result.full_trajectory_m()
    t_full = np.arange(result.slots + 2) * result.slot_s
    label = f"{result.scheme} ({result.eavesdropper_mode})"
    colour = SCHEME_STYLE.get(result.scheme, {}).get("color", "C0")
    ax_xy.plot(full[:, 0], full[:, 1], "-", color=colour, lw=1.2, label="trajectory")
    ax_xy.plot(result.trajectory_m[:, 0], result.trajectory_m[:, 1], ".", color=colour, ms=3)
    jam = result.full_jammer_trajectory_m() if hasattr(result, "full_jammer_trajectory_m") else None
    if jam is not None:
        static = result.jammer_start_m is None
        ax_xy.plot(jam[:, 0], jam[:, 1], "D" if static else "-", color=JAMMER_COLOUR, lw=1.2, ms=6,
                   label="jammer" + (" (static)" if static else ""))
        if not static:
            ax_xy.plot(result.jammer_trajectory_m[:, 0], result.jammer_trajectory_m[:, 1], ".", color=JAMMER_COLOUR,
                       ms=3)
    if result.scenario is not None:
        draw_nodes(ax_xy, result.scenario, start_end=True, start_m=result.start_m, end_m=result.end_m, scale=1.6)
    ax_xy.set_xlabel("x (m)")
    ax_xy.set_ylabel("y (m)")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_title(f"{label}: {result.average_secrecy_rate_bps_hz:.4f} bps/Hz")
    ax_xy.legend(loc="best", fontsize=8)

    ax_z.plot(t_full, full[:, 2], "-", color="C1", label="transmitter")
    if jam is not None:
        tj = t_full if result.jammer_start_m is not None else result.time_s
        ax_z.plot(tj, jam[:, 2], "-", color=JAMMER_COLOUR, label="jammer")
        ax_z.legend(loc="best", fontsize=8)
    ax_z.set_xlabel("time (s)")
    ax_z.set_ylabel("altitude z (m)")
    if result.scenario is not None:
        ax_z.axhline(result.scenario.uav.altitude_min_m, color="0.6", ls=":", lw=1)
        ax_z.axhline(result.scenario.uav.altitude_max_m, color="0.6", ls=":", lw=1)

    ax_p.step(result.time_s, result.power_w, where="mid", color="C4", label="transmit power")
    ax_p.set_xlabel("time (s)")
    ax_p.set_ylabel("transmit power (W)")
    if jam is not None:
        ax_j = ax_p.twinx()
        ax_j.step(result.time_s, result.jammer_power_w, where="mid", color=JAMMER_COLOUR, label="jamming power")
        ax_j.set_ylabel("jamming power (W)", color=JAMMER_COLOUR)
        ax_j.tick_params(axis="y", colors=JAMMER_COLOUR)
        ax_p.legend(handles=ax_p.get_lines() + ax_j.get_lines(), loc="best", fontsize=8)

    ax_r.step(result.time_s, result.secrecy_rate_bps_hz, where="mid", color="C5")
    ax_r.axhline(result.average_secrecy_rate_bps_hz, color="0.4", ls="--", lw=1, label="average")
    if getattr(result, "no_jammer_average_secrecy_rate_bps_hz", None) is not None:
        ax_r.axhline(result.no_jammer_average_secrecy_rate_bps_hz, color=JAMMER_COLOUR, ls=":", lw=1,
                     label="average without the jammer")
    ax_r.set_xlabel("time (s)")
    ax_r.set_ylabel("secrecy rate (bps/Hz)")
    ax_r.legend(loc="best", fontsize=8)
    return save_figure(fig, save)


def plot_bound_result(result, ax=None, *, save=None):
    """The figure of a certificate (``BoundResult.plot``): the upper bound and the best plan's rate per refinement
    level against the cumulative time, and the best plan's horizontal path with the bound's maximiser. ``ax``:
    optional pair of axes; ``save``: optional file name. Returns the figure."""
    import matplotlib.pyplot as plt  # lazy: heavy and optional for solving

    if ax is None:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), constrained_layout=True)
    else:
        axes = np.asarray(ax).ravel()
        fig = axes[0].figure
    ax_gap, ax_xy = axes[:2]
    levels = result.levels
    t = np.cumsum([lv.get("time_s", 0.0) for lv in levels])
    ax_gap.plot(t, [lv["bound_bps_hz"] for lv in levels], "-o", color="0.3", ms=4, label="certified upper bound")
    ax_gap.plot(t, [lv["plan_bps_hz"] for lv in levels], "-s", color=SCHEME_STYLE["proposed"]["color"], ms=4,
                label="best plan found")
    ax_gap.set_xlabel("time (s, cumulative over the refinement levels)")
    ax_gap.set_ylabel("average secrecy rate (bps/Hz)")
    ax_gap.set_title(f"certified within {100 * result.gap:.2f} % of the best possible "
                     f"(tolerance {100 * result.tolerance:g} %)")
    ax_gap.legend(loc="best", fontsize=8)
    colour = SCHEME_STYLE.get(result.scheme, {}).get("color", "C0")
    if result.plan_trajectory_m is not None:
        ax_xy.plot(result.plan_trajectory_m[:, 0], result.plan_trajectory_m[:, 1], "-", color=colour, lw=1.2,
                   label=f"best plan ({result.plan_rate_bps_hz:.4f} bps/Hz)")
    if result.trajectory_m is not None:
        ax_xy.plot(result.trajectory_m[:, 0], result.trajectory_m[:, 1], ".", color="0.45", ms=3,
                   label=f"bound's maximiser (boxes of {result.cell_m:.3g} m)")
    if result.scenario is not None:
        draw_nodes(ax_xy, result.scenario, start_end=True, scale=1.4)
    ax_xy.set_xlabel("x (m)")
    ax_xy.set_ylabel("y (m)")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_title(f"{result.scheme} ({result.eavesdropper_mode}), T = {result.duration_s:g} s: bound "
                    f"{result.upper_bound_bps_hz:.4f} bps/Hz")
    ax_xy.legend(loc="upper right", fontsize=8)
    return save_figure(fig, save)

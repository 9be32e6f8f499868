"""Extension beyond the paper: the preset under the probabilistic line-of-sight channel in four environments.

The preset's nodes, mission and link budget, with the averaged probabilistic-LoS gain of Al-Hourani et al.
(IEEE WCL 2014) in the suburban, urban, dense-urban and high-rise environments (:mod:`uav_secrecy.channels`):

* ``ext_plos_placement``: the optimal quasi-stationary placement (P1-I / P1-II) in each environment, with free
  space for reference;
* ``ext_plos_trajectories``: the proposed design's trajectories at T = 50 s;
* ``ext_plos_rate_vs_duration``: the average secrecy rate vs T of the four schemes in each environment.

Checks (PASS/FAIL, in the report; not paper claims): at every T, proposed >= 2D >= fly-hover-fly adaptive >=
fly-hover-fly constant (1e-6 slack), per environment and mode; and the rate at the same T decreasing from
suburban to high-rise (what one might expect from the larger excess losses of the denser environments; it is
reported as measured). The mobile cases are the reproduction's (the paper's AO from fly-hover-fly, cached and
run in the worker pool with the others).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..plotting import draw_nodes
from ..scenario import Scenario
from ..vocabulary import EAVESDROPPER_MODES, SCHEMES
from .cases import Case
from .checks import Check
from .figures import COLUMN_WIDTH_IN, SCHEME_LABELS, SCHEME_STYLE, Figure, _plt, _save, _write_csv

__all__ = ["ENVIRONMENTS", "ChannelsSection", "channel_cases", "channels_section"]

#: the environments of the section, from the least to the most built up
ENVIRONMENTS = ("suburban", "urban", "dense-urban", "highrise-urban")
ENV_STYLE = {"free-space": dict(color="0.45", marker="*"), "suburban": dict(color="C2", marker="o"),
             "urban": dict(color="C0", marker="s"), "dense-urban": dict(color="C1", marker="^"),
             "highrise-urban": dict(color="C3", marker="D")}
TRAJECTORY_T_S = 50.0
_TOL = 1e-6


@dataclass
class ChannelsSection:
    """What the section produced: figures, checks and the rates (plain floats)."""

    figures: list[Figure]
    checks: list[Check]
    #: ``rates[environment][mode][scheme][T]`` (bps/Hz)
    rates: dict[str, dict[str, dict[str, dict[float, float]]]]
    durations_s: tuple[float, ...]
    #: ``placements[environment][mode]`` = (position (m), rate (bps/Hz))
    placements: dict[str, dict[str, tuple[list[float], float]]]


def plos_scenario(scenario: Scenario, environment: str) -> Scenario:
    """The scenario under the probabilistic-LoS channel of ``environment``."""
    return scenario.with_overrides({"channel.model": "probabilistic-los", "channel.environment": environment})


def durations(rate_durations_s: tuple[float, ...], quick: bool) -> tuple[float, ...]:
    """The section's T grid: the reproduction's, thinned (the quick plan, a smoke run: its shortest T and the
    trajectories' T; full: at most 7)."""
    ts = sorted(set(rate_durations_s) | {TRAJECTORY_T_S})
    if quick:
        return tuple(sorted({ts[0], TRAJECTORY_T_S}))
    if len(ts) <= 7:
        return tuple(ts)
    keep = {ts[0], ts[-1], TRAJECTORY_T_S}
    keep |= {ts[i] for i in np.linspace(0, len(ts) - 1, 7).round().astype(int)}
    return tuple(sorted(keep))


def channel_cases(scenario: Scenario, rate_durations_s: tuple[float, ...], method: str, power_dbm: float,
                  quick: bool) -> dict[str, dict]:
    """The section's cases: a static placement per environment and mode (at ``power_dbm``, with free space for
    reference) and the four schemes' plans at every T of :func:`durations`."""
    ts = durations(rate_durations_s, quick)
    static = {"free-space": {m: Case.make("static", scenario, mode=m, power_dbm=power_dbm) for m in EAVESDROPPER_MODES}}
    mobile = {}
    for env in ENVIRONMENTS:
        sc = plos_scenario(scenario, env)
        static[env] = {m: Case.make("static", sc, mode=m, power_dbm=power_dbm) for m in EAVESDROPPER_MODES}
        mobile[env] = {(m, s, T): Case.make("mobile", sc, mode=m, scheme=s, duration_s=T, method=method,
                                            bound_work=0.0)
                       for m in EAVESDROPPER_MODES for s in SCHEMES for T in ts}
    return {"static": static, "mobile": mobile, "durations": ts}


def flat_cases(cases: dict[str, Any]) -> list[Case]:
    return ([c for per in cases["static"].values() for c in per.values()]
            + [c for per in cases["mobile"].values() for c in per.values()])


def _placement_figure(out: Path, scenario: Scenario, placements: dict) -> Figure:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 0.95))
    draw_nodes(ax, scenario)
    rows = []
    for env, per in placements.items():
        for mode, fill in (("non-colluding", None), ("colluding", "white")):
            pos, rate = per[mode]
            style = dict(ENV_STYLE[env], ls="none", ms=4.5)
            if env == "free-space":   # large and behind: the suburban optimum lies almost on top of it
                style.update(ms=11, zorder=1, mfc="0.85" if fill is None else "white", mew=0.7)
            elif fill:
                style["mfc"] = fill
            ax.plot([pos[0]], [pos[1]], label=f"{env}, {mode}: z = {pos[2]:.0f} m, {rate:.3f}", **style)
            rows.append([env, mode, *map(float, pos), float(rate)])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Optimal placement, probabilistic LoS [paper preset]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=1, frameon=False, fontsize=5.5)
    files = _save(fig, out, "ext_plos_placement")
    files.append(_write_csv(out, "ext_plos_placement", ["environment", "mode", "x_m", "y_m", "z_m",
                                                          "secrecy_rate_bps_hz"], rows))
    return Figure("ext_plos_placement", "Extension: PLoS placement",
                  "Optimal quasi-stationary placement and its secrecy rate (bps/Hz) under the probabilistic-LoS "
                  "channel of each environment (filled: non-colluding, open: colluding eavesdroppers), with free "
                  "space (stars) for reference; the paper preset's nodes and link budget.", files)


def _trajectory_figure(out: Path, scenario: Scenario, plans: dict) -> Figure:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(2 * COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 0.95), sharey=True)
    rows = []
    for ax, mode in zip(axes, EAVESDROPPER_MODES):
        draw_nodes(ax, scenario, start_end=True)
        for env in ENVIRONMENTS:
            res = plans[env][mode]
            full = np.vstack([res["start_m"], res["trajectory_m"], res["end_m"]])
            ax.plot(full[:, 0], full[:, 1], "-", color=ENV_STYLE[env]["color"], lw=0.9,
                    label=f"{env} ({res['average_secrecy_rate_bps_hz']:.3f})")
            rows += [[env, mode, i, *map(float, full[i])] for i in range(len(full))]
        ax.set_title(f"{mode}, T = {TRAJECTORY_T_S:g} s [paper preset, probabilistic LoS]")
        ax.set_xlabel("x (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(loc="lower left", fontsize=5.5)
    axes[0].set_ylabel("y (m)")
    files = _save(fig, out, "ext_plos_trajectories")
    files.append(_write_csv(out, "ext_plos_trajectories", ["environment", "mode", "slot", "x_m", "y_m", "z_m"], rows))
    return Figure("ext_plos_trajectories", "Extension: PLoS trajectories",
                  f"The proposed design's trajectories at T = {TRAJECTORY_T_S:g} s under the probabilistic-LoS "
                  "channel of each environment (legend: average secrecy rate, bps/Hz).", files)


def _rate_figure(out: Path, rates: dict, ts: tuple[float, ...]) -> Figure:
    plt = _plt()
    fig, axes = plt.subplots(2, len(ENVIRONMENTS), figsize=(2 * COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 1.25),
                             sharex=True, sharey="row")
    rows = []
    for j, env in enumerate(ENVIRONMENTS):
        for i, mode in enumerate(EAVESDROPPER_MODES):
            ax = axes[i, j]
            for scheme in SCHEMES:
                style = dict(ms=2.5) | SCHEME_STYLE[scheme]
                if scheme == "fhf-adaptive":
                    style["mfc"] = "none"
                ax.plot(ts, [rates[env][mode][scheme][T] for T in ts], label=SCHEME_LABELS[scheme], **style)
            ax.set_title(f"{env}, {mode}", fontsize=6.5)
            if i == 1:
                ax.set_xlabel("T (s)")
            if j == 0:
                ax.set_ylabel("average secrecy rate (bps/Hz)")
            rows += [[env, mode, float(T), *(rates[env][mode][s][T] for s in SCHEMES)] for T in ts]
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, frameon=False, bbox_to_anchor=(0.5, -0.06))
    fig.suptitle("Average secrecy rate vs T under probabilistic LoS [paper preset]", fontsize=7.5)
    files = _save(fig, out, "ext_plos_rate_vs_duration")
    files.append(_write_csv(out, "ext_plos_rate_vs_duration",
                            ["environment", "mode", "duration_s", *(s.replace("-", "_") for s in SCHEMES)], rows))
    return Figure("ext_plos_rate_vs_duration", "Extension: PLoS rate vs T",
                  "Average secrecy rate vs the mission duration T of the four schemes under the probabilistic-LoS "
                  "channel of each environment (top: non-colluding, bottom: colluding eavesdroppers).", files)


def _checks(rates: dict, ts: tuple[float, ...]) -> list[Check]:
    checks = []
    for env in ENVIRONMENTS:
        for mode in EAVESDROPPER_MODES:
            r = rates[env][mode]
            worst = min(r[a][T] - r[b][T] for T in ts for a, b in zip(SCHEMES, SCHEMES[1:]))
            where = min(((r[a][T] - r[b][T], a, b, T) for T in ts for a, b in zip(SCHEMES, SCHEMES[1:])))
            checks.append(Check(
                f"ext-plos-scheme-order-{env}-{mode}", "Ext. PLoS",
                "each scheme is at least the one with fewer degrees of freedom",
                f"proposed >= 2D >= fly-hover-fly adaptive >= fly-hover-fly constant at every T of "
                f"{ts[0]:g}..{ts[-1]:g} s ({_TOL:g} slack)",
                f"{env}, {mode}: smallest difference {worst:+.4f} bps/Hz ({where[1]} - {where[2]} at T = {where[3]:g} s)",
                worst >= -_TOL))
    for mode in EAVESDROPPER_MODES:
        drops = [(rates[a][mode]["proposed"][T] - rates[b][mode]["proposed"][T], a, b, T)
                 for T in ts for a, b in zip(ENVIRONMENTS, ENVIRONMENTS[1:])]
        low = min(drops)
        at50 = ", ".join(f"{e} {rates[e][mode]['proposed'][TRAJECTORY_T_S]:.3f}" for e in ENVIRONMENTS)
        checks.append(Check(
            f"ext-plos-environment-order-{mode}", "Ext. PLoS",
            "the denser the environment, the lower the secrecy rate at the same T",
            "proposed design's rate decreasing from suburban to urban to dense-urban to high-rise at every T "
            f"({_TOL:g} slack)",
            f"{mode}: at T = {TRAJECTORY_T_S:g} s {at50} bps/Hz; smallest step {low[0]:+.4f} ({low[1]} - {low[2]} at "
            f"T = {low[3]:g} s). The excess losses also cut the eavesdroppers' links, more than the receivers' "
            "(they are seen at lower elevations, mostly without LoS)", low[0] >= -_TOL))
    return checks


def channels_section(out: Path | str, scenario: Scenario, cases: dict[str, Any], results: dict) -> ChannelsSection:
    """Draw and check the section into ``out`` from the finished ``cases`` (:func:`channel_cases`)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ts = cases["durations"]
    rates = {env: {m: {s: {T: results[cases["mobile"][env][(m, s, T)]]["average_secrecy_rate_bps_hz"] for T in ts}
                       for s in SCHEMES} for m in EAVESDROPPER_MODES} for env in ENVIRONMENTS}
    placements = {env: {m: (list(map(float, results[c]["position_m"])), float(results[c]["secrecy_rate_bps_hz"]))
                        for m, c in per.items()} for env, per in cases["static"].items()}
    plans = {env: {m: results[cases["mobile"][env][(m, "proposed", TRAJECTORY_T_S)]] for m in EAVESDROPPER_MODES}
             for env in ENVIRONMENTS}
    figures = [_placement_figure(out, scenario, placements), _trajectory_figure(out, scenario, plans),
               _rate_figure(out, rates, ts)]
    return ChannelsSection(figures, _checks(rates, ts), rates, ts, placements)

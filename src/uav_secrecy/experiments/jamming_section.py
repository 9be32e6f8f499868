"""Extension beyond the paper: a cooperative jammer UAV (Zhong, Yao & Xu, IEEE Commun. Lett. 2019).

The reading's nodes, mission and link budget with the jammer of the preset ``paper-jammer`` (start (-305, 780, 200) m,
end (-60, -200, 200) m, the transmitter's motion limits and powers, 10 m separation), with receivers that do not
(c = 0) and that do (c = 1) cancel the jamming signal (:mod:`uav_secrecy.jamming`, :mod:`uav_secrecy.jamming_design`):

* ``ext_jam_rate_vs_duration``: the average secrecy rate vs T of the proposed joint design, the benchmarks
  ``jammer-straight`` and ``jammer-hover`` and the proposed design without the jammer, both modes, c = 0 and 1;
* ``ext_jam_trajectories``: both UAVs' paths of the proposed design at T = 50 s (with the plan without the jammer).

Checks (PASS/FAIL, in the report; not paper claims), per mode and c, at every T with 1e-6 relative slack: the
proposed design is at least each benchmark, and each benchmark is at least the design without the jammer (the
issue's expectation ``proposed >= each benchmark >= no-jammer``; the second part is not implied by the model: a
benchmark's jammer follows a fixed path and, with c = 0, its constant power also hits the receivers). The cases run
in the reproduction's worker pool with the others, on the fast back end.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..plotting import JAMMER_COLOUR, SCHEME_STYLE, draw_nodes
from ..scenario import Scenario, load_scenario
from ..vocabulary import EAVESDROPPER_MODES, JAMMER_SCHEMES, SCHEME_LABELS
from .cases import Case
from .channels_section import TRAJECTORY_T_S, durations   # the same T grid as the PLoS section
from .checks import Check
from .figures import COLUMN_WIDTH_IN, Figure, _plt, _save, _write_csv

__all__ = ["JammingSection", "has_jamming_section", "jamming_cases", "jamming_flat_cases", "jamming_scenario",
           "jamming_section"]

#: receivers that do not (False, c = 0) and that do (True, c = 1) cancel the jamming signal
CANCELS = (False, True)
#: the curves of the rate figure: the three jammer schemes and the design without the jammer
CURVES = JAMMER_SCHEMES + ("no-jammer",)
LABELS = SCHEME_LABELS | {"no-jammer": "No jammer (proposed, p_J = 0)"}
_REL_TOL = 1e-6


@dataclass
class JammingSection:
    """What the section produced: figures, checks and the rates (plain floats)."""

    figures: list[Figure]
    checks: list[Check]
    #: ``rates[c][mode][curve][T]`` (bps/Hz), ``c`` = "c=0" / "c=1", curves :data:`CURVES`
    rates: dict[str, dict[str, dict[str, dict[float, float]]]]
    durations_s: tuple[float, ...]


def _presets() -> dict[str, dict]:
    return {name: load_scenario(name).to_dict() for name in ("paper", "paper-50db")}


def has_jamming_section(scenario: Scenario) -> bool:
    """The section runs on a scenario with a ``[jammer]`` and on both readings of the preset (which get the jammer
    of ``paper-jammer``)."""
    return scenario.jammer is not None or scenario.to_dict() in _presets().values()


def jamming_scenario(scenario: Scenario, cancel: bool) -> Scenario:
    """``scenario`` with its jammer (the preset ``paper-jammer``'s when it has none) and ``receivers_cancel_jamming
    = cancel``."""
    data = scenario.to_dict()
    if scenario.jammer is None:
        data["jammer"] = load_scenario("paper-jammer").jammer.to_dict()
    data["jammer"]["receivers_cancel_jamming"] = bool(cancel)
    return Scenario.from_dict(data, name=scenario.name, source=scenario.source)


def _key(cancel: bool) -> str:
    return "c=1" if cancel else "c=0"


def jamming_cases(scenario: Scenario, rate_durations_s: tuple[float, ...], quick: bool) -> dict[str, Any]:
    """The section's cases: the three jammer schemes at every T of :func:`durations`, both modes, c = 0 and 1 (the
    proposed case also reports the design without the jammer), and the plan without the jammer at T = 50 s."""
    ts = durations(rate_durations_s, quick)
    mobile, alone = {}, {}
    for cancel in CANCELS:
        sc = jamming_scenario(scenario, cancel)
        for m in EAVESDROPPER_MODES:
            for s in JAMMER_SCHEMES:
                for T in ts:
                    mobile[(_key(cancel), m, s, T)] = Case.make("mobile", sc, mode=m, scheme=s, duration_s=T,
                                                                method="fast", bound_work=0.0)
    for m in EAVESDROPPER_MODES:
        alone[m] = Case.make("mobile", scenario.without_jammer(), mode=m, scheme="proposed", duration_s=TRAJECTORY_T_S,
                             method="fast", bound_work=0.0)
    return {"mobile": mobile, "alone": alone, "durations": ts}


def jamming_flat_cases(cases: dict[str, Any]) -> list[Case]:
    return list(cases["mobile"].values()) + list(cases["alone"].values())


def _rate_figure(out: Path, name: str, rates: dict, ts: tuple[float, ...]) -> Figure:
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(2 * COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 1.3), sharex=True)
    rows = []
    for i, cancel in enumerate(CANCELS):
        for j, mode in enumerate(EAVESDROPPER_MODES):
            ax = axes[i, j]
            for curve in CURVES:
                ax.plot(ts, [rates[_key(cancel)][mode][curve][T] for T in ts], label=LABELS[curve],
                        **(dict(ms=3) | SCHEME_STYLE[curve]))
            ax.set_title(f"{mode}, receivers {'cancel' if cancel else 'do not cancel'} the jamming "
                         f"({_key(cancel)})", fontsize=6.5)
            if i == 1:
                ax.set_xlabel("T (s)")
            if j == 0:
                ax.set_ylabel("average secrecy rate (bps/Hz)")
            ax.grid(alpha=0.3)
            rows += [[_key(cancel), mode, float(T), *(rates[_key(cancel)][mode][c][T] for c in CURVES)] for T in ts]
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, frameon=False, bbox_to_anchor=(0.5, -0.07), fontsize=6)
    fig.suptitle(f"Average secrecy rate vs T with a cooperative jammer [{name}]", fontsize=7.5)
    files = _save(fig, out, "ext_jam_rate_vs_duration")
    files.append(_write_csv(out, "ext_jam_rate_vs_duration",
                            ["receivers_cancel", "mode", "duration_s", *(c.replace("-", "_") for c in CURVES)], rows))
    return Figure("ext_jam_rate_vs_duration", "Extension: jammer, rate vs T",
                  "Average secrecy rate vs the mission duration T with the cooperative jammer: the proposed joint "
                  "design (both trajectories and both powers), the two jammer benchmarks (the transmitter's part "
                  "optimised as in the proposed design) and the proposed design without the jammer (top: the "
                  "receivers do not cancel the jamming signal, c = 0; bottom: they do, c = 1).", files)


def _trajectory_figure(out: Path, name: str, scenario: Scenario, plans: dict, alone: dict) -> Figure:
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(2 * COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 1.9))
    rows = []
    for i, cancel in enumerate(CANCELS):
        for j, mode in enumerate(EAVESDROPPER_MODES):
            ax = axes[i, j]
            draw_nodes(ax, scenario, start_end=True, scale=0.8)
            base = alone[mode]
            full0 = np.vstack([base["start_m"], base["trajectory_m"], base["end_m"]])
            ax.plot(full0[:, 0], full0[:, 1], ":", color="0.45", lw=0.9,
                    label=f"no jammer ({base['average_secrecy_rate_bps_hz']:.3f})")
            res = plans[_key(cancel)][mode]
            full = np.vstack([res["start_m"], res["trajectory_m"], res["end_m"]])
            jam = np.vstack([res["jammer_start_m"], res["jammer_trajectory_m"], res["jammer_end_m"]])
            ax.plot(full[:, 0], full[:, 1], "-", color=SCHEME_STYLE["proposed"]["color"], lw=1.0,
                    label=f"transmitter ({res['average_secrecy_rate_bps_hz']:.3f})")
            ax.plot(jam[:, 0], jam[:, 1], "-", color=JAMMER_COLOUR, lw=1.0, label="jammer")
            ax.plot(jam[[0, -1], 0], jam[[0, -1], 1], "o", color=JAMMER_COLOUR, ms=2.5, mfc="white")
            ax.set_title(f"{mode}, {_key(cancel)}, T = {TRAJECTORY_T_S:g} s", fontsize=6.5)
            ax.set_aspect("equal", adjustable="datalim")
            ax.legend(loc="lower left", fontsize=5)
            if i == 1:
                ax.set_xlabel("x (m)")
            if j == 0:
                ax.set_ylabel("y (m)")
            for uav, path, power in (("transmitter", full, res["power_w"]), ("jammer", jam, res["jammer_power_w"])):
                for k, point in enumerate(path):
                    p = float(power[k - 1]) if 1 <= k <= len(power) else ""
                    rows.append([_key(cancel), mode, uav, k, *map(float, point), p])
    fig.suptitle(f"Proposed joint design, both UAVs [{name}] (legend: average secrecy rate, bps/Hz)", fontsize=7.5)
    files = _save(fig, out, "ext_jam_trajectories")
    files.append(_write_csv(out, "ext_jam_trajectories",
                            ["receivers_cancel", "mode", "uav", "point", "x_m", "y_m", "z_m", "power_w"], rows))
    return Figure("ext_jam_trajectories", "Extension: jammer, trajectories",
                  f"The proposed joint design's paths at T = {TRAJECTORY_T_S:g} s: the transmitter (red), the "
                  "jammer (pink; open circles: its start and end) and the proposed design without the jammer "
                  "(dotted). Points: start, N waypoints, end; the CSV has each slot's power.", files)


def _checks(name: str, rates: dict, ts: tuple[float, ...]) -> list[Check]:
    checks = []
    for cancel in CANCELS:
        for mode in EAVESDROPPER_MODES:
            r = rates[_key(cancel)][mode]

            def worst(pairs):
                return min(((r[a][T] - r[b][T]) / max(abs(r[b][T]), 1e-12), a, b, T) for T in ts for a, b in pairs)

            top = worst([("proposed", s) for s in JAMMER_SCHEMES[1:]])
            low = worst([(s, "no-jammer") for s in JAMMER_SCHEMES[1:]])
            where = f"{{}} - {{}} at T = {{:g}} s"
            checks.append(Check(
                f"ext-jam-proposed-best-{_key(cancel)}-{mode}", "Ext. jammer",
                "the proposed joint design is at least each jammer benchmark",
                f"proposed >= jammer-straight and >= jammer-hover at every T of {ts[0]:g}..{ts[-1]:g} s "
                f"({_REL_TOL:g} relative slack)",
                f"{name}, {mode}, {_key(cancel)}: smallest relative difference {top[0]:+.4f} "
                f"({where.format(*top[1:])})", top[0] >= -_REL_TOL))
            checks.append(Check(
                f"ext-jam-benchmarks-above-no-jammer-{_key(cancel)}-{mode}", "Ext. jammer",
                "each jammer benchmark is at least the design without the jammer",
                f"jammer-straight and jammer-hover >= the proposed design without the jammer at every T of "
                f"{ts[0]:g}..{ts[-1]:g} s ({_REL_TOL:g} relative slack)",
                f"{name}, {mode}, {_key(cancel)}: smallest relative difference {low[0]:+.4f} "
                f"({where.format(*low[1:])}; at T = {TRAJECTORY_T_S:g} s: "
                + ", ".join(f"{c} {r[c][TRAJECTORY_T_S]:.4f}" for c in CURVES) + " bps/Hz)", low[0] >= -_REL_TOL))
    return checks


def jamming_section(out: Path | str, scenario: Scenario, cases: dict[str, Any], results: dict,
                    name: str = "paper") -> JammingSection:
    """Draw and check the section into ``out`` from the finished ``cases`` (:func:`jamming_cases`); ``name``: the
    reading, in the figure titles."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ts = cases["durations"]
    rates: dict = {}
    for cancel in CANCELS:
        for mode in EAVESDROPPER_MODES:
            per = {s: {T: float(results[cases["mobile"][(_key(cancel), mode, s, T)]]["average_secrecy_rate_bps_hz"])
                       for T in ts} for s in JAMMER_SCHEMES}
            per["no-jammer"] = {T: float(results[cases["mobile"][(_key(cancel), mode, "proposed", T)]]
                                         ["no_jammer_average_secrecy_rate_bps_hz"]) for T in ts}
            rates.setdefault(_key(cancel), {})[mode] = per
    plans = {_key(c): {m: results[cases["mobile"][(_key(c), m, "proposed", TRAJECTORY_T_S)]] for m in EAVESDROPPER_MODES}
             for c in CANCELS}
    alone = {m: results[c] for m, c in cases["alone"].items()}
    figures = [_rate_figure(out, name, rates, ts), _trajectory_figure(out, name, scenario, plans, alone)]
    return JammingSection(figures, _checks(name, rates, ts), rates, ts)

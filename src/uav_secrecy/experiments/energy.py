"""Extension beyond the paper: the average secrecy rate under a propulsion-energy budget.

On the preset with the default rotary-wing model (Zeng, Xu & Zhang, TWC 2019), proposed scheme, both modes, at
T = 50 s and T = 80 s, for budgets from the least energy that flies the mission in T to above the unconstrained plan's
energy:

* ``ext_energy_rate``: the average secrecy rate vs the budget; each budget's plan is the better of the AO from
  fly-hover-fly (blended toward the least-energy flight as far as the budget needs) and the AO from the previous
  (smaller) budget's plan, which is feasible for this one;
* ``ext_energy_speed``: the horizontal speed per move of three budgets (the least energy, halfway, unconstrained).

Checks (PASS/FAIL, in the report): the rate is non-decreasing in the budget, every plan within its budget, and above
the unconstrained plan's energy the plan is the unconstrained plan itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..initial import least_energy_j
from ..mobile import MobileResult, solve_mobile
from ..scenario import Scenario
from ..vocabulary import EAVESDROPPER_MODES
from .checks import Check
from .figures import COLUMN_WIDTH_IN, Figure, _plt, _save, _titles, _write_csv

__all__ = ["EnergySection", "energy_section", "energy_steps"]

DURATIONS_S = (50.0, 80.0)
#: budgets as shares of the way from the least energy to the unconstrained plan's energy (above 1: not binding)
SHARES = (0.0, 0.03, 0.1, 0.2, 0.3, 0.45, 0.6, 0.75, 0.9, 1.02, 1.2)
QUICK_SHARES = (0.0, 0.45, 1.2)
SPEED_SHARES = (0.0, 0.45, 1.2)


@dataclass
class EnergySection:
    """What the extension section produced: its figures, checks and data (plain floats)."""

    figures: list[Figure]
    checks: list[Check]
    #: ``"T mode"`` -> budgets (J), rates (bps/Hz), energies (J), the least and the unconstrained energy
    curves: dict[str, dict[str, Any]]


def _curve(base: Scenario, mode: str, shares: tuple[float, ...]) -> dict[str, Any]:
    free = solve_mobile(base, mode=mode, init="fhf")
    least, top = least_energy_j(base), free.propulsion_energy_j
    budgets = [least + s * (top - least) for s in shares]
    plans: list[MobileResult] = []
    for budget in budgets:
        sc = base.with_overrides({"mission.energy_budget_j": budget})
        plan = solve_mobile(sc, mode=mode, init="fhf")
        if plans and budget < top:   # the previous plan is within this budget: a second start, never worse
            other = solve_mobile(sc, mode=mode, init=plans[-1].trajectory_m)
            plan = other if other.average_secrecy_rate_bps_hz > plan.average_secrecy_rate_bps_hz else plan
        plans.append(plan)
    return {"free": free, "least": least, "top": top, "budgets": budgets, "plans": plans}


def _speeds(plan: MobileResult) -> np.ndarray:
    moves = np.diff(plan.full_trajectory_m(), axis=0)
    return np.hypot(moves[:, 0], moves[:, 1]) / plan.slot_s


def _rate_figure(out: Path, data: dict, reading: str) -> Figure:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 0.85))
    rows = []
    styles = {"non-colluding": "-o", "colluding": "--s"}
    for (T, mode), d in data.items():
        colour = "C0" if T == DURATIONS_S[0] else "C3"
        rates = [p.average_secrecy_rate_bps_hz for p in d["plans"]]
        ax.plot(np.array(d["budgets"]) / 1e3, rates, styles[mode], color=colour, ms=3, lw=1.0,
                label=f"T = {T:g} s, {mode}")
        ax.axvline(d["top"] / 1e3, color=colour, ls=":", lw=0.6)
        rows += [[T, mode, b, r, p.propulsion_energy_j, d["least"], d["top"]]
                 for b, r, p in zip(d["budgets"], rates, d["plans"])]
    ax.set_xlabel("propulsion-energy budget (kJ)")
    ax.set_ylabel("average secrecy rate (bps/Hz)")
    ax.set_title(_titles("Extension", reading, "rate vs propulsion-energy budget")[0])
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, frameon=False, fontsize=6)
    files = _save(fig, out, "ext_energy_rate")
    files.append(_write_csv(out, "ext_energy_rate", ["duration_s", "mode", "budget_j", "rate_bps_hz", "energy_j",
                                                      "least_energy_j", "unconstrained_energy_j"], rows))
    return Figure("ext_energy_rate", "Extension: energy budget",
                  "Average secrecy rate vs the propulsion-energy budget (preset, proposed scheme, rotary-wing model of "
                  "Zeng et al. 2019), from the least energy that flies the mission in T; dotted: the unconstrained "
                  "plan's energy.", files)


def _speed_figure(out: Path, data: dict, shares: tuple[float, ...], reading: str) -> Figure:
    plt = _plt()
    fig, axes = plt.subplots(len(DURATIONS_S), 2, figsize=(2 * COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 1.45),
                             sharey=True, squeeze=False, constrained_layout=True)
    rows = []
    for r, T in enumerate(DURATIONS_S):
        for c, mode in enumerate(EAVESDROPPER_MODES):
            ax, d = axes[r, c], data[(T, mode)]
            top = 0.0
            for k, share in enumerate(SPEED_SHARES):
                i = shares.index(share)
                plan, budget = d["plans"][i], d["budgets"][i]
                v = _speeds(plan)
                t = np.arange(1, v.size + 1) * plan.slot_s
                label = "unconstrained" if share > 1 else f"budget {budget / 1e3:.2f} kJ"
                ax.step(t, v, where="post", lw=0.9, color=f"C{k}", label=f"{label} ({plan.average_secrecy_rate_bps_hz:.3f})")
                rows += [[T, mode, budget, j + 1, float(s)] for j, s in enumerate(v)]
                top = max(top, float(np.max(v)))
            ax.set_title(f"T = {T:g} s, {mode}", fontsize=7)
            ax.set_ylim(0.0, 1.6 * top)    # room for the legend above the curves
            ax.legend(loc="upper center", fontsize=5, ncol=2)
            if r == len(DURATIONS_S) - 1:
                ax.set_xlabel("time (s)")
        axes[r, 0].set_ylabel("horizontal speed (m/s)")
    fig.suptitle(_titles("Extension", reading, "speed profiles under three energy budgets")[0], fontsize=7.5)
    files = _save(fig, out, "ext_energy_speed")
    files.append(_write_csv(out, "ext_energy_speed", ["duration_s", "mode", "budget_j", "move", "speed_mps"], rows))
    return Figure("ext_energy_speed", "Extension: speed under a budget",
                  "Horizontal speed per move (each move one slot) of the plans at the least energy, halfway and "
                  "unconstrained; legends give each plan's average secrecy rate (bps/Hz).", files)


def _checks(data: dict) -> list[Check]:
    checks = []
    for (T, mode), d in data.items():
        rates = np.array([p.average_secrecy_rate_bps_hz for p in d["plans"]])
        steps = np.diff(rates)
        checks.append(Check(f"ext-energy-monotone-{T:g}-{mode}", "Ext. energy",
                            "more energy cannot lower the best rate", "rate non-decreasing in the budget (1e-9 slack)",
                            f"T = {T:g} s, {mode}: largest decrease {max(0.0, float(-steps.min())):.2e} bps/Hz; "
                            f"{rates[0]:.4f} at {d['least']:.0f} J to {rates[-1]:.4f}", bool(np.all(steps >= -1e-9))))
        over = max(p.propulsion_energy_j / b - 1.0 for p, b in zip(d["plans"], d["budgets"]))
        above = [p for p, b in zip(d["plans"], d["budgets"]) if b >= d["top"]]
        same = all(np.array_equal(p.trajectory_m, d["free"].trajectory_m) and
                   p.average_secrecy_rate_bps_hz == d["free"].average_secrecy_rate_bps_hz for p in above)
        checks.append(Check(f"ext-energy-budget-{T:g}-{mode}", "Ext. energy", "every plan flies within its budget",
                            "propulsion energy <= budget (1e-6 relative) for every budget",
                            f"T = {T:g} s, {mode}: largest energy / budget - 1 = {over:+.1e}", over <= 1e-6))
        checks.append(Check(f"ext-energy-unconstrained-{T:g}-{mode}", "Ext. energy",
                            "a budget the plan does not reach changes nothing",
                            "above the unconstrained plan's energy the plan equals it exactly",
                            f"T = {T:g} s, {mode}: {len(above)} budget(s) above {d['top']:.0f} J, "
                            f"{'identical' if same else 'different'} plans", bool(above) and same))
    return checks


def energy_steps(quick: bool) -> int:
    """How many times :func:`energy_section` calls its ``step``."""
    return len(DURATIONS_S) * len(EAVESDROPPER_MODES)


def energy_section(scenario: Scenario, out: Path | str, *, quick: bool = False, reading: str = "",
                   step: Callable[[str], None] = lambda label: None) -> EnergySection:
    """Compute, draw and check the energy-budget extension into ``out`` (the preset's reading folder; ``reading``
    names it in the figures' titles); ``step(label)`` is called before each of its :func:`energy_steps` curves
    (progress, Ctrl-C checkpoints)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    shares = QUICK_SHARES if quick else SHARES
    data = {}
    for T in DURATIONS_S:
        base = scenario.with_overrides({"mission.duration_s": T, "uav.propulsion": {}})
        for mode in EAVESDROPPER_MODES:
            step(f"energy budget, T = {T:g} s, {mode}")
            data[(T, mode)] = _curve(base, mode, shares)
    figures = [_rate_figure(out, data, reading), _speed_figure(out, data, shares, reading)]
    curves = {f"{T:g} {mode}": {"budgets_j": list(map(float, d["budgets"])),
                                "rates_bps_hz": [float(p.average_secrecy_rate_bps_hz) for p in d["plans"]],
                                "energies_j": [float(p.propulsion_energy_j) for p in d["plans"]],
                                "least_energy_j": float(d["least"]), "unconstrained_energy_j": float(d["top"])}
              for (T, mode), d in data.items()}
    return EnergySection(figures, _checks(data), curves)

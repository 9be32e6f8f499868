"""Extension beyond the paper: robust design under eavesdropper location uncertainty.

On the preset (T = 50 s, proposed scheme, both modes), for eavesdropper radii 0..50 m:

* ``ext_robust_rate``: the worst-case average secrecy rate of the robust design (the better of the AO from
  fly-hover-fly and the AO from the nominal plan, both on the worst-case objective) and of the nominal
  design (planned for the estimated positions) scored at its worst case;
* ``ext_robust_trajectories``: robust vs nominal trajectories at r = 25 m with the uncertainty disks drawn;
* ``ext_robust_mc``: the distribution of the achieved rate of both designs over node placements sampled
  uniformly in the disks and fixed over the mission (Monte Carlo), with the exact worst case marked.

Checks (PASS/FAIL, in the report): robust >= nominal-at-worst-case at every radius, the robust worst case
non-increasing in the radius, r = 0 identical to the nominal design, no Monte Carlo draw below the exact
worst case. The worst case is per slot (nodes may move inside their disks); the Monte Carlo shows how
conservative that is for nodes that stay put.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..evaluation import _monte_carlo, evaluate_plan
from ..mobile import solve_mobile
from ..plotting import MODE_COLOURS, SCHEME_STYLE, draw_nodes
from ..scenario import Scenario
from ..vocabulary import EAVESDROPPER_MODES
from .checks import Check
from .figures import COLUMN_WIDTH_IN, Figure, _plt, _save, _titles, _write_csv

__all__ = ["RobustnessSection", "robustness_section", "section_steps"]

RADII_M = tuple(float(r) for r in range(0, 55, 5))
QUICK_RADII_M = (0.0, 25.0, 50.0)
SHOW_RADIUS_M = 25.0
MC_SAMPLES = 2000
_TOL = 1e-9
_ROBUST = SCHEME_STYLE["proposed"]["color"]  # the robust plans are of the proposed scheme


@dataclass
class RobustnessSection:
    """What the extension section produced: its figures, checks and data (plain floats)."""

    figures: list[Figure]
    checks: list[Check]
    rates: dict[str, dict[str, list[float]]]
    radii_m: tuple[float, ...]


def _designs(scenario: Scenario, radii: tuple[float, ...], step: Callable[[str], None]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for mode in EAVESDROPPER_MODES:
        nominal = solve_mobile(scenario, mode=mode, init="fhf")
        robust, at_worst, nominal_rate = [], [], []
        plans = {}
        for r in radii:
            step(f"robust design, {mode}, r = {r:g} m")
            sc = scenario.with_overrides({"nodes.eavesdropper_uncertainty_m": r})
            plan = solve_mobile(sc, mode=mode, init="fhf")
            if r > 0:   # the AO from the nominal plan as a second start: never below the nominal design's worst case
                other = solve_mobile(sc, mode=mode, init=nominal.trajectory_m)
                plan = other if other.average_secrecy_rate_bps_hz > plan.average_secrecy_rate_bps_hz else plan
            plans[r] = plan
            robust.append(plan.average_secrecy_rate_bps_hz)
            ev = evaluate_plan(sc, nominal, samples=1, mode=mode)
            at_worst.append(ev.worst_case_average_secrecy_rate_bps_hz)
            nominal_rate.append(ev.nominal_average_secrecy_rate_bps_hz)
        out[mode] = {"nominal": nominal, "plans": plans, "robust": robust, "nominal_at_worst": at_worst}
    return out


def _rate_figure(out: Path, data: dict, radii: tuple[float, ...], reading: str) -> Figure:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 0.8))
    rows = []
    for mode in EAVESDROPPER_MODES:
        colour = MODE_COLOURS[mode]
        d = data[mode]
        ax.plot(radii, d["robust"], "-o", color=colour, label=f"robust design, {mode}")
        ax.plot(radii, d["nominal_at_worst"], "--s", color=colour, mfc="white",
                label=f"nominal design at its worst case, {mode}")
        rows += [[mode, r, a, b] for r, a, b in zip(radii, d["robust"], d["nominal_at_worst"])]
    ax.set_xlabel("eavesdropper location uncertainty r (m)")
    ax.set_ylabel("worst-case average secrecy rate (bps/Hz)")
    drawn, title = _titles("Extension", reading, "robust design vs location uncertainty")
    ax.set_title(drawn)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=1, frameon=False)
    files = _save(fig, out, "ext_robust_rate")
    files.append(_write_csv(out, "ext_robust_rate", ["mode", "radius_m", "robust_bps_hz",
                                                      "nominal_at_worst_case_bps_hz"], rows))
    return Figure("ext_robust_rate", f"{title}: robust design",
                  "Worst-case average secrecy rate vs the eavesdroppers' location uncertainty (preset, T = 50 s): "
                  "the robust design and the nominal design scored at its worst case.", files)


def _trajectory_figure(out: Path, scenario: Scenario, data: dict, radius: float, reading: str) -> Figure:
    plt = _plt()
    from matplotlib.patches import Circle

    fig, axes = plt.subplots(1, 2, figsize=(2 * COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 0.95), sharey=True)
    rows = []
    for ax, mode in zip(axes, EAVESDROPPER_MODES):
        draw_nodes(ax, scenario, start_end=True)
        for w in scenario.nodes.eavesdroppers:
            ax.add_patch(Circle(w, radius, facecolor="tab:red", alpha=0.12, edgecolor="tab:red", lw=0.6))
        for name, plan, style in (("nominal", data[mode]["nominal"], dict(color="0.4", ls="--")),
                                  ("robust", data[mode]["plans"][radius], dict(color=_ROBUST, ls="-"))):
            full = plan.full_trajectory_m()
            ax.plot(full[:, 0], full[:, 1], lw=1.0, label=f"{name} ({plan.average_secrecy_rate_bps_hz:.3f})", **style)
            rows += [[mode, name, i, *map(float, full[i])] for i in range(len(full))]
        ax.set_title(f"{mode}, r = {radius:g} m")
        ax.set_xlabel("x (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(loc="lower left", fontsize=5.5)
    axes[0].set_ylabel("y (m)")
    drawn, title = _titles("Extension", reading, "robust and nominal trajectories")
    fig.suptitle(drawn, y=1.02)
    files = _save(fig, out, "ext_robust_trajectories")
    files.append(_write_csv(out, "ext_robust_trajectories", ["mode", "design", "slot", "x_m", "y_m", "z_m"], rows))
    return Figure("ext_robust_trajectories", f"{title}: robust trajectories",
                  f"Robust (solid) vs nominal (dashed) trajectories with the eavesdroppers' uncertainty disks "
                  f"(r = {radius:g} m); legends give each plan's own objective (worst case for the robust one).", files)


def _mc_figure(out: Path, scenario: Scenario, data: dict, radius: float, samples: int,
               reading: str) -> tuple[Figure, dict]:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(2 * COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 0.75))
    rows, stats = [], {}
    sc = scenario.with_overrides({"nodes.eavesdropper_uncertainty_m": radius})
    for ax, mode in zip(axes, EAVESDROPPER_MODES):
        for name, plan, colour in (("nominal", data[mode]["nominal"], "0.45"),
                                   ("robust", data[mode]["plans"][radius], _ROBUST)):
            draws = _monte_carlo(sc, plan.trajectory_m, plan.power_w, mode, samples, seed=0)
            worst = evaluate_plan(sc, plan, samples=1, mode=mode).worst_case_average_secrecy_rate_bps_hz
            stats[(mode, name)] = {"min": float(draws.min()), "mean": float(draws.mean()), "worst": worst,
                                   "below": int(np.sum(draws < worst - _TOL * max(1.0, abs(worst))))}
            v = np.sort(draws)
            ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", color=colour,
                    label=f"{name}: mean {draws.mean():.3f}, min {draws.min():.3f}")
            ax.axvline(worst, color=colour, ls=":", lw=1.0, label=f"{name}: exact worst case {worst:.3f}")
            rows += [[mode, name, i, float(x)] for i, x in enumerate(draws)]
        ax.set_title(f"{mode}, r = {radius:g} m")
        ax.set_xlabel("average secrecy rate (bps/Hz)")
        ax.legend(loc="upper left", fontsize=5.2)
    axes[0].set_ylabel("empirical CDF over fixed placements")
    drawn, title = _titles("Extension", reading, "achieved rate over fixed eavesdropper placements")
    fig.suptitle(drawn, y=1.02)
    files = _save(fig, out, "ext_robust_mc")
    files.append(_write_csv(out, "ext_robust_mc", ["mode", "design", "draw", "average_secrecy_rate_bps_hz"], rows))
    return Figure("ext_robust_mc", f"{title}: Monte Carlo",
                  f"Achieved average secrecy rate over {samples} eavesdropper placements uniform in the disks and "
                  f"fixed over the mission (r = {radius:g} m), with each plan's exact per-slot worst case.", files), stats


def _checks(data: dict, radii: tuple[float, ...], mc: dict) -> list[Check]:
    checks = []
    for mode in EAVESDROPPER_MODES:
        d = data[mode]
        gaps = [a - b for a, b in zip(d["robust"], d["nominal_at_worst"])]
        checks.append(Check(f"ext-robust-beats-nominal-{mode}", "Ext. rate",
                            "the robust design is at least as good as the nominal one against the worst case",
                            "robust worst case >= nominal design's worst case (1e-9 slack) at every radius",
                            f"{mode}: min difference {min(gaps):+.4f} bps/Hz over r = {radii[0]:g}..{radii[-1]:g} m",
                            min(gaps) >= -1e-9))
        steps = np.diff(d["robust"])
        checks.append(Check(f"ext-monotone-{mode}", "Ext. rate",
                            "the guaranteed rate cannot increase with the uncertainty",
                            "robust worst case non-increasing in r (1e-6 slack)",
                            f"{mode}: largest increase {max(steps.max(), 0.0):.2e} bps/Hz; "
                            f"{d['robust'][0]:.4f} at r = 0 to {d['robust'][-1]:.4f} at r = {radii[-1]:g} m",
                            bool(np.all(steps <= 1e-6))))
        p0 = d["plans"][radii[0]] if radii[0] == 0.0 else None
        same = p0 is not None and np.array_equal(p0.trajectory_m, d["nominal"].trajectory_m) and \
            p0.average_secrecy_rate_bps_hz == d["nominal"].average_secrecy_rate_bps_hz
        checks.append(Check(f"ext-radius-zero-{mode}", "Ext. rate", "radius 0 is the paper's model",
                            "the r = 0 robust plan equals the nominal plan exactly",
                            f"{mode}: {'identical' if same else 'different'} plans "
                            f"({d['robust'][0]:.6f} vs {d['nominal'].average_secrecy_rate_bps_hz:.6f} bps/Hz)", bool(same)))
    below = sum(v["below"] for v in mc.values())
    worst_margin = min(v["min"] - v["worst"] for v in mc.values())
    checks.append(Check("ext-mc-above-worst-case", "Ext. MC",
                        "no placement inside the disks does worse than the exact worst case",
                        "Monte Carlo draws below the exact worst case (1e-9 relative slack): 0",
                        f"{below} draws below; smallest margin min(draw) - worst case = {worst_margin:+.4f} bps/Hz",
                        below == 0))
    return checks


def section_steps(quick: bool) -> int:
    """How many times :func:`robustness_section` calls its ``step``."""
    return len(EAVESDROPPER_MODES) * len(QUICK_RADII_M if quick else RADII_M) + 3


def robustness_section(scenario: Scenario, out: Path | str, *, quick: bool = False,
                       step: Callable[[str], None] = lambda label: None, reading: str = "paper") -> RobustnessSection:
    """Compute, draw and check the robust-design extension into ``out`` (the preset's reading folder; ``reading``
    names it in the figure titles). ``step(label)`` is called before each of its :func:`section_steps` steps
    (progress, Ctrl-C checkpoints)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    radii = QUICK_RADII_M if quick else RADII_M
    samples = 400 if quick else MC_SAMPLES
    base = scenario.with_overrides({"mission.duration_s": 50.0})
    data = _designs(base, radii, step)
    step("robust design: rate figure")
    figures = [_rate_figure(out, data, radii, reading)]
    step("robust design: trajectory figure")
    figures.append(_trajectory_figure(out, base, data, SHOW_RADIUS_M, reading))
    step("robust design: Monte Carlo")
    mc_fig, mc = _mc_figure(out, base, data, SHOW_RADIUS_M, samples, reading)
    figures.append(mc_fig)
    rates = {m: {"robust": list(map(float, data[m]["robust"])),
                 "nominal_at_worst_case": list(map(float, data[m]["nominal_at_worst"]))} for m in EAVESDROPPER_MODES}
    return RobustnessSection(figures, _checks(data, radii, mc), rates, radii)

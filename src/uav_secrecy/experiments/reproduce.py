"""Reproduce every figure of the paper's Section V with one call (``uav-secrecy reproduce``).

Pipeline: build the independent :class:`~uav_secrecy.experiments.cases.Case` list for the plan,
run the missing ones in a process pool (cached in ``<out>/cache``), draw Figs. 2-10 with their CSV
data, check the paper's qualitative claims on the data (PASS/FAIL, never hidden), and write
``report.md`` and ``report.html``.
"""

from __future__ import annotations

import html
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..bounds import WORK_PER_SECOND
from ..mobile import SCHEMES
from ..scenario import Scenario, load_scenario
from .cases import Case, CaseCache, run_cases
from .figures import (Figure, fig2_region_map, fig3_locations, fig4_rate_vs_power, fig56_trajectories,
                      fig78_altitude_power, fig910_rate_vs_duration)

__all__ = ["Check", "ReproductionPlan", "ReproductionReport", "make_plan", "reproduce"]

MODES = ("non-colluding", "colluding")
ZERO_RATE = 0  # region code of static.altitude_region_map


@dataclass(frozen=True)
class ReproductionPlan:
    """What to compute. ``full`` matches the paper's figures; ``quick`` is a coarse smoke run."""

    powers_dbm: tuple[float, ...]
    region_spacing_m: float
    trajectory_durations_s: tuple[float, ...]
    rate_durations_s: tuple[float, ...]
    method: str
    quick: bool
    #: deterministic budget of each certified bound, in predicted cell operations of the box DP
    #: (``bounds.WORK_PER_SECOND`` per second here); a wall-clock limit would make results load-dependent
    bound_work: float = 15.0 * WORK_PER_SECOND


def make_plan(scenario: Scenario, quick: bool = False, method: str | None = None) -> ReproductionPlan:
    """Durations start at the shortest feasible one and reach 100 s (at least 8 points in full mode)."""
    from ..initial import shortest_feasible_duration

    t_min = shortest_feasible_duration(scenario)
    slot = scenario.mission.slot_s
    if method is None:
        from ..mobile import available_methods

        method = "fast" if "fast" in available_methods() else "reference"

    def on_grid(values):
        return tuple(sorted({max(t_min, math.ceil(v / slot - 1e-9) * slot) for v in values}))

    if quick:
        return ReproductionPlan(
            powers_dbm=(0.0, 10.0, 20.0, 30.0, 40.0), region_spacing_m=25.0,
            trajectory_durations_s=on_grid((41.0, 42.0, 50.0)),
            rate_durations_s=on_grid((t_min, 50.0, 70.0, 100.0)), method=method, quick=True, bound_work=2.0 * WORK_PER_SECOND)
    return ReproductionPlan(
        powers_dbm=tuple(float(p) for p in np.arange(0.0, 40.01, 2.5)), region_spacing_m=5.0,
        trajectory_durations_s=on_grid((41.0, 42.0, 50.0)),
        rate_durations_s=on_grid((t_min, 41.0, 42.0, 45.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0)),
        method=method, quick=False, bound_work=15.0 * WORK_PER_SECOND)


@dataclass
class Check:
    """One qualitative claim of the paper, checked on the reproduced data."""

    claim: str
    passed: bool
    detail: str


@dataclass
class ReproductionReport:
    out_dir: Path
    plan: ReproductionPlan
    figures: list[Figure]
    checks: list[Check]
    headline: list[dict[str, Any]]
    wall_time_s: float
    cases_total: int
    cases_cached: int
    files: list[str] = field(default_factory=list)
    gaps: list[dict[str, Any]] = field(default_factory=list)

    @property
    def all_passed(self) -> bool:
        return all(c.passed for c in self.checks)


# --------------------------------------------------------------------------- #
def _cases(scenario: Scenario, plan: ReproductionPlan) -> dict[str, dict]:
    static = {m: [Case.make("static", scenario, mode=m, power_dbm=p) for p in plan.powers_dbm] for m in MODES}
    region = {m: Case.make("region", scenario, mode=m, spacing_m=plan.region_spacing_m) for m in MODES}
    durations = sorted(set(plan.trajectory_durations_s) | set(plan.rate_durations_s))
    mobile = {(m, s, T): Case.make("mobile", scenario, mode=m, scheme=s, duration_s=T, method=plan.method,
                                   bound_work=plan.bound_work if s == "proposed" else 0.0)
              for m in MODES for s in SCHEMES for T in durations
              if s == "proposed" or T in plan.rate_durations_s}
    return {"static": static, "region": region, "mobile": mobile}


def _min_dist(point, nodes) -> float:
    nodes = np.asarray(nodes, dtype=float)
    if nodes.size == 0:
        return math.inf
    return float(np.min(np.linalg.norm(nodes - np.asarray(point[:2]), axis=1)))


def _mean_dist(point, nodes) -> float:
    nodes = np.asarray(nodes, dtype=float)
    if nodes.size == 0:
        return math.inf
    return float(np.mean(np.linalg.norm(nodes - np.asarray(point[:2]), axis=1)))


def _checks(scenario: Scenario, plan: ReproductionPlan, static: dict, region: dict, rates: dict,
            trajectories: dict) -> list[Check]:
    tol = 1e-6
    checks: list[Check] = []
    # 1. scheme ordering at every T
    bad = []
    for m in MODES:
        for T in plan.rate_durations_s:
            vals = [rates[m][s][T] for s in SCHEMES]
            if any(vals[i] < vals[i + 1] - tol for i in range(len(vals) - 1)):
                bad.append(f"{m} T={T:g}: " + " / ".join(f"{v:.4f}" for v in vals))
    checks.append(Check("3D proposed >= 2D >= FHF-adaptive >= FHF-constant at every T (Figs. 9-10)", not bad,
                        "; ".join(bad) if bad else f"{len(MODES) * len(plan.rate_durations_s)} (mode, T) pairs ordered"))
    # 2. non-colluding >= colluding
    bad = [f"static P={p:g}" for p, a, b in zip(plan.powers_dbm, static["non-colluding"], static["colluding"])
           if a["secrecy_rate_bps_hz"] < b["secrecy_rate_bps_hz"] - tol]
    bad += [f"{s} T={T:g}" for s in SCHEMES for T in plan.rate_durations_s
            if rates["non-colluding"][s][T] < rates["colluding"][s][T] - tol]
    checks.append(Check("non-colluding secrecy rate >= colluding secrecy rate (Figs. 4, 9, 10)", not bad,
                        ", ".join(bad) if bad else "holds for every P and every (scheme, T)"))
    # 3. zero-rate region only for colluding
    zeros = {m: int((np.asarray(region[m]["region"]) == ZERO_RATE).sum()) for m in MODES}
    checks.append(Check("a zero-rate region exists only for colluding eavesdroppers (Fig. 2)",
                        zeros["non-colluding"] == 0 and zeros["colluding"] > 0,
                        f"zero-rate cells: non-colluding {zeros['non-colluding']}, colluding {zeros['colluding']}"))
    # 4. z* = z_min in the Fig. 3/4 setup
    zmin = scenario.uav.altitude_min_m
    bad = [f"{m} P={p:g}: z={r['position_m'][2]:.2f}" for m in MODES
           for p, r in zip(plan.powers_dbm, static[m]) if abs(r["position_m"][2] - zmin) > 1e-3]
    checks.append(Check("optimal altitude z* = z_min in the Fig. 3/4 setup", not bad,
                        ", ".join(bad) if bad else f"z* = {zmin:g} m for all {2 * len(plan.powers_dbm)} solves"))
    # 5. colluding optimum farther from the eavesdroppers (as a group: mean distance to them)
    eves = scenario.nodes.eavesdroppers
    pairs = [(p, _mean_dist(a["position_m"], eves), _mean_dist(b["position_m"], eves),
              _min_dist(a["position_m"], eves), _min_dist(b["position_m"], eves))
             for p, a, b in zip(plan.powers_dbm, static["non-colluding"], static["colluding"])]
    bad = [f"P={p:g}: {dn:.1f} vs {dc:.1f} m" for p, dn, dc, _, _ in pairs if dc < dn - 1e-3]
    p, dn, dc, nn, nc = pairs[-1]
    checks.append(Check("the colluding optimum is farther from the eavesdroppers (mean distance) than the "
                        "non-colluding one (Fig. 3)", not bad,
                        ", ".join(bad) if bad else
                        f"at P={p:g} dBm mean distance {dn:.1f} m (non-colluding) vs {dc:.1f} m (colluding); "
                        f"to the nearest eavesdropper {nn:.1f} vs {nc:.1f} m"))
    # 6. optimum moves away from GRs and eavesdroppers as P grows
    bad = []
    for m in MODES:
        d_gr = [_min_dist(r["position_m"], scenario.nodes.receivers) for r in static[m]]
        d_ev = [_min_dist(r["position_m"], eves) for r in static[m]]
        for name, d in (("GRs", d_gr), ("eavesdroppers", d_ev)):
            if any(d[i + 1] < d[i] - 1e-2 for i in range(len(d) - 1)):
                bad.append(f"{m}, distance to {name}: " + ", ".join(f"{v:.1f}" for v in d))
    checks.append(Check("the optimal location moves away from GRs and eavesdroppers as P grows (Fig. 3)", not bad,
                        "; ".join(bad) if bad else "distances to the nearest GR and eavesdropper are non-decreasing in P"))
    # 7. colluding: zero power in some slots
    silent = {T: int((np.asarray(r["power_w"]) <= 1e-9).sum()) for T, r in trajectories["colluding"].items()}
    checks.append(Check("under colluding eavesdroppers the power is zero in some slots (Fig. 8)",
                        all(v > 0 for v in silent.values()),
                        ", ".join(f"T={T:g}: {v} silent slots" for T, v in sorted(silent.items()))))
    # 8. rates grow with T
    bad = []
    for m in MODES:
        for s in SCHEMES:
            series = [rates[m][s][T] for T in plan.rate_durations_s]
            if any(series[i + 1] < series[i] - tol for i in range(len(series) - 1)):
                bad.append(f"{m} {s}: " + ", ".join(f"{v:.4f}" for v in series))
    checks.append(Check("average secrecy rates grow with T for every scheme (Figs. 9-10)", not bad,
                        "; ".join(bad) if bad else "non-decreasing for all 4 schemes in both modes"))
    return checks


def reproduce(scenario: Scenario | str = "paper", out_dir: Path | str = "reproduction", *, quick: bool = False,
              jobs: int = 1, method: str | None = None,
              progress: Callable[[int, int, str], None] | None = None) -> ReproductionReport:
    """Compute, draw and check Figs. 2-10.

    Parameters
    ----------
    scenario : scenario or preset name (default ``"paper"``)
    out_dir : output directory (created); ``cache/`` inside keeps finished cases
    quick : coarse smoke run (fewer points, coarser grids)
    jobs : worker processes
    method : trajectory back end (default: ``fast`` when available)
    progress : ``progress(done, total, label)`` after each finished case

    Output
    ------
    ReproductionReport with the figures, the PASS/FAIL checks and the headline numbers.
    """
    t0 = time.perf_counter()
    scenario = load_scenario(scenario)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plan = make_plan(scenario, quick=quick, method=method)
    cases = _cases(scenario, plan)
    flat = [c for cs in cases["static"].values() for c in cs] + list(cases["region"].values()) + \
        list(cases["mobile"].values())
    state = {"done": 0, "cached": 0}

    def on_case(case: Case, cached: bool) -> None:
        state["done"] += 1
        state["cached"] += int(cached)
        if progress:
            progress(state["done"], len(flat), case.label)

    results = run_cases(flat, CaseCache(out / "cache"), jobs=jobs, progress=on_case)

    static = {m: [results[c] for c in cases["static"][m]] for m in MODES}
    region = {m: results[cases["region"][m]] for m in MODES}
    rates = {m: {s: {T: results[cases["mobile"][(m, s, T)]]["average_secrecy_rate_bps_hz"]
                     for T in plan.rate_durations_s} for s in SCHEMES} for m in MODES}
    trajectories = {m: {T: results[cases["mobile"][(m, "proposed", T)]] for T in plan.trajectory_durations_s}
                    for m in MODES}
    bounds = {m: {T: results[cases["mobile"][(m, "proposed", T)]]["upper_bound_bps_hz"] for T in plan.rate_durations_s}
              for m in MODES}

    figures = [
        fig2_region_map(out, scenario, region["non-colluding"], "non-colluding", "fig2a"),
        fig2_region_map(out, scenario, region["colluding"], "colluding", "fig2b"),
        fig3_locations(out, scenario, static, plan.powers_dbm),
        fig4_rate_vs_power(out, static, plan.powers_dbm),
        fig56_trajectories(out, scenario, trajectories["non-colluding"], "non-colluding", "fig5"),
        fig56_trajectories(out, scenario, trajectories["colluding"], "colluding", "fig6"),
        fig78_altitude_power(out, trajectories["non-colluding"], "non-colluding", "fig7"),
        fig78_altitude_power(out, trajectories["colluding"], "colluding", "fig8"),
        fig910_rate_vs_duration(out, rates["non-colluding"], "non-colluding", "fig9", bound=bounds["non-colluding"]),
        fig910_rate_vs_duration(out, rates["colluding"], "colluding", "fig10", bound=bounds["colluding"]),
    ]
    checks = _checks(scenario, plan, static, region, rates, trajectories)
    headline = _headline(scenario, plan, static, rates)
    gaps = [{"mode": m, "duration_s": T, "proposed": rates[m]["proposed"][T], "upper_bound": bounds[m][T],
             "gap": bounds[m][T] / rates[m]["proposed"][T] - 1.0} for m in MODES for T in plan.rate_durations_s]
    report = ReproductionReport(out, plan, figures, checks, headline, time.perf_counter() - t0, len(flat),
                                state["cached"], gaps=gaps)
    report.files = [f for fig in figures for f in fig.files] + _write_reports(report, scenario)
    return report


def _headline(scenario: Scenario, plan: ReproductionPlan, static: dict, rates: dict) -> list[dict[str, Any]]:
    rows = []
    p_ref = scenario.uav.max_power_dbm
    if p_ref in plan.powers_dbm:
        i = plan.powers_dbm.index(p_ref)
        for m in MODES:
            r = static[m][i]
            rows.append({"quantity": f"static optimum, {m}, P = {p_ref:g} dBm",
                         "value": f"{r['secrecy_rate_bps_hz']:.4f} bps/Hz at "
                                  f"({r['position_m'][0]:.1f}, {r['position_m'][1]:.1f}, {r['position_m'][2]:.0f}) m",
                         "benchmark": f"{r['benchmark_secrecy_rate_bps_hz']:.4f} bps/Hz"})
    for m in MODES:
        for T in plan.rate_durations_s:
            if T in (min(plan.rate_durations_s), 50.0, max(plan.rate_durations_s)):
                rows.append({"quantity": f"mobile, {m}, T = {T:g} s",
                             "value": " / ".join(f"{rates[m][s][T]:.4f}" for s in SCHEMES),
                             "benchmark": "proposed / 2d / fhf-adaptive / fhf-constant"})
    return rows


def _write_reports(report: ReproductionReport, scenario: Scenario) -> list[str]:
    plan = report.plan
    n_pass = sum(c.passed for c in report.checks)
    lines = [
        "# Reproduction of Yao & Xu, Section V",
        "",
        f"Scenario `{scenario.name}`; {'quick' if plan.quick else 'full'} plan; trajectory method `{plan.method}`; "
        f"{report.cases_total} cases ({report.cases_cached} from cache) in {report.wall_time_s:.1f} s.",
        "",
        f"## Checks of the paper's claims: {n_pass}/{len(report.checks)} PASS",
        "",
        "| result | claim | detail |",
        "|---|---|---|",
    ]
    lines += [f"| {'PASS' if c.passed else 'FAIL'} | {c.claim} | {c.detail} |" for c in report.checks]
    lines += ["", "## Headline numbers", "", "| quantity | value | benchmark / columns |", "|---|---|---|"]
    lines += [f"| {r['quantity']} | {r['value']} | {r['benchmark']} |" for r in report.headline]
    lines += ["", f"## Optimality gap of the proposed design (certified upper bound, deterministic budget of "
                  f"{plan.bound_work:.2g} cell operations, about {plan.bound_work / WORK_PER_SECOND:.0f} s here, per bound)", "",
              "| mode | T (s) | proposed (bps/Hz) | upper bound (bps/Hz) | gap |", "|---|---|---|---|---|"]
    lines += [f"| {g['mode']} | {g['duration_s']:g} | {g['proposed']:.4f} | {g['upper_bound']:.4f} | "
              f"{100 * g['gap']:.2f} % |" for g in report.gaps]
    lines += ["", "## Figures", ""]
    for fig in report.figures:
        lines += [f"### {fig.title} (`{fig.name}`)", "", fig.caption, "", f"![{fig.title}]({fig.name}.png)", "",
                  "Files: " + ", ".join(f"[{f}]({f})" for f in fig.files), ""]
    md = "\n".join(lines) + "\n"
    (report.out_dir / "report.md").write_text(md, encoding="utf-8")

    esc = html.escape
    rows = "".join(f"<tr class='{'pass' if c.passed else 'fail'}'><td>{'PASS' if c.passed else 'FAIL'}</td>"
                   f"<td>{esc(c.claim)}</td><td>{esc(c.detail)}</td></tr>" for c in report.checks)
    head = "".join(f"<tr><td>{esc(r['quantity'])}</td><td>{esc(r['value'])}</td><td>{esc(r['benchmark'])}</td></tr>"
                   for r in report.headline)
    figs = "".join(f"<figure><h3>{esc(f.title)}</h3><img src='{esc(f.name)}.png' alt='{esc(f.title)}'>"
                   f"<figcaption>{esc(f.caption)} " + " ".join(f"<a href='{esc(x)}'>{esc(x)}</a>" for x in f.files) +
                   "</figcaption></figure>" for f in report.figures)
    gap_rows = "".join(f"<tr><td>{esc(g['mode'])}</td><td>{g['duration_s']:g}</td><td>{g['proposed']:.4f}</td>"
                       f"<td>{g['upper_bound']:.4f}</td><td>{100 * g['gap']:.2f} %</td></tr>" for g in report.gaps)
    page = f"""<!doctype html><html lang="en"><head><meta charset="utf-8">
<title>Reproduction of Yao &amp; Xu, Section V</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:auto;padding:1em}}table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:.3em .5em;font-size:.9em}}tr.pass td:first-child{{color:#070;font-weight:bold}}
tr.fail td:first-child{{color:#b00;font-weight:bold}}figure{{display:inline-block;width:28em;vertical-align:top;margin:.5em}}
img{{width:100%}}</style></head><body>
<h1>Reproduction of Yao &amp; Xu, Section V</h1>
<p>Scenario <code>{esc(scenario.name)}</code>; {'quick' if plan.quick else 'full'} plan; method <code>{esc(plan.method)}</code>;
{report.cases_total} cases ({report.cases_cached} from cache) in {report.wall_time_s:.1f} s.</p>
<h2>Checks: {n_pass}/{len(report.checks)} PASS</h2><table><tr><th>result</th><th>claim</th><th>detail</th></tr>{rows}</table>
<h2>Headline numbers</h2><table><tr><th>quantity</th><th>value</th><th>benchmark / columns</th></tr>{head}</table>
<h2>Optimality gap of the proposed design</h2><table><tr><th>mode</th><th>T (s)</th><th>proposed</th>
<th>upper bound</th><th>gap</th></tr>{gap_rows}</table>
<h2>Figures</h2>{figs}</body></html>
"""
    (report.out_dir / "report.html").write_text(page, encoding="utf-8")
    return ["report.md", "report.html"]

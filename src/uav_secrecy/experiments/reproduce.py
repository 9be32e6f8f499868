"""Reproduce every figure of the paper's Section V with one call (``uav-secrecy reproduce``).

Pipeline: build the independent :class:`~uav_secrecy.experiments.cases.Case` list for each reading
(scenario) and plan, run the missing ones in one process pool (cached in ``<out>/cache``), draw
Figs. 2-10 with their CSV data, check every qualitative claim of Section V on the data
(:mod:`~uav_secrecy.experiments.checks`, PASS/FAIL, never hidden), and write ``report.md`` and
``report.html``.

Two readings of the paper's link budget (it writes beta_0 = -30 dBm, sigma^2 = -80 dBm):

* ``paper``: beta_0 is a gain of -30 dB, SNR at 1 m = 80 dB at 30 dBm;
* ``paper-50db``: "-30 dBm" converted to watts (1e-6) and used as the gain (-60 dB), SNR 50 dB.

:func:`reproduce_readings` runs several readings into ``<out>/<name>/`` each and writes a top-level
report with the claims side by side and a conclusion; :func:`reproduce` runs one scenario into ``out``.
"""

from __future__ import annotations

import html
import math
import re
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from ..bounds import WORK_PER_SECOND
from ..fileio import atomic_write_text
from ..interrupts import checkpoint
from ..scenario import Scenario, ScenarioError, load_scenario
from ..validation import check_choice, check_integer
from ..vocabulary import DEFAULT_2D_ALTITUDE_M, EAVESDROPPER_MODES, SCHEMES
from .cases import Case, CaseCache, CasesInterrupted, RunStats, predicted_seconds, run_cases
from .checks import THRESHOLDS, Check, all_checks
from .channels_section import ChannelsSection, channel_cases, channels_section
from .channels_section import flat_cases as _channel_flat
from .energy import EnergySection, energy_section, energy_steps
from .jamming_section import (JammingSection, has_jamming_section, jamming_cases, jamming_flat_cases,
                              jamming_section)
from .robustness import RobustnessSection, robustness_section, section_steps
from .figures import (Figure, fig2_region_map, fig3_locations, fig4_rate_vs_power, fig56_trajectories,
                      fig78_altitude_power, fig910_rate_vs_duration)

__all__ = ["Check", "ComparisonReport", "READINGS", "ReproductionPlan", "ReproductionReport", "make_plan",
           "reproduce", "reproduce_readings"]

MODES = EAVESDROPPER_MODES

#: the built-in readings of the paper's link budget, in report order, with a one-line description
READINGS = {
    "paper": "beta_0 = -30 dB (SNR 80 dB at 1 m and 30 dBm)",
    "paper-50db": "beta_0 = -60 dB, i.e. '-30 dBm' taken as 1e-6 W (SNR 50 dB at 1 m and 30 dBm)",
}

#: deterministic budget of each certified bound, in seconds' worth of ``bounds.WORK_PER_SECOND`` cell
#: operations (full plan): 10 s of nominal work (docs/performance.md has what the reproduction takes). The quick
#: plan computes no bound (0): a bound costs seconds even at the smallest budget.
BOUND_SECONDS_FULL = 10.0
BOUND_SECONDS_QUICK = 0.0
#: the certified bounds stop refining at this relative gap (pruning at 80 % of it: gaps from about 0.48 %)
BOUND_TOLERANCE_FULL = 0.006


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
    bound_work: float = BOUND_SECONDS_FULL * WORK_PER_SECOND
    #: tolerance of each certified bound (``bounds.upper_bound``)
    bound_tolerance: float = BOUND_TOLERANCE_FULL


def make_plan(scenario: Scenario, quick: bool = False, method: str | None = None) -> ReproductionPlan:
    """Durations start at the shortest feasible one and reach 100 s (at least 8 points in full mode).

    Everything the cases need is checked here, before any case runs (a worker would otherwise find it):
    the method, the mission and the altitude of the 2d benchmark scheme. Raises a one-line ScenarioError.
    """
    from ..initial import MissionInfeasibleError, shortest_feasible_duration
    from ..mobile import available_methods

    t_min = shortest_feasible_duration(scenario)
    try:  # the 2d scheme flies at the paper's fixed altitude
        shortest_feasible_duration(scenario, fixed_altitude_m=DEFAULT_2D_ALTITUDE_M)
    except MissionInfeasibleError as exc:
        problem = str(exc).split(": ", 1)[-1].split(";", 1)[0]
        raise ScenarioError("scenario", f"the 2d benchmark scheme flies at {DEFAULT_2D_ALTITUDE_M:g} m, which this "
                                        f"scenario does not allow ({problem}); give the scenario an altitude window "
                                        f"and climb limits that allow {DEFAULT_2D_ALTITUDE_M:g} m") from None
    slot = scenario.mission.slot_s
    methods = available_methods()
    method = ("fast" if "fast" in methods else "reference") if method is None else check_choice("method", method,
                                                                                                  methods)

    def on_grid(values):
        return tuple(sorted({max(t_min, math.ceil(v / slot - 1e-9) * slot) for v in values}))

    if quick:
        return ReproductionPlan(
            powers_dbm=(0.0, 10.0, 20.0, 30.0, 40.0), region_spacing_m=25.0,
            trajectory_durations_s=on_grid((41.0, 42.0, 50.0)),
            rate_durations_s=on_grid((t_min, 50.0, 70.0, 100.0)), method=method, quick=True,
            bound_work=BOUND_SECONDS_QUICK * WORK_PER_SECOND)
    return ReproductionPlan(
        powers_dbm=tuple(float(p) for p in np.arange(0.0, 40.01, 2.5)), region_spacing_m=5.0,
        trajectory_durations_s=on_grid((41.0, 42.0, 50.0)),
        rate_durations_s=on_grid((t_min, 41.0, 42.0, 45.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0)),
        method=method, quick=False, bound_work=BOUND_SECONDS_FULL * WORK_PER_SECOND)


@dataclass
class ReproductionReport:
    """One reading: its figures, checks, headline numbers and certified gaps."""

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
    name: str = "paper"
    #: sum of the stored compute times of this reading's cases (worker seconds, cached ones included)
    compute_time_s: float = 0.0
    #: the largest difference between fly-hover-fly adaptive and constant power, per mode (bps/Hz)
    fhf_power_difference: dict[str, float] = field(default_factory=dict)
    #: the robust-design extension, on the preset reading only; its checks are not paper claims
    extension: RobustnessSection | None = None
    #: the probabilistic-LoS extension, on the preset reading only; its checks are not paper claims
    channels: ChannelsSection | None = None
    #: the energy-budget extension, on the preset reading only
    energy: EnergySection | None = None
    #: the cooperative-jamming extension, on both readings of the preset (and a scenario with a jammer)
    jamming: JammingSection | None = None

    @property
    def all_passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def summary(self) -> dict[str, Any]:
        return {"name": self.name, "out_dir": str(self.out_dir), "quick": self.plan.quick, "method": self.plan.method,
                "cases": self.cases_total, "cases_cached": self.cases_cached, "compute_time_s": self.compute_time_s,
                "checks": [c.to_dict() | {"detail": c.detail} for c in self.checks], "all_passed": self.all_passed,
                "passed": sum(c.passed for c in self.checks), "gaps": self.gaps, "files": self.files,
                "extension_checks": [] if self.extension is None else [c.to_dict() for c in self.extension.checks],
                "channel_checks": [] if self.channels is None else [c.to_dict() for c in self.channels.checks],
                "energy_checks": [] if self.energy is None else [c.to_dict() for c in self.energy.checks],
                "jamming_checks": [] if self.jamming is None else [c.to_dict() for c in self.jamming.checks]}


@dataclass
class ComparisonReport:
    """Several readings of the same reproduction, side by side (``reproduce_readings``)."""

    out_dir: Path
    readings: dict[str, ReproductionReport]
    wall_time_s: float
    cases_total: int
    cases_cached: int
    compute_time_s: float
    compute_time_this_run_s: float
    conclusion: str
    files: list[str] = field(default_factory=list)


# --------------------------------------------------------------------------- #
def _cases(scenario: Scenario, plan: ReproductionPlan) -> dict[str, dict]:
    static = {m: [Case.make("static", scenario, mode=m, power_dbm=p) for p in plan.powers_dbm] for m in MODES}
    region = {m: Case.make("region", scenario, mode=m, spacing_m=plan.region_spacing_m) for m in MODES}
    durations = sorted(set(plan.trajectory_durations_s) | set(plan.rate_durations_s))
    mobile = {(m, s, T): Case.make("mobile", scenario, mode=m, scheme=s, duration_s=T, method=plan.method,
                                   bound_work=plan.bound_work if s == "proposed" else 0.0,
                                   **({"bound_tolerance": plan.bound_tolerance}
                                      if s == "proposed" and plan.bound_work > 0 else {}))
              for m in MODES for s in SCHEMES for T in durations
              if s == "proposed" or T in plan.rate_durations_s}
    out = {"static": static, "region": region, "mobile": mobile}
    if _has_extension(scenario):   # the probabilistic-LoS section's cases run with the others
        out["channels"] = channel_cases(scenario, plan.rate_durations_s, plan.method, scenario.uav.max_power_dbm,
                                        plan.quick)
    if has_jamming_section(scenario):   # the jammer section's cases too
        out["jamming"] = jamming_cases(scenario, plan.rate_durations_s, plan.quick)
    return out


def _flat(cases: dict[str, dict]) -> list[Case]:
    return ([c for cs in cases["static"].values() for c in cs] + list(cases["region"].values())
            + list(cases["mobile"].values()) + (_channel_flat(cases["channels"]) if "channels" in cases else [])
            + (jamming_flat_cases(cases["jamming"]) if "jamming" in cases else []))


def _checks(scenario: Scenario, plan: ReproductionPlan, static: dict, region: dict, rates: dict,
            trajectories: dict) -> list[Check]:
    """Every claim of Section V on the reproduced data (see :mod:`~uav_secrecy.experiments.checks`)."""
    return all_checks(scenario, plan.powers_dbm, plan.rate_durations_s, static, region, rates, trajectories)


class _Steps:
    """The steps after the cases (figures, the extension section, the reports): before each, a Ctrl-C
    checkpoint and a progress report ``progress(done, total, label, phase="figures")``."""

    def __init__(self, items: list[tuple[str, Scenario, ReproductionPlan]],
                 progress: Callable[..., None] | None) -> None:
        self.progress = progress
        self.total = sum(_reading_steps(scenario, plan) for _, scenario, plan in items) + (len(items) > 1)
        self.done = 0

    def __call__(self, label: str) -> None:
        checkpoint()
        if self.progress is not None:
            self.progress(self.done, self.total, label, phase="figures")
        self.done += 1

    def finish(self) -> None:
        checkpoint()
        if self.progress is not None:
            self.progress(self.total, self.total, "done", phase="figures")


def _has_extension(scenario: Scenario) -> bool:
    return scenario.to_dict() == load_scenario("paper").to_dict()   # the extension is defined on the preset


def _reading_steps(scenario: Scenario, plan: ReproductionPlan) -> int:
    """Steps of one reading after its cases: 10 figures, the extension sections' steps, the report."""
    return 11 + (section_steps(plan.quick) + 1 + energy_steps(plan.quick) if _has_extension(scenario) else 0) + \
        has_jamming_section(scenario)


def _reading(name: str, scenario: Scenario, plan: ReproductionPlan, cases: dict, results: dict, out: Path,
             stats: RunStats, step: _Steps) -> ReproductionReport:
    """Figures and checks of one reading from its finished cases (the report is written by the caller)."""
    out.mkdir(parents=True, exist_ok=True)
    static = {m: [results[c] for c in cases["static"][m]] for m in MODES}
    region = {m: results[cases["region"][m]] for m in MODES}
    rates = {m: {s: {T: results[cases["mobile"][(m, s, T)]]["average_secrecy_rate_bps_hz"]
                     for T in plan.rate_durations_s} for s in SCHEMES} for m in MODES}
    trajectories = {m: {T: results[cases["mobile"][(m, "proposed", T)]] for T in plan.trajectory_durations_s}
                    for m in MODES}
    bounds = {m: {T: results[cases["mobile"][(m, "proposed", T)]]["upper_bound_bps_hz"] for T in plan.rate_durations_s}
              for m in MODES}
    fhf_diff = {m: max(abs(rates[m]["fhf-adaptive"][T] - rates[m]["fhf-constant"][T]) for T in plan.rate_durations_s)
                for m in MODES}
    drawings = {  # each figure's file name and its drawing, from the finished cases
        "fig2a": partial(fig2_region_map, out, scenario, region["non-colluding"], "non-colluding"),
        "fig2b": partial(fig2_region_map, out, scenario, region["colluding"], "colluding"),
        "fig3": partial(fig3_locations, out, scenario, static, plan.powers_dbm),
        "fig4": partial(fig4_rate_vs_power, out, static, plan.powers_dbm),
        "fig5": partial(fig56_trajectories, out, scenario, trajectories["non-colluding"], "non-colluding"),
        "fig6": partial(fig56_trajectories, out, scenario, trajectories["colluding"], "colluding"),
        "fig7": partial(fig78_altitude_power, out, trajectories["non-colluding"], "non-colluding"),
        "fig8": partial(fig78_altitude_power, out, trajectories["colluding"], "colluding"),
        "fig9": partial(fig910_rate_vs_duration, out, rates["non-colluding"], "non-colluding",
                        bound=bounds["non-colluding"]),
        "fig10": partial(fig910_rate_vs_duration, out, rates["colluding"], "colluding", bound=bounds["colluding"]),
    }
    figures = []
    for fig_name, draw in drawings.items():
        step(f"{name} {fig_name}")
        figures.append(draw(name=fig_name, reading=name))
    checks = _checks(scenario, plan, static, region, rates, trajectories)
    headline = _headline(scenario, plan, static, rates)
    gaps = [{"mode": m, "duration_s": T, "proposed": rates[m]["proposed"][T], "upper_bound": bounds[m][T],
             "gap": bounds[m][T] / rates[m]["proposed"][T] - 1.0 if bounds[m][T] is not None else None}
            for m in MODES for T in plan.rate_durations_s]
    flat = _flat(cases)
    extension = channels = energy = None
    if _has_extension(scenario):
        extension = robustness_section(scenario, out, quick=plan.quick, reading=name,
                                       step=lambda label: step(f"{name} {label}"))
        step(f"{name} probabilistic-LoS section")
        channels = channels_section(out, scenario, cases["channels"], results)
        energy = energy_section(scenario, out, quick=plan.quick, reading=name,
                                step=lambda label: step(f"{name} {label}"))
    jamming = None
    if "jamming" in cases:
        step(f"{name} cooperative-jamming section")
        jamming = jamming_section(out, scenario, cases["jamming"], results, name=name)
    return ReproductionReport(out, plan, figures, checks, headline, 0.0, len(flat),
                              sum(c in stats.hits for c in flat), gaps=gaps, name=name,
                              compute_time_s=float(sum(stats.times.get(c, 0.0) for c in flat)),
                              fhf_power_difference=fhf_diff, extension=extension, channels=channels, energy=energy,
                              jamming=jamming)


def _run(items: list[tuple[str, Scenario, ReproductionPlan]], out: Path, jobs: int, use_cache: bool,
         progress: Callable[..., None] | None):
    per = {name: _cases(sc, plan) for name, sc, plan in items}
    flat = list(dict.fromkeys(c for cases in per.values() for c in _flat(cases)))
    stats = RunStats()
    done = [0]
    work = [0.0, None]  # predicted seconds finished in this run, and of all the cases to compute

    def on_case(case: Case, cached: bool) -> None:
        done[0] += 1
        if not cached:
            if work[1] is None:
                work[1] = sum(predicted_seconds(c) for c in stats.pending)
            work[0] += predicted_seconds(case)
        if progress:
            progress(done[0], len(flat), case.label, phase="cases",
                     work=None if work[1] is None else (work[0], work[1]))

    results = run_cases(flat, CaseCache(out / "cache", read=use_cache), jobs=jobs, progress=on_case, stats=stats)
    return per, flat, results, stats


@contextmanager
def _resumable(stats: RunStats, out: Path, phase: str):
    """A Ctrl-C after the cases: :class:`CasesInterrupted` saying what is cached and what was running."""
    try:
        yield
    except CasesInterrupted:
        raise
    except KeyboardInterrupt as exc:
        raise CasesInterrupted(stats.cached + stats.computed, stats.total, out / "cache", phase=phase) from exc


def reproduce(scenario: Scenario | str = "paper", out_dir: Path | str = "reproduction", *, quick: bool = False,
              jobs: int = 1, method: str | None = None, use_cache: bool = True,
              progress: Callable[..., None] | None = None) -> ReproductionReport:
    """Compute, draw and check Figs. 2-10 for one scenario, written into ``out_dir``.

    Parameters
    ----------
    scenario : scenario or preset name (default ``"paper"``)
    out_dir : output directory (created); ``cache/`` inside keeps finished cases
    quick : coarse smoke run (fewer points, coarser grids)
    jobs : worker processes
    method : trajectory back end (default: ``fast`` when available)
    use_cache : False recomputes every case (and rewrites its cache file)
    progress : ``progress(done, total, label, *, phase, work)`` after each finished case (``phase="cases"``) and
        before each step after them (``phase="figures"``: figures, the extension section, the report); ``work`` is
        None or (finished, total) predicted seconds of the phase, for an ETA that weighs slow and quick items

    Output
    ------
    ReproductionReport with the figures, the PASS/FAIL checks and the headline numbers. Ctrl-C raises
    :class:`~uav_secrecy.experiments.cases.CasesInterrupted` (finished cases stay cached) in any phase.
    """
    t0 = time.perf_counter()
    name = scenario if isinstance(scenario, str) else getattr(scenario, "name", "scenario")
    scenario = load_scenario(scenario)
    jobs = check_integer("jobs", jobs, minimum=1)
    plan = make_plan(scenario, quick=quick, method=method)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    items = [(str(name), scenario, plan)]
    per, _, results, stats = _run(items, out, jobs, use_cache, progress)
    step = _Steps(items, progress)
    with _resumable(stats, out, "figures"):
        report = _reading(str(name), scenario, plan, per[str(name)], results, out, stats, step)
    report.wall_time_s = time.perf_counter() - t0
    with _resumable(stats, out, "report"):
        step(f"{name} report")
        report.files = [f for fig in report.figures for f in fig.files] + _write_reports(report, scenario)
        step.finish()
    return report


def reproduce_readings(readings: Mapping[str, Scenario | str] | None = None, out_dir: Path | str = "reproduction",
                       *, quick: bool = False, jobs: int = 1, method: str | None = None, use_cache: bool = True,
                       progress: Callable[..., None] | None = None) -> ComparisonReport:
    """Reproduce several readings (default: the presets ``paper`` and ``paper-50db``) in one process pool.

    Each reading's figures, CSV data and report go to ``<out>/<name>/``; the shared cache is
    ``<out>/cache``; ``<out>/report.md`` and ``report.html`` hold the claims side by side, which claims
    hold under which reading, and the conclusion. ``progress`` as in :func:`reproduce`.
    """
    t0 = time.perf_counter()
    readings = dict(readings) if readings is not None else {n: n for n in READINGS}
    jobs = check_integer("jobs", jobs, minimum=1)
    items = []
    for name, sc in readings.items():
        scenario = load_scenario(sc)
        items.append((name, scenario, make_plan(scenario, quick=quick, method=method)))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    per, flat, results, stats = _run(items, out, jobs, use_cache, progress)
    step = _Steps(items, progress)
    with _resumable(stats, out, "figures"):
        reports = {name: _reading(name, sc, plan, per[name], results, out / name, stats, step)
                   for name, sc, plan in items}
    wall = time.perf_counter() - t0
    with _resumable(stats, out, "report"):
        for (name, sc, _), rep in zip(items, reports.values()):
            step(f"{name} report")
            rep.wall_time_s = wall
            rep.files = [f for fig in rep.figures for f in fig.files] + _write_reports(rep, sc)
        step("comparison report")
        comparison = ComparisonReport(out, reports, wall, len(flat), stats.cached, stats.compute_time_s,
                                      stats.compute_time_this_run_s, _conclusion(reports))
        comparison.files = _write_comparison(comparison)
        step.finish()
    return comparison


# --------------------------------------------------------------------------- #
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


def _link_budget(scenario: Scenario) -> str:
    ch = scenario.channel
    snr = scenario.uav.max_power_dbm + ch.reference_gain_db - ch.noise_power_dbm
    return (f"reference gain {ch.reference_gain_db:g} dB, noise {ch.noise_power_dbm:g} dBm: SNR at 1 m = {snr:g} dB "
            f"at P = {scenario.uav.max_power_dbm:g} dBm")


def _gap_range(report: ReproductionReport) -> str:
    gaps = [g["gap"] for g in report.gaps if g["gap"] is not None]
    if not gaps:
        return "no bound"
    return f"{100 * min(gaps):.2f}-{100 * max(gaps):.2f} % (median {100 * float(np.median(gaps)):.2f} %)"


def _thresholds_text() -> str:
    t = THRESHOLDS
    return (f"Readings of the paper's vague words: 'significantly' / 'large' = at least {100 * t['significant']:g} % "
            f"relative; 'similar' = within {100 * t['similar']:g} %; 'hover' = horizontal speed below "
            f"{t['hover_speed']:g} V; 'straight' = deviation from the chord at most {100 * t['straight']:g} % of its "
            f"length, 'arc' = at least {100 * t['arc']:g} %; 'at the maximum speed' = mean speed at least "
            f"{t['max_speed']:g} V; 'when T is small' = above the shortest feasible T by at most "
            f"{100 * t['small_t']:g} % (at the shortest feasible T itself every path is forced). Each check names its "
            "own measurement; N/A: the claim cannot be measured on this scenario (the reason is given).")


def _tally(checks: list[Check]) -> str:
    """``"18 of 25 PASS, 6 FAIL, 1 N/A"``."""
    n = {v: sum(c.verdict == v for c in checks) for v in ("PASS", "FAIL", "N/A")}
    return f"{n['PASS']} of {len(checks)} PASS, {n['FAIL']} FAIL" + (f", {n['N/A']} N/A" if n["N/A"] else "")


def claims_holding(checks: list[Check]) -> str:
    """``"18/25"`` claims holding, with the N/A ones named: ``"18/25 (1 N/A)"``."""
    na = sum(c.verdict == "N/A" for c in checks)
    return f"{sum(c.passed for c in checks)}/{len(checks)}" + (f" ({na} N/A)" if na else "")


def _why_lines(checks: list[Check]) -> list[str]:
    """Markdown bullets: one line for each FAIL (what was measured, by how much it misses) and each N/A (why)."""
    return ([f"* **{c.id}** ({c.figure}), the paper: {c.topic}; measured: {c.why}" for c in checks
             if c.verdict == "FAIL"] +
            [f"* **{c.id}** ({c.figure}), the paper: {c.topic}; not measurable: {c.na}" for c in checks
             if c.verdict == "N/A"])


def _inline_html(text: str) -> str:
    """One line of the reports' Markdown as HTML: escaped, with its `code` and **bold** spans rendered."""
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(text, quote=False))
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)


def _html_list(lines: list[str]) -> str:
    return "<ul>" + "".join(f"<li>{_inline_html(ln[2:])}</li>" for ln in lines) + "</ul>" if lines else ""


_WHY_TITLE = "Why the failing claims fail (and which cannot be measured)"


def _write_reports(report: ReproductionReport, scenario: Scenario) -> list[str]:
    plan = report.plan
    esc_md = lambda s: str(s).replace("|", "\\|")  # noqa: E731
    timing = (f"{report.cases_total} cases ({report.cases_cached} from cache); compute time of the cases "
              f"{report.compute_time_s:.1f} s (sum of the stored case times, worker seconds); wall time of this run "
              f"{report.wall_time_s:.1f} s")
    lines = [
        f"# Reproduction of Yao & Xu, Section V -- reading `{report.name}`",
        "",
        f"Scenario `{scenario.name}`: {_link_budget(scenario)}. {'Quick' if plan.quick else 'Full'} plan; trajectory "
        f"method `{plan.method}`; {timing}.",
        "",
        f"## Checks of the paper's claims: {_tally(report.checks)}",
        "",
        _thresholds_text(),
        "",
        "| id | figure | the paper says | measured quantity and threshold | measured | result |",
        "|---|---|---|---|---|---|",
    ]
    lines += [f"| {c.id} | {c.figure} | \"{esc_md(c.claim)}\" | {esc_md(c.reading)} | {esc_md(c.measured)} | "
              f"**{c.verdict}** |" for c in report.checks]
    why = _why_lines(report.checks)
    if why:
        lines += ["", f"### {_WHY_TITLE}", "", *why]
    lines += ["", "## Headline numbers", "", "| quantity | value | benchmark / columns |", "|---|---|---|"]
    lines += [f"| {r['quantity']} | {r['value']} | {r['benchmark']} |" for r in report.headline]
    lines += ["", f"Fly-hover-fly, adaptive vs constant power: largest difference over T "
                  + ", ".join(f"{m} {v:.4f} bps/Hz" for m, v in report.fhf_power_difference.items()) + "."]
    lines += ["", (f"## Optimality gap of the proposed design (certified upper bound, deterministic budget of "
                   f"{plan.bound_work:.2g} cell operations, about {plan.bound_work / WORK_PER_SECOND:.0f} s of nominal "
                   f"work, per bound; tolerance {100 * plan.bound_tolerance:g} %)"
                   if plan.bound_work > 0 else "## Optimality gap of the proposed design (no bound in the quick plan)"),
              "", f"Gap range {_gap_range(report)}.", "",
              "| mode | T (s) | proposed (bps/Hz) | upper bound (bps/Hz) | gap |", "|---|---|---|---|---|"]
    lines += [f"| {g['mode']} | {g['duration_s']:g} | {g['proposed']:.4f} | "
              + (f"{g['upper_bound']:.4f} | {100 * g['gap']:.2f} % |" if g["gap"] is not None else "- | - |")
              for g in report.gaps]
    lines += ["", "## Figures", ""]
    lines += _figures_md(report.figures)
    lines += _extension_md(report.extension, esc_md)
    lines += _channels_md(report.channels, esc_md)
    lines += _energy_md(report.energy, esc_md)
    lines += _jamming_md(report.jamming, esc_md)
    atomic_write_text(report.out_dir / "report.md", "\n".join(lines) + "\n")

    esc = html.escape
    rows = "".join(f"<tr class='{_CLASS[c.verdict]}'><td>{esc(c.id)}</td><td>{esc(c.figure)}</td>"
                   f"<td>&ldquo;{esc(c.claim)}&rdquo;</td><td>{esc(c.reading)}</td><td>{esc(c.measured)}</td>"
                   f"<td class='r'>{c.verdict}</td></tr>" for c in report.checks)
    why_html = f"<h3>{_WHY_TITLE}</h3>{_html_list(why)}" if why else ""
    head = "".join(f"<tr><td>{esc(r['quantity'])}</td><td>{esc(r['value'])}</td><td>{esc(r['benchmark'])}</td></tr>"
                   for r in report.headline)
    figs = "".join(f"<figure><h3>{esc(f.title)}</h3><img src='{esc(f.name)}.png' alt='{esc(f.title)}'>"
                   f"<figcaption>{esc(f.caption)} " + " ".join(f"<a href='{esc(x)}'>{esc(x)}</a>" for x in f.files) +
                   "</figcaption></figure>" for f in report.figures)
    gap_rows = "".join(f"<tr><td>{esc(g['mode'])}</td><td>{g['duration_s']:g}</td><td>{g['proposed']:.4f}</td>"
                       + (f"<td>{g['upper_bound']:.4f}</td><td>{100 * g['gap']:.2f} %</td></tr>" if g["gap"] is not None
                          else "<td>-</td><td>-</td></tr>") for g in report.gaps)
    page = f"""<!doctype html><html lang="en"><head><meta charset="utf-8">
<title>Reproduction of Yao &amp; Xu, Section V -- {esc(report.name)}</title>
<style>{_CSS}</style></head><body>
<h1>Reproduction of Yao &amp; Xu, Section V &ndash; reading <code>{esc(report.name)}</code></h1>
<p>Scenario <code>{esc(scenario.name)}</code>: {esc(_link_budget(scenario))}. {'Quick' if plan.quick else 'Full'} plan;
method <code>{esc(plan.method)}</code>; {esc(timing)}.</p>
<h2>Checks: {esc(_tally(report.checks))}</h2><p>{esc(_thresholds_text())}</p>
<table><tr><th>id</th><th>figure</th><th>the paper says</th><th>measured quantity and threshold</th><th>measured</th>
<th>result</th></tr>{rows}</table>{why_html}
<h2>Headline numbers</h2><table><tr><th>quantity</th><th>value</th><th>benchmark / columns</th></tr>{head}</table>
<h2>Optimality gap of the proposed design</h2><p>Gap range {esc(_gap_range(report))}.</p>
<table><tr><th>mode</th><th>T (s)</th><th>proposed</th><th>upper bound</th><th>gap</th></tr>{gap_rows}</table>
<h2>Figures</h2>{figs}{_extension_html(report.extension)}{_channels_html(report.channels)}{_energy_html(report.energy)}
{_jamming_html(report.jamming)}</body></html>
"""
    atomic_write_text(report.out_dir / "report.html", page)
    sections = (report.extension, report.channels, report.energy, report.jamming)
    return ["report.md", "report.html"] + [f for sec in sections if sec is not None for fig in sec.figures
                                           for f in fig.files]


_EXTENSION_INTRO = (
    "Beyond the paper (its footnote 1): each eavesdropper may be anywhere within r of its listed position. "
    "The robust design maximises the exact worst case, taken per slot (a guarantee even against eavesdroppers "
    "that move inside their disks); the Monte Carlo samples placements fixed over the mission, which shows how "
    "conservative that guarantee is for eavesdroppers that stay put. Preset, T = 50 s, proposed scheme.")


def _section_md(title: str, intro: str, checks: list[Check], table: list[str], figures: list[Figure],
                esc_md) -> list[str]:
    """An extension section of report.md: its checks, a table of its numbers and its figures."""
    lines = [f"## {title}", "", intro, "", f"Checks: {_tally(checks)}", "",
             "| id | the extension claims | measured quantity and threshold | measured | result |", "|---|---|---|---|---|"]
    lines += [f"| {c.id} | {esc_md(c.claim)} | {esc_md(c.reading)} | {esc_md(c.measured)} | "
              f"**{c.verdict}** |" for c in checks]
    return lines + [""] + table + [""] + _figures_md(figures)


def _figures_md(figures: list[Figure]) -> list[str]:
    """Each figure of report.md: its title, caption, image and files."""
    lines = []
    for fig in figures:
        lines += [f"### {fig.title} (`{fig.name}`)", "", fig.caption, "", f"![{fig.title}]({fig.name}.png)", "",
                  "Files: " + ", ".join(f"[{f}]({f})" for f in fig.files), ""]
    return lines


def _extension_md(ext: RobustnessSection | None, esc_md) -> list[str]:
    if ext is None:
        return []
    table = ["| r (m) | " + " | ".join(f"{m}: robust / nominal at worst case" for m in ext.rates) + " |",
             "|---|" + "---|" * len(ext.rates)]
    for i, r in enumerate(ext.radii_m):
        table.append(f"| {r:g} | " + " | ".join(f"{v['robust'][i]:.4f} / {v['nominal_at_worst_case'][i]:.4f}"
                                                for v in ext.rates.values()) + " |")
    return _section_md("Extension: robust design under location uncertainty", _EXTENSION_INTRO, ext.checks, table,
                       ext.figures, esc_md)


_ENERGY_INTRO = (
    "Beyond the paper: the propulsion energy of the rotary-wing UAV (Zeng, Xu & Zhang, IEEE TWC 2019, "
    "eq. (12), plus the climbing power, default parameters) within a budget, from the least energy that flies the "
    "mission in T to above the unconstrained plan's energy. Preset, proposed scheme, both modes, T = 50 s and 80 s.")


def _energy_md(ext: EnergySection | None, esc_md) -> list[str]:
    if ext is None:
        return []
    table = ["| T (s), mode | least energy (J) | unconstrained energy (J) | rate at the least energy / unconstrained "
             "(bps/Hz) |", "|---|---|---|---|"]
    table += [f"| {k} | {v['least_energy_j']:.1f} | {v['unconstrained_energy_j']:.1f} | "
              f"{v['rates_bps_hz'][0]:.4f} / {v['rates_bps_hz'][-1]:.4f} |" for k, v in ext.curves.items()]
    return _section_md("Extension: propulsion-energy budget", _ENERGY_INTRO, ext.checks, table, ext.figures, esc_md)


def _section_html(title: str, intro: str, checks: list[Check], figures: list[Figure]) -> str:
    """An extension section of report.html: its checks and its figures."""
    esc = html.escape
    rows = "".join(f"<tr class='{_CLASS[c.verdict]}'><td>{esc(c.id)}</td><td>{esc(c.claim)}</td>"
                   f"<td>{esc(c.reading)}</td><td>{esc(c.measured)}</td><td class='r'>{c.verdict}"
                   "</td></tr>" for c in checks)
    figs = "".join(f"<figure><h3>{esc(f.title)}</h3><img src='{esc(f.name)}.png' alt='{esc(f.title)}'>"
                   f"<figcaption>{esc(f.caption)}</figcaption></figure>" for f in figures)
    return (f"<h2>{esc(title)}</h2><p>{esc(intro)}</p>"
            f"<table><tr><th>id</th><th>claim</th><th>measured quantity and threshold</th><th>measured</th>"
            f"<th>result</th></tr>{rows}</table>{figs}")


_CHANNELS_INTRO = (
    "Beyond the paper: the preset's nodes, mission and link budget under the probabilistic line-of-sight channel "
    "of Al-Hourani, Kandeepan and Lardner (IEEE WCL 2014), averaged over LoS and NLoS, in four environments "
    "(docs/channels.md); the paper's algorithm (the AO from fly-hover-fly) as in the figures above.")


def _channels_md(sec: ChannelsSection | None, esc_md) -> list[str]:
    if sec is None:
        return []
    envs = list(sec.rates)
    table = ["| mode | T (s) | " + " | ".join(f"{e}: proposed / 2d / fhf-adaptive / fhf-constant" for e in envs)
             + " |", "|---|---|" + "---|" * len(envs)]
    for mode in MODES:
        for T in sec.durations_s:
            table.append(f"| {mode} | {T:g} | " + " | ".join(
                " / ".join(f"{sec.rates[e][mode][s][T]:.4f}" for s in SCHEMES) for e in envs) + " |")
    table += ["", "| environment | mode | placement (x, y, z) m | secrecy rate (bps/Hz) |", "|---|---|---|---|"]
    table += [f"| {e} | {m} | ({', '.join(f'{v:.1f}' for v in pos)}) | {rate:.4f} |"
              for e, per in sec.placements.items() for m, (pos, rate) in per.items()]
    return _section_md("Extension: probabilistic line of sight", _CHANNELS_INTRO, sec.checks, table, sec.figures,
                       esc_md)


def _extension_html(ext: RobustnessSection | None) -> str:
    return "" if ext is None else _section_html("Extension: robust design under location uncertainty", _EXTENSION_INTRO,
                                               ext.checks, ext.figures)


def _channels_html(sec: ChannelsSection | None) -> str:
    return "" if sec is None else _section_html("Extension: probabilistic line of sight", _CHANNELS_INTRO,
                                               sec.checks, sec.figures)


def _energy_html(ext: EnergySection | None) -> str:
    return "" if ext is None else _section_html("Extension: propulsion-energy budget", _ENERGY_INTRO, ext.checks,
                                               ext.figures)


_JAMMING_INTRO = (
    "Beyond the paper: a cooperative jammer UAV that radiates Gaussian noise (Zhong, Yao & Xu, IEEE Commun. Lett. "
    "2019), start (-305, 780, 200) m, end (-60, -200, 200) m, the transmitter's limits and powers, 10 m separation; "
    "both trajectories and both powers optimised by alternating optimisation (docs/model.md, \"Cooperative "
    "jamming\"), from the paper's fly-hover-fly start, with receivers that do not (c = 0) and do (c = 1) cancel "
    "the jamming signal.")


def _jamming_md(sec: JammingSection | None, esc_md) -> list[str]:
    if sec is None:
        return []
    curves = list(next(iter(next(iter(sec.rates.values())).values())))
    table = ["| c | mode | T (s) | " + " / ".join(curves) + " (bps/Hz) |", "|---|---|---|---|"]
    table += [f"| {c} | {mode} | {T:g} | " + " / ".join(f"{per[k][T]:.4f}" for k in curves) + " |"
              for c, modes in sec.rates.items() for mode, per in modes.items() for T in sec.durations_s]
    return _section_md("Extension: cooperative jamming", _JAMMING_INTRO, sec.checks, table, sec.figures, esc_md)


def _jamming_html(sec: JammingSection | None) -> str:
    return "" if sec is None else _section_html("Extension: cooperative jamming", _JAMMING_INTRO, sec.checks,
                                               sec.figures)


_CLASS = {"PASS": "pass", "FAIL": "fail", "N/A": "na"}
_CSS = ("body{font-family:sans-serif;max-width:70em;margin:auto;padding:1em}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:.3em .5em;font-size:.85em;vertical-align:top}"
        "tr.pass td.r,td.pass{color:#070;font-weight:bold}tr.fail td.r,td.fail{color:#b00;font-weight:bold}"
        "tr.na td.r,td.na{color:#666;font-weight:bold}"
        "figure{display:inline-block;width:28em;vertical-align:top;margin:.5em}img{width:100%}")


# --------------------------------------------------------------------------- #
def _short(name: str) -> str:
    return {"paper": "SNR 80 dB at 1 m", "paper-50db": "SNR 50 dB at 1 m"}.get(name, "custom scenario")


def _conclusion(reports: Mapping[str, ReproductionReport]) -> str:
    """One paragraph: which reading the paper's figures most likely used, from the claim table; each claim it
    names is given with its topic."""
    names = list(reports)
    n = {k: sum(c.passed for c in r.checks) for k, r in reports.items()}
    first = next(iter(reports.values())).checks
    total = len(first)
    counts = "; ".join(f"`{k}` ({_short(k)}): {n[k]}/{total} claims hold"
                       + (f" ({sum(c.verdict == 'N/A' for c in reports[k].checks)} N/A)"
                          if any(c.verdict == "N/A" for c in reports[k].checks) else "") for k in names)
    if len(names) < 2:
        return counts + ". Run both readings (`--preset both`) to compare them."
    ids = [c.id for c in first]
    topic = {c.id: c.topic for c in first}
    passed = {k: {c.id: c.passed for c in r.checks} for k, r in reports.items()}
    na = {k: {c.id: c.verdict == "N/A" for c in r.checks} for k, r in reports.items()}
    only = {k: [i for i in ids if passed[k][i] and not any(passed[o][i] for o in names if o != k)] for k in names}
    none = [i for i in ids if not any(passed[k][i] or na[k][i] for k in names)]
    unmeasured = [i for i in ids if all(na[k][i] for k in names)]

    def listed(claims: list[str]) -> str:
        return ", ".join(f"{i} ({topic[i]})" for i in claims)

    parts = [counts + "."]
    for k in names:
        if only[k]:
            parts.append(f"Only under `{k}`: {listed(only[k])}.")
    if none:
        parts.append(f"Under neither: {listed(none)}.")
    if unmeasured:
        parts.append(f"Not measurable under either: {listed(unmeasured)}.")
    fhf = "; ".join(f"`{k}` " + ", ".join(f"{v:.4f}" for v in r.fhf_power_difference.values()) + " bps/Hz"
                    for k, r in reports.items())
    parts.append(f"Fly-hover-fly with adaptive vs constant power differ by at most: {fhf} (non-colluding, colluding); "
                 "the paper plots them as two schemes.")
    best = max(names, key=lambda k: (n[k], len(only[k])))
    ties = [k for k in names if n[k] == n[best] and len(only[k]) == len(only[best])]
    if len(ties) > 1:
        parts.append("The checks do not separate the readings.")
    else:
        decisive = " (including the interior-altitude region of Fig. 2, claim 2.3)" if "2.3" in only[best] else ""
        parts.append(f"Conclusion: the paper's figures most likely used the `{best}` reading: more of its claims hold "
                     f"there{decisive}, and no claim holds only under the other reading."
                     if not any(only[k] for k in names if k != best) else
                     f"Conclusion: the `{best}` reading matches more of the paper's claims{decisive}, so the paper's "
                     "figures most likely used it, but some claims hold only under the other reading (listed above).")
    return " ".join(parts)


def _write_comparison(comp: ComparisonReport) -> list[str]:
    names = list(comp.readings)
    first = comp.readings[names[0]]
    esc_md = lambda s: str(s).replace("|", "\\|")  # noqa: E731
    by_id = {k: {c.id: c for c in r.checks} for k, r in comp.readings.items()}
    plan = first.plan
    timing = (f"{comp.cases_total} cases ({comp.cases_cached} from cache) in {comp.wall_time_s:.1f} s of wall time; "
              f"compute time of the cases {comp.compute_time_s:.1f} s (sum of the stored case times, worker seconds; "
              f"{comp.compute_time_this_run_s:.1f} s of it in this run)")
    head = " | ".join(f"`{k}`" for k in names)
    lines = [
        "# Reproduction of Yao & Xu, Section V: the claims under each reading of the link budget",
        "",
        "The paper writes beta_0 = -30 dBm and sigma^2 = -80 dBm. The readings compared here:",
        "",
    ]
    lines += [f"* `{k}`: {READINGS.get(k, 'custom scenario')}; figures and data in [{k}/]({k}/report.md)"
              for k in names]
    lines += ["", f"{'Quick' if plan.quick else 'Full'} plan, method `{plan.method}`; {timing}.", "",
              "## Conclusion", "", comp.conclusion, "",
              "## Claims side by side", "", _thresholds_text(), "",
              f"| id | figure | the paper says | {head} |", "|---|---|---|" + "---|" * len(names)]
    for c in first.checks:
        cells = " | ".join(f"**{by_id[k][c.id].verdict}**: {esc_md(by_id[k][c.id].measured)}" for k in names)
        lines.append(f"| {c.id} | {c.figure} | \"{esc_md(c.claim)}\" | {cells} |")
    lines += ["", "| | " + head + " |", "|---|" + "---|" * len(names),
              "| claims holding | " + " | ".join(claims_holding(r.checks) for r in comp.readings.values()) + " |",
              "| certified gap of the proposed design | " + " | ".join(_gap_range(r) for r in comp.readings.values())
              + " |", "", "The measured quantity and threshold of each check: "
              + ", ".join(f"[{k}/report.md]({k}/report.md)" for k in names) + "."]
    why = {k: _why_lines(r.checks) for k, r in comp.readings.items()}
    if any(why.values()):
        lines += ["", f"## {_WHY_TITLE}"]
        for k in names:
            lines += ["", f"Under `{k}`:", "", *(why[k] or ["* every claim holds"])]
    atomic_write_text(comp.out_dir / "report.md", "\n".join(lines) + "\n")

    esc = html.escape
    rows = ""
    for c in first.checks:
        cells = "".join(f"<td class='{_CLASS[by_id[k][c.id].verdict]}'>"
                        f"{by_id[k][c.id].verdict}<br><small style='font-weight:normal;color:#333'>"
                        f"{esc(by_id[k][c.id].measured)}</small></td>" for k in names)
        rows += f"<tr><td>{esc(c.id)}</td><td>{esc(c.figure)}</td><td>&ldquo;{esc(c.claim)}&rdquo;</td>{cells}</tr>"
    why_html = "" if not any(why.values()) else f"<h2>{_WHY_TITLE}</h2>" + "".join(
        f"<p>Under <code>{esc(k)}</code>:</p>{_html_list(why[k]) or '<ul><li>every claim holds</li></ul>'}"
        for k in names)
    items = "".join(f"<li><code>{esc(k)}</code>: {esc(READINGS.get(k, 'custom scenario'))}; "
                    f"<a href='{esc(k)}/report.html'>figures and data</a></li>" for k in names)
    page = f"""<!doctype html><html lang="en"><head><meta charset="utf-8">
<title>Reproduction of Yao &amp; Xu, Section V: two readings</title><style>{_CSS}</style></head><body>
<h1>Reproduction of Yao &amp; Xu, Section V: the claims under each reading of the link budget</h1>
<p>The paper writes beta_0 = -30 dBm and sigma^2 = -80 dBm. The readings compared here:</p><ul>{items}</ul>
<p>{esc(timing)}.</p><h2>Conclusion</h2><p>{_inline_html(comp.conclusion)}</p>
<h2>Claims side by side</h2><p>{esc(_thresholds_text())}</p>
<table><tr><th>id</th><th>figure</th><th>the paper says</th>{''.join(f'<th>{esc(k)}</th>' for k in names)}</tr>{rows}
</table>{why_html}</body></html>
"""
    atomic_write_text(comp.out_dir / "report.html", page)
    return ["report.md", "report.html"]

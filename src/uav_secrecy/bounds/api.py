"""Public API of the certificate: :func:`upper_bound` and its :class:`BoundResult`.

The incumbent-polishing step is injected by the caller (``polish``): the certificate does not depend on any
solver above it. :func:`uav_secrecy.mobile.ao_polisher` gives the AO/SCA polisher that ``uav-secrecy bound``
and ``benchmarks/bench_bound.py`` use.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Sequence

import numpy as np

from ..aot import prepare
from ..initial import check_feasibility, fly_hover_fly
from ..channel import channel_fields
from ..results import OMIT_NONE, ResultBase
from ..scenario import Scenario, ScenarioError, load_scenario
from ..trajectory import LENGTH_UNIT_M, TrajectoryProblem
from ..validation import check_choice
from ..vocabulary import DEFAULT_2D_ALTITUDE_M, EAVESDROPPER_MODES, SCHEMES
from .dp import dual_dp
from .geometry import check_rows
from .incumbents import plan_rate

__all__ = ["BoundResult", "Polisher", "TOLERANCE_STATEMENT", "WORK_PER_SECOND", "relative_gap", "upper_bound"]

#: Incumbent polisher injected into :func:`upper_bound`: ``polish(problem, trajectory)`` gets the bound's
#: :class:`~uav_secrecy.trajectory.TrajectoryProblem` and a feasible ``(N, 3)`` trajectory in scaled units
#: (``LENGTH_UNIT_M``) and returns a better feasible one (scaled), or None when it has nothing better.
#: Its result is used only as an incumbent (pruning, multiplier choice): the bound is valid whatever it returns.
Polisher = Callable[[TrajectoryProblem, np.ndarray], Optional[np.ndarray]]

# --------------------------------------------------------------------------- #
#: Rough speed of the box DP on a 2-core machine (predicted cell operations per second over the levels of
#: the 20 preset bounds, ``benchmarks/bench_bound.py``: 2.6e8-3.4e8 between runs); converts a time budget into
#: a deterministic ``work_limit``.
WORK_PER_SECOND = 2.5e8
#: work of the quick coarse pass whose DP maximiser the polisher starts from (when no plans are given): the
#: tight box rewards make a coarse level enough to find the globally best region
PREPASS_WORK = 2.5e7

TOLERANCE_STATEMENT = (
    "rigorous: weak duality (average-power constraint dualised at the reported multiplier) plus a box "
    "relaxation of the trajectory (exact per-slot reachable sets, horizontal moves allowed between boxes "
    "containing points within the speed limit, exact altitude moves, per-box rewards that upper-bound phi_nu "
    "over the box by interval and second-order Taylor bounds, taken as the largest bound over a partition of "
    "the box where those are loose, the smaller of the one-step box DP and the k-step chain DP over residue "
    "classes of slots, pruning only below a floor that the bound includes: the Lagrangian value of a feasible "
    "plan or, if larger, the value at 80 % of the tolerance above the best plan); the only "
    "approximation is floating point, covered by a 1e-12 relative slack per box. The bound is not an estimate: "
    "its distance to the best plan found (gap) is the certified optimality gap of that plan.")


@dataclass
class BoundResult(ResultBase):
    """Upper bound on the optimal average secrecy rate of the mobile problem (P2-I / P2-II).

    Attributes
    ----------
    upper_bound_bps_hz : provable upper bound (bps/Hz) on the average secrecy rate of *any* feasible
        plan of the scheme (``"2d"``: fixed altitude; other schemes: the proposed problem, which
        contains them).
    multiplier : the average-power multiplier ``nu`` (1/W) at which the dual function was evaluated.
    plan_rate_bps_hz : best feasible plan found (fly-hover-fly, given plans, DP maximiser repaired,
        optionally polished by AO); ``gap = (upper_bound - plan_rate) / plan_rate``.
    tolerance : requested relative gap at which refinement stops; ``tolerance_statement`` says why the
        bound is rigorous.
    cell_m, cell_height_m : finest box size (m) reached; ``levels`` : per refinement level statistics
        (``dp_bound_bps_hz`` one-step box DP, ``chain_bound_bps_hz`` chain relaxation, the smaller is the bound).
    chain_steps : chain length ``k`` of the chain relaxation at the finest level that used it (None: not used).
    trajectory_m : ``(N, 3)`` box centres of the DP maximiser (m, not necessarily feasible).
    plan_trajectory_m, plan_power_w : the best feasible plan (m, W).
    wall_time_s : time of the certificate's work (s), what ``time_limit_s`` bounds.
    compile_time_s : time (s) spent before the certificate's clock started making its kernels callable
        (:func:`uav_secrecy.aot.prepare`: loading the compiled module, or numba compiling on a first run).
    scenario : the (overridden) scenario, not serialised.
    status : how refinement ended (SciPy convention; the bound is valid in both cases)

        * 0 -- the requested tolerance was reached (``gap <= tolerance``);
        * 1 -- the budget ran out first: the time or work limit, the cell limit or the level limit.
    message : one line naming what stopped the refinement and the certified gap (and the rows the bound relaxes:
        the propulsion-energy budget, :func:`~uav_secrecy.bounds.geometry.check_rows`).
    channel_model, environment : the gain law (:mod:`uav_secrecy.channels`) and, for the probabilistic-LoS
        law, its environment.
    """

    scheme: str
    eavesdropper_mode: str
    duration_s: float
    slots: int
    upper_bound_bps_hz: float
    multiplier: float
    plan_rate_bps_hz: float
    gap: float
    tolerance: float
    tolerance_statement: str
    cell_m: float
    cell_height_m: float
    wall_time_s: float
    levels: list[dict[str, Any]] = field(default_factory=list)
    trajectory_m: np.ndarray | None = None
    plan_trajectory_m: np.ndarray | None = None
    plan_power_w: np.ndarray | None = None
    fixed_altitude_m: float | None = None
    chain_steps: int | None = None
    compile_time_s: float = 0.0
    status: int = 0
    message: str = ""
    channel_model: str = "free-space"
    environment: str | None = field(default=None, metadata=OMIT_NONE)
    scenario: Scenario | None = field(default=None, repr=False, metadata={"json": False})

    @property
    def success(self) -> bool:
        """``status == 0``: the certified gap is within the requested tolerance."""
        return self.status == 0

    def plot(self, ax=None, *, save=None):
        """Two panels: the bound and the best plan's rate over the refinement levels (the certified gap closing),
        and the best plan's horizontal path with the bound's maximiser (box centres) and the nodes. ``ax``:
        optional pair of axes; ``save``: optional file name. Returns the Figure (:mod:`uav_secrecy.results`)."""
        from ..plotting import plot_bound_result

        return plot_bound_result(self, ax, save=save)

    def summary(self) -> str:
        chain = f", {self.chain_steps}-step chains" if self.chain_steps else ""
        return (f"upper bound {self.upper_bound_bps_hz:.4f} bps/Hz (nu = {self.multiplier:.4g} 1/W), best plan "
                f"{self.plan_rate_bps_hz:.4f} bps/Hz, certified gap {100 * self.gap:.2f}% "
                f"(boxes {self.cell_m:.3g} m x {self.cell_height_m:.3g} m{chain}, {self.wall_time_s:.1f} s)")


def relative_gap(bound: float, achieved: float) -> float:
    """``(bound - achieved) / achieved`` (inf when nothing positive was achieved)."""
    if achieved > 0:
        return (bound - achieved) / achieved
    return 0.0 if bound <= 0 else math.inf


def _problem_for(scenario: Scenario, mode, duration_s, scheme, fixed_altitude_m) -> tuple[Scenario, TrajectoryProblem]:
    sc = load_scenario(scenario)
    if duration_s is not None:
        sc = sc.with_overrides({"mission.duration_s": float(duration_s)})
    if sc.mission is None:
        raise ScenarioError("mission", "the scenario has no [mission] table; add one to bound a mobile flight")
    if sc.jammer is not None:
        raise ScenarioError("jammer", "the jamming problem has no certificate yet (the bound covers one UAV); bound "
                                      "scenario.without_jammer() for the problem without the jammer")
    check_choice("scheme", scheme, SCHEMES)
    if mode is not None:
        check_choice("mode", mode, EAVESDROPPER_MODES)
    fixed = fixed_altitude_m if scheme == "2d" else None
    check_feasibility(sc, fixed_altitude_m=fixed)  # durations in seconds, as solve_mobile reports them
    problem = TrajectoryProblem.from_scenario(sc, mode=mode, fixed_altitude_m=fixed)
    return sc, problem

def _given_plans(problem: TrajectoryProblem, plans: Sequence[np.ndarray]) -> list[np.ndarray]:
    """The fly-hover-fly plan and the feasible ones of ``plans`` (m -> scaled); the others are ignored."""
    incumbents = [fly_hover_fly(problem)]
    for p in plans:
        x = np.asarray(p, dtype=float) / LENGTH_UNIT_M
        if x.shape == (problem.num_slots, 3) and np.all(np.isfinite(x)):
            if problem.fixed_altitude is not None:
                x = x.copy()
            if problem.is_feasible(x):
                incumbents.append(x)
    return incumbents


def _check_polish(polish: Any) -> Polisher | None:
    if polish is None or polish is False:
        return None
    if polish is True or not callable(polish):
        raise ScenarioError("polish", f"expected None or a callable polish(problem, trajectory), got {polish!r:.60}; "
                                      "pass uav_secrecy.mobile.ao_polisher(scenario, scheme, fixed_altitude_m, "
                                      "duration_s) for the AO polisher")
    return polish


def _polished(problem: TrajectoryProblem, polish: Polisher, trajectory: np.ndarray) -> np.ndarray | None:
    """The polisher's result when it is a feasible trajectory of the problem, else None."""
    out = polish(problem, trajectory)
    if out is None:
        return None
    out = np.asarray(out, dtype=float)
    if out.shape != (problem.num_slots, 3) or not np.all(np.isfinite(out)) or not problem.is_feasible(out):
        return None
    return out


def _single_plan(sc: Scenario, problem: TrajectoryProblem, scheme: str, fixed_altitude_m: float, tolerance: float,
                 t0: float) -> BoundResult:
    """The bound of a flight with no free slot (the endpoint form with N = 1): its one plan's rate, exactly."""
    plan = problem.complete(np.zeros((0, 3)))
    rate, power, nu = plan_rate(problem, plan)
    L = LENGTH_UNIT_M
    return BoundResult(
        scheme=scheme, eavesdropper_mode=problem.mode, duration_s=float(sc.mission.duration_s), slots=problem.num_slots,
        upper_bound_bps_hz=float(rate), multiplier=float(nu), plan_rate_bps_hz=float(rate), gap=0.0,
        tolerance=float(tolerance), tolerance_statement=TOLERANCE_STATEMENT, cell_m=0.0, cell_height_m=0.0,
        wall_time_s=time.perf_counter() - t0, trajectory_m=plan * L, plan_trajectory_m=plan * L, plan_power_w=power,
        fixed_altitude_m=float(fixed_altitude_m) if scheme == "2d" else None, status=0,
        message="the flight has no free slot: its one plan is optimal", **channel_fields(sc))


def upper_bound(scenario: Scenario | str, mode: str | None = None, duration_s: float | None = None, *,
                scheme: str = "proposed", fixed_altitude_m: float = DEFAULT_2D_ALTITUDE_M, tolerance: float = 0.01,
                time_limit_s: float = 30.0, plans: Sequence[np.ndarray] = (), polish: Polisher | None = None,
                multiplier: float | None = None, work_limit: float | None = None,
                progress: Callable[[float, str], None] | None = None) -> BoundResult:
    """Provable upper bound on the average secrecy rate of the mobile problem.

    Parameters
    ----------
    scenario : Scenario or preset name / TOML path (needs a ``[mission]``).
    mode : eavesdropper mode override; duration_s : mission duration override (s).
    scheme : ``"2d"`` bounds the fixed-altitude problem (``fixed_altitude_m``); every other scheme is
        bounded by the proposed (free 3D) problem, which contains it.
    tolerance : stop refining once ``(bound - best plan) / best plan <= tolerance``.
    time_limit_s : refinement stops when the next level is predicted to exceed this budget; the clock starts
        after the kernels are compiled (``compile_time_s``), so a first run has the same budget as any other.
    work_limit : deterministic budget instead of the time limit, in predicted cell operations
        (about :data:`WORK_PER_SECOND` per second on a 2-core machine); results are then reproducible
        across runs, machines and ``--jobs``.
    plans : feasible trajectories ``(N, 3)`` in m (e.g. solver results) used as incumbents and to
        choose the multiplier; the bound never depends on them for validity.
    polish : None (or False) for no polishing, or a :data:`Polisher` ``polish(problem, trajectory)``: used
        when no ``plans`` are given, after a quick coarse DP pass (:data:`PREPASS_WORK`, at most 15 % of the
        budget), on that pass's plan to get a strong incumbent (more pruning) and its multiplier. The AO
        polisher is :func:`uav_secrecy.mobile.ao_polisher`.
    multiplier : fixed ``nu`` (1/W); default: the power multiplier of the best incumbent.
    progress : ``progress(share, state)`` after each refinement level: the share of the budget used (0..1) and a
        one-line state (the certified gap and the tolerance); ``progress(1.0, message)`` at the end.

    Output
    ------
    BoundResult (``status`` 0: tolerance reached; 1: the budget ran out first)
    """
    compile_time_s = prepare()
    t0 = time.perf_counter()
    if not (isinstance(tolerance, (int, float)) and tolerance >= 0 and math.isfinite(tolerance)):
        raise ScenarioError("tolerance", f"expected a non-negative relative gap, got {tolerance!r}")
    polish = _check_polish(polish)
    sc, problem = _problem_for(scenario, mode, duration_s, scheme, fixed_altitude_m)
    relaxed = check_rows(problem)
    if problem.free_slots == 0:   # one slot at the end point: the only plan, and its rate is the optimum
        return _single_plan(sc, problem, scheme, fixed_altitude_m, tolerance, t0)
    incumbents = _given_plans(problem, plans)
    rates = [plan_rate(problem, x) for x in incumbents]
    best = int(np.argmax([r[0] for r in rates]))
    nu = rates[best][2] if multiplier is None else float(multiplier)
    spent = [0.0]  # work of the finished passes

    def on_level(level: dict[str, Any]) -> None:
        used = ((spent[0] + level.get("work", 0.0)) / work_limit if work_limit is not None
                else (time.perf_counter() - t0) / time_limit_s)
        progress(min(1.0, used), f"certified gap {100 * level['gap']:.2f} %, tolerance {100 * tolerance:g} %")

    report = on_level if progress is not None else None
    if polish is not None and not plans:
        # quick coarse pass for a global plan, then polish it: a strong incumbent and multiplier
        pre = dual_dp(problem, nu, incumbents, tolerance=max(tolerance, 0.03),
                      time_limit_s=min(0.15 * time_limit_s, PREPASS_WORK / WORK_PER_SECOND),
                      work_limit=None if work_limit is None else min(0.15 * work_limit, PREPASS_WORK), chains=False,
                      on_level=report)
        spent[0] = pre.levels[-1].get("work", 0.0) if pre.levels else 0.0
        cand = _polished(problem, polish, pre.plan)
        if cand is not None:
            incumbents.append(cand)
            r = plan_rate(problem, cand)
            if multiplier is None and r[0] >= pre.plan_rate:
                nu = r[2]
        incumbents.append(pre.plan)
    remaining = max(time_limit_s - (time.perf_counter() - t0), 0.2 * time_limit_s)
    res = dual_dp(problem, nu, incumbents, tolerance=tolerance, time_limit_s=remaining,
                  work_limit=None if work_limit is None else 0.85 * work_limit, on_level=report)
    bound = res.bound(problem)
    gap = relative_gap(bound, res.plan_rate)
    status = 0 if gap <= tolerance else 1
    message = (f"tolerance reached: certified gap {gap:.2%} <= {tolerance:.2%}" if status == 0 else
               res.message if res.status else f"certified gap {gap:.2%} > tolerance {tolerance:.2%}")
    if relaxed:
        message += (f"; relaxes {', '.join(row.key for row in relaxed)} (the bound holds for the flight without it; "
                    "plans are checked against it)")
    if progress is not None:
        progress(1.0, message)
    L = LENGTH_UNIT_M
    return BoundResult(
        scheme=scheme, eavesdropper_mode=problem.mode, duration_s=float(sc.mission.duration_s),
        slots=problem.num_slots, upper_bound_bps_hz=float(bound), multiplier=float(nu),
        plan_rate_bps_hz=float(res.plan_rate), gap=float(gap), tolerance=float(tolerance),
        tolerance_statement=TOLERANCE_STATEMENT, cell_m=float(res.cell_m), cell_height_m=float(res.cell_height_m),
        wall_time_s=time.perf_counter() - t0, levels=res.levels, trajectory_m=res.path * L,
        plan_trajectory_m=res.plan * L, plan_power_w=res.plan_power_w,
        fixed_altitude_m=float(fixed_altitude_m) if scheme == "2d" else None,
        chain_steps=next((int(lv["chain_steps"]) for lv in reversed(res.levels) if lv.get("chain_steps")), None),
        compile_time_s=compile_time_s, status=status, message=message, scenario=sc, **channel_fields(sc))

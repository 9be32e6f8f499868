"""Mobile UAV: joint 3D trajectory and power allocation (P2-I / P2-II) and the paper's benchmarks.

Schemes (Section V)
-------------------
``"proposed"``      alternating optimisation (AO), by default from several fly-hover-fly starts
                    (``init="multistart"``; ``init="fhf"`` is the paper's single start): exact power step
                    (eq. (28)), then one SCA trajectory step (P2-I.7.m / P2-II.6.m), repeated until
                    the average secrecy rate improves by less than ``tol``.
``"2d"``            the same with the altitude fixed (``fixed_altitude_m``, default 200 m).
``"fhf-adaptive"``  fly-hover-fly trajectory (Remark 1) with the optimal power allocation.
``"fhf-constant"``  fly-hover-fly trajectory with constant power ``P_ave``.

:func:`solve_mobile` is a thin driver: validate the request, build the initial trajectory, run the
scheme (a table from scheme name to a step function), build the result. Every reported rate is
recomputed from the returned trajectory and power with the channel model
(:func:`uav_secrecy.channel.secrecy_rate`, in metres); the solver's surrogate values are never reported
as rates.

Example
-------
>>> from uav_secrecy import load_scenario
>>> res = solve_mobile(load_scenario("paper"), "fhf-adaptive", duration_s=41)
>>> res.slots, round(res.average_secrecy_rate_bps_hz, 3)
(82, 1.447)
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .aot import prepare
from .channel import channel_fields, secrecy_rate
from .initial import check_feasibility, fly_hover_fly, hover_candidates, hover_point
from .power import constant_power, optimal_power
from .plotting import plot_mobile_result
from .results import OMIT_NONE, ROBUST_FIELD, ResultBase
from .scenario import Scenario, ScenarioError, load_scenario
from .trajectory import LENGTH_UNIT_M, SCAStep, TrajectoryProblem
from .trajectory.feasibility import within_budget
from .validation import check_choice, check_integer, check_number
from .vocabulary import (DEFAULT_2D_ALTITUDE_M, DEFAULT_INIT, EAVESDROPPER_MODES, INIT_CHOICES, JAMMER_SCHEMES, SCHEMES,
                         TRAJECTORY_SCHEMES)

__all__ = [
    "SCHEMES",
    "ao_polisher",
    "available_methods",
    "MobileResult",
    "register_method",
    "solve_mobile",
    "solve_schemes",
]

#: SCA back ends registered at run time: ``name -> sca_step(problem, trajectory, power_w[, *, solver])``.
_METHODS: dict[str, Callable[..., SCAStep]] = {}
#: back ends shipped with the package, imported on first use (``reference`` imports CVXPY, which is heavy).
_LAZY_METHODS: dict[str, str] = {"fast": "uav_secrecy.trajectory.fast",
                                 "reference": "uav_secrecy.trajectory.reference"}

# status codes of MobileResult (documented in its docstring)
STATUS_OK = 0
STATUS_MAX_ITER = 1
STATUS_DECREASE = 2
STATUS_SOLVER_FAILED = 3
STATUS_INFEASIBLE_STEP = 4

_FEAS_TOL_M = 1e-6


def register_method(name: str, sca_step: Callable[..., SCAStep]) -> None:
    """Register an SCA back end under ``name`` (e.g. ``"fast"``) for ``solve_mobile(method=name)``.

    ``sca_step(problem, trajectory, power_w, *, solver=...)`` must return an :class:`SCAStep` whose
    surrogate is a lower bound of the objective tight at ``trajectory``; the AO loop checks the true
    objective and the constraints of every step anyway.
    """
    if not isinstance(name, str) or not name:
        raise ValueError("method name must be a non-empty string")
    _METHODS[name] = sca_step


def available_methods() -> tuple[str, ...]:
    """Names of the SCA back ends: the shipped ones (``"fast"``, ``"reference"``) plus registered ones."""
    return tuple(_LAZY_METHODS) + tuple(m for m in _METHODS if m not in _LAZY_METHODS)


def _resolve_method(name: Any) -> Callable[..., SCAStep]:
    if isinstance(name, str) and name in _METHODS:
        return _METHODS[name]
    if isinstance(name, str) and name in _LAZY_METHODS:
        try:
            module = importlib.import_module(_LAZY_METHODS[name])
            fn = module.sca_step
        except Exception as exc:  # noqa: BLE001 - report any import problem as one line
            raise ScenarioError("method", f"back end {name!r} is unavailable ({type(exc).__name__}: {exc}); "
                                          "use another method") from None
        register_method(name, fn)
        return fn
    return _METHODS[check_choice("method", name, available_methods())]


@dataclass
class MobileResult(ResultBase):
    """Outcome of :func:`solve_mobile` (SI units; slots 1..N).

    Attributes
    ----------
    scheme, eavesdropper_mode, method : what was solved and how.
    duration_s, slot_s, slots : T, t_s and N.
    average_secrecy_rate_bps_hz : (1/N) sum_n R(q[n], z[n], p[n]), recomputed from the plan below.
    trajectory_m : ``(N, 3)`` UAV positions (m); ``start_m``/``end_m`` are q[0] and q[N+1].
    power_w : ``(N,)`` transmit power (W); ``secrecy_rate_bps_hz`` : ``(N,)`` per-slot rate.
    iterations : completed AO iterations (0 for the fly-hover-fly schemes).
    converged : the AO stopped because the improvement fell below ``tol``.
    status : 0 ok (converged, or a fly-hover-fly scheme), 1 iteration limit, 2 SCA step decreased the
        objective (solver inaccuracy), 3 solver failure, 4 SCA step violated a constraint; in every case
        the plan is the last feasible iterate. ``success`` is ``status == 0``.
    message : one line explaining ``status``.
    wall_time_s : total time (solve and bound); ``solve_time_s`` the plan alone, ``bound_time_s`` the
        certificate (None without one); ``compile_time_s`` the time spent before both clocks started making
        the kernels callable (:func:`uav_secrecy.aot.prepare`: loading the compiled module, or numba compiling
        on a first run); conic_solves : number of convex programs solved.
    history : ``[{"iteration", "step": "power" | "trajectory", "objective"}]``, true objective (bps/Hz)
        after each step; non-decreasing.
    fixed_altitude_m : altitude of the 2D scheme (None otherwise); tol : AO tolerance (bps/Hz).
    hover_point_m : the fly-hover-fly hover point (x, y) (m).
    average_power_w : mean transmit power (W).
    init : the start the returned plan came from: ``"fhf"`` (Remark 1), ``"multistart"`` (a fly-hover-fly start
        to a peak of the quasi-stationary rate map won), ``"global"`` (DP start of :mod:`uav_secrecy.global_init`)
        or ``"custom"``; with ``init="best"`` the better of fhf and global.
    upper_bound_bps_hz : certified upper bound on the optimal average secrecy rate
        (:func:`uav_secrecy.bounds.upper_bound`), when requested with ``bound=True``; else None.
    gap : relative gap ``(upper_bound - average) / average`` (None without a bound).
    nominal_average_secrecy_rate_bps_hz, eavesdropper_uncertainty_m, receiver_uncertainty_m : only with
        location uncertainty (radii > 0, :mod:`uav_secrecy.gains`): then every rate above is the worst case per
        slot over the uncertainty disks (what was optimised), and the nominal rate is the same plan at the
        estimated node positions.
    channel_model, environment : the gain law (:mod:`uav_secrecy.channels`) and, for the probabilistic-LoS
        law, its environment.
    propulsion_energy_j, energy_budget_j : the plan's propulsion energy (J, :mod:`uav_secrecy.propulsion`; only
        with a propulsion model) and the budget it respects (only with one).
    final_waypoint_at_end : only in the endpoint form (``mission.final_waypoint_at_end``): the last row of
        ``trajectory_m`` is the end point and the plan has N moves.
    jammer_trajectory_m, jammer_power_w : only with a cooperative jammer (``[jammer]``, :mod:`uav_secrecy.jamming`):
        its ``(N, 3)`` positions (m; a static jammer's point in every slot) and ``(N,)`` jamming power (W); every
        rate above then includes the jamming. ``jammer_start_m``, ``jammer_end_m``: a flying jammer's fixed start and
        end; ``no_jammer_average_secrecy_rate_bps_hz``: the proposed design without the jammer on the same scenario;
        ``receivers_cancel_jamming`` (c = 1), ``min_separation_m``: the jamming model's settings.
    bound_budget : the budget the bound ran under (``"time limit 30 s"``, load-dependent, or
        ``"work limit 7.5e+09 cell operations"``, deterministic); None without a bound.
    scenario : the (overridden) scenario, not serialised.
    """

    scheme: str
    eavesdropper_mode: str
    method: str
    duration_s: float
    slot_s: float
    slots: int
    average_secrecy_rate_bps_hz: float
    trajectory_m: np.ndarray
    power_w: np.ndarray
    secrecy_rate_bps_hz: np.ndarray
    start_m: np.ndarray
    end_m: np.ndarray
    iterations: int
    converged: bool
    status: int
    message: str
    wall_time_s: float
    conic_solves: int
    history: list[dict[str, Any]] = field(default_factory=list)
    fixed_altitude_m: float | None = None
    tol: float = 1e-5
    hover_point_m: np.ndarray | None = None
    average_power_w: float = float("nan")
    init: str = "fhf"
    upper_bound_bps_hz: float | None = None
    gap: float | None = None
    solve_time_s: float | None = None
    bound_time_s: float | None = None
    bound_budget: str | None = None
    channel_model: str = "free-space"
    environment: str | None = field(default=None, metadata=OMIT_NONE)
    compile_time_s: float = 0.0
    propulsion_energy_j: float | None = field(default=None, metadata=OMIT_NONE)
    energy_budget_j: float | None = field(default=None, metadata=OMIT_NONE)
    final_waypoint_at_end: bool | None = field(default=None, metadata=OMIT_NONE)
    jammer_trajectory_m: np.ndarray | None = field(default=None, metadata=OMIT_NONE)
    jammer_power_w: np.ndarray | None = field(default=None, metadata=OMIT_NONE)
    jammer_start_m: np.ndarray | None = field(default=None, metadata=OMIT_NONE)
    jammer_end_m: np.ndarray | None = field(default=None, metadata=OMIT_NONE)
    no_jammer_average_secrecy_rate_bps_hz: float | None = field(default=None, metadata=OMIT_NONE)
    receivers_cancel_jamming: bool | None = field(default=None, metadata=OMIT_NONE)
    min_separation_m: float | None = field(default=None, metadata=OMIT_NONE)
    nominal_average_secrecy_rate_bps_hz: float | None = field(default=None, metadata=ROBUST_FIELD)
    eavesdropper_uncertainty_m: list[float] | None = field(default=None, metadata=ROBUST_FIELD)
    receiver_uncertainty_m: list[float] | None = field(default=None, metadata=ROBUST_FIELD)
    scenario: Scenario | None = field(default=None, repr=False, compare=False, metadata={"json": False})

    @property
    def success(self) -> bool:
        return self.status == STATUS_OK

    @property
    def time_s(self) -> np.ndarray:
        """Time of each slot, ``n t_s`` for n = 1..N (s)."""
        return np.arange(1, self.slots + 1) * self.slot_s

    def full_trajectory_m(self) -> np.ndarray:
        """The flown path: ``(N+2, 3)`` with the fixed start and end (``(N+1, 3)`` in the endpoint form, whose last
        slot is the end)."""
        if self.final_waypoint_at_end:
            return np.vstack([self.start_m, self.trajectory_m])
        return np.vstack([self.start_m, self.trajectory_m, self.end_m])

    def full_jammer_trajectory_m(self) -> np.ndarray | None:
        """The jammer's flown path ``(N+2, 3)`` with its start and end (its ``(N, 3)`` positions for a static jammer;
        None without a jammer)."""
        if self.jammer_trajectory_m is None:
            return None
        if self.jammer_start_m is None:
            return np.asarray(self.jammer_trajectory_m)
        return np.vstack([self.jammer_start_m, self.jammer_trajectory_m, self.jammer_end_m])

    def plot(self, ax=None, *, save: str | Path | None = None):
        """2x2 figure: horizontal trajectory (GRs, eavesdroppers, start, end marked), altitude, power and
        secrecy rate versus time.

        Parameters
        ----------
        ax : optional 2x2 array of matplotlib axes to draw into (a new figure otherwise).
        save : optional file name; the figure is written there (format from the suffix).

        Output
        ------
        matplotlib.figure.Figure (the convention of :mod:`uav_secrecy.results`).
        """
        return plot_mobile_result(self, ax, save=save)


# --------------------------------------------------------------------------- #
# 1. validate
# --------------------------------------------------------------------------- #
def _prepare(scenario, scheme, mode, duration_s, method, fixed_altitude_m):
    check_choice("scheme", scheme, SCHEMES)
    _resolve_method(method)
    if mode is not None:
        check_choice("mode", mode, EAVESDROPPER_MODES)
    scenario = load_scenario(scenario)
    if scenario.mission is None:
        raise ScenarioError("mission", "the scenario has no [mission] table; add one to plan a mobile flight")
    if duration_s is not None:
        scenario = scenario.with_overrides({"mission.duration_s": duration_s})
    scenario = scenario.with_mode(mode)
    fixed = None
    if scheme == "2d":
        fixed = check_number("fixed_altitude_m", fixed_altitude_m, unit="m")
    check_feasibility(scenario, fixed_altitude_m=fixed)
    return scenario, fixed


# --------------------------------------------------------------------------- #
# 2. start
# --------------------------------------------------------------------------- #
def _initial_trajectory(problem: TrajectoryProblem, scheme: str, init: Any, fixed: float | None
                        ) -> tuple[np.ndarray, str]:
    """The AO's start (scaled ``(N, 3)``) and its name: ``"fhf"``, ``"global"`` or ``"custom"``. With an energy
    budget a named start of the AO is blended toward the least-energy flight as far as the budget needs
    (:func:`within_budget`); the fly-hover-fly schemes cannot trade speed for energy (:func:`_check_fly_hover_fly`)."""
    traj, name = _start(problem, scheme, init, fixed)
    if scheme not in TRAJECTORY_SCHEMES:
        _check_fly_hover_fly(problem, scheme, traj)
    elif name != "custom":
        traj = within_budget(problem, traj)
    return traj, name


def _start(problem: TrajectoryProblem, scheme: str, init: Any, fixed: float | None) -> tuple[np.ndarray, str]:
    if init is None or (isinstance(init, str) and init == "fhf"):
        return fly_hover_fly(problem), "fhf"
    if isinstance(init, str):
        check_choice("init", init, INIT_CHOICES)  # "best" is resolved by the caller
        from .global_init import global_initial_trajectory  # the box DP: numba, imported only when used
        return (global_initial_trajectory(problem) if scheme in TRAJECTORY_SCHEMES else fly_hover_fly(problem)), \
            "global"
    traj = np.array(init, dtype=float) / LENGTH_UNIT_M
    if traj.shape != (problem.num_slots, 3) or not np.all(np.isfinite(traj)):
        raise ScenarioError("init", f"expected a finite ({problem.num_slots}, 3) trajectory in m, "
                                    f"got shape {np.shape(init)}")
    if fixed is not None:
        traj[:problem.free_slots, 2] = problem.fixed_altitude
    if not problem.is_feasible(traj, tol_m=_FEAS_TOL_M):
        bad = {k: v for k, v in problem.violations(traj).items() if v > _FEAS_TOL_M}
        raise ScenarioError("init", f"initial trajectory violates {', '.join(f'{k} by {v:.3g}' for k, v in bad.items())}; "
                                    "give a feasible trajectory or leave init=None")
    return traj, "custom"


def _check_fly_hover_fly(problem: TrajectoryProblem, scheme: str, traj: np.ndarray) -> None:
    """A one-line :class:`ScenarioError` when a fly-hover-fly scheme's flight needs more energy than the budget (it
    flies at full speed and hovers: it cannot trade speed for energy)."""
    if problem.energy_budget_j is not None and problem.energy_j(traj) > problem.energy_budget_j:
        need = np.ceil(problem.energy_j(traj) * 10.0) / 10.0
        raise ScenarioError("mission.energy_budget_j", f"the fly-hover-fly flight of scheme {scheme!r} needs {need:.1f} J, "
                                                       f"above the {problem.energy_budget_j:g} J budget; raise the budget "
                                                       "to at least that or use scheme 'proposed' or '2d'")


# --------------------------------------------------------------------------- #
# 3. alternate (the scheme table)
# --------------------------------------------------------------------------- #
@dataclass
class _Outcome:
    """What a scheme's step function returns: the plan (scaled) and how the AO ended."""

    trajectory: np.ndarray
    power: np.ndarray
    history: list[dict[str, Any]]
    message: str
    iterations: int = 0
    conic_solves: int = 0
    status: int = STATUS_OK
    converged: bool = False


def _power_step(problem: TrajectoryProblem, x: np.ndarray) -> np.ndarray:
    a, b = problem.gains(x)
    return optimal_power(a, b, problem.average_power_w, problem.peak_power_w).power_w


def _constant_power_scheme(problem: TrajectoryProblem, traj: np.ndarray, **_: Any) -> _Outcome:
    power = constant_power(problem.num_slots, problem.average_power_w)
    return _Outcome(traj, power, [{"iteration": 0, "step": "power", "objective": problem.objective(traj, power)}],
                    "fly-hover-fly trajectory with constant power P_ave")


def _adaptive_power_scheme(problem: TrajectoryProblem, traj: np.ndarray, **_: Any) -> _Outcome:
    power = _power_step(problem, traj)
    return _Outcome(traj, power, [{"iteration": 0, "step": "power", "objective": problem.objective(traj, power)}],
                    "fly-hover-fly trajectory with optimal power allocation")


def _sca_or_failure(sca_fn, problem, traj, power, sca_kwargs, it) -> tuple[np.ndarray | None, int, str, Any]:
    """One SCA step, checked: (new trajectory or None, failure status, failure message, the step's warm start)."""
    try:
        step = sca_fn(problem, traj, power, **sca_kwargs)
    except Exception as exc:  # noqa: BLE001 - a faulty back end must not lose the feasible iterate
        return None, STATUS_SOLVER_FAILED, (f"SCA step {it} raised {type(exc).__name__}: "
                                            f"{' '.join(str(exc).split())[:160]}; kept iterate {it - 1}"), None
    if not step.success:
        return None, STATUS_SOLVER_FAILED, f"SCA step {it} failed ({step.message}); kept iterate {it - 1}", None
    new = np.asarray(step.trajectory, dtype=float)
    if new.shape != traj.shape or not np.all(np.isfinite(new)) or not problem.is_feasible(new, tol_m=_FEAS_TOL_M):
        return (None, STATUS_INFEASIBLE_STEP, f"SCA step {it} returned an infeasible trajectory; kept iterate {it - 1}",
                None)
    return new, STATUS_OK, "", getattr(step, "warm", None)


def _accepts(fn: Callable[..., Any], name: str) -> bool:
    """Whether ``fn`` takes the keyword ``name`` (or any keyword)."""
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return True
    return any(p.name == name or p.kind is inspect.Parameter.VAR_KEYWORD for p in params)


def check_method(method: str, problem: TrajectoryProblem) -> None:
    """Raise the back end's one-line :class:`ScenarioError` if it cannot solve ``problem`` (a capability it
    lacks, e.g. a channel model it cannot handle): the module of its ``sca_step`` may define
    ``check_problem(problem)``."""
    checker = getattr(inspect.getmodule(_resolve_method(method)), "check_problem", None)
    if checker is not None:
        checker(problem)


def _alternating_scheme(problem: TrajectoryProblem, traj: np.ndarray, *, method: str, solver: str, tol: float,
                        max_iterations: int) -> _Outcome:
    """Section IV's AO: exact power step (eq. (28)), one SCA trajectory step, until the gain is below ``tol``."""
    sca_fn = _resolve_method(method)
    check_method(method, problem)
    sca_kwargs = {"solver": solver} if _accepts(sca_fn, "solver") else {}
    warm_starts = _accepts(sca_fn, "warm")
    power = _power_step(problem, traj)
    obj = problem.objective(traj, power)
    out = _Outcome(traj, power, [{"iteration": 0, "step": "power", "objective": obj}],
                   f"iteration limit {max_iterations} reached before the improvement fell below tol={tol:g}",
                   status=STATUS_MAX_ITER)
    warm = None
    # the energy budget is taken in only from the first step that would exceed it: a budget that never binds gives
    # exactly the plan without one
    step_problem = dataclasses.replace(problem, energy_budget_j=None) if problem.energy_budget_j is not None \
        else problem
    for it in range(1, max_iterations + 1):
        kwargs = {**sca_kwargs, "warm": warm} if warm_starts and warm is not None else sca_kwargs
        new, fail, why, warm = _sca_or_failure(sca_fn, step_problem, out.trajectory, out.power, kwargs, it)
        out.conic_solves += 1
        if step_problem is not problem and new is not None and not problem.is_feasible(new, tol_m=_FEAS_TOL_M):
            step_problem = problem
            kwargs = sca_kwargs
            new, fail, why, warm = _sca_or_failure(sca_fn, problem, out.trajectory, out.power, kwargs, it)
            out.conic_solves += 1
        if new is None:
            out.status, out.message = fail, why
            break
        new_obj = problem.objective(new, out.power)
        if new_obj < obj:
            drop = obj - new_obj
            if drop <= tol:
                out.status, out.converged = STATUS_OK, True
                out.message = f"converged after {it - 1} iteration(s): SCA step {it} could not improve (change {-drop:.2e})"
            else:
                out.status = STATUS_DECREASE
                out.message = f"SCA step {it} decreased the objective by {drop:.3g} (solver inaccuracy); kept iterate {it - 1}"
            break
        out.trajectory = new
        out.history.append({"iteration": it, "step": "trajectory", "objective": new_obj})
        new_power = _power_step(problem, new)
        pw_obj = problem.objective(new, new_power)
        if pw_obj >= new_obj:
            out.power = new_power
        else:  # cannot happen for an exact power step; guard against rounding
            pw_obj = new_obj
        out.history.append({"iteration": it, "step": "power", "objective": pw_obj})
        out.iterations = it
        improvement = pw_obj - obj
        obj = pw_obj
        if improvement < tol:
            out.status, out.converged = STATUS_OK, True
            out.message = f"converged after {it} iteration(s): improvement {improvement:.2e} < tol={tol:g}"
            break
    return out


#: scheme name -> step function ``f(problem, initial_trajectory, **options) -> _Outcome``
_SCHEME_STEPS: dict[str, Callable[..., _Outcome]] = {
    "proposed": _alternating_scheme,
    "2d": _alternating_scheme,
    "fhf-adaptive": _adaptive_power_scheme,
    "fhf-constant": _constant_power_scheme,
}


# --------------------------------------------------------------------------- #
# 4. result
# --------------------------------------------------------------------------- #
def _result(scenario: Scenario, problem: TrajectoryProblem, scheme: str, method: str, fixed: float | None,
            tol: float, init_name: str, out: _Outcome, t0: float) -> MobileResult:
    traj_m = out.trajectory * LENGTH_UNIT_M
    if fixed is not None:
        traj_m[:, 2] = fixed
    mode = problem.mode
    rates = secrecy_rate(scenario, traj_m, out.power, mode=mode, clip=True)
    m = scenario.mission
    elapsed = time.perf_counter() - t0
    robust = {}
    if scenario.nodes.robust:
        robust = dict(
            nominal_average_secrecy_rate_bps_hz=float(np.mean(secrecy_rate(scenario, traj_m, out.power, mode=mode,
                                                                           robust=False))),
            eavesdropper_uncertainty_m=scenario.nodes.eavesdropper_uncertainty_m.tolist(),
            receiver_uncertainty_m=scenario.nodes.receiver_uncertainty_m.tolist())
    return MobileResult(
        scheme=scheme, eavesdropper_mode=mode, method=method if scheme in TRAJECTORY_SCHEMES else "none",
        duration_s=float(m.duration_s), slot_s=float(m.slot_s), slots=int(problem.num_slots),
        average_secrecy_rate_bps_hz=float(np.mean(rates)), trajectory_m=traj_m,
        power_w=np.asarray(out.power, dtype=float), secrecy_rate_bps_hz=np.asarray(rates, dtype=float),
        start_m=np.asarray(m.start_m, dtype=float), end_m=np.asarray(m.end_m, dtype=float),
        iterations=out.iterations, converged=bool(out.converged), status=int(out.status), message=out.message,
        wall_time_s=elapsed, conic_solves=out.conic_solves, history=out.history, fixed_altitude_m=fixed,
        tol=float(tol), hover_point_m=hover_point(scenario.nodes.receivers),
        average_power_w=float(np.mean(out.power)), init=init_name, solve_time_s=elapsed, scenario=scenario,
        propulsion_energy_j=problem.energy_j(out.trajectory), energy_budget_j=m.energy_budget_j,
        final_waypoint_at_end=True if problem.final_at_end else None, **channel_fields(scenario), **robust)


def _finish_bound(result: MobileResult, bound: bool, time_limit_s: float, work_limit: float | None,
                  t0: float, tolerance: float = 0.01, progress: Callable[[float, str], None] | None = None
                  ) -> MobileResult:
    """Attach the certificate when asked (timed separately from the solve)."""
    if bound:
        tb = time.perf_counter()
        _attach_bound(result, time_limit_s, work_limit, tolerance, progress)
        result.bound_time_s = time.perf_counter() - tb
        result.bound_budget = (f"work limit {work_limit:.3g} cell operations" if work_limit is not None
                               else f"time limit {time_limit_s:g} s")
        result.wall_time_s = time.perf_counter() - t0
    return result


def _solve_multistart(scenario, scheme, mode, kwargs, bound, bound_time_limit_s, bound_work_limit,
                      t0, bound_tolerance, bound_progress=None) -> MobileResult:
    """``init="multistart"``: the AO from fly-hover-fly and from fly-hover-fly to every peak of the
    quasi-stationary rate map (:func:`uav_secrecy.initial.hover_candidates`); the best plan is kept, so it is
    never worse than ``init="fhf"``."""
    best = solve_mobile(scenario, scheme, mode, None, init="fhf", **kwargs)
    if scheme in TRAJECTORY_SCHEMES:
        problem = TrajectoryProblem.from_scenario(scenario, mode=mode,
                                                  fixed_altitude_m=best.fixed_altitude_m)
        solves, starts = best.conic_solves, 1
        fhf_hover = hover_point(scenario.nodes.receivers)
        for hover in hover_candidates(scenario, mode):
            if float(np.hypot(*(hover - fhf_hover))) < 1.0:
                continue   # the fly-hover-fly start itself
            start = within_budget(problem, fly_hover_fly(problem, hover=hover / LENGTH_UNIT_M)) * LENGTH_UNIT_M
            other = solve_mobile(scenario, scheme, mode, None, init=start, **kwargs)
            solves += other.conic_solves
            starts += 1
            if other.average_secrecy_rate_bps_hz > best.average_secrecy_rate_bps_hz:
                best = other
        best.conic_solves = solves
        best.message += (f" (multistart: best of {starts} fly-hover-fly starts, "
                         f"{'the paper' if best.init == 'fhf' else 'a rate-map peak'}'s hover point)")
        best.init = "multistart" if best.init == "custom" else best.init
    best.solve_time_s = best.wall_time_s = time.perf_counter() - t0
    return _finish_bound(best, bound, bound_time_limit_s, bound_work_limit, t0, bound_tolerance, bound_progress)


def _solve_best(scenario, scheme, mode, kwargs, bound, bound_time_limit_s, bound_work_limit, t0,
                bound_tolerance, bound_progress=None) -> MobileResult:
    """``init="best"``: solve from fly-hover-fly and (for the trajectory schemes) from the global start."""
    best = solve_mobile(scenario, scheme, mode, None, init="fhf", **kwargs)
    if scheme in TRAJECTORY_SCHEMES:
        other = solve_mobile(scenario, scheme, mode, None, init="global", **kwargs)
        solves = best.conic_solves + other.conic_solves
        if other.average_secrecy_rate_bps_hz > best.average_secrecy_rate_bps_hz:
            best = other
        best.conic_solves = solves
    best.message += f" (init=best kept the {best.init} start)"
    best.solve_time_s = best.wall_time_s = time.perf_counter() - t0
    return _finish_bound(best, bound, bound_time_limit_s, bound_work_limit, t0, bound_tolerance, bound_progress)


def _solve_jamming(scenario: Scenario, scheme: str, mode: str | None, duration_s: float | None,
                   kwargs: dict[str, Any], bound: bool, t0: float) -> MobileResult:
    """The joint design with the scenario's jammer (:func:`uav_secrecy.jamming_design.design`) from the proposed
    design without it."""
    from .jamming import JammingProblem
    from .jamming_design import design

    if scheme in SCHEMES and scheme not in JAMMER_SCHEMES:
        raise ScenarioError("scheme", f"{scheme!r} is a single-UAV benchmark; with the scenario's jammer use one of "
                                      f"{', '.join(JAMMER_SCHEMES)}, or solve without it (--no-jammer)")
    check_choice("scheme", scheme, JAMMER_SCHEMES)
    alone = solve_mobile(scenario.without_jammer(), "proposed", mode, duration_s, **kwargs)
    sc = alone.scenario
    mode = alone.eavesdropper_mode
    if duration_s is not None:
        scenario = scenario.with_overrides({"mission.duration_s": duration_s})
    scenario = scenario.with_mode(mode)
    jp = JammingProblem.from_scenario(scenario, mode=mode)
    if jp.jammer is not None:
        _check_jammer_flight(jp.jammer, scenario)
    plan = design(jp, scheme, alone.trajectory_m / LENGTH_UNIT_M, alone.power_w, method=kwargs["method"],
                  tol=kwargs["tol"], max_iterations=kwargs["max_iterations"])
    L = LENGTH_UNIT_M
    traj_m = plan.trajectory * L
    jam_m = np.array(jp.jammer_positions(plan.jammer_trajectory)) * L
    rates = jp.slot_rates(plan.trajectory, plan.power_w, plan.jammer_trajectory, plan.jammer_power_w)
    m = scenario.mission
    jc = scenario.jammer
    elapsed = time.perf_counter() - t0
    message = f"{plan.message}; start: {plan.start}"
    if bound:
        message += "; no certificate: the jamming problem has no certified upper bound yet"
    problem = jp.transmitter
    return MobileResult(
        scheme=scheme, eavesdropper_mode=mode, method=kwargs["method"], duration_s=float(m.duration_s),
        slot_s=float(m.slot_s), slots=int(problem.num_slots), average_secrecy_rate_bps_hz=float(np.mean(rates)),
        trajectory_m=traj_m, power_w=np.asarray(plan.power_w, dtype=float), secrecy_rate_bps_hz=rates,
        start_m=np.asarray(m.start_m, dtype=float), end_m=np.asarray(m.end_m, dtype=float),
        iterations=plan.iterations, converged=plan.converged, status=plan.status, message=message,
        wall_time_s=elapsed, conic_solves=alone.conic_solves, history=plan.history, fixed_altitude_m=None,
        tol=float(kwargs["tol"]), hover_point_m=hover_point(scenario.nodes.receivers),
        average_power_w=float(np.mean(plan.power_w)), init=alone.init, solve_time_s=elapsed, scenario=scenario,
        propulsion_energy_j=problem.energy_j(plan.trajectory), energy_budget_j=m.energy_budget_j,
        final_waypoint_at_end=True if problem.final_at_end else None, jammer_trajectory_m=jam_m,
        jammer_power_w=np.asarray(plan.jammer_power_w, dtype=float),
        jammer_start_m=None if jc.is_static else np.asarray(jc.start_m, dtype=float),
        jammer_end_m=None if jc.is_static else np.asarray(jc.end_m, dtype=float),
        no_jammer_average_secrecy_rate_bps_hz=float(alone.average_secrecy_rate_bps_hz),
        receivers_cancel_jamming=bool(jc.receivers_cancel_jamming), min_separation_m=float(jc.min_separation_m),
        **channel_fields(scenario))


def _check_jammer_flight(jammer: TrajectoryProblem, scenario: Scenario) -> None:
    """A one-line error naming the jammer's keys when it cannot fly from its start to its end in T."""
    from .initial import MissionInfeasibleError

    try:
        check_feasibility(jammer)
    except MissionInfeasibleError as exc:
        why = str(exc).split(": ", 1)[-1].split(";")[0]
        raise ScenarioError("jammer.start_m", f"the jammer cannot fly from jammer.start_m to jammer.end_m in T = "
                                              f"{scenario.mission.duration_s:g} s ({why}); move them closer or raise "
                                              "jammer.max_speed_mps") from None


def solve_mobile(scenario: Scenario | str | Path, scheme: str = "proposed", mode: str | None = None,
                 duration_s: float | None = None, *, method: str = "fast",
                 fixed_altitude_m: float = DEFAULT_2D_ALTITUDE_M, tol: float = 1e-5, max_iterations: int = 200,
                 solver: str = "CLARABEL", init: str | np.ndarray | None = DEFAULT_INIT, bound: bool = False,
                 bound_time_limit_s: float = 30.0, bound_work_limit: float | None = None,
                 bound_tolerance: float = 0.01,
                 bound_progress: Callable[[float, str], None] | None = None, use_jammer: bool = True) -> MobileResult:
    """Plan the mobile mission (P2-I / P2-II) with one of :data:`SCHEMES`, or, when the scenario has a cooperative
    jammer (``[jammer]``), the joint design with one of :data:`~uav_secrecy.vocabulary.JAMMER_SCHEMES`
    (:mod:`uav_secrecy.jamming_design`).

    Parameters
    ----------
    scenario : Scenario, preset name or TOML path (needs a ``[mission]`` table).
    scheme : ``"proposed"`` | ``"2d"`` | ``"fhf-adaptive"`` | ``"fhf-constant"``.
    mode : ``"non-colluding"`` | ``"colluding"`` | None (the scenario's mode).
    duration_s : overrides ``mission.duration_s`` (validated; must be a multiple of the slot).
    method : SCA back end: ``"fast"`` (default; banded interior point, :mod:`uav_secrecy.trajectory.fast`)
        or ``"reference"`` (the paper's CVXPY + Clarabel formulation); see :func:`register_method`.
    fixed_altitude_m : altitude of the ``"2d"`` scheme (m).
    tol : AO stops when an iteration improves the average secrecy rate by less than this (bps/Hz).
    max_iterations : AO iteration limit.
    solver : CVXPY solver name for the SCA steps (``reference`` method).
    init : ``"multistart"`` (default: the AO from fly-hover-fly and from fly-hover-fly to every peak of the
        quasi-stationary rate map, the best plan kept; never worse than ``"fhf"``), ``"fhf"`` (the paper's
        fly-hover-fly start, Remark 1; also ``None``), ``"global"`` (dynamic-programming start,
        :func:`uav_secrecy.global_init.global_initial_trajectory`), ``"best"`` (solve from fhf and global, keep
        the better) or a feasible ``(N, 3)`` trajectory in m. Only the ``proposed`` and ``2d`` schemes use it.
    bound : also compute the certified upper bound and the gap (costs up to ``bound_time_limit_s``, whose clock
        starts after the kernels are compiled: ``compile_time_s``).
    bound_work_limit : deterministic budget of the bound instead of the time limit (see
        :func:`uav_secrecy.bounds.upper_bound`); use it where results must be reproducible.
    bound_tolerance : the bound stops refining once its relative gap to the plan is below this.
    bound_progress : ``bound_progress(share, state)`` while the bound refines (:func:`uav_secrecy.bounds.upper_bound`).
    use_jammer : False solves the scenario without its jammer (the CLI's ``--no-jammer``). With a jammer ``init`` and
        ``method`` apply to the transmitter's plan without it, the AO's start; the jamming problem has no certificate
        (``bound=True`` says so in ``message``).

    Output
    ------
    MobileResult (rates recomputed from the returned plan; the plan always satisfies eqs. (13)-(15)).

    Raises
    ------
    ScenarioError
        Unknown scheme/method/mode, bad duration, bad ``init``.
    MissionInfeasibleError
        The start and end cannot be connected within the duration (names the shortest feasible one),
        or the 2D altitude is unusable.
    """
    compile_time_s = prepare()
    t0 = time.perf_counter()
    check_number("tol", tol, minimum=0.0)
    check_integer("max_iterations", max_iterations, minimum=0)
    if bound:
        check_number("bound_tolerance", bound_tolerance, minimum=1e-4, maximum=1.0)
    sc = load_scenario(scenario)
    if sc.jammer is not None and use_jammer:
        result = _solve_jamming(sc, scheme, mode, duration_s, dict(
            method=method, fixed_altitude_m=fixed_altitude_m, tol=tol, max_iterations=max_iterations, solver=solver,
            init=init), bound, t0)
        result.compile_time_s = compile_time_s
        return result
    scenario, fixed = _prepare(sc.without_jammer(), scheme, mode, duration_s, method, fixed_altitude_m)
    mode = scenario.nodes.eavesdropper_mode
    if isinstance(init, str) and init in ("best", "multistart"):
        kwargs = dict(method=method, fixed_altitude_m=fixed_altitude_m, tol=tol, max_iterations=max_iterations,
                      solver=solver)
        driver = _solve_best if init == "best" else _solve_multistart
        result = driver(scenario, scheme, mode, kwargs, bound, bound_time_limit_s, bound_work_limit, t0,
                        bound_tolerance, bound_progress)
    else:
        problem = TrajectoryProblem.from_scenario(scenario, mode=mode, fixed_altitude_m=fixed)
        traj, init_name = _initial_trajectory(problem, scheme, init, fixed)
        out = _SCHEME_STEPS[scheme](problem, traj, method=method, solver=solver, tol=tol,
                                    max_iterations=max_iterations)
        result = _finish_bound(_result(scenario, problem, scheme, method, fixed, tol, init_name, out, t0), bound,
                               bound_time_limit_s, bound_work_limit, t0, bound_tolerance, bound_progress)
    result.compile_time_s = compile_time_s
    return result


def _attach_bound(result: MobileResult, time_limit_s: float, work_limit: float | None = None,
                  tolerance: float = 0.01, progress: Callable[[float, str], None] | None = None) -> None:
    """Fill ``upper_bound_bps_hz`` and ``gap`` from :func:`uav_secrecy.bounds.upper_bound`."""
    from .bounds import relative_gap, upper_bound  # the certificate's kernels: numba, imported only when used
    ub = upper_bound(result.scenario, mode=result.eavesdropper_mode, scheme=result.scheme,
                     fixed_altitude_m=result.fixed_altitude_m if result.fixed_altitude_m is not None
                     else DEFAULT_2D_ALTITUDE_M,
                     plans=[result.trajectory_m], polish=None, time_limit_s=time_limit_s, work_limit=work_limit,
                     tolerance=tolerance, progress=progress)
    result.upper_bound_bps_hz = float(ub.upper_bound_bps_hz)
    result.gap = float(relative_gap(ub.upper_bound_bps_hz, result.average_secrecy_rate_bps_hz))


def ao_polisher(scenario: Scenario | str | Path, scheme: str = "proposed",
                fixed_altitude_m: float = DEFAULT_2D_ALTITUDE_M,
                duration_s: float | None = None, *, max_iterations: int = 30,
                tol: float = 1e-4, multistart: bool = True) -> Callable[[TrajectoryProblem, np.ndarray], np.ndarray | None]:
    """Incumbent polisher for :func:`uav_secrecy.bounds.upper_bound` (``polish=``): AO/SCA refinement.

    Returns ``polish(problem, trajectory) -> trajectory | None`` (scaled units, ``LENGTH_UNIT_M``), which runs
    :func:`solve_mobile` from ``trajectory`` (``init=``, at most ``max_iterations`` AO iterations, ``tol``) on
    ``scenario`` with ``duration_s`` applied -- give the same ``scenario``, ``scheme``, ``fixed_altitude_m``
    and ``duration_s`` as to ``upper_bound``; the eavesdropper mode is the bound problem's. With
    ``multistart`` it also solves from the default multi-start (``init="multistart"``, tens of ms) and returns
    the better plan. The ``"2d"`` scheme is polished at its fixed altitude, every other scheme by the
    proposed (3D) solver. Returns None when every solve fails or gives an infeasible plan (polishing is
    optional).

    Raises
    ------
    ScenarioError
        (when called) the scenario's slot count differs from the bound problem's (mismatched duration).
    """
    sc = load_scenario(scenario)
    if duration_s is not None:
        sc = sc.with_overrides({"mission.duration_s": float(duration_s)})
    ao_scheme = "2d" if scheme == "2d" else "proposed"

    def polish(problem: TrajectoryProblem, trajectory: np.ndarray) -> np.ndarray | None:
        slots = sc.mission.num_slots if sc.mission is not None else None
        if slots != problem.num_slots:
            raise ScenarioError("duration_s", f"the polisher's scenario has {slots} slots, the bound's problem "
                                              f"{problem.num_slots}; give ao_polisher the bound's duration_s")
        starts: list[Any] = [np.asarray(trajectory, dtype=float) * LENGTH_UNIT_M]
        if multistart:
            starts.append("multistart")
        best, best_rate = None, -np.inf
        for init in starts:
            try:
                res = solve_mobile(sc, scheme=ao_scheme, mode=problem.mode, fixed_altitude_m=fixed_altitude_m,
                                   init=init, max_iterations=max_iterations, tol=tol)
            except Exception:  # noqa: BLE001 - polishing is optional
                continue
            out = np.asarray(res.trajectory_m, dtype=float) / LENGTH_UNIT_M
            if problem.is_feasible(out) and res.average_secrecy_rate_bps_hz > best_rate:
                best, best_rate = out, res.average_secrecy_rate_bps_hz
        return best

    return polish


def solve_schemes(scenario: Scenario | str | Path, modes: Sequence[str] | None = None,
                  schemes: Sequence[str] = SCHEMES, duration_s: float | None = None,
                  **kwargs: Any) -> list[MobileResult]:
    """Solve every (mode, scheme) pair; ``modes=None`` uses the scenario's mode. Extra keyword
    arguments go to :func:`solve_mobile`. Returns results in (mode, scheme) order."""
    scenario = load_scenario(scenario)
    modes = [scenario.nodes.eavesdropper_mode] if modes is None else list(modes)
    if isinstance(schemes, str):
        schemes = [schemes]
    return [solve_mobile(scenario, s, mode, duration_s, **kwargs) for mode in modes for s in schemes]

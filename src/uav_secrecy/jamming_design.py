"""The joint design with a cooperative jammer: alternating optimisation of the transmit power, the transmitter's
trajectory, the jamming power and the jammer's trajectory (docs/model.md, "Cooperative jamming").

Each step is kept only if the objective (:meth:`uav_secrecy.jamming.JammingProblem.objective`) does not fall and
every constraint of both UAVs and their separation holds, so the average secrecy rate never decreases. The steps:

1. transmit power: eq. (28) on the gains scaled by the jammer's interference (:func:`uav_secrecy.power.optimal_power`);
2. transmitter trajectory: the paper's SCA step on the same scaled gains, the separation as a keep-out row
   (:func:`uav_secrecy.trajectory.fast.sca_step`);
3. jamming power: :func:`uav_secrecy.power.optimal_jamming_power`;
4. jammer trajectory: its SCA bound (:class:`uav_secrecy.jamming.JammerSurrogate`,
   :func:`uav_secrecy.trajectory.fast.jammer_sca_step`).

Schemes (:data:`uav_secrecy.vocabulary.JAMMER_SCHEMES`): ``proposed`` runs all four; ``jammer-hover`` fixes the jammer
on the fly-hover-fly path over the strongest eavesdropper at its average power (steps 1-2); ``jammer-straight`` flies
it on the straight line at constant speed with its power optimised (steps 1-3). A static jammer (``fixed_m``) runs
steps 1-3.

The start (:func:`design`): the transmitter's plan without the jammer, the jammer on its scheme's path at its
average power; ``proposed`` is never below the plan without the jammer.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .initial import fly_hover_fly
from .jamming import JammingProblem
from .power import optimal_jamming_power, optimal_power
from .trajectory import TrajectoryProblem
from .validation import ScenarioError

__all__ = ["JammingPlan", "design", "strongest_eavesdropper"]

_FEAS_TOL_M = 1e-6


@dataclass
class JammingPlan:
    """The joint design's outcome (scaled positions): both flights and powers, the rate (bps/Hz) and the history."""

    trajectory: np.ndarray
    power_w: np.ndarray
    jammer_trajectory: np.ndarray | None
    jammer_power_w: np.ndarray
    average_secrecy_rate_bps_hz: float
    iterations: int = 0
    converged: bool = False
    status: int = 0
    message: str = ""
    history: list[dict[str, Any]] = field(default_factory=list)
    start: str = ""


def strongest_eavesdropper(problem: JammingProblem, trajectory: np.ndarray, power_w: np.ndarray) -> int:
    """The eavesdropper with the largest average SNR of the transmitter's plan (``-1`` without one)."""
    ge = problem.node_gains(np.asarray(trajectory, dtype=float))[1]
    if ge.shape[1] == 0:
        return -1
    return int(np.argmax(np.mean(ge * np.asarray(power_w, dtype=float)[:, None], axis=0)))


def _transmitter_problem(problem: JammingProblem, jammer_trajectory, jammer_power_w) -> TrajectoryProblem:
    """The transmitter's problem for a fixed jammer: the gains scaled by its interference, kept out of its way."""
    w, u = problem.interference_factors(jammer_trajectory, jammer_power_w)
    return dataclasses.replace(problem.transmitter, receiver_weights=w, eavesdropper_weights=u,
                               keep_out=(np.ascontiguousarray(problem.jammer_positions(jammer_trajectory)),
                                         problem.min_separation))


def _jammer_problem(problem: JammingProblem, trajectory) -> TrajectoryProblem:
    """The jammer's flight kept out of the transmitter's way."""
    return dataclasses.replace(problem.jammer, keep_out=(np.ascontiguousarray(trajectory, dtype=float),
                                                        problem.min_separation))


def _power_step(problem: JammingProblem, trajectory, jammer_trajectory, jammer_power_w) -> np.ndarray:
    a, b = _transmitter_problem(problem, jammer_trajectory, jammer_power_w).gains(trajectory)
    tx = problem.transmitter
    return optimal_power(a, b, tx.average_power_w, tx.peak_power_w).power_w


def _jamming_power_step(problem: JammingProblem, trajectory, power_w, jammer_trajectory) -> np.ndarray:
    gr, ge = problem.node_gains(np.asarray(trajectory, dtype=float))
    hr, he = problem.node_gains(problem.jammer_positions(jammer_trajectory))
    p = np.asarray(power_w, dtype=float)[:, None]
    return optimal_jamming_power(gr * p, hr, ge * p, he, colluding=problem.transmitter.mode == "colluding",
                                 cancel=problem.cancel, average_power_w=problem.jammer_average_power_w,
                                 peak_power_w=problem.jammer_peak_power_w).power_w


def _value_key(value: Any) -> Any:
    """A hashable key of a motion table's field (arrays by dtype, shape and bytes)."""
    if isinstance(value, np.ndarray):
        return value.dtype.str, value.shape, value.tobytes()
    if dataclasses.is_dataclass(value):
        return type(value).__name__, tuple(_value_key(getattr(value, f.name)) for f in dataclasses.fields(value))
    if isinstance(value, (tuple, list)):
        return tuple(_value_key(v) for v in value)
    return value


#: the separation QPs (CVXPY problems with parameters) of the last few motion tables without an energy row, by
#: :func:`_value_key`; a problem is set and solved under the lock (its parameters are shared state)
_SEPARATION_QPS: dict = {}
_SEPARATION_LOCK = threading.RLock()


def _separation_qp(motion: TrajectoryProblem, nf: int, point: np.ndarray):
    """``(problem, X, slack, x0, A, b)``: min ``||X - x0||^2 + 1e3 sum(slack)`` over the rows of the motion table
    (an energy row's bound expanded at ``point``) with the half-spaces ``A_n . X_n <= b_n + slack_n``; ``x0``, ``A``
    and ``b`` are parameters, so a table without an energy row seen before re-solves without compiling again."""
    import cvxpy as cp

    from .trajectory.reference import motion_constraints

    key = None if motion.table.energy is not None else _value_key(motion.table)
    if key in _SEPARATION_QPS:
        return _SEPARATION_QPS[key]
    X = cp.Variable((nf, 3))
    slack = cp.Variable(nf, nonneg=True)
    x0, A, b = cp.Parameter((nf, 3)), cp.Parameter((nf, 3)), cp.Parameter(nf)
    qp = cp.Problem(cp.Minimize(cp.sum_squares(X - x0) + 1e3 * cp.sum(slack)),
                    motion_constraints(motion, X, point) + [cp.sum(cp.multiply(A, X), axis=1) <= b + slack])
    out = (qp, X, slack, x0, A, b)
    if key is not None:
        if len(_SEPARATION_QPS) >= 4:
            del _SEPARATION_QPS[next(iter(_SEPARATION_QPS))]
        _SEPARATION_QPS[key] = out
    return out


def _separate(problem: TrajectoryProblem, trajectory: np.ndarray, rounds: int = 20) -> np.ndarray | None:
    """``trajectory`` moved (nearly) the least distance so that it keeps the problem's keep-out row: sequential QPs over
    the motion table with the keep-out's inner half-spaces at the current iterate, each violation paid for by a
    penalised slack (so every QP is feasible), re-linearised until no slack is left; None if ``rounds`` do not
    suffice."""
    import cvxpy as cp

    from .motion import SlotKeepOut
    from .trajectory.feasibility import restore_feasibility

    table = problem.table
    keep = next(row for row in table.rows if isinstance(row, SlotKeepOut))
    motion = dataclasses.replace(problem, keep_out=None)
    nf = table.free_slots
    x = np.asarray(trajectory, dtype=float)
    with _SEPARATION_LOCK:
        qp, X, slack, x0, A, b = _separation_qp(motion, nf, x)
        x0.value = np.ascontiguousarray(x[:nf])
        for _ in range(rounds):
            A.value, b.value = keep.halfspaces(x[:nf])
            try:
                qp.solve(solver="CLARABEL")
            except cp.error.SolverError:
                return None
            if X.value is None:
                return None
            x = table.complete(X.value)
            if np.max(slack.value) <= 1e-9:
                out = restore_feasibility(motion, x)
                return out if problem.is_feasible(out, tol_m=_FEAS_TOL_M) else None
    return None


class _AO:
    """The alternating optimisation state: the plan, its rate and the steps' warm starts."""

    def __init__(self, problem: JammingProblem, steps: tuple[str, ...], method: str, tol: float, max_iterations: int):
        self.problem, self.steps, self.tol, self.max_iterations = problem, steps, tol, max_iterations
        if method == "fast":
            from .trajectory import fast as back_end
        elif method == "reference":
            from .trajectory import reference as back_end
        else:
            raise ScenarioError("method", f"the jamming design runs on the 'fast' or 'reference' back end, not "
                                          f"{method!r}")
        self.back_end = back_end
        self.history: list[dict[str, Any]] = []
        self.warm_jammer = None
        self.warm = None

    def feasible(self, cand, plan) -> bool:
        """``cand`` keeps every constraint; a power step's (both flights those of ``plan``, feasible) only its powers'."""
        if cand[0] is plan[0] and cand[2] is plan[2]:
            return self.problem.powers_feasible(cand[1], cand[3])
        return self.problem.is_feasible(*cand, tol_m=_FEAS_TOL_M)

    def run(self, q, p, qj, pj) -> JammingPlan:
        jp = self.problem
        plan = (q, p, qj, pj)
        value = jp.objective(*plan)
        self.history.append({"iteration": 0, "step": "start", "objective": value})
        status, converged, message = 1, False, f"iteration limit {self.max_iterations} reached"
        it = 0
        for it in range(1, self.max_iterations + 1):
            before = value
            for step in self.steps:
                cand = self._step(step, plan)
                if cand is None:
                    continue
                v = jp.objective(*cand)
                if v >= value and self.feasible(cand, plan):
                    plan, value = cand, v
                self.history.append({"iteration": it, "step": step, "objective": value})
            if value - before < self.tol:
                status, converged = 0, True
                message = f"converged after {it} iteration(s): improvement {value - before:.2e} bps/Hz"
                break
        # the power steps once more, alternately, until they stop gaining: an iteration that gained less than tol may
        # still have left the transmit power matched to the jamming before its last change
        powers = [step for step in ("power", "jamming power", "both powers") if step in self.steps]
        for _ in range(20):
            before = value
            for step in powers:
                cand = self._step(step, plan)
                if cand is None:
                    continue
                v = jp.objective(*cand)
                if v > value and self.feasible(cand, plan):
                    plan, value = cand, v
                    self.history.append({"iteration": it, "step": step, "objective": value})
            if value - before <= 1e-12:
                break
        q, p, qj, pj = plan
        return JammingPlan(q, p, qj, pj, value, it, converged, status, message, self.history)

    def _step(self, step: str, plan):
        jp = self.problem
        q, p, qj, pj = plan
        if step == "power":
            return q, _power_step(jp, q, qj, pj), qj, pj
        if step == "trajectory":
            kwargs = {"warm": self.warm} if self.back_end.__name__.endswith("fast") else {}
            res = self.back_end.sca_step(_transmitter_problem(jp, qj, pj), q, p, **kwargs)
            self.warm = getattr(res, "warm", None)
            return (res.trajectory, p, qj, pj) if res.success else None
        if step == "jamming power":
            return q, p, qj, _jamming_power_step(jp, q, p, qj)
        if step == "both powers":
            # the slots neither power opens alone (no rate without jamming, no use jamming a silent slot): the jamming
            # step as if they sent at the average power, then both power steps
            silent = p <= 0.0
            if not np.any(silent):
                return None
            trial = np.where(silent, jp.transmitter.average_power_w, p)
            pj2 = _jamming_power_step(jp, q, trial, qj)
            p2 = _power_step(jp, q, qj, pj2)
            return q, p2, qj, _jamming_power_step(jp, q, p2, qj)
        if step == "jammer trajectory":
            bound = jp.jammer_surrogate(q, p, qj, pj)
            kwargs = {"warm": self.warm_jammer} if self.back_end.__name__.endswith("fast") else {}
            res = self.back_end.jammer_sca_step(_jammer_problem(jp, q), bound, **kwargs)
            self.warm_jammer = getattr(res, "warm", None)
            return (q, p, res.trajectory, pj) if res.success else None
        raise ValueError(step)


#: the AO steps of each scheme (a static jammer has no trajectory step)
SCHEME_STEPS = {
    "proposed": ("power", "trajectory", "jamming power", "both powers", "jammer trajectory"),
    "jammer-straight": ("power", "trajectory", "jamming power", "both powers"),
    "jammer-hover": ("power", "trajectory"),
}


def design(problem: JammingProblem, scheme: str, trajectory: np.ndarray, power_w: np.ndarray, *,
           method: str = "fast", tol: float = 1e-5, max_iterations: int = 200) -> JammingPlan:
    """The joint design of ``scheme`` from the transmitter's plan without the jammer (``trajectory``, ``power_w``,
    scaled), then the alternating optimisation until an iteration gains less than ``tol`` (bps/Hz).

    The jammer starts on its scheme's path (``proposed``: fly-hover-fly over the strongest eavesdropper of the plan,
    moved out of the separation where it breaks it; ``jammer-straight``: the straight line; ``jammer-hover``: the
    fly-hover-fly path, the transmitter moved out of its way) at its average power. ``proposed`` returns the better of
    its result and the plan without the jammer (which the jammer's start path with zero power keeps), so it is never
    below that plan."""
    t0 = time.perf_counter()
    jp = problem
    q = np.asarray(trajectory, dtype=float)
    p = np.asarray(power_w, dtype=float)
    n = jp.num_slots
    steps = SCHEME_STEPS[scheme]
    if jp.static:
        if scheme != "proposed":
            raise ScenarioError("scheme", f"{scheme!r} moves the jammer; a static jammer (jammer.fixed_m) takes "
                                          "scheme 'proposed'")
        steps = tuple(s for s in steps if s != "jammer trajectory")
        qj, name = None, "static jammer"
    elif scheme == "jammer-straight":
        qj, name = jp.jammer.table.complete(jp.jammer.table.straight_line()), "straight line"
    else:
        j = strongest_eavesdropper(jp, q, p)
        hover = jp.transmitter.eavesdroppers[j] if j >= 0 else jp.transmitter.receivers.mean(axis=0)
        qj, name = fly_hover_fly(jp.jammer, hover=hover), "fly-hover-fly over the strongest eavesdropper"
    if qj is not None and jp.min_separation > 0 and np.min(jp.separations(q, qj)) < jp.min_separation:
        # the benchmarks' jammer flies its own path (the transmitter moves out of its way); else the jammer moves
        if scheme == "proposed":
            moved = _separate(_jammer_problem(jp, q), qj)
        else:
            moved = _separate(_transmitter_problem(jp, qj, np.zeros(n)), q)
        if moved is None:
            raise ScenarioError("jammer", "no start keeps the two UAVs jammer.min_separation_m apart; lower the "
                                          "separation or move the jammer's start and end")
        if scheme == "proposed":
            qj = moved
        else:
            q = moved
    pj = np.full(n, jp.jammer_average_power_w)
    starts = [("the plan without the jammer", q)]
    if scheme == "proposed":
        # a second start: the transmitter's fly-hover-fly path (the AO is blockwise: where the two UAVs press on each
        # other, a start far from the plan without the jammer may reach a better point)
        q_fhf = fly_hover_fly(jp.transmitter)
        if jp.static or np.min(jp.separations(q_fhf, qj)) >= jp.min_separation:
            starts.append(("the transmitter's fly-hover-fly path", q_fhf))
    plan = None
    for label, q_start in starts:
        run = _AO(jp, steps, method, tol, max_iterations).run(q_start, _power_step(jp, q_start, qj, pj), qj, pj)
        run.start = f"{label}; jammer: {name}"
        if plan is None or run.average_secrecy_rate_bps_hz > plan.average_secrecy_rate_bps_hz:
            plan = run
    if scheme == "proposed":
        silent = jp.objective(q, p, qj, np.zeros(n))
        if silent > plan.average_secrecy_rate_bps_hz:
            plan = JammingPlan(q, p, qj, np.zeros(n), silent, plan.iterations, plan.converged, plan.status,
                               plan.message + "; the plan without jamming is better: the jammer stays silent",
                               plan.history, plan.start)
    plan.message += f" ({time.perf_counter() - t0:.2f} s)"
    return plan

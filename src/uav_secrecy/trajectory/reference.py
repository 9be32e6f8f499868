"""Reference SCA step: the paper's convex surrogate (P2-I.7.m) / (P2-II.6.m) solved with CVXPY.

At the current point ``(q^m, z^m)`` and for a fixed power plan ``p`` the surrogate of slot ``n`` is

* legitimate part, eq. (33): the first-order expansion of ``log2(1 + sum_k c_n / zeta_k)`` in
  ``zeta_k`` (a convex function of ``zeta``, so the expansion is a global under-estimator), with
  ``zeta_k >= l_k(q, z)``, the channel model's path loss ``rho / g_k`` (``d^alpha`` for the paper's
  free-space law; convex, written by the model as a CVXPY expression of the distance,
  :meth:`uav_secrecy.channels.ChannelModel.dcp_path_loss`; the bound decreases in ``zeta_k`` so the
  constraint is tight at the optimum); ``c_n = rho p_n``;
* eavesdropping part, eq. (34): ``eta_j <= E_lb_j``, the tangent plane of the convex path loss ``l_j`` at
  the current point (from the model's gradient), so
  ``-log2(1 + c_n / eta_j) >= ... `` is written as ``-logistic(log c_n - log E_lb_j) / ln 2``
  (Type-I, epigraph ``r[n]`` over all ``j``) or ``-log_sum_exp([0, log c_n - log E_lb_j]) / ln 2``
  (Type-II).

Each slot's surrogate is a global lower bound of its ``R-bar`` that is tight at the current point.
Slots with ``p_n = 0`` or a non-positive current ``R-bar`` contribute the constant 0, which is a tight
lower bound of ``[R-bar]^+`` there; hence the surrogate value at the current point equals the true
objective, and the true objective never decreases from one step to the next (up to solver accuracy).

Example
-------
>>> from uav_secrecy import load_scenario
>>> from uav_secrecy.trajectory import TrajectoryProblem
>>> from uav_secrecy.initial import fly_hover_fly
>>> from uav_secrecy.power import optimal_power
>>> prob = TrajectoryProblem.from_scenario(load_scenario("paper").with_overrides({"mission.duration_s": 41}))
>>> q0 = fly_hover_fly(prob)
>>> p = optimal_power(*prob.gains(q0), prob.average_power_w, prob.peak_power_w).power_w
>>> step = sca_step(prob, q0, p)
>>> step.success and prob.objective(step.trajectory, p) >= prob.objective(q0, p)
True
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from ..motion import EnergyBudget, MoveLinear, MoveNorm, SlotFixed, SlotKeepOut, SlotLinear
from ..propulsion import induced_ratio
from ..validation import ScenarioError
from . import SCAStep, TrajectoryProblem
from .fast import check_channel
from .fast_layout import FORMS
from .feasibility import restore_feasibility

__all__ = ["Linearisation", "check_problem", "jammer_sca_step", "linearise", "sca_step", "surrogate_slot_values",
           "surrogate_value"]


def check_problem(problem: TrajectoryProblem) -> None:
    """The back end's capability check: the path loss must be convex over the mission and a CVXPY expression of
    the distance (:meth:`uav_secrecy.channels.ChannelModel.dcp_path_loss`); one-line :class:`ScenarioError`
    otherwise."""
    check_channel(problem, "reference")
    problem.table.require("reference back end", FORMS)
    if problem.channel.dcp_path_loss(cp.Constant(1.0)) is None:
        raise ScenarioError("method", f"the reference back end writes the path loss as a CVXPY function of the "
                                      f"distance, which the {problem.channel.name} channel is not; use method 'fast'")

_LN2 = math.log(2.0)
_CLARABEL_RETRIES = [{"max_step_fraction": 0.9}, {"max_step_fraction": 0.7, "equilibrate_enable": False},
                     # the energy budget's climb term is degenerate on level moves: more accurate linear solves help
                     {"iterative_refinement_reltol": 1e-14, "iterative_refinement_max_iter": 50},
                     {"equilibrate_enable": False}]


@dataclass
class Linearisation:
    """Constants of the surrogate at the current point, for the active slots ``idx``.

    ``legit_const - sum_k legit_coef[:, k] * zeta_k`` is eq. (33) (bps/Hz);
    ``E_lb_j = eve_grad[:, j] . (q, z) + eve_const[:, j]`` is eq. (34) (scaled length^alpha).
    """

    idx: np.ndarray          # (A,) active slot indices
    log_c: np.ndarray        # (A,) log(rho p_n)
    legit_const: np.ndarray  # (A,)
    legit_coef: np.ndarray   # (A, K), >= 0
    eve_grad: np.ndarray     # (A, J, 3)
    eve_const: np.ndarray    # (A, J)


def linearise(problem: TrajectoryProblem, point: np.ndarray, power_w: np.ndarray) -> Linearisation:
    """Build eqs. (33)-(34) at ``point`` (scaled ``(N, 3)``) for the power plan ``power_w``."""
    point = np.asarray(point, dtype=float)
    p = np.asarray(power_w, dtype=float)
    a, b = problem.gains(point)
    rbar = (np.log1p(a * p) - np.log1p(b * p)) / _LN2
    idx = np.nonzero((p > 0) & (rbar > 0))[0]
    model = problem.channel
    pt = point[idx]
    c = model.rho * p[idx]
    # legitimate: zeta_k^m = l_k = rho / g_k at the (worst-case) receiver positions
    zeta_m = model.rho / model.gain(pt, problem.receivers, problem.receiver_offsets)  # (A, K)
    # a jammer's interference factors scale each node's SNR (1 without one)
    w = 1.0 if problem.receiver_weights is None else problem.receiver_weights[idx]
    u = 1.0 if problem.eavesdropper_weights is None else problem.eavesdropper_weights[idx]
    cw = c[:, None] * w
    s_m = (cw / zeta_m).sum(axis=1)
    coef = cw / zeta_m ** 2 / (_LN2 * (1.0 + s_m[:, None]))
    legit_const = np.log1p(s_m) / _LN2 + (coef * zeta_m).sum(axis=1)
    # eavesdroppers: tangent plane of the convex path loss l_j (of the worst-case distance with uncertainty
    # offsets: grad_q s_eff = 2 (h_eff / h) (q - w); a subgradient where the UAV is over the disk or the node)
    diff = pt[:, None, :2] - problem.eavesdroppers[None, :, :]              # (A, J, 2)
    s_eff = model.horizontal_sq(pt, problem.eavesdroppers, problem.eavesdropper_offsets)
    pl, slope, _, slope_z, _, _ = (np.broadcast_to(v, s_eff.shape) for v in
                                   model.path_loss_terms(s_eff, pt[:, None, 2]))
    factor = np.where(s_eff > 0, slope, 0.0)
    if problem.eavesdropper_offsets is not None:
        h = np.hypot(diff[..., 0], diff[..., 1])
        he = np.maximum(h + problem.eavesdropper_offsets, 0.0)
        factor = factor * np.divide(he, h, out=np.zeros_like(h), where=h > 0)
    grad = np.concatenate([factor[..., None] * diff, slope_z[..., None]], axis=-1)   # (A, J, 3)
    const = pl - (grad * pt[:, None, :]).sum(axis=-1)
    # the eavesdroppers' factor u_j as the tangent plane over u_j: log(1 + c u_j / E_j) = log(1 + c / (E_j / u_j))
    return Linearisation(idx, np.log(c), legit_const, coef, grad / np.asarray(u)[..., None] if np.ndim(u) else grad,
                         const / u)


def surrogate_slot_values(problem: TrajectoryProblem, point: np.ndarray, power_w: np.ndarray,
                          trajectory: np.ndarray, lin: Linearisation | None = None) -> np.ndarray:
    """Per-slot surrogate (bps/Hz, ``(N,)``) at ``trajectory`` with the expansion taken at ``point``.

    A global lower bound of the per-slot secrecy rate ``[R-bar]^+``, equal to it at ``point``;
    ``-inf`` where a tangent plane ``E_lb`` is not positive.
    """
    lin = linearise(problem, point, power_w) if lin is None else lin
    x = np.asarray(trajectory, dtype=float)[lin.idx]
    out = np.zeros(problem.num_slots)
    if lin.idx.size == 0:
        return out
    model = problem.channel
    zeta = model.rho / model.gain(x, problem.receivers, problem.receiver_offsets)
    legit = lin.legit_const - (lin.legit_coef * zeta).sum(axis=1)
    if problem.eavesdroppers.shape[0] == 0:
        out[lin.idx] = legit
        return out
    e_lb = (lin.eve_grad * x[:, None, :]).sum(axis=-1) + lin.eve_const      # (A, J)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = lin.log_c[:, None] - np.log(np.where(e_lb > 0, e_lb, np.nan))
        if problem.mode == "non-colluding":
            eve = np.logaddexp(0.0, t).max(axis=1) / _LN2
        else:
            eve = np.logaddexp.reduce(np.column_stack([np.zeros(len(t)), t]), axis=1) / _LN2
    val = legit - eve
    val[~np.all(e_lb > 0, axis=1)] = -np.inf
    out[lin.idx] = val
    return out


def surrogate_value(problem: TrajectoryProblem, point: np.ndarray, power_w: np.ndarray,
                    trajectory: np.ndarray) -> float:
    """Average surrogate (bps/Hz) at ``trajectory``, expanded at ``point``; ``<= problem.objective``."""
    return float(np.mean(surrogate_slot_values(problem, point, power_w, trajectory)))


def motion_constraints(problem: TrajectoryProblem, X, point: np.ndarray) -> list:
    """The rows of the problem's motion table (:mod:`uav_secrecy.motion`) on the CVXPY variable ``X`` (the free slots),
    the energy budget as its SCA upper bound expanded at ``point`` (``(N, 3)`` scaled; ``docs/model.md``). A slot row
    on fixed coordinates only is a constant (the data satisfy it) and is left out."""
    table = problem.table
    table.require("reference back end", FORMS)
    path = cp.vstack([table.start[None, :], X, table.end[None, :]])
    steps = path[1:, :] - path[:-1, :]
    fixed = {c for row in table.of("slot-fixed") if row.which == "free" for c in row.coords}
    cons = []
    for row in table.rows:
        if isinstance(row, MoveNorm):
            cons.append(cp.norm(steps[:, list(row.coords)], 2, axis=1) <= row.limit)
        elif isinstance(row, MoveLinear):
            cons.append(steps @ row.coef <= row.limit)
        elif isinstance(row, SlotLinear):
            if not set(np.flatnonzero(row.coef)) <= fixed:
                cons.append(X @ row.coef <= row.limit)   # the endpoint form's last slot is the end: a constant
        elif isinstance(row, SlotFixed):
            if row.which == "free":
                cons.append(X[:, list(row.coords)] == np.asarray(row.values)[None, :])
        elif isinstance(row, EnergyBudget):
            cons.extend(_energy_bound(row, steps, np.diff(table.path(point[:table.free_slots]), axis=0)))
        elif isinstance(row, SlotKeepOut):   # its inner half-space at the current point (motion.SlotKeepOut)
            A, b = row.halfspaces(point[:table.free_slots])
            cons.append(cp.sum(cp.multiply(A, X), axis=1) <= b)
        else:
            raise ScenarioError(row.key, f"the reference back end has no CVXPY form of the {type(row).__name__} row")
    return cons


def _energy_bound(row: EnergyBudget, steps, current: np.ndarray) -> list:
    """The energy budget's SCA bound (:func:`uav_secrecy.propulsion.surrogate_move_energy_j`) as DCP constraints:
    Zeng et al.'s slack ``y_i`` with ``y_i^-2 - 2 y_c y_i <= l_i - y_c^2`` (``l_i`` the tangent of ``v^2 / v0^2``), the
    speeds as variables ``s_i >= v_i / v_s`` (``v_s`` the current top speed: Clarabel's power cones stay well scaled),
    the whole in units of the budget."""
    m, t, L = row.model, row.slot_s, row.unit_m
    moves = L * steps
    cur = L * current
    nm = cur.shape[0]
    vs = max(float(np.max(np.hypot(cur[:, 0], cur[:, 1]))) / t, 1.0)
    s = cp.Variable(nm, name="speed")
    cons = [s >= cp.norm(moves[:, :2], 2, axis=1) / (t * vs)]
    energy = t * (m.blade_profile_power_w * (nm + 3.0 * vs ** 2 * cp.sum_squares(s) / m.tip_speed_mps ** 2)
                  + m.parasite_coefficient * vs ** 3 * cp.sum(cp.power(s, 3))) + m.weight_n * cp.sum(cp.pos(moves[:, 2]))
    if m.induced_power_w > 0:
        scale = 1.0 / (t * m.mean_induced_velocity_mps) ** 2
        yc = induced_ratio(np.sum(cur[:, :2] ** 2, axis=1) * scale)
        ell = (2.0 * cp.sum(cp.multiply(cur[:, :2], moves[:, :2]), axis=1) - np.sum(cur[:, :2] ** 2, axis=1)) * scale
        y = cp.Variable(nm, name="induced")
        cons.append(cp.square(cp.inv_pos(y)) - 2.0 * cp.multiply(yc, y) <= ell - yc ** 2)
        energy = energy + t * m.induced_power_w * cp.sum(y)
    return [energy / row.budget_j <= 1.0] + cons


def _build(problem: TrajectoryProblem, lin: Linearisation, point: np.ndarray):
    n = problem.num_slots
    model = problem.channel
    table = problem.table
    X = cp.Variable((table.free_slots, 3), name="trajectory")
    cons = motion_constraints(problem, X, point)
    X_all = cp.vstack([X, table.end[None, :]]) if table.at_end else X

    A = lin.idx.size
    if A == 0:
        return cp.Problem(cp.Maximize(0), cons), X
    Xa = X_all[lin.idx, :]
    legit = lin.legit_const
    offsets = problem.receiver_offsets
    for k, w in enumerate(problem.receivers):
        W = np.tile(np.array([w[0], w[1], 0.0]), (A, 1))
        zeta = cp.Variable(A, name=f"zeta_{k}")  # eq. (P23_1): zeta_k >= l_k(q, z), the path loss
        if offsets is not None and offsets[k] > 0:
            # worst case over the receiver's disk: the distance ((||q - w_k|| + r_k)^2 + z^2)^(1/2), convex
            t = cp.Variable(A, name=f"far_{k}")
            cons.append(t >= cp.norm(Xa[:, :2] - W[:, :2], 2, axis=1) + offsets[k])
            dist = cp.norm(cp.hstack([cp.reshape(t, (A, 1), order="C"), Xa[:, 2:3]]), 2, axis=1)
        else:
            dist = cp.norm(Xa - W, 2, axis=1)
        cons.append(zeta >= model.dcp_path_loss(dist))
        legit = legit - cp.multiply(lin.legit_coef[:, k], zeta)
    J = problem.eavesdroppers.shape[0]
    if J == 0:
        objective = cp.sum(legit) / n
    else:
        eve_terms = []
        for j in range(J):
            e_lb = cp.sum(cp.multiply(lin.eve_grad[:, j, :], Xa), axis=1) + lin.eve_const[:, j]
            eve_terms.append(lin.log_c - cp.log(e_lb))
        if problem.mode == "non-colluding":
            r = cp.Variable(A, name="rate")
            for t in eve_terms:
                cons.append(r <= legit - cp.logistic(t) / _LN2)
            objective = cp.sum(r) / n
        else:
            stacked = cp.vstack([np.zeros(A)] + eve_terms)   # (J+1, A)
            objective = cp.sum(legit - cp.log_sum_exp(stacked, axis=0) / _LN2) / n
    return cp.Problem(cp.Maximize(objective), cons), X


def sca_step(problem: TrajectoryProblem, trajectory: np.ndarray, power_w: np.ndarray, *,
             solver: str = "CLARABEL", **solver_options) -> SCAStep:
    """One SCA step of the trajectory subproblem (P2-I.4)/(P2-II.4).

    Parameters
    ----------
    problem : TrajectoryProblem (scaled units).
    trajectory : ``(N, 3)`` scaled current point (slots 1..N), feasible.
    power_w : ``(N,)`` transmit power (W), fixed in this step.
    solver : CVXPY solver name (default Clarabel); extra keyword arguments go to ``Problem.solve``.

    Output
    ------
    SCAStep
        The surrogate's maximiser, cleaned of solver-level constraint violations by
        :func:`uav_secrecy.trajectory.feasibility.restore_feasibility` (altitude set exactly in the 2D scheme), and
        the surrogate value there (bps/Hz, a lower bound of the true objective). On solver failure or a
        non-finite result: ``success=False`` and the input trajectory.
    """
    t0 = time.perf_counter()
    check_problem(problem)
    point = np.asarray(trajectory, dtype=float)
    lin = linearise(problem, point, power_w)
    if lin.idx.size == 0:
        return SCAStep(point.copy(), 0.0, True, "no slot with positive power and rate: nothing to optimise",
                       time.perf_counter() - t0)
    prob, X = _build(problem, lin, point)
    # Clarabel occasionally stalls ("InsufficientProgress") on badly scaled power-cone instances; a
    # shorter interior-point step fixes that, so retry with a few conservative settings.
    attempts = [dict(solver_options)]
    if solver.upper() == "CLARABEL" and not solver_options:
        attempts += _CLARABEL_RETRIES
    failure = ""
    for opts in attempts:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                prob.solve(solver=solver, **opts)
        except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
            failure = f"{solver} failed: {exc}"
            continue
        if prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and X.value is not None:
            break
        failure = f"{solver} returned status '{prob.status}'"
    else:
        return SCAStep(point.copy(), float("nan"), False, failure, time.perf_counter() - t0)
    status = prob.status
    elapsed = time.perf_counter() - t0
    new = problem.complete(np.array(X.value, dtype=float))
    if not np.all(np.isfinite(new)):
        return SCAStep(point.copy(), float("nan"), False, f"{solver} returned a non-finite trajectory", elapsed)
    # the interior-point solution may violate a constraint by ~1e-8 (scaled); clean that up exactly
    new = restore_feasibility(problem, new)
    value = surrogate_value(problem, point, power_w, new)
    if not math.isfinite(value):
        return SCAStep(point.copy(), float("nan"), False, "surrogate is not finite at the solver's point", elapsed)
    return SCAStep(new, value, True, f"{solver}: {status}", elapsed)


def jammer_sca_step(jammer: TrajectoryProblem, bound, *, solver: str = "CLARABEL") -> SCAStep:
    """The jammer's SCA step (docs/model.md, "Cooperative jamming", step 4) in CVXPY: the bound ``bound``
    (:class:`uav_secrecy.jamming.JammerSurrogate`) maximised over the jammer's motion table (the separation as its
    inner half-spaces), each path loss ``l_j`` an epigraph variable ``>=`` the model's CVXPY path loss (the bound
    decreases in ``l_j``). The independent check of :func:`uav_secrecy.trajectory.fast.jammer_sca_step`.

    Output
    ------
    SCAStep
        The maximiser (cleaned of solver-level violations by
        :func:`~uav_secrecy.trajectory.feasibility.restore_feasibility`) and the bound there (bps/Hz); on solver
        failure the current point with ``success=False``.
    """
    t0 = time.perf_counter()
    check_problem(jammer)
    point = np.asarray(bound.centre, dtype=float)
    n = point.shape[0]
    idx = np.flatnonzero(bound.active)
    if idx.size == 0:
        return SCAStep(point.copy(), 0.0, True, "no active slot: nothing to optimise", time.perf_counter() - t0)
    table = jammer.table
    X = cp.Variable((table.free_slots, 3), name="jammer")
    cons = motion_constraints(jammer, X, point)
    Xa = (cp.vstack([X, table.end[None, :]]) if table.at_end else X)[idx, :]
    A = idx.size
    model = jammer.channel
    losses = []
    for w in jammer.eavesdroppers:
        ell = cp.Variable(A)
        cons.append(ell >= model.dcp_path_loss(cp.norm(Xa - np.tile([w[0], w[1], 0.0], (A, 1)), 2, axis=1)))
        losses.append(ell)
    if bound.colluding:
        value = bound.eave_const[idx] - sum(cp.multiply(bound.eave_coef[idx, j], ell) for j, ell in enumerate(losses))
    else:
        value = cp.Variable(A, name="eavesdroppers")
        cons += [value <= bound.eave_const[idx, j] - cp.multiply(bound.eave_coef[idx, j], ell)
                 for j, ell in enumerate(losses)]
    if bound.cancel:
        value = value + bound.legit_const[idx]
    else:
        inner = bound.legit_const[idx]
        for k in range(jammer.receivers.shape[0]):
            plane = bound.plane_value[idx, k] + cp.sum(cp.multiply(bound.plane_grad[idx, k, :], Xa - point[idx]), axis=1)
            inner = inner - cp.multiply(bound.legit_num[idx, k], cp.inv_pos(plane))
        value = value + cp.log(inner)
    prob = cp.Problem(cp.Maximize(cp.sum(value) / (n * _LN2)), cons)
    for opts in [{}] + _CLARABEL_RETRIES:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                prob.solve(solver=solver, **opts)
        except cp.error.SolverError:
            continue
        if prob.status in ("optimal", "optimal_inaccurate") and X.value is not None and np.all(np.isfinite(X.value)):
            new = restore_feasibility(jammer, table.complete(X.value))
            return SCAStep(new, bound.value(new) / (n * _LN2), True, f"{solver}: {prob.status}",
                           time.perf_counter() - t0)
    return SCAStep(point.copy(), bound.value(point) / (n * _LN2), False, f"{solver}: {prob.status}",
                   time.perf_counter() - t0)

"""Fast SCA back end: a banded primal-dual interior-point method compiled with numba.

It maximises exactly the surrogate of :mod:`uav_secrecy.trajectory.reference` (P2-I.7.m for Type-I /
non-colluding, P2-II.6.m for Type-II / colluding eavesdroppers) at the current point, under the speed,
climb/descent and altitude limits (eqs. (13)-(14)) or at a fixed altitude (2D scheme), and plugs into
the method registry with the common signature ``sca_step(problem, trajectory, power_w) -> SCAStep``.

Formulation
-----------
The auxiliary variables of the paper are eliminated: ``zeta_k = D_k^(alpha/2)`` (the legitimate bound
decreases in ``zeta_k``) and ``eta_j = E_lb_j`` (the eavesdropping term increases in ``eta_j``), leaving
per slot the concave function ``A0 - sum_k c_k D_k^(alpha/2) - phi(E_lb)`` with
``phi = log(1 + a / min_j E_lb_j)`` (Type I, written with one epigraph variable ``e <= E_lb_j``) or
``phi = log(1 + sum_j a / E_lb_j)`` (Type II, convex in the affine ``E_lb``). Per slot the variables are
``(x, y, z, e)``; the speed and climb limits couple only neighbouring slots, so with this interleaving the
reduced Newton (KKT) matrix is block tridiagonal with 4x4 blocks (half-bandwidth 5). Each iteration
assembles it and factors it by a block-tridiagonal Cholesky in O(N) (numba kernels in
:mod:`.fast_kernels`); nothing of size N^2 is ever formed. The rows come from the problem's motion table
(:func:`.fast_layout.layout`, the capability check). The propulsion-energy budget couples every slot: its SCA bound
(:func:`uav_secrecy.propulsion.surrogate_move_energy_j`) is one row whose per-move Hessians stay in the band, the climbing
term ``W max(dz, 0)`` takes a slack per move (eliminated from the banded system), and its rank-one barrier term is a
border of the banded system (Sherman-Morrison, :func:`.fast_ipm._direction`). In the endpoint form the IPM runs on the
free slots; the last slot is the end point.

Algorithm
---------
* Strictly feasible start: the current point is typically on the boundary (the fly-hover-fly start and
  every SCA iterate fly at full speed), so the method starts from ``(1 - theta) x^m + theta x_int`` with
  ``x_int`` a strictly feasible trajectory (straight line at constant speed; altitude in the middle of the
  reachable band of a slightly tightened problem) and the first ``theta`` in ``0.1, 0.03, ...`` keeping
  every tangent plane positive. A direction without interior (``(N+1) V`` equal to the straight distance,
  zero climb and descent limits, ...) is frozen at the current values.
* Feasible primal-dual interior-point iterations with Mehrotra's predictor-corrector (one factorisation,
  two solves per iteration), the exact fraction-to-boundary step (roots of the quadratic speed rows) and a
  primal-dual residual backtracking safeguard; every iterate is strictly feasible. Stops when the duality
  gap is below ``TOL_GAP`` nats per active slot and the dual residual below ``TOL_DUAL``.
* Warm start across SCA/AO iterations: the step returns its multipliers and strictly feasible reference
  trajectory in ``SCAStep.warm``; called again with ``warm=`` from the trajectory it returned (the AO loop
  does this), the previous multipliers seed the new solve.
* Safeguards: the result is re-checked against eqs. (13)-(14) and its surrogate compared with the current
  point's; if it is not feasible to 1e-9 (scaled) or not better, the current point is returned, so the
  surrogate (and hence the true objective) never decreases.

Example
-------
>>> from uav_secrecy import load_scenario
>>> from uav_secrecy.trajectory import TrajectoryProblem
>>> from uav_secrecy.initial import fly_hover_fly
>>> from uav_secrecy.power import optimal_power
>>> prob = TrajectoryProblem.from_scenario(load_scenario("paper"))
>>> q0 = fly_hover_fly(prob)
>>> p = optimal_power(*prob.gains(q0), prob.average_power_w, prob.peak_power_w).power_w
>>> step = sca_step(prob, q0, p)
>>> step.success and prob.objective(step.trajectory, p) >= prob.objective(q0, p)
True
"""

from __future__ import annotations

import math
import time

import numpy as np

from dataclasses import dataclass

from ..aot import kernels
from ..channels.free_space import FreeSpace
from ..gains import RECEIVER_SMOOTHING
from ..propulsion import induced_ratio
from ..validation import ScenarioError
from . import SCAStep, TrajectoryProblem
from .fast_layout import F_ENERGY, F_HALF, layout

# the compiled kernels (ahead-of-time copies when built, else numba's: numba is then imported on first use)
_ipm = kernels("uav_secrecy.trajectory.fast_ipm")
_k = kernels("uav_secrecy.trajectory.fast_kernels")

__all__ = ["FastWarmStart", "jammer_sca_step", "sca_step", "surrogate_value", "warmup", "TOL_GAP", "TOL_DUAL"]

_LN2 = math.log(2.0)

#: Stopping tolerance on the duality gap, in nats per slot (summed over slots internally).
TOL_GAP = 1e-8
#: Stopping tolerance on the largest dual-residual entry (nats per scaled length unit).
TOL_DUAL = 1e-8
#: Feasibility margin of the returned trajectory (scaled units).
FEAS_TOL = 1e-9
_THETAS = (0.1, 0.03, 0.01, 3e-3, 1e-3, 1e-4, 1e-5, 1e-6, 0.3, 1.0)
_MAXIT = 200
_TRACE = np.zeros((4, 0))  # debugging hook: (step, gap, sigma, tries) per IPM iteration
_NO_LAM = np.zeros(0)
_NO_EG = np.zeros((0, 3))
_WSCALE = 0.1
_THETA_WARM = 0.03
_THETA_ENERGY = (0.3, 0.1)   # first blend toward the interior with an energy budget: cold, warm
_THETAS_KEEP_OUT = (1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12)


@dataclass(frozen=True, eq=False)
class FastWarmStart:
    """What a step hands to the next one (``SCAStep.warm``): the problem and trajectory it returned, its
    multipliers, and the problem's strictly feasible reference trajectory with its flags (optimise xy, z)."""

    problem: TrajectoryProblem
    trajectory: np.ndarray
    multipliers: np.ndarray
    interior: tuple[np.ndarray, bool, bool]


def node_rows(problem: TrajectoryProblem) -> tuple[np.ndarray, np.ndarray]:
    """The kernels' node rows ``(x, y, offset, eps2)`` (:mod:`.fast_kernels`): ``eps2`` is the squared
    smoothing length of an exactly known receiver under a law with a kink over the node."""
    wr, we = problem.node_rows()
    eps2 = 0.0 if problem.channel.smooth_at_axis else RECEIVER_SMOOTHING * RECEIVER_SMOOTHING
    wr = np.ascontiguousarray(np.column_stack([wr, np.where(wr[:, 2] == 0.0, eps2, 0.0)]))
    we = np.ascontiguousarray(np.column_stack([we, np.zeros(we.shape[0])]))
    return wr, we


def check_problem(problem: TrajectoryProblem) -> None:
    """The back end's capability check (:func:`uav_secrecy.mobile.check_method`): :func:`check_channel`."""
    check_channel(problem, "fast")


def check_channel(problem: TrajectoryProblem, back_end: str) -> None:
    """Raise a one-line :class:`ScenarioError` if the SCA surrogates are not lower bounds for this channel
    (its path loss is not convex over the mission's region)."""
    sigma = problem.path_loss_negative_curvature
    if sigma > 0.0:
        desc = problem.channel.describe()
        what = ", ".join(f"{k} = {v}" for k, v in desc.items() if k != "channel_model")
        raise ScenarioError("channel", f"the {desc['channel_model']} path loss ({what}) is not convex over this "
                                       f"mission's region (negative curvature {sigma:.3g}), so the {back_end} back "
                                       "end's SCA surrogate is not a lower bound; use a smaller path-loss exponent")


class _Data:
    """Surrogate data at the current point (numba-friendly arrays)."""

    __slots__ = ("Xc", "act", "apw", "lc", "A0", "Ec", "G", "Wr", "law", "nc", "emode", "nact", "pnum", "rconst")

    def __init__(self, problem: TrajectoryProblem, Xc: np.ndarray, p: np.ndarray):
        N = Xc.shape[0]
        K = problem.receivers.shape[0]
        J = problem.eavesdroppers.shape[0]
        self.Xc = Xc
        self.Wr, We = node_rows(problem)  # (x, y, worst-case offset, smoothing) per node
        self.nc = problem.mode == "non-colluding"
        self.law = problem.channel.law()
        self.act = np.zeros(N, dtype=np.bool_)
        self.apw = np.zeros(N)
        self.lc = np.zeros((N, K))
        self.A0 = np.zeros(N)
        self.Ec = np.zeros((N, J))
        self.G = np.zeros((N, J, 3))
        wr = np.ones((N, K)) if problem.receiver_weights is None else \
            np.ascontiguousarray(problem.receiver_weights, dtype=float)
        we = np.ones((N, J)) if problem.eavesdropper_weights is None else \
            np.ascontiguousarray(problem.eavesdropper_weights, dtype=float)
        self.nact = _k.linearise(Xc, p, self.law, self.Wr, We, self.nc, self.act, self.apw, self.lc, self.A0,
                                 self.Ec, self.G, wr, we)
        self.emode = 0 if J == 0 else (1 if (self.nc and J >= 2) else 2)
        self.pnum = np.zeros((N, 0))
        self.rconst = np.zeros((N, 0))

    def value(self, X: np.ndarray) -> float:
        """Average surrogate (bps/Hz) at ``X``."""
        s = _k.surrogate_sum(X, self.Xc, self.act, self.apw, self.lc, self.A0, self.Ec, self.G, self.Wr,
                             self.law, self.nc, self.emode, self.pnum, self.rconst)
        return s / (self.Xc.shape[0] * _LN2)

    @property
    def epigraph_rows(self) -> int:
        """Epigraph rows per slot: one per eavesdropper's plane (emode 1) or per node (a jammer's, emodes 4-5)."""
        return self.Ec.shape[1] if self.emode == 1 else (self.Wr.shape[0] if self.emode >= 4 else self.Ec.shape[1])


class _JammerData(_Data):
    """A jammer's trajectory step (:func:`jammer_sca_step`): the kernels' arrays from the problem layer's bound
    (:class:`uav_secrecy.jamming.JammerSurrogate`). The nodes are the eavesdroppers (their terms ``-c l``, or the
    node rows of the non-colluding minimum), the planes the receivers' shifted tangent planes when they suffer the
    jamming (emodes 0, 3: colluding; 4, 5: non-colluding; 3, 5 with the receivers' term)."""

    def __init__(self, problem: TrajectoryProblem, bound):  # noqa: D107 (no super().__init__: other data)
        N = bound.centre.shape[0]
        self.Xc = np.ascontiguousarray(bound.centre, dtype=float)
        wr, we = node_rows(problem)
        eps2 = 0.0 if problem.channel.smooth_at_axis else RECEIVER_SMOOTHING * RECEIVER_SMOOTHING
        self.Wr = np.ascontiguousarray(np.column_stack([we[:, :3], np.full(we.shape[0], eps2)]))
        self.nc = not bound.colluding
        self.law = problem.channel.law()
        self.act = np.ascontiguousarray(bound.active, dtype=np.bool_)
        self.lc = np.ascontiguousarray(bound.eave_coef, dtype=float)
        legit_constant = np.asarray(bound.legit_const, dtype=float) if bound.cancel else np.zeros(N)
        if bound.colluding:
            self.A0 = np.ascontiguousarray(bound.eave_const + legit_constant)
            self.rconst = np.zeros((N, 0))
        else:
            self.A0 = np.ascontiguousarray(legit_constant)
            self.rconst = np.ascontiguousarray(bound.eave_const, dtype=float)
        if bound.cancel:
            self.apw = np.zeros(N)
            self.Ec = np.zeros((N, 0))
            self.G = np.zeros((N, 0, 3))
            self.pnum = np.zeros((N, 0))
        else:
            self.apw = np.ascontiguousarray(bound.legit_const, dtype=float)
            self.Ec = np.ascontiguousarray(bound.plane_value, dtype=float)
            self.G = np.ascontiguousarray(bound.plane_grad, dtype=float)
            self.pnum = np.ascontiguousarray(bound.legit_num, dtype=float)
        if self.Wr.shape[0] == 0:     # no eavesdropper: the receivers' term alone
            self.emode = 0 if bound.cancel else 3
        elif bound.colluding:
            self.emode = 0 if bound.cancel else 3
        else:
            self.emode = 4 if bound.cancel else 5
        self.nact = int(np.count_nonzero(self.act))


def surrogate_value(problem: TrajectoryProblem, point: np.ndarray, power_w: np.ndarray,
                    trajectory: np.ndarray) -> float:
    """Average surrogate (bps/Hz) at ``trajectory`` expanded at ``point`` (same as the reference's)."""
    Xc = np.ascontiguousarray(np.asarray(point, dtype=float)[:, :3])
    d = _Data(problem, Xc, np.ascontiguousarray(power_w, dtype=float))
    return d.value(np.ascontiguousarray(np.asarray(trajectory, dtype=float)[:, :3]))


def _interior(problem: TrajectoryProblem):
    """Strictly feasible reference for the free slots ``(nf, 3)`` and flags (optimise xy, optimise z): the least-energy
    flight horizontally (the straight line at constant speed without an energy row), and the midpoint of the reachable
    altitude band of a slightly tightened problem (all from :attr:`TrajectoryProblem.table`)."""
    table = problem.table
    nf, moves = table.free_slots, table.num_moves
    s, e = table.start, table.end
    Xi = table.least_energy()
    dist = math.hypot(e[0] - s[0], e[1] - s[1])
    opt_xy = dist / moves < table.max_step * (1.0 - 1e-7)
    vu, vd, zlo, zhi, fixed = table.axis_limits(2)
    if fixed is not None:
        return Xi, opt_xy, False
    n = np.arange(1, nf + 1, dtype=float)
    opt_z = False
    Xi[:, 2] = np.clip(Xi[:, 2], zlo, zhi)
    # Midpoint of the reachable altitude band of a *shrunken* problem (rates (1-eps) V, window shrunk by
    # eps): feasible for the shrunken problem, hence strictly feasible for the original one.
    for eps in (0.3, 0.1, 0.03, 0.01, 1e-3, 1e-4, 1e-5):
        su, sd = vu * (1 - eps), vd * (1 - eps)
        half = 0.5 * eps * (zhi - zlo)
        lo = np.maximum.reduce([np.full(nf, zlo + half), s[2] - n * sd, e[2] - (moves - n) * su])
        hi = np.minimum.reduce([np.full(nf, zhi - half), s[2] + n * su, e[2] + (moves - n) * sd])
        if not np.all(hi >= lo):
            continue
        z = 0.5 * (lo + hi)
        dz = np.diff(np.concatenate([[s[2]], z, [e[2]]]))
        if np.all(dz < vu) and np.all(-dz < vd) and np.all(z > zlo) and np.all(z < zhi):
            Xi[:, 2] = z
            opt_z = True
            break
    return Xi, opt_xy, opt_z


def _energy_data(problem: TrajectoryProblem, lay: np.ndarray, cf: np.ndarray, free: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The coefficients and the energy block's expansion point at the current free slots ``free``: per
    move the horizontal move (m) and the induced ratio y_c ``(moves, 3)``, with the block's constant (the climbing
    energy when there are no climb slacks) set in a copy of ``cf``; ``cf`` and an empty array without an energy row."""
    energy = problem.table.energy
    if energy is None:
        return cf, _NO_EG
    moves = np.diff(problem.table.path(free), axis=0) * energy.unit_m
    t, v0 = energy.slot_s, energy.model.mean_induced_velocity_mps
    eg = np.empty((moves.shape[0], 3))
    eg[:, :2] = moves[:, :2]
    eg[:, 2] = induced_ratio(np.sum(moves[:, :2] ** 2, axis=1) / (t * v0) ** 2)
    b = int(np.nonzero(lay[:, 0] == F_ENERGY)[0][0])
    cf = cf.copy()
    if lay[b, 2] == 1:
        cf[lay[b, 3] + 9] = energy.model.weight_n * float(np.sum(np.maximum(moves[:, 2], 0.0)))
    return cf, eg


def _climb_slacks(lay, cf, X0, Xc, d, start, end, eg, on, fbuf, ddbuf, etbuf, extra) -> np.ndarray:
    """Strictly feasible climb slacks at ``X0``: ``max(dz_i, 0)`` plus a margin that keeps a quarter of the energy
    row's slack (empty without slacks)."""
    b = np.nonzero(lay[:, 0] == F_ENERGY)[0]
    nu = int((lay[b[0], 2] - 1) // 2) if b.size else 0
    if nu == 0:
        return _NO_LAM
    dz = np.diff(np.concatenate([[start[2]], X0[:, 2], [end[2]]]))
    U = np.maximum(dz, 0.0)
    _k.constraints(X0, U, Xc, d.act[:X0.shape[0]], d.emode, d.Ec[:X0.shape[0]], d.G[:X0.shape[0]], start, end, lay, cf,
                   eg, on, fbuf, ddbuf, etbuf, *extra)
    o, ci = lay[b[0], 1], lay[b[0], 3]
    slack = -fbuf[o] * cf[ci + 7]      # J left at the least slacks
    if not slack > 0.0:
        return U + 1e-12
    return U + min(0.25 * slack / (cf[ci + 6] * nu), 1e-3)


def _same_flight(a: TrajectoryProblem, b: TrajectoryProblem) -> bool:
    """Whether two problems have the same flight (start, end, slots, limits, form): a step of one warm-starts the other
    (a jammer's interference and the keep-out centres may differ; the start is checked against the rows anyway)."""
    if a is b:
        return True
    return (a.num_slots == b.num_slots and a.final_at_end == b.final_at_end and a.fixed_altitude == b.fixed_altitude
            and a.energy_budget_j == b.energy_budget_j and (a.keep_out is None) == (b.keep_out is None)
            and a.mode == b.mode and a.eavesdroppers.shape == b.eavesdroppers.shape
            and all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("start", "end"))
            and (a.max_step, a.max_climb, a.max_descent, a.z_min, a.z_max) ==
            (b.max_step, b.max_climb, b.max_descent, b.z_min, b.z_max))


def _fail(Xc, value, msg, t0):
    return SCAStep(Xc.copy(), value, False, msg, time.perf_counter() - t0)


def sca_step(problem: TrajectoryProblem, trajectory: np.ndarray, power_w: np.ndarray, *,
             warm: FastWarmStart | None = None) -> SCAStep:
    """One SCA step of (P2-I.4)/(P2-II.4): maximise the convex surrogate at ``trajectory``.

    Parameters
    ----------
    problem : TrajectoryProblem (scaled units).
    trajectory : ``(N, 3)`` scaled current point (slots 1..N), feasible.
    power_w : ``(N,)`` transmit power (W), fixed in this step.
    warm : the previous step's ``SCAStep.warm``: its multipliers seed this solve when ``trajectory`` is the
        one it returned for this problem; its reference trajectory is reused for the same problem.

    Output
    ------
    SCAStep
        The surrogate's maximiser (feasible to 1e-9 scaled and within the energy budget; altitude exactly the fixed
        altitude in the 2D scheme, the last slot exactly the end point in the endpoint form) and the surrogate value
        there (bps/Hz), which is never below the surrogate at the current point. If the interior-point method
        cannot improve, the current point is returned. ``success`` is False only when no strictly feasible start
        exists (infeasible input), the result failed the safeguards, or the Newton matrix broke down without any
        improvement. ``warm`` holds what the next step from the returned trajectory starts from.

    Raises
    ------
    ScenarioError
        The channel's path loss is not convex over the mission (:func:`check_channel`), or a row of the problem's
        motion table is not one the kernels take (:func:`layout`).
    """
    t0 = time.perf_counter()
    check_channel(problem, "fast")
    table = problem.table
    Xc = np.ascontiguousarray(np.asarray(trajectory, dtype=float)[:, :3]).copy()
    N = Xc.shape[0]
    nf = table.free_slots
    fixed = table.axis_limits(2)[4]
    if fixed is not None:
        Xc[:nf, 2] = fixed
    if table.at_end:
        Xc[nf:] = table.end
    p = np.ascontiguousarray(power_w, dtype=float).reshape(N)
    return _solve(problem, Xc, _Data(problem, Xc, p), warm, t0)


def _solve(problem: TrajectoryProblem, Xc: np.ndarray, d: _Data, warm: FastWarmStart | None, t0: float) -> SCAStep:
    """Maximise the surrogate ``d`` (expanded at ``Xc``, the ``(N, 3)`` slots) over the problem's motion table with the
    banded interior-point method (the body of :func:`sca_step` and :func:`jammer_sca_step`)."""
    table = problem.table
    N = Xc.shape[0]
    nf = table.free_slots
    fixed = table.axis_limits(2)[4]
    if not np.any(d.act[:nf]):
        return SCAStep(Xc, d.value(Xc) if d.nact else 0.0, True,
                       "no slot with positive power and rate: nothing to optimise", time.perf_counter() - t0, warm)
    cur = d.value(Xc)
    start, end = table.start, table.end
    same = warm is not None and _same_flight(warm.problem, problem) and warm.interior[0].shape[0] == nf
    Xi, opt_xy, opt_z = warm.interior if same else _interior(problem)
    interior = (Xi, opt_xy, opt_z)
    Xi = Xi.copy()
    if not (opt_xy or opt_z):
        return SCAStep(Xc, cur, True, "no interior: the trajectory is fixed by the constraints",
                       time.perf_counter() - t0, warm)
    if not opt_xy:
        Xi[:, :2] = Xc[:nf, :2]
    if not opt_z:
        Xi[:, 2] = Xc[:nf, 2]
    J = d.epigraph_rows
    # the free slots' data (row slices of C arrays stay contiguous)
    act, Xf, Ec, G = d.act[:nf], Xc[:nf], d.Ec[:nf], d.G[:nf]
    extra = (d.lc[:nf], d.rconst[:nf], d.Wr, d.law, d.apw[:nf], d.pnum[:nf],
             np.zeros((nf * d.Wr.shape[0] if d.emode >= 4 else 0, 3)))
    epigraph = d.emode == 1 or d.emode >= 4
    frozen = np.zeros((nf, 4), dtype=np.bool_)
    frozen[:, 0] = frozen[:, 1] = not opt_xy
    frozen[:, 2] = not opt_z
    frozen[:, 3] = ~act if epigraph else True
    frozen = frozen.reshape(-1)
    if problem.keep_out is None:   # one layout per problem, J and opt_z: built once
        layouts = problem.__dict__.setdefault("_fast_layouts", {})
        if (J, opt_z) not in layouts:
            layouts[(J, opt_z)] = layout(problem, J, opt_z)
        lay, cf = layouts[(J, opt_z)]
    else:   # the keep-out half-spaces are taken at the current point
        lay, cf = layout(problem, J, opt_z, Xf)
    cf, eg = _energy_data(problem, lay, cf, Xf)
    on = _k.row_mask(lay, cf, nf, J, act, d.emode, opt_xy, opt_z)
    fbuf = np.full(on.shape[0], -1.0)
    ddbuf = np.zeros((nf + 1, 3))
    etbuf = np.zeros((nf + 1, 6))
    X0 = np.zeros((nf, 4))
    U0 = _NO_LAM
    found = False
    lam0 = _NO_LAM
    if same and warm.trajectory.shape == Xc.shape and np.array_equal(warm.trajectory, Xc) \
            and warm.multipliers.shape == on.shape:
        lam0 = warm.multipliers
    thetas = _THETAS if lam0.size == 0 else (_THETA_WARM,) + _THETAS
    if table.energy is not None:   # farther into the budget: a start close to it leaves the climb slacks no room
        thetas = (_THETA_ENERGY[lam0.size > 0],) + thetas
    if np.any(lay[:, 0] == F_HALF):
        # a keep-out row the current point is (nearly) on: the blends toward the interior reference must stay within
        # the half-space's slack there (the reference may lie on its other side; fast_layout.KEEP_OUT_SLACK)
        thetas = thetas + _THETAS_KEEP_OUT
    for theta in thetas:
        X0[:, :3] = (1.0 - theta) * Xf + theta * Xi
        if d.emode == 1:
            _k.init_epigraph(X0, Xf, act, Ec, G)
        elif d.emode >= 4:
            _k.init_node_epigraph(X0, act, extra[0], extra[1], d.Wr, d.law)
        if table.energy is not None:
            U0 = _climb_slacks(lay, cf, X0, Xf, d, start, end, eg, on, fbuf, ddbuf, etbuf, extra)
        if _k.constraints(X0, U0, Xf, act, d.emode, Ec, G, start, end, lay, cf, eg, on, fbuf, ddbuf, etbuf, *extra):
            found = True
            break
    if not found:
        if table.energy is not None:
            motion = on & (np.repeat(lay[:, 0], lay[:, 2]) != F_ENERGY)
            X0[:, :3] = (1.0 - thetas[0]) * Xf + thetas[0] * Xi
            if _k.constraints(X0, U0, Xf, act, d.emode, Ec, G, start, end, lay, cf, eg, motion, fbuf, ddbuf, etbuf,
                              *extra):
                return SCAStep(Xc, cur, True, "no interior point of the energy budget near the current point: kept",
                               time.perf_counter() - t0, warm)
        return _fail(Xc, cur, "no strictly feasible start near the current point (is it feasible?)", t0)
    nact = int(np.count_nonzero(act))
    X, U, status, iters, gap, lam = _ipm.ipm(X0, U0, Xf, act, d.apw[:nf], d.lc[:nf], Ec, G, d.Wr, d.law, d.emode,
                                             start, end, lay, cf, eg, on, frozen, TOL_GAP * nact, TOL_DUAL, _MAXIT,
                                             _TRACE, lam0, _WSCALE, d.pnum[:nf], d.rconst[:nf])
    free = np.ascontiguousarray(X[:, :3])
    if fixed is not None:
        free[:, 2] = fixed
    new = table.complete(free)
    val = d.value(new)
    viol = _ipm.max_violation(free, start, end, lay, cf)
    energy = table.energy
    if energy is not None and viol <= FEAS_TOL:
        over = energy.residuals(np.diff(table.path(free), axis=0), new)[0]
        viol = FEAS_TOL * 2 if over > 1e-10 * energy.budget_j else viol
    msgs = {0: "converged", 1: "iteration limit", 2: "line search stalled", 3: "Newton matrix not positive definite",
            4: "infeasible start"}
    info = f"fast IPM: {msgs.get(status, status)} after {iters} iterations (gap {gap / (N * _LN2):.1e} bps/Hz)"
    if not (math.isfinite(val) and viol <= FEAS_TOL and np.all(np.isfinite(new))):
        return _fail(Xc, cur, info + "; result rejected by the safeguards, current point kept", t0)
    if val < cur:
        return SCAStep(Xc, cur, status in (0, 1, 2), info + "; no improvement, current point kept",
                       time.perf_counter() - t0, warm if same else FastWarmStart(problem, Xc, _NO_LAM, interior))
    return SCAStep(new, val, True, info, time.perf_counter() - t0, FastWarmStart(problem, new.copy(), lam, interior))


def jammer_sca_step(jammer: TrajectoryProblem, bound, *, warm: FastWarmStart | None = None) -> SCAStep:
    """One SCA step of a cooperative jammer's trajectory (docs/model.md, "Cooperative jamming", step 4).

    Parameters
    ----------
    jammer : the jammer's flight as a :class:`TrajectoryProblem` (its motion table, with the separation from the
        transmitter as a keep-out row; its nodes and channel are the scenario's).
    bound : :class:`uav_secrecy.jamming.JammerSurrogate` at the current jammer positions (``bound.centre``, feasible).
    warm : the previous jammer step's ``SCAStep.warm``.

    Output
    ------
    SCAStep
        The maximiser of the bound (bps/Hz, average over the slots) over the jammer's flight, as :func:`sca_step`.
    """
    t0 = time.perf_counter()
    check_channel(jammer, "fast")
    Xc = np.ascontiguousarray(bound.centre, dtype=float).copy()
    return _solve(jammer, Xc, _JammerData(jammer, bound), warm, t0)


def warmup() -> None:
    """Compile (or load from the numba cache) every kernel on a tiny problem of each mode."""
    for nc, J in (("non-colluding", 2), ("colluding", 2), ("non-colluding", 0)):
        prob = TrajectoryProblem(
            receivers=np.array([[0.0, 3.0], [1.0, 3.0]]), eavesdroppers=np.array([[0.0, 1.8], [-0.5, 1.8]])[:J],
            channel=FreeSpace(2.0, 1e4), mode=nc, start=np.array([-3.0, 8.0, 2.0]), end=np.array([-0.8, -2.0, 2.0]),
            num_slots=12, max_step=1.0, max_climb=0.04, max_descent=0.06, z_min=1.5, z_max=2.5,
            average_power_w=1.0, peak_power_w=4.0)
        t = np.linspace(0, 1, 14)[1:-1, None]
        traj = prob.start * (1 - t) + prob.end * t
        sca_step(prob, traj, np.ones(12))

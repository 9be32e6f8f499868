"""Independent peer of the cooperative-jamming solver (issue #26): CasADi + IPOPT on the *joint* NLP.

A transmitter UAV (trajectory ``q``, power ``p``) serves the CoMP receivers while a jammer UAV (trajectory
``qJ``, power ``pJ``; or a jammer at a fixed position) radiates noise. Every variable of both UAVs is
optimised at once by IPOPT, with no alternation and no surrogate, so a solve here is an independent check
of the package's alternating-optimisation solver. The model (scaled units, ``uav_secrecy.problem.LENGTH_UNIT_M``):

* gain ``g(q; w) = casadi_gain(model, qx - wx, qy - wy, qz)`` (``peers.casadi_gain``: free space ``rho /
  d^alpha`` or the probabilistic-LoS average), the same model for both UAVs;
* SNR ``gamma_i = p g(q; w_i)``, jamming INR ``eta_i = pJ g(qJ; w_i)`` at every ground node ``i``;
* receivers (MRC): ``SINR_k = gamma_k / (1 + (1 - c) eta_k)``, ``c = 1`` when they cancel the jamming
  (``cancel=True``); legitimate rate ``log2(1 + sum_k SINR_k)``;
* eavesdroppers: ``SINR_j = gamma_j / (1 + eta_j)``; eavesdropping rate ``log2(1 + max_j SINR_j)``
  (non-colluding; an epigraph variable ``r[n] <= legit[n] - log2(1 + SINR_j[n])`` for every ``j``, as
  ``peers.casadi_solve``) or ``log2(1 + sum_j SINR_j)`` (colluding);
* objective: maximise ``(1/N) sum_n (legit[n] - eave[n])`` (the true objective clips each slot at 0; a slot
  with a negative rate reaches 0 with ``p[n] = 0``, so the two maxima agree; every reported rate is
  recomputed by :func:`jamming_rate`, which clips);
* constraints: each UAV's motion as eqs. (13)-(14) with its own ``TrajectoryProblem`` (``N + 1`` moves
  start -> slot 1 .. N -> end, squared horizontal step ``<= max_step^2``, ``-max_descent <= dz <=
  max_climb``, ``z_min <= z <= z_max``); ``0 <= p <= P_peak``, ``mean(p) <= P_ave``, the same for ``pJ``
  with the jammer's limits; separation ``||q[n] - qJ[n]||^2 >= d_min^2`` (3D) in every slot.

Formulation and IPOPT options. Every expression is a vectorised ``ca.SX`` expression over the ``N`` slots
(``SX`` fits such a small graph of scalar operations); the variables are ``x, y, z, p``
of the transmitter, ``xJ, yJ, zJ, pJ`` of the jammer (only ``pJ`` with a fixed jammer) and the epigraph
``r`` (non-colluding, ``J >= 2``). IPOPT runs with CasADi's exact Hessian of the Lagrangian (IPOPT's default
``hessian_approximation = exact``), its default linear solver (MUMPS: the only one in the pip build of
CasADi) and its default barrier strategy (``mu_strategy = monotone``); the options set are ``tol = 1e-8``
(as ``peers.casadi_solve``), ``max_iter``, ``max_wall_time = time_limit``, ``print_level = 0`` and ``sb``.
Nothing else is tuned. ``wall_time_s`` is the IPOPT call alone (``time.perf_counter`` around the solver
call; building the NLP and its derivatives is excluded and reported as ``build_time_s``).

Measured with ``PYTHONPATH=src .venv/bin/python benchmarks/peers_jamming.py --repeats 7`` (2 cores shared with
other jobs, load average 2.1-2.6; IPOPT 3.14.19, MUMPS 5.8.2, CasADi 3.8.2): the preset (T = 50 s, N = 100 slots
of 0.5 s); transmitter start fly-hover-fly with its optimal power; jammer (-305, 780, 200) m -> (-60, -200,
200) m, 1 W average, 4 W peak, started fly-hover-fly over the eavesdropper nearest the transmitter's hover
point at its average power; d_min = 10 m; cancel False. Rates in bps/Hz, IPOPT wall times in s, mean pJ in W,
viol the largest constraint violation of the returned plan (scaled length units / W)::

    mode             start    rate iters  wall s  min s build s mean pJ    viol  status
    non-colluding   1.0262  2.2727   111   0.366  0.341   0.391  0.0147 2.2e-08  Solve_Succeeded
    colluding       0.4134  1.3771   810   2.989  2.633   0.276  0.0248 2.2e-08  Solve_Succeeded

(medians over other runs under the same load: 0.41-0.55 s and 2.7-4.2 s.) For comparison, the single-UAV
peer ``peers.casadi_solve`` on the same transmitter problem reaches 1.7395 and 0.8391 bps/Hz. With ``--cancel``
the solves take 42 and 31 iterations (0.09 s, 0.07 s) to 10.948 and 10.426 bps/Hz (the jammer at its full
average power). The colluding solve's 810 iterations are IPOPT's own path on a nonconvex problem (long
stretches of heavily regularised Hessians, ``lg(rg)`` 2-6 at ``print_level`` 5); ``mu_strategy = adaptive``
was tried and is slower here (161 and 1281 iterations), so the default stays.

Usage::

    PYTHONPATH=src .venv/bin/python benchmarks/peers_jamming.py [--repeats R] [--cancel]

``tests/test_peers_jamming.py`` checks this module; the package's jamming tests use :func:`jamming_rate` as
their independent recomputation of a plan's rate.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from uav_secrecy.channels.free_space import FreeSpace
from uav_secrecy.channels.probabilistic_los import ProbabilisticLoS
from uav_secrecy.trajectory import TrajectoryProblem

from peers import casadi_gain

__all__ = ["JammingPeerResult", "casadi_jamming_solve", "jamming_rate", "jamming_slot_rates", "plan_violations"]

LN2 = math.log(2.0)


# --------------------------------------------------------------------------- #
# the NumPy evaluation (independent of the package's channel / objective code)
# --------------------------------------------------------------------------- #
def _gain(model, q: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """``(N, M)`` gains per watt of UAV positions ``q`` ``(N, 3)`` to ground nodes ``(M, 2)`` (scaled units),
    transcribed from the laws: free space ``rho / d^alpha``; probabilistic LoS (Al-Hourani et al. 2014)
    ``rho / d^alpha (P_LoS 10^(-eta_LoS/10) + (1 - P_LoS) 10^(-eta_NLoS/10))``, ``P_LoS = 1 / (1 + a exp(-b
    (theta_deg - a)))``, ``theta = atan(z / h)``."""
    q = np.asarray(q, dtype=float).reshape(-1, 3)
    nodes = np.asarray(nodes, dtype=float).reshape(-1, 2)
    dx = q[:, None, 0] - nodes[None, :, 0]
    dy = q[:, None, 1] - nodes[None, :, 1]
    z = np.broadcast_to(q[:, None, 2], dx.shape)
    h2 = dx * dx + dy * dy
    free = model.rho / (h2 + z * z) ** (model.alpha / 2)
    if isinstance(model, FreeSpace):
        return free
    if not isinstance(model, ProbabilisticLoS):
        raise TypeError(f"no NumPy transcription of {type(model).__name__}")
    theta = np.degrees(np.arctan2(z, np.sqrt(h2)))
    p_los = 1.0 / (1.0 + model.los_a * np.exp(-model.los_b * (theta - model.los_a)))
    return free * (p_los * 10 ** (-model.los_excess_db / 10) + (1 - p_los) * 10 ** (-model.nlos_excess_db / 10))


def _check_problem(problem: TrajectoryProblem) -> None:
    if problem.robust:
        raise ValueError("the jamming peer models exact node positions; give a problem without uncertainty offsets")


def jamming_slot_rates(problem: TrajectoryProblem, trajectory, power_w, jammer_trajectory, jammer_power_w, *,
                       cancel: bool, clip: bool = True) -> np.ndarray:
    """Per-slot secrecy rate (bps/Hz) under cooperative jamming; see :func:`jamming_rate`."""
    _check_problem(problem)
    q = np.asarray(trajectory, dtype=float).reshape(-1, 3)
    n = q.shape[0]
    qj = np.broadcast_to(np.asarray(jammer_trajectory, dtype=float), (n, 3))
    p = np.broadcast_to(np.asarray(power_w, dtype=float), (n,))[:, None]
    pj = np.broadcast_to(np.asarray(jammer_power_w, dtype=float), (n,))[:, None]
    model = problem.channel
    c = 1.0 if cancel else 0.0
    gamma_k = p * _gain(model, q, problem.receivers)
    eta_k = pj * _gain(model, qj, problem.receivers)
    legit = np.log2(1.0 + np.sum(gamma_k / (1.0 + (1.0 - c) * eta_k), axis=1))
    eaves = np.asarray(problem.eavesdroppers, dtype=float).reshape(-1, 2)
    if eaves.shape[0] == 0:
        eave = np.zeros(n)
    else:
        sinr_j = p * _gain(model, q, eaves) / (1.0 + pj * _gain(model, qj, eaves))
        b = sinr_j.max(axis=1) if problem.mode == "non-colluding" else sinr_j.sum(axis=1)
        eave = np.log2(1.0 + b)
    rate = legit - eave
    return np.maximum(rate, 0.0) if clip else rate


def jamming_rate(problem: TrajectoryProblem, trajectory, power_w, jammer_trajectory, jammer_power_w, *,
                 cancel: bool) -> float:
    """Average secrecy rate (bps/Hz) of a plan under cooperative jamming, recomputed in NumPy.

    Parameters (scaled units, ``uav_secrecy.problem.LENGTH_UNIT_M``): ``problem`` the transmitter's
    ``TrajectoryProblem`` (nodes, mode, channel model, shared by the jammer); ``trajectory`` ``(N, 3)``,
    ``power_w`` ``(N,)`` the transmitter's plan; ``jammer_trajectory`` ``(N, 3)`` or ``(3,)`` (a static
    jammer), ``jammer_power_w`` ``(N,)`` or a scalar; ``cancel`` whether the receivers cancel the jamming.

    Per slot ``n`` with ``g(q; w)`` the gain per watt of the channel model (free space ``rho / d^alpha``, or
    the probabilistic-LoS average ``rho / d^alpha (P_LoS c_LoS + (1 - P_LoS) c_NLoS)``):

    * ``gamma_i = p[n] g(q[n]; w_i)``, ``eta_i = pJ[n] g(qJ[n]; w_i)`` for every ground node ``i``;
    * ``legit = log2(1 + sum_k gamma_k / (1 + (1 - c) eta_k))``, ``c = 1`` if ``cancel`` else ``0``;
    * ``SINR_j = gamma_j / (1 + eta_j)``; ``eave = log2(1 + max_j SINR_j)`` (non-colluding) or ``log2(1 +
      sum_j SINR_j)`` (colluding); ``eave = 0`` without eavesdroppers;
    * ``R[n] = [legit - eave]^+``.

    Returns ``(1/N) sum_n R[n]``.
    """
    return float(np.mean(jamming_slot_rates(problem, trajectory, power_w, jammer_trajectory, jammer_power_w,
                                            cancel=cancel)))


def _motion_violations(problem: TrajectoryProblem, traj: np.ndarray) -> dict[str, float]:
    full = np.vstack([problem.start, traj, problem.end])
    step = np.diff(full, axis=0)
    out = {
        "speed": float(np.max(np.hypot(step[:, 0], step[:, 1]) - problem.max_step)),
        "climb": float(np.max(step[:, 2] - problem.max_climb)),
        "descent": float(np.max(-step[:, 2] - problem.max_descent)),
    }
    if problem.fixed_altitude is None:
        out["altitude_min"] = float(np.max(problem.z_min - traj[:, 2]))
        out["altitude_max"] = float(np.max(traj[:, 2] - problem.z_max))
    else:
        out["altitude_fixed"] = float(np.max(np.abs(traj[:, 2] - problem.fixed_altitude)))
        out.pop("climb")
        out.pop("descent")
    return out


def _power_violations(p: np.ndarray, average: float, peak: float) -> dict[str, float]:
    return {"negative_w": float(np.max(-p)), "peak_w": float(np.max(p - peak)),
            "average_w": float(np.mean(p) - average)}


def plan_violations(transmitter: TrajectoryProblem, trajectory, power_w, jammer_trajectory, jammer_power_w, *,
                    jammer: TrajectoryProblem | None, jammer_power: tuple[float, float], min_separation: float
                    ) -> dict[str, float]:
    """Largest violation of each constraint of the joint problem (scaled length units / W; <= 0: satisfied).
    The jammer's motion is checked only when ``jammer`` (its problem) is given, i.e. when it moves."""
    q = np.asarray(trajectory, dtype=float).reshape(-1, 3)
    qj = np.broadcast_to(np.asarray(jammer_trajectory, dtype=float), q.shape)
    out = {f"tx_{k}": v for k, v in _motion_violations(transmitter, q).items()}
    out.update({f"tx_power_{k}": v for k, v in _power_violations(np.asarray(power_w, dtype=float),
                                                                  transmitter.average_power_w,
                                                                  transmitter.peak_power_w).items()})
    if jammer is not None:
        out.update({f"jammer_{k}": v for k, v in _motion_violations(jammer, qj).items()})
    out.update({f"jammer_power_{k}": v for k, v in _power_violations(
        np.broadcast_to(np.asarray(jammer_power_w, dtype=float), (q.shape[0],)), *jammer_power).items()})
    if min_separation > 0:
        out["separation"] = float(np.max(min_separation - np.linalg.norm(q - qj, axis=1)))
    return out


# --------------------------------------------------------------------------- #
# the CasADi + IPOPT solve
# --------------------------------------------------------------------------- #
@dataclass
class JammingPeerResult:
    """Outcome of :func:`casadi_jamming_solve` (scaled lengths, watts).

    ``average_secrecy_rate_bps_hz`` is :func:`jamming_rate` of the returned plan (powers clipped into
    ``[0, P_peak]`` and rescaled to ``mean <= P_ave``); ``nlp_rate_bps_hz`` IPOPT's own objective value
    (unclipped slots, before that clean-up). ``jammer_trajectory`` is ``(N, 3)`` (the fixed position repeated
    for a static jammer). ``max_violation`` is the largest entry of ``violations`` (0 if all hold), mixing
    scaled length units and watts. ``wall_time_s`` is the IPOPT call alone; ``build_time_s`` building the NLP
    and the solver (derivatives included).
    """

    average_secrecy_rate_bps_hz: float
    success: bool
    message: str
    wall_time_s: float
    trajectory: np.ndarray
    power_w: np.ndarray
    jammer_trajectory: np.ndarray
    jammer_power_w: np.ndarray
    max_violation: float
    iterations: int = 0
    nlp_rate_bps_hz: float = float("nan")
    build_time_s: float = 0.0
    violations: dict = field(default_factory=dict)


def _motion_constraints(ca, problem: TrajectoryProblem, x, y, z):
    """Eqs. (13)-(14) of one UAV: ``(g, lbg, ubg)`` pieces and the altitude bounds of its ``z``."""
    n = problem.num_slots
    fx = ca.vertcat(problem.start[0], x, problem.end[0])
    fy = ca.vertcat(problem.start[1], y, problem.end[1])
    fz = ca.vertcat(problem.start[2], z, problem.end[2])
    dx, dy, dz = fx[1:] - fx[:-1], fy[1:] - fy[:-1], fz[1:] - fz[:-1]
    g, lbg, ubg = [dx ** 2 + dy ** 2], [np.full(n + 1, -np.inf)], [np.full(n + 1, problem.max_step ** 2)]
    if problem.fixed_altitude is None:
        g.append(dz)
        lbg.append(np.full(n + 1, -problem.max_descent))
        ubg.append(np.full(n + 1, problem.max_climb))
        zlo, zhi = problem.z_min, problem.z_max
    else:
        zlo = zhi = problem.fixed_altitude
    return g, lbg, ubg, zlo, zhi


def _clean_power(p: np.ndarray, average: float, peak: float) -> np.ndarray:
    p = np.clip(np.asarray(p, dtype=float), 0.0, peak)
    if p.mean() > average:
        p *= average / p.mean()
    return p


def casadi_jamming_solve(transmitter: TrajectoryProblem, jammer: TrajectoryProblem | None = None, *, cancel: bool,
                         min_separation: float, start, jammer_fixed=None,
                         jammer_power: tuple[float, float] | None = None, max_iter: int = 3000,
                         time_limit: float = 120.0, ipopt_options: dict | None = None) -> JammingPeerResult:
    """Joint transmitter + jammer NLP (module docstring) with IPOPT from ``start``.

    Parameters (scaled units)
    -------------------------
    transmitter : the transmitter's problem: nodes, mode, channel model (also the jammer's), motion and power
        limits.
    jammer : the moving jammer's problem (its ``start``, ``end``, ``num_slots`` = the transmitter's, motion
        limits, ``average_power_w``, ``peak_power_w``); None with ``jammer_fixed``.
    cancel : whether the receivers cancel the jamming.
    min_separation : d_min, 3D, scaled (<= 0: no separation constraint).
    start : ``(q0 (N, 3), p0 (N,), qJ0 (N, 3) or None, pJ0 (N,))``.
    jammer_fixed : ``(3,)`` position of a static jammer (then only ``pJ`` is a jammer variable), or None.
    jammer_power : ``(average_w, peak_w)`` of the jammer. Required with ``jammer_fixed`` (there is no jammer
        problem to carry them); with a moving jammer the limits are ``jammer.average_power_w`` /
        ``jammer.peak_power_w`` and this must be None.
    max_iter, time_limit : IPOPT's ``max_iter`` and ``max_wall_time`` (s).
    ipopt_options : further IPOPT options (e.g. ``{"print_level": 5}``), applied over the defaults.
    """
    import casadi as ca

    t_build = time.perf_counter()
    _check_problem(transmitter)
    static = jammer_fixed is not None
    if static == (jammer is not None):
        raise ValueError("give exactly one of jammer (a moving jammer's problem) and jammer_fixed (its position)")
    if static:
        if jammer_power is None:
            raise ValueError("a fixed jammer needs jammer_power=(average_w, peak_w)")
        qj_fixed = np.asarray(jammer_fixed, dtype=float).reshape(3)
    else:
        if jammer_power is not None:
            raise ValueError("a moving jammer's power limits come from its problem; leave jammer_power None")
        if jammer.num_slots != transmitter.num_slots:
            raise ValueError(f"the jammer has {jammer.num_slots} slots, the transmitter {transmitter.num_slots}")
        jammer_power = (jammer.average_power_w, jammer.peak_power_w)
    pj_ave, pj_peak = map(float, jammer_power)
    N = transmitter.num_slots
    model = transmitter.channel
    receivers = np.asarray(transmitter.receivers, dtype=float).reshape(-1, 2)
    eaves = np.asarray(transmitter.eavesdroppers, dtype=float).reshape(-1, 2)
    J = eaves.shape[0]

    x, y, z, p = (ca.SX.sym(s, N) for s in ("x", "y", "z", "p"))
    pj = ca.SX.sym("pJ", N)
    w = [x, y, z, p]
    if static:
        def jam_gain(wx, wy):   # a constant per node
            return float(casadi_gain(model, qj_fixed[0] - wx, qj_fixed[1] - wy, qj_fixed[2]))
        xj = yj = zj = None
    else:
        xj, yj, zj = (ca.SX.sym(s, N) for s in ("xJ", "yJ", "zJ"))
        w += [xj, yj, zj]

        def jam_gain(wx, wy):
            return casadi_gain(model, xj - wx, yj - wy, zj)
    w.append(pj)

    # legitimate rate (nats)
    if cancel:
        a = 0
        for wx, wy in receivers:
            a = a + casadi_gain(model, x - wx, y - wy, z)
        legit = ca.log(1 + p * a)
    else:
        s = 0
        for wx, wy in receivers:
            s = s + casadi_gain(model, x - wx, y - wy, z) / (1 + pj * jam_gain(wx, wy))
        legit = ca.log(1 + p * s)
    # eavesdroppers: SINR per watt of p
    sinr = [casadi_gain(model, x - wx, y - wy, z) / (1 + pj * jam_gain(wx, wy)) for wx, wy in eaves]

    g, lbg, ubg = [], [], []
    nc_epi = transmitter.mode == "non-colluding" and J >= 2
    if J == 0:
        obj = ca.sum1(legit)
    elif nc_epi:
        r = ca.SX.sym("r", N)
        w.append(r)
        for sj in sinr:
            g.append(legit - ca.log(1 + p * sj) - r)
            lbg.append(np.zeros(N))
            ubg.append(np.full(N, np.inf))
        obj = ca.sum1(r)
    else:
        obj = ca.sum1(legit - ca.log(1 + p * sum(sinr)))
    obj = obj / (N * LN2)

    gt, lt, ut, zlo, zhi = _motion_constraints(ca, transmitter, x, y, z)
    g += gt
    lbg += lt
    ubg += ut
    lbx = [np.full(N, -np.inf), np.full(N, -np.inf), np.full(N, zlo), np.zeros(N)]
    ubx = [np.full(N, np.inf), np.full(N, np.inf), np.full(N, zhi), np.full(N, transmitter.peak_power_w)]
    if not static:
        gj, lj, uj, zjlo, zjhi = _motion_constraints(ca, jammer, xj, yj, zj)
        g += gj
        lbg += lj
        ubg += uj
        lbx += [np.full(N, -np.inf), np.full(N, -np.inf), np.full(N, zjlo)]
        ubx += [np.full(N, np.inf), np.full(N, np.inf), np.full(N, zjhi)]
    lbx.append(np.zeros(N))
    ubx.append(np.full(N, pj_peak))
    if nc_epi:
        lbx.append(np.full(N, -np.inf))
        ubx.append(np.full(N, np.inf))
    g += [ca.sum1(p) / N, ca.sum1(pj) / N]
    lbg += [np.array([-np.inf])] * 2
    ubg += [np.array([transmitter.average_power_w]), np.array([pj_ave])]
    if min_separation > 0:
        if static:
            sep = (x - qj_fixed[0]) ** 2 + (y - qj_fixed[1]) ** 2 + (z - qj_fixed[2]) ** 2
        else:
            sep = (x - xj) ** 2 + (y - yj) ** 2 + (z - zj) ** 2
        g.append(sep)
        lbg.append(np.full(N, min_separation ** 2))
        ubg.append(np.full(N, np.inf))

    nlp = {"x": ca.vertcat(*w), "f": -obj, "g": ca.vertcat(*g)}
    opts = {"print_time": False, "ipopt": {"print_level": 0, "max_iter": int(max_iter), "tol": 1e-8,
                                            "max_wall_time": float(time_limit), "sb": "yes",
                                            **(ipopt_options or {})}}
    solver = ca.nlpsol("jamming", "ipopt", nlp, opts)

    # the start
    q0, p0, qj0, pj0 = start
    q0 = np.asarray(q0, dtype=float).reshape(N, 3)
    p0 = np.broadcast_to(np.asarray(p0, dtype=float), (N,))
    pj0 = np.broadcast_to(np.asarray(pj0, dtype=float), (N,))
    x0 = [q0[:, 0], q0[:, 1], q0[:, 2], p0]
    if static:
        qj0 = qj_fixed
    else:
        qj0 = np.asarray(qj0, dtype=float).reshape(N, 3)
        x0 += [qj0[:, 0], qj0[:, 1], qj0[:, 2]]
    x0.append(pj0)
    if nc_epi:
        x0.append(jamming_slot_rates(transmitter, q0, p0, qj0, pj0, cancel=cancel, clip=False))
    args = dict(x0=np.concatenate(x0), lbx=np.concatenate(lbx), ubx=np.concatenate(ubx),
                lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    build = time.perf_counter() - t_build

    t0 = time.perf_counter()
    sol = solver(**args)
    wall = time.perf_counter() - t0

    stats = solver.stats()
    v = np.asarray(sol["x"]).ravel()
    traj = np.column_stack([v[:N], v[N:2 * N], v[2 * N:3 * N]])
    pw = _clean_power(v[3 * N:4 * N], transmitter.average_power_w, transmitter.peak_power_w)
    k = 4 * N
    if static:
        jtraj = np.tile(qj_fixed, (N, 1))
    else:
        jtraj = np.column_stack([v[k:k + N], v[k + N:k + 2 * N], v[k + 2 * N:k + 3 * N]])
        k += 3 * N
    jpw = _clean_power(v[k:k + N], pj_ave, pj_peak)
    viol = plan_violations(transmitter, traj, pw, jtraj, jpw, jammer=jammer, jammer_power=(pj_ave, pj_peak),
                           min_separation=min_separation)
    return JammingPeerResult(
        average_secrecy_rate_bps_hz=jamming_rate(transmitter, traj, pw, jtraj, jpw, cancel=cancel),
        success=bool(stats.get("success", False)),
        message=str(stats.get("return_status", "")),
        wall_time_s=wall,
        trajectory=traj,
        power_w=pw,
        jammer_trajectory=jtraj,
        jammer_power_w=jpw,
        max_violation=max(0.0, max(viol.values())),
        iterations=int(stats.get("iter_count", 0)),
        nlp_rate_bps_hz=-float(sol["f"]),
        build_time_s=build,
        violations=viol,
    )


# --------------------------------------------------------------------------- #
# the measurement
# --------------------------------------------------------------------------- #
JAMMER_START_M = (-305.0, 780.0, 200.0)
JAMMER_END_M = (-60.0, -200.0, 200.0)


def preset_case(mode: str, duration_s: float | None = None, jammer_average_w: float = 1.0,
                jammer_peak_w: float = 4.0):
    """The preset's transmitter problem in ``mode`` (T = ``duration_s``, default the preset's 50 s) and the
    jammer's: the transmitter's limits with start ``JAMMER_START_M``, end ``JAMMER_END_M`` and the given
    powers."""
    import dataclasses

    from uav_secrecy import load_scenario
    from uav_secrecy.problem import LENGTH_UNIT_M

    sc = load_scenario("paper")
    if duration_s is not None:
        sc = sc.with_overrides({"mission.duration_s": duration_s})
    tx = TrajectoryProblem.from_scenario(sc, mode=mode)
    jam = dataclasses.replace(tx, start=np.array(JAMMER_START_M) / LENGTH_UNIT_M,
                              end=np.array(JAMMER_END_M) / LENGTH_UNIT_M,
                              average_power_w=jammer_average_w, peak_power_w=jammer_peak_w)
    return tx, jam


def simple_start(tx: TrajectoryProblem, jam: TrajectoryProblem | None):
    """Transmitter: fly-hover-fly with its optimal power (no jamming); jammer: fly-hover-fly over the
    eavesdropper nearest the transmitter's hover point, at its average power."""
    from uav_secrecy.initial import fly_hover_fly, hover_point
    from uav_secrecy.power import optimal_power

    q0 = fly_hover_fly(tx)
    p0 = optimal_power(*tx.gains(q0), tx.average_power_w, tx.peak_power_w).power_w
    if jam is None:
        return q0, p0, None, None
    h = hover_point(tx.receivers)
    eaves = np.asarray(tx.eavesdroppers, dtype=float).reshape(-1, 2)
    target = eaves[int(np.argmin(np.hypot(*(eaves - h).T)))] if eaves.shape[0] else h
    qj0 = fly_hover_fly(jam, hover=target)
    return q0, p0, qj0, np.full(tx.num_slots, jam.average_power_w)


def main(argv=None) -> None:
    import argparse
    import statistics

    from uav_secrecy.problem import LENGTH_UNIT_M

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="IPOPT solves per case (median and min printed)")
    ap.add_argument("--cancel", action="store_true", help="the receivers cancel the jamming")
    ap.add_argument("--min-separation-m", type=float, default=10.0)
    args = ap.parse_args(argv)
    d_min = args.min_separation_m / LENGTH_UNIT_M
    print(f"preset T = 50 s, N = 100, cancel {args.cancel}, d_min {args.min_separation_m:g} m, "
          f"{args.repeats} IPOPT solves each (wall s: median, min s: fastest)")
    print(f"{'mode':<14} {'start':>7} {'rate':>7} {'iters':>5} {'wall s':>7} {'min s':>6} {'build s':>7} "
          f"{'mean pJ':>7} {'viol':>7}  status")
    for mode in ("non-colluding", "colluding"):
        tx, jam = preset_case(mode)
        start = simple_start(tx, jam)
        r0 = jamming_rate(tx, start[0], start[1], start[2], start[3], cancel=args.cancel)
        runs = [casadi_jamming_solve(tx, jam, cancel=args.cancel, min_separation=d_min, start=start)
                for _ in range(args.repeats)]
        res = runs[0]
        walls = [r.wall_time_s for r in runs]
        print(f"{mode:<14} {r0:7.4f} {res.average_secrecy_rate_bps_hz:7.4f} {res.iterations:5d} "
              f"{statistics.median(walls):7.3f} {min(walls):6.3f} {res.build_time_s:7.3f} "
              f"{res.jammer_power_w.mean():7.4f} {res.max_violation:7.1e}  {res.message}")


if __name__ == "__main__":
    main()

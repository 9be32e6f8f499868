"""Independent peers of the mobile solver: CasADi + IPOPT on the whole non-convex NLP (P2-I / P2-II).

The gain laws are written here from their papers as CasADi expressions (free space, eqs. (1)-(2); the
probabilistic LoS average of Al-Hourani et al. 2014), not taken from the package, so that a CasADi solve is
an independent check of the package's model layer and solvers. ``tests/`` import this module too.
"""

from __future__ import annotations

import math

import numpy as np

from uav_secrecy.channels.free_space import FreeSpace
from uav_secrecy.channels.probabilistic_los import ProbabilisticLoS
from uav_secrecy.initial import fly_hover_fly
from uav_secrecy.power import optimal_power
from uav_secrecy.trajectory import TrajectoryProblem

__all__ = ["casadi_gain", "casadi_solve"]


def casadi_gain(model, dx, dy, z):
    """The gain of ``model`` as a CasADi expression of the horizontal offsets and the altitude."""
    import casadi as ca

    free = model.rho / (dx ** 2 + dy ** 2 + z ** 2) ** (model.alpha / 2)
    if isinstance(model, FreeSpace):
        return free
    if not isinstance(model, ProbabilisticLoS):
        raise TypeError(f"no CasADi transcription of {type(model).__name__}")
    theta = ca.atan2(z, ca.sqrt(dx ** 2 + dy ** 2 + 1e-12)) * (180.0 / math.pi)
    p_los = 1.0 / (1.0 + model.los_a * ca.exp(-model.los_b * (theta - model.los_a)))
    return free * (p_los * 10 ** (-model.los_excess_db / 10) + (1 - p_los) * 10 ** (-model.nlos_excess_db / 10))


def casadi_solve(problem: TrajectoryProblem, start: np.ndarray | None = None, max_iter: int = 3000,
                 time_limit: float = 120.0):
    """Joint trajectory + power NLP with IPOPT from ``start`` (default: fly-hover-fly, scaled ``(N, 3)``) with
    its optimal power.

    Returns ``(average secrecy rate (bps/Hz, recomputed by the package, clipped), success, message)``.
    """
    import casadi as ca

    N = problem.num_slots
    J = problem.eavesdroppers.shape[0]
    model = problem.channel
    x = ca.SX.sym("x", N)
    y = ca.SX.sym("y", N)
    z = ca.SX.sym("z", N)
    p = ca.SX.sym("p", N)
    ln2 = math.log(2)
    a = 0
    for wx, wy in problem.receivers:
        a = a + casadi_gain(model, x - wx, y - wy, z)
    gains = [casadi_gain(model, x - wx, y - wy, z) for wx, wy in problem.eavesdroppers]
    legit = ca.log(1 + a * p) / ln2
    w = [x, y, z, p]
    g, lbg, ubg = [], [], []
    nc_epi = problem.mode == "non-colluding" and J >= 2
    if J == 0:
        obj = ca.sum1(legit) / N
    elif nc_epi:
        r = ca.SX.sym("r", N)
        w.append(r)
        for gj in gains:
            g.append(legit - ca.log(1 + gj * p) / ln2 - r)
            lbg.append(np.zeros(N))
            ubg.append(np.full(N, np.inf))
        obj = ca.sum1(r) / N
    else:
        b = sum(gains)
        obj = ca.sum1(legit - ca.log(1 + b * p) / ln2) / N
    fx = ca.vertcat(problem.start[0], x, problem.end[0])
    fy = ca.vertcat(problem.start[1], y, problem.end[1])
    fz = ca.vertcat(problem.start[2], z, problem.end[2])
    dx, dy, dz = fx[1:] - fx[:-1], fy[1:] - fy[:-1], fz[1:] - fz[:-1]
    g.append(dx ** 2 + dy ** 2)
    lbg.append(np.full(N + 1, -np.inf))
    ubg.append(np.full(N + 1, problem.max_step ** 2))
    fixed = problem.fixed_altitude is not None
    if not fixed:
        g.append(dz)
        lbg.append(np.full(N + 1, -problem.max_descent))
        ubg.append(np.full(N + 1, problem.max_climb))
    g.append(ca.sum1(p) / N)
    lbg.append(np.array([-np.inf]))
    ubg.append(np.array([problem.average_power_w]))
    W = ca.vertcat(*w)
    nlp = {"x": W, "f": -obj, "g": ca.vertcat(*g)}
    opts = {"print_time": False, "ipopt": {"print_level": 0, "max_iter": max_iter, "tol": 1e-8,
                                            "max_wall_time": time_limit, "sb": "yes"}}
    solver = ca.nlpsol("p2", "ipopt", nlp, opts)
    traj0 = fly_hover_fly(problem) if start is None else np.asarray(start, dtype=float)
    p0 = optimal_power(*problem.gains(traj0), problem.average_power_w, problem.peak_power_w).power_w
    zlo, zhi = (problem.fixed_altitude,) * 2 if fixed else (problem.z_min, problem.z_max)
    lbx = [np.full(N, -np.inf), np.full(N, -np.inf), np.full(N, zlo), np.zeros(N)]
    ubx = [np.full(N, np.inf), np.full(N, np.inf), np.full(N, zhi), np.full(N, problem.peak_power_w)]
    x0 = [traj0[:, 0], traj0[:, 1], traj0[:, 2], p0]
    if nc_epi:
        a0, b0 = problem.gains(traj0)
        lbx.append(np.full(N, -np.inf))
        ubx.append(np.full(N, np.inf))
        x0.append((np.log1p(a0 * p0) - np.log1p(b0 * p0)) / ln2)
    sol = solver(x0=np.concatenate(x0), lbx=np.concatenate(lbx), ubx=np.concatenate(ubx),
                 lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    stats = solver.stats()
    v = np.asarray(sol["x"]).ravel()
    traj = np.column_stack([v[:N], v[N:2 * N], v[2 * N:3 * N]])
    pw = np.clip(v[3 * N:4 * N], 0, problem.peak_power_w)
    if pw.mean() > problem.average_power_w:
        pw *= problem.average_power_w / pw.mean()
    ok = bool(stats.get("success", False))
    return problem.objective(traj, pw), ok, str(stats.get("return_status", ""))

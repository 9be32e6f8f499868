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
from uav_secrecy.trajectory.feasibility import within_budget

__all__ = ["casadi_energy", "casadi_gain", "casadi_solve"]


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


def casadi_energy(model, dx, dy, dz, slot_s):
    """Propulsion energy (J) of the moves ``(dx, dy, dz)`` (m, CasADi vectors) as a CasADi expression and the rows
    that define it: Zeng, Xu & Zhang (TWC 2019) eq. (12) plus the climbing power ``W max(v_z, 0)``, written here from
    the paper (``max`` by a slack ``u >= dz / t``, ``u >= 0``). Returns ``(energy, u, rows, lower, upper)``."""
    import casadi as ca

    t = slot_s
    v2 = (dx ** 2 + dy ** 2) / t ** 2
    induced = ca.sqrt(ca.sqrt(1 + v2 ** 2 / (4 * model.mean_induced_velocity_mps ** 4))
                      - v2 / (2 * model.mean_induced_velocity_mps ** 2))
    level = (model.blade_profile_power_w * (1 + 3 * v2 / model.tip_speed_mps ** 2) + model.induced_power_w * induced
             + 0.5 * model.fuselage_drag_ratio * model.air_density_kg_m3 * model.rotor_solidity
             * model.rotor_disc_area_m2 * v2 ** 1.5)
    n = dx.shape[0]
    u = ca.SX.sym("climb", n)
    energy = t * ca.sum1(level + model.weight_n * u)
    return energy, u, [u - dz / t], [np.zeros(n)], [np.full(n, np.inf)]


def casadi_solve(problem: TrajectoryProblem, start: np.ndarray | None = None, max_iter: int = 3000,
                 time_limit: float = 120.0):
    """Joint trajectory + power NLP with IPOPT from ``start`` (default: fly-hover-fly within the energy budget,
    scaled ``(N, 3)``) with its optimal power; the energy budget (:func:`casadi_energy`) and the endpoint form (the last
    slot at the end point, N moves) when the problem has them.

    Returns ``(average secrecy rate (bps/Hz, recomputed by the package, clipped), success, message)``.
    """
    import casadi as ca

    N = problem.num_slots
    nf = N - 1 if problem.final_at_end else N
    J = problem.eavesdroppers.shape[0]
    model = problem.channel
    x = ca.SX.sym("x", nf)
    y = ca.SX.sym("y", nf)
    z = ca.SX.sym("z", nf)
    p = ca.SX.sym("p", N)
    # the slots' positions: the free ones, then (endpoint form) the end point itself
    qx, qy, qz = (ca.vertcat(v, problem.end[c]) if problem.final_at_end else v for c, v in enumerate((x, y, z)))
    ln2 = math.log(2)
    a = 0
    for wx, wy in problem.receivers:
        a = a + casadi_gain(model, qx - wx, qy - wy, qz)
    gains = [casadi_gain(model, qx - wx, qy - wy, qz) for wx, wy in problem.eavesdroppers]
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
    lbg.append(np.full(nf + 1, -np.inf))
    ubg.append(np.full(nf + 1, problem.max_step ** 2))
    fixed = problem.fixed_altitude is not None
    if not fixed:
        g.append(dz)
        lbg.append(np.full(nf + 1, -problem.max_descent))
        ubg.append(np.full(nf + 1, problem.max_climb))
    g.append(ca.sum1(p) / N)
    lbg.append(np.array([-np.inf]))
    ubg.append(np.array([problem.average_power_w]))
    L = 100.0   # the package's scaled length unit (m)
    traj0 = fly_hover_fly(problem) if start is None else np.asarray(start, dtype=float)
    if problem.energy_budget_j is not None:
        traj0 = within_budget(problem, traj0) if start is None else traj0
        energy, u, rows, lo, hi = casadi_energy(problem.propulsion, L * dx, L * dy, L * dz, problem.slot_s)
        w.append(u)
        g += rows + [energy]
        lbg += lo + [np.array([-np.inf])]
        ubg += hi + [np.array([problem.energy_budget_j])]
    W = ca.vertcat(*w)
    nlp = {"x": W, "f": -obj, "g": ca.vertcat(*g)}
    opts = {"print_time": False, "ipopt": {"print_level": 0, "max_iter": max_iter, "tol": 1e-8,
                                            "max_wall_time": time_limit, "sb": "yes"}}
    solver = ca.nlpsol("p2", "ipopt", nlp, opts)
    p0 = optimal_power(*problem.gains(traj0), problem.average_power_w, problem.peak_power_w).power_w
    zlo, zhi = (problem.fixed_altitude,) * 2 if fixed else (problem.z_min, problem.z_max)
    lbx = [np.full(nf, -np.inf), np.full(nf, -np.inf), np.full(nf, zlo), np.zeros(N)]
    ubx = [np.full(nf, np.inf), np.full(nf, np.inf), np.full(nf, zhi), np.full(N, problem.peak_power_w)]
    x0 = [traj0[:nf, 0], traj0[:nf, 1], traj0[:nf, 2], p0]
    if nc_epi:
        a0, b0 = problem.gains(traj0)
        lbx.append(np.full(N, -np.inf))
        ubx.append(np.full(N, np.inf))
        x0.append((np.log1p(a0 * p0) - np.log1p(b0 * p0)) / ln2)
    if problem.energy_budget_j is not None:
        dz0 = np.diff(np.concatenate([[problem.start[2]], traj0[:nf, 2], [problem.end[2]]])) * L
        lbx.append(np.zeros(nf + 1))
        ubx.append(np.full(nf + 1, np.inf))
        x0.append(np.maximum(dz0 / problem.slot_s, 0.0))
    sol = solver(x0=np.concatenate(x0), lbx=np.concatenate(lbx), ubx=np.concatenate(ubx),
                 lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    stats = solver.stats()
    v = np.asarray(sol["x"]).ravel()
    traj = np.column_stack([v[:nf], v[nf:2 * nf], v[2 * nf:3 * nf]])
    if problem.final_at_end:
        traj = np.vstack([traj, problem.end])
    pw = np.clip(v[3 * nf:3 * nf + N], 0, problem.peak_power_w)
    if pw.mean() > problem.average_power_w:
        pw *= problem.average_power_w / pw.mean()
    ok = bool(stats.get("success", False))
    return problem.objective(traj, pw), ok, str(stats.get("return_status", ""))

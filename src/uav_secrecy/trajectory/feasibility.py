"""Feasibility of a trajectory: the straight line, the least-energy flight and the repair of violations.

Both are part of the trajectory layer (the SCA back ends clean their solutions with
:func:`restore_feasibility`); :mod:`uav_secrecy.initial` re-exports them for the mission-level API.

Example
-------
>>> from uav_secrecy import load_scenario
>>> from uav_secrecy.trajectory import TrajectoryProblem
>>> prob = TrajectoryProblem.from_scenario(load_scenario("paper"))
>>> prob.is_feasible(straight_line(prob), tol_m=1e-9)
True
"""

from __future__ import annotations

import numpy as np

from . import LENGTH_UNIT_M, TrajectoryProblem

__all__ = ["least_energy", "restore_feasibility", "straight_line", "within_budget"]


def straight_line(problem: TrajectoryProblem) -> np.ndarray:
    """Constant-velocity straight flight from start to end, ``(N, 3)`` scaled (the 2D scheme keeps the
    fixed altitude; the endpoint form ends on the end point). Feasible whenever the mission is, and it has the largest
    uniform slack."""
    return problem.complete(problem.table.straight_line())


def least_energy(problem: TrajectoryProblem) -> np.ndarray:
    """The ``(N, 3)`` flight of least propulsion energy (:meth:`uav_secrecy.motion.MotionTable.least_energy`; the
    straight line without an energy budget)."""
    return problem.complete(problem.table.least_energy())


def _speed_excess(problem: TrajectoryProblem, q: np.ndarray) -> np.ndarray:
    table = problem.table
    step = np.diff(np.vstack([table.start[:2], q, table.end[:2]]), axis=0)
    return np.hypot(step[:, 0], step[:, 1]) - table.max_step


def _repair_altitude(problem: TrajectoryProblem, z: np.ndarray) -> np.ndarray:
    """Forward pass clipping each z[n] into the set reachable from z[n-1] that can still reach the end altitude
    within the altitude window: a feasible profile that moves each z[n] only as far as needed."""
    table = problem.table
    n, moves = table.free_slots, table.num_moves
    z0, z1 = float(table.start[2]), float(table.end[2])
    up, down, zmin, zmax, _ = table.axis_limits(2)
    k = np.arange(1, n + 1, dtype=float)
    remaining = moves - k
    lo = np.maximum(zmin, z1 - remaining * up)
    hi = np.minimum(zmax, z1 + remaining * down)
    out = np.empty(n)
    prev = z0
    for i in range(n):
        a = max(lo[i], prev - down)
        b = min(hi[i], prev + up)
        if a > b:  # infeasible mission; keep the closest value
            a = b = 0.5 * (a + b)
        prev = min(max(float(z[i]), a), b)
        out[i] = prev
    return out


def within_budget(problem: TrajectoryProblem, trajectory: np.ndarray) -> np.ndarray:
    """The least blend ``(1 - t) x + t x_E`` toward the least-energy flight ``x_E`` whose propulsion energy is within
    the budget (``t`` doubled from 1e-15 until it is, then bisected); ``trajectory`` itself when it is (or there is no
    budget). Feasible for the motion rows whenever ``trajectory`` is (they are convex and ``x_E`` satisfies them)."""
    energy = problem.table.energy
    x = np.asarray(trajectory, dtype=float)
    if energy is None or problem.energy_j(x) <= energy.budget_j:
        return x
    target = least_energy(problem)

    def fits(t: float) -> bool:
        return problem.energy_j((1.0 - t) * x + t * target) <= energy.budget_j

    hi = 1e-15
    while hi < 1.0 and not fits(hi):
        hi *= 2.0
    hi = min(hi, 1.0)
    lo = 0.5 * hi if hi < 1.0 else 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return (1.0 - hi) * x + hi * target


def restore_feasibility(problem: TrajectoryProblem, trajectory: np.ndarray,
                        threshold_m: float = 1e-9) -> np.ndarray:
    """Remove tiny constraint violations left by a conic solver (every row of :attr:`TrajectoryProblem.table`).

    Horizontal (eq. (13)): if a move exceeds ``V`` by more than ``threshold_m``, return the smallest
    blend ``(1 - t) q + t q_c`` toward the constant-speed straight line ``q_c`` that satisfies every
    move (exact by convexity of the norm: ``t = max excess / (excess + slack)``). Vertical (eq. (14)):
    a forward clipping pass into the reachable altitude intervals (only if something is violated by
    more than ``threshold_m``); the 2D scheme's altitude and the endpoint form's last slot are set exactly. The energy
    budget: :func:`within_budget`.
    """
    table = problem.table
    nf = table.free_slots
    x = np.array(trajectory, dtype=float)[:nf]
    thr = threshold_m / LENGTH_UNIT_M
    g = _speed_excess(problem, x[:, :2])
    if np.any(g > thr):
        qc = table.straight_line()[:, :2]
        slack = -_speed_excess(problem, qc)
        bad = g > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            t_need = np.where(slack[bad] > 0, g[bad] / (g[bad] + slack[bad]), 1.0)
        t = min(1.0, float(np.max(t_need)) * (1.0 + 1e-9) + 1e-15)
        x[:, :2] = (1.0 - t) * x[:, :2] + t * qc
    up, down, zmin, zmax, fixed = table.axis_limits(2)
    if fixed is not None:
        x[:, 2] = fixed
    else:
        full = np.concatenate([[table.start[2]], x[:, 2], [table.end[2]]])
        dz = np.diff(full)
        worst = max(float(np.max(dz - up)), float(np.max(-dz - down)),
                    float(np.max(zmin - x[:, 2], initial=-np.inf)), float(np.max(x[:, 2] - zmax, initial=-np.inf)))
        if worst > thr:
            x[:, 2] = _repair_altitude(problem, x[:, 2])
    return within_budget(problem, problem.complete(x))

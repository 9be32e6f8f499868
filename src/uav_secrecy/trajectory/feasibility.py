"""Feasibility of a trajectory: the constant-speed straight line and the exact repair of tiny violations.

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

__all__ = ["restore_feasibility", "straight_line"]


def straight_line(problem: TrajectoryProblem) -> np.ndarray:
    """Constant-velocity straight flight from start to end, ``(N, 3)`` scaled (the 2D scheme keeps the
    fixed altitude). Feasible whenever the mission is, and it has the largest uniform slack."""
    n = problem.num_slots
    frac = np.arange(1, n + 1, dtype=float) / (n + 1)
    traj = problem.start[None, :] + frac[:, None] * (problem.end - problem.start)[None, :]
    if problem.fixed_altitude is not None:
        traj[:, 2] = problem.fixed_altitude
    return traj


def _speed_excess(problem: TrajectoryProblem, q: np.ndarray) -> np.ndarray:
    full = np.vstack([problem.start[:2], q, problem.end[:2]])
    step = np.diff(full, axis=0)
    return np.hypot(step[:, 0], step[:, 1]) - problem.max_step


def _repair_altitude(problem: TrajectoryProblem, z: np.ndarray) -> np.ndarray:
    """Forward pass clipping each z[n] into the set reachable from z[n-1] that can still reach z[N+1]
    within the altitude window: a feasible profile that moves each z[n] only as far as needed."""
    n = problem.num_slots
    z0, z1 = float(problem.start[2]), float(problem.end[2])
    up, down = problem.max_climb, problem.max_descent
    k = np.arange(1, n + 1, dtype=float)
    remaining = n + 1 - k
    lo = np.maximum(problem.z_min, z1 - remaining * up)
    hi = np.minimum(problem.z_max, z1 + remaining * down)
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


def restore_feasibility(problem: TrajectoryProblem, trajectory: np.ndarray,
                        threshold_m: float = 1e-9) -> np.ndarray:
    """Remove tiny constraint violations left by a conic solver.

    Horizontal (eq. (13)): if a move exceeds ``V`` by more than ``threshold_m``, return the smallest
    blend ``(1 - t) q + t q_c`` toward the constant-speed straight line ``q_c`` that satisfies every
    move (exact by convexity of the norm: ``t = max excess / (excess + slack)``). Vertical (eq. (14)):
    a forward clipping pass into the reachable altitude intervals (only if something is violated by
    more than ``threshold_m``); the 2D scheme's altitude is set exactly.
    """
    x = np.array(trajectory, dtype=float)
    thr = threshold_m / LENGTH_UNIT_M
    g = _speed_excess(problem, x[:, :2])
    if np.any(g > thr):
        qc = straight_line(problem)[:, :2]
        slack = -_speed_excess(problem, qc)
        bad = g > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            t_need = np.where(slack[bad] > 0, g[bad] / (g[bad] + slack[bad]), 1.0)
        t = min(1.0, float(np.max(t_need)) * (1.0 + 1e-9) + 1e-15)
        x[:, :2] = (1.0 - t) * x[:, :2] + t * qc
    if problem.fixed_altitude is not None:
        x[:, 2] = problem.fixed_altitude
    else:
        full = np.concatenate([[problem.start[2]], x[:, 2], [problem.end[2]]])
        dz = np.diff(full)
        worst = max(float(np.max(dz - problem.max_climb)), float(np.max(-dz - problem.max_descent)),
                    float(np.max(problem.z_min - x[:, 2])), float(np.max(x[:, 2] - problem.z_max)))
        if worst > thr:
            x[:, 2] = _repair_altitude(problem, x[:, 2])
    return x

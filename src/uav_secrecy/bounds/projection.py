"""Projection of a box path onto the exact constraints: a small least-squares SOCP (CVXPY + Clarabel), then
:func:`uav_secrecy.trajectory.feasibility.restore_feasibility`. CVXPY is imported on first use only, so importing the
certificate (or ``uav_secrecy.mobile``) does not import it."""

from __future__ import annotations

import numpy as np

from ..trajectory.feasibility import restore_feasibility
from ..trajectory import TrajectoryProblem

__all__ = ["project"]


def project(problem: TrajectoryProblem, target: np.ndarray) -> np.ndarray | None:
    """Feasible trajectory nearest (least squares) to ``target``: a small SOCP, then exact clean-up."""
    import cvxpy as cp   # heavy optional dependency: imported on first use

    n = problem.num_slots
    q = cp.Variable((n, 2))
    s = problem.start[None, :2]
    e = problem.end[None, :2]
    full_q = cp.vstack([s, q, e])
    dq = full_q[1:] - full_q[:-1]
    v = problem.max_step * (1 - 1e-7)
    cons = [cp.norm(dq, 2, axis=1) <= v]
    obj = cp.sum_squares(q - target[:, :2])
    if problem.fixed_altitude is None:
        z = cp.Variable(n)
        full_z = cp.hstack([problem.start[2:3], z, problem.end[2:3]])
        dz = full_z[1:] - full_z[:-1]
        cons += [dz <= problem.max_climb * (1 - 1e-7), -dz <= problem.max_descent * (1 - 1e-7),
                 z >= problem.z_min, z <= problem.z_max]
        obj = obj + cp.sum_squares(z - target[:, 2])
    try:
        cp.Problem(cp.Minimize(obj), cons).solve(solver=cp.CLARABEL)
    except Exception:  # noqa: BLE001 - any solver failure: caller falls back
        return None
    if q.value is None:
        return None
    out = np.empty((n, 3))
    out[:, :2] = q.value
    out[:, 2] = problem.fixed_altitude if problem.fixed_altitude is not None else z.value
    out = restore_feasibility(problem, out)
    return out if problem.is_feasible(out) else None

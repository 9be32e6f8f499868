"""Projection of a box path onto the exact constraints: a small least-squares SOCP solved by Clarabel directly,
then :func:`uav_secrecy.trajectory.feasibility.restore_feasibility`.

The problem is built in Clarabel's standard form (``min 1/2 x'Px + c'x`` s.t. ``Ax + s = b``, ``s`` in a
product of cones) with SciPy sparse matrices, without a modelling layer: CVXPY's import and
canonicalisation were most of the projection's cost inside the certificate. ``tests/test_bounds.py`` checks
the solution against the same problem written in CVXPY. Clarabel and ``scipy.sparse`` are imported on first
use only.
"""

from __future__ import annotations

import numpy as np

from ..trajectory.feasibility import restore_feasibility
from ..trajectory import TrajectoryProblem

__all__ = ["project", "projection_qp"]

#: Fraction of each motion limit kept as a margin, so that the solver's tolerance cannot make a step too long.
LIMIT_MARGIN = 1e-7


def projection_qp(problem: TrajectoryProblem, target: np.ndarray):
    """Clarabel data ``(P, c, A, b, cones)`` of the least-squares projection of ``target`` (``(N, 3)``, scaled).

    Variables ``x = (q[1]x, q[1]y, ..., q[N]x, q[N]y, z[1], ..., z[N])`` (no altitudes for the 2D scheme).
    Objective ``sum_n |q[n] - target_n|^2 (+ (z[n] - target_z)^2)``, halved; constraints: eq. (13)
    ``|q[n+1] - q[n]| <= V`` for ``n = 0..N`` with ``q[0]``, ``q[N+1]`` fixed (``N+1`` second-order cones of
    dimension 3) and, in 3D, eq. (14) ``-V_down <= z[n+1] - z[n] <= V_up`` and ``z_min <= z[n] <= z_max``
    (one nonnegative cone, placed first). Each limit is shrunk by :data:`LIMIT_MARGIN`.
    """
    import clarabel
    from scipy import sparse

    n = problem.num_slots
    three_d = problem.fixed_altitude is None
    nx = 2 * n + (n if three_d else 0)
    keep = 1.0 - LIMIT_MARGIN
    c = -np.concatenate([np.asarray(target[:, :2], float).ravel()] + ([np.asarray(target[:, 2], float)] if three_d
                                                                     else []))
    P = sparse.identity(nx, format="csc")

    # Difference operator on the padded sequence (q[0], q[1..N], q[N+1]): row m is q[m+1] - q[m], m = 0..N.
    m_idx = np.arange(n + 1)
    rows, cols, vals = [], [], []
    for sign, slot in ((1.0, m_idx + 1), (-1.0, m_idx)):   # slot in 0..N+1; 1..N are variables
        inner = (slot >= 1) & (slot <= n)
        rows.append(m_idx[inner])
        cols.append(slot[inner] - 1)
        vals.append(np.full(int(inner.sum()), sign))
    rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    diff = sparse.csc_matrix((vals, (rows, cols)), shape=(n + 1, n))
    const_xy = np.zeros((n + 1, 2))
    const_xy[0] -= problem.start[:2]
    const_xy[n] += problem.end[:2]

    blocks_A, blocks_b, cones = [], [], []
    if three_d:
        const_z = np.zeros(n + 1)
        const_z[0] -= problem.start[2]
        const_z[n] += problem.end[2]
        eye = sparse.identity(n, format="csc")
        # s = b - A x >= 0: dz <= V_up, -dz <= V_down, -z <= -z_min, z <= z_max.
        A_z = sparse.vstack([diff, -diff, -eye, eye], format="csc")
        b_z = np.concatenate([problem.max_climb * keep - const_z, problem.max_descent * keep + const_z,
                              np.full(n, -problem.z_min), np.full(n, problem.z_max)])
        blocks_A.append(sparse.hstack([sparse.csc_matrix((A_z.shape[0], 2 * n)), A_z], format="csc"))
        blocks_b.append(b_z)
        cones.append(clarabel.NonnegativeConeT(A_z.shape[0]))
    # Second-order cones (v, dx, dy): s = b - A x with s_0 = v, s_1 = dx, s_2 = dy, so A = -D on the
    # difference rows and b = the constant part of the difference.
    soc_rows, soc_cols, soc_vals = [], [], []
    for axis in (0, 1):
        d = diff.tocoo()
        soc_rows.append(3 * d.row + 1 + axis)
        soc_cols.append(2 * d.col + axis)
        soc_vals.append(-d.data)
    A_soc = sparse.csc_matrix((np.concatenate(soc_vals), (np.concatenate(soc_rows), np.concatenate(soc_cols))),
                              shape=(3 * (n + 1), nx))
    b_soc = np.empty((n + 1, 3))
    b_soc[:, 0] = problem.max_step * keep
    b_soc[:, 1:] = const_xy
    blocks_A.append(A_soc)
    blocks_b.append(b_soc.ravel())
    cones.extend([clarabel.SecondOrderConeT(3)] * (n + 1))
    A = sparse.vstack(blocks_A, format="csc")
    return P, c, A, np.concatenate(blocks_b), cones


def project(problem: TrajectoryProblem, target: np.ndarray) -> np.ndarray | None:
    """Feasible trajectory nearest (least squares) to ``target`` (``(N, 3)``, scaled): the SOCP of
    :func:`projection_qp`, then exact clean-up; None if the solver fails or the result is not feasible."""
    import clarabel

    P, c, A, b, cones = projection_qp(problem, target)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    try:
        solution = clarabel.DefaultSolver(P, c, A, b, cones, settings).solve()
    except Exception:  # noqa: BLE001 - any solver failure: caller falls back
        return None
    if str(solution.status) not in ("Solved", "AlmostSolved"):
        return None
    x = np.asarray(solution.x)
    n = problem.num_slots
    out = np.empty((n, 3))
    out[:, :2] = x[:2 * n].reshape(n, 2)
    out[:, 2] = problem.fixed_altitude if problem.fixed_altitude is not None else x[2 * n:]
    out = restore_feasibility(problem, out)
    return out if problem.is_feasible(out) else None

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
    """Clarabel data ``(P, c, A, b, cones)`` of the least-squares projection of ``target`` (``(N, 3)``, scaled) onto
    the rows of the problem's motion table (:mod:`uav_secrecy.motion`) over its free slots.

    Variables ``x = (q[1]x, q[1]y, ..., q[n]x, q[n]y, z[1], ..., z[n])`` for the ``n`` free slots (no altitudes when
    the free slots' altitude is fixed, the 2D scheme). Objective ``sum_n |q[n] - target_n|^2 (+ (z[n] - target_z)^2)``,
    halved; constraints: the linear rows (eq. (14): ``-V_down <= z[n+1] - z[n] <= V_up``, ``z_min <= z[n] <= z_max``)
    in one nonnegative cone, placed first, then eq. (13) ``|q[n+1] - q[n]| <= V`` for every move with ``q[0]`` and
    the end fixed (second-order cones of dimension 3). Each move limit is shrunk by :data:`LIMIT_MARGIN`. The energy
    budget is not a conic row: :func:`project` takes it by :func:`~uav_secrecy.trajectory.feasibility.within_budget`.
    """
    import clarabel
    from scipy import sparse

    table = problem.table
    table.require("projection", ("move-norm", "move-linear", "slot-linear", "slot-fixed"), ("move-sum",))
    n = table.free_slots
    fixed = table.axis_limits(2)[4]
    three_d = fixed is None
    nx = 2 * n + (n if three_d else 0)
    keep = 1.0 - LIMIT_MARGIN
    target = np.asarray(target, float)[:n]
    c = -np.concatenate([target[:, :2].ravel()] + ([target[:, 2]] if three_d else []))
    P = sparse.identity(nx, format="csc")

    # Difference operator on the padded sequence (q[0], q[1..n], end): row m is q[m+1] - q[m], m = 0..n.
    m_idx = np.arange(n + 1)
    rows, cols, vals = [], [], []
    for sign, slot in ((1.0, m_idx + 1), (-1.0, m_idx)):   # slot in 0..n+1; 1..n are variables
        inner = (slot >= 1) & (slot <= n)
        rows.append(m_idx[inner])
        cols.append(slot[inner] - 1)
        vals.append(np.full(int(inner.sum()), sign))
    rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    diff = sparse.csc_matrix((vals, (rows, cols)), shape=(n + 1, n))
    const = np.zeros((n + 1, 3))   # the fixed ends' part of each move
    const[0] -= table.start
    const[n] += table.end
    eye = sparse.identity(n, format="csc")

    def columns(coord: int, op):
        """``op`` (rows x n) placed on the variables of one coordinate."""
        if coord < 2:
            op = sparse.csc_matrix(op)
            out = sparse.lil_matrix((op.shape[0], nx))
            out[:, coord:2 * n:2] = op
            return out.tocsc()
        return sparse.hstack([sparse.csc_matrix((op.shape[0], 2 * n)), op], format="csc")

    lin_A, lin_b, soc_rows = [], [], []
    for row in table.rows:
        if row.form in ("move-linear", "slot-linear"):   # s = b - A x >= 0: coef . (D x + const) <= limit
            move = row.form == "move-linear"
            op, limit = (diff, row.limit * keep) if move else (eye, row.limit)
            A_row, b_row = sparse.csc_matrix((op.shape[0], nx)), np.full(op.shape[0], limit)
            for coord in np.flatnonzero(row.coef):
                if coord == 2 and not three_d:
                    b_row = b_row - row.coef[2] * (diff @ np.full(n, fixed) + const[:, 2] if move else fixed)
                    continue
                A_row = A_row + row.coef[coord] * columns(coord, op)
                if move:
                    b_row = b_row - row.coef[coord] * const[:, coord]
            if A_row.nnz:                      # a row on fixed coordinates only is a constant: left out
                lin_A.append(A_row)
                lin_b.append(b_row)
        elif row.form == "move-norm":
            soc_rows.append(row)
    blocks_A, blocks_b, cones = [], [], []
    if lin_A:
        A_lin = sparse.vstack(lin_A, format="csc")
        blocks_A.append(A_lin)
        blocks_b.append(np.concatenate(lin_b))
        cones.append(clarabel.NonnegativeConeT(A_lin.shape[0]))
    # Second-order cones (v, dx, dy): s = b - A x with s_0 = v, s_1 = dx, s_2 = dy, so A = -D on the
    # difference rows and b = the constant part of the difference.
    for row in soc_rows:
        soc_r, soc_c, soc_v = [], [], []
        for axis in (0, 1):
            d = diff.tocoo()
            soc_r.append(3 * d.row + 1 + axis)
            soc_c.append(2 * d.col + axis)
            soc_v.append(-d.data)
        blocks_A.append(sparse.csc_matrix((np.concatenate(soc_v), (np.concatenate(soc_r), np.concatenate(soc_c))),
                                          shape=(3 * (n + 1), nx)))
        b_soc = np.empty((n + 1, 3))
        b_soc[:, 0] = row.limit * keep
        b_soc[:, 1:] = const[:, :2]
        blocks_b.append(b_soc.ravel())
        cones.extend([clarabel.SecondOrderConeT(3)] * (n + 1))
    A = sparse.vstack(blocks_A, format="csc")
    return P, c, A, np.concatenate(blocks_b), cones


def project(problem: TrajectoryProblem, target: np.ndarray) -> np.ndarray | None:
    """Feasible trajectory nearest (least squares) to ``target`` (``(N, 3)``, scaled): the SOCP of
    :func:`projection_qp`, then exact clean-up (the energy budget's too,
    :func:`~uav_secrecy.trajectory.feasibility.restore_feasibility`); None if the solver fails or the result is not
    feasible."""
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
    n = problem.free_slots
    fixed = problem.table.axis_limits(2)[4]
    out = np.empty((n, 3))
    out[:, :2] = x[:2 * n].reshape(n, 2)
    out[:, 2] = fixed if fixed is not None else x[2 * n:]
    out = restore_feasibility(problem, problem.complete(out))
    return out if problem.is_feasible(out) else None

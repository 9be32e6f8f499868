"""Reachable-set geometry of the certificate: per-slot altitude intervals and horizontal bounding boxes,
the box-compatible move rule (``_widths``, ``altitude_moves``), the commensurate altitude grid
(``altitude_box_base``) and the slot windows on the global box grid (``_windows_from_bounds``, ``_offsets``).

The sets are those of the problem's motion table (:attr:`TrajectoryProblem.table`, :mod:`uav_secrecy.motion`) over
its free slots (the endpoint form's last slot is the end point, not a variable): :func:`check_rows` is the
certificate's capability check, which relaxes the energy budget and names it. All lengths are scaled
(``uav_secrecy.trajectory.LENGTH_UNIT_M``).
"""

from __future__ import annotations

import math

import numpy as np

from ..trajectory import TrajectoryProblem
from ..validation import ScenarioError

__all__ = ["altitude_intervals", "check_rows", "lens_bboxes", "disc_bboxes", "altitude_moves", "altitude_box_base",
           "altitude_windows"]


def check_rows(problem: TrajectoryProblem) -> list:
    """The certificate's capability check on the motion table: the box DP takes the speed rows on the horizontal
    move and single-coordinate altitude rows (move limits, window, fixed value; the endpoint slot), and relaxes the
    energy budget (dropping a constraint keeps the bound valid). Returns the relaxed rows; a one-line
    :class:`ScenarioError` for any other row."""
    table = problem.table
    relaxed = table.require("certificate", ("move-norm", "move-linear", "slot-linear", "slot-fixed"), ("move-sum",))
    for row in table.rows:
        coef = getattr(row, "coef", None)
        if (row.form == "move-norm" and tuple(row.coords) != (0, 1)) or \
                (coef is not None and np.any(coef[:2] != 0.0)) or \
                (row.form == "slot-fixed" and row.which == "free" and tuple(row.coords) != (2,)):
            raise ScenarioError(row.key, "the certificate's box DP takes horizontal speed rows and altitude rows "
                                         "only; bound a problem without this row")
    return relaxed


def altitude_intervals(problem: TrajectoryProblem) -> tuple[np.ndarray, np.ndarray]:
    """Exact reachable altitude interval ``[lo_n, hi_n]`` of every free slot (scaled)."""
    return problem.table.altitude_intervals()


def lens_bboxes(problem: TrajectoryProblem) -> np.ndarray:
    """``(N, 4)`` conservative bounding boxes ``(x0, x1, y0, y1)`` (scaled) of the exact horizontal reachable
    sets ``disc(q[0], nV) ∩ disc(q[N+1], (N+1-n)V)`` (same radius slack as the masks, plus a 1e-5 m margin).

    The extreme point of the intersection of two discs in an axis direction is that disc's own extreme
    point when it lies in the other disc, or one of the two circle intersection points."""
    n_slots = problem.free_slots
    v = problem.table.max_step
    s = np.asarray(problem.start[:2], float)
    e = np.asarray(problem.end[:2], float)
    d = float(np.hypot(*(e - s)))
    out = np.empty((n_slots, 4))
    eps = 1e-12
    tol = 1e-9
    dirs = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    for i in range(n_slots):
        r1 = (i + 1) * v * (1 + eps) + eps
        r2 = (n_slots - i) * v * (1 + eps) + eps
        cand = []
        for c, r, o, ro in ((s, r1, e, r2), (e, r2, s, r1)):
            for u in dirs:
                p = c + r * u
                if np.hypot(*(p - o)) <= ro * (1 + tol) + tol:
                    cand.append(p)
        if d > 0:
            u = (e - s) / d
            a = (d * d + r1 * r1 - r2 * r2) / (2 * d)
            h2 = r1 * r1 - a * a
            if h2 >= -tol and abs(a) <= r1 * (1 + tol) + tol:
                hh = math.sqrt(max(h2, 0.0))
                m = s + a * u
                perp = np.array([-u[1], u[0]])
                cand += [m + hh * perp, m - hh * perp]
        if not cand:   # cannot happen for a feasible mission; keep the full discs' box intersection
            cand = [np.maximum(s - r1, e - r2), np.minimum(s + r1, e + r2)]
        c = np.array(cand)
        margin = 1e-7 + 1e-9 * (1.0 + float(np.max(np.abs(c))) + r1 + r2)   # >= is_feasible's 1e-6 m
        out[i] = [c[:, 0].min() - margin, c[:, 0].max() + margin, c[:, 1].min() - margin, c[:, 1].max() + margin]
    return out


def _widths(v_over_h: float) -> np.ndarray:
    """W[d] = largest |dx| (cells) allowed with |dy| = d (-1: none), for boxes of side h, step V = v_over_h h:
    boxes (dx, dy) apart contain points within V iff (max(|dx|-1,0))^2 + (max(|dy|-1,0))^2 <= (V/h)^2."""
    r = int(math.floor(v_over_h * (1 + 1e-12) + 1e-12)) + 1
    out = np.empty(r + 1, dtype=np.int64)
    for d in range(r + 1):
        m = max(d - 1, 0)
        rem = v_over_h * v_over_h * (1 + 1e-12) - m * m
        out[d] = -1 if rem < 0 else int(math.floor(math.sqrt(rem) + 1e-12)) + 1
    return out


def altitude_moves(step: float, hz: float) -> int:
    """Largest change of altitude-box index in one slot when the climb (or descent) per slot is ``step``.

    Altitudes are mapped to boxes by ``floor((z - z_min) / hz)`` (one box per point), so
    ``z' <= z + step`` gives ``k' - k <= ceil(step / hz)``: exactly ``step / hz`` boxes when that is an
    integer (no relaxation of the climb rate at all), one box more than ``floor`` otherwise. The factor
    ``1 + 1e-12`` rounds the ratio up, which keeps the count valid under floating point; the grid of
    :func:`altitude_box_base` makes the ratio ``m / (1 + 1e-9)`` so that it still gives ``m``.
    """
    if step <= 0.0:
        return 0
    return int(math.ceil(step / hz * (1.0 + 1e-12)))


def altitude_box_base(climb: float, descent: float, z_range: float, h: float) -> float:
    """Coarsest altitude box height: ``q * 2**k`` with ``q`` a common divisor of the climb and descent steps
    per slot (their ratio matched by small integers ``p_u / p_d``, ``p <= 16``; else the smaller step), so
    that at every level with ``hz <= q`` both :func:`altitude_moves` counts are exact; ``k`` makes the box
    about ``max(z_range / 8, min(h, z_range))``. ``q`` carries a ``1 + 1e-9`` factor (see ``altitude_moves``).
    """
    steps = [c for c in (climb, descent) if c > 0.0]
    if not steps or z_range <= 0.0:
        return max(z_range, 1e-9)
    q = min(steps)
    if len(steps) == 2:
        for pd in range(1, 17):
            pu = climb / descent * pd
            if round(pu) >= 1 and abs(pu - round(pu)) <= 1e-9 * max(pu, 1.0):
                q = climb / round(pu)
                break
    q *= 1.0 + 1e-9
    target = max(z_range / 8.0, min(h, z_range))
    while q < target:
        q *= 2.0
    while q > 2.0 * target:
        q *= 0.5
    return q


def disc_bboxes(problem: TrajectoryProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(lo_x, hi_x, lo_y, hi_y)`` per slot: the bounding box of the two discs' bounding boxes
    ``disc(q[0], nV)`` and ``disc(q[N+1], (N+1-n)V)`` (the initial windows; the exact sets are masked)."""
    n_slots = problem.free_slots
    start, end = problem.start, problem.end
    n = np.arange(1, n_slots + 1, dtype=float)
    v = problem.table.max_step
    rs = n * v
    re = (n_slots + 1 - n) * v
    lo_x = np.maximum(start[0] - rs, end[0] - re)
    hi_x = np.minimum(start[0] + rs, end[0] + re)
    lo_y = np.maximum(start[1] - rs, end[1] - re)
    hi_y = np.minimum(start[1] + rs, end[1] + re)
    return lo_x, hi_x, lo_y, hi_y


def altitude_windows(zlo: np.ndarray, zhi: np.ndarray, gz0: float, hz: float, nzg: int,
                     fixed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Altitude box index range ``[k0, k1)`` per slot covering ``[zlo, zhi]`` on boxes of height ``hz`` from
    ``gz0`` (``nzg`` boxes in all); one box per slot when the altitude is fixed."""
    n_slots = zlo.shape[0]
    if fixed:
        return np.zeros(n_slots, np.int64), np.ones(n_slots, np.int64)
    k0 = np.clip(np.floor((zlo - gz0) / hz - 1e-9).astype(np.int64), 0, nzg - 1)
    k1 = np.clip(np.ceil((zhi - gz0) / hz + 1e-9).astype(np.int64), 1, nzg)
    k1 = np.maximum(k1, k0 + 1)
    return k0, k1


def _windows_from_bounds(lo_x, hi_x, lo_y, hi_y, lo_k, hi_k, gx0, gy0, h):
    """``(N, 6)`` windows ``(ix0, iy0, iz0, nx, ny, nz)`` covering the given per-slot bounds, one box margin."""
    n = lo_x.shape[0]
    win = np.zeros((n, 6), dtype=np.int64)
    win[:, 0] = np.maximum(np.floor((lo_x - gx0) / h).astype(np.int64) - 1, 0)
    win[:, 1] = np.maximum(np.floor((lo_y - gy0) / h).astype(np.int64) - 1, 0)
    win[:, 3] = np.maximum(np.ceil((hi_x - gx0) / h).astype(np.int64) + 1 - win[:, 0], 1)
    win[:, 4] = np.maximum(np.ceil((hi_y - gy0) / h).astype(np.int64) + 1 - win[:, 1], 1)
    win[:, 2] = lo_k
    win[:, 5] = np.maximum(hi_k - lo_k, 1)
    return win


def _offsets(win: np.ndarray) -> np.ndarray:
    """``(N + 1,)`` first flat cell of every window (and the total)."""
    sizes = win[:, 3] * win[:, 4] * win[:, 5]
    return np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)

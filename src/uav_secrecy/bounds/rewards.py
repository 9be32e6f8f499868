"""Per-box reward bounds of the certificate (numba): ``phi`` (the per-slot Lagrangian reward) and its upper
bounds over a box (the interval and second-order bounds of ``cell_bound_rect``, tightened by branch and bound
in ``refined_bound_rect``), with the point values that decide the splits. :mod:`uav_secrecy.bounds.kernels`
applies them to every box of a level; ``docs/bounds.md`` has the soundness argument.

The gain law is data (``law``, the channel model's record): the box ranges of the gains, their values and
log-gradients at a point and the curvature bounds of their logarithms over a box all come from
:mod:`uav_secrecy.channels.compiled`; a law whose curvature bound is infinite over a box (a kink there) gets
the interval bound alone on that box.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..channels.compiled import box_bounds, gain, log_gain_grad
from ..gains_jit import rect_sq_distance_range as _rect_dist2
from ..power_kernels import slot_power

LN2 = math.log(2.0)


@njit(cache=True, fastmath=False)
def phi(a, b, nu, pmax):
    """``max_{0<=p<=pmax} log2(1+ap) - log2(1+bp) - nu p`` with ``[.]^+``: the per-slot Lagrangian reward.

    The maximiser is eq. (28) (:func:`uav_secrecy.power_kernels.slot_power`, ``P_peak`` when ``nu <= 0``); the value
    is clipped at zero (a slot may always transmit nothing)."""
    p = slot_power(a, b, nu, pmax)
    if p <= 0.0:
        return 0.0
    # log(1 + ap) - log(1 + bp) = log1p((a - b) p / (1 + bp)): one logarithm
    v = math.log1p((a - b) * p / (1.0 + b * p)) / LN2 - nu * p
    return v if v > 0.0 else 0.0


@njit(cache=True, inline="always")
def _phi_minus_log_ratio(a, b, nu, pmax):
    """``phi_nu(a, b) - log2(a / b)`` for ``a, b > 0``: ``max(g(p*), g(0))`` with
    ``g(p) = log2((1/a + p) / (1/b + p)) - nu p`` and ``p*`` the maximiser of eq. (28) (subtracting the
    constant ``log2(a/b)`` keeps the maximiser; ``p = 0`` is the ``[.]^+`` of ``phi``). Two logarithms
    instead of four."""
    g0 = math.log(b / a) / LN2
    p = slot_power(a, b, nu, pmax)
    if p <= 0.0:
        return g0
    g = math.log((1.0 / a + p) / (1.0 / b + p)) / LN2 - nu * p
    return g if g > g0 else g0


@njit(cache=True)
def phi_vec(a, b, nu, pmax):
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        out[i] = phi(a[i], b[i], nu, pmax)
    return out


@njit(cache=True)
def cell_bound(cx, cy, cz, hx, hz, recv, eav, colluding, law, nu, pmax):
    """Rigorous upper bound of phi_nu(a(x), b(x)) over the box centre (cx,cy,cz), half-widths (hx,hx,hz).

    min of (B1) the interval bound phi(a_hi, b_lo), (B2) the log-ratio bound
    l_hi + [phi(a_lo, b_hi) - log2(a_lo/b_hi)] with l_hi from a second-order Taylor bound of
    log2 a - log2 b~ over the box (b~ = g_j* for non-colluding, the sum for colluding), and (B3) the
    mean-value bound along log a and log b~ (:func:`_log_gain_bound`).
    """
    return cell_bound_rect(cx, cy, cz, hx, hx, hz, recv, eav, colluding, law, nu, pmax)


@njit(cache=True, inline="always")
def _node_offset(nodes, i):
    """Worst-case distance offset of node ``i`` (rows ``(x, y[, offset])``; 0 without the third column)."""
    return nodes[i, 2] if nodes.shape[1] > 2 else 0.0


@njit(cache=True, inline="always")
def _effective(n2, f2, off):
    """Nearest / farthest squared horizontal distance of a box to a node moved by its uncertainty offset."""
    if off == 0.0:
        return n2, f2
    hn = math.sqrt(n2) + off
    hf = math.sqrt(f2) + off
    hn = hn if hn > 0.0 else 0.0
    hf = hf if hf > 0.0 else 0.0
    return hn * hn, hf * hf


@njit(cache=True, inline="always")
def _centre_gain(cx, cy, cz, nodes, k, law):
    """Gain of node ``k`` at the point ``(cx, cy, cz)`` and its gradient there: ``(g, dg_dx, dg_dy, dg_dz)``,
    ``grad g = g grad log g`` from the law (no uncertainty offset)."""
    ex = cx - nodes[k, 0]
    ey = cy - nodes[k, 1]
    g, a, c = log_gain_grad(law, ex * ex + ey * ey, cz)
    t = g * a
    return g, t * ex, t * ey, g * c


@njit(cache=True, inline="always")
def _centre_total(cx, cy, cz, nodes, law, strongest):
    """Sum over ``nodes`` (or, with ``strongest``, the largest) of the gain at the point ``(cx, cy, cz)``, with
    its gradient: ``(g, dg_dx, dg_dy, dg_dz)`` (zeros without nodes)."""
    g = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    for k in range(nodes.shape[0]):
        gk, dx, dy, dz = _centre_gain(cx, cy, cz, nodes, k, law)
        if not strongest:
            g += gk
            gx += dx
            gy += dy
            gz += dz
        elif gk > g:
            g, gx, gy, gz = gk, dx, dy, dz
    return g, gx, gy, gz


@njit(cache=True, inline="always")
def _summed_gains(cx, cy, cz, hx, hy, zlo, zhi, nodes, law):
    """Sums over ``nodes`` for a box: the largest and smallest gain on it (nearest / farthest effective
    distance, the law's box range), the gain at the centre ``(cx, cy, cz)`` and its gradient, the largest of the
    nodes' curvature bounds of ``log g_k`` over the box (upper, lower, norm, squared gradient; the law's
    ``box_log_curvature``), and the extent along x, y, z of the nodes' ``grad log g_k`` at the centre (for
    :func:`_log_sum_curvature`).

    Output: ``(g_hi, g_lo, g_c, dg_dx, dg_dy, dg_dz, up, down, norm, grad2, ext_x, ext_y, ext_z)``.
    """
    g_hi = 0.0
    g_lo = 0.0
    g_c = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    up = 0.0
    down = 0.0
    norm = 0.0
    grad2 = 0.0
    x_lo = y_lo = z_lo = np.inf
    x_hi = y_hi = z_hi = -np.inf
    for k in range(nodes.shape[0]):
        n2, f2 = _rect_dist2(cx, cy, hx, hy, nodes[k, 0], nodes[k, 1])
        n2, f2 = _effective(n2, f2, _node_offset(nodes, k))
        lo, hi, cu, cd, cn, cg = box_bounds(law, n2, f2, zlo, zhi)
        g_hi += hi
        g_lo += lo
        up = max(up, cu)
        down = max(down, cd)
        norm = max(norm, cn)
        grad2 = max(grad2, cg)
        g, dx, dy, dz = _centre_gain(cx, cy, cz, nodes, k, law)
        g_c += g
        gx += dx
        gy += dy
        gz += dz
        ux, uy, uz = dx / g, dy / g, dz / g
        x_lo, x_hi = min(x_lo, ux), max(x_hi, ux)
        y_lo, y_hi = min(y_lo, uy), max(y_hi, uy)
        z_lo, z_hi = min(z_lo, uz), max(z_hi, uz)
    return g_hi, g_lo, g_c, gx, gy, gz, up, down, norm, grad2, x_hi - x_lo, y_hi - y_lo, z_hi - z_lo


@njit(cache=True, inline="always")
def _log_sum_curvature(up, norm, grad2, ext_x, ext_y, ext_z, r2):
    """Largest eigenvalue of the Hessian of ``log sum_k g_k`` over a box (half-diagonal squared ``r2``) from
    the nodes' bounds over the box (``up`` of the largest eigenvalue of ``Hess log g_k``, ``norm`` of its
    norm, ``grad2`` of ``|grad log g_k|^2``) and :func:`_summed_gains`' extents of the ``X_k = grad log g_k``
    at the centre: ``Hess log sum g = sum_k w_k Hess log g_k + Cov_w(X_k)``; the first term is at most ``up``,
    the covariance's largest eigenvalue at most ``max |X_k|^2 <= grad2`` and, by Popoviciu's inequality, at
    most a quarter of the squared diameter of the ``X_k``. Over the box each ``X_k`` moves by at most ``norm``
    times the distance, which widens each extent by twice that. (Free space: ``up = norm = alpha / d^2``,
    ``grad2 = alpha^2 / d^2`` at the nearest distance.)"""
    grow = 2.0 * norm * math.sqrt(r2)
    diam2 = (ext_x + grow) ** 2 + (ext_y + grow) ** 2 + (ext_z + grow) ** 2
    cov = grad2
    if 0.25 * diam2 < cov:
        cov = 0.25 * diam2
    return up + cov


@njit(cache=True)
def cell_bound_rect(cx, cy, cz, hx, hy, hz, recv, eav, colluding, law, nu, pmax):
    """:func:`cell_bound` for a box of half-widths (hx, hy, hz).

    Node rows may carry a third column, the worst-case distance offset over the node's uncertainty disk
    (:func:`uav_secrecy.gains.sq_distance_offset`): the interval bound (B1) then uses the effective
    nearest / farthest distances, which is sound because the worst-case gains are monotone in them; the
    second-order bounds (B2, B3) assume the nodes' own distances and are not used (robust problems get B1
    alone).
    """
    return _bound_parts(cx, cy, cz, hx, hy, hz, recv, eav, colluding, law, nu, pmax)[0]


@njit(cache=True, inline="always")
def _bound_parts(cx, cy, cz, hx, hy, hz, recv, eav, colluding, law, nu, pmax):
    """:func:`cell_bound_rect` and what it computed at the box centre, for :func:`_bound_and_lower`:
    ``(bound, a, b, la_x - lb_x, la_y - lb_y, la_z - lb_z, has_centre)`` with ``a`` the receivers' gain sum
    at the centre, ``b`` the eavesdroppers' (sum, or the strongest there), ``l*`` the gradients of their
    logarithms; ``has_centre`` is False (and the rest zeros) with no eavesdropper or uncertainty offsets."""
    zlo = cz - hz
    zhi = cz + hz
    K = recv.shape[0]
    J = eav.shape[0]
    robust = False
    for k in range(K):
        if _node_offset(recv, k) != 0.0:
            robust = True
    for j in range(J):
        if _node_offset(eav, j) != 0.0:
            robust = True
    (a_hi, a_lo, a_c, gax, gay, gaz, up_a, _, norm_a, grad2_a, ex_x, ex_y,
     ex_z) = _summed_gains(cx, cy, cz, hx, hy, zlo, zhi, recv, law)
    if J == 0:
        v0 = phi(a_hi, 0.0, nu, pmax)
        return v0 + 1e-12 * (1.0 + v0), 0.0, 0.0, 0.0, 0.0, 0.0, False
    if colluding:
        b_hi, b_lo, b_c, gbx, gby, gbz, _, hv, _, _, _, _, _ = _summed_gains(cx, cy, cz, hx, hy, zlo, zhi, eav, law)
    else:
        b_lo = 0.0
        b_hi = 0.0
        b_c = -1.0
        gbx = gby = gbz = hv = 0.0
        for j in range(J):   # the box's range of the largest gain; the strongest eavesdropper at the centre
            n2, f2 = _rect_dist2(cx, cy, hx, hy, eav[j, 0], eav[j, 1])
            n2, f2 = _effective(n2, f2, _node_offset(eav, j))
            gl, gh, _, down, _, _ = box_bounds(law, n2, f2, zlo, zhi)
            if gh > b_hi:
                b_hi = gh
            if gl > b_lo:
                b_lo = gl
            g, dx, dy, dz = _centre_gain(cx, cy, cz, eav, j, law)
            if g > b_c:
                b_c, gbx, gby, gbz, hv = g, dx, dy, dz, down
    b1 = phi(a_hi, b_lo, nu, pmax)
    # gradients of log a and log b~ at the centre, and the largest curvatures over the box of log a
    # (_log_sum_curvature) and of -log b~ (the largest of the nodes' own for a sum too: the covariance term of
    # the Hessian of a log-sum is positive semidefinite, and only this side enters B2, B3); a kink in the box
    # (an infinite bound) leaves B1
    hu = _log_sum_curvature(up_a, norm_a, grad2_a, ex_x, ex_y, ex_z, hx * hx + hy * hy + hz * hz)
    if robust or not (hu < np.inf and hv < np.inf):
        return b1 + 1e-12 * (1.0 + b1), 0.0, 0.0, 0.0, 0.0, 0.0, False
    ux, uy, uz = gax / a_c, gay / a_c, gaz / a_c
    vx, vy, vz = gbx / b_c, gby / b_c, gbz / b_c
    r2 = hx * hx + hy * hy + hz * hz
    # B2: log-ratio with second-order remainder, in bits.
    dlx = ux - vx
    dly = uy - vy
    dlz = uz - vz
    lx = dlx / LN2
    ly = dly / LN2
    lz = dlz / LN2
    hess = (hu + hv) / LN2
    l_hi = math.log(a_c / b_c) / LN2 + abs(lx) * hx + abs(ly) * hy + abs(lz) * hz + 0.5 * hess * r2
    b2 = l_hi + _phi_minus_log_ratio(a_lo, b_hi, nu, pmax)
    v = b1 if b1 < b2 else b2
    # B3: the mean-value bound along the log-gains (first order exact; tight where B2's power term is loose)
    b3 = _log_gain_bound(a_c, b_c, ux, uy, uz, vx, vy, vz, hx, hy, hz, hu, hv, r2, nu, pmax)
    if b3 < v:
        v = b3
    if v < 0.0:
        v = 0.0
    return v + 1e-12 * (1.0 + v), a_c, b_c, dlx, dly, dlz, True


@njit(cache=True, inline="always")
def _spread(s_lo, s_hi, t_lo, t_hi, u, w):
    """``max |s u - t w|`` over ``s in [s_lo, s_hi]``, ``t in [t_lo, t_hi]`` (linear in ``(s, t)``: a corner)."""
    m = abs(s_lo * u - t_lo * w)
    m = max(m, abs(s_lo * u - t_hi * w))
    m = max(m, abs(s_hi * u - t_lo * w))
    return max(m, abs(s_hi * u - t_hi * w))


@njit(cache=True, inline="always")
def _log_gain_bound(a_c, b_c, ux, uy, uz, vx, vy, vz, hx, hy, hz, hu, hv, r2, nu, pmax):
    """(B3) Upper bound of ``phi_nu(a(x), b(x))`` over the box of half-widths ``(hx, hy, hz)`` from the centre
    values ``a_c, b_c``, the gradients ``u = grad log a``, ``v = grad log b~`` there and bounds ``hu, hv`` of the
    largest eigenvalues of ``Hess log a`` and ``-Hess log b~`` over the box (``r2``: the squared half-diagonal);
    ``docs/bounds.md`` has the argument.

    With ``G(u, v) = phi(e^u, e^v)`` (increasing in ``u``, decreasing in ``v``):
    ``log a(x) <= U = log a_c + 0.5 hu r2 + u.d`` and ``log b(x) >= log b~(x) >= V = log b_c - 0.5 hv r2 + v.d``
    for ``x = centre + d``, so ``phi(a(x), b(x)) <= G(U, V)``. Along the segment from ``d = 0`` the derivative of
    ``G(U, V)`` is ``(s_a u - s_b v).d / ln 2`` with ``s_a = a p*/(1 + a p*)``, ``s_b = b p*/(1 + b p*)`` at
    that point (envelope theorem; ``p*`` eq. (28)); ``p*`` is non-decreasing in ``a`` and non-increasing in
    ``b``, so ``s_a`` and ``s_b`` lie in ranges taken at the corners of the ``(U, V)`` rectangle, and the
    increase is at most ``sum_i h_i max |s_a u_i - s_b v_i| / ln 2``."""
    a0 = a_c * math.exp(0.5 * hu * r2)
    b0 = b_c * math.exp(-0.5 * hv * r2)
    du = abs(ux) * hx + abs(uy) * hy + abs(uz) * hz
    dv = abs(vx) * hx + abs(vy) * hy + abs(vz) * hz
    ea = math.exp(du)
    eb = math.exp(dv)
    a_hi = a0 * ea
    a_lo = a0 / ea
    b_hi = b0 * eb
    b_lo = b0 / eb
    p_hi = slot_power(a_hi, b_lo, nu, pmax)   # the largest p* over the rectangle
    p_lo = slot_power(a_lo, b_hi, nu, pmax)   # the smallest
    sa_hi = a_hi * p_hi / (1.0 + a_hi * p_hi)
    sa_lo = a_lo * p_lo / (1.0 + a_lo * p_lo)
    sb_hi = b_hi * p_hi / (1.0 + b_hi * p_hi)   # b p* is at most b_hi p_hi and at least b_lo p_lo
    sb_lo = b_lo * p_lo / (1.0 + b_lo * p_lo)
    lin = (_spread(sa_lo, sa_hi, sb_lo, sb_hi, ux, vx) * hx + _spread(sa_lo, sa_hi, sb_lo, sb_hi, uy, vy) * hy
           + _spread(sa_lo, sa_hi, sb_lo, sb_hi, uz, vz) * hz)
    return phi(a0, b0, nu, pmax) + lin / LN2


@njit(cache=True)
def point_value(x, y, z, recv, eav, colluding, law, nu, pmax):
    """``phi_nu(a, b)`` at the point ``(x, y, z)``: the reward of a UAV there (a lower bound of a box's
    maximum when the point is in the box). Uncertainty offsets are taken as in the interval bound."""
    a = 0.0
    for k in range(recv.shape[0]):
        dx = x - recv[k, 0]
        dy = y - recv[k, 1]
        h2, _ = _effective(dx * dx + dy * dy, 0.0, _node_offset(recv, k))
        a += gain(law, h2, z)
    b = 0.0
    for j in range(eav.shape[0]):
        dx = x - eav[j, 0]
        dy = y - eav[j, 1]
        h2, _ = _effective(dx * dx + dy * dy, 0.0, _node_offset(eav, j))
        g = gain(law, h2, z)
        if colluding:
            b += g
        elif g > b:
            b = g
    return phi(a, b, nu, pmax)


@njit(cache=True)
def _ascent_value(cx, cy, cz, hx, hy, hz, recv, eav, colluding, law, nu, pmax):
    """The best of :func:`point_value` at the box centre and at the box corner the gradient of
    ``log a - log b`` at the centre points to (``b``: the sum, or the strongest eavesdropper there): a cheap
    lower bound of the box maximum, close to it where the reward is nearly linear over the box."""
    a, ax, ay, az = _centre_total(cx, cy, cz, recv, law, False)
    b, bx, by, bz = _centre_total(cx, cy, cz, eav, law, not colluding)
    lx = ax / a - (bx / b if b > 0.0 else 0.0)
    ly = ay / a - (by / b if b > 0.0 else 0.0)
    lz = az / a - (bz / b if b > 0.0 else 0.0)
    v0 = point_value(cx, cy, cz, recv, eav, colluding, law, nu, pmax)
    v1 = _corner_value(cx, cy, cz, hx, hy, hz, lx, ly, lz, recv, eav, colluding, law, nu, pmax)
    return v0 if v0 > v1 else v1


@njit(cache=True, inline="always")
def _corner_value(cx, cy, cz, hx, hy, hz, lx, ly, lz, recv, eav, colluding, law, nu, pmax):
    """:func:`point_value` at the box corner the direction ``(lx, ly, lz)`` (the gradient of
    ``log a - log b`` at the centre) points to."""
    x = cx + (hx if lx > 0.0 else -hx)
    y = cy + (hy if ly > 0.0 else -hy)
    z = cz + (hz if lz > 0.0 else -hz)
    return point_value(x, y, z, recv, eav, colluding, law, nu, pmax)


@njit(cache=True, inline="always")
def _bound_and_lower(cx, cy, cz, hx, hy, hz, recv, eav, colluding, law, nu, pmax):
    """``(cell_bound_rect, _ascent_value)`` of a box, the point value at the centre and the ascent direction
    taken from what the bound computed there (the same numbers: the same gains, summed in the same order),
    so only the corner's point value is new; without them (no eavesdropper, uncertainty offsets, a kink) the
    plain :func:`_ascent_value`."""
    ub, a, b, dlx, dly, dlz, ok = _bound_parts(cx, cy, cz, hx, hy, hz, recv, eav, colluding, law, nu, pmax)
    if not ok:
        return ub, _ascent_value(cx, cy, cz, hx, hy, hz, recv, eav, colluding, law, nu, pmax)
    v0 = phi(a, b, nu, pmax)
    v1 = _corner_value(cx, cy, cz, hx, hy, hz, dlx, dly, dlz, recv, eav, colluding, law, nu, pmax)
    return ub, (v0 if v0 > v1 else v1)


@njit(cache=True)
def refined_bound_rect(cx, cy, cz, hx, hy, hz, recv, eav, colluding, law, nu, pmax, eps, max_depth):
    """Upper bound of phi_nu over a box, tightened by splitting it where :func:`cell_bound_rect` is loose.

    Branch and bound on the box alone: a box whose bound exceeds the best point value found so far
    (:func:`_ascent_value` of the boxes seen, a lower bound of the maximum) by more than ``eps`` (bits) is
    split in two along every side of positive width, down to ``max_depth`` splits. The result is the largest
    bound of the leaves, which partition the box: ``>=`` the maximum over the box (each leaf bound is),
    and within ``eps`` of the maximum where no leaf stopped at ``max_depth``; the smaller of that and the
    unsplit bound is returned (both are bounds over the box).
    """
    if max_depth <= 0:
        return cell_bound_rect(cx, cy, cz, hx, hy, hz, recv, eav, colluding, law, nu, pmax)
    ub, lo = _bound_and_lower(cx, cy, cz, hx, hy, hz, recv, eav, colluding, law, nu, pmax)
    if ub <= lo + eps:
        return ub
    cap = 8 * max_depth + 8
    stack = np.empty((cap, 8))
    stack[0, 0] = cx
    stack[0, 1] = cy
    stack[0, 2] = cz
    stack[0, 3] = hx
    stack[0, 4] = hy
    stack[0, 5] = hz
    stack[0, 6] = 0.0
    stack[0, 7] = ub
    top = 1
    result = -np.inf
    while top > 0:
        top -= 1
        b = stack[top, 7]
        depth = int(stack[top, 6])
        if b <= lo + eps or depth >= max_depth:
            if b > result:
                result = b
            continue
        bx, by, bz = stack[top, 0], stack[top, 1], stack[top, 2]
        wx, wy, wz = stack[top, 3], stack[top, 4], stack[top, 5]
        nxs = 2 if wx > 0.0 else 1
        nys = 2 if wy > 0.0 else 1
        nzs = 2 if wz > 0.0 else 1
        qx = 0.5 * wx if nxs == 2 else wx
        qy = 0.5 * wy if nys == 2 else wy
        qz = 0.5 * wz if nzs == 2 else wz
        # ``lo`` is read only when a box of depth < max_depth is popped: children at max_depth with nothing
        # left below them on the stack (always so for max_depth = 1) need no point values (same result)
        need_lo = depth + 1 < max_depth or top > 0
        for i in range(nxs):
            for j in range(nys):
                for k in range(nzs):
                    x = bx + (i - 0.5) * wx if nxs == 2 else bx
                    y = by + (j - 0.5) * wy if nys == 2 else by
                    z = bz + (k - 0.5) * wz if nzs == 2 else bz
                    if need_lo:
                        cb, v = _bound_and_lower(x, y, z, qx, qy, qz, recv, eav, colluding, law, nu, pmax)
                        if v > lo:
                            lo = v
                    else:
                        cb = cell_bound_rect(x, y, z, qx, qy, qz, recv, eav, colluding, law, nu, pmax)
                    stack[top, 0] = x
                    stack[top, 1] = y
                    stack[top, 2] = z
                    stack[top, 3] = qx
                    stack[top, 4] = qy
                    stack[top, 5] = qz
                    stack[top, 6] = depth + 1.0
                    stack[top, 7] = cb
                    top += 1
    # a leaf's second-order bound, taken about its own centre, can exceed the whole box's: both are bounds
    return result if result < ub else ub

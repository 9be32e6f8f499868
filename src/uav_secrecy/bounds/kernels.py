"""Compiled kernels of the certificate (numba): the per-slot reward ``phi``, per-box reward bounds, slot masks,
the union/gather of box rewards and the max-dilation DP pass.

Every kernel works on flat arrays of *windows*: ``win[n] = (ix0, iy0, iz0, nx, ny, nz)`` is slot ``n``'s box
window on the global grid (origin ``(gx0, gy0, gz0)``, box side ``h``, height ``hz``), ``offs[n]`` its first
cell in the flat arrays (``active`` mask, rewards, values); cells are ordered ``(k, j, i)`` (altitude, y, x).
The geometry that builds the windows is :mod:`uav_secrecy.bounds.geometry`; the level loop is
:mod:`uav_secrecy.bounds.dp`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..gains_jit import gain_from_sq as _gain
from ..gains_jit import rect_sq_distance_range as _rect_dist2
from ..gains_jit import sq_distance
from ..power_kernels import slot_power

LN2 = math.log(2.0)
NEG = -np.inf
PAR_CELLS = 20_000   # windows at least this large are dilated in parallel (numba threads)


@njit(cache=True, fastmath=False)
def phi(a, b, nu, pmax):
    """``max_{0<=p<=pmax} log2(1+ap) - log2(1+bp) - nu p`` with ``[.]^+``: the per-slot Lagrangian reward.

    The maximiser is eq. (28) (:func:`uav_secrecy.power_kernels.slot_power`, ``P_peak`` when ``nu <= 0``); the value
    is clipped at zero (a slot may always transmit nothing)."""
    p = slot_power(a, b, nu, pmax)
    if p <= 0.0:
        return 0.0
    v = (math.log1p(a * p) - math.log1p(b * p)) / LN2 - nu * p
    return v if v > 0.0 else 0.0


@njit(cache=True)
def phi_vec(a, b, nu, pmax):
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        out[i] = phi(a[i], b[i], nu, pmax)
    return out


@njit(cache=True)
def _box_dist2(cx, cy, hx, wx, wy):
    """(nearest, farthest) squared horizontal distance from the square of centre (cx, cy), half-width hx."""
    return _rect_dist2(cx, cy, hx, hx, wx, wy)


@njit(cache=True)
def cell_bound(cx, cy, cz, hx, hz, recv, eav, colluding, alpha, rho, nu, pmax):
    """Rigorous upper bound of phi_nu(a(x), b(x)) over the box centre (cx,cy,cz), half-widths (hx,hx,hz).

    min of (B1) the interval bound phi(a_hi, b_lo) and (B2) the log-ratio bound
    l_hi + [phi(a_lo, b_hi) - log2(a_lo/b_hi)] with l_hi from a second-order Taylor bound of
    log2 a - log2 b~ over the box (b~ = g_j* for non-colluding, the sum for colluding).
    """
    return cell_bound_rect(cx, cy, cz, hx, hx, hz, recv, eav, colluding, alpha, rho, nu, pmax)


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
def _summed_gains(cx, cy, cz, hx, hy, zlo2, zhi2, nodes, alpha, rho, half):
    """Sums over ``nodes`` for a box: the largest and smallest gain on it (nearest / farthest effective
    distance), the gain at the centre ``(cx, cy, cz)`` and its gradient, and the smallest squared distance.

    Output: ``(g_hi, g_lo, g_c, dg_dx, dg_dy, dg_dz, d2_min)``; grad g = -alpha g (x - w) / s.
    """
    g_hi = 0.0
    g_lo = 0.0
    g_c = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    d2_min = np.inf
    for k in range(nodes.shape[0]):
        n2, f2 = _rect_dist2(cx, cy, hx, hy, nodes[k, 0], nodes[k, 1])
        n2, f2 = _effective(n2, f2, _node_offset(nodes, k))
        sn = n2 + zlo2
        sf = f2 + zhi2
        g_hi += _gain(rho, sn, half)
        g_lo += _gain(rho, sf, half)
        if sn < d2_min:
            d2_min = sn
        ex = cx - nodes[k, 0]
        ey = cy - nodes[k, 1]
        sc = sq_distance(ex, ey, cz)
        g = _gain(rho, sc, half)
        g_c += g
        t = -alpha * g / sc
        gx += t * ex
        gy += t * ey
        gz += t * cz
    return g_hi, g_lo, g_c, gx, gy, gz, d2_min


@njit(cache=True)
def cell_bound_rect(cx, cy, cz, hx, hy, hz, recv, eav, colluding, alpha, rho, nu, pmax):
    """:func:`cell_bound` for a box of half-widths (hx, hy, hz).

    Node rows may carry a third column, the worst-case distance offset over the node's uncertainty disk
    (:func:`uav_secrecy.gains.sq_distance_offset`): the interval bound (B1) then uses the effective
    nearest / farthest distances, which is sound because the worst-case gains are monotone in them; the
    second-order bound (B2) assumes the Euclidean distance and is not used (robust problems get B1 alone).
    """
    half = 0.5 * alpha
    zlo = cz - hz
    zhi = cz + hz
    zlo2 = zlo * zlo
    zhi2 = zhi * zhi
    K = recv.shape[0]
    J = eav.shape[0]
    robust = False
    for k in range(K):
        if _node_offset(recv, k) != 0.0:
            robust = True
    for j in range(J):
        if _node_offset(eav, j) != 0.0:
            robust = True
    a_hi, a_lo, a_c, gax, gay, gaz, dminr2 = _summed_gains(cx, cy, cz, hx, hy, zlo2, zhi2, recv, alpha, rho, half)
    if J == 0:
        v0 = phi(a_hi, 0.0, nu, pmax)
        return v0 + 1e-12 * (1.0 + v0)
    if colluding:
        b_hi, b_lo, b_c, gbx, gby, gbz, dmine2 = _summed_gains(cx, cy, cz, hx, hy, zlo2, zhi2, eav, alpha, rho, half)
        mb = alpha + alpha * alpha
    else:
        b_lo = 0.0
        b_hi = 0.0
        jstar = 0
        best = -1.0
        for j in range(J):
            n2, f2 = _rect_dist2(cx, cy, hx, hy, eav[j, 0], eav[j, 1])
            n2, f2 = _effective(n2, f2, _node_offset(eav, j))
            sn = n2 + zlo2
            sf = f2 + zhi2
            gh = _gain(rho, sn, half)
            gl = _gain(rho, sf, half)
            if gh > b_hi:
                b_hi = gh
            if gl > b_lo:
                b_lo = gl
            ex = cx - eav[j, 0]
            ey = cy - eav[j, 1]
            sc = sq_distance(ex, ey, cz)
            g = _gain(rho, sc, half)
            if g > best:
                best = g
                jstar = j
        ex = cx - eav[jstar, 0]
        ey = cy - eav[jstar, 1]
        sc = sq_distance(ex, ey, cz)
        b_c = _gain(rho, sc, half)
        t = -alpha * b_c / sc
        gbx = t * ex
        gby = t * ey
        gbz = t * cz
        n2, f2 = _rect_dist2(cx, cy, hx, hy, eav[jstar, 0], eav[jstar, 1])
        dmine2 = n2 + zlo2
        mb = alpha
    b1 = phi(a_hi, b_lo, nu, pmax)
    if robust:
        return b1 + 1e-12 * (1.0 + b1)
    # B2: log-ratio with second-order remainder (Hessian norms: (alpha+alpha^2)/d^2 for log of a sum,
    # alpha/d^2 for log of one gain), in bits.
    lx = (gax / a_c - gbx / b_c) / LN2
    ly = (gay / a_c - gby / b_c) / LN2
    lz = (gaz / a_c - gbz / b_c) / LN2
    hess = ((alpha + alpha * alpha) / dminr2 + mb / dmine2) / LN2
    r2 = hx * hx + hy * hy + hz * hz
    l_hi = (math.log(a_c) - math.log(b_c)) / LN2 + abs(lx) * hx + abs(ly) * hy + abs(lz) * hz + 0.5 * hess * r2
    b2 = l_hi + phi(a_lo, b_hi, nu, pmax) - (math.log(a_lo) - math.log(b_hi)) / LN2
    v = b1 if b1 < b2 else b2
    if v < 0.0:
        v = 0.0
    return v + 1e-12 * (1.0 + v)


@njit(cache=True)
def point_value(x, y, z, recv, eav, colluding, alpha, rho, nu, pmax):
    """``phi_nu(a, b)`` at the point ``(x, y, z)``: the reward of a UAV there (a lower bound of a box's
    maximum when the point is in the box). Uncertainty offsets are taken as in the interval bound."""
    half = 0.5 * alpha
    a = 0.0
    for k in range(recv.shape[0]):
        h2, _ = _effective(sq_distance(x - recv[k, 0], y - recv[k, 1], 0.0), 0.0, _node_offset(recv, k))
        a += _gain(rho, h2 + z * z, half)
    b = 0.0
    for j in range(eav.shape[0]):
        h2, _ = _effective(sq_distance(x - eav[j, 0], y - eav[j, 1], 0.0), 0.0, _node_offset(eav, j))
        g = _gain(rho, h2 + z * z, half)
        if colluding:
            b += g
        elif g > b:
            b = g
    return phi(a, b, nu, pmax)


@njit(cache=True)
def _ascent_value(cx, cy, cz, hx, hy, hz, recv, eav, colluding, alpha, rho, nu, pmax):
    """The best of :func:`point_value` at the box centre and at the box corner the gradient of
    ``log a - log b`` at the centre points to (``b``: the sum, or the strongest eavesdropper there): a cheap
    lower bound of the box maximum, close to it where the reward is nearly linear over the box."""
    half = 0.5 * alpha
    a = 0.0
    ax = 0.0
    ay = 0.0
    az = 0.0
    for k in range(recv.shape[0]):
        ex = cx - recv[k, 0]
        ey = cy - recv[k, 1]
        sc = sq_distance(ex, ey, cz)
        g = _gain(rho, sc, half)
        a += g
        t = -alpha * g / sc
        ax += t * ex
        ay += t * ey
        az += t * cz
    b = 0.0
    bx = 0.0
    by = 0.0
    bz = 0.0
    for j in range(eav.shape[0]):
        ex = cx - eav[j, 0]
        ey = cy - eav[j, 1]
        sc = sq_distance(ex, ey, cz)
        g = _gain(rho, sc, half)
        t = -alpha * g / sc
        if colluding:
            b += g
            bx += t * ex
            by += t * ey
            bz += t * cz
        elif g > b:
            b = g
            bx = t * ex
            by = t * ey
            bz = t * cz
    lx = ax / a - (bx / b if b > 0.0 else 0.0)
    ly = ay / a - (by / b if b > 0.0 else 0.0)
    lz = az / a - (bz / b if b > 0.0 else 0.0)
    x = cx + (hx if lx > 0.0 else -hx)
    y = cy + (hy if ly > 0.0 else -hy)
    z = cz + (hz if lz > 0.0 else -hz)
    v0 = point_value(cx, cy, cz, recv, eav, colluding, alpha, rho, nu, pmax)
    v1 = point_value(x, y, z, recv, eav, colluding, alpha, rho, nu, pmax)
    return v0 if v0 > v1 else v1


@njit(cache=True)
def refined_bound_rect(cx, cy, cz, hx, hy, hz, recv, eav, colluding, alpha, rho, nu, pmax, eps, max_depth):
    """Upper bound of phi_nu over a box, tightened by splitting it where :func:`cell_bound_rect` is loose.

    Branch and bound on the box alone: a box whose bound exceeds the best point value found so far
    (:func:`_ascent_value` of the boxes seen, a lower bound of the maximum) by more than ``eps`` (bits) is
    split in two along every side of positive width, down to ``max_depth`` splits. The result is the largest
    bound of the leaves, which partition the box: ``>=`` the maximum over the box (each leaf bound is),
    and within ``eps`` of the maximum where no leaf stopped at ``max_depth``; the smaller of that and the
    unsplit bound is returned (both are bounds over the box).
    """
    ub = cell_bound_rect(cx, cy, cz, hx, hy, hz, recv, eav, colluding, alpha, rho, nu, pmax)
    if max_depth <= 0:
        return ub
    lo = _ascent_value(cx, cy, cz, hx, hy, hz, recv, eav, colluding, alpha, rho, nu, pmax)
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
        for i in range(nxs):
            for j in range(nys):
                for k in range(nzs):
                    x = bx + (i - 0.5) * wx if nxs == 2 else bx
                    y = by + (j - 0.5) * wy if nys == 2 else by
                    z = bz + (k - 0.5) * wz if nzs == 2 else bz
                    v = _ascent_value(x, y, z, qx, qy, qz, recv, eav, colluding, alpha, rho, nu, pmax)
                    if v > lo:
                        lo = v
                    stack[top, 0] = x
                    stack[top, 1] = y
                    stack[top, 2] = z
                    stack[top, 3] = qx
                    stack[top, 4] = qy
                    stack[top, 5] = qz
                    stack[top, 6] = depth + 1.0
                    stack[top, 7] = cell_bound_rect(x, y, z, qx, qy, qz, recv, eav, colluding, alpha, rho, nu, pmax)
                    top += 1
    # a leaf's second-order bound, taken about its own centre, can exceed the whole box's: both are bounds
    return result if result < ub else ub


@njit(cache=True, inline="always")
def _slot_radii(n, n_slots, vstep):
    """Horizontal reach of slot ``n`` from the start and to the end (``vstep`` = V_max * delta_t),
    widened by a relative and absolute 1e-12 so rounding never removes a reachable box."""
    eps = 1e-12
    return (n + 1) * vstep * (1.0 + eps) + eps, (n_slots - n) * vstep * (1.0 + eps) + eps


@njit(cache=True, inline="always")
def _box_reachable(cx, cy, hx, start, end, r_s, r_e):
    """Whether the square box (centre, half-width ``hx``) meets both reach disks of its slot."""
    n2s, _ = _box_dist2(cx, cy, hx, start[0], start[1])
    n2e, _ = _box_dist2(cx, cy, hx, end[0], end[1])
    return not (n2s > r_s * r_s or n2e > r_e * r_e)


@njit(cache=True, parallel=True)
def slot_masks_and_rewards(win, offs, active, gx0, gy0, gz0, h, hz, fixed_z, start, end, vstep, n_slots,
                           zlo_n, zhi_n, recv, eav, colluding, alpha, rho, nu, pmax, lens, rew, eps, depth):
    """Clear ``active`` where the cell cannot meet the exact per-slot reachable set; fill rewards, each over
    the box clipped to the slot's horizontal reachable bounding box ``lens[n] = (x0, x1, y0, y1)`` and to its
    exact altitude interval ``[zlo_n[n], zhi_n[n]]`` (tightened as in :func:`box_rewards`)."""
    hx = 0.5 * h
    for n in prange(n_slots):
        ix0, iy0, iz0, nx, ny, nz = win[n, 0], win[n, 1], win[n, 2], win[n, 3], win[n, 4], win[n, 5]
        r_s, r_e = _slot_radii(n, n_slots, vstep)
        o = offs[n]
        for k in range(nz):
            if fixed_z:
                cz = gz0
                hzc = 0.0
                zok = (zlo_n[n] - 1e-9 <= cz) and (cz <= zhi_n[n] + 1e-9)
            else:
                zb = gz0 + (iz0 + k) * hz
                zok = (zb <= zhi_n[n] + 1e-12) and (zb + hz >= zlo_n[n] - 1e-12)
                # clip the box to the slot's exact altitude interval (the box's points outside it are unreachable)
                za = max(zb, zlo_n[n])
                zc = min(zb + hz, zhi_n[n])
                if zc < za:
                    za = zc = 0.5 * (za + zc)
                cz = 0.5 * (za + zc)
                hzc = 0.5 * (zc - za)
            for j in range(ny):
                cy = gy0 + (iy0 + j + 0.5) * h
                for i in range(nx):
                    idx = o + (k * ny + j) * nx + i
                    if not active[idx]:
                        rew[idx] = NEG
                        continue
                    if not zok:
                        active[idx] = False
                        rew[idx] = NEG
                        continue
                    cx = gx0 + (ix0 + i + 0.5) * h
                    if not _box_reachable(cx, cy, hx, start, end, r_s, r_e):
                        active[idx] = False
                        rew[idx] = NEG
                        continue
                    # clip the box to the slot's horizontal reachable bounding box (exact sets are inside)
                    x0 = max(cx - hx, lens[n, 0])
                    x1 = min(cx + hx, lens[n, 1])
                    y0 = max(cy - hx, lens[n, 2])
                    y1 = min(cy + hx, lens[n, 3])
                    if x1 < x0:
                        x0 = x1 = 0.5 * (x0 + x1)
                    if y1 < y0:
                        y0 = y1 = 0.5 * (y0 + y1)
                    rew[idx] = refined_bound_rect(0.5 * (x0 + x1), 0.5 * (y0 + y1), cz, 0.5 * (x1 - x0),
                                                  0.5 * (y1 - y0), hzc, recv, eav, colluding, alpha, rho, nu, pmax,
                                                  eps, depth)


@njit(cache=True)
def slot_masks(win, offs, active, gx0, gy0, gz0, h, hz, fixed_z, start, end, vstep, n_slots, zlo_n, zhi_n):
    """Clear ``active`` where the box misses the exact reachable set of its slot."""
    hx = 0.5 * h
    for n in range(n_slots):
        ix0, iy0, iz0, nx, ny, nz = win[n, 0], win[n, 1], win[n, 2], win[n, 3], win[n, 4], win[n, 5]
        r_s, r_e = _slot_radii(n, n_slots, vstep)
        o = offs[n]
        for k in range(nz):
            if fixed_z:
                zok = (zlo_n[n] - 1e-9 <= gz0) and (gz0 <= zhi_n[n] + 1e-9)
            else:
                zb = gz0 + (iz0 + k) * hz
                zok = (zb <= zhi_n[n] + 1e-12) and (zb + hz >= zlo_n[n] - 1e-12)
            for j in range(ny):
                cy = gy0 + (iy0 + j + 0.5) * h
                for i in range(nx):
                    idx = o + (k * ny + j) * nx + i
                    if not active[idx]:
                        continue
                    if not zok:
                        active[idx] = False
                        continue
                    cx = gx0 + (ix0 + i + 0.5) * h
                    if not _box_reachable(cx, cy, hx, start, end, r_s, r_e):
                        active[idx] = False


@njit(cache=True)
def union_mask(win, offs, active, bx0, by0, bz0, bnx, bny, bnz):
    u = np.zeros(bnx * bny * bnz, dtype=np.bool_)
    for n in range(win.shape[0]):
        ix0, iy0, iz0, nx, ny, nz = win[n, 0], win[n, 1], win[n, 2], win[n, 3], win[n, 4], win[n, 5]
        o = offs[n]
        for k in range(nz):
            for j in range(ny):
                base = ((iz0 + k - bz0) * bny + (iy0 + j - by0)) * bnx + (ix0 - bx0)
                for i in range(nx):
                    if active[o + (k * ny + j) * nx + i]:
                        u[base + i] = True
    return u


@njit(cache=True, parallel=True)
def box_rewards(u, bx0, by0, bz0, bnx, bny, bnz, gx0, gy0, gz0, h, hz, fixed_z, ztop, recv, eav, colluding,
                alpha, rho, nu, pmax, eps, depth):
    """Reward bound of every box of the union window (altitude clipped to ``[gz0, ztop]``), tightened by
    :func:`refined_bound_rect` (``eps`` bits, ``depth`` splits; ``depth = 0``: :func:`cell_bound`)."""
    out = np.full(u.shape[0], NEG)
    hx = 0.5 * h
    for kj in prange(bnz * bny):
        k = kj // bny
        j = kj - k * bny
        if fixed_z:
            cz = gz0
            hzz = 0.0
        else:
            za = gz0 + (bz0 + k) * hz
            zc = min(za + hz, ztop)
            if zc < za:
                zc = za
            cz = 0.5 * (za + zc)
            hzz = 0.5 * (zc - za)
        cy = gy0 + (by0 + j + 0.5) * h
        base = kj * bnx
        for i in range(bnx):
            if u[base + i]:
                cx = gx0 + (bx0 + i + 0.5) * h
                out[base + i] = refined_bound_rect(cx, cy, cz, hx, hx, hzz, recv, eav, colluding, alpha, rho, nu, pmax,
                                                   eps, depth)
    return out


@njit(cache=True)
def gather(win, offs, active, vals, bx0, by0, bz0, bnx, bny, out):
    for n in range(win.shape[0]):
        ix0, iy0, iz0, nx, ny, nz = win[n, 0], win[n, 1], win[n, 2], win[n, 3], win[n, 4], win[n, 5]
        o = offs[n]
        for k in range(nz):
            for j in range(ny):
                base = ((iz0 + k - bz0) * bny + (iy0 + j - by0)) * bnx + (ix0 - bx0)
                for i in range(nx):
                    t = o + (k * ny + j) * nx + i
                    out[t] = vals[base + i] if active[t] else NEG


@njit(cache=True)
def _dilate(vals, so, sw, tw, W, zlo, zhi, out, oo):
    """out[target window] = max over allowed source cells of vals[source window].

    Allowed: |dy| = d with W[d] >= 0 and |dx| <= W[d]; target k - source k in [zlo, zhi] (global indices).
    """
    sx0, sy0, sz0, snx, sny, snz = sw[0], sw[1], sw[2], sw[3], sw[4], sw[5]
    tx0, ty0, tz0, tnx, tny, tnz = tw[0], tw[1], tw[2], tw[3], tw[4], tw[5]
    R = W.shape[0] - 1
    wmax = W[0]
    for kt in range(tnz):
        _dilate_layer(vals, so, sx0, sy0, sz0, snx, sny, snz, tx0, ty0, tz0, tnx, tny, W, R, wmax, zlo, zhi,
                      out, oo, kt)


@njit(cache=True, parallel=True)
def _dilate_par(vals, so, sw, tw, W, zlo, zhi, out, oo):
    """:func:`_dilate`, parallel over target altitude layers (each writes its own rows)."""
    sx0, sy0, sz0, snx, sny, snz = sw[0], sw[1], sw[2], sw[3], sw[4], sw[5]
    tx0, ty0, tz0, tnx, tny, tnz = tw[0], tw[1], tw[2], tw[3], tw[4], tw[5]
    R = W.shape[0] - 1
    wmax = W[0]
    for kt in prange(tnz):
        _dilate_layer(vals, so, sx0, sy0, sz0, snx, sny, snz, tx0, ty0, tz0, tnx, tny, W, R, wmax, zlo, zhi,
                      out, oo, kt)


@njit(cache=True)
def _dilate_layer(vals, so, sx0, sy0, sz0, snx, sny, snz, tx0, ty0, tz0, tnx, tny, W, R, wmax, zlo, zhi, out, oo,
                  kt):
    lay = oo + kt * tny * tnx
    for t in range(tny * tnx):
        out[lay + t] = NEG
    kg = tz0 + kt
    ks_lo = kg - zhi - sz0
    ks_hi = kg - zlo - sz0
    if ks_lo < 0:
        ks_lo = 0
    if ks_hi > snz - 1:
        ks_hi = snz - 1
    if ks_lo > ks_hi:
        return
    rowbuf = np.empty(snx)
    M = np.empty((wmax + 1, tnx))
    for ys in range(sny):
        yg = sy0 + ys
        yt_lo = yg - R - ty0
        yt_hi = yg + R - ty0
        if yt_lo < 0:
            yt_lo = 0
        if yt_hi > tny - 1:
            yt_hi = tny - 1
        if yt_lo > yt_hi:
            continue
        anyf = False
        for xs in range(snx):
            m = NEG
            for ks in range(ks_lo, ks_hi + 1):
                v = vals[so + (ks * sny + ys) * snx + xs]
                if v > m:
                    m = v
            rowbuf[xs] = m
            if m > NEG:
                anyf = True
        if not anyf:
            continue
        for xt in range(tnx):
            xs = xt + tx0 - sx0
            M[0, xt] = rowbuf[xs] if (xs >= 0 and xs < snx) else NEG
        for w in range(1, wmax + 1):
            for xt in range(tnx):
                m = M[w - 1, xt]
                xs = xt + tx0 - sx0 - w
                if xs >= 0 and xs < snx:
                    if rowbuf[xs] > m:
                        m = rowbuf[xs]
                xs = xt + tx0 - sx0 + w
                if xs >= 0 and xs < snx:
                    if rowbuf[xs] > m:
                        m = rowbuf[xs]
                M[w, xt] = m
        for yt in range(yt_lo, yt_hi + 1):
            d = abs(yt + ty0 - yg)
            w = W[d]
            if w < 0:
                continue
            base = lay + yt * tnx
            for xt in range(tnx):
                v = M[w, xt]
                if v > out[base + xt]:
                    out[base + xt] = v


@njit(cache=True)
def dp_pass(win, offs, active, rew, W, du, dd, forward, vals, tmp):
    """Forward (``vals`` = best prefix value ending in the cell, including its reward) or backward
    (best suffix value starting in the cell) pass over all slots. Inactive cells get -inf."""
    n_slots = win.shape[0]
    order = np.arange(n_slots) if forward else np.arange(n_slots - 1, -1, -1)
    first = True
    prev = 0
    for n in order:
        o = offs[n]
        size = win[n, 3] * win[n, 4] * win[n, 5]
        if first:
            for t in range(size):
                vals[o + t] = rew[o + t] if active[o + t] else NEG
            first = False
        else:
            zl, zh = (-dd, du) if forward else (-du, dd)
            if size >= PAR_CELLS and win[n, 5] > 1:
                _dilate_par(vals, offs[prev], win[prev], win[n], W, zl, zh, tmp, 0)
            else:
                _dilate(vals, offs[prev], win[prev], win[n], W, zl, zh, tmp, 0)
            for t in range(size):
                if active[o + t]:
                    vals[o + t] = rew[o + t] + tmp[t]
                else:
                    vals[o + t] = NEG
        prev = n

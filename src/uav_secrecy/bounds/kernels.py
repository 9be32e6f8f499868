"""Compiled kernels of the certificate (numba) that work on a whole level: slot masks, the union/gather of
box rewards and the max-dilation DP pass. The per-box reward bounds they apply are
:mod:`uav_secrecy.bounds.rewards`.

The kernels are serial and release the GIL (``nogil``). The reward kernels, the slot masks and the gather
take a range (of rows or slots) and a DP step (:func:`dp_slot`) a range of altitude layers, so that
:mod:`uav_secrecy.bounds.threads` can run parts of one call on several cores; the chains' passes run side
by side the same way. Python code calls them through
``aot.kernels("uav_secrecy.bounds.kernels")``: the ahead-of-time compiled copies (:mod:`uav_secrecy.aot`,
built with the GIL released as well) when built, numba's dispatchers otherwise. Every value is computed by
one thread from the same inputs, so the results do not depend on the thread count.

Every kernel works on flat arrays of *windows*: ``win[n] = (ix0, iy0, iz0, nx, ny, nz)`` is slot ``n``'s box
window on the global grid (origin ``(gx0, gy0, gz0)``, box side ``h``, height ``hz``), ``offs[n]`` its first
cell in the flat arrays (``active`` mask, rewards, values); cells are ordered ``(k, j, i)`` (altitude, y, x).
The geometry that builds the windows is :mod:`uav_secrecy.bounds.geometry`; the level loop is
:mod:`uav_secrecy.bounds.dp`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..gains_jit import rect_sq_distance_range as _rect_dist2
from .rewards import refined_bound_rect

NEG = -np.inf


@njit(cache=True)
def _box_dist2(cx, cy, hx, wx, wy):
    """(nearest, farthest) squared horizontal distance from the square of centre (cx, cy), half-width hx."""
    return _rect_dist2(cx, cy, hx, hx, wx, wy)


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


@njit(cache=True, nogil=True)
def slot_masks_and_rewards(win, offs, active, gx0, gy0, gz0, h, hz, fixed_z, start, end, vstep, n_slots,
                           zlo_n, zhi_n, recv, eav, colluding, law, nu, pmax, lens, rew, eps, depth, n_lo, n_hi):
    """Slots ``n_lo <= n < n_hi``: clear ``active`` where the cell cannot meet the exact per-slot reachable
    set; fill rewards, each over the box clipped to the slot's horizontal reachable bounding box
    ``lens[n] = (x0, x1, y0, y1)`` and to its exact altitude interval ``[zlo_n[n], zhi_n[n]]`` (tightened
    as in :func:`box_rewards`)."""
    hx = 0.5 * h
    for n in range(n_lo, n_hi):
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
                                                  0.5 * (y1 - y0), hzc, recv, eav, colluding, law, nu, pmax,
                                                  eps, depth)


@njit(cache=True, nogil=True)
def slot_masks(win, offs, active, gx0, gy0, gz0, h, hz, fixed_z, start, end, vstep, n_slots, zlo_n, zhi_n, n_lo,
               n_hi):
    """Slots ``n_lo <= n < n_hi``: clear ``active`` where the box misses the exact reachable set of its slot."""
    hx = 0.5 * h
    for n in range(n_lo, n_hi):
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


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
def box_rewards(u, bx0, by0, bz0, bnx, bny, bnz, gx0, gy0, gz0, h, hz, fixed_z, ztop, recv, eav, colluding,
                law, nu, pmax, eps, depth, out, row_lo, row_hi):
    """Reward bound of every box of the rows ``row_lo <= k * bny + j < row_hi`` of the union window (altitude
    clipped to ``[gz0, ztop]``) into ``out`` (-inf where ``u`` is False), tightened by
    :func:`refined_bound_rect` (``eps`` bits, ``depth`` splits; ``depth = 0``: :func:`cell_bound`)."""
    hx = 0.5 * h
    for kj in range(row_lo, row_hi):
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
                out[base + i] = refined_bound_rect(cx, cy, cz, hx, hx, hzz, recv, eav, colluding, law, nu, pmax,
                                                   eps, depth)
            else:
                out[base + i] = NEG


@njit(cache=True, nogil=True)
def gather(win, offs, active, vals, bx0, by0, bz0, bnx, bny, out, n_lo, n_hi):
    """Slots ``n_lo <= n < n_hi``: each active cell's reward from the union window's ``vals`` into ``out``
    (-inf for inactive cells)."""
    for n in range(n_lo, n_hi):
        ix0, iy0, iz0, nx, ny, nz = win[n, 0], win[n, 1], win[n, 2], win[n, 3], win[n, 4], win[n, 5]
        o = offs[n]
        for k in range(nz):
            for j in range(ny):
                base = ((iz0 + k - bz0) * bny + (iy0 + j - by0)) * bnx + (ix0 - bx0)
                for i in range(nx):
                    t = o + (k * ny + j) * nx + i
                    out[t] = vals[base + i] if active[t] else NEG


#: altitude moves spanning at least this many layers take the altitude max by a sliding window (van Herk /
#: Gil-Werman: 3 comparisons per cell) instead of one pass over the span per target layer (``_dilate_layers``)
Z_SLIDE = 8


@njit(cache=True, nogil=True)
def _dilate(vals, so, sw, tw, W, zlo, zhi, out, oo):
    """out[target window] = max over allowed source cells of vals[source window].

    Allowed: |dy| = d with W[d] >= 0 and |dx| <= W[d]; target k - source k in [zlo, zhi] (global indices).
    """
    _dilate_layers(vals, so, sw[0], sw[1], sw[2], sw[3], sw[4], sw[5], tw[0], tw[1], tw[2], tw[3], tw[4], W, zlo,
                   zhi, out, oo, 0, tw[5])


@njit(cache=True)
def _dilate_layers(vals, so, sx0, sy0, sz0, snx, sny, snz, tx0, ty0, tz0, tnx, tny, W, zlo, zhi, out, oo, kt_lo,
                   kt_hi):
    """Target altitude layers ``kt_lo <= kt < kt_hi`` of :func:`_dilate`. Per source row: the max over the
    allowed source layers of each target layer (``rows``), then per target layer the running maxima ``M[w]``
    of widths ``w = 0..wcap`` and their scatter to the target rows ``|dy| <= R`` with width ``W[|dy|]``.

    The altitude max over a span of ``L = zhi - zlo + 1`` layers is one pass over the span per target layer
    when ``L < Z_SLIDE``, else a sliding-window max (blocks of ``L`` layers, prefix and suffix maxima; the
    window of a target layer is the suffix of one block and the prefix of the next). ``wcap`` is the
    smallest width whose window covers the whole source row from every target column (a wider window finds
    the same maximum), capped at ``W[0]``. Rows are padded with -inf, so the loops over a row have no bounds
    tests. Every value is the same maximum as with the plain loops (max is exact and order-free).
    """
    R = W.shape[0] - 1
    lt = tny * tnx
    for t in range(kt_lo * lt, kt_hi * lt):
        out[oo + t] = NEG
    nk = kt_hi - kt_lo
    if nk <= 0:
        return
    dxo = tx0 - sx0
    wcap = max(dxo + tnx - 1, snx - 1 - dxo)
    if wcap > W[0]:
        wcap = W[0]
    if wcap < 0:
        wcap = 0
    npad = tnx + 2 * wcap
    sh = wcap - dxo            # rows[t, xs + sh]: source column xs (-inf outside the source row)
    xs_lo = max(dxo - wcap, 0)
    xs_hi = min(dxo + tnx + wcap, snx)
    nxs = xs_hi - xs_lo
    if nxs <= 0:
        return
    # target layer kt takes the source layers ks = u - shift, u in [kt, kt + L - 1]
    L = zhi - zlo + 1
    shift = zhi + sz0 - tz0
    slide = L >= Z_SLIDE and nk > 1
    nu = nk + L - 1 if slide else 1
    g = np.empty((nu, nxs))    # sliding window: prefix / suffix maxima within blocks of L layers
    hs = np.empty((nu, nxs))
    rows = np.empty((nk, npad))
    M = np.empty((wcap + 1, tnx))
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
        for t in range(nk):
            for j in range(npad):
                rows[t, j] = NEG
        if slide:
            for b0 in range(0, nu, L):
                b1 = min(b0 + L, nu)
                for i in range(b0, b1):
                    ks = kt_lo + i - shift
                    if ks < 0 or ks >= snz:
                        for x in range(nxs):
                            g[i, x] = g[i - 1, x] if i > b0 else NEG
                    else:
                        src = so + (ks * sny + ys) * snx + xs_lo
                        for x in range(nxs):
                            v = vals[src + x]
                            if i > b0:
                                p = g[i - 1, x]
                                v = v if v > p else p
                            g[i, x] = v
                for i in range(b1 - 1, b0 - 1, -1):
                    ks = kt_lo + i - shift
                    if ks < 0 or ks >= snz:
                        for x in range(nxs):
                            hs[i, x] = hs[i + 1, x] if i < b1 - 1 else NEG
                    else:
                        src = so + (ks * sny + ys) * snx + xs_lo
                        for x in range(nxs):
                            v = vals[src + x]
                            if i < b1 - 1:
                                p = hs[i + 1, x]
                                v = v if v > p else p
                            hs[i, x] = v
            for t in range(nk):
                for x in range(nxs):
                    a = hs[t, x]
                    b = g[t + L - 1, x]
                    rows[t, xs_lo + x + sh] = a if a > b else b
        else:
            for t in range(nk):
                ks_lo = kt_lo + t - shift
                ks_hi = ks_lo + L - 1
                if ks_lo < 0:
                    ks_lo = 0
                if ks_hi > snz - 1:
                    ks_hi = snz - 1
                for ks in range(ks_lo, ks_hi + 1):
                    src = so + (ks * sny + ys) * snx
                    for xs in range(xs_lo, xs_hi):
                        v = vals[src + xs]
                        p = rows[t, xs + sh]
                        rows[t, xs + sh] = v if v > p else p
        for t in range(nk):
            anyf = False
            for j in range(npad):
                if rows[t, j] > NEG:
                    anyf = True
                    break
            if not anyf:
                continue
            for xt in range(tnx):
                M[0, xt] = rows[t, xt + wcap]
            for w in range(1, wcap + 1):
                for xt in range(tnx):
                    m = M[w - 1, xt]
                    a = rows[t, xt + wcap - w]
                    b = rows[t, xt + wcap + w]
                    m = a if a > m else m
                    M[w, xt] = b if b > m else m
            lay = oo + (kt_lo + t) * lt
            for yt in range(yt_lo, yt_hi + 1):
                d = abs(yt + ty0 - yg)
                w = W[d]
                if w < 0:
                    continue
                if w > wcap:
                    w = wcap
                base = lay + yt * tnx
                for xt in range(tnx):
                    v = M[w, xt]
                    o = out[base + xt]
                    out[base + xt] = v if v > o else o


@njit(cache=True, nogil=True)
def dp_slot(win, offs, active, rew, W, zl, zh, n, prev, vals, tmp, kt_lo, kt_hi):
    """One DP step for the altitude layers ``kt_lo <= kt < kt_hi`` of slot ``n``: ``vals`` of slot ``n`` =
    its reward plus the best ``vals`` of slot ``prev`` over the allowed moves (altitude steps ``[zl, zh]``,
    :func:`_dilate_layers`); for ``prev < 0`` (the first slot of a pass) the reward alone. Inactive cells get
    -inf. ``tmp`` holds the dilation of the layers (as many cells as the window). Layers are independent, so
    threads may take disjoint layer ranges of one slot."""
    o = offs[n]
    ny, nx = win[n, 4], win[n, 3]
    layer = ny * nx
    if prev >= 0:
        sw, tw = win[prev], win[n]
        _dilate_layers(vals, offs[prev], sw[0], sw[1], sw[2], sw[3], sw[4], sw[5], tw[0], tw[1], tw[2], nx, ny, W, zl,
                       zh, tmp, 0, kt_lo, kt_hi)
    for t in range(kt_lo * layer, kt_hi * layer):
        if not active[o + t]:
            vals[o + t] = NEG
        elif prev < 0:
            vals[o + t] = rew[o + t]
        else:
            vals[o + t] = rew[o + t] + tmp[t]


@njit(cache=True, nogil=True)
def dp_pass(win, offs, active, rew, W, du, dd, forward, vals, tmp):
    """Forward (``vals`` = best prefix value ending in the cell, including its reward) or backward
    (best suffix value starting in the cell) pass over all slots (:func:`dp_slot` per slot). Inactive cells
    get -inf."""
    n_slots = win.shape[0]
    zl, zh = (-dd, du) if forward else (-du, dd)
    prev = -1
    for i in range(n_slots):
        n = i if forward else n_slots - 1 - i
        dp_slot(win, offs, active, rew, W, zl, zh, n, prev, vals, tmp, 0, win[n, 5])
        prev = n


@njit(cache=True, nogil=True)
def _row_extent(m, base, nx):
    """First and one-past-last ``i`` with ``m[base + i]`` in a row of ``nx`` cells; ``(nx, 0)`` for none."""
    i_a = 0
    while i_a < nx and not m[base + i_a]:
        i_a += 1
    if i_a == nx:
        return nx, 0
    i_b = nx
    while not m[base + i_b - 1]:
        i_b -= 1
    return i_a, i_b


@njit(cache=True, nogil=True)
def crop_windows(win, offs, keep, active, sub):
    """Per slot ``n`` the bounding sub-window of its ``keep`` cells into ``sub[n] = (i_a, j_a, k_a, i_b, j_b,
    k_b, src)`` (cell indices in the window, ends excluded; ``src = 0``); when none is kept (cannot happen:
    the incumbent's path survives), of its ``active`` cells (``src = 1``: those are kept), or the whole
    window (``src = 2``: all kept). Returns the window cells of the sub-windows (``Level.crop``)."""
    total = 0
    for n in range(win.shape[0]):
        nx, ny, nz = win[n, 3], win[n, 4], win[n, 5]
        o = offs[n]
        i_a, j_a, k_a, i_b, j_b, k_b = nx, ny, nz, 0, 0, 0
        src = 0
        for attempt in range(2):
            src = attempt
            m = keep if attempt == 0 else active
            for k in range(nz):
                for j in range(ny):
                    ra, rb = _row_extent(m, o + (k * ny + j) * nx, nx)
                    if rb == 0:
                        continue
                    i_a = min(i_a, ra)
                    i_b = max(i_b, rb)
                    j_a = min(j_a, j)
                    j_b = max(j_b, j + 1)
                    k_a = min(k_a, k)
                    k_b = max(k_b, k + 1)
            if i_b > 0:
                break
        if i_b == 0:
            i_a, j_a, k_a, i_b, j_b, k_b = 0, 0, 0, nx, ny, nz
            src = 2
        sub[n, 0], sub[n, 1], sub[n, 2], sub[n, 3], sub[n, 4], sub[n, 5] = i_a, j_a, k_a, i_b, j_b, k_b
        sub[n, 6] = src
        total += (i_b - i_a) * (j_b - j_a) * (k_b - k_a)
    return total


@njit(cache=True, nogil=True)
def split_windows(win, offs, keep, active, vals, sub, fxy, fz, new_offs, mask, out, n_lo, n_hi):
    """Slots ``n_lo <= n < n_hi`` of the next level (``Level.refined``): every cell of the sub-window
    ``sub[n]`` (:func:`crop_windows`) split ``fxy`` times along x and y and ``fz`` times in altitude, the
    children in the next level's cell order from ``new_offs[n]``; each child's ``mask`` is its parent's
    ``keep`` (``active`` or True where :func:`crop_windows` fell back to them) and its ``out`` its parent's
    ``vals`` (the parent's reward bounds the child's box too)."""
    for n in range(n_lo, n_hi):
        nx, ny = win[n, 3], win[n, 4]
        o = offs[n]
        i_a, j_a, k_a, i_b, j_b, k_b = sub[n, 0], sub[n, 1], sub[n, 2], sub[n, 3], sub[n, 4], sub[n, 5]
        m = keep if sub[n, 6] == 0 else active
        every = sub[n, 6] == 2
        t = new_offs[n]
        for k in range(k_a, k_b):
            for dz in range(fz):
                for j in range(j_a, j_b):
                    src = o + (k * ny + j) * nx
                    for dy in range(fxy):
                        for i in range(i_a, i_b):
                            kv = every or m[src + i]
                            v = vals[src + i]
                            for dx in range(fxy):
                                mask[t] = kv
                                out[t] = v
                                t += 1

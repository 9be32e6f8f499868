"""Provable upper bound on the mobile problem's average secrecy rate (issue #6), by dual dynamic programming.

Only the average-power constraint is dualised (multiplier ``nu >= 0``). For any ``nu`` weak duality gives

    OPT <= nu P_ave + (1/N) max_{feasible trajectories} sum_n phi_nu(a(x_n), b(x_n)),
    phi_nu(a, b) = max_{0 <= p <= P_peak} log2(1+ap) - log2(1+bp) - nu p          (closed form, eq. (28))

and the inner maximum over whole trajectories is upper-bounded by a dynamic programme on a grid of
boxes: every slot's boxes are restricted to the exact reachable set of that slot (horizontal discs from
the start / to the end intersected, altitude interval from the climb/descent limits and the window), a
move between boxes is allowed when *some* pair of points in them satisfies the speed and climb limits
(so every feasible trajectory maps to an allowed box path), and each box's reward is a rigorous upper
bound of ``phi_nu`` over the box (``cell_bound``; near the shortest duration over the box clipped to the
slot's exact horizontal reachable bounding box, ``lens_bboxes`` / ``cell_bound_rect``). Boxes are refined coarse to fine (halving), keeping at
each level only the boxes through which some box path can still beat the Lagrangian value of a known
feasible plan; that pruning is exact, so the bound stays valid at every level. Altitude moves are exact
(one box per point, ``altitude_moves`` on the commensurate grid of ``altitude_box_base``). A second
relaxation, the chain bound (``chain_bound``), splits the slots into ``k`` residue classes with ``k``-step
moves; it removes most of the box relaxation's excess speed on speed-limited missions, and the smaller of
the two values is the level's bound. See ``docs/bounds.md``.

Example
-------
>>> from uav_secrecy import load_scenario
>>> res = upper_bound(load_scenario("paper"), duration_s=41, time_limit_s=10)   # doctest: +SKIP
>>> res.upper_bound_bps_hz >= res.plan_rate_bps_hz
True
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from numba import njit, prange

from .results import ResultBase
from .scenario import Scenario, ScenarioError, load_scenario
from .trajectory import LENGTH_UNIT_M, TrajectoryProblem

__all__ = ["BoundResult", "upper_bound", "dual_dp", "DualDPResult", "lagrangian_value", "plan_rate"]

LN2 = math.log(2.0)
NEG = -np.inf
PAR_CELLS = 20_000   # windows at least this large are dilated in parallel (numba threads)
#: largest level (window cells) ``dual_dp`` refines to by default: about 30 bytes per cell, so 4.5 GB
MAX_CELLS = 150_000_000
#: weight of the altitude box when choosing what to refine (``dual_dp``): altitude moves are exact, so the
#: altitude box only blurs the rewards while the horizontal box also relaxes every move; favour horizontal
Z_WEIGHT = 0.25
#: chain lengths tried by the chain relaxation (``chain_bound``) on cheap levels; the tightest is kept
CHAIN_CANDIDATES = (4, 8, 16, 32)
CHAIN_SELECT_CELLS = 3_000_000   # levels with at most this many window cells re-select the chain length
CHAIN_COST = 1.0                 # predicted cost of the chain pass relative to the one-step DP (two passes)
CHAIN_PRUNE = False              # prune with the chains' through values too (a second pass; prunes little)
CHAIN_MIN_GAIN = 0.1             # below this share of the one-step gap the chains are dropped (see dual_dp)


@njit(cache=True, fastmath=False)
def phi(a, b, nu, pmax):
    """max_{0<=p<=pmax} log2(1+ap) - log2(1+bp) - nu p  (closed form, eq. (28) type)."""
    if a <= b or pmax <= 0.0:
        return 0.0
    if nu <= 0.0:
        p = pmax
    else:
        c = (a - b) / (nu * LN2)
        if c <= 1.0:
            return 0.0
        disc = (a - b) * (a - b) + 4.0 * a * b * c
        p = 2.0 * (c - 1.0) / ((a + b) + math.sqrt(disc))
        if p > pmax:
            p = pmax
        if p < 0.0:
            p = 0.0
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
def _rect_dist2(cx, cy, hx, hy, wx, wy):
    """(nearest, farthest) squared horizontal distance from the rectangle of centre (cx, cy), half-widths (hx, hy)."""
    dx = abs(cx - wx)
    dy = abs(cy - wy)
    nx = dx - hx
    ny = dy - hy
    if nx < 0.0:
        nx = 0.0
    if ny < 0.0:
        ny = 0.0
    fx = dx + hx
    fy = dy + hy
    return nx * nx + ny * ny, fx * fx + fy * fy


@njit(cache=True, inline="always")
def _gain(rho, s, half):
    if half == 1.0:
        return rho / s
    return rho * math.exp(-half * math.log(s))


@njit(cache=True)
def cell_bound(cx, cy, cz, hx, hz, recv, eav, colluding, alpha, rho, nu, pmax):
    """Rigorous upper bound of phi_nu(a(x), b(x)) over the box centre (cx,cy,cz), half-widths (hx,hx,hz).

    min of (B1) the interval bound phi(a_hi, b_lo) and (B2) the log-ratio bound
    l_hi + [phi(a_lo, b_hi) - log2(a_lo/b_hi)] with l_hi from a second-order Taylor bound of
    log2 a - log2 b~ over the box (b~ = g_j* for non-colluding, the sum for colluding).
    """
    return cell_bound_rect(cx, cy, cz, hx, hx, hz, recv, eav, colluding, alpha, rho, nu, pmax)


@njit(cache=True)
def cell_bound_rect(cx, cy, cz, hx, hy, hz, recv, eav, colluding, alpha, rho, nu, pmax):
    """:func:`cell_bound` for a box of half-widths (hx, hy, hz)."""
    half = 0.5 * alpha
    zlo = cz - hz
    zhi = cz + hz
    zlo2 = zlo * zlo
    zhi2 = zhi * zhi
    K = recv.shape[0]
    J = eav.shape[0]
    a_hi = 0.0
    a_lo = 0.0
    a_c = 0.0
    gax = 0.0
    gay = 0.0
    gaz = 0.0
    dminr2 = np.inf
    for k in range(K):
        n2, f2 = _rect_dist2(cx, cy, hx, hy, recv[k, 0], recv[k, 1])
        sn = n2 + zlo2
        sf = f2 + zhi2
        a_hi += _gain(rho, sn, half)
        a_lo += _gain(rho, sf, half)
        if sn < dminr2:
            dminr2 = sn
        ex = cx - recv[k, 0]
        ey = cy - recv[k, 1]
        sc = ex * ex + ey * ey + cz * cz
        g = _gain(rho, sc, half)
        a_c += g
        # grad g = -alpha g (x - w)/s
        t = -alpha * g / sc
        gax += t * ex
        gay += t * ey
        gaz += t * cz
    if J == 0:
        return phi(a_hi, 0.0, nu, pmax)
    b_lo = 0.0
    b_hi = 0.0
    b_c = 0.0
    gbx = 0.0
    gby = 0.0
    gbz = 0.0
    dmine2 = np.inf
    jstar = 0
    if colluding:
        for j in range(J):
            n2, f2 = _rect_dist2(cx, cy, hx, hy, eav[j, 0], eav[j, 1])
            sn = n2 + zlo2
            sf = f2 + zhi2
            b_hi += _gain(rho, sn, half)
            b_lo += _gain(rho, sf, half)
            if sn < dmine2:
                dmine2 = sn
            ex = cx - eav[j, 0]
            ey = cy - eav[j, 1]
            sc = ex * ex + ey * ey + cz * cz
            g = _gain(rho, sc, half)
            b_c += g
            t = -alpha * g / sc
            gbx += t * ex
            gby += t * ey
            gbz += t * cz
        mb = alpha + alpha * alpha
    else:
        best = -1.0
        for j in range(J):
            n2, f2 = _rect_dist2(cx, cy, hx, hy, eav[j, 0], eav[j, 1])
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
            sc = ex * ex + ey * ey + cz * cz
            g = _gain(rho, sc, half)
            if g > best:
                best = g
                jstar = j
        ex = cx - eav[jstar, 0]
        ey = cy - eav[jstar, 1]
        sc = ex * ex + ey * ey + cz * cz
        b_c = _gain(rho, sc, half)
        t = -alpha * b_c / sc
        gbx = t * ex
        gby = t * ey
        gbz = t * cz
        n2, f2 = _rect_dist2(cx, cy, hx, hy, eav[jstar, 0], eav[jstar, 1])
        dmine2 = n2 + zlo2
        mb = alpha
    b1 = phi(a_hi, b_lo, nu, pmax)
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


@njit(cache=True, parallel=True)
def slot_masks_and_rewards(win, offs, active, gx0, gy0, gz0, h, hz, fixed_z, start, end, vstep, n_slots,
                           zlo_n, zhi_n, recv, eav, colluding, alpha, rho, nu, pmax, lens, rew):
    """Clear ``active`` where the cell cannot meet the exact per-slot reachable set; fill rewards, each over
    the box clipped to the slot's horizontal reachable bounding box ``lens[n] = (x0, x1, y0, y1)`` and to its
    exact altitude interval ``[zlo_n[n], zhi_n[n]]``."""
    hx = 0.5 * h
    eps = 1e-12
    for n in prange(n_slots):
        ix0, iy0, iz0, nx, ny, nz = win[n, 0], win[n, 1], win[n, 2], win[n, 3], win[n, 4], win[n, 5]
        r_s = (n + 1) * vstep * (1.0 + eps) + eps
        r_e = (n_slots - n) * vstep * (1.0 + eps) + eps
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
                    n2s, _ = _box_dist2(cx, cy, hx, start[0], start[1])
                    n2e, _ = _box_dist2(cx, cy, hx, end[0], end[1])
                    if n2s > r_s * r_s or n2e > r_e * r_e:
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
                    rew[idx] = cell_bound_rect(0.5 * (x0 + x1), 0.5 * (y0 + y1), cz, 0.5 * (x1 - x0), 0.5 * (y1 - y0),
                                               hzc, recv, eav, colluding, alpha, rho, nu, pmax)


@njit(cache=True)
def slot_masks(win, offs, active, gx0, gy0, gz0, h, hz, fixed_z, start, end, vstep, n_slots, zlo_n, zhi_n):
    """Clear ``active`` where the box misses the exact reachable set of its slot."""
    hx = 0.5 * h
    eps = 1e-12
    for n in range(n_slots):
        ix0, iy0, iz0, nx, ny, nz = win[n, 0], win[n, 1], win[n, 2], win[n, 3], win[n, 4], win[n, 5]
        r_s = (n + 1) * vstep * (1.0 + eps) + eps
        r_e = (n_slots - n) * vstep * (1.0 + eps) + eps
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
                    n2s, _ = _box_dist2(cx, cy, hx, start[0], start[1])
                    n2e, _ = _box_dist2(cx, cy, hx, end[0], end[1])
                    if n2s > r_s * r_s or n2e > r_e * r_e:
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
                alpha, rho, nu, pmax):
    """Reward bound of every box of the union window (altitude clipped to ``[gz0, ztop]``)."""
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
                out[base + i] = cell_bound(cx, cy, cz, hx, hzz, recv, eav, colluding, alpha, rho, nu, pmax)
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


# --------------------------------------------------------------------------- #
# Plans: primal value and Lagrangian value of a feasible trajectory
# --------------------------------------------------------------------------- #
def plan_rate(problem: TrajectoryProblem, trajectory: np.ndarray) -> tuple[float, np.ndarray, float]:
    """Average secrecy rate of a feasible trajectory with its optimal power, the power and the multiplier."""
    from .power import optimal_power

    a, b = problem.gains(trajectory)
    alloc = optimal_power(a, b, problem.average_power_w, problem.peak_power_w)
    return problem.objective(trajectory, alloc.power_w), alloc.power_w, float(alloc.multiplier)


def lagrangian_value(problem: TrajectoryProblem, trajectory: np.ndarray, nu: float) -> float:
    """``sum_n phi_nu(a_n, b_n)`` of a feasible trajectory: a lower bound of the DP maximum at ``nu``."""
    a, b = problem.gains(np.asarray(trajectory, dtype=float))
    return float(np.sum(phi_vec(np.ascontiguousarray(a, dtype=float), np.ascontiguousarray(b, dtype=float),
                                float(nu), float(problem.peak_power_w))))


# --------------------------------------------------------------------------- #
# Grid helpers
# --------------------------------------------------------------------------- #
def altitude_intervals(problem: TrajectoryProblem) -> tuple[np.ndarray, np.ndarray]:
    """Exact reachable altitude interval ``[lo_n, hi_n]`` of every slot (scaled)."""
    n_slots = problem.num_slots
    n = np.arange(1, n_slots + 1, dtype=float)
    if problem.fixed_altitude is not None:
        z = np.full(n_slots, float(problem.fixed_altitude))
        return z, z.copy()
    z0, z1 = float(problem.start[2]), float(problem.end[2])
    up, down = problem.max_climb, problem.max_descent
    rest = n_slots + 1 - n
    lo = np.maximum.reduce([np.full(n_slots, problem.z_min), z0 - n * down, z1 - rest * up])
    hi = np.minimum.reduce([np.full(n_slots, problem.z_max), z0 + n * up, z1 + rest * down])
    return lo, hi


def lens_bboxes(problem: TrajectoryProblem) -> np.ndarray:
    """``(N, 4)`` conservative bounding boxes ``(x0, x1, y0, y1)`` (scaled) of the exact horizontal reachable
    sets ``disc(q[0], nV) ∩ disc(q[N+1], (N+1-n)V)`` (same radius slack as the masks, plus a 1e-5 m margin).

    The extreme point of the intersection of two discs in an axis direction is that disc's own extreme
    point when it lies in the other disc, or one of the two circle intersection points."""
    n_slots = problem.num_slots
    v = problem.max_step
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


@dataclass
class _Level:
    h: float
    hz: float
    win: np.ndarray      # (N, 6) int64
    offs: np.ndarray     # (N + 1,) int64
    active: np.ndarray   # flat bool


def _windows_from_bounds(lo_x, hi_x, lo_y, hi_y, lo_k, hi_k, gx0, gy0, h):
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
    sizes = win[:, 3] * win[:, 4] * win[:, 5]
    return np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)


@dataclass
class DualDPResult:
    """Raw outcome of :func:`dual_dp` (scaled units)."""

    nu: float
    dp_value: float             # max relaxed path value sum_n phi (>= max over feasible trajectories)
    lagrangian_lower: float     # best Lagrangian value of a feasible plan at nu
    path: np.ndarray            # (N, 3) box centres of the DP maximiser (scaled)
    plan: np.ndarray            # best feasible plan (scaled)
    plan_rate: float
    plan_power_w: np.ndarray
    plan_multiplier: float
    levels: list[dict[str, Any]]
    cell_m: float
    cell_height_m: float

    def bound(self, problem: TrajectoryProblem) -> float:
        return max(self.dp_value, self.lagrangian_lower) / problem.num_slots + self.nu * problem.average_power_w


def chain_bound(win: np.ndarray, offs: np.ndarray, active: np.ndarray, rew: np.ndarray, k: int, *, step: float,
                h: float, hz: float, climb: float, descent: float, fixed: bool,
                through: bool = False) -> tuple[float, np.ndarray | None]:
    """Chain relaxation of the box DP: ``sum_r max over box paths of the slots r, r+k, r+2k, ...``.

    A feasible trajectory restricted to the slots ``n = r (mod k)`` moves at most ``kV`` (climbs at most
    ``k V_up``, descends at most ``k V_down``) between consecutive slots of the chain, and every slot keeps
    its exact reachable set (the masks), so each chain is a box DP with the ``k``-step move rule and the
    sum of the ``k`` chain maxima is ``>=`` the Lagrangian of every feasible trajectory. The box relaxation
    of a move costs one box per ``k`` slots instead of one per slot, which is what makes this bound tighter
    than :func:`dp_pass` when the mission is speed-limited. With ``through``, also returns per box the best
    total over the chains of a path through it (``through_r + sum of the other chains' maxima``), for
    exact pruning.
    """
    n_slots = win.shape[0]
    W = _widths(k * step / h)
    du = 0 if fixed else altitude_moves(k * climb, hz)
    dd = 0 if fixed else altitude_moves(k * descent, hz)
    values = []
    thr = np.full(rew.shape[0], NEG) if through else None
    parts = []
    for r in range(min(k, n_slots)):
        slots = np.arange(r, n_slots, k)
        sw = np.ascontiguousarray(win[slots])
        so = _offsets(sw)
        idx = np.concatenate([np.arange(offs[s_], offs[s_ + 1]) for s_ in slots])
        sa = np.ascontiguousarray(active[idx])
        sr = np.ascontiguousarray(rew[idx])
        tmp = np.empty(int((sw[:, 3] * sw[:, 4] * sw[:, 5]).max()))
        fwd = np.empty(idx.shape[0])
        dp_pass(sw, so, sa, sr, W, du, dd, True, fwd, tmp)
        lastc = slice(int(so[-2]), int(so[-1]))
        values.append(float(np.max(fwd[lastc])))
        if through:
            bwd = np.empty(idx.shape[0])
            dp_pass(sw, so, sa, sr, W, du, dd, False, bwd, tmp)
            fwd += bwd
            np.subtract(fwd, sr, out=fwd, where=sa)
            parts.append((idx, fwd))
    total = float(sum(values))
    if through:
        for (idx, t_), v in zip(parts, values):
            thr[idx] = t_ + (total - v)
    return total, thr


def _project(problem: TrajectoryProblem, target: np.ndarray) -> np.ndarray | None:
    """Feasible trajectory nearest (least squares) to ``target``: a small SOCP, then exact clean-up."""
    import cvxpy as cp

    from .initial import restore_feasibility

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


def dual_dp(problem: TrajectoryProblem, nu: float, plans: Sequence[np.ndarray] = (), *, tolerance: float = 0.01,
            time_limit_s: float = 30.0, base_cells: int = 24, max_levels: int = 12,
            max_cells: int | None = None, z_weight: float | None = None, verbose: bool = False,
            work_limit: float | None = None, chains: bool = True) -> DualDPResult:
    """Coarse-to-fine dual DP at a fixed multiplier ``nu`` (scaled units).

    ``plans`` are feasible trajectories (scaled) used for pruning and as incumbents. Refinement stops
    when ``(bound - best plan rate) / best plan rate <= tolerance``, when no refinement (preferred one,
    else horizontal-only, else altitude-only) is predicted to fit the time limit and ``max_cells``, or
    after ``max_levels`` levels. With ``work_limit`` (in predicted cell operations, see
    :data:`WORK_PER_SECOND`) the budget is deterministic -- the same input gives the same bound on any
    machine and under any load -- and ``time_limit_s`` is ignored. ``z_weight`` scales the altitude box ratio when choosing what to refine
    (None: :data:`Z_WEIGHT`). ``chains`` adds the chain relaxation (:func:`chain_bound`) to every level.
    """
    t0 = time.perf_counter()
    if max_cells is None:
        max_cells = MAX_CELLS
    work_done = 0.0
    n_slots = problem.num_slots
    vstep = problem.max_step
    if z_weight is None:
        z_weight = Z_WEIGHT
    start = np.ascontiguousarray(problem.start, dtype=float)
    end = np.ascontiguousarray(problem.end, dtype=float)
    recv = np.ascontiguousarray(problem.receivers, dtype=float)
    eav = np.ascontiguousarray(problem.eavesdroppers, dtype=float).reshape(-1, 2)
    colluding = problem.mode == "colluding"
    pmax = float(problem.peak_power_w)
    zlo, zhi = altitude_intervals(problem)
    lens = lens_bboxes(problem)
    if np.any(zlo > zhi + 1e-12):
        raise ScenarioError("mission.duration_s", "the altitude limits cannot connect start and end")
    fixed = problem.fixed_altitude is not None or problem.z_max - problem.z_min <= 1e-12
    gz0 = float(problem.fixed_altitude) if problem.fixed_altitude is not None else float(problem.z_min)

    # horizontal reachable bounding boxes per slot (exact sets are enforced by the mask kernel)
    n = np.arange(1, n_slots + 1, dtype=float)
    rs = n * vstep
    re = (n_slots + 1 - n) * vstep
    lo_x = np.maximum(start[0] - rs, end[0] - re)
    hi_x = np.minimum(start[0] + rs, end[0] + re)
    lo_y = np.maximum(start[1] - rs, end[1] - re)
    hi_y = np.minimum(start[1] + rs, end[1] + re)
    gx0 = float(lo_x.min())
    gy0 = float(lo_y.min())
    extent = max(float(hi_x.max() - gx0), float(hi_y.max() - gy0), 1e-6)
    h = extent / base_cells
    if fixed:
        hz = 0.0
        nzg = 1
    else:
        hz = altitude_box_base(problem.max_climb, problem.max_descent, problem.z_max - problem.z_min, h)
        nzg = max(1, int(math.ceil((problem.z_max - problem.z_min) / hz - 1e-9)))

    def zwin(hz_, nzg_):
        if fixed:
            return np.zeros(n_slots, np.int64), np.ones(n_slots, np.int64)
        k0 = np.clip(np.floor((zlo - gz0) / hz_ - 1e-9).astype(np.int64), 0, nzg_ - 1)
        k1 = np.clip(np.ceil((zhi - gz0) / hz_ + 1e-9).astype(np.int64), 1, nzg_)
        k1 = np.maximum(k1, k0 + 1)
        return k0, k1

    k0, k1 = zwin(hz, nzg)
    win = _windows_from_bounds(lo_x, hi_x, lo_y, hi_y, k0, k1, gx0, gy0, h)
    offs = _offsets(win)
    level = _Level(h, hz, win, offs, np.ones(int(offs[-1]), dtype=bool))

    # incumbents
    best_rate, best_plan, best_power, best_mult = -math.inf, None, None, 0.0
    best_lagr = -math.inf

    def consider(traj):
        nonlocal best_rate, best_plan, best_power, best_mult, best_lagr
        if traj is None or not problem.is_feasible(traj):
            return
        rate, power, mult = plan_rate(problem, traj)
        lag = lagrangian_value(problem, traj, nu)
        best_lagr = max(best_lagr, lag)
        if rate > best_rate:
            best_rate, best_plan, best_power, best_mult = rate, np.array(traj, float), power, mult

    for p in plans:
        consider(np.asarray(p, dtype=float))

    # chain relaxation (``chain_bound``): candidates k with at least two slots per chain
    chain_candidates = [kc for kc in CHAIN_CANDIDATES if 2 * kc <= n_slots] if chains else []
    use_chains = bool(chain_candidates)
    chain_k = None
    chain_value = math.inf
    stats: list[dict[str, Any]] = []
    dp_value = math.inf
    path = None
    per_cell_cost = None
    for lev in range(max_levels):
        tl = time.perf_counter()
        win, offs, active = level.win, level.offs, level.active
        total = int(offs[-1])
        rew = np.empty(total)
        slot_masks(win, offs, active, gx0, gy0, gz0, level.h, level.hz, fixed, start, end, vstep, n_slots, zlo, zhi)
        bx0, by0, bz0 = (int(v) for v in win[:, :3].min(axis=0))
        bx1, by1, bz1 = (int(v) for v in (win[:, :3] + win[:, 3:]).max(axis=0))
        bnx, bny, bnz = bx1 - bx0, by1 - by0, bz1 - bz0
        # near the shortest duration most reachable sets are thin: clip boxes to them (per slot, slower)
        thin = bool(np.mean(np.minimum(lens[:, 1] - lens[:, 0], lens[:, 3] - lens[:, 2]) < 4 * level.h) > 0.5)
        if not thin and bnx * bny * bnz <= max(4 * total, 1_000_000):
            u = union_mask(win, offs, active, bx0, by0, bz0, bnx, bny, bnz)
            vals = box_rewards(u, bx0, by0, bz0, bnx, bny, bnz, gx0, gy0, gz0, level.h, level.hz, fixed,
                               float(problem.z_max), recv, eav,
                               colluding, problem.alpha, problem.rho, float(nu), pmax)
            gather(win, offs, active, vals, bx0, by0, bz0, bnx, bny, rew)
        else:
            slot_masks_and_rewards(win, offs, active, gx0, gy0, gz0, level.h, level.hz, fixed, start, end, vstep,
                                   n_slots, zlo, zhi, recv, eav, colluding, problem.alpha, problem.rho, float(nu),
                                   pmax, lens, rew)
        W = _widths(vstep / level.h)
        if fixed:
            du = dd = 0
        else:
            du = altitude_moves(problem.max_climb, level.hz)
            dd = altitude_moves(problem.max_descent, level.hz)
        t_rew = time.perf_counter() - tl
        tmp = np.empty(int((win[:, 3] * win[:, 4] * win[:, 5]).max()))
        bwd = np.empty(total)
        dp_pass(win, offs, active, rew, W, du, dd, False, bwd, tmp)
        fwd = np.empty(total)
        dp_pass(win, offs, active, rew, W, du, dd, True, fwd, tmp)
        last = slice(int(offs[n_slots - 1]), int(offs[n_slots]))
        value = float(np.max(fwd[last])) if total else -math.inf
        dp1_value = value
        chain_thr = None
        chained = use_chains
        t_chain = 0.0
        if use_chains:
            tc0 = time.perf_counter()
            tried: dict[int, float] = {}
            if chain_k is None or total <= CHAIN_SELECT_CELLS:
                # pick the chain length on cheap levels (the tightest of the candidates), keep it afterwards
                tried = {kc: chain_bound(win, offs, active, rew, kc, step=vstep, h=level.h, hz=level.hz,
                                         climb=problem.max_climb, descent=problem.max_descent, fixed=fixed)[0]
                         for kc in chain_candidates}
                chain_k = min(tried, key=tried.__getitem__)
            if chain_k in tried and not CHAIN_PRUNE:
                chain_value = tried[chain_k]
            else:
                chain_value, chain_thr = chain_bound(win, offs, active, rew, chain_k, step=vstep, h=level.h,
                                                     hz=level.hz, climb=problem.max_climb,
                                                     descent=problem.max_descent, fixed=fixed, through=CHAIN_PRUNE)
            value = min(value, chain_value)
            t_chain = time.perf_counter() - tc0
            # on boxes no larger than a step, a chain relaxation that gains under CHAIN_MIN_GAIN of the
            # one-step gap is not worth its cost (missions that mostly hover): drop it for the finer levels
            if level.h <= vstep and chain_value > dp1_value - CHAIN_MIN_GAIN * max(dp1_value - best_lagr, 0.0):
                use_chains = False
        if not math.isfinite(value):
            raise ScenarioError("mission.duration_s", "no box path connects start and end; the mission is infeasible")
        dp_value = min(dp_value, value)   # every level is a valid bound; keep the best
        t_dp = time.perf_counter() - tl - t_rew
        through = fwd  # in place: forward + backward - reward (inactive stays -inf)
        through += bwd
        np.subtract(through, rew, out=through, where=active)
        del bwd
        # maximiser path: best box per slot
        path = np.empty((n_slots, 3))
        for s_ in range(n_slots):
            o0, o1 = int(offs[s_]), int(offs[s_ + 1])
            idx = int(np.argmax(through[o0:o1]))
            ix0, iy0, iz0, nx, ny, nz = win[s_]
            kk, rem = divmod(idx, ny * nx)
            jj, ii = divmod(rem, nx)
            path[s_, 0] = gx0 + (ix0 + ii + 0.5) * level.h
            path[s_, 1] = gy0 + (iy0 + jj + 0.5) * level.h
            path[s_, 2] = gz0 if fixed else gz0 + (iz0 + kk + 0.5) * level.hz
        consider(_project(problem, path))
        bound = max(dp_value, best_lagr) / n_slots + nu * problem.average_power_w
        gap = (bound - best_rate) / best_rate if best_rate > 0 else math.inf
        n_active = int(active.sum())
        dt = time.perf_counter() - tl
        to_rate = nu * problem.average_power_w
        stats.append({"level": lev, "cell_m": level.h * LENGTH_UNIT_M, "cell_height_m": level.hz * LENGTH_UNIT_M,
                      "boxes": n_active, "window_cells": total, "bound_bps_hz": bound,
                      "dp_bound_bps_hz": max(dp1_value, best_lagr) / n_slots + to_rate,
                      "dp_path_value": dp1_value, "chain_path_value": chain_value if chained else None,
                      "chain_steps": chain_k if chained else None,
                      "chain_bound_bps_hz": (max(chain_value, best_lagr) / n_slots + to_rate) if chained else None,
                      "plan_bps_hz": best_rate, "gap": gap, "time_s": dt, "t_rew": t_rew, "t_dp": t_dp - t_chain,
                      "t_chain": t_chain})
        if verbose:
            print(stats[-1])
        if gap <= tolerance or lev == max_levels - 1:
            break
        # prune and refine
        thr = best_lagr - 1e-9 * (1.0 + abs(best_lagr))
        surv = active & (through >= thr)
        if chain_thr is not None:
            surv &= chain_thr >= thr
            del chain_thr
        # refine the relatively coarser dimension (relaxation of the step per slot), both if close;
        # if that does not fit the budget, try the cheaper single-dimension refinements
        ratio_xy = level.h / vstep
        zstep = min(problem.max_climb, problem.max_descent) or max(problem.max_climb, problem.max_descent, 1e-9)
        ratio_z = z_weight * level.hz / zstep
        fac_z = 1 if (fixed or ratio_z < ratio_xy / 1.5) else 2
        fac_xy = 2 if (fixed or ratio_xy >= ratio_z / 1.5) else 1
        options = [(fac_xy, fac_z)]
        if not fixed:
            options += [o for o in ((2, 1), (1, 2)) if o not in options]
        subs = []
        for s_ in range(n_slots):
            o0, o1 = int(offs[s_]), int(offs[s_ + 1])
            ix0, iy0, iz0, nx, ny, nz = win[s_]
            m = surv[o0:o1].reshape(nz, ny, nx)
            if not m.any():  # cannot happen (the incumbent path survives); keep the window
                m = active[o0:o1].reshape(nz, ny, nx)
            ks, js, is_ = np.nonzero(m)
            k_a, k_b = ks.min(), ks.max() + 1
            j_a, j_b = js.min(), js.max() + 1
            i_a, i_b = is_.min(), is_.max() + 1
            subs.append((ix0 + i_a, iy0 + j_a, iz0 + k_a, m[k_a:k_b, j_a:j_b, i_a:i_b]))
        base_cells = sum(int(sb[3].size) for sb in subs)
        # predicted cost ~ cells x (3 R + z range)
        base_now = total * (3 * len(W) + du + dd + 1)
        cost_now = base_now * (1.0 + (CHAIN_COST if chained else 0.0))
        work_done += cost_now
        stats[-1]["work"] = float(cost_now)
        # time per predicted operation, calibrated separately for the one-step DP (with the rewards) and the
        # chains, so that dropping the chains does not distort the prediction for the next level
        rate = (dt - t_chain) / max(base_now, 1)
        chain_rate = t_chain / max(base_now * CHAIN_COST, 1) if chained else rate
        elapsed = time.perf_counter() - t0
        chosen = None
        msgs = []
        for fxy, fz in options:
            new_total = base_cells * fxy * fxy * fz
            W_next = _widths(vstep / (level.h / fxy))
            du_n = 0 if fixed else fz * du
            base_next = new_total * (3 * len(W_next) + 2 * du_n + 1)
            cost_next = base_next * (1.0 + (CHAIN_COST if use_chains else 0.0))
            t_next = base_next * (rate + (CHAIN_COST * chain_rate if use_chains else 0.0))
            if work_limit is not None:
                over = work_done + cost_next > work_limit
            else:
                over = lev > 0 and elapsed + 1.3 * t_next > time_limit_s
            if new_total > max_cells or over:
                msgs.append(f"next level x{fxy}/z{fz}: {new_total} cells, predicted {t_next:.1f} s")
                continue
            chosen = (fxy, fz)
            break
        if chosen is None:
            limit = f"work {work_done:.3g} of {work_limit:.3g}" if work_limit is not None else \
                f"elapsed {elapsed:.1f} s, limit {time_limit_s:g} s"
            stats[-1]["stopped"] = "; ".join(msgs) + f" ({limit})"
            if verbose:
                print(stats[-1]["stopped"])
            break
        fac_xy, fac_z = chosen
        new_win = np.zeros_like(win)
        masks = []
        for s_, (gx, gy, gz, sub) in enumerate(subs):
            sub = np.repeat(np.repeat(np.repeat(sub, fac_z, axis=0), fac_xy, axis=1), fac_xy, axis=2)
            new_win[s_] = [fac_xy * gx, fac_xy * gy, fac_z * gz, sub.shape[2], sub.shape[1], sub.shape[0]]
            masks.append(sub.ravel())
        new_offs = _offsets(new_win)
        level = _Level(level.h / fac_xy, level.hz / fac_z if not fixed else 0.0, new_win, new_offs, np.concatenate(masks))
    return DualDPResult(nu=float(nu), dp_value=dp_value, lagrangian_lower=best_lagr, path=path, plan=best_plan,
                        plan_rate=best_rate, plan_power_w=best_power, plan_multiplier=best_mult, levels=stats,
                        cell_m=level.h * LENGTH_UNIT_M, cell_height_m=level.hz * LENGTH_UNIT_M)


# --------------------------------------------------------------------------- #
# Public API
# --------------------------------------------------------------------------- #
#: Rough speed of the box DP on a 2-core machine (predicted cell operations per second over the levels of
#: the 20 preset bounds, ``benchmarks/bench_bound.py``: 2.6e8-3.4e8 between runs); converts a time budget into
#: a deterministic ``work_limit``.
WORK_PER_SECOND = 2.5e8

TOLERANCE_STATEMENT = (
    "rigorous: weak duality (average-power constraint dualised at the reported multiplier) plus a box "
    "relaxation of the trajectory (exact per-slot reachable sets, horizontal moves allowed between boxes "
    "containing points within the speed limit, exact altitude moves, per-box rewards that upper-bound phi_nu "
    "over the box by interval and second-order Taylor bounds, the smaller of the one-step box DP and the "
    "k-step chain DP over residue classes of slots, pruning only below the Lagrangian value of a feasible "
    "plan); the only "
    "approximation is floating point, covered by a 1e-12 relative slack per box. The bound is not an estimate: "
    "its distance to the best plan found (gap) is the certified optimality gap of that plan.")


@dataclass
class BoundResult(ResultBase):
    """Upper bound on the optimal average secrecy rate of the mobile problem (P2-I / P2-II).

    Attributes
    ----------
    upper_bound_bps_hz : provable upper bound (bps/Hz) on the average secrecy rate of *any* feasible
        plan of the scheme (``"2d"``: fixed altitude; other schemes: the proposed problem, which
        contains them).
    multiplier : the average-power multiplier ``nu`` (1/W) at which the dual function was evaluated.
    plan_rate_bps_hz : best feasible plan found (fly-hover-fly, given plans, DP maximiser repaired,
        optionally polished by AO); ``gap = (upper_bound - plan_rate) / plan_rate``.
    tolerance : requested relative gap at which refinement stops; ``tolerance_statement`` says why the
        bound is rigorous.
    cell_m, cell_height_m : finest box size (m) reached; ``levels`` : per refinement level statistics
        (``dp_bound_bps_hz`` one-step box DP, ``chain_bound_bps_hz`` chain relaxation, the smaller is the bound).
    chain_steps : chain length ``k`` of the chain relaxation at the finest level that used it (None: not used).
    trajectory_m : ``(N, 3)`` box centres of the DP maximiser (m, not necessarily feasible).
    plan_trajectory_m, plan_power_w : the best feasible plan (m, W).
    wall_time_s : total time (s).
    """

    scheme: str
    eavesdropper_mode: str
    duration_s: float
    slots: int
    upper_bound_bps_hz: float
    multiplier: float
    plan_rate_bps_hz: float
    gap: float
    tolerance: float
    tolerance_statement: str
    cell_m: float
    cell_height_m: float
    wall_time_s: float
    levels: list[dict[str, Any]] = field(default_factory=list)
    trajectory_m: np.ndarray | None = None
    plan_trajectory_m: np.ndarray | None = None
    plan_power_w: np.ndarray | None = None
    fixed_altitude_m: float | None = None
    chain_steps: int | None = None

    def summary(self) -> str:
        chain = f", {self.chain_steps}-step chains" if self.chain_steps else ""
        return (f"upper bound {self.upper_bound_bps_hz:.4f} bps/Hz (nu = {self.multiplier:.4g} 1/W), best plan "
                f"{self.plan_rate_bps_hz:.4f} bps/Hz, certified gap {100 * self.gap:.2f}% "
                f"(boxes {self.cell_m:.3g} m x {self.cell_height_m:.3g} m{chain}, {self.wall_time_s:.1f} s)")


def relative_gap(bound: float, achieved: float) -> float:
    """``(bound - achieved) / achieved`` (inf when nothing positive was achieved)."""
    if achieved > 0:
        return (bound - achieved) / achieved
    return 0.0 if bound <= 0 else math.inf


def _problem_for(scenario: Scenario, mode, duration_s, scheme, fixed_altitude_m) -> tuple[Scenario, TrajectoryProblem]:
    from .initial import check_feasibility

    sc = load_scenario(scenario)
    if duration_s is not None:
        sc = sc.with_overrides({"mission.duration_s": float(duration_s)})
    if sc.mission is None:
        raise ScenarioError("mission", "the scenario has no [mission] table; add one to bound a mobile flight")
    schemes = ("proposed", "2d", "fhf-adaptive", "fhf-constant")
    if scheme not in schemes:
        raise ScenarioError("scheme", f"unknown scheme {scheme!r}; use one of {', '.join(schemes)}")
    problem = TrajectoryProblem.from_scenario(sc, mode=mode, fixed_altitude_m=fixed_altitude_m if scheme == "2d" else None)
    if problem.mode not in ("non-colluding", "colluding"):
        raise ScenarioError("mode", f"unknown eavesdropper mode {problem.mode!r}; use 'non-colluding' or 'colluding'")
    check_feasibility(problem)
    return sc, problem


def _polish(sc: Scenario, problem: TrajectoryProblem, scheme: str, traj: np.ndarray, fixed_altitude_m: float,
            max_iterations: int = 30) -> np.ndarray | None:
    """AO/SCA refinement (``solve_mobile``) from a feasible trajectory (scaled); None if unavailable."""
    try:
        from .mobile import solve_mobile
    except ImportError:  # pragma: no cover - mobile.py not available
        return None
    try:
        res = solve_mobile(sc, scheme="2d" if scheme == "2d" else "proposed", mode=problem.mode,
                           fixed_altitude_m=fixed_altitude_m, init=traj * LENGTH_UNIT_M,
                           max_iterations=max_iterations, tol=1e-4)
    except Exception:  # noqa: BLE001 - polishing is optional
        return None
    out = np.asarray(res.trajectory_m, dtype=float) / LENGTH_UNIT_M
    return out if problem.is_feasible(out) else None


def upper_bound(scenario: Scenario | str, mode: str | None = None, duration_s: float | None = None, *,
                scheme: str = "proposed", fixed_altitude_m: float = 200.0, tolerance: float = 0.01,
                time_limit_s: float = 30.0, plans: Sequence[np.ndarray] = (), polish: bool = True,
                multiplier: float | None = None, work_limit: float | None = None) -> BoundResult:
    """Provable upper bound on the average secrecy rate of the mobile problem.

    Parameters
    ----------
    scenario : Scenario or preset name / TOML path (needs a ``[mission]``).
    mode : eavesdropper mode override; duration_s : mission duration override (s).
    scheme : ``"2d"`` bounds the fixed-altitude problem (``fixed_altitude_m``); every other scheme is
        bounded by the proposed (free 3D) problem, which contains it.
    tolerance : stop refining once ``(bound - best plan) / best plan <= tolerance``.
    time_limit_s : refinement stops when the next level is predicted to exceed this budget.
    work_limit : deterministic budget instead of the time limit, in predicted cell operations
        (about :data:`WORK_PER_SECOND` per second on a 2-core machine); results are then reproducible
        across runs, machines and ``--jobs``.
    plans : feasible trajectories ``(N, 3)`` in m (e.g. solver results) used as incumbents and to
        choose the multiplier; the bound never depends on them for validity.
    polish : refine the DP maximiser by AO (``solve_mobile``) to get a strong incumbent (more pruning).
    multiplier : fixed ``nu`` (1/W); default: the power multiplier of the best incumbent.

    Output
    ------
    BoundResult
    """
    from .initial import fly_hover_fly

    t0 = time.perf_counter()
    if not (isinstance(tolerance, (int, float)) and tolerance >= 0 and math.isfinite(tolerance)):
        raise ScenarioError("tolerance", f"expected a non-negative relative gap, got {tolerance!r}")
    sc, problem = _problem_for(scenario, mode, duration_s, scheme, fixed_altitude_m)
    n_slots = problem.num_slots
    incumbents = [fly_hover_fly(problem)]
    for p in plans:
        x = np.asarray(p, dtype=float) / LENGTH_UNIT_M
        if x.shape == (n_slots, 3) and np.all(np.isfinite(x)):
            if problem.fixed_altitude is not None:
                x = x.copy()
            if problem.is_feasible(x):
                incumbents.append(x)
    rates = [plan_rate(problem, x) for x in incumbents]
    best = int(np.argmax([r[0] for r in rates]))
    nu = rates[best][2] if multiplier is None else float(multiplier)
    if polish and not plans:
        # quick coarse pass for a global plan, then AO from it: a strong incumbent and multiplier
        pre = dual_dp(problem, nu, incumbents, tolerance=max(tolerance, 0.03), time_limit_s=0.15 * time_limit_s,
                      work_limit=None if work_limit is None else 0.15 * work_limit, chains=False)
        cand = _polish(sc, problem, scheme, pre.plan, fixed_altitude_m)
        if cand is not None:
            incumbents.append(cand)
            r = plan_rate(problem, cand)
            if multiplier is None and r[0] >= pre.plan_rate:
                nu = r[2]
        incumbents.append(pre.plan)
    remaining = max(time_limit_s - (time.perf_counter() - t0), 0.2 * time_limit_s)
    res = dual_dp(problem, nu, incumbents, tolerance=tolerance, time_limit_s=remaining,
                  work_limit=None if work_limit is None else 0.85 * work_limit)
    bound = res.bound(problem)
    L = LENGTH_UNIT_M
    return BoundResult(
        scheme=scheme, eavesdropper_mode=problem.mode, duration_s=float(sc.mission.duration_s), slots=n_slots,
        upper_bound_bps_hz=float(bound), multiplier=float(nu), plan_rate_bps_hz=float(res.plan_rate),
        gap=float(relative_gap(bound, res.plan_rate)), tolerance=float(tolerance),
        tolerance_statement=TOLERANCE_STATEMENT, cell_m=float(res.cell_m), cell_height_m=float(res.cell_height_m),
        wall_time_s=time.perf_counter() - t0, levels=res.levels, trajectory_m=res.path * L,
        plan_trajectory_m=res.plan * L, plan_power_w=res.plan_power_w,
        fixed_altitude_m=float(fixed_altitude_m) if scheme == "2d" else None,
        chain_steps=next((int(lv["chain_steps"]) for lv in reversed(res.levels) if lv.get("chain_steps")), None))

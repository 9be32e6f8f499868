"""Numba kernels of the fast SCA back end, part 2: the banded Newton system and the interior-point method.

Part 1 (:mod:`.fast_kernels`) holds the surrogate, its linearisation and the constraint layout; this
module assembles the reduced Newton (KKT) matrix in LAPACK lower band form (half-bandwidth ``BW = 5``),
factors it by a block-tridiagonal Cholesky (4x4 blocks) and runs the primal-dual Mehrotra iterations.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..channels.compiled import path_loss_terms
from .fast_kernels import (BW, SFLOOR, _eplane, _point, cons_accum, cons_dir, constraint_mask, constraints,
                           primal_max_step, receiver_s)

# --------------------------------------------------------------------------- #
# Objective derivatives and the banded Newton matrix
# --------------------------------------------------------------------------- #
@njit(cache=True, error_model="numpy", inline="always")
def _obj_slot(n, X, Xc, apw, lc, Ec, G, Wr, law, emode, want_hess, g, h):
    """Gradient ``g (4,)`` (and Hessian ``h (4, 4)``) of slot ``n``'s term of ``f0``; returns its value.

    The receivers' part ``sum_k c_k l_k(s_k(q), z)`` from the law's path-loss terms (``grad l = (A dx, A dy,
    l_z)``, ``Hess l = [[A I + B v v^T, C v], [C v^T, l_zz]]`` in ``s = h^2``) composed with the surrogate's
    receiver distance ``s_k(q)`` (:func:`.fast_kernels.receiver_s`: ``grad s = 2 t v``, ``Hess s = 2 (t I +
    (1 - t) g g^T)``): ``grad_q l = A t v``, ``Hess_qq l = A (t I + (1 - t) g g^T) + B t^2 v v^T``,
    ``Hess_qz l = C t v``."""
    K = Wr.shape[0]
    J = Ec.shape[1]
    for a in range(4):
        g[a] = 0.0
        if want_hess:
            for b in range(4):
                h[a, b] = 0.0
    x = X[n, 0]
    y = X[n, 1]
    z = X[n, 2]
    val = 0.0
    for k in range(K):
        v0 = x - Wr[k, 0]
        v1 = y - Wr[k, 1]
        s, t, gx, gy = receiver_s(v0, v1, Wr, k)
        pl, pa, pb, pz, pc, pzz = path_loss_terms(law, s, z)
        u0 = t * v0
        u1 = t * v1
        c = lc[n, k]
        val += c * pl
        s1 = c * pa
        g[0] += s1 * u0
        g[1] += s1 * u1
        g[2] += c * pz
        if want_hess:
            h[0, 0] += s1 * (t + (1.0 - t) * gx * gx)
            h[1, 1] += s1 * (t + (1.0 - t) * gy * gy)
            h[0, 1] += s1 * (1.0 - t) * gx * gy
            h[2, 2] += c * pzz
            if pb != 0.0:
                s2 = c * pb
                h[0, 0] += s2 * u0 * u0
                h[1, 1] += s2 * u1 * u1
                h[0, 1] += s2 * u0 * u1
            if pc != 0.0:
                h[0, 2] += c * pc * u0
                h[1, 2] += c * pc * u1
    a = apw[n]
    if emode == 1:
        e = X[n, 3]
        val += math.log1p(a / e)
        g[3] += -a / (e * (e + a))
        if want_hess:
            h[3, 3] += a * (2.0 * e + a) / (e * e * (e + a) * (e + a))
    elif emode == 2:
        S = 1.0
        for j in range(J):
            S += a / _eplane(X, Xc, Ec, G, n, j)
        val += math.log(S)
        u0 = 0.0
        u1 = 0.0
        u2 = 0.0
        for j in range(J):
            E = _eplane(X, Xc, Ec, G, n, j)
            uj = a / (E * E * S)
            g[0] -= uj * G[n, j, 0]
            g[1] -= uj * G[n, j, 1]
            g[2] -= uj * G[n, j, 2]
            if want_hess:
                u0 += uj * G[n, j, 0]
                u1 += uj * G[n, j, 1]
                u2 += uj * G[n, j, 2]
                wj = 2.0 * a / (E * E * E * S)
                for p_ in range(3):
                    for q_ in range(p_, 3):
                        h[p_, q_] += wj * G[n, j, p_] * G[n, j, q_]
        if want_hess:
            h[0, 0] -= u0 * u0
            h[1, 1] -= u1 * u1
            h[2, 2] -= u2 * u2
            h[0, 1] -= u0 * u1
            h[0, 2] -= u0 * u2
            h[1, 2] -= u1 * u2
    if want_hess:
        for p_ in range(4):
            for q_ in range(p_):
                h[p_, q_] = h[q_, p_]
    return val


@njit(cache=True, error_model="numpy")
def obj_grad(X, Xc, act, apw, lc, Ec, G, Wr, law, emode, g0):
    """``g0 = grad f0`` (flat, 4N)."""
    g = np.empty(4)
    h = np.empty((4, 4))
    g0[:] = 0.0
    for n in range(X.shape[0]):
        if act[n]:
            _obj_slot(n, X, Xc, apw, lc, Ec, G, Wr, law, emode, False, g, h)
            for c in range(4):
                g0[4 * n + c] = g[c]


@njit(cache=True, error_model="numpy")
def newton_matrix(X, Xc, act, apw, lc, Ec, G, Wr, law, emode, Dd, on, frozen, f, lam, ab, reg):
    """``hess f0 + sum lambda_i hess f_i + sum lambda_i/(-f_i) grad f_i grad f_i^T`` in lower band storage."""
    N = X.shape[0]
    J = Ec.shape[1]
    n4 = 4 * N
    g = np.empty(4)
    h = np.empty((4, 4))
    ab[:, :] = 0.0
    for n in range(N):
        if act[n]:
            _obj_slot(n, X, Xc, apw, lc, Ec, G, Wr, law, emode, True, g, h)
            for a in range(4):
                for b in range(a + 1):
                    ab[a - b, 4 * n + b] += h[a, b]
    if on[0]:
        for i in range(N + 1):
            l = lam[i]
            w = l / (-f[i])
            d0 = 2.0 * Dd[i, 0]
            d1 = 2.0 * Dd[i, 1]
            if i < N:
                b0 = 4 * i
                ab[0, b0] += w * d0 * d0 + 2.0 * l
                ab[1, b0] += w * d0 * d1
                ab[0, b0 + 1] += w * d1 * d1 + 2.0 * l
            if i >= 1:
                a0 = 4 * (i - 1)
                ab[0, a0] += w * d0 * d0 + 2.0 * l
                ab[1, a0] += w * d0 * d1
                ab[0, a0 + 1] += w * d1 * d1 + 2.0 * l
            if i >= 1 and i < N:
                a0 = 4 * (i - 1)
                # rows 4i+c, columns 4(i-1)+c': grad entries +d (slot i) and -d (slot i-1)
                ab[4, a0] += -w * d0 * d0 - 2.0 * l
                ab[5, a0] += -w * d1 * d0
                ab[3, a0 + 1] += -w * d0 * d1
                ab[4, a0 + 1] += -w * d1 * d1 - 2.0 * l
    if on[N + 1]:
        for i in range(N + 1):
            w = lam[N + 1 + i] / (-f[N + 1 + i]) + lam[2 * N + 2 + i] / (-f[2 * N + 2 + i])
            if i < N:
                ab[0, 4 * i + 2] += w
            if i >= 1:
                ab[0, 4 * (i - 1) + 2] += w
            if i >= 1 and i < N:
                ab[4, 4 * (i - 1) + 2] -= w
        for n in range(N):
            ab[0, 4 * n + 2] += lam[3 * N + 3 + n] / (-f[3 * N + 3 + n]) + lam[4 * N + 3 + n] / (-f[4 * N + 3 + n])
    o = 5 * N + 3
    val = np.empty(4)
    for n in range(N):
        for j in range(J):
            k = o + n * J + j
            if not on[k]:
                continue
            w = lam[k] / (-f[k])
            val[0] = -G[n, j, 0]
            val[1] = -G[n, j, 1]
            val[2] = -G[n, j, 2]
            val[3] = 1.0
            for a in range(4):
                for b in range(a + 1):
                    ab[a - b, 4 * n + b] += w * val[a] * val[b]
    for i in range(n4):
        if frozen[i]:
            for k in range(BW + 1):
                if i + k < n4:
                    ab[k, i] = 0.0
                if k > 0 and i - k >= 0:
                    ab[k, i - k] = 0.0
            ab[0, i] = 1.0
        else:
            ab[0, i] += reg


@njit(cache=True, error_model="numpy", fastmath=True)
def block_cholesky(ab, Ld, Lo):
    """Block-tridiagonal Cholesky (4x4 blocks) of the band matrix ``ab``: ``Ld[n]`` the diagonal factors
    (their diagonals hold reciprocals), ``Lo[n] = L[n+1, n]``; False if not positive definite."""
    N = Ld.shape[0]
    bw = ab.shape[0] - 1
    for n in range(N):
        o = 4 * n
        for a in range(4):
            for b in range(a + 1):
                v = ab[a - b, o + b]
                if n > 0:
                    for c in range(4):
                        v -= Lo[n - 1, a, c] * Lo[n - 1, b, c]
                Ld[n, a, b] = v
        for j in range(4):
            s = Ld[n, j, j]
            for c in range(j):
                s -= Ld[n, j, c] * Ld[n, j, c]
            if not s > 0.0:
                return False
            d = math.sqrt(s)
            r = 1.0 / d
            Ld[n, j, j] = r
            for i in range(j + 1, 4):
                s = Ld[n, i, j]
                for c in range(j):
                    s -= Ld[n, i, c] * Ld[n, j, c]
                Ld[n, i, j] = s * r
            for i in range(j + 1, 4):
                Ld[n, j, i] = 0.0
        if n < N - 1:
            for a in range(4):
                # row a of A_{n+1,n}
                for b in range(4):
                    k = 4 + a - b
                    v = ab[k, o + b] if k <= bw else 0.0
                    for c in range(b):
                        v -= Lo[n, a, c] * Ld[n, b, c]
                    Lo[n, a, b] = v * Ld[n, b, b]
    return True

@njit(cache=True, error_model="numpy", fastmath=True)
def block_solve(Ld, Lo, x):
    """Solve ``L L^T x = b`` in place with the factor of :func:`block_cholesky`."""
    N = Ld.shape[0]
    for n in range(N):
        o = 4 * n
        for a in range(4):
            s = x[o + a]
            if n > 0:
                for c in range(4):
                    s -= Lo[n - 1, a, c] * x[o - 4 + c]
            for c in range(a):
                s -= Ld[n, a, c] * x[o + c]
            x[o + a] = s * Ld[n, a, a]
    for n in range(N - 1, -1, -1):
        o = 4 * n
        for a in range(3, -1, -1):
            s = x[o + a]
            if n < N - 1:
                for c in range(4):
                    s -= Lo[n, c, a] * x[o + 4 + c]
            for c in range(a + 1, 4):
                s -= Ld[n, c, a] * x[o + c]
            x[o + a] = s * Ld[n, a, a]

# --------------------------------------------------------------------------- #
# Primal-dual interior-point method (Mehrotra predictor-corrector, feasible start)
# --------------------------------------------------------------------------- #
@njit(cache=True, error_model="numpy")
def _direction(Ld, Lo, g0, Dd, G, on, frozen, f, lam, tau, rhs, dX, gdir, dlam, tmpw):
    """Solve the reduced system for the centring targets ``tau`` (per constraint):
    ``H dx = -(grad f0 + sum tau_i grad f_i / (-f_i))``, ``dlam_i = -lam_i + (tau_i + lam_i grad f_i.dx)/(-f_i)``."""
    N = Dd.shape[0] - 1
    M = f.shape[0]
    for k in range(M):
        tmpw[k] = tau[k] / (-f[k]) if on[k] else 0.0
    for i in range(4 * N):
        rhs[i] = 0.0
    cons_accum(Dd, G, on, tmpw, rhs)
    for i in range(4 * N):
        rhs[i] = 0.0 if frozen[i] else -(g0[i] + rhs[i])
    block_solve(Ld, Lo, rhs)
    for n in range(N):
        for c in range(4):
            dX[n, c] = rhs[4 * n + c]
    cons_dir(Dd, dX, G, on, gdir)
    smax_d = 1e30
    for k in range(M):
        if on[k]:
            d = -lam[k] + (tau[k] + lam[k] * gdir[k]) / (-f[k])
            dlam[k] = d
            if d < 0.0:
                s = -lam[k] / d
                if s < smax_d:
                    smax_d = s
        else:
            dlam[k] = 0.0
    return smax_d


@njit(cache=True, error_model="numpy")
def _merit(X, Xc, act, apw, lc, Ec, G, Wr, law, emode, Dd, on, frozen, f, lam, target, g0, rd):
    """``||grad f0 + sum lam grad f||^2 + ||-lam f - target||^2`` (and ``g0``, ``rd`` at X)."""
    obj_grad(X, Xc, act, apw, lc, Ec, G, Wr, law, emode, g0)
    for i in range(rd.shape[0]):
        rd[i] = g0[i]
    cons_accum(Dd, G, on, lam, rd)
    r = 0.0
    for i in range(rd.shape[0]):
        if frozen[i]:
            rd[i] = 0.0
        r += rd[i] * rd[i]
    for k in range(f.shape[0]):
        if on[k]:
            c = -lam[k] * f[k] - target
            r += c * c
    return r


@njit(cache=True, error_model="numpy")
def ipm(X0, Xc, act, apw, lc, Ec, G, Wr, law, emode, start, end, V, Vu, Vd, zmin, zmax, opt_xy, opt_z,
        frozen, tol_gap, tol_dual, maxit, trace, lam0, wscale):
    """Feasible-start primal-dual interior-point method with Mehrotra's predictor-corrector on the surrogate.

    ``X0 (N, 4)`` must be strictly feasible. Each iteration factors the banded reduced Newton matrix once
    and solves it twice (predictor with zero centring, corrector with ``sigma = (gap_aff / gap)^3`` and the
    second-order term); the step is the fraction 0.99 of the exact distance to the boundary (roots of the
    quadratic speed rows), backtracked until the primal-dual residual decreases. Every iterate is strictly
    feasible. Returns ``(X, status, iterations, gap)``: status 0 converged, 1 iteration limit, 2 line
    search stalled, 3 Newton matrix not positive definite, 4 infeasible start.
    """
    N = X0.shape[0]
    J = Ec.shape[1]
    n4 = 4 * N
    on = constraint_mask(N, J, act, emode, opt_xy, opt_z)
    M = on.shape[0]
    m = 0
    for k in range(M):
        if on[k]:
            m += 1
    X = X0.copy()
    Xn = X0.copy()
    dXa = np.zeros((N, 4))
    dX = np.zeros((N, 4))
    f = np.full(M, -1.0)
    fn = np.full(M, -1.0)
    lam = np.zeros(M)
    lamn = np.zeros(M)
    dlam_a = np.zeros(M)
    dlam = np.zeros(M)
    ga = np.zeros(M)
    gd = np.zeros(M)
    tau = np.zeros(M)
    tmpw = np.zeros(M)
    ab = np.zeros((BW + 1, n4))
    Ld = np.zeros((N, 4, 4))
    Lo = np.zeros((N, 4, 4))
    rhs = np.zeros(n4)
    rd = np.zeros(n4)
    rdn = np.zeros(n4)
    g0 = np.zeros(n4)
    g0n = np.zeros(n4)
    Dd = np.zeros((N + 1, 3))
    Ddn = np.zeros((N + 1, 3))
    if not constraints(X, Xc, act, emode, Ec, G, start, end, V, Vu, Vd, zmin, zmax, on, f, Dd):
        return X, 4, 0, np.inf, lam
    obj_grad(X, Xc, act, apw, lc, Ec, G, Wr, law, emode, g0)
    if m == 0:
        return X, 0, 0, 0.0, lam
    # initial multipliers lambda_i = s0 / (-f_i), s0 fitting grad f0 + s0 * (barrier gradient) ~ 0
    for k in range(M):
        tmpw[k] = 1.0 / (-f[k]) if on[k] else 0.0
    rhs[:] = 0.0
    cons_accum(Dd, G, on, tmpw, rhs)
    gb = 0.0
    bb = 0.0
    gg = 0.0
    for i in range(n4):
        if not frozen[i]:
            gb += g0[i] * rhs[i]
            bb += rhs[i] * rhs[i]
            gg += g0[i] * g0[i]
    s0 = -gb / bb if bb > 0.0 else 1.0
    s_floor = SFLOOR * math.sqrt(gg / bb) if bb > 0.0 else 1e-6
    s0 = max(s0, s_floor, 1e-12)
    warm = lam0.shape[0] == M
    for k in range(M):
        if on[k]:
            lam[k] = (lam0[k] + wscale * s0 / (-f[k])) if warm else s0 / (-f[k])
        else:
            lam[k] = 0.0
    status = 1
    it = 0
    gap = np.inf
    reg = 1e-13
    for i in range(n4):
        rd[i] = g0[i]
    cons_accum(Dd, G, on, lam, rd)
    while it < maxit:
        gap = 0.0
        for k in range(M):
            if on[k]:
                gap -= lam[k] * f[k]
        rdmax = 0.0
        rd2 = 0.0
        for i in range(n4):
            if not frozen[i]:
                a = abs(rd[i])
                rd2 += a * a
                if a > rdmax:
                    rdmax = a
        if gap <= tol_gap and rdmax <= tol_dual:
            status = 0
            break
        it += 1
        newton_matrix(X, Xc, act, apw, lc, Ec, G, Wr, law, emode, Dd, on, frozen, f, lam, ab, reg)
        if not block_cholesky(ab, Ld, Lo):
            reg = max(reg * 100.0, 1e-10)
            if reg > 1e-2:
                status = 3
                break
            it -= 1
            continue
        mu_avg = gap / m
        # predictor (affine scaling)
        tau[:] = 0.0
        sd = _direction(Ld, Lo, g0, Dd, G, on, frozen, f, lam, tau, rhs, dXa, ga, dlam_a, tmpw)
        sp = primal_max_step(X, Dd, dXa, act, emode, Ec, Xc, G, V, on, f, ga)
        sa = min(1.0, sp, sd)
        gap_a = 0.0
        for k in range(M):
            if on[k]:
                gap_a += (lam[k] + sa * dlam_a[k]) * (-(f[k] + sa * ga[k]))
        sigma = (max(gap_a, 0.0) / gap) ** 3
        if sigma > 1.0:
            sigma = 1.0
        # corrector
        target = sigma * mu_avg
        for k in range(M):
            tau[k] = target + dlam_a[k] * ga[k] if on[k] else 0.0
        sd = _direction(Ld, Lo, g0, Dd, G, on, frozen, f, lam, tau, rhs, dX, gd, dlam, tmpw)
        sp = primal_max_step(X, Dd, dX, act, emode, Ec, Xc, G, V, on, f, gd)
        s = min(1.0, 0.99 * sp, 0.99 * sd)
        r0 = rd2
        for k in range(M):
            if on[k]:
                c = -lam[k] * f[k] - target
                r0 += c * c
        accepted = False
        ntry = 0
        while s > 1e-14:
            ntry += 1
            for n in range(N):
                for c in range(4):
                    Xn[n, c] = X[n, c] + s * dX[n, c]
            if constraints(Xn, Xc, act, emode, Ec, G, start, end, V, Vu, Vd, zmin, zmax, on, fn, Ddn):
                for k in range(M):
                    lamn[k] = lam[k] + s * dlam[k]
                r1 = _merit(Xn, Xc, act, apw, lc, Ec, G, Wr, law, emode, Ddn, on, frozen, fn, lamn,
                            target, g0n, rdn)
                if r1 <= (1.0 - 0.01 * s) ** 2 * r0:
                    accepted = True
                    break
            s *= 0.5
        if it <= trace.shape[1]:
            trace[0, it - 1] = s
            trace[1, it - 1] = gap
            trace[2, it - 1] = sigma
            trace[3, it - 1] = ntry
        if not accepted:
            status = 2
            break
        X[:, :] = Xn
        f[:] = fn
        lam[:] = lamn
        g0[:] = g0n
        rd[:] = rdn
        Dd[:, :] = Ddn
    return X, status, it, gap, lam


@njit(cache=True, error_model="numpy")
def max_violation(X, start, end, V, Vu, Vd, zmin, zmax, check_z):
    """Largest violation (scaled units) of eqs. (13)-(14) at ``X`` (``<= 0`` means feasible)."""
    N = X.shape[0]
    worst = -np.inf
    for i in range(N + 1):
        dx = _point(X, i, start, end, 0) - _point(X, i - 1, start, end, 0)
        dy = _point(X, i, start, end, 1) - _point(X, i - 1, start, end, 1)
        v = math.sqrt(dx * dx + dy * dy) - V
        if v > worst:
            worst = v
        if check_z:
            dz = _point(X, i, start, end, 2) - _point(X, i - 1, start, end, 2)
            worst = max(worst, dz - Vu, -dz - Vd)
    if check_z:
        for n in range(N):
            worst = max(worst, zmin - X[n, 2], X[n, 2] - zmax)
    return worst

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
from .fast_kernels import (BW, SFLOOR, _add_move, _eplane, _point, cons_accum, cons_dir, constraints, node_terms,
                           plane_sign, primal_max_step, receiver_s)
from .fast_layout import F_ENERGY, F_EPI, F_HALF, F_MOVE, F_NORM, F_SLOT

# --------------------------------------------------------------------------- #
# Objective derivatives and the banded Newton matrix
# --------------------------------------------------------------------------- #
@njit(cache=True, error_model="numpy", inline="always")
def _obj_slot(n, X, Xc, apw, lc, Ec, G, Wr, law, emode, want_hess, g, h, pnum):
    """Gradient ``g (4,)`` (and Hessian ``h (4, 4)``) of slot ``n``'s term of ``f0``; returns its value.

    The nodes' part ``sum_k c_k l_k`` (:func:`.fast_kernels.node_terms`; not in emodes 4-5, where ``c_k`` are the
    node rows' coefficients), then the eavesdroppers' term of emode 1 (``log(1 + a / e)``) or 2 (``log(1 + sum_j a /
    E_j)``), a jammer's receivers' term ``-log(apw - sum_p pnum_p / E_p)`` (emodes 3, 5; its Hessian is
    ``u u^T + sum_p 2 pnum_p / (E_p^3 S) G_p G_p^T``, ``u = sum_p pnum_p / (E_p^2 S) G_p``), and ``-e`` for a
    jammer's node epigraph (emodes 4, 5)."""
    K = Wr.shape[0]
    J = Ec.shape[1]
    for a in range(4):
        g[a] = 0.0
        if want_hess:
            for b in range(4):
                h[a, b] = 0.0
    val = 0.0
    if emode < 4:
        for k in range(K):
            val += node_terms(n, X, Wr, law, k, lc[n, k], want_hess, g, h)
    a = apw[n]
    sign = plane_sign(emode)
    if emode == 1:
        e = X[n, 3]
        val += math.log1p(a / e)
        g[3] += -a / (e * (e + a))
        if want_hess:
            h[3, 3] += a * (2.0 * e + a) / (e * e * (e + a) * (e + a))
    elif sign != 0:
        S = 1.0 if sign > 0 else a
        for j in range(J):
            S += sign * (a if sign > 0 else pnum[n, j]) / _eplane(X, Xc, Ec, G, n, j)
        val += sign * math.log(S)
        u0 = 0.0
        u1 = 0.0
        u2 = 0.0
        for j in range(J):
            E = _eplane(X, Xc, Ec, G, n, j)
            num = a if sign > 0 else pnum[n, j]
            uj = num / (E * E * S)
            g[0] -= uj * G[n, j, 0]
            g[1] -= uj * G[n, j, 1]
            g[2] -= uj * G[n, j, 2]
            if want_hess:
                u0 += uj * G[n, j, 0]
                u1 += uj * G[n, j, 1]
                u2 += uj * G[n, j, 2]
                wj = 2.0 * num / (E * E * E * S)
                for p_ in range(3):
                    for q_ in range(p_, 3):
                        h[p_, q_] += wj * G[n, j, p_] * G[n, j, q_]
        if want_hess:
            h[0, 0] -= sign * u0 * u0
            h[1, 1] -= sign * u1 * u1
            h[2, 2] -= sign * u2 * u2
            h[0, 1] -= sign * u0 * u1
            h[0, 2] -= sign * u0 * u2
            h[1, 2] -= sign * u1 * u2
    if emode >= 4:
        val -= X[n, 3]
        g[3] -= 1.0
    if want_hess:
        for p_ in range(4):
            for q_ in range(p_):
                h[p_, q_] = h[q_, p_]
    return val


@njit(cache=True, error_model="numpy")
def obj_grad(X, Xc, act, apw, lc, Ec, G, Wr, law, emode, g0, pnum):
    """``g0 = grad f0`` (flat, 4N)."""
    g = np.empty(4)
    h = np.empty((4, 4))
    g0[:] = 0.0
    for n in range(X.shape[0]):
        if act[n]:
            _obj_slot(n, X, Xc, apw, lc, Ec, G, Wr, law, emode, False, g, h, pnum)
            for c in range(4):
                g0[4 * n + c] = g[c]


@njit(cache=True, error_model="numpy", inline="always")
def _add_pair(ab, i, N, c0, c1, v):
    """Add ``v`` times ``grad(P_i - P_{i-1})[c0] grad(P_i - P_{i-1})[c1]^T`` (both slots, both signs) to the band,
    ``c0 >= c1``: the Hessian pattern of a function of one move."""
    if i < N:
        ab[c0 - c1, 4 * i + c1] += v
    if i >= 1:
        ab[c0 - c1, 4 * (i - 1) + c1] += v
    if i >= 1 and i < N:
        ab[4 + c0 - c1, 4 * (i - 1) + c1] -= v       # row 4i + c0, column 4(i-1) + c1
        if c0 != c1:
            ab[4 + c1 - c0, 4 * (i - 1) + c0] -= v   # row 4i + c1, column 4(i-1) + c0


@njit(cache=True, error_model="numpy")
def newton_matrix(X, Xc, act, apw, lc, Ec, G, Wr, law, emode, Dd, lay, cf, et, on, frozen, f, lam, ab, reg, abl, pnum,
                  rg):
    """``hess f0 + sum lambda_i hess f_i + sum lambda_i/(-f_i) grad f_i grad f_i^T`` over X in lower band storage,
    with the climb slacks U eliminated (their two rows act in series on ``dz_i``: ``alpha beta / (alpha + beta)``) and
    the energy row's rank-one term left out (:func:`_direction` keeps it as a border). ``abl`` (when it has columns)
    receives the Hessian of the Lagrangian alone, ``hess f0 + sum lambda_i hess f_i`` (iterative refinement)."""
    N = X.shape[0]
    J = Ec.shape[1]
    n4 = 4 * N
    g = np.empty(4)
    h = np.empty((4, 4))
    ab[:, :] = 0.0
    for n in range(N):
        if act[n]:
            _obj_slot(n, X, Xc, apw, lc, Ec, G, Wr, law, emode, True, g, h, pnum)
            for a in range(4):
                for b in range(a + 1):
                    ab[a - b, 4 * n + b] += h[a, b]
    refine = abl.shape[1] > 0
    if refine:
        abl[:, :] = ab
    val = np.empty(4)
    wz = np.zeros(N + 1)     # the barrier weights of the rows on a move's altitude change alone, summed
    for blk in range(lay.shape[0]):
        form, o, cnt, ci = lay[blk, 0], lay[blk, 1], lay[blk, 2], lay[blk, 3]
        if form == F_EPI and emode >= 4:
            # a jammer's node rows e + c l_k - rconst: lam c Hess l_k (the Lagrangian) and the barrier's rank one
            K = Wr.shape[0]
            for n in range(N):
                for k in range(K):
                    r = n * K + k
                    if not on[o + r]:
                        continue
                    l = lam[o + r]
                    w = l / (-f[o + r])
                    for a in range(4):
                        g[a] = 0.0
                        for b in range(4):
                            h[a, b] = 0.0
                    node_terms(n, X, Wr, law, k, lc[n, k] * l, True, g, h)
                    val[0] = rg[r, 0]
                    val[1] = rg[r, 1]
                    val[2] = rg[r, 2]
                    val[3] = 1.0
                    for a in range(4):
                        for b in range(a + 1):
                            ab[a - b, 4 * n + b] += w * val[a] * val[b] + h[b, a]
                            if refine:
                                abl[a - b, 4 * n + b] += h[b, a]
            continue
        if form == F_EPI:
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
            continue
        if not on[o]:
            continue
        if form == F_NORM:
            for i in range(N + 1):
                l = lam[o + i]
                w = l / (-f[o + i])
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
                if refine:
                    _add_pair(abl, i, N, 0, 0, 2.0 * l)
                    _add_pair(abl, i, N, 1, 1, 2.0 * l)
        elif form == F_MOVE:
            if cf[ci] == 0.0 and cf[ci + 1] == 0.0:
                aa = cf[ci + 2] * cf[ci + 2]
                for i in range(N + 1):
                    wz[i] += lam[o + i] / (-f[o + i]) * aa
                continue
            for c0 in range(3):
                for c1 in range(c0 + 1):
                    aa = cf[ci + c0] * cf[ci + c1]
                    if aa != 0.0:
                        for i in range(N + 1):
                            _add_pair(ab, i, N, c0, c1, lam[o + i] / (-f[o + i]) * aa)
        elif form == F_SLOT:
            for c0 in range(3):
                for c1 in range(c0 + 1):
                    aa = cf[ci + c0] * cf[ci + c1]
                    if aa != 0.0:
                        for n in range(N):
                            ab[c0 - c1, 4 * n + c1] += lam[o + n] / (-f[o + n]) * aa
        elif form == F_HALF:
            for n in range(N):
                w = lam[o + n] / (-f[o + n])
                c = ci + 4 * n
                for c0 in range(3):
                    for c1 in range(c0 + 1):
                        ab[c0 - c1, 4 * n + c1] += w * cf[c + c0] * cf[c + c1]
        elif form == F_ENERGY:
            nu = (cnt - 1) // 2
            le = lam[o] / cf[ci + 7]
            for i in range(N + 1):
                _add_pair(ab, i, N, 0, 0, le * et[i, 3])
                _add_pair(ab, i, N, 1, 0, le * et[i, 4])
                _add_pair(ab, i, N, 1, 1, le * et[i, 5])
                if refine:
                    _add_pair(abl, i, N, 0, 0, le * et[i, 3])
                    _add_pair(abl, i, N, 1, 0, le * et[i, 4])
                    _add_pair(abl, i, N, 1, 1, le * et[i, 5])
            for i in range(nu):
                al = lam[o + 1 + i] / (-f[o + 1 + i])
                be = lam[o + 1 + nu + i] / (-f[o + 1 + nu + i])
                wz[i] += al * be / (al + be)
    for i in range(N + 1):
        if i < N:
            ab[0, 4 * i + 2] += wz[i]
        if i >= 1:
            ab[0, 4 * (i - 1) + 2] += wz[i]
        if i >= 1 and i < N:
            ab[4, 4 * (i - 1) + 2] -= wz[i]
    for i in range(n4):
        if frozen[i]:
            for k in range(BW + 1):
                if i + k < n4:
                    ab[k, i] = 0.0
                    if refine:
                        abl[k, i] = 0.0
                if k > 0 and i - k >= 0:
                    ab[k, i - k] = 0.0
                    if refine:
                        abl[k, i - k] = 0.0
            ab[0, i] = 1.0
        else:
            ab[0, i] += reg


@njit(cache=True, error_model="numpy")
def band_matvec(ab, x, y):
    """``y = A x`` for the symmetric band matrix ``A`` in lower band storage ``ab``."""
    n = x.shape[0]
    for i in range(n):
        y[i] = ab[0, i] * x[i]
    for k in range(1, ab.shape[0]):
        for i in range(n - k):
            y[i + k] += ab[k, i] * x[i]
            y[i] += ab[k, i] * x[i + k]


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
#: With an energy row, once the duality gap is within its tolerance, STALL_ITERATIONS iterations in a row whose step is
#: below STALL_STEP end the solve if the dual residual is within STALL_DUAL times its tolerance: centring the single
#: budget row (a multiplier of hundreds) then asks for a slack of ~1e-15 of the budget, which the steps cannot resolve
#: (N = 2000, colluding: 200 iterations at a dual residual of ~1e-7 without this rule)
STALL_ITERATIONS = 3
STALL_STEP = 0.1
STALL_DUAL = 100.0

@njit(cache=True, error_model="numpy")
def _energy_block(lay, on):
    """``(first row, climb slacks)`` of the present energy block, or ``(-1, 0)``."""
    for b in range(lay.shape[0]):
        if lay[b, 0] == F_ENERGY and on[lay[b, 1]]:
            return lay[b, 1], (lay[b, 2] - 1) // 2
    return -1, 0


@njit(cache=True, error_model="numpy")
def _ksolve(Ld, Lo, f, lam, eo, nu, frozen, x, xu):
    """Solve ``K (x, xu) = (x, xu)`` in place: ``K`` is the Newton matrix without the energy row's rank-one term,
    the climb slacks eliminated (``alpha = lam_a / -f_a``, ``beta = lam_b / -f_b``: ``xu_i`` from
    ``(alpha + beta) xu_i - alpha dz_i = r_i``), then the banded factor."""
    N = Ld.shape[0]
    for i in range(nu):
        al = lam[eo + 1 + i] / (-f[eo + 1 + i])
        be = lam[eo + 1 + nu + i] / (-f[eo + 1 + nu + i])
        _add_move(x, i, 2, N, al / (al + be) * xu[i])
    if nu > 0:   # the slacks' terms may reach a frozen altitude; every other right-hand side is 0 there already
        for i in range(4 * N):
            if frozen[i]:
                x[i] = 0.0
    block_solve(Ld, Lo, x)
    for i in range(nu):
        al = lam[eo + 1 + i] / (-f[eo + 1 + i])
        be = lam[eo + 1 + nu + i] / (-f[eo + 1 + nu + i])
        dz = (x[4 * i + 2] if i < N else 0.0) - (x[4 * (i - 1) + 2] if i >= 1 else 0.0)
        xu[i] = (xu[i] + al * dz) / (al + be)


@njit(cache=True, error_model="numpy")
def _border_solve(Ld, Lo, f, lam, eo, nu, frozen, x, xu, lam_e, den, ge, geu, ze, zeu):
    """``(x, xu) <- K^-1 (x, xu) - ze m`` for the energy row's border, ``m = (lam_e + lam_E g . K^-1 (x, xu)) / den``;
    returns ``m`` (0 without an energy row). See :func:`_direction`."""
    N = Ld.shape[0]
    _ksolve(Ld, Lo, f, lam, eo, nu, frozen, x, xu)
    if eo < 0:
        return 0.0
    dot = 0.0
    for i in range(4 * N):
        dot += ge[i] * x[i]
    for i in range(nu):
        dot += geu[i] * xu[i]
    m = (lam_e + lam[eo] * dot) / den
    for i in range(4 * N):
        x[i] -= m * ze[i]
    for i in range(nu):
        xu[i] -= m * zeu[i]
    return m


@njit(cache=True, error_model="numpy")
def _direction(Ld, Lo, g0, Dd, G, lay, cf, et, on, frozen, f, lam, tau, rhs, rhsu, dX, dU, gdir, dlam, tmpw,
               eo, nu, den, ge, geu, ze, zeu, abl, rd, rdu, emode, rg):
    """Solve the reduced system for the centring targets ``tau`` (per row):
    ``H dx = -(grad f0 + sum tau_i grad f_i / (-f_i))``, ``dlam_i = -lam_i + (tau_i + lam_i grad f_i.dx)/(-f_i)``.
    The energy row (first row ``eo``, gradient ``(ge, geu)``) stays a border of the banded system ``K``: with
    ``v = K^-1 q`` (``q`` the right-hand side without that row) and ``(ze, zeu) = K^-1 (ge, geu)``, the new multiplier is
    ``lam_E + dlam_E = (tau_E + lam_E g . v) / den``, ``den = lam_E g . ze - f_E``, and ``dx = v - ze (lam_E + dlam_E)``
    (Sherman-Morrison without dividing by ``f_E``, which is tiny where the budget binds). With ``abl`` (the Hessian of
    the Lagrangian) one step of iterative refinement on the unreduced system follows: the residual
    ``hess L dx + sum dlam_i grad f_i + rd`` is solved for again (where the budget binds, the climb slacks' rows are
    degenerate on level moves and the reduced system's multiplier steps lose digits)."""
    N = Dd.shape[0] - 1
    M = f.shape[0]
    for k in range(M):
        tmpw[k] = tau[k] / (-f[k]) if (on[k] and k != eo) else 0.0
    rhs[:] = 0.0
    rhsu[:] = 0.0
    cons_accum(Dd, G, lay, cf, et, on, tmpw, rhs, rhsu, emode, rg)
    for i in range(4 * N):
        rhs[i] = 0.0 if frozen[i] else -(g0[i] + rhs[i])
    for i in range(nu):
        rhsu[i] = -rhsu[i]
    lam_new = _border_solve(Ld, Lo, f, lam, eo, nu, frozen, rhs, rhsu, tau[eo] if eo >= 0 else 0.0, den, ge, geu,
                            ze, zeu)
    for n in range(N):
        for c in range(4):
            dX[n, c] = rhs[4 * n + c]
    for i in range(nu):
        dU[i] = rhsu[i]
    cons_dir(Dd, dX, dU, G, lay, cf, et, on, gdir, emode, rg)
    for k in range(M):
        if on[k]:
            dlam[k] = lam_new - lam[k] if k == eo else -lam[k] + (tau[k] + lam[k] * gdir[k]) / (-f[k])
        else:
            dlam[k] = 0.0
    if abl.shape[1] > 0:
        # residual of the dual equations, solved for once more (the complementarity equations hold by construction)
        res = np.empty(4 * N)
        band_matvec(abl, rhs, res)
        resu = np.zeros(nu)
        cons_accum(Dd, G, lay, cf, et, on, dlam, res, resu, emode, rg)
        for i in range(4 * N):
            res[i] = 0.0 if frozen[i] else -(res[i] + rd[i])
        for i in range(nu):
            resu[i] = -(resu[i] + rdu[i])
        m = _border_solve(Ld, Lo, f, lam, eo, nu, frozen, res, resu, 0.0, den, ge, geu, ze, zeu)
        for n in range(N):
            for c in range(4):
                dX[n, c] += res[4 * n + c]
        for i in range(nu):
            dU[i] += resu[i]
        cons_dir(Dd, dX, dU, G, lay, cf, et, on, gdir, emode, rg)
        for k in range(M):
            if on[k]:
                dlam[k] = dlam[k] + m if k == eo else -lam[k] + (tau[k] + lam[k] * gdir[k]) / (-f[k])
    smax_d = 1e30
    for k in range(M):
        if on[k] and dlam[k] < 0.0:
            s = -lam[k] / dlam[k]
            if s < smax_d:
                smax_d = s
    return smax_d


@njit(cache=True, error_model="numpy")
def _merit(X, Xc, act, apw, lc, Ec, G, Wr, law, emode, Dd, lay, cf, et, on, frozen, f, lam, target, g0, rd, rdu, pnum,
           rg):
    """``||grad f0 + sum lam grad f||^2 + ||-lam f - target||^2`` (and ``g0``, ``rd``, ``rdu`` at X)."""
    obj_grad(X, Xc, act, apw, lc, Ec, G, Wr, law, emode, g0, pnum)
    for i in range(rd.shape[0]):
        rd[i] = g0[i]
    rdu[:] = 0.0
    cons_accum(Dd, G, lay, cf, et, on, lam, rd, rdu, emode, rg)
    r = 0.0
    for i in range(rd.shape[0]):
        if frozen[i]:
            rd[i] = 0.0
        r += rd[i] * rd[i]
    for i in range(rdu.shape[0]):
        r += rdu[i] * rdu[i]
    for k in range(f.shape[0]):
        if on[k]:
            c = -lam[k] * f[k] - target
            r += c * c
    return r


@njit(cache=True, error_model="numpy")
def ipm(X0, U0, Xc, act, apw, lc, Ec, G, Wr, law, emode, start, end, lay, cf, eg, on, frozen, tol_gap, tol_dual,
        maxit, trace, lam0, wscale, pnum, rconst):
    """Feasible-start primal-dual interior-point method with Mehrotra's predictor-corrector on the surrogate.

    ``(X0 (N, 4), U0)`` must be strictly feasible for the rows ``lay`` / ``on`` (:mod:`.fast_kernels`). Each
    iteration factors the banded reduced Newton matrix once and solves it twice (predictor with zero centring,
    corrector with ``sigma = (gap_aff / gap)^3`` and the second-order term; the energy row's coupling by
    Sherman-Morrison, one more solve); the step is the fraction 0.99 of the exact distance to the boundary,
    backtracked until the primal-dual residual decreases. Every iterate is strictly feasible. Returns ``(X, U,
    status, iterations, gap, multipliers)``: status 0 converged, 1 iteration limit, 2 line search stalled, 3 Newton
    matrix not positive definite, 4 infeasible start.
    """
    N = X0.shape[0]
    n4 = 4 * N
    M = on.shape[0]
    eo, nu = _energy_block(lay, on)
    m = 0
    for k in range(M):
        if on[k]:
            m += 1
    X = X0.copy()
    Xn = X0.copy()
    U = U0.copy()
    Un = U0.copy()
    dXa = np.zeros((N, 4))
    dX = np.zeros((N, 4))
    dUa = np.zeros(nu)
    dU = np.zeros(nu)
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
    abl = np.zeros((BW + 1, n4 if eo >= 0 else 0))   # the Lagrangian's Hessian: refinement with an energy row
    Ld = np.zeros((N, 4, 4))
    Lo = np.zeros((N, 4, 4))
    rhs = np.zeros(n4)
    rhsu = np.zeros(nu)
    rd = np.zeros(n4)
    rdn = np.zeros(n4)
    rdu = np.zeros(nu)
    rdun = np.zeros(nu)
    g0 = np.zeros(n4)
    g0n = np.zeros(n4)
    ge = np.zeros(n4)
    geu = np.zeros(nu)
    ze = np.zeros(n4)
    zeu = np.zeros(nu)
    Dd = np.zeros((N + 1, 3))
    Ddn = np.zeros((N + 1, 3))
    et = np.zeros((N + 1, 6))
    etn = np.zeros((N + 1, 6))
    rg = np.zeros((N * Wr.shape[0] if emode >= 4 else 0, 3))    # a jammer's node rows' gradients
    rgn = np.zeros_like(rg)
    if not constraints(X, U, Xc, act, emode, Ec, G, start, end, lay, cf, eg, on, f, Dd, et, lc, rconst, Wr, law, apw,
                       pnum, rg):
        return X, U, 4, 0, np.inf, lam
    obj_grad(X, Xc, act, apw, lc, Ec, G, Wr, law, emode, g0, pnum)
    if m == 0:
        return X, U, 0, 0, 0.0, lam
    # initial multipliers lambda_i = s0 / (-f_i), s0 fitting grad f0 + s0 * (barrier gradient) ~ 0
    for k in range(M):
        tmpw[k] = 1.0 / (-f[k]) if on[k] else 0.0
    rhs[:] = 0.0
    cons_accum(Dd, G, lay, cf, et, on, tmpw, rhs, rhsu, emode, rg)
    gb = 0.0
    bb = 0.0
    gg = 0.0
    for i in range(n4):
        if not frozen[i]:
            gb += g0[i] * rhs[i]
            bb += rhs[i] * rhs[i]
            gg += g0[i] * g0[i]
    for i in range(nu):
        bb += rhsu[i] * rhsu[i]
    s0 = -gb / bb if bb > 0.0 else 1.0
    s_floor = SFLOOR * math.sqrt(gg / bb) if bb > 0.0 else 1e-6
    s0 = max(s0, s_floor, 1e-12)
    warm = lam0.shape[0] == M
    for k in range(M):
        if on[k]:
            lam[k] = (lam0[k] + wscale * s0 / (-f[k])) if warm else s0 / (-f[k])
        else:
            lam[k] = 0.0
    if eo >= 0 and not warm:
        # the budget carries what the objective pulls against it: its multiplier is at least the least-squares fit
        # of grad f0 + sum_k lam_k grad f_k + lam_E grad f_E ~ 0 (too small a lam_E leaves its curvature out of the
        # Newton matrix, and the steps stall at the budget)
        lam[eo] = 0.0
        for i in range(n4):
            rd[i] = g0[i]
        rdu[:] = 0.0
        cons_accum(Dd, G, lay, cf, et, on, lam, rd, rdu, emode, rg)
        tmpw[:] = 0.0
        tmpw[eo] = 1.0
        ge[:] = 0.0
        geu[:] = 0.0
        cons_accum(Dd, G, lay, cf, et, on, tmpw, ge, geu, emode, rg)
        num = 0.0
        nrm = 0.0
        for i in range(n4):
            if not frozen[i]:
                num -= ge[i] * rd[i]
                nrm += ge[i] * ge[i]
        for i in range(nu):
            num -= geu[i] * rdu[i]
            nrm += geu[i] * geu[i]
        lam[eo] = max(s0 / (-f[eo]), num / nrm if nrm > 0.0 else 0.0)
    status = 1
    it = 0
    gap = np.inf
    reg = 1e-13
    short = 0
    for i in range(n4):
        rd[i] = g0[i]
    rdu[:] = 0.0
    cons_accum(Dd, G, lay, cf, et, on, lam, rd, rdu, emode, rg)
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
        for i in range(nu):
            a = abs(rdu[i])
            rd2 += a * a
            if a > rdmax:
                rdmax = a
        if gap <= tol_gap and (rdmax <= tol_dual or (short >= STALL_ITERATIONS and rdmax <= STALL_DUAL * tol_dual)):
            status = 0
            break
        it += 1
        newton_matrix(X, Xc, act, apw, lc, Ec, G, Wr, law, emode, Dd, lay, cf, et, on, frozen, f, lam, ab, reg, abl,
                      pnum, rg)
        if not block_cholesky(ab, Ld, Lo):
            reg = max(reg * 100.0, 1e-10)
            if reg > 1e-2:
                status = 3
                break
            it -= 1
            continue
        den = 0.0
        if eo >= 0:
            # the energy row's gradient and K^-1 of it (the border, see _direction)
            tmpw[:] = 0.0
            tmpw[eo] = 1.0
            ge[:] = 0.0
            geu[:] = 0.0
            cons_accum(Dd, G, lay, cf, et, on, tmpw, ge, geu, emode, rg)
            for i in range(n4):
                if frozen[i]:
                    ge[i] = 0.0
                ze[i] = ge[i]
            for i in range(nu):
                zeu[i] = geu[i]
            _ksolve(Ld, Lo, f, lam, eo, nu, frozen, ze, zeu)
            dot = 0.0
            for i in range(n4):
                dot += ge[i] * ze[i]
            for i in range(nu):
                dot += geu[i] * zeu[i]
            den = lam[eo] * dot - f[eo]
        mu_avg = gap / m
        # predictor (affine scaling)
        tau[:] = 0.0
        sd = _direction(Ld, Lo, g0, Dd, G, lay, cf, et, on, frozen, f, lam, tau, rhs, rhsu, dXa, dUa, ga, dlam_a,
                        tmpw, eo, nu, den, ge, geu, ze, zeu, abl[:, :0], rd, rdu, emode, rg)   # the corrector is refined
        sp, curv = primal_max_step(X, U, Dd, dXa, dUa, act, emode, Ec, Xc, G, lay, cf, eg, on, f, ga, lc, rconst, Wr,
                                   law, apw, pnum, False)
        sa = min(1.0, sp, sd)
        gap_a = 0.0
        for k in range(M):
            if on[k]:
                gap_a += (lam[k] + sa * dlam_a[k]) * (-(f[k] + sa * ga[k]))
        sigma = (max(gap_a, 0.0) / gap) ** 3
        if sigma > 1.0:
            sigma = 1.0
        # the energy row is curved: along the affine step it rises by g . d + curv (curv >= 0, convex, measured by the
        # predictor's step); the corrector aims for the centred product with that value (Mehrotra's second-order term
        # for a nonlinear row)
        # corrector; if its step fails the line search, the plain centring direction (a descent direction of the
        # residual, which the second-order term need not be: with the energy row's curvature it sometimes is not)
        target = sigma * mu_avg
        accepted = False
        ntry = 0
        for attempt in range(2):
            for k in range(M):
                tau[k] = (target + (dlam_a[k] * ga[k] if attempt == 0 else 0.0)) if on[k] else 0.0
            if eo >= 0 and attempt == 0:
                tau[eo] += lam[eo] * curv
            sd = _direction(Ld, Lo, g0, Dd, G, lay, cf, et, on, frozen, f, lam, tau, rhs, rhsu, dX, dU, gd, dlam,
                            tmpw, eo, nu, den, ge, geu, ze, zeu, abl, rd, rdu, emode, rg)
            sp = primal_max_step(X, U, Dd, dX, dU, act, emode, Ec, Xc, G, lay, cf, eg, on, f, gd, lc, rconst, Wr,
                                 law, apw, pnum, True)[0]
            s = min(1.0, 0.99 * sp, 0.99 * sd)
            r0 = rd2
            for k in range(M):
                if on[k]:
                    res = -lam[k] * f[k] - target
                    r0 += res * res
            while s > 1e-14:
                ntry += 1
                for n in range(N):
                    for c in range(4):
                        Xn[n, c] = X[n, c] + s * dX[n, c]
                for i in range(nu):
                    Un[i] = U[i] + s * dU[i]
                if constraints(Xn, Un, Xc, act, emode, Ec, G, start, end, lay, cf, eg, on, fn, Ddn, etn, lc, rconst, Wr, law,
                               apw, pnum, rgn):
                    for k in range(M):
                        lamn[k] = lam[k] + s * dlam[k]
                    r1 = _merit(Xn, Xc, act, apw, lc, Ec, G, Wr, law, emode, Ddn, lay, cf, etn, on, frozen, fn, lamn,
                                target, g0n, rdn, rdun, pnum, rgn)
                    if r1 <= (1.0 - 0.01 * s) ** 2 * r0:
                        accepted = True
                        break
                s *= 0.5
            if accepted or eo < 0:
                break
        if it <= trace.shape[1]:
            trace[0, it - 1] = s
            trace[1, it - 1] = gap
            trace[2, it - 1] = sigma
            trace[3, it - 1] = ntry
        if not accepted:
            status = 2
            break
        # with an energy row, iterations whose steps stay short once the gap is met end the solve (see STALL_DUAL)
        short = short + 1 if (eo >= 0 and s < STALL_STEP and gap <= tol_gap) else 0
        X[:, :] = Xn
        U[:] = Un
        f[:] = fn
        lam[:] = lamn
        g0[:] = g0n
        rd[:] = rdn
        rdu[:] = rdun
        Dd[:, :] = Ddn
        et[:, :] = etn
        rg[:, :] = rgn
    return X, U, status, it, gap, lam


@njit(cache=True, error_model="numpy")
def max_violation(X, start, end, lay, cf):
    """Largest violation (scaled units) of the length rows of ``lay`` at ``X`` (the speed rows as ``||.|| - V``;
    ``<= 0`` means feasible; the energy row is checked exactly by the caller)."""
    N = X.shape[0]
    D = np.empty((N + 1, 3))
    for i in range(N + 1):
        for c in range(3):
            D[i, c] = _point(X, i, start, end, c) - _point(X, i - 1, start, end, c)
    worst = -np.inf
    for b in range(lay.shape[0]):
        form, ci = lay[b, 0], lay[b, 3]
        if form == F_SLOT or form == F_HALF:
            step = 4 if form == F_HALF else 0
            for n in range(N):
                c = ci + step * n
                worst = max(worst, cf[c] * X[n, 0] + cf[c + 1] * X[n, 1] + cf[c + 2] * X[n, 2] - cf[c + 3])
        elif form == F_NORM:
            for i in range(N + 1):
                worst = max(worst, math.sqrt(D[i, 0] * D[i, 0] + D[i, 1] * D[i, 1]) - cf[ci])
        elif form == F_MOVE:
            for i in range(N + 1):
                worst = max(worst, cf[ci] * D[i, 0] + cf[ci + 1] * D[i, 1] + cf[ci + 2] * D[i, 2] - cf[ci + 3])
    return worst

"""Numba kernels of the fast SCA back end, part 1: surrogate and constraints (see :mod:`uav_secrecy.trajectory.fast`;
the Newton system and the interior-point iterations are in :mod:`.fast_ipm`).

Everything here works on the *scaled* problem (lengths in ``LENGTH_UNIT_M``) and in natural logarithms
(nats); the wrapper converts to bps/Hz. Decision variables are stored per slot as rows of ``X (N, 4)``:
``(x, y, z, e)`` with ``e`` the epigraph variable of the Type-I eavesdropping term (only used when
``emode == 1``). The flat variable index of ``X[n, c]`` is ``4 n + c``, so every constraint couples only
indices less than ``BW + 1 = 6`` apart and the Newton matrix is block tridiagonal (4x4 blocks; a symmetric
band matrix of half-bandwidth ``BW = 5``), assembled in LAPACK lower band form ``ab[k, i] = H[i + k, i]`` and
factored by :func:`block_cholesky`.

The gain law is data: ``law`` is the channel model's record (:meth:`uav_secrecy.channels.ChannelModel.law`)
and every gain, path loss and derivative comes from :mod:`uav_secrecy.channels.compiled`. With the path
loss ``l_k = rho / g_k`` of node ``k`` (the paper's zeta_k, eta_j; convex in the position, which the Python
wrapper checks), the surrogate of an active slot ``n`` (``p_n > 0`` and a positive current secrecy rate;
other slots are 0) is

    r_n(x) = A0_n - sum_k c_nk l_k(x) - phi_n(x),                  (eq. (33), eliminated zeta_k = l_k)
    E_nj(x) = Ec_nj + G_nj . (x - x^m)                  (tangent plane of l_j, eq. (34)),
    phi_n = log(1 + a_n / min_j E_nj)   (Type I; epigraph ``e <= E_nj``, emode 1; J = 1 uses emode 2)
    phi_n = log(1 + sum_j a_n / E_nj)   (Type II, emode 2),  a_n = rho p_n.

Node rows are ``(x, y, offset, eps2)``: the worst-case distance offset over the node's uncertainty disk
(``+r`` receivers, ``-r`` eavesdroppers, 0 when known; :func:`uav_secrecy.gains.sq_distance_offset`) and, for
receivers, the squared smoothing length added to an exactly known node's squared horizontal distance in the
surrogate when the law is not smooth over a node (0 otherwise; an upper bound of the path loss, which
increases in it).

The interior-point method minimises ``f0 = sum_n (sum_k c_nk l_k + phi_n)`` (= const - sum_n r_n).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..channels.compiled import gain, path_loss_terms
from ..gains_jit import offset_factor, smoothed_receiver_s, sq_distance_offset

BW = 5  # half-bandwidth of the Newton matrix with the (x, y, z, e) per-slot interleaving
SFLOOR = 10.0  # initial multipliers: s0 >= SFLOOR ||grad f0|| / ||barrier gradient|| (tuned: 8-15 iterations)


@njit(cache=True, error_model="numpy", inline="always")
def receiver_s(dx, dy, Wr, k):
    """``(s, t, gx, gy)``: the squared horizontal receiver distance the surrogate uses (exact, or plus the
    row's ``eps2`` for a law with a kink over the node, or the smoothed worst case of
    :func:`uav_secrecy.gains.smoothed_receiver_s` with an offset; each at least the exact one, so the
    surrogate stays a lower bound), with ``grad s = 2 t (dx, dy)`` and ``Hess s = 2 (t I + (1 - t) g g^T)``."""
    off = Wr[k, 2]
    if off == 0.0:
        return dx * dx + dy * dy + Wr[k, 3], 1.0, 0.0, 0.0
    return smoothed_receiver_s(dx, dy, off)


@njit(cache=True, error_model="numpy", inline="always")
def receiver_path_loss(law, x, y, z, Wr, k):
    """The surrogate's path loss ``l_k`` at ``(x, y, z)`` (:func:`receiver_s`)."""
    s = receiver_s(x - Wr[k, 0], y - Wr[k, 1], Wr, k)[0]
    return path_loss_terms(law, s, z)[0]


# --------------------------------------------------------------------------- #
# Linearisation (eqs. (33)-(34)) and surrogate value
# --------------------------------------------------------------------------- #
@njit(cache=True, error_model="numpy")
def linearise(Xc, p, law, Wr, We, noncolluding, act, apw, lc, A0, Ec, G):
    """Fill the surrogate data at the current point ``Xc (N, 3)``; returns the number of active slots.

    act (N,) bool, apw (N,) = rho p, lc (N, K) legit coefficients (nats), A0 (N,) constants (nats),
    Ec (N, J) = l_j(Xc), G (N, J, 3) gradient of l_j at Xc (module docstring; the exact worst case over the
    uncertainty disks, whose path loss is convex too: a subgradient on a disk, and over a node where a law
    has a kink).
    """
    N = Xc.shape[0]
    K = Wr.shape[0]
    J = We.shape[0]
    rho = law[1]
    nact = 0
    for n in range(N):
        x = Xc[n, 0]
        y = Xc[n, 1]
        z = Xc[n, 2]
        a = rho * p[n]
        apw[n] = a
        # current rate R-bar (the power step's a_n, b_n)
        s = 0.0
        for k in range(K):
            s += p[n] * gain(law, sq_distance_offset(x - Wr[k, 0], y - Wr[k, 1], 0.0, Wr[k, 2]), z)
        b = 0.0
        for j in range(J):
            dx = x - We[j, 0]
            dy = y - We[j, 1]
            sh = sq_distance_offset(dx, dy, 0.0, We[j, 2])
            pl, ga, _, gz, _, _ = path_loss_terms(law, sh, z)
            Ec[n, j] = pl
            # tangent plane of the convex l_j (of the effective distance: a subgradient on a disk)
            fe = offset_factor(dx, dy, We[j, 2]) * ga if sh > 0.0 else 0.0
            G[n, j, 0] = fe * dx
            G[n, j, 1] = fe * dy
            G[n, j, 2] = gz
            g = a / pl
            if noncolluding:
                if g > b:
                    b = g
            else:
                b += g
        rbar = math.log1p(s) - math.log1p(b)
        if p[n] > 0.0 and rbar > 0.0:
            act[n] = True
            nact += 1
            A0[n] = math.log1p(s)
            for k in range(K):
                zeta = rho / gain(law, sq_distance_offset(x - Wr[k, 0], y - Wr[k, 1], 0.0, Wr[k, 2]), z)
                c = a / (zeta * zeta) / (1.0 + s)
                lc[n, k] = c
                A0[n] += c * zeta
        else:
            act[n] = False
            A0[n] = 0.0
            for k in range(K):
                lc[n, k] = 0.0
    return nact


@njit(cache=True, error_model="numpy")
def surrogate_sum(X, Xc, act, apw, lc, A0, Ec, G, Wr, law, noncolluding):
    """``sum_n r_n`` (nats) at ``X (N, >=3)``; ``-inf`` if a tangent plane of an active slot is <= 0."""
    N = X.shape[0]
    K = Wr.shape[0]
    J = Ec.shape[1]
    tot = 0.0
    for n in range(N):
        if not act[n]:
            continue
        x = X[n, 0]
        y = X[n, 1]
        z = X[n, 2]
        r = A0[n]
        for k in range(K):
            r -= lc[n, k] * receiver_path_loss(law, x, y, z, Wr, k)
        if J > 0:
            a = apw[n]
            emin = np.inf
            ssum = 0.0
            for j in range(J):
                E = Ec[n, j] + G[n, j, 0] * (x - Xc[n, 0]) + G[n, j, 1] * (y - Xc[n, 1]) + G[n, j, 2] * (z - Xc[n, 2])
                if not E > 0.0:
                    return -np.inf
                if E < emin:
                    emin = E
                ssum += a / E
            if noncolluding:
                r -= math.log1p(a / emin)
            else:
                r -= math.log1p(ssum)
        tot += r
    return tot


# --------------------------------------------------------------------------- #
# Constraints, flat layout
# --------------------------------------------------------------------------- #
# All inequality constraints f_i(X) <= 0 live in one vector of length M = 5 N + 3 + N J:
#   [0, N+1)            speed      ||q[i] - q[i-1]||^2 - V^2          (i = 0..N; q[-1], q[N] the endpoints)
#   [N+1, 2N+2)         climb      z[i] - z[i-1] - V_up
#   [2N+2, 3N+3)        descent    z[i-1] - z[i] - V_down
#   [3N+3, 4N+3)        z_min - z[n]
#   [4N+3, 5N+3)        z[n] - z_max
#   [5N+3, 5N+3+NJ)     epigraph   e[n] - E_nj(x)                     (emode 1, active slots)
# ``on[i]`` tells which are present (speed only if xy is optimised, the z rows only if z is).


@njit(cache=True, error_model="numpy")
def constraint_mask(N, J, act, emode, opt_xy, opt_z):
    M = 5 * N + 3 + N * J
    on = np.zeros(M, dtype=np.bool_)
    if opt_xy:
        on[0:N + 1] = True
    if opt_z:
        on[N + 1:5 * N + 3] = True
    if emode == 1:
        for n in range(N):
            if act[n]:
                for j in range(J):
                    on[5 * N + 3 + n * J + j] = True
    return on


@njit(cache=True, error_model="numpy", inline="always")
def _point(X, i, start, end, c):
    if i < 0:
        return start[c]
    if i >= X.shape[0]:
        return end[c]
    return X[i, c]


@njit(cache=True, error_model="numpy", inline="always")
def _eplane(X, Xc, Ec, G, n, j):
    return (Ec[n, j] + G[n, j, 0] * (X[n, 0] - Xc[n, 0]) + G[n, j, 1] * (X[n, 1] - Xc[n, 1])
            + G[n, j, 2] * (X[n, 2] - Xc[n, 2]))


@njit(cache=True, error_model="numpy")
def init_epigraph(X, Xc, act, Ec, G):
    """``e[n] = 0.9 min_j E_nj(x)`` on active slots (0 elsewhere)."""
    for n in range(X.shape[0]):
        if not act[n]:
            X[n, 3] = 0.0
            continue
        emin = np.inf
        for j in range(Ec.shape[1]):
            emin = min(emin, _eplane(X, Xc, Ec, G, n, j))
        X[n, 3] = 0.9 * emin


@njit(cache=True, error_model="numpy")
def constraints(X, Xc, act, emode, Ec, G, start, end, V, Vu, Vd, zmin, zmax, on, f, Dd):
    """Evaluate ``f`` at ``X``; True iff every present constraint is strictly negative and ``X`` lies in
    the objective's domain (``e > 0`` resp. ``E_j > 0`` on active slots)."""
    N = X.shape[0]
    J = Ec.shape[1]
    ok = True
    V2 = V * V
    for i in range(N + 1):
        for c in range(3):
            Dd[i, c] = _point(X, i, start, end, c) - _point(X, i - 1, start, end, c)
    if on[0]:
        for i in range(N + 1):
            dx = Dd[i, 0]
            dy = Dd[i, 1]
            v = dx * dx + dy * dy - V2
            f[i] = v
            if not v < 0.0:
                ok = False
    if on[N + 1]:
        for i in range(N + 1):
            dz = Dd[i, 2]
            f[N + 1 + i] = dz - Vu
            f[2 * N + 2 + i] = -dz - Vd
            if not (dz - Vu < 0.0 and -dz - Vd < 0.0):
                ok = False
        for n in range(N):
            f[3 * N + 3 + n] = zmin - X[n, 2]
            f[4 * N + 3 + n] = X[n, 2] - zmax
            if not (zmin - X[n, 2] < 0.0 and X[n, 2] - zmax < 0.0):
                ok = False
    if emode > 0:
        o = 5 * N + 3
        for n in range(N):
            if not act[n]:
                continue
            if emode == 1:
                if not X[n, 3] > 0.0:
                    ok = False
                for j in range(J):
                    v = X[n, 3] - _eplane(X, Xc, Ec, G, n, j)
                    f[o + n * J + j] = v
                    if not v < 0.0:
                        ok = False
            else:
                for j in range(J):
                    if not _eplane(X, Xc, Ec, G, n, j) > 0.0:
                        ok = False
    return ok


@njit(cache=True, error_model="numpy")
def cons_accum(Dd, G, on, w, out):
    """``out += sum_i w_i grad f_i(X)`` over present constraints (``out`` flat, length 4N); ``Dd`` are the
    steps ``P_i - P_{i-1}`` at ``X`` (from :func:`constraints`)."""
    N = Dd.shape[0] - 1
    J = G.shape[1]
    if on[0]:
        for i in range(N + 1):
            wi = w[i]
            for c in range(2):
                d = 2.0 * wi * Dd[i, c]
                if i < N:
                    out[4 * i + c] += d
                if i >= 1:
                    out[4 * (i - 1) + c] -= d
    if on[N + 1]:
        for i in range(N + 1):
            wi = w[N + 1 + i] - w[2 * N + 2 + i]
            if i < N:
                out[4 * i + 2] += wi
            if i >= 1:
                out[4 * (i - 1) + 2] -= wi
        for n in range(N):
            out[4 * n + 2] += w[4 * N + 3 + n] - w[3 * N + 3 + n]
    o = 5 * N + 3
    for n in range(N):
        for j in range(J):
            k = o + n * J + j
            if on[k]:
                wi = w[k]
                out[4 * n + 0] -= wi * G[n, j, 0]
                out[4 * n + 1] -= wi * G[n, j, 1]
                out[4 * n + 2] -= wi * G[n, j, 2]
                out[4 * n + 3] += wi


@njit(cache=True, error_model="numpy")
def cons_dir(Dd, dX, G, on, g):
    """``g_i = grad f_i(X) . dX`` for present constraints (0 elsewhere)."""
    N = Dd.shape[0] - 1
    J = G.shape[1]
    g[:] = 0.0
    if on[0]:
        for i in range(N + 1):
            v = 0.0
            for c in range(2):
                d = 2.0 * Dd[i, c]
                if i < N:
                    v += d * dX[i, c]
                if i >= 1:
                    v -= d * dX[i - 1, c]
            g[i] = v
    if on[N + 1]:
        for i in range(N + 1):
            v = 0.0
            if i < N:
                v += dX[i, 2]
            if i >= 1:
                v -= dX[i - 1, 2]
            g[N + 1 + i] = v
            g[2 * N + 2 + i] = -v
        for n in range(N):
            g[3 * N + 3 + n] = -dX[n, 2]
            g[4 * N + 3 + n] = dX[n, 2]
    o = 5 * N + 3
    for n in range(N):
        for j in range(J):
            k = o + n * J + j
            if on[k]:
                g[k] = dX[n, 3] - G[n, j, 0] * dX[n, 0] - G[n, j, 1] * dX[n, 1] - G[n, j, 2] * dX[n, 2]


@njit(cache=True, error_model="numpy")
def primal_max_step(X, Dd, dX, act, emode, Ec, Xc, G, V, on, f, g):
    """Largest ``s`` (capped at 1e30) with every present constraint (and the domain) still satisfied along
    ``X + s dX``: exact for the linear rows, the positive root of the quadratic for the speed rows."""
    N = X.shape[0]
    J = G.shape[1]
    M = f.shape[0]
    smax = 1e30
    for k in range(M):
        if on[k] and g[k] > 0.0:
            if k <= N and on[0]:
                continue
            s = -f[k] / g[k]
            if s < smax:
                smax = s
    if on[0]:
        V2 = V * V
        for i in range(N + 1):
            d0 = Dd[i, 0]
            d1 = Dd[i, 1]
            e0 = 0.0
            e1 = 0.0
            if i < N:
                e0 += dX[i, 0]
                e1 += dX[i, 1]
            if i >= 1:
                e0 -= dX[i - 1, 0]
                e1 -= dX[i - 1, 1]
            a = e0 * e0 + e1 * e1
            if a <= 0.0:
                continue
            b = d0 * e0 + d1 * e1          # half the linear coefficient
            c = d0 * d0 + d1 * d1 - V2      # = f < 0
            disc = b * b - a * c
            # positive root of a s^2 + 2 b s + c = 0 (c < 0 so one root is positive); stable form
            r = -c / (b + math.sqrt(disc)) if b > 0.0 else (-b + math.sqrt(disc)) / a
            if r < smax:
                smax = r
    if emode > 0:
        for n in range(N):
            if not act[n]:
                continue
            if emode == 1:
                if dX[n, 3] < 0.0:
                    s = -X[n, 3] / dX[n, 3]
                    if s < smax:
                        smax = s
            else:
                for j in range(J):
                    E = _eplane(X, Xc, Ec, G, n, j)
                    dE = G[n, j, 0] * dX[n, 0] + G[n, j, 1] * dX[n, 1] + G[n, j, 2] * dX[n, 2]
                    if dE < 0.0:
                        s = -E / dE
                        if s < smax:
                            smax = s
    return smax

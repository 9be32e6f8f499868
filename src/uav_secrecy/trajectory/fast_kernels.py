"""Numba kernels of the fast SCA back end, part 1: surrogate and constraints (see :mod:`uav_secrecy.trajectory.fast`;
the Newton system and the interior-point iterations are in :mod:`.fast_ipm`).

Everything here works on the *scaled* problem (lengths in ``LENGTH_UNIT_M``) and in natural logarithms
(nats); the wrapper converts to bps/Hz. ``N`` here is the number of free slots (the endpoint form's last slot is
the end point, not a variable). Decision variables are stored per slot as rows of ``X (N, 4)``:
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
from .fast_layout import F_ENERGY, F_EPI, F_HALF, F_MOVE, F_NORM, F_SLOT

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
def linearise(Xc, p, law, Wr, We, noncolluding, act, apw, lc, A0, Ec, G, wr, we):
    """Fill the surrogate data at the current point ``Xc (N, 3)``; returns the number of active slots.

    act (N,) bool, apw (N,) = rho p, lc (N, K) legit coefficients (nats), A0 (N,) constants (nats),
    Ec (N, J) = l_j(Xc), G (N, J, 3) gradient of l_j at Xc (module docstring; the exact worst case over the
    uncertainty disks, whose path loss is convex too: a subgradient on a disk, and over a node where a law
    has a kink). ``wr (N, K)``, ``we (N, J)``: factors on each slot's node SNRs (a jammer's interference; ones
    without one): the receivers' coefficients use the weighted SNRs, and an eavesdropper's term ``a u / E`` is
    the plane divided by its factor (``Ec``, ``G`` hold ``E / u``).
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
            s += p[n] * wr[n, k] * gain(law, sq_distance_offset(x - Wr[k, 0], y - Wr[k, 1], 0.0, Wr[k, 2]), z)
        b = 0.0
        for j in range(J):
            dx = x - We[j, 0]
            dy = y - We[j, 1]
            sh = sq_distance_offset(dx, dy, 0.0, We[j, 2])
            pl, ga, _, gz, _, _ = path_loss_terms(law, sh, z)
            iu = 1.0 / we[n, j]
            Ec[n, j] = pl * iu
            # tangent plane of the convex l_j (of the effective distance: a subgradient on a disk), over u_j
            fe = offset_factor(dx, dy, We[j, 2]) * ga * iu if sh > 0.0 else 0.0
            G[n, j, 0] = fe * dx
            G[n, j, 1] = fe * dy
            G[n, j, 2] = gz * iu
            g = a / Ec[n, j]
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
                c = a * wr[n, k] / (zeta * zeta) / (1.0 + s)
                lc[n, k] = c
                A0[n] += c * zeta
        else:
            act[n] = False
            A0[n] = 0.0
            for k in range(K):
                lc[n, k] = 0.0
    return nact


@njit(cache=True, error_model="numpy", inline="always")
def node_terms(n, X, Wr, law, k, c, want_hess, g, h):
    """``c l_k`` of node ``k`` at slot ``n`` of ``X``; adds its gradient to ``g[:3]`` and (``want_hess``) its Hessian
    to ``h[:3, :3]`` (upper triangle). The law's path-loss terms (``grad l = (A dx, A dy, l_z)``, ``Hess l = [[A I +
    B v v^T, C v], [C v^T, l_zz]]`` in ``s = h^2``) composed with the node's surrogate distance ``s(q)``
    (:func:`receiver_s`: ``grad s = 2 t v``, ``Hess s = 2 (t I + (1 - t) g g^T)``): ``grad_q l = A t v``,
    ``Hess_qq l = A (t I + (1 - t) g g^T) + B t^2 v v^T``, ``Hess_qz l = C t v``."""
    v0 = X[n, 0] - Wr[k, 0]
    v1 = X[n, 1] - Wr[k, 1]
    s, t, gx, gy = receiver_s(v0, v1, Wr, k)
    pl, pa, pb, pz, pc, pzz = path_loss_terms(law, s, X[n, 2])
    u0 = t * v0
    u1 = t * v1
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
    return c * pl


@njit(cache=True, error_model="numpy", inline="always")
def plane_sign(emode):
    """The plane term's sign: ``+1`` for ``log(1 + sum a / E)`` (emode 2), ``-1`` for ``-log(C - sum a_p / E_p)``
    (emodes 3, 5: a jammer's receivers), 0 without one."""
    if emode == 2:
        return 1
    if emode == 3 or emode == 5:
        return -1
    return 0


@njit(cache=True, error_model="numpy")
def surrogate_sum(X, Xc, act, apw, lc, A0, Ec, G, Wr, law, noncolluding, emode, pnum, rconst):
    """``sum_n r_n`` (nats) at ``X (N, >=3)``; ``-inf`` outside the domain of an active slot's plane terms.

    Transmitter (emodes 0-2): ``r_n = A0_n - sum_k c_nk l_k - phi_n`` (module docstring). A jammer's step (emodes
    3-5, :func:`uav_secrecy.trajectory.fast.jammer_sca_step`): ``A0_n`` plus the eavesdroppers' term, ``-sum_k
    c_nk l_k`` (emode 3; no plane term: emode 0) or ``min_k (rconst_nk - c_nk l_k)`` (emodes 4, 5), plus, with
    receivers that suffer the jamming, ``log(apw_n - sum_p pnum_np / E_np)`` (emodes 3, 5)."""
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
        if emode >= 4:
            m = np.inf
            for k in range(K):
                m = min(m, rconst[n, k] - lc[n, k] * receiver_path_loss(law, x, y, z, Wr, k))
            if K > 0:
                r += m
        else:
            for k in range(K):
                r -= lc[n, k] * receiver_path_loss(law, x, y, z, Wr, k)
        if J > 0 and emode != 0 and emode != 4:
            a = apw[n]
            emin = np.inf
            ssum = 0.0
            for j in range(J):
                E = Ec[n, j] + G[n, j, 0] * (x - Xc[n, 0]) + G[n, j, 1] * (y - Xc[n, 1]) + G[n, j, 2] * (z - Xc[n, 2])
                if not E > 0.0:
                    return -np.inf
                if E < emin:
                    emin = E
                ssum += (a if emode <= 2 else pnum[n, j]) / E
            if emode <= 2:
                if noncolluding:
                    r -= math.log1p(a / emin)
                else:
                    r -= math.log1p(ssum)
            else:
                if not a - ssum > 0.0:
                    return -np.inf
                r += math.log(a - ssum)
        tot += r
    return tot


# --------------------------------------------------------------------------- #
# Constraints: the row layout derived from the motion table
# --------------------------------------------------------------------------- #
# Every inequality row f_k(X, U) <= 0 lives in one vector; ``lay (B, 4)`` lists its blocks ``(form, first row,
# rows, first coefficient in cf)``, built by ``fast._layout`` from the problem's motion table
# (:mod:`uav_secrecy.motion`). The free slots are X[0..nf-1]; move i = 0..nf goes from P_{i-1} to P_i with
# P_{-1} = start and P_nf = end. Forms:
#   F_NORM    ||(P_i - P_{i-1})_xy||^2 - V^2, i = 0..nf           cf: V
#   F_MOVE    a . (P_i - P_{i-1}) - b, i = 0..nf                    cf: a0, a1, a2, b (a on z alone, or on xy)
#   F_SLOT    a . X[n] - b, n = 0..nf-1                             cf: a0, a1, a2, b
#   F_HALF    a_n . X[n] - b_n, n = 0..nf-1 (per-slot coefficients)  cf: a_n0, a_n1, a_n2, b_n for every n
#   F_EPI     e[n] - E_nj(x), the Type-I epigraph (emode 1, active slots; the domain E > 0 in emode 2)
#   F_ENERGY  the propulsion-energy budget: row 0 (S(X) + w_z sum_i U_i + const) / B - 1 with the SCA bound
#             S = sum_i S_i(Delta_i) (J); then dz_i - u_i and -u_i for the climb slacks U (i = 0..nf) when the
#             altitude is free and W > 0 (``U_i >= max(dz_i, 0)``; W max(v_z, 0) is not differentiable)
#             cf: t, P0, P_i, U_tip, v0, d0 rho s A / 2, w_z = W L (J per scaled climb), B (J), L (m), const (J)
# ``on[k]`` tells which rows are present (``row_mask``); ``eg (nf + 1, 3)`` holds each move's current horizontal
# move (m) and induced ratio y_c (the SCA expansion point of the energy bound).


@njit(cache=True, error_model="numpy")
def row_mask(lay, cf, nf, J, act, emode, opt_xy, opt_z):
    """``on``: the rows present (a row whose variables are all frozen is a constant, checked in Python)."""
    M = 0
    for b in range(lay.shape[0]):
        M = max(M, lay[b, 1] + lay[b, 2])
    on = np.zeros(M, dtype=np.bool_)
    for b in range(lay.shape[0]):
        form, o, cnt, ci = lay[b, 0], lay[b, 1], lay[b, 2], lay[b, 3]
        if form == F_NORM:
            present = opt_xy
        elif form == F_MOVE or form == F_SLOT:
            present = (opt_xy and (cf[ci] != 0.0 or cf[ci + 1] != 0.0)) or (opt_z and cf[ci + 2] != 0.0)
        elif form == F_ENERGY:
            present = opt_xy or cnt > 1
        elif form == F_HALF:
            present = opt_xy or opt_z
        else:
            present = False
            if emode == 1 or emode >= 4:
                for n in range(nf):
                    if act[n]:
                        for j in range(J):
                            on[o + n * J + j] = True
        if present:
            on[o:o + cnt] = True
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
def init_node_epigraph(X, act, lc, rconst, Wr, law):
    """A jammer's step (emodes 4, 5): ``e[n]`` just below ``min_k (rconst_nk - c_nk l_k(x))`` on active slots, so that
    every node row ``e + c l_k - rconst <= 0`` holds strictly (0 elsewhere)."""
    g = np.zeros(4)
    h = np.zeros((4, 4))
    for n in range(X.shape[0]):
        if not act[n]:
            X[n, 3] = 0.0
            continue
        m = np.inf
        for k in range(Wr.shape[0]):
            m = min(m, rconst[n, k] - node_terms(n, X, Wr, law, k, lc[n, k], False, g, h))
        X[n, 3] = m - 1e-3 * max(1.0, abs(m))


# -- the energy bound per move (propulsion.surrogate_move_energy_j, compiled with its derivatives) -- #
@njit(cache=True, error_model="numpy", inline="always")
def psi(r, yc):
    """``(y, y', y'')``: the root ``y > 0`` of ``y^-2 - 2 y_c y = r`` and its derivatives in ``r`` (Newton from
    above, as :func:`uav_secrecy.propulsion._psi`)."""
    if r >= 0.0:
        y = min(1.0 / math.sqrt(r), (0.5 / yc) ** (1.0 / 3.0)) if r > 0.0 else (0.5 / yc) ** (1.0 / 3.0)
    else:
        y = max(-r / yc, (1.0 / yc) ** (1.0 / 3.0))
    for _ in range(100):
        step = (y * y * (2.0 * yc * y + r) - 1.0) / (y * (6.0 * yc * y + 2.0 * r))
        y -= step
        if abs(step) <= 1e-15 * y:
            break
    d1 = 1.0 / (-2.0 / (y * y * y) - 2.0 * yc)
    return y, d1, -6.0 / (y * y * y * y) * d1 * d1 * d1


@njit(cache=True, error_model="numpy", inline="always")
def move_energy(dx, dy, cf, ci, eg, i, want):
    """``(S, dS/dx, dS/dy, d2S/dx2, d2S/dxdy, d2S/dy2)`` of move ``i`` at the horizontal move ``(dx, dy)`` (scaled):
    ``t [P0 (1 + 3 v^2/U^2) + P_i psi(l - y_c^2) + k v^3]`` (J), ``l`` the tangent of ``v^2 / v0^2`` at the current
    move ``eg[i]``; derivatives only when ``want``."""
    t, p0, pi, ut, v0, k, L = cf[ci], cf[ci + 1], cf[ci + 2], cf[ci + 3], cf[ci + 4], cf[ci + 5], cf[ci + 8]
    mx, my = L * dx, L * dy
    m2 = mx * mx + my * my
    m = math.sqrt(m2)
    cx, cy, yc = eg[i, 0], eg[i, 1], eg[i, 2]
    sc = 1.0 / (t * t * v0 * v0)
    y, d1, d2 = psi((2.0 * (cx * mx + cy * my) - (cx * cx + cy * cy)) * sc - yc * yc, yc) if pi != 0.0 \
        else (0.0, 0.0, 0.0)
    b = 3.0 * p0 / (t * t * ut * ut)
    kk = k / (t * t * t)
    val = t * (p0 + b * m2 + pi * y + kk * m2 * m)
    if not want:
        return val, 0.0, 0.0, 0.0, 0.0, 0.0
    lx, ly = 2.0 * cx * sc, 2.0 * cy * sc      # gradient of l in the metre move
    gx = t * (2.0 * b * mx + pi * d1 * lx + 3.0 * kk * m * mx)
    gy = t * (2.0 * b * my + pi * d1 * ly + 3.0 * kk * m * my)
    hd = 2.0 * b + 3.0 * kk * m
    hq = 3.0 * kk / m if m > 0.0 else 0.0
    hxx = t * (hd + pi * d2 * lx * lx + hq * mx * mx)
    hxy = t * (pi * d2 * lx * ly + hq * mx * my)
    hyy = t * (hd + pi * d2 * ly * ly + hq * my * my)
    return val, L * gx, L * gy, L * L * hxx, L * L * hxy, L * L * hyy


@njit(cache=True, error_model="numpy", inline="always")
def _kahan(total, comp, x):
    """Neumaier's compensated sum: ``total + comp`` is the sum to about one rounding (the energy row's slack, the budget
    minus thousands of move energies, is resolved to ~1e-16 of the budget instead of ~N 1e-16)."""
    t = total + x
    if abs(total) >= abs(x):
        comp += (total - t) + x
    else:
        comp += (x - t) + total
    return t, comp


@njit(cache=True, error_model="numpy")
def energy_along(Dd, dX, U, dU, cf, ci, eg, s, nu):
    """``(f_E, df_E/ds)`` of the energy row at ``(X, U) + s (dX, dU)`` (``Dd``: the moves at ``X``)."""
    nf = dX.shape[0]
    tot = cf[ci + 9] - cf[ci + 7]
    comp = 0.0
    der = 0.0
    for i in range(nf + 1):
        ex = (dX[i, 0] if i < nf else 0.0) - (dX[i - 1, 0] if i >= 1 else 0.0)
        ey = (dX[i, 1] if i < nf else 0.0) - (dX[i - 1, 1] if i >= 1 else 0.0)
        v, gx, gy, _, _, _ = move_energy(Dd[i, 0] + s * ex, Dd[i, 1] + s * ey, cf, ci, eg, i, True)
        tot, comp = _kahan(tot, comp, v)
        der += gx * ex + gy * ey
    for i in range(nu):
        tot, comp = _kahan(tot, comp, cf[ci + 6] * (U[i] + s * dU[i]))
        der += cf[ci + 6] * dU[i]
    B = cf[ci + 7]
    return (tot + comp) / B, der / B


@njit(cache=True, error_model="numpy")
def constraints(X, U, Xc, act, emode, Ec, G, start, end, lay, cf, eg, on, f, Dd, et, lc, rconst, Wr, law, apw, pnum,
                rg):
    """Evaluate ``f`` at ``(X, U)`` (``Dd``: the moves; ``et (nf + 1, 6)``: each move's energy bound and its
    derivatives; ``rg (nf K, 3)``: the node rows' position gradients, emodes 4-5); True iff every present row is
    strictly negative and ``X`` lies in the objective's domain (``e > 0``, ``E_j > 0``, and ``apw - sum pnum / E > 0``
    for a jammer's receivers' term, on active slots)."""
    N = X.shape[0]
    J = Ec.shape[1]
    ok = True
    for i in range(N + 1):
        for c in range(3):
            Dd[i, c] = _point(X, i, start, end, c) - _point(X, i - 1, start, end, c)
    for b in range(lay.shape[0]):
        form, o, cnt, ci = lay[b, 0], lay[b, 1], lay[b, 2], lay[b, 3]
        if form == F_EPI:
            if emode > 0:
                K = Wr.shape[0]
                gk = np.zeros(4)
                hk = np.zeros((4, 4))
                sign = plane_sign(emode)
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
                    elif emode >= 4:
                        for k in range(K):
                            gk[0] = 0.0
                            gk[1] = 0.0
                            gk[2] = 0.0
                            v = X[n, 3] + node_terms(n, X, Wr, law, k, lc[n, k], False, gk, hk) - rconst[n, k]
                            r = n * K + k
                            rg[r, 0] = gk[0]
                            rg[r, 1] = gk[1]
                            rg[r, 2] = gk[2]
                            f[o + r] = v
                            if not v < 0.0:
                                ok = False
                    if sign != 0:
                        S = apw[n]
                        for j in range(J):
                            E = _eplane(X, Xc, Ec, G, n, j)
                            if not E > 0.0:
                                ok = False
                            elif sign < 0:
                                S -= pnum[n, j] / E
                        if sign < 0 and not S > 0.0:
                            ok = False
            continue
        if not on[o]:
            continue
        if form == F_NORM:
            V2 = cf[ci] * cf[ci]
            for i in range(N + 1):
                dx = Dd[i, 0]
                dy = Dd[i, 1]
                v = dx * dx + dy * dy - V2
                f[o + i] = v
                if not v < 0.0:
                    ok = False
        elif form == F_MOVE:
            a0, a1, a2, bound = cf[ci], cf[ci + 1], cf[ci + 2], cf[ci + 3]
            z_only = a0 == 0.0 and a1 == 0.0
            for i in range(N + 1):
                v = a2 * Dd[i, 2] - bound if z_only else a0 * Dd[i, 0] + a1 * Dd[i, 1] + a2 * Dd[i, 2] - bound
                f[o + i] = v
                if not v < 0.0:
                    ok = False
        elif form == F_SLOT or form == F_HALF:
            step = 4 if form == F_HALF else 0
            a0, a1, a2, bound = cf[ci], cf[ci + 1], cf[ci + 2], cf[ci + 3]
            z_only = step == 0 and a0 == 0.0 and a1 == 0.0
            for n in range(N):
                c = ci + step * n
                v = a2 * X[n, 2] - bound if z_only else \
                    cf[c] * X[n, 0] + cf[c + 1] * X[n, 1] + cf[c + 2] * X[n, 2] - cf[c + 3]
                f[o + n] = v
                if not v < 0.0:
                    ok = False
        elif form == F_ENERGY:
            nu = (cnt - 1) // 2
            tot = cf[ci + 9] - cf[ci + 7]
            comp = 0.0
            for i in range(N + 1):
                v, gx, gy, hxx, hxy, hyy = move_energy(Dd[i, 0], Dd[i, 1], cf, ci, eg, i, True)
                et[i, 0] = v
                et[i, 1] = gx
                et[i, 2] = gy
                et[i, 3] = hxx
                et[i, 4] = hxy
                et[i, 5] = hyy
                tot, comp = _kahan(tot, comp, v)
            for i in range(nu):
                tot, comp = _kahan(tot, comp, cf[ci + 6] * U[i])
                a = Dd[i, 2] - U[i]
                f[o + 1 + i] = a
                f[o + 1 + nu + i] = -U[i]
                if not (a < 0.0 and U[i] > 0.0):
                    ok = False
            v = (tot + comp) / cf[ci + 7]
            f[o] = v
            if not v < 0.0:
                ok = False
    return ok


@njit(cache=True, error_model="numpy", inline="always")
def _add_move(out, i, c, N, d):
    """``out += d (grad of P_i[c] - P_{i-1}[c])``: +d at slot i, -d at slot i - 1 (free slots only)."""
    if i < N:
        out[4 * i + c] += d
    if i >= 1:
        out[4 * (i - 1) + c] -= d


@njit(cache=True, error_model="numpy")
def cons_accum(Dd, G, lay, cf, et, on, w, out, outu, emode, rg):
    """``(out, outu) += sum_k w_k grad f_k`` over the present rows (``out`` flat over X, length 4N; ``outu`` over
    U); ``Dd`` and ``et`` are the moves and energy terms at the point (from :func:`constraints`)."""
    N = Dd.shape[0] - 1
    J = G.shape[1]
    for b in range(lay.shape[0]):
        form, o, cnt, ci = lay[b, 0], lay[b, 1], lay[b, 2], lay[b, 3]
        if form == F_EPI:
            if emode >= 4:      # node rows e + c l_k - rconst: gradient (rg, 1)
                K = cnt // N if N > 0 else 0
                for n in range(N):
                    for j in range(K):
                        r = n * K + j
                        if on[o + r]:
                            wi = w[o + r]
                            out[4 * n + 0] += wi * rg[r, 0]
                            out[4 * n + 1] += wi * rg[r, 1]
                            out[4 * n + 2] += wi * rg[r, 2]
                            out[4 * n + 3] += wi
                continue
            for n in range(N):
                for j in range(J):
                    k = o + n * J + j
                    if on[k]:
                        wi = w[k]
                        out[4 * n + 0] -= wi * G[n, j, 0]
                        out[4 * n + 1] -= wi * G[n, j, 1]
                        out[4 * n + 2] -= wi * G[n, j, 2]
                        out[4 * n + 3] += wi
            continue
        if not on[o]:
            continue
        if form == F_NORM:
            for i in range(N + 1):
                wi = w[o + i]
                for c in range(2):
                    _add_move(out, i, c, N, 2.0 * wi * Dd[i, c])
        elif form == F_MOVE:
            for c in range(3):
                a = cf[ci + c]
                if a != 0.0:
                    for i in range(N + 1):
                        _add_move(out, i, c, N, w[o + i] * a)
        elif form == F_SLOT:
            for c in range(3):
                a = cf[ci + c]
                if a != 0.0:
                    for n in range(N):
                        out[4 * n + c] += w[o + n] * a
        elif form == F_HALF:
            for n in range(N):
                wi = w[o + n]
                for c in range(3):
                    a = cf[ci + 4 * n + c]
                    if a != 0.0:
                        out[4 * n + c] += wi * a
        elif form == F_ENERGY:
            nu = (cnt - 1) // 2
            we = w[o] / cf[ci + 7]
            for i in range(N + 1):
                _add_move(out, i, 0, N, we * et[i, 1])
                _add_move(out, i, 1, N, we * et[i, 2])
            for i in range(nu):
                wa = w[o + 1 + i]
                outu[i] += we * cf[ci + 6] - wa - w[o + 1 + nu + i]
                _add_move(out, i, 2, N, wa)


@njit(cache=True, error_model="numpy")
def cons_dir(Dd, dX, dU, G, lay, cf, et, on, g, emode, rg):
    """``g_k = grad f_k . (dX, dU)`` for the present rows (0 elsewhere)."""
    N = Dd.shape[0] - 1
    J = G.shape[1]
    g[:] = 0.0
    for b in range(lay.shape[0]):
        form, o, cnt, ci = lay[b, 0], lay[b, 1], lay[b, 2], lay[b, 3]
        if form == F_EPI:
            if emode >= 4:
                K = cnt // N if N > 0 else 0
                for n in range(N):
                    for j in range(K):
                        r = n * K + j
                        if on[o + r]:
                            g[o + r] = dX[n, 3] + rg[r, 0] * dX[n, 0] + rg[r, 1] * dX[n, 1] + rg[r, 2] * dX[n, 2]
                continue
            for n in range(N):
                for j in range(J):
                    k = o + n * J + j
                    if on[k]:
                        g[k] = dX[n, 3] - G[n, j, 0] * dX[n, 0] - G[n, j, 1] * dX[n, 1] - G[n, j, 2] * dX[n, 2]
            continue
        if not on[o]:
            continue
        if form == F_SLOT:
            a0, a1, a2 = cf[ci], cf[ci + 1], cf[ci + 2]
            z_only = a0 == 0.0 and a1 == 0.0
            for n in range(N):
                g[o + n] = a2 * dX[n, 2] if z_only else a0 * dX[n, 0] + a1 * dX[n, 1] + a2 * dX[n, 2]
        elif form == F_HALF:
            for n in range(N):
                c = ci + 4 * n
                g[o + n] = cf[c] * dX[n, 0] + cf[c + 1] * dX[n, 1] + cf[c + 2] * dX[n, 2]
        elif form == F_NORM:
            for i in range(N + 1):
                v = 0.0
                for c in range(2):
                    d = 2.0 * Dd[i, c]
                    if i < N:
                        v += d * dX[i, c]
                    if i >= 1:
                        v -= d * dX[i - 1, c]
                g[o + i] = v
        elif form == F_MOVE:
            if cf[ci] == 0.0 and cf[ci + 1] == 0.0:
                a2 = cf[ci + 2]
                for i in range(N + 1):
                    g[o + i] = a2 * ((dX[i, 2] if i < N else 0.0) - (dX[i - 1, 2] if i >= 1 else 0.0))
                continue
            for i in range(N + 1):
                v = 0.0
                for c in range(3):
                    a = cf[ci + c]
                    if a != 0.0:
                        if i < N:
                            v += a * dX[i, c]
                        if i >= 1:
                            v -= a * dX[i - 1, c]
                g[o + i] = v
        elif form == F_ENERGY:
            nu = (cnt - 1) // 2
            tot = 0.0
            for i in range(N + 1):
                e0 = (dX[i, 0] if i < N else 0.0) - (dX[i - 1, 0] if i >= 1 else 0.0)
                e1 = (dX[i, 1] if i < N else 0.0) - (dX[i - 1, 1] if i >= 1 else 0.0)
                tot += et[i, 1] * e0 + et[i, 2] * e1
            for i in range(nu):
                e2 = (dX[i, 2] if i < N else 0.0) - (dX[i - 1, 2] if i >= 1 else 0.0)
                g[o + 1 + i] = e2 - dU[i]
                g[o + 1 + nu + i] = -dU[i]
                tot += cf[ci + 6] * dU[i]
            g[o] = tot / cf[ci + 7]


@njit(cache=True, error_model="numpy")
def primal_max_step(X, U, Dd, dX, dU, act, emode, Ec, Xc, G, lay, cf, eg, on, f, g, lc, rconst, Wr, law, apw, pnum,
                    precise):
    """``(s, curv)``: the largest ``s`` (capped at 1e30) with every present row (and the domain) still satisfied along
    ``(X, U) + s (dX, dU)`` -- exact for the linear rows, the positive root of the quadratic for the speed rows, the
    root of the convex energy row (Newton from above; only its first step unless ``precise``, which then overestimates
    it) and the roots of a jammer's convex node rows and concave receivers' domain (Newton from above) -- and the
    energy row's curvature along the direction, ``(f(s') - f - s' g) / s'^2`` at the first point ``s'`` evaluated
    (0 without an energy row)."""
    N = X.shape[0]
    J = G.shape[1]
    smax = 1e30
    ebl = -1
    nbl = -1
    for b in range(lay.shape[0]):
        form, o, cnt, ci = lay[b, 0], lay[b, 1], lay[b, 2], lay[b, 3]
        if form == F_NORM:
            if not on[o]:
                continue
            V2 = cf[ci] * cf[ci]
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
                bq = d0 * e0 + d1 * e1          # half the linear coefficient
                c = d0 * d0 + d1 * d1 - V2      # = f < 0
                disc = bq * bq - a * c
                # positive root of a s^2 + 2 b s + c = 0 (c < 0 so one root is positive); stable form
                r = -c / (bq + math.sqrt(disc)) if bq > 0.0 else (-bq + math.sqrt(disc)) / a
                if r < smax:
                    smax = r
            continue
        if form == F_EPI and emode != 1:
            if plane_sign(emode) != 0:
                for n in range(N):
                    if not act[n]:
                        continue
                    for j in range(J):
                        E = _eplane(X, Xc, Ec, G, n, j)
                        dE = G[n, j, 0] * dX[n, 0] + G[n, j, 1] * dX[n, 1] + G[n, j, 2] * dX[n, 2]
                        if dE < 0.0:
                            s = -E / dE
                            if s < smax:
                                smax = s
            if emode >= 4:
                nbl = b
            continue
        if form == F_EPI:
            for n in range(N):
                if act[n] and dX[n, 3] < 0.0:
                    s = -X[n, 3] / dX[n, 3]
                    if s < smax:
                        smax = s
        first = o + 1 if form == F_ENERGY else o
        if form == F_ENERGY and on[o]:
            ebl = b
        for k in range(first, o + cnt):
            if on[k] and g[k] > 0.0:
                s = -f[k] / g[k]
                if s < smax:
                    smax = s
    curv = 0.0
    if ebl >= 0:
        o, cnt, ci = lay[ebl, 1], lay[ebl, 2], lay[ebl, 3]
        # convex along the line: its tangent at 0 reaches 0 at -f / g, beyond the root; Newton steps from a point at or
        # above the root decrease to it, stopped once a step is below 0.3 % (then the 0.99 fraction stays inside)
        s = min(smax, 2.0)
        if g[o] > 0.0:
            s = min(s, -f[o] / g[o])
        val, der = energy_along(Dd, dX, U, dU, cf, ci, eg, s, (cnt - 1) // 2)
        curv = max(val - f[o] - s * g[o], 0.0) / (s * s) if s > 0.0 else 0.0
        if not val < 0.0:
            for _ in range(60 if precise else 1):
                if not der > 0.0:
                    break
                s_new = s - val / der
                if not s_new < s:
                    break
                done = s - s_new <= 3e-3 * s_new
                s = s_new
                if done:
                    break
                val, der = energy_along(Dd, dX, U, dU, cf, ci, eg, s, (cnt - 1) // 2)
                if val <= 0.0:
                    break
            smax = min(smax, s)
    if plane_sign(emode) < 0 or nbl >= 0:
        smax = min(smax, _jammer_max_step(X, dX, act, emode, Ec, Xc, G, lay, nbl, on, f, lc, rconst, Wr, law, apw,
                                          pnum, min(smax, 2.0)))
    return smax, curv


@njit(cache=True, error_model="numpy")
def _jammer_max_step(X, dX, act, emode, Ec, Xc, G, lay, nbl, on, f, lc, rconst, Wr, law, apw, pnum, s_hi):
    """The largest step up to ``s_hi`` (within the planes' domain) that keeps a jammer's step in its domain: each
    slot's ``apw - sum_p pnum_p / E_p > 0`` (concave along the line) and each node row ``e + c l_k - rconst < 0``
    (convex along the line), by Newton's method from ``s_hi`` down to the first root (monotone for both)."""
    N = X.shape[0]
    J = Ec.shape[1]
    K = Wr.shape[0]
    best = s_hi
    Xt = np.zeros((1, 4))
    gk = np.zeros(4)
    hk = np.zeros((4, 4))
    for n in range(N):
        if not act[n]:
            continue
        if plane_sign(emode) < 0:
            s = best
            for _ in range(60):
                S = apw[n]
                dS = 0.0
                for j in range(J):
                    E = Ec[n, j] + G[n, j, 0] * (X[n, 0] + s * dX[n, 0] - Xc[n, 0]) + \
                        G[n, j, 1] * (X[n, 1] + s * dX[n, 1] - Xc[n, 1]) + G[n, j, 2] * (X[n, 2] + s * dX[n, 2] - Xc[n, 2])
                    dE = G[n, j, 0] * dX[n, 0] + G[n, j, 1] * dX[n, 1] + G[n, j, 2] * dX[n, 2]
                    S -= pnum[n, j] / E
                    dS += pnum[n, j] * dE / (E * E)
                if S > 0.0:
                    break
                if not dS < 0.0:
                    s = 0.0
                    break
                s_new = s - S / dS
                if not s_new < s:
                    break
                s = s_new
            best = min(best, s)
        if nbl >= 0:
            o = lay[nbl, 1]
            for k in range(K):
                if not on[o + n * K + k]:
                    continue
                s = best
                for _ in range(60):
                    for c in range(4):
                        Xt[0, c] = X[n, c] + s * dX[n, c]
                    gk[0] = 0.0
                    gk[1] = 0.0
                    gk[2] = 0.0
                    v = Xt[0, 3] + node_terms(0, Xt, Wr, law, k, lc[n, k], False, gk, hk) - rconst[n, k]
                    if v < 0.0:
                        break
                    dv = dX[n, 3] + gk[0] * dX[n, 0] + gk[1] * dX[n, 1] + gk[2] * dX[n, 2]
                    if not dv > 0.0:
                        s = 0.0
                        break
                    s_new = s - v / dv
                    if not s_new < s:
                        break
                    s = s_new
                best = min(best, s)
    return best

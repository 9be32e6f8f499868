"""Compiled (numba) kernels of the power step: eq. (28) per slot and the paper's bisection on ``nu``.

:func:`slot_power` is the one implementation of eq. (28); :mod:`uav_secrecy.power` calls the array kernels
below (through :mod:`uav_secrecy.aot`, which serves their ahead-of-time compiled copies when they are built,
so that a solve does not start numba), and the certificate's reward ``uav_secrecy.bounds.rewards.phi``
inlines :func:`slot_power`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["slot_power"]

_LN2 = math.log(2.0)


@njit(cache=True, fastmath=False)
def slot_power(a: float, b: float, nu: float, peak_power_w: float) -> float:
    """Eq. (28) for one slot: the maximiser over ``0 <= p <= P_peak`` of ``log2(1+ap) - log2(1+bp) - nu p``.

    Zero when ``a <= b`` (or ``P_peak <= 0``); ``P_peak`` when ``nu <= 0``; otherwise the positive root of
    ``(1+ap)(1+bp) = c``, ``c = (a-b)/(nu ln 2)``, in the cancellation-free form
    ``p = 2(c-1) / ((a+b) + sqrt((a-b)^2 + 4abc))`` (zero when ``c <= 1``), clipped to ``[0, P_peak]``.
    This is the one implementation of eq. (28): :func:`uav_secrecy.power.power_for_multiplier`, the root
    search of :func:`uav_secrecy.power.optimal_power` and the certificate's per-slot reward
    (``uav_secrecy.bounds.phi``) all call it.
    """
    if not (a > b) or not (peak_power_w > 0.0):
        return 0.0
    if nu <= 0.0:
        return peak_power_w
    c = (a - b) / (nu * _LN2)
    if not (c > 1.0):
        return 0.0
    disc = (a - b) * (a - b) + 4.0 * a * b * c
    if not (disc < math.inf):
        # nu so small that c (or 4abc) overflows: the root is then at least sqrt(c / (ab)), far above any
        # peak power (nu -> 0+ is the nu = 0 case, p = P_peak)
        return peak_power_w
    p = 2.0 * (c - 1.0) / ((a + b) + math.sqrt(max(disc, 0.0)))
    if p > peak_power_w:
        p = peak_power_w
    if p < 0.0:
        p = 0.0
    return p


@njit(cache=True)
def _slot_powers(a: np.ndarray, b: np.ndarray, nu: float, peak_power_w: float, out: np.ndarray) -> None:
    for i in range(a.shape[0]):
        out[i] = slot_power(a[i], b[i], nu, peak_power_w)


@njit(cache=True)
def _total_power(a: np.ndarray, b: np.ndarray, nu: float, peak_power_w: float) -> float:
    """``sum_n p_n(nu)`` of :func:`slot_power`, compiled: the root search evaluates it ~15 times per power
    step, where NumPy's per-call overhead dominated."""
    total = 0.0
    for i in range(a.shape[0]):
        total += slot_power(a[i], b[i], nu, peak_power_w)
    return total


@njit(cache=True)
def _bisect_log_multiplier(a: np.ndarray, b: np.ndarray, peak_power_w: float, budget: float, log_lo: float,
                           log_hi: float) -> float:
    """The paper's bisection on the multiplier (after eq. (28)), compiled, in ``log nu``: the total power
    ``sum_n p_n(nu)`` decreases in ``nu``; ``[log_lo, log_hi]`` brackets ``total = budget``. Stops at the
    resolution of the doubles (an interval of ``1e-14 + 4 eps |log nu|``), the accuracy SciPy's ``brentq``
    is asked for in the tests that cross-check it (:mod:`tests.test_power`)."""
    lo, hi = log_lo, log_hi
    for _ in range(2000):
        mid = 0.5 * (lo + hi)
        if hi - lo <= 1e-14 + 8.881784197001252e-16 * abs(mid):
            break
        if _total_power(a, b, math.exp(mid), peak_power_w) - budget > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# --------------------------------------------------------------------------- #
# The jamming power step (cooperative jamming): one slot's rate as a function of the jamming power
# --------------------------------------------------------------------------- #
@njit(cache=True, error_model="numpy", inline="always")
def _jam_rate(x, n, gr, hr, ge, he, leak, colluding):
    """Slot ``n``'s secrecy rate (nats, not clipped) and its first two (right) derivatives at jamming power ``x``.

    ``gr (N, K)``, ``ge (N, J)``: the receivers' and eavesdroppers' SNRs of the transmitted signal; ``hr``,
    ``he``: their jamming INR per watt; ``leak = 1 - c`` (c = 1 when the receivers cancel the jamming).
    ``f(x) = ln(1 + sum_k gr_k / (1 + leak hr_k x)) - ln(1 + agg_j ge_j / (1 + he_j x))``, agg = max or sum
    (non-colluding: the derivatives of the branch that is largest just right of ``x``).
    """
    L = 0.0
    L1 = 0.0
    L2 = 0.0
    for k in range(gr.shape[1]):
        u = leak * hr[n, k]
        d = 1.0 + u * x
        t = gr[n, k] / d
        L += t
        L1 -= t * u / d
        L2 += 2.0 * t * u * u / (d * d)
    E = 0.0
    E1 = 0.0
    E2 = 0.0
    for j in range(ge.shape[1]):
        h = he[n, j]
        d = 1.0 + h * x
        t = ge[n, j] / d
        t1 = -t * h / d
        if colluding:
            E += t
            E1 += t1
            E2 += 2.0 * t * h * h / (d * d)
        elif t > E or (t == E and t1 > E1):  # ties: the branch that stays largest to the right
            E = t
            E1 = t1
            E2 = 2.0 * t * h * h / (d * d)
    a = 1.0 + L
    b = 1.0 + E
    return (math.log(a) - math.log(b), L1 / a - E1 / b,
            L2 / a - (L1 / a) * (L1 / a) - E2 / b + (E1 / b) * (E1 / b))


@njit(cache=True, error_model="numpy", inline="always")
def _branch_root(g, h, nu):
    """The maximiser over ``x >= 0`` of ``ln(1 + h x) - ln(1 + g + h x) - nu x`` (one eavesdropper, receivers
    that cancel the jamming): the stationary point ``h g / (u (u + g)) = nu``, ``u = 1 + h x``, i.e.
    ``u = (sqrt(g^2 + 4 h g / nu) - g) / 2`` written without cancellation; 0 if that ``u <= 1``."""
    if not (g > 0.0 and h > 0.0):
        return 0.0
    if nu <= 0.0:
        return math.inf
    r = 4.0 * h * g / nu
    u = r / (2.0 * (math.sqrt(g * g + r) + g))
    return (u - 1.0) / h if u > 1.0 else 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _jam_value(x, n, nu, gr, hr, ge, he, leak, colluding):
    return max(_jam_rate(x, n, gr, hr, ge, he, leak, colluding)[0], 0.0) - nu * x


@njit(cache=True, error_model="numpy")
def _stationary(lo, hi, n, nu, gr, hr, ge, he, leak, colluding):
    """A local maximiser of ``f_n(x) - nu x`` in ``[lo, hi]``: an end if the slope does not change sign from
    + to - there, else Newton's method on the slope safeguarded by bisection (kinks included)."""
    s_lo = _jam_rate(lo, n, gr, hr, ge, he, leak, colluding)[1] - nu
    if not (s_lo > 0.0):
        return lo
    s_hi = _jam_rate(hi, n, gr, hr, ge, he, leak, colluding)[1] - nu
    if s_hi >= 0.0:
        return hi
    x = 0.5 * (lo + hi)
    for _ in range(100):
        _, f1, f2 = _jam_rate(x, n, gr, hr, ge, he, leak, colluding)
        s = f1 - nu
        if s > 0.0:
            lo = x
        else:
            hi = x
        if hi - lo <= 1e-13 * hi or s == 0.0:
            break
        step = -s / f2 if f2 < 0.0 else math.nan
        nx = x + step
        if not (lo < nx < hi):
            nx = 0.5 * (lo + hi)
        elif abs(step) <= 1e-14 * x:
            x = nx
            break
        x = nx
    return x


@njit(cache=True, error_model="numpy")
def _jam_slot_best(n, nu, peak, gr, hr, ge, he, leak, colluding, grid, fgrid):
    """The maximiser over ``0 <= x <= peak`` of ``[f_n(x)]^+ - nu x`` (:func:`_jam_rate`).

    * Receivers that cancel the jamming (``leak = 0``): ``f_n`` is concave (the eavesdroppers' term
      ``-ln(1 + S)`` of a convex decreasing ``S``, or a minimum of such branches). With one eavesdropper or
      non-colluding ones the maximiser is among each branch's stationary point (:func:`_branch_root`, closed
      form), the branches' crossings and the ends; colluding ones: Newton's method on the slope.
    * Otherwise ``f_n`` is not concave: the best point of ``grid`` (fractions of ``peak``; ``fgrid[n]`` holds
      ``[f_n]^+`` there) refined to the local maximum between its neighbours.
    The point ``x = 0`` is always a candidate, so ``[f]^+`` (a slot can be given up) is handled exactly.
    """
    if not (peak > 0.0):
        return 0.0
    best_x = 0.0
    best_v = _jam_value(0.0, n, nu, gr, hr, ge, he, leak, colluding)
    J = ge.shape[1]
    if leak == 0.0 and (J == 1 or not colluding):
        for i in range(J + 1 + J * (J - 1) // 2):
            if i < J:
                x = _branch_root(ge[n, i], he[n, i], nu)
            elif i == J:
                x = peak
            else:  # crossing of branches a < b: ge_a (1 + he_b x) = ge_b (1 + he_a x)
                m = i - J - 1
                a = 0
                while m >= J - 1 - a:
                    m -= J - 1 - a
                    a += 1
                b = a + 1 + m
                den = ge[n, b] * he[n, a] - ge[n, a] * he[n, b]
                x = (ge[n, a] - ge[n, b]) / den if den != 0.0 else -1.0
            if not (x > 0.0):
                continue
            if x > peak:
                x = peak
            v = _jam_value(x, n, nu, gr, hr, ge, he, leak, colluding)
            if v > best_v:
                best_v = v
                best_x = x
        return best_x
    if leak == 0.0:
        lo, hi = 0.0, peak
    else:
        G = grid.shape[0]
        gbest = -1
        gv = best_v
        for g in range(G):
            v = fgrid[n, g] - nu * grid[g] * peak
            if v > gv:
                gv = v
                gbest = g
        lo = 0.0 if gbest <= 0 else grid[gbest - 1] * peak
        hi = grid[0] * peak if gbest < 0 else (peak if gbest == G - 1 else grid[gbest + 1] * peak)
        if gbest >= 0:
            xg = grid[gbest] * peak
            vg = _jam_value(xg, n, nu, gr, hr, ge, he, leak, colluding)
            if vg > best_v:
                best_v = vg
                best_x = xg
    for x in (_stationary(lo, hi, n, nu, gr, hr, ge, he, leak, colluding), hi):
        v = _jam_value(x, n, nu, gr, hr, ge, he, leak, colluding)
        if v > best_v:
            best_v = v
            best_x = x
    return best_x


@njit(cache=True, error_model="numpy")
def jamming_grid_values(peak, gr, hr, ge, he, leak, colluding, grid, fgrid):
    """``fgrid[n, g] = [f_n(grid[g] peak)]^+``: the grid that :func:`_jam_slot_best` searches first (the same for
    every multiplier)."""
    for n in range(gr.shape[0]):
        for g in range(grid.shape[0]):
            fgrid[n, g] = _jam_value(grid[g] * peak, n, 0.0, gr, hr, ge, he, leak, colluding)


@njit(cache=True, error_model="numpy")
def jamming_powers(nu, peak, gr, hr, ge, he, leak, colluding, grid, fgrid, out):
    """``out[n]`` = :func:`_jam_slot_best` of every slot at multiplier ``nu``; returns their sum."""
    total = 0.0
    for n in range(gr.shape[0]):
        out[n] = _jam_slot_best(n, nu, peak, gr, hr, ge, he, leak, colluding, grid, fgrid)
        total += out[n]
    return total


@njit(cache=True, error_model="numpy")
def jamming_rates(x, gr, hr, ge, he, leak, colluding, out):
    """``out[n]`` = slot ``n``'s rate ``f_n(x_n)`` (nats, not clipped); returns ``sum_n [f_n]^+``."""
    total = 0.0
    for n in range(gr.shape[0]):
        out[n] = _jam_rate(x[n], n, gr, hr, ge, he, leak, colluding)[0]
        if out[n] > 0.0:
            total += out[n]
    return total


@njit(cache=True, error_model="numpy")
def jamming_slope_bound(gr, ge, he):
    """``max_n sum_j ge_nj he_nj``: the rate's derivative in the jamming power is at most this in every slot
    (``f' <= sum_j ge_j he_j / (1 + E) <= sum_j ge_j he_j``), so at a larger multiplier no slot jams."""
    top = 0.0
    for n in range(gr.shape[0]):
        s = 0.0
        for j in range(ge.shape[1]):
            s += ge[n, j] * he[n, j]
        top = max(top, s)
    return top


@njit(cache=True, error_model="numpy")
def jamming_bisect(log_lo, log_hi, budget, peak, gr, hr, ge, he, leak, colluding, grid, fgrid, out, out_lo):
    """The root in ``log nu`` of ``sum_n x_n(nu) = budget`` (:func:`jamming_powers`) from a bracket with the total
    above the budget at ``log_lo`` and within it at ``log_hi``, narrowed to a width of ``1e-10``: the Illinois
    variant of regula falsi, with a bisection whenever two steps have not halved the bracket (the total is
    non-increasing in ``nu`` but may jump where a slot's maximiser does). Leaves the powers at the final ``log_hi``
    (within the budget) in ``out`` and at ``log_lo`` in ``out_lo``; returns ``log_hi``."""
    f_lo = jamming_powers(math.exp(log_lo), peak, gr, hr, ge, he, leak, colluding, grid, fgrid, out_lo) - budget
    f_hi = jamming_powers(math.exp(log_hi), peak, gr, hr, ge, he, leak, colluding, grid, fgrid, out) - budget
    side = 0           # the end the last step moved: +1 the upper, -1 the lower (2: bisect this step)
    width0 = log_hi - log_lo
    for it in range(400):
        width = log_hi - log_lo
        if width <= 1e-10:
            break
        if it % 2 == 0:
            if it > 0 and width > 0.5 * width0:
                side = 2   # too slow: bisect this step
            width0 = width
        if side == 2 or not (f_lo > f_hi):
            t = 0.5 * (log_lo + log_hi)
            side = 0
        else:
            t = log_hi - f_hi * (log_hi - log_lo) / (f_hi - f_lo)
            # strictly inside the bracket (a tenth of the final width from each end)
            t = min(max(t, log_lo + 1e-11), log_hi - 1e-11)
        f = jamming_powers(math.exp(t), peak, gr, hr, ge, he, leak, colluding, grid, fgrid, out) - budget
        if f > 0.0:
            log_lo, f_lo = t, f
            if side == -1:
                f_hi *= 0.5
            side = -1
        else:
            log_hi, f_hi = t, f
            if side == 1:
                f_lo *= 0.5
            side = 1
    jamming_powers(math.exp(log_lo), peak, gr, hr, ge, he, leak, colluding, grid, fgrid, out_lo)
    jamming_powers(math.exp(log_hi), peak, gr, hr, ge, he, leak, colluding, grid, fgrid, out)
    return log_hi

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

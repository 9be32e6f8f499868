"""Optimal transmit power under a given trajectory: (P2-I.2) / (P2-II.2), eq. (28) and its footnote.

Given per-slot gains ``a_n`` (legitimate, ``sum_k g_bk``) and ``b_n`` (eavesdropping: ``max_j g_ej``
for Type-I, ``sum_j g_ej`` for Type-II), the problem

    max  (1/N) sum_n [log2(1 + a_n p_n) - log2(1 + b_n p_n)]^+
    s.t. (1/N) sum_n p_n <= P_ave,   0 <= p_n <= P_peak

is solved exactly: ``p_n = 0`` where ``a_n <= b_n``; on the useful slots the KKT solution is

    p_n(nu) = min(P_peak, [(-a-b+sqrt((a-b)^2 + 4ab(a-b)/(nu ln2))) / (2ab)]^+)      (28)

(water-filling ``[1/(nu ln2) - 1/a]^+`` when ``b = 0``), with the multiplier ``nu`` found by the paper's bisection
(on ``log nu``, compiled) of ``(1/N) sum_n p_n(nu) = P_ave``; SciPy's ``brentq`` cross-checks it in the
tests (it is not imported here: loading ``scipy.optimize`` would slow every CLI start). If all useful slots
at ``P_peak`` already fit in the budget (the footnote case), ``nu = 0`` and ``p_n = P_peak`` there.

Example
-------
>>> import numpy as np
>>> alloc = optimal_power(np.array([4.0, 2.0, 0.5]), np.array([1.0, 0.5, 1.0]), 1.0, 4.0)
>>> alloc.power_w.round(3), round(float(alloc.power_w.mean()), 12)
(array([1.374, 1.626, 0.   ]), 1.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .aot import kernels
from .results import ResultBase

__all__ = ["PowerAllocation", "constant_power", "optimal_power", "power_for_multiplier", "slot_power"]

_LN2 = math.log(2.0)
#: the compiled kernels (ahead-of-time copies when built, else numba's): ``slot_power`` lives there
_kernels = kernels("uav_secrecy.power_kernels")


def __getattr__(name: str):
    # eq. (28) per slot, compiled: imported lazily so that importing this module does not import numba
    if name == "slot_power":
        from .power_kernels import slot_power
        return slot_power
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass
class PowerAllocation(ResultBase):
    """Power plan of one power step.

    Attributes
    ----------
    power_w : ``(N,)`` transmit power per slot (W).
    multiplier : optimal Lagrange multiplier ``nu`` of the average-power constraint (0 if inactive).
    status : how the step ended (SciPy convention: 0 = success, positive = a usable result for a
        documented reason; the plan is optimal in every case)

        * 0 -- the average-power budget is met with equality (``nu > 0``), or the budget is zero;
        * 1 -- footnote case of eq. (28): the useful slots at ``P_peak`` fit in the budget (``nu = 0``);
        * 2 -- no useful slot (``a_n <= b_n`` everywhere): all powers are zero.
    message : one-line summary of the case.
    """

    power_w: np.ndarray
    multiplier: float
    status: int
    message: str

    @property
    def success(self) -> bool:
        """``status == 0`` (the average-power constraint is active)."""
        return self.status == 0

    @property
    def useful(self) -> np.ndarray:
        """Boolean mask of slots with positive power."""
        return self.power_w > 0


def power_for_multiplier(a: np.ndarray, b: np.ndarray, nu: float, peak_power_w: float) -> np.ndarray:
    """Eq. (28) for a given multiplier ``nu > 0`` (vectorised over broadcast ``a``, ``b``):
    :func:`~uav_secrecy.power_kernels.slot_power` per element. Slots with ``a <= b`` get zero; ``nu <= 0`` gives ``P_peak`` on the useful slots.

    Evaluated in the cancellation-free form ``p = 2(c-1) / ((a+b) + sqrt((a-b)^2 + 4abc))`` with
    ``c = (a-b)/(nu ln 2)``: the positive root of ``(1+ap)(1+bp) = c``, algebraically equal to (28).
    """
    a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    shape = a.shape
    a = np.ascontiguousarray(a).reshape(-1)
    b = np.ascontiguousarray(b).reshape(-1)
    out = np.empty(a.shape[0])
    _kernels._slot_powers(a, b, float(nu), float(peak_power_w), out)
    return out.reshape(shape)


def optimal_power(a: np.ndarray, b: np.ndarray, average_power_w: float, peak_power_w: float) -> PowerAllocation:
    """Solve the power step (P2-I.2)/(P2-II.2) exactly.

    Parameters
    ----------
    a, b : ``(N,)`` legitimate and eavesdropping gains per watt (SNR per W), ``>= 0``.
    average_power_w : P_ave (W), ``>= 0``.
    peak_power_w : P_peak (W), ``>= P_ave``.

    Output
    ------
    PowerAllocation
        ``power_w`` satisfies ``mean(p) <= P_ave`` (to rounding) and ``0 <= p <= P_peak``.
    """
    a = np.atleast_1d(np.asarray(a, dtype=float))
    b = np.broadcast_to(np.asarray(b, dtype=float), a.shape).astype(float)
    if a.ndim != 1:
        raise ValueError(f"a must be a vector, got shape {a.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))) or np.any(a < 0) or np.any(b < 0):
        raise ValueError("gains a and b must be finite and non-negative")
    p_ave = float(average_power_w)
    p_peak = float(peak_power_w)
    if not (p_ave >= 0 and p_peak >= 0 and math.isfinite(p_ave) and math.isfinite(p_peak)):
        raise ValueError("average_power_w and peak_power_w must be finite and non-negative")
    n = a.shape[0]
    useful = a > b
    count = int(np.count_nonzero(useful))
    if n == 0 or count == 0 or p_ave == 0.0 or p_peak == 0.0:
        return PowerAllocation(np.zeros(n), 0.0, 2 if count == 0 else 0,
                               "no slot with a_n > b_n: zero power" if count == 0 else "zero power budget")
    budget = n * p_ave
    # Footnote of eq. (28): the useful slots at full peak power fit in the budget -> nu = 0.
    if count * p_peak <= budget * (1.0 + 1e-12):
        p = np.where(useful, p_peak, 0.0)
        return PowerAllocation(p, 0.0, 1,
                               f"average-power constraint inactive: {count} useful slot(s) at P_peak "
                               f"use {count * p_peak / n:.6g} W <= P_ave = {p_ave:.6g} W")

    au, bu = a[useful], b[useful]
    diff = au - bu

    def excess(log_nu: float) -> float:
        return _kernels._total_power(au, bu, math.exp(log_nu), p_peak) - budget

    # nu_hi: every useful slot has c <= 1 -> p = 0 -> excess = -budget < 0.
    # nu_lo: every useful slot has p >= P_peak -> excess = count*P_peak - budget > 0.
    log_hi = math.log(float(np.max(diff)) / _LN2)
    log_lo = math.log(float(np.min(diff / ((1.0 + au * p_peak) * (1.0 + bu * p_peak)))) / _LN2)
    # widen until the signs are right (guards against rounding at the analytic ends)
    step = 1.0
    for _ in range(200):
        if excess(log_lo) > 0:
            break
        log_lo -= step
        step *= 2.0
    step = 1.0
    for _ in range(200):
        if excess(log_hi) < 0:
            break
        log_hi += step
        step *= 2.0
    log_nu = _kernels._bisect_log_multiplier(au, bu, p_peak, budget, log_lo, log_hi)
    nu = math.exp(log_nu)
    pu = power_for_multiplier(au, bu, nu, p_peak)
    total = pu.sum()
    if total > budget:  # rounding: scale down by at most a few ulps so the budget holds
        pu = pu * (budget / total)
    p = np.zeros(n)
    p[useful] = pu
    return PowerAllocation(p, nu, 0, f"average-power constraint active, nu = {nu:.6g}, {count} useful slot(s)")


def constant_power(num_slots: int, average_power_w: float) -> np.ndarray:
    """``p_n = P_ave`` for every slot (the "fly-hover-fly, constant power" benchmark)."""
    return np.full(int(num_slots), float(average_power_w))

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

__all__ = ["JAMMING_GRID", "PowerAllocation", "constant_power", "optimal_jamming_power", "optimal_power",
           "power_for_multiplier", "slot_power"]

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


#: the fractions of the peak power where the jamming power step looks for the best point of a slot whose rate
#: is not concave in the jamming power (geometric from 1e-6, then refined by golden-section search)
JAMMING_GRID = np.geomspace(1e-6, 1.0, 40)


def optimal_jamming_power(signal_receivers: np.ndarray, jamming_receivers: np.ndarray,
                          signal_eavesdroppers: np.ndarray, jamming_eavesdroppers: np.ndarray, *, colluding: bool,
                          cancel: bool, average_power_w: float, peak_power_w: float) -> PowerAllocation:
    """The jamming power step: the jammer's powers maximising the average secrecy rate for fixed flights and
    transmit powers (docs/model.md, "Cooperative jamming").

    Parameters
    ----------
    signal_receivers, signal_eavesdroppers : ``(N, K)``, ``(N, J)`` SNRs of the transmitted signal (``p g``).
    jamming_receivers, jamming_eavesdroppers : ``(N, K)``, ``(N, J)`` jamming INR per watt (``h``).
    colluding : the eavesdroppers combine their signals (sum of SINRs) instead of the best one alone.
    cancel : the receivers know and remove the jamming (``c = 1``): it then hurts only the eavesdroppers.
    average_power_w, peak_power_w : the jammer's average and peak power (W).

    Output
    ------
    PowerAllocation
        ``power_w (N,)`` with ``mean <= average_power_w`` and ``0 <= p_J <= peak_power_w``, maximising
        ``(1/N) sum_n [f_n(p_J[n])]^+`` with ``f_n = ln(1 + sum_k g_k / (1 + (1 - c) h_k p_J)) - ln(1 + agg_j g_j
        / (1 + h_j p_J))`` through the multiplier of the average-power constraint: per slot the maximiser of
        ``[f_n]^+ - nu p_J`` (closed form per eavesdropper when ``c = 1`` and the rate is a minimum of concave
        branches, else the best of a grid refined by golden-section search), with ``nu`` found by a bracketing root
        search (:func:`uav_secrecy.power_kernels.jamming_bisect`).
        With ``c = 1`` every slot's problem is concave and the step is exact; otherwise each slot's maximiser
        is found to the grid's resolution (the alternating optimisation keeps a step only if it improves).
    """
    gr = np.ascontiguousarray(signal_receivers, dtype=float)
    hr = np.ascontiguousarray(jamming_receivers, dtype=float)
    ge = np.ascontiguousarray(signal_eavesdroppers, dtype=float)
    he = np.ascontiguousarray(jamming_eavesdroppers, dtype=float)
    n = gr.shape[0]
    if ge.shape[1] == 0:
        ge = np.zeros((n, 1))
        he = np.zeros((n, 1))
    leak = 0.0 if cancel else 1.0
    p_ave, p_peak = float(average_power_w), float(peak_power_w)
    out = np.zeros(n)
    if n == 0 or p_ave <= 0.0 or p_peak <= 0.0:
        return PowerAllocation(out, 0.0, 2, "zero jamming power budget")
    colluding = bool(colluding)
    budget = n * p_ave
    data = (gr, hr, ge, he, leak, colluding)
    fgrid = np.zeros((n, JAMMING_GRID.shape[0]))
    if leak > 0.0:
        _kernels.jamming_grid_values(p_peak, *data, JAMMING_GRID, fgrid)
    if _kernels.jamming_powers(0.0, p_peak, *data, JAMMING_GRID, fgrid, out) <= budget * (1.0 + 1e-12):
        return PowerAllocation(out, 0.0, 1, "average jamming power constraint inactive")
    p, p_more, nu = _dual_powers(budget, p_peak, data, fgrid)
    best, best_value = p, _jamming_total(p, data)
    # a slot whose maximiser jumps at the multiplier (its rate is not concave, e.g. [f]^+ of a slot that jamming
    # makes useful) is also tried at its larger value with the others re-solved in the rest of the budget
    jumps = np.flatnonzero(p_more > p * (1.0 + 1e-9) + 1e-300)
    if jumps.size:
        gain = p_more[jumps] - p[jumps]
        for i in jumps[np.argsort(-gain, kind="stable")][:_JUMP_TRIES]:
            rest = np.arange(n) != i
            sub = tuple(a[rest] if isinstance(a, np.ndarray) else a for a in data)
            q = np.empty(n)
            q[i] = p_more[i]
            q[rest] = _dual_powers(budget - p_more[i], p_peak, sub, fgrid[rest])[0] if budget > p_more[i] else 0.0
            value = _jamming_total(q, data)
            if value > best_value:
                best, best_value = q, value
    best = _fill_budget(best, p_more, budget, *data)
    return PowerAllocation(best, nu, 0, f"average jamming power constraint active, nu = {nu:.6g}")


#: how many slots whose maximiser jumps at the multiplier the jamming power step tries at their larger value
_JUMP_TRIES = 4


def _jamming_total(p: np.ndarray, data: tuple) -> float:
    rates = np.empty(p.shape[0])
    return float(_kernels.jamming_rates(p, *data, rates))


def _dual_powers(budget: float, peak: float, data: tuple, fgrid: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Powers within ``budget`` from the multiplier of the average-power constraint (a bracketing search in
    ``log nu``), the powers at the bracket's smaller multiplier (above the budget) and the multiplier."""
    n = data[0].shape[0]
    out, out_lo = np.zeros(n), np.zeros(n)
    args = (peak, *data, JAMMING_GRID, fgrid)
    if n == 0 or _kernels.jamming_powers(0.0, *args, out) <= budget:
        return out, out.copy(), 0.0
    log_hi = math.log(max(_kernels.jamming_slope_bound(data[0], data[2], data[3]), 1e-300)) + 0.01
    log_lo = log_hi - 4.0
    for _ in range(200):
        if _kernels.jamming_powers(math.exp(log_lo), *args, out) > budget:
            break
        log_hi = log_lo
        log_lo -= 4.0
    log_nu = _kernels.jamming_bisect(log_lo, log_hi, budget, *args, out, out_lo)
    total = out.sum()
    if total > budget:
        out *= budget / total
    return out, out_lo, math.exp(log_nu)


def _fill_budget(p: np.ndarray, p_more: np.ndarray, budget: float, *rate_args) -> np.ndarray:
    """The powers ``p`` (within the budget) with slots switched to their value ``p_more`` at the bracket's other
    multiplier, best rate gain per watt first, while the budget allows: where a slot's maximiser jumps with the
    multiplier (a rate not concave in the power), the multiplier alone would leave part of the budget unused."""
    more = p_more > p
    if np.any(more):
        r, r_more = np.zeros(p.shape[0]), np.zeros(p.shape[0])
        _kernels.jamming_rates(p, *rate_args, r)
        _kernels.jamming_rates(p_more, *rate_args, r_more)
        extra = p_more - p
        gain = np.maximum(r_more, 0.0) - np.maximum(r, 0.0)
        left = budget - p.sum()
        p = p.copy()
        for i in np.flatnonzero(more)[np.argsort(-(gain[more] / extra[more]), kind="stable")]:
            if gain[i] > 0.0 and extra[i] <= left:
                p[i] = p_more[i]
                left -= extra[i]
    total = p.sum()
    if total > budget:  # rounding: scale down by at most a few ulps so the budget holds
        p = p * (budget / total)
    return p

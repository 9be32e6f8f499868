"""The chain relaxation of the box DP (``chain_bound``): ``k`` residue classes of slots with ``k``-step moves."""

from __future__ import annotations

import numpy as np

from ..aot import kernels
from .geometry import _offsets, _widths, altitude_moves
from .threads import run_all

_k = kernels("uav_secrecy.bounds.kernels")   # compiled ahead of time when built, else numba
NEG = -np.inf

__all__ = ["chain_bound"]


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

    def one_chain(r: int):
        slots = np.arange(r, n_slots, k)
        sw = np.ascontiguousarray(win[slots])
        so = _offsets(sw)
        idx = np.concatenate([np.arange(offs[s_], offs[s_ + 1]) for s_ in slots])
        sa = np.ascontiguousarray(active[idx])
        sr = np.ascontiguousarray(rew[idx])
        tmp = np.empty(int((sw[:, 3] * sw[:, 4] * sw[:, 5]).max()))
        fwd = np.empty(idx.shape[0])
        _k.dp_pass(sw, so, sa, sr, W, du, dd, True, fwd, tmp)
        value = float(np.max(fwd[int(so[-2]):int(so[-1])]))
        if not through:
            return value, None
        bwd = np.empty(idx.shape[0])
        _k.dp_pass(sw, so, sa, sr, W, du, dd, False, bwd, tmp)
        fwd += bwd
        np.subtract(fwd, sr, out=fwd, where=sa)
        return value, (idx, fwd)

    # the chains are independent DPs: they run side by side (threads.run_all; same values in any order)
    results = run_all([lambda r=r: one_chain(r) for r in range(min(k, n_slots))])
    total = float(sum(v for v, _ in results))
    if not through:
        return total, None
    thr = np.full(rew.shape[0], NEG)
    for v, (idx, t_) in results:
        thr[idx] = t_ + (total - v)
    return total, thr

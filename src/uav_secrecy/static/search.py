"""The certified 2D search over the horizontal location (P1-I.1 / P1-II.1) and the SNR benchmark.

2D search (exact up to a certified gap)
---------------------------------------
Two bounds make the search over ``q`` rigorous (:func:`solve_static`):

1. *Region.* ``b >= 0`` and the gain law's box bound ``g(h, z) <= g_max(h) = max over [z_min, z_max]``
   (non-increasing in ``h``; :meth:`uav_secrecy.channels.ChannelModel.box_gain_range`) give
   ``R(q, z, P) <= log2(1 + K P g_max(d_min(q)))``, ``d_min(q)`` the distance to the nearest GR. If a rate
   ``R0 > 0`` is achievable, every optimum lies in the union of the discs of radius ``r_max`` around the GRs,
   where ``g_max(r_max) = (2**R0 - 1) / (K P)`` (:meth:`~uav_secrecy.channels.ChannelModel.reach`; under the
   paper's free-space law ``r_max = sqrt((K P rho / (2**R0 - 1))**(2/alpha) - z_min**2)``); the search box
   is their bounding box.
2. *Lipschitz.* ``|grad_q g| <= lambda g`` with ``lambda`` the law's bound of ``|grad_q log g|`` at
   ``z >= z_min`` (:meth:`~uav_secrecy.channels.ChannelModel.log_gain_lipschitz`; ``alpha / (2 z_min)`` under
   free space), so ``|grad_q log2(1 + P g_sum)| <= lambda / ln 2`` for either the GR or the eavesdropper term
   (also for the max of Type I). Hence ``R*(q) = max_z R-bar(q, z, P)`` is Lipschitz with
   ``L = 2 lambda / ln 2`` (``alpha / (z_min ln 2)`` under free space).

A branch-and-bound quadtree over the box evaluates ``R*`` at cell centres ``c`` and discards a
cell of side ``h`` when its upper bound is below the best value found; the bound is the minimum of
``R*(c) + L_cell h / sqrt(2)`` (``L_cell <= L`` a local Lipschitz constant) and the interval bound
``log2(1 + a_max(cell, z_min)) - log2(1 + b_min(cell, z_max))`` (see ``_rate_cell_bound``), so
what survives provably contains every global optimum. Surviving cells are refined down to ``min(1 m, z_min/20)``; the best
four well-separated cells are then polished by a nested grid zoom (9 x 9 points, shrink 4x) down to a
spacing of ``tol_m / 100`` (the rate surface can be very flat: at the Type I preset optimum a 1 cm
offset costs only 1e-10 bps/Hz). The best of them is then polished by Nelder-Mead (SciPy), kept if better:
a grid zoom can stall on a ridge no grid axis follows, e.g. the kink where two non-colluding eavesdroppers
are equally strong (``_polish``).
``StaticResult.optimality_gap_bps_hz`` is the certified bound ``max upper bound - returned rate``.

Ties between equally good optima (e.g. mirror-symmetric topologies) are broken deterministically:
rates within ``1e-11`` (relative) count as equal, and then the larger ``x``, then the larger ``y`` wins.
The paper preset is *not* mirror-symmetric (eavesdroppers at ``x = -50, 0``): for colluding
eavesdroppers ``(+102.9, 404.9)`` gives 1.5618 bps/Hz but ``(-102.9, 404.9)`` only 1.3907.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..channel import eavesdropper_offsets, gain_model, legitimate_gain, receiver_offsets, secrecy_rate
from ..gains import effective_horizontal_sq
from ..scenario import Scenario, ScenarioError, load_scenario
from .altitude import _altitude_roots, _check_mode, _check_power_w, _Kernel, optimal_altitude

__all__ = ["snr_benchmark"]

_LN2 = math.log(2.0)
_TIE_BPS = 1e-11


# --------------------------------------------------------------------------- #
# 2D search: branch and bound + nested grid zoom
# --------------------------------------------------------------------------- #
@dataclass
class _Counter:
    n: int = 0


def _pick(points: np.ndarray, values: np.ndarray, tie: float = 0.0) -> int:
    """Index of the best value; ties (within ``tie`` relative) go to the larger x, then the larger y."""
    top = values.max()
    idx = np.nonzero(values >= top - tie * max(1.0, abs(top)))[0]
    if idx.size == 1:
        return int(idx[0])
    order = np.lexsort((points[idx, 1], points[idx, 0]))  # primary x, secondary y (ascending)
    return int(idx[order[-1]])


def _branch_and_bound(func: Callable[[np.ndarray], np.ndarray], lo: np.ndarray, hi: np.ndarray,
                      upper: Callable[[np.ndarray, np.ndarray, float], np.ndarray], h_stop: float, *,
                      incumbent: float = -np.inf, n0: int = 32, max_cells: int = 1 << 17) -> dict[str, Any]:
    """Certified maximisation over the box [lo, hi] with a square-cell quadtree.

    ``upper(centers, values_at_centers, half_side)`` must bound the function from above on each cell.
    Cells whose bound is below the best value found are discarded; the rest are split until their
    side is <= h_stop (or the next level would exceed max_cells)."""
    span = np.maximum(hi - lo, 1e-9)
    h = float(span.max()) / n0
    nx, ny = (int(max(1, math.ceil(v / h))) for v in span)
    cx = lo[0] + h * (np.arange(nx) + 0.5)
    cy = lo[1] + h * (np.arange(ny) + 0.5)
    centers = np.stack(np.meshgrid(cx, cy, indexing="xy"), axis=-1).reshape(-1, 2)
    best = incumbent
    best_pt = None
    offs = np.array([[-1, -1], [1, -1], [-1, 1], [1, 1]], dtype=float)
    while True:
        vals = func(centers)
        i = _pick(centers, vals)
        if vals[i] > best or best_pt is None and vals[i] >= best:
            best, best_pt = float(vals[i]), centers[i].copy()
        ub = upper(centers, vals, 0.5 * h)
        keep = ub >= best
        centers, vals, ub = centers[keep], vals[keep], ub[keep]
        if h <= h_stop or 4 * centers.shape[0] > max_cells:
            break
        h *= 0.5
        centers = (centers[:, None, :] + 0.5 * h * offs[None]).reshape(-1, 2)
    return {"centers": centers, "values": vals, "ub": ub, "h": h, "best": best, "best_pt": best_pt}


def _zoom(func: Callable[[np.ndarray], np.ndarray], start: np.ndarray, h: float, tol: float,
          lo: np.ndarray | None = None, hi: np.ndarray | None = None, n: int = 4) -> tuple[np.ndarray, float]:
    """Nested grid zoom: (2n+1)^2 grid of spacing h around the incumbent; shrink by 4 unless the best
    point is on the window edge (then re-centre); stop when h < tol."""
    ticks = np.arange(-n, n + 1, dtype=float)
    c = np.asarray(start, dtype=float)
    best_v = float(func(c[None])[0])
    for _ in range(400):
        gx, gy = np.meshgrid(c[0] + h * ticks, c[1] + h * ticks, indexing="xy")
        pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
        if lo is not None:
            pts = np.clip(pts, lo, hi)
        vals = func(pts)
        i = _pick(pts, vals)
        on_edge = False
        if vals[i] > best_v:
            on_edge = bool(np.max(np.abs(pts[i] - c)) >= n * h * (1 - 1e-12))
            c, best_v = pts[i].copy(), float(vals[i])
        if not on_edge:
            if h < tol:
                break
            h *= 0.25
    return c, best_v


def _refine(func, bb: dict[str, Any], tol_m: float, n_cand: int = 4, lo=None, hi=None) -> tuple[np.ndarray, float, int]:
    """Zoom-refine the best few well-separated surviving cells; returns (point, value, n_candidates)."""
    centers, vals, h = bb["centers"], bb["values"], bb["h"]
    cands: list[np.ndarray] = []
    if bb["best_pt"] is not None:
        cands.append(np.asarray(bb["best_pt"]))
    for i in np.argsort(-vals, kind="stable"):
        if len(cands) >= n_cand:
            break
        if all(np.max(np.abs(centers[i] - c)) > 3.0 * h for c in cands):
            cands.append(centers[i])
    pts, vs = [], []
    for c in cands:
        p, v = _zoom(func, c, 0.5 * h, 0.01 * tol_m, lo, hi)
        pts.append(p)
        vs.append(v)
    pts_a, vs_a = np.array(pts), np.array(vs)
    k = _pick(pts_a, vs_a, _TIE_BPS)
    p, v = _polish(func, pts_a[k], float(vs_a[k]), 0.5 * h, 0.01 * tol_m, lo, hi)
    return p, v, len(cands)


def _polish(func, start: np.ndarray, value: float, h: float, xtol: float, lo=None, hi=None) -> tuple[np.ndarray, float]:
    """Nelder-Mead (SciPy) from the zoom's point, kept only if better. The grid zoom can stall on a ridge
    that no grid axis follows: with non-colluding eavesdroppers the rate has a kink where two of them are
    equally strong, and its maximum may lie along that kink (a 1e-5-bit shortfall was found this way)."""
    from scipy.optimize import minimize

    def neg(q):
        q = np.asarray(q, dtype=float)[None]
        if lo is not None:
            q = np.clip(q, lo, hi)
        return -float(func(q)[0])

    step = max(min(h, 1.0), 10 * xtol)
    simplex = start + np.array([[0.0, 0.0], [step, 0.0], [0.0, step]])
    res = minimize(neg, start, method="Nelder-Mead",
                   options={"initial_simplex": simplex, "xatol": xtol, "fatol": 1e-13, "maxfev": 400})
    q = np.asarray(res.x, dtype=float)
    if lo is not None:
        q = np.clip(q, lo, hi)
    v = -neg(q)
    return (q, v) if v > value else (np.asarray(start, dtype=float), value)


def _rstar_func(scenario: Scenario, power_w: float, mode: str, counter: _Counter):
    def f(q: np.ndarray) -> np.ndarray:
        counter.n += q.shape[0]
        return optimal_altitude(scenario, q, power_w, mode)[1]
    return f


# --------------------------------------------------------------------------- #
# SNR benchmark
# --------------------------------------------------------------------------- #
def _snr_benchmark_location(scenario: Scenario, tol_m: float, counter: _Counter) -> np.ndarray:
    """argmax_q sum_k g_bk(q, z_min) (certified B&B over the GR bounding box + zoom)."""
    w = scenario.nodes.receivers
    zmin = scenario.uav.altitude_min_m
    k = w.shape[0]
    model = gain_model(scenario)
    g_top = float(model.gain_sz(0.0, zmin))
    norm = k * g_top  # K g(h=0, z_min)

    def f(q: np.ndarray) -> np.ndarray:
        counter.n += q.shape[0]
        pos = np.concatenate([q, np.full((q.shape[0], 1), zmin)], axis=1)
        return legitimate_gain(scenario, pos) / norm  # in (0, 1]

    # the largest |grad g| at z_min over every horizontal distance, normalised by norm (sum of K terms / K)
    lip = float(model.max_horizontal_gradient_box(np.float64(0.0), np.float64(np.inf), zmin, zmin)) / g_top
    lo, hi = w.min(axis=0) - 1.0, w.max(axis=0) + 1.0  # maxima lie in the GRs' convex hull
    h_stop = min(1.0, zmin / 20.0)
    bb = _branch_and_bound(f, lo, hi, lambda c_, v, half: v + lip * half * math.sqrt(2.0), h_stop)
    q, _, _ = _refine(f, bb, tol_m, lo=lo, hi=hi)
    return q


def snr_benchmark(scenario: Scenario | str | Path, power_w: float, mode: str | None = None, *,
                  tol_m: float = 1e-2) -> tuple[np.ndarray, float, float]:
    """Benchmark of Fig. 4: the location maximising the GRs' received SNR (eq. (8)) at full power.

    ``z = z_min`` (the SNR decreases with ``z``) and ``q = argmax_q sum_k g_bk(q, z_min)``, found
    by a certified Lipschitz branch and bound over the GRs' bounding box (every maximiser lies in
    their convex hull: outside it all gradient terms point into the hull) plus a grid zoom to
    ``tol_m / 100``. The power follows eq. (18)/(22): ``P`` if the rate is positive, else 0.

    Parameters
    ----------
    scenario : Scenario, preset name or TOML path
    power_w : float
        Maximum power ``P`` in W.
    mode : {"non-colluding", "colluding"} or None
        Eavesdropper type for the secrecy rate; None uses the scenario's.
    tol_m : float, keyword-only
        Location accuracy in m.

    Output
    ------
    position_m : ndarray (3,)
        ``(x, y, z_min)`` in m.
    secrecy_rate_bps_hz : float
        Secrecy rate there (eq. (10)/(12), with ``[.]^+``), recomputed with :func:`uav_secrecy.channel.secrecy_rate`.
    power_w : float
        ``P`` or 0.

    Example
    -------
    >>> from uav_secrecy import load_scenario
    >>> pos, rate, p = snr_benchmark(load_scenario("paper"), 1.0, "colluding")
    >>> pos.round(1).tolist(), round(rate, 4)
    ([0.0, 300.0, 150.0], 1.0138)
    """
    scenario = load_scenario(scenario)

    mode = _check_mode(scenario, mode)
    p = _check_power_w(power_w)
    q = _snr_benchmark_location(scenario, _check_tol(tol_m), _Counter())
    pos = np.array([q[0], q[1], scenario.uav.altitude_min_m])
    rate = float(secrecy_rate(scenario, pos, p, mode))
    return pos, rate, (p if rate > 0 else 0.0)


def _check_tol(tol_m: Any) -> float:
    if isinstance(tol_m, bool) or not isinstance(tol_m, (int, float, np.integer, np.floating)) \
            or not (math.isfinite(float(tol_m)) and float(tol_m) > 0):
        raise ScenarioError("tol_m", f"must be a positive number of metres, got {tol_m!r:.40}; use e.g. 0.01")
    return float(tol_m)



def _probe_points(scenario: Scenario) -> np.ndarray:
    """Locations to find a first achievable rate: GRs, a grid over the padded node box, far rings."""
    w = scenario.nodes.receivers
    nodes = np.concatenate([w, scenario.nodes.eavesdroppers], axis=0)
    lo, hi = nodes.min(axis=0), nodes.max(axis=0)
    span = float((hi - lo).max())
    pad = max(scenario.uav.altitude_max_m, 0.25 * span, 1.0)
    xs = np.linspace(lo[0] - pad, hi[0] + pad, 33)
    ys = np.linspace(lo[1] - pad, hi[1] + pad, 33)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    return np.concatenate([w, grid], axis=0)


def _far_probe_points(scenario: Scenario) -> np.ndarray:
    nodes = np.concatenate([scenario.nodes.receivers, scenario.nodes.eavesdroppers], axis=0)
    centre = nodes.mean(axis=0)
    base = float(np.ptp(nodes, axis=0).max()) + scenario.uav.altitude_max_m
    radii = base * 2.0 ** np.arange(0, 14)
    ang = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return (centre + radii[:, None, None] * ring[None]).reshape(-1, 2)


def _rate_cell_bound(scenario: Scenario, power_w: float, mode: str) -> Callable[[np.ndarray, np.ndarray, float], np.ndarray]:
    """Upper bound of R*(q) = max_z R-bar(q, z, P) on square cells (centre c, half side r).

    Minimum of three valid bounds, with d_near / d_far the nearest / farthest distance from a node to the cell:

    * interval: ``log2(1 + a_max) - log2(1 + b_min)``, ``a_max = sum_k`` of the largest gain of GR ``k`` over the
      cell and the altitude window, ``b_min = max_j`` (Type I) or ``sum_j`` (Type II) of the smallest
      (:meth:`uav_secrecy.channels.ChannelModel.box_gain_range`; under free space ``G(d_near_k, z_min)`` and
      ``G(d_far_j, z_max)``);
    * interval in the horizontal, exact in the altitude: ``max_z [log2(1 + sum_k G(d_near_k, z)) - log2(1 +
      (max | sum)_j G(d_far_j, z))]`` (every law decreases in ``d`` at each altitude), maximised over ``z`` by
      the altitude search of :mod:`.altitude` as for a location whose nodes are at those distances (the plain
      interval bound pays for taking each node's gain at its own best altitude);
    * local Lipschitz: ``R*(c) + L_cell r sqrt(2)`` with ``L_cell = [sum_k max|grad G_k| / (1 + a_min)
      + (sum_j | max_j) max|grad G_j| / (1 + b_min_j)] / ln 2``, ``max|grad G|`` over the cell from the law
      (:meth:`uav_secrecy.channels.ChannelModel.max_horizontal_gradient_box`; under free space
      ``|grad G| = alpha P rho d / (d^2+z^2)^(alpha/2+1)`` is maximal at ``z = z_min`` and
      ``d = clip(z_min / sqrt(alpha + 1), d_near, d_far)``), capped by the global constant of the module
      docstring.
    """
    model = gain_model(scenario)
    r_off, e_off = receiver_offsets(scenario), eavesdropper_offsets(scenario)
    zmin, zmax = scenario.uav.altitude_min_m, scenario.uav.altitude_max_m
    w = scenario.nodes.receivers
    e = scenario.nodes.eavesdroppers
    lip_global = 2.0 * model.log_gain_lipschitz(zmin) / _LN2

    def geom(centers: np.ndarray, nodes: np.ndarray, half: float, offsets):
        # nearest / farthest (effective, with uncertainty offsets) squared horizontal distance of the cell
        near2, far2 = geom_sq(centers, nodes, half, offsets)
        grad_max = model.max_horizontal_gradient_box(near2, far2, zmin, zmax, power_w)
        g_lo, g_hi = model.box_gain_range(near2, far2, zmin, zmax, power_w)
        return g_lo, g_hi, grad_max

    def upper(centers: np.ndarray, vals: np.ndarray, half: float) -> np.ndarray:
        a_lo, a_hi, gb = geom(centers, w, half, r_off)
        a_max = a_hi.sum(axis=1)
        a_min = a_lo.sum(axis=1)
        lip = gb.sum(axis=1) / (1.0 + a_min)
        if e.shape[0]:
            g_min, _, ge = geom(centers, e, half, e_off)
            if mode == "non-colluding":
                b_min = g_min.max(axis=1)
                lip = lip + (ge / (1.0 + g_min)).max(axis=1)
            else:
                b_min = g_min.sum(axis=1)
                lip = lip + ge.sum(axis=1) / (1.0 + b_min)
        else:
            b_min = np.zeros(centers.shape[0])
        lip = np.minimum(lip / _LN2, lip_global)
        interval = (np.log1p(a_max) - np.log1p(b_min)) / _LN2
        return np.minimum(np.minimum(vals + lip * half * math.sqrt(2.0), interval), exact_altitude(centers, half))

    def exact_altitude(centers: np.ndarray, half: float) -> np.ndarray:
        near2 = geom_sq(centers, w, half, r_off)[0]
        far2 = geom_sq(centers, e, half, e_off)[1]
        kern = _Kernel(scenario, None, power_w, mode, distances=(near2, far2))
        return _altitude_roots(kern, kern.hb, kern.he)[1]

    def geom_sq(centers: np.ndarray, nodes: np.ndarray, half: float, offsets):
        ax_ = np.abs(centers[:, None, 0] - nodes[None, :, 0])
        ay_ = np.abs(centers[:, None, 1] - nodes[None, :, 1])
        near2 = effective_horizontal_sq(np.maximum(ax_ - half, 0.0) ** 2 + np.maximum(ay_ - half, 0.0) ** 2, offsets)
        far2 = effective_horizontal_sq((ax_ + half) ** 2 + (ay_ + half) ** 2, offsets)
        return near2, far2

    return upper



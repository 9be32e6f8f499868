"""Quasi-stationary UAV: optimal 3D placement and power control, problems (P1-I) and (P1-II).

Section III of Yao & Xu. For a fixed horizontal location ``q`` the optimal power is ``0`` or
``P`` (problems P1-I.2 / P1-II.2) and the altitude problem at full power (P1-I.3 / P1-II.3) is a
one-dimensional maximisation of the smooth rate R-bar (eqs. (16)/(20)) over ``[z_min, z_max]``;
``q`` is then found by a 2D search (P1-I.1 / P1-II.1).

Altitude search
---------------
With ``s = z**2``, ``u_i = ||q - w_i||**2 + s`` and SNRs ``G_i = P rho u_i**(-alpha/2)``,

    dR/dz = (alpha z / ln 2) * D(z),
    D = sum_j G_ej/u_ej / (1 + b) - sum_k G_bk/u_bk / (1 + a),

with ``a = sum_k G_bk`` and ``b = max_j G_ej`` (Type I: always the horizontally nearest
eavesdropper) or ``sum_j G_ej`` (Type II). :func:`optimal_altitude` samples ``D`` on a geometric
``z`` grid (spacing 1% in ``ln z``), bisects every ``+ -> -`` sign change (the local maxima) and
compares them with both endpoints, for every location at once.

.. note::
   Lemma 1 (R-bar of Type I unimodal in ``z``, hence bisection) does **not** hold in general for
   ``K > 1``. On the paper preset at ``q = (0, 262)`` m, 30 dBm, R-bar decreases and then increases
   on ``[150, 250]`` m (local maxima at both ends, ``z_max`` the better one); with ``K = 5``,
   ``J = 1``, ``alpha = 3.73`` it goes down, up, down with an interior global maximum
   (``tests/test_static.py::test_lemma1_*``). The default ``method="roots"`` is therefore used for
   both eavesdropper types; the paper's bisection (``method="bisection"``) is kept for comparison.

2D search (exact up to a certified gap)
---------------------------------------
Two bounds make the search over ``q`` rigorous (:func:`solve_static`):

1. *Region.* ``b >= 0`` and ``u_bk >= d_k(q)**2 + z_min**2`` give
   ``R(q, z, P) <= log2(1 + P rho sum_k (d_k(q)**2 + z_min**2)**(-alpha/2))
   <= log2(1 + K P rho / (d_min(q)**2 + z_min**2)**(alpha/2))``, ``d_min(q)`` the distance to the
   nearest GR. If a rate ``R0 > 0`` is achievable, every optimum lies in the union of the discs of
   radius ``r_max = sqrt((K P rho / (2**R0 - 1))**(2/alpha) - z_min**2)`` around the GRs; the
   search box is their bounding box.
2. *Lipschitz.* ``|grad_q g| <= alpha g / (2 z)``, so ``|grad_q log2(1 + P g_sum)| <= alpha / (2 z ln 2)``
   for either the GR or the eavesdropper term (also for the max of Type I). Hence
   ``R*(q) = max_z R-bar(q, z, P)`` is Lipschitz with ``L = alpha / (z_min ln 2)``.

A branch-and-bound quadtree over the box evaluates ``R*`` at cell centres ``c`` and discards a
cell of side ``h`` when its upper bound is below the best value found; the bound is the minimum of
``R*(c) + L_cell h / sqrt(2)`` (``L_cell <= L`` a local Lipschitz constant) and the interval bound
``log2(1 + a_max(cell, z_min)) - log2(1 + b_min(cell, z_max))`` (see ``_rate_cell_bound``), so
what survives provably contains every global optimum. Surviving cells are refined down to ``min(1 m, z_min/20)``; the best
four well-separated cells are then polished by a nested grid zoom (9 x 9 points, shrink 4x) down to a
spacing of ``tol_m / 100`` (the rate surface can be very flat: at the Type I preset optimum a 1 cm
offset costs only 1e-10 bps/Hz).
``StaticResult.optimality_gap_bps_hz`` is the certified bound ``max upper bound - returned rate``.

Ties between equally good optima (e.g. mirror-symmetric topologies) are broken deterministically:
rates within ``1e-11`` (relative) count as equal, and then the larger ``x``, then the larger ``y`` wins.
The paper preset is *not* mirror-symmetric (eavesdroppers at ``x = -50, 0``): for colluding
eavesdroppers ``(+102.9, 404.9)`` gives 1.5618 bps/Hz but ``(-102.9, 404.9)`` only 1.3907.

Example
-------
>>> from uav_secrecy import load_scenario
>>> from uav_secrecy.static import solve_static
>>> res = solve_static(load_scenario("paper"), "colluding", 30.0)
>>> round(res.secrecy_rate_bps_hz, 3), res.position_m.round(0).tolist()
(1.562, [103.0, 405.0, 150.0])
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .channel import gain_model, legitimate_gain, secrecy_rate, squared_distances
from .plotting import draw_nodes
from .results import ResultBase, save_figure
from .scenario import Scenario, ScenarioError, dbm_to_watt, load_scenario
from .validation import check_choice
from .vocabulary import EAVESDROPPER_MODES

__all__ = [
    "AT_MAX",
    "AT_MIN",
    "INTERIOR",
    "ZERO_RATE",
    "AltitudeRegionMap",
    "StaticResult",
    "altitude_region_map",
    "optimal_altitude",
    "snr_benchmark",
    "solve_static",
]

ZERO_RATE = 0  #: region code: R-bar <= 0 at every altitude, optimal power p = 0 (Fig. 2, marker o)
AT_MIN = 1  #: region code: z* = z_min (Fig. 2, marker +)
INTERIOR = 2  #: region code: z_min < z* < z_max (Fig. 2, blank)
AT_MAX = 3  #: region code: z* = z_max (Fig. 2, marker x)

_LN2 = math.log(2.0)
_DLNZ = 0.01  # spacing of the derivative-sampling grid in ln z
_NZ_MIN, _NZ_MAX = 17, 4001
_CHUNK_ELEMS = 1 << 20  # elements per temporary array in the vectorised kernels
_REGION_TOL_M = 1e-6
_TIE_BPS = 1e-11
_POWER_DBM_RANGE = (-100.0, 100.0)  # same range as scenario validation
_PRINTED_BPS = 5e-5  # half a unit of the 4th decimal: a smaller certified gap does not show in printed rates


# --------------------------------------------------------------------------- #
# validation helpers
# --------------------------------------------------------------------------- #
def _check_mode(scenario: Scenario, mode: str | None) -> str:
    return check_choice("mode", scenario.nodes.eavesdropper_mode if mode is None else mode, EAVESDROPPER_MODES)


def _check_power_dbm(scenario: Scenario, power_dbm: Any) -> float:
    if power_dbm is None:
        return float(scenario.uav.max_power_dbm)
    if isinstance(power_dbm, bool) or not isinstance(power_dbm, (int, float, np.integer, np.floating)):
        raise ScenarioError("power_dbm", f"expected a number in dBm, got {type(power_dbm).__name__}; pass e.g. 30.0 (= 1 W) or None")
    v = float(power_dbm)
    lo, hi = _POWER_DBM_RANGE
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ScenarioError("power_dbm", f"{v:g} dBm is outside [{lo:g}, {hi:g}]; give the maximum power P in dBm (30 dBm = 1 W)")
    return v


def _check_power_w(power_w: Any) -> float:
    if isinstance(power_w, bool) or not isinstance(power_w, (int, float, np.integer, np.floating)):
        raise ScenarioError("power_w", f"expected a positive number in W, got {type(power_w).__name__}; pass e.g. 1.0")
    v = float(power_w)
    if not (math.isfinite(v) and v > 0):
        raise ScenarioError("power_w", f"must be a finite power > 0 W, got {v:g}; pass the maximum power P in W (p = 0 gives rate 0)")
    return v


def _check_horizontal(horizontal: Any) -> np.ndarray:
    q = np.asarray(horizontal, dtype=float)
    if q.ndim == 0 or q.shape[-1] != 2:
        raise ScenarioError("horizontal", f"expected shape (..., 2) of (x, y) in m, got {q.shape}; pass e.g. [[0.0, 400.0]]")
    if not np.all(np.isfinite(q)):
        raise ScenarioError("horizontal", "contains NaN or inf; pass finite (x, y) coordinates in m")
    return q


# --------------------------------------------------------------------------- #
# altitude kernels (P1-I.3 / P1-II.3), vectorised over locations
# --------------------------------------------------------------------------- #
class _Kernel:
    """Squared horizontal distances of a batch of locations plus the link constants."""

    def __init__(self, scenario: Scenario, q: np.ndarray, power_w: float, mode: str):
        q = q.reshape(-1, 2)
        pos0 = np.concatenate([q, np.zeros((q.shape[0], 1))], axis=1)
        self.hb = squared_distances(pos0, scenario.nodes.receivers)  # (N, K)
        he = squared_distances(pos0, scenario.nodes.eavesdroppers)  # (N, J)
        if mode == "non-colluding" and he.shape[1] > 1:
            # equal exponents: the strongest eavesdropper is the horizontally nearest one for every z
            he = he.min(axis=1, keepdims=True)
        self.he = he
        self.model = gain_model(scenario)
        self.power_w = power_w
        self.zmin = float(scenario.uav.altitude_min_m)
        self.zmax = float(scenario.uav.altitude_max_m)

    def _snr(self, u: np.ndarray) -> np.ndarray:
        # G = P rho u^(-alpha/2) (uav_secrecy.gains), on squared distances so that the horizontal part is
        # computed once per location
        return self.model.gain_from_squared_distance(u, self.power_w)

    def terms(self, h: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(sum G, sum G/u) for squared horizontal distances h (..., M) and s = z^2 (...)."""
        if h.shape[-1] == 0:
            z = np.zeros(np.broadcast_shapes(h.shape[:-1], np.shape(s)))
            return z, z
        u = h + s[..., None]
        g = self._snr(u)
        return g.sum(axis=-1), (g / u).sum(axis=-1)

    def deriv(self, hb: np.ndarray, he: np.ndarray, z: np.ndarray) -> np.ndarray:
        """D(z) with sign(dR/dz) = sign(D); dR/dz = alpha z D / ln 2."""
        s = z * z
        a, a1 = self.terms(hb, s)
        b, b1 = self.terms(he, s)
        return b1 / (1.0 + b) - a1 / (1.0 + a)

    def rbar(self, hb: np.ndarray, he: np.ndarray, z: np.ndarray) -> np.ndarray:
        """R-bar (eqs. (16)/(20)) at full power, bps/Hz."""
        s = z * z
        a, _ = self.terms(hb, s)
        b, _ = self.terms(he, s)
        return (np.log1p(a) - np.log1p(b)) / _LN2


def _bisect(kern: _Kernel, hb, he, lo, hi, xtol: float) -> np.ndarray:
    """Vectorised bisection on the sign of D, assuming D(lo) > 0 >= D(hi)."""
    width = float(np.max(hi - lo)) if lo.size else 0.0
    n_it = int(math.ceil(math.log2(max(width, xtol) / xtol))) + 1
    for _ in range(n_it):
        mid = 0.5 * (lo + hi)
        pos = kern.deriv(hb, he, mid) > 0
        lo = np.where(pos, mid, lo)
        hi = np.where(pos, hi, mid)
    return 0.5 * (lo + hi)


def _altitude_roots(kern: _Kernel, hb: np.ndarray, he: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All local maxima of R-bar in (z_min, z_max) (sign changes + -> - of D) plus both endpoints."""
    n = hb.shape[0]
    zmin, zmax = kern.zmin, kern.zmax
    xtol = 1e-10 * max(1.0, zmax)
    zlo = np.full(n, zmin)
    best_r = kern.rbar(hb, he, zlo)
    best_z = zlo
    if zmax <= zmin:
        return best_z, best_r
    r_hi = kern.rbar(hb, he, np.full(n, zmax))
    up = r_hi > best_r
    best_z = np.where(up, zmax, best_z)
    best_r = np.where(up, r_hi, best_r)
    nz = int(min(_NZ_MAX, max(_NZ_MIN, math.ceil(math.log(zmax / zmin) / _DLNZ) + 1)))
    zg = np.geomspace(zmin, zmax, nz)
    zg[0], zg[-1] = zmin, zmax
    m = hb.shape[1] + he.shape[1]
    step = max(1, _CHUNK_ELEMS // max(1, nz * m))
    for i0 in range(0, n, step):
        sl = slice(i0, min(n, i0 + step))
        hbc, hec = hb[sl, None, :], he[sl, None, :]
        d = kern.deriv(hbc, hec, zg[None, :])  # (n_c, nz)
        p_idx, c_idx = np.nonzero((d[:, :-1] > 0) & (d[:, 1:] <= 0))
        if p_idx.size == 0:
            continue
        hbp, hep = hb[sl][p_idx], he[sl][p_idx]
        roots = _bisect(kern, hbp, hep, zg[c_idx], zg[c_idx + 1], xtol)
        r_roots = kern.rbar(hbp, hep, roots)
        order = np.lexsort((-r_roots, p_idx))  # per location: best root first
        p_sorted = p_idx[order]
        first = np.r_[True, p_sorted[1:] != p_sorted[:-1]]
        sel = order[first]
        gi = p_idx[sel] + i0
        better = r_roots[sel] > best_r[gi]
        best_z[gi[better]] = roots[sel][better]
        best_r[gi[better]] = r_roots[sel][better]
    return best_z, best_r


def _altitude_bisection(kern: _Kernel, hb: np.ndarray, he: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The paper's method for P1-I.3 (Lemma 1): endpoint derivative signs, then bisection on dR/dz."""
    n = hb.shape[0]
    zmin, zmax = kern.zmin, kern.zmax
    z = np.full(n, zmin)
    if zmax > zmin:
        d_lo = kern.deriv(hb, he, np.full(n, zmin))
        d_hi = kern.deriv(hb, he, np.full(n, zmax))
        # Lemma 1: D(z_min) <= 0 means decreasing on the whole window -> z_min (checked first);
        # otherwise increasing up to z_max, or a single interior maximum
        z = np.where((d_lo > 0) & (d_hi >= 0), zmax, z)
        inner = np.nonzero((d_lo > 0) & (d_hi < 0))[0]
        if inner.size:
            z[inner] = _bisect(kern, hb[inner], he[inner], np.full(inner.size, zmin), np.full(inner.size, zmax),
                               1e-10 * max(1.0, zmax))
    return z, kern.rbar(hb, he, z)


def optimal_altitude(scenario: Scenario | str | Path, horizontal: np.ndarray, power_w: float, mode: str | None = None, *,
                     method: str = "roots") -> tuple[np.ndarray, np.ndarray]:
    """Optimal altitude at full power for every horizontal location, problems (P1-I.3) / (P1-II.3).

    Maximises the smooth rate R-bar(q, z, P) of eq. (16) (Type I) or eq. (20) (Type II) over
    ``z_min <= z <= z_max`` using the analytic derivative (module docstring), vectorised over ``q``:
    the derivative is sampled on a geometric ``z`` grid, every ``+ -> -`` sign change is bisected
    to ``1e-10 z_max`` and the best of these stationary points and both endpoints is returned.
    With no eavesdropper (``J = 0``) the rate is the capacity, decreasing in ``z``: ``z* = z_min``.

    Parameters
    ----------
    scenario : Scenario, preset name or TOML path
    horizontal : array_like, shape (..., 2)
        UAV horizontal locations ``q = (x, y)`` in m.
    power_w : float
        Transmit power ``P`` in W (> 0).
    mode : {"non-colluding", "colluding"} or None
        Eavesdropper type; None uses ``scenario.nodes.eavesdropper_mode``.
    method : {"roots", "bisection"}, keyword-only
        ``"roots"`` (default, both types): all stationary points plus endpoints, as in P1-II.3.
        ``"bisection"``: the paper's Lemma 1 search (endpoint derivative signs, then bisection on
        dR/dz); only exact when R-bar is unimodal in ``z``, which Lemma 1 claims for Type I but
        which fails for some ``K > 1`` topologies.

    Output
    ------
    z_star : ndarray, shape (...)
        Maximiser of R-bar in ``[z_min, z_max]`` (m); lowest-z candidate on exact ties.
    rbar : ndarray, shape (...)
        ``R-bar(q, z_star, P)`` in bps/Hz (unclipped; ``<= 0`` means the optimal power is 0, eq. (18)/(22)).

    Raises
    ------
    ScenarioError
        Invalid ``mode``, ``power_w``, ``method`` or ``horizontal``.

    Example
    -------
    >>> from uav_secrecy import load_scenario
    >>> z, r = optimal_altitude(load_scenario("paper"), [[0.0, 434.9], [0.0, 150.0]], 1.0)
    >>> z.round(1).tolist(), r.round(4).tolist()
    ([150.0, 250.0], [2.4844, 1.0565])
    """
    scenario = load_scenario(scenario)

    mode = _check_mode(scenario, mode)
    p = _check_power_w(power_w)
    q = _check_horizontal(horizontal)
    if method not in ("roots", "bisection"):
        raise ScenarioError("method", f"unknown method {method!r:.40}; use 'roots' (all stationary points) or 'bisection' (Lemma 1)")
    shape = q.shape[:-1]
    kern = _Kernel(scenario, q, p, mode)
    if method == "roots":
        z, r = _altitude_roots(kern, kern.hb, kern.he)
    else:
        z, r = _altitude_bisection(kern, kern.hb, kern.he)
    return z.reshape(shape), r.reshape(shape)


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
    return pts_a[k], float(vs_a[k]), len(cands)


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
    c = 0.5 * scenario.channel.path_loss_exponent
    k = w.shape[0]
    norm = k * float(gain_model(scenario).gain_from_squared_distance(np.float64(zmin * zmin)))  # K g(d=0, z_min)

    def f(q: np.ndarray) -> np.ndarray:
        counter.n += q.shape[0]
        pos = np.concatenate([q, np.full((q.shape[0], 1), zmin)], axis=1)
        return legitimate_gain(scenario, pos) / norm  # in (0, 1]

    # |grad g| = alpha rho d / (d^2+z^2)^(c+1) <= alpha rho t/(t^2+1)^(c+1) / z^(alpha+1), t^2 = 1/(2c+1)
    t = 1.0 / math.sqrt(2 * c + 1)
    lip = 2 * c * t / (t * t + 1) ** (c + 1) / zmin  # normalised by norm (sum of K terms / K)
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


# --------------------------------------------------------------------------- #
# P1-I / P1-II
# --------------------------------------------------------------------------- #
@dataclass
class StaticResult(ResultBase):
    """Optimal quasi-stationary placement and power, problems (P1-I) / (P1-II).

    Fields
    ------
    secrecy_rate_bps_hz : optimal secrecy rate R (eq. (10)/(12)), recomputed at ``position_m``.
    position_m : (x, y, z) in m.
    power_w : optimal power, ``max_power_w`` or 0 (eqs. (18)/(22)).
    eavesdropper_mode, max_power_w, max_power_dbm : the problem solved.
    benchmark_* : the SNR-maximising benchmark (:func:`snr_benchmark`).
    optimality_gap_bps_hz : certified upper bound on ``R_opt - secrecy_rate_bps_hz`` (branch and bound).
    search_box_m : [[x_lo, y_lo], [x_hi, y_hi]] box proven to contain every optimum (None if no positive rate).
    success, status (0 ok, 1 zero rate everywhere searched), message, wall_time_s.
    nfev : number of horizontal locations at which (P1-i.2) was solved (each one = one
        vectorised altitude search; the SNR benchmark's gain evaluations are included).
    scenario : the scenario (not serialised).
    """

    secrecy_rate_bps_hz: float
    position_m: np.ndarray
    power_w: float
    eavesdropper_mode: str
    max_power_w: float
    max_power_dbm: float
    benchmark_secrecy_rate_bps_hz: float
    benchmark_position_m: np.ndarray
    benchmark_power_w: float
    optimality_gap_bps_hz: float
    search_box_m: list | None
    success: bool
    status: int
    message: str
    wall_time_s: float
    nfev: int
    scenario: Scenario | None = field(default=None, repr=False, metadata={"json": False})

    def plot(self, ax=None, *, heatmap: bool = True, resolution: int = 161, save: str | Path | None = None):
        """Horizontal map: GRs, eavesdroppers, the optimum and the SNR benchmark over a heat map of
        the optimal secrecy rate ``max(R-bar(q, z*(q), P), 0)`` (z optimised per pixel).

        Parameters
        ----------
        ax : matplotlib Axes or None (a new figure is created)
        heatmap : draw the rate background (needs ``scenario``)
        resolution : pixels per side of the heat map
        save : optional file name; the figure is written there (format from the suffix)

        Output
        ------
        matplotlib.axes.Axes (the convention of :mod:`uav_secrecy.results`)
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6.4, 5.2))
        sc = self.scenario
        pts = [self.position_m[None, :2], self.benchmark_position_m[None, :2]]
        if sc is not None:
            pts += [sc.nodes.receivers, sc.nodes.eavesdroppers]
        allp = np.concatenate([p for p in pts if p.size], axis=0)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        pad = max(100.0, 0.3 * float((hi - lo).max()))
        lo, hi = lo - pad, hi + pad
        if heatmap and sc is not None:
            xs = np.linspace(lo[0], hi[0], resolution)
            ys = np.linspace(lo[1], hi[1], resolution)
            grid = np.stack(np.meshgrid(xs, ys, indexing="xy"), axis=-1)
            _, rb = optimal_altitude(sc, grid, self.max_power_w, self.eavesdropper_mode)
            mesh = ax.pcolormesh(xs, ys, np.maximum(rb, 0.0), shading="auto", cmap="viridis")
            ax.figure.colorbar(mesh, ax=ax, label="optimal secrecy rate (bps/Hz)")
        if sc is not None:
            draw_nodes(ax, sc, scale=1.5, eavesdropper_label=f"eavesdropper ({self.eavesdropper_mode})")
        ax.scatter([self.position_m[0]], [self.position_m[1]], marker="*", s=220, c="gold", edgecolors="black",
                   label=f"optimum, z = {self.position_m[2]:.1f} m, R = {self.secrecy_rate_bps_hz:.3f}", zorder=4)
        ax.scatter([self.benchmark_position_m[0]], [self.benchmark_position_m[1]], marker="D", s=60, c="white",
                   edgecolors="black",
                   label=f"SNR benchmark, R = {self.benchmark_secrecy_rate_bps_hz:.3f}", zorder=4)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"Quasi-stationary UAV, P = {self.max_power_dbm:g} dBm")
        ax.legend(loc="best", fontsize="small")
        return save_figure(ax, save)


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

    Minimum of two valid bounds, with d_near / d_far the nearest / farthest distance from a node to the cell:

    * interval: ``log2(1 + a_max) - log2(1 + b_min)``, ``a_max = sum_k G(d_near_k, z_min)``,
      ``b_min = max_j`` (Type I) or ``sum_j`` (Type II) of ``G(d_far_j, z_max)``;
    * local Lipschitz: ``R*(c) + L_cell r sqrt(2)`` with ``L_cell = [sum_k max|grad G_k| / (1 + a_min)
      + (sum_j | max_j) max|grad G_j| / (1 + b_min_j)] / ln 2``; ``|grad G| = alpha P rho d / (d^2+z^2)^(alpha/2+1)``
      is maximal at ``z = z_min`` and ``d = clip(z_min / sqrt(alpha + 1), d_near, d_far)``. This never
      exceeds the global constant ``alpha / (z_min ln 2)`` of the module docstring by more than rounding.
    """
    model = gain_model(scenario)
    alpha = model.alpha
    zmin, zmax = scenario.uav.altitude_min_m, scenario.uav.altitude_max_m
    w = scenario.nodes.receivers
    e = scenario.nodes.eavesdroppers
    lip_global = alpha / (zmin * _LN2)
    d_peak = zmin / math.sqrt(alpha + 1.0)

    def geom(centers: np.ndarray, nodes: np.ndarray, half: float):
        ax_ = np.abs(centers[:, None, 0] - nodes[None, :, 0])
        ay_ = np.abs(centers[:, None, 1] - nodes[None, :, 1])
        near2 = np.maximum(ax_ - half, 0.0) ** 2 + np.maximum(ay_ - half, 0.0) ** 2
        far2 = (ax_ + half) ** 2 + (ay_ + half) ** 2
        dg = np.clip(d_peak, np.sqrt(near2), np.sqrt(far2))
        grad_max = model.max_horizontal_gradient(dg, zmin, power_w)
        g_lo, g_hi = model.box_gain_range(near2, far2, zmin, zmax, power_w)
        return g_lo, g_hi, grad_max

    def upper(centers: np.ndarray, vals: np.ndarray, half: float) -> np.ndarray:
        a_lo, a_hi, gb = geom(centers, w, half)
        a_max = a_hi.sum(axis=1)
        a_min = a_lo.sum(axis=1)
        lip = gb.sum(axis=1) / (1.0 + a_min)
        if e.shape[0]:
            g_min, _, ge = geom(centers, e, half)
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
        return np.minimum(vals + lip * half * math.sqrt(2.0), interval)

    return upper


def solve_static(scenario: Scenario | str | Path, mode: str | None = None, power_dbm: float | None = None, *,
                 tol_m: float = 1e-2) -> StaticResult:
    """Optimal 3D placement and power of a quasi-stationary UAV, problems (P1-I) and (P1-II).

    Per location, (P1-i.2) is solved by :func:`optimal_altitude` at ``p = P`` (P1-I.3 / P1-II.3)
    followed by eq. (18)/(22): ``p = P`` if ``R-bar(q, z*, P) > 0`` else ``p = 0``. The 2D search
    over ``q`` (P1-I.1 / P1-II.1) is a certified branch and bound (see the module docstring:
    disc-union region from ``R <= log2(1 + K P rho / (d_min^2 + z_min^2)^(alpha/2))`` and the
    Lipschitz constant ``alpha / (z_min ln 2)`` of ``R*(q)``), then a grid zoom of the best few
    surviving cells until the grid spacing is ``tol_m / 100``.

    Parameters
    ----------
    scenario : Scenario, preset name or TOML path
    mode : {"non-colluding", "colluding"} or None
        Eavesdropper type (Type I: eq. (10), Type II: eq. (12)); None uses ``scenario.nodes.eavesdropper_mode``.
    power_dbm : float or None
        Maximum transmit power ``P`` (eq. (5)) in dBm; None uses ``scenario.uav.max_power_dbm``.
    tol_m : float, keyword-only
        Location accuracy in m (default 0.01).

    Output
    ------
    StaticResult
        Rates are recomputed with :func:`uav_secrecy.channel.secrecy_rate` at the returned positions.
        If no location with a positive rate is found (possible for colluding eavesdroppers),
        ``power_w = 0``, rate 0, ``status = 1`` and the position is the best R-bar probe.

    Raises
    ------
    ScenarioError
        Invalid ``mode``, ``power_dbm`` or ``tol_m``.

    Example
    -------
    >>> from uav_secrecy import load_scenario
    >>> res = solve_static(load_scenario("paper"), "non-colluding", 30.0)
    >>> round(res.secrecy_rate_bps_hz, 4), res.position_m.round(1).tolist(), round(res.benchmark_secrecy_rate_bps_hz, 4)
    (2.4844, [0.0, 434.9, 150.0], 1.9671)
    """
    t0 = time.perf_counter()
    scenario = load_scenario(scenario)

    mode = _check_mode(scenario, mode)
    pdbm = _check_power_dbm(scenario, power_dbm)
    tol = _check_tol(tol_m)
    pw = float(dbm_to_watt(pdbm))
    counter = _Counter()
    f = _rstar_func(scenario, pw, mode, counter)
    zmin = scenario.uav.altitude_min_m
    c = 0.5 * scenario.channel.path_loss_exponent
    rho_p = pw * scenario.channel.snr_per_watt_at_1m
    w = scenario.nodes.receivers
    k = w.shape[0]

    # 1. an achievable rate R0
    probes = _probe_points(scenario)
    vals = f(probes)
    if vals.max() <= 0:
        far = _far_probe_points(scenario)
        probes = np.concatenate([probes, far])
        vals = np.concatenate([vals, f(far)])
    i0 = _pick(probes, vals)
    r0 = float(vals[i0])

    gap = 0.0
    box = None
    if r0 <= 0:
        q = probes[i0]
        status, message = 1, ("no horizontal location with a positive secrecy rate was found (GRs, node box and "
                              "rings up to 8192x the node spread searched); the optimum is p = 0, R = 0")
        gap = float("nan")
    else:
        # 2. region provably containing every optimum: union of discs of radius r_max around the GRs
        r2 = (k * rho_p / math.expm1(r0 * _LN2)) ** (1.0 / c) - zmin ** 2
        r_max = math.sqrt(max(r2, 0.0)) + 1e-6
        lo, hi = w.min(axis=0) - r_max, w.max(axis=0) + r_max
        box = [lo.tolist(), hi.tolist()]

        upper = _rate_cell_bound(scenario, pw, mode)
        h_stop = min(1.0, zmin / 20.0)
        bb = _branch_and_bound(f, lo, hi, upper, h_stop, incumbent=r0)
        if bb["best_pt"] is None or bb["best"] < r0:
            bb["best_pt"], bb["best"] = probes[i0], r0
        q, v, ncand = _refine(f, bb, tol)
        gap = max(0.0, float(bb["ub"].max()) - v) if bb["ub"].size else 0.0
        # "optimal" only when the certified gap is below the 4 decimals the CLI prints
        search = f"{bb['centers'].shape[0]} cells of {bb['h']:.3g} m survived, {ncand} refined"
        status, message = 0, (f"optimal (certified gap {gap:.2e} bps/Hz; {search})" if gap < _PRINTED_BPS else
                              f"certified within {gap:.2e} bps/Hz of the optimum ({search})")

    z_star, rb = optimal_altitude(scenario, q[None], pw, mode)
    pos = np.array([q[0], q[1], float(z_star[0])])
    p_opt = pw if rb[0] > 0 else 0.0
    rate = float(secrecy_rate(scenario, pos, p_opt, mode)) if p_opt > 0 else 0.0

    qb = _snr_benchmark_location(scenario, tol, counter)
    bpos = np.array([qb[0], qb[1], zmin])
    brate = float(secrecy_rate(scenario, bpos, pw, mode))
    bpow = pw if brate > 0 else 0.0

    return StaticResult(
        secrecy_rate_bps_hz=rate, position_m=pos, power_w=p_opt, eavesdropper_mode=mode, max_power_w=pw,
        max_power_dbm=pdbm, benchmark_secrecy_rate_bps_hz=brate, benchmark_position_m=bpos,
        benchmark_power_w=bpow, optimality_gap_bps_hz=gap, search_box_m=box, success=True, status=status,
        message=message, wall_time_s=time.perf_counter() - t0, nfev=counter.n, scenario=scenario)


# --------------------------------------------------------------------------- #
# Fig. 2: altitude regions
# --------------------------------------------------------------------------- #
@dataclass
class AltitudeRegionMap(ResultBase):
    """Where the optimal altitude of (P1-I.2) / (P1-II.2) sits, per horizontal location (Fig. 2).

    Fields
    ------
    x_m (nx,), y_m (ny,) : grid axes in m.
    region (ny, nx) int8 : ZERO_RATE (0), AT_MIN (1), INTERIOR (2), AT_MAX (3).
    optimal_altitude_m (ny, nx) : z* maximising R-bar (for ZERO_RATE cells any z is optimal; the
        R-bar maximiser is stored).
    secrecy_rate_bps_hz (ny, nx) : optimal rate ``max(R-bar(q, z*, P), 0)`` (eqs. (18)/(22)).
    mode, power_w, altitude_min_m, altitude_max_m, wall_time_s.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    region: np.ndarray
    optimal_altitude_m: np.ndarray
    secrecy_rate_bps_hz: np.ndarray
    mode: str
    power_w: float
    altitude_min_m: float
    altitude_max_m: float
    wall_time_s: float
    scenario: Scenario | None = field(default=None, repr=False, metadata={"json": False})

    def counts(self) -> dict[str, int]:
        """Number of grid points per region."""
        names = {ZERO_RATE: "zero_rate", AT_MIN: "at_min", INTERIOR: "interior", AT_MAX: "at_max"}
        return {n: int(np.count_nonzero(self.region == c)) for c, n in names.items()}

    def plot(self, ax=None, *, marker_spacing_m: float | None = None, save: str | Path | None = None):
        """Fig. 2: ``+`` z* = z_min, ``x`` z* = z_max, blank in between, ``o`` zero secrecy rate.

        Parameters
        ----------
        ax : matplotlib Axes or None
        marker_spacing_m : spacing of the marker lattice (default: ~45 markers per side)
        save : optional file name; the figure is written there (format from the suffix)

        Output
        ------
        matplotlib.axes.Axes (the convention of :mod:`uav_secrecy.results`)
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6.0, 5.6))
        dx = float(self.x_m[1] - self.x_m[0]) if self.x_m.size > 1 else 1.0
        span = max(float(np.ptp(self.x_m)), float(np.ptp(self.y_m)), dx)
        spacing = marker_spacing_m or span / 45.0
        stride = max(1, int(round(spacing / dx)))
        xs, ys = self.x_m[::stride], self.y_m[::stride]
        sub = self.region[::stride, ::stride]
        gx, gy = np.meshgrid(xs, ys, indexing="xy")
        style = {
            AT_MIN: dict(marker="+", c="tab:blue", s=18, linewidths=0.8, label="$z^* = z_{min}$"),
            AT_MAX: dict(marker="x", c="tab:red", s=14, linewidths=0.8, label="$z^* = z_{max}$"),
            ZERO_RATE: dict(marker="o", facecolors="none", edgecolors="black", s=14, linewidths=0.7,
                            label="zero secrecy rate"),
        }
        for code, kw in style.items():
            m = sub == code
            if m.any():
                ax.scatter(gx[m], gy[m], **kw)
        ax.scatter([], [], marker="s", facecolors="none", edgecolors="none",
                   label="blank: $z_{min} < z^* < z_{max}$")
        sc = self.scenario
        if sc is not None:
            draw_nodes(ax, sc, scale=1.5)
        ax.set_xlim(self.x_m[0], self.x_m[-1])
        ax.set_ylim(self.y_m[0], self.y_m[-1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"Optimal altitude regions ({self.mode} eavesdroppers)")
        ax.legend(loc="upper right", fontsize="small", framealpha=0.9)
        return save_figure(ax, save)


def altitude_region_map(scenario: Scenario | str | Path, mode: str | None = None, power_dbm: float | None = None, *,
                        extent_m: tuple[float, float, float, float] | None = None,
                        spacing_m: float = 5.0) -> AltitudeRegionMap:
    """Classify every grid location by the solution of (P1-I.2) / (P1-II.2) (Fig. 2).

    Runs :func:`optimal_altitude` on the whole grid in one vectorised call. A location is
    ``ZERO_RATE`` when ``max_z R-bar(q, z, P) <= 0`` (then ``p* = 0``, eqs. (18)/(22)); otherwise
    ``AT_MIN`` / ``AT_MAX`` when ``z*`` is within 1e-6 m of ``z_min`` / ``z_max`` and ``INTERIOR`` else.

    Parameters
    ----------
    scenario : Scenario, preset name or TOML path
    mode : {"non-colluding", "colluding"} or None
    power_dbm : float or None
        Maximum power ``P`` in dBm (None: the scenario's).
    extent_m : (x_min, x_max, y_min, y_max) or None, keyword-only
        Default: a 2 km square centred on the centroid of all GRs and eavesdroppers.
    spacing_m : float, keyword-only
        Grid spacing in m (5 m gives 401 x 401 for the default extent).

    Output
    ------
    AltitudeRegionMap

    Example
    -------
    >>> from uav_secrecy import load_scenario
    >>> m = altitude_region_map(load_scenario("paper"), "colluding", spacing_m=50.0)
    >>> m.region.shape, m.counts()["zero_rate"] > 0
    ((41, 41), True)
    """
    t0 = time.perf_counter()
    scenario = load_scenario(scenario)

    mode = _check_mode(scenario, mode)
    pdbm = _check_power_dbm(scenario, power_dbm)
    if isinstance(spacing_m, bool) or not isinstance(spacing_m, (int, float)) or not (
            math.isfinite(spacing_m) and spacing_m > 0):
        raise ScenarioError("spacing_m", f"must be a positive number of metres, got {spacing_m!r:.40}; use e.g. 5.0")
    if extent_m is None:
        nodes = np.concatenate([scenario.nodes.receivers, scenario.nodes.eavesdroppers], axis=0)
        cx, cy = nodes.mean(axis=0)
        extent = (cx - 1000.0, cx + 1000.0, cy - 1000.0, cy + 1000.0)
    else:
        try:
            extent = tuple(float(v) for v in extent_m)
        except (TypeError, ValueError):
            raise ScenarioError("extent_m", "expected (x_min, x_max, y_min, y_max) in m") from None
        if len(extent) != 4 or not all(math.isfinite(v) for v in extent) or extent[1] < extent[0] \
                or extent[3] < extent[2]:
            raise ScenarioError("extent_m", f"expected finite (x_min, x_max, y_min, y_max) with min <= max, got {extent_m!r:.60}")
    nx = int(math.floor((extent[1] - extent[0]) / spacing_m + 1e-9)) + 1
    ny = int(math.floor((extent[3] - extent[2]) / spacing_m + 1e-9)) + 1
    if nx * ny > 25_000_000:
        raise ScenarioError("spacing_m", f"{nx} x {ny} grid is too large; use a coarser spacing or smaller extent")
    xs = extent[0] + spacing_m * np.arange(nx)
    ys = extent[2] + spacing_m * np.arange(ny)
    grid = np.stack(np.meshgrid(xs, ys, indexing="xy"), axis=-1)
    pw = float(dbm_to_watt(pdbm))
    z, rb = optimal_altitude(scenario, grid, pw, mode)
    zmin, zmax = scenario.uav.altitude_min_m, scenario.uav.altitude_max_m
    region = np.full(z.shape, INTERIOR, dtype=np.int8)
    region[z >= zmax - _REGION_TOL_M] = AT_MAX
    region[z <= zmin + _REGION_TOL_M] = AT_MIN  # wins when z_min == z_max
    region[rb <= 0] = ZERO_RATE
    return AltitudeRegionMap(x_m=xs, y_m=ys, region=region, optimal_altitude_m=z,
                             secrecy_rate_bps_hz=np.maximum(rb, 0.0), mode=mode, power_w=pw, altitude_min_m=zmin,
                             altitude_max_m=zmax, wall_time_s=time.perf_counter() - t0, scenario=scenario)

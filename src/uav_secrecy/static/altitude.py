"""Optimal altitude at full power per horizontal location, problems (P1-I.3) / (P1-II.3).

Altitude search
---------------
With the SNRs ``G_i = P g_i(h_i, z)`` of the scenario's channel model (``h_i`` the horizontal distance to
node ``i``; :mod:`uav_secrecy.channels`),

    dR/dz = D(z) / ln 2,
    D = sum_k dG_bk/dz / (1 + a) - sum_j dG_ej/dz / (1 + b),

with ``a = sum_k G_bk`` and ``b = max_j G_ej`` (Type I: always the horizontally nearest
eavesdropper, since every law decreases in ``h`` at a given altitude) or ``sum_j G_ej`` (Type II);
``dG/dz = -alpha z G / d^2`` under the paper's free-space law. :func:`optimal_altitude` samples ``D`` on a
geometric ``z`` grid (spacing 1% in ``ln z``), bisects every ``+ -> -`` sign change (the local maxima)
and compares them with both endpoints, for every location at once.

.. note::
   Lemma 1 (R-bar of Type I unimodal in ``z``, hence bisection) does **not** hold in general for
   ``K > 1``. On the paper preset at ``q = (0, 262)`` m, 30 dBm, R-bar decreases and then increases
   on ``[150, 250]`` m (local maxima at both ends, ``z_max`` the better one); with ``K = 5``,
   ``J = 1``, ``alpha = 3.73`` it goes down, up, down with an interior global maximum
   (``tests/test_static.py::test_lemma1_*``). The default ``method="roots"`` is therefore used for
   both eavesdropper types; the paper's bisection (``method="bisection"``) is kept for comparison.

Example
-------
>>> from uav_secrecy import load_scenario
>>> z, r = optimal_altitude(load_scenario("paper"), [[0.0, 434.9], [0.0, 150.0]], 1.0)
>>> z.round(1).tolist()
[150.0, 250.0]
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..channel import eavesdropper_offsets, gain_model, receiver_offsets, squared_distances
from ..gains import effective_horizontal_sq
from ..scenario import Scenario, ScenarioError, load_scenario
from ..validation import check_choice
from ..vocabulary import EAVESDROPPER_MODES

__all__ = ["optimal_altitude"]

_LN2 = math.log(2.0)
_DLNZ = 0.01  # spacing of the derivative-sampling grid in ln z
_NZ_MIN, _NZ_MAX = 17, 4001
_CHUNK_ELEMS = 1 << 20  # elements per temporary array in the vectorised kernels
_POWER_DBM_RANGE = (-100.0, 100.0)  # same range as scenario validation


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
    """Squared horizontal distances of a batch of locations plus the channel model and the power."""

    def __init__(self, scenario: Scenario, q: np.ndarray | None, power_w: float, mode: str,
                 distances: tuple[np.ndarray, np.ndarray] | None = None):
        if distances is None:
            q = q.reshape(-1, 2)
            pos0 = np.concatenate([q, np.zeros((q.shape[0], 1))], axis=1)
            # squared horizontal distances, worst case over the uncertainty disks when there are radii
            hb = effective_horizontal_sq(squared_distances(pos0, scenario.nodes.receivers),
                                         receiver_offsets(scenario))  # (N, K)
            he = effective_horizontal_sq(squared_distances(pos0, scenario.nodes.eavesdroppers),
                                         eavesdropper_offsets(scenario))  # (N, J)
        else:  # given squared horizontal distances (N, K) and (N, J)
            hb, he = distances
        if mode == "non-colluding" and he.shape[1] > 1:
            # every gain law decreases in h at each altitude: the strongest eavesdropper is the horizontally
            # nearest one for every z
            he = he.min(axis=1, keepdims=True)
        self.hb = hb
        self.he = he
        self.model = gain_model(scenario)
        self.power_w = power_w
        self.zmin = float(scenario.uav.altitude_min_m)
        self.zmax = float(scenario.uav.altitude_max_m)

    def terms(self, h: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(sum G, sum dG/dz) for squared horizontal distances h (..., M) and altitudes z (...)."""
        if h.shape[-1] == 0:
            zero = np.zeros(np.broadcast_shapes(h.shape[:-1], np.shape(z)))
            return zero, zero
        g, dg = self.model.gain_and_dz(h, np.asarray(z)[..., None], self.power_w)
        return g.sum(axis=-1), dg.sum(axis=-1)

    def deriv(self, hb: np.ndarray, he: np.ndarray, z: np.ndarray) -> np.ndarray:
        """D(z) = ln 2 dR/dz (module docstring)."""
        a, da = self.terms(hb, z)
        b, db = self.terms(he, z)
        return da / (1.0 + a) - db / (1.0 + b)

    def rbar(self, hb: np.ndarray, he: np.ndarray, z: np.ndarray) -> np.ndarray:
        """R-bar (eqs. (16)/(20)) at full power, bps/Hz."""
        a = self.model.gain_sz(hb, np.asarray(z)[..., None], self.power_w).sum(axis=-1) if hb.shape[-1] else 0.0
        b = self.model.gain_sz(he, np.asarray(z)[..., None], self.power_w).sum(axis=-1) if he.shape[-1] else 0.0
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


"""Optimal 3D placement and power of a quasi-stationary UAV, problems (P1-I) / (P1-II): :func:`solve_static`.

Per location, the altitude at full power comes from :mod:`.altitude`; the horizontal location from the
certified search of :mod:`.search`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..channel import channel_fields, gain_model, secrecy_rate
from ..plotting import draw_nodes
from ..results import OMIT_NONE, ROBUST_FIELD, ResultBase, save_figure
from ..scenario import Scenario, dbm_to_watt, load_scenario
from ..validation import check_number
from .altitude import _check_mode, _check_power_dbm, optimal_altitude
from .search import (_branch_and_bound, _check_tol, _Counter, _far_probe_points, _pick, _probe_points,
                     _rate_cell_bound, _refine, _rstar_func, _snr_benchmark_location)

__all__ = ["StaticResult", "solve_static"]

_LN2 = math.log(2.0)
_PRINTED_BPS = 5e-5  # half a unit of the 4th decimal: a smaller certified gap does not show in printed rates
_MAX_CELLS = 1 << 17         # cells of the branch and bound (default search)
_MAX_CELLS_TARGET = 1 << 21  # ... when a gap is requested (about 2e-4 bps/Hz on the preset, some 20 s)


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
    channel_model, environment : the gain law (:mod:`uav_secrecy.channels`) and, for the probabilistic-LoS
        law, its environment.
    benchmark_* : the SNR-maximising benchmark (:func:`snr_benchmark`).
    optimality_gap_bps_hz : certified upper bound on ``R_opt - secrecy_rate_bps_hz`` (branch and bound).
    search_box_m : [[x_lo, y_lo], [x_hi, y_hi]] box proven to contain every optimum (None if no positive rate).
    success, status (0 ok, 1 zero rate everywhere searched), message, wall_time_s.
    nominal_secrecy_rate_bps_hz, eavesdropper_uncertainty_m, receiver_uncertainty_m : only with location
        uncertainty (radii > 0): then ``secrecy_rate_bps_hz`` is the worst case over the disks that was
        optimised, and the nominal rate is the same placement at the estimated positions.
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
    channel_model: str = "free-space"
    environment: str | None = field(default=None, metadata=OMIT_NONE)
    nominal_secrecy_rate_bps_hz: float | None = field(default=None, metadata=ROBUST_FIELD)
    eavesdropper_uncertainty_m: list[float] | None = field(default=None, metadata=ROBUST_FIELD)
    receiver_uncertainty_m: list[float] | None = field(default=None, metadata=ROBUST_FIELD)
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
        matplotlib.figure.Figure (the convention of :mod:`uav_secrecy.results`)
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



def _search_horizontal(scenario: Scenario, pw: float, mode: str, tol: float, counter: _Counter,
                       gap_target: float | None = None):
    """(P1-i.1): the certified 2D search over the horizontal location. Returns ``(q, gap, box, status, message)``:
    a first achievable rate from probe points, the disc-union region that provably contains every optimum,
    the branch and bound over it and the grid zoom of the best surviving cells (``.search``). With
    ``gap_target`` the branch and bound is rerun on finer cells until the certified gap is at most that (the
    gap shrinks about linearly with the cell size; a cell limit stops it)."""
    f = _rstar_func(scenario, pw, mode, counter)
    zmin, zmax = scenario.uav.altitude_min_m, scenario.uav.altitude_max_m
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
    if r0 <= 0:
        return probes[i0], float("nan"), None, 1, (
            "no horizontal location with a positive secrecy rate was found (GRs, node box and rings up to 8192x "
            "the node spread searched); the optimum is p = 0, R = 0")
    # 2. region provably containing every optimum: union of discs of radius r_max around the GRs (beyond it
    #    even K receivers at the largest gain over the altitude window give less than R0)
    r_max = gain_model(scenario).reach(math.expm1(r0 * _LN2) / (k * pw), zmin, zmax) + 1e-6
    lo, hi = w.min(axis=0) - r_max, w.max(axis=0) + r_max
    box = [lo.tolist(), hi.tolist()]
    # 3. branch and bound, then the zoom (again on finer cells while a requested gap is not reached)
    h_stop, best = min(1.0, zmin / 20.0), r0
    while True:
        bb = _branch_and_bound(f, lo, hi, _rate_cell_bound(scenario, pw, mode), h_stop, incumbent=best,
                               max_cells=_MAX_CELLS if gap_target is None else _MAX_CELLS_TARGET)
        if bb["best_pt"] is None or bb["best"] < r0:
            bb["best_pt"], bb["best"] = probes[i0], r0
        q, v, ncand = _refine(f, bb, tol)
        gap = max(0.0, float(bb["ub"].max()) - v) if bb["ub"].size else 0.0
        if gap_target is None or gap <= gap_target or bb["h"] > h_stop:  # reached, or the cell limit stopped it
            break
        h_stop, best = bb["h"] * max(0.9 * gap_target / gap, 1.0 / 16.0), max(best, v)
    # "optimal" only when the certified gap is below the 4 decimals the CLI prints
    search = f"{bb['centers'].shape[0]} cells of {bb['h']:.3g} m survived, {ncand} refined"
    message = (f"optimal (certified gap {gap:.2e} bps/Hz; {search})" if gap < _PRINTED_BPS else
               f"certified within {gap:.2e} bps/Hz of the optimum ({search})")
    return q, gap, box, 0, message


def solve_static(scenario: Scenario | str | Path, mode: str | None = None, power_dbm: float | None = None, *,
                 tol_m: float = 1e-2, gap_bps_hz: float | None = None) -> StaticResult:
    """Optimal 3D placement and power of a quasi-stationary UAV, problems (P1-I) and (P1-II).

    Per location, (P1-i.2) is solved by :func:`optimal_altitude` at ``p = P`` (P1-I.3 / P1-II.3)
    followed by eq. (18)/(22): ``p = P`` if ``R-bar(q, z*, P) > 0`` else ``p = 0``. The 2D search
    over ``q`` (P1-I.1 / P1-II.1) is a certified branch and bound (see the module docstring:
    disc-union region from ``R <= log2(1 + K P g_max(d_min))`` and a Lipschitz constant of ``R*(q)``; under
    free space ``g_max(d) = rho / (d^2 + z_min^2)^(alpha/2)`` and ``L = alpha / (z_min ln 2)``), then a grid
    zoom of the best few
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
    gap_bps_hz : float or None, keyword-only
        Refine the certified search until the optimality gap is at most this (bps/Hz); None: the default
        search (cells of about 1 m, a gap of about 0.01 bps/Hz on the preset). Each halving of the gap costs
        about four times the time.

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
    if gap_bps_hz is not None:
        gap_bps_hz = check_number("gap_bps_hz", gap_bps_hz, minimum=0.0, strict_minimum=True)
    pw = float(dbm_to_watt(pdbm))
    counter = _Counter()
    q, gap, box, status, message = _search_horizontal(scenario, pw, mode, tol, counter, gap_bps_hz)
    zmin = scenario.uav.altitude_min_m

    z_star, rb = optimal_altitude(scenario, q[None], pw, mode)
    pos = np.array([q[0], q[1], float(z_star[0])])
    p_opt = pw if rb[0] > 0 else 0.0
    rate = float(secrecy_rate(scenario, pos, p_opt, mode)) if p_opt > 0 else 0.0

    qb = _snr_benchmark_location(scenario, tol, counter)
    bpos = np.array([qb[0], qb[1], zmin])
    brate = float(secrecy_rate(scenario, bpos, pw, mode))
    bpow = pw if brate > 0 else 0.0

    robust = {}
    if scenario.nodes.robust:  # the worst case was optimised; also report the plan at the estimated positions
        robust = dict(
            nominal_secrecy_rate_bps_hz=float(secrecy_rate(scenario, pos, p_opt, mode, robust=False)) if p_opt > 0
            else 0.0,
            eavesdropper_uncertainty_m=scenario.nodes.eavesdropper_uncertainty_m.tolist(),
            receiver_uncertainty_m=scenario.nodes.receiver_uncertainty_m.tolist())
    return StaticResult(
        secrecy_rate_bps_hz=rate, position_m=pos, power_w=p_opt, eavesdropper_mode=mode, max_power_w=pw,
        max_power_dbm=pdbm, benchmark_secrecy_rate_bps_hz=brate, benchmark_position_m=bpos,
        benchmark_power_w=bpow, optimality_gap_bps_hz=gap, search_box_m=box, success=True, status=status,
        message=message, wall_time_s=time.perf_counter() - t0, nfev=counter.n, scenario=scenario,
        **channel_fields(scenario), **robust)


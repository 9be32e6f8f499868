"""Fig. 2: where the optimal altitude of (P1-I.2) / (P1-II.2) sits, for every horizontal location."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..plotting import draw_nodes
from ..results import ResultBase, save_figure
from ..scenario import Scenario, ScenarioError, dbm_to_watt, load_scenario
from .altitude import _check_mode, _check_power_dbm, optimal_altitude

__all__ = ["AT_MAX", "AT_MIN", "INTERIOR", "ZERO_RATE", "AltitudeRegionMap", "altitude_region_map"]

ZERO_RATE = 0  #: region code: R-bar <= 0 at every altitude, optimal power p = 0 (Fig. 2, marker o)
AT_MIN = 1  #: region code: z* = z_min (Fig. 2, marker +)
INTERIOR = 2  #: region code: z_min < z* < z_max (Fig. 2, blank)
AT_MAX = 3  #: region code: z* = z_max (Fig. 2, marker x)
_REGION_TOL_M = 1e-6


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
        matplotlib.figure.Figure (the convention of :mod:`uav_secrecy.results`)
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


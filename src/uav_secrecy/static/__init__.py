"""Quasi-stationary UAV: optimal 3D placement and power control, problems (P1-I) and (P1-II).


Section III of Yao & Xu. For a fixed horizontal location ``q`` the optimal power is ``0`` or
``P`` (problems P1-I.2 / P1-II.2) and the altitude problem at full power (P1-I.3 / P1-II.3) is a
one-dimensional maximisation of the smooth rate R-bar (eqs. (16)/(20)) over ``[z_min, z_max]``;
``q`` is then found by a 2D search (P1-I.1 / P1-II.1).

Modules: :mod:`.altitude` (the altitude search, P1-i.3), :mod:`.search` (the certified 2D search and the
SNR benchmark, P1-i.1), :mod:`.placement` (:func:`solve_static`, :class:`StaticResult`) and :mod:`.regions`
(the Fig. 2 map).

Example
-------
>>> from uav_secrecy import load_scenario
>>> from uav_secrecy.static import solve_static
>>> res = solve_static(load_scenario("paper"), "colluding", 30.0)
>>> round(res.secrecy_rate_bps_hz, 3), res.position_m.round(0).tolist()
(1.562, [103.0, 405.0, 150.0])
"""

from .altitude import optimal_altitude
from .placement import StaticResult, solve_static
from .regions import AT_MAX, AT_MIN, INTERIOR, ZERO_RATE, AltitudeRegionMap, altitude_region_map
from .search import snr_benchmark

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

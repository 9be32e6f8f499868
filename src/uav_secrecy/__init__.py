"""uav-secrecy: secure UAV flight design with CoMP reception (Yao & Xu).

Public API
----------
load_scenario, Scenario, ScenarioError      -- scenario files and presets (``"paper"``)
solve_static, StaticResult                  -- quasi-stationary placement (P1-I, P1-II)
altitude_region_map                         -- Fig. 2 altitude-region map
solve_mobile, MobileResult, SCHEMES         -- joint 3D trajectory and power (P2-I, P2-II)

The solver modules are imported lazily, so ``import uav_secrecy`` stays cheap.

Example
-------
>>> import uav_secrecy as us
>>> sc = us.load_scenario("paper")
>>> round(us.solve_static(sc).secrecy_rate_bps_hz, 3)
2.484
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from .scenario import PRESETS, Scenario, ScenarioError, load_scenario

__version__ = "0.2.0"

_LAZY = {
    "solve_static": "static", "StaticResult": "static", "altitude_region_map": "static",
    "AltitudeRegionMap": "static", "snr_benchmark": "static",
    "solve_mobile": "mobile", "MobileResult": "mobile", "SCHEMES": "mobile",
    "MissionInfeasibleError": "initial",
    "reproduce": "experiments",
}

__all__ = ["PRESETS", "Scenario", "ScenarioError", "load_scenario", "__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'uav_secrecy' has no attribute {name!r}")

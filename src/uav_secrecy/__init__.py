"""uav-secrecy: secure UAV flight design with CoMP reception (Yao & Xu).

Public API
----------
load_scenario, Scenario, ScenarioError, PRESETS      -- scenario files and presets (``"paper"``, ``"paper-50db"``)
solve_static, StaticResult, snr_benchmark            -- quasi-stationary placement (P1-I, P1-II)
altitude_region_map, AltitudeRegionMap               -- Fig. 2 altitude-region map
solve_mobile, MobileResult, SCHEMES                  -- joint 3D trajectory and power (P2-I, P2-II)
upper_bound, BoundResult                             -- certified upper bound on the mobile problem
secrecy_rate, average_secrecy_rate                   -- the model, eqs. (1)-(12)
optimal_power, PowerAllocation                       -- the power step, eq. (28)
shortest_feasible_duration, MissionInfeasibleError   -- mission feasibility
reproduce                                            -- the paper's figures and checks (Section V)

Every module is imported on first use of one of its names, so ``import uav_secrecy`` (and the CLI's
``--help``) loads neither NumPy nor numba.

Example
-------
>>> import uav_secrecy as us
>>> sc = us.load_scenario("paper")
>>> round(us.solve_static(sc).secrecy_rate_bps_hz, 3)
2.484
"""


from .lazy import lazy_attributes
from .numba_cache import use_numba_cache
from .validation import ScenarioError
from .vocabulary import EAVESDROPPER_MODES, PRESETS, SCHEMES

use_numba_cache()  # before any kernel module imports numba: its cache goes to a user-writable directory

__version__ = "0.2.0"

#: public name -> module that defines it (imported when the name is first used)
_LAZY = {
    "Scenario": "scenario", "load_scenario": "scenario",
    "solve_static": "static", "StaticResult": "static", "altitude_region_map": "static",
    "AltitudeRegionMap": "static", "snr_benchmark": "static",
    "solve_mobile": "mobile", "MobileResult": "mobile", "solve_schemes": "mobile",
    "upper_bound": "bounds", "BoundResult": "bounds",
    "secrecy_rate": "channel", "average_secrecy_rate": "channel",
    "optimal_power": "power", "PowerAllocation": "power",
    "shortest_feasible_duration": "initial", "MissionInfeasibleError": "initial",
    "reproduce": "experiments",
}

__all__ = ["EAVESDROPPER_MODES", "PRESETS", "SCHEMES", "ScenarioError", "__version__", *_LAZY]


__getattr__ = lazy_attributes(__name__, _LAZY, globals())


def __dir__() -> list[str]:
    return sorted(__all__)

"""uav-secrecy: secure UAV flight design with CoMP reception (Yao & Xu).

Public API
----------
load_scenario, Scenario, ScenarioError      -- scenario files and presets
solve_static, StaticResult                  -- quasi-stationary placement (P1-I, P1-II)
solve_mobile, MobileResult                  -- joint 3D trajectory and power (P2-I, P2-II)
"""

from .scenario import PRESETS, Scenario, ScenarioError, load_scenario

__version__ = "0.1.0"

__all__ = ["PRESETS", "Scenario", "ScenarioError", "load_scenario", "__version__"]

"""The paper's Section V experiments: cases, figures (Figs. 2-10), the checked claims and the report."""

from .checks import Check
from .reproduce import (READINGS, ComparisonReport, ReproductionPlan, ReproductionReport, make_plan, reproduce,
                        reproduce_readings)

__all__ = ["Check", "ComparisonReport", "READINGS", "ReproductionPlan", "ReproductionReport", "make_plan",
           "reproduce", "reproduce_readings"]

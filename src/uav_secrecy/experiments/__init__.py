"""The paper's Section V experiments: cases, figures (Figs. 2-10) and the checked report."""

from .reproduce import Check, ReproductionPlan, ReproductionReport, make_plan, reproduce

__all__ = ["Check", "ReproductionPlan", "ReproductionReport", "make_plan", "reproduce"]

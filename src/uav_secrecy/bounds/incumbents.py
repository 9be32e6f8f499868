"""Feasible plans of the certificate: their primal rate, their Lagrangian value at ``nu``, and the best of them.

A feasible plan gives a lower bound of the DP maximum (its Lagrangian value, used for exact pruning) and the
rate that the certified gap is measured against.
"""

from __future__ import annotations

import math

import numpy as np

from ..power import optimal_power
from ..trajectory import TrajectoryProblem
from ..aot import kernels

_rewards = kernels("uav_secrecy.bounds.rewards")   # compiled ahead of time when built, else numba

__all__ = ["Incumbents", "lagrangian_value", "plan_rate"]


def plan_rate(problem: TrajectoryProblem, trajectory: np.ndarray) -> tuple[float, np.ndarray, float]:
    """Average secrecy rate of a feasible trajectory with its optimal power, the power and the multiplier."""
    a, b = problem.gains(trajectory)
    alloc = optimal_power(a, b, problem.average_power_w, problem.peak_power_w)
    return problem.objective(trajectory, alloc.power_w), alloc.power_w, float(alloc.multiplier)


def lagrangian_value(problem: TrajectoryProblem, trajectory: np.ndarray, nu: float) -> float:
    """``sum_n phi_nu(a_n, b_n)`` of a feasible trajectory: a lower bound of the DP maximum at ``nu``."""
    a, b = problem.gains(np.asarray(trajectory, dtype=float))
    return float(np.sum(_rewards.phi_vec(np.ascontiguousarray(a, dtype=float), np.ascontiguousarray(b, dtype=float),
                                float(nu), float(problem.peak_power_w))))


class Incumbents:
    """The best feasible plan seen so far (by rate) and the best Lagrangian value at ``nu`` of any of them.

    Attributes
    ----------
    rate, plan, power_w, multiplier : rate (bps/Hz), trajectory (scaled), power (W) and power multiplier of
        the best plan (``-inf``/None/None/0 before the first one).
    lagrangian : largest ``lagrangian_value`` of a plan seen (``-inf`` before the first one).
    """

    def __init__(self, problem: TrajectoryProblem, nu: float) -> None:
        self.problem = problem
        self.nu = nu
        self.rate = -math.inf
        self.plan: np.ndarray | None = None
        self.power_w: np.ndarray | None = None
        self.multiplier = 0.0
        self.lagrangian = -math.inf

    def consider(self, trajectory: np.ndarray | None) -> None:
        """Take ``trajectory`` (scaled) into account if it is feasible; ignore it otherwise (or if None)."""
        if trajectory is None or not self.problem.is_feasible(trajectory):
            return
        rate, power, mult = plan_rate(self.problem, trajectory)
        self.lagrangian = max(self.lagrangian, lagrangian_value(self.problem, trajectory, self.nu))
        if rate > self.rate:
            self.rate, self.plan, self.power_w, self.multiplier = rate, np.array(trajectory, float), power, mult

"""Trajectory optimisation under a given power plan (P2-I.4 / P2-II.4) by successive convex approximation.

The problem type is :class:`uav_secrecy.problem.TrajectoryProblem` (re-exported here). The back ends:

* ``fast`` -- a banded interior-point method compiled with numba (the default);
* ``reference`` -- the paper's surrogate (P2-I.7.m / P2-II.6.m) solved with CVXPY + Clarabel.

Every back end exposes ``sca_step(problem, trajectory, power_w, *, warm=None) -> SCAStep``; ``SCAStep.warm`` is
what the back end wants to be called with next time from the trajectory it returned (its warm start), or
None.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..problem import LENGTH_UNIT_M, TrajectoryProblem

__all__ = ["LENGTH_UNIT_M", "SCAStep", "TrajectoryProblem"]


@dataclass
class SCAStep:
    """Outcome of one SCA step: the new trajectory (scaled, ``(N, 3)``), the surrogate's optimal
    value (average of the lower bound, bps/Hz), a success flag and the solver's message."""

    trajectory: np.ndarray
    surrogate_value: float
    success: bool
    message: str
    solve_time_s: float = 0.0
    warm: Any = None

"""Global-search initial trajectory for the AO/SCA solver.

The start does not depend on luck: for a fixed average-power multiplier ``nu`` the Lagrangian
``sum_n phi_nu(a(x_n), b(x_n))`` (per-slot reward with the optimal power in closed form) is maximised
over whole trajectories by the coarse-to-fine box dynamic programme of :mod:`uav_secrecy.bounds`
(max over reachable moves = a dilation of the value function, vectorised in numba). ``nu`` starts at the
fly-hover-fly plan's multiplier and is then replaced by the multiplier of the DP plan's own optimal
power allocation (a fixed-point step of the bisection on the power budget). The DP maximiser (box
centres) is projected onto the exact speed/climb/altitude constraints by a small SOCP (least squares),
then cleaned by :func:`uav_secrecy.initial.restore_feasibility`, so the result satisfies every
constraint exactly (``problem.is_feasible``).

Example
-------
>>> from uav_secrecy import load_scenario
>>> from uav_secrecy.trajectory import TrajectoryProblem
>>> pr = TrajectoryProblem.from_scenario(load_scenario("paper"))
>>> x = global_initial_trajectory(pr, time_limit_s=2)
>>> x.shape, pr.is_feasible(x)
((100, 3), True)
"""

from __future__ import annotations


import numpy as np

from .bounds import WORK_PER_SECOND, dual_dp, plan_rate
from .initial import check_feasibility, fly_hover_fly
from .scenario import Scenario, load_scenario
from .trajectory import TrajectoryProblem
from .vocabulary import INIT_CHOICES

__all__ = ["global_initial_trajectory", "INIT_CHOICES"]


def global_initial_trajectory(target: TrajectoryProblem | Scenario | str, mode: str | None = None, *,
                              fixed_altitude_m: float | None = None, time_limit_s: float = 5.0,
                              tolerance: float = 0.02, rounds: int = 2) -> np.ndarray:
    """Feasible ``(N, 3)`` trajectory in scaled units (``LENGTH_UNIT_M``) from the global DP search.

    Parameters
    ----------
    target : TrajectoryProblem, or a Scenario / preset name (then ``mode`` and ``fixed_altitude_m``
        build the problem; ``fixed_altitude_m`` given = the 2D scheme).
    time_limit_s : budget of the DP refinement (s), converted to a deterministic work budget
        (``bounds.WORK_PER_SECOND`` cell operations per second), so the same input always gives the same
        start, whatever the machine's load; the second round gets what the first left (at least a quarter).
    tolerance : stop refining when the DP's own certified gap is below this.
    rounds : multiplier updates (1 = keep the fly-hover-fly multiplier).

    Output
    ------
    ``(N, 3)`` trajectory satisfying every constraint of ``problem`` (slots 1..N, scaled).
    """
    if isinstance(target, TrajectoryProblem):
        problem = target
    else:
        problem = TrajectoryProblem.from_scenario(load_scenario(target), mode=mode, fixed_altitude_m=fixed_altitude_m)
    check_feasibility(problem)
    fhf = fly_hover_fly(problem)
    _, _, nu = plan_rate(problem, fhf)
    best, best_rate = None, -np.inf
    total = float(time_limit_s) * WORK_PER_SECOND
    used = 0.0
    for r in range(max(1, int(rounds))):
        budget = total if r == 0 else max(total - used, 0.25 * total)
        # the plan is what matters here, not the bound: spend the budget on finer one-step levels, no chains
        res = dual_dp(problem, nu, (), tolerance=tolerance, work_limit=budget, chains=False, prune_target=0.0)
        used += sum(float(level.get("work", 0.0)) for level in res.levels)
        if res.plan is not None and res.plan_rate > best_rate:
            best, best_rate = res.plan, res.plan_rate
        if res.plan is None or abs(res.plan_multiplier - nu) <= 1e-3 * max(nu, 1e-300):
            break
        nu = res.plan_multiplier
    if best is None or not problem.is_feasible(best):  # pragma: no cover - projection failed every time
        return fhf
    return np.array(best, dtype=float)

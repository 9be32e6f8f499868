"""Provable upper bound on the mobile problem's average secrecy rate, by dual dynamic programming.

Only the average-power constraint is dualised (multiplier ``nu >= 0``). For any ``nu`` weak duality gives

    OPT <= nu P_ave + (1/N) max_{feasible trajectories} sum_n phi_nu(a(x_n), b(x_n)),
    phi_nu(a, b) = max_{0 <= p <= P_peak} log2(1+ap) - log2(1+bp) - nu p          (closed form, eq. (28))

and the inner maximum over whole trajectories is upper-bounded by a dynamic programme on a grid of
boxes: every slot's boxes are restricted to the exact reachable set of that slot (horizontal discs from
the start / to the end intersected, altitude interval from the climb/descent limits and the window), a
move between boxes is allowed when *some* pair of points in them satisfies the speed and climb limits
(so every feasible trajectory maps to an allowed box path), and each box's reward is a rigorous upper
bound of ``phi_nu`` over the box (``cell_bound``; near the shortest duration over the box clipped to the
slot's exact horizontal reachable bounding box, ``lens_bboxes`` / ``cell_bound_rect``). Boxes are refined
coarse to fine (halving), keeping at each level only the boxes through which some box path can still beat the Lagrangian value of a known
feasible plan; that pruning is exact, so the bound stays valid at every level. Altitude moves are exact
(one box per point, ``altitude_moves`` on the commensurate grid of ``altitude_box_base``). A second
relaxation, the chain bound (``chain_bound``), splits the slots into ``k`` residue classes with ``k``-step
moves; it removes most of the box relaxation's excess speed on speed-limited missions, and the smaller of
the two values is the level's bound. See ``docs/bounds.md``.

Modules (each one concern; imports only point down, to ``power``, ``trajectory``, ``initial``, ``scenario``):

* :mod:`.rewards` -- compiled (numba) per-box rewards: ``phi`` (eq. (28) via
  :func:`uav_secrecy.power_kernels.slot_power`), the interval / second-order box bounds and their branch and bound;
* :mod:`.kernels` -- compiled (numba) level kernels: slot masks, union/gather of box rewards, the dilation and
  the DP pass;
* :mod:`.geometry` -- reachable sets (altitude intervals, horizontal bounding boxes), the box move rule, the
  altitude grid and the slot windows;
* :mod:`.chains` -- the chain relaxation; :mod:`.projection` -- box path -> feasible plan (Clarabel, lazy);
* :mod:`.incumbents` -- plan rate, Lagrangian value, the best plan so far;
* :mod:`.dp` -- ``dual_dp``: refinement levels, the time/work budget, per-level statistics;
* :mod:`.api` -- ``upper_bound`` and ``BoundResult``. The incumbent polisher is injected
  (``upper_bound(..., polish=...)``, e.g. :func:`uav_secrecy.mobile.ao_polisher`), so the certificate never
  imports a solver above it.

Example
-------
>>> from uav_secrecy import load_scenario
>>> res = upper_bound(load_scenario("paper"), duration_s=41, work_limit=5e7)   # deterministic budget
>>> res.upper_bound_bps_hz >= res.plan_rate_bps_hz, res.status in (0, 1)
(True, True)
"""

from __future__ import annotations

from .api import TOLERANCE_STATEMENT, WORK_PER_SECOND, BoundResult, Polisher, relative_gap, upper_bound
from .dp import DualDPResult, dual_dp
from .incumbents import lagrangian_value, plan_rate

# The numba kernels (``rewards``, ``kernels``) are not imported here: the certificate calls the ahead-of-time
# compiled copies when they are built (``aot.kernels``), so a process that only certifies need not load numba.
__all__ = ["BoundResult", "upper_bound", "dual_dp", "DualDPResult", "lagrangian_value", "plan_rate", "Polisher",
           "relative_gap", "WORK_PER_SECOND", "TOLERANCE_STATEMENT"]

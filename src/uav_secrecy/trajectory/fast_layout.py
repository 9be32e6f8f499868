"""The fast back end's row layout, derived from the problem's motion table (:mod:`uav_secrecy.motion`).

The kernels (:mod:`.fast_kernels`, "Constraints") take the rows as blocks ``(form, first row, rows, first
coefficient)`` with one coefficient vector; this module holds the form codes (compile-time constants of the kernels)
and :func:`layout`, which translates the table's rows and is the fast back end's capability check. No numba here.
"""

from __future__ import annotations

import numpy as np

from ..motion import EnergyBudget, MoveLinear, MoveNorm, SlotFixed, SlotKeepOut, SlotLinear
from ..validation import ScenarioError
from . import TrajectoryProblem

__all__ = ["FORMS", "F_ENERGY", "F_EPI", "F_HALF", "F_MOVE", "F_NORM", "F_SLOT", "layout"]

F_NORM = 0     # ||(P_i - P_{i-1})_xy||^2 - V^2 per move
F_MOVE = 1     # a . (P_i - P_{i-1}) - b per move
F_SLOT = 2     # a . P_n - b per free slot
F_EPI = 3      # the Type-I epigraph rows of the surrogate (not motion rows)
F_ENERGY = 4   # the propulsion-energy budget and its climb slacks
F_HALF = 5     # a_n . P_n - b_n per free slot, its own coefficients per slot (a keep-out row's inner half-spaces)


#: how far behind a slot at the keep-out radius its half-space is put (scaled): the interior-point method starts
#: strictly inside; a plan may come this much closer per step while the two UAVs press on each other
KEEP_OUT_SLACK = 1e-10

#: the forms the fast back end takes (``slot-fixed`` by removing variables: the 2D altitude, the endpoint slot)
FORMS = ("move-norm", "move-linear", "slot-linear", "slot-fixed", "move-sum", "slot-keep-out")


def layout(problem: TrajectoryProblem, J: int, opt_z: bool, current: np.ndarray | None = None
           ) -> tuple[np.ndarray, np.ndarray]:
    """The kernels' row blocks ``(form, first row, rows, first coefficient)`` and coefficients, derived from the
    problem's motion table (:mod:`.fast_kernels`, "Constraints"); ``J`` epigraph rows per slot; a keep-out row is
    linearised at the ``current`` free slots. The capability check raises a one-line :class:`ScenarioError` for a
    row the kernels cannot take."""
    table = problem.table
    table.require("fast back end", FORMS)
    nf, nm = table.free_slots, table.num_moves
    lay, cf = [], []
    first = 0
    for row in table.rows:
        if isinstance(row, MoveNorm):
            if tuple(row.coords) != (0, 1):
                raise ScenarioError(row.key, "the fast back end takes norm rows on the horizontal move only; use "
                                             "method 'reference'")
            block, coef = (F_NORM, nm), [row.limit]
        elif isinstance(row, (MoveLinear, SlotLinear)):
            if isinstance(row, MoveLinear) and row.coef[2] != 0.0 and np.any(row.coef[:2] != 0.0):
                raise ScenarioError(row.key, "the fast back end's banded Newton matrix takes move rows on the "
                                             "altitude or on the horizontal move, not on both; use method 'reference'")
            block = (F_MOVE, nm) if isinstance(row, MoveLinear) else (F_SLOT, nf)
            coef = [*map(float, row.coef), row.limit]
        elif isinstance(row, SlotFixed):
            if not (row.which == "last" or tuple(row.coords) == (2,)):
                raise ScenarioError(row.key, "the fast back end fixes the altitude of the free slots or the whole "
                                             "last slot only; use method 'reference'")
            continue                  # not variables: the 2D altitude is frozen, the endpoint slot is not free
        elif isinstance(row, EnergyBudget):
            m = row.model
            nu = nm if (opt_z and m.weight_n > 0.0) else 0
            block = (F_ENERGY, 1 + 2 * nu)
            coef = [row.slot_s, m.blade_profile_power_w, m.induced_power_w, m.tip_speed_mps,
                    m.mean_induced_velocity_mps, m.parasite_coefficient, m.weight_n * row.unit_m, row.budget_j,
                    row.unit_m, 0.0]
        elif isinstance(row, SlotKeepOut):
            if current is None:
                raise ValueError("layout: a keep-out row needs the current free slots")
            A, b = row.halfspaces(np.asarray(current, dtype=float)[:nf, :3], slack=KEEP_OUT_SLACK)
            block, coef = (F_HALF, nf), np.column_stack([A, b]).ravel().tolist()
        else:
            raise ScenarioError(row.key, f"the fast back end has no kernel for the {type(row).__name__} row; use "
                                         "method 'reference'")
        lay.append((block[0], first, block[1], len(cf)))
        cf.extend(coef)
        first += block[1]
    lay.append((F_EPI, first, nf * J, len(cf)))
    return np.array(lay, dtype=np.int64), np.array(cf, dtype=float)

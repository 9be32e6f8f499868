"""The mobile problem (P2-i) in scaled units: :class:`TrajectoryProblem`, the type every mobile solver takes.

Lengths are divided by :data:`LENGTH_UNIT_M` (100 m) so that the solvers stay well conditioned; the channel
model is rescaled with them (:meth:`uav_secrecy.channels.ChannelModel.rescaled`), which leaves every SNR
unchanged.

Example
-------
>>> from uav_secrecy import load_scenario
>>> prob = TrajectoryProblem.from_scenario(load_scenario("paper"))
>>> prob.num_slots, prob.channel.name, round(float(prob.channel.rho), 3)
(100, 'free-space', 10000.0)
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

from .channel import eavesdropper_offsets, receiver_offsets, secrecy_rate_from_gains
from .channels import ChannelModel
from .motion import (EnergyBudget, MotionTable, SlotKeepOut, altitude_rows, climb_row, descent_row, endpoint_row,
                     fixed_altitude_row, speed_row)
from .propulsion import PropulsionModel
from .scenario import Scenario, ScenarioError

__all__ = ["LENGTH_UNIT_M", "TrajectoryProblem", "power_violations"]

#: Internal length unit (m). Distances are divided by it so solvers stay well conditioned.
LENGTH_UNIT_M = 100.0


def power_violations(power_w: np.ndarray, peak_power_w: float, average_power_w: float,
                     prefix: str = "") -> dict[str, float]:
    """Largest violation (W; <= 0: satisfied) of a power plan's rows, eq. (15): ``power_negative_w``,
    ``power_peak_w`` and ``power_average_w``, each key after ``prefix``."""
    p = np.asarray(power_w, dtype=float)
    return {f"{prefix}power_negative_w": float(np.max(-p)), f"{prefix}power_peak_w": float(np.max(p - peak_power_w)),
            f"{prefix}power_average_w": float(np.mean(p) - average_power_w)}


@dataclass(frozen=True, eq=False)
class TrajectoryProblem:
    """Data of (P2-i) in scaled units (lengths in ``LENGTH_UNIT_M``).

    Attributes
    ----------
    receivers, eavesdroppers : ``(K, 2)``, ``(J, 2)`` scaled horizontal positions.
    channel : the gain law in scaled units (:mod:`uav_secrecy.channels`; ``rho`` per scaled length unit).
    mode : ``"non-colluding"`` or ``"colluding"``.
    start, end : ``(3,)`` fixed q[0], z[0] and q[N+1], z[N+1] (scaled).
    num_slots : N (slots carrying data).
    final_at_end : the endpoint form: the last slot position is the end point (N moves instead of N + 1).
    max_step, max_climb, max_descent : V, V_up, V_down per slot (scaled), eqs. (13)-(14).
    z_min, z_max : altitude window (scaled).
    fixed_altitude : scaled altitude for the 2D scheme (z[n] fixed), or None.
    average_power_w, peak_power_w : P_ave and P_peak (W), eq. (15).
    receiver_offsets, eavesdropper_offsets : ``(K,)``, ``(J,)`` scaled worst-case distance offsets over the
        nodes' uncertainty disks (``+r_k``, ``-r_j``; :func:`uav_secrecy.gains.sq_distance_offset`), or None
        when every position is known (the paper's model). The objective is then the worst case per slot.
    propulsion, slot_s, energy_budget_j : the rotary-wing power model, the slot length (s) and the propulsion-energy
        budget (J; None: no budget), :mod:`uav_secrecy.propulsion`.
    receiver_weights, eavesdropper_weights : ``(N, K)``, ``(N, J)`` factors on every slot's gains, or None (1): the
        interference of a cooperative jammer, ``1 / (1 + (1 - c) eta_k)`` and ``1 / (1 + eta_j)``
        (:mod:`uav_secrecy.jamming`).
    keep_out : ``(centres (N, 3), radius)``: keep every slot at least ``radius`` from its centre (another UAV), or None.

    The constraints are :attr:`table` (:mod:`uav_secrecy.motion`), which every back end derives its form from.
    """

    receivers: np.ndarray
    eavesdroppers: np.ndarray
    channel: ChannelModel
    mode: str
    start: np.ndarray
    end: np.ndarray
    num_slots: int
    max_step: float
    max_climb: float
    max_descent: float
    z_min: float
    z_max: float
    average_power_w: float
    peak_power_w: float
    fixed_altitude: float | None = None
    receiver_offsets: np.ndarray | None = None
    eavesdropper_offsets: np.ndarray | None = None
    final_at_end: bool = False
    propulsion: PropulsionModel | None = None
    slot_s: float = 1.0
    energy_budget_j: float | None = None
    receiver_weights: np.ndarray | None = None
    eavesdropper_weights: np.ndarray | None = None
    keep_out: tuple[np.ndarray, float] | None = None

    @property
    def robust(self) -> bool:
        """Whether the objective is the worst case over uncertainty disks."""
        return self.receiver_offsets is not None or self.eavesdropper_offsets is not None

    def nominal(self) -> "TrajectoryProblem":
        """The same problem at the estimated node positions (no uncertainty)."""
        return dataclasses.replace(self, receiver_offsets=None, eavesdropper_offsets=None)

    def node_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """``(K, 3)`` and ``(J, 3)`` rows ``(x, y, offset)`` for the compiled kernels (offset 0 when exact)."""
        out = []
        for nodes, off in ((self.receivers, self.receiver_offsets), (self.eavesdroppers, self.eavesdropper_offsets)):
            nodes = np.asarray(nodes, dtype=float).reshape(-1, 2)
            col = np.zeros(nodes.shape[0]) if off is None else np.asarray(off, dtype=float)
            out.append(np.ascontiguousarray(np.column_stack([nodes, col])))
        return out[0], out[1]

    @classmethod
    def from_scenario(cls, scenario: Scenario, mode: str | None = None,
                      fixed_altitude_m: float | None = None) -> "TrajectoryProblem":
        if scenario.mission is None:
            raise ScenarioError("mission", "the scenario has no [mission] table; add one to plan a mobile flight")
        m = scenario.mission
        L = LENGTH_UNIT_M
        return cls(
            receivers=scenario.nodes.receivers / L,
            eavesdroppers=scenario.nodes.eavesdroppers / L,
            channel=scenario.channel.gain_model().rescaled(L),
            mode=scenario.nodes.eavesdropper_mode if mode is None else mode,
            start=np.asarray(m.start_m, dtype=float) / L,
            end=np.asarray(m.end_m, dtype=float) / L,
            num_slots=m.num_slots,
            max_step=m.max_step_m / L,
            max_climb=m.max_climb_step_m / L,
            max_descent=m.max_descent_step_m / L,
            z_min=scenario.uav.altitude_min_m / L,
            z_max=scenario.uav.altitude_max_m / L,
            average_power_w=m.average_power_w,
            peak_power_w=m.peak_power_w,
            fixed_altitude=None if fixed_altitude_m is None else fixed_altitude_m / L,
            receiver_offsets=None if (o := receiver_offsets(scenario)) is None else o / L,
            eavesdropper_offsets=None if (o := eavesdropper_offsets(scenario)) is None else o / L,
            final_at_end=m.final_waypoint_at_end, propulsion=scenario.uav.propulsion, slot_s=m.slot_s,
            energy_budget_j=m.energy_budget_j,
        )

    # -- the model ------------------------------------------------------------ #
    def gains(self, trajectory: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(a, b)`` per slot: legitimate gain sum_k g_bk and eavesdropping gain (max or sum), 1/W; the worst
        case over the uncertainty disks when the problem has offsets."""
        gr = self.channel.gain(trajectory, self.receivers, self.receiver_offsets)
        a = (gr if self.receiver_weights is None else gr * self.receiver_weights).sum(axis=-1)
        if self.eavesdroppers.shape[0] == 0:
            return a, np.zeros_like(a)
        g = self.channel.gain(trajectory, self.eavesdroppers, self.eavesdropper_offsets)
        if self.eavesdropper_weights is not None:
            g = g * self.eavesdropper_weights
        b = g.max(axis=-1) if self.mode == "non-colluding" else g.sum(axis=-1)
        return a, b

    def slot_rates(self, trajectory: np.ndarray, power_w: np.ndarray) -> np.ndarray:
        """Per-slot secrecy rate with ``[.]^+`` (bps/Hz)."""
        a, b = self.gains(trajectory)
        return secrecy_rate_from_gains(a, b, power_w, clip=True)

    def objective(self, trajectory: np.ndarray, power_w: np.ndarray) -> float:
        """Average secrecy rate (P2-i objective), bps/Hz."""
        return float(np.mean(self.slot_rates(trajectory, power_w)))

    @functools.cached_property
    def path_loss_negative_curvature(self) -> float:
        """:meth:`~uav_secrecy.channels.ChannelModel.path_loss_negative_curvature` over this mission's region
        (every altitude of the window, every horizontal position the UAV can reach): 0 when the path loss is
        convex there, as the SCA back ends need."""
        nodes = np.vstack([self.receivers, self.eavesdroppers])
        reach = 0.5 * self.num_moves * self.max_step
        centre = 0.5 * (np.asarray(self.start[:2]) + np.asarray(self.end[:2]))
        h_max = float(np.max(np.hypot(*(nodes - centre).T))) + reach + self.max_step
        return float(self.channel.path_loss_negative_curvature(self.z_min, self.z_max, h_max))

    # -- constraints -------------------------------------------------------- #
    @functools.cached_property
    def table(self) -> MotionTable:
        """The motion constraints (eqs. (13)-(14), the 2D scheme's altitude, the endpoint form, the energy budget) as
        one table (:mod:`uav_secrecy.motion`), in scaled units (violations in m and J)."""
        free = self.num_slots - (1 if self.final_at_end else 0)
        rows = [speed_row(self.max_step), climb_row(self.max_climb), descent_row(self.max_descent),
                *altitude_rows(self.z_min, self.z_max)]
        if self.fixed_altitude is not None:
            rows.append(fixed_altitude_row(self.fixed_altitude, free))
        if self.final_at_end:
            rows.append(endpoint_row(self.end))
        if self.energy_budget_j is not None:
            rows.append(EnergyBudget("energy_j", model=self.propulsion or PropulsionModel(), slot_s=self.slot_s,
                                     budget_j=float(self.energy_budget_j), unit_m=LENGTH_UNIT_M))
        if self.keep_out is not None and self.keep_out[1] > 0.0:
            rows.append(SlotKeepOut("separation_m", centres=np.asarray(self.keep_out[0], dtype=float),
                                    radius=float(self.keep_out[1])))
        return MotionTable(np.asarray(self.start, dtype=float), np.asarray(self.end, dtype=float), self.num_slots,
                           tuple(rows), at_end=self.final_at_end, scale=LENGTH_UNIT_M)

    @property
    def free_slots(self) -> int:
        """Slots whose position is a variable: N, or N - 1 in the endpoint form."""
        return self.num_slots - (1 if self.final_at_end else 0)

    @property
    def num_moves(self) -> int:
        """Moves of the flight: N + 1 (eq. (5)) or N (endpoint form)."""
        return self.free_slots + 1

    def complete(self, free: np.ndarray) -> np.ndarray:
        """``(N, 3)`` slot positions from the ``(free_slots, 3)`` free ones (the end appended in the endpoint form)."""
        return self.table.complete(free)

    def with_endpoints(self, trajectory: np.ndarray) -> np.ndarray:
        """The flown path: q[0], the slots and (eq. (5)'s form) q[N+1]."""
        return self.table.flown(trajectory)

    def energy_j(self, trajectory: np.ndarray) -> float | None:
        """Propulsion energy (J) of the flight over ``trajectory`` (None without a propulsion model)."""
        if self.propulsion is None:
            return None
        moves = np.diff(self.with_endpoints(np.asarray(trajectory, dtype=float)), axis=0) * LENGTH_UNIT_M
        return float(np.sum(self.propulsion.move_energy_j(moves, self.slot_s)))

    def violations(self, trajectory: np.ndarray, power_w: np.ndarray | None = None) -> dict[str, float]:
        """Largest violation of each constraint (eqs. (13)-(15), :attr:`table`), in metres / J / watts; <= 0 means
        satisfied."""
        out = self.table.violations(np.asarray(trajectory, dtype=float))
        if power_w is not None:
            out.update(power_violations(power_w, self.peak_power_w, self.average_power_w))
        return out

    def is_feasible(self, trajectory: np.ndarray, power_w: np.ndarray | None = None, tol_m: float = 1e-6,
                    tol_w: float = 1e-9, rel_j: float = 1e-9) -> bool:
        """All constraints hold to ``tol_m`` metres (trajectory), ``tol_w`` watts (power) and ``rel_j`` of the energy
        budget."""
        v = self.violations(trajectory, power_w)
        tol = {"w": tol_w, "m": tol_m, "j": rel_j * (self.energy_budget_j or 0.0)}
        return all(val <= tol[key.rsplit("_", 1)[-1]] for key, val in v.items())

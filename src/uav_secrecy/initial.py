"""Mission feasibility and the fly-hover-fly initial trajectory (Remark 1).

With q[0] and q[N+1] fixed and ``N = T / t_s`` slots, the UAV makes ``M = N + 1`` moves (``M = N`` in the endpoint
form, ``mission.final_waypoint_at_end``, where the last slot is the end point), each of at most
``V = V~ t_s`` horizontally (eq. (13)) and ``V_up`` / ``V_down`` vertically (eq. (14)). A mission is
feasible iff ``M V >= ||q[N+1] - q[0]||``, the altitude change fits in ``M`` climbs or
descents and, with an energy budget, the least propulsion energy of the flight (:func:`least_energy_j`) is within
it. :func:`check_feasibility` raises :class:`MissionInfeasibleError` otherwise, naming the
shortest feasible duration or the least energy.

Example
-------
>>> from uav_secrecy import load_scenario
>>> shortest_feasible_duration(load_scenario("paper"))
40.5
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .propulsion import PropulsionModel
from .scenario import Scenario, ScenarioError
from .static import optimal_altitude
from .trajectory import LENGTH_UNIT_M, TrajectoryProblem
from .trajectory.feasibility import least_energy, restore_feasibility, straight_line

__all__ = [
    "MissionInfeasibleError",
    "check_feasibility",
    "fly_hover_fly",
    "hover_candidates",
    "hover_point",
    "least_energy_j",
    "restore_feasibility",
    "shortest_feasible_duration",
    "straight_line",
]

_REL_TOL = 1e-9


class MissionInfeasibleError(ScenarioError):
    """The flight constraints cannot connect the start and end within the mission duration
    (or the 2D scheme's fixed altitude cannot be used). One-line message naming the fix."""

    def __init__(self, message: str, key: str | None = "mission.duration_s"):
        super().__init__(key, message)


# --------------------------------------------------------------------------- #
# Feasibility
# --------------------------------------------------------------------------- #
def _moves_needed(distance: float, step: float) -> float:
    """Smallest number of moves of at most ``step`` covering ``distance`` (``inf`` if impossible)."""
    if distance <= 0:
        return 0
    if step <= 0:
        return math.inf
    return max(0, math.ceil(distance / step * (1.0 - _REL_TOL)))


def _mission_data(target: Scenario | TrajectoryProblem, fixed_altitude_m: float | None):
    """(start_m, end_m, N, V, Vup, Vdown, zmin, zmax, fixed_m, slot_s or None, endpoint form) in metres."""
    if isinstance(target, TrajectoryProblem):
        L = LENGTH_UNIT_M
        fixed = target.fixed_altitude * L if target.fixed_altitude is not None else fixed_altitude_m
        return (target.start * L, target.end * L, target.num_slots, target.max_step * L, target.max_climb * L,
                target.max_descent * L, target.z_min * L, target.z_max * L, fixed, None, target.final_at_end)
    if not isinstance(target, Scenario):
        raise TypeError(f"expected a Scenario or TrajectoryProblem, got {type(target).__name__}")
    if target.mission is None:
        raise ScenarioError("mission", "the scenario has no [mission] table; add one to plan a mobile flight")
    m = target.mission
    return (np.asarray(m.start_m, float), np.asarray(m.end_m, float), m.num_slots, m.max_step_m,
            m.max_climb_step_m, m.max_descent_step_m, target.uav.altitude_min_m, target.uav.altitude_max_m,
            fixed_altitude_m, m.slot_s, m.final_waypoint_at_end)


def _check_fixed_altitude(start, end, vup, vdown, zmin, zmax, fixed) -> None:
    if fixed is None:
        return
    if not (isinstance(fixed, (int, float, np.floating)) and math.isfinite(float(fixed))):
        raise MissionInfeasibleError(f"expected a finite altitude in m, got {fixed!r:.40}", key="fixed_altitude_m")
    fixed = float(fixed)
    tol = 1e-9 * max(1.0, abs(fixed))
    if not (zmin - tol <= fixed <= zmax + tol):
        raise MissionInfeasibleError(
            f"{fixed:g} m is outside [uav.altitude_min_m, uav.altitude_max_m] = [{zmin:g}, {zmax:g}] m; "
            "choose a fixed altitude inside the altitude window", key="fixed_altitude_m")
    for label, z_from, z_to in (("from the start altitude", start[2], fixed), ("to the end altitude", fixed, end[2])):
        dz = z_to - z_from
        limit = vup if dz > 0 else vdown
        if abs(dz) > limit + tol:
            kind = "climb" if dz > 0 else "descent"
            raise MissionInfeasibleError(
                f"{fixed:g} m cannot be reached {label} in one slot (|dz| = {abs(dz):g} m > max {kind} per slot "
                f"{limit:g} m); use a fixed altitude within reach of both {start[2]:g} m and {end[2]:g} m",
                key="fixed_altitude_m")


def _min_slots(start, end, v, vup, vdown, fixed, at_end) -> tuple[float, str]:
    """Smallest N (>= 1) for which the mission is feasible (N + 1 moves, or N in the endpoint form), and which limit
    binds."""
    horiz = float(np.hypot(end[0] - start[0], end[1] - start[1]))
    need_h = _moves_needed(horiz, v)
    if fixed is not None:
        need_v = 0  # checked separately: one slot up/down to the fixed altitude
    else:
        dz = float(end[2] - start[2])
        need_v = _moves_needed(dz, vup) if dz > 0 else _moves_needed(-dz, vdown)
    if at_end:
        return max(need_h, need_v, 1), ("horizontal" if need_h >= need_v else "vertical")
    moves = max(need_h, need_v, 2)  # at least one slot -> two moves
    return moves - 1, ("horizontal" if need_h >= need_v else "vertical")


def shortest_feasible_duration(scenario: Scenario, fixed_altitude_m: float | None = None) -> float:
    """Shortest mission duration (a multiple of ``mission.slot_s``, s) for which the flight constraints
    can connect ``mission.start_m`` to ``mission.end_m``.

    Raises :class:`MissionInfeasibleError` if no duration works (e.g. a climb is needed but
    ``max_climb_mps = 0``) or the fixed altitude of the 2D scheme is unusable.
    """
    start, end, _, v, vup, vdown, zmin, zmax, fixed, slot, at_end = _mission_data(scenario, fixed_altitude_m)
    _check_fixed_altitude(start, end, vup, vdown, zmin, zmax, fixed)
    n_min, _ = _min_slots(start, end, v, vup, vdown, fixed, at_end)
    if not math.isfinite(n_min):
        dz = end[2] - start[2]
        key = "mission.max_climb_mps" if dz > 0 else "mission.max_descent_mps"
        raise MissionInfeasibleError(f"is 0 but the mission needs a {abs(dz):g} m altitude change; "
                                     "give a positive speed", key=key)
    return float(round(n_min * slot, 12))


def least_energy_j(target: Scenario | TrajectoryProblem, *, fixed_altitude_m: float | None = None) -> float:
    """Least propulsion energy (J) of any flight of the mission in its duration (the default rotary-wing model when the
    scenario has none): :func:`uav_secrecy.trajectory.feasibility.least_energy`, i.e. equal moves at the least-power
    speed allowed (:func:`uav_secrecy.propulsion.least_energy_moves`) climbing only the required height (the 2D
    scheme: to ``fixed_altitude_m`` and back). The mission must be feasible otherwise (:func:`check_feasibility`)."""
    problem = target if isinstance(target, TrajectoryProblem) else \
        TrajectoryProblem.from_scenario(target, fixed_altitude_m=fixed_altitude_m)
    if problem.propulsion is None:
        problem = dataclasses.replace(problem, propulsion=PropulsionModel())
    if problem.energy_budget_j is None:
        problem = dataclasses.replace(problem, energy_budget_j=math.inf)   # the table's energy row: its least plan
    return float(problem.energy_j(least_energy(problem)))


def check_feasibility(target: Scenario | TrajectoryProblem, *, fixed_altitude_m: float | None = None) -> None:
    """Raise :class:`MissionInfeasibleError` (key ``mission.duration_s``) if no trajectory satisfies
    eqs. (13)-(14) for the mission's duration, naming the shortest feasible duration; also checks the
    fixed altitude of the 2D scheme (``fixed_altitude_m`` or ``problem.fixed_altitude``) and the energy budget (key
    ``mission.energy_budget_j``, naming the least energy, :func:`least_energy_j`).

    Parameters
    ----------
    target : Scenario (with a mission) or TrajectoryProblem (then durations are given in slots).
    fixed_altitude_m : altitude of the 2D scheme (m), or None for free altitude.
    """
    start, end, n, v, vup, vdown, zmin, zmax, fixed, slot, at_end = _mission_data(target, fixed_altitude_m)
    _check_fixed_altitude(start, end, vup, vdown, zmin, zmax, fixed)
    n_min, binding = _min_slots(start, end, v, vup, vdown, fixed, at_end)
    if n >= n_min:
        _check_budget(target, fixed_altitude_m, slot)
        return
    moves = n if at_end else n + 1
    if not math.isfinite(n_min):
        dz = end[2] - start[2]
        key = "mission.max_climb_mps" if dz > 0 else "mission.max_descent_mps"
        raise MissionInfeasibleError(f"is 0 but the mission needs a {abs(dz):g} m altitude change; "
                                     "give a positive speed", key=key)
    if binding == "horizontal":
        dist = float(np.hypot(end[0] - start[0], end[1] - start[1]))
        what = f"{moves} moves of {v:g} m cover {moves * v:.1f} m < {dist:.1f} m"
    else:
        dz = float(end[2] - start[2])
        step = vup if dz > 0 else vdown
        kind = "climbs" if dz > 0 else "descents"
        what = f"{moves} {kind} of {step:g} m cover {moves * step:.1f} m < {abs(dz):.1f} m"
    if slot is None:
        raise MissionInfeasibleError(f"{n} slots are too short: {what}; at least {int(n_min)} slots are needed")
    duration = n * slot
    shortest = n_min * slot
    raise MissionInfeasibleError(f"{duration:g} s is too short: {what}; the shortest feasible duration at "
                                 f"{slot:g} s slots is {shortest:g} s")


def _check_budget(target: Scenario | TrajectoryProblem, fixed_altitude_m: float | None, slot: float | None) -> None:
    """The energy budget's part of :func:`check_feasibility` (a feasible flight otherwise)."""
    budget = target.energy_budget_j if isinstance(target, TrajectoryProblem) else target.mission.energy_budget_j
    if budget is None:
        return
    least = least_energy_j(target, fixed_altitude_m=fixed_altitude_m)
    if least > budget * (1.0 + 1e-12):
        need = math.ceil(least * 100.0) / 100.0
        within = f"in {target.mission.duration_s:g} s" if slot is not None else f"in {target.num_slots} slots"
        raise MissionInfeasibleError(f"{budget:g} J is below the least propulsion energy of the flight {within}, "
                                     f"{need:.2f} J; raise the budget to at least {need:.2f} J",
                                     key="mission.energy_budget_j")


# --------------------------------------------------------------------------- #
# Fly-hover-fly
# --------------------------------------------------------------------------- #
def hover_candidates(scenario: Scenario, mode: str | None = None, *, count: int = 4, spacing_m: float = 20.0,
                     separation_m: float = 60.0) -> list[np.ndarray]:
    """Hover points for a multi-start: the best local maxima of the quasi-stationary rate map.

    The optimal secrecy rate at the optimal altitude (P1-i.2 at the average power ``P_ave``,
    :func:`uav_secrecy.static.optimal_altitude`) is evaluated on a ``spacing_m`` grid over the nodes and the
    mission end points padded by 150 m; its interior local maxima (8-neighbourhood) with a positive rate, best first and
    at least ``separation_m`` apart, are returned (at most ``count``, horizontal positions in m). A hover point
    near a peak of the quasi-stationary rate is where a long mission wants to spend its time.
    """
    m = scenario.mission
    if m is None:
        raise ScenarioError("mission", "the scenario has no [mission] table; add one to plan a mobile flight")
    pts = np.vstack([scenario.nodes.receivers, scenario.nodes.eavesdroppers, [m.start_m[:2], m.end_m[:2]]])
    lo, hi = pts.min(axis=0) - 150.0, pts.max(axis=0) + 150.0
    xs = np.arange(lo[0], hi[0] + spacing_m, spacing_m)
    ys = np.arange(lo[1], hi[1] + spacing_m, spacing_m)
    grid = np.stack(np.meshgrid(xs, ys, indexing="xy"), axis=-1)
    _, rate = optimal_altitude(scenario, grid, m.average_power_w, mode)
    pad = np.pad(rate, 1, constant_values=np.inf)   # interior peaks only (a border cell is a slope, not a peak)
    neighbours = np.max([pad[1 + dy:1 + dy + rate.shape[0], 1 + dx:1 + dx + rate.shape[1]]
                         for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dx or dy], axis=0)
    peaks = np.argwhere((rate >= neighbours) & (rate > 0))
    order = np.argsort(-rate[peaks[:, 0], peaks[:, 1]], kind="stable")
    out: list[np.ndarray] = []
    for i in order:
        p = grid[peaks[i, 0], peaks[i, 1]]
        if all(float(np.hypot(*(p - q))) > separation_m for q in out):
            out.append(p.copy())
        if len(out) >= count:
            break
    return out


def hover_point(receivers: np.ndarray) -> np.ndarray:
    """The GR nearest the GRs' centroid (Remark 1's "most central" GR); ties -> lowest index."""
    receivers = np.asarray(receivers, dtype=float).reshape(-1, 2)
    centroid = receivers.mean(axis=0)
    return receivers[int(np.argmin(np.linalg.norm(receivers - centroid, axis=1)))].copy()


def _project_disc(h: np.ndarray, c: np.ndarray, r: float) -> np.ndarray:
    d = h - c
    dist = float(np.hypot(*d))
    if dist <= r:
        return h.copy()
    return c + d * (r / dist)


def _in_disc(p: np.ndarray, c: np.ndarray, r: float, tol: float) -> bool:
    return float(np.hypot(*(p - c))) <= r + tol


def _nearest_in_lens(h, c1, r1, c2, r2, tol) -> np.ndarray | None:
    """Nearest point of disc(c1, r1) ∩ disc(c2, r2) to ``h`` (None if empty)."""
    d = float(np.hypot(*(c2 - c1)))
    if d > r1 + r2 + tol:
        return None
    p1 = _project_disc(h, c1, r1)
    if _in_disc(p1, c2, r2, tol):
        return p1
    p2 = _project_disc(h, c2, r2)
    if _in_disc(p2, c1, r1, tol):
        return p2
    # both constraints active: one of the circles' intersection points
    if d <= 0:
        return None
    x = (d * d + r1 * r1 - r2 * r2) / (2 * d)
    y = math.sqrt(max(r1 * r1 - x * x, 0.0))
    u = (c2 - c1) / d
    perp = np.array([-u[1], u[0]])
    cands = [c1 + x * u + y * perp, c1 + x * u - y * perp]
    return min(cands, key=lambda p: float(np.hypot(*(p - h))))


def _leg(origin: np.ndarray, target: np.ndarray, steps: np.ndarray, v: float) -> np.ndarray:
    """Points ``origin + min(i V, |target-origin|) u`` for the given counts ``i``."""
    delta = target - origin
    dist = float(np.hypot(*delta))
    if dist == 0:
        return np.repeat(origin[None, :], len(steps), axis=0)
    frac = np.minimum(steps * v, dist) / dist
    return origin[None, :] + frac[:, None] * delta[None, :]


def _turn_point(s: np.ndarray, e: np.ndarray, h: np.ndarray, moves: int, v: float) -> np.ndarray:
    """Reachable point nearest ``h``: best over splits a + b = moves of disc(s, aV) ∩ disc(e, bV)."""
    if float(np.hypot(*(h - s))) + float(np.hypot(*(e - h))) <= moves * v * (1 - _REL_TOL):
        return h.copy()
    tol = 1e-12 * max(1.0, moves * v)
    best, best_dist = None, math.inf
    for a in range(moves + 1):
        p = _nearest_in_lens(h, s, a * v, e, (moves - a) * v, tol)
        if p is None:
            continue
        dist = float(np.hypot(*(p - h)))
        if dist < best_dist - 1e-12:
            best, best_dist = p, dist
    if best is None:  # infeasible mission; the straight segment is the best effort
        return s + (e - s) * 0.5
    return best


def fly_hover_fly(problem: TrajectoryProblem, hover: np.ndarray | None = None) -> np.ndarray:
    """Fly-hover-fly trajectory of Remark 1, ``(N, 3)`` scaled positions for slots 1..N.

    Horizontal: fly straight at maximum speed from q[0] toward the hover point (above the GR nearest
    the GRs' centroid, or ``hover``, a horizontal point in scaled units, e.g. for multi-start), hover,
    then fly straight at maximum speed to q[N+1]. If the hover point cannot
    be reached, the UAV turns at the reachable point nearest to it. Vertical: climb/descend at maximum
    speed to the end altitude and stay there; the 2D scheme (``problem.fixed_altitude``) flies at the
    fixed altitude in every slot.
    """
    moves = problem.num_moves
    n = moves - 1                      # free slots: the endpoint form's last slot is the end point
    v = problem.max_step
    s = np.asarray(problem.start[:2], dtype=float)
    e = np.asarray(problem.end[:2], dtype=float)
    h = hover_point(problem.receivers) if hover is None else np.asarray(hover, dtype=float).reshape(2)
    t = _turn_point(s, e, h, moves, v)
    # q[i] for i = 0..N+1: first leg from s to t, last leg (backwards from e) to t, hover in between.
    idx = np.arange(moves + 1, dtype=float)
    first = _leg(s, t, idx, v)
    last = _leg(e, t, moves - idx, v)
    d_first = np.minimum(idx * v, float(np.hypot(*(t - s))))
    reached = d_first >= float(np.hypot(*(t - s))) * (1 - 1e-15)
    full_q = np.where(reached[:, None], last, first)
    # where the first leg has reached t, `last` is t until the return leg starts (or on the return leg)
    q = full_q[1:moves]

    if problem.fixed_altitude is not None:
        z = np.full(n, float(problem.fixed_altitude))
    else:
        z0, z1 = float(problem.start[2]), float(problem.end[2])
        dz = z1 - z0
        rate = problem.max_climb if dz > 0 else problem.max_descent
        i = np.arange(1, n + 1, dtype=float)
        z = z0 + np.sign(dz) * np.minimum(i * rate, abs(dz)) if dz != 0 else np.full(n, z0)
        z = np.clip(z, problem.z_min, problem.z_max)
    return problem.complete(np.column_stack([q, z]))

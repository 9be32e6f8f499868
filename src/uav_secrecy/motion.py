"""The motion constraints as one table: what each row is, which slots it couples, its value and derivatives.

Every back end derives its form of the constraints from a :class:`MotionTable` (built by
:attr:`uav_secrecy.problem.TrajectoryProblem.table`): the feasibility check and repair, the fast back end's row
layout, the CVXPY reference, the certificate's projection and reachable sets. A back end that cannot take a row
says so in one line (:meth:`MotionTable.require`), it never drops one.

The flight
----------
Positions are rows ``(x, y, z)`` (any length unit; the solvers use scaled units). The *flown path* is the start,
the N slot positions and, in eq. (5)'s form, the end: ``N + 1`` moves. In the endpoint form (other papers'
discretisation, ``at_end``) the last slot position is the end point itself and the path has ``N`` moves. Either
way the solvers' variables are the *free* slots (``N``, or ``N - 1`` in the endpoint form) between the fixed start
and end, so every back end works on the path ``start, free slots, end``.

Row forms
---------
A row family has one *form*, which is what the back ends implement (``FORMS``):

``move-norm``    ``||(P_i - P_{i-1})[coords]|| <= limit`` for every move ``i`` (couples slots ``i - 1``, ``i``)
``move-linear``  ``coef . (P_i - P_{i-1}) <= limit`` for every move
``slot-linear``  ``coef . P_n <= limit`` for every slot ``n``
``slot-fixed``   ``P_n[coords] = values`` for the free slots (``which="free"``) or the last slot (``"last"``)
``move-sum``     ``sum_i cost(P_i - P_{i-1}) <= limit`` (couples every slot), with a convex SCA upper bound
``slot-keep-out`` ``||P_n - c_n|| >= radius`` for every slot (a ball around a point per slot: another UAV's
                 position); not convex, so SCA back ends keep its inner half-space at the current point

The paper's rows are :func:`speed_row` (eq. (13)), :func:`climb_row`, :func:`descent_row`,
:func:`altitude_rows` (eq. (14)), :func:`fixed_altitude_row` (the 2D scheme), :func:`endpoint_row` (the endpoint
form) and :class:`EnergyBudget` (the propulsion-energy budget). A new row family of an existing form (e.g. a
second UAV's speed limit) is one more row; a new form needs each back end's translation (its capability check
names the back ends that lack it).

Example
-------
>>> from uav_secrecy import load_scenario
>>> from uav_secrecy.problem import TrajectoryProblem
>>> table = TrajectoryProblem.from_scenario(load_scenario("paper")).table
>>> [row.key for row in table.rows], table.num_moves
(['speed_m', 'climb_m', 'descent_m', 'altitude_min_m', 'altitude_max_m'], 101)
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from .propulsion import PropulsionModel, least_energy_moves, surrogate_move_energy_j
from .validation import ScenarioError

__all__ = ["FORMS", "EnergyBudget", "MotionTable", "MoveLinear", "MoveNorm", "Row", "SlotFixed", "SlotKeepOut",
           "SlotLinear", "altitude_rows", "climb_row", "descent_row", "endpoint_row", "fixed_altitude_row", "speed_row"]

FORMS = ("move-norm", "move-linear", "slot-linear", "slot-fixed", "move-sum", "slot-keep-out")
_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True, eq=False)
class Row:
    """A family of constraint rows ``g(path) <= 0``; ``key`` names its largest violation (in ``unit``, the path's
    length unit times ``scale``: metres from scaled units)."""

    key: str
    form: ClassVar[str] = ""
    unit: ClassVar[str] = "m"

    def residuals(self, moves: np.ndarray, slots: np.ndarray) -> np.ndarray:
        """Per-row values (``<= 0`` satisfied) from the flown moves ``(M, 3)`` and the slot positions ``(N, 3)``."""
        raise NotImplementedError


@dataclass(frozen=True, eq=False)
class MoveNorm(Row):
    """``||Delta_i[coords]|| <= limit`` for every move (eq. (13) with ``coords = (0, 1)``)."""

    limit: float = 0.0
    coords: tuple[int, ...] = (0, 1)
    form: ClassVar[str] = "move-norm"

    def residuals(self, moves, slots):
        c = self.coords
        if len(c) == 2:
            return np.hypot(moves[:, c[0]], moves[:, c[1]]) - self.limit
        return np.sqrt(np.sum(np.square(moves[:, list(c)]), axis=1)) - self.limit


@dataclass(frozen=True, eq=False)
class MoveLinear(Row):
    """``coef . Delta_i <= limit`` for every move (the climb and descent limits of eq. (14))."""

    coef: np.ndarray = field(default_factory=lambda: _Z.copy())
    limit: float = 0.0
    form: ClassVar[str] = "move-linear"

    def residuals(self, moves, slots):
        return moves @ self.coef - self.limit


@dataclass(frozen=True, eq=False)
class SlotLinear(Row):
    """``coef . P_n <= limit`` for every slot (the altitude window of eq. (14))."""

    coef: np.ndarray = field(default_factory=lambda: _Z.copy())
    limit: float = 0.0
    form: ClassVar[str] = "slot-linear"

    def residuals(self, moves, slots):
        return slots @ self.coef - self.limit


@dataclass(frozen=True, eq=False)
class SlotFixed(Row):
    """``P_n[coords] = values`` on the free slots (``which="free"``: the 2D scheme's altitude) or on the last slot
    (``"last"``: the endpoint form); the residual is ``|P_n[coords] - values|``. Back ends remove these coordinates
    from their variables."""

    coords: tuple[int, ...] = (2,)
    values: tuple[float, ...] = (0.0,)
    which: str = "free"
    free_slots: int = 0
    form: ClassVar[str] = "slot-fixed"

    def residuals(self, moves, slots):
        sel = slots[:self.free_slots] if self.which == "free" else slots[-1:]
        return np.abs(sel[:, list(self.coords)] - np.asarray(self.values)[None, :]).ravel()


@dataclass(frozen=True, eq=False)
class EnergyBudget(Row):
    """``t sum_i P(|Delta q_i| / t, Delta z_i / t) <= budget_j``: the propulsion energy of the flight (J), coupling
    every slot (:mod:`uav_secrecy.propulsion`). Lengths are converted to metres by ``unit_m``.
    :meth:`surrogate` is the convex SCA upper bound tight at the current moves; :meth:`least_moves` the
    horizontal moves of least energy."""

    model: PropulsionModel = field(default_factory=PropulsionModel)
    slot_s: float = 1.0
    budget_j: float = np.inf
    unit_m: float = 1.0
    form: ClassVar[str] = "move-sum"
    unit: ClassVar[str] = "J"

    def energy_j(self, moves: np.ndarray) -> float:
        """The flight's propulsion energy (J)."""
        return float(np.sum(self.model.move_energy_j(moves * self.unit_m, self.slot_s)))

    def residuals(self, moves, slots):
        return np.array([self.energy_j(moves) - self.budget_j])

    def surrogate_j(self, moves: np.ndarray, current: np.ndarray) -> float:
        """The SCA upper bound of the energy at ``moves``, expanded at the ``current`` moves (J)."""
        return float(np.sum(surrogate_move_energy_j(self.model, moves * self.unit_m, current * self.unit_m,
                                                    self.slot_s)))

    def least_moves(self, displacement: np.ndarray, moves: int, max_step: float) -> np.ndarray:
        """``(moves, 2)`` horizontal moves of least energy covering ``displacement`` (path units)."""
        u = self.unit_m
        return least_energy_moves(self.model, np.asarray(displacement) * u, moves, self.slot_s, max_step * u) / u


@dataclass(frozen=True, eq=False)
class SlotKeepOut(Row):
    """``||P_n - centres[n]|| >= radius`` for every slot (the separation from another UAV at ``centres (N, 3)``).

    The set it allows is not convex: :meth:`halfspaces` is its inner approximation at the current slots, the
    half-space ``u_n . (P_n - c_n) >= radius`` with ``u_n`` the unit vector from ``c_n`` to the current ``P_n``
    (``||v|| >= u . v`` for a unit ``u``, so every point of it keeps the distance; the current point lies in it when
    it is feasible)."""

    centres: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    radius: float = 0.0
    form: ClassVar[str] = "slot-keep-out"

    def residuals(self, moves, slots):
        return self.radius - np.linalg.norm(slots - self.centres[:slots.shape[0]], axis=1)

    def halfspaces(self, current: np.ndarray, slack: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """``(A (n, 3), b (n,))`` with ``A P_n <= b`` the inner half-spaces at the ``current (n, 3)`` slots; with
        ``slack``, a slot that is (nearly) at the radius gets the half-space ``slack`` behind it (radius ``min(radius,
        distance - slack)``), so that the current point is strictly inside (an interior-point method's start)."""
        current = np.asarray(current, dtype=float)
        d = current - self.centres[:current.shape[0]]
        norm = np.linalg.norm(d, axis=1, keepdims=True)
        u = np.divide(d, norm, out=np.tile(np.array([0.0, 0.0, 1.0]), (d.shape[0], 1)), where=norm > 0)
        radius = np.minimum(self.radius, norm[:, 0] - slack) if slack > 0.0 else self.radius
        return -u, -(np.sum(u * self.centres[:current.shape[0]], axis=1) + radius)


def speed_row(limit: float) -> MoveNorm:
    """Eq. (13): ``||q_i - q_{i-1}|| <= V`` per move."""
    return MoveNorm("speed_m", limit=float(limit))


def climb_row(limit: float) -> MoveLinear:
    """Eq. (14): ``z_i - z_{i-1} <= V_up`` per move."""
    return MoveLinear("climb_m", coef=_Z.copy(), limit=float(limit))


def descent_row(limit: float) -> MoveLinear:
    """Eq. (14): ``z_{i-1} - z_i <= V_down`` per move."""
    return MoveLinear("descent_m", coef=-_Z, limit=float(limit))


def altitude_rows(z_min: float, z_max: float) -> tuple[SlotLinear, SlotLinear]:
    """Eq. (14): ``z_min <= z_n <= z_max`` per slot."""
    return (SlotLinear("altitude_min_m", coef=-_Z, limit=-float(z_min)),
            SlotLinear("altitude_max_m", coef=_Z.copy(), limit=float(z_max)))


def fixed_altitude_row(altitude: float, free_slots: int) -> SlotFixed:
    """The 2D scheme: ``z_n = altitude`` on the free slots."""
    return SlotFixed("fixed_altitude_m", coords=(2,), values=(float(altitude),), which="free", free_slots=free_slots)


def endpoint_row(end: np.ndarray) -> SlotFixed:
    """The endpoint form: the last slot position is the end point."""
    return SlotFixed("endpoint_m", coords=(0, 1, 2), values=tuple(float(v) for v in end), which="last")


@dataclass(frozen=True, eq=False)
class MotionTable:
    """The rows of one flight: start and end, N slots, the form (``at_end``) and the row families.

    ``scale`` converts the path's length unit to metres in :meth:`violations` (energies are in J).
    """

    start: np.ndarray
    end: np.ndarray
    num_slots: int
    rows: tuple[Row, ...]
    at_end: bool = False
    scale: float = 1.0

    # -- the flight ------------------------------------------------------------- #
    @property
    def free_slots(self) -> int:
        """Slots whose position is a variable: N, or N - 1 in the endpoint form."""
        return self.num_slots - (1 if self.at_end else 0)

    @property
    def num_moves(self) -> int:
        """Moves of the flown path: free slots + 1 (N + 1, or N in the endpoint form)."""
        return self.free_slots + 1

    def path(self, free: np.ndarray) -> np.ndarray:
        """``(free + 2, 3)``: start, the free slot positions, end -- the path every back end works on."""
        return np.vstack([self.start, np.asarray(free, dtype=float)[:, :3], self.end])

    def complete(self, free: np.ndarray) -> np.ndarray:
        """The ``(N, 3)`` slot positions from the free ones (the end appended in the endpoint form)."""
        free = np.asarray(free, dtype=float)
        return np.vstack([free, self.end[None, :]]) if self.at_end else free

    def flown(self, slots: np.ndarray) -> np.ndarray:
        """The flown path of the ``(N, 3)`` slot positions: start, slots and (eq. (5)'s form) the end."""
        parts = [self.start[None, :], np.asarray(slots, dtype=float)]
        return np.vstack(parts if self.at_end else parts + [self.end[None, :]])

    # -- rows ------------------------------------------------------------------- #
    def of(self, *forms: str) -> list[Row]:
        """The rows of the given forms, in table order."""
        return [row for row in self.rows if row.form in forms]

    def row(self, key: str) -> Row | None:
        """The row family named ``key`` (None if the table has none)."""
        return next((row for row in self.rows if row.key == key), None)

    @functools.cached_property
    def energy(self) -> EnergyBudget | None:
        """The energy budget row, if any."""
        return next((row for row in self.rows if isinstance(row, EnergyBudget)), None)

    def require(self, back_end: str, forms: tuple[str, ...], relaxed: tuple[str, ...] = ()) -> list[Row]:
        """The capability check: a one-line :class:`ScenarioError` if a row's form is neither taken (``forms``) nor
        explicitly relaxed by ``back_end`` (``relaxed``: forms it drops and reports as dropped); returns the
        relaxed rows."""
        for row in self.rows:
            if row.form not in forms and row.form not in relaxed:
                raise ScenarioError(row.key, f"the {back_end} cannot take a {row.form} row; use another back end or "
                                             "remove the constraint")
        return [row for row in self.rows if row.form in relaxed]

    def violations(self, slots: np.ndarray) -> dict[str, float]:
        """Largest violation of every row family (``<= 0`` means satisfied), in metres (``scale``) or J."""
        slots = np.asarray(slots, dtype=float)
        moves = np.diff(self.flown(slots), axis=0)
        out = {}
        for row in self.rows:
            r = row.residuals(moves, slots)
            worst = float(np.max(r)) if r.size else -np.inf
            out[row.key] = worst * (self.scale if row.unit == "m" else 1.0)
        return out

    # -- what the rows imply ------------------------------------------------------ #
    def axis_limits(self, coord: int = 2) -> tuple[float, float, float, float, float | None]:
        """``(up, down, low, high, fixed)`` of one coordinate from its single-coordinate rows: the largest move up and
        down per slot (``move-linear`` rows ``+-e_c``), the window (``slot-linear`` rows) and the fixed value of the
        free slots (``slot-fixed``, or None). Unbounded directions are ``inf``."""
        cache = self.__dict__.setdefault("_axis_cache", {})   # the rows do not change: read them once per coordinate
        if coord not in cache:
            cache[coord] = self._axis_limits(coord)
        return cache[coord]

    def _axis_limits(self, coord: int) -> tuple[float, float, float, float, float | None]:
        up = down = high = np.inf
        low = -np.inf
        fixed = None
        for row in self.rows:
            if isinstance(row, (MoveLinear, SlotLinear)) and np.count_nonzero(row.coef) == 1 and row.coef[coord]:
                a = float(row.coef[coord])
                if isinstance(row, MoveLinear):
                    up, down = (min(up, row.limit / a), down) if a > 0 else (up, min(down, row.limit / -a))
                else:
                    high, low = (min(high, row.limit / a), low) if a > 0 else (high, max(low, row.limit / a))
            elif isinstance(row, SlotFixed) and row.which == "free" and coord in row.coords:
                fixed = float(row.values[row.coords.index(coord)])
        return up, down, low, high, fixed

    @property
    def max_step(self) -> float:
        """The horizontal speed limit per move (the ``move-norm`` row on ``(x, y)``; ``inf`` without one)."""
        limits = [row.limit for row in self.of("move-norm") if tuple(row.coords) == (0, 1)]
        return min(limits) if limits else np.inf

    def altitude_intervals(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact reachable altitude interval ``[lo_n, hi_n]`` of every free slot (``n = 1..``): from the start in
        ``n`` moves, to the end in the remaining ones, inside the window (the fixed value when fixed)."""
        nf = self.free_slots
        up, down, low, high, fixed = self.axis_limits(2)
        if fixed is not None:
            z = np.full(nf, fixed)
            return z, z.copy()
        n = np.arange(1, nf + 1, dtype=float)
        rest = self.num_moves - n
        z0, z1 = float(self.start[2]), float(self.end[2])
        with np.errstate(invalid="ignore"):
            lo = np.maximum.reduce([np.full(nf, low), z0 - n * down, z1 - rest * up])
            hi = np.minimum.reduce([np.full(nf, high), z0 + n * up, z1 + rest * down])
        return lo, hi

    def straight_line(self) -> np.ndarray:
        """Constant-velocity straight flight over the free slots (the fixed altitude kept): the largest uniform
        slack of the speed rows, feasible whenever the flight is."""
        nf = self.free_slots
        frac = np.arange(1, nf + 1, dtype=float) / self.num_moves
        free = self.start[None, :] + frac[:, None] * (self.end - self.start)[None, :]
        fixed = self.axis_limits(2)[4]
        if fixed is not None:
            free[:, 2] = fixed
        return free

    def least_energy(self) -> np.ndarray:
        """Free slot positions of least propulsion energy (:meth:`EnergyBudget.least_moves` horizontally; the
        straight line's altitudes, which climb exactly the required height), or the straight line without an
        energy row."""
        free = self.straight_line()
        energy = self.energy
        if energy is None or self.free_slots == 0:
            return free
        moves = energy.least_moves(self.end[:2] - self.start[:2], self.num_moves, self.max_step)
        free[:, :2] = self.start[None, :2] + np.cumsum(moves, axis=0)[:-1]
        return free

"""Coarse-to-fine dual dynamic programme at a fixed multiplier (``dual_dp``).

One refinement *level* (:class:`Level`) is a box window per slot with an ``active`` mask. At each level:
rewards (upper bounds of ``phi_nu`` per box), the one-step box DP (forward and backward passes), optionally
the chain relaxation (:class:`ChainChoice`), the maximiser path projected to a feasible plan
(:class:`~uav_secrecy.bounds.incumbents.Incumbents`), then exact pruning below the best Lagrangian value
and a refinement that the :class:`Budget` predicts to fit. Each level's figures are a :class:`LevelStats`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from ..aot import kernels
from ..scenario import ScenarioError
from ..trajectory import LENGTH_UNIT_M, TrajectoryProblem
from .chains import chain_bound
from .geometry import (_offsets, _widths, _windows_from_bounds, altitude_box_base, altitude_intervals,
                       altitude_moves, altitude_windows, check_rows, disc_bboxes, lens_bboxes)
from .incumbents import Incumbents, lagrangian_value
from .projection import project
from .threads import ranges_for, run_all, split, threads

_k = kernels("uav_secrecy.bounds.kernels")   # compiled ahead of time when built, else numba

__all__ = ["Budget", "ChainChoice", "DualDPResult", "Grid", "Level", "LevelStats", "dual_dp"]

#: largest level (window cells) ``dual_dp`` refines to by default: about 30 bytes per cell, so 4.5 GB
MAX_CELLS = 150_000_000
#: weight of the altitude box when choosing what to refine (``dual_dp``): altitude moves are exact, so the
#: altitude box only blurs the rewards while the horizontal box also relaxes every move; favour horizontal
Z_WEIGHT = 0.25
#: chain lengths tried by the chain relaxation (``chain_bound``) on cheap levels; the tightest is kept
CHAIN_CANDIDATES = (4, 8, 16, 32)
CHAIN_SELECT_CELLS = 3_000_000   # levels with at most this many window cells re-select the chain length
CHAIN_FULL_SELECT_CELLS = 300_000  # ... among all candidates (larger ones: the current length, half and twice it)
CHAIN_COST = 1.0                 # predicted cost of the chain pass relative to the one-step DP (two passes)
FWD_SHARE = 0.7                  # share of the one-step DP's cost in the rewards and the forward pass
CHAIN_PRUNE = False              # prune with the chains' through values too (a second pass; prunes little)
CHAIN_MIN_GAIN = 0.1             # below this share of the one-step gap the chains are dropped (see dual_dp)
CHAIN_ALWAYS_CELLS = 3_000_000     # levels up to this many window cells always run the chains
CHAIN_HOPE = 1.5                 # larger levels that go on run them if they may certify this many tolerances
#: on re-selecting levels (more than CHAIN_FULL_SELECT_CELLS cells), twice the current length is tried only if
#: at its last evaluation it came within this share of the value of the then-best length (see ChainChoice)
CHAIN_LONGER_MARGIN = 0.002
#: windows of at least this many cells have their altitude layers dilated by several threads (``_one_step_pass``)
PAR_CELLS = 20_000
#: box rewards are tightened by splitting a box while its bound exceeds its best point value by more than
#: REWARD_EPS bits, at most REWARD_DEPTH times (``kernels.refined_bound_rect``; depth 0: the plain bound)
REWARD_EPS = 2e-3
REWARD_DEPTH = 3
#: splits on levels whose boxes inherit their parent's reward (every level after the first)
REWARD_DEPTH_INHERITED = 1
#: pruning target as a share of the tolerance: boxes through which no path reaches the Lagrangian value of a
#: plan ``PRUNE_TARGET * tolerance`` above the best plan are dropped; the bound is then at least that value
PRUNE_TARGET = 0.8
#: a level is started under a time limit when the elapsed time plus this factor times its predicted time fits
TIME_SAFETY = 1.3


@dataclass(frozen=True)
class Grid:
    """Kernel-ready data of one dual DP: the problem's arrays, exact per-slot reachable sets and grid origin.

    The DP runs over the free slots (:attr:`TrajectoryProblem.free_slots`); the endpoint form's last slot is the
    end point, whose ``phi_nu`` (``pinned``) is added to the rewards of the last free slot, so that every path value
    is a Lagrangian value of the whole flight. The motion limits are those of the problem's table
    (:func:`~uav_secrecy.bounds.geometry.check_rows`; the energy budget is relaxed)."""

    problem: TrajectoryProblem
    nu: float
    start: np.ndarray
    end: np.ndarray
    recv: np.ndarray
    eav: np.ndarray
    law: np.ndarray      # the channel model's record (the kernels' gain law)
    colluding: bool
    pmax: float
    zlo: np.ndarray      # exact altitude interval per slot
    zhi: np.ndarray
    lens: np.ndarray     # (N, 4) horizontal reachable bounding boxes
    fixed: bool          # one altitude (2D scheme or a zero-height window)
    gx0: float
    gy0: float
    gz0: float
    step: float = 0.0     # the speed, climb and descent limits per slot
    climb: float = 0.0
    descent: float = 0.0
    pinned: float = 0.0   # phi_nu of the slots that are not free (the endpoint form's end point)

    @classmethod
    def build(cls, problem: TrajectoryProblem, nu: float) -> "Grid":
        check_rows(problem)
        table = problem.table
        climb, descent = table.axis_limits(2)[:2]
        pinned = lagrangian_value(problem, table.end[None, :], nu) if table.at_end else 0.0
        zlo, zhi = altitude_intervals(problem)
        if np.any(zlo > zhi + 1e-12):
            raise ScenarioError("mission.duration_s", "the altitude limits cannot connect start and end")
        lo_x, _, lo_y, _ = disc_bboxes(problem)
        return cls(problem=problem, nu=float(nu), start=np.ascontiguousarray(problem.start, dtype=float),
                   end=np.ascontiguousarray(problem.end, dtype=float),
                   # node rows (x, y, worst-case offset): the robust problem's rewards use the offsets
                   recv=problem.node_rows()[0], eav=problem.node_rows()[1], law=problem.channel.law(),
                   colluding=problem.mode == "colluding", pmax=float(problem.peak_power_w), zlo=zlo, zhi=zhi,
                   lens=lens_bboxes(problem),
                   fixed=problem.fixed_altitude is not None or problem.z_max - problem.z_min <= 1e-12,
                   gx0=float(lo_x.min()), gy0=float(lo_y.min()),
                   gz0=float(problem.fixed_altitude) if problem.fixed_altitude is not None else float(problem.z_min),
                   step=float(table.max_step), climb=float(climb), descent=float(descent), pinned=float(pinned))

    @property
    def n_slots(self) -> int:
        """Slots of the DP: the free slots."""
        return self.problem.free_slots

    def moves(self, h: float, hz: float) -> tuple[np.ndarray, int, int]:
        """One-step move rule on boxes ``h x hz``: horizontal widths ``W`` and altitude box moves up/down."""
        W = _widths(self.step / h)
        if self.fixed:
            return W, 0, 0
        return W, altitude_moves(self.climb, hz), altitude_moves(self.descent, hz)


@dataclass
class Level:
    """One refinement level: boxes ``h x h x hz``; ``win`` ``(N, 6)`` windows, ``offs`` ``(N+1,)`` offsets,
    ``active`` flat mask of the boxes still in play."""

    h: float
    hz: float
    win: np.ndarray      # (N, 6) int64
    offs: np.ndarray     # (N + 1,) int64
    active: np.ndarray   # flat bool
    inherited: np.ndarray | None = None   # flat: the parent box's reward (a bound over every child box too)

    @classmethod
    def first(cls, grid: Grid, base_cells: int) -> "Level":
        """Coarsest level: ``base_cells`` boxes across the largest extent, the commensurate altitude boxes."""
        pr = grid.problem
        lo_x, hi_x, lo_y, hi_y = disc_bboxes(pr)
        extent = max(float(hi_x.max() - grid.gx0), float(hi_y.max() - grid.gy0), 1e-6)
        h = extent / base_cells
        if grid.fixed:
            hz, nzg = 0.0, 1
        else:
            hz = altitude_box_base(grid.climb, grid.descent, pr.z_max - pr.z_min, h)
            nzg = max(1, int(math.ceil((pr.z_max - pr.z_min) / hz - 1e-9)))
        k0, k1 = altitude_windows(grid.zlo, grid.zhi, grid.gz0, hz, nzg, grid.fixed)
        win = _windows_from_bounds(lo_x, hi_x, lo_y, hi_y, k0, k1, grid.gx0, grid.gy0, h)
        offs = _offsets(win)
        return cls(h, hz, win, offs, np.ones(int(offs[-1]), dtype=bool))

    @property
    def total(self) -> int:
        return int(self.offs[-1])

    def box_centre(self, grid: Grid, s: int, idx: int) -> tuple[float, float, float]:
        """Centre (scaled) of cell ``idx`` of slot ``s``'s window."""
        ix0, iy0, iz0, nx, ny, nz = self.win[s]
        kk, rem = divmod(idx, ny * nx)
        jj, ii = divmod(rem, nx)
        z = grid.gz0 if grid.fixed else grid.gz0 + (iz0 + kk + 0.5) * self.hz
        return grid.gx0 + (ix0 + ii + 0.5) * self.h, grid.gy0 + (iy0 + jj + 0.5) * self.h, z

    def crop(self, keep: np.ndarray) -> tuple[np.ndarray, int]:
        """Per slot the bounding sub-window of the ``keep`` cells, ``(N, 7)`` rows ``(i_a, j_a, k_a, i_b, j_b,
        k_b, src)`` of cell indices in the slot's window (ends excluded; ``src`` 1 or 2 where no cell is kept and
        the active cells or the whole window are, ``kernels.crop_windows``), and their total of window cells."""
        sub = np.empty((self.win.shape[0], 7), dtype=np.int64)
        kept = int(_k.crop_windows(self.win, self.offs, keep, self.active, sub))
        return sub, kept

    def refined(self, sub: np.ndarray, keep: np.ndarray, values: np.ndarray, fac_xy: int, fac_z: int,
                fixed: bool) -> "Level":
        """The next level: every box of :meth:`crop`'s sub-windows split ``fac_xy`` times horizontally, ``fac_z``
        times in altitude; a child is active where its parent is kept, and inherits its parent's value
        (:attr:`inherited`; the parent's reward bounds the child's box too). ``kernels.split_windows``, the
        slots split among the threads."""
        new_win = np.empty_like(self.win)
        new_win[:, 0] = fac_xy * (self.win[:, 0] + sub[:, 0])
        new_win[:, 1] = fac_xy * (self.win[:, 1] + sub[:, 1])
        new_win[:, 2] = fac_z * (self.win[:, 2] + sub[:, 2])
        new_win[:, 3] = fac_xy * (sub[:, 3] - sub[:, 0])
        new_win[:, 4] = fac_xy * (sub[:, 4] - sub[:, 1])
        new_win[:, 5] = fac_z * (sub[:, 5] - sub[:, 2])
        new_offs = _offsets(new_win)
        total = int(new_offs[-1])
        mask = np.empty(total, dtype=bool)
        inherited = np.empty(total)
        run_all([lambda lo=lo, hi=hi: _k.split_windows(self.win, self.offs, keep, self.active, values, sub, fac_xy,
                                                        fac_z, new_offs, mask, inherited, lo, hi)
                 for lo, hi in ranges_for(np.diff(new_offs))])
        return Level(self.h / fac_xy, self.hz / fac_z if not fixed else 0.0, new_win, new_offs, mask, inherited)


@dataclass
class LevelStats:
    """Figures of one level; :meth:`as_dict` gives the ``DualDPResult.levels`` / ``BoundResult.levels`` dict
    (``work``: the predicted operations charged for the level, :class:`Budget`; ``stopped`` on the level
    that the budget stopped)."""

    level: int
    cell_m: float
    cell_height_m: float
    boxes: int
    window_cells: int
    bound_bps_hz: float
    dp_bound_bps_hz: float
    dp_path_value: float
    chain_path_value: float | None
    chain_steps: int | None
    chain_bound_bps_hz: float | None
    plan_bps_hz: float
    gap: float
    time_s: float
    t_rew: float
    t_dp: float
    t_chain: float
    work: float | None = None
    stopped: str | None = None

    def as_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        for key in ("work", "stopped"):
            if out[key] is None:
                del out[key]
        return out


class ChainChoice:
    """State of the chain relaxation across levels: whether it is still used, its length ``k`` (chosen as
    the tightest of :data:`CHAIN_CANDIDATES` on levels of at most :data:`CHAIN_FULL_SELECT_CELLS` cells, of the
    current length, half and twice it on levels of at most :data:`CHAIN_SELECT_CELLS` cells, kept on
    larger ones) and its last value."""

    def __init__(self, n_slots: int, enabled: bool) -> None:
        # candidates k with at least two slots per chain
        self.candidates = [kc for kc in CHAIN_CANDIDATES if 2 * kc <= n_slots] if enabled else []
        self.use = bool(self.candidates)
        self.k: int | None = None
        self.value = math.inf
        self.ratio: float | None = None   # chain excess / one-step excess over the plan, last level with both
        self.rate: float | None = None    # seconds per predicted chain operation, last level that ran them
        # each length's value at its last evaluation, and the best value then
        self.last: dict[int, tuple[float, float]] = {}

    def worth(self, level: Level, dp1_value: float, lagrangian: float,
              certifies: Callable[[float, float], bool]) -> bool:
        """Whether to run the chains on this level before knowing whether it is the last. They only bound
        (pruning uses the one-step through values), so on a level that goes on they pay only if they
        may certify: always on small levels (they keep the length choice and :attr:`ratio` current), else
        when the last ratio predicts a gap within :data:`CHAIN_HOPE` times the tolerance."""
        if not self.use:
            return False
        if self.ratio is None or level.total <= CHAIN_ALWAYS_CELLS or not math.isfinite(lagrangian):
            return True
        return certifies(lagrangian + self.ratio * (dp1_value - lagrangian), CHAIN_HOPE)

    def evaluate(self, grid: Grid, level: Level, rew: np.ndarray) -> np.ndarray | None:
        """Chain bound of this level (sets :attr:`value`, :attr:`k`); per-box through values with CHAIN_PRUNE."""
        kw = dict(step=grid.step, h=level.h, hz=level.hz, climb=grid.climb, descent=grid.descent,
                  fixed=grid.fixed)
        args = (level.win, level.offs, level.active, rew)
        tried: dict[int, float] = {}
        if self.k is None or level.total <= CHAIN_SELECT_CELLS:
            # pick the chain length (the tightest) on cheap levels, keep it afterwards: every candidate on the
            # cheapest levels, then only the current length, half and twice it (a chain pass costs about k
            # one-step passes)
            if self.k is None or level.total <= CHAIN_FULL_SELECT_CELLS:
                pool = self.candidates
            else:
                pool = [kc for kc in self.candidates if kc in (self.k // 2, self.k)
                        or (kc == 2 * self.k and self._longer_may_win(kc))]
            tried = {kc: chain_bound(*args, kc, **kw)[0] for kc in pool}
            self.k = min(tried, key=tried.__getitem__)
            best = tried[self.k]
            self.last.update((kc, (v, best)) for kc, v in tried.items())
        if self.k in tried and not CHAIN_PRUNE:
            self.value = tried[self.k]
            return None
        self.value, thr = chain_bound(*args, self.k, **kw, through=CHAIN_PRUNE)
        return thr

    def _longer_may_win(self, kc: int) -> bool:
        """Whether the longer length ``kc`` is worth a pass: not evaluated yet, or within
        :data:`CHAIN_LONGER_MARGIN` of the best length at its last evaluation. A longer chain costs more
        (a pass costs about ``k`` one-step passes) and, once it lost clearly, it lost again on every finer level of
        the preset rows measured (``docs/bounds.md``); the choice only affects how tight the bound is, never
        whether it is one."""
        if kc not in self.last:
            return True
        value, best = self.last[kc]
        return value <= best + CHAIN_LONGER_MARGIN * abs(best)

    def record(self, dp1_value: float, lagrangian: float) -> None:
        """Keep the ratio of the chain's excess over the plan's Lagrangian value to the one-step DP's."""
        if math.isfinite(lagrangian) and dp1_value > lagrangian:
            self.ratio = max(self.value - lagrangian, 0.0) / (dp1_value - lagrangian)

    def review(self, level: Level, vstep: float, dp1_value: float, lagrangian: float) -> None:
        """On boxes no larger than a step, a chain relaxation that gains under CHAIN_MIN_GAIN of the one-step
        gap is not worth its cost (missions that mostly hover): drop it for the finer levels."""
        if level.h <= vstep and self.value > dp1_value - CHAIN_MIN_GAIN * max(dp1_value - lagrangian, 0.0):
            self.use = False


@dataclass
class Budget:
    """Time / work budget of the refinement and the cost model that predicts the next level.

    A level of ``cells`` window cells with move widths ``W`` and altitude moves ``du``, ``dd`` costs about
    ``base = cells * (3 len(W) + du + dd + 1)`` cell operations for the rewards and the one-step DP, plus
    ``CHAIN_COST * base`` with chains. Of the one-step part, :data:`FWD_SHARE` is the rewards and the forward
    pass, which give the level's bound; the rest is the backward pass, needed only to prune and refine
    further. So a level is started when its *forward* part is predicted to fit (it may be the last), and its
    backward pass runs only when, after it, the forward part of a next level (the preferred refinement, else
    a cheaper one; its size estimated optimistically from the last pruning) is predicted to fit too.
    With ``work_limit`` the predicted operations are summed and compared with it (deterministic); otherwise
    the predicted time (per-operation rates measured on the level just done) must fit in ``time_limit_s``
    with the safety factor :data:`TIME_SAFETY` (the first refinement is always allowed).
    """

    t0: float
    time_limit_s: float
    work_limit: float | None
    max_cells: int
    work_done: float = 0.0

    def charge(self, units: float) -> float:
        """Add the predicted operations of work just done; returns them."""
        self.work_done += units
        return units

    @staticmethod
    def base_cost(cells: int, n_widths: int, z_moves: int) -> int:
        return cells * (3 * n_widths + z_moves + 1)

    @staticmethod
    def forward_units(base: float, chains: bool) -> float:
        return base * (FWD_SHARE + (CHAIN_COST if chains else 0.0))

    def fits(self, lev: int, units: float, seconds: float) -> bool:
        """Whether ``units`` more predicted operations (``seconds`` predicted time) fit in the budget."""
        if self.work_limit is not None:
            return self.work_done + units <= self.work_limit
        return lev == 0 or time.perf_counter() - self.t0 + TIME_SAFETY * seconds <= self.time_limit_s

    def limit_text(self) -> tuple[str, str]:
        """The budget's state for a level's ``stopped`` text, and its name for the message."""
        if self.work_limit is not None:
            return (f"work {self.work_done:.3g} of {self.work_limit:.3g}",
                    f"work budget ({self.work_done:.3g} of {self.work_limit:.3g} cell operations)")
        elapsed = time.perf_counter() - self.t0
        return (f"elapsed {elapsed:.1f} s, limit {self.time_limit_s:g} s",
                f"time limit ({elapsed:.1f} s elapsed of {self.time_limit_s:g} s)")

    def choose(self, lev: int, options: list[tuple[int, int]], cells: list[int], n_widths: list[int],
               z_moves: list[int], rates: tuple[float, float, float], chains: bool,
               extra: tuple[float, float] = (0.0, 0.0)) -> tuple[int | None, str, str]:
        """First option (index) whose forward part is predicted to fit after ``extra`` (units, seconds) of
        other work, or None with why none does (the level's ``stopped`` text) and which limit stopped it
        (for :attr:`DualDPResult.message`). ``rates``: seconds per window cell of the rewards and per
        predicted operation of the forward pass and of the chains (:func:`_rates`)."""
        rew_rate, rate, chain_rate = rates
        msgs = []
        by_budget = False
        for i, (fxy, fz) in enumerate(options):
            base_next = self.base_cost(cells[i], n_widths[i], z_moves[i])
            units = self.forward_units(base_next, chains)
            t_next = cells[i] * rew_rate + base_next * (FWD_SHARE * rate + (CHAIN_COST * chain_rate if chains else 0.0))
            over = not self.fits(lev, units + extra[0], t_next + extra[1])
            if cells[i] > self.max_cells or over:
                by_budget = by_budget or over
                msgs.append(f"next level x{fxy}/z{fz}: {cells[i]} cells, predicted {t_next + extra[1]:.1f} s")
                continue
            return i, "", ""
        limit, name = self.limit_text()
        if not by_budget:
            name = f"cell limit ({self.max_cells} window cells)"
        return None, "; ".join(msgs) + f" ({limit})", name


@dataclass
class DualDPResult:
    """Raw outcome of :func:`dual_dp` (scaled units).

    ``status`` (SciPy convention): 0 the requested tolerance was reached; 1 refinement stopped first, with a
    valid bound, because the budget (time or work), the cell limit or ``max_levels`` ran out. ``message``
    names what stopped it and the gap.
    """

    nu: float
    dp_value: float             # max relaxed path value sum_n phi (>= max over feasible trajectories)
    lagrangian_lower: float     # best Lagrangian value of a feasible plan at nu
    path: np.ndarray            # (N, 3) box centres of the DP maximiser (scaled)
    plan: np.ndarray            # best feasible plan (scaled)
    plan_rate: float
    plan_power_w: np.ndarray
    plan_multiplier: float
    levels: list[dict[str, Any]]
    cell_m: float
    cell_height_m: float
    status: int = 0
    message: str = ""
    prune_floor: float = -math.inf  # largest pruning threshold used (paths through pruned boxes are below it)

    @property
    def success(self) -> bool:
        return self.status == 0

    def bound(self, problem: TrajectoryProblem) -> float:
        top = max(self.dp_value, self.lagrangian_lower, self.prune_floor)
        return top / problem.num_slots + self.nu * problem.average_power_w


def dual_dp(problem: TrajectoryProblem, nu: float, plans: Sequence[np.ndarray] = (), *, tolerance: float = 0.01,
            time_limit_s: float = 30.0, base_cells: int = 24, max_levels: int = 12,
            max_cells: int | None = None, z_weight: float | None = None, verbose: bool = False,
            work_limit: float | None = None, chains: bool = True, prune_target: float | None = None,
            on_level: Callable[[dict[str, Any]], None] | None = None) -> DualDPResult:
    """Coarse-to-fine dual DP at a fixed multiplier ``nu`` (scaled units).

    ``plans`` are feasible trajectories (scaled) used for pruning and as incumbents. Refinement stops
    when ``(bound - best plan rate) / best plan rate <= tolerance``, when no refinement (preferred one,
    else horizontal-only, else altitude-only) is predicted to fit the time limit and ``max_cells``, or
    after ``max_levels`` levels. With ``work_limit`` (in predicted cell operations, see
    ``WORK_PER_SECOND``) the budget is deterministic -- the same input gives the same bound on any
    machine and under any load -- and ``time_limit_s`` is ignored. ``z_weight`` scales the altitude box
    ratio when choosing what to refine (None: :data:`Z_WEIGHT`). ``chains`` adds the chain relaxation
    (:func:`~uav_secrecy.bounds.chains.chain_bound`) to every level. ``prune_target`` (None:
    :data:`PRUNE_TARGET`) times ``tolerance`` is the gap above the best plan below which boxes are pruned.
    ``on_level(stats)`` is called after each level with its statistics (progress reporting).
    """
    t0 = time.perf_counter()
    grid = Grid.build(problem, nu)
    level = Level.first(grid, base_cells)
    incumbents = Incumbents(problem, nu)
    for p in plans:
        incumbents.consider(np.asarray(p, dtype=float))
    chain = ChainChoice(problem.free_slots, chains)
    budget = Budget(t0, time_limit_s, work_limit, MAX_CELLS if max_cells is None else max_cells)
    z_weight = Z_WEIGHT if z_weight is None else z_weight
    stats: list[LevelStats] = []
    dp_value = math.inf
    floor = -math.inf   # largest pruning threshold used so far
    target = (PRUNE_TARGET if prune_target is None else float(prune_target)) * tolerance
    path = None
    status, message = 1, f"level limit ({max_levels} levels) reached before any level"
    keep_ratio = 1.0    # kept window cells per active box at the last pruning (predicts the next level's size)
    n = problem.num_slots
    to_rate = nu * problem.average_power_w

    def certifies(value: float, share: float = 1.0) -> bool:
        """Whether a level value ``value`` gives a certified gap within ``share`` times the tolerance."""
        bound = max(min(dp_value, value), incumbents.lagrangian, floor) / n + to_rate
        return incumbents.rate > 0 and bound - incumbents.rate <= share * tolerance * incumbents.rate

    for lev in range(max_levels):
        tl = time.perf_counter()
        out = _solve_forward(grid, level, chain, incumbents.lagrangian, certifies)
        dp_value = min(dp_value, out.value)   # every level is a valid bound; keep the best
        base_now = Budget.base_cost(level.total, len(out.W), out.du + out.dd)
        work = budget.charge(Budget.forward_units(base_now, out.chained))
        last = lev == max_levels - 1
        nxt, stopped, limit = None, None, ""
        go_on = not certifies(dp_value) and not last
        if go_on:
            # the backward pass only pays if a next level can follow it
            # optimistic (half the last pruning's share): a wasted backward pass costs far less than a lost level
            kept = 0.5 * keep_ratio * float(level.active.sum())
            options, cells, n_widths, z_moves = _next_levels(grid, level, out, kept, z_weight)
            bwd = (base_now * (1.0 - FWD_SHARE), out.t_fwd)
            nxt_opt, stopped, limit = budget.choose(lev, options, cells, n_widths, z_moves,
                                                    _rates(out, level, base_now, chain), chain.use, extra=bwd)
            go_on = nxt_opt is not None
        if go_on or path is None:
            _solve_backward(level, out)
            work += budget.charge(base_now * (1.0 - FWD_SHARE))
            path = _maximiser_path(grid, level, out.through)
            if _worth_projecting(problem, path, incumbents):
                incumbents.consider(project(problem, path))
        if go_on and not certifies(dp_value):
            floor = max(floor, _prune_threshold(grid, incumbents, target))
            nxt, stopped, limit, keep_ratio = _refine(grid, level, out, floor, chain, budget, lev, z_weight, base_now)
        if nxt is None and chain.use and not out.chained and not certifies(dp_value):
            # the last level (by the tolerance, the level limit or the budget): its bound is the answer, and its
            # forward part was budgeted with the chains, so they run now
            _solve_chains(grid, level, chain, out, incumbents.lagrangian)
            work += budget.charge(base_now * CHAIN_COST)
            dp_value = min(dp_value, out.value)
        stats.append(_level_stats(grid, lev, level, out, incumbents, dp_value, floor, chain,
                                  time.perf_counter() - tl))
        stats[-1].work = float(work)
        if on_level is not None:
            on_level(stats[-1].as_dict())
        if verbose:
            print(stats[-1].as_dict())
        gap = stats[-1].gap
        if gap <= tolerance:
            status, message = 0, f"tolerance reached: certified gap {gap:.2%} <= {tolerance:.2%}"
            break
        if nxt is None:
            if last:
                message = f"level limit ({max_levels} levels) reached at certified gap {gap:.2%}"
            else:
                stats[-1].stopped = stopped
                message = f"{limit} ran out at certified gap {gap:.2%} > tolerance {tolerance:.2%}"
                if verbose:
                    print(stopped)
            break
        level = nxt
    return DualDPResult(nu=float(nu), dp_value=dp_value, lagrangian_lower=incumbents.lagrangian, path=path,
                        plan=incumbents.plan, plan_rate=incumbents.rate, plan_power_w=incumbents.power_w,
                        plan_multiplier=incumbents.multiplier, levels=[s.as_dict() for s in stats],
                        cell_m=level.h * LENGTH_UNIT_M, cell_height_m=level.hz * LENGTH_UNIT_M,
                        status=status, message=message, prune_floor=floor)


@dataclass
class _LevelDP:
    """What one level's dynamic programmes produced. The forward part (rewards, the one-step forward pass,
    the chains) always runs; the backward pass and the through values only when the refinement goes on."""

    rew: np.ndarray            # per-box reward bounds (flat)
    fwd: np.ndarray            # best one-step prefix value ending in each box (-inf where inactive)
    W: np.ndarray              # horizontal move widths
    du: int                    # altitude box moves up / down per slot
    dd: int
    dp1_value: float           # one-step DP value
    value: float               # min of the one-step and the chain values
    chained: bool              # the chain relaxation ran on this level
    chain_thr: np.ndarray | None
    t_rew: float
    t_fwd: float               # one-step forward pass
    t_chain: float
    t_bwd: float = 0.0         # one-step backward pass (0 when it did not run)
    through: np.ndarray | None = None   # best one-step path value through each box (after the backward pass)

    @property
    def t_dp(self) -> float:
        return self.t_fwd + self.t_bwd


def _rewards(grid: Grid, level: Level) -> np.ndarray:
    """Mask the boxes outside the exact per-slot reachable sets and bound ``phi_nu`` over every other box."""
    pr = grid.problem
    win, offs, active = level.win, level.offs, level.active
    total = level.total
    rew = np.empty(total)
    depth = REWARD_DEPTH if level.inherited is None else REWARD_DEPTH_INHERITED
    bx0, by0, bz0 = (int(v) for v in win[:, :3].min(axis=0))
    bx1, by1, bz1 = (int(v) for v in (win[:, :3] + win[:, 3:]).max(axis=0))
    bnx, bny, bnz = bx1 - bx0, by1 - by0, bz1 - bz0
    # near the shortest duration most reachable sets are thin: clip boxes to them (per slot, slower)
    lens = grid.lens
    thin = bool(np.mean(np.minimum(lens[:, 1] - lens[:, 0], lens[:, 3] - lens[:, 2]) < 4 * level.h) > 0.5)
    if not thin and bnx * bny * bnz <= max(4 * total, 1_000_000):
        slot_ranges = ranges_for(np.diff(offs))   # slots split among the threads by their number of cells
        run_all([lambda lo=lo, hi=hi: _k.slot_masks(win, offs, active, grid.gx0, grid.gy0, grid.gz0, level.h, level.hz,
                                                    grid.fixed, grid.start, grid.end, grid.step, grid.n_slots,
                                                    grid.zlo, grid.zhi, lo, hi) for lo, hi in slot_ranges])
        u = _k.union_mask(win, offs, active, bx0, by0, bz0, bnx, bny, bnz)
        vals = np.empty(u.shape[0])
        # rows of the union window, split among the threads by their number of boxes (threads.ranges_for)
        row_boxes = u.reshape(bnz * bny, bnx).sum(axis=1)
        run_all([lambda lo=lo, hi=hi: _k.box_rewards(
            u, bx0, by0, bz0, bnx, bny, bnz, grid.gx0, grid.gy0, grid.gz0, level.h, level.hz, grid.fixed,
            float(pr.z_max), grid.recv, grid.eav, grid.colluding, grid.law, grid.nu, grid.pmax, REWARD_EPS,
            depth, vals, lo, hi) for lo, hi in ranges_for(row_boxes)])
        run_all([lambda lo=lo, hi=hi: _k.gather(win, offs, active, vals, bx0, by0, bz0, bnx, bny, rew, lo, hi)
                 for lo, hi in slot_ranges])
    else:  # masks and rewards in one pass, the slots split among the threads likewise
        run_all([lambda lo=lo, hi=hi: _k.slot_masks_and_rewards(
            win, offs, active, grid.gx0, grid.gy0, grid.gz0, level.h, level.hz, grid.fixed, grid.start, grid.end,
            grid.step, grid.n_slots, grid.zlo, grid.zhi, grid.recv, grid.eav, grid.colluding, grid.law,
            grid.nu, grid.pmax, lens, rew, REWARD_EPS, depth, lo, hi) for lo, hi in ranges_for(np.diff(offs))])
    if grid.pinned:
        rew[int(offs[-2]):int(offs[-1])] += grid.pinned   # the end point's phi_nu: one slot's rewards carry it
    return rew


def _one_step_pass(win: np.ndarray, offs: np.ndarray, active: np.ndarray, rew: np.ndarray, W: np.ndarray, du: int,
                   dd: int, forward: bool, vals: np.ndarray, tmp: np.ndarray) -> None:
    """``kernels.dp_pass`` (the one-step DP's forward or backward pass), with the altitude layers of every
    window of at least :data:`PAR_CELLS` cells split among the threads (``kernels.dp_slot``; each layer is
    computed by one thread, so the values are those of the serial pass)."""
    n_threads = threads()
    sizes = np.diff(offs)
    if n_threads <= 1 or int(sizes.max(initial=0)) < PAR_CELLS:
        _k.dp_pass(win, offs, active, rew, W, du, dd, forward, vals, tmp)
        return
    zl, zh = (-dd, du) if forward else (-du, dd)
    n_slots = win.shape[0]
    prev = -1
    for i in range(n_slots):
        n = i if forward else n_slots - 1 - i
        nz = int(win[n, 5])
        if prev >= 0 and sizes[n] >= PAR_CELLS and nz > 1:
            run_all([lambda lo=lo, hi=hi, n=n, prev=prev: _k.dp_slot(win, offs, active, rew, W, zl, zh, n, prev, vals,
                                                                      tmp, lo, hi)
                     for lo, hi in split(np.ones(nz), min(n_threads, nz))])
        else:
            _k.dp_slot(win, offs, active, rew, W, zl, zh, n, prev, vals, tmp, 0, nz)
        prev = n


def _solve_forward(grid: Grid, level: Level, chain: ChainChoice, lagrangian: float,
                   certifies: Callable[..., bool]) -> _LevelDP:
    """Rewards, the one-step forward pass and, if the one-step value does not already certify the tolerance
    (``certifies(value)``) and :meth:`ChainChoice.worth` says so, the chain relaxation: the level's bound."""
    tl = time.perf_counter()
    win, offs, active = level.win, level.offs, level.active
    total = level.total
    rew = _rewards(grid, level)
    if level.inherited is not None:
        # a child box lies in its parent, in the same slot: the parent's reward bounds it too
        np.minimum(rew, level.inherited, out=rew)
    W, du, dd = grid.moves(level.h, level.hz)
    t_rew = time.perf_counter() - tl
    tmp = np.empty(int((win[:, 3] * win[:, 4] * win[:, 5]).max()))
    fwd = np.empty(total)
    _one_step_pass(win, offs, active, rew, W, du, dd, True, fwd, tmp)
    n = grid.n_slots
    value = float(np.max(fwd[int(offs[n - 1]):int(offs[n])])) if total else -math.inf
    dp1_value = value
    t_fwd = time.perf_counter() - tl - t_rew
    if not math.isfinite(value):
        raise ScenarioError("mission.duration_s", "no box path connects start and end; the mission is infeasible")
    out = _LevelDP(rew, fwd, W, du, dd, dp1_value, value, False, None, t_rew, t_fwd, 0.0)
    if not certifies(value) and chain.worth(level, value, lagrangian, certifies):
        _solve_chains(grid, level, chain, out, lagrangian)
    return out


def _solve_chains(grid: Grid, level: Level, chain: ChainChoice, out: _LevelDP, lagrangian: float) -> None:
    """The chain relaxation of a level: lowers ``out.value`` to the chain value if smaller."""
    tc0 = time.perf_counter()
    out.chain_thr = chain.evaluate(grid, level, out.rew)
    out.value = min(out.value, chain.value)
    out.chained = True
    chain.record(out.dp1_value, lagrangian)
    chain.review(level, grid.step, out.dp1_value, lagrangian)
    out.t_chain = time.perf_counter() - tc0
    base = Budget.base_cost(level.total, len(out.W), out.du + out.dd)
    chain.rate = out.t_chain / max(base * CHAIN_COST, 1)


def _solve_backward(level: Level, out: _LevelDP) -> None:
    """The one-step backward pass: fills ``out.through`` (forward + backward - reward; -inf where inactive)."""
    tb = time.perf_counter()
    win = level.win
    tmp = np.empty(int((win[:, 3] * win[:, 4] * win[:, 5]).max()))
    bwd = np.empty(level.total)
    _one_step_pass(win, level.offs, level.active, out.rew, out.W, out.du, out.dd, False, bwd, tmp)
    through = out.fwd  # in place: the forward values are not needed any more
    through += bwd
    np.subtract(through, out.rew, out=through, where=level.active)
    out.through = through
    out.t_bwd = time.perf_counter() - tb


def _worth_projecting(problem: TrajectoryProblem, path: np.ndarray, inc: Incumbents) -> bool:
    """Whether the DP maximiser (box centres, nearly feasible) has a Lagrangian value above the best plan's:
    only then can its projection (a least-squares SOCP) be a better incumbent; this saves the solve when a strong
    plan is already known."""
    if inc.plan is None or not math.isfinite(inc.lagrangian):
        return True
    return lagrangian_value(problem, path, inc.nu) > inc.lagrangian + 1e-9 * (1.0 + abs(inc.lagrangian))


def _maximiser_path(grid: Grid, level: Level, through: np.ndarray) -> np.ndarray:
    """``(N, 3)`` centres of the best box per free slot (scaled), the endpoint form's end point appended."""
    path = np.empty((grid.n_slots, 3))
    for s in range(grid.n_slots):
        o0, o1 = int(level.offs[s]), int(level.offs[s + 1])
        path[s] = level.box_centre(grid, s, int(np.argmax(through[o0:o1])))
    return grid.problem.complete(path)


def _level_stats(grid: Grid, lev: int, level: Level, out: _LevelDP, inc: Incumbents, dp_value: float,
                 floor: float, chain: ChainChoice, dt: float) -> LevelStats:
    pr = grid.problem
    n = pr.num_slots
    to_rate = grid.nu * pr.average_power_w
    bound = max(dp_value, inc.lagrangian, floor) / n + to_rate
    gap = (bound - inc.rate) / inc.rate if inc.rate > 0 else math.inf
    chained = out.chained
    return LevelStats(
        level=lev, cell_m=level.h * LENGTH_UNIT_M, cell_height_m=level.hz * LENGTH_UNIT_M,
        boxes=int(level.active.sum()), window_cells=level.total, bound_bps_hz=bound,
        dp_bound_bps_hz=max(out.dp1_value, inc.lagrangian) / n + to_rate, dp_path_value=out.dp1_value,
        chain_path_value=chain.value if chained else None, chain_steps=chain.k if chained else None,
        chain_bound_bps_hz=(max(chain.value, inc.lagrangian) / n + to_rate) if chained else None,
        plan_bps_hz=inc.rate, gap=gap, time_s=dt, t_rew=out.t_rew, t_dp=out.t_dp,
        t_chain=out.t_chain)


def _refinement_options(grid: Grid, level: Level, z_weight: float) -> list[tuple[int, int]]:
    """``(fac_xy, fac_z)`` splits to try, best first: refine the relatively coarser dimension (relaxation of
    the step per slot), both if close; then the cheaper single-dimension refinements."""
    pr = grid.problem
    ratio_xy = level.h / grid.step
    zstep = min(grid.climb, grid.descent) or max(grid.climb, grid.descent, 1e-9)
    ratio_z = z_weight * level.hz / zstep
    fac_z = 1 if (grid.fixed or ratio_z < ratio_xy / 1.5) else 2
    fac_xy = 2 if (grid.fixed or ratio_xy >= ratio_z / 1.5) else 1
    options = [(fac_xy, fac_z)]
    if not grid.fixed:
        options += [o for o in ((2, 1), (1, 2)) if o not in options]
    return options


def _prune_threshold(grid: Grid, inc: Incumbents, target: float) -> float:
    """Path value below which boxes are pruned: the best plan's Lagrangian value, or the path value whose
    bound is ``target`` above the best plan's rate if that is larger (the bound is then at least that)."""
    n = grid.problem.num_slots
    at_target = n * ((1.0 + target) * inc.rate - grid.nu * grid.problem.average_power_w)
    return max(inc.lagrangian, at_target) if inc.rate > 0 and target > 0 else inc.lagrangian


def _rates(out: _LevelDP, level: Level, base_now: int, chain: ChainChoice) -> tuple[float, float, float]:
    """Seconds per window cell of the rewards, per predicted operation of the forward pass and per
    predicted operation of the chains, measured on the level just done (the chains: on the last level
    that ran them; separately: the rewards' cost does not grow with the move widths, and dropping the
    chains must not distort the prediction)."""
    rew_rate = out.t_rew / max(level.total, 1)
    rate = out.t_fwd / max(base_now * FWD_SHARE, 1)
    chain_rate = chain.rate if chain.rate is not None else rate
    return rew_rate, rate, chain_rate


def _next_levels(grid: Grid, level: Level, out: _LevelDP, kept: float,
                 z_weight: float) -> tuple[list[tuple[int, int]], list[int], list[int], list[int]]:
    """Refinement options of ``level`` (best first) with the next level's window cells when ``kept`` cells
    survive the pruning, its move widths and altitude moves."""
    options = _refinement_options(grid, level, z_weight)
    vstep = grid.step
    cells = [int(kept * fxy * fxy * fz) for fxy, fz in options]
    n_widths = [len(_widths(vstep / (level.h / fxy))) for fxy, _ in options]
    z_moves = [0 if grid.fixed else 2 * fz * out.du for _, fz in options]
    return options, cells, n_widths, z_moves


def _refine(grid: Grid, level: Level, out: _LevelDP, floor: float, chain: ChainChoice, budget: Budget,
            lev: int, z_weight: float, base_now: int) -> tuple[Level | None, str | None, str, float]:
    """Prune the boxes no path through which reaches ``floor`` (exact: every path through them is below it),
    then the next level if the budget allows one; else None, why none fits (the level's ``stopped`` text) and
    the limit. Also returns the kept window cells per active box (the next prediction's ratio)."""
    thr = floor - 1e-9 * (1.0 + abs(floor))
    surv = level.active & (out.through >= thr)
    if out.chain_thr is not None:
        surv &= out.chain_thr >= thr
    sub, kept = level.crop(surv)
    options, cells, n_widths, z_moves = _next_levels(grid, level, out, float(kept), z_weight)
    rates = _rates(out, level, base_now, chain)
    chosen, stopped, limit = budget.choose(lev, options, cells, n_widths, z_moves, rates, chain.use)
    ratio = kept / max(float(level.active.sum()), 1.0)
    if chosen is None:
        return None, stopped, limit, ratio
    return level.refined(sub, surv, out.rew, *options[chosen], grid.fixed), None, "", ratio

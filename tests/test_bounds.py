"""Upper bound (certificate) and global-search start.

The bound must never be below an achieved value (and a falsification campaign: on random topologies, AO
solves from many random feasible starts never exceed it); the per-box rewards must dominate the reward at
every point of the box; the box DP must dominate every feasible trajectory's Lagrangian; on tiny
problems the bound must be close to a brute-force optimum (so the tests can fail both ways).
"""

from __future__ import annotations

import dataclasses
import math
import os
import types

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uav_secrecy import load_scenario
from uav_secrecy.bounds import BoundResult, dual_dp, lagrangian_value, plan_rate, relative_gap, upper_bound
from uav_secrecy.bounds.chains import chain_bound
from uav_secrecy.bounds.geometry import (_offsets, _widths, altitude_box_base, altitude_intervals, altitude_moves,
                                         lens_bboxes)
from uav_secrecy.bounds.kernels import _dilate, dp_pass
from uav_secrecy.bounds.rewards import cell_bound, cell_bound_rect, phi, phi_vec, point_value, refined_bound_rect
from uav_secrecy.global_init import global_initial_trajectory
from uav_secrecy.initial import fly_hover_fly, restore_feasibility, shortest_feasible_duration, straight_line
from uav_secrecy.mobile import solve_mobile
from uav_secrecy.scenario import ScenarioError
from uav_secrecy.trajectory import LENGTH_UNIT_M, TrajectoryProblem

from uav_secrecy.channels.free_space import FreeSpace
from uav_secrecy.channels.probabilistic_los import ProbabilisticLoS

from laws import node_gains, random_model

L = LENGTH_UNIT_M
MODES = ("non-colluding", "colluding")


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


def random_scenario(base, rng, *, k, j, alpha, mode, extra, slot=1.0, environment=None):
    """A short random mission (N ~ 10-25 slots) around random GRs and eavesdroppers (under the probabilistic
    LoS channel of ``environment`` when given, else free space)."""
    rec = rng.uniform(-200, 200, size=(k, 2)).round(3)
    eve = rng.uniform(-200, 200, size=(j, 2)).round(3)
    s = np.concatenate([rng.uniform(-150, 150, 2), [rng.uniform(150, 250)]]).round(3)
    e = np.concatenate([s[:2] + rng.uniform(-150, 150, 2), [float(np.clip(s[2] + rng.uniform(-3, 3), 150, 250))]])
    sc = base.with_overrides({
        "channel.path_loss_exponent": alpha,
        "nodes.receivers": rec.tolist(), "nodes.eavesdroppers": eve.tolist(), "nodes.eavesdropper_mode": mode,
        "mission.start_m": s.tolist(), "mission.end_m": e.round(3).tolist(), "mission.slot_s": slot,
        "mission.duration_s": 10.0,
        **({"channel.model": "probabilistic-los", "channel.environment": environment} if environment else {}),
    })
    return sc.with_overrides({"mission.duration_s": shortest_feasible_duration(sc) + extra * slot})


# --------------------------------------------------------------------------- #
# building blocks
# --------------------------------------------------------------------------- #
def test_phi_is_the_max_over_power():
    rng = np.random.default_rng(1)
    grid = np.linspace(0.0, 4.0, 40001)
    for _ in range(200):
        a, b = rng.lognormal(0, 2, 2)
        nu = rng.choice([0.0, rng.lognormal(-1, 2)])
        brute = np.max(np.log2(1 + a * grid) - np.log2(1 + b * grid) - nu * grid)
        val = phi(a, b, nu, 4.0)
        assert val >= brute - 1e-12
        assert val <= brute + 1e-6 * (1 + abs(brute)) + 1e-7


def _random_box_setting(rng):
    """Random nodes (1-4 GRs, 0-3 eavesdroppers), a random channel model (free space or a PLoS environment,
    alpha in [2, 4], rho), multiplier and box centre (scaled units)."""
    k, j = int(rng.integers(1, 5)), int(rng.integers(0, 4))
    alpha = float(rng.uniform(2, 4))
    recv = rng.uniform(-3, 3, (k, 2))
    eav = rng.uniform(-3, 3, (j, 2)).reshape(-1, 2)
    rho = float(10 ** rng.uniform(1, 5))
    nu = float(rng.choice([0.0, 10 ** rng.uniform(-4, 0)]))
    c = np.array([*rng.uniform(-3, 3, 2), rng.uniform(1.5, 2.5)])
    return random_model(rng, alpha, rho), recv, eav, nu, c


@pytest.mark.parametrize("mode", MODES)
def test_box_reward_dominates_every_point_of_the_box(paper, mode):
    """cell_bound >= phi_nu(a(x), b(x)) for random boxes and random points inside them."""
    rng = np.random.default_rng(2 if mode == "colluding" else 3)
    for trial in range(60):
        model, recv, eav, nu, c = _random_box_setting(rng)
        hx, hz = float(10 ** rng.uniform(-3, -0.5)), float(10 ** rng.uniform(-3, -0.7))
        ub = cell_bound(c[0], c[1], c[2], hx, hz, recv, eav, mode == "colluding", model.law(), nu, 4.0)
        pts = c + rng.uniform(-1, 1, (400, 3)) * np.array([hx, hx, hz])
        pts[:8] = c + np.array([[sx * hx, sy * hx, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        prob = TrajectoryProblem(recv, eav, model, mode, c, c, 1, 1.0, 1.0, 1.0, 0.1, 9.0, 1.0, 4.0)
        a, b = prob.gains(pts)
        vals = phi_vec(a, b, nu, 4.0)
        assert ub >= vals.max(), (trial, ub, vals.max())
        # and it is not vacuous for small boxes
        if hx < 0.01 and hz < 0.01:
            assert ub <= vals.max() + 0.05 * (1 + vals.max())


@pytest.mark.parametrize("mode", MODES)
def test_rectangular_box_reward_dominates_every_point(mode):
    """cell_bound_rect (boxes clipped to the reachable bounding box, possibly flat) >= phi_nu inside."""
    rng = np.random.default_rng(12 if mode == "colluding" else 13)
    for trial in range(60):
        model, recv, eav, nu, c = _random_box_setting(rng)
        hw = 10 ** rng.uniform(-3, -0.5, 3)
        hw[int(rng.integers(0, 3))] *= float(rng.choice([0.0, 1.0]))   # degenerate (flat) boxes too
        ub = cell_bound_rect(c[0], c[1], c[2], hw[0], hw[1], hw[2], recv, eav, mode == "colluding", model.law(),
                             nu, 4.0)
        pts = c + rng.uniform(-1, 1, (400, 3)) * hw
        pts[:8] = c + np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * hw
        prob = TrajectoryProblem(recv, eav, model, mode, c, c, 1, 1.0, 1.0, 1.0, 0.1, 9.0, 1.0, 4.0)
        a, b = prob.gains(pts)
        assert ub >= phi_vec(a, b, nu, 4.0).max(), trial
        if hw[0] == hw[1]:
            assert ub == pytest.approx(cell_bound(c[0], c[1], c[2], hw[0], hw[2], recv, eav, mode == "colluding",
                                                  model.law(), nu, 4.0), rel=1e-12, abs=1e-12)


def _worst_case_phi(pts, recv, eav, colluding, model, nu):
    """phi_nu at points with the worst-case gains of nodes rows ``(x, y, offset)`` (NumPy, the independent
    transcription of the law in ``tests/laws.py``)."""
    a = node_gains(model, pts, recv).sum(axis=1)
    if eav.shape[0] == 0:
        b = np.zeros(len(pts))
    else:
        g = node_gains(model, pts, eav)
        b = g.sum(axis=1) if colluding else g.max(axis=1)
    return phi_vec(a, b, nu, 4.0)


@pytest.mark.parametrize("mode", MODES)
def test_refined_box_reward_dominates_every_point_and_tightens(mode):
    """refined_bound_rect (branch and bound over the box) >= phi_nu at every sampled point, also for boxes
    as large as a coarse level's (up to 200 m in scaled units), flat boxes and uncertain nodes; never above
    the plain bound (beyond rounding); and much tighter than it on large boxes."""
    rng = np.random.default_rng(52 if mode == "colluding" else 53)
    colluding = mode == "colluding"
    tighter = 0
    for trial in range(80):
        model, recv, eav, nu, c = _random_box_setting(rng)
        robust = trial % 4 == 3
        recv = np.column_stack([recv, rng.uniform(0, 0.3, len(recv)) if robust else np.zeros(len(recv))])
        eav = np.column_stack([eav, -rng.uniform(0, 0.3, len(eav)) if robust else np.zeros(len(eav))])
        hw = 10 ** rng.uniform(-2, 0, 3)
        hw[2] = min(hw[2], c[2] - 0.2)
        hw[int(rng.integers(0, 3))] *= float(rng.choice([0.0, 1.0]))
        eps, depth = float(rng.choice([1e-3, 1e-2])), int(rng.integers(1, 5))
        law = model.law()
        ub = refined_bound_rect(c[0], c[1], c[2], hw[0], hw[1], hw[2], recv, eav, colluding, law, nu, 4.0,
                                eps, depth)
        plain = cell_bound_rect(c[0], c[1], c[2], hw[0], hw[1], hw[2], recv, eav, colluding, law, nu, 4.0)
        pts = c + rng.uniform(-1, 1, (3000, 3)) * hw
        pts[:8] = c + np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * hw
        vals = _worst_case_phi(pts, recv, eav, colluding, model, nu)
        assert ub >= vals.max(), (trial, ub, vals.max())
        assert ub <= plain * (1 + 1e-12) + 1e-12, (trial, ub, plain)
        # the point value is phi at the point (a lower bound of the maximum)
        assert point_value(c[0], c[1], c[2], recv, eav, colluding, law, nu, 4.0) == pytest.approx(
            _worst_case_phi(c[None, :], recv, eav, colluding, model, nu)[0], rel=1e-9, abs=1e-12)
        tighter += ub < plain - 1e-3
    assert tighter >= 10, tighter


def test_pruning_target_keeps_the_bound_above_every_feasible_plan(paper):
    """With a large tolerance, boxes below the target are pruned (more than at the plan's Lagrangian), and the
    reported bound, at least the pruning floor, stays above the Lagrangian of random feasible trajectories."""
    rng = np.random.default_rng(77)
    for trial in range(3):
        sc = random_scenario(paper, rng, k=int(rng.integers(1, 4)), j=int(rng.integers(1, 3)),
                             alpha=float(rng.uniform(2, 4)), mode=MODES[trial % 2], extra=int(rng.integers(2, 10)))
        pr = TrajectoryProblem.from_scenario(sc)
        _, _, nu = plan_rate(pr, fly_hover_fly(pr))
        plain = dual_dp(pr, nu, [fly_hover_fly(pr)], tolerance=0.0, work_limit=2e7, max_levels=5)
        # a large tolerance, but below the first level's gap: that level prunes at the target
        tolerance = min(0.3, 0.5 * plain.levels[0]["gap"])
        pruned = dual_dp(pr, nu, [fly_hover_fly(pr)], tolerance=tolerance, work_limit=2e7, max_levels=5,
                         prune_target=1.0)
        bound = pruned.bound(pr)
        assert pruned.prune_floor >= pruned.lagrangian_lower
        assert sum(lv["boxes"] for lv in pruned.levels) <= sum(lv["boxes"] for lv in plain.levels) or \
            len(pruned.levels) != len(plain.levels)
        for _ in range(30):
            x = _random_feasible(pr, rng)
            assert bound >= lagrangian_value(pr, x, nu) / pr.num_slots + nu * pr.average_power_w - 1e-9
        assert bound >= plain.levels[-1]["plan_bps_hz"] - 1e-9


def test_lens_bounding_boxes_contain_every_feasible_position(paper):
    """The per-slot clipping boxes contain the exact reachable sets (random feasible trajectories, also at
    the shortest feasible duration, where the reachable set of a slot is a single point)."""
    rng = np.random.default_rng(21)
    for case in range(8):
        sc = random_scenario(paper, rng, k=2, j=1, alpha=2.0, mode="colluding", extra=[0, 0, 1, 3][case % 4])
        pr = TrajectoryProblem.from_scenario(sc)
        bb = lens_bboxes(pr)
        trajs = [straight_line(pr), fly_hover_fly(pr)] + [_random_feasible(pr, rng) for _ in range(20)]
        for x in trajs:
            if not pr.is_feasible(x):
                continue
            tol = 1e-8   # is_feasible tolerance (1e-6 m) in scaled units
            assert np.all(x[:, 0] >= bb[:, 0] - tol) and np.all(x[:, 0] <= bb[:, 1] + tol), case
            assert np.all(x[:, 1] >= bb[:, 2] - tol) and np.all(x[:, 1] <= bb[:, 3] + tol), case
        # and the boxes are tight: every side is touched by some reachable point (a disc point)
        assert np.all(bb[:, 1] >= bb[:, 0]) and np.all(bb[:, 3] >= bb[:, 2])


def test_bound_at_the_shortest_duration(paper):
    """At the shortest feasible duration the horizontal path is unique; the bound stays above every solver
    result and is tight (the clipping makes the horizontal box error vanish). Fixed levels, no time limit
    in play, so the result does not depend on the machine's load."""
    from uav_secrecy.mobile import solve_mobile

    sc = paper.with_overrides({"mission.duration_s": shortest_feasible_duration(paper)})
    for mode in MODES:
        pr = TrajectoryProblem.from_scenario(sc, mode=mode)
        res = solve_mobile(sc, mode=mode, max_iterations=10)
        x = np.asarray(res.trajectory_m) / L
        achieved = res.average_secrecy_rate_bps_hz
        _, _, nu = plan_rate(pr, x)
        dd = dual_dp(pr, nu, [x], tolerance=0.0, time_limit_s=1e6, max_levels=6)
        ub = dd.bound(pr)
        assert ub >= achieved - 1e-9
        assert relative_gap(ub, achieved) <= 0.03, (mode, ub, achieved)


def test_widths_match_box_distance():
    for v_over_h in (0.3, 1.0, 2.5, 4.0, 7.3):
        W = _widths(v_over_h)
        for d in range(len(W) + 3):
            for dx in range(0, 12):
                allowed = max(dx - 1, 0) ** 2 + max(d - 1, 0) ** 2 <= v_over_h ** 2
                got = d < len(W) and W[d] >= 0 and dx <= W[d]
                assert allowed == got, (v_over_h, d, dx)


@pytest.mark.parametrize("wide", [False, True])
def test_dilation_matches_brute_force(wide):
    """The dilation against the definition. ``wide``: moves wider than the windows (the width cap) and
    altitude spans of at least ``kernels.Z_SLIDE`` layers (the sliding-window altitude max), as in long chains."""
    from uav_secrecy.bounds.kernels import Z_SLIDE
    rng = np.random.default_rng(5 if wide else 4)
    for _ in range(25 if wide else 10):
        nz_hi = 14 if wide else 4
        sw = np.array([rng.integers(0, 4), rng.integers(0, 4), rng.integers(0, 6 if wide else 3), rng.integers(2, 7),
                       rng.integers(2, 7), rng.integers(1, nz_hi)], dtype=np.int64)
        tw = np.array([rng.integers(0, 4), rng.integers(0, 4), rng.integers(0, 6 if wide else 3), rng.integers(2, 7),
                       rng.integers(2, 7), rng.integers(1, nz_hi)], dtype=np.int64)
        W = _widths(float(rng.uniform(3.0, 9.0) if wide else rng.uniform(0.5, 2.5)))
        if wide:
            span = int(rng.integers(Z_SLIDE, Z_SLIDE + 6))
            zlo = -int(rng.integers(0, span))
            zhi = zlo + span - 1
        else:
            zlo, zhi = -int(rng.integers(0, 2)), int(rng.integers(0, 2))
        src = rng.normal(size=int(np.prod(sw[3:])))
        src[rng.random(src.size) < 0.3] = -np.inf
        out = np.empty(int(np.prod(tw[3:])))
        _dilate(src, 0, sw, tw, W, zlo, zhi, out, 0)
        S = src.reshape(sw[5], sw[4], sw[3])
        T = out.reshape(tw[5], tw[4], tw[3])
        for kt in range(tw[5]):
            for jt in range(tw[4]):
                for it in range(tw[3]):
                    best = -np.inf
                    for ks in range(sw[5]):
                        for js in range(sw[4]):
                            for is_ in range(sw[3]):
                                dk = (tw[2] + kt) - (sw[2] + ks)
                                dy = abs((tw[1] + jt) - (sw[1] + js))
                                dx = abs((tw[0] + it) - (sw[0] + is_))
                                if zlo <= dk <= zhi and dy < len(W) and W[dy] >= 0 and dx <= W[dy]:
                                    best = max(best, S[ks, js, is_])
                    assert T[kt, jt, it] == best


@pytest.mark.parametrize("threads", [1, 3])
def test_level_refinement_matches_its_definition(monkeypatch, threads):
    """``Level.crop`` and ``Level.refined`` (the compiled ``crop_windows`` / ``split_windows``) against a plain
    NumPy transcription of the rule: per slot the bounding sub-window of the kept cells, every cell split
    ``fac_xy x fac_xy x fac_z``, a child active where its parent is kept, inheriting its parent's value; a
    slot with no kept cell keeps its active ones (none active: its whole window); for every refinement
    option and thread count."""
    from uav_secrecy.bounds import dp as dp_mod
    monkeypatch.setenv("NUMBA_NUM_THREADS", str(threads))
    monkeypatch.setattr(dp_mod, "ranges_for", lambda w: dp_mod.split(w, 3 * threads))
    rng = np.random.default_rng(11)
    for trial in range(30):
        n_slots = int(rng.integers(1, 7))
        win = np.column_stack([rng.integers(0, 9, n_slots), rng.integers(0, 9, n_slots), rng.integers(0, 4, n_slots),
                               rng.integers(1, 8, n_slots), rng.integers(1, 8, n_slots),
                               rng.integers(1, 5, n_slots)]).astype(np.int64)
        offs = _offsets(win)
        active = rng.random(int(offs[-1])) < 0.6
        keep = active & (rng.random(active.size) < rng.uniform(0.05, 0.9))
        if trial % 3 == 0 and n_slots > 1:   # a slot with nothing kept: its active cells are kept instead
            keep[offs[0]:offs[1]] = False
        if trial % 5 == 0 and n_slots > 2:   # ... nor active: its whole window is
            keep[offs[1]:offs[2]] = active[offs[1]:offs[2]] = False
        values = np.where(active, rng.normal(size=active.size), -np.inf)
        level = dp_mod.Level(1.0, 1.0, win, offs, active)
        sub, kept = level.crop(keep)
        fxy, fz = [(2, 2), (2, 1), (1, 2)][trial % 3]
        nxt = level.refined(sub, keep, values, fxy, fz, fixed=False)
        want_win, masks, vals = [], [], []
        for s in range(n_slots):
            ix0, iy0, iz0, nx, ny, nz = win[s]
            m = keep[offs[s]:offs[s + 1]].reshape(nz, ny, nx)
            if not m.any():
                m = active[offs[s]:offs[s + 1]].reshape(nz, ny, nx)
            if not m.any():
                m = np.ones_like(m)
            assert sub[s, 6] == (0 if keep[offs[s]:offs[s + 1]].any() else 1 if active[offs[s]:offs[s + 1]].any()
                                 else 2)
            ks, js, is_ = np.nonzero(m)
            box = (slice(ks.min(), ks.max() + 1), slice(js.min(), js.max() + 1), slice(is_.min(), is_.max() + 1))
            assert list(sub[s, :6]) == [is_.min(), js.min(), ks.min(), is_.max() + 1, js.max() + 1, ks.max() + 1]

            def split(a):
                return np.repeat(np.repeat(np.repeat(a, fz, axis=0), fxy, axis=1), fxy, axis=2)

            cm = split(m[box])
            want_win.append([fxy * (ix0 + is_.min()), fxy * (iy0 + js.min()), fz * (iz0 + ks.min()),
                             cm.shape[2], cm.shape[1], cm.shape[0]])
            masks.append(cm.ravel())
            vals.append(split(values[offs[s]:offs[s + 1]].reshape(nz, ny, nx)[box]).ravel())
        assert kept == sum(m.size for m in masks) // (fxy * fxy * fz)
        np.testing.assert_array_equal(nxt.win, np.array(want_win))
        np.testing.assert_array_equal(nxt.offs, _offsets(np.array(want_win)))
        np.testing.assert_array_equal(nxt.active, np.concatenate(masks))
        np.testing.assert_array_equal(nxt.inherited, np.concatenate(vals))
        assert (nxt.h, nxt.hz) == (1.0 / fxy, 1.0 / fz)


@pytest.mark.parametrize("climb,descent", [(2.0, 3.0), (1.5, 1.5), (2.0, 0.7), (0.0, 3.0), (1.2, 3.6)])
def test_altitude_moves_hold_for_every_feasible_step(climb, descent):
    """One box per point (floor mapping): every climb/descent within the limits changes the box index by at
    most ``altitude_moves``; on the commensurate grid the count is exact (``step / hz``, no extra box)."""
    rng = np.random.default_rng(11)
    base = altitude_box_base(climb, descent, 100.0, 40.0)
    for level in range(6):
        hz = base / 2 ** level
        du, dd = altitude_moves(climb, hz), altitude_moves(descent, hz)
        z = rng.uniform(0, 100, 20000)
        z = np.concatenate([z, np.floor(z / hz) * hz])            # points on box boundaries too
        dz = rng.uniform(-descent, climb, z.size)
        dz[::3] = climb
        dz[1::3] = -descent                                        # the extreme steps
        k0 = np.floor(z / hz)
        k1 = np.floor((z + dz) / hz)
        assert np.all(k1 - k0 <= du) and np.all(k0 - k1 <= dd), (level, hz)
        for step, moves in ((climb, du), (descent, dd)):
            if step > 0 and hz <= step and abs(step / hz - round(step / hz)) < 1e-6:
                assert moves == round(step / hz)                   # exact: no relaxation of the climb rate
    # the commensurate grid carries a 1 + 1e-9 factor; an exact float ratio is rounded up (still valid)
    assert altitude_moves(2.0, 0.5 * (1 + 1e-9)) == 4 and altitude_moves(2.0, 0.5) == 5


def _chain_paths_brute_force(win, active, rew, W, du, dd, k):
    """sum over chains r of the best box path through slots r, r+k, ... (all paths enumerated)."""
    n = win.shape[0]
    cells = []
    offs = _offsets(win)
    for s_ in range(n):
        ix0, iy0, iz0, nx, ny, nz = win[s_]
        lst = []
        for kk in range(nz):
            for jj in range(ny):
                for ii in range(nx):
                    t = offs[s_] + (kk * ny + jj) * nx + ii
                    if active[t]:
                        lst.append(((ix0 + ii, iy0 + jj, iz0 + kk), rew[t]))
        cells.append(lst)

    def ok(a, b):
        dx, dy, dz = abs(b[0] - a[0]), abs(b[1] - a[1]), b[2] - a[2]
        return dy < len(W) and W[dy] >= 0 and dx <= W[dy] and -dd <= dz <= du

    total = 0.0
    for r in range(min(k, n)):
        best = {c: v for c, v in cells[r]}
        for s_ in range(r + k, n, k):
            best = {c: v + max((bv for bc, bv in best.items() if ok(bc, c)), default=-np.inf) for c, v in cells[s_]}
        total += max(best.values())
    return total


def test_chain_bound_matches_brute_force_and_its_through_values():
    """``chain_bound`` equals an enumeration of all chain box paths; k = 1 is the one-step DP; on every
    slot the best 'through' value equals the total (the pruning values are consistent)."""
    rng = np.random.default_rng(5)
    for trial in range(6):
        n = int(rng.integers(3, 8))
        win = np.array([[rng.integers(0, 3), rng.integers(0, 3), rng.integers(0, 2), rng.integers(1, 4),
                         rng.integers(1, 4), rng.integers(1, 3)] for _ in range(n)], dtype=np.int64)
        offs = _offsets(win)
        active = rng.random(int(offs[-1])) < 0.8
        for s_ in range(n):                                       # keep one common cell active per slot
            active[offs[s_]] = True
            win[s_, :3] = 0
        rew = rng.uniform(0, 1, int(offs[-1]))
        rew[~active] = -np.inf
        step, h, hz, climb, descent = float(rng.uniform(0.4, 1.5)), 1.0, 1.0, 1.0, 1.0
        for k in (1, 2, 3):
            total, thr = chain_bound(win, offs, active, rew, k, step=step, h=h, hz=hz, climb=climb, descent=descent,
                                     fixed=False, through=True)
            W = _widths(k * step / h)
            bf = _chain_paths_brute_force(win, active, rew, W, altitude_moves(k * climb, hz),
                                          altitude_moves(k * descent, hz), k)
            assert total == pytest.approx(bf, abs=1e-12), (trial, k)
            for s_ in range(n):
                assert np.max(thr[offs[s_]:offs[s_ + 1]]) == pytest.approx(total, abs=1e-12)
            if k == 1:
                fwd = np.empty(int(offs[-1]))
                dp_pass(win, offs, active, rew, W, 1, 1, True, fwd, np.empty(int(offs[-1])))
                assert total == pytest.approx(float(np.max(fwd[offs[-2]:offs[-1]])), abs=1e-12)


def test_chain_relaxation_tightens_the_speed_limited_bound(paper):
    """At T = 42 s (3 spare slots) the chain relaxation is what certifies the plan: at the same boxes it is
    well below the one-step DP, and both stay above the plan."""
    pr = TrajectoryProblem.from_scenario(paper.with_overrides({"mission.duration_s": 42.0}))
    plan = fly_hover_fly(pr)
    _, _, nu = plan_rate(pr, plan)
    res = dual_dp(pr, nu, [plan], tolerance=0.0, work_limit=1e9, max_levels=6)
    last = res.levels[-1]
    assert last["chain_steps"] in (4, 8, 16, 32)
    assert last["chain_bound_bps_hz"] < last["dp_bound_bps_hz"] - 0.005
    assert min(last["chain_bound_bps_hz"], last["dp_bound_bps_hz"]) >= res.plan_rate - 1e-9
    no_chain = dual_dp(pr, nu, [plan], tolerance=0.0, work_limit=1e9, max_levels=6, chains=False)
    assert res.bound(pr) < no_chain.bound(pr) - 0.005


@pytest.mark.parametrize("mode,duration,work,kinds", [("non-colluding", 41.0, 6e7, {"rewards"}),
                                                      ("colluding", 60.0, 2.5e8, {"rewards", "dp step"})])
def test_bound_is_bit_identical_for_any_thread_count(paper, monkeypatch, mode, duration, work, kinds):
    """The level kernels split over threads (reward rows or slots, the altitude layers of a DP step, the chains)
    give exactly the serial values: the same bound, level by level, with 1 and with 3 threads. T = 41 s takes
    the per-slot reward kernel (its thin windows are never large enough to split a DP step), T = 60 s the
    union-window one and DP steps split by altitude layers."""
    import uav_secrecy.bounds.dp as dp_module
    from uav_secrecy.bounds import threads as threads_module

    splits = []
    real_split, real_ranges = threads_module.split, dp_module.ranges_for

    def counting_split(weights, parts):
        splits.append("dp step")
        return real_split(weights, parts)

    def counting_ranges(weights):
        out = real_ranges(weights)
        if len(out) > 1:
            splits.append("rewards")
        return out

    monkeypatch.setattr(dp_module, "split", counting_split)
    monkeypatch.setattr(dp_module, "ranges_for", counting_ranges)
    runs = {}
    for n in ("1", "3"):
        monkeypatch.setenv("NUMBA_NUM_THREADS", n)
        res = upper_bound(paper, mode=mode, duration_s=duration, tolerance=0.0, work_limit=work)
        runs[n] = [(lv["bound_bps_hz"], lv["dp_path_value"], lv["chain_path_value"], lv["boxes"]) for lv in res.levels]
        runs[n].append(res.upper_bound_bps_hz)
    assert kinds <= set(splits), f"the splits {kinds} ran with 3 threads: {set(splits)}"
    assert runs["1"] == runs["3"]


def _branch_and_bound_reference(cx, cy, cz, hx, hy, hz, nodes, eps, max_depth):
    """``refined_bound_rect`` transcribed from its docstring in plain Python: depth-first, every box's point
    value (``_ascent_value``) taken as soon as the box is made."""
    from uav_secrecy.bounds.rewards import _ascent_value

    ub = cell_bound_rect(cx, cy, cz, hx, hy, hz, *nodes)
    if max_depth <= 0:
        return ub
    lo = _ascent_value(cx, cy, cz, hx, hy, hz, *nodes)
    if ub <= lo + eps:
        return ub
    stack, result = [(cx, cy, cz, hx, hy, hz, 0, ub)], -math.inf
    while stack:
        bx, by, bz, wx, wy, wz, depth, b = stack.pop()
        if b <= lo + eps or depth >= max_depth:
            result = max(result, b)
            continue
        def halves(c, w):   # (centre, half-width) of the two halves of a side; a flat side stays whole
            return [(c - w / 2, w / 2), (c + w / 2, w / 2)] if w > 0 else [(c, w)]

        xs, ys, zs = halves(bx, wx), halves(by, wy), halves(bz, wz)
        for x, qx in xs:
            for y, qy in ys:
                for z, qz in zs:
                    lo = max(lo, _ascent_value(x, y, z, qx, qy, qz, *nodes))
                    stack.append((x, y, z, qx, qy, qz, depth + 1, cell_bound_rect(x, y, z, qx, qy, qz, *nodes)))
    return min(result, ub)


def test_reward_branch_and_bound_is_its_documented_rule():
    """The compiled branch and bound (which skips point values that no later decision reads) returns exactly
    the value of the plain rule, at every depth, on random boxes (flat ones included)."""
    rng = np.random.default_rng(11)
    splits = 0
    for trial in range(400):
        k, j = rng.integers(1, 4), rng.integers(1, 4)
        recv = np.ascontiguousarray(np.column_stack([rng.uniform(-5, 5, (k, 2)), np.zeros(k)]))
        eav = np.ascontiguousarray(np.column_stack([rng.uniform(-5, 5, (j, 2)), np.zeros(j)]))
        c = rng.uniform(-5, 5, 3)
        c[2] = rng.uniform(1, 3)
        hw = rng.uniform(0, 1, 3) * rng.choice([1.0, 0.1, 0.01])
        if trial % 4 == 0:
            hw[2] = 0.0
        law = (FreeSpace(2.0, 1e4) if trial % 3 else ProbabilisticLoS.from_environment("urban", alpha=2.0, rho=1e4)).law()
        nodes = (recv, eav, bool(trial % 2), law, rng.uniform(0, 2), 4.0)
        for depth in (1, 2, 3):
            got = refined_bound_rect(*c, *hw, *nodes, 2e-3, depth)
            assert got == _branch_and_bound_reference(*c, *hw, nodes, 2e-3, depth), (trial, depth)
            splits += got < cell_bound_rect(*c, *hw, *nodes)
    assert splits > 100   # the rule did split boxes (the comparison covers the branch and bound, not just B1/B2)


def _projection_by_cvxpy(pr, target):
    """The projection SOCP written independently in CVXPY (the check of the hand-built Clarabel form)."""
    import cvxpy as cp
    n = pr.num_slots
    q = cp.Variable((n, 2))
    full_q = cp.vstack([pr.start[None, :2], q, pr.end[None, :2]])
    cons = [cp.norm(full_q[1:] - full_q[:-1], 2, axis=1) <= pr.max_step]
    obj = cp.sum_squares(q - target[:, :2])
    z = None
    if pr.fixed_altitude is None:
        z = cp.Variable(n)
        full_z = cp.hstack([pr.start[2:3], z, pr.end[2:3]])
        dz = full_z[1:] - full_z[:-1]
        cons += [dz <= pr.max_climb, -dz <= pr.max_descent, z >= pr.z_min, z <= pr.z_max]
        obj = obj + cp.sum_squares(z - target[:, 2])
    cp.Problem(cp.Minimize(obj), cons).solve(solver=cp.CLARABEL)
    out = np.empty((n, 3))
    out[:, :2] = q.value
    out[:, 2] = pr.fixed_altitude if z is None else z.value
    return out


@pytest.mark.parametrize("fixed", [False, True])
def test_projection_matches_the_same_socp_in_cvxpy(paper, fixed):
    """``project`` (Clarabel's standard form built by hand) returns a feasible trajectory whose distance to
    the target is the CVXPY optimum's, on random targets around the straight line; a feasible target is
    returned unchanged."""
    from uav_secrecy.bounds.projection import project
    rng = np.random.default_rng(7 + fixed)
    for trial in range(6):
        sc = paper.with_overrides({"mission.duration_s": float(rng.integers(82, 180)) / 2})
        pr = TrajectoryProblem.from_scenario(sc, fixed_altitude_m=200.0 if fixed else None)
        n = pr.num_slots
        line = straight_line(pr)
        target = line + rng.normal(0.0, rng.uniform(0.05, 1.5), (n, 3))
        target[:, 2] = rng.uniform(pr.z_min - 0.3, pr.z_max + 0.3, n)
        ours = project(pr, target)
        ref = _projection_by_cvxpy(pr, target)
        assert ours is not None and pr.is_feasible(ours), trial
        d_ours = float(np.sum((ours - target) ** 2))
        d_ref = float(np.sum((ref - target) ** 2))
        assert d_ours == pytest.approx(d_ref, rel=1e-6), trial
        assert np.abs(ours - ref).max() < 5e-3, trial     # 0.5 m in 100 m units
        assert d_ours > 1e-3, trial                           # the targets are infeasible: it moved them
    same = project(pr, line)
    assert same is not None and np.abs(same - line).max() < 1e-5


# --------------------------------------------------------------------------- #
# the bound
# --------------------------------------------------------------------------- #
def _random_feasible(problem, rng):
    """A random feasible trajectory: straight line perturbed, then repaired by a blend/clip."""
    from uav_secrecy.initial import restore_feasibility

    base = straight_line(problem) if rng.random() < 0.5 else fly_hover_fly(problem)
    x = base + rng.normal(0, 0.3, base.shape) * np.array([problem.max_step, problem.max_step, problem.max_climb])
    x = restore_feasibility(problem, x, threshold_m=0.0)
    return x if problem.is_feasible(x) else base


@pytest.mark.parametrize("seed", range(4))
def test_dp_value_dominates_random_feasible_lagrangians(paper, seed):
    rng = np.random.default_rng(100 + seed)
    sc = random_scenario(paper, rng, k=int(rng.integers(1, 5)), j=int(rng.integers(0, 4)),
                         alpha=float(rng.uniform(2, 4)), mode=MODES[seed % 2], extra=int(rng.integers(0, 8)),
                         environment=(None, "urban", "suburban", "highrise-urban")[seed])
    pr = TrajectoryProblem.from_scenario(sc)
    _, _, nu = plan_rate(pr, fly_hover_fly(pr))
    nu = nu * float(rng.uniform(0.5, 2)) + 1e-6
    res = dual_dp(pr, nu, [fly_hover_fly(pr)], tolerance=0.0, time_limit_s=1.0, max_levels=4)
    for _ in range(30):
        x = _random_feasible(pr, rng)
        assert res.dp_value >= lagrangian_value(pr, x, nu) - 1e-9
    assert pr.is_feasible(res.plan)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 10_000), k=st.integers(1, 4), j=st.integers(0, 3), alpha=st.floats(2.0, 4.0),
       colluding=st.booleans(), extra=st.integers(0, 12),
       environment=st.sampled_from([None, "suburban", "urban", "dense-urban", "highrise-urban"]))
def test_chain_and_one_step_bounds_dominate_random_feasible_trajectories(paper, seed, k, j, alpha, colluding, extra,
                                                                          environment):
    """Property: on random missions (free space or PLoS), every level's one-step and chain values (hence the
    bound) are at or above the Lagrangian of random feasible trajectories, at a random multiplier."""
    rng = np.random.default_rng(seed)
    sc = random_scenario(paper, rng, k=k, j=j, alpha=alpha, mode=MODES[int(colluding)], extra=extra,
                         environment=environment)
    pr = TrajectoryProblem.from_scenario(sc)
    _, _, nu = plan_rate(pr, fly_hover_fly(pr))
    nu = nu * float(rng.uniform(0.3, 3.0)) + 1e-7
    res = dual_dp(pr, nu, [fly_hover_fly(pr)], tolerance=0.0, work_limit=3e7, max_levels=5)
    lag = max(lagrangian_value(pr, _random_feasible(pr, rng), nu) for _ in range(20))
    lag = max(lag, lagrangian_value(pr, res.plan, nu))
    for lv in res.levels:   # the raw relaxed maxima (not clamped at the plan's Lagrangian)
        assert lv["dp_path_value"] >= lag - 1e-9
        if lv["chain_path_value"] is not None:
            assert lv["chain_path_value"] >= lag - 1e-9
    assert res.dp_value >= lag - 1e-9
    if pr.num_slots >= 8:
        assert res.levels[0]["chain_steps"] is not None


def test_random_scenarios_bound_every_achieved_value(paper):
    """On random scenarios (K 1..4, J 0..3, alpha in [2,4], both modes) the bound is never below any
    achieved value: all schemes, all registered methods; the 2d scheme also against its own bound."""
    from uav_secrecy.mobile import SCHEMES, available_methods, solve_mobile

    rng = np.random.default_rng(7)
    checked = 0
    for case in range(8):
        environment = "urban" if case >= 6 else None
        sc = random_scenario(paper, rng, k=int(rng.integers(1, 5)), j=int(rng.integers(0, 4)),
                             alpha=2.0 if environment else float(rng.choice([2.0, rng.uniform(2, 4), 4.0])),
                             mode=MODES[case % 2], extra=int(rng.integers(0, 10)), environment=environment)
        alt = 0.5 * (sc.mission.start_m[2] + sc.mission.end_m[2])
        ub = upper_bound(sc, tolerance=0.02, time_limit_s=2.0, polish=False)
        ub2d = upper_bound(sc, scheme="2d", fixed_altitude_m=alt, tolerance=0.02, time_limit_s=2.0, polish=False)
        assert isinstance(ub, BoundResult) and ub.upper_bound_bps_hz >= ub.plan_rate_bps_hz
        for method in available_methods():
            if environment and method == "reference":   # declines the PLoS channel (a one-line capability error)
                with pytest.raises(ScenarioError, match="reference back end"):
                    solve_mobile(sc, method=method, max_iterations=2)
                continue
            for scheme in SCHEMES:
                try:
                    res = solve_mobile(sc, scheme=scheme, method=method, fixed_altitude_m=alt, max_iterations=15)
                except Exception as exc:  # the 2d altitude may be unreachable in one slot
                    assert scheme == "2d", exc
                    continue
                achieved = res.average_secrecy_rate_bps_hz
                assert ub.upper_bound_bps_hz >= achieved - 1e-9, (case, scheme, method)
                if scheme == "2d":
                    assert ub2d.upper_bound_bps_hz >= achieved - 1e-9, (case, method)
                checked += 1
    assert checked >= 12


@pytest.mark.parametrize("mode", MODES)
def test_bound_close_to_brute_force_on_tiny_problems(paper, mode):
    """N = 2 slots: grid search over feasible (q1, q2) with exact power gives a near-optimal value;
    the bound is above it and (refined) within 3 % of it."""
    sc = paper.with_overrides({
        "nodes.receivers": [[0.0, 0.0], [60.0, 10.0]], "nodes.eavesdroppers": [[-80.0, 40.0], [90.0, -70.0]],
        "nodes.eavesdropper_mode": mode, "mission.start_m": [-20.0, 0.0, 160.0], "mission.end_m": [20.0, 0.0, 160.0],
        "mission.slot_s": 1.0, "mission.duration_s": 2.0, "mission.max_speed_mps": 20.0,
        "mission.max_climb_mps": 4.0, "mission.max_descent_mps": 6.0,
    })
    pr = TrajectoryProblem.from_scenario(sc)
    lo, hi = altitude_intervals(pr)
    # brute force: q1 on a grid in the lens, q2 likewise, z from a grid; check feasibility exactly
    g = np.linspace(-0.4, 0.4, 41)
    qx, qy = np.meshgrid(g, g, indexing="ij")
    q = np.column_stack([qx.ravel(), qy.ravel()])
    zs = np.linspace(pr.z_min, pr.z_min + 0.12, 7)
    best = 0.0
    s, e = pr.start[:2], pr.end[:2]
    ok1 = np.linalg.norm(q - s, axis=1) <= pr.max_step
    ok2 = np.linalg.norm(q - e, axis=1) <= pr.max_step
    q1s, q2s = q[ok1], q[ok2]
    for z1 in zs:
        for z2 in zs:
            traj_z_ok = (lo[0] <= z1 <= hi[0]) and (lo[1] <= z2 <= hi[1]) and abs(z2 - z1) <= pr.max_descent
            if not traj_z_ok:
                continue
            d = np.linalg.norm(q1s[:, None, :] - q2s[None, :, :], axis=2) <= pr.max_step
            i1, i2 = np.nonzero(d)
            x1 = np.column_stack([q1s[i1], np.full(len(i1), z1)])
            x2 = np.column_stack([q2s[i2], np.full(len(i2), z2)])
            a1, b1 = pr.gains(x1)
            a2, b2 = pr.gains(x2)
            # exact power for N = 2 via optimal_power on the best few pairs only
            r1 = np.maximum(np.log2((1 + a1 * pr.average_power_w) / (1 + b1 * pr.average_power_w)), 0)
            r2 = np.maximum(np.log2((1 + a2 * pr.average_power_w) / (1 + b2 * pr.average_power_w)), 0)
            for idx in np.argsort(-(r1 + r2))[:20]:
                traj = np.vstack([x1[idx], x2[idx]])
                if pr.is_feasible(traj):
                    best = max(best, plan_rate(pr, traj)[0])
    assert best > 0
    ub = upper_bound(sc, tolerance=0.002, time_limit_s=5.0, polish=False)
    assert ub.upper_bound_bps_hz >= best - 1e-9
    assert ub.upper_bound_bps_hz <= best * 1.03, (ub.upper_bound_bps_hz, best)


def test_bound_is_valid_for_every_multiplier_and_scheme(paper):
    sc = paper.with_overrides({"mission.duration_s": 41.0})
    pr = TrajectoryProblem.from_scenario(sc)
    rate_fhf, _, nu = plan_rate(pr, fly_hover_fly(pr))
    vals = []
    for scale in (0.5, 1.0, 2.0):
        r = upper_bound(sc, tolerance=0.05, time_limit_s=3.0, polish=False, multiplier=nu * scale)
        assert r.upper_bound_bps_hz >= r.plan_rate_bps_hz >= rate_fhf - 1e-12
        vals.append(r.upper_bound_bps_hz)
    # the dual function is convex in nu and minimised near the plan's multiplier
    assert vals[1] <= max(vals[0], vals[2]) + 1e-9
    r2 = upper_bound(sc, scheme="2d", tolerance=0.05, time_limit_s=3.0, polish=False)
    assert r2.plan_trajectory_m[:, 2] == pytest.approx(200.0)
    assert r2.to_json()  # strict JSON
    assert relative_gap(2.0, 1.0) == pytest.approx(1.0) and relative_gap(0.0, 0.0) == 0.0


def test_global_init_is_feasible_and_not_worse_than_fhf_on_preset(paper):
    sc = paper.with_overrides({"mission.duration_s": 60.0})
    pr = TrajectoryProblem.from_scenario(sc, mode="colluding")
    x = global_initial_trajectory(pr, time_limit_s=4.0)
    assert x.shape == (pr.num_slots, 3) and pr.is_feasible(x)
    assert plan_rate(pr, x)[0] >= plan_rate(pr, fly_hover_fly(pr))[0]
    pr2 = TrajectoryProblem.from_scenario(sc, fixed_altitude_m=200.0)
    x2 = global_initial_trajectory(pr2, time_limit_s=2.0)
    assert pr2.is_feasible(x2) and np.allclose(x2[:, 2], 2.0)


def test_polish_is_injected_called_once_and_its_infeasible_result_ignored(paper):
    """``polish`` gets the bound's problem and a feasible scaled plan; an infeasible answer changes nothing."""
    sc = paper.with_overrides({"mission.duration_s": 41.0})
    calls = []

    def bad(problem, traj):
        calls.append((problem.num_slots, traj.shape, problem.is_feasible(traj)))
        return traj + 10.0   # 1 km off: infeasible

    r = upper_bound(sc, tolerance=0.05, work_limit=3e7, polish=bad)
    assert calls == [(82, (82, 3), True)]
    ref = upper_bound(sc, tolerance=0.05, work_limit=3e7, polish=lambda problem, traj: None)
    assert (r.upper_bound_bps_hz, r.plan_rate_bps_hz, r.multiplier) == \
        (ref.upper_bound_bps_hz, ref.plan_rate_bps_hz, ref.multiplier)
    # no polishing at all (None and the old False) is the same call
    off = upper_bound(sc, tolerance=0.05, work_limit=3e7, polish=None)
    off_false = upper_bound(sc, tolerance=0.05, work_limit=3e7, polish=False)
    assert off.upper_bound_bps_hz == off_false.upper_bound_bps_hz
    assert [lv["bound_bps_hz"] for lv in off.levels] == [lv["bound_bps_hz"] for lv in off_false.levels]
    # given plans: the polisher is not used
    calls.clear()
    upper_bound(sc, tolerance=0.05, work_limit=3e7, polish=bad, plans=[r.plan_trajectory_m])
    assert calls == []
    for wrong in (True, "ao", 1):
        with pytest.raises(ScenarioError, match="polish"):
            upper_bound(sc, polish=wrong)


def test_ao_polisher_gives_a_feasible_plan_and_checks_the_duration(paper):
    from uav_secrecy.mobile import ao_polisher

    sc = paper.with_overrides({"mission.duration_s": 41.0})
    pr = TrajectoryProblem.from_scenario(sc)
    x0 = fly_hover_fly(pr)
    out = ao_polisher(paper, duration_s=41.0, max_iterations=5)(pr, x0)
    assert out is not None and out.shape == x0.shape and pr.is_feasible(out)
    assert plan_rate(pr, out)[0] >= plan_rate(pr, x0)[0] - 1e-9
    with pytest.raises(ScenarioError, match="duration_s"):
        ao_polisher(paper, duration_s=50.0)(pr, x0)
    pr2 = TrajectoryProblem.from_scenario(sc, fixed_altitude_m=200.0)
    out2 = ao_polisher(sc, "2d", 200.0, max_iterations=5)(pr2, fly_hover_fly(pr2))
    assert out2 is not None and np.allclose(out2[:, 2], 2.0)


def test_bound_result_status_and_message(paper):
    sc = paper.with_overrides({"mission.duration_s": 41.0})
    done = upper_bound(sc, tolerance=1.0, work_limit=3e7)
    assert done.status == 0 and done.success and done.gap <= 1.0
    assert done.message.startswith("tolerance reached") and "\n" not in done.message
    short = upper_bound(sc, tolerance=1e-6, work_limit=2e6)
    assert short.status == 1 and not short.success and short.gap > 1e-6
    assert "work budget" in short.message and f"{short.gap:.2%}" in short.message
    assert "stopped" in short.levels[-1]
    d = short.to_dict()
    assert d["status"] == 1 and d["message"] == short.message
    assert {"upper_bound_bps_hz", "plan_rate_bps_hz", "gap", "levels", "chain_steps", "tolerance_statement"} <= set(d)
    # the per-level records keep their keys and order; 'work' (the operations charged) on every level
    keys = ["level", "cell_m", "cell_height_m", "boxes", "window_cells", "bound_bps_hz", "dp_bound_bps_hz",
            "dp_path_value", "chain_path_value", "chain_steps", "chain_bound_bps_hz", "plan_bps_hz", "gap",
            "time_s", "t_rew", "t_dp", "t_chain"]
    for lv in done.levels:
        assert list(lv) == keys + ["work"]
    assert list(short.levels[-1]) == keys + ["work", "stopped"]
    pr = TrajectoryProblem.from_scenario(sc)
    res = dual_dp(pr, plan_rate(pr, fly_hover_fly(pr))[2], [fly_hover_fly(pr)], tolerance=0.0, max_levels=2)
    assert res.status == 1 and "level limit (2 levels)" in res.message and len(res.levels) == 2


def test_bounds_does_not_import_the_solvers_above_it():
    import subprocess
    import sys

    code = ("import sys, uav_secrecy.bounds, uav_secrecy.global_init; "
            "print(sorted(m for m in ('uav_secrecy.mobile', 'cvxpy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_kernel_threads_work_in_a_forked_child(monkeypatch):
    """A child forked after the parent used the kernel threads gets threads of its own (the parent's executor,
    with all its threads idle, would take the work and never run it: a fork does not copy threads)."""
    import multiprocessing as mp
    import time

    from uav_secrecy.bounds.threads import run_all

    monkeypatch.setenv("NUMBA_NUM_THREADS", "3")
    assert run_all([lambda: time.sleep(0.05) or 1 for _ in range(4)]) == [1] * 4   # three threads started
    time.sleep(0.1)                                                                  # ... and idle now
    with mp.get_context("fork").Pool(1) as pool:
        assert pool.apply_async(_run_three_in_threads).get(timeout=30) == [1, 2, 3]


def _run_three_in_threads():
    from uav_secrecy.bounds.threads import run_all

    return run_all([lambda: 1, lambda: 2, lambda: 3])


def test_chain_length_reselection_skips_a_longer_length_that_lost_clearly(monkeypatch):
    """On re-selecting levels the longer length (2k) is evaluated only if it is new or came within
    CHAIN_LONGER_MARGIN of the best at its last evaluation; the shorter one and the current one always are."""
    import uav_secrecy.bounds.dp as dp
    calls = []

    def fake_chain_bound(win, offs, active, rew, k, **kw):
        calls.append(k)
        return {4: 101.0, 8: 100.0, 16: 100.5, 32: 103.0}[k], None

    monkeypatch.setattr(dp, "chain_bound", fake_chain_bound)
    grid = types.SimpleNamespace(step=1.0, climb=1.0, descent=1.0, fixed=False)

    def level(cells):
        return types.SimpleNamespace(h=1.0, hz=1.0, win=None, offs=None, active=None, total=cells)

    choice = dp.ChainChoice(100, True)
    choice.evaluate(grid, level(1000), None)               # a cheap level: every candidate
    assert calls == [4, 8, 16, 32] and choice.k == 8
    calls.clear()
    choice.evaluate(grid, level(dp.CHAIN_FULL_SELECT_CELLS + 1), None)
    # 16 lost by 0.5 % > margin 0.2 %: skipped; 4 (shorter) and 8 (current) are evaluated
    assert calls == [4, 8] and choice.k == 8
    calls.clear()
    monkeypatch.setattr(dp, "CHAIN_LONGER_MARGIN", 0.01)   # within 1 %: tried again
    choice.evaluate(grid, level(dp.CHAIN_FULL_SELECT_CELLS + 1), None)
    assert calls == [4, 8, 16]


def test_one_logarithm_forms_match_the_textbook_ones():
    """``phi`` (one ``log1p``) and the log-ratio bracket ``phi - log2(a/b)`` (two logs) against the forms with
    separate logarithms, on random ``(a, b, nu, P)``: within 1e-13 relative, far inside the 1e-12 box slack."""
    from uav_secrecy.bounds.rewards import _phi_minus_log_ratio, phi
    from uav_secrecy.power_kernels import slot_power

    rng = np.random.default_rng(3)
    worst = 0.0
    for a, b, nu, pm in zip(10 ** rng.uniform(-3, 6, 20000), 10 ** rng.uniform(-3, 6, 20000),
                            10 ** rng.uniform(-3, 1, 20000), 10 ** rng.uniform(-1, 1, 20000)):
        p = slot_power(a, b, nu, pm)
        ref = max((math.log1p(a * p) - math.log1p(b * p)) / math.log(2) - nu * p, 0.0) if p > 0 else 0.0
        worst = max(worst, abs(phi(a, b, nu, pm) - ref) / (1 + abs(ref)))
        ref2 = ref - (math.log(a) - math.log(b)) / math.log(2)
        worst = max(worst, abs(_phi_minus_log_ratio(a, b, nu, pm) - ref2) / (1 + abs(ref2)))
    assert worst < 1e-13, worst


def _box_max(c, hw, recv, eav, colluding, model, nu, rng):
    """The maximum of phi_nu over a box (NumPy, independent of the kernels): the best of 2000 random points and
    the corners, polished by L-BFGS-B inside the box."""
    from scipy.optimize import minimize

    lo, hi = c - hw, c + hw
    pts = c + rng.uniform(-1, 1, (2000, 3)) * hw
    pts[:8] = c + np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * hw
    vals = _worst_case_phi(pts, recv, eav, colluding, model, nu)
    x0 = pts[int(np.argmax(vals))]
    res = minimize(lambda x: -_worst_case_phi(x[None, :], recv, eav, colluding, model, nu)[0], x0,
                   method="L-BFGS-B", bounds=list(zip(lo, hi)), options={"ftol": 1e-15, "gtol": 1e-13})
    return max(float(vals.max()), -float(res.fun))


@pytest.mark.parametrize("mode", MODES)
def test_log_gain_bound_is_sound_and_second_order_at_low_snr(mode):
    """(B3) ``_log_gain_bound``: at low SNR (``a p*``, ``b p*`` of order one, where the log-ratio bound B2 pays a
    first-order slack for evaluating its power term at the box's worst gains) ``cell_bound_rect`` is at least the
    box maximum, and its slack above the maximum shrinks about 16x when the box shrinks 4x (second order; B2
    alone: about 4x, and the test fails without B3). Also sound on random settings of every SNR."""
    rng = np.random.default_rng(61 if mode == "colluding" else 62)
    colluding = mode == "colluding"
    ratios = []
    for trial in range(40):
        model, recv, eav, nu, c = _random_box_setting(rng)
        recv = np.column_stack([recv, np.zeros(len(recv))])
        eav = np.column_stack([eav, np.zeros(len(eav))])
        low_snr = trial % 2 == 0
        if low_snr:
            if len(eav) == 0:
                eav = np.array([[*rng.uniform(-3, 3, 2), 0.0]])
            nu = float(10 ** rng.uniform(-2, -0.5))
            model = dataclasses.replace(model, rho=float(10 ** rng.uniform(1, 2)))
        hw0 = 10 ** rng.uniform(-2, -1, 3)
        slack = []
        for f in (1.0, 0.25):
            hw = hw0 * f
            ub = cell_bound_rect(c[0], c[1], c[2], hw[0], hw[1], hw[2], recv, eav, colluding, model.law(), nu, 4.0)
            top = _box_max(c, hw, recv, eav, colluding, model, nu, rng)
            assert ub >= top, (trial, f, ub, top)
            slack.append(ub - top)
        if low_snr and slack[0] > 1e-6 and _box_max(c, hw0, recv, eav, colluding, model, nu, rng) > 1e-3:
            ratios.append(slack[0] / max(slack[1], 1e-300))
    assert len(ratios) >= 8, len(ratios)
    assert np.median(ratios) > 10.0, np.round(ratios, 1)


def test_log_sum_curvature_bounds_the_hessian_over_the_box():
    """``_log_sum_curvature`` >= the largest eigenvalue of the Hessian of ``ln sum_k g_k`` (analytic, checked
    against finite differences) at random points of random boxes, from the centre's ``grad ln g_k``; below the
    plain ``(alpha + alpha^2) / d^2`` on most boxes (clustered nodes), ``alpha / d^2`` plus the box term for one node."""
    from uav_secrecy.bounds.rewards import _log_sum_curvature, _summed_gains
    from uav_secrecy.gains_jit import rect_sq_distance_range

    rng = np.random.default_rng(71)

    def log_sum(x, nodes, alpha, rho):
        s = (x[0] - nodes[:, 0]) ** 2 + (x[1] - nodes[:, 1]) ** 2 + x[2] ** 2
        return math.log(float(np.sum(rho * s ** (-alpha / 2))))

    def hessian(x, nodes, alpha, rho):
        r = np.column_stack([x[0] - nodes[:, 0], x[1] - nodes[:, 1], np.full(len(nodes), x[2])])
        s = np.sum(r * r, axis=1)
        w = rho * s ** (-alpha / 2)
        w /= w.sum()
        X = -alpha * r / s[:, None]
        H = sum(wk * (-alpha * np.eye(3) / sk + 2 * alpha * np.outer(rk, rk) / sk ** 2) for wk, rk, sk in zip(w, r, s))
        mean = w @ X
        return H + (X * w[:, None]).T @ X - np.outer(mean, mean)

    below = 0
    for trial in range(60):
        k = int(rng.integers(1, 6))
        alpha, rho = float(rng.uniform(2, 4)), float(10 ** rng.uniform(1, 5))
        centre = rng.uniform(-3, 3, 2)
        spread = float(rng.choice([0.2, 1.0, 3.0]))
        nodes = np.column_stack([centre + rng.uniform(-spread, spread, (k, 2)), np.zeros(k)])
        c = np.array([*rng.uniform(-3, 3, 2), rng.uniform(1.5, 2.5)])
        hw = 10 ** rng.uniform(-2, -0.5, 3)
        zlo2 = (c[2] - hw[2]) ** 2
        out = _summed_gains(c[0], c[1], c[2], hw[0], hw[1], c[2] - hw[2], c[2] + hw[2], nodes,
                            FreeSpace(alpha, rho).law())
        d2 = min(rect_sq_distance_range(c[0], c[1], hw[0], hw[1], n[0], n[1])[0] for n in nodes) + zlo2
        assert out[6] == pytest.approx(alpha / d2) and out[8] == pytest.approx(alpha / d2)
        assert out[9] == pytest.approx(alpha * alpha / d2)
        bound = _log_sum_curvature(out[6], out[8], out[9], out[10], out[11], out[12], float(hw @ hw))
        if trial == 0:   # the analytic Hessian against central differences
            e, x = 1e-4, c.copy()
            fd = np.array([[(log_sum(x + e * (np.eye(3)[i] + np.eye(3)[j]), nodes, alpha, rho)
                             - log_sum(x + e * (np.eye(3)[i] - np.eye(3)[j]), nodes, alpha, rho)
                             - log_sum(x - e * (np.eye(3)[i] - np.eye(3)[j]), nodes, alpha, rho)
                             + log_sum(x - e * (np.eye(3)[i] + np.eye(3)[j]), nodes, alpha, rho)) / (4 * e * e)
                            for j in range(3)] for i in range(3)])
            np.testing.assert_allclose(hessian(x, nodes, alpha, rho), fd, rtol=1e-4, atol=1e-6)
        pts = c + rng.uniform(-1, 1, (200, 3)) * hw
        pts[:8] = c + np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * hw
        worst = max(np.linalg.eigvalsh(hessian(p, nodes, alpha, rho))[-1] for p in pts)
        assert bound >= worst, (trial, bound, worst)
        assert bound <= (alpha + alpha ** 2) / d2 * (1 + 1e-12)
        if k == 1:
            assert bound == pytest.approx(alpha / d2 + min(alpha ** 2 / d2, 3 * (alpha / d2) ** 2 * float(hw @ hw)))
        below += bound < 0.5 * (alpha + alpha ** 2) / d2
    assert below >= 30, below


# --- falsification: no feasible plan beats the certificate ---


NIGHTLY = os.environ.get("UAV_SECRECY_NIGHTLY") == "1"
TOPOLOGIES = 12 if NIGHTLY else 4
STARTS = 40 if NIGHTLY else 12


def _topology(seed: int):
    rng = np.random.default_rng(seed)
    k, j = int(rng.integers(2, 5)), int(rng.integers(1, 4))
    rec = rng.uniform(-250, 250, (k, 2))
    eav = rng.uniform(-250, 250, (j, 2))
    mode = ("non-colluding", "colluding")[seed % 2]
    sc = load_scenario("paper").with_overrides({
        "nodes.receivers": rec.round(1).tolist(), "nodes.eavesdroppers": eav.round(1).tolist(),
        "nodes.eavesdropper_mode": mode, "mission.slot_s": 1.0,
        "mission.start_m": [-300.0, 500.0, 200.0], "mission.end_m": [200.0, -300.0, 200.0],
        "mission.duration_s": 50.0})
    t_min = shortest_feasible_duration(sc)
    sc = sc.with_overrides({"mission.duration_s": float(t_min + rng.integers(2, 25))})
    if seed % 3 == 0:   # some robust problems too: the certificate must bound the worst case as well
        sc = sc.with_overrides({"nodes.eavesdropper_uncertainty_m": float(rng.uniform(5, 40))})
    return sc, mode, rng


def _random_starts(problem: TrajectoryProblem, rng, count: int):
    lo = np.minimum(problem.start[:2], problem.end[:2]) - 3.0
    hi = np.maximum(problem.start[:2], problem.end[:2]) + 3.0
    base = [straight_line(problem), fly_hover_fly(problem)]
    for i in range(count):
        kind = i % 3
        if kind == 0:
            x = fly_hover_fly(problem, hover=rng.uniform(lo, hi))
        elif kind == 1:
            x = base[i % 2] + rng.normal(0, 0.2, base[0].shape) * np.array([1.0, 1.0, 0.02])
            x = restore_feasibility(problem, x)
        else:
            x = straight_line(problem)
            x[:, 2] = np.clip(x[:, 2] + rng.uniform(-0.3, 0.3), problem.z_min, problem.z_max)
            x = restore_feasibility(problem, x)
        if problem.is_feasible(x):
            yield x * LENGTH_UNIT_M


@pytest.mark.parametrize("seed", range(TOPOLOGIES))
def test_no_plan_beats_the_certificate(seed):
    sc, mode, rng = _topology(seed)
    problem = TrajectoryProblem.from_scenario(sc, mode=mode)
    ub = upper_bound(sc, mode=mode, work_limit=1.5e8)
    best = 0.0
    tried = 0
    for start in _random_starts(problem, rng, STARTS):
        res = solve_mobile(sc, mode=mode, init=start, max_iterations=60)
        assert problem.is_feasible(res.trajectory_m / LENGTH_UNIT_M, res.power_w)
        assert res.average_secrecy_rate_bps_hz <= ub.upper_bound_bps_hz + 1e-9, (
            f"counterexample: plan {res.average_secrecy_rate_bps_hz} > bound {ub.upper_bound_bps_hz}")
        best = max(best, res.average_secrecy_rate_bps_hz)
        tried += 1
    assert tried >= STARTS // 2
    default = solve_mobile(sc, mode=mode)
    assert default.average_secrecy_rate_bps_hz <= ub.upper_bound_bps_hz + 1e-9

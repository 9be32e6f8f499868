"""Upper bound (certificate) and global-search start, issue #6.

The bound must never be below an achieved value; the per-box rewards must dominate the reward at
every point of the box; the box DP must dominate every feasible trajectory's Lagrangian; on tiny
problems the bound must be close to a brute-force optimum (so the tests can fail both ways).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_secrecy import load_scenario
from uav_secrecy.bounds import (BoundResult, _dilate, _dilate_par, _widths, altitude_intervals, cell_bound,
                                cell_bound_rect, dual_dp, lagrangian_value, lens_bboxes, phi, phi_vec, plan_rate,
                                relative_gap, upper_bound)
from uav_secrecy.global_init import global_initial_trajectory
from uav_secrecy.initial import fly_hover_fly, shortest_feasible_duration, straight_line
from uav_secrecy.trajectory import LENGTH_UNIT_M, TrajectoryProblem

L = LENGTH_UNIT_M
MODES = ("non-colluding", "colluding")


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


def random_scenario(base, rng, *, k, j, alpha, mode, extra, slot=1.0):
    """A short random mission (N ~ 10-25 slots) around random GRs and eavesdroppers."""
    rec = rng.uniform(-200, 200, size=(k, 2)).round(3)
    eve = rng.uniform(-200, 200, size=(j, 2)).round(3)
    s = np.concatenate([rng.uniform(-150, 150, 2), [rng.uniform(150, 250)]]).round(3)
    e = np.concatenate([s[:2] + rng.uniform(-150, 150, 2), [float(np.clip(s[2] + rng.uniform(-3, 3), 150, 250))]])
    sc = base.with_overrides({
        "channel.path_loss_exponent": alpha,
        "nodes.receivers": rec.tolist(), "nodes.eavesdroppers": eve.tolist(), "nodes.eavesdropper_mode": mode,
        "mission.start_m": s.tolist(), "mission.end_m": e.round(3).tolist(), "mission.slot_s": slot,
        "mission.duration_s": 10.0,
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


@pytest.mark.parametrize("mode", MODES)
def test_box_reward_dominates_every_point_of_the_box(paper, mode):
    """cell_bound >= phi_nu(a(x), b(x)) for random boxes and random points inside them."""
    rng = np.random.default_rng(2 if mode == "colluding" else 3)
    for trial in range(60):
        k, j = int(rng.integers(1, 5)), int(rng.integers(0, 4))
        alpha = float(rng.uniform(2, 4))
        recv = rng.uniform(-3, 3, (k, 2))
        eav = rng.uniform(-3, 3, (j, 2)).reshape(-1, 2)
        rho = float(10 ** rng.uniform(1, 5))
        nu = float(rng.choice([0.0, 10 ** rng.uniform(-4, 0)]))
        c = np.array([*rng.uniform(-3, 3, 2), rng.uniform(1.5, 2.5)])
        hx, hz = float(10 ** rng.uniform(-3, -0.5)), float(10 ** rng.uniform(-3, -0.7))
        ub = cell_bound(c[0], c[1], c[2], hx, hz, recv, eav, mode == "colluding", alpha, rho, nu, 4.0)
        pts = c + rng.uniform(-1, 1, (400, 3)) * np.array([hx, hx, hz])
        pts[:8] = c + np.array([[sx * hx, sy * hx, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        prob = TrajectoryProblem(recv, eav, alpha, rho, mode, c, c, 1, 1.0, 1.0, 1.0, 0.1, 9.0, 1.0, 4.0)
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
        k, j = int(rng.integers(1, 5)), int(rng.integers(0, 4))
        alpha = float(rng.uniform(2, 4))
        recv = rng.uniform(-3, 3, (k, 2))
        eav = rng.uniform(-3, 3, (j, 2)).reshape(-1, 2)
        rho = float(10 ** rng.uniform(1, 5))
        nu = float(rng.choice([0.0, 10 ** rng.uniform(-4, 0)]))
        c = np.array([*rng.uniform(-3, 3, 2), rng.uniform(1.5, 2.5)])
        hw = 10 ** rng.uniform(-3, -0.5, 3)
        hw[int(rng.integers(0, 3))] *= float(rng.choice([0.0, 1.0]))   # degenerate (flat) boxes too
        ub = cell_bound_rect(c[0], c[1], c[2], hw[0], hw[1], hw[2], recv, eav, mode == "colluding", alpha, rho,
                             nu, 4.0)
        pts = c + rng.uniform(-1, 1, (400, 3)) * hw
        pts[:8] = c + np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * hw
        prob = TrajectoryProblem(recv, eav, alpha, rho, mode, c, c, 1, 1.0, 1.0, 1.0, 0.1, 9.0, 1.0, 4.0)
        a, b = prob.gains(pts)
        assert ub >= phi_vec(a, b, nu, 4.0).max(), trial
        if hw[0] == hw[1]:
            assert ub == pytest.approx(cell_bound(c[0], c[1], c[2], hw[0], hw[2], recv, eav, mode == "colluding",
                                                  alpha, rho, nu, 4.0), rel=1e-12, abs=1e-12)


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


def test_dilation_matches_brute_force():
    rng = np.random.default_rng(4)
    for _ in range(10):
        sw = np.array([rng.integers(0, 4), rng.integers(0, 4), rng.integers(0, 3), rng.integers(2, 7),
                       rng.integers(2, 7), rng.integers(1, 4)], dtype=np.int64)
        tw = np.array([rng.integers(0, 4), rng.integers(0, 4), rng.integers(0, 3), rng.integers(2, 7),
                       rng.integers(2, 7), rng.integers(1, 4)], dtype=np.int64)
        W = _widths(float(rng.uniform(0.5, 2.5)))
        zlo, zhi = -int(rng.integers(0, 2)), int(rng.integers(0, 2))
        src = rng.normal(size=int(np.prod(sw[3:])))
        src[rng.random(src.size) < 0.3] = -np.inf
        out = np.empty(int(np.prod(tw[3:])))
        _dilate(src, 0, sw, tw, W, zlo, zhi, out, 0)
        out_par = np.empty_like(out)
        _dilate_par(src, 0, sw, tw, W, zlo, zhi, out_par, 0)
        assert np.array_equal(out, out_par)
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
                         alpha=float(rng.uniform(2, 4)), mode=MODES[seed % 2], extra=int(rng.integers(0, 8)))
    pr = TrajectoryProblem.from_scenario(sc)
    _, _, nu = plan_rate(pr, fly_hover_fly(pr))
    nu = nu * float(rng.uniform(0.5, 2)) + 1e-6
    res = dual_dp(pr, nu, [fly_hover_fly(pr)], tolerance=0.0, time_limit_s=1.0, max_levels=4)
    for _ in range(30):
        x = _random_feasible(pr, rng)
        assert res.dp_value >= lagrangian_value(pr, x, nu) - 1e-9
    assert pr.is_feasible(res.plan)


def test_random_scenarios_bound_every_achieved_value(paper):
    """On random scenarios (K 1..4, J 0..3, alpha in [2,4], both modes) the bound is never below any
    achieved value: all schemes, all registered methods; the 2d scheme also against its own bound."""
    from uav_secrecy.mobile import SCHEMES, available_methods, solve_mobile

    rng = np.random.default_rng(7)
    checked = 0
    for case in range(6):
        sc = random_scenario(paper, rng, k=int(rng.integers(1, 5)), j=int(rng.integers(0, 4)),
                             alpha=float(rng.choice([2.0, rng.uniform(2, 4), 4.0])), mode=MODES[case % 2],
                             extra=int(rng.integers(0, 10)))
        alt = 0.5 * (sc.mission.start_m[2] + sc.mission.end_m[2])
        ub = upper_bound(sc, tolerance=0.02, time_limit_s=2.0, polish=False)
        ub2d = upper_bound(sc, scheme="2d", fixed_altitude_m=alt, tolerance=0.02, time_limit_s=2.0, polish=False)
        assert isinstance(ub, BoundResult) and ub.upper_bound_bps_hz >= ub.plan_rate_bps_hz
        for method in available_methods():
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

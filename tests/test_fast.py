"""The fast SCA back end (banded interior-point method) against the CVXPY reference surrogate."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uav_secrecy.channels.free_space import FreeSpace
from uav_secrecy.trajectory import TrajectoryProblem, fast
from uav_secrecy.trajectory import reference

FEAS_M = 1e-7  # 1e-9 scaled units (100 m) in metres


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    fast.warmup()


def _random_problem(rng: np.random.Generator, K: int, J: int, alpha: float, mode: str, fixed: bool,
                    N: int) -> TrajectoryProblem:
    z_min = rng.uniform(0.8, 1.6)
    z_max = z_min + rng.uniform(0.2, 1.5)
    start = np.array([*rng.uniform(-5, 5, 2), rng.uniform(z_min, z_max)])
    end = np.array([*rng.uniform(-5, 5, 2), rng.uniform(z_min, z_max)])
    if fixed:
        zf = rng.uniform(z_min, z_max)
        start[2] = end[2] = zf
    dist = float(np.hypot(*(end[:2] - start[:2])))
    V = max(dist / (N + 1) * rng.uniform(1.05, 3.0), 0.05)
    dz = abs(end[2] - start[2]) / (N + 1)
    return TrajectoryProblem(
        receivers=rng.uniform(-3, 3, (K, 2)), eavesdroppers=rng.uniform(-3, 3, (J, 2)),
        channel=FreeSpace(alpha, 10 ** rng.uniform(0, 5)), mode=mode, start=start, end=end, num_slots=N, max_step=V,
        max_climb=max(dz * 1.2, rng.uniform(0.01, 0.3)), max_descent=max(dz * 1.2, rng.uniform(0.01, 0.3)),
        z_min=z_min, z_max=z_max, average_power_w=1.0, peak_power_w=4.0,
        fixed_altitude=float(start[2]) if fixed else None)


def _feasible_start(problem: TrajectoryProblem, rng: np.random.Generator) -> np.ndarray:
    from uav_secrecy.initial import fly_hover_fly

    fhf = fly_hover_fly(problem)
    n = problem.num_slots
    t = np.arange(1, n + 1)[:, None] / (n + 1)
    line = problem.start * (1 - t) + problem.end * t
    w = rng.uniform(0, 1)
    traj = w * fhf + (1 - w) * line  # convex combination of feasible trajectories
    if problem.fixed_altitude is not None:
        traj[:, 2] = problem.fixed_altitude
    return traj


def _check_feasible(problem, traj):
    v = problem.violations(traj)
    assert all(val <= FEAS_M for val in v.values()), v


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), K=st.integers(1, 4), J=st.integers(0, 3),
       alpha=st.floats(2.0, 4.0), mode=st.sampled_from(["non-colluding", "colluding"]), fixed=st.booleans(),
       N=st.integers(3, 12))
def test_step_matches_cvxpy_surrogate(seed, K, J, alpha, mode, fixed, N):
    rng = np.random.default_rng(seed)
    prob = _random_problem(rng, K, J, alpha, mode, fixed, N)
    traj = _feasible_start(prob, rng)
    p = rng.uniform(0, 2, N) * (rng.uniform(size=N) > 0.25)
    cur = reference.surrogate_value(prob, traj, p, traj)
    assert math.isclose(fast.surrogate_value(prob, traj, p, traj), cur, rel_tol=1e-12, abs_tol=1e-14)

    step = fast.sca_step(prob, traj, p)
    assert step.success, step.message
    _check_feasible(prob, step.trajectory)
    if prob.fixed_altitude is not None:
        assert np.all(step.trajectory[:, 2] == prob.fixed_altitude)
    # reported value is the reference surrogate at the returned point, never below the current one
    val = reference.surrogate_value(prob, traj, p, step.trajectory)
    assert math.isclose(step.surrogate_value, val, rel_tol=1e-9, abs_tol=1e-12)
    assert step.surrogate_value >= cur - 1e-12
    # the surrogate is a global lower bound tight at the current point: the true objective cannot drop
    assert prob.objective(step.trajectory, p) >= prob.objective(traj, p) - 1e-12
    assert prob.objective(step.trajectory, p) >= step.surrogate_value - 1e-12

    # Clarabel at tight tolerances: at its defaults it can stop ~4e-5 relative short with alpha ~ 4
    # power cones, while the IPM's value is evaluated exactly at a feasible point
    ref = reference.sca_step(prob, traj, p, tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11, max_iter=500)
    if ref.success and math.isfinite(ref.surrogate_value):
        scale = max(1e-3, abs(ref.surrogate_value))
        # never worse than the conic solver ...
        assert step.surrogate_value >= ref.surrogate_value - 1e-6 * scale
        # ... and equal to it when Clarabel reports full accuracy (when it is "inaccurate" the IPM's exactly
        # evaluated feasible point may be better, which only shows the conic solution is suboptimal)
        if "inaccurate" not in ref.message:
            assert step.surrogate_value <= ref.surrogate_value + 1e-6 * scale


def test_zero_power_and_degenerate_limits():
    rng = np.random.default_rng(3)
    prob = _random_problem(rng, 2, 2, 2.0, "non-colluding", False, 8)
    traj = _feasible_start(prob, rng)
    step = fast.sca_step(prob, traj, np.zeros(8))
    assert step.success and step.surrogate_value == 0.0
    np.testing.assert_array_equal(step.trajectory, traj)
    # no vertical freedom (zero climb and descent, level flight): z stays, xy is optimised
    flat = dataclasses.replace(prob, max_climb=0.0, max_descent=0.0, end=np.array([*prob.end[:2], prob.start[2]]))
    traj = _feasible_start(flat, rng)
    traj[:, 2] = flat.start[2]
    p = np.full(8, 1.0)
    step = fast.sca_step(flat, traj, p)
    assert step.success
    _check_feasible(flat, step.trajectory)
    assert step.surrogate_value >= reference.surrogate_value(flat, traj, p, traj) - 1e-12
    # the horizontal path is forced (distance = (N+1) V): only z may move
    d = float(np.hypot(*(prob.end[:2] - prob.start[:2])))
    tight = dataclasses.replace(prob, max_step=d / 9)
    t = np.arange(1, 9)[:, None] / 9
    traj = tight.start * (1 - t) + tight.end * t
    step = fast.sca_step(tight, traj, p)
    assert step.success
    _check_feasible(tight, step.trajectory)
    np.testing.assert_allclose(step.trajectory[:, :2], traj[:, :2], atol=0)


def _ao(problem, method, iters=60, tol=1e-4):
    from uav_secrecy.initial import fly_hover_fly
    from uav_secrecy.power import optimal_power

    traj = fly_hover_fly(problem)
    p = optimal_power(*problem.gains(traj), problem.average_power_w, problem.peak_power_w).power_w
    obj = problem.objective(traj, p)
    for _ in range(iters):
        step = method(problem, traj, p)
        assert step.success, step.message
        assert problem.is_feasible(step.trajectory, tol_m=1e-6)
        new_obj = problem.objective(step.trajectory, p)
        assert new_obj >= obj - 1e-9
        traj = step.trajectory
        p = optimal_power(*problem.gains(traj), problem.average_power_w, problem.peak_power_w).power_w
        new_obj = problem.objective(traj, p)
        done = new_obj - obj < tol
        obj = new_obj
        if done:
            break
    return obj


@pytest.mark.parametrize("mode", ["non-colluding", "colluding"])
def test_solve_mobile_fast_matches_reference_on_preset(paper, mode):
    from uav_secrecy.mobile import solve_mobile

    fast_res = solve_mobile(paper, mode=mode, method="fast")
    ref_res = solve_mobile(paper, mode=mode, method="reference")
    assert fast_res.status == 0, fast_res.message
    assert fast_res.average_secrecy_rate_bps_hz >= ref_res.average_secrecy_rate_bps_hz - 1e-4
    assert abs(fast_res.average_secrecy_rate_bps_hz - ref_res.average_secrecy_rate_bps_hz) < 1e-3
    prob = TrajectoryProblem.from_scenario(paper, mode=mode)
    assert prob.is_feasible(fast_res.trajectory_m / 100.0, fast_res.power_w, tol_m=1e-6)


@pytest.mark.parametrize("seed", [11, 12])
def test_random_scenarios_ao_matches_reference(paper, seed):
    rng = np.random.default_rng(seed)
    rec = rng.uniform(-200, 200, (int(rng.integers(1, 4)), 2))
    eve = rng.uniform(-200, 200, (int(rng.integers(1, 4)), 2))
    for mode in ("non-colluding", "colluding"):
        sc = paper.with_overrides({"nodes.receivers": rec.tolist(), "nodes.eavesdroppers": eve.tolist(),
                                   "nodes.eavesdropper_mode": mode, "mission.slot_s": 1.0,
                                   "mission.duration_s": 50.0})
        prob = TrajectoryProblem.from_scenario(sc)
        f = _ao(prob, fast.sca_step)
        r = _ao(prob, reference.sca_step)
        assert f >= r - 1e-4, (mode, f, r)

"""Falsification campaign for the certificate (issue #16): on random topologies, many AO solves from random
feasible starts (fly-hover-fly to random hover points, straight lines, perturbed plans repaired to
feasibility) must never exceed the certified upper bound. A single counterexample would mean the bound is
wrong, whatever its speed."""

from __future__ import annotations

import os

import numpy as np
import pytest

from uav_secrecy import load_scenario
from uav_secrecy.bounds import upper_bound
from uav_secrecy.initial import fly_hover_fly, restore_feasibility, shortest_feasible_duration, straight_line
from uav_secrecy.mobile import solve_mobile
from uav_secrecy.trajectory import LENGTH_UNIT_M, TrajectoryProblem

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

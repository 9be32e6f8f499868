"""Mission feasibility, fly-hover-fly initial trajectory (Remark 1) and feasibility restoration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uav_secrecy import load_scenario
from uav_secrecy.initial import (
    MissionInfeasibleError,
    check_feasibility,
    fly_hover_fly,
    hover_point,
    restore_feasibility,
    shortest_feasible_duration,
    straight_line,
)
from uav_secrecy.scenario import ScenarioError
from uav_secrecy.trajectory import LENGTH_UNIT_M, TrajectoryProblem

L = LENGTH_UNIT_M


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


def mission(sc, **kw):
    return sc.with_overrides({f"mission.{k}": v for k, v in kw.items()})


# --------------------------------------------------------------------------- #
# feasibility
# --------------------------------------------------------------------------- #
def test_preset_shortest_duration_and_message(paper):
    assert shortest_feasible_duration(paper) == 40.5
    sc = mission(paper, duration_s=40.0)
    with pytest.raises(MissionInfeasibleError) as info:
        check_feasibility(sc)
    err = info.value
    assert isinstance(err, ScenarioError)
    assert err.key == "mission.duration_s"
    text = str(err)
    assert "\n" not in text
    assert text == ("mission.duration_s: 40 s is too short: 81 moves of 12.5 m cover 1012.5 m < 1025.0 m; "
                    "the shortest feasible duration at 0.5 s slots is 40.5 s")
    check_feasibility(mission(paper, duration_s=40.5))  # no error
    # the problem form reports slots
    with pytest.raises(MissionInfeasibleError, match="81 slots"):
        check_feasibility(TrajectoryProblem.from_scenario(sc))


def test_vertical_limit_and_zero_climb(paper):
    sc = mission(paper, start_m=[0.0, 0.0, 150.0], end_m=[10.0, 0.0, 250.0], duration_s=5.0, max_climb_mps=4.0)
    # 100 m climb at 2 m per slot needs 50 moves -> N = 49 -> 24.5 s
    assert shortest_feasible_duration(sc) == 24.5
    with pytest.raises(MissionInfeasibleError, match=r"climbs .* shortest feasible duration at 0.5 s slots is 24.5 s"):
        check_feasibility(sc)
    with pytest.raises(MissionInfeasibleError) as info:
        check_feasibility(mission(sc, max_climb_mps=0.0))
    assert info.value.key == "mission.max_climb_mps"


def test_fixed_altitude_checks(paper):
    check_feasibility(paper, fixed_altitude_m=200.0)
    with pytest.raises(MissionInfeasibleError) as info:
        check_feasibility(paper, fixed_altitude_m=300.0)
    assert info.value.key == "fixed_altitude_m" and "altitude window" in str(info.value)
    # 200 -> 150 needs 50 m of descent in one slot (max 3 m)
    with pytest.raises(MissionInfeasibleError, match="fixed_altitude_m: 150 m cannot be reached"):
        check_feasibility(paper, fixed_altitude_m=150.0)
    with pytest.raises(MissionInfeasibleError, match="fixed_altitude_m"):
        shortest_feasible_duration(paper, fixed_altitude_m=260.0)
    assert shortest_feasible_duration(paper, fixed_altitude_m=201.0) == 40.5


# --------------------------------------------------------------------------- #
# fly-hover-fly
# --------------------------------------------------------------------------- #
def test_hover_point_is_central_receiver(paper):
    np.testing.assert_array_equal(hover_point(paper.nodes.receivers), [0.0, 300.0])
    np.testing.assert_array_equal(hover_point(np.array([[0.0, 0.0], [10.0, 0.0], [4.0, 1.0]])), [4.0, 1.0])


def test_fhf_with_a_given_hover_point_hovers_there(paper):
    prob = TrajectoryProblem.from_scenario(mission(paper, duration_s=80.0))
    rng = np.random.default_rng(3)
    for _ in range(20):
        h = rng.uniform([-3.0, -2.0], [3.0, 8.0])          # scaled units (100 m)
        q = fly_hover_fly(prob, hover=h)
        assert q.shape == (prob.num_slots, 3) and prob.is_feasible(q)
        d = np.linalg.norm(q[:, :2] - h, axis=1)
        # every such point is reachable at T = 80 s (at most 1539 m of the 2012 m the UAV can fly)
        assert d.min() < 1e-9
    np.testing.assert_array_equal(fly_hover_fly(prob, hover=hover_point(prob.receivers)), fly_hover_fly(prob))


def test_fhf_long_mission_hovers_above_central_gr(paper):
    sc = mission(paper, duration_s=80.0)
    prob = TrajectoryProblem.from_scenario(sc)
    q = fly_hover_fly(prob)
    assert q.shape == (prob.num_slots, 3)
    assert prob.is_feasible(q)
    h = np.array([0.0, 3.0])
    at_h = np.linalg.norm(q[:, :2] - h, axis=1) < 1e-12
    # arrival after ceil(585.7/12.5) = 47 moves, departure so that 41 moves reach the end
    s, e = np.array(prob.start[:2]), np.array(prob.end[:2])
    a = math.ceil(np.linalg.norm(h - s) / prob.max_step)
    b = math.ceil(np.linalg.norm(e - h) / prob.max_step)
    assert np.count_nonzero(at_h) == prob.num_slots + 2 - a - b
    assert np.all(at_h[a - 1: prob.num_slots + 1 - b])
    # maximum speed on the legs
    full = prob.with_endpoints(q)
    steps = np.linalg.norm(np.diff(full[:, :2], axis=0), axis=1)
    np.testing.assert_allclose(steps[: a - 1], prob.max_step, rtol=1e-12)
    np.testing.assert_allclose(steps[-(b - 1):], prob.max_step, rtol=1e-12)
    np.testing.assert_allclose(q[:, 2], 2.0)  # start and end at 200 m


def _best_reachable_distance(s, e, h, moves, v, rng, samples=40000):
    """Brute force: sample points, keep those reachable in `moves` moves via them, nearest to h."""
    r = moves * v
    pts = (s + e) / 2 + rng.uniform(-r, r, size=(samples, 2))
    a = np.ceil(np.linalg.norm(pts - s, axis=1) / v - 1e-12)
    b = np.ceil(np.linalg.norm(pts - e, axis=1) / v - 1e-12)
    ok = a + b <= moves
    return float(np.min(np.linalg.norm(pts[ok] - h, axis=1)))


@pytest.mark.parametrize("duration", [41.0, 42.0, 43.0])
def test_fhf_short_mission_turns_at_nearest_reachable_point(paper, duration):
    prob = TrajectoryProblem.from_scenario(mission(paper, duration_s=duration))
    q = fly_hover_fly(prob)
    assert prob.is_feasible(q)
    h = np.array([0.0, 3.0])
    ours = float(np.min(np.linalg.norm(q[:, :2] - h, axis=1)))
    brute = _best_reachable_distance(prob.start[:2], prob.end[:2], h, prob.num_slots + 1, prob.max_step,
                                     np.random.default_rng(1))
    assert ours <= brute + 1e-9
    assert ours > 0  # the hover point is out of reach for these durations (reachable from 43.5 s)


def test_fhf_at_shortest_duration_is_the_straight_line(paper):
    prob = TrajectoryProblem.from_scenario(mission(paper, duration_s=40.5))
    q = fly_hover_fly(prob)
    assert prob.is_feasible(q)
    np.testing.assert_allclose(q, straight_line(prob), atol=1e-9)
    prob2 = TrajectoryProblem.from_scenario(mission(paper, duration_s=43.5))
    q2 = fly_hover_fly(prob2)
    assert np.min(np.linalg.norm(q2[:, :2] - [0.0, 3.0], axis=1)) < 1e-12


def test_fhf_vertical_profile_and_2d(paper):
    sc = mission(paper, start_m=[0.0, 0.0, 160.0], end_m=[100.0, 0.0, 240.0], duration_s=30.0)
    prob = TrajectoryProblem.from_scenario(sc)
    q = fly_hover_fly(prob)
    assert prob.is_feasible(q)
    dz = np.diff(np.concatenate([[1.6], q[:, 2]]))
    climbing = q[:, 2] < 2.4 - 1e-12
    np.testing.assert_allclose(dz[climbing], prob.max_climb, rtol=1e-12)  # max climb rate until the end altitude
    np.testing.assert_allclose(q[~climbing, 2], 2.4)
    # descent uses the descent rate
    prob_d = TrajectoryProblem.from_scenario(mission(sc, start_m=[0.0, 0.0, 240.0], end_m=[100.0, 0.0, 160.0]))
    qd = fly_hover_fly(prob_d)
    assert prob_d.is_feasible(qd)
    assert qd[0, 2] == pytest.approx(2.4 - prob_d.max_descent)
    # 2D scheme
    prob2 = TrajectoryProblem.from_scenario(paper, fixed_altitude_m=201.0)
    q2 = fly_hover_fly(prob2)
    np.testing.assert_array_equal(q2[:, 2], 2.01)
    assert prob2.is_feasible(q2)


scenario_params = st.fixed_dictionaries({
    "k": st.integers(1, 4),
    "j": st.integers(0, 3),
    "seed": st.integers(0, 10_000),
    "extra": st.integers(0, 30),
    "speed": st.floats(5.0, 40.0),
    "climb": st.floats(0.5, 8.0),
    "descent": st.floats(0.5, 8.0),
})


def random_scenario(paper, k, j, seed, extra, speed, climb, descent, slot=0.5):
    rng = np.random.default_rng(seed)
    rec = rng.uniform(-300, 300, size=(k, 2)).round(3)
    eve = rng.uniform(-300, 300, size=(j, 2)).round(3)
    s = np.concatenate([rng.uniform(-200, 200, 2), [rng.uniform(150, 250)]]).round(3)
    e = np.concatenate([s[:2] + rng.uniform(-120, 120, 2), [np.clip(s[2] + rng.uniform(-15, 15), 150, 250)]]).round(3)
    sc = paper.with_overrides({
        "nodes.receivers": rec.tolist(), "nodes.eavesdroppers": eve.tolist(),
        "mission.start_m": s.tolist(), "mission.end_m": e.tolist(), "mission.slot_s": slot,
        "mission.max_speed_mps": speed, "mission.max_climb_mps": climb, "mission.max_descent_mps": descent,
        "mission.duration_s": 10.0,
    })
    t_min = shortest_feasible_duration(sc)
    return sc.with_overrides({"mission.duration_s": t_min + extra * slot})


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(params=scenario_params)
def test_fhf_always_feasible(paper, params):
    sc = random_scenario(paper, **params)
    check_feasibility(sc)
    prob = TrajectoryProblem.from_scenario(sc)
    q = fly_hover_fly(prob)
    assert q.shape == (prob.num_slots, 3)
    assert prob.is_feasible(q), prob.violations(q)
    # one slot shorter than the shortest feasible duration is infeasible and says which duration works
    # (only meaningful when the shortest duration is more than one slot)
    if sc.mission.num_slots - params["extra"] > 1:
        shorter = sc.with_overrides({"mission.duration_s": sc.mission.duration_s - (params["extra"] + 1) * 0.5})
        with pytest.raises(MissionInfeasibleError, match=f"is {sc.mission.duration_s - params['extra'] * 0.5:g} s$"):
            check_feasibility(shorter)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(params=scenario_params, noise=st.floats(1e-10, 1e-6))
def test_restore_feasibility_removes_small_violations(paper, params, noise):
    sc = random_scenario(paper, **params)
    prob = TrajectoryProblem.from_scenario(sc)
    q = fly_hover_fly(prob)
    rng = np.random.default_rng(params["seed"])
    bad = q + rng.normal(scale=noise, size=q.shape)
    fixed = restore_feasibility(prob, bad)
    assert prob.is_feasible(fixed, tol_m=1e-9), prob.violations(fixed)
    assert np.max(np.abs(fixed - bad)) * L < 1.0  # a small correction, not a new trajectory
    assert prob.is_feasible(straight_line(prob), tol_m=1e-9)

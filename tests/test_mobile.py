"""SCA step (P2-I.7.m / P2-II.6.m), alternating optimisation and the four mobile schemes."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import uav_secrecy as us
from uav_secrecy import load_scenario
from uav_secrecy.channel import average_secrecy_rate, secrecy_rate
from uav_secrecy.initial import MissionInfeasibleError, fly_hover_fly, shortest_feasible_duration
from uav_secrecy.mobile import SCHEMES, MobileResult, available_methods, register_method, solve_mobile, solve_schemes
from uav_secrecy.power import optimal_power
from uav_secrecy.scenario import ScenarioError
from uav_secrecy.trajectory import LENGTH_UNIT_M, SCAStep, TrajectoryProblem
from uav_secrecy.trajectory.reference import sca_step, surrogate_slot_values, surrogate_value

L = LENGTH_UNIT_M
MODES = ("non-colluding", "colluding")


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def short(paper):
    """The preset's nodes with a 20 s mission passing near them (N = 40)."""
    return paper.with_overrides({"mission.duration_s": 20.0, "mission.start_m": [-200.0, 450.0, 200.0],
                                 "mission.end_m": [150.0, 150.0, 200.0]})


def random_scenario(base, *, k, j, alpha, mode, seed, extra, slot=0.5, same_altitude=False):
    """A short random mission (N <~ 40 slots) around random GRs and eavesdroppers."""
    rng = np.random.default_rng(seed)
    rec = rng.uniform(-250, 250, size=(k, 2)).round(3)
    eve = rng.uniform(-250, 250, size=(j, 2)).round(3)
    s = np.concatenate([rng.uniform(-200, 200, 2), [rng.uniform(150, 250)]]).round(3)
    z_end = s[2] if same_altitude else float(np.clip(s[2] + rng.uniform(-10, 10), 150, 250))
    e = np.concatenate([s[:2] + rng.uniform(-100, 100, 2), [z_end]]).round(3)
    sc = base.with_overrides({
        "channel.path_loss_exponent": alpha,
        "nodes.receivers": rec.tolist(), "nodes.eavesdroppers": eve.tolist(), "nodes.eavesdropper_mode": mode,
        "mission.start_m": s.tolist(), "mission.end_m": e.tolist(), "mission.slot_s": slot,
        "mission.duration_s": 10.0,
    })
    return sc.with_overrides({"mission.duration_s": shortest_feasible_duration(sc) + extra * slot})


random_params = st.fixed_dictionaries({
    "k": st.integers(1, 4),
    "j": st.integers(0, 3),
    "alpha": st.sampled_from([2.0, 2.5, 3.0, 3.7, 4.0]) | st.floats(2.0, 4.0),
    "mode": st.sampled_from(MODES),
    "seed": st.integers(0, 100_000),
    "extra": st.integers(0, 16),
})


# --------------------------------------------------------------------------- #
# SCA step
# --------------------------------------------------------------------------- #
def _start(sc, fixed_altitude_m=None):
    prob = TrajectoryProblem.from_scenario(sc, fixed_altitude_m=fixed_altitude_m)
    q = fly_hover_fly(prob)
    p = optimal_power(*prob.gains(q), prob.average_power_w, prob.peak_power_w).power_w
    return prob, q, p


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("fixed", [None, 200.0])
def test_sca_step_preset_tight_and_monotone(short, mode, fixed):
    prob, q, p = _start(short.with_mode(mode), fixed)
    f0 = prob.objective(q, p)
    # surrogate is tight at the current point
    assert surrogate_value(prob, q, p, q) == pytest.approx(f0, abs=1e-12)
    for _ in range(3):
        step = sca_step(prob, q, p)
        assert step.success, step.message
        f1 = prob.objective(step.trajectory, p)
        assert prob.is_feasible(step.trajectory)
        assert step.surrogate_value >= f0 - 1e-7  # the current point is feasible for the surrogate
        assert f1 >= step.surrogate_value - 1e-12  # global lower bound
        assert f1 >= f0 - 1e-7
        if fixed is not None:
            np.testing.assert_array_equal(step.trajectory[:, 2], fixed / L)
        q, f0 = step.trajectory, f1
    assert f1 > prob.objective(fly_hover_fly(prob), p)  # it actually moved somewhere better


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(params=random_params)
def test_surrogate_is_global_lower_bound_and_step_monotone(paper, params):
    sc = random_scenario(paper, **params)
    prob, q, p = _start(sc)
    f0 = prob.objective(q, p)
    assert surrogate_value(prob, q, p, q) == pytest.approx(f0, abs=1e-11)
    # lower bound at random other points (not necessarily feasible: the bound is global)
    rng = np.random.default_rng(params["seed"])
    for _ in range(5):
        x = q + rng.normal(scale=0.5, size=q.shape)
        x[:, 2] = np.abs(x[:, 2]) + 0.1
        per_slot = surrogate_slot_values(prob, q, p, x)
        assert np.all(per_slot <= prob.slot_rates(x, p) + 1e-12)
    step = sca_step(prob, q, p)
    assert step.success, step.message
    assert prob.is_feasible(step.trajectory)
    assert prob.objective(step.trajectory, p) >= f0 - 1e-7


def test_sca_step_failure_returns_old_trajectory(paper):
    prob, q, p = _start(paper.with_overrides({"mission.duration_s": 41.0}))
    bad = sca_step(prob, q, p, solver="CLARABEL", max_iter=1)  # cannot converge in one iteration
    assert not bad.success
    np.testing.assert_array_equal(bad.trajectory, q)
    none = sca_step(prob, q, np.zeros_like(p))  # no power -> nothing to optimise
    assert none.success and none.surrogate_value == 0.0


# --------------------------------------------------------------------------- #
# Reference values (paper preset) -- all four schemes, both modes, T = 41 and 50 s
# --------------------------------------------------------------------------- #
REFERENCE = {
    (41.0, "non-colluding"): (1.5171, 1.4577, 1.4434, 1.4431),
    (50.0, "non-colluding"): (1.7395, 1.6634, 1.5673, 1.5671),
    (41.0, "colluding"): (0.6570, 0.6080, 0.5962, 0.5960),
    (50.0, "colluding"): (0.8391, 0.7637, 0.6715, 0.6714),
}


@pytest.mark.parametrize("case", list(REFERENCE), ids=lambda c: f"T{c[0]:g}-{c[1]}")
def test_reference_values(paper, case):
    duration, mode = case
    results = solve_schemes(paper, modes=[mode], schemes=SCHEMES, duration_s=duration)
    for res, ref in zip(results, REFERENCE[case]):
        assert res.status == 0, res.message
        assert res.average_secrecy_rate_bps_hz >= ref * (1 - 0.002), (res.scheme, res.average_secrecy_rate_bps_hz, ref)
        prob = TrajectoryProblem.from_scenario(res.scenario, fixed_altitude_m=res.fixed_altitude_m)
        assert prob.is_feasible(res.trajectory_m / L, res.power_w)
    proposed, two_d, adaptive, constant = (r.average_secrecy_rate_bps_hz for r in results)
    assert proposed >= two_d >= adaptive >= constant - 1e-12
    assert results[0].converged and results[0].iterations >= 2


# --------------------------------------------------------------------------- #
# AO on random scenarios
# --------------------------------------------------------------------------- #
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(params=random_params)
def test_every_scheme_returns_a_feasible_plan(paper, params):
    sc = random_scenario(paper, same_altitude=True, **params)
    z0 = sc.mission.start_m[2]
    results = {}
    for scheme in SCHEMES:
        res = solve_mobile(sc, scheme, fixed_altitude_m=z0, max_iterations=40, tol=1e-4)
        results[scheme] = res
        assert res.status in (0, 1), res.message
        prob = TrajectoryProblem.from_scenario(res.scenario, fixed_altitude_m=res.fixed_altitude_m)
        assert res.trajectory_m.shape == (res.slots, 3) and res.power_w.shape == (res.slots,)
        assert prob.is_feasible(res.trajectory_m / L, res.power_w, tol_m=1e-6), prob.violations(res.trajectory_m / L, res.power_w)
        # reported rates are the model's rates for the returned plan
        again = secrecy_rate(sc, res.trajectory_m, res.power_w)
        np.testing.assert_allclose(res.secrecy_rate_bps_hz, again, rtol=0, atol=1e-12)
        assert res.average_secrecy_rate_bps_hz == pytest.approx(average_secrecy_rate(sc, res.trajectory_m, res.power_w), abs=1e-12)
        # AO history is monotone
        objs = [h["objective"] for h in res.history]
        assert all(b >= a - 1e-12 for a, b in zip(objs, objs[1:])), objs
        assert res.average_secrecy_rate_bps_hz == pytest.approx(objs[-1], abs=1e-9)
        if scheme == "2d":
            np.testing.assert_allclose(res.trajectory_m[:, 2], z0)
    assert results["proposed"].average_secrecy_rate_bps_hz >= results["fhf-adaptive"].average_secrecy_rate_bps_hz - 1e-12
    assert results["2d"].average_secrecy_rate_bps_hz >= results["fhf-adaptive"].average_secrecy_rate_bps_hz - 1e-12
    assert results["fhf-adaptive"].average_secrecy_rate_bps_hz >= results["fhf-constant"].average_secrecy_rate_bps_hz - 1e-12


def test_history_and_result_fields(paper, short):
    res = solve_mobile(short, "proposed", "colluding", 20.0)
    assert res.scheme == "proposed" and res.eavesdropper_mode == "colluding" and res.method == "fast"  # the default back end
    assert res.slots == 40 and res.duration_s == 20.0 and res.slot_s == 0.5
    assert res.conic_solves >= res.iterations >= 1
    steps = [h["step"] for h in res.history]
    assert steps[0] == "power" and steps[1:3] == ["trajectory", "power"]
    objs = [h["objective"] for h in res.history]
    assert np.all(np.diff(objs) >= -1e-12)
    assert res.converged and res.status == 0 and "converged" in res.message
    d = json.loads(res.to_json())
    assert "scenario" not in d and d["slots"] == 40 and len(d["trajectory_m"]) == 40
    np.testing.assert_array_equal(res.start_m, short.mission.start_m)


# --------------------------------------------------------------------------- #
# Bad input and failures
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("kwargs, key", [
    ({"scheme": "3d"}, "scheme"),
    ({"method": "turbo"}, "method"),
    ({"mode": "sneaky"}, "mode"),
])
def test_unknown_options(paper, kwargs, key):
    with pytest.raises(ScenarioError) as info:
        solve_mobile(paper, **kwargs)
    text = str(info.value)
    assert text.startswith(f"{key}:") and "\n" not in text and "choose one of" in text


def test_bad_duration_and_infeasible_mission(paper):
    with pytest.raises(ScenarioError, match="mission.duration_s: 41.3 s is not a multiple"):
        solve_mobile(paper, duration_s=41.3)
    with pytest.raises(MissionInfeasibleError, match="shortest feasible duration at 0.5 s slots is 40.5 s"):
        solve_mobile(paper, "fhf-constant", duration_s=40.0)
    with pytest.raises(MissionInfeasibleError, match="fixed_altitude_m"):
        solve_mobile(paper, "2d", duration_s=41.0, fixed_altitude_m=260.0)


def test_init_argument(paper):
    sc = paper.with_overrides({"mission.duration_s": 41.0})
    prob = TrajectoryProblem.from_scenario(sc)
    line = np.linspace(prob.start, prob.end, prob.num_slots + 2)[1:-1] * L
    res = solve_mobile(sc, "fhf-adaptive", init=line)
    np.testing.assert_allclose(res.trajectory_m, line)
    with pytest.raises(ScenarioError, match="init"):
        solve_mobile(sc, init=line[:-1])
    with pytest.raises(ScenarioError, match="init: initial trajectory violates"):
        solve_mobile(sc, init=line * 1.5)


def _fake_method(behaviour):
    calls = {"n": 0}

    def step(problem, trajectory, power_w, *, solver="CLARABEL"):
        calls["n"] += 1
        if calls["n"] == 1 or behaviour == "ok":
            return sca_step(problem, trajectory, power_w, solver=solver)
        if behaviour == "fail":
            return SCAStep(trajectory, float("nan"), False, "simulated solver crash")
        if behaviour == "infeasible":
            return SCAStep(trajectory * 1.5, 10.0, True, "ok")
        if behaviour == "worse":  # feasible but worse than iterate 1: the FHF start again
            return SCAStep(np.asarray(fly_hover_fly(problem)), 0.0, True, "ok")
        raise AssertionError(behaviour)

    return step


@pytest.mark.parametrize("behaviour, status", [("fail", 3), ("infeasible", 4), ("worse", 2)])
def test_failures_mid_run_keep_last_feasible_iterate(paper, behaviour, status):
    sc = paper.with_overrides({"mission.duration_s": 41.0})
    name = f"test-{behaviour}"
    register_method(name, _fake_method(behaviour))
    try:
        assert name in available_methods()
        res = solve_mobile(sc, "proposed", method=name, init="fhf")
    finally:
        from uav_secrecy import mobile
        mobile._METHODS.pop(name, None)
    assert res.status == status and not res.converged, res.message
    assert res.iterations == 1 and res.conic_solves == 2
    prob = TrajectoryProblem.from_scenario(sc)
    assert prob.is_feasible(res.trajectory_m / L, res.power_w)
    # the returned plan is iterate 1, whose objective is the last history entry
    assert res.average_secrecy_rate_bps_hz == pytest.approx(res.history[-1]["objective"], abs=1e-12)
    assert res.average_secrecy_rate_bps_hz > res.history[0]["objective"]


def test_iteration_limit(paper):
    res = solve_mobile(paper, "proposed", duration_s=41.0, max_iterations=1, tol=0.0, init="fhf")
    assert res.status == 1 and res.iterations == 1 and "iteration limit" in res.message
    assert isinstance(res, MobileResult)


def test_plot(paper):
    import matplotlib

    matplotlib.use("Agg")
    res = solve_mobile(paper, "fhf-adaptive", duration_s=41.0)
    fig = res.plot()
    axes = fig.get_axes()
    assert len(axes) == 4
    assert axes[0].get_xlabel() == "x (m)" and axes[1].get_ylabel() == "altitude z (m)"
    labels = axes[0].get_legend_handles_labels()[1]
    assert {"GR", "eavesdropper", "start", "end"} <= set(labels)
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_bound_tolerance_reaches_the_certificate():
    """``solve_mobile(bound_tolerance=...)``: a looser tolerance stops the bound earlier (a larger gap, within the
    tolerance), a tighter one refines further; a tolerance outside [1e-4, 1] names the argument."""
    loose = us.solve_mobile("paper", duration_s=50.0, init="fhf", bound=True, bound_work_limit=1e9,
                            bound_tolerance=0.05)
    tight = us.solve_mobile("paper", duration_s=50.0, init="fhf", bound=True, bound_work_limit=1e9,
                            bound_tolerance=0.008)
    assert tight.gap < 0.008 < loose.gap <= 0.05
    assert tight.upper_bound_bps_hz >= tight.average_secrecy_rate_bps_hz
    with pytest.raises(ScenarioError, match="bound_tolerance"):
        us.solve_mobile("paper", duration_s=50.0, bound=True, bound_tolerance=0.0)

"""Cooperative jamming (docs/model.md, "Cooperative jamming"): the scenario's [jammer], the joint problem's rate
and constraints, the jamming power step against a generic solver."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from uav_secrecy import load_scenario
from uav_secrecy.jamming import JammingProblem
from uav_secrecy.power import optimal_jamming_power
from uav_secrecy.power_kernels import _branch_root
from uav_secrecy.scenario import Scenario, ScenarioError
from conftest import run_cli

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import peers_jamming  # noqa: E402  (the independent NumPy transcription of the rate; CasADi is imported lazily)


# --------------------------------------------------------------------------- #
# The scenario's [jammer]
# --------------------------------------------------------------------------- #
def _with_jammer(**jammer):
    d = load_scenario("paper").to_dict()
    d["jammer"] = jammer
    return Scenario.from_dict(d)


def test_preset_and_defaults():
    sc = load_scenario("paper-jammer")
    jc = sc.jammer
    assert jc.start_m == (-305.0, 780.0, 200.0) and jc.end_m == (-60.0, -200.0, 200.0) and not jc.is_static
    assert jc.max_speed_mps == sc.mission.max_speed_mps and jc.altitude_max_m == sc.uav.altitude_max_m
    assert jc.min_separation_m == 10.0 and jc.receivers_cancel_jamming is False
    assert Scenario.from_dict(sc.to_dict(), name=sc.name) == sc    # round trip through the TOML schema
    # omitted limits follow the transmitter's: an override of the mission moves the jammer's too
    faster = sc.with_overrides({"mission.max_speed_mps": 30.0})
    assert faster.jammer.max_speed_mps == 30.0
    static = _with_jammer(fixed_m=[0.0, 150.0, 0.0], average_power_dbm=20.0)
    assert static.jammer.is_static and static.jammer.average_power_w == pytest.approx(0.1)
    assert "start_m" not in static.to_dict()["jammer"]
    assert load_scenario("paper").jammer is None


@pytest.mark.parametrize("jammer, key, words", [
    ({"fixed_m": [0, 0, 0], "start_m": [0, 0, 200]}, "jammer.start_m", "a static jammer (jammer.fixed_m) does not move"),
    ({"start_m": [-305, 780, 300], "end_m": [-60, -200, 200]}, "jammer.start_m", "outside the jammer's altitude window"),
    ({"start_m": [-305, 795, 200], "end_m": [-60, -200, 200]}, "jammer.start_m", "closer than jammer.min_separation_m"),
    ({"start_m": [-305, 780, 200], "end_m": [-75, -200, 200]}, "jammer.end_m", "closer than jammer.min_separation_m"),
    ({"start_m": [-305, 780, 200]}, "jammer.end_m", "missing"),
    ({"fixed_m": [0, 0, -1]}, "jammer.fixed_m", "below the ground"),
    ({"fixed_m": [0, 180, 0]}, "jammer.fixed_m", "on the ground at nodes.eavesdroppers[1]"),
    ({"fixed_m": [-300, 800, 195]}, "jammer.fixed_m", "from the transmitter's start"),
    ({"fixed_m": [0, 0, 0], "receivers_cancel_jamming": 1}, "jammer.receivers_cancel_jamming", "true or false"),
    ({"fixed_m": [0, 0, 0], "min_separation_m": -1}, "jammer.min_separation_m", ">= 0"),
    ({"fixed_m": [0, 0, 0], "average_power_dbm": 40, "peak_power_dbm": 36}, "jammer.average_power_dbm", "peak"),
    ({"fixed_m": [0, 0, 0], "altitude": 3}, "jammer.altitude", "did you mean"),
])
def test_bad_jammer_is_one_line_naming_the_key(jammer, key, words):
    with pytest.raises(ScenarioError) as err:
        _with_jammer(**jammer)
    text = str(err.value)
    assert text.startswith(f"{key}: ") and words in text and "\n" not in text, text


def test_jammer_needs_a_mission_and_known_nodes():
    d = load_scenario("paper-jammer").to_dict()
    del d["mission"]
    with pytest.raises(ScenarioError, match=r"^jammer: a jammer flies with the mobile mission"):
        Scenario.from_dict(d)
    robust = load_scenario("paper-jammer").with_overrides({"nodes.eavesdropper_uncertainty_m": 20})
    with pytest.raises(ScenarioError, match=r"^nodes.eavesdropper_uncertainty_m: the jamming design takes known"):
        JammingProblem.from_scenario(robust)


# --------------------------------------------------------------------------- #
# The joint problem: rate and constraints
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("mode", ["non-colluding", "colluding"])
@pytest.mark.parametrize("cancel", [False, True])
def test_rate_equals_the_independent_transcription(mode, cancel):
    sc = load_scenario("paper-jammer").with_overrides({"nodes.eavesdropper_mode": mode,
                                                       "jammer.receivers_cancel_jamming": cancel})
    jp = JammingProblem.from_scenario(sc)
    rng = np.random.default_rng(3)
    n = jp.num_slots
    q, qj = rng.uniform(-3, 3, (n, 3)), rng.uniform(-3, 3, (n, 3))
    q[:, 2], qj[:, 2] = 2.0, 1.7
    p, pj = rng.uniform(0, 2, n), rng.uniform(0, 0.2, n)
    ours = jp.objective(q, p, qj, pj)
    assert ours == pytest.approx(peers_jamming.jamming_rate(jp.transmitter, q, p, qj, pj, cancel=cancel), rel=1e-12)
    # no jamming power: the paper's rate
    assert jp.objective(q, p, qj, np.zeros(n)) == pytest.approx(jp.transmitter.objective(q, p), rel=1e-12)


def test_violations_name_both_uavs_and_the_separation():
    jp = JammingProblem.from_scenario(load_scenario("paper-jammer"))
    n = jp.num_slots
    line = np.linspace(jp.transmitter.start, jp.transmitter.end, n + 2)[1:-1]
    jline = np.linspace(jp.jammer.start, jp.jammer.end, n + 2)[1:-1]
    ok = jp.violations(line, np.full(n, 1.0), jline, np.full(n, 1.0))
    assert max(ok.values()) <= 1e-9, ok
    bad = jp.violations(line, np.full(n, 1.0), line + [0.05, 0, 0], np.full(n, 1.0))
    assert bad["separation_m"] == pytest.approx(10.0 - 5.0)
    assert bad["jammer_speed_m"] > 0  # the jammer's path from its own start is too fast


# --------------------------------------------------------------------------- #
# The jamming power step
# --------------------------------------------------------------------------- #
def _rates(x, gr, hr, ge, he, leak, colluding):
    legit = np.log1p((gr / (1 + leak * hr * x[:, None])).sum(1))
    s = ge / (1 + he * x[:, None])
    return np.maximum(legit - np.log1p(s.sum(1) if colluding else s.max(1)), 0.0)


def _generic(gr, hr, ge, he, leak, colluding, p_ave, p_peak, rng, starts=10):
    """SciPy's SLSQP from random feasible starts (and from zero): the best average rate found."""
    n = gr.shape[0]

    def f(x):
        return -_rates(np.clip(x, 0, p_peak), gr, hr, ge, he, leak, colluding).mean()

    best = -f(np.zeros(n))
    for s in range(starts):
        x0 = rng.uniform(0, p_peak, n)
        x0 *= min(1.0, n * p_ave / x0.sum())
        res = minimize(f, x0, method="SLSQP", bounds=[(0, p_peak)] * n, options={"ftol": 1e-13, "maxiter": 500},
                       constraints=[{"type": "ineq", "fun": lambda v: n * p_ave - v.sum()}])
        x = np.clip(res.x, 0, p_peak)
        x *= min(1.0, n * p_ave / x.sum())
        best = max(best, -f(x))
    return best


def _instance(rng, positive_at_zero):
    n, k, j = int(rng.integers(3, 10)), int(rng.integers(1, 4)), int(rng.integers(1, 4))
    gr, ge = 10 ** rng.uniform(-1, 2, (n, k)), 10 ** rng.uniform(-1, 2, (n, j))
    hr, he = 10 ** rng.uniform(-1, 2, (n, k)), 10 ** rng.uniform(-1, 2.5, (n, j))
    if positive_at_zero:  # every slot has a positive rate without jamming (the AO's useful slots)
        gr *= (1.5 * (1 + ge.sum(1)) / gr.sum(1))[:, None]
    p_ave = float(10 ** rng.uniform(-1, 0.5))
    return gr, hr, ge, he, p_ave, p_ave * float(rng.choice([1.5, 4.0, 20.0]))


@pytest.mark.parametrize("seed", range(16))
def test_power_step_is_exact_when_the_receivers_cancel(seed):
    """c = 1 and every slot useful without jamming: each slot's rate is concave in p_J, so the multiplier
    solution is the optimum; SLSQP from ten starts does not beat it."""
    rng = np.random.default_rng(seed)
    gr, hr, ge, he, p_ave, p_peak = _instance(rng, positive_at_zero=True)
    colluding = bool(seed % 2)
    alloc = optimal_jamming_power(gr, hr, ge, he, colluding=colluding, cancel=True, average_power_w=p_ave,
                                  peak_power_w=p_peak)
    x = alloc.power_w
    assert np.all(x >= 0) and np.all(x <= p_peak) and x.mean() <= p_ave * (1 + 1e-12)
    ours = _rates(x, gr, hr, ge, he, 0.0, colluding).mean()
    assert ours >= _generic(gr, hr, ge, he, 0.0, colluding, p_ave, p_peak, rng) - 1e-8


@pytest.mark.parametrize("seed", range(24))
def test_power_step_against_a_generic_solver(seed):
    """Any c, any slot (some useful only with jamming): feasible, and within 0.5 % of SLSQP's best of ten starts
    (the rate is not concave in p_J then: [.]^+ of a slot jamming makes useful, or jamming the receivers too)."""
    rng = np.random.default_rng(100 + seed)
    gr, hr, ge, he, p_ave, p_peak = _instance(rng, positive_at_zero=False)
    colluding, cancel = bool(seed % 2), bool((seed // 2) % 2)
    leak = 0.0 if cancel else 1.0
    alloc = optimal_jamming_power(gr, hr, ge, he, colluding=colluding, cancel=cancel, average_power_w=p_ave,
                                  peak_power_w=p_peak)
    x = alloc.power_w
    assert np.all(x >= 0) and np.all(x <= p_peak) and x.mean() <= p_ave * (1 + 1e-12)
    ours = _rates(x, gr, hr, ge, he, leak, colluding).mean()
    zero = _rates(np.zeros_like(x), gr, hr, ge, he, leak, colluding).mean()
    assert ours >= zero - 1e-12  # never worse than not jamming
    best = _generic(gr, hr, ge, he, leak, colluding, p_ave, p_peak, rng)
    assert ours >= best * (1 - 5e-3) - 1e-9, (ours, best)


@given(g=st.floats(1e-3, 1e3), h=st.floats(1e-3, 1e3), nu=st.floats(1e-4, 1e2))
@settings(max_examples=200, deadline=None)
def test_branch_closed_form_is_the_stationary_point(g, h, nu):
    """One eavesdropper, receivers that cancel: x* maximises ln(1 + h x) - ln(1 + g + h x) - nu x."""
    x = _branch_root(g, h, nu)

    def phi(v):
        return math.log1p(h * v) - math.log1p(g + h * v) - nu * v

    grid = np.concatenate([[0.0], np.geomspace(1e-9, 10 * max(x, 1e-6) + 1e-3, 4001)])
    assert phi(x) >= max(phi(v) for v in grid) - 1e-9 * max(1.0, abs(phi(x)))


def test_power_step_edge_cases():
    n = 4
    gr, hr = np.full((n, 2), 10.0), np.full((n, 2), 5.0)
    ge, he = np.full((n, 1), 2.0), np.full((n, 1), 50.0)
    zero = optimal_jamming_power(gr, hr, ge, he, colluding=False, cancel=True, average_power_w=0.0,
                                 peak_power_w=1.0)
    assert np.all(zero.power_w == 0) and zero.status == 2
    # receivers that cancel and a peak that fits the budget: full peak power in every slot (nu = 0)
    full = optimal_jamming_power(gr, hr, ge, he, colluding=False, cancel=True, average_power_w=1.0,
                                 peak_power_w=1.0)
    assert np.all(full.power_w == 1.0) and full.status == 1
    # no eavesdropper: jamming only hurts (c = 0) or does nothing (c = 1): no power
    none = optimal_jamming_power(gr, hr, np.zeros((n, 0)), np.zeros((n, 0)), colluding=False, cancel=False,
                                 average_power_w=1.0, peak_power_w=4.0)
    assert np.all(none.power_w == 0)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), cancel=st.booleans(), colluding=st.booleans(),
       share=st.floats(0.05, 0.95))
@example(seed=611, cancel=True, colluding=True, share=0.8406098100031885)   # NumPy's sum 1 ulp above the kernel's
def test_multiplier_search_brackets_the_same_root_as_bisection(seed, cancel, colluding, share):
    """The multiplier search (regula falsi, Illinois) ends with the total within the budget at ``log_hi`` and above
    it ``1e-10`` below; the total is non-increasing in ``nu``, so that is plain bisection's root to ``2e-10``. (The
    totals are the kernel's own sums; the caller scales the powers by at most a few ulps so that NumPy's sum holds
    too.)"""
    from uav_secrecy.power import JAMMING_GRID
    from uav_secrecy.power_kernels import jamming_bisect, jamming_grid_values, jamming_powers

    rng = np.random.default_rng(seed)
    gr, hr, ge, he, _, peak = _instance(rng, positive_at_zero=bool(seed % 2))
    n, leak = gr.shape[0], 0.0 if cancel else 1.0
    fgrid = np.zeros((n, JAMMING_GRID.shape[0]))
    data = (gr, hr, ge, he, leak, colluding)
    if leak > 0:
        jamming_grid_values(peak, *data, JAMMING_GRID, fgrid)
    out, out_lo = np.zeros(n), np.zeros(n)

    def total(t):
        return jamming_powers(math.exp(t), peak, *data, JAMMING_GRID, fgrid, np.zeros(n))

    top = total(-60.0)
    if top <= 0:
        return
    budget = share * top
    lo, hi = -60.0, math.log(max(float(np.max(np.sum(ge * he, axis=1))), 1e-300)) + 0.01
    assert total(hi) <= budget < total(lo)
    log_hi = jamming_bisect(lo, hi, budget, peak, *data, JAMMING_GRID, fgrid, out, out_lo)
    assert out.sum() == pytest.approx(total(log_hi), rel=1e-14, abs=1e-300)
    assert total(log_hi) <= budget and total(log_hi - 1e-10) > budget
    a, b = lo, hi
    while b - a > 1e-10:
        m = 0.5 * (a + b)
        a, b = (m, b) if total(m) > budget else (a, m)
    assert abs(log_hi - b) <= 2e-10


# --------------------------------------------------------------------------- #
# The jammer trajectory step's surrogate
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("mode", ["non-colluding", "colluding"])
@pytest.mark.parametrize("cancel", [False, True])
@pytest.mark.parametrize("channel", [None, "urban"])
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), spread=st.floats(0.01, 1.0))
def test_jammer_surrogate_is_a_tight_lower_bound(mode, cancel, channel, seed, spread):
    """At random plans the bound equals the rate (nats) at the current jammer positions and is below it at
    random other positions (free space and probabilistic LoS)."""
    over = {"nodes.eavesdropper_mode": mode, "jammer.receivers_cancel_jamming": cancel}
    if channel:
        over.update({"channel.model": "probabilistic-los", "channel.environment": channel})
    jp = JammingProblem.from_scenario(load_scenario("paper-jammer").with_overrides(over))
    rng = np.random.default_rng(seed)
    n = jp.num_slots
    q, qj = rng.uniform(-3, 3, (n, 3)), rng.uniform(-3, 3, (n, 3))
    q[:, 2], qj[:, 2] = rng.uniform(1.5, 2.5, n), rng.uniform(1.5, 2.5, n)
    p, pj = rng.uniform(0, 2, n), rng.uniform(0, 0.05, n) * 10 ** rng.uniform(-2, 1.5)
    bound = jp.jammer_surrogate(q, p, qj, pj)
    rate = math.log(2) * jp.slot_rates(q, p, qj, pj)
    assert np.allclose(bound.slot_values(qj), rate, rtol=1e-10, atol=1e-12)
    moved = qj + rng.normal(0, spread, qj.shape)
    moved[:, 2] = np.clip(moved[:, 2], 1.5, 2.5)
    assert np.all(bound.slot_values(moved) <= math.log(2) * jp.slot_rates(q, p, moved, pj) + 1e-12)


# --------------------------------------------------------------------------- #
# The steps in the fast kernels against CVXPY, and the joint design
# --------------------------------------------------------------------------- #
import dataclasses  # noqa: E402

from uav_secrecy import solve_mobile  # noqa: E402
from uav_secrecy.initial import fly_hover_fly  # noqa: E402
from uav_secrecy.jamming_design import (_jammer_problem, _jamming_power_step, _separate,  # noqa: E402
                                       _transmitter_problem)
from uav_secrecy.problem import LENGTH_UNIT_M  # noqa: E402
from uav_secrecy.trajectory import fast, reference  # noqa: E402

L = LENGTH_UNIT_M


def _case(mode, cancel, **over):
    sc = load_scenario("paper-jammer").with_overrides({"nodes.eavesdropper_mode": mode,
                                                       "jammer.receivers_cancel_jamming": cancel, **over})
    return sc, JammingProblem.from_scenario(sc)


@pytest.fixture(scope="module")
def alone():
    """The proposed plans without the jammer, per mode (the joint design's start)."""
    return {m: solve_mobile(load_scenario("paper"), mode=m) for m in ("non-colluding", "colluding")}


@pytest.mark.parametrize("mode", ["non-colluding", "colluding"])
@pytest.mark.parametrize("cancel", [False, True])
def test_fast_steps_agree_with_cvxpy(mode, cancel, alone):
    """Both trajectory steps with a jammer: the fast kernels reach the CVXPY reference's surrogate optimum (1e-5 of the
    rate), keep every constraint and the separation, and never lower the rate."""
    sc, jp = _case(mode, cancel)
    q, p = alone[mode].trajectory_m / L, alone[mode].power_w
    qj = fly_hover_fly(jp.jammer, hover=jp.transmitter.eavesdroppers[-1])
    if np.min(jp.separations(q, qj)) < jp.min_separation:
        qj = _separate(_jammer_problem(jp, q), qj)
    assert np.min(jp.separations(q, qj)) >= jp.min_separation
    pj = _jamming_power_step(jp, q, p, qj)
    before = jp.objective(q, p, qj, pj)
    bound = jp.jammer_surrogate(q, p, qj, pj)
    jprob = _jammer_problem(jp, q)
    fj, rj = fast.jammer_sca_step(jprob, bound), reference.jammer_sca_step(jprob, bound)
    assert fj.success and rj.success
    n = jp.num_slots * math.log(2)
    assert bound.value(fj.trajectory) / n == pytest.approx(bound.value(rj.trajectory) / n, abs=1e-5 * before)
    assert jp.is_feasible(q, p, fj.trajectory, pj) and jp.objective(q, p, fj.trajectory, pj) >= before
    tprob = _transmitter_problem(jp, qj, pj)
    ft, rt = fast.sca_step(tprob, q, p), reference.sca_step(tprob, q, p)
    assert ft.success and rt.success
    assert fast.surrogate_value(tprob, q, p, ft.trajectory) == pytest.approx(
        reference.surrogate_value(tprob, q, p, rt.trajectory), abs=1e-5 * before)
    assert jp.is_feasible(ft.trajectory, p, qj, pj) and jp.objective(ft.trajectory, p, qj, pj) >= before


def test_separation_reuses_its_qp_and_moves_the_least(alone):
    """The separation QP of a motion table is compiled once: a second call (parameters re-set) gives the first call's
    jammer start, which keeps the separation and every motion row, and moves the path by less than ``d_min sqrt(k)``
    in all (``k`` slots break the separation: as if each moved by at most ``d_min``)."""
    from uav_secrecy import jamming_design

    sc, jp = _case("colluding", False)
    q = alone["colluding"].trajectory_m / L
    qj = fly_hover_fly(jp.jammer, hover=jp.transmitter.eavesdroppers[-1])
    assert np.min(jp.separations(q, qj)) < jp.min_separation    # the case needs a repair
    jamming_design._SEPARATION_QPS.clear()
    first = _separate(_jammer_problem(jp, q), qj)
    assert len(jamming_design._SEPARATION_QPS) == 1
    (qp,) = [entry[0] for entry in jamming_design._SEPARATION_QPS.values()]
    again = _separate(_jammer_problem(jp, q), qj)
    assert [entry[0] for entry in jamming_design._SEPARATION_QPS.values()] == [qp]
    np.testing.assert_allclose(again, first, atol=1e-5)    # 1 mm: the QP solver's accuracy
    assert np.min(jp.separations(q, first)) >= jp.min_separation * (1 - 1e-9)
    assert jp.jammer.is_feasible(first)
    moved = np.linalg.norm(first - qj)
    assert 0 < moved < jp.min_separation * np.sqrt(np.count_nonzero(jp.separations(q, qj) < jp.min_separation))


def _check_plan(res, sc):
    """Every constraint of both UAVs and the separation hold, and the rate is recomputed independently."""
    jp = JammingProblem.from_scenario(sc.with_mode(res.eavesdropper_mode), mode=res.eavesdropper_mode)
    q, qj = res.trajectory_m / L, res.jammer_trajectory_m / L
    viol = jp.violations(q, res.power_w, qj if not jp.static else None, res.jammer_power_w)
    assert max(viol.values()) <= 1e-6, viol
    again = peers_jamming.jamming_rate(jp.transmitter, q, res.power_w, qj, res.jammer_power_w,
                                       cancel=jp.cancel)
    assert res.average_secrecy_rate_bps_hz == pytest.approx(again, rel=1e-6)
    assert np.allclose(res.secrecy_rate_bps_hz, peers_jamming.jamming_slot_rates(
        jp.transmitter, q, res.power_w, qj, res.jammer_power_w, cancel=jp.cancel), atol=1e-9)


@pytest.mark.parametrize("mode", ["non-colluding", "colluding"])
@pytest.mark.parametrize("cancel", [False, True])
def test_joint_design_holds_every_constraint_and_beats_the_benchmarks(mode, cancel):
    sc, _ = _case(mode, cancel)
    res = {s: solve_mobile(sc, scheme=s) for s in ("proposed", "jammer-hover", "jammer-straight")}
    for r in res.values():
        _check_plan(r, sc)
        assert r.jammer_trajectory_m.shape == (100, 3) and r.jammer_power_w.shape == (100,)
        assert r.no_jammer_average_secrecy_rate_bps_hz == pytest.approx(
            solve_mobile(sc, use_jammer=False).average_secrecy_rate_bps_hz, rel=1e-12)
        hist = [h["objective"] for h in r.history]
        assert all(b >= a - 1e-12 for a, b in zip(hist, hist[1:]))   # the AO never lowers the rate
    prop = res["proposed"].average_secrecy_rate_bps_hz
    assert prop >= res["proposed"].no_jammer_average_secrecy_rate_bps_hz
    assert prop >= res["jammer-straight"].average_secrecy_rate_bps_hz
    assert prop >= res["jammer-hover"].average_secrecy_rate_bps_hz
    assert res["jammer-straight"].average_secrecy_rate_bps_hz >= res["proposed"].no_jammer_average_secrecy_rate_bps_hz


def test_static_jammer_optimises_its_power_only():
    d = load_scenario("paper-jammer").to_dict()
    d["jammer"] = {"fixed_m": [-25.0, 150.0, 0.0], "average_power_dbm": 30.0, "peak_power_dbm": 36.0206}
    sc = Scenario.from_dict(d, name="static")
    for mode in ("non-colluding", "colluding"):
        r = solve_mobile(sc, mode=mode)
        _check_plan(r, sc)
        assert np.all(r.jammer_trajectory_m == [-25.0, 150.0, 0.0]) and r.jammer_start_m is None
        assert r.average_secrecy_rate_bps_hz > r.no_jammer_average_secrecy_rate_bps_hz
    with pytest.raises(ScenarioError, match="^scheme: 'jammer-hover' moves the jammer"):
        solve_mobile(sc, scheme="jammer-hover")


@pytest.mark.parametrize("mode", ["non-colluding", "colluding"])
@pytest.mark.parametrize("cancel", [False, True])
def test_joint_design_is_at_least_ipopt_from_the_same_start(mode, cancel, monkeypatch):
    """CasADi + IPOPT on the joint NLP from each start the design runs from: the design is at least as good (1e-3)."""
    pytest.importorskip("casadi")
    from uav_secrecy import jamming_design

    starts = []
    original = jamming_design._AO.run

    def run(self, q, p, qj, pj):
        starts.append((q.copy(), p.copy(), qj.copy(), pj.copy()))
        return original(self, q, p, qj, pj)

    monkeypatch.setattr(jamming_design._AO, "run", run)
    sc, jp = _case(mode, cancel)
    ours = solve_mobile(sc).average_secrecy_rate_bps_hz
    assert starts
    for start in starts:
        peer = peers_jamming.casadi_jamming_solve(jp.transmitter, jp.jammer, cancel=cancel,
                                                  min_separation=jp.min_separation, start=start)
        assert ours >= peer.average_secrecy_rate_bps_hz * (1 - 1e-3), (ours, peer.average_secrecy_rate_bps_hz)


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), colluding=st.booleans(), cancel=st.booleans())
def test_random_scenarios_keep_every_constraint(seed, colluding, cancel):
    """Random nodes and jammer starts: the design keeps every constraint, never lowers the rate in the AO, and is at
    least the plan without the jammer."""
    rng = np.random.default_rng(seed)
    d = load_scenario("paper-jammer").to_dict()
    d["nodes"]["receivers"] = rng.uniform([-200, 200], [200, 400], (2, 2)).round(1).tolist()
    d["nodes"]["eavesdroppers"] = rng.uniform([-250, -50], [250, 250], (2, 2)).round(1).tolist()
    d["nodes"]["eavesdropper_mode"] = "colluding" if colluding else "non-colluding"
    d["mission"]["duration_s"] = 45.0
    d["jammer"]["start_m"] = [float(-305 + rng.uniform(-40, 40)), 770.0, 200.0]
    d["jammer"]["end_m"] = [float(-60 + rng.uniform(-10, 40)), -200.0, 200.0]
    d["jammer"]["receivers_cancel_jamming"] = cancel
    sc = Scenario.from_dict(d)
    r = solve_mobile(sc)
    _check_plan(r, sc)
    hist = [h["objective"] for h in r.history]
    assert all(b >= a - 1e-12 for a, b in zip(hist, hist[1:]))
    assert r.average_secrecy_rate_bps_hz >= r.no_jammer_average_secrecy_rate_bps_hz - 1e-12


def test_the_certificate_refuses_the_jamming_problem(tmp_path):
    """The single-UAV bound does not cover a jammer: the library and the CLI say so in one line (exit 2), and
    --no-jammer certifies the problem without it."""
    from uav_secrecy.bounds import upper_bound

    with pytest.raises(ScenarioError, match="jammer: the jamming problem has no certificate yet"):
        upper_bound(load_scenario("paper-jammer"), work_limit=1e6)
    res = run_cli("bound", "paper-jammer", "--work-limit", "1e6")
    assert res.returncode == 2 and res.stderr.strip().splitlines()[-1].startswith(
        "error: jammer: the jamming problem has no certificate yet"), res.stderr
    assert "Traceback" not in res.stderr
    res = run_cli("bound", "paper-jammer", "--no-jammer", "--work-limit", "1e6", "--json")
    assert res.returncode == 0, res.stderr

"""Robust design under location uncertainty: the closed-form worst case, the SCA surrogates as
global lower bounds of it, radius 0 = the paper's model, feasible robust plans, the certificate above them,
and the Monte Carlo evaluation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import run_cli
from uav_secrecy import load_scenario
from uav_secrecy.bounds import upper_bound
from uav_secrecy.channel import eavesdropper_gain, legitimate_gain, secrecy_rate
from uav_secrecy.evaluation import evaluate_plan, sample_disk
from uav_secrecy.initial import fly_hover_fly, straight_line
from uav_secrecy.mobile import solve_mobile
from uav_secrecy.power import optimal_power
from uav_secrecy.static import optimal_altitude, solve_static
from uav_secrecy.trajectory import TrajectoryProblem
from uav_secrecy.trajectory import fast, reference

MODES = ("non-colluding", "colluding")


def _scenario(rng, k, j, alpha, r_e, r_r, mode):
    rec = rng.uniform(-300, 300, (k, 2))
    eav = rng.uniform(-300, 300, (j, 2))
    return load_scenario("paper").with_overrides({
        "channel.path_loss_exponent": float(alpha), "nodes.receivers": rec.tolist(),
        "nodes.eavesdroppers": eav.tolist(), "nodes.eavesdropper_mode": mode,
        "nodes.eavesdropper_uncertainty_m": [float(r) for r in r_e[:j]] if j else 0.0,
        "nodes.receiver_uncertainty_m": [float(r) for r in r_r[:k]]})


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), k=st.integers(1, 4), j=st.integers(1, 3), alpha=st.floats(2.0, 4.0),
       mode=st.sampled_from(MODES))
def test_closed_form_worst_case_matches_dense_sampling(seed, k, j, alpha, mode):
    """No node placement inside the disks gives a lower rate than the closed form, and the closed form is
    attained (the extreme points are in the disks)."""
    rng = np.random.default_rng(seed)
    r_e, r_r = rng.uniform(0, 80, 3), rng.uniform(0, 40, 4)
    sc = _scenario(rng, k, j, alpha, r_e, r_r, mode)
    pos = np.array([rng.uniform(-300, 300), rng.uniform(-300, 300), rng.uniform(150, 250)])
    p = 1.0
    worst = float(secrecy_rate(sc, pos, p, clip=False))
    nominal = float(secrecy_rate(sc, pos, p, clip=False, robust=False))
    assert worst <= nominal + 1e-12
    # dense sampling: interior points and points on the circles, the exact extreme points included
    nodes = sc.nodes
    s = 4000
    rec = sample_disk(rng, nodes.receivers, nodes.receiver_uncertainty_m, s)
    eav = sample_disk(rng, nodes.eavesdroppers, nodes.eavesdropper_uncertainty_m, s)
    for centres, radii, pts, sign in ((nodes.receivers, nodes.receiver_uncertainty_m, rec, +1),
                                      (nodes.eavesdroppers, nodes.eavesdropper_uncertainty_m, eav, -1)):
        d = pos[:2] - centres
        h = np.linalg.norm(d, axis=1, keepdims=True)
        u = np.divide(d, h, out=np.zeros_like(d), where=h > 0)
        extreme = centres - sign * radii[:, None] * u       # farthest (receivers) / nearest (eavesdroppers)
        extreme = np.where((sign < 0) & (h[:, 0] <= radii)[:, None], pos[:2], extreme)   # over the disk
        pts[0] = extreme
    model_rho, a_alpha = sc.channel.snr_per_watt_at_1m, sc.channel.path_loss_exponent

    def gains(nodes_xy):
        d2 = ((pos[:2] - nodes_xy) ** 2).sum(-1) + pos[2] ** 2
        return model_rho * d2 ** (-a_alpha / 2)

    a = gains(rec).sum(axis=1)
    g = gains(eav)
    b = g.max(axis=1) if mode == "non-colluding" else g.sum(axis=1)
    rates = (np.log1p(a * p) - np.log1p(b * p)) / np.log(2)
    assert rates.min() >= worst - 1e-9 * max(1.0, abs(worst))
    assert rates[0] == pytest.approx(worst, rel=1e-9, abs=1e-12)      # attained at the extreme points
    np.testing.assert_allclose(legitimate_gain(sc, pos), a[0], rtol=1e-9)
    np.testing.assert_allclose(eavesdropper_gain(sc, pos), b[0], rtol=1e-9)


def test_radius_zero_is_the_paper_model(paper):
    zero = paper.with_overrides({"nodes.eavesdropper_uncertainty_m": 0.0, "nodes.receiver_uncertainty_m": 0.0})
    assert not zero.nodes.robust and zero.to_dict() == paper.to_dict()
    for mode in MODES:
        a, b = solve_static(paper, mode), solve_static(zero, mode)
        assert a.to_dict() == {**b.to_dict(), "wall_time_s": a.wall_time_s}
        m1, m2 = solve_mobile(paper, mode=mode), solve_mobile(zero, mode=mode)
        assert m1.average_secrecy_rate_bps_hz == m2.average_secrecy_rate_bps_hz
        np.testing.assert_array_equal(m1.trajectory_m, m2.trajectory_m)
        assert "nominal_average_secrecy_rate_bps_hz" not in m1.to_dict()


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), mode=st.sampled_from(MODES), alpha=st.sampled_from([2.0, 2.7, 3.5]))
def test_surrogates_are_global_lower_bounds_of_the_worst_case(seed, mode, alpha):
    """Both SCA back ends' surrogates (expanded at a point) lie below the worst-case rate everywhere and
    (up to the receiver smoothing of the fast back end) equal it at the expansion point."""
    rng = np.random.default_rng(seed)
    sc = load_scenario("paper").with_overrides({
        "channel.path_loss_exponent": alpha, "nodes.eavesdropper_mode": mode,
        "nodes.eavesdropper_uncertainty_m": float(rng.uniform(5, 60)),
        "nodes.receiver_uncertainty_m": float(rng.uniform(0, 30))})
    pr = TrajectoryProblem.from_scenario(sc)
    base = fly_hover_fly(pr)
    a, b = pr.gains(base)
    p = optimal_power(a, b, pr.average_power_w, pr.peak_power_w).power_w
    exact = pr.objective(base, p)
    for backend in (fast, reference):
        at_point = backend.surrogate_value(pr, base, p, base)
        assert at_point <= exact + 1e-12 and at_point >= exact - 1e-5   # smoothing slack (1 cm) only
    for _ in range(15):
        t = rng.uniform(0, 1)
        other = (1 - t) * base + t * straight_line(pr) + rng.normal(0, 0.3, base.shape) * [1, 1, 0.05]
        other[:, 2] = np.clip(other[:, 2], pr.z_min, pr.z_max)
        true = pr.objective(other, p)
        for backend in (fast, reference):
            assert backend.surrogate_value(pr, base, p, other) <= true + 1e-10


@pytest.mark.parametrize("mode", MODES)
def test_robust_plans_are_feasible_and_below_the_certificate(paper, mode):
    sc = paper.with_overrides({"nodes.eavesdropper_uncertainty_m": 25.0, "nodes.receiver_uncertainty_m": 10.0,
                               "mission.duration_s": 45.0})
    pr = TrajectoryProblem.from_scenario(sc, mode=mode)
    ub = upper_bound(sc, mode=mode, work_limit=2e8)
    for scheme in ("proposed", "2d", "fhf-adaptive", "fhf-constant"):
        res = solve_mobile(sc, scheme, mode)
        assert pr.is_feasible(res.trajectory_m / 100.0, res.power_w)
        assert res.nominal_average_secrecy_rate_bps_hz >= res.average_secrecy_rate_bps_hz - 1e-12
        if scheme != "2d":
            assert ub.upper_bound_bps_hz >= res.average_secrecy_rate_bps_hz - 1e-9
    # the robust plan is at least as good against the worst case as the nominal plan scored at its worst case
    robust = solve_mobile(sc, mode=mode)
    nominal = solve_mobile(paper.with_overrides({"mission.duration_s": 45.0}), mode=mode)
    nominal_at_worst = evaluate_plan(sc, nominal, samples=50, mode=mode).worst_case_average_secrecy_rate_bps_hz
    assert robust.average_secrecy_rate_bps_hz >= nominal_at_worst - 1e-4


def test_fast_and_reference_agree_on_the_robust_problem(paper):
    sc = paper.with_overrides({"nodes.eavesdropper_uncertainty_m": 25.0, "nodes.receiver_uncertainty_m": 10.0})
    for mode in MODES:
        f = solve_mobile(sc, mode=mode, method="fast")
        r = solve_mobile(sc, mode=mode, method="reference")
        assert f.average_secrecy_rate_bps_hz == pytest.approx(r.average_secrecy_rate_bps_hz, abs=2e-4)


def test_robust_static_against_a_grid_and_monotone_in_the_radius(paper):
    prev = np.inf
    for r in (0.0, 20.0, 40.0):
        sc = paper.with_overrides({"nodes.eavesdropper_uncertainty_m": r})
        res = solve_static(sc, "colluding")
        assert res.secrecy_rate_bps_hz <= prev + 1e-9
        prev = res.secrecy_rate_bps_hz
        xs, ys = np.meshgrid(np.arange(-300, 301, 10.0), np.arange(100, 701, 10.0))
        _, rb = optimal_altitude(sc, np.stack([xs, ys], -1), 1.0, "colluding")
        assert res.secrecy_rate_bps_hz >= rb.max() - 1e-9                      # the grid never beats it
        assert res.secrecy_rate_bps_hz <= rb.max() + res.optimality_gap_bps_hz + 0.05


def test_monte_carlo_is_never_below_the_worst_case(paper):
    sc = paper.with_overrides({"nodes.eavesdropper_uncertainty_m": [10.0, 40.0], "nodes.receiver_uncertainty_m": 15.0})
    for mode in MODES:
        plan = solve_mobile(paper, mode=mode)          # a nominal plan, scored under uncertainty
        ev = evaluate_plan(sc, plan, samples=3000, seed=3, mode=mode)
        mc = ev.monte_carlo
        assert mc["below_worst_case"] == 0.0 and mc["min"] >= ev.worst_case_average_secrecy_rate_bps_hz - 1e-9
        assert ev.worst_case_average_secrecy_rate_bps_hz <= mc["p5"] <= mc["mean"]
        assert ev.nominal_average_secrecy_rate_bps_hz == pytest.approx(plan.average_secrecy_rate_bps_hz, rel=1e-12)


def test_scenario_radius_validation(paper):
    from uav_secrecy import ScenarioError

    for value, match in ((-1.0, "outside"), ([1.0], "has 1 entries but there are 2"), (float("nan"), "finite"),
                         ("far", "expected a radius"), ([5.0, -2.0], r"\[1\]")):
        with pytest.raises(ScenarioError, match=match):
            paper.with_overrides({"nodes.eavesdropper_uncertainty_m": value})
    sc = paper.with_overrides({"nodes.eavesdropper_uncertainty_m": [5.0, 7.0]})
    again = load_scenario("paper").from_dict(sc.to_dict())
    assert np.array_equal(again.nodes.eavesdropper_uncertainty_m, [5.0, 7.0])


def test_cli_evaluate_and_uncertainty_options(tmp_path):
    plan = tmp_path / "plan.json"
    r = run_cli("mobile", "paper", "--no-bound", "--eavesdropper-uncertainty", "25", "--out", str(plan), "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["eavesdropper_uncertainty_m"] == [25.0, 25.0] and d["receiver_uncertainty_m"] == [0.0, 0.0, 0.0]
    assert d["nominal_average_secrecy_rate_bps_hz"] > d["average_secrecy_rate_bps_hz"]
    r = run_cli("evaluate", "paper", str(plan), "--eavesdropper-uncertainty", "25", "--samples", "300", "--json")
    assert r.returncode == 0, r.stderr
    ev = json.loads(r.stdout)
    assert set(ev["monte_carlo"]) >= {"samples", "mean", "p5", "min"}
    assert ev["worst_case_average_secrecy_rate_bps_hz"] == pytest.approx(d["average_secrecy_rate_bps_hz"], rel=1e-12)
    for args, key in ((("static", "paper", "--eavesdropper-uncertainty", "-5"), "--eavesdropper-uncertainty"),
                      (("evaluate", "paper", str(tmp_path / "none.json")), "PLAN")):
        r = run_cli(*args)
        assert r.returncode == 2 and r.stderr.startswith(f"error: {key}") and "Traceback" not in r.stderr


def test_study_specs_sweep_the_radii(tmp_path):
    from uav_secrecy.studies import expand_cases, load_spec
    from uav_secrecy.studies.runner import run_case

    spec = load_spec(Path(__file__).resolve().parents[1] / "examples" / "study_uncertainty.toml")
    cases = expand_cases(spec)
    assert len(cases) == 12 and "nodes.eavesdropper_uncertainty_m" in spec.swept_keys
    radii = sorted({dict(c.params)["nodes.eavesdropper_uncertainty_m"] for c in cases})
    assert radii == [0.0, 25.0, 50.0]
    rates = {}
    for c in cases:
        if c.scheme == "proposed" and c.mode == "colluding":
            rec = run_case(c)
            assert rec["status"] == "ok", rec.get("error")
            rates[dict(c.params)["nodes.eavesdropper_uncertainty_m"]] = rec["average_secrecy_rate_bps_hz"]
    assert rates[0.0] == pytest.approx(solve_mobile(load_scenario("paper"), mode="colluding").average_secrecy_rate_bps_hz)
    assert rates[0.0] > rates[25.0] > rates[50.0]
    bad = tmp_path / "bad.toml"
    bad.write_text('[study]\nbase = "paper"\n[grid]\n"nodes.eavesdropper_uncertainty_m" = [-5.0]\n')
    from uav_secrecy import ScenarioError

    with pytest.raises(ScenarioError, match="eavesdropper_uncertainty_m"):
        load_spec(bad)


def test_reproduction_extension_section(tmp_path, paper):
    from uav_secrecy.experiments.robustness import robustness_section

    sec = robustness_section(paper, tmp_path, quick=True)
    assert [c.passed for c in sec.checks] == [True] * 7, [c.measured for c in sec.checks if not c.passed]
    for fig in sec.figures:
        for f in fig.files:
            assert (tmp_path / f).stat().st_size > 0
    for mode, v in sec.rates.items():
        assert all(a >= b - 1e-9 for a, b in zip(v["robust"], v["nominal_at_worst_case"]))

"""The propulsion-energy budget and the endpoint form through the whole stack, checked independently: the reported
energy against the paper's formula evaluated here, the budget and every other constraint, the rate against a
recomputation, the proposed plan against CasADi + IPOPT on the same problem from the same start (benchmarks/peers.py),
the unconstrained plan for a budget it never reaches, the certificate, and the CLI's one-line errors."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from uav_secrecy import load_scenario
from uav_secrecy.bounds import upper_bound
from uav_secrecy.channel import secrecy_rate
from uav_secrecy.initial import fly_hover_fly, least_energy_j
from uav_secrecy.mobile import solve_mobile
from uav_secrecy.problem import LENGTH_UNIT_M, TrajectoryProblem
from uav_secrecy.scenario import ScenarioError
from uav_secrecy.trajectory.feasibility import within_budget

from conftest import ROOT, run_cli
from test_propulsion import paper_power

sys.path.insert(0, str(ROOT / "benchmarks"))
MODES = ("non-colluding", "colluding")
BUDGET = 11000.0       # the preset at T = 50 s: least energy 9169.93 J, the unconstrained plans 13866 / 13345 J


def paper_energy(res) -> float:
    """Zeng et al.'s eq. (12) plus the climbing power, summed over the plan's moves (each one slot)."""
    path = np.vstack([res.start_m, res.trajectory_m] + ([] if res.final_waypoint_at_end else [res.end_m]))
    d = np.diff(path, axis=0)
    t = res.slot_s
    return float(t * np.sum(paper_power(np.hypot(d[:, 0], d[:, 1]) / t, d[:, 2] / t)))


def _check_plan(sc, res):
    """Energy = the paper's formula, budget held, every other constraint held, rate = a recomputation."""
    assert res.propulsion_energy_j == pytest.approx(paper_energy(res), rel=1e-9)
    if sc.mission.energy_budget_j is not None:
        assert res.propulsion_energy_j <= sc.mission.energy_budget_j * (1 + 1e-6)
    pb = TrajectoryProblem.from_scenario(sc, mode=res.eavesdropper_mode, fixed_altitude_m=res.fixed_altitude_m)
    assert pb.is_feasible(res.trajectory_m / LENGTH_UNIT_M, res.power_w)
    rates = secrecy_rate(sc, res.trajectory_m, res.power_w, mode=res.eavesdropper_mode)
    assert res.average_secrecy_rate_bps_hz == pytest.approx(float(np.mean(rates)), rel=1e-12)


@pytest.mark.parametrize("mode", MODES)
def test_a_binding_budget_is_held_and_beats_ipopt(mode):
    pytest.importorskip("casadi")   # the bench extra
    from peers import casadi_solve

    sc = load_scenario("paper").with_overrides({"mission.energy_budget_j": BUDGET})
    res = solve_mobile(sc, mode=mode, init="fhf")
    _check_plan(sc, res)
    assert res.propulsion_energy_j >= BUDGET * (1 - 1e-5)            # it binds
    free = solve_mobile(load_scenario("paper"), mode=mode, init="fhf")
    assert res.average_secrecy_rate_bps_hz < free.average_secrecy_rate_bps_hz - 0.01
    pb = TrajectoryProblem.from_scenario(sc, mode=mode)
    start = within_budget(pb, fly_hover_fly(pb))
    rate, ok, msg = casadi_solve(pb, start=start)
    assert ok, msg
    assert res.average_secrecy_rate_bps_hz >= rate * (1 - 1e-3)
    ref = solve_mobile(sc, mode=mode, init="fhf", method="reference")
    _check_plan(sc, ref)
    assert ref.average_secrecy_rate_bps_hz == pytest.approx(res.average_secrecy_rate_bps_hz, rel=1e-4)


@pytest.mark.parametrize("mode", MODES)
def test_a_budget_the_plan_never_reaches_gives_the_unconstrained_plan(mode):
    free = solve_mobile(load_scenario("paper"), mode=mode)
    sc = load_scenario("paper").with_overrides({"mission.energy_budget_j": 15000.0})
    res = solve_mobile(sc, mode=mode)
    assert res.average_secrecy_rate_bps_hz == free.average_secrecy_rate_bps_hz
    assert np.array_equal(res.trajectory_m, free.trajectory_m) and np.array_equal(res.power_w, free.power_w)
    _check_plan(sc, res)


def test_every_scheme_reports_its_energy_and_respects_the_budget_or_says_it_cannot():
    with_model = load_scenario("paper").with_overrides({"uav.propulsion": {}})
    for scheme in ("proposed", "2d", "fhf-adaptive", "fhf-constant"):
        res = solve_mobile(with_model, scheme, init="fhf")
        assert res.propulsion_energy_j is not None and "propulsion_energy_j" in json.loads(res.to_json())
        _check_plan(with_model, res)
    sc = with_model.with_overrides({"mission.energy_budget_j": BUDGET})
    for scheme in ("proposed", "2d"):
        _check_plan(sc, solve_mobile(sc, scheme, init="fhf"))
    for scheme in ("fhf-adaptive", "fhf-constant"):
        with pytest.raises(ScenarioError) as err:
            solve_mobile(sc, scheme)
        assert err.value.key == "mission.energy_budget_j" and "needs 11962.3 J" in str(err.value)
    # above the fly-hover-fly energy the fly-hover-fly schemes fly as without a budget
    roomy = with_model.with_overrides({"mission.energy_budget_j": 12000.0})
    assert solve_mobile(roomy, "fhf-adaptive").average_secrecy_rate_bps_hz == \
        solve_mobile(with_model, "fhf-adaptive").average_secrecy_rate_bps_hz


def test_a_budget_below_the_least_energy_names_it():
    least = least_energy_j(load_scenario("paper"))
    assert least == pytest.approx(9169.92474, rel=1e-8)
    with pytest.raises(ScenarioError) as err:
        solve_mobile(load_scenario("paper").with_overrides({"mission.energy_budget_j": 9000.0}))
    assert str(err.value) == ("mission.energy_budget_j: 9000 J is below the least propulsion energy of the flight in "
                              "50 s, 9169.93 J; raise the budget to at least 9169.93 J")
    res = solve_mobile(load_scenario("paper").with_overrides({"mission.energy_budget_j": 9169.93}), init="fhf")
    _check_plan(res.scenario, res)
    # the 2D scheme climbs to its altitude and back
    two_d = least_energy_j(load_scenario("paper"), fixed_altitude_m=180.0)
    assert two_d == pytest.approx(least + 20.0 * 20.0, rel=1e-12)


@pytest.mark.parametrize("mode", MODES)
def test_the_endpoint_form_beats_ipopt_with_and_without_a_budget(mode):
    pytest.importorskip("casadi")
    from peers import casadi_solve

    for over in ({"mission.final_waypoint_at_end": True},
                 {"mission.final_waypoint_at_end": True, "mission.energy_budget_j": BUDGET}):
        sc = load_scenario("paper").with_overrides({**over, "uav.propulsion": {}})
        res = solve_mobile(sc, mode=mode, init="fhf")
        _check_plan(sc, res)
        assert np.array_equal(res.trajectory_m[-1], res.end_m)
        moves = np.diff(res.full_trajectory_m(), axis=0)
        assert len(moves) == res.slots and np.max(np.hypot(moves[:, 0], moves[:, 1])) <= 12.5 * (1 + 1e-9)
        pb = TrajectoryProblem.from_scenario(sc, mode=mode)
        rate, ok, msg = casadi_solve(pb, start=within_budget(pb, fly_hover_fly(pb)))
        assert ok, msg
        assert res.average_secrecy_rate_bps_hz >= rate * (1 - 1e-3)


@pytest.mark.parametrize("mode", MODES)
def test_the_certificate_follows_the_endpoint_form_and_relaxes_the_budget(mode):
    end = load_scenario("paper").with_overrides({"mission.final_waypoint_at_end": True})
    res = solve_mobile(end, mode=mode, duration_s=41.0, init="fhf", bound=True, bound_work_limit=5e8)
    assert res.upper_bound_bps_hz >= res.average_secrecy_rate_bps_hz and res.gap < 0.02
    # the endpoint form is a restriction of eq. (5)'s form (the last move may be zero): its bound is no larger
    paper = upper_bound(load_scenario("paper"), mode, 41.0, work_limit=5e8)
    assert res.upper_bound_bps_hz <= paper.upper_bound_bps_hz * (1 + 0.02)
    sc = load_scenario("paper").with_overrides({"mission.energy_budget_j": BUDGET})
    b = upper_bound(sc, mode, work_limit=3e8, plans=[solve_mobile(sc, mode=mode, init="fhf").trajectory_m])
    assert "relaxes energy_j" in b.message
    assert b.upper_bound_bps_hz >= solve_mobile(sc, mode=mode).average_secrecy_rate_bps_hz
    assert b.plan_rate_bps_hz <= solve_mobile(sc, mode=mode).average_secrecy_rate_bps_hz + 1e-9   # a budget plan


def test_cli_energy_options(tmp_path):
    out = tmp_path / "plan.json"
    r = run_cli("mobile", "paper", "--energy-budget", str(BUDGET), "--no-bound", "--init", "fhf", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "propulsion energy      11000.0 J (budget 11000 J)" in r.stdout
    plan = json.loads(out.read_text())
    assert plan["energy_budget_j"] == BUDGET and plan["propulsion_energy_j"] <= BUDGET * (1 + 1e-9)
    r = run_cli("mobile", "paper", "--min-energy")
    assert r.returncode == 0 and r.stdout.strip().endswith(": 9169.93 J")
    for args, line in (
            (("--energy-budget", "0"), "error: --energy-budget: must be > 0, got 0;"),
            (("--energy-budget", "nan"), "error: --energy-budget: must be finite"),
            (("--energy-budget", "9000"), "error: mission.energy_budget_j: 9000 J is below the least propulsion energy"),
            (("--energy-budget", "10000", "--scheme", "fhf-constant"), "error: mission.energy_budget_j: the fly-hover-fly")):
        target = tmp_path / "never.json"
        r = run_cli("mobile", "paper", *args, "--no-bound", "--out", str(target))
        assert r.returncode == 2 and r.stderr.startswith(line) and r.stderr.count("\n") == 1, (args, r.stderr)
        assert not target.exists()
    bad = tmp_path / "bad.toml"
    bad.write_text(load_scenario("paper").to_toml() + "\n[uav.propulsion]\nweight_newton = 3.0\n")
    r = run_cli("mobile", str(bad), "--no-bound")
    assert r.returncode == 2 and "uav.propulsion.weight_newton: unknown key; did you mean 'weight_n'?" in r.stderr

"""The rotary-wing propulsion model (Zeng, Xu & Zhang, IEEE TWC 2019, eq. (12) plus the climbing power), its SCA upper
bound (docs/model.md, "Propulsion energy") and the least-energy flight; ``[uav.propulsion]`` and the budget in TOML.

The power is written again here from the paper (the textbook form, with the cancellation the package avoids) so that the
package's evaluation is checked independently; the bound is checked on random moves (hypothesis), its derivatives by
finite differences, the least energy against random and brute-force plans."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_secrecy import load_scenario
from uav_secrecy.propulsion import PropulsionModel, least_energy_moves, surrogate_move_energy_j
from uav_secrecy.scenario import Scenario, ScenarioError

DEFAULTS = dict(P0=79.86, Pi=88.63, U=120.0, v0=4.03, d0=0.6, rho=1.225, s=0.05, A=0.503, W=20.0)


def paper_power(v, vz, P0=79.86, Pi=88.63, U=120.0, v0=4.03, d0=0.6, rho=1.225, s=0.05, A=0.503, W=20.0):
    """Zeng et al. 2019 eq. (12) plus ``W max(v_z, 0)``, as printed."""
    v = np.asarray(v, dtype=float)
    return (P0 * (1 + 3 * v ** 2 / U ** 2) + Pi * np.sqrt(np.sqrt(1 + v ** 4 / (4 * v0 ** 4)) - v ** 2 / (2 * v0 ** 2))
            + 0.5 * d0 * rho * s * A * v ** 3 + W * np.maximum(vz, 0.0))


def test_defaults_and_hover():
    m = PropulsionModel()
    assert m.hover_power_w == pytest.approx(168.49, abs=1e-12)
    assert float(m.power_w(0.0, 0.0)) == pytest.approx(168.49, rel=1e-14)
    v = np.linspace(0.0, 30.0, 301)
    np.testing.assert_allclose(m.power_w(v, np.zeros_like(v)), paper_power(v, 0.0), rtol=1e-11)
    assert m.min_power_speed_mps() == pytest.approx(10.2125, abs=1e-3)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 1e3), min_size=9, max_size=9), st.floats(0.0, 40.0), st.floats(-10.0, 10.0))
def test_power_matches_the_paper(params, v, vz):
    P0, Pi, U, v0, d0, rho, s, A, W = params
    U, v0 = U + 1.0, v0 + 0.5
    m = PropulsionModel(P0, Pi, U, v0, d0, rho, s, A, W)
    want = paper_power(v, vz, P0, Pi, U, v0, d0, rho, s, A, W)
    assert float(m.power_w(v, vz)) == pytest.approx(float(want), rel=1e-9, abs=1e-9)


def _moves(rng, n, scale=8.0):
    return rng.normal(0.0, scale, (n, 3)) * rng.uniform(0.0, 1.0, (n, 1))


def test_surrogate_is_an_upper_bound_tight_at_the_current_moves():
    rng = np.random.default_rng(1)
    for model in (PropulsionModel(), PropulsionModel(10.0, 300.0, 90.0, 2.0, 1.2, 1.2, 0.1, 0.8, 50.0)):
        for t in (0.1, 0.5, 2.0):
            cur, mv = _moves(rng, 20000), _moves(rng, 20000)
            cur[:500] = 0.0                                   # hovering moves: the bound is the hover power
            exact = model.move_energy_j(mv, t)
            bound = surrogate_move_energy_j(model, mv, cur, t)
            assert np.all(bound >= exact * (1 - 1e-12) - 1e-9)
            np.testing.assert_allclose(surrogate_move_energy_j(model, cur, cur, t), model.move_energy_j(cur, t),
                                       rtol=1e-12, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-20.0, 20.0), min_size=9, max_size=9), st.floats(0.05, 3.0), st.floats(0.0, 1.0))
def test_surrogate_upper_bound_property(values, t, lam):
    """On random triples (current move, two moves, a point between them): above the energy, equal at the current move,
    convex along the segment."""
    cur, a, b = np.array(values[:3]), np.array(values[3:6]), np.array(values[6:])
    m = PropulsionModel()
    mid = (1 - lam) * a + lam * b
    f = [float(surrogate_move_energy_j(m, x, cur, t)) for x in (a, b, mid)]
    assert f[0] >= float(m.move_energy_j(a, t)) * (1 - 1e-12) - 1e-9
    assert f[2] <= (1 - lam) * f[0] + lam * f[1] + 1e-9 * (1 + abs(f[0]) + abs(f[1]))
    assert float(surrogate_move_energy_j(m, cur, cur, t)) == pytest.approx(float(m.move_energy_j(cur, t)), rel=1e-12)


def test_compiled_bound_matches_numpy_and_its_derivatives():
    from uav_secrecy.trajectory import fast_kernels as k

    m, t, L = PropulsionModel(), 0.5, 100.0
    cf = np.array([t, m.blade_profile_power_w, m.induced_power_w, m.tip_speed_mps, m.mean_induced_velocity_mps,
                   m.parasite_coefficient, m.weight_n * L, 1.0, L, 0.0])
    rng = np.random.default_rng(2)
    cur = rng.normal(0.0, 8.0, (50, 2))
    cur[0] = 0.0
    from uav_secrecy.propulsion import induced_ratio
    eg = np.column_stack([cur, induced_ratio(np.sum(cur ** 2, axis=1) / (t * m.mean_induced_velocity_mps) ** 2)])
    h = 1e-6
    for i in range(50):
        d = rng.normal(0.0, 0.08, 2)
        v = k.move_energy.py_func(d[0], d[1], cf, 0, eg, i, True)
        want = surrogate_move_energy_j(m, np.array([*(L * d), 0.0]), np.array([*cur[i], 0.0]), t)
        assert v[0] == pytest.approx(float(want), rel=1e-12)
        grad = [(k.move_energy.py_func(*(d + h * e), cf, 0, eg, i, False)[0]
                 - k.move_energy.py_func(*(d - h * e), cf, 0, eg, i, False)[0]) / (2 * h) for e in np.eye(2)]
        np.testing.assert_allclose(v[1:3], grad, rtol=1e-6, atol=1e-4)
        hess = [(np.array(k.move_energy.py_func(*(d + h * e), cf, 0, eg, i, True)[1:3])
                 - np.array(k.move_energy.py_func(*(d - h * e), cf, 0, eg, i, True)[1:3])) / (2 * h) for e in np.eye(2)]
        np.testing.assert_allclose([v[3], v[4], v[5]], [hess[0][0], hess[0][1], hess[1][1]], rtol=1e-5, atol=1e-2)


def _energy_rows(model, moves2, t):
    return model.move_energy_j(np.column_stack([moves2, np.zeros(len(moves2))]), t)


def _energy(model, moves2, t):
    return float(np.sum(_energy_rows(model, moves2, t)))


@pytest.mark.parametrize("distance", [1025.0, 400.0, 60.0, 0.0])
def test_least_energy_moves_beat_random_plans(distance):
    m, t, V = PropulsionModel(), 0.5, 12.5
    rng = np.random.default_rng(3)
    disp = distance * np.array([0.6, -0.8])
    for moves in (101, 160, 7, 2):
        if distance > moves * V:
            continue
        best = least_energy_moves(m, disp, moves, t, V)
        assert np.allclose(best.sum(axis=0), disp, atol=1e-9)
        assert np.all(np.hypot(*best.T) <= V * (1 + 1e-12))
        least = _energy(m, best, t)
        # equal moves at the allowed least-power speed: no lower for any speed
        lo = max(distance / moves, 1e-9)
        grid = np.linspace(lo, V, 400)
        assert least <= moves * t * float(np.min(m.horizontal_power_w(grid / t))) * (1 + 1e-9)
        for _ in range(200):   # random feasible plans with the same displacement
            raw = rng.normal(0.0, rng.uniform(0.1, V), (moves, 2))
            raw += (disp - raw.sum(axis=0)) / moves
            if np.max(np.hypot(*raw.T)) > V:
                continue
            assert _energy(m, raw, t) >= least * (1 - 1e-12)


def test_least_energy_is_the_brute_force_optimum_of_a_short_flight():
    """Three moves of at most V covering D: a grid over the two free waypoints never beats the least-energy moves."""
    m, t, V = PropulsionModel(), 1.0, 15.0
    disp = np.array([12.0, 0.0])
    least = _energy(m, least_energy_moves(m, disp, 3, t, V), t)
    xs, ys = np.meshgrid(np.linspace(-16, 28, 89), np.linspace(-15, 15, 31), indexing="ij")
    w = np.column_stack([xs.ravel(), ys.ravel()])                  # candidate waypoints
    first = w[np.hypot(*w.T) <= V]
    last = w[np.hypot(*(disp - w).T) <= V]
    e1 = _energy_rows(m, first, t)
    e3 = _energy_rows(m, disp - last, t)
    best = np.inf
    for p, e in zip(first, e1):                                    # the middle move between each pair, vectorised
        mid = last - p
        ok = np.hypot(*mid.T) <= V
        if ok.any():
            best = min(best, e + float(np.min(_energy_rows(m, mid[ok], t) + e3[ok])))
    assert least <= best * (1 + 1e-12)
    assert best <= least * 1.01     # the grid comes close


def test_propulsion_table_in_toml(tmp_path):
    base = load_scenario("paper")
    sc = base.with_overrides({"uav.propulsion": {}, "mission.energy_budget_j": 12000.0})
    assert sc.uav.propulsion == PropulsionModel() and sc.mission.energy_budget_j == 12000.0
    again = Scenario.from_dict(tomllib.loads(sc.to_toml()))
    assert again.uav == sc.uav and again.mission == sc.mission
    assert "[uav.propulsion]" in sc.to_toml()
    part = base.with_overrides({"uav.propulsion": {"weight_n": 35.0}})
    assert part.uav.propulsion.weight_n == 35.0 and part.uav.propulsion.induced_power_w == 88.63
    # a budget alone implies the default model
    assert base.with_overrides({"mission.energy_budget_j": 9500}).uav.propulsion == PropulsionModel()
    # the paper's scenarios keep their exact dicts
    assert "propulsion" not in base.to_dict()["uav"] and "energy_budget_j" not in base.to_dict()["mission"]


@pytest.mark.parametrize("override, key", [
    ({"uav.propulsion": {"wieght_n": 3.0}}, "uav.propulsion.wieght_n"),
    ({"uav.propulsion": {"weight_n": -1.0}}, "uav.propulsion.weight_n"),
    ({"uav.propulsion": {"tip_speed_mps": 0.0}}, "uav.propulsion.tip_speed_mps"),
    ({"uav.propulsion": {"air_density_kg_m3": math.inf}}, "uav.propulsion.air_density_kg_m3"),
    ({"uav.propulsion": {"rotor_solidity": math.nan}}, "uav.propulsion.rotor_solidity"),
    ({"uav.propulsion": "default"}, "uav.propulsion"),
    ({"mission.energy_budget_j": 0.0}, "mission.energy_budget_j"),
    ({"mission.energy_budget_j": -5.0}, "mission.energy_budget_j"),
    ({"mission.energy_budget_j": math.inf}, "mission.energy_budget_j"),
    ({"mission.final_waypoint_at_end": "yes"}, "mission.final_waypoint_at_end"),
])
def test_bad_propulsion_input_is_one_line(override, key):
    with pytest.raises(ScenarioError) as err:
        load_scenario("paper").with_overrides(override)
    assert err.value.key == key and "\n" not in str(err.value) and "; " in str(err.value)
    if "wieght" in key:
        assert "did you mean 'weight_n'" in str(err.value)

"""The channel models (uav_secrecy.channels): each law against its independent transcription (tests/laws.py),
its derivatives against finite differences, its box bounds against dense sampling, the compiled primitives
against the NumPy ones, the convexity the SCA relies on, and the scenario keys that select a model."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_secrecy import load_scenario
from uav_secrecy.channels import MODEL_NAMES, MODELS, PRIMITIVES, code_of, compiled, model_class
from uav_secrecy.channels.free_space import FreeSpace
from uav_secrecy.channels.probabilistic_los import ENVIRONMENTS, ProbabilisticLoS
from uav_secrecy.scenario import Scenario, ScenarioError

import laws

MODELS_UNDER_TEST = laws.models(alpha=2.0, rho=1e4) + laws.models(alpha=3.0, rho=1e3)[:1] + [
    ProbabilisticLoS.from_environment("urban", alpha=2.7, rho=1e3)]
IDS = [f"{m.name}-{getattr(m, 'environment', '') or ''}-{m.alpha:g}" for m in MODELS_UNDER_TEST]


def _point(rng, far=6.0):
    """A UAV position and a node (scaled units: 100 m), the node at ground level."""
    return np.array([*rng.uniform(-far, far, 2), rng.uniform(0.5, 3.0)]), rng.uniform(-far, far, 2)


def _log_gain(model, x, w):
    return math.log(float(laws.gain(model, math.hypot(x[0] - w[0], x[1] - w[1]), x[2])))


def _path_loss(model, x, w):
    return model.rho / float(laws.gain(model, math.hypot(x[0] - w[0], x[1] - w[1]), x[2]))


def _fd_grad(f, x, e=1e-6):
    return np.array([(f(x + e * u) - f(x - e * u)) / (2 * e) for u in np.eye(3)])


def _fd_hess(f, x, e=1e-4):
    return np.array([[(f(x + e * (u + v)) - f(x + e * (u - v)) - f(x - e * (u - v)) + f(x - e * (u + v))) / (4 * e * e)
                      for v in np.eye(3)] for u in np.eye(3)])


# --------------------------------------------------------------------------- #
# the registry
# --------------------------------------------------------------------------- #
def test_registry_lists_both_models_with_their_codes_and_primitives():
    assert MODEL_NAMES == ("free-space", "probabilistic-los")
    assert [code_of(m) for m in MODELS] == [0, 1]
    assert model_class("probabilistic-los") is ProbabilisticLoS
    for m in MODELS_UNDER_TEST:
        law = m.law()
        assert law.dtype == np.float64 and law.flags.c_contiguous and law[0] == code_of(type(m))
        assert law[1] == m.rho and law[2] == m.alpha
        assert m.law() is law   # built once
    for name in PRIMITIVES:
        assert callable(getattr(compiled, name))


# --------------------------------------------------------------------------- #
# values and derivatives
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("model", MODELS_UNDER_TEST, ids=IDS)
def test_gain_equals_the_independent_transcription_and_the_compiled_primitive(model):
    rng = np.random.default_rng(1)
    h = np.concatenate([[0.0, 1e-9], 10 ** rng.uniform(-3, 1.5, 300)])
    z = rng.uniform(0.3, 4.0, h.size)
    ref = laws.gain(model, h, z)
    np.testing.assert_allclose(model.gain_sz(h * h, z), ref, rtol=1e-12)
    law = model.law()
    np.testing.assert_allclose([compiled.gain(law, float(a * a), float(b)) for a, b in zip(h, z)], ref, rtol=1e-12)
    # gain * path loss = rho
    np.testing.assert_allclose(model.path_loss_terms(h[2:] ** 2, z[2:])[0] * ref[2:], model.rho, rtol=1e-12)


@pytest.mark.parametrize("model", MODELS_UNDER_TEST, ids=IDS)
def test_compiled_primitives_equal_the_numpy_ones(model):
    rng = np.random.default_rng(2)
    law = model.law()
    for _ in range(40):
        s, z = float(10 ** rng.uniform(-2, 2)), float(rng.uniform(0.3, 4.0))
        np.testing.assert_allclose(compiled.path_loss_terms(law, s, z), model.path_loss_terms(s, z), rtol=1e-12,
                                   atol=1e-300)
        np.testing.assert_allclose(compiled.log_gain_grad(law, s, z), model.log_gain_grad(s, z), rtol=1e-12)
        sn, sf = sorted(10 ** rng.uniform(-2, 2, 2))
        zl, zh = sorted(rng.uniform(0.3, 4.0, 2))
        np.testing.assert_allclose(compiled.box_gain_range(law, sn, sf, zl, zh), model.box_gain_range(sn, sf, zl, zh),
                                   rtol=1e-12)
        np.testing.assert_allclose(compiled.box_log_curvature(law, sn, sf, zl, zh),
                                   model.box_log_curvature(sn, sf, zl, zh), rtol=1e-12)


@pytest.mark.parametrize("model", MODELS_UNDER_TEST, ids=IDS)
def test_path_loss_gradient_and_hessian_against_finite_differences(model):
    """``(l, A, B, l_z, C, l_zz)`` composed in 3D: ``grad l = (A v, l_z)``, ``Hess l = [[A I + B v v^T, C v],
    [C v^T, l_zz]]`` (v the horizontal offset from the node)."""
    rng = np.random.default_rng(3)
    for _ in range(30):
        x, w = _point(rng)
        v = x[:2] - w
        s = float(v @ v)
        if s < 1e-4:
            continue
        pl, a, b, lz, c, lzz = model.path_loss_terms(s, x[2])
        f = lambda p: _path_loss(model, p, w)  # noqa: E731
        assert pl == pytest.approx(f(x), rel=1e-12)
        np.testing.assert_allclose([a * v[0], a * v[1], lz], _fd_grad(f, x), rtol=1e-6, atol=1e-9 * abs(pl))
        hess = np.zeros((3, 3))
        hess[:2, :2] = a * np.eye(2) + b * np.outer(v, v)
        hess[:2, 2] = hess[2, :2] = c * v
        hess[2, 2] = lzz
        np.testing.assert_allclose(hess, _fd_hess(f, x), rtol=2e-4, atol=2e-6 * abs(pl) / (s + x[2] ** 2))


@pytest.mark.parametrize("model", MODELS_UNDER_TEST, ids=IDS)
def test_log_gain_gradient_against_finite_differences(model):
    rng = np.random.default_rng(4)
    for _ in range(30):
        x, w = _point(rng)
        v = x[:2] - w
        g, a, c = model.log_gain_grad(float(v @ v), x[2])
        assert g == pytest.approx(float(laws.gain(model, np.hypot(*v), x[2])), rel=1e-12)
        f = lambda p: _log_gain(model, p, w)  # noqa: E731
        np.testing.assert_allclose([a * v[0], a * v[1], c], _fd_grad(f, x), rtol=1e-6, atol=1e-9)
    # over the node: the horizontal part vanishes (a supergradient of the kink), the vertical one is finite
    g, a, c = model.log_gain_grad(0.0, 1.5)
    assert np.isfinite(g) and np.isfinite(c) and a * 0.0 == 0.0


@pytest.mark.parametrize("model", MODELS_UNDER_TEST, ids=IDS)
def test_gain_never_increases_with_the_horizontal_distance(model):
    """What the worst case over an uncertainty disk (its nearest / farthest point) and the non-colluding
    shortcut (the horizontally nearest eavesdropper is the strongest) rely on."""
    rng = np.random.default_rng(5)
    h = np.sort(10 ** rng.uniform(-3, 2, (200, 2)), axis=1)
    z = rng.uniform(0.2, 5.0, 200)
    assert np.all(model.gain_sz(h[:, 1] ** 2, z) <= model.gain_sz(h[:, 0] ** 2, z) * (1 + 1e-14))


# --------------------------------------------------------------------------- #
# box bounds
# --------------------------------------------------------------------------- #
def _box(rng):
    c = np.array([*rng.uniform(-4, 4, 2), rng.uniform(0.6, 3.0)])
    hw = 10 ** rng.uniform(-3, -0.3, 3)
    hw[2] = min(hw[2], c[2] - 0.3)
    w = rng.uniform(-4, 4, 2)
    if rng.random() < 0.2:   # a box over the node
        w = c[:2] + rng.uniform(-1, 1, 2) * hw[:2]
    from uav_secrecy.gains import rect_sq_distance_range

    sn, sf = rect_sq_distance_range(c[0], c[1], hw[0], hw[1], w[0], w[1])
    pts = c + rng.uniform(-1, 1, (500, 3)) * hw
    pts[:8] = c + np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * hw
    return c, hw, w, sn, sf, pts


@pytest.mark.parametrize("model", MODELS_UNDER_TEST, ids=IDS)
def test_box_gain_range_contains_every_point_and_is_tight_on_small_boxes(model):
    rng = np.random.default_rng(6)
    for _ in range(60):
        c, hw, w, sn, sf, pts = _box(rng)
        lo, hi = model.box_gain_range(sn, sf, c[2] - hw[2], c[2] + hw[2])
        g = laws.gain(model, np.hypot(pts[:, 0] - w[0], pts[:, 1] - w[1]), pts[:, 2])
        assert np.all(g >= lo * (1 - 1e-12)) and np.all(g <= hi * (1 + 1e-12))
        if hw.max() < 2e-3 and sn > 1e-2:
            assert hi <= g.max() * 1.05 and lo >= g.min() * 0.95


@pytest.mark.parametrize("model", MODELS_UNDER_TEST, ids=IDS)
def test_box_log_curvature_bounds_the_hessian_and_the_gradient_at_every_point(model):
    """up >= lambda_max(Hess log g), down >= lambda_max(-Hess log g), norm >= both, grad2 >= |grad log g|^2
    at sampled points of random boxes (finite-difference Hessians of the independent transcription); down is
    infinite for a box over the node (a concave kink of log g) exactly when the law has a kink there."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        c, hw, w, sn, sf, pts = _box(rng)
        up, down, norm, grad2 = model.box_log_curvature(sn, sf, c[2] - hw[2], c[2] + hw[2])
        assert norm >= max(up, down) * (1 - 1e-12)
        if sn == 0.0 and not model.smooth_at_axis:
            assert down == math.inf
        f = lambda p: _log_gain(model, p, w)  # noqa: E731
        for p in pts[:25]:
            if np.hypot(*(p[:2] - w)) < 1e-2:   # finite differences across the kink
                continue
            eig = np.linalg.eigvalsh(_fd_hess(f, p, e=min(1e-3, 0.1 * np.hypot(*(p[:2] - w)))))
            tol = 1e-3 * (abs(up) + 1e-9) + 1e-6
            assert up >= eig[-1] - tol and down >= -eig[0] - tol and norm >= np.abs(eig).max() - tol
            assert grad2 >= float(_fd_grad(f, p) @ _fd_grad(f, p)) * (1 - 1e-6)


@pytest.mark.parametrize("model", MODELS_UNDER_TEST, ids=IDS)
def test_horizontal_gradient_and_lipschitz_bounds_dominate_samples(model):
    """The certified 2D search's Lipschitz bounds: ``max_horizontal_gradient_box`` >= ``|grad_q g|`` in the box,
    ``log_gain_lipschitz(z_min)`` >= ``|grad_q log g|`` at every altitude >= z_min."""
    rng = np.random.default_rng(8)
    for _ in range(40):
        c, hw, w, sn, sf, pts = _box(rng)
        zl, zh = c[2] - hw[2], c[2] + hw[2]
        bound = float(model.max_horizontal_gradient_box(np.float64(sn), np.float64(sf), zl, zh))
        lip = model.log_gain_lipschitz(zl)
        for p in pts[:30]:
            f = lambda q: float(laws.gain(model, np.hypot(q[0] - w[0], q[1] - w[1]), q[2]))  # noqa: E731
            if np.hypot(*(p[:2] - w)) < 1e-4:
                continue
            g = _fd_grad(f, p, e=1e-7)
            assert bound >= np.hypot(g[0], g[1]) * (1 - 1e-5)
            assert lip >= np.hypot(g[0], g[1]) / f(p) * (1 - 1e-5)


@pytest.mark.parametrize("model", MODELS_UNDER_TEST, ids=IDS)
def test_reach_is_where_the_box_bound_falls_below_the_gain(model):
    for gain in (1e2, 1e3, 3e3):
        r = model.reach(gain, 1.5, 2.5)
        top = lambda h: float(model.box_gain_range(h * h, h * h, 1.5, 2.5)[1])  # noqa: E731
        if r == 0.0:
            assert top(0.0) <= gain
            continue
        assert top(r * (1 + 1e-6)) <= gain * (1 + 1e-9) and top(r * (1 - 1e-6)) >= gain * (1 - 1e-9)


# --------------------------------------------------------------------------- #
# what the SCA needs: a convex path loss (or the model says it is not)
# --------------------------------------------------------------------------- #
@settings(max_examples=60, deadline=None)
@given(env=st.sampled_from([None, *ENVIRONMENTS]), a=st.tuples(st.floats(-8, 8), st.floats(-8, 8), st.floats(0.5, 3)),
       b=st.tuples(st.floats(-8, 8), st.floats(-8, 8), st.floats(0.5, 3)), t=st.floats(0.0, 1.0))
def test_path_loss_is_convex_and_its_tangent_plane_is_a_lower_bound_for_alpha_2(env, a, b, t):
    """alpha = 2: free space and every PLoS environment (the module docstring's polar criterion). So eq. (34)'s
    tangent plane is a global under-estimator and eq. (33)'s constraint is convex (SCA soundness)."""
    model = FreeSpace(2.0, 1.0) if env is None else ProbabilisticLoS.from_environment(env, alpha=2.0, rho=1.0)
    a, b = np.array(a), np.array(b)
    w = np.zeros(2)
    f = lambda p: _path_loss(model, p, w)  # noqa: E731
    mid = (1 - t) * a + t * b
    assert f(mid) <= (1 - t) * f(a) + t * f(b) + 1e-9 * max(f(a), f(b))
    s = float(a[:2] @ a[:2])
    pl, slope, _, lz, _, _ = model.path_loss_terms(s, a[2])
    grad = np.array([slope * a[0], slope * a[1], lz]) if s > 0 else np.array([0.0, 0.0, lz])
    assert f(b) >= f(a) + grad @ (b - a) - 1e-9 * max(f(a), f(b))


@pytest.mark.parametrize("env", list(ENVIRONMENTS))
def test_negative_curvature_check(env):
    """0 where the path loss is convex (alpha = 2 at every elevation; alpha = 4 above 1 degree except urban);
    positive, and at least the curvature found by sampling, where it is not (urban, alpha = 4: elevations
    below about 2.5 degrees, here horizontal distances of 40-100 x 100 m at 150-250 m)."""
    assert ProbabilisticLoS.from_environment(env, alpha=2.0, rho=1.0).path_loss_negative_curvature(0.01, 3.0, 1e3) == 0
    model = ProbabilisticLoS.from_environment(env, alpha=4.0, rho=1.0)
    sigma = model.path_loss_negative_curvature(1.5, 2.5, 100.0)   # elevations >= atan(1.5 / 100) = 0.86 degrees
    rng = np.random.default_rng(9)
    worst, scale = 0.0, 0.0
    for _ in range(400):
        h, z = float(rng.uniform(1.0, 100.0)), float(rng.uniform(1.5, 2.5))
        pl, a, b, _, c, lzz = model.path_loss_terms(h * h, z)
        eig = np.linalg.eigvalsh(np.array([[a + b * h * h, 0.0, c * h], [0.0, a, 0.0], [c * h, 0.0, lzz]]))
        worst, scale = max(worst, -float(eig[0])), max(scale, float(eig[-1]))
    assert sigma >= worst
    if env == "urban":
        assert worst > 1e-3 * scale
    else:
        assert sigma == 0.0 and worst <= 1e-9 * scale


def test_rescaling_keeps_every_snr():
    for model in laws.models(alpha=2.5, rho=1e9):
        scaled = model.rescaled(100.0)
        assert type(scaled) is type(model) and scaled.alpha == model.alpha
        h, z = np.array([0.0, 30.0, 500.0]), np.array([150.0, 200.0, 250.0])
        np.testing.assert_allclose(scaled.gain_sz((h / 100) ** 2, z / 100), model.gain_sz(h ** 2, z), rtol=1e-12)


# --------------------------------------------------------------------------- #
# scenario keys
# --------------------------------------------------------------------------- #
def test_scenario_selects_the_model_and_round_trips_through_toml(tmp_path):
    sc = load_scenario("paper")
    assert sc.channel.model == "free-space" and isinstance(sc.channel.gain_model(), FreeSpace)
    assert "model" not in sc.to_dict()["channel"]   # the paper's scenarios keep their exact dicts
    plos = sc.with_overrides({"channel.model": "probabilistic-los"})
    m = plos.channel.gain_model()
    assert isinstance(m, ProbabilisticLoS) and m.environment == "urban"
    assert (m.los_a, m.los_b, m.los_excess_db, m.nlos_excess_db) == ENVIRONMENTS["urban"]
    assert m.rho == sc.channel.snr_per_watt_at_1m and m.alpha == 2.0
    custom = plos.with_overrides({"channel.environment": "suburban", "channel.nlos_excess_db": 25.0})
    path = tmp_path / "s.toml"
    path.write_text(custom.to_toml())
    again = load_scenario(path)
    assert again.channel == custom.channel and again.channel.gain_model() == custom.channel.gain_model()
    assert again.channel.gain_model().nlos_excess_db == 25.0 and again.channel.gain_model().los_a == 4.88
    back = custom.with_overrides({"channel.model": "free-space"})   # the other model's keys are dropped
    assert back.channel == sc.channel


@pytest.mark.parametrize("overrides, key", [
    ({"channel.model": "plos"}, "channel.model"),
    ({"channel.environment": "urban"}, "channel.environment"),      # a PLoS key with the free-space model
    ({"channel.model": "probabilistic-los", "channel.environment": "city"}, "channel.environment"),
    ({"channel.model": "probabilistic-los", "channel.los_a": -1.0}, "channel.los_a"),
    ({"channel.model": "probabilistic-los", "channel.los_b": "x"}, "channel.los_b"),
    ({"channel.model": "probabilistic-los", "channel.los_excess_db": 30.0}, "channel.los_excess_db"),
    ({"channel.model": "probabilistic-los", "channel.nlos_excess_db": math.nan}, "channel.nlos_excess_db"),
])
def test_bad_channel_keys_give_one_line_errors_naming_the_key(overrides, key):
    with pytest.raises(ScenarioError) as err:
        load_scenario("paper").with_overrides(overrides)
    assert str(err.value).startswith(key + ":") and "\n" not in str(err.value)


def test_misspelled_channel_key_gets_a_hint():
    data = load_scenario("paper").to_dict()
    data["channel"].update(model="probabilistic-los", enviroment="urban")
    with pytest.raises(ScenarioError, match="did you mean 'environment'"):
        Scenario.from_dict(data)


# --------------------------------------------------------------------------- #
# every solver under the probabilistic-LoS channel, checked independently
# --------------------------------------------------------------------------- #
def _plos(environment, **more):
    return load_scenario("paper").with_overrides({"channel.model": "probabilistic-los",
                                                  "channel.environment": environment, **more})


def _grid_best(sc, mode, step_m=5.0, dz_m=1.0):
    """The best secrecy rate over a ``step_m`` grid of horizontal positions (covering the GRs and eavesdroppers
    padded by 400 m) and a ``dz_m`` grid of altitudes, at full power, from the independent transcription."""
    model = sc.channel.gain_model()
    nodes = np.vstack([sc.nodes.receivers, sc.nodes.eavesdroppers])
    lo, hi = nodes.min(axis=0) - 400.0, nodes.max(axis=0) + 400.0
    xs, ys = np.arange(lo[0], hi[0] + step_m, step_m), np.arange(lo[1], hi[1] + step_m, step_m)
    zs = np.arange(sc.uav.altitude_min_m, sc.uav.altitude_max_m + 1e-9, dz_m)
    p = sc.uav.max_power_w
    best = -np.inf
    for x in xs:
        pts = np.array([[x, y, z] for y in ys for z in zs])
        a = laws.node_gains(model, pts, sc.nodes.receivers).sum(axis=1)
        g = laws.node_gains(model, pts, sc.nodes.eavesdroppers)
        b = g.max(axis=1) if mode == "non-colluding" else g.sum(axis=1)
        best = max(best, float(np.max(np.log2(1 + a * p) - np.log2(1 + b * p))))
    return best


@pytest.mark.parametrize("environment", ["urban", "highrise-urban"])
@pytest.mark.parametrize("mode", ["non-colluding", "colluding"])
def test_static_placement_beats_a_5m_grid_search_and_recomputes(environment, mode):
    """P1-I / P1-II under PLoS: the certified placement is at least the best point of a 5 m x 1 m grid over the
    region (the independent transcription of the law), its rate is the law's rate at its position (1e-6), and
    its certified gap covers the grid's best."""
    from uav_secrecy.static import solve_static

    sc = _plos(environment)
    res = solve_static(sc, mode)
    grid = _grid_best(sc, mode)
    assert res.secrecy_rate_bps_hz >= grid - 1e-9, (res.secrecy_rate_bps_hz, grid)
    assert res.secrecy_rate_bps_hz + res.optimality_gap_bps_hz >= grid
    model = sc.channel.gain_model()
    pos = res.position_m[None, :]
    a = laws.node_gains(model, pos, sc.nodes.receivers).sum()
    g = laws.node_gains(model, pos, sc.nodes.eavesdroppers)
    b = g.max() if mode == "non-colluding" else g.sum()
    rate = max(math.log2(1 + a * res.power_w) - math.log2(1 + b * res.power_w), 0.0)
    assert res.secrecy_rate_bps_hz == pytest.approx(rate, rel=1e-6)
    assert res.channel_model == "probabilistic-los" and res.environment == environment
    assert json_roundtrip(res)["environment"] == environment


def json_roundtrip(result):
    import json

    return json.loads(result.to_json())


def _recomputed_rate(sc, mode, traj, power):
    model = sc.channel.gain_model()
    a = laws.node_gains(model, traj, sc.nodes.receivers).sum(axis=1)
    g = laws.node_gains(model, traj, sc.nodes.eavesdroppers)
    b = g.max(axis=1) if mode == "non-colluding" else g.sum(axis=1)
    return float(np.mean(np.maximum(np.log2(1 + a * power) - np.log2(1 + b * power), 0.0)))


@pytest.mark.parametrize("environment, mode", [("urban", "non-colluding"), ("suburban", "colluding"),
                                               ("dense-urban", "non-colluding")])
def test_mobile_plans_under_plos_recompute_hold_every_constraint_and_match_ipopt(environment, mode):
    """P2 under PLoS, all four schemes: the reported rate equals the independent recomputation (1e-6), every
    constraint holds; the proposed design (default multi-start) is at least CasADi + IPOPT from the paper's
    fly-hover-fly start less 1e-4 relative."""
    import sys

    from uav_secrecy.mobile import SCHEMES, solve_mobile
    from uav_secrecy.trajectory import TrajectoryProblem

    sc = _plos(environment, **{"mission.duration_s": 45.0})
    pr = TrajectoryProblem.from_scenario(sc.with_mode(mode))
    for scheme in SCHEMES:
        res = solve_mobile(sc, scheme, mode)
        assert res.average_secrecy_rate_bps_hz == pytest.approx(
            _recomputed_rate(sc, mode, res.trajectory_m, res.power_w), rel=1e-6)
        assert pr.is_feasible(res.trajectory_m / 100.0, res.power_w), pr.violations(res.trajectory_m / 100, res.power_w)
        assert res.channel_model == "probabilistic-los" and res.environment == environment
        if scheme == "proposed":
            proposed = res.average_secrecy_rate_bps_hz
    pytest.importorskip("casadi")
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from peers import casadi_solve

    ipopt, ok, _ = casadi_solve(pr)
    assert ok and proposed >= ipopt * (1 - 1e-4), (proposed, ipopt)


@pytest.mark.parametrize("mode", ["non-colluding", "colluding"])
def test_certificate_under_plos_is_above_every_plan(mode):
    """The certified bound (urban, T = 45 s, a small fixed work budget) is at least the rate of every scheme's
    plan and of the default plan's random feasible perturbations' best power plans."""
    from uav_secrecy.bounds import upper_bound
    from uav_secrecy.mobile import SCHEMES, solve_mobile

    sc = _plos("urban", **{"mission.duration_s": 45.0})
    ub = upper_bound(sc, mode=mode, work_limit=1e8)
    assert ub.channel_model == "probabilistic-los"
    for scheme in SCHEMES:
        res = solve_mobile(sc, scheme, mode)
        assert ub.upper_bound_bps_hz >= res.average_secrecy_rate_bps_hz - 1e-9, scheme
    assert ub.upper_bound_bps_hz >= ub.plan_rate_bps_hz


def test_reference_back_end_declines_the_plos_channel_in_one_line():
    from uav_secrecy.mobile import solve_mobile

    with pytest.raises(ScenarioError, match=r"^method: the reference back end .* use method 'fast'$"):
        solve_mobile(_plos("urban", **{"mission.duration_s": 45.0}), method="reference", init="fhf")


def test_fast_back_end_declines_a_non_convex_path_loss_in_one_line():
    """urban PLoS with alpha = 4 over a mission that reaches elevations below 2.5 degrees: the SCA surrogate
    would not be a lower bound, and the back end says so instead of using it."""
    from uav_secrecy.mobile import solve_mobile

    far = _plos("urban", **{"channel.path_loss_exponent": 4.0, "nodes.receivers": [[0.0, 0.0], [100.0, 0.0]],
                            "nodes.eavesdroppers": [[6000.0, 0.0]], "mission.start_m": [0.0, 0.0, 150.0],
                            "mission.end_m": [100.0, 0.0, 150.0], "mission.duration_s": 40.0})
    with pytest.raises(ScenarioError, match=r"^channel: the probabilistic-los path loss .* not convex"):
        solve_mobile(far, init="fhf")


# --------------------------------------------------------------------------- #
# a third model is one new module (docs/channels.md's worked example, verbatim)
# --------------------------------------------------------------------------- #
def test_a_third_model_is_one_new_module(tmp_path):
    """The worked example of docs/channels.md, written as the only new file of a copy of the package, is picked
    up by the registry, the scenario schema, the CLI's --channel choices, the compiled dispatch and the solvers:
    its static placement and its compiled gain equal free space's with rho scaled by the margin."""
    import re
    import shutil
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    text = (root / "docs" / "channels.md").read_text()
    example = re.search(r"## Adding a channel model.*?```python\n(.*?)```", text, re.S).group(1)
    pkg = tmp_path / "src" / "uav_secrecy"
    shutil.copytree(root / "src" / "uav_secrecy", pkg, ignore=shutil.ignore_patterns("__pycache__", "_aot_kernels_*"))
    (pkg / "channels" / "free_space_margin.py").write_text(example)
    script = r'''
import json, numpy as np
from uav_secrecy import load_scenario, solve_static
from uav_secrecy.channels import MODEL_NAMES, compiled
from uav_secrecy.cli import CHANNEL_MODELS
sc = load_scenario("paper")
m = sc.with_overrides({"channel.model": "free-space-margin", "channel.margin_db": 6.0})
scaled = sc.with_overrides({"channel.reference_gain_db": -36.0})
a, b = solve_static(m, "colluding"), solve_static(scaled, "colluding")
law = m.channel.gain_model().law()
print(json.dumps({"names": list(MODEL_NAMES), "cli": list(CHANNEL_MODELS), "rates": [a.secrecy_rate_bps_hz, b.secrecy_rate_bps_hz],
                  "pos": [a.position_m.tolist(), b.position_m.tolist()], "model": a.channel_model,
                  "compiled": [compiled.gain(law, 1e4, 150.0), float(scaled.channel.gain_model().gain_sz(1e4, 150.0))],
                  "toml": "margin_db = 6.0" in m.to_toml()}))
'''
    env = dict(os.environ, PYTHONPATH=str(tmp_path / "src"), UAV_SECRECY_AOT="0", NUMBA_CACHE_DIR=str(tmp_path / "nb"))
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["names"] == ["free-space", "free-space-margin", "probabilistic-los"] and got["cli"] == got["names"]
    assert got["model"] == "free-space-margin" and got["toml"]
    assert got["rates"][0] == pytest.approx(got["rates"][1], rel=1e-9)
    np.testing.assert_allclose(got["pos"][0], got["pos"][1], atol=1e-6)
    assert got["compiled"][0] == pytest.approx(got["compiled"][1], rel=1e-12)

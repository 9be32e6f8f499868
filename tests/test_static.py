"""Quasi-stationary problems (P1-I) / (P1-II): altitude search, 2D search, benchmark, region map."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from conftest import run_cli

import uav_secrecy as us
from uav_secrecy import Scenario, ScenarioError, load_scenario
from uav_secrecy.channel import legitimate_gain, secrecy_rate
from uav_secrecy.static import (AT_MAX, AT_MIN, INTERIOR, ZERO_RATE, AltitudeRegionMap, StaticResult,
                                altitude_region_map, optimal_altitude, snr_benchmark, solve_static)

MODES = ("non-colluding", "colluding")

# Yao & Xu, Section V (Figs. 3-4): (P dBm, mode, rate, (x, y, z), SNR-benchmark rate)
REFERENCE = [
    (30.0, "non-colluding", 2.4844, (0.0, 434.9, 150.0), 1.9671),
    (30.0, "colluding", 1.5618, (102.9, 404.9, 150.0), 1.0138),
    (10.0, "non-colluding", 2.3913, (0.0, 418.9, 150.0), 1.9287),
    (10.0, "colluding", 1.5214, (99.7, 399.9, 150.0), 1.0003),
]


def _scenario(receivers, eavesdroppers, *, alpha=2.0, zmin=150.0, zmax=250.0, pdbm=30.0, mode="non-colluding"):
    return Scenario.from_dict({
        "channel": {"path_loss_exponent": float(alpha), "reference_gain_db": -30.0, "noise_power_dbm": -80.0},
        "nodes": {"receivers": [list(map(float, w)) for w in receivers],
                  "eavesdroppers": [list(map(float, w)) for w in eavesdroppers], "eavesdropper_mode": mode},
        "uav": {"altitude_min_m": float(zmin), "altitude_max_m": float(zmax), "max_power_dbm": float(pdbm)},
    })


def _dense_scan(sc, q, power_w, mode, n=20001):
    """max_z R-bar by brute force on n altitudes, with channel.secrecy_rate (independent of static.py)."""
    z = np.linspace(sc.uav.altitude_min_m, sc.uav.altitude_max_m, n)
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    pos = np.concatenate([np.broadcast_to(q[:, None, :], (q.shape[0], n, 2)),
                          np.broadcast_to(z[None, :, None], (q.shape[0], n, 1))], axis=-1)
    r = secrecy_rate(sc, pos, power_w, mode, clip=False)
    i = r.argmax(axis=1)
    return z[i], r.max(axis=1), r, z


@st.composite
def random_scenarios(draw, spread=400.0):
    k = draw(st.integers(1, 4))
    j = draw(st.integers(0, 3))
    coord = st.integers(-int(spread), int(spread)).map(float)  # 1 m lattice: distinct nodes per list
    pts = st.tuples(coord, coord)
    rec = draw(st.lists(pts, min_size=k, max_size=k, unique=True))
    eav = draw(st.lists(pts, min_size=j, max_size=j, unique=True))
    if j and draw(st.booleans()):  # a GR and an eavesdropper at the same horizontal place
        shared = rec[draw(st.integers(0, k - 1))]
        if shared not in eav:
            eav[0] = shared
    zmin = draw(st.floats(10.0, 200.0))
    zmax = zmin + draw(st.floats(0.0, 300.0))
    return _scenario(rec, eav, alpha=draw(st.floats(2.0, 4.0)), zmin=zmin, zmax=zmax,
                     pdbm=draw(st.floats(0.0, 40.0)), mode=draw(st.sampled_from(MODES)))


# --------------------------------------------------------------------------- #
# reference values
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("pdbm, mode, rate, pos, bench", REFERENCE)
def test_paper_reference_rows(paper, pdbm, mode, rate, pos, bench):
    res = solve_static(paper, mode, pdbm)
    assert res.success and res.status == 0
    assert res.secrecy_rate_bps_hz == pytest.approx(rate, abs=1e-3)
    np.testing.assert_allclose(res.position_m, pos, atol=1.0)
    assert res.benchmark_secrecy_rate_bps_hz == pytest.approx(bench, abs=1e-3)
    # recomputed with the channel model at the returned positions, full power
    p = 10 ** ((pdbm - 30) / 10)
    assert res.power_w == pytest.approx(p) and res.max_power_w == pytest.approx(p)
    assert res.secrecy_rate_bps_hz == pytest.approx(float(secrecy_rate(paper, res.position_m, p, mode)), abs=1e-12)
    assert res.benchmark_secrecy_rate_bps_hz == pytest.approx(
        float(secrecy_rate(paper, res.benchmark_position_m, p, mode)), abs=1e-12)
    np.testing.assert_allclose(res.benchmark_position_m, [0.0, 300.0, 150.0], atol=1e-2)
    assert res.eavesdropper_mode == mode
    assert res.secrecy_rate_bps_hz > res.benchmark_secrecy_rate_bps_hz
    assert res.optimality_gap_bps_hz >= 0


def test_colluding_optimum_is_not_mirror_symmetric(paper):
    """The preset is not mirror-symmetric (eavesdroppers at x = -50, 0): +102.9 m is the optimum."""
    plus = float(secrecy_rate(paper, np.array([102.9, 404.9, 150.0]), 1.0, "colluding"))
    minus = float(secrecy_rate(paper, np.array([-102.9, 404.9, 150.0]), 1.0, "colluding"))
    assert plus > minus + 0.1
    assert solve_static(paper, "colluding").position_m[0] > 0


def test_defaults_come_from_the_scenario(paper):
    a = solve_static(paper)  # preset: non-colluding, 30 dBm
    b = solve_static(paper.with_mode("colluding"))
    assert a.eavesdropper_mode == "non-colluding" and a.max_power_dbm == 30.0
    assert b.eavesdropper_mode == "colluding"
    assert b.secrecy_rate_bps_hz == pytest.approx(1.5618, abs=1e-3)


# --------------------------------------------------------------------------- #
# altitude search (P1-I.3, P1-II.3)
# --------------------------------------------------------------------------- #
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sc=random_scenarios(), seed=st.integers(0, 2**31 - 1))
def test_optimal_altitude_vs_dense_scan(sc, seed):
    rng = np.random.default_rng(seed)
    nodes = np.concatenate([sc.nodes.receivers, sc.nodes.eavesdroppers])
    q = np.concatenate([rng.uniform(nodes.min(0) - 300, nodes.max(0) + 300, (12, 2)), nodes])
    p = sc.uav.max_power_w
    mode = sc.nodes.eavesdropper_mode
    z, r = optimal_altitude(sc, q, p)
    zs, rs, _, zgrid = _dense_scan(sc, q, p, mode)
    zmin, zmax = sc.uav.altitude_min_m, sc.uav.altitude_max_m
    assert np.all((z >= zmin) & (z <= zmax))
    # R-bar reported is the channel model's value at (q, z*)
    pos = np.concatenate([q, z[:, None]], axis=1)
    np.testing.assert_allclose(r, secrecy_rate(sc, pos, p, mode, clip=False), rtol=1e-10, atol=1e-12)
    # never worse than the scan, and not better than the scan allows (|dR/dz| <= alpha/(z ln2))
    assert np.all(r >= rs - 1e-9), (r - rs).min()
    dz = zgrid[1] - zgrid[0] if zgrid.size > 1 else 0.0
    lz = sc.channel.path_loss_exponent / (zmin * math.log(2))
    assert np.all(r <= rs + lz * dz + 1e-12)
    if sc.nodes.num_eavesdroppers == 0:
        assert np.all(z == zmin)


def test_lemma1_fails_on_the_preset(paper):
    """At q = (0, 262) m (Type I, 30 dBm) R-bar decreases then increases in z: z_min is a local maximum,
    z_max the global one. The paper's Lemma 1 bisection stops at z_min; the default finds z_max."""
    q = np.array([[0.0, 262.0]])
    _, rs, rr, zg = _dense_scan(paper, q, 1.0, "non-colluding", n=1001)
    assert rr[0, 1] < rr[0, 0] and rr[0, -1] > rr[0, 0]  # non-unimodal
    z_b, r_b = optimal_altitude(paper, q, 1.0, "non-colluding", method="bisection")
    z_r, r_r = optimal_altitude(paper, q, 1.0, "non-colluding")
    assert z_b[0] == 150.0 and z_r[0] == 250.0
    assert r_r[0] > r_b[0] + 1e-3
    assert r_r[0] == pytest.approx(rs[0], abs=1e-12)


def test_lemma1_counterexample_with_interior_optimum():
    """K = 5, J = 1, alpha = 3.73: R-bar goes down, up, down; the global maximum is interior."""
    ang = np.deg2rad([0, 72, 144, 216, 288])
    dist = np.array([447.14, 276.40, 156.76, 350.75, 431.89])
    rec = np.stack([dist * np.cos(ang), dist * np.sin(ang)], axis=1)
    sc = _scenario(rec, [[201.16, 0.0]], alpha=3.7259, zmin=1.0, zmax=1000.0, pdbm=10 * np.log10(89282964665.7 / 1e8) + 30)
    z, r = optimal_altitude(sc, [[0.0, 0.0]], sc.uav.max_power_w)
    zs, rs, rr, _ = _dense_scan(sc, [[0.0, 0.0]], sc.uav.max_power_w, "non-colluding")
    assert 400 < z[0] < 700 and r[0] >= rs[0] - 1e-12
    zb, rb = optimal_altitude(sc, [[0.0, 0.0]], sc.uav.max_power_w, method="bisection")
    assert rb[0] < r[0] - 1e-3


def test_no_eavesdropper_gives_zmin_and_capacity():
    sc = _scenario([[0, 0], [120, 40], [-60, 200]], [], alpha=2.7, zmin=80.0, zmax=300.0, pdbm=20.0)
    q = np.random.default_rng(0).uniform(-500, 500, (50, 2))
    for mode in MODES:
        z, r = optimal_altitude(sc, q, 0.1, mode)
        assert np.all(z == 80.0)
        pos = np.concatenate([q, z[:, None]], axis=1)
        np.testing.assert_allclose(r, np.log2(1 + 0.1 * legitimate_gain(sc, pos)), rtol=1e-12)
        res = solve_static(sc, mode)
        assert res.position_m[2] == 80.0
        # with J = 0 the optimum is the SNR-maximising location
        np.testing.assert_allclose(res.position_m, res.benchmark_position_m, atol=2e-2)
        assert res.secrecy_rate_bps_hz == pytest.approx(res.benchmark_secrecy_rate_bps_hz, abs=1e-9)


def test_optimal_altitude_shapes_and_coincident_nodes(paper):
    q = np.zeros((3, 4, 2))
    z, r = optimal_altitude(paper, q, 1.0)
    assert z.shape == r.shape == (3, 4)
    sc = _scenario([[0, 0]], [[0, 0]], mode="non-colluding")  # K = 1, eavesdropper on the GR
    z, r = optimal_altitude(sc, [[0.0, 0.0], [50.0, 10.0]], 1.0)
    assert np.all(np.isfinite(r)) and np.all(r <= 1e-12)


# --------------------------------------------------------------------------- #
# 2D search (P1-I.1, P1-II.1)
# --------------------------------------------------------------------------- #
def _brute_force(sc, mode, power_w, spacing=10.0, nz=61, pad=300.0):
    nodes = np.concatenate([sc.nodes.receivers, sc.nodes.eavesdroppers])
    lo, hi = nodes.min(0) - pad, nodes.max(0) + pad
    xs = np.arange(lo[0], hi[0] + spacing, spacing)
    ys = np.arange(lo[1], hi[1] + spacing, spacing)
    zs = np.linspace(sc.uav.altitude_min_m, sc.uav.altitude_max_m, nz)
    best = 0.0
    for y in ys:
        pos = np.stack(np.broadcast_arrays(xs[:, None], y, zs[None, :]), axis=-1)
        best = max(best, float(secrecy_rate(sc, pos, power_w, mode).max()))
    return best


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sc=random_scenarios(spread=250.0))
# found by hypothesis: the optimum lies on the kink where both eavesdroppers are equally strong, along which the
# grid zoom stalled 1.4e-5 bits short (static.search._polish)
@example(sc=_scenario([(0.0, 90.0)], [(-3.0, 0.0), (4.0, 179.0)], alpha=2.0, zmin=13.0, zmax=13.0, pdbm=0.0,
                      mode="non-colluding"))
def test_solve_static_vs_brute_force(sc):
    mode = sc.nodes.eavesdropper_mode
    res = solve_static(sc)
    p = sc.uav.max_power_w
    brute = _brute_force(sc, mode, p)
    assert res.secrecy_rate_bps_hz >= brute - 1e-9
    assert res.secrecy_rate_bps_hz + res.optimality_gap_bps_hz >= brute - 1e-9 or math.isnan(res.optimality_gap_bps_hz)
    assert sc.uav.altitude_min_m <= res.position_m[2] <= sc.uav.altitude_max_m
    assert res.secrecy_rate_bps_hz == pytest.approx(
        float(secrecy_rate(sc, res.position_m, res.power_w, mode)) if res.power_w > 0 else 0.0, abs=1e-12)
    assert res.power_w in (0.0, p)
    assert (res.power_w == p) == (res.secrecy_rate_bps_hz > 0)
    # a local perturbation of the returned location never helps by more than the tolerance allows
    rng = np.random.default_rng(0)
    qs = res.position_m[:2] + rng.normal(scale=0.05, size=(64, 2))
    _, rb = optimal_altitude(sc, qs, p)
    assert np.max(np.maximum(rb, 0)) <= res.secrecy_rate_bps_hz + 1e-6


def test_mirror_symmetric_tie_is_deterministic():
    """Mirror-symmetric topology about x = 0: two optima; the larger x is returned, repeatably."""
    sc = _scenario([[-150, 0], [150, 0]], [[0, 40]], mode="colluding", zmin=100.0, zmax=200.0)
    a, b = solve_static(sc), solve_static(sc)
    assert a.position_m[0] > 1.0
    np.testing.assert_array_equal(a.position_m, b.position_m)
    mirrored = np.array([-a.position_m[0], a.position_m[1], a.position_m[2]])
    assert float(secrecy_rate(sc, mirrored, a.power_w)) == pytest.approx(a.secrecy_rate_bps_hz, abs=1e-12)


def test_zero_rate_everywhere():
    sc = _scenario([[0, 0]], [[0, 0], [30, 0]], mode="colluding")
    res = solve_static(sc)
    assert res.status == 1 and res.success
    assert res.power_w == 0.0 and res.secrecy_rate_bps_hz == 0.0


def test_snr_benchmark_matches_grid(paper):
    pos, rate, p = snr_benchmark(paper, 1.0, "non-colluding")
    xs, ys = np.meshgrid(np.linspace(-100, 100, 201), np.linspace(250, 350, 101))
    grid = np.stack([xs, ys, np.full_like(xs, 150.0)], axis=-1)
    assert float(legitimate_gain(paper, pos)) >= float(legitimate_gain(paper, grid).max()) - 1e-9
    assert rate == pytest.approx(1.9671, abs=1e-3) and p == 1.0


# --------------------------------------------------------------------------- #
# region map (Fig. 2)
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("mode, pdbm", [("non-colluding", 30.0), ("colluding", 30.0), ("non-colluding", 0.0),
                                        ("colluding", 10.0)])
def test_region_map_consistent_with_dense_scan(paper, mode, pdbm):
    m = altitude_region_map(paper, mode, pdbm, spacing_m=20.0)
    assert m.region.shape == (101, 101) and m.region.dtype == np.int8
    assert m.x_m[0] == pytest.approx(-1000 + np.mean([-100, 0, 100, -50, 0]))
    rng = np.random.default_rng(1)
    iy, ix = rng.integers(0, 101, 150), rng.integers(0, 101, 150)
    # also every interior point (if any) and a few of each code
    for code in (ZERO_RATE, AT_MIN, INTERIOR, AT_MAX):
        yy, xx = np.nonzero(m.region == code)
        iy, ix = np.r_[iy, yy[:20]], np.r_[ix, xx[:20]]
    q = np.stack([m.x_m[ix], m.y_m[iy]], axis=1)
    p = 10 ** ((pdbm - 30) / 10)
    zs, rs, rr, zg = _dense_scan(paper, q, p, mode, n=4001)
    codes = m.region[iy, ix]
    zst = m.optimal_altitude_m[iy, ix]
    assert np.all((rs <= 1e-12) == (codes == ZERO_RATE))
    np.testing.assert_allclose(m.secrecy_rate_bps_hz[iy, ix], np.maximum(rs, 0), atol=1e-6)
    assert np.all(rr[codes == AT_MIN, 0] >= rs[codes == AT_MIN] - 1e-9)
    assert np.all(rr[codes == AT_MAX, -1] >= rs[codes == AT_MAX] - 1e-9)
    inside = codes == INTERIOR
    assert np.all((zst[inside] > 150) & (zst[inside] < 250))
    assert np.all(np.abs(zst[inside] - zs[inside]) <= 0.5)  # scan step 0.025 m, well-separated maxima
    if pdbm <= 10:
        assert np.any(m.region == INTERIOR)


def test_zero_rate_region_only_for_colluding_preset(paper):
    nc = altitude_region_map(paper, "non-colluding", spacing_m=10.0)
    co = altitude_region_map(paper, "colluding", spacing_m=10.0)
    assert nc.counts()["zero_rate"] == 0
    assert co.counts()["zero_rate"] > 0
    # it lies behind the eavesdroppers (y = 180 m) as seen from the GRs (y = 300 m), and is power independent
    yy, xx = np.nonzero(co.region == ZERO_RATE)
    assert co.y_m[yy].max() < 180.0
    co10 = altitude_region_map(paper, "colluding", 10.0, spacing_m=10.0)
    np.testing.assert_array_equal(co10.region == ZERO_RATE, co.region == ZERO_RATE)
    assert np.all(co.secrecy_rate_bps_hz[co.region == ZERO_RATE] == 0)
    assert np.all(co.secrecy_rate_bps_hz[co.region != ZERO_RATE] > 0)


def test_region_map_explicit_extent(paper):
    m = altitude_region_map(paper, extent_m=(-100, 100, 150, 350), spacing_m=50.0)
    assert m.x_m.tolist() == [-100, -50, 0, 50, 100] and m.y_m.tolist() == [150, 200, 250, 300, 350]
    assert m.region[3, 2] == AT_MIN  # above the middle GR
    with pytest.raises(ScenarioError):
        altitude_region_map(paper, extent_m=(1, 0, 0, 1))
    with pytest.raises(ScenarioError):
        altitude_region_map(paper, spacing_m=0.0)


# --------------------------------------------------------------------------- #
# results, validation, plots
# --------------------------------------------------------------------------- #
REQUIRED = {"secrecy_rate_bps_hz", "position_m", "power_w", "eavesdropper_mode", "max_power_w",
            "benchmark_secrecy_rate_bps_hz", "benchmark_position_m", "benchmark_power_w", "success", "status",
            "message", "wall_time_s", "nfev"}


def test_result_serialises(paper):
    res = solve_static(paper, "colluding", 10.0)
    assert isinstance(res, StaticResult)
    d = json.loads(res.to_json())
    assert REQUIRED <= set(d) and "scenario" not in d
    assert len(d["position_m"]) == 3 and len(d["benchmark_position_m"]) == 3
    assert d["secrecy_rate_bps_hz"] == pytest.approx(1.5214, abs=1e-3)
    assert d["status"] == 0 and d["success"] is True and d["nfev"] > 0
    assert json.loads(json.dumps(res.to_dict())) == d
    m = altitude_region_map(paper, spacing_m=100.0)
    assert isinstance(m, AltitudeRegionMap)
    dm = json.loads(m.to_json())
    assert np.array(dm["region"]).shape == (21, 21) and dm["mode"] == "non-colluding"
    assert set(np.unique(dm["region"])) <= {ZERO_RATE, AT_MIN, INTERIOR, AT_MAX}


@pytest.mark.parametrize("kwargs, key", [
    ({"mode": "collude"}, "mode"),
    ({"mode": 3}, "mode"),
    ({"power_dbm": "30"}, "power_dbm"),
    ({"power_dbm": float("nan")}, "power_dbm"),
    ({"power_dbm": 500.0}, "power_dbm"),
    ({"power_dbm": True}, "power_dbm"),
    ({"tol_m": 0.0}, "tol_m"),
])
def test_invalid_arguments(paper, kwargs, key):
    with pytest.raises(ScenarioError) as err:
        solve_static(paper, **kwargs)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(key) and err.value.key == key
    if key != "tol_m":
        with pytest.raises(ScenarioError):
            altitude_region_map(paper, **kwargs, spacing_m=100.0)


def test_invalid_altitude_arguments(paper):
    for bad in (0.0, -1.0, float("inf")):
        with pytest.raises(ScenarioError, match="power_w"):
            optimal_altitude(paper, [[0, 0]], bad)
    with pytest.raises(ScenarioError, match="horizontal"):
        optimal_altitude(paper, [[0, 0, 0]], 1.0)
    with pytest.raises(ScenarioError, match="mode"):
        optimal_altitude(paper, [[0, 0]], 1.0, "both")
    with pytest.raises(ScenarioError, match="method"):
        optimal_altitude(paper, [[0, 0]], 1.0, method="golden")


def test_plots(paper):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = solve_static(paper, "colluding")
    ax = res.plot().axes[0]
    assert "(m)" in ax.get_xlabel() and "(m)" in ax.get_ylabel()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("optimum" in s for s in labels) and any("benchmark" in s for s in labels)
    m = altitude_region_map(paper, "colluding", spacing_m=50.0)
    fig, ax2 = plt.subplots()
    assert m.plot(ax2) is fig
    labels = [t.get_text() for t in ax2.get_legend().get_texts()]
    assert any("zero" in s for s in labels)
    plt.close("all")


def test_solve_static_accepts_preset_names_and_paths(tmp_path):
    by_name = us.solve_static("paper")
    path = tmp_path / "p.toml"
    path.write_text(us.load_scenario("paper").to_toml())
    by_path = us.solve_static(str(path))
    assert by_name.secrecy_rate_bps_hz == by_path.secrecy_rate_bps_hz == pytest.approx(2.4844, abs=1e-4)
    assert us.altitude_region_map("paper", spacing_m=100.0).region.shape == (21, 21)


def test_static_says_certified_within_when_the_gap_shows():
    res = us.solve_static("paper")
    if res.optimality_gap_bps_hz >= 5e-5:
        assert res.message.startswith("certified within") and "optimal" not in res.message.split("(")[0]
    r = run_cli("static", "paper")
    assert r.returncode == 0 and "certified within" in r.stdout and "optimal (certified gap 1.36" not in r.stdout

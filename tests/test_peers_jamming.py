"""The CasADi + IPOPT peer of the cooperative-jamming problem (benchmarks/peers_jamming.py, issue #26): its NumPy
rate against a hand computation, its gain transcription against the package's and CasADi's, and its joint solve
on the preset at T = 45 s (feasible, consistent, better than its start, the single-UAV peer's rate when the
jammer has no power)."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("casadi")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from peers import casadi_gain, casadi_solve  # noqa: E402
from peers_jamming import (_gain, casadi_jamming_solve, jamming_rate, jamming_slot_rates,  # noqa: E402
                           plan_violations)

from uav_secrecy import load_scenario  # noqa: E402
from uav_secrecy.channels.free_space import FreeSpace  # noqa: E402
from uav_secrecy.channels.probabilistic_los import ProbabilisticLoS  # noqa: E402
from uav_secrecy.initial import fly_hover_fly, hover_point  # noqa: E402
from uav_secrecy.power import optimal_power  # noqa: E402
from uav_secrecy.problem import LENGTH_UNIT_M  # noqa: E402
from uav_secrecy.trajectory import TrajectoryProblem  # noqa: E402

MODES = ("non-colluding", "colluding")
D_MIN = 10.0 / LENGTH_UNIT_M
DURATION_S = 45.0


def _problems(mode, jammer_average_w=1.0, jammer_peak_w=4.0, **overrides):
    sc = load_scenario("paper").with_overrides({"mission.duration_s": DURATION_S, **overrides})
    tx = TrajectoryProblem.from_scenario(sc, mode=mode)
    jam = dataclasses.replace(tx, start=np.array([-305.0, 780.0, 200.0]) / LENGTH_UNIT_M,
                              end=np.array([-60.0, -200.0, 200.0]) / LENGTH_UNIT_M,
                              average_power_w=jammer_average_w, peak_power_w=jammer_peak_w)
    return tx, jam


def _start(tx, jam):
    """Transmitter: fly-hover-fly with its optimal power; jammer: fly-hover-fly over the eavesdropper nearest the
    transmitter's hover point, at its average power."""
    q0 = fly_hover_fly(tx)
    p0 = optimal_power(*tx.gains(q0), tx.average_power_w, tx.peak_power_w).power_w
    h = hover_point(tx.receivers)
    target = tx.eavesdroppers[np.argmin(np.hypot(*(tx.eavesdroppers - h).T))]
    qj0 = fly_hover_fly(jam, hover=target)
    return q0, p0, qj0, np.full(tx.num_slots, jam.average_power_w)


@pytest.fixture(scope="module")
def solved():
    """``(mode, cancel) -> (tx, jam, start, result)``, each solved once."""
    cache = {}

    def get(mode, cancel):
        if (mode, cancel) not in cache:
            tx, jam = _problems(mode)
            start = _start(tx, jam)
            cache[mode, cancel] = tx, jam, start, casadi_jamming_solve(tx, jam, cancel=cancel, min_separation=D_MIN,
                                                                       start=start)
        return cache[mode, cancel]

    return get


# --------------------------------------------------------------------------- #
# the NumPy evaluation
# --------------------------------------------------------------------------- #
def _hand_problem(mode):
    """rho = 100, alpha = 2 (g = 100 / d^2); receivers (0, 0), (2, 0); eavesdroppers (0, 2), (2, 2)."""
    return TrajectoryProblem(receivers=np.array([[0.0, 0.0], [2.0, 0.0]]),
                             eavesdroppers=np.array([[0.0, 2.0], [2.0, 2.0]]),
                             channel=FreeSpace(alpha=2.0, rho=100.0), mode=mode, start=np.zeros(3), end=np.zeros(3),
                             num_slots=2, max_step=1.0, max_climb=1.0, max_descent=1.0, z_min=0.5, z_max=2.0,
                             average_power_w=2.0, peak_power_w=4.0)


@pytest.mark.parametrize("cancel", [False, True])
@pytest.mark.parametrize("mode", MODES)
def test_jamming_rate_against_a_hand_computation(mode, cancel):
    """Two slots written out.

    Slot 1: q = (0, 0, 1), p = 1; jammer (0, 2, 1), pJ = 1. Squared distances of q to R1, R2, E1, E2: 1, 5, 5, 9,
    so gamma = 100, 20, 20, 100/9; of the jammer: 5, 9, 1, 5, so eta = 20, 100/9, 100, 20.
    Slot 2: q = (0, 2, 1), p = 2; jammer (2, 2, 1), pJ = 0.5. q: 5, 9, 1, 5, gamma = 40, 200/9, 200, 40; jammer: 9,
    5, 5, 1, eta = 50/9, 10, 10, 50.
    """
    pr = _hand_problem(mode)
    q = np.array([[0.0, 0.0, 1.0], [0.0, 2.0, 1.0]])
    qj = np.array([[0.0, 2.0, 1.0], [2.0, 2.0, 1.0]])
    p, pj = np.array([1.0, 2.0]), np.array([1.0, 0.5])
    if cancel:
        legit = [math.log2(1 + 100 + 20), math.log2(1 + 40 + 200 / 9)]
    else:
        legit = [math.log2(1 + 100 / 21 + 20 / (1 + 100 / 9)), math.log2(1 + 40 / (1 + 50 / 9) + (200 / 9) / 11)]
    sinr_e = [(20 / 101, (100 / 9) / 21), (200 / 11, 40 / 51)]
    if mode == "non-colluding":
        eave = [math.log2(1 + max(s)) for s in sinr_e]       # slot 1: E2 (100/189), slot 2: E1 (200/11)
    else:
        eave = [math.log2(1 + sum(s)) for s in sinr_e]
    raw = np.array(legit) - np.array(eave)
    expected = np.maximum(raw, 0.0)
    if not cancel:
        assert raw[1] < 0      # slot 2 is clipped: the jammer hurts R1, R2 more than it shields E1
    got = jamming_slot_rates(pr, q, p, qj, pj, cancel=cancel)
    np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(jamming_slot_rates(pr, q, p, qj, pj, cancel=cancel, clip=False), raw, rtol=1e-13)
    assert jamming_rate(pr, q, p, qj, pj, cancel=cancel) == pytest.approx(expected.mean(), rel=1e-13)


def test_jamming_rate_of_a_silent_jammer_is_the_single_uav_rate_and_a_static_jammer_broadcasts():
    tx, _ = _problems("non-colluding")
    q0 = fly_hover_fly(tx)
    p0 = optimal_power(*tx.gains(q0), tx.average_power_w, tx.peak_power_w).power_w
    anywhere = np.array([1.0, 2.0, 2.0])
    for cancel in (False, True):
        assert jamming_rate(tx, q0, p0, anywhere, 0.0, cancel=cancel) == pytest.approx(tx.objective(q0, p0), rel=1e-12)
    qj = np.tile(anywhere, (tx.num_slots, 1))
    assert jamming_rate(tx, q0, p0, anywhere, 0.7, cancel=False) == jamming_rate(
        tx, q0, p0, qj, np.full(tx.num_slots, 0.7), cancel=False)


@pytest.mark.parametrize("model", [FreeSpace(alpha=2.0, rho=1e4), FreeSpace(alpha=3.0, rho=1e3),
                                   ProbabilisticLoS.from_environment("urban", alpha=2.0, rho=1e4),
                                   ProbabilisticLoS.from_environment("highrise-urban", alpha=2.7, rho=1e3)],
                         ids=["fs2", "fs3", "plos-urban", "plos-highrise"])
def test_numpy_gain_agrees_with_the_package_and_with_casadi(model):
    rng = np.random.default_rng(7)
    q = np.column_stack([rng.uniform(-5, 5, (40, 2)), rng.uniform(0.5, 3.0, 40)])
    nodes = rng.uniform(-5, 5, (3, 2))
    mine = _gain(model, q, nodes)
    np.testing.assert_allclose(mine, model.gain(q, nodes), rtol=1e-11)
    cas = np.array([[float(casadi_gain(model, qi[0] - w[0], qi[1] - w[1], qi[2])) for w in nodes] for qi in q])
    np.testing.assert_allclose(mine, cas, rtol=1e-9)


# --------------------------------------------------------------------------- #
# the joint solve
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("cancel", [False, True])
@pytest.mark.parametrize("mode", MODES)
def test_joint_solve_is_feasible_consistent_and_improves_its_start(solved, mode, cancel):
    tx, jam, start, res = solved(mode, cancel)
    assert res.success, res.message
    assert res.max_violation <= 1e-6, res.violations
    assert res.wall_time_s > 0 and res.iterations > 0
    # the reported rate is the NumPy recomputation of the returned (clipped, rescaled) plan ...
    assert res.average_secrecy_rate_bps_hz == jamming_rate(tx, res.trajectory, res.power_w, res.jammer_trajectory,
                                                           res.jammer_power_w, cancel=cancel)
    # ... which is IPOPT's own objective up to the clean-up of the powers: IPOPT relaxes the bounds by 1e-8
    # (bound_relax_factor), and a jamming power of -1e-8 W clipped to 0 moves the rate by ~2e-6 (INR ~2500 / W)
    assert res.average_secrecy_rate_bps_hz == pytest.approx(res.nlp_rate_bps_hz, abs=2e-5)
    r0 = jamming_rate(tx, *start, cancel=cancel)
    assert res.average_secrecy_rate_bps_hz >= r0, (res.average_secrecy_rate_bps_hz, r0)
    # the package's own constraint check agrees on each UAV's motion and power (metres there)
    assert tx.is_feasible(res.trajectory, res.power_w, tol_m=1e-4, tol_w=1e-9), \
        tx.violations(res.trajectory, res.power_w)
    assert jam.is_feasible(res.jammer_trajectory, res.jammer_power_w, tol_m=1e-4, tol_w=1e-9)
    assert np.min(np.linalg.norm(res.trajectory - res.jammer_trajectory, axis=1)) >= D_MIN - 1e-6


@pytest.mark.parametrize("mode", MODES)
def test_cancelling_receivers_gain_from_the_jammer(solved, mode):
    """With cancellation, pJ = 0 is the single-UAV problem, so the joint optimum is far above it (the jammer
    silences the eavesdroppers without hurting the receivers); without it, the jammer also hurts the receivers."""
    tx, _, _, with_cancel = solved(mode, True)
    _, _, _, without = solved(mode, False)
    single, ok, _ = casadi_solve(tx)
    assert ok
    assert with_cancel.average_secrecy_rate_bps_hz > 2 * single
    assert with_cancel.average_secrecy_rate_bps_hz > without.average_secrecy_rate_bps_hz


@pytest.mark.parametrize("mode", MODES)
def test_a_negligible_jammer_gives_the_single_uav_peers_rate(mode):
    """On the preset itself (T = 50 s): there the two IPOPT solves reach the same local optimum (to 1e-6
    relative). At T = 45 s, colluding, they do not: the jammer's variables change IPOPT's path (its barrier and
    Hessian regularisation are global) and it stops at another local optimum 0.6 % lower (0.7468 against
    0.7512 bps/Hz), with the separation constraint inactive."""
    tx, jam = _problems(mode, jammer_average_w=1e-12, **{"mission.duration_s": 50.0})
    res = casadi_jamming_solve(tx, jam, cancel=False, min_separation=D_MIN, start=_start(tx, jam))
    single, ok, msg = casadi_solve(tx)
    assert ok and res.success, (msg, res.message)
    assert res.max_violation <= 1e-6, res.violations
    assert res.average_secrecy_rate_bps_hz == pytest.approx(single, rel=1e-3)


def test_static_jammer_under_plos():
    """A jammer fixed 150 m above the eavesdropper nearest the GRs (urban probabilistic LoS, cancelling receivers):
    only its power is a variable; the transmitter keeps 10 m away from it."""
    tx, _ = _problems("non-colluding", **{"channel.model": "probabilistic-los", "channel.environment": "urban"})
    fixed = np.array([0.0, 1.8, 1.5])
    q0 = fly_hover_fly(tx)
    p0 = optimal_power(*tx.gains(q0), tx.average_power_w, tx.peak_power_w).power_w
    start = (q0, p0, None, np.full(tx.num_slots, 1.0))
    res = casadi_jamming_solve(tx, None, cancel=True, min_separation=D_MIN, start=start, jammer_fixed=fixed,
                               jammer_power=(1.0, 4.0))
    assert res.success, res.message
    assert res.max_violation <= 1e-6, res.violations
    np.testing.assert_array_equal(res.jammer_trajectory, np.tile(fixed, (tx.num_slots, 1)))
    assert res.average_secrecy_rate_bps_hz == jamming_rate(tx, res.trajectory, res.power_w, fixed, res.jammer_power_w,
                                                           cancel=True)
    assert res.average_secrecy_rate_bps_hz >= jamming_rate(tx, q0, p0, fixed, 1.0, cancel=True)
    viol = plan_violations(tx, res.trajectory, res.power_w, fixed, res.jammer_power_w, jammer=None,
                           jammer_power=(1.0, 4.0), min_separation=D_MIN)
    assert viol == res.violations and not any(k.startswith("jammer_speed") for k in viol)


def test_the_jammer_arguments_are_checked():
    tx, jam = _problems("colluding")
    start = _start(tx, jam)
    with pytest.raises(ValueError, match="exactly one"):
        casadi_jamming_solve(tx, None, cancel=False, min_separation=D_MIN, start=start)
    with pytest.raises(ValueError, match="exactly one"):
        casadi_jamming_solve(tx, jam, cancel=False, min_separation=D_MIN, start=start, jammer_fixed=np.ones(3))
    with pytest.raises(ValueError, match="jammer_power"):
        casadi_jamming_solve(tx, None, cancel=False, min_separation=D_MIN, start=start, jammer_fixed=np.ones(3))
    with pytest.raises(ValueError, match="leave jammer_power None"):
        casadi_jamming_solve(tx, jam, cancel=False, min_separation=D_MIN, start=start, jammer_power=(1.0, 4.0))

"""Power step (P2-I.2)/(P2-II.2): eq. (28), its footnote, and agreement with a generic convex solver."""

from __future__ import annotations

import math
import warnings

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_secrecy.bounds.rewards import phi
from uav_secrecy.power import PowerAllocation, constant_power, optimal_power, power_for_multiplier, slot_power

LN2 = math.log(2.0)


def objective(a, b, p):
    return float(np.mean(np.maximum((np.log1p(a * p) - np.log1p(b * p)) / LN2, 0.0)))


def cvxpy_power(a, b, p_ave, p_peak):
    """Generic DCP formulation: log((1+ap)/(1+bp)) = log(a/b - (a/b - 1)/(1+bp)) on a > b slots."""
    n = len(a)
    use = np.nonzero(a > b)[0]
    p = cp.Variable(n)
    terms = []
    for i in use:
        if b[i] == 0:
            terms.append(cp.log(1 + a[i] * p[i]))
        else:
            r = a[i] / b[i]
            terms.append(cp.log(r - (r - 1) * cp.inv_pos(1 + b[i] * p[i])))
    prob = cp.Problem(cp.Maximize(sum(terms) / (n * LN2)),
                      [p >= 0, p <= p_peak, cp.sum(p) / n <= p_ave, p[np.setdiff1d(np.arange(n), use)] == 0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "may be inaccurate" at these tight tolerances is fine
        prob.solve(solver="CLARABEL", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, max_iter=500)
    assert prob.status in ("optimal", "optimal_inaccurate")
    q = np.clip(p.value, 0.0, p_peak)
    q[q > 0] *= min(1.0, n * p_ave / max(q.sum(), 1e-300))  # exact feasibility before comparing
    return q


def random_instance(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 25))
    scale = 10.0 ** rng.uniform(-1, 3)
    a = scale * rng.uniform(0.05, 1.0, n)
    b = scale * rng.uniform(0.0, 0.8, n)
    b[rng.random(n) < 0.15] = 0.0                   # some slots without an eavesdropping link
    p_ave = float(10.0 ** rng.uniform(-1, 0.5))
    p_peak = p_ave * float(rng.choice([1.0, 1.5, 4.0, 20.0]))
    return a, b, p_ave, p_peak


@pytest.mark.parametrize("seed", range(24))
def test_matches_generic_convex_solver(seed):
    a, b, p_ave, p_peak = random_instance(seed)
    alloc = optimal_power(a, b, p_ave, p_peak)
    p = alloc.power_w
    assert isinstance(alloc, PowerAllocation)
    assert p.shape == a.shape
    assert np.all(p >= 0) and np.all(p <= p_peak)
    assert p.mean() <= p_ave * (1 + 1e-12)
    assert np.all(p[a <= b] == 0)
    ref = cvxpy_power(a, b, p_ave, p_peak)
    ours, theirs = objective(a, b, p), objective(a, b, ref)
    assert abs(ours - theirs) <= 1e-7, (ours, theirs)
    assert ours >= theirs - 1e-12  # the closed form is exactly optimal


@pytest.mark.parametrize("seed", range(6))
def test_kkt_conditions(seed):
    a, b, p_ave, p_peak = random_instance(100 + seed)
    alloc = optimal_power(a, b, p_ave, p_peak)
    p, nu = alloc.power_w, alloc.multiplier
    use = a > b
    grad = (a / (1 + a * p) - b / (1 + b * p)) / LN2
    interior = use & (p > 1e-12) & (p < p_peak * (1 - 1e-12))
    np.testing.assert_allclose(grad[interior], nu, rtol=1e-8)
    assert np.all(grad[use & (p >= p_peak * (1 - 1e-12))] >= nu * (1 - 1e-8))
    assert np.all(grad[use & (p <= 1e-12)] <= nu * (1 + 1e-8))
    if alloc.status == 0:
        assert p.mean() == pytest.approx(p_ave, rel=1e-10)


def test_footnote_case_all_useful_slots_at_peak():
    # only 2 of 10 slots are useful; 2 * P_peak < 10 * P_ave -> nu = 0, useful slots at P_peak
    a = np.array([5.0, 0.1, 0.2, 3.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1])
    b = np.array([1.0, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    alloc = optimal_power(a, b, 1.0, 4.0)
    assert alloc.multiplier == 0.0
    assert alloc.status == 1
    np.testing.assert_array_equal(alloc.power_w, np.where(a > b, 4.0, 0.0))
    assert alloc.power_w.mean() < 1.0
    # just above the footnote threshold the budget binds again
    alloc2 = optimal_power(a, b, 0.79, 4.0)
    assert alloc2.status == 0 and alloc2.multiplier > 0
    assert alloc2.power_w.mean() == pytest.approx(0.79, rel=1e-10)


def test_water_filling_without_eavesdropper():
    a = np.array([1.0, 2.0, 4.0, 8.0])
    b = np.zeros(4)
    alloc = optimal_power(a, b, 1.0, 100.0)
    level = 1.0 / (alloc.multiplier * LN2)
    np.testing.assert_allclose(alloc.power_w, np.maximum(level - 1.0 / a, 0.0), atol=1e-12)
    assert alloc.power_w.mean() == pytest.approx(1.0, rel=1e-12)


def test_eq28_closed_form_matches_paper_expression():
    rng = np.random.default_rng(7)
    a = rng.uniform(1.0, 5.0, 50)
    b = a * rng.uniform(0.05, 0.9, 50)
    nu = 0.05
    paper = (-a - b + np.sqrt((a - b) ** 2 + 4 * a * b * (a - b) / (nu * LN2))) / (2 * a * b)
    expected = np.minimum(3.0, np.maximum(paper, 0.0))
    np.testing.assert_allclose(power_for_multiplier(a, b, nu, 3.0), expected, rtol=1e-10, atol=1e-12)


def test_no_useful_slot_and_degenerate_inputs():
    alloc = optimal_power(np.array([1.0, 2.0]), np.array([1.0, 3.0]), 1.0, 2.0)
    np.testing.assert_array_equal(alloc.power_w, 0.0)
    assert alloc.status == 2
    np.testing.assert_array_equal(constant_power(5, 0.3), np.full(5, 0.3))
    with pytest.raises(ValueError):
        optimal_power(np.array([1.0, -1.0]), np.array([0.0, 0.0]), 1.0, 2.0)
    # P_ave == P_peak with every slot useful: everything at peak
    alloc = optimal_power(np.array([2.0, 3.0]), np.array([1.0, 1.0]), 1.5, 1.5)
    np.testing.assert_allclose(alloc.power_w, 1.5)


def test_extreme_gain_ranges_are_stable():
    a = np.array([1e-6, 1e6, 1e3, 5e7])
    b = np.array([0.0, 1e5, 9.99e2, 1e-3])
    alloc = optimal_power(a, b, 1.0, 4.0)
    p = alloc.power_w
    assert np.all(np.isfinite(p)) and p.mean() <= 1.0 + 1e-12
    ref = cvxpy_power(a, b, 1.0, 4.0)
    assert objective(a, b, p) >= objective(a, b, ref) - 1e-9


@settings(max_examples=200, deadline=None)
@given(a=st.floats(0.0, 1e6), b=st.floats(0.0, 1e6), nu=st.floats(-1.0, 100.0), peak=st.floats(0.0, 10.0))
def test_slot_power_is_eq28_and_the_vectorised_form_is_the_same_kernel(a, b, nu, peak):
    """One implementation of eq. (28): the scalar kernel, the vectorised form and the certificate's phi agree."""
    p = slot_power(a, b, nu, peak)
    assert 0.0 <= p <= peak
    assert power_for_multiplier(np.array([a]), np.array([b]), nu, peak)[0] == p
    if a <= b or peak == 0.0:
        assert p == 0.0
    elif nu <= 0.0:
        assert p == peak
    else:
        # p maximises log2(1+ap) - log2(1+bp) - nu p over [0, peak] (concave in p): no grid point does better
        f = lambda q: (np.log1p(a * q) - np.log1p(b * q)) / LN2 - nu * q  # noqa: E731
        grid = np.linspace(0.0, peak, 201)
        assert f(p) >= f(grid).max() - 1e-9 * (1.0 + abs(f(grid).max()))
        assert phi(a, b, nu, peak) == pytest.approx(max(f(p), 0.0), rel=1e-12, abs=1e-15)


def test_power_allocation_success_is_status_zero():
    active = optimal_power(np.array([4.0, 2.0, 0.5]), np.array([1.0, 0.5, 1.0]), 1.0, 4.0)
    footnote = optimal_power(np.array([4.0, 0.5]), np.array([1.0, 1.0]), 1.0, 1.5)
    useless = optimal_power(np.array([1.0]), np.array([2.0]), 1.0, 2.0)
    assert [r.status for r in (active, footnote, useless)] == [0, 1, 2]
    assert [r.success for r in (active, footnote, useless)] == [True, False, False]
    assert power_for_multiplier(np.array([[4.0, 1.0]]), np.array([1.0]), 0.05, 3.0).shape == (1, 2)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 300), p_ave=st.floats(0.05, 2.0), ratio=st.floats(1.0, 8.0))
def test_compiled_bisection_matches_scipy_brentq(seed, n, p_ave, ratio):
    """The power step's compiled bisection on log nu finds the multiplier SciPy's brentq finds."""
    from scipy.optimize import brentq

    from uav_secrecy.power_kernels import _total_power

    rng = np.random.default_rng(seed)
    a = 10 ** rng.uniform(2, 9, n)
    b = a * rng.uniform(0.0, 1.5, n)
    alloc = optimal_power(a, b, p_ave, ratio * p_ave)
    if alloc.status != 0:
        return
    useful = a > b
    budget = n * p_ave
    f = lambda x: _total_power(a[useful], b[useful], np.exp(x), ratio * p_ave) - budget  # noqa: E731
    ref = brentq(f, np.log(alloc.multiplier) - 5.0, np.log(alloc.multiplier) + 5.0, xtol=1e-14,
                 rtol=4 * np.finfo(float).eps)
    assert np.log(alloc.multiplier) == pytest.approx(ref, abs=1e-12)
    assert alloc.power_w.mean() == pytest.approx(p_ave, rel=1e-9)

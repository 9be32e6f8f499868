"""The geometry (uav_secrecy.gains) and the paper's free-space law's closed forms (FreeSpace's documented
helpers): NumPy and compiled agree, gradients match finite differences, box ranges contain every sampled
point, d^alpha is convex. Every law's primitives are tested in tests/test_channels.py."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_secrecy import load_scenario
from uav_secrecy.channel import channel_gain, gain_model
from uav_secrecy import gains
from uav_secrecy.gains import LoSGainModel
from uav_secrecy.gains_jit import rect_sq_distance_range, sq_distance


def gain_from_sq(rho, d2, half):
    """The free-space law's compiled primitive at squared distance ``d2`` (horizontal part ``d2``, z = 0)."""
    from uav_secrecy.channels import compiled

    return compiled.gain(np.array([0.0, rho, 2 * half]), float(d2), 0.0)


def path_loss(d2, half):
    return float(d2) ** half


def path_loss_grad_scale(d2, half):
    return 2 * half * float(d2) ** (half - 1)

alphas = st.sampled_from([2.0, 2.5, 3.0, 3.7, 4.0])
coords = st.floats(-500.0, 500.0, allow_nan=False)
alts = st.floats(50.0, 300.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(alpha=alphas, x=coords, y=coords, z=alts, wx=coords, wy=coords)
def test_numpy_model_equals_compiled_primitives(alpha, x, y, z, wx, wy):
    m = LoSGainModel(alpha, 1e11)
    pos = np.array([x, y, z])
    s = sq_distance(x - wx, y - wy, z)
    np.testing.assert_allclose(m.squared_distance(pos, np.array([[wx, wy]]))[0], s, rtol=1e-14)
    np.testing.assert_allclose(m.gain(pos, np.array([[wx, wy]]))[0], gain_from_sq(1e11, s, alpha / 2), rtol=1e-12)
    np.testing.assert_allclose(m.gain_from_squared_distance(np.float64(s)), gain_from_sq(1e11, s, alpha / 2),
                               rtol=1e-12)
    np.testing.assert_allclose(m.path_loss(np.float64(s)), path_loss(s, alpha / 2), rtol=1e-12)
    np.testing.assert_allclose(m.path_loss_grad_scale(np.float64(s)), path_loss_grad_scale(s, alpha / 2), rtol=1e-12)
    # gain times path loss is rho
    np.testing.assert_allclose(gain_from_sq(1e11, s, alpha / 2) * path_loss(s, alpha / 2), 1e11, rtol=1e-12)


@settings(max_examples=40, deadline=None)
@given(alpha=alphas, x=coords, y=coords, z=alts, wx=coords, wy=coords)
def test_path_loss_gradient_against_finite_differences(alpha, x, y, z, wx, wy):
    half = alpha / 2
    v = np.array([x - wx, y - wy, z])
    grad = path_loss_grad_scale(sq_distance(*v), half) * v
    h = 1e-3
    fd = np.array([(path_loss(sq_distance(*(v + h * e)), half) - path_loss(sq_distance(*(v - h * e)), half)) / (2 * h)
                   for e in np.eye(3)])
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-9 * np.abs(fd).max())


@settings(max_examples=40, deadline=None)
@given(alpha=alphas, cx=coords, cy=coords, hx=st.floats(0.1, 80.0), hy=st.floats(0.1, 80.0), wx=coords, wy=coords,
       zlo=st.floats(100.0, 200.0), dz=st.floats(0.0, 100.0), seed=st.integers(0, 2**31 - 1))
def test_box_gain_range_contains_every_point(alpha, cx, cy, hx, hy, wx, wy, zlo, dz, seed):
    m = LoSGainModel(alpha, 1e11)
    near2, far2 = rect_sq_distance_range(cx, cy, hx, hy, wx, wy)
    g_lo, g_hi = m.box_gain_range(np.float64(near2), np.float64(far2), zlo, zlo + dz)
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(cx - hx, cx + hx, 400), rng.uniform(cy - hy, cy + hy, 400),
                           rng.uniform(zlo, zlo + dz, 400)])
    corners = np.array([[cx + sx * hx, cy + sy * hy, zlo + sz * dz] for sx in (-1, 1) for sy in (-1, 1) for sz in (0, 1)])
    g = m.gain(np.vstack([pts, corners]), np.array([[wx, wy]]))[:, 0]
    assert np.all(g >= g_lo * (1 - 1e-12)) and np.all(g <= g_hi * (1 + 1e-12))


@settings(max_examples=40, deadline=None)
@given(alpha=alphas, a=st.tuples(coords, coords, alts), b=st.tuples(coords, coords, alts), t=st.floats(0.0, 1.0))
def test_path_loss_is_convex_in_the_position(alpha, a, b, t):
    """d^alpha convex in (x, y, z): the tangent plane (34) is a global under-estimator (SCA soundness)."""
    a, b = np.array(a), np.array(b)
    f = lambda p: path_loss(sq_distance(*p), alpha / 2)  # noqa: E731
    mid = (1 - t) * a + t * b
    assert f(mid) <= (1 - t) * f(a) + t * f(b) + 1e-9 * max(f(a), f(b))
    grad = path_loss_grad_scale(sq_distance(*a), alpha / 2) * a
    assert f(b) >= f(a) + grad @ (b - a) - 1e-9 * max(f(a), f(b))


def test_channel_uses_the_scenario_model():
    sc = load_scenario("paper")
    m = gain_model(sc)
    assert m.alpha == sc.channel.path_loss_exponent and m.rho == sc.channel.snr_per_watt_at_1m
    pos = np.array([[0.0, 434.9, 150.0], [10.0, 20.0, 200.0]])
    np.testing.assert_array_equal(channel_gain(pos, sc.nodes.receivers, m.alpha, m.rho),
                                  m.gain(pos, sc.nodes.receivers))


@settings(max_examples=40, deadline=None)
@given(dx=coords, dy=coords, z=alts, off=st.floats(-80.0, 80.0))
def test_compiled_primitives_equal_their_python_definitions(dx, dy, z, off):
    """gains_jit compiles the functions of gains: same results to the last bit or so."""
    from uav_secrecy import gains_jit

    for name, args in (("sq_distance", (dx, dy, z)), ("sq_distance_offset", (dx, dy, z, off)),
                       ("offset_factor", (dx, dy, off)), ("smoothed_receiver_s", (dx, dy, abs(off))),
                       ("rect_sq_distance_range", (dx, dy, 3.0, 4.0, z, off))):
        np.testing.assert_allclose(getattr(gains_jit, name)(*args), getattr(gains, name)(*args), rtol=1e-13)

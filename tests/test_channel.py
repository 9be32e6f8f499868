"""Channel model (eqs. 1-12) against a direct, loop-based transcription of the formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_secrecy import Scenario
from uav_secrecy.channel import (average_secrecy_rate, eavesdropper_gain, eavesdropper_snr, legitimate_gain,
                                 receiver_snr, secrecy_rate)


def _direct_rate(sc: Scenario, pos, p, mode):
    """Eqs. (1), (2), (8)-(12) written out for a single position, in the dB quantities of the file."""
    beta0 = 10 ** (sc.channel.reference_gain_db / 10)
    sigma2_w = 10 ** ((sc.channel.noise_power_dbm - 30) / 10)
    alpha = sc.channel.path_loss_exponent
    x, y, z = pos

    def g(w):
        d = math.sqrt((x - w[0]) ** 2 + (y - w[1]) ** 2 + z * z)
        return beta0 / d ** alpha / sigma2_w

    gb = sum(g(w) * p for w in sc.nodes.receivers)
    ge = [g(w) * p for w in sc.nodes.eavesdroppers]
    e = (max(ge) if mode == "non-colluding" else sum(ge)) if ge else 0.0
    return max(math.log2(1 + gb) - math.log2(1 + e), 0.0)


coords = st.floats(-1000, 1000, allow_nan=False)


@st.composite
def scenarios(draw):
    k = draw(st.integers(1, 4))
    j = draw(st.integers(0, 3))
    pts = draw(st.lists(st.tuples(coords, coords), min_size=k + j, max_size=k + j,
                        unique_by=lambda p: (round(p[0], 2), round(p[1], 2))))
    d = {
        "channel": {"path_loss_exponent": draw(st.floats(2, 4)), "reference_gain_db": draw(st.floats(-60, -20)),
                    "noise_power_dbm": draw(st.floats(-110, -60))},
        "nodes": {"receivers": [list(p) for p in pts[:k]], "eavesdroppers": [list(p) for p in pts[k:]],
                  "eavesdropper_mode": draw(st.sampled_from(["non-colluding", "colluding"]))},
        "uav": {"altitude_min_m": 50.0, "altitude_max_m": 300.0, "max_power_dbm": 30.0},
    }
    return Scenario.from_dict(d)


@settings(max_examples=80, deadline=None)
@given(sc=scenarios(), x=coords, y=coords, z=st.floats(1, 500), p=st.floats(0, 10))
def test_rate_matches_direct_formula(sc, x, y, z, p):
    pos = np.array([x, y, z])
    for mode in ("non-colluding", "colluding"):
        got = float(secrecy_rate(sc, pos, p, mode=mode))
        want = _direct_rate(sc, (x, y, z), p, mode)
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(sc=scenarios(), data=st.data())
def test_vectorised_shapes_and_ordering(sc, data):
    n = data.draw(st.integers(1, 6))
    pos = np.column_stack([np.linspace(-500, 500, n), np.linspace(0, 400, n), np.full(n, 120.0)])
    grid = np.broadcast_to(pos, (2, n, 3))
    p = np.linspace(0, 2, n)
    r_nc = secrecy_rate(sc, grid, p, mode="non-colluding")
    r_c = secrecy_rate(sc, grid, p, mode="colluding")
    assert r_nc.shape == (2, n)
    assert np.all(r_nc >= 0) and np.all(r_c >= 0)
    assert np.all(r_c <= r_nc + 1e-12)  # colluding (sum) never beats non-colluding (max)
    np.testing.assert_allclose(receiver_snr(sc, pos, p), legitimate_gain(sc, pos) * p)
    np.testing.assert_allclose(eavesdropper_snr(sc, pos, p, "colluding"), eavesdropper_gain(sc, pos, "colluding") * p)
    if sc.nodes.num_eavesdroppers == 0:  # J = 0: secrecy rate is the CoMP capacity
        np.testing.assert_allclose(r_nc[0], np.log2(1 + legitimate_gain(sc, pos) * p))
    unclipped = secrecy_rate(sc, pos, p, clip=False)
    np.testing.assert_allclose(np.maximum(unclipped, 0), secrecy_rate(sc, pos, p))


def test_paper_reference_points(paper):
    assert float(secrecy_rate(paper, np.array([0.0, 434.9, 150.0]), 1.0)) == pytest.approx(2.4844, abs=1e-4)
    assert float(secrecy_rate(paper, np.array([102.9, 404.9, 150.0]), 1.0, mode="colluding")) == pytest.approx(
        1.5618, abs=1e-4)
    traj = np.array([[0.0, 434.9, 150.0], [0.0, 0.0, 150.0]])
    assert average_secrecy_rate(paper, traj, np.array([1.0, 0.0])) == pytest.approx(2.4844 / 2, abs=1e-4)


def test_unknown_mode(paper):
    with pytest.raises(ValueError, match="colluding"):
        eavesdropper_gain(paper, np.zeros(3) + 100, mode="both")

"""solve_mobile(init=...) and bound=True: `best` is never worse than `fhf`, every plan is feasible,
and the attached certificate is never below the achieved rate."""

from __future__ import annotations

import numpy as np
import pytest

from uav_secrecy import ScenarioError, solve_mobile
from uav_secrecy.trajectory import LENGTH_UNIT_M, TrajectoryProblem


@pytest.fixture(scope="module")
def short_mission(paper):
    # a 20 s mission through the GR/eavesdropper area (N = 40), cheap enough for the DP start
    return paper.with_overrides({"mission.start_m": [-250.0, 450.0, 200.0], "mission.end_m": [150.0, 100.0, 200.0],
                                 "mission.duration_s": 30.0, "nodes.eavesdropper_mode": "colluding"})


@pytest.mark.parametrize("scheme", ["proposed", "2d"])
def test_best_is_never_worse_than_fhf_and_feasible(short_mission, scheme):
    fhf = solve_mobile(short_mission, scheme, init="fhf")
    glob = solve_mobile(short_mission, scheme, init="global")
    best = solve_mobile(short_mission, scheme, init="best")
    assert fhf.init == "fhf" and glob.init == "global" and best.init in ("fhf", "global")
    assert best.average_secrecy_rate_bps_hz >= fhf.average_secrecy_rate_bps_hz - 1e-12
    assert best.average_secrecy_rate_bps_hz == pytest.approx(
        max(fhf.average_secrecy_rate_bps_hz, glob.average_secrecy_rate_bps_hz), abs=1e-12)
    problem = TrajectoryProblem.from_scenario(short_mission, fixed_altitude_m=200.0 if scheme == "2d" else None)
    for res in (fhf, glob, best):
        assert problem.is_feasible(res.trajectory_m / LENGTH_UNIT_M, res.power_w), problem.violations(
            res.trajectory_m / LENGTH_UNIT_M, res.power_w)


def test_fixed_trajectory_schemes_ignore_global_init(short_mission):
    a = solve_mobile(short_mission, "fhf-adaptive", init="fhf")
    b = solve_mobile(short_mission, "fhf-adaptive", init="global")
    np.testing.assert_array_equal(a.trajectory_m, b.trajectory_m)


def test_bound_attached_and_above_the_plan(short_mission):
    res = solve_mobile(short_mission, "proposed", bound=True, bound_work_limit=2e8)
    assert res.upper_bound_bps_hz >= res.average_secrecy_rate_bps_hz
    assert res.gap == pytest.approx(res.upper_bound_bps_hz / res.average_secrecy_rate_bps_hz - 1, rel=1e-12)
    again = solve_mobile(short_mission, "proposed", bound=True, bound_work_limit=2e8)
    assert again.upper_bound_bps_hz == res.upper_bound_bps_hz  # a work budget is deterministic
    assert "upper_bound_bps_hz" in res.to_dict() and res.to_dict()["gap"] == res.gap


def test_unknown_init(short_mission):
    with pytest.raises(ScenarioError, match="init"):
        solve_mobile(short_mission, init="random")

"""Scoring a plan (``uav-secrecy evaluate``, issue #29 item 2): the plan's own eavesdropper mode unless
``--eavesdroppers`` overrides it, and plans that break the scenario flagged (``violations``) but scored."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import run_cli

from uav_secrecy.evaluation import evaluate_plan
from uav_secrecy.mobile import solve_mobile


@pytest.fixture(scope="module")
def colluding_plan(tmp_path_factory):
    path = tmp_path_factory.mktemp("plans") / "colluding.json"
    res = run_cli("mobile", "paper", "--eavesdroppers", "colluding", "--duration", "50", "--init", "fhf",
                  "--no-bound", "--out", str(path), "--json")
    assert res.returncode == 0, res.stderr
    return path, json.loads(res.stdout)


def test_evaluate_scores_the_plans_own_mode(colluding_plan):
    path, plan = colluding_plan
    res = run_cli("evaluate", "paper", str(path), "--samples", "50", "--json")
    assert res.returncode == 0 and res.stderr == "", res.stderr
    ev = json.loads(res.stdout)
    assert ev["eavesdropper_mode"] == "colluding" and ev["mode_source"] == "plan", ev
    assert ev["nominal_average_secrecy_rate_bps_hz"] == pytest.approx(plan["average_secrecy_rate_bps_hz"], rel=1e-12)
    assert ev["violations"] == []
    text = run_cli("evaluate", "paper", str(path), "--samples", "50")
    assert "colluding eavesdroppers (the plan's mode)" in text.stdout, text.stdout
    over = json.loads(run_cli("evaluate", "paper", str(path), "--samples", "50", "--eavesdroppers", "non-colluding",
                              "--json").stdout)
    assert over["eavesdropper_mode"] == "non-colluding" and over["mode_source"] == "--eavesdroppers", over
    assert over["nominal_average_secrecy_rate_bps_hz"] > ev["nominal_average_secrecy_rate_bps_hz"] + 0.3


def test_evaluate_flags_plans_that_break_the_scenario(colluding_plan, tmp_path):
    path, plan = colluding_plan
    bad = dict(plan, power_w=[100.0] * plan["slots"])          # 100 W in every slot
    traj = np.asarray(plan["trajectory_m"])
    traj[40, 0] += 5000.0                                       # a 5 km jump between two slots
    traj[10, 2] = 400.0                                         # above the altitude window
    bad["trajectory_m"] = traj.tolist()
    bad_path = tmp_path / "bad.json"
    bad_path.write_text(json.dumps(bad), encoding="utf-8")
    res = run_cli("evaluate", "paper", str(bad_path), "--samples", "20", "--json")
    assert res.returncode == 0, res.stderr
    ev = json.loads(res.stdout)
    assert {v["constraint"] for v in ev["violations"]} == {"peak power", "average power", "horizontal speed",
                                                           "altitude", "climb", "descent"}, ev["violations"]
    speed = next(v for v in ev["violations"] if v["constraint"] == "horizontal speed")
    assert speed["key"] == "mission.max_speed_mps" and speed["worst"] > 5000 and speed["slots"] == 2, speed
    warning = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(warning) == 1 and warning[0].startswith("warning: the plan violates the scenario"), res.stderr
    assert "peak power" in warning[0] and "scored anyway" in warning[0]
    # a plan made for another scenario: another slot count and other start and end points
    other = tmp_path / "other.json"
    assert run_cli("mobile", "paper", "--duration", "41", "--scheme", "fhf-constant", "--out", str(other),
                   "--no-bound").returncode == 0
    shifted = run_cli("show", "paper").stdout.replace("start_m = [-305.0, 800.0", "start_m = [-300.0, 800.0")
    sc = tmp_path / "shifted.toml"
    sc.write_text(shifted, encoding="utf-8")
    ev = json.loads(run_cli("evaluate", str(sc), str(other), "--samples", "20", "--json").stdout)
    names = {v["constraint"] for v in ev["violations"]}
    assert {"slots", "start"} <= names, ev["violations"]


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(duration=st.sampled_from([41.0, 42.5, 50.0, 64.0]), mode=st.sampled_from(["non-colluding", "colluding"]),
       scheme=st.sampled_from(["proposed", "2d", "fhf-adaptive", "fhf-constant"]), slot=st.integers(0, 79),
       push=st.floats(2.05, 20.0))
def test_solver_plans_are_feasible_and_a_pushed_slot_is_not(paper, duration, mode, scheme, slot, push):
    plan = solve_mobile(paper, scheme=scheme, mode=mode, duration_s=duration, init="fhf")
    sc = paper.with_overrides({"mission.duration_s": duration})
    assert evaluate_plan(sc, plan, samples=1).violations == []
    moved = plan.trajectory_m.copy()
    moved[slot, 0] += push * sc.mission.max_step_m  # farther than one slot's move from both neighbours
    ev = evaluate_plan(sc, {"trajectory_m": moved, "power_w": plan.power_w}, samples=1)
    assert [v["constraint"] for v in ev.violations] == ["horizontal speed"], ev.violations

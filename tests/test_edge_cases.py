"""Numerical edge cases and determinism.

Each edge case is solved with the static solver and the mobile solver (``method="reference"``, short
missions) and checked with :meth:`TrajectoryProblem.violations` / ``is_feasible``: the plan never breaks
a constraint and the rates are finite, non-negative and recomputed from the plan.

Determinism: repeated solves are identical to 1e-9, and the experiment cases give the same numbers with
one or two worker processes. The full ``reproduce --quick --jobs 1`` vs ``--jobs 2`` CSV comparison is
in the nightly set (``UAV_SECRECY_NIGHTLY=1``).
"""

from __future__ import annotations

import csv
import math
import os

import numpy as np
import pytest

from conftest import run_cli

from uav_secrecy import load_scenario
from uav_secrecy.channel import legitimate_gain, secrecy_rate
from uav_secrecy.initial import MissionInfeasibleError, shortest_feasible_duration
from uav_secrecy.mobile import solve_mobile
from uav_secrecy.static import solve_static
from uav_secrecy.trajectory import LENGTH_UNIT_M, TrajectoryProblem

NIGHTLY = os.environ.get("UAV_SECRECY_NIGHTLY") == "1"
nightly = pytest.mark.skipif(not NIGHTLY, reason="nightly: set UAV_SECRECY_NIGHTLY=1")

PAPER = load_scenario("paper")
SHORT = {"mission.slot_s": 1.0, "mission.duration_s": 42.0}  # 42 slots: quick reference solves


def _scenario(**overrides):
    return PAPER.with_overrides({**SHORT, **{k.replace("__", "."): v for k, v in overrides.items()}})


def check_static(res, scenario):
    assert math.isfinite(res.secrecy_rate_bps_hz) and res.secrecy_rate_bps_hz >= 0
    x, y, z = res.position_m
    assert scenario.uav.altitude_min_m - 1e-9 <= z <= scenario.uav.altitude_max_m + 1e-9
    assert 0 <= res.power_w <= scenario.uav.max_power_w * (1 + 1e-12)
    again = float(secrecy_rate(scenario, np.asarray(res.position_m, float)[None, :], res.power_w,
                               mode=res.eavesdropper_mode)[0])
    assert res.secrecy_rate_bps_hz == pytest.approx(again, abs=1e-9)
    assert res.secrecy_rate_bps_hz >= res.benchmark_secrecy_rate_bps_hz - 1e-6
    assert "\n" not in res.message


def check_mobile(res, scenario):
    problem = TrajectoryProblem.from_scenario(res.scenario, fixed_altitude_m=res.fixed_altitude_m)
    traj = res.trajectory_m / LENGTH_UNIT_M
    v = problem.violations(traj, res.power_w)
    assert problem.is_feasible(traj, res.power_w), v
    assert np.all(np.isfinite(res.secrecy_rate_bps_hz)) and np.all(res.secrecy_rate_bps_hz >= 0)
    assert res.average_secrecy_rate_bps_hz == pytest.approx(problem.objective(traj, res.power_w), abs=1e-9)
    assert res.slots == scenario.mission.num_slots
    objs = [h["objective"] for h in res.history]
    assert all(b >= a - 1e-12 for a, b in zip(objs, objs[1:]))
    assert res.status in (0, 1, 2, 3, 4) and "\n" not in res.message
    return v


def solve_all(scenario, schemes=("proposed", "fhf-adaptive"), **kw):
    out = {}
    for s in schemes:
        res = solve_mobile(scenario, s, method="reference", max_iterations=kw.get("max_iterations", 8), init="fhf")
        check_mobile(res, scenario)
        out[s] = res
    if "proposed" in out and "fhf-adaptive" in out:  # AO starts from fly-hover-fly: never worse
        assert out["proposed"].average_secrecy_rate_bps_hz >= out["fhf-adaptive"].average_secrecy_rate_bps_hz - 1e-9
    return out


# --------------------------------------------------------------------------- #
# Geometry edge cases
# --------------------------------------------------------------------------- #
def test_eavesdropper_directly_below_the_path():
    # the straight line start -> end passes (-192.5, 300); put an eavesdropper right under it, and one under
    # the hover point (the central GR at (0, 300)) too
    sc = _scenario(nodes__eavesdroppers=[[-192.5, 300.0], [0.0, 300.5]])
    res = solve_all(sc)
    for r in res.values():
        assert r.average_secrecy_rate_bps_hz >= 0
    st = solve_static(sc)
    check_static(st, sc)


@pytest.mark.parametrize("mode", ["non-colluding", "colluding"])
def test_receiver_and_eavesdropper_at_the_same_place(mode):
    sc = _scenario(nodes__receivers=[[0.0, 300.0]], nodes__eavesdroppers=[[0.0, 300.0]],
                   nodes__eavesdropper_mode=mode)
    st = solve_static(sc)
    check_static(st, sc)
    assert st.secrecy_rate_bps_hz == 0.0 and st.power_w == 0.0  # identical channels: nothing is secret
    res = solve_all(sc)
    for r in res.values():
        assert r.average_secrecy_rate_bps_hz == 0.0
    # several GRs, one of them co-located with an eavesdropper: CoMP still gives a positive rate
    sc3 = _scenario(nodes__eavesdroppers=[[0.0, 300.0]], nodes__eavesdropper_mode=mode)
    st3 = solve_static(sc3)
    check_static(st3, sc3)
    assert st3.secrecy_rate_bps_hz > 0
    solve_all(sc3)


def test_alpha_4():
    sc = _scenario(channel__path_loss_exponent=4.0)
    st = solve_static(sc)
    check_static(st, sc)
    assert st.secrecy_rate_bps_hz > 0
    res = solve_all(sc, schemes=("proposed", "2d", "fhf-adaptive"))
    assert res["proposed"].average_secrecy_rate_bps_hz > 0


def test_zmin_equals_zmax():
    sc = _scenario(uav__altitude_min_m=200.0, uav__altitude_max_m=200.0)
    st = solve_static(sc)
    check_static(st, sc)
    assert st.position_m[2] == pytest.approx(200.0, abs=1e-9)
    res = solve_all(sc)
    for r in res.values():
        assert np.allclose(r.trajectory_m[:, 2], 200.0, atol=1e-6)


def test_no_eavesdropper_rate_is_capacity():
    sc = _scenario(nodes__eavesdroppers=[])
    st = solve_static(sc)
    check_static(st, sc)
    a = float(legitimate_gain(sc, np.asarray(st.position_m, float)[None, :])[0])
    assert st.power_w == pytest.approx(sc.uav.max_power_w)
    assert st.secrecy_rate_bps_hz == pytest.approx(math.log2(1 + a * st.power_w), abs=1e-12)
    res = solve_all(sc)
    for r in res.values():
        a = legitimate_gain(sc, r.trajectory_m)
        assert np.allclose(r.secrecy_rate_bps_hz, np.log2(1 + a * r.power_w), atol=1e-12, rtol=0)


# --------------------------------------------------------------------------- #
# Mission length
# --------------------------------------------------------------------------- #
def test_mission_exactly_at_the_feasibility_limit():
    t_min = shortest_feasible_duration(PAPER)
    assert t_min == pytest.approx(40.5)
    sc = PAPER.with_overrides({"mission.duration_s": t_min})
    problem = TrajectoryProblem.from_scenario(sc)
    # the straight line at full speed is the only way: every step is exactly V
    res = solve_all(sc, max_iterations=3)
    for r in res.values():
        v = problem.violations(r.trajectory_m / LENGTH_UNIT_M)
        assert v["speed_m"] <= 1e-6
    # one slot shorter is rejected, naming the shortest feasible duration
    with pytest.raises(MissionInfeasibleError) as info:
        solve_mobile(PAPER, "proposed", duration_s=t_min - PAPER.mission.slot_s, method="reference")
    msg = str(info.value)
    assert "40.5" in msg and "\n" not in msg and msg.startswith("mission.duration_s")
    cli = run_cli("mobile", "paper", "--no-bound", "--scheme", "fhf-constant", "--duration", "40")
    assert cli.returncode == 2 and "40.5" in cli.stderr and len(cli.stderr.strip().splitlines()) == 1, cli.stderr


def test_very_short_mission_one_slot():
    sc = PAPER.with_overrides({"mission.start_m": [0.0, 290.0, 200.0], "mission.end_m": [0.0, 310.0, 200.0],
                               "mission.duration_s": 0.5})
    assert sc.mission.num_slots == 1
    res = solve_all(sc, schemes=("proposed", "2d", "fhf-adaptive", "fhf-constant"))
    assert res["proposed"].trajectory_m.shape == (1, 3)


def test_very_long_mission():
    sc = PAPER.with_overrides({"mission.slot_s": 2.0, "mission.duration_s": 600.0})  # 300 slots, 10 min
    res = solve_all(sc, max_iterations=2)
    assert res["proposed"].slots == 300
    # a long mission hovers most of the time: close to the static optimum, never above it + tolerance
    st = solve_static(sc)
    assert res["proposed"].average_secrecy_rate_bps_hz <= st.secrecy_rate_bps_hz + st.optimality_gap_bps_hz + 1e-6


# --------------------------------------------------------------------------- #
# Determinism
# --------------------------------------------------------------------------- #
def _same(a, b, atol=1e-9):
    return np.allclose(np.asarray(a, float), np.asarray(b, float), atol=atol, rtol=0)


def test_repeated_solves_are_identical():
    sc = _scenario()
    runs = [solve_mobile(sc, "proposed", method="reference", max_iterations=4, init="fhf") for _ in range(2)]
    assert _same(runs[0].trajectory_m, runs[1].trajectory_m) and _same(runs[0].power_w, runs[1].power_w)
    assert abs(runs[0].average_secrecy_rate_bps_hz - runs[1].average_secrecy_rate_bps_hz) <= 1e-9
    st = [solve_static(sc) for _ in range(2)]
    assert _same(st[0].position_m, st[1].position_m)
    assert abs(st[0].secrecy_rate_bps_hz - st[1].secrecy_rate_bps_hz) <= 1e-9


def _numbers(d, prefix=""):
    """Flatten a result dict to {path: float} (timings left out)."""
    out = {}
    if isinstance(d, dict):
        for k, v in d.items():
            if "time" in k:
                continue
            out.update(_numbers(v, f"{prefix}.{k}"))
    elif isinstance(d, (list, tuple)):
        for i, v in enumerate(d):
            out.update(_numbers(v, f"{prefix}[{i}]"))
    elif isinstance(d, (int, float)) and not isinstance(d, bool):
        out[prefix] = float(d)
    elif isinstance(d, (str, bool)) or d is None:
        out[prefix] = d
    return out


def compare_results(a: dict, b: dict, atol: float = 1e-9) -> list[str]:
    na, nb = _numbers(a), _numbers(b)
    diffs = [k for k in set(na) | set(nb) if k not in na or k not in nb]
    for k in set(na) & set(nb):
        x, y = na[k], nb[k]
        if isinstance(x, float) and isinstance(y, float):
            if not (x == y or (math.isnan(x) and math.isnan(y)) or abs(x - y) <= atol):
                diffs.append(f"{k}: {x!r} vs {y!r}")
        elif x != y and not k.endswith("message"):
            diffs.append(f"{k}: {x!r} vs {y!r}")
    return sorted(diffs)


def test_cases_identical_across_jobs(tmp_path):
    """The experiment cases (what `reproduce --jobs N` runs) give the same numbers with 1 and 2 workers."""
    from uav_secrecy.experiments.cases import Case, CaseCache, run_cases

    sc = PAPER
    cases = [Case.make("static", sc, mode="colluding", power_dbm=20.0),
             Case.make("mobile", sc, mode="non-colluding", scheme="proposed", duration_s=41.0, method="reference"),
             Case.make("mobile", sc, mode="colluding", scheme="fhf-adaptive", duration_s=45.0, method="reference")]
    one = run_cases(cases, CaseCache(tmp_path / "j1"), jobs=1)
    two = run_cases(cases, CaseCache(tmp_path / "j2"), jobs=2)
    for c in cases:
        assert compare_results(one[c], two[c]) == [], c.label


def read_csvs(directory) -> dict[str, list[list[str]]]:
    out = {}
    for p in sorted(directory.glob("*.csv")):
        with p.open(newline="") as fh:
            out[p.name] = list(csv.reader(fh))
    return out


def compare_csvs(a: dict, b: dict, atol: float = 1e-9) -> list[str]:
    diffs = []
    for name in sorted(set(a) | set(b)):
        if name not in a or name not in b:
            diffs.append(f"{name}: missing")
            continue
        ra, rb = a[name], b[name]
        if len(ra) != len(rb):
            diffs.append(f"{name}: {len(ra)} vs {len(rb)} rows")
            continue
        for i, (x, y) in enumerate(zip(ra, rb)):
            for j, (u, v) in enumerate(zip(x, y)):
                if u == v:
                    continue
                try:
                    if abs(float(u) - float(v)) <= atol:
                        continue
                except ValueError:
                    pass
                diffs.append(f"{name}[{i}][{j}]: {u} vs {v}")
    return diffs


@pytest.fixture(scope="module")
def quick_runs(tmp_path_factory):
    outs = {}
    for jobs in (1, 2):
        out = tmp_path_factory.mktemp(f"jobs{jobs}")
        res = run_cli("reproduce", "--quick", "--out", str(out), "--jobs", str(jobs), "--json", timeout=1200)
        assert res.returncode == 0, res.stderr
        outs[jobs] = read_csvs(out)
    return outs


@nightly
def test_reproduce_quick_identical_across_jobs(quick_runs):
    """Every CSV value, the certified upper bound included (deterministic work budget), is identical to
    1e-9 for --jobs 1 and --jobs 2."""
    assert len(quick_runs[1]) >= 10
    assert compare_csvs(quick_runs[1], quick_runs[2]) == []

"""The paper reproduction: `uav-secrecy reproduce --quick` end to end, the cache, and the claim checks."""

from __future__ import annotations

import csv
import json
import time

import numpy as np
import pytest

from conftest import run_cli
from uav_secrecy.experiments.reproduce import MODES, _checks, make_plan
from uav_secrecy.mobile import SCHEMES

FIGURES = ["fig2a", "fig2b", "fig3", "fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10"]


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduction")
    t0 = time.perf_counter()
    res = run_cli("reproduce", "--quick", "--out", str(out), "--jobs", "2", "--json", timeout=600)
    return out, res, time.perf_counter() - t0


def test_quick_reproduction_writes_everything(quick_run):
    out, res, _ = quick_run
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    for name in FIGURES:
        for ext in ("png", "pdf", "csv"):
            path = out / f"{name}.{ext}"
            assert path.exists() and path.stat().st_size > 0, path
        with (out / f"{name}.csv").open() as fh:
            rows = list(csv.reader(fh))
        assert len(rows) > 2 and all(len(r) == len(rows[0]) for r in rows), name
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for name in FIGURES:
        assert f"{name}.png" in md and f"{name}.png" in html
    assert len(summary["checks"]) == 8
    for check in summary["checks"]:
        assert ("PASS" if check["passed"] else "FAIL") + f" | {check['claim']}" in md
    # the paper's claims hold on the preset
    failed = [c["claim"] + ": " + c["detail"] for c in summary["checks"] if not c["passed"]]
    assert not failed, failed


def test_fig9_csv_matches_solver(quick_run):
    out, _, _ = quick_run
    with (out / "fig9.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    durations = [float(r["duration_s"]) for r in rows]
    assert durations[0] == pytest.approx(40.5) and durations[-1] == pytest.approx(100.0)
    proposed = [float(r["proposed"]) for r in rows]
    assert all(b >= a - 1e-6 for a, b in zip(proposed, proposed[1:]))


def test_second_run_is_cached_and_fast(quick_run):
    out, _, first = quick_run
    t0 = time.perf_counter()
    res = run_cli("reproduce", "--quick", "--out", str(out), "--jobs", "2", "--json")
    second = time.perf_counter() - t0
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["cases_cached"] == summary["cases"]
    assert second < first  # nothing recomputed


def _fake_inputs(scenario, plan, *, break_order=False):
    static = {m: [{"secrecy_rate_bps_hz": 2.0 - 0.5 * (m == "colluding") + 0.01 * i,
                   "position_m": [0.0 + 5 * i * (m == "colluding"), 400.0 + 5 * i, 150.0],
                   "benchmark_secrecy_rate_bps_hz": 1.0} for i, _ in enumerate(plan.powers_dbm)] for m in MODES}
    region = {"non-colluding": {"region": [[1, 3]]}, "colluding": {"region": [[0, 1]]}}
    rates = {m: {s: {T: 1.0 + 0.01 * T - 0.1 * k - 0.5 * (m == "colluding")
                     for T in plan.rate_durations_s} for k, s in enumerate(SCHEMES)} for m in MODES}
    if break_order:
        rates["colluding"]["2d"][plan.rate_durations_s[0]] = 5.0
    traj = {m: {T: {"power_w": [0.0, 1.0]} for T in plan.trajectory_durations_s} for m in MODES}
    return static, region, rates, traj


def test_checks_report_failures(paper):
    plan = make_plan(paper, quick=True, method="reference")
    good = _checks(paper, plan, *_fake_inputs(paper, plan))
    bad = _checks(paper, plan, *_fake_inputs(paper, plan, break_order=True))
    assert good[0].passed and not bad[0].passed
    assert "colluding" in bad[0].detail
    assert not bad[1].passed  # colluding 2d now beats non-colluding


def test_plan_durations(paper):
    full = make_plan(paper, quick=False, method="reference")
    assert full.rate_durations_s[0] == pytest.approx(40.5) and full.rate_durations_s[-1] == 100.0
    assert len(full.rate_durations_s) >= 8
    assert np.all(np.diff(full.rate_durations_s) > 0)
    assert set(full.trajectory_durations_s) == {41.0, 42.0, 50.0}

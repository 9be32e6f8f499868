"""The paper reproduction: `uav-secrecy reproduce --quick` end to end (both readings of the link budget),
the cache (code fingerprint, compute times, --no-cache), and the claim checks."""

from __future__ import annotations

import csv
import json
import re
import shutil
from html import escape as html_escape
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, run_cli
from uav_secrecy.experiments import cases as cases_mod
from uav_secrecy.experiments.cases import Case, CaseCache, RunStats, code_fingerprint, run_cases
from uav_secrecy.experiments.checks import MODES, THRESHOLDS, _fig2_checks, _rate_checks, _static_checks
from uav_secrecy.experiments.reproduce import make_plan
from uav_secrecy.mobile import SCHEMES

FIGURES = ["fig2a", "fig2b", "fig3", "fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10"]
READINGS = ["paper", "paper-50db"]
CLAIM_IDS = ["2.1", "2.2", "2.3", "2.4", "2.5", "3.1", "3.2a", "3.2b", "3.3", "4.1", "4.2", "5.1", "5.2", "6.1",
             "5.3", "7.1", "7.2", "7.3", "7.4", "8.1", "9.1", "9.2", "9.3", "9.4", "9.5"]


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduction")
    res = run_cli("reproduce", "--quick", "--out", str(out), "--jobs", "2", "--json", timeout=900)
    return out, res


def test_quick_reproduction_writes_both_readings(quick_run):
    out, res = quick_run
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert list(summary["readings"]) == READINGS
    for reading in READINGS:
        folder = out / reading
        for name in FIGURES:
            for ext in ("png", "pdf", "csv"):
                path = folder / f"{name}.{ext}"
                assert path.exists() and path.stat().st_size > 0, path
            with (folder / f"{name}.csv").open() as fh:
                rows = list(csv.reader(fh))
            assert len(rows) > 2 and all(len(r) == len(rows[0]) for r in rows), name
        md = (folder / "report.md").read_text()
        html = (folder / "report.html").read_text()
        for name in FIGURES:
            assert f"{name}.png" in md and f"{name}.png" in html
        checks = summary["readings"][reading]["checks"]
        assert [c["id"] for c in checks] == CLAIM_IDS  # every claim of Section V, in the paper's order
        for c in checks:
            assert c["claim"] and c["reading"] and c["measured"], c
            assert f"| {c['id']} |" in md and ("**PASS**" if c["passed"] else "**FAIL**") in md
    # the top-level report puts the readings side by side, with the conclusion first
    top = (out / "report.md").read_text()
    assert top.index("## Conclusion") < top.index("## Claims side by side")
    for cid in CLAIM_IDS:
        assert f"| {cid} |" in top
    assert "`paper`" in top and "`paper-50db`" in top and summary["conclusion"] in top
    assert (out / "report.html").read_text().count("<tr>") >= len(CLAIM_IDS)


def test_energy_budget_extension(quick_run):
    """The energy-budget section (preset reading): its figures and checks (rate non-decreasing in the budget, every
    plan within its budget, the unconstrained plan above its energy), all passing."""
    out, res = quick_run
    summary = json.loads(res.stdout)["readings"]["paper"]
    checks = summary["energy_checks"]
    assert len(checks) == 12 and all(c["passed"] for c in checks), [c for c in checks if not c["passed"]]
    md = (out / "paper" / "report.md").read_text()
    assert "## Extension: propulsion-energy budget" in md
    for name in ("ext_energy_rate", "ext_energy_speed"):
        for ext in ("png", "pdf", "csv"):
            assert (out / "paper" / f"{name}.{ext}").stat().st_size > 0
        assert f"{name}.png" in md
    assert not json.loads(res.stdout)["readings"]["paper-50db"]["energy_checks"]
    assert "extension beyond the paper" not in res.stderr


def test_cooperative_jamming_extension(quick_run):
    """The jammer section on both readings: its figures and CSVs, 8 checks each whose verdicts follow from the CSV
    (the proposed design at least each benchmark; each benchmark at least the design without the jammer, which
    fails for the hovering jammer when the receivers do not cancel the jamming), the proposed design never below
    the design without the jammer, and its rate equal to a solve of the same case."""
    from uav_secrecy import load_scenario
    from uav_secrecy.mobile import solve_mobile

    out, res = quick_run
    readings = json.loads(res.stdout)["readings"]
    for reading in READINGS:
        folder = out / reading
        md = (folder / "report.md").read_text()
        assert "## Extension: cooperative jamming" in md
        for name in ("ext_jam_rate_vs_duration", "ext_jam_trajectories"):
            for ext in ("png", "pdf", "csv"):
                assert (folder / f"{name}.{ext}").stat().st_size > 0
            assert f"{name}.png" in md
        with (folder / "ext_jam_rate_vs_duration.csv").open() as fh:
            rows = list(csv.DictReader(fh))
        assert {(r["receivers_cancel"], r["mode"]) for r in rows} == {(c, m) for c in ("c=0", "c=1") for m in MODES}
        checks = {c["id"]: c for c in readings[reading]["jamming_checks"]}
        assert len(checks) == 8
        for c in ("c=0", "c=1"):
            for mode in MODES:
                mine = [r for r in rows if r["receivers_cancel"] == c and r["mode"] == mode]
                rate = {k: np.array([float(r[k]) for r in mine]) for k in mine[0] if k.startswith(("proposed", "jammer",
                                                                                                     "no_jammer"))}
                assert np.all(rate["proposed"] >= rate["no_jammer"] * (1 - 1e-5))   # the CSV has 6 digits
                best = all(np.all(rate["proposed"] >= rate[b] * (1 - 1e-6)) for b in ("jammer_hover", "jammer_straight"))
                above = all(np.all(rate[b] >= rate["no_jammer"] * (1 - 1e-6)) for b in ("jammer_hover", "jammer_straight"))
                assert checks[f"ext-jam-proposed-best-{c}-{mode}"]["passed"] == best
                assert checks[f"ext-jam-benchmarks-above-no-jammer-{c}-{mode}"]["passed"] == above
    # the hovering jammer at constant power also jams receivers that cannot cancel it: reported as FAIL, not hidden
    assert not readings["paper"]["jamming_checks"][1]["passed"]
    row = next(r for r in csv.DictReader((out / "paper" / "ext_jam_rate_vs_duration.csv").open())
               if r["receivers_cancel"] == "c=0" and r["mode"] == "non-colluding" and float(r["duration_s"]) == 50.0)
    again = solve_mobile(load_scenario("paper-jammer"), mode="non-colluding", duration_s=50.0, init="fhf")
    assert float(row["proposed"]) == pytest.approx(again.average_secrecy_rate_bps_hz, rel=1e-5)
    assert float(row["no_jammer"]) == pytest.approx(again.no_jammer_average_secrecy_rate_bps_hz, rel=1e-5)


def test_interior_altitude_region_only_under_the_50db_reading(quick_run):
    """The paper's Fig. 2 interior-altitude region appears under the 50 dB reading only."""
    _, res = quick_run
    readings = json.loads(res.stdout)["readings"]
    by_id = {r: {c["id"]: c for c in readings[r]["checks"]} for r in READINGS}
    assert not by_id["paper"]["2.3"]["passed"], by_id["paper"]["2.3"]
    assert by_id["paper-50db"]["2.3"]["passed"], by_id["paper-50db"]["2.3"]
    assert by_id["paper"]["2.3"]["measured"].startswith("non-colluding: 0 of")


def test_fig9_csv_matches_solver(quick_run):
    out, _ = quick_run
    with (out / "paper" / "fig9.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    durations = [float(r["duration_s"]) for r in rows]
    assert durations[0] == pytest.approx(40.5) and durations[-1] == pytest.approx(100.0)
    proposed = [float(r["proposed"]) for r in rows]
    assert all(b >= a - 1e-6 for a, b in zip(proposed, proposed[1:]))


def test_second_run_is_cached_and_keeps_compute_time(quick_run, tmp_path):
    out, first = quick_run
    first = json.loads(first.stdout)
    figs = tmp_path / "figs"
    res = run_cli("reproduce", "--quick", "--out", str(out), "--jobs", "2", "--json", "--figures-dir", str(figs))
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["cases_cached"] == summary["cases"] == first["cases"]
    # the compute time of the cases is the one stored with them, not this (cached) run's time
    assert summary["compute_time_s"] == pytest.approx(first["compute_time_s"], rel=1e-9)
    assert summary["compute_time_s"] > 0
    for reading in READINGS:
        assert summary["readings"][reading]["compute_time_s"] == pytest.approx(
            first["readings"][reading]["compute_time_s"], rel=1e-9)
    assert "compute time of the cases" in (out / "report.md").read_text()
    # the figures copied for the README
    assert (figs / "fig2a.png").exists() and (figs / "paper-50db" / "fig2a.png").exists()
    # text output (one reading, from a copy of the cache): no leading blank line on stdout or stderr
    shutil.copytree(out / "cache", tmp_path / "one" / "cache")
    res = run_cli("reproduce", "--quick", "--preset", "paper-50db", "--out", str(tmp_path / "one"), "--jobs", "2")
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("Reproduced 1 reading(s) (paper-50db)"), res.stdout[:200]
    counts = re.search(r"(\d+) cases, (\d+) from cache", res.stdout)
    assert counts and counts.group(1) == counts.group(2), res.stdout[:400]
    assert not res.stderr.startswith("\n"), res.stderr[:200]


def test_preset_and_scenario_are_exclusive(tmp_path):
    res = run_cli("reproduce", "--preset", "paper", "--scenario", "paper", "--out", str(tmp_path / "x"))
    assert res.returncode == 2
    assert res.stderr.strip().startswith("error: --preset: cannot be combined with --scenario")
    assert "Traceback" not in res.stderr and not (tmp_path / "x").exists()


def _one_line_exit_2(res, needle: str) -> str:
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2 and len(lines) == 1, (res.returncode, res.stderr)
    assert lines[0].startswith("error: ") and needle in lines[0] and "Traceback" not in res.stderr, lines
    return lines[0]


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_bad_options_fail_before_any_worker_starts(tmp_path, jobs):
    """Issue #29 item 1: an input error found by a worker killed the pool (BrokenProcessPool, exit 1, DIR/cache
    left behind) or garbled its key; every option is now checked before the first case runs."""
    out = tmp_path / "out"
    res = run_cli("reproduce", "--quick", "--method", "foo", "--out", str(out), "--jobs", jobs)
    _one_line_exit_2(res, "--method")
    assert "'fast'" in res.stderr and "'reference'" in res.stderr
    # a scenario whose altitude window excludes the 2d benchmark's 200 m: found by the 2d cases' workers before
    text = run_cli("show", "paper").stdout.replace("altitude_min_m = 150.0", "altitude_min_m = 210.0") \
        .replace("200.0]", "220.0]")
    scenario = tmp_path / "high.toml"
    scenario.write_text(text, encoding="utf-8")
    assert run_cli("static", str(scenario), "--json").returncode == 0  # a valid scenario
    res = run_cli("reproduce", "--quick", "--scenario", str(scenario), "--out", str(out), "--jobs", jobs)
    line = _one_line_exit_2(res, "200 m")
    assert "mission.duration_s" not in line, line
    file_out = tmp_path / "a-file"
    file_out.write_text("keep me", encoding="utf-8")
    _one_line_exit_2(run_cli("reproduce", "--quick", "--out", str(file_out), "--jobs", jobs), "--out")
    _one_line_exit_2(run_cli("reproduce", "--quick", "--out", str(out), "--figures-dir", str(file_out)),
                     "--figures-dir")
    assert not out.exists() and file_out.read_text(encoding="utf-8") == "keep me"


def test_report_says_why_each_claim_fails_and_renders_the_conclusion(quick_run):
    """Issue #29 item 7: report.html showed the conclusion's Markdown backticks literally, listed claims by id
    only, and gave no reason for a FAIL."""
    out, res = quick_run
    summary = json.loads(res.stdout)
    top_md, top_html = (out / "report.md").read_text(), (out / "report.html").read_text()
    assert "`" not in top_html and "<code>paper-50db</code>" in top_html
    assert "2.3 (an interior-altitude region between them)" in summary["conclusion"], summary["conclusion"]
    for reading in READINGS:
        md = (out / reading / "report.md").read_text()
        html = (out / reading / "report.html").read_text()
        assert "`" not in html
        for c in summary["readings"][reading]["checks"]:
            assert c["verdict"] in ("PASS", "FAIL", "N/A") and c["topic"], c
            if c["verdict"] == "FAIL":  # one line: the paper's claim, what was measured and by how much it misses
                line = f"* **{c['id']}** ({c['figure']}), the paper: {c['topic']}; measured: {c['why']}"
                assert c["why"] and line in md and line in top_md, (line, c)
                assert html_escape(c["why"], quote=False) in html, c["why"]
            if c["verdict"] == "N/A":
                assert c["na"] and c["na"] in md, c


def test_every_figure_title_names_its_reading(quick_run, monkeypatch, tmp_path):
    """Issue #29 item 7: the figures of the two readings looked alike (no reading in their titles; Fig. 4 had no
    title at all). Every figure of a cached re-run (on a copy of the run's folder) is drawn, its title read and a
    stub written in place of its files (rendering PNG and PDF is what a cached run spends its time on)."""
    import matplotlib.pyplot as plt

    from uav_secrecy.experiments import channels_section, energy, figures, jamming_section, reproduce_readings, \
        robustness

    titles = []

    def spy(fig, out, name):
        titles.append((out.name, name, fig._suptitle.get_text() if fig._suptitle else fig.axes[0].get_title()))
        plt.close(fig)
        for ext in ("png", "pdf"):
            (out / f"{name}.{ext}").write_bytes(b"stub")
        return [f"{name}.png", f"{name}.pdf"]

    for module in (figures, robustness, channels_section, energy, jamming_section):
        monkeypatch.setattr(module, "_save", spy)
    out, _ = quick_run
    copy = tmp_path / "run"
    shutil.copytree(out, copy)
    reproduce_readings(None, copy, quick=True, jobs=1)  # every case is cached: figures and reports only
    paper = [t for t in titles if t[1].startswith(("fig", "ext_robust"))]
    assert len(paper) == 2 * len(FIGURES) + 3, paper
    for reading, name, title in paper:
        number = name[3:].rstrip("ab") if name.startswith("fig") else None
        expected = f"Fig. {number}{name[-1] if name.startswith('fig2') else ''} ({reading}): " if number else \
            f"Extension ({reading}): "
        assert title.startswith(expected) and len(title) > len(expected) + 5, (name, title)
    extensions = [t for t in titles if t not in paper]
    assert {name.split("_")[1] for _, name, _ in extensions} == {"plos", "energy", "jam"}, extensions
    for reading, name, title in extensions:
        assert reading in title, (name, title)


def test_claims_that_cannot_be_measured_are_na_and_name_the_durations_measured(tmp_path):
    """Issue #29 item 5: on a scenario whose shortest feasible mission is 64.5 s, claim 5.3 (T = 41 and 42 s)
    was PASS with an empty measurement ('T =  s') and claim 7.3 still said T = 41 s while it measured 64.5 s."""
    text = run_cli("show", "paper").stdout.replace("start_m = [-305.0, 800.0", "start_m = [-305.0, 1400.0")
    scenario = tmp_path / "far.toml"
    scenario.write_text(text, encoding="utf-8")
    res = run_cli("reproduce", "--quick", "--scenario", str(scenario), "--out", str(tmp_path / "out"), "--jobs", "2",
                  "--json", timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    checks = {c["id"]: c for c in json.loads(res.stdout)["checks"]}
    assert checks["5.3"]["verdict"] == "N/A" and not checks["5.3"]["passed"], checks["5.3"]
    assert "64.5 s" in checks["5.3"]["na"], checks["5.3"]
    assert "here measured at T = 64.5 s" in checks["7.3"]["claim"], checks["7.3"]["claim"]
    for c in checks.values():
        assert not re.search(r"T = +s|T=,|= s\b", c["claim"] + c["measured"] + c["reading"]), c
        assert c["verdict"] != "PASS" or c["measured"], c
    md = (tmp_path / "out" / "report.md").read_text()
    assert "| 5.3 |" in md and "**N/A** |" in md and checks["5.3"]["na"] in md


def test_claim_9_2_is_measured_where_t_is_small_not_where_every_path_is_forced(paper):
    """Issue #29 item 6: 9.2 passed with 0.0 % at the shortest feasible T = 40.5 s, where 2D and fly-hover-fly
    fly the same forced straight line; it is measured at the small T above it (41, 42 s here)."""
    durations = (40.5, 41.0, 42.0, 50.0, 70.0, 100.0)
    rates = _rates(durations)
    for m in MODES:
        rates[m]["2d"][40.5] = rates[m]["fhf-adaptive"][40.5]          # forced: identical
        for T in (41.0, 42.0):
            rates[m]["2d"][T] = rates[m]["fhf-adaptive"][T] * 1.05     # 5 % apart where it means something
    c = {c.id: c for c in _rate_checks(durations, rates)}["9.2"]
    assert c.verdict == "FAIL" and "T=41 s" in c.measured and "forced" in c.measured, c
    assert "3.0 points above the 2 % reading" in c.why, c.why
    quick = {c.id: c for c in _rate_checks((40.5, 50.0, 70.0, 100.0), _rates((40.5, 50.0, 70.0, 100.0)))}["9.2"]
    assert quick.verdict == "N/A" and "forced" in quick.na, quick


# --------------------------------------------------------------------------- #
# cache: code fingerprint, compute times, --no-cache
# --------------------------------------------------------------------------- #
def _package_copy(tmp_path: Path) -> Path:
    dst = tmp_path / "uav_secrecy"
    shutil.copytree(ROOT / "src" / "uav_secrecy", dst, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def test_code_fingerprint_follows_the_solver_code(tmp_path):
    root = _package_copy(tmp_path)
    base = code_fingerprint(root)
    assert base == code_fingerprint(root)  # deterministic
    figures = root / "experiments" / "figures.py"
    figures.write_text(figures.read_text() + "\n# a presentation-only edit\n")
    assert code_fingerprint(root) == base  # drawing code does not run inside a case
    solver = next(p for p in sorted(root.rglob("*.py"))  # e.g. mobile.py: any module a case runs
                  if p.name not in ("__init__.py", "cli.py", "progress.py", "plotting.py")
                  and p.relative_to(root).parts[0] not in ("experiments", "studies", "explore"))
    solver.write_text(solver.read_text() + "\n# a solver edit\n")
    changed = code_fingerprint(root)
    assert changed != base
    (root / "presets" / "paper.toml").write_text((root / "presets" / "paper.toml").read_text() + "\n")
    assert code_fingerprint(root) != changed


def test_case_key_depends_on_the_code(paper, monkeypatch):
    case = Case.make("static", paper, mode="colluding", power_dbm=30.0)
    key = case.key
    monkeypatch.setattr(cases_mod, "_installed_fingerprint", lambda: "0" * 20)
    other = case.key
    monkeypatch.setattr(cases_mod, "_installed_fingerprint", lambda: "1" * 20)
    assert len({key, other, case.key}) == 3


def test_cache_stores_compute_time_and_no_cache_recomputes(paper, tmp_path):
    cases = [Case.make("static", paper, mode=m, power_dbm=10.0) for m in MODES]
    cache = CaseCache(tmp_path / "cache")
    first = RunStats()
    res1 = run_cases(cases, cache, stats=first)
    assert first.computed == 2 and first.cached == 0 and first.compute_time_s > 0
    stored = json.loads(cache.path(cases[0]).read_text())
    assert stored["format"] == cases_mod.CACHE_FORMAT and stored["compute_time_s"] > 0
    again = RunStats()
    assert run_cases(cases, cache, stats=again) == res1
    assert again.cached == 2 and again.computed == 0
    assert again.compute_time_s == pytest.approx(first.compute_time_s) and again.compute_time_this_run_s == 0
    fresh = RunStats()
    run_cases(cases, CaseCache(tmp_path / "cache", read=False), stats=fresh)  # --no-cache
    assert fresh.computed == 2 and fresh.cached == 0
    # a damaged or old-format file is recomputed
    cache.path(cases[1]).write_text(json.dumps(res1[cases[1]]))
    mixed = RunStats()
    run_cases(cases, cache, stats=mixed)
    assert mixed.cached == 1 and mixed.computed == 1


# --------------------------------------------------------------------------- #
# the checks on hand-made data: each can fail
# --------------------------------------------------------------------------- #
def _region(codes, spacing=10.0, rate=1.0):
    codes = np.asarray(codes)
    ny, nx = codes.shape
    return {"x_m": list(np.arange(nx) * spacing - 50.0), "y_m": list(np.arange(ny) * spacing + 100.0),
            "region": codes.tolist(), "secrecy_rate_bps_hz": np.where(codes == 0, 0.0, rate).tolist()}


def test_fig2_checks_see_the_interior_region(paper):
    # rows are y = 100..400 m: near the eavesdroppers (y = 180) z_max, near the GRs (y = 300) z_min
    rows = [[3] * 11] * 10 + [[2] * 11] * 5 + [[1] * 11] * 16
    with_interior = {"non-colluding": _region(rows), "colluding": _region([[0] * 11] + rows[1:])}
    rows_no = [[3] * 11] * 12 + [[1] * 11] * 19
    without = {"non-colluding": _region(rows_no), "colluding": _region([[0] * 11] + rows_no[1:])}
    good = {c.id: c for c in _fig2_checks(paper, with_interior)}
    bad = {c.id: c for c in _fig2_checks(paper, without)}
    assert good["2.3"].passed and not bad["2.3"].passed
    assert "0 of" in bad["2.3"].measured
    assert good["2.4"].passed and good["2.5"].passed
    zero_nc = {"non-colluding": _region([[0] * 11] + rows[1:]), "colluding": _region(rows)}
    flipped = {c.id: c for c in _fig2_checks(paper, zero_nc)}
    assert not flipped["2.4"].passed and not flipped["2.5"].passed


def _static(powers, far=True, gain=0.5):
    out = {}
    for m in MODES:
        rows = []
        for i, p in enumerate(powers):
            y = 420.0 + 5 * i + (10.0 if (m == "colluding" and far) else 0.0)
            rate = (2.0 if m == "non-colluding" else 1.5) + 0.01 * i
            rows.append({"secrecy_rate_bps_hz": rate, "benchmark_secrecy_rate_bps_hz": rate / (1 + gain),
                         "position_m": [0.0, y, 150.0]})
        out[m] = rows
    return out


def test_static_checks(paper):
    powers = (0.0, 10.0, 20.0, 30.0)
    good = {c.id: c for c in _static_checks(paper, powers, _static(powers))}
    assert all(good[i].passed for i in ("3.1", "3.2a", "3.2b", "3.3", "4.1", "4.2")), good
    near = {c.id: c for c in _static_checks(paper, powers, _static(powers, far=False, gain=0.05))}
    assert not near["3.2a"].passed and not near["3.2b"].passed
    assert not near["4.1"].passed and "5.0 %" in near["4.1"].measured
    high = _static(powers)
    high["colluding"][2]["position_m"][2] = 170.0
    assert not {c.id: c for c in _static_checks(paper, powers, high)}["3.1"].passed


def _rates(durations, *, gap=0.2, similar=True):
    rates = {}
    for m in MODES:
        base = {T: 1.0 + 0.01 * (T - durations[0]) for T in durations}
        fhf = {T: base[T] for T in durations}
        two_d = {T: fhf[T] * (1.0 + (0.005 if similar else 0.05) + 0.004 * (T - durations[0])) for T in durations}
        rates[m] = {"proposed": {T: two_d[T] * (1 + gap) for T in durations}, "2d": two_d,
                    "fhf-adaptive": fhf, "fhf-constant": {T: fhf[T] - 0.01 for T in durations}}
    return rates


def test_rate_checks(paper):
    durations = (40.5, 41.0, 42.0, 50.0, 70.0, 100.0)
    good = {c.id: c for c in _rate_checks(durations, _rates(durations))}
    assert all(c.passed for c in good.values()), good
    bad = {c.id: c for c in _rate_checks(durations, _rates(durations, gap=0.02, similar=False))}
    assert not bad["9.2"].passed and not bad["9.4"].passed and bad["9.1"].passed
    broken = _rates(durations)
    broken["colluding"]["2d"][50.0] = 5.0
    res = {c.id: c for c in _rate_checks(durations, broken)}
    assert not res["9.5"].passed and "colluding T=50" in res["9.5"].measured
    assert not res["9.1"].passed  # 2d falls after T = 50 s


def test_thresholds_are_stated():
    assert THRESHOLDS["significant"] == 0.10 and THRESHOLDS["similar"] == 0.02


def test_plan_durations(paper):
    full = make_plan(paper, quick=False, method="reference")
    assert full.rate_durations_s[0] == pytest.approx(40.5) and full.rate_durations_s[-1] == 100.0
    assert len(full.rate_durations_s) >= 8
    assert np.all(np.diff(full.rate_durations_s) > 0)
    assert set(full.trajectory_durations_s) == {41.0, 42.0, 50.0}
    assert full.bound_work > 0 and make_plan(paper, quick=True, method="reference").bound_work == 0
    assert SCHEMES == ("proposed", "2d", "fhf-adaptive", "fhf-constant")

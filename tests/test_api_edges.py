"""Issue #15, the API and CLI rough edges a new user hit (items 7, 9-13, 15): each test failed before its fix."""

from __future__ import annotations

import json
import os
import stat

import pytest

from conftest import run_cli
import uav_secrecy as us
from uav_secrecy import ScenarioError


def test_solve_static_accepts_preset_names_and_paths(tmp_path):
    by_name = us.solve_static("paper")
    path = tmp_path / "p.toml"
    path.write_text(us.load_scenario("paper").to_toml())
    by_path = us.solve_static(str(path))
    assert by_name.secrecy_rate_bps_hz == by_path.secrecy_rate_bps_hz == pytest.approx(2.4844, abs=1e-4)
    assert us.altitude_region_map("paper", spacing_m=100.0).region.shape == (21, 21)


def test_every_result_plot_returns_a_figure_and_saves(tmp_path):
    """Issue #29 item 10: StaticResult.plot (and AltitudeRegionMap.plot) returned an Axes where MobileResult.plot
    returned a Figure, so .savefig() worked on one only; BoundResult had no plot() though the README says so."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    results = {
        "static": (us.solve_static("paper"), {"resolution": 41}),
        "region": (us.altitude_region_map("paper", spacing_m=100.0), {}),
        "mobile": (us.solve_mobile("paper", "fhf-adaptive", duration_s=41.0), {}),
        "bound": (us.upper_bound("paper", duration_s=41.0, work_limit=5e7), {}),
    }
    for name, (res, kwargs) in results.items():
        fig = res.plot(save=tmp_path / f"{name}.png", **kwargs)
        assert isinstance(fig, Figure), (name, type(fig))
        assert (tmp_path / f"{name}.png").stat().st_size > 0, name
        fig.savefig(tmp_path / f"{name}-again.png")
    bound_fig = results["bound"][0].plot()
    titles = " ".join(ax.get_title() for ax in bound_fig.axes)
    assert "certified" in titles and len(bound_fig.axes) == 2, titles
    _, ax = plt.subplots()
    assert results["static"][0].plot(ax, resolution=21) is ax.figure  # drawn into the given axes
    plt.close("all")


def test_every_plot_takes_save_and_follows_one_convention(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    st = us.solve_static("paper")
    fig = st.plot(save=tmp_path / "static.png", resolution=41)
    assert fig.axes and (tmp_path / "static.png").stat().st_size > 0
    region = us.altitude_region_map("paper", spacing_m=100.0)
    assert region.plot(save=tmp_path / "region.png") is not None and (tmp_path / "region.png").exists()
    mob = us.solve_mobile("paper", "fhf-adaptive", duration_s=41.0)
    fig = mob.plot(save=tmp_path / "mobile.png")
    assert fig.get_axes() and (tmp_path / "mobile.png").exists()
    plt.close("all")


def test_dir_shows_only_the_public_api():
    names = dir(us)
    for junk in ("Any", "annotations", "import_module", "lazy_attributes"):
        assert junk not in names
    for public in ("solve_static", "solve_mobile", "upper_bound", "BoundResult", "load_scenario", "MobileResult"):
        assert public in names and public in us.__all__
    assert us.BoundResult.__name__ == "BoundResult" and callable(us.upper_bound)


def test_static_says_certified_within_when_the_gap_shows():
    st = us.solve_static("paper")
    if st.optimality_gap_bps_hz >= 5e-5:
        assert st.message.startswith("certified within") and "optimal" not in st.message.split("(")[0]
    r = run_cli("static", "paper")
    assert r.returncode == 0 and "certified within" in r.stdout and "optimal (certified gap 1.36" not in r.stdout


def test_mobile_out_respects_the_umask(tmp_path):
    out = tmp_path / "plan.json"
    r = run_cli("mobile", "paper", "--scheme", "fhf-constant", "--no-bound", "--out", str(out))
    assert r.returncode == 0, r.stderr
    mask = os.umask(0o022)
    os.umask(mask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~mask
    assert json.loads(out.read_text())["scheme"] == "fhf-constant"


def test_work_limit_on_the_cli_is_deterministic_and_stated(tmp_path):
    runs = [run_cli("bound", "paper", "--duration", "42", "--work-limit", "5e7", "--json") for _ in range(2)]
    assert all(r.returncode == 0 for r in runs), runs[0].stderr
    a, b = (json.loads(r.stdout) for r in runs)
    assert a["upper_bound_bps_hz"] == b["upper_bound_bps_hz"] and "work limit" in a["budget"]
    r = run_cli("mobile", "paper", "--duration", "42", "--work-limit", "5e7", "--init", "fhf")
    assert r.returncode == 0, r.stderr
    assert "(budget: work limit 5e+07 cell operations)" in r.stdout and "time                   solve " in r.stdout
    res = us.solve_mobile("paper", duration_s=42.0, init="fhf", bound=True, bound_work_limit=5e7)
    assert res.bound_time_s > 0 and res.solve_time_s > 0 and res.wall_time_s >= res.bound_time_s
    assert res.upper_bound_bps_hz >= res.average_secrecy_rate_bps_hz and res.bound_budget.startswith("work limit")


def test_bound_tolerance_reaches_the_certificate():
    """``solve_mobile(bound_tolerance=...)``: a looser tolerance stops the bound earlier (a larger gap, within the
    tolerance), a tighter one refines further; a tolerance outside [1e-4, 1] names the argument."""
    loose = us.solve_mobile("paper", duration_s=50.0, init="fhf", bound=True, bound_work_limit=1e9,
                            bound_tolerance=0.05)
    tight = us.solve_mobile("paper", duration_s=50.0, init="fhf", bound=True, bound_work_limit=1e9,
                            bound_tolerance=0.008)
    assert tight.gap < 0.008 < loose.gap <= 0.05
    assert tight.upper_bound_bps_hz >= tight.average_secrecy_rate_bps_hz
    with pytest.raises(ScenarioError, match="bound_tolerance"):
        us.solve_mobile("paper", duration_s=50.0, bound=True, bound_tolerance=0.0)


def test_unknown_top_level_key_is_called_a_key(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("bogus = 1\n" + us.load_scenario("paper").to_toml())
    with pytest.raises(ScenarioError, match="bogus: unknown top-level key"):
        us.load_scenario(path)
    r = run_cli("show", str(path))
    assert r.returncode == 2 and "unknown top-level key" in r.stderr and "table" not in r.stderr.split(";")[0]

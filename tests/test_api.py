"""The public API's conventions: the package namespace and every result's ``plot(save=...)``."""

from __future__ import annotations

import uav_secrecy as us


def test_every_result_plot_returns_a_figure_and_saves(tmp_path):
    """StaticResult.plot (and AltitudeRegionMap.plot) returned an Axes where MobileResult.plot returned a Figure,
    so .savefig() worked on one only; BoundResult had no plot() though the README says so."""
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

"""The public API's conventions: the package namespace and every result's ``plot(save=...)``."""

from __future__ import annotations

import uav_secrecy as us


def test_every_plot_takes_save_and_follows_one_convention(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    st = us.solve_static("paper")
    ax = st.plot(save=tmp_path / "static.png", resolution=41)
    assert ax.figure is not None and (tmp_path / "static.png").stat().st_size > 0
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

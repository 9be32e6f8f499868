"""The paper's Section V figures (Figs. 2-10): plotting and pgfplots-ready CSV data.

Each ``figN_*`` function takes plain result dicts (``to_dict()`` of the solver results), writes
``<name>.png``, ``<name>.pdf`` and ``<name>.csv`` into ``out`` and returns a :class:`Figure` record.
Figures are sized for one paper column (3.5 in wide) with axis labels in units.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from ..fileio import atomic_write
from ..plotting import MODE_COLOURS, SCHEME_STYLE, draw_nodes
from ..scenario import Scenario
from ..vocabulary import SCHEME_LABELS

__all__ = ["Figure", "COLUMN_WIDTH_IN", "SCHEME_LABELS", "MODE_LABELS"]  # SCHEME_LABELS: from the vocabulary

COLUMN_WIDTH_IN = 3.5
MODE_LABELS = {"non-colluding": "non-colluding", "colluding": "colluding"}
DURATION_STYLE = ["C0", "C1", "C3", "C4", "C5"]
DURATION_LINES = ["-", "--", "-.", ":", (0, (5, 1, 1, 1))]


def _legend_below(ax, ncol: int = 2, **kw):
    """Legend under the axes (never on top of the data)."""
    return ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=ncol, frameon=False, **kw)


def _titles(number: str, reading: str, text: str) -> tuple[str, str]:
    """(the drawn title naming the figure, its reading of the link budget and what it shows; the record's title)."""
    if not reading:
        return f"{number}: {text}", number
    return f"{number} ({reading}): {text}", f"{number} [{reading}]"


@dataclass
class Figure:
    """A written figure: its name (file stem), one-line caption and the files it produced."""

    name: str
    title: str
    caption: str
    files: list[str]


# --------------------------------------------------------------------------- #
def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    plt.rcParams.update({
        "font.size": 7.5, "axes.labelsize": 7.5, "legend.fontsize": 6.2, "xtick.labelsize": 7,
        "ytick.labelsize": 7, "axes.titlesize": 7.5, "lines.linewidth": 1.1, "lines.markersize": 3.5,
        "figure.dpi": 100, "savefig.dpi": 220, "legend.framealpha": 0.85, "axes.grid": True,
        "grid.alpha": 0.3, "pdf.fonttype": 42,
    })
    return plt


def _save(fig, out: Path, name: str) -> list[str]:
    """``name.png`` and ``name.pdf``, each written atomically (a Ctrl-C never leaves half a file)."""
    files = []
    for ext in ("png", "pdf"):
        path = atomic_write(out / f"{name}.{ext}", lambda tmp: fig.savefig(tmp, format=ext, bbox_inches="tight"))
        files.append(path.name)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return files


def _write_csv(out: Path, name: str, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    def write(tmp: Path) -> None:
        with tmp.open("w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            for row in rows:
                writer.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in row])

    return atomic_write(out / f"{name}.csv", write).name


# --------------------------------------------------------------------------- #
REGION_NAMES = {0: "zero secrecy rate", 1: r"$z^* = z_{\min}$", 2: r"$z_{\min} < z^* < z_{\max}$",
                3: r"$z^* = z_{\max}$"}
REGION_COLOURS = {0: "#d9d9d9", 1: "#9ecae1", 2: "#ffffff", 3: "#fdae6b"}


def fig2_region_map(out: Path, scenario: Scenario, region: dict[str, Any], mode: str, name: str, *,
                    reading: str = "") -> Figure:
    """Fig. 2a/2b: optimal altitude region for every horizontal location (P1-I.2 / P1-II.2)."""
    plt = _plt()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    x = np.asarray(region["x_m"])
    y = np.asarray(region["y_m"])
    codes = np.asarray(region["region"], dtype=int)
    zopt = np.asarray(region["optimal_altitude_m"], dtype=float)
    rate = np.asarray(region["secrecy_rate_bps_hz"], dtype=float)
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 0.92))
    cmap = ListedColormap([REGION_COLOURS[i] for i in range(4)])
    dx = (x[1] - x[0]) / 2 if len(x) > 1 else 1
    dy = (y[1] - y[0]) / 2 if len(y) > 1 else 1
    ax.imshow(codes, origin="lower", cmap=cmap, vmin=-0.5, vmax=3.5, interpolation="nearest",
              extent=(x[0] - dx, x[-1] + dx, y[0] - dy, y[-1] + dy), aspect="equal")
    # region boundaries for legibility
    ax.contour(x, y, codes, levels=[0.5, 1.5, 2.5], colors="k", linewidths=0.4)
    draw_nodes(ax, scenario)
    handles = [Patch(facecolor=REGION_COLOURS[i], edgecolor="k", linewidth=0.4,
                     label=f"{REGION_NAMES[i]} ({int((codes == i).sum())} cells)") for i in (1, 2, 3, 0)]
    node_handles, _ = ax.get_legend_handles_labels()
    _legend_below(ax, handles=handles + node_handles)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    drawn, title = _titles(f"Fig. 2{'a' if mode == 'non-colluding' else 'b'}", reading,
                           f"optimal altitude, {MODE_LABELS[mode]} eavesdroppers")
    ax.set_title(drawn)
    files = _save(fig, out, name)
    X, Y = np.meshgrid(x, y)
    files.append(_write_csv(out, name, ["x_m", "y_m", "region", "optimal_altitude_m", "secrecy_rate_bps_hz"],
                            zip(X.ravel().tolist(), Y.ravel().tolist(), codes.ravel().tolist(),
                                zopt.ravel().tolist(), rate.ravel().tolist())))
    counts = {REGION_NAMES[i]: int((codes == i).sum()) for i in range(4)}
    caption = (f"Optimal altitude per horizontal location ({MODE_LABELS[mode]}): "
               f"{counts[REGION_NAMES[1]]} cells at z_min, {counts[REGION_NAMES[2]]} interior, "
               f"{counts[REGION_NAMES[3]]} at z_max, {counts[REGION_NAMES[0]]} with zero secrecy rate.")
    return Figure(name, title, caption, files)


def fig3_locations(out: Path, scenario: Scenario, static: dict[str, list[dict[str, Any]]],
                   powers: Sequence[float], name: str = "fig3", *, reading: str = "") -> Figure:
    """Fig. 3: optimal horizontal UAV location vs the maximum power P, both modes."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 0.8))
    draw_nodes(ax, scenario)
    rows = []
    for mode, marker in (("non-colluding", "o"), ("colluding", "s")):
        pos = np.array([r["position_m"] for r in static[mode]])
        ax.plot(pos[:, 0], pos[:, 1], "-", color=MODE_COLOURS[mode], marker=marker, label=f"optimum, {mode}")
        for p, (xx, yy, _) in zip(powers, pos):
            if p in (min(powers), max(powers)):  # lowest power below its marker, highest above
                ax.annotate(f"{p:g} dBm", (xx, yy), textcoords="offset points",
                            xytext=(5, -9) if p == min(powers) else (5, 4), fontsize=6)
        rows += [[mode, float(p), float(r["position_m"][0]), float(r["position_m"][1]), float(r["position_m"][2]),
                  float(r["secrecy_rate_bps_hz"])] for p, r in zip(powers, static[mode])]
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    drawn, title = _titles("Fig. 3", reading, "optimal horizontal location vs P")
    ax.set_title(drawn)
    _legend_below(ax)
    ax.set_aspect("equal", adjustable="datalim")
    files = _save(fig, out, name)
    files.append(_write_csv(out, name, ["mode", "power_dbm", "x_m", "y_m", "z_m", "secrecy_rate_bps_hz"], rows))
    return Figure(name, title, f"Optimal quasi-stationary horizontal location for P = {min(powers):g}..{max(powers):g} "
                                 "dBm; the altitude is z_min throughout.", files)


def fig4_rate_vs_power(out: Path, static: dict[str, list[dict[str, Any]]], powers: Sequence[float],
                       name: str = "fig4", *, reading: str = "") -> Figure:
    """Fig. 4: secrecy rate vs P, proposed placement vs the SNR-maximising benchmark."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 0.72))
    cols = {}
    for mode in ("non-colluding", "colluding"):
        colour = MODE_COLOURS[mode]
        opt = [r["secrecy_rate_bps_hz"] for r in static[mode]]
        bench = [r["benchmark_secrecy_rate_bps_hz"] for r in static[mode]]
        ax.plot(powers, opt, "-o", color=colour, label=f"proposed, {mode}")
        ax.plot(powers, bench, "--s", color=colour, mfc="white", label=f"SNR-max. location, {mode}")
        cols[f"proposed_{mode}"] = opt
        cols[f"benchmark_{mode}"] = bench
    ax.set_xlabel("maximum transmit power P (dBm)")
    ax.set_ylabel("secrecy rate (bps/Hz)")
    drawn, title = _titles("Fig. 4", reading, "secrecy rate vs P, optimal vs SNR-maximising placement")
    ax.set_title(drawn)
    _legend_below(ax)
    files = _save(fig, out, name)
    header = ["power_dbm"] + [k.replace("-", "_") for k in cols]
    files.append(_write_csv(out, name, header, zip(list(map(float, powers)), *cols.values())))
    return Figure(name, title, "Secrecy rate vs P: optimal placement against the SNR-maximising location, "
                                 "both eavesdropper modes.", files)


def _stride(slot_s: float, every_s: float = 2.5) -> int:
    return max(1, int(round(every_s / slot_s)))


def fig56_trajectories(out: Path, scenario: Scenario, mobile: dict[float, dict[str, Any]], mode: str,
                       name: str, *, reading: str = "") -> Figure:
    """Figs. 5-6: horizontal trajectories of the proposed design for several T (markers every 2.5 s)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 0.95))
    draw_nodes(ax, scenario, start_end=True)
    rows = []
    for i, (T, res) in enumerate(sorted(mobile.items())):
        traj = np.asarray(res["trajectory_m"])
        full = np.vstack([res["start_m"], traj, res["end_m"]])
        k = _stride(res["slot_s"])
        colour = DURATION_STYLE[i % len(DURATION_STYLE)]
        ax.plot(full[:, 0], full[:, 1], "-", color=colour, lw=0.9)
        ax.plot(full[::k, 0], full[::k, 1], "o", color=colour, ms=2.6, label=f"T = {T:g} s")
        t = np.arange(len(full)) * res["slot_s"]
        p = np.concatenate([[np.nan], res["power_w"], [np.nan]])
        rows += [[float(T), int(n), float(t[n]), *map(float, full[n]), float(p[n])] for n in range(len(full))]
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    drawn, title = _titles("Fig. 5" if mode == "non-colluding" else "Fig. 6", reading,
                           f"horizontal trajectories, {mode} eavesdroppers")
    ax.set_title(drawn)
    ax.legend(loc="best")
    ax.set_aspect("equal", adjustable="datalim")
    files = _save(fig, out, name)
    files.append(_write_csv(out, name, ["duration_s", "slot", "time_s", "x_m", "y_m", "z_m", "power_w"], rows))
    Ts = ", ".join(f"{T:g}" for T in sorted(mobile))
    return Figure(name, title, f"Proposed horizontal trajectories ({mode}) for T = {Ts} s, markers every 2.5 s.", files)


def fig78_altitude_power(out: Path, mobile: dict[float, dict[str, Any]], mode: str, name: str, *,
                         reading: str = "") -> Figure:
    """Figs. 7-8: altitude and transmit power over time for several T."""
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 1.05), sharex=True)
    rows = []
    for i, (T, res) in enumerate(sorted(mobile.items())):
        traj = np.asarray(res["trajectory_m"])
        t = np.arange(1, len(traj) + 1) * res["slot_s"]
        colour = DURATION_STYLE[i % len(DURATION_STYLE)]
        ls = DURATION_LINES[i % len(DURATION_LINES)]
        ax1.plot(t, traj[:, 2], ls=ls, color=colour, label=f"T = {T:g} s")
        ax2.step(t, res["power_w"], where="mid", ls=ls, color=colour, label=f"T = {T:g} s")
        rows += [[float(T), float(tt), float(z), float(p)] for tt, z, p in zip(t, traj[:, 2], res["power_w"])]
    ax1.set_ylabel("altitude z (m)")
    ax2.set_ylabel("transmit power p (W)")
    ax2.set_xlabel("time t (s)")
    ax1.legend(loc="best")
    drawn, title = _titles("Fig. 7" if mode == "non-colluding" else "Fig. 8", reading,
                           f"altitude and power, {mode} eavesdroppers")
    ax1.set_title(drawn)
    files = _save(fig, out, name)
    files.append(_write_csv(out, name, ["duration_s", "time_s", "altitude_m", "power_w"], rows))
    return Figure(name, title, f"Altitude and transmit power of the proposed design over time ({mode}).", files)


def fig910_rate_vs_duration(out: Path, rates: dict[str, dict[float, float]], mode: str, name: str,
                            bound: dict[float, float] | None = None, *, reading: str = "") -> Figure:
    """Figs. 9-10: average secrecy rate vs the mission duration T, four schemes."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH_IN, COLUMN_WIDTH_IN * 0.95))
    durations = sorted(next(iter(rates.values())))
    for scheme, series in rates.items():
        style = dict(ms=3) | SCHEME_STYLE[scheme]
        if scheme == "fhf-adaptive":
            style["mfc"] = "none"
        ax.plot(durations, [series[T] for T in durations], label=SCHEME_LABELS[scheme], **style)
    header = ["duration_s"] + [s.replace("-", "_") for s in rates]
    columns = [[rates[s][T] for T in durations] for s in rates]
    if bound and all(bound.get(T) is not None for T in durations):
        ax.plot(durations, [bound[T] for T in durations], "-", color="0.55", lw=0.8, label="certified upper bound")
        header.append("upper_bound")
        columns.append([bound[T] for T in durations])
    ax.set_xlabel("mission duration T (s)")
    ax.set_ylabel("average secrecy rate (bps/Hz)")
    drawn, title = _titles("Fig. 9" if mode == "non-colluding" else "Fig. 10", reading,
                           f"average secrecy rate vs T, {mode}")
    ax.set_title(drawn)
    note = ""
    handles, labels = ax.get_legend_handles_labels()
    if "fhf-adaptive" in rates and "fhf-constant" in rates:
        diff = max(abs(rates["fhf-adaptive"][T] - rates["fhf-constant"][T]) for T in durations)
        span = max(max(s.values()) for s in rates.values()) - min(min(s.values()) for s in rates.values())
        if diff < 0.01 * max(span, 1e-12):
            note = (f" The two fly-hover-fly curves coincide (adaptive and constant power differ by at most "
                    f"{diff:.1e} bps/Hz): open triangles = adaptive, crosses = constant.")
            i = labels.index(SCHEME_LABELS["fhf-constant"])
            labels[i] += f" (= adaptive within {diff:.0e} bps/Hz)"
        else:
            note = f" Fly-hover-fly adaptive vs constant power: up to {diff:.4f} bps/Hz apart."
    _legend_below(ax, ncol=1, handles=handles, labels=labels)
    files = _save(fig, out, name)
    files.append(_write_csv(out, name, header, zip(list(map(float, durations)), *columns)))
    return Figure(name, title, f"Average secrecy rate vs T for the four schemes ({mode}), T = {durations[0]:g}..{durations[-1]:g} s."
                  + note, files)

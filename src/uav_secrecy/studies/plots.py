"""Figures from a study store (``uav-secrecy plot-study``).

* ``gain_cdf``: empirical CDF of the 3D-over-2D gain, ``R(proposed) - R(2d)`` (bps/Hz), matched per
  topology, eavesdropper mode, method and grid point; one curve per mode.
* ``rate_cdf``: empirical CDF of the average secrecy rate per scheme, one panel per mode.
* ``rate_vs_<key>``: average secrecy rate vs any swept key (a grid key such as
  ``mission.duration_s`` or ``topology.receivers`` / ``topology.eavesdroppers``): median line and
  10-90 percentile band per scheme, one panel per mode.

Only cases with status ``ok`` enter the figures.
"""

from __future__ import annotations

import json
import math
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from ..plotting import MODE_COLOURS, SCHEME_STYLE
from ..scenario import EAVESDROPPER_MODES, ScenarioError
from ..validation import did_you_mean

__all__ = ["AXIS_LABELS", "axis_label", "matched_gains", "plot_gain_cdf", "plot_rate_cdf", "plot_rate_vs", "plot_study",
           "x_value"]

TOPOLOGY_KEYS = ("topology.receivers", "topology.eavesdroppers")

#: axis labels of the keys a study sweeps; any other dotted key gets its words and the unit of its suffix
AXIS_LABELS = {
    "mission.duration_s": "mission duration T (s)",
    "mission.slot_s": "slot length t_s (s)",
    "mission.average_power_dbm": "average transmit power P_ave (dBm)",
    "mission.peak_power_dbm": "peak transmit power (dBm)",
    "mission.max_speed_mps": "maximum horizontal speed V (m/s)",
    "mission.max_climb_mps": "maximum climb speed (m/s)",
    "mission.max_descent_mps": "maximum descent speed (m/s)",
    "uav.max_power_dbm": "maximum transmit power P (dBm)",
    "uav.altitude_min_m": "lowest altitude z_min (m)",
    "uav.altitude_max_m": "highest altitude z_max (m)",
    "channel.path_loss_exponent": "path-loss exponent alpha",
    "channel.reference_gain_db": "channel gain at 1 m beta_0 (dB)",
    "channel.noise_power_dbm": "noise power sigma^2 (dBm)",
    "nodes.eavesdropper_uncertainty_m": "eavesdropper location uncertainty r (m)",
    "nodes.receiver_uncertainty_m": "receiver location uncertainty (m)",
    "topology.receivers": "number of receivers K",
    "topology.eavesdroppers": "number of eavesdroppers J",
}
_UNIT_SUFFIXES = (("_mps", "m/s"), ("_dbm", "dBm"), ("_db", "dB"), ("_m", "m"), ("_s", "s"), ("_w", "W"))


def axis_label(key: str) -> str:
    """The axis label of a swept key: ``"mission duration T (s)"`` for ``mission.duration_s``."""
    if key in AXIS_LABELS:
        return AXIS_LABELS[key]
    section, _, name = key.partition(".")
    for suffix, unit in _UNIT_SUFFIXES:
        if name.endswith(suffix):
            return f"{section} {name[:-len(suffix)].replace('_', ' ')} ({unit})"
    return f"{section} {name.replace('_', ' ')}"


def _mode_order(modes) -> list[str]:
    return sorted(modes, key=lambda m: (EAVESDROPPER_MODES.index(m) if m in EAVESDROPPER_MODES else 99, m))


def _ecdf(values) -> tuple[np.ndarray, np.ndarray]:
    """Step points of the empirical CDF, starting from 0 at the smallest value."""
    v = np.sort(np.asarray(values, dtype=float))
    return np.concatenate([v[:1], v]), np.arange(len(v) + 1) / len(v)


def _median_text(values) -> str:
    """The median of the raw values as the legends print it (4 decimals, like the sweep summary)."""
    return f"{statistics.median(values):.4f}"


def _ok(rows: Iterable[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    return [r for r in rows if r.get("status") == "ok" and r.get("average_secrecy_rate_bps_hz") is not None]


def matched_gains(rows: Iterable[Mapping[str, Any]], *, scheme: str = "proposed",
                  baseline: str = "2d") -> dict[str, list[dict[str, Any]]]:
    """``{mode: [{"gain", "relative", "rate", "baseline_rate", "topology", "params"}, ...]}`` for every
    (study, mode, topology, K, J, method, grid point) that has both schemes finished ok."""
    groups: dict[tuple, dict[str, Mapping[str, Any]]] = defaultdict(dict)
    for r in _ok(rows):
        if r["scheme"] not in (scheme, baseline):
            continue
        key = (r.get("study"), r["mode"], r.get("topology"), r.get("receivers"), r.get("eavesdroppers"), r["method"],
               json.dumps(r.get("params") or {}, sort_keys=True))
        groups[key][r["scheme"]] = r
    out: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for key, pair in groups.items():
        if scheme in pair and baseline in pair:
            a = pair[scheme]["average_secrecy_rate_bps_hz"]
            b = pair[baseline]["average_secrecy_rate_bps_hz"]
            out[key[1]].append({"gain": a - b, "relative": (a - b) / b if b > 1e-12 else None, "rate": a,
                                "baseline_rate": b, "topology": key[2], "params": json.loads(key[6])})
    return dict(out)


def x_value(row: Mapping[str, Any], key: str) -> Any:
    """The value of a swept key for a row (grid params, K/J, or a scenario key read from the scenario)."""
    if key == "topology.receivers":
        return row.get("receivers")
    if key == "topology.eavesdroppers":
        return row.get("eavesdroppers")
    params = row.get("params") or {}
    if key in params:
        return params[key]
    section, _, name = key.partition(".")
    sc = json.loads(row["scenario_json"]) if row.get("scenario_json") else {}
    return sc.get(section, {}).get(name)


def _figure(n_panels: int):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, n_panels, figsize=(5.2 * n_panels, 3.9), squeeze=False, sharey=True)
    return plt, fig, list(axes[0])


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot_gain_cdf(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path | None:
    """CDF of the matched 3D-over-2D gain; None when no topology has both schemes."""
    gains = matched_gains(rows)
    if not gains:
        return None
    plt, fig, (ax,) = _figure(1)
    for i, (mode, items) in enumerate(sorted(gains.items(), key=lambda kv: _mode_order(gains).index(kv[0]))):
        raw = [float(x["gain"]) for x in items]
        g, y = _ecdf(raw)
        ax.step(g, y, where="post", color=MODE_COLOURS.get(mode, f"C{i}"),
                label=f"{mode} (n={len(raw)}, median {_median_text(raw)})")
    ax.axvline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("3D gain over 2D: R(proposed) - R(2d)  [bps/Hz]")
    ax.set_ylabel("empirical CDF")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return _save(plt, fig, Path(path))


def plot_rate_cdf(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path | None:
    ok = _ok(rows)
    if not ok:
        return None
    modes = _mode_order({r["mode"] for r in ok})
    plt, fig, axes = _figure(len(modes))
    for ax, mode in zip(axes, modes):
        schemes = [s for s in SCHEME_STYLE if any(r["scheme"] == s and r["mode"] == mode for r in ok)]
        schemes += sorted({r["scheme"] for r in ok if r["mode"] == mode} - set(schemes))
        for s in schemes:
            raw = [float(r["average_secrecy_rate_bps_hz"]) for r in ok if r["mode"] == mode and r["scheme"] == s]
            v, y = _ecdf(raw)  # the step points repeat the smallest value: never take statistics of them
            style = SCHEME_STYLE.get(s, {})
            ax.step(v, y, where="post", color=style.get("color"), ls=style.get("ls", "-"),
                    label=f"{s} (median {_median_text(raw)})")
        ax.set_title(f"{mode} eavesdroppers", fontsize=10)
        ax.set_xlabel("average secrecy rate [bps/Hz]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    axes[0].set_ylabel("empirical CDF")
    return _save(plt, fig, Path(path))


def plot_rate_vs(rows: Sequence[Mapping[str, Any]], key: str, path: str | Path, *, low: float = 10.0,
                 high: float = 90.0) -> Path | None:
    """Average secrecy rate vs ``key``: median and ``low``-``high`` percentile band per scheme."""
    ok = _ok(rows)
    pts = [(r, x_value(r, key)) for r in ok]
    pts = [(r, x) for r, x in pts if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)]
    if not pts:
        return None
    modes = _mode_order({r["mode"] for r, _ in pts})
    plt, fig, axes = _figure(len(modes))
    for ax, mode in zip(axes, modes):
        data: dict[str, dict[float, list[float]]] = defaultdict(lambda: defaultdict(list))
        for r, x in pts:
            if r["mode"] == mode:
                data[r["scheme"]][float(x)].append(r["average_secrecy_rate_bps_hz"])
        order = [s for s in SCHEME_STYLE if s in data] + sorted(set(data) - set(SCHEME_STYLE))
        for s in order:
            xs = sorted(data[s])
            vals = [np.asarray(data[s][x]) for x in xs]
            med = [np.median(v) for v in vals]
            lo = [np.percentile(v, low) for v in vals]
            hi = [np.percentile(v, high) for v in vals]
            style = SCHEME_STYLE.get(s, {})
            line, = ax.plot(xs, med, marker=style.get("marker", "o"), ms=3, color=style.get("color"),
                            ls=style.get("ls", "-"), label=s)
            ax.fill_between(xs, lo, hi, color=line.get_color(), alpha=0.15, lw=0)
        ax.set_title(f"{mode} eavesdroppers (median, {low:g}-{high:g}% band)", fontsize=10)
        ax.set_xlabel(axis_label(key))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("average secrecy rate [bps/Hz]")
    return _save(plt, fig, Path(path))


def _safe(key: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in key)


def plot_study(store: Any, out_dir: str | Path, *, study: str | None = None, keys: Sequence[str] | None = None,
               fmt: str = "png") -> list[Path]:
    """Write the study figures into ``out_dir``; returns the files written.

    ``keys`` defaults to the study's swept keys (recorded with the spec); each key must be a grid key,
    ``topology.receivers``/``topology.eavesdroppers``, or any dotted scenario key.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ScenarioError("--out", f"'{out_dir}' is a file; give a directory for the figures")
    out_dir.mkdir(parents=True, exist_ok=True)
    study = store.resolve_study(study)
    rows = list(store.rows(study))
    if not _ok(rows):
        raise ScenarioError(getattr(store, "key", "STORE"), f"'{store.path}' has no finished ok cases{f' in study {study!r}' if study else ''}"
                                       "; run or resume the sweep first")
    if keys is None:
        keys = []
        for s in store.studies():
            if study is None or s["name"] == study:
                keys += [k for k in s["spec"].get("swept_keys", []) if k not in keys]
    else:
        from ..scenario import _all_dotted_keys

        allowed = set(_all_dotted_keys()) | set(TOPOLOGY_KEYS)
        for k in keys:
            if k not in allowed:
                hint = did_you_mean(k, sorted(allowed)) or "use a swept key such as mission.duration_s"
                raise ScenarioError("--x", f"unknown key {k!r}; {hint}")
    files: list[Path] = []
    for name, fn in (("gain_cdf", plot_gain_cdf), ("rate_cdf", plot_rate_cdf)):
        p = fn(rows, out_dir / f"{name}.{fmt}")
        if p is not None:
            files.append(p)
    for k in keys:
        p = plot_rate_vs(rows, k, out_dir / f"rate_vs_{_safe(k)}.{fmt}")
        if p is not None:
            files.append(p)
    return files

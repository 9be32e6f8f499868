"""Every qualitative claim of the paper's Section V as a quantitative check on the reproduced data.

Each :class:`Check` quotes the paper's sentence, states the reading that is measured (with its
threshold: where the paper is vague -- "significantly", "similar", "large" -- the threshold is this
module's reading, named in the check), the measured value, and PASS, FAIL or N/A. Nothing is hidden: a
claim that fails is reported as FAIL with a one-line ``why`` (what was measured, by how much it misses);
a claim that cannot be measured on the scenario (e.g. no feasible duration short enough) is N/A with its
reason, never PASS. Where the paper names a duration (T = 41 s, 50 s) and the scenario measures another,
the claim says which one was measured.

Inputs are plain result dicts (``to_dict()`` of the solver results), so the checks can be tested with
hand-made data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..scenario import Scenario
from ..vocabulary import EAVESDROPPER_MODES, SCHEMES

__all__ = ["Check", "all_checks", "THRESHOLDS"]

MODES = EAVESDROPPER_MODES
ZERO, LOW, INTERIOR, HIGH = 0, 1, 2, 3  # region codes of static.altitude_region_map

#: the readings of the paper's vague words, and the other thresholds (all stated in the report)
THRESHOLDS = {
    "majority": 0.95,        # "should stay at the lowest altitude" etc.: share of the cells in question
    "significant": 0.10,     # "significantly outperform", "large performance gap": relative gain
    "similar": 0.02,         # "similar performance": relative difference
    "hover_speed": 0.05,     # a slot is hovering when its horizontal speed is below this fraction of V
    "hover_min_s": 2.0,      # "hover ... with longest duration": at least this long at one point
    "straight": 0.02,        # "fly straightly": largest deviation from the chord / chord length
    "arc": 0.03,             # "arc paths": largest deviation from the chord / chord length at least this
    "max_speed": 0.95,       # "at the maximum speed": mean horizontal speed / V at least this
    "reach_m": 5.0,          # "cannot exactly reach" the hovering point: closest approach above this
    "altitude_range_m": 10.0,  # "still can adjust its altitude": altitude range at least this
    "silent_w": 1e-9,        # transmit power at or below this is zero
    "small_t": 0.10,         # "when T is small": above the shortest feasible T by at most this share (at the
                             # shortest feasible T itself every path is the forced straight line)
}
TOL = 1e-6


@dataclass
class Check:
    """One qualitative claim of the paper, checked on the reproduced data."""

    id: str
    figure: str
    claim: str      # the paper's sentence (quoted, shortened with ... where long)
    reading: str    # what is measured and the threshold
    measured: str   # the measured values
    passed: bool
    topic: str = ""            # the claim in a few words (conclusions, lists)
    why: str = ""              # for a FAIL: what was measured and by how much it misses the reading
    na: str | None = None      # not measurable on this scenario: the reason (then passed is False)

    def __post_init__(self) -> None:
        if self.passed or self.na is not None:
            self.why = ""

    @property
    def verdict(self) -> str:
        return "N/A" if self.na is not None else "PASS" if self.passed else "FAIL"

    @property
    def detail(self) -> str:
        return self.measured

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "figure": self.figure, "claim": self.claim, "reading": self.reading,
                "measured": self.measured, "passed": self.passed, "verdict": self.verdict, "topic": self.topic,
                "why": self.why, "na": self.na}


def not_measurable(cid: str, figure: str, claim: str, topic: str, reason: str) -> Check:
    """An N/A check: the claim cannot be measured on this scenario, for ``reason``."""
    return Check(cid, figure, claim, "-", f"not measured: {reason}", False, topic=topic, na=reason)


def _thr(x: float) -> str:
    """A threshold share as the readings state it: ``"10 %"``."""
    return f"{100 * x:g} %"


def _short_of(value: float, threshold: float) -> str:
    """``"7.7 points short of the 10 % reading"`` for shares and relative gains."""
    return f"{100 * (threshold - value):.1f} points short of the {_thr(threshold)} reading"


def _at_duration(paper_t: str, measured: Sequence[float], why: str = "") -> str:
    """The note appended to a claim whose duration differs from the paper's example (``""`` if the same)."""
    text = ", ".join(f"{T:g}" for T in measured)
    if text in ("", paper_t):  # nothing measured (the check is N/A and says why), or the paper's durations
        return ""
    return f" [here measured at T = {text} s{': ' + why if why else ''}; the paper: T = {paper_t} s]"


# --------------------------------------------------------------------------- #
def _nearest(points: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Horizontal distance from each point (..., 2) to the nearest node (inf without nodes)."""
    nodes = np.asarray(nodes, dtype=float).reshape(-1, 2)
    points = np.asarray(points, dtype=float)
    if nodes.size == 0:
        return np.full(points.shape[:-1], np.inf)
    d = np.linalg.norm(points[..., None, :] - nodes, axis=-1)
    return d.min(axis=-1)


def _mean_to(point, nodes) -> float:
    nodes = np.asarray(nodes, dtype=float).reshape(-1, 2)
    if nodes.size == 0:
        return math.inf
    return float(np.mean(np.linalg.norm(nodes - np.asarray(point[:2], dtype=float), axis=1)))


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


# --------------------------------------------------------------------------- #
# Fig. 2: optimal altitude per horizontal location
# --------------------------------------------------------------------------- #
def _region_geometry(scenario: Scenario, region: dict[str, Any]):
    x = np.asarray(region["x_m"], dtype=float)
    y = np.asarray(region["y_m"], dtype=float)
    X, Y = np.meshgrid(x, y)
    pts = np.stack([X, Y], axis=-1)
    codes = np.asarray(region["region"], dtype=int)
    return codes, _nearest(pts, scenario.nodes.receivers), _nearest(pts, scenario.nodes.eavesdroppers)


def _fig2_checks(scenario: Scenario, region: dict[str, dict[str, Any]]) -> list[Check]:
    t = THRESHOLDS
    geo = {m: _region_geometry(scenario, region[m]) for m in MODES}
    checks = []

    ok, parts, miss = True, [], []
    for m in MODES:
        codes, d_gr, d_ev = geo[m]
        mask = (d_gr < d_ev) & (codes != ZERO)
        share = float(np.mean(codes[mask] == LOW)) if mask.any() else 0.0
        ok &= share >= t["majority"]
        parts.append(f"{m}: {_pct(share)} of {int(mask.sum())} cells")
        if share < t["majority"]:
            miss.append(f"{m}: {_pct(share)} of the cells nearer to a GR are at z_min, "
                        f"{_short_of(share, t['majority'])}")
    checks.append(Check(
        "2.1", "Fig. 2", "when the UAV is located closer to GRs than eavesdroppers, the UAV should stay at the "
        "lowest altitude (both figures)",
        f"share of the cells nearer to a GR than to any eavesdropper (and with a positive rate) whose optimal "
        f"altitude is z_min; PASS if >= {_pct(t['majority'])} in both modes", "; ".join(parts), ok,
        topic="z_min nearer to the GRs", why="; ".join(miss)))

    ok, parts, miss = True, [], []
    for m in MODES:
        codes, d_gr, d_ev = geo[m]
        high = codes == HIGH
        n = int(high.sum())
        if n == 0:
            ok = False
            parts.append(f"{m}: no cell at z_max")
            miss.append(f"{m}: no location has its optimum at z_max")
            continue
        share = float(np.mean(d_ev[high] < d_gr[high]))
        ok &= share >= t["majority"]
        parts.append(f"{m}: {n} cells, {_pct(share)} nearer to an eavesdropper, at {d_ev[high].min():.0f}-"
                     f"{d_ev[high].max():.0f} m from the nearest one")
        if share < t["majority"]:
            miss.append(f"{m}: {_pct(share)} of the z_max cells are nearer to an eavesdropper, "
                        f"{_short_of(share, t['majority'])}")
    checks.append(Check(
        "2.2", "Fig. 2", "when the UAV is located closer to eavesdroppers than GRs with medium distance, the UAV "
        "should be deployed at the highest altitude (both figures)",
        f"the z_max region is non-empty and >= {_pct(t['majority'])} of its cells are nearer to an eavesdropper "
        "than to any GR, in both modes ('medium distance' is not measured: the range of distances is reported)",
        "; ".join(parts), ok, topic="z_max nearer to the eavesdroppers", why="; ".join(miss)))

    counts = {m: int((geo[m][0] == INTERIOR).sum()) for m in MODES}
    total = {m: int(geo[m][0].size) for m in MODES}
    checks.append(Check(
        "2.3", "Fig. 2", "between the regions with lowest and highest altitudes, there exists a region where the UAV "
        "should stay at an altitude between the lowest and highest values",
        "number of cells with z_min < z* < z_max; PASS if > 0 in both modes",
        "; ".join(f"{m}: {counts[m]} of {total[m]} cells" for m in MODES), all(v > 0 for v in counts.values()),
        topic="an interior-altitude region between them",
        why="; ".join(f"{m}: none of the {total[m]} cells has z_min < z* < z_max" for m in MODES if counts[m] == 0)))

    codes, _, d_ev = geo["non-colluding"]
    rate = np.asarray(region["non-colluding"]["secrecy_rate_bps_hz"], dtype=float)
    zeros = int((codes == ZERO).sum())
    near = d_ev <= d_ev.min() + 1e-9
    checks.append(Check(
        "2.4", "Fig. 2a", "with the non-colluding eavesdroppers, the secrecy rate is always positive even when the "
        "UAV is located close to eavesdroppers",
        "zero-rate cells and the smallest rate on the non-colluding map; PASS if no zero-rate cell",
        f"{zeros} zero-rate cells; smallest rate {np.nanmin(rate):.4f} bps/Hz, {float(rate[near].min()):.4f} bps/Hz "
        "at the cell nearest to an eavesdropper", zeros == 0 and float(np.nanmin(rate)) > 0,
        topic="a positive rate everywhere (non-colluding)",
        why=f"{zeros} of {codes.size} cells of the non-colluding map have a zero secrecy rate"))

    codes, _, d_ev = geo["colluding"]
    zero = codes == ZERO
    n = int(zero.sum())
    checks.append(Check(
        "2.5", "Fig. 2b", "with the colluding eavesdroppers, there exists a region where the secrecy rate becomes "
        "zero due to the collaborative interception",
        "zero-rate cells on the colluding map; PASS if > 0",
        f"{n} zero-rate cells" + (f", all within {d_ev[zero].max():.0f} m of an eavesdropper" if n else ""), n > 0,
        topic="a zero-rate region (colluding)", why=f"none of the {codes.size} cells of the colluding map has a "
                                                    "zero secrecy rate"))
    return checks


# --------------------------------------------------------------------------- #
# Figs. 3-4: joint placement
# --------------------------------------------------------------------------- #
def _static_checks(scenario: Scenario, powers: Sequence[float], static: dict[str, list[dict[str, Any]]]) -> list[Check]:
    t = THRESHOLDS
    checks = []
    eves, grs = scenario.nodes.eavesdroppers, scenario.nodes.receivers
    zmin = scenario.uav.altitude_min_m
    p_ref = scenario.uav.max_power_dbm

    z = {m: [float(r["position_m"][2]) for r in static[m]] for m in MODES}
    bad = [f"{m} P={p:g}: z*={zz:.1f} m" for m in MODES for p, zz in zip(powers, z[m]) if abs(zz - zmin) > 1e-3]
    at_ref = ""
    if p_ref in powers:
        i = list(powers).index(p_ref)
        at_ref = f"; at P={p_ref:g} dBm z* = {z['non-colluding'][i]:.1f} / {z['colluding'][i]:.1f} m"
    highest = max(abs(zz - zmin) for m in MODES for zz in z[m])
    checks.append(Check(
        "3.1", "Fig. 3", "the optimal vertical locations are obtained as z* = z** = z_min under this setup",
        f"optimal altitude of the joint placement at every P of the sweep ({min(powers):g}..{max(powers):g} dBm); "
        "PASS if z* = z_min (within 1 mm) in both modes at every P",
        (", ".join(bad[:6]) + (f" (+{len(bad) - 6} more)" if len(bad) > 6 else "") if bad else
         f"z* = {zmin:g} m for all {2 * len(powers)} solves") + at_ref, not bad,
        topic="the optimum at z_min", why=f"{len(bad)} of {2 * len(powers)} optima are above z_min, by up to "
                                          f"{highest:.1f} m"))

    def farther(dist, name: str, cid: str, which: str) -> Check:
        nc = [dist(r["position_m"]) for r in static["non-colluding"]]
        co = [dist(r["position_m"]) for r in static["colluding"]]
        margin = [c - n for n, c in zip(nc, co)]
        bad = [f"P={p:g}: {n:.1f} vs {c:.1f} m" for p, n, c in zip(powers, nc, co) if c <= n + 1e-3]
        i = int(np.argmin(margin))
        return Check(
            cid, "Fig. 3", "under the same value of transmit power levels, the optimal horizontal location under "
            "colluding eavesdroppers is farther away from the eavesdroppers than that under non-colluding "
            f"eavesdroppers [{which}]",
            f"{name} of the colluding optimum minus that of the non-colluding optimum at every P; PASS if > 0 at every P",
            (f"fails at {len(bad)} of {len(powers)} powers: " + ", ".join(bad[:4]) + ("..." if len(bad) > 4 else "")
             if bad else f"holds at all {len(powers)} powers") +
            f"; smallest margin {margin[i]:+.1f} m at P={powers[i]:g} dBm", not bad,
            topic=f"the colluding optimum farther from the eavesdroppers, by {name}",
            why=f"the colluding optimum is not farther at {len(bad)} of {len(powers)} powers; at P = {powers[i]:g} dBm "
                f"it is {-margin[i]:.1f} m nearer")

    checks.append(farther(lambda q: float(_nearest(np.asarray(q[:2]), eves)), "distance to the nearest eavesdropper",
                          "3.2a", "reading a: nearest eavesdropper"))
    checks.append(farther(lambda q: _mean_to(q, eves), "mean distance to the eavesdroppers", "3.2b",
                          "reading b: mean distance to the eavesdroppers"))

    ok, parts, miss = True, [], []
    for m in MODES:
        for name, nodes in (("GR", grs), ("eavesdropper", eves)):
            d = [float(_nearest(np.asarray(r["position_m"][:2]), nodes)) for r in static[m]]
            mono = all(d[i + 1] >= d[i] - 1e-2 for i in range(len(d) - 1))
            ok &= mono and d[-1] > d[0] + 1.0
            parts.append(f"{m}, nearest {name}: {d[0]:.1f} -> {d[-1]:.1f} m{'' if mono else ' (not monotone)'}")
            if not (mono and d[-1] > d[0] + 1.0):
                drop = max(d[i] - d[i + 1] for i in range(len(d) - 1)) if len(d) > 1 else 0.0
                miss.append(f"{m}, nearest {name}: {d[0]:.1f} -> {d[-1]:.1f} m" +
                            (f", falling by up to {drop:.1f} m between two powers" if not mono else ", not farther"))
    checks.append(Check(
        "3.3", "Fig. 3", "as the transmit power increases, the optimal horizontal locations move farther away from "
        "both GRs and eavesdroppers",
        f"distance of the optimum to the nearest GR and to the nearest eavesdropper over P = {min(powers):g}.."
        f"{max(powers):g} dBm; PASS if non-decreasing (1 cm tolerance) and larger at the highest P, in both modes",
        "; ".join(parts), ok, topic="the optimum moves away from all nodes as P grows", why="; ".join(miss)))

    gains = []
    for m in MODES:
        for p, r in zip(powers, static[m]):
            b, v = r["benchmark_secrecy_rate_bps_hz"], r["secrecy_rate_bps_hz"]
            gains.append(((v - b) / b if b > 0 else (math.inf if v > 0 else 0.0), m, p))
    g, m, p = min(gains)
    at_ref = ""
    if p_ref in powers:
        i = list(powers).index(p_ref)
        at_ref = "; at P=%g dBm %s" % (p_ref, " / ".join(
            _pct((static[mm][i]["secrecy_rate_bps_hz"] - static[mm][i]["benchmark_secrecy_rate_bps_hz"])
                 / static[mm][i]["benchmark_secrecy_rate_bps_hz"]) for mm in MODES))
    checks.append(Check(
        "4.1", "Fig. 4", "under both non-colluding and colluding eavesdroppers, our proposed designs significantly "
        "outperform the benchmark schemes",
        f"relative gain of the optimal placement over the SNR-maximising placement; reading of 'significantly': "
        f">= {_pct(t['significant'])} at every P in both modes",
        f"smallest gain {_pct(g)} ({m}, P={p:g} dBm); largest {_pct(max(gains)[0])}{at_ref}", g >= t["significant"],
        topic="the optimal placement significantly above the SNR benchmark",
        why=f"the smallest gain is {_pct(g)} ({m}, P = {p:g} dBm), {_short_of(g, t['significant'])} of "
            "'significantly'"))

    diff = [(a["secrecy_rate_bps_hz"] - b["secrecy_rate_bps_hz"], p)
            for p, a, b in zip(powers, static["non-colluding"], static["colluding"])]
    d, p = min(diff)
    checks.append(Check(
        "4.2", "Fig. 4", "the achieved secrecy rate under non-colluding eavesdroppers is always larger than that under "
        "colluding eavesdroppers",
        "non-colluding minus colluding optimal secrecy rate at every P; PASS if > 0 at every P",
        f"smallest difference {d:+.4f} bps/Hz (P={p:g} dBm)", d > TOL,
        topic="non-colluding above colluding", why=f"at P = {p:g} dBm the non-colluding rate is {-d:.4f} bps/Hz "
                                                   "below the colluding one"))
    return checks


# --------------------------------------------------------------------------- #
# Figs. 5-8: trajectories, altitude and power
# --------------------------------------------------------------------------- #
@dataclass
class _Path:
    points: np.ndarray  # (N+2, 2) horizontal, start and end included
    z: np.ndarray       # (N,) altitude of the slots
    power: np.ndarray   # (N,)
    steps: np.ndarray   # (N+1,) horizontal step lengths
    slot: float
    hover_slots: int    # longest run of hovering steps
    hover_end: int      # index into points where the longest hover ends (-1: none)
    hover_point: np.ndarray | None


def _path(res: dict[str, Any], v_max: float) -> _Path:
    traj = np.asarray(res["trajectory_m"], dtype=float)
    pts = np.vstack([np.asarray(res["start_m"], dtype=float)[:2], traj[:, :2], np.asarray(res["end_m"], dtype=float)[:2]])
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    slot = float(res["slot_s"])
    still = steps <= THRESHOLDS["hover_speed"] * v_max * slot
    best, best_end, run = 0, -1, 0
    for i, s in enumerate(still):
        run = run + 1 if s else 0
        if run > best:
            best, best_end = run, i + 1  # points[i + 1] is where this hovering step ends
    hover_point = pts[best_end - best:best_end + 1].mean(axis=0) if best else None
    return _Path(pts, traj[:, 2], np.asarray(res["power_w"], dtype=float), steps, slot, best, best_end, hover_point)


def _chord_deviation(pts: np.ndarray) -> tuple[float, float]:
    """(largest distance of ``pts`` from the segment first->last, segment length)."""
    a, b = pts[0], pts[-1]
    ab = b - a
    length = float(np.linalg.norm(ab))
    if length == 0:
        return float(np.max(np.linalg.norm(pts - a, axis=1))), 0.0
    s = np.clip((pts - a) @ ab / length ** 2, 0.0, 1.0)
    return float(np.max(np.linalg.norm(pts - (a + s[:, None] * ab), axis=1))), length


def _trajectory_checks(scenario: Scenario, trajectories: dict[str, dict[float, dict[str, Any]]],
                       static_ref: dict[str, dict[str, Any] | None]) -> list[Check]:
    """Claims 5.1-8.1 (Figs. 5-8) from the plans of both modes at every duration."""
    v = scenario.mission.max_speed_mps
    eves, grs = scenario.nodes.eavesdroppers, scenario.nodes.receivers
    paths = {m: {T: _path(r, v) for T, r in trajectories[m].items()} for m in MODES}
    durations = sorted(trajectories[MODES[0]])
    return (_hover_checks(paths, durations, static_ref) + _final_leg_checks(paths, durations, v, eves)
            + _short_mission_checks(paths, durations, v) + _altitude_power_checks(paths, durations, eves, grs)
            + _short_altitude_checks(paths, durations, v) + _silence_checks(paths, durations, eves))


def _hover_checks(paths: dict[str, dict[float, Any]], durations: list[float],
                  static_ref: dict[str, dict[str, Any] | None]) -> list[Check]:
    """Claim 5.1: a long hover at the longest duration."""
    t = THRESHOLDS
    t_long = durations[-1]
    claim = ("When T is large (e.g., T = 50 s), the UAV is observed to hover at an optimized point with longest "
             "duration" + _at_duration("50", [t_long]))
    if len(durations) < 2:
        return [not_measurable("5.1", "Figs. 5-6", claim, "a long hover when T is large",
                               f"the only duration measured is the scenario's shortest feasible one, T = {t_long:g} s, "
                               "where the path is forced: there is no large T")]
    ok, parts, miss = True, [], []
    for m in MODES:
        p = paths[m][t_long]
        hover_s = p.hover_slots * p.slot
        ok &= hover_s >= t["hover_min_s"]
        if hover_s < t["hover_min_s"]:
            miss.append(f"{m}: the longest stay is {hover_s:.1f} s, {t['hover_min_s'] - hover_s:.1f} s short of "
                        f"the {t['hover_min_s']:g} s reading")
        extra = ""
        if p.hover_point is not None and static_ref.get(m):
            extra = (f", {np.linalg.norm(p.hover_point - np.asarray(static_ref[m]['position_m'][:2])):.0f} m from "
                     "the quasi-stationary optimum")
        parts.append(f"{m}: {hover_s:.1f} s" + (f" at ({p.hover_point[0]:.0f}, {p.hover_point[1]:.0f}) m{extra}"
                                               if p.hover_point is not None else ""))
    return [Check(
        "5.1", "Figs. 5-6", claim,
        f"T = {t_long:g} s: longest stay at one point (consecutive slots with horizontal speed < "
        f"{t['hover_speed']:g} V); PASS if >= {t['hover_min_s']:g} s in both modes", "; ".join(parts), ok,
        topic="a long hover when T is large", why="; ".join(miss))]


def _final_leg_checks(paths: dict[str, dict[float, Any]], durations: list[float],
                      v: float, eves: np.ndarray) -> list[Check]:
    """Claims 5.2 and 6.1: the leg from the hover to the final location (straight vs arc)."""
    t = THRESHOLDS
    checks = []
    t_long = durations[-1]
    note = _at_duration("50", [t_long])

    def final_leg(m: str):
        p = paths[m][t_long]
        if p.hover_end < 0:
            return None
        leg = p.points[p.hover_end:]
        dev, length = _chord_deviation(leg)
        speed = float(np.mean(p.steps[p.hover_end:]) / (v * p.slot))
        chord = leg[0] + np.linspace(0, 1, 400)[:, None] * (leg[-1] - leg[0])
        return dev, length, speed, float(_nearest(leg, eves).min()), float(_nearest(chord, eves).min())

    def no_hover(mode: str) -> str:
        return (f"the {mode} plan at T = {t_long:g} s does not hover (see claim 5.1), so it has no leg from a hovering "
                "location")

    claim = ("under non-colluding eavesdroppers, the UAV is observed to fly straightly at the maximum speed from the "
             "hovering location to the final location" + note)
    topic = "a straight final leg at full speed (non-colluding)"
    leg = final_leg("non-colluding")
    nc_rel = leg[0] / leg[1] if leg is not None and leg[1] > 0 else 0.0
    if leg is None:
        checks.append(not_measurable("5.2", "Fig. 5", claim, topic, no_hover("non-colluding")))
    else:
        dev, length, speed, _, _ = leg
        rel = dev / length if length > 0 else 0.0
        miss = []
        if rel > t["straight"]:
            miss.append(f"the leg deviates {_pct(rel)} of its length from the straight line, "
                        f"{100 * (rel - t['straight']):.1f} points above the {_thr(t['straight'])} reading of "
                        "'straightly'")
        if speed < t["max_speed"]:
            miss.append(f"its mean speed is {speed:.3f} V, below {t['max_speed']:g} V")
        checks.append(Check(
            "5.2", "Fig. 5", claim,
            f"T = {t_long:g} s, leg from the end of the hover to the final location: largest deviation from the "
            f"straight line / its length <= {_pct(t['straight'])} and mean speed >= {t['max_speed']:g} V",
            f"deviation {dev:.1f} m over {length:.0f} m ({_pct(rel)}), mean speed {speed:.3f} V",
            rel <= t["straight"] and speed >= t["max_speed"], topic=topic, why="; ".join(miss)))

    claim = ("under colluding eavesdroppers, the UAV is observed to fly to the final location following arc paths "
             "that are away from the eavesdroppers" + note)
    topic = "an arc away from the eavesdroppers (colluding)"
    leg = final_leg("colluding")
    if leg is None:
        checks.append(not_measurable("6.1", "Fig. 6", claim, topic, no_hover("colluding")))
    else:
        dev, length, speed, d_path, d_chord = leg
        rel = dev / length if length > 0 else 0.0
        miss = []
        if rel < t["arc"]:
            miss.append(f"the leg deviates only {_pct(rel)} from the straight line, "
                        f"{100 * (t['arc'] - rel):.1f} points short of the {_thr(t['arc'])} reading of 'arc'")
        if rel <= nc_rel:
            miss.append(f"no more than the non-colluding leg ({_pct(nc_rel)})")
        if d_path <= d_chord + 1e-6:
            miss.append(f"it passes {d_path:.1f} m from an eavesdropper, not farther than the straight line "
                        f"({d_chord:.1f} m)")
        checks.append(Check(
            "6.1", "Fig. 6", claim,
            f"T = {t_long:g} s, leg from the end of the hover to the final location: largest deviation from the "
            f"straight line / its length >= {_pct(t['arc'])} and larger than the non-colluding leg's, and the path "
            "passes farther from the nearest eavesdropper than the straight line",
            f"deviation {dev:.1f} m over {length:.0f} m ({_pct(rel)}; non-colluding {_pct(nc_rel)}); "
            f"closest approach to an eavesdropper {d_path:.1f} m (straight line: {d_chord:.1f} m)",
            rel >= t["arc"] and rel > nc_rel and d_path > d_chord + 1e-6, topic=topic, why="; ".join(miss)))
    return checks


def _short_mission_checks(paths: dict[str, dict[float, Any]], durations: list[float],
                          v: float) -> list[Check]:
    """Claim 5.3: short missions fly at full speed towards the hover point without reaching it."""
    t = THRESHOLDS
    t_long, short = durations[-1], durations[:-1]
    claim = ("When T is small (e.g., T = 41 s and T = 42 s), the UAV is observed to fly at the maximum speed towards "
             "the hovering location as close as possible, but they cannot exactly reach there" +
             _at_duration("41, 42", short))
    topic = "short missions at full speed towards the hover point"
    if not short:
        return [not_measurable("5.3", "Figs. 5-6", claim, topic,
                               f"no feasible duration is shorter than the T = {t_long:g} s of the hovering mission "
                               f"(the scenario's shortest feasible duration is {durations[0]:g} s)")]
    if any(paths[m][t_long].hover_point is None for m in MODES):
        return [not_measurable("5.3", "Figs. 5-6", claim, topic, f"a T = {t_long:g} s plan does not hover (claim 5.1), "
                                                                 "so there is no hovering location to fly towards")]
    ok, parts, miss = True, [], []
    for m in MODES:
        ref = paths[m][t_long].hover_point
        closest = []
        for T in short:
            p = paths[m][T]
            speed = float(np.mean(p.steps) / (v * p.slot))
            d = float(np.min(np.linalg.norm(p.points - ref, axis=1)))
            closest.append(d)
            hover_s = p.hover_slots * p.slot
            ok &= speed >= t["max_speed"] and hover_s < t["hover_min_s"] and d > t["reach_m"]
            parts.append(f"{m} T={T:g}: mean speed {speed:.3f} V, closest {d:.1f} m")
            if speed < t["max_speed"]:
                miss.append(f"{m} T={T:g}: mean speed {speed:.3f} V, below {t['max_speed']:g} V")
            if hover_s >= t["hover_min_s"]:
                miss.append(f"{m} T={T:g}: hovers {hover_s:.1f} s")
            if not d > t["reach_m"]:
                miss.append(f"{m} T={T:g}: comes within {d:.1f} m of the hover point (reading: > {t['reach_m']:g} m)")
        if not all(b <= a + 1e-6 for a, b in zip(closest, closest[1:])):
            ok = False
            miss.append(f"{m}: a longer mission ends farther from the hover point")
    return [Check(
        "5.3", "Figs. 5-6", claim,
        f"T = {', '.join(f'{T:g}' for T in short)} s: mean horizontal speed >= {t['max_speed']:g} V, no hover, "
        f"closest approach to the T = {t_long:g} s hover point > {t['reach_m']:g} m and not farther for larger T",
        "; ".join(parts), ok, topic=topic, why="; ".join(miss))]


def _altitude_power_checks(paths: dict[str, dict[float, Any]], durations: list[float],
                           eves: np.ndarray, grs: np.ndarray) -> list[Check]:
    """Claims 7.1 and 7.2: higher and quieter near the eavesdroppers."""
    ok_z, ok_p, parts_z, parts_p, miss_z, miss_p, unsplit = True, True, [], [], [], [], []
    for m in MODES:
        for T in durations:
            p = paths[m][T]
            slots = p.points[1:-1]
            near_ev = _nearest(slots, eves) < _nearest(slots, grs)
            if near_ev.all() or not near_ev.any():
                unsplit.append(f"{m} T={T:g}")
                continue
            z_ev, z_gr = float(p.z[near_ev].mean()), float(p.z[~near_ev].mean())
            p_ev, p_gr = float(p.power[near_ev].mean()), float(p.power[~near_ev].mean())
            ok_z &= z_ev > z_gr
            ok_p &= p_ev < p_gr
            parts_z.append(f"{m} T={T:g}: {z_gr:.1f} vs {z_ev:.1f} m")
            parts_p.append(f"{m} T={T:g}: {p_gr:.3f} vs {p_ev:.3f} W")
            if not z_ev > z_gr:
                miss_z.append(f"{m} T={T:g}: {z_gr - z_ev:.1f} m lower near the eavesdroppers")
            if not p_ev < p_gr:
                miss_p.append(f"{m} T={T:g}: {p_ev - p_gr:.3f} W more near the eavesdroppers")
    skipped = f" (not measured at {', '.join(unsplit)}: every slot is nearer to one kind of node)" if unsplit else ""
    claim_z = ("when the UAV is closer to the GRs than the eavesdroppers, it drops its altitude ...; by contrast, when "
               "UAV is closer to the eavesdroppers than the GRs, it lifts its altitude")
    claim_p = "when UAV is closer to the eavesdroppers than the GRs, it ... decreases the transmit power"
    if not parts_z:
        reason = "no plan has slots both nearer to a GR and nearer to an eavesdropper"
        return [not_measurable("7.1", "Figs. 7-8", claim_z, "higher near the eavesdroppers", reason),
                not_measurable("7.2", "Figs. 7-8", claim_p, "quieter near the eavesdroppers", reason)]
    return [
        Check("7.1", "Figs. 7-8", claim_z,
              "mean altitude over the slots nearer to a GR vs over the slots nearer to an eavesdropper (horizontal "
              "distance); PASS if the latter is higher for every T in both modes", "; ".join(parts_z) + skipped, ok_z,
              topic="higher near the eavesdroppers", why="; ".join(miss_z)),
        Check("7.2", "Figs. 7-8", claim_p,
              "mean power over the slots nearer to a GR vs over the slots nearer to an eavesdropper; PASS if the "
              "latter is lower for every T in both modes", "; ".join(parts_p) + skipped, ok_p,
              topic="quieter near the eavesdroppers", why="; ".join(miss_p))]


def _short_altitude_checks(paths: dict[str, dict[float, Any]], durations: list[float],
                           v: float) -> list[Check]:
    """Claim 7.3: the shortest mission still adjusts its altitude."""
    t = THRESHOLDS
    t_short = durations[0]
    ok, parts, miss = True, [], []
    for m in MODES:
        p = paths[m][t_short]
        speed = float(np.mean(p.steps) / (v * p.slot))
        rng = float(p.z.max() - p.z.min())
        ok &= speed >= t["max_speed"] and rng >= t["altitude_range_m"]
        parts.append(f"{m}: mean speed {speed:.3f} V, altitude {p.z.min():.1f}..{p.z.max():.1f} m")
        if speed < t["max_speed"]:
            miss.append(f"{m}: mean speed {speed:.3f} V, below {t['max_speed']:g} V")
        if rng < t["altitude_range_m"]:
            miss.append(f"{m}: the altitude varies by {rng:.1f} m, {t['altitude_range_m'] - rng:.1f} m short of the "
                        f"{t['altitude_range_m']:g} m reading")
    return [Check(
        "7.3", "Figs. 7-8", "when the mission duration is short with T = 41 s, ... there is no additional time for the "
        "UAV to adjust its horizontal trajectory, but it still can adjust its altitude" +
        _at_duration("41", [t_short], "the shortest duration of this scenario's trajectory figures"),
        f"T = {t_short:g} s: mean horizontal speed >= {t['max_speed']:g} V and altitude range >= "
        f"{t['altitude_range_m']:g} m in both modes", "; ".join(parts), ok,
        topic="a short mission still adjusts its altitude", why="; ".join(miss))]


def _silence_checks(paths: dict[str, dict[float, Any]], durations: list[float],
                    eves: np.ndarray) -> list[Check]:
    """Claims 7.4 and 8.1: positive power (non-colluding), silent slots near the eavesdroppers (colluding)."""
    t = THRESHOLDS
    checks = []
    pmin = {T: float(paths["non-colluding"][T].power.min()) for T in durations}
    silent_nc = {T: int((paths["non-colluding"][T].power <= t["silent_w"]).sum()) for T in durations}
    checks.append(Check(
        "7.4", "Fig. 7", "under non-colluding eavesdroppers, the UAV always has positive transmit power (thus positive "
        "secrecy rate) during its flight",
        f"smallest slot power of the non-colluding plans; PASS if > {t['silent_w']:g} W for every T",
        ", ".join(f"T={T:g}: {v:.3g} W" for T, v in pmin.items()), all(v > t["silent_w"] for v in pmin.values()),
        topic="always transmitting (non-colluding)",
        why="; ".join(f"T={T:g}: {n} silent slot(s)" for T, n in silent_nc.items() if n)))

    ok, parts, miss = True, [], []
    for T in durations:
        p = paths["colluding"][T]
        silent = p.power <= t["silent_w"]
        d = _nearest(p.points[1:-1], eves)
        if not silent.any():
            ok = False
            parts.append(f"T={T:g}: no silent slot")
            miss.append(f"T={T:g}: no silent slot")
            continue
        d_sil = float(d[silent].mean())
        d_on = float(d[~silent].mean()) if (~silent).any() else math.inf
        ok &= d_sil < d_on
        parts.append(f"T={T:g}: {int(silent.sum())} silent slots at {d_sil:.0f} m (others {d_on:.0f} m)")
        if not d_sil < d_on:
            miss.append(f"T={T:g}: the silent slots are {d_sil - d_on:.0f} m farther from the eavesdroppers")
    checks.append(Check(
        "8.1", "Fig. 8", "under colluding eavesdroppers, the UAV sets its transmit power to be zero ... at certain "
        "points during its flight, especially when the UAV flies close to the eavesdroppers",
        "silent slots (power <= 1e-9 W) of the colluding plans and their mean distance to the nearest eavesdropper; "
        "PASS if every T has silent slots and they are nearer to the eavesdroppers than the other slots",
        "; ".join(parts), ok, topic="silent near the eavesdroppers (colluding)", why="; ".join(miss)))
    return checks


# --------------------------------------------------------------------------- #
# Figs. 9-10: average secrecy rate vs T
# --------------------------------------------------------------------------- #
def _rate_checks(durations: Sequence[float], rates: dict[str, dict[str, dict[float, float]]]) -> list[Check]:
    """Claims 9.1-9.5; ``durations`` start at the shortest feasible one (where every path is forced)."""
    t = THRESHOLDS
    checks = []
    t0, t1 = durations[0], durations[-1]

    claim = ("as T increases, the secrecy rates achieved by all the four schemes increase under both non-colluding "
             "and colluding eavesdroppers")
    if len(durations) < 2:
        checks.append(not_measurable("9.1", "Figs. 9-10", claim, "every rate grows with T",
                                     f"only one duration (T = {t0:g} s) is feasible in the plan's range"))
    else:
        bad = []
        for m in MODES:
            for s in SCHEMES:
                series = [rates[m][s][T] for T in durations]
                if any(series[i + 1] < series[i] - TOL for i in range(len(series) - 1)) or series[-1] <= series[0]:
                    bad.append(f"{m} {s}: " + ", ".join(f"{x:.4f}" for x in series))
        checks.append(Check(
            "9.1", "Figs. 9-10", claim,
            f"every scheme's rate over T = {t0:g}..{t1:g} s; PASS if non-decreasing (1e-6) and higher at the end",
            "; ".join(bad) if bad else f"holds for all 4 schemes in both modes ({len(durations)} durations)", not bad,
            topic="every rate grows with T",
            why=f"{len(bad)} of {len(MODES) * len(SCHEMES)} series fall somewhere or do not end higher: "
                + "; ".join(b.split(':')[0] for b in bad)))

    def rel(m: str, T: float) -> float:
        return abs(rates[m]["2d"][T] - rates[m]["fhf-adaptive"][T]) / rates[m]["fhf-adaptive"][T]

    small = [T for T in durations if t0 < T <= t0 * (1 + t["small_t"]) + 1e-9]
    claim = ("When T is small (e.g. T = 40 s), the 2D trajectory design with adaptive power allocation is observed "
             "to have a similar performance as the fly-hover-fly trajectory with adaptive power allocation" +
             _at_duration("40", small or [t0]))
    forced = ("; at the shortest feasible T = %g s, where every path is the forced straight line, the difference is "
              "%s (meaningless there)" % (t0, " / ".join(_pct(rel(m, t0)) for m in MODES)))
    if not small:
        checks.append(not_measurable(
            "9.2", "Figs. 9-10", claim, "2D similar to fly-hover-fly when T is small",
            f"no duration of the plan is small but above the shortest feasible one (in ({t0:g}, "
            f"{t0 * (1 + t['small_t']):.4g}] s){forced}"))
    else:
        worst = {m: max(small, key=lambda T: rel(m, T)) for m in MODES}
        ok = all(rel(m, worst[m]) <= t["similar"] for m in MODES)
        parts = [f"{m}: " + ", ".join(f"{_pct(rel(m, T))} at T={T:g} s" for T in small) for m in MODES]
        checks.append(Check(
            "9.2", "Figs. 9-10", claim,
            f"|2D - FHF adaptive| / FHF adaptive at the small T = {', '.join(f'{T:g}' for T in small)} s (above the "
            f"shortest feasible {t0:g} s by at most {_pct(t['small_t'])}); reading of 'similar': <= "
            f"{_pct(t['similar'])} in both modes", "; ".join(parts) + forced, ok,
            topic="2D similar to fly-hover-fly when T is small",
            why="; ".join(f"{m}: {_pct(rel(m, worst[m]))} at T = {worst[m]:g} s, "
                          f"{100 * (rel(m, worst[m]) - t['similar']):.1f} points above the {_thr(t['similar'])} "
                          "reading of 'similar'" for m in MODES if rel(m, worst[m]) > t["similar"])))

    ok, parts, miss = True, [], []
    for m in MODES:
        r = rates[m]
        gain = min(r["proposed"][t1], r["2d"][t1]) / max(r["fhf-adaptive"][t1], r["fhf-constant"][t1]) - 1
        ok &= gain >= t["significant"]
        parts.append(f"{m}: {_pct(gain)} (3D {r['proposed'][t1]:.4f}, 2D {r['2d'][t1]:.4f}, FHF "
                     f"{r['fhf-adaptive'][t1]:.4f} / {r['fhf-constant'][t1]:.4f})")
        if gain < t["significant"]:
            miss.append(f"{m}: {_pct(gain)} at T = {t1:g} s, {_short_of(gain, t['significant'])} of 'significantly'")
    checks.append(Check(
        "9.3", "Figs. 9-10", "When T becomes large, the two schemes of 3D and 2D trajectory design with adaptive power "
        "allocation are observed to significantly outperform the other two benchmark schemes with fly-hover-fly "
        "trajectory",
        f"at T = {t1:g} s, min(3D, 2D) / max(FHF adaptive, FHF constant) - 1; reading of 'significantly': "
        f">= {_pct(t['significant'])} in both modes", "; ".join(parts), ok,
        topic="3D and 2D significantly above fly-hover-fly when T is large", why="; ".join(miss)))

    ok, parts, miss = True, [], []
    for m in MODES:
        g = [rates[m]["proposed"][T] / rates[m]["2d"][T] - 1 for T in durations]
        ok &= g[-1] >= t["significant"]
        parts.append(f"{m}: {_pct(g[-1])} at T={t1:g} s (range {_pct(min(g))}..{_pct(max(g))} over T)")
        if g[-1] < t["significant"]:
            miss.append(f"{m}: {_pct(g[-1])} at T = {t1:g} s, {_short_of(g[-1], t['significant'])} of 'large'")
    checks.append(Check(
        "9.4", "Figs. 9-10", "there is a large performance gap between the proposed 3D trajectory design with adaptive "
        "power allocation versus the 2D trajectory design with adaptive power allocation",
        f"3D / 2D - 1 at T = {t1:g} s; reading of 'large': >= {_pct(t['significant'])} in both modes",
        "; ".join(parts), ok, topic="a large 3D-2D gap", why="; ".join(miss)))

    bad = []
    for m in MODES:
        for T in durations:
            vals = [rates[m][s][T] for s in SCHEMES]
            if any(vals[i] < vals[i + 1] - TOL for i in range(len(vals) - 1)):
                bad.append(f"{m} T={T:g}: " + " / ".join(f"{x:.4f}" for x in vals))
    checks.append(Check(
        "9.5", "Figs. 9-10", "ranking of the schemes: proposed 3D >= 2D >= fly-hover-fly adaptive >= fly-hover-fly "
        "constant (the figures' order; the text states 3D > 2D > fly-hover-fly)",
        "order of the four rates at every T (1e-6 tolerance)",
        "; ".join(bad) if bad else f"ordered at all {len(MODES) * len(durations)} (mode, T) pairs", not bad,
        topic="the ranking 3D >= 2D >= fly-hover-fly",
        why=f"the order is broken at {len(bad)} of {len(MODES) * len(durations)} (mode, T) pairs: "
            + "; ".join(bad[:3]) + ("..." if len(bad) > 3 else "")))
    return checks


def all_checks(scenario: Scenario, powers: Sequence[float], durations: Sequence[float], static: dict, region: dict,
               rates: dict, trajectories: dict) -> list[Check]:
    """Every claim of Section V, in the paper's order (Figs. 2-10)."""
    p_ref = scenario.mission.average_power_dbm if scenario.mission is not None else scenario.uav.max_power_dbm
    static_ref = {m: (static[m][list(powers).index(p_ref)] if p_ref in powers else None) for m in MODES}
    return (_fig2_checks(scenario, region) + _static_checks(scenario, powers, static)
            + _trajectory_checks(scenario, trajectories, static_ref) + _rate_checks(durations, rates))

#!/usr/bin/env python
"""Global-search start vs fly-hover-fly start: writes docs/global_search.md.

For the preset at the Figs. 9-10 durations (both modes) and 50 random topologies with clustered GRs,
runs the proposed AO from the fly-hover-fly start and from the global DP start
(:func:`uav_secrecy.global_init.global_initial_trajectory`), computes the certified upper bound
(:func:`uav_secrecy.bounds.upper_bound`, both plans as incumbents) and tabulates the rates and gaps.
``best`` = the better of the two plans (never worse than fhf by construction).

Usage:  python scripts/init_study.py [--random 50] [--jobs 2] [--bound-time 30] [--out docs/global_search.md]
Results are cached in .init_study_cache.json (delete it to recompute).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DURATIONS = (40.5, 41.0, 42.0, 45.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0)
MODES = ("non-colluding", "colluding")


def random_case(seed: int):
    """Random topology: 2-6 GRs in 1-3 clusters, 1-3 eavesdroppers, a 500-800 m mission."""
    from uav_secrecy import load_scenario
    from uav_secrecy.initial import shortest_feasible_duration

    rng = np.random.default_rng(seed)
    base = load_scenario("paper")
    n_cl = int(rng.integers(1, 4))
    centres = rng.uniform(-300, 300, (n_cl, 2))
    k = int(rng.integers(max(2, n_cl), 7))
    rec = centres[rng.integers(0, n_cl, k)] + rng.normal(0, 60, (k, 2))
    j = int(rng.integers(1, 4))
    eve = rng.uniform(-350, 350, (j, 2))
    ang = rng.uniform(0, 2 * np.pi)
    dist = rng.uniform(500, 800)
    mid = rng.uniform(-100, 100, 2)
    s = mid - 0.5 * dist * np.array([np.cos(ang), np.sin(ang)])
    e = mid + 0.5 * dist * np.array([np.cos(ang), np.sin(ang)])
    mode = MODES[seed % 2]
    sc = base.with_overrides({
        "nodes.receivers": rec.round(2).tolist(), "nodes.eavesdroppers": eve.round(2).tolist(),
        "nodes.eavesdropper_mode": mode,
        "mission.start_m": [*s.round(2).tolist(), 200.0], "mission.end_m": [*e.round(2).tolist(), 200.0],
    })
    t_min = shortest_feasible_duration(sc)
    T = float(t_min + 0.5 * rng.integers(2, 40))
    return sc.with_overrides({"mission.duration_s": T}), mode, T


def case_scenario(key: str):
    """(scenario, mode, T, label) of a case key."""
    from uav_secrecy import load_scenario

    kind, a, b = key.split("|")
    if kind == "preset":
        mode, T = a, float(b)
        sc = load_scenario("paper").with_overrides({"mission.duration_s": T, "nodes.eavesdropper_mode": mode})
        return sc, mode, T, f"preset T={T:g}"
    sc, mode, T = random_case(int(a))
    return sc, mode, T, f"random #{a} (K={sc.nodes.num_receivers}, J={sc.nodes.num_eavesdroppers})"


def multistart(key: str, starts: int = 40) -> dict:
    """AO from ``starts`` fly-hover-fly trajectories with random hover points (uniform over the GRs'
    bounding box) and, for half of them, a random lowering of the altitude profile: an independent check
    of whether a better plan than the fhf / global ones exists."""
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    import uav_secrecy.initial as initial
    from uav_secrecy.mobile import solve_mobile
    from uav_secrecy.trajectory import LENGTH_UNIT_M, TrajectoryProblem

    sc, _, _, _ = case_scenario(key)
    pr = TrajectoryProblem.from_scenario(sc)
    rng = np.random.default_rng(sum(map(ord, key)))   # deterministic per case
    lo, hi = pr.receivers.min(axis=0), pr.receivers.max(axis=0)
    n = pr.num_slots
    ramp = np.minimum(np.arange(1, n + 1), n - np.arange(n)) * pr.max_descent * 0.5
    best, done = -np.inf, 0
    for _ in range(starts):
        h = rng.uniform(lo, hi)
        x = initial.fly_hover_fly(pr, hover=h)
        if rng.random() < 0.5:
            x[:, 2] = np.clip(x[:, 2] - rng.uniform(0, 1) * ramp, pr.z_min, pr.z_max)
            x = initial.restore_feasibility(pr, x)
        if not pr.is_feasible(x):
            continue
        best = max(best, solve_mobile(sc, "proposed", init=x * LENGTH_UNIT_M).average_secrecy_rate_bps_hz)
        done += 1
    return {"multistart_best": float(best), "multistart_n": done}


def run_case(key: str):
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    from uav_secrecy.bounds import plan_rate, relative_gap, upper_bound
    from uav_secrecy.global_init import global_initial_trajectory
    from uav_secrecy.mobile import solve_mobile
    from uav_secrecy.trajectory import LENGTH_UNIT_M, TrajectoryProblem

    sc, mode, T, label = case_scenario(key)
    t0 = time.perf_counter()
    fhf = solve_mobile(sc, "proposed", init="fhf")
    t1 = time.perf_counter()
    pr = TrajectoryProblem.from_scenario(sc)
    x0 = global_initial_trajectory(pr, time_limit_s=6.0)
    init_rate = plan_rate(pr, x0)[0]
    glob = solve_mobile(sc, "proposed", init=x0 * LENGTH_UNIT_M)
    t2 = time.perf_counter()
    ub = upper_bound(sc, tolerance=0.01, time_limit_s=float(os.environ.get("INIT_STUDY_BOUND_TIME", "30")), polish=None,
                     plans=[fhf.trajectory_m, glob.trajectory_m])
    t3 = time.perf_counter()
    r_f, r_g = fhf.average_secrecy_rate_bps_hz, glob.average_secrecy_rate_bps_hz
    U = first = ub.upper_bound_bps_hz
    refine = float(os.environ.get("INIT_STUDY_REFINE_TIME", "0"))
    refined = None
    levels = [[lv["cell_m"], lv["cell_height_m"], lv["bound_bps_hz"]] for lv in ub.levels]
    g_f, g_b = relative_gap(U, r_f), relative_gap(U, max(r_f, r_g))
    if refine > 0 and g_f > 0.02 and g_f - g_b < 0.5 * g_f:
        # the global start did not close half of a > 2 % gap: refine the bound, which tells whether the
        # bound (it falls) or the plan (it stays) is the loose side. Both bounds are valid: keep the smaller.
        ub2 = upper_bound(sc, tolerance=0.005, time_limit_s=refine, polish=None,
                          plans=[fhf.trajectory_m, glob.trajectory_m])
        refined = ub2.upper_bound_bps_hz
        U = min(U, refined)
        levels = [[lv["cell_m"], lv["cell_height_m"], lv["bound_bps_hz"]] for lv in ub2.levels]
    t4 = time.perf_counter()
    return {"key": key, "label": label, "mode": mode, "T": T, "slots": pr.num_slots,
            "fhf": r_f, "global": r_g, "global_init_rate": init_rate, "best": max(r_f, r_g), "bound": U,
            "bound_first": first, "bound_refined": refined, "gap_fhf_first": relative_gap(first, r_f),
            "gap_fhf": relative_gap(U, r_f), "gap_global": relative_gap(U, r_g),
            "gap_best": relative_gap(U, max(r_f, r_g)), "bound_cell_m": ub.cell_m,
            "bound_cell_height_m": ub.cell_height_m, "t_fhf_s": t1 - t0, "t_global_s": t2 - t1, "t_bound_s": t3 - t2,
            "t_refine_s": t4 - t3, "levels": levels}


def extrapolated_bound(r):
    """Limit of the bound as the horizontal boxes shrink, extrapolated geometrically from the best bound at
    each of the last three horizontal box sizes (None when they do not decrease geometrically). An
    estimate, not a certificate: it only indicates whether the bound or the plan is the loose side."""
    best = {}
    for cell, _height, b in r.get("levels") or []:
        best[cell] = min(b, best.get(cell, float("inf")))
    cells = sorted(best, reverse=True)
    if len(cells) < 3:
        return None
    b1, b2, b3 = (best[c] for c in cells[-3:])
    d1, d2 = b1 - b2, b2 - b3
    if not (d1 > 0 and 0 < d2 < d1):
        return None
    rho = d2 / d1
    return b3 - d2 * rho / (1 - rho)


def verdict(r):
    gf, gg = r["gap_fhf"], r["gap_best"]
    first = r.get("gap_fhf_first", gf)
    if gf <= 0.02:
        if first > 0.02:
            return f"fhf gap <= 2% once the bound is refined ({100 * first:.2f}% -> {100 * gf:.2f}%): the first bound was the loose side"
        return "fhf gap <= 2%"
    if gf - gg >= 0.5 * gf:
        return "global closes >= half"
    if r.get("bound_refined") is not None and first - gf >= 0.5 * first:
        return f"refining the bound closes >= half ({100 * first:.2f}% -> {100 * gf:.2f}%): the bound is the loose side"
    from uav_secrecy.bounds import relative_gap

    ext = extrapolated_bound(r)
    if ext is not None and relative_gap(ext, r["best"]) <= 0.02:
        return (f"the bound is still falling as the boxes shrink; extrapolated to {ext:.4f} (gap "
                f"{100 * relative_gap(ext, r['best']):.2f}%, an estimate): the bound is the loose side")
    ms = r.get("multistart_best")
    if ms is not None and ms <= r["best"] * (1 + 1e-3) and r.get("bound_refined") is not None \
            and r["bound_refined"] < r["bound_first"]:
        return (f"no better plan from {r['multistart_n']} random starts (best {ms:.4f}) while the bound keeps "
                f"falling as the boxes shrink ({100 * first:.2f}% -> {100 * gf:.2f}%): the bound is most likely the "
                f"loose side (not certified)")
    if abs(r["global"] - r["fhf"]) <= 1e-3 * r["fhf"]:
        return "same plan from both starts, bound refined by less than half: unresolved"
    if r["global"] < r["fhf"]:
        return "global start worse (best keeps fhf): unresolved"
    return "global closes < half"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--random", type=int, default=50)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "global_search.md")
    ap.add_argument("--cache", type=Path, default=ROOT / ".init_study_cache.json")
    ap.add_argument("--bound-time", type=float, default=30.0, help="time limit of each upper bound (s)")
    ap.add_argument("--refine-time", type=float, default=120.0,
                    help="time limit of the refined bound, computed where fhf leaves > 2%% that the global start "
                         "does not halve (0: never)")
    args = ap.parse_args()
    os.environ["INIT_STUDY_BOUND_TIME"] = str(args.bound_time)  # read by the worker processes
    os.environ["INIT_STUDY_REFINE_TIME"] = str(args.refine_time)
    keys = [f"preset|{m}|{T}" for m in MODES for T in DURATIONS] + [f"random|{s}|" for s in range(args.random)]
    cache = json.loads(args.cache.read_text()) if args.cache.exists() else {}
    todo = [k for k in keys if k not in cache]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as ex:
        for res in ex.map(run_case, todo):
            cache[res["key"]] = res
            args.cache.write_text(json.dumps(cache, indent=1))
            print(f"{res['label']:40s} {res['mode']:14s} fhf {res['fhf']:.4f} global {res['global']:.4f} "
                  f"bound {res['bound']:.4f} gaps {100*res['gap_fhf']:.2f}/{100*res['gap_global']:.2f}%", flush=True)
    if todo:  # remember how the cached results were made
        meta = {"bound_time_s": args.bound_time, "jobs": args.jobs, "refine_time_s": args.refine_time}
        prev = cache.get("_meta", {})
        same = all(prev.get(k) == v for k, v in meta.items())   # cases added to a cache made the same way
        cache["_meta"] = {**meta, "wall_s": (prev.get("wall_s", 0.0) if same else 0.0) + time.perf_counter() - t0}
        args.cache.write_text(json.dumps(cache, indent=1))
    # where neither the global start nor the (refined, extrapolated) bound settles a > 2 % gap: multi-start
    pending = [k for k in keys if "unresolved" in verdict(cache[k]) and "multistart_best" not in cache[k]]
    with ProcessPoolExecutor(max_workers=args.jobs) as ex:
        for k, res in zip(pending, ex.map(multistart, pending)):
            cache[k].update(res)
            args.cache.write_text(json.dumps(cache, indent=1))
            print(f"{cache[k]['label']:40s} multi-start best {res['multistart_best']:.4f} ({res['multistart_n']} starts)")
    rows = [cache[k] for k in keys]
    write_report(rows, args.out, cache.get("_meta", {}))
    return 0


def write_report(rows, out: Path, meta: dict):
    lines = ["# Global search vs fly-hover-fly start", "",
             f"Generated by `.venv/bin/python scripts/init_study.py --jobs {meta.get('jobs', 2)} --bound-time "
             f"{meta.get('bound_time_s', 30):g} --refine-time {meta.get('refine_time_s', 0):g}` "
             "(cached results in `.init_study_cache.json`).", "",
             "Proposed scheme (AO, default `fast` SCA back end). *fhf*: AO from the fly-hover-fly start; *global*: AO "
             "from the global DP start (`global_initial_trajectory`, 6 s budget); *best* keeps the better plan; "
             f"*bound*: certified upper bound (`upper_bound`, {meta.get('bound_time_s', 30):g} s budget, "
             "both plans as incumbents, one numba thread per case). Where the fhf gap exceeds 2 % and the global "
             f"start does not close half of it, the bound is refined ({meta.get('refine_time_s', 0):g} s budget, "
             "tolerance 0.5 %): if it falls, the bound was the loose side; *bound* is the smaller of the two (both are "
             "valid) and *first bound* the one before refining. Gaps are `(bound - rate) / rate`.", "",
             "| case | mode | T (s) | N | fhf | global | DP start alone | first bound | bound | gap fhf | gap global | verdict |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['label']} | {r['mode']} | {r['T']:g} | {r['slots']} | {r['fhf']:.4f} | {r['global']:.4f} | "
                     f"{r['global_init_rate']:.4f} | {r.get('bound_first', r['bound']):.4f} | {r['bound']:.4f} | "
                     f"{100*r['gap_fhf']:.2f}% | "
                     f"{100*r['gap_global']:.2f}% | {verdict(r)} |")
    rnd = [r for r in rows if r["key"].startswith("random")]
    pre = [r for r in rows if r["key"].startswith("preset")]

    def stats(rs):
        if not rs:
            return "none"
        d = np.array([r["global"] - r["fhf"] for r in rs])
        rel = np.array([(r["global"] - r["fhf"]) / max(r["fhf"], 1e-12) for r in rs])
        better = int(np.sum(rel > 1e-3))
        worse = int(np.sum(rel < -1e-3))
        return (f"{len(rs)} cases: global start better by > 0.1% in {better}, worse by > 0.1% in {worse}; "
                f"mean change {100*rel.mean():+.2f}% (max {100*rel.max():+.2f}%, min {100*rel.min():+.2f}%); "
                f"mean |change| {np.abs(d).mean():.4f} bps/Hz; median gap fhf {100*np.median([r['gap_fhf'] for r in rs]):.2f}%, "
                f"best {100*np.median([r['gap_best'] for r in rs]):.2f}%")

    big = [r for r in rows if r["gap_fhf"] > 0.02]
    big_first = [r for r in rows if r.get("gap_fhf_first", r["gap_fhf"]) > 0.02]
    lines += ["", "## Summary", "", f"* preset: {stats(pre)}", f"* random: {stats(rnd)}",
              f"* `best` is never worse than `fhf`: {all(r['best'] >= r['fhf'] for r in rows)} (by construction).",
              f"* cases where the first bound leaves fhf a gap > 2%: {len(big_first)}; of these the global start "
              f"closes at least half in {sum(verdict(r) == 'global closes >= half' for r in big_first)}, refining "
              f"the bound brings the gap to <= 2% in {sum(verdict(r).startswith('fhf gap <= 2% once') for r in big_first)} "
              f"and closes at least half of it (without reaching 2%) in "
              f"{sum(verdict(r).startswith('refining the bound') for r in big_first)}, the extrapolated bound "
              f"(an estimate) puts it at <= 2% in {sum(verdict(r).startswith('the bound is still falling') for r in big_first)}, "
              f"and in {sum(verdict(r).startswith('no better plan') for r in big_first)} random multi-starts find no "
              f"better plan while the bound keeps falling (evidence, not a certificate: "
              + ("; ".join(f"{r['label']}, {100 * r['gap_best']:.2f}%" for r in big_first
                           if verdict(r).startswith('no better plan')) or "none") + "); "
              f"unresolved: "
              f"{sum('unresolved' in verdict(r) or verdict(r) == 'global closes < half' for r in big_first)}.",
              f"* cases with fhf gap > 2% against the final bound: {len(big)}.",
              "* unresolved: " + ("; ".join(f"{r['label']} ({r['mode']}, T = {r['T']:g} s): best plan {r['best']:.4f}, "
                                          f"bound {r['bound']:.4f} ({100 * r['gap_best']:.2f}%)"
                                          for r in big_first if 'unresolved' in verdict(r)) or "none") + ".",
              f"* wall time of the runs that computed the cases: {meta.get('wall_s', float('nan')):.0f} s "
              f"(`--jobs {meta.get('jobs', '?')}`).", ""]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    sys.exit(main())

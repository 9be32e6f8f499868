"""Bound benchmark: certified gap and time on the preset for every duration of Figs. 9-10, both modes.

The target: gap <= 1.5 % for each, each bound in at most 30 s. Prints one table row per bound,
then the count at or below 1.5 %, the largest gap, the median and the longest time.

Usage: .venv/bin/python benchmarks/bench_bound.py [--time-limit 30] [--tolerance 0.01] [--out docs/bound_table.md]

The interactive targets: ``--tolerance 0.015 --time-limit 2`` (every row <= 1.5 %, median time <= 1 s) and
``--tolerance 0.01 --time-limit 5`` (every row <= 1 %).

Each row is one ``upper_bound(load_scenario("paper"), mode, T, time_limit_s=..., tolerance=...)`` call
(polished by `mobile.ao_polisher`), run one after the other so that each bound has the machine to itself.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

from uav_secrecy import load_scenario
from uav_secrecy.bounds import upper_bound
from uav_secrecy.mobile import ao_polisher

DURATIONS = (40.5, 41, 42, 45, 50, 60, 70, 80, 90, 100)


def _cases(random_topologies: int):
    """``(label, scenario, mode, T)``: the preset at every duration of Figs. 9-10, or random topologies."""
    if not random_topologies:
        for mode in ("non-colluding", "colluding"):
            for T in DURATIONS:
                yield "", load_scenario("paper"), mode, T
        return
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
    from init_study import random_case

    for seed in range(random_topologies):
        sc, _, T = random_case(seed)
        for mode in ("non-colluding", "colluding"):
            yield f"#{seed} ", sc, mode, T


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time-limit", type=float, default=30.0)
    ap.add_argument("--tolerance", type=float, default=0.01)
    ap.add_argument("--random", type=int, default=0, metavar="N",
                    help="instead of the preset: the first N random topologies of scripts/init_study.py, both modes")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    rows, gaps, times = [], [], []
    work = seconds = 0.0
    t_all = time.perf_counter()
    for label, sc, mode, T in _cases(args.random):
        r = upper_bound(sc, mode=mode, duration_s=T, time_limit_s=args.time_limit, tolerance=args.tolerance,
                        polish=ao_polisher(sc, duration_s=T))
        last = r.levels[-1]
        work += sum(lv.get("work", 0.0) for lv in r.levels)
        seconds += sum(lv["time_s"] for lv in r.levels if "work" in lv)
        k = r.chain_steps
        rows.append(f"| {label}{mode} | {T:g} | {r.upper_bound_bps_hz:.4f} | {r.plan_rate_bps_hz:.4f} | "
                    f"{100 * r.gap:.2f}% | {r.cell_m:.3g} x {r.cell_height_m:.3g} | {k or '-'} | "
                    f"{last.get('dp_bound_bps_hz', float('nan')):.4f} | {r.wall_time_s:.1f} |")
        gaps.append(100 * r.gap)
        times.append(r.wall_time_s)
        print(rows[-1], file=sys.stderr, flush=True)   # progress; the table follows on stdout
    text = "\n".join([
        f"Measured {time.strftime('%Y-%m-%d')} on {platform.machine()} ({os.cpu_count()} cores) with "
        f"`.venv/bin/python benchmarks/bench_bound.py --time-limit {args.time_limit:g} --tolerance {args.tolerance:g}"
        f"{f' --random {args.random}' if args.random else ''}` "
        f"(total {time.perf_counter() - t_all:.0f} s).", "",
        f"| {'topology, ' if args.random else ''}mode | T (s) | bound (bps/Hz) | best plan | certified gap | finest box (m) | chain k | one-step DP bound at the finest level | time (s) |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows, "",
        f"{sum(g <= 1.5 for g in gaps)} of {len(gaps)} bounds at or below 1.5 %, "
        f"{sum(g <= 1.0 for g in gaps)} at or below 1 %; largest gap {max(gaps):.2f} %; "
        f"median gap {sorted(gaps)[len(gaps) // 2]:.2f} %; median time {sorted(times)[len(times) // 2]:.1f} s, "
        f"longest {max(times):.1f} s. Predicted work per second of DP levels: {work / max(seconds, 1e-9):.3g} "
        f"(`WORK_PER_SECOND` converts the reproduction's time budget into a deterministic work budget).", ""])
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()

"""Timing of the quasi-stationary solver (P1-I / P1-II) and the Fig. 2 altitude-region map.

Run:  .venv/bin/python benchmarks/bench_static.py [--repeat N]

Prints the median wall time of ``solve_static`` on the paper preset for both eavesdropper
types (target < 1 s each) and of the default 2 km x 2 km, 5 m (401 x 401) region map.
"""

from __future__ import annotations

import argparse
import statistics
import time

from uav_secrecy import load_scenario
from uav_secrecy.static import altitude_region_map, solve_static


def _median_time(fn, repeat: int) -> tuple[float, float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="runs per case (median reported)")
    args = ap.parse_args()
    sc = load_scenario("paper")
    solve_static(sc)  # warm-up (imports, caches)

    rows = []
    for pdbm in (30.0, 10.0):
        for mode in ("non-colluding", "colluding"):
            med, best, res = _median_time(lambda: solve_static(sc, mode, pdbm), args.repeat)
            x, y, z = res.position_m
            rows.append((f"solve_static {mode} {pdbm:g} dBm", med, best,
                         f"R = {res.secrecy_rate_bps_hz:.4f} at ({x:.1f}, {y:.1f}, {z:.0f}), "
                         f"bench {res.benchmark_secrecy_rate_bps_hz:.4f}, nfev {res.nfev}"))
    for mode in ("non-colluding", "colluding"):
        med, best, m = _median_time(lambda: altitude_region_map(sc, mode), max(3, args.repeat // 2))
        c = m.counts()
        rows.append((f"region map {mode} {m.region.shape[1]}x{m.region.shape[0]}", med, best,
                     " ".join(f"{k}={v}" for k, v in c.items())))

    w = max(len(r[0]) for r in rows)
    print(f"{'case':<{w}}  {'median s':>9}  {'min s':>8}  result")
    print("-" * (w + 80))
    for name, med, best, info in rows:
        print(f"{name:<{w}}  {med:9.3f}  {best:8.3f}  {info}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python
"""Print the README's headline tables (markdown) for the paper preset, measured now.

Usage: .venv/bin/python scripts/headline_tables.py
"""

from __future__ import annotations

import time

from uav_secrecy import load_scenario, solve_mobile, solve_static
from uav_secrecy.mobile import SCHEMES

MODES = ("non-colluding", "colluding")


def main() -> None:
    sc = load_scenario("paper")
    print("Quasi-stationary UAV (`uav-secrecy static paper --eavesdroppers M --power-dbm P --json`):\n")
    print("| P (dBm) | mode | secrecy rate (bps/Hz) | position (x, y, z) m | SNR-benchmark rate | solve time |")
    print("|---|---|---|---|---|---|")
    for p in (30.0, 10.0):
        for m in MODES:
            r = solve_static(sc, mode=m, power_dbm=p)
            x, y, z = r.position_m
            print(f"| {p:g} | {m} | {r.secrecy_rate_bps_hz:.4f} | ({x:.1f}, {y:.1f}, {z:.0f}) | "
                  f"{r.benchmark_secrecy_rate_bps_hz:.4f} | {r.wall_time_s:.2f} s |")
    print("\nMobile UAV, average secrecy rate in bps/Hz and solve time "
          "(`uav-secrecy mobile paper --scheme S --eavesdroppers M --duration T --no-bound --json`):\n")
    print("| T (s) | mode | " + " | ".join(SCHEMES) + " | proposed, reference method |")
    print("|---|---|" + "---|" * (len(SCHEMES) + 1))
    solve_mobile(sc, duration_s=50.0)  # load the compiled kernels once
    for m in MODES:
        for T in (41.0, 50.0):
            cells = []
            for s in SCHEMES:
                t0 = time.perf_counter()
                r = solve_mobile(sc, scheme=s, mode=m, duration_s=T, init="fhf")
                cells.append(f"{r.average_secrecy_rate_bps_hz:.4f} ({1e3 * (time.perf_counter() - t0):.0f} ms)")
            t0 = time.perf_counter()
            ref = solve_mobile(sc, scheme="proposed", mode=m, duration_s=T, method="reference", init="fhf")
            cells.append(f"{ref.average_secrecy_rate_bps_hz:.4f} ({time.perf_counter() - t0:.2f} s)")
            print(f"| {T:g} | {m} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()

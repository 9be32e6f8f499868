"""Robust vs nominal solve time (target: a robust solve within 2x of the nominal one).

Preset, T = 50 s, fast method, whole AO solve from fly-hover-fly; eavesdropper radius 25 m (and 10 m for
the receivers in the second row). Prints the median wall time of each and the median of the paired ratios.

    .venv/bin/python benchmarks/bench_robust.py [--repeats 9]
"""

from __future__ import annotations

import argparse
import statistics
import time

from uav_secrecy import load_scenario
from uav_secrecy.mobile import solve_mobile


def _time(sc, mode) -> tuple[float, float]:
    t0 = time.perf_counter()
    res = solve_mobile(sc, mode=mode, init="fhf")
    return time.perf_counter() - t0, res.average_secrecy_rate_bps_hz


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args()
    paper = load_scenario("paper")
    cases = [("eavesdroppers 25 m", {"nodes.eavesdropper_uncertainty_m": 25.0}),
             ("eaves 25 m, receivers 10 m", {"nodes.eavesdropper_uncertainty_m": 25.0,
                                             "nodes.receiver_uncertainty_m": 10.0})]
    for mode in ("non-colluding", "colluding"):
        _time(paper, mode)  # compile / load the kernels
    print(f"{'mode':15s} {'radii':28s} {'nominal ms':>11s} {'robust ms':>10s} {'ratio':>6s} {'nominal':>8s} {'robust':>8s}")
    for mode in ("non-colluding", "colluding"):
        for label, over in cases:
            sc = paper.with_overrides(over)
            nom, rob, ratio = [], [], []
            for _ in range(args.repeats):   # paired, alternating: drift of the machine's speed cancels
                tn, rn = _time(paper, mode)
                tr, rr = _time(sc, mode)
                nom.append(tn)
                rob.append(tr)
                ratio.append(tr / tn)
            print(f"{mode:15s} {label:28s} {1e3 * statistics.median(nom):11.1f} {1e3 * statistics.median(rob):10.1f} "
                  f"{statistics.median(ratio):6.2f} {rn:8.4f} {rr:8.4f}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python
"""Tables of the README's robust-design section: preset, eavesdropper radius r.

* quasi-stationary: the robust placement's worst-case rate and position, and the nominal placement
  (r = 0) scored at the worst case, for r = 0, 10, 25, 50 m;
* mobile (T = 50 s, proposed scheme): the robust plan against the nominal plan, both scored at the exact
  worst case, at the estimated positions, and by a Monte Carlo over node placements fixed over the mission.

    .venv/bin/python scripts/robust_tables.py
"""

from __future__ import annotations

from uav_secrecy import load_scenario, solve_mobile, solve_static
from uav_secrecy.channel import secrecy_rate
from uav_secrecy.evaluation import evaluate_plan


def main() -> None:
    paper = load_scenario("paper")
    print("| mode | r (m) | robust placement: worst case (bps/Hz) | position (x, y, z) m | nominal placement at its worst case |")
    print("|---|---|---|---|---|")
    for mode in ("non-colluding", "colluding"):
        nominal = solve_static(paper, mode)
        for r in (0.0, 10.0, 25.0, 50.0):
            sc = paper.with_overrides({"nodes.eavesdropper_uncertainty_m": r})
            res = solve_static(sc, mode)
            at_worst = float(secrecy_rate(sc, nominal.position_m, nominal.power_w, mode)) if nominal.power_w else 0.0
            x, y, z = res.position_m
            print(f"| {mode} | {r:g} | {res.secrecy_rate_bps_hz:.4f} | ({x:.1f}, {y:.1f}, {z:.0f}) | {at_worst:.4f} |")
    print()
    print("| mode | r (m) | design | worst case | nominal | Monte Carlo mean / p5 / min (2000 draws) |")
    print("|---|---|---|---|---|---|")
    for mode in ("non-colluding", "colluding"):
        for r in (25.0, 50.0):
            sc = paper.with_overrides({"nodes.eavesdropper_uncertainty_m": r})
            for name, plan in (("robust", solve_mobile(sc, mode=mode, init="fhf")),
                               ("nominal", solve_mobile(paper, mode=mode, init="fhf"))):
                ev = evaluate_plan(sc, plan, samples=2000, seed=0, mode=mode)
                mc = ev.monte_carlo
                print(f"| {mode} | {r:g} | {name} | {ev.worst_case_average_secrecy_rate_bps_hz:.4f} | "
                      f"{ev.nominal_average_secrecy_rate_bps_hz:.4f} | {mc['mean']:.4f} / {mc['p5']:.4f} / {mc['min']:.4f} |")


if __name__ == "__main__":
    main()

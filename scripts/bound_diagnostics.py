"""Diagnostics of the certified bound quoted in docs/bounds.md and the issue #6 notes.

    .venv/bin/python scripts/bound_diagnostics.py motion [--mode non-colluding] [--duration 42] [--time-limit 20]
        one-step box DP only (no chains): Lagrangian per slot of the plan, of phi at the box centres of the
        DP maximiser, and the DP value; the maximiser's mean step relative to V. When the centre path is far
        above the plan, the gap comes from the motion relaxation, not from the per-box rewards.
    .venv/bin/python scripts/bound_diagnostics.py multiplier [--random 8,18,33] [--work 3e8]
        the bound at the same work budget for nu = (0.5 ... 2) x the fhf plan's multiplier, on random
        topologies of scripts/init_study.py: how flat the dual function is in nu.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def motion(args) -> None:
    from uav_secrecy import load_scenario
    from uav_secrecy.bounds import dual_dp, lagrangian_value, plan_rate
    from uav_secrecy.mobile import solve_mobile
    from uav_secrecy.trajectory import LENGTH_UNIT_M, TrajectoryProblem

    sc = load_scenario("paper").with_overrides({"mission.duration_s": args.duration,
                                                "nodes.eavesdropper_mode": args.mode})
    pr = TrajectoryProblem.from_scenario(sc)
    plan = np.asarray(solve_mobile(sc, "proposed").trajectory_m) / LENGTH_UNIT_M
    nu = plan_rate(pr, plan)[2]
    res = dual_dp(pr, nu, [plan], tolerance=0.0, time_limit_s=args.time_limit, chains=False)
    n = pr.num_slots
    full = np.vstack([pr.start, res.path, pr.end])
    steps = np.linalg.norm(np.diff(full[:, :2], axis=0), axis=1) / pr.max_step
    print(f"{args.mode} T = {args.duration:g} s, boxes {res.cell_m:.3g} m x {res.cell_height_m:.3g} m: Lagrangian per "
          f"slot: plan {lagrangian_value(pr, plan, nu) / n:.4f}, phi at the DP maximiser's box centres "
          f"{lagrangian_value(pr, res.path, nu) / n:.4f}, DP value {res.dp_value / n:.4f}; maximiser's steps "
          f"{steps.mean():.3f} V on average (max {steps.max():.3f} V)")


def multiplier(args) -> None:
    from init_study import random_case
    from uav_secrecy.bounds import dual_dp, plan_rate
    from uav_secrecy.mobile import solve_mobile
    from uav_secrecy.trajectory import LENGTH_UNIT_M, TrajectoryProblem

    for seed in (int(s) for s in args.random.split(",")):
        sc, _, _ = random_case(seed)
        pr = TrajectoryProblem.from_scenario(sc)
        x = np.asarray(solve_mobile(sc, "proposed").trajectory_m) / LENGTH_UNIT_M
        nu0 = plan_rate(pr, x)[2]
        bounds = {f: dual_dp(pr, nu0 * f, [x], tolerance=0.0, work_limit=args.work).bound(pr)
                  for f in (0.5, 0.7, 0.85, 1.0, 1.2, 1.5, 2.0)}
        spread = max(bounds.values()) - min(bounds.values())
        print(f"random #{seed}: " + ", ".join(f"nu x {f:g}: {b:.4f}" for f, b in bounds.items())
              + f"; spread {spread:.5f} bps/Hz")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    m = sub.add_parser("motion")
    m.add_argument("--mode", default="non-colluding")
    m.add_argument("--duration", type=float, default=42.0)
    m.add_argument("--time-limit", type=float, default=20.0)
    u = sub.add_parser("multiplier")
    u.add_argument("--random", default="8,18,33")
    u.add_argument("--work", type=float, default=3e8)
    args = ap.parse_args()
    {"motion": motion, "multiplier": multiplier}[args.what](args)


if __name__ == "__main__":
    main()

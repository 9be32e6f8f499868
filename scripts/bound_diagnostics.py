"""Diagnostics of the certified bound quoted in docs/bounds.md.

    .venv/bin/python scripts/bound_diagnostics.py motion [--mode non-colluding] [--duration 42] [--time-limit 20]
        one-step box DP only (no chains): Lagrangian per slot of the plan, of phi at the box centres of the
        DP maximiser, and the DP value; the maximiser's mean step relative to V. When the centre path is far
        above the plan, the gap comes from the motion relaxation, not from the per-box rewards.
    .venv/bin/python scripts/bound_diagnostics.py multiplier [--random 8,18,33] [--work 3e8]
        the bound at the same work budget for nu = (0.5 ... 2) x the fhf plan's multiplier, on random
        topologies of scripts/init_study.py: how flat the dual function is in nu.
    .venv/bin/python scripts/bound_diagnostics.py chains [--work 3e8] [--tolerance 0.015]
        the 20 preset rows (Figs. 9-10) at a fixed work budget, with CHAIN_LONGER_MARGIN = inf (twice the
        chain length always re-tried) and at its default: cell operations of the chain passes, the gaps, and
        (for inf) every re-selection on levels above CHAIN_FULL_SELECT_CELLS with each length's value.
    .venv/bin/python scripts/bound_diagnostics.py slack [--preset paper-50db] [--duration 42] [--mode non-colluding]
            [--box 1.37,1.0] [--boxes 200]
        how loose the per-box rewards are: random boxes (side x height, m) near the plan's positions, at the plan's
        multiplier; the median and 90th percentile of bound minus box maximum (bits; the maximum from 343 points
        of the box) for the plain bound (cell_bound_rect) and one split (refined_bound_rect, depth 1, the levels
        after the first), and the share of boxes that split. Run it with PYTHONPATH=OLD/src to compare trees.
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


def chains(args) -> None:
    import uav_secrecy.bounds.dp as dp
    from uav_secrecy import load_scenario
    from uav_secrecy.bounds import upper_bound
    from uav_secrecy.bounds.geometry import _widths, altitude_moves
    from uav_secrecy.mobile import ao_polisher

    sc = load_scenario("paper")
    plain, plain_evaluate = dp.chain_bound, dp.ChainChoice.evaluate
    ops, picks = [0.0], []

    def counted(win, offs, active, rew, k, *, step, h, hz, climb, descent, fixed, through=False):
        moves = 0 if fixed else altitude_moves(k * climb, hz) + altitude_moves(k * descent, hz)
        ops[0] += float(offs[-1]) * (3 * len(_widths(k * step / h)) + moves + 1)
        value = plain(win, offs, active, rew, k, step=step, h=h, hz=hz, climb=climb, descent=descent, fixed=fixed,
                      through=through)
        tried.append((k, value[0]))
        return value

    def logged(self, grid, level, rew):
        k0 = self.k
        tried.clear()
        out = plain_evaluate(self, grid, level, rew)
        if k0 is not None and level.total > dp.CHAIN_FULL_SELECT_CELLS and len(tried) > 1:
            picks.append((level.total, k0, self.k, dict(tried)))
        return out

    tried: list = []
    dp.chain_bound, dp.ChainChoice.evaluate = counted, logged
    default = dp.CHAIN_LONGER_MARGIN
    try:
        for margin in (float("inf"), default):
            dp.CHAIN_LONGER_MARGIN = margin
            ops[0], gaps = 0.0, []
            picks.clear()
            for mode in ("non-colluding", "colluding"):
                for T in (40.5, 41, 42, 45, 50, 60, 70, 80, 90, 100):
                    r = upper_bound(sc, mode=mode, duration_s=T, tolerance=args.tolerance, work_limit=args.work,
                                    polish=ao_polisher(sc, duration_s=T))
                    gaps.append(r.gap)
            print(f"CHAIN_LONGER_MARGIN = {margin:g}: chain-pass cell operations {ops[0]:.3e}; gaps "
                  + " ".join(f"{100 * g:.2f}" for g in gaps))
            if margin == float("inf"):
                for cells, k0, k, vals in picks:
                    best = vals[k]
                    print(f"  {cells} cells: k {k0} -> {k}; " + ", ".join(
                        f"{kc}: +{100 * (v - best) / abs(best):.2f} %" for kc, v in sorted(vals.items())))
    finally:
        dp.chain_bound, dp.ChainChoice.evaluate, dp.CHAIN_LONGER_MARGIN = plain, plain_evaluate, default


def slack(args) -> None:
    from uav_secrecy import load_scenario
    from uav_secrecy.bounds import plan_rate
    from uav_secrecy.bounds import rewards as R
    from uav_secrecy.bounds.dp import REWARD_EPS, Grid
    from uav_secrecy.mobile import solve_mobile
    from uav_secrecy.trajectory import LENGTH_UNIT_M, TrajectoryProblem

    sc = load_scenario(args.preset).with_overrides({"mission.duration_s": args.duration,
                                                    "nodes.eavesdropper_mode": args.mode})
    if args.environment:
        sc = sc.with_overrides({"channel.model": "probabilistic-los", "channel.environment": args.environment})
    pr = TrajectoryProblem.from_scenario(sc)
    plan = np.asarray(solve_mobile(sc, "proposed").trajectory_m) / LENGTH_UNIT_M
    nu = plan_rate(pr, plan)[2]
    g = Grid.build(pr, nu)
    side, height = (float(v) for v in args.box.split(","))
    hx, hz = 0.5 * side / LENGTH_UNIT_M, 0.5 * height / LENGTH_UNIT_M
    kw = (g.recv, g.eav, g.colluding, g.law, nu, g.pmax)
    rng = np.random.default_rng(0)
    s = np.linspace(-1.0, 1.0, 7)
    rows = []
    for n in rng.integers(0, pr.num_slots, args.boxes):
        c = plan[n] + np.concatenate([rng.normal(0, 2 * hx, 2), rng.normal(0, 2 * hz, 1)])
        top = max(R.point_value(c[0] + u * hx, c[1] + v * hx, c[2] + w * hz, *kw) for u in s for v in s for w in s)
        plain = R.cell_bound_rect(c[0], c[1], c[2], hx, hx, hz, *kw)
        split = R.refined_bound_rect(c[0], c[1], c[2], hx, hx, hz, *kw, REWARD_EPS, 1)
        _, lower = R._bound_and_lower(c[0], c[1], c[2], hx, hx, hz, *kw)
        rows.append((plain - top, split - top, plain > lower + REWARD_EPS))
    a = np.array(rows, dtype=float)
    med, p90 = np.median(a[:, :2], axis=0), np.percentile(a[:, :2], 90, axis=0)
    print(f"{args.preset} {args.mode} T = {args.duration:g} s, {args.boxes} boxes {side:g} m x {height:g} m: bound "
          f"minus box maximum (bits), median / 90th percentile: plain {med[0]:.2e} / {p90[0]:.2e}, one split "
          f"{med[1]:.2e} / {p90[1]:.2e}; boxes that split {a[:, 2].mean():.0%}")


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
    c = sub.add_parser("chains")
    c.add_argument("--work", type=float, default=3e8)
    c.add_argument("--tolerance", type=float, default=0.015)
    s = sub.add_parser("slack")
    s.add_argument("--preset", default="paper-50db")
    s.add_argument("--duration", type=float, default=42.0)
    s.add_argument("--mode", default="non-colluding")
    s.add_argument("--box", default="1.37,1.0", help="box side and height (m)")
    s.add_argument("--boxes", type=int, default=200)
    s.add_argument("--environment", default=None, help="probabilistic-LoS environment (default: the preset's channel)")
    args = ap.parse_args()
    {"motion": motion, "multiplier": multiplier, "chains": chains, "slack": slack}[args.what](args)


if __name__ == "__main__":
    main()

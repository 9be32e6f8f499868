"""Speed of the fast back end with the propulsion-energy budget (issue #27), and without it against another tree.

1. The preset (T = 50 s, N = 100), both modes: the whole AO solve from fly-hover-fly (``init="fhf"``, tol 1e-5)
   without a budget and with budgets at 25, 50 and 75 % of the way from the least energy to the unconstrained plan's
   energy (all binding); median wall time of ``--repeats`` warm in-process solves taken in turn, the ratio to the solve
   without, the rate and the energy (relative to the budget).
2. N = 2000 (T = 100 s, 0.05 s slots), both modes, a budget halfway: the same.
3. With ``--old-src``: the solves without a budget (the preset and N = 2000, both modes) in two warm worker processes,
   one per tree, rounds taken in turn (so that both see the same machine; which goes first alternates, as the second
   runs a few per cent faster), medians and the ratio new/old, and the largest difference of the rates.

Usage::

    git worktree add /tmp/old <commit>       # or: git archive <commit> src | tar -x -C /tmp/old
    .venv/bin/python benchmarks/bench_energy.py [--repeats 9] [--old-src /tmp/old/src]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODES = ("non-colluding", "colluding")
CASES = {"preset N=100": {"mission.duration_s": 50.0},
         "N=2000": {"mission.duration_s": 100.0, "mission.slot_s": 0.05}}


def _scenario(case: str, budget: float | None = None):
    from uav_secrecy import load_scenario

    over = dict(CASES[case])
    if budget is not None:
        over["mission.energy_budget_j"] = budget
    return load_scenario("paper").with_overrides(over)


def _solve(sc, mode):
    from uav_secrecy.mobile import solve_mobile

    t0 = time.perf_counter()
    res = solve_mobile(sc, mode=mode, init="fhf", tol=1e-5)
    return time.perf_counter() - t0, res


def _budgets(case: str, mode: str, fractions: tuple[float, ...]) -> list[float]:
    from uav_secrecy.initial import least_energy_j
    from uav_secrecy.problem import LENGTH_UNIT_M, TrajectoryProblem

    sc = _scenario(case)
    _, free = _solve(sc, mode)
    least = least_energy_j(sc)
    pb = TrajectoryProblem.from_scenario(sc.with_overrides({"uav.propulsion": {}}), mode=mode)
    top = pb.energy_j(free.trajectory_m / LENGTH_UNIT_M)
    return [least + f * (top - least) for f in fractions]


def budget_table(repeats: int) -> None:
    print("== With an energy budget (whole AO from fly-hover-fly, tol 1e-05; median of "
          f"{repeats} warm in-process solves taken in turn) ==")
    print(f"{'case':<14}{'mode':<15}{'budget':>10}{'time ms':>10}{'x none':>8}{'rate':>10}{'E/budget':>10}  its")
    for case, fractions, reps in (("preset N=100", (0.25, 0.5, 0.75), repeats), ("N=2000", (0.5,), max(3, repeats // 3))):
        for mode in MODES:
            budgets = _budgets(case, mode, fractions)
            scs = [_scenario(case)] + [_scenario(case, b) for b in budgets]
            times = [[] for _ in scs]
            results = [None] * len(scs)
            for _ in range(reps):
                for i, sc in enumerate(scs):
                    t, results[i] = _solve(sc, mode)
                    times[i].append(t)
            base = statistics.median(times[0])
            for i, (sc, res) in enumerate(zip(scs, results)):
                t = statistics.median(times[i])
                b = sc.mission.energy_budget_j
                label = "none" if b is None else f"{b:.0f}"
                ratio = res.propulsion_energy_j / b if b is not None else float("nan")
                print(f"{case:<14}{mode:<15}{label:>10}{1e3 * t:>10.1f}{t / base:>8.2f}"
                      f"{res.average_secrecy_rate_bps_hz:>10.5f}{ratio:>10.6f}  {res.iterations}")


def _serve() -> None:
    """Worker: one warm-up solve per case, then one round of timed solves (no budget) per line read."""
    pairs = [(case, mode) for case in CASES for mode in MODES]
    for case, mode in pairs:
        _solve(_scenario(case), mode)
    print(json.dumps([f"{c} {m}" for c, m in pairs]), flush=True)
    for _ in sys.stdin:
        row = []
        for case, mode in pairs:
            t, res = _solve(_scenario(case), mode)
            row.append([t, res.average_secrecy_rate_bps_hz])
        print(json.dumps(row), flush=True)


class _Worker:
    def __init__(self, src: str) -> None:
        env = dict(os.environ, PYTHONPATH=src)
        self.proc = subprocess.Popen([sys.executable, __file__, "--serve"], env=env, text=True,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.names = json.loads(self.proc.stdout.readline())

    def round(self) -> list[list[float]]:
        self.proc.stdin.write("go\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def against(old_src: str, repeats: int) -> None:
    old, new = _Worker(str(Path(old_src).resolve())), _Worker(str(ROOT / "src"))
    rows_old, rows_new = [], []
    for r in range(repeats):   # the order alternates between rounds (the second worker of a round runs faster)
        if r % 2:
            rows_new.append(new.round())
            rows_old.append(old.round())
        else:
            rows_old.append(old.round())
            rows_new.append(new.round())
    old.close()
    new.close()
    print(f"== Without a budget: this tree against {old_src} (median of {repeats} rounds taken in turn) ==")
    for i, name in enumerate(new.names):
        t_old = statistics.median(r[i][0] for r in rows_old)
        t_new = statistics.median(r[i][0] for r in rows_new)
        diff = max(abs(a[i][1] - b[i][1]) / abs(a[i][1]) for a, b in zip(rows_old, rows_new))
        print(f"{name:<28} old {1e3 * t_old:8.1f} ms  new {1e3 * t_new:8.1f} ms  new/old {t_new / t_old:5.2f}  "
              f"max |rel diff| of the rate {diff:.1e}")


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--serve":
        _serve()
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--old-src", help="the src/ directory of a tree to compare the solves without a budget against")
    args = ap.parse_args()
    if args.old_src:
        against(args.old_src, args.repeats)
        return
    budget_table(args.repeats)


if __name__ == "__main__":
    main()

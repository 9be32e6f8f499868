"""Interleaved A/B benchmark of the certificate: the same bounds on two source trees, taken in turn.

Times on a shared 2-core machine drift by up to 2x from hour to hour, so two `bench_bound.py` runs an
hour apart do not measure a change. Here two worker processes, one per source tree, each warm (the
kernels loaded), take the cases in turn: every case first on the old tree, then on the new one, so both
see the same machine. Each case is the call `bench_bound.py` makes:
``upper_bound(scenario, mode, T, time_limit_s=..., tolerance=..., polish=ao_polisher(scenario, duration_s=T))``.

Prints one line per case (gap and time on each tree, the time ratio new/old), then per tree the median,
longest and summed time, how many cases reached the tolerance and the median time to reach it (cases
that miss it counted as never).

Usage::

    git worktree add /tmp/old <commit>          # the tree to compare against
    .venv/bin/python benchmarks/bench_bound_ab.py --old-src /tmp/old/src [--time-limit 30] [--tolerance 0.01]
        [--random N]                            # N random topologies of scripts/init_study.py, both modes
        [--work-limit W]                        # a fixed budget of W cell operations instead of the time limit
        [--preset paper-50db]                   # the preset rows of the other link-budget reading

With ``--work-limit`` both trees do the same refinement whatever the machine's speed (the bounds agree up to
the incumbents each tree finds), so the time ratio is the change's speed alone.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DURATIONS = (40.5, 41, 42, 45, 50, 60, 70, 80, 90, 100)
MODES = {"n": "non-colluding", "c": "colluding"}


def _worker() -> None:
    """Worker loop: read ``case time_limit tolerance work_limit preset`` lines (``work_limit`` 0: none), answer
    one JSON line each."""
    import time

    from uav_secrecy import load_scenario
    from uav_secrecy.bounds import upper_bound
    from uav_secrecy.mobile import ao_polisher

    sys.path.insert(0, str(ROOT / "scripts"))
    from init_study import random_case

    paper = load_scenario("paper")
    upper_bound(paper, mode="colluding", duration_s=50, time_limit_s=0.5, tolerance=0.05,
                polish=ao_polisher(paper, duration_s=50))   # load the kernels before timing anything
    print("ready", flush=True)
    for line in sys.stdin:
        case, time_limit, tolerance, work, preset = line.split()
        if case.startswith("r"):   # r<seed><n|c>: a random topology
            sc, _, T = random_case(int(case[1:-1]))
            mode = MODES[case[-1]]
        else:                      # <n|c><T>: the preset
            sc, mode, T = load_scenario(preset), MODES[case[0]], float(case[1:])
        t0 = time.perf_counter()
        r = upper_bound(sc, mode=mode, duration_s=T, time_limit_s=float(time_limit), tolerance=float(tolerance),
                        polish=ao_polisher(sc, duration_s=T), work_limit=float(work) or None)
        print(json.dumps({"gap": r.gap, "time_s": time.perf_counter() - t0, "bound": r.upper_bound_bps_hz}),
              flush=True)


def _start(src: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(src))
    proc = subprocess.Popen([sys.executable, __file__, "--worker"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, env=env)
    if not proc.stdout.readline().startswith("ready"):
        raise SystemExit(f"the worker on {src} did not start")
    return proc


def _ask(proc: subprocess.Popen, case: str, time_limit: float, tolerance: float, work: float, preset: str) -> dict:
    proc.stdin.write(f"{case} {time_limit} {tolerance} {work} {preset}\n")
    proc.stdin.flush()
    return json.loads(proc.stdout.readline())


def _summary(name: str, rows: list[dict], tolerance: float) -> str:
    times = [r["time_s"] for r in rows]
    reached = sorted(r["time_s"] if r["gap"] <= tolerance + 1e-12 else math.inf for r in rows)
    gaps = [100 * r["gap"] for r in rows]
    return (f"{name}: median {statistics.median(times):.2f} s, longest {max(times):.2f} s, sum {sum(times):.1f} s; "
            f"{sum(t < math.inf for t in reached)}/{len(rows)} within {100 * tolerance:g} %, median time to it "
            f"{statistics.median(reached):.2f} s (misses count as never); gaps {min(gaps):.2f}-{max(gaps):.2f} %, "
            f"median {statistics.median(gaps):.2f} %")


def main() -> None:
    if "--worker" in sys.argv:
        _worker()
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old-src", type=Path, required=True, help="the src/ directory of the tree to compare against")
    ap.add_argument("--new-src", type=Path, default=ROOT / "src", help="default: this checkout's src/")
    ap.add_argument("--time-limit", type=float, default=30.0)
    ap.add_argument("--tolerance", type=float, default=0.01)
    ap.add_argument("--work-limit", type=float, default=0.0, metavar="W",
                    help="a deterministic budget of W cell operations (the time limit is then 3600 s)")
    ap.add_argument("--random", type=int, default=0, metavar="N",
                    help="instead of the preset: the first N random topologies of scripts/init_study.py, both modes")
    ap.add_argument("--preset", choices=("paper", "paper-50db"), default="paper",
                    help="the preset whose Figs. 9-10 rows are bounded (default: paper)")
    args = ap.parse_args()
    if args.random:
        cases = [f"r{seed}{m}" for seed in range(args.random) for m in "nc"]
    else:
        cases = [f"{m}{T:g}" for m in "nc" for T in DURATIONS]
    if args.work_limit:
        args.time_limit = 3600.0
    old, new = _start(args.old_src), _start(args.new_src)
    rows: dict[str, list[dict]] = {"old": [], "new": []}
    for case in cases:
        a = _ask(old, case, args.time_limit, args.tolerance, args.work_limit, args.preset)
        b = _ask(new, case, args.time_limit, args.tolerance, args.work_limit, args.preset)
        rows["old"].append(a)
        rows["new"].append(b)
        print(f"{case:6} old gap {100 * a['gap']:6.2f} % {a['time_s']:6.2f} s | new gap {100 * b['gap']:6.2f} % "
              f"{b['time_s']:6.2f} s | time new/old {b['time_s'] / max(a['time_s'], 1e-9):.2f}", flush=True)
    for proc in (old, new):
        proc.stdin.close()
        proc.wait()
    budget = f"--work-limit {args.work_limit:g}" if args.work_limit else f"--time-limit {args.time_limit:g}"
    print(f"{budget} --tolerance {args.tolerance:g}"
          f"{f' --random {args.random}' if args.random else f' --preset {args.preset}'}; old {args.old_src}, "
          f"new {args.new_src}")
    for name in ("old", "new"):
        print(_summary(name, rows[name], args.tolerance))
    ratios = [b["time_s"] / max(a["time_s"], 1e-9) for a, b in zip(rows["old"], rows["new"])]
    print(f"time new/old: median {statistics.median(ratios):.3f}, min {min(ratios):.2f}, max {max(ratios):.2f}; "
          f"largest relative difference of the bounds {max(abs(b['bound'] / a['bound'] - 1) for a, b in zip(rows['old'], rows['new'])):.1e}")


if __name__ == "__main__":
    main()

"""Benchmark of the mobile solvers: reference (CVXPY + Clarabel SCA), fast (banded IPM SCA) and, if
``casadi`` is importable, CasADi + IPOPT on the whole non-convex NLP (P2-I / P2-II).

Usage::

    .venv/bin/python benchmarks/bench_mobile.py            # full tables (several minutes)
    .venv/bin/python benchmarks/bench_mobile.py --quick    # short version
    .venv/bin/python benchmarks/bench_mobile.py --out benchmarks/out/ --repeats 9

Prints (1) the preset (T = 50 s, N = 100) in both modes: median wall time of repeated in-process solves,
the ratios to the fast method and the final average secrecy rate; (2) the slot-scaling table for
T = 100 s with N = 100..2000 (slot 1 s .. 0.05 s) and the fitted exponent of time ~ N^k for the fast
method; writes ``mobile_scaling.png`` (log-log) and ``mobile_bench.json`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from uav_secrecy import load_scenario
from uav_secrecy.mobile import solve_mobile
from uav_secrecy.trajectory import TrajectoryProblem
from uav_secrecy.trajectory import fast

sys.path.insert(0, str(Path(__file__).resolve().parent))
from peers import casadi_solve  # noqa: E402  (the independent CasADi + IPOPT peer)

MODES = ("non-colluding", "colluding")


# --------------------------------------------------------------------------- #
# Timing helpers
# --------------------------------------------------------------------------- #
def _timed(fn, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def _scenario(T: float, slot: float):
    return load_scenario("paper").with_overrides({"mission.duration_s": T, "mission.slot_s": slot})


def run_case(T, slot, mode, methods, repeats, ref_repeats, casadi_limit, tol=1e-5):
    sc = _scenario(T, slot)
    row = {"T": T, "slot": slot, "N": sc.mission.num_slots, "mode": mode}
    for method in methods:
        if method == "casadi":
            prob = TrajectoryProblem.from_scenario(sc, mode=mode)
            t, (obj, ok, msg) = _timed(lambda: casadi_solve(prob, time_limit=casadi_limit),
                                       1 if row["N"] > 400 else max(1, min(repeats, 3)))
            row["casadi"] = {"time_s": t, "objective": obj, "success": ok, "message": msg}
        else:
            reps = repeats if method == "fast" else ref_repeats
            t, res = _timed(lambda: solve_mobile(sc, mode=mode, method=method, tol=tol, init="fhf"), reps)
            row[method] = {"time_s": t, "objective": res.average_secrecy_rate_bps_hz, "success": res.status == 0,
                           "iterations": res.iterations, "message": res.message}
    return row


def time_breakdown(sc, mode, repeats, tol):
    """AO wall time vs time inside ``fast.sca_step`` and its IPM iteration counts (median run)."""
    import re

    from uav_secrecy import mobile

    steps, iters = [], []

    def counted(problem, traj, power):
        st = fast.sca_step(problem, traj, power)
        steps.append(st.solve_time_s)
        m = re.search(r"after (\d+) iterations", st.message)
        iters.append(int(m.group(1)) if m else 0)
        return st

    mobile.register_method("fast-counted", counted)
    runs = []
    for _ in range(repeats):
        steps.clear()
        iters.clear()
        res = solve_mobile(sc, mode=mode, method="fast-counted", tol=tol, init="fhf")
        runs.append((res.wall_time_s, sum(steps), sum(iters), len(steps), res.iterations))
    runs.sort()
    total, sca, its, nsteps, ao = runs[len(runs) // 2]
    return {"total_s": total, "sca_s": sca, "ao_iterations": ao, "ipm_per_step": its / max(nsteps, 1),
            "per_ipm_iteration_s": sca / max(its, 1)}


def _fmt(entry):
    if entry is None:
        return f"{'-':>10} {'-':>9}"
    flag = "" if entry.get("success", True) else "!"
    return f"{entry['time_s'] * 1e3:9.1f}{flag:1s} {entry['objective']:9.5f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "out"), help="output directory")
    ap.add_argument("--quick", action="store_true", help="fewer repeats and sizes")
    ap.add_argument("--repeats", type=int, default=None, help="repeats of the fast solve (median)")
    ap.add_argument("--tol", type=float, default=1e-5,
                    help="AO tolerance of solve_mobile for both SCA methods (bps/Hz; default 1e-5)")
    ap.add_argument("--no-casadi", action="store_true", help="skip CasADi + IPOPT even if installed")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    repeats = args.repeats or (5 if args.quick else 15)
    try:
        import casadi  # noqa: F401
        have_casadi = not args.no_casadi
    except ImportError:
        have_casadi = False
    t0 = time.perf_counter()
    fast.warmup()
    print(f"numba warm-up (compile or cache load): {time.perf_counter() - t0:.2f} s")
    peers = ["casadi"] if have_casadi else []

    print(f"\n== Preset (T = 50 s, N = 100), whole AO solve from fly-hover-fly (tol {args.tol:g}); median wall time ==")
    print(f"{'mode':15s} {'method':10s} {'time ms':>10s} {'rate':>9s} {'x fast':>8s}")
    preset_rows = []
    for mode in MODES:
        row = run_case(50.0, 0.5, mode, ["fast", "reference", *peers], repeats, 1 if args.quick else 3, 120, args.tol)
        preset_rows.append(row)
        tf = row["fast"]["time_s"]
        for m in ("fast", "reference", *peers):
            print(f"{mode:15s} {m:10s} {_fmt(row[m])} {row[m]['time_s'] / tf:8.1f}")

    print("\n== Where the time goes (preset, fast method, median of the repeats) ==")
    breakdown = {}
    for mode in MODES:
        breakdown[mode] = time_breakdown(_scenario(50.0, 0.5), mode, repeats, args.tol)
        b = breakdown[mode]
        print(f"{mode:15s} AO total {b['total_s'] * 1e3:6.1f} ms, in fast.sca_step {b['sca_s'] * 1e3:6.1f} ms, "
              f"{b['ao_iterations']} AO iterations, {b['ipm_per_step']:.1f} IPM iterations/step, "
              f"{b['per_ipm_iteration_s'] * 1e6:.0f} us per IPM iteration")

    if not args.quick:
        print("\n== Peer case T = 200 s, 0.5 s slots (N = 400) ==")
        for mode in MODES:
            row = run_case(200.0, 0.5, mode, ["fast", *peers, "reference"], max(3, repeats // 3), 1, 120, args.tol)
            preset_rows.append(row)
            tf = row["fast"]["time_s"]
            for m in ("fast", *peers, "reference"):
                print(f"{mode:15s} {m:10s} {_fmt(row[m])} {row[m]['time_s'] / tf:8.1f}")

    sizes = [100, 400, 1000] if args.quick else [100, 200, 400, 1000, 2000]
    print("\n== Slot scaling (T = 100 s, slot = T/N); median wall time ms / rate ==")
    print(f"{'N':>5s} {'mode':15s} {'fast':>20s} {'casadi':>20s} {'reference':>20s}")
    scaling = []
    for N in sizes:
        for mode in MODES:
            methods = ["fast"]
            if have_casadi and not (mode == "colluding" and N > 400) and not (args.quick and N > 400):
                methods.append("casadi")
            if N <= 100 or (N <= 400 and not args.quick):
                methods.append("reference")
            reps = repeats if N <= 400 else max(3, repeats // 3)
            row = run_case(100.0, 100.0 / N, mode, methods, reps, 1, 60, args.tol)
            scaling.append(row)
            print(f"{N:5d} {mode:15s} {_fmt(row.get('fast'))} {_fmt(row.get('casadi'))} {_fmt(row.get('reference'))}")
    print("\nfitted exponent k of time ~ N^k (fast method, least squares in log-log over N):")
    fits = {}
    for mode in MODES:
        ns = np.array([r["N"] for r in scaling if r["mode"] == mode], float)
        ts = np.array([r["fast"]["time_s"] for r in scaling if r["mode"] == mode], float)
        k, _ = np.polyfit(np.log(ns), np.log(ts), 1)
        its = [r["fast"]["iterations"] for r in scaling if r["mode"] == mode]
        tper = ts / np.maximum(its, 1)
        k_it, _ = np.polyfit(np.log(ns), np.log(tper), 1)
        fits[mode] = {"k_total": float(k), "k_per_AO_iteration": float(k_it), "AO_iterations": its}
        print(f"  {mode:15s} k = {k:.3f}   (per AO iteration k = {k_it:.3f}; AO iterations {its})")

    (out / "mobile_bench.json").write_text(json.dumps({"preset": preset_rows, "scaling": scaling, "fits": fits,
                                                      "breakdown": breakdown},
                                                     indent=2, default=float))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4.2))
        for mode, ls in zip(MODES, ("-", "--")):
            for method, color in (("fast", "C0"), ("casadi", "C1"), ("reference", "C2")):
                pts = [(r["N"], r[method]["time_s"]) for r in scaling if r["mode"] == mode and method in r]
                if pts:
                    n, t = zip(*pts)
                    ax.loglog(n, t, ls, marker="o", color=color, label=f"{method} ({mode})")
        ax.set_xlabel("slots N")
        ax.set_ylabel("wall time of the whole solve (s)")
        ax.set_title("Mobile AO solve, T = 100 s")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "mobile_scaling.png", dpi=120)
        print(f"\nwrote {out / 'mobile_scaling.png'} and {out / 'mobile_bench.json'}")
    except ImportError:
        print(f"\nmatplotlib missing: wrote {out / 'mobile_bench.json'} only")
    return 0


if __name__ == "__main__":
    sys.exit(main())

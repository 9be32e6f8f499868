"""The channel models side by side on the preset (T = 50 s, N = 100): mobile solve time, rate against CasADi +
IPOPT, and the certificate's gap at a fixed time budget.

For free space and the probabilistic-LoS channel in each environment, both eavesdropper modes:

* the whole AO solve (``solve_mobile``, warm, in-process), from the paper's fly-hover-fly start and with the
  default multi-start: median wall time over ``--repeats`` rounds and the ratio to free space (each round solves
  every channel once, in turn, so that all see the same machine: its speed drifts by up to 2x within minutes);
* CasADi + IPOPT on the whole non-convex NLP from the same fly-hover-fly start (``peers.casadi_solve``, an
  independent transcription of each law; needs ``casadi``): its rate and the relative difference of ours;
* the certified upper bound of the default plan with ``--bound-time`` seconds (``solve_mobile(bound=True)``):
  the gap and the bound's time.

Usage::

    .venv/bin/python benchmarks/bench_channels.py [--repeats 9] [--bound-time 10] [--no-casadi] [--no-bound]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from uav_secrecy import load_scenario  # noqa: E402
from uav_secrecy.mobile import solve_mobile  # noqa: E402
from uav_secrecy.trajectory import TrajectoryProblem, fast  # noqa: E402

CHANNELS = (None, "suburban", "urban", "dense-urban", "highrise-urban")
MODES = ("non-colluding", "colluding")


def _scenario(environment: str | None):
    sc = load_scenario("paper").with_overrides({"mission.duration_s": 50.0})
    if environment is None:
        return sc
    return sc.with_overrides({"channel.model": "probabilistic-los", "channel.environment": environment})


def _interleaved_medians(solves: dict, repeats: int) -> dict:
    """``{name: (median wall time, last result)}``: ``repeats`` rounds, each calling every solve once in turn."""
    times = {name: [] for name in solves}
    last = {}
    for _ in range(repeats):
        for name, fn in solves.items():
            t0 = time.perf_counter()
            last[name] = fn()
            times[name].append(time.perf_counter() - t0)
    return {name: (statistics.median(times[name]), last[name]) for name in solves}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--bound-time", type=float, default=10.0)
    ap.add_argument("--no-casadi", action="store_true")
    ap.add_argument("--no-bound", action="store_true")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows as JSON here")
    args = ap.parse_args(argv)
    try:
        from peers import casadi_solve
        import casadi  # noqa: F401
        have_casadi = not args.no_casadi
    except ImportError:
        have_casadi = False
    fast.warmup()
    rows = []
    scenarios = {env: _scenario(env) for env in CHANNELS}
    timed = {}
    for mode in MODES:
        solves = {(env, init): (lambda sc=scenarios[env], init=init: solve_mobile(sc, "proposed", mode, init=init))
                  for env in CHANNELS for init in ("fhf", "multistart")}
        for fn in solves.values():
            fn()   # warm: compile or load every kernel, fill the model caches
        for (env, init), value in _interleaved_medians(solves, args.repeats).items():
            timed[(env, mode, init)] = value
    print(f"== Preset T = 50 s (N = 100): AO solve (median of {args.repeats}, warm, in-process), CasADi + IPOPT "
          f"from fly-hover-fly, certificate with {args.bound_time:g} s ==")
    print(f"{'channel':16s} {'mode':14s} {'fhf ms':>8s} {'x free':>7s} {'multi ms':>9s} {'x free':>7s} "
          f"{'rate fhf':>9s} {'rate multi':>10s} {'ipopt':>9s} {'fhf-ipopt':>10s} {'multi-ipopt':>11s} "
          f"{'gap':>7s} {'bound s':>7s}")
    for env in CHANNELS:
        sc = scenarios[env]
        for mode in MODES:
            t_fhf, r_fhf = timed[(env, mode, "fhf")]
            t_ms, r_ms = timed[(env, mode, "multistart")]
            base = (timed[(None, mode, "fhf")][0], timed[(None, mode, "multistart")][0])
            row = {"channel": env or "free-space", "mode": mode, "fhf_s": t_fhf, "multistart_s": t_ms,
                   "fhf_ratio": t_fhf / base[0], "multistart_ratio": t_ms / base[1],
                   "rate_fhf": r_fhf.average_secrecy_rate_bps_hz, "rate_multistart": r_ms.average_secrecy_rate_bps_hz}
            if have_casadi:
                prob = TrajectoryProblem.from_scenario(sc.with_mode(mode))
                row["ipopt"], row["ipopt_success"], _ = casadi_solve(prob)
            if not args.no_bound:
                res = solve_mobile(sc, "proposed", mode, bound=True, bound_time_limit_s=args.bound_time)
                row["gap"], row["bound_s"] = res.gap, res.bound_time_s
            rows.append(row)
            ip = row.get("ipopt")
            rel = (lambda v: f"{(v - ip) / ip:+10.1e}") if ip else (lambda v: f"{'-':>10s}")
            print(f"{row['channel']:16s} {mode:14s} {1e3 * t_fhf:8.1f} {row['fhf_ratio']:7.2f} {1e3 * t_ms:9.1f} "
                  f"{row['multistart_ratio']:7.2f} {row['rate_fhf']:9.5f} {row['rate_multistart']:10.5f} "
                  f"{ip if ip else float('nan'):9.5f} {rel(row['rate_fhf'])} {rel(row['rate_multistart']):>11s} "
                  f"{100 * row.get('gap', float('nan')):6.2f}% {row.get('bound_s', float('nan')):7.2f}", flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

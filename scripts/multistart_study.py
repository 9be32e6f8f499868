#!/usr/bin/env python
"""The default start (init='multistart') against the paper's start (fhf) and the global DP start.

Cases: the preset at the 10 durations of Figs. 9-10 in both modes, and the 50 random topologies of
``scripts/init_study.py`` (same generator). For each: the AO from fhf, from multistart and from the global
start; ``multistart`` must never be below fhf and should match global within 1e-4 (relative). Prints one
row per case and a summary; ``--out FILE.json`` keeps the rows.

    .venv/bin/python scripts/multistart_study.py [--random 50] [--out rows.json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from init_study import DURATIONS, MODES, case_scenario  # noqa: E402

from uav_secrecy.mobile import solve_mobile  # noqa: E402


def _timed(**kw):
    t0 = time.perf_counter()
    res = solve_mobile(**kw)
    return res.average_secrecy_rate_bps_hz, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--random", type=int, default=50)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    keys = [f"preset|{m}|{T}" for m in MODES for T in DURATIONS] + [f"random|{i}|0" for i in range(args.random)]
    solve_mobile(case_scenario(keys[0])[0])   # load the compiled kernels once
    rows = []
    for key in keys:
        sc, mode, _, label = case_scenario(key)
        fhf, tf = _timed(scenario=sc, mode=mode, init="fhf")
        ms, tm = _timed(scenario=sc, mode=mode, init="multistart")
        gl, tg = _timed(scenario=sc, mode=mode, init="global")
        miss = ms < gl * (1 - 1e-4)
        rows.append({"key": key, "label": label, "fhf": fhf, "multistart": ms, "global": gl, "t_fhf_s": tf,
                     "t_multistart_s": tm, "t_global_s": tg, "miss": miss})
        print(f"{label:36s} fhf {fhf:.5f}  multistart {ms:.5f}  global {gl:.5f}   "
              f"{1e3 * tf:5.0f} / {1e3 * tm:5.0f} / {1e3 * tg:5.0f} ms {'MISS' if miss else ''}", flush=True)
    rnd = [r for r in rows if r["key"].startswith("random")]
    pre = [r for r in rows if r["key"].startswith("preset")]
    print(f"\nmultistart within 1e-4 of global: {sum(not r['miss'] for r in rnd)}/{len(rnd)} random topologies, "
          f"{sum(not r['miss'] for r in pre)}/{len(pre)} preset cases; below fhf: "
          f"{sum(r['multistart'] < r['fhf'] - 1e-12 for r in rows)}; better than fhf by > 1e-4: "
          f"{sum(r['multistart'] > r['fhf'] * (1 + 1e-4) for r in rows)}")
    ratio = [r["t_multistart_s"] / r["t_fhf_s"] for r in rows]
    print(f"time multistart / fhf: median {statistics.median(ratio):.1f}x, max {max(ratio):.1f}x; medians "
          f"{1e3 * statistics.median(r['t_fhf_s'] for r in rows):.0f} / "
          f"{1e3 * statistics.median(r['t_multistart_s'] for r in rows):.0f} / "
          f"{1e3 * statistics.median(r['t_global_s'] for r in rows):.0f} ms (fhf / multistart / global)")
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()

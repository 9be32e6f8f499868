"""Speed of the cooperative-jamming design: the joint solve against the single-UAV solve and CasADi + IPOPT.

The preset with the jammer of ``paper-jammer`` (T = 50 s, N = 100), both modes, receivers that do not (c = 0) and
that do (c = 1) cancel the jamming; warm, in-process, the paper's fly-hover-fly start (``init="fhf"``):

* ``single``: ``solve_mobile`` of the scenario without the jammer (the transmitter alone);
* ``joint``: ``solve_mobile`` with the jammer, scheme ``proposed`` (it solves the single-UAV problem first, then
  the joint design from two starts), the whole call;
* ``ipopt``: CasADi + IPOPT on the joint NLP (``benchmarks/peers_jamming.py``) from the start of the joint design's
  first alternating optimisation (the solver call alone; building the NLP excluded), when CasADi is installed.

Median wall times of ``--repeats`` rounds (the three taken in turn each round), the ratios joint / single and
ipopt / joint, and the rates (bps/Hz). Usage::

    .venv/bin/python benchmarks/bench_jamming.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

MODES = ("non-colluding", "colluding")


def _scenarios(mode: str, cancel: bool):
    from uav_secrecy import load_scenario

    jammed = load_scenario("paper-jammer").with_overrides({"nodes.eavesdropper_mode": mode,
                                                           "jammer.receivers_cancel_jamming": cancel})
    return jammed.without_jammer(), jammed


def _timed(call):
    t0 = time.perf_counter()
    out = call()
    return time.perf_counter() - t0, out


def _first_start(jammed, mode):
    """The joint design's first alternating-optimisation start (captured from the design)."""
    from uav_secrecy import jamming_design
    from uav_secrecy.mobile import solve_mobile

    captured = []
    run = jamming_design._AO.run

    def spy(self, q, p, qj, pj):
        captured.append((q.copy(), p.copy(), qj.copy(), pj.copy()))
        return run(self, q, p, qj, pj)

    jamming_design._AO.run = spy
    try:
        solve_mobile(jammed, mode=mode, init="fhf")
    finally:
        jamming_design._AO.run = run
    return captured[0]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    from uav_secrecy.jamming import JammingProblem
    from uav_secrecy.mobile import solve_mobile

    have_ipopt = importlib.util.find_spec("casadi") is not None
    if have_ipopt:
        from peers_jamming import casadi_jamming_solve
    print(f"== Cooperative jamming, preset + jammer (T = 50 s, N = 100), init fhf; median of {args.repeats} rounds "
          "(wall ms) ==")
    print(f"{'mode':<14} {'c':>2} {'single':>8} {'joint':>8} {'ipopt':>8} {'joint/single':>12} {'ipopt/joint':>11} "
          f"{'rate single':>11} {'rate joint':>10} {'rate ipopt':>10}")
    for mode in MODES:
        for cancel in (False, True):
            alone, jammed = _scenarios(mode, cancel)
            solve_mobile(alone, mode=mode, init="fhf")      # warm: compiled kernels, layouts
            solve_mobile(jammed, mode=mode, init="fhf")
            start = _first_start(jammed, mode) if have_ipopt else None
            jp = JammingProblem.from_scenario(jammed, mode=mode)
            times = {"single": [], "joint": [], "ipopt": []}
            rates = {}
            for _ in range(args.repeats):
                t, r = _timed(lambda: solve_mobile(alone, mode=mode, init="fhf"))
                times["single"].append(t)
                rates["single"] = r.average_secrecy_rate_bps_hz
                t, r = _timed(lambda: solve_mobile(jammed, mode=mode, init="fhf"))
                times["joint"].append(t)
                rates["joint"] = r.average_secrecy_rate_bps_hz
                if have_ipopt:
                    peer = casadi_jamming_solve(jp.transmitter, jp.jammer, cancel=cancel,
                                                min_separation=jp.min_separation, start=start)
                    times["ipopt"].append(peer.wall_time_s)
                    rates["ipopt"] = peer.average_secrecy_rate_bps_hz
            med = {k: statistics.median(v) * 1e3 if v else float("nan") for k, v in times.items()}
            print(f"{mode:<14} {int(cancel):>2} {med['single']:8.1f} {med['joint']:8.1f} {med['ipopt']:8.1f} "
                  f"{med['joint'] / med['single']:12.2f} {med['ipopt'] / med['joint']:11.2f} "
                  f"{rates['single']:11.5f} {rates['joint']:10.5f} {rates.get('ipopt', float('nan')):10.5f}")
    if not have_ipopt:
        print("(CasADi is not installed: pip install -e \".[bench]\" for the IPOPT column)")


if __name__ == "__main__":
    main()

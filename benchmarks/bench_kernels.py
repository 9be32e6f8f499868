"""Speed of the certificate's two hot kernels alone, optionally against another source tree.

* ``refined_bound_rect`` (``bounds.rewards``): the reward bound of one box with its branch and bound, on
  40 000 random boxes of the preset's geometry (T = 50 s, both modes), at the depth of the first level (3)
  and of every later one (1).
* ``dp_pass`` (``bounds.kernels``): one DP pass over 84 slots of 36 x 12 x 46-cell windows (the shape of the
  finest level of non-colluding T = 42 s at ``--time-limit 2``), with one-step moves (``V/h = 2.3``, one
  layer up, two down) and with the moves of a 16-slot chain (``V/h = 36.6``, 16 up, 24 down).

The inputs are drawn from fixed seeds, so both trees get the same ones; each kernel is timed as the best of
``--rounds`` runs after a warm-up call. With ``--old-src`` two warm worker processes (one per tree, one
thread each) take the rounds in turn, old then new, so that both see the same machine (its speed drifts by
up to 2x within minutes), and the ratio new/old of the best times is printed with the largest difference
of the outputs (``max |rel diff|``).

Usage::

    git worktree add /tmp/old <commit>
    .venv/bin/python benchmarks/bench_kernels.py [--old-src /tmp/old/src] [--rounds 7]
    BENCH_ENVIRONMENT=urban .venv/bin/python benchmarks/bench_kernels.py   # the probabilistic-LoS channel
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _cases() -> list[tuple[str, object]]:
    """(name, run) per kernel: ``run()`` calls the kernel once on its fixed inputs and returns its output."""
    from numba import njit

    from uav_secrecy import load_scenario
    from uav_secrecy.bounds.api import _problem_for
    from uav_secrecy.bounds.dp import Grid
    from uav_secrecy.bounds.geometry import _offsets, _widths
    from uav_secrecy.bounds.kernels import dp_pass
    from uav_secrecy.bounds.rewards import refined_bound_rect

    import inspect

    if "law" in inspect.signature(refined_bound_rect.py_func).parameters:   # the gain law as a record
        @njit(cache=False)
        def rewards(cx, cy, cz, h, hz, recv, eav, colluding, law, nu, pmax, depth, out):
            for i in range(cx.shape[0]):
                out[i] = refined_bound_rect(cx[i], cy[i], cz[i], h, h, hz, recv, eav, colluding, law, nu, pmax,
                                            2e-3, depth)

        def law_of(grid):
            return (grid.law,)
    else:   # a tree from before the channel models: (alpha, rho)
        @njit(cache=False)
        def rewards(cx, cy, cz, h, hz, recv, eav, colluding, alpha, rho, nu, pmax, depth, out):
            for i in range(cx.shape[0]):
                out[i] = refined_bound_rect(cx[i], cy[i], cz[i], h, h, hz, recv, eav, colluding, alpha, rho, nu,
                                            pmax, 2e-3, depth)

        def law_of(grid):
            return (grid.problem.alpha, grid.problem.rho)

    cases = []
    sc = load_scenario("paper")
    environment = os.environ.get("BENCH_ENVIRONMENT")
    if environment:   # the probabilistic-LoS channel of this environment (trees with channel models)
        sc = sc.with_overrides({"channel.model": "probabilistic-los", "channel.environment": environment})
    for mode in ("non-colluding", "colluding"):
        _, pr = _problem_for(sc, mode, 50.0, "proposed", 200.0)
        grid = Grid.build(pr, 0.05)
        for h, hz, depth in ((0.05, 0.04, 1), (0.2, 0.16, 3)):
            rng = np.random.default_rng(0)
            n = 40_000
            cx, cy, cz = rng.uniform(-3, 1, n), rng.uniform(-1, 8, n), rng.uniform(1.5, 2.5, n)
            out = np.empty(n)
            args = (cx, cy, cz, h, hz, grid.recv, grid.eav, grid.colluding, *law_of(grid), grid.nu, grid.pmax,
                    depth, out)
            cases.append((f"refined_bound_rect {mode} {100 * h:g} x {100 * hz:g} m depth {depth}",
                          lambda args=args: (rewards(*args), args[-1])[1]))
    rng = np.random.default_rng(1)
    n_slots, nx, ny, nz = 84, 36, 12, 46
    win = np.zeros((n_slots, 6), dtype=np.int64)
    win[:, 0] = np.arange(n_slots) * 2          # the windows drift along x, as along a straight flight
    win[:, 1] = rng.integers(0, 2, n_slots)
    win[:, 2] = rng.integers(0, 3, n_slots)
    win[:, 3:] = (nx, ny, nz)
    offs = _offsets(win)
    total = int(offs[-1])
    active = rng.random(total) < 0.6
    rew = rng.uniform(0.0, 2.0, total)
    for name, v_over_h, du, dd in (("dp_pass one-step (V/h 2.3, +1/-2 layers)", 2.3, 1, 2),
                                   ("dp_pass 16-slot chain (V/h 36.6, +16/-24 layers)", 36.6, 16, 24)):
        W = _widths(v_over_h)
        vals = np.empty(total)
        tmp = np.empty(nx * ny * nz)
        cases.append((name, lambda W=W, du=du, dd=dd, vals=vals, tmp=tmp:
                      (dp_pass(win, offs, active, rew, W, du, dd, True, vals, tmp), vals)[1]))
    return cases


def _time_round(cases) -> list[float]:
    out = []
    for _, run in cases:
        t0 = time.perf_counter()
        run()
        out.append(time.perf_counter() - t0)
    return out


def _serve() -> None:
    """Worker: warm the kernels, send their outputs' file, then time one round per line read."""
    cases = _cases()
    outputs = {str(i): np.array(run(), copy=True) for i, (_, run) in enumerate(cases)}
    path = sys.argv[2]
    np.savez(path, **outputs)
    print(json.dumps([name for name, _ in cases]), flush=True)
    for _ in sys.stdin:
        print(json.dumps(_time_round(cases)), flush=True)


class _Worker:
    def __init__(self, src: str, out: Path) -> None:
        env = dict(os.environ, PYTHONPATH=src, NUMBA_NUM_THREADS="1")
        self.proc = subprocess.Popen([sys.executable, __file__, "--serve", str(out)], env=env, text=True,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.names = json.loads(self.proc.stdout.readline())

    def round(self) -> list[float]:
        self.proc.stdin.write("go\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def main() -> None:
    if len(sys.argv) > 2 and sys.argv[1] == "--serve":
        _serve()
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old-src", help="the src/ directory of the tree to compare against")
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    if not args.old_src:
        cases = _cases()
        for _, run in cases:
            run()
        best = np.min([_time_round(cases) for _ in range(args.rounds)], axis=0)
        for (name, _), t in zip(cases, best):
            print(f"{name:<60} {1e3 * t:8.1f} ms")
        return
    tmp = Path(os.environ.get("TMPDIR", "/tmp"))
    old_file, new_file = tmp / "bench_kernels_old.npz", tmp / "bench_kernels_new.npz"
    old = _Worker(str(Path(args.old_src).resolve()), old_file)
    new = _Worker(str(ROOT / "src"), new_file)
    t_old, t_new = [], []
    for _ in range(args.rounds):
        t_old.append(old.round())
        t_new.append(new.round())
    old.close()
    new.close()
    b_old, b_new = np.min(t_old, axis=0), np.min(t_new, axis=0)
    old_vals, new_vals = np.load(old_file), np.load(new_file)
    for i, name in enumerate(new.names):
        a, b = old_vals[str(i)], new_vals[str(i)]
        fin = np.isfinite(a) | np.isfinite(b)
        same = bool(np.array_equal(np.isfinite(a), np.isfinite(b)))
        diff = float(np.max(np.abs(a[fin] - b[fin]) / (1.0 + np.abs(a[fin])))) if same and fin.any() else float("nan")
        print(f"{name:<60} old {1e3 * b_old[i]:8.1f} ms  new {1e3 * b_new[i]:8.1f} ms  new/old "
              f"{b_new[i] / b_old[i]:5.2f}  max |rel diff| {diff:.1e}")


if __name__ == "__main__":
    main()

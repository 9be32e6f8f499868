"""Speed of the certificate's two hot kernels alone, optionally against another source tree.

* ``refined_bound_rect`` (``bounds.rewards``): the reward bound of one box with its branch and bound, on
  40 000 random boxes of the preset's geometry (T = 50 s, both modes), at the depth of the first level (3)
  and of every later one (1).
* ``dp_pass`` (``bounds.kernels``): one DP pass over 84 slots of 36 x 12 x 46-cell windows (the shape of the
  finest level of non-colluding T = 42 s at ``--time-limit 2``), with one-step moves (``V/h = 2.3``, one
  layer up, two down) and with the moves of a 16-slot chain (``V/h = 36.6``, 16 up, 24 down).

The inputs are drawn from fixed seeds, so both trees get the same ones; each kernel is timed as the best of
``--repeats`` runs after a warm-up call. With ``--old-src`` every figure is measured on both trees in turn
(a worker process each, the old one first) and the ratio new/old is printed with whether the outputs are
equal (``max |rel diff|``).

Usage::

    git worktree add /tmp/old <commit>
    .venv/bin/python benchmarks/bench_kernels.py [--old-src /tmp/old/src] [--repeats 5]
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


def _reward_cases():
    from uav_secrecy import load_scenario
    from uav_secrecy.bounds.api import _problem_for
    from uav_secrecy.bounds.dp import Grid

    sc = load_scenario("paper")
    for mode in ("non-colluding", "colluding"):
        _, pr = _problem_for(sc, mode, 50.0, "proposed", 200.0)
        grid = Grid.build(pr, 0.05)
        for h, hz, depth in ((0.05, 0.04, 1), (0.2, 0.16, 3)):
            yield f"refined_bound_rect {mode} {100 * h:g} x {100 * hz:g} m depth {depth}", pr, grid, h, hz, depth


def _time_rewards(repeats: int) -> list[tuple[str, float, np.ndarray]]:
    from numba import njit

    from uav_secrecy.bounds.rewards import refined_bound_rect

    @njit(cache=False)
    def run(cx, cy, cz, h, hz, recv, eav, colluding, alpha, rho, nu, pmax, depth, out):
        for i in range(cx.shape[0]):
            out[i] = refined_bound_rect(cx[i], cy[i], cz[i], h, h, hz, recv, eav, colluding, alpha, rho, nu, pmax,
                                        2e-3, depth)

    rows = []
    for name, pr, grid, h, hz, depth in _reward_cases():
        rng = np.random.default_rng(0)
        n = 40_000
        cx, cy, cz = rng.uniform(-3, 1, n), rng.uniform(-1, 8, n), rng.uniform(1.5, 2.5, n)
        out = np.empty(n)
        args = (cx, cy, cz, h, hz, grid.recv, grid.eav, grid.colluding, pr.alpha, pr.rho, grid.nu, grid.pmax, depth, out)
        run(*args)
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            run(*args)
            best = min(best, time.perf_counter() - t0)
        rows.append((name, best, out.copy()))
    return rows


def _time_passes(repeats: int) -> list[tuple[str, float, np.ndarray]]:
    from uav_secrecy.bounds.geometry import _offsets, _widths
    from uav_secrecy.bounds.kernels import dp_pass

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
    rows = []
    for name, v_over_h, du, dd in (("dp_pass one-step (V/h 2.3, +1/-2 layers)", 2.3, 1, 2),
                                   ("dp_pass 16-slot chain (V/h 36.6, +16/-24 layers)", 36.6, 16, 24)):
        W = _widths(v_over_h)
        vals = np.empty(total)
        tmp = np.empty(nx * ny * nz)
        dp_pass(win, offs, active, rew, W, du, dd, True, vals, tmp)
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            dp_pass(win, offs, active, rew, W, du, dd, True, vals, tmp)
            best = min(best, time.perf_counter() - t0)
        rows.append((name, best, vals.copy()))
    return rows


def _measure(repeats: int) -> list[tuple[str, float, np.ndarray]]:
    return _time_rewards(repeats) + _time_passes(repeats)


def _worker(src: str, repeats: int, out: Path) -> list[dict]:
    env = dict(os.environ, PYTHONPATH=src, NUMBA_NUM_THREADS="1")
    code = ("import sys, numpy as np; sys.path.insert(0, %r); import bench_kernels as b; "
            "rows = b._measure(%d); np.savez(%r, **{str(i): r[2] for i, r in enumerate(rows)}); "
            "import json; print(json.dumps([[r[0], r[1]] for r in rows]))") % (str(Path(__file__).parent), repeats,
                                                                              str(out))
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old-src", help="the src/ directory of the tree to compare against")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    if not args.old_src:
        for name, t, _ in _measure(args.repeats):
            print(f"{name:<60} {1e3 * t:8.1f} ms")
        return
    tmp = Path(os.environ.get("TMPDIR", "/tmp"))
    old_file, new_file = tmp / "bench_kernels_old.npz", tmp / "bench_kernels_new.npz"
    old = _worker(str(Path(args.old_src).resolve()), args.repeats, old_file)
    new = _worker(str(ROOT / "src"), args.repeats, new_file)
    old_vals, new_vals = np.load(old_file), np.load(new_file)
    for i, ((name, t_old), (_, t_new)) in enumerate(zip(old, new)):
        a, b = old_vals[str(i)], new_vals[str(i)]
        fin = np.isfinite(a) | np.isfinite(b)
        same = bool(np.array_equal(np.isfinite(a), np.isfinite(b)))
        diff = float(np.max(np.abs(a[fin] - b[fin]) / (1.0 + np.abs(a[fin])))) if same and fin.any() else float("nan")
        print(f"{name:<60} old {1e3 * t_old:8.1f} ms  new {1e3 * t_new:8.1f} ms  new/old {t_new / t_old:5.2f}  "
              f"max |rel diff| {diff:.1e}")


if __name__ == "__main__":
    main()

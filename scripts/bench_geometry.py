#!/usr/bin/env python
"""Benchmark: the static contact search, exhaustive and windowed side by side, and the NumPy reference.

Usage:
    python scripts/bench_geometry.py [--arch cpu|cuda] [--batches 64,512,8192,32000]
        [--points 300,1200] [--numpy-max-poses 256] [--repeat 3]

Profiles: S1002 on UIC60 at 1:40 (Manchester benchmark layout, shipped in profiles/); random poses
|y| <= 10 mm, |yaw| <= 20 mrad (seeded). For every (n, B) it times the exhaustive search
(ContactOptions(search="exhaustive"): every wheel point at every roll evaluation, the search
before issue 12) and the windowed one (the default; docs/geometry.md, "Windowed search") on the
same poses, alternating the two, best of --repeat each, compile excluded (one warm-up call per n
and search). Columns: poses/s of each and their ratio; "cores": CPU time / wall time of the
windowed run (about 2 on this 2-core machine when both cores work; a batch of <= 512 poses ran on
one before block_dim=1); the share of poses the windowed search solved again exhaustively (its
global check failed) and the share whose roll is bit-identical to the exhaustive one; the NumPy
reference's poses/s on the first min(B, --numpy-max-poses) poses (measured once per n, at the
first B) and the windowed search's ratio to it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

# This tree's package, not the installed one (worktree comparisons: docs/validation.md).
ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from taichi_wr import _runtime  # noqa: E402
from taichi_wr.geometry import ContactOptions, solve_static  # noqa: E402
from taichi_wr.layout import TrackLayout, build_contact_model  # noqa: E402
from taichi_wr.profiles import read_profile  # noqa: E402


def timed(fn):
    """(wall s, CPU s of this process's threads, result) of one call."""
    c0, t0 = time.process_time(), time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, time.process_time() - c0, out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Static contact search: exhaustive vs windowed, and NumPy")
    parser.add_argument("--arch", choices=("cpu", "cuda"), default="cpu")
    parser.add_argument("--batches", default="64,512,8192,32000")
    parser.add_argument("--points", default="300,1200")
    parser.add_argument("--numpy-max-poses", type=int, default=256)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    _runtime.init(args.arch)
    wheel = read_profile(ROOT / "profiles" / "MBench_S1002_v3.prw")
    rail = read_profile(ROOT / "profiles" / "MBench_UIC60_v3.prr")
    layout = TrackLayout(rail_cant=None)
    batches = [int(b) for b in args.batches.split(",")]
    points = [int(n) for n in args.points.split(",")]
    rng = np.random.default_rng(2011)
    b_max = max(batches)
    y_all = rng.uniform(-0.010, 0.010, b_max)
    yaw_all = rng.uniform(-0.020, 0.020, b_max)
    exhaustive, windowed = ContactOptions(search="exhaustive"), ContactOptions()
    print(f"arch={args.arch}  S1002/UIC60 1:40, random poses |y|<=10 mm |yaw|<=20 mrad, best of {args.repeat}, "
          "exhaustive and windowed alternating")
    print(f"{'n':>5} {'B':>6} {'exhaustive/s':>12} {'windowed/s':>11} {'ratio':>6} {'cores':>5} {'resolved':>8} "
          f"{'roll bit-id':>11} {'numpy/s':>8} {'win/numpy':>9}")
    rows = []
    for n in points:
        model = build_contact_model(wheel, wheel, rail, rail, layout, n_points=n)
        t0 = time.perf_counter()
        for opts in (exhaustive, windowed):
            solve_static(model, y_all[:4], yaw_all[:4], opts)  # compile (or load the offline cache)
        compile_s = time.perf_counter() - t0
        np_rate = None
        for b in batches:
            y, yaw = y_all[:b], yaw_all[:b]
            t_ex, t_wi, c_wi = np.inf, np.inf, np.inf
            res_ex = res_wi = None
            for _ in range(args.repeat):
                wall, _cpu, res_ex = timed(lambda: solve_static(model, y, yaw, exhaustive))
                t_ex = min(t_ex, wall)
                wall, cpu, res_wi = timed(lambda: solve_static(model, y, yaw, windowed))
                if wall < t_wi:
                    t_wi, c_wi = wall, cpu
            if np_rate is None and args.numpy_max_poses > 0:
                nb = min(b, args.numpy_max_poses)
                wall, _cpu, res_np = timed(lambda: solve_static(model, y[:nb], yaw[:nb], exhaustive, backend="numpy"))
                np_rate = nb / wall
                d_roll = float(np.max(np.abs(res_np.roll - res_ex.roll[:nb])))
            ex_rate, wi_rate = b / t_ex, b / t_wi
            rows.append((n, b, ex_rate, wi_rate))
            np_cols = f"{np_rate:8.0f} {wi_rate / np_rate:9.0f}" if np_rate else f"{'-':>8} {'-':>9}"
            print(f"{n:5d} {b:6d} {ex_rate:12.0f} {wi_rate:11.0f} {wi_rate / ex_rate:6.2f} {c_wi / t_wi:5.2f} "
                  f"{np.mean(res_wi.resolved):8.4f} {np.mean(res_wi.roll == res_ex.roll):11.5f} {np_cols}")
        extra = f"; NumPy vs exhaustive max |d roll| {d_roll:.1e} rad" if np_rate else ""
        print(f"      (n={n}: first calls incl. compile/cache load {compile_s:.2f} s{extra})")
    print("\nratio = windowed poses/s / exhaustive poses/s, both measured above on the same poses.")
    for n, b, ex_rate, wi_rate in rows:
        if b == b_max:
            print(f"B={b} n={n}: exhaustive {ex_rate:.0f} poses/s, windowed {wi_rate:.0f} poses/s, {wi_rate / ex_rate:.2f}x")
    print("exactness on 1e5 poses: scripts/check_geometry_exactness.py")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

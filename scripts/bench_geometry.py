#!/usr/bin/env python
"""Benchmark: the Taichi contact-geometry kernel against the NumPy reference on the same poses.

Usage:
    python scripts/bench_geometry.py [--arch cpu|cuda] [--batches 1,64,1024,8192]
        [--points 300,1200,4800] [--numpy-max-poses 1024] [--repeat 3]

Profiles: S1002 on UIC60 at 1:40 (Manchester benchmark layout, shipped in profiles/); random poses
|y| <= 10 mm, |yaw| <= 20 mrad (seeded). For every (B, n) it prints the Taichi time (best of
--repeat, compile excluded: one warm-up call per n), poses/s, distance-function point evaluations/s
(counted from the roll iterations actually made), the NumPy reference's poses/s and the ratio,
all measured in this one run. NumPy is timed on the first min(B, --numpy-max-poses) poses (its cost
is linear in B, which the B sweep shows); the two backends' rolls are compared on those poses.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from taichi_wr import _runtime
from taichi_wr.geometry import ContactOptions, solve_static
from taichi_wr.layout import TrackLayout, build_contact_model
from taichi_wr.profiles import read_profile

ROOT = Path(__file__).resolve().parent.parent


def point_evaluations(result, n_points: int) -> int:
    """Distance-function evaluations made: residual evaluations x 2 wheels x n, plus the contact scan."""
    per_pose = (result.iterations + 1) * 2 * n_points
    return int(per_pose.sum())


def best_time(fn, repeat: int):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Taichi vs NumPy contact geometry benchmark")
    parser.add_argument("--arch", choices=("cpu", "cuda"), default="cpu")
    parser.add_argument("--batches", default="1,64,1024,8192")
    parser.add_argument("--points", default="300,1200,4800")
    parser.add_argument("--numpy-max-poses", type=int, default=1024)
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
    opts = ContactOptions()
    print(f"arch={args.arch}  S1002/UIC60 1:40, random poses |y|<=10 mm |yaw|<=20 mrad, best of {args.repeat}")
    header = (f"{'B':>6} {'n':>5} {'taichi_s':>9} {'poses/s':>10} {'pt-eval/s':>10} {'ns/pt-eval':>10} "
              f"{'numpy_B':>7} {'numpy poses/s':>13} {'ratio':>7} {'max|d roll|':>11}")
    print(header)
    rows = []
    for n in points:
        model = build_contact_model(wheel, wheel, rail, rail, layout, n_points=n)
        t0 = time.perf_counter()
        solve_static(model, y_all[:4], yaw_all[:4], opts)  # compile (or load the offline cache)
        compile_s = time.perf_counter() - t0
        for b in batches:
            y, yaw = y_all[:b], yaw_all[:b]
            t_ti, res_ti = best_time(lambda: solve_static(model, y, yaw, opts), args.repeat)
            nb = min(b, args.numpy_max_poses)
            t_np, res_np = best_time(lambda: solve_static(model, y[:nb], yaw[:nb], opts, backend="numpy"),
                                     1 if nb * n > 2_000_000 else args.repeat)
            evals = point_evaluations(res_ti, n)
            ti_rate, np_rate = b / t_ti, nb / t_np
            droll = float(np.max(np.abs(res_ti.roll[:nb] - res_np.roll)))
            rows.append((b, n, ti_rate, np_rate))
            print(f"{b:6d} {n:5d} {t_ti:9.4f} {ti_rate:10.0f} {evals / t_ti:10.3g} {1e9 * t_ti / evals:10.2f} "
                  f"{nb:7d} {np_rate:13.1f} {ti_rate / np_rate:7.1f} {droll:11.1e}")
        print(f"       (n={n}: first call incl. compile/cache load {compile_s:.2f} s)")
    print("\nratio = Taichi poses/s / NumPy poses/s, both measured above on the same poses.")
    big = [r for r in rows if r[0] == max(batches)]
    for b, n, ti_rate, np_rate in big:
        print(f"B={b} n={n}: {ti_rate:.0f} poses/s, {ti_rate / np_rate:.1f}x NumPy")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

#!/usr/bin/env python
"""Benchmark: the forces-at-a-pose call (docs/forces.md) per call and per wheelset.

Usage:
    python scripts/bench_forces.py [--arch cpu|cuda] [--batches 4,64,512,4096] [--calls 1000]
        [--cache DIR]

Model: the LMA wheel on 60E1 (the shipped ``scenes/lma_fig9.toml``, built by
:func:`taichi_wr.io.build_model`) with n = 1200 wheel points. Poses near contact: the static
solution lowered by 30-100 um, roll perturbed, |yaw| <= 5 mrad; the B = 4 set is y = 0, +4, -6 and
+10 mm (the last one a flange contact on the left wheel); larger B draw y in +-10 mm. Motion at
100 km/h, rail states with small displacements (10 um), rolls (0.1 mrad) and rates (the flexible-track use).

Measured, in this order, in one process:

* first call: the model's upload to the device (``types.device_model``: the first one also builds
  the Hertz table) and the first ``forces_at_pose`` call (kernel compile; ``--cache DIR`` uses a
  persistent offline cache instead of a fresh empty one, so that this becomes a cache load); the
  kernel modules are imported before, outside the timing;
* per call at each B: (a) ``forces_at_pose`` (the plain call: input checks, the evaluator it keeps
  per model and options, fresh output arrays), (b) one ``ForceEvaluator`` reused (``__call__``,
  input checks on), (c) ``solve_at_pose``
  (geometry only) with the same rail displacements; median and minimum over the calls (``--calls``
  at B = 4, fewer at larger B), and wheelsets/s of (b);
* ``types.UPLOADS.count``: uploads in the process, and the increase over the 1000 calls of (a).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from taichi_wr import _runtime, types
from taichi_wr.io import build_model
from taichi_wr.scene import load_scene
from taichi_wr.types import MOT_CURVATURE, MOT_NCOL, MOT_SPEED, MOT_SPIN, RAIL_STATE_NCOL, C_ANGLE

ROOT = Path(__file__).resolve().parent.parent
SPEED = 27.8  # m/s (100 km/h)


def make_case(model, y, yaw, seed, *, solve):
    """(pose, motion, rails) of B wheelsets near contact: the static solution lowered by 30-100 um."""
    rng = np.random.default_rng(seed)
    n = len(y)
    st = solve(model, y, yaw)
    assert (st.status == 0).all(), st.status_summary()
    pose = np.stack([y, st.dz - rng.uniform(3e-5, 1e-4, n), st.roll + rng.normal(0, 1e-5, n), yaw], axis=1)
    motion = np.zeros((n, MOT_NCOL))
    motion[:, MOT_SPEED] = SPEED
    motion[:, MOT_SPIN] = SPEED / model.layout.r0_mean * (1 + rng.normal(0, 1e-3, n))
    motion[:, 1:5] = rng.normal(0, [0.05, 0.01, 0.02, 0.02], (n, 4))
    motion[:, MOT_CURVATURE] = 1 / 2000
    rails = np.zeros((n, 2, RAIL_STATE_NCOL))
    rails[:, :, :2] = rng.normal(0, 1e-5, (n, 2, 2))
    rails[:, :, 2] = rng.normal(0, 1e-4, (n, 2))
    rails[:, :, 3:] = rng.normal(0, 0.02, (n, 2, 3))
    return np.ascontiguousarray(pose), motion, rails


def per_call(fn, calls: int) -> tuple[float, float]:
    """(median, minimum) seconds of ``calls`` calls of fn, each timed on its own."""
    times = np.empty(calls)
    for i in range(calls):
        t0 = time.perf_counter()
        fn()
        times[i] = time.perf_counter() - t0
    return float(np.median(times)), float(times.min())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="forces-at-a-pose benchmark")
    parser.add_argument("--arch", choices=("cpu", "cuda"), default="cpu")
    parser.add_argument("--batches", default="4,64,512,4096")
    parser.add_argument("--calls", type=int, default=1000, help="calls per measurement at B = 4 (default 1000)")
    parser.add_argument("--cache", default=None, help="offline cache folder (default: a fresh empty one)")
    args = parser.parse_args(argv)
    batches = [int(b) for b in args.batches.split(",")]
    with tempfile.TemporaryDirectory(prefix="taichi_wr_bench_cache_") as fresh:
        _runtime.init(args.arch, offline_cache_dir=args.cache or fresh)
        return run(args, batches)


def run(args, batches) -> int:
    from taichi_wr.forces import ForceEvaluator, forces_at_pose  # noqa: PLC0415
    from taichi_wr.geometry import solve_at_pose, solve_static  # noqa: PLC0415

    scene = load_scene(ROOT / "scenes" / "lma_fig9.toml", ["contact.n_points=1200"])
    model, _layout = build_model(scene)

    # First call: upload, then compile. The B = 4 poses come from the NumPy static solve so that
    # nothing has touched the device before.
    y4, yaw4 = np.array([0.0, 0.004, -0.006, 0.010]), np.array([0.0, 0.002, -0.003, 0.004])
    case4 = make_case(model, y4, yaw4, 4, solve=lambda m, y, yaw: solve_static(m, y, yaw, backend="numpy"))
    import taichi_wr.forces._kernels  # noqa: F401, PLC0415 - module import (Python, ~1 s) is not call time

    uploads0 = types.UPLOADS.count
    t0 = time.perf_counter()
    types.device_model(model)
    t_upload = time.perf_counter() - t0
    t0 = time.perf_counter()
    first = forces_at_pose(model, *case4)
    t_compile = time.perf_counter() - t0
    angles = np.abs(first.field("contact_angle"))[first.valid]
    assert (angles > 0.5).any(), "the B = 4 set must include a flange contact"
    cache = "persistent cache " + args.cache if args.cache else "fresh empty offline cache"
    print(f"arch={args.arch}  LMA on 60E1 (scenes/lma_fig9.toml), n = {model.n_points}, V = {SPEED} m/s, {cache}")
    print(f"B = 4 contacts per wheel {first.n_contacts.tolist()}, largest |contact angle| {angles.max():.3f} rad")
    print(f"first call: upload {t_upload * 1e3:.1f} ms + forces_at_pose (compile + run) {t_compile:.2f} s "
          f"= {t_upload + t_compile:.2f} s; uploads so far {types.UPLOADS.count - uploads0}")
    solve_at_pose(model, y4, case4[0][:, 1], case4[0][:, 2], yaw4)  # compile (c) outside its timing

    header = (f"{'B':>5} {'calls':>5} {'(a) forces_at_pose':>19} {'(b) evaluator':>17} {'(c) solve_at_pose':>18} "
              f"{'(b) wheelsets/s':>15} {'contacts':>8}")
    print("\nper call, median / min [ms]")
    print(header)
    for b in batches:
        if b == 4:
            pose, motion, rails = case4
        else:
            rng = np.random.default_rng(b)
            y, yaw = rng.uniform(-0.010, 0.010, b), rng.uniform(-0.005, 0.005, b)
            pose, motion, rails = make_case(model, y, yaw, b, solve=solve_static)
        calls = max(5, min(args.calls, int(args.calls * 4 / b)))
        ev = ForceEvaluator(model, b)
        up = types.UPLOADS.count
        a = per_call(lambda: forces_at_pose(model, pose, motion, rails), calls)
        da = types.UPLOADS.count - up
        bb = per_call(lambda: ev(pose, motion, rails), calls)
        c = per_call(lambda: solve_at_pose(model, pose[:, 0], pose[:, 1], pose[:, 2], pose[:, 3], rails[:, :, 0],
                                           rails[:, :, 1], rail_roll=rails[:, :, 2]), calls)
        n_cont = int(ev(pose, motion, rails).n_contacts.sum())
        print(f"{b:5d} {calls:5d} {a[0] * 1e3:9.3f} / {a[1] * 1e3:7.3f} {bb[0] * 1e3:8.3f} / {bb[1] * 1e3:6.3f} "
              f"{c[0] * 1e3:8.3f} / {c[1] * 1e3:7.3f} {b / bb[0]:15.3g} {n_cont:8d}")
        if b == 4:
            print(f"      uploads during the {calls} forces_at_pose calls: {da}")
    print(f"\nuploads in this process (types.UPLOADS.count): {types.UPLOADS.count - uploads0} "
          "(one model; the static solves and every call reuse its device copy)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

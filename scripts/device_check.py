#!/usr/bin/env python
"""Device check: the geometry and forces kernels on an accelerator against the NumPy reference, and
their throughput, in one short run (a few minutes on one GPU).

Usage:
    python scripts/device_check.py [--arch cuda|cpu] [--compare 4096] [--batches 8192,65536,1048576]
        [--points 300,1200] [--force-batches 4,65536] [--worlds 1,64,512] [--budget 0.5] [--skip-fleet] [--json FILE]

What it does, in this order (each step prints its rows as soon as they are measured, so a run cut
short by a time limit still reports what it finished):

1. Taichi on ``--arch`` against the NumPy reference on ``--compare`` random S1002/UIC60 poses per
   n (|y| <= 12 mm, so flange contacts are included; |yaw| <= 20 mrad): integer outputs (status,
   contact counts, C1 slot) must be equal, the floats within ``TOLERANCE`` (a GPU's f64 FMA
   contraction changes the last bits; the CPU tests hold 1e-12). Then forces at a pose (Hertz,
   Kalker/SHE) on 256 poses near contact, relative 1e-8.
2. Static throughput (``solve_static``, results copied back to NumPy) at each B and n: poses/s,
   best of 3 after a warm-up call that compiles and uploads the model once.
3. Forces at a pose, one :class:`ForceEvaluator` reused: per-call time and wheelsets/s at each
   ``--force-batches`` B (4 and 65536).
4. Fleet (``--skip-fleet`` to leave out): vehicle-seconds per wall second of W CRH2 cars on the
   rigid track (``scripts/bench_fleet.py``'s measurement).

Exit status: 0 when every comparison passes, 1 when one fails, 2 when the arch cannot start.
``--json FILE`` also writes every row (for ``$OUT`` on a device machine).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))

#: Absolute tolerance [m, rad] of Taichi-vs-NumPy floats on an accelerator (CPU tests: 1e-12).
TOLERANCE = 1e-9
#: Relative tolerance of forces (CPU tests: 1e-10).
FORCE_RTOL = 1e-8


def static_model(n_points: int):
    from taichi_wr.layout import TrackLayout, build_contact_model  # noqa: PLC0415
    from taichi_wr.profiles import read_profile  # noqa: PLC0415

    wheel = read_profile(ROOT / "profiles" / "MBench_S1002_v3.prw")
    rail = read_profile(ROOT / "profiles" / "MBench_UIC60_v3.prr")
    return build_contact_model(wheel, wheel, rail, rail, TrackLayout(rail_cant=None), n_points=n_points)


def compare_static(model, n_poses: int, seed: int) -> dict:
    """Largest Taichi-vs-NumPy differences of the static solve on random poses."""
    from taichi_wr.geometry import ContactOptions, solve_static  # noqa: PLC0415

    rng = np.random.default_rng(seed)
    y, yaw = rng.uniform(-0.012, 0.012, n_poses), rng.uniform(-0.020, 0.020, n_poses)
    opts = ContactOptions()
    a = solve_static(model, y, yaw, opts)
    b = solve_static(model, y, yaw, opts, backend="numpy")
    row = {"poses": n_poses, "flange_poses": int(np.sum(np.abs(a.c1_field("contact_angle")) > 0.5))}
    row["integer_mismatches"] = int(sum(int(np.sum(getattr(a, k) != getattr(b, k)))
                                        for k in ("status", "n_contacts", "c1", "valid")))
    both = (a.status == 0) & (b.status == 0)
    row["max_abs_roll"] = float(np.max(np.abs(a.roll - b.roll)[both], initial=0.0))
    row["max_abs_dz"] = float(np.max(np.abs(a.dz - b.dz)[both], initial=0.0))
    valid = a.valid & b.valid
    row["max_abs_contact"] = float(max(np.max(np.abs(a.contact[k] - b.contact[k])[valid], initial=0.0)
                                       for k in a.contact))
    row["ok"] = bool(row["integer_mismatches"] == 0 and max(row["max_abs_roll"], row["max_abs_dz"],
                                                            row["max_abs_contact"]) <= TOLERANCE)
    return row


def compare_forces(model, n_poses: int, seed: int) -> dict:
    """Largest relative Taichi-vs-NumPy difference of the forces at poses near contact."""
    from bench_forces import make_case  # noqa: PLC0415

    from taichi_wr.forces import forces_at_pose  # noqa: PLC0415
    from taichi_wr.geometry import solve_static  # noqa: PLC0415

    rng = np.random.default_rng(seed)
    y, yaw = rng.uniform(-0.010, 0.010, n_poses), rng.uniform(-0.005, 0.005, n_poses)
    keep = solve_static(model, y, yaw).status == 0  # make_case starts from converged static poses
    y, yaw = y[keep], yaw[keep]
    pose, motion, rails = make_case(model, y, yaw, seed, solve=solve_static)
    a = forces_at_pose(model, pose, motion, rails)
    b = forces_at_pose(model, pose, motion, rails, backend="numpy")
    counts_equal = bool(np.array_equal(a.n_contacts, b.n_contacts))
    scale = np.maximum(np.abs(b.wheelset), 1.0)
    rel = float(np.max(np.abs(a.wheelset - b.wheelset) / scale))
    return {"poses": n_poses, "contacts": int(a.n_contacts.sum()), "counts_equal": counts_equal,
            "max_rel_wheelset_force": rel, "ok": counts_equal and rel <= FORCE_RTOL}


def static_throughput(model, batch: int, repeat: int = 3) -> dict:
    from taichi_wr.geometry import ContactOptions, solve_static  # noqa: PLC0415

    rng = np.random.default_rng(batch)
    y, yaw = rng.uniform(-0.010, 0.010, batch), rng.uniform(-0.020, 0.020, batch)
    opts = ContactOptions()
    solve_static(model, y[:64], yaw[:64], opts)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = solve_static(model, y, yaw, opts)
        best = min(best, time.perf_counter() - t0)
    return {"B": batch, "n": model.n_points, "wall_s": best, "poses_per_s": batch / best,
            "ok_fraction": float(np.mean(res.status == 0))}


def forces_throughput(model, batches) -> list[dict]:
    from bench_forces import make_case, per_call  # noqa: PLC0415

    from taichi_wr.forces import ForceEvaluator  # noqa: PLC0415
    from taichi_wr.geometry import solve_static  # noqa: PLC0415

    rows = []
    for batch in batches:
        calls = 300 if batch <= 64 else 3
        rng = np.random.default_rng(batch)
        y, yaw = rng.uniform(-0.010, 0.010, batch), rng.uniform(-0.005, 0.005, batch)
        keep = solve_static(model, y, yaw).status == 0  # make_case starts from converged static poses
        y, yaw = np.resize(y[keep], batch), np.resize(yaw[keep], batch)
        pose, motion, rails = make_case(model, y, yaw, batch, solve=solve_static)
        ev = ForceEvaluator(model, batch)
        ev(pose, motion, rails)
        median, best = per_call(lambda: ev(pose, motion, rails), calls)
        rows.append({"B": batch, "median_ms": median * 1e3, "min_ms": best * 1e3, "wheelsets_per_s": batch / median})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--arch", choices=("cpu", "cuda"), default="cuda")
    parser.add_argument("--compare", type=int, default=4096, help="random poses per n compared with NumPy")
    parser.add_argument("--batches", default="8192,65536,1048576")
    parser.add_argument("--points", default="300,1200")
    parser.add_argument("--force-batches", default="4,65536", help="B of the forces-at-a-pose timings")
    parser.add_argument("--worlds", default="1,64,512")
    parser.add_argument("--budget", type=float, default=0.5, help="vehicle-seconds per fleet row")
    parser.add_argument("--skip-fleet", action="store_true")
    parser.add_argument("--json", type=Path, help="also write the rows to this JSON file")
    args = parser.parse_args(argv)
    try:
        batches = [int(v) for v in args.batches.split(",")]
        points = [int(v) for v in args.points.split(",")]
        worlds = [int(v) for v in args.worlds.split(",")]
        force_batches = [int(v) for v in args.force_batches.split(",")]
    except ValueError as exc:
        parser.error(f"--batches/--points/--worlds/--force-batches: expected comma-separated integers ({exc})")

    from taichi_wr import _runtime  # noqa: PLC0415
    from taichi_wr.errors import TaichiWRError  # noqa: PLC0415

    try:
        arch = _runtime.init(args.arch, offline_cache_dir=str(ROOT / ".ti_cache"))
    except TaichiWRError as exc:
        print(f"device_check: {exc}", file=sys.stderr)
        return 2
    report: dict = {"arch": arch, "compare": [], "forces_compare": [], "static": [], "forces": [], "fleet": []}

    def save():
        if args.json:
            args.json.write_text(json.dumps(report, indent=1))

    print(f"arch {arch}; S1002/UIC60 1:40; tolerance {TOLERANCE:g} (floats), forces relative {FORCE_RTOL:g}",
          flush=True)
    print(f"{'n':>5} {'poses':>6} {'flange':>6} {'int diffs':>9} {'max|roll|':>10} {'max|dz|':>10} "
          f"{'max|contact|':>12} result", flush=True)
    models = {}
    for n in points:
        models[n] = static_model(n)
        row = compare_static(models[n], args.compare, seed=n)
        report["compare"].append({"n": n, **row})
        print(f"{n:5d} {row['poses']:6d} {row['flange_poses']:6d} {row['integer_mismatches']:9d} "
              f"{row['max_abs_roll']:10.2e} {row['max_abs_dz']:10.2e} {row['max_abs_contact']:12.2e} "
              f"{'PASS' if row['ok'] else 'FAIL'}", flush=True)
        save()
    n_force = max(points)
    row = compare_forces(models[n_force], 256, seed=7)
    report["forces_compare"].append({"n": n_force, **row})
    print(f"forces at a pose, n = {n_force}: {row['poses']} poses, {row['contacts']} contacts, counts equal "
          f"{row['counts_equal']}, max relative wheelset force difference {row['max_rel_wheelset_force']:.2e} "
          f"{'PASS' if row['ok'] else 'FAIL'}", flush=True)
    save()

    print(f"\nstatic solve (results copied back), best of 3\n{'B':>8} {'n':>5} {'wall s':>9} {'poses/s':>11}",
          flush=True)
    for n in points:
        for b in batches:
            r = static_throughput(models[n], b, repeat=3 if b <= 65536 else 1)
            report["static"].append(r)
            print(f"{b:8d} {n:5d} {r['wall_s']:9.4f} {r['poses_per_s']:11.4g}", flush=True)
            save()

    print(f"\nforces at a pose, ForceEvaluator reused, n = {n_force}", flush=True)
    for r in forces_throughput(models[n_force], force_batches):
        report["forces"].append(r)
        print(f"B = {r['B']:6d}: median {r['median_ms']:.3f} ms, min {r['min_ms']:.3f} ms, "
              f"{r['wheelsets_per_s']:.4g} wheelsets/s", flush=True)
        save()

    if not args.skip_fleet:
        from bench_fleet import SCENE, fleet_rate  # noqa: PLC0415

        from taichi_wr.scene import load_scene  # noqa: PLC0415

        scene = load_scene(SCENE, ['simulation.track="rigid"'])
        print(f"\nfleet, rigid track, {args.budget} vehicle-s per row\n{'W':>5} {'veh-s':>7} {'wall s':>8} "
              f"{'veh-s/s':>8}", flush=True)
        for w in worlds:
            r = fleet_rate(scene, w, args.budget)
            report["fleet"].append(r)
            print(f"{w:5d} {r['vehicle_s']:7.3f} {r['wall_s']:8.2f} {r['rate']:8.3f}", flush=True)
            save()
    ok = all(r["ok"] for r in report["compare"] + report["forces_compare"])
    report["ok"] = ok
    save()
    print(f"\ndevice check: {'PASS' if ok else 'FAIL'}", flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

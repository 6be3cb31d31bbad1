#!/usr/bin/env python
"""Exactness check: the windowed static search against the exhaustive one on random poses.

Usage:
    python scripts/check_geometry_exactness.py [--poses 100000] [--points 1200] [--seed 12]
        [--chunk 8192] [--arch cpu|cuda]

Profiles: S1002 on UIC60 (Manchester benchmark layout, shipped in profiles/). The poses mix four
families in equal shares (seeded): the tread (|y| <= 4 mm, |yaw| <= 10 mrad), the tread-to-flange-
root jump region (4 <= |y| <= 7 mm, where two minima compete), flange contact (7 <= |y| <= 14 mm)
and large yaw (|y| <= 12 mm, 30 <= |yaw| <= 80 mrad, beyond the table-range restriction's yaw limit).
Both searches run on the same poses (ContactOptions(search="windowed") and "exhaustive"). Printed:
per output the fraction of poses whose value is bit-identical and the largest difference; the
fraction of poses the windowed search solved again exhaustively (its global check failed); the
largest roll residual |dmin_l - dmin_r| of converged windowed poses (the bound: <= eps_t); and
whether the contact counts, statuses and overflow flags all agree. Exit status 1 if a bound is
broken (see docs/geometry.md, "Windowed search": statuses, contact counts and flags equal, every
converged residual <= eps_t, roll within 1e-6 rad, contact positions within 1e-5 m).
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
from taichi_wr.geometry import _common as ids  # noqa: E402
from taichi_wr.layout import TrackLayout, build_contact_model  # noqa: E402
from taichi_wr.profiles import read_profile  # noqa: E402


#: The documented bounds (docs/geometry.md, "Windowed search").
ROLL_BOUND = 1e-6  # [rad]
POSITION_BOUND = 1e-5  # [m] contact positions, rolling radius


def random_poses(n_poses: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(y [m], yaw [rad], family index) of the four families described in the module docstring."""
    rng = np.random.default_rng(seed)
    fam = np.arange(n_poses) % 4
    sign = rng.choice((-1.0, 1.0), n_poses)
    ysign = rng.choice((-1.0, 1.0), n_poses)
    y = np.empty(n_poses)
    yaw = np.empty(n_poses)
    m = fam == 0
    y[m] = rng.uniform(-0.004, 0.004, m.sum())
    yaw[m] = rng.uniform(-0.010, 0.010, m.sum())
    m = fam == 1
    y[m] = ysign[m] * rng.uniform(0.004, 0.007, m.sum())
    yaw[m] = rng.uniform(-0.020, 0.020, m.sum())
    m = fam == 2
    y[m] = ysign[m] * rng.uniform(0.007, 0.014, m.sum())
    yaw[m] = rng.uniform(-0.020, 0.020, m.sum())
    m = fam == 3
    y[m] = rng.uniform(-0.012, 0.012, m.sum())
    yaw[m] = sign[m] * rng.uniform(0.030, 0.080, m.sum())
    return y, yaw, fam


def compare(win, exh, eps_t: float) -> dict:
    """Per-output bit-identical fraction and largest difference, plus the bound checks."""
    out = {"outputs": {}}
    scalar = {"roll": (win.roll, exh.roll), "dz": (win.dz, exh.dz), "residual": (win.residual, exh.residual),
              "dmin": (win.dmin, exh.dmin)}
    for name, (a, b) in scalar.items():
        both_inf = np.isinf(a) & np.isinf(b) & (np.sign(a) == np.sign(b))
        same = (a == b) | both_inf
        diff = np.where(both_inf, 0.0, np.abs(a - b))
        axes = tuple(range(1, a.ndim))
        out["outputs"][name] = (float(np.mean(np.all(same, axis=axes) if axes else same)), float(np.nanmax(diff)))
    for name in win.contact:
        a = np.where(win.valid, win.contact[name], 0.0)
        b = np.where(exh.valid, exh.contact[name], 0.0)
        same = np.all(a == b, axis=(1, 2))
        out["outputs"][name] = (float(np.mean(same)), float(np.max(np.abs(a - b))))
    ok_win = win.status == ids.STATUS_OK
    out["max_residual_ok"] = float(np.max(win.residual[ok_win])) if ok_win.any() else 0.0
    out["status_equal"] = bool(np.array_equal(win.status, exh.status))
    out["n_contacts_equal"] = bool(np.array_equal(win.n_contacts, exh.n_contacts))
    out["overflow_equal"] = bool(np.array_equal(win.overflow, exh.overflow))
    out["resolved"] = float(np.mean(win.resolved))
    out["all_identical"] = float(np.mean(np.all([np.all((np.where(win.valid, win.contact[k], 0) == np.where(exh.valid, exh.contact[k], 0)), axis=(1, 2)) for k in win.contact], axis=0) & (win.roll == exh.roll) & (win.dz == exh.dz)))
    broken = []
    if not (out["status_equal"] and out["n_contacts_equal"] and out["overflow_equal"]):
        broken.append("statuses, contact counts or overflow flags differ")
    if out["max_residual_ok"] > eps_t:
        broken.append(f"a converged residual {out['max_residual_ok']:.3g} m exceeds eps_t")
    if out["outputs"]["roll"][1] > ROLL_BOUND:
        broken.append(f"roll differs by {out['outputs']['roll'][1]:.3g} rad > {ROLL_BOUND}")
    for name in ("wheel_u", "rail_q", "y", "z", "rolling_radius"):
        if out["outputs"][name][1] > POSITION_BOUND:
            broken.append(f"{name} differs by {out['outputs'][name][1]:.3g} m > {POSITION_BOUND}")
    out["broken"] = broken
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--poses", type=int, default=100_000)
    parser.add_argument("--points", type=int, default=1200)
    parser.add_argument("--seed", type=int, default=12)
    parser.add_argument("--chunk", type=int, default=8192)
    parser.add_argument("--arch", choices=("cpu", "cuda"), default="cpu")
    args = parser.parse_args(argv)
    _runtime.init(args.arch)
    wheel = read_profile(ROOT / "profiles" / "MBench_S1002_v3.prw")
    rail = read_profile(ROOT / "profiles" / "MBench_UIC60_v3.prr")
    model = build_contact_model(wheel, wheel, rail, rail, TrackLayout(rail_cant=None), n_points=args.points)
    y, yaw, fam = random_poses(args.poses, args.seed)
    win_o, exh_o = ContactOptions(), ContactOptions(search="exhaustive")
    t_win = t_exh = 0.0
    parts_w, parts_e = [], []
    for start in range(0, args.poses, args.chunk):
        sl = slice(start, start + args.chunk)
        t0 = time.perf_counter()
        parts_w.append(solve_static(model, y[sl], yaw[sl], win_o))
        t1 = time.perf_counter()
        parts_e.append(solve_static(model, y[sl], yaw[sl], exh_o))
        t_exh += time.perf_counter() - t1
        t_win += t1 - t0
    from taichi_wr.study import concatenate_results  # noqa: PLC0415

    win, exh = concatenate_results(model, parts_w), concatenate_results(model, parts_e)
    print(f"{args.poses} poses, n = {args.points}, S1002/UIC60; families: tread, jump region 4-7 mm, "
          f"flange 7-14 mm, large yaw 30-80 mrad (seed {args.seed})")
    print(f"time incl. first-call compile: windowed {t_win:.1f} s, exhaustive {t_exh:.1f} s")
    res = compare(win, exh, win_o.eps_t)
    print(f"{'output':>16} {'bit-identical':>13} {'max |diff|':>11}")
    for name, (frac, diff) in res["outputs"].items():
        print(f"{name:>16} {frac:13.5f} {diff:11.3g}")
    print(f"every output bit-identical: {res['all_identical']:.5f} of the poses")
    print(f"solved again exhaustively (global check failed): {res['resolved']:.4f}")
    for f, name in enumerate(("tread", "jump", "flange", "large yaw")):
        m = fam == f
        same = (win.roll[m] == exh.roll[m])
        print(f"  {name:>9}: roll bit-identical {np.mean(same):.5f}, resolved {np.mean(win.resolved[m]):.4f}, "
              f"max |d roll| {np.max(np.abs(win.roll[m] - exh.roll[m])):.3g} rad")
    print(f"largest residual of converged windowed poses: {res['max_residual_ok']:.3g} m (eps_t {win_o.eps_t:g})")
    print(f"statuses equal: {res['status_equal']}, contact counts equal: {res['n_contacts_equal']}, "
          f"overflow flags equal: {res['overflow_equal']}")
    print("status counts:", exh.status_summary())
    if res["broken"]:
        print("BOUND BROKEN: " + "; ".join(res["broken"]))
        return 1
    print("all bounds hold")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

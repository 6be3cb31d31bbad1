#!/usr/bin/env python
"""Work of the time loop's contact window: full scans and wheel points evaluated per wheel per step.

A deterministic count (the window's WIN_SCANS and WIN_POINTS counters), not a timing, so it can be
compared across rules and skins on a noisy machine; the trajectories are identical for every skin
(the rule is exact), which the script checks. docs/timeloop.md "The contact window".

Usage: python scripts/window_work.py [--scene S] [--start 120] [--distance 20] [--skins 1.25e-4,1e-3]
       [--track rigid|flexible] [-o KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default=str(ROOT / "scenes" / "crh2_r400_v100.toml"))
    p.add_argument("--start", type=float, default=120.0, help="carbody station at the start [m]")
    p.add_argument("--distance", type=float, default=20.0, help="run length [m]")
    p.add_argument("--skins", default="", help="comma-separated skins [m] (default: the options default)")
    p.add_argument("--track", default="rigid", choices=("rigid", "flexible"))
    p.add_argument("-o", dest="overrides", action="append", default=[], help="scene override KEY=VALUE")
    args = p.parse_args(argv)

    from taichi_wr.dynamics import build_simulation  # noqa: PLC0415
    from taichi_wr.geometry._kernels import WIN_POINTS, WIN_SCANS  # noqa: PLC0415
    from taichi_wr.scene import load_scene  # noqa: PLC0415

    scene = load_scene(args.scene, [f"simulation.distance_m={args.distance}", "simulation.compare_single_point=false",
                                    f"simulation.start_m={args.start}", f"simulation.track={args.track}",
                                    *args.overrides])
    sim, _ = build_simulation(scene)
    skins = [float(x) for x in args.skins.split(",")] if args.skins else [sim.options.window_skin]
    reference = None
    print(f"{'skin [m]':>10}  {'full scans / 1000 steps (8 wheels)':<44} {'points / wheel / step':<40} mean")
    for skin in skins:
        sim.options = dataclasses.replace(sim.options, window_skin=skin)
        sim._build_device()
        sim.reset()
        result = sim.run()
        steps = int(result.world[0, 5])
        win = sim._work_arrays["win"].to_numpy()
        scans = win[:, :, WIN_SCANS].ravel() / steps * 1000
        points = win[:, :, WIN_POINTS].ravel() / steps
        print(f"{skin:10.3g}  {np.array2string(np.round(scans), max_line_width=200):<44} "
              f"{np.array2string(np.round(points), max_line_width=200):<40} {points.mean():.0f}")
        log = np.nan_to_num(result.log[0])
        if reference is None:
            reference = log
        elif not np.array_equal(log, reference):
            print("  the log differs from the first skin's: the window rule is not exact here")
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

#!/usr/bin/env python
"""Benchmark: the default scene's full run (multi-point world alone), trees side by side.

Usage:
    python scripts/bench_full_run.py [--trees DIR,DIR,...] [--pairs 3] [--scene S] [-o KEY=VALUE ...]

Each run is its own process (``--one DIR``: build the simulation from DIR's package, one warm-up
run that compiles, then the timed run) and the trees alternate, ``--pairs`` rounds, because the
machine's load drifts. Prints wall and process-CPU time per run, CPU us per step, the contact
window's wheel points per wheel per step, and whether every tree's log equals the first tree's bit
for bit. Default: this tree alone. To compare with an older commit:
``git worktree add -f --detach /tmp/wt_old <commit>`` and ``--trees /tmp/wt_old,.``.
The goal of issue 8: 300 m at 100 km/h on the flexible track in < 10.8 s (real time).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def one(tree: Path, scene: str, overrides: list[str], log_path: str) -> dict:
    """Run in this process with the package of ``tree`` on sys.path first."""
    sys.path.insert(0, str(tree))
    from taichi_wr import _runtime  # noqa: PLC0415

    _runtime.init("cpu")
    from taichi_wr.dynamics import build_simulation  # noqa: PLC0415
    from taichi_wr.geometry._kernels import WIN_POINTS  # noqa: PLC0415
    from taichi_wr.scene import load_scene  # noqa: PLC0415

    sc = load_scene(scene, ["simulation.compare_single_point=false", *overrides])
    sim, _ = build_simulation(sc)
    sim.reset()
    sim.run()  # compiles (or loads the offline cache)
    sim.reset()
    w0, c0 = time.perf_counter(), time.process_time()
    result = sim.run()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    steps = int(result.world[0, 5])
    np.save(log_path, np.nan_to_num(result.log[0]))
    points = float(sim._work_arrays["win"].to_numpy()[:, :, WIN_POINTS].mean() / steps)
    return {"wall": wall, "cpu": cpu, "steps": steps, "points": points}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trees", default=".", help="comma-separated source trees (default: this one)")
    p.add_argument("--pairs", type=int, default=3, help="rounds over the trees (default 3)")
    p.add_argument("--scene", default=str(ROOT / "scenes" / "crh2_r400_v100.toml"))
    p.add_argument("-o", dest="overrides", action="append", default=[], help="scene override KEY=VALUE")
    p.add_argument("--one", default=None, help=argparse.SUPPRESS)
    p.add_argument("--log", default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.one:
        print(json.dumps(one(Path(args.one).resolve(), args.scene, args.overrides, args.log)))
        return 0
    trees = [Path(t).resolve() for t in args.trees.split(",")]
    runs: dict[Path, list[dict]] = {t: [] for t in trees}
    with tempfile.TemporaryDirectory() as tmp:
        logs = {t: os.path.join(tmp, f"log{i}.npy") for i, t in enumerate(trees)}
        for r in range(args.pairs):
            for tree in trees:
                cmd = [sys.executable, str(Path(__file__).resolve()), "--one", str(tree), "--log", logs[tree],
                       "--scene", args.scene] + [x for o in args.overrides for x in ("-o", o)]
                env = {**os.environ, "PYTHONPATH": str(tree)}
                out = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tree)
                if out.returncode != 0:
                    print(out.stdout[-2000:], out.stderr[-4000:], file=sys.stderr)
                    return 1
                res = json.loads(out.stdout.strip().splitlines()[-1])
                runs[tree].append(res)
                print(f"round {r + 1}  {tree}: wall {res['wall']:6.2f} s  cpu {res['cpu']:6.2f} s "
                      f"({1e6 * res['cpu'] / res['steps']:6.1f} us/step)  {res['steps']} steps  "
                      f"window {res['points']:5.0f} points/wheel/step  load {os.getloadavg()[0]:.2f}", flush=True)
        first = np.load(logs[trees[0]])
        for tree in trees[1:]:
            print(f"log of {tree} equals {trees[0]}'s bit for bit: {np.array_equal(first, np.load(logs[tree]))}")
    for tree in trees:
        walls = sorted(r["wall"] for r in runs[tree])
        print(f"{tree}: wall min {walls[0]:.2f} s, median {walls[len(walls) // 2]:.2f} s over {len(walls)} runs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

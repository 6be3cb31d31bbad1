#!/usr/bin/env python
"""Deterministic cost of the fused time loop: instructions per step, counted by valgrind's callgrind.

Usage:
    python scripts/count_instructions.py [--trees DIR,DIR,...] [--steps 500] [--track rigid|flexible]
        [--start 110] [-o KEY=VALUE ...]

For each source tree (default: this one) a process builds the default scene's multi-point world
from that tree's package, compiles and runs 500 warm-up steps natively, then valgrind's callgrind
counts the instructions of one launch of ``--steps`` steps (instrumentation switched on around that
launch only, ``--instr-atstart=no``). Timings on the shared 2-core machine scatter by +-30 %
between processes and it has no hardware counters for ``perf stat``; the instruction count of the
same steps is reproducible to a few in a million, so it compares code variants that do the same
work (it is not a time: cache misses and branch mispredictions do not show). Compile each tree once
natively first (a plain run, or this script's warm-up does it, slowly under valgrind otherwise).
Needs valgrind (``callgrind_control`` on PATH). docs/timeloop.md, "Where the instructions go".
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def one(tree: str, steps: int, track: str, start: float, overrides: list[str]) -> None:
    """Inside the measured process: warm up natively, then count one launch of ``steps`` steps."""
    sys.path.insert(0, tree)
    from taichi_wr import _runtime  # noqa: PLC0415

    _runtime.init("cpu")
    from taichi_wr.dynamics import build_simulation  # noqa: PLC0415
    from taichi_wr.scene import load_scene  # noqa: PLC0415

    scene = load_scene(str(Path(tree) / "scenes" / "crh2_r400_v100.toml"), [
        "simulation.compare_single_point=false", f"simulation.track={track}", "simulation.distance_m=50",
        f"simulation.start_m={start}", f"simulation.steps_per_launch={max(steps, 500)}", *overrides])
    sim, _ = build_simulation(scene)
    sim.reset()
    sim.launch(0)
    sim.launch(500)
    subprocess.run(["callgrind_control", "-i", "on", str(os.getpid())], capture_output=True, check=False)
    sim.launch(steps)
    subprocess.run(["callgrind_control", "-i", "off", str(os.getpid())], capture_output=True, check=False)


def count(tree: str, args) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        cmd = ["valgrind", "--tool=callgrind", "--instr-atstart=no", "--smc-check=all",
               f"--callgrind-out-file={out}", sys.executable, __file__, "--one", tree, "--steps", str(args.steps),
               "--track", args.track, "--start", str(args.start)]
        for o in args.override:
            cmd += ["-o", o]
        env = dict(os.environ, PYTHONPATH=tree)
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
        found = re.findall(r"Collected : (\d+)", proc.stderr)
        if proc.returncode != 0 or not found:
            raise SystemExit(f"count_instructions: the run of {tree} failed (exit {proc.returncode}):\n{proc.stderr[-2000:]}")
        return int(found[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trees", default=str(ROOT), help="comma-separated source trees (default: this one)")
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--track", choices=("rigid", "flexible"), default="rigid")
    p.add_argument("--start", type=float, default=110.0, help="route station of the carbody at the start [m]")
    p.add_argument("-o", "--override", action="append", default=[], help="scene override KEY=VALUE")
    p.add_argument("--one", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.one:
        one(args.one, args.steps, args.track, args.start, args.override)
        return 0
    if shutil.which("valgrind") is None or shutil.which("callgrind_control") is None:
        p.error("needs valgrind and callgrind_control on PATH")
    if args.steps < 1:
        p.error(f"--steps: expected an integer >= 1, got {args.steps}")
    base = None
    for tree in [t.strip() for t in args.trees.split(",") if t.strip()]:
        n = count(str(Path(tree).resolve()), args)
        per_step = n / args.steps
        rel = "" if base is None else f"  ({100 * (per_step / base - 1):+.2f} % against the first tree)"
        base = base or per_step
        print(f"{tree}: {n} instructions in {args.steps} steps, {per_step / 1e3:.1f} k per step{rel}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

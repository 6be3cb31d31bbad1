#!/usr/bin/env python
"""Benchmark: fleet throughput (vehicle-seconds simulated per wall second) against the number of
vehicles W in one kernel launch, and static poses/s against the batch size.

Usage:
    python scripts/bench_fleet.py [--arch cpu|cuda] [--worlds 1,8,64,512] [--budget 2.0 | --world-seconds 1.0]
        [--n-points 400] [--track rigid|flexible] [--dt 1e-4] [--poses 64,512,4096,32768] [--skip-static]

Fleet: the CRH2 car of scenes/crh2_r400_v100.toml (online multi-point contact, contact window,
dt = 1e-4 s), W worlds with W different speeds (70..130 km/h) in one Simulation, on the rigid
track, starting on the tangent. Each W runs ``budget`` vehicle-seconds in all (at least 200 steps
per world), so small W run long and large W short; the compile (or offline-cache load) and the
initial state are timed apart and left out of the rate. A world's cost per step depends on how far
it has run (its first steps settle from the initial state with more full contact scans; on the
curve the outer wheel's contact window is twice the inner's), so rows of different W with one
budget compare different stretches of the route: ``--world-seconds T`` instead gives every world
the same T seconds (W T vehicle-seconds per row), which compares W alone. Goal (issue 10): >= 20 vehicle-seconds
per wall second at the best W on the rigid track.

``--dt``: the time step [s] (default: the scene's 1e-4 s); ``--dt 1e-4,2e-4`` runs the rows at each.
On the rigid track 2e-4 s changes the R400 run's peaks about as much as 1e-4 does against
5e-5 s (docs/timeloop.md, "The time step on the rigid track"); the flexible track needs 1e-4 s.

``--track flexible``: the same on the flexible Zhai track (``[simulation] track = "flexible"``,
docs/track.md; the scene's ``[flexible_track]`` defaults), stepped in the same launch.

Static: solve_static of B poses (y in +-10 mm, yaw 0..20 mrad) on the LMA / 60E1 model, one launch.
Every number comes from this one run on this machine.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from taichi_wr import _runtime  # noqa: E402
from taichi_wr.dynamics import contact_parameters, vehicle_from_scene  # noqa: E402
from taichi_wr.scene import _CHOICES, load_scene  # noqa: E402

SCENE = ROOT / "scenes" / "crh2_r400_v100.toml"


def fleet_rate(scene, worlds: int, budget: float, world_seconds: float | None = None) -> dict:
    from taichi_wr.io import build_model  # noqa: PLC0415
    from taichi_wr.sim.simulate import Simulation, SimulationOptions  # noqa: PLC0415
    from taichi_wr.track.route import Route  # noqa: PLC0415

    sim_cfg = scene.simulation
    t_steps = max(budget / worlds if world_seconds is None else world_seconds, 200 * sim_cfg.dt_s)
    speeds = np.linspace(70.0, 130.0, worlds) / 3.6 if worlds > 1 else np.array([100.0 / 3.6])
    # the fastest world travels t_steps; every world then runs about that long (distance / speed)
    distance = float(speeds.min() * t_steps)
    model, _ = build_model(scene)
    options = SimulationOptions(dt=sim_cfg.dt_s, steps_per_launch=min(2000, max(10, int(round(t_steps / sim_cfg.dt_s / 10)) * 10)),
                                log_every=sim_cfg.log_every, normal_law=scene.contact.normal_law)
    track = scene.flexible_track if sim_cfg.track == "flexible" else None
    t0 = time.perf_counter()
    sim = Simulation(model, vehicle_from_scene(scene), Route(scene.route), speeds=speeds, distance=distance,
                     start=None, contact=contact_parameters(scene), options=options, n_worlds=worlds, track=track)
    setup = time.perf_counter() - t0
    res = sim.run()
    vehicle_seconds = float(res.world[:, 0].sum())
    return {"W": worlds, "vehicle_s": vehicle_seconds, "wall_s": res.wall_time_s, "setup_s": setup,
            "compile_s": res.compile_time_s, "rate": vehicle_seconds / res.wall_time_s,
            "steps": int(res.world[:, 5].sum()), "ok": int(np.sum(res.status == 0))}


def static_rate(batch: int, n_points: int) -> dict:
    from taichi_wr.geometry import solve_static  # noqa: PLC0415
    from taichi_wr.io import make_model  # noqa: PLC0415

    scene = load_scene(ROOT / "scenes" / "lma_hollow_worn.toml", [f"contact.n_points={n_points}"])
    model, _layout, options = make_model(scene)
    rng = np.random.default_rng(0)
    y = rng.uniform(-0.01, 0.01, batch)
    yaw = rng.uniform(0.0, 0.02, batch)
    solve_static(model, y[:8], yaw[:8], options)  # compile / upload
    best = np.inf
    for _ in range(3 if batch <= 4096 else 1):
        t0 = time.perf_counter()
        solve_static(model, y, yaw, options)
        best = min(best, time.perf_counter() - t0)
    return {"B": batch, "wall_s": best, "rate": batch / best}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--arch", default="cpu", choices=("cpu", "cuda"))
    parser.add_argument("--worlds", default="1,8,64,512")
    parser.add_argument("--budget", type=float, default=2.0, help="vehicle-seconds simulated per W (default 2)")
    parser.add_argument("--world-seconds", type=float, default=None,
                        help="seconds simulated by every world instead of a budget per W (same route stretch for every W)")
    parser.add_argument("--n-points", type=int, default=400, help="wheel points per wheel (the CRH2 scenes' 400)")
    parser.add_argument("--track", default="rigid", choices=("rigid", "flexible"))
    parser.add_argument("--dt", default=None, help="time step(s) [s], comma-separated (default: the scene's)")
    parser.add_argument("--poses", default="64,512,4096,32768")
    parser.add_argument("--skip-static", action="store_true")
    parser.add_argument("--skip-fleet", action="store_true")
    args = parser.parse_args(argv)
    _runtime.init(args.arch, offline_cache_dir=str(ROOT / ".ti_cache"))
    print(f"arch {args.arch}; CRH2, online multi-point contact, n_points {args.n_points}")
    if not args.skip_fleet:
        if args.track == "flexible" and "flexible" not in _CHOICES.get(("simulation", "track"), ()):
            print("flexible track: not available on this branch ([simulation] track has only 'rigid'); rows skipped")
        else:
            overrides = [f"contact.n_points={args.n_points}", f'simulation.track="{args.track}"']
            steps = [None] if args.dt is None else [float(v) for v in args.dt.split(",")]
            print(f"{'track':>8} {'dt s':>8} {'W':>5} {'vehicle-s':>10} {'wall s':>8} {'veh-s/s':>8} "
                  f"{'us/world-step':>13} {'setup s':>8} {'compile s':>9}")
            for dt in steps:
                scene = load_scene(SCENE, overrides + ([] if dt is None else [f"simulation.dt_s={dt!r}"]))
                for w in (int(v) for v in args.worlds.split(",")):
                    r = fleet_rate(scene, w, args.budget, args.world_seconds)
                    print(f"{args.track:>8} {scene.simulation.dt_s:8.1e} {w:5d} {r['vehicle_s']:10.3f} {r['wall_s']:8.2f} "
                          f"{r['rate']:8.3f} {1e6 * r['wall_s'] / r['steps']:13.1f} {r['setup_s']:8.2f} "
                          f"{r['compile_s']:9.2f}" + ("" if r["ok"] == w else f"  ({w - r['ok']} worlds stopped)"),
                          flush=True)
    if not args.skip_static:
        print(f"static solve_static, LMA hollow / 60E1, n_points {args.n_points}")
        print(f"{'B':>7} {'wall s':>8} {'poses/s':>10}")
        for b in (int(v) for v in args.poses.split(",")):
            r = static_rate(b, args.n_points)
            print(f"{b:7d} {r['wall_s']:8.3f} {r['rate']:10.0f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

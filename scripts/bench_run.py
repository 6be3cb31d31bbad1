#!/usr/bin/env python
"""Benchmark: the CRH2 R400 run (default scene) with online contact, and fleet scaling.

Usage:
    python scripts/bench_run.py [--scene scenes/crh2_r400_v100.toml] [--distance 300]
        [--fleet 1,8,64] [--fleet-distance 5] [--skip-full]

Prints, measured in this one run on this machine (compile excluded; the offline cache in
.ti_cache makes later compiles loads):
* the wall time and real-time factor of the run with the multi-point method and with the
  single-point method (one world each), with the contact window (default) and without it (every
  wheel point every step), against the paper's 12 minutes for a 300 m run (Intel 2.8 GHz, 2011) and
  the fastest rigid-track vehicle code we know of (3.9x faster than real time), and the goal of 5x;
* where the time goes: per step the contact search with eq 10-19 (multi - single point), the
  search for C1 (single point with the window) and the rest (mechanics, suspension, integrator,
  launch), from the run variants above;
* fleet scaling: vehicle-seconds simulated per wall-clock second at W = 1, 8, 64 worlds in one launch;
* the flexible track (issue 8): a stretch of the run (``--track-distance`` from ``--track-start``)
  on the rigid and the flexible track, the track's right-hand side by the table evaluation (the
  default) and by the per-sleeper recurrence (SimulationOptions.track_tables), each with the
  contact window and with every wheel point, side by side (wall and process-CPU time per step,
  the window's work): with every point the contact's work is the same on both tracks, so flexible
  - rigid is the track's own cost; with the window, the rest is the window's extra rescans on
  moving rails. Then the full run on the flexible track against the goal of 300 m at 100 km/h
  faster than real time (< 10.8 s), and the track alone (``_flexible_kernels.time_per_step``, one
  section) for a range of modes and sleepers, both evaluations side by side.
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
from taichi_wr.dynamics import build_simulation  # noqa: E402
from taichi_wr.scene import load_scene  # noqa: E402


def timed_run(scene_path: str, overrides: list[str], *, single: bool, skin: float | None = None, worlds: int = 1):
    scene = load_scene(scene_path, overrides)
    sim, _ = build_simulation(scene, single_point=single, compare=False)
    if skin is not None or worlds != 1:
        import dataclasses

        from taichi_wr.sim.simulate import Simulation  # noqa: PLC0415

        opts = dataclasses.replace(sim.options, window_skin=sim.options.window_skin if skin is None else skin)
        sim = Simulation(sim.model, _vehicle(scene), sim.route, speeds=sim.speeds[0], distance=sim.distance, start=None,
                         contact=sim.contact, options=opts, n_worlds=worlds)
    res = sim.run()
    sim_time = float(res.world[0, 0])
    steps = int(res.world[0, 5])
    return {"wall": res.wall_time_s, "sim_time": sim_time, "steps": steps, "compile": res.compile_time_s,
            "status": res.status.tolist(), "worlds": worlds}


def _vehicle(scene):
    from taichi_wr.dynamics import vehicle_from_scene  # noqa: PLC0415

    return vehicle_from_scene(scene)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scene", default=str(ROOT / "scenes" / "crh2_r400_v100.toml"))
    parser.add_argument("--distance", type=float, default=300.0, help="run length [m] of the single-vehicle runs")
    parser.add_argument("--fleet", default="1,8,64", help="world counts for the fleet scaling")
    parser.add_argument("--fleet-distance", type=float, default=5.0, help="run length [m] of the fleet runs")
    parser.add_argument("--skip-full", action="store_true", help="only the fleet scaling")
    parser.add_argument("--skip-fleet", action="store_true", help="no fleet scaling")
    parser.add_argument("--track", action="store_true", help="only the flexible-track rows")
    parser.add_argument("--track-distance", type=float, default=20.0, help="run length [m] of the fused-loop track rows")
    parser.add_argument("--track-start", type=float, default=110.0, help="carbody start station [m] of those rows")
    parser.add_argument("--repeats", type=int, default=2, help="repeats of the fused-loop track rows (best kept)")
    args = parser.parse_args(argv)
    if args.track:
        _runtime.init("cpu", offline_cache_dir=str(ROOT / ".ti_cache"))
        track_rows(args)
        return 0
    _runtime.init("cpu", offline_cache_dir=str(ROOT / ".ti_cache"))
    # The rigid-track rows (issue 7's figures); the scene's own track (flexible since issue 8) has
    # its rows in track_rows.
    over = [f"simulation.distance_m={args.distance}", "simulation.track=rigid"]
    rows = []
    if not args.skip_full:
        variants = [("multi-point, window", False, None), ("single-point, window", True, None),
                    ("multi-point, every point", False, 0.0), ("single-point, every point", True, 0.0)]
        for label, single, skin in variants:
            r = timed_run(args.scene, over, single=single, skin=skin)
            rows.append((label, r))
            rtf = r["sim_time"] / r["wall"]
            print(f"{label:<28} {r['distance'] if 'distance' in r else args.distance:6.0f} m  {r['steps']:7d} steps  "
                  f"wall {r['wall']:7.2f} s  {r['wall'] / r['steps'] * 1e6:7.1f} us/step  {rtf:6.2f}x real time  "
                  f"(compile/cache {r['compile']:.1f} s, status {r['status']})", flush=True)
        m, s = rows[0][1], rows[1][1]
        paper = 12 * 60.0
        print(f"\npaper (2011, 2.8 GHz): 300 m in up to {paper:.0f} s -> multi-point here is {paper / m['wall'] * 300 / args.distance:.0f}x faster "
              f"(scaled to 300 m); fastest published rigid-track code: 3.9x real time; goal: 5x (300 m at 100 km/h in 2.2 s)")
        per_step = {label: r["wall"] / r["steps"] * 1e6 for label, r in rows}
        print("\nwhere the time goes (us per step, one vehicle, 4 wheelsets x 2 wheels):")
        print(f"  eq 10-19 multi-point pass (multi - single, window):     {per_step['multi-point, window'] - per_step['single-point, window']:7.1f}")
        print(f"  contact window saving (every point - window, multi):    {per_step['multi-point, every point'] - per_step['multi-point, window']:7.1f}")
        print(f"  everything with C1 only (window): search for C1, mechanics, suspension, integrator, launch: "
              f"{per_step['single-point, window']:7.1f}")
    track_rows(args)
    if args.skip_fleet:
        return 0
    print("\nfleet scaling (multi-point, window):")
    for w in (int(x) for x in args.fleet.split(",")):
        r = timed_run(args.scene, [f"simulation.distance_m={args.fleet_distance}", "simulation.track=rigid"], single=False,
                      worlds=w)
        vps = r["sim_time"] * w / r["wall"]
        print(f"  W = {w:3d}: {r['wall']:7.2f} s wall for {r['sim_time']:.3f} s each -> {vps:7.2f} vehicle-seconds per wall second",
              flush=True)
    return 0


def _fused_run(scene_path: str, overrides: list[str], *, tables: bool = True, skin: float | None = None):
    """One world (multi-point) of the scene: wall and process-CPU time per step of the stepping, and
    the contact window's work (wheel points evaluated per wheel per step, full scans per 1000 steps)."""
    import dataclasses  # noqa: PLC0415

    from taichi_wr.geometry._kernels import WIN_POINTS, WIN_SCANS  # noqa: PLC0415
    from taichi_wr.sim.simulate import Simulation  # noqa: PLC0415

    scene = load_scene(scene_path, overrides + ["simulation.compare_single_point=false"])
    sim, _ = build_simulation(scene, single_point=False, compare=False)
    opts = dataclasses.replace(sim.options, track_tables=tables,
                               window_skin=sim.options.window_skin if skin is None else skin)
    sim = Simulation(sim.model, _vehicle(scene), sim.route, speeds=sim.speeds[0], distance=sim.distance, start=sim.start,
                     contact=sim.contact, options=opts, n_worlds=1, track=sim.track)
    sim.launch(0)  # compile / load outside the timing
    cpu0 = time.process_time()
    res = sim.run()
    cpu = time.process_time() - cpu0
    steps = int(res.world[0, 5])
    win = sim._work_arrays["win"].to_numpy()
    return {"wall": res.wall_time_s / steps * 1e6, "cpu": cpu / steps * 1e6, "steps": steps,
            "sim_time": float(res.world[0, 0]), "points": win[:, :, WIN_POINTS].mean() / steps,
            "scans": win[:, :, WIN_SCANS].mean() / steps * 1e3, "status": res.status.tolist(), "log": res.log}


def track_rows(args) -> None:
    """The flexible track's cost: in the fused loop (rigid vs flexible, table vs recurrence
    evaluation, with the contact window and with every point), the full run, and the track alone
    for a range of modes and sleepers (both evaluations side by side)."""
    from taichi_wr.track import _flexible_kernels as K  # noqa: PLC0415
    from taichi_wr.track.flexible import TrackParameters  # noqa: PLC0415

    span = [f"simulation.distance_m={args.track_distance}", f"simulation.start_m={args.track_start}"]
    print(f"\nflexible track in the fused loop (one world, multi-point; {args.track_distance:g} m from s = "
          f"{args.track_start:g} m; us per step, wall and process CPU time, best of {args.repeats}; window work: "
          "points per wheel per step, full scans per 1000 steps):", flush=True)
    variants = [("rigid", "rigid", True, None), ("flexible, tables", "flexible", True, None),
                ("flexible, recurrence", "flexible", False, None), ("rigid, every point", "rigid", True, 0.0),
                ("flexible, tables, every point", "flexible", True, 0.0),
                ("flexible, recurrence, every point", "flexible", False, 0.0)]
    best = {}
    logs = {}
    for _ in range(args.repeats):  # alternate the variants: the machine's load drifts
        for label, track, tables, skin in variants:
            r = _fused_run(args.scene, span + [f"simulation.track={track}"], tables=tables, skin=skin)
            logs[label] = r.pop("log")
            old = best.get(label)
            best[label] = r if old is None else {**r, "wall": min(old["wall"], r["wall"]), "cpu": min(old["cpu"], r["cpu"])}
    for label, *_ in variants:
        r = best[label]
        print(f"  {label:<34} wall {r['wall']:7.1f}  cpu {r['cpu']:7.1f} us/step  window {r['points']:6.0f} points "
              f"{r['scans']:5.0f} scans  (status {r['status']})", flush=True)
    same = all(np.array_equal(np.nan_to_num(logs[f"flexible, tables{sfx}"]), np.nan_to_num(logs[f"flexible, recurrence{sfx}"]))
               for sfx in ("", ", every point"))
    print(f"  tables and recurrence give the same log bit for bit: {same}")
    for kind in ("wall", "cpu"):
        b = {k: v[kind] for k, v in best.items()}
        print(f"  [{kind}] track's own cost (flexible - rigid, every point): tables {b['flexible, tables, every point'] - b['rigid, every point']:6.1f}, "
              f"recurrence {b['flexible, recurrence, every point'] - b['rigid, every point']:6.1f} us/step; "
              f"with the window: flexible - rigid = tables {b['flexible, tables'] - b['rigid']:6.1f}, recurrence "
              f"{b['flexible, recurrence'] - b['rigid']:6.1f} us/step, of which the window's extra rescans on moving rails "
              f"{(b['flexible, tables'] - b['rigid']) - (b['flexible, tables, every point'] - b['rigid, every point']):6.1f}; "
              f"contact + vehicle (rigid, window) {b['rigid']:6.1f} us/step", flush=True)
    if not args.skip_full:
        for _ in range(args.repeats):  # the two evaluations alternating
            for tables in (False, True):
                r = _fused_run(args.scene, [f"simulation.distance_m={args.distance}", "simulation.track=flexible"],
                               tables=tables)
                wall, cpu = r["wall"] * r["steps"] / 1e6, r["cpu"] * r["steps"] / 1e6
                print(f"  full run, flexible track, {'tables    ' if tables else 'recurrence'}: {args.distance:g} m  "
                      f"{r['steps']} steps  wall {wall:6.2f} s ({r['wall']:6.1f} us/step)  cpu {cpu:6.2f} s "
                      f"({r['cpu']:6.1f} us/step)  {r['sim_time'] / wall:5.2f}x real time (cpu: {r['sim_time'] / cpu:5.2f}x); "
                      f"window {r['points']:4.0f} points; goal: 300 m in < 10.8 s (status {r['status']})", flush=True)
    print("\ntrack alone (one section: right-hand side, Zhai update, relabelling; process-CPU us per step, best of 3; "
          "ns per sleeper x mode pair, NS (2 NV + NT) pairs):")
    base = TrackParameters()
    for length, nv, nt in ((12.0, 20, 30), (12.0, 10, 15), (12.0, 30, 45), (6.0, 10, 15), (18.0, 30, 45),
                           (24.0, 40, 60), (30.0, 50, 75)):
        p = TrackParameters(section_length=length, n_vertical=nv, n_lateral=nv, n_torsion=nt)
        t_tab = K.time_per_step(p, n_steps=2000, tables=True, cpu=True) * 1e6
        t_rec = K.time_per_step(p, n_steps=2000, tables=False, cpu=True) * 1e6
        pairs = p.n_sleepers * (2 * nv + nt)
        print(f"  L {length:4.0f} m  NS {p.n_sleepers:3d}  modes {nv:3d}/{nv:3d}/{nt:3d}  tables {t_tab:7.1f} us "
              f"({t_tab / pairs * 1e3:5.2f} ns/pair)  recurrence {t_rec:7.1f} us ({t_rec / pairs * 1e3:5.2f} ns/pair)  "
              f"ratio {t_rec / t_tab:4.2f}{'  <- default, x ' + str(base.n_sections) + ' sections' if p == base else ''}",
              flush=True)


if __name__ == "__main__":
    raise SystemExit(main())

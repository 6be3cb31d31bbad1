"""Cost of the rerun timeline logger per simulated step, and the .rrd size, for a 300 m run.

The run of issue 9: 300 m at 100 km/h with dt = 1e-4 s, i.e. 108 000 steps, handed to the logger
in blocks of ``--block`` steps (one block per kernel launch of the fused time loop) with every
channel of the contract (taichi_wr.viewer.base) filled with smooth synthetic signals (a hunting-like
sine, two-point contact forming and vanishing) plus a little noise. The synthetic arrays are made
before the clock starts; the clock covers ``log_static``, every ``log_steps`` and ``close``, i.e.
decimation, buffering, derived quantities, world poses and ``send_columns`` into a file sink.

    python scripts/bench_viewer.py                    # default decimation and buffer
    python scripts/bench_viewer.py --decimation 20 --buffer-steps 2000 --out /tmp/run.rrd

``--run SCENE`` instead times the real thing: ``run_dynamics`` of the scene (default
scenes/crh2_r400_v100.toml, 300 m, both worlds) with the recording (DIR/run.rrd at the given
decimation) and with ``--no-rerun``, alternating, ``--repeat`` times each, in one process (the first,
untimed, run compiles). Reports the stepping wall time (``wall_time_s``: launches, copies and the
logger's on_launch work), the time spent in the logger itself (on_launch plus the final flush,
measured directly), the CPU time of the whole run (all threads, rerun's encoder and file writer
included: on a loaded shared machine the difference in CPU time is a steadier measure of the
logging cost than the difference in wall time), the overheads and the .rrd size:

    python scripts/bench_viewer.py --run scenes/crh2_r400_v100.toml --repeat 2

Prints the logging cost per simulated step [us], per kept row [us], rows, the .rrd size [MB] and
the logger's share of a run whose simulation costs ``--sim-us-per-step`` per step.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from taichi_wr.types import MAX_CONTACTS

SPEED_MPS = 100.0 / 3.6
DT = 1.0e-4
LENGTH_M = 300.0


def synthetic_block(n0: int, k: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, dict]:
    """Times, distances and channels of steps n0 .. n0 + k - 1 (smooth, hunting-like)."""
    t = (n0 + np.arange(k)) * DT
    d = t * SPEED_MPS
    phase = 2.0 * np.pi * 1.5 * t  # 1.5 Hz hunting
    ws_phase = phase[:, None] - np.arange(4)[None, :] * 0.6
    y = 4.0e-3 * np.sin(ws_phase)  # (k, 4) wheelset lateral [m]
    sign = np.array([1.0, -1.0])
    flange = np.clip(sign[None, None, :] * y[:, :, None] - 3.0e-3, 0.0, None)  # (k, 4, 2) >= 0 near flange
    valid = np.zeros((k, 4, 2, MAX_CONTACTS), dtype=bool)
    valid[..., 0] = True
    valid[..., 1] = flange > 0.0
    q = 5.6e4 * (1.0 + 0.05 * np.sin(phase)[:, None, None] * sign) + rng.normal(0.0, 50.0, (k, 4, 2))
    normal = np.zeros((k, 4, 2, MAX_CONTACTS))
    normal[..., 0] = q * (1.0 - 200.0 * flange)
    normal[..., 1] = q * 200.0 * flange
    creep = np.stack([0.2 * normal, -0.1 * normal], axis=-1)
    angle = np.zeros((k, 4, 2, MAX_CONTACTS))
    angle[..., 1] = sign * 1.1
    force = np.stack([creep[..., 0], -np.sin(angle) * normal, np.cos(angle) * normal], axis=-1)
    point = np.zeros((k, 4, 2, MAX_CONTACTS, 3))
    point[..., 1] = sign[None, None, :, None] * 0.75 + y[:, :, None, None]
    point[..., 1, 1] -= sign * 0.035
    point[..., 1, 2] = -0.01
    wheel_y = np.broadcast_to(1.0e3 * y[:, :, None, None] * sign[:, None], (k, 4, 2, MAX_CONTACTS)).copy()
    wheel_y[..., 1] -= 35.0
    wheelset_q = np.zeros((k, 4, 5))
    wheelset_q[..., 1] = y
    wheelset_q[..., 4] = 1.0e-3 * np.cos(ws_phase)
    wheelset_q[..., 3] = 2.0e-4 * np.sin(ws_phase)
    body_q = np.zeros((k, 3, 6))
    body_q[..., 1] = 2.0e-3 * np.sin(phase - 0.3)[:, None]
    body_q[..., 5] = 0.2e-3 * np.cos(phase)[:, None]
    channels = {
        "contact_valid": valid,
        "contact_normal_force": normal,
        "contact_creep_force": creep,
        "contact_force": force,
        "contact_point": point,
        "contact_wheel_y_mm": wheel_y,
        "contact_rail_y_mm": wheel_y + 2.0,
        "wheel_Y": force[..., 1].sum(axis=-1),
        "wheel_Q": force[..., 2].sum(axis=-1),
        "wheelset_q": wheelset_q,
        "body_q": body_q,
    }
    return t, d, channels


def straight_route_with_curve(n: int = 601):
    s = np.linspace(0.0, LENGTH_M + 30.0, n)
    kappa = np.clip((s - 100.0) / 100.0, 0.0, 1.0) / 1000.0  # clothoid into R = 1000 m
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * np.diff(s))])
    x = np.concatenate([[0.0], np.cumsum(np.cos(heading[:-1]) * np.diff(s))])
    y = np.concatenate([[0.0], np.cumsum(np.sin(heading[:-1]) * np.diff(s))])
    return s, np.c_[x, y], heading


def profiles():
    u = np.linspace(-0.04, 0.035, 76)
    out_rail, out_wheel = [], []
    for sign in (1.0, -1.0):
        out_rail.append(np.c_[sign * (0.75 + u), -8.0 * u**2])
        out_wheel.append(np.c_[sign * (0.75 + u), 0.05 * np.abs(u) + np.where(u < -0.03, 0.02, 0.0)])
    return np.stack(out_rail), np.stack(out_wheel)


def run(decimation: int, buffer_steps: int, block: int, path: str, null: bool = False) -> dict:
    import rerun as rr

    from taichi_wr.viewer import NullLogger, RerunLogger, default_blueprint

    n_steps = int(round(LENGTH_M / SPEED_MPS / DT))
    rng = np.random.default_rng(0)
    blocks = [synthetic_block(n0, min(block, n_steps - n0), rng) for n0 in range(0, n_steps, block)]
    s, xy, heading = straight_route_with_curve()
    rail, wheel = profiles()
    with rr.RecordingStream("taichi_wr_bench", recording_id="bench") as rec:
        rec.save(path, default_blueprint=default_blueprint())
        t0 = time.perf_counter()
        if null:
            logger = NullLogger(decimation=decimation, buffer_steps=buffer_steps)
        else:
            logger = RerunLogger(rec, decimation=decimation, buffer_steps=buffer_steps)
        logger.log_static(s, xy, route_heading=heading, rail_profiles=rail, wheel_profiles=wheel)
        for t, d, ch in blocks:
            logger.log_steps(t, d, ch)
        logger.close()
        elapsed = time.perf_counter() - t0
    rows = logger.rows_emitted
    return {
        "steps": n_steps,
        "rows": rows,
        "seconds": elapsed,
        "us_per_step": elapsed / n_steps * 1e6,
        "us_per_row": elapsed / max(rows, 1) * 1e6,
        "mb": os.path.getsize(path) / 1e6,
    }


def bench_run(scene_path: str, decimation: int, repeat: int, overrides: list[str]) -> None:
    """The default run with and without the recording, side by side (see the module docstring)."""
    from taichi_wr.dynamics import run_dynamics
    from taichi_wr.scene import load_scene
    from taichi_wr.viewer import run_log

    scene = load_scene(scene_path, ["output.plot=false", *overrides])
    logging_time = [0.0]
    original_on_launch, original_finish = run_log.RunSession.on_launch, run_log.RunSession.finish

    def timed(fn):
        def wrapper(self, *args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(self, *args, **kwargs)
            finally:
                logging_time[0] += time.perf_counter() - t0
        return wrapper

    original_init = run_log.RunSession.__init__
    parts = {}

    def timed_part(name, fn):
        def wrapper(self, *args, **kwargs):
            t0, c0 = time.perf_counter(), time.process_time()
            try:
                return timed(fn)(self, *args, **kwargs)
            finally:
                wall, cpu = parts.get(name, (0.0, 0.0))
                parts[name] = (wall + time.perf_counter() - t0, cpu + time.process_time() - c0)
        return wrapper

    run_log.RunSession.on_launch = timed_part("on_launch", original_on_launch)
    run_log.RunSession.finish = timed_part("finish", original_finish)
    run_log.RunSession.__init__ = timed_part("set-up", original_init)  # import rerun, static scene, blueprint
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        warm = load_scene(scene_path, ["output.plot=false", "simulation.distance_m=0.5", *overrides])
        run_dynamics(warm, out_dir=tmp, progress=False, recording=run_log.RecordingOptions())  # compile
        for i in range(repeat):
            for record in (False, True):
                out = os.path.join(tmp, f"{'rrd' if record else 'off'}{i}")
                opts = run_log.RecordingOptions(path=Path(out) / run_log.RRD_NAME if record else None,
                                                decimation=decimation)
                logging_time[0] = 0.0
                parts.clear()
                t0, c0 = time.perf_counter(), time.process_time()
                summary = run_dynamics(scene, out_dir=out, progress=False, recording=opts)
                total, cpu = time.perf_counter() - t0, time.process_time() - c0
                size = os.path.getsize(os.path.join(out, run_log.RRD_NAME)) / 1e6 if record else 0.0
                rows.append({"record": record, "wall": summary["wall_time_s"], "total": total, "cpu": cpu,
                             "logging": logging_time[0], "mb": size, "steps": summary["steps"],
                             "rows": summary.get("rerun", {}).get("rows")})
                print(f"{'rerun   ' if record else 'no-rerun'} wall {summary['wall_time_s']:.2f} s, total {total:.2f} s, "
                      f"CPU (all threads) {cpu:.2f} s, "
                      f"logger {logging_time[0]:.2f} s, .rrd {size:.1f} MB", flush=True)
                if record:  # wall and CPU (process, all threads, during the call) of each part
                    print("    " + ", ".join(f"{k} {w:.2f} s wall / {c:.2f} s CPU" for k, (w, c) in parts.items()),
                          flush=True)
    on = [r for r in rows if r["record"]]
    off = [r for r in rows if not r["record"]]
    best_on, best_off = min(r["wall"] for r in on), min(r["wall"] for r in off)
    print(f"{scene.job.name}: {on[0]['steps']} steps, worlds {len(on[0]['rows'])}, decimation {decimation}, "
          f"rows per world {on[0]['rows']}, .rrd {on[0]['mb']:.1f} MB")
    tot_on, tot_off = min(r["total"] for r in on), min(r["total"] for r in off)
    print(f"stepping wall time, best of {repeat}: no-rerun {best_off:.2f} s, rerun {best_on:.2f} s "
          f"(difference {100 * (best_on / best_off - 1):+.1f} %)")
    print(f"run_dynamics total, best of {repeat}: no-rerun {tot_off:.2f} s, rerun {tot_on:.2f} s "
          f"(difference {100 * (tot_on / tot_off - 1):+.1f} %)")
    cpu_on, cpu_off = min(r["cpu"] for r in on), min(r["cpu"] for r in off)
    print(f"run_dynamics CPU time (all threads), best of {repeat}: no-rerun {cpu_off:.2f} s, rerun {cpu_on:.2f} s "
          f"(difference {100 * (cpu_on / cpu_off - 1):+.1f} %)")
    shares = ", ".join(f"{100 * r['logging'] / tot_off:.1f} %" for r in on)
    print(f"logger time (session set-up, on_launch, final flush) / no-rerun total: {shares} "
          f"({1e6 * min(r['logging'] for r in on) / on[0]['steps']:.1f} us per simulated step)")


def main(argv=None) -> None:
    from taichi_wr.viewer import DEFAULT_BUFFER_STEPS, DEFAULT_DECIMATION

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--run", metavar="SCENE", nargs="?", const="scenes/crh2_r400_v100.toml", default=None,
                   help="time run_dynamics of this scene with and without the recording (see above)")
    p.add_argument("-o", "--override", action="append", default=[], help="scene override for --run (repeatable)")
    p.add_argument("--decimation", type=int, default=DEFAULT_DECIMATION)
    p.add_argument("--buffer-steps", type=int, default=DEFAULT_BUFFER_STEPS)
    p.add_argument("--block", type=int, default=1000, help="steps per log_steps call (per kernel launch)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--null", action="store_true", help="time the NullLogger instead (slicing only)")
    p.add_argument("--sim-us-per-step", type=float, default=None, help="simulation cost to compare with")
    p.add_argument("--out", default=None, help="keep the .rrd here (default: a temporary file)")
    a = p.parse_args(argv)
    if a.run:
        bench_run(a.run, a.decimation, a.repeat, a.override)
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = a.out or os.path.join(tmp, "bench.rrd")
        results = [run(a.decimation, a.buffer_steps, a.block, path, a.null) for _ in range(a.repeat)]
    best = min(results, key=lambda r: r["seconds"])
    times = ", ".join(f"{r['us_per_step']:.2f}" for r in results)
    print(f"decimation {a.decimation}, buffer {a.buffer_steps} rows, block {a.block} steps, "
          f"{best['steps']} steps")
    print(f"rows {best['rows']}, .rrd {best['mb']:.1f} MB, total {best['seconds']:.2f} s "
          f"(best of {a.repeat})")
    print(f"logging cost per simulated step: {best['us_per_step']:.2f} us (runs: {times})")
    print(f"per kept row: {best['us_per_row']:.0f} us")
    if a.sim_us_per_step:
        share = best["us_per_step"] / (best["us_per_step"] + a.sim_us_per_step)
        print(f"share of a run at {a.sim_us_per_step:.1f} us/step of simulation: {100 * share:.1f} %")


if __name__ == "__main__":
    main()

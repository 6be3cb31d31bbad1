"""The dynamics job behind ``taichi-wr run`` for ``kind = "dynamics"`` scenes.

Builds the contact model (:mod:`taichi_wr.io`), the vehicle, the route and a :class:`Simulation`
from the scene; runs the multi-point method and, in the same launch as a second world, the
single-point method for comparison (``[simulation] compare_single_point``); writes
``summary.json``, ``timeseries.parquet`` (``timeseries_single_point.parquet`` for the comparison
world) and the PNG plots of the paper's Figs 16-21 (normal forces and contact positions along the
track, multi- and single-point side by side); returns the summary the CLI prints.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np

from taichi_wr.errors import ConfigError, OutputError, did_you_mean
from taichi_wr.mechanics import ContactParameters
from taichi_wr.scene import Scene

METHOD_LABELS = {False: "multi-point", True: "single-point"}


def vehicle_from_scene(scene: Scene):
    """:class:`VehicleParameters` of the scene's ``[vehicle]`` (preset plus overrides, SI units)."""
    from taichi_wr.vehicle import VehicleParameters  # noqa: PLC0415

    names = {f.name for f in dataclasses.fields(VehicleParameters)}
    values = {}
    for key, value in scene.vehicle.overrides.items():
        if key not in names:
            raise ConfigError(f"[vehicle] overrides: unknown parameter {key!r}{did_you_mean(key, names)}; "
                              f"expected one of: {', '.join(sorted(names))}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"[vehicle] overrides.{key} = {value!r}: expected a finite number (SI units)")
        values[key] = float(value)
    return VehicleParameters(**values)


def contact_parameters(scene: Scene) -> ContactParameters:
    c = scene.contact
    return ContactParameters(
        young_modulus=c.young_modulus_pa,
        poisson_ratio=c.poisson_ratio,
        friction_coefficient=c.friction_coefficient,
        kalker_factor=c.kalker_factor,
        effective_rolling_radius=c.rolling_curvature == "r/cos",
        lateral_curvature=c.lateral_curvature,
    )


def check_simulation(scene: Scene, methods: tuple = (False,)):
    """The :class:`SimulationOptions` of ``[simulation]``, after its range checks (no Taichi)."""
    from taichi_wr.sim.simulate import SimulationOptions  # noqa: PLC0415

    sim = scene.simulation
    if not (0.0 < sim.speed_kmh <= 500.0):
        raise ConfigError(f"[simulation] speed_kmh = {sim.speed_kmh!r}: expected a speed in (0, 500] km/h")
    if not (0.0 < sim.distance_m <= 1e5):
        raise ConfigError(f"[simulation] distance_m = {sim.distance_m!r}: expected (0, 1e5] m")
    if not (0.0 < sim.derail_lift_mm < 50.0):
        raise ConfigError(f"[simulation] derail_lift_mm = {sim.derail_lift_mm!r}: expected (0, 50) mm")
    if not (0.0 <= sim.start_m <= 1e5):
        raise ConfigError(f"[simulation] start_m = {sim.start_m!r}: expected 0 (default) .. 1e5 m")
    try:
        return SimulationOptions(
            dt=sim.dt_s,
            steps_per_launch=sim.steps_per_launch,
            log_every=sim.log_every,
            single_point=tuple(methods),
            normal_law=scene.contact.normal_law,
            lift_limit=sim.derail_lift_mm * 1e-3,
        )
    except ConfigError as exc:  # name the scene keys (dt_s, ...) rather than the option fields
        raise ConfigError(f"[simulation] {exc}") from None


def build_simulation(scene: Scene, *, single_point: bool | None = None, compare: bool | None = None):
    """(Simulation, method flags per world) for a dynamics scene."""
    from taichi_wr import _runtime  # noqa: PLC0415
    from taichi_wr.io import build_model  # noqa: PLC0415
    from taichi_wr.sim.simulate import Simulation  # noqa: PLC0415
    from taichi_wr.track.route import Route  # noqa: PLC0415

    if scene.job.kind != "dynamics":
        raise ConfigError(f"[job] kind = {scene.job.kind!r}: not a dynamics scene")
    sim = scene.simulation
    single = sim.single_point if single_point is None else bool(single_point)
    both = (sim.compare_single_point if compare is None else bool(compare)) and not single
    methods = (False, True) if both else (single,)
    options = check_simulation(scene, tuple(methods))
    _runtime.init(scene.job.arch)
    model, _ = build_model(scene)
    route = Route(scene.route)
    start = sim.start_m if sim.start_m > 0 else None
    vehicle = vehicle_from_scene(scene)
    irregularity = build_scene_irregularity(scene, vehicle, len(methods))
    track = scene.flexible_track if sim.track == "flexible" else None
    simulation = Simulation(model, vehicle, route, speeds=sim.speed_kmh / 3.6, distance=sim.distance_m,
                            start=start, contact=contact_parameters(scene), options=options, n_worlds=len(methods),
                            irregularity=irregularity, track=track)
    return simulation, methods


def build_scene_irregularity(scene: Scene, vehicle, n_worlds: int):
    """The scene's ``[irregularities]`` as a :class:`taichi_wr.track.irregularities.Irregularity`
    covering every wheelset's station over the run: from s = 0 to the leading wheelset's last
    station (carbody start + distance + lc + lw) plus 1 m; relative files resolve against the scene."""
    from taichi_wr.track.irregularities import build_irregularity  # noqa: PLC0415

    sim = scene.simulation
    start = sim.start_m if sim.start_m > 0 else vehicle.lc + vehicle.lw
    length = start + sim.distance_m + vehicle.lc + vehicle.lw + 1.0
    base = Path(scene.path).parent if scene.path else None
    return build_irregularity(scene.irregularities, length_m=length, n_worlds=n_worlds, base_dir=base)


def irregularity_summary(config, irregularity) -> dict:
    """The summary.json "irregularities" block: the settings, the seed(s) and each channel's rms."""
    rms = {}
    if irregularity.source != "none":
        ch = irregularity.channels(0)
        from taichi_wr.track.irregularities import CHANNELS  # noqa: PLC0415

        rms = {f"{name}_rms_mm": float(np.sqrt(np.mean(ch[:, j] ** 2)) * 1e3) for j, name in enumerate(CHANNELS)}
    return {
        **dataclasses.asdict(config),
        "seed": irregularity.seeds[0] if irregularity.seeds else None,
        "seeds": list(irregularity.seeds),
        "tables": irregularity.n_tables,
        "table_range_m": [irregularity.s0, irregularity.s_end],
        **rms,
    }


def assessment_inputs(scene: Scene, simulation, q0) -> dict:
    """What the assessment needs beyond the time series (summary.json "assessment_inputs"): the
    static wheel loads, each wheelset's station offset from the carbody centre, the full-cant arc
    (in wheelset stations) for the quasi-static values, the wheel's flange angle and the friction
    coefficient for Nadal's limit."""
    from taichi_wr.vehicle import body_station_offsets  # noqa: PLC0415
    from taichi_wr.vehicle import params as VP  # noqa: PLC0415

    vp = simulation.vp[0]
    offsets = list(body_station_offsets(float(vp[VP.P_LC]), float(vp[VP.P_LW])))[3:7]
    lengths = simulation.route.config.segment_lengths
    arc = [float(lengths[0] + lengths[1]), float(lengths[0] + lengths[1] + lengths[2])]
    # The flange face: the steepest wheel slope toward the rail's gauge side (tan delta < 0 on the
    # left wheel, > 0 on the right in the model's wheel tables; the flange back has the other sign).
    wheel = simulation.model.wheel
    tan_flange = max(float(np.max(-wheel[:, 0, :, 2])), float(np.max(wheel[:, 1, :, 2])))
    return {
        "static_wheel_load_N": [float(x) for x in q0],
        "wheelset_station_offsets_m": [float(x) for x in offsets],
        "curve_section_m": arc if arc[1] > arc[0] else None,
        "flange_angle_rad": math.atan(tan_flange),
        "friction_coefficient": float(scene.contact.friction_coefficient),
    }


@contextlib.contextmanager
def interrupt_after_launch(enabled: bool = True):
    """Yield ``stop()`` for :meth:`Simulation.run`: after a first Ctrl-C (SIGINT) or SIGTERM (a batch
    scheduler's time limit, ``kill``) it is true, so the run ends after the kernel launch in progress
    and everything up to there is written; a second signal raises KeyboardInterrupt at once (nothing
    more is written). Only in the main thread (signal handlers live there); elsewhere, or where not
    ``enabled``, ``stop()`` is always false."""
    if not enabled or threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    hits = []

    def handler(signum, frame):
        if hits:
            raise KeyboardInterrupt
        hits.append(signum)
        name = "interrupt" if signum == signal.SIGINT else signal.Signals(signum).name
        print(f"\ntaichi-wr: {name}: stopping after this kernel launch and saving the results so far "
              "(Ctrl-C again to abort without saving)", file=sys.stderr, flush=True)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield lambda: bool(hits)
    finally:
        for sig, old_handler in previous.items():
            signal.signal(sig, old_handler)


def run_dynamics(scene: Scene, *, out_dir=None, single_point: bool | None = None, progress: bool = True,
                 write: bool = True, recording=None, stop_on_interrupt: bool = False) -> dict:
    """Run a dynamics scene; write its outputs into ``out_dir`` (default the scene's); return the summary.

    recording: where the rerun recording goes (:class:`taichi_wr.viewer.run_log.RecordingOptions`);
    None: the scene's ``[viewer]`` (``out_dir/run.rrd`` by default, none when ``write`` is false).
    stop_on_interrupt: a Ctrl-C ends the run after the launch in progress and writes everything
    up to there (the summary's ``interrupted``; the CLI), instead of raising KeyboardInterrupt.

    The outputs are written under temporary names and renamed into place together when all are
    written (:class:`taichi_wr._writing.OutputSet`): a full disk raises OutputError naming the file
    and leaves the folder as it was. A recording that could not be written (rerun's file writer
    stopped) is removed and reported in the summary's ``output_errors``; the other outputs are
    still written.
    """
    from taichi_wr.sim import outputs  # noqa: PLC0415
    from taichi_wr.vehicle import static_wheel_loads  # noqa: PLC0415
    from taichi_wr.viewer.run_log import recording_options  # noqa: PLC0415

    out = Path(out_dir) if out_dir else scene.output_dir()
    if recording is None:
        recording = recording_options(scene, out if write else None)
    if write:
        from taichi_wr._writing import check_free_space  # noqa: PLC0415

        check_free_space(out, out)  # a full disk: say so now, not after the run
    t_setup = time.perf_counter()
    simulation, methods = build_simulation(scene, single_point=single_point)
    session = None
    if recording.enabled:
        from taichi_wr.viewer.run_log import RunSession  # noqa: PLC0415 - imports rerun

        session = RunSession(recording, simulation, methods, recording_id=f"{scene.job.name}-{time.time_ns()}")
    setup = time.perf_counter() - t_setup
    bar = None
    if progress:
        from tqdm import tqdm  # noqa: PLC0415

        bar = tqdm(total=round(simulation.distance, 1), unit="m", desc=scene.job.name, leave=False)

    def report(done, total):
        if bar is not None:
            bar.update(max(round(done, 1) - bar.n, 0.0))

    ok = False
    rrd = None
    output_errors = []
    try:
        with interrupt_after_launch(stop_on_interrupt) as stop:
            result = simulation.run(progress=report, on_launch=session.on_launch if session else None, stop=stop)
        ok = True
    finally:
        if bar is not None:
            bar.close()
        if session is not None:
            try:
                # renamed to run.rrd together with the other outputs (below), not before them
                rrd = session.finish(ok, commit=not write)
            except OutputError as exc:
                if not ok:
                    raise
                output_errors.append(str(exc))  # the recording is lost; the results may still fit
    q0 = np.atleast_2d(static_wheel_loads(simulation.vp))[0] / 2.0
    runs = {}
    for w, single in enumerate(methods):
        runs[METHOD_LABELS[single]] = outputs.timeseries_columns(result.log[w], simulation.model, q0)
    main = METHOD_LABELS[methods[0]]
    steps = int(result.world[0, 5])
    sim_time = float(result.world[0, 0])
    summary = {
        "name": scene.job.name,
        "job": "dynamics",
        "method": main,
        "sim_time_s": sim_time,
        "wall_time_s": result.wall_time_s,
        "setup_time_s": setup,
        "compile_time_s": result.compile_time_s,
        "real_time_factor": sim_time / result.wall_time_s if result.wall_time_s > 0 else None,
        "steps": steps,
        "distance_m": float(result.world[0, 1] - simulation.start),
        "speed_kmh": scene.simulation.speed_kmh,
        "dt_s": scene.simulation.dt_s,
        "track": scene.simulation.track,
        "worlds_in_launch": len(methods),
        "spin_radius_m": simulation.spin_radius,
        "static_wheel_load_N": q0.tolist(),
        "route": dataclasses.asdict(scene.route),
        "contact": {"rolling_curvature": scene.contact.rolling_curvature, "normal_law": scene.contact.normal_law,
                    "friction_coefficient": scene.contact.friction_coefficient, "n_points": scene.contact.n_points},
        "derailed": bool(result.status[0] == 6),
        "events": [e for e in result.events() if e["world"] == 0],
        **outputs.summary_metrics(runs[main]),
        "irregularities": irregularity_summary(scene.irregularities, simulation.irregularity),
        "assessment_inputs": assessment_inputs(scene, simulation, q0),
    }
    series = {}
    summary["assessment"] = run_assessment(runs[main], summary, series)
    # Worlds the time loop stopped because a state left the finite range (any method): the CLI
    # reports them as errors after everything up to the stop has been written.
    summary["stopped"] = [
        {**e, "method": METHOD_LABELS[methods[e["world"]]]} for e in result.events() if e["status"] == "non_finite"
    ]
    for w in range(1, len(methods)):
        label = METHOD_LABELS[methods[w]]
        summary[label.replace("-", "_")] = {
            "derailed": bool(result.status[w] == 6),
            "events": [e for e in result.events() if e["world"] == w],
            **outputs.summary_metrics(runs[label]),
        }
    if result.interrupted:
        from taichi_wr.sim import layout as L  # noqa: PLC0415

        row = result.world[0]
        summary["interrupted"] = {"time_s": float(row[L.WORLD_TIME]), "distance_m": float(row[L.WORLD_DISTANCE]),
                                  "steps": int(row[L.WORLD_STEPS])}
    if session is not None:
        summary["rerun"] = {"decimation": recording.decimation, "roots": session.roots,
                            "rows": [lg.rows_emitted for lg in session.loggers]}
    if output_errors:
        summary["output_errors"] = output_errors
    if write:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:  # a name too long, no permission, a file in the way
            raise ConfigError(f"{out}: cannot create the output folder ({exc.strerror or exc})") from None
        from taichi_wr._writing import staged_outputs  # noqa: PLC0415

        with staged_outputs(out) as staged:
            summary["files"] = _write_dynamics_outputs(staged, scene, simulation, methods, runs, summary, series, out, rrd)
        summary["files"]["summary"] = str(out / "summary.json")
    return summary


def _write_dynamics_outputs(staged, scene, simulation, methods, runs, summary, series, out, rrd) -> dict:
    """Write every output file of a run into ``staged`` (temporary names); the summary last. Returns
    {label: final path}."""
    from taichi_wr.sim import outputs  # noqa: PLC0415

    files = {}
    if rrd is not None:
        staged.adopt(rrd, out / rrd.name.removesuffix(".partial"))
        files["rerun"] = str(out / rrd.name.removesuffix(".partial"))
    meta = {"summary": {k: summary[k] for k in ("name", "method", "speed_kmh", "dt_s")}}
    for w, single in enumerate(methods):
        name = "timeseries.parquet" if w == 0 else "timeseries_single_point.parquet"
        with staged.file(out / name) as tmp:
            outputs.write_parquet(runs[METHOD_LABELS[single]], tmp, meta)
        files[METHOD_LABELS[single]] = str(out / name)
    title = f"{scene.job.name}: {scene.simulation.speed_kmh:g} km/h, R = {scene.route.radius_m:g} m ({scene.route.direction})"
    if scene.output.plot:
        plots = [("normal_forces_png", "normal_forces.png",
                  lambda p: outputs.plot_run(runs, p, what="normal_force", title=title)),
                 ("contact_positions_png", "contact_positions.png",
                  lambda p: outputs.plot_run(runs, p, what="position", title=title)),
                 ("wheelset_motion_png", "wheelset_motion.png", lambda p: outputs.plot_motion(runs, p, title=title))]
        if series:
            from taichi_wr.assess import plot_assessment  # noqa: PLC0415

            plots.append(("assessment_png", "assessment.png",
                          lambda p: plot_assessment(summary["assessment"], series, p, title=title)))
        if simulation.irregularity.source != "none":
            from taichi_wr.track.irregularities import plot_irregularity  # noqa: PLC0415

            plots.append(("irregularity_png", "irregularity.png",
                          lambda p: plot_irregularity(simulation.irregularity, p, scene.irregularities,
                                                      title=scene.job.name)))
        for key, name, draw in plots:
            with staged.file(out / name) as tmp:
                draw(tmp)
            files[key] = str(out / name)
    summary["files"] = files
    with staged.file(out / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=2, default=float))
    return files


def run_assessment(columns: dict, summary: dict, series: dict | None = None) -> dict:
    """The summary.json "assessment" block: taichi_wr.assess.assess_columns of the main world's time
    series, or ``{"evaluated": false, "reason": ...}`` where the run cannot be assessed (too short,
    a derailed run's stopped log)."""
    from taichi_wr.assess import assess_columns  # noqa: PLC0415

    try:
        out = assess_columns(columns, summary, series)
    except ConfigError as exc:
        if series is not None:
            series.clear()
        return {"evaluated": False, "reason": str(exc), "pass": None}
    return {"evaluated": True, **out}
def stop_messages(summary: dict) -> list[str]:
    """One line per world stopped by a non-finite state: world, method, wheelset, time, distance,
    quantity, and where the results up to then are."""
    files = summary.get("files", {})
    saved = f"; results up to then saved in {Path(files['summary']).parent}" if "summary" in files else ""
    return [
        f"world {e['world']} ({e['method']}): {e['text']} at t = {e['time_s']:.4f} s, s = {e['distance_m']:.3f} m"
        f"{saved} (see docs/failure_modes.md)"
        for e in summary.get("stopped", [])
    ]


#: A derailment this soon after the start [s] on irregular track is the start on displaced rails.
EARLY_DERAILMENT_S = 0.05


def start_on_irregular_track_hint(summary: dict) -> str:
    """A hint for a run that derailed within EARLY_DERAILMENT_S of its start on irregular track
    without a fade from perfect track (the run starts from the equilibrium on perfect rails, so
    rails displaced by millimetres under a settled wheel mean a Hertz force of MN, or a lifted
    wheel, at the first step: docs/irregularities.md, "Start on perfect track"); else ""."""
    irr = summary.get("irregularities") or {}
    early = [e for e in summary.get("events", []) if e.get("status") == "derailed" and e.get("time_s", 1.0) < EARLY_DERAILMENT_S]
    if irr.get("source", "none") == "none" or not early or irr.get("fade_in_m", 0.0) > 0.0:
        return ""
    return (f"hint: the run derailed within {1e3 * EARLY_DERAILMENT_S:.0f} ms of its start on irregular track without "
            "a fade-in: it starts from "
            "the equilibrium on perfect rails; set [irregularities] fade_start_m at or beyond the leading wheelset's "
            "start station (20 m for the CRH2 from s = 0) and fade_in_m (e.g. 20), docs/irregularities.md "
            "\"Start on perfect track\"")


def print_dynamics(summary: dict, out) -> None:
    """The summary table the CLI prints."""
    print(f"{summary['name']}: {summary['method']}, {summary['speed_kmh']:g} km/h, {summary['distance_m']:.1f} m in "
          f"{summary['sim_time_s']:.2f} s simulated, {summary['wall_time_s']:.1f} s wall "
          f"({summary['real_time_factor']:.2f}x real time; compile/cache {summary['compile_time_s']:.1f} s)", file=out)
    comp = summary.get("single_point")
    header = f"{'wheel':<12} {'max N [kN]':>10} {'max |Y| [kN]':>12} {'max Y/Q':>8} {'max dQ/Q':>9} {'2-point':>8}"
    if comp:
        header += f" | {'single: max N':>13} {'max Y/Q':>8}"
    print(header, file=out)
    for name, m in summary["wheels"].items():
        line = (f"{name:<12} {m['max_normal_force_N'] / 1e3:10.1f} {m['max_lateral_force_N'] / 1e3:12.1f} "
                f"{m['max_Y_over_Q']:8.3f} {m['max_dQ_over_Q']:9.3f} {m['two_point_fraction']:8.1%}")
        if comp:
            s = comp["wheels"][name]
            line += f" | {s['max_normal_force_N'] / 1e3:13.1f} {s['max_Y_over_Q']:8.3f}"
        print(line, file=out)
    for e in summary["events"]:
        print(f"event: {e['text']} at t = {e['time_s']:.3f} s, s = {e['distance_m']:.2f} m, wheelset {e['wheelset']} "
              f"({e['side']})", file=out)
    irr = summary.get("irregularities") or {}
    if irr.get("source", "none") != "none":
        rms = ", ".join(f"{k[:-7]} {v:.2f}" for k, v in irr.items() if k.endswith("_rms_mm"))
        print(f"irregularities: {irr['source']} seed {irr['seed']} (rms mm: {rms})", file=out)
        hint = start_on_irregular_track_hint(summary)
        if hint:
            print(hint, file=out)
    print_assessment(summary.get("assessment") or {}, out)
    for key, value in summary.get("files", {}).items():
        print(f"{key}: {value}", file=out)


def print_assessment(assessment: dict, out, *, every: bool = False) -> None:
    """The verdict of an assessment (taichi_wr.assess) and its failed checks (``every``: all checks)."""
    if not assessment.get("evaluated", True):
        print(f"assessment: not evaluated ({assessment.get('reason')})", file=out)
        return
    checks = assessment.get("checks", [])
    for c in checks:
        if every or c["pass"] is False:
            verdict = {True: "pass", False: "FAIL", None: "n/a"}[c["pass"]]
            value = "-" if c["value"] is None else f"{c['value']:.4g}"
            print(f"  {c['name']:<44} {value:>10} <= {c['limit']:<10.4g} {verdict}", file=out)
    failed = sum(c["pass"] is False for c in checks)
    skipped = sum(c["pass"] is None for c in checks)
    verdict = {True: "PASS", False: "FAIL", None: "not evaluated"}[assessment.get("pass")]
    print(f"assessment (EN 14363 style, docs/assessment.md): {verdict} ({len(checks)} checks, {failed} failed, "
          f"{skipped} not evaluated)", file=out)

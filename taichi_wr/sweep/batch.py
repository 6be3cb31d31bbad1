"""One chunk of a sweep: its cases as ONE batched run, and one result row per case.

:func:`run_chunk` is what the in-process runner calls and what Dask workers run (it is importable,
so a task ships by reference). Everything a worker builds for a chunk that the next chunk can use
stays in this module's cache (``_CACHE``), which lives as long as the worker process: Taichi starts
once per process (:mod:`taichi_wr._runtime`), the fused kernel compiles (or loads from the offline
cache) once per process, and contact models, Delta-r functions and conicities are built once per
distinct profile set.

Dynamics chunk: W cases = W worlds of one :class:`~taichi_wr.sim.simulate.Simulation` (per-world
speed, route, contact parameters, profile set, vehicle; :mod:`taichi_wr.fleet`). Geometry chunk:
the poses of every case in one :func:`~taichi_wr.geometry.solve_static` launch (the cases of a
geometry chunk share the contact model; sweeps over profiles split into one chunk per profile set).

A case that cannot run (a value out of range, profiles without contact) is returned with its error;
if the batch as a whole fails, its cases are run one by one so that only the bad one is lost.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
import traceback

import numpy as np

from taichi_wr.errors import ConfigError, TaichiWRError
from taichi_wr.sweep.cases import case_scene

__all__ = ["DYNAMICS_METRICS", "GEOMETRY_METRICS", "compile_count", "run_chunk"]

_CACHE: dict = {"models": {}, "conicity": {}, "chunks": 0}

#: Result columns of a dynamics case (besides case_index, case_id, the parameters, status, error):
#: name -> (type, value of a failed case). docs/sweeps.md describes each.
DYNAMICS_METRICS = {
    "sim_time_s": ("float", math.nan),
    "distance_m": ("float", math.nan),
    "max_normal_force_N": ("float", math.nan),
    "max_Y_over_Q": ("float", math.nan),
    "max_Y_over_Q_wheel": ("str", ""),
    "max_SumY_N": ("float", math.nan),
    "max_dQ_over_Q": ("float", math.nan),
    "two_point_share": ("float", math.nan),
    "derailed": ("bool", False),
    "derail_wheelset": ("int", -1),
    "derail_side": ("str", ""),
    "derail_distance_m": ("float", math.nan),
    "derail_time_s": ("float", math.nan),
    "max_Tgamma_N": ("float", math.nan),
    "mean_Tgamma_N": ("float", math.nan),
}
#: Result columns of a geometry case.
GEOMETRY_METRICS = {
    "poses": ("int", 0),
    "converged": ("int", 0),
    "two_point_share": ("float", math.nan),
    "two_point_share_left": ("float", math.nan),
    "two_point_share_right": ("float", math.nan),
    "max_abs_delta_r_mm": ("float", math.nan),
    "equivalent_conicity_3mm": ("float", math.nan),
}


def compile_count() -> int:
    """Compiled instances of the fused time-loop kernel in this process (0 before its first launch).

    Each materialisation (a compile or an offline-cache load) adds one; a fleet with new
    parameters, routes or profiles must not add any (tests/test_sweep.py)."""
    from taichi_wr import _runtime  # noqa: PLC0415

    if _runtime.current_arch() is None:
        return 0
    from taichi_wr.sim import _step  # noqa: PLC0415

    return len(_step.kernel_simulate._primal.compiled_kernels)


def _failed(metrics: dict) -> dict:
    return {k: v for k, (_t, v) in metrics.items()}


def _model_key(scene) -> str:
    c = scene.contact
    d = {"profiles": dataclasses.asdict(scene.profiles), "track": dataclasses.asdict(scene.track),
         "contact": [c.n_points, c.spacing, c.wheel_smoothing, c.rail_smoothing],
         "base": os.path.dirname(os.path.abspath(scene.path)) if scene.path else ""}
    return json.dumps(d, sort_keys=True, default=str)


def _model(scene):
    """(ContactModel, TrackLayout) of a scene, built once per process and profile set."""
    from taichi_wr.io import build_model  # noqa: PLC0415

    key = _model_key(scene)
    if key not in _CACHE["models"]:
        _CACHE["models"][key] = build_model(scene)
    return _CACHE["models"][key]


def _error_text(exc: BaseException) -> str:
    if isinstance(exc, TaichiWRError):
        return str(exc)
    return f"{type(exc).__name__}: {exc} | {traceback.format_exc(limit=3).strip().splitlines()[-1]}"


# -- dynamics --------------------------------------------------------------------------------------

def _prepare_dynamics(scene):
    """Everything one world needs, checked (ConfigError for a value out of range)."""
    from taichi_wr.dynamics import check_simulation, contact_parameters, vehicle_from_scene  # noqa: PLC0415
    from taichi_wr.track.route import Route  # noqa: PLC0415

    check_simulation(scene)  # the run command's [simulation] range checks, the same messages
    sim = scene.simulation
    model, _layout = _model(scene)
    return {"model": model, "vehicle": vehicle_from_scene(scene), "route": Route(scene.route),
            "contact": contact_parameters(scene), "speed": sim.speed_kmh / 3.6, "single": bool(sim.single_point)}


def _simulate(scenes, preps):
    """Run W prepared worlds in one Simulation; returns (simulation, result, per-world models)."""
    from taichi_wr.fleet import stack_models  # noqa: PLC0415
    from taichi_wr.sim.simulate import Simulation, SimulationOptions  # noqa: PLC0415

    first = scenes[0].simulation
    options = SimulationOptions(dt=first.dt_s, steps_per_launch=first.steps_per_launch, log_every=first.log_every,
                                single_point=tuple(p["single"] for p in preps),
                                normal_law=scenes[0].contact.normal_law, lift_limit=first.derail_lift_mm * 1e-3)
    unique, sets = [], []
    for p in preps:
        for i, m in enumerate(unique):
            if m is p["model"]:
                sets.append(i)
                break
        else:
            sets.append(len(unique))
            unique.append(p["model"])
    model = stack_models(unique)
    W = len(preps)
    scene = scenes[0]
    if scene.irregularities.per_world:
        raise ConfigError("[irregularities] per_world = true: in a sweep a world's seed would depend on its place in "
                          "the chunk; sweep irregularities.seed instead")
    from taichi_wr.dynamics import build_scene_irregularity  # noqa: PLC0415

    # One shared table (batch-level settings), long enough for the longest vehicle of the chunk.
    longest = max((p["vehicle"] for p in preps), key=lambda v: v.lc + v.lw)
    irregularity = build_scene_irregularity(scene, longest, 1)
    track = scene.flexible_track if first.track == "flexible" else None
    sim = Simulation(model, [p["vehicle"] for p in preps], [p["route"] for p in preps],
                     speeds=np.array([p["speed"] for p in preps]), distance=first.distance_m,
                     start=first.start_m if first.start_m > 0 else None,
                     contact=[p["contact"] for p in preps], options=options, n_worlds=W,
                     profile_sets=np.array(sets) if len(unique) > 1 else None, irregularity=irregularity, track=track)
    return sim, sim.run(), [p["model"] for p in preps]


def _tgamma(log: np.ndarray) -> np.ndarray:
    """(rows, 8) wear number T gamma of each wheel (ws1 left, ws1 right, ...) [N]: the sum over its contacts."""
    from taichi_wr.sim import layout as L  # noqa: PLC0415
    from taichi_wr.types import MAX_CONTACTS  # noqa: PLC0415

    log = log[np.isfinite(log[:, L.LOG_TIME])]
    out = np.zeros((log.shape[0], 8))
    for a in range(4):
        for k in range(2):
            for c in range(MAX_CONTACTS):
                out[:, 2 * a + k] += log[:, L.contact_column(a, k, c, L.LOGC_TGAMMA)]
    return out


def dynamics_metrics(log: np.ndarray, world: np.ndarray, model, q0: np.ndarray, start: float):
    """(metrics row, time-series columns) of one world's log and final world record."""
    from taichi_wr.sim import layout as L  # noqa: PLC0415
    from taichi_wr.sim import outputs  # noqa: PLC0415
    from taichi_wr.types import Status  # noqa: PLC0415

    cols = outputs.timeseries_columns(log, model, q0)
    m = outputs.summary_metrics(cols)
    wheels = m["wheels"]
    worst = max(wheels, key=lambda n: wheels[n]["max_Y_over_Q"])
    tg = _tgamma(log)
    status = Status(int(world[L.WORLD_STATUS]))
    derailed = status == Status.DERAILED
    stopped = status != Status.OK
    ws = int(world[L.WORLD_EVENT_WHEELSET])
    side = int(world[L.WORLD_EVENT_SIDE])
    row = {
        "status": status.label,
        "sim_time_s": float(world[L.WORLD_TIME]),
        "distance_m": float(world[L.WORLD_DISTANCE] - start),
        "max_normal_force_N": max(w["max_normal_force_N"] for w in wheels.values()),
        "max_Y_over_Q": wheels[worst]["max_Y_over_Q"],
        "max_Y_over_Q_wheel": worst,
        "max_SumY_N": max(a["max_abs_SumY_N"] for a in m["axles"].values()),
        "max_dQ_over_Q": max(w["max_dQ_over_Q"] for w in wheels.values()),
        "two_point_share": max(w["two_point_fraction"] for w in wheels.values()),
        "derailed": bool(derailed),
        "derail_wheelset": ws + 1 if derailed and ws >= 0 else -1,
        "derail_side": L.SIDE_LABELS[side] if derailed and side >= 0 else "",
        "derail_distance_m": float(world[L.WORLD_EVENT_DISTANCE] - start) if stopped else math.nan,
        "derail_time_s": float(world[L.WORLD_EVENT_TIME]) if stopped else math.nan,
        "max_Tgamma_N": float(tg.max()) if tg.size else 0.0,
        "mean_Tgamma_N": float(tg.mean(axis=0).max()) if tg.size else 0.0,
    }
    return row, cols


def _run_dynamics(scenes, want_series: bool):
    from taichi_wr.vehicle import static_wheel_loads  # noqa: PLC0415

    rows: list[dict | None] = [None] * len(scenes)
    series = {}
    preps = {}
    for i, scene in enumerate(scenes):
        try:
            preps[i] = _prepare_dynamics(scene)
        except Exception as exc:  # noqa: BLE001 - recorded with the case
            rows[i] = {"status": "failed", "error": _error_text(exc)}
    idx = sorted(preps)
    try:
        outcome = [(_simulate([scenes[i] for i in idx], [preps[i] for i in idx]), idx)] if idx else []
    except Exception:  # noqa: BLE001 - one bad world: run them one by one, keep the good ones
        outcome = []
        for i in idx:
            try:
                outcome.append((_simulate([scenes[i]], [preps[i]]), [i]))
            except Exception as exc:  # noqa: BLE001
                rows[i] = {"status": "failed", "error": _error_text(exc)}
    for (sim, result, models), members in outcome:
        loads = np.atleast_2d(static_wheel_loads(sim.vp)) / 2.0
        for w, i in enumerate(members):
            row, cols = dynamics_metrics(result.log[w], result.world[w], models[w], loads[w % loads.shape[0]], sim.start)
            rows[i] = {**row, "error": ""}
            if want_series:
                series[i] = cols
    return rows, series


# -- geometry --------------------------------------------------------------------------------------

def _conicity_3mm(scene, model, layout) -> float:
    """EN 15302 equivalent conicity at the 3 mm reference amplitude of a profile set (cached)."""
    from taichi_wr.conicity import equivalent_conicity, max_amplitude_m  # noqa: PLC0415
    from taichi_wr.study import delta_r_function  # noqa: PLC0415

    key = _model_key(scene) + json.dumps(dataclasses.asdict(scene.conicity), sort_keys=True)
    if key not in _CACHE["conicity"]:
        y, res = delta_r_function(scene, model, layout, progress=False)
        value = math.nan
        if np.all(res.status == 0) and max_amplitude_m(y, res.delta_r) >= 3e-3:
            e = scene.conicity.e_mm * 1e-3 if scene.conicity.e_mm > 0 else layout.tape_line_y
            con = equivalent_conicity(y, res.delta_r, np.array([3e-3]), e_m=e, r0_m=layout.r0_mean, strict=False)
            value = float(con.tan_gamma_e[0])
        _CACHE["conicity"][key] = value
    return _CACHE["conicity"][key]


def _run_geometry(scenes):
    from taichi_wr.geometry import solve_static  # noqa: PLC0415
    from taichi_wr.io import contact_options  # noqa: PLC0415
    from taichi_wr.study import pose_grid  # noqa: PLC0415

    rows: list[dict | None] = [None] * len(scenes)
    poses = {}
    for i, scene in enumerate(scenes):
        try:
            poses[i] = pose_grid(scene)
        except Exception as exc:  # noqa: BLE001
            rows[i] = {"status": "failed", "error": _error_text(exc)}
    if not poses:
        return rows
    idx = sorted(poses)
    try:
        model, layout = _model(scenes[idx[0]])
        options = contact_options(scenes[idx[0]], layout)
        y = np.concatenate([poses[i][0] for i in idx])
        yaw = np.concatenate([poses[i][1] for i in idx])
        res = solve_static(model, y, yaw, options)  # one launch for every pose of the chunk
        conicity = _conicity_3mm(scenes[idx[0]], model, layout)
    except Exception as exc:  # noqa: BLE001 - the cases share the model: all fail alike
        for i in idx:
            rows[i] = {"status": "failed", "error": _error_text(exc)}
        return rows
    start = 0
    for i in idx:
        n = len(poses[i][0])
        sl = slice(start, start + n)
        start += n
        ok = res.status[sl] == 0
        nc = res.n_contacts[sl]
        conv = max(int(ok.sum()), 1)
        dr = res.delta_r[sl][ok]
        rows[i] = {
            "status": "ok" if ok.all() else "partly_unsolved",
            "error": "",
            "poses": int(n),
            "converged": int(ok.sum()),
            "two_point_share": float(np.sum(ok & (nc.max(axis=1) >= 2)) / conv),
            "two_point_share_left": float(np.sum(ok & (nc[:, 0] >= 2)) / conv),
            "two_point_share_right": float(np.sum(ok & (nc[:, 1] >= 2)) / conv),
            "max_abs_delta_r_mm": float(np.max(np.abs(dr), initial=0.0) * 1e3),
            "equivalent_conicity_3mm": conicity,
        }
    return rows


# -- entry point -----------------------------------------------------------------------------------

def run_chunk(task: dict) -> dict:
    """Run one chunk (a dict from :mod:`taichi_wr.sweep.runner`): ``data`` (the scene's TOML data),
    ``path`` (the scene file), ``kind``, ``arch``, ``cases`` ([{index, case_id, params}]),
    ``timeseries``. Returns {"chunk_id", "rows" (one dict per case, in order), "timeseries"
    {case_id: columns}, "wall_s", "compiles", "pid"}."""
    from taichi_wr import _runtime  # noqa: PLC0415

    t0 = time.perf_counter()
    cases = task["cases"]
    scenes: list = []
    bad: dict[int, str] = {}
    for j, c in enumerate(cases):
        try:
            scenes.append(case_scene(task["data"], c["params"], task["path"], f"{task['path']} case {c['index']}"))
        except ConfigError as exc:
            scenes.append(None)
            bad[j] = str(exc)
    good = [j for j in range(len(cases)) if j not in bad]
    rows: list[dict] = [{"status": "failed", "error": bad[j]} if j in bad else None for j in range(len(cases))]
    series = {}
    if good:
        _runtime.init(task.get("arch", "cpu"))
        sub = [scenes[j] for j in good]
        if task["kind"] == "dynamics":
            got, got_series = _run_dynamics(sub, bool(task.get("timeseries")))
            series = {cases[good[i]]["case_id"]: cols for i, cols in got_series.items()}
        else:
            got = _run_geometry(sub)
        for i, j in enumerate(good):
            rows[j] = got[i]
    metrics = DYNAMICS_METRICS if task["kind"] == "dynamics" else GEOMETRY_METRICS
    full = []
    for c, row in zip(cases, rows):
        full.append({"case_index": c["index"], "case_id": c["case_id"], **{**_failed(metrics), **row}})
    _CACHE["chunks"] += 1
    return {"chunk_id": task["chunk_id"], "rows": full, "timeseries": series, "wall_s": time.perf_counter() - t0,
            "compiles": compile_count(), "pid": os.getpid()}

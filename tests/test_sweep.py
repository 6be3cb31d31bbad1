"""Fleets and sweeps (taichi_wr.fleet, taichi_wr.sweep, ``taichi-wr sweep``; docs/sweeps.md).

* a fleet of W vehicles with different speeds, curves and cant, friction, profiles and suspension
  in one launch equals W separate runs bit for bit (CPU), on the one compiled kernel;
* the T-gamma log column against the contact outputs it is made of;
* case expansion (grid, list, seeded random), strict keys, the lock;
* a sweep whose driver is killed (kill -9) mid-way and re-run ends with exactly the dataset of an
  uninterrupted run (a different chunking, too), a failed case recorded with its error;
* the same sweep on a local Dask cluster of 2 worker processes equals the in-process one, and
  every socket the cluster listens on is on 127.0.0.1;
* a geometry sweep (wear depth x yaw) equals separate static solves.

Simulated distances are 0.6-1 m (a few hundred steps per case).
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import sim_cases as sc
from taichi_wr.errors import ConfigError
from taichi_wr.fleet import stack_models
from taichi_wr.mechanics import ContactParameters
from taichi_wr.sim import layout as L
from taichi_wr.sim.simulate import Simulation, SimulationOptions
from taichi_wr.sweep import expand_cases, read_results, run_sweep
from taichi_wr.sweep.batch import compile_count
from taichi_wr.sweep.runner import SweepLock
from taichi_wr.track.route import Route, RouteConfig
from taichi_wr.types import C_CREEP_FORCE_1, C_CREEP_FORCE_2, C_CREEP_X, C_CREEP_Y, MAX_CONTACTS, Status
from taichi_wr.vehicle import VehicleParameters
from taichi_wr.vehicle import dofs as D

ROOT = Path(__file__).resolve().parent.parent
PROFILES = ROOT / "profiles"


def _arc(radius, cant_mm, direction="left"):
    """Starts on the arc; all the same length (the stacked tables need no padding)."""
    return Route(RouteConfig(direction=direction, radius_m=radius, cant_mm=cant_mm, tangent_in_m=0.0, transition_m=0.0,
                             arc_m=100.0, tangent_out_m=0.0))


def _fleet():
    """Four worlds that differ in everything a fleet can vary per world."""
    models = [sc.lma(), sc.hollow_lma()]
    worlds = [
        dict(speed=15.0, route=_arc(400.0, 120.0), contact=ContactParameters(friction_coefficient=0.3), set=0,
             vehicle=VehicleParameters(r0=sc.R0)),
        dict(speed=25.0, route=_arc(800.0, 60.0, "right"), contact=ContactParameters(friction_coefficient=0.15), set=1,
             vehicle=VehicleParameters(r0=sc.R0, ksy=0.2e6)),
        dict(speed=V80, route=_arc(300.0, 100.0), contact=ContactParameters(friction_coefficient=0.4), set=1,
             vehicle=VehicleParameters(r0=sc.R0, mc=40_000.0)),
        dict(speed=20.0, route=_arc(600.0, 0.0), contact=ContactParameters(friction_coefficient=0.3, kalker_factor=0.7),
             set=0, vehicle=VehicleParameters(r0=sc.R0, kpx=7e6)),
    ]
    return models, worlds


V80 = 80.0 / 3.6
KW = dict(distance=0.6, start=10.0)


def _options():
    return SimulationOptions(steps_per_launch=500, log_every=10)


def _batch(models, worlds):
    stacked = stack_models(models)
    return Simulation(stacked, [w["vehicle"] for w in worlds], [w["route"] for w in worlds],
                      speeds=np.array([w["speed"] for w in worlds]), contact=[w["contact"] for w in worlds],
                      options=_options(), n_worlds=len(worlds), profile_sets=[w["set"] for w in worlds], **KW)


def test_fleet_of_different_vehicles_equals_separate_runs_bitwise():
    """W = 4 worlds with their own speed, curve radius and direction, cant, friction, Kalker
    factor, profiles (new and hollow-worn LMA: two profile sets), suspension and carbody mass (the
    axle load) in ONE launch == four Simulations of one world each, bit for bit: per-world
    parameters are data (rows w % R of the route, forces' and vehicle tables, a profile-set index),
    the worlds share no scratch, and the parallel schedule changes no world's arithmetic. The
    kernel compiles (or loads) once: the number of compiled instances of kernel_simulate does not
    change over the four single runs and the batch (a new world parameter never recompiles)."""
    models, worlds = _fleet()
    singles = []
    for w in worlds:
        one = Simulation(models[w["set"]], w["vehicle"], w["route"], speeds=w["speed"], contact=w["contact"],
                         options=_options(), **KW)
        singles.append((one, one.run()))
        if len(singles) == 1:
            compiled = compile_count()
            assert compiled >= 1
    batch = _batch(models, worlds)
    res = batch.run()
    assert compile_count() == compiled
    assert np.all(res.status == int(Status.OK))
    # the worlds really differ (else the comparison proves little)
    peaks = [np.nanmax(np.abs(res.log[w, :, L.wheel_column(0, 1, L.LOGW_Y)])) for w in range(4)]
    assert len({round(p, 3) for p in peaks}) == 4
    keep = [c for c in range(L.WORLD_NCOL) if c != L.WORLD_ROWS]
    for w, (one, r1) in enumerate(singles):
        np.testing.assert_array_equal(r1.world[0, keep], res.world[w, keep], err_msg=f"world {w}: world record")
        np.testing.assert_array_equal(one.q.to_numpy()[0], batch.q.to_numpy()[w], err_msg=f"world {w}: q")
        np.testing.assert_array_equal(one.qd.to_numpy()[0], batch.qd.to_numpy()[w], err_msg=f"world {w}: qd")
        rows = r1.log.shape[1]
        np.testing.assert_array_equal(r1.log[0], res.log[w, :rows], err_msg=f"world {w}: log")


def test_tgamma_log_column_is_creep_force_times_creepage():
    """LOGC_TGAMMA of a logged step == |T1 xi_x + T2 xi_y| of that step's contacts (contact_out)."""
    models, worlds = _fleet()
    sim = _batch(models, worlds)
    log = sim.launch(20)  # steps 10 and 20 logged; contact_out holds step 20
    contacts = sim._work_arrays["contact_out"].to_numpy()  # (4W, 2, C, C_NCOL_FORCES)
    seen = 0
    for w in range(4):
        for a in range(4):
            for k in range(2):
                count = int(log[w, 1, L.wheel_column(a, k, L.LOGW_NCONT)])
                for c in range(MAX_CONTACTS):
                    got = log[w, 1, L.contact_column(a, k, c, L.LOGC_TGAMMA)]
                    if c < count:
                        ct = contacts[4 * w + a, k, c]
                        want = abs(ct[C_CREEP_FORCE_1] * ct[C_CREEP_X] + ct[C_CREEP_FORCE_2] * ct[C_CREEP_Y])
                        assert got == want
                        seen += got > 0
                    else:
                        assert got == 0.0
    assert seen >= 16  # creep work on most wheels of a curving car


# ------------------------------------------------------------------------------------------------
# Cases

BASE = {
    "job": {"kind": "dynamics", "name": "t"},
    "profiles": {"wheel": str(PROFILES / "LMA_hollow_worn.txt"), "rail": str(PROFILES / "MBench_UIC60_v3.prr"),
                 "wheel_options": {"z_up": False}},
    "track": {"gauge_depth_mm": 16.0, "rail_cant": "file", "flange_back_mm": 1353.0, "r0_mm": 430.0},
    "contact": {"n_points": sc.N_POINTS, "rolling_curvature": "r"},
    "route": {"radius_m": 400.0, "tangent_in_m": 0.0, "transition_m": 0.0, "arc_m": 100.0, "tangent_out_m": 0.0},
    "simulation": {"speed_kmh": 60.0, "distance_m": 0.6, "start_m": 10.0, "steps_per_launch": 500},
}


def _with_sweep(sweep):
    return {**json.loads(json.dumps(BASE)), "sweep": sweep}


def test_grid_list_and_random_cases():
    grid = expand_cases(_with_sweep({"parameters": {"simulation.speed_kmh": [60, 80], "route.radius_m": [300, 500, 700]}}))
    assert [c.params for c in grid[:3]] == [{"simulation.speed_kmh": 60.0, "route.radius_m": r} for r in (300.0, 500.0, 700.0)]
    assert len(grid) == 6 and len({c.case_id for c in grid}) == 6 and [c.index for c in grid] == list(range(6))
    listed = expand_cases(_with_sweep({"mode": "list", "cases": [{"simulation.speed_kmh": 70},
                                                                  {"vehicle.overrides.ksy": 2e5}]}))
    assert [c.params for c in listed] == [{"simulation.speed_kmh": 70.0}, {"vehicle.overrides.ksy": 2e5}]
    spec = {"mode": "random", "samples": 5, "seed": 3,
            "parameters": {"contact.friction_coefficient": [0.1, 0.4], "route.direction": {"choices": ["left", "right"]}}}
    a, b = expand_cases(_with_sweep(spec)), expand_cases(_with_sweep(spec))
    assert [c.params for c in a] == [c.params for c in b]  # seeded
    mu = [c.params["contact.friction_coefficient"] for c in a]
    assert all(0.1 <= m < 0.4 for m in mu) and len(set(mu)) == 5
    other = expand_cases(_with_sweep({**spec, "seed": 4}))
    assert [c.params for c in other] != [c.params for c in a]
    # the identity follows the scene: the same case of another scene is another case
    changed = _with_sweep({"parameters": {"simulation.speed_kmh": [60, 80], "route.radius_m": [300, 500, 700]}})
    changed["contact"]["friction_coefficient"] = 0.25
    assert expand_cases(changed)[0].case_id != grid[0].case_id


@pytest.mark.parametrize("sweep, match", [
    ({"parameters": {"simulation.speed_kph": [60]}}, "speed_kph"),
    ({"parameters": {"vehicle.overrides.kzz": [1.0]}}, "kzz"),
    ({"parameters": {"nosuch.key": [1.0]}}, "nosuch"),
    ({"parameters": {"speed": [1.0]}}, "dotted"),
    ({"parameters": {"simulation.speed_kmh": []}}, "non-empty"),
    ({"parameters": {"simulation.speed_kmh": [60, 60]}}, "same"),
    ({"mode": "random", "parameters": {"simulation.speed_kmh": [60, 80]}}, "samples"),
    ({"mode": "grid", "paramters": {}}, "paramters"),
    ({"mode": "lattice"}, "mode"),
    ({}, "at least one"),
])
def test_bad_sweep_tables_are_rejected_by_name(sweep, match):
    with pytest.raises(ConfigError, match=match):
        expand_cases(_with_sweep(sweep))


def test_a_case_the_scene_rejects_is_a_failed_case_not_an_error():
    cases = expand_cases(_with_sweep({"mode": "list", "cases": [{"simulation.speed_kmh": 60},
                                                                  {"simulation.speed_kmh": "fast"}]}))
    assert cases[0].error == "" and "speed_kmh" in cases[1].error


def test_a_second_sweep_into_the_same_folder_is_refused(tmp_path):
    scene = _write_scene(tmp_path, {"parameters": {"simulation.speed_kmh": [60]}})
    out = tmp_path / "out"
    out.mkdir()
    lock = SweepLock(out)
    lock.acquire()  # held by this (live) process, as a running sweep holds it
    try:
        with pytest.raises(ConfigError, match="another sweep"):
            run_sweep(scene, out, progress=False)
    finally:
        lock.release()
    # a lock left by a dead process is taken over
    (out / ".sweep.lock").write_text(json.dumps({"pid": _dead_pid(), "host": os.uname().nodename}))
    SweepLock(out).acquire()


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


# ------------------------------------------------------------------------------------------------
# Sweeps: resume after kill -9, Dask

SWEEP = {"timeseries": True,
         "parameters": {"simulation.speed_kmh": [60.0, 90.0, 600.0], "contact.friction_coefficient": [0.2, 0.4]}}


def _write_scene(folder: Path, sweep, base=None) -> Path:
    import tomllib  # noqa: PLC0415,F401 - 3.11+: the test writes TOML by hand below

    data = {**(base or BASE), "sweep": sweep}
    path = folder / "sweep.toml"
    path.write_text(_toml(data))
    return path


def _toml(data: dict) -> str:
    """A tiny TOML writer for the test scenes (tables of scalars, arrays and inline tables)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{json.dumps(k)} = {value(x)}" for k, x in v.items()) + " }"
        raise TypeError(v)

    lines = []
    for section, table in data.items():
        lines.append(f"[{section}]")
        lines += [f"{json.dumps(k)} = {value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    env["TAICHI_WR_CACHE"] = str(ROOT / ".ti_cache")  # the kernels the test session compiled
    return env


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted in-process sweep (chunks of 4 cases)."""
    folder = tmp_path_factory.mktemp("sweep_ref")
    scene = _write_scene(folder, SWEEP)
    summary = run_sweep(scene, folder / "out", chunk_size=4, progress=False)
    return scene, summary


def test_in_process_sweep_rows(reference):
    """One row per case with its parameters and metrics; the 600 km/h cases fail with their error
    and the others run (the sweep goes on)."""
    _scene, summary = reference
    t = summary["table"]
    assert t.num_rows == 6 and t.column("case_index").to_pylist() == list(range(6))
    rows = t.to_pylist()
    for r in rows:
        if r["simulation.speed_kmh"] == 600.0:
            assert r["status"] == "failed" and "speed_kmh" in r["error"] and np.isnan(r["max_Y_over_Q"])
        else:
            assert r["status"] == "ok" and r["error"] == ""
            assert 30e3 < r["max_normal_force_N"] < 500e3 and 0 <= r["two_point_share"] <= 1
            assert r["max_Tgamma_N"] > 0 and not r["derailed"] and r["derail_wheelset"] == -1
            assert r["distance_m"] == pytest.approx(0.6, abs=0.03)
    ok = [r for r in rows if r["status"] == "ok"]
    assert len({r["max_Y_over_Q"] for r in ok}) == 4  # friction and speed change the result
    assert summary["failed"] == 2
    # time series on request: the documented columns (taichi_wr.sim.outputs), whose maxima are the row's
    import pyarrow.parquet as pq  # noqa: PLC0415

    files = sorted(Path(summary["out"], "timeseries").glob("case-*.parquet"))
    assert len(files) == 4
    for r in ok:
        f = Path(summary["out"], "timeseries", f"case-{r['case_index']:06d}-{r['case_id']}.parquet")
        ts = pq.read_table(f).to_pydict()
        y_q = max(max(ts[f"ws{a}_{s}_Y_over_Q"]) for a in range(1, 5) for s in ("left", "right"))
        assert y_q == r["max_Y_over_Q"]
        assert len(ts["time_s"]) == round(r["sim_time_s"] / 1e-4) // 10


def test_a_sweep_case_equals_taichi_wr_run_of_its_scene(reference):
    """Case 1 (60 km/h, mu 0.4) of the in-process sweep == run_dynamics of the scene with those two
    values (the `taichi-wr run` path, multi-point only): the same peaks, bit for bit."""
    from taichi_wr.dynamics import run_dynamics  # noqa: PLC0415
    from taichi_wr.sweep.cases import case_scene  # noqa: PLC0415

    scene_path, summary = reference
    row = summary["table"].to_pylist()[1]
    params = {"simulation.speed_kmh": row["simulation.speed_kmh"],
              "contact.friction_coefficient": row["contact.friction_coefficient"],
              "simulation.compare_single_point": False}
    one = case_scene({**BASE, "sweep": SWEEP}, params, str(scene_path), "t")
    run = run_dynamics(one, progress=False, write=False)
    wheels = run["wheels"]
    assert row["max_normal_force_N"] == max(w["max_normal_force_N"] for w in wheels.values())
    assert row["max_Y_over_Q"] == max(w["max_Y_over_Q"] for w in wheels.values())
    assert row["max_dQ_over_Q"] == max(w["max_dQ_over_Q"] for w in wheels.values())
    assert row["max_SumY_N"] == max(a["max_abs_SumY_N"] for a in run["axles"].values())
    assert row["sim_time_s"] == run["sim_time_s"]


def test_killed_sweep_restarted_equals_uninterrupted(reference, tmp_path):
    """kill -9 of the driver after its first chunk file, then the same command again (other chunk
    sizes): the dataset equals the uninterrupted run's exactly (no case lost, none twice)."""
    scene, ref = reference
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "taichi_wr.cli", "sweep", str(scene), "--out", str(out), "--quiet"]
    proc = subprocess.Popen([*cmd, "--chunk-size", "1"], env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    deadline = time.time() + 600
    while time.time() < deadline and proc.poll() is None:
        if len(list((out / "cases").glob("chunk-*.parquet"))) >= 2:
            break
        time.sleep(0.02)
    assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    proc.stderr.close()
    written = len(list((out / "cases").glob("chunk-*.parquet")))
    assert 2 <= written < 6  # stopped mid-way: 6 chunks of one case when complete
    assert (out / ".sweep.lock").exists()  # left behind by the killed driver: stale, taken over
    done = subprocess.run([*cmd, "--chunk-size", "3"], env=_env(), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"{written} already done" in done.stdout  # one case per chunk file
    got = read_results(out)
    assert got.column("case_id").to_pylist() == ref["table"].column("case_id").to_pylist()
    assert _same_table(got, ref["table"])
    import pyarrow.parquet as pq  # noqa: PLC0415

    assert _same_table(pq.read_table(out / "results.parquet"), ref["table"])
    assert not (out / ".sweep.lock").exists()
    assert (out / "heatmap_max_Y_over_Q.png").stat().st_size > 0  # the CLI's heat map over the two swept keys
    # a third run finds everything done and changes nothing
    again = run_sweep(scene, out, progress=False)
    assert again["ran"] == 0 and _same_table(again["table"], ref["table"])


def _same_table(a, b) -> bool:
    """Equal schemas and values bit for bit (NaN == NaN: a failed case's metrics are NaN)."""
    import struct  # noqa: PLC0415

    def key(v):
        return struct.pack("<d", v) if isinstance(v, float) else v

    if a.schema != b.schema or a.num_rows != b.num_rows:
        return False
    return all([key(v) for v in a.column(n).to_pylist()] == [key(v) for v in b.column(n).to_pylist()]
               for n in a.column_names)


def _listening(pids):
    import psutil  # noqa: PLC0415

    out = []
    for c in psutil.net_connections(kind="inet"):
        if c.status == psutil.CONN_LISTEN and c.pid in pids:
            out.append(c.laddr)
    return out


def test_dask_cluster_of_two_workers_equals_in_process_and_listens_on_localhost(reference, tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    import psutil  # noqa: PLC0415

    from taichi_wr.sweep import local_cluster  # noqa: PLC0415

    scene, ref = reference
    for key, value in _env().items():
        monkeypatch.setenv(key, value)  # the worker processes inherit it
    with local_cluster(2) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        pids = {os.getpid(), *(p.pid for p in psutil.Process().children(recursive=True))}
        summary = run_sweep(scene, tmp_path / "out", scheduler=cluster.scheduler_address, chunk_size=2,
                            progress=False)
        addrs = _listening(pids)
    assert addrs, "the cluster listens somewhere"
    assert all(a.ip == "127.0.0.1" for a in addrs), addrs
    assert summary["chunks_run"] == 3 and summary["worker_pids"] and os.getpid() not in summary["worker_pids"]
    assert summary["compiled_kernels_per_process"] == 1  # each worker: one kernel_simulate for all its chunks
    assert _same_table(summary["table"], ref["table"])


def test_geometry_sweep_equals_separate_static_solves(tmp_path):
    """Wear depth x yaw over a short y grid: each case's two-point share and max |Delta-r| equal
    those of its own solve_static (the chunk's poses go in one launch per profile set)."""
    from taichi_wr.geometry import solve_static  # noqa: PLC0415
    from taichi_wr.io import make_model  # noqa: PLC0415
    from taichi_wr.scene import scene_from_dict  # noqa: PLC0415
    from taichi_wr.study import pose_grid  # noqa: PLC0415
    from taichi_wr.sweep.cases import case_scene  # noqa: PLC0415

    base = {
        "job": {"kind": "geometry", "name": "g"},
        "profiles": {"wheel": str(PROFILES / "LMA_reconstructed.txt"), "rail": str(PROFILES / "MBench_UIC60_v3.prr"),
                     "wheel_options": {"z_up": False}},
        "track": {"gauge_depth_mm": 16.0, "rail_cant": "file", "flange_back_mm": 1353.0, "r0_mm": 430.0},
        "contact": {"n_points": sc.N_POINTS},
        "conicity": {"y_max_mm": 8.0, "y_step_mm": 0.1},
        "poses": {"y_mm": "-2:6:0.25"},
    }
    sweep = {"parameters": {"profiles.wheel_wear.depth_mm": [0.0, 1.0], "poses.yaw_mrad": [0.0, 15.0]}}
    scene = _write_scene(tmp_path, sweep, base)
    summary = run_sweep(scene, tmp_path / "out", progress=False)
    rows = summary["table"].to_pylist()
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows)
    data = {**base, "sweep": sweep}
    for r in rows:
        params = {"profiles.wheel_wear.depth_mm": r["profiles.wheel_wear.depth_mm"], "poses.yaw_mrad": r["poses.yaw_mrad"]}
        one = case_scene(data, params, str(scene), "t")
        model, _layout, options = make_model(one)
        y, yaw = pose_grid(one)
        res = solve_static(model, y, yaw, options)
        nc = res.n_contacts
        assert r["two_point_share"] == np.mean(nc.max(axis=1) >= 2)
        assert r["max_abs_delta_r_mm"] == np.max(np.abs(res.delta_r)) * 1e3
    worn = [r for r in rows if r["profiles.wheel_wear.depth_mm"] == 1.0]
    new = [r for r in rows if r["profiles.wheel_wear.depth_mm"] == 0.0]
    assert all(r["two_point_share"] > 0 for r in worn) and all(r["two_point_share"] == 0 for r in new)
    assert worn[0]["equivalent_conicity_3mm"] != new[0]["equivalent_conicity_3mm"]
    assert np.isfinite(new[0]["equivalent_conicity_3mm"])

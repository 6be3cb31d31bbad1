"""The rerun recording of real runs (issue 9): ``taichi-wr run`` writes DIR/run.rrd by default.

Short runs (2 m of the CRH2 scene, 400 wheel points, 500 steps per launch so that several launches
feed the logger) through the CLI; the .rrd is read back with ``rerun.chunk.RrdReader``
(/work/shared/spec/apifacts.md): the footer (``store()``), the entities of both worlds, the two
timelines, logged forces and positions equal to ``timeseries.parquet`` at the kept rows, and the
blueprint in the file. Also: --no-rerun, the [viewer] table, derailment events, the channels of a
log block against the time-series table, and a geometry study on its lateral-shift timeline.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from taichi_wr.errors import ConfigError
from taichi_wr.sim import layout as L
from taichi_wr.types import MAX_CONTACTS
from taichi_wr.viewer import DEFAULT_DECIMATION, NullLogger

pytest.importorskip("rerun")
import pyarrow as pa  # noqa: E402
import pyarrow.compute as pc  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402
from rerun.chunk import RrdReader  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "scenes" / "crh2_r400_v100.toml"
PROFILES = ROOT / "profiles"
SHORT = ["-o", "simulation.distance_m=2.0", "-o", "contact.n_points=400", "-o", "simulation.steps_per_launch=500",
         "-o", "output.plot=false"]
SIDES = ("left", "right")


def _cli(argv, capsys):
    from taichi_wr.cli import main

    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """One CLI run with the default recording (both worlds), rerun in strict mode (a bad-input
    warning of the SDK raises)."""
    import rerun as rr

    from taichi_wr.cli import main

    out = tmp_path_factory.mktemp("run") / "out"
    old = rr.strict_mode()
    rr.set_strict_mode(True)
    try:
        assert main(["run", str(SCENE), "--out", str(out), "--quiet", *SHORT]) == 0
    finally:
        rr.set_strict_mode(old)
    return out


def _chunks(path, store=None):
    return list(RrdReader(str(path)).stream(store=store).to_chunks())


def _table(chunks, entity, index="sim_time"):
    batches = [c.to_record_batch() for c in chunks if c.entity_path == entity and not c.is_static]
    assert batches, f"no temporal rows for {entity}"
    return pa.concat_tables([pa.Table.from_batches([b]) for b in batches]).sort_by(index)


def _scalars(tbl):
    col = tbl.column("Scalars:scalars").combine_chunks()
    return pc.list_flatten(col).to_numpy(zero_copy_only=False).reshape(len(tbl), -1)


def _kept_rows(n_rows: int, decimation: int = DEFAULT_DECIMATION, log_every: int = 10) -> np.ndarray:
    """Parquet rows the recording keeps: row j holds step (j + 1) * log_every."""
    j = np.arange(n_rows)
    return j[((j + 1) * log_every) % decimation == 0]


def test_default_run_writes_run_rrd_with_both_worlds(default_run):
    path = default_run / "run.rrd"
    summary = json.loads((default_run / "summary.json").read_text())
    assert summary["files"]["rerun"] == str(path)
    assert summary["rerun"]["roots"] == ["multi_point", "single_point"]
    assert summary["rerun"]["decimation"] == DEFAULT_DECIMATION
    assert not (default_run / "run.rrd.partial").exists()
    RrdReader(str(path)).store()  # raises where the footer is missing
    chunks = _chunks(path)
    paths = {c.entity_path for c in chunks}
    for root in ("multi_point", "single_point"):
        expected = {
            f"/{root}/wheelset1/left/contact1/normal_force",
            f"/{root}/wheelset1/left/contact1/lateral_creep_force",
            f"/{root}/wheelset1/left/contact1/position_on_wheel",
            f"/{root}/wheelset1/left/contact1/position_on_rail",
            f"/{root}/wheelset4/right/Y",
            f"/{root}/wheelset4/right/Q",
            f"/{root}/wheelset4/right/Y_over_Q",
            f"/{root}/wheelset4/right/two_point",
            f"/{root}/wheelset2/lateral",
            f"/{root}/wheelset2/yaw",
            f"/{root}/wheelset2/roll",
            f"/{root}/wheelset2/sum_Y",
            f"/{root}/carbody/displacement",
            f"/{root}/bogie1/rotation",
            f"/{root}/world/track/centre_line",
            f"/{root}/world/track/rails",
            f"/{root}/world/wheelset1",
            f"/{root}/world/wheelset1/shape",
            f"/{root}/world/contacts/points",
            f"/{root}/world/contacts/forces",
            f"/{root}/profiles/wheelset1/right/rail",
            f"/{root}/profiles/wheelset1/right/wheel",
            f"/{root}/profiles/wheelset1/right/contacts",
        }
        assert expected <= paths, sorted(expected - paths)
    # the single-point method has one contact per wheel: no second slot
    assert not any(p.startswith("/single_point/") and "/contact2/" in p for p in paths)
    tbl = _table(chunks, "/multi_point/wheelset1/left/Q")
    assert tbl.schema.field("sim_time").type == pa.duration("ns")
    assert tbl.schema.field("distance_mm").type == pa.int64()
    assert len(tbl) == summary["rerun"]["rows"][0] == len(_kept_rows(summary["steps"] // 10))


@pytest.mark.parametrize(("root", "parquet"), [("multi_point", "timeseries.parquet"),
                                                ("single_point", "timeseries_single_point.parquet")])
def test_logged_columns_equal_the_timeseries_table(default_run, root, parquet):
    """Every wheel's Q and Y, every valid slot's normal force and position on the wheel, every
    wheelset's lateral displacement: the recording holds the Parquet values of the kept rows."""
    ts = pq.read_table(default_run / parquet).to_pydict()
    kept = _kept_rows(len(ts["time_s"]))
    chunks = _chunks(default_run / "run.rrd")
    t_ns = np.round(np.asarray(ts["time_s"]) * 1e9).astype(np.int64)
    d_mm = np.round(np.asarray(ts["distance_m"]) * 1e3).astype(np.int64)
    checked = 0
    for a in range(1, 5):
        tbl = _table(chunks, f"/{root}/wheelset{a}/lateral")
        np.testing.assert_array_equal(tbl.column("sim_time").cast(pa.int64()).to_numpy(), t_ns[kept])
        np.testing.assert_array_equal(tbl.column("distance_mm").to_numpy(), d_mm[kept])
        np.testing.assert_array_equal(_scalars(tbl)[:, 0], np.asarray(ts[f"ws{a}_y_mm"])[kept])
        np.testing.assert_array_equal(_scalars(_table(chunks, f"/{root}/wheelset{a}/sum_Y"))[:, 0],
                                      np.asarray(ts[f"ws{a}_SumY_N"])[kept])
        for side in SIDES:
            pre = f"ws{a}_{side}"
            for leaf, col in (("Q", "Q_N"), ("Y", "Y_N")):
                got = _scalars(_table(chunks, f"/{root}/wheelset{a}/{side}/{leaf}"))[:, 0]
                np.testing.assert_array_equal(got, np.asarray(ts[f"{pre}_{col}"])[kept], err_msg=f"{root} {pre} {leaf}")
            count = np.asarray(ts[f"{pre}_n_contacts"])[kept]
            for c in range(MAX_CONTACTS):
                on = count > c
                if not on.any():
                    continue
                for leaf, col in (("normal_force", "normal_force_N"), ("position_on_wheel", "wheel_y_mm"),
                                  ("position_on_rail", "rail_y_mm")):
                    tbl = _table(chunks, f"/{root}/wheelset{a}/{side}/contact{c + 1}/{leaf}")
                    row_ns = tbl.column("sim_time").cast(pa.int64()).to_numpy()
                    vals = _scalars(tbl)[:, 0]
                    at = np.searchsorted(t_ns[kept], row_ns)
                    assert np.all(t_ns[kept][at] == row_ns)
                    expected = np.where(on[at], np.asarray(ts[f"{pre}_c{c + 1}_{col}"])[kept][at], np.nan)
                    np.testing.assert_array_equal(vals, expected, err_msg=f"{root} {pre} c{c + 1} {leaf}")
                    np.testing.assert_array_equal(np.isfinite(vals), on[at])
                    assert on[at].sum() == on.sum()  # every kept row with the contact is logged
                    checked += 1
    assert checked >= 3 * 8  # at least contact 1 of every wheel
    # 3-D markers: one per valid contact of the row (wheelset, side, slot order), radius ~ N^(1/3)
    from taichi_wr.viewer.rerun_logger import POINT_RADIUS_3D, POINT_REFERENCE_FORCE

    pts = _table(chunks, f"/{root}/world/contacts/points")
    normal = np.stack([np.asarray(ts[f"ws{a}_{side}_c{c + 1}_normal_force_N"])[kept]
                       for a in range(1, 5) for side in SIDES for c in range(MAX_CONTACTS)], axis=1)
    count = np.stack([np.asarray(ts[f"ws{a}_{side}_n_contacts"])[kept] for a in range(1, 5) for side in SIDES], axis=1)
    valid = (np.arange(MAX_CONTACTS) < count[..., None]).reshape(len(kept), -1)
    radii = pc.list_flatten(pts.column("Points3D:radii").combine_chunks()).to_numpy(zero_copy_only=False)
    expected = np.clip(POINT_RADIUS_3D * np.cbrt(normal[valid] / POINT_REFERENCE_FORCE), 0.2 * POINT_RADIUS_3D,
                       2.5 * POINT_RADIUS_3D)
    np.testing.assert_allclose(radii, expected, rtol=1e-6)  # float32 in the file


def test_the_blueprint_is_in_the_file_and_names_logged_entities(default_run):
    path = default_run / "run.rrd"
    blueprints = RrdReader(str(path)).blueprints()
    assert len(blueprints) == 1
    logged = {c.entity_path for c in _chunks(path)}
    names, origins, queries, timelines = [], [], [], []
    for c in _chunks(path, store=blueprints[0]):
        rb = c.to_record_batch()
        cols = rb.schema.names
        for col, sink in (("ContainerBlueprint:display_name", names), ("ViewBlueprint:display_name", names),
                          ("ViewBlueprint:space_origin", origins), ("ViewContents:query", queries),
                          ("TimePanelBlueprint:timeline", timelines)):
            if col in cols:
                for value in rb.column(col).to_pylist():
                    sink.extend(value if isinstance(value, list) else [value])
    assert {"comparison", "multi-point", "single-point"} <= set(names)
    assert "multi-point: wheelset1 right normal forces [N]" in names
    assert "single-point: wheelset1 right normal forces [N]" in names
    assert timelines == ["sim_time"]
    for origin in origins:  # every view looks at a logged subtree
        if origin != "/":
            assert any(p == origin or p.startswith(origin + "/") for p in logged), origin
    explicit = [q[2:] for q in queries if q.startswith("+ /")]
    assert explicit
    for entity in explicit:  # every series a view names is logged, but contact slots that stayed empty
        assert entity in logged or "/contact" in entity, entity
    assert "/multi_point/wheelset1/right/contact1/normal_force" in explicit


def test_the_rerun_cli_loads_the_recording(default_run):
    """``rerun rrd verify`` loads and interprets every chunk (it exits 0 on garbage, so the message
    is checked: apifacts.md), and prints no warning."""
    import shutil
    import subprocess

    exe = shutil.which("rerun")
    if exe is None:
        pytest.skip("the rerun CLI is not on PATH")
    out = subprocess.run([exe, "rrd", "verify", str(default_run / "run.rrd")], capture_output=True, text=True,
                         timeout=300, env={"RERUN_ANALYTICS": "0", "PATH": str(Path(exe).parent)})
    assert out.returncode == 0, out.stderr
    assert "1 file verified without error" in out.stderr
    assert "WARN" not in out.stderr and "ERROR" not in out.stderr


def test_no_rerun_writes_no_recording(tmp_path, capsys):
    out = tmp_path / "out"
    code, stdout, err = _cli(["run", SCENE, "--out", out, "--quiet", "--no-rerun", *SHORT,
                              "-o", "simulation.distance_m=0.5"], capsys)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert not (out / "run.rrd").exists() and not (out / "run.rrd.partial").exists()
    assert "rerun" not in summary["files"] and "rerun" not in summary
    assert (out / "timeseries.parquet").is_file()
    assert "rerun:" not in stdout


def test_viewer_table_can_turn_the_recording_off_and_set_the_decimation(tmp_path, capsys):
    out = tmp_path / "off"
    code, _, err = _cli(["run", SCENE, "--out", out, "--quiet", *SHORT, "-o", "simulation.distance_m=0.5",
                         "-o", "viewer.rerun=false"], capsys)
    assert code == 0, err
    assert not (out / "run.rrd").exists()
    out = tmp_path / "dec"
    code, _, err = _cli(["run", SCENE, "--out", out, "--quiet", *SHORT, "-o", "simulation.distance_m=0.5",
                         "-o", "simulation.compare_single_point=false", "--decimation", "50"], capsys)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["rerun"]["roots"] == ["multi_point"] and summary["rerun"]["decimation"] == 50
    n_rows = summary["steps"] // 10
    assert summary["rerun"]["rows"] == [len(_kept_rows(n_rows, 50))]
    assert len(_table(_chunks(out / "run.rrd"), "/multi_point/wheelset1/left/Q")) == len(_kept_rows(n_rows, 50))


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--decimation", "15"], "multiple of [simulation] log_every = 10"),
        (["-o", "viewer.decimation=25"], "multiple of [simulation] log_every = 10"),
        (["--decimation", "0"], "expected an integer >= 1"),
        (["-o", "viewer.decimaton=20"], "unknown key 'decimaton' in [viewer]"),
        (["-o", "viewer.rerun=1"], "[viewer] rerun = 1: expected true or false"),
        (["--no-rerun", "--spawn"], "--no-rerun: cannot be combined"),
        (["--connect", "localhost:9876"], "expected a rerun gRPC URL"),
    ],
)
def test_bad_recording_options_are_one_line_errors(extra, message, tmp_path, capsys):
    code, _, err = _cli(["run", SCENE, "--out", tmp_path / "x", "--quiet", *extra], capsys)
    assert code == 2, err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "x" / "run.rrd").exists()


def test_viewer_defaults_agree():
    from taichi_wr.scene import ViewerConfig
    from taichi_wr.viewer import DEFAULT_BUFFER_STEPS

    assert ViewerConfig().decimation == DEFAULT_DECIMATION
    assert ViewerConfig().buffer_steps == DEFAULT_BUFFER_STEPS
    assert ViewerConfig().rerun is True


# --------------------------------------------------------------------------------------------------
# The channels of a log block, and events, from the simulation itself


@pytest.fixture(scope="module")
def short_result():
    from taichi_wr.dynamics import build_simulation
    from taichi_wr.scene import load_scene

    scene = load_scene(SCENE, ["simulation.distance_m=1.0", "contact.n_points=400", "simulation.steps_per_launch=500"])
    sim, methods = build_simulation(scene)
    return sim, sim.run()


def test_channels_from_log_match_the_timeseries_table(short_result):
    """channels_from_log (what the recording gets) against sim.outputs.timeseries_columns (the
    Parquet table) on the same log rows, and the lateral creep force's decomposition: the normal
    force recovered from the logged (F_y, F_z) on n = (0, -sin d, cos d) is the logged N."""
    from taichi_wr.sim.outputs import timeseries_columns
    from taichi_wr.viewer.run_log import channels_from_log

    sim, res = short_result
    log = res.log[0]
    cols = timeseries_columns(log, sim.model, np.full(4, 5.6e4))
    t, d, ch = channels_from_log(log, sim.model)
    np.testing.assert_array_equal(t, cols["time_s"])
    np.testing.assert_array_equal(d, cols["distance_m"])
    sign = (1.0, -1.0)
    for a in range(4):
        np.testing.assert_array_equal(ch["wheelset_q"][:, a, 1] * 1e3, cols[f"ws{a + 1}_y_mm"])
        for k, side in enumerate(SIDES):
            pre = f"ws{a + 1}_{side}"
            np.testing.assert_array_equal(ch["wheel_Q"][:, a, k], cols[f"{pre}_Q_N"])
            np.testing.assert_array_equal(-sign[k] * ch["wheel_Y"][:, a, k], cols[f"{pre}_Y_N"])
            np.testing.assert_array_equal(ch["contact_valid"][:, a, k].sum(axis=1), cols[f"{pre}_n_contacts"])
            for c in range(MAX_CONTACTS):
                cp = f"{pre}_c{c + 1}"
                np.testing.assert_array_equal(ch["contact_normal_force"][:, a, k, c], cols[f"{cp}_normal_force_N"])
                np.testing.assert_array_equal(ch["contact_wheel_y_mm"][:, a, k, c], cols[f"{cp}_wheel_y_mm"])
                np.testing.assert_array_equal(ch["contact_rail_y_mm"][:, a, k, c], cols[f"{cp}_rail_y_mm"])
    valid = ch["contact_valid"]
    assert valid[:, :, :, 0].all()
    angle = np.where(valid, log[:, L.LOG_CONTACT:].reshape(len(log), 4, 2, MAX_CONTACTS, L.LOGC_NCOL)[..., L.LOGC_ANGLE], 0)
    fy, fz = ch["contact_force"][..., 1], ch["contact_force"][..., 2]
    normal = -np.sin(angle) * fy + np.cos(angle) * fz
    np.testing.assert_allclose(normal[valid], ch["contact_normal_force"][valid], rtol=1e-10)
    f2 = ch["contact_lateral_creep_force"]
    np.testing.assert_allclose(np.hypot(normal, f2)[valid], np.hypot(fy, fz)[valid], rtol=1e-10)
    assert np.all(np.abs(f2[valid]) <= 0.3 * ch["contact_normal_force"][valid] * (1 + 1e-9))  # mu N bounds it
    # contact points on the rails: y on the side of each wheel, z near the rail top
    pts = ch["contact_point"][valid]
    side = np.broadcast_to(np.array([1.0, -1.0])[:, None], valid.shape[2:])
    assert np.all(np.sign(pts[:, 1]) == np.broadcast_to(side, valid.shape)[valid])
    assert np.all(np.abs(pts[:, 2]) < 0.01)


class _Keep(NullLogger):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.rows = []

    def _emit_rows(self, time_ns, distance_mm, channels):
        super()._emit_rows(time_ns, distance_mm, channels)
        self.rows.append(time_ns)


def test_recorder_keeps_the_decimated_rows_of_every_launch(short_result):
    """Fed launch by launch, the recorder keeps exactly the log rows whose step is a multiple of the
    decimation, across launch boundaries (2 000 steps in launches of 500)."""
    from taichi_wr.viewer.run_log import RunRecorder

    sim, res = short_result
    rows_per_launch = sim.rows_per_launch
    keep = [_Keep(decimation=30, buffer_steps=7), _Keep(decimation=10)]
    rec = RunRecorder(keep, sim.model, sim.options.log_every)
    for i in range(0, res.log.shape[1], rows_per_launch):
        rec.on_launch(res.log[:, i:i + rows_per_launch], res.world)
    rec.close()
    n = res.log.shape[1]
    t = np.round(res.log[0, :, L.LOG_TIME] * 1e9).astype(np.int64)
    np.testing.assert_array_equal(np.concatenate(keep[0].rows), t[_kept_rows(n, 30)])
    np.testing.assert_array_equal(np.concatenate(keep[1].rows), t)
    assert rec.events == []
    with pytest.raises(ConfigError, match="multiple of"):
        RunRecorder([NullLogger(decimation=25)], sim.model, 10)


def test_a_derailment_is_a_text_entry_on_the_timeline(tmp_path):
    """The lateral kick of test_sim's derailment case: world 0 derails, world 1 runs on; the event
    is an ERROR text entry under world 0's root at the event's time and distance, world 1 has none."""
    import rerun as rr

    from sim_cases import lma, tangent_route
    from taichi_wr.sim.simulate import Simulation, SimulationOptions
    from taichi_wr.vehicle import VehicleParameters
    from taichi_wr.vehicle import dofs as D
    from taichi_wr.viewer import RerunLogger
    from taichi_wr.viewer.run_log import RunRecorder

    model = lma()
    sim = Simulation(model, VehicleParameters(), tangent_route(), speeds=100.0 / 3.6, n_worlds=2, distance=1.0, start=50.0,
                     options=SimulationOptions(steps_per_launch=200))
    q, qd = sim.initial_state()
    qd[0, D.wheelset_dof(0, D.WY)] = 2.0
    sim.reset(q, qd)
    path = tmp_path / "derail.rrd"
    with rr.RecordingStream("taichi_wr_test", recording_id="derail") as stream:
        stream.save(str(path))
        loggers = [RerunLogger(stream, root=r, decimation=10) for r in ("kicked", "calm")]
        rec = RunRecorder(loggers, model, sim.options.log_every)
        res = sim.run(on_launch=rec.on_launch)
        rec.close()
    event = res.events()[0]
    assert event["world"] == 0 and len(res.events()) == 1
    assert len(rec.events) == 1 and rec.events[0][0] == 0
    chunks = _chunks(path)
    ev = _table(chunks, "/kicked/events")  # no INFO entry at the end: the world stopped
    where = f"wheelset{event['wheelset']} {event['side']}: "
    assert ev.column("TextLog:text").to_pylist() == [[where + event["text"] + " (derailed); the world stopped"]]
    assert ev.column("TextLog:level").to_pylist() == [["ERROR"]]
    assert ev.column("sim_time").cast(pa.int64()).to_pylist() == [round(event["time_s"] * 1e9)]
    assert ev.column("distance_mm").to_pylist() == [round(event["distance_m"] * 1e3)]
    calm = _table(chunks, "/calm/events")  # the world that ran on: where it ended
    assert calm.column("TextLog:level").to_pylist() == [["INFO"]]
    assert calm.column("TextLog:text").to_pylist()[0][0].startswith("run ended at s = 51.00 m")
    # the kicked world's rows end at its stop
    q_rows = _table(chunks, "/kicked/wheelset1/left/Q")
    assert q_rows.column("sim_time").cast(pa.int64()).to_numpy().max() <= round(event["time_s"] * 1e9)


# --------------------------------------------------------------------------------------------------
# A static geometry study on the lateral-shift timeline


def test_geometry_command_records_the_poses_on_the_lateral_shift_timeline(tmp_path, capsys):
    rrd = tmp_path / "geo.rrd"
    code, stdout, err = _cli(["geometry", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr",
                              "--rail-cant", "file", "--n-points", "400", "--y", "-2:8:0.5", "--yaw", "0,10",
                              "--csv", tmp_path / "c.csv", "--rrd", rrd, "--quiet"], capsys)
    assert code == 0, err
    assert f"rerun: {rrd}" in stdout
    RrdReader(str(rrd)).store()
    assert len(RrdReader(str(rrd)).blueprints()) == 1
    chunks = _chunks(rrd)
    import csv

    with (tmp_path / "c.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    for root, yaw in (("yaw_0mrad", "0.000000"), ("yaw_10mrad", "10.000000")):
        tbl = _table(chunks, f"/{root}/left/contact1/position_on_wheel", index="lateral_shift_um")
        assert tbl.schema.field("lateral_shift_um").type == pa.int64()
        y_um = tbl.column("lateral_shift_um").to_numpy()
        np.testing.assert_array_equal(y_um, np.round(np.arange(-2.0, 8.01, 0.5) * 1e3).astype(np.int64))
        mine = [r for r in rows if r["yaw_mrad"] == yaw and r["side"] == "left" and r["contact"] == "0"]
        assert len(mine) == len(y_um)
        np.testing.assert_allclose(_scalars(tbl)[:, 0], [float(r["wheel_y_mm"]) for r in mine], atol=5e-6)
        for entity in ("roll", "delta_r", "profiles/left/wheel", "profiles/right/contacts", "distance/left/function"):
            assert len(_table(chunks, f"/{root}/{entity}", index="lateral_shift_um")) == len(y_um), entity
    # two-point contact on the left wheel at the larger shifts: its second slot appears there only
    two = _table(chunks, "/yaw_0mrad/left/contact2/position_on_wheel", index="lateral_shift_um")
    finite = np.isfinite(_scalars(two)[:, 0])
    assert finite.any() and not finite.all()
    assert two.column("lateral_shift_um").to_numpy()[finite].min() > 3000


def test_run_of_a_geometry_scene_writes_run_rrd(tmp_path, capsys):
    out = tmp_path / "out"
    code, _, err = _cli(["run", ROOT / "scenes" / "lma_fig9.toml", "--out", out, "--quiet",
                         "-o", "contact.n_points=400", "-o", 'poses.y_mm="0:2:1"'], capsys)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["files"]["rerun"] == str(out / "run.rrd")
    roots = {c.entity_path.split("/")[1] for c in _chunks(out / "run.rrd") if c.entity_path.startswith("/yaw_")}
    from taichi_wr.scene import load_scene
    from taichi_wr.study import parse_range
    from taichi_wr.viewer.geometry_log import yaw_root

    yaws = parse_range(load_scene(ROOT / "scenes" / "lma_fig9.toml").poses.yaw_mrad, "yaw") * 1e-3
    assert roots == {yaw_root(v) for v in yaws} and len(roots) == len(yaws) > 1
    assert yaw_root(0.0) == "yaw_0mrad" and yaw_root(0.017453) == "yaw_17.453mrad" and yaw_root(-0.003) == "yaw_-3mrad"
    code, _, err = _cli(["run", ROOT / "scenes" / "lma_fig9.toml", "--out", tmp_path / "off", "--quiet", "--no-rerun",
                         "-o", "contact.n_points=400", "-o", 'poses.y_mm="0:2:1"'], capsys)
    assert code == 0, err
    assert not (tmp_path / "off" / "run.rrd").exists()

"""Dynamics guards and determinism (issue 13).

* A NaN (or an exploding state) is caught within the launch it appears in: the world stops with
  Status.NON_FINITE, the event names the world, the wheelset, the time, the distance and the
  quantity; the CLI prints it as an error (exit 3) after writing everything up to the stop
  (timeseries.parquet with finite rows only, summary.json with the event).
* Two runs of the same scene give bitwise-identical time series on the CPU (the summary too,
  apart from its wall-clock timings).

A short run: 1 m of the R400 scene (on the tangent), 300 wheel points, the multi-point world only.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import sim_cases as sc
from taichi_wr.cli import main
from taichi_wr.sim import layout as L
from taichi_wr.types import Status
from taichi_wr.vehicle import dofs as D

pa = pytest.importorskip("pyarrow")
import pyarrow.parquet as pq  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "scenes" / "crh2_r400_v100.toml"
SHORT = ["-o", "simulation.distance_m=1.0", "-o", "simulation.compare_single_point=false", "-o", "contact.n_points=300",
         "-o", "simulation.steps_per_launch=100", "-o", "simulation.log_every=10", "-o", "output.plot=false"]
#: Wall-clock entries of summary.json: the only ones two identical runs may differ in.
TIMINGS = {"wall_time_s", "setup_time_s", "compile_time_s", "real_time_factor", "files"}


def _run(capsys, out: Path, *extra):
    code = main(["run", str(SCENE), *SHORT, *extra, "--out", str(out), "--quiet"])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _inject_nan_before_launch(monkeypatch, launch_no: int, dof: int, *, velocity: bool):
    """Make the ``launch_no``-th stepping launch start from a state with a NaN in q or qd[dof] of world 0."""

    def put_nan(sim):
        arr = sim.qd if velocity else sim.q
        values = arr.to_numpy()
        values[0, dof] = math.nan
        arr.from_numpy(values)

    sc.on_launch(monkeypatch, launch_no, put_nan)


def test_nan_mid_run_stops_names_it_and_saves_everything(tmp_path, capsys, monkeypatch):
    dof = D.wheelset_dof(1, D.WY)  # the second wheelset's lateral DOF
    _inject_nan_before_launch(monkeypatch, 3, dof, velocity=True)
    code, out, err = _run(capsys, tmp_path)
    assert code == 3, err
    lines = [ln for ln in err.splitlines() if "error" in ln]
    assert len(lines) == 1, err
    msg = lines[0]
    # world, method, wheelset, quantity, time, distance, where the results are
    assert msg.startswith("taichi-wr: error: world 0 (multi-point): non-finite state: wheelset1_") and "of wheelset 2" in msg
    dt, steps_before = 1e-4, 200  # two launches of 100 steps ran cleanly; the first step of the third is caught
    assert f"t = {(steps_before + 1) * dt:.4f} s" in msg, msg
    assert f"saved in {tmp_path}" in msg
    summary = json.loads((tmp_path / "summary.json").read_text())
    (event,) = summary["stopped"]
    assert event["world"] == 0 and event["wheelset"] == 2 and event["status"] == "non_finite"
    assert event["time_s"] == pytest.approx((steps_before + 1) * dt, abs=1e-12)
    assert event["dof"].startswith("wheelset1_")
    assert summary["steps"] == steps_before + 1  # stopped within the launch, at the step it appeared
    table = pq.read_table(tmp_path / "timeseries.parquet")
    t = table.column("time_s").to_numpy()
    assert len(t) == steps_before // 10  # every row up to the stop, none after
    for name in table.column_names:
        col = table.column(name).to_numpy()
        if col.dtype.kind == "f":
            assert np.all(np.isfinite(col)), name  # the non-finite step itself is not logged


def test_nan_in_a_pose_is_not_reported_as_derailment(tmp_path, capsys, monkeypatch):
    """A NaN displacement makes the contact search see no rail; the status must say non-finite."""
    dof = D.wheelset_dof(2, D.WY)
    _inject_nan_before_launch(monkeypatch, 1, dof, velocity=False)
    code, out, err = _run(capsys, tmp_path)
    assert code == 3, err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert not summary["derailed"]
    (event,) = summary["stopped"]
    assert event["wheelset"] == 3 and event["dof"].startswith("wheelset2_") and summary["steps"] == 1


def test_exploding_state_is_caught(tmp_path, capsys):
    """An absurd primary stiffness makes Zhai's explicit step unstable: caught before inf, named."""
    code, out, err = _run(capsys, tmp_path, "-o", "vehicle.overrides={kpz=1e13}")
    assert code == 3, err
    summary = json.loads((tmp_path / "summary.json").read_text())
    (event,) = summary["stopped"]
    assert event["status"] == "non_finite" and event["quantity"] != "unknown quantity"
    assert 0 < summary["steps"] < 3600
    table = pq.read_table(tmp_path / "timeseries.parquet")
    for name in table.column_names:
        col = table.column(name).to_numpy()
        if col.dtype.kind == "f":
            assert np.all(np.isfinite(col)), name


def test_world_record_layout_has_the_quantity_column():
    assert L.WORLD_EVENT_QUANTITY == L.WORLD_NCOL - 1 and int(Status.NON_FINITE) == 7
    from taichi_wr.sim.simulate import non_finite_quantity  # noqa: PLC0415

    assert non_finite_quantity(D.wheelset_dof(3, D.WYAW))["quantity"] == "wheelset3_yaw displacement"
    assert non_finite_quantity(D.N_DOF + 1)["quantity"] == "carbody_y velocity"
    assert non_finite_quantity(-1)["quantity"] == "unknown quantity"


def test_two_runs_are_bitwise_identical(tmp_path, capsys):
    """Determinism on the CPU: same scene, same outputs, bit for bit (timings aside)."""
    a, b = tmp_path / "a", tmp_path / "b"
    assert _run(capsys, a)[0] == 0
    assert _run(capsys, b)[0] == 0
    assert (a / "timeseries.parquet").read_bytes() == (b / "timeseries.parquet").read_bytes()
    ta, tb = pq.read_table(a / "timeseries.parquet"), pq.read_table(b / "timeseries.parquet")
    assert ta.column_names == tb.column_names and ta.num_rows > 0
    for name in ta.column_names:
        xa, xb = ta.column(name).to_numpy(), tb.column(name).to_numpy()
        assert xa.tobytes() == xb.tobytes(), name
    sa = json.loads((a / "summary.json").read_text())
    sb = json.loads((b / "summary.json").read_text())
    assert {k: v for k, v in sa.items() if k not in TIMINGS} == {k: v for k, v in sb.items() if k not in TIMINGS}

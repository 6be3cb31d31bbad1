"""Faults around the runs (issue 13; docs/failure_modes.md): what is kept when something outside the
model goes wrong.

* a guarded stop (exit 3): ``run.rrd`` is complete (its footer) and loads, holds the stop as a
  CRITICAL entry and no row after it, next to the time series up to the stop;
* a full disk (simulated: the fsync of the k-th file written raises ENOSPC after the file was cut
  short, as a delayed allocation would; or rerun's file writer stopping): one error line naming
  the file, exit 4, no partial file anywhere, the folder's earlier results unchanged; a sweep keeps
  its finished chunks and a re-run completes only the missing cases;
* Ctrl-C: ``taichi-wr run`` stops after the launch in progress, writes everything up to there
  and says where it stopped (exit 130); a sweep says how many cases are done, and a re-run finishes;
* a Dask worker process that dies while running a case (``os._exit`` in the worker, through a
  worker preload): the other cases of its chunk and of the sweep are kept, the case is reported
  and not recorded, and a second run runs only it.

Short runs: 1 m of the R400 scene with 300 wheel points; geometry sweeps over a few poses.
"""

from __future__ import annotations

import errno
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import sim_cases as sc
from taichi_wr import _writing
from taichi_wr.cli import main
from taichi_wr.sweep import read_results, run_sweep
from taichi_wr.vehicle import dofs as D

pa = pytest.importorskip("pyarrow")
import pyarrow.parquet as pq  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PROFILES = ROOT / "profiles"
SCENE = ROOT / "scenes" / "crh2_r400_v100.toml"
SHORT = ["-o", "simulation.distance_m=1.0", "-o", "simulation.compare_single_point=false", "-o", "contact.n_points=300",
         "-o", "simulation.steps_per_launch=100", "-o", "simulation.log_every=10", "-o", "output.plot=false"]
DT = 1e-4
_ORIGINAL_SYNC = _writing._sync


def _run(capsys, out: Path, *extra):
    code = main(["run", str(SCENE), *SHORT, *extra, "--out", str(out), "--quiet"])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _errors(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("taichi-wr: error")]


def _tmp_files(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.name.startswith(_writing.TMP_PREFIX)]


def _snapshot(folder: Path) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _full_disk_at(monkeypatch, k: int):
    """The k-th file written (1-based) finds the disk full: cut to half its size, then ENOSPC."""
    calls = {"n": 0}
    original = _writing._sync

    def sync(path):
        calls["n"] += 1
        if calls["n"] == k:
            size = os.path.getsize(path)
            os.truncate(path, size // 2)
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return original(path)

    monkeypatch.setattr(_writing, "_sync", sync)
    return calls


# --------------------------------------------------------------------------------------------------
# A guarded stop: the recording is finalised and loads


def test_guarded_stop_finalises_run_rrd_with_the_stop_and_the_rows_before_it(tmp_path, capsys, monkeypatch):
    pytest.importorskip("rerun")
    from rerun.chunk import RrdReader  # noqa: PLC0415

    def nan(sim):
        qd = sim.qd.to_numpy()
        qd[0, D.wheelset_dof(1, D.WY)] = math.nan
        sim.qd.from_numpy(qd)

    sc.on_launch(monkeypatch, 3, nan)
    code, _out, err = _run(capsys, tmp_path, "--decimation", "10")
    assert code == 3, err
    summary = json.loads((tmp_path / "summary.json").read_text())
    (event,) = summary["stopped"]
    rrd = tmp_path / "run.rrd"
    assert summary["files"]["rerun"] == str(rrd)
    assert rrd.is_file() and not (tmp_path / "run.rrd.partial").exists()
    RrdReader(str(rrd)).store()  # raises where the footer is missing (a file not finalised)
    chunks = list(RrdReader(str(rrd)).stream().to_chunks())

    def table(entity):
        batches = [c.to_record_batch() for c in chunks if c.entity_path == entity and not c.is_static]
        assert batches, entity
        return pa.concat_tables([pa.Table.from_batches([b]) for b in batches]).sort_by("sim_time")

    events = table("/multi_point/events")
    levels = [v[0] for v in events.column("TextLog:level").to_pylist()]
    texts = [v[0] for v in events.column("TextLog:text").to_pylist()]
    assert levels[-1] == "CRITICAL" and texts[-1].startswith(f"non-finite state: {event['quantity']} of wheelset 2 ("), texts
    assert events.column("sim_time").cast(pa.int64()).to_pylist()[-1] == round(event["time_s"] * 1e9)
    # every row of the time series up to the stop is in the recording (decimation 10 = every row), none after
    ts = pq.read_table(tmp_path / "timeseries.parquet")
    q = table("/multi_point/wheelset1/left/Q")
    t_rec = q.column("sim_time").cast(pa.int64()).to_numpy()
    t_ts = np.round(ts.column("time_s").to_numpy() * 1e9).astype(np.int64)
    assert len(t_ts) == 20 and np.array_equal(t_rec, t_ts)
    assert t_rec.max() < round(event["time_s"] * 1e9)


# --------------------------------------------------------------------------------------------------
# A full disk in `taichi-wr run`


def test_full_disk_keeps_the_folder_as_it_was(tmp_path, capsys, monkeypatch):
    """A first run, then a second one (another speed) into the same folder whose summary.json (the
    second file written) finds the disk full: exit 4, one error line naming summary.json, and the
    folder holds exactly the first run's files: no new time series beside the old summary, no
    partial file. The second run's complete recording is left as run.rrd.partial (said so)."""
    out = tmp_path / "out"
    code, _o, err = _run(capsys, out)
    assert code == 0, err
    before = _snapshot(out)
    assert {str(p) for p in before} == {"run.rrd", "summary.json", "timeseries.parquet"}
    calls = _full_disk_at(monkeypatch, 2)
    code, _o, err = _run(capsys, out, "-o", "simulation.speed_kmh=80")
    assert calls["n"] == 2
    assert code == 4, err
    (line,) = _errors(err)
    assert f"{out / 'summary.json'}: cannot write (No space left on device" in line, line
    assert "none of this run's results was written" in line and "run.rrd.partial" in line, line
    assert "internal error" not in err
    assert not _tmp_files(out)
    after = _snapshot(out)
    partial = after.pop(Path("run.rrd.partial"))
    assert after == before  # the first run's files, bit for bit
    assert len(partial) > 0
    assert json.loads((out / "summary.json").read_text())["speed_kmh"] == 100.0


def test_full_disk_for_the_recording_still_writes_the_results(tmp_path, capsys, monkeypatch):
    """rerun's file writer stops (its flush raises, as on a full disk): the incomplete .rrd is
    removed (it holds the space), the time series and summary are written, exit 4 names run.rrd."""
    rr = pytest.importorskip("rerun")

    def flush(self, *args, **kwargs):
        raise RuntimeError("File-writer thread shut down prematurely")

    monkeypatch.setattr(rr.RecordingStream, "flush", flush)
    code, _o, err = _run(capsys, tmp_path)
    assert code == 4, err
    (line,) = _errors(err)
    assert f"{tmp_path / 'run.rrd'}: cannot write (rerun's file writer stopped" in line, line
    assert not (tmp_path / "run.rrd").exists() and not (tmp_path / "run.rrd.partial").exists()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "rerun" not in summary["files"] and summary["output_errors"] == [line.removeprefix("taichi-wr: error: ")]
    assert pq.read_table(tmp_path / "timeseries.parquet").num_rows == summary["steps"] // 10 > 30  # the whole 1 m


def test_full_disk_in_a_geometry_run_leaves_no_partial_csv(tmp_path, capsys, monkeypatch):
    csv_path = tmp_path / "contacts.csv"
    _full_disk_at(monkeypatch, 1)
    code = main(["geometry", "--wheel", str(PROFILES / "MBench_S1002_v3.prw"), "--rail", str(PROFILES / "MBench_UIC60_v3.prr"),
                 "--rail-cant", "file", "--y", "0:2:1", "--n-points", "200", "--csv", str(csv_path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 4, err
    (line,) = _errors(err)
    assert line.startswith(f"taichi-wr: error: {csv_path}: cannot write (No space left on device"), line
    assert not csv_path.exists() and not _tmp_files(tmp_path)


def test_a_disk_full_before_the_start_is_said_before_anything_runs(tmp_path, capsys, monkeypatch):
    """Less than MIN_FREE_BYTES free in the output folder: run and sweep stop at once (exit 4),
    naming the folder; nothing is written (rerun may hang where its first write fails)."""
    monkeypatch.setattr(_writing, "MIN_FREE_BYTES", 1 << 62)  # more than any disk has free
    out = tmp_path / "out"
    code, _o, err = _run(capsys, out)
    assert code == 4, err
    (line,) = _errors(err)
    assert line.startswith(f"taichi-wr: error: {out}: cannot write (only ") and "nothing was run" in line, line
    assert not out.exists()
    scene = _geometry_scene(tmp_path)
    code = main(["sweep", str(scene), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 4 and f"{out}: cannot write (only " in err and not out.exists(), err


# --------------------------------------------------------------------------------------------------
# Ctrl-C in `taichi-wr run`


def test_ctrl_c_stops_after_the_launch_and_saves_the_run_up_to_there(tmp_path, capsys, monkeypatch):
    """SIGINT arrives during the third launch (100 steps each): the run ends after it, every output
    is written and valid up to t = 0.03 s, and the message says where it stopped (exit 130)."""
    handler = signal.getsignal(signal.SIGINT)
    sc.on_launch(monkeypatch, 3, lambda sim: os.kill(os.getpid(), signal.SIGINT))
    code, _o, err = _run(capsys, tmp_path)
    assert code == 130, err
    assert "internal error" not in err and not _errors(err)
    stops = [ln for ln in err.splitlines() if ln.startswith("taichi-wr: interrupted at")]
    assert len(stops) == 1, err
    assert stops[0].startswith(f"taichi-wr: interrupted at t = {300 * DT:.4f} s, s = ")
    assert stops[0].endswith(f" m after 300 steps; results up to then saved in {tmp_path}")
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["interrupted"]["steps"] == summary["steps"] == 300
    assert summary["interrupted"]["time_s"] == pytest.approx(300 * DT, abs=1e-12)
    assert f"s = {summary['interrupted']['distance_m']:.3f} m" in stops[0]
    assert summary["distance_m"] == pytest.approx(300 * DT * 100 / 3.6, rel=1e-3)  # 0.03 s at 100 km/h, not 1 m
    ts = pq.read_table(tmp_path / "timeseries.parquet")
    assert ts.num_rows == 30 and ts.column("time_s").to_numpy()[-1] == pytest.approx(300 * DT, abs=1e-12)
    rerun = pytest.importorskip("rerun")
    assert rerun and (tmp_path / "run.rrd").is_file() and not (tmp_path / "run.rrd.partial").exists()
    from rerun.chunk import RrdReader  # noqa: PLC0415

    RrdReader(str(tmp_path / "run.rrd")).store()
    assert signal.getsignal(signal.SIGINT) is handler  # put back


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    env["TAICHI_WR_CACHE"] = str(ROOT / ".ti_cache")  # the kernels the test session compiled
    return env


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_sigint_to_a_running_cli_saves_and_says_where(tmp_path, signum):
    """A real Ctrl-C (SIGINT to the process), or a scheduler's SIGTERM, once the progress bar moves:
    exit 130, the message says where it stopped, and the outputs written are valid and end there."""
    out = tmp_path / "out"
    long = [a if a != "simulation.distance_m=1.0" else "simulation.distance_m=200.0" for a in SHORT]
    proc = subprocess.Popen([sys.executable, "-m", "taichi_wr.cli", "run", str(SCENE), *long, "--no-rerun",
                             "--out", str(out)], env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err_chunks: list[bytes] = []
    moving = threading.Event()

    def read_err():
        import re  # noqa: PLC0415

        for chunk in iter(lambda: proc.stderr.read1(4096), b""):
            err_chunks.append(chunk)
            # tqdm: "name:   1%|   | 1.2/200 [...": a positive distance done means stepping has started
            if any(float(m) > 0 for m in re.findall(rb"\| *([0-9.]+)/200", b"".join(err_chunks))):
                moving.set()

    reader = threading.Thread(target=read_err, daemon=True)
    reader.start()
    try:
        assert moving.wait(600), b"".join(err_chunks).decode()[-2000:]
        proc.send_signal(signum)
        proc.wait(300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(10)
    proc.stderr.close()
    err = b"".join(err_chunks).decode()
    assert proc.returncode == 130, err[-2000:]
    (line,) = [ln for ln in err.replace("\r", "\n").splitlines() if ln.startswith("taichi-wr: interrupted at")]
    summary = json.loads((out / "summary.json").read_text())
    stop = summary["interrupted"]
    assert line.startswith(f"taichi-wr: interrupted at t = {stop['time_s']:.4f} s, s = {stop['distance_m']:.3f} m")
    assert line.endswith(f"saved in {out}")
    assert 0 < summary["distance_m"] < 200.0
    ts = pq.read_table(out / "timeseries.parquet")
    assert ts.column("time_s").to_numpy()[-1] == pytest.approx(stop["time_s"], abs=1e-9)
    assert summary["steps"] == stop["steps"] and ts.num_rows == stop["steps"] // 10
    assert not _tmp_files(out)


# --------------------------------------------------------------------------------------------------
# Sweeps: a full disk, Ctrl-C, a worker that dies

GEOMETRY = {
    "job": {"kind": "geometry", "name": "g"},
    "profiles": {"wheel": str(PROFILES / "LMA_reconstructed.txt"), "rail": str(PROFILES / "MBench_UIC60_v3.prr"),
                 "wheel_options": {"z_up": False}},
    "track": {"gauge_depth_mm": 16.0, "rail_cant": "file", "flange_back_mm": 1353.0, "r0_mm": 430.0},
    "contact": {"n_points": sc.N_POINTS},
    "conicity": {"y_max_mm": 6.0, "y_step_mm": 0.2},
    "poses": {"y_mm": "-2:4:0.5"},
    "sweep": {"parameters": {"poses.yaw_mrad": [0.0, 5.0, 10.0, 15.0]}},
}
YAWS = GEOMETRY["sweep"]["parameters"]["poses.yaw_mrad"]


def _geometry_scene(folder: Path) -> Path:
    from test_sweep import _toml  # noqa: PLC0415 - the tiny TOML writer of the sweep tests

    path = folder / "sweep.toml"
    path.write_text(_toml(GEOMETRY))
    return path


@pytest.fixture(scope="module")
def geometry_reference(tmp_path_factory):
    """The uninterrupted in-process geometry sweep (4 cases)."""
    folder = tmp_path_factory.mktemp("geo_ref")
    scene = _geometry_scene(folder)
    summary = run_sweep(scene, folder / "out", chunk_size=1, progress=False)
    assert summary["rows"] == 4 and summary["failed"] == 0
    return summary["table"]


def _same(a, b) -> bool:
    from test_sweep import _same_table  # noqa: PLC0415

    return _same_table(a, b)


def _chunk_files(out: Path) -> list[Path]:
    return sorted((out / "cases").glob("chunk-*.parquet"))


def test_full_disk_in_a_sweep_keeps_the_finished_chunks_and_a_rerun_completes(tmp_path, capsys, monkeypatch,
                                                                              geometry_reference):
    """Files written: manifest (1), then a chunk per case (2, 3, ...). The third file finds the disk
    full: exit 4 naming that chunk file; the one chunk before it is complete, nothing partial, the
    lock released; the same command again runs only the 3 missing cases and the dataset equals an
    uninterrupted sweep's. Then results.parquet alone finds the disk full: the chunks are all there."""
    scene = _geometry_scene(tmp_path)
    out = tmp_path / "out"
    argv = ["sweep", str(scene), "--out", str(out), "--chunk-size", "1", "--quiet"]  # one swept key: no heat map
    _full_disk_at(monkeypatch, 3)
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 4, err
    (line,) = _errors(err)
    (chunk,) = _chunk_files(out)
    assert "/cases/chunk-000001-" in line and ": cannot write (No space left on device" in line, line
    assert f"The 1 cases in {out / 'cases'} before it are complete" in line and "re-run the same command" in line
    assert not _tmp_files(out) and not (out / ".sweep.lock").exists()
    first = read_results(out)
    assert first.num_rows == 1 and _same(first, geometry_reference.slice(0, 1))
    monkeypatch.setattr(_writing, "_sync", _ORIGINAL_SYNC)  # space again
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "1 already done, 3 run" in captured.out
    assert _same(read_results(out), geometry_reference)
    assert _same(pq.read_table(out / "results.parquet"), geometry_reference)
    # results.parquet: the manifest is rewritten first (1), then results.parquet (2)
    (out / "results.parquet").unlink()
    _full_disk_at(monkeypatch, 2)
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 4, err
    (line,) = _errors(err)
    assert f"{out / 'results.parquet'}: cannot write" in line and "complete chunk files" in line, line
    assert not (out / "results.parquet").exists() and not _tmp_files(out)
    assert _same(read_results(out), geometry_reference)


def test_ctrl_c_in_a_sweep_says_how_many_cases_are_done(tmp_path, capsys, monkeypatch, geometry_reference):
    from taichi_wr.sweep import batch  # noqa: PLC0415

    scene = _geometry_scene(tmp_path)
    out = tmp_path / "out"
    original = batch.run_chunk
    calls = {"n": 0}

    def run_chunk(task):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return original(task)

    monkeypatch.setattr(batch, "run_chunk", run_chunk)
    argv = ["sweep", str(scene), "--out", str(out), "--chunk-size", "1", "--quiet"]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 130, err
    assert f"taichi-wr: interrupted: 2 of 4 cases are done in {out / 'cases'}" in err, err
    assert len(_chunk_files(out)) == 2 and not _tmp_files(out) and not (out / ".sweep.lock").exists()
    monkeypatch.setattr(batch, "run_chunk", original)
    assert main(argv) == 0
    assert "2 already done, 2 run" in capsys.readouterr().out
    assert _same(read_results(out), geometry_reference)


POISON_PRELOAD = '''
"""Dask worker preload (tests/test_reliability_faults.py): the worker process dies (os._exit) when it
runs a chunk holding the case with yaw {yaw} mrad."""
import os

from taichi_wr.sweep import batch

if not getattr(batch.run_chunk, "poisoned", False):  # the preload may run more than once per process
    original = batch.run_chunk

    def run_chunk(task):
        if any(c["params"].get("poses.yaw_mrad") == {yaw} for c in task["cases"]):
            os._exit(17)
        return original(task)

    run_chunk.poisoned = True
    batch.run_chunk = run_chunk
'''


def test_a_worker_that_dies_loses_only_its_case_and_a_rerun_runs_only_it(tmp_path, capsys, monkeypatch,
                                                                         geometry_reference):
    """2 worker processes, chunks of 2 cases; the worker running case 2 (yaw 10 mrad) dies, again
    and again. Dask gives up on its chunk after allowed-failures + 1 deaths (set to 0 here, to keep
    it short: the rule is the same for the default 3), the chunk is split, case 3 runs alone and is
    kept, case 2 kills its worker again and is reported, not recorded (exit 3). The same command
    then runs only case 2, and the dataset equals an uninterrupted sweep's."""
    pytest.importorskip("distributed")
    import dask  # noqa: PLC0415

    for key, value in _env().items():
        monkeypatch.setenv(key, value)  # the worker processes inherit it
    preload = tmp_path / "poison_preload.py"
    preload.write_text(POISON_PRELOAD.format(yaw=YAWS[2]))
    scene = _geometry_scene(tmp_path)
    out = tmp_path / "out"
    argv = ["sweep", str(scene), "--out", str(out), "--chunk-size", "2", "--quiet"]
    with dask.config.set({"distributed.worker.preload": [str(preload)], "distributed.scheduler.allowed-failures": 0}):
        code = main([*argv, "--workers", "2"])
    captured = capsys.readouterr()
    assert code == 3, captured.err[-3000:]
    warnings = [ln for ln in captured.err.splitlines() if ln.startswith("taichi-wr: warning")]
    assert any("chunk 000002-" in ln and "(cases 2..3) did not finish (KilledWorker" in ln and "one by one" in ln
               for ln in warnings), warnings
    assert any("case(s) 2 did not finish (KilledWorker" in ln and "re-run the same command" in ln for ln in warnings)
    (line,) = _errors(captured.err)
    assert f"1 of 4 cases did not finish (worker process died); the 3 finished ones are saved in {out}" in line, line
    assert "case 2 did not finish (KilledWorker" in captured.out
    got = read_results(out)
    assert got.column("case_index").to_pylist() == [0, 1, 3]
    ref_rows = geometry_reference.to_pylist()
    assert _same(got, pa.Table.from_pylist([ref_rows[i] for i in (0, 1, 3)], schema=geometry_reference.schema))
    assert not _tmp_files(out) and not (out / ".sweep.lock").exists()
    summary = run_sweep(scene, out, chunk_size=2, progress=False)  # no poison, in this process
    assert summary["done_before"] == 3 and summary["ran"] == 1 and summary["lost"] == []
    assert _same(summary["table"], geometry_reference)

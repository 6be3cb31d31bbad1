"""The sweep driver: cases -> chunks -> (in-process | Dask) -> one atomic Parquet file per chunk.

Output folder (``--out DIR``)::

    DIR/manifest.json          the scene (its hash), every case with its identity and parameters
    DIR/cases/chunk-*.parquet  one file per finished chunk, one row per case (the dataset)
    DIR/timeseries/case-*.parquet   per-case time series, when [sweep] timeseries = true
    DIR/results.parquet        all rows sorted by case_index, rewritten at the end of each run
    DIR/.sweep.lock            held while a sweep writes here (pid and host)

Each chunk file is written to a temporary name in the same folder and renamed into place, so a
reader (or a re-run) never sees half a chunk; a re-run reads the case ids of the chunk files that
exist and runs only the other cases. A driver killed at any moment loses only the chunks in flight.
Only the driver writes (workers return their rows), so a killed Dask worker loses nothing but its
chunk, which Dask runs again elsewhere.
"""

from __future__ import annotations

import collections
import contextlib
import hashlib
import json
import os
import socket
import sys
import time
from pathlib import Path

from taichi_wr.errors import ConfigError, OutputError, RunInterrupted
from taichi_wr.sweep.batch import DYNAMICS_METRICS, GEOMETRY_METRICS
from taichi_wr.sweep.cases import Case, batch_key, case_scene, expand_cases, scene_hash, split_chunks

__all__ = ["SweepLock", "local_cluster", "read_results", "run_sweep"]

MANIFEST_VERSION = 1
DEFAULT_CHUNK = {"dynamics": 32, "geometry": 64}


# -- lock ------------------------------------------------------------------------------------------

def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class SweepLock:
    """``DIR/.sweep.lock``, created exclusively; a lock left by a dead process on this host is taken over."""

    def __init__(self, folder: Path):
        self.path = Path(folder) / ".sweep.lock"
        self.held = False

    def acquire(self) -> None:
        me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()}
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    other = json.loads(self.path.read_text() or "{}")
                except (OSError, ValueError):
                    other = {}
                pid, host = other.get("pid"), other.get("host")
                if host == me["host"] and isinstance(pid, int) and not _pid_alive(pid):
                    with contextlib.suppress(FileNotFoundError):
                        self.path.unlink()  # stale: its sweep was killed
                    continue
                raise ConfigError(
                    f"{self.path.parent}: another sweep (pid {pid} on {host}) is writing to this folder; wait for it, "
                    f"or remove {self.path} if that process is gone") from None
            with os.fdopen(fd, "w") as fh:
                json.dump(me, fh)
            self.held = True
            return
        raise ConfigError(f"{self.path}: could not take the sweep lock")

    def release(self) -> None:
        if self.held:
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()
            self.held = False

    def __enter__(self):
        self.acquire()
        return self

    def __exit__(self, *exc):
        self.release()


# -- files -----------------------------------------------------------------------------------------

def _atomic_bytes(path: Path, data: bytes) -> None:
    from taichi_wr._writing import atomic_output  # noqa: PLC0415

    with atomic_output(path) as tmp:
        tmp.write_bytes(data)


def _atomic_table(table, path: Path) -> None:
    """A Parquet file written under a temporary name, fsynced and renamed (taichi_wr._writing): a
    full disk raises OutputError naming ``path`` and leaves no partial file."""
    import pyarrow.parquet as pq  # noqa: PLC0415

    from taichi_wr._writing import atomic_output  # noqa: PLC0415

    with atomic_output(path) as tmp:
        pq.write_table(table, str(tmp), compression="zstd")


def _param_types(cases: list[Case]) -> dict[str, str]:
    """Column type of each swept key: float (numbers), bool, or str (anything else, JSON for tables)."""
    values: dict[str, list] = {}
    for c in cases:
        for k, v in c.params.items():
            values.setdefault(k, []).append(v)
    out = {}
    for k, vs in values.items():
        if all(isinstance(v, bool) for v in vs):
            out[k] = "bool"
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vs):
            out[k] = "float"
        else:
            out[k] = "str"
    return out


_ARROW = {"float": "float64", "int": "int64", "bool": "bool_", "str": "string"}


def _schema(kind: str, ptypes: dict[str, str]):
    import pyarrow as pa  # noqa: PLC0415

    metrics = DYNAMICS_METRICS if kind == "dynamics" else GEOMETRY_METRICS
    fields = [pa.field("case_index", pa.int64()), pa.field("case_id", pa.string())]
    fields += [pa.field(k, getattr(pa, _ARROW[t])()) for k, t in ptypes.items()]
    fields += [pa.field("status", pa.string()), pa.field("error", pa.string())]
    fields += [pa.field(k, getattr(pa, _ARROW[t])()) for k, (t, _d) in metrics.items()]
    return pa.schema(fields)


def _param_value(value, kind: str):
    if value is None:
        return None
    if kind == "str" and not isinstance(value, str):
        return json.dumps(value, sort_keys=True)
    return value


def _rows_table(rows: list[dict], cases_by_id: dict[str, Case], schema, ptypes):
    import pyarrow as pa  # noqa: PLC0415

    cols = {name: [] for name in schema.names}
    for r in rows:
        params = cases_by_id[r["case_id"]].params
        for name in schema.names:
            if name in ptypes:
                cols[name].append(_param_value(params.get(name), ptypes[name]))
            else:
                cols[name].append(r.get(name))
    return pa.table(cols, schema=schema)


def read_results(folder, columns=None):
    """The sweep's rows (a pyarrow Table) from ``DIR/cases/``, sorted by case_index."""
    import pyarrow.dataset as ds  # noqa: PLC0415

    folder = Path(folder)
    cases = folder / "cases"
    if not cases.is_dir():
        raise ConfigError(f"{folder}: no sweep results here (expected {cases})")
    table = ds.dataset(cases, format="parquet").to_table(columns=columns)
    return table.sort_by("case_index") if "case_index" in table.column_names else table


def _done_ids(folder: Path) -> set[str]:
    import pyarrow.parquet as pq  # noqa: PLC0415

    done = set()
    for f in sorted((folder / "cases").glob("chunk-*.parquet")):
        try:
            done.update(pq.read_table(f, columns=["case_id"]).column("case_id").to_pylist())
        except Exception as exc:  # noqa: BLE001 - never happens with the atomic writes; say which file
            raise ConfigError(f"{f}: unreadable chunk file ({exc}); delete it and re-run to redo its cases") from None
    return done


# -- executors -------------------------------------------------------------------------------------

class _TaichiOnWorker:
    """Dask worker plugin: start Taichi once when the worker process starts (restarts included)."""

    def __init__(self, arch: str):
        self.arch = arch
        self.name = f"taichi-wr-{arch}"

    def setup(self, worker):
        from taichi_wr import _runtime  # noqa: PLC0415

        _runtime.init(self.arch)

    def teardown(self, worker):
        pass


@contextlib.contextmanager
def local_cluster(n_workers: int):
    """A local Dask cluster of ``n_workers`` processes (1 thread each) listening on 127.0.0.1 only.

    The dashboard is off; the scheduler's remaining HTTP server is moved from port 8787 on every interface to a
    random localhost port (apifacts.md: the default binds every interface)."""
    try:
        from distributed import LocalCluster  # noqa: PLC0415
    except ImportError:
        raise ConfigError("--workers/--scheduler: needs dask.distributed (pip install 'taichi_wr[sweep]')") from None
    if not (isinstance(n_workers, int) and n_workers >= 1):
        raise ConfigError(f"--workers: expected a positive number of worker processes, got {n_workers!r}")
    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                           worker_dashboard_address=None)
    try:
        yield cluster
    finally:
        cluster.close()


def _inline(tasks):
    from taichi_wr.sweep.batch import run_chunk  # noqa: PLC0415

    for task in tasks:
        yield task, run_chunk(task), None


def _split(task: dict) -> list[dict]:
    """The cases of a chunk that did not finish, each as a chunk of its own."""
    return [{**task, "chunk_id": _chunk_id_of([c]), "cases": [c], "split_from": task["chunk_id"]}
            for c in task["cases"]]


def _dask(tasks, address, arch):
    """Run the chunks on a Dask cluster; yield (task, result, None) per finished chunk and
    (task, None, exception) per chunk that did not finish.

    At most one chunk per worker thread is in flight, so a worker that dies (a crash, the nanny
    killing it over its memory limit) takes only the chunk it was running with it: Dask runs that
    chunk again on another worker until it has killed ``distributed.scheduler.allowed-failures``
    + 1 workers (default 3 + 1), then reports KilledWorker. Such a chunk (or one whose task raised,
    after Dask's one retry) is split into its cases, each run once more on its own, so that only
    the case that kills its worker is lost (yielded with its exception, not recorded: a re-run
    tries it again)."""
    try:
        from distributed import Client, as_completed  # noqa: PLC0415
    except ImportError:
        raise ConfigError("--workers/--scheduler: needs dask.distributed (pip install 'taichi_wr[sweep]')") from None
    from taichi_wr.sweep.batch import run_chunk  # noqa: PLC0415

    try:
        client = Client(address, timeout=30)
    except OSError as exc:
        raise ConfigError(f"--scheduler {address}: cannot connect ({exc})") from None
    try:
        try:
            client.register_plugin(_Plugin(arch))
        except Exception:  # noqa: BLE001 - a plugin is an optimisation; run_chunk starts Taichi itself
            pass
        queue = collections.deque(tasks)
        in_flight: dict = {}
        running = as_completed()

        def fill():
            slots = max(1, sum(client.nthreads().values()))
            while queue and len(in_flight) < slots:
                task = queue.popleft()
                fut = client.submit(run_chunk, task, key=f"taichi-wr-chunk-{task['chunk_id']}", pure=False,
                                    retries=1)
                in_flight[fut.key] = (task, fut)
                running.add(fut)

        fill()
        while in_flight:
            fut = next(running)
            task, _fut = in_flight.pop(fut.key)
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001 - infrastructure (KilledWorker...): not recorded, re-run retries
                fut.release()
                if len(task["cases"]) > 1:
                    queue.extendleft(reversed(_split(task)))
                    yield task, None, _Split(exc)
                else:
                    yield task, None, exc
            else:
                fut.release()
                yield task, result, None
            fill()
    finally:
        client.close()


class _Split(Exception):
    """A chunk that did not finish and was split into single cases (its exception is ``cause``)."""

    def __init__(self, cause: BaseException):
        super().__init__(str(cause))
        self.cause = cause


def _plugin_class():
    from distributed import WorkerPlugin  # noqa: PLC0415

    class Plugin(WorkerPlugin, _TaichiOnWorker):
        pass

    return Plugin


def _Plugin(arch):  # noqa: N802 - a factory named like the class it builds
    return _plugin_class()(arch)


# -- the sweep -------------------------------------------------------------------------------------

def _load(scene_path, overrides):
    from taichi_wr.scene import apply_overrides, load_scene, tomllib  # noqa: PLC0415

    path = Path(scene_path)
    load_scene(path, overrides)  # the file's own errors, strictly, first
    data = apply_overrides(tomllib.loads(path.read_text(encoding="utf-8")), overrides)
    return data, str(path.resolve())


def _chunk_id(chunk: list[Case]) -> str:
    return _chunk_id_of([{"index": c.index, "case_id": c.case_id} for c in chunk])


def _chunk_id_of(cases: list[dict]) -> str:
    h = hashlib.sha256(",".join(c["case_id"] for c in cases).encode()).hexdigest()[:12]
    return f"{cases[0]['index']:06d}-{h}"


def run_sweep(scene_path, out_dir, *, overrides=(), workers: int | None = None, scheduler: str | None = None,
              chunk_size: int | None = None, progress: bool = True, log=None) -> dict:
    """Run (or finish) the sweep of a scene file into ``out_dir``; return its summary dict.

    workers: start a local Dask cluster of that many processes (localhost only); scheduler: the
    address of an existing Dask scheduler (``tcp://HOST:PORT``); neither: in this process (the
    batched kernel uses every core). chunk_size: cases per batch (default [sweep] chunk_size, else
    32 dynamics / 64 geometry cases).
    """
    log = log or sys.stderr
    if workers is not None and scheduler:
        raise ConfigError("--workers and --scheduler: give one (a local cluster, or an existing one)")
    data, path = _load(scene_path, overrides)
    cases = expand_cases(data, path=path, where=f"{scene_path} [sweep]")
    base = case_scene(data, {}, path, str(scene_path))
    kind = base.job.kind
    if kind not in ("dynamics", "geometry"):
        raise ConfigError(f"{scene_path}: [job] kind = {kind!r}: sweeps run dynamics and geometry scenes")
    size = chunk_size or base_sweep_chunk(data) or DEFAULT_CHUNK[kind]
    if not (isinstance(size, int) and size >= 1):
        raise ConfigError(f"--chunk-size: expected a positive number of cases, got {size!r}")
    out = Path(out_dir)
    from taichi_wr._writing import check_free_space  # noqa: PLC0415

    check_free_space(out, out)  # a full disk: say so now, not after the first chunk
    (out / "cases").mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with SweepLock(out):
        digest = scene_hash(data)
        manifest_path = out / "manifest.json"
        if manifest_path.exists():
            old = json.loads(manifest_path.read_text())
            if old.get("scene_hash") != digest:
                raise ConfigError(f"{out}: holds the results of another scene or [sweep] ({old.get('scene')}, hash "
                                  f"{old.get('scene_hash')}; this one {digest}); use a new --out folder")
        manifest = {"version": MANIFEST_VERSION, "scene": path, "scene_hash": digest, "kind": kind,
                    "cases": [{"index": c.index, "case_id": c.case_id, "params": c.params} for c in cases]}
        _atomic_bytes(manifest_path, (json.dumps(manifest, indent=1, default=str) + "\n").encode())
        done = _done_ids(out)
        pending = [c for c in cases if c.case_id not in done]
        ptypes = _param_types(cases)
        schema = _schema(kind, ptypes)
        by_id = {c.case_id: c for c in cases}
        from taichi_wr.scene import scene_from_dict  # noqa: PLC0415

        sweep_cfg = scene_from_dict(data, where=str(scene_path), path=path).sweep  # case scenes drop [sweep]
        want_series = bool(sweep_cfg.timeseries) and kind == "dynamics"
        # Cases whose scene does not parse are recorded at once (one chunk of their own).
        broken = [c for c in pending if c.error]
        runnable = [c for c in pending if not c.error]
        keys = {c.case_id: batch_key(case_scene(data, c.params, path, str(scene_path))) for c in runnable}
        chunks = split_chunks(runnable, keys, size)
        stats = {"chunks_run": 0, "chunks_lost": 0, "chunks_split": 0, "compiles": 0, "workers": set()}
        bar = None
        if progress:
            from tqdm import tqdm  # noqa: PLC0415

            bar = tqdm(total=len(cases), initial=len(cases) - len(pending), unit="case", desc=base.job.name,
                       file=log, smoothing=0.1)

        written = {"chunks": 0, "cases": 0}

        def commit(chunk_id, case_ids, result):
            try:
                for case_id, cols in result.get("timeseries", {}).items():
                    from taichi_wr.sim.outputs import write_parquet_atomic  # noqa: PLC0415

                    c = by_id[case_id]
                    write_parquet_atomic(cols, out / "timeseries" / f"case-{c.index:06d}-{c.case_id}.parquet",
                                         {"case": {"index": c.index, "case_id": c.case_id, "params": c.params}})
                _atomic_table(_rows_table(result["rows"], by_id, schema, ptypes), out / "cases" / f"chunk-{chunk_id}.parquet")
            except OutputError as exc:
                done_now = len(cases) - len(pending) + written["cases"]
                raise OutputError(exc.path, f"{exc.reason}; the sweep stopped there. The {done_now} cases in "
                                  f"{out / 'cases'} before it are complete (its chunk was not written); free space "
                                  "and re-run the same command to finish", exc.errno) from None
            written["chunks"] += 1
            written["cases"] += len(case_ids)
            if bar is not None:
                bar.update(len(case_ids))

        if broken:
            commit(_chunk_id(broken), [c.case_id for c in broken], {"rows": [_broken_row(c, kind) for c in broken]})
        tasks = [{"chunk_id": _chunk_id(ch), "kind": kind, "arch": base.job.arch, "data": data, "path": path,
                  "timeseries": want_series,
                  "cases": [{"index": c.index, "case_id": c.case_id, "params": c.params} for c in ch]} for ch in chunks]
        lost: list[dict] = []
        cluster = local_cluster(workers) if workers is not None else contextlib.nullcontext()
        try:
            with cluster as cl:
                if workers is not None:
                    runs = _dask(tasks, cl.scheduler_address, base.job.arch)
                elif scheduler:
                    runs = _dask(tasks, scheduler, base.job.arch)
                else:
                    runs = _inline(tasks)
                with contextlib.closing(runs):
                    for task, result, exc in runs:
                        if isinstance(exc, _Split):
                            stats["chunks_split"] += 1
                            print(f"taichi-wr: warning: chunk {task['chunk_id']} (cases "
                                  f"{_case_range(task)}) did not finish ({_exc_text(exc.cause)}); running its "
                                  f"{len(task['cases'])} cases one by one", file=log)
                            continue
                        if exc is not None:
                            stats["chunks_lost"] += 1
                            for c in task["cases"]:
                                lost.append({"case_index": c["index"], "case_id": c["case_id"], "params": c["params"],
                                             "error": _exc_text(exc)})
                            print(f"taichi-wr: warning: case(s) {_case_range(task)} did not finish ({_exc_text(exc)}); "
                                  "not recorded: re-run the same command to retry", file=log)
                            continue
                        commit(task["chunk_id"], [c["case_id"] for c in task["cases"]], result)
                        stats["chunks_run"] += 1
                        stats["compiles"] = max(stats["compiles"], result["compiles"])
                        stats["workers"].add(result["pid"])
        except KeyboardInterrupt:
            done_now = len(cases) - len(pending) + written["cases"]
            raise RunInterrupted(f"{done_now} of {len(cases)} cases are done in {out / 'cases'} (each finished chunk "
                                 "is complete; the chunks in flight were not written); re-run the same command to "
                                 "finish") from None
        finally:
            if bar is not None:
                bar.close()
        table = read_results(out)
        try:
            _atomic_table(table, out / "results.parquet")
        except OutputError as exc:
            raise OutputError(exc.path, f"{exc.reason}; every case is in the complete chunk files of {out / 'cases'} "
                              "(taichi_wr.sweep.read_results); free space and re-run the same command to write it",
                              exc.errno) from None
    wall = time.perf_counter() - t0
    ran = written["cases"]
    statuses = table.column("status").to_pylist() if table.num_rows else []
    summary = {
        "name": base.job.name, "kind": kind, "cases": len(cases), "done_before": len(cases) - len(pending),
        "ran": ran, "rows": table.num_rows, "failed": statuses.count("failed"),
        "chunks_run": stats["chunks_run"], "chunks_lost": stats["chunks_lost"], "chunks_split": stats["chunks_split"],
        "lost": lost, "chunk_size": size,
        "wall_time_s": wall, "cases_per_s": ran / wall if wall > 0 and ran else None,
        "compiled_kernels_per_process": stats["compiles"], "processes": len(stats["workers"]),
        "worker_pids": sorted(stats["workers"]),
        "params": list(ptypes), "out": str(out), "table": table,
        "files": {"results": str(out / "results.parquet"), "dataset": str(out / "cases"),
                  "manifest": str(manifest_path)},
    }
    return summary


def _case_range(task: dict) -> str:
    idx = [c["index"] for c in task["cases"]]
    return str(idx[0]) if len(idx) == 1 else f"{idx[0]}..{idx[-1]}"


def _exc_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"


def base_sweep_chunk(data: dict) -> int:
    sweep = data.get("sweep", {})
    return int(sweep.get("chunk_size", 0) or 0) if isinstance(sweep, dict) else 0


def _broken_row(case: Case, kind: str) -> dict:
    metrics = DYNAMICS_METRICS if kind == "dynamics" else GEOMETRY_METRICS
    return {"case_index": case.index, "case_id": case.case_id, "status": "failed", "error": case.error,
            **{k: v for k, (_t, v) in metrics.items()}}

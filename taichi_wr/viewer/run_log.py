"""From the time loop to the timeline logger: the channels of a log block, the static scene, events.

``taichi-wr run`` of a dynamics scene records every world of the launch into ONE recording, each
under its own root (``multi_point/...``, ``single_point/...``; :data:`ROOTS`): the paper's
comparison is between those two worlds, and one file on one time cursor lets a reviewer scrub both
at once (the default blueprint's *comparison* tab puts them side by side).

The simulation hands :meth:`RunRecorder.on_launch` the log block that every launch already copies
to the host (``Simulation.launch``: (W, rows, LOG_NCOL), layout :mod:`taichi_wr.sim.layout`) and
the world record it already read; nothing here touches the device. Log row j of a world (counted
over the run) is the state after step ``(j + 1) * log_every``; the recorder keeps the rows whose
step is a multiple of the decimation (so the decimation must be a multiple of ``log_every``),
turns only those into channels (:func:`channels_from_log`) and hands them to that world's logger.

No rerun import here: the loggers are given (a :class:`RerunLogger` or a :class:`NullLogger`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from taichi_wr.errors import ConfigError
from taichi_wr.sim import layout as L
from taichi_wr.types import MAX_CONTACTS, Status
from taichi_wr.viewer.base import (
    DEFAULT_BUFFER_STEPS,
    DEFAULT_DECIMATION,
    N_BODIES,
    N_SIDES,
    N_WHEELSETS,
    ViewerGeometry,
)

#: Root of each method's tree in a run's recording (key: single_point flag of the world).
ROOTS = {False: "multi_point", True: "single_point"}
#: Route drawn beyond the run at each end [m] (the car is 25 m long).
ROUTE_MARGIN_M = 20.0
#: Spacing of the drawn centre line and rails [m].
ROUTE_STEP_M = 0.5
#: Points per drawn profile outline (subsampled from the model's tables).
PROFILE_POINTS = 300
_SIGN = np.array([1.0, -1.0])  # side sign: left +y, right -y


def channels_from_log(rows: np.ndarray, model) -> tuple[np.ndarray, np.ndarray, dict]:
    """(time_s (R,), distance_m (R,), channels) of R log rows of one world (R, LOG_NCOL).

    The viewer's channel contract (:mod:`taichi_wr.viewer.base`) from the time loop's log:
    ``contact_valid`` (slot c < the wheel's contact count, as ``sim.outputs``), normal force,
    positions on the wheel and rail profiles in the files' coordinates (the same mapping as
    ``timeseries.parquet``), ``contact_force`` = (0, F_y, F_z) (the log carries no F_x),
    ``contact_lateral_creep_force`` F2 = cos(d) F_y + sin(d) F_z (the force on the wheel projected
    on t2 = (0, cos d, sin d) of the contact frame, ``mechanics.contact_frame_ti``, forward running;
    the log has no F1), ``contact_point`` (x = -(y - y_wheelset) sin(yaw) on the yawed axle, y =
    side sign * rail q, z = rail z: the rigid track's rail frame is the track frame), wheel Y and Q,
    wheelset and body displacements.
    """
    rows = np.asarray(rows, dtype=np.float64)
    n = rows.shape[0]
    wq = rows[:, L.LOG_WHEELSET:L.LOG_WHEELSET + N_WHEELSETS * L.LOGWS_NCOL].reshape(n, N_WHEELSETS, L.LOGWS_NCOL)
    body = rows[:, L.LOG_BODY:L.LOG_BODY + N_BODIES * L.N_LOG_BODY_DOF].reshape(n, N_BODIES, L.N_LOG_BODY_DOF)
    wheel = rows[:, L.LOG_WHEEL:L.LOG_WHEEL + 2 * N_WHEELSETS * L.LOGW_NCOL].reshape(n, N_WHEELSETS, N_SIDES, L.LOGW_NCOL)
    cont = rows[:, L.LOG_CONTACT:L.LOG_NCOL].reshape(n, N_WHEELSETS, N_SIDES, MAX_CONTACTS, L.LOGC_NCOL)
    count = wheel[..., L.LOGW_NCONT]
    valid = np.arange(MAX_CONTACTS) < count[..., None]
    normal = np.where(valid, cont[..., L.LOGC_NORMAL_FORCE], 0.0)
    fy = np.where(valid, cont[..., L.LOGC_FORCE_Y], 0.0)
    fz = np.where(valid, cont[..., L.LOGC_FORCE_Z], 0.0)
    angle = np.where(valid, cont[..., L.LOGC_ANGLE], 0.0)
    q = cont[..., L.LOGC_RAIL_Q]
    rail_z = cont[..., L.LOGC_RAIL_Z]
    wheel_mm = np.zeros_like(q)
    rail_mm = np.zeros_like(q)
    for k in range(N_SIDES):
        on = valid[:, :, k]
        wheel_mm[:, :, k] = np.where(on, model.wheel_lateral_mm(k, cont[:, :, k, :, L.LOGC_WHEEL_U]), 0.0)
        rail_mm[:, :, k] = np.where(on, model.rail_lateral_mm(k, q[:, :, k], rail_z[:, :, k]), 0.0)
    y = np.where(valid, _SIGN[:, None] * q, 0.0)
    x = -(y - wq[:, :, None, None, 1]) * np.sin(wq[:, :, None, None, 4])
    point = np.stack([np.where(valid, x, 0.0), y, np.where(valid, rail_z, 0.0)], axis=-1)
    channels = {
        "contact_valid": valid,
        "contact_normal_force": normal,
        "contact_lateral_creep_force": np.cos(angle) * fy + np.sin(angle) * fz,
        "contact_force": np.stack([np.zeros_like(fy), fy, fz], axis=-1),
        "contact_point": point,
        "contact_wheel_y_mm": wheel_mm,
        "contact_rail_y_mm": rail_mm,
        "wheel_Y": wheel[..., L.LOGW_Y],
        "wheel_Q": wheel[..., L.LOGW_Q],
        "wheelset_q": wq,
        "body_q": body,
        # issue 8 (flexible track): add the rail state channels here, from the launch's log block.
    }
    return rows[:, L.LOG_TIME], rows[:, L.LOG_DISTANCE], channels


def viewer_geometry(vp_row: np.ndarray, model) -> ViewerGeometry:
    """Sizes of the 3-D scene from one packed vehicle (``pack_vehicle`` row) and the contact model."""
    from taichi_wr.vehicle import dofs as D  # noqa: PLC0415
    from taichi_wr.vehicle import params as VP  # noqa: PLC0415

    lc, lw = float(vp_row[VP.P_LC]), float(vp_row[VP.P_LW])
    lay = model.layout
    return ViewerGeometry(
        body_offsets=D.body_station_offsets(lc, lw),
        wheel_radius=float(lay.r0_mean),
        wheel_lateral=float(lay.tape_line_y),
        rail_half_distance=float(lay.tape_line_y),
        carbody_height=float(vp_row[VP.P_HC]),
        bogie_height=float(vp_row[VP.P_HB]),
    )


def profile_outlines(model) -> tuple[np.ndarray, np.ndarray]:
    """(rail (2, n, 2), wheel (2, n, 2)): each side's placed rail head and the centred wheel as
    (y, z) in the track frame [m] (wheel z = r0 - R: the wheelset centre at the nominal height r0)."""
    from taichi_wr.layout import GRID_DQ, GRID_N, GRID_Q0, RAIL_Z, WHEEL_ETA, WHEEL_R  # noqa: PLC0415

    rails, wheels = [], []
    r0 = float(model.layout.r0_mean)
    for k in range(N_SIDES):
        q0, dq, nt = model.rail_grid[0, k, GRID_Q0], model.rail_grid[0, k, GRID_DQ], int(model.rail_grid[0, k, GRID_N])
        j = np.unique(np.linspace(0, nt - 1, PROFILE_POINTS).round().astype(np.int64))
        rails.append(np.c_[_SIGN[k] * (q0 + dq * j), model.rail[0, k, j, RAIL_Z]])
        w = model.wheel[0, k]
        i = np.unique(np.linspace(0, w.shape[0] - 1, PROFILE_POINTS).round().astype(np.int64))
        wheels.append(np.c_[w[i, WHEEL_ETA], r0 - w[i, WHEEL_R]])
    return np.stack(rails), np.stack(wheels)


def static_scene(route, start_m: float, end_m: float, model) -> dict:
    """Keyword arguments of :meth:`TimelineLogger.log_static` for a run from start_m to end_m."""
    s = np.arange(max(start_m - ROUTE_MARGIN_M, 0.0), end_m + ROUTE_MARGIN_M + ROUTE_STEP_M, ROUTE_STEP_M)
    x, y = route.position(s)
    rails, wheels = profile_outlines(model)
    return {"route_s": s, "route_xy": np.c_[x, y], "route_heading": route.heading(s), "route_cant": route.cant_angle(s),
            "rail_profiles": rails, "wheel_profiles": wheels}


def event_text(world_row: np.ndarray) -> tuple[str, str]:
    """(text, level) of the event that stopped a world (its world record row)."""
    st = Status(int(world_row[L.WORLD_STATUS]))
    ws = int(world_row[L.WORLD_EVENT_WHEELSET])
    side = int(world_row[L.WORLD_EVENT_SIDE])
    where = f"wheelset{ws + 1} {L.SIDE_LABELS[side]}: " if ws >= 0 and side >= 0 else ""
    if st == Status.NON_FINITE:  # name the quantity, as the CLI's error line does
        from taichi_wr.sim.simulate import non_finite_quantity  # noqa: PLC0415 - only on this path

        q = non_finite_quantity(int(world_row[L.WORLD_EVENT_QUANTITY]))
        if ws < 0 and q["body"].startswith("wheelset"):
            ws = int(q["body"][len("wheelset"):])
        body = f"wheelset {ws + 1}" if ws >= 0 else q["body"]  # 1-based, as the entity paths
        return f"{st.text}: {q['quantity']} of {body} ({st.label}); the world stopped", "CRITICAL"
    return f"{where}{st.text} ({st.label}); the world stopped", "ERROR"


class RunRecorder:
    """Feeds one logger per world from the blocks of a :class:`Simulation` run.

    Args:
        loggers: one :class:`TimelineLogger` per world (index w of the launch).
        model: the contact model (profile coordinates of the contact positions).
        log_every: the run's ``SimulationOptions.log_every`` (steps per log row).

    Use ``simulation.run(on_launch=recorder.on_launch)``, then :meth:`close`.
    """

    def __init__(self, loggers, model, log_every: int):
        self.loggers = list(loggers)
        self.model = model
        self.log_every = int(log_every)
        for lg in self.loggers:
            if lg.decimation % self.log_every:
                raise ConfigError(f"[viewer] decimation = {lg.decimation}: must be a multiple of "
                                  f"[simulation] log_every = {self.log_every} (the run logs every {self.log_every}th step)")
        self.rows_seen = np.zeros(len(self.loggers), dtype=np.int64)
        self.stopped = np.zeros(len(self.loggers), dtype=bool)
        self.events: list[tuple[int, str, str]] = []
        self.last_world = None

    def on_launch(self, log: np.ndarray, world: np.ndarray) -> None:
        """One launch: log (W, rows, LOG_NCOL) as copied out, world (W, WORLD_NCOL) as read back."""
        rows = log.shape[1]
        for w, lg in enumerate(self.loggers):
            if not self.stopped[w]:
                steps = (self.rows_seen[w] + 1 + np.arange(rows, dtype=np.int64)) * self.log_every
                keep = np.flatnonzero((steps % lg.decimation == 0) & np.isfinite(log[w, :, L.LOG_TIME]))
                if keep.size:
                    t, d, ch = channels_from_log(log[w, keep], self.model)
                    lg.log_steps(t, d, ch, step=steps[keep])
                status = int(world[w, L.WORLD_STATUS])
                if status != int(Status.OK):
                    text, level = event_text(world[w])
                    lg.log_event(float(world[w, L.WORLD_EVENT_TIME]), float(world[w, L.WORLD_EVENT_DISTANCE]), text, level)
                    self.events.append((w, text, level))
                    self.stopped[w] = True
            self.rows_seen[w] += rows
        self.last_world = world

    def close(self) -> None:
        """An INFO entry where each world that did not stop ended, then close the loggers."""
        for w, lg in enumerate(self.loggers):
            if self.last_world is not None and not self.stopped[w]:
                row = self.last_world[w]
                lg.log_event(float(row[L.WORLD_TIME]), float(row[L.WORLD_DISTANCE]),
                             f"run ended at s = {row[L.WORLD_DISTANCE]:.2f} m after {int(row[L.WORLD_STEPS])} steps", "INFO")
            lg.close()


# --------------------------------------------------------------------------------------------------
# Where a run's recording goes, and the session that writes it (rerun imported on use)

#: File name of a run's recording in its output folder.
RRD_NAME = "run.rrd"


@dataclass(frozen=True)
class RecordingOptions:
    """Where a run's recording goes (the CLI's ``--no-rerun``, ``--spawn``, ``--connect``, ``--decimation``).

    Attributes:
        path: the .rrd to write (``DIR/run.rrd`` by default), or None for no file.
        spawn: start a viewer and stream to it. connect: gRPC URL of a running viewer.
        decimation: log every k-th step (dynamics). buffer_steps: rows per batch sent.
    """

    path: Path | None = None
    spawn: bool = False
    connect: str | None = None
    decimation: int = DEFAULT_DECIMATION
    buffer_steps: int = DEFAULT_BUFFER_STEPS

    def __post_init__(self):
        if self.connect and not str(self.connect).startswith(("rerun://", "rerun+http://", "rerun+https://")):
            raise ConfigError(f"--connect {self.connect!r}: expected a rerun gRPC URL such as "
                              "rerun+http://127.0.0.1:9876/proxy")
        if self.path is not None and Path(self.path).suffix != ".rrd":
            raise ConfigError(f"{self.path}: expected a file name ending in .rrd")

    @property
    def enabled(self) -> bool:
        return self.path is not None or self.spawn or bool(self.connect)


def recording_options(scene, out_dir, *, rerun: bool | None = None, spawn: bool = False, connect: str | None = None,
                      decimation: int | None = None) -> RecordingOptions:
    """The recording of a ``taichi-wr run``: ``out_dir/run.rrd`` unless ``rerun`` (``--no-rerun``:
    False; None: the scene's ``[viewer] rerun``) says no; a viewer where asked."""
    if rerun is False and (spawn or connect):
        raise ConfigError("--no-rerun: cannot be combined with --spawn or --connect")
    v = scene.viewer
    write = v.rerun if rerun is None else bool(rerun)
    k = v.decimation if decimation is None else decimation
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise ConfigError(f"--decimation {k!r}: expected an integer >= 1 (steps)")
    every = scene.simulation.log_every
    if scene.job.kind == "dynamics" and k % every:
        raise ConfigError(f"[viewer] decimation = {k}: must be a multiple of [simulation] log_every = {every} "
                          f"(the run logs every {every}th step)")
    return RecordingOptions(path=Path(out_dir) / RRD_NAME if write and out_dir is not None else None,
                            spawn=bool(spawn), connect=connect or None, decimation=k, buffer_steps=v.buffer_steps)


class RecordingFile:
    """A rerun stream for :class:`RecordingOptions`; the .rrd is written as ``NAME.partial`` and
    renamed when the run ends well, so a ``run.rrd`` is always complete (a crashed run leaves its
    ``.partial``, which rerun still opens up to the last flushed batch)."""

    def __init__(self, options: RecordingOptions, *, blueprint, recording_id: str, application_id: str = "taichi_wr"):
        from taichi_wr.viewer.rerun_logger import open_recording  # noqa: PLC0415 - rerun on use

        self.options = options
        self.path = Path(options.path) if options.path is not None else None
        self.partial = None
        self.failed: BaseException | None = None  # what stopped rerun's writer, where something did
        if self.path is not None:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise ConfigError(f"{self.path.parent}: cannot write ({exc.strerror or exc})") from None
            self.partial = self.path.with_name(self.path.name + ".partial")
            from taichi_wr._writing import check_free_space  # noqa: PLC0415

            check_free_space(self.path.parent, self.path)  # rerun may hang where its first write fails
        self.rec = open_recording(self.partial, spawn=options.spawn, connect=options.connect,
                                  application_id=application_id, recording_id=recording_id, blueprint=blueprint)

    def finish(self, ok: bool = True, *, commit: bool = True) -> Path | None:
        """End the stream (writes the footer). Where ``ok``: rename the file into place and return
        its path (``commit``), or return the complete ``.partial`` for the caller to rename together
        with its other outputs (:class:`taichi_wr._writing.OutputSet`). None where not ``ok`` (a
        crashed run): its ``.partial`` stays, readable up to the last batch sent.

        Raises :class:`~taichi_wr.errors.OutputError` naming the .rrd where its file could not be
        written completely (a full disk: rerun's file writer stops; or the footer is missing). The
        incomplete ``.partial`` is then removed: it would hold the space the run's results need."""
        error = self.failed
        try:
            self.rec.flush()
        except RuntimeError as exc:  # rerun's file writer stopped ("File-writer thread shut down prematurely")
            error = exc
        try:
            self.rec.disconnect()
        except RuntimeError as exc:
            error = error or exc
        if self.partial is None or not ok:  # not ok: a crashed run's .partial stays, readable up to its last batch
            return None
        if error is None:
            error = _missing_footer(self.partial)
        if error is not None:
            from taichi_wr._writing import free_space_note  # noqa: PLC0415
            from taichi_wr.errors import OutputError  # noqa: PLC0415

            if self.partial.exists():
                self.partial.unlink()
            raise OutputError(self.path, f"rerun's file writer stopped: {error}{free_space_note(self.path)}; the "
                              "incomplete recording was removed (a full disk? rerun's log line above says why)") from None
        if commit:
            os.replace(self.partial, self.path)
            return self.path
        return self.partial


def _missing_footer(path: Path):
    """None where the .rrd ends with its footer (written when the stream ends), else the reason."""
    import warnings  # noqa: PLC0415

    from rerun.chunk import RrdReader  # noqa: PLC0415 - rerun is imported already (the stream)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the no-footer RerunWarning: reported as the error below
            RrdReader(str(path)).store()
    except RuntimeError as exc:
        return RuntimeError(f"the recording has no footer ({str(exc).splitlines()[0]})")
    return None


class RunSession:
    """The recording of a dynamics run: one stream, one :class:`RerunLogger` per world under its
    method's root (:data:`ROOTS`), the static scene, and :meth:`on_launch` for ``Simulation.run``."""

    def __init__(self, options: RecordingOptions, simulation, methods, *, recording_id: str):
        from taichi_wr.viewer.blueprint import default_blueprint  # noqa: PLC0415
        from taichi_wr.viewer.rerun_logger import RerunLogger  # noqa: PLC0415

        roots = [ROOTS[bool(m)] for m in methods]
        self.roots = roots
        self.file = RecordingFile(options, blueprint=default_blueprint(roots), recording_id=recording_id)
        geometry = viewer_geometry(simulation.vp[0], simulation.model)
        self.loggers = [RerunLogger(self.file.rec, decimation=options.decimation, buffer_steps=options.buffer_steps,
                                    geometry=geometry, root=root) for root in roots]
        self.recorder = RunRecorder(self.loggers, simulation.model, simulation.options.log_every)
        scene = static_scene(simulation.route, simulation.start, simulation.start + simulation.distance,
                             simulation.model)
        for lg, single in zip(self.loggers, methods):
            lg.log_static(**scene)
            method = "single-point" if single else "multi-point"
            lg.log_event(0.0, simulation.start, f"{method} method: {simulation.speeds[0] * 3.6:g} km/h from s = "
                         f"{simulation.start:.2f} m for {simulation.distance:g} m, dt = {simulation.options.dt:g} s, "
                         f"logged every {options.decimation} steps", "INFO")

    def on_launch(self, log, world) -> None:
        self.recorder.on_launch(log, world)

    def finish(self, ok: bool = True, *, commit: bool = True) -> Path | None:
        """Close the loggers and end the stream (:meth:`RecordingFile.finish`)."""
        try:
            self.recorder.close()
        except RuntimeError as exc:  # the loggers' last flush: rerun's file writer stopped (a full disk)
            self.file.failed = exc
        return self.file.finish(ok, commit=commit)

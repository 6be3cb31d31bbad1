"""The logger interface, the null logger and the channel contract (no rerun import).

A run hands the logger blocks of K consecutive time steps that it has already copied to the host
(one block per kernel launch of the fused time loop): :meth:`TimelineLogger.log_steps` takes the
times, the track distances and a dictionary of channel arrays whose first axis is the step. The
logger keeps every ``decimation``-th step (counted over the whole run, from step 0), buffers the
kept rows and emits them ``buffer_steps`` rows at a time. Logging never touches the device: the
arrays are NumPy arrays the run already has, and the only work per block is slicing them.

One logger records one car (4 wheelsets, 2 bogies, 1 carbody). For a fleet, pass the channels of
one world (``block[:, w]``: a view, no copy).

Channel contract
----------------

Shapes: K steps in the block; wheelset axis 4 (0 = leading .. 3 = trailing, ``vehicle.dofs``);
side axis 2 (0 = left, 1 = right, ``docs/conventions.md``); C = ``types.MAX_CONTACTS`` = 4 slots
per wheel. Every channel is optional; a block may carry any subset, and an unknown name or a
wrong shape raises :class:`taichi_wr.errors.ConfigError`. Float channels are converted to
float64; ``contact_valid`` to bool.

==========================  ===================  ======  ==============================================
name                        shape                unit    meaning (source in the run)
==========================  ===================  ======  ==============================================
``contact_valid``           (K, 4, 2, C) bool    -       slot holds a contact (``Contacts.valid``);
                                                         required with any ``contact_*`` channel
``contact_normal_force``    (K, 4, 2, C)         N       normal force N (column ``C_NORMAL_FORCE``)
``contact_creep_force``     (K, 4, 2, C, 2)      N       creep forces F1, F2 on the wheel, contact axes
                                                         t1 (rolling), t2 (``C_CREEP_FORCE_1/2``)
``contact_lateral_creep_force``
                            (K, 4, 2, C)         N       lateral creep force F2 alone (t2): for a run
                                                         whose log has no F1 (the time loop's log,
                                                         ``run_log.channels_from_log``)
``contact_force``           (K, 4, 2, C, 3)      N       contact force on the wheel, track axes
                                                         (``C_FORCE_X/Y/Z``): the 3-D force arrows
``contact_point``           (K, 4, 2, C, 3)      m       contact point: x relative to the wheelset
                                                         centre, y and z in the track frame
                                                         (``C_X, C_Y, C_Z``)
``contact_wheel_y_mm``      (K, 4, 2, C)         mm      lateral position on the wheel profile, file
                                                         coordinate (``wheel_y_mm`` of conventions.md)
``contact_rail_y_mm``       (K, 4, 2, C)         mm      lateral position on the rail profile
                                                         (``rail_y_mm``)
``wheel_Y``                 (K, 4, 2)            N       lateral force of the rail on the wheel, track
                                                         y, left + (``Contacts.wheel[..., W_FY]``)
``wheel_Q``                 (K, 4, 2)            N       vertical wheel load, up + (``W_FZ``)
``wheelset_q``              (K, 4, 5)            m, rad  wheelset x, y, z, roll, yaw (``q[:, 18:38]``
                                                         reshaped; ``dofs.WX..WYAW``)
``body_q``                  (K, 3, 6)            m, rad  carbody, bogie 0 (front), bogie 1 (rear): x, y,
                                                         z, roll, pitch, yaw (``q[:, :18]`` reshaped)
==========================  ===================  ======  ==============================================

Derived by the logger (not channels), with the signs of the run's time-series table
(``taichi_wr.sim.outputs``): the logged Y per wheel is the lateral force of the wheel ON THE RAIL,
positive toward that rail's field side, ``Y = -sign_side * wheel_Y`` (a flanging wheel has Y > 0);
Y/Q = Y / Q (NaN where Q < 1 N, a lifted wheel); SumY per axle, the force of the wheelset on the
track in track y, ``-(wheel_Y_left + wheel_Y_right)``; the two-point indicator per wheel, 1 where two
or more slots are valid. Empty slots are left out of the time series (a NaN row marks where a
contact vanishes) and out of the 3-D and profile views.

Times: ``time_s`` (K,) simulated time [s], logged on the ``sim_time`` timeline as a duration in
integer nanoseconds; ``distance_m`` (K,) distance of the carbody station along the route [m],
logged on the ``distance_mm`` timeline as an integer sequence of millimetres (rerun has no float
timeline).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np

from taichi_wr.errors import ConfigError
from taichi_wr.types import MAX_CONTACTS

#: Wheelsets, bodies (carbody + 2 bogies) and sides of one car.
N_WHEELSETS = 4
N_BODIES = 3
N_SIDES = 2

#: Default decimation: keep every 40th step (4 ms, 250 Hz at dt = 1e-4 s; every 4th row of the
#: run's 1 kHz log and its timeseries.parquet). The default run (300 m at 100 km/h, 108 000 steps,
#: both methods) then records 2 700 rows per world, an .rrd of about 20 MB, for about 1 s of CPU
#: (scripts/bench_viewer.py --run; docs/viewer.md): within 10 % of the run's wall time. Decimation
#: 20 (2 ms) doubles size and cost (38.5 MB).
DEFAULT_DECIMATION = 40
#: Default buffer: kept rows per ``send_columns`` batch (80 000 steps, 8 s of simulated time, at the
#: default decimation). Larger batches amortise rerun's per-call cost (about 230 calls per batch
#: for one car; 2000 rows cost about 20 % less CPU than 1000 on a 300 m run); smaller ones update a
#: live viewer (``--spawn``) sooner.
DEFAULT_BUFFER_STEPS = 2000

#: The channel contract: name -> (trailing shape after K, kind). Kind "bool" or "float".
#: Hook for the flexible track (issue 8): its state (rail displacements and rolls per side, the
#: sleeper under each wheelset) goes here as new channels, e.g. ``rail_state`` (K, 2, RAIL_STATE_NCOL);
#: ``run_log.channels_from_log`` fills them from the launch's log block and ``RerunLogger`` moves the
#: static rail outline of each profile view with them (``profiles/.../rail``, now static).
CHANNELS: dict[str, tuple[tuple[int, ...], str]] = {
    "contact_valid": ((N_WHEELSETS, N_SIDES, MAX_CONTACTS), "bool"),
    "contact_normal_force": ((N_WHEELSETS, N_SIDES, MAX_CONTACTS), "float"),
    "contact_creep_force": ((N_WHEELSETS, N_SIDES, MAX_CONTACTS, 2), "float"),
    "contact_lateral_creep_force": ((N_WHEELSETS, N_SIDES, MAX_CONTACTS), "float"),
    "contact_force": ((N_WHEELSETS, N_SIDES, MAX_CONTACTS, 3), "float"),
    "contact_point": ((N_WHEELSETS, N_SIDES, MAX_CONTACTS, 3), "float"),
    "contact_wheel_y_mm": ((N_WHEELSETS, N_SIDES, MAX_CONTACTS), "float"),
    "contact_rail_y_mm": ((N_WHEELSETS, N_SIDES, MAX_CONTACTS), "float"),
    "wheel_Y": ((N_WHEELSETS, N_SIDES), "float"),
    "wheel_Q": ((N_WHEELSETS, N_SIDES), "float"),
    "wheelset_q": ((N_WHEELSETS, 5), "float"),
    "body_q": ((N_BODIES, 6), "float"),
}

#: Event levels accepted by :meth:`TimelineLogger.log_event` (rerun's TextLogLevel names).
LEVELS = ("TRACE", "DEBUG", "INFO", "WARN", "ERROR", "CRITICAL")


@dataclass(frozen=True)
class ViewerGeometry:
    """Sizes and placements for the 3-D scene and the profile views (SI; CRH2 defaults).

    Attributes:
        body_offsets: station of carbody, bogie 0, bogie 1, wheelsets 0..3 relative to the
            carbody along the route [m] (``vehicle.dofs.body_station_offsets(lc=8.75, lw=1.25)``).
        wheel_radius: nominal rolling radius r0 [m]; the wheelset centre's nominal height.
        wheel_lateral: lateral position of each wheel's taping line [m] (750 mm).
        rail_half_distance: lateral position of each rail line drawn along the route [m].
        carbody_height, bogie_height: nominal CG heights hc, hb above the rail plane [m].
        carbody_half_size, bogie_half_size: half sizes of the boxes drawn for them [m].
        force_scale: length of a force arrow per newton [m/N] (1e-5: 100 kN is drawn 1 m long).
    """

    body_offsets: tuple[float, ...] = (0.0, 8.75, -8.75, 10.0, 7.5, -7.5, -10.0)
    wheel_radius: float = 0.43
    wheel_lateral: float = 0.75
    rail_half_distance: float = 0.75
    carbody_height: float = 1.52
    bogie_height: float = 0.51
    carbody_half_size: tuple[float, float, float] = (12.7, 1.69, 1.2)
    bogie_half_size: tuple[float, float, float] = (1.6, 1.1, 0.15)
    force_scale: float = 1.0e-5

    def __post_init__(self):
        if len(self.body_offsets) != N_BODIES + N_WHEELSETS:
            n = N_BODIES + N_WHEELSETS
            raise ConfigError(f"body_offsets: need {n} stations, got {len(self.body_offsets)}")
        if not self.force_scale > 0.0:
            raise ConfigError(f"force_scale: must be > 0, got {self.force_scale}")


def validate_channels(channels: dict, n_steps: int) -> dict[str, np.ndarray]:
    """Check names and shapes against :data:`CHANNELS`; return NumPy arrays (float64 or bool).

    Raises:
        ConfigError: an unknown channel, a wrong shape, or contact channels without ``contact_valid``.
    """
    out = {}
    for name, value in channels.items():
        spec = CHANNELS.get(name)
        if spec is None:
            raise ConfigError(f"unknown viewer channel {name!r}; known: {sorted(CHANNELS)}")
        trailing, kind = spec
        arr = np.asarray(value, dtype=bool if kind == "bool" else np.float64)
        if arr.shape != (n_steps, *trailing):
            raise ConfigError(f"viewer channel {name!r}: shape {arr.shape}, expected {(n_steps, *trailing)}")
        out[name] = arr
    if "contact_valid" not in out and any(n.startswith("contact_") for n in out):
        raise ConfigError("viewer channels: contact_* channels need 'contact_valid' (the occupied slots)")
    return out


def derived_quantities(ch: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Y on the rail, Y/Q (K, 4, 2), SumY (K, 4) and the two-point indicator (K, 4, 2); see above."""
    out = {}
    if "wheel_Y" in ch:
        out["y_rail"] = -np.array([1.0, -1.0]) * ch["wheel_Y"]
        out["sum_y"] = -ch["wheel_Y"].sum(axis=-1)
    if "wheel_Y" in ch and "wheel_Q" in ch:
        q = ch["wheel_Q"]
        with np.errstate(divide="ignore", invalid="ignore"):
            out["y_over_q"] = np.where(q >= 1.0, out["y_rail"] / q, np.nan)
    if "contact_valid" in ch:
        out["two_point"] = (ch["contact_valid"].sum(axis=-1) >= 2).astype(np.float64)
    return out


@dataclass
class _Buffer:
    """Kept rows waiting to be emitted: lists of per-block slices."""

    time_ns: list = field(default_factory=list)
    distance_mm: list = field(default_factory=list)
    channels: list = field(default_factory=list)
    names: frozenset | None = None
    rows: int = 0


class TimelineLogger(abc.ABC):
    """Decimates, buffers and emits blocks of steps; subclasses say how rows are emitted.

    Args:
        decimation: keep every k-th step of the run (step index n with n % k == 0).
        buffer_steps: kept rows per emitted batch (one ``send_columns`` per entity in rerun).
        geometry: sizes for the 3-D scene (:class:`ViewerGeometry`).
    """

    def __init__(
        self,
        *,
        decimation: int = DEFAULT_DECIMATION,
        buffer_steps: int = DEFAULT_BUFFER_STEPS,
        geometry: ViewerGeometry | None = None,
    ):
        if int(decimation) != decimation or decimation < 1:
            raise ConfigError(f"decimation: a positive integer, got {decimation!r}")
        if int(buffer_steps) != buffer_steps or buffer_steps < 1:
            raise ConfigError(f"buffer_steps: a positive integer, got {buffer_steps!r}")
        self.decimation = int(decimation)
        self.buffer_steps = int(buffer_steps)
        self.geometry = geometry if geometry is not None else ViewerGeometry()
        #: The step after the last one received (steps received so far, for consecutive blocks).
        self.steps_seen = 0
        #: Rows emitted so far (after decimation).
        self.rows_emitted = 0
        self.closed = False
        self._buf = _Buffer()

    # -- public API ------------------------------------------------------------------------------

    @abc.abstractmethod
    def log_static(
        self,
        route_s=None,
        route_xy=None,
        *,
        route_heading=None,
        route_cant=None,
        rail_profiles=None,
        wheel_profiles=None,
    ) -> None:
        """Log the geometry that does not change (once, before the first step).

        Args:
            route_s: (N,) distances along the route [m]; None for a straight track along x.
            route_xy: (N, 2) centre line position in the plane [m] (``Route.position``).
            route_heading: (N,) heading [rad] (``Route.heading``); None: from the centre line.
            route_cant: (N,) cant angle of the track frame [rad] (``Route.cant_angle``); None: 0.
            rail_profiles: (2, n, 2) or (4, 2, n, 2): the rail head of each side as (y, z) in the
                track frame [m] (placed in the track, ``docs/conventions.md``).
            wheel_profiles: same shapes: the wheel profile as (y, z) in the track frame [m] with the
                wheelset centred (y = 0, nominal height).
        """

    def log_steps(self, time_s, distance_m, channels: dict, *, step=None) -> None:
        """Take a block of K rows; keep the steps n with n % decimation == 0; emit full buffers.

        Args:
            time_s: (K,) simulated time [s]. Rows with a non-finite time (the unused log rows of a
                world that stopped) are skipped.
            distance_m: (K,) carbody distance along the route [m].
            channels: name -> array (K, ...) as in the module docstring.
            step: (K,) integer step numbers of the rows, for a run that hands in rows it has already
                thinned (its log keeps every ``log_every``-th step: pass ``n0 + log_every * arange(K)``;
                choose ``decimation`` as a multiple of ``log_every``). None: the rows are consecutive
                steps that follow the previous block's (the first block starts at step 0).
        """
        if self.closed:
            raise ConfigError("log_steps: the logger is closed")
        t = np.asarray(time_s, dtype=np.float64)
        d = np.asarray(distance_m, dtype=np.float64)
        if t.ndim != 1 or d.shape != t.shape:
            raise ConfigError(f"log_steps: time_s and distance_m must be (K,), got {t.shape} and {d.shape}")
        n = t.shape[0]
        ch = validate_channels(channels, n)
        if step is None:
            steps = self.steps_seen + np.arange(n, dtype=np.int64)
        else:
            steps = np.asarray(step)
            if steps.shape != (n,) or not np.issubdtype(steps.dtype, np.integer):
                raise ConfigError(f"log_steps: step must be (K,) integers, got {steps.shape} {steps.dtype}")
        if n:
            self.steps_seen = max(self.steps_seen, int(steps[-1]) + 1)
        keep = np.flatnonzero((steps % self.decimation == 0) & np.isfinite(t))
        rows = keep.size
        if rows == 0:
            return
        names = frozenset(ch)
        if self._buf.names is not None and names != self._buf.names:
            self.flush()  # a new channel set starts a new batch
        self._buf.names = names
        self._buf.time_ns.append(np.round(t[keep] * 1.0e9).astype(np.int64))
        self._buf.distance_mm.append(np.round(d[keep] * 1.0e3).astype(np.int64))
        self._buf.channels.append({k: v[keep] for k, v in ch.items()})  # fancy indexing copies
        self._buf.rows += rows
        if self._buf.rows >= self.buffer_steps:
            self.flush()

    def log_event(self, time_s: float, distance_m: float, text: str, level: str = "WARN") -> None:
        """A text entry at one instant (a derailment, a status change), sent at once."""
        level = level.upper()
        if level not in LEVELS:
            raise ConfigError(f"log_event: level {level!r}; known: {LEVELS}")
        self._emit_event(int(round(time_s * 1.0e9)), int(round(distance_m * 1.0e3)), str(text), level)

    def flush(self) -> None:
        """Emit the buffered rows now."""
        buf = self._buf
        if buf.rows:
            time_ns = np.concatenate(buf.time_ns)
            distance_mm = np.concatenate(buf.distance_mm)
            ch = {k: np.concatenate([c[k] for c in buf.channels]) for k in buf.names}
            self._emit_rows(time_ns, distance_mm, ch)
            self.rows_emitted += buf.rows
        self._buf = _Buffer()

    def close(self) -> None:
        """Emit what is buffered; later calls do nothing. The stream itself is the caller's."""
        if not self.closed:
            self.flush()
            self._close()
            self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- subclass hooks --------------------------------------------------------------------------

    @abc.abstractmethod
    def _emit_rows(self, time_ns: np.ndarray, distance_mm: np.ndarray, channels: dict) -> None:
        """Emit R kept rows: (R,) int64 ns, (R,) int64 mm, validated channels (R, ...)."""

    @abc.abstractmethod
    def _emit_event(self, time_ns: int, distance_mm: int, text: str, level: str) -> None:
        """Emit one text event."""

    def _close(self) -> None:
        """Release what the subclass holds (after the last flush)."""


class NullLogger(TimelineLogger):
    """Logs nothing; validates, decimates and buffers like a real logger, and counts (for tests).

    Attributes:
        batches: number of emitted batches. events: the (time_ns, distance_mm, text, level) given.
        static_logged: whether :meth:`log_static` was called.
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.batches = 0
        self.events: list[tuple[int, int, str, str]] = []
        self.static_logged = False

    def log_static(self, route_s=None, route_xy=None, **kwargs) -> None:
        self.static_logged = True

    def _emit_rows(self, time_ns, distance_mm, channels) -> None:
        self.batches += 1

    def _emit_event(self, time_ns, distance_mm, text, level) -> None:
        self.events.append((time_ns, distance_mm, text, level))

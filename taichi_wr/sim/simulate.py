"""Host side of the time loop: build the device state once, launch blocks of K steps, collect logs.

:class:`Simulation` holds W worlds (vehicles) on one contact model and one route. :meth:`run`
launches ``kernel_simulate`` for ``steps_per_launch`` steps at a time until every world has
reached its end or stopped (derailment, non-finite state), copying the log rows of each block out
once (never per step). Nothing per step crosses the Python boundary.

Starting state: every world at rest relative to its track frame at station ``start_m``, the
wheelsets centred (y = roll = yaw = 0) and lowered onto the rails until the vertical wheel-rail
forces carry the static wheel loads (Newton on the forces-at-a-pose call), the frames and carbody
lowered by the same mean amount so that the suspension keeps its static deflection. On tangent
track this is the vehicle's static equilibrium (tests/test_sim.py checks the wheel loads). On a
flexible track (``track=TrackParameters(...)``) the track starts in its static deflection under
those contact loads (minus the contact forces, their moments about the rails' roll pivots) and the
vehicle is lowered by the rails' mean deflection under each wheelset (docs/track.md "Coupling").
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from taichi_wr import _runtime
from taichi_wr.errors import ConfigError
from taichi_wr.forces import forces_at_pose, normal_law_code, pack_parameters
from taichi_wr.geometry import ContactOptions, solve_static
from taichi_wr.mechanics import ContactParameters
from taichi_wr.sim import layout as L
from taichi_wr.fleet import model_set
from taichi_wr.track.route import Route, route_tables
from taichi_wr.types import (
    C_NCOL_FORCES,
    MAX_CONTACTS,
    MOT_NCOL,
    MOT_SPEED,
    MOT_SPIN,
    RAIL_STATE_NCOL,
    S_NCOL,
    W_NCOL,
    Status,
    device_model,
)
from taichi_wr.vehicle import dofs as D
from taichi_wr.vehicle import pack_vehicle, static_wheel_loads
from taichi_wr.vehicle import params as VP


@dataclass(frozen=True)
class SimulationOptions:
    """Time-loop options (SI units; the scene's ``[simulation]`` table gives them in its own units).

    Attributes:
        dt: time step [s] (Zhai's method; default 1e-4 s, physics_reference 3.4).
        steps_per_launch: steps fused in one kernel launch (default 2000).
        log_every: log one row every k steps (default 10: 1 ms at dt = 1e-4 s).
        single_point: the classic single-point method (C1 only) instead of multi-point contact: a bool
            for every world, or a tuple of W bools (multi- and single-point worlds in one launch).
        normal_law: "hertz" (paper eq 23-24, default), "g-worn" or "g-conical" (eq 16-17).
        lift_limit: a wheel lifted more than this above its rail [m] counts as derailed
            (default 5 mm, ASSUMED: about a fifth of the flange height, far above any lift of a
            wheel that still runs on its rail).
        psi, phi: Zhai's parameters (0.5, 0.5).
        window_skin: the contact window's skin [m] (0.125 mm; 0 = every wheel point every step):
            between full scans only the points whose gap was within the skin are evaluated, with a
            rescan rule that keeps the results those of the full scan
            (geometry._kernels.wheel_contacts_window; the skin changes the work, not the results).
            Each wheel starts with this skin and adapts its own between a quarter of it and it
            (halved after a long-lived window, doubled back after a short one).
        track_tables: on a flexible track, evaluate its right-hand side by the per-step sine tables
            (``track._flexible_kernels.track_accelerations_tab_ti``, default) or by the per-sleeper
            recurrence (``track_accelerations_ti``, the first implementation): the same bits, the
            tables at about half the cost (docs/track.md "Cost"); False is for benchmarks and tests.
    """

    dt: float = 1.0e-4
    steps_per_launch: int = 2000
    log_every: int = 10
    single_point: bool | tuple = False
    normal_law: str = "hertz"
    lift_limit: float = 0.005
    psi: float = 0.5
    phi: float = 0.5
    window_skin: float = 1.25e-4
    track_tables: bool = True

    def __post_init__(self):
        if not (math.isfinite(self.dt) and 1e-6 <= self.dt <= 1e-3):
            raise ConfigError(f"simulation.dt: expected a time step in [1e-6, 1e-3] s, got {self.dt!r}")
        if not (isinstance(self.log_every, int) and self.log_every >= 1):
            raise ConfigError(f"simulation.log_every: expected an integer >= 1, got {self.log_every!r}")
        if not (isinstance(self.steps_per_launch, int) and self.steps_per_launch >= self.log_every):
            raise ConfigError(
                f"simulation.steps_per_launch: expected an integer >= log_every ({self.log_every}), "
                f"got {self.steps_per_launch!r}"
            )
        if self.steps_per_launch % self.log_every:
            raise ConfigError(
                f"simulation.steps_per_launch: {self.steps_per_launch} is not a multiple of log_every {self.log_every}"
            )
        normal_law_code(self.normal_law)
        if not (math.isfinite(self.window_skin) and 0.0 <= self.window_skin <= 0.01):
            raise ConfigError(f"simulation.window_skin: expected [0, 0.01] m, got {self.window_skin!r}")
        if not (0.0 < self.lift_limit < 0.05):
            raise ConfigError(f"simulation.lift_limit: expected (0, 0.05) m, got {self.lift_limit!r}")


@dataclass
class SimulationResult:
    """What a run produced (host arrays, SI units).

    Attributes:
        log: (W, rows, LOG_NCOL) logged rows (layout :mod:`taichi_wr.sim.layout`).
        world: (W, WORLD_NCOL) final world records (status, steps, event).
        wall_time_s: wall time of the stepping (launches and copies), compile time excluded.
        compile_time_s: wall time of a zero-step launch before the run (compile or offline-cache load).
        launches: kernel launches made.
        interrupted: the run was stopped early by ``stop`` (Ctrl-C in the CLI): the log and the
            world records end at the last whole launch.
    """

    log: np.ndarray
    world: np.ndarray
    wall_time_s: float
    compile_time_s: float
    launches: int
    options: SimulationOptions = field(repr=False, default=None)
    interrupted: bool = False

    @property
    def status(self) -> np.ndarray:
        return self.world[:, L.WORLD_STATUS].astype(np.int64)

    def events(self) -> list[dict]:
        """One dict per stopped world: status text, time, distance, wheelset (1-based), side; for a
        non-finite stop also the quantity (e.g. "wheelset1_y velocity") and the body it belongs to."""
        out = []
        for w, row in enumerate(self.world):
            st = Status(int(row[L.WORLD_STATUS]))
            if st != Status.OK:
                ws = int(row[L.WORLD_EVENT_WHEELSET])
                side = int(row[L.WORLD_EVENT_SIDE])
                event = {
                    "world": w,
                    "status": st.label,
                    "text": st.text,
                    "time_s": float(row[L.WORLD_EVENT_TIME]),
                    "distance_m": float(row[L.WORLD_EVENT_DISTANCE]),
                    "wheelset": ws + 1 if ws >= 0 else None,
                    "side": L.SIDE_LABELS[side] if side >= 0 else None,
                }
                if st == Status.NON_FINITE:
                    event.update(non_finite_quantity(int(row[L.WORLD_EVENT_QUANTITY])))
                    if event["wheelset"] is None and event["body"].startswith("wheelset"):
                        event["wheelset"] = int(event["body"][len("wheelset"):]) + 1
                    where = f"wheelset {event['wheelset']}" if event["wheelset"] else event["body"]
                    event["text"] = (f"{st.text}: {event['quantity']} of {where} left the finite range "
                                     f"(|q| < {NON_FINITE_LIMITS[0]:g}, |qd| < {NON_FINITE_LIMITS[1]:g} in SI units)")
                out.append(event)
        return out


#: The time loop stops a world whose displacement or velocity leaves |q| < 1e3 (m, rad) or
#: |qd| < 1e4 (m/s, rad/s): NaN/inf and a blow-up that would become one (sim/_step.py step_world).
NON_FINITE_LIMITS = (1e3, 1e4)


def non_finite_quantity(code: int) -> dict:
    """``{"quantity": "wheelset1_y displacement", "dof": "wheelset1_y", "body": "wheelset1"}`` of a
    WORLD_EVENT_QUANTITY code (layout.py); "unknown" for -1."""
    if code == 2 * D.N_DOF:
        return {"quantity": "flexible track state", "dof": None, "body": "track"}
    if not 0 <= code < 2 * D.N_DOF:
        return {"quantity": "unknown quantity", "dof": None, "body": "vehicle"}
    name = D.DOF_NAMES[code % D.N_DOF]
    what = "displacement" if code < D.N_DOF else "velocity"
    return {"quantity": f"{name} {what}", "dof": name, "body": name.rsplit("_", 1)[0]}


def _per_world(value, kind, n_worlds: int, what: str) -> list:
    """A value or a sequence of 1 or W values as a list (length 1 or W)."""
    items = [value] if isinstance(value, kind) else list(value)
    if len(items) not in (1, n_worlds) or not all(isinstance(v, kind) for v in items):
        raise ConfigError(f"{what}: expected one {kind.__name__} or {n_worlds} of them, got {len(items)}")
    return items


class Simulation:
    """W vehicles, each with its own parameters, stepped by the fused kernel (one compile for all).

    Args:
        contact_model: :class:`taichi_wr.layout.ContactModel`: P = 1 or 4 W profile sets (wheelset
            b = 4 w + a uses set b % P), or any P with ``profile_sets``
            (:func:`taichi_wr.fleet.stack_models`).
        vehicles: :class:`VehicleParameters` or a sequence of 1 or W of them.
        route: :class:`Route` or a sequence of 1 or W of them (world w runs on route w % R).
        speeds: forward speed(s) [m/s], scalar or (W,).
        distance: run length [m] of each world (the carbody centre travels this far).
        start: carbody-centre station at the start [m]; None puts the last wheelset at s = 0.
        contact: :class:`ContactParameters` or a sequence of 1 or W (friction, Kalker factor,
            elastic constants, rolling curvature per world); options: :class:`SimulationOptions`.
        n_worlds: W.
        profile_sets: None, or (W,) ints: the profile set (0..P-1) of each world's four wheelsets.
        irregularity: :class:`taichi_wr.track.irregularities.Irregularity` (1 or W tables) seen by
            the wheelsets at their stations; None = perfect track (a zero table: the same arithmetic
            as no irregularity at all, bit for bit).
        track: None (rigid track) or :class:`taichi_wr.track.flexible.TrackParameters` (the
            flexible Zhai track, n_sections moving sections per world, stepped in the same launch).
    """

    def __init__(self, contact_model, vehicles, route, *, speeds, distance: float, start: float | None = None,
                 contact=None, options: SimulationOptions | None = None, n_worlds: int = 1, profile_sets=None,
                 irregularity=None, track=None):
        self.options = options or SimulationOptions()
        if track is not None:
            from taichi_wr.track.flexible import TrackParameters  # noqa: PLC0415

            if not isinstance(track, TrackParameters):
                raise ConfigError(f"track: expected None (rigid) or a TrackParameters, got {type(track).__name__}")
        self.track = track
        if not (isinstance(n_worlds, int) and n_worlds >= 1):
            raise ConfigError(f"n_worlds: expected a positive integer, got {n_worlds!r}")
        self.n_worlds = n_worlds
        self.contacts = _per_world(contact or ContactParameters(), ContactParameters, n_worlds, "contact")
        self.contact = self.contacts[0]
        self.model = contact_model
        n_sets = contact_model.wheel.shape[0]
        if profile_sets is None:
            if n_sets not in (1, 4 * n_worlds):
                raise ConfigError(f"contact model: {n_sets} profile sets for {4 * n_worlds} wheelsets")
            self.profile_sets = None
        else:
            ps = np.broadcast_to(np.asarray(profile_sets), (n_worlds,))
            if ps.dtype.kind not in "iu" or np.any(ps < 0) or np.any(ps >= n_sets):
                raise ConfigError(f"profile_sets: expected {n_worlds} integers in 0..{n_sets - 1}, got {ps.tolist()}")
            self.profile_sets = ps.astype(np.int64).copy()
        self.vp = np.ascontiguousarray(pack_vehicle(vehicles))
        if self.vp.shape[0] not in (1, n_worlds):
            raise ConfigError(f"vehicles: expected 1 or {n_worlds} parameter sets, got {self.vp.shape[0]}")
        for w in range(n_worlds):
            r0 = float(self.vp[w % self.vp.shape[0], VP.P_R0])
            model_r0 = self._set_model(w).layout.r0_mean
            if abs(r0 - model_r0) > 1e-9:
                raise ConfigError(
                    f"vehicle r0 {r0} m (world {w}) differs from the contact model's nominal radius "
                    f"{model_r0} m (track r0_mm)"
                )
        speeds = np.broadcast_to(np.asarray(speeds, dtype=np.float64), (n_worlds,)).copy()
        if not np.all(np.isfinite(speeds)) or np.any(np.abs(speeds) > 150.0):
            raise ConfigError(f"speed: expected finite speeds below 150 m/s, got {speeds.tolist()}")
        if not (math.isfinite(distance) and distance > 0):
            raise ConfigError(f"distance: expected a positive run length in m, got {distance!r}")
        self.routes = _per_world(route, Route, n_worlds, "route")
        self.route = self.routes[0]
        lc, lw = float(self.vp[0, VP.P_LC]), float(self.vp[0, VP.P_LW])
        self.start = lc + lw if start is None else float(start)
        self.speeds = speeds
        self.distance = float(distance)
        sp = self.options.single_point
        self.single_point = tuple(bool(x) for x in (sp if isinstance(sp, (tuple, list)) else [sp]))
        if len(self.single_point) not in (1, n_worlds):
            raise ConfigError(f"simulation.single_point: expected one flag or {n_worlds}, got {len(self.single_point)}")
        # The centred wheelset's rolling radius (per profile set): the spin that rolls it free of
        # longitudinal creep, and the centre height (minus r0) where the centred wheels touch.
        self._centred = {}
        for w in range(n_worlds):
            p = self._set_index(w)
            if p not in self._centred:
                centred = solve_static(self._set_model(w), np.zeros(1), 0.0, ContactOptions(roll=0.0))
                if int(centred.status[0]) != int(Status.OK):
                    raise ConfigError("contact model: no contact for the centred wheelset (check the profiles and layout)")
                self._centred[p] = (float(centred.c1_field("rolling_radius")[0].mean()), float(centred.dz[0]))
        self.spin_radii = np.array([self._centred[self._set_index(w)][0] for w in range(n_worlds)])
        self.spin_radius = float(self.spin_radii[0])
        self._touch_dz = self._centred[self._set_index(0)][1]
        self._table, self._ds = route_tables(self.routes)
        if irregularity is None:
            from taichi_wr.track.irregularities import build_irregularity  # noqa: PLC0415

            irregularity = build_irregularity()
        if irregularity.table.shape[0] not in (1, n_worlds) or irregularity.table.shape[2] != 4 \
                or irregularity.table_ds.shape != irregularity.table.shape or irregularity.table.shape[1] < 2:
            raise ConfigError(f"irregularity: expected tables (1 or {n_worlds}, >= 2, 4), got {irregularity.table.shape} "
                              f"and {irregularity.table_ds.shape}")
        self.irregularity = irregularity
        self._build_device()
        self.reset()

    def _set_index(self, w: int) -> int:
        """World w's profile set for the settling and the spin radius (-1: the model's own P sets)."""
        if self.profile_sets is not None:
            return int(self.profile_sets[w])
        return 0 if self.model.wheel.shape[0] == 1 else -1

    def _set_model(self, w: int):
        p = self._set_index(w)
        return self.model if p < 0 else model_set(self.model, p)

    def force_parameters(self) -> np.ndarray:
        """The forces' parameter rows (1 or W, PAR_NCOL) (forces._kernels.PAR_*): one row when every
        world shares them, else one per world (friction, method, profile set, nominal radius)."""
        o, W = self.options, self.n_worlds
        per_world = len(self.contacts) > 1 or len(self.single_point) > 1 or self.profile_sets is not None
        rows = W if per_world else 1
        return np.concatenate([
            pack_parameters(self.contacts[w % len(self.contacts)], self.device,
                            normal_law=normal_law_code(o.normal_law),
                            single_point=self.single_point[w % len(self.single_point)], eps_s=0.05,
                            zc_offset=self._set_model(w).layout.r0_mean, window_skin=o.window_skin,
                            profile_set=-1 if self.profile_sets is None else int(self.profile_sets[w]))
            for w in range(rows)
        ])

    # -- device state ---------------------------------------------------------------------------------
    def _build_device(self) -> None:
        ti = _runtime.ti()
        from taichi_wr.sim import _step  # noqa: PLC0415 - Taichi is running

        self._step = _step
        self.device = device_model(self.model)
        W, o = self.n_worlds, self.options

        def nd(*shape):
            return ti.ndarray(ti.f64, shape)

        def up(arr):
            out = nd(*arr.shape)
            out.from_numpy(np.ascontiguousarray(arr, dtype=np.float64))
            return out

        par = self._par = self.force_parameters()
        irr = self.irregularity
        self._model = _step.SimModel(force_par=up(par), vehicle_par=up(self.vp), route_table=up(self._table),
                                     irr_table=up(irr.table), irr_slope=up(irr.table_ds))
        self.q, self.qd, self.qdd, self.qdd_prev = (nd(W, D.N_DOF) for _ in range(4))
        self.world = nd(W, L.WORLD_NCOL)
        self.rows_per_launch = o.steps_per_launch // o.log_every
        from taichi_wr.geometry._kernels import WIN_NCOL  # noqa: PLC0415

        self._work_arrays = {
            "win": nd(4 * W, 2, WIN_NCOL),
            "gaps": nd(4 * W, 2, self.model.n_points),
            "body_track": nd(W, D.N_BODIES, 4),
            "load_force": nd(W, 4, 3),
            "load_moment": nd(W, 4, 3),
            "rail_state": nd(1 if self.track is None else 4 * W, 2, RAIL_STATE_NCOL),
            "rail_contact": nd(4 * W, 2, RAIL_STATE_NCOL),
            "contact_out": nd(4 * W, 2, MAX_CONTACTS, C_NCOL_FORCES),
            "side_out": nd(4 * W, 2, S_NCOL),
            "wheel_out": nd(4 * W, 2, W_NCOL),
            "log": nd(W, self.rows_per_launch, L.LOG_NCOL),
        }
        self._state = _step.SimState(q=self.q, qd=self.qd, qdd=self.qdd, qdd_prev=self.qdd_prev, world=self.world)
        self._work = _step.SimWork(**self._work_arrays)
        if self.track is None:  # (1, 1) dummies: the kernel's flexible_on() is false
            self._track_arrays = {"track_par": nd(1, 1), "tx": nd(1, 1), "tv": nd(1, 1), "ta": nd(1, 1),
                                  "ta_prev": nd(1, 1), "track_loads": nd(1, 1, 1, 1),
                                  "track_scr": ti.Vector.ndarray(4, ti.f64, (1, 1))}
        else:
            from taichi_wr.track.flexible import LOAD_NCOL, pack_track  # noqa: PLC0415

            rows, n = W * self.track.n_sections, self.track.layout.n_dof
            # the table evaluation's scratch (rows, scratch_blocks) of vec4; (1, 1) selects the recurrence
            scr = (rows, self.track.layout.scratch_blocks) if o.track_tables else (1, 1)
            self._track_arrays = {"track_par": up(pack_track(self.track)), "tx": nd(rows, n), "tv": nd(rows, n),
                                  "ta": nd(rows, n), "ta_prev": nd(rows, n), "track_loads": nd(rows, 4, 2, LOAD_NCOL),
                                  "track_scr": ti.Vector.ndarray(4, ti.f64, scr)}
        self._track = _step.SimTrack(**self._track_arrays)
        self._ctl = {}

    def control(self, n_steps: int):
        """The SimControl struct for launches of n_steps (cached: building one costs ~0.1 ms)."""
        if n_steps not in self._ctl:
            o = self.options
            self._ctl[n_steps] = self._step.SimControl(dt=o.dt, n_steps=int(n_steps), log_every=o.log_every, psi=o.psi,
                                                       phi=o.phi, route_ds=self._ds, lift_limit=o.lift_limit,
                                                       irr_s0=float(self.irregularity.s0),
                                                       irr_ds=float(self.irregularity.ds))
        return self._ctl[n_steps]

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q (W, 38), qd (W, 38)): at rest, wheelsets on their rails under the static loads
        (on a flexible track: on the statically deflected rails, :meth:`initial_track_state`)."""
        W = self.n_worlds
        q = np.zeros((W, D.N_DOF))
        qd = np.zeros((W, D.N_DOF))
        loads = np.atleast_2d(static_wheel_loads(self.vp))  # (V, 4) [N] per wheelset
        self._settled = {}  # w -> the wheelset heights on rigid rails (initial_track_state uses them)
        settled = {}  # worlds with the same loads, speed, forces' parameters and profiles settle alike
        for w in range(W):
            target = loads[w % loads.shape[0]]
            key = (tuple(target), float(self.speeds[w]), self._par[w % self._par.shape[0]].tobytes(),
                   self._set_index(w))
            if key not in settled:
                settled[key] = self._settle(target, w)
            self._settled[w] = settled[key]
            dz = settled[key] if self.track is None else self._settle_on_track(w, target, settled[key])[0]
            for a in range(4):
                q[w, D.WHEELSET_BASE[a] + 2] = dz[a]
            mean = float(np.mean(dz))
            for base in (0, D.BOGIE_BASE[0], D.BOGIE_BASE[1]):
                q[w, base + 2] = mean
        return q, qd

    def initial_track_state(self) -> np.ndarray:
        """Track displacements (W n_sections, N_TRACK) at the start: the static deflection under the
        settled wheels' contact loads (zeros (1, 1) on the rigid track)."""
        if self.track is None:
            return np.zeros((1, 1))
        if len(getattr(self, "_settled", {})) != self.n_worlds:
            self.initial_state()
        loads = np.atleast_2d(static_wheel_loads(self.vp))
        return np.concatenate([self._settle_on_track(w, loads[w % loads.shape[0]], self._settled[w])[1]
                               for w in range(self.n_worlds)])

    def _settle_on_track(self, w: int, target: np.ndarray, dz_rigid: np.ndarray):
        """(wheelset heights dz (4,), track state (n_sections, N)) of world w at rest on the flexible
        track: fixed-point iteration of (static track deflection under the contact loads) and (the
        wheelset heights whose vertical contact forces are ``target`` on rails so deflected), from
        the rigid-rail heights dz_rigid; the loads are fixed, so it converges in a few rounds."""
        from taichi_wr.sim import track_coupling as TC  # noqa: PLC0415
        from taichi_wr.track import reference as TR  # noqa: PLC0415
        from taichi_wr.track.flexible import pack_track  # noqa: PLC0415

        single = self.single_point[w % len(self.single_point)]
        key = (w % self.vp.shape[0], single, float(self.speeds[w]), tuple(target),
               self._par[w % self._par.shape[0]].tobytes(), self._set_index(w))
        cache = self.__dict__.setdefault("_track_settle_cache", {})
        if key in cache:
            return cache[key]
        p = self.track
        tp = pack_track(p)
        lc, lw = float(self.vp[w % self.vp.shape[0], VP.P_LC]), float(self.vp[w % self.vp.shape[0], VP.P_LW])
        xw = TC.wheelset_section_x(p, lc, lw)
        shifts, _ = TC.section_shifts(p, self.start, lc)
        sec = TC.wheelset_section(p.n_sections)
        motion = np.zeros((4, MOT_NCOL))
        motion[:, MOT_SPEED] = self.speeds[w]
        model = self._set_model(w)
        motion[:, MOT_SPIN] = self.speeds[w] / self._centred[self._set_index(w)][0]
        dz, rails = dz_rigid, np.zeros((4, 2, 6))
        x = np.zeros((p.n_sections, p.layout.n_dof))
        for _ in range(20):
            pose = np.zeros((4, 4))
            pose[:, 1] = dz
            res = forces_at_pose(model, pose, motion, rails, params=self.contacts[w % len(self.contacts)],
                                 normal_law=self.options.normal_law, single_point=single)
            wheel = TC.rail_loads_numpy(model.rail_grid, res.contact, res.n_contacts, rails, xw)
            loads = TC.section_loads(p, wheel)
            for j in range(p.n_sections):
                x[j] = TR.static_solution(p, loads[j], float(shifts[j]), matrices=self._track_matrices(float(shifts[j])))
            for a in range(4):
                rails[a] = TR.rail_state_at(tp, x[sec[a]:sec[a] + 1], np.zeros((1, x.shape[1])),
                                            np.full((1, 4), xw[a]))[0, 0]
            new = self._settle(target, w, rails)
            if np.abs(new - dz).max() < 1e-10:
                dz = new
                break
            dz = new
        else:
            raise ConfigError("initial state: the wheelsets could not be settled on the flexible track")
        cache[key] = (dz, x.copy())
        return cache[key]

    def _track_matrices(self, shift: float):
        from taichi_wr.track import reference as TR  # noqa: PLC0415

        cache = self.__dict__.setdefault("_matrix_cache", {})
        if shift not in cache:
            cache[shift] = TR.track_matrices(self.track, shift)
        return cache[shift]

    def _settle(self, target: np.ndarray, w: int, rails: np.ndarray | None = None) -> np.ndarray:
        """Wheelset heights dz (4,) [m] at y = roll = yaw = 0 whose vertical contact force is ``target``
        (on rails in the states ``rails`` (4, 2, 6), default rigid)."""
        nb = 4
        if self._set_index(w) < 0:
            raise ConfigError("per-wheelset profile sets (P = 4 W): the settling of the initial state needs one set "
                              "per world (use profile_sets with a stacked model, taichi_wr.fleet.stack_models)")
        model = self._set_model(w)
        spin_radius, touch_dz = self._centred[self._set_index(w)]
        touch = touch_dz + (0.0 if rails is None else rails[:, :, 1].mean(axis=1))
        motion = np.zeros((nb, MOT_NCOL))
        motion[:, MOT_SPEED] = self.speeds[w]
        motion[:, MOT_SPIN] = self.speeds[w] / spin_radius
        dz = touch - 5e-5
        law = self.options.normal_law
        for _ in range(60):
            pose = np.zeros((nb, 4))
            pose[:, 1] = dz
            res = forces_at_pose(model, pose, motion, rails, params=self.contacts[w % len(self.contacts)], normal_law=law,
                                 single_point=self.single_point[w % len(self.single_point)])
            fz = res.wheelset[:, 2]
            # N ~ delta^1.5: dN/d(-dz) = 1.5 N / delta; start from a guess when out of contact.
            err = fz - target
            if np.all(np.abs(err) <= 1e-9 * target):
                break
            pen = np.maximum(touch - dz, 1e-7)
            slope = np.where(fz > 0, 1.5 * np.maximum(fz, 1.0) / pen, 1e9)
            dz = dz + np.clip(err / slope, -2e-5, 2e-5)
        else:
            raise ConfigError("initial state: the wheelsets could not be settled on the rails (check the profiles)")
        return dz

    def reset(self, q: np.ndarray | None = None, qd: np.ndarray | None = None, track_x: np.ndarray | None = None,
              track_v: np.ndarray | None = None) -> None:
        """Put every world at its start (the static state unless q, qd are given); on a flexible
        track the track state too (track_x, track_v (W n_sections, N_TRACK); default the static
        deflection at rest)."""
        if q is None or qd is None:
            q0, qd0 = self.initial_state()
            q = q0 if q is None else q
            qd = qd0 if qd is None else qd
        if self.track is not None:
            tx = self._track_arrays["tx"]
            x0 = self.initial_track_state() if track_x is None else np.asarray(track_x, dtype=np.float64)
            v0 = np.zeros(tx.shape) if track_v is None else np.asarray(track_v, dtype=np.float64)
            if x0.shape != tuple(tx.shape) or v0.shape != tuple(tx.shape):
                raise ConfigError(f"track state: expected shape {tuple(tx.shape)}, got {x0.shape} and {v0.shape}")
            tx.from_numpy(np.ascontiguousarray(x0))
            self._track_arrays["tv"].from_numpy(np.ascontiguousarray(v0))
            for name in ("ta", "ta_prev"):
                self._track_arrays[name].from_numpy(np.zeros(tx.shape))
        self.q.from_numpy(np.ascontiguousarray(q, dtype=np.float64))
        self.qd.from_numpy(np.ascontiguousarray(qd, dtype=np.float64))
        zeros = np.zeros((self.n_worlds, D.N_DOF))
        self.qdd.from_numpy(zeros)
        self.qdd_prev.from_numpy(zeros)
        win = self._work_arrays["win"]
        win.from_numpy(np.zeros(win.shape))  # no valid contact window: the first step scans every point
        world = np.zeros((self.n_worlds, L.WORLD_NCOL))
        world[:, L.WORLD_DISTANCE] = self.start
        world[:, L.WORLD_SPEED] = self.speeds
        world[:, L.WORLD_END] = self.start + self.distance * np.sign(self.speeds + (self.speeds == 0))
        world[:, L.WORLD_STATUS] = int(Status.OK)
        world[:, L.WORLD_SPIN_RADIUS] = self.spin_radii
        world[:, [L.WORLD_EVENT_WHEELSET, L.WORLD_EVENT_SIDE, L.WORLD_EVENT_QUANTITY]] = -1
        if np.any(self.speeds < 0):
            raise ConfigError("speed: running backwards along the route is not supported by the time loop yet")
        self.world.from_numpy(world)
        self._world_host = world

    # -- stepping -------------------------------------------------------------------------------------
    def launch(self, n_steps: int) -> np.ndarray:
        """Run n_steps in one kernel launch; returns this launch's log rows (W, rows, LOG_NCOL)."""
        self._step.kernel_simulate(self.device.pack, self._model, self.control(n_steps), self._state, self._work,
                                   self._track)
        world = self._world_host = self.world.to_numpy()
        counts = world[:, L.WORLD_ROWS].astype(np.int64)
        rows = int(counts.max()) if len(world) else 0
        log = self._work_arrays["log"].to_numpy()[:, :rows]
        for w in np.flatnonzero(counts < rows):
            log[w, counts[w]:] = np.nan  # a world that stopped in this launch: no rows after its stop
        return log

    def accelerations(self) -> np.ndarray:
        """The right-hand side at the current state (W, 38), without stepping (for tests)."""
        self._step.kernel_accelerations(self.device.pack, self._model, self.control(1), self._state, self._work,
                                        self._track)
        return self.qdd.to_numpy()

    def track_state(self) -> dict:
        """Host copies of the track arrays (tx, tv, ta, ta_prev (T, N_TRACK), track_loads (T, 4, 2, 4))
        and the rail states under the wheels (4W, 2, 6); empty on the rigid track."""
        if self.track is None:
            return {}
        out = {name: arr.to_numpy() for name, arr in self._track_arrays.items() if name not in ("track_par", "track_scr")}
        out["rail_state"] = self._work_arrays["rail_state"].to_numpy()
        return out

    def finished(self) -> bool:
        """Whether every world has reached its end or stopped (from the record of the last launch)."""
        world = self._world_host
        running = (world[:, L.WORLD_STATUS] == int(Status.OK)) & (world[:, L.WORLD_DISTANCE] < world[:, L.WORLD_END])
        return not bool(running.any())

    def run(self, *, progress=None, on_launch=None, stop=None) -> SimulationResult:
        """Step until every world has finished; ``progress(distance_done_m, distance_total_m)`` is
        called after each launch (the CLI's progress bar), and ``on_launch(log, world)`` with the
        launch's log rows (W, rows, LOG_NCOL) and world record (W, WORLD_NCOL), the host copies
        the launch made anyway (the timeline logger, ``taichi_wr.viewer.run_log``; its time counts
        in ``wall_time_s``). ``stop()``, asked after each launch, ends the run early where it is
        true (the result's ``interrupted``; the CLI's Ctrl-C)."""
        o = self.options
        logs = []
        t_compile = time.perf_counter()
        self.launch(0)  # compiles (or loads from the offline cache) without stepping
        compile_time = time.perf_counter() - t_compile
        launches = 0
        t0 = time.perf_counter()
        while not self.finished():
            logs.append(self.launch(o.steps_per_launch))
            launches += 1
            if on_launch is not None:
                on_launch(logs[-1], self._world_host)
            if progress is not None:
                done = self._world_host[:, L.WORLD_DISTANCE].min() - self.start
                progress(min(done, self.distance), self.distance)
            if stop is not None and not self.finished() and stop():
                interrupted = True
                break
        else:
            interrupted = False
        wall = time.perf_counter() - t0
        log = np.concatenate(logs, axis=1) if logs else np.zeros((self.n_worlds, 0, L.LOG_NCOL))
        return SimulationResult(log=log, world=self._world_host.copy(), wall_time_s=wall, compile_time_s=compile_time,
                                launches=launches, options=o, interrupted=interrupted)

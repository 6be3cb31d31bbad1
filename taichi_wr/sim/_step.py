"""The fused time-loop kernel: W vehicles, K steps per launch, online multi-point contact.

For each world (vehicle) in parallel, K steps run serially inside one kernel launch, each step:

1. route quantities at every body's station (``track._kernels.route_sample``);
2. per wheelset the forces at its pose (``forces._kernels.wheelset_forces``: the at-pose contact
   search with eq 10-19, Hertz normal forces, Kalker/SHE creep forces, resultants on the wheelset);
3. derailment checks (a wheel with no rail below it, or lifted more than the limit);
   with the rails under it displaced by the track irregularity at its station (:func:`irregularity_at`,
   added on top of the rail state; docs/irregularities.md);
4. the vehicle's accelerations (``vehicle._kernels.vehicle_accelerations_ti``);
5. Zhai's explicit two-step update of the 38 DOFs (``sim._kernels.zhai_update``; psi = phi = 0 on a
   world's first step, the documented start);

on a flexible track (``sim._track_coupling``) the rail states under the wheels come from the track
state before step 2, the contact forces load the track after it (its accelerations), and the
track state takes the same Zhai update in step 5;
6. every ``log_every`` steps one row of the log buffer (layout LOG_* in :mod:`taichi_wr.sim.layout`).

A world whose status is not OK, or that reached its end distance, is not stepped any more (its
state stays where it stopped). Everything a step needs lives in device arrays passed as argpacks
with distinct member names (taichi 1.7.4 cannot compile two argpacks sharing a member name), so a
launch passes no per-step data and a chunk of K steps costs one launch.

No ``from __future__ import annotations``: Taichi reads the annotations as objects.
"""

import taichi as ti

from taichi_wr.forces._kernels import unpack_parameters, wheelset_forces
from taichi_wr.geometry._kernels import ContactTables
from taichi_wr.sim._kernels import zhai_update
from taichi_wr.sim._track_coupling import SimTrack, flexible_on, rail_states_from_track, track_rhs, track_update
from taichi_wr.sim.layout import (
    LOG_BODY,
    LOG_CONTACT,
    LOG_DISTANCE,
    LOG_TIME,
    LOG_WHEEL,
    LOG_WHEELSET,
    LOGC_ANGLE,
    LOGC_NORMAL_FORCE,
    LOGC_RAIL_Q,
    LOGC_WHEEL_U,
    LOGC_FORCE_Y,
    LOGC_FORCE_Z,
    LOGC_NCOL,
    LOGC_RAIL_Z,
    LOGC_TGAMMA,
    LOGW_DMIN,
    LOGW_NCONT,
    LOGW_NCOL,
    LOGW_Q,
    LOGW_Y,
    LOGWS_NCOL,
    N_LOG_BODY_DOF,
    WORLD_DISTANCE,
    WORLD_END,
    WORLD_EVENT_DISTANCE,
    WORLD_EVENT_QUANTITY,
    WORLD_EVENT_SIDE,
    WORLD_EVENT_TIME,
    WORLD_EVENT_WHEELSET,
    WORLD_ROWS,
    WORLD_SPEED,
    WORLD_SPIN_RADIUS,
    WORLD_STATUS,
    WORLD_STEPS,
    WORLD_TIME,
)
from taichi_wr.track._kernels import route_sample
from taichi_wr.types import (
    BIG,
    C_ANGLE,
    C_CREEP_FORCE_1,
    C_CREEP_FORCE_2,
    C_CREEP_X,
    C_CREEP_Y,
    C_FORCE_Y,
    C_FORCE_Z,
    C_NORMAL_FORCE,
    C_RAIL_Q,
    C_RAIL_Z,
    C_WHEEL_U,
    MAX_CONTACTS,
    POSE_YAW,
    RAIL_DY,
    RAIL_DZ,
    RAIL_STATE_NCOL,
    RAIL_VY,
    RAIL_VZ,
    S_DMIN,
    S_NCONT,
    Status,
    W_FY,
    W_FZ,
)
from taichi_wr.vehicle import dofs as D
from taichi_wr.vehicle import params as P
from taichi_wr.vehicle._kernels import body_station_ti, vehicle_accelerations_ti

vec4 = ti.types.vector(4, ti.f64)
vec8 = ti.types.vector(8, ti.f64)
_ND1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
_ND2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
_ND3 = ti.types.ndarray(dtype=ti.f64, ndim=3)
_ND4 = ti.types.ndarray(dtype=ti.f64, ndim=4)

_OK = int(Status.OK)
_DERAILED = int(Status.DERAILED)
_NON_FINITE = int(Status.NON_FINITE)

#: Run controls of one launch: dt [s], steps per launch, log every k-th step, Zhai's psi and phi,
#: the route table's ds [m], the wheel-lift limit of the derailment check [m], the irregularity
#: table's first station and step [m].
SimControl = ti.types.struct(
    dt=ti.f64, n_steps=ti.i32, log_every=ti.i32, psi=ti.f64, phi=ti.f64, route_ds=ti.f64, lift_limit=ti.f64,
    irr_s0=ti.f64, irr_ds=ti.f64,
)

#: Model arrays of the time loop beyond the contact tables: the forces' parameters (1 or W, PAR_NCOL)
#: (forces._kernels.PAR_*; row w % rows, so single- and multi-point worlds share a launch), the packed vehicle parameters (V, N_VEHICLE_PARAMS), the route tables
#: (R, N, 4) [curvature, cant angle, dcant/ds, dcurvature/ds] at s = i ds, route w % R (a fleet's
#: worlds on different curves; R = 1: one route for all), and the track irregularity
#: (track.irregularities.Irregularity): rail displacements (1 or W, M, 4) [left dy, left dz, right dy,
#: right dz] at s = irr_s0 + i irr_ds and their s-derivatives (same shape); row w % rows.
SimModel = ti.types.argpack(force_par=_ND2, vehicle_par=_ND2, route_table=_ND3, irr_table=_ND3, irr_slope=_ND3)

#: Per-world state: q, qd, the previous accelerations (W, 38) and the world record (W, WORLD_NCOL).
SimState = ti.types.argpack(q=_ND2, qd=_ND2, qdd=_ND2, qdd_prev=_ND2, world=_ND2)

#: Scratch and outputs of the last step: the contact window state (4W, 2, WIN_NCOL) and gap buffer
#: (4W, 2, n) of every wheel (geometry._kernels.wheel_contacts_window), body track data (W, 7, 4), wheelset loads (W, 4, 3) force
#: and moment, rail states (R, 2, 6) (R = 1 zeros on a rigid track; R = 4W from the track state on a
#: flexible one), the rail states the contact call takes (4W, 2, 6): rail state plus irregularity
#: under each wheelset, contacts (4W, 2, C, C_NCOL_FORCES),
#: per-side (4W, 2, S_NCOL) and per-wheel (4W, 2, W_NCOL) results, and the log buffer
#: (W, rows per launch, LOG_NCOL).
SimWork = ti.types.argpack(
    win=_ND3,
    gaps=_ND3,
    body_track=_ND3,
    load_force=_ND3,
    load_moment=_ND3,
    rail_state=_ND3,
    rail_contact=_ND3,
    contact_out=_ND4,
    side_out=_ND3,
    wheel_out=_ND3,
    log=_ND3,
)


@ti.func
def wheelset_pose(state: ti.template(), w: ti.i32, a: ti.i32):
    """(pose vec4 [y, dz, roll, yaw], rates vec4 [y', z', roll', yaw']) of wheelset a of world w."""
    i0 = D.WHEELSET_BASE[0] + 5 * a
    pose = vec4(state.q[w, i0 + 1], state.q[w, i0 + 2], state.q[w, i0 + 3], state.q[w, i0 + 4])
    rates = vec4(state.qd[w, i0 + 1], state.qd[w, i0 + 2], state.qd[w, i0 + 3], state.qd[w, i0 + 4])
    return pose, rates


@ti.func
def irregularity_at(model: ti.template(), ctl: ti.template(), w: ti.i32, s: ti.f64):
    """(displacement vec4, slope vec4) of the rails at station s [m] of world w from the irregularity
    table: [left dy, left dz, right dy, right dz] [m] and their d/ds [m/m], linearly interpolated
    (values held beyond the table, slopes 0 there). NumPy reference:
    track.irregularities.Irregularity.sample / sample_ds."""
    row = w % model.irr_table.shape[0]
    n = model.irr_table.shape[1]
    u = (s - ctl.irr_s0) / ctl.irr_ds
    i = ti.min(ti.max(ti.cast(ti.floor(u), ti.i32), 0), n - 2)
    f = ti.min(ti.max(u - ti.cast(i, ti.f64), 0.0), 1.0)
    inside = s >= ctl.irr_s0 and s <= ctl.irr_s0 + ti.cast(n - 1, ti.f64) * ctl.irr_ds
    disp = vec4(0.0)
    slope = vec4(0.0)
    for j in ti.static(range(4)):
        disp[j] = model.irr_table[row, i, j] * (1.0 - f) + model.irr_table[row, i + 1, j] * f
        if inside:
            slope[j] = model.irr_slope[row, i, j] * (1.0 - f) + model.irr_slope[row, i + 1, j] * f
    return disp, slope


@ti.func
def rails_with_irregularity(work: ti.template(), b: ti.i32, r: ti.i32, disp: ti.template(), slope: ti.template(),
                            speed: ti.f64):
    """work.rail_contact[b] = work.rail_state[r] with the irregularity of :func:`irregularity_at`
    added: each rail's dy, dz and, as their rates, speed * d/ds (roll untouched)."""
    for k in ti.static(range(2)):
        for j in ti.static(range(RAIL_STATE_NCOL)):
            work.rail_contact[b, k, j] = work.rail_state[r, k, j]
        work.rail_contact[b, k, RAIL_DY] += disp[2 * k]
        work.rail_contact[b, k, RAIL_DZ] += disp[2 * k + 1]
        work.rail_contact[b, k, RAIL_VY] += speed * slope[2 * k]
        work.rail_contact[b, k, RAIL_VZ] += speed * slope[2 * k + 1]


@ti.func
def derailment_check(work: ti.template(), b: ti.i32, lift_limit: ti.f64):
    """(derailed 0/1, side) of wheelset b after its contact search: a wheel with no rail below it,
    or lifted more than ``lift_limit`` [m] above its rail (dmin > limit)."""
    derailed = 0
    side = -1
    for k in range(2):
        dmin = work.side_out[b, k, S_DMIN]
        if derailed == 0 and (dmin >= 0.5 * BIG or dmin > lift_limit):
            derailed = 1
            side = k
    return derailed, side


@ti.func
def write_log_row(state: ti.template(), work: ti.template(), w: ti.i32, row: ti.i32):
    """One log row of world w: time, distance, body motion, wheel resultants, contacts (LOG_* layout)."""
    work.log[w, row, LOG_TIME] = state.world[w, WORLD_TIME]
    work.log[w, row, LOG_DISTANCE] = state.world[w, WORLD_DISTANCE]
    for j in range(3 * N_LOG_BODY_DOF):
        work.log[w, row, LOG_BODY + j] = state.q[w, j]
    for a in range(4):
        i0 = D.WHEELSET_BASE[0] + 5 * a
        for j in ti.static(range(LOGWS_NCOL)):
            work.log[w, row, LOG_WHEELSET + LOGWS_NCOL * a + j] = state.q[w, i0 + j]
        b = 4 * w + a
        for k in range(2):
            base = LOG_WHEEL + LOGW_NCOL * (2 * a + k)
            work.log[w, row, base + LOGW_Y] = work.wheel_out[b, k, W_FY]
            work.log[w, row, base + LOGW_Q] = work.wheel_out[b, k, W_FZ]
            count = work.side_out[b, k, S_NCONT]
            work.log[w, row, base + LOGW_NCONT] = count
            work.log[w, row, base + LOGW_DMIN] = ti.min(work.side_out[b, k, S_DMIN], 1.0)
            for c in range(MAX_CONTACTS):
                cb = LOG_CONTACT + LOGC_NCOL * ((2 * a + k) * MAX_CONTACTS + c)
                on = ti.cast(c, ti.f64) < count
                for j in ti.static(range(LOGC_NCOL)):
                    work.log[w, row, cb + j] = 0.0
                if on:
                    work.log[w, row, cb + LOGC_NORMAL_FORCE] = work.contact_out[b, k, c, C_NORMAL_FORCE]
                    work.log[w, row, cb + LOGC_WHEEL_U] = work.contact_out[b, k, c, C_WHEEL_U]
                    work.log[w, row, cb + LOGC_RAIL_Q] = work.contact_out[b, k, c, C_RAIL_Q]
                    work.log[w, row, cb + LOGC_ANGLE] = work.contact_out[b, k, c, C_ANGLE]
                    work.log[w, row, cb + LOGC_FORCE_Y] = work.contact_out[b, k, c, C_FORCE_Y]
                    work.log[w, row, cb + LOGC_FORCE_Z] = work.contact_out[b, k, c, C_FORCE_Z]
                    work.log[w, row, cb + LOGC_RAIL_Z] = work.contact_out[b, k, c, C_RAIL_Z]
                    work.log[w, row, cb + LOGC_TGAMMA] = ti.abs(
                        work.contact_out[b, k, c, C_CREEP_FORCE_1] * work.contact_out[b, k, c, C_CREEP_X]
                        + work.contact_out[b, k, c, C_CREEP_FORCE_2] * work.contact_out[b, k, c, C_CREEP_Y])


@ti.func
def accelerations(cm: ti.template(), model: ti.template(), state: ti.template(), work: ti.template(), w: ti.i32,
                  ctl: ti.template(), track: ti.template()):
    """Contacts, forces and the vehicle's accelerations (state.qdd[w]) at world w's current state;
    on a flexible track also the rail states under the wheels and the track's accelerations.

    Returns (derailed 0/1, wheelset, side) of the first derailment found.
    """
    mat, opts = unpack_parameters(model.force_par, w % model.force_par.shape[0])
    v = w % model.vehicle_par.shape[0]
    s = state.world[w, WORLD_DISTANCE]
    speed = state.world[w, WORLD_SPEED]
    route = w % model.route_table.shape[0]
    for body in range(D.N_BODIES):
        sample = route_sample(model.route_table, route, ctl.route_ds, s + body_station_ti(model.vehicle_par, v, body))
        for j in ti.static(range(4)):
            work.body_track[w, body, j] = sample[j]
    flexible = flexible_on(track)
    if flexible:
        rail_states_from_track(track, model.vehicle_par, state.q, work.rail_state, w)
    n_rail = work.rail_state.shape[0]
    spin = speed / state.world[w, WORLD_SPIN_RADIUS]
    derailed = 0
    d_ws = -1
    d_side = -1
    for a in range(4):
        b = 4 * w + a
        pose, rates = wheelset_pose(state, w, a)
        body = 3 + a
        # The irregularity under this wheelset, on top of the rail state (rigid: zeros). The contact
        # search takes the yaw relative to the rails' local direction (alignment slope), the creepage
        # the rails' lateral rate V da/ds: together the ground-fixed rails (docs/irregularities.md).
        disp, slope = irregularity_at(model, ctl, w, s + body_station_ti(model.vehicle_par, v, body))
        rails_with_irregularity(work, b, b % n_rail, disp, slope, speed)
        pose[POSE_YAW] -= 0.5 * (slope[0] + slope[2])
        motion = vec8(
            speed, rates[0], rates[1], rates[2], rates[3], spin, work.body_track[w, body, 0],
            speed * work.body_track[w, body, 2],
        )
        force, moment = wheelset_forces(cm, mat, opts, b, pose, motion, work.rail_contact, b,
                                        work.contact_out, work.side_out, work.wheel_out, work)
        for j in ti.static(range(3)):
            work.load_force[w, a, j] = force[j]
            work.load_moment[w, a, j] = moment[j]
        dr, side = derailment_check(work, b, ctl.lift_limit)
        if dr == 1 and derailed == 0:
            derailed = 1
            d_ws = a
            d_side = side
    if flexible:
        track_rhs(cm, track, model.vehicle_par, state.q, work, w, s)
    vehicle_accelerations_ti(model.vehicle_par, state.q, state.qd, work.load_force, work.load_moment, work.body_track,
                             speed, w, state.qdd)
    return derailed, d_ws, d_side


@ti.func
def step_world(cm: ti.template(), model: ti.template(), state: ti.template(), work: ti.template(), w: ti.i32,
               ctl: ti.template(), track: ti.template()):
    """One time step of world w (no-op when it is stopped or at its end)."""
    if state.world[w, WORLD_STATUS] == _OK and state.world[w, WORLD_DISTANCE] < state.world[w, WORLD_END]:
        derailed, d_ws, d_side = accelerations(cm, model, state, work, w, ctl, track)
        first = state.world[w, WORLD_STEPS] == 0.0
        psi = ctl.psi
        phi = ctl.phi
        if first:
            psi = 0.0
            phi = 0.0
        finite = 1
        bad = -1  # the first quantity out of range: DOF i's displacement (i) or velocity (N_DOF + i)
        for i in range(D.N_DOF):
            a_now = state.qdd[w, i]
            a_prev = a_now
            if not first:
                a_prev = state.qdd_prev[w, i]
            x, v = zhai_update(state.q[w, i], state.qd[w, i], a_now, a_prev, ctl.dt, psi, phi)
            state.q[w, i] = x
            state.qd[w, i] = v
            state.qdd_prev[w, i] = a_now
            if not (ti.abs(x) < 1e3 and ti.abs(v) < 1e4):  # catches NaN/inf as well as a blow-up
                finite = 0
                # Name the first such quantity, a wheelset's before a body's: a NaN from the contact
                # reaches the bogie through the suspension within the same step.
                if bad < 0 or (i >= D.WHEELSET_BASE[0] and bad % D.N_DOF < D.WHEELSET_BASE[0]):
                    bad = i if not ti.abs(x) < 1e3 else i + D.N_DOF
        s_before = state.world[w, WORLD_DISTANCE]
        state.world[w, WORLD_TIME] += ctl.dt
        state.world[w, WORLD_DISTANCE] += state.world[w, WORLD_SPEED] * ctl.dt
        if flexible_on(track):
            if track_update(track, model.vehicle_par, w, state.q.shape[0], ctl.dt, psi, phi, first, s_before,
                            state.world[w, WORLD_DISTANCE]) == 0:
                finite = 0
                if bad < 0:
                    bad = 2 * D.N_DOF  # the flexible track's state (layout.WORLD_EVENT_QUANTITY)
        state.world[w, WORLD_STEPS] += 1.0
        # A non-finite state comes first: a derailment found from a NaN pose would be a wrong diagnosis.
        if finite == 0:
            state.world[w, WORLD_STATUS] = ti.cast(_NON_FINITE, ti.f64)
            state.world[w, WORLD_EVENT_TIME] = state.world[w, WORLD_TIME]
            state.world[w, WORLD_EVENT_DISTANCE] = state.world[w, WORLD_DISTANCE]
            state.world[w, WORLD_EVENT_QUANTITY] = ti.cast(bad, ti.f64)
        elif derailed == 1:
            state.world[w, WORLD_STATUS] = ti.cast(_DERAILED, ti.f64)
            state.world[w, WORLD_EVENT_TIME] = state.world[w, WORLD_TIME]
            state.world[w, WORLD_EVENT_DISTANCE] = state.world[w, WORLD_DISTANCE]
            state.world[w, WORLD_EVENT_WHEELSET] = ti.cast(d_ws, ti.f64)
            state.world[w, WORLD_EVENT_SIDE] = ti.cast(d_side, ti.f64)


@ti.kernel
def kernel_simulate(
    # Model
    cm: ContactTables,
    model: SimModel,
    ctl: SimControl,
    # Data in
    state: SimState,
    # Data out
    work: SimWork,
    track: SimTrack,
):
    """K = ctl.n_steps steps of every world; a log row after every ctl.log_every-th step of a world
    (rows counted per launch in world[w, WORLD_ROWS], from 0 at each launch). block_dim=1: one world
    per task, so that a few worlds spread over the cores (see _runtime.init)."""
    ti.loop_config(block_dim=1)
    for w in range(state.q.shape[0]):
        state.world[w, WORLD_ROWS] = 0.0
        for _ in range(ctl.n_steps):
            before = state.world[w, WORLD_STEPS]
            step_world(cm, model, state, work, w, ctl, track)
            # A step that went non-finite is not logged: the log ends with the last finite state.
            stepped = state.world[w, WORLD_STEPS] > before and state.world[w, WORLD_STATUS] != _NON_FINITE
            if stepped and ti.cast(state.world[w, WORLD_STEPS], ti.i64) % ctl.log_every == 0:
                row = ti.cast(state.world[w, WORLD_ROWS], ti.i32)
                if row < work.log.shape[1]:
                    write_log_row(state, work, w, row)
                    state.world[w, WORLD_ROWS] += 1.0


@ti.kernel
def kernel_accelerations(
    # Model
    cm: ContactTables,
    model: SimModel,
    ctl: SimControl,
    # Data in
    state: SimState,
    # Data out
    work: SimWork,
    track: SimTrack,
):
    """The right-hand side only (contacts, forces, state.qdd; on a flexible track also the rail
    states, the loads on the rails and track.ta) of every world, without a step: what the tests
    compare with the NumPy reference of each right-hand side."""
    for w in range(state.q.shape[0]):
        accelerations(cm, model, state, work, w, ctl, track)

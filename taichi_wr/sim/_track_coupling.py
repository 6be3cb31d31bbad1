"""Taichi side of the vehicle-track coupling in the fused time loop (twin of :mod:`taichi_wr.sim.track_coupling`).

Called by :mod:`taichi_wr.sim._step` for every world and step when the track is flexible:

* :func:`rail_states_from_track` - before the contact call: the rail state (types.RAIL_*) under
  each wheel from the track's modal state, into ``work.rail_state`` (4W, 2, 6);
* :func:`track_rhs` - after it: the loads on the rails from the contacts (minus the contact forces,
  their moments about the displaced rail's roll pivot) and the track accelerations of the world's
  sections;
* :func:`track_update` - Zhai's update of the track state with the vehicle's psi, phi and dt, the
  relabelling of the sleepers when a section has moved on by whole bays, and the blow-up check.

The track arrays live in the argpack :data:`SimTrack` (member names distinct from the other
argpacks of the kernel, taichi 1.7.4): ``track_par`` (1, N_TRACK_PARAMS) (a (1, 1) dummy on the
rigid track: :func:`flexible_on` is then false and nothing here runs), ``tx``, ``tv``, ``ta``,
``ta_prev`` (T, N_TRACK) with T = W n_sections (row w n_sections + j: section j of world w), and
``track_loads`` (T, 4, 2, LOAD_NCOL) and ``track_scr`` (T, TrackLayout.scratch_blocks) of vec4, the
scratch of the table evaluation of the track's right-hand side (a (1, 1) one selects the
per-sleeper recurrence evaluation, which gives the same bits: SimulationOptions.track_tables).

No ``from __future__ import annotations``: Taichi reads the annotations as objects.
"""

import taichi as ti

from taichi_wr.geometry._kernels import side_sign
from taichi_wr.layout import GRID_PIVOT_Q, GRID_PIVOT_Z
from taichi_wr.sim._kernels import zhai_update
from taichi_wr.track import flexible as F
from taichi_wr.track._flexible_kernels import (
    rail_roll_moment_ti,
    rail_state_at_ti,
    shift_supports_ti,
    track_accelerations_tab_ti,
    track_accelerations_ti,
)
from taichi_wr.types import C_FORCE_Y, C_FORCE_Z, C_NORMAL_FORCE, C_X, C_Y, C_Z, MAX_CONTACTS, RAIL_DY, RAIL_DZ, S_NCONT
from taichi_wr.vehicle import dofs as D
from taichi_wr.vehicle import params as P
from taichi_wr.vehicle._kernels import body_station_ti

_ND2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
_ND4 = ti.types.ndarray(dtype=ti.f64, ndim=4)
_ND2V4 = ti.types.ndarray(dtype=ti.types.vector(4, ti.f64), ndim=2)

#: Track state and scratch of the time loop (see the module docstring).
SimTrack = ti.types.argpack(track_par=_ND2, tx=_ND2, tv=_ND2, ta=_ND2, ta_prev=_ND2, track_loads=_ND4,
                            track_scr=_ND2V4)


@ti.func
def flexible_on(track: ti.template()):
    """Whether the track is flexible (a packed track table, not the rigid track's (1, 1) dummy)."""
    return track.track_par.shape[1] == F.N_TRACK_PARAMS


@ti.func
def n_sections(track: ti.template(), n_worlds):
    return track.tx.shape[0] // n_worlds


@ti.func
def section_centre(vp: ti.template(), v, nsec, j):
    """Station of section j's centre relative to the carbody [m]: 0 (one section) or +-lc (bogies)."""
    out = 0.0
    if nsec == 2:
        out = vp[v, P.P_LC] * (1.0 - 2.0 * ti.cast(j, ti.f64))
    return out


@ti.func
def wheelset_section(nsec, a):
    j = 0
    if nsec == 2:
        j = a // 2
    return j


@ti.func
def wheelset_x(track: ti.template(), vp: ti.template(), q: ti.template(), w, a, nsec):
    """x of wheelset a of world w in its section's frame [m]: L / 2 + station - centre + q_x."""
    v = w % vp.shape[0]
    j = wheelset_section(nsec, a)
    return (0.5 * track.track_par[0, F.T_LENGTH] + (body_station_ti(vp, v, 3 + a) - section_centre(vp, v, nsec, j))
            + q[w, D.WHEELSET_BASE[0] + 5 * a + D.WX])


@ti.func
def section_bays(track: ti.template(), vp: ti.template(), w, j, nsec, s):
    """(d, bays): support shift and whole bays of section j of world w, the carbody at station s."""
    ls = track.track_par[0, F.T_SPACING]
    s_sec = s + section_centre(vp, w % vp.shape[0], nsec, j)
    bays = ti.floor(s_sec / ls)
    return s_sec - bays * ls, bays


@ti.func
def rail_states_from_track(track: ti.template(), vp: ti.template(), q: ti.template(), rail_state: ti.template(), w):
    """rail_state[4 w + a, k, :] = the rail state under wheel (a, k) from the track state (the rates
    times TrackParameters.creep_rail_velocity: they enter only the creepages)."""
    # Model: track.track_par, vp
    # Data in: track.tx, track.tv, q (the wheelsets' x)
    # Data out: rail_state (4W, 2, RAIL_STATE_NCOL)
    nsec = n_sections(track, q.shape[0])
    rate = track.track_par[0, F.T_CREEP_RATE]  # the rates' factor in the creepages (TrackParameters)
    for a in range(4):
        row = w * nsec + wheelset_section(nsec, a)
        xa = wheelset_x(track, vp, q, w, a, nsec)
        for k in range(2):
            rs = rail_state_at_ti(track.track_par, track.tx, track.tv, row, k, xa)
            for c in ti.static(range(3)):
                rail_state[4 * w + a, k, c] = rs[c]
                rail_state[4 * w + a, k, 3 + c] = rate * rs[3 + c]


@ti.func
def track_rhs(cm: ti.template(), track: ti.template(), vp: ti.template(), q: ti.template(), work: ti.template(), w, s):
    """Loads on the rails from world w's contacts, then its sections' accelerations (track.ta).

    s: the carbody's station [m] (the sections' support shifts follow from it).
    """
    # Model: cm (rail pivots), track.track_par, vp
    # Data in: work.contact_out, work.side_out, work.rail_state, track.tx, track.tv
    # Data out: track.track_loads, track.ta (rows of world w)
    nsec = n_sections(track, q.shape[0])
    for j in range(nsec):
        for a in range(4):
            for k in range(2):
                for c in ti.static(range(F.LOAD_NCOL)):
                    track.track_loads[w * nsec + j, a, k, c] = 0.0
    for a in range(4):
        b = 4 * w + a
        p = b % cm.wheel.shape[0]
        row = w * nsec + wheelset_section(nsec, a)
        xa = wheelset_x(track, vp, q, w, a, nsec)
        for k in range(2):
            pivot_y = side_sign(k) * cm.grid[p, k, GRID_PIVOT_Q] + work.rail_state[b, k, RAIL_DY]
            pivot_z = cm.grid[p, k, GRID_PIVOT_Z] + work.rail_state[b, k, RAIL_DZ]
            count = work.side_out[b, k, S_NCONT]
            fy = 0.0
            fz = 0.0
            mx = 0.0
            nsum = 0.0
            xsum = 0.0
            for c in range(MAX_CONTACTS):
                if ti.cast(c, ti.f64) < count:
                    gy = -work.contact_out[b, k, c, C_FORCE_Y]
                    gz = -work.contact_out[b, k, c, C_FORCE_Z]
                    fy += gy
                    fz += gz
                    mx += rail_roll_moment_ti(gy, gz, work.contact_out[b, k, c, C_Y], work.contact_out[b, k, c, C_Z],
                                              pivot_y, pivot_z)
                    n = work.contact_out[b, k, c, C_NORMAL_FORCE]
                    nsum += n
                    xsum += n * work.contact_out[b, k, c, C_X]
            xl = xa
            if nsum > 0.0:
                xl = xa + xsum / nsum
            track.track_loads[row, a, k, F.LOAD_FY] = fy
            track.track_loads[row, a, k, F.LOAD_FZ] = fz
            track.track_loads[row, a, k, F.LOAD_MX] = mx
            track.track_loads[row, a, k, F.LOAD_X] = xl
    tables = track.track_scr.shape[1] > 1
    for j in range(nsec):
        d, _ = section_bays(track, vp, w, j, nsec, s)
        if tables:
            track_accelerations_tab_ti(track.track_par, track.tx, track.tv, track.track_loads, d, w * nsec + j,
                                       track.track_scr, track.ta)
        else:
            track_accelerations_ti(track.track_par, track.tx, track.tv, track.track_loads, d, w * nsec + j, track.ta)


@ti.func
def track_update(track: ti.template(), vp: ti.template(), w, n_worlds, dt, psi, phi, first, s_before, s_after):
    """Zhai's update of world w's sections (dt, psi, phi and the first-step flag of the vehicle's
    update), then the sleeper relabelling.

    Returns 1 when the new track state is finite and not blown up (|x| < 1e3, |v| < 1e4), else 0.
    """
    # Model: track.track_par, vp; dt, psi, phi, first as the vehicle's update
    # Data in: track.ta, s_before, s_after (the carbody's station before and after the step)
    # Data out: track.tx, track.tv, track.ta_prev (rows of world w)
    nsec = n_sections(track, n_worlds)
    finite = 1
    for j in range(nsec):
        row = w * nsec + j
        for i in range(track.tx.shape[1]):
            a_now = track.ta[row, i]
            a_prev = a_now
            if not first:
                a_prev = track.ta_prev[row, i]
            x, v = zhai_update(track.tx[row, i], track.tv[row, i], a_now, a_prev, dt, psi, phi)
            track.tx[row, i] = x
            track.tv[row, i] = v
            track.ta_prev[row, i] = a_now
            if not (ti.abs(x) < 1e3 and ti.abs(v) < 1e4):
                finite = 0
        _, bays_before = section_bays(track, vp, w, j, nsec, s_before)
        _, bays_after = section_bays(track, vp, w, j, nsec, s_after)
        moved = ti.cast(bays_after - bays_before, ti.i32)
        if moved > 0:
            shift_supports_ti(track.track_par, track.tx, row, moved)
            shift_supports_ti(track.track_par, track.tv, row, moved)
            shift_supports_ti(track.track_par, track.ta_prev, row, moved)
    return finite

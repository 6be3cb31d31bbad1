"""Taichi twin of :mod:`taichi_wr.track.reference`: the flexible track's right-hand side as ``@ti.func``s.

For the fused time-loop kernel (one thread per world, serial inner loops: deterministic):

* :func:`track_accelerations_tab_ti` / :func:`track_accelerations_ti` - xdd[w, :] of ONE world w
  from x, xd, the loads on the rails and the support shift d (twins of
  ``reference.track_accelerations_numpy``; the table evaluation and the per-sleeper recurrence,
  the same bits);
* :func:`rail_state_at_ti` - the rail state (types.RAIL_* layout, a 6-vector) of one rail at one x
  (twin of ``reference.rail_state_at``);
* :func:`shift_supports_ti` - relabel the sleeper/ballast slots of one world's row after the
  section moved on by n whole bays (twin of ``reference.shift_supports_numpy``);
* :func:`pad_force_ti` - the pad forces on one rail at one sleeper slot (diagnostics);
* :func:`rail_roll_moment_ti` - the moment of a contact force about the rail's roll pivot.

Cost: O((NV + NL + NT) NS) per step. Two evaluations of the right-hand side, bit for bit equal
(tests): :func:`track_accelerations_ti`, the first one, loops over the sleepers and, at each, over
all modes with a branch per family, evaluating the mode shapes by the rotation recurrence
(cos, sin)((k + 1) a) from one cos/sin pair per sleeper and adding the pad loads into the modal
accelerations in place; :func:`track_accelerations_tab_ti` (the time loop's default) does the same
arithmetic in another grouping: the sine table of the sleeper slots and the wheel-load points once
per step (the slots move continuously with the section, x_i = (i + 1) l_s - d, so a table fixed
once would need the angle-addition products per entry and per step, and would change the bits),
family loops without branches, four sums side by side, and no store inside a loop over the modes
(taichi's ndarray accesses reload their pointer and shape after every store, which made the
in-place accumulation the most expensive part). The recurrence's rounding error grows like k eps
(about 1e-13 relative for k = 200).

Every array argument may be a Taichi field or an ndarray (``ti.template()``). ``tp`` is the packed
table (V, N_TRACK_PARAMS) of :func:`taichi_wr.track.flexible.pack_track`, read as row ``w % V``.

No ``from __future__ import annotations`` here: Taichi reads the kernel annotations as objects.
"""

import time

import numpy as np
import taichi as ti

from taichi_wr import _runtime
from taichi_wr.sim._kernels import zhai_update
from taichi_wr.track import flexible as F
from taichi_wr.track import reference as R

vec2 = ti.types.vector(2, ti.f64)
vec3 = ti.types.vector(3, ti.f64)
vec4 = ti.types.vector(4, ti.f64)
vec6 = ti.types.vector(6, ti.f64)

#: Columns of the history recorded by the stepping test kernel, last axis of ``hist``.
H_DZ_LEFT, H_DZ_RIGHT, H_DY_LEFT, H_ROLL_LEFT, H_PAD_LEFT, H_PAD_RIGHT = range(6)
H_NCOL = 6
#: Sleeper slots on each side of wheelset 0 searched for the largest rail-seat load (hist).
PAD_SEARCH = 3


@ti.func
def _sizes(tp: ti.template(), v):
    """(NV, NL, NT, NS) of the packed row v."""
    return (
        ti.cast(tp[v, F.T_NV], ti.i32),
        ti.cast(tp[v, F.T_NL], ti.i32),
        ti.cast(tp[v, F.T_NT], ti.i32),
        ti.cast(tp[v, F.T_NS], ti.i32),
    )


@ti.func
def _family_sums(x: ti.template(), xd: ti.template(), w, off, n, c1, s1):
    """(sum_k sin((k + 1) a) x[w, off + k], the same of xd) over k < n; c1 = cos a, s1 = sin a.

    The rotation recurrence of the support loop, one family at a time (no branch in the loop): the
    same products and sums in the same order as one loop over all families, so the same bits.
    """
    ck = c1
    sk = s1
    sx = 0.0
    sv = 0.0
    for k in range(n):
        sx += sk * x[w, off + k]
        sv += sk * xd[w, off + k]
        c_next = ck * c1 - sk * s1
        sk = sk * c1 + ck * s1
        ck = c_next
    return sx, sv


@ti.func
def rail_state_at_ti(tp: ti.template(), x: ti.template(), xd: ti.template(), w, side, xpos):
    """(dy, dz, roll, vy, vz, roll rate) of rail ``side`` of world w at xpos [m, section frame].

    The types.RAIL_* layout the contact call takes: dy, dz of the roll pivot, roll (torsion).
    """
    # Model: tp (V, N_TRACK_PARAMS)
    # Data in: x, xd (W, N_TRACK); w, side (0 left, 1 right), xpos [m]
    v = w % tp.shape[0]
    nv, nl, nt, ns = _sizes(tp, v)
    base = side * (nv + nl + nt)
    a = tp[v, F.T_WAVE] * xpos
    c1 = ti.cos(a)
    s1 = ti.sin(a)
    z, vz = _family_sums(x, xd, w, base, nv, c1, s1)
    y, vy = _family_sums(x, xd, w, base + nv, nl, c1, s1)
    t, vt = _family_sums(x, xd, w, base + nv + nl, nt, c1, s1)
    nb = tp[v, F.T_NORM_B]
    ntor = tp[v, F.T_NORM_T]
    # Data out: vec6
    return vec6(nb * y, nb * z, ntor * t, nb * vy, nb * vz, ntor * vt)


@ti.func
def _rail_at_sleeper(tp: ti.template(), x: ti.template(), xd: ti.template(), w, v, c1, s1):
    """Unnormalised modal sums of both rails at a point a (c1 = cos a, s1 = sin a, a = pi x / L).

    Returns (z, vz, y, vy, roll, roll rate) sums as vec2 (left, right), without the norms.
    """
    nv, nl, nt, ns = _sizes(tp, v)
    nr = nv + nl + nt
    nmax = ti.max(nv, ti.max(nl, nt))
    z = vec2(0.0)
    vz = vec2(0.0)
    y = vec2(0.0)
    vy = vec2(0.0)
    t = vec2(0.0)
    vt = vec2(0.0)
    ck = c1
    sk = s1
    for k in range(nmax):
        for r in ti.static(range(2)):
            if k < nv:
                z[r] += sk * x[w, r * nr + k]
                vz[r] += sk * xd[w, r * nr + k]
            if k < nl:
                y[r] += sk * x[w, r * nr + nv + k]
                vy[r] += sk * xd[w, r * nr + nv + k]
            if k < nt:
                t[r] += sk * x[w, r * nr + nv + nl + k]
                vt[r] += sk * xd[w, r * nr + nv + nl + k]
        c_next = ck * c1 - sk * s1
        sk = sk * c1 + ck * s1
        ck = c_next
    return z, vz, y, vy, t, vt


@ti.func
def pad_law(tp: ti.template(), x: ti.template(), xd: ti.template(), w, v, so, z, vz, y, vy, t, vt):
    """The pads' law at one sleeper: (F_y, F_z, M_x) vec2 (left, right) from the rails' modal fields
    there (z, vz, y, vy, t, vt: vec2 of the unnormalised mode sums and rates) and the sleeper's state
    at offset ``so`` of x, xd (vertical, lateral, roll). Shared by the per-sleeper and the table
    evaluation."""
    nb = tp[v, F.T_NORM_B]
    ntor = tp[v, F.T_NORM_T]
    b = tp[v, F.T_SEAT]
    e = tp[v, F.T_PAD_DEPTH]
    zs = x[w, so + F.SLEEPER_Z]
    ys = x[w, so + F.SLEEPER_Y]
    ts = x[w, so + F.SLEEPER_ROLL]
    vzs = xd[w, so + F.SLEEPER_Z]
    vys = xd[w, so + F.SLEEPER_Y]
    vts = xd[w, so + F.SLEEPER_ROLL]
    fy = vec2(0.0)
    fz = vec2(0.0)
    mx = vec2(0.0)
    for r in ti.static(range(2)):
        sigma = 1.0 - 2.0 * r
        tr = ntor * t[r]
        vtr = ntor * vt[r]
        dz = nb * z[r] - (zs + sigma * b * ts)
        dvz = nb * vz[r] - (vzs + sigma * b * vts)
        dy = nb * y[r] + e * tr - ys
        dvy = nb * vy[r] + e * vtr - vys
        fy[r] = -(tp[v, F.T_KPL] * dy + tp[v, F.T_CPL] * dvy)
        fz[r] = -(tp[v, F.T_KPV] * dz + tp[v, F.T_CPV] * dvz)
        mx[r] = -(tp[v, F.T_KPR] * (tr - ts) + tp[v, F.T_CPR] * (vtr - vts))
    return fy, fz, mx


@ti.func
def pad_force_ti(tp: ti.template(), x: ti.template(), xd: ti.template(), w, i, shift):
    """Pad forces ON BOTH RAILS at sleeper slot i of world w: (F_y, F_z, M_x) as vec2 (left, right).

    Twin of one row of reference.pad_forces_numpy: F_z > 0 is the rail-seat load.
    """
    # Model: tp
    # Data in: x, xd (W, N_TRACK); w, sleeper slot i, support shift d [m]
    v = w % tp.shape[0]
    nv, nl, nt, ns = _sizes(tp, v)
    s_off = 2 * (nv + nl + nt) + 3 * i
    xi = tp[v, F.T_SPACING] * ti.cast(i + 1, ti.f64) - shift
    a = tp[v, F.T_WAVE] * xi
    z, vz, y, vy, t, vt = _rail_at_sleeper(tp, x, xd, w, v, ti.cos(a), ti.sin(a))
    fy, fz, mx = pad_law(tp, x, xd, w, v, s_off, z, vz, y, vy, t, vt)
    # Data out: (fy, fz, mx) vec2 each
    return fy, fz, mx


@ti.func
def _support_accelerations(tp: ti.template(), x: ti.template(), xd: ti.template(), w, v, i, fy, fz, mx,
                           xdd: ti.template()):
    """Accelerations of sleeper slot i and its two ballast blocks, given the pad forces ON THE RAILS
    (fy, fz, mx: vec2 left, right) at that slot."""
    nv, nl, nt, ns = _sizes(tp, v)
    s_off = 2 * (nv + nl + nt)
    b_off = s_off + 3 * ns
    b = tp[v, F.T_SEAT]
    so = s_off + 3 * i
    zs = x[w, so + F.SLEEPER_Z]
    ts = x[w, so + F.SLEEPER_ROLL]
    vzs = xd[w, so + F.SLEEPER_Z]
    vts = xd[w, so + F.SLEEPER_ROLL]
    fz_s = 0.0
    fy_s = 0.0
    mx_s = 0.0
    for r in ti.static(range(2)):
        sigma = 1.0 - 2.0 * r
        bo = b_off + 2 * i + r
        seat = zs + sigma * b * ts
        vseat = vzs + sigma * b * vts
        # ballast on the sleeper at this rail seat
        fb = -(tp[v, F.T_KBV] * (seat - x[w, bo]) + tp[v, F.T_CBV] * (vseat - xd[w, bo]))
        fz_s += -fz[r] + fb
        fy_s += -fy[r]
        mx_s += -(sigma * b * fz[r]) - mx[r] + sigma * b * fb
        # ballast block: sleeper, subgrade, shear to the neighbours under the same rail
        fbal = -fb - (tp[v, F.T_KF] * x[w, bo] + tp[v, F.T_CF] * xd[w, bo])
        kw = tp[v, F.T_KW]
        cw = tp[v, F.T_CW]
        if i > 0:
            fbal -= kw * (x[w, bo] - x[w, bo - 2]) + cw * (xd[w, bo] - xd[w, bo - 2])
        if i < ns - 1:
            fbal += kw * (x[w, bo + 2] - x[w, bo]) + cw * (xd[w, bo + 2] - xd[w, bo])
        xdd[w, bo] = fbal / tp[v, F.T_MB]
    fy_s -= 2.0 * (tp[v, F.T_KBL] * x[w, so + F.SLEEPER_Y] + tp[v, F.T_CBL] * xd[w, so + F.SLEEPER_Y])
    xdd[w, so + F.SLEEPER_Z] = fz_s / tp[v, F.T_MS]
    xdd[w, so + F.SLEEPER_Y] = fy_s / tp[v, F.T_MS]
    xdd[w, so + F.SLEEPER_ROLL] = mx_s / tp[v, F.T_IS]


@ti.func
def _add_point_load_all(tp: ti.template(), w, v, base, c1, s1, load, xdd: ti.template()):
    """The recurrence evaluation's point load: one loop over all families with a branch per family
    and mode (kept as it was, for the side-by-side comparison of the two evaluations)."""
    nv, nl, nt, ns = _sizes(tp, v)
    nmax = ti.max(nv, ti.max(nl, nt))
    gz = tp[v, F.T_NORM_B] * load[1]
    gy = tp[v, F.T_NORM_B] * load[0]
    gt = tp[v, F.T_NORM_T] * load[2]
    ck = c1
    sk = s1
    for k in range(nmax):
        if k < nv:
            xdd[w, base + k] += gz * sk
        if k < nl:
            xdd[w, base + nv + k] += gy * sk
        if k < nt:
            xdd[w, base + nv + nl + k] += gt * sk
        c_next = ck * c1 - sk * s1
        sk = sk * c1 + ck * s1
        ck = c_next


@ti.func
def track_accelerations_ti(
    # Model
    tp: ti.template(),
    # Data in
    x: ti.template(),
    xd: ti.template(),
    loads: ti.template(),
    shift,
    w,
    # Data out
    xdd: ti.template(),
):
    """xdd[w, :] (N_TRACK accelerations) of world w; twin of reference.track_accelerations_numpy.

    tp (V, N_TRACK_PARAMS), row w % V; x, xd, xdd (W, N_TRACK); loads (W, 4, 2, 4) ON THE RAILS,
    columns flexible.LOAD_*; shift: this world's support shift d [m] (a scalar, e.g. shift[w]).
    xdd row w is overwritten.
    """
    v = w % tp.shape[0]
    nv, nl, nt, ns = _sizes(tp, v)
    nr = nv + nl + nt
    s_off = 2 * nr
    b_off = s_off + 3 * ns
    wave = tp[v, F.T_WAVE]
    zeta2 = 2.0 * tp[v, F.T_ZETA]
    # 1. Free rail modes: -omega^2 q - 2 zeta omega q'
    for r in range(2):
        for k in range(nr):
            j = r * nr + k
            om = 0.0
            if k < nv:
                kw = wave * ti.cast(k + 1, ti.f64)
                om = tp[v, F.T_C_V] * kw * kw
            elif k < nv + nl:
                kw = wave * ti.cast(k - nv + 1, ti.f64)
                om = tp[v, F.T_C_L] * kw * kw
            else:
                om = tp[v, F.T_C_T] * wave * ti.cast(k - nv - nl + 1, ti.f64)
            xdd[w, j] = -(om * om) * x[w, j] - (zeta2 * om) * xd[w, j]
    # 2. Wheel-rail loads at the contacts
    for a in range(F.N_WHEELSETS):
        for r in range(2):
            ang = wave * loads[w, a, r, F.LOAD_X]
            load = vec3(loads[w, a, r, F.LOAD_FY], loads[w, a, r, F.LOAD_FZ], loads[w, a, r, F.LOAD_MX])
            _add_point_load_all(tp, w, v, r * nr, ti.cos(ang), ti.sin(ang), load, xdd)
    # 3. Supports, sleeper by sleeper: pads on the rails and the sleeper, ballast, subgrade, shear
    b = tp[v, F.T_SEAT]
    e = tp[v, F.T_PAD_DEPTH]
    for i in range(ns):
        fy, fz, mx = pad_force_ti(tp, x, xd, w, i, shift)
        xi = tp[v, F.T_SPACING] * ti.cast(i + 1, ti.f64) - shift
        ang = wave * xi
        c1 = ti.cos(ang)
        s1 = ti.sin(ang)
        for r in ti.static(range(2)):
            _add_point_load_all(tp, w, v, r * nr, c1, s1, vec3(fy[r], fz[r], mx[r] + e * fy[r]), xdd)
        _support_accelerations(tp, x, xd, w, v, i, fy, fz, mx, xdd)
    # Data out: xdd[w, :]


@ti.func
def _scratch_offsets(nm, ns):
    """(nmb, ncb, tt0, g0) of one section's scratch row of vec4 (flexible.TrackLayout.scratch_blocks).

    nmb = ceil(NM / 4) blocks of four modes, ncb = 2 + ceil(NS / 4) blocks of four table points:
    point j = 4 r + a the wheel load of wheelset a on rail r (blocks 0, 1), j = 8 + i sleeper slot
    i (i < NS; padding points have angle 0, so zero sines). The sine table T[k, j] =
    sin((k + 1) a_j), k < 4 nmb, is stored twice: at k ncb + j // 4 (lanes: four points) and at
    tt0 + j nmb + k // 4 (lanes: four modes). The generalised loads at g0 + (3 r + family)
    (ncb - 1) + jb: block jb = 0 the four wheel loads on rail r, jb = 1 + i // 4 the pads of the
    slots (vertical: norm F_z, lateral: norm F_y, torsion: norm_T (M_x + e F_y) for a pad,
    norm_T M_x for a wheel).
    """
    nmb = (nm + 3) // 4
    ncb = 2 + (ns + 3) // 4
    tt0 = 4 * nmb * ncb
    g0 = tt0 + 4 * ncb * nmb
    return nmb, ncb, tt0, g0


@ti.func
def _rotate(ck, sk, c1, s1):
    """(cos, sin)((k + 2) a) from (cos, sin)((k + 1) a) and (cos, sin) a: the recurrence's step."""
    return ck * c1 - sk * s1, sk * c1 + ck * s1


@ti.func
def _sine_block(scr: ti.template(), w, tt0, nmb, ncb, jb, ang):
    """T[k, 4 jb + c] = sin((k + 1) ang[c]), c < 4, k < 4 nmb: four rotation recurrences side by
    side (the per-sleeper evaluation's recurrence and bits), four modes per loop turn so that both
    orders of the table are stored a vec4 at a time."""
    c1 = ti.cos(ang)
    s1 = ti.sin(ang)
    ck = c1
    sk = s1
    for kb in range(nmb):
        s_0 = sk
        ck, sk = _rotate(ck, sk, c1, s1)
        s_1 = sk
        ck, sk = _rotate(ck, sk, c1, s1)
        s_2 = sk
        ck, sk = _rotate(ck, sk, c1, s1)
        s_3 = sk
        ck, sk = _rotate(ck, sk, c1, s1)
        scr[w, (4 * kb + 0) * ncb + jb] = s_0
        scr[w, (4 * kb + 1) * ncb + jb] = s_1
        scr[w, (4 * kb + 2) * ncb + jb] = s_2
        scr[w, (4 * kb + 3) * ncb + jb] = s_3
        for c in ti.static(range(4)):
            scr[w, tt0 + (4 * jb + c) * nmb + kb] = vec4(s_0[c], s_1[c], s_2[c], s_3[c])


@ti.func
def _rail_fields_block(x: ti.template(), xd: ti.template(), w, off, n, nr, scr: ti.template(), jb, ncb):
    """Unnormalised modal sums of one family at the four table points of block jb: sum_k T[k, j]
    q_k over the n modes at off (left rail) and off + nr (right rail): (left x, left xd, right x,
    right xd), each a vec4 over the points, k ascending (the per-sleeper evaluation's order and
    bits). Only loads in the loop."""
    lx = vec4(0.0)
    lv = vec4(0.0)
    rx = vec4(0.0)
    rv = vec4(0.0)
    for k in range(n):
        sk = scr[w, k * ncb + jb]
        lx += sk * x[w, off + k]
        lv += sk * xd[w, off + k]
        rx += sk * x[w, off + nr + k]
        rv += sk * xd[w, off + nr + k]
    return lx, lv, rx, rv


@ti.func
def _free_term(cw, wave, zeta2, k, family: ti.template(), q, qd):
    """-omega_k^2 q - 2 zeta omega_k q' of mode k (0-based) of a family (the per-sleeper evaluation's
    arithmetic): omega = cw (wave (k + 1))^2 for bending, cw wave (k + 1) for torsion."""
    om = 0.0
    if ti.static(family == F.FAMILY_TORSION):
        om = cw * wave * ti.cast(k + 1, ti.f64)
    else:
        kw = wave * ti.cast(k + 1, ti.f64)
        om = cw * kw * kw
    return -(om * om) * q - (zeta2 * om) * qd


@ti.func
def _modal_loads(tp: ti.template(), x: ti.template(), xd: ti.template(), w, v, off, n, family: ti.template(),
                 scr: ti.template(), xdd: ti.template()):
    """xdd of one family's n modes on both rails (at off and off + NR): the free term, plus the four
    wheel loads, plus the pads of the slots in order (the per-sleeper evaluation's terms and order),
    four modes side by side (independent sums, lanes of a vec4), one store per mode, only loads in
    the inner loops."""
    nv, nl, nt, ns = _sizes(tp, v)
    nm = ti.max(nv, ti.max(nl, nt))
    nr = nv + nl + nt
    nmb, ncb, tt0, g0 = _scratch_offsets(nm, ns)
    wave = tp[v, F.T_WAVE]
    zeta2 = 2.0 * tp[v, F.T_ZETA]
    cw = 0.0
    if ti.static(family == F.FAMILY_VERTICAL):
        cw = tp[v, F.T_C_V]
    elif ti.static(family == F.FAMILY_LATERAL):
        cw = tp[v, F.T_C_L]
    else:
        cw = tp[v, F.T_C_T]
    gl = g0 + family * (ncb - 1)  # the left rail's load blocks of this family
    gr = g0 + (3 + family) * (ncb - 1)
    for kb in range((n + 3) // 4):
        k0 = 4 * kb
        acc_l = vec4(0.0)
        acc_r = vec4(0.0)
        for c in ti.static(range(4)):
            if k0 + c < n:
                acc_l[c] = _free_term(cw, wave, zeta2, k0 + c, family, x[w, off + k0 + c], xd[w, off + k0 + c])
                acc_r[c] = _free_term(cw, wave, zeta2, k0 + c, family, x[w, off + nr + k0 + c],
                                      xd[w, off + nr + k0 + c])
        g_l = scr[w, gl]
        g_r = scr[w, gr]
        for a in ti.static(range(F.N_WHEELSETS)):
            acc_l += g_l[a] * scr[w, tt0 + a * nmb + kb]
            acc_r += g_r[a] * scr[w, tt0 + (4 + a) * nmb + kb]
        for sb in range(ncb - 2):
            g_l = scr[w, gl + 1 + sb]
            g_r = scr[w, gr + 1 + sb]
            for c in ti.static(range(4)):
                i = 4 * sb + c
                if i < ns:
                    sk = scr[w, tt0 + (8 + i) * nmb + kb]
                    acc_l += g_l[c] * sk
                    acc_r += g_r[c] * sk
        for c in ti.static(range(4)):
            if k0 + c < n:
                xdd[w, off + k0 + c] = acc_l[c]
                xdd[w, off + nr + k0 + c] = acc_r[c]


@ti.func
def track_accelerations_tab_ti(
    # Model
    tp: ti.template(),
    # Data in
    x: ti.template(),
    xd: ti.template(),
    loads: ti.template(),
    shift,
    w,
    # Data out
    scr: ti.template(),
    xdd: ti.template(),
):
    """:func:`track_accelerations_ti` by tables: the same xdd[w, :], bit for bit, at lower cost.

    scr (W, flexible.TrackLayout.scratch_blocks) of vec4 is scratch (row w overwritten). The same
    terms in the same order as the per-sleeper evaluation, regrouped so that (a) no loop over the
    modes stores into an array (taichi reloads an ndarray's pointer and shape after every store
    into any array) and (b) four independent sums run side by side as the lanes of a vec4 (the
    loops are latency-bound otherwise): (1) the sine table of the 8 wheel-load points and the NS
    sleeper slots, T[k, j] = sin((k + 1) a_j), by the same rotation recurrence, each sine once per
    step (the per-sleeper evaluation computes each twice, for the pad and for its load); (2) four
    slots at a time the 12 rail fields at the slots (family by family, no branch per mode), then
    slot by slot the pad forces, the sleeper and ballast accelerations and the pads' generalised
    loads; (3) four modes at a time the free term, the wheel loads and the pad loads.
    """
    v = w % tp.shape[0]
    nv, nl, nt, ns = _sizes(tp, v)
    nm = ti.max(nv, ti.max(nl, nt))
    nr = nv + nl + nt
    wave = tp[v, F.T_WAVE]
    nmb, ncb, tt0, g0 = _scratch_offsets(nm, ns)
    nb = tp[v, F.T_NORM_B]
    ntor = tp[v, F.T_NORM_T]
    ls = tp[v, F.T_SPACING]
    # 1. The sine table (the slots move every step: x_i = (i + 1) l_s - d) and the wheel loads' G
    for r in ti.static(range(2)):
        ang = vec4(0.0)
        gz = vec4(0.0)
        gy = vec4(0.0)
        gt = vec4(0.0)
        for a in ti.static(range(F.N_WHEELSETS)):
            ang[a] = wave * loads[w, a, r, F.LOAD_X]
            gz[a] = nb * loads[w, a, r, F.LOAD_FZ]
            gy[a] = nb * loads[w, a, r, F.LOAD_FY]
            gt[a] = ntor * loads[w, a, r, F.LOAD_MX]
        g = g0 + 3 * r * (ncb - 1)
        scr[w, g] = gz
        scr[w, g + (ncb - 1)] = gy
        scr[w, g + 2 * (ncb - 1)] = gt
        _sine_block(scr, w, tt0, nmb, ncb, r, ang)
    for sb in range(ncb - 2):
        ang = vec4(0.0)
        for c in ti.static(range(4)):
            i = 4 * sb + c
            if i < ns:
                ang[c] = wave * (ls * ti.cast(i + 1, ti.f64) - shift)
        _sine_block(scr, w, tt0, nmb, ncb, 2 + sb, ang)
    # 2. Four slots at a time: rail fields; then slot by slot pads, sleeper, ballast, pad loads
    e = tp[v, F.T_PAD_DEPTH]
    s_off = 2 * nr
    for sb in range(ncb - 2):
        zl, vzl, zr, vzr = _rail_fields_block(x, xd, w, 0, nv, nr, scr, 2 + sb, ncb)
        yl, vyl, yr, vyr = _rail_fields_block(x, xd, w, nv, nl, nr, scr, 2 + sb, ncb)
        tl, vtl, trr, vtrr = _rail_fields_block(x, xd, w, nv + nl, nt, nr, scr, 2 + sb, ncb)
        gzl = vec4(0.0)
        gyl = vec4(0.0)
        gtl = vec4(0.0)
        gzr = vec4(0.0)
        gyr = vec4(0.0)
        gtr = vec4(0.0)
        for c in ti.static(range(4)):
            i = 4 * sb + c
            if i < ns:
                z = vec2(zl[c], zr[c])
                vz = vec2(vzl[c], vzr[c])
                y = vec2(yl[c], yr[c])
                vy = vec2(vyl[c], vyr[c])
                t = vec2(tl[c], trr[c])
                vt = vec2(vtl[c], vtrr[c])
                so = s_off + 3 * i
                fy, fz, mx = pad_law(tp, x, xd, w, v, so, z, vz, y, vy, t, vt)
                gzl[c] = nb * fz[0]
                gyl[c] = nb * fy[0]
                gtl[c] = ntor * (mx[0] + e * fy[0])
                gzr[c] = nb * fz[1]
                gyr[c] = nb * fy[1]
                gtr[c] = ntor * (mx[1] + e * fy[1])
                _support_accelerations(tp, x, xd, w, v, i, fy, fz, mx, xdd)
        scr[w, g0 + 1 + sb] = gzl
        scr[w, g0 + (ncb - 1) + 1 + sb] = gyl
        scr[w, g0 + 2 * (ncb - 1) + 1 + sb] = gtl
        scr[w, g0 + 3 * (ncb - 1) + 1 + sb] = gzr
        scr[w, g0 + 4 * (ncb - 1) + 1 + sb] = gyr
        scr[w, g0 + 5 * (ncb - 1) + 1 + sb] = gtr
    # 3. Four modes at a time: free term + wheel loads + pad loads (slots in order), one store each
    _modal_loads(tp, x, xd, w, v, 0, nv, F.FAMILY_VERTICAL, scr, xdd)
    _modal_loads(tp, x, xd, w, v, nv, nl, F.FAMILY_LATERAL, scr, xdd)
    _modal_loads(tp, x, xd, w, v, nv + nl, nt, F.FAMILY_TORSION, scr, xdd)
    # Data out: xdd[w, :], scr[w, :] (scratch)


@ti.func
def shift_supports_ti(tp: ti.template(), arr: ti.template(), w, n):
    """Move the sleeper and ballast slots of arr[w, :] back by n >= 0 bays (new i = old i + n, the
    last n slots zero); twin of reference.shift_supports_numpy. Call on X, V and A_{n-1}."""
    # Model: tp
    # Data in: w, n (bays passed since the last call)
    # Data out: arr (W, N_TRACK), row w in place (safe: slot i reads slot i + n >= i, not yet written)
    v = w % tp.shape[0]
    nv, nl, nt, ns = _sizes(tp, v)
    s_off = 2 * (nv + nl + nt)
    b_off = s_off + 3 * ns
    for i in range(ns):
        src = i + n
        for c in ti.static(range(3)):
            val = 0.0
            if src < ns:
                val = arr[w, s_off + 3 * src + c]
            arr[w, s_off + 3 * i + c] = val
        for r in ti.static(range(2)):
            val = 0.0
            if src < ns:
                val = arr[w, b_off + 2 * src + r]
            arr[w, b_off + 2 * i + r] = val


@ti.func
def rail_roll_moment_ti(force_y, force_z, contact_y, contact_z, pivot_y, pivot_z):
    """M_x about the rail's roll pivot of a force (F_y, F_z) ON THE RAIL at (y, z); track axes."""
    # Model: -
    # Data in: force on the rail [N], contact point and pivot [m] (track frame)
    # Data out: M_x [N m]
    return (contact_y - pivot_y) * force_z - (contact_z - pivot_z) * force_y


# --------------------------------------------------------------------------------------------------
# Thin kernels (tests, diagnostics, timing) and NumPy-in / NumPy-out wrappers


@ti.kernel
def kernel_track_accelerations(
    # Model
    tp: ti.types.ndarray(dtype=ti.f64, ndim=2),
    # Data in
    x: ti.types.ndarray(dtype=ti.f64, ndim=2),
    xd: ti.types.ndarray(dtype=ti.f64, ndim=2),
    loads: ti.types.ndarray(dtype=ti.f64, ndim=4),
    shift: ti.types.ndarray(dtype=ti.f64, ndim=1),
    # Data out
    xdd: ti.types.ndarray(dtype=ti.f64, ndim=2),
):
    for w in range(x.shape[0]):  # parallel over worlds
        track_accelerations_ti(tp, x, xd, loads, shift[w], w, xdd)


@ti.kernel
def kernel_track_accelerations_tab(
    # Model
    tp: ti.types.ndarray(dtype=ti.f64, ndim=2),
    # Data in
    x: ti.types.ndarray(dtype=ti.f64, ndim=2),
    xd: ti.types.ndarray(dtype=ti.f64, ndim=2),
    loads: ti.types.ndarray(dtype=ti.f64, ndim=4),
    shift: ti.types.ndarray(dtype=ti.f64, ndim=1),
    # Data out
    scr: ti.types.ndarray(dtype=vec4, ndim=2),
    xdd: ti.types.ndarray(dtype=ti.f64, ndim=2),
):
    for w in range(x.shape[0]):  # parallel over worlds
        track_accelerations_tab_ti(tp, x, xd, loads, shift[w], w, scr, xdd)


@ti.kernel
def kernel_rail_state_at(
    # Model
    tp: ti.types.ndarray(dtype=ti.f64, ndim=2),
    # Data in
    x: ti.types.ndarray(dtype=ti.f64, ndim=2),
    xd: ti.types.ndarray(dtype=ti.f64, ndim=2),
    xpos: ti.types.ndarray(dtype=ti.f64, ndim=3),
    # Data out
    out: ti.types.ndarray(dtype=ti.f64, ndim=4),
):
    for w in range(x.shape[0]):
        for a in range(F.N_WHEELSETS):
            for r in range(2):
                rs = rail_state_at_ti(tp, x, xd, w, r, xpos[w, a, r])
                for c in ti.static(range(6)):
                    out[w, a, r, c] = rs[c]


@ti.kernel
def kernel_shift_supports(
    # Model
    tp: ti.types.ndarray(dtype=ti.f64, ndim=2),
    # Data in
    n_bays: ti.types.ndarray(dtype=ti.i32, ndim=1),
    # Data out
    arr: ti.types.ndarray(dtype=ti.f64, ndim=2),
):
    for w in range(arr.shape[0]):
        shift_supports_ti(tp, arr, w, n_bays[w])


@ti.kernel
def kernel_step_track(
    # Model
    tp: ti.types.ndarray(dtype=ti.f64, ndim=2),
    dt: ti.f64,
    # Data in
    loads: ti.types.ndarray(dtype=ti.f64, ndim=4),
    n_steps: ti.i32,
    first: ti.i32,
    # Data out (state, updated in place): X, V, A_{n-1}, [speed, distance s]; scratch A_n and the
    # table evaluation's scratch; history
    x: ti.types.ndarray(dtype=ti.f64, ndim=2),
    v: ti.types.ndarray(dtype=ti.f64, ndim=2),
    a_prev: ti.types.ndarray(dtype=ti.f64, ndim=2),
    motion: ti.types.ndarray(dtype=ti.f64, ndim=2),
    acc: ti.types.ndarray(dtype=ti.f64, ndim=2),
    scr: ti.types.ndarray(dtype=vec4, ndim=2),
    hist: ti.types.ndarray(dtype=ti.f64, ndim=3),
):
    """W tracks under constant loads, the section moving at motion[w, 0]: n_steps Zhai steps per launch.

    motion[w] = [speed m/s, distance s m] (s updated). scr (W, scratch_blocks) vec4: the table evaluation
    (track_accelerations_tab_ti); a (1, 1) scr selects the recurrence evaluation
    (track_accelerations_ti), which gives the same bits.

    The pattern of the fused time loop: A_n = f(X_n, V_n, d_n); Zhai update; s += V dt; relabel
    the supports when floor(s / l_s) grew. hist[w, k, H_*] records X_n's rail state under wheelset
    0 and the largest rail-seat load within PAD_SEARCH slots of it, per side, for the first
    hist.shape[1] steps.
    """
    for w in range(x.shape[0]):  # parallel over worlds
        row = w % tp.shape[0]
        ls = tp[row, F.T_SPACING]
        ns = ti.cast(tp[row, F.T_NS], ti.i32)
        n_dof = x.shape[1]
        for k in range(n_steps):  # serial time loop
            p = 0.5
            f = 0.5
            if first != 0 and k == 0:
                p = 0.0
                f = 0.0
            bays = ti.floor(motion[w, 1] / ls)
            d = motion[w, 1] - bays * ls
            if scr.shape[1] > 1:
                track_accelerations_tab_ti(tp, x, v, loads, d, w, scr, acc)
            else:
                track_accelerations_ti(tp, x, v, loads, d, w, acc)
            # history of X_n (the first hist.shape[1] steps: time_per_step keeps one)
            if k < hist.shape[1]:
                x0 = loads[w, 0, 0, F.LOAD_X]
                left = rail_state_at_ti(tp, x, v, w, 0, x0)
                right = rail_state_at_ti(tp, x, v, w, 1, loads[w, 0, 1, F.LOAD_X])
                hist[w, k, H_DZ_LEFT] = left[1]
                hist[w, k, H_DZ_RIGHT] = right[1]
                hist[w, k, H_DY_LEFT] = left[0]
                hist[w, k, H_ROLL_LEFT] = left[2]
                centre = ti.cast(ti.round((x0 + d) / ls), ti.i32) - 1
                pad = vec2(-1e30)
                for i in range(ti.max(centre - PAD_SEARCH, 0), ti.min(centre + PAD_SEARCH + 1, ns)):
                    fy, fz, mx = pad_force_ti(tp, x, v, w, i, d)
                    pad = ti.max(pad, fz)
                hist[w, k, H_PAD_LEFT] = pad[0]
                hist[w, k, H_PAD_RIGHT] = pad[1]
            # Zhai update
            for j in range(n_dof):
                a = acc[w, j]
                ap = a_prev[w, j]
                if first != 0 and k == 0:
                    ap = a
                x_new, v_new = zhai_update(x[w, j], v[w, j], a, ap, dt, p, f)
                x[w, j] = x_new
                v[w, j] = v_new
                a_prev[w, j] = a
            motion[w, 1] += motion[w, 0] * dt
            moved = ti.cast(ti.floor(motion[w, 1] / ls) - bays, ti.i32)
            if moved > 0:
                shift_supports_ti(tp, x, w, moved)
                shift_supports_ti(tp, v, w, moved)
                shift_supports_ti(tp, a_prev, w, moved)


def _c(arr, dtype=np.float64):
    return np.ascontiguousarray(np.asarray(arr, dtype=dtype))


def _scratch(tp, n_rows, tables):
    """The table evaluation's scratch (n_rows, scratch_blocks) of vec4, or the (1, 1) that selects
    the recurrence evaluation."""
    if not tables:
        return np.zeros((1, 1, 4))
    return np.zeros((n_rows, F.layout_of(tp).scratch_blocks, 4))


def track_accelerations_taichi(tp, state, state_dot, loads=None, shift=None, *, tables=True):
    """Taichi evaluation with the signature and result of reference.track_accelerations_numpy.

    tables: the table evaluation of the time loop (track_accelerations_tab_ti, default) or the
    per-sleeper recurrence (track_accelerations_ti); the two give the same bits.
    """
    _runtime.ensure_initialized()
    tp, state, state_dot, loads, shift = R.prepare_inputs(tp, state, state_dot, loads, shift)
    out = np.zeros_like(state)
    if tables:
        kernel_track_accelerations_tab(_c(tp), _c(state), _c(state_dot), _c(loads), _c(shift),
                                       _scratch(tp, state.shape[0], True), out)
    else:
        kernel_track_accelerations(_c(tp), _c(state), _c(state_dot), _c(loads), _c(shift), out)
    return out


def rail_state_at_taichi(tp, state, state_dot, x):
    """Taichi evaluation with the signature and result of reference.rail_state_at."""
    _runtime.ensure_initialized()
    tp, state, state_dot, _, _ = R.prepare_inputs(tp, state, state_dot)
    w = state.shape[0]
    x = np.asarray(x, dtype=np.float64)
    if x.shape == (w, F.N_WHEELSETS):
        x = np.repeat(x[:, :, None], 2, axis=2)
    x = R._check("x", x, (w, F.N_WHEELSETS, 2))
    out = np.zeros((w, F.N_WHEELSETS, 2, 6))
    kernel_rail_state_at(_c(tp), _c(state), _c(state_dot), _c(x), out)
    return out


def shift_supports_taichi(tp, arr, n_bays):
    """Taichi evaluation of reference.shift_supports_numpy (returns a new array)."""
    _runtime.ensure_initialized()
    arr = np.array(arr, dtype=np.float64)
    n_bays = _c(np.broadcast_to(np.asarray(n_bays), (arr.shape[0],)), np.int32)
    kernel_shift_supports(_c(tp), n_bays, arr)
    return arr


def step_track_taichi(tp, state, state_dot, a_prev, loads, dt, n_steps, *, speed, distance, first, tables=True,
                      history=True):
    """Run :func:`kernel_step_track`; returns (x, v, a_prev, distance, hist) (inputs not modified).

    speed, distance: (W,) or scalars [m/s, m]; hist (W, n_steps, H_NCOL); tables: the table
    evaluation of the right-hand side (default) or the per-sleeper recurrence (same bits);
    history=False records only the first step (timing: the history's rail-seat search costs about
    as much as a fifth of the section's right-hand side).
    """
    _runtime.ensure_initialized()
    tp, state, state_dot, loads, _ = R.prepare_inputs(tp, state, state_dot, loads)
    w = state.shape[0]
    x = state.copy()
    v = state_dot.copy()
    ap = np.array(np.broadcast_to(np.asarray(a_prev, dtype=np.float64), x.shape))
    motion = np.zeros((w, 2))
    motion[:, 0] = np.broadcast_to(np.asarray(speed, dtype=np.float64), (w,))
    motion[:, 1] = np.broadcast_to(np.asarray(distance, dtype=np.float64), (w,))
    acc = np.zeros_like(x)
    hist = np.zeros((w, int(n_steps) if history else 1, H_NCOL))
    n_steps, first = int(n_steps), int(bool(first))
    kernel_step_track(_c(tp), float(dt), _c(loads), n_steps, first, x, v, ap, motion, acc, _scratch(tp, w, tables), hist)
    return x, v, ap, motion[:, 1].copy(), hist


def time_per_step(params=None, n_steps=2000, repeats=3, *, tables=True, cpu=False):
    """Best wall time per step [s] of one world stepping ``n_steps`` in one launch (after a warm-up):
    the right-hand side, Zhai's update and the relabelling of one section (no history, no rail-state
    probes); tables: the table evaluation (default) or the per-sleeper recurrence; cpu: the process
    CPU time instead of the wall time (one world runs on one thread; on a shared machine the CPU
    time is the better estimate of the cost on an idle one)."""
    params = params or F.TrackParameters()
    tp = F.pack_track(params)
    n = params.layout.n_dof
    loads = np.zeros((1, F.N_WHEELSETS, 2, F.LOAD_NCOL))
    loads[0, :, :, F.LOAD_X] = F.section_positions(params, [10.0, 7.5, -7.5, -10.0])[:, None]
    loads[0, :, :, F.LOAD_FZ] = -70e3
    z = np.zeros((1, n))
    kw = dict(speed=27.8, distance=0.0, first=True, tables=tables, history=False)
    step_track_taichi(tp, z, z, z, loads, 1e-4, 10, **kw)
    best = np.inf
    clock = time.process_time if cpu else time.perf_counter
    for _ in range(repeats):
        t0 = clock()
        step_track_taichi(tp, z, z, z, loads, 1e-4, n_steps, **kw)
        best = min(best, (clock() - t0) / n_steps)
    return best


__all__ = [
    "H_NCOL",
    "kernel_rail_state_at",
    "kernel_shift_supports",
    "kernel_step_track",
    "kernel_track_accelerations",
    "kernel_track_accelerations_tab",
    "pad_force_ti",
    "rail_roll_moment_ti",
    "rail_state_at_ti",
    "rail_state_at_taichi",
    "shift_supports_taichi",
    "shift_supports_ti",
    "step_track_taichi",
    "time_per_step",
    "track_accelerations_taichi",
    "track_accelerations_tab_ti",
    "track_accelerations_ti",
]

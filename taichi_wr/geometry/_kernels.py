"""Taichi kernels of the multi-point contact search (f64).

The per-wheel building blocks are ``@ti.func`` so that the later dynamics kernel can call them
inside its own time loop at a given pose (lateral, vertical, roll, yaw) with given rail
displacements, without the roll iteration:

* :func:`tracing_point` - eq 3-5 for one wheel point;
* :func:`rail_height` - Hermite lookup of the rail table;
* :func:`point_gap` - distance function dz of wheel point i (eq 8);
* :func:`side_minimum` - refined dmin of one wheel (eq 7);
* :func:`side_contacts` - extreme points and multi-point criteria (eq 10-19), writing up to
  MAX_CONTACTS contacts per wheel into fixed-size outputs.

:func:`kernel_static_contact` is the batched static kernel: the outer loop over poses runs in
parallel, everything per pose is serial (deterministic). It mirrors
:mod:`taichi_wr.geometry.reference` line by line; tests compare the two.
"""

# No "from __future__ import annotations": Taichi reads the annotations as objects.

import taichi as ti

from taichi_wr.geometry._common import (
    BIG,
    C_ANGLE,
    C_GAP,
    C_INDEX,
    C_RADIUS,
    C_RAIL_CURV,
    C_RAIL_Q,
    C_RAIL_Z,
    C_WHEEL_CURV,
    C_WHEEL_SLOPE,
    C_WHEEL_U,
    C_X,
    C_Y,
    C_Z,
    MAX_CONTACTS,
    P_ITER,
    P_RESID,
    P_ROLL,
    P_STATUS,
    P_ZC,
    S_C1,
    S_DMIN,
    S_NCONT,
    S_OVERFLOW,
    STATUS_NO_BRACKET,
    STATUS_NO_CONTACT,
    STATUS_NOT_CONVERGED,
    STATUS_OK,
)
from taichi_wr.layout import (
    GRID_DQ,
    GRID_N,
    GRID_Q0,
    RAIL_CURV,
    RAIL_DZDQ,
    RAIL_Z,
    WHEEL_CURV,
    WHEEL_ETA,
    WHEEL_R,
    WHEEL_SLOPE,
    WHEEL_TAND,
    WHEEL_U,
)

_NDF = ti.types.ndarray(dtype=ti.f64)


@ti.func
def side_sign(k: ti.i32) -> ti.f64:
    """+1 for the left side (k = 0), -1 for the right side."""
    return 1.0 - 2.0 * ti.cast(k, ti.f64)


@ti.func
def axle_direction(roll: ti.f64, yaw: ti.f64):
    """Direction cosines (lx, ly, lz) of the axle at roll theta and yaw psi (eq 3)."""
    return ti.Vector([-ti.cos(roll) * ti.sin(yaw), ti.cos(roll) * ti.cos(yaw), ti.sin(roll)])


@ti.func
def tracing_point(eta: ti.f64, radius: ti.f64, tand: ti.f64, axle: ti.template()):
    """Eq 4-5: offset (px, py, pz) of the candidate contact point of one wheel circle, and ok.

    ``axle`` is :func:`axle_direction` of the pose (hoisted: one sin/cos per pose, not per point).
    """
    lx = axle[0]
    ly = axle[1]
    lz = axle[2]
    s2 = ly * ly + lz * lz
    arg = s2 - tand * tand * lx * lx
    ok = arg >= 0.0
    a0 = eta - radius * tand * lx * lx / s2
    b0 = radius * ti.sqrt(ti.max(arg, 0.0)) / s2
    px = lx * (eta + radius * tand)
    py = ly * a0 + lz * b0
    pz = lz * a0 - ly * b0
    return px, py, pz, ok


@ti.func
def rail_height(rail: ti.template(), grid: ti.template(), p: ti.i32, k: ti.i32, q: ti.f64):
    """Hermite lookup of the rail table of profile set p, side k at outward position q.

    Returns (z, dz/dq, curvature, inside).
    """
    q0 = grid[p, k, GRID_Q0]
    dq = grid[p, k, GRID_DQ]
    nv = ti.cast(grid[p, k, GRID_N], ti.i32)
    s = (q - q0) / dq
    inside = (s >= 0.0) and (s <= ti.cast(nv - 1, ti.f64))
    j = ti.min(ti.max(ti.cast(ti.floor(s), ti.i32), 0), nv - 2)
    t = 0.0
    if inside:
        t = s - ti.cast(j, ti.f64)
    z0 = rail[p, k, j, RAIL_Z]
    z1 = rail[p, k, j + 1, RAIL_Z]
    m0 = rail[p, k, j, RAIL_DZDQ] * dq
    m1 = rail[p, k, j + 1, RAIL_DZDQ] * dq
    t2 = t * t
    t3 = t2 * t
    z = (2 * t3 - 3 * t2 + 1) * z0 + (t3 - 2 * t2 + t) * m0 + (-2 * t3 + 3 * t2) * z1 + (t3 - t2) * m1
    dz = ((6 * t2 - 6 * t) * z0 + (3 * t2 - 4 * t + 1) * m0 + (-6 * t2 + 6 * t) * z1 + (3 * t2 - 2 * t) * m1) / dq
    curv = (1 - t) * rail[p, k, j, RAIL_CURV] + t * rail[p, k, j + 1, RAIL_CURV]
    return z, dz, curv, inside


@ti.func
def point_gap(
    wheel: ti.template(),
    rail: ti.template(),
    grid: ti.template(),
    p: ti.i32,
    k: ti.i32,
    i: ti.i32,
    y: ti.f64,
    zc: ti.f64,
    axle: ti.template(),
    rail_dy: ti.f64,
    rail_dz: ti.f64,
) -> ti.f64:
    """Distance function dz of wheel point i of side k at a pose (eq 8); BIG where no rail below."""
    px, py, pz, ok = tracing_point(wheel[p, k, i, WHEEL_ETA], wheel[p, k, i, WHEEL_R], wheel[p, k, i, WHEEL_TAND], axle)
    zr, dzdq, curv, inside = rail_height(rail, grid, p, k, side_sign(k) * (y + py - rail_dy))
    gap = BIG
    if ok and inside:
        gap = zc + pz - (zr + rail_dz)
    return gap


@ti.func
def side_minimum(
    wheel: ti.template(),
    rail: ti.template(),
    grid: ti.template(),
    p: ti.i32,
    k: ti.i32,
    y: ti.f64,
    zc: ti.f64,
    roll: ti.f64,
    yaw: ti.f64,
    rail_dy: ti.f64,
    rail_dz: ti.f64,
):
    """Refined minimum of the distance function of one wheel: (dmin, index, t) (eq 7)."""
    axle = axle_direction(roll, yaw)
    n = wheel.shape[2]
    d_prev = BIG
    best = BIG
    best_i = 0
    best_left = BIG
    best_right = BIG
    for i in range(n):
        g = point_gap(wheel, rail, grid, p, k, i, y, zc, axle, rail_dy, rail_dz)
        if i == best_i + 1:
            best_right = g
        if g < best:
            best = g
            best_i = i
            best_left = d_prev
            best_right = BIG
        d_prev = g
    dmin = best
    t = 0.0
    den = best_left - 2.0 * best + best_right
    if best_i > 0 and best_i < n - 1 and best_left < BIG and best_right < BIG and den > 0.0:
        t = 0.5 * (best_left - best_right) / den
        dmin = best - 0.125 * (best_left - best_right) ** 2 / den
    return dmin, best_i, t


@ti.func
def write_contact(
    wheel: ti.template(),
    rail: ti.template(),
    grid: ti.template(),
    contact_out: ti.template(),
    b: ti.i32,
    p: ti.i32,
    k: ti.i32,
    slot: ti.i32,
    i: ti.i32,
    t: ti.f64,
    gap: ti.f64,
    y: ti.f64,
    zc_final: ti.f64,
    roll: ti.f64,
    yaw: ti.f64,
    rail_dy: ti.f64,
    rail_dz: ti.f64,
):
    """Evaluate wheel point i + t (linear interpolation of the wheel table) and store a contact."""
    n = wheel.shape[2]
    j = i + 1
    if t < 0.0:
        j = i - 1
    j = ti.min(ti.max(j, 0), n - 1)
    w = ti.abs(t)
    eta = (1 - w) * wheel[p, k, i, WHEEL_ETA] + w * wheel[p, k, j, WHEEL_ETA]
    radius = (1 - w) * wheel[p, k, i, WHEEL_R] + w * wheel[p, k, j, WHEEL_R]
    tand = (1 - w) * wheel[p, k, i, WHEEL_TAND] + w * wheel[p, k, j, WHEEL_TAND]
    px, py, pz, ok = tracing_point(eta, radius, tand, axle_direction(roll, yaw))
    sign = side_sign(k)
    yt = y + py
    q = sign * (yt - rail_dy)
    zr, dzdq, rcurv, inside = rail_height(rail, grid, p, k, q)
    contact_out[b, k, slot, C_WHEEL_U] = (1 - w) * wheel[p, k, i, WHEEL_U] + w * wheel[p, k, j, WHEEL_U]
    contact_out[b, k, slot, C_RAIL_Q] = q
    contact_out[b, k, slot, C_RAIL_Z] = zr + rail_dz
    contact_out[b, k, slot, C_X] = px
    contact_out[b, k, slot, C_Y] = yt
    contact_out[b, k, slot, C_Z] = zc_final + pz
    contact_out[b, k, slot, C_RADIUS] = radius
    contact_out[b, k, slot, C_ANGLE] = ti.atan2(sign * dzdq, 1.0)
    contact_out[b, k, slot, C_GAP] = gap
    contact_out[b, k, slot, C_WHEEL_CURV] = (1 - w) * wheel[p, k, i, WHEEL_CURV] + w * wheel[p, k, j, WHEEL_CURV]
    contact_out[b, k, slot, C_RAIL_CURV] = rcurv
    contact_out[b, k, slot, C_WHEEL_SLOPE] = (1 - w) * wheel[p, k, i, WHEEL_SLOPE] + w * wheel[p, k, j, WHEEL_SLOPE]
    contact_out[b, k, slot, C_INDEX] = ti.cast(i, ti.f64) + t


@ti.func
def close_cluster(
    wheel: ti.template(),
    rail: ti.template(),
    grid: ti.template(),
    contact_out: ti.template(),
    b: ti.i32,
    p: ti.i32,
    k: ti.i32,
    count: ti.i32,
    i: ti.i32,
    t: ti.f64,
    gap: ti.f64,
    y: ti.f64,
    zc_final: ti.f64,
    roll: ti.f64,
    yaw: ti.f64,
    rail_dy: ti.f64,
    rail_dz: ti.f64,
):
    """Store a finished cluster; beyond MAX_CONTACTS drop the shallowest. Returns (count, overflow)."""
    overflow = 0
    slot = count
    if count >= MAX_CONTACTS:
        overflow = 1
        slot = -1
        worst = 0
        for c in range(MAX_CONTACTS):
            if contact_out[b, k, c, C_GAP] > contact_out[b, k, worst, C_GAP]:
                worst = c
        if gap < contact_out[b, k, worst, C_GAP]:
            # Shift the later contacts down one slot to keep lateral order, then append.
            for c in range(MAX_CONTACTS - 1):
                if c >= worst:
                    for col in ti.static(range(13)):
                        contact_out[b, k, c, col] = contact_out[b, k, c + 1, col]
            slot = MAX_CONTACTS - 1
    else:
        count += 1
    if slot >= 0:
        write_contact(wheel, rail, grid, contact_out, b, p, k, slot, i, t, gap, y, zc_final, roll, yaw, rail_dy, rail_dz)
    return count, overflow


@ti.func
def side_contacts(
    wheel: ti.template(),
    rail: ti.template(),
    grid: ti.template(),
    contact_out: ti.template(),
    b: ti.i32,
    p: ti.i32,
    k: ti.i32,
    y: ti.f64,
    zc0: ti.f64,
    dmin: ti.f64,
    zc_final: ti.f64,
    roll: ti.f64,
    yaw: ti.f64,
    rail_dy: ti.f64,
    rail_dz: ti.f64,
    approach: ti.f64,
    eps_s: ti.f64,
):
    """Extreme points and multi-point criteria (eq 10-19) of one wheel in one streaming pass.

    Gaps are dz_i(zc0) - dmin. A local minimum (gap_i <= gap_{i-1}, gap_i < gap_{i+1}) is a
    candidate when its parabola-refined gap is <= approach (eq 12). Consecutive candidates are
    separate contacts when the largest gap between them exceeds gap + penetration of both (eq 18)
    or when the wheel slopes differ by eps_s or more (eq 19, against the cluster's deepest
    member); otherwise they merge, and the deepest member represents the cluster.

    Returns (number of contacts, overflow flag).
    """
    axle = axle_direction(roll, yaw)
    n = wheel.shape[2]
    count = 0
    overflow = 0
    have = 0
    rep_i = 0
    rep_t = 0.0
    rep_gap = 0.0
    rep_slope = 0.0
    prev_gap = 0.0
    hump = -BIG
    g_prev2 = BIG
    g_prev = BIG
    # Steps 0..n-1 read point gaps; step s >= 1 examines point s - 1; step n + 1 closes the last cluster.
    for step in range(n + 2):
        g_cur = BIG
        if step < n:
            g_cur = point_gap(wheel, rail, grid, p, k, step, y, zc0, axle, rail_dy, rail_dz)
            if g_cur < BIG:
                g_cur -= dmin
        close_now = 0
        new_i = 0
        new_t = 0.0
        new_gap = 0.0
        new_slope = 0.0
        if step == n + 1:
            close_now = have
        elif step >= 1:
            i = step - 1
            # Minimum test for point i with its neighbours g_prev2 (i - 1) and g_cur (i + 1).
            left_ok = (i == 0) or (g_prev <= g_prev2)
            right_ok = (i == n - 1) or (g_prev < g_cur)
            is_candidate = 0
            t = 0.0
            gref = g_prev
            if left_ok and right_ok and g_prev < BIG:
                den = g_prev2 - 2.0 * g_prev + g_cur
                if i > 0 and i < n - 1 and g_prev2 < BIG and g_cur < BIG and den > 0.0:
                    t = 0.5 * (g_prev2 - g_cur) / den
                    gref = g_prev - 0.125 * (g_prev2 - g_cur) ** 2 / den
                if gref <= approach:
                    is_candidate = 1
            if is_candidate == 1:
                j = i + 1
                if t < 0.0:
                    j = i - 1
                j = ti.min(ti.max(j, 0), n - 1)
                w = ti.abs(t)
                slope = (1 - w) * wheel[p, k, i, WHEEL_SLOPE] + w * wheel[p, k, j, WHEEL_SLOPE]
                if have == 0:
                    have = 1
                    rep_i, rep_t, rep_gap, rep_slope = i, t, gref, slope
                else:
                    sep18 = (hump > prev_gap + (approach - prev_gap)) and (hump > gref + (approach - gref))
                    sep19 = ti.abs(slope - rep_slope) >= eps_s
                    if sep18 or sep19:
                        close_now = 1
                        new_i, new_t, new_gap, new_slope = i, t, gref, slope
                    elif gref < rep_gap:
                        rep_i, rep_t, rep_gap, rep_slope = i, t, gref, slope
                prev_gap = gref
                hump = -BIG
            else:
                hump = ti.max(hump, g_prev)
        if close_now == 1:
            count, ov = close_cluster(
                wheel, rail, grid, contact_out, b, p, k, count, rep_i, rep_t, rep_gap, y, zc_final, roll, yaw, rail_dy, rail_dz
            )
            overflow = ti.max(overflow, ov)
            rep_i, rep_t, rep_gap, rep_slope = new_i, new_t, new_gap, new_slope
        g_prev2 = g_prev
        g_prev = g_cur
    return count, overflow


@ti.func
def roll_residual(
    wheel: ti.template(), rail: ti.template(), grid: ti.template(), p: ti.i32, y: ti.f64, zc0: ti.f64, roll: ti.f64, yaw: ti.f64
):
    """dmin_left - dmin_right at a roll angle (eq 6), with each side's (dmin, index, t)."""
    d = ti.Vector([0.0, 0.0])
    idx = ti.Vector([0, 0])
    frac = ti.Vector([0.0, 0.0])
    for k in range(2):
        dk, ik, tk = side_minimum(wheel, rail, grid, p, k, y, zc0, roll, yaw, 0.0, 0.0)
        d[k] = dk
        idx[k] = ik
        frac[k] = tk
    return d[0] - d[1], d, idx, frac


@ti.kernel
def kernel_static_contact(
    # Params:
    wheel: _NDF,  # (P, 2, n, 6)
    rail: _NDF,  # (P, 2, nt, 3)
    grid: _NDF,  # (P, 2, 3)
    zc0_in: ti.f64,
    eps_t: ti.f64,
    eps_s: ti.f64,
    roll_bracket: ti.f64,
    max_iter: ti.i32,
    single_point: ti.i32,
    store_distance: ti.i32,
    prescribed_roll: ti.i32,
    roll_value: ti.f64,
    # State in:
    y_in: _NDF,  # (B,)
    yaw_in: _NDF,  # (B,)
    approach_in: _NDF,  # (A,) broadcast as b % A
    # State out:
    pose_out: _NDF,  # (B, 5)
    side_out: _NDF,  # (B, 2, 4)
    contact_out: _NDF,  # (B, 2, MAX_CONTACTS, 13)
    distance_out: _NDF,  # (B, 2, n) or (1, 1, 1) when store_distance == 0
    distance_y_out: _NDF,  # same shape as distance_out
):
    n_sets = wheel.shape[0]
    n_app = approach_in.shape[0]
    for b in range(y_in.shape[0]):
        p = b % n_sets
        y = y_in[b]
        yaw = yaw_in[b]
        approach = approach_in[b % n_app]
        zc0 = zc0_in
        status = STATUS_OK
        lo = -roll_bracket
        hi = roll_bracket
        f_lo = 0.0
        f_hi = 0.0
        no_left = 0
        no_right = 0
        bracketed = False
        # Bracket the root; widen 0.05 -> 0.1 -> 0.2 rad when the ends do not bracket it.
        for attempt in range(3):
            if prescribed_roll == 0 and (attempt == 0 or not bracketed):
                if attempt > 0:
                    lo *= 2.0
                    hi *= 2.0
                no_left = 1
                no_right = 1
                for e in range(2):
                    th_e = lo
                    if e == 1:
                        th_e = hi
                    fe, de, ie, te = roll_residual(wheel, rail, grid, p, y, zc0, th_e, yaw)
                    if de[0] < BIG:
                        no_left = 0
                    if de[1] < BIG:
                        no_right = 0
                    if e == 0:
                        f_lo = fe
                    else:
                        f_hi = fe
                bracketed = f_lo <= 0.0 and f_hi >= 0.0
        if not bracketed:
            status = STATUS_NO_BRACKET
        if no_left == 1 or no_right == 1:
            status = STATUS_NO_CONTACT
        theta = hi
        resid = ti.abs(f_hi)
        if ti.abs(f_lo) <= ti.abs(f_hi):
            theta = lo
            resid = ti.abs(f_lo)
        done = (not bracketed) or (resid <= eps_t)
        if prescribed_roll == 1:
            # Prescribed roll: no iteration; both wheels are lowered by the mean of their dmin.
            status = STATUS_OK
            theta = roll_value
            done = True
        iters = 0
        last_side = 0
        width_ref = hi - lo
        for it in range(max_iter):
            if not done:
                iters += 1
                denom = f_hi - f_lo
                cand = 0.5 * (lo + hi)
                safe = ti.abs(denom) > 0.0
                if safe:
                    cand = (lo * f_hi - hi * f_lo) / denom
                bisect = (not safe) or (not (cand > lo)) or (not (cand < hi)) or (ti.abs(f_lo) >= BIG * 0.5) or (
                    ti.abs(f_hi) >= BIG * 0.5
                )
                if it % 3 == 2:
                    if hi - lo > 0.5 * width_ref:
                        bisect = True
                    width_ref = hi - lo
                th = cand
                if bisect:
                    th = 0.5 * (lo + hi)
                fv, dv, iv, tv = roll_residual(wheel, rail, grid, p, y, zc0, th, yaw)
                theta = th
                resid = ti.abs(fv)
                if resid <= eps_t:
                    done = True
                else:
                    if fv > 0.0:
                        if last_side == 1 and not bisect:
                            f_lo *= 0.5
                        hi = th
                        f_hi = fv
                        last_side = 1
                    else:
                        if last_side == -1 and not bisect:
                            f_hi *= 0.5
                        lo = th
                        f_lo = fv
                        last_side = -1
                    if hi - lo <= 1e-15:
                        done = True
        f_fin, d_fin, i_fin, t_fin = roll_residual(wheel, rail, grid, p, y, zc0, theta, yaw)
        if prescribed_roll == 1:
            resid = ti.abs(f_fin)
            if d_fin[0] >= BIG or d_fin[1] >= BIG:
                status = STATUS_NO_CONTACT
        elif status == STATUS_OK and resid > eps_t:
            status = STATUS_NOT_CONVERGED
        dl = d_fin[0]
        dr = d_fin[1]
        zc = zc0 - 0.5 * (dl + dr)
        pose_out[b, P_ROLL] = theta
        pose_out[b, P_ZC] = zc
        pose_out[b, P_STATUS] = ti.cast(status, ti.f64)
        pose_out[b, P_ITER] = ti.cast(iters, ti.f64)
        pose_out[b, P_RESID] = resid
        side_out[b, 0, S_DMIN] = dl
        side_out[b, 1, S_DMIN] = dr
        for k in range(2):
            dmin = d_fin[k]
            imin = i_fin[k]
            tmin = t_fin[k]
            if store_distance == 1:
                n = wheel.shape[2]
                axle = axle_direction(theta, yaw)
                for i in range(n):
                    g = point_gap(wheel, rail, grid, p, k, i, y, zc0, axle, 0.0, 0.0)
                    if g < BIG:
                        g -= dmin
                    px, py, pz, ok = tracing_point(
                        wheel[p, k, i, WHEEL_ETA], wheel[p, k, i, WHEEL_R], wheel[p, k, i, WHEEL_TAND], axle
                    )
                    distance_out[b, k, i] = g
                    distance_y_out[b, k, i] = y + py
            count = 0
            overflow = 0
            if status != STATUS_NO_CONTACT:
                if single_point == 1:
                    write_contact(wheel, rail, grid, contact_out, b, p, k, 0, imin, tmin, 0.0, y, zc, theta, yaw, 0.0, 0.0)
                    count = 1
                else:
                    count, overflow = side_contacts(
                        wheel, rail, grid, contact_out, b, p, k, y, zc0, dmin, zc, theta, yaw, 0.0, 0.0, approach, eps_s
                    )
            side_out[b, k, S_NCONT] = ti.cast(count, ti.f64)
            side_out[b, k, S_OVERFLOW] = ti.cast(overflow, ti.f64)
            c1 = -1
            best = BIG
            for c in range(MAX_CONTACTS):
                if c < count:
                    if contact_out[b, k, c, C_GAP] < best:
                        best = contact_out[b, k, c, C_GAP]
                        c1 = c
            side_out[b, k, S_C1] = ti.cast(c1, ti.f64)

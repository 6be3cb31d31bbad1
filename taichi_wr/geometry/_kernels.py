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
    GRID_ZMAX,
    RAIL_C2,
    RAIL_C3,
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
    """Direction cosines of the axle at roll theta and yaw psi (eq 3), with per-pose constants.

    Returns the vector (lx, ly, lz, lx^2, 1 / (ly^2 + lz^2)): the tracing line needs no sin/cos
    and no division per wheel point.
    """
    lx = -ti.cos(roll) * ti.sin(yaw)
    ly = ti.cos(roll) * ti.cos(yaw)
    lz = ti.sin(roll)
    return ti.Vector([lx, ly, lz, lx * lx, 1.0 / (ly * ly + lz * lz)])


@ti.func
def tracing_point(eta: ti.f64, radius: ti.f64, tand: ti.f64, axle: ti.template()):
    """Eq 4-5: offset (px, py, pz) of the candidate contact point of one wheel circle, and ok.

    ``axle`` is :func:`axle_direction` of the pose (hoisted out of the loop over wheel points).
    """
    lx = axle[0]
    ly = axle[1]
    lz = axle[2]
    lx2 = axle[3]
    inv_s2 = axle[4]
    arg = 1.0 / inv_s2 - tand * tand * lx2
    ok = arg >= 0.0
    a0 = eta - radius * tand * lx2 * inv_s2
    b0 = radius * ti.sqrt(ti.max(arg, 0.0)) * inv_s2
    px = lx * (eta + radius * tand)
    py = ly * a0 + lz * b0
    pz = lz * a0 - ly * b0
    return px, py, pz, ok


@ti.func
def rail_cell(grid: ti.template(), p: ti.i32, k: ti.i32, q: ti.f64):
    """Table cell j, local coordinate t in [0, 1] and inside flag of outward position q."""
    q0 = grid[p, k, GRID_Q0]
    dq = grid[p, k, GRID_DQ]
    nv = ti.cast(grid[p, k, GRID_N], ti.i32)
    s = (q - q0) * (1.0 / dq)
    inside = (s >= 0.0) and (s <= ti.cast(nv - 1, ti.f64))
    # Truncation of the clamped s is its floor; outside the table the clamp keeps j valid.
    j = ti.cast(ti.min(ti.max(s, 0.0), ti.cast(nv - 2, ti.f64)), ti.i32)
    t = 0.0
    if inside:
        t = s - ti.cast(j, ti.f64)
    return j, t, dq, inside


@ti.func
def rail_z(rail: ti.template(), grid: ti.template(), p: ti.i32, k: ti.i32, q: ti.f64):
    """Rail height only (the hot path of the distance function): (z, inside).

    Horner form of the cell's cubic Hermite polynomial with precomputed coefficients.
    """
    j, t, dq, inside = rail_cell(grid, p, k, q)
    b = rail[p, k, j, RAIL_DZDQ] * dq
    z = rail[p, k, j, RAIL_Z] + t * (b + t * (rail[p, k, j, RAIL_C2] + t * rail[p, k, j, RAIL_C3]))
    return z, inside


@ti.func
def rail_height(rail: ti.template(), grid: ti.template(), p: ti.i32, k: ti.i32, q: ti.f64):
    """Hermite lookup of the rail table of profile set p, side k at outward position q.

    Returns (z, dz/dq, curvature, inside).
    """
    j, t, dq, inside = rail_cell(grid, p, k, q)
    b = rail[p, k, j, RAIL_DZDQ] * dq
    c2 = rail[p, k, j, RAIL_C2]
    c3 = rail[p, k, j, RAIL_C3]
    z = rail[p, k, j, RAIL_Z] + t * (b + t * (c2 + t * c3))
    dz = (b + t * (2.0 * c2 + 3.0 * t * c3)) * (1.0 / dq)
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
    zr, inside = rail_z(rail, grid, p, k, side_sign(k) * (y + py - rail_dy))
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
    """Refined minimum of the distance function of one wheel: (dmin, index, t) (eq 7).

    Pruning that keeps the result of evaluating every point: a wheel point whose height above the
    highest point of the interpolated rail (GRID_ZMAX, cell maxima included) already exceeds the
    best gap so far cannot be the minimum, and a point with no rail below it has gap BIG; neither
    needs the rail lookup. The neighbours of the final minimum are evaluated exactly afterwards
    for the parabola.
    """
    axle = axle_direction(roll, yaw)
    n = wheel.shape[2]
    z_top = grid[p, k, GRID_ZMAX] + rail_dz
    q_lo = grid[p, k, GRID_Q0]
    inv_dq = 1.0 / grid[p, k, GRID_DQ]
    s_hi = grid[p, k, GRID_N] - 1.0
    sign = side_sign(k)
    best = BIG
    best_i = 0
    for i in range(n):
        px, py, pz, ok = tracing_point(wheel[p, k, i, WHEEL_ETA], wheel[p, k, i, WHEEL_R], wheel[p, k, i, WHEEL_TAND], axle)
        q = sign * (y + py - rail_dy)
        s = (q - q_lo) * inv_dq  # the same table coordinate as rail_cell computes
        if ok and s >= 0.0 and s <= s_hi and zc + pz - z_top < best:
            zr, inside = rail_z(rail, grid, p, k, q)
            g = zc + pz - (zr + rail_dz)
            if inside and g < best:
                best = g
                best_i = i
    if best < BIG:
        # A minimum at an end of the wheel profile or over the last cell of the rail table lies
        # where the profiles were cut off: the real contact is outside them, so there is none.
        px, py, pz, ok = tracing_point(
            wheel[p, k, best_i, WHEEL_ETA], wheel[p, k, best_i, WHEEL_R], wheel[p, k, best_i, WHEEL_TAND], axle
        )
        s = (sign * (y + py - rail_dy) - q_lo) * inv_dq
        if best_i == 0 or best_i == n - 1 or s < 1.0 or s > s_hi - 1.0:
            best = BIG
            best_i = 0
    dmin = best
    t = 0.0
    if best < BIG and best_i > 0 and best_i < n - 1:
        g_left = point_gap(wheel, rail, grid, p, k, best_i - 1, y, zc, axle, rail_dy, rail_dz)
        g_right = point_gap(wheel, rail, grid, p, k, best_i + 1, y, zc, axle, rail_dy, rail_dz)
        den = g_left - 2.0 * best + g_right
        if g_left < BIG and g_right < BIG and den > 0.0:
            t = 0.5 * (g_left - g_right) / den
            dmin = best - 0.125 * (g_left - g_right) ** 2 / den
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
    contact_out[b, k, slot, C_RAIL_Z] = zr  # in the (displaced) rail's own frame, like C_RAIL_Q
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
                    # Eq 18 with the static penetrations delta = approach - gap of both candidates:
                    # dz_B > dz_i + delta_i and dz_B > dz_j + delta_j both read hump > approach.
                    sep18 = hump > approach
                    sep19 = ti.abs(slope - rep_slope) >= eps_s
                    if sep18 or sep19:
                        close_now = 1
                        new_i, new_t, new_gap, new_slope = i, t, gref, slope
                    elif gref < rep_gap:
                        rep_i, rep_t, rep_gap, rep_slope = i, t, gref, slope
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
def dmin_roll_rate(
    wheel: ti.template(),
    rail: ti.template(),
    grid: ti.template(),
    p: ti.i32,
    k: ti.i32,
    y: ti.f64,
    i: ti.i32,
    roll: ti.f64,
    yaw: ti.f64,
) -> ti.f64:
    """d(dmin)/d(roll) of one wheel, from its minimum point i (envelope theorem).

    A roll increment rotates the point's offset (py, pz) about x: d py = -pz d theta,
    d pz = py d theta; with q = sign (y + py) the gap zc + pz - z_rail(q) changes at the rate
    py + sign z_rail'(q) pz (exact at zero yaw, first order in the yaw otherwise).
    """
    axle = axle_direction(roll, yaw)
    px, py, pz, ok = tracing_point(wheel[p, k, i, WHEEL_ETA], wheel[p, k, i, WHEEL_R], wheel[p, k, i, WHEEL_TAND], axle)
    sign = side_sign(k)
    zr, dzdq, curv, inside = rail_height(rail, grid, p, k, sign * (y + py))
    return py + sign * dzdq * pz


@ti.func
def roll_residual(
    wheel: ti.template(), rail: ti.template(), grid: ti.template(), p: ti.i32, y: ti.f64, zc0: ti.f64, roll: ti.f64, yaw: ti.f64
):
    """dmin_left - dmin_right at a roll angle (eq 6), its roll derivative, and each side's
    (dmin, index, t)."""
    d = ti.Vector([0.0, 0.0])
    idx = ti.Vector([0, 0])
    frac = ti.Vector([0.0, 0.0])
    rate = ti.Vector([0.0, 0.0])
    for k in range(2):
        dk, ik, tk = side_minimum(wheel, rail, grid, p, k, y, zc0, roll, yaw, 0.0, 0.0)
        d[k] = dk
        idx[k] = ik
        frac[k] = tk
        rate[k] = dmin_roll_rate(wheel, rail, grid, p, k, y, ik, roll, yaw)
    return d[0] - d[1], rate[0] - rate[1], d, idx, frac


@ti.func
def solve_roll(
    wheel: ti.template(),
    rail: ti.template(),
    grid: ti.template(),
    p: ti.i32,
    y: ti.f64,
    zc0: ti.f64,
    yaw: ti.f64,
    eps_t: ti.f64,
    roll_slope: ti.f64,
    roll_bracket: ti.f64,
    max_eval: ti.i32,
    prescribed_roll: ti.i32,
    roll_value: ti.f64,
):
    """First contact by roll iteration (eq 6): theta with |dmin_l - dmin_r| <= eps_t.

    One residual evaluation (f and its roll derivative f', see :func:`dmin_roll_rate`) per step
    of a small state machine (one call site keeps compile time down). Phase 0 evaluates theta = 0
    (or the prescribed roll); a wheel with no rail below it there means no contact. Phase 1 takes
    Newton steps -f / f' (f' floored at roll_slope / 4, the distance between the contacts being
    its tread value) until f changes sign; a step that gains less than half of |f| is doubled
    instead, and a step that takes a wheel off its rail is halved back; |theta| <= roll_bracket.
    Phase 2 is Illinois (modified regula falsi) in the bracket, with a bisection whenever the
    bracket has not halved in three steps: f(theta) has kinks where the contact jumps, where
    Newton would creep toward the kink from one side. The answer is the
    feasible evaluation (both wheels over their rails) with the smallest |f|, so its per-side
    minima are returned without re-evaluation.

    Returns (theta, status, evaluations, |residual|, dmin (2,), index (2,), t (2,)).
    """
    limit = roll_bracket
    rate_floor = 0.25 * roll_slope
    phase = 0
    status = STATUS_OK
    done = False
    n_eval = 0
    theta = 0.0
    resid = BIG
    d_best = ti.Vector([BIG, BIG])
    i_best = ti.Vector([0, 0])
    t_best = ti.Vector([0.0, 0.0])
    a = 0.0
    fa = 0.0
    step_len = 0.0
    lo = 0.0
    hi = 0.0
    f_lo = 0.0
    f_hi = 0.0
    last_side = 0
    width_ref = 0.0
    k_bracket = 0
    bisect = False
    have_bad = 0
    th_bad = 0.0
    if prescribed_roll == 1:
        theta = roll_value
    for _step in range(max_eval):
        if not done:
            th = 0.0
            bisect = False
            if phase == 0:
                if prescribed_roll == 1:
                    th = roll_value
            elif phase == 1:
                th = ti.min(ti.max(a + step_len, -limit), limit)
            else:
                left = ti.min(lo, hi)
                right = ti.max(lo, hi)
                denom = f_hi - f_lo
                cand = 0.5 * (lo + hi)
                safe = ti.abs(denom) > 0.0
                if safe:
                    cand = (lo * f_hi - hi * f_lo) / denom
                bisect = (not safe) or (not (cand > left)) or (not (cand < right)) or (ti.abs(f_lo) >= BIG * 0.5) or (
                    ti.abs(f_hi) >= BIG * 0.5
                )
                if k_bracket % 3 == 2:
                    if right - left > 0.5 * width_ref:
                        bisect = True
                    width_ref = right - left
                k_bracket += 1
                th = cand
                if bisect:
                    th = 0.5 * (lo + hi)
            fv, rv, dv, iv, tv = roll_residual(wheel, rail, grid, p, y, zc0, th, yaw)
            n_eval += 1
            feasible = dv[0] < BIG and dv[1] < BIG
            if feasible and ti.abs(fv) < resid:
                theta = th
                resid = ti.abs(fv)
                d_best = dv
                i_best = iv
                t_best = tv
            newton = -fv / ti.max(rv, rate_floor)
            if phase == 0:
                if not feasible:
                    status = STATUS_NO_CONTACT
                    done = True
                elif prescribed_roll == 1 or ti.abs(fv) <= eps_t:
                    done = True
                else:
                    a = th
                    fa = fv
                    step_len = ti.min(ti.max(newton, -limit), limit)
                    phase = 1
            elif feasible and ti.abs(fv) <= eps_t:
                done = True
            elif phase == 1:
                if not feasible:
                    # Stepped off the rail: remember where, and go back halfway from the last
                    # feasible roll; a root beyond that edge (within 1e-6 rad) is not reachable.
                    have_bad = 1
                    th_bad = th
                    step_len = 0.5 * (th_bad - a)
                    if ti.abs(th_bad - a) < 1e-6:
                        status = STATUS_NO_BRACKET
                        done = True
                elif (fv > 0.0 and fa < 0.0) or (fv < 0.0 and fa > 0.0):
                    # f(lo) < 0 < f(hi); the bracket's orientation in theta does not matter.
                    if fv > 0.0:
                        lo, f_lo, hi, f_hi = a, fa, th, fv
                    else:
                        lo, f_lo, hi, f_hi = th, fv, a, fa
                    width_ref = ti.abs(hi - lo)
                    phase = 2
                elif ti.abs(th) >= limit:
                    status = STATUS_NO_BRACKET
                    done = True
                else:
                    proposed = newton
                    if ti.abs(fv) > 0.5 * ti.abs(fa):
                        proposed = 2.0 * step_len  # little progress: widen instead of trusting f'
                    a = th
                    fa = fv
                    if have_bad == 1:
                        room = th_bad - a  # never step onto or past the known off-rail roll
                        if proposed * room > 0.0 and ti.abs(proposed) >= ti.abs(room):
                            proposed = 0.5 * room
                    step_len = proposed
            else:
                # Illinois: halve the retained end's value when the same end is kept twice. An
                # infeasible point counts with the sign of its BIG residual (the side off its rail
                # is "far above" it), so the bracket moves away from it; with both wheels off
                # (f = 0) it replaces lo with f_lo = 0, and the next step is a bisection.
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
                if ti.abs(hi - lo) <= 1e-15:
                    done = True
    if prescribed_roll == 0 and status == STATUS_OK and resid > eps_t:
        status = STATUS_NOT_CONVERGED
    return theta, status, n_eval, resid, d_best, i_best, t_best


@ti.func
def wheel_contacts(
    wheel: ti.template(),
    rail: ti.template(),
    grid: ti.template(),
    contact_out: ti.template(),
    side_out: ti.template(),
    b: ti.i32,
    p: ti.i32,
    k: ti.i32,
    active: ti.i32,
    single_point: ti.i32,
    imin: ti.i32,
    tmin: ti.f64,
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
    """The contacts of one wheel (C1 only, or eq 10-19) and its per-side outputs (count, overflow, C1).

    ``active`` = 0 stores no contact (no rail below, or a lifted wheel). Gaps are measured from
    ``dmin`` at centre height ``zc0``; positions are given at ``zc_final``.
    """
    count = 0
    overflow = 0
    if active:
        if single_point == 1:
            write_contact(wheel, rail, grid, contact_out, b, p, k, 0, imin, tmin, 0.0, y, zc_final, roll, yaw, rail_dy, rail_dz)
            count = 1
        else:
            count, overflow = side_contacts(
                wheel, rail, grid, contact_out, b, p, k, y, zc0, dmin, zc_final, roll, yaw, rail_dy, rail_dz, approach, eps_s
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


@ti.kernel
def kernel_static_contact(
    # Params:
    wheel: _NDF,  # (P, 2, n, 6)
    rail: _NDF,  # (P, 2, nt, 5)
    grid: _NDF,  # (P, 2, 3)
    zc0_in: ti.f64,
    eps_t: ti.f64,
    eps_s: ti.f64,
    roll_slope: ti.f64,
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
        theta, status, n_eval, resid, d_fin, i_fin, t_fin = solve_roll(
            wheel, rail, grid, p, y, zc0, yaw, eps_t, roll_slope, roll_bracket, max_iter, prescribed_roll, roll_value
        )
        iters = n_eval
        dl = d_fin[0]
        dr = d_fin[1]
        zc = zc0
        if status != STATUS_NO_CONTACT:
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
            wheel_contacts(
                wheel, rail, grid, contact_out, side_out, b, p, k, status != STATUS_NO_CONTACT, single_point,
                imin, tmin, y, zc0, dmin, zc, theta, yaw, 0.0, 0.0, approach, eps_s,
            )


@ti.kernel
def kernel_contact_at_pose(
    # Params:
    wheel: _NDF,  # (P, 2, n, 6)
    rail: _NDF,  # (P, 2, nt, 5)
    grid: _NDF,  # (P, 2, 4)
    eps_s: ti.f64,
    single_point: ti.i32,
    # State in:
    pose_in: _NDF,  # (B, 4) [y m, wheelset-centre height m, roll rad, yaw rad]
    rail_in: _NDF,  # (R, 2, 2) per side [lateral m, vertical m] rail displacement, broadcast b % R
    # State out:
    side_out: _NDF,  # (B, 2, 4)
    contact_out: _NDF,  # (B, 2, MAX_CONTACTS, 13)
):
    """Contacts at given poses and rail displacements, without the roll iteration.

    The building blocks a time-stepping kernel uses: per wheel the distance function at the pose,
    its minimum dmin (< 0: the wheel penetrates), and the contacts by eq 10-19 with the elastic
    approach eps_d = -dmin (every minimum that penetrates; eq 14 with delta_1 = -dmin). Gaps are
    relative to dmin, so a contact's penetration is -(dmin + gap). A wheel with dmin >= 0 is
    lifted: no contact.
    """
    n_sets = wheel.shape[0]
    n_rail = rail_in.shape[0]
    for b in range(pose_in.shape[0]):
        p = b % n_sets
        y = pose_in[b, 0]
        zc = pose_in[b, 1]
        roll = pose_in[b, 2]
        yaw = pose_in[b, 3]
        for k in range(2):
            rail_dy = rail_in[b % n_rail, k, 0]
            rail_dz = rail_in[b % n_rail, k, 1]
            dmin, imin, tmin = side_minimum(wheel, rail, grid, p, k, y, zc, roll, yaw, rail_dy, rail_dz)
            side_out[b, k, S_DMIN] = dmin
            wheel_contacts(
                wheel, rail, grid, contact_out, side_out, b, p, k, dmin < 0.0, single_point,
                imin, tmin, y, zc, dmin, zc, roll, yaw, rail_dy, rail_dz, -dmin, eps_s,
            )

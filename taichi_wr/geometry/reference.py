"""Plain NumPy reference implementation of the static multi-point contact search.

Same algorithm, same outputs as the Taichi kernel in :mod:`taichi_wr.geometry._kernels`; the
tests compare the two. Vectorised over poses and wheel points (chunked over poses to bound memory);
the multi-point clustering loops in Python over the few minima of each distance function.

Steps per pose (method.md sections 3-5):
1. tracing line of every wheel point at roll theta and yaw psi (eq 3-5, our frame, y left z up);
2. distance function dz_i = z_wheel - z_rail below it (eq 8); no rail below -> +inf (BIG);
3. dmin per side, refined by a parabola through the discrete minimum and its neighbours;
4. Illinois (modified regula falsi) on theta until |dmin_l - dmin_r| <= eps_t (eq 6), with a
   bisection step whenever the bracket fails to halve in three steps;
5. per side: local minima with gap <= approach (eq 11-12), clustered by eq 18 (the hump between
   two candidates must stay out of contact after the approach) or eq 19 (wheel slopes differ by
   at least eps_s), each cluster represented by its deepest minimum.
"""

from __future__ import annotations

import numpy as np

from taichi_wr.geometry._common import (
    BIG,
    C_ANGLE,
    C_GAP,
    C_INDEX,
    C_NCOL,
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
    P_NCOL,
    P_RESID,
    P_ROLL,
    P_STATUS,
    P_ZC,
    S_C1,
    S_DMIN,
    S_NCOL,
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
    GRID_PIVOT_Q,
    GRID_PIVOT_Z,
    GRID_Q0,
    GRID_ZMAX,
    RAIL_C2,
    RAIL_C3,
    RAIL_CURV,
    RAIL_DZDQ,
    RAIL_Z,
    SIDE_SIGNS,
    WHEEL_CURV,
    WHEEL_ETA,
    WHEEL_R,
    WHEEL_SLOPE,
    WHEEL_TAND,
    WHEEL_U,
)
from taichi_wr.types import (
    C_LATERAL_CURV,
    C_NCOL_FORCES,
    C_NORMAL_APPROACH,
    C_VERTICAL_OVERLAP,
    RAIL_DY,
    RAIL_DZ,
    RAIL_ROLL,
)


def tracing_line(eta, radius, tan_delta, roll, yaw):
    """Candidate contact points of wheel points relative to the wheelset centre (eq 3-5).

    Args:
        eta, radius, tan_delta: wheel points (any broadcastable shape): lateral position along the
            axle [m], radius [m], dR/d eta.
        roll, yaw: wheelset roll theta and yaw psi [rad], broadcastable.

    Returns:
        (px, py, pz, valid): track-aligned offsets [m] of the lowest point of each wheel circle
        whose normal is perpendicular to the track x axis; valid is False where no such point
        exists (steep flank at large yaw: the square-root argument is negative).
    """
    lx = -np.cos(roll) * np.sin(yaw)
    ly = np.cos(roll) * np.cos(yaw)
    lz = np.sin(roll)
    lx2 = lx * lx
    inv_s2 = 1.0 / (ly * ly + lz * lz)
    arg = 1.0 / inv_s2 - tan_delta * tan_delta * lx2
    valid = arg >= 0.0
    a0 = eta - radius * tan_delta * lx2 * inv_s2
    b0 = radius * np.sqrt(np.where(valid, arg, 0.0)) * inv_s2
    px = lx * (eta + radius * tan_delta)
    py = ly * a0 + lz * b0
    pz = lz * a0 - ly * b0
    return px, py, pz, valid


def rail_lookup(table, grid, q):
    """Cubic Hermite interpolation of a rail table at outward positions q.

    Args:
        table: (nt, 5) rail table (see taichi_wr.layout.RAIL_C2); grid: (3,) [q0, dq, n_valid];
            q: any shape [m].

    Returns:
        (z, dzdq, curvature, valid) with valid False outside the tabulated extent.
    """
    q0, dq, nv = grid[GRID_Q0], grid[GRID_DQ], int(grid[GRID_N])
    s = (q - q0) * (1.0 / dq)
    valid = (s >= 0.0) & (s <= nv - 1)
    j = np.minimum(np.maximum(s, 0.0), nv - 2.0).astype(np.int64)
    t = np.where(valid, s - j, 0.0)
    cell = table[j]
    b = cell[..., RAIL_DZDQ] * dq
    c2, c3 = cell[..., RAIL_C2], cell[..., RAIL_C3]
    z = cell[..., RAIL_Z] + t * (b + t * (c2 + t * c3))
    dz = (b + t * (2.0 * c2 + 3.0 * t * c3)) * (1.0 / dq)
    curv = (1 - t) * cell[..., RAIL_CURV] + t * table[j + 1, RAIL_CURV]
    return z, dz, curv, valid


def distance_function(wheel, table, grid, sign, y, zc, roll, yaw, rail_dy=0.0, rail_dz=0.0):
    """dz_i for every wheel point of one side at the given poses.

    Args:
        wheel: (n, 6) wheel table of the side, or (B, m, 6) a subset of its points per pose;
            table, grid: its rail table and grid; sign: +1 left,
            -1 right; y, zc, roll, yaw: (B,) wheelset lateral position, centre height [m], roll and
            yaw [rad]; rail_dy, rail_dz: rail lateral/vertical displacement [m], (B,) or scalar.

    Returns:
        (dz, y_track) both (B, n) (or (B, m)); dz = BIG where the point has no rail below it.
    """
    y, zc, roll, yaw = (np.asarray(a, dtype=np.float64)[:, None] for a in (y, zc, roll, yaw))
    rail_dy = np.asarray(rail_dy, dtype=np.float64).reshape(-1, 1) if np.ndim(rail_dy) else rail_dy
    rail_dz = np.asarray(rail_dz, dtype=np.float64).reshape(-1, 1) if np.ndim(rail_dz) else rail_dz
    px, py, pz, ok = tracing_line(wheel[..., WHEEL_ETA], wheel[..., WHEEL_R], wheel[..., WHEEL_TAND], roll, yaw)
    yt = y + py
    zr, _, _, inside = rail_lookup(table, grid, sign * (yt - rail_dy))
    dz = np.where(ok & inside, zc + pz - (zr + rail_dz), BIG)
    return dz, yt


class RolledRail:
    """A displaced and rolled rail of one side (the kernel's RailFrame), for one pose.

    The roll theta_r (right-hand about +x) is a rotation by a = sign * theta_r in the rail's
    (q outward, z) plane about the pivot (GRID_PIVOT_Q, GRID_PIVOT_Z).
    """

    def __init__(self, side, dy, dz, roll):
        self.dy, self.dz, self.roll = float(dy), float(dz), float(roll)
        a = side.sign * self.roll
        self.c, self.s = np.cos(a), np.sin(a)
        self.pq, self.pz = side.grid[GRID_PIVOT_Q], side.grid[GRID_PIVOT_Z]

    def to_rail(self, q, z):
        """(q', z') in the unrolled rail's table frame of points (q, z) relative to the displaced rail."""
        dq, dzp = q - self.pq, z - self.pz
        return self.pq + self.c * dq + self.s * dzp, self.pz - self.s * dq + self.c * dzp

    def gap(self, side, q, zw):
        """(vertical gap to the rail's tangent below the point, inside, q') of points (q, zw)."""
        qr, zr = self.to_rail(q, zw)
        z, dzdq, _, inside = rail_lookup(side.table, side.grid, qr)
        return (zr - z) / (self.c - dzdq * self.s), inside, qr


def distance_function_rolled(side, y, zc, roll, yaw, rail):
    """dz_i (1, n) of every wheel point above a :class:`RolledRail` at one pose; (dz, y_track, q')."""
    px, py, pz, ok = tracing_line(side.wheel[:, WHEEL_ETA], side.wheel[:, WHEEL_R], side.wheel[:, WHEEL_TAND],
                                  np.array([[roll]]), np.array([[yaw]]))
    yt = y + py
    g, inside, qr = rail.gap(side, side.sign * (yt - rail.dy), zc + pz - rail.dz)
    return np.where(ok & inside, g, BIG), yt, qr


def refined_minimum(dz):
    """Discrete minimum of each row, refined by a parabola through it and its neighbours.

    Args:
        dz: (B, n). Returns (dmin (B,), index (B,), t (B,)) with t in [-0.5, 0.5] the fractional
        offset of the parabola's vertex from the discrete minimum.
    """
    b = np.arange(dz.shape[0])
    i = np.argmin(dz, axis=1)
    d0 = dz[b, i]
    n = dz.shape[1]
    im, ip = np.maximum(i - 1, 0), np.minimum(i + 1, n - 1)
    d1, d2 = dz[b, im], dz[b, ip]
    den = d1 - 2.0 * d0 + d2
    ok = (i > 0) & (i < n - 1) & (d1 < BIG) & (d2 < BIG) & (den > 0.0)
    den_safe = np.where(ok, den, 1.0)
    t = np.where(ok, 0.5 * (d1 - d2) / den_safe, 0.0)
    dmin = np.where(ok, d0 - 0.125 * (d1 - d2) ** 2 / den_safe, d0)
    return dmin, i, t


class _Side:
    """One side's model data for the pose chunk (profile set p)."""

    def __init__(self, model, p, k):
        self.wheel = model.wheel[p, k]
        self.table = model.rail[p, k]
        self.grid = model.rail_grid[p, k]
        self.sign = SIDE_SIGNS[k]


def hermite_radius(wheel, i, j, s):
    """The kernel's hermite_radius: R at the fraction s from wheel point i to j, cubic Hermite
    from the radii and slopes dR/d eta (eta linear in s)."""
    d = wheel[j, WHEEL_ETA] - wheel[i, WHEEL_ETA]
    s2 = s * s
    s3 = s2 * s
    return ((2.0 * s3 - 3.0 * s2 + 1.0) * wheel[i, WHEEL_R] + (s3 - 2.0 * s2 + s) * d * wheel[i, WHEEL_TAND]
            + (3.0 * s2 - 2.0 * s3) * wheel[j, WHEEL_R] + (s3 - s2) * d * wheel[j, WHEEL_TAND])


def fractional_gap(side, i, t, y, zc, roll, yaw, rail_dy=0.0, rail_dz=0.0, rail=None):
    """Gap [m] of the wheel point interpolated at index i + t (the point write_contact reports),
    at centre height zc: the kernel's ``fractional_gap``. i, t, y, zc, roll, yaw broadcast (B,);
    ``rail`` a :class:`RolledRail` (one pose) or None. BIG where the point has no rail below."""
    i = np.asarray(i, dtype=np.int64)
    t = np.asarray(t, dtype=np.float64)
    n = side.wheel.shape[0]
    j = np.clip(np.where(t < 0.0, i - 1, i + 1), 0, n - 1)
    wt = np.abs(t)
    wi, wj = side.wheel[i], side.wheel[j]
    eta, tand = ((1 - wt) * wi[..., c] + wt * wj[..., c] for c in (WHEEL_ETA, WHEEL_TAND))
    radius = hermite_radius(side.wheel, i, j, wt)
    _, py, pz, ok = tracing_line(eta, radius, tand, roll, yaw)
    y = np.asarray(y, dtype=np.float64)
    zc = np.asarray(zc, dtype=np.float64)
    if rail is None:
        zr, _, _, inside = rail_lookup(side.table, side.grid, side.sign * (y + py - rail_dy))
        g = zc + pz - (zr + rail_dz)
    else:
        g, inside, _ = rail.gap(side, side.sign * (y + py - rail.dy), zc + pz - rail.dz)
    return np.where(ok & inside, g, BIG)


def polished_minimum(d0, t, g_t):
    """The kernel's refinement of a discrete minimum d0 at offset t (parabola vertex): the gap g_t
    of the interpolated point there when it is lower than d0 (then the reported point's own gap),
    else d0 at t = 0. Returns (value, t)."""
    use = g_t < d0
    return np.where(use, g_t, d0), np.where(use, t, 0.0)


def pruned_points(side, dz, zc, roll, yaw):
    """(B, n) True where the kernel's side_minimum skips the rail lookup of a point (unrolled,
    undisplaced rail): the point's height above the rail's highest point, zc + pz - GRID_ZMAX, is not
    below the least gap of the points before it (such a point cannot be the minimum: its gap is
    at least that height)."""
    _, _, pz, _ = tracing_line(side.wheel[:, WHEEL_ETA], side.wheel[:, WHEEL_R], side.wheel[:, WHEEL_TAND],
                               np.asarray(roll, dtype=np.float64)[:, None], np.asarray(yaw, dtype=np.float64)[:, None])
    bound = np.asarray(zc, dtype=np.float64)[:, None] + pz - side.grid[GRID_ZMAX]
    before = np.minimum.accumulate(np.concatenate([np.full((dz.shape[0], 1), BIG), dz[:, :-1]], axis=1), axis=1)
    return ~(bound < before)


def stencil_minimum(dz, evaluated):
    """The local minimum (g_i <= g_{i-1}, g_i < g_{i+1}) with the lowest parabola value among the
    points whose stencil (i - 1, i, i + 1) was evaluated: (index (B,), t (B,), value (B,)); index -1
    where there is none. The kernel finds it in its scan (first of equal values)."""
    nb, n = dz.shape
    out_i = np.full(nb, -1, dtype=np.int64)
    out_t = np.zeros(nb)
    out_v = np.full(nb, BIG)
    if n < 3:
        return out_i, out_t, out_v
    ev = evaluated & (dz < BIG)
    gm, g0, gp = dz[:, :-2], dz[:, 1:-1], dz[:, 2:]
    local = ev[:, :-2] & ev[:, 1:-1] & ev[:, 2:] & (g0 <= gm) & (g0 < gp)
    den = np.where(local, gm - 2.0 * g0 + gp, 1.0)
    r = np.where(local, g0 - 0.125 * (gm - gp) ** 2 / den, BIG)
    j = np.argmin(r, axis=1)
    rows = np.arange(nb)
    found = r[rows, j] < BIG
    out_i = np.where(found, j + 1, -1)
    out_t = np.where(found, 0.5 * (gm[rows, j] - gp[rows, j]) / den[rows, j], 0.0)
    out_v = np.where(found, r[rows, j], BIG)
    return out_i, out_t, out_v


def side_minimum(side, dz, y, roll, yaw, rail_dy=0.0, rail_q=None, *, zc, rail_dz=0.0, rail=None, pruned=None):
    """The kernel's side_minimum from a distance function dz (B, n) at centre height zc: (dmin, index, t).

    A minimum at an end of the wheel profile or over the last cell of the rail table lies where the
    profiles were cut off, so it counts as no contact (dmin = BIG). ``rail_q`` (B, n): the points'
    coordinates in the rail table (given for a rolled rail; otherwise computed from the pose).
    The parabola's vertex t is polished (:func:`polished_minimum`): dmin is the gap of the
    interpolated wheel point at i + t, or the discrete minimum at t = 0 when that is lower. The
    local minimum with the lowest parabola value (:func:`stencil_minimum`, over the points not
    ``pruned``) is polished too, and taken when lower: on a steep flank a minimum a few
    micrometres above the discrete one can dip below it between two points.
    """
    nb = dz.shape[0]
    rows = np.arange(nb)
    dmin, i, t = refined_minimum(dz)
    q0, dq, nv = side.grid[GRID_Q0], side.grid[GRID_DQ], side.grid[GRID_N]

    def table_s(idx):
        if rail_q is None:
            w = side.wheel[idx]
            _, py, _, _ = tracing_line(w[:, WHEEL_ETA], w[:, WHEEL_R], w[:, WHEEL_TAND], roll, yaw)
            return (side.sign * (np.asarray(y, dtype=np.float64) + py - rail_dy) - q0) * (1.0 / dq)
        return (rail_q[rows, idx] - q0) * (1.0 / dq)

    s = table_s(i)
    edge = (dmin < BIG) & ((i == 0) | (i == dz.shape[1] - 1) | (s < 1.0) | (s > nv - 1.0 - 1.0))
    d0 = dz[rows, i]
    refined = ~edge & (dmin < d0)  # the parabola applied (den > 0): polish its vertex
    g_t = fractional_gap(side, i, t, y, zc, roll, yaw, rail_dy, rail_dz, rail)
    dmin_p, t_p = polished_minimum(d0, t, g_t)
    dmin = np.where(refined, dmin_p, dmin)
    t = np.where(refined, t_p, t)
    dmin = np.where(edge, BIG, dmin)
    i = np.where(edge, 0, i)
    t = np.where(edge, 0.0, t)
    # The lowest-parabola local minimum, where it is another point than the discrete minimum.
    evaluated = np.ones(dz.shape, dtype=bool) if pruned is None else ~pruned
    r_i, r_t, _ = stencil_minimum(dz, evaluated)
    r_idx = np.maximum(r_i, 0)
    s_r = table_s(r_idx)
    other = (dmin < BIG) & (r_i >= 0) & (r_i != i) & (s_r >= 1.0) & (s_r <= nv - 1.0 - 1.0)
    v, tr = polished_minimum(dz[rows, r_idx], r_t, fractional_gap(side, r_idx, r_t, y, zc, roll, yaw, rail_dy,
                                                                 rail_dz, rail))
    take = other & (v < dmin)
    return np.where(take, v, dmin), np.where(take, r_idx, i), np.where(take, tr, t)


def _dmins(sides, y, zc, roll, yaw):
    """Per side: (dmin (B,), d dmin / d roll (B,)) at the poses (see the kernel's dmin_roll_rate)."""
    out = []
    for side in sides:
        dz, _ = distance_function(side.wheel, side.table, side.grid, side.sign, y, zc, roll, yaw)
        dmin, i, _ = side_minimum(side, dz, y, roll, yaw, zc=zc, pruned=pruned_points(side, dz, zc, roll, yaw))
        w = side.wheel[i]
        _, py, pz, _ = tracing_line(w[:, WHEEL_ETA], w[:, WHEEL_R], w[:, WHEEL_TAND], roll, yaw)
        _, dzdq, _, _ = rail_lookup(side.table, side.grid, side.sign * (np.asarray(y, dtype=np.float64) + py))
        out.append((dmin, py + side.sign * dzdq * pz))
    return out


def solve_roll(model, p, y, yaw, options):
    """Roll iteration (eq 6-7) for poses sharing profile set p. Returns dict of (B,) arrays.

    The same state machine as the kernel's ``solve_roll``, vectorised over poses: each step every
    unfinished pose evaluates f and f' at its own next roll (phase 0: theta = 0 or the prescribed
    roll; phase 1: Newton steps, doubled when they gain less than half of |f|, halved back when
    a wheel leaves its rail, until f changes sign; phase 2:
    Illinois in the bracket with a bisection whenever it has not halved in three steps). The
    answer is the feasible evaluation with the smallest |f|.
    """
    sides = [_Side(model, p, 0), _Side(model, p, 1)]
    nb = len(y)
    zc0 = np.full(nb, model.layout.r0_mean)
    slope = 2.0 * model.layout.tape_line_y
    rate_floor = 0.25 * slope
    limit = options.roll_bracket
    prescribed = options.roll is not None
    phase = np.zeros(nb, dtype=np.int64)
    status = np.full(nb, STATUS_OK, dtype=np.int64)
    done = np.zeros(nb, dtype=bool)
    n_eval = np.zeros(nb, dtype=np.int64)
    theta = np.zeros(nb)
    resid = np.full(nb, BIG)
    d_best = [np.full(nb, BIG), np.full(nb, BIG)]
    a = np.zeros(nb)
    fa = np.zeros(nb)
    step_len = np.zeros(nb)
    lo = np.zeros(nb)
    hi = np.zeros(nb)
    f_lo = np.zeros(nb)
    f_hi = np.zeros(nb)
    last_side = np.zeros(nb, dtype=np.int64)
    width_ref = np.zeros(nb)
    k_br = np.zeros(nb, dtype=np.int64)
    have_bad = np.zeros(nb, dtype=bool)
    th_bad = np.zeros(nb)
    if prescribed:
        theta[:] = float(options.roll)
    for _ in range(options.max_iter):
        act = ~done
        if not act.any():
            break
        th = np.zeros(nb)
        if prescribed:
            th[act & (phase == 0)] = float(options.roll)
        m1 = act & (phase == 1)
        th[m1] = np.clip(a[m1] + step_len[m1], -limit, limit)
        m2 = act & (phase == 2)
        bisect = np.zeros(nb, dtype=bool)
        if m2.any():
            left, right = np.minimum(lo, hi), np.maximum(lo, hi)
            denom = f_hi - f_lo
            safe = np.abs(denom) > 0
            cand = np.where(safe, (lo * f_hi - hi * f_lo) / np.where(safe, denom, 1.0), 0.5 * (lo + hi))
            bis = ~safe | ~(cand > left) | ~(cand < right) | (np.abs(f_lo) >= BIG * 0.5) | (np.abs(f_hi) >= BIG * 0.5)
            check = m2 & (k_br % 3 == 2)
            bis |= check & ((right - left) > 0.5 * width_ref)
            width_ref = np.where(check, right - left, width_ref)
            k_br = np.where(m2, k_br + 1, k_br)
            bisect = m2 & bis
            th = np.where(m2, np.where(bis, 0.5 * (lo + hi), cand), th)
        # Evaluate only the poses still iterating.
        idx = np.flatnonzero(act)
        (dl, rl), (dr, rr) = _dmins(sides, y[idx], zc0[idx], th[idx], yaw[idx])
        fv = np.zeros(nb)
        fv[idx] = dl - dr
        rv = np.zeros(nb)
        rv[idx] = rl - rr
        feasible = np.zeros(nb, dtype=bool)
        feasible[idx] = (dl < BIG) & (dr < BIG)
        n_eval[idx] += 1
        better = np.zeros(nb, dtype=bool)
        better[idx] = feasible[idx] & (np.abs(fv[idx]) < resid[idx])
        theta = np.where(better, th, theta)
        resid = np.where(better, np.abs(fv), resid)
        d_new = [np.full(nb, BIG), np.full(nb, BIG)]
        d_new[0][idx], d_new[1][idx] = dl, dr
        d_best = [np.where(better, d_new[k], d_best[k]) for k in range(2)]
        small = np.abs(fv) <= options.eps_t
        with np.errstate(over="ignore", invalid="ignore"):
            newton = -fv / np.maximum(rv, rate_floor)
        # Phase 0.
        m0 = act & (phase == 0)
        no_contact = m0 & ~feasible
        status[no_contact] = STATUS_NO_CONTACT
        fin0 = m0 & feasible & (small | prescribed)
        start = m0 & feasible & ~(small | prescribed)
        done |= no_contact | fin0
        a = np.where(start, th, a)
        fa = np.where(start, fv, fa)
        step_len = np.where(start, np.clip(newton, -limit, limit), step_len)
        # Later phases: converged at a feasible point.
        later = act & (phase > 0)
        conv = later & feasible & small
        done |= conv
        go = later & ~conv
        # Phase 1.
        m1 = go & (phase == 1)
        off = m1 & ~feasible
        have_bad |= off
        th_bad = np.where(off, th, th_bad)
        step_len = np.where(off, 0.5 * (th_bad - a), step_len)
        lost = off & (np.abs(th_bad - a) < 1e-6)
        status[lost] = STATUS_NO_BRACKET
        done |= lost
        on = m1 & feasible
        change = on & (((fv > 0) & (fa < 0)) | ((fv < 0) & (fa > 0)))
        pos = change & (fv > 0)
        neg = change & ~(fv > 0)
        lo = np.where(pos, a, np.where(neg, th, lo))
        f_lo = np.where(pos, fa, np.where(neg, fv, f_lo))
        hi = np.where(pos, th, np.where(neg, a, hi))
        f_hi = np.where(pos, fv, np.where(neg, fa, f_hi))
        width_ref = np.where(change, np.abs(hi - lo), width_ref)
        stuck = on & ~change & (np.abs(th) >= limit)
        status[stuck] = STATUS_NO_BRACKET
        done |= stuck
        grow = on & ~change & ~stuck
        widen = grow & (np.abs(fv) > 0.5 * np.abs(fa))
        proposed = np.where(widen, 2.0 * step_len, newton)
        a = np.where(grow, th, a)
        fa = np.where(grow, fv, fa)
        room = th_bad - a
        cap = grow & have_bad & (proposed * room > 0) & (np.abs(proposed) >= np.abs(room))
        proposed = np.where(cap, 0.5 * room, proposed)
        step_len = np.where(grow, proposed, step_len)
        # Phase 2: Illinois (an infeasible point counts with the sign of its BIG residual).
        m2 = go & (phase == 2)
        go_hi = m2 & (fv > 0)
        go_lo = m2 & ~(fv > 0)
        f_lo = np.where(go_hi & (last_side == 1) & ~bisect, 0.5 * f_lo, f_lo)
        f_hi = np.where(go_lo & (last_side == -1) & ~bisect, 0.5 * f_hi, f_hi)
        hi = np.where(go_hi, th, hi)
        f_hi = np.where(go_hi, fv, f_hi)
        lo = np.where(go_lo, th, lo)
        f_lo = np.where(go_lo, fv, f_lo)
        last_side = np.where(go_hi, 1, np.where(go_lo, -1, last_side))
        done |= m2 & (np.abs(hi - lo) <= 1e-15)
        phase = np.where(start, 1, np.where(change, 2, phase))
    if not prescribed:
        status[(status == STATUS_OK) & (resid > options.eps_t)] = STATUS_NOT_CONVERGED
    zc = np.where(status == STATUS_NO_CONTACT, zc0, zc0 - 0.5 * (d_best[0] + d_best[1]))
    return {"roll": theta, "zc0": zc0, "zc": zc, "dmin": (d_best[0], d_best[1]), "status": status,
            "iter": n_eval, "resid": resid}


def contact_properties(side, i, t, y, zc_final, roll, yaw, rail_dy=0.0, rail_dz=0.0, rail=None):
    """All per-contact outputs at fractional wheel-point index i + t (one pose), as a (13,) row.

    ``rail``: a :class:`RolledRail` (then rail_dy, rail_dz are taken from it).
    """
    n = side.wheel.shape[0]
    j = min(max(i + (1 if t >= 0 else -1), 0), n - 1)
    w = abs(t)
    wp = (1 - w) * side.wheel[i] + w * side.wheel[j]
    wp[WHEEL_R] = hermite_radius(side.wheel, i, j, w)  # the point fractional_gap evaluates
    px, py, pz, _ = tracing_line(wp[WHEEL_ETA], wp[WHEEL_R], wp[WHEEL_TAND], roll, yaw)
    yt = y + py
    extra_angle = 0.0
    if rail is None:
        q = side.sign * (yt - rail_dy)
    else:
        g, _, q0 = rail.gap(side, np.asarray(side.sign * (yt - rail.dy)), np.asarray(zc_final + pz - rail.dz))
        q = q0 - g * rail.s  # the rail point vertically below the wheel point (see the kernel)
        extra_angle = rail.roll
    zr, dzdq, rcurv, _ = rail_lookup(side.table, side.grid, np.asarray(q))
    row = np.zeros(C_NCOL)
    row[C_WHEEL_U] = wp[WHEEL_U]
    row[C_RAIL_Q] = q
    row[C_RAIL_Z] = zr  # in the (displaced) rail's own frame, like C_RAIL_Q
    row[C_X] = px
    row[C_Y] = yt
    row[C_Z] = zc_final + pz
    row[C_RADIUS] = wp[WHEEL_R]
    row[C_ANGLE] = np.arctan(side.sign * dzdq) + extra_angle
    row[C_WHEEL_CURV] = wp[WHEEL_CURV]
    row[C_RAIL_CURV] = rcurv
    row[C_WHEEL_SLOPE] = wp[WHEEL_SLOPE]
    row[C_INDEX] = i + t
    return row


def _local_min_refine(g, i):
    """Parabolic refinement (t, refined gap, applied) of a local minimum at index i of the gap array g."""
    n = len(g)
    if 0 < i < n - 1 and g[i - 1] < BIG and g[i + 1] < BIG:
        d1, d0, d2 = g[i - 1], g[i], g[i + 1]
        den = d1 - 2 * d0 + d2
        if den > 0:
            return 0.5 * (d1 - d2) / den, d0 - 0.125 * (d1 - d2) ** 2 / den, True
    return 0.0, g[i], False


def detect_contacts(side, gap, y, zc_final, roll, yaw, options, rail_dy=0.0, rail_dz=0.0, rail=None, *, zc_gap, dmin):
    """Multi-point criteria (eq 11-19) on one side's gap array (n,). Returns (rows, overflow).

    ``gap`` is relative to ``dmin``, measured at centre height ``zc_gap`` (where each candidate's
    interpolated point is evaluated again: :func:`polished_minimum`); positions at ``zc_final``.
    """
    n = len(gap)
    left_ok = np.ones(n, dtype=bool)
    left_ok[1:] = gap[1:] <= gap[:-1]
    right_ok = np.ones(n, dtype=bool)
    right_ok[:-1] = gap[:-1] < gap[1:]
    minima = np.flatnonzero(left_ok & right_ok & (gap < BIG))
    clusters = []  # [index, t, refined gap, slope]
    overflow = False
    current = None
    last = -1
    for i in minima:
        t, gref, applied = _local_min_refine(gap, i)
        if applied:
            g_t = fractional_gap(side, i, t, y, zc_gap, roll, yaw, rail_dy, rail_dz, rail) - dmin
            gref, t = (float(v) for v in polished_minimum(gap[i], t, g_t))
        if gref > options.approach:
            continue
        slope = (1 - abs(t)) * side.wheel[i, WHEEL_SLOPE] + abs(t) * side.wheel[
            min(max(i + (1 if t >= 0 else -1), 0), n - 1), WHEEL_SLOPE
        ]
        if current is None:
            current = [i, t, gref, slope]
        else:
            hump = gap[last + 1 : i].max() if i > last + 1 else -BIG
            # Eq 18 with the static penetrations delta = approach - gap of both candidates:
            # dz_B > dz_i + delta_i and dz_B > dz_j + delta_j both read hump > approach.
            sep18 = hump > options.approach
            sep19 = abs(slope - current[3]) >= options.eps_s
            if sep18 or sep19:
                overflow |= _close(clusters, current)
                current = [i, t, gref, slope]
            elif gref < current[2]:
                current = [i, t, gref, slope]
        last = i
    if current is not None:
        overflow |= _close(clusters, current)
    rows = [contact_properties(side, c[0], c[1], y, zc_final, roll, yaw, rail_dy, rail_dz, rail) for c in clusters]
    for row, c in zip(rows, clusters):
        row[C_GAP] = c[2]
    return rows, overflow


def _close(clusters, cluster):
    """Append a closed cluster, keeping at most MAX_CONTACTS (drop the shallowest). True on overflow."""
    if len(clusters) < MAX_CONTACTS:
        clusters.append(cluster)
        return False
    worst = max(range(len(clusters)), key=lambda k: clusters[k][2])
    if cluster[2] < clusters[worst][2]:
        del clusters[worst]
        clusters.append(cluster)
    return True


def _store_wheel(side_out, contact, b, k, rows, overflow):
    """A wheel's contact rows and per-side outputs (count, overflow, slot of C1 or -1)."""
    for c, row in enumerate(rows):
        contact[b, k, c, : len(row)] = row
    side_out[b, k, S_NCONT] = len(rows)
    side_out[b, k, S_OVERFLOW] = float(overflow)
    side_out[b, k, S_C1] = int(np.argmin([r[C_GAP] for r in rows])) if rows else -1


def solve_static_numpy(model, y, yaw, options, *, return_distance=False, chunk_points=2_000_000):
    """Static contact geometry for B poses. Same outputs as the Taichi kernel.

    Args:
        model: :class:`taichi_wr.layout.ContactModel` with P = 1 or P = B profile sets.
        y, yaw: (B,) wheelset lateral displacement [m] (left positive) and yaw [rad].
        options: :class:`ContactOptions`.
        return_distance: also return the distance function (B, 2, n) and its track y (B, 2, n).

    Returns:
        dict with ``pose`` (B, 5), ``side`` (B, 2, 4), ``contact`` (B, 2, MAX_CONTACTS, 13) and,
        if asked, ``distance`` and ``distance_y``.
    """
    y = np.asarray(y, dtype=np.float64)
    yaw = np.asarray(yaw, dtype=np.float64)
    nb = len(y)
    n = model.n_points
    n_sets = model.wheel.shape[0]
    pose = np.zeros((nb, P_NCOL))
    side_out = np.zeros((nb, 2, S_NCOL))
    contact = np.zeros((nb, 2, MAX_CONTACTS, C_NCOL))
    dist = np.full((nb, 2, n), BIG) if return_distance else None
    dist_y = np.zeros((nb, 2, n)) if return_distance else None
    chunk = max(1, chunk_points // max(n, 1))
    for p in range(n_sets):
        members = np.arange(nb)[np.arange(nb) % n_sets == p]
        for start in range(0, len(members), chunk):
            idx = members[start : start + chunk]
            sol = solve_roll(model, p, y[idx], yaw[idx], options)
            pose[idx, P_ROLL] = sol["roll"]
            pose[idx, P_ZC] = sol["zc"]
            pose[idx, P_STATUS] = sol["status"]
            pose[idx, P_ITER] = sol["iter"]
            pose[idx, P_RESID] = sol["resid"]
            for k in range(2):
                side = _Side(model, p, k)
                dz, yt = distance_function(
                    side.wheel, side.table, side.grid, side.sign, y[idx], sol["zc0"], sol["roll"], yaw[idx]
                )
                dmin = sol["dmin"][k]
                side_out[idx, k, S_DMIN] = dmin
                gap = np.where(dz < BIG, dz - dmin[:, None], BIG)
                if return_distance:
                    dist[idx, k] = gap
                    dist_y[idx, k] = yt
                _, imin, tmin = side_minimum(side, dz, y[idx], sol["roll"], yaw[idx], zc=sol["zc0"],
                                             pruned=pruned_points(side, dz, sol["zc0"], sol["roll"], yaw[idx]))
                for m, b in enumerate(idx):
                    if sol["status"][m] == STATUS_NO_CONTACT:
                        side_out[b, k, S_C1] = -1
                        continue
                    if options.single_point:
                        rows = [contact_properties(side, imin[m], tmin[m], y[b], sol["zc"][m], sol["roll"][m], yaw[b])]
                        rows[0][C_GAP] = 0.0
                        overflow = False
                    else:
                        rows, overflow = detect_contacts(
                            side, gap[m], y[b], sol["zc"][m], sol["roll"][m], yaw[b], options,
                            zc_gap=sol["zc0"][m], dmin=dmin[m],
                        )
                    _store_wheel(side_out, contact, b, k, rows, overflow)
    out = {"pose": pose, "side": side_out, "contact": contact}
    if return_distance:
        out["distance"] = dist
        out["distance_y"] = dist_y
    return out


def contact_at_pose_numpy(model, pose, rail_state, options):
    """Contacts at given poses and rail states (no roll iteration); see the kernel
    ``kernel_contact_at_pose``. pose: (B, 4) [y, zc, roll, yaw]; rail_state: (R, 2, >= 3)
    [lateral m, vertical m, roll rad, ...] per side, broadcast b % R.
    Returns dict(side=(B, 2, 4), contact=(B, 2, 4, C_NCOL_FORCES)) with the geometry columns and the
    vertical overlap and normal approach of each contact.
    """
    nb = pose.shape[0]
    n_sets, n_rail = model.wheel.shape[0], rail_state.shape[0]
    side_out = np.zeros((nb, 2, S_NCOL))
    contact = np.zeros((nb, 2, MAX_CONTACTS, C_NCOL_FORCES))
    for b in range(nb):
        y, zc, roll, yaw = pose[b]
        for k in range(2):
            side = _Side(model, b % n_sets, k)
            rdy, rdz, rroll = rail_state[b % n_rail, k, [RAIL_DY, RAIL_DZ, RAIL_ROLL]]
            rail = None
            if rroll == 0.0:
                dz, _ = distance_function(side.wheel, side.table, side.grid, side.sign, [y], [zc], [roll], [yaw], rdy, rdz)
                dmin, imin, tmin = side_minimum(side, dz, [y], np.array([roll]), np.array([yaw]), rdy, zc=[zc],
                                                rail_dz=rdz)
            else:
                rail = RolledRail(side, rdy, rdz, rroll)
                dz, _, qr = distance_function_rolled(side, y, zc, roll, yaw, rail)
                dmin, imin, tmin = side_minimum(side, dz, [y], np.array([roll]), np.array([yaw]), rdy, rail_q=qr,
                                                zc=[zc], rail=rail)
            dmin, imin, tmin = dmin[0], imin[0], tmin[0]
            rows, overflow = [], False
            if dmin < 0.0:
                if options.single_point:
                    rows = [contact_properties(side, imin, tmin, y, zc, roll, yaw, rdy, rdz, rail)]
                    rows[0][C_GAP] = 0.0
                else:
                    gap = np.where(dz[0] < BIG, dz[0] - dmin, BIG)
                    at_pose = _ApproachOptions(approach=-dmin, eps_s=options.eps_s)
                    rows, overflow = detect_contacts(side, gap, y, zc, roll, yaw, at_pose, rdy, rdz, rail, zc_gap=zc,
                                                     dmin=dmin)
            side_out[b, k, S_DMIN] = dmin
            _store_wheel(side_out, contact, b, k, rows, overflow)
            for c, row in enumerate(rows):
                overlap = -(dmin + row[C_GAP])
                contact[b, k, c, C_VERTICAL_OVERLAP] = overlap
                contact[b, k, c, C_NORMAL_APPROACH] = overlap * np.cos(row[C_ANGLE])
            overlap_curvature(side.wheel[:, WHEEL_ETA], dz[0], contact[b, k], len(rows))
    return {"side": side_out, "contact": contact}


def _crossing(eta, gaps, start, step, bound, eta_c):
    """The kernel's overlap_crossing: distance from eta_c to where gaps (absolute, n) starting at
    ``start`` and walking by ``step`` first reach 0; -1 when ``bound`` is reached first."""
    j = start
    while j != bound and gaps[j + step] < 0.0:
        j += step
    if j == bound:
        return -1.0
    g_in, g_out = gaps[j], gaps[j + step]
    e_in, e_out = eta[j], eta[j + step]
    if g_out >= 0.5 * BIG:
        return abs(e_in - eta_c)
    return abs(e_in + (e_out - e_in) * (g_in / (g_in - g_out)) - eta_c)


def overlap_curvature(eta, gaps, contact, count):
    """The relative lateral curvature of each contact from its overlap region, written into
    contact[c, C_LATERAL_CURV] (the kernel's ``overlap_curvature``; docs/mechanics.md).

    eta (n,) the wheel points' lateral coordinate [m]; gaps (n,) their absolute gaps at the pose
    [m] (BIG: no rail); contact (C, C_NCOL_FORCES) the wheel's contacts in lateral order, ``count``
    of them, with C_INDEX, C_ANGLE, C_WHEEL_CURV, C_RAIL_CURV and C_VERTICAL_OVERLAP set.
    """
    n = eta.shape[0]
    for c in range(count):
        x = contact[c, C_INDEX]
        i_c = int(np.floor(x + 0.5))
        left, right = 0, n - 1
        if c > 0:
            left = max(0, int(np.floor(0.5 * (x + contact[c - 1, C_INDEX]))) + 1)
        if c + 1 < count:
            right = min(n - 1, int(np.floor(0.5 * (x + contact[c + 1, C_INDEX]))))
        b_point = 0.5 * (contact[c, C_WHEEL_CURV] + contact[c, C_RAIL_CURV])
        curvature = b_point
        overlap = contact[c, C_VERTICAL_OVERLAP]
        if overlap > 0.0 and left <= i_c <= right and gaps[i_c] < 0.0:
            i0 = int(np.floor(x))
            i1 = min(i0 + 1, n - 1)
            f = x - i0
            eta_c = (1.0 - f) * eta[i0] + f * eta[i1]
            cos_d = np.cos(contact[c, C_ANGLE])
            cos3 = cos_d * cos_d * cos_d
            c2 = b_point / cos3
            widths = [_crossing(eta, gaps, i_c, -1, left, eta_c), _crossing(eta, gaps, i_c, 1, right, eta_c)]
            if b_point > 0.0 and c2 > 0.0:  # cos(angle) < 0 (a rolled rail past vertical): no parabola
                exact = np.sqrt(overlap / c2)
                parabola = -overlap + c2 * (eta - eta_c) ** 2
                for side, (step, end) in enumerate(((-1, 0), (1, n - 1))):
                    if widths[side] > 0.0:
                        sampled = _crossing(eta, parabola, i_c, step, end, eta_c)
                        if sampled > 0.0:
                            widths[side] *= exact / sampled
            w_left, w_right = widths
            half = -1.0
            if w_left > 0.0 and w_right > 0.0:
                half = 0.5 * (w_left + w_right)
            elif w_left > 0.0:
                half = w_left
            elif w_right > 0.0:
                half = w_right
            if half > 0.0:
                curvature = overlap * cos3 / (half * half)
        contact[c, C_LATERAL_CURV] = curvature


class _ApproachOptions:
    """The two options detect_contacts reads, for the approach of a given pose."""

    def __init__(self, approach, eps_s):
        self.approach = approach
        self.eps_s = eps_s

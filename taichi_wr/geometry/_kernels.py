"""Taichi kernels of the multi-point contact search (f64).

The per-wheel building blocks are ``@ti.func`` so that the dynamics kernel calls them inside its
own time loop at a given pose (lateral, vertical, roll, yaw) with given rail displacements (lateral,
vertical and roll of each rail), without the roll iteration:

* :func:`tracing_point` - eq 3-5 for one wheel point;
* :func:`rail_z`, :func:`rail_height` - Hermite lookup of the rail table;
* :func:`rail_frame` - a displaced and rolled rail as seen by the distance function;
* :func:`point_gap` - distance function dz of wheel point i (eq 8);
* :func:`side_minimum` - refined dmin of one wheel (eq 7);
* :func:`side_contacts` - extreme points and multi-point criteria (eq 10-19), writing up to
  MAX_CONTACTS contacts per wheel into fixed-size outputs;
* :func:`wheel_contacts` - C1 only or eq 10-19, and the per-wheel outputs (static search);
* :func:`wheel_contacts_window` - the same at a given pose, one pass over the points (or a
  window of them) with the gaps buffered for eq 10-19 (at-pose calls and the time loop).

Arguments are grouped (``# Model`` / ``# Data in`` / ``# Data out``): the device tables travel as one
:data:`ContactTables` argpack, a wheel being evaluated as one :data:`WheelCtx` struct, a rail as one
:data:`RailFrame` struct, the search options as one struct (tests/test_kernel_signatures.py holds
every kernel and ti.func to at most 12 parameters).

:func:`kernel_static_contact` is the batched static kernel: the outer loop over poses runs in
parallel, everything per pose is serial (deterministic). It mirrors
:mod:`taichi_wr.geometry.reference` line by line; tests compare the two.
"""

# No "from __future__ import annotations": Taichi reads the annotations as objects.

import taichi as ti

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
    WHEEL_CURV,
    WHEEL_ETA,
    WHEEL_R,
    WHEEL_SLOPE,
    WHEEL_TAND,
    WHEEL_U,
)
from taichi_wr.types import (
    BIG,
    GUESS_DY,
    GUESS_HEADER,
    GUESS_N,
    GUESS_Y0,
    GUESS_YAW_LIMIT,
    BLOCK_CHORD,
    BLOCK_DEV_HI,
    BLOCK_ETA_HI,
    BLOCK_ETA_LO,
    BLOCK_R_HI,
    BLOCK_R_LO,
    BLOCK_SIZE,
    BLOCK_TAND,
    MONOTONE_ROLL_LIMIT,
    WINDOW_LATERAL_REACH,
    WINDOW_ROLL_LIMIT,
    C_ANGLE,
    C_GAP,
    C_INDEX,
    C_LATERAL_CURV,
    C_NORMAL_APPROACH,
    C_RADIUS,
    C_RAIL_CURV,
    C_RAIL_Q,
    C_RAIL_Z,
    C_VERTICAL_OVERLAP,
    C_WHEEL_CURV,
    C_WHEEL_SLOPE,
    C_WHEEL_U,
    C_X,
    C_Y,
    C_Z,
    MAX_CONTACTS,
    P_ITER,
    P_RESID,
    P_RESOLVED,
    P_ROLL,
    P_STATUS,
    P_ZC,
    RAIL_DY,
    RAIL_DZ,
    RAIL_ROLL,
    S_C1,
    S_DMIN,
    S_NCONT,
    S_OVERFLOW,
    Status,
)

STATUS_OK = int(Status.OK)
STATUS_NO_BRACKET = int(Status.NO_BRACKET)
STATUS_NOT_CONVERGED = int(Status.NOT_CONVERGED)
STATUS_NO_CONTACT = int(Status.NO_CONTACT)

_NDF = ti.types.ndarray(dtype=ti.f64)
vec3 = ti.types.vector(3, ti.f64)
vec4 = ti.types.vector(4, ti.f64)

#: The device-resident contact model (types.DeviceContactModel.pack): wheel (P, 2, n, 6), rail
#: (P, 2, nt, 5), grid (P, 2, 6), Hertz table (N_h, 3), Kalker table (2, 4, 10, 3); the bounds of
#: the windows and the static search (types.window_bounds, window_slope_near,
#: window_yaw_sensitivity, point_blocks, rail_range_max).
ContactTables = ti.types.argpack(
    wheel=ti.types.ndarray(dtype=ti.f64, ndim=4),
    rail=ti.types.ndarray(dtype=ti.f64, ndim=4),
    grid=ti.types.ndarray(dtype=ti.f64, ndim=3),
    hertz=ti.types.ndarray(dtype=ti.f64, ndim=2),
    kalker=ti.types.ndarray(dtype=ti.f64, ndim=4),
    bounds=ti.types.ndarray(dtype=ti.f64, ndim=3),
    slope_near=ti.types.ndarray(dtype=ti.f64, ndim=3),
    yaw_sens=ti.types.ndarray(dtype=ti.f64, ndim=3),
    blocks=ti.types.ndarray(dtype=ti.f64, ndim=4),
    rail_max=ti.types.ndarray(dtype=ti.f64, ndim=5),
    guess=ti.types.ndarray(dtype=ti.f64, ndim=3),
)

#: Scratch of the at-pose contact search: the contact-window state (B, 2, WIN_NCOL) and the gap
#: buffer (B, 2, n) of every wheel (wheel_contacts_window).
ContactScratch = ti.types.argpack(
    win=ti.types.ndarray(dtype=ti.f64, ndim=3),
    gaps=ti.types.ndarray(dtype=ti.f64, ndim=3),
)

#: Columns of ``ContactTables.bounds`` (P, 2, BOUND_NCOL), per profile set and side, for the
#: contact window's rescan rule: the steepest rail slope |dz/dq|, the steepest wheel |tan delta|,
#: the largest distance of a wheel point from the wheelset centre [m], and of a rail-table point
#: from the rail's roll pivot [m].
#: BOUND_YAW_LIMIT, BOUND_YAW_SENS: the window rule's yaw limit [rad] and largest yaw sensitivity
#: K [m] of the wheel points (types.window_bounds, types.window_yaw_sensitivity).
#: BOUND_Z_END_LO, BOUND_Z_END_HI: the highest rail point near the table's first and last node [m].
#: BOUND_MONO_DIR, BOUND_MONO_YAW: the direction of the tracing points' lateral order and its yaw
#: limit [rad] (types.trace_monotonicity; the static search's table-range restriction).
(BOUND_RAIL_SLOPE, BOUND_WHEEL_TAND, BOUND_WHEEL_REACH, BOUND_RAIL_REACH, BOUND_YAW_LIMIT, BOUND_YAW_SENS,
 BOUND_Z_END_LO, BOUND_Z_END_HI, BOUND_MONO_DIR, BOUND_MONO_YAW) = range(10)
BOUND_NCOL = 10

#: Columns of the contact-window state (B, 2, WIN_NCOL) per wheel: valid (0/1), first and last
#: wheel point of the window, and the pose and rail state of the last full scan (centre height,
#: lateral, roll, yaw; rail lateral, vertical, roll).
#: WIN_MARGIN: the per-point rescan margin of that scan [m] (wheel_contacts_window); WIN_SCANS and
#: WIN_POINTS count the full scans and the wheel points evaluated since the window state was
#: zeroed (diagnostics: where the contact search's time goes). WIN_SKIN: the wheel's own skin [m]
#: (0: not set yet, the caller's skin), WIN_AGE: steps its current window has been used
#: (the adaptive skin, wheel_contacts_window).
(WIN_VALID, WIN_LO, WIN_HI, WIN_ZC, WIN_Y, WIN_ROLL, WIN_YAW, WIN_RAIL_DY, WIN_RAIL_DZ, WIN_RAIL_ROLL, WIN_MARGIN,
 WIN_YAW_MARGIN, WIN_SCANS, WIN_POINTS, WIN_SKIN, WIN_AGE) = range(16)
WIN_NCOL = 16
#: Points on each side of the in-skin span that the window keeps (the parabola refinement and the
#: minimum test of a penetrating point read its two neighbours on each side).
WINDOW_DILATION = 2
#: The window is used while the bound on how far any gap can have moved since the last full scan
#: stays below this share of the skin (a factor 2 of safety on the bound itself).
WINDOW_BOUND_SHARE = 0.5
#: On a full scan a point joins the window while its gap is below skin (1 + min(S, cap)), S the
#: steepest rail slope near it (see side_minimum_window): points over a steep gauge face then
#: keep larger margins, so the window is rescanned less often. The cap keeps the far flange of an
#: inner wheel (over the gauge face, gaps of several mm) out of the window. 30: the least work per
#: step on the R400 run among 0, 3, 10, 30 and 46 (docs/timeloop.md); any value gives the same
#: results (the rule is exact for every window).
WINDOW_SLOPE_CAP = 30.0
#: The adaptive skin: each wheel keeps its own skin, between WINDOW_SKIN_MIN and WINDOW_SKIN_MAX
#: times the caller's. When a window ends (the next step needs a full scan) after fewer than
#: WINDOW_AGE_SHORT steps, the next window's skin is doubled (the full scans' cost, ~n points each,
#: outweighs the window's points); after more than WINDOW_AGE_LONG steps it is halved (the window
#: can be narrower). Any skin gives the same results (the rule is exact for every window): the
#: skin changes only the work (docs/timeloop.md, "The adaptive skin").
WINDOW_SKIN_MIN = 0.25
WINDOW_SKIN_MAX = 1.0
WINDOW_AGE_SHORT = 40.0
WINDOW_AGE_LONG = 120.0

#: One wheel being evaluated: wheelset b, profile set p, side k, wheelset lateral position y [m],
#: centre height zc0 at which gaps are measured and zc at which positions are reported [m], roll
#: and yaw [rad].
WheelCtx = ti.types.struct(b=ti.i32, p=ti.i32, k=ti.i32, y=ti.f64, zc0=ti.f64, zc=ti.f64, roll=ti.f64, yaw=ti.f64)

#: A rail as the distance function sees it: lateral and vertical displacement dy, dz [m] and roll
#: [rad] in the track frame; the roll as a rotation in the rail's (q outward, z) plane: cos, sin of
#: sign_k * roll, the pivot (pq, pz) [m], rolled = 0 when the roll is exactly zero (then every
#: formula is the unrolled one, bit for bit); top: bound on the height of the rolled rail relative
#: to its displaced frame [m] (for pruning).
RailFrame = ti.types.struct(
    dy=ti.f64, dz=ti.f64, roll=ti.f64, c=ti.f64, s=ti.f64, pq=ti.f64, pz=ti.f64, top=ti.f64, rolled=ti.i32
)

#: The grid of one rail table: first station q0 [m], spacing dq [m] and its inverse [1/m], the last
#: table coordinate s_max = n - 1 and the last cell j_max = n - 2 (as floats).
RailGrid = ti.types.struct(q0=ti.f64, dq=ti.f64, inv_dq=ti.f64, s_max=ti.f64, j_max=ti.f64)

#: Options of the static search: centre height of the first evaluation zc0 [m], eps_t [m], eps_s,
#: roll_slope (distance between the contacts, for the Newton floor) [m], roll_bracket [rad],
#: max_iter, single_point, store_distance, prescribed_roll (0/1) and its value [rad], window_half:
#: 0 for the exhaustive search, else the windowed one's half-width in wheel points.
StaticSearch = ti.types.struct(
    zc0=ti.f64,
    eps_t=ti.f64,
    eps_s=ti.f64,
    roll_slope=ti.f64,
    roll_bracket=ti.f64,
    max_iter=ti.i32,
    single_point=ti.i32,
    store_distance=ti.i32,
    prescribed_roll=ti.i32,
    roll_value=ti.f64,
    window_half=ti.i32,
)

#: Options of the at-pose search: eps_s (eq 19) and single_point (0/1).
AtPoseSearch = ti.types.struct(eps_s=ti.f64, single_point=ti.i32)

#: Margin added to the pruning bound of a rolled rail [m]: the rolled-rail gap is the vertical
#: distance to the rail's tangent at the rotated point (exact for a straight surface), which can
#: differ from the true vertical gap by a second-order amount far below this.
ROLLED_PRUNING_MARGIN = 1.0e-6


def is_absent(arg) -> bool:
    """Compile-time test for an optional template argument passed as None (Taichi scope has no 'is')."""
    return arg is None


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
def rail_grid(cm: ti.template(), p: ti.i32, k: ti.i32):
    """The :data:`RailGrid` of the rail table of profile set p, side k (read once per loop)."""
    dq = cm.grid[p, k, GRID_DQ]
    nv = ti.cast(cm.grid[p, k, GRID_N], ti.i32)
    return RailGrid(q0=cm.grid[p, k, GRID_Q0], dq=dq, inv_dq=1.0 / dq, s_max=ti.cast(nv - 1, ti.f64),
                    j_max=ti.cast(nv - 2, ti.f64))


@ti.func
def grid_cell(grid: ti.template(), q: ti.f64):
    """Table cell j, local coordinate t in [0, 1], spacing dq and inside flag of outward position q
    on a :data:`RailGrid`."""
    s = (q - grid.q0) * grid.inv_dq
    inside = (s >= 0.0) and (s <= grid.s_max)
    # Truncation of the clamped s is its floor; outside the table the clamp keeps j valid.
    j = ti.cast(ti.min(ti.max(s, 0.0), grid.j_max), ti.i32)
    t = 0.0
    if inside:
        t = s - ti.cast(j, ti.f64)
    return j, t, grid.dq, inside


@ti.func
def over_table_interior(grid: ti.template(), q: ti.f64):
    """Whether outward position q lies at least one cell inside both ends of the rail table of a
    :data:`RailGrid`: a minimum over the first or last cell lies where the profile was cut off,
    and the real contact is outside the table (the minima drop it)."""
    s = (q - grid.q0) * grid.inv_dq
    return s >= 1.0 and s <= grid.s_max - 1.0


@ti.func
def rail_cell(cm: ti.template(), p: ti.i32, k: ti.i32, q: ti.f64):
    """Table cell j, local coordinate t in [0, 1], spacing dq and inside flag of outward position q."""
    return grid_cell(rail_grid(cm, p, k), q)


@ti.func
def grid_rail_z(cm: ti.template(), grid: ti.template(), p: ti.i32, k: ti.i32, q: ti.f64):
    """:func:`rail_z` on the table's :data:`RailGrid`, read once before a loop over wheel points
    (the same bits; rail_z reads the grid and divides 1 / dq at every call)."""
    j, t, dq, inside = grid_cell(grid, q)
    b = cm.rail[p, k, j, RAIL_DZDQ] * dq
    z = cm.rail[p, k, j, RAIL_Z] + t * (b + t * (cm.rail[p, k, j, RAIL_C2] + t * cm.rail[p, k, j, RAIL_C3]))
    return z, inside


@ti.func
def rail_z(cm: ti.template(), p: ti.i32, k: ti.i32, q: ti.f64):
    """Rail height only (the hot path of the distance function): (z, inside).

    Horner form of the cell's cubic Hermite polynomial with precomputed coefficients.
    """
    return grid_rail_z(cm, rail_grid(cm, p, k), p, k, q)


@ti.func
def rail_height(cm: ti.template(), p: ti.i32, k: ti.i32, q: ti.f64):
    """Hermite lookup of the rail table of profile set p, side k at outward position q.

    Returns (z, dz/dq, curvature, inside).
    """
    j, t, dq, inside = rail_cell(cm, p, k, q)
    b = cm.rail[p, k, j, RAIL_DZDQ] * dq
    c2 = cm.rail[p, k, j, RAIL_C2]
    c3 = cm.rail[p, k, j, RAIL_C3]
    z = cm.rail[p, k, j, RAIL_Z] + t * (b + t * (c2 + t * c3))
    dz = (b + t * (2.0 * c2 + 3.0 * t * c3)) * (1.0 / dq)
    curv = (1 - t) * cm.rail[p, k, j, RAIL_CURV] + t * cm.rail[p, k, j + 1, RAIL_CURV]
    return z, dz, curv, inside


@ti.func
def rail_frame(cm: ti.template(), p: ti.i32, k: ti.i32, dy: ti.f64, dz: ti.f64, roll: ti.f64):
    """The :data:`RailFrame` of rail k displaced by (dy, dz) [m] and rolled by ``roll`` [rad].

    A rail roll theta_r (right-hand about +x, like the wheelset's) rotates the rail about its pivot;
    in the rail's own (q outward, z) plane that is a rotation by sign_k * theta_r. ``top`` bounds
    the height of every point of the rolled table: pz + |s| max|q - pq| + c (zmax - pz).
    """
    sign = side_sign(k)
    pq = cm.grid[p, k, GRID_PIVOT_Q]
    pz = cm.grid[p, k, GRID_PIVOT_Z]
    zmax = cm.grid[p, k, GRID_ZMAX]
    # An unrolled rail needs no trigonometry: cos 0 = 1, and sin(+-0) differs from 0 only in the
    # sign of zero, which no unrolled formula reads (every formula with c or s is the rolled one).
    c = 1.0
    s = 0.0
    rolled = 0
    top = zmax
    if roll != 0.0:
        a = sign * roll
        c = ti.cos(a)
        s = ti.sin(a)
        rolled = 1
        q0 = cm.grid[p, k, GRID_Q0]
        q1 = q0 + cm.grid[p, k, GRID_DQ] * (cm.grid[p, k, GRID_N] - 1.0)
        reach = ti.max(ti.abs(q0 - pq), ti.abs(q1 - pq))
        top = pz + ti.abs(s) * reach + c * (zmax - pz) + ROLLED_PRUNING_MARGIN
    return RailFrame(dy=dy, dz=dz, roll=roll, c=c, s=s, pq=pq, pz=pz, top=top, rolled=rolled)


@ti.func
def unrolled_frame(cm: ti.template(), p: ti.i32, k: ti.i32):
    """rail_frame(cm, p, k, 0, 0, 0) without its trigonometry: the undisplaced, unrolled rail of the
    static search (c = 1, s = 0, top = GRID_ZMAX; rail_frame's s = sin(+-0) differs only in the
    sign of zero, which no unrolled formula reads)."""
    return RailFrame(dy=0.0, dz=0.0, roll=0.0, c=1.0, s=0.0, pq=cm.grid[p, k, GRID_PIVOT_Q], pz=cm.grid[p, k, GRID_PIVOT_Z],
                     top=cm.grid[p, k, GRID_ZMAX], rolled=0)


@ti.func
def to_rail_coordinates(rf: ti.template(), q: ti.f64, zr: ti.f64):
    """A point (q outward, z) relative to the displaced rail, in the unrolled rail's table frame."""
    dq = q - rf.pq
    dzp = zr - rf.pz
    return rf.pq + rf.c * dq + rf.s * dzp, rf.pz - rf.s * dq + rf.c * dzp


@ti.func
def rolled_gap(cm: ti.template(), p: ti.i32, k: ti.i32, rf: ti.template(), q: ti.f64, zw: ti.f64):
    """Vertical gap of a point (q, zw) above a rolled rail: (gap, inside, q in the rail's table frame).

    The point is turned back into the rail's table frame (q', z'), where the gap along the rail's
    own vertical is z' - z_rail(q'); the track-vertical gap to the rail's tangent there is that
    divided by (cos a - z_rail'(q') sin a) (exact for a locally straight rail surface).
    """
    qr, zr = to_rail_coordinates(rf, q, zw)
    z, dzdq, curv, inside = rail_height(cm, p, k, qr)
    gap = (zr - z) / (rf.c - dzdq * rf.s)
    return gap, inside, qr


@ti.func
def tracing_point_gap(cm: ti.template(), w: ti.template(), rf: ti.template(), py: ti.f64, pz: ti.f64, ok: ti.i32, zc: ti.f64) -> ti.f64:
    """Gap [m] of a tracing point (lateral py, vertical pz and ok from :func:`tracing_point`) of wheel ``w`` above
    its displaced (and possibly rolled) rail at centre height zc; BIG where no rail lies below."""
    p = w.p
    k = w.k
    q = side_sign(k) * (w.y + py - rf.dy)
    gap = BIG
    if rf.rolled == 0:
        zr, inside = rail_z(cm, p, k, q)
        if ok and inside:
            gap = zc + pz - (zr + rf.dz)
    else:
        g, inside, qr = rolled_gap(cm, p, k, rf, q, zc + pz - rf.dz)
        if ok and inside:
            gap = g
    return gap


@ti.func
def point_gap(cm: ti.template(), w: ti.template(), rf: ti.template(), i: ti.i32, zc: ti.f64, axle: ti.template()) -> ti.f64:
    """Distance function dz of wheel point i of wheel ``w`` at centre height zc (eq 8); BIG where no rail below."""
    p = w.p
    k = w.k
    px, py, pz, ok = tracing_point(cm.wheel[p, k, i, WHEEL_ETA], cm.wheel[p, k, i, WHEEL_R], cm.wheel[p, k, i, WHEEL_TAND], axle)
    return tracing_point_gap(cm, w, rf, py, pz, ok, zc)


@ti.func
def hermite_radius(cm: ti.template(), p: ti.i32, k: ti.i32, i: ti.i32, j: ti.i32, s: ti.f64) -> ti.f64:
    """The wheel radius [m] at the fraction s of the way from point i to point j (eta linear in
    s), cubic Hermite from the points' radii and slopes dR/d eta: on the profile to O(h^4), where
    a linear R lies on its chord (h^2 kappa / 8 inside a convex flange, as much as a refinement
    gains). Symmetric: (i, j, s) and (j, i, 1 - s) give the same radius."""
    d = cm.wheel[p, k, j, WHEEL_ETA] - cm.wheel[p, k, i, WHEEL_ETA]
    s2 = s * s
    s3 = s2 * s
    return ((2.0 * s3 - 3.0 * s2 + 1.0) * cm.wheel[p, k, i, WHEEL_R] + (s3 - 2.0 * s2 + s) * d * cm.wheel[p, k, i, WHEEL_TAND]
            + (3.0 * s2 - 2.0 * s3) * cm.wheel[p, k, j, WHEEL_R] + (s3 - s2) * d * cm.wheel[p, k, j, WHEEL_TAND])


@ti.func
def fractional_gap(cm: ti.template(), w: ti.template(), rf: ti.template(), i: ti.i32, t: ti.f64, zc: ti.f64, axle: ti.template()) -> ti.f64:
    """Gap [m] of the wheel point interpolated at index i + t (eta and tan delta linearly, R by
    :func:`hermite_radius`, as :func:`write_contact` reports it) at centre height zc; BIG where
    it has no rail below."""
    p = w.p
    k = w.k
    n = cm.wheel.shape[2]
    j = i + 1
    if t < 0.0:
        j = i - 1
    j = ti.min(ti.max(j, 0), n - 1)
    wt = ti.abs(t)
    eta = (1 - wt) * cm.wheel[p, k, i, WHEEL_ETA] + wt * cm.wheel[p, k, j, WHEEL_ETA]
    radius = hermite_radius(cm, p, k, i, j, wt)
    tand = (1 - wt) * cm.wheel[p, k, i, WHEEL_TAND] + wt * cm.wheel[p, k, j, WHEEL_TAND]
    px, py, pz, ok = tracing_point(eta, radius, tand, axle)
    return tracing_point_gap(cm, w, rf, py, pz, ok, zc)


@ti.func
def polished_minimum(cm: ti.template(), w: ti.template(), rf: ti.template(), i: ti.i32, t: ti.f64, g_i: ti.f64, offset: ti.f64, zc: ti.f64, axle: ti.template()):
    """The refined value of a discrete minimum g_i [m] at point i, whose parabola vertex is at i + t:
    the gap of the interpolated wheel point there (:func:`fractional_gap`: the point reported as
    the contact) less ``offset`` (g_i's reference: 0 for absolute gaps, dmin for gaps relative to
    it) when that is below g_i, else g_i at t = 0. Returns (value, t).

    The parabola's own vertex value is not used: across an index switch (i to i + 1, t = +-0.5)
    it jumps by a third-difference term (micrometres on steep flanks, where the roll iteration
    then found no root), and on a strongly asymmetric stencil it undershoots; the interpolated
    point's gap is continuous there (both stencils give the same point) and is by construction
    the overlap of the reported contact point."""
    value = g_i
    t_out = 0.0
    g_t = fractional_gap(cm, w, rf, i, t, zc, axle) - offset
    if g_t < g_i:
        value = g_t
        t_out = t
    return value, t_out


@ti.func
def stencil_minimum(g_m2: ti.f64, g_m1: ti.f64, g_0: ti.f64):
    """The parabola through three consecutive evaluated gaps (BIG: not evaluated) when the middle
    one is a local minimum (g_m1 <= g_m2, g_m1 < g_0, the criterion of side_contacts): (value, t,
    1), else (BIG, 0, 0). The denominator is then positive."""
    value = BIG
    t = 0.0
    found = 0
    if g_m2 < BIG and g_m1 < BIG and g_0 < BIG and g_m1 <= g_m2 and g_m1 < g_0:
        den = g_m2 - 2.0 * g_m1 + g_0
        value = g_m1 - 0.125 * (g_m2 - g_0) ** 2 / den
        t = 0.5 * (g_m2 - g_0) / den
        found = 1
    return value, t, found


@ti.func
def other_minimum(cm: ti.template(), w: ti.template(), rf: ti.template(), dmin: ti.f64, best_i: ti.i32, t: ti.f64, r_i: ti.i32, r_t: ti.f64, r_g: ti.f64, r_q: ti.f64, zc: ti.f64, axle: ti.template()):
    """dmin, index and t of a wheel after its lowest-parabola local minimum r_i (gap r_g, vertex
    r_t, rail-table coordinate r_q) is polished too and taken where lower than dmin (a minimum at
    best_i). On a steep flank the gap can change by 0.1 mm from one point to the next, and a local
    minimum a few micrometres above the discrete one then dips below it between two points; the
    roll iteration and the contacts see that dip (else a contact's gap could be below zero). The
    last cells of the rail table are excluded as for the discrete minimum."""
    d_out = dmin
    i_out = best_i
    t_out = t
    if dmin < BIG and r_i >= 0 and r_i != best_i and over_table_interior(rail_grid(cm, w.p, w.k), r_q):
        v, tv = polished_minimum(cm, w, rf, r_i, r_t, r_g, 0.0, zc, axle)
        if v < dmin:
            d_out = v
            i_out = r_i
            t_out = tv
    return d_out, i_out, t_out


@ti.func
def side_minimum(cm: ti.template(), w: ti.template(), rf: ti.template()):
    """Refined minimum of the distance function of wheel ``w`` at height w.zc0: (dmin, index, t) (eq 7).

    Pruning that keeps the result of evaluating every point: a wheel point whose height above the
    highest point of the interpolated rail (GRID_ZMAX, cell maxima included; for a rolled rail the
    bound ``rf.top``) already exceeds the best gap so far cannot be the minimum, and a point with
    no rail below it has gap BIG; neither needs the rail lookup. The neighbours of the final
    minimum are evaluated exactly afterwards for the parabola, whose vertex is polished
    (:func:`polished_minimum`); the lowest-parabola local minimum among the evaluated points is
    polished too and taken where lower (:func:`other_minimum`; docs/geometry.md "Refined minima").
    """
    p = w.p
    k = w.k
    y = w.y
    zc = w.zc0
    axle = axle_direction(w.roll, w.yaw)
    n = cm.wheel.shape[2]
    z_top = rf.top + rf.dz
    grid = rail_grid(cm, p, k)
    sign = side_sign(k)
    best = BIG
    best_i = 0
    best_q = 0.0
    # the lowest-parabola local minimum among the evaluated stencils (other_minimum)
    g_m2 = BIG
    g_m1 = BIG
    q_m1 = 0.0
    r_best = BIG
    r_i = -1
    r_t = 0.0
    r_g = BIG
    r_q = 0.0
    for i in range(n):
        px, py, pz, ok = tracing_point(cm.wheel[p, k, i, WHEEL_ETA], cm.wheel[p, k, i, WHEEL_R], cm.wheel[p, k, i, WHEEL_TAND], axle)
        q = sign * (y + py - rf.dy)
        g_i = BIG
        if rf.rolled == 0:
            s = (q - grid.q0) * grid.inv_dq  # the same table coordinate as rail_cell computes
            if ok and s >= 0.0 and s <= grid.s_max and zc + pz - z_top < best:
                zr, inside = grid_rail_z(cm, grid, p, k, q)
                g = zc + pz - (zr + rf.dz)
                if inside:
                    g_i = g
                if inside and g < best:
                    best = g
                    best_i = i
                    best_q = q
        else:
            if ok and zc + pz - z_top < best:
                g, inside, qr = rolled_gap(cm, p, k, rf, q, zc + pz - rf.dz)
                if inside:
                    g_i = g
                q = qr
                if inside and g < best:
                    best = g
                    best_i = i
                    best_q = qr
        r, r_ti, found = stencil_minimum(g_m2, g_m1, g_i)
        if found == 1 and r < r_best:
            r_best, r_i, r_t, r_g, r_q = r, i - 1, r_ti, g_m1, q_m1
        g_m2 = g_m1
        g_m1 = g_i
        q_m1 = q
    if best < BIG:
        # A minimum at an end of the wheel profile or over the last cell of the rail table lies
        # where the profiles were cut off: the real contact is outside them, so there is none.
        if best_i == 0 or best_i == n - 1 or not over_table_interior(grid, best_q):
            best = BIG
            best_i = 0
    dmin = best
    t = 0.0
    if best < BIG and best_i > 0 and best_i < n - 1:
        g_left = point_gap(cm, w, rf, best_i - 1, zc, axle)
        g_right = point_gap(cm, w, rf, best_i + 1, zc, axle)
        den = g_left - 2.0 * best + g_right
        if g_left < BIG and g_right < BIG and den > 0.0:
            dmin, t = polished_minimum(cm, w, rf, best_i, 0.5 * (g_left - g_right) / den, best, 0.0, zc, axle)
    dmin, best_i, t = other_minimum(cm, w, rf, dmin, best_i, t, r_i, r_t, r_g, r_q, zc, axle)
    return dmin, best_i, t


#: Margin [m] of the block bounds (block_bound, rail_max_over): the tracing points and gaps they
#: bound are computed with rounding errors of some 1e-16 m; a skipped block's bound clears its
#: threshold by this much.
BLOCK_MARGIN = 1.0e-9


@ti.func
def block_pz_lo(cm: ti.template(), w: ti.template(), axle: ti.template(), beta: ti.i32, b_f: ti.f64) -> ti.f64:
    """pz_lo of :func:`block_bound` alone (b_f = sqrt(axle[4]) = 1 / sqrt(s2))."""
    p = w.p
    k = w.k
    da = cm.blocks[p, k, beta, BLOCK_R_HI] * cm.blocks[p, k, beta, BLOCK_TAND] * axle[3] * axle[4]
    lz = axle[2]
    return (ti.min(lz * (cm.blocks[p, k, beta, BLOCK_ETA_LO] - da), lz * (cm.blocks[p, k, beta, BLOCK_ETA_HI] + da))
            - axle[1] * cm.blocks[p, k, beta, BLOCK_R_HI] * b_f - BLOCK_MARGIN)


@ti.func
def block_bound(cm: ti.template(), w: ti.template(), axle: ti.template(), beta: ti.i32, b_f: ti.f64):
    """Bounds of the tracing points (eq 4-5) of block ``beta`` of wheel points at the pose of ``w``:
    (pz_lo, q_lo, q_hi): every point of the block's extended segment (types.point_blocks: points
    beta M - 2 .. beta M + M + 1 and every point interpolated between two of them) has pz >= pz_lo
    and its tracing point's table coordinate q (undisplaced rail) in [q_lo, q_hi] (or no rail below).
    b_f = sqrt(axle[4]) = 1 / sqrt(s2), computed once per pass.

    Interval arithmetic on tracing_point's own expressions, with eta in [e0, e1], R in [r0, r1]
    (R > 0) and |tan delta| <= tm from the block's row, u = lx^2 >= 0, s2 = ly^2 + lz^2, ly > 0:
    a0 = eta - R t u / s2 in [e0 - r1 tm u / s2, e1 + r1 tm u / s2]; b0 = R sqrt(s2 - t^2 u) / s2 in
    [r0 x / (s2 sqrt(s2)), r1 / sqrt(s2)] with x = max(s2 - tm^2 u, 0) (sqrt(x) >= x / sqrt(s2) for
    x <= s2; a point with s2 - t^2 u < 0 has no tracing point: gap BIG); pz = lz a0 - ly b0 >=
    min(lz a0_lo, lz a0_hi) - ly b0_hi; py = ly a0 + lz b0 within [ly a0_lo + min(lz b0), ly a0_hi
    + max(lz b0)], q = sign (y + py). pz_lo is lowered by BLOCK_MARGIN and the q range widened by it
    (rounding)."""
    p = w.p
    k = w.k
    ly = axle[1]
    lz = axle[2]
    u = axle[3]
    inv_s2 = axle[4]
    e0 = cm.blocks[p, k, beta, BLOCK_ETA_LO]
    e1 = cm.blocks[p, k, beta, BLOCK_ETA_HI]
    r0 = cm.blocks[p, k, beta, BLOCK_R_LO]
    r1 = cm.blocks[p, k, beta, BLOCK_R_HI]
    tm = cm.blocks[p, k, beta, BLOCK_TAND]
    da = r1 * tm * u * inv_s2
    a_lo = e0 - da
    a_hi = e1 + da
    b_lo = r0 * ti.max(1.0 / inv_s2 - tm * tm * u, 0.0) * inv_s2 * b_f
    b_hi = r1 * b_f
    pz_lo = ti.min(lz * a_lo, lz * a_hi) - ly * b_hi - BLOCK_MARGIN
    py_lo = ly * a_lo + ti.min(lz * b_lo, lz * b_hi) - BLOCK_MARGIN
    py_hi = ly * a_hi + ti.max(lz * b_lo, lz * b_hi) + BLOCK_MARGIN
    sign = side_sign(k)
    q1 = sign * (w.y + py_lo)
    q2 = sign * (w.y + py_hi)
    return pz_lo, ti.min(q1, q2), ti.max(q1, q2)


@ti.func
def rail_cells_over(cm: ti.template(), p: ti.i32, k: ti.i32, q_lo: ti.f64, q_hi: ti.f64):
    """The rail cells j0 .. j1 of q_lo and q_hi, every cell between and one more on each side
    (rounding of the cell index), as the two sparse-table entries that cover them
    (types.rail_range_max): (level, j0, j1 - 2^level + 1)."""
    q0 = cm.grid[p, k, GRID_Q0]
    inv_dq = 1.0 / cm.grid[p, k, GRID_DQ]
    j_last = cm.grid[p, k, GRID_N] - 2.0
    j0 = ti.cast(ti.min(ti.max((q_lo - q0) * inv_dq - 1.0, 0.0), j_last), ti.i32)
    j1 = ti.cast(ti.min(ti.max((q_hi - q0) * inv_dq + 1.0, 0.0), j_last), ti.i32)
    length = j1 - j0 + 1
    lv = 0
    while (2 << lv) <= length:
        lv += 1
    return lv, j0, j1 - (1 << lv) + 1


@ti.func
def rail_max_over(cm: ti.template(), p: ti.i32, k: ti.i32, lv: ti.i32, ja: ti.i32, jb: ti.i32) -> ti.f64:
    """Upper bound of the interpolated rail's height (rail_z) at every q of a range whose cells are
    (lv, ja, jb) = :func:`rail_cells_over` (the highest point of those cells; two lookups)."""
    return ti.max(cm.rail_max[p, k, 0, lv, ja], cm.rail_max[p, k, 0, lv, jb])


@ti.func
def block_gap_bound(cm: ti.template(), w: ti.template(), axle: ti.template(), beta: ti.i32, b_f: ti.f64, q_lo: ti.f64, q_hi: ti.f64, cells: ti.template()) -> ti.f64:
    """A lower bound of the gap zc0 + pz - z_rail(q) (undisplaced, unrolled rail) of every point of
    block ``beta``'s extended segment with a rail below, tighter than zc0 + pz_lo - z_max where the
    wheel runs nearly parallel to the rail; -BIG where it does not apply. [q_lo, q_hi]: the
    segment's q range (:func:`block_bound`), ``cells`` its :func:`rail_cells_over` (lv, ja, jb).

    With the segment's chord slope c and D = R - c eta in [D_lo, D_hi] (types.point_blocks), b_f =
    1 / sqrt(s2), D0 = ly + c b_f lz > 0 and alpha' = (lz - c b_f ly) / D0 (alpha = sign alpha', the
    slope of the rolled chord in (q, z)): pz - alpha q = A a0 - B b0 - alpha' y with A = lz - alpha'
    ly = c b_f B, B = ly + alpha' lz = s2 / D0 > 0. With a0 = eta - delta, |delta| = |R t u / s2| <=
    r1 tm u / s2 = da, and b0 = R g, 0 <= g = sqrt(s2 - t^2 u) / s2 <= b_f: A a0 - B b0 = B (-b_f
    D - c b_f delta + R (b_f - g)) >= -B b_f (D_hi + |c| da). The rail's G(q) = z_rail(q) - alpha q
    is at most G(q_m) + h max(s_max - alpha, alpha - s_min) over the range (mean value theorem: the
    Hermite rail is C1), q_m its midpoint clamped to the table, h the larger distance from q_m to
    an end, s_min, s_max the extreme rail slopes over its cells (types.rail_cell_slopes). So the gap
    zc0 + (pz - alpha q) - G(q) is at least zc0 - B b_f (D_hi + |c| da) - alpha' y - G(q_m) - h
    max(...), less BLOCK_MARGIN."""
    p = w.p
    k = w.k
    ly = axle[1]
    lz = axle[2]
    u = axle[3]
    inv_s2 = axle[4]
    c = cm.blocks[p, k, beta, BLOCK_CHORD]
    d0 = ly + c * b_f * lz
    bound = -BIG
    if d0 > 0.5:
        inv_d0 = 1.0 / d0
        al = (lz - c * b_f * ly) * inv_d0
        bb = (1.0 / inv_s2) * inv_d0
        da = cm.blocks[p, k, beta, BLOCK_R_HI] * cm.blocks[p, k, beta, BLOCK_TAND] * u * inv_s2
        f_lo = -bb * b_f * (cm.blocks[p, k, beta, BLOCK_DEV_HI] + ti.abs(c) * da) - al * w.y
        alpha = al * side_sign(k)
        q0 = cm.grid[p, k, GRID_Q0]
        q_end = q0 + cm.grid[p, k, GRID_DQ] * (cm.grid[p, k, GRID_N] - 1.0)
        q_m = ti.min(ti.max(0.5 * (q_lo + q_hi), q0), q_end)
        h = ti.max(q_hi - q_m, q_m - q_lo)
        z_m, inside = rail_z(cm, p, k, q_m)
        lv = cells[0]
        ja = cells[1]
        jb = cells[2]
        s_max = ti.max(cm.rail_max[p, k, 1, lv, ja], cm.rail_max[p, k, 1, lv, jb])
        s_min = -ti.max(cm.rail_max[p, k, 2, lv, ja], cm.rail_max[p, k, 2, lv, jb])
        dev = ti.max(ti.max(s_max - alpha, alpha - s_min), 0.0)
        bound = w.zc0 + f_lo - (z_m - alpha * q_m + dev * h) - BLOCK_MARGIN
    return bound


@ti.func
def table_coordinate(cm: ti.template(), w: ti.template(), axle: ti.template(), i: ti.i32, dy: ti.f64) -> ti.f64:
    """Table coordinate s = (q - q0) / dq of wheel point i's tracing point over a rail displaced
    laterally by dy [m] (as rail_cell computes it from side_minimum_window's q)."""
    p = w.p
    k = w.k
    px, py, pz, ok = tracing_point(cm.wheel[p, k, i, WHEEL_ETA], cm.wheel[p, k, i, WHEEL_R], cm.wheel[p, k, i, WHEEL_TAND], axle)
    q = side_sign(k) * (w.y + py - dy)
    return (q - cm.grid[p, k, GRID_Q0]) * (1.0 / cm.grid[p, k, GRID_DQ])


@ti.func
def first_above(cm: ti.template(), w: ti.template(), axle: ti.template(), dy: ti.f64, direction: ti.f64, bound: ti.f64, strict: ti.i32) -> ti.i32:
    """The first wheel point i (n if none) whose h(i) = direction * table_coordinate(i, dy) is >=
    bound (strict = 0) or > bound (strict = 1), for h increasing along the points
    (table_range_displaced; dy: the rail's lateral displacement [m]).

    A guess first: the same search on the cheap approximation py ~ ly eta + lz R of the tracing
    point (no square root, no yaw terms); then from the guess g, steps of 1, 2, 4, ... toward the
    answer until the predicate changes, and a bisection of the last step. For an increasing h the
    predicate is false below the answer and true from it on, so any such search returns the same
    index as a bisection of 0..n; the guess only decides how many tracings it takes (a few)."""
    p = w.p
    k = w.k
    n = cm.wheel.shape[2]
    sign = side_sign(k)
    q0 = cm.grid[p, k, GRID_Q0]
    inv_dq = 1.0 / cm.grid[p, k, GRID_DQ]
    ly = axle[1]
    lz = axle[2]
    lo = 0
    hi = n
    while lo < hi:
        mid = (lo + hi) // 2
        h = direction * ((sign * (w.y + ly * cm.wheel[p, k, mid, WHEEL_ETA] + lz * cm.wheel[p, k, mid, WHEEL_R] - dy) - q0) * inv_dq)
        if h > bound or (strict == 0 and h >= bound):
            hi = mid
        else:
            lo = mid + 1
    g = lo
    # the exact predicate, from the guess: P(g) true (or g = n) -> search down, else up
    above = 1
    if g < n:
        hg = direction * table_coordinate(cm, w, axle, g, dy)
        above = ti.cast(hg > bound or (strict == 0 and hg >= bound), ti.i32)
    lo = g
    hi = g
    step = 1
    if above == 1:
        # P(hi) true (hi = n counts as true); find lo < hi with P(lo) false, or lo = -1
        searching = 1
        while searching == 1:
            lo = hi - step
            if lo < 0:
                lo = -1
                searching = 0
            else:
                hl = direction * table_coordinate(cm, w, axle, lo, dy)
                if hl > bound or (strict == 0 and hl >= bound):
                    hi = lo
                    step *= 2
                else:
                    searching = 0
    else:
        # P(lo) false; find hi > lo with P(hi) true, or hi = n
        searching = 1
        while searching == 1:
            hi = lo + step
            if hi >= n:
                hi = n
                searching = 0
            else:
                hh = direction * table_coordinate(cm, w, axle, hi, dy)
                if hh > bound or (strict == 0 and hh >= bound):
                    searching = 0
                else:
                    lo = hi
                    step *= 2
    # the answer is in (lo, hi]: P(lo) false (or lo = -1), P(hi) true (or hi = n)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        hm = direction * table_coordinate(cm, w, axle, mid, dy)
        if hm > bound or (strict == 0 and hm >= bound):
            hi = mid
        else:
            lo = mid
    return hi


@ti.func
def table_range(cm: ti.template(), w: ti.template(), axle: ti.template()):
    """(first, last) wheel point whose tracing point lies over the rail table (an undisplaced,
    unrolled rail); every point outside has gap BIG. Found by searching where the tracing points'
    lateral order is known (types.trace_monotonicity: |roll| <= MONOTONE_ROLL_LIMIT, |yaw| <=
    BOUND_MONO_YAW; :func:`first_above`), else (0, n - 1). first > last when no point lies over the
    table."""
    return table_range_displaced(cm, w, axle, 0.0, 0.0)


@ti.func
def table_range_displaced(cm: ti.template(), w: ti.template(), axle: ti.template(), dy: ti.f64, widen: ti.f64):
    """:func:`table_range` over a rail displaced laterally by dy [m], with the table widened by
    ``widen`` [in table steps] at both ends (a rolled rail: the points whose tracing point lies
    within that distance of the table); (0, n - 1) outside the monotonicity limits."""
    p = w.p
    k = w.k
    n = cm.wheel.shape[2]
    first = 0
    last = n - 1
    direction = cm.bounds[p, k, BOUND_MONO_DIR] * side_sign(k)  # of s along the points
    if (direction != 0.0 and ti.abs(w.roll) <= MONOTONE_ROLL_LIMIT
            and ti.abs(w.yaw) <= cm.bounds[p, k, BOUND_MONO_YAW]):
        s_hi = cm.grid[p, k, GRID_N] - 1.0
        # h = direction * s grows with i; the points over the table are a <= h <= b.
        a = -widen
        b = s_hi + widen
        if direction < 0.0:
            a = -s_hi - widen
            b = widen
        # first i with h(i) >= a, and first i with h(i) > b (minus one).
        first = first_above(cm, w, axle, dy, direction, a, 0)
        last = first_above(cm, w, axle, dy, direction, b, 1) - 1
    return first, last


@ti.func
def side_minimum_range(cm: ti.template(), w: ti.template(), axle: ti.template(), lo: ti.i32, hi: ti.i32, restrict: ti.i32):
    """:func:`side_minimum` of an undisplaced, unrolled rail over the wheel points lo..hi only
    (the windowed roll iteration): (dmin, index, t, edge). ``axle``: axle_direction(w.roll, w.yaw).

    The same arithmetic and pruning as :func:`side_minimum`, so over 0..n-1 it returns the same
    bits. ``edge`` != 0 when the range is a window (not 0..n-1) and its discrete minimum lies on the
    window's first (1) or last (2) point (the minimum may continue outside it), or no point of the
    window has a rail below it (3): the caller then widens the window or searches every point. ``restrict`` = 1: a search
    of every point skips the points that are not over the rail table (:func:`table_range`; their
    gap is BIG), which gives the same minimum, and steps over every block of points (types.point_blocks)
    whose bound pz_lo (:func:`block_bound`, :func:`block_pz_lo`) has zc0 + pz_lo - z_top >= best (the best gap so far)
    when the pass reaches it: the pruning test zc0 + pz_i - z_top < best then fails for each of
    its points (pz_i >= pz_lo + BLOCK_MARGIN, floating-point addition being monotone), so each of
    them has g_i = BIG, changes neither best nor, having no finite stencil, the lowest-parabola
    minimum; skipping them leaves the registers as those points would (g_m1 = BIG, g_m2 = BIG
    after two or more): the same bits, untraced. A coarse block (COARSE_BLOCKS fine ones) is tested
    the same way first, when the pass enters it. The gaps of the minimum's neighbours, which the
    parabola needs, are taken from the pass where it evaluated them (or found no rail below them):
    point_gap's own expressions, the same bits; traced again only where they were pruned.
    """
    p = w.p
    k = w.k
    y = w.y
    zc = w.zc0
    n = cm.wheel.shape[2]
    z_top = cm.grid[p, k, GRID_ZMAX]
    grid = rail_grid(cm, p, k)
    sign = side_sign(k)
    best = BIG
    best_i = 0
    best_q = 0.0
    i_start = lo
    i_end = hi
    if restrict == 1 and lo == 0 and hi == n - 1:
        i_start, i_end = table_range(cm, w, axle)
    # the lowest-parabola local minimum among the evaluated stencils (as in side_minimum)
    g_m2 = BIG
    g_m1 = BIG
    q_m1 = 0.0
    r_best = BIG
    r_i = -1
    r_t = 0.0
    r_g = BIG
    r_q = 0.0
    m_blk = ti.cast(cm.blocks[p, k, 0, BLOCK_SIZE], ti.i32)
    c_first = (n + m_blk - 1) // m_blk  # the first coarse row
    m_crs = ti.cast(cm.blocks[p, k, c_first, BLOCK_SIZE], ti.i32)
    b_f = ti.sqrt(axle[4])
    blk_hi = -1
    crs_hi = -1
    # The gaps of points best_i - 1 and best_i + 1 where the pass has them as point_gap gives them
    # (evaluated, or no rail below: BIG), for the parabola below; m1_ok: g_m1 is such a gap.
    g_left = BIG
    left_ok = 0
    g_right = BIG
    right_ok = 0
    m1_ok = 0
    i = i_start
    while i <= i_end:
        skip_to = -1
        if restrict == 1 and i > crs_hi:
            # the coarse block first (types.point_blocks: its bound holds for every fine one's points)
            gamma = i // m_crs
            crs_hi = gamma * m_crs + m_crs - 1
            if best < BIG:
                if zc + block_pz_lo(cm, w, axle, c_first + gamma, b_f) - z_top >= best:
                    skip_to = ti.min(crs_hi, i_end)
                    blk_hi = crs_hi
        if restrict == 1 and i > blk_hi and skip_to < 0:
            # Block skipping (windowed search only): a block whose every point the pruning below
            # would leave unevaluated (gap BIG) is stepped over untraced.
            beta = i // m_blk
            blk_hi = beta * m_blk + m_blk - 1
            if best < BIG:
                if zc + block_pz_lo(cm, w, axle, beta, b_f) - z_top >= best:
                    skip_to = ti.min(blk_hi, i_end)
        if skip_to >= 0:
            # what the points i..skip_to do to the registers: g_i = BIG, no stencil minimum
            if skip_to > i:
                g_m2 = BIG
            else:
                g_m2 = g_m1
            g_m1 = BIG
            m1_ok = 0
            i = skip_to + 1
        else:
            px, py, pz, ok = tracing_point(cm.wheel[p, k, i, WHEEL_ETA], cm.wheel[p, k, i, WHEEL_R], cm.wheel[p, k, i, WHEEL_TAND], axle)
            q = sign * (y + py - 0.0)
            s = (q - grid.q0) * grid.inv_dq
            g_i = BIG
            exact = 1  # g_i is point_gap's value (the same expressions; BIG without a rail below)
            if ok and s >= 0.0 and s <= grid.s_max:
                if zc + pz - z_top < best:
                    zr, inside = grid_rail_z(cm, grid, p, k, q)
                    g = zc + pz - (zr + 0.0)
                    if inside:
                        g_i = g
                    if inside and g < best:
                        best = g
                        best_i = i
                        best_q = q
                        g_left = g_m1
                        left_ok = m1_ok
                        right_ok = 0
                else:
                    exact = 0  # pruned: its gap is not known
            if best < BIG and i == best_i + 1:
                g_right = g_i
                right_ok = exact
            r, r_ti, found = stencil_minimum(g_m2, g_m1, g_i)
            if found == 1 and r < r_best:
                r_best, r_i, r_t, r_g, r_q = r, i - 1, r_ti, g_m1, q_m1
            g_m2 = g_m1
            g_m1 = g_i
            m1_ok = exact
            q_m1 = q
            i += 1
    # the neighbours' gaps: from the pass where it has them (windowed search), else traced
    have_left = 0.0
    have_right = 0.0
    if restrict == 1:
        have_left = ti.cast(left_ok, ti.f64)
        have_right = ti.cast(right_ok, ti.f64)
    return finish_range_minimum(cm, w, axle, lo, hi, best, best_i, best_q, vec4(g_left, have_left, g_right, have_right),
                                r_i, vec3(r_t, r_g, r_q))


@ti.func
def finish_range_minimum(cm: ti.template(), w: ti.template(), axle: ti.template(), lo: ti.i32, hi: ti.i32,
                         best_in: ti.f64, index_in: ti.i32, best_q: ti.f64, neighbours: vec4, r_i: ti.i32, alt: vec3):
    """The end of :func:`side_minimum_range` and :func:`exhaustive_minimum` after their pass: the
    edge flag of a restricted range, the minimum dropped at the table's ends, its parabola polish
    and the lowest-parabola alternative. neighbours = (g_left, have_left, g_right, have_right): the
    gaps of points index - 1 and index + 1 where the pass has them (have = 1), else traced; r_i and
    alt = (r_t, r_g, r_q): the lowest-parabola minimum (see :func:`other_minimum`).
    Returns (dmin, index, t, edge)."""
    p = w.p
    k = w.k
    zc = w.zc0
    n = cm.wheel.shape[2]
    grid = rail_grid(cm, p, k)
    best = best_in
    best_i = index_in
    g_left = neighbours[0]
    g_right = neighbours[2]
    edge = 0
    if lo > 0 or hi < n - 1:
        if best >= BIG:
            edge = 3
        elif best_i == lo and lo > 0:
            edge = 1
        elif best_i == hi and hi < n - 1:
            edge = 2
    if best < BIG:
        if best_i == 0 or best_i == n - 1 or not over_table_interior(grid, best_q):
            best = BIG
            best_i = 0
    dmin = best
    t = 0.0
    rf = unrolled_frame(cm, p, k)
    if best < BIG and best_i > 0 and best_i < n - 1:
        if neighbours[1] == 0.0:
            g_left = point_gap(cm, w, rf, best_i - 1, zc, axle)
        if neighbours[3] == 0.0:
            g_right = point_gap(cm, w, rf, best_i + 1, zc, axle)
        den = g_left - 2.0 * best + g_right
        if g_left < BIG and g_right < BIG and den > 0.0:
            dmin, t = polished_minimum(cm, w, rf, best_i, 0.5 * (g_left - g_right) / den, best, 0.0, zc, axle)
    dmin, best_i, t = other_minimum(cm, w, rf, dmin, best_i, t, r_i, alt[0], alt[1], alt[2], zc, axle)
    return dmin, best_i, t, edge


@ti.func
def exhaustive_minimum(cm: ti.template(), w: ti.template(), axle: ti.template(), lo: ti.i32, hi: ti.i32, restrict: ti.i32):
    """:func:`side_minimum_range` as the exhaustive search runs it (restrict = 0): the code it had
    before the windowed search's neighbour bookkeeping and coarse blocks, kept apart so that the
    exhaustive search (the reference the windowed one is timed against) runs its unchanged loop
    (the same bits; with the windowed loop it measured up to 35 % slower, docs/validation.md)."""
    p = w.p
    k = w.k
    y = w.y
    zc = w.zc0
    n = cm.wheel.shape[2]
    z_top = cm.grid[p, k, GRID_ZMAX]
    q_lo = cm.grid[p, k, GRID_Q0]
    inv_dq = 1.0 / cm.grid[p, k, GRID_DQ]
    s_hi = cm.grid[p, k, GRID_N] - 1.0
    sign = side_sign(k)
    best = BIG
    best_i = 0
    best_q = 0.0
    i_start = lo
    i_end = hi
    if restrict == 1 and lo == 0 and hi == n - 1:
        i_start, i_end = table_range(cm, w, axle)
    # the lowest-parabola local minimum among the evaluated stencils (as in side_minimum)
    g_m2 = BIG
    g_m1 = BIG
    q_m1 = 0.0
    r_best = BIG
    r_i = -1
    r_t = 0.0
    r_g = BIG
    r_q = 0.0
    m_blk = ti.cast(cm.blocks[p, k, 0, BLOCK_SIZE], ti.i32)
    b_f = ti.sqrt(axle[4])
    blk_hi = -1
    i = i_start
    while i <= i_end:
        skip_to = -1
        if restrict == 1 and i > blk_hi:
            # Block skipping (windowed search only): a block whose every point the pruning below
            # would leave unevaluated (gap BIG) is stepped over untraced.
            beta = i // m_blk
            blk_hi = beta * m_blk + m_blk - 1
            if best < BIG:
                if zc + block_pz_lo(cm, w, axle, beta, b_f) - z_top >= best:
                    skip_to = ti.min(blk_hi, i_end)
        if skip_to >= 0:
            # what the points i..skip_to do to the registers: g_i = BIG, no stencil minimum
            if skip_to > i:
                g_m2 = BIG
            else:
                g_m2 = g_m1
            g_m1 = BIG
            i = skip_to + 1
        else:
            px, py, pz, ok = tracing_point(cm.wheel[p, k, i, WHEEL_ETA], cm.wheel[p, k, i, WHEEL_R], cm.wheel[p, k, i, WHEEL_TAND], axle)
            q = sign * (y + py - 0.0)
            s = (q - q_lo) * inv_dq
            g_i = BIG
            if ok and s >= 0.0 and s <= s_hi and zc + pz - z_top < best:
                zr, inside = rail_z(cm, p, k, q)
                g = zc + pz - (zr + 0.0)
                if inside:
                    g_i = g
                if inside and g < best:
                    best = g
                    best_i = i
                    best_q = q
            r, r_ti, found = stencil_minimum(g_m2, g_m1, g_i)
            if found == 1 and r < r_best:
                r_best, r_i, r_t, r_g, r_q = r, i - 1, r_ti, g_m1, q_m1
            g_m2 = g_m1
            g_m1 = g_i
            q_m1 = q
            i += 1
    return finish_range_minimum(cm, w, axle, lo, hi, best, best_i, best_q, vec4(BIG, 0.0, BIG, 0.0), r_i,
                                vec3(r_t, r_g, r_q))


@ti.func
def write_contact(cm: ti.template(), contact_out: ti.template(), w: ti.template(), rf: ti.template(), slot: ti.i32, i: ti.i32, t: ti.f64, gap: ti.f64):
    """Evaluate wheel point i + t (linear interpolation of the wheel table) and store a contact.

    Positions are reported at the centre height w.zc; the contact angle is the rail's outward
    normal in the track frame (the rail's own slope plus its roll).
    """
    p = w.p
    k = w.k
    b = w.b
    n = cm.wheel.shape[2]
    j = i + 1
    if t < 0.0:
        j = i - 1
    j = ti.min(ti.max(j, 0), n - 1)
    wt = ti.abs(t)
    eta = (1 - wt) * cm.wheel[p, k, i, WHEEL_ETA] + wt * cm.wheel[p, k, j, WHEEL_ETA]
    radius = hermite_radius(cm, p, k, i, j, wt)  # the point fractional_gap evaluates
    tand = (1 - wt) * cm.wheel[p, k, i, WHEEL_TAND] + wt * cm.wheel[p, k, j, WHEEL_TAND]
    px, py, pz, ok = tracing_point(eta, radius, tand, axle_direction(w.roll, w.yaw))
    sign = side_sign(k)
    yt = w.y + py
    q = sign * (yt - rf.dy)
    angle = 0.0
    if rf.rolled == 0:
        zr, dzdq, rcurv, inside = rail_height(cm, p, k, q)
        angle = ti.atan2(sign * dzdq, 1.0)
        contact_out[b, k, slot, C_RAIL_Q] = q
        contact_out[b, k, slot, C_RAIL_Z] = zr  # in the (displaced) rail's own frame, like C_RAIL_Q
        contact_out[b, k, slot, C_RAIL_CURV] = rcurv
    else:
        # The rail point vertically (in the track frame) below the wheel point: back along the
        # track vertical by the point's gap, in the rail's table frame (rolled_gap's tangent step).
        g, inside0, qr0 = rolled_gap(cm, p, k, rf, q, w.zc + pz - rf.dz)
        qr = qr0 - g * rf.s
        zr, dzdq, rcurv, inside = rail_height(cm, p, k, qr)
        angle = ti.atan2(sign * dzdq, 1.0) + rf.roll
        contact_out[b, k, slot, C_RAIL_Q] = qr  # in the rail's own (unrolled) table frame
        contact_out[b, k, slot, C_RAIL_Z] = zr
        contact_out[b, k, slot, C_RAIL_CURV] = rcurv
    contact_out[b, k, slot, C_WHEEL_U] = (1 - wt) * cm.wheel[p, k, i, WHEEL_U] + wt * cm.wheel[p, k, j, WHEEL_U]
    contact_out[b, k, slot, C_X] = px
    contact_out[b, k, slot, C_Y] = yt
    contact_out[b, k, slot, C_Z] = w.zc + pz
    contact_out[b, k, slot, C_RADIUS] = radius
    contact_out[b, k, slot, C_ANGLE] = angle
    contact_out[b, k, slot, C_GAP] = gap
    contact_out[b, k, slot, C_WHEEL_CURV] = (1 - wt) * cm.wheel[p, k, i, WHEEL_CURV] + wt * cm.wheel[p, k, j, WHEEL_CURV]
    contact_out[b, k, slot, C_WHEEL_SLOPE] = (1 - wt) * cm.wheel[p, k, i, WHEEL_SLOPE] + wt * cm.wheel[p, k, j, WHEEL_SLOPE]
    contact_out[b, k, slot, C_INDEX] = ti.cast(i, ti.f64) + t


@ti.func
def close_cluster(cm: ti.template(), contact_out: ti.template(), w: ti.template(), rf: ti.template(), count: ti.i32, i: ti.i32, t: ti.f64, gap: ti.f64):
    """Store a finished cluster; beyond MAX_CONTACTS drop the shallowest. Returns (count, overflow)."""
    b = w.b
    k = w.k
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
        write_contact(cm, contact_out, w, rf, slot, i, t, gap)
    return count, overflow


@ti.func
def side_contacts(cm: ti.template(), contact_out: ti.template(), w: ti.template(), rf: ti.template(), dmin: ti.f64, approach: ti.f64, eps_s: ti.f64, gaps: ti.template(), lo: ti.i32, hi: ti.i32):
    """Extreme points and multi-point criteria (eq 10-19) of one wheel in one streaming pass.

    Gaps are dz_i(w.zc0) - dmin. A local minimum (gap_i <= gap_{i-1}, gap_i < gap_{i+1}) is a
    candidate when its parabola-refined gap is <= approach (eq 12). Consecutive candidates are
    separate contacts when the largest gap between them exceeds gap + penetration of both (eq 18)
    or when the wheel slopes differ by eps_s or more (eq 19, against the cluster's deepest
    member); otherwise they merge, and the deepest member represents the cluster.

    The pass runs over the wheel points lo..hi (0..n-1: all). ``gaps``: None to evaluate every
    point's distance function here, or a (B, 2, n) array holding the absolute gaps of points lo..hi
    (:func:`side_minimum_window`); points outside lo..hi count as out of contact (gap BIG), which
    gives the all-points result whenever they are (see :func:`wheel_contacts_window`).

    Returns (number of contacts, overflow flag).
    """
    p = w.p
    k = w.k
    axle = axle_direction(w.roll, w.yaw)
    n = cm.wheel.shape[2]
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
    for step in range(lo, hi + 3):
        g_cur = BIG
        if step <= hi:
            if ti.static(is_absent(gaps)):
                g_cur = point_gap(cm, w, rf, step, w.zc0, axle)
            else:
                g_cur = gaps[w.b, k, step]
            if g_cur < BIG:
                g_cur -= dmin
        close_now = 0
        new_i = 0
        new_t = 0.0
        new_gap = 0.0
        new_slope = 0.0
        if step == hi + 2:
            close_now = have
        elif step >= lo + 1:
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
                    # polished like side_minimum's minimum (the gaps here are relative to dmin)
                    gref, t = polished_minimum(cm, w, rf, i, 0.5 * (g_prev2 - g_cur) / den, g_prev, dmin, w.zc0, axle)
                if gref <= approach:
                    is_candidate = 1
            if is_candidate == 1:
                j = i + 1
                if t < 0.0:
                    j = i - 1
                j = ti.min(ti.max(j, 0), n - 1)
                wt = ti.abs(t)
                slope = (1 - wt) * cm.wheel[p, k, i, WHEEL_SLOPE] + wt * cm.wheel[p, k, j, WHEEL_SLOPE]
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
            count, ov = close_cluster(cm, contact_out, w, rf, count, rep_i, rep_t, rep_gap)
            overflow = ti.max(overflow, ov)
            rep_i, rep_t, rep_gap, rep_slope = new_i, new_t, new_gap, new_slope
        g_prev2 = g_prev
        g_prev = g_cur
    return count, overflow


#: Margin [m] on the block-skipping threshold of :func:`span_contacts`: covers the rounding of the
#: gaps (ulps of 1e-16 m at the wheel-centre height) many times over.
PRUNE_MARGIN = 1.0e-9


@ti.func
def span_contacts(cm: ti.template(), contact_out: ti.template(), w: ti.template(), axle: ti.template(), dmin: ti.f64, approach: ti.f64, eps_s: ti.f64, thresh: ti.f64):
    """:func:`side_contacts` of an undisplaced, unrolled rail over every wheel point, in one pass
    that traces only the points that can matter, and the discrete minimum of the distance function:
    (number of contacts, overflow flag, first index of the smallest gap). ``axle``:
    axle_direction(w.roll, w.yaw).

    The pass runs over the points over the rail table (:func:`table_range`; the others have gap
    BIG, which the registers start with) with side_contacts' own expressions and cluster logic
    (eq 10-19: local minimum, polished parabola <= approach, eq 18 against the largest gap between
    candidates, eq 19, :func:`close_cluster`) on the gaps g_i - dmin.

    Block skipping: most points are not traced. For each block of M points (types.point_blocks)
    the pass enters, :func:`block_bound` bounds every point of its extended segment (its points,
    two more on each side, and every point interpolated between two of them): pz >= pz_lo and q in
    [q_lo, q_hi], so (a point with a rail below) g - dmin >= B = zc0 + pz_lo - zmax - dmin, zmax
    >= the rail's height over that q range (z_top = GRID_ZMAX, else :func:`rail_max_over`), or B =
    :func:`block_gap_bound` - dmin (the wheel's deviation from its chord against the rail's from a
    line of the rolled chord's slope: tight where both run nearly parallel). A block with B >
    ``thresh`` + BLOCK_MARGIN (thresh >= approach) is skipped: its points enter the pass as points
    with no rail below (gap BIG: no trace, no lookup). A coarse block (COARSE_BLOCKS fine ones, its
    own row of point_blocks) is tested first, by the first of these bounds only; skipped, it is a
    block like the others (its extended segment holds its points, two more on each side and the
    interpolated ones). Against side_contacts over every point (O),
    this pass (N) differs only at skipped points and their neighbours:

    * a skipped point i is no candidate in O: g_i - dmin > thresh >= approach, and its refined gap
      is the polished one (:func:`polished_minimum`), the gap of a point interpolated within half a
      step of i, inside the segment, so > thresh as well; in N it is none either (gap BIG);
    * a point next to a skipped block (beta M - 1 or beta M + M) lies in the segment: no candidate
      in O for the same reason; in N its neighbour is BIG, so it makes no parabola and its refined
      gap is its own exact gap, > thresh: no candidate in both;
    * every other point is tested on the same three exact gaps in both;
    * eq 18 reads only whether the largest gap between two consecutive candidates exceeds
      approach: with a skipped point between them it does in O (> thresh) and in N (BIG).

    So the candidates, the clusters and every contact are those of O, which are those of
    side_contacts over the span lo..hi that the windowed search used before (lo, hi: the points
    with gap > approach next to the outermost candidates; outside, nothing is a candidate or read
    by one). ``thresh`` is also >= g(i_fin) - dmin + PRUNE_MARGIN, i_fin the minimum the roll
    iteration ended on, so every skipped point has a larger gap than that one: the returned first
    index of the smallest gap over the traced points is the discrete minimum over all points
    exactly when it is i_fin (the windowed roll iteration's global check). Once point s - 1 has gap
    BIG and point s is skipped, the steps up to the block's end only test points with gap BIG
    (no candidates; the largest gap between candidates becomes BIG): the loop jumps there.
    """
    p = w.p
    k = w.k
    n = cm.wheel.shape[2]
    y = w.y
    zc = w.zc0
    sign = side_sign(k)
    grid = rail_grid(cm, p, k)
    z_top = cm.grid[p, k, GRID_ZMAX]
    r_first, r_last = table_range(cm, w, axle)
    rf = unrolled_frame(cm, p, k)
    g_min = BIG
    i_min = -1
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
    m_blk = ti.cast(cm.blocks[p, k, 0, BLOCK_SIZE], ti.i32)
    c_first = (n + m_blk - 1) // m_blk  # the first coarse row
    m_crs = ti.cast(cm.blocks[p, k, c_first, BLOCK_SIZE], ti.i32)
    b_f = ti.sqrt(axle[4])
    blk_hi = -1
    crs_hi = -1
    blk_skip = 0
    # Step s gives the gap of point s and tests point s - 1.
    s = r_first
    while s <= r_last + 1:
        g_cur = BIG
        jump_to = -1
        if s <= r_last:
            crs_skip = 0
            if s > crs_hi:
                # the coarse block first (its extended segment holds every fine one's): skipped
                # by the cheapest bound, all its fine blocks are
                gamma = s // m_crs
                crs_hi = gamma * m_crs + m_crs - 1
                if zc + block_pz_lo(cm, w, axle, c_first + gamma, b_f) - dmin - z_top > thresh + BLOCK_MARGIN:
                    crs_skip = 1
                    blk_skip = 1
                    blk_hi = crs_hi
            if s > blk_hi and crs_skip == 0:
                beta = s // m_blk
                blk_hi = beta * m_blk + m_blk - 1
                pz_lo, blk_qlo, blk_qhi = block_bound(cm, w, axle, beta, b_f)
                blk_skip = 0
                blk_lb = zc + pz_lo - dmin
                if blk_lb - z_top > thresh + BLOCK_MARGIN:
                    blk_skip = 1
                else:
                    lv, ja, jb = rail_cells_over(cm, p, k, blk_qlo, blk_qhi)
                    if blk_lb - rail_max_over(cm, p, k, lv, ja, jb) > thresh + BLOCK_MARGIN:
                        blk_skip = 1
                    elif (block_gap_bound(cm, w, axle, beta, b_f, blk_qlo, blk_qhi, ti.Vector([lv, ja, jb])) - dmin
                          > thresh + BLOCK_MARGIN):
                        blk_skip = 1
            if blk_skip == 0:
                px, py, pz, ok = tracing_point(cm.wheel[p, k, s, WHEEL_ETA], cm.wheel[p, k, s, WHEEL_R], cm.wheel[p, k, s, WHEEL_TAND], axle)
                q = sign * (y + py - 0.0)
                ss = (q - grid.q0) * grid.inv_dq  # rail_cell's table coordinate: the same inside test
                if ok and ss >= 0.0 and ss <= grid.s_max:
                    zr, inside = grid_rail_z(cm, grid, p, k, q)
                    g_raw = zc + pz - (zr + 0.0)  # point_gap's expression
                    if g_raw < g_min:
                        g_min = g_raw
                        i_min = s
                    g_cur = g_raw - dmin
            elif s >= 1 and g_prev >= BIG:
                jump_to = ti.min(blk_hi, r_last) + 1
        if jump_to >= 0:
            # steps s .. jump_to - 1 would test points s - 1 .. jump_to - 2, all with gap BIG: no
            # candidates, each raising the largest gap since the last candidate to BIG
            hump = BIG
            g_prev2 = BIG
            g_prev = BIG
            s = jump_to
        else:
            i = s - 1
            if i >= 0:
                # side_contacts' test of point i and its cluster logic, unchanged
                close_now = 0
                new_i = 0
                new_t = 0.0
                new_gap = 0.0
                new_slope = 0.0
                left_ok = (i == 0) or (g_prev <= g_prev2)
                right_ok = (i == n - 1) or (g_prev < g_cur)
                is_candidate = 0
                t = 0.0
                gref = g_prev
                if left_ok and right_ok and g_prev < BIG:
                    den = g_prev2 - 2.0 * g_prev + g_cur
                    if i > 0 and i < n - 1 and g_prev2 < BIG and g_cur < BIG and den > 0.0:
                        gref, t = polished_minimum(cm, w, rf, i, 0.5 * (g_prev2 - g_cur) / den, g_prev, dmin, zc, axle)
                    if gref <= approach:
                        is_candidate = 1
                if is_candidate == 1:
                    j = i + 1
                    if t < 0.0:
                        j = i - 1
                    j = ti.min(ti.max(j, 0), n - 1)
                    wt = ti.abs(t)
                    slope = (1 - wt) * cm.wheel[p, k, i, WHEEL_SLOPE] + wt * cm.wheel[p, k, j, WHEEL_SLOPE]
                    if have == 0:
                        have = 1
                        rep_i, rep_t, rep_gap, rep_slope = i, t, gref, slope
                    else:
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
                    count, ov = close_cluster(cm, contact_out, w, rf, count, rep_i, rep_t, rep_gap)
                    overflow = ti.max(overflow, ov)
                    rep_i, rep_t, rep_gap, rep_slope = new_i, new_t, new_gap, new_slope
            g_prev2 = g_prev
            g_prev = g_cur
            s += 1
    if have == 1:
        count, ov = close_cluster(cm, contact_out, w, rf, count, rep_i, rep_t, rep_gap)
        overflow = ti.max(overflow, ov)
    return count, overflow, i_min


@ti.func
def dmin_roll_rate(cm: ti.template(), w: ti.template(), axle: ti.template(), i: ti.i32) -> ti.f64:
    """d(dmin)/d(roll) of wheel ``w`` (unrolled, undisplaced rail), from its minimum point i (envelope theorem); ``axle``: axle_direction(w.roll, w.yaw).

    A roll increment rotates the point's offset (py, pz) about x: d py = -pz d theta,
    d pz = py d theta; with q = sign (y + py) the gap zc + pz - z_rail(q) changes at the rate
    py + sign z_rail'(q) pz (exact at zero yaw, first order in the yaw otherwise).
    """
    p = w.p
    k = w.k
    px, py, pz, ok = tracing_point(cm.wheel[p, k, i, WHEEL_ETA], cm.wheel[p, k, i, WHEEL_R], cm.wheel[p, k, i, WHEEL_TAND], axle)
    sign = side_sign(k)
    zr, dzdq, curv, inside = rail_height(cm, p, k, sign * (w.y + py))
    return py + sign * dzdq * pz


@ti.func
def roll_residual(cm: ti.template(), p: ti.i32, y: ti.f64, zc0: ti.f64, roll: ti.f64, yaw: ti.f64):
    """dmin_left - dmin_right at a roll angle (eq 6), its roll derivative, and each side's
    (dmin, index, t)."""
    d = ti.Vector([0.0, 0.0])
    idx = ti.Vector([0, 0])
    frac = ti.Vector([0.0, 0.0])
    rate = ti.Vector([0.0, 0.0])
    axle = axle_direction(roll, yaw)
    for k in range(2):
        w = WheelCtx(b=0, p=p, k=k, y=y, zc0=zc0, zc=zc0, roll=roll, yaw=yaw)
        rf = rail_frame(cm, p, k, 0.0, 0.0, 0.0)
        dk, ik, tk = side_minimum(cm, w, rf)
        d[k] = dk
        idx[k] = ik
        frac[k] = tk
        rate[k] = dmin_roll_rate(cm, w, axle, ik)
    return d[0] - d[1], rate[0] - rate[1], d, idx, frac


#: How often the windowed roll iteration widens a window whose minimum lies on its edge before
#: it searches every point (roll_residual_range).
WINDOW_WIDENINGS = 2

@ti.func
def roll_residual_range(cm: ti.template(), p: ti.i32, y: ti.f64, zc0: ti.f64, roll: ti.f64, yaw: ti.f64, centre: ti.template(), half: ti.i32, restrict: ti.i32):
    """:func:`roll_residual` with each wheel's minimum searched in centre[k] +- half points only
    (half = 0: every point, the same bits as :func:`roll_residual`); a window whose minimum lies on
    its edge is widened by 2 half beyond that edge (up to WINDOW_WIDENINGS times), one with no rail
    below it, or still on its edge, is searched again over every point. restrict = 1: with
    the table-range restriction (:func:`side_minimum_range`)."""
    d = ti.Vector([0.0, 0.0])
    idx = ti.Vector([0, 0])
    frac = ti.Vector([0.0, 0.0])
    rate = ti.Vector([0.0, 0.0])
    n = cm.wheel.shape[2]
    axle = axle_direction(roll, yaw)  # once for both wheels and every window
    for k in range(2):
        w = WheelCtx(b=0, p=p, k=k, y=y, zc0=zc0, zc=zc0, roll=roll, yaw=yaw)
        lo = 0
        hi = n - 1
        if half > 0 and centre[k] >= 0:
            lo = ti.max(centre[k] - half, 0)
            hi = ti.min(centre[k] + half, n - 1)
        searching = 1
        for attempt in range(WINDOW_WIDENINGS + 2):  # one call site of side_minimum_range (compile time)
            if searching == 1:
                dk = BIG
                ik = 0
                tk = 0.0
                edge = 0
                if restrict == 1:
                    dk, ik, tk, edge = side_minimum_range(cm, w, axle, lo, hi, restrict)
                else:
                    dk, ik, tk, edge = exhaustive_minimum(cm, w, axle, lo, hi, restrict)
                if edge == 3 or (edge != 0 and attempt >= WINDOW_WIDENINGS):
                    lo = 0
                    hi = n - 1
                elif edge == 1:
                    lo = ti.max(lo - 2 * half, 0)  # the minimum runs on beyond the edge: follow it
                elif edge == 2:
                    hi = ti.min(hi + 2 * half, n - 1)
                else:
                    searching = 0
                    d[k] = dk
                    idx[k] = ik
                    frac[k] = tk
        rate[k] = dmin_roll_rate(cm, w, axle, idx[k])
    return d[0] - d[1], rate[0] - rate[1], d, idx, frac


@ti.func
def first_window_centres(cm: ti.template(), p: ti.i32, y: ti.f64):
    """Each wheel's guessed minimum (vec2 i32) for wheelset position y [m]: the nearest grid
    position's entry of types.first_minimum_guess; -1 (search every point) off the grid, near a
    jump of the minimum, or where the wheel has no rail below it there."""
    centres = ti.Vector([-1, -1])
    for k in ti.static(range(2)):
        u = (y - cm.guess[p, k, GUESS_Y0]) / cm.guess[p, k, GUESS_DY]
        n_y = ti.cast(cm.guess[p, k, GUESS_N], ti.i32)
        if u >= 0.0 and u <= ti.cast(n_y - 1, ti.f64):  # False off the grid, and for NaN
            j = ti.min(ti.cast(ti.floor(u + 0.5), ti.i32), n_y - 1)
            centres[k] = ti.cast(cm.guess[p, k, GUESS_HEADER + j], ti.i32)
    return centres


@ti.func
def solve_roll(cm: ti.template(), search: ti.template(), p: ti.i32, y: ti.f64, yaw: ti.f64, half: ti.i32, restrict: ti.i32):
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

    ``half`` > 0: the windowed iteration. The first evaluation searches every wheel point; each
    later one searches each wheel's minimum within +-half points of where the last feasible
    evaluation found it (:func:`roll_residual_range`; the whole wheel again when the minimum
    reaches the window's edge). half = 0: every point at every evaluation (the exhaustive search).
    ``restrict`` = 1 (the windowed search and its re-solve): each minimum search by
    :func:`side_minimum_range` with the table-range restriction and block skipping; 0 (the
    exhaustive search): by :func:`exhaustive_minimum`. The same bits either way.

    Returns (theta, status, evaluations, |residual|, dmin (2,), index (2,), t (2,)).
    """
    zc0 = search.zc0
    eps_t = search.eps_t
    max_eval = search.max_iter
    prescribed_roll = search.prescribed_roll
    roll_value = search.roll_value
    limit = search.roll_bracket
    rate_floor = 0.25 * search.roll_slope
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
    centre = ti.Vector([0, 0])
    half_now = 0
    if half > 0 and prescribed_roll == 0 and ti.abs(yaw) <= GUESS_YAW_LIMIT:
        # The first evaluation (roll 0) searches each wheel's minimum around the minimum at roll and
        # yaw 0 (types.first_minimum_guess), or every point where there is no guess (centre -1).
        centre = first_window_centres(cm, p, y)
        half_now = half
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
            fv, rv, dv, iv, tv = roll_residual_range(cm, p, y, zc0, th, yaw, centre, half_now, restrict)
            n_eval += 1
            feasible = dv[0] < BIG and dv[1] < BIG
            if feasible:
                centre = iv
                half_now = half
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
def store_side_outputs(contact_out: ti.template(), side_out: ti.template(), w: ti.template(), count: ti.i32, overflow: ti.i32):
    """Per-side outputs of a wheel: contact count, overflow flag and the slot of C1 (-1: none)."""
    b = w.b
    k = w.k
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


@ti.func
def wheel_contacts(cm: ti.template(), contact_out: ti.template(), side_out: ti.template(), w: ti.template(), rf: ti.template(), active: ti.i32, single_point: ti.i32, imin: ti.i32, tmin: ti.f64, dmin: ti.f64, approach: ti.f64, eps_s: ti.f64):
    """The contacts of one wheel (C1 only, or eq 10-19) and its per-side outputs (count, overflow, C1).

    ``active`` = 0 stores no contact (no rail below, or a lifted wheel). Gaps are measured from
    ``dmin`` at centre height ``w.zc0``; positions are given at ``w.zc``.
    """
    count = 0
    overflow = 0
    if active:
        if single_point == 1:
            write_contact(cm, contact_out, w, rf, 0, imin, tmin, 0.0)
            count = 1
        else:
            count, overflow = side_contacts(cm, contact_out, w, rf, dmin, approach, eps_s, None, 0, cm.wheel.shape[2] - 1)
    store_side_outputs(contact_out, side_out, w, count, overflow)


@ti.func
def window_motion(cm: ti.template(), w: ti.template(), rf: ti.template(), win: ti.template()):
    """How far the wheel and rail have moved since the window's full scan: (vertical, across, yaw
    term, within limits 0/1), lengths in m.

    g_i = zc + pz_i - z_rail(q_i) - dz_rail with q_i = sign (y + py_i - dy_rail): the wheel and
    rail positions enter only through their differences (on a rolled rail too: rolled_gap takes
    the point relative to the displaced rail). ``vertical`` = |d(zc - dz_rail)| + rail_reach
    |d roll_rail| moves every gap directly; ``across`` = |d(y - dy_rail)| + reach |d roll| +
    rail_reach |d roll_rail| bounds how far a wheel point moves
    relative to the rail surface by translation, wheelset roll (a rigid rotation of the tracing
    points at zero yaw) and rail roll; the yaw moves tracing point i by at most K_i Y with the yaw
    term Y = max(|yaw_0|, |yaw|) |yaw - yaw_0| (types.window_yaw_sensitivity), valid while roll and
    yaw stay within the rule's limits (types.WINDOW_ROLL_LIMIT, BOUND_YAW_LIMIT), which the last
    value reports. A point's gap has then changed by at most vertical + (1 + S_i)(across + K_i Y),
    S_i the steepest rail slope within across + K_i Y of the point.
    """
    p = w.p
    k = w.k
    b = w.b
    reach = cm.bounds[p, k, BOUND_WHEEL_REACH]
    d_rail = cm.bounds[p, k, BOUND_RAIL_REACH] * ti.abs(rf.roll - win[b, k, WIN_RAIL_ROLL])
    # The gaps depend on the wheel and rail positions only through zc - dz_rail and y - dy_rail.
    vertical = ti.abs((w.zc0 - rf.dz) - (win[b, k, WIN_ZC] - win[b, k, WIN_RAIL_DZ])) + d_rail
    across = (ti.abs((w.y - rf.dy) - (win[b, k, WIN_Y] - win[b, k, WIN_RAIL_DY]))
              + reach * ti.abs(w.roll - win[b, k, WIN_ROLL]) + d_rail)
    yaw_max = ti.max(ti.abs(w.yaw), ti.abs(win[b, k, WIN_YAW]))
    yaw_term = yaw_max * ti.abs(w.yaw - win[b, k, WIN_YAW])
    within = 0
    if (yaw_max <= cm.bounds[p, k, BOUND_YAW_LIMIT] and ti.abs(w.roll) <= WINDOW_ROLL_LIMIT
            and ti.abs(win[b, k, WIN_ROLL]) <= WINDOW_ROLL_LIMIT):
        within = 1
    return vertical, across, yaw_term, within


@ti.func
def side_minimum_window(cm: ti.template(), w: ti.template(), rf: ti.template(), gaps: ti.template(), lo: ti.i32, hi: ti.i32, skin: ti.f64):
    """The gaps of wheel points lo..hi (stored in gaps[b, k, i]) and their refined minimum.

    The same minimum, index and parabola as :func:`side_minimum` over those points (no pruning:
    every gap is stored for :func:`side_contacts`). Also returns the first and last point whose
    gap is below ``skin`` [m] (-1 when none; on a full scan: below skin (1 + S_i), see below) and,
    for a full scan (lo..hi every point), the rescan margins of the window: the smallest
    m_i = (g_i - floor) / (2 (1 + S_i)) and m_i / K_i over the points outside first..last (the
    window's dilation points included), floor =
    (1 - WINDOW_BOUND_SHARE) skin, S_i the steepest rail slope within WINDOW_LATERAL_REACH of point
    i (slope_near) and K_i its yaw sensitivity (yaw_sens); a point with no rail below it counts
    with the larger of half its distance d to the table (d / 2, d / (2 K_i)) and, on an unrolled
    rail, the margin of its height above the highest rail point near the nearer table end; BIG when
    no point is outside.
    Returns (dmin, index, t, first, last, margins vec2).
    """
    p = w.p
    k = w.k
    b = w.b
    y = w.y
    zc = w.zc0
    axle = axle_direction(w.roll, w.yaw)
    n = cm.wheel.shape[2]
    grid = rail_grid(cm, p, k)
    q_lo = grid.q0
    sign = side_sign(k)
    best = BIG
    best_i = 0
    best_q = 0.0
    first = -1
    last = -1
    # Margins only for a full scan that sets up a window (at-pose calls from Python pass skin 0).
    full = skin > 0.0 and lo == 0 and hi == n - 1
    floor = (1.0 - WINDOW_BOUND_SHARE) * skin
    # Margins of the points before the first in-skin point and after the last one. The window's
    # dilation points are inside these sets: they are evaluated every step, but their neighbours
    # outside the window must stay out of contact too, and the overlap regions must close inside.
    prefix = ti.Vector([BIG, BIG])
    suffix = ti.Vector([BIG, BIG])
    g_m2 = BIG
    g_m1 = BIG
    q_m1 = 0.0
    r_best = BIG
    r_i = -1
    r_t = 0.0
    r_g = BIG
    r_q = 0.0
    for i in range(lo, hi + 1):
        px, py, pz, ok = tracing_point(cm.wheel[p, k, i, WHEEL_ETA], cm.wheel[p, k, i, WHEEL_R], cm.wheel[p, k, i, WHEEL_TAND], axle)
        q = sign * (y + py - rf.dy)
        g = BIG
        qt = q
        if rf.rolled == 0:
            zr, inside = grid_rail_z(cm, grid, p, k, q)
            if ok and inside:
                g = zc + pz - (zr + rf.dz)
        else:
            gr, inside, qr = rolled_gap(cm, p, k, rf, q, zc + pz - rf.dz)
            qt = qr
            if ok and inside:
                g = gr
        gaps[b, k, i] = g
        if g < best:
            best = g
            best_i = i
            best_q = qt
        r, r_ti, found = stencil_minimum(g_m2, g_m1, g)
        if found == 1 and r < r_best:
            r_best, r_i, r_t, r_g, r_q = r, i - 1, r_ti, g_m1, q_m1
        g_m2 = g_m1
        g_m1 = g
        q_m1 = qt
        in_skin = g < skin
        if full:
            # A point with no rail below it: half its distance d to the table (it cannot reach the
            # table unseen), or, on an unrolled rail, its height above the highest rail point near
            # that end (BOUND_Z_END_*: if it moves onto the table, by at most the reach, it is at
            # least that high above it), a margin like an in-table point's with the end's slope.
            # Either bound suffices, so the larger margin holds.
            d_edge = ti.max(q_lo - qt, qt - (q_lo + grid.s_max * grid.dq))
            m = ti.max(ti.Vector([0.5 * d_edge, 0.5 * d_edge / cm.yaw_sens[p, k, i]]), 0.0)
            if ok and rf.rolled == 0:
                end = 0
                z_end = cm.bounds[p, k, BOUND_Z_END_LO]
                if qt > q_lo:
                    end = ti.cast(grid.s_max, ti.i32)
                    z_end = cm.bounds[p, k, BOUND_Z_END_HI]
                m1e = (zc + pz - (z_end + rf.dz) - floor) / (2.0 * (1.0 + cm.slope_near[p, k, end]))
                m = ti.max(m, ti.Vector([m1e, m1e / cm.yaw_sens[p, k, i]]))
            if g < BIG:
                j = ti.cast(ti.min(ti.max((qt - q_lo) * grid.inv_dq, 0.0), grid.s_max), ti.i32)
                slope1 = 1.0 + cm.slope_near[p, k, j]
                # Over a steep rail a point's gap changes fast with lateral motion; taking such
                # points into the window while g < skin (1 + S) keeps every outside margin
                # >= (skin - floor) / 2 (a lateral width of about the skin on a steep face).
                in_skin = g < skin * ti.min(slope1, 1.0 + WINDOW_SLOPE_CAP)
                m1 = (g - floor) / (2.0 * slope1)
                m = ti.Vector([m1, m1 / cm.yaw_sens[p, k, i]])
            if not in_skin:
                if first < 0:
                    prefix = ti.min(prefix, m)
                else:
                    suffix = ti.min(suffix, m)
        if in_skin:
            if first < 0:
                first = i
            last = i
            suffix = ti.Vector([BIG, BIG])
    if best < BIG:
        if best_i == 0 or best_i == n - 1 or not over_table_interior(grid, best_q):
            best = BIG
            best_i = 0
    dmin = best
    t = 0.0
    if best < BIG and best_i > lo and best_i < hi:
        g_left = gaps[b, k, best_i - 1]
        g_right = gaps[b, k, best_i + 1]
        den = g_left - 2.0 * best + g_right
        if g_left < BIG and g_right < BIG and den > 0.0:
            dmin, t = polished_minimum(cm, w, rf, best_i, 0.5 * (g_left - g_right) / den, best, 0.0, zc, axle)
    dmin, best_i, t = other_minimum(cm, w, rf, dmin, best_i, t, r_i, r_t, r_g, r_q, zc, axle)
    return dmin, best_i, t, first, last, ti.min(prefix, suffix)


@ti.func
def overlap_crossing(cm: ti.template(), p: ti.i32, k: ti.i32, gaps: ti.template(), b: ti.i32, start: ti.i32, step: ti.i32, bound: ti.i32, eta_c: ti.f64):
    """Distance [m, along the wheel's lateral coordinate eta] from eta_c to where the stored absolute
    gaps of wheel points start, start + step, ... first reach 0 (linear between the last point below
    the rail and the first not below it); -1 when point ``bound`` is reached first."""
    j = start
    going = 1
    while going == 1:  # no short-circuit 'and' in Taichi: never read past the bound
        if j == bound:
            going = 0
        elif gaps[b, k, j + step] < 0.0:
            j += step
        else:
            going = 0
    width = -1.0
    if j != bound:
        g_in = gaps[b, k, j]
        g_out = gaps[b, k, j + step]
        e_in = cm.wheel[p, k, j, WHEEL_ETA]
        e_out = cm.wheel[p, k, j + step, WHEEL_ETA]
        if g_out >= 0.5 * BIG:
            width = ti.abs(e_in - eta_c)  # no rail beyond: the region ends at the last point
        else:
            width = ti.abs(e_in + (e_out - e_in) * (g_in / (g_in - g_out)) - eta_c)
    return width


@ti.func
def parabola_crossing(cm: ti.template(), p: ti.i32, k: ti.i32, start: ti.i32, step: ti.i32, eta_c: ti.f64, overlap: ti.f64, c2: ti.f64):
    """:func:`overlap_crossing` of the parabola -overlap + c2 (eta - eta_c)^2 sampled at the wheel
    points (the point curvature's overlap region with the same discretisation); -1 at the table end."""
    n = cm.wheel.shape[2]
    bound = 0
    if step > 0:
        bound = n - 1
    j = start
    going = 1
    while going == 1:
        if j == bound:
            going = 0
        elif -overlap + c2 * (cm.wheel[p, k, j + step, WHEEL_ETA] - eta_c) ** 2 < 0.0:
            j += step
        else:
            going = 0
    width = -1.0
    if j != bound:
        e_in = cm.wheel[p, k, j, WHEEL_ETA]
        e_out = cm.wheel[p, k, j + step, WHEEL_ETA]
        g_in = -overlap + c2 * (e_in - eta_c) ** 2
        g_out = -overlap + c2 * (e_out - eta_c) ** 2
        width = ti.abs(e_in + (e_out - e_in) * (g_in / (g_in - g_out)) - eta_c)
    return width


@ti.func
def overlap_curvature(cm: ti.template(), contact_out: ti.template(), w: ti.template(), gaps: ti.template(), lo: ti.i32, hi: ti.i32, count: ti.i32):
    """The relative lateral curvature B [1/m] of each contact from its overlap region (C_LATERAL_CURV).

    Around a contact with vertical overlap o and contact angle delta, the stored gaps of the wheel
    points are below the rail (< 0) over a region of half-width w along eta; a parabolic gap
    -o + (B / cos^3 delta) eta^2 (two profiles of relative curvature B) has w^2 = o cos^3 delta / B,
    so B = o cos^3 delta / w^2 measures the curvature over the width the contact really covers
    (where the profile curvature changes inside the patch, e.g. at the boundary of two arcs, B
    changes smoothly as the region moves instead of jumping). The crossings are linear between
    points; that discretisation error is removed by the same construction on the point
    curvature's parabola sampled at the same points (w is scaled by w_exact / w_sampled of that
    parabola). Each side is walked up to the midpoint to the neighbouring contact (contacts are in
    lateral order) and within lo..hi; the two sides' half-widths are averaged (one side when the
    other reaches its bound); the point value (k_w + k_r) / 2 where neither side closes or the
    contact's own point is not below the rail.
    """
    p = w.p
    k = w.k
    b = w.b
    for c in range(MAX_CONTACTS):
        if c < count:
            x = contact_out[b, k, c, C_INDEX]
            i_c = ti.cast(ti.floor(x + 0.5), ti.i32)
            left = lo
            right = hi
            if c > 0:
                left = ti.max(lo, ti.cast(ti.floor(0.5 * (x + contact_out[b, k, c - 1, C_INDEX])), ti.i32) + 1)
            if c + 1 < count:
                right = ti.min(hi, ti.cast(ti.floor(0.5 * (x + contact_out[b, k, c + 1, C_INDEX])), ti.i32))
            b_point = 0.5 * (contact_out[b, k, c, C_WHEEL_CURV] + contact_out[b, k, c, C_RAIL_CURV])
            curvature = b_point
            overlap = contact_out[b, k, c, C_VERTICAL_OVERLAP]
            if overlap > 0.0 and i_c >= left and i_c <= right and gaps[b, k, i_c] < 0.0:
                i0 = ti.cast(ti.floor(x), ti.i32)
                i1 = ti.min(i0 + 1, cm.wheel.shape[2] - 1)
                f = x - ti.cast(i0, ti.f64)
                eta_c = (1.0 - f) * cm.wheel[p, k, i0, WHEEL_ETA] + f * cm.wheel[p, k, i1, WHEEL_ETA]
                cos_d = ti.cos(contact_out[b, k, c, C_ANGLE])
                cos3 = cos_d * cos_d * cos_d
                c2 = b_point / cos3
                w_left = overlap_crossing(cm, p, k, gaps, b, i_c, -1, left, eta_c)
                w_right = overlap_crossing(cm, p, k, gaps, b, i_c, 1, right, eta_c)
                if b_point > 0.0 and c2 > 0.0:  # cos(angle) < 0 (a rolled rail past vertical): no parabola
                    exact = ti.sqrt(overlap / c2)
                    if w_left > 0.0:
                        sampled = parabola_crossing(cm, p, k, i_c, -1, eta_c, overlap, c2)
                        if sampled > 0.0:
                            w_left *= exact / sampled
                    if w_right > 0.0:
                        sampled = parabola_crossing(cm, p, k, i_c, 1, eta_c, overlap, c2)
                        if sampled > 0.0:
                            w_right *= exact / sampled
                half = -1.0
                if w_left > 0.0 and w_right > 0.0:
                    half = 0.5 * (w_left + w_right)
                elif w_left > 0.0:
                    half = w_left
                elif w_right > 0.0:
                    half = w_right
                if half > 0.0:
                    curvature = overlap * cos3 / (half * half)
            contact_out[b, k, c, C_LATERAL_CURV] = curvature


@ti.func
def scan_range(cm: ti.template(), w: ti.template(), rf: ti.template()):
    """(lo, hi): the wheel points a full scan without a window evaluates; every point outside has
    no rail below it (gap BIG), and lo and hi themselves are such points (or the profile's ends).

    The points whose tracing point lies over the displaced rail's table (:func:`table_range_displaced`),
    one more on each side. For a rolled rail the table is widened by how far the roll moves a
    point's table coordinate: with qr = pq + c (q - pq) + s (zw - pz) (to_rail_coordinates), a
    point over the table (|qr - pq| <= R, R the table end's largest distance from the pivot) has
    |q - qr| <= R (1 / c - 1) + (|s| / c) H, H = |zc - dz - pz| + BOUND_WHEEL_REACH bounding
    |zw - pz| over the wheel points; one table step more absorbs rounding. Since the points
    outside lo..hi have gap BIG and so do lo and hi (unless they are the profile's ends), the
    minimum, the eq 10-19 pass and the overlap walks over lo..hi give the all-points results.
    """
    p = w.p
    k = w.k
    n = cm.wheel.shape[2]
    axle = axle_direction(w.roll, w.yaw)
    widen = 1.0
    if rf.rolled != 0:
        q0 = cm.grid[p, k, GRID_Q0]
        q1 = q0 + cm.grid[p, k, GRID_DQ] * (cm.grid[p, k, GRID_N] - 1.0)
        reach = ti.max(ti.abs(q0 - rf.pq), ti.abs(q1 - rf.pq))
        height = ti.abs(w.zc0 - rf.dz - rf.pz) + cm.bounds[p, k, BOUND_WHEEL_REACH]
        shift = reach * (1.0 / rf.c - 1.0) + ti.abs(rf.s) / rf.c * height
        widen += shift * (1.0 / cm.grid[p, k, GRID_DQ])
    first, last = table_range_displaced(cm, w, axle, rf.dy, widen)
    lo = ti.max(first - 1, 0)
    hi = ti.min(last + 1, n - 1)
    if first > last:
        lo = 0
        hi = -1
    return lo, hi


@ti.func
def adapted_skin(age: ti.f64, skin_w: ti.f64, skin: ti.f64) -> ti.f64:
    """The skin [m] of a wheel's next window when its window of ``age`` steps (skin ``skin_w``) has
    ended: doubled after a short life, halved after a long one, within WINDOW_SKIN_MIN..MAX times
    the caller's ``skin`` (see WINDOW_AGE_SHORT)."""
    s = skin_w
    if age < WINDOW_AGE_SHORT:
        s = ti.min(2.0 * skin_w, WINDOW_SKIN_MAX * skin)
    elif age > WINDOW_AGE_LONG:
        s = ti.max(0.5 * skin_w, WINDOW_SKIN_MIN * skin)
    return s


@ti.func
def wheel_contacts_window(cm: ti.template(), search: ti.template(), contact_out: ti.template(), side_out: ti.template(), w: ti.template(), rf: ti.template(), win: ti.template(), gaps: ti.template(), skin: ti.f64):
    """Contacts of one wheel at a given pose and rail state (the dynamics step's contact search).

    Per wheel the distance function at the pose, its minimum dmin (< 0: the wheel penetrates), and
    the contacts by eq 10-19 with the elastic approach eps_d = -dmin (every minimum that penetrates;
    eq 14 with delta_1 = -dmin). Each contact also gets its vertical overlap -(dmin + gap) and the
    normal approach overlap * cos(contact angle) (columns C_VERTICAL_OVERLAP, C_NORMAL_APPROACH).
    A wheel with dmin >= 0 is lifted: no contact.

    One pass computes and stores the gaps of the points evaluated, the eq 10-19 pass reads them.
    Points are evaluated over a window when the time loop provides one (skin > 0); at-pose calls
    from Python pass skin 0: every call a scan of the points over the rail table (:func:`scan_range`).

    The window is the span of points whose gap was below the wheel's skin at the last full scan
    (win[.., WIN_SKIN]: ``skin`` at first, then :func:`adapted_skin` of the last window's life at
    every full scan that ends a window; any skin gives the same results), widened by
    WINDOW_DILATION points. A point i outside the in-skin span (the dilation points included: their
    neighbours outside the window must stay out of contact too, and an overlap region must close
    inside the window) had a gap g_i >= skin then, and its gap can have
    changed since by at most vertical + (1 + S_i)(across + K_i Y) (:func:`window_motion`; S_i the
    steepest rail slope within WINDOW_LATERAL_REACH of it, valid while across + K_max Y <= that
    reach and roll and yaw are within the rule's limits). The full scan stores the margins
    M1 = min (g_i - floor) / (2 (1 + S_i)) and M2 = min (g_i - floor) / (2 (1 + S_i) K_i) over
    those points, floor = (1 - WINDOW_BOUND_SHARE) skin; while vertical + across < M1 and Y < M2,
    every outside gap is still above floor > 0 (vertical + (1 + S_i)(across + K_i Y) <=
    (1 + S_i)(vertical + across) + (1 + S_i) K_i Y < (g_i - floor) / 2 + (g_i - floor) / 2), so
    every point outside the window is out of contact and the window
    gives exactly the all-points result (the same minimum, contacts and eq 18-19 decisions: an
    out-of-contact point between two candidates separates them either way; the overlap regions of
    :func:`overlap_curvature` end inside the window). A full scan (and a new window) is made when
    the rule fails, when the window finds no penetrating point, and when there is no valid window.
    ``skin`` <= 0 disables the window (every step a full scan). WIN_SCANS and WIN_POINTS count
    the work. Returns (dmin, count).
    """
    b = w.b
    k = w.k
    n = cm.wheel.shape[2]
    full = 1
    lo = 0
    hi = n - 1
    if skin <= 0.0:
        lo, hi = scan_range(cm, w, rf)
    # The wheel's own skin (adaptive, see WINDOW_AGE_SHORT); the caller's until it has one.
    skin_w = skin
    if skin > 0.0 and win[b, k, WIN_SKIN] > 0.0:
        skin_w = win[b, k, WIN_SKIN]
    if skin > 0.0 and win[b, k, WIN_VALID] > 0.5:
        vertical, across, yaw_term, within = window_motion(cm, w, rf, win)
        if (within == 1 and across + cm.bounds[w.p, k, BOUND_YAW_SENS] * yaw_term <= WINDOW_LATERAL_REACH
                and vertical + across < win[b, k, WIN_MARGIN] and yaw_term < win[b, k, WIN_YAW_MARGIN]):
            full = 0
            lo = ti.cast(win[b, k, WIN_LO], ti.i32)
            hi = ti.cast(win[b, k, WIN_HI], ti.i32)
        else:
            skin_w = adapted_skin(win[b, k, WIN_AGE], skin_w, skin)
    dmin, imin, tmin, first, last, margin = side_minimum_window(cm, w, rf, gaps, lo, hi, skin_w)
    if full == 0 and not (dmin < 0.0):
        full = 1
        skin_w = adapted_skin(win[b, k, WIN_AGE], skin_w, skin)
        win[b, k, WIN_POINTS] += ti.cast(hi - lo + 1, ti.f64)
        lo = 0
        hi = n - 1
        dmin, imin, tmin, first, last, margin = side_minimum_window(cm, w, rf, gaps, lo, hi, skin_w)
    win[b, k, WIN_POINTS] += ti.cast(hi - lo + 1, ti.f64)
    if full == 0:
        win[b, k, WIN_AGE] += 1.0
    if full == 1:
        win[b, k, WIN_SCANS] += 1.0
        win[b, k, WIN_VALID] = 0.0
        win[b, k, WIN_AGE] = 0.0
        if skin > 0.0:
            win[b, k, WIN_SKIN] = skin_w
        if skin > 0.0 and first >= 0:
            win[b, k, WIN_VALID] = 1.0
            win[b, k, WIN_MARGIN] = margin[0]
            win[b, k, WIN_YAW_MARGIN] = margin[1]
            win[b, k, WIN_LO] = ti.cast(ti.max(first - WINDOW_DILATION, 0), ti.f64)
            win[b, k, WIN_HI] = ti.cast(ti.min(last + WINDOW_DILATION, n - 1), ti.f64)
            win[b, k, WIN_ZC] = w.zc0
            win[b, k, WIN_Y] = w.y
            win[b, k, WIN_ROLL] = w.roll
            win[b, k, WIN_YAW] = w.yaw
            win[b, k, WIN_RAIL_DY] = rf.dy
            win[b, k, WIN_RAIL_DZ] = rf.dz
            win[b, k, WIN_RAIL_ROLL] = rf.roll
    side_out[b, k, S_DMIN] = dmin
    count = 0
    overflow = 0
    if dmin < 0.0:
        if search.single_point == 1:
            write_contact(cm, contact_out, w, rf, 0, imin, tmin, 0.0)
            count = 1
        else:
            count, overflow = side_contacts(cm, contact_out, w, rf, dmin, -dmin, search.eps_s, gaps, lo, hi)
    store_side_outputs(contact_out, side_out, w, count, overflow)
    for c in range(MAX_CONTACTS):
        if c < count:
            overlap = -(dmin + contact_out[b, k, c, C_GAP])
            contact_out[b, k, c, C_VERTICAL_OVERLAP] = overlap
            contact_out[b, k, c, C_NORMAL_APPROACH] = overlap * ti.cos(contact_out[b, k, c, C_ANGLE])
    overlap_curvature(cm, contact_out, w, gaps, lo, hi, count)
    return dmin, count


@ti.kernel
def kernel_static_contact(
    # Model:
    cm: ContactTables,
    search: StaticSearch,
    # Data in:
    y_in: _NDF,  # (B,) [m]
    yaw_in: _NDF,  # (B,) [rad]
    approach_in: _NDF,  # (A,) [m] broadcast as b % A
    # Data out:
    pose_out: _NDF,  # (B, 5)
    side_out: _NDF,  # (B, 2, 4)
    contact_out: _NDF,  # (B, 2, MAX_CONTACTS, 13)
    distance_out: _NDF,  # (B, 2, n) or (1, 1, 1) when search.store_distance == 0
    distance_y_out: _NDF,  # same shape as distance_out
):
    """The static search of B poses (one thread per pose).

    search.window_half = 0: the exhaustive search (every wheel point at every roll evaluation,
    :func:`side_contacts` over every point). > 0: the windowed search: solve_roll's windowed
    iteration, then :func:`span_contacts` (side_contacts' contacts, tracing only the points that
    can matter), whose discrete minimum over all points must be the one the iteration ended on (the
    global check); a pose that fails the check, or whose iteration did not end with status OK, is
    solved again exhaustively (the same roll iteration with half = 0, its table-range restriction
    and block skipping kept, and span_contacts: the exhaustive search's bits; docs/geometry.md,
    "Windowed search").
    """
    n_sets = cm.wheel.shape[0]
    n_app = approach_in.shape[0]
    # block_dim 1 with make_cpu_multithreading_loop=False (_runtime.init): a batch of <= 512 poses
    # runs on every core instead of one (taichi 1.7.4; ../shared/spec/performance.md).
    ti.loop_config(block_dim=1)
    for b in range(y_in.shape[0]):
        p = b % n_sets
        y = y_in[b]
        yaw = yaw_in[b]
        approach = approach_in[b % n_app]
        zc0 = search.zc0
        half = search.window_half
        if search.single_point == 1:
            half = 0  # single-point mode has no contact scan to make the global check
        # The windowed search's table-range restriction, block skipping and span_contacts also in
        # its exhaustive re-solve (the same bits as without them: docs/geometry.md, "Windowed search").
        restrict = ti.cast(half > 0, ti.i32)
        finished = 0
        for _attempt in range(2):  # the windowed search, then (rarely) the exhaustive one
            if finished == 0:
                theta, status, n_eval, resid, d_fin, i_fin, t_fin = solve_roll(cm, search, p, y, yaw, half, restrict)
                dl = d_fin[0]
                dr = d_fin[1]
                zc = zc0
                if status != STATUS_NO_CONTACT:
                    zc = zc0 - 0.5 * (dl + dr)
                pose_out[b, P_ROLL] = theta
                pose_out[b, P_ZC] = zc
                pose_out[b, P_STATUS] = ti.cast(status, ti.f64)
                pose_out[b, P_ITER] = ti.cast(n_eval, ti.f64)
                pose_out[b, P_RESID] = resid
                pose_out[b, P_RESOLVED] = ti.cast(search.window_half > 0 and half == 0, ti.f64)
                side_out[b, 0, S_DMIN] = dl
                side_out[b, 1, S_DMIN] = dr
                missed = 0
                if half > 0 and status != STATUS_OK and status != STATUS_NO_CONTACT:
                    missed = 1
                for k in range(2):
                    dmin = d_fin[k]
                    w = WheelCtx(b=b, p=p, k=k, y=y, zc0=zc0, zc=zc, roll=theta, yaw=yaw)
                    rf = rail_frame(cm, p, k, 0.0, 0.0, 0.0)
                    axle = axle_direction(theta, yaw)
                    if search.store_distance == 1:
                        n = cm.wheel.shape[2]
                        for i in range(n):
                            g = point_gap(cm, w, rf, i, zc0, axle)
                            if g < BIG:
                                g -= dmin
                            px, py, pz, ok = tracing_point(
                                cm.wheel[p, k, i, WHEEL_ETA], cm.wheel[p, k, i, WHEEL_R], cm.wheel[p, k, i, WHEEL_TAND], axle
                            )
                            distance_out[b, k, i] = g
                            distance_y_out[b, k, i] = y + py
                    # What wheel_contacts does: the exhaustive search scans every point
                    # (side_contacts), the windowed one (and its exhaustive re-solve) only the points
                    # that matter (span_contacts: the same contacts), with its global check.
                    if missed == 0:
                        count = 0
                        overflow = 0
                        if status != STATUS_NO_CONTACT:
                            lo = 0
                            hi = cm.wheel.shape[2] - 1
                            scan = 1
                            if search.single_point == 1:
                                write_contact(cm, contact_out, w, rf, 0, i_fin[k], t_fin[k], 0.0)
                                count = 1
                                scan = 0
                            elif restrict == 1:
                                # side_contacts over every point, tracing only those that matter
                                g_at = point_gap(cm, w, rf, i_fin[k], zc0, axle)
                                thresh = ti.max(approach, g_at - dmin) + PRUNE_MARGIN
                                count, overflow, i_global = span_contacts(cm, contact_out, w, axle, dmin, approach, search.eps_s, thresh)
                                scan = 0
                                if half > 0 and i_global != i_fin[k]:
                                    missed = 1
                            if scan == 1:
                                count, overflow = side_contacts(cm, contact_out, w, rf, dmin, approach, search.eps_s, None, lo, hi)
                            if half > 0 and missed == 0:
                                # A local minimum whose polished value is below dmin (a contact
                                # gap < 0): the exhaustive side_minimum may take that basin
                                # (other_minimum), which a window did not see.
                                for c in range(MAX_CONTACTS):
                                    if c < count and contact_out[b, k, c, C_GAP] < -PRUNE_MARGIN:
                                        missed = 1
                        store_side_outputs(contact_out, side_out, w, count, overflow)
                if missed == 1:
                    half = 0
                    for k, c, col in ti.ndrange(2, MAX_CONTACTS, 13):
                        contact_out[b, k, c, col] = 0.0
                else:
                    finished = 1


@ti.kernel
def kernel_contact_at_pose(
    # Model:
    cm: ContactTables,
    search: AtPoseSearch,
    # Data in:
    pose_in: _NDF,  # (B, 4) [y m, wheelset-centre height m, roll rad, yaw rad]
    rail_in: _NDF,  # (R, 2, >= 3) per side [lateral m, vertical m, roll rad, ...], broadcast b % R
    # Data out:
    side_out: _NDF,  # (B, 2, 4)
    contact_out: _NDF,  # (B, 2, MAX_CONTACTS, >= 15)
    scratch: ContactScratch,
    serial: ti.template(),
):
    """Contacts at given poses and rail states, without the roll iteration (see wheel_contacts_window).

    serial: a serial loop over the poses (small batches; types.SERIAL_MAX)."""
    n_sets = cm.wheel.shape[0]
    n_rail = rail_in.shape[0]
    ti.loop_config(serialize=serial, block_dim=1)
    for b in range(pose_in.shape[0]):
        p = b % n_sets
        for k in range(2):
            r = b % n_rail
            rf = rail_frame(cm, p, k, rail_in[r, k, RAIL_DY], rail_in[r, k, RAIL_DZ], rail_in[r, k, RAIL_ROLL])
            w = WheelCtx(b=b, p=p, k=k, y=pose_in[b, 0], zc0=pose_in[b, 1], zc=pose_in[b, 1], roll=pose_in[b, 2], yaw=pose_in[b, 3])
            wheel_contacts_window(cm, search, contact_out, side_out, w, rf, scratch.win, scratch.gaps, 0.0)

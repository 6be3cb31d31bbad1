"""NumPy reference of the car's equations of motion: qdd = f(q, qd, wheel-rail loads, track, speed).

Batch-first: W worlds (cars), parameters (V, N_VEHICLE_PARAMS) read as row ``w % V``. The Taichi
twin in :mod:`taichi_wr.vehicle._kernels` mirrors every function here line by line. Equations,
frames and signs: docs/vehicle.md; DOF order: :mod:`taichi_wr.vehicle.dofs`.

Structure (the same in both implementations):

1. the 20 suspension elements, each between an upper body A and a lower body B (12 secondary:
   carbody -> bogie; 8 primary: bogie -> wheelset). :func:`frame_offset` gives the pose of B's track
   frame in A's track frame (curvature and cant between the two stations), :func:`element_deflection`
   the relative displacement and velocity of the element's two attachment points in A's axes, a
   force law (:func:`spring_damper_force`, :func:`bump_stop_force`, :func:`yaw_damper_force`,
   :func:`traction_rod_force`) the force on B, and :func:`apply_element` adds it to B and its
   reaction to A (forces and moments about each CG, in each body's own axes);
2. the wheel-rail loads on the wheelsets;
3. :func:`body_accelerations`: gravity in the canted frame, the track frame's acceleration and angular
   acceleration, the wheelset's gyroscopic moments, divided by the masses and inertias.
"""

from __future__ import annotations

import numpy as np

from taichi_wr.errors import ConfigError
from taichi_wr.vehicle import dofs as D
from taichi_wr.vehicle import params as P

#: Element kinds.
KIND_SPRING, KIND_YAW_DAMPER, KIND_BUMP, KIND_TRACTION = range(4)
#: Secondary elements per bogie, in order: air spring left/right (with the vertical and lateral
#: dampers at the same point), anti-hunting damper left/right, lateral bump stop, traction rod.
SECONDARY_KINDS = (KIND_SPRING, KIND_SPRING, KIND_YAW_DAMPER, KIND_YAW_DAMPER, KIND_BUMP, KIND_TRACTION)
SECONDARY_SIDES = (1.0, -1.0, 1.0, -1.0, 0.0, 0.0)
N_SECONDARY = 12  # 2 bogies x 6
N_PRIMARY = 8  # 4 wheelsets x 2 axle boxes


def _cross(a, b):
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def _vec(x, y, z):
    x, y, z = np.broadcast_arrays(*(np.asarray(c, dtype=np.float64) for c in (x, y, z)))
    return np.stack([x, y, z], axis=-1)


# --------------------------------------------------------------------------------------------------
# Body bookkeeping


def body_pose(q, body: int):
    """(translation (W, 3), small rotation vector (W, 3)) of a body; wheelset pitch is 0."""
    base = D.BODY_BASE[body]
    t = q[:, base : base + 3]
    if body < D.BODY_WHEELSET0:
        th = q[:, base + 3 : base + 6]
    else:
        th = _vec(q[:, base + 3], 0.0, q[:, base + 4])
    return t, th


def body_station(pr, body: int):
    """Station of a body relative to the carbody [m], per world (W,)."""
    lc, lw = pr[:, P.P_LC], pr[:, P.P_LW]
    return (0.0 * lc, lc, -lc, lc + lw, lc - lw, -lc + lw, -lc - lw)[body]


def body_cg_height(pr, body: int):
    """Nominal CG height above the rail plane [m] (carbody hc, bogie hb, wheelset r0), per world."""
    if body == D.BODY_CARBODY:
        return pr[:, P.P_HC]
    if body < D.BODY_WHEELSET0:
        return pr[:, P.P_HB]
    return pr[:, P.P_R0]


# --------------------------------------------------------------------------------------------------
# Track frames


def frame_offset(track_a, track_b, d, speed):
    """Pose of body B's track frame in body A's track frame, stations d = s_B - s_A apart, and its rate.

    track_a, track_b: (W, K) track rows; d: (W,) m; speed (W,) m/s. Returns (dp, gam, dp_dot, gam_dot),
    each (W, 3) in A's axes: dp = position of B's frame origin minus (d, 0, 0); gam = small rotation
    vector of B's frame relative to A's. With the curvature taken linear between the stations:
    heading change dpsi = d (kA + kB) / 2, lateral offset e = d^2 (2 kA + kB) / 6 (horizontal),
    shortening of the chord kbar^2 d^3 / 6; the offset is resolved on A's canted axes
    (y: e cos phiA, z: -e sin phiA) and the heading change about the vertical (0, sin phiA, cos phiA);
    the cant difference phiB - phiA is a roll. Rates: d/dt = V d/ds.
    """
    ka, kb = track_a[:, D.TRACK_KAPPA], track_b[:, D.TRACK_KAPPA]
    pa, pb = track_a[:, D.TRACK_PHI], track_b[:, D.TRACK_PHI]
    dpa, dpb = track_a[:, D.TRACK_DPHI_DS], track_b[:, D.TRACK_DPHI_DS]
    dka, dkb = track_a[:, D.TRACK_DKAPPA_DS], track_b[:, D.TRACK_DKAPPA_DS]
    v = speed
    kbar = 0.5 * (ka + kb)
    kbar_dot = 0.5 * v * (dka + dkb)
    dpsi = d * kbar
    dpsi_dot = d * kbar_dot
    e = d * d * (2.0 * ka + kb) / 6.0
    e_dot = v * d * d * (2.0 * dka + dkb) / 6.0
    sa, ca = np.sin(pa), np.cos(pa)
    wa = v * dpa
    d3 = d * d * d / 6.0
    dp = _vec(-kbar * kbar * d3, e * ca, -e * sa)
    dp_dot = _vec(-2.0 * kbar * kbar_dot * d3, e_dot * ca - e * sa * wa, -e_dot * sa - e * ca * wa)
    gam = _vec(pb - pa, dpsi * sa, dpsi * ca)
    gam_dot = _vec(v * (dpb - dpa), dpsi_dot * sa + dpsi * ca * wa, dpsi_dot * ca - dpsi * sa * wa)
    return dp, gam, dp_dot, gam_dot


# --------------------------------------------------------------------------------------------------
# Elements


def element_deflection(pose_a, rate_a, pose_b, rate_b, r_a, r_b, rho_b, frame):
    """Relative displacement and velocity (W, 3) of B's attachment point from A's, in A's axes.

    pose = (t, th), rate = (t_dot, th_dot) of each body in its own frame; r_a, r_b: attachment point
    relative to each CG (own axes); rho_b: the point relative to B's frame origin; frame: the output
    of :func:`frame_offset`. First order in all small angles:

        delta     = dp     + gam     x rho_b + (t_B + th_B x r_b)         - (t_A + th_A x r_a)
        delta_dot = dp_dot + gam_dot x rho_b + (t_B' + th_B' x r_b)       - (t_A' + th_A' x r_a)

    (zero on tangent track with both bodies at their nominal positions: the points coincide.)
    """
    dp, gam, dp_dot, gam_dot = frame
    delta = dp + _cross(gam, rho_b) + pose_b[0] + _cross(pose_b[1], r_b) - pose_a[0] - _cross(pose_a[1], r_a)
    delta_dot = (
        dp_dot
        + _cross(gam_dot, rho_b)
        + rate_b[0]
        + _cross(rate_b[1], r_b)
        - rate_a[0]
        - _cross(rate_a[1], r_a)
    )
    return delta, delta_dot


def spring_damper_force(delta, delta_dot, k, c, preload):
    """Force on B (W, 3) of a diagonal spring-damper: -k delta - c delta_dot, plus the static preload.

    k, c: (W, 3) stiffness [N/m] and damping [N s/m] along A's axes; preload (W,) [N]: the static
    force that the element carries at zero deflection, pushing B down (and A up).
    """
    f = -k * delta - c * delta_dot
    f[:, 2] -= preload
    return f


def bump_stop_force(dy, clearance, k0, k1, d1):
    """Lateral force on B (W,) of a progressive bump stop at lateral deflection dy [m].

    Free within |dy| <= clearance; then, with the penetration p = |dy| - clearance, the stiffness
    rises linearly from k0 to k1 over p in [0, d1] and stays k1: F = k0 p + (k1 - k0) p^2 / (2 d1)
    for p <= d1, F(d1) + k1 (p - d1) beyond (continuous with a continuous slope). Opposes dy.
    """
    p = np.maximum(np.abs(dy) - clearance, 0.0)
    pin = np.minimum(p, d1)
    f = k0 * pin + (k1 - k0) * pin * pin / (2.0 * d1) + k1 * (p - pin)
    return -np.sign(dy) * f


def yaw_damper_force(v, c1, f_blow, c2):
    """Longitudinal force on B (W,) of an anti-hunting damper at relative velocity v [m/s].

    Bilinear and continuous: c1 v up to the blow-off force f_blow, then f_blow + c2 (|v| - f_blow / c1)
    with the sign of v. Opposes v.
    """
    vb = f_blow / c1
    av = np.abs(v)
    f = np.where(av <= vb, c1 * av, f_blow + c2 * (av - vb))
    return -np.sign(v) * f


def traction_rod_force(dx, k):
    """Longitudinal force on B (W,) of a traction rod (linear spring) at deflection dx [m]."""
    return -k * dx


def apply_element(load, body_a, body_b, force, gam, pose_a, pose_b, r_a, r_b):
    """Add an element's force on B (A's axes) to B and its reaction to A; moments about the CGs.

    load: (W, 7, 6) [force (3), moment (3)] per body in its own axes. B gets F - gam x F (the same
    vector on B's axes). Moment arms are the displaced attachment points r + th x r, so that static
    preloads produce the gravity (overturning) moments of a rolled or pitched body.
    """
    load[:, body_a, 0:3] -= force
    load[:, body_a, 3:6] -= _cross(r_a + _cross(pose_a[1], r_a), force)
    fb = force - _cross(gam, force)
    load[:, body_b, 0:3] += fb
    load[:, body_b, 3:6] += _cross(r_b + _cross(pose_b[1], r_b), fb)


def secondary_element(pr, j: int, m: int):
    """(kind, attachment point in the carbody frame (W, 3)) of secondary element m of bogie j."""
    kind = SECONDARY_KINDS[m]
    side = SECONDARY_SIDES[m]
    x = pr[:, P.P_LC] * (1.0 if j == 0 else -1.0)
    if kind == KIND_SPRING:
        point = _vec(x, side * pr[:, P.P_LS], pr[:, P.P_HS])
    elif kind == KIND_YAW_DAMPER:
        point = _vec(x, side * 0.5 * pr[:, P.P_LH], pr[:, P.P_HYD])
    elif kind == KIND_BUMP:
        point = _vec(x, 0.0, pr[:, P.P_HS])
    else:
        point = _vec(x, 0.0, pr[:, P.P_HTR])
    return kind, point


def element_force(pr, kind: int, delta, delta_dot, stiffness, damping, preload):
    """Force on B (W, 3) of an element of the given kind (see the force-law functions)."""
    zero = np.zeros_like(delta[:, 0])
    if kind == KIND_SPRING:
        return spring_damper_force(delta, delta_dot, stiffness, damping, preload)
    if kind == KIND_YAW_DAMPER:
        fx = yaw_damper_force(delta_dot[:, 0], pr[:, P.P_CSX], pr[:, P.P_YD_FORCE_BLOW], pr[:, P.P_YD_C2])
        return _vec(fx, zero, zero)
    if kind == KIND_BUMP:
        fy = bump_stop_force(
            delta[:, 1], pr[:, P.P_BUMP_CLEARANCE], pr[:, P.P_BUMP_K0], pr[:, P.P_BUMP_K1], pr[:, P.P_BUMP_D1]
        )
        return _vec(zero, fy, zero)
    return _vec(traction_rod_force(delta[:, 0], pr[:, P.P_KTR]), zero, zero)


def _connect(load, pr, q, qd, track, speed, a, b, point, kind, stiffness, damping, preload):
    """Add one suspension element between body a and body b (attached at ``point`` in b's station
    frame, (W, 3)) to ``load``: deflection in the frame offset between the stations, force law,
    equal and opposite loads on both bodies (the Taichi twin is ``connect_ti``)."""
    d = body_station(pr, b) - body_station(pr, a)
    frame = frame_offset(track[:, a], track[:, b], d, speed)
    rho_b = point - _vec(d, 0.0, 0.0)
    r_a = point - _vec(0.0, 0.0, body_cg_height(pr, a))
    r_b = rho_b - _vec(0.0, 0.0, body_cg_height(pr, b))
    pose_a, pose_b = body_pose(q, a), body_pose(q, b)
    delta, delta_dot = element_deflection(pose_a, body_pose(qd, a), pose_b, body_pose(qd, b), r_a, r_b, rho_b, frame)
    force = element_force(pr, kind, delta, delta_dot, stiffness, damping, preload)
    apply_element(load, a, b, force, frame[1], pose_a, pose_b, r_a, r_b)


def suspension_loads(pr, q, qd, track, speed):
    """(W, 7, 6) suspension forces and moments on every body, own axes, moments about the CGs."""
    w_count = q.shape[0]
    load = np.zeros((w_count, D.N_BODIES, 6))
    ks = np.stack([pr[:, P.P_KSX], pr[:, P.P_KSY], pr[:, P.P_KSZ]], axis=-1)
    cs = np.stack([0.0 * pr[:, P.P_CSY], pr[:, P.P_CSY], pr[:, P.P_CSZ]], axis=-1)
    kp = np.stack([pr[:, P.P_KPX], pr[:, P.P_KPY], pr[:, P.P_KPZ]], axis=-1)
    cp = np.stack([pr[:, P.P_CPX], pr[:, P.P_CPY], pr[:, P.P_CPZ]], axis=-1)
    # Secondary: carbody (A) -> bogie j (B)
    for e in range(N_SECONDARY):
        j, m = divmod(e, 6)
        kind, point = secondary_element(pr, j, m)
        _connect(load, pr, q, qd, track, speed, D.BODY_CARBODY, D.BODY_BOGIE0 + j, point, kind, ks, cs,
                 pr[:, P.P_PRELOAD_S])
    # Primary: bogie (A) -> wheelset (B), two axle boxes per wheelset
    for e in range(N_PRIMARY):
        ws, side_index = divmod(e, 2)
        side = 1.0 if side_index == 0 else -1.0
        a, b = D.BODY_BOGIE0 + ws // 2, D.BODY_WHEELSET0 + ws
        point = _vec(body_station(pr, b) - body_station(pr, a), side * pr[:, P.P_LP], pr[:, P.P_HP])
        _connect(load, pr, q, qd, track, speed, a, b, point, KIND_SPRING, kp, cp, pr[:, P.P_PRELOAD_P])
    return load


# --------------------------------------------------------------------------------------------------
# Accelerations


def body_accelerations(pr, body: int, load, qd, track_row, speed):
    """Accelerations of one body's DOFs, (W, 6) (carbody/bogie) or (W, 5) (wheelset), relative to its frame.

    Translation: t'' = F / M + g_frame - a_frame - alpha x c, with g_frame = g (0, -sin phi, -cos phi)
    (gravity on the canted axes), a_frame = V^2 kappa (0, cos phi, -sin phi) (the centripetal
    acceleration of the frame origin on the curve), alpha the frame's angular acceleration
    V^2 (phi'', kappa' sin phi + kappa phi' cos phi, kappa' cos phi - kappa phi' sin phi) and
    c = (0, 0, h_cg). Rotation: th'' = M / I - alpha; for a wheelset (spin Omega = V / r0 about +y):
    roll'' = (Mx + Iwy Omega (yaw' + V kappa cos phi)) / Iwx - alpha_x,
    yaw''  = (Mz - Iwy Omega (roll' + V phi')) / Iwz - alpha_z.
    """
    v = speed
    kappa, phi = track_row[:, D.TRACK_KAPPA], track_row[:, D.TRACK_PHI]
    dphi, dkappa = track_row[:, D.TRACK_DPHI_DS], track_row[:, D.TRACK_DKAPPA_DS]
    d2phi = track_row[:, D.TRACK_D2PHI_DS2] if track_row.shape[1] > D.TRACK_D2PHI_DS2 else 0.0 * kappa
    s, c = np.sin(phi), np.cos(phi)
    g = pr[:, P.P_G]
    v2 = v * v
    alpha = _vec(v2 * d2phi, v2 * (dkappa * s + kappa * dphi * c), v2 * (dkappa * c - kappa * dphi * s))
    h = body_cg_height(pr, body)
    if body == D.BODY_CARBODY:
        mass, inertia = pr[:, P.P_MC], np.stack([pr[:, P.P_ICX], pr[:, P.P_ICY], pr[:, P.P_ICZ]], -1)
    elif body < D.BODY_WHEELSET0:
        mass, inertia = pr[:, P.P_MB], np.stack([pr[:, P.P_IBX], pr[:, P.P_IBY], pr[:, P.P_IBZ]], -1)
    else:
        mass, inertia = pr[:, P.P_MW], np.stack([pr[:, P.P_IWX], pr[:, P.P_IWY], pr[:, P.P_IWZ]], -1)
    f = load[:, body, 0:3]
    ax = f[:, 0] / mass - alpha[:, 1] * h
    ay = f[:, 1] / mass - g * s - v2 * kappa * c + alpha[:, 0] * h
    az = f[:, 2] / mass - g * c + v2 * kappa * s
    mom = load[:, body, 3:6]
    if body < D.BODY_WHEELSET0:
        rot = mom / inertia - alpha
        return np.stack([ax, ay, az, rot[:, 0], rot[:, 1], rot[:, 2]], axis=-1)
    base = D.BODY_BASE[body]
    roll_dot, yaw_dot = qd[:, base + D.WROLL], qd[:, base + D.WYAW]
    spin_h = inertia[:, 1] * v / pr[:, P.P_R0]  # Iwy Omega
    roll = (mom[:, 0] + spin_h * (yaw_dot + v * kappa * c)) / inertia[:, 0] - alpha[:, 0]
    yaw = (mom[:, 2] - spin_h * (roll_dot + v * dphi)) / inertia[:, 2] - alpha[:, 2]
    return np.stack([ax, ay, az, roll, yaw], axis=-1)


def _check(name, value, shape):
    a = np.asarray(value, dtype=np.float64)
    if a.shape != shape:
        raise ConfigError(f"{name}: expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name}: expected finite values")
    return a


def prepare_inputs(vp, q, qd, wheel_force, wheel_moment, track, speed):
    """Validate and convert the inputs of the right-hand side (shapes, finiteness); float64 arrays."""
    vp = np.asarray(vp, dtype=np.float64)
    if vp.ndim != 2 or vp.shape[1] != P.N_VEHICLE_PARAMS:
        raise ConfigError(f"vp: expected shape (V, {P.N_VEHICLE_PARAMS}), got {vp.shape}")
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != D.N_DOF:
        raise ConfigError(f"q: expected shape (W, {D.N_DOF}), got {q.shape}")
    w = q.shape[0]
    if vp.shape[0] not in (1, w):
        raise ConfigError(f"vp: expected 1 or W = {w} rows, got {vp.shape[0]}")
    q = _check("q", q, (w, D.N_DOF))
    qd = _check("qd", qd, (w, D.N_DOF))
    wheel_force = _check("wheel_force", wheel_force, (w, D.N_WHEELSETS, 3))
    wheel_moment = _check("wheel_moment", wheel_moment, (w, D.N_WHEELSETS, 3))
    track = np.asarray(track, dtype=np.float64)
    if track.ndim != 3 or track.shape[:2] != (w, D.N_BODIES) or track.shape[2] not in (4, 5):
        raise ConfigError(f"track: expected shape (W, {D.N_BODIES}, 4 or 5), got {track.shape}")
    track = _check("track", track, track.shape)
    speed = _check("speed", speed, (w,))
    return vp, q, qd, wheel_force, wheel_moment, track, speed


def vehicle_accelerations_numpy(vp, q, qd, wheel_force, wheel_moment, track, speed):
    """Accelerations qdd (W, 38) of every car's DOFs relative to the track-following frames.

    vp: (V, N_VEHICLE_PARAMS) from :func:`pack_vehicle`, V = 1 or W (row w % V).
    q, qd: (W, 38) displacements and velocities (m, rad; m/s, rad/s), order of :mod:`dofs`.
    wheel_force: (W, 4, 3) [N] summed wheel-rail forces ON each wheelset, its local track axes.
    wheel_moment: (W, 4, 3) [N m] their summed moment about the wheelset centre, same axes (the y
    component is not used: the spin is not a DOF).
    track: (W, 7, K) per-body route data at the body stations (columns TRACK_*, K = 4 or 5).
    speed: (W,) forward speed V [m/s] of the track-following frames (constant within a step).
    """
    vp, q, qd, wheel_force, wheel_moment, track, speed = prepare_inputs(
        vp, q, qd, wheel_force, wheel_moment, track, speed
    )
    w_count = q.shape[0]
    pr = vp[np.arange(w_count) % vp.shape[0]]
    load = suspension_loads(pr, q, qd, track, speed)
    load[:, D.BODY_WHEELSET0 :, 0:3] += wheel_force
    load[:, D.BODY_WHEELSET0 :, 3:6] += wheel_moment
    qdd = np.zeros((w_count, D.N_DOF))
    for body in range(D.N_BODIES):
        base, n = D.BODY_BASE[body], D.BODY_NDOF[body]
        qdd[:, base : base + n] = body_accelerations(pr, body, load, qd, track[:, body], speed)
    # Constant speed: the carbody is held longitudinally to its frame (the traction and coupler
    # forces that keep the speed V; docs/vehicle.md). Left free, the net longitudinal creep force of
    # the wheels at the nominal spin (tens of kN on a curve) accelerates the whole car along its
    # frame: 72 m ahead of its station after the R400 run's 300 m.
    qdd[:, D.CAR_X] = 0.0
    return qdd


def static_wheel_loads(vp) -> np.ndarray:
    """Static vertical wheel-rail load of each wheelset (both wheels) [N] on tangent track.

    Q = 2 P_primary + Mw g = (Mc / 4 + Mb / 2 + Mw) g for every wheelset. Accepts a
    VehicleParameters (returns (4,)), one packed row (N_VEHICLE_PARAMS,) (returns (4,)) or a packed
    table (V, N_VEHICLE_PARAMS) (returns (V, 4)).
    """
    if isinstance(vp, P.VehicleParameters):
        vp = P.pack_vehicle([vp])[0]
    vp = np.asarray(vp, dtype=np.float64)
    if vp.shape[-1] != P.N_VEHICLE_PARAMS or vp.ndim not in (1, 2):
        raise ConfigError(
            f"vp: expected shape ({P.N_VEHICLE_PARAMS},) or (V, {P.N_VEHICLE_PARAMS}), got {vp.shape}"
        )
    q = 2.0 * vp[..., P.P_PRELOAD_P] + vp[..., P.P_MW] * vp[..., P.P_G]
    return np.repeat(q[..., None], D.N_WHEELSETS, axis=-1)


def static_wheel_force(vp, n_worlds: int) -> np.ndarray:
    """(W, 4, 3) wheel forces that hold the car at rest at q = 0 on tangent track (z = static loads)."""
    vp = np.asarray(vp, dtype=np.float64)
    loads = static_wheel_loads(vp[np.arange(n_worlds) % vp.shape[0]])
    out = np.zeros((n_worlds, D.N_WHEELSETS, 3))
    out[:, :, 2] = loads
    return out

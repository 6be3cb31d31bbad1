"""Taichi twin of :mod:`taichi_wr.vehicle.reference`: the car's right-hand side as a ``@ti.func``.

:func:`vehicle_accelerations_ti` computes qdd[w, :] for ONE world w; the fused time-loop kernel
calls it inside its parallel loop over worlds. Every block mirrors the NumPy function of the same
name (without ``_ti``) line by line:

* :func:`frame_offset_ti`       <-> reference.frame_offset
* :func:`element_deflection_ti` <-> reference.element_deflection
* :func:`spring_damper_force_ti`, :func:`bump_stop_force_ti`, :func:`yaw_damper_force_ti`,
  :func:`traction_rod_force_ti` <-> the force laws
* :func:`apply_element_ti`      <-> reference.apply_element
* :func:`body_accelerations_ti` <-> reference.body_accelerations

The output array qdd[w, :] doubles as the load accumulator (forces and moments per body) before it
is turned into accelerations, so the function needs no large local arrays. All inner loops are
serial (one thread per world): results are deterministic.

No ``from __future__ import annotations`` here: Taichi reads the kernel annotations as objects.
"""

import numpy as np
import taichi as ti

from taichi_wr.vehicle import dofs as D
from taichi_wr.vehicle import params as P
from taichi_wr.vehicle import reference as R

vec3 = ti.types.vector(3, ti.f64)


@ti.dataclass
class BodyState:
    """Pose and rate of one body in its track frame: translation t, small rotation th, and rates."""

    t: vec3
    th: vec3
    t_dot: vec3
    th_dot: vec3


@ti.dataclass
class FrameOffset:
    """Pose of body B's track frame in body A's (see reference.frame_offset), and its rate."""

    dp: vec3
    gam: vec3
    dp_dot: vec3
    gam_dot: vec3


@ti.dataclass
class Element:
    """One suspension element: upper body A, lower body B, kind, attachment point in A's frame [m],
    diagonal stiffness k [N/m] and damping c [N s/m] (springs only), static preload [N] (springs)."""

    body_a: ti.i32
    body_b: ti.i32
    kind: ti.i32
    point: vec3
    k: vec3
    c: vec3
    preload: ti.f64


@ti.func
def body_base_ti(body):
    """First DOF index of a body (0, 6, 12, then 18 + 5 a)."""
    base = 6 * body
    if body >= D.BODY_WHEELSET0:
        base = 18 + 5 * (body - D.BODY_WHEELSET0)
    return base


@ti.func
def body_state_ti(q: ti.template(), qd: ti.template(), w, body):
    """BodyState of a body of world w (wheelset pitch and pitch rate are 0)."""
    # Data in: q, qd (W, 38)
    base = body_base_ti(body)
    t = vec3(q[w, base], q[w, base + 1], q[w, base + 2])
    t_dot = vec3(qd[w, base], qd[w, base + 1], qd[w, base + 2])
    th = vec3(0.0)
    th_dot = vec3(0.0)
    if body < D.BODY_WHEELSET0:
        th = vec3(q[w, base + 3], q[w, base + 4], q[w, base + 5])
        th_dot = vec3(qd[w, base + 3], qd[w, base + 4], qd[w, base + 5])
    else:
        th = vec3(q[w, base + 3], 0.0, q[w, base + 4])
        th_dot = vec3(qd[w, base + 3], 0.0, qd[w, base + 4])
    return BodyState(t=t, th=th, t_dot=t_dot, th_dot=th_dot)


@ti.func
def body_station_ti(vp: ti.template(), v, body):
    """Station of a body relative to the carbody [m]."""
    lc = vp[v, P.P_LC]
    lw = vp[v, P.P_LW]
    out = 0.0
    if body == D.BODY_BOGIE0:
        out = lc
    elif body == D.BODY_BOGIE1:
        out = -lc
    elif body == 3:
        out = lc + lw
    elif body == 4:
        out = lc - lw
    elif body == 5:
        out = -lc + lw
    elif body == 6:
        out = -lc - lw
    return out


@ti.func
def body_cg_height_ti(vp: ti.template(), v, body):
    """Nominal CG height above the rail plane [m]: hc, hb or r0."""
    out = vp[v, P.P_R0]
    if body == D.BODY_CARBODY:
        out = vp[v, P.P_HC]
    elif body < D.BODY_WHEELSET0:
        out = vp[v, P.P_HB]
    return out


@ti.func
def frame_offset_ti(track: ti.template(), w, body_a, body_b, d, speed):
    """FrameOffset of body B's track frame in body A's, stations d = s_B - s_A apart."""
    # Data in: track (W, 7, K); d [m]; speed [m/s]
    ka = track[w, body_a, D.TRACK_KAPPA]
    kb = track[w, body_b, D.TRACK_KAPPA]
    pa = track[w, body_a, D.TRACK_PHI]
    pb = track[w, body_b, D.TRACK_PHI]
    dpa = track[w, body_a, D.TRACK_DPHI_DS]
    dpb = track[w, body_b, D.TRACK_DPHI_DS]
    dka = track[w, body_a, D.TRACK_DKAPPA_DS]
    dkb = track[w, body_b, D.TRACK_DKAPPA_DS]
    v = speed
    kbar = 0.5 * (ka + kb)
    kbar_dot = 0.5 * v * (dka + dkb)
    dpsi = d * kbar
    dpsi_dot = d * kbar_dot
    e = d * d * (2.0 * ka + kb) / 6.0
    e_dot = v * d * d * (2.0 * dka + dkb) / 6.0
    sa = ti.sin(pa)
    ca = ti.cos(pa)
    wa = v * dpa
    d3 = d * d * d / 6.0
    dp = vec3(-kbar * kbar * d3, e * ca, -e * sa)
    dp_dot = vec3(-2.0 * kbar * kbar_dot * d3, e_dot * ca - e * sa * wa, -e_dot * sa - e * ca * wa)
    gam = vec3(pb - pa, dpsi * sa, dpsi * ca)
    gam_dot = vec3(v * (dpb - dpa), dpsi_dot * sa + dpsi * ca * wa, dpsi_dot * ca - dpsi * sa * wa)
    return FrameOffset(dp=dp, gam=gam, dp_dot=dp_dot, gam_dot=gam_dot)


@ti.func
def _cross_ti(a, b):
    return vec3(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@ti.func
def element_deflection_ti(sa, sb, r_a, r_b, rho_b, frame):
    """(delta, delta_dot) of B's attachment point from A's, A's axes (reference.element_deflection)."""
    delta = (
        frame.dp + _cross_ti(frame.gam, rho_b) + sb.t + _cross_ti(sb.th, r_b) - sa.t - _cross_ti(sa.th, r_a)
    )
    delta_dot = (
        frame.dp_dot
        + _cross_ti(frame.gam_dot, rho_b)
        + sb.t_dot
        + _cross_ti(sb.th_dot, r_b)
        - sa.t_dot
        - _cross_ti(sa.th_dot, r_a)
    )
    return delta, delta_dot


@ti.func
def _sign_ti(x):
    out = 0.0
    if x > 0.0:
        out = 1.0
    elif x < 0.0:
        out = -1.0
    return out


@ti.func
def spring_damper_force_ti(delta, delta_dot, k, c, preload):
    """Force on B: -k delta - c delta_dot (component-wise) minus the preload on z."""
    f = -k * delta - c * delta_dot
    f[2] -= preload
    return f


@ti.func
def bump_stop_force_ti(dy, clearance, k0, k1, d1):
    """Lateral force on B of the progressive bump stop (reference.bump_stop_force)."""
    p = ti.max(ti.abs(dy) - clearance, 0.0)
    pin = ti.min(p, d1)
    f = k0 * pin + (k1 - k0) * pin * pin / (2.0 * d1) + k1 * (p - pin)
    return -_sign_ti(dy) * f


@ti.func
def yaw_damper_force_ti(vel, c1, f_blow, c2):
    """Longitudinal force on B of the bilinear anti-hunting damper (reference.yaw_damper_force)."""
    vb = f_blow / c1
    av = ti.abs(vel)
    f = c1 * av
    if av > vb:
        f = f_blow + c2 * (av - vb)
    return -_sign_ti(vel) * f


@ti.func
def traction_rod_force_ti(dx, k):
    """Longitudinal force on B of the traction rod."""
    return -k * dx


@ti.func
def _add_load_ti(acc: ti.template(), w, body, f, m):
    """Add force f and moment m (own axes) to a body's slots of the accumulator acc[w, :]."""
    base = body_base_ti(body)
    for c in ti.static(range(3)):
        acc[w, base + c] += f[c]
    if body < D.BODY_WHEELSET0:
        for c in ti.static(range(3)):
            acc[w, base + 3 + c] += m[c]
    else:
        acc[w, base + D.WROLL] += m[0]
        acc[w, base + D.WYAW] += m[2]
        # The y moment (about the axle) is not used: the spin is not a DOF.


@ti.func
def apply_element_ti(acc: ti.template(), w, body_a, body_b, force, gam, sa, sb, r_a, r_b):
    """Add an element's force on B to B and its reaction to A (reference.apply_element)."""
    _add_load_ti(acc, w, body_a, -force, -_cross_ti(r_a + _cross_ti(sa.th, r_a), force))
    fb = force - _cross_ti(gam, force)
    _add_load_ti(acc, w, body_b, fb, _cross_ti(r_b + _cross_ti(sb.th, r_b), fb))


@ti.func
def secondary_element_ti(vp: ti.template(), v, e, k, c):
    """Element e (0..11) of the secondary suspension: bogie j = e // 6, element m = e % 6 (reference)."""
    j = e // 6
    m = e % 6
    x = vp[v, P.P_LC]
    if j == 1:
        x = -x
    side = 0.0
    if m == 0 or m == 2:
        side = 1.0
    elif m == 1 or m == 3:
        side = -1.0
    kind = R.KIND_SPRING
    point = vec3(x, side * vp[v, P.P_LS], vp[v, P.P_HS])
    if m == 2 or m == 3:
        kind = R.KIND_YAW_DAMPER
        point = vec3(x, side * 0.5 * vp[v, P.P_LH], vp[v, P.P_HYD])
    elif m == 4:
        kind = R.KIND_BUMP
        point = vec3(x, 0.0, vp[v, P.P_HS])
    elif m == 5:
        kind = R.KIND_TRACTION
        point = vec3(x, 0.0, vp[v, P.P_HTR])
    return Element(
        body_a=D.BODY_CARBODY, body_b=D.BODY_BOGIE0 + j, kind=kind, point=point, k=k, c=c,
        preload=vp[v, P.P_PRELOAD_S],
    )  # fmt: skip


@ti.func
def primary_element_ti(vp: ti.template(), v, e, k, c):
    """Element e (0..7) of the primary suspension: wheelset e // 2, left (e even) or right axle box."""
    ws = e // 2
    side = 1.0
    if e % 2 == 1:
        side = -1.0
    body_a = D.BODY_BOGIE0 + ws // 2
    body_b = D.BODY_WHEELSET0 + ws
    d = body_station_ti(vp, v, body_b) - body_station_ti(vp, v, body_a)
    return Element(
        body_a=body_a, body_b=body_b, kind=R.KIND_SPRING, point=vec3(d, side * vp[v, P.P_LP], vp[v, P.P_HP]),
        k=k, c=c, preload=vp[v, P.P_PRELOAD_P],
    )  # fmt: skip


@ti.func
def element_force_ti(vp: ti.template(), v, kind, delta, delta_dot, k, c, preload):
    """Force on B of an element of the given kind (reference.element_force)."""
    f = vec3(0.0)
    if kind == R.KIND_SPRING:
        f = spring_damper_force_ti(delta, delta_dot, k, c, preload)
    elif kind == R.KIND_YAW_DAMPER:
        f[0] = yaw_damper_force_ti(delta_dot[0], vp[v, P.P_CSX], vp[v, P.P_YD_FORCE_BLOW], vp[v, P.P_YD_C2])
    elif kind == R.KIND_BUMP:
        f[1] = bump_stop_force_ti(
            delta[1], vp[v, P.P_BUMP_CLEARANCE], vp[v, P.P_BUMP_K0], vp[v, P.P_BUMP_K1], vp[v, P.P_BUMP_D1]
        )
    else:
        f[0] = traction_rod_force_ti(delta[0], vp[v, P.P_KTR])
    return f


@ti.func
def connect_ti(vp: ti.template(), v, q: ti.template(), qd: ti.template(), track: ti.template(), speed, w,
               el, acc: ti.template()):  # fmt: skip
    """Add the loads of one Element (attachment point given in A's frame) to acc[w, :]."""
    # Model: vp, row v; el (Element)
    # Data in: q, qd, track, speed, w
    # Data out: acc (load accumulator)
    d = body_station_ti(vp, v, el.body_b) - body_station_ti(vp, v, el.body_a)
    frame = frame_offset_ti(track, w, el.body_a, el.body_b, d, speed)
    rho_b = el.point - vec3(d, 0.0, 0.0)
    r_a = el.point - vec3(0.0, 0.0, body_cg_height_ti(vp, v, el.body_a))
    r_b = rho_b - vec3(0.0, 0.0, body_cg_height_ti(vp, v, el.body_b))
    sa = body_state_ti(q, qd, w, el.body_a)
    sb = body_state_ti(q, qd, w, el.body_b)
    delta, delta_dot = element_deflection_ti(sa, sb, r_a, r_b, rho_b, frame)
    force = element_force_ti(vp, v, el.kind, delta, delta_dot, el.k, el.c, el.preload)
    apply_element_ti(acc, w, el.body_a, el.body_b, force, frame.gam, sa, sb, r_a, r_b)


@ti.func
def body_accelerations_ti(vp: ti.template(), v, qd: ti.template(), track: ti.template(), speed, w, body,
                          acc: ti.template()):  # fmt: skip
    """Turn a body's loads in acc[w, :] into its accelerations, in place (reference.body_accelerations)."""
    vel = speed
    kappa = track[w, body, D.TRACK_KAPPA]
    phi = track[w, body, D.TRACK_PHI]
    dphi = track[w, body, D.TRACK_DPHI_DS]
    dkappa = track[w, body, D.TRACK_DKAPPA_DS]
    d2phi = 0.0
    if track.shape[2] > D.TRACK_D2PHI_DS2:
        d2phi = track[w, body, D.TRACK_D2PHI_DS2]
    s = ti.sin(phi)
    c = ti.cos(phi)
    g = vp[v, P.P_G]
    v2 = vel * vel
    alpha = vec3(v2 * d2phi, v2 * (dkappa * s + kappa * dphi * c), v2 * (dkappa * c - kappa * dphi * s))
    h = body_cg_height_ti(vp, v, body)
    mass = vp[v, P.P_MW]
    inertia = vec3(vp[v, P.P_IWX], vp[v, P.P_IWY], vp[v, P.P_IWZ])
    if body == D.BODY_CARBODY:
        mass = vp[v, P.P_MC]
        inertia = vec3(vp[v, P.P_ICX], vp[v, P.P_ICY], vp[v, P.P_ICZ])
    elif body < D.BODY_WHEELSET0:
        mass = vp[v, P.P_MB]
        inertia = vec3(vp[v, P.P_IBX], vp[v, P.P_IBY], vp[v, P.P_IBZ])
    base = body_base_ti(body)
    f = vec3(acc[w, base], acc[w, base + 1], acc[w, base + 2])
    acc[w, base] = f[0] / mass - alpha[1] * h
    acc[w, base + 1] = f[1] / mass - g * s - v2 * kappa * c + alpha[0] * h
    acc[w, base + 2] = f[2] / mass - g * c + v2 * kappa * s
    if body < D.BODY_WHEELSET0:
        for k in ti.static(range(3)):
            acc[w, base + 3 + k] = acc[w, base + 3 + k] / inertia[k] - alpha[k]
    else:
        roll_dot = qd[w, base + D.WROLL]
        yaw_dot = qd[w, base + D.WYAW]
        spin_h = inertia[1] * vel / vp[v, P.P_R0]
        mx = acc[w, base + D.WROLL]
        mz = acc[w, base + D.WYAW]
        acc[w, base + D.WROLL] = (mx + spin_h * (yaw_dot + vel * kappa * c)) / inertia[0] - alpha[0]
        acc[w, base + D.WYAW] = (mz - spin_h * (roll_dot + vel * dphi)) / inertia[2] - alpha[2]


@ti.func
def vehicle_accelerations_ti(
    # Model
    vp: ti.template(),
    # Data in
    q: ti.template(),
    qd: ti.template(),
    wheel_force: ti.template(),
    wheel_moment: ti.template(),
    track: ti.template(),
    speed,
    w,
    # Data out
    qdd: ti.template(),
):
    """qdd[w, :] (38 accelerations) of world w; Taichi twin of reference.vehicle_accelerations_numpy.

    vp (V, N_VEHICLE_PARAMS), row w % V; q, qd (W, 38); wheel_force, wheel_moment (W, 4, 3);
    track (W, 7, K >= 4); speed: this world's V [m/s] (a scalar, e.g. speed[w]); qdd (W, 38) is
    overwritten (its row w is used as the load accumulator first).
    """
    v = w % vp.shape[0]
    for i in range(D.N_DOF):
        qdd[w, i] = 0.0
    ks = vec3(vp[v, P.P_KSX], vp[v, P.P_KSY], vp[v, P.P_KSZ])
    cs = vec3(0.0 * vp[v, P.P_CSY], vp[v, P.P_CSY], vp[v, P.P_CSZ])
    kp = vec3(vp[v, P.P_KPX], vp[v, P.P_KPY], vp[v, P.P_KPZ])
    cp = vec3(vp[v, P.P_CPX], vp[v, P.P_CPY], vp[v, P.P_CPZ])
    # Secondary: carbody -> bogie j; primary: bogie -> wheelset
    # (one loop, so that the element code is inlined once: compile time)
    for e in range(R.N_SECONDARY + R.N_PRIMARY):
        el = secondary_element_ti(vp, v, e, ks, cs)
        if e >= R.N_SECONDARY:
            el = primary_element_ti(vp, v, e - R.N_SECONDARY, kp, cp)
        connect_ti(vp, v, q, qd, track, speed, w, el, qdd)
    # Wheel-rail loads
    for a in range(D.N_WHEELSETS):
        _add_load_ti(
            qdd,
            w,
            D.BODY_WHEELSET0 + a,
            vec3(wheel_force[w, a, 0], wheel_force[w, a, 1], wheel_force[w, a, 2]),
            vec3(wheel_moment[w, a, 0], wheel_moment[w, a, 1], wheel_moment[w, a, 2]),
        )
    for body in range(D.N_BODIES):
        body_accelerations_ti(vp, v, qd, track, speed, w, body, qdd)
    qdd[w, D.CAR_X] = 0.0  # constant speed: the carbody is held longitudinally (reference: why)


@ti.kernel
def kernel_vehicle_accelerations(
    # Model
    vp: ti.types.ndarray(dtype=ti.f64, ndim=2),
    # Data in
    q: ti.types.ndarray(dtype=ti.f64, ndim=2),
    qd: ti.types.ndarray(dtype=ti.f64, ndim=2),
    wheel_force: ti.types.ndarray(dtype=ti.f64, ndim=3),
    wheel_moment: ti.types.ndarray(dtype=ti.f64, ndim=3),
    track: ti.types.ndarray(dtype=ti.f64, ndim=3),
    speed: ti.types.ndarray(dtype=ti.f64, ndim=1),
    # Data out
    qdd: ti.types.ndarray(dtype=ti.f64, ndim=2),
):
    """qdd for every world (parallel over w)."""
    for w in range(q.shape[0]):
        vehicle_accelerations_ti(vp, q, qd, wheel_force, wheel_moment, track, speed[w], w, qdd)


def vehicle_accelerations_taichi(vp, q, qd, wheel_force, wheel_moment, track, speed):
    """Taichi evaluation with the signature and result of reference.vehicle_accelerations_numpy."""
    vp, q, qd, wheel_force, wheel_moment, track, speed = R.prepare_inputs(
        vp, q, qd, wheel_force, wheel_moment, track, speed
    )
    qdd = np.zeros_like(q)
    kernel_vehicle_accelerations(
        np.ascontiguousarray(vp),
        np.ascontiguousarray(q),
        np.ascontiguousarray(qd),
        np.ascontiguousarray(wheel_force),
        np.ascontiguousarray(wheel_moment),
        np.ascontiguousarray(track),
        np.ascontiguousarray(speed),
        qdd,
    )
    return qdd

"""The car's equations of motion: Taichi twin vs NumPy reference, statics, closed forms, symmetry, signs.

Verification cases (closed forms written next to each test). Conventions: docs/conventions.md
(x forward, y left, z up; roll right-hand about +x, left end up; a left curve has kappa = +1/R and
cant angle phi_c < 0) and docs/vehicle.md.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from taichi_wr.errors import ConfigError
from taichi_wr.vehicle import (
    VehicleParameters,
    pack_vehicle,
    static_wheel_force,
    static_wheel_loads,
    vehicle_accelerations_numpy,
    vehicle_accelerations_taichi,
)
from taichi_wr.vehicle import dofs as D
from taichi_wr.vehicle import params as P

#: Taichi vs NumPy: the same f64 arithmetic in the same order; only the compiler's evaluation
#: order (fused/reassociated expressions, libm sin/cos) may differ, a few ulps of the terms summed.
TWIN_RTOL = 1e-10
#: Statics: the preloads and the weights are the same products, summed in a different order.
STATIC_RTOL = 1e-9
#: Mirror images: the same numbers, summed in another order (left and right elements swap).
MIRROR_RTOL = 1e-12

IMPLS = {"numpy": vehicle_accelerations_numpy, "taichi": vehicle_accelerations_taichi}
PARAMS = VehicleParameters()
VP = pack_vehicle([PARAMS])


def _rest(w=1, k=5):
    """Zero state, zero loads, tangent track, V = 0: (q, qd, wheel_force, wheel_moment, track, speed)."""
    return (
        np.zeros((w, D.N_DOF)),
        np.zeros((w, D.N_DOF)),
        np.zeros((w, D.N_WHEELSETS, 3)),
        np.zeros((w, D.N_WHEELSETS, 3)),
        np.zeros((w, D.N_BODIES, k)),
        np.zeros(w),
    )


def _random_case(rng, w=8, k=5):
    """Random states, loads and track data at realistic scales, exercising every nonlinear branch."""
    q = rng.normal(size=(w, D.N_DOF)) * 0.005
    q[:, [D.CAR_ROLL, D.CAR_PITCH, D.CAR_YAW]] *= 0.2  # rad
    qd = rng.normal(size=(w, D.N_DOF)) * 0.05
    # Bump stops: carbody far enough off the bogies in some worlds (clearance 30 mm)
    q[0:2, [D.bogie_dof(0, D.DY), D.bogie_dof(1, D.DY)]] = 0.0
    q[0, D.CAR_Y] = 0.035  # 5 mm into the left bump stop
    q[1, D.CAR_Y] = -0.055  # 25 mm: beyond the progressive range (d1 = 10 mm)
    wheel_force = rng.normal(size=(w, D.N_WHEELSETS, 3)) * 2e4
    wheel_force[:, :, 2] += static_wheel_loads(VP)[0]
    wheel_moment = rng.normal(size=(w, D.N_WHEELSETS, 3)) * 2e3
    track = np.zeros((w, D.N_BODIES, k))
    track[:, :, D.TRACK_KAPPA] = rng.normal(size=(w, 1)) / 400 + rng.normal(size=(w, D.N_BODIES)) * 1e-4
    track[:, :, D.TRACK_PHI] = rng.normal(size=(w, 1)) * 0.08 + rng.normal(size=(w, D.N_BODIES)) * 1e-3
    track[:, :, D.TRACK_DPHI_DS] = rng.normal(size=(w, D.N_BODIES)) * 1e-3
    track[:, :, D.TRACK_DKAPPA_DS] = rng.normal(size=(w, D.N_BODIES)) * 3e-5
    if k > 4:
        track[:, :, D.TRACK_D2PHI_DS2] = rng.normal(size=(w, D.N_BODIES)) * 1e-4
    speed = rng.uniform(0.0, 100.0 / 3.6, size=w)
    return q, qd, wheel_force, wheel_moment, track, speed


def _random_params(rng, n):
    """n parameter sets around the CRH2 defaults (every value scaled by 0.7 .. 1.3)."""
    out = []
    for _ in range(n):
        kw = {}
        for name in P.PACKED_FIELDS:
            value = getattr(PARAMS, name)
            kw[name] = value * rng.uniform(0.7, 1.3)
        kw["lc"] = max(kw["lc"], kw["lw"] + 1.0)
        out.append(VehicleParameters(**kw))
    return out


def _assert_close_columns(got, ref, rtol):
    """Per DOF: |got - ref| <= rtol (|ref| + max |ref column|): a near-cancelling entry is judged on
    its column."""
    scale = np.max(np.abs(ref), axis=0)
    for i, name in enumerate(D.DOF_NAMES):
        np.testing.assert_allclose(
            got[:, i], ref[:, i], rtol=rtol, atol=rtol * scale[i], err_msg=f"mismatch: {name}"
        )


# --------------------------------------------------------------------------------------------------
# Twin


@pytest.mark.parametrize("n_params", [1, 8])
@pytest.mark.parametrize("k", [4, 5])
def test_taichi_matches_numpy_on_random_states(n_params, k):
    rng = np.random.default_rng(7 + n_params + k)
    case = _random_case(rng, w=8, k=k)
    vp = VP if n_params == 1 else pack_vehicle(_random_params(rng, n_params))
    ref = vehicle_accelerations_numpy(vp, *case)
    got = vehicle_accelerations_taichi(vp, *case)
    _assert_close_columns(got, ref, TWIN_RTOL)
    # The case reaches the bump stops and the yaw-damper blow-off (otherwise it tests less than it says)
    rel_y = case[0][:, D.CAR_Y] - case[0][:, D.bogie_dof(0, D.DY)]
    assert np.sum(np.abs(rel_y) > PARAMS.bump_clearance + PARAMS.bump_d1) >= 1
    assert (
        np.sum(
            (np.abs(rel_y) > PARAMS.bump_clearance) & (np.abs(rel_y) < PARAMS.bump_clearance + PARAMS.bump_d1)
        )
        >= 1
    )
    yaw_rate = case[1][:, D.bogie_dof(0, D.DYAW)] - case[1][:, D.CAR_YAW]
    v_blow = PARAMS.yaw_damper_blow_off_force / PARAMS.csx
    assert np.any(np.abs(yaw_rate) * 0.5 * PARAMS.lh > 2 * v_blow)
    held = D.CAR_X  # the carbody is held longitudinally (test_carbody_is_held_longitudinally)
    assert np.all(ref[:, held] == 0.0) and np.all(got[:, held] == 0.0)
    assert np.all(np.abs(np.delete(ref, held, axis=1)) > 0)


def test_per_world_parameters_are_used_row_by_row():
    """With V = W rows, world w's result equals a one-world call with row w."""
    rng = np.random.default_rng(3)
    case = _random_case(rng, w=3)
    vp = pack_vehicle(_random_params(rng, 3))
    full = vehicle_accelerations_numpy(vp, *case)
    for w in range(3):
        one = vehicle_accelerations_numpy(vp[w : w + 1], *(c[w : w + 1] for c in case))
        np.testing.assert_array_equal(full[w], one[0])
    assert not np.allclose(full[0], vehicle_accelerations_numpy(VP, *(c[0:1] for c in case))[0])


# --------------------------------------------------------------------------------------------------
# Statics


def test_static_wheel_loads_sum_to_the_weight():
    loads = static_wheel_loads(PARAMS)
    assert loads.shape == (4,)
    weight = (PARAMS.mc + 2 * PARAMS.mb + 4 * PARAMS.mw) * PARAMS.g
    # Statics: the same products summed in another order, round-off only.
    assert abs(loads.sum() - weight) <= 1e-12 * weight
    # (Mc / 4 + Mb / 2 + Mw) g on each: 7900 + 1600 + 1900 kg = 11400 kg
    np.testing.assert_allclose(loads, 11_400.0 * 9.81, rtol=1e-15)
    np.testing.assert_array_equal(static_wheel_loads(VP), loads[None, :])


@pytest.mark.parametrize("impl", IMPLS)
@pytest.mark.parametrize("speed", [0.0, 100.0 / 3.6])
def test_rest_on_tangent_track_is_an_equilibrium(impl, speed):
    q, qd, _, wm, track, _ = _rest(2)
    wf = static_wheel_force(VP, 2)
    qdd = IMPLS[impl](VP, q, qd, wf, wm, track, np.full(2, speed))
    assert np.max(np.abs(qdd)) <= STATIC_RTOL * PARAMS.g, qdd
    # ... and it is the wheel loads that hold it: 1 % less load lets every wheelset sink
    qdd = IMPLS[impl](VP, q, qd, 0.99 * wf, wm, track, np.full(2, speed))
    ws_z = [D.wheelset_dof(a, D.WZ) for a in range(4)]
    np.testing.assert_allclose(
        qdd[:, ws_z], np.full((2, 4), -0.01 * static_wheel_loads(VP)[0, 0] / PARAMS.mw), rtol=1e-9
    )


# --------------------------------------------------------------------------------------------------
# Closed forms of single elements (tangent track, V = 0, the other bodies held at 0)


def _eval(q, qd=None, wf=None, track=None, speed=0.0, vp=VP, impl="numpy"):
    _q, _qd, _wf, wm, _track, _ = _rest(1)
    q = q[None, :] if q.ndim == 1 else q
    qd = _qd if qd is None else (qd[None, :] if qd.ndim == 1 else qd)
    wf = static_wheel_force(vp, 1) if wf is None else wf
    track = _track if track is None else track
    return IMPLS[impl](vp, q, qd, wf, wm, track, np.full(q.shape[0], speed))[0]


@pytest.mark.parametrize("impl", IMPLS)
def test_carbody_bounce_on_the_air_springs(impl):
    """qdd_cz = -4 Ksz dz / Mc (4 air springs; the other secondary elements do not act vertically)."""
    dz = 0.01
    q = np.zeros(D.N_DOF)
    q[D.CAR_Z] = dz
    qdd = _eval(q, impl=impl)
    # Closed forms of linear springs and dampers: exact up to round-off (1e-12).
    np.testing.assert_allclose(qdd[D.CAR_Z], -4 * PARAMS.ksz * dz / PARAMS.mc, rtol=1e-12)
    # the bogies feel the reaction: +2 Ksz dz / Mb each
    for j in range(2):
        np.testing.assert_allclose(qdd[D.bogie_dof(j, D.DZ)], 2 * PARAMS.ksz * dz / PARAMS.mb, rtol=1e-12)
    # a vertical damper: velocity dz/dt gives -4 Csz v / Mc
    qd = np.zeros(D.N_DOF)
    qd[D.CAR_Z] = 0.1
    qdd = _eval(np.zeros(D.N_DOF), qd=qd, impl=impl)
    np.testing.assert_allclose(qdd[D.CAR_Z], -4 * PARAMS.csz * 0.1 / PARAMS.mc, rtol=1e-12)


@pytest.mark.parametrize("impl", IMPLS)
def test_carbody_is_held_longitudinally(impl):
    """Constant speed: the carbody's x acceleration is zero whatever loads it (the traction and
    coupler forces that keep V hold it; docs/vehicle.md), while a bogie and the wheelsets respond
    to theirs: a longitudinal wheel force F on each wheelset at q = 0 gives x'' = F / Mw exactly."""
    q = np.zeros(D.N_DOF)
    q[D.bogie_dof(0, D.DX)] = 0.005  # the front bogie 5 mm ahead: the secondary pulls it back
    qdd = _eval(q, impl=impl)
    assert qdd[D.CAR_X] == 0.0
    assert qdd[D.bogie_dof(0, D.DX)] < -1.0  # m/s^2: Ksx-type restoring force on a 2.4 t frame
    case = list(_rest())
    case[2][0, :, 0] = 1.0e4  # N, forward on every wheelset
    qdd = IMPLS[impl](VP, *case)[0]
    assert qdd[D.CAR_X] == 0.0
    np.testing.assert_allclose(qdd[[D.wheelset_dof(a, D.WX) for a in range(4)]], 1.0e4 / PARAMS.mw, rtol=1e-12)


def test_carbody_roll_stiffness_includes_the_gravity_overturning_moment():
    """Roll phi of the carbody over the air springs (height hs, CG height hc):

    Mx = -(4 Ksz ls^2 + 4 Ksy (hc - hs)^2 - Mc g (hc - hs)) phi + O(phi^2)
    Fy = -4 Ksy (hc - hs) phi   (the air springs shear because they sit below the CG)
    """
    phi = 1e-6
    q = np.zeros(D.N_DOF)
    q[D.CAR_ROLL] = phi
    qdd = _eval(q)
    h = PARAMS.hc - PARAMS.hs
    k_roll = 4 * PARAMS.ksz * PARAMS.ls**2 + 4 * PARAMS.ksy * h**2 - PARAMS.mc * PARAMS.g * h
    # Closed form to first order in phi = 1e-6: the neglected O(phi^2) terms are ~1e-6 relative,
    # hence 1e-5 (measured 2.6e-12: the model's moment arms are linear too).
    np.testing.assert_allclose(qdd[D.CAR_ROLL], -k_roll * phi / PARAMS.icx, rtol=1e-5)
    np.testing.assert_allclose(qdd[D.CAR_Y], -4 * PARAMS.ksy * h * phi / PARAMS.mc, rtol=1e-5)
    # the gravity term matters (2.8 % of the roll stiffness here, far above the 1e-5 tolerance):
    # without it the test would fail
    assert PARAMS.mc * PARAMS.g * h / k_roll > 1e-5 * 100


def test_wheelset_primary_lateral_and_yaw_stiffness():
    """Bogie held: qdd_y = -2 Kpy y / Mw; qdd_yaw = -2 Kpx lp^2 psi / Iwz (V = 0: no gyroscopic term)."""
    for a in range(4):
        q = np.zeros(D.N_DOF)
        q[D.wheelset_dof(a, D.WY)] = 0.002
        qdd = _eval(q)
        np.testing.assert_allclose(
            # Closed forms: the lateral spring is exact (round-off); the yaw moment to first order
            # in psi = 1e-6 (1e-5, as for the roll above).
            qdd[D.wheelset_dof(a, D.WY)], -2 * PARAMS.kpy * 0.002 / PARAMS.mw, rtol=1e-12
        )
        q = np.zeros(D.N_DOF)
        q[D.wheelset_dof(a, D.WYAW)] = 1e-6
        qdd = _eval(q)
        expected = -2 * PARAMS.kpx * PARAMS.lp**2 * 1e-6 / PARAMS.iwz
        np.testing.assert_allclose(qdd[D.wheelset_dof(a, D.WYAW)], expected, rtol=1e-5)


def test_bump_stop_and_yaw_damper_laws():
    from taichi_wr.vehicle.reference import bump_stop_force, yaw_damper_force

    c, k0, k1, d1 = 0.03, 0.5e6, 5e6, 0.01
    dy = np.array([0.0, 0.02, 0.03, 0.035, 0.04, 0.05, -0.05])
    f = bump_stop_force(dy, c, k0, k1, d1)
    p = 0.005
    f_d1 = k0 * d1 + (k1 - k0) * d1 / 2
    expected = [
        0,
        0,
        0,
        -(k0 * p + (k1 - k0) * p * p / (2 * d1)),
        -f_d1,
        -(f_d1 + k1 * 0.01),
        f_d1 + k1 * 0.01,
    ]
    # Closed forms of the force laws: round-off only (1e-9 N floor for the zeros).
    np.testing.assert_allclose(f, expected, rtol=1e-14, atol=1e-9)
    # continuous slope at p = d1: k1
    eps = 1e-7
    slope = -(
        bump_stop_force(np.array([c + d1 + eps]), c, k0, k1, d1)
        - bump_stop_force(np.array([c + d1 - eps]), c, k0, k1, d1)
    ) / (2 * eps)
    np.testing.assert_allclose(
        slope, [k1], rtol=1e-5
    )  # central difference across the kink of F'': eps (k1 - k0) / (4 d1)
    v = np.array([0.0, 0.005, 0.01, 0.02, -0.02])
    f = yaw_damper_force(v, 2450e3, 24.5e3, 20e3)
    np.testing.assert_allclose(
        f, [0, -12.25e3, -24.5e3, -(24.5e3 + 20e3 * 0.01), 24.5e3 + 20e3 * 0.01], rtol=1e-14
    )


# --------------------------------------------------------------------------------------------------
# Curves: geometry of the track frames, gravity, centripetal acceleration


def _curve_track(kappa, phi=0.0, w=1, k=5):
    track = np.zeros((w, D.N_BODIES, k))
    track[:, :, D.TRACK_KAPPA] = kappa
    track[:, :, D.TRACK_PHI] = phi
    return track


@pytest.mark.parametrize("impl", IMPLS)
def test_cant_pushes_every_body_toward_the_low_rail(impl):
    """Canted tangent (phi_c < 0: right rail high, as in a left curve), V = 0, loads as on level track:
    qdd_y = -g sin(phi_c) > 0 (toward +y, the left/low rail) and qdd_z = g (1 - cos phi_c) for every body."""
    phi = -math.asin(0.12 / 1.5)
    qdd = _eval(np.zeros(D.N_DOF), track=_curve_track(0.0, phi), impl=impl)
    for body in range(D.N_BODIES):
        base = D.BODY_BASE[body]
        assert qdd[base + 1] > 0
        np.testing.assert_allclose(
            # Closed forms (gravity on the canted axes): round-off; g (1 - cos phi) is a difference
            # of nearly equal numbers (cancellation of ~1e-3), hence 1e-9.
            qdd[base + 1], -PARAMS.g * math.sin(phi), rtol=1e-12, err_msg=D.BODY_NAMES[body]
        )
        np.testing.assert_allclose(
            qdd[base + 2], PARAMS.g * (1 - math.cos(phi)), rtol=1e-9, err_msg=D.BODY_NAMES[body]
        )


def test_route_module_agrees_on_the_cant_sign():
    """taichi_wr.track.route gives phi_c < 0 on a left curve's arc: the sign this model's gravity uses."""
    from taichi_wr.track.route import Route, RouteConfig

    route = Route(RouteConfig(direction="left"))
    s_arc = 20.0 + 90.0 + 95.0
    assert route.curvature(s_arc) > 0
    assert route.cant_angle(s_arc) < 0


@pytest.mark.parametrize("impl", IMPLS)
def test_centripetal_acceleration_points_out_of_the_curve(impl):
    """Left curve (kappa > 0), no cant: going at V adds -V^2 kappa to every body's lateral acceleration."""
    kappa, speed = 1 / 400, 100 / 3.6
    track = _curve_track(kappa)
    q = np.zeros(D.N_DOF)
    slow = _eval(q, track=track, impl=impl)
    fast = _eval(q, track=track, speed=speed, impl=impl)
    for body in range(D.N_BODIES):
        base = D.BODY_BASE[body]
        # Closed form; the difference of two accelerations carries their round-off (1e-9).
        np.testing.assert_allclose(fast[base + 1] - slow[base + 1], -(speed**2) * kappa, rtol=1e-9)


def test_radial_wheelset_vs_a_bogie_aligned_one():
    """Constant curve, V = 0. A wheelset radial and centred in its own frame (q = 0) is yawed by
    d kappa and offset by kappa lw^2 / 2 (toward the centre) relative to its bogie frame (d = +-lw):
    the primary springs give qdd_y = -2 Kpy kappa lw^2 / 2 / Mw and qdd_yaw = -2 Kpx lp^2 d kappa / Iwz.
    A wheelset parallel to the bogie (yaw = -d kappa, y = -kappa lw^2 / 2) feels nothing.
    Both to second order: the chord is kappa^2 lw^3 / 6 = 1.6 um shorter than the arc, so the
    longitudinal axle-box springs carry 2 x 30 N, whose lateral component on the yawed wheelset
    (d kappa = 3 mrad) is 0.19 N: 7e-6 of the lateral spring force."""
    kappa = 1 / 400
    lw, lp = PARAMS.lw, PARAMS.lp
    track = _curve_track(kappa)
    qdd = _eval(np.zeros(D.N_DOF), track=track)
    q = np.zeros(D.N_DOF)
    for a in range(4):
        d = lw if a % 2 == 0 else -lw
        np.testing.assert_allclose(
            qdd[D.wheelset_dof(a, D.WY)], -PARAMS.kpy * kappa * lw**2 / PARAMS.mw, rtol=1e-5
        )
        np.testing.assert_allclose(
            qdd[D.wheelset_dof(a, D.WYAW)], -2 * PARAMS.kpx * lp**2 * d * kappa / PARAMS.iwz, rtol=1e-9
        )
        q[D.wheelset_dof(a, D.WYAW)] = -d * kappa
        q[D.wheelset_dof(a, D.WY)] = -kappa * lw**2 / 2
    qdd_parallel = _eval(q, track=track)
    for a in range(4):
        for k in (D.WY, D.WYAW):
            i = D.wheelset_dof(a, k)
            assert abs(qdd_parallel[i]) < 1e-5 * abs(qdd[i]), D.DOF_NAMES[i]


def test_carbody_chord_offset():
    """Constant curve, V = 0, no cant: the carbody is a chord between the bogie centres, so with the
    bogies at q = 0 its lateral springs are free when y_c = kappa lc^2 / 2 (toward the curve centre);
    at y_c = 0 the four air springs pull it inward: qdd_cy = 4 Ksy kappa lc^2 / 2 / Mc."""
    kappa = 1 / 2000  # 19 mm offset: inside the bump-stop clearance
    offset = kappa * PARAMS.lc**2 / 2
    track = _curve_track(kappa)
    qdd = _eval(np.zeros(D.N_DOF), track=track)
    np.testing.assert_allclose(qdd[D.CAR_Y], 4 * PARAMS.ksy * offset / PARAMS.mc, rtol=1e-9)
    q = np.zeros(D.N_DOF)
    q[D.CAR_Y] = offset
    qdd = _eval(q, track=track)
    # Closed form: the chord offset frees the air springs exactly (measured 0.0 against 0.42 m/s^2
    # at y_c = 0).
    assert abs(qdd[D.CAR_Y]) < 1e-9


def _quasi_static(kappa, phi, speed, vp=VP):
    """Steady curving with every body at rest in its frame: the carbody and bogie positions and the
    wheelsets' x (the wheel-rail x force is 0: free rolling) that make those accelerations zero, the
    wheelsets' other coordinates at 0, and the wheel-rail loads that then hold the wheelsets.
    Returns (q, wheel_force, wheel_moment, track)."""
    track = _curve_track(kappa, phi)
    # carbody x stays 0: with every x free the train has a free longitudinal mode (the net x force
    # vanishes by fore-aft symmetry; the test checks that it does)
    free = list(range(1, 18)) + [D.wheelset_dof(a, D.WX) for a in range(4)]

    def residual(x):
        q = np.zeros((1, D.N_DOF))
        q[0, free] = x
        zero = np.zeros((1, 4, 3))
        return vehicle_accelerations_numpy(vp, q, np.zeros_like(q), zero, zero, track, np.array([speed]))

    x = np.zeros(len(free))
    for _ in range(30):
        r = residual(x)[0, free]
        if np.max(np.abs(r)) < 1e-12:
            break
        jac = np.empty((len(free), len(free)))
        for i in range(len(free)):
            h = 1e-7
            xp, xm = x.copy(), x.copy()
            xp[i] += h
            xm[i] -= h
            jac[:, i] = (residual(xp)[0, free] - residual(xm)[0, free]) / (2 * h)
        x = x - np.linalg.solve(jac, r)
    r = residual(x)[0]
    # Convergence of the helper's Newton solve (residual accelerations, m/s^2): a solver tolerance,
    # not a physics bound.
    assert np.max(np.abs(r[free])) < 1e-9, r[free]
    assert abs(r[D.CAR_X]) < 1e-9, r[D.CAR_X]
    pr = vp[0]
    wf = np.zeros((1, 4, 3))
    wm = np.zeros((1, 4, 3))
    for a in range(4):
        base = D.wheelset_dof(a, 0)
        wf[0, a, 1:] = -pr[P.P_MW] * r[base + 1 : base + 3]
        wm[0, a, 0] = -pr[P.P_IWX] * r[base + D.WROLL]
        wm[0, a, 2] = -pr[P.P_IWZ] * r[base + D.WYAW]
    q = np.zeros((1, D.N_DOF))
    q[0, free] = x
    return q, wf, wm, track


@pytest.mark.parametrize("speed_kmh", [80.0, 100.0])
def test_quasi_static_curving_balance(speed_kmh):
    """R = 400 m left curve, 120 mm cant (phi_c = -asin(0.12 / 1.5)), every body at rest in its frame.

    The wheel-rail forces that make every acceleration zero sum to the vehicle's inertia and weight
    in the canted frames: sum Fy = M (V^2 kappa cos phi_c + g sin phi_c) (= M (V^2/R - g h/s0) to
    first order in phi_c: the unbalanced lateral acceleration),
    sum Fz = M (g cos phi_c - V^2 kappa sin phi_c).
    Exact up to second-order terms of the frame-to-frame transformation: the body frames differ in
    heading by up to kappa (lc + lw) = 25 mrad and the model keeps first order in that angle, so the
    internal forces (the 450 kN weight among them) cancel to ~ (25 mrad)^2 of themselves (bound
    ~ 280 N). Measured: 20 N (80 km/h) and 30 N (100 km/h); tolerance 1e-4 M g = 45 N. A missing
    cos(phi_c) alone would make an error of M V^2 kappa (1 - cos phi_c) = 280 N at 100 km/h.
    """
    kappa, phi, speed = 1 / 400, -math.asin(0.12 / 1.5), speed_kmh / 3.6
    q, wf, wm, track = _quasi_static(kappa, phi, speed)
    m = PARAMS.total_mass
    fy = m * (speed**2 * kappa * math.cos(phi) + PARAMS.g * math.sin(phi))
    fz = m * (PARAMS.g * math.cos(phi) - speed**2 * kappa * math.sin(phi))
    tol = 1e-4 * m * PARAMS.g
    assert abs(wf[0, :, 1].sum() - fy) < tol, (wf[0, :, 1].sum(), fy)
    assert abs(wf[0, :, 2].sum() - fz) < tol, (wf[0, :, 2].sum(), fz)
    assert np.all(wf[0, :, 1] > 0)  # every wheelset is pushed out of the curve: the rails push it in (+y)
    # unbalanced acceleration: 0.45 m/s^2 at 80 km/h, 1.14 at 100 km/h (physics_reference 4)
    assert abs(fy / m - {80.0: 0.45, 100.0: 1.14}[speed_kmh]) < 0.01
    # the same loads hold the Taichi twin at rest
    qdd = vehicle_accelerations_taichi(VP, q, np.zeros_like(q), wf, wm, track, np.array([speed]))
    assert np.max(np.abs(qdd)) < 1e-8


def test_no_lateral_wheel_force_at_the_equilibrium_speed():
    """At V_eq = sqrt(g R tan|phi_c|) the lateral wheel-rail forces vanish (to the frame headings)."""
    kappa, phi = 1 / 400, -math.asin(0.12 / 1.5)
    speed = math.sqrt(PARAMS.g * math.tan(-phi) / kappa)
    _, wf, _, _ = _quasi_static(kappa, phi, speed)
    m = PARAMS.total_mass
    assert abs(wf[0, :, 1].sum()) < 1e-4 * m * PARAMS.g  # second-order frame terms (see above)
    # with the wrong cant sign the cant would add to the centripetal demand instead
    _, wf_bad, _, _ = _quasi_static(kappa, -phi, speed)
    assert wf_bad[0, :, 1].sum() > 1.9 * m * PARAMS.g * abs(math.sin(phi))


# --------------------------------------------------------------------------------------------------
# Symmetry


def _mirror(q, qd, wf, wm, track):
    """Reflection y -> -y: y, roll, yaw change sign (x, z, pitch do not); so do Fy, Mx, Mz and the
    curvature, cant and their rates."""
    flip = np.ones(D.N_DOF)
    for body in range(D.N_BODIES):
        base = D.BODY_BASE[body]
        flip[base + 1] = -1
        if body < D.BODY_WHEELSET0:
            flip[[base + D.DROLL, base + D.DYAW]] = -1
        else:
            flip[[base + D.WROLL, base + D.WYAW]] = -1
    f3 = np.array([1.0, -1.0, 1.0])
    m3 = np.array([-1.0, 1.0, -1.0])
    return q * flip, qd * flip, wf * f3, wm * m3, -track, flip


@pytest.mark.parametrize("impl", IMPLS)
def test_mirror_symmetry(impl):
    rng = np.random.default_rng(11)
    q, qd, wf, wm, track, speed = _random_case(rng)
    ref = IMPLS[impl](VP, q, qd, wf, wm, track, speed)
    mq, mqd, mwf, mwm, mtrack, flip = _mirror(q, qd, wf, wm, track)
    got = IMPLS[impl](VP, mq, mqd, mwf, mwm, mtrack, speed)
    _assert_close_columns(got, ref * flip, MIRROR_RTOL)
    assert not np.allclose(got, ref, rtol=1e-3)  # the mirror is not the identity here


def test_left_and_right_curves_are_mirror_images():
    kappa, phi, speed = 1 / 400, -math.asin(0.12 / 1.5), 100 / 3.6
    q, qd, wf, wm, _, _ = _rest(1)
    wf = static_wheel_force(VP, 1)
    left = vehicle_accelerations_numpy(VP, q, qd, wf, wm, _curve_track(kappa, phi), np.array([speed]))
    right = vehicle_accelerations_numpy(VP, q, qd, wf, wm, _curve_track(-kappa, -phi), np.array([speed]))
    flip = _mirror(q, qd, wf, wm, _curve_track(0.0))[-1]
    np.testing.assert_allclose(right, left * flip, rtol=MIRROR_RTOL, atol=MIRROR_RTOL * np.abs(left).max())
    assert left[0, D.wheelset_dof(0, D.WY)] < 0  # 1.14 m/s^2 unbalanced: pushed out of a left curve


# --------------------------------------------------------------------------------------------------
# Gyroscopic moments: the wheelset's Euler equations against dH/dt by finite differences


def _rot(axis, angle):
    c, s = math.cos(angle), math.sin(angle)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_gyroscopic_moments_match_the_rate_of_angular_momentum():
    """A wheelset spinning at Omega = V / r0 on a canted left curve, with roll and yaw rates relative
    to its frame. Orientation R(t) = Rz(V kappa t) Rx(phi_c) Rz(psi' t) Rx(theta' t) Ry(Omega t);
    angular velocity by composition; H = R diag(0, Iwy, 0) R^T omega; the moment the spin inertia
    needs is dH/dt (central differences), on the track axes at t = 0. The model's spin part of the
    roll and yaw equations (the change of qdd when Iwy goes from 0 to 160, times Iwx / Iwz) must be
    minus that moment. (Iwy also carries the frame's small pitch rate V kappa sin phi: 1e-6 relative.)"""
    kappa, phi, speed = 1 / 400, -math.asin(0.12 / 1.5), 100 / 3.6
    roll_rate, yaw_rate = 0.3, -0.2
    omega_spin = speed / PARAMS.r0
    iwy = PARAMS.iwy

    def angular_momentum(t):
        rf = _rot("z", speed * kappa * t) @ _rot("x", phi)
        r1 = rf @ _rot("z", yaw_rate * t)
        r2 = r1 @ _rot("x", roll_rate * t)
        rw = r2 @ _rot("y", omega_spin * t)
        omega = (
            speed * kappa * np.array([0, 0, 1.0])
            + rf @ [0, 0, yaw_rate]
            + r1 @ [roll_rate, 0, 0]
            + r2 @ [0, omega_spin, 0]
        )
        inertia = rw @ np.diag([0.0, iwy, 0.0]) @ rw.T
        return inertia @ omega

    h = 1e-5
    dhdt = (angular_momentum(h) - angular_momentum(-h)) / (2 * h)
    needed = _rot("x", phi).T @ dhdt  # track axes at t = 0

    q, qd, wf, wm, _, _ = _rest(1)
    qd[0, D.wheelset_dof(0, D.WROLL)] = roll_rate
    qd[0, D.wheelset_dof(0, D.WYAW)] = yaw_rate
    track = _curve_track(kappa, phi)
    vp0 = pack_vehicle([VehicleParameters(iwy=1e-300)])  # iwy must be > 0; 1e-300 is none
    with_spin = vehicle_accelerations_numpy(VP, q, qd, wf, wm, track, np.array([speed]))[0]
    no_spin = vehicle_accelerations_numpy(vp0, q, qd, wf, wm, track, np.array([speed]))[0]
    gyro_x = (with_spin - no_spin)[D.wheelset_dof(0, D.WROLL)] * PARAMS.iwx
    gyro_z = (with_spin - no_spin)[D.wheelset_dof(0, D.WYAW)] * PARAMS.iwz
    # Against the rate of angular momentum by a central difference over h = 1e-5 s: its O(h^2) error
    # and round-off; 1e-4 is judged. The closed form below: round-off (1e-9).
    np.testing.assert_allclose([gyro_x, gyro_z], [-needed[0], -needed[2]], rtol=1e-4)
    # signs in words: turning left at V kappa (no relative rates), the spin (angular momentum along
    # +y) needs a moment about -x; unbalanced, the wheelset rolls left end up (+x)
    qd[:] = 0.0
    with_spin = vehicle_accelerations_numpy(VP, q, qd, wf, wm, track, np.array([speed]))[0]
    no_spin = vehicle_accelerations_numpy(vp0, q, qd, wf, wm, track, np.array([speed]))[0]
    gyro_x = (with_spin - no_spin)[D.wheelset_dof(0, D.WROLL)] * PARAMS.iwx
    np.testing.assert_allclose(gyro_x, iwy * omega_spin * speed * kappa * math.cos(phi), rtol=1e-9)
    assert gyro_x > 0


# --------------------------------------------------------------------------------------------------
# Parameters and inputs


def test_parameter_validation_names_the_field():
    with pytest.raises(ConfigError, match=r"vehicle\.mc"):
        VehicleParameters(mc=0.0)
    with pytest.raises(ConfigError, match=r"vehicle\.kpy"):
        VehicleParameters(kpy=-1.0)
    with pytest.raises(ConfigError, match=r"vehicle\.hs"):
        VehicleParameters(hs=float("nan"))
    with pytest.raises(ConfigError, match=r"vehicle\.lc"):
        VehicleParameters(lc=1.0)
    with pytest.raises(ConfigError, match=r"vehicle\.ksz"):
        VehicleParameters(ksz=True)


def test_pack_layout():
    vp = pack_vehicle([PARAMS, VehicleParameters(mc=40_000.0)])
    assert vp.shape == (2, P.N_VEHICLE_PARAMS) and vp.dtype == np.float64
    assert len(P.PACKED_FIELDS) + 2 == P.N_VEHICLE_PARAMS
    for i, name in enumerate(P.PACKED_FIELDS):
        assert vp[0, i] == getattr(PARAMS, name), name
    assert vp[1, P.P_MC] == 40_000.0
    # The same products: round-off only.
    assert vp[0, P.P_PRELOAD_S] * 4 == pytest.approx(PARAMS.mc * PARAMS.g, rel=1e-15)
    assert vp[0, P.P_PRELOAD_P] * 8 == pytest.approx((PARAMS.mc + 2 * PARAMS.mb) * PARAMS.g, rel=1e-15)
    assert vp[0, P.P_CPZ] == 196e3 and vp[0, P.P_CSX] == 2450e3 and vp[0, P.P_LH] == 2.7


def test_input_shapes_are_checked():
    q, qd, wf, wm, track, speed = _rest(2)
    with pytest.raises(ConfigError, match="vp"):
        vehicle_accelerations_numpy(pack_vehicle([PARAMS] * 3), q, qd, wf, wm, track, speed)
    with pytest.raises(ConfigError, match="track"):
        vehicle_accelerations_numpy(VP, q, qd, wf, wm, track[:, :, :3], speed)
    with pytest.raises(ConfigError, match="wheel_force"):
        vehicle_accelerations_numpy(VP, q, qd, wf[:, :3], wm, track, speed)
    bad = q.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ConfigError, match="q"):
        vehicle_accelerations_numpy(VP, bad, qd, wf, wm, track, speed)


def test_dof_layout():
    assert D.N_DOF == 38 == len(D.DOF_NAMES)
    assert D.DOF_NAMES[D.CAR_YAW] == "carbody_yaw"
    assert D.DOF_NAMES[D.bogie_dof(1, D.DPITCH)] == "bogie1_pitch" and D.bogie_dof(1, D.DPITCH) == 16
    assert D.DOF_NAMES[D.wheelset_dof(3, D.WYAW)] == "wheelset3_yaw" and D.wheelset_dof(3, D.WYAW) == 37
    assert D.body_station_offsets(8.75, 1.25) == (0.0, 8.75, -8.75, 10.0, 7.5, -7.5, -10.0)


def test_importing_the_vehicle_package_does_not_import_taichi():
    code = (
        "import sys, taichi_wr.vehicle, taichi_wr.vehicle.reference, taichi_wr.vehicle.params; "
        "assert 'taichi' not in sys.modules, sorted(m for m in sys.modules if m.startswith('taichi'))"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# --------------------------------------------------------------------------------------------------
# The ti.func inside another kernel, on Taichi fields (the fused time loop's use)


def test_ti_func_on_fields_matches_and_is_deterministic():
    import taichi as ti

    from taichi_wr.vehicle import _kernels

    rng = np.random.default_rng(5)
    w = 6
    q, qd, wf, wm, track, speed = _random_case(rng, w=w, k=4)
    vp = pack_vehicle(_random_params(rng, 2)[:1])

    def field(a):
        f = ti.field(ti.f64, shape=a.shape)
        f.from_numpy(np.ascontiguousarray(a))
        return f

    fvp, fq, fqd, fwf, fwm, ftr, fsp = (field(a) for a in (vp, q, qd, wf, wm, track, speed))
    fqdd = ti.field(ti.f64, shape=(w, D.N_DOF))

    @ti.kernel
    def step():
        for i in range(fq.shape[0]):
            _kernels.vehicle_accelerations_ti(fvp, fq, fqd, fwf, fwm, ftr, fsp[i], i, fqdd)

    step()
    first = fqdd.to_numpy()
    step()
    np.testing.assert_array_equal(fqdd.to_numpy(), first)  # serial per world: bit-identical reruns
    _assert_close_columns(first, vehicle_accelerations_numpy(vp, q, qd, wf, wm, track, speed), TWIN_RTOL)

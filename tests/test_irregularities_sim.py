"""Track irregularities in the time loop (taichi_wr.sim: irregularity_at in sim/_step.py): the rails
under each wheelset against the NumPy sampling (Irregularity.sample / sample_ds), the right-hand
side with an irregularity against a NumPy composition, and the response of free conical wheelsets
to a sinusoidal alignment and vertical profile against the linear kinematic model
(docs/irregularities.md, "In the time loop").

Conventions: docs/conventions.md (y left, z up); rail table columns [left dy, left dz, right dy,
right dz] (track.irregularities.RAIL_COLUMNS).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import sim_cases as sc
from taichi_wr.forces import forces_at_pose
from taichi_wr.sim import layout as L
from taichi_wr.sim.simulate import Simulation, SimulationOptions
from taichi_wr.track.irregularities import Irregularity, IrregularityConfig, build_irregularity
from taichi_wr.track.route import Route, RouteConfig
from taichi_wr.types import RAIL_DY, RAIL_DZ, RAIL_VY, RAIL_VZ, Status
from taichi_wr.vehicle import VehicleParameters, body_station_offsets, vehicle_accelerations_numpy
from taichi_wr.vehicle import dofs as D
from taichi_wr.vehicle import params as VP

V100 = 100.0 / 3.6
#: Taichi vs NumPy: the same f64 formulas (test_sim.RHS_RTOL and its reasoning).
RHS_RTOL = 1e-10


def _wheelset_stations(sim, s_carbody):
    vp = sim.vp[0]
    return s_carbody + np.array(body_station_offsets(float(vp[VP.P_LC]), float(vp[VP.P_LW])))[3:7]


@pytest.fixture(scope="module")
def irr_sim():
    """Two worlds (multi- and single-point) on the default route, the hollow-worn LMA, each with its
    own German high-interference table at 3 x its amplitude (per_world: seeds 5 and 6), so that the
    rails under the wheelsets are displaced by several mm."""
    irr = build_irregularity(IrregularityConfig(source="german-high", seed=5, per_world=True, scale=3.0),
                             length_m=320.0, n_worlds=2)
    return Simulation(sc.hollow_lma(), VehicleParameters(), Route(RouteConfig()), speeds=[V100, 17.0], distance=1.0,
                      options=SimulationOptions(single_point=(False, True)), n_worlds=2, irregularity=irr)


def _state_at(sim, stations):
    q, qd = sim.initial_state()
    sim.reset(q, qd)
    world = sim.world.to_numpy()
    world[:, L.WORLD_DISTANCE] = stations
    sim.world.from_numpy(world)
    return q, qd


def test_rails_under_each_wheelset_are_the_numpy_sampling(irr_sim):
    """The rail state the contact call takes (work.rail_contact, (4W, 2, 6)) is the rigid rail (0)
    plus Irregularity.sample at each wheelset's station and V * sample_ds as the rates, per world
    table; roll and roll rate stay 0. One station beyond the table's end: values held, rates 0."""
    sim = irr_sim
    irr = sim.irregularity
    for stations in (np.array([57.3, 131.05]), np.array([24.0, irr.s_end + 3.0])):
        _state_at(sim, stations)
        sim.accelerations()
        rails = sim._work_arrays["rail_contact"].to_numpy()
        for w in range(2):
            s_ws = _wheelset_stations(sim, stations[w])
            disp = irr.sample(s_ws, w)  # (4, 4)
            rate = sim.speeds[w] * irr.sample_ds(s_ws, w)
            for a in range(4):
                got = rails[4 * w + a]
                for k in range(2):
                    np.testing.assert_allclose(got[k, [RAIL_DY, RAIL_DZ]], disp[a, 2 * k:2 * k + 2], rtol=0, atol=1e-15)
                    np.testing.assert_allclose(got[k, [RAIL_VY, RAIL_VZ]], rate[a, 2 * k:2 * k + 2], rtol=0, atol=1e-14)
                assert np.all(got[:, [2, 5]] == 0.0)
    # the two worlds have their own tables (seeds 5, 6), and they are not zero
    assert irr.seeds == (5, 6)
    assert np.abs(rails[:4, :, RAIL_DY] - irr.sample(_wheelset_stations(sim, 24.0), 1)[:, [0, 2]]).max() > 1e-4


def test_accelerations_with_an_irregularity_match_a_numpy_composition(irr_sim):
    """kernel_accelerations with the irregularity (the wheelsets moved with their rails, so every
    wheel is in contact) against forces_at_pose(backend='numpy') given the
    sampled rails (displacements and rates V d/ds) and the yaw relative to the rails' direction
    (psi - mean lateral slope), + vehicle_accelerations_numpy; multi- and single-point worlds."""
    sim = irr_sim
    irr = sim.irregularity
    stations = np.array([63.1, 201.7])  # transition and arc
    q, qd = _state_at(sim, stations)
    qd = qd + np.random.default_rng(3).normal(size=qd.shape) * 0.01
    for w in range(2):  # each wheelset moved with the rails under it (mean shift, height, cross-level roll)
        d = irr.sample(_wheelset_stations(sim, stations[w]), w)
        for a in range(4):
            q[w, D.wheelset_dof(a, D.WY)] += 0.5 * (d[a, 0] + d[a, 2])
            q[w, D.wheelset_dof(a, D.WZ)] += 0.5 * (d[a, 1] + d[a, 3])
            q[w, D.wheelset_dof(a, D.WROLL)] += (d[a, 1] - d[a, 3]) / 1.5
    sim.reset(q, qd)
    world = sim.world.to_numpy()
    world[:, L.WORLD_DISTANCE] = stations
    sim.world.from_numpy(world)
    qdd_ti = sim.accelerations()
    vp = sim.vp[0]
    route = sim.route
    for w in range(2):
        s_b = stations[w] + np.array(body_station_offsets(float(vp[VP.P_LC]), float(vp[VP.P_LW])))
        track = np.stack([route.curvature(s_b), route.cant_angle(s_b), route.dcant_ds(s_b), route.dcurvature_ds(s_b)], -1)
        speed = sim.speeds[w]
        s_ws = s_b[3:7]
        disp, slope = irr.sample(s_ws, w), irr.sample_ds(s_ws, w)
        rails = np.zeros((4, 2, 6))
        rails[:, :, RAIL_DY] = disp[:, [0, 2]]
        rails[:, :, RAIL_DZ] = disp[:, [1, 3]]
        rails[:, :, RAIL_VY] = speed * slope[:, [0, 2]]
        rails[:, :, RAIL_VZ] = speed * slope[:, [1, 3]]
        pose = np.zeros((4, 4))
        motion = np.zeros((4, 8))
        for a in range(4):
            i = D.wheelset_dof(a, 0)
            pose[a] = q[w, i + 1:i + 5]
            pose[a, 3] -= 0.5 * (slope[a, 0] + slope[a, 2])
            body = D.BODY_WHEELSET0 + a
            motion[a] = [speed, qd[w, i + 1], qd[w, i + 2], qd[w, i + 3], qd[w, i + 4], speed / sim.spin_radius,
                         track[body, D.TRACK_KAPPA], speed * track[body, D.TRACK_DPHI_DS]]
        res = forces_at_pose(sim.model, pose, motion, rails, params=sim.contact, normal_law=sim.options.normal_law,
                             single_point=bool(w == 1), eps_s=0.05, backend="numpy")
        qdd_np = vehicle_accelerations_numpy(sim.vp, q[w][None], qd[w][None], res.wheelset[None, :, :3],
                                             res.wheelset[None, :, 3:], track[None], np.array([speed]))[0]
        assert int(res.n_contacts.sum()) >= 8
        scale = np.abs(qdd_np).max()
        np.testing.assert_allclose(qdd_ti[w], qdd_np, rtol=RHS_RTOL, atol=RHS_RTOL * scale, err_msg=f"world {w}")
    assert np.abs(disp).max() > 1e-3  # mm-sized rail displacements really entered


# ------------------------------------------------------------------------------------------------
# Response to a sinusoidal alignment and vertical profile: the linear kinematic model

ALIGN_AMPLITUDE = 1.0e-3  # m
ALIGN_WAVELENGTH = 8.0  # m: half the Klingel wavelength (16 m): the response is in anti-phase
VERT_AMPLITUDE = 0.5e-3  # m
VERT_WAVELENGTH = 40.0  # m: 0.25 Hz at 10 m/s, far below the vertical modes: the wheelsets follow
SETTLE_M = 5.0  # m of each wheelset's travel left out of the fits: the start transient (the wheelsets
#               start centred on perfect-track equilibrium while their rails are displaced; measured:
#               0.37 mm at the start, < 0.02 mm after 5 m)


def sinusoid_irregularity(length: float, ds: float = 0.05) -> Irregularity:
    """Both rails shifted laterally by a(s) = A sin(2 pi s / L_a) and vertically by
    v(s) = B sin(2 pi s / L_v), with their exact s-derivatives."""
    s = np.arange(0.0, length + ds, ds)
    wa, wv = 2 * math.pi / ALIGN_WAVELENGTH, 2 * math.pi / VERT_WAVELENGTH
    a, da = ALIGN_AMPLITUDE * np.sin(wa * s), ALIGN_AMPLITUDE * wa * np.cos(wa * s)
    v, dv = VERT_AMPLITUDE * np.sin(wv * s), VERT_AMPLITUDE * wv * np.cos(wv * s)
    table = np.stack([a, v, a, v], axis=-1)[None]
    slope = np.stack([da, dv, da, dv], axis=-1)[None]
    return Irregularity(0.0, ds, table, slope, source="sinusoid")


def test_sinusoidal_alignment_gives_the_linear_kinematic_response():
    """Free conical wheelsets (cone lambda = 0.05 on knife-edge rails, the Klingel test's set-up:
    primary kpx = kpy = 1 kN/m, Kalker x 5, V = 10 m/s) on tangent track whose rails follow
    a(s) = 1 mm sin(2 pi s / 8 m) laterally and v(s) = 0.5 mm sin(2 pi s / 40 m) vertically.

    Linear model (pure rolling, the derivation of test_sim's Klingel test with the rails at a):
    the roll phi = lambda (y - a) / (b0 - lambda r0) and Delta-r = 2 lambda (y - a) / (1 - eps),
    eps = lambda r0 / b0; no lateral slip of the contact points, y' + r0 phi' = psi, and the yaw
    psi' = -Delta-r / (2 r0 b0) give y'' + k^2 y = k^2 a + eps a'' with k^2 = lambda / (r0 b0). For
    a = A sin(Omega s) the forced response is y = A (k^2 - eps Omega^2) / (k^2 - Omega^2) sin(Omega s)
    (-0.295 A here: anti-phase), on top of the free Klingel oscillation at k that the start
    excites. Vertically the wheelsets ride on the rails: dz - dz_static = v(s).

    Measured: least squares of each wheelset's y(s) on sin/cos at Omega and at k plus a constant
    (s the wheelset's own station), and of dz(s) on sin/cos at 2 pi / 40 m plus a constant, after
    the first 5 m (SETTLE_M). Measured gains -0.2981..-0.2987 against -0.2975 (0.4 %), phase
    (cos/sin) 1.1-1.6 %.
    Tolerance 2 % of the forced amplitude: creep and inertia terms (~1e-3, as in the Klingel test)
    and the linear interpolation of the table (1 - cos(pi / 160) ~ 2e-4). A wheelset that followed
    the rails (gain 1) or ignored them (gain 0), as a wrong sign or a missing rate would give, is far
    outside."""
    lam = 0.05  # test_sim.KLINGEL_CONICITY
    speed, distance, start = 10.0, 40.0, 20.0
    irr = sinusoid_irregularity(start + distance + 20.0)
    sim = Simulation(sc.cone(lam), sc.free_wheelset_vehicle(), sc.tangent_route(), speeds=speed, distance=distance,
                     start=start, contact=sc.contact(kalker_factor=5.0),
                     options=SimulationOptions(steps_per_launch=5000, log_every=10), irregularity=irr)
    q0, _ = sim.initial_state()
    res = sim.run()
    assert res.status[0] == int(Status.OK), res.events()
    log = res.log[0][np.isfinite(res.log[0, :, 0])]
    r0, b0 = sim.spin_radius, sc.cone_contact_half_distance(lam)
    k = math.sqrt(lam / (r0 * b0))
    om = 2 * math.pi / ALIGN_WAVELENGTH
    eps = lam * r0 / b0
    gain = (k * k - eps * om * om) / (k * k - om * om)
    om_v = 2 * math.pi / VERT_WAVELENGTH
    s_ws = _wheelset_stations(sim, log[:, L.LOG_DISTANCE][:, None])  # (rows, 4)
    found, found_v = [], []
    for a in range(4):
        keep = s_ws[:, a] >= s_ws[0, a] + SETTLE_M
        s = s_ws[keep, a]
        y = log[keep, L.wheelset_column(a, D.WY)]
        basis = np.stack([np.sin(om * s), np.cos(om * s), np.sin(k * s), np.cos(k * s), np.ones_like(s)], -1)
        c, *_ = np.linalg.lstsq(basis, y, rcond=None)
        resid = y - basis @ c
        found.append(c[0] / ALIGN_AMPLITUDE)
        assert abs(c[0] - gain * ALIGN_AMPLITUDE) < 0.02 * abs(gain) * ALIGN_AMPLITUDE, (a, c[0] / ALIGN_AMPLITUDE, gain)
        assert abs(c[1]) < 0.02 * abs(gain) * ALIGN_AMPLITUDE, (a, c[1])  # no phase lag
        # nothing else in y: what is left is the slow change of the free oscillation's amplitude
        # (a free wheelset's kinematic mode is marginally stable): measured <= 6 %
        assert np.abs(resid).max() < 0.1 * abs(gain) * ALIGN_AMPLITUDE
        z = log[keep, L.wheelset_column(a, D.WZ)] - q0[0, D.wheelset_dof(a, D.WZ)]
        basis = np.stack([np.sin(om_v * s), np.cos(om_v * s), np.ones_like(s)], -1)
        c, *_ = np.linalg.lstsq(basis, z, rcond=None)
        found_v.append(c[0] / VERT_AMPLITUDE)
        assert c[0] == pytest.approx(VERT_AMPLITUDE, rel=0.02), (a, c)
        assert abs(c[1]) < 0.02 * VERT_AMPLITUDE
    print(f"alignment gain: linear model {gain:.4f}, wheelsets {np.round(found, 4)}; vertical gain {np.round(found_v, 4)}")

"""The fused time loop (taichi_wr.sim): right-hand side against a NumPy composition, launches and
batches bitwise, statics, kinematics (Klingel, pure-rolling curving), the quasi-static curving
balance, step halving, the scene runs through the CLI, derailment and determinism.

Conventions: docs/conventions.md (x forward, y left, z up; a left curve has kappa = +1/R and cant
angle phi_c < 0; LOGW_Y is the lateral force ON THE WHEEL in track axes, + left). Physics
references: /work/shared/spec/physics_reference.md 3.4 (Zhai), 4 (curves), 7.3 (exact checks).
Zhai's order and stability limits are tested in tests/test_integrators.py (not repeated here).

Cost: one compile of kernel_simulate per process (offline cache: a load), then every test runs a
few thousand to some ten thousand steps of one to four worlds (about 15-75 us per world-step on a
CPU core).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import sim_cases as sc
from taichi_wr.forces import forces_at_pose
from taichi_wr.geometry import solve_static
from taichi_wr.sim import layout as L
from taichi_wr.sim.simulate import Simulation, SimulationOptions
from taichi_wr.track.route import Route, RouteConfig
from taichi_wr.types import MAX_CONTACTS, Status
from taichi_wr.vehicle import VehicleParameters, body_station_offsets, static_wheel_loads, vehicle_accelerations_numpy
from taichi_wr.vehicle import dofs as D

ROOT = Path(__file__).resolve().parent.parent
V100 = 100.0 / 3.6  # m/s

#: Taichi vs NumPy right-hand side: the same f64 formulas on both sides; the contact search picks
#: the same wheel points (the same comparisons), so only the evaluation order of sums and libm
#: sin/cos/pow differ: a few ulps of the largest term of each sum (~1e-15 relative), amplified by
#: cancellation in the accelerations (forces of ~1e5 N summing to ~1e2 N): 1e-10 relative (the
#: issue's bound) leaves room for that and still catches any wrong term (>= 1e-6 relative).
RHS_RTOL = 1e-10


def _options(**kw) -> SimulationOptions:
    kw.setdefault("steps_per_launch", 2000)
    kw.setdefault("log_every", 10)
    return SimulationOptions(**kw)


def _wheel_sum(log: np.ndarray, j: int) -> np.ndarray:
    """Sum over the 8 wheels of LOGW_* quantity j, per log row."""
    return sum(log[:, L.wheel_column(a, k, j)] for a in range(4) for k in range(2))


# ------------------------------------------------------------------------------------------------
# Right-hand side: Simulation.accelerations() (kernel_accelerations) against a NumPy composition


def _random_state(sim: Simulation, rng, w: int, flange: bool):
    """(q, qd) of world w: wheelsets on their rails at random y / yaw (free-roll static solve,
    0.03-0.12 mm deeper than touching), bodies and rates at random small values."""
    q = rng.normal(size=D.N_DOF) * 0.002
    for base in (0, D.BOGIE_BASE[0], D.BOGIE_BASE[1]):
        q[base + 3:base + 6] = rng.normal(size=3) * 1e-3
    qd = rng.normal(size=D.N_DOF) * 0.02
    y = rng.uniform(-0.005, 0.005, 4)
    if flange:
        y[0] = 0.001  # two-point tread contact on the left wheel of the hollow-worn LMA
        y[1] = -0.0085  # the right wheel near its flange
    yaw = rng.uniform(-0.003, 0.003, 4)
    static = solve_static(sim.model, y, yaw)
    for a in range(4):
        i = D.wheelset_dof(a, 0)
        q[i + D.WY] = y[a]
        q[i + D.WZ] = static.dz[a] - rng.uniform(3e-5, 1.2e-4)
        q[i + D.WROLL] = static.roll[a] + rng.normal() * 2e-5
        q[i + D.WYAW] = yaw[a]
        qd[i + D.WROLL] = rng.normal() * 0.005
    return q, qd


def _numpy_rhs(sim: Simulation, q, qd, s: float, speed: float, single_point: bool):
    """The right-hand side composed from the NumPy references: route at the body stations, forces
    at each wheelset's pose (backend='numpy') with the time loop's motion, vehicle equations."""
    vp = sim.vp[0]
    from taichi_wr.vehicle import params as VP  # noqa: PLC0415

    stations = s + np.array(body_station_offsets(float(vp[VP.P_LC]), float(vp[VP.P_LW])))
    route = sim.route
    track = np.stack([route.curvature(stations), route.cant_angle(stations), route.dcant_ds(stations),
                      route.dcurvature_ds(stations)], axis=-1)  # (7, 4): the route_table columns
    pose = np.zeros((4, 4))
    motion = np.zeros((4, 8))
    for a in range(4):
        i = D.wheelset_dof(a, 0)
        pose[a] = q[i + 1:i + 5]  # y, dz, roll, yaw
        body = D.BODY_WHEELSET0 + a
        motion[a] = [speed, qd[i + 1], qd[i + 2], qd[i + 3], qd[i + 4], speed / sim.spin_radius,
                     track[body, D.TRACK_KAPPA], speed * track[body, D.TRACK_DPHI_DS]]
    res = forces_at_pose(sim.model, pose, motion, params=sim.contact, normal_law=sim.options.normal_law,
                         single_point=single_point, eps_s=0.05, backend="numpy")
    qdd = vehicle_accelerations_numpy(sim.vp, q[None], qd[None], res.wheelset[None, :, :3], res.wheelset[None, :, 3:],
                                      track[None], np.array([speed]))
    return qdd[0], res


@pytest.fixture(scope="module")
def rhs_sim():
    """Four worlds on the default route (tangent 20 m, transition 90 m, arc 190 m), the scenes'
    hollow-worn LMA; the last world single-point."""
    return Simulation(sc.hollow_lma(), VehicleParameters(), Route(RouteConfig()), speeds=[V100, 20.0, 12.0, V100], distance=1.0,
                      options=_options(single_point=(False, False, False, True)), n_worlds=4)


def test_accelerations_match_a_numpy_composition(rhs_sim):
    """kernel_accelerations (route_sample at the body stations, wheelset_forces at each pose,
    vehicle_accelerations_ti) against Route + forces_at_pose(backend='numpy') +
    vehicle_accelerations_numpy, on random small states: tangent, transition (cant ramp and
    clothoid: every track column non-zero), arc, and the arc entry with the single-point method."""
    sim = rhs_sim
    rng = np.random.default_rng(7)
    stations = np.array([9.3, 63.1, 201.7, 115.3])  # carbody stations; no body on a segment boundary
    single = (False, False, False, True)
    flange = (False, True, False, True)
    states = [_random_state(sim, rng, w, flange[w]) for w in range(4)]
    q = np.stack([s[0] for s in states])
    qd = np.stack([s[1] for s in states])
    sim.reset(q, qd)
    world = sim.world.to_numpy()
    world[:, L.WORLD_DISTANCE] = stations
    sim.world.from_numpy(world)
    qdd_ti = sim.accelerations()
    contacts = 0
    worst = 0.0
    for w in range(4):
        qdd_np, res = _numpy_rhs(sim, q[w], qd[w], stations[w], sim.speeds[w], single[w])
        contacts += int(res.n_contacts.sum())
        if flange[w] and not single[w]:
            assert res.n_contacts[0, 0] == 2, "the hollow-worn case should have two contacts on the left wheel"
        # Each DOF to 1e-10 of its own value, with a floor of 1e-10 of the largest acceleration of
        # the world (DOFs whose loads cancel to ~0 carry the rounding of the large terms).
        scale = np.abs(qdd_np).max()
        worst = max(worst, float((np.abs(qdd_ti[w] - qdd_np) / (np.abs(qdd_np) + scale)).max()))
        np.testing.assert_allclose(qdd_ti[w], qdd_np, rtol=RHS_RTOL, atol=RHS_RTOL * scale, err_msg=f"world {w}")
        assert np.all(np.isfinite(qdd_np)) and scale > 1.0
    assert contacts >= 4 * 8  # every wheel in contact
    print(f"RHS: largest |Taichi - NumPy| / (|NumPy| + max|NumPy|) = {worst:.2e}")


# ------------------------------------------------------------------------------------------------
# Launch structure: fused steps, batches, determinism


@pytest.fixture(scope="module")
def moving_state(rhs_sim):
    """A perturbed start in the transition for rhs_sim (every DOF moving, flange contact on one)."""
    rng = np.random.default_rng(11)
    q, qd = rhs_sim.initial_state()
    for w in range(rhs_sim.n_worlds):
        q[w, D.wheelset_dof(0, D.WY)] += 0.004 * (w + 1) / 4
        qd[w] += rng.normal(size=D.N_DOF) * 0.01
    return q, qd


def _set_station(sim, s):
    world = sim.world.to_numpy()
    world[:, L.WORLD_DISTANCE] = s
    world[:, L.WORLD_END] = s + sim.distance
    sim.world.from_numpy(world)


def test_fused_steps_equal_single_step_launches(rhs_sim, moving_state):
    """Simulation.launch(K) == K x launch(1) from the same reset state, bitwise (q, qd, qdd_prev,
    world, log rows): a launch keeps no state outside the device arrays, and the first-step rule
    (psi = phi = 0) is keyed on the world's step count, not on the launch."""
    sim, (q, qd) = rhs_sim, moving_state
    k = 120
    sim.reset(q, qd)
    _set_station(sim, 70.0)
    fused_log = sim.launch(k)
    fused = [a.to_numpy() for a in (sim.q, sim.qd, sim.qdd_prev, sim.world)]
    sim.reset(q, qd)
    _set_station(sim, 70.0)
    rows = [sim.launch(1) for _ in range(k)]
    single = [a.to_numpy() for a in (sim.q, sim.qd, sim.qdd_prev)]
    single_log = np.concatenate(rows, axis=1)
    for name, a, b in zip(("q", "qd", "qdd_prev"), fused, single):
        np.testing.assert_array_equal(a, b, err_msg=name)
    world = sim.world.to_numpy()
    cols = [L.WORLD_TIME, L.WORLD_DISTANCE, L.WORLD_STEPS, L.WORLD_STATUS]
    np.testing.assert_array_equal(fused[3][:, cols], world[:, cols])
    assert fused_log.shape == single_log.shape == (4, k // 10, L.LOG_NCOL)
    np.testing.assert_array_equal(fused_log, single_log)
    assert np.all(world[:, L.WORLD_STEPS] == k)
    assert np.abs(q - fused[0]).max() > 1e-5  # the state did move


def _batch_case():
    speeds = np.array([5.0, 15.0, V100])
    kw = dict(distance=1.5, options=_options(steps_per_launch=1000))
    return speeds, kw


def test_batch_of_worlds_equals_single_world_runs_bitwise():
    """W = 3 worlds (5, 15, 27.8 m/s) in one launch == three Simulations of one world: the worlds
    share no scratch (rows 4w..4w+3 of the per-wheelset buffers), and the outer loop's parallel
    schedule does not change any world's arithmetic (bitwise on CPU). The runs start on the tangent
    and go 1.5 m (300 to 1000 steps) with a lateral kick on the leading wheelset."""
    speeds, kw = _batch_case()
    model, vehicle, route = sc.lma(), VehicleParameters(), Route(RouteConfig())
    batch = Simulation(model, vehicle, route, speeds=speeds, n_worlds=3, **kw)
    q, qd = batch.initial_state()
    qd[:, D.wheelset_dof(0, D.WY)] = 0.05
    batch.reset(q, qd)
    res = batch.run()
    assert np.all(res.status == int(Status.OK))
    for w, v in enumerate(speeds):
        one = Simulation(model, vehicle, route, speeds=v, n_worlds=1, **kw)
        one.reset(q[w:w + 1], qd[w:w + 1])
        r1 = one.run()
        keep = [c for c in range(L.WORLD_NCOL) if c != L.WORLD_ROWS]  # ROWS: rows of the last launch only
        np.testing.assert_array_equal(r1.world[0, keep], res.world[w, keep], err_msg=f"world {w}: world record")
        np.testing.assert_array_equal(one.q.to_numpy()[0], batch.q.to_numpy()[w], err_msg=f"world {w}: q")
        np.testing.assert_array_equal(one.qd.to_numpy()[0], batch.qd.to_numpy()[w], err_msg=f"world {w}: qd")
        rows = r1.log.shape[1]
        np.testing.assert_array_equal(r1.log[0], res.log[w, :rows], err_msg=f"world {w}: log")
        assert np.all(np.isnan(res.log[w, rows:, L.LOG_TIME]))  # slower worlds' launches: no rows after the end


def test_two_runs_are_bitwise_equal():
    """Determinism: the same Simulation run twice from reset, and a second Simulation built the
    same way, give the same log and state bit for bit."""
    speeds, kw = _batch_case()
    make = lambda: Simulation(sc.lma(), VehicleParameters(), Route(RouteConfig()), speeds=speeds, n_worlds=3, **kw)  # noqa: E731
    a, b = make(), make()
    q, qd = a.initial_state()
    qd[:, D.wheelset_dof(1, D.WYAW)] = 0.02
    logs = []
    for sim in (a, a, b):
        sim.reset(q, qd)
        r = sim.run()
        logs.append((r.log, sim.q.to_numpy(), sim.qd.to_numpy(), r.world))
    for other in logs[1:]:
        for x, y in zip(logs[0], other):
            np.testing.assert_array_equal(x, y)


# ------------------------------------------------------------------------------------------------
# Statics


def test_wheel_loads_at_rest_sum_to_the_weight():
    """On tangent track, after 400 steps at 1 m/s and at 100 km/h from the documented start, the
    eight wheel loads (LOGW_Q) sum to the car's weight (Mc + 2 Mb + 4 Mw) g within 0.1 % (the
    issue's bound; the start is the static equilibrium up to the settling tolerance 1e-9 of the
    loads, so what is left is the rounding of the forces and any spurious excitation of the time
    loop), and every wheel carries its static load Q0 = (Mc/4 + Mb/2 + Mw) g / 2 within 0.5 %
    (a per-wheel check: a dynamic load transfer would show here first)."""
    vp = VehicleParameters()
    speeds = np.array([1.0, V100])
    sim = Simulation(sc.lma(), vp, sc.tangent_route(), speeds=speeds, distance=400 * V100 * 1e-4, start=50.0,
                     options=_options(steps_per_launch=400, log_every=10), n_worlds=2)
    log = sim.launch(400)  # both worlds take 400 steps (the slow one is far from its end)
    assert log.shape[1] == 40
    weight = vp.total_mass * vp.g
    q0 = static_wheel_loads(sim.vp)[0, 0] / 2
    for w in range(2):
        total = _wheel_sum(log[w], L.LOGW_Q)
        # The bounds (0.1 % on the sum, 0.5 % per wheel; docstring): acceptance bounds
        # judged by the issue, far above the settling tolerance (1e-9 of the loads) that the physics
        # leaves.
        np.testing.assert_allclose(total, weight, rtol=1e-3, err_msg=f"speed {speeds[w]} m/s")
        for a in range(4):
            for k in range(2):
                np.testing.assert_allclose(log[w, :, L.wheel_column(a, k, L.LOGW_Q)], q0, rtol=5e-3)
    # What it measured: the largest deviation of the sum (reported in the issue).
    err = max(np.abs(_wheel_sum(log[w], L.LOGW_Q) / weight - 1).max() for w in range(2))
    print(f"wheel loads at rest: largest |sum Q / (M g) - 1| = {err:.2e}")
    assert err < 1e-3


# ------------------------------------------------------------------------------------------------
# Kinematics of conical wheelsets on knife-edge rails (physics_reference 7.3 items 1 and 2)

KLINGEL_CONICITY = 0.05
KLINGEL_KALKER = 5.0


def test_klingel_wavelength_of_free_conical_wheelsets():
    """Klingel: a free conical wheelset on knife-edge rails oscillates with the wavelength
    L = 2 pi sqrt(r0 b0 / lambda), whatever the speed (physics_reference 7.3 item 1: within 1 %).

    Set-up: cone lambda = 0.05 (geometry_cases.cone_wheel) on knife-edge rails (1 mm crown), the
    CRH2 car with the primary kpx = kpy = 1 kN/m (from 14.7 / 6.5 MN/m, sim_cases.free_wheelset_vehicle),
    so each wheelset is free in lateral and yaw; Kalker coefficients x 5 and V = 5 and 10 m/s, so
    the creep forces enforce rolling: the inertia term m omega V / (2 f22) is ~ 1e-3 of the creep
    force. Every wheelset starts centred with a 1 mrad yaw (amplitude psi0 L / 2 pi = 2.5 mm).

    r0 is the spin radius (the centred rolling radius), b0 the half distance of the contacts. Why
    the nominal formula is exact to first order although the wheelset rolls (phi = lambda y /
    (b0 - lambda r0)): the roll raises Delta-r to 2 lambda y / (1 - lambda r0 / b0) (test_geometry's
    closed form) but the contact points then move laterally by r0 phi-dot, so rolling without
    lateral slip gives y' (1 + r0 lambda / (b0 - lambda r0)) = V psi: the two factors cancel.

    Measured: the mean of the full periods between zero crossings of y(t) of each wheelset.
    Tolerance 1 % (the reference's); what is left in practice is the creep/inertia and spin terms
    (~1e-4)."""
    lam = KLINGEL_CONICITY
    speeds = np.array([5.0, 10.0])
    distance = 40.0  # 2.5 wavelengths
    sim = Simulation(sc.cone(lam), sc.free_wheelset_vehicle(), sc.tangent_route(), speeds=speeds, distance=distance,
                     start=20.0, contact=sc.contact(kalker_factor=KLINGEL_KALKER),
                     options=_options(steps_per_launch=5000, log_every=10), n_worlds=2)
    q, qd = sim.initial_state()
    for a in range(4):
        q[:, D.wheelset_dof(a, D.WYAW)] = 1e-3
    sim.reset(q, qd)
    res = sim.run()
    assert np.all(res.status == int(Status.OK)), res.events()
    r0, b0 = sim.spin_radius, sc.cone_contact_half_distance(lam)
    wavelength = 2 * math.pi * math.sqrt(r0 * b0 / lam)
    errors = []
    for w, v in enumerate(speeds):
        log = res.log[w][np.isfinite(res.log[w, :, 0])]
        for a in range(4):
            y = log[:, L.wheelset_column(a, D.WY)]
            crossings = sc.zero_crossings(log[:, L.LOG_TIME], y)
            assert len(crossings) >= 4, (w, a, crossings)
            period = (crossings[-1] - crossings[0]) / ((len(crossings) - 1) / 2)
            errors.append(period * v / wavelength - 1)
            assert 0.0015 < np.abs(y).max() < 0.004  # a kinematic oscillation of ~2.5 mm, not a blow-up
    errors = np.array(errors)
    print(f"Klingel: wavelength {wavelength:.4f} m, period errors {np.round(errors * 100, 4)} %")
    assert np.all(np.abs(errors) < 0.01), errors


def test_free_conical_wheelsets_curve_at_the_pure_rolling_delta_r():
    """On a constant curve a free conical wheelset settles where the rolling-radius difference
    gives pure rolling: Delta-r = r_outer - r_inner = 2 b0 r0 / R (physics_reference 7.3 item 2).

    Set-up: the cone of the Klingel test, free wheelsets, V = 10 m/s on a left arc R = 400 m
    (the route starts on the arc, RouteConfig tangent_in = transition = 0) with the balancing cant
    h = s0 V^2 / (g R) = 38 mm, so no lateral force is needed in the track plane. The wheelsets
    start where the static geometry gives that Delta-r (y = -15.7 mm, found on the contact model),
    the car body and bogies where the suspension is undeflected on the arc (sim_cases.on_arc). If
    the steering balance of the time loop were off, the free wheelsets would oscillate about
    another Delta-r (an undamped kinematic mode): the mean over two Klingel periods (3.2 s) shows
    it. Delta-r measured from the logged contact positions on the wheels: r = r0 - lambda u on the
    cone's tread (exact for the cone).

    Tolerance 0.2 % of 2 b0 r0 / R: the residual kinematic oscillation from the start (its
    amplitude is ~0.15 %, averaged out over whole periods) and the contact-position resolution
    (parabola through wheel points 0.18 mm apart on the 1 mm crown: ~1e-8 m, 1e-5 relative)."""
    lam = KLINGEL_CONICITY
    speed, radius = 10.0, 400.0
    route = sc.arc_route(radius, sc.balance_cant_mm(speed, radius))
    duration = 2 * 2 * math.pi * math.sqrt(sc.R0 * sc.RAIL_Y0 / lam) / speed  # two Klingel periods
    sim = Simulation(sc.cone(lam), sc.free_wheelset_vehicle(), route, speeds=speed, distance=speed * duration, start=50.0,
                     contact=sc.contact(kalker_factor=KLINGEL_KALKER), options=_options(steps_per_launch=5000))
    r0, b0 = sim.spin_radius, sc.cone_contact_half_distance(lam)
    target = 2 * b0 * r0 / radius
    y_eq = _root(lambda y: float(solve_static(sim.model, np.array([y]), 0.0).delta_r[0]) + target, -0.03, 0.0)
    q, qd = sim.initial_state()
    sim.reset(sc.on_arc(sim, sc.place_wheelsets(sim, q, y_eq)), qd)
    res = sim.run()
    assert res.status[0] == int(Status.OK), res.events()
    log = res.log[0]
    errors = []
    for a in range(4):
        u = [log[:, L.contact_column(a, k, 0, L.LOGC_WHEEL_U)] for k in range(2)]
        assert np.all(log[:, L.wheel_column(a, 0, L.LOGW_NCONT)] == 1)
        assert np.all(np.abs(u[0]) < 0.03) and np.all(np.abs(u[1]) < 0.03)  # on the cone, off the flange
        delta_r = (r0 - lam * u[1]) - (r0 - lam * u[0])  # outer (right) minus inner (left)
        errors.append(delta_r.mean() / target - 1)
        yaw = log[:, L.wheelset_column(a, D.WYAW)]
        # Radial: no angle of attack (a bogie-guided wheelset would sit at lw / R = 3.1 mrad).
        assert np.abs(yaw).max() < 1e-4
    errors = np.array(errors)
    print(f"Delta-r: target {target * 1e3:.4f} mm at y = {y_eq * 1e3:.3f} mm, mean errors {np.round(errors * 100, 4)} %")
    assert np.all(np.abs(errors) < 2e-3), errors


def _root(f, a, b, tol=1e-12):
    """Bisection root of f on [a, b] (f(a), f(b) of opposite signs)."""
    fa = f(a)
    for _ in range(200):
        m = 0.5 * (a + b)
        fm = f(m)
        if (fm < 0) == (fa < 0):
            a, fa = m, fm
        else:
            b = m
        if b - a < tol:
            break
    return 0.5 * (a + b)


# ------------------------------------------------------------------------------------------------
# Quasi-static curving balance (physics_reference 7.3 item 6)


def test_lateral_wheel_forces_balance_the_unbalanced_acceleration():
    """On a constant curve, once settled, the lateral wheel-rail forces on the car sum to
    M (V^2 / R - g h / (2 b0)) (M = Mc + 2 Mb + 4 Mw = 45 600 kg) within 2 % (the issue's bound;
    the reference leaves out the small bogie-yaw terms, cos phi_c = 0.9968 and the rotation of the
    wheelsets' frames relative to each other, each < 0.5 %).

    CRH2 with LMA wheels at 100 km/h on a left arc R = 400 m with h = 120 mm of cant over
    s0 = 2 b0 = 1.493 m (so g h / (2 b0) is g sin phi_c exactly): 1.14 m/s^2 of cant deficiency,
    52 kN toward the curve centre (+y) from the rails, the leading wheelsets on their outer
    flanges. Start on the arc with the suspension undeflected (sim_cases.on_arc); average of the
    log over the third second (the body modes decay within 2 s: checked by the spread)."""
    vp = VehicleParameters()
    radius, cant = 400.0, 120.0
    route = sc.arc_route(radius, cant, length=1000.0, rail_centre_distance=2 * vp.b0)
    sim = Simulation(sc.lma(), vp, route, speeds=V100, distance=3.0 * V100, start=50.0, options=_options())
    q, qd = sim.initial_state()
    sim.reset(sc.on_arc(sim, q), qd)
    res = sim.run()
    assert res.status[0] == int(Status.OK), res.events()
    log = res.log[0]
    settled = log[:, L.LOG_TIME] >= 2.0
    total = _wheel_sum(log[settled], L.LOGW_Y)
    expected = vp.total_mass * (V100**2 / radius - vp.g * cant * 1e-3 / (2 * vp.b0))
    assert expected > 5e4
    exact = vp.total_mass * (V100**2 / radius * math.cos(route.cant_angle(50.0)) - vp.g * math.sin(-route.cant_angle(50.0)))
    print(f"curving: sum Y = {total.mean():.0f} N (std {total.std():.0f}), M(V^2/R - g h/(2 b0)) = {expected:.0f} N "
          f"({total.mean() / expected - 1:+.3%}); with cos/sin phi_c {exact:.0f} N ({total.mean() / exact - 1:+.3%})")
    assert total.std() < 0.01 * expected  # settled: the body modes have decayed
    np.testing.assert_allclose(total.mean(), expected, rtol=0.02)


# ------------------------------------------------------------------------------------------------
# Step halving (physics_reference 3.4: "always run the step-halving test")


def _peaks(scene_path, overrides, factor, s_from):
    from taichi_wr.dynamics import build_simulation  # noqa: PLC0415
    from taichi_wr.scene import load_scene  # noqa: PLC0415

    base = load_scene(scene_path, overrides).simulation
    scene = load_scene(scene_path, [*overrides, f"simulation.dt_s={base.dt_s / factor!r}",
                                    f"simulation.log_every={base.log_every * factor}",
                                    f"simulation.steps_per_launch={base.steps_per_launch * factor}"])
    sim, _ = build_simulation(scene)
    res = sim.run()
    assert res.status[0] == int(Status.OK), res.events()
    log = res.log[0][res.log[0][:, L.LOG_DISTANCE] >= s_from]
    return np.array([
        log[:, [L.contact_column(a, k, c, L.LOGC_NORMAL_FORCE) for c in range(MAX_CONTACTS)]].max()
        for a in range(4) for k in range(2)
    ])


def test_dt_halving_changes_peak_normal_forces_little():
    """Halving dt (1e-4 -> 5e-5 s; log_every doubled so both logs sample the same instants)
    changes the peak normal force of every wheel by < 1 % (the issue's bound; Zhai's method is
    second order, tests/test_integrators.py, so a converged run changes by ~1/4 of its error).

    WHAT THIS COVERS: the R400 scene (hollow-worn LMA, the scene's 400 points, 100 km/h, multi-point only)
    from s = 60 m (inside the transition) to 110 m, peaks over s >= 80 m, after the start transient:
    the flange contact of the leading outer wheel builds up and peaks (88 kN) where the leading
    wheelset enters the arc. The full 300 m comparison is scripts/check_dt_halving.py (~75 s; its
    largest change 0.129 % at 600 and at 1200 points since the polished minima, 0.065 % since the
    carbody is held longitudinally, 2026-12-17, at 600 and at 400 points; before
    them the inner wheel of wheelset 3 failed the 1 % with a single-sample spike on a
    near-conformal part of the hollow-worn tread)."""
    scene = ROOT / "scenes" / "crh2_r400_v100.toml"
    overrides = ["simulation.start_m=60.0", "simulation.distance_m=50.0", "simulation.compare_single_point=false"]
    full = _peaks(scene, overrides, 1, 80.0)
    half = _peaks(scene, overrides, 2, 80.0)
    assert full.max() > 80e3  # the flange peak is in the window
    change = (half - full) / full
    print(f"dt halving: peaks {np.round(full / 1e3, 2)} kN, changes {np.round(change * 100, 3)} %")
    assert np.all(np.abs(change) < 0.01), change


# ------------------------------------------------------------------------------------------------
# Scenes through the CLI, derailment


SUMMARY_KEYS = ("sim_time_s", "wall_time_s", "steps", "distance_m", "derailed")
WHEEL_KEYS = ("max_normal_force_N", "max_lateral_force_N", "max_Y_over_Q", "two_point_fraction")
SCENES = sorted((ROOT / "scenes").glob("crh2_*.toml"))


def _expected_columns():
    """The time-series contract of taichi_wr.sim.outputs (its module docstring)."""
    cols = ["time_s", "distance_m"]
    for a in range(1, 5):
        cols += [f"ws{a}_y_mm", f"ws{a}_yaw_mrad", f"ws{a}_roll_mrad", f"ws{a}_SumY_N"]
        for side in ("left", "right"):
            pre = f"ws{a}_{side}"
            cols += [f"{pre}_Y_N", f"{pre}_Q_N", f"{pre}_Y_over_Q", f"{pre}_dQ_over_Q", f"{pre}_n_contacts"]
            for c in range(1, MAX_CONTACTS + 1):
                cols += [f"{pre}_c{c}_{q}" for q in ("normal_force_N", "wheel_y_mm", "rail_y_mm", "contact_angle_rad")]
    cols += ["carbody_y_mm", "carbody_roll_mrad", "carbody_yaw_mrad"]
    for j in (1, 2):
        cols += [f"bogie{j}_y_mm", f"bogie{j}_yaw_mrad"]
    return cols


@pytest.mark.parametrize("scene", SCENES, ids=[s.stem for s in SCENES])
def test_scene_runs_through_the_cli(scene, tmp_path, capsys):
    """Each CRH2 scene for 1 m (n_points 400 to keep it short): exit 0, summary.json with the
    documented keys and per-wheel maxima, the Parquet files with the documented columns, one row
    per logged step, finite, the car on its rails (the start is on tangent track)."""
    import pyarrow.parquet as pq  # noqa: PLC0415

    from taichi_wr.cli import main  # noqa: PLC0415

    out = tmp_path / "out"
    code = main(["run", str(scene), "--out", str(out), "--quiet", "-o", "simulation.distance_m=1.0",
                 "-o", "contact.n_points=400"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads((out / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in summary, key
    assert summary["derailed"] is False and summary["events"] == []
    # Run-length bookkeeping: the run stops at the first step past 1 m (V dt <= 2.8 mm; 0.05 m is
    # judged); the time to one step (dt = 1e-4 s, 2e-4 with room).
    assert summary["distance_m"] == pytest.approx(1.0, abs=0.05)
    speed = summary["speed_kmh"] / 3.6
    assert summary["sim_time_s"] == pytest.approx(1.0 / speed, abs=2e-4)
    assert summary["steps"] == round(summary["sim_time_s"] / summary["dt_s"])
    assert summary["wall_time_s"] > 0
    wheels = summary["wheels"]
    assert sorted(wheels) == sorted(f"ws{a}_{s}" for a in range(1, 5) for s in ("left", "right"))
    for name, m in wheels.items():
        for key in WHEEL_KEYS:
            assert key in m and math.isfinite(m[key]), (name, key)
        assert 30e3 < m["max_normal_force_N"] < 150e3, name  # ~56 kN static wheel load
        assert 0.0 <= m["two_point_fraction"] <= 1.0
    expected = _expected_columns()
    files = [out / "timeseries.parquet"]
    if "single_point" in summary:
        files.append(out / "timeseries_single_point.parquet")
    for path in files:
        table = pq.read_table(path)
        assert sorted(table.column_names) == sorted(expected), set(table.column_names) ^ set(expected)
        assert table.num_rows == summary["steps"] // 10
        t = np.asarray(table.column("time_s"))
        assert np.all(np.diff(t) > 0)
        for name in expected:
            assert np.all(np.isfinite(np.asarray(table.column(name), dtype=float))), name


@pytest.mark.parametrize("kick", ["vertical", "lateral"])
def test_derailment_stops_the_world_cleanly(kick):
    """A leading wheelset thrown upward (z' = 1.5 m/s) or sideways into its left flange (y' = 2 m/s
    at 100 km/h) lifts a wheel above the 5 mm limit (SimulationOptions.lift_limit): that world
    stops with status DERAILED and an event (time, distance, wheelset 1, the lifted wheel's side:
    the right one when the left flange strikes, the axle first rolling up about it); the log rows
    before the stop are intact (finite, 1 ms apart), none after it; a second world in the same
    launch (no kick) runs on to its end unaffected (it equals a run of its own: bitwise)."""
    model, vehicle, route = sc.lma(), VehicleParameters(), sc.tangent_route()
    kw = dict(distance=1.0, start=50.0, options=_options(steps_per_launch=200))
    sim = Simulation(model, vehicle, route, speeds=V100, n_worlds=2, **kw)
    q, qd = sim.initial_state()
    if kick == "vertical":
        qd[0, D.wheelset_dof(0, D.WZ)] = 1.5
    else:
        qd[0, D.wheelset_dof(0, D.WY)] = 2.0
    sim.reset(q, qd)
    res = sim.run()
    assert res.status[0] == int(Status.DERAILED)
    assert res.status[1] == int(Status.OK)
    events = res.events()
    assert len(events) == 1
    e = events[0]
    assert e["world"] == 0 and e["status"] == Status.DERAILED.label and e["wheelset"] == 1
    assert e["side"] == "right" if kick == "lateral" else e["side"] in ("left", "right")
    steps = int(res.world[0, L.WORLD_STEPS])
    assert 20 < steps < 200  # it lifted off after a few ms, not at once
    assert e["time_s"] == pytest.approx(steps * 1e-4, rel=1e-9)
    assert e["distance_m"] == pytest.approx(50.0 + steps * 1e-4 * V100, rel=1e-9)
    log = res.log[0]
    rows = steps // 10
    assert rows >= 2
    assert np.all(np.isfinite(log[:rows])), "rows before the stop must be intact"
    assert np.all(np.isnan(log[rows:]))
    # Time stamps are sums of dt = 1e-4 s: round-off of up to 200 additions (1e-9 relative with
    # room).
    np.testing.assert_allclose(log[:rows, L.LOG_TIME], 1e-3 * np.arange(1, rows + 1), rtol=1e-9)
    if kick == "vertical":
        lift = log[:rows, L.wheelset_column(0, D.WZ)] - q[0, D.wheelset_dof(0, D.WZ)]
        assert np.all(np.diff(lift) > 0)  # rising until it stopped
    else:
        assert log[:rows, L.wheelset_column(0, D.WY)].max() > 0.008  # it struck its left flange
        # The strike rolls the axle up about the left flange (left end up), then the wheelset is
        # thrown upward (z rises by ~4.5 mm in 10 ms) and the right wheel passes the 5 mm limit
        # first; the roll at the stop is near zero, of either sign (-0.25 mrad with the overlap
        # curvature, +0.02 mrad with the point curvature), so the strike's roll is what is pinned.
        assert log[:rows, L.wheelset_column(0, D.WROLL)].max() > 2e-4
    assert np.all(np.isfinite(res.log[1]))
    ok = Simulation(model, vehicle, route, speeds=V100, n_worlds=1, **kw)
    ok.reset(q[1:], qd[1:])
    r1 = ok.run()
    np.testing.assert_array_equal(r1.log[0], res.log[1])

"""The flexible track in the fused time loop (issue 8): the coupled right-hand side against a NumPy
composition, launches bitwise, the vehicle at rest on the flexible track, sleeper-passing
periodicity of a moving load, and the convergence of the peak contact forces with the modes and
the section length on a short curving run.

Conventions and the coupling: docs/track.md ("Coupling"); sim_cases for the models and routes.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import sim_cases as sc
from taichi_wr.forces import forces_at_pose
from taichi_wr.sim import layout as L
from taichi_wr.sim import track_coupling as TC
from taichi_wr.sim.simulate import Simulation, SimulationOptions
from taichi_wr.track import flexible as F
from taichi_wr.track.route import Route, RouteConfig
from taichi_wr.vehicle import VehicleParameters, body_station_offsets, static_wheel_loads, vehicle_accelerations_numpy
from taichi_wr.vehicle import dofs as D
from taichi_wr.vehicle import params as VP

V100 = 100.0 / 3.6
#: Taichi vs NumPy: as tests/test_sim.py RHS_RTOL (libm and summation order; the sine recurrence of
#: the track kernels vs np.sin, ~1e-13).
RHS_RTOL = 1e-10
TRACK = F.TrackParameters()


def _options(**kw) -> SimulationOptions:
    kw.setdefault("steps_per_launch", 2000)
    kw.setdefault("log_every", 10)
    return SimulationOptions(**kw)


def _perturbed_track(sim, rng, scale=1.0):
    """Random small track displacements and velocities on top of the static start."""
    x0 = sim.initial_track_state()
    x = x0 + rng.normal(size=x0.shape) * 2e-6 * scale
    v = rng.normal(size=x0.shape) * 2e-4 * scale
    return x, v


# ------------------------------------------------------------------------------------------------
# Right-hand side


def test_coupled_rhs_matches_a_numpy_composition():
    """kernel_accelerations on a flexible track (rail velocities in the creepages: factor 1, so every
    coupling path is live) against reference.rail_state_at -> forces_at_pose(backend='numpy') ->
    track_coupling.rail_loads_numpy -> reference.track_accelerations_numpy, and the vehicle's
    accelerations from those forces, at a perturbed state in the arc (flange contact on the
    leading outer wheel) and on the tangent."""
    track = replace(TRACK, creep_rail_velocity=1.0)
    route = Route(RouteConfig())
    sim = Simulation(sc.hollow_lma(), VehicleParameters(), route, speeds=[V100, 20.0], distance=1.0,
                     options=_options(), n_worlds=2, track=track)
    rng = np.random.default_rng(3)
    q, qd = sim.initial_state()
    q[:, D.wheelset_dof(0, D.WY)] = [-0.006, 0.002]
    q += rng.normal(size=q.shape) * 1e-5
    qd += rng.normal(size=qd.shape) * 1e-3
    tx, tv = _perturbed_track(sim, rng)
    sim.reset(q, qd, tx, tv)
    stations = np.array([201.7, 9.3])
    world = sim.world.to_numpy()
    world[:, L.WORLD_DISTANCE] = stations
    sim.world.from_numpy(world)
    qdd = sim.accelerations()
    got = sim.track_state()
    vp = sim.vp[0]
    lc, lw = float(vp[VP.P_LC]), float(vp[VP.P_LW])
    tp = F.pack_track(track)
    nsec = track.n_sections
    for w in range(2):
        s, speed = stations[w], sim.speeds[w]
        body_s = s + np.array(body_station_offsets(lc, lw))
        rt = np.stack([route.curvature(body_s), route.cant_angle(body_s), route.dcant_ds(body_s),
                       route.dcurvature_ds(body_s)], axis=-1)
        pose = np.zeros((4, 4))
        motion = np.zeros((4, 8))
        for a in range(4):
            i = D.wheelset_dof(a, 0)
            pose[a] = q[w, i + 1:i + 5]
            body = D.BODY_WHEELSET0 + a
            motion[a] = [speed, qd[w, i + 1], qd[w, i + 2], qd[w, i + 3], qd[w, i + 4], speed / sim.spin_radius,
                         rt[body, D.TRACK_KAPPA], speed * rt[body, D.TRACK_DPHI_DS]]

        def forces(rails):
            res = forces_at_pose(sim.model, pose, motion, rails, params=sim.contact, eps_s=0.05, backend="numpy")
            return res, sim.model.rail_grid

        xw = TC.wheelset_section_x(track, lc, lw, q[w, [D.wheelset_dof(a, D.WX) for a in range(4)]])
        shifts = TC.section_shifts(track, s, lc)[0]
        rows = slice(w * nsec, (w + 1) * nsec)
        acc, rails, loads, res = TC.coupled_rhs_numpy(track, tp, tx[rows], tv[rows], shifts, xw, forces)
        np.testing.assert_allclose(got["rail_state"][4 * w:4 * w + 4], rails, rtol=0,
                                   atol=RHS_RTOL * np.abs(rails).max(), err_msg=f"world {w}: rail states")
        assert np.abs(rails[..., 3:]).max() > 0  # the rates are live
        for c in range(F.LOAD_NCOL):
            ref = loads[..., c]
            np.testing.assert_allclose(got["track_loads"][rows][..., c], ref, rtol=RHS_RTOL,
                                       atol=RHS_RTOL * np.abs(ref).max(), err_msg=f"world {w}: load column {c}")
        assert res.n_contacts.sum() >= 8
        lay = track.layout
        for name, sl in (("rails", slice(0, lay.sleeper_offset)), ("supports", slice(lay.sleeper_offset, lay.n_dof))):
            ref = acc[:, sl]
            np.testing.assert_allclose(got["ta"][rows][:, sl], ref, rtol=0, atol=RHS_RTOL * np.abs(ref).max(),
                                       err_msg=f"world {w}: track accelerations, {name}")
        vq = vehicle_accelerations_numpy(sim.vp, q[w][None], qd[w][None], res.wheelset[None, :, :3],
                                         res.wheelset[None, :, 3:], rt[None], np.array([speed]))[0]
        scale = np.abs(vq).max()
        np.testing.assert_allclose(qdd[w], vq, rtol=RHS_RTOL, atol=RHS_RTOL * scale, err_msg=f"world {w}: vehicle")
    assert got["track_loads"][0, 0, :, F.LOAD_FZ].min() < -1e4  # the leading wheelset loads its rails


# ------------------------------------------------------------------------------------------------
# Launch structure


@pytest.fixture(scope="module")
def flexible_sim():
    """Two worlds (100 km/h, 20 m/s) on the hollow-worn LMA, default route, flexible track; the start
    puts the rear section 5 mm short of a sleeper bay, so a relabelling happens in the first steps."""
    lc = VehicleParameters().lc
    start = 120.0
    bay = TRACK.sleeper_spacing
    start += (bay - ((start - lc) % bay)) - 0.005
    return Simulation(sc.hollow_lma(), VehicleParameters(), Route(RouteConfig()), speeds=[V100, 20.0], distance=1.0,
                      start=start, options=_options(single_point=(False, True)), n_worlds=2, track=TRACK)


def _state(sim):
    out = [a.to_numpy() for a in (sim.q, sim.qd, sim.qdd_prev)]
    ts = sim.track_state()
    return out + [ts["tx"], ts["tv"], ts["ta_prev"]]


def test_fused_steps_equal_single_step_launches_on_the_flexible_track(flexible_sim):
    """launch(K) == K x launch(1) bitwise (vehicle and track states, logs), through a sleeper
    relabelling; a launch keeps no track state outside the device arrays."""
    sim = flexible_sim
    rng = np.random.default_rng(5)
    q, qd = sim.initial_state()
    q[:, D.wheelset_dof(0, D.WY)] += 0.003
    tx, tv = _perturbed_track(sim, rng)
    k = 60
    sim.reset(q, qd, tx, tv)
    fused_log = sim.launch(k)
    fused = _state(sim)
    sim.reset(q, qd, tx, tv)
    single_log = np.concatenate([sim.launch(1) for _ in range(k)], axis=1)
    single = _state(sim)
    for name, a, b in zip(("q", "qd", "qdd_prev", "tx", "tv", "ta_prev"), fused, single):
        np.testing.assert_array_equal(a, b, err_msg=name)
    np.testing.assert_array_equal(fused_log, single_log)
    assert np.abs(fused[3] - tx).max() > 1e-7  # the track moved
    # the rear sections passed a bay: their first sleeper slot now holds what slot 1 held (moved)
    assert np.all(sim.world.to_numpy()[:, L.WORLD_STEPS] == k)


def test_fused_loop_with_track_tables_equals_the_recurrence_bitwise(flexible_sim):
    """SimulationOptions.track_tables (the table evaluation of the track's right-hand side, default)
    against the per-sleeper recurrence: the same vehicle and track states and logs, bit for bit,
    over 60 steps through a sleeper relabelling, multi- and single-point worlds."""
    sim = flexible_sim
    assert sim.options.track_tables
    other = Simulation(sim.model, VehicleParameters(), sim.route, speeds=list(sim.speeds), distance=sim.distance,
                       start=sim.start, options=replace(sim.options, track_tables=False), n_worlds=2, track=TRACK)
    rng = np.random.default_rng(11)
    q, qd = sim.initial_state()
    q[:, D.wheelset_dof(0, D.WY)] += 0.003
    tx, tv = _perturbed_track(sim, rng)
    logs, states = [], []
    for s in (sim, other):
        s.reset(q, qd, tx, tv)
        logs.append(s.launch(60))
        states.append(_state(s))
    for name, a, b in zip(("q", "qd", "qdd_prev", "tx", "tv", "ta_prev"), *states):
        np.testing.assert_array_equal(a, b, err_msg=name)
    np.testing.assert_array_equal(logs[0], logs[1])
    assert np.abs(states[0][3] - tx).max() > 1e-7  # the track moved


def test_batch_equals_single_world_runs_on_the_flexible_track(flexible_sim):
    """Two worlds (multi- and single-point) in one launch == each world alone, bitwise."""
    sim = flexible_sim
    q, qd = sim.initial_state()
    q[:, D.wheelset_dof(0, D.WY)] += 0.002
    sim.reset(q, qd)
    sim.launch(200)
    batch = _state(sim)
    nsec = TRACK.n_sections
    for w in range(2):
        one = Simulation(sim.model, VehicleParameters(), sim.route, speeds=sim.speeds[w], distance=1.0, start=sim.start,
                         options=_options(single_point=sim.single_point[w]), n_worlds=1, track=TRACK)
        one.reset(q[w:w + 1], qd[w:w + 1])
        one.launch(200)
        alone = _state(one)
        for i, name in enumerate(("q", "qd", "qdd_prev")):
            np.testing.assert_array_equal(alone[i][0], batch[i][w], err_msg=f"world {w}: {name}")
        for i, name in zip((3, 4, 5), ("tx", "tv", "ta_prev")):
            np.testing.assert_array_equal(alone[i], batch[i][w * nsec:(w + 1) * nsec], err_msg=f"world {w}: {name}")


# ------------------------------------------------------------------------------------------------
# Statics


def test_vehicle_at_rest_has_the_rigid_track_wheel_loads():
    """The car at (nearly) rest on tangent flexible track carries the same wheel loads as on the
    rigid track, each within 0.5 % (the issue's bound), over 800 steps from the documented start
    (the static deflection of the track). 1 m/s with dt = 2.5e-5 s: at 1 m/s and dt = 1e-4 s the
    stiff wheel-rail coupling is outside the explicit step's stability (docs/track.md "Coupling")."""
    opts = _options(dt=2.5e-5, steps_per_launch=800, log_every=10)
    kw = dict(speeds=1.0, distance=1.0, start=50.0, options=opts, n_worlds=1)
    rigid = Simulation(sc.lma(), VehicleParameters(), sc.tangent_route(), **kw)
    flex = Simulation(sc.lma(), VehicleParameters(), sc.tangent_route(), track=TRACK, **kw)
    ref = rigid.launch(800)[0]
    got = flex.launch(800)[0]
    q0 = static_wheel_loads(rigid.vp)[0, 0] / 2
    worst = 0.0
    for a in range(4):
        for k in range(2):
            col = L.wheel_column(a, k, L.LOGW_Q)
            np.testing.assert_allclose(ref[:, col], q0, rtol=1e-6)
            np.testing.assert_allclose(got[:, col], ref[:, col], rtol=5e-3, err_msg=f"wheelset {a + 1} side {k}")
            worst = max(worst, float(np.abs(got[:, col] / ref[:, col] - 1).max()))
    sag = flex.track_state()["rail_state"][:, :, 1]
    assert -1.0e-3 < sag.mean() < -0.4e-3  # the rails deflect under the wheels (0.63 mm)
    print(f"flexible vs rigid wheel loads at rest: largest deviation {worst:.2e}")


# ------------------------------------------------------------------------------------------------
# Moving load: sleeper-passing periodicity


def test_moving_load_shows_the_sleeper_passing_period():
    """A constant 70 kN wheelset load moving at V over ground-fixed sleepers: the rail deflection
    under it (started in its static deflection) is periodic with the sleeper-passing period l_s / V:
    > 95 % of its variance lies at V / l_s and its harmonics; small against its mean."""
    from taichi_wr.track import _flexible_kernels as K  # noqa: PLC0415

    p = F.TrackParameters(section_length=12.0, n_vertical=20, n_lateral=20, n_torsion=30)
    tp = F.pack_track(p)
    z = np.zeros((1, p.layout.n_dof))
    loads = np.zeros((1, 4, 2, 4))
    loads[..., F.LOAD_X] = 1.0
    loads[0, 0, :, F.LOAD_X] = 6.0
    loads[0, 0, :, F.LOAD_FZ] = -70e3
    from taichi_wr.track import reference as TR  # noqa: PLC0415

    x0 = TR.static_solution(p, loads[0], 0.0)[None]  # start in the static deflection: no ringing
    speed, dt, n = 20.0, 1e-4, 6000
    *_, hist = K.step_track_taichi(tp, x0, z, z, loads, dt, n, speed=speed, distance=0.0, first=True)
    dz = hist[0, n // 2:, K.H_DZ_LEFT]
    spectrum = np.abs(np.fft.rfft(dz - dz.mean()))
    freq = np.fft.rfftfreq(dz.size, dt)
    f0 = speed / p.sleeper_spacing
    power = spectrum**2
    harmonics = np.zeros(freq.size, dtype=bool)
    for k in range(1, 6):  # the sleeper-passing line and its harmonics (+-1 bin)
        harmonics[np.abs(freq - k * f0) <= 1.01 * freq[1]] = True
    share = power[harmonics].sum() / power[1:].sum()
    print(f"sleeper passing {f0:.1f} Hz: {share:.4f} of the power at its harmonics; strongest line "
          f"{freq[np.argmax(spectrum)]:.1f} Hz")
    assert share > 0.95
    assert spectrum[np.abs(freq - f0) <= 1.01 * freq[1]].max() > 100 * np.median(spectrum)  # the fundamental too
    assert 1e-9 < dz.max() - dz.min() < 0.01 * abs(dz.mean())  # 17 nm of 0.81 mm: far above rounding, small


# ------------------------------------------------------------------------------------------------
# Convergence on a short curving run (scripts/check_track_convergence.py: the full R400 run)


def _peak_forces(track, dt=1e-4, duration=0.15):
    steps = int(round(duration / dt))
    sim = Simulation(sc.hollow_lma(), VehicleParameters(), sc.arc_route(400.0, 120.0), speeds=V100, distance=1.0,
                     options=_options(dt=dt, steps_per_launch=steps), n_worlds=1, track=track)
    q, qd = sim.initial_state()
    q = sc.on_arc(sim, q)
    q[:, [D.wheelset_dof(a, D.WY) for a in range(4)]] = -0.006  # toward the outer (right) rail
    sim.reset(q, qd)
    log = sim.launch(steps)[0]
    tail = log[log.shape[0] // 3:]
    return np.array([tail[:, L.wheel_column(a, k, L.LOGW_Q)].max() for a in range(4) for k in range(2)]
                    + [np.abs(tail[:, L.wheel_column(0, 1, L.LOGW_Y)]).max()])


def test_wheelsets_stay_at_their_section_stations_while_curving():
    """0.5 s of flange contact in the R400 arc at 100 km/h on the flexible track: the carbody stays
    at its station (held longitudinally, docs/vehicle.md) and every wheelset within 15 mm of its
    nominal place in its section, where the track's loads act. Before the carbody was held, the net
    longitudinal creep force (wheels at the nominal spin) accelerated the car along its frame at
    ~1.6 m/s^2 (0.2 m in 0.5 s; 72 m over the 300 m run), walking the wheelsets out of their 12 m
    sections: the section-length dependence of docs/track.md "Convergence of the coupled run"."""
    steps = 5000
    sim = Simulation(sc.hollow_lma(), VehicleParameters(), sc.arc_route(400.0, 120.0), speeds=V100, distance=20.0,
                     options=_options(steps_per_launch=steps), n_worlds=1, track=TRACK)
    q, qd = sim.initial_state()
    q = sc.on_arc(sim, q)
    q[:, [D.wheelset_dof(a, D.WY) for a in range(4)]] = -0.006
    sim.reset(q, qd)
    sim.launch(steps)
    q_end = sim.q.to_numpy()[0]
    assert q_end[D.CAR_X] == 0.0
    ws_x = q_end[[D.wheelset_dof(a, D.WX) for a in range(4)]]
    assert np.all(np.abs(ws_x) < 0.015), ws_x
    # the loads on the rails act at the wheelsets' nominal x in their sections (+ q_x, + the contacts' x)
    vp = VehicleParameters()
    stations = np.array(body_station_offsets(vp.lc, vp.lw)[3:])
    nominal = 0.5 * TRACK.section_length + stations - np.array([vp.lc, vp.lc, -vp.lc, -vp.lc])
    load_x = sim.track_state()["track_loads"][[0, 0, 1, 1], [0, 1, 2, 3], :, F.LOAD_X]
    assert np.all(np.abs(load_x - nominal[:, None]) < 0.05), load_x - nominal[:, None]


def test_peak_contact_forces_converge_with_modes_and_section_length():
    """Peak wheel loads (8 wheels) and the leading outer wheel's peak lateral force over 0.1 s of a
    flange-contact start in the R400 arc at 100 km/h: 1.2x the modes of every family (at dt =
    5e-5 s, against the default at 5e-5 s: NV > NS needs it, docs/track.md) or a 1.5x longer
    section (18 m, at dt = 1e-4 s) change them by < 2 % (the issue's criterion)."""
    base = _peak_forces(TRACK)
    longer = _peak_forces(replace(TRACK, section_length=18.0, n_vertical=30, n_lateral=30, n_torsion=45))
    base_fine = _peak_forces(TRACK, dt=5e-5)
    more = _peak_forces(replace(TRACK, n_vertical=24, n_lateral=24, n_torsion=36), dt=5e-5)
    print("peaks [kN]:", np.round(base / 1e3, 2), "longer:", np.round((longer / base - 1) * 100, 2), "%",
          "more modes:", np.round((more / base_fine - 1) * 100, 2), "%")
    np.testing.assert_allclose(longer, base, rtol=0.02, err_msg="longer section")
    np.testing.assert_allclose(more, base_fine, rtol=0.02, err_msg="more modes")


# ------------------------------------------------------------------------------------------------
# Scene wiring


def test_scene_chooses_the_track_and_rejects_unknown_track_keys():
    from pathlib import Path  # noqa: PLC0415

    from taichi_wr.errors import ConfigError  # noqa: PLC0415
    from taichi_wr.scene import load_scene  # noqa: PLC0415

    root = Path(__file__).resolve().parent.parent
    for name in ("crh2_r400_v100.toml", "crh2_r400_v80.toml"):
        scene = load_scene(root / "scenes" / name)
        assert scene.simulation.track == "flexible" and scene.flexible_track == F.TrackParameters()
        rigid = load_scene(root / "scenes" / name, ["simulation.track=rigid", "flexible_track.n_torsion=40"])
        assert rigid.simulation.track == "rigid" and rigid.flexible_track.n_torsion == 40
    with pytest.raises(ConfigError, match="unknown key 'pad_k' in \\[flexible_track\\]"):
        load_scene(root / "scenes" / "crh2_r400_v100.toml", ["flexible_track.pad_k=1e8"])
    with pytest.raises(ConfigError, match="n_sections"):
        load_scene(root / "scenes" / "crh2_r400_v100.toml", ["flexible_track.n_sections=3"])
    with pytest.raises(ConfigError, match="expected one of rigid, flexible"):
        load_scene(root / "scenes" / "crh2_r400_v100.toml", ["simulation.track=elastic"])

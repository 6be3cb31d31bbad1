"""The contact window of the time loop gives the all-points results exactly (bitwise on CPU)."""

from __future__ import annotations

import numpy as np
import pytest

from taichi_wr.geometry._kernels import WIN_POINTS, WIN_SCANS

from taichi_wr.mechanics import ContactParameters
from taichi_wr.sim.simulate import Simulation, SimulationOptions
from taichi_wr.track.route import Route, RouteConfig
from taichi_wr.vehicle import VehicleParameters

from geometry_cases import lma_model


def _run(skin, start, distance):
    model = lma_model(600)
    opts = SimulationOptions(steps_per_launch=500, log_every=10, window_skin=skin, single_point=(False, True))
    sim = Simulation(model, VehicleParameters(), Route(RouteConfig()), speeds=100 / 3.6, distance=distance,
                     start=start, contact=ContactParameters(effective_rolling_radius=False), options=opts, n_worlds=2)
    res = sim.run()
    return sim.q.to_numpy(), sim.qd.to_numpy(), res, sim._work_arrays["win"].to_numpy()


@pytest.mark.parametrize("skin", [1e-3, SimulationOptions().window_skin])
def test_window_equals_every_point_in_the_transition(skin):
    """1000 steps entering the curve (carbody at 100-102.8 m of the default route: transition end,
    flange contact building up on the leading outer wheel), multi- and single-point worlds; at
    the old (1 mm) and the default skin."""
    q0, qd0, r0, win0 = _run(0.0, 100.0, 2.8)
    q1, qd1, r1, win1 = _run(skin, 100.0, 2.8)
    assert (r0.status == 0).all() and (r1.status == 0).all()
    # Every evaluation a full scan without the window; with it, most evaluate a window only
    # (else this test would not test the window).
    np.testing.assert_array_equal(win0[:, :, WIN_POINTS], win0[:, :, WIN_SCANS] * 600)
    assert (win0[:, :, WIN_SCANS] >= 1000).all()
    assert (win1[:, :, WIN_SCANS] < 0.5 * win0[:, :, WIN_SCANS]).all()
    # Work: at the default skin under half the full scans' (measured 0.2-0.3 on the R400 run, n = 600
    # here), at 1 mm (a window of ~370 points of 600 on the hollow tread) still less.
    share = 0.5 if skin < 5e-4 else 0.9
    assert win1[:, :, WIN_POINTS].sum() < share * win0[:, :, WIN_POINTS].sum()
    np.testing.assert_array_equal(q1, q0)
    np.testing.assert_array_equal(qd1, qd0)
    np.testing.assert_array_equal(np.nan_to_num(r1.log), np.nan_to_num(r0.log))
    assert r0.log.shape[1] == 100


def test_window_equals_every_point_when_points_come_onto_the_rail():
    """A free conical wheelset on a sinusoidal alignment (the narrow test rail of sim_cases: wheel
    points beyond the rail table's ends have no rail below them and come onto it as the wheelset
    moves): 1200 steps with and without the window, bitwise. Regression: the window rule once
    ignored such points, and the runs parted after 890 steps."""
    import sim_cases as sc
    from test_irregularities_sim import sinusoid_irregularity

    results = []
    for skin in (0.0, SimulationOptions().window_skin):
        sim = Simulation(sc.cone(0.05), sc.free_wheelset_vehicle(), sc.tangent_route(), speeds=10.0, distance=1.2,
                         start=20.0, contact=sc.contact(kalker_factor=5.0),
                         options=SimulationOptions(steps_per_launch=600, log_every=10, window_skin=skin),
                         irregularity=sinusoid_irregularity(80.0))
        res = sim.run()
        results.append((sim.q.to_numpy(), np.nan_to_num(res.log), sim._work_arrays["win"].to_numpy()))
    np.testing.assert_array_equal(results[1][0], results[0][0])
    np.testing.assert_array_equal(results[1][1], results[0][1])
    assert (results[1][2][:, :, WIN_SCANS] < 0.5 * results[0][2][:, :, WIN_SCANS]).all()


def test_adaptive_skin_keeps_the_every_point_results():
    """The wheels' own skins (geometry._kernels.adapted_skin): on the R400 arc from s = 150 m (the
    CRH2 scene, rigid track, 15 m, multi- and single-point worlds), windows end after long and
    short lives, so the skins move (some halve, some come back), always within
    [WINDOW_SKIN_MIN, WINDOW_SKIN_MAX] of the scene's skin; the trajectories and logs equal the
    every-point run's bit for bit (the rule is exact for every skin, and the adaptation changes the
    skin only at a full scan)."""
    import dataclasses
    from pathlib import Path

    from taichi_wr.dynamics import build_simulation
    from taichi_wr.geometry._kernels import WIN_SKIN, WINDOW_SKIN_MAX, WINDOW_SKIN_MIN
    from taichi_wr.scene import load_scene

    scene = load_scene(Path(__file__).resolve().parent.parent / "scenes" / "crh2_r400_v100.toml",
                       ["simulation.track=rigid", "simulation.start_m=150.0", "simulation.distance_m=15.0"])
    sim, _ = build_simulation(scene)
    base = sim.options.window_skin
    runs = []
    for skin in (base, 0.0):
        sim.options = dataclasses.replace(sim.options, window_skin=skin)
        sim._build_device()
        sim.reset()
        res = sim.run()
        assert (res.status == 0).all()
        runs.append((sim.q.to_numpy(), sim.qd.to_numpy(), np.nan_to_num(res.log), sim._work_arrays["win"].to_numpy()))
    skins = runs[0][3][:, :, WIN_SKIN] / base
    assert (skins >= WINDOW_SKIN_MIN).all() and (skins <= WINDOW_SKIN_MAX).all()
    assert (skins < 1.0).any()  # else this test would not test the adaptation
    assert (runs[0][3][:, :, WIN_SCANS] < 0.2 * runs[1][3][:, :, WIN_SCANS]).all()
    for a, b in zip(runs[0][:3], runs[1][:3]):
        np.testing.assert_array_equal(a, b)

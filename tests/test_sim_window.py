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


@pytest.mark.parametrize("skin", [1e-3, 1.25e-4])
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
    assert win1[:, :, WIN_POINTS].sum() < 0.5 * win0[:, :, WIN_POINTS].sum()
    np.testing.assert_array_equal(q1, q0)
    np.testing.assert_array_equal(qd1, qd0)
    np.testing.assert_array_equal(np.nan_to_num(r1.log), np.nan_to_num(r0.log))
    assert r0.log.shape[1] == 100

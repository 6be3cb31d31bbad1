"""The fused time loop's step rule (taichi_wr.sim._step.step_world) against Zhai's NumPy step.

Verification, exact: each launch(1) of the fused kernel must be one :func:`taichi_wr.sim.zhai_step`
of the 38 DOFs with the accelerations the kernel evaluated at the start of that step (state.qdd):
the first step of a world the Euler-Taylor start (psi = phi = 0, physics_reference 3.4), later
steps psi = phi = 1/2 with A_{n-1} = the previous step's accelerations (state.qdd_prev); time and
distance advance by dt and V dt; a state beyond the blow-up bounds stops the world with
NON_FINITE. test_sim.py compares the loop with itself (fused vs single launches) and the
right-hand side with a NumPy composition; these tests close the gap between the two: the update
itself. Tolerances: none (bitwise): the kernel's zhai_update does the f64 operations of
zhai_step in the same order (tests/test_integrators.py), and on the CPU (fast_math=False) that is
bitwise equal.
"""

from __future__ import annotations

import numpy as np
import pytest

import sim_cases as sc
from taichi_wr import _runtime
from taichi_wr.sim import layout as L
from taichi_wr.sim import zhai_step
from taichi_wr.sim.simulate import Simulation, SimulationOptions
from taichi_wr.types import Status
from taichi_wr.vehicle import VehicleParameters
from taichi_wr.vehicle import dofs as D

V100 = 100.0 / 3.6  # m/s
START = 50.0  # m, carbody station on the tangent


@pytest.fixture(scope="module")
def sim():
    opts = SimulationOptions(steps_per_launch=10, log_every=10)
    return Simulation(sc.lma(), VehicleParameters(), sc.tangent_route(), speeds=[V100, 12.0], n_worlds=2,
                      distance=0.5, start=START, options=opts)


def _moving_start(sim):
    q, qd = sim.initial_state()
    qd[:, D.wheelset_dof(0, D.WY)] = [0.05, -0.03]  # every DOF couples in within a few steps
    qd[:, D.wheelset_dof(2, D.WYAW)] = 0.02
    return q, qd


def _assert_bitwise(got, ref, name):
    if _runtime.current_arch() == "cuda":  # FMA contraction: a few ulp (see test_integrators)
        scale = max(np.abs(ref).max(), 1e-300)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * scale, err_msg=name)
    else:
        np.testing.assert_array_equal(got, ref, err_msg=name)


def test_step_rule_is_zhai_with_the_euler_taylor_start(sim):
    q, qd = _moving_start(sim)
    sim.reset(q, qd)
    dt = sim.options.dt
    x, v = q.copy(), qd.copy()
    a_prev = None
    for n in range(4):
        sim.launch(1)
        a_now = sim.qdd.to_numpy()  # the accelerations this step evaluated at (x, v)
        psi, phi = sim.options.psi, sim.options.phi
        x_ref, v_ref = zhai_step(x, v, a_now, a_prev, dt, psi=psi, phi=phi, first=(n == 0))
        x, v = sim.q.to_numpy(), sim.qd.to_numpy()
        _assert_bitwise(x, x_ref, f"q after step {n + 1}")
        _assert_bitwise(v, v_ref, f"qd after step {n + 1}")
        # the A_{n-1} the next step needs is this step's A_n
        np.testing.assert_array_equal(sim.qdd_prev.to_numpy(), a_now, err_msg=f"qdd_prev after step {n + 1}")
        a_prev = a_now
    assert np.abs(x - q).max() > 1e-7  # the state moved
    world = sim.world.to_numpy()
    np.testing.assert_array_equal(world[:, L.WORLD_STEPS], 4.0)
    # time and distance: the same f64 sums as the kernel (t += dt, s += V dt per step)
    t_ref, s_ref = 0.0, np.full(2, START)
    for _ in range(4):
        t_ref += dt
        s_ref = s_ref + np.asarray(sim.speeds) * dt
    np.testing.assert_array_equal(world[:, L.WORLD_TIME], t_ref)
    np.testing.assert_array_equal(world[:, L.WORLD_DISTANCE], s_ref)
    assert np.all(world[:, L.WORLD_STATUS] == int(Status.OK))


def test_step_rule_first_step_is_keyed_on_the_world_not_the_launch(sim):
    """A second launch continues with psi = phi = 1/2 (the world's step count is > 0)."""
    q, qd = _moving_start(sim)
    sim.reset(q, qd)
    dt = sim.options.dt
    sim.launch(2)
    a1 = sim.qdd_prev.to_numpy()
    x1, v1 = sim.q.to_numpy(), sim.qd.to_numpy()
    sim.launch(1)
    a2 = sim.qdd.to_numpy()
    x_ref, v_ref = zhai_step(x1, v1, a2, a1, dt)
    _assert_bitwise(sim.q.to_numpy(), x_ref, "q after the third step")
    _assert_bitwise(sim.qd.to_numpy(), v_ref, "qd after the third step")


def test_step_rule_blow_up_stops_the_world_as_non_finite(sim):
    """A carbody sliding at 2e4 m/s (beyond the loop's |qd| < 1e4 bound) stops at its first step
    with NON_FINITE and an event at t = dt; the other world runs on."""
    q, qd = sim.initial_state()
    qd[0, D.BODY_BASE[D.BODY_CARBODY] + 0] = 2e4
    sim.reset(q, qd)
    sim.launch(3)
    world = sim.world.to_numpy()
    assert int(world[0, L.WORLD_STATUS]) == int(Status.NON_FINITE)
    assert world[0, L.WORLD_STEPS] == 1.0  # not stepped after the stop
    assert world[0, L.WORLD_EVENT_TIME] == sim.options.dt
    assert int(world[1, L.WORLD_STATUS]) == int(Status.OK) and world[1, L.WORLD_STEPS] == 3.0

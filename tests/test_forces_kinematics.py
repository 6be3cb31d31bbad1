"""Forces at a pose: rigid-body kinematics checked against closed forms, on both backends.

The Taichi-vs-NumPy comparisons of test_forces.py cannot see a bug both backends share (the
mutation run of issue 15 found two: the sign of the contact point's height in the moment arm and
the sign of the rail roll rate's velocity). These tests state the kinematics independently:

* Pure rolling of a centred, unyawed wheelset (contact directly below the axle, at radius R_c
  from it): xi_x = (V - Omega R_c) / V and xi_y = 0 exactly (the contact frame's t1 is x); the
  moment about the wheelset centre is (p - c) x F + M_z n with p the contact point the geometry
  reports and c = (0, y, dz + r0).
* A rail rolling at rate w about its pivot moves its material at the contact point with
  w e_x x (p - pivot) = (0, -w (z - z_p), w (y - y_p)); its angular velocity w e_x has no component
  along the contact normal n = (0, -sin d, cos d). So the same creepages and forces follow from that
  translation velocity given as the rail's velocity with no roll rate.

Tolerances: rounding (1e-12 of the creepages; 1e-9 relative of forces and moments, which pass
through Hertz/Kalker/SHE with condition numbers up to ~1e3, see test_forces.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from taichi_wr import types
from taichi_wr.forces import forces_at_pose
from taichi_wr.geometry import solve_static
from taichi_wr.layout import GRID_PIVOT_Q, GRID_PIVOT_Z
from taichi_wr.types import (
    MOT_CURVATURE, MOT_NCOL, MOT_SPEED, MOT_SPIN, RAIL_ROLL_RATE, RAIL_STATE_NCOL, RAIL_VY, RAIL_VZ,
    W_MX, W_MY, W_MZ,
)

from geometry_cases import manchester_model

V = 30.0
BACKENDS = ["taichi", "numpy"]


def _centred(model, approach=5e-5):
    st = solve_static(model, np.array([0.0]), 0.0)
    pose = np.array([[0.0, st.dz[0] - approach, st.roll[0], 0.0]])
    motion = np.zeros((1, MOT_NCOL))
    motion[0, MOT_SPEED] = V
    motion[0, MOT_SPIN] = V / model.layout.r0_mean
    return pose, motion


def _c1(res, k, col):
    return res.contact[0, k, int(res.side[0, k, types.S_C1]), col]


@pytest.mark.parametrize("backend", BACKENDS)
def test_pure_rolling_creepage_and_moment_arm(backend):
    model = manchester_model(600)
    pose, motion = _centred(model)
    res = forces_at_pose(model, pose, motion, np.zeros((1, 2, RAIL_STATE_NCOL)), backend=backend)
    omega = motion[0, MOT_SPIN]
    centre = np.array([0.0, pose[0, 0], pose[0, 1] + model.layout.r0_mean])
    for k in range(2):
        assert res.n_contacts[0, k] == 1
        radius = _c1(res, k, types.C_RADIUS)
        assert abs(pose[0, 2]) < 1e-12 and abs(_c1(res, k, types.C_X)) < 1e-15  # below the axle
        assert _c1(res, k, types.C_CREEP_X) == pytest.approx((V - omega * radius) / V, rel=0, abs=1e-12)
        assert _c1(res, k, types.C_CREEP_Y) == pytest.approx(0.0, abs=1e-12)
        p = np.array([_c1(res, k, types.C_X), _c1(res, k, types.C_Y), _c1(res, k, types.C_Z)])
        arm = p - centre
        assert arm[2] == pytest.approx(-radius, rel=1e-6)  # the contact is R_c below the axle
        force = np.array([_c1(res, k, c) for c in (types.C_FORCE_X, types.C_FORCE_Y, types.C_FORCE_Z)])
        delta = _c1(res, k, types.C_ANGLE)
        normal = np.array([0.0, -np.sin(delta), np.cos(delta)])
        expected = np.cross(arm, force) + _c1(res, k, types.C_SPIN_MOMENT) * normal
        got = res.wheel[0, k, [W_MX, W_MY, W_MZ]]
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-6 * np.abs(expected).max())


@pytest.mark.parametrize("backend", BACKENDS)
def test_rail_roll_rate_is_the_rigid_velocity_about_the_pivot(backend):
    model = manchester_model(600)
    pose, motion = _centred(model)
    rate = np.array([0.8, -0.5])  # rad/s, left and right rail
    rolling = np.zeros((1, 2, RAIL_STATE_NCOL))
    rolling[0, :, RAIL_ROLL_RATE] = rate
    a = forces_at_pose(model, pose, motion, rolling, backend=backend)
    moving = np.zeros((1, 2, RAIL_STATE_NCOL))
    for k, sign in enumerate((1.0, -1.0)):
        assert a.n_contacts[0, k] == 1
        y_p = sign * model.rail_grid[0, k, GRID_PIVOT_Q]
        z_p = model.rail_grid[0, k, GRID_PIVOT_Z]
        moving[0, k, RAIL_VY] = -rate[k] * (_c1(a, k, types.C_Z) - z_p)
        moving[0, k, RAIL_VZ] = rate[k] * (_c1(a, k, types.C_Y) - y_p)
    b = forces_at_pose(model, pose, motion, moving, backend=backend)
    for k in range(2):
        for col in (types.C_CREEP_X, types.C_CREEP_Y, types.C_SPIN):
            assert _c1(a, k, col) == pytest.approx(_c1(b, k, col), rel=1e-12, abs=1e-15), col
        assert abs(_c1(a, k, types.C_CREEP_Y)) > 1e-4  # the roll rate does move the rail sideways here
        for col in (types.C_FORCE_X, types.C_FORCE_Y, types.C_FORCE_Z):
            assert _c1(a, k, col) == pytest.approx(_c1(b, k, col), rel=1e-9, abs=1e-6), col


@pytest.mark.parametrize("backend", BACKENDS)
def test_creepages_on_a_curve_with_a_lateral_offset(backend):
    """A wheelset at y = 4 mm (rolled as the static solve gives) on a curve of radius 300 m: the
    track frame yaws at V kappa, the wheelset centre moves at V (1 - kappa y) (it is nearer the
    curve centre), so the wheel material at the contact point moves at v_c + omega x (p - c) with
    omega = Omega (0, cos roll, sin roll) + V kappa e_z; xi_x = that velocity's x / V (t1 = x at
    zero yaw) and the spin (omega . n) / V with n = (0, -sin d, cos d)."""
    model = manchester_model(600)
    y, kappa = 0.004, 1.0 / 300.0
    st = solve_static(model, np.array([y]), 0.0)
    pose = np.array([[y, st.dz[0] - 5e-5, st.roll[0], 0.0]])
    motion = np.zeros((1, MOT_NCOL))
    motion[0, MOT_SPEED] = V
    motion[0, MOT_SPIN] = V / model.layout.r0_mean
    motion[0, MOT_CURVATURE] = kappa
    res = forces_at_pose(model, pose, motion, np.zeros((1, 2, RAIL_STATE_NCOL)), backend=backend)
    roll, spin = pose[0, 2], motion[0, MOT_SPIN]
    omega = spin * np.array([0.0, np.cos(roll), np.sin(roll)]) + np.array([0.0, 0.0, V * kappa])
    centre = np.array([0.0, y, pose[0, 1] + model.layout.r0_mean])
    for k in range(2):
        assert res.n_contacts[0, k] >= 1
        arm = np.array([_c1(res, k, c) for c in (types.C_X, types.C_Y, types.C_Z)]) - centre
        v_point = np.array([V * (1.0 - kappa * y), 0.0, 0.0]) + np.cross(omega, arm)
        delta = _c1(res, k, types.C_ANGLE)
        normal = np.array([0.0, -np.sin(delta), np.cos(delta)])
        assert _c1(res, k, types.C_CREEP_X) == pytest.approx(v_point[0] / V, rel=0, abs=1e-12)
        assert _c1(res, k, types.C_SPIN) == pytest.approx(omega @ normal / V, rel=0, abs=1e-12)
    # the curve's terms are not negligible here: V kappa b0 / V = 2.5e-3, 2 kappa y = 2.7e-5 >> 1e-12

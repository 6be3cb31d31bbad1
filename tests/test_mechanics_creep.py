"""Creepages by the vector method, SHE saturation and projections (physics_reference.md 0, 2.3, 2.4, 7.2)."""

import numpy as np
import pytest

from taichi_wr.errors import ConfigError
from taichi_wr.mechanics import creep as cr
from taichi_wr.mechanics import kalker

_ROUND_OFF = 1e-12  # identities exact up to f64 round-off
_SHE_PRINTED = 5e-5  # SHE sample values printed with 4 decimals
_LINEARISATION = 1e-5  # closed forms vs vector method: neglected terms O(yaw^2/2) <= 5e-6 for |yaw| <= 3e-3

R0, B0, V = 0.43, 0.7465, 100 / 3.6


def _wheel_contact(side, radius, yaw=0.0):
    """Contact point below a wheel's rolling circle (tread), relative to the wheelset centre: (n, 3).

    side: +1 left / -1 right, (n,) or scalar; radius (n,) m; yaw (rad) turns the circle centre.
    """
    radius = np.atleast_1d(np.asarray(radius, dtype=float))
    side = np.broadcast_to(np.asarray(side, dtype=float), radius.shape)
    y = side * B0
    return np.stack([-np.sin(yaw) * y, np.cos(yaw) * y, -radius], axis=-1)


def test_she_sample_values_and_shape():
    u = np.array([0.5, 1.0, 2.0, 3.0, 4.0, 100.0])
    np.testing.assert_allclose(
        cr.she_saturation(u), [0.4213, 0.7037, 0.9630, 1.0, 1.0, 1.0], atol=_SHE_PRINTED, err_msg="SHE values"
    )
    grid = np.linspace(0.0, 5.0, 5001)
    f = cr.she_saturation(grid)
    assert np.all(np.diff(f) >= 0.0), "SHE is monotone"
    # Verification (closed form): f = u - u^2/3 + u^3/27 <= 1 exactly; 1e-15 is f64 round-off at f ~
    # 1. f(u)/u = 1 - u/3 + ... = 1 - 3e-9 at u = 1e-8, inside rtol 1e-7; at u = 3 the slope (1 -
    # u/3)^2 vanishes, so the finite difference over h = 1e-6 is round-off, eps / h ~ 2e-10 (measured), and a kink (C0
    # only) would give a slope of order 1 >> 1e-5.
    assert np.all(f <= 1.0 + 1e-15)
    np.testing.assert_allclose(cr.she_saturation(1e-8) / 1e-8, 1.0, rtol=1e-7, err_msg="initial slope 1")
    np.testing.assert_allclose(
        (cr.she_saturation(3.0) - cr.she_saturation(3.0 - 1e-6)) / 1e-6, 0.0, atol=1e-5, err_msg="C1 at u = 3"
    )


def test_saturation_bound_and_direction():
    rng = np.random.default_rng(7)
    n = 2000
    lin = rng.normal(0.0, 1.0, (n, 3)) * 10.0 ** rng.uniform(0, 6, (n, 1))
    lin[:5, :2] = 0.0  # zero tangential force: epsilon = 1
    N = rng.uniform(0.0, 1e5, n)
    N[5:10] = 0.0
    mu = 0.3
    sat, eps = cr.saturate_forces(lin, N, mu)
    assert np.all(np.hypot(sat[:, 0], sat[:, 1]) <= mu * N * (1 + 1e-12)), "|F| <= mu N"
    cross = sat[:, 0] * lin[:, 1] - sat[:, 1] * lin[:, 0]
    np.testing.assert_allclose(
        # Round-off: the 2-D cross product of two parallel vectors is a difference of products of
        # size |lin|^2 (up to 1e12 here); 1e-9 of that is far above f64 rounding and far below any
        # turned direction.
        cross, 0.0, atol=1e-9 * np.abs(lin[:, :2]).max() ** 2, err_msg="direction kept"
    )
    assert np.all(sat[:, 0] * lin[:, 0] >= 0.0) and np.all(sat[:, 1] * lin[:, 1] >= 0.0)
    np.testing.assert_allclose(sat[:, 2], eps * lin[:, 2], rtol=_ROUND_OFF, err_msg="M_z scaled the same way")
    np.testing.assert_array_equal(eps[:5], 1.0)
    np.testing.assert_array_equal(sat[5:10], 0.0)


def test_contact_frame_is_right_handed_and_signed():
    d = np.array([0.0, 0.03, 1.2, -1.2])
    t1, t2, n = cr.contact_frame(d)
    np.testing.assert_allclose(np.cross(t1, t2), n, atol=_ROUND_OFF, err_msg="t1 x t2 = n")
    # a left-rail flange contact (delta > 0) has its rail normal pointing to -y: the rail pushes the
    # left wheel toward the track centre
    force, _ = cr.contact_to_track(np.array([[0, 0, 1e4]] * 4, dtype=float), np.zeros(4), d)
    assert force[2, 1] < 0.0 and force[3, 1] > 0.0
    np.testing.assert_allclose(
        force[:, 2], 1e4 * np.cos(d), rtol=_ROUND_OFF, err_msg="vertical share N cos(delta)"
    )


def test_pure_rolling_in_curve():
    """Left curve R = 400 m: r_L = r0(1 - b0/R), r_R = r0(1 + b0/R) gives xi_x = 0 on both wheels."""
    R = 400.0
    dr = cr.pure_rolling_radius_difference(R0, B0, R)
    # Reference's precision: 2 b0 r0 / R = 1.60499e-3, printed with 4 significant digits (half a
    # unit of the last digit is 3e-4 relative).
    np.testing.assert_allclose(dr, 1.605e-3, rtol=5e-4, err_msg="Delta r = 2 b0 r0 / R")
    r = np.array([R0 - dr / 2, R0 + dr / 2])  # left (inner) wheel smaller
    side = np.array([1.0, -1.0])
    v, w = cr.wheelset_rigid_kinematics(
        np.full(2, V), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, V / R0, track_curvature=1.0 / R
    )
    contact = _wheel_contact(side, r)
    xi = cr.creepages(contact, np.zeros(2), v, w, np.full(2, V))
    np.testing.assert_allclose(xi[:, 0], 0.0, atol=_ROUND_OFF, err_msg="pure rolling: xi_x -> 0")
    # equal radii in the same curve: the inner (left) wheel slips backwards, xi_x = -b0/R < 0
    xi_eq = cr.creepages(_wheel_contact(side, np.full(2, R0)), np.zeros(2), v, w, np.full(2, V))
    # Closed form, exact up to round-off (1e-12: the vector method's cross products of O(1) and O(V)
    # terms).
    np.testing.assert_allclose(xi_eq[:, 0], [-B0 / R, B0 / R], rtol=1e-12, err_msg="xi_x = -/+ b0/R")


def test_offset_wheelset_centre_speed_in_curve():
    """A centre at lateral offset y of a frame turning at V/R moves at V (1 - y/R) (absolute)."""
    v, w = cr.wheelset_rigid_kinematics(
        np.array([V]), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, V / R0, lateral_position=-0.02, track_curvature=1 / 400.0
    )
    np.testing.assert_allclose(
        v[0], [V * (1 + 0.02 / 400.0), 0.0, 0.0], rtol=_ROUND_OFF, err_msg="centre velocity"
    )
    np.testing.assert_allclose(
        w[0], [0.0, V / R0, V / 400.0], rtol=_ROUND_OFF, err_msg="yaw rate of the frame"
    )


def test_sign_pins_tangent_track():
    r_big = R0 + 2e-3  # wheelset shifted left: larger left radius (conical tread)
    v, w = cr.wheelset_rigid_kinematics(np.array([V]), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, V / R0)
    xi = cr.creepages(_wheel_contact(1.0, np.array([r_big])), np.zeros(1), v, w, np.array([V]))
    assert xi[0, 0] < 0.0, "larger rolling radius: wheel surface faster backwards, xi_x < 0"
    # lateral velocity to the left: xi_y > 0, and the creep force on the wheel points right
    v, w = cr.wheelset_rigid_kinematics(np.array([V]), 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, V / R0)
    xi = cr.creepages(_wheel_contact(1.0, np.array([R0])), np.zeros(1), v, w, np.array([V]))
    # Closed forms, exact up to round-off; xi_y = -sin(psi) holds to 1e-9 (round-off of the rotated
    # O(V) velocities relative to the O(psi) result).
    np.testing.assert_allclose(xi[0, 1], 0.1 / V, rtol=1e-12, err_msg="xi_y = y'/V")
    # positive yaw (nose to the left) while running straight: xi_y = -psi (r = r0)
    v, w = cr.wheelset_rigid_kinematics(np.array([V]), 0.0, 0.0, 2e-3, 0.0, 0.0, 0.0, V / R0)
    xi = cr.creepages(_wheel_contact(1.0, np.array([R0]), yaw=2e-3), np.zeros(1), v, w, np.array([V]))
    np.testing.assert_allclose(xi[0, 1], -np.sin(2e-3), rtol=1e-9, err_msg="xi_y = -psi")
    # spin at a left flange contact (delta > 0) is negative, at a right flange positive
    d = np.array([1.2, -1.2])
    xi = cr.creepages(
        _wheel_contact(np.array([1.0, -1.0]), np.full(2, R0)),
        d,
        *cr.wheelset_rigid_kinematics(np.full(2, V), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, V / R0),
        np.full(2, V),
    )
    # Closed form, exact up to round-off.
    np.testing.assert_allclose(xi[:, 2], -np.sin(d) / R0, rtol=1e-12, err_msg="phi = -sin(delta)/r0")


@pytest.mark.parametrize("curvature", [0.0, 1 / 400.0, -1 / 650.0])
def test_vector_method_against_closed_forms(curvature):
    rng = np.random.default_rng(11)
    n = 40
    side = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    r = R0 + rng.uniform(-4e-3, 4e-3, n)
    delta = side * rng.uniform(0.0, 0.08, n)  # tread contacts
    y_dot = rng.normal(0, 0.05, n)
    yaw = rng.normal(0, 1e-3, n)
    yaw_rate = rng.normal(0, 0.02, n)
    roll_rate = rng.normal(0, 0.01, n)
    Vn = np.full(n, V)
    v, w = cr.wheelset_rigid_kinematics(
        Vn, y_dot, 0.0, yaw, yaw_rate, 0.0, roll_rate, V / R0, track_curvature=curvature
    )
    # the contact point stays below the rolling circle
    contact = np.stack([np.zeros(n), side * B0, -r], axis=-1)
    xi = cr.creepages(contact, delta, v, w, Vn)
    closed = cr.creepages_linearised(side, Vn, r, R0, B0, delta, y_dot, yaw, yaw_rate, roll_rate, curvature)
    # xi_y: the vector method adds the vertical relative velocity share
    # side b0 (roll' - Omega yaw) sin(delta)
    vertical = side * B0 * (roll_rate - (V / R0) * yaw) * np.sin(delta) / V
    np.testing.assert_allclose(xi[:, 0], closed[:, 0], atol=_LINEARISATION, err_msg="xi_x closed form")
    np.testing.assert_allclose(
        xi[:, 1], closed[:, 1] + vertical, atol=_LINEARISATION, err_msg="xi_y closed form"
    )
    np.testing.assert_allclose(xi[:, 2], closed[:, 2], atol=_LINEARISATION, err_msg="spin closed form")


def test_rail_motion_enters_relative_velocity():
    v, w = cr.wheelset_rigid_kinematics(np.array([V]), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, V / R0)
    contact = _wheel_contact(1.0, np.array([R0]))
    rail_v = np.array([[0.0, 0.05, 0.0]])
    rail_w = np.array([[0.0, 0.0, 0.3]])
    xi = cr.creepages(contact, np.zeros(1), v, w, np.array([V]), rail_v, rail_w)
    np.testing.assert_allclose(
        # Closed form, exact up to round-off.
        xi[0, 1:], [-0.05 / V, -0.3 / V], rtol=1e-12, err_msg="rail velocities subtract"
    )


def test_projections_roundtrip():
    rng = np.random.default_rng(5)
    n = 20
    yaw, roll = rng.normal(0, 0.01, n), rng.normal(0, 0.01, n)
    vec = rng.normal(0, 1, (n, 3))
    rot = cr.wheelset_axes(yaw, roll)
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", rot, cr.track_to_wheelset(vec, yaw, roll)),
        vec,
        atol=_ROUND_OFF,
        err_msg="R R^T = I",
    )
    np.testing.assert_allclose(
        rot[:, :, 1],
        np.stack([-np.cos(roll) * np.sin(yaw), np.cos(roll) * np.cos(yaw), np.sin(roll)], -1),
        atol=_ROUND_OFF,
        err_msg="axle direction cosines of method.md eq 3",
    )
    force = rng.normal(0, 1e4, (n, 3))
    point = rng.normal(0, 0.5, (n, 3))
    moment = cr.moment_about_centre(point, force, np.zeros((n, 3)))
    # Round-off: (r x F) . F is a sum of products of size |r| |F|^2 ~ 0.5 x 1e8 = 5e7; 1e-6 absolute
    # is ~1e-14 of it.
    np.testing.assert_allclose(np.sum(moment * force, -1), 0.0, atol=1e-6, err_msg="r x F is normal to F")


def test_parameter_and_input_validation():
    with pytest.raises(ConfigError, match="friction_coefficient"):
        cr.ContactParameters(friction_coefficient=-0.1)
    with pytest.raises(ConfigError, match="kalker_factor"):
        cr.ContactParameters(kalker_factor=0.0)
    with pytest.raises(ConfigError, match="poisson_ratio"):
        cr.ContactParameters(poisson_ratio=0.7)
    base = {
        "normal_approach": np.zeros(2),
        "rolling_radius": np.full(2, 0.43),
        "contact_angle": np.zeros(2),
        "wheel_curvature": np.zeros(2),
        "rail_curvature": np.full(2, 3.3),
        "contact_point": np.zeros((2, 3)),
        "wheel_velocity": np.zeros((2, 3)),
        "wheel_angular_velocity": np.zeros((2, 3)),
        "reference_speed": np.full(2, V),
    }
    cr.prepare_inputs(base)
    with pytest.raises(ConfigError, match="exactly one"):
        cr.prepare_inputs({**base, "normal_force": np.ones(2)})
    with pytest.raises(ConfigError, match="contact_point"):
        cr.prepare_inputs({**base, "contact_point": np.zeros((3, 3))})
    with pytest.raises(ConfigError, match="reference_speed"):
        cr.prepare_inputs({k: v for k, v in base.items() if k != "reference_speed"})
    with pytest.raises(ConfigError, match="rolling_radius"):
        cr.prepare_inputs({**base, "rolling_radius": np.array([0.43, np.nan])})
    with pytest.raises(ConfigError, match="hertz"):
        cr.evaluate_contacts_numpy(base, hertz="fast")


def _two_circle_overlap(approach, delta, rail_radius, wheel_radius):
    """Vertical overlap of a wheel circle on a rail circle whose normal approach is ``approach``.

    Rail head: circle of rail_radius about the origin (y, z); wheel profile: circle of wheel_radius
    whose centre lies along the rail normal n = (-sin delta, cos delta) at rail_radius + wheel_radius -
    approach (so the normal approach is exact by construction). Returns -min_y (z_wheel - z_rail).
    """
    from scipy.optimize import minimize_scalar

    n = np.array([-np.sin(delta), np.cos(delta)])
    centre = (rail_radius + wheel_radius - approach) * n
    y0 = rail_radius * n[0]

    def gap(y):
        return centre[1] - np.sqrt(wheel_radius**2 - (y - centre[0]) ** 2) - np.sqrt(rail_radius**2 - y**2)

    res = minimize_scalar(gap, bracket=(y0 - 1e-3, y0, y0 + 1e-3), tol=1e-14)
    return -res.fun


def test_normal_approach_from_vertical_overlap():
    """overlap cos(delta): exact for a plane (cone) on a circle, first order for two circles."""
    # plane on a circle: min_y of the vertical gap is (d - rho)/cos(delta) in closed form
    delta = np.array([0.0, 0.05, -0.4, 1.13])
    rho, d = 0.013, 0.013 - 1e-4
    overlap = (rho - d) / np.cos(delta)
    np.testing.assert_allclose(
        cr.normal_approach_from_vertical_overlap(overlap, delta), rho - d, rtol=_ROUND_OFF, err_msg="plane"
    )
    # two circles (13 mm rail, 20 mm wheel flange radius, 65 deg): the error falls like h^2
    errors = []
    for h in (1e-4, 5e-5, 2.5e-5):
        ov = _two_circle_overlap(h, 1.13, 0.013, 0.02)
        errors.append(abs(cr.normal_approach_from_vertical_overlap(ov, 1.13) / h - 1.0))
    # bound: relative error <= h (k_wheel + k_rail) (measured 0.53 h (k_w + k_r))
    assert errors[0] <= 1e-4 * (1 / 0.013 + 1 / 0.02), errors
    for coarse, fine in zip(errors[:-1], errors[1:]):
        # The method's order (physics): halving h halves a first-order error; 2 % allows the O(h^2)
        # remainder (measured 1.987 and 1.993).
        np.testing.assert_allclose(coarse / fine, 2.0, rtol=0.02, err_msg="first order: relative error ~ h")
    # broadcasting, no-contact values kept, and errors naming the key
    out = cr.normal_approach_from_vertical_overlap(np.array([[-1e-4], [2e-4]]), np.array([0.0, 0.5]))
    expected = [[-1e-4, -1e-4 * np.cos(0.5)], [2e-4, 2e-4 * np.cos(0.5)]]
    np.testing.assert_allclose(out, expected, rtol=_ROUND_OFF, err_msg="broadcast")
    with pytest.raises(ConfigError, match="contact_angle"):
        cr.normal_approach_from_vertical_overlap(1e-4, 0.5 * np.pi)
    with pytest.raises(ConfigError, match="vertical_overlap"):
        cr.normal_approach_from_vertical_overlap(np.nan, 0.1)
    with pytest.raises(ConfigError, match="vertical_overlap, contact_angle"):
        cr.normal_approach_from_vertical_overlap(np.zeros(2), np.zeros(3))


def test_flange_saturation_is_spin_dominated():
    """docs/mechanics.md (known limit): pure spin at a 65 deg flange contact with r = r0 = 0.45 m.

    The linear spin force f23 phi is 6.3 mu N with r/cos(delta) (2.7 mu N with r) at any load, since
    f23 ~ (ab)^1.5 ~ N: the SHE saturation is spin-dominated.
    """
    r0, V = 0.45, 20.0
    ratio = {}
    for effective in (True, False):
        params = cr.ContactParameters(effective_rolling_radius=effective)
        inputs = {
            "normal_force": np.array([30e3, 60e3]),
            "rolling_radius": np.full(2, r0),
            "contact_angle": np.full(2, np.deg2rad(65.0)),
            "wheel_curvature": np.zeros(2),
            "rail_curvature": np.full(2, 1 / 0.013),
            "contact_point": np.tile([0.0, 0.75, -r0], (2, 1)),
            "wheel_velocity": np.tile([V, 0.0, 0.0], (2, 1)),
            "wheel_angular_velocity": np.tile([0.0, V / r0, 0.0], (2, 1)),
            "reference_speed": np.full(2, V),
        }
        out = cr.evaluate_contacts_numpy(inputs, params)
        linear = kalker.linear_creep_forces(
            out["creepage"], out["a"], out["b"], out["kalker"], params.shear_modulus
        )
        limit = params.friction_coefficient * out["normal_force"]
        ratio[effective] = np.abs(linear[:, 1]) / limit
        np.testing.assert_allclose(
            # Identity (the same formula recomposed): round-off only.
            out["force_contact"][:, 1], limit * cr.she_saturation(ratio[effective]), rtol=1e-12
        )
    # Regression pin: docs/mechanics.md's printed ratios (3 significant digits: half a unit is 8e-4
    # and 1.9e-3 relative), which were computed with this module; not an independent reference.
    np.testing.assert_allclose(ratio[True], 6.32, rtol=1e-3, err_msg="f23 phi / (mu N), r/cos(delta)")
    np.testing.assert_allclose(ratio[False], 2.67, rtol=2e-3, err_msg="f23 phi / (mu N), r")

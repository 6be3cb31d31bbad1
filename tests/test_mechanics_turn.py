"""Running backwards: a wheelset turned by 180 deg about z gets the rotated contact forces (issue 14).

The turn maps every track-axis input vector v to Rz(pi) v = (-v_x, -v_y, v_z), the contact angle to
-delta (the rail normal (0, -sin d, cos d) turns into (0, sin d, cos d)), the signed reference speed V
to -V and the wheelset yaw to yaw + pi (roll, radii and curvatures are unchanged). The contact frame
follows the rolling direction (t1 = sign(V) e_x, t2 = n x t1), so every output on the contact axes or
the wheelset axes is unchanged and every track-axis output is rotated.
"""

import numpy as np
import pytest
from test_mechanics_kernels import _random_contacts

from taichi_wr.mechanics import OUTPUT_KEYS, evaluate_contacts_numpy, evaluate_contacts_taichi
from taichi_wr.mechanics import creep as cr

TURN = np.diag([-1.0, -1.0, 1.0])  # Rz(pi), exact
_TRACK_AXES = ("force_track", "moment_track", "moment_centre_track")
_VECTOR_INPUTS = (
    "contact_point",
    "wheel_velocity",
    "wheel_angular_velocity",
    "rail_velocity",
    "rail_angular_velocity",
)
# The turn is exact except cos/sin(yaw + pi) = -cos/-sin(yaw) (round-off 1e-16) in the wheelset
# projections, and the order of f64 operations: relative to each output's largest magnitude
_TURN_TOLERANCE = 1e-12


def _turned(inputs):
    out = dict(inputs)
    for key in _VECTOR_INPUTS:
        if key in inputs:
            out[key] = np.asarray(inputs[key]) @ TURN.T
    out["contact_angle"] = -np.asarray(inputs["contact_angle"])
    out["reference_speed"] = -np.asarray(inputs["reference_speed"])
    out["wheelset_yaw"] = np.asarray(inputs["wheelset_yaw"]) + np.pi
    return out


@pytest.mark.parametrize("backend", ["numpy", "taichi"])
@pytest.mark.parametrize("normal", ["normal_approach", "normal_force"])
def test_turned_wheelset_gets_rotated_outputs(backend, normal):
    evaluate = evaluate_contacts_numpy if backend == "numpy" else evaluate_contacts_taichi
    inputs = _random_contacts(3000, seed=33, normal=normal)
    forward = evaluate(inputs)
    turned = evaluate(_turned(inputs))
    assert np.all(np.asarray(inputs["reference_speed"]) >= 0.0), "the forward set runs forwards"
    assert np.mean(np.abs(forward["creepage"][:, 2]) > 1.0) > 0.2, "the set must contain spinning flanges"
    for key in OUTPUT_KEYS:
        ref = np.asarray(forward[key], dtype=np.float64)
        if key in _TRACK_AXES:
            ref = ref @ TURN.T
        got = np.asarray(turned[key], dtype=np.float64)
        assert not np.any(np.isnan(got)), key
        scale = max(float(np.max(np.abs(ref))), 1e-300)
        np.testing.assert_allclose(
            got, ref, rtol=0, atol=_TURN_TOLERANCE * scale, err_msg=f"{key}: turned vs rotated forward"
        )


def test_backward_frame():
    """The frame turns with the rolling direction; forward it is the fixed frame bit for bit."""
    d = np.array([0.0, 0.4, -1.1])
    t1, t2, n = cr.contact_frame(d, -1.0)
    np.testing.assert_array_equal(t1, [[-1.0, 0.0, 0.0]] * 3)
    # Unit vectors: round-off only (1e-15).
    np.testing.assert_allclose(np.cross(t1, t2), n, atol=1e-15, err_msg="t1 x t2 = n backwards too")
    np.testing.assert_allclose(np.cross(n, t1), t2, atol=1e-15, err_msg="t2 = n x t1")
    for a, b in zip(cr.contact_frame(d), cr.contact_frame(d, np.ones(3))):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(cr.rolling_direction([-2.0, -0.0, 0.0, 3.0]), [-1.0, 1.0, 1.0, 1.0])


@pytest.mark.parametrize("backend", ["numpy", "taichi"])
def test_issue_14_case(backend):
    """Issue 14's case: left flange, N = 30 kN, r = r0 = 0.45 m, 65 deg, 13 mm rail, mu = 0.3.

    Forward the spin saturates F_y at +mu N = 9 kN; turned by 180 deg and running backwards the wheel
    must get diag(-1, -1, 1) F_forward = (0, 23386, 20835) N (before the fix: (0, 30993, 4522) N).
    """
    evaluate = evaluate_contacts_numpy if backend == "numpy" else evaluate_contacts_taichi
    r0 = 0.45
    base = {
        "normal_force": np.array([30e3]),
        "rolling_radius": np.array([r0]),
        "contact_angle": np.array([np.deg2rad(65.0)]),
        "wheel_curvature": np.array([0.0]),
        "rail_curvature": np.array([1 / 0.013]),
        "contact_point": np.array([[0.0, 0.75, -r0]]),
        "wheel_velocity": np.array([[20.0, 0.0, 0.0]]),
        "wheel_angular_velocity": np.array([[0.0, 20.0 / r0, 0.0]]),
        "reference_speed": np.array([20.0]),
        "wheelset_yaw": np.zeros(1),
    }
    fwd = evaluate(base)
    back = evaluate(_turned(base))
    # Closed forms (pure spin; F_y saturated at mu N): round-off only. back vs fwd contact forces:
    # the turn is exact up to cos/sin(yaw + pi) round-off, 1e-9 N of 3e4 N. The track forces are
    # issue 14's printed values (to 1 N: half a unit, 0.5 N).
    np.testing.assert_allclose(fwd["creepage"][0], [0.0, 0.0, -np.sin(np.deg2rad(65.0)) / r0], atol=1e-12)
    np.testing.assert_allclose(fwd["force_contact"][0, 1:], [9000.0, 30e3], rtol=1e-12, err_msg="F_y = mu N")
    np.testing.assert_allclose(back["force_contact"], fwd["force_contact"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(back["force_track"][0], [0.0, 23386.0, 20835.0], rtol=0, atol=0.5)
    np.testing.assert_allclose(back["force_track"], fwd["force_track"] @ TURN.T, rtol=1e-12, atol=1e-9)

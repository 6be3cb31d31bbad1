"""The route: clothoid and cant-ramp geometry against closed forms (physics_reference 4), signs,
the equilibrium-cant numbers, strict configuration, and the Taichi table lookup against NumPy."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.special import fresnel

from taichi_wr.errors import ConfigError
from taichi_wr.track import (
    ROUTE_TABLE_DS,
    Route,
    RouteConfig,
    equilibrium_cant_mm,
    equilibrium_speed_kmh,
    route_sample_taichi,
    route_table,
    unbalanced_acceleration,
)

R, LT, T0 = 400.0, 90.0, 20.0  # defaults: radius, transition length, tangent before the curve
# Same piecewise-linear values in both; only rounding of s / ds and of the interpolation differs
_TABLE_TOLERANCE = 1e-12  # relative to each column's largest magnitude
_LENGTH_KEYS = ["tangent_in_m", "transition_m", "arc_m", "transition_out_m", "tangent_out_m"]
_ALL_LENGTHS_ZERO = dict.fromkeys(_LENGTH_KEYS, 0.0)


def test_defaults_fit_the_papers_run_in_300_m():
    c = RouteConfig()
    assert (c.direction, c.radius_m, c.cant_mm, c.rail_centre_distance_m) == ("left", 400.0, 120.0, 1.5)
    assert c.tangent_in_m + c.transition_m + c.arc_m == 300.0
    assert c.exit_transition_m == c.transition_m
    # ramp gradient rule 1:(9 V) at 80 km/h (physics_reference 4): L >= 9 * 80 * h[m] = 86.4 m
    assert c.transition_m >= 9 * 80 * c.cant_mm / 1000.0
    assert Route(c).length == 410.0


def test_clothoid_curvature_linear_and_heading_quadratic():
    r = Route()
    u = np.linspace(0.0, LT, 181)
    s = T0 + u
    # Closed forms of the clothoid (linear curvature, quadratic heading): round-off only.
    np.testing.assert_allclose(r.curvature(s), u / (R * LT), rtol=1e-14, atol=1e-18)
    np.testing.assert_allclose(r.dcurvature_ds(s[:-1]), 1.0 / (R * LT), rtol=1e-15)
    np.testing.assert_allclose(r.heading(s), u * u / (2.0 * R * LT), rtol=1e-14, atol=1e-18)
    # arc, exit clothoid (curvature back to 0), tangent
    np.testing.assert_allclose(r.curvature(np.linspace(110.0, 300.0, 50)), 1.0 / R, rtol=1e-15)
    exit_u = np.linspace(0.0, LT, 37)
    np.testing.assert_allclose(r.curvature(300.0 + exit_u), (LT - exit_u) / (R * LT), rtol=1e-13, atol=1e-17)
    assert r.dcurvature_ds(350.0) == pytest.approx(-1.0 / (R * LT), rel=1e-15)
    assert r.curvature(400.0) == 0.0 and r.dcurvature_ds(400.0) == 0.0
    # total heading change: half of each transition plus the arc, over R
    assert r.heading(r.length) == pytest.approx((LT / 2 + 190.0 + LT / 2) / R, rel=1e-15)


def test_position_against_the_fresnel_clothoid_and_the_circle():
    r = Route()
    u = np.linspace(0.0, LT, 31)
    a = math.sqrt(math.pi * R * LT)  # clothoid x = a C(u/a), y = a S(u/a) (scipy: fresnel -> (S, C))
    S, C = fresnel(u / a)
    x, y = r.position(T0 + u)
    np.testing.assert_allclose(x, T0 + a * C, rtol=0, atol=1e-10)
    np.testing.assert_allclose(y, a * S, rtol=0, atol=1e-10)
    x, y = r.position(np.linspace(-10.0, T0, 7))  # tangent (and its extension before s = 0)
    np.testing.assert_allclose(x, np.linspace(-10.0, T0, 7), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(y, 0.0)
    # the arc lies on a circle of radius R around a centre shifted by p from y = R
    x1, y1 = r.position(T0 + LT)
    psi1 = r.heading(T0 + LT)
    cx, cy = x1 - R * math.sin(psi1), y1 + R * math.cos(psi1)
    xa, ya = r.position(np.linspace(T0 + LT, 300.0, 41))
    # The arc's points on its circle: positions come from 24-node Gauss-Legendre per piece, exact
    # to rounding (route.py); 1e-9 m over ~300 m is round-off with room. The next lines bound each
    # closed form by its next series term (physics).
    np.testing.assert_allclose(np.hypot(xa - cx, ya - cy), R, rtol=0, atol=1e-9)
    # shift p ~ L^2/(24 R): the closed form is good to its next term L^4/(2688 R^3) (3.8e-4 m here)
    p = cy - R
    assert abs(p - LT**2 / (24 * R)) < 1.05 * LT**4 / (2688 * R**3)
    assert p == pytest.approx(LT**2 / (24 * R) - LT**4 / (2688 * R**3), abs=2 * LT**6 / (506880 * R**5))
    # the arc's centre sits about L/2 after the start of the transition
    assert cx - T0 == pytest.approx(LT / 2 - LT**3 / (240 * R**2), abs=1e-5)
    # lateral offset at the end of the clothoid ~ L^2/(6R)
    assert abs(y1 - LT**2 / (6 * R)) < 1.05 * LT**4 / (336 * R**3)


def test_cant_ramp_linear_and_sign_conventions():
    r = Route()
    phi_c = math.asin(0.120 / 1.5)
    u = np.linspace(0.0, LT, 91)
    # left curve: right (outer) rail high -> the track frame rolls negatively about +x
    # Closed forms (linear ramp in the angle): round-off only.
    np.testing.assert_allclose(r.cant_angle(T0 + u), -phi_c * u / LT, rtol=1e-14, atol=1e-18)
    np.testing.assert_allclose(r.dcant_ds(T0 + u[:-1]), -phi_c / LT, rtol=1e-15)
    assert r.cant_angle(200.0) == pytest.approx(-phi_c, rel=1e-15) and r.curvature(200.0) == 1.0 / R
    assert r.cant_height_m(200.0) == pytest.approx(0.120, rel=1e-14)
    assert r.dcant_ds(350.0) == pytest.approx(phi_c / LT, rel=1e-15)
    # the ramp is linear in the angle; the height differs from a straight ramp by < 0.05 mm
    h = r.cant_height_m(T0 + u)
    assert np.max(np.abs(h - 0.120 * u / LT)) < 1.5 * phi_c**3 / (9 * math.sqrt(3)) < 5e-5
    right = Route(RouteConfig(direction="right"))
    assert right.cant_angle(200.0) > 0.0 and right.curvature(200.0) == -1.0 / R


def test_left_and_right_curves_mirror():
    left, right = Route(), Route(RouteConfig(direction="right"))
    s = np.linspace(-20.0, 450.0, 941)
    for name in ("curvature", "cant_angle", "dcant_ds", "dcurvature_ds", "heading"):
        np.testing.assert_array_equal(getattr(right, name)(s), -getattr(left, name)(s), err_msg=name)
    np.testing.assert_array_equal(right.cant_height_m(s), left.cant_height_m(s))
    (xl, yl), (xr, yr) = left.position(s), right.position(s)
    # Mirror images: the same quadrature with the heading's sign flipped, round-off of positions
    # ~400 m (1e-12).
    np.testing.assert_allclose(xr, xl, rtol=0, atol=1e-12)
    np.testing.assert_allclose(yr, -yl, rtol=0, atol=1e-12)
    assert yl[-1] > 50.0  # a left curve turns toward +y


def test_constant_extrapolation_and_a_route_that_ends_on_the_arc():
    r = Route()
    for s in (-50.0, -1e-9, 410.0, 500.0):
        assert r.curvature(s) == 0.0 and r.cant_angle(s) == 0.0
        assert r.dcant_ds(s) == 0.0 and r.dcurvature_ds(s) == 0.0
    assert r.heading(500.0) == r.heading(410.0)
    arc_end = Route(RouteConfig(arc_m=190.0, transition_out_m=0.0, tangent_out_m=0.0))
    assert arc_end.length == 300.0
    assert arc_end.curvature(400.0) == 1.0 / R and arc_end.cant_angle(400.0) == r.cant_angle(200.0)
    assert arc_end.dcant_ds(400.0) == 0.0
    # starts on the arc
    on_arc = Route(RouteConfig(tangent_in_m=0.0, transition_m=0.0, arc_m=50.0, transition_out_m=LT))
    assert on_arc.curvature(-5.0) == 1.0 / R and on_arc.curvature(49.0) == 1.0 / R
    assert on_arc.curvature(50.0 + LT) == 0.0


def test_vectorised_shapes():
    r = Route()
    s = np.linspace(0.0, 400.0, 24).reshape(2, 3, 4)
    for name in ("curvature", "cant_angle", "dcant_ds", "dcurvature_ds", "heading", "cant_height_m"):
        assert getattr(r, name)(s).shape == (2, 3, 4), name
    x, y = r.position(s)
    assert x.shape == y.shape == (2, 3, 4)
    assert np.ndim(r.curvature(5.0)) == 0


def test_equilibrium_cant_and_unbalanced_acceleration():
    # physics_reference 4, R = 400 m
    # Reference's precision: physics_reference 4 prints these with 1 decimal (half a unit 0.05) or
    # to the mm (0.5); the 11.8 rule is 1500 / (3.6^2 9.81) = 11.798 rounded (2e-4 relative).
    assert equilibrium_cant_mm(80.0, 400.0) == pytest.approx(188.8, abs=0.05)
    assert equilibrium_cant_mm(100.0, 400.0) == pytest.approx(295.0, abs=0.5)
    assert equilibrium_cant_mm(80.0, 400.0) - 120.0 == pytest.approx(69.0, abs=0.5)  # deficiency
    assert unbalanced_acceleration(80.0, 400.0, 120.0) == pytest.approx(0.45, abs=0.005)
    assert unbalanced_acceleration(100.0, 400.0, 120.0) == pytest.approx(1.14, abs=0.005)  # 7.3 item 6
    assert equilibrium_cant_mm(100.0, 400.0) - 150.0 == pytest.approx(145.0, abs=0.5)
    assert equilibrium_speed_kmh(120.0, 400.0) == pytest.approx(63.8, abs=0.05)
    # the 11.8 rule of thumb and a_u = 0 at equilibrium
    assert equilibrium_cant_mm(90.0, 300.0) == pytest.approx(11.8 * 90.0**2 / 300.0, rel=5e-4)
    h_eq = equilibrium_cant_mm(80.0, 400.0)
    assert unbalanced_acceleration(80.0, 400.0, h_eq) == pytest.approx(0.0, abs=1e-12)
    speeds = np.array([80.0, 100.0])
    # Closed form h = s0 V^2 / (g R) evaluated by hand to 2 decimals (188.772, 294.956): half a
    # unit, 0.005 mm.
    np.testing.assert_allclose(equilibrium_cant_mm(speeds, 400.0), [188.77, 294.96], atol=0.005)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"direction": "up"}, "route.direction"),
        ({"radius_m": -400.0}, "route.radius_m"),
        ({"radius_m": 0.0}, "route.radius_m"),
        ({"radius_m": float("nan")}, "route.radius_m"),
        ({"radius_m": True}, "route.radius_m"),
        ({"cant_mm": -1.0}, "route.cant_mm"),
        ({"cant_mm": 1500.0}, "route.cant_mm"),
        ({"cant_mm": "120"}, "route.cant_mm"),
        ({"tangent_in_m": -1.0}, "route.tangent_in_m"),
        ({"transition_m": 0.0}, "route.transition_m"),
        ({"arc_m": -5.0}, "route.arc_m"),
        ({"transition_out_m": -2.0}, "route.transition_out_m"),
        ({"transition_out_m": 0.0}, "route.transition_out_m"),
        ({"tangent_in_m": 0.0, "transition_m": 0.0}, "route.transition_out_m"),
        ({"tangent_out_m": float("inf")}, "route.tangent_out_m"),
        ({"rail_centre_distance_m": 0.0}, "route.rail_centre_distance_m"),
        (_ALL_LENGTHS_ZERO, "route"),
    ],
)
def test_bad_config_errors_name_the_key(kwargs, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        RouteConfig(**kwargs)


def test_config_is_frozen_and_strict():
    c = RouteConfig(radius_m=300)  # an int is accepted and stored as float
    assert isinstance(c.radius_m, float)
    with pytest.raises(AttributeError):
        c.radius_m = 500.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        RouteConfig(radius=400.0)  # type: ignore[call-arg]


def test_route_table_nodes_and_ds_check():
    r = Route()
    table, ds = route_table(r)
    assert ds == ROUTE_TABLE_DS and table.shape == (8201, 4)
    s = np.arange(table.shape[0]) * ds
    np.testing.assert_array_equal(table[:, 0], r.curvature(s))
    np.testing.assert_array_equal(table[:, 1], r.cant_angle(s))
    assert table[-1, 2] == 0.0 and table[-1, 3] == 0.0
    assert route_table(r, 2.5)[0].shape == (165, 4)  # 2.5 m divides 20, 90, 190
    with pytest.raises(ConfigError, match="ds"):
        route_table(r, 0.3)  # 20 / 0.3 is not an integer: a knot would fall inside a cell
    with pytest.raises(ConfigError, match="ds"):
        route_table(r, 0.0)


@pytest.mark.parametrize("direction", ["left", "right"])
def test_taichi_lookup_equals_numpy(direction):
    r = Route(RouteConfig(direction=direction))
    table, ds = route_table(r)
    rng = np.random.default_rng(4)
    s = np.concatenate([rng.uniform(-30.0, r.length + 30.0, 20000), np.arange(0.0, r.length, 0.731)])
    knots = r.knots
    away = np.min(np.abs(s[:, None] - knots[None, :]), axis=1) > 1e-9  # rates are one-sided at knots
    s = s[away]
    got = route_sample_taichi(table, ds, s)
    ref = np.stack([r.curvature(s), r.cant_angle(s), r.dcant_ds(s), r.dcurvature_ds(s)], axis=-1)
    scale = np.max(np.abs(ref), axis=0)
    for c, name in enumerate(("curvature", "cant", "dcant_ds", "dcurvature_ds")):
        atol = _TABLE_TOLERANCE * scale[c]
        np.testing.assert_allclose(got[:, c], ref[:, c], rtol=0, atol=atol, err_msg=name)
    # values (continuous) agree at the knots too; beyond the ends the lookup is clamped
    at = route_sample_taichi(table, ds, np.concatenate([knots, [-100.0, 1e4]]))
    s_at = np.concatenate([knots, [-100.0, 1e4]])
    np.testing.assert_allclose(at[:, 0], r.curvature(s_at), rtol=0, atol=_TABLE_TOLERANCE * scale[0])
    np.testing.assert_allclose(at[:, 1], r.cant_angle(s_at), rtol=0, atol=_TABLE_TOLERANCE * scale[1])
    np.testing.assert_array_equal(at[-2:, 2:], 0.0)


def test_importing_track_does_not_import_taichi():
    code = "import sys, taichi_wr.track; assert 'taichi' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_stacked_route_tables_look_up_each_route():
    """route_tables stacks R routes (R, N, 4), padding the shorter with its last row; the lookup of
    route r equals route r's own NumPy functions (a fleet's worlds on different curves), and
    beyond a padded route's end the values are those of its last node."""
    from taichi_wr.track.route import route_tables  # noqa: PLC0415

    routes = [Route(RouteConfig(radius_m=300.0, cant_mm=100.0)),
              Route(RouteConfig(direction="right", radius_m=800.0, cant_mm=60.0, arc_m=90.0))]
    tables, ds = route_tables(routes)
    assert tables.shape == (2, route_table(routes[0])[0].shape[0], 4)
    rng = np.random.default_rng(5)
    for k, r in enumerate(routes):
        s = rng.uniform(0.0, r.length, 5000)
        s = s[np.min(np.abs(s[:, None] - r.knots[None, :]), axis=1) > 1e-9]
        got = route_sample_taichi(tables, ds, s, route=k)
        ref = np.stack([r.curvature(s), r.cant_angle(s), r.dcant_ds(s), r.dcurvature_ds(s)], axis=-1)
        scale = np.max(np.abs(ref), axis=0)
        np.testing.assert_allclose(got, ref, rtol=0, atol=_TABLE_TOLERANCE * scale.max())
    beyond = route_sample_taichi(tables, ds, np.array([routes[1].length + 5.0, 1e4]), route=1)
    np.testing.assert_array_equal(beyond[:, :2], np.broadcast_to(route_table(routes[1])[0][-1, :2], (2, 2)))
    np.testing.assert_array_equal(beyond[:, 2:], 0.0)

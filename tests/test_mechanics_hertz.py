"""Hertz normal contact against the closed-form and published cases of physics_reference.md 1 and 7.1."""

import numpy as np
import pytest

from taichi_wr.errors import ConfigError
from taichi_wr.mechanics import hertz as hz

_AXES_TOLERANCE = 1e-3  # physics_reference.md 7.1: 0.1 % on the semi-axes and the approach
_PRESSURE_TOLERANCE = 2e-3  # physics_reference.md 7.1: 0.2 % on p_max
_ROUND_OFF = 1e-12  # identities that hold exactly up to f64 round-off
_G_LAW_AGREEMENT = 0.10  # physics_reference.md 5: empirical G-law and exact Hertz within ~10 % on a tread
_SEED_PENETRATION_TOLERANCE = 0.015  # physics_reference.md 5: the seed's 6.89e-2 mm within 1.5 %
_ORDER_OF_MAGNITUDE_TOLERANCE = 0.01  # physics_reference.md 1.4 is printed to 3 significant digits

E_STEEL, NU_STEEL = 2.1e11, 0.3


def _e_star_from_g(shear, nu):
    return hz.composite_modulus(2.0 * shear * (1.0 + nu), nu)


def test_sphere_on_plane_cattaneo():
    """G = 200 N/mm^2, nu = 0.42, R = 50 mm: a = 1 mm at F_n = 9.1954 N, p_max = 4.3905 N/mm^2."""
    e_star = _e_star_from_g(200e6, 0.42)
    sol = hz.hertz_solution(10.0, 10.0, e_star, normal_force=9.1954)  # A = B = 0.01 1/mm
    np.testing.assert_allclose(sol["a"], 1e-3, rtol=_AXES_TOLERANCE, err_msg="sphere contact radius")
    np.testing.assert_allclose(sol["b"], 1e-3, rtol=_AXES_TOLERANCE, err_msg="sphere contact radius (b)")
    np.testing.assert_allclose(
        sol["normal_approach"], 1e-6 / 0.05, rtol=_AXES_TOLERANCE, err_msg="sphere approach a^2/R"
    )
    np.testing.assert_allclose(
        sol["max_pressure"], 4.3905e6, rtol=_PRESSURE_TOLERANCE, err_msg="sphere p_max"
    )


def test_contact_tractcurv_elliptic_case():
    """CONTACT tractcurv case: 106.7 kN, A = 0.8e-3, B = 0.2814e-3 1/mm, G = 82 GPa, nu = 0.28."""
    e_star = _e_star_from_g(82e9, 0.28)
    sol = hz.hertz_solution(0.8, 0.2814, e_star, normal_force=106.7e3)
    np.testing.assert_allclose(sol["a"], 6.3035e-3, rtol=_AXES_TOLERANCE, err_msg="rolling semi-axis a")
    np.testing.assert_allclose(sol["b"], 12.6076e-3, rtol=_AXES_TOLERANCE, err_msg="lateral semi-axis b")
    np.testing.assert_allclose(sol["normal_approach"], 0.076516e-3, rtol=_AXES_TOLERANCE, err_msg="approach")
    np.testing.assert_allclose(sol["max_pressure"], 641.0e6, rtol=_PRESSURE_TOLERANCE, err_msg="p_max")
    # CONTACT's own printout (discretised solution) is also within these tolerances
    np.testing.assert_allclose(
        [sol["a"], sol["b"], sol["normal_approach"]],
        [6.304e-3, 12.61e-3, 0.07651e-3],
        rtol=_AXES_TOLERANCE,
        err_msg="CONTACT printout",
    )
    np.testing.assert_allclose(
        sol["max_pressure"], 640.7e6, rtol=_PRESSURE_TOLERANCE, err_msg="CONTACT p_max"
    )


# physics_reference.md 1.2: theta (deg), m, n, g, r_delta, as printed. Tolerance: one unit of the last
# printed digit. Two printed m values are rounded up by one unit (10 deg: exact 6.61146, printed 6.612;
# 45 deg: exact 1.92646, printed 1.927; both confirmed with scipy brentq on ellipk/ellipe).
_MN_TABLE = """
1 36.93 0.1313 0.0036 0.121
2 22.24 0.1692 0.0076 0.179
3 16.48 0.1966 0.0119 0.225
4 13.29 0.2189 0.0165 0.263
5 11.238 0.2381 0.0212 0.297
6 9.788 0.2552 0.0261 0.327
8 7.856 0.2851 0.0363 0.381
10 6.612 0.3110 0.0470 0.428
15 4.808 0.3657 0.0761 0.525
20 3.816 0.4121 0.1080 0.604
25 3.179 0.4540 0.1428 0.670
30 2.731 0.4931 0.1806 0.726
35 2.396 0.5306 0.2214 0.775
40 2.136 0.5673 0.2656 0.818
45 1.927 0.6038 0.3134 0.855
50 1.754 0.6407 0.3652 0.887
55 1.609 0.6783 0.4215 0.914
60 1.486 0.7171 0.4826 0.938
65 1.379 0.7575 0.5494 0.957
70 1.285 0.7999 0.6225 0.973
75 1.202 0.8448 0.7028 0.985
80 1.128 0.8927 0.7915 0.993
85 1.061 0.9442 0.8900 0.998
90 1.000 1.0000 1.0000 1.000
"""


def _last_digit_unit(text):
    decimals = len(text.split(".")[1]) if "." in text else 0
    return 10.0 ** (-decimals) * 1.0001


@pytest.mark.parametrize(
    "row", [r.split() for r in _MN_TABLE.strip().splitlines()], ids=lambda r: f"theta{r[0]}"
)
def test_m_n_table_rows(row):
    theta = np.radians(float(row[0]))
    rho = np.array([(1.0 + np.cos(theta)) / (1.0 - np.cos(theta))]) if row[0] != "90" else np.array([1.0])
    shape = hz.hertz_shape(rho)
    for key, text in zip(("m", "n", "g", "r_delta"), row[1:]):
        np.testing.assert_allclose(
            shape[key][0],
            float(text),
            rtol=0,
            atol=_last_digit_unit(text),
            err_msg=f"{key} at theta = {row[0]} deg",
        )


def test_timoshenko_rows_and_circle():
    rho = np.array(
        [
            (1 + np.cos(np.radians(30))) / (1 - np.cos(np.radians(30))),
            (1 + np.cos(np.radians(60))) / (1 - np.cos(np.radians(60))),
            1.0,
        ]
    )
    shape = hz.hertz_shape(rho)
    # Reference's precision: Timoshenko's table prints 3 decimals (half a unit, 5e-4, plus margin
    # for his own rounding; the _PRINTED convention of test_mechanics_kalker).
    np.testing.assert_allclose(shape["m"][:2], [2.731, 1.486], atol=6e-4, err_msg="Timoshenko m at 30/60 deg")
    np.testing.assert_allclose(shape["n"][:2], [0.493, 0.717], atol=6e-4, err_msg="Timoshenko n at 30/60 deg")
    np.testing.assert_allclose(
        [shape["m"][2], shape["n"][2], shape["r_delta"][2]],
        1.0,
        atol=_ROUND_OFF,
        err_msg="m = n = r_delta = 1 for a circle",
    )
    np.testing.assert_allclose(
        shape["n"] / shape["m"], shape["g"], rtol=_ROUND_OFF, err_msg="n/m is the axis ratio"
    )


def test_swapping_curvatures_swaps_axes():
    e_star = hz.composite_modulus(E_STEEL, NU_STEEL)
    A = np.array([1.163, 0.8, 3.0, 0.05])
    B = np.array([1.667, 0.2814, 0.7, 40.0])
    one = hz.hertz_solution(A, B, e_star, normal_force=70e3)
    two = hz.hertz_solution(B, A, e_star, normal_force=70e3)
    np.testing.assert_allclose(one["a"], two["b"], rtol=_ROUND_OFF, err_msg="a(A,B) = b(B,A)")
    np.testing.assert_allclose(one["b"], two["a"], rtol=_ROUND_OFF, err_msg="b(A,B) = a(B,A)")
    np.testing.assert_allclose(
        one["normal_approach"], two["normal_approach"], rtol=_ROUND_OFF, err_msg="approach"
    )
    # the larger curvature belongs to the shorter semi-axis
    assert np.all((one["a"] > one["b"]) == (B > A))


def test_approach_force_law_scaling():
    e_star = hz.composite_modulus(E_STEEL, NU_STEEL)
    delta = np.array([1e-5, 5e-5, 8e-5])
    one = hz.hertz_solution(1.163, 1.667, e_star, normal_approach=delta)
    two = hz.hertz_solution(1.163, 1.667, e_star, normal_approach=2.0 * delta)
    np.testing.assert_allclose(
        two["normal_force"] / one["normal_force"], 2.0**1.5, rtol=_ROUND_OFF, err_msg="N scales as delta^1.5"
    )
    np.testing.assert_allclose(
        one["normal_force"], one["hertz_stiffness"] * delta**1.5, rtol=_ROUND_OFF, err_msg="N = C_H delta^1.5"
    )
    back = hz.hertz_solution(1.163, 1.667, e_star, normal_force=one["normal_force"])
    np.testing.assert_allclose(
        back["normal_approach"], delta, rtol=_ROUND_OFF, err_msg="force <-> normal approach"
    )
    np.testing.assert_allclose(two["a"] / one["a"], np.sqrt(2.0), rtol=_ROUND_OFF, err_msg="a ~ N^(1/3)")


@pytest.mark.parametrize(
    "kappa_wheel, kappa_rail, N, a_mm, b_mm, delta_mm, p0_mpa, c_h",
    [
        (0.0, 1 / 0.3, 50e3, 5.50, 4.33, 0.066, 1003, 9.25e10),
        (0.0, 1 / 0.3, 70e3, 6.15, 4.84, 0.083, 1122, 9.25e10),
        (0.0, 1 / 0.08, 70e3, 7.36, 2.43, 0.100, 1869, 7.01e10),
        (-1 / 0.5, 1 / 0.3, 70e3, 5.27, 7.63, 0.071, 831, 1.17e11),
    ],
)
def test_orders_of_magnitude_table(kappa_wheel, kappa_rail, N, a_mm, b_mm, delta_mm, p0_mpa, c_h):
    """physics_reference.md 1.4 (E = 2.1e11, nu = 0.3, r = 0.43 m, tread contact delta = 0)."""
    A, B, conformal = hz.relative_curvatures(0.43, 0.0, kappa_wheel, kappa_rail)
    assert not conformal
    sol = hz.hertz_solution(A, B, hz.composite_modulus(E_STEEL, NU_STEEL), normal_force=N)
    got = [sol["a"] * 1e3, sol["b"] * 1e3, sol["max_pressure"] / 1e6, sol["hertz_stiffness"]]
    np.testing.assert_allclose(
        got,
        [a_mm, b_mm, p0_mpa, c_h],
        rtol=_ORDER_OF_MAGNITUDE_TOLERANCE,
        err_msg="physics_reference.md 1.4 row",
    )
    np.testing.assert_allclose(
        # Reference's precision: the table prints the approach in mm with 3 decimals (half a unit
        # plus margin).
        sol["normal_approach"] * 1e3, delta_mm, atol=6e-4, err_msg="approach (3 decimals)"
    )


def test_g_law_against_exact_hertz_on_tread():
    N = np.array([50e3, 70e3])
    A, B, _ = hz.relative_curvatures(0.43, 0.0, 0.0, 1 / 0.3)
    e_star = hz.composite_modulus(E_STEEL, NU_STEEL)
    exact = hz.hertz_solution(A, B, e_star, normal_force=N)["normal_approach"]
    g_law = hz.empirical_normal_approach(N, 0.43, "conical")
    np.testing.assert_allclose(g_law, exact, rtol=_G_LAW_AGREEMENT, err_msg="G-law vs exact Hertz (conical)")
    np.testing.assert_allclose(
        # Reference's precision: physics_reference.md 5 prints 8.48e10 (3 digits, half a unit is
        # 6e-4 relative); measured -4.4e-4, the tolerance 0.005 is looser than the printing needs
        # but below the G-law's own 10 % agreement with Hertz.
        hz.empirical_g_coefficient(0.43, "conical") ** -1.5, 8.48e10, rtol=0.005, err_msg="1/G_cone^1.5"
    )


def test_g_law_reproduces_seed_penetration():
    """Worn-tread G-law, N = 70 kN (7 t x 10 m/s^2), R = 0.43 m: the seed's 6.89e-2 mm."""
    np.testing.assert_allclose(
        hz.empirical_normal_approach(70e3, 0.43, "worn"),
        6.89e-5,
        rtol=_SEED_PENETRATION_TOLERANCE,
        err_msg="seed's static penetration",
    )
    np.testing.assert_allclose(
        # Reference's precision: physics_reference.md 5 prints 4.055e-8 (4 digits); measured
        # +1.9e-5.
        hz.empirical_g_coefficient(0.43, "worn"), 4.055e-8, rtol=1e-3, err_msg="G_worn"
    )
    with pytest.raises(ConfigError, match="tread"):
        hz.empirical_normal_approach(70e3, 0.43, "new")


def test_relative_curvatures_effective_radius():
    delta = np.array([0.0, 0.05, 1.2])
    A_eff, _, _ = hz.relative_curvatures(0.45, delta, 0.0, 1 / 0.3)
    A_seed, _, _ = hz.relative_curvatures(0.45, delta, 0.0, 1 / 0.3, effective_radius=False)
    np.testing.assert_allclose(A_eff, np.cos(delta) / 0.9, rtol=_ROUND_OFF, err_msg="A = cos(delta)/(2r)")
    np.testing.assert_allclose(A_seed, 1 / 0.9, rtol=_ROUND_OFF, err_msg="A = 1/(2r)")


def test_conformal_contacts_are_clamped_and_flagged():
    A = np.array([1.1, 1.1, 1.1, -1.0, 0.003, 1.1])
    B = np.array([-0.5, 0.0, 1e-4, -2.0, 0.002, 1.2])
    Ac, Bc, conformal = hz.clamp_curvatures(A, B)
    np.testing.assert_array_equal(conformal, [True, True, True, True, True, False])
    assert np.all(np.isfinite(Ac)) and np.all(np.isfinite(Bc))
    big = np.maximum(Ac, Bc)
    assert np.all(big >= hz.CURVATURE_FLOOR * (1 - 1e-15))
    assert np.all(np.minimum(Ac, Bc) >= big / hz.RATIO_MAX * (1 - 1e-15))
    sol = hz.hertz_solution(Ac, Bc, hz.composite_modulus(E_STEEL, NU_STEEL), normal_force=70e3)
    for key, value in sol.items():
        assert np.all(np.isfinite(value)), key
    # the clamp is continuous through the threshold (no jump for a time integrator)
    eps = 1e-9
    lo = hz.clamp_curvatures(1.0, 1.0 / hz.RATIO_MAX - eps)
    hi = hz.clamp_curvatures(1.0, 1.0 / hz.RATIO_MAX + eps)
    # Continuity: a continuous clamp moves by about its slope (<= 1) times the 2 eps step; 3 eps
    # catches a jump.
    np.testing.assert_allclose(lo[1], hi[1], atol=3 * eps, err_msg="clamp continuity")


def test_table_interpolation_error_bound():
    table = hz.build_hertz_table()
    rng = np.random.default_rng(1)
    s_max = np.log(hz.RATIO_MAX)
    s = np.concatenate([rng.uniform(-s_max, s_max, 4000), np.linspace(-1e-3, 1e-3, 101), [-s_max, s_max]])
    B = np.exp(s)
    exact = hz.hertz_shape_AB(np.ones_like(B), B)
    approx = hz.hertz_shape_from_table(np.ones_like(B), B, table)
    for name, e, a in zip(("a/Q", "b/Q", "r_delta"), exact, approx):
        err = np.max(np.abs(a / e - 1.0))
        assert err <= hz.HERTZ_TABLE_MAX_REL_ERROR, f"{name}: table error {err:.2e}"


def test_bad_arguments():
    with pytest.raises(ConfigError, match="exactly one"):
        hz.hertz_solution(1.0, 1.0, 1e11, normal_force=1.0, normal_approach=1e-5)
    with pytest.raises(ConfigError, match="A, B"):
        hz.hertz_solution(-1.0, 1.0, 1e11, normal_force=1.0)
    with pytest.raises(ConfigError, match="poisson_ratio"):
        hz.check_material(2.1e11, 0.6)
    with pytest.raises(ConfigError, match="young_modulus"):
        hz.check_material(-1.0, 0.3)


def test_flange_effective_radius_is_longer_and_stiffer():
    """docs/mechanics.md: cone on a 13 mm rail radius at 65 deg, r = 0.45 m; r/cos(delta) vs r."""
    e_star = hz.composite_modulus(E_STEEL, NU_STEEL)
    out = {}
    for effective in (True, False):
        A, B, _ = hz.relative_curvatures(0.45, np.deg2rad(65.0), 0.0, 1 / 0.013, effective_radius=effective)
        out[effective] = hz.hertz_solution(np.atleast_1d(A), np.atleast_1d(B), e_star, normal_approach=5e-5)
    # printed values of the doc (3 significant digits)
    np.testing.assert_allclose(out[True]["hertz_stiffness"], 7.38e10, rtol=_ORDER_OF_MAGNITUDE_TOLERANCE)
    np.testing.assert_allclose(out[False]["hertz_stiffness"], 5.35e10, rtol=_ORDER_OF_MAGNITUDE_TOLERANCE)
    np.testing.assert_allclose(out[True]["normal_force"], 26.1e3, rtol=_ORDER_OF_MAGNITUDE_TOLERANCE)
    np.testing.assert_allclose(out[False]["normal_force"], 18.9e3, rtol=_ORDER_OF_MAGNITUDE_TOLERANCE)
    assert out[True]["a"] > out[False]["a"], "longer"
    assert out[True]["hertz_stiffness"] > out[False]["hertz_stiffness"], "and stiffer"

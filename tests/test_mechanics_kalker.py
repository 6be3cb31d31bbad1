"""Kalker's linear creep coefficients and linear forces (physics_reference.md 2.1, 2.2, 7.2)."""

import numpy as np
import pytest

from taichi_wr.errors import ConfigError
from taichi_wr.mechanics import kalker as kk

_ROUND_OFF = 1e-12  # identities that hold up to f64 round-off
_PRINTED_3_DECIMALS = 6e-4  # derived tables printed with 3 decimals (half a unit + margin)
_PRINTED_2_DECIMALS = 6e-3  # values >= 10 printed with 2 decimals
# Raw slender-ellipse asymptotes vs the g = 0.1 rows (measured: short C11/C22 <= 2.5 %, C23 <= 6 %;
# long C11 <= 4.3 %, C22 <= 3 %, C23 <= 1 %; physics_reference.md 2.1 quotes "~1-2 %" for C11, C22)
_SHORT_ASYMPTOTE_TOLERANCE = {0: 0.03, 1: 0.03, 2: 0.065}
_LONG_ASYMPTOTE_TOLERANCE = {0: 0.045, 1: 0.03, 2: 0.012}
_CONTACT_TINY_CREEP_TOLERANCE = 0.02  # physics_reference.md 7.2 item 5: within ~2 % of CONTACT

G_NODES = np.round(np.arange(1, 11) * 0.1, 10)


def test_isotropy_at_nu_zero():
    """C11 = C22 on every row of both halves at nu = 0 (table transcription check)."""
    np.testing.assert_array_equal(kk.KALKER_TABLE[:, 0, :, 0], kk.KALKER_TABLE[:, 1, :, 0], err_msg="table")
    ratios = np.concatenate([G_NODES, 1.0 / G_NODES, [0.05, 0.02, 20.0, 50.0, 0.37, 2.7]])
    c = kk.kalker_coefficients(ratios, 0.0)
    np.testing.assert_allclose(c[:, 0], c[:, 1], rtol=_ROUND_OFF, err_msg="C11 = C22 at nu = 0")


def test_continuity_at_circle():
    np.testing.assert_array_equal(
        kk.KALKER_TABLE[0, :, -1, :],
        kk.KALKER_TABLE[1, :, -1, :],
        err_msg="a/b = 1 row equals the b/a = 1 row",
    )
    for nu in (0.0, 0.28, 0.5):
        c = kk.kalker_coefficients([1.0 - 1e-10, 1.0, 1.0 + 1e-10], nu)
        # Continuity (verification): over a step of 1e-10 in a/b a continuous C moves by about
        # |dC/dg| 1e-10 <~ 1e-9 relative; 1e-8 still catches any jump between the two halves' rules.
        np.testing.assert_allclose(c[0], c[2], rtol=1e-8, err_msg=f"continuity at a/b = 1, nu = {nu}")


def test_continuity_at_asymptote_junction():
    for nu in (0.0, 0.28, 0.5):
        # Continuity as at a/b = 1: 1e-8 relative over a step of 1e-10 (a jump between table and
        # asymptote would show).
        c = kk.kalker_coefficients([0.1 - 1e-10, 0.1, 1 / (0.1 - 1e-10), 10.0], nu)
        np.testing.assert_allclose(c[0], c[1], rtol=1e-8, err_msg=f"short junction g = 0.1, nu = {nu}")
        np.testing.assert_allclose(c[2], c[3], rtol=1e-8, err_msg=f"long junction g = 0.1, nu = {nu}")


@pytest.mark.parametrize("nu_index, nu", [(0, 0.0), (1, 0.25), (2, 0.5)])
def test_raw_asymptotes_against_tenth_rows(nu_index, nu):
    short = kk.short_ellipse_asymptotes(0.1, nu)
    long = kk.long_ellipse_asymptotes(0.1, nu)
    for c, tol in _SHORT_ASYMPTOTE_TOLERANCE.items():
        np.testing.assert_allclose(
            short[c],
            kk.KALKER_TABLE[0, c, 0, nu_index],
            rtol=tol,
            err_msg=f"short-ellipse asymptote {kk.COEFFICIENT_NAMES[c]}, nu = {nu}",
        )
    for c, tol in _LONG_ASYMPTOTE_TOLERANCE.items():
        np.testing.assert_allclose(
            long[c],
            kk.KALKER_TABLE[1, c, 0, nu_index],
            rtol=tol,
            err_msg=f"long-ellipse asymptote {kk.COEFFICIENT_NAMES[c]}, nu = {nu}",
        )


def test_asymptote_quoted_values():
    """physics_reference.md 7.2 item 3: at nu = 0.25, C11 -> 3.29 and C22 -> 2.47 at g = 0.1."""
    short = kk.short_ellipse_asymptotes(0.1, 0.25)
    # Reference's precision: physics_reference.md 7.2 prints 2 decimals (half a unit is 5e-3;
    # measured 3.2899, 2.4674).
    np.testing.assert_allclose([short[0], short[1]], [3.29, 2.47], atol=5e-3, err_msg="quoted asymptotes")


def test_slender_range_follows_asymptotic_shape():
    """Below g = 0.1 the coefficients change with g exactly as the asymptotes do (scaled form)."""
    g = np.array([0.08, 0.03, 0.01])
    nu = 0.3
    c = kk.kalker_coefficients(g, nu)
    c10 = kk.kalker_coefficients([0.1], nu)[0]
    a = np.stack(kk.short_ellipse_asymptotes(g, nu), axis=-1)
    a10 = np.stack(kk.short_ellipse_asymptotes(np.array([0.1]), nu), axis=-1)[0]
    np.testing.assert_allclose(c / c10, a / a10, rtol=_ROUND_OFF, err_msg="short half, g < 0.1")
    c_long = kk.kalker_coefficients(1.0 / g, nu)
    al = np.stack(kk.long_ellipse_asymptotes(g, nu), axis=-1)
    al10 = np.stack(kk.long_ellipse_asymptotes(np.array([0.1]), nu), axis=-1)[0]
    np.testing.assert_allclose(
        c_long[:, :3] / kk.kalker_coefficients([10.0], nu)[0, :3],
        al / al10,
        rtol=_ROUND_OFF,
        err_msg="long half, g < 0.1",
    )
    assert np.all(np.isfinite(kk.kalker_coefficients([1e-6, 1e6], nu)))


# physics_reference.md 2.1, derived values for nu = 0.28 (CONTACT's rule: parabola in 1/C)
_NU028_SHORT = {
    "C11": [3.441, 3.496, 3.561, 3.648, 3.734, 3.833, 3.920, 4.019, 4.118, 4.226],
    "C22": [2.521, 2.634, 2.758, 2.892, 3.026, 3.160, 3.303, 3.438, 3.572, 3.705],
    "C23": [0.496, 0.622, 0.731, 0.838, 0.943, 1.045, 1.156, 1.266, 1.377, 1.488],
}
_NU028_LONG = {  # b/a = 0.1 ... 0.9
    "C11": [11.83, 7.892, 6.446, 5.673, 5.204, 4.883, 4.644, 4.465, 4.325],
    "C22": [13.11, 8.308, 6.516, 5.568, 4.971, 4.559, 4.261, 4.035, 3.849],
    "C23": [14.95, 6.759, 4.393, 3.289, 2.657, 2.259, 1.975, 1.772, 1.610],
}
_NU030_SHORT_C11 = [3.535, 3.585, 3.647, 3.730, 3.813, 3.911, 3.996, 4.095, 4.192, 4.300]


@pytest.mark.parametrize("name", ["C11", "C22", "C23"])
def test_nu_interpolation_derived_tables(name):
    j = kk.COEFFICIENT_NAMES.index(name)
    short = kk.kalker_coefficients(G_NODES, 0.28)[:, j]
    np.testing.assert_allclose(
        short, _NU028_SHORT[name], atol=_PRINTED_3_DECIMALS, err_msg=f"{name}, a/b, nu=0.28"
    )
    long = kk.kalker_coefficients(1.0 / G_NODES[:-1], 0.28)[:, j]
    expected = np.array(_NU028_LONG[name])
    two_decimals = expected >= 10.0
    np.testing.assert_allclose(
        long[two_decimals],
        expected[two_decimals],
        rtol=0,
        atol=_PRINTED_2_DECIMALS,
        err_msg=f"{name}, b/a = 0.1, nu=0.28",
    )
    np.testing.assert_allclose(
        long[~two_decimals],
        expected[~two_decimals],
        rtol=0,
        atol=_PRINTED_3_DECIMALS,
        err_msg=f"{name}, b/a, nu=0.28",
    )
    if name == "C11":
        np.testing.assert_allclose(
            kk.kalker_coefficients(G_NODES, 0.30)[:, 0],
            _NU030_SHORT_C11,
            atol=_PRINTED_3_DECIMALS,
            err_msg="C11, a/b, nu=0.30",
        )


def test_table_nodes_reproduced_exactly():
    for i, nu in enumerate(kk.KALKER_NU_NODES):
        np.testing.assert_allclose(
            kk.kalker_coefficients(G_NODES, nu),
            # Interpolation reproduces its own nodes: round-off only (1e-12).
            kk.KALKER_TABLE[0, :, :, i].T,
            rtol=1e-12,
            err_msg=f"short half nodes, nu = {nu}",
        )


def test_contact_tiny_creepage_case():
    """CONTACT tractcurv case 1: xi = 1e-5, a = 6.304, b = 12.61 mm, G = 82 GPa, nu = 0.28: F_x = -247.0 N."""
    a, b, shear = 6.304e-3, 12.61e-3, 82e9
    c = kk.kalker_coefficients([a / b], 0.28)
    f = kk.linear_creep_forces(np.array([[1e-5, 0.0, 0.0]]), np.array([a]), np.array([b]), c, shear)
    np.testing.assert_allclose(f[0, 0], -247.0, rtol=_CONTACT_TINY_CREEP_TOLERANCE, err_msg="F_x vs CONTACT")
    # Reference's precision: physics_reference.md 7.2 item 5 prints 3.73 (2 decimals); one unit of
    # the last digit (measured 3.7334).
    np.testing.assert_allclose(c[0, 0], 3.73, atol=0.01, err_msg="C11 at a/b = 0.5, nu = 0.28")


def test_antisymmetric_coupling_and_reversal():
    rng = np.random.default_rng(3)
    n = 50
    a, b = rng.uniform(2e-3, 9e-3, n), rng.uniform(2e-3, 9e-3, n)
    c = kk.kalker_coefficients(a / b, 0.28)
    f = kk.creep_coefficients(a, b, c, 8.1e10)
    xi_y = rng.normal(0, 1e-3, n)
    phi = rng.normal(0, 0.5, n)
    zero = np.zeros(n)
    lat = kk.linear_creep_forces(np.stack([zero, xi_y, zero], -1), a, b, c, 8.1e10)
    spin = kk.linear_creep_forces(np.stack([zero, zero, phi], -1), a, b, c, 8.1e10)
    np.testing.assert_allclose(lat[:, 2], f[:, 2] * xi_y, rtol=_ROUND_OFF, err_msg="M_z = +f23 xi_y")
    np.testing.assert_allclose(spin[:, 1], -f[:, 2] * phi, rtol=_ROUND_OFF, err_msg="F_y = -f23 phi")
    np.testing.assert_allclose(lat[:, 1], -f[:, 1] * xi_y, rtol=_ROUND_OFF, err_msg="F_y = -f22 xi_y")
    xi = rng.normal(0, 1e-3, (n, 3))
    np.testing.assert_allclose(
        kk.linear_creep_forces(-xi, a, b, c, 8.1e10),
        -kk.linear_creep_forces(xi, a, b, c, 8.1e10),
        rtol=_ROUND_OFF,
        err_msg="reversing all creepages reverses all forces",
    )


def test_crown_example_magnitudes():
    """physics_reference.md 2.2: 70 kN on the crown, a = 6.15, b = 4.84 mm, nu = 0.25 -> f11 ~ 1.05e7 N."""
    a, b = 6.15e-3, 4.84e-3
    c = kk.kalker_coefficients([a / b], 0.25)
    f = kk.creep_coefficients(np.array([a]), np.array([b]), c, 8.08e10)  # G of E = 2.1e11, nu = 0.3
    # Reference's precision: physics_reference.md 2.2 prints '~' values with 2-3 significant digits
    # (half a unit of 2.3e4 is 2.2 %); measured +0.4 %, -0.4 %, +1.3 %.
    np.testing.assert_allclose(f[0, :3], [1.05e7, 9.7e6, 2.3e4], rtol=0.03, err_msg="f11, f22, f23 orders")


def test_reduction_factor_and_bad_values():
    c1 = kk.kalker_coefficients([0.5, 2.0], 0.3)
    c2 = kk.kalker_coefficients([0.5, 2.0], 0.3, reduction_factor=0.6)
    np.testing.assert_allclose(c2, 0.6 * c1, rtol=_ROUND_OFF, err_msg="reduction factor")
    with pytest.raises(ConfigError, match="poisson_ratio"):
        kk.kalker_coefficients([1.0], 0.6)
    with pytest.raises(ConfigError, match="a_over_b"):
        kk.kalker_coefficients([0.0], 0.3)

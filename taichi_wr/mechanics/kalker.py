"""Kalker's linear creep coefficients C11, C22, C23, C33 and the linear creep forces (NumPy reference).

Source of the numbers: Kalker (1990) Table E.3 as typed in CONTACT ``src/m_hertz.f90`` (linrol) and
ORVD ``kalker_coefficient_table.cc`` (physics_reference.md section 2.1). a is the semi-axis in the
rolling direction, b the lateral one.

Interpolation (the same rule is coded in :mod:`taichi_wr.mechanics._kernels`):

* ellipse ratio: g = a/b in the "short" half (a <= b) or g = b/a in the "long" half (a >= b);
  linear in g between the rows 0.1, 0.2, ..., 1.0 of each half (the halves meet at a/b = 1);
* Poisson's ratio: a parabola through the nodes nu = 0, 0.25, 0.5 in the compliance 1/C (CONTACT's
  rule; ORVD's parabola in C differs by < 0.7 %);
* g < 0.1: Kalker's slender-ellipse asymptotes, **scaled by a constant factor so that they meet the
  table at g = 0.1** (CONTACT switches to the raw asymptotes at g < 0.101 and so jumps by 1-2 %; the
  scaled form is continuous, which a time integrator and a Taichi/NumPy comparison both need, and keeps
  the asymptotic g-dependence). The raw asymptotes are :func:`short_ellipse_asymptotes` and
  :func:`long_ellipse_asymptotes`.

C33 (spin-spin) is **UNVERIFIED**: no public copy of its table was found; the values below are the
classic Kalker/Johnson numbers as remembered in physics_reference.md 2.1. Below g = 0.1 it follows
pi^2/(16 (1 - nu) g) (scaled) in the short half and is held at its g = 0.1 value in the long half
(no asymptote known here). It feeds only the spin moment M_z.

An optional reduction factor (contamination; Zhai and many Chinese codes use 0.5-1.0) multiplies all
four coefficients; the default is 1.
"""

from __future__ import annotations

import numpy as np

from taichi_wr.errors import ConfigError

#: Row abscissae g of both half-tables.
KALKER_G_NODES = np.round(np.arange(1, 11) * 0.1, 10)
#: Poisson's ratio nodes of the table.
KALKER_NU_NODES = np.array([0.0, 0.25, 0.5])

# fmt: off
# [half][coefficient][row g = 0.1..1.0][nu = 0, 0.25, 0.5]; half 0: g = a/b <= 1, half 1: g = b/a <= 1.
_SHORT = {
    "C11": [[2.51, 3.31, 4.85], [2.59, 3.37, 4.81], [2.68, 3.44, 4.8], [2.78, 3.53, 4.82],
            [2.88, 3.62, 4.83], [2.98, 3.72, 4.91], [3.09, 3.81, 4.97], [3.19, 3.91, 5.05],
            [3.29, 4.01, 5.12], [3.4, 4.12, 5.2]],
    "C22": [[2.51, 2.52, 2.53], [2.59, 2.63, 2.66], [2.68, 2.75, 2.81], [2.78, 2.88, 2.98],
            [2.88, 3.01, 3.14], [2.98, 3.14, 3.31], [3.09, 3.28, 3.48], [3.19, 3.41, 3.65],
            [3.29, 3.54, 3.82], [3.4, 3.67, 3.98]],
    # C23 at a/b = 0.8, nu = 0.25 is 1.25 (m_hertz.f90); CONTACT's usetab_table.f90 copy has the typo 1.15.
    "C23": [[0.334, 0.473, 0.731], [0.483, 0.603, 0.809], [0.607, 0.715, 0.889], [0.72, 0.823, 0.977],
            [0.827, 0.929, 1.07], [0.93, 1.03, 1.18], [1.03, 1.14, 1.29], [1.13, 1.25, 1.4],
            [1.23, 1.36, 1.51], [1.33, 1.47, 1.63]],
    # UNVERIFIED (from memory, physics_reference.md 2.1)
    "C33": [[6.42, 8.28, 11.7], [3.46, 4.27, 5.66], [2.49, 2.96, 3.72], [2.02, 2.32, 2.77],
            [1.74, 1.93, 2.22], [1.56, 1.68, 1.86], [1.43, 1.5, 1.6], [1.34, 1.37, 1.42],
            [1.27, 1.27, 1.27], [1.21, 1.19, 1.16]],
}
_LONG = {
    "C11": [[10.7, 11.7, 12.9], [6.96, 7.78, 8.82], [5.57, 6.34, 7.34], [4.84, 5.57, 6.57],
            [4.37, 5.1, 6.11], [4.06, 4.78, 5.8], [3.82, 4.54, 5.58], [3.65, 4.36, 5.42],
            [3.51, 4.22, 5.3], [3.4, 4.12, 5.2]],
    "C22": [[10.7, 12.8, 16.0], [6.96, 8.14, 9.79], [5.57, 6.4, 7.51], [4.84, 5.48, 6.31],
            [4.37, 4.9, 5.56], [4.06, 4.5, 5.04], [3.82, 4.21, 4.67], [3.65, 3.99, 4.39],
            [3.51, 3.81, 4.16], [3.4, 3.67, 3.98]],
    "C23": [[12.2, 14.6, 18.0], [5.72, 6.63, 7.89], [3.79, 4.32, 5.01], [2.88, 3.24, 3.7],
            [2.35, 2.62, 2.96], [2.01, 2.23, 2.5], [1.76, 1.95, 2.18], [1.58, 1.75, 1.94],
            [1.44, 1.59, 1.77], [1.33, 1.47, 1.63]],
    # UNVERIFIED (from memory, physics_reference.md 2.1)
    "C33": [[0.795, 0.526, 0.228], [0.828, 0.601, 0.341], [0.868, 0.674, 0.446], [0.912, 0.747, 0.549],
            [0.958, 0.819, 0.65], [1.01, 0.892, 0.751], [1.05, 0.965, 0.852], [1.1, 1.04, 0.954],
            [1.16, 1.11, 1.06], [1.21, 1.19, 1.16]],
}
# fmt: on
COEFFICIENT_NAMES = ("C11", "C22", "C23", "C33")
#: Kalker's Table E.3 as one array (2 halves, 4 coefficients, 10 rows, 3 nu nodes), float64.
KALKER_TABLE = np.ascontiguousarray(
    np.array(
        [[_SHORT[c] for c in COEFFICIENT_NAMES], [_LONG[c] for c in COEFFICIENT_NAMES]], dtype=np.float64
    )
)

_LN4 = float(np.log(4.0))


def check_poisson_ratio(nu: float) -> None:
    if not (np.isfinite(nu) and 0.0 <= nu <= 0.5):
        raise ConfigError(f"poisson_ratio: expected a number in [0, 0.5] (Kalker's table), got {nu!r}")


def nu_weights(nu):
    """Lagrange weights of the nu nodes 0, 0.25, 0.5 at nu (used on 1/C): shape nu.shape + (3,)."""
    nu = np.asarray(nu, dtype=np.float64)
    return np.stack(
        [8.0 * (nu - 0.25) * (nu - 0.5), -16.0 * nu * (nu - 0.5), 8.0 * nu * (nu - 0.25)], axis=-1
    )


def short_ellipse_asymptotes(g, nu):
    """Raw slender-ellipse asymptotes for a << b (g = a/b -> 0): (C11, C22, C23, C33), each like g.

    C33 -> pi^2/(16 (1-nu) g) is the UNVERIFIED one (physics_reference.md 2.1).
    """
    g = np.asarray(g, dtype=np.float64)
    nu = np.asarray(nu, dtype=np.float64)
    c11 = np.broadcast_to(np.pi**2 / (4.0 * (1.0 - nu)), g.shape)
    c22 = np.broadcast_to(np.pi**2 / 4.0 + 0.0 * nu, g.shape)
    c23 = np.pi * np.sqrt(g) / (3.0 * (1.0 - nu)) * (1.0 + nu * (np.log(16.0 / g) - 5.0))
    c33 = np.pi**2 / (16.0 * (1.0 - nu) * g)
    return np.asarray(c11), np.asarray(c22), c23, c33


def long_ellipse_asymptotes(g, nu):
    """Raw slender-ellipse asymptotes for a >> b (g = b/a -> 0): (C11, C22, C23); Lambda = ln(16/g^2)."""
    g = np.asarray(g, dtype=np.float64)
    nu = np.asarray(nu, dtype=np.float64)
    lam = np.log(16.0 / (g * g))
    c11 = 2.0 * np.pi / ((lam - 2.0 * nu) * g) * (1.0 + (3.0 - _LN4) / (lam - 2.0 * nu))
    den = (1.0 - nu) * lam + 2.0 * nu
    c22 = 2.0 * np.pi / g * (1.0 + (1.0 - nu) * (3.0 - _LN4) / den) / den
    c23 = 2.0 * np.pi / (3.0 * g**1.5 * ((1.0 - nu) * lam - 2.0 + 4.0 * nu))
    return c11, c22, c23


def _table_value(half, g, nu):
    """Table interpolation for g in [0.1, 1] (clipped); half, g, nu are (n,): returns (n, 4)."""
    gc = np.clip(g, 0.1, 1.0)
    x = (gc - 0.1) / 0.1
    row = np.clip(np.floor(x).astype(np.int64), 0, 8)
    frac = (x - row)[..., None, None]
    # half and row are 1-D index arrays separated by a slice: NumPy puts the batch axis first, (n, 4, 3)
    lo = KALKER_TABLE[half, :, row, :]
    hi = KALKER_TABLE[half, :, row + 1, :]
    c_nodes = (1.0 - frac) * lo + frac * hi
    compliance = np.sum(nu_weights(nu)[..., None, :] * (1.0 / c_nodes), axis=-1)
    return 1.0 / compliance


def kalker_coefficients(a_over_b, poisson_ratio, reduction_factor=1.0):
    """Kalker's C11, C22, C23, C33 (dimensionless) for ellipse ratios a/b and Poisson's ratio nu.

    a_over_b: (n,) positive ratio of rolling to lateral semi-axis. poisson_ratio: scalar or (n,) in
    [0, 0.5]. reduction_factor: scalar or (n,) multiplier of all four (friction/contamination;
    default 1). Returns (n, 4) float64 columns C11, C22, C23, C33 (C33 UNVERIFIED, see module doc).
    """
    aob = np.atleast_1d(np.asarray(a_over_b, dtype=np.float64))
    nu = np.broadcast_to(np.asarray(poisson_ratio, dtype=np.float64), aob.shape)
    if np.any(~((nu >= 0.0) & (nu <= 0.5))):
        raise ConfigError("poisson_ratio: expected values in [0, 0.5] (Kalker's table)")
    if np.any(~(aob > 0.0)):
        raise ConfigError("a_over_b: expected positive ellipse ratios")
    long_half = aob > 1.0
    g = np.where(long_half, 1.0 / aob, aob)
    half = long_half.astype(np.int64)
    table = _table_value(half, g, nu)
    # scaled asymptotes below g = 0.1: C(g) = C_asym(g) * C_table(0.1) / C_asym(0.1)
    slender = g < 0.1
    gs = np.where(slender, g, 0.1)
    s11, s22, s23, s33 = short_ellipse_asymptotes(gs, nu)
    t11, t22, t23, t33 = short_ellipse_asymptotes(np.full_like(gs, 0.1), nu)
    l11, l22, l23 = long_ellipse_asymptotes(gs, nu)
    m11, m22, m23 = long_ellipse_asymptotes(np.full_like(gs, 0.1), nu)
    ratio_short = np.stack([s11 / t11, s22 / t22, s23 / t23, s33 / t33], axis=-1)
    ratio_long = np.stack([l11 / m11, l22 / m22, l23 / m23, np.ones_like(gs)], axis=-1)
    scale = np.where(long_half[..., None], ratio_long, ratio_short)
    out = np.where(slender[..., None], table * scale, table)
    factor = np.broadcast_to(np.asarray(reduction_factor, dtype=np.float64), aob.shape)
    return out * factor[:, None]


def creep_coefficients(a, b, coefficients, shear_modulus):
    """Dimensional Kalker coefficients f11 = G ab C11, f22 = G ab C22 (N), f23 = G (ab)^1.5 C23 (N m),
    f33 = G (ab)^2 C33 (N m^2); a, b semi-axes (m, (n,)), coefficients (n, 4); returns (n, 4)."""
    c2 = np.asarray(a, dtype=np.float64) * np.asarray(b, dtype=np.float64)
    scale = (
        np.stack([c2, c2, c2**1.5, c2 * c2], axis=-1) * np.asarray(shear_modulus, dtype=np.float64)[..., None]
    )
    return scale * coefficients


def linear_creep_forces(creepage, a, b, coefficients, shear_modulus):
    """Kalker's linear creep forces on the wheel, contact axes: (n, 3) columns F_x, F_y (N), M_z (N m).

    creepage: (n, 3) xi_x, xi_y (-), spin phi (1/m); a, b (n,) m; coefficients (n, 4) from
    :func:`kalker_coefficients`; shear_modulus G in Pa. The force on the wheel opposes the creepage:
    F_x = -f11 xi_x, F_y = -f22 xi_y - f23 phi, M_z = +f23 xi_y - f33 phi (antisymmetric coupling).
    """
    f = creep_coefficients(a, b, coefficients, shear_modulus)
    xi = np.asarray(creepage, dtype=np.float64)
    fx = -f[:, 0] * xi[:, 0]
    fy = -f[:, 1] * xi[:, 1] - f[:, 2] * xi[:, 2]
    mz = f[:, 2] * xi[:, 1] - f[:, 3] * xi[:, 2]
    return np.stack([fx, fy, mz], axis=-1)

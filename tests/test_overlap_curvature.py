"""The relative lateral curvature measured from a contact's overlap region (C_LATERAL_CURV).

Validation against closed forms: for a gap that is a parabola -o + (B / cos^3 delta) eta^2 the
measurement returns B to rounding (the sampling correction is exact for a parabola); for a gap made
of two parabolas (the contact straddles two arcs) it returns B = o cos^3 delta / ((w1 + w2) / 2)^2
with w_i = sqrt(o cos^3 delta / B_i), up to the linear interpolation of the crossings, whose error
the test bounds by the point spacing (physics: the error of a secant through a parabola's root).
The Taichi twin is compared with this reference in tests/test_forces.py (every contact field).
"""

import numpy as np
import pytest

from taichi_wr import types
from taichi_wr.geometry._common import BIG
from taichi_wr.geometry.reference import overlap_curvature


def _contact(index, overlap, angle, wheel_curv, rail_curv):
    row = np.zeros(types.C_NCOL_FORCES)
    row[types.C_INDEX] = index
    row[types.C_VERTICAL_OVERLAP] = overlap
    row[types.C_ANGLE] = angle
    row[types.C_WHEEL_CURV] = wheel_curv
    row[types.C_RAIL_CURV] = rail_curv
    return row


def _grid(n=801, h=1.3e-4, shift=0.37):
    """Unevenly placed points (arc-length spacing varies on real profiles)."""
    i = np.arange(n, dtype=float)
    return (i - n // 2 - shift) * h * (1.0 + 0.2 * np.sin(i / 37.0))


@pytest.mark.parametrize("angle", [0.0, 0.05, 0.6])
@pytest.mark.parametrize("b_true", [0.4, 3.0, 40.0])
def test_a_parabolic_gap_gives_its_curvature(angle, b_true):
    eta = _grid()
    n = eta.size
    i_c = n // 2 + 3.25  # fractional point index of the contact
    i0 = int(np.floor(i_c))
    eta_c = (1 - (i_c - i0)) * eta[i0] + (i_c - i0) * eta[i0 + 1]
    o = 6e-5
    cos3 = np.cos(angle) ** 3
    gaps = -o + (b_true / cos3) * (eta - eta_c) ** 2
    contact = np.stack([_contact(i_c, o, angle, 2 * b_true - 12.5, 12.5), np.zeros(types.C_NCOL_FORCES)])
    overlap_curvature(eta, gaps, contact, 1)
    # Validation (closed form): exact up to rounding, the sampling correction being exact here.
    assert contact[0, types.C_LATERAL_CURV] == pytest.approx(b_true, rel=1e-9)


def test_two_arcs_give_the_curvature_of_the_width_the_contact_covers():
    eta = _grid(n=2001, h=5e-5)
    n = eta.size
    i_c = float(n // 2)
    eta_c = eta[n // 2]
    o, b1, b2 = 5e-5, 6.6, 0.75  # a cone-like tread beside a near-conformal arc (the LMA case)
    d = eta - eta_c
    gaps = -o + np.where(d < 0, b1, b2) * d ** 2
    contact = _contact(i_c, o, 0.0, 2 * b1 - 12.5, 12.5)[None, :]
    overlap_curvature(eta, gaps, contact, 1)
    w1, w2 = np.sqrt(o / b1), np.sqrt(o / b2)
    expected = o / (0.5 * (w1 + w2)) ** 2
    # The point value b1 would be 2.3x too stiff; the crossings are linear between points 5e-5 m
    # apart, so each half-width is within h^2 / (8 w) of the truth (secant through a parabola).
    w_err = 5e-5 ** 2 / (8 * min(w1, w2))
    tol = 2 * w_err / (0.5 * (w1 + w2)) + 1e-3  # + the correction being computed for b1 only
    assert contact[0, types.C_LATERAL_CURV] == pytest.approx(expected, rel=tol)
    assert abs(contact[0, types.C_LATERAL_CURV] - b1) > 0.5 * b1


def test_neighbouring_contacts_bound_each_others_region_and_fallbacks():
    eta = _grid(n=401, h=2e-4, shift=0.0)
    n = eta.size
    # One overlap region shared by two contacts (eq 19 separated them): each walk stops at the
    # midpoint, so neither closes on its inner side and each uses its outer half-width.
    o, b = 4e-5, 2.0
    gaps = -o + b * eta ** 2
    mid = n // 2
    contact = np.stack([_contact(mid - 5, o, 0.0, 2 * b - 1.0, 1.0), _contact(mid + 5, o, 0.0, 2 * b - 1.0, 1.0)])
    overlap_curvature(eta, gaps, contact, 2)
    # Each contact's outer crossing (the root -+sqrt(o / b)) is measured from its own eta.
    for c, (ic, root) in enumerate(((mid - 5, -np.sqrt(o / b)), (mid + 5, np.sqrt(o / b)))):
        w = abs(root - eta[ic])
        assert contact[c, types.C_LATERAL_CURV] == pytest.approx(o / w ** 2, rel=2e-2)
    # No point below the rail at the contact: the point value (k_w + k_r) / 2.
    contact = _contact(mid, o, 0.0, 3.0, 1.0)[None, :]
    overlap_curvature(eta, np.full(n, 1e-6), contact, 1)
    assert contact[0, types.C_LATERAL_CURV] == 2.0
    # The region reaches both ends of the table (never closes): the point value.
    contact = _contact(mid, o, 0.0, 3.0, 1.0)[None, :]
    overlap_curvature(eta, np.full(n, -1e-6), contact, 1)
    assert contact[0, types.C_LATERAL_CURV] == 2.0
    # No rail beyond a point closes the region there.
    g = -o + b * eta ** 2
    g[mid + 3:] = BIG
    contact = _contact(mid, o, 0.0, 2 * b - 1.0, 1.0)[None, :]
    overlap_curvature(eta, g, contact, 1)
    assert 0.0 < contact[0, types.C_LATERAL_CURV] < BIG

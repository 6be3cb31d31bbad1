"""The flexible track's supports and modal damping, element by element, against docs/track.md.

Verification, closed forms: with every other DOF at rest, a unit displacement (or velocity) of one
sleeper or ballast DOF produces accelerations that are the stiffness (damping) coefficients of
docs/track.md's equations divided by the masses:

* sleeper lateral y_s:  m_s y_s'' = -sum_r F_y,r - 2 (k_bl y_s + c_bl y_s'), F_y,r = -k_pl (0 - y_s)
  on each rail, so y_s'' = -2 (k_pl + k_bl) / m_s per metre;
* ballast block z_b (slot i, rail r): m_b z_b'' = -F_b - k_f z_b - sum_n k_w (z_b - z_n) with
  F_b = -k_bv (0 - z_b) on the sleeper: z_b'' = -(k_bv + k_f + 2 k_w) / m_b, its neighbours
  z_n'' = +k_w / m_b, the sleeper z_s'' = +k_bv / m_s and theta_s'' = sigma b k_bv / I_s;
* a free rail mode k with modal damping zeta: q_k'' = -2 zeta omega_k q_k'.

Both backends (NumPy reference and Taichi twin) are checked against the same hand-written
numbers, so that a bug both share shows. Tolerance: round-off (1e-12 of the largest term).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from taichi_wr.track import flexible as F
from taichi_wr.track import reference as R

SMALL = F.TrackParameters(section_length=12.0, n_vertical=8, n_lateral=8, n_torsion=8)
BACKENDS = ["numpy", "taichi"]
_ROUND_OFF = 1e-12


def _acc(params, x, xd, backend):
    tp = F.pack_track(params)
    if backend == "numpy":
        return R.track_accelerations_numpy(tp, x, xd)
    from taichi_wr.track import _flexible_kernels as K  # noqa: PLC0415 - Taichi is running (conftest)

    return K.track_accelerations_taichi(tp, x, xd)


def _unit(layout, index):
    e = np.zeros((1, layout.n_dof))
    e[0, index] = 1.0
    return e


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("rate", [False, True], ids=["stiffness", "damping"])
def test_sleeper_lateral_support(backend, rate):
    p = SMALL
    lay = p.layout
    i = lay.n_sleepers // 2
    e = _unit(lay, lay.sleeper(i, F.SLEEPER_Y))
    zero = np.zeros_like(e)
    acc = _acc(p, zero, e, backend) if rate else _acc(p, e, zero, backend)
    coefficient = (p.pad_cl + p.ballast_cl) if rate else (p.pad_kl + p.ballast_kl)
    expected = -2.0 * coefficient / p.sleeper_mass
    got = acc[0, lay.sleeper(i, F.SLEEPER_Y)]
    assert got == pytest.approx(expected, rel=_ROUND_OFF)
    # no vertical or roll reaction of the sleeper, no ballast motion
    assert acc[0, lay.sleeper(i, F.SLEEPER_Z)] == 0.0 and acc[0, lay.sleeper(i, F.SLEEPER_ROLL)] == 0.0
    assert np.all(acc[0, lay.ballast_offset:] == 0.0)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("rate", [False, True], ids=["stiffness", "damping"])
@pytest.mark.parametrize("side", [0, 1])
def test_ballast_block_support_and_shear(backend, rate, side):
    p = SMALL
    lay = p.layout
    i = lay.n_sleepers // 2
    e = _unit(lay, lay.ballast(i, side))
    zero = np.zeros_like(e)
    acc = _acc(p, zero, e, backend) if rate else _acc(p, e, zero, backend)
    kbv, kf, kw = (p.ballast_cv, p.subgrade_c, p.shear_c) if rate else (p.ballast_kv, p.subgrade_k, p.shear_k)
    scale = (kbv + kf + 2 * kw) / p.ballast_mass
    checks = {
        "block": (lay.ballast(i, side), -(kbv + kf + 2.0 * kw) / p.ballast_mass),
        "neighbour before": (lay.ballast(i - 1, side), kw / p.ballast_mass),
        "neighbour after": (lay.ballast(i + 1, side), kw / p.ballast_mass),
        "other rail's block": (lay.ballast(i, 1 - side), 0.0),
        "sleeper z": (lay.sleeper(i, F.SLEEPER_Z), kbv / p.sleeper_mass),
        "sleeper roll": (lay.sleeper(i, F.SLEEPER_ROLL),
                         (1.0 - 2.0 * side) * p.rail_seat_half_distance * kbv / p.sleeper_roll_inertia),
        "sleeper y": (lay.sleeper(i, F.SLEEPER_Y), 0.0),
    }
    for name, (index, expected) in checks.items():
        assert abs(acc[0, index] - expected) <= _ROUND_OFF * scale, (name, acc[0, index], expected)


@pytest.mark.parametrize("backend", BACKENDS)
def test_modal_damping_is_two_zeta_omega(backend):
    """A free rail (no pads) with zeta = 0.05: a unit modal velocity gives q_k'' = -2 zeta omega_k."""
    zeta = 0.05
    free = replace(SMALL, pad_kv=0.0, pad_cv=0.0, pad_kl=0.0, pad_cl=0.0, pad_width=1e-9, modal_damping=zeta)
    lay = free.layout
    for fam in (F.FAMILY_VERTICAL, F.FAMILY_LATERAL, F.FAMILY_TORSION):
        omega = free.mode_frequencies(fam)
        for side in (0, 1):
            idx = np.arange(lay.n_dof)[lay.modes(side, fam)]
            unit = np.zeros((idx.size, lay.n_dof))
            unit[np.arange(idx.size), idx] = 1.0
            acc = _acc(free, np.zeros_like(unit), unit, backend)
            np.testing.assert_allclose(np.diag(acc[:, idx]), -2.0 * zeta * omega, rtol=_ROUND_OFF,
                                       err_msg=f"family {fam}, side {side}")

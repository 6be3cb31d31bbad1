"""Flexible Zhai track (taichi_wr.track.flexible / reference / _flexible_kernels): docs/track.md.

Verification only (closed forms, symmetry, the NumPy reference, convergence); tolerances say why.
"""

from __future__ import annotations

import functools

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from taichi_wr.errors import ConfigError
from taichi_wr.track import flexible as F
from taichi_wr.track import reference as R

#: Taichi vs NumPy: different summation orders and the sine recurrence vs np.sin (~1e-13 seen).
_TWIN_RTOL = 1e-10
#: physics_reference 3.1: Winkler deflection under 70 kN, P beta / (2 k) = 0.86 mm, +-10 %.
_WINKLER_MM = 0.86

SMALL = F.TrackParameters(section_length=12.0, n_vertical=20, n_lateral=16, n_torsion=30)
#: The groundwork's single 60 m section per car (100/100/150 modes): the layout and Winkler checks
#: below pin its numbers (the default is now one 12 m section per bogie, docs/track.md).
LONG = F.TrackParameters(section_length=60.0, n_vertical=100, n_lateral=100, n_torsion=150, n_sections=1)


def _kernels():
    from taichi_wr.track import _flexible_kernels as K  # noqa: PLC0415 - Taichi is running (conftest)

    return K


def _random_inputs(params, w, seed=0):
    rng = np.random.default_rng(seed)
    n = params.layout.n_dof
    x = rng.normal(size=(w, n)) * 1e-4
    xd = rng.normal(size=(w, n)) * 1e-2
    loads = rng.normal(size=(w, 4, 2, 4)) * 5e4
    loads[..., F.LOAD_X] = rng.uniform(0.0, params.section_length, size=(w, 4, 2))
    shift = rng.uniform(0.0, params.sleeper_spacing, size=w)
    return x, xd, loads, shift


def _wheelset_loads(params, fz=-70e3, fy=0.0, both=True, x=None):
    """Loads (4, 2, 4): wheelset 0 at x (default the section centre), the others far away unloaded."""
    loads = np.zeros((4, 2, 4))
    loads[..., F.LOAD_X] = 1.0
    loads[0, :, F.LOAD_X] = 0.5 * params.section_length if x is None else x
    loads[0, 0, F.LOAD_FZ] = fz
    loads[0, 1, F.LOAD_FZ] = fz if both else 0.0
    loads[0, 0, F.LOAD_FY] = fy
    loads[0, 0, F.LOAD_MX] = fy * 0.09  # F_y at the rail top, 0.09 m above the roll pivot
    return loads


def _blocks(layout):
    return {
        "rail modes": slice(0, layout.sleeper_offset),
        "sleepers": slice(layout.sleeper_offset, layout.ballast_offset),
        "ballast": slice(layout.ballast_offset, layout.n_dof),
    }


# --------------------------------------------------------------------------------------------------
# Parameters and layout


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("pad_kv", -1.0, "track.pad_kv"),
        ("rail_mass", 0.0, "track.rail_mass"),
        ("n_torsion", 0, "track.n_torsion"),
        ("n_vertical", 2.5, "track.n_vertical"),
        ("section_length", 60.1, "track.section_length"),
        ("roll_pivot_depth", 0.2, "track.roll_pivot_depth"),
        ("shear_c", float("nan"), "track.shear_c"),
        ("n_sections", 3, "track.n_sections"),
    ],
)
def test_parameters_are_validated(field, value, match):
    with pytest.raises(ConfigError, match=match):
        replace(F.TrackParameters(), **{field: value})


def test_pack_and_layout():
    p = LONG
    tp = F.pack_track([p, replace(p, pad_kv=8e7)])
    assert tp.shape == (2, F.N_TRACK_PARAMS)
    assert tp[1, F.T_KPV] == 8e7 and tp[0, F.T_PAD_DEPTH] == pytest.approx(0.086)
    with pytest.raises(ConfigError, match="layout"):
        F.pack_track([p, replace(p, n_torsion=120)])
    lay = F.layout_of(tp)
    assert lay == p.layout and lay.n_dof == 2 * (100 + 100 + 150) + 5 * 100
    idx = []
    for side in (0, 1):
        for fam in (F.FAMILY_VERTICAL, F.FAMILY_LATERAL, F.FAMILY_TORSION):
            idx += list(range(lay.n_dof))[lay.modes(side, fam)]
    i = np.arange(lay.n_sleepers)
    for dof in range(F.SLEEPER_NDOF):
        idx += list(lay.sleeper(i, dof))
    for side in (0, 1):
        idx += list(lay.ballast(i, side))
    assert sorted(idx) == list(range(lay.n_dof))


def test_importing_does_not_import_taichi():
    code = "import sys, taichi_wr.track.flexible, taichi_wr.track.reference; print('taichi' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# --------------------------------------------------------------------------------------------------
# Taichi twin


@pytest.mark.parametrize("per_world", [False, True])
def test_taichi_matches_numpy(per_world):
    w = 4
    params = [replace(SMALL, pad_kv=6.5e7 * (1 + 0.1 * i), shear_k=7.8e7 * (1 - 0.1 * i)) for i in range(w)]
    tp = F.pack_track(params if per_world else params[0])
    x, xd, loads, shift = _random_inputs(SMALL, w)
    ref = R.track_accelerations_numpy(tp, x, xd, loads, shift)
    got = _kernels().track_accelerations_taichi(tp, x, xd, loads, shift)
    for name, sl in _blocks(SMALL.layout).items():
        scale = np.abs(ref[:, sl]).max()
        np.testing.assert_allclose(
            got[:, sl], ref[:, sl], rtol=0, atol=_TWIN_RTOL * scale, err_msg=f"mismatch: {name}"
        )


@pytest.mark.parametrize(
    "params",
    [
        SMALL,  # NS = 20 (five blocks of four slots), NV = 20, NL = 16 < NT = 30
        replace(SMALL, section_length=13.2, n_vertical=23, n_lateral=25, n_torsion=17),  # NS = 22, ragged blocks
        replace(SMALL, section_length=3.0, n_vertical=5, n_lateral=1, n_torsion=2),  # NS = 5, one mode
    ],
    ids=["small", "ragged", "tiny"],
)
def test_table_evaluation_equals_the_recurrence_bitwise(params):
    """The table evaluation of the time loop (track_accelerations_tab_ti) gives the per-sleeper
    recurrence's bits: the same terms summed in the same order (docs/track.md "Cost"), including
    unloaded wheel slots, loads at the section ends and per-world parameter rows."""
    K = _kernels()
    w = 5
    rows = [replace(params, pad_kv=6.5e7 * (1 + 0.1 * i)) for i in range(w)]
    tp = F.pack_track(rows)
    x, xd, loads, shift = _random_inputs(params, w, seed=7)
    loads[1, 2:] = 0.0  # the other section's wheelsets: zero loads at x = 0
    loads[1, 2:, :, F.LOAD_X] = 0.0
    loads[2, 0, :, F.LOAD_X] = params.section_length
    shift[3] = 0.0
    tables = K.track_accelerations_taichi(tp, x, xd, loads, shift, tables=True)
    recurrence = K.track_accelerations_taichi(tp, x, xd, loads, shift, tables=False)
    np.testing.assert_array_equal(tables, recurrence)
    ref = R.track_accelerations_numpy(tp, x, xd, loads, shift)
    for name, sl in _blocks(params.layout).items():
        np.testing.assert_allclose(tables[:, sl], ref[:, sl], rtol=0, atol=_TWIN_RTOL * np.abs(ref[:, sl]).max(),
                                   err_msg=f"mismatch: {name}")


def test_stepping_with_tables_equals_the_recurrence_bitwise():
    """600 steps at 100 km/h (three sleeper relabellings) under a moving wheelset's loads: the same
    states and history with either evaluation."""
    K = _kernels()
    tp = F.pack_track(SMALL)
    z = np.zeros((2, SMALL.layout.n_dof))
    loads = np.repeat(_wheelset_loads(SMALL, fy=-2e4)[None], 2, axis=0)
    runs = [K.step_track_taichi(tp, z, z, z, loads, 1e-4, 600, speed=27.8, distance=[0.0, 0.31], first=True,
                                tables=tables) for tables in (True, False)]
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)
    assert np.abs(runs[0][0]).max() > 1e-5  # the track moved


def test_scratch_blocks_cover_the_table_layout():
    """scratch_blocks = the sine table in both orders (modes and points padded to fours) and the
    generalised loads (docs/track.md "Cost")."""
    for p, expected in ((SMALL, 8 * 8 * 7 + 6 * 6), (replace(SMALL, section_length=13.2, n_vertical=23, n_lateral=25,
                                                            n_torsion=17), 8 * 7 * 8 + 6 * 7)):
        assert p.layout.scratch_blocks == expected


def test_rail_state_and_support_shift_match_numpy():
    K = _kernels()
    tp = F.pack_track(SMALL)
    x, xd, _, _ = _random_inputs(SMALL, 4, seed=1)
    pos = np.random.default_rng(2).uniform(0, SMALL.section_length, size=(4, 4, 2))
    ref = R.rail_state_at(tp, x, xd, pos)
    got = K.rail_state_at_taichi(tp, x, xd, pos)
    np.testing.assert_allclose(got, ref, rtol=0, atol=_TWIN_RTOL * np.abs(ref).max())
    bays = np.array([0, 1, 3, SMALL.n_sleepers + 2])
    np.testing.assert_array_equal(K.shift_supports_taichi(tp, x, bays), R.shift_supports_numpy(tp, x, bays))
    moved = R.shift_supports_numpy(tp, x, bays)
    lay = SMALL.layout
    np.testing.assert_array_equal(moved[:, : lay.sleeper_offset], x[:, : lay.sleeper_offset])  # rails kept
    assert moved[1, lay.sleeper(0, 0)] == x[1, lay.sleeper(1, 0)]
    assert moved[1, lay.ballast(lay.n_sleepers - 1, 1)] == 0


def test_rail_roll_moment():
    # F_z down at 10 mm outward of a left rail's pivot, F_y at 0.09 m above it
    m = R.rail_roll_moment(-1000.0, -70e3, 0.76, 0.0, 0.75, -0.09)
    assert m == pytest.approx(0.01 * -70e3 - 0.09 * -1000.0)


def test_stepping_is_deterministic():
    K = _kernels()
    tp = F.pack_track(SMALL)
    z = np.zeros((2, SMALL.layout.n_dof))
    loads = np.repeat(_wheelset_loads(SMALL, fy=-2e4)[None], 2, axis=0)
    runs = [K.step_track_taichi(tp, z, z, z, loads, 1e-4, 300, speed=27.8, distance=0.0, first=True)]
    runs.append(K.step_track_taichi(tp, z, z, z, loads, 1e-4, 300, speed=27.8, distance=0.0, first=True))
    for a, b in zip(runs[0], runs[1]):
        np.testing.assert_array_equal(a, b)


# --------------------------------------------------------------------------------------------------
# Modes (physics_reference 7.3 item 5)


def test_modes_are_mass_orthonormal_and_omega_exact():
    p = SMALL
    tp = F.pack_track(p)
    x = np.linspace(0.0, p.section_length, 20001)
    sines = R.mode_sines(tp, x[None], 30)[0]  # (n_x, 30)
    z = tp[0, F.T_NORM_B] * sines
    phi = tp[0, F.T_NORM_T] * sines
    gram_b = p.rail_mass * np.trapezoid(z[:, :, None] * z[:, None, :], x, axis=0)
    rho_i0 = p.rail_density * p.rail_polar_inertia
    gram_t = rho_i0 * np.trapezoid(phi[:, :, None] * phi[:, None, :], x, axis=0)
    np.testing.assert_allclose(gram_b, np.eye(30), atol=1e-7)  # trapezoid error ~ (k pi dx / L)^2 / 12
    np.testing.assert_allclose(gram_t, np.eye(30), atol=1e-7)
    # With no supports and no damping, the RHS of a unit mode is -omega_k^2 exactly
    free = replace(p, pad_kv=0.0, pad_cv=0.0, pad_kl=0.0, pad_cl=0.0, pad_width=1e-9, modal_damping=0.0)
    tpf = F.pack_track(free)
    lay = free.layout
    for fam, ei in ((F.FAMILY_VERTICAL, p.rail_iy), (F.FAMILY_LATERAL, p.rail_iz), (F.FAMILY_TORSION, None)):
        n = lay.family_size(fam)
        k = np.arange(1, n + 1)
        if ei is None:
            omega = (k * np.pi / p.section_length) * np.sqrt(p.rail_torsion_stiffness / rho_i0)
        else:
            omega = (k * np.pi / p.section_length) ** 2 * np.sqrt(p.rail_modulus * ei / p.rail_mass)
        # Closed forms (free-free modes of a simply supported beam / string, physics_reference 7.3
        # item 5): round-off only (1e-15 for the same formula, 1e-13 through the RHS's sums and the
        # Taichi sine recurrence).
        np.testing.assert_allclose(free.mode_frequencies(fam), omega, rtol=1e-15)
        for side in (0, 1):
            state = np.zeros((n, lay.n_dof))
            state[np.arange(n), np.arange(lay.n_dof)[lay.modes(side, fam)]] = 1.0
            acc = R.track_accelerations_numpy(tpf, state, np.zeros_like(state))
            np.testing.assert_allclose(np.diag(acc[:, lay.modes(side, fam)]), -(omega**2), rtol=1e-13)
            acc_t = _kernels().track_accelerations_taichi(tpf, state, np.zeros_like(state))
            np.testing.assert_allclose(np.diag(acc_t[:, lay.modes(side, fam)]), -(omega**2), rtol=1e-13)
    # physics_reference 3.2's numbers: sqrt(EI/m) = 330.5 and 133 m^2/s, sqrt(GK/rho I0) = 819 m/s
    # Reference's precision: physics_reference 3.2 prints these to 0.1 (or 1) m^2/s, m/s.
    assert tp[0, F.T_C_V] == pytest.approx(330.5, abs=0.1)
    assert tp[0, F.T_C_L] == pytest.approx(133.4, abs=0.1)
    assert tp[0, F.T_C_T] == pytest.approx(819.3, abs=0.1)


# --------------------------------------------------------------------------------------------------
# Linear system: reciprocity, statics, receptance


def test_stiffness_and_damping_are_symmetric():
    for shift in (0.0, 0.37):
        mass, c, k = R.track_matrices(SMALL, shift)
        assert np.all(mass > 0)
        # Reciprocity (Maxwell-Betti): K and C of a linear elastic system are symmetric; the probing
        # sums give round-off of the largest entry (1e-12).
        np.testing.assert_allclose(k, k.T, rtol=0, atol=1e-12 * np.abs(k).max())
        np.testing.assert_allclose(c, c.T, rtol=0, atol=1e-12 * np.abs(c).max())
        assert np.linalg.eigvalsh(k / np.sqrt(np.outer(mass, mass))).min() > 0  # supported: positive definite


@pytest.mark.parametrize("shift", [0.0, 0.3])  # load over a sleeper, mid-bay
def test_static_deflection_close_to_winkler(shift):
    p = LONG
    loads = _wheelset_loads(p)
    q = R.static_solution(p, loads, shift)
    tp = F.pack_track(p)
    rs = R.rail_state_at(tp, q[None], np.zeros((1, q.size)), loads[None, :, 0, F.LOAD_X])
    dz = rs[0, 0, :, 1]
    # Symmetry: round-off. Winkler: the continuous-support closed form vs discrete sleepers, +-10 %
    # (physics_reference 3.1). Pad loads sum to the wheel load up to the load carried by the ballast
    # shear and the truncated modes (1e-3, judged).
    assert dz[0] == pytest.approx(dz[1], rel=1e-12)  # symmetric
    assert -dz[0] * 1e3 == pytest.approx(_WINKLER_MM, rel=0.10)
    pads = R.pad_forces_numpy(tp, q[None], np.zeros((1, q.size)), [shift])
    assert pads[0, :, 0, 1].sum() == pytest.approx(70e3, rel=1e-3)  # the pads carry the wheel load
    assert np.abs(rs[0, 0, :, [0, 2]]).max() < 1e-15  # no lateral or roll response


def test_receptance_at_low_frequency_is_static():
    p = replace(SMALL, section_length=24.0, n_vertical=40, n_lateral=40, n_torsion=60)
    mass, c, k = R.track_matrices(p, 0.2)
    tp = F.pack_track(p)
    n = p.layout.n_dof
    zero = np.zeros((1, n))
    f = mass * R.track_accelerations_numpy(tp, zero, zero, _wheelset_loads(p, fy=-2e4)[None], 0.2)[0]
    static = np.linalg.solve(k, f)
    omega = 2 * np.pi * 2.0  # 2 Hz, far below the track's first resonance (~100 Hz)
    dyn = np.linalg.solve(k - omega**2 * np.diag(mass) + 1j * omega * c, f)
    lay = p.layout
    for fam in (F.FAMILY_VERTICAL, F.FAMILY_LATERAL, F.FAMILY_TORSION):
        sl = lay.modes(0, fam)
        scale = np.abs(static[sl]).max()
        # Physics: at 2 Hz, 50 x below the first resonance, the dynamic amplification 1 / (1 - (f /
        # f1)^2) differs from 1 by ~4e-4; 1 % of the peak is judged.
        np.testing.assert_allclose(np.abs(dyn[sl]), np.abs(static[sl]), rtol=0, atol=0.01 * scale)


# --------------------------------------------------------------------------------------------------
# Time stepping: energy, symmetry, side coupling, support shift, convergence


def _energy(p, x, v, matrices):
    mass, _, k = matrices
    return 0.5 * np.sum(mass * v * v, axis=-1) + 0.5 * np.einsum("wi,ij,wj->w", x, k, x)


def test_energy_conserved_without_damping_and_decays_with_it():
    K = _kernels()
    undamped = replace(SMALL, modal_damping=0.0, pad_cv=0.0, pad_cl=0.0, ballast_cv=0.0, ballast_cl=0.0,
                       subgrade_c=0.0, shear_c=0.0)  # fmt: skip
    rng = np.random.default_rng(3)
    n = SMALL.layout.n_dof
    x0 = rng.normal(size=(1, n)) * 1e-5
    v0 = rng.normal(size=(1, n)) * 1e-3
    zero_loads = np.zeros((1, 4, 2, 4))
    for p, damped in ((undamped, False), (SMALL, True)):
        tp = F.pack_track(p)
        mats = R.track_matrices(p, 0.0)
        e0 = _energy(p, x0, v0, mats)[0]
        x, v, ap, s = x0, v0, np.zeros_like(x0), 0.0
        energies = []
        for chunk in range(20):
            x, v, ap, s, _ = K.step_track_taichi(tp, x, v, ap, zero_loads, 1e-4, 250, speed=0.0, distance=s,
                                                 first=chunk == 0)  # fmt: skip
            energies.append(_energy(p, x, v, mats)[0])
        energies = np.array(energies) / e0
        if damped:
            assert energies[-1] < 1e-3 and np.all(np.diff(energies) < 0)
        else:
            # Zhai's method has no numerical damping below omega dt = 2; the energy only oscillates
            assert np.abs(energies - 1).max() < 0.02


def test_symmetric_vertical_load_gives_no_lateral_or_roll_response():
    K = _kernels()
    tp = F.pack_track(SMALL)
    lay = SMALL.layout
    z = np.zeros((1, lay.n_dof))
    loads = _wheelset_loads(SMALL, x=5.3)[None]
    x, v, ap, s, hist = K.step_track_taichi(
        tp, z, z, z, loads, 1e-4, 2000, speed=27.8, distance=0.0, first=True
    )
    assert s[0] > 9 * SMALL.sleeper_spacing  # supports relabelled 9 times
    i = np.arange(lay.n_sleepers)
    quiet = [lay.modes(r, f) for r in (0, 1) for f in (F.FAMILY_LATERAL, F.FAMILY_TORSION)]
    for arr in (x, v, ap):
        for sl in quiet:
            assert np.all(arr[0, sl] == 0.0)
        assert np.all(arr[0, lay.sleeper(i, F.SLEEPER_Y)] == 0.0)
        assert np.all(arr[0, lay.sleeper(i, F.SLEEPER_ROLL)] == 0.0)
    vertical = [x[0, lay.modes(side, F.FAMILY_VERTICAL)] for side in (0, 1)]
    np.testing.assert_array_equal(vertical[0], vertical[1])
    assert hist[0, -1, K.H_DZ_LEFT] < -5e-4


def test_left_rail_load_reaches_the_right_rail_only_through_the_sleepers():
    K = _kernels()
    tp = F.pack_track(SMALL)
    lay = SMALL.layout
    z = np.zeros((1, lay.n_dof))
    loads = _wheelset_loads(SMALL, fy=-2e4, both=False)[None]
    right = slice(lay.n_rail, 2 * lay.n_rail)
    acc = R.track_accelerations_numpy(tp, z, z, loads, [0.1])
    assert np.all(acc[0, right] == 0.0) and np.abs(acc[0, : lay.n_rail]).max() > 0
    acc_t = K.track_accelerations_taichi(tp, z, z, loads, [0.1])
    assert np.all(acc_t[0, right] == 0.0)
    # after a few steps the sleepers (rigid, rolling) pass some of it on
    x, *_ = K.step_track_taichi(tp, z, z, z, loads, 1e-4, 50, speed=0.0, distance=0.1, first=True)
    left_v = np.abs(x[0, lay.modes(0, F.FAMILY_VERTICAL)]).max()
    right_v = np.abs(x[0, lay.modes(1, F.FAMILY_VERTICAL)]).max()
    assert 0 < right_v < left_v


def test_rail_forces_are_continuous_through_a_support_relabelling():
    """A sleeper slot leaves at x = 0 and one enters at x = L, where every mode shape vanishes."""
    tp = F.pack_track(SMALL)
    x, xd, loads, _ = _random_inputs(SMALL, 1, seed=4)
    eps = 1e-9
    before = R.track_accelerations_numpy(tp, x, xd, loads, [SMALL.sleeper_spacing - eps])
    x2 = R.shift_supports_numpy(tp, x, [1])
    xd2 = R.shift_supports_numpy(tp, xd, [1])
    after = R.track_accelerations_numpy(tp, x2, xd2, loads, [eps])
    rails = slice(0, SMALL.layout.sleeper_offset)
    scale = np.abs(before[0, rails]).max()
    # Continuity: the supports moved by 2 eps = 2e-9 m, so the forces change by ~ (their gradient) x
    # 2e-9 m; 1e-6 of the peak leaves room and catches a wrong relabelling (an O(1) change).
    np.testing.assert_allclose(after[0, rails], before[0, rails], rtol=0, atol=1e-6 * scale)
    inner = slice(SMALL.layout.sleeper(1, 0), SMALL.layout.sleeper(SMALL.n_sleepers - 2, 0))
    shifted = slice(SMALL.layout.sleeper(0, 0), SMALL.layout.sleeper(SMALL.n_sleepers - 3, 0))
    scale = np.abs(before[0, inner]).max()
    np.testing.assert_allclose(after[0, shifted], before[0, inner], rtol=0, atol=1e-6 * scale)


@functools.lru_cache(maxsize=None)
def _moving_load_peaks(params, dt, t_end=0.3, speed=27.8):
    """Peaks over the second half of a run of one wheelset (70 kN per wheel, 20 kN lateral on the left)."""
    K = _kernels()
    tp = F.pack_track(params)
    z = np.zeros((1, params.layout.n_dof))
    loads = _wheelset_loads(params, fy=-2e4)[None]
    n = int(round(t_end / dt))
    *_, hist = K.step_track_taichi(tp, z, z, z, loads, dt, n, speed=speed, distance=0.0, first=True)
    h = hist[0, n // 2 :]
    head = h[:, K.H_DY_LEFT] + 0.09 * h[:, K.H_ROLL_LEFT]  # lateral displacement of the rail top
    return {
        "deflection": np.abs(h[:, K.H_DZ_LEFT]).max(),
        "rail-top lateral": np.abs(head).max(),
        "rail-seat load": h[:, K.H_PAD_LEFT].max(),
    }


_CONVERGENCE_BASE = F.TrackParameters(section_length=30.0, n_vertical=50, n_lateral=50, n_torsion=75)
_CONVERGENCE_MORE = replace(_CONVERGENCE_BASE, n_vertical=60, n_lateral=60, n_torsion=90)


def test_moving_load_converges_with_modes_and_length():
    """More modes (x1.2, at dt = 5e-5 for the stiffer top mode), a longer section or half the step:
    < 2 % change of the peaks (the issue's criterion), except the rail-top lateral displacement under
    more modes, which does not converge that fast (the strict xfail below)."""
    base, more = _CONVERGENCE_BASE, _CONVERGENCE_MORE
    longer = replace(base, section_length=42.0, n_vertical=70, n_lateral=70, n_torsion=105)
    ref = _moving_load_peaks(base, 1e-4)
    assert ref["deflection"] == pytest.approx(_WINKLER_MM * 1e-3, rel=0.1)
    for name, params, dt in (("modes", more, 5e-5), ("length", longer, 1e-4), ("step", base, 5e-5)):
        got = _moving_load_peaks(params, dt)
        for key, value in ref.items():
            if name == "modes" and key == "rail-top lateral":
                continue
            assert got[key] == pytest.approx(value, rel=0.02), f"{name}: {key} {got[key]} vs {value}"


@pytest.mark.xfail(strict=True, reason="the rail roll under a point moment converges only like 1 / NT (torsion "
                   "is a string between the discrete seats; docs/track.md): 2.2 % for 1.2x the modes; a known limit of the "
                   "modal rail, not of the R400 run's peak forces (0.30 %, docs/track.md)")
def test_rail_top_lateral_converges_with_modes():
    ref = _moving_load_peaks(_CONVERGENCE_BASE, 1e-4)
    got = _moving_load_peaks(_CONVERGENCE_MORE, 5e-5)
    assert got["rail-top lateral"] == pytest.approx(ref["rail-top lateral"], rel=0.02)

"""EN 15302 Annex E benchmark E1-E9: our Delta-r(y) and conicity against the reference tables.

Reference data (test use only, provenance in tests/data/README.md): profiles RUIC519A/B/H/I and
SUIC519A, reference Delta-r and conicity tables in tests/data/en15302/.
"""

from __future__ import annotations

import numpy as np
import pytest

from taichi_wr.en15302 import CASES, case_model, contact_jump, find_data_dirs, read_en15302_reference, run_case
from taichi_wr.errors import ConfigError

from conftest import DATA

PROFILE_DIR, REFERENCE_DIR = find_data_dirs(DATA)


@pytest.fixture(scope="module")
def results():
    return {case: run_case(case, PROFILE_DIR, REFERENCE_DIR) for case in CASES}


@pytest.mark.parametrize("case", [c for c in CASES if c != "E3"])
def test_conicity_inside_annex_f_band(results, case):
    r = results[case]
    assert r.amplitude_mm.size == 66, "every tabulated amplitude 1.0..7.5 mm is evaluated"
    outside = ~((r.conicity >= r.lower) & (r.conicity <= r.upper))
    assert not outside.any(), f"{case}: outside the band at {r.amplitude_mm[outside]} mm"


def test_e3_inside_band_except_at_its_contact_jump(results):
    """E3's Delta-r jumps from the tread to the flange root. Our geometry puts the jump at
    y = 2.496 mm (the two minima of the distance function differ by 1.75 um per 0.01 mm there),
    the reference between 2.5 and 2.6 mm; the amplitudes 2.5 and 2.6 mm straddle that difference
    and are the only ones outside the band."""
    r = results["E3"]
    outside = ~((r.conicity >= r.lower) & (r.conicity <= r.upper))
    np.testing.assert_allclose(r.amplitude_mm[outside], [2.5, 2.6])
    assert r.passed is False


@pytest.mark.parametrize("case", ["E1", "E4", "E9"])
def test_delta_r_function_matches_the_reference_on_the_tread(results, case):
    r = results[case]
    ref = read_en15302_reference(case, REFERENCE_DIR)
    ours = np.interp(ref.y_m, r.y_m, r.delta_r_m)
    tread = np.abs(ref.y_m) <= 0.005
    dev = np.abs(ours - ref.delta_r_m)[tread]
    # Rigid zero-roll Delta-r on the tread: measured max 0.094 (E1), 0.080 (E4), 0.097 (E9) mm,
    # median 0.025 / 0.017 / 0.012 mm. The reference rises smoothly where our C1 steps between
    # minima of the near-conformal tread that differ by < 1 um; an independent rigid recomputation
    # (outside this repository) finds the same maxima (0.092, 0.081, 0.095 mm); docs/validation.md
    # section 5.
    assert np.max(dev) < 1.0e-4
    assert np.median(dev) < 3.0e-5


def _independent_jump_en_mm(wheel_file, lo_mm, hi_mm):
    """EN y [mm] of the tread-to-flange-root jump of a right wheel, recomputed without taichi_wr's
    geometry: SciPy cubic splines through the files, the vertical gap on a 1 um wheel grid, zero
    roll, bisection on (tread minimum - flange-root minimum); scripts/en15302_jump_study.py does
    the same for every treatment of docs/validation.md section 5."""
    from scipy.interpolate import CubicSpline

    w = np.loadtxt(PROFILE_DIR / wheel_file)
    r = np.loadtxt(PROFILE_DIR / "SUIC519A.dat")
    wheel, rail = CubicSpline(w[:, 0], w[:, 1]), CubicSpline(r[:, 0], r[:, 1])
    yw = np.arange(-40.0, 30.0, 0.001)

    def minima_difference(y):
        ok = (yw + y >= r[0, 0]) & (yw + y <= r[-1, 0])
        g = wheel(yw[ok]) - rail(yw[ok] + y)
        tread = yw[ok] > -5.0
        return g[tread].min() - g[~tread].min()

    lo, hi = lo_mm, hi_mm
    assert minima_difference(lo) < 0.0 < minima_difference(hi)
    while hi - lo > 1e-7:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if minima_difference(mid) < 0.0 else (lo, mid)
    return 0.5 * (lo + hi)


def test_contact_jumps_where_e3_and_e2_cannot_both_meet_the_reference():
    """E3's failure pinned: our tread-to-flange-root jump of wheel H lies at EN y = 2.49583 mm,
    4.2 um short of the reference interval (2.5, 2.6], while wheel B's (E2) lies 1.1 um inside
    its (2.9, 3.0]. B - H = 0.50309 mm > 0.5 mm under every interpolation, discretisation and
    smoothing of the profiles tried (docs/validation.md section 5), so no common lateral
    placement (gauge, flange-back distance, rail origin) puts both inside."""
    jumps = {}
    for case, wheel_file, lo, hi in (("E3", "RUIC519H.dat", 2.3, 2.7), ("E2", "RUIC519B.dat", 2.8, 3.2),
                                     ("E4", "RUIC519I.dat", 1.6, 1.9)):
        model = case_model(case, PROFILE_DIR)
        # Project y counts to the left: the right wheel (side 1) meets its flange root at project y < 0.
        ours = -contact_jump(model, -lo * 1e-3, -hi * 1e-3, side=1) * 1e3
        independent = _independent_jump_en_mm(wheel_file, lo, hi)
        assert abs(ours - independent) < 2e-5, (case, ours, independent)  # measured < 0.01 um
        # The left wheel jumps at the mirrored displacement (both wheels of E2-E4 are the same profile).
        assert abs(-contact_jump(model, lo * 1e-3, hi * 1e-3, side=0) * 1e3 + ours) < 1e-5
        jumps[case] = ours
    np.testing.assert_allclose([jumps["E3"], jumps["E2"], jumps["E4"]], [2.49583, 2.99893, 1.72511], atol=2e-5)
    assert jumps["E3"] < 2.5 and 1.7 < jumps["E4"] <= 1.8 and 2.9 < jumps["E2"] <= 3.0
    assert jumps["E2"] - jumps["E3"] > 0.5


def test_contact_jump_rejects_a_bracket_without_a_jump():
    model = case_model("E3", PROFILE_DIR)
    with pytest.raises(ConfigError, match="no contact jump"):
        contact_jump(model, -1.0e-3, -2.0e-3)
    with pytest.raises(ConfigError, match="side"):
        contact_jump(model, -2.3e-3, -2.7e-3, side=2)


def test_e3_at_a_finer_delta_r_step_fails_at_2_6_mm_alone():
    """Delta-r every 0.01 mm (EN 15302 allows up to 0.1): the jump at 2.49583 mm is then resolved
    to 0.01 mm and 2.5 mm enters the band; 2.6 mm stays outside, because a jump below 2.5 mm
    gives tan gamma_e >= 0.115 there at any sampling (upper bound 0.112; docs/validation.md section 5)."""
    r = run_case("E3", PROFILE_DIR, REFERENCE_DIR, y_step=1.0e-5)
    outside = ~((r.conicity >= r.lower) & (r.conicity <= r.upper))
    np.testing.assert_allclose(r.amplitude_mm[outside], [2.6])
    at = {a: c for a, c in zip(np.round(r.amplitude_mm, 1), r.conicity)}
    assert 0.112 < at[2.6] < 0.118 and at[2.5] <= 0.037


def test_validate_script_rejects_a_y_step_outside_the_standard(tmp_path, capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "validate_en15302.py"
    spec = importlib.util.spec_from_file_location("validate_en15302", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--refdata", str(DATA), "--out", str(tmp_path / "r.csv"), "--y-step", "0.2"]) == 2
    assert "--y-step 0.2" in capsys.readouterr().err

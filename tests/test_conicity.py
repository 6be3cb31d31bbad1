"""EN 15302 equivalent conicity (taichi_wr.conicity): closed forms, Annex E benchmark, errors."""

from __future__ import annotations

import csv
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from taichi_wr.conicity import (
    STATUS_NEUTRAL,
    STATUS_NO_OSCILLATION,
    STATUS_OK,
    en_to_project,
    equivalent_conicity,
    linear_conicity_from_slope,
    max_amplitude_m,
    write_conicity_csv,
)
from taichi_wr.en15302 import EN15302_CASES, annex_f_tolerance, read_en15302_reference
from taichi_wr.errors import ConfigError
from taichi_wr.plotting import plot_conicity

MM = 1e-3


@pytest.fixture(scope="module")
def en_dir(data_dir):
    return data_dir / "en15302"


# ---------------------------------------------------------------------------------------- closed form
@pytest.mark.parametrize("n", [3, 17, 161, 801])
@pytest.mark.parametrize("lam", [0.05, 0.2])
def test_cone_gives_lambda_and_klingel_wavelength(n, lam):
    e, r0 = 0.7465, 0.43
    y = np.linspace(-8 * MM, 8 * MM, n)
    amps = np.arange(1.0, 8.0001, 0.1) * MM  # many turning points exactly on sample points
    res = equivalent_conicity(y, 2 * lam * y, amps, e_m=e, r0_m=r0)
    # Closed form (verification): for a cone the orbit integral is the exact arcsine form, tan
    # gamma_e = lambda and L = 2 pi sqrt(r0 e / lambda) (Klingel); measured within 3e-15, 1e-9
    # leaves room for the quadrature's round-off on fine samplings. The amplitudes are sample
    # points: 1e-12.
    assert np.all(res.status == STATUS_OK)
    np.testing.assert_allclose(res.tan_gamma_e, lam, rtol=1e-9)
    np.testing.assert_allclose(res.wavelength_m, 2 * math.pi * math.sqrt(r0 * e / lam), rtol=1e-9)
    np.testing.assert_allclose(res.y_right_m - res.y_left_m, 2 * amps, rtol=1e-12)
    assert linear_conicity_from_slope(2 * lam) == pytest.approx(lam)


def test_klingel_example_value():
    y = np.linspace(-0.01, 0.01, 201)
    res = equivalent_conicity(y, 0.1 * y, [3 * MM], e_m=0.7465, r0_m=0.43)
    # Reference's precision: the Klingel example prints 15.92 m (2 decimals, half a unit 0.005 m;
    # measured 15.92003).
    assert res.wavelength_m[0] == pytest.approx(15.92, abs=0.005)
    assert res.tan_gamma_e[0] == pytest.approx(0.05, rel=1e-12)


def test_offset_cone_is_centred_on_its_equilibrium():
    lam, y0 = 0.1, -1.3 * MM  # Δr(0) = -2 λ y0 != 0, like different wheel diameters
    y = np.linspace(-8 * MM, 8 * MM, 161)
    # Closed form as for the centred cone (1e-9, measured ~1e-15); the centre is an input sample
    # offset, round-off only.
    res = equivalent_conicity(y, 2 * lam * (y - y0), np.array([1.0, 3.0, 6.0]) * MM)
    np.testing.assert_allclose(res.tan_gamma_e, lam, rtol=1e-9)
    np.testing.assert_allclose(res.centre_m, y0, atol=1e-12)


def test_conicity_independent_of_e_and_r0_wavelength_scales():
    y = np.linspace(-6 * MM, 6 * MM, 121)
    d = 0.3 * y + 400.0 * y**2 * np.sign(y) + 2e4 * y**3  # nonlinear, restoring
    amps = np.array([1.0, 2.5, 5.0]) * MM
    a = equivalent_conicity(y, d, amps, e_m=0.75, r0_m=0.46)
    b = equivalent_conicity(y, d, amps, e_m=0.71758, r0_m=0.5)
    # Scaling laws (exact: tan gamma_e does not depend on e, r0; L ~ sqrt(e r0)): round-off only.
    np.testing.assert_allclose(a.tan_gamma_e, b.tan_gamma_e, rtol=1e-13)
    np.testing.assert_allclose(b.wavelength_m / a.wavelength_m, math.sqrt(0.71758 * 0.5 / (0.75 * 0.46)), rtol=1e-13)
    np.testing.assert_allclose(a.tan_gamma_e, (2 * np.pi / a.wavelength_m) ** 2 * 0.75 * 0.46, rtol=1e-12)


def _shoot(y, d, y1, e, r0):
    """Independent check: integrate the ODE from rest at y1 to the next ψ = 0 (half a period)."""
    k = 1.0 / (2 * e * r0)

    def rhs(_x, s):
        return [s[1], -k * np.interp(s[0], y, d)]

    def stop(_x, s):
        return s[1]

    stop.terminal = True
    stop.direction = -1
    sol = solve_ivp(rhs, (0.0, 200.0), [y1, 0.0], method="DOP853", events=stop, rtol=1e-11, atol=1e-15)
    assert sol.status == 1
    return 2.0 * sol.t_events[0][0], sol.y_events[0][0][0]


@pytest.mark.parametrize("case", ["E1", "E3", "E8"])
def test_quadrature_matches_ode_shooting(en_dir, case):
    ref = read_en15302_reference(case, en_dir)
    res = equivalent_conicity(ref.y_m, ref.delta_r_m, np.array([2.0, 3.3, 5.0]) * MM)
    for lam, y1, y2 in zip(res.wavelength_m, res.y_left_m, res.y_right_m, strict=True):
        lam_ode, y2_ode = _shoot(ref.y_m, ref.delta_r_m, y1, res.e_m, res.r0_m)
        # Reference's precision: the ODE helper (DOP853, rtol 1e-11, across the kinks of the
        # interpolated Delta-r); measured within 5.3e-10 relative and 5e-12 m, so 1e-6 and 1e-9 m
        # are loose but far below the 1e-3 a wrong branch gives.
        assert lam_ode == pytest.approx(lam, rel=1e-6)
        assert y2_ode == pytest.approx(y2, abs=1e-9)


# ----------------------------------------------------------------------------------- EN 15302 Annex E
def test_reference_files_read(en_dir):
    counts = {"E1": 137, "E4": 143, "E6": 138, "E7": 136, "E8": 142}
    for case, (y0, y1) in EN15302_CASES.items():
        ref = read_en15302_reference(case, en_dir)
        assert ref.y_en_mm[0] == pytest.approx(y0) and ref.y_en_mm[-1] == pytest.approx(y1)
        assert ref.y_en_mm.size == ref.delta_r_en_mm.size == counts.get(case, 137)
        assert ref.amplitude_mm.size == 66 and ref.amplitude_mm[0] == 1.0 and ref.amplitude_mm[-1] == 7.5
        assert np.all(np.diff(ref.y_m) > 0)
        # project convention: Δr_ours(y) = -Δr_EN(-y)
        np.testing.assert_allclose(ref.delta_r_m, -np.interp(-ref.y_m, ref.y_en_mm * MM, ref.delta_r_en_mm * MM))
    e8 = read_en15302_reference("e8", en_dir)
    assert e8.delta_r_en_mm[0] == -10.079
    e5 = read_en15302_reference("E5", en_dir)
    assert e5.delta_r_en_mm[np.argmin(np.abs(e5.y_en_mm))] == pytest.approx(1.0)  # r_right - r_left
    np.testing.assert_allclose(annex_f_tolerance([0.02, 0.3]), [0.01, 0.05])


# Max |tan γe - reference| found over ŷ = 1.0 .. min(7.5, range) mm: the reference is given to
# 3 decimals, so 0.0005 is rounding; E5's Δr file is not E1 + 1 (tests/data/README.md) and deviates more.
# Regression pins (measured maxima, not reference values): MAX_DEV freezes today's deviations just
# above the measured ones, so that a change of the quadrature shows; the validation against EN 15302
# is the Annex F tolerance checked first in the test.
MAX_DEV = {"E1": 0.0006, "E2": 0.0006, "E3": 0.0008, "E4": 0.0006, "E5": 0.0065,
           "E6": 0.0006, "E7": 0.0008, "E8": 0.0006, "E9": 0.0007}  # fmt: skip


@pytest.mark.parametrize("case", list(EN15302_CASES))
def test_en15302_annex_e_benchmark(en_dir, case):
    ref = read_en15302_reference(case, en_dir)
    amax = max_amplitude_m(ref.y_m, ref.delta_r_m)
    sel = ref.amplitude_mm * MM <= amax * (1 + 1e-9)
    assert sel.sum() >= 40  # 1.0 .. >= 4.9 mm everywhere
    res = equivalent_conicity(ref.y_m, ref.delta_r_m, ref.amplitude_mm[sel] * MM)
    dev = np.abs(res.tan_gamma_e - ref.tan_gamma_e[sel])
    tol = annex_f_tolerance(ref.tan_gamma_e[sel])
    assert np.all(dev <= np.maximum(tol, 1e-3)), (case, ref.amplitude_mm[sel][dev > tol])
    assert dev.max() <= MAX_DEV[case], (case, dev.max())
    assert np.all(res.status != STATUS_NO_OSCILLATION)
    if case == "E4":  # flat Δr = 0 zone: infinite wavelength, conicity 0 as in the standard
        flat = ref.amplitude_mm[sel] <= 1.7 + 1e-9
        assert np.all(res.status[flat] == STATUS_NEUTRAL) and np.all(res.tan_gamma_e[flat] == 0.0)
        assert np.all(np.isinf(res.wavelength_m[flat]))
    # amplitudes that the sampled range cannot hold are refused, never extrapolated
    if not sel.all():
        with pytest.raises(ConfigError, match=r"beyond the sampled .*range"):
            equivalent_conicity(ref.y_m, ref.delta_r_m, [ref.amplitude_mm[~sel][0] * MM])


def test_en_convention_gives_same_conicity(en_dir):
    ref = read_en15302_reference("E6", en_dir)
    amps = np.array([1.0, 2.0, 4.0]) * MM
    ours = equivalent_conicity(ref.y_m, ref.delta_r_m, amps)
    en = equivalent_conicity(ref.y_en_mm * MM, ref.delta_r_en_mm * MM, amps)
    np.testing.assert_allclose(ours.tan_gamma_e, en.tan_gamma_e, rtol=1e-12)
    np.testing.assert_allclose(ours.centre_m, -en.centre_m, atol=1e-12)
    y, d = en_to_project(ref.y_en_mm, ref.delta_r_en_mm)
    np.testing.assert_array_equal(y, ref.y_m)
    assert ours.centre_m[0] > 0  # Δr_EN(0) = +1 mm: r_right > r_left, wheelset runs left of centre


# -------------------------------------------------------------------------------------------- errors
def test_amplitude_out_of_range_message():
    y = np.linspace(-5 * MM, 5 * MM, 101)
    with pytest.raises(ConfigError, match=r"amplitude 6 mm .*\[-5, 5\] mm.*largest amplitude available: 5 mm"):
        equivalent_conicity(y, 0.2 * y, [2 * MM, 6 * MM])


def test_too_few_points_and_bad_samples():
    with pytest.raises(ConfigError, match="at least 3 samples"):
        equivalent_conicity([0.0, 1e-3], [0.0, 1e-4], [1e-4])
    with pytest.raises(ConfigError, match="strictly increasing"):
        equivalent_conicity([-1e-3, 1e-3, 0.0, 2e-3], [0, 0, 0, 0], [1e-4])
    with pytest.raises(ConfigError, match="strictly increasing"):
        equivalent_conicity([-1e-3, 0.0, 0.0, 2e-3], [0, 0, 0, 0], [1e-4])
    with pytest.raises(ConfigError, match="same length"):
        equivalent_conicity([-1e-3, 0.0, 1e-3], [0, 0], [1e-4])
    with pytest.raises(ConfigError, match="finite"):
        equivalent_conicity([-1e-3, 0.0, 1e-3], [0, np.nan, 0], [1e-4])
    y = np.linspace(-5 * MM, 5 * MM, 11)
    with pytest.raises(ConfigError, match="amplitudes_m must be positive"):
        equivalent_conicity(y, 0.1 * y, [0.0])
    with pytest.raises(ConfigError, match="e_m must be a positive"):
        equivalent_conicity(y, 0.1 * y, [1e-3], e_m=-0.75)


def test_non_restoring_raises_or_is_flagged():
    y = np.linspace(-5 * MM, 5 * MM, 101)
    with pytest.raises(ConfigError, match="no periodic solution for amplitude 2 mm"):
        equivalent_conicity(y, -0.1 * y, [2 * MM])
    res = equivalent_conicity(y, -0.1 * y, [1 * MM, 2 * MM], strict=False)
    assert list(res.status) == [STATUS_NO_OSCILLATION] * 2
    assert np.all(np.isnan(res.tan_gamma_e)) and not res.ok.any()


def test_zero_delta_r_is_neutral():
    y = np.linspace(-5 * MM, 5 * MM, 101)
    res = equivalent_conicity(y, np.zeros_like(y), [1 * MM, 4 * MM])
    assert list(res.status) == [STATUS_NEUTRAL] * 2
    assert np.all(res.tan_gamma_e == 0.0) and np.all(np.isinf(res.wavelength_m))


def test_csv_and_plot(tmp_path, en_dir):
    ref = read_en15302_reference("E3", en_dir)
    res = equivalent_conicity(ref.y_m, ref.delta_r_m, np.arange(1.0, 6.01, 0.5) * MM)
    path = write_conicity_csv(tmp_path / "c.csv", res)
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["amplitude_mm", "tan_gamma_e", "wavelength_m"]
    assert len(rows) == 11 and float(rows[0]["amplitude_mm"]) == 1.0
    # The CSV's precision: tan_gamma_e is written with 9 significant digits (%.9g: 5e-9 relative).
    assert float(rows[4]["tan_gamma_e"]) == pytest.approx(res.tan_gamma_e[4], rel=1e-8)
    png = plot_conicity(tmp_path / "c.png", ref.y_m, ref.delta_r_m, res, title="EN 15302 E3")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_moved_names_are_still_importable_from_conicity():
    import taichi_wr.conicity as conicity  # noqa: PLC0415
    import taichi_wr.en15302 as en15302  # noqa: PLC0415
    import taichi_wr.plotting as plotting  # noqa: PLC0415

    for name in ("EN15302_CASES", "EN15302Reference", "annex_f_tolerance", "read_ben", "read_dr_ce",
                 "read_en15302_reference"):
        assert getattr(conicity, name) is getattr(en15302, name)
        assert name in dir(conicity)
    assert conicity.plot_conicity is plotting.plot_conicity
    with pytest.raises(AttributeError, match="no_such_name"):
        conicity.no_such_name  # noqa: B018


def test_conicity_module_imports_neither_the_benchmark_nor_matplotlib():
    unwanted = ("taichi", "matplotlib", "taichi_wr.en15302", "taichi_wr.plotting")
    code = f"import sys, taichi_wr.conicity; sys.exit(any(m in sys.modules for m in {unwanted!r}))"
    subprocess.run([sys.executable, "-c", code], check=True)

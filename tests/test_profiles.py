"""Profile readers, validation, canonical form, splines, discretisation and hollow wear.

Reference data: ``tests/data`` (see ``tests/data/README.md``) and the shipped ``profiles/``.
No Taichi kernels are used here.
"""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

from taichi_wr.errors import ConfigError, ProfileError
from taichi_wr.profiles import (
    Profile,
    ProfileSpline,
    ProfileWarning,
    discretise_wheel,
    hollow_wear,
    read_miniprof,
    read_profile,
    read_simpack,
    read_xy,
    write_contact_xy,
)

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).resolve().parent.parent
PROFILES = ROOT / "profiles"
MM = 1e-3


def _tip(p: Profile) -> tuple[float, float]:
    """(u, h) of the highest point [mm]."""
    i = int(np.argmax(p.h))
    return p.u[i] / MM, p.h[i] / MM


def _lma_new() -> Profile:
    return read_xy(
        PROFILES / "LMA_reconstructed.txt", kind="wheel", units="mm", flange_side="negative", z_up=False
    )


# ------------------------------------------------------------------------------------------------
# Real files
# ------------------------------------------------------------------------------------------------


def test_simpack_s1002_manchester():
    p = read_profile(DATA / "MBench_S1002_v3.prw")
    assert p.kind == "wheel" and p.n_points == 399 and p.lateral_sign == 1.0
    # Reading on values of a real file: u_min, u_max are its end samples after mirror.y and
    # inversion, to its 6 printed decimals (reference precision). The flange tip: the S1002 design
    # (28 mm high, about 55 mm from the taping line), to the sample spacing around it (0.1 mm;
    # measured -54.892) and 1e-3 mm (measured 27.9995). h.min: regression pin of the file's lowest
    # point (measured -2.63568 mm); r = r0 at u = 0 to 1e-3 mm (the file's taping line).
    assert p.u_min / MM == pytest.approx(-69.612628, abs=1e-6)  # mirror.y + inversion applied
    assert p.u_max / MM == pytest.approx(60.0, abs=1e-9)
    u_tip, h_tip = _tip(p)
    assert u_tip == pytest.approx(-54.9, abs=0.1) and h_tip == pytest.approx(28.0, abs=1e-3)
    assert p.h.min() / MM == pytest.approx(-2.636, abs=1e-3)
    assert abs(ProfileSpline(p).height(0.0)) < 1e-3 * MM  # taping line: r = r0 at u = 0
    assert p.suggested_smoothing == 0.0


def test_simpack_uic60_canted_and_ban_equivalence():
    prr = read_profile(DATA / "MBench_UIC60_v3.prr")
    ban = read_profile(DATA / "MBench_UIC60_v3.ban")
    assert prr.kind == ban.kind == "rail"
    assert prr.n_points == ban.n_points == 495
    np.testing.assert_array_equal(prr.u, ban.u)
    np.testing.assert_array_equal(prr.h, ban.h)
    assert prr.lateral_sign == 1.0 and ban.lateral_sign == -1.0
    u_top, h_top = _tip(prr)
    # The file's values: its origin is the top of the canted head to about 1 mm in u (measured -0.18
    # mm) and 1e-3 mm in h (measured -6e-5 mm); u_min and h.min to the file's printed decimals
    # (measured -43.704898, -38.510726).
    assert abs(u_top) < 1.0 and abs(h_top) < 1e-3  # origin = (about) the highest point of the canted head
    assert prr.u_min / MM == pytest.approx(-43.7049, abs=1e-3)  # gauge face at negative u
    assert prr.h.min() / MM == pytest.approx(-38.510726, abs=1e-6)


def test_ban_to_file_lateral_round_trip():
    ban = read_profile(DATA / "MBench_UIC60_v3.ban")
    raw = np.loadtxt([ln.lstrip('"') for ln in (DATA / "MBench_UIC60_v3.ban").read_text().splitlines()[31:]])
    y_file = ban.to_file_lateral_mm(ban.u)
    # Round trips of the file's own numbers: round-off only.
    np.testing.assert_allclose(np.sort(y_file), np.sort(raw[:, 0]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(ban.from_file_lateral_mm(y_file), ban.u, rtol=0, atol=1e-18)
    assert ban.to_file_lateral_mm(0.001) == pytest.approx(-1.0)


def test_uic60_true_vertical_sides_need_bounds():
    with pytest.raises(ProfileError) as exc:
        read_profile(DATA / "uic60_true.prr")
    msg = str(exc.value)
    assert "uic60_true.prr:12" in msg and "vertical segment" in msg and "bounds" in msg
    p = read_profile(DATA / "uic60_true.prr", bounds=(-40.4, 40.4))
    assert p.kind == "rail" and p.u_min / MM >= -40.4 and p.u_max / MM <= 40.4
    u_top, h_top = _tip(p)
    # Design profile (UIC 60, uncanted): crown on the axis (round-off), symmetric head to 1e-3 mm
    # (measured 5.6e-5 mm: the digitised file), crown radius R300 to 1e-3 relative (measured
    # -7.9e-5).
    assert abs(u_top) < 1e-9 and abs(h_top) < 1e-9  # uncanted, crown on the axis
    spline = ProfileSpline(p)
    u = np.linspace(-0.035, 0.035, 71)
    np.testing.assert_allclose(spline.height(u), spline.height(-u), atol=1e-3 * MM)  # symmetric head
    crown = np.linspace(-0.009, 0.009, 181)
    assert spline.curvature(crown).mean() == pytest.approx(1 / 0.300, rel=1e-3)  # crown R300, convex


def test_measured_worn_pair():
    wheel = read_profile(DATA / "worn_high_mileage.prw")
    assert wheel.kind == "wheel" and wheel.n_points == 638
    # Regression pins of a measured file (no design values exist for a worn wheel): its end samples
    # (measured 3.934136 mm, 1e-3 mm) and the flange tip height (measured 35.3617 mm, 0.01 mm).
    assert wheel.u_min / MM == pytest.approx(3.933784, abs=1e-3) and wheel.u_max / MM == pytest.approx(
        143.44084
    )
    u_tip, h_tip = _tip(wheel)
    # origin at the flange back: the flange tip is at positive u, but on the flange side of the profile
    assert 15 < u_tip < 25 and h_tip == pytest.approx(35.36, abs=0.01)
    with pytest.raises(ProfileError) as exc:
        read_profile(DATA / "site_b_hr.prr")
    assert "site_b_hr.prr:12" in str(exc.value) and "not monotone" in str(exc.value)
    rail = read_profile(DATA / "site_b_hr.prr", bounds=(-35.6, 35.4))
    assert rail.kind == "rail" and rail.n_points == 355
    assert rail.h.max() / MM == pytest.approx(0.0, abs=1e-9)


def test_miniprof_wheel_files():
    w = read_profile(DATA / "right-wheel-v1-pre-dry.whl")
    assert w.kind == "wheel" and w.n_points == 664 and w.lateral_sign == 1.0
    u_tip, h_tip = _tip(w)
    # The file's printed values (4 decimals): its highest sample, read back to the printed
    # precision.
    assert u_tip == pytest.approx(19.1051, abs=1e-4) and h_tip == pytest.approx(28.1481, abs=1e-4)
    assert w.u_max / MM == pytest.approx(143.2897)  # decreasing file, reversed
    # Car7216: the (Sd/Sh/qR) line is not data; the measured flange back and the flange tip back-track.
    with pytest.raises(ProfileError) as exc:
        read_miniprof(DATA / "Car7216_0001r.whl")
    assert "Car7216_0001r.whl:22" in str(exc.value) and "not monotone" in str(exc.value)
    with pytest.raises(ProfileError) as exc:
        read_miniprof(DATA / "Car7216_0001r.whl", bounds=(2.0, 130.0))
    assert "Car7216_0001r.whl:223" in str(exc.value)


def test_legend_lma_and_en15302_wheels():
    lma = read_profile(DATA / "LMA.txt", kind="wheel", z_up=False)
    # LMA design: the flange tip (-54, 28) mm lies on a sample (round-off). EN 15302 wheels A, B, H,
    # I: S1002's tip (-55, 28) mm to the sample spacing (0.1 mm; measured -55.015) and 1e-3 mm; r =
    # r0 at u = 0 to 0.01 mm (measured <= 3.5e-3 mm); their flange equals the Manchester S1002
    # within 3e-3 mm (measured 1.9e-3 mm: two independent digitisations of one design).
    assert lma.n_points == 1358 and _tip(lma) == pytest.approx((-54.0, 28.0), abs=1e-9)
    assert lma.u_min / MM == -70.0 and lma.u_max / MM == 65.0
    s1002 = ProfileSpline(read_profile(DATA / "MBench_S1002_v3.prw"))
    for letter in "ABHI":
        p = read_xy(DATA / f"RUIC519{letter}.dat", kind="wheel", z_up=True)
        assert p.n_points == 1001 and p.u_min / MM == -70.0 and p.u_max / MM == 65.0
        u_tip, h_tip = _tip(p)
        assert u_tip == pytest.approx(-55.0, abs=0.1) and h_tip == pytest.approx(28.0, abs=1e-3)
        assert abs(p.h[np.argmin(np.abs(p.u))]) < 0.01 * MM
        flange = (p.u >= -0.066) & (p.u <= -0.042)  # S1002 flange shared by A, B, H, I
        np.testing.assert_allclose(s1002.height(p.u[flange]), p.h[flange], atol=0.003 * MM)


def test_en15302_rail_and_bytebunny_s1002():
    rail = read_xy(DATA / "SUIC519A.dat", kind="rail", z_up=True)
    assert rail.n_points == 1001 and rail.u_min / MM == -32.5
    assert rail.h[0] / MM == pytest.approx(-14.0)  # gauge point, 14 mm below the datum
    # The file's values (measured 14.3325, 0.49178 mm); the ByteBunny S1002's tip is on a sample
    # (1e-6 mm), and it matches the Manchester S1002 within 3e-3 mm (measured 2.5e-3 mm: independent
    # digitisations).
    assert _tip(rail) == pytest.approx((14.3325, 0.492), abs=2e-3)
    with pytest.raises(ProfileError) as exc:
        read_xy(DATA / "S1002.wheel", kind="wheel", flange_side="positive", z_up=False)
    assert "S1002.wheel:4" in str(exc.value) and "vertical segment" in str(exc.value)
    b = read_profile(DATA / "S1002.wheel", flange_side="positive", z_up=False, bounds=(-64.0, 70.0))
    assert b.lateral_sign == -1.0 and b.n_points == 262
    assert _tip(b) == pytest.approx((-55.0, 28.0), abs=1e-6)
    np.testing.assert_allclose(b.to_file_lateral_mm(b.u)[[0, -1]], [69.5, -61.0])
    m = ProfileSpline(read_profile(DATA / "MBench_S1002_v3.prw"))
    inside = (b.u > -0.0695) & (b.u < 0.060)
    np.testing.assert_allclose(m.height(b.u[inside]), b.h[inside], atol=0.003 * MM)


# ------------------------------------------------------------------------------------------------
# SIMPACK options on synthetic files
# ------------------------------------------------------------------------------------------------

Y_BASE = np.linspace(-60.0, 60.0, 41)
Z_WHEEL = 20.0 * np.exp(-(((Y_BASE + 50.0) / 6.0) ** 2)) - 0.02 * Y_BASE  # CONTACT z (down) = h, flange at -y


def _simpack(path, y, z, *, type_=1, header=True, extra_lines=(), **options):
    opts = {"approx.smooth": 0.0, "mirror.y": 0, "mirror.z": 0, "inversion": 0, "units.len.f": 1000.0}
    opts.update({k.replace("_", "."): v for k, v in options.items()})
    lines = ["! synthetic", "% a percent comment"]
    if header:
        lines += ["header.begin", "  version = 1", f"  type = {type_}   ! 0 rail 1 wheel", "header.end"]
    lines += ["spline.begin", "  comment = 'test ! not a comment'"]
    lines += [f"  {k} = {v}" for k, v in opts.items()]
    lines += list(extra_lines)
    lines += ["  point.begin", "  ! y z"]
    lines += [f"    {float(a)!r} {float(b)!r}" for a, b in zip(y, z)]
    lines += ["  point.end", "spline.end"]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def base_wheel(tmp_path):
    return read_simpack(_simpack(tmp_path / "base.prw", Y_BASE, Z_WHEEL))


# The same numbers read through another convention (mirror, inversion, shift, rotation, units):
# equal up to round-off of the transformation (atol in m: 1e-15 to 1e-18 by the operations
# involved).
def _same(p: Profile, q: Profile, atol=1e-15):
    np.testing.assert_allclose(p.u, q.u, rtol=0, atol=atol)
    np.testing.assert_allclose(p.h, q.h, rtol=0, atol=atol)


def test_simpack_mirror_inversion(tmp_path, base_wheel):
    # The synthetic flange peak (-50 mm, tilted by -0.02 y) lies within one sample spacing (3 mm) of
    # -51 mm.
    assert base_wheel.n_points == 41 and _tip(base_wheel)[0] == pytest.approx(-51.0, abs=3.1)
    _same(read_simpack(_simpack(tmp_path / "my.prw", -Y_BASE, Z_WHEEL, mirror_y=1)), base_wheel)
    _same(read_simpack(_simpack(tmp_path / "mz.prw", Y_BASE, -Z_WHEEL, mirror_z=1)), base_wheel)
    _same(read_simpack(_simpack(tmp_path / "inv.prw", Y_BASE[::-1], Z_WHEEL[::-1], inversion=1)), base_wheel)
    both = _simpack(tmp_path / "both.prw", -Y_BASE[::-1], Z_WHEEL[::-1], mirror_y=1, inversion=1)
    _same(read_simpack(both), base_wheel)


def test_simpack_shift_rotate_units(tmp_path, base_wheel):
    _same(
        read_simpack(_simpack(tmp_path / "sh.prw", Y_BASE - 5.0, Z_WHEEL + 2.0, shift_y=5.0, shift_z=-2.0)),
        base_wheel,
        1e-17,
    )
    a = 0.05
    y_rot = math.cos(-a) * Y_BASE - math.sin(-a) * Z_WHEEL
    z_rot = math.sin(-a) * Y_BASE + math.cos(-a) * Z_WHEEL
    _same(read_simpack(_simpack(tmp_path / "rot.prw", y_rot, z_rot, rotate=a)), base_wheel, 1e-16)
    deg = read_simpack(
        _simpack(tmp_path / "deg.prw", y_rot, z_rot, rotate=math.degrees(a), units_ang_f=180 / math.pi)
    )
    _same(deg, base_wheel, 1e-16)
    metres = read_simpack(_simpack(tmp_path / "m.prw", Y_BASE / 1000, Z_WHEEL / 1000, units_len_f=1.0))
    _same(metres, base_wheel, 1e-18)


def test_simpack_option_order_shift_before_mirror(tmp_path, base_wheel):
    # documented order: shift (2) before mirror (5): y_final = -(y_file + shift.y)
    p = read_simpack(_simpack(tmp_path / "o.prw", -Y_BASE - 5.0, Z_WHEEL, shift_y=5.0, mirror_y=1))
    _same(p, base_wheel, 1e-17)


def test_simpack_bounds_smooth_point_distance(tmp_path, base_wheel):
    p = read_simpack(_simpack(tmp_path / "b.prw", Y_BASE, Z_WHEEL, bound_y_min=-30.5, bound_y_max=40.5))
    assert p.u_min / MM == -30.0 and p.u_max / MM == 39.0
    nb = read_simpack(_simpack(tmp_path / "nb.prw", Y_BASE, Z_WHEEL, bound_y_min=1.0, bound_y_max=0.0))
    _same(nb, base_wheel)  # min > max: no bound
    bz = read_simpack(_simpack(tmp_path / "bz.prw", Y_BASE, Z_WHEEL, bound_z_min=-0.95, bound_z_max=30.0))
    assert bz.u_max / MM == pytest.approx(45.0) and bz.h.min() / MM >= -0.95  # z = -0.02 y cut at y <= 47.5
    sm = read_simpack(_simpack(tmp_path / "sm.prw", Y_BASE, Z_WHEEL, approx_smooth=2.5))
    assert sm.suggested_smoothing == 2.5
    y_fine = np.r_[Y_BASE, Y_BASE[:-1] + 0.5]
    order = np.argsort(y_fine)
    pd = read_simpack(
        _simpack(
            tmp_path / "pd.prw", y_fine[order], np.interp(y_fine[order], Y_BASE, Z_WHEEL), point_dist_min=2.0
        )
    )
    assert pd.n_points == 41
    reader_bounds = read_simpack(_simpack(tmp_path / "rb.prw", Y_BASE, Z_WHEEL), bounds=(-30.5, 40.5))
    _same(reader_bounds, p)


def test_simpack_kind_and_header_errors(tmp_path):
    f = _simpack(tmp_path / "w.prw", Y_BASE, Z_WHEEL)
    with pytest.raises(ProfileError, match=r"w\.prw:5: header type = 1 \(wheel\) but kind='rail'"):
        read_simpack(f, kind="rail")
    nh = _simpack(tmp_path / "nh.prw", Y_BASE, Z_WHEEL, header=False)
    with pytest.raises(ProfileError, match="no header type"):
        read_simpack(nh)
    assert read_simpack(nh, kind="wheel").n_points == 41
    bad = _simpack(tmp_path / "bad.prw", Y_BASE, Z_WHEEL, extra_lines=["  mirror.y = yes"])
    with pytest.raises(ProfileError, match=r"bad\.prw:\d+: non-numeric option mirror\.y 'yes'"):
        read_simpack(bad)
    (tmp_path / "empty.prw").write_text("header.begin\n type = 1\nheader.end\n")
    with pytest.raises(ProfileError, match="no point.begin"):
        read_simpack(tmp_path / "empty.prw")


# ------------------------------------------------------------------------------------------------
# Validation errors
# ------------------------------------------------------------------------------------------------


def _xy(path, rows, header=""):
    path.write_text(header + "".join(f"{a} {b}\n" for a, b in rows))
    return path


def _rows():
    return [(f"{y:.3f}", f"{z:.6f}") for y, z in zip(Y_BASE, Z_WHEEL)]


def _read_wheel_xy(path, **kw):
    return read_xy(path, kind="wheel", z_up=False, **kw)


def test_validation_non_numeric_and_nan(tmp_path):
    rows = _rows()
    rows[6] = ("1.0", "abc")
    with pytest.raises(ProfileError) as exc:
        _read_wheel_xy(_xy(tmp_path / "nn.txt", rows, header="# comment\n"))
    assert exc.value.line == 8 and "nn.txt:8" in str(exc.value) and "non-numeric" in str(exc.value)
    for bad in ("nan", "inf", "-Infinity"):
        rows = _rows()
        rows[3] = (rows[3][0], bad)
        with pytest.raises(ProfileError, match=r"nan\.txt:4: z value .* is NaN or infinite"):
            _read_wheel_xy(_xy(tmp_path / "nan.txt", rows))
    with pytest.raises(ProfileError, match=r"one\.txt:3: line needs 2 columns"):
        _read_wheel_xy(_xy(tmp_path / "one.txt", [*_rows()[:2], ("7.0", "")]))


def test_validation_too_few_points(tmp_path):
    with pytest.raises(ProfileError, match=r"few\.txt: only 19 points; at least 20"):
        _read_wheel_xy(_xy(tmp_path / "few.txt", _rows()[:19]))
    with pytest.raises(ProfileError, match="only 11 points after bounds"):
        _read_wheel_xy(_xy(tmp_path / "b.txt", _rows()), bounds=(-60.0, -30.0))


def test_validation_back_tracking_and_reversal(tmp_path):
    rows = _rows()
    rows[10], rows[11] = rows[11], rows[10]
    with pytest.raises(ProfileError) as exc:
        _read_wheel_xy(_xy(tmp_path / "bt.txt", rows))
    assert exc.value.line == 12 and "bt.txt:12" in str(exc.value) and "not monotone" in str(exc.value)
    forward = _read_wheel_xy(_xy(tmp_path / "fw.txt", _rows()))
    backward = _read_wheel_xy(_xy(tmp_path / "bw.txt", _rows()[::-1]))
    _same(forward, backward, 0.0)


def test_validation_units_span(tmp_path):
    metres = [(f"{y / 1000:.6f}", f"{z / 1000:.9f}") for y, z in zip(Y_BASE, Z_WHEEL)]
    with pytest.raises(ProfileError, match=r"span is only 0\.12 mm .* units are mm.*metres"):
        _read_wheel_xy(_xy(tmp_path / "m.txt", metres))
    assert _read_wheel_xy(tmp_path / "m.txt", units="m").n_points == 41
    micro = [(f"{y * 1000:.3f}", f"{z * 1000:.3f}") for y, z in zip(Y_BASE, Z_WHEEL)]
    with pytest.raises(ProfileError, match="micrometres"):
        _read_wheel_xy(_xy(tmp_path / "um.txt", micro))
    with pytest.raises(ProfileError, match=r"span is 120000 mm \(units m\)"):
        _read_wheel_xy(_xy(tmp_path / "mm.txt", _rows()), units="m")


def test_validation_duplicates_dropped_with_warning(tmp_path):
    rows = _rows()
    rows.insert(5, rows[4])
    with pytest.warns(
        ProfileWarning, match=r"dup\.txt: dropped 1 exact duplicate point\(s\), the first at line 6"
    ):
        p = _read_wheel_xy(_xy(tmp_path / "dup.txt", rows))
    assert p.n_points == 41


def test_validation_vertical_segment(tmp_path):
    rows = _rows()
    rows.insert(1, (rows[0][0], "5.0"))
    with pytest.raises(ProfileError) as exc:
        _read_wheel_xy(_xy(tmp_path / "v.txt", rows))
    msg = str(exc.value)
    assert "v.txt:2" in msg and "vertical segment" in msg and "lines 1 and 2" in msg and "bounds=" in msg
    assert _read_wheel_xy(tmp_path / "v.txt", bounds=(-59.0, 60.0)).n_points == 40


def test_validation_orientation_plausibility(tmp_path):
    f = _xy(tmp_path / "w.txt", _rows())
    with pytest.raises(ProfileError, match=r"w\.txt: the flange tip .* check the flange_side option"):
        _read_wheel_xy(f, flange_side="positive")
    rail_rows = [(f"{y:.3f}", f"{y * y / 600:.6f}") for y in Y_BASE]  # z down
    r = _xy(tmp_path / "r.txt", rail_rows)
    assert read_xy(r, kind="rail", z_up=False).h.max() == 0.0
    with pytest.raises(ProfileError, match="top of the rail .* at an end"):
        read_xy(r, kind="rail", z_up=True)


def test_reader_options_and_dispatch(tmp_path):
    f = _xy(tmp_path / "w.csv", [(f"{a},", b) for a, b in _rows()], header="y,z\n")
    assert read_profile(f, kind="wheel", z_up=False, skip_header=1).n_points == 41
    with pytest.raises(ProfileError, match=r"w\.csv:1: non-numeric"):
        read_profile(f, kind="wheel", z_up=False)
    with pytest.raises(ProfileError, match="needs z_up"):
        read_profile(f, kind="wheel")
    with pytest.raises(ProfileError, match="needs kind"):
        read_profile(f, z_up=False)
    with pytest.raises(ProfileError, match="units = 'inch'"):
        read_xy(f, kind="wheel", z_up=False, units="inch")
    with pytest.raises(ProfileError, match="z_up = None"):
        read_xy(f, kind="wheel", z_up=None)
    with pytest.raises(ProfileError, match="flange_side"):
        read_xy(f, kind="wheel", z_up=False, flange_side="left")
    with pytest.raises(ProfileError, match="kind = 'bogie'"):
        read_xy(f, kind="bogie", z_up=False)
    with pytest.raises(ProfileError, match=r"bounds = \(3, 1\)"):
        read_xy(f, kind="wheel", z_up=False, skip_header=1, bounds=(3, 1))
    (tmp_path / "x.xyz").write_text("1 2\n")
    with pytest.raises(ProfileError, match=r"x\.xyz: unknown profile file suffix '\.xyz'"):
        read_profile(tmp_path / "x.xyz")
    with pytest.raises(ProfileError, match=r"missing\.prw: file not found"):
        read_profile(tmp_path / "missing.prw")
    with pytest.raises(ProfileError, match="file not found"):
        read_simpack(tmp_path / "missing.prw")


def test_miniprof_synthetic_orientation_and_errors(tmp_path):
    # A MiniProf rail: x positive toward the gauge side, z up (crown 0, flanks negative).
    x = Y_BASE / 2
    header = "MPTypeNo=299\nXYPoints=41\nColumnDef=X,Y\n\n"
    body = "".join(('"' if i else " ") + f"{a:.4f}\t{-(a * a) / 300:.6f}\n" for i, a in enumerate(x))
    (tmp_path / "r.ban").write_text(header + body)
    rail = read_miniprof(tmp_path / "r.ban")
    # The synthetic values x^2 / 300 (x multiples of 1.5 mm) are exact in the printed decimals:
    # round-off only.
    assert rail.lateral_sign == -1.0 and _tip(rail) == pytest.approx((0.0, 0.0), abs=1e-12)
    np.testing.assert_allclose(rail.h, -((rail.u / MM) ** 2) / 300 * MM, atol=1e-12)
    _same(
        read_miniprof(tmp_path / "r.ban", mirror_z=True, mirror_y=True), rail, 0.0
    )  # = the automatic choice
    (tmp_path / "w.whl").write_text(
        "MINIPROF test\nStock.......:\n"
        + " 32.5 28.0 10.0\n(Sd/Sh/qR)\n\n"
        + "".join(f"{a + 70:.3f} {b:.6f}\n" for a, b in zip(Y_BASE, Z_WHEEL))
    )
    w = read_miniprof(tmp_path / "w.whl")
    assert w.n_points == 41 and w.lateral_sign == 1.0 and w.u_min / MM == pytest.approx(10.0)
    assert read_miniprof(tmp_path / "w.whl", mirror_y=False).n_points == 41
    with pytest.raises(ProfileError, match="flange tip"):
        read_miniprof(tmp_path / "w.whl", mirror_y=True)
    (tmp_path / "bad.ban").write_text(header + body + "1.0 x\n")
    with pytest.raises(ProfileError, match=r"bad\.ban:46: non-numeric y value 'x'"):
        read_miniprof(tmp_path / "bad.ban")
    (tmp_path / "nodata.ban").write_text(header)
    with pytest.raises(ProfileError, match="no data lines"):
        read_miniprof(tmp_path / "nodata.ban")


def test_mirror_z_forced_wrong_is_rejected(tmp_path):
    body = "".join(f"{a:.4f} {-(a * a) / 300:.6f}\n" for a in Y_BASE / 2)
    (tmp_path / "r.ban").write_text("ColumnDef=X,Y\n" + body)
    with pytest.raises(ProfileError, match="top of the rail"):
        read_miniprof(tmp_path / "r.ban", mirror_z=False)


def test_profile_construction_checks():
    u = np.linspace(0, 0.1, 30)
    p = Profile("rail", u, -u * u, "synthetic", 1.0)
    assert not p.u.flags.writeable and p.name == ""
    with pytest.raises(ValueError):
        p.u[0] = 1.0
    with pytest.raises(ConfigError, match="strictly increasing"):
        Profile("rail", u[::-1], u, "x", 1.0)
    with pytest.raises(ConfigError, match="kind"):
        Profile("axle", u, u, "x", 1.0)
    with pytest.raises(ConfigError, match="lateral_sign"):
        Profile("rail", u, u, "x", 0.5)


def test_write_contact_xy_round_trip(tmp_path):
    rail = read_profile(DATA / "MBench_UIC60_v3.prr")
    write_contact_xy(rail, tmp_path / "r.txt", header=["a test rail"])
    back = read_xy(tmp_path / "r.txt", kind="rail", z_up=False)
    _same(back, rail, 0.6e-6 * MM)  # 6 decimals in mm
    assert (tmp_path / "r.txt").read_text().startswith("# a test rail\n")
    write_contact_xy(rail, tmp_path / "exact.txt", decimals=None)
    _same(read_xy(tmp_path / "exact.txt", kind="rail", z_up=False), rail, 1e-17)


def test_optional_arguments_are_keyword_only(tmp_path):
    rail = read_profile(DATA / "MBench_UIC60_v3.prr")
    with pytest.raises(TypeError):
        ProfileSpline(rail, 1.0)
    with pytest.raises(TypeError):
        write_contact_xy(rail, tmp_path / "r.txt", ["header"])


def test_package_re_exports_the_submodules_names():
    import taichi_wr.profiles as profiles  # noqa: PLC0415
    from taichi_wr.profiles import canonical, readers, splines, wear  # noqa: PLC0415

    for module in (canonical, readers, splines, wear):
        for name in module.__all__:
            assert getattr(profiles, name) is getattr(module, name), name
    assert set(profiles.__all__) <= set().union(*(m.__all__ for m in (canonical, readers, splines, wear)))


def test_profiles_module_does_not_import_taichi():
    code = "import sys, taichi_wr.profiles; sys.exit('taichi' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False, cwd=ROOT, timeout=120).returncode == 0


# ------------------------------------------------------------------------------------------------
# Splines
# ------------------------------------------------------------------------------------------------


def test_spline_interpolates_nodes():
    for p in (_lma_new(), read_profile(DATA / "MBench_UIC60_v3.prr")):
        s = ProfileSpline(p)
        # An interpolating spline reproduces its nodes: round-off only.
        np.testing.assert_allclose(s.height(p.u), p.h, rtol=0, atol=1e-15)
        assert s.u_min == p.u_min and s.u_max == p.u_max


def _circle_profile(kind, radius, sign=+1.0, n=401):
    u = np.linspace(-0.05, 0.05, n)
    h = sign * (np.sqrt(radius**2 - u**2) - radius)
    return Profile(kind, u, h, "circle", 1.0), u


@pytest.mark.parametrize("kind", ["wheel", "rail"])
def test_spline_circle_slope_and_curvature(kind):
    radius = 0.1
    convex, _ = _circle_profile(kind, radius)
    s = ProfileSpline(convex)
    u = np.linspace(-0.045, 0.045, 91)
    # Closed form (circle) vs the cubic spline's interpolation error (0.25 mm spacing on R = 0.1 m):
    # measured 1.5e-11 in the slope (the 1e-6 bound is loose) and 4.4e-6 relative in the curvature.
    np.testing.assert_allclose(s.slope(u), -u / np.sqrt(radius**2 - u**2), rtol=0, atol=1e-6)
    np.testing.assert_allclose(s.curvature(u), 1 / radius, rtol=1e-5)  # convex toward the other body: +1/R
    concave, _ = _circle_profile(kind, radius, sign=-1.0)
    np.testing.assert_allclose(ProfileSpline(concave).curvature(u), -1 / radius, rtol=1e-5)


def test_spline_cone_and_clamping():
    u = np.linspace(-0.06, 0.06, 61)
    cone = Profile("wheel", u, -0.05 * u, "cone", 1.0)
    s = ProfileSpline(cone)
    x = np.linspace(-0.059, 0.059, 50)
    # A cubic spline is exact on a straight line: round-off only (curvature measured 6e-13 1/m).
    np.testing.assert_allclose(s.slope(x), -0.05, atol=1e-12)
    np.testing.assert_allclose(s.curvature(x), 0.0, atol=1e-9)
    outside = np.array([-1.0, 1.0])
    assert not s.inside(outside).any() and s.inside(x).all()
    np.testing.assert_allclose(s.height(outside), [0.003, -0.003], atol=1e-15)  # clamped to the ends
    assert np.isfinite(s.curvature(outside)).all()


def test_smoothing_spline():
    rng = np.random.default_rng(7)
    p, u = _circle_profile("rail", 0.3, n=301)
    noisy = Profile("rail", u, p.h + rng.normal(0, 2e-6, u.size), "noisy circle", 1.0)
    interp = ProfileSpline(noisy)
    smooth = ProfileSpline(noisy, smoothing=10.0)  # lam for the profile in mm
    x = np.linspace(-0.04, 0.04, 81)
    err_interp = np.abs(interp.curvature(x) - 1 / 0.3).max()
    err_smooth = np.abs(smooth.curvature(x) - 1 / 0.3).max()
    assert err_smooth < 0.01 * err_interp and err_smooth < 1.0
    # Physics of the test: 2 um rms noise; the smoothed curve stays within 5 sigma of the true
    # circle.
    assert np.abs(smooth.height(u) - p.h).max() < 10e-6
    with pytest.raises(ConfigError, match="smoothing"):
        ProfileSpline(noisy, smoothing=-1.0)


# ------------------------------------------------------------------------------------------------
# Discretisation
# ------------------------------------------------------------------------------------------------


def test_discretise_arc_length_uniform():
    spline = ProfileSpline(_lma_new())
    pts = discretise_wheel(spline, 600)
    assert pts.u[0] == spline.u_min and pts.u[-1] == spline.u_max
    assert np.all(np.diff(pts.u) > 0)
    # independent check: composite 8-point Gauss-Legendre on 40 sub-intervals of every interval
    x8, w8 = np.polynomial.legendre.leggauss(8)
    edges = pts.u[:-1, None] + (pts.u[1:] - pts.u[:-1])[:, None] * np.linspace(0, 1, 41)[None, :]
    a, b = edges[:, :-1, None], edges[:, 1:, None]
    x = 0.5 * (a + b) + 0.5 * (b - a) * x8
    ds = (0.5 * (b - a)[..., 0] * (np.sqrt(1 + spline.slope(x) ** 2) @ w8)).sum(axis=1)
    for k in (0, 1, 150, 333, 598):  # and adaptive quadrature on a few
        exact = quad(
            lambda t: math.sqrt(1 + spline.slope(t) ** 2), pts.u[k], pts.u[k + 1], epsabs=0, epsrel=1e-13
        )[0]
        # Two quadratures of the same integral (Gauss-Legendre 8 x 40 vs adaptive to 1e-13): 1e-10
        # is their agreement with room. Uniformity: the discretiser solves for arc length to about
        # 1e-12 (splines.py); 1e-6 is loose.
        assert ds[k] == pytest.approx(exact, rel=1e-10)
    assert np.abs(ds / ds.mean() - 1).max() < 1e-6
    np.testing.assert_allclose(pts.h, spline.height(pts.u))
    np.testing.assert_allclose(pts.slope, spline.slope(pts.u))
    np.testing.assert_allclose(pts.curvature, spline.curvature(pts.u))


def test_discretise_circle_uniform_angle_and_lateral():
    p, _ = _circle_profile("wheel", 0.1)
    pts = discretise_wheel(p, 101)
    angle = np.arctan(pts.slope)
    # Circle: uniform arc length = uniform angle, up to the spline's slope error (measured 3.1e-6
    # relative).
    np.testing.assert_allclose(np.diff(angle), np.diff(angle).mean(), rtol=1e-5)
    lat = discretise_wheel(p, 11, spacing="lateral")
    np.testing.assert_allclose(lat.u, np.linspace(-0.05, 0.05, 11))
    with pytest.raises(ConfigError, match="n = 1"):
        discretise_wheel(p, 1)
    with pytest.raises(ConfigError, match="spacing"):
        discretise_wheel(p, 10, spacing="random")


# ------------------------------------------------------------------------------------------------
# Hollow wear and the shipped LMA files
# ------------------------------------------------------------------------------------------------


def test_hollow_wear_shape():
    new = _lma_new()
    depth, width, centre = 1.0e-3, 40e-3, 4.5e-3
    worn = hollow_wear(new, depth=depth, width=width, centre=centre)
    assert worn.kind == "wheel" and worn.name == "LMA_reconstructed_hollow" and "depth=0.001" in worn.source
    i_c = int(np.argmin(np.abs(new.u - centre)))
    # Closed form of the groove (depth cos^2): round-off only.
    assert new.h[i_c] - worn.h[i_c] == pytest.approx(depth, rel=1e-12)
    outside = np.abs(new.u - centre) >= width / 2
    np.testing.assert_array_equal(worn.h[outside], new.h[outside])
    x = new.u[~outside] - centre
    np.testing.assert_allclose(
        new.h[~outside] - worn.h[~outside], depth * np.cos(np.pi * x / width) ** 2, atol=1e-18
    )
    # C1 at the edges: the groove starts quadratically, groove(edge - dx) ~ depth (pi dx / width)^2
    groove = new.h - worn.h
    for edge in (centre - width / 2, centre + width / 2):
        dx = np.abs(new.u - edge)
        near = (dx > 0) & (dx < 0.5e-3) & (groove > 0)
        assert near.any()
        assert np.all(groove[near] <= depth * (np.pi * dx[near] / width) ** 2 * (1 + 1e-6))
    assert ProfileSpline(worn).curvature(centre) < 0  # hollow: concave tread


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"depth": 0.0}, "depth = 0.0"),
        ({"depth": -1e-3}, "depth"),
        ({"depth": 5e-3}, "depth"),
        ({"depth": float("nan")}, "depth"),
        ({"width": 0.0}, "width = 0.0"),
        ({"centre": 0.2}, "centre = 0.2"),
        ({"centre": -0.036}, "reaches the flange tip"),
        ({"centre": 0.055}, "beyond the field-side end"),
        ({"depth": "deep"}, "depth = 'deep'"),
    ],
)
def test_hollow_wear_validation(kwargs, match):
    params = {"depth": 1e-3, "width": 40e-3, "centre": 4.5e-3, **kwargs}
    with pytest.raises(ConfigError, match=match):
        hollow_wear(_lma_new(), **params)


def test_hollow_wear_needs_wheel():
    with pytest.raises(ConfigError, match="profile: hollow_wear needs a wheel"):
        hollow_wear(read_profile(DATA / "MBench_UIC60_v3.prr"), depth=1e-3, width=0.02, centre=0.0)


def test_reconstructed_lma_matches_legend_lma():
    legend = read_profile(DATA / "LMA.txt", kind="wheel", z_up=False)
    recon = _lma_new()
    assert recon.n_points == legend.n_points == 1358
    dev = ProfileSpline(recon).height(legend.u) - legend.h
    # Reference's precision: the legend file is rounded to 1e-6 mm and the construction is within
    # 9.2e-7 mm (README).
    assert np.abs(dev).max() < 2e-6 * MM  # README: max 9.2e-7 mm (construction), file rounded to 1e-6 mm
    assert np.sqrt(np.mean(dev**2)) < 1e-6 * MM
    assert _tip(recon) == pytest.approx((-54.0, 28.0), abs=1e-9)
    assert recon.h[np.argmin(np.abs(recon.u))] == 0.0


def _make_profiles_module():
    spec = importlib.util.spec_from_file_location("make_profiles", ROOT / "scripts" / "make_profiles.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_make_profiles_regenerates_shipped_files_exactly(tmp_path, capsys):
    module = _make_profiles_module()
    assert module.main(["--out", str(tmp_path)]) == 0
    for name in ("LMA_reconstructed.txt", "LMA_hollow_worn.txt"):
        assert (tmp_path / name).read_bytes() == (PROFILES / name).read_bytes(), name
    worn = read_xy(PROFILES / "LMA_hollow_worn.txt", kind="wheel", z_up=False)
    expected = hollow_wear(
        _lma_new(), depth=module.HOLLOW_DEPTH_M, width=module.HOLLOW_WIDTH_M, centre=module.HOLLOW_CENTRE_M
    )
    # Reference's precision: the file's 6 decimals (half a unit plus margin); the legend deviation <
    # 1e-5 m is the construction's documented bound.
    _same(worn, expected, 0.6e-6 * MM)  # the file has 6 decimals in mm
    assert module.deviation_from(DATA / "LMA.txt")["vertical_max"] < 1e-5


def test_shipped_profiles_read():
    for name in ("MBench_S1002_v3.prw", "MBench_UIC60_v3.prr", "worn_high_mileage.prw"):
        assert read_profile(PROFILES / name).n_points > 300
    assert read_profile(PROFILES / "uic60_true.prr", bounds=(-40.4, 40.4)).n_points == 588
    assert read_profile(PROFILES / "site_b_hr.prr", bounds=(-35.6, 35.4)).kind == "rail"
    worn = read_xy(PROFILES / "LMA_hollow_worn.txt", kind="wheel", z_up=False)
    assert _tip(worn) == pytest.approx((-54.0, 28.0), abs=1e-9)


@pytest.mark.parametrize("readme", [DATA / "README.md", PROFILES / "README.md"])
def test_readme_sha256_match_files(readme):
    import hashlib

    text = readme.read_text()
    block = text.split("## sha256", 1)[1].split("```")[1]
    entries = [line.split() for line in block.strip().splitlines()]
    assert len(entries) >= 7
    for digest, name in entries:
        assert hashlib.sha256((readme.parent / name).read_bytes()).hexdigest() == digest, name


def test_trim_cuts_folds_around_the_highest_point():
    """Measured rails fold back at undercut flanks; trim=True keeps the monotone part around the
    top, says so with a warning, and leaves nothing that bounds would have to cut."""
    from taichi_wr.errors import ProfileError
    from taichi_wr.profiles import ProfileWarning, read_profile

    with pytest.raises(ProfileError, match="not monotone"):
        read_profile(DATA / "site_b_hr.prr")
    with pytest.warns(ProfileWarning, match=r"trim: kept the monotone part from line 21 to line 482"):
        rail = read_profile(DATA / "site_b_hr.prr", trim=True)
    assert rail.u.size == 462
    # The file's samples at the trim ends (its printed digits; pytest.approx's default 1e-6
    # relative).
    assert rail.u[0] == pytest.approx(-0.036898592) and rail.u[-1] == pytest.approx(0.036767956)
    with pytest.warns(ProfileWarning, match="trim"):
        head = read_profile(DATA / "uic60_true.prr", trim=True)  # vertical flanks cut
    assert head.u.size == 601 and abs(head.u[0] + 0.040435889) < 1e-9

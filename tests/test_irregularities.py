"""Track irregularities: the generated samples against their target PSDs (Welch), band limits,
rms against the PSD integral, seeds, the left/right conversion, per-world tables, lookup, and the
measured-file reader with its errors (docs/irregularities.md)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.signal import welch

from taichi_wr.errors import ConfigError
from taichi_wr.track.irregularities import (
    CHANNELS,
    SOURCES,
    SPECTRA,
    IrregularityConfig,
    band_variance,
    build_irregularity,
    channels_to_rails,
    generate_channels,
    psd,
    rails_to_channels,
    read_irregularity_file,
    write_irregularity_file,
)

DS = 0.1  # m; coarser than the default 0.05 m to keep the long samples small (band 1-120 m allows >= 0.25)
# length / ds = 2^14 - 1: the returned sample is the whole periodic generation (16384 samples)
FULL_PERIOD_M = (2**14 - 1) * DS


def _periodic_sample(source, seed=0, **kw):
    c = IrregularityConfig(source=source, seed=seed, ds_m=DS, **kw)
    s, ch, dch = generate_channels(c, FULL_PERIOD_M)
    assert ch.shape == (2**14, 4)
    return c, s, ch, dch


# ---------------------------------------------------------------------------- PSD against the target

# Welch: Hann windows of 4096 samples (409.6 m), 50 % overlap. Length 8192 m at 0.1 m gives K = 39
# segments per seed; M = 4 seeds. In a band of B Welch bins the relative standard error of the mean
# estimate is about 1 / sqrt(K M B / 2) (chi-square with 2 dof per segment and bin; the factor 2
# counts the correlation of neighbouring Hann bins and of overlapping segments, conservatively).
# The band [2, 32] m in octaves has B >= 12 bins, so sigma <= 1 / sqrt(39 * 4 * 12 / 2) = 3.3 %; the
# test allows 4 sigma plus 3 % for the bias of the Hann kernel's smoothing of the curved spectrum
# (about S''/S * sigma_W^2 / 2 = 2 % at 32 m for the FRA Omega^-4 slope with sigma_W = 0.009 rad/m).
_WELCH_NPERSEG = 4096
_SEEDS = (0, 1, 2, 3)
_OCTAVES_M = ((2.0, 4.0), (4.0, 8.0), (8.0, 16.0), (16.0, 32.0))


@pytest.mark.parametrize("source", ["german-low", "german-high", "fra-6", "fra-1"])
def test_welch_psd_matches_the_target_in_octave_bands(source):
    fs = 1.0 / DS
    est = {ch: [] for ch in CHANNELS}
    for seed in _SEEDS:
        c = IrregularityConfig(source=source, seed=seed, ds_m=DS)
        _, x, _ = generate_channels(c, 8192.0)
        for j, ch in enumerate(CHANNELS):
            f, pxx = welch(x[:, j], fs=fs, window="hann", nperseg=_WELCH_NPERSEG, detrend=False)
            est[ch].append(pxx)
    k_seg = 2 * (8192.0 / DS) / _WELCH_NPERSEG - 1
    omega = 2.0 * math.pi * f
    for ch in CHANNELS:
        s_omega = np.mean(est[ch], axis=0) / (2.0 * math.pi)  # per Hz-like 1/m -> per rad/m
        target = psd(source, ch, omega)
        for lo, hi in _OCTAVES_M:
            sel = (f >= 1.0 / hi) & (f < 1.0 / lo)
            b = int(sel.sum())
            sigma = 1.0 / math.sqrt(k_seg * len(_SEEDS) * b / 2.0)
            ratio = s_omega[sel].mean() / target[sel].mean()
            assert abs(ratio - 1.0) < 4.0 * sigma + 0.03, f"{source} {ch} {lo}-{hi} m: ratio {ratio:.3f}, sigma {sigma:.3f}"


def test_no_energy_outside_the_band_and_rms_from_the_psd_integral():
    c, s, ch, _ = _periodic_sample("german-low", wavelength_min_m=2.0, wavelength_max_m=50.0)
    n = ch.shape[0]
    omega = 2.0 * math.pi * np.fft.rfftfreq(n, d=DS)
    lo, hi = c.band_rad_per_m
    d_omega = omega[1]
    outside = (omega < lo * (1 - 1e-9)) | (omega > hi * (1 + 1e-9))
    for j, name in enumerate(CHANNELS):
        spec = np.abs(np.fft.rfft(ch[:, j])) ** 2
        assert spec[outside].sum() < 1e-20 * spec.sum(), name
        # whole period: variance = sum of amp^2 / 2 = sum S dOmega over the band's grid (exact)
        grid = (~outside) & (omega > 0)
        riemann = float(np.sum(psd("german-low", name, omega[grid]) * d_omega))
        assert np.mean(ch[:, j] ** 2) == pytest.approx(riemann, rel=1e-10), name
        assert abs(np.mean(ch[:, j])) < 1e-12
        # and the Riemann sum against the integral: the grid step is 2 pi / 1638.4 m = 0.0038 rad/m
        # against a band starting at 0.126 rad/m: 3 % allowed for the rectangle rule at the band edges
        assert np.mean(ch[:, j] ** 2) == pytest.approx(band_variance("german-low", name, lo, hi), rel=0.03), name


def test_derivatives_are_the_derivatives_of_the_sample():
    c, s, ch, dch = _periodic_sample("fra-5")
    fd = (ch[2:] - ch[:-2]) / (2 * DS)  # central differences: error ~ (Omega ds)^2 / 6 of the 1 m waves
    scale = np.abs(dch).max(axis=0)
    assert np.all(np.abs(fd - dch[1:-1]).max(axis=0) < 0.08 * scale)
    # the table keeps them: rail derivatives are the same linear map of the channel derivatives
    irr = build_irregularity(IrregularityConfig(source="fra-5", ds_m=DS), length_m=100.0)
    _, ch100, dch100 = generate_channels(IrregularityConfig(source="fra-5", ds_m=DS), 100.0)
    np.testing.assert_allclose(irr.table_ds[0], channels_to_rails(dch100), rtol=0, atol=1e-15)
    np.testing.assert_allclose(irr.table[0], channels_to_rails(ch100), rtol=0, atol=1e-15)


def test_reproducible_by_seed_and_different_between_seeds():
    c = IrregularityConfig(source="german-high", seed=5)
    _, a, _ = generate_channels(c, 200.0)
    _, b, _ = generate_channels(c, 200.0)
    _, d, _ = generate_channels(c, 200.0, seed=6)
    np.testing.assert_array_equal(a, b)
    for j in range(4):
        r = np.corrcoef(a[:, j], d[:, j])[0, 1]
        # Judged: independent phase draws correlate by chance, more so for the few long waves in 200
        # m; 0.5 separates 'independent' from 'the same draw' (r = 1).
        assert abs(r) < 0.5 and not np.allclose(a[:, j], d[:, j])
    # the four channels of one seed are drawn with their own phases: not the same shape
    assert abs(np.corrcoef(a[:, 0], a[:, 1])[0, 1]) < 0.5


def test_per_world_tables_use_seed_plus_w_and_shared_tables_one():
    c = IrregularityConfig(source="fra-6", seed=10, per_world=True, length_m=50.0)
    irr = build_irregularity(c, n_worlds=3)
    assert irr.table.shape[0] == 3 and irr.seeds == (10, 11, 12)
    for w in range(3):
        _, ch, _ = generate_channels(c, 50.0, seed=10 + w)
        # The same numbers through the left/right conversion and back: round-off of values ~1e-3 m.
        np.testing.assert_allclose(irr.channels(w), ch, atol=1e-15)
    shared = build_irregularity(IrregularityConfig(source="fra-6", seed=10, length_m=50.0), n_worlds=3)
    assert shared.table.shape[0] == 1 and shared.seeds == (10,)
    np.testing.assert_array_equal(shared.table[0], irr.table[0])
    # lookup per world: world index broadcast with s
    s = np.array([[1.0, 2.0], [1.0, 2.0], [1.0, 2.0]])
    w = np.arange(3)[:, None]
    out = irr.sample(s, world=w)
    assert out.shape == (3, 2, 4)
    for k in range(3):
        np.testing.assert_array_equal(out[k], irr.sample(s[k], world=k))
    assert not np.allclose(out[0], out[1])


def test_left_right_conversion_round_trip_and_signs():
    rng = np.random.default_rng(3)
    ch = rng.normal(size=(50, 4))
    # Exact inverses (halves and sums of O(1) numbers): round-off only.
    np.testing.assert_allclose(rails_to_channels(channels_to_rails(ch)), ch, atol=1e-15)
    np.testing.assert_allclose(channels_to_rails(rails_to_channels(ch)), ch, atol=1e-15)
    # pure channels: [left dy, left dz, right dy, right dz]
    np.testing.assert_allclose(channels_to_rails([1, 0, 0, 0]), [0, 1, 0, 1])  # profile up: both rails up
    np.testing.assert_allclose(channels_to_rails([0, 1, 0, 0]), [1, 0, 1, 0])  # alignment: both to +y (left)
    np.testing.assert_allclose(channels_to_rails([0, 0, 2, 0]), [0, 1, 0, -1])  # cross level: left rail higher
    np.testing.assert_allclose(channels_to_rails([0, 0, 0, 2]), [1, 0, -1, 0])  # gauge wider: both outward


def test_sample_interpolates_linearly_and_holds_the_ends():
    irr = build_irregularity(IrregularityConfig(source="german-low", ds_m=0.05), length_m=30.0)
    t = irr.table[0]
    # Linear interpolation at and between nodes: round-off of values ~1e-3 m.
    np.testing.assert_allclose(irr.sample(0.05 * 7), t[7], atol=1e-15)
    np.testing.assert_allclose(irr.sample(0.05 * 7.25), 0.75 * t[7] + 0.25 * t[8], atol=1e-15)
    np.testing.assert_allclose(irr.sample(-3.0), t[0])
    np.testing.assert_allclose(irr.sample(irr.s_end + 5.0), t[-1])
    np.testing.assert_array_equal(irr.sample_ds(-1.0), np.zeros(4))
    assert irr.sample(np.zeros((2, 3))).shape == (2, 3, 4)
    none = build_irregularity(IrregularityConfig())
    np.testing.assert_array_equal(none.sample(np.linspace(0, 100, 5)), np.zeros((5, 4)))


def test_fade_in_starts_at_zero():
    c = IrregularityConfig(source="german-high", fade_in_m=10.0, ds_m=0.05)
    _, ch, dch = generate_channels(c, 40.0)
    _, raw, _ = generate_channels(IrregularityConfig(source="german-high", ds_m=0.05), 40.0)
    np.testing.assert_array_equal(ch[0], np.zeros(4))
    np.testing.assert_allclose(ch[201:], raw[201:], atol=1e-15)  # from s = 10.05 m on
    fd = (ch[2:] - ch[:-2]) / 0.1
    assert np.abs(fd - dch[1:-1]).max() < 0.05 * np.abs(dch).max()


# ---------------------------------------------------------------------------------------- config


def test_config_defaults_and_every_source():
    c = IrregularityConfig()
    assert (c.source, c.wavelength_min_m, c.wavelength_max_m, c.ds_m, c.per_world) == ("none", 1.0, 120.0, 0.05, False)
    assert set(SPECTRA) | {"none", "file"} == set(SOURCES)
    for source in SPECTRA:
        irr = build_irregularity(IrregularityConfig(source=source), length_m=10.0)
        assert irr.table.shape == (1, 201, 4) and np.all(np.isfinite(irr.table))
        rms = irr.channels(0).std(axis=0)
        assert np.all(rms > 1e-5) and np.all(rms < 0.05), (source, rms)  # FRA class 1 alignment: 36 mm


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"source": "german"}, "source"),
        ({"source": "file"}, "file"),
        ({"file": "x.csv"}, "file"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"seed": True}, "seed"),
        ({"wavelength_min_m": 0.0}, "wavelength_min_m"),
        ({"wavelength_min_m": 0.1}, "wavelength_min_m"),  # < 4 ds
        ({"wavelength_max_m": 0.5}, "wavelength_max_m"),
        ({"ds_m": float("nan")}, "ds_m"),
        ({"length_m": -1.0}, "length_m"),
        ({"per_world": 1}, "per_world"),
        ({"source": "file", "file": "a.csv", "per_world": True}, "per_world"),
        ({"fade_in_m": -2.0}, "fade_in_m"),
    ],
)
def test_config_rejects_bad_values_naming_the_key(kwargs, key):
    with pytest.raises(ConfigError, match=rf"irregularities\.{key}"):
        IrregularityConfig(**kwargs)


def test_from_dict_rejects_unknown_keys_by_name():
    c = IrregularityConfig.from_dict({"source": "fra-3", "seed": 4, "length_m": 100})
    assert c.length_m == 100.0 and isinstance(c.length_m, float)
    with pytest.raises(ConfigError, match="unknown key 'wavelength_min'"):
        IrregularityConfig.from_dict({"source": "fra-3", "wavelength_min": 2.0})


def test_build_needs_a_length():
    with pytest.raises(ConfigError, match="length_m"):
        build_irregularity(IrregularityConfig(source="german-low"))


# ------------------------------------------------------------------------------------ measured files


def test_read_both_formats_of_the_synthetic_data_files(data_dir):
    s1, r1 = read_irregularity_file(data_dir / "irregularity_channels.csv")
    s2, r2 = read_irregularity_file(data_dir / "irregularity_rails.csv")
    assert s1.shape == (81,) and r1.shape == (81, 4)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_allclose(r1, r2, atol=1.5e-7)  # 4 decimals of mm in each file
    # the files were written from generate_channels(german-high, seed 11, ds 0.25, 20 m)
    _, ch, _ = generate_channels(IrregularityConfig(source="german-high", seed=11, ds_m=0.25), 20.0)
    np.testing.assert_allclose(rails_to_channels(r1), ch, atol=1e-7)
    irr = build_irregularity(
        IrregularityConfig(source="file", file="irregularity_rails.csv", ds_m=0.05), base_dir=data_dir
    )
    assert irr.s0 == 0.0 and irr.table.shape == (1, 401, 4)
    np.testing.assert_allclose(irr.sample(s1), r2, atol=1e-12)


def test_write_and_read_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    s = np.cumsum(rng.uniform(0.1, 0.3, size=40))
    rails = rng.normal(scale=2e-3, size=(40, 4))
    for kind in ("rails", "channels"):
        p = tmp_path / f"{kind}.csv"
        write_irregularity_file(p, s, rails, kind=kind)
        s2, r2 = read_irregularity_file(p)
        # The file's precision: distances and mm values are written with 6 decimals (half a unit:
        # 5e-7 m, 5e-10 m).
        np.testing.assert_allclose(s2, s, atol=1e-6)
        np.testing.assert_allclose(r2, rails, atol=2e-9)


_HEADER = "distance_m,vertical_mm,alignment_mm,cross_level_mm,gauge_mm\n"


@pytest.mark.parametrize(
    ("body", "where", "what"),
    [
        (_HEADER + "0,1,2,3,4\n1,1,x,3,4\n", ":3:", "column 'alignment_mm' \\(field 3\\): not a number"),
        (_HEADER + "0,1,2,3,4\n1,1,nan,3,4\n", ":3:", "not a finite number"),
        (_HEADER + "0,1,2,3,4\n1,1,2,3\n", ":3:", "expected 5 fields"),
        (_HEADER + "0,1,2,3,4\n2,1,2,3,4\n1.5,1,2,3,4\n", ":4:", "strictly increasing"),
        (_HEADER + "0,1,2,3,4\n1,1,2,3,4\n1,1,2,3,4\n", ":4:", "strictly increasing"),
        (_HEADER + "0,1,2,3,4\n1,1,2,73,4\n", ":3:", "column 'cross_level_mm'.*> 50 mm"),
        ("# c\ndistance_m,vertical_mm,alignment_mm,gauge_mm\n0,1,2,3\n", ":2:", "header has columns"),
        (_HEADER + "0,1,2,3,4\n", "bad.csv:", "1 data row"),
        ("# only a comment\n\n", "bad.csv:", "empty file"),
    ],
)
def test_bad_files_name_the_file_and_line(tmp_path, body, where, what):
    p = tmp_path / "bad.csv"
    p.write_text(body, encoding="utf-8")
    with pytest.raises(ConfigError, match=rf"bad\.csv") as exc:
        read_irregularity_file(p)
    msg = str(exc.value)
    assert str(p) in msg and where in msg
    assert re.search(what, msg), msg


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        read_irregularity_file(tmp_path / "nope.csv")
    p = tmp_path / "bin.csv"
    p.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError, match="UTF-8"):
        read_irregularity_file(p)


def test_fade_start_and_scale():
    """fade_start_m: zero before it, the half-cosine fade over fade_in_m after it (derivatives the
    derivative of the faded sample); scale multiplies table and slopes."""
    base = dict(source="german-low", seed=3, ds_m=0.05)
    c = IrregularityConfig(fade_start_m=20.0, fade_in_m=10.0, **base)
    s, ch, dch = generate_channels(c, 60.0)
    _, raw, _ = generate_channels(IrregularityConfig(**base), 60.0)
    assert np.all(ch[s < 20.0] == 0.0) and np.all(dch[s < 20.0] == 0.0)
    np.testing.assert_allclose(ch[s >= 30.0], raw[s >= 30.0], rtol=0, atol=0)
    mid = np.argmin(np.abs(s - 25.0))
    np.testing.assert_allclose(ch[mid], 0.5 * raw[mid], rtol=1e-12)  # half way up the ramp
    fd = np.gradient(ch, 0.05, axis=0)  # central differences: O(ds^2) of the 1 m waves' curvature
    np.testing.assert_allclose(dch[1:-1], fd[1:-1], atol=0.02 * np.abs(dch).max())
    step = generate_channels(IrregularityConfig(fade_start_m=20.0, **base), 60.0)[1]
    assert np.all(step[s < 20.0] == 0.0) and np.array_equal(step[s >= 20.0], raw[s >= 20.0])
    half = build_irregularity(IrregularityConfig(scale=0.5, **base), 60.0)
    full = build_irregularity(IrregularityConfig(**base), 60.0)
    np.testing.assert_allclose(half.table, 0.5 * full.table, rtol=1e-15)
    np.testing.assert_allclose(half.table_ds, 0.5 * full.table_ds, rtol=1e-15)

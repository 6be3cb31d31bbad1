"""EN 14363-style assessment on synthetic signals with known answers: filter attenuation at known
frequencies, the 2 m sliding mean of a step (by distance, uneven speed), the rms of a sine,
percentiles of known distributions, quasi-static medians, the limits, and a whole synthetic run
through assess_run (docs/assessment.md)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from taichi_wr.assess import (
    LIMITS,
    assess_run,
    bandpass,
    dominant_frequency,
    lowpass,
    percentiles,
    prudhomme_limit_n,
    quasi_static,
    sliding_mean,
    sliding_rms,
    stability_limit_n,
)
from taichi_wr.errors import ConfigError

FS = 1000.0  # Hz


def _amplitude(x, t, f, margin=1.0):
    """Amplitude of the f-Hz component of x by projection over the mid part [margin, end - margin)
    (whole periods of every frequency used by the tests, so the components do not leak)."""
    sel = (t >= margin) & (t < t[-1] + t[1] - margin - 1e-9)
    c = np.exp(-2j * math.pi * f * t[sel])
    return 2.0 * abs(np.mean(x[sel] * c))


def test_lowpass_attenuation_at_known_frequencies():
    t = np.arange(0, 8.0, 1 / FS)
    # zero-phase filtfilt of a 4-pole digital Butterworth (bilinear, pre-warped at fc): the amplitude
    # gain is |H|^2 = 1 / (1 + r^8) with r = tan(pi f / fs) / tan(pi fc / fs); 1/2 at the cut-off
    def gain(f, fc=20.0):
        r = math.tan(math.pi * f / FS) / math.tan(math.pi * fc / FS)
        return 1.0 / (1.0 + r**8)

    for f in (5.0, 20.0, 40.0, 80.0):
        y = lowpass(np.sin(2 * math.pi * f * t), FS, 20.0)
        # Closed form: the digital Butterworth's gain (above); measured within 6e-13 relative, so
        # 2e-3 is loose (judged), yet far below the factor 2^8 between orders 2 and 4 at 2 fc.
        assert _amplitude(y, t, f) == pytest.approx(gain(f), rel=2e-3, abs=1e-7), f
    assert gain(20.0) == 0.5 and gain(40.0) == pytest.approx(1 / (1 + 2.0**8), rel=0.04)  # analog: r = f/fc
    # no phase shift: the filtered 5 Hz sine lies on the input
    x = np.sin(2 * math.pi * 5.0 * t)
    # Zero phase: a 5 Hz sine passes with gain 1 - 2e-5 (r^8 at f / fc = 1/4); measured 1.5e-5
    # deviation, 1e-4 judged.
    np.testing.assert_allclose(lowpass(x, FS)[1000:-1000], x[1000:-1000], atol=1e-4)
    with pytest.raises(ConfigError, match="sampling rate"):
        lowpass(x, 30.0, 20.0)


def test_bandpass_keeps_the_centre_and_removes_the_quasi_static_part():
    t = np.arange(0, 40.0, 1 / FS)
    f0 = 5.0
    x = 3.0 * np.sin(2 * math.pi * f0 * t) + 10.0 + 2.0 * np.sin(2 * math.pi * 0.25 * t) + np.sin(2 * math.pi * 40 * t)
    y = bandpass(x, FS, f0 - 2.0, f0 + 2.0)
    # The band-pass's gain at its centre is 1 (closed form); measured -2.6e-6, 2 % judged. Out of
    # band (0.25 Hz, 40 Hz): measured 1e-5 and 1e-7 of amplitudes 2 and 1, bound 1e-4; the spectral
    # peak to the Welch bin width (0.1 Hz).
    assert _amplitude(y, t, f0, margin=2.0) == pytest.approx(3.0, rel=0.02)
    assert _amplitude(y, t, 0.25, margin=2.0) < 1e-4 and _amplitude(y, t, 40.0, margin=2.0) < 1e-4
    assert abs(np.mean(y[2000:-2000])) < 1e-4
    assert dominant_frequency(x - 10.0, FS) == pytest.approx(f0, abs=0.1)


def test_sliding_mean_of_a_step_by_distance_with_uneven_speed():
    # distance sampled unevenly (speed varying 5..15 m/s at 1 kHz): the mean is over distance
    t = np.arange(0, 6.0, 1 / FS)
    s = 10.0 * t + 5.0 / (2 * math.pi * 0.5) * (1 - np.cos(2 * math.pi * 0.5 * t))
    step_at = 30.0
    x = np.where(s >= step_at, 1.0, 0.0)
    c, m = sliding_mean(s, x, window_m=2.0, step_m=0.5)
    assert c[0] == pytest.approx(s[0] + 1.0) and np.allclose(np.diff(c), 0.5)
    expected = np.clip((c + 1.0 - step_at) / 2.0, 0.0, 1.0)
    ds_max = np.diff(s).max()  # the sampled step rises over one sample: error <= ds / (2 w)
    assert np.abs(m - expected).max() <= ds_max / 4.0 + 1e-12
    # linear and constant signals: exact
    c, m = sliding_mean(s, 3.0 * s + 2.0)
    np.testing.assert_allclose(m, 3.0 * c + 2.0, rtol=1e-12)
    # shorter than one window: empty
    c, m = sliding_mean(np.array([0.0, 1.0, 1.5]), np.zeros(3))
    assert c.size == 0 and m.size == 0
    with pytest.raises(ConfigError, match="strictly increasing"):
        sliding_mean(np.array([0.0, 1.0, 1.0, 2.0]), np.zeros(4))


def test_sliding_rms_of_a_sine_is_amplitude_over_root_two():
    s = np.arange(0, 20001) * 0.02  # 0 .. 400 m
    amp = 7.0
    x = amp * np.sin(2 * math.pi * s / 12.5)  # 8 waves per 100 m window
    c, r = sliding_rms(s, x, window_m=100.0, step_m=10.0)
    assert c.size == 31
    # Closed form over whole periods (8 waves per window): measured 1e-14; 2e-5 judged.
    np.testing.assert_allclose(r, amp / math.sqrt(2.0), rtol=2e-5)


def test_percentiles_of_known_distributions():
    lo, hi = percentiles(np.linspace(0.0, 1.0, 100001))
    # Exact quantiles of an evenly spaced sample: round-off only.
    assert lo == pytest.approx(0.0015, abs=1e-12) and hi == pytest.approx(0.9985, abs=1e-12)
    # standard normal: the 99.85 % quantile is 2.9677; standard error of a quantile estimate
    # sqrt(p (1 - p) / n) / phi(z) = 0.0387 / sqrt(n) / 0.00485 -> 0.025 for n = 1e5; allow 4 sigma
    z = np.random.default_rng(0).standard_normal(100_000)
    lo, hi = percentiles(z)
    assert hi == pytest.approx(2.9677, abs=0.1) and lo == pytest.approx(-2.9677, abs=0.1)
    assert all(math.isnan(v) for v in percentiles(np.empty(0)))


def test_quasi_static_is_the_median_over_the_section():
    s = np.linspace(0, 100, 1001)
    x = np.where((s >= 40) & (s <= 60), 5.0 + np.sin(s), 0.0)
    assert quasi_static(s, x, (40.0, 60.0)) == pytest.approx(np.median(5.0 + np.sin(s[(s >= 40) & (s <= 60)])))
    with pytest.raises(ConfigError, match="no samples"):
        quasi_static(s, x, (200.0, 300.0))


def test_limits():
    assert prudhomme_limit_n(80e3) == pytest.approx(10e3 + 2 * 80e3 / 3)  # 63.3 kN for a 16 t axle
    assert prudhomme_limit_n(80e3, alpha=0.85) == pytest.approx(0.85 * 63333.333, rel=1e-6)
    assert stability_limit_n(80e3) == pytest.approx(0.5 * prudhomme_limit_n(80e3))
    assert LIMITS["Y_over_Q"] == 0.8


# ------------------------------------------------------------------------------------ a whole run

V = 20.0  # m/s
T_END = 30.0  # s -> 600 m
Q0 = 80e3


def _synthetic_run(yq_flange=0.3, sum_y_amp=5e3, unload=0.2):
    t = np.arange(0, T_END, 1 / 200.0)
    s = V * t
    ts = {"time_s": t, "distance_m": s}
    arc = (s >= 200) & (s <= 400)
    for a in (1, 2):
        ql = np.full_like(t, Q0)
        qr = np.full_like(t, Q0)
        if a == 1:
            # 20 m of unloading (3.3 % of the samples) with 5 m half-cosine ramps (no filter overshoot)
            ramp = np.clip(np.minimum(s - 445.0, 475.0 - s) / 5.0, 0.0, 1.0)
            ql = Q0 * (1.0 - unload * (0.5 - 0.5 * np.cos(math.pi * ramp)))
        yl = np.where(arc, yq_flange * ql, 0.0) if a == 1 else np.zeros_like(t)
        yr = np.zeros_like(t)
        # a 4 Hz SumY oscillation is added through the right wheel (SumY = Y_left - Y_right)
        yr = yr - sum_y_amp * np.sin(2 * math.pi * 4.0 * t)
        ts.update({f"ws{a}_left_Y_N": yl, f"ws{a}_right_Y_N": yr, f"ws{a}_left_Q_N": ql, f"ws{a}_right_Q_N": qr})
    return ts


def test_assess_run_known_answers():
    ts = _synthetic_run()
    summary = {"static_wheel_load_N": Q0, "hunting_frequency_hz": 4.0, "curve_section_m": [250.0, 350.0]}
    out = assess_run(ts, summary)
    json.dumps(out)  # JSON-ready
    w = out["wheels"]["ws1_left"]
    assert w["Y_over_Q_2m_p99.85"] == pytest.approx(0.3, abs=1e-3)
    assert w["Y_qst_N"] == pytest.approx(0.3 * Q0, rel=1e-3) and w["Q_qst_N"] == pytest.approx(Q0, rel=1e-6)
    assert w["dQ_over_Q0_p99.85"] == pytest.approx(0.2, abs=2e-3)
    assert out["wheels"]["ws2_left"]["dQ_over_Q0_p99.85"] == pytest.approx(0.0, abs=1e-9)
    ax = out["axles"]["ws2"]
    # 4 Hz at 20 m/s is a 5 m wave: the 100 m rms is amp / sqrt(2)
    assert ax["SumY_rms_100m_max_N"] == pytest.approx(5e3 / math.sqrt(2.0), rel=0.01)
    assert ax["SumY_rms_limit_N"] == pytest.approx(0.5 * (10e3 + 2 * Q0 / 3))
    # 2 m mean of a 5 m wave A sin(2 pi s / 5): A sinc = A sin(0.4 pi)/(0.4 pi) = 0.757 A at a window
    # centred on a crest; the centres (1 + 0.5 k m) fall 0.25 m from the crests: x cos(0.1 pi) = 0.951
    expected = 5e3 * math.sin(0.4 * math.pi) / (0.4 * math.pi) * math.cos(0.1 * math.pi)
    assert ax["SumY_2m_abs_N"] == pytest.approx(expected, rel=2e-3)
    assert out["pass"] is True and all(c["pass"] for c in out["checks"])
    # a flange force of 0.9 Q = 72 kN fails the derailment quotient, the quasi-static Y (60 kN) and
    # Prud'homme (10 + 2 * 80 / 3 = 63.3 kN), and nothing else
    bad = assess_run(_synthetic_run(yq_flange=0.9), summary)
    failed = [c["name"] for c in bad["checks"] if c["pass"] is False]
    assert failed == ["ws1_left Y/Q (2 m mean, 99.85 %)", "ws1_left Y_qst", "ws1 SumY (2 m mean, 0.15/99.85 %)"]
    assert bad["pass"] is False
    # an oscillation over the stability limit fails the rms check (and the 2 m SumY one)
    hunt = assess_run(_synthetic_run(sum_y_amp=60e3), summary)
    failed = {c["name"] for c in hunt["checks"] if c["pass"] is False}
    assert "ws1 SumY rms (100 m, f0 +- 2 Hz)" in failed and "ws2 SumY rms (100 m, f0 +- 2 Hz)" in failed


def test_assess_run_defaults_estimate_q0_and_f0_and_skip_the_curve():
    out = assess_run(_synthetic_run(unload=0.0))
    ax = out["axles"]["ws1"]
    assert ax["Q0_N"] == pytest.approx(Q0) and "mean" in ax["Q0_source"]
    assert ax["f0_hz"] == pytest.approx(4.0, abs=0.1)
    assert "Y_qst_N" not in out["wheels"]["ws1_left"]
    assert out["settings"]["curve_section_m"] is None


def test_assess_run_contract_errors():
    ts = _synthetic_run()
    bad = dict(ts)
    del bad["ws2_right_Q_N"]
    with pytest.raises(ConfigError, match="ws2_right_Q_N"):
        assess_run(bad)
    bad = dict(ts)
    bad["time_s"] = ts["time_s"] ** 1.01
    with pytest.raises(ConfigError, match="uniform"):
        assess_run(bad)
    with pytest.raises(ConfigError, match="no ws"):
        assess_run({"time_s": ts["time_s"], "distance_m": ts["distance_m"]})
    with pytest.raises(ConfigError, match="distance_m"):
        assess_run({k: v for k, v in ts.items() if k != "distance_m"})

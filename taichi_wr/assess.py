"""EN 14363 / UIC 518 style assessment of a run's wheel forces (pure NumPy/SciPy, no Taichi).

The clauses, limits and filter settings, and which of them are ASSUMED (no copy of EN 14363 or
UIC 518 was opened for this module), are listed in docs/assessment.md. Building blocks:
:func:`lowpass`, :func:`bandpass`, :func:`sliding_mean`, :func:`sliding_rms`, :func:`percentiles`,
:func:`quasi_static`, :func:`dominant_frequency`, :func:`prudhomme_limit_n`; the whole run:
:func:`assess_run`.

Time-series contract of :func:`assess_run` (one array per column, all of the same length n):

* ``time_s``: time [s], strictly increasing and uniformly sampled (relative spread of the step
  <= 1e-6); the sampling rate must exceed 2 x 20 Hz for the force low-pass.
* ``distance_m``: distance of the vehicle along the route [m] (of its reference point, e.g. the
  carbody centre), strictly increasing over the evaluated samples (the vehicle must move).
* per wheelset ``a`` = 1, 2, ... (1 = the leading one) and side ``left`` / ``right``:

  - ``ws{a}_{side}_Y_N``: lateral wheel-rail force **on the rail**, positive **outward** (toward
    that rail's field side: +y for the left rail, -y for the right rail) [N]. A flange pushing its
    rail out gives Y > 0. From the force kernel's lateral force on the wheel in track axes,
    F_y (left positive): Y = -sign_k F_y with sign = +1 left, -1 right.
  - ``ws{a}_{side}_Q_N``: vertical wheel-rail force on the rail, positive **down** (>= 0) [N].
  - optional ``ws{a}_{side}_s_m``: the wheelset's own distance; else ``distance_m`` is used.

* per wheelset, optional ``ws{a}_SumY_N``: track-shifting force, the lateral force of the
  wheelset **on the track** in track +y (left positive) = Y_left - Y_right [N]; computed from the
  Y columns when absent.

Keys read from ``summary`` (all optional): ``static_wheel_load_N`` (Q0: one number, or a list per
wheelset; default: the mean of (Q_left + Q_right) / 2 of each wheelset over the run),
``hunting_frequency_hz`` (f0 for the instability band; default: the peak of the SumY spectrum
in 0.5-15 Hz), ``curve_section_m`` ([s_start, s_end] of the full-cant arc, for the quasi-static
values; default: not evaluated), ``alpha_prudhomme`` (1.0; 0.85 for freight wagons),
``flange_angle_rad`` and ``friction_coefficient`` (both given: Nadal's flange-climb limit of Y/Q
is checked too, :func:`nadal_limit`), and ``limits`` (a dict overriding entries of :data:`LIMITS`).

Whole runs on disk: :func:`assess_columns` (a run's time-series table plus its summary.json,
which adds the wheelsets' stations) and :func:`assess_dir` (``taichi-wr assess RUN_DIR``).
"""

from __future__ import annotations

import math
import re

import numpy as np
from scipy import signal

from taichi_wr.errors import ConfigError

# Filter and evaluation settings (docs/assessment.md gives their clause or marks them ASSUMED)
LOWPASS_HZ = 20.0  # wheel forces Y, Q before Y/Q, SumY, dQ/Q
FILTER_ORDER = 4  # Butterworth order of one pass (filtfilt doubles it: zero phase, |H|^2)
SLIDING_WINDOW_M = 2.0  # Y/Q and SumY
SLIDING_STEP_M = 0.5
PERCENTILES = (0.15, 99.85)
STABILITY_WINDOW_M = 100.0
STABILITY_STEP_M = 10.0
STABILITY_HALF_BAND_HZ = 2.0
STABILITY_MIN_LOW_HZ = 0.2  # lower band edge when f0 - 2 Hz would be below it (ASSUMED)

LIMITS = {
    "Y_over_Q": 0.8,  # derailment quotient, 2 m sliding mean
    "dQ_over_Q0": 0.6,  # wheel unloading (ASSUMED; 0.9 in some contexts, see docs)
    "Y_qst_N": 60e3,  # quasi-static guiding force (ASSUMED, EN 14363:2005 from memory)
    "Q_qst_N": 145e3,  # quasi-static wheel force (ASSUMED, EN 14363:2005 from memory)
}

#: Fewest samples assess_run takes: the zero-phase filters pad each end with 3 x (2 sections + 1)
#: samples (scipy's sosfiltfilt default: 27 for the 8-pole band-pass).
MIN_SAMPLES = 64

_Y_RE = re.compile(r"^ws(\d+)_(left|right)_Y_N$")


# ------------------------------------------------------------------------------------------ filters


def _fs(time_s) -> float:
    t = np.asarray(time_s, dtype=np.float64)
    if t.ndim != 1 or t.size < 3:
        raise ConfigError("assess: time_s: expected a 1-D array of at least 3 samples")
    dt = np.diff(t)
    if not np.all(dt > 0):
        raise ConfigError("assess: time_s: expected strictly increasing times")
    if dt.max() - dt.min() > 1e-6 * dt.mean():
        raise ConfigError(
            f"assess: time_s: expected uniform sampling (steps from {dt.min():g} to {dt.max():g} s)"
        )
    return 1.0 / float(dt.mean())


def lowpass(x, fs: float, cutoff_hz: float = LOWPASS_HZ, order: int = FILTER_ORDER) -> np.ndarray:
    """Zero-phase Butterworth low-pass (``filtfilt`` of an ``order``-pole filter, SOS form).

    The magnitude response is |H(f)|^2 of the single pass: 1/2 at ``cutoff_hz`` (-6 dB) and
    1 / (1 + (f/fc)^(2 order)) in general. Raises ConfigError when fc >= fs / 2.
    """
    if not cutoff_hz < 0.5 * fs:
        raise ConfigError(f"assess: low-pass at {cutoff_hz:g} Hz needs a sampling rate > {2 * cutoff_hz:g} Hz, got {fs:g}")
    sos = signal.butter(order, cutoff_hz, btype="lowpass", fs=fs, output="sos")
    return signal.sosfiltfilt(sos, np.asarray(x, dtype=np.float64), axis=-1)


def bandpass(x, fs: float, low_hz: float, high_hz: float, order: int = FILTER_ORDER) -> np.ndarray:
    """Zero-phase Butterworth band-pass [low_hz, high_hz] (``order`` poles per edge, filtfilt)."""
    if not 0.0 < low_hz < high_hz < 0.5 * fs:
        raise ConfigError(f"assess: band-pass [{low_hz:g}, {high_hz:g}] Hz does not fit 0 < f < fs/2 = {0.5 * fs:g} Hz")
    sos = signal.butter(order, [low_hz, high_hz], btype="bandpass", fs=fs, output="sos")
    return signal.sosfiltfilt(sos, np.asarray(x, dtype=np.float64), axis=-1)


def dominant_frequency(x, fs: float, fmin: float = 0.5, fmax: float = 15.0) -> float:
    """Frequency [Hz] of the largest Welch-PSD peak of x within [fmin, fmax] (detrended)."""
    x = np.asarray(x, dtype=np.float64)
    nper = int(min(x.size, max(256, round(8.0 * fs / fmin))))
    f, p = signal.welch(x, fs=fs, nperseg=nper, detrend="linear")
    sel = (f >= fmin) & (f <= fmax)
    if not sel.any():
        raise ConfigError(f"assess: no frequency in [{fmin:g}, {fmax:g}] Hz at fs = {fs:g} Hz")
    return float(f[sel][np.argmax(p[sel])])


# ------------------------------------------------------------------------------- sliding statistics


def _cumulative(distance, x):
    s = np.asarray(distance, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    if s.shape != x.shape or s.ndim != 1 or s.size < 2:
        raise ConfigError("assess: distance and signal: expected 1-D arrays of the same length >= 2")
    if not np.all(np.diff(s) > 0):
        raise ConfigError("assess: distance_m: expected strictly increasing distances (a moving vehicle)")
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(s))])
    return s, cum


def sliding_mean(distance, x, window_m: float = SLIDING_WINDOW_M, step_m: float = SLIDING_STEP_M):
    """Mean of x over windows of ``window_m`` of **distance** (not samples), every ``step_m``.

    x is taken as piecewise linear between samples; the mean over [c - w/2, c + w/2] is its
    integral over ds divided by w (so uneven speed does not weight slow stretches more).
    Window centres c run from s_0 + w/2 in steps of ``step_m`` while the window fits the data.
    Returns ``(centres, means)``; both empty when the data are shorter than one window.
    """
    s, cum = _cumulative(distance, x)
    half = 0.5 * window_m
    n = int(math.floor((s[-1] - s[0] - window_m) / step_m + 1e-9)) + 1
    if n < 1:
        return np.empty(0), np.empty(0)
    centres = s[0] + half + step_m * np.arange(n)
    # the integral is piecewise quadratic: integrate the linear interpolant exactly at the window ends
    return centres, (_integral_at(s, x, cum, centres + half) - _integral_at(s, x, cum, centres - half)) / window_m


def _integral_at(s, x, cum, q):
    x = np.asarray(x, dtype=np.float64)
    i = np.clip(np.searchsorted(s, q, side="right") - 1, 0, s.size - 2)
    h = q - s[i]
    slope = (x[i + 1] - x[i]) / (s[i + 1] - s[i])
    return cum[i] + x[i] * h + 0.5 * slope * h * h


def sliding_rms(distance, x, window_m: float = STABILITY_WINDOW_M, step_m: float = STABILITY_STEP_M):
    """Root of the :func:`sliding_mean` of x^2 (x^2 of the samples, linearly interpolated)."""
    c, m = sliding_mean(distance, np.asarray(x, dtype=np.float64) ** 2, window_m, step_m)
    return c, np.sqrt(np.maximum(m, 0.0))


def percentiles(x, q=PERCENTILES) -> tuple[float, ...]:
    """Percentiles (in %) of the samples x, linear interpolation between order statistics."""
    x = np.asarray(x, dtype=np.float64)
    if x.size == 0:
        return tuple(math.nan for _ in q)
    return tuple(float(v) for v in np.percentile(x, q))


def quasi_static(distance, x, section_m) -> float:
    """Quasi-static value: the 50 % percentile (median) of x over distance in [s_start, s_end]."""
    s = np.asarray(distance, dtype=np.float64)
    lo, hi = float(section_m[0]), float(section_m[1])
    sel = (s >= lo) & (s <= hi)
    if not sel.any():
        raise ConfigError(f"assess: curve section [{lo:g}, {hi:g}] m holds no samples")
    return float(np.median(np.asarray(x, dtype=np.float64)[sel]))


def prudhomme_limit_n(q0_n: float, alpha: float = 1.0) -> float:
    """Track-shifting limit (SumY)_lim = alpha (10 + 2 Q0 / 3) kN [N], Q0 the static WHEEL load in kN
    (= 10 + P0 / 3 with P0 = 2 Q0 the static axle load)."""
    return alpha * (10e3 + 2.0 * q0_n / 3.0)


def nadal_limit(flange_angle_rad: float, friction: float) -> float:
    """Nadal's flange-climb limit of Y/Q: (tan delta - mu) / (1 + mu tan delta), delta the maximum
    flange angle of the wheel [rad], mu the wheel-rail friction coefficient (Nadal 1896)."""
    t = math.tan(float(flange_angle_rad))
    return (t - float(friction)) / (1.0 + float(friction) * t)


def stability_limit_n(q0_n: float, alpha: float = 1.0) -> float:
    """Instability limit of the sliding rms of band-passed SumY: (SumY)_lim / 2 [N]."""
    return 0.5 * prudhomme_limit_n(q0_n, alpha)


# ------------------------------------------------------------------------------------------ the run


def _finite(v):
    v = float(v)
    return v if math.isfinite(v) else None


def _check(name, value, limit, clause, *, upper=True):
    if value is None:
        return {"name": name, "value": None, "limit": limit, "pass": None, "clause": clause}
    ok = value <= limit if upper else value >= limit
    return {"name": name, "value": value, "limit": limit, "pass": bool(ok), "clause": clause}


def _wheelsets(timeseries) -> list[int]:
    axles = set()
    for key in timeseries:
        m = _Y_RE.match(key)
        if m:
            axles.add(int(m.group(1)))
    if not axles:
        raise ConfigError("assess: no ws{a}_{left|right}_Y_N columns in the time series")
    for a in sorted(axles):
        for side in ("left", "right"):
            for q in ("Y", "Q"):
                if f"ws{a}_{side}_{q}_N" not in timeseries:
                    raise ConfigError(f"assess: missing column ws{a}_{side}_{q}_N")
    return sorted(axles)


def assess_run(timeseries: dict, summary: dict | None = None, series: dict | None = None) -> dict:
    """Assess one run (module docstring: the column contract and the summary keys it reads).

    Returns a JSON-ready dict: ``settings`` (filters, windows, limits), ``wheels`` (per
    ``ws{a}_{side}``: Y/Q 2 m sliding-mean percentiles and max, dQ/Q0, quasi-static Y and Q),
    ``axles`` (per ``ws{a}``: Q0, SumY 2 m percentiles, Prud'homme limit, instability rms and
    limit, f0), ``checks`` (a list of {name, value, limit, pass, clause}; pass None = not
    evaluated) and ``pass`` (all evaluated checks pass).

    ``series``: a dict that, when given, receives the assessed quantities along the route for
    plots: ``series["wheels"][name] = {"s": centres, "Y_over_Q_2m": ..., "s_raw": s, "dQ_over_Q0": ...}``,
    ``series["axles"][name] = {"s": centres, "SumY_2m_N": ..., "s_rms": ..., "SumY_rms_N": ...}``.
    """
    summary = dict(summary or {})
    limits = dict(LIMITS)
    limits.update(summary.get("limits", {}) or {})
    alpha = float(summary.get("alpha_prudhomme", 1.0))
    for key in ("time_s", "distance_m"):
        if key not in timeseries:
            raise ConfigError(f"assess: missing column {key}")
    t = np.asarray(timeseries["time_s"], dtype=np.float64)
    if t.size < MIN_SAMPLES:
        raise ConfigError(f"assess: the run has {t.size} samples; at least {MIN_SAMPLES} are needed (a longer run)")
    fs = _fs(t)
    dist = np.asarray(timeseries["distance_m"], dtype=np.float64)
    if dist.shape != t.shape:
        raise ConfigError("assess: distance_m: expected the same length as time_s")
    axles = _wheelsets(timeseries)
    section = summary.get("curve_section_m")
    q0_given = summary.get("static_wheel_load_N")
    f0_given = summary.get("hunting_frequency_hz")
    flange, mu = summary.get("flange_angle_rad"), summary.get("friction_coefficient")
    nadal = nadal_limit(flange, mu) if flange is not None and mu is not None else None
    if series is not None:
        series.setdefault("wheels", {})
        series.setdefault("axles", {})

    wheels, axle_out, checks = {}, {}, []
    for idx, a in enumerate(axles):
        y = {side: lowpass(timeseries[f"ws{a}_{side}_Y_N"], fs) for side in ("left", "right")}
        q = {side: lowpass(timeseries[f"ws{a}_{side}_Q_N"], fs) for side in ("left", "right")}
        s_ws = np.asarray(timeseries.get(f"ws{a}_left_s_m", dist), dtype=np.float64)
        if q0_given is None:
            q0, q0_source = float(np.mean(0.5 * (q["left"] + q["right"]))), "mean of (Q_left + Q_right) / 2"
        else:
            q0 = float(q0_given[idx] if isinstance(q0_given, (list, tuple)) else q0_given)
            q0_source = "summary static_wheel_load_N"
        for side in ("left", "right"):
            name = f"ws{a}_{side}"
            with np.errstate(divide="ignore", invalid="ignore"):
                yq = np.where(q[side] > 0.0, y[side] / q[side], np.inf)
            lifted = int(np.sum(~np.isfinite(yq)))
            _, yq_mean = sliding_mean(s_ws, np.where(np.isfinite(yq), yq, 10.0))  # a lifted wheel counts as 10
            p_lo, p_hi = percentiles(yq_mean)
            dq = (q0 - q[side]) / q0
            w = {
                "Y_over_Q_2m_p0.15": _finite(p_lo),
                "Y_over_Q_2m_p99.85": _finite(p_hi),
                "Y_over_Q_2m_max": _finite(yq_mean.max()) if yq_mean.size else None,
                "samples_lifted": lifted,
                "dQ_over_Q0_p99.85": _finite(percentiles(dq)[1]),
                "dQ_over_Q0_max": _finite(dq.max()),
                "Y_max_N": _finite(y[side].max()),
                "Q_max_N": _finite(q[side].max()),
            }
            if section is not None:
                in_curve = bool(np.any((s_ws >= section[0]) & (s_ws <= section[1])))
                # a run that does not reach the curve: the quasi-static checks are "not evaluated"
                w["Y_qst_N"] = quasi_static(s_ws, y[side], section) if in_curve else None
                w["Q_qst_N"] = quasi_static(s_ws, q[side], section) if in_curve else None
            wheels[name] = w
            if series is not None:
                c_yq, _ = sliding_mean(s_ws, np.zeros_like(s_ws))
                series["wheels"][name] = {"s": c_yq, "Y_over_Q_2m": yq_mean, "s_raw": s_ws, "dQ_over_Q0": dq}
            checks.append(_check(f"{name} Y/Q (2 m mean, 99.85 %)", w["Y_over_Q_2m_p99.85"], limits["Y_over_Q"],
                                 "derailment quotient, EN 14363 (limit 0.8)"))
            if nadal is not None:
                checks.append(_check(f"{name} Y/Q (2 m mean, 99.85 %) vs Nadal", w["Y_over_Q_2m_p99.85"], nadal,
                                     "Nadal's flange-climb limit (tan d - mu) / (1 + mu tan d)"))
            checks.append(_check(f"{name} dQ/Q0 (99.85 %)", w["dQ_over_Q0_p99.85"], limits["dQ_over_Q0"],
                                 "wheel unloading, ASSUMED limit"))
            if section is not None:
                checks.append(_check(f"{name} Y_qst", w["Y_qst_N"], limits["Y_qst_N"], "quasi-static Y, ASSUMED limit"))
                checks.append(_check(f"{name} Q_qst", w["Q_qst_N"], limits["Q_qst_N"], "quasi-static Q, ASSUMED limit"))

        key = f"ws{a}_SumY_N"
        sum_y = lowpass(timeseries[key], fs) if key in timeseries else y["left"] - y["right"]
        _, sy_mean = sliding_mean(s_ws, sum_y)
        sy_lo, sy_hi = percentiles(sy_mean)
        sy_abs = max(abs(sy_lo), abs(sy_hi)) if sy_mean.size else math.nan
        lim_sy = prudhomme_limit_n(q0, alpha)
        raw_sum = np.asarray(timeseries[key], dtype=np.float64) if key in timeseries else (
            np.asarray(timeseries[f"ws{a}_left_Y_N"], dtype=np.float64)
            - np.asarray(timeseries[f"ws{a}_right_Y_N"], dtype=np.float64)
        )
        if f0_given is not None:
            f0, f0_source = float(f0_given), "summary hunting_frequency_hz"
        else:
            f0, f0_source = dominant_frequency(raw_sum, fs), "peak of the SumY spectrum in 0.5-15 Hz"
        band = (max(f0 - STABILITY_HALF_BAND_HZ, STABILITY_MIN_LOW_HZ), f0 + STABILITY_HALF_BAND_HZ)
        c_rms, rms = sliding_rms(s_ws, bandpass(raw_sum, fs, *band))
        rms_max = _finite(rms.max()) if rms.size else None
        if series is not None:
            c_sy, _ = sliding_mean(s_ws, np.zeros_like(s_ws))
            series["axles"][f"ws{a}"] = {"s": c_sy, "SumY_2m_N": sy_mean, "s_rms": c_rms, "SumY_rms_N": rms,
                                         "SumY_limit_N": lim_sy, "SumY_rms_limit_N": stability_limit_n(q0, alpha)}
        axle_out[f"ws{a}"] = {
            "Q0_N": q0,
            "Q0_source": q0_source,
            "SumY_2m_p0.15_N": _finite(sy_lo),
            "SumY_2m_p99.85_N": _finite(sy_hi),
            "SumY_2m_abs_N": _finite(sy_abs),
            "SumY_limit_N": lim_sy,
            "f0_hz": f0,
            "f0_source": f0_source,
            "stability_band_hz": list(band),
            "SumY_rms_100m_max_N": rms_max,
            "SumY_rms_limit_N": stability_limit_n(q0, alpha),
            "stability_windows": int(rms.size),
        }
        checks.append(_check(f"ws{a} SumY (2 m mean, 0.15/99.85 %)", _finite(sy_abs), lim_sy,
                             "track shifting, Prud'homme alpha (10 + 2 Q0/3) kN"))
        checks.append(_check(f"ws{a} SumY rms (100 m, f0 +- 2 Hz)", rms_max, stability_limit_n(q0, alpha),
                             "running stability, (SumY)_lim / 2"))
    evaluated = [c["pass"] for c in checks if c["pass"] is not None]
    return {
        "contract_version": 1,
        "settings": {
            "lowpass_hz": LOWPASS_HZ,
            "filter": f"Butterworth order {FILTER_ORDER}, zero-phase (filtfilt)",
            "sampling_hz": fs,
            "sliding_window_m": SLIDING_WINDOW_M,
            "sliding_step_m": SLIDING_STEP_M,
            "percentiles": list(PERCENTILES),
            "stability_window_m": STABILITY_WINDOW_M,
            "stability_step_m": STABILITY_STEP_M,
            "alpha_prudhomme": alpha,
            "limits": limits,
            "nadal_limit": nadal,
            "flange_angle_rad": float(flange) if flange is not None else None,
            "friction_coefficient": float(mu) if mu is not None else None,
            "curve_section_m": list(section) if section is not None else None,
        },
        "wheels": wheels,
        "axles": axle_out,
        "checks": checks,
        "pass": bool(all(evaluated)) if evaluated else None,
    }


# ----------------------------------------------------------------------------------- runs on disk

#: Summary keys assess_run reads (docs/assessment.md); a dynamics run's summary.json holds them in
#: its "assessment_inputs" block (taken first) or at the top level.
SUMMARY_KEYS = ("static_wheel_load_N", "hunting_frequency_hz", "curve_section_m", "alpha_prudhomme", "limits",
                "flange_angle_rad", "friction_coefficient")


def assess_columns(columns: dict, summary: dict | None = None, series: dict | None = None) -> dict:
    """:func:`assess_run` of a dynamics run's time-series table (taichi_wr.sim.outputs columns) with its
    summary: the inputs of ``summary["assessment_inputs"]`` (or the top level), and the wheelsets'
    own stations ``distance_m + wheelset_station_offsets_m[a]`` when the summary gives the offsets."""
    summary = dict(summary or {})
    inputs = dict(summary.get("assessment_inputs") or {})
    keys = {k: inputs.get(k, summary.get(k)) for k in SUMMARY_KEYS}
    keys = {k: v for k, v in keys.items() if v is not None}
    ts = dict(columns)
    offsets = inputs.get("wheelset_station_offsets_m")
    if offsets is not None and "distance_m" in ts:
        dist = np.asarray(ts["distance_m"], dtype=np.float64)
        for a, off in enumerate(offsets):
            ts.setdefault(f"ws{a + 1}_left_s_m", dist + float(off))
    return assess_run(ts, keys, series)


def read_timeseries(path) -> dict:
    """{column: array} of a run's ``timeseries.parquet`` (pyarrow), with a clear error on a bad file."""
    from pathlib import Path  # noqa: PLC0415

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: time-series file not found (expected a dynamics run's timeseries.parquet)")
    import pyarrow.parquet as pq  # noqa: PLC0415

    try:
        table = pq.read_table(p)
    except Exception as exc:  # pyarrow raises several types for a broken file
        raise ConfigError(f"{p}: not a readable Parquet file ({exc})") from None
    return {name: table.column(name).to_numpy() for name in table.column_names}


def assess_dir(run_dir, *, plot: bool = True) -> tuple[dict, dict]:
    """Assess the run in ``run_dir`` (``taichi-wr assess``): reads ``timeseries.parquet`` and, when
    present, ``summary.json``; writes ``assessment.json`` and (``plot``) ``assessment.png`` there.
    Returns (the assessment, {file kind: path})."""
    import json  # noqa: PLC0415
    from pathlib import Path  # noqa: PLC0415

    d = Path(run_dir)
    if not d.is_dir():
        raise ConfigError(f"{d}: run folder not found")
    cols = read_timeseries(d / "timeseries.parquet")
    summary = {}
    if (d / "summary.json").is_file():
        try:
            summary = json.loads((d / "summary.json").read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{d / 'summary.json'}: not valid JSON ({exc})") from None
    series = {}
    result = assess_columns(cols, summary, series)
    files = {"assessment": str(d / "assessment.json")}
    (d / "assessment.json").write_text(json.dumps(result, indent=2))
    if plot:
        files["assessment_png"] = str(plot_assessment(result, series, d / "assessment.png", title=str(summary.get("name", d.name))))
    return result, files


def plot_assessment(result: dict, series: dict, path, *, title: str = ""):
    """The assessed quantities along the route with their limits (PNG): 2 m Y/Q of every wheel,
    2 m SumY of every wheelset, dQ/Q0 of every wheel, 100 m rms of band-passed SumY."""
    from pathlib import Path  # noqa: PLC0415

    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    limits = result["settings"]["limits"]
    fig, axes = plt.subplots(4, 1, figsize=(9, 10.5), sharex=True)
    for name, w in series.get("wheels", {}).items():
        axes[0].plot(w["s"], w["Y_over_Q_2m"], lw=0.8, label=name)
        axes[2].plot(w["s_raw"], w["dQ_over_Q0"], lw=0.6, label=name)
    axes[0].axhline(limits["Y_over_Q"], color="k", ls="--", lw=1, label=f"limit {limits['Y_over_Q']:g}")
    if result["settings"].get("nadal_limit") is not None:
        axes[0].axhline(result["settings"]["nadal_limit"], color="r", ls=":", lw=1,
                        label=f"Nadal {result['settings']['nadal_limit']:.2f}")
    axes[2].axhline(limits["dQ_over_Q0"], color="k", ls="--", lw=1, label=f"limit {limits['dQ_over_Q0']:g}")
    for i, (name, a) in enumerate(series.get("axles", {}).items()):
        line, = axes[1].plot(a["s"], np.asarray(a["SumY_2m_N"]) * 1e-3, lw=0.8, label=name)
        axes[1].axhline(a["SumY_limit_N"] * 1e-3, color=line.get_color(), ls="--", lw=0.8)
        axes[1].axhline(-a["SumY_limit_N"] * 1e-3, color=line.get_color(), ls="--", lw=0.8)
        line, = axes[3].plot(a["s_rms"], np.asarray(a["SumY_rms_N"]) * 1e-3, ".-", lw=0.8, label=name)
        axes[3].axhline(a["SumY_rms_limit_N"] * 1e-3, color=line.get_color(), ls="--", lw=0.8)
    axes[0].set_ylabel("Y/Q, 2 m mean")
    axes[1].set_ylabel("SumY, 2 m mean [kN]\n(dashed: Prud'homme)")
    axes[2].set_ylabel("dQ/Q0 (20 Hz)")
    axes[3].set_ylabel("SumY rms 100 m [kN]\n(f0 +- 2 Hz; dashed: limit)")
    axes[3].set_xlabel("distance along the route [m] (each wheelset's own station)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, ncol=4, loc="upper left")
    verdict = {True: "PASS", False: "FAIL", None: "not evaluated"}[result["pass"]]
    fig.suptitle(f"{title}: EN 14363-style assessment, {verdict}", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

#!/usr/bin/env python
"""Convergence of the R400 run on the flexible track: more modes or a longer section change the peak
forces by < 2 % (issue 8's criterion), with controls that tell a convergence defect from sensitivity.

Usage:
    python scripts/check_track_convergence.py [--scene scenes/crh2_r400_v100.toml] [--distance 300]
        [--variants NAME,NAME,...] [--keep DIR]

Runs the scene (multi-point world only) with the default track (one 12 m section per bogie,
20/20/30 modes) and variants: longer sections (18 m with 30/30/45 modes, 24 m with 40/40/60: the
same modes per metre), 1.2x the modes of every family (24/24/36, against the default both at
dt = 5e-5 s: more vertical modes than sleepers need the smaller step, docs/track.md), and two
controls that are not convergence parameters: half the step (dt 5e-5 s) and the pads' lateral
stiffness 1 % higher. For each pair it prints per wheel the peak contact normal force and the peak
|lateral force Y| (summary.json's max_normal_force_N, max_lateral_force_N) and their relative changes, the station where the two runs part (the leading wheelset's
lateral displacement differs by more than 50 um for the first time) and, per run, the stations
where the leading outer wheel's load carries bursts of 35-110 Hz oscillation (RMS > 200 N over a
5 m window; docs/track.md "Convergence of the coupled run"). Exit status 0 when every change is
< 2 % (|Y| only where above 5 kN), 1 otherwise. The short version is tests/test_track_coupling.py's
test_peak_contact_forces_converge_with_modes_and_section_length.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from taichi_wr import _runtime  # noqa: E402
from taichi_wr.dynamics import run_dynamics  # noqa: E402
from taichi_wr.scene import load_scene  # noqa: E402


def _modes(length: float, n: int) -> list[str]:
    return [f"flexible_track.section_length={length}", f"flexible_track.n_vertical={n}",
            f"flexible_track.n_lateral={n}", f"flexible_track.n_torsion={n * 3 // 2}"]


VARIANTS = {
    "default": [],
    "section 18 m": _modes(18.0, 30),
    "section 24 m": _modes(24.0, 40),
    "default at dt 5e-5": ["simulation.dt_s=5e-5"],
    "modes x1.2 at dt 5e-5": ["simulation.dt_s=5e-5", *_modes(12.0, 24)],
    "pad lateral stiffness +1 %": ["flexible_track.pad_kl=1.515e7"],
}
#: (variant, reference, kind): "convergence" pairs are the issue's criterion, "control" pairs show
#: how the run answers a change that is not a convergence parameter.
PAIRS = (
    ("section 18 m", "default", "convergence"),
    ("section 24 m", "section 18 m", "convergence"),
    ("modes x1.2 at dt 5e-5", "default at dt 5e-5", "convergence"),
    ("default at dt 5e-5", "default", "control"),
    ("pad lateral stiffness +1 %", "default", "control"),
)
WHEELS = [f"ws{a}_{side}" for a in range(1, 5) for side in ("left", "right")]
BURST_BAND_HZ = (35.0, 110.0)
BURST_RMS_N = 200.0
BURST_WINDOW_M = 5.0


def run_variant(scene_path: str, overrides: list[str], out_dir: Path) -> dict:
    """The run's time series columns as arrays (timeseries.parquet of the run) and its "peaks"."""
    import pyarrow.parquet as pq  # noqa: PLC0415

    scene = load_scene(scene_path, overrides)
    summary = run_dynamics(scene, progress=False, write=True, out_dir=out_dir)
    table = pq.read_table(out_dir / "timeseries.parquet")
    series = {name: np.asarray(table[name]) for name in table.column_names}
    # per wheel (peak contact normal force, peak |lateral force Y|) [N], the summary's values
    series["peaks"] = {w: (m["max_normal_force_N"], m["max_lateral_force_N"]) for w, m in summary["wheels"].items()}
    return series


def parting_station(a: dict, b: dict, tol_mm: float = 0.05) -> float:
    """First station [m] where the leading wheelset's lateral displacement differs by > tol_mm (nan: never)."""
    n = min(len(a["ws1_y_mm"]), len(b["ws1_y_mm"]))
    s_a = a["distance_m"][:n]
    s_b = b["distance_m"][:n]
    if not np.allclose(s_a, s_b, rtol=0, atol=1e-6):  # different dt: compare at the stations of a
        y_b = np.interp(s_a, b["distance_m"], b["ws1_y_mm"])
    else:
        y_b = b["ws1_y_mm"][:n]
    off = np.abs(a["ws1_y_mm"][:n] - y_b) > tol_mm
    return float(s_a[np.argmax(off)]) if off.any() else float("nan")


def burst_stations(series: dict, wheel: str = "ws1_right") -> list[float]:
    """Start stations [m] of the 5 m windows whose 35-110 Hz wheel-load RMS exceeds BURST_RMS_N."""
    s = series["distance_m"]
    t = series["time_s"]
    q = series[f"{wheel}_Q_N"]
    out = []
    for start in np.arange(s[0] + BURST_WINDOW_M, s[-1] - BURST_WINDOW_M, BURST_WINDOW_M):
        m = (s >= start) & (s < start + BURST_WINDOW_M)
        if m.sum() < 16:
            continue
        x = q[m] - np.polyval(np.polyfit(t[m], q[m], 2), t[m])
        f = np.fft.rfftfreq(len(x), t[m][1] - t[m][0])
        amp = np.abs(np.fft.rfft(x)) * 2.0 / len(x)
        band = (f > BURST_BAND_HZ[0]) & (f < BURST_BAND_HZ[1])
        if np.sqrt(0.5 * (amp[band] ** 2).sum()) > BURST_RMS_N:
            out.append(float(start))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scene", default=str(ROOT / "scenes" / "crh2_r400_v100.toml"))
    parser.add_argument("--distance", type=float, default=300.0)
    parser.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated subset of: " + ", ".join(VARIANTS))
    parser.add_argument("--keep", default=None, help="keep each run's outputs under this folder")
    args = parser.parse_args(argv)
    chosen = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in chosen if v not in VARIANTS]
    if unknown:
        parser.error(f"--variants: unknown {unknown}; expected some of {list(VARIANTS)}")
    _runtime.init("cpu", offline_cache_dir=str(ROOT / ".ti_cache"))
    common = [f"simulation.distance_m={args.distance}", "simulation.track=flexible",
              "simulation.compare_single_point=false", "output.plot=false"]
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(args.keep) if args.keep else Path(tmp)
        for i, name in enumerate(chosen):
            results[name] = run_variant(args.scene, common + VARIANTS[name], base / f"variant_{i}")
            print(f"{name}: done; bursts of 35-110 Hz on ws1_right's load (5 m windows from s =): "
                  f"{', '.join(f'{x:.0f}' for x in burst_stations(results[name])) or 'none'}", flush=True)
    worst = 0.0
    for a, b, kind in PAIRS:
        if a not in results or b not in results:
            continue
        pa, pb = results[a]["peaks"], results[b]["peaks"]
        print(f"\n{a} vs {b} ({kind}): change of the peak normal force N and peak |Y| per wheel [%]; "
              f"the runs part at s = {parting_station(results[a], results[b]):.1f} m")
        pair_worst = 0.0
        for wheel in WHEELS:
            (n_a, y_a), (n_b, y_b) = pa[wheel], pb[wheel]
            dn, dy = 100 * (n_a / n_b - 1), 100 * (y_a / y_b - 1)
            pair_worst = max(pair_worst, abs(dn), abs(dy) if y_b > 5e3 else 0.0)
            print(f"  {wheel:<10} N {n_b / 1e3:7.1f} kN {dn:+6.2f} %   |Y| {y_b / 1e3:6.1f} kN {dy:+6.2f} %")
        print(f"  largest change: {pair_worst:.2f} %")
        if kind == "convergence":
            worst = max(worst, pair_worst)
    print(f"\nlargest change over the convergence pairs (|Y| only where above 5 kN): {worst:.2f} % (criterion < 2 %)")
    return 0 if worst < 2.0 else 1


if __name__ == "__main__":
    raise SystemExit(main())

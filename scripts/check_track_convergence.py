#!/usr/bin/env python
"""Convergence of the R400 run on the flexible track: more modes or a longer section change the peak
forces by < 2 % (issue 8's criterion).

Usage:
    python scripts/check_track_convergence.py [--scene scenes/crh2_r400_v100.toml] [--distance 300]

Runs the scene (multi-point only) with the default track (one 12 m section per bogie, 20/20/30
modes), a longer section (18 m, 30/30/45 modes) at the same dt, and 1.2x the modes of every family
(24/24/36) against the default both at dt = 5e-5 s (more vertical modes than sleepers need the
smaller step, docs/track.md), and prints per wheel the peak normal force and peak |lateral force|
and the relative changes. The short version is tests/test_track_coupling.py's
test_peak_contact_forces_converge_with_modes_and_section_length.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from taichi_wr import _runtime  # noqa: E402
from taichi_wr.dynamics import run_dynamics  # noqa: E402
from taichi_wr.scene import load_scene  # noqa: E402

VARIANTS = {
    "default": [],
    "longer section (18 m)": ["flexible_track.section_length=18.0", "flexible_track.n_vertical=30",
                              "flexible_track.n_lateral=30", "flexible_track.n_torsion=45"],
    "default, dt 5e-5": ["simulation.dt_s=5e-5"],
    "modes x1.2, dt 5e-5": ["simulation.dt_s=5e-5", "flexible_track.n_vertical=24", "flexible_track.n_lateral=24",
                            "flexible_track.n_torsion=36"],
}
PAIRS = (("longer section (18 m)", "default"), ("modes x1.2, dt 5e-5", "default, dt 5e-5"))


def peaks(scene_path: str, overrides: list[str]) -> dict:
    scene = load_scene(scene_path, overrides)
    summary = run_dynamics(scene, progress=False, write=False)
    return {name: (m["max_normal_force_N"], m["max_lateral_force_N"]) for name, m in summary["wheels"].items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scene", default=str(ROOT / "scenes" / "crh2_r400_v100.toml"))
    parser.add_argument("--distance", type=float, default=300.0)
    args = parser.parse_args(argv)
    _runtime.init("cpu", offline_cache_dir=str(ROOT / ".ti_cache"))
    common = [f"simulation.distance_m={args.distance}", "simulation.track=flexible",
              "simulation.compare_single_point=false", "output.plot=false"]
    results = {}
    for name, over in VARIANTS.items():
        results[name] = peaks(args.scene, common + over)
        print(f"{name}: done", flush=True)
    worst = 0.0
    for a, b in PAIRS:
        print(f"\n{a} vs {b}: change of the peak normal force N and peak |Y| per wheel [%]")
        for wheel, (n_b, y_b) in results[b].items():
            n_a, y_a = results[a][wheel]
            dn, dy = 100 * (n_a / n_b - 1), 100 * (y_a / y_b - 1)
            worst = max(worst, abs(dn), abs(dy) if y_b > 5e3 else 0.0)
            print(f"  {wheel:<10} N {n_b / 1e3:7.1f} kN {dn:+6.2f} %   |Y| {y_b / 1e3:6.1f} kN {dy:+6.2f} %")
    print(f"\nlargest change (|Y| only where above 5 kN): {worst:.2f} % (criterion < 2 %)")
    return 0 if worst < 2.0 else 1


if __name__ == "__main__":
    raise SystemExit(main())

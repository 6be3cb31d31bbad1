"""Open recordings in the rerun viewer, headless, and screenshot each tab of their blueprint.

Runs the viewer binary of rerun-sdk under Xvfb with Mesa's software Vulkan driver (lavapipe): the
only way found to render here (no GPU, no display; the GL backend lacks R32Float render targets and
``rerun --headless`` cannot get a render context). Needs ``xvfb-run`` and ``mesa-vulkan-drivers``
(Debian: ``apt-get install xvfb xauth mesa-vulkan-drivers``). For each tab it saves the tab as a
blueprint file (.rbl, the same application id), opens ``RECORDING + tab.rbl`` with
``--screenshot-to``, and collects the viewer's WARN/ERROR lines; lines about the environment
(Docker, the X server, the software rasterizer, the locale) are listed apart. Exit status 1 if any
other warning or error appears, or a screenshot is missing.

    python scripts/check_viewer.py --run out/crh2_r400_v100/run.rrd --geometry out/lma_fig9/run.rrd --out shots/
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

#: Viewer log lines about this machine, not about the data or the blueprint.
ENVIRONMENT = ("inside a Docker container", "XSETTINGS", "XRandR", "Software rasterizer", "Failed to parse locale",
               "transparent surface", "XDG_RUNTIME_DIR")
ANSI = re.compile(r"\x1b\[[0-9;]*m")


def shoot(recording: Path, blueprint, name: str, out: Path, port: int) -> tuple[list[str], list[str], Path]:
    rbl = out / f"{name}.rbl"
    blueprint.save("taichi_wr", str(rbl))
    png = out / f"{name}.png"
    env = dict(os.environ, VK_ICD_FILENAMES="/usr/share/vulkan/icd.d/lvp_icd.x86_64.json", RERUN_ANALYTICS="0")
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1600x1000x24", "rerun", "--renderer", "vulkan", "--bind", "127.0.0.1",
           "--port", str(port), "--window-size", "1600x1000", "--screenshot-to", str(png), str(recording), str(rbl)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    lines = [ANSI.sub("", ln) for ln in (proc.stdout + proc.stderr).splitlines()]
    flagged = [ln for ln in lines if " WARN " in ln or " ERROR " in ln or ln.startswith(("error", "Error", "thread"))]
    env_lines = [ln for ln in flagged if any(e in ln for e in ENVIRONMENT)]
    other = [ln for ln in flagged if ln not in env_lines]
    if proc.returncode != 0:
        other.append(f"viewer exit status {proc.returncode}")
    return other, env_lines, png


def main(argv=None) -> int:
    from taichi_wr.viewer.blueprint import default_blueprint
    from taichi_wr.viewer.geometry_log import geometry_blueprint

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--run", type=Path, help="a run's run.rrd (both methods)")
    p.add_argument("--geometry", type=Path, help="a geometry study's .rrd")
    p.add_argument("--yaws", default="yaw_0mrad", help="comma-separated yaw roots of the geometry recording")
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    jobs = []
    if a.run:
        roots = ("multi_point", "single_point")
        jobs.append((a.run, default_blueprint(roots), "run_comparison"))
        for outer, method in ((1, "multi_point"), (2, "single_point")):
            for inner, tab in enumerate(("overview", "profiles", "contacts", "motion")):
                if method == "single_point" and tab != "profiles":
                    continue  # the same views as the multi-point method's
                jobs.append((a.run, default_blueprint(roots, active_tab=outer, inner_tab=inner), f"run_{method}_{tab}"))
    if a.geometry:
        yaws = a.yaws.split(",")
        jobs.append((a.geometry, geometry_blueprint(yaws), "geometry"))
    bad = 0
    for i, (rec, bp, name) in enumerate(jobs):
        other, env_lines, png = shoot(rec, bp, name, a.out, 9890 + i)
        ok = png.is_file() and not other
        bad += not ok
        print(f"{name}: {'ok' if ok else 'FAILED'}, screenshot {png if png.is_file() else 'missing'}, "
              f"{len(env_lines)} environment warnings, {len(other)} other warnings/errors", flush=True)
        for ln in other:
            print(f"    {ln[:300]}")
    if jobs:
        print("environment warnings (last run):")
        for ln in env_lines:
            print(f"    {ln[:200]}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python
"""Regenerate ``profiles/LMA_reconstructed.txt`` and ``profiles/LMA_hollow_worn.txt`` exactly.

LMA_reconstructed.txt
    Our own geometric construction of the LMA wheel profile (Chinese EMU wheel; TB/T 449) from
    tangent circular arcs and straight lines, written at 0.1 mm in CONTACT's convention
    (``y_mm z_mm``: flange at -y, z = r - r0 positive toward the rail, origin at the taping line).
    The chain, from the flange back to the field side (radii in mm, tangent angles in degrees):

    ====  ===================================================================================
    R25   convex, vertical tangent at the flange back y = -70, internally tangent to R12
    R12   convex, flange tip at (-54, 28), horizontal there; ends at tangent angle TAU_12_15
    R15   convex, ends at tangent angle -70 deg
    line  at -70 deg (flange flank), length LINE_70_MM
    R14   concave (flange root), ends at tangent angle TAU_14_90
    R90   concave, ends at tangent angle TAU_90_450
    R450  concave, ends where the slope is -1/40 (passes through the origin y = 0, z = 0)
    line  slope -1/40 up to y = 30
    line  slope -1/15 from y = 30 to 60 (kink at 30)
    line  slope -1 (45 deg chamfer) from y = 60 to 65 (kink at 60)
    ====  ===================================================================================

    The radii are round design values; the four free parameters (TAU_12_15, LINE_70_MM,
    TAU_14_90, TAU_90_450) were fitted by least squares (vertical residuals) to the points of the
    public LMA file of github.com/Legend19960404/Wheel-Rail-Interaction-Dataset
    (``standard_profiles/LMA.txt``; it has no licence, so it is not shipped and none of its points
    are copied). Freeing the radii as well moves them by < 2e-5 mm relative to the round values.
    Run with ``--check path/to/LMA.txt`` to print the deviation from that file again, and with
    ``--refit path/to/LMA.txt`` to redo the fit (prints the parameters; the files are still
    written from the constants below).

    Points: y = -70.0, -69.9, ..., 65.0 (1351 points) plus the 7 arc/line junctions that do not
    fall on that grid; z to 1e-6 mm.

LMA_hollow_worn.txt
    ``taichi_wr.profiles.hollow_wear`` applied to LMA_reconstructed.txt with HOLLOW_DEPTH_M,
    HOLLOW_WIDTH_M and HOLLOW_CENTRE_M below: the stand-in for the paper's (unpublished) worn LMA.

Usage::

    python scripts/make_profiles.py [--out profiles] [--check LMA.txt] [--refit LMA.txt]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from taichi_wr.profiles import hollow_wear, read_xy, write_contact_xy

# --- LMA design (mm, degrees) -------------------------------------------------------------------
FLANGE_BACK_Y = -70.0
FLANGE_TIP = (-54.0, 28.0)
RADII = {"R25": 25.0, "R12": 12.0, "R15": 15.0, "R14": 14.0, "R90": 90.0, "R450": 450.0}
FLANK_ANGLE_DEG = -70.0
# Fitted to the legend LMA points (see the module docstring).
TAU_12_15 = -6.904743654735
LINE_70_MM = 6.46722884202
TAU_14_90 = -14.7873456188
TAU_90_450 = -3.344152168398
TREAD_SLOPES = (-1.0 / 40.0, -1.0 / 15.0, -1.0)  # 4.25..30, 30..60, 60..65
TREAD_KINKS_Y = (30.0, 60.0, 65.0)

# --- hollow wear (m) ------------------------------------------------------------------------------
HOLLOW_DEPTH_M = 1.0e-3
HOLLOW_WIDTH_M = 40.0e-3
HOLLOW_CENTRE_M = 4.5e-3


def _convex_point(c, r, tau):
    """Point of a convex arc (centre below the curve) where the tangent angle is tau [rad]."""
    return c + r * np.array([-math.sin(tau), math.cos(tau)])


def _concave_point(c, r, tau):
    """Point of a concave arc (centre above the curve) where the tangent angle is tau [rad]."""
    return c + r * np.array([math.sin(tau), -math.cos(tau)])


def lma_segments(
    tau_12_15=TAU_12_15, line_70=LINE_70_MM, tau_14_90=TAU_14_90, tau_90_450=TAU_90_450, radii=None
):
    """The LMA as a list of segments ``(kind, a, b, sign, y0, y1)``, y increasing.

    ``kind == "arc"``: ``a`` = centre (y, z), ``b`` = radius, ``sign`` +1 upper (convex) / -1 lower
    (concave) half; ``kind == "line"``: ``a`` = a point (y, z), ``b`` = slope dz/dy.
    """
    r = dict(RADII if radii is None else radii)
    c12 = np.array([FLANGE_TIP[0], FLANGE_TIP[1] - r["R12"]])
    cy25 = FLANGE_BACK_Y + r["R25"]
    c25 = np.array([cy25, c12[1] - math.sqrt((r["R25"] - r["R12"]) ** 2 - (cy25 - c12[0]) ** 2)])
    p_back = np.array([FLANGE_BACK_Y, c25[1]])
    p_25_12 = c25 + r["R25"] * (c12 - c25) / (r["R25"] - r["R12"])
    segs = [("arc", c25, r["R25"], +1, p_back[0], p_25_12[0])]
    t1 = math.radians(tau_12_15)
    p1 = _convex_point(c12, r["R12"], t1)
    segs.append(("arc", c12, r["R12"], +1, p_25_12[0], p1[0]))
    c15 = p1 - r["R15"] * np.array([-math.sin(t1), math.cos(t1)])
    tf = math.radians(FLANK_ANGLE_DEG)
    p2 = _convex_point(c15, r["R15"], tf)
    segs.append(("arc", c15, r["R15"], +1, p1[0], p2[0]))
    p3 = p2 + line_70 * np.array([math.cos(tf), math.sin(tf)])
    segs.append(("line", p2, math.tan(tf), 0, p2[0], p3[0]))
    c14 = p3 + r["R14"] * np.array([-math.sin(tf), math.cos(tf)])
    t2 = math.radians(tau_14_90)
    p4 = _concave_point(c14, r["R14"], t2)
    segs.append(("arc", c14, r["R14"], -1, p3[0], p4[0]))
    c90 = p4 + r["R90"] * np.array([-math.sin(t2), math.cos(t2)])
    t3 = math.radians(tau_90_450)
    p5 = _concave_point(c90, r["R90"], t3)
    segs.append(("arc", c90, r["R90"], -1, p4[0], p5[0]))
    c450 = p5 + r["R450"] * np.array([-math.sin(t3), math.cos(t3)])
    p6 = _concave_point(c450, r["R450"], math.atan(TREAD_SLOPES[0]))
    segs.append(("arc", c450, r["R450"], -1, p5[0], p6[0]))
    start = p6
    for slope, y_end in zip(TREAD_SLOPES, TREAD_KINKS_Y):
        segs.append(("line", start, slope, 0, start[0], y_end))
        start = np.array([y_end, start[1] + slope * (y_end - start[0])])
    return segs


def lma_z(y, segs=None):
    """z [mm] (= r - r0) of the constructed LMA at y [mm] (array); NaN outside [-70, 65]."""
    segs = lma_segments() if segs is None else segs
    y = np.asarray(y, dtype=np.float64)
    z = np.full(y.shape, np.nan)
    for k, (kind, a, b, sign, y0, y1) in enumerate(segs):
        m = ((y >= y0) if k == 0 else (y > y0)) & (y <= y1)
        if kind == "arc":
            z[m] = a[1] + sign * np.sqrt(np.maximum(b * b - (y[m] - a[0]) ** 2, 0.0))
        else:
            z[m] = a[1] + b * (y[m] - a[0])
    return z


def lma_points():
    """(y, z) [mm] of the reconstructed LMA: the 0.1 mm grid plus the junctions off the grid."""
    segs = lma_segments()
    grid = np.arange(-700, 651) / 10.0
    junctions = np.array([s[4] for s in segs[1:]])
    off_grid = junctions[np.min(np.abs(junctions[:, None] - grid[None, :]), axis=1) > 1e-6]
    y = np.sort(np.r_[grid, off_grid])
    return y, lma_z(y, segs)


def deviation_from(legend_path):
    """Vertical and normal deviation [mm] of the construction from a legend LMA file."""
    d = np.loadtxt(legend_path)
    y, z = d[:, 0], d[:, 1]
    segs = lma_segments()
    dz = lma_z(y, segs) - z
    yy = np.linspace(-70.0, 65.0, 270001)
    slope = np.gradient(lma_z(yy, segs), yy)
    dn = dz / np.sqrt(1.0 + np.interp(y, yy, slope) ** 2)
    return {
        "n": int(y.size),
        "vertical_max": float(np.max(np.abs(dz[1:]))),  # y = -70 has a vertical tangent
        "vertical_rms": float(np.sqrt(np.mean(dz[1:] ** 2))),
        "normal_max": float(np.max(np.abs(dn))),
        "normal_rms": float(np.sqrt(np.mean(dn**2))),
    }


def refit(legend_path):
    """Least-squares fit of the four free parameters (and, separately, of all radii) to a legend file."""
    from scipy.optimize import least_squares

    d = np.loadtxt(legend_path)
    y, z = d[1:, 0], d[1:, 1]

    def resid(p, radii=None):
        segs = lma_segments(*p[:4], radii=radii)
        return np.r_[lma_z(y, segs) - z, 1e3 * lma_z(np.array([0.0]), segs)]

    p0 = [TAU_12_15 + 0.5, LINE_70_MM - 0.3, TAU_14_90 + 0.5, TAU_90_450 - 0.2]
    fit = least_squares(resid, p0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    names = list(RADII)
    full = least_squares(
        lambda q: resid(q[:4], dict(zip(names, q[4:]))),
        np.r_[fit.x, [RADII[k] for k in names]],
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
    )
    return fit.x, dict(zip(names, full.x[4:]))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "profiles"))
    parser.add_argument("--check", metavar="LMA_TXT", help="print the deviation from a legend LMA file")
    parser.add_argument("--refit", metavar="LMA_TXT", help="redo the least-squares fit and print it")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    if args.refit:
        params, radii = refit(args.refit)
        print("fitted TAU_12_15, LINE_70_MM, TAU_14_90, TAU_90_450 =", ", ".join(f"{v:.12g}" for v in params))
        print("all radii free:", ", ".join(f"{k}={v:.8f}" for k, v in radii.items()))

    y, z = lma_points()
    recon = out / "LMA_reconstructed.txt"
    header = [
        "LMA wheel profile, geometric reconstruction (taichi_wr, Apache-2.0; scripts/make_profiles.py).",
        "Tangent arcs R25 (flange back, vertical at y=-70), R12 (flange tip 28 mm at y=-54), R15,",
        "a 70 deg flank line, R14, R90, R450 (flange root / tread), then lines 1:40 to y=30,",
        "1:15 to y=60 and a 45 deg chamfer to y=65. Free junction parameters fitted to a public LMA",
        "point set (max deviation about 1e-6 mm); see profiles/README.md.",
        "Columns: y [mm], z [mm]. CONTACT convention: flange at -y, field side +y,",
        "z = r - r0 positive toward the rail; origin at the taping line (y=0, z=0).",
        "Read: taichi_wr.profiles.read_xy(path, kind='wheel', units='mm', flange_side='negative', z_up=False)",
    ]
    with open(recon, "w", encoding="utf-8", newline="\n") as f:
        f.writelines(f"# {line}\n" for line in header)
        f.writelines(f"{yi:.6f} {zi + 0.0:.6f}\n" for yi, zi in zip(y, z))

    new = read_xy(recon, kind="wheel", units="mm", flange_side="negative", z_up=False, name="LMA")
    worn = hollow_wear(
        new, depth=HOLLOW_DEPTH_M, width=HOLLOW_WIDTH_M, centre=HOLLOW_CENTRE_M, name="LMA_hollow"
    )
    write_contact_xy(
        worn,
        out / "LMA_hollow_worn.txt",
        header=[
            "Hollow-worn LMA wheel (taichi_wr, Apache-2.0; scripts/make_profiles.py): a stand-in for",
            "the worn LMA of Ren, Iwnicki & Xie (2011), which is not public.",
            "h_worn(u) = h(u) - depth*cos^2(pi*(u-centre)/width) for |u-centre| < width/2 applied to",
            (
                f"LMA_reconstructed.txt with depth = {HOLLOW_DEPTH_M * 1e3:g} mm, "
                f"width = {HOLLOW_WIDTH_M * 1e3:g} mm, centre = {HOLLOW_CENTRE_M * 1e3:g} mm."
            ),
            "Columns: y [mm], z [mm]. CONTACT convention: flange at -y, z = r - r0 toward the rail.",
            "Read: taichi_wr.profiles.read_xy(path, kind='wheel', units='mm', flange_side='negative', z_up=False)",
        ],
    )
    print(f"wrote {recon} ({y.size} points) and {out / 'LMA_hollow_worn.txt'}")

    if args.check:
        dev = deviation_from(args.check)
        print(
            f"deviation from {args.check} ({dev['n']} points): vertical max {dev['vertical_max']:.3g} mm, "
            f"rms {dev['vertical_rms']:.3g} mm; normal max {dev['normal_max']:.3g} mm, rms {dev['normal_rms']:.3g} mm"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

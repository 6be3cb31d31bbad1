#!/usr/bin/env python
"""Where the EN 15302 tread-to-flange-root contact jumps lie, and which profile treatment moves them.

An independent rigid recomputation (NumPy/SciPy only, none of taichi_wr's geometry): zero roll,
each wheel lowered onto its rail until the vertical gap closes, contact = the point of minimum
vertical gap. It prints (markdown) the tables of docs/validation.md, section 5:

1. the knot lattice of the profile files (they are C2 cubic splines through 1 mm tables);
2. the jump locations of wheels H (E3), B (E2) and I (E4) under each profile treatment
   (interpolation, discretisation, smoothing, rail inclination, lateral placement);
3. how the rounding of the rail table to 1 um moves them (Monte Carlo);
4. tan gamma_e of E3 at 2.5 and 2.6 mm for a jump at a given y, Delta-r sampled at a given step;
5. the jump in taichi_wr's own contact search (Taichi, CPU) against its discretisation options.

Usage:
    python scripts/en15302_jump_study.py --refdata ../shared/refdata [--draws 200] [--parts 1,2,3,4,5]

Conventions: the EN files' own (y toward the right rail, mm); a right wheel on the right rail
(both files: gauge side at -y), so the jump of a case lies at y > 0 for its right wheel.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.interpolate import Akima1DInterpolator, CubicSpline, PchipInterpolator, make_lsq_spline, make_smoothing_spline

#: Interval of the reference Delta-r grid (EN y, mm) that holds each wheel's first flange-root jump:
#: dr_ce_E3 is on the tread at 2.5 and on the flange root at 2.6, E2 at 2.9 / 3.0, E4 at 1.7 / 1.8.
REFERENCE_INTERVALS = {"H": (2.5, 2.6), "B": (2.9, 3.0), "I": (1.7, 1.8)}
#: Wheel contact lateral positions (file y, mm) below which a contact counts as the flange-root one.
ROOT_SPLIT_MM = -5.0
#: Wheel lateral range searched (mm, file coordinates): tread and flange root, not the flange.
WHEEL_RANGE_MM = (-40.0, 30.0)


class Curve:
    """z(y) of a profile table (mm) under one interpolation; NaN outside the table."""

    def __init__(self, pts: np.ndarray, kind: str, lam: float | None = None):
        self.y, self.z = pts[:, 0], pts[:, 1]
        self.kind = kind
        makers = {
            "cubic": lambda: CubicSpline(self.y, self.z),  # not-a-knot, as the files were made
            "pchip": lambda: PchipInterpolator(self.y, self.z),
            "akima": lambda: Akima1DInterpolator(self.y, self.z),
            "smooth": lambda: make_smoothing_spline(self.y, self.z, lam=lam),
            "linear": lambda: None,
        }
        self.f = makers[kind]()

    def __call__(self, y):
        y = np.asarray(y, dtype=float)
        z = np.interp(y, self.y, self.z) if self.f is None else self.f(y)
        return np.where((y < self.y[0]) | (y > self.y[-1]), np.nan, z)


def gaps(wheel: Curve, rail: Curve, shift: float, mode: str, dense: np.ndarray):
    """Vertical gap wheel - rail at the evaluated wheel positions; rail lateral = wheel lateral + shift.

    mode: "dense" (the interpolants on a fine wheel grid), "vertices" (both polylines, exact:
    the minimum of a difference of two polylines lies on a vertex of one of them), "wheel_points"
    (only the wheel table's points, rail interpolated), "rail_points" (only the rail table's points,
    wheel interpolated).
    """
    if mode == "dense":
        yw = dense
    elif mode == "vertices":
        yw = np.unique(np.r_[wheel.y, rail.y - shift])
    elif mode == "wheel_points":
        yw = wheel.y
    elif mode == "rail_points":
        yw = rail.y - shift
    else:
        raise ValueError(mode)
    yw = yw[(yw >= WHEEL_RANGE_MM[0]) & (yw <= WHEEL_RANGE_MM[1])]
    g = wheel(yw) - rail(yw + shift)
    ok = np.isfinite(g)
    return yw[ok], g[ok]


def minima_difference(wheel, rail, y, mode, dense):
    """(tread minimum - flange-root minimum) of the gap [mm] at wheelset displacement y."""
    yw, g = gaps(wheel, rail, y, mode, dense)
    tread = yw > ROOT_SPLIT_MM
    return g[tread].min() - g[~tread].min()


def jump_location(wheel, rail, lo, hi, mode="dense", dense=None, tol=1e-7):
    """EN y [mm] in (lo, hi) where the contact moves from the tread to the flange root (bisection)."""
    f_lo = minima_difference(wheel, rail, lo, mode, dense)
    f_hi = minima_difference(wheel, rail, hi, mode, dense)
    if not (f_lo < 0.0 < f_hi):
        return float("nan")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if minima_difference(wheel, rail, mid, mode, dense) < 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def table_1mm(pts: np.ndarray) -> np.ndarray:
    """The 1 mm table a file's cubic spline passes through: the spline's values at the lattice."""
    y, z = pts[:, 0], pts[:, 1]
    knots = np.r_[y[0], np.arange(np.ceil(y[0] + 1e-9), y[-1] - 1e-9, 1.0), y[-1]]
    return np.c_[knots, CubicSpline(y, z)(knots)]


def lattice_residual(pts: np.ndarray, interior: np.ndarray) -> float:
    """Max |least-squares cubic spline with these interior knots - file| [um]."""
    y, z = pts[:, 0], pts[:, 1]
    interior = interior[(interior > y[0] + 1e-9) & (interior < y[-1] - 1e-9)]
    t = np.r_[[y[0]] * 4, interior, [y[-1]] * 4]
    return float(np.abs(make_lsq_spline(y, z, t, k=3)(y) - z).max() * 1e3)


def load(profile_dir: Path, name: str) -> np.ndarray:
    return np.loadtxt(profile_dir / f"{name}.dat")


def part_lattice(profile_dir):
    print("\n### 1. Knot lattice of the profile files (max |LSQ cubic spline - file|, um)\n")
    lattices = {
        "1 mm (integers)": np.arange(-80.0, 80.0, 1.0),
        "1 mm (half-integers)": np.arange(-80.5, 80.0, 1.0),
        "0.5 mm": np.arange(-80.0, 80.0, 0.5),
        "2 mm": np.arange(-80.0, 80.0, 2.0),
    }
    print("| file | " + " | ".join(lattices) + " |")
    print("|---|" + "---|" * len(lattices))
    for name in ("RUIC519A", "RUIC519B", "RUIC519H", "RUIC519I", "SUIC519A"):
        pts = load(profile_dir, name)
        print(f"| {name} | " + " | ".join(f"{lattice_residual(pts, k):.4f}" for k in lattices.values()) + " |")


def treatments(profile_dir):
    files = {w: load(profile_dir, f"RUIC519{w}") for w in REFERENCE_INTERVALS}
    rail_file = load(profile_dir, "SUIC519A")
    tables = {w: table_1mm(p) for w, p in files.items()}
    rail_table = table_1mm(rail_file)

    def both(src, rail_src, kind, lam=None):
        return {w: Curve(p, kind, lam) for w, p in src.items()}, Curve(rail_src, kind, lam)

    rows = [
        ("cubic spline through the file points (0.135 / 0.0715 mm; taichi_wr's treatment)", *both(files, rail_file, "cubic"), "dense"),
        ("linear between the file points", *both(files, rail_file, "linear"), "vertices"),
        ("cubic spline through the 1 mm tables", *both(tables, rail_table, "cubic"), "dense"),
        ("linear between the 1 mm table points", *both(tables, rail_table, "linear"), "vertices"),
        ("PCHIP through the 1 mm tables", *both(tables, rail_table, "pchip"), "dense"),
        ("Akima through the 1 mm tables", *both(tables, rail_table, "akima"), "dense"),
        ("wheel at its 1 mm table points only, rail cubic", {w: Curve(p, "linear") for w, p in tables.items()},
         Curve(rail_table, "cubic"), "wheel_points"),
        ("rail at its 1 mm table points only, wheel cubic", {w: Curve(p, "cubic") for w, p in tables.items()},
         Curve(rail_table, "cubic"), "rail_points"),
    ]
    for lam in (0.01, 0.1, 1.0):
        rows.append((f"smoothing spline of the 1 mm tables, lam = {lam:g} mm^3", *both(tables, rail_table, "smooth", lam), "dense"))
    cubic_wheels = {w: Curve(p, "cubic") for w, p in files.items()}
    for angle in (-1e-4, 1e-4):
        c, s = np.cos(angle), np.sin(angle)
        rotated = np.c_[rail_file[:, 0] * c - rail_file[:, 1] * s, rail_file[:, 0] * s + rail_file[:, 1] * c]
        rows.append((f"rail turned a further {angle:+g} rad (+: more inclination toward the track centre)", cubic_wheels, Curve(rotated, "cubic"), "dense"))
    for offset in (0.005, 0.08):
        moved = rail_file.copy()
        moved[:, 0] += offset
        rows.append((f"rails {offset:g} mm further out (gauge +{2 * offset:g} mm, or flange-back -{2 * offset:g} mm)",
                     cubic_wheels, Curve(moved, "cubic"), "dense"))
    return rows, tables, rail_table


def jumps(wheels, rail, mode, dense):
    return {w: jump_location(wheels[w], rail, a - 0.2, b + 0.2, mode, dense) for w, (a, b) in REFERENCE_INTERVALS.items()}


def inside(j):
    return all(a < j[w] <= b for w, (a, b) in REFERENCE_INTERVALS.items())


def part_treatments(profile_dir, dense):
    print("\n### 2. Jump location (EN y, mm) under each profile treatment\n")
    print("| treatment | E3 (H) | E2 (B) | E4 (I) | B - H | all in the reference intervals |")
    print("|---|---|---|---|---|---|")
    print("| reference (dr_ce_E*) | (2.5, 2.6] | (2.9, 3.0] | (1.7, 1.8] | < 0.5 | |")
    rows, _, _ = treatments(profile_dir)
    for label, wheels, rail, mode in rows:
        j = jumps(wheels, rail, mode, dense)
        print(f"| {label} | {j['H']:.5f} | {j['B']:.5f} | {j['I']:.5f} | {j['B'] - j['H']:.5f} | "
              f"{'yes' if inside(j) else 'no'} |", flush=True)


def part_rounding(profile_dir, dense, draws):
    print(f"\n### 3. Rail table rounded to 1 um: uniform +-0.5 um on its 73 values, {draws} draws\n")
    _, tables, rail_table = treatments(profile_dir)
    wheels = {w: Curve(p, "cubic") for w, p in tables.items()}
    rng = np.random.default_rng(20261217)
    out = []
    for _ in range(draws):
        perturbed = rail_table.copy()
        perturbed[:, 1] += rng.uniform(-5e-4, 5e-4, len(perturbed))
        j = jumps(wheels, Curve(perturbed, "cubic"), "dense", dense)
        out.append((j["H"], j["B"], j["I"], inside(j)))
    h, b, i, ok = (np.array(c) for c in zip(*out))
    print("| quantity | E3 (H) | E2 (B) | E4 (I) | B - H |")
    print("|---|---|---|---|---|")
    print(f"| mean (mm) | {h.mean():.5f} | {b.mean():.5f} | {i.mean():.5f} | {np.mean(b - h):.5f} |")
    print(f"| sd (um) | {h.std() * 1e3:.2f} | {b.std() * 1e3:.2f} | {i.std() * 1e3:.2f} | {np.std(b - h) * 1e3:.2f} |")
    print(f"| fraction inside its reference interval | {np.mean((h > 2.5) & (h <= 2.6)):.3f} | "
          f"{np.mean((b > 2.9) & (b <= 3.0)):.3f} | {np.mean((i > 1.7) & (i <= 1.8)):.3f} | all three: {ok.mean():.3f} |")


def part_conicity(reference_dir):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from taichi_wr.conicity import equivalent_conicity
    from taichi_wr.en15302 import read_en15302_reference

    ref = read_en15302_reference("E3", reference_dir)
    y_ref, dr_ref = ref.y_en_mm, ref.delta_r_en_mm
    root = y_ref >= 2.6
    slope = (dr_ref[root][1] - dr_ref[root][0]) / 0.1

    def delta_r(y, y_jump):
        """E3's reference branches, the tread one (0.05 y) up to y_jump, the flange-root one after."""
        a = np.abs(y)
        branch = np.where(a < 2.6, dr_ref[root][0] - slope * (2.6 - a), np.interp(a, y_ref[root], dr_ref[root]))
        return np.sign(y) * np.where(a < y_jump, 0.05 * a, branch)

    amps = np.array([2.5, 2.6])
    k = [int(np.flatnonzero(np.isclose(ref.amplitude_mm, a))[0]) for a in amps]
    lower, upper = ref.lower[k], ref.upper[k]
    print("\n### 4. E3 tan gamma_e at 2.5 / 2.6 mm: jump at y_j, Delta-r sampled every dy and linearly interpolated\n")
    print(f"Reference {ref.tan_gamma_e[k][0]:.3f} / {ref.tan_gamma_e[k][1]:.3f}, band [{lower[0]:.3f}, {upper[0]:.3f}] / "
          f"[{lower[1]:.3f}, {upper[1]:.3f}]; X = outside.\n")
    steps = (0.001, 0.01, 0.05, 0.1)
    print("| y_j (mm) | " + " | ".join(f"dy = {s:g} mm" for s in steps) + " |")
    print("|---|" + "---|" * len(steps))
    for y_jump in (2.48, 2.4958, 2.499, 2.501, 2.53, 2.55, 2.58, 2.599):
        cells = []
        for step in steps:
            n = int(round(6.8 / step))
            y = np.arange(-n, n + 1) * step
            tg = equivalent_conicity(y * 1e-3, delta_r(y, y_jump) * 1e-3, amps * 1e-3, e_m=0.75, r0_m=0.46, strict=False).tan_gamma_e
            cells.append(" / ".join(f"{v:.3f}{'' if lo <= v <= hi else ' X'}" for v, lo, hi in zip(tg, lower, upper)))
        print(f"| {y_jump:g} | " + " | ".join(cells) + " |")


def part_library(profile_dir):
    """The jump in taichi_wr's own geometry (Taichi contact search) under its discretisation options."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from taichi_wr import _runtime
    from taichi_wr.en15302 import case_model, contact_jump
    from taichi_wr.errors import TaichiWRError

    _runtime.init("cpu")
    print("\n### 5. taichi_wr's contact search (zero roll): jump location (EN y, mm) against its options\n")
    print("| wheel points n | spacing | wheel / rail smoothing | E3 (H) | E2 (B) | E4 (I) |")
    print("|---|---|---|---|---|---|")
    settings = [(n, "arc", 0.0) for n in (500, 1200, 2000, 5000)] + [(2000, "lateral", 0.0)]
    settings += [(2000, "arc", lam) for lam in (1e-5, 1e-4, 1e-3)]
    for n, spacing, lam in settings:
        cells = []
        for case, (a, b) in (("E3", REFERENCE_INTERVALS["H"]), ("E2", REFERENCE_INTERVALS["B"]), ("E4", REFERENCE_INTERVALS["I"])):
            try:
                model = case_model(case, profile_dir, n_points=n, spacing=spacing, wheel_smoothing=lam, rail_smoothing=lam)
            except TaichiWRError as exc:  # the spline leaves the points by > 0.1 mm (the flange back)
                cells.append(f"rejected: {str(exc).split(';')[0].split(': ', 1)[-1]}")
                continue
            # project y = -EN y; the right wheel (side 1) meets its flange root at EN y > 0.
            cells.append(f"{-contact_jump(model, -(a - 0.2) * 1e-3, -(b + 0.2) * 1e-3, side=1) * 1e3:.5f}")
        print(f"| {n} | {spacing} | {lam:g} | " + " | ".join(cells) + " |", flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--refdata", required=True, help="folder with uic519_en15302_profiles/ and en15302_annexE_benchmark/")
    parser.add_argument("--draws", type=int, default=200, help="Monte Carlo draws of part 3 (default 200)")
    parser.add_argument("--parts", default="1,2,3,4,5", help="comma-separated parts to run (default 1,2,3,4,5)")
    parser.add_argument("--dense-step", type=float, default=0.001, help="wheel evaluation step of the 'dense' mode [mm]")
    args = parser.parse_args(argv)
    root = Path(args.refdata)
    profile_dir = root / "uic519_en15302_profiles"
    reference_dir = root / "en15302_annexE_benchmark"
    if not (profile_dir / "SUIC519A.dat").is_file():
        profile_dir, reference_dir = root, root / "en15302"
    if not (profile_dir / "SUIC519A.dat").is_file():
        print(f"en15302_jump_study: error: no SUIC519A.dat under {root}", file=sys.stderr)
        return 2
    dense = np.arange(WHEEL_RANGE_MM[0], WHEEL_RANGE_MM[1], args.dense_step)
    parts = {p.strip() for p in args.parts.split(",")}
    if "1" in parts:
        part_lattice(profile_dir)
    if "2" in parts:
        part_treatments(profile_dir, dense)
    if "3" in parts:
        part_rounding(profile_dir, dense, args.draws)
    if "4" in parts:
        part_conicity(reference_dir)
    if "5" in parts:
        part_library(profile_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())

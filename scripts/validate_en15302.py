#!/usr/bin/env python
"""EN 15302 Annex E benchmark: equivalent conicity of cases E1-E9 from our contact geometry.

Usage:
    python scripts/validate_en15302.py --refdata tests/data [--out en15302_results.csv]
        [--free-roll] [--cases E1,E3] [--arch cpu|cuda] [--y-step 0.05]

``--refdata`` holds ``uic519_en15302_profiles/`` and ``en15302_annexE_benchmark/`` (the project's
``tests/data`` also works). Writes ``en15302_results.csv`` with the columns
``case,amplitude_mm,conicity,reference,lower,upper`` and prints PASS/FAIL per case (a case passes
when every amplitude lies inside the Annex F band of the reference table). Exit status 1 if any
case fails, 2 on bad input.

``--y-step`` is the Delta-r sampling step in mm (default 0.05; EN 15302 asks for at most 0.1). It
only matters next to a contact jump: at 0.01 mm E3 fails at 2.6 mm alone instead of at 2.5 and
2.6 mm (docs/validation.md, section 5).
"""

from __future__ import annotations

import argparse
import csv
import sys

import numpy as np

from taichi_wr import _runtime
from taichi_wr.en15302 import CASES, find_data_dirs, run_case
from taichi_wr.errors import TaichiWRError


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    parser.add_argument("--refdata", required=True, help="folder with the EN 15302 profiles and benchmark")
    parser.add_argument("--out", default="en15302_results.csv", help="results CSV (default en15302_results.csv)")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated cases (default E1..E9)")
    parser.add_argument("--free-roll", action="store_true", help="let the roll follow eq 6 instead of holding it at 0")
    parser.add_argument("--arch", choices=("cpu", "cuda"), default="cpu")
    parser.add_argument("--y-step", type=float, default=0.05,
                        help="Delta-r sampling step [mm] (default 0.05; EN 15302: at most 0.1)")
    args = parser.parse_args(argv)
    if not (0.0005 <= args.y_step <= 0.1):
        print(f"validate_en15302: error: --y-step {args.y_step}: expected 0.0005..0.1 mm", file=sys.stderr)
        return 2
    try:
        _runtime.init(args.arch)
        profile_dir, reference_dir = find_data_dirs(args.refdata)
        results = [run_case(c.strip(), profile_dir, reference_dir, zero_roll=not args.free_roll, y_step=args.y_step * 1e-3)
                   for c in args.cases.split(",") if c.strip()]
    except TaichiWRError as exc:
        print(f"validate_en15302: error: {exc}", file=sys.stderr)
        return 2
    with open(args.out, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["case", "amplitude_mm", "conicity", "reference", "lower", "upper"])
        for r in results:
            for row in zip(r.amplitude_mm, r.conicity, r.reference, r.lower, r.upper):
                writer.writerow([r.case, f"{row[0]:.1f}", f"{row[1]:.5f}", f"{row[2]:.3f}", f"{row[3]:.3f}", f"{row[4]:.3f}"])
    print(f"{'case':4}  {'result':6}  {'amplitudes':>10}  {'outside':>7}  {'max |dev|':>9}  at 3 mm (ours/ref)")
    for r in results:
        outside = ~((r.conicity >= r.lower) & (r.conicity <= r.upper))
        i3 = np.flatnonzero(np.isclose(r.amplitude_mm, 3.0))
        at3 = f"{r.conicity[i3[0]]:.3f}/{r.reference[i3[0]]:.3f}" if i3.size else "-"
        note = "" if not outside.any() else "  outside at " + ", ".join(f"{a:.1f}" for a in r.amplitude_mm[outside]) + " mm"
        print(f"{r.case:4}  {'PASS' if r.passed else 'FAIL':6}  {len(r.amplitude_mm):10d}  {int(outside.sum()):7d}  "
              f"{r.max_deviation:9.4f}  {at3}{note}")
    print(f"results: {args.out}")
    return 0 if all(r.passed for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())

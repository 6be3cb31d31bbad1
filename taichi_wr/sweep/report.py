"""What a finished sweep shows: the summary table the CLI prints and a heat map of one metric over
two swept parameters (matplotlib, Agg)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from taichi_wr.errors import ConfigError

__all__ = ["DEFAULT_METRIC", "plot_heatmap", "print_summary"]

#: The metric the CLI's heat map shows unless told otherwise.
DEFAULT_METRIC = {"dynamics": "max_Y_over_Q", "geometry": "two_point_share"}
_SHOWN = {
    "dynamics": ["max_normal_force_N", "max_Y_over_Q", "max_SumY_N", "max_dQ_over_Q", "two_point_share", "derailed",
                 "max_Tgamma_N"],
    "geometry": ["converged", "two_point_share", "max_abs_delta_r_mm", "equivalent_conicity_3mm"],
}


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        return f"{v:.4g}"
    return str(v)


def print_summary(summary: dict, out, max_rows: int = 40) -> None:
    """Header line, one line per case (up to max_rows), failures, files."""
    table = summary["table"]
    print(f"{summary['name']}: {summary['cases']} cases ({summary['kind']}), {summary['done_before']} already done, "
          f"{summary['ran']} run in {summary['chunks_run']} chunks of <= {summary['chunk_size']} in "
          f"{summary['wall_time_s']:.1f} s"
          + (f" ({summary['cases_per_s']:.2f} cases/s)" if summary.get("cases_per_s") else "")
          + f"; {summary['failed']} failed", file=out)
    columns = ["case_index", *summary["params"], "status", *_SHOWN[summary["kind"]]]
    rows = table.select([c for c in columns if c in table.column_names]).to_pylist()
    if rows:
        names = [c for c in columns if c in table.column_names]
        cells = [[_fmt(r[c]) for c in names] for r in rows[:max_rows]]
        widths = [max(len(n), *(len(row[i]) for row in cells)) for i, n in enumerate(names)]
        print("  ".join(n.rjust(w) for n, w in zip(names, widths)), file=out)
        for row in cells:
            print("  ".join(v.rjust(w) for v, w in zip(row, widths)), file=out)
        if len(rows) > max_rows:
            print(f"... {len(rows) - max_rows} more rows in {summary['files']['results']}", file=out)
    for r in table.select(["case_index", "status", "error"]).to_pylist():
        if r["status"] == "failed":
            print(f"case {r['case_index']} failed: {r['error']}", file=out)
    lost = summary.get("lost") or []
    for c in lost:
        print(f"case {c['case_index']} did not finish ({c['error']}): not recorded", file=out)
    if lost:
        print(f"{len(lost)} of {summary['cases']} cases did not finish (their worker process died): re-run the same "
              "command to retry them; the others are complete", file=out)
    for key, value in summary["files"].items():
        print(f"{key}: {value}", file=out)


def plot_heatmap(table, metric: str, x: str, y: str, path, *, title: str = "") -> Path:
    """A heat map of ``metric`` over the swept parameters ``x`` (columns) and ``y`` (rows).

    table: a pyarrow Table (:func:`taichi_wr.sweep.read_results`) or a folder of sweep results.
    Cases sharing an (x, y) pair (other parameters varied too) show their maximum; failed cases
    and missing pairs are blank. Returns the path written (PNG/PDF/SVG by its suffix).
    """
    if isinstance(table, (str, Path)):
        from taichi_wr.sweep.runner import read_results  # noqa: PLC0415

        table = read_results(table)
    for name in (metric, x, y):
        if name not in table.column_names:
            raise ConfigError(f"heat map: no column {name!r} in the results; columns: {', '.join(table.column_names)}")
    rows = table.select([x, y, metric, "status"]).to_pylist()
    xs = sorted({r[x] for r in rows if r[x] is not None})
    ys = sorted({r[y] for r in rows if r[y] is not None})
    grid = np.full((len(ys), len(xs)), np.nan)
    for r in rows:
        v = r[metric]
        if r["status"] == "failed" or v is None or r[x] is None or r[y] is None:
            continue
        v = float(v)
        i, j = ys.index(r[y]), xs.index(r[x])
        grid[i, j] = v if np.isnan(grid[i, j]) else max(grid[i, j], v)
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, ax = plt.subplots(figsize=(1.2 + 0.9 * max(len(xs), 3), 1.0 + 0.6 * max(len(ys), 3)))
    im = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [_fmt(v) for v in xs])
    ax.set_yticks(range(len(ys)), [_fmt(v) for v in ys])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    finite = grid[np.isfinite(grid)]
    mid = float(np.mean([finite.min(), finite.max()])) if finite.size else 0.0
    for i in range(len(ys)):
        for j in range(len(xs)):
            if np.isfinite(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.3g}", ha="center", va="center", fontsize=8,
                        color="white" if grid[i, j] < mid else "black")
    fig.colorbar(im, ax=ax, label=metric)
    ax.set_title(title or metric, fontsize=10)
    fig.tight_layout()
    from taichi_wr._writing import atomic_output  # noqa: PLC0415

    path = Path(path)
    try:
        with atomic_output(path) as tmp:  # the format from the suffix, which the temporary name keeps
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    return path

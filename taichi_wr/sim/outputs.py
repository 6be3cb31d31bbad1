"""Outputs of a dynamics run: the time-series table, summary metrics, Parquet and PNG files.

Time-series columns (a contract read by taichi_wr.assess and other tools; one row per logged step):

* ``time_s``, ``distance_m`` (route station of the carbody centre);
* per wheelset a = 1..4 (1 leading): ``ws{a}_y_mm`` lateral displacement (+ left), ``ws{a}_yaw_mrad``,
  ``ws{a}_roll_mrad``, ``ws{a}_SumY_N`` (track-shift force: the lateral force of the wheelset on
  the track, track y, + left);
* per wheel (side = ``left`` / ``right``): ``ws{a}_{side}_Y_N`` (lateral force of the wheel on the
  rail, + toward that rail's field side: a flanging wheel has Y > 0), ``ws{a}_{side}_Q_N`` (vertical
  wheel load on the rail), ``ws{a}_{side}_Y_over_Q``, ``ws{a}_{side}_dQ_over_Q`` (wheel unloading
  (Q0 - Q) / Q0 against the static wheel load Q0), ``ws{a}_{side}_n_contacts``;
* per contact slot c = 1..4 of each wheel (lateral order along the wheel profile; 0 where empty):
  ``ws{a}_{side}_c{c}_normal_force_N``, ``ws{a}_{side}_c{c}_wheel_y_mm`` (position on the wheel
  profile in the wheel file's own lateral coordinate), ``ws{a}_{side}_c{c}_rail_y_mm`` (on the rail
  file's), ``ws{a}_{side}_c{c}_contact_angle_rad``;
* carbody and bogies: ``carbody_y_mm``, ``carbody_roll_mrad``, ``carbody_yaw_mrad``, ``bogie{j}_y_mm``,
  ``bogie{j}_yaw_mrad`` (j = 1 front, 2 rear).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from taichi_wr.sim import layout as L
from taichi_wr.types import MAX_CONTACTS

SIDES = L.SIDE_LABELS
SIGN = (1.0, -1.0)


def timeseries_columns(log: np.ndarray, model, static_wheel_load: np.ndarray) -> dict[str, np.ndarray]:
    """The time-series table of one world's log (rows, LOG_NCOL) as {column: (rows,) array}.

    model: the contact model (positions on the profiles in the files' own coordinates);
    static_wheel_load: (4,) static load of one wheel of each wheelset [N] (for dQ/Q).
    """
    keep = np.isfinite(log[:, L.LOG_TIME])
    log = log[keep]
    cols: dict[str, np.ndarray] = {"time_s": log[:, L.LOG_TIME], "distance_m": log[:, L.LOG_DISTANCE]}
    for j, name in enumerate(L.BODY_LABELS):
        cols[f"{name}_y_mm"] = log[:, L.body_column(j, 1)] * 1e3
        if j == 0:
            cols[f"{name}_roll_mrad"] = log[:, L.body_column(j, 3)] * 1e3
        cols[f"{name}_yaw_mrad"] = log[:, L.body_column(j, 5)] * 1e3
    for a in range(4):
        ws = f"ws{a + 1}"
        cols[f"{ws}_y_mm"] = log[:, L.wheelset_column(a, 1)] * 1e3
        cols[f"{ws}_yaw_mrad"] = log[:, L.wheelset_column(a, 4)] * 1e3
        cols[f"{ws}_roll_mrad"] = log[:, L.wheelset_column(a, 3)] * 1e3
        fy = [log[:, L.wheel_column(a, k, L.LOGW_Y)] for k in range(2)]
        cols[f"{ws}_SumY_N"] = -(fy[0] + fy[1])
        for k, side in enumerate(SIDES):
            pre = f"{ws}_{side}"
            y_force = -SIGN[k] * fy[k]
            q_force = log[:, L.wheel_column(a, k, L.LOGW_Q)]
            cols[f"{pre}_Y_N"] = y_force
            cols[f"{pre}_Q_N"] = q_force
            with np.errstate(divide="ignore", invalid="ignore"):
                cols[f"{pre}_Y_over_Q"] = np.where(q_force > 1.0, y_force / np.maximum(q_force, 1.0), 0.0)
            q0 = float(static_wheel_load[a])
            cols[f"{pre}_dQ_over_Q"] = (q0 - q_force) / q0
            count = log[:, L.wheel_column(a, k, L.LOGW_NCONT)]
            cols[f"{pre}_n_contacts"] = count.astype(np.int64)
            for c in range(MAX_CONTACTS):
                on = c < count
                u = log[:, L.contact_column(a, k, c, L.LOGC_WHEEL_U)]
                q = log[:, L.contact_column(a, k, c, L.LOGC_RAIL_Q)]
                z = log[:, L.contact_column(a, k, c, L.LOGC_RAIL_Z)]
                wheel_mm = np.where(on, model.wheel_lateral_mm(k, u), 0.0)
                rail_mm = np.where(on, model.rail_lateral_mm(k, q, z), 0.0)
                cp = f"{pre}_c{c + 1}"
                cols[f"{cp}_normal_force_N"] = np.where(on, log[:, L.contact_column(a, k, c, L.LOGC_NORMAL_FORCE)], 0.0)
                cols[f"{cp}_wheel_y_mm"] = wheel_mm
                cols[f"{cp}_rail_y_mm"] = rail_mm
                cols[f"{cp}_contact_angle_rad"] = np.where(on, log[:, L.contact_column(a, k, c, L.LOGC_ANGLE)], 0.0)
    return cols


def summary_metrics(cols: dict[str, np.ndarray]) -> dict:
    """Per wheel maxima and shares of one run's time series (the summary.json "wheels" block)."""
    wheels = {}
    for a in range(4):
        for side in SIDES:
            pre = f"ws{a + 1}_{side}"
            normal = np.stack([cols[f"{pre}_c{c + 1}_normal_force_N"] for c in range(MAX_CONTACTS)])
            count = cols[f"{pre}_n_contacts"]
            wheels[pre] = {
                "max_normal_force_N": float(normal.max()) if normal.size else 0.0,
                "max_wheel_load_Q_N": float(cols[f"{pre}_Q_N"].max()) if count.size else 0.0,
                "max_lateral_force_N": float(np.abs(cols[f"{pre}_Y_N"]).max()) if count.size else 0.0,
                "max_Y_over_Q": float(cols[f"{pre}_Y_over_Q"].max()) if count.size else 0.0,
                "max_dQ_over_Q": float(cols[f"{pre}_dQ_over_Q"].max()) if count.size else 0.0,
                "two_point_fraction": float(np.mean(count >= 2)) if count.size else 0.0,
                "no_contact_fraction": float(np.mean(count == 0)) if count.size else 0.0,
            }
    axles = {f"ws{a + 1}": {"max_abs_SumY_N": float(np.abs(cols[f"ws{a + 1}_SumY_N"]).max())
                            if cols[f"ws{a + 1}_SumY_N"].size else 0.0} for a in range(4)}
    return {"wheels": wheels, "axles": axles}


def write_parquet(cols: dict[str, np.ndarray], path: Path, metadata: dict | None = None) -> Path:
    """Write the columns as one Parquet file at ``path`` (not atomic: see :func:`write_parquet_atomic`)."""
    import pyarrow as pa  # noqa: PLC0415 - only the dynamics job needs it
    import pyarrow.parquet as pq  # noqa: PLC0415

    table = pa.table({k: np.ascontiguousarray(v) for k, v in cols.items()})
    if metadata:
        table = table.replace_schema_metadata({k: json.dumps(v) for k, v in metadata.items()})
    pq.write_table(table, str(path), compression="zstd")
    return Path(path)


def write_parquet_atomic(cols: dict[str, np.ndarray], path: Path, metadata: dict | None = None) -> Path:
    """Write the columns as one Parquet file, atomically (temporary file in the same folder, fsync,
    rename; taichi_wr._writing); an OutputError naming ``path`` where the disk is full."""
    from taichi_wr._writing import atomic_output  # noqa: PLC0415

    path = Path(path)
    with atomic_output(path) as tmp:
        write_parquet(cols, tmp, metadata)
    return path


def plot_run(runs: dict[str, dict[str, np.ndarray]], path: Path, *, what: str, wheelset: int = 1, title: str = "") -> Path:
    """The paper's Figs 16-21 layout: per method (columns) and wheel (rows, left then right) of one
    wheelset, each contact slot's normal force (``what="normal_force"``) or position on the wheel
    profile (``what="position"``) against the distance along the route."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    methods = list(runs)
    fig, axes = plt.subplots(2, len(methods), figsize=(6.5 * len(methods), 6.5), sharex=True, squeeze=False)
    colours = ("tab:blue", "tab:orange", "tab:green", "tab:red")
    for j, method in enumerate(methods):
        cols = runs[method]
        x = cols["distance_m"]
        for k, side in enumerate(SIDES):
            ax = axes[k, j]
            pre = f"ws{wheelset}_{side}"
            for c in range(MAX_CONTACTS):
                force = cols[f"{pre}_c{c + 1}_normal_force_N"]
                on = force > 0
                if not on.any():
                    continue
                if what == "normal_force":
                    val = np.where(on, force * 1e-3, np.nan)
                    ax.plot(x, val, lw=0.8, color=colours[c], label=f"contact {c + 1}")
                else:
                    val = np.where(on, cols[f"{pre}_c{c + 1}_wheel_y_mm"], np.nan)
                    ax.plot(x, val, ".", ms=1.2, color=colours[c], label=f"contact {c + 1}")
            ax.set_title(f"{method}: wheelset {wheelset}, {side} wheel", fontsize=9)
            ax.set_ylabel("normal force [kN]" if what == "normal_force" else "position on the wheel [mm]")
            ax.grid(alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7, loc="upper left")
        axes[-1, j].set_xlabel("distance along the route [m]")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_motion(runs: dict[str, dict[str, np.ndarray]], path: Path, *, title: str = "") -> Path:
    """Lateral displacement of every wheelset and Y/Q of the leading wheelset along the route."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    styles = ("-", "--")
    for m, (method, cols) in enumerate(runs.items()):
        x = cols["distance_m"]
        for a in range(4):
            axes[0].plot(x, cols[f"ws{a + 1}_y_mm"], styles[m % 2], lw=0.8, label=f"{method} ws{a + 1}")
        for side in SIDES:
            axes[1].plot(x, cols[f"ws1_{side}_Y_over_Q"], styles[m % 2], lw=0.8, label=f"{method} ws1 {side}")
    axes[0].set_ylabel("wheelset lateral displacement [mm] (+ left)")
    axes[1].set_ylabel("Y/Q of wheelset 1")
    axes[1].set_xlabel("distance along the route [m]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)

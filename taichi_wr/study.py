"""Jobs behind the command line: a static geometry study and a conicity study, from a Scene.

Each job builds the contact model once (the scene -> model translation is :mod:`taichi_wr.io`),
solves all poses (in chunks, with a progress bar for long grids), writes its CSV/PNG/summary files
and returns a summary dict that the CLI prints.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from taichi_wr._numbers import flush_subnormal, parse_decimal
from taichi_wr.errors import ConfigError, TaichiWRError
from taichi_wr.geometry import ContactOptions, StaticContactResult, solve_static
from taichi_wr.io import build_model, contact_options, make_model
from taichi_wr.scene import Scene

#: Poses per kernel launch when a progress bar is shown. 4096 (was 512): fewer launches and result
#: copies per pose, and the bar still moves every second or so.
CHUNK = 4096


def _strict_float(text) -> float:
    """float() of an ASCII decimal only (no "1_0", no non-ASCII digits: taichi_wr._numbers); ValueError else."""
    value = parse_decimal(text.strip()) if isinstance(text, str) else None
    if value is None:
        raise ValueError(text)
    return value


def parse_range(text, what: str) -> np.ndarray:
    """ "START:STOP:STEP" (STOP included), a number, a comma list or a list -> float array."""
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        return np.array([flush_subnormal(float(text))])
    if isinstance(text, (list, tuple)):
        values = np.array([flush_subnormal(float(v)) for v in text])
    else:
        s = str(text).strip()
        try:
            if ":" in s:
                parts = [_strict_float(p) for p in s.split(":")]
            else:
                values = np.array([_strict_float(p) for p in s.replace(";", ",").split(",") if p.strip()])
        except ValueError:
            raise ConfigError(f"{what}: {text!r}: expected START:STOP:STEP or a comma-separated list of numbers") from None
        if ":" in s:
            if len(parts) != 3 or not all(math.isfinite(v) for v in parts):
                raise ConfigError(f"{what}: {text!r}: expected START:STOP:STEP (three finite numbers)")
            start, stop, step = parts
            if not (step > 0 and stop >= start):
                raise ConfigError(f"{what}: {text!r}: expected START:STOP:STEP with STEP > 0 and STOP >= START")
            ratio = (stop - start) / step
            if not math.isfinite(ratio) or ratio > 1_000_000:
                raise ConfigError(f"{what}: {text!r} gives more than 1000000 values")
            count = int(math.floor(ratio + 1e-9)) + 1
            if count > 1_000_000:
                raise ConfigError(f"{what}: {text!r} gives {count} values; at most 1000000")
            values = start + step * np.arange(count)
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise ConfigError(f"{what}: {text!r}: expected finite numbers")
    return values


def read_poses_csv(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a poses file with columns ``y_mm,yaw_mrad`` (header required). Returns mm, mrad."""
    path = Path(path)
    ys, yaws = [], []
    try:
        if not path.is_file():
            raise ConfigError(f"{path}: poses file not found")
        text = path.read_text(encoding="utf-8-sig")
    except ConfigError:
        raise
    except (OSError, ValueError) as exc:  # a name too long for the file system
        if isinstance(exc, UnicodeDecodeError):
            raise ConfigError(f"{path}: not a UTF-8 text file (expected CSV with columns y_mm,yaw_mrad)") from None
        raise ConfigError(f"{path}: cannot read the poses file ({getattr(exc, 'strerror', None) or exc})") from None
    import io  # noqa: PLC0415

    with io.StringIO(text, newline="") as fh:
        reader = csv.DictReader(fh)
        missing = {"y_mm", "yaw_mrad"} - set(reader.fieldnames or ())
        if missing:
            raise ConfigError(f"{path}:1: poses file needs the columns y_mm,yaw_mrad (missing {', '.join(sorted(missing))})")
        for line, row in enumerate(reader, start=2):
            try:
                y, yaw = _strict_float(row["y_mm"]), _strict_float(row["yaw_mrad"])
            except (TypeError, ValueError):
                raise ConfigError(f"{path}:{line}: expected numbers in y_mm,yaw_mrad, got {row['y_mm']!r},{row['yaw_mrad']!r}") from None
            if not (math.isfinite(y) and math.isfinite(yaw)):
                raise ConfigError(f"{path}:{line}: y_mm and yaw_mrad must be finite")
            ys.append(y)
            yaws.append(yaw)
    if not ys:
        raise ConfigError(f"{path}: the poses file has no rows")
    return np.array(ys), np.array(yaws)


def pose_grid(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Poses in SI: (y [m], yaw [rad]) - the grid y x yaw, yaw-major, or the poses file."""
    if scene.poses.file:
        y_mm, yaw_mrad = read_poses_csv(scene.resolve(scene.poses.file))
    else:
        y1 = parse_range(scene.poses.y_mm, "[poses] y_mm")
        yaw1 = parse_range(scene.poses.yaw_mrad, "[poses] yaw_mrad")
        yaw_mrad, y_mm = (a.ravel() for a in np.meshgrid(yaw1, y1, indexing="ij"))
    if np.any(np.abs(y_mm) > 100):
        raise ConfigError("[poses] y_mm: lateral displacements must lie within +-100 mm")
    if np.any(np.abs(yaw_mrad) > 200):
        raise ConfigError("[poses] yaw_mrad: yaw angles must lie within +-200 mrad")
    return y_mm * 1e-3, yaw_mrad * 1e-3


def start_taichi(scene: Scene) -> None:
    """Start Taichi on the scene's arch, after all input has been checked (no start-up for bad input)."""
    from taichi_wr import _runtime  # noqa: PLC0415

    _runtime.init(scene.job.arch)


def solve_chunked(model, y, yaw, options, *, progress: bool = True, return_distance=False) -> StaticContactResult:
    """:func:`solve_static` over chunks of CHUNK poses with a tqdm progress bar (stderr)."""
    if len(y) <= CHUNK:
        return solve_static(model, y, yaw, options, return_distance=return_distance)
    from tqdm import tqdm  # noqa: PLC0415 - only needed for long runs

    parts = []
    with tqdm(total=len(y), unit="pose", desc="contact geometry", disable=not progress or None, leave=False) as bar:
        for start in range(0, len(y), CHUNK):
            sl = slice(start, start + CHUNK)
            parts.append(solve_static(model, y[sl], yaw[sl], options, return_distance=return_distance))
            bar.update(len(y[sl]))
    return concatenate_results(model, parts)


def concatenate_results(model, parts) -> StaticContactResult:
    first = parts[0]
    cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
    out = StaticContactResult(
        model=model, y=cat("y"), yaw=cat("yaw"), roll=cat("roll"), dz=cat("dz"), status=cat("status"),
        iterations=cat("iterations"), residual=cat("residual"), n_contacts=cat("n_contacts"),
        overflow=cat("overflow"), c1=cat("c1"), dmin=cat("dmin"),
        contact={k: np.concatenate([p.contact[k] for p in parts]) for k in first.contact},
        valid=cat("valid"),
        distance=cat("distance") if first.distance is not None else None,
        distance_y=cat("distance_y") if first.distance_y is not None else None,
        resolved=cat("resolved") if first.resolved is not None else None,
    )
    return out


def geometry_summary(res: StaticContactResult) -> list[dict]:
    """One row per yaw angle: poses, converged, multi-point poses per wheel, their y range, max Delta-r."""
    rows = []
    ok = res.status == 0
    for yaw in np.unique(res.yaw):
        sel = res.yaw == yaw
        multi_l = sel & (res.n_contacts[:, 0] > 1)
        multi_r = sel & (res.n_contacts[:, 1] > 1)
        multi = multi_l | multi_r
        y_multi = res.y[multi] * 1e3
        rows.append({
            "yaw_mrad": round(float(yaw) * 1e3, 6),
            "poses": int(sel.sum()),
            "converged": int((res.status[sel] == 0).sum()),
            "multi_point_left": int(multi_l.sum()),
            "multi_point_right": int(multi_r.sum()),
            "multi_point_y_mm": [round(float(y_multi.min()), 4), round(float(y_multi.max()), 4)] if multi.any() else [],
            "max_abs_delta_r_mm": round(float(np.max(np.abs(res.delta_r[sel & ok]), initial=0.0)) * 1e3, 6),
        })
    return rows


def print_table(rows: list[dict], columns: list[str], out) -> None:
    """A plain fixed-width table."""
    cells = [[str(r[c]) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    print("  ".join(c.rjust(w) for c, w in zip(columns, widths)), file=out)
    for row in cells:
        print("  ".join(v.rjust(w) for v, w in zip(row, widths)), file=out)


def _stage(staged, fn, path) -> Path:
    """Write ``path`` by ``fn(temporary path)`` into the run's staged outputs (taichi_wr._writing:
    renamed into place with the others when all are written; a full disk: OutputError, nothing written)."""
    path = Path(path)
    with staged.file(path) as tmp:
        fn(tmp)
    return path


def _safe_write(fn, path: Path):
    try:
        return fn(path)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write ({exc.strerror or exc})") from None


PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def check_plot_path(path, what: str = "plot") -> None:
    if path is not None and Path(path).suffix.lower() not in PLOT_SUFFIXES:
        raise ConfigError(f"{what} {path}: expected a file name ending in {', '.join(PLOT_SUFFIXES)}")


def run_geometry(scene: Scene, *, csv_path=None, plot_path=None, out_dir=None, progress=True, recording=None) -> dict:
    """Static contact study of a scene. Writes CSV / PNG / summary.json where asked.

    recording: a :class:`taichi_wr.viewer.run_log.RecordingOptions` to log the poses to rerun
    (lateral-shift timeline, taichi_wr.viewer.geometry_log), or None.
    """
    from taichi_wr import plotting  # noqa: PLC0415 - matplotlib only when plotting

    check_plot_path(plot_path)
    record = recording is not None and recording.enabled
    y, yaw = pose_grid(scene)  # cheap checks first: bad poses fail before any profile work
    model, _layout, options = make_model(scene)
    start_taichi(scene)
    # The recording shows each pose's distance function (Figs 10-11): a runtime flag of the same kernel.
    res = solve_chunked(model, y, yaw, options, progress=progress, return_distance=record)
    rows = geometry_summary(res)
    written = {}
    if record:
        written.update(_record_geometry(scene, res, model, recording))
    if out_dir is not None:
        out_dir = Path(out_dir)
        _safe_write(lambda p: p.mkdir(parents=True, exist_ok=True), out_dir)
        csv_path = csv_path or (out_dir / "contacts.csv" if scene.output.csv else None)
        plot_path = plot_path or (out_dir / "contact_positions.png" if scene.output.plot else None)
    from taichi_wr._writing import staged_outputs  # noqa: PLC0415

    with staged_outputs(out_dir or Path(csv_path or plot_path or ".").parent) as staged:
        summary = _write_geometry_outputs(staged, scene, res, rows, model, options, y, written, csv_path, plot_path,
                                          out_dir)
    summary["result"] = res
    return summary


def _write_geometry_outputs(staged, scene, res, rows, model, options, y, written, csv_path, plot_path, out_dir) -> dict:
    from taichi_wr import plotting  # noqa: PLC0415 - matplotlib only when plotting

    if csv_path:
        written["csv"] = str(_stage(staged, res.write_csv, csv_path))
    if plot_path:
        written["plot"] = str(_stage(staged, lambda p: plotting.plot_contact_positions(p, res, title=scene.job.name),
                                     plot_path))
        if out_dir is not None:
            dr_png = out_dir / "delta_r.png"
            written["delta_r_plot"] = str(_stage(staged, lambda p: plotting.plot_delta_r(p, res, title=scene.job.name),
                                                 dr_png))
    summary = {
        "job": "geometry",
        "name": scene.job.name,
        "poses": int(len(y)),
        "n_points": model.n_points,
        "approach_mm": options.approach * 1e3,
        "single_point": options.single_point,
        "status": res.status_summary(),
        "by_yaw": rows,
        "files": written,
    }
    if out_dir is not None:
        written["summary"] = str(out_dir / "summary.json")
        _stage(staged, lambda p: p.write_text(json.dumps(summary, indent=2) + "\n"), out_dir / "summary.json")
    return summary


def _record_geometry(scene: Scene, res, model, recording) -> dict:
    """Log the study to rerun; {"rerun": path} where a file was written."""
    import time  # noqa: PLC0415

    from taichi_wr.viewer.geometry_log import geometry_blueprint, log_geometry_study, yaw_root  # noqa: PLC0415
    from taichi_wr.viewer.run_log import RecordingFile  # noqa: PLC0415

    roots = [yaw_root(v) for v in np.unique(res.yaw)]
    rf = RecordingFile(recording, blueprint=geometry_blueprint(roots), recording_id=f"{scene.job.name}-{time.time_ns()}")
    ok = False
    try:
        log_geometry_study(rf.rec, res, model)
        ok = True
    finally:
        path = rf.finish(ok)
    return {"rerun": str(path)} if path is not None else {}


def plot_pose_distance(scene: Scene, result: StaticContactResult, pose: int, path) -> str:
    """Re-solve one pose with its distance function and plot it (paper Figs 10-11)."""
    from taichi_wr import plotting  # noqa: PLC0415

    if not (0 <= pose < result.n_poses):
        raise ConfigError(f"--distance-pose: expected a pose index in 0..{result.n_poses - 1}, got {pose}")
    model, _layout, options = make_model(scene)
    one = solve_static(model, result.y[pose : pose + 1], result.yaw[pose : pose + 1], options, return_distance=True)
    return str(_safe_write(lambda p: plotting.plot_distance_function(p, one, 0, title=scene.job.name), Path(path)))


def delta_r_function(scene: Scene, model, layout, *, progress=True):
    """Delta-r(y) [m] on the conicity grid (yaw 0), with the result it came from."""
    c = scene.conicity
    if not (0 < c.y_step_mm <= 1.0 and 1.0 <= c.y_max_mm <= 50.0):
        raise ConfigError("[conicity] y_step_mm must be in (0, 1] and y_max_mm in [1, 50]")
    n = int(round(c.y_max_mm / c.y_step_mm))
    y = np.arange(-n, n + 1) * c.y_step_mm * 1e-3
    base = contact_options(scene, layout)
    options = ContactOptions(eps_t=base.eps_t, approach=base.approach, eps_s=base.eps_s, single_point=True,
                             roll=0.0 if c.zero_roll else None)
    res = solve_chunked(model, y, np.zeros_like(y), options, progress=progress)
    return y, res


def run_conicity(scene: Scene, *, csv_path=None, plot_path=None, delta_r_csv=None, out_dir=None, progress=True) -> dict:
    """Delta-r(y) and EN 15302 equivalent conicity of a scene's profile pair."""
    check_plot_path(plot_path)
    if scene.conicity.e_mm < 0:
        raise ConfigError(f"[conicity] e_mm = {scene.conicity.e_mm!r}: expected > 0 mm (0 = the taping lines)")
    from taichi_wr.conicity import equivalent_conicity, max_amplitude_m  # noqa: PLC0415

    model, layout = build_model(scene)
    parse_range(scene.conicity.amplitudes_mm, "[conicity] amplitudes_mm")  # check before solving
    start_taichi(scene)
    y, res = delta_r_function(scene, model, layout, progress=progress)
    bad = res.status != 0
    if bad.any():
        raise TaichiWRError(f"conicity: the contact search failed at y = {res.y[bad][0] * 1e3:.3f} mm ({res.status_summary()})")
    dr = res.delta_r
    amps = parse_range(scene.conicity.amplitudes_mm, "[conicity] amplitudes_mm") * 1e-3
    if np.any(amps <= 0):
        raise ConfigError("[conicity] amplitudes_mm: amplitudes must be positive")
    a_max = max_amplitude_m(y, dr)
    kept = amps[amps <= a_max + 1e-12]
    dropped = amps.size - kept.size
    if kept.size == 0:
        raise ConfigError(f"[conicity] amplitudes_mm: none fits the Delta-r range (largest possible {a_max * 1e3:.3f} mm); increase y_max_mm")
    e = scene.conicity.e_mm * 1e-3 if scene.conicity.e_mm > 0 else layout.tape_line_y
    con = equivalent_conicity(y, dr, kept, e_m=e, r0_m=layout.r0_mean, strict=False)
    written = {}
    if out_dir is not None:
        out_dir = Path(out_dir)
        _safe_write(lambda p: p.mkdir(parents=True, exist_ok=True), out_dir)
        csv_path = csv_path or (out_dir / "conicity.csv" if scene.output.csv else None)
        delta_r_csv = delta_r_csv or (out_dir / "delta_r.csv" if scene.output.csv else None)
        plot_path = plot_path or (out_dir / "conicity.png" if scene.output.plot else None)
    from taichi_wr._writing import staged_outputs  # noqa: PLC0415

    with staged_outputs(out_dir or Path(csv_path or delta_r_csv or plot_path or ".").parent) as staged:
        summary = _write_conicity_outputs(staged, scene, con, y, dr, res, kept, dropped, a_max, e, written, csv_path,
                                          delta_r_csv, plot_path, out_dir)
    summary["result"] = con
    summary["delta_r"] = (y, dr)
    return summary


def _write_conicity_outputs(staged, scene, con, y, dr, res, kept, dropped, a_max, e, written, csv_path, delta_r_csv,
                            plot_path, out_dir) -> dict:
    from taichi_wr.conicity import plot_conicity, write_conicity_csv  # noqa: PLC0415

    if csv_path:
        written["csv"] = str(_stage(staged, lambda p: write_conicity_csv(p, con), csv_path))
    if delta_r_csv:
        def write_dr(p):
            p.parent.mkdir(parents=True, exist_ok=True)
            with p.open("w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(["y_mm", "delta_r_mm", "roll_rad"])
                for yy, d, r in zip(y, dr, res.roll):
                    w.writerow([f"{yy * 1e3:.6f}", f"{d * 1e3:.9f}", f"{r:.9e}"])
            return p
        written["delta_r_csv"] = str(_stage(staged, write_dr, delta_r_csv))
    if plot_path:
        written["plot"] = str(_stage(staged, lambda p: plot_conicity(p, y, dr, con, title=scene.job.name), plot_path))
    rows = []
    for a_mm in (1.0, 2.0, 3.0, 4.0, 5.0, 6.0):
        i = np.flatnonzero(np.isclose(con.amplitudes_m * 1e3, a_mm))
        if i.size:
            rows.append({"amplitude_mm": a_mm, "tan_gamma_e": round(float(con.tan_gamma_e[i[0]]), 4),
                         "wavelength_m": round(float(con.wavelength_m[i[0]]), 3), "status": str(con.status[i[0]])})
    summary = {"job": "conicity", "name": scene.job.name, "amplitudes": int(kept.size), "amplitudes_left_out": int(dropped),
               "max_amplitude_mm": a_max * 1e3, "e_mm": e * 1e3, "table": rows, "files": written}
    if out_dir is not None:
        written["summary"] = str(out_dir / "summary.json")
        _stage(staged, lambda p: p.write_text(json.dumps(summary, indent=2) + "\n"), out_dir / "summary.json")
    return summary

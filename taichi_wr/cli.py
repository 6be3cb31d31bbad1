"""Command line: ``taichi-wr run SCENE``, ``taichi-wr sweep SCENE --out DIR``, ``taichi-wr geometry ...``,
``taichi-wr conicity ...``, ``taichi-wr assess RUN_DIR``.

Errors in input (files, options, scene keys) print one line ``taichi-wr: error: ...`` and exit
with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from pathlib import Path

from taichi_wr import __version__
from taichi_wr.errors import ConfigError, OutputError, RunInterrupted, TaichiWRError

#: Exit statuses (docs/failure_modes.md): 0 done; 1 internal error (a bug); 2 bad input; 3 the
#: job ran but is incomplete (a world stopped on a non-finite state; sweep cases lost with their
#: worker), everything finished is saved; 4 a result file could not be written (a full disk);
#: 130 interrupted (Ctrl-C).
EXIT_INPUT, EXIT_STOPPED, EXIT_OUTPUT, EXIT_INTERRUPTED = 2, 3, 4, 130


def _add_profile_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("profiles (SIMPACK .prw/.prr, MiniProf .ban/.whl, plain y-z .txt/.csv/.dat)")
    g.add_argument("--wheel", help="wheel profile for both wheels")
    g.add_argument("--rail", help="rail profile for both rails")
    g.add_argument("--wheel-left", help="left wheel profile (overrides --wheel)")
    g.add_argument("--wheel-right", help="right wheel profile (overrides --wheel)")
    g.add_argument("--rail-left", help="left rail profile (overrides --rail)")
    g.add_argument("--rail-right", help="right rail profile (overrides --rail)")
    g.add_argument("--units", choices=("mm", "m"), help="units of plain y-z files (default mm)")
    g.add_argument("--wheel-z", choices=("up", "down"),
                   help="plain wheel files: z up = away from the rail (r = r0 - z), down = toward the rail")
    g.add_argument("--rail-z", choices=("up", "down"), help="plain rail files: direction of z")
    g.add_argument("--wheel-flange-side", choices=("negative", "positive"),
                   help="plain wheel files: side of the lateral axis the flange is on (default negative)")
    g.add_argument("--rail-gauge-side", choices=("negative", "positive"),
                   help="plain rail files: side of the lateral axis the gauge face is on (default negative)")
    g.add_argument("--wheel-bounds", metavar="YMIN:YMAX", help="keep wheel points in this lateral range [mm, file coordinate]")
    g.add_argument("--rail-bounds", metavar="YMIN:YMAX", help="keep rail points in this lateral range [mm, file coordinate]")
    g.add_argument("--trim", action="store_true",
                   help="cut folds of measured profiles (undercut gauge faces, flange backs) automatically, with a warning")
    t = p.add_argument_group("track and wheelset layout")
    t.add_argument("--gauge", type=float, help="track gauge [mm] (default 1435)")
    t.add_argument("--gauge-depth", type=float, help="gauge measuring depth below the rail top [mm] (default 14)")
    t.add_argument("--rail-cant", help="rail inclination: 1/40, 1/20, 0 or file (already canted) (default 1/40)")
    t.add_argument("--flange-back", type=float, help="flange-back distance [mm] (default 1360)")
    t.add_argument("--tape-offset", type=float, help="taping line from the flange back [mm] (default 70)")
    t.add_argument("--r0", type=float, help="nominal rolling radius [mm] (default 460)")
    c = p.add_argument_group("contact search")
    c.add_argument("--n-points", type=int, help="wheel points per wheel (default 1200)")
    c.add_argument("--wheel-load", type=float, help="static wheel load [N] for eps_d by eq 16-17 (default 70000)")
    c.add_argument("--tread", choices=("worn", "conical"), help="G-law of eq 17 (default worn, as the paper)")
    c.add_argument("--penetration", type=float, help="eps_d given directly [mm] (overrides --wheel-load)")
    c.add_argument("--single-point", action="store_true", default=None, help="report C1 only (single-point method)")
    c.add_argument("--search", choices=("windowed", "exhaustive"),
                   help="static search: windowed (default) or exhaustive (every point at every roll evaluation)")
    p.add_argument("--scene", help="start from this scene file; the options above override it")
    p.add_argument("--arch", choices=("cpu", "cuda"), help="Taichi arch (default cpu)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _add_rerun_options(p: argparse.ArgumentParser, *, decimation: bool = False, rrd: bool = False) -> None:
    """The rerun recording (docs/viewer.md)."""
    g = p.add_argument_group("rerun recording (docs/viewer.md)")
    if rrd:
        g.add_argument("--rrd", metavar="OUT.rrd", help="write a rerun recording of the study (lateral shift timeline)")
    else:
        g.add_argument("--no-rerun", action="store_true",
                       help="write no rerun recording (default: run.rrd next to the outputs)")
    g.add_argument("--spawn", action="store_true", help="open a rerun viewer and stream the recording to it")
    g.add_argument("--connect", metavar="URL", help="stream to a running rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    if decimation:
        g.add_argument("--decimation", type=int, metavar="K",
                       help="dynamics: log every K-th time step (default [viewer] decimation = 40; a multiple of log_every)")


def _bounds(text, what):
    if text is None:
        return None
    try:
        lo, hi = (float(v) for v in text.split(":"))
    except ValueError:
        raise TaichiWRError(f"{what}: expected YMIN:YMAX in mm, got {text!r}") from None
    return [lo, hi]


def _scene_data(args) -> tuple[dict, str]:
    """Scene data (as from TOML) from --scene plus the command-line options."""
    from taichi_wr.scene import load_scene, read_scene_toml  # noqa: PLC0415

    data: dict = {}
    path = ""
    if args.scene:
        load_scene(args.scene)  # validate the file first: errors name it
        data = read_scene_toml(args.scene)
        path = args.scene
    prof = data.setdefault("profiles", {})
    for key in ("wheel", "rail", "wheel_left", "wheel_right", "rail_left", "rail_right"):
        value = getattr(args, key)
        if value is not None:
            prof[key] = str(Path(value).resolve()) if path else value
    wopt = prof.setdefault("wheel_options", {})
    ropt = prof.setdefault("rail_options", {})
    from taichi_wr.io import profile_format  # noqa: PLC0415

    def plain(kind):
        """Whether any file of this kind is a plain y-z file (the options below apply to those only)."""
        files = {prof.get(f"{kind}_left") or prof.get(kind), prof.get(f"{kind}_right") or prof.get(kind)} - {None, ""}
        return not files or any(profile_format(f) == "xy" for f in files)

    def plain_option(option, kind, opts, key, value):
        if plain(kind):
            opts[key] = value
        else:  # told, not silently ignored (a scene file's reader options are checked strictly instead)
            print(f"taichi-wr: warning: {option} applies to plain y-z files only; ignored for the {kind} file(s)",
                  file=sys.stderr)

    if args.units:
        if not plain("wheel") and not plain("rail"):
            print("taichi-wr: warning: --units applies to plain y-z files only; ignored (no such file given)",
                  file=sys.stderr)
        for kind, opts in (("wheel", wopt), ("rail", ropt)):
            if plain(kind):
                opts["units"] = args.units
    if args.wheel_z:
        plain_option("--wheel-z", "wheel", wopt, "z_up", args.wheel_z == "up")
    if args.rail_z:
        plain_option("--rail-z", "rail", ropt, "z_up", args.rail_z == "up")
    if args.wheel_flange_side:
        plain_option("--wheel-flange-side", "wheel", wopt, "flange_side", args.wheel_flange_side)
    if args.rail_gauge_side:
        plain_option("--rail-gauge-side", "rail", ropt, "flange_side", args.rail_gauge_side)
    if args.wheel_bounds:
        wopt["bounds"] = _bounds(args.wheel_bounds, "--wheel-bounds")
    if args.rail_bounds:
        ropt["bounds"] = _bounds(args.rail_bounds, "--rail-bounds")
    if args.trim:
        wopt["trim"] = ropt["trim"] = True
    track = data.setdefault("track", {})
    for opt, key in (("gauge", "gauge_mm"), ("gauge_depth", "gauge_depth_mm"), ("flange_back", "flange_back_mm"),
                     ("tape_offset", "tape_offset_mm"), ("r0", "r0_mm"), ("rail_cant", "rail_cant")):
        if getattr(args, opt) is not None:
            track[key] = getattr(args, opt)
    contact = data.setdefault("contact", {})
    for opt, key in (("n_points", "n_points"), ("wheel_load", "wheel_load_n"), ("tread", "tread"),
                     ("penetration", "penetration_mm"), ("single_point", "single_point"), ("search", "search")):
        if getattr(args, opt) is not None:
            contact[key] = getattr(args, opt)
    if args.arch:
        data.setdefault("job", {})["arch"] = args.arch
    return data, path


def _print_geometry(summary, out) -> None:
    from taichi_wr.study import print_table  # noqa: PLC0415

    print(f"{summary['name']}: {summary['poses']} poses, {summary['n_points']} wheel points per wheel, "
          f"eps_d = {summary['approach_mm']:.4g} mm{', single-point' if summary['single_point'] else ''}", file=out)
    rows = [{**r, "multi_point_y_mm": ("" if not r["multi_point_y_mm"] else "{}..{}".format(*r["multi_point_y_mm"]))}
            for r in summary["by_yaw"]]
    print_table(rows, ["yaw_mrad", "poses", "converged", "multi_point_left", "multi_point_right",
                       "multi_point_y_mm", "max_abs_delta_r_mm"], out)
    status = summary["status"]
    if set(status) != {"ok"}:
        failed = {k: v for k, v in status.items() if k != "ok"}
        print(f"warning: {sum(failed.values())} poses not solved to eps_t: {failed}; the CSV leaves roll, dz and "
              "contacts empty where there is no solution", file=out)
    for key, value in summary["files"].items():
        print(f"{key}: {value}", file=out)


def _print_conicity(summary, out) -> None:
    from taichi_wr.study import print_table  # noqa: PLC0415

    print(f"{summary['name']}: equivalent conicity (EN 15302 Annex B) at {summary['amplitudes']} amplitudes, "
          f"e = {summary['e_mm']:.1f} mm", file=out)
    if summary["table"]:
        print_table(summary["table"], ["amplitude_mm", "tan_gamma_e", "wavelength_m", "status"], out)
    if summary["amplitudes_left_out"]:
        print(f"note: {summary['amplitudes_left_out']} amplitudes above {summary['max_amplitude_mm']:.3f} mm "
              "do not fit the computed Delta-r range and were left out", file=out)
    for key, value in summary["files"].items():
        print(f"{key}: {value}", file=out)


def cmd_run(args, out) -> int:
    from taichi_wr.scene import load_scene  # noqa: PLC0415
    from taichi_wr.study import run_conicity, run_geometry  # noqa: PLC0415
    from taichi_wr.viewer.run_log import recording_options  # noqa: PLC0415

    overrides = [*args.override, *([f'job.arch="{args.arch}"'] if args.arch else [])]
    scene = load_scene(args.scene, overrides)
    scene.check()  # every section, before any file is read or Taichi starts
    out_dir = Path(args.out) if args.out else scene.output_dir(allow_outside=args.allow_outside_output)
    if scene.job.kind == "conicity" and (args.spawn or args.connect):
        raise ConfigError("--spawn/--connect: only dynamics and geometry scenes are recorded")
    recording = recording_options(scene, out_dir, rerun=False if args.no_rerun else None, spawn=args.spawn,
                                  connect=args.connect, decimation=args.decimation)
    if scene.job.kind == "dynamics":
        from taichi_wr.dynamics import print_dynamics, run_dynamics, stop_messages  # noqa: PLC0415

        single = True if args.single_point else None
        summary = run_dynamics(scene, out_dir=out_dir, single_point=single, progress=not args.quiet,
                               recording=recording, stop_on_interrupt=True)
        print_dynamics(summary, out)
        messages = stop_messages(summary)
        for line in messages:
            print(f"taichi-wr: error: {line}", file=sys.stderr)
        for line in summary.get("output_errors", []):
            print(f"taichi-wr: error: {line}", file=sys.stderr)
        stopped = summary.get("interrupted")
        if stopped:
            saved = f"; results up to then saved in {out_dir}" if "summary" in summary.get("files", {}) else ""
            print(f"taichi-wr: interrupted at t = {stopped['time_s']:.4f} s, s = {stopped['distance_m']:.3f} m after "
                  f"{stopped['steps']} steps{saved}", file=sys.stderr)
        if summary.get("output_errors"):
            return EXIT_OUTPUT  # a result file could not be written (the recording, on a full disk)
        if stopped:
            return EXIT_INTERRUPTED
        if messages:
            return EXIT_STOPPED  # the run stopped on a non-finite state; the results up to it are written
    elif args.single_point:
        raise ConfigError("--single-point: only for dynamics scenes (static scenes: -o contact.single_point=true)")
    elif scene.job.kind == "geometry":
        _print_geometry(run_geometry(scene, out_dir=out_dir, progress=not args.quiet, recording=recording), out)
    else:
        _print_conicity(run_conicity(scene, out_dir=out_dir, progress=not args.quiet), out)
    return 0


def cmd_sweep(args, out) -> int:
    from taichi_wr.sweep import plot_heatmap, print_summary, run_sweep  # noqa: PLC0415
    from taichi_wr.sweep.report import DEFAULT_METRIC  # noqa: PLC0415

    if args.chunk_size is not None and args.chunk_size < 1:
        raise ConfigError(f"--chunk-size: expected a positive number of cases, got {args.chunk_size}")
    overrides = [*args.override, *([f'job.arch="{args.arch}"'] if args.arch else [])]
    summary = run_sweep(args.scene, args.out, overrides=overrides, workers=args.workers, scheduler=args.scheduler,
                        chunk_size=args.chunk_size, progress=not args.quiet)
    plot = args.plot
    params = summary["params"]
    if plot is None and len(params) >= 2 and summary["rows"]:
        plot = DEFAULT_METRIC[summary["kind"]]
    if plot:
        parts = plot.split(":")
        if len(parts) not in (1, 3) or (len(parts) == 1 and len(params) < 2):
            raise ConfigError(f"--plot {plot!r}: expected METRIC (over the first two swept keys) or METRIC:X:Y")
        metric, x, y = (parts[0], params[0], params[1]) if len(parts) == 1 else parts
        path = Path(args.out) / f"heatmap_{metric}.png"
        summary["files"]["heatmap"] = str(plot_heatmap(summary["table"], metric, x, y, path,
                                                       title=f"{summary['name']}: {metric}"))
    print_summary(summary, out)
    if summary.get("lost"):
        print(f"taichi-wr: error: {len(summary['lost'])} of {summary['cases']} cases did not finish (worker process "
              f"died); the {summary['rows']} finished ones are saved in {args.out}; re-run the same command to retry "
              "the others", file=sys.stderr)
        return EXIT_STOPPED
    return 0


def cmd_geometry(args, out) -> int:
    from taichi_wr.scene import scene_from_dict  # noqa: PLC0415
    from taichi_wr.study import run_geometry  # noqa: PLC0415

    from taichi_wr.study import check_plot_path  # noqa: PLC0415

    check_plot_path(args.plot, "--plot")
    check_plot_path(args.distance_plot, "--distance-plot")
    data, path = _scene_data(args)
    poses = data.setdefault("poses", {})
    if args.yaw is not None and args.y is None and "file" in poses:
        raise TaichiWRError("--yaw: the scene takes its poses from a file; give --y as well, or --poses")
    if args.poses:
        if args.y is not None or args.yaw is not None:
            raise TaichiWRError("--poses: give either --poses FILE.csv or --y/--yaw, not both")
        poses.clear()
        poses["file"] = str(Path(args.poses).resolve()) if path else args.poses
    else:
        if args.y is not None:
            poses["y_mm"] = args.y
            poses.pop("file", None)
        if args.yaw is not None:
            poses["yaw_mrad"] = args.yaw
    data.setdefault("job", {}).setdefault("name", "geometry")
    data["job"]["kind"] = "geometry"
    scene = scene_from_dict(data, where=path or "command line", path=path)
    from taichi_wr.viewer.run_log import RecordingOptions  # noqa: PLC0415

    recording = RecordingOptions(path=Path(args.rrd) if args.rrd else None, spawn=args.spawn, connect=args.connect)
    summary = run_geometry(scene, csv_path=args.csv, plot_path=args.plot, progress=not args.quiet, recording=recording)
    if args.distance_plot:
        from taichi_wr.study import plot_pose_distance  # noqa: PLC0415

        summary["files"]["distance_plot"] = plot_pose_distance(scene, summary["result"], args.distance_pose, args.distance_plot)
    _print_geometry(summary, out)
    return 0


def cmd_conicity(args, out) -> int:
    from taichi_wr.scene import scene_from_dict  # noqa: PLC0415
    from taichi_wr.study import run_conicity  # noqa: PLC0415

    data, path = _scene_data(args)
    con = data.setdefault("conicity", {})
    for opt, key in (("y_max", "y_max_mm"), ("y_step", "y_step_mm"), ("amplitudes", "amplitudes_mm"), ("e", "e_mm")):
        if getattr(args, opt) is not None:
            con[key] = getattr(args, opt)
    if args.zero_roll:
        con["zero_roll"] = True
    data.setdefault("job", {}).setdefault("name", "conicity")
    data["job"]["kind"] = "conicity"
    scene = scene_from_dict(data, where=path or "command line", path=path)
    summary = run_conicity(scene, csv_path=args.csv, plot_path=args.plot, delta_r_csv=args.delta_r_csv,
                           progress=not args.quiet)
    _print_conicity(summary, out)
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``taichi-wr: error: ...``, exit 2), like every other error."""

    def error(self, message):
        self.exit(2, f"taichi-wr: error: {self.prog}: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="taichi-wr", description="Wheel-rail multi-point contact with Taichi kernels.")
    parser.add_argument("--version", action="version", version=f"taichi-wr {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    run = sub.add_parser("run", help="run the job of a scene file (TOML)")
    run.add_argument("scene", help="scene file, e.g. scenes/lma_fig9.toml")
    run.add_argument("-o", "--override", action="append", default=[], metavar="SECTION.KEY=VALUE",
                     help="change one scene value, e.g. -o contact.single_point=true (repeatable)")
    run.add_argument("--out", help="output folder (default out/<job.name>)")
    run.add_argument("--arch", choices=("cpu", "cuda"), help="Taichi arch (overrides job.arch)")
    run.add_argument("--allow-outside-output", action="store_true",
                     help="let the scene's [output] dir lie outside the working folder (scene files are data: by "
                          "default they may only write below it; --out DIR is always allowed)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--single-point", action="store_true",
                     help="dynamics scenes: the classic single-point method only (default: multi-point, with "
                          "the single-point method alongside for comparison)")
    _add_rerun_options(run, decimation=True)
    run.set_defaults(func=cmd_run)

    sw = sub.add_parser("sweep", help="run the [sweep] of a scene: many cases in batched runs, resumable Parquet results")
    sw.add_argument("scene", help="scene file with a [sweep] table, e.g. scenes/sweep_speed_radius.toml")
    sw.add_argument("--out", required=True, help="results folder (re-running the same command finishes an interrupted sweep)")
    sw.add_argument("--workers", type=int, metavar="N", help="start a local Dask cluster of N worker processes (localhost)")
    sw.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="send the chunks to this existing Dask scheduler")
    sw.add_argument("--chunk-size", type=int, metavar="K", help="cases per batched run (default [sweep] chunk_size, else 32 "
                                                                "dynamics / 64 geometry)")
    sw.add_argument("-o", "--override", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="change one scene value for every case (repeatable)")
    sw.add_argument("--arch", choices=("cpu", "cuda"), help="Taichi arch (overrides job.arch)")
    sw.add_argument("--plot", metavar="METRIC[:X:Y]", help="heat map of METRIC over two swept keys (default: the first "
                                                            "two, max_Y_over_Q / two_point_share)")
    sw.add_argument("--quiet", action="store_true", help="no progress bar")
    sw.set_defaults(func=cmd_sweep)

    geo = sub.add_parser("geometry", help="static multi-point contact geometry over poses")
    _add_profile_options(geo)
    pz = geo.add_argument_group("poses")
    pz.add_argument("--y", metavar="START:STOP:STEP", help="lateral displacements [mm], left positive (STOP included)")
    pz.add_argument("--yaw", metavar="LIST", help="yaw angles [mrad], comma-separated (default 0)")
    pz.add_argument("--poses", metavar="FILE.csv", help="poses file with columns y_mm,yaw_mrad")
    geo.add_argument("--csv", metavar="OUT.csv", help="write one row per (pose, side, contact)")
    geo.add_argument("--plot", metavar="OUT.png", help="contact position on the wheel versus y, per yaw")
    geo.add_argument("--distance-plot", metavar="OUT.png",
                     help="distance function and its derivative of one pose (see --distance-pose)")
    geo.add_argument("--distance-pose", type=int, default=0, metavar="K", help="0-based pose index for --distance-plot")
    _add_rerun_options(geo, rrd=True)
    geo.set_defaults(func=cmd_geometry)

    con = sub.add_parser("conicity", help="rolling radius difference and EN 15302 equivalent conicity")
    _add_profile_options(con)
    con.add_argument("--y-max", type=float, help="Delta-r(y) for |y| <= Y_MAX [mm] (default 10)")
    con.add_argument("--y-step", type=float, help="y step [mm] (default 0.1)")
    con.add_argument("--amplitudes", metavar="START:STOP:STEP", help="wheelset amplitudes [mm] (default 1:7.5:0.1)")
    con.add_argument("--e", type=float, help="half distance between contact points [mm] (default: taping lines)")
    con.add_argument("--zero-roll", action="store_true", help="hold the roll at zero for Delta-r")
    con.add_argument("--csv", metavar="OUT.csv", help="write amplitude_mm,tan_gamma_e,wavelength_m")
    con.add_argument("--delta-r-csv", metavar="OUT.csv", help="write y_mm,delta_r_mm,roll_rad")
    con.add_argument("--plot", metavar="OUT.png", help="Delta-r(y) and tan(gamma_e)(amplitude)")
    con.set_defaults(func=cmd_conicity)

    ass = sub.add_parser("assess", help="EN 14363-style assessment of a dynamics run's folder")
    ass.add_argument("run_dir", metavar="RUN_DIR",
                     help="a dynamics run's output folder (timeseries.parquet; summary.json when present)")
    ass.add_argument("--no-plot", action="store_true", help="do not write assessment.png")
    ass.add_argument("--all", action="store_true", help="print every check (default: the failed ones)")
    ass.set_defaults(func=cmd_assess)
    return parser


def cmd_assess(args, out) -> int:
    """Assess RUN_DIR: writes RUN_DIR/assessment.json (the summary.json "assessment" block's content)
    and RUN_DIR/assessment.png; prints the checks and the verdict."""
    from taichi_wr.assess import assess_dir  # noqa: PLC0415
    from taichi_wr.dynamics import print_assessment  # noqa: PLC0415

    result, files = assess_dir(args.run_dir, plot=not args.no_plot)
    print_assessment(result, out, every=args.all)
    for key, value in files.items():
        print(f"{key}: {value}", file=out)
    return 0


#: Options whose values may start with a minus sign ("--y -5:5:0.1"): argparse would take such a
#: value for an option, so main() glues it to its option ("--y=-5:5:0.1") first.
_SIGNED_VALUE_OPTIONS = ("--y", "--yaw", "--amplitudes", "--wheel-bounds", "--rail-bounds")


def _glue_signed_values(argv):
    out, i = [], 0
    while i < len(argv):
        tok = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else None
        if tok in _SIGNED_VALUE_OPTIONS and nxt is not None and len(nxt) > 1 and nxt[0] == "-" and (nxt[1].isdigit() or nxt[1] == "."):
            out.append(f"{tok}={nxt}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings (e.g. a profile trimmed or duplicate points dropped) as one line each."""
    print(f"taichi-wr: warning: {message}", file=sys.stderr)


def main(argv=None) -> int:
    import warnings  # noqa: PLC0415

    from taichi_wr.profiles import ProfileWarning  # noqa: PLC0415

    with warnings.catch_warnings():
        # A user is told what was done to the input (trimmed, duplicates dropped), one line each.
        warnings.simplefilter("always", ProfileWarning)
        warnings.showwarning = _show_warning
        return _main(argv)


def _main(argv) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(_glue_signed_values(list(sys.argv[1:] if argv is None else argv)))
    except SystemExit as exc:  # --help, --version, or a usage error already printed on one line
        return int(exc.code or 0)
    try:
        return args.func(args, sys.stdout)
    except OutputError as exc:  # a full disk: the message names the file and what was kept
        print(f"taichi-wr: error: {exc}", file=sys.stderr)
        return EXIT_OUTPUT
    except TaichiWRError as exc:
        print(f"taichi-wr: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except RunInterrupted as exc:  # says where it stopped and what was saved
        print(f"\ntaichi-wr: interrupted: {exc}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        print("\ntaichi-wr: interrupted (nothing of this run was written)", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug, not bad input: say so in one line; the trace on request
        if os.environ.get("TAICHI_WR_DEBUG"):
            traceback.print_exc()
        print(f"taichi-wr: internal error: {type(exc).__name__}: {exc} "
              "(please report it; TAICHI_WR_DEBUG=1 prints the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""Command line: contracts (commands, options, CSV columns), every scene file, clear errors."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from taichi_wr.cli import main
from taichi_wr.geometry import CSV_COLUMNS

ROOT = Path(__file__).resolve().parent.parent
PROFILES = ROOT / "profiles"
SCENES = sorted((ROOT / "scenes").glob("*.toml"))


def _rows(path):
    with Path(path).open(newline="") as fh:
        return list(csv.DictReader(fh))


def _run(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_csv_columns_are_the_contract():
    assert CSV_COLUMNS == tuple(
        "pose,y_mm,yaw_mrad,roll_rad,dz_mm,side,n_contacts,contact,wheel_y_mm,rail_y_mm,"
        "rolling_radius_mm,contact_angle_rad,gap_mm".split(",")
    )


def test_geometry_command_writes_csv_and_plot(tmp_path, capsys):
    out_csv, out_png = tmp_path / "g.csv", tmp_path / "g.png"
    code, out, err = _run(["geometry", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr",
                           "--rail-cant", "file", "--y", "-2:2:1", "--yaw", "0,5", "--n-points", "600",
                           "--csv", out_csv, "--plot", out_png, "--quiet"], capsys)
    assert code == 0, err
    assert "yaw_mrad" in out and "multi_point_left" in out
    rows = _rows(out_csv)
    assert tuple(rows[0].keys()) == CSV_COLUMNS
    assert {r["pose"] for r in rows} == {str(i) for i in range(10)}
    assert {r["side"] for r in rows} == {"left", "right"}
    # Pose order is the input order: yaw-major grid, y ascending.
    assert [float(r["y_mm"]) for r in rows if r["side"] == "left"][:5] == [-2.0, -1.0, 0.0, 1.0, 2.0]
    assert out_png.stat().st_size > 10_000


def test_geometry_poses_file_and_single_point(tmp_path, capsys):
    poses = tmp_path / "poses.csv"
    poses.write_text("y_mm,yaw_mrad\n0,0\n5,-3\n-7.5,10\n")
    out_csv = tmp_path / "p.csv"
    code, out, err = _run(["geometry", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr",
                           "--rail-cant", "file", "--poses", poses, "--single-point", "--n-points", "600",
                           "--csv", out_csv], capsys)
    assert code == 0, err
    rows = _rows(out_csv)
    assert len(rows) == 6 and all(r["n_contacts"] == "1" for r in rows)
    assert [r["yaw_mrad"] for r in rows[::2]] == ["0.000000", "-3.000000", "10.000000"]


def test_conicity_command(tmp_path, capsys):
    code, out, err = _run(["conicity", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr",
                           "--rail-cant", "file", "--n-points", "800", "--y-step", "0.1", "--amplitudes", "1:4:0.5",
                           "--csv", tmp_path / "c.csv", "--delta-r-csv", tmp_path / "dr.csv", "--plot", tmp_path / "c.png"], capsys)
    assert code == 0, err
    rows = _rows(tmp_path / "c.csv")
    assert list(rows[0]) == ["amplitude_mm", "tan_gamma_e", "wavelength_m"]
    assert len(rows) == 7
    # Smoke test, plausibility range only (not a value check): worn/new wheels give 0.05-0.6 at 1-4
    # mm; values are compared with the library call in tests/test_cli_values.py.
    assert all(0.05 < float(r["tan_gamma_e"]) < 0.6 for r in rows)
    dr = _rows(tmp_path / "dr.csv")
    assert list(dr[0]) == ["y_mm", "delta_r_mm", "roll_rad"] and len(dr) == 201


@pytest.mark.parametrize("scene", SCENES, ids=[s.stem for s in SCENES])
def test_every_scene_runs(scene, tmp_path, capsys):
    """Each scene file runs end to end on a few poses (CI smoke test of the shipped cases)."""
    overrides = ["-o", "contact.n_points=400"]
    text = scene.read_text()
    if 'kind = "conicity"' in text:
        overrides += ["-o", "conicity.y_step_mm=0.2", "-o", 'conicity.amplitudes_mm="1:3:1"']
    elif 'kind = "dynamics"' in text:
        overrides += ["-o", "simulation.distance_m=0.3", "-o", "simulation.steps_per_launch=500"]
    elif "file =" not in text:
        overrides += ["-o", 'poses.y_mm="0:2:1"']
    code, out, err = _run(["run", scene, "--out", tmp_path / "out", "--quiet", *overrides], capsys)
    assert code == 0, err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["name"] == scene.stem
    if summary["job"] == "geometry":
        assert summary["status"] == {"ok": summary["poses"]}, summary["status"]
        # Smoke test bounds (plausibility, judged): Delta-r below 30 mm, wheel loads 40-90 kN for a
        # ~70 kN wheel in these short runs, conicity in (0, 1); values are checked elsewhere
        # (test_cli_values.py, test_sim.py).
        assert all(row["max_abs_delta_r_mm"] < 30 for row in summary["by_yaw"])
    elif summary["job"] == "dynamics":
        assert summary["derailed"] is False and summary["steps"] > 0
        assert all(40e3 < w["max_normal_force_N"] < 90e3 for w in summary["wheels"].values()), summary["wheels"]
    else:
        assert all(0.0 < row["tan_gamma_e"] < 1.0 and row["status"] == "ok" for row in summary["table"])
    for path in summary["files"].values():
        assert Path(path).is_file()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["geometry", "--wheel", "nope.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr"], "nope.prw: file not found"),
        (["geometry", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr", "--y", "3:1:1"],
         "STOP >= START"),
        (["geometry", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr", "--rail-cant", "1/3"],
         "rail-cant"),
        (["geometry", "--wheel", PROFILES / "LMA_reconstructed.txt", "--rail", PROFILES / "MBench_UIC60_v3.prr"], "z_up"),
        (["geometry", "--wheel", PROFILES / "MBench_UIC60_v3.prr", "--rail", PROFILES / "MBench_UIC60_v3.prr"], "wheel"),
        (["geometry", "--rail", PROFILES / "MBench_UIC60_v3.prr"], "no wheel profile"),
        (["run", "does_not_exist.toml"], "scene file not found"),
        (["run", ROOT / "scenes" / "lma_fig9.toml", "-o", "contact.n_pointz=3"], "unknown key 'n_pointz' in [contact]"),
        (["run", ROOT / "scenes" / "lma_fig9.toml", "-o", "contact.n_points=many"], "expected an integer"),
        (["run", ROOT / "scenes" / "lma_fig9.toml", "-o", "contact.tread=new"], "expected one of worn, conical"),
        (["run", ROOT / "scenes" / "lma_fig9.toml", "-o", "track.r0_mm=5000"], "[track] r0_mm = 5000.0: expected 100 .. 1000 mm"),
        (["run", ROOT / "scenes" / "lma_fig9.toml", "-o", "contact.penetration_mm=-1"], "[contact] penetration_mm"),
        (["run", ROOT / "scenes" / "lma_fig9.toml", "-o", "profiles.wheel_options={bounds=5}"], "bounds = 5"),
        (["run", ROOT / "scenes" / "lma_fig9.toml", "-o", 'profiles.wheel_options={z_up="yes"}'], "z_up = 'yes'"),
        (["run", ROOT / "scenes" / "lma_fig9.toml", "-o", "nosuch.key=1"], "unknown table [nosuch]"),
        (["geometry", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr", "--y", "0:inf:1"],
         "three finite numbers"),
        (["geometry", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr", "--y", "0:1:1",
          "--plot", "x.xyz"], "expected a file name ending in .png"),
        (["geometry", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "LMA_reconstructed.txt", "--rail-z", "up",
          "--rail-cant", "file", "--y", "0:1:1"], "is this a wheel profile"),
        (["geometry", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--bogus"], "unrecognized arguments: --bogus"),
        (["conicity", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr", "--rail-cant", "file",
          "--amplitudes", "1:inf:1"], "amplitudes_mm"),
    ],
)
def test_bad_input_gives_one_clear_error_line(argv, message, capsys):
    code, out, err = _run(argv, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("taichi-wr: error:"), err
    assert message in lines[0]


def test_poses_file_that_is_not_text(tmp_path, capsys):
    poses = tmp_path / "poses.csv"
    poses.write_bytes(bytes(range(256)))
    code, out, err = _run(["geometry", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr",
                           "--poses", poses], capsys)
    assert code == 2 and "not a UTF-8 text file" in err and len(err.strip().splitlines()) == 1


def test_plain_file_options_do_not_apply_to_simpack_files(tmp_path, capsys):
    code, out, err = _run(["geometry", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr",
                           "--rail-cant", "file", "--units", "mm", "--wheel-z", "down", "--y", "0", "--n-points", "300",
                           "--quiet"], capsys)
    assert code == 0, err


def test_bad_poses_file_names_file_and_line(tmp_path, capsys):
    poses = tmp_path / "poses.csv"
    poses.write_text("y_mm,yaw_mrad\n0,0\n1,abc\n")
    code, out, err = _run(["geometry", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr",
                           "--poses", poses], capsys)
    assert code == 2
    assert f"{poses}:3:" in err


def test_distance_plot_of_one_pose(tmp_path, capsys):
    out_png = tmp_path / "d.png"
    code, out, err = _run(["geometry", "--wheel", PROFILES / "LMA_hollow_worn.txt", "--wheel-z", "down",
                           "--rail", PROFILES / "MBench_UIC60_v3.prr", "--rail-cant", "file", "--gauge-depth", "16",
                           "--flange-back", "1353", "--r0", "430", "--y", "0:1:1", "--n-points", "800",
                           "--distance-plot", out_png, "--distance-pose", "1"], capsys)
    assert code == 0, err
    assert out_png.stat().st_size > 10_000 and "distance_plot" in out
    code, out, err = _run(["geometry", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr",
                           "--rail-cant", "file", "--y", "0:1:1", "--distance-plot", out_png, "--distance-pose", "5"], capsys)
    assert code == 2 and "--distance-pose" in err


def test_poses_without_solution_have_empty_fields(tmp_path, capsys):
    poses = tmp_path / "poses.csv"
    poses.write_text("y_mm,yaw_mrad\n0,0\n95,190\n")
    out_csv = tmp_path / "p.csv"
    code, out, err = _run(["geometry", "--wheel", PROFILES / "MBench_S1002_v3.prw", "--rail", PROFILES / "MBench_UIC60_v3.prr",
                           "--rail-cant", "file", "--poses", poses, "--n-points", "400", "--csv", out_csv], capsys)
    assert code == 0, err
    rows = _rows(out_csv)
    far = [r for r in rows if r["pose"] == "1"]
    assert len(far) == 2 and all(r["n_contacts"] == "0" and r["roll_rad"] == "" and r["dz_mm"] == "" for r in far)
    assert "warning: 1 poses not solved" in out
    assert all(r["roll_rad"] != "" for r in rows if r["pose"] == "0")


def test_trim_option_reads_the_measured_worn_pair(tmp_path, capsys):
    code, out, err = _run(["geometry", "--wheel", PROFILES / "worn_high_mileage.prw", "--rail", PROFILES / "site_b_hr.prr",
                           "--trim", "--rail-cant", "file", "--tape-offset", "0", "--y", "-2:2:2", "--n-points", "600",
                           "--quiet"], capsys)
    assert code == 0, err
    assert "taichi-wr: warning:" in err and "trim: kept the monotone part" in err
    code, out, err = _run(["geometry", "--wheel", PROFILES / "worn_high_mileage.prw", "--rail", PROFILES / "site_b_hr.prr",
                           "--rail-cant", "file", "--y", "0"], capsys)
    assert code == 2 and "not monotone" in err and "bounds" in err


def test_every_scene_key_is_documented_with_its_section():
    """Scene defaults are documented: every field of every section appears in its docstring."""
    import dataclasses

    from taichi_wr import scene as scene_mod

    for cls in (scene_mod.JobConfig, scene_mod.ProfilesConfig, scene_mod.TrackConfig, scene_mod.PosesConfig,
                scene_mod.ContactConfig, scene_mod.ConicityConfig, scene_mod.OutputConfig):
        for f in dataclasses.fields(cls):
            assert f.name in (cls.__doc__ or ""), f"{cls.__name__}.{f.name} is not documented"

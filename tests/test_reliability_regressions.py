"""Regression tests of the findings listed in issue 13, and of their relatives.

Each test names the finding; each failure before the fix was an "internal error" (an uncaught
exception), a silent misreading or a result that changed once Taichi had started.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from taichi_wr.cli import main
from taichi_wr.errors import ConfigError, ProfileError
from taichi_wr.profiles import ProfileSpline, read_miniprof, read_profile, read_simpack, read_xy
from taichi_wr.scene import load_scene
from taichi_wr.study import parse_range, read_poses_csv
from taichi_wr.track.irregularities import read_irregularity_file

ROOT = Path(__file__).resolve().parent.parent
PROFILES = ROOT / "profiles"
DATA = ROOT / "tests" / "data"
S1002 = PROFILES / "MBench_S1002_v3.prw"
LMA = PROFILES / "LMA_reconstructed.txt"
SCENE = ROOT / "scenes" / "lma_fig9.toml"


def _simpack_with(tmp_path, **options) -> Path:
    text = S1002.read_text()
    for key, value in options.items():
        key = key.replace("_", ".")
        text = re.sub(rf"(?m)^(\s*{re.escape(key)}\s*=\s*)\S+", lambda m: m.group(1) + value, text)
    p = tmp_path / "w.prw"
    p.write_text(text)
    return p


def _replace_point(path: Path, tmp_path, index: int, y=None, z=None, name="w.prw") -> Path:
    lines = path.read_text().splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.strip() == "point.begin") + 1
    while not lines[start].strip() or lines[start].strip().startswith("!"):
        start += 1
    fields = lines[start + index].split()
    if y is not None:
        fields[0] = y
    if z is not None:
        fields[1] = z
    lines[start + index] = "  " + "  ".join(fields)
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


# -- absurd magnitudes in SIMPACK options and coordinates ----------------------------------------


@pytest.mark.parametrize("options, key", [
    ({"units_ang_f": "1e-300", "rotate": "1.0"}, "units.ang.f"),  # a tiny angle unit: 1e300 rad
    ({"rotate": "1e300"}, "rotate"),
    ({"shift_y": "1e300"}, "shift.y"),
    ({"shift_z": "-1e20"}, "shift.z"),
    ({"units_len_f": "1e-300"}, "units.len.f"),  # a scale of 1e303
    ({"units_len_f": "1e300"}, "units.len.f"),
    ({"point_dist_min": "1e300"}, "point.dist.min"),
    ({"mirror_y": "0.5"}, "mirror.y"),
    ({"approx_smooth": "-1"}, "approx.smooth"),
])
def test_simpack_absurd_options_are_profile_errors(tmp_path, options, key):
    p = _simpack_with(tmp_path, **options)
    with pytest.raises(ProfileError, match=re.escape(f"option {key}")) as exc:
        read_simpack(p)
    assert exc.value.line is not None  # the option's line


@pytest.mark.parametrize("y, z", [("1e300", None), (None, "1e300"), (None, "5e3"), ("-1e16", None)])
def test_coordinate_at_1e300_or_a_spike_names_its_line(tmp_path, y, z):
    p = _replace_point(S1002, tmp_path, 10, y=y, z=z)
    with pytest.raises(ProfileError) as exc:
        read_simpack(p)
    assert exc.value.line is not None and "internal" not in str(exc.value)


def test_height_spike_inside_the_coordinate_range_is_named(tmp_path):
    p = _replace_point(S1002, tmp_path, 40, z="400")  # 400 mm: a spike, not a flange
    with pytest.raises(ProfileError, match="heights span") as exc:
        read_simpack(p)
    assert exc.value.line is not None


# -- smoothing -----------------------------------------------------------------------------------


@pytest.mark.parametrize("lam", [1e3, 1e12, 1e300])
def test_smoothing_that_flattens_the_flange_is_an_error(lam):
    with pytest.raises(ConfigError, match="smoothing .* (flattens|overflows)"):
        ProfileSpline(read_profile(S1002), smoothing=lam)


def test_smoothing_that_keeps_the_profile_is_accepted():
    prof = read_profile(S1002)
    spl = ProfileSpline(prof, smoothing=1e-4)
    assert np.max(np.abs(spl.height(prof.u) - prof.h)) < 1e-4


def test_scene_smoothing_that_flattens_is_a_one_line_cli_error(tmp_path, capsys):
    code = main(["run", str(SCENE), "-o", "contact.wheel_smoothing=1e9", "-o", 'poses.y_mm="0:1:1"', "--out",
                 str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "smoothing" in err and "internal error" not in err


# -- delimiters, file names, decimal commas, numbers only Python reads ---------------------------


@pytest.mark.parametrize("delimiter", ["", "1", ".", "\n", "ab", "e", "-"])
def test_empty_or_odd_delimiter(delimiter):
    with pytest.raises(ProfileError, match="delimiter"):
        read_xy(LMA, kind="wheel", z_up=False, delimiter=delimiter)


def test_good_delimiters_still_work(tmp_path):
    text = "\n".join(ln for ln in LMA.read_text().splitlines() if not ln.startswith("#"))
    p = tmp_path / "semi.txt"
    p.write_text(re.sub(r"[ \t]+", ";", text.strip()).replace("\n;", "\n"))
    assert read_xy(p, kind="wheel", z_up=False, delimiter=";").n_points == read_xy(LMA, kind="wheel", z_up=False).n_points


def test_300_character_file_names(tmp_path, capsys):
    long = tmp_path / ("x" * 300)
    with pytest.raises(ProfileError, match="cannot open"):
        read_profile(long.with_suffix(".prw"))
    with pytest.raises(ConfigError, match="cannot read the scene file"):
        load_scene(long.with_suffix(".toml"))
    with pytest.raises(ConfigError, match="cannot read"):
        read_irregularity_file(long.with_suffix(".csv"))
    with pytest.raises(ConfigError, match="cannot read the poses file"):
        read_poses_csv(long.with_suffix(".csv"))
    for argv in (["run", str(long.with_suffix(".toml"))],
                 ["geometry", "--wheel", str(long.with_suffix(".prw")), "--rail", str(PROFILES / "MBench_UIC60_v3.prr")],
                 ["geometry", "--wheel", str(S1002), "--rail", str(PROFILES / "MBench_UIC60_v3.prr"), "--y", "0:1:1",
                  "--n-points", "200", "--csv", str(long.with_suffix(".csv")), "--quiet"],
                 # the same with a rail cant the rail takes, so that the CSV's name is what fails
                 ["geometry", "--wheel", str(S1002), "--rail", str(PROFILES / "MBench_UIC60_v3.prr"), "--rail-cant",
                  "file", "--y", "0:1:1", "--n-points", "200", "--csv", str(long.with_suffix(".csv")), "--quiet"]):
        code = main(argv)
        err = capsys.readouterr().err
        assert code == 2 and "internal error" not in err and len(err.strip().splitlines()) == 1, err
    assert "File name too long" in err  # the last case: the CSV's name
    assert not list(tmp_path.glob(".tmp-*"))  # no temporary file left behind


def test_decimal_comma_is_not_read_as_two_columns(tmp_path):
    text = "\n".join(ln for ln in LMA.read_text().splitlines() if not ln.startswith("#"))
    p = tmp_path / "comma.txt"
    p.write_text(text.replace(".", ","))
    with pytest.raises(ProfileError, match="decimal comma") as exc:
        read_xy(p, kind="wheel", z_up=False)
    assert exc.value.line is not None
    p2 = tmp_path / "comma_semi.txt"
    p2.write_text(re.sub(r"[ \t]+", ";", text.strip().replace(".", ",")))
    with pytest.raises(ProfileError, match="decimal comma"):
        read_xy(p2, kind="wheel", z_up=False)
    with pytest.raises(ProfileError, match="decimal comma"):  # an explicit delimiter: the field itself is wrong
        read_xy(p2, kind="wheel", z_up=False, delimiter=";")
    p3 = tmp_path / "w.prw"
    p3.write_text(S1002.read_text().replace("+1.000000000000000e+03", "1000,0"))
    with pytest.raises(ProfileError, match="decimal comma"):
        read_simpack(p3)


@pytest.mark.parametrize("token", ["1_0", "\u0661\u0662", "\uff11\uff12", "1__0", "1e5_0"])
def test_numbers_only_python_accepts(tmp_path, token):
    p = _replace_point(S1002, tmp_path, 5, y=token)
    with pytest.raises(ProfileError, match="non-numeric"):
        read_simpack(p)
    xy = tmp_path / "w.txt"
    lines = [ln for ln in LMA.read_text().splitlines() if not ln.startswith("#")]
    lines[3] = token + " " + lines[3].split()[1]
    xy.write_text("\n".join(lines))
    with pytest.raises(ProfileError, match="non-numeric"):
        read_xy(xy, kind="wheel", z_up=False)
    irr = tmp_path / "irr.csv"
    irr.write_text(f"distance_m,vertical_mm,alignment_mm,cross_level_mm,gauge_mm\n0,0,0,0,0\n1,{token},0,0,0\n")
    with pytest.raises(ConfigError, match="not a number"):
        read_irregularity_file(irr)
    with pytest.raises(ConfigError):
        parse_range(f"0:{token}:1", "[poses] y_mm")
    poses = tmp_path / "poses.csv"
    poses.write_text(f"y_mm,yaw_mrad\n0,0\n{token},0\n")
    with pytest.raises(ConfigError, match="poses.csv:3"):
        read_poses_csv(poses)


# -- UTF-8 byte-order mark -----------------------------------------------------------------------


def test_byte_order_mark_is_accepted(tmp_path):
    bom = b"\xef\xbb\xbf"
    for src, kw in ((S1002, {}), (PROFILES / "MBench_UIC60_v3.prr", {}), (DATA / "MBench_UIC60_v3.ban", {}),
                    (DATA / "right-wheel-v1-pre-dry.whl", {}), (LMA, {"kind": "wheel", "z_up": False})):
        p = tmp_path / src.name
        p.write_bytes(bom + src.read_bytes())
        a, b = read_profile(p, **kw), read_profile(src, **kw)
        np.testing.assert_array_equal(a.u, b.u)
        np.testing.assert_array_equal(a.h, b.h)
    scene = tmp_path / "scene.toml"
    scene.write_bytes(bom + SCENE.read_bytes().replace(b"../profiles/", str(PROFILES).encode() + b"/"))
    loaded = load_scene(scene)
    loaded.check()
    assert loaded.job.name == "lma_fig9"
    irr = tmp_path / "irr.csv"
    irr.write_bytes(bom + (DATA / "irregularity_channels.csv").read_bytes())
    s, _ = read_irregularity_file(irr)
    assert s.size > 2


def test_utf16_profile_is_a_clear_error(tmp_path):
    p = tmp_path / "w.txt"
    p.write_bytes(LMA.read_text().encode("utf-16"))
    with pytest.raises(ProfileError, match="UTF-16"):
        read_xy(p, kind="wheel", z_up=False)


# -- sections the job does not use, reader options that do not apply ------------------------------


@pytest.mark.parametrize("override, key", [
    ("simulation.dt_s=1.0", "dt"),
    ("simulation.speed_kmh=-5", "speed_kmh"),
    ("vehicle.overrides={ksyy=1.0}", "did you mean 'ksy'"),
    ("vehicle.overrides={ksy=-1.0}", "ksy"),
    ("conicity.y_step_mm=0", "y_step_mm"),
    ("contact.friction_coefficient=1e300", "friction_coefficient"),
    ("route.radius_m=-1", "radius"),
])
def test_sections_the_job_does_not_use_are_validated(override, key, capsys):
    """lma_fig9 is a geometry job: [simulation], [vehicle], [conicity] and [route] are not used by it.
    Scene.check (which every job and the CLI run first) rejects them all the same."""
    assert main(["run", str(SCENE), "-o", override, "--quiet"]) == 2
    assert key.split("'")[0] in capsys.readouterr().err
    with pytest.raises(ConfigError, match=re.escape(key)) as exc:
        load_scene(SCENE, [override]).check()
    assert str(exc.value).startswith(str(SCENE))


def test_reader_option_that_applies_to_no_file_is_an_error():
    with pytest.raises(ConfigError, match="z_up applies to plain y-z files only, not to the SIMPACK"):
        load_scene(SCENE, ['profiles.wheel="../profiles/MBench_S1002_v3.prw"']).check()
    with pytest.raises(ConfigError, match="mirror_y applies to MiniProf files only"):
        load_scene(SCENE, ["profiles.rail_options={mirror_y=true}"]).check()


def test_irregularity_table_unknown_key_did_you_mean():
    from taichi_wr.track.irregularities import IrregularityConfig  # noqa: PLC0415

    with pytest.raises(ConfigError, match="did you mean 'seed'"):
        IrregularityConfig.from_dict({"sede": 3})


def test_cli_plain_file_option_with_simpack_files_warns(capsys):
    code = main(["geometry", "--wheel", str(S1002), "--rail", str(PROFILES / "MBench_UIC60_v3.prr"), "--rail-cant", "file",
                 "--wheel-z", "down", "--y", "0", "--n-points", "300", "--quiet"])
    err = capsys.readouterr().err
    assert code == 0 and "warning: --wheel-z applies to plain y-z files only" in err


@pytest.mark.parametrize("override, wanted", [
    ("contact.n_pionts=100", "did you mean 'n_points'"),
    ("contcat.n_points=100", "did you mean 'contact'"),
    ("profiles.wheel_options={z_upp=false}", "did you mean 'z_up'"),
])
def test_unknown_names_get_did_you_mean(override, wanted):
    with pytest.raises(ConfigError, match=re.escape(wanted)):
        load_scene(SCENE, [override]).check()


# -- validation before and after Taichi starts (flush-to-zero) -----------------------------------

_FTZ_PROBE = r"""
import json, sys, warnings
sys.path.insert(0, {root!r})
warnings.simplefilter("ignore")
from taichi_wr.errors import TaichiWRError
from taichi_wr.profiles import read_profile
from taichi_wr.scene import load_scene

def outcomes():
    out = []
    for path, kw in {cases!r}:
        try:
            p = read_profile(path, **kw)
            out.append(["ok", p.u.tolist(), p.h.tolist()])
        except TaichiWRError as exc:
            out.append(["error", str(exc)])
    for ov in {overrides!r}:
        try:
            s = load_scene({scene!r}, ov)
            s.check()
            from taichi_wr.io import build_layout, contact_options
            from taichi_wr.study import pose_grid
            out.append(["ok", repr(s.contact), repr(s.poses), repr(contact_options(s, build_layout(s))),
                        [a.tolist() for a in pose_grid(s)]])
        except TaichiWRError as exc:
            out.append(["error", str(exc)])
    return out

before = outcomes()
x = 1e-310
assert x * 1.0 != 0.0  # no flush-to-zero yet
from taichi_wr import _runtime
_runtime.init("cpu")
assert x * 1.0 == 0.0, "taichi no longer sets flush-to-zero: this test needs another probe"
after = outcomes()
print(json.dumps([before == after, before, after]))
"""


def test_validation_is_the_same_before_and_after_taichi_starts(tmp_path):
    """ti.init sets flush-to-zero for the process: inputs with subnormal values must be read the same."""
    lines = [ln for ln in LMA.read_text().splitlines() if not ln.startswith("#")]
    cases = []
    for i, (yv, zv) in enumerate([("1e-310", None), (None, "-2e-310"), ("4.9e-324", "1e-309")]):
        rows = list(lines)
        y, z = rows[0].split()[:2]
        rows[0] = f"{yv or y} {zv or z}"
        rows[1] = f"{(yv or rows[1].split()[0])} {rows[1].split()[1]}"  # two close to zero: a denormal difference
        p = tmp_path / f"d{i}.txt"
        p.write_text("\n".join(rows))
        cases.append((str(p), {"kind": "wheel", "z_up": False}))
    tiny = tmp_path / "tiny.txt"  # coordinates whose differences would be subnormal
    tiny.write_text("\n".join(f"{k * 1e-309:.3e} {abs(k) * 1e-309:.3e}" for k in range(-30, 30)))
    cases.append((str(tiny), {"kind": "wheel", "z_up": False}))
    overrides = [["contact.penetration_mm=1e-310"], ["contact.eps_s=5e-324"], ['poses.y_mm=[1e-310, 0.0]'],
                 ["track.rail_y0_mm=1e-310"]]
    code = _FTZ_PROBE.format(root=str(ROOT), cases=cases, overrides=overrides, scene=str(SCENE))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=str(ROOT),
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr[-2000:]
    same, before, after = json.loads(out.stdout.strip().splitlines()[-1])
    assert same, (before, after)


# -- output paths from scene files ---------------------------------------------------------------


@pytest.mark.parametrize("override", ['output.dir="/tmp/taichi_wr_escape"', 'output.dir="../../escape"',
                                      'job.name="../escape"', 'job.name="a/b"'])
def test_scene_output_paths_cannot_escape(tmp_path, capsys, monkeypatch, override):
    monkeypatch.chdir(tmp_path)
    code = main(["run", str(SCENE), "-o", override, "-o", 'poses.y_mm="0:1:1"', "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and ("outside the working folder" in err or "plain name" in err), err
    assert not Path("/tmp/taichi_wr_escape").exists() and not (tmp_path.parent / "escape").exists()


def test_outside_output_with_the_explicit_flag(tmp_path, capsys, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    target = tmp_path / "elsewhere"
    code = main(["run", str(SCENE), "-o", f'output.dir="{target}"', "-o", 'poses.y_mm="0:1:1"', "-o",
                 "contact.n_points=200", "-o", "output.plot=false", "--allow-outside-output", "--quiet"])
    assert code == 0, capsys.readouterr().err
    assert (target / "summary.json").is_file()
    inside = main(["run", str(SCENE), "-o", 'output.dir="sub/dir"', "-o", 'poses.y_mm="0:1:1"', "-o",
                   "contact.n_points=200", "-o", "output.plot=false", "--quiet"])
    assert inside == 0 and (work / "sub" / "dir" / "summary.json").is_file()


def test_scene_files_are_data_no_eval_exec_pickle():
    """No eval/exec/pickle/yaml.load/shell in the package: a scene or profile is never executed."""
    bad = re.compile(r"\b(eval|exec)\s*\(|\bpickle\b|\bmarshal\b|yaml\.load\b|shell\s*=\s*True|os\.system\(|__import__\(")
    hits = []
    for path in (ROOT / "taichi_wr").rglob("*.py"):
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if bad.search(line.split("#")[0]):
                hits.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not hits, hits


def test_no_socket_listens_beyond_localhost():
    """The package opens no listening socket of its own (the rerun viewer is spawned with connect=False);
    the sweep's local Dask cluster listens on 127.0.0.1 only (checked on the running cluster in
    tests/test_sweep.py). socket.gethostname() (the sweep's lock file) opens nothing."""
    pat = re.compile(r"\bsocket\.(?!gethostname\(\))|\.bind\(|\.listen\(|serve_forever|0\.0\.0\.0|serve_grpc|serve_web")
    hits = [f"{p.relative_to(ROOT)}:{i}" for p in (ROOT / "taichi_wr").rglob("*.py")
            for i, ln in enumerate(p.read_text().splitlines(), 1) if pat.search(ln.split("#")[0])]
    assert not hits, hits


def test_every_random_choice_is_seeded():
    """Randomness only through np.random.default_rng(seed) with an explicit seed (no global state, no entropy)."""
    hits = []
    for path in (ROOT / "taichi_wr").rglob("*.py"):
        for i, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#")[0]
            if re.search(r"\bimport random\b|np\.random\.(?!default_rng)\w+|default_rng\(\s*\)|\btime\.time\(\).*seed", code):
                hits.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not hits, hits
    from taichi_wr.track.irregularities import IrregularityConfig, generate_channels  # noqa: PLC0415

    cfg = IrregularityConfig(source="german-high", seed=5)
    a, b = generate_channels(cfg, 50.0), generate_channels(cfg, 50.0)
    for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_warnings_are_not_silenced_by_the_readers():
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("error")
        read_miniprof(DATA / "right-wheel-v1-pre-dry.whl")

"""``taichi-wr assess RUN_DIR`` and the assessment in a dynamics run's summary.json; the
``[irregularities]`` scene table; Nadal's limit (docs/assessment.md, docs/irregularities.md)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from taichi_wr.assess import assess_columns, nadal_limit
from taichi_wr.cli import main
from taichi_wr.errors import ConfigError
from taichi_wr.scene import load_scene
from taichi_wr.sim.outputs import write_parquet_atomic

from test_assess import Q0, _synthetic_run

ROOT = Path(__file__).resolve().parent.parent


def test_nadal_limit_hand_computed():
    # tan 70 deg = 2.747477; (2.747477 - 0.3) / (1 + 0.3 * 2.747477) = 2.447477 / 1.824243 = 1.341640
    assert nadal_limit(math.radians(70.0), 0.3) == pytest.approx(1.341640, abs=1e-6)
    # tan 60 deg = 1.732051; (1.732051 - 0.36) / (1 + 0.36 * 1.732051) = 1.372051 / 1.623538 = 0.845099
    assert nadal_limit(math.radians(60.0), 0.36) == pytest.approx(0.845099, abs=1e-6)
    assert nadal_limit(math.radians(45.0), 0.0) == pytest.approx(1.0)


def _run_dir(tmp_path, **kw) -> Path:
    d = tmp_path / "run"
    d.mkdir()
    write_parquet_atomic(_synthetic_run(**kw), d / "timeseries.parquet")
    summary = {
        "name": "synthetic",
        "assessment_inputs": {
            "static_wheel_load_N": [Q0, Q0],
            "wheelset_station_offsets_m": [0.0, 0.0],
            "curve_section_m": [250.0, 350.0],
            "flange_angle_rad": math.radians(70.0),
            "friction_coefficient": 0.3,
        },
        "hunting_frequency_hz": 4.0,
    }
    (d / "summary.json").write_text(json.dumps(summary))
    return d


def test_assess_cli_writes_the_assessment_and_its_plot(tmp_path, capsys):
    d = _run_dir(tmp_path)
    assert main(["assess", str(d), "--all"]) == 0
    out = capsys.readouterr().out
    result = json.loads((d / "assessment.json").read_text())
    assert (d / "assessment.png").stat().st_size > 10_000
    assert result["pass"] is True and "PASS" in out
    # the same numbers as the library call on the same inputs
    from taichi_wr.assess import read_timeseries  # noqa: PLC0415

    expected = assess_columns(read_timeseries(d / "timeseries.parquet"), json.loads((d / "summary.json").read_text()))
    assert json.loads(json.dumps(expected)) == result
    assert result["settings"]["nadal_limit"] == pytest.approx(1.341640, abs=1e-6)
    names = [c["name"] for c in result["checks"]]
    assert "ws1_left Y/Q (2 m mean, 99.85 %) vs Nadal" in names and "ws1_left Y_qst" in names
    assert result["wheels"]["ws1_left"]["Y_over_Q_2m_p99.85"] == pytest.approx(0.3, abs=1e-3)
    assert len(out.splitlines()) >= len(names)


def test_assess_cli_reports_failed_checks(tmp_path, capsys):
    d = _run_dir(tmp_path, yq_flange=0.9)
    assert main(["assess", str(d), "--no-plot"]) == 0  # a failed assessment is a result, not an error
    out = capsys.readouterr().out
    assert "FAIL" in out and "ws1_left Y/Q (2 m mean, 99.85 %)" in out
    assert not (d / "assessment.png").exists()
    # Y/Q = 0.9 is under Nadal's 1.34: that check passes
    result = json.loads((d / "assessment.json").read_text())
    nadal = [c for c in result["checks"] if c["name"].endswith("vs Nadal") and c["name"].startswith("ws1_left")]
    assert nadal[0]["pass"] is True


def test_assess_cli_errors_are_one_line(tmp_path, capsys):
    assert main(["assess", str(tmp_path / "nowhere")]) == 2
    assert "taichi-wr: error:" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["assess", str(tmp_path / "empty")]) == 2
    assert "timeseries.parquet" in capsys.readouterr().err
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "timeseries.parquet").write_text("not parquet")
    assert main(["assess", str(bad)]) == 2
    assert "Parquet" in capsys.readouterr().err


def test_irregularities_table_in_a_scene_is_strict(tmp_path):
    scene = load_scene(ROOT / "scenes" / "crh2_r400_v80.toml",
                       ["irregularities.source=german-low", "irregularities.seed=4", "irregularities.scale=0.5"])
    assert scene.irregularities.source == "german-low" and scene.irregularities.seed == 4
    assert scene.irregularities.scale == 0.5
    assert load_scene(ROOT / "scenes" / "crh2_r400_v80.toml").irregularities.source == "none"  # default
    with pytest.raises(ConfigError, match="unknown key 'sead' in \\[irregularities\\]"):
        load_scene(ROOT / "scenes" / "crh2_r400_v80.toml", ["irregularities.sead=4"])
    with pytest.raises(ConfigError, match="irregularities.source"):
        load_scene(ROOT / "scenes" / "crh2_r400_v80.toml", ["irregularities.source=german"])
    with pytest.raises(ConfigError, match="irregularities.scale"):
        load_scene(ROOT / "scenes" / "crh2_r400_v80.toml", ["irregularities.scale=-1"])


def test_dynamics_run_with_irregularities_records_seed_and_assessment(tmp_path, capsys):
    """The R400 scene for 3 m with a German low-interference irregularity (seed 7, faded in from the
    leading wheelset's start at 20 m over 4 m: a start on displaced rails would hit them; see
    docs/irregularities.md): summary.json
    keeps its keys and adds "irregularities" (with the seed) and "assessment" (as taichi-wr assess
    on the run folder gives it); the irregularity and assessment plots are written."""
    out = tmp_path / "out"
    code = main(["run", str(ROOT / "scenes" / "crh2_r400_v100.toml"), "--out", str(out), "--quiet",
                 "-o", "simulation.distance_m=3.0", "-o", "contact.n_points=400",
                 "-o", "simulation.compare_single_point=false", "-o", "irregularities.source=german-low",
                 "-o", "irregularities.seed=7", "-o", "irregularities.fade_start_m=20",
                 "-o", "irregularities.fade_in_m=4"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads((out / "summary.json").read_text())
    for key in ("name", "job", "method", "wheels", "axles", "static_wheel_load_N", "route", "events", "files"):
        assert key in summary, key
    irr = summary["irregularities"]
    assert irr["source"] == "german-low" and irr["seed"] == 7 and irr["seeds"] == [7]
    assert 0.1 < irr["vertical_rms_mm"] < 5.0  # over the 24 m table of this short run
    assessment = summary["assessment"]
    assert assessment["evaluated"] is True and assessment["checks"]
    assert Path(summary["files"]["irregularity_png"]).is_file()
    assert Path(summary["files"]["assessment_png"]).is_file()
    assert "assessment (EN 14363 style" in captured.out
    assert main(["assess", str(out), "--no-plot"]) == 0
    again = json.loads((out / "assessment.json").read_text())
    assert again["checks"] == assessment["checks"]
    inputs = summary["assessment_inputs"]
    assert inputs["wheelset_station_offsets_m"] == pytest.approx([10.0, 7.5, -7.5, -10.0])
    assert inputs["curve_section_m"] == pytest.approx([110.0, 300.0])
    assert math.degrees(inputs["flange_angle_rad"]) == pytest.approx(70.0, abs=0.5)  # the LMA's flange
    assert np.isfinite(assessment["settings"]["nadal_limit"])


def test_derailment_at_the_start_on_irregular_track_prints_a_hint(tmp_path, capsys):
    """German high without a fade: the run starts from the equilibrium on perfect rails, the
    displaced rails lift a wheel past the derailment limit at the first step, and the CLI says why
    and which keys help (docs/irregularities.md, "Start on perfect track")."""
    from taichi_wr.dynamics import start_on_irregular_track_hint

    out = tmp_path / "out"
    main(["run", str(ROOT / "scenes" / "crh2_r400_v100.toml"), "--out", str(out), "--quiet",
          "-o", "simulation.distance_m=3.0", "-o", "simulation.compare_single_point=false",
          "-o", "simulation.track=rigid", "-o", "irregularities.source=german-high", "-o", "irregularities.seed=1"])
    captured = capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["events"][0]["status"] == "derailed" and summary["events"][0]["time_s"] < 0.01
    assert "hint: the run derailed within 50 ms of its start on irregular track" in captured.out
    assert "fade_start_m" in captured.out and "fade_in_m" in captured.out
    # no hint with a fade-in, on perfect track, or for a derailment later in the run
    assert start_on_irregular_track_hint(summary)
    faded = {**summary, "irregularities": {**summary["irregularities"], "fade_in_m": 20.0}}
    assert start_on_irregular_track_hint(faded) == ""
    assert start_on_irregular_track_hint({**summary, "irregularities": {"source": "none"}}) == ""
    late = {**summary, "events": [{**summary["events"][0], "time_s": 1.5}]}
    assert start_on_irregular_track_hint(late) == ""

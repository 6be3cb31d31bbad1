"""scripts/device_check.py (the accelerator check) runs end to end on the CPU and reports a pass.

On a GPU machine it is run as ``python scripts/device_check.py --arch cuda --json $OUT/check.json``;
here it runs small so that a broken script is found before device time is spent on it.
"""

from __future__ import annotations

import importlib.util
import json

from conftest import DATA

ROOT = DATA.parent.parent


def _load():
    spec = importlib.util.spec_from_file_location("device_check", ROOT / "scripts" / "device_check.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_device_check_runs_on_cpu_and_passes(tmp_path, capsys):
    out = tmp_path / "check.json"
    rc = _load().main(["--arch", "cpu", "--compare", "48", "--batches", "128", "--points", "300",
                       "--force-batches", "4", "--skip-fleet", "--json", str(out)])
    printed = capsys.readouterr().out
    assert rc == 0, printed
    report = json.loads(out.read_text())
    assert report["ok"] is True and report["arch"] == "cpu"
    (cmp_row,) = report["compare"]
    assert cmp_row["poses"] == 48 and cmp_row["integer_mismatches"] == 0 and cmp_row["flange_poses"] > 0
    assert report["forces_compare"][0]["contacts"] > 0
    assert [r["B"] for r in report["static"]] == [128] and report["static"][0]["poses_per_s"] > 0
    assert report["forces"][0]["B"] == 4
    assert "device check: PASS" in printed


def test_device_check_reports_an_unavailable_arch_with_status_2(monkeypatch, capsys):
    module = _load()
    from taichi_wr import _runtime
    from taichi_wr.errors import ConfigError

    def refuse(arch, **_kw):
        raise ConfigError("arch: CUDA was requested but is not available here (test)")

    monkeypatch.setattr(_runtime, "init", refuse)
    assert module.main(["--arch", "cuda"]) == 2
    assert "CUDA was requested" in capsys.readouterr().err

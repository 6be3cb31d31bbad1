"""The runtime module: lazy Taichi, explicit arch, clear errors."""

from __future__ import annotations

import subprocess
import sys

import pytest

from taichi_wr import _runtime
from taichi_wr.errors import ConfigError


def test_importing_the_package_does_not_start_or_import_taichi():
    code = (
        "import sys, taichi_wr, taichi_wr.geometry, taichi_wr.profiles, taichi_wr.layout, taichi_wr.mechanics, "
        "taichi_wr.conicity, taichi_wr.scene, taichi_wr.cli, taichi_wr.study; "
        "assert 'taichi' not in sys.modules, sorted(m for m in sys.modules if m.startswith('taichi'))"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_init_is_idempotent_and_refuses_to_switch_arch():
    arch = _runtime.current_arch()
    assert arch in ("cpu", "cuda")
    assert _runtime.init(arch) == arch
    other = "cuda" if arch == "cpu" else "cpu"
    with pytest.raises(ConfigError, match="already runs on"):
        _runtime.init(other)


def test_unknown_arch_is_rejected_and_gpu_is_never_offered():
    for bad in ("gpu", "opengl", "metal", "vulkan", ""):
        with pytest.raises(ConfigError, match="arch"):
            _runtime.init(bad)

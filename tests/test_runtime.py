"""The runtime module: lazy Taichi, explicit arch, clear errors."""

# No "from __future__ import annotations": a kernel below needs its annotations as objects.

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


def test_prepared_launch_replays_the_ordinary_launch():
    """_runtime.prepare_launch: the replayed launch reads the bound arrays' new contents (NumPy
    arrays and an argpack of Taichi ndarrays) like an ordinary call; a non-contiguous array takes
    the ordinary call (and its error)."""
    import numpy as np

    _runtime.init("cpu")
    ti = _runtime.ti()
    pack_type = ti.types.argpack(a=ti.types.ndarray(dtype=ti.f64, ndim=1), b=ti.types.ndarray(dtype=ti.f64, ndim=1))

    @ti.kernel
    def affine(pack: pack_type, x: ti.types.ndarray(dtype=ti.f64, ndim=1), y: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for i in range(x.shape[0]):
            y[i] = 2.0 * x[i] + pack.a[i] * pack.b[i]

    a = ti.ndarray(ti.f64, 5)
    b = ti.ndarray(ti.f64, 5)
    a.from_numpy(np.arange(5.0))
    b.from_numpy(np.full(5, 10.0))
    pack = pack_type(a=a, b=b)
    x = np.arange(5.0)
    y = np.zeros(5)
    launch = _runtime.prepare_launch(affine, pack, x, y)
    assert isinstance(launch, _runtime.PreparedLaunch)
    np.testing.assert_array_equal(y, 2 * np.arange(5.0) + 10 * np.arange(5.0))  # the preparing launch
    for k in range(3):
        x[:] = 7.0 + k
        b.from_numpy(np.full(5, float(k)))
        launch()
        np.testing.assert_array_equal(y, 2 * x + k * np.arange(5.0))
    with pytest.raises(ValueError, match="contiguous"):  # Taichi's own error, from the ordinary call
        _runtime.prepare_launch(affine, pack, x, np.zeros(10)[::2])


def test_lazy_launch_is_ordinary_first_then_prepared():
    """_runtime.LazyLaunch: an ordinary launch on the first call, the prepared one from the second."""
    import numpy as np

    _runtime.init("cpu")
    ti = _runtime.ti()

    @ti.kernel
    def double(x: ti.types.ndarray(dtype=ti.f64, ndim=1), y: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for i in range(x.shape[0]):
            y[i] = 2.0 * x[i]

    x = np.arange(3.0)
    y = np.zeros(3)
    launch = _runtime.LazyLaunch(double, (x, y))
    for k in range(4):
        x[:] = k + np.arange(3.0)
        launch()
        np.testing.assert_array_equal(y, 2 * x)
        assert (launch.prepared is None) == (k == 0)
    assert isinstance(launch.prepared, _runtime.PreparedLaunch)

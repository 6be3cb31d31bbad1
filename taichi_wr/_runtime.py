"""The one place that owns the Taichi runtime.

Every other module calls :func:`ensure_initialized` before it allocates a field or launches a
kernel; importing :mod:`taichi_wr` does not start Taichi. Only CPU and CUDA are offered:
``ti.gpu`` probes OpenGL, which segfaults on headless machines, and Metal/Vulkan lack reliable
f64. Geometry needs f64 (the first-contact tolerance is 1e-9 m on coordinates of order 1 m).

Keeping Taichi behind this module means a move to another backend (e.g. the ``quadrants`` fork)
touches this file and the kernel modules only.
"""

from __future__ import annotations

import os
import threading

from taichi_wr.errors import ConfigError

_ARCHS = ("cpu", "cuda")
_lock = threading.Lock()
_state: dict[str, object] = {"arch": None}


def _import_taichi():
    import taichi as ti  # noqa: PLC0415 - deliberately lazy: importing the package must stay cheap

    return ti


def init(arch: str = "cpu", *, offline_cache_dir: str | None = None, debug: bool = False) -> str:
    """Start Taichi on ``arch`` ("cpu" or "cuda") with f64 defaults; return the arch in use.

    Calling it again with the same arch is a no-op; asking for a different arch after Taichi is
    running raises :class:`ConfigError` (fields and compiled kernels belong to one runtime).
    CUDA is requested with ``enable_fallback=False`` so a CUDA run never silently tests the CPU.
    """
    arch = str(arch).lower()
    if arch not in _ARCHS:
        raise ConfigError(f"arch: expected one of {', '.join(_ARCHS)}, got {arch!r}")
    with _lock:
        current = _state["arch"]
        if current is not None:
            if current != arch:
                raise ConfigError(
                    f"arch: Taichi already runs on {current!r}; cannot switch to {arch!r} in one process"
                )
            return arch
        ti = _import_taichi()
        kwargs = dict(
            default_fp=ti.f64,
            default_ip=ti.i32,
            fast_math=False,
            debug=debug,
            log_level=ti.WARN,
        )
        cache = offline_cache_dir or os.environ.get("TAICHI_WR_CACHE")
        if cache:
            kwargs["offline_cache"] = True
            kwargs["offline_cache_file_path"] = cache
        if arch == "cuda":
            try:
                ti.init(arch=ti.cuda, enable_fallback=False, **kwargs)
            except Exception as exc:  # Taichi raises RuntimeError with no CUDA device/driver
                raise ConfigError(f"arch: CUDA was requested but is not available here ({exc})") from None
        else:
            # make_cpu_multithreading_loop=False with block_dim=1 on a kernel's outer loop spreads a
            # loop of few iterations (a few vehicles) over the cores; taichi 1.7.4 otherwise runs a
            # parallel loop of <= 512 iterations on one thread (measured: 2 and 8 worlds of the time
            # loop 1.4x and 2.0x the throughput; the static solve at B = 8192 unchanged).
            ti.init(arch=ti.cpu, make_cpu_multithreading_loop=False, **kwargs)
        _state["arch"] = arch
        return arch


def ensure_initialized() -> str:
    """Start Taichi with the default arch (env ``TAICHI_WR_ARCH``, else "cpu") if not yet running."""
    if _state["arch"] is None:
        return init(os.environ.get("TAICHI_WR_ARCH", "cpu"))
    return str(_state["arch"])


def current_arch() -> str | None:
    """The arch Taichi runs on, or None if this process has not started it."""
    return _state["arch"]  # type: ignore[return-value]


def ti():
    """The taichi module, for kernel modules (``ti = _runtime.ti()`` at import is fine: no init)."""
    return _import_taichi()


class _RecordingContext:
    """A kernel launch context that records every argument setter called on it (and forwards it)."""

    def __init__(self, ctx):
        self._ctx = ctx
        self.calls: list[tuple[str, tuple]] = []

    def __getattr__(self, name):
        target = getattr(self._ctx, name)
        if not name.startswith("set_arg"):
            return target

        def record(*args):
            self.calls.append((name, args))
            return target(*args)

        return record


class _RecordingKernel:
    """The compiled kernel, handing out a recording launch context."""

    def __init__(self, kernel_cpp):
        self.kernel_cpp = kernel_cpp
        self.context: _RecordingContext | None = None

    def make_launch_context(self):
        self.context = _RecordingContext(self.kernel_cpp.make_launch_context())
        return self.context


class _RecordingProgram:
    """The runtime's program, unwrapping the recording kernel and context and keeping the compiled
    kernel data of the launch."""

    def __init__(self, prog):
        self._prog = prog
        self.compiled = None
        self.launched = False

    def __getattr__(self, name):
        return getattr(self._prog, name)

    def compile_kernel(self, config, caps, kernel):
        if isinstance(kernel, _RecordingKernel):
            kernel = kernel.kernel_cpp
        self.compiled = self._prog.compile_kernel(config, caps, kernel)
        return self.compiled

    def launch_kernel(self, compiled, ctx):
        if isinstance(ctx, _RecordingContext):
            ctx = ctx._ctx
        result = self._prog.launch_kernel(compiled, ctx)
        self.launched = True
        return result


class PreparedLaunch:
    """A kernel bound to fixed argument objects, relaunched without Taichi's per-call Python work.

    Taichi 1.7.4 spends about 0.2-0.3 ms of Python per launch of a kernel with a dozen array
    arguments (the template-mapper lookup, type checks and one setter per array, argpack members
    included) -- more than the forces kernel itself computes at B = 4. A prepared launch makes one
    ordinary call that records the launch context's argument setters, then each call replays them
    on a fresh context and launches the compiled kernel (measured: ~40 us instead of ~210 us for a
    three-argument kernel with an argpack). It is the same launch as an ordinary call with the same
    argument objects, so the arrays must stay alive and keep their shapes and addresses: the
    caller writes new inputs into them in place. Only where the ordinary call takes no side path:
    CPU arch, C-contiguous NumPy arrays (no copy-back callbacks), a kernel with no return value
    and no print. Elsewhere (CUDA, where external arrays are staged per launch, or any surprise in
    Taichi's internals) :func:`prepare_launch` returns a plain call of the kernel.

    This relies on Taichi 1.7.4's ``Kernel.launch_kernel`` (kernel_impl.py): the one place that
    knows it, next to :func:`init`. Tests compare the replayed launch with ordinary calls.
    """

    def __init__(self, kernel_cpp, compiled, calls, args):
        self._args = args  # keeps the arrays whose addresses the recorded setters hold alive
        self._kernel_cpp = kernel_cpp
        self._compiled = compiled
        self._calls = calls
        self._prog = _import_taichi().lang.impl.get_runtime().prog

    def __call__(self) -> None:
        ctx = self._kernel_cpp.make_launch_context()
        for name, args in self._calls:
            getattr(ctx, name)(*args)
        self._prog.launch_kernel(self._compiled, ctx)


def prepare_launch(kernel, *args):
    """A callable that launches ``kernel(*args)`` again and again (PreparedLaunch, or a plain
    call where a prepared launch does not apply). Launches the kernel once now (compiling it if
    needed): that launch is the caller's current call."""
    import numpy as np  # noqa: PLC0415

    ti_mod = _import_taichi()
    plain = lambda: kernel(*args)  # noqa: E731
    primal = getattr(kernel, "_primal", None)
    arrays_ok = all(a.flags.c_contiguous for a in args if isinstance(a, np.ndarray))
    if (_state["arch"] != "cpu" or primal is None or not arrays_ok or ti_mod.__version__ != (1, 7, 4)
            or primal.return_type is not None or getattr(primal, "has_print", False)):
        kernel(*args)
        return plain
    runtime = ti_mod.lang.impl.get_runtime()
    prog = runtime.prog
    recorder = _RecordingProgram(prog)
    try:
        key = primal.ensure_compiled(*args)
        recording = _RecordingKernel(primal.compiled_kernels[key])
        runtime.prog = recorder
        try:
            primal.launch_kernel(recording, *args)
        finally:
            runtime.prog = prog
    except Exception:  # noqa: BLE001 - Taichi's internals differ from 1.7.4's: take the ordinary call
        if recorder.launched:
            return plain
        kernel(*args)
        return plain
    if recording.context is None or recorder.compiled is None or not recorder.launched:
        if not recorder.launched:
            kernel(*args)
        return plain
    return PreparedLaunch(recording.kernel_cpp, recorder.compiled, recording.context.calls, args)


class LazyLaunch:
    """``kernel(*args)`` on fixed argument objects: the first call an ordinary launch (a one-off
    user pays no preparation), the second prepares (:func:`prepare_launch`, whose recording launch
    is that call's), later calls replay the prepared launch."""

    def __init__(self, kernel, args: tuple):
        self._kernel = kernel
        self._args = args
        self._calls = 0
        self.prepared = None

    def __call__(self) -> None:
        if self.prepared is not None:
            self.prepared()
        elif self._calls == 0:
            self._calls = 1
            self._kernel(*self._args)
        else:
            self.prepared = prepare_launch(self._kernel, *self._args)

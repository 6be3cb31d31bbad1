"""Test harness: one Taichi runtime per session, on the arch given by --arch (default cpu)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"


def pytest_addoption(parser):
    parser.addoption(
        "--arch",
        default=os.environ.get("TI_ARCH", "cpu"),
        choices=("cpu", "cuda"),
        help="Taichi arch for kernel tests (never 'gpu': it segfaults on headless machines)",
    )


@pytest.fixture(scope="session", autouse=True)
def taichi_runtime(request):
    """Start Taichi once (f64, no fast math); kernels compiled by one test are reused by the next."""
    from taichi_wr import _runtime

    cache = Path(__file__).resolve().parent.parent / ".ti_cache"
    return _runtime.init(request.config.getoption("--arch"), offline_cache_dir=str(cache))


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return DATA


# Property-based tests (hypothesis): a bounded "ci" profile by default, a long one on request.
# TAICHI_WR_FUZZ=long (or --hypothesis-profile=long) runs 10x the examples; see docs/failure_modes.md.
try:
    from datetime import timedelta

    from hypothesis import HealthCheck, settings

    # deadline: a hang (or a quadratic blow-up) fails the example; hypothesis re-runs a slow example
    # before reporting it, so a noisy shared machine does not make it flaky.
    _FUZZ_COMMON = dict(deadline=timedelta(seconds=20), derandomize=False, print_blob=True,
                        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                               HealthCheck.data_too_large])
    settings.register_profile("ci", max_examples=60, **_FUZZ_COMMON)
    settings.register_profile("long", max_examples=600, **_FUZZ_COMMON)
    settings.load_profile("long" if os.environ.get("TAICHI_WR_FUZZ", "").lower() == "long" else "ci")
except ImportError:  # pragma: no cover - hypothesis is in the test extra; the fuzz tests skip without it
    pass


def fuzz_long() -> bool:
    """Whether the long fuzz / envelope profile was asked for (TAICHI_WR_FUZZ=long)."""
    return os.environ.get("TAICHI_WR_FUZZ", "").lower() == "long"

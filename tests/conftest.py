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

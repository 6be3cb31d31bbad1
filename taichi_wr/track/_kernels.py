"""Taichi lookup of the route table (:func:`taichi_wr.track.route.route_table`).

:func:`route_sample` is a ``@ti.func`` for the fused time-loop kernel: the table is a Taichi field or
ndarray of shape (N, 4) passed as a template argument, ``ds`` its node spacing. Single exit, no
allocation. :func:`route_sample_array` is a test/diagnostic wrapper over a batch of distances.

No ``from __future__ import annotations`` here: Taichi reads the kernel annotations as objects.
"""

import numpy as np
import taichi as ti

from taichi_wr import _runtime
from taichi_wr.errors import ConfigError

vec4 = ti.types.vector(4, ti.f64)


@ti.func
def route_sample(table: ti.template(), r: ti.i32, ds, s):
    """[curvature, cant angle, dcant/ds, dcurvature/ds] of route r at distance s (vec4, f64).

    table: (R, N, 4), one table per route (a fleet's worlds read row w % R); routes shorter than N
    rows are padded with their last row (route_tables), which is what the clamping does anyway.

    Columns 0-1: linear interpolation between the nodes (clamped: constant beyond both ends).
    Columns 2-3: the cell's constant rate, 0 for s < 0 or s >= (N - 1) ds. Exact (to rounding) for
    the piecewise-linear route when its segment boundaries are nodes (route_table checks this).
    At a boundary itself the rate is the cell to the right of floor(s / ds), which rounding of
    s / ds may move by one cell: rates are one-sided there, as any piecewise-constant rate is.
    """
    # Model: table (R, N, 4) rows at s_i = i ds, ds [m]; r the route
    # Data in: s [m]
    n = table.shape[1]
    x = s / ds
    xc = ti.min(ti.max(x, 0.0), ti.cast(n - 1, ti.f64))
    i = ti.min(ti.cast(ti.floor(xc), ti.i32), n - 2)
    t = xc - ti.cast(i, ti.f64)
    kappa = table[r, i, 0] + t * (table[r, i + 1, 0] - table[r, i, 0])
    cant = table[r, i, 1] + t * (table[r, i + 1, 1] - table[r, i, 1])
    dcant = 0.0
    dkappa = 0.0
    if x >= 0.0 and x < ti.cast(n - 1, ti.f64):
        dcant = table[r, i, 2]
        dkappa = table[r, i, 3]
    # Data out: vec4
    return vec4(kappa, cant, dcant, dkappa)


@ti.kernel
def _route_sample_kernel(
    # Model
    table: ti.types.ndarray(dtype=ti.f64, ndim=3),
    ds: ti.f64,
    # Data in
    s: ti.types.ndarray(dtype=ti.f64, ndim=1),
    row: ti.types.ndarray(dtype=ti.i32, ndim=1),
    # Data out
    out: ti.types.ndarray(dtype=ti.f64, ndim=2),
):
    for k in range(s.shape[0]):
        r = route_sample(table, row[k] % table.shape[0], ds, s[k])
        for c in ti.static(range(4)):
            out[k, c] = r[c]


def route_sample_array(table, ds, s, route=0) -> np.ndarray:
    """:func:`route_sample` at every element of ``s``; returns shape s.shape + (4,).

    table: (N, 4) or (R, N, 4); route: the route index (modulo R), a scalar or an array like s.
    """
    _runtime.ensure_initialized()
    table = np.ascontiguousarray(table, dtype=np.float64)
    if table.ndim == 2:
        table = table[None]
    if table.ndim != 3 or table.shape[2] != 4 or table.shape[1] < 2 or table.shape[0] < 1:
        raise ConfigError(f"route table: expected shape (N >= 2, 4) or (R, N >= 2, 4), got {table.shape}")
    s = np.asarray(s, dtype=np.float64)
    flat = np.ascontiguousarray(s.reshape(-1))
    rows = np.ascontiguousarray(np.broadcast_to(np.asarray(route, dtype=np.int32), s.shape).reshape(-1))
    out = np.zeros((flat.shape[0], 4))
    _route_sample_kernel(table, float(ds), flat, rows, out)
    return out.reshape(s.shape + (4,))


__all__ = ["route_sample", "route_sample_array", "vec4"]

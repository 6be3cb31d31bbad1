"""Track geometry along the route: curvature and cant of a tangent - clothoid - arc - clothoid - tangent.

NumPy functions live in :mod:`.route`; the Taichi lookup (``@ti.func route_sample``) lives in
:mod:`._kernels`, which is imported lazily (importing this package does not import Taichi).
See docs/timeloop.md, "Route".
"""

from __future__ import annotations

from taichi_wr.track.route import (
    G,
    ROUTE_TABLE_DS,
    Route,
    RouteConfig,
    equilibrium_cant_mm,
    equilibrium_speed_kmh,
    route_sample_taichi,
    route_table,
    route_tables,
    unbalanced_acceleration,
)

__all__ = [
    "G",
    "ROUTE_TABLE_DS",
    "Route",
    "RouteConfig",
    "equilibrium_cant_mm",
    "equilibrium_speed_kmh",
    "route_sample_taichi",
    "route_table",
    "route_tables",
    "unbalanced_acceleration",
]

"""The default rerun blueprint sent with a recording (rerun.blueprint, 0.46).

For one logger without a root (``default_blueprint()``), four tabs:

* **overview**: the 3-D scene (``/world``) beside time series of Q, Y and Y/Q of all 8 wheels and
  the event log;
* **profiles**: a 4 x 2 grid of profile views, one per wheel (``/profiles/wheelset{a}/{side}``);
* **contacts**: per wheel, the normal forces of its 4 contact slots and the two-point indicator;
* **motion**: wheelset lateral displacement, yaw, roll, SumY, and the carbody and bogie motion.

For a run of ``taichi-wr run`` with both methods (``default_blueprint(("multi_point",
"single_point"))``): first a **comparison** tab (the paper's Figs 16-21 live: the two 3-D scenes, and
per wheel of the leading wheelset the normal forces and the contact positions on the wheel, the
multi-point method beside the single-point one, on one time cursor), then the four tabs above for
each method, grouped in one tab per method.

The time panel opens on the ``sim_time`` timeline.
"""

from __future__ import annotations

import rerun.blueprint as rrb

from taichi_wr.types import MAX_CONTACTS
from taichi_wr.viewer.base import N_SIDES, N_WHEELSETS
from taichi_wr.viewer.rerun_logger import BODY_NAMES, SIDE_NAMES, check_root, contact_path, wheel_path

_WHEELS = [(a, s) for a in range(N_WHEELSETS) for s in range(N_SIDES)]
#: People's names of the roots that ``taichi-wr run`` uses.
ROOT_LABELS = {"multi_point": "multi-point", "single_point": "single-point"}


def _series(name: str, paths: list[str]) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(name=name, origin="/", contents=[f"+ /{p}" for p in paths])


def _tabs(root: str = "", label: str = "") -> list:
    """The overview, profiles, contacts and motion containers of one logger's tree under ``root``."""
    pre = f"{root}/" if root else ""
    tag = f"{label}: " if label else ""
    overview = rrb.Horizontal(
        rrb.Vertical(
            rrb.Spatial3DView(name=f"{tag}3-D scene", origin=f"/{pre}world"),
            rrb.TextLogView(name=f"{tag}events", origin=f"/{pre}events"),
            row_shares=[4, 1],
        ),
        rrb.Vertical(
            _series(f"{tag}Q per wheel [N]", [f"{pre}{wheel_path(a, s)}/Q" for a, s in _WHEELS]),
            _series(f"{tag}Y per wheel [N]", [f"{pre}{wheel_path(a, s)}/Y" for a, s in _WHEELS]),
            _series(f"{tag}Y/Q per wheel", [f"{pre}{wheel_path(a, s)}/Y_over_Q" for a, s in _WHEELS]),
        ),
        column_shares=[3, 2],
        name="overview",
    )
    profiles = rrb.Grid(
        *[
            rrb.Spatial2DView(name=f"{tag}profile {wheel_path(a, s)}", origin=f"/{pre}profiles/{wheel_path(a, s)}")
            for a, s in _WHEELS
        ],
        grid_columns=2,
        name="profiles",
    )
    contacts = rrb.Grid(
        *[
            _series(
                f"{tag}{wheel_path(a, s)} normal forces [N]",
                [f"{pre}{contact_path(a, s, k)}/normal_force" for k in range(MAX_CONTACTS)],
            )
            for a, s in _WHEELS
        ],
        _series(f"{tag}two-point contact [0/1]", [f"{pre}{wheel_path(a, s)}/two_point" for a, s in _WHEELS]),
        grid_columns=3,
        name="contacts",
    )
    motion = rrb.Grid(
        _series(f"{tag}wheelset lateral [mm]", [f"{pre}wheelset{a + 1}/lateral" for a in range(N_WHEELSETS)]),
        _series(f"{tag}wheelset yaw [mrad]", [f"{pre}wheelset{a + 1}/yaw" for a in range(N_WHEELSETS)]),
        _series(f"{tag}wheelset roll [mrad]", [f"{pre}wheelset{a + 1}/roll" for a in range(N_WHEELSETS)]),
        _series(f"{tag}SumY per axle [N]", [f"{pre}wheelset{a + 1}/sum_Y" for a in range(N_WHEELSETS)]),
        _series(f"{tag}carbody and bogies [mm]", [f"{pre}{b}/displacement" for b in BODY_NAMES]),
        _series(f"{tag}carbody and bogies [mrad]", [f"{pre}{b}/rotation" for b in BODY_NAMES]),
        grid_columns=2,
        name="motion",
    )
    return [overview, profiles, contacts, motion]


def _comparison(roots: list[str]) -> rrb.Container:
    """The two methods side by side: 3-D scenes, then per wheel of wheelset 1 the normal forces
    (Figs 16-19) and the contact positions on the wheel (Figs 20-21), one column per method."""
    labels = [ROOT_LABELS.get(r, r) for r in roots]
    scenes = rrb.Horizontal(*[rrb.Spatial3DView(name=f"{lab}: 3-D scene", origin=f"/{r}/world")
                              for r, lab in zip(roots, labels)])
    cells = []
    for s in range(N_SIDES):
        for what, leaf in (("normal forces [N]", "normal_force"), ("position on the wheel [mm]", "position_on_wheel")):
            for r, lab in zip(roots, labels):
                paths = [f"{r}/{contact_path(0, s, k)}/{leaf}" for k in range(MAX_CONTACTS)]
                cells.append(_series(f"{lab}: wheelset1 {SIDE_NAMES[s]} {what}", paths))
    return rrb.Vertical(scenes, rrb.Grid(*cells, grid_columns=len(roots)), row_shares=[2, 5], name="comparison")


def default_blueprint(roots=None, *, active_tab: int = 0, inner_tab: int = 0) -> rrb.Blueprint:
    """The blueprint of docs/viewer.md: for the logger without a root (``roots=None``), or for
    loggers under the given roots (e.g. ``("multi_point", "single_point")``). ``active_tab`` (and,
    within a method's tab, ``inner_tab``) choose the tab it opens on (0: the first; the others are
    for scripts/check_viewer.py's screenshots)."""
    if not roots:
        tabs = _tabs()
    else:
        roots = [check_root(r) for r in roots]
        tabs = [_comparison(roots)] if len(roots) > 1 else []
        for r in roots:
            label = ROOT_LABELS.get(r, r)
            inner = _tabs(r, label)
            if len(roots) > 1:
                tabs.append(rrb.Tabs(*inner, name=label, active_tab=inner_tab))
            else:
                tabs.extend(inner)
    return rrb.Blueprint(
        rrb.Tabs(*tabs, active_tab=active_tab),
        rrb.TimePanel(timeline="sim_time"),
        collapse_panels=False,
    )

"""A rerun recording of a static geometry study: one pose per step of the lateral-shift timeline.

``taichi-wr run`` of a geometry scene (``DIR/run.rrd`` by default) and ``taichi-wr geometry
--rrd FILE`` log every solved pose of the grid. Timelines: ``lateral_shift_um`` (the wheelset's
lateral displacement y as an integer sequence of micrometres; rerun has no float timeline) and
``pose`` (the 0-based pose index of the CSV). Poses of different yaw angles go under their own root,
``yaw_{value}mrad`` (e.g. ``yaw_0mrad``, ``yaw_17.45mrad``), so that each yaw has its own y sweep:

* ``{yaw}/{left,right}/contact{1..4}/position_on_wheel``, ``.../position_on_rail`` [mm, file
  coordinates], ``.../contact_angle`` [mrad], ``.../rolling_radius`` [mm]: NaN where the slot is empty;
* ``{yaw}/{left,right}/n_contacts``; ``{yaw}/roll`` [mrad], ``{yaw}/dz`` [mm], ``{yaw}/delta_r`` [mm];
* ``{yaw}/profiles/{left,right}/rail`` (static), ``.../wheel`` (the outline, moved to the pose's y,
  height and roll), ``.../contacts``: the cross-section in mm seen from behind (as the dynamics
  profile views);
* ``{yaw}/distance/{left,right}/function``: the distance function of the paper's Figs 10-11, the
  gap of every wheel point above its minimum against the track y (mm; up = larger gap, shown up to
  :data:`DISTANCE_CAP_MM`), with ``.../contacts`` at the contacts' gaps;
* ``events``: one text entry per pose the solver did not solve (its status).

The module imports rerun; the study (``taichi_wr.study.run_geometry``) imports it only when asked.
"""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from taichi_wr.types import MAX_CONTACTS
from taichi_wr.viewer.rerun_logger import POINT_RADIUS_2D, SIDE_NAMES, contact_color, wheel_color
from taichi_wr.viewer.run_log import profile_outlines

#: Gaps above this are cut from the drawn distance function [mm] (the flange region's gaps are
#: tens of mm; the contacts are where it touches 0).
DISTANCE_CAP_MM = 5.0
#: Points of each wheel's distance function drawn per pose (subsampled from the n wheel points).
DISTANCE_POINTS = 400
TIMELINE = "lateral_shift_um"


def yaw_root(yaw_rad: float) -> str:
    """Entity root of the poses at one yaw angle: ``yaw_17.45mrad``."""
    value = round(float(yaw_rad) * 1e3, 6)
    text = f"{value:g}" if value != 0 else "0"
    return f"yaw_{text}mrad"


def _indexes(y_m: np.ndarray, pose: np.ndarray) -> list:
    return [rr.TimeColumn(TIMELINE, sequence=np.round(np.asarray(y_m) * 1e6).astype(np.int64)),
            rr.TimeColumn("pose", sequence=np.asarray(pose, dtype=np.int64))]


def _scalars(rec, path: str, idx, values: np.ndarray) -> None:
    rec.send_columns(path, indexes=idx, columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))


def geometry_blueprint(roots: list[str], *, active_tab: int = 0) -> rrb.Blueprint:
    """One tab per yaw: the two profile views and distance functions beside the contact positions,
    Delta-r and roll along the lateral shift."""
    tabs = []
    for r in roots:
        views = rrb.Grid(
            *[rrb.Spatial2DView(name=f"{r} {s} profile", origin=f"/{r}/profiles/{s}") for s in SIDE_NAMES],
            *[rrb.Spatial2DView(name=f"{r} {s} distance function", origin=f"/{r}/distance/{s}") for s in SIDE_NAMES],
            grid_columns=2,
        )
        series = rrb.Vertical(
            *[rrb.TimeSeriesView(name=f"{r} {s}: position on the wheel [mm]", origin="/",
                                 contents=[f"+ /{r}/{s}/contact{k + 1}/position_on_wheel" for k in range(MAX_CONTACTS)])
              for s in SIDE_NAMES],
            rrb.TimeSeriesView(name=f"{r}: Delta-r [mm], roll [mrad]", origin="/",
                               contents=[f"+ /{r}/delta_r", f"+ /{r}/roll"]),
        )
        tabs.append(rrb.Horizontal(views, series, column_shares=[3, 2], name=r))
    tabs.append(rrb.TextLogView(name="events", origin="/events"))
    return rrb.Blueprint(rrb.Tabs(*tabs, active_tab=active_tab), rrb.TimePanel(timeline=TIMELINE), collapse_panels=False)


def log_geometry_study(rec: rr.RecordingStream, res, model) -> list[str]:
    """Log a :class:`StaticContactResult` (with ``distance`` where solved with return_distance)
    into ``rec``; returns the yaw roots used (see the module docstring)."""
    rails, wheels = profile_outlines(model)
    r0 = float(model.layout.r0_mean)
    roots = []
    y_all = np.asarray(res.y)
    pose_all = np.arange(len(y_all))
    for yaw in np.unique(res.yaw):
        root = yaw_root(yaw)
        roots.append(root)
        sel = np.flatnonzero(res.yaw == yaw)
        sel = sel[np.argsort(y_all[sel], kind="stable")]
        idx = _indexes(y_all[sel], pose_all[sel])
        valid = res.valid[sel]  # (P, 2, C)
        _scalars(rec, f"{root}/roll", idx, res.roll[sel] * 1e3)
        _scalars(rec, f"{root}/dz", idx, res.dz[sel] * 1e3)
        _scalars(rec, f"{root}/delta_r", idx, res.delta_r[sel] * 1e3)
        rec.log(f"{root}/roll", rr.SeriesLines(names=["roll [mrad]"]), static=True)
        rec.log(f"{root}/delta_r", rr.SeriesLines(names=["Delta-r [mm]"]), static=True)
        for k, side in enumerate(SIDE_NAMES):
            _scalars(rec, f"{root}/{side}/n_contacts", idx, res.n_contacts[sel, k])
            u = res.contact["wheel_u"][sel, k]
            fields = (
                ("position_on_wheel", model.wheel_lateral_mm(k, u)),
                ("position_on_rail", model.rail_lateral_mm(k, res.contact["rail_q"][sel, k], res.contact["rail_z"][sel, k])),
                ("contact_angle", res.contact["contact_angle"][sel, k] * 1e3),
                ("rolling_radius", res.contact["rolling_radius"][sel, k] * 1e3),
            )
            for c in range(MAX_CONTACTS):
                if not valid[:, k, c].any():
                    continue
                col = contact_color(0, k, c)
                for leaf, values in fields:
                    path = f"{root}/{side}/contact{c + 1}/{leaf}"
                    rec.log(path, rr.SeriesLines(names=[f"{side} contact{c + 1} {leaf}"], colors=[col]), static=True)
                    _scalars(rec, path, idx, np.where(valid[:, k, c], values[:, c], np.nan))
            # profile view: static rail, the wheel outline moved to the pose, the contacts
            base = f"{root}/profiles/{side}"
            rec.log(f"{base}/rail", rr.LineStrips2D([-1e3 * rails[k]], colors=[(90, 90, 90)]), static=True)
            rel = wheels[k] - np.array([0.0, r0])
            rec.log(f"{base}/wheel", rr.LineStrips2D([-1e3 * rel], colors=[wheel_color(0, k)]), static=True)
            n = len(sel)
            tr = np.c_[-1e3 * res.y[sel], -1e3 * (r0 + res.dz[sel]), np.zeros(n)]
            quat = np.zeros((n, 4))
            quat[:, 2] = np.sin(0.5 * res.roll[sel])
            quat[:, 3] = np.cos(0.5 * res.roll[sel])
            rec.send_columns(f"{base}/wheel", indexes=idx, columns=rr.Transform3D.columns(translation=tr, quaternion=quat))
            pts = np.stack([-1e3 * res.contact["y"][sel, k], -1e3 * res.contact["z"][sel, k]], axis=-1)  # (P, C, 2)
            colors = np.array([contact_color(0, k, c) for c in range(MAX_CONTACTS)], dtype=np.uint8)
            v = valid[:, k]
            rec.log(f"{base}/contacts", rr.Points2D.from_fields(radii=[POINT_RADIUS_2D]), static=True)
            rec.send_columns(f"{base}/contacts", indexes=idx, columns=rr.Points2D.columns(
                positions=pts[v], colors=colors[np.nonzero(v)[1]]).partition(lengths=v.sum(axis=1)))
            if res.distance is not None:
                _log_distance(rec, f"{root}/distance/{side}", idx, res, sel, k, v, colors)
    bad = np.flatnonzero(res.status != 0)
    if bad.size:
        from taichi_wr.types import Status  # noqa: PLC0415

        text = [f"pose {i}: y = {res.y[i] * 1e3:.3f} mm, yaw = {res.yaw[i] * 1e3:.3f} mrad: "
                f"{Status(int(res.status[i])).text}" for i in bad]
        rec.send_columns("events", indexes=_indexes(res.y[bad], bad),
                         columns=rr.TextLog.columns(text=text, level=["WARN"] * len(text)))
    return roots


def _log_distance(rec, path, idx, res, sel, k, v, colors) -> None:
    """The distance function of each pose as one line strip, gaps capped at DISTANCE_CAP_MM."""
    gap = res.distance[sel, k] * 1e3  # (P, n) [mm] above the minimum
    yy = res.distance_y[sel, k] * -1e3  # screen x = -y [mm]
    n = gap.shape[1]
    j = np.unique(np.linspace(0, n - 1, min(n, DISTANCE_POINTS)).round().astype(np.int64))
    gap, yy = gap[:, j], yy[:, j]
    strips = []
    for p in range(gap.shape[0]):
        keep = np.isfinite(gap[p]) & (gap[p] <= DISTANCE_CAP_MM)
        strips.append(np.c_[yy[p, keep], -gap[p, keep]])
    rec.log(f"{path}/function", rr.LineStrips2D.from_fields(colors=[wheel_color(0, k)], radii=[0.05]), static=True)
    rec.send_columns(f"{path}/function", indexes=idx,
                     columns=rr.LineStrips2D.columns(strips=strips).partition(lengths=np.ones(len(strips), dtype=np.int64)))
    cgap = res.contact["gap"][sel, k] * 1e3
    pts = np.stack([-1e3 * res.contact["y"][sel, k], -cgap], axis=-1)
    rec.log(f"{path}/contacts", rr.Points2D.from_fields(radii=[0.15]), static=True)
    rec.send_columns(f"{path}/contacts", indexes=idx, columns=rr.Points2D.columns(
        positions=pts[v], colors=colors[np.nonzero(v)[1]]).partition(lengths=v.sum(axis=1)))

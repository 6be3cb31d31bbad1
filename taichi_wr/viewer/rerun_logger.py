"""A rerun (0.46) recording of a run: time series, a 3-D scene and a profile view per wheel.

:class:`RerunLogger` writes into an explicit ``rr.RecordingStream`` (never rerun's global stream)
and sends every batch of kept rows with one ``send_columns`` call per entity, on two timelines:
``sim_time`` (a duration, integer ns) and ``distance_mm`` (an integer sequence of millimetres of
track distance; rerun has no float timeline).

Channels: the contract of :mod:`taichi_wr.viewer.base` (names, shapes, units), summarised:

* per contact (K, 4, 2, C[, m]): ``contact_valid`` (bool), ``contact_normal_force`` [N],
  ``contact_creep_force`` (m = 2) [N], ``contact_force`` (m = 3, track axes) [N],
  ``contact_point`` (m = 3: x rel. wheelset centre, y, z track frame) [m],
  ``contact_wheel_y_mm``, ``contact_rail_y_mm`` [mm];
* per wheel (K, 4, 2): ``wheel_Y``, ``wheel_Q`` [N];
* per wheelset (K, 4, 5): ``wheelset_q`` (x, y, z [m], roll, yaw [rad]);
* carbody and bogies (K, 3, 6): ``body_q`` (x, y, z [m], roll, pitch, yaw [rad]).

Entity tree, under the logger's ``root`` (``multi_point/``, ``single_point/`` in a run of
``taichi-wr run``; none by default) (1-based numbers for people: ``wheelset1`` is wheelset 0, the leading one;
``bogie1`` is bogie 0, the front one; ``contact1`` is slot 0):

* ``wheelset{1..4}/{left,right}/contact{1..4}/normal_force`` [N], ``.../creep_force`` (F1
  rolling, F2 lateral) [N] or ``.../lateral_creep_force`` (F2 alone, from the time loop's log),
  ``.../position_on_wheel``, ``.../position_on_rail`` [mm];
* ``wheelset{a}/{side}/Y`` (the wheel on the rail, + toward the field side), ``Q`` [N],
  ``Y_over_Q`` [-], ``two_point`` (0/1) (signs of ``taichi_wr.sim.outputs``; base.py);
* ``wheelset{a}/lateral`` [mm], ``yaw``, ``roll`` [mrad], ``sum_Y`` (on the track, + left) [N];
* ``carbody/displacement``, ``bogie{1,2}/displacement`` (x, y, z) [mm], ``.../rotation`` (roll,
  pitch, yaw) [mrad];
* ``world/track/centre_line``, ``world/track/rails`` (static), ``world/carbody``,
  ``world/bogie{1,2}``, ``world/wheelset{1..4}`` (a moving Transform3D with a static box child
  ``.../shape``), ``world/contacts/points`` (radius ~ N^(1/3)), ``world/contacts/forces`` (arrows, ``force_scale``
  m/N) in world coordinates [m] (the route's plane x, y, z up);
* ``profiles/wheelset{a}/{side}/rail`` (static), ``.../wheel`` (static outline, moving with the
  wheelset's lateral displacement, height and roll), ``.../contacts`` (current contact points):
  the cross-section seen from behind, in mm, screen right = track right (-y), screen down = -z;
* ``events`` (TextLog).

Colours: one hue per wheelset (blue, orange, green, red), the left wheel full and the right wheel
lighter; contact k of a wheel darker by 18 % per slot (:func:`wheel_color`, :func:`contact_color`).
"""

from __future__ import annotations

import re

import numpy as np
import rerun as rr

from taichi_wr.errors import ConfigError
from taichi_wr.types import MAX_CONTACTS
from taichi_wr.viewer.base import (
    DEFAULT_BUFFER_STEPS,
    DEFAULT_DECIMATION,
    N_BODIES,
    N_SIDES,
    N_WHEELSETS,
    TimelineLogger,
    ViewerGeometry,
    derived_quantities,
)

SIDE_NAMES = ("left", "right")
BODY_NAMES = ("carbody", "bogie1", "bogie2")
#: One base colour per wheelset (matplotlib tab10 0..3), RGB 0..255.
WHEELSET_RGB = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40))
#: Lightening of the right wheel (fraction mixed with white) and darkening per contact slot.
RIGHT_LIGHTEN = 0.45
CONTACT_DARKEN = 0.18
#: Radius of a contact point in the 3-D scene [m] and in the profile views [mm].
POINT_RADIUS_3D = 0.02
#: Normal force drawn at POINT_RADIUS_3D [N] (about a static wheel load); the radius goes as
#: (N / this)^(1/3), clipped to 0.2-2.5 times POINT_RADIUS_3D.
POINT_REFERENCE_FORCE = 5.6e4
POINT_RADIUS_2D = 1.5


def wheel_color(wheelset: int, side: int) -> tuple[int, int, int]:
    """RGB of a wheel (wheelset 0..3, side 0 left / 1 right)."""
    rgb = np.array(WHEELSET_RGB[wheelset], dtype=np.float64)
    if side == 1:
        rgb = rgb + RIGHT_LIGHTEN * (255.0 - rgb)
    return tuple(int(round(c)) for c in rgb)


def contact_color(wheelset: int, side: int, slot: int) -> tuple[int, int, int]:
    """RGB of contact slot 0..3 of a wheel: the wheel's colour, darker for later slots."""
    rgb = np.array(wheel_color(wheelset, side), dtype=np.float64) * (1.0 - CONTACT_DARKEN * slot)
    return tuple(int(round(c)) for c in rgb)


#: (4, 2, C, 3) uint8 colours of every contact slot.
_CONTACT_RGB = np.array(
    [[[contact_color(a, s, k) for k in range(MAX_CONTACTS)] for s in range(N_SIDES)] for a in range(4)],
    dtype=np.uint8,
)


def wheel_path(a: int, s: int) -> str:
    """Entity path of wheel (a, s), 0-based in, 1-based out: ``wheelset1/left``."""
    return f"wheelset{a + 1}/{SIDE_NAMES[s]}"


def contact_path(a: int, s: int, k: int) -> str:
    return f"{wheel_path(a, s)}/contact{k + 1}"


# --------------------------------------------------------------------------------------------------
# Rotations (quaternions x, y, z, w as rerun takes them), vectorised


def _quat_axis(axis: int, angle: np.ndarray) -> np.ndarray:
    q = np.zeros((*np.shape(angle), 4))
    q[..., axis] = np.sin(0.5 * angle)
    q[..., 3] = np.cos(0.5 * angle)
    return q


def _quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    px, py, pz, pw = np.moveaxis(p, -1, 0)
    qx, qy, qz, qw = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
            pw * qw - px * qx - py * qy - pz * qz,
        ],
        axis=-1,
    )


def _frame_rotate(heading: np.ndarray, cant: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rz(heading) Rx(cant) v for v (..., 3), heading and cant broadcast to v[..., 0]."""
    c, s = np.cos(cant), np.sin(cant)
    y1 = c * v[..., 1] - s * v[..., 2]
    z1 = s * v[..., 1] + c * v[..., 2]
    ch, sh = np.cos(heading), np.sin(heading)
    return np.stack([ch * v[..., 0] - sh * y1, sh * v[..., 0] + ch * y1, z1], axis=-1)


def _profile_array(profiles, name: str) -> np.ndarray | None:
    """(4, 2, n, 2) from (2, n, 2) or (4, 2, n, 2)."""
    if profiles is None:
        return None
    arr = np.asarray(profiles, dtype=np.float64)
    if arr.ndim == 3 and arr.shape[0] == N_SIDES and arr.shape[2] == 2:
        arr = np.broadcast_to(arr, (N_WHEELSETS, *arr.shape))
    if arr.ndim != 4 or arr.shape[:2] != (N_WHEELSETS, N_SIDES) or arr.shape[3] != 2:
        raise ConfigError(f"{name}: shape (2, n, 2) or (4, 2, n, 2) of (y, z) [m], got {arr.shape}")
    return arr


def _to_screen_mm(yz: np.ndarray) -> np.ndarray:
    """Track (y, z) [m] -> profile-view screen (x right = -y, y down = -z) [mm]."""
    return np.stack([-1.0e3 * yz[..., 0], -1.0e3 * yz[..., 1]], axis=-1)


_PATH_PART = re.compile(r"^[A-Za-z0-9_.-]+$")


def check_root(root: str) -> str:
    """An entity-path prefix such as ``multi_point`` ('' for none): parts of [A-Za-z0-9_.-]."""
    root = str(root).strip("/")
    if root and not all(_PATH_PART.match(part) for part in root.split("/")):
        raise ConfigError(f"root {root!r}: entity path parts may hold only letters, digits, '_', '.', '-'")
    return root


class _RootedStream:
    """The two calls the logger makes on a stream (``log``, ``send_columns``), under a path prefix.

    Lets two loggers (the multi- and the single-point world) share one recording, each in its own
    subtree, without threading the prefix through every entity path of the logger.
    """

    def __init__(self, rec: rr.RecordingStream, root: str):
        self.rec = rec
        self.prefix = f"{root}/" if root else ""

    def log(self, path: str, *args, **kwargs):
        self.rec.log(self.prefix + path, *args, **kwargs)

    def send_columns(self, path: str, **kwargs):
        self.rec.send_columns(self.prefix + path, **kwargs)

    def flush(self):
        self.rec.flush()


def _indexes(time_ns: np.ndarray, distance_mm: np.ndarray) -> list:
    """The two timelines of every row: sim_time (duration, ns) and distance_mm (sequence)."""
    return [
        rr.TimeColumn("sim_time", duration=time_ns.astype("timedelta64[ns]")),
        rr.TimeColumn("distance_mm", sequence=distance_mm),
    ]


class RerunLogger(TimelineLogger):
    """Logs a run into an explicit rerun recording; see the module docstring for the entities.

    Args:
        recording: the stream to write into (``rr.RecordingStream``; e.g. from
            :func:`open_recording`). The caller owns it: it ends it (``with`` block or
            ``disconnect()``), which writes the .rrd footer.
        decimation: keep every k-th step (:data:`DEFAULT_DECIMATION`).
        buffer_steps: kept rows per ``send_columns`` batch.
        geometry: sizes of the 3-D scene and the force-arrow scale (:class:`ViewerGeometry`).
        root: prefix of every entity path (``multi_point`` puts the tree under
            ``/multi_point/...``), so that several worlds share one recording; '' for none.
    """

    def __init__(
        self,
        recording: rr.RecordingStream,
        *,
        decimation: int = DEFAULT_DECIMATION,
        buffer_steps: int = DEFAULT_BUFFER_STEPS,
        geometry: ViewerGeometry | None = None,
        root: str = "",
    ):
        if not isinstance(recording, rr.RecordingStream):
            raise ConfigError(f"recording: an rr.RecordingStream, got {type(recording).__name__}")
        super().__init__(decimation=decimation, buffer_steps=buffer_steps, geometry=geometry)
        self.root = check_root(root)
        self.rec = _RootedStream(recording, self.root)
        self._route = None  # (s, x, y, heading, cant) arrays; None = straight along x
        self._wheel_profiles = None
        self._styled: set[str] = set()
        self._shapes_logged = False
        self._last_valid = np.zeros((N_WHEELSETS, N_SIDES, MAX_CONTACTS), dtype=bool)

    # -- static ----------------------------------------------------------------------------------

    def log_static(
        self,
        route_s=None,
        route_xy=None,
        *,
        route_heading=None,
        route_cant=None,
        rail_profiles=None,
        wheel_profiles=None,
    ) -> None:
        g = self.geometry
        rec = self.rec
        if route_s is not None:
            s = np.asarray(route_s, dtype=np.float64)
            xy = np.asarray(route_xy, dtype=np.float64)
            if s.ndim != 1 or s.size < 2 or xy.shape != (s.size, 2) or np.any(np.diff(s) <= 0.0):
                raise ConfigError(
                    f"route: route_s (N >= 2,) increasing and route_xy (N, 2); got {s.shape}, {xy.shape}"
                )
            if route_heading is None:
                heading = np.unwrap(np.arctan2(np.gradient(xy[:, 1], s), np.gradient(xy[:, 0], s)))
            else:
                heading = np.asarray(route_heading, dtype=np.float64).reshape(s.shape)
            cant = np.zeros_like(s)
            if route_cant is not None:
                cant = np.asarray(route_cant, dtype=np.float64).reshape(s.shape)
            self._route = (s, xy[:, 0].copy(), xy[:, 1].copy(), heading, cant)
            centre = np.c_[xy, np.zeros_like(s)]
            rails = []
            for sign in (1.0, -1.0):
                off = np.zeros((s.size, 3))
                off[:, 1] = sign * g.rail_half_distance
                rails.append(centre + _frame_rotate(heading[:, None], cant[:, None], off[:, None, :])[:, 0])
            centre_strip = rr.LineStrips3D([centre], colors=[(128, 128, 128)])
            rec.log("world/track/centre_line", centre_strip, static=True)
            rails_strips = rr.LineStrips3D(rails, colors=[(90, 90, 90)], radii=[0.01])
            rec.log("world/track/rails", rails_strips, static=True)
        rails = _profile_array(rail_profiles, "rail_profiles")
        wheels = _profile_array(wheel_profiles, "wheel_profiles")
        self._wheel_profiles = wheels
        for a in range(N_WHEELSETS):
            for side in range(N_SIDES):
                base = f"profiles/{wheel_path(a, side)}"
                if rails is not None:
                    rec.log(
                        f"{base}/rail",
                        rr.LineStrips2D([_to_screen_mm(rails[a, side])], colors=[(90, 90, 90)]),
                        static=True,
                    )
                if wheels is not None:
                    rel = wheels[a, side] - np.array([0.0, g.wheel_radius])  # about the wheelset centre
                    rec.log(
                        f"{base}/wheel",
                        rr.LineStrips2D([_to_screen_mm(rel)], colors=[wheel_color(a, side)]),
                        static=True,
                    )
        self._log_shapes()

    def _log_shapes(self) -> None:
        """Static boxes of the bodies and the point styles (once)."""
        if self._shapes_logged:
            return
        self._shapes_logged = True
        g, rec = self.geometry, self.rec
        carbody = rr.Boxes3D(half_sizes=[g.carbody_half_size], colors=[(160, 160, 170)])
        rec.log("world/carbody/shape", carbody, static=True)
        for j in range(2):
            rec.log(
                f"world/bogie{j + 1}/shape",
                rr.Boxes3D(half_sizes=[g.bogie_half_size], colors=[(110, 110, 120)]),
                static=True,
            )
        r = g.wheel_radius
        for a in range(N_WHEELSETS):
            rec.log(
                f"world/wheelset{a + 1}/shape",
                rr.Boxes3D(
                    centers=[[0.0, 0.0, 0.0], [0.0, g.wheel_lateral, 0.0], [0.0, -g.wheel_lateral, 0.0]],
                    half_sizes=[[0.06, g.wheel_lateral, 0.06], [r, 0.035, r], [r, 0.035, r]],
                    colors=[(120, 120, 120), wheel_color(a, 0), wheel_color(a, 1)],
                ),
                static=True,
            )
        rec.log("world/contacts/points", rr.Points3D.from_fields(radii=[POINT_RADIUS_3D]), static=True)
        rec.log("world/contacts/forces", rr.Arrows3D.from_fields(radii=[0.008]), static=True)
        for a in range(N_WHEELSETS):
            for side in range(N_SIDES):
                path = f"profiles/{wheel_path(a, side)}/contacts"
                rec.log(path, rr.Points2D.from_fields(radii=[POINT_RADIUS_2D]), static=True)

    # -- rows ------------------------------------------------------------------------------------

    def _style(self, path: str, names: list[str], colors: list) -> None:
        if path not in self._styled:
            self._styled.add(path)
            self.rec.log(path, rr.SeriesLines(names=names, colors=colors), static=True)

    def _scalars(self, path: str, idx, values: np.ndarray) -> None:
        """values (R,) or (R, m)."""
        if values.ndim == 1:
            cols = rr.Scalars.columns(scalars=values)
        else:
            n, m = values.shape
            cols = rr.Scalars.columns(scalars=values.ravel()).partition(lengths=np.full(n, m))
        self.rec.send_columns(path, indexes=idx, columns=cols)

    def _emit_rows(self, time_ns, distance_mm, ch) -> None:
        self._log_shapes()
        idx = _indexes(time_ns, distance_mm)
        der = derived_quantities(ch)
        valid = ch.get("contact_valid")
        self._emit_contact_series(time_ns, distance_mm, ch, valid)
        self._emit_wheel_series(idx, ch, der)
        self._emit_body_series(idx, ch)
        self._emit_scene(idx, distance_mm * 1.0e-3, ch, valid)

    def _emit_contact_series(self, time_ns, distance_mm, ch, valid) -> None:
        """Per-contact series, each slot only at its rows: valid rows plus one NaN row (a gap) at
        the first row after a contact vanishes; slots without a contact send nothing."""
        if valid is None:
            return
        prev = np.concatenate([self._last_valid[None], valid[:-1]], axis=0)
        send = valid | prev  # (R, 4, 2, C)
        self._last_valid = valid[-1].copy()
        per_contact = (
            ("contact_normal_force", "normal_force", ["N [N]"]),
            ("contact_creep_force", "creep_force", ["F1 rolling [N]", "F2 lateral [N]"]),
            ("contact_lateral_creep_force", "lateral_creep_force", ["F2 lateral [N]"]),
            ("contact_wheel_y_mm", "position_on_wheel", ["on wheel [mm]"]),
            ("contact_rail_y_mm", "position_on_rail", ["on rail [mm]"]),
        )
        present = [(ch[name], leaf, labels) for name, leaf, labels in per_contact if name in ch]
        for a in range(N_WHEELSETS):
            for s in range(N_SIDES):
                for k in range(MAX_CONTACTS):
                    rows = np.flatnonzero(send[:, a, s, k])
                    if rows.size == 0:
                        continue
                    idx = _indexes(time_ns[rows], distance_mm[rows])
                    ok = valid[rows, a, s, k]
                    col = contact_color(a, s, k)
                    for arr, leaf, labels in present:
                        path = f"{contact_path(a, s, k)}/{leaf}"
                        colors = [col] if len(labels) == 1 else [col, tuple(int(c * 0.6) for c in col)]
                        self._style(path, [f"{contact_path(a, s, k)} {lab}" for lab in labels], colors)
                        v = arr[rows, a, s, k]
                        self._scalars(path, idx, np.where(ok if v.ndim == 1 else ok[:, None], v, np.nan))

    def _emit_wheel_series(self, idx, ch, der) -> None:
        per_wheel = (
            (der.get("y_rail"), "Y", "Y on rail, + field side [N]"),
            (ch.get("wheel_Q"), "Q", "Q [N]"),
            (der.get("y_over_q"), "Y_over_Q", "Y/Q [-]"),
            (der.get("two_point"), "two_point", "two-point contact [0/1]"),
        )
        for arr, leaf, label in per_wheel:
            if arr is None:
                continue
            for a in range(N_WHEELSETS):
                for s in range(N_SIDES):
                    path = f"{wheel_path(a, s)}/{leaf}"
                    self._style(path, [f"{wheel_path(a, s)} {label}"], [wheel_color(a, s)])
                    self._scalars(path, idx, arr[:, a, s])
        q = ch.get("wheelset_q")
        per_axle = []
        if q is not None:
            per_axle += [(q[..., 1] * 1.0e3, "lateral", "y [mm]"), (q[..., 4] * 1.0e3, "yaw", "yaw [mrad]")]
            per_axle += [(q[..., 3] * 1.0e3, "roll", "roll [mrad]")]
        if "sum_y" in der:
            per_axle.append((der["sum_y"], "sum_Y", "SumY [N]"))
        for arr, leaf, label in per_axle:
            for a in range(N_WHEELSETS):
                path = f"wheelset{a + 1}/{leaf}"
                self._style(path, [f"wheelset{a + 1} {label}"], [wheel_color(a, 0)])
                self._scalars(path, idx, arr[:, a])

    def _emit_body_series(self, idx, ch) -> None:
        q = ch.get("body_q")
        if q is None:
            return
        for b in range(N_BODIES):
            name = BODY_NAMES[b]
            grey = [(60, 60, 60), (150, 60, 150), (60, 150, 150)]
            self._style(f"{name}/displacement", [f"{name} {c} [mm]" for c in "xyz"], grey)
            self._scalars(f"{name}/displacement", idx, q[:, b, :3] * 1.0e3)
            self._style(f"{name}/rotation", [f"{name} {c} [mrad]" for c in ("roll", "pitch", "yaw")], grey)
            self._scalars(f"{name}/rotation", idx, q[:, b, 3:] * 1.0e3)

    def _route_at(self, s: np.ndarray):
        """Centre line x, y, heading and cant at distances s (any shape)."""
        if self._route is None:
            z = np.zeros_like(s)
            return s, z, z, z
        rs, rx, ry, rh, rc = self._route
        return np.interp(s, rs, rx), np.interp(s, rs, ry), np.interp(s, rs, rh), np.interp(s, rs, rc)

    def _emit_scene(self, idx, dist_m, ch, valid) -> None:
        g, rec = self.geometry, self.rec
        n = dist_m.shape[0]
        stations = dist_m[:, None] + np.asarray(g.body_offsets)[None, :]  # (R, 7)
        px, py, heading, cant = self._route_at(stations)
        bq = ch.get("body_q", np.zeros((n, N_BODIES, 6)))
        wq = ch.get("wheelset_q", np.zeros((n, N_WHEELSETS, 5)))
        # local displacement (x, y, z incl. nominal height) and angles (roll, pitch, yaw) of 7 bodies
        disp = np.zeros((n, 7, 3))
        ang = np.zeros((n, 7, 3))
        disp[:, :3] = bq[..., :3]
        ang[:, :3] = bq[..., 3:]
        disp[:, 0, 2] += g.carbody_height
        disp[:, 1:3, 2] += g.bogie_height
        disp[:, 3:] = wq[..., :3]
        disp[:, 3:, 2] += g.wheel_radius
        ang[:, 3:, 0] = wq[..., 3]
        ang[:, 3:, 2] = wq[..., 4]
        pos = np.stack([px, py, np.zeros_like(px)], axis=-1) + _frame_rotate(heading, cant, disp)
        frame = _quat_mul(_quat_axis(2, heading), _quat_axis(0, cant))
        yaw_pitch = _quat_mul(_quat_axis(2, ang[..., 2]), _quat_axis(1, ang[..., 1]))
        quat = _quat_mul(frame, _quat_mul(yaw_pitch, _quat_axis(0, ang[..., 0])))  # Rz Rx(cant) Rz Ry Rx
        paths = [f"world/{b}" for b in BODY_NAMES] + [f"world/wheelset{a + 1}" for a in range(N_WHEELSETS)]
        for i, path in enumerate(paths):
            cols = rr.Transform3D.columns(translation=pos[:, i], quaternion=quat[:, i])
            rec.send_columns(path, indexes=idx, columns=cols)
        # profile views: the wheel outline follows the wheelset's y, z and roll
        if self._wheel_profiles is not None:
            for a in range(N_WHEELSETS):
                tr = np.zeros((n, 3))
                tr[:, 0] = -1.0e3 * wq[:, a, 1]
                tr[:, 1] = -1.0e3 * (g.wheel_radius + wq[:, a, 2])
                rot = _quat_axis(2, wq[:, a, 3])
                for s in range(N_SIDES):
                    rec.send_columns(
                        f"profiles/{wheel_path(a, s)}/wheel",
                        indexes=idx,
                        columns=rr.Transform3D.columns(translation=tr, quaternion=rot),
                    )
        if valid is None or "contact_point" not in ch:
            return
        counts = valid.reshape(n, -1).sum(axis=1)
        colors = _CONTACT_RGB
        cp = ch["contact_point"]  # (R, 4, 2, C, 3)
        ws = np.s_[:, 3:, None, None]  # wheelset stations, broadcast over sides and slots
        local = cp.copy()
        local[..., 0] += wq[:, :, None, None, 0]
        world = np.stack([px[ws], py[ws], np.zeros_like(px[ws])], axis=-1) + _frame_rotate(
            heading[ws], cant[ws], local
        )
        col = np.broadcast_to(colors, (*valid.shape, 3))
        fields = {"positions": world[valid], "colors": col[valid]}
        if "contact_normal_force" in ch:  # marker size by normal force: the volume scales with N
            scale = np.cbrt(np.clip(ch["contact_normal_force"][valid], 0.0, None) / POINT_REFERENCE_FORCE)
            fields["radii"] = np.clip(POINT_RADIUS_3D * scale, 0.2 * POINT_RADIUS_3D, 2.5 * POINT_RADIUS_3D)
        rec.send_columns(
            "world/contacts/points",
            indexes=idx,
            columns=rr.Points3D.columns(**fields).partition(lengths=counts),
        )
        if "contact_force" in ch:
            vec = _frame_rotate(heading[ws], cant[ws], ch["contact_force"]) * g.force_scale
            rec.send_columns(
                "world/contacts/forces",
                indexes=idx,
                columns=rr.Arrows3D.columns(
                    origins=world[valid], vectors=vec[valid], colors=col[valid]
                ).partition(lengths=counts),
            )
        screen = _to_screen_mm(cp[..., 1:])  # (R, 4, 2, C, 2)
        for a in range(N_WHEELSETS):
            for s in range(N_SIDES):
                v = valid[:, a, s]
                rec.send_columns(
                    f"profiles/{wheel_path(a, s)}/contacts",
                    indexes=idx,
                    columns=rr.Points2D.columns(
                        positions=screen[:, a, s][v],
                        colors=colors[a, s][np.nonzero(v)[1]],
                    ).partition(lengths=v.sum(axis=1)),
                )

    # -- events and end --------------------------------------------------------------------------

    def _emit_event(self, time_ns, distance_mm, text, level) -> None:
        idx = _indexes(np.array([time_ns], dtype=np.int64), np.array([distance_mm], dtype=np.int64))
        self.rec.send_columns("events", indexes=idx, columns=rr.TextLog.columns(text=[text], level=[level]))

    def _close(self) -> None:
        self.rec.flush()


def open_recording(
    path=None,
    *,
    spawn: bool = False,
    connect: str | None = None,
    application_id: str = "taichi_wr",
    recording_id: str | None = None,
    blueprint=True,
) -> rr.RecordingStream:
    """A stream that writes ``path`` (an .rrd) and/or feeds a viewer (``--spawn``, ``--connect``).

    Args:
        path: the .rrd file to write (overwritten), or None.
        spawn: start a viewer (the ``rerun`` binary of rerun-sdk) and stream to it. Where no viewer
            can start, a warning is issued and the file (if any) is still written.
        connect: the gRPC URL of a running viewer to stream to, e.g.
            ``rerun+http://127.0.0.1:9876/proxy`` (what ``rerun`` prints when it starts).
        blueprint: True for :func:`taichi_wr.viewer.blueprint.default_blueprint`, a blueprint, or
            None for none.

    End the stream (``with open_recording(...) as rec:`` or ``rec.disconnect()``) after the
    logger's ``close()``: that writes the .rrd footer.
    """
    import warnings  # noqa: PLC0415

    if path is None and not spawn and not connect:
        raise ConfigError("open_recording: give a path, spawn=True or a connect URL")
    if connect and not str(connect).startswith(("rerun://", "rerun+http://", "rerun+https://")):
        raise ConfigError(f"--connect {connect!r}: expected a rerun gRPC URL such as rerun+http://127.0.0.1:9876/proxy")
    if blueprint is True:
        from taichi_wr.viewer.blueprint import default_blueprint  # noqa: PLC0415

        blueprint = default_blueprint()
    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    sinks = []
    if path is not None:
        sinks.append(rr.FileSink(str(path)))
    if spawn:
        try:
            rec.spawn(connect=False)
            sinks.append(rr.GrpcSink())
        except Exception as err:  # noqa: BLE001 - no viewer here: keep the file
            message = f"rerun viewer could not start ({err}); writing the file only"
            warnings.warn(message, RuntimeWarning, stacklevel=2)
            if path is None:
                raise
    if connect:
        sinks.append(rr.GrpcSink(str(connect)))
    rec.set_sinks(*sinks, default_blueprint=blueprint)
    return rec

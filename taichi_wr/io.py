"""Scene -> contact model: the translation of a checked :class:`~taichi_wr.scene.Scene` (mm, mrad,
file names) into the library's SI objects, as mujoco_warp's ``io.py`` turns an MjModel into its
device model.

* :func:`build_layout` - :class:`~taichi_wr.layout.TrackLayout` from ``[track]``;
* :func:`load_profiles` - the four profiles of ``[profiles]``, read with the reader options that
  apply to each file's format;
* :func:`contact_options` - :class:`~taichi_wr.geometry.ContactOptions` from ``[contact]`` (the
  elastic approach eps_d from the wheel load, or a given penetration);
* :func:`build_model` - the :class:`~taichi_wr.layout.ContactModel` and its layout;
* :func:`make_model` - all three at once (:class:`SceneModel`).

Range errors name the scene key and its unit (:class:`~taichi_wr.errors.ConfigError`). Nothing here
starts Taichi: the model's tables go to the device on their first use
(:func:`taichi_wr.types.device_model`). The jobs that use these (pose grids, solving, CSV and plot
output) are in :mod:`taichi_wr.study`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from taichi_wr.errors import ConfigError, did_you_mean
from taichi_wr.geometry import ContactOptions, static_penetration
from taichi_wr.layout import ContactModel, TrackLayout, build_contact_model, parse_rail_cant
from taichi_wr.profiles import read_profile
from taichi_wr.scene import Scene

__all__ = ["SceneModel", "build_layout", "build_model", "check_scene", "contact_options", "load_profiles", "make_model"]


_TRACK_RANGES_MM = {
    "gauge_mm": (500.0, 2500.0),
    "gauge_depth_mm": (0.0, 50.0),
    "flange_back_mm": (500.0, 2500.0),
    "tape_offset_mm": (0.0, 200.0),
    "r0_mm": (100.0, 1000.0),
}


def build_layout(scene: Scene) -> TrackLayout:
    """TrackLayout (SI) from [track]; range errors name the scene key and its unit."""
    t = scene.track
    for key, (lo, hi) in _TRACK_RANGES_MM.items():
        value = getattr(t, key)
        if not lo <= value <= hi:
            raise ConfigError(f"[track] {key} = {value!r}: expected {lo:g} .. {hi:g} mm")
    for key in ("r0_left_mm", "r0_right_mm"):
        value = getattr(t, key)
        if value != 0.0 and not 100.0 <= value <= 1000.0:
            raise ConfigError(f"[track] {key} = {value!r}: expected 100 .. 1000 mm (0 = r0_mm)")
    if t.rail_y0_mm != 0.0 and not 200.0 <= t.rail_y0_mm <= 1500.0:
        raise ConfigError(f"[track] rail_y0_mm = {t.rail_y0_mm!r}: expected 200 .. 1500 mm (0 = gauge rule)")
    r0 = t.r0_mm
    return TrackLayout(
        gauge=t.gauge_mm * 1e-3,
        gauge_depth=t.gauge_depth_mm * 1e-3,
        rail_cant=parse_rail_cant(t.rail_cant),
        flange_back=t.flange_back_mm * 1e-3,
        tape_offset=t.tape_offset_mm * 1e-3,
        r0_left=(t.r0_left_mm or r0) * 1e-3,
        r0_right=(t.r0_right_mm or r0) * 1e-3,
        rail_y0=t.rail_y0_mm * 1e-3 if t.rail_y0_mm > 0 else None,
    )


#: Reader options by format, with their types: an option applies to the formats that have it
#: (e.g. ``z_up`` to plain y-z files; a SIMPACK file states its own conventions).
_READER_OPTIONS = {
    "units": ("xy", str),
    "flange_side": ("xy", str),
    "z_up": ("xy", bool),
    "delimiter": ("xy", str),
    "skip_header": ("xy", int),
    "mirror_y": ("miniprof", bool),
    "mirror_z": ("miniprof", bool),
    "bounds": ("all", list),
    "trim": ("all", bool),
}
_FORMAT_BY_SUFFIX = {".prw": "simpack", ".prr": "simpack", ".ban": "miniprof", ".whl": "miniprof"}


def _reader_options(options: dict, where: str, path: Path) -> dict:
    """Check the reader options' names and types; keep those that apply to this file's format."""
    fmt = _FORMAT_BY_SUFFIX.get(path.suffix.lower(), "xy")
    out = {}
    for key, value in options.items():
        if key not in _READER_OPTIONS:
            raise ConfigError(f"{where}: unknown profile reader option {key!r}{did_you_mean(key, _READER_OPTIONS)}; "
                              f"expected one of: {', '.join(sorted(_READER_OPTIONS))}")
        applies, kind = _READER_OPTIONS[key]
        bad = not isinstance(value, kind) or (kind is int and isinstance(value, bool))
        if key == "bounds":
            bad = not (isinstance(value, (list, tuple)) and len(value) == 2
                       and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
                       and value[0] < value[1])
        if bad:
            expected = "[YMIN_MM, YMAX_MM] with YMIN < YMAX" if key == "bounds" else kind.__name__
            raise ConfigError(f"{where}: {key} = {value!r}: expected {expected}")
        if applies in ("all", fmt):
            out[key] = tuple(value) if key == "bounds" else value
    return out


_FORMAT_NAMES = {"xy": "plain y-z", "simpack": "SIMPACK", "miniprof": "MiniProf"}


def profile_format(path) -> str:
    """The reader a profile file goes to by its suffix: "simpack", "miniprof" or "xy"."""
    return _FORMAT_BY_SUFFIX.get(Path(str(path)).suffix.lower(), "xy")


def check_reader_options(options: dict, where: str, files) -> None:
    """Names, types and applicability of reader options for the files they are given for.

    An option that applies to none of ``files``' formats (e.g. ``z_up`` for a SIMPACK file, which
    states its own conventions) is an error rather than silently ignored.
    """
    files = [f for f in files if f]
    formats = {profile_format(f) for f in files}
    for f in files or [Path("x.txt")]:
        _reader_options(options, where, Path(str(f)))  # names and types
    if not files:
        return
    for key in options:
        applies = _READER_OPTIONS[key][0]
        if applies != "all" and applies not in formats:
            kinds = " and ".join(sorted(_FORMAT_NAMES[f] for f in formats))
            raise ConfigError(
                f"{where}: {key} applies to {_FORMAT_NAMES[applies]} files only, not to the {kinds} file(s) given "
                f"({', '.join(str(f) for f in files)}); remove it"
            )


def check_scene(scene: Scene) -> None:
    """Check every section of a scene without reading a file or starting Taichi: ranges, names and
    the reader options, also of sections the scene's job does not use (a geometry scene with a bad
    [simulation] is a bad scene). Raises :class:`ConfigError` naming the key."""
    from taichi_wr import dynamics  # noqa: PLC0415 - light (no Taichi), but imports vehicle and sim
    from taichi_wr.study import parse_range, pose_grid  # noqa: PLC0415 - study imports this module

    layout = build_layout(scene)
    contact_options(scene, layout)
    c = scene.contact
    if not 2 <= c.n_points <= 100_000:
        raise ConfigError(f"[contact] n_points = {c.n_points!r}: expected 2 .. 100000 wheel points")
    for key in ("wheel_smoothing", "rail_smoothing"):
        if getattr(c, key) < 0:
            raise ConfigError(f"[contact] {key} = {getattr(c, key)!r}: expected >= 0 (0 = interpolating)")
    if not 0.0 <= c.friction_coefficient <= 2.0:
        raise ConfigError(f"[contact] friction_coefficient = {c.friction_coefficient!r}: expected 0 .. 2")
    if not 0.0 < c.kalker_factor <= 10.0:
        raise ConfigError(f"[contact] kalker_factor = {c.kalker_factor!r}: expected (0, 10] (1 = Kalker's coefficients)")
    try:
        dynamics.contact_parameters(scene)
    except ConfigError as exc:
        raise ConfigError(f"[contact] {exc}") from None
    p = scene.profiles
    check_reader_options(p.wheel_options, "[profiles] wheel_options",
                         {p.wheel_left or p.wheel, p.wheel_right or p.wheel})
    check_reader_options(p.rail_options, "[profiles] rail_options", {p.rail_left or p.rail, p.rail_right or p.rail})
    if not scene.poses.file:
        pose_grid(scene)
    con = scene.conicity
    if not (0 < con.y_step_mm <= 1.0 and 1.0 <= con.y_max_mm <= 50.0):
        raise ConfigError("[conicity] y_step_mm must be in (0, 1] and y_max_mm in [1, 50]")
    if con.e_mm < 0:
        raise ConfigError(f"[conicity] e_mm = {con.e_mm!r}: expected > 0 mm (0 = the taping lines)")
    if np.any(parse_range(con.amplitudes_mm, "[conicity] amplitudes_mm") <= 0):
        raise ConfigError("[conicity] amplitudes_mm: amplitudes must be positive")
    dynamics.check_simulation(scene)
    try:
        dynamics.vehicle_from_scene(scene)
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith("[vehicle]") else f"[vehicle] overrides: {msg}") from None


def load_profiles(scene: Scene):
    """(wheel_left, wheel_right, rail_left, rail_right) profiles of a scene."""
    p = scene.profiles
    out = []
    for kind, left, right, both, options in (
        ("wheel", p.wheel_left, p.wheel_right, p.wheel, p.wheel_options),
        ("rail", p.rail_left, p.rail_right, p.rail, p.rail_options),
    ):
        pair = []
        for side, path in (("left", left or both), ("right", right or both)):
            if not path:
                raise ConfigError(f"[profiles] {kind}: no {kind} profile given for the {side} side ({kind} = \"FILE\")")
            file = scene.resolve(path)
            opts = _reader_options(options, f"[profiles] {kind}_options", file)
            pair.append(read_profile(file, kind=kind, **opts))
        out.append(pair)
    (wl, wr), (rl, rr) = out
    if p.wheel_wear:
        wl, wr = (_worn(prof, p.wheel_wear) for prof in (wl, wr))
    return wl, wr, rl, rr


#: Keys of ``[profiles] wheel_wear`` and their defaults [mm] (profiles/LMA_hollow_worn.txt's groove).
WHEEL_WEAR_DEFAULTS = {"depth_mm": 0.0, "width_mm": 40.0, "centre_mm": 4.5}


def _worn(profile, wear: dict):
    """The hollow-worn wheel of ``[profiles] wheel_wear`` (depth 0: the profile itself)."""
    from taichi_wr.profiles import hollow_wear  # noqa: PLC0415

    values = dict(WHEEL_WEAR_DEFAULTS)
    for key, value in wear.items():
        if key not in WHEEL_WEAR_DEFAULTS:
            raise ConfigError(f"[profiles] wheel_wear: unknown key {key!r}; expected one of: {', '.join(WHEEL_WEAR_DEFAULTS)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"[profiles] wheel_wear.{key} = {value!r}: expected a finite number in mm")
        values[key] = float(value)
    if values["depth_mm"] == 0.0:
        return profile
    try:
        return hollow_wear(profile, depth=values["depth_mm"] * 1e-3, width=values["width_mm"] * 1e-3,
                           centre=values["centre_mm"] * 1e-3)
    except ConfigError as exc:
        raise ConfigError(f"[profiles] wheel_wear: {exc}") from None


def contact_options(scene: Scene, layout: TrackLayout) -> ContactOptions:
    """ContactOptions (SI) from [contact]; range errors name the scene key and its unit."""
    c = scene.contact
    if not 0.0 <= c.penetration_mm < 10.0:
        raise ConfigError(f"[contact] penetration_mm = {c.penetration_mm!r}: expected 0 (use wheel_load_n) .. 10 mm")
    if not 1e-12 <= c.eps_t_mm <= 1e-2:
        raise ConfigError(f"[contact] eps_t_mm = {c.eps_t_mm!r}: expected 1e-12 .. 1e-2 mm")
    if not 0.0 <= c.eps_s <= 10.0:
        raise ConfigError(f"[contact] eps_s = {c.eps_s!r}: expected a slope difference 0 .. 10")
    if not c.wheel_load_n > 0:
        raise ConfigError(f"[contact] wheel_load_n = {c.wheel_load_n!r}: expected a positive force in N")
    if c.penetration_mm > 0:
        approach = c.penetration_mm * 1e-3
    else:
        approach = static_penetration(c.wheel_load_n, layout.r0_mean, c.tread)
    return ContactOptions(eps_t=c.eps_t_mm * 1e-3, approach=approach, eps_s=c.eps_s, single_point=c.single_point,
                          search=c.search)


def build_model(scene: Scene) -> tuple[ContactModel, TrackLayout]:
    """(ContactModel, TrackLayout) of a scene: [track], [profiles] and the discretisation of [contact].

    Every job goes through here: the whole scene is checked first (:meth:`Scene.check`), also the
    sections the job does not use, before any file is read."""
    scene.check()
    layout = build_layout(scene)
    wl, wr, rl, rr = load_profiles(scene)
    c = scene.contact
    model = build_contact_model(
        wl, wr, rl, rr, layout, n_points=c.n_points, spacing=c.spacing,
        wheel_smoothing=c.wheel_smoothing, rail_smoothing=c.rail_smoothing,
    )
    return model, layout


class SceneModel(NamedTuple):
    """What :func:`make_model` returns: the contact model, its track layout and the contact options."""

    model: ContactModel
    layout: TrackLayout
    options: ContactOptions


def make_model(scene: Scene) -> SceneModel:
    """The contact model, layout and contact options of a scene (:func:`build_model` + :func:`contact_options`)."""
    model, layout = build_model(scene)
    return SceneModel(model, layout, contact_options(scene, layout))

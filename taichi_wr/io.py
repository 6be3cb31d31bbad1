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

from taichi_wr.errors import ConfigError
from taichi_wr.geometry import ContactOptions, static_penetration
from taichi_wr.layout import ContactModel, TrackLayout, build_contact_model, parse_rail_cant
from taichi_wr.profiles import read_profile
from taichi_wr.scene import Scene

__all__ = ["SceneModel", "build_layout", "build_model", "contact_options", "load_profiles", "make_model"]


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
            raise ConfigError(f"{where}: unknown profile reader option {key!r}; expected one of: {', '.join(sorted(_READER_OPTIONS))}")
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
    return ContactOptions(eps_t=c.eps_t_mm * 1e-3, approach=approach, eps_s=c.eps_s, single_point=c.single_point)


def build_model(scene: Scene) -> tuple[ContactModel, TrackLayout]:
    """(ContactModel, TrackLayout) of a scene: [track], [profiles] and the discretisation of [contact]."""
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

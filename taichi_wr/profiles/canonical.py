"""The canonical form of a wheel or rail profile (:class:`Profile`) and the validation every reader ends with.

Plain numpy; never imports Taichi.

Canonical form
--------------
Every reader returns a :class:`Profile` in one orientation per kind (SI units, metres):

* ``u`` [m], shape ``(n,)``: lateral coordinate, strictly increasing, positive toward the **field
  side**. The flange of a wheel and the gauge face of a rail lie at the low-``u`` end (negative
  ``u`` when the origin is the taping line / the rail's reference point). The origin is the file's
  own origin after the file's own options (a wheel normally has it at the taping line; MiniProf
  ``.whl`` files and ``worn_high_mileage.prw`` have it at the flange back, so their flange tip lies
  at ``u`` of about +0.013 to +0.018 m: placing them in the track is the caller's job, exactly as
  CONTACT's FBPOS).
* ``h`` [m], shape ``(n,)``:

  - wheel: radial offset ``r - r0``, positive **outward** (toward the rail): the flange tip is at
    about +0.028 m, the field-side chamfer is negative. This is CONTACT's ``z_w`` (z down).
  - rail: height, positive **up** (away from the rail foot): the crown is near 0, the flanks are
    negative. This is ``-z_r`` of CONTACT (CONTACT has z down for both bodies).

This is CONTACT's right-side convention with z flipped for the rail.

Validation
----------
:func:`_finalise` turns the points a reader parsed (CONTACT's convention, mm) into a
:class:`Profile`, applying the ``bounds``, the optional fold ``trim`` and every check of the
canonical form; each rejection is a :class:`~taichi_wr.errors.ProfileError`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from taichi_wr._numbers import RESOLUTION_MM
from taichi_wr.errors import ConfigError, ProfileError

__all__ = ["MAX_SPAN_MM", "MIN_POINTS", "MIN_SPAN_MM", "RAIL_CROWN_RADIUS_MIN", "Profile", "ProfileWarning"]

#: Fewest points a profile may have (after bounds and dropping duplicates).
MIN_POINTS = 20
#: A lateral span below this [mm] suggests the numbers are in metres.
MIN_SPAN_MM = 5.0
#: A lateral span above this [mm] suggests micrometres or wrong columns.
MAX_SPAN_MM = 1000.0
#: Largest magnitude of any coordinate [mm] (2 m, a rail in track coordinates is within 0.8 m):
#: beyond it a value is damaged or in the wrong units.
MAX_COORD_MM = 2000.0
#: A height range above this [mm] is a spike or wrong units (a whole 60E1 rail is 172 mm tall).
MAX_HEIGHT_RANGE_MM = 300.0

_KINDS = ("wheel", "rail")


class ProfileWarning(UserWarning):
    """A profile file was usable but something was changed on reading (e.g. duplicate points dropped)."""


# ---------------------------------------------------------------------------------------------
# The canonical form
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Profile:
    """A wheel or rail profile in canonical form (see the module docstring).

    Attributes:
        kind: ``"wheel"`` or ``"rail"``.
        u: lateral coordinate [m], shape ``(n,)``, strictly increasing, positive toward the field
            side; flange / gauge face at the low end.
        h: [m], shape ``(n,)``. Wheel: ``r - r0``, positive outward (toward the rail). Rail:
            height, positive up.
        source: the file path, or a description for generated profiles.
        lateral_sign: +1 or -1. The file's own lateral coordinate (after the file's own options,
            in mm) is ``y_file_mm = lateral_sign * u * 1000``. SIMPACK files are always +1 (their
            options already lead to CONTACT's orientation); a MiniProf rail read with the default
            ``mirror_y`` and an ``xy`` file with ``flange_side="positive"`` have -1.
        name: short name for plots and tables.
        suggested_smoothing: the smoothing the file asks for (SIMPACK ``approx.smooth``), stored
            as found and *not* applied; pass it to :class:`ProfileSpline` if wanted. 0 for others.

    The arrays are copied on construction and made read-only.
    """

    kind: str
    u: np.ndarray
    h: np.ndarray
    source: str
    lateral_sign: float
    name: str = ""
    suggested_smoothing: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ConfigError(f"Profile.kind = {self.kind!r}: expected 'wheel' or 'rail'")
        u = np.array(self.u, dtype=np.float64)
        h = np.array(self.h, dtype=np.float64)
        if u.ndim != 1 or h.shape != u.shape:
            raise ConfigError(
                f"Profile.u and Profile.h must be 1-D of equal length, got {u.shape}, {h.shape}"
            )
        if u.size < 2 or not np.all(np.isfinite(u)) or not np.all(np.isfinite(h)):
            raise ConfigError("Profile.u and Profile.h must hold at least 2 finite values")
        if np.any(np.diff(u) <= 0.0):
            raise ConfigError("Profile.u must be strictly increasing")
        if self.lateral_sign not in (1.0, -1.0):
            raise ConfigError(f"Profile.lateral_sign = {self.lateral_sign!r}: expected +1 or -1")
        u.setflags(write=False)
        h.setflags(write=False)
        object.__setattr__(self, "u", u)
        object.__setattr__(self, "h", h)
        object.__setattr__(self, "lateral_sign", float(self.lateral_sign))

    @property
    def n_points(self) -> int:
        """Number of points n."""
        return int(self.u.size)

    @property
    def u_min(self) -> float:
        """Lowest lateral coordinate [m] (flange / gauge side end)."""
        return float(self.u[0])

    @property
    def u_max(self) -> float:
        """Highest lateral coordinate [m] (field side end)."""
        return float(self.u[-1])

    def to_file_lateral_mm(self, u):
        """The file's lateral coordinate [mm] of canonical ``u`` [m] (scalar or array): ``lateral_sign * u * 1000``."""
        return self.lateral_sign * np.asarray(u, dtype=np.float64) * 1000.0

    def from_file_lateral_mm(self, y_file_mm):
        """Canonical ``u`` [m] of the file's lateral coordinate [mm]; inverse of :meth:`to_file_lateral_mm`."""
        return self.lateral_sign * np.asarray(y_file_mm, dtype=np.float64) / 1000.0

    def contact_z_mm(self) -> np.ndarray:
        """Heights in CONTACT's convention [mm], shape ``(n,)``: z down for both kinds (wheel ``h``, rail ``-h``)."""
        sign = 1.0 if self.kind == "wheel" else -1.0
        return sign * self.h * 1000.0


# ---------------------------------------------------------------------------------------------
# Validation shared by all readers
# ---------------------------------------------------------------------------------------------


def _line_of(lines: np.ndarray, i: int) -> int | None:
    return int(lines[i]) if lines is not None and 0 <= i < len(lines) else None


def _check_kind(kind, path) -> str:
    if kind not in _KINDS:
        raise ProfileError(path, f"kind = {kind!r}: expected 'wheel' or 'rail'")
    return kind


def _apply_bounds(path, y_file, arrays, bounds):
    if bounds is None:
        return arrays
    try:
        if isinstance(bounds, (str, bytes)) or len(bounds) != 2:
            raise TypeError
        lo, hi = (float(b) for b in bounds)
    except (TypeError, ValueError):
        raise ProfileError(path, f"bounds = {bounds!r}: expected (ymin_mm, ymax_mm)") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ProfileError(path, f"bounds = {bounds!r}: expected finite ymin_mm < ymax_mm")
    keep = (y_file >= lo) & (y_file <= hi)
    return [a[keep] for a in arrays]


def _finalise(
    path,
    kind: str,
    y_mm: np.ndarray,
    z_mm: np.ndarray,
    lines: np.ndarray,
    *,
    lateral_sign: float,
    bounds,
    units_hint: str,
    direction_hint: str,
    name: str | None,
    suggested_smoothing: float = 0.0,
    trim: bool = False,
) -> Profile:
    """Validate points in CONTACT's convention and build the canonical :class:`Profile`.

    Args:
        y_mm, z_mm: shape ``(n,)``, CONTACT convention after the file's options: y [mm] toward the
            field side, z [mm] down (wheel: ``r - r0``; rail: depth below the reference).
        lines: shape ``(n,)``, 1-based line number of each point in the file.
        lateral_sign: maps to the file's lateral coordinate, ``y_file = lateral_sign * y_mm``.
        bounds: ``(ymin_mm, ymax_mm)`` in the file's lateral coordinate, or None.
        units_hint: how the units were given (used in the span message).
        direction_hint: which option sets the lateral direction (used in the plausibility message).
        trim: keep only the longest run of points with a strictly monotone lateral coordinate
            that contains the highest point (a wheel's flange tip, a rail's top), cutting folds
            such as undercut gauge faces, measured flange backs or vertical flanks (warned).

    Order: coordinates below 1e-12 mm read as 0, bounds, point count, span (units), coordinate
    magnitude (<= MAX_COORD_MM) and height range (<= MAX_HEIGHT_RANGE_MM: spikes), consecutive exact duplicates (dropped, warned),
    direction (a decreasing file is reversed), vertical segments and back-tracking (rejected,
    naming the line), conversion to canonical, plausibility (wheel flange on the low-u half;
    rail top not at an end).
    """
    y_mm = np.asarray(y_mm, dtype=np.float64)
    z_mm = np.asarray(z_mm, dtype=np.float64)
    # Coordinates below any measuring resolution are 0: their differences are then never subnormal,
    # whose arithmetic Taichi's flush-to-zero mode would change (taichi_wr._numbers).
    y_mm = np.where(np.abs(y_mm) < RESOLUTION_MM, 0.0, y_mm)
    z_mm = np.where(np.abs(z_mm) < RESOLUTION_MM, 0.0, z_mm)
    y_mm, z_mm, lines = _apply_bounds(path, lateral_sign * y_mm, [y_mm, z_mm, lines], bounds)
    after = " after bounds" if bounds is not None else ""
    if y_mm.size < MIN_POINTS:
        raise ProfileError(path, f"only {y_mm.size} points{after}; at least {MIN_POINTS} are needed")
    span = float(y_mm.max() - y_mm.min())
    if span < MIN_SPAN_MM:
        raise ProfileError(
            path,
            f"lateral span is only {span:.6g} mm although the units are {units_hint}; "
            "values this small suggest the file is in metres",
        )
    if span > MAX_SPAN_MM:
        raise ProfileError(
            path,
            f"lateral span is {span:.6g} mm (units {units_hint}); a wheel or rail profile spans "
            "about 60-150 mm: the file may be in micrometres, or the columns are wrong",
        )

    for coord, axis in ((y_mm, "lateral"), (z_mm, "vertical")):
        big = np.flatnonzero(~(np.abs(coord) <= MAX_COORD_MM))
        if big.size:
            i = int(big[0])
            raise ProfileError(
                path,
                f"{axis} coordinate {coord[i]:.6g} mm (after the file's options, units {units_hint}) is beyond "
                f"+-{MAX_COORD_MM:g} mm: a damaged value or the wrong units",
                line=_line_of(lines, i),
            )

    height = float(z_mm.max() - z_mm.min())
    if height > MAX_HEIGHT_RANGE_MM:
        i = int(np.argmax(np.abs(z_mm - np.median(z_mm))))
        raise ProfileError(
            path,
            f"the heights span {height:.6g} mm (units {units_hint}); a wheel or rail profile spans at most about "
            f"{MAX_HEIGHT_RANGE_MM:g} mm: the point at line {_line_of(lines, i)} (z = {z_mm[i]:.6g} mm) is the "
            "farthest off (a spike, a damaged value or the wrong units?)",
            line=_line_of(lines, i),
        )
    # Consecutive exact duplicates: drop with one warning.
    dup = (np.diff(y_mm) == 0.0) & (np.diff(z_mm) == 0.0)
    if np.any(dup):
        first = _line_of(lines, int(np.argmax(dup)) + 1)
        keep = np.r_[True, ~dup]
        warnings.warn(
            f"{path}: dropped {int(dup.sum())} exact duplicate point(s), the first at line {first}",
            ProfileWarning,
            stacklevel=3,
        )
        y_mm, z_mm, lines = y_mm[keep], z_mm[keep], lines[keep]

    if trim:
        y_mm, z_mm, lines = _trim_folds(path, kind, y_mm, z_mm, lines)
    if y_mm[-1] < y_mm[0]:
        y_mm, z_mm, lines = y_mm[::-1], z_mm[::-1], lines[::-1]
    dy = np.diff(y_mm)
    bad = np.flatnonzero(dy <= 0.0)
    if bad.size:
        i = int(bad[0])
        a, b = _line_of(lines, i), _line_of(lines, i + 1)
        y_file_a, y_file_b = lateral_sign * y_mm[i], lateral_sign * y_mm[i + 1]
        if a is not None and b is not None and a > b:  # reversed file: report in file order
            a, b, y_file_a, y_file_b = b, a, y_file_b, y_file_a
        if dy[i] == 0.0:
            raise ProfileError(
                path,
                f"vertical segment: lines {a} and {b} have the same lateral coordinate "
                f"y = {y_file_a:.6g} mm but different heights; "
                "the profile must be a function of y: cut the vertical part off with "
                "bounds=(ymin_mm, ymax_mm) in the file's lateral coordinate",
                line=b,
            )
        raise ProfileError(
            path,
            f"lateral coordinate is not monotone: it goes back from y = {y_file_a:.6g} mm (line {a}) "
            f"to y = {y_file_b:.6g} mm (line {b}) (e.g. a measured flange back or rim face); "
            "cut that part off with bounds=(ymin_mm, ymax_mm) in the file's lateral coordinate",
            line=b,
        )

    u = y_mm / 1000.0
    h = (z_mm if kind == "wheel" else -z_mm) / 1000.0
    i_top = int(np.argmax(h))
    if kind == "wheel":
        if u[i_top] > 0.5 * (u[0] + u[-1]):
            raise ProfileError(
                path,
                f"the flange tip (highest h = {h[i_top] * 1e3:.4g} mm at y = "
                f"{lateral_sign * u[i_top] * 1e3:.6g} mm in the file) is on the field-side half of "
                f"the profile: the flange must be at negative lateral coordinate; check {direction_hint}",
            )
    elif i_top in (0, u.size - 1):
        raise ProfileError(
            path,
            f"the top of the rail (highest point, h = {h[i_top] * 1e3:.4g} mm) is at an end of the "
            "profile, not on the head: the vertical direction is probably wrong (z up/down option)",
        )
    else:
        radius = _crown_radius(u, h, i_top)
        if radius < RAIL_CROWN_RADIUS_MIN:
            raise ProfileError(
                path,
                f"the top of the rail (y = {lateral_sign * u[i_top] * 1e3:.6g} mm in the file) is rounded with "
                f"a radius of about {radius * 1e3:.3g} mm; rail crowns are much flatter (R300 on 60E1, "
                f"> {RAIL_CROWN_RADIUS_MIN * 1e3:.0f} mm even worn): is this a wheel profile, or is z the wrong way?",
            )
    return Profile(
        kind=kind,
        u=u,
        h=h,
        source=str(path),
        lateral_sign=lateral_sign,
        name=name if name is not None else Path(str(path)).stem,
        suggested_smoothing=float(suggested_smoothing),
    )


def _trim_folds(path, kind, y_mm, z_mm, lines):
    """The longest strictly monotone run of points containing the highest point (see _finalise)."""
    h = z_mm if kind == "wheel" else -z_mm
    top = int(np.argmax(h))
    dy = np.diff(y_mm)
    direction = 1.0 if np.count_nonzero(dy > 0) >= np.count_nonzero(dy < 0) else -1.0
    bad = np.flatnonzero(direction * dy <= 0.0)  # step i -> i + 1 folds back (or is vertical)
    lo = int(bad[bad < top].max()) + 1 if np.any(bad < top) else 0
    hi = int(bad[bad >= top].min()) if np.any(bad >= top) else y_mm.size - 1
    if lo > 0 or hi < y_mm.size - 1:
        warnings.warn(
            f"{path}: trim: kept the monotone part from line {_line_of(lines, lo)} to line "
            f"{_line_of(lines, hi)} ({hi - lo + 1} of {y_mm.size} points) around the highest point",
            ProfileWarning,
            stacklevel=4,
        )
    if hi - lo + 1 < MIN_POINTS:
        raise ProfileError(path, f"trim: only {hi - lo + 1} monotone points around the highest point; at least {MIN_POINTS} are needed")
    return y_mm[lo : hi + 1], z_mm[lo : hi + 1], lines[lo : hi + 1]


#: Smallest plausible radius of a rail's crown [m] (a wheel flange tip is about 12 mm).
RAIL_CROWN_RADIUS_MIN = 0.03


def _crown_radius(u: np.ndarray, h: np.ndarray, i_top: int, half_width: float = 0.003) -> float:
    """Radius [m] of the parabola fitted to the rail's top +-3 mm (robust to measurement noise)."""
    sel = np.abs(u - u[i_top]) <= half_width
    if sel.sum() < 5:
        return np.inf
    du = u[sel] - u[i_top]
    coef = np.polyfit(du, h[sel], 2)
    return np.inf if coef[0] >= 0 else float(-1.0 / (2.0 * coef[0]))

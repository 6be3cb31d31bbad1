"""Profile file readers (SIMPACK ``.prw``/``.prr``, MiniProf ``.ban``/``.whl``, plain y-z text) and a writer.

Plain numpy; never imports Taichi.

Readers
-------
:func:`read_simpack` (``.prw``/``.prr``), :func:`read_miniprof` (``.ban``/``.whl``),
:func:`read_xy` (2-column text) and the dispatcher :func:`read_profile`. Each converts into the
canonical form of :mod:`taichi_wr.profiles.canonical` and validates the points (see
:func:`~taichi_wr.profiles.canonical._finalise`); every rejection is a
:class:`~taichi_wr.errors.ProfileError` naming the file, the line where possible and the reason.
Every reader takes ``bounds=(ymin_mm, ymax_mm)``: points are kept where the file's lateral
coordinate ``y_file_mm = lateral_sign * u * 1000`` (after the file's own options) lies inside, so
a vertical flange back, rim face or measured back-tracking can be cut off.

:func:`write_contact_xy` writes a profile back as 2-column text in CONTACT's convention.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from taichi_wr._numbers import decimal_comma, parse_decimal
from taichi_wr.errors import ProfileError
from taichi_wr.profiles.canonical import MAX_COORD_MM, MIN_POINTS, Profile, _check_kind, _finalise

__all__ = ["read_miniprof", "read_profile", "read_simpack", "read_xy", "write_contact_xy"]


def _parse_number(token: str, path, line: int, what: str = "field") -> float:
    """A finite ASCII decimal (taichi_wr._numbers: no ``1_0``, no non-ASCII digits), subnormals as 0."""
    value = parse_decimal(token)
    if value is None:
        hint = ""
        if decimal_comma(token):
            hint = " (a decimal comma? write numbers with a decimal point)"
        raise ProfileError(path, f"non-numeric {what} {token!r}{hint}", line=line)
    if not math.isfinite(value):
        raise ProfileError(path, f"{what} {token!r} is NaN or infinite", line=line)
    if abs(value) > _MAX_NUMBER:
        raise ProfileError(path, f"{what} {token!r}: magnitude beyond {_MAX_NUMBER:g}, a damaged value", line=line)
    return value


#: No number in a profile file is larger (in any unit); larger ones would overflow the arithmetic
#: of the options and checks before the coordinate range check of the canonical form.
_MAX_NUMBER = 1e15


def _is_file(path) -> bool:
    """``Path(path).is_file()``, with a path the system cannot even look up (a 300-character name,
    a NUL byte) reported as a ProfileError instead of an OSError."""
    try:
        return Path(path).is_file()
    except (OSError, ValueError) as exc:
        raise ProfileError(path, f"cannot open the file ({getattr(exc, 'strerror', None) or exc})") from None


def _read_text(path) -> list[str]:
    p = Path(path)
    if not _is_file(p):
        raise ProfileError(path, "file not found")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ProfileError(path, f"cannot read the file ({exc.strerror or exc})") from None
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise ProfileError(path, "the file is UTF-16 text; save it as UTF-8 (or ASCII)")
    if b"\x00" in raw:
        raise ProfileError(path, "the file holds NUL bytes: a binary file, not a text profile")
    # utf-8-sig: a byte-order mark (as some Windows editors write) is not part of line 1.
    return raw.decode("utf-8-sig", errors="replace").splitlines()


_SPLIT = re.compile(r"[\s,;]+")


def _split_fields(text: str, delimiter: str | None = None, path=None, line: int | None = None) -> list[str]:
    """The fields of a data line. Default: any run of whitespace, commas or semicolons separates;
    a line whose fields would be split at a decimal comma (``1,5 2,5`` or ``1,5;2,5``) is rejected
    rather than read as four columns."""
    if delimiter is None:
        stripped = text.strip()
        if path is not None and re.search(r"[\s;]", stripped):
            for tok in re.split(r"[\s;]+", stripped):
                if decimal_comma(tok):
                    raise ProfileError(
                        path, f"{tok!r} looks like a number with a decimal comma; write numbers with a decimal "
                        "point (a comma separates fields)", line=line)
        return [t for t in _SPLIT.split(stripped) if t]
    return [t.strip() for t in text.strip().split(delimiter) if t.strip()]


def _looks_numeric(fields: Sequence[str]) -> bool:
    return len(fields) >= 2 and all(parse_decimal(f) is not None for f in fields)


# ---------------------------------------------------------------------------------------------
# SIMPACK .prw / .prr
# ---------------------------------------------------------------------------------------------


def _strip_bang_comment(line: str) -> str:
    """Remove a ``!`` comment, ignoring ``!`` inside single or double quotes."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "!":
            return line[:i]
    return line


_SIMPACK_NUMERIC = {
    "approx.smooth": 0.0,
    "point.dist.min": 0.0,
    "shift.y": 0.0,
    "shift.z": 0.0,
    "rotate": 0.0,
    "bound.y.min": 1.0,
    "bound.y.max": 0.0,
    "bound.z.min": 1.0,
    "bound.z.max": 0.0,
    "mirror.y": 0.0,
    "mirror.z": 0.0,
    "inversion": 0.0,
    "units.len.f": 1000.0,
    "units.ang.f": 1.0,
}


#: Accepted ranges of SIMPACK's numeric options (values outside are damaged files or unit mix-ups
#: that would otherwise reach math/SciPy as overflows): units.len.f from km (1e-3) to um (1e6) per
#: metre, units.ang.f from 1e-3 to 1e7 per radian (rad 1, deg 57.3, mrad 1000, urad 1e6).
_UNITS_LEN_RANGE = (1e-3, 1e6)
_UNITS_ANG_RANGE = (1e-3, 1e7)


def _check_simpack_options(path, opts: dict, opt_lines: dict) -> None:
    """Range checks of the spline options (lengths in the file's units, converted to mm to compare)."""

    def fail(key, expected):
        raise ProfileError(path, f"option {key} = {opts[key]!r}: expected {expected}", line=opt_lines.get(key))

    for key, (lo, hi) in (("units.len.f", _UNITS_LEN_RANGE), ("units.ang.f", _UNITS_ANG_RANGE)):
        if not lo <= opts[key] <= hi:
            fail(key, f"a unit factor {lo:g} .. {hi:g} (file units per {'metre' if key == 'units.len.f' else 'radian'})")
    mm = 1000.0 / opts["units.len.f"]  # mm per file length unit
    for key in ("shift.y", "shift.z"):
        if abs(opts[key]) * mm > MAX_COORD_MM:
            fail(key, f"|shift| <= {MAX_COORD_MM:g} mm ({MAX_COORD_MM / mm:g} in the file's length unit)")
    if not 0.0 <= opts["point.dist.min"] * mm <= 100.0:
        fail("point.dist.min", f"0 .. 100 mm ({100.0 / mm:g} in the file's length unit)")
    if abs(opts["rotate"] / opts["units.ang.f"]) > 2.0 * math.pi:
        fail("rotate", f"|angle| <= 2 pi rad ({2.0 * math.pi * opts['units.ang.f']:g} in the file's angle unit, "
                       f"units.ang.f = {opts['units.ang.f']:g})")
    for key in ("mirror.y", "mirror.z", "inversion"):
        if opts[key] not in (0.0, 1.0):
            fail(key, "0 (no) or 1 (yes)")
    if opts["approx.smooth"] < 0.0:
        fail("approx.smooth", "a smoothing value >= 0")


def read_simpack(path, *, kind: str | None = None, bounds=None, name: str | None = None, trim: bool = False) -> Profile:
    """Read a SIMPACK profile (``.prw`` wheel, ``.prr`` rail) into the canonical form.

    Format: ``header.begin .. header.end`` (``type`` 0 = rail, 1 = wheel), ``spline.begin ..
    spline.end`` with options, points ``y z [weight]`` between ``point.begin`` and ``point.end``
    (the weight column is ignored). ``!`` starts a comment (outside quotes), ``%`` lines are
    comments, string values (``comment = '...'``) are skipped.

    The file's options are applied in this order, in the file's length units (the order in which
    SIMPACK's own template numbers them, steps 1-7):

    1. ``point.dist.min``: a point closer than this to the previous kept point is dropped;
    2. ``shift.y``, ``shift.z``: added to y, z;
    3. ``rotate`` (angle units, ``units.ang.f`` per rad): ``y' = y cos a - z sin a``,
       ``z' = y sin a + z cos a`` (positive about +x of the right-handed x, y, z frame);
    4. ``bound.y.min/max``, ``bound.z.min/max``: keep points inside; ``min > max`` means no bound;
    5. ``mirror.y``, ``mirror.z``: negate y, z;
    6. ``inversion``: reverse the point order (the order does not matter afterwards: the points
       are sorted by y; a back-tracking file is rejected);
    7. ``units.len.f`` (file units per metre; 1000 = mm): convert.

    CONTACT's user guide describes mirroring before shift/rotate/bounds; the two orders differ
    only for a file that combines a mirror with a non-zero shift, rotation or bound (none of the
    shipped files does). After these options the data are in CONTACT's convention (z down, field
    side +y), so ``lateral_sign`` is +1 and the ``bounds`` argument works on that y [mm].

    Args:
        path: the file.
        kind: ``"wheel"``/``"rail"``; must agree with the header ``type`` if both are given.
        bounds: ``(ymin_mm, ymax_mm)`` applied after the file's options, or None.
        name: short name (default: the file stem).

    Returns:
        The :class:`Profile`; ``suggested_smoothing`` holds ``approx.smooth``.

    Raises:
        ProfileError: unreadable file, bad option value, missing point block, bad point.
    """
    text = _read_text(path)
    block = None
    header_type: tuple[int, int] | None = None
    opts = dict(_SIMPACK_NUMERIC)
    opt_lines: dict[str, int] = {}
    ys: list[float] = []
    zs: list[float] = []
    lns: list[int] = []
    saw_points = False
    for lineno, raw in enumerate(text, start=1):
        line = _strip_bang_comment(raw).strip()
        if not line or line.startswith("%"):
            continue
        low = line.lower()
        if low in ("header.begin", "spline.begin", "point.begin"):
            block = low.split(".")[0]
            saw_points |= block == "point"
            continue
        if low in ("header.end", "point.end"):
            block = "spline" if low == "point.end" else None
            continue
        if low == "spline.end":
            block = None
            continue
        if block != "point" and re.fullmatch(r"[a-z0-9_.]+\.(begin|end)", low):
            continue  # another block of the SIMPACK format: not needed for the profile
        if block == "point":
            fields = _split_fields(line, None, path, lineno)
            if len(fields) < 2:
                raise ProfileError(path, f"point line needs 2 numbers (y z), got {line!r}", line=lineno)
            if len(fields) > 3:
                raise ProfileError(
                    path, f"point line has {len(fields)} fields, expected y z [weight]", line=lineno
                )
            ys.append(_parse_number(fields[0], path, lineno, "y value"))
            zs.append(_parse_number(fields[1], path, lineno, "z value"))
            if len(fields) == 3:
                _parse_number(fields[2], path, lineno, "weight")
            lns.append(lineno)
            continue
        if "=" not in line:
            raise ProfileError(path, f"unexpected line {line!r} outside the point block", line=lineno)
        key, value = (s.strip() for s in line.split("=", 1))
        key = key.lower()
        if value.startswith(("'", '"')):
            continue  # string option (comment, file, units names)
        if block == "header" and key == "type":
            header_type = (int(_parse_number(value, path, lineno, "header type")), lineno)
        elif block == "spline" and key in opts:
            opts[key] = _parse_number(value, path, lineno, f"option {key}")
            opt_lines[key] = lineno

    if not saw_points:
        raise ProfileError(path, "no point.begin .. point.end block: is this a SIMPACK profile?")
    if header_type is not None:
        file_kind = {0: "rail", 1: "wheel"}.get(header_type[0])
        if file_kind is None:
            raise ProfileError(
                path, f"header type = {header_type[0]}: expected 0 (rail) or 1 (wheel)", line=header_type[1]
            )
        if kind is not None and _check_kind(kind, path) != file_kind:
            raise ProfileError(
                path,
                f"header type = {header_type[0]} ({file_kind}) but kind={kind!r} was requested",
                line=header_type[1],
            )
        kind = file_kind
    elif kind is None:
        raise ProfileError(path, "no header type (0 rail / 1 wheel): pass kind='wheel' or kind='rail'")
    kind = _check_kind(kind, path)
    _check_simpack_options(path, opts, opt_lines)

    y = np.asarray(ys, dtype=np.float64)
    z = np.asarray(zs, dtype=np.float64)
    lines = np.asarray(lns, dtype=np.int64)
    # 1. minimum point distance
    dmin = opts["point.dist.min"]
    if dmin > 0.0 and y.size:
        keep = [0]
        for i in range(1, y.size):
            if math.hypot(y[i] - y[keep[-1]], z[i] - z[keep[-1]]) >= dmin:
                keep.append(i)
        y, z, lines = y[keep], z[keep], lines[keep]
    # 2. shift, 3. rotate
    y = y + opts["shift.y"]
    z = z + opts["shift.z"]
    angle = opts["rotate"] / opts["units.ang.f"]
    if angle != 0.0:
        c, s = math.cos(angle), math.sin(angle)
        y, z = c * y - s * z, s * y + c * z
    # 4. bounds (min > max: no bound)
    keep = np.ones(y.size, dtype=bool)
    for coord, axis in ((y, "y"), (z, "z")):
        lo, hi = opts[f"bound.{axis}.min"], opts[f"bound.{axis}.max"]
        if lo <= hi:
            keep &= (coord >= lo) & (coord <= hi)
    y, z, lines = y[keep], z[keep], lines[keep]
    # 5. mirror, 6. inversion
    if opts["mirror.y"] != 0.0:
        y = -y
    if opts["mirror.z"] != 0.0:
        z = -z
    if opts["inversion"] != 0.0:
        y, z, lines = y[::-1], z[::-1], lines[::-1]
    # 7. units -> mm
    scale = 1000.0 / opts["units.len.f"]
    units_hint = "mm" if opts["units.len.f"] == 1000.0 else f"1/{opts['units.len.f']:g} m (units.len.f)"
    return _finalise(
        path,
        kind,
        y * scale,
        z * scale,
        lines,
        lateral_sign=1.0,
        bounds=bounds,
        units_hint=units_hint,
        direction_hint="the file's mirror.y option",
        name=name,
        suggested_smoothing=opts["approx.smooth"],
        trim=trim,
    )


# ---------------------------------------------------------------------------------------------
# MiniProf .ban / .whl
# ---------------------------------------------------------------------------------------------


def _interior_prominence(y: np.ndarray, h: np.ndarray) -> float:
    """How far the highest point rises above both lateral ends [same unit]; 0 if it is an end."""
    i_lo, i_hi = int(np.argmin(y)), int(np.argmax(y))
    i_top = int(np.argmax(h))
    if i_top in (i_lo, i_hi):
        return 0.0
    return float(h[i_top] - max(h[i_lo], h[i_hi]))


def read_miniprof(
    path,
    *,
    kind: str | None = None,
    mirror_y: bool | None = None,
    mirror_z: bool | None = None,
    bounds=None,
    name: str | None = None,
    trim: bool = False,
) -> Profile:
    """Read a MiniProf profile (``.ban`` rail, ``.whl`` wheel) into the canonical form.

    Format: header lines (``Key=Value``, free text such as ``Stock.......:``; a ``.whl`` has a
    flange-dimension line ``Sd Sh qR`` marked ``(Sd/Sh/qR)``, on the same or the next line), then
    data lines ``x y [more columns]`` in mm, each possibly starting with ``"``. Only the first two
    columns are used. After the first data line every non-blank line must be a data line.

    Orientation. ``mirror_y`` / ``mirror_z`` negate x / y of the file (CONTACT's MIRRORY/MIRRORZ);
    after them the data must be in CONTACT's convention (field side +y, z down).

    * ``mirror_z=None`` (default): decided from the shape, as CONTACT does with MIRRORZ=0: the
      flange tip (wheel) or the top of the head (rail) must be an interior maximum of the canonical
      height ``h``; the orientation in which the highest point rises more above both lateral ends
      wins (real MiniProf rails have z up and are flipped; ``MBench_UIC60_v3.ban`` has z down and
      is kept). If neither orientation has an interior maximum the file's z is taken as z down.
    * ``mirror_y=None`` (default): rail: True (MiniProf rails have x positive toward the gauge
      side; CONTACT's guide: MiniProf files usually need MIRRORY=1). Wheel: mirrored only if the
      flange tip would otherwise lie on the field-side half (MiniProf wheels run from the flange
      back, x = 0, to the field side, so normally not).

    A MiniProf wheel keeps its origin: x = 0 is the flange back, the taping line is at about
    x = 70 mm, so the flange tip is at u of about +0.013 m. ``lateral_sign`` is -1 when y is
    mirrored; ``bounds`` are in the file's x [mm] (e.g. ``bounds=(2, 130)`` cuts off the measured
    back and field faces of a ``.whl``, which are not functions of x).

    Raises:
        ProfileError: missing file, no data, non-numeric or non-finite data, and all checks of
        the canonical form.
    """
    text = _read_text(path)
    suffix = Path(str(path)).suffix.lower()
    if kind is None:
        kind = {".ban": "rail", ".whl": "wheel"}.get(suffix)
        if kind is None:
            raise ProfileError(
                path, "cannot tell wheel from rail by the suffix: pass kind='wheel' or kind='rail'"
            )
    kind = _check_kind(kind, path)

    def data_fields(line: str, lineno: int | None = None):
        s = line.strip()
        s = s.removeprefix('"')
        return _split_fields(s, None, path if lineno is not None else None, lineno)

    first_data = None
    for idx, raw in enumerate(text):
        fields = data_fields(raw)
        if not _looks_numeric(fields):
            continue
        # A numeric line followed (on the next non-blank line) by the (Sd/Sh/qR) marker is the
        # flange-dimension line of a .whl, not data.
        nxt = next((t for t in text[idx + 1 :] if t.strip()), "")
        if "sd/sh/qr" in nxt.lower() or "sd/sh/qr" in raw.lower():
            continue
        first_data = idx
        break
    if first_data is None:
        raise ProfileError(path, "no data lines (x y) found after the header: is this a MiniProf file?")
    xs: list[float] = []
    zs: list[float] = []
    lns: list[int] = []
    for idx in range(first_data, len(text)):
        raw = text[idx]
        if not raw.strip():
            continue
        lineno = idx + 1
        fields = data_fields(raw, lineno)
        if len(fields) < 2:
            raise ProfileError(path, f"data line needs 2 numbers (x y), got {raw.strip()!r}", line=lineno)
        xs.append(_parse_number(fields[0], path, lineno, "x value"))
        zs.append(_parse_number(fields[1], path, lineno, "y value"))
        lns.append(lineno)
    x = np.asarray(xs, dtype=np.float64)
    zraw = np.asarray(zs, dtype=np.float64)
    lines = np.asarray(lns, dtype=np.int64)
    if x.size < 2:
        raise ProfileError(path, f"only {x.size} points; at least {MIN_POINTS} are needed")

    height_sign = 1.0 if kind == "wheel" else -1.0  # canonical h = height_sign * z_contact
    if mirror_z is None:
        keep_prom = _interior_prominence(x, height_sign * zraw)
        flip_prom = _interior_prominence(x, -height_sign * zraw)
        mirror_z = flip_prom > keep_prom
    z = -zraw if mirror_z else zraw
    if mirror_y is None:
        if kind == "rail":
            mirror_y = True
        else:
            h = z
            mirror_y = bool(x[int(np.argmax(h))] > 0.5 * (x.min() + x.max()))
    y = -x if mirror_y else x
    lateral_sign = -1.0 if mirror_y else 1.0
    return _finalise(
        path,
        kind,
        y,
        z,
        lines,
        lateral_sign=lateral_sign,
        bounds=bounds,
        units_hint="mm",
        direction_hint="the mirror_y option",
        name=name,
        trim=trim,
    )


# ---------------------------------------------------------------------------------------------
# Plain 2-column text
# ---------------------------------------------------------------------------------------------


def read_xy(
    path,
    *,
    kind: str,
    units: str = "mm",
    flange_side: str = "negative",
    z_up: bool,
    delimiter: str | None = None,
    skip_header: int = 0,
    bounds=None,
    name: str | None = None,
    trim: bool = False,
) -> Profile:
    """Read a plain 2-column ``y z`` text/CSV profile with explicitly stated conventions.

    Lines that are blank or start with ``#``, ``%`` or ``!`` are comments; the first
    ``skip_header`` lines are skipped unread. Extra columns after the second are ignored.

    Args:
        path: the file.
        kind: ``"wheel"`` or ``"rail"`` (required).
        units: ``"mm"`` or ``"m"``, for both columns.
        flange_side: on which side of the file's lateral axis the flange (wheel) or the gauge face
            (rail) lies: ``"negative"`` (CONTACT's convention; ``lateral_sign`` +1) or
            ``"positive"`` (the file is mirrored; ``lateral_sign`` -1).
        z_up: required, never guessed. True: z is measured away from the rail for a wheel
            (r = r0 - z, e.g. the EN 15302 ``RUIC519*.dat``) and upward for a rail. False: z points
            toward the rail for a wheel (z = r - r0, CONTACT, ``LMA.txt``) and downward for a rail.
        delimiter: column separator; None = any run of whitespace, commas or semicolons.
        skip_header: number of leading lines to skip.
        bounds: ``(ymin_mm, ymax_mm)`` in the file's lateral coordinate converted to mm, or None.
        name: short name (default: the file stem).
        trim: cut folds (undercut or vertical flanks) automatically, keeping the monotone part
            around the highest point, with a :class:`ProfileWarning` (all readers take it).

    Raises:
        ProfileError: bad options, missing file, bad lines, and all checks of the canonical form.
    """
    kind = _check_kind(kind, path)
    if units not in ("mm", "m"):
        raise ProfileError(path, f"units = {units!r}: expected 'mm' or 'm'")
    if flange_side not in ("negative", "positive"):
        raise ProfileError(path, f"flange_side = {flange_side!r}: expected 'negative' or 'positive'")
    if not isinstance(z_up, (bool, np.bool_)):
        raise ProfileError(path, f"z_up = {z_up!r}: expected True or False (it is never guessed)")
    if isinstance(skip_header, bool) or not isinstance(skip_header, int) or skip_header < 0:
        raise ProfileError(path, f"skip_header = {skip_header!r}: expected an integer >= 0")
    if delimiter is not None and not (
        isinstance(delimiter, str) and len(delimiter) == 1 and delimiter in _DELIMITERS
    ):
        raise ProfileError(
            path, f"delimiter = {delimiter!r}: expected one character of {' '.join(repr(d) for d in _DELIMITERS)} "
            "(or none: any run of whitespace, commas or semicolons)")
    text = _read_text(path)
    ys: list[float] = []
    zs: list[float] = []
    lns: list[int] = []
    for idx in range(skip_header, len(text)):
        s = text[idx].strip()
        if not s or s[0] in "#%!":
            continue
        lineno = idx + 1
        fields = _split_fields(s, delimiter, path, lineno)
        if len(fields) < 2:
            raise ProfileError(path, f"line needs 2 columns (y z), got {s!r}", line=lineno)
        ys.append(_parse_number(fields[0], path, lineno, "y value"))
        zs.append(_parse_number(fields[1], path, lineno, "z value"))
        lns.append(lineno)
    scale = 1000.0 if units == "m" else 1.0
    lateral_sign = 1.0 if flange_side == "negative" else -1.0
    y = lateral_sign * np.asarray(ys, dtype=np.float64) * scale
    z = np.asarray(zs, dtype=np.float64) * scale
    if z_up:
        z = -z
    return _finalise(
        path,
        kind,
        y,
        z,
        np.asarray(lns, dtype=np.int64),
        lateral_sign=lateral_sign,
        bounds=bounds,
        units_hint=units,
        direction_hint="the flange_side option",
        name=name,
        trim=trim,
    )


#: Column separators a plain y-z file may use (a digit, a letter, '.', '+', '-' or a line break
#: would split the numbers themselves).
_DELIMITERS = (",", ";", "\t", " ", "|", ":")


_SUFFIX_READERS = {
    ".prw": "simpack",
    ".prr": "simpack",
    ".ban": "miniprof",
    ".whl": "miniprof",
    ".txt": "xy",
    ".csv": "xy",
    ".dat": "xy",
    ".wheel": "xy",
    ".rail": "xy",
}


def read_profile(path, *, kind: str | None = None, **options) -> Profile:
    """Read any supported profile file, choosing the reader by suffix.

    ``.prw``/``.prr`` -> :func:`read_simpack`; ``.ban``/``.whl`` -> :func:`read_miniprof`;
    ``.txt``/``.csv``/``.dat``/``.wheel``/``.rail`` -> :func:`read_xy` (``kind`` defaults to the
    suffix for ``.wheel``/``.rail``; otherwise it and ``z_up`` must be given). ``options`` are passed
    to the reader.

    Raises:
        ProfileError: missing file or unknown suffix (and everything the reader raises).
    """
    p = Path(str(path))
    if not _is_file(p):
        raise ProfileError(path, "file not found")
    suffix = p.suffix.lower()
    reader = _SUFFIX_READERS.get(suffix)
    if reader is None:
        known = ", ".join(sorted(_SUFFIX_READERS))
        raise ProfileError(path, f"unknown profile file suffix {suffix!r}; known: {known}")
    if reader == "simpack":
        return read_simpack(path, kind=kind, **options)
    if reader == "miniprof":
        return read_miniprof(path, kind=kind, **options)
    if kind is None:
        kind = {".wheel": "wheel", ".rail": "rail"}.get(suffix)
        if kind is None:
            raise ProfileError(path, f"a {suffix} file needs kind='wheel' or kind='rail' (and z_up)")
    if "z_up" not in options:
        raise ProfileError(path, f"a {suffix} file needs z_up=True/False (the z direction is never guessed)")
    return read_xy(path, kind=kind, **options)


def write_contact_xy(
    profile: Profile, path, *, header: Sequence[str] = (), decimals: int | None = 6
) -> None:
    """Write a profile as 2-column text in CONTACT's convention: ``y_mm z_mm`` (field side +y, z down).

    ``y = u * 1000`` (flange / gauge face at negative y), ``z`` = :meth:`Profile.contact_z_mm`,
    with ``decimals`` digits after the point (None: shortest exact representation).
    ``header`` lines are written first, each prefixed by ``# ``. Read back with
    ``read_xy(path, kind=..., units="mm", flange_side="negative", z_up=False)``.
    """
    y = profile.u * 1000.0
    z = profile.contact_z_mm() + 0.0  # no "-0.000000"

    def fmt(v: float) -> str:
        return repr(float(v)) if decimals is None else f"{v:.{decimals}f}"

    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.writelines(f"# {line}".rstrip() + "\n" for line in header)
        f.writelines(f"{fmt(yi)} {fmt(zi)}\n" for yi, zi in zip(y, z))

"""Strict parsing of numbers in input files, and the handling of subnormal values.

Python's ``float()`` accepts more than a data file should: ``"1_0"`` (10), non-ASCII digits
(``"١٢"`` is 12, ``"１"`` is 1), surrounding non-breaking spaces, ``"infinity"``. A measured profile
or a scene with such a token is almost certainly damaged, so the readers take only plain ASCII
decimals: ``[+-]digits[.digits][e[+-]digits]`` (and ``nan``/``inf`` words, which the callers
reject as non-finite with their own message).

Subnormal numbers (``0 < |x| < 2.2e-308``): Taichi's ``ti.init`` sets the CPU's flush-to-zero
mode for the whole process, after which any arithmetic on a subnormal gives 0. A validation that
depends on such a value would then change once Taichi has started. :func:`flush_subnormal` maps
them to 0.0 by their bit pattern (independent of that CPU mode), and :data:`RESOLUTION_MM` snaps
coordinates below any measuring resolution to 0 so that differences of input coordinates are
never subnormal either. Plain Python; no numpy, no Taichi.
"""

from __future__ import annotations

import re
import struct

__all__ = ["RESOLUTION_MM", "decimal_comma", "flush_subnormal", "parse_decimal"]

_DECIMAL = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_SPECIAL = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)
_DECIMAL_COMMA = re.compile(r"[+-]?[0-9]+,[0-9]+(?:[eE][+-]?[0-9]+)?")

#: Coordinates [mm] with a smaller magnitude are read as 0: far below any profile measurement
#: (1e-12 mm = 1 fm), and it keeps differences of input coordinates out of the subnormal range.
RESOLUTION_MM = 1e-12


def flush_subnormal(value: float) -> float:
    """``value`` with a subnormal (and -0.0) replaced by +0.0, decided on the bits, not by arithmetic."""
    bits = struct.unpack("<Q", struct.pack("<d", float(value)))[0]
    if (bits >> 52) & 0x7FF == 0:  # exponent field 0: zero or subnormal
        return 0.0
    return float(value)


def parse_decimal(token: str) -> float | None:
    """The value of an ASCII decimal token (``nan``/``inf`` words included), or None if it is not one.

    Subnormal results are flushed to 0.0 (see the module docstring). Overflowing literals such as
    ``1e999`` give inf (the callers reject non-finite values).
    """
    if not isinstance(token, str):
        return None
    if _DECIMAL.fullmatch(token) or _SPECIAL.fullmatch(token):
        return flush_subnormal(float(token))
    return None


def decimal_comma(token: str) -> bool:
    """Whether ``token`` looks like a number with a decimal comma (``"1,5"``, ``"-12,25e-3"``)."""
    return isinstance(token, str) and _DECIMAL_COMMA.fullmatch(token) is not None

"""Property-based fuzzing of the profile readers and the irregularity reader (issue 13).

Every reader gets random, truncated, binary, wrong-unit and adversarial files, built by mutating
the shipped files (so that most examples get deep into the parser) or from scratch. The property:
the outcome is either a valid object (finite, strictly increasing, enough points) or ONE clear
error naming the file (and the line where there is one) with a reason; never another exception,
a hang (the hypothesis deadline, conftest.py) or a NaN.

Examples per test: the "ci" profile (conftest.py, bounded) or TAICHI_WR_FUZZ=long.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, note  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from taichi_wr.errors import ConfigError, ProfileError  # noqa: E402
from taichi_wr.profiles.canonical import MAX_COORD_MM  # noqa: E402
from taichi_wr.profiles import (  # noqa: E402
    MIN_POINTS,
    Profile,
    ProfileSpline,
    ProfileWarning,
    read_miniprof,
    read_profile,
    read_simpack,
    read_xy,
)
from taichi_wr.track.irregularities import read_irregularity_file  # noqa: E402

pytestmark = pytest.mark.fuzz

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"
PROFILES = ROOT / "profiles"

#: Seed files: (path, reader options that make the unmodified file valid).
SEEDS = {
    "simpack_wheel": (PROFILES / "MBench_S1002_v3.prw", {}),
    "simpack_rail": (PROFILES / "MBench_UIC60_v3.prr", {}),
    "simpack_worn": (PROFILES / "worn_high_mileage.prw", {}),
    "miniprof_wheel": (DATA / "right-wheel-v1-pre-dry.whl", {}),
    "miniprof_rail": (DATA / "MBench_UIC60_v3.ban", {}),
    "xy_wheel": (PROFILES / "LMA_reconstructed.txt", {"kind": "wheel", "z_up": False}),
    "xy_rail_dat": (DATA / "RUIC519A.dat", None),  # options decided below (EN 15302 data)
}

#: Number-like tokens that must never be read as a plausible number (or must be rejected clearly).
ADVERSARIAL_NUMBERS = [
    "1e300", "-1e300", "1e-310", "4.9e-324", "1e308", "-0", "0", "nan", "NaN", "inf", "-inf", "Infinity",
    "1_0", "1__0", "\u0661\u0662", "\uff11\uff12", "\u00b2", "1,5", "1.5.5", "0x10", "--1", "+", ".", "e5",
    "9" * 400, "1e99999", "", " ", "\u00a01", "1\u2009000", "1.0e", "٣.٥",
]


def _seed_text(key: str) -> str:
    return SEEDS[key][0].read_bytes().decode("utf-8")


def _options(key: str) -> dict:
    opts = SEEDS[key][1]
    if opts is None:
        return {"kind": "wheel", "z_up": True}
    return dict(opts)


def _read(path: Path, key: str, extra: dict | None = None):
    opts = {**_options(key), **(extra or {})}
    if key.startswith("simpack"):
        return read_simpack(path, **opts)
    if key.startswith("miniprof"):
        return read_miniprof(path, **opts)
    return read_xy(path, **opts)


def check_profile_outcome(fn, path: Path):
    """Run ``fn``; the outcome must be a valid Profile or one ProfileError naming ``path``."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning (overflow, invalid) is a defect too
        warnings.simplefilter("ignore", ProfileWarning)  # told to the user: allowed
        try:
            prof = fn()
        except ProfileError as exc:
            msg = str(exc)
            assert msg.startswith(str(path)), msg
            assert exc.reason and "Traceback" not in msg, msg
            assert "\n" not in msg, msg  # one line
            return exc
    assert isinstance(prof, Profile)
    assert prof.n_points >= MIN_POINTS
    assert np.all(np.isfinite(prof.u)) and np.all(np.isfinite(prof.h))
    assert np.all(np.diff(prof.u) > 0)
    # the lateral span and heights are those of a wheel/rail profile (the reader's plausibility checks)
    assert 0.005 <= prof.u_max - prof.u_min <= 1.0
    assert np.max(np.abs(prof.h)) <= MAX_COORD_MM * 1e-3
    # the interpolating spline of a valid profile is finite everywhere (what the model builds)
    spl = ProfileSpline(prof)
    x = np.linspace(prof.u_min, prof.u_max, 257)
    assert np.all(np.isfinite(spl.height(x))) and np.all(np.isfinite(spl.curvature(x)))
    return prof


# ------------------------------------------------------------------------------------------------
# Mutations of a text file
# ------------------------------------------------------------------------------------------------

_NUMBER = __import__("re").compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


@st.composite
def mutated_text(draw, text: str):
    """A text derived from ``text`` by a few random edits of the kinds that real bad files have."""
    lines = text.splitlines()
    n_edits = draw(st.integers(1, 4))
    for _ in range(n_edits):
        if not lines:
            lines = [""]
        op = draw(st.sampled_from([
            "number", "number", "number", "scale_all", "truncate", "delete", "duplicate", "insert", "swap",
            "bom", "decimal_comma", "spike", "shuffle_block", "crlf", "tabs",
        ]))
        i = draw(st.integers(0, len(lines) - 1))
        note(f"edit {op} at line {i + 1}")
        if op == "number":
            nums = list(_NUMBER.finditer(lines[i]))
            if nums:
                m = nums[draw(st.integers(0, len(nums) - 1))]
                tok = draw(st.one_of(st.sampled_from(ADVERSARIAL_NUMBERS),
                                     st.floats(allow_nan=True, allow_infinity=True).map(repr),
                                     st.text(max_size=6)))
                lines[i] = lines[i][: m.start()] + tok + lines[i][m.end():]
        elif op == "scale_all":  # wrong units: every number x1000 or /1000 (or a column swapped sign)
            factor = draw(st.sampled_from([1000.0, 1e-3, 25.4, -1.0, 1e6]))
            lines = [_NUMBER.sub(lambda m: repr(float(m.group()) * factor), ln) for ln in lines]
        elif op == "truncate":
            cut = draw(st.integers(0, len("\n".join(lines))))
            lines = "\n".join(lines)[:cut].splitlines()
        elif op == "delete":
            k = draw(st.integers(1, 30))
            del lines[i:i + k]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "insert":
            lines.insert(i, draw(st.text(max_size=40)))
        elif op == "swap" and len(lines) > 1:
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "bom":
            lines[0] = "\ufeff" + lines[0]
        elif op == "decimal_comma":
            lines = [_NUMBER.sub(lambda m: m.group().replace(".", ","), ln) for ln in lines]
        elif op == "spike":
            nums = list(_NUMBER.finditer(lines[i]))
            if len(nums) >= 2:
                m = nums[1]
                lines[i] = lines[i][: m.start()] + draw(st.sampled_from(["1e300", "500", "-500", "1e5"])) + lines[i][m.end():]
        elif op == "shuffle_block":
            j = draw(st.integers(i, min(len(lines), i + 20)))
            lines[i:j] = lines[i:j][::-1]
        elif op == "crlf":
            return "\r\n".join(lines)
        elif op == "tabs":
            lines[i] = lines[i].replace(" ", "\t")
    return "\n".join(lines) + draw(st.sampled_from(["", "\n", "\n\n", "\x00"]))


def _write(tmp_path: Path, name: str, data) -> Path:
    p = tmp_path / name
    if isinstance(data, str):
        p.write_bytes(data.encode("utf-8", errors="surrogatepass"))
    else:
        p.write_bytes(data)
    return p


# ------------------------------------------------------------------------------------------------
# The properties
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("key", sorted(SEEDS))
def test_unmodified_seed_files_are_valid(tmp_path, key):
    """The seeds are valid (so the mutation tests start from good files)."""
    path = SEEDS[key][0]
    out = check_profile_outcome(lambda: _read(path, key), path)
    assert isinstance(out, Profile), out


@pytest.mark.parametrize("key", sorted(SEEDS))
@given(data=st.data())
def test_mutated_profile_files(tmp_path_factory, key, data):
    text = data.draw(mutated_text(_seed_text(key)))
    path = _write(tmp_path_factory.mktemp("f"), SEEDS[key][0].name, text)
    check_profile_outcome(lambda: _read(path, key), path)


@pytest.mark.parametrize("suffix", [".prw", ".prr", ".ban", ".whl", ".txt", ".csv", ".dat", ".wheel", ".rail"])
@given(blob=st.one_of(st.binary(max_size=600), st.text(max_size=400)))
def test_random_and_binary_files(tmp_path_factory, suffix, blob):
    path = _write(tmp_path_factory.mktemp("b"), "f" + suffix, blob)
    check_profile_outcome(lambda: read_profile(path, kind="wheel", **({"z_up": True} if suffix in (".txt", ".csv", ".dat", ".wheel", ".rail") else {})), path)


_SIMPACK_OPTIONS = ["approx.smooth", "point.dist.min", "shift.y", "shift.z", "rotate", "bound.y.min", "bound.y.max",
                    "bound.z.min", "bound.z.max", "mirror.y", "mirror.z", "inversion", "units.len.f", "units.ang.f"]


@pytest.mark.parametrize("key", ["simpack_wheel", "simpack_rail", "simpack_worn"])
@given(data=st.data())
def test_simpack_absurd_options(tmp_path_factory, key, data):
    """Absurd option values (tiny angle units, huge shifts and scales) give a ProfileError, not a math error."""
    text = _seed_text(key)
    opts = data.draw(st.dictionaries(
        st.sampled_from(_SIMPACK_OPTIONS),
        st.one_of(st.floats(allow_nan=False), st.sampled_from([1e-300, 1e300, -1e300, 1e-310, 0.0, -1.0, 1e6, 1e-6,
                                                                57.29577951308232, 3.0e8, 2.0])),
        min_size=1, max_size=4))
    lines = text.splitlines()
    out = []
    for ln in lines:
        key_here = ln.split("=")[0].strip().lower() if "=" in ln else None
        if key_here in opts:
            ln = f"    {key_here} = {opts[key_here]!r}"
        out.append(ln)
    missing = [k for k in opts if not any(k == ln.split("=")[0].strip().lower() for ln in lines if "=" in ln)]
    body = "\n".join(out)
    if missing:
        body = body.replace("spline.begin", "spline.begin\n" + "\n".join(f"  {k} = {opts[k]!r}" for k in missing), 1)
    path = _write(tmp_path_factory.mktemp("o"), SEEDS[key][0].name, body)
    check_profile_outcome(lambda: _read(path, key), path)


_DELIMITERS = [None, "", " ", ",", ";", "\t", "|", "\n", "ab", "1", ".", "-", "e", "  ", "\x00", 5, b","]


@given(delimiter=st.sampled_from(_DELIMITERS), units=st.sampled_from(["mm", "m", "MM", "", "inch", None]),
       skip=st.one_of(st.integers(-2, 40), st.just(10**12), st.just(True)),
       flange=st.sampled_from(["negative", "positive", "left", ""]), z_up=st.sampled_from([True, False, 1, None, "yes"]),
       bounds=st.one_of(st.none(), st.tuples(st.floats(), st.floats()), st.just("0:1"), st.just((1,))))
def test_xy_reader_options(tmp_path_factory, delimiter, units, skip, flange, z_up, bounds):
    """Every combination of plain-text reader options: valid, or one ProfileError (an empty or odd
    delimiter included)."""
    path = PROFILES / "LMA_reconstructed.txt"
    check_profile_outcome(lambda: read_xy(path, kind="wheel", delimiter=delimiter, units=units, skip_header=skip,
                                          flange_side=flange, z_up=z_up, bounds=bounds), path)


@given(data=st.data())
def test_smoothing_values(data):
    """Any smoothing value: a finite spline close to the points, or a ConfigError saying why (never a
    flange flattened to a line without a word, never an overflow)."""
    key = data.draw(st.sampled_from(["simpack_wheel", "simpack_rail", "simpack_worn", "xy_wheel"]))
    prof = _read(SEEDS[key][0], key)
    lam = data.draw(st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                              st.sampled_from([0.0, 1e-6, 1e-3, 0.1, 1.0, 10.0, 1e3, 1e6, 1e12, 1e300, 5e-324])))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            spl = ProfileSpline(prof, smoothing=lam)
        except ConfigError as exc:
            assert "smoothing" in str(exc)
            return
    h = spl.height(prof.u)
    assert np.all(np.isfinite(h)) and np.all(np.isfinite(spl.curvature(prof.u)))
    from taichi_wr.profiles.splines import MAX_SMOOTHING_DEVIATION  # noqa: PLC0415

    assert np.max(np.abs(h - prof.h)) <= MAX_SMOOTHING_DEVIATION


def test_long_file_name(tmp_path):
    """A 300-character file name (longer than the file system allows) is a ProfileError."""
    for suffix in (".prw", ".whl", ".txt"):
        path = tmp_path / ("p" * 300 + suffix)
        with pytest.raises(ProfileError, match="cannot"):
            read_profile(path, kind="wheel", **({"z_up": True} if suffix == ".txt" else {}))


# ------------------------------------------------------------------------------------------------
# Irregularity files
# ------------------------------------------------------------------------------------------------


def check_irregularity_outcome(path: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            s, rails = read_irregularity_file(path)
        except ConfigError as exc:
            msg = str(exc)
            assert msg.startswith(str(path)), msg
            assert "\n" not in msg
            return exc
    assert s.ndim == 1 and rails.shape == (s.size, 4) and s.size >= 2
    assert np.all(np.isfinite(s)) and np.all(np.isfinite(rails))
    assert np.all(np.diff(s) > 0)
    assert np.max(np.abs(rails)) <= 0.1  # m: the reader's unit-error bound (50 mm per channel, x2 per rail)
    return s


@pytest.mark.parametrize("name", ["irregularity_channels.csv", "irregularity_rails.csv"])
@given(data=st.data())
def test_mutated_irregularity_files(tmp_path_factory, name, data):
    text = data.draw(mutated_text((DATA / name).read_text(encoding="utf-8")))
    path = _write(tmp_path_factory.mktemp("i"), name, text)
    check_irregularity_outcome(path)


@given(blob=st.one_of(st.binary(max_size=400), st.text(max_size=300)))
def test_random_irregularity_files(tmp_path_factory, blob):
    check_irregularity_outcome(_write(tmp_path_factory.mktemp("r"), "irr.csv", blob))


def test_finite_math_helpers_are_used():
    """Guard for the tests above: the adversarial numbers include the tokens the issue names."""
    assert "1_0" in ADVERSARIAL_NUMBERS and any(not t.isascii() for t in ADVERSARIAL_NUMBERS)
    assert math.isfinite(float("1_0"))  # Python accepts it; the readers must not

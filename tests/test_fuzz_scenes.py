"""Property-based fuzzing of the scene parser (issue 13).

Scenes are built from the shipped ``scenes/*.toml`` by random edits of their data (a value replaced
by a random or adversarial one, a key misspelt, an unknown table, a key removed) and of their text
(truncated, binary, a byte-order mark). The property: :func:`load_scene` returns a Scene, or raises
one ConfigError whose single line starts with the file name; a misspelt key is rejected by name
with a "did you mean". Examples: the "ci" profile (conftest.py) or TAICHI_WR_FUZZ=long.
"""

from __future__ import annotations

import math
import random
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, note  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from taichi_wr.errors import ConfigError  # noqa: E402
from taichi_wr.scene import Scene, load_scene, tomllib  # noqa: E402

pytestmark = pytest.mark.fuzz

ROOT = Path(__file__).resolve().parent.parent
SCENES = sorted((ROOT / "scenes").glob("*.toml"))


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f'"{k}" = {_toml_value(x)}' for k, x in v.items()) + "}"
    raise TypeError(v)


def to_toml(data: dict) -> str:
    """A small TOML writer for scene data (tables of scalars, lists and inline tables)."""
    lines = []
    for name, table in data.items():
        if not isinstance(table, dict):
            lines.append(f'"{name}" = {_toml_value(table)}')
            continue
        lines.append(f'["{name}"]')
        lines.extend(f'"{k}" = {_toml_value(v)}' for k, v in table.items())
    return "\n".join(lines) + "\n"


def _base(scene_path: Path) -> dict:
    return tomllib.loads(scene_path.read_text(encoding="utf-8"))


scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e300, -1e300, 1e-310, 5e-324, 0.0, -0.0, 1e6, -1.0, 1e-12]),
    st.text(max_size=12),
    st.sampled_from(["0:12:0.05", "1:7.5:0.1", "0:1e9:1e-9", "a:b:c", "1_0", "\u0661", "../../etc", "/tmp/x",
                     "file", "1/40", "hertz", "left", "cpu", "cuda", "gpu"]),
)
values = st.one_of(scalars, st.lists(scalars, max_size=4), st.dictionaries(st.text(max_size=8), scalars, max_size=3))


def _typo(rng: random.Random, key: str) -> str:
    """A one-edit misspelling of ``key``, as a user makes it."""
    i = rng.randrange(len(key))
    op = rng.choice(["drop", "swap", "double", "change"])
    if op == "drop" and len(key) > 3:
        return key[:i] + key[i + 1:]
    if op == "swap" and i + 1 < len(key):
        return key[:i] + key[i + 1] + key[i] + key[i + 2:]
    if op == "double":
        return key[:i] + key[i] + key[i:]
    return key[:i] + ("x" if key[i] != "x" else "y") + key[i + 1:]


def check_scene_outcome(path: Path, overrides=()):
    try:
        scene = load_scene(path, overrides)
        scene.check()
    except ConfigError as exc:
        msg = str(exc)
        assert msg.startswith(str(path)) or msg.startswith("-o"), msg
        assert "\n" not in msg, msg
        return exc
    assert isinstance(scene, Scene)
    return scene


@pytest.mark.parametrize("scene_path", SCENES, ids=lambda p: p.stem)
def test_shipped_scenes_are_valid(scene_path):
    scene = load_scene(scene_path)
    scene.check()
    assert isinstance(scene, Scene)


@pytest.mark.parametrize("scene_path", SCENES, ids=lambda p: p.stem)
@given(data=st.data())
def test_mutated_scene_data(tmp_path_factory, scene_path, data):
    scene_data = _base(scene_path)
    for _ in range(data.draw(st.integers(1, 3))):
        op = data.draw(st.sampled_from(["value", "value", "value", "remove", "table", "key"]))
        section = data.draw(st.sampled_from(sorted(scene_data) + ["simulation", "vehicle", "route", "conicity", "output",
                                                                  "irregularities", "flexible_track"]))
        table = scene_data.setdefault(section, {})
        if not isinstance(table, dict):
            continue
        keys = sorted(table)
        note(f"{op} in [{section}]")
        if op == "value" and keys:
            table[data.draw(st.sampled_from(keys))] = data.draw(values)
        elif op == "remove" and keys:
            del table[data.draw(st.sampled_from(keys))]
        elif op == "table":
            scene_data[data.draw(st.text(min_size=1, max_size=10))] = {"x": 1}
        elif op == "key":
            table[data.draw(st.text(min_size=1, max_size=10))] = data.draw(scalars)
    path = tmp_path_factory.mktemp("s") / scene_path.name
    path.write_text(to_toml(scene_data), encoding="utf-8")
    check_scene_outcome(path)


@pytest.mark.parametrize("scene_path", SCENES, ids=lambda p: p.stem)
@given(seed=st.integers(0, 2**32 - 1))
def test_misspelt_keys_are_named_with_did_you_mean(tmp_path_factory, scene_path, seed):
    rng = random.Random(seed)
    scene_data = _base(scene_path)
    import dataclasses  # noqa: PLC0415

    from taichi_wr.scene import _LAZY_TYPES, _SECTION_TYPES  # noqa: PLC0415

    section = rng.choice(sorted(_SECTION_TYPES))
    cls = _SECTION_TYPES[section] or _LAZY_TYPES[section]()
    names = [f.name for f in dataclasses.fields(cls)]
    key = rng.choice(names)
    wrong = _typo(rng, key)
    if wrong in names:
        return
    scene_data.setdefault(section, {})[wrong] = getattr(cls(), key)
    scene_data[section].pop(key, None)
    path = tmp_path_factory.mktemp("t") / scene_path.name
    path.write_text(to_toml(scene_data), encoding="utf-8")
    with pytest.raises(ConfigError) as exc:
        load_scene(path)
    msg = str(exc.value)
    assert msg.startswith(str(path)) and repr(wrong) in msg and f"[{section}]" in msg, msg
    assert "did you mean" in msg, msg


@pytest.mark.parametrize("scene_path", SCENES[:2], ids=lambda p: p.stem)
@given(blob=st.one_of(st.binary(max_size=300), st.text(max_size=300)), cut=st.floats(0, 1), bom=st.booleans())
def test_scene_text_truncated_binary_bom(tmp_path_factory, scene_path, blob, cut, bom):
    text = scene_path.read_text(encoding="utf-8")
    raw = text[: int(cut * len(text))].encode() + (blob.encode("utf-8", "surrogatepass") if isinstance(blob, str) else blob)
    path = tmp_path_factory.mktemp("x") / scene_path.name
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + raw)
    check_scene_outcome(path)


@given(item=st.one_of(st.text(max_size=40), st.sampled_from([
    "contact.single_point=true", "contact.n_points=1e300", "track.gauge_mm=nan", "simulation.dt_s=1e-310",
    "job.name=../../x", "output.dir=/etc", "vehicle.overrides={ksyy=1}", "x.y.z=1", "=", "contact.=1",
    "profiles.wheel_options={z_upp=true}", "route.radius_m=-inf"])))
def test_overrides(item):
    check_scene_outcome(SCENES[0], [item])

"""The cases of a ``[sweep]``: expansion (grid, list, seeded random), dotted scene keys, identities, chunks.

A case is the scene with some keys changed: ``{"simulation.speed_kmh": 120.0, "route.radius_m": 400.0}``.
Its identity (``case_id``) is a hash of the scene (every table but ``[output]`` and the sweep's
chunking) and of its parameters, so a re-run of the same command finds the cases it has already
written whatever the chunk size, and a changed scene is never mixed with an old one.

No Taichi here.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
from dataclasses import dataclass

import numpy as np

from taichi_wr.errors import ConfigError
from taichi_wr.scene import Scene, scene_from_dict

__all__ = ["Case", "batch_key", "case_scene", "expand_cases", "scene_hash", "set_dotted", "split_chunks"]

#: Keys a dynamics batch can carry per world (docs/sweeps.md): everything else splits the cases
#: into separate batches (one batch per distinct value), still without recompiling.
PER_WORLD_SECTIONS = ("route", "profiles", "track", "vehicle")
PER_WORLD_KEYS = {
    ("simulation", "speed_kmh"),
    ("simulation", "single_point"),
    ("contact", "friction_coefficient"),
    ("contact", "kalker_factor"),
    ("contact", "young_modulus_pa"),
    ("contact", "poisson_ratio"),
    ("contact", "rolling_curvature"),
    ("contact", "spacing"),
    ("contact", "wheel_smoothing"),
    ("contact", "rail_smoothing"),
}
#: Geometry batches: the poses of all cases that share a contact model and options go in one launch.
GEOMETRY_PER_CASE_SECTIONS = ("poses",)


@dataclass(frozen=True)
class Case:
    """One case: its position in the sweep, identity, parameters {dotted key: value} and, when its
    scene does not parse, the error (the case is then recorded as failed without running)."""

    index: int
    case_id: str
    params: dict
    error: str = ""


def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def scene_hash(data: dict) -> str:
    """Hash of a scene's data without ``[output]`` and the sweep's chunk size (16 hex digits)."""
    base = {k: v for k, v in data.items() if k != "output"}
    if isinstance(base.get("sweep"), dict):
        base["sweep"] = {k: v for k, v in base["sweep"].items() if k != "chunk_size"}
    return hashlib.sha256(_canonical(base).encode()).hexdigest()[:16]


def set_dotted(data: dict, key: str, value, where: str = "[sweep]") -> dict:
    """A copy of scene data with the dotted ``key`` (``section.key`` or deeper) set to ``value``."""
    parts = key.split(".") if isinstance(key, str) else []
    if len(parts) < 2 or not all(parts):
        raise ConfigError(f"{where}: parameter {key!r}: expected a dotted scene key such as simulation.speed_kmh")
    if parts[0] == "sweep":
        raise ConfigError(f"{where}: parameter {key!r}: a sweep cannot vary its own [sweep] table")
    out = copy.deepcopy(data)
    node = out
    for i, part in enumerate(parts[:-1]):
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"{where}: parameter {key!r}: {'.'.join(parts[:i + 1])} is not a table")
        node = child
    node[parts[-1]] = value
    return out


def case_scene(data: dict, params: dict, path: str, where: str) -> Scene:
    """The Scene of one case (ConfigError naming the key if it does not parse)."""
    for key, value in params.items():
        data = set_dotted(data, key, value, where)
    data = {k: v for k, v in data.items() if k != "sweep"}
    return scene_from_dict(data, where=where, path=path)


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _normalise(value):
    """TOML integers and floats as one type per column (floats), other values as given."""
    if isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def _grid(parameters: dict, where: str) -> list[dict]:
    keys = list(parameters)
    lists = []
    for key in keys:
        values = parameters[key]
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where} parameters.{key!r} = {values!r}: expected a non-empty array of values (grid)")
        lists.append([_normalise(v) for v in values])
    return [dict(zip(keys, combo)) for combo in itertools.product(*lists)]


def _random(parameters: dict, samples: int, seed: int, where: str) -> list[dict]:
    if not (isinstance(samples, int) and samples > 0):
        raise ConfigError(f"{where} samples = {samples!r}: expected a positive number of random cases")
    rng = np.random.default_rng(seed)
    draws = {}
    for key, spec in parameters.items():
        if isinstance(spec, list) and len(spec) == 2 and all(_number(v) for v in spec) and spec[0] < spec[1]:
            draws[key] = [float(v) for v in rng.uniform(float(spec[0]), float(spec[1]), samples)]
        elif isinstance(spec, dict) and set(spec) == {"choices"} and isinstance(spec["choices"], list) and spec["choices"]:
            idx = rng.integers(0, len(spec["choices"]), samples)
            draws[key] = [_normalise(spec["choices"][i]) for i in idx]
        else:
            raise ConfigError(f"{where} parameters.{key!r} = {spec!r}: expected [LOW, HIGH] (uniform, LOW < HIGH) "
                              "or { choices = [...] } (random)")
    return [{k: draws[k][i] for k in parameters} for i in range(samples)]


def expand_cases(data: dict, path: str = "", where: str = "[sweep]") -> list[Case]:
    """All cases of the scene data's ``[sweep]``, in order, each with its identity.

    Structural errors (no parameters, a key that names no scene value, a bad mode) raise
    :class:`ConfigError` before anything runs; a case whose value the scene rejects (a wrong type)
    becomes a failed case with that error.
    """
    sweep_data = data.get("sweep")
    if not isinstance(sweep_data, dict):
        raise ConfigError(f"{where}: the scene has no [sweep] table (see docs/sweeps.md)")
    scene = scene_from_dict(data, where=where, path=path)  # checks [sweep]'s own keys strictly
    sw = scene.sweep
    if sw.mode == "list":
        if sw.parameters:
            raise ConfigError(f"{where}: mode = \"list\" takes its cases from 'cases', not 'parameters'")
        if not sw.cases or not all(isinstance(c, dict) and c for c in sw.cases):
            raise ConfigError(f"{where} cases: expected a non-empty array of tables {{ \"section.key\" = value, ... }}")
        params = [{k: _normalise(v) for k, v in c.items()} for c in sw.cases]
    else:
        if sw.cases:
            raise ConfigError(f"{where}: 'cases' is for mode = \"list\"; mode = {sw.mode!r} takes 'parameters'")
        if not sw.parameters:
            raise ConfigError(f"{where} parameters: expected at least one swept scene key")
        params = _grid(sw.parameters, where) if sw.mode == "grid" else _random(sw.parameters, sw.samples, sw.seed, where)
    if sw.chunk_size < 0:
        raise ConfigError(f"{where} chunk_size = {sw.chunk_size!r}: expected 0 (default) or a positive number")
    # Every key must name a scene value: try each alone with its first value (a typo fails here,
    # not as N failed cases).
    keys = list(dict.fromkeys(k for p in params for k in p))
    for key in keys:
        first = next(p[key] for p in params if key in p)
        try:
            one = case_scene(data, {key: first}, path, f"{where} {key}")
            if key.startswith("vehicle.overrides.") and one.job.kind == "dynamics":
                from taichi_wr.dynamics import vehicle_from_scene  # noqa: PLC0415

                vehicle_from_scene(one)
        except ConfigError as exc:
            if any(word in str(exc) for word in ("unknown", "not a table", "dotted", "own [sweep]")):
                raise ConfigError(f"{where} parameters: {key!r}: {exc}") from None
    base = scene_hash(data)
    cases = []
    seen = {}
    for i, p in enumerate(params):
        cid = hashlib.sha256((base + _canonical(p)).encode()).hexdigest()[:16]
        if cid in seen:
            raise ConfigError(f"{where}: cases {seen[cid]} and {i} are the same ({p}); a sweep runs each case once")
        seen[cid] = i
        error = ""
        try:
            case_scene(data, p, path, f"{where} case {i}")
        except ConfigError as exc:
            error = str(exc)
        cases.append(Case(index=i, case_id=cid, params=p, error=error))
    return cases


def _strip(scene: Scene, per_case) -> dict:
    d = dataclasses.asdict(scene)
    d.pop("path", None)
    d.pop("output", None)
    d.pop("sweep", None)
    d["job"] = {k: v for k, v in d["job"].items() if k != "name"}
    for section, key in per_case:
        if key is None:
            d.pop(section, None)
        else:
            d.get(section, {}).pop(key, None)
    return d


def batch_key(scene: Scene) -> str:
    """Cases with the same key share one batched run (dynamics: one Simulation; geometry: one launch)."""
    if scene.job.kind == "dynamics":
        per_case = [(s, None) for s in PER_WORLD_SECTIONS] + sorted(PER_WORLD_KEYS)
        d = _strip(scene, per_case)
        d["simulation"].pop("compare_single_point", None)  # a sweep runs one method per case
    else:
        d = _strip(scene, [(s, None) for s in GEOMETRY_PER_CASE_SECTIONS])
    return hashlib.sha256(_canonical(d).encode()).hexdigest()[:16]


def split_chunks(cases: list[Case], keys: dict[str, str], chunk_size: int) -> list[list[Case]]:
    """Chunks of at most ``chunk_size`` cases, each of one batch key, in case order within a key."""
    groups: dict[str, list[Case]] = {}
    for c in cases:
        groups.setdefault(keys[c.case_id], []).append(c)
    chunks = []
    for members in groups.values():
        for start in range(0, len(members), chunk_size):
            chunks.append(members[start:start + chunk_size])
    chunks.sort(key=lambda ch: ch[0].index)
    return chunks

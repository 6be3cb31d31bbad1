"""Scene files: TOML case descriptions parsed into frozen dataclasses, strictly.

Every table rejects unknown keys (naming the key, the table and the file) and checks each value's
type; dotted overrides (``-o contact.single_point=true``) change one key. Lengths in scene files
are in mm and angles in mrad, as their key names say; the loaders convert to SI.

Example (``scenes/lma_fig9.toml``)::

    [job]
    kind = "geometry"            # "geometry" or "conicity"
    name = "lma_fig9"

    [profiles]
    wheel = "../profiles/LMA_reconstructed.txt"
    rail = "../profiles/MBench_UIC60_v3.prr"

    [profiles.wheel_options]     # reader options of a plain y-z text file
    z_up = false

    [track]
    gauge_depth_mm = 16.0
    rail_cant = "file"

    [poses]
    y_mm = "0:12:0.05"
    yaw_mrad = [0.0, 17.45, 26.18, 34.91]
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import typing
from dataclasses import dataclass, field
from pathlib import Path

from taichi_wr._numbers import flush_subnormal
from taichi_wr.errors import ConfigError, did_you_mean

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib


@dataclass(frozen=True)
class JobConfig:
    """What to run.

    Attributes:
        kind: "geometry" (static contact study over a pose grid), "conicity" (Delta-r(y) and
            EN 15302 equivalent conicity) or "dynamics" (the CRH2 car along the [route] with online
            contact, [simulation] settings).
        name: case name; the default output folder is ``out/<name>``.
        arch: Taichi arch, "cpu" (default) or "cuda".
    """

    kind: str = "geometry"
    name: str = "case"
    arch: str = "cpu"


@dataclass(frozen=True)
class ProfilesConfig:
    """Profile files (paths relative to the scene file) and reader options.

    ``wheel``/``rail`` set both sides; ``wheel_left``, ``wheel_right``, ``rail_left`` and
    ``rail_right`` override one side. ``wheel_options``/``rail_options`` are passed to
    :func:`taichi_wr.profiles.read_profile` where they apply to the file's format (plain y-z files:
    ``z_up``, ``units``, ``flange_side``, ``delimiter``, ``skip_header``; MiniProf: ``mirror_y``,
    ``mirror_z``; all: ``bounds = [ymin_mm, ymax_mm]``, ``trim = true``). Defaults: none (a wheel and a
    rail must be given).

    ``wheel_wear`` applies :func:`taichi_wr.profiles.hollow_wear` to both wheels: a table
    ``{ depth_mm = D, width_mm = 40, centre_mm = 4.5 }`` (canonical u from the taping line, mm;
    width and centre default to those of profiles/LMA_hollow_worn.txt); ``depth_mm = 0`` or no table
    leaves the wheels as read. A wear state is then one scene key (``profiles.wheel_wear.depth_mm``)
    that a ``[sweep]`` can vary.
    """

    wheel: str = ""
    rail: str = ""
    wheel_left: str = ""
    wheel_right: str = ""
    rail_left: str = ""
    rail_right: str = ""
    wheel_options: dict = field(default_factory=dict)
    rail_options: dict = field(default_factory=dict)
    wheel_wear: dict = field(default_factory=dict)


@dataclass(frozen=True)
class TrackConfig:
    """Track and wheelset layout (mm). Defaults: the Manchester benchmark / EN layout.

    Attributes:
        gauge_mm: 1435. gauge_depth_mm: 14 (Europe) or 16 (China).
        rail_cant: "1/40", "1/20", "0" or "file" (the rail file is already canted).
        flange_back_mm: 1360. tape_offset_mm: 70 (taping line from the flange back).
        r0_mm: 460 nominal rolling radius; r0_left_mm / r0_right_mm override one wheel.
        rail_y0_mm: 0 = gauge rule; > 0 places each rail origin at this distance from the centre.
    """

    gauge_mm: float = 1435.0
    gauge_depth_mm: float = 14.0
    rail_cant: str = "1/40"
    flange_back_mm: float = 1360.0
    tape_offset_mm: float = 70.0
    r0_mm: float = 460.0
    r0_left_mm: float = 0.0
    r0_right_mm: float = 0.0
    rail_y0_mm: float = 0.0


@dataclass(frozen=True)
class PosesConfig:
    """Poses of a geometry study: a grid ``y_mm`` x ``yaw_mrad`` or a CSV file (y_mm,yaw_mrad).

    ``y_mm`` is "START:STOP:STEP" (inclusive) or a list.
    """

    y_mm: typing.Any = "-10:10:0.5"
    yaw_mrad: typing.Any = field(default_factory=lambda: [0.0])
    file: str = ""


@dataclass(frozen=True)
class ContactConfig:
    """Contact search settings.

    Attributes:
        n_points: wheel points per wheel (1200). spacing: "arc" or "lateral".
        wheel_load_n: static wheel load for eps_d by the seed's eq 16-17 (70000 N: 14 t axle).
        tread: "worn" (3.68 R^-0.115 e-8, the paper's choice) or "conical".
        penetration_mm: eps_d given directly (overrides wheel_load_n when > 0).
        single_point: C1 only (the paper's single-point method).
        eps_t_mm: first-contact tolerance (1e-6 mm). eps_s: eq 19 slope difference (0.05).
        wheel_smoothing, rail_smoothing: spline smoothing (0 = interpolating).
        friction_coefficient: mu of the SHE saturation (0.3). kalker_factor: scales Kalker's
            coefficients (1.0). young_modulus_pa (2.1e11) and poisson_ratio (0.3) of both bodies.
        rolling_curvature: "r/cos" (CONTACT's effective rolling radius r / cos(delta), default) or
            "r" (the plain rolling radius, the paper's eq 23-24 / Zhai choice; docs/mechanics.md).
        normal_law: normal force of a dynamic contact: "hertz" (N = C_H delta^1.5 from the contact's
            curvatures, paper eq 23-24), "g-worn" or "g-conical" (the G-law of eq 16-17).
        lateral_curvature: the relative lateral curvature Hertz takes in a dynamic contact:
            "overlap" (measured from the width of the contact's overlap region, default) or
            "point" ((k_wheel + k_rail) / 2 at the contact point); docs/mechanics.md.
        search: the static search (ContactOptions.search): "windowed" (default) or "exhaustive"
            (every wheel point at every roll evaluation); docs/geometry.md, "Windowed search".
    """

    n_points: int = 1200
    spacing: str = "arc"
    wheel_load_n: float = 70000.0
    tread: str = "worn"
    penetration_mm: float = 0.0
    single_point: bool = False
    eps_t_mm: float = 1e-6
    eps_s: float = 0.05
    wheel_smoothing: float = 0.0
    rail_smoothing: float = 0.0
    friction_coefficient: float = 0.3
    kalker_factor: float = 1.0
    young_modulus_pa: float = 2.1e11
    poisson_ratio: float = 0.3
    rolling_curvature: str = "r/cos"
    normal_law: str = "hertz"
    lateral_curvature: str = "overlap"
    search: str = "windowed"


@dataclass(frozen=True)
class SimulationConfig:
    """Time-stepping settings of a dynamics job (``[simulation]``).

    Attributes:
        speed_kmh: forward speed (100 km/h). distance_m: run length of the carbody centre (300 m).
        start_m: carbody-centre station at the start; 0 (default) puts the last wheelset at s = 0.
        dt_s: time step (1e-4 s, Zhai's explicit method). steps_per_launch: steps fused in one
            kernel launch (2000). log_every: log one row every k steps (10).
        single_point: run only the classic single-point method (false: multi-point).
        compare_single_point: also run the single-point method in the same launch, as a second
            world, for the side-by-side plots (true; ignored when single_point is true).
        derail_lift_mm: a wheel lifted more than this above its rail counts as derailed (5 mm).
        track: "rigid" (default) or "flexible": Zhai's ballasted track stepped in the same kernel
            (docs/track.md), its parameters from the ``[flexible_track]`` table.
    """

    speed_kmh: float = 100.0
    distance_m: float = 300.0
    start_m: float = 0.0
    dt_s: float = 1.0e-4
    steps_per_launch: int = 2000
    log_every: int = 10
    single_point: bool = False
    compare_single_point: bool = True
    derail_lift_mm: float = 5.0
    track: str = "rigid"


@dataclass(frozen=True)
class VehicleConfig:
    """The vehicle of a dynamics job (``[vehicle]``).

    Attributes:
        preset: "crh2" (the paper's Table 1 plus docs/vehicle.md; the only preset).
        overrides: a table of :class:`taichi_wr.vehicle.VehicleParameters` fields (SI units) that
            replace the preset's values, e.g. ``overrides = { ksy = 0.2e6 }``.
    """

    preset: str = "crh2"
    overrides: dict = field(default_factory=dict)


def _route_config_type():
    from taichi_wr.track.route import RouteConfig  # noqa: PLC0415 - keeps scene import light

    return RouteConfig


def _irregularity_config_type():
    from taichi_wr.track.irregularities import IrregularityConfig  # noqa: PLC0415 - keeps scene import light

    return IrregularityConfig


def _flexible_track_type():
    from taichi_wr.track.flexible import TrackParameters  # noqa: PLC0415 - keeps scene import light

    return TrackParameters


#: Tables whose dataclass is imported on use (section -> loader).
_LAZY_TYPES = {"route": _route_config_type, "irregularities": _irregularity_config_type,
               "flexible_track": _flexible_track_type}


@dataclass(frozen=True)
class ConicityConfig:
    """Equivalent conicity settings (EN 15302 Annex B).

    Attributes:
        y_max_mm: Delta-r(y) is computed for |y| <= y_max_mm (10) at y_step_mm (0.1).
        amplitudes_mm: "START:STOP:STEP" of wheelset amplitudes (1:7.5:0.1); amplitudes the
            Delta-r range cannot hold are left out with a note.
        e_mm: half the distance between the contact points (0 = the taping-line half distance).
        zero_roll: compute Delta-r with the roll held at zero (default false: free roll).
    """

    y_max_mm: float = 10.0
    y_step_mm: float = 0.1
    amplitudes_mm: str = "1:7.5:0.1"
    e_mm: float = 0.0
    zero_roll: bool = False


@dataclass(frozen=True)
class OutputConfig:
    """Where results go.

    Attributes:
        dir: output folder; "" (default) = ``out/<job.name>`` relative to the working directory.
        csv: write the CSV files (default true). plot: write the PNG plots (default true).
    """

    dir: str = ""
    csv: bool = True
    plot: bool = True


@dataclass(frozen=True)
class ViewerConfig:
    """The rerun recording of a run (``[viewer]``; docs/viewer.md).

    Attributes:
        rerun: write ``run.rrd`` next to the run's outputs (default true; ``--no-rerun`` turns it
            off): dynamics scenes and geometry scenes.
        decimation: dynamics: log every k-th time step (40: 4 ms at dt = 1e-4 s, about 20 MB for
            the 300 m run with both methods); a multiple of ``[simulation] log_every``.
        buffer_steps: dynamics: kept rows per batch sent to rerun (2000).
    """

    rerun: bool = True
    decimation: int = 40
    buffer_steps: int = 2000

    def __post_init__(self):
        if self.decimation < 1:
            raise ConfigError(f"decimation = {self.decimation!r}: expected an integer >= 1 (steps)")
        if self.buffer_steps < 1:
            raise ConfigError(f"buffer_steps = {self.buffer_steps!r}: expected an integer >= 1 (rows)")


@dataclass(frozen=True)
class SweepConfig:
    """A parametric sweep over scene keys (``[sweep]``; ``taichi-wr sweep SCENE``; docs/sweeps.md).

    Attributes:
        mode: "grid" (default: every combination of the ``parameters`` lists), "list" (the explicit
            ``cases``) or "random" (``samples`` seeded draws).
        parameters: {dotted scene key: values}. grid: a list of values per key; random: ``[lo, hi]``
            (uniform, numbers) or ``{ choices = [...] }`` per key. Keys name any scene value, e.g.
            ``"simulation.speed_kmh"``, ``"route.radius_m"``, ``"contact.friction_coefficient"``,
            ``"vehicle.overrides.ksy"``, ``"profiles.wheel_wear.depth_mm"``.
        cases: list mode: a list of tables {dotted key: value}, one per case.
        samples: random mode: number of cases (> 0). seed: random mode's seed (0).
        chunk_size: cases per batched simulation (0 = default: 32 dynamics, 64 geometry cases).
        timeseries: also write each dynamics case's time series (timeseries/case-*.parquet).
    """

    mode: str = "grid"
    parameters: dict = field(default_factory=dict)
    cases: list = field(default_factory=list)
    samples: int = 0
    seed: int = 0
    chunk_size: int = 0
    timeseries: bool = False


@dataclass(frozen=True)
class Scene:
    """A parsed scene file. ``path`` is the file it came from (profiles resolve against it)."""

    job: JobConfig = field(default_factory=JobConfig)
    profiles: ProfilesConfig = field(default_factory=ProfilesConfig)
    track: TrackConfig = field(default_factory=TrackConfig)
    poses: PosesConfig = field(default_factory=PosesConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    conicity: ConicityConfig = field(default_factory=ConicityConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    viewer: ViewerConfig = field(default_factory=ViewerConfig)
    route: typing.Any = field(default_factory=lambda: _route_config_type()())
    #: track irregularities of a dynamics job (taichi_wr.track.irregularities.IrregularityConfig:
    #: source, file, seed, wavelength_min_m, wavelength_max_m, ds_m, length_m, per_world,
    #: fade_in_m, scale; defaults and meaning there and in docs/irregularities.md). Default: none.
    irregularities: typing.Any = field(default_factory=lambda: _irregularity_config_type()())
    #: ``[flexible_track]``: taichi_wr.track.flexible.TrackParameters overrides (SI units, strict
    #: keys), used when ``[simulation] track = "flexible"``. (``[track]`` is the wheelset/rail layout.)
    flexible_track: typing.Any = field(default_factory=lambda: _flexible_track_type()())
    sweep: SweepConfig = field(default_factory=SweepConfig)
    path: str = ""

    def check(self, where: str | None = None) -> None:
        """Check every section's ranges and names, including the sections the job does not use
        (:func:`taichi_wr.io.check_scene`; no file is read, Taichi is not started): a scene is
        valid or invalid as a whole, whatever its job. Errors start with ``where`` (default: the file)."""
        from taichi_wr.io import check_scene  # noqa: PLC0415 - io imports this module

        where = where or self.path
        try:
            check_scene(self)
        except ConfigError as exc:
            msg = str(exc)
            if not where or msg.startswith(where):
                raise
            raise ConfigError(f"{where}: {msg}") from None

    def resolve(self, relative: str) -> Path:
        """A path from the scene file, relative to the scene file's folder."""
        p = Path(relative)
        if p.is_absolute() or not self.path:
            return p
        return Path(self.path).parent / p

    def output_dir(self, *, base=None, allow_outside: bool = False) -> Path:
        """The output folder the scene asks for: ``[output] dir``, else ``out/<job.name>``.

        Scene files are data from anywhere: the folder they name must lie inside ``base`` (default:
        the working directory), so that a scene cannot make a run overwrite files elsewhere
        (``dir = "/etc"``, ``dir = "../../x"``, ``name = "../x"``). ``allow_outside=True`` (the CLI's
        ``--allow-outside-output``) lifts that; an explicit ``--out DIR`` is the user's own choice
        and does not come through here.
        """
        out = Path(self.output.dir) if self.output.dir else Path("out") / self.job.name
        if allow_outside:
            return out
        root = Path(os.path.abspath(base if base is not None else os.getcwd()))
        try:
            # Lexically (normpath, not resolve): a symlinked out/ of the user's own stays allowed.
            Path(os.path.normpath(root / out)).relative_to(root)
        except ValueError:
            key = "[output] dir" if self.output.dir else "[job] name"
            value = self.output.dir if self.output.dir else self.job.name
            raise ConfigError(
                f"{key} = {value!r}: the output folder {out} lies outside the working folder {root.resolve()}; "
                "scene files may only write below it (use --out DIR, or --allow-outside-output)"
            ) from None
        except OSError as exc:
            raise ConfigError(f"[output] dir: cannot use the output folder {out} ({exc.strerror or exc})") from None
        return out


_SECTION_TYPES = {
    "job": JobConfig,
    "profiles": ProfilesConfig,
    "track": TrackConfig,
    "poses": PosesConfig,
    "contact": ContactConfig,
    "conicity": ConicityConfig,
    "output": OutputConfig,
    "simulation": SimulationConfig,
    "vehicle": VehicleConfig,
    "viewer": ViewerConfig,
    "route": None,  # taichi_wr.track.route.RouteConfig (imported on use)
    "irregularities": None,  # taichi_wr.track.irregularities.IrregularityConfig (imported on use)
    "flexible_track": None,  # taichi_wr.track.flexible.TrackParameters (imported on use)
    "sweep": SweepConfig,
}
_CHOICES = {
    ("job", "kind"): ("geometry", "conicity", "dynamics"),
    ("contact", "rolling_curvature"): ("r/cos", "r"),
    ("contact", "normal_law"): ("hertz", "g-worn", "g-conical"),
    ("contact", "lateral_curvature"): ("overlap", "point"),
    ("simulation", "track"): ("rigid", "flexible"),
    ("vehicle", "preset"): ("crh2",),
    ("route", "direction"): ("left", "right"),
    ("job", "arch"): ("cpu", "cuda"),
    ("contact", "spacing"): ("arc", "lateral"),
    ("contact", "tread"): ("worn", "conical"),
    ("contact", "search"): ("windowed", "exhaustive"),
    ("sweep", "mode"): ("grid", "list", "random"),
}


_ANY_FIELDS = {("poses", "y_mm"), ("poses", "yaw_mrad")}


def _check_value(where: str, section: str, key: str, value, default):
    """Type-check one value against the field's default; return it converted (int -> float)."""
    name = f"[{section}] {key}"
    if (section, key) in _ANY_FIELDS:
        default = None  # "START:STOP:STEP", a number or a list: checked below
    if (section, key) in _CHOICES and value not in _CHOICES[(section, key)]:
        raise ConfigError(f"{where}: {name} = {value!r}: expected one of {', '.join(_CHOICES[(section, key)])}")
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: {name} = {value!r}: expected true or false")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: {name} = {value!r}: expected an integer")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"{where}: {name} = {value!r}: expected a finite number")
        # A subnormal value reads as 0 once Taichi has set flush-to-zero for the process; read it as 0
        # always, so that validation does not change when Taichi starts (taichi_wr._numbers).
        return flush_subnormal(value)
    if isinstance(default, str):
        if section == "track" and key == "rail_cant" and isinstance(value, (int, float)) and not isinstance(value, bool):
            return str(value)
        if not isinstance(value, str):
            raise ConfigError(f"{where}: {name} = {value!r}: expected a string")
        return value
    if isinstance(default, dict):
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: {name} = {value!r}: expected a table")
        return dict(value)
    if isinstance(default, list):
        if not isinstance(value, list):
            raise ConfigError(f"{where}: {name} = {value!r}: expected an array")
        return list(value)
    # typing.Any fields (y_mm, yaw_mrad): a "START:STOP:STEP" string, a number or a list of numbers.
    ok = isinstance(value, str) or (isinstance(value, (int, float)) and not isinstance(value, bool))
    if isinstance(value, list):
        ok = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    if not ok:
        raise ConfigError(f"{where}: {name} = {value!r}: expected \"START:STOP:STEP\", a number or a list of numbers")
    if isinstance(value, list):
        return [flush_subnormal(v) if isinstance(v, float) else v for v in value]
    return flush_subnormal(value) if isinstance(value, float) else value


def _build_section(where: str, section: str, table) -> object:
    cls = _SECTION_TYPES[section] or _LAZY_TYPES[section]()
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: [{section}] must be a table, got {table!r}")
    defaults = cls()
    names = [f.name for f in dataclasses.fields(cls)]
    values = {}
    for key, value in table.items():
        if key not in names:
            raise ConfigError(f"{where}: unknown key {key!r} in [{section}]{did_you_mean(key, names)}; "
                              f"expected one of: {', '.join(names)}")
        values[key] = _check_value(where, section, key, value, getattr(defaults, key))
    try:
        return cls(**values)
    except ConfigError as exc:  # a range check of the section's own dataclass
        raise ConfigError(f"{where}: [{section}] {exc}") from None


def scene_from_dict(data: dict, where: str = "<scene>", path: str = "", *, validate: bool = False) -> Scene:
    """Build a :class:`Scene` from parsed TOML data, rejecting unknown tables and keys (and wrong types).

    ``validate``: also run :meth:`Scene.check` (the ranges of every section). Off by default: the
    jobs run it first (:func:`taichi_wr.io.build_model`, the CLI), so a Scene can be built, changed
    and then checked.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a TOML table at the top level")
    sections = {}
    for name, table in data.items():
        if name not in _SECTION_TYPES:
            raise ConfigError(f"{where}: unknown table [{name}]{did_you_mean(name, _SECTION_TYPES)}; "
                              f"expected one of: {', '.join(_SECTION_TYPES)}")
        sections[name] = _build_section(where, name, table)
    scene = Scene(**sections, path=path)
    name = scene.job.name
    if not name or name in (".", "..") or any(ch in name for ch in "/\\\0"):
        raise ConfigError(f"{where}: [job] name = {name!r}: expected a plain name (no path separators; it names "
                          "the output folder out/<name>)")
    if validate:
        scene.check(where)
    return scene


def apply_overrides(data: dict, overrides, where: str = "-o") -> dict:
    """Apply ``section.key=value`` overrides (value parsed as TOML, else taken as a string)."""
    data = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    for item in overrides or ():
        if "=" not in item:
            raise ConfigError(f"{where} {item!r}: expected section.key=value")
        dotted, raw = item.split("=", 1)
        parts = dotted.strip().split(".")
        if len(parts) != 2 or not all(parts):
            raise ConfigError(f"{where} {item!r}: expected section.key=value (e.g. contact.single_point=true)")
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()
        section, key = parts
        data.setdefault(section, {})
        if not isinstance(data[section], dict):
            raise ConfigError(f"{where} {item!r}: [{section}] is not a table")
        data[section][key] = value
    return data


def read_scene_toml(path) -> dict:
    """The TOML data of a scene file (UTF-8, a byte-order mark allowed); errors name the file."""
    p = Path(path)
    try:
        if not p.is_file():
            raise ConfigError(f"{path}: scene file not found")
        raw = p.read_bytes()
    except ConfigError:
        raise
    except (OSError, ValueError) as exc:  # a name too long for the file system, a NUL in the name
        raise ConfigError(f"{path}: cannot read the scene file ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        text = raw.decode("utf-8-sig")  # -sig: a byte-order mark (Windows editors) is not TOML
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a UTF-8 text file") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:  # deeply nested arrays/tables
        raise ConfigError(f"{path}: not valid TOML (nested too deeply)") from None


def load_scene(path, overrides=()) -> Scene:
    """Read a scene TOML file (and dotted overrides) into a :class:`Scene`."""
    p = Path(path)
    data = read_scene_toml(p)
    data = apply_overrides(data, overrides)
    return scene_from_dict(data, where=str(path), path=str(p))

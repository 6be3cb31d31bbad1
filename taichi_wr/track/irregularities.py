"""Track irregularities of both rails: PSD-generated (German, FRA) or read from a measured file.

Four **channels** describe the track (all in m, functions of the distance ``s`` along the route):

* ``v`` vertical profile (longitudinal level) of the track centre, **positive up** (+z);
* ``a`` alignment of the track centre, **positive to the left** (+y);
* ``c`` cross level = z_left - z_right, **positive when the left rail is higher**;
* ``g`` gauge deviation, **positive when the gauge is wider** (each rail moves g/2 outward).

The **rail table** used by the kernels holds per rail the lateral (dy, +y = left) and vertical
(dz, +z = up) displacement of the rail from its nominal place (docs/conventions.md: y LEFT, z UP,
side 0 = left). Columns, in this order (:data:`RAIL_COLUMNS`)::

    [left dy, left dz, right dy, right dz]
    left  dy = a + g/2     left  dz = v + c/2
    right dy = a - g/2     right dz = v - c/2

and back: v = (zl + zr)/2, c = zl - zr, a = (yl + yr)/2, g = yl - yr (:func:`rails_to_channels`).

PSD convention: every spectrum here is **one-sided in the spatial angular frequency** Omega
[rad/m], S in m^2/(rad/m), so that the variance in a band is the integral of S dOmega over it
(the wavelength is 2 pi / Omega). Generation (:func:`generate_channels`) is the spectral method:
a sum of cosines at Omega_k = k dOmega with amplitude sqrt(2 S(Omega_k) dOmega) and random phases
(seed-driven), evaluated by one inverse real FFT. Only Omega_k inside the wavelength band
[2 pi / wavelength_max_m, 2 pi / wavelength_min_m] get energy. The four channels are drawn with
independent phases (uncorrelated). Sources and ASSUMED values: docs/irregularities.md.

No ``import taichi`` here: the kernels receive :attr:`Irregularity.table` (and ``table_ds``, the
s-derivatives, for rail velocities ``V d/ds``) as arrays.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from taichi_wr._numbers import parse_decimal
from taichi_wr.errors import ConfigError, did_you_mean

CHANNELS = ("vertical", "alignment", "cross_level", "gauge")
RAIL_COLUMNS = ("left_dy", "left_dz", "right_dy", "right_dz")

# German high-speed spectra (low / high interference). Omega in rad/m, A in m^2 rad/m (m rad).
GERMAN_OMEGA_C = 0.8246
GERMAN_OMEGA_R = 0.0206
GERMAN_OMEGA_S = 0.438
GERMAN_B = 0.75  # m, half the distance between the rail running circles used in the cross-level term
GERMAN = {
    "german-low": {"A_v": 4.032e-7, "A_a": 2.119e-7, "A_g": 5.32e-8},
    "german-high": {"A_v": 1.08e-6, "A_a": 6.125e-7, "A_g": 1.032e-7},
}

# FRA (US) classes 1..6. A_v, A_a in cm^2 rad/m, Omega_s, Omega_c in rad/m, k = 0.25.
# A_v and Omega_c as in the stored implementation cited in docs/irregularities.md; A_a and Omega_s
# ASSUMED (the usual table, e.g. Zhai, Vehicle-Track Coupled Dynamics; not opened here).
FRA_K = 0.25
FRA = {
    1: {"A_v": 1.2107, "A_a": 3.3634, "Omega_s": 0.6046, "Omega_c": 0.8245},
    2: {"A_v": 1.0181, "A_a": 1.2107, "Omega_s": 0.9308, "Omega_c": 0.8245},
    3: {"A_v": 0.6816, "A_a": 0.4128, "Omega_s": 0.8520, "Omega_c": 0.8245},
    4: {"A_v": 0.5376, "A_a": 0.3027, "Omega_s": 1.1312, "Omega_c": 0.8245},
    5: {"A_v": 0.2095, "A_a": 0.0762, "Omega_s": 0.8209, "Omega_c": 0.8245},
    6: {"A_v": 0.0339, "A_a": 0.0339, "Omega_s": 0.4380, "Omega_c": 0.8245},
}
_CM2 = 1e-4  # cm^2 -> m^2

SOURCES = ("none", "german-low", "german-high", *(f"fra-{k}" for k in FRA), "file")
SPECTRA = tuple(s for s in SOURCES if s not in ("none", "file"))

MAX_FILE_MAGNITUDE_MM = 50.0  # larger values in a measured file are taken as a unit or data error
MAX_FILE_DISTANCE_M = 1.0e7  # 10 000 km: a larger distance is a damaged value (and loses the mm resolution of f64)
_LONG_WAVE_FACTOR = 10.0  # generation length >= 10 x the longest wavelength (frequency resolution)


def _number(key: str, value, *, positive: bool = False, minimum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"irregularities.{key}: expected a finite number, got {value!r}")
    if positive and not value > 0:
        raise ConfigError(f"irregularities.{key}: expected a number > 0, got {value!r}")
    if minimum is not None and value < minimum:
        raise ConfigError(f"irregularities.{key}: expected a number >= {minimum:g}, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class IrregularityConfig:
    """What an ``[irregularities]`` scene table holds.

    Attributes:
        source: "none" (perfect track, default), "german-low", "german-high" (German high-speed
            spectra), "fra-1" .. "fra-6" (FRA classes; 6 is the best track) or "file" (measured).
        file: path of the measured file (source = "file" only; relative paths resolve against
            ``base_dir`` of :func:`build_irregularity`, normally the scene's folder). Format: see
            :func:`read_irregularity_file`.
        seed: seed of the random phases (integer >= 0); world w of a per-world batch uses seed + w.
        wavelength_min_m: shortest wavelength generated (1 m, ASSUMED: at 80 km/h a 1 m wave excites
            22 Hz, just above the 20 Hz low-pass of the force assessment; shorter waves are rail
            roughness, not track geometry). Must be >= 4 ds_m.
        wavelength_max_m: longest wavelength generated (120 m, ASSUMED: the usual upper limit of
            simulations with these spectra; covers EN 13848 bands D1 3-25 m and D2 25-70 m and most
            of D3 70-150 m; at 80 km/h it is 0.19 Hz, below the carbody modes).
        ds_m: sampling step of the table (0.05 m = ROUTE_TABLE_DS: 20 samples on the shortest
            default wave, so linear interpolation loses at most 1 - cos(pi/20) = 1.2 % amplitude).
        length_m: length of the table from s = 0 (0 = the length passed to build_irregularity,
            normally the route's). Ignored for files (their own distance range).
        per_world: false: every world of a batch sees the same irregularity (seed); true: world w
            gets its own sample with seed + w (sweeps over seeds). Not allowed with a file.
        fade_in_m: the generated irregularity is faded in over this distance from s = fade_start_m
            by a half-cosine ramp (0 = none; the default), so that a run can start in equilibrium.
        fade_start_m: the generated irregularity is zero before this station (0, the default: from
            s = 0); with fade_in_m it fades in from here. A dynamics run starts with its wheelsets at
            s = 0 .. 2 (lc + lw) (20 m for the CRH2), so 20 m keeps the start on perfect track.
        scale: amplitude factor on the generated or measured irregularity (1 = the spectrum or the
            file as it is; the PSD scales with scale^2). Must be >= 0.
    """

    source: str = "none"
    file: str = ""
    seed: int = 0
    wavelength_min_m: float = 1.0
    wavelength_max_m: float = 120.0
    ds_m: float = 0.05
    length_m: float = 0.0
    per_world: bool = False
    fade_in_m: float = 0.0
    fade_start_m: float = 0.0
    scale: float = 1.0

    def __post_init__(self):
        if not isinstance(self.source, str) or self.source not in SOURCES:
            raise ConfigError(f"irregularities.source: expected one of {', '.join(SOURCES)}, got {self.source!r}")
        if not isinstance(self.file, str):
            raise ConfigError(f"irregularities.file: expected a string (a path), got {self.file!r}")
        if self.source == "file" and not self.file:
            raise ConfigError('irregularities.file: expected a path when source = "file"')
        if self.source != "file" and self.file:
            raise ConfigError(f'irregularities.file: only used with source = "file" (source is {self.source!r})')
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"irregularities.seed: expected an integer >= 0, got {self.seed!r}")
        if not isinstance(self.per_world, bool):
            raise ConfigError(f"irregularities.per_world: expected true or false, got {self.per_world!r}")
        if self.per_world and self.source == "file":
            raise ConfigError('irregularities.per_world: a measured file is the same for every world; expected false')
        values = {
            "wavelength_min_m": _number("wavelength_min_m", self.wavelength_min_m, positive=True),
            "wavelength_max_m": _number("wavelength_max_m", self.wavelength_max_m, positive=True),
            "ds_m": _number("ds_m", self.ds_m, positive=True),
            "length_m": _number("length_m", self.length_m, minimum=0.0),
            "fade_in_m": _number("fade_in_m", self.fade_in_m, minimum=0.0),
            "fade_start_m": _number("fade_start_m", self.fade_start_m, minimum=0.0),
            "scale": _number("scale", self.scale, minimum=0.0),
        }
        if not values["wavelength_max_m"] > values["wavelength_min_m"]:
            raise ConfigError(
                f"irregularities.wavelength_max_m: expected a number > wavelength_min_m = "
                f"{values['wavelength_min_m']:g}, got {self.wavelength_max_m!r}"
            )
        if values["wavelength_min_m"] < 4.0 * values["ds_m"]:
            raise ConfigError(
                f"irregularities.wavelength_min_m: expected >= 4 ds_m = {4.0 * values['ds_m']:g} m (at least four "
                f"samples on the shortest wave), got {self.wavelength_min_m!r}"
            )
        for key, value in values.items():
            object.__setattr__(self, key, value)

    @classmethod
    def from_dict(cls, table: dict, where: str = "[irregularities]") -> IrregularityConfig:
        """Build from a parsed TOML table, rejecting unknown keys by name (ints accepted for floats)."""
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: expected a table, got {table!r}")
        names = [f.name for f in dataclasses.fields(cls)]
        for key in table:
            if key not in names:
                raise ConfigError(f"{where}: unknown key {key!r}{did_you_mean(key, names)}; expected one of: {', '.join(names)}")
        return cls(**table)

    @property
    def band_rad_per_m(self) -> tuple[float, float]:
        """(Omega_min, Omega_max) = (2 pi / wavelength_max_m, 2 pi / wavelength_min_m) [rad/m]."""
        return 2.0 * math.pi / self.wavelength_max_m, 2.0 * math.pi / self.wavelength_min_m


# ----------------------------------------------------------------------------------------- spectra


def psd(source: str, channel: str, omega) -> np.ndarray:
    """One-sided PSD S(Omega) [m^2/(rad/m)] of ``channel`` (one of :data:`CHANNELS`) for a spectrum.

    German (b = 0.75 m)::

        S_v = A_v Oc^2 / ((W^2 + Or^2)(W^2 + Oc^2))            S_a: the same with A_a
        S_c = (A_v / b^2) Oc^2 W^2 / ((W^2 + Or^2)(W^2 + Oc^2)(W^2 + Os^2))
        S_g = A_g Oc^2 W^2 / ((W^2 + Or^2)(W^2 + Oc^2)(W^2 + Os^2))

    S_c is read as the PSD of the cross-level height difference c = z_left - z_right [m] (the
    reading of the stored implementation cited in docs/irregularities.md; see the doubt there).
    FRA class k (A in cm^2 rad/m, converted)::

        S_v = k A_v Oc^2 / (W^2 (W^2 + Oc^2))                  S_a: the same with A_a
        S_c = S_g = 4 k A_v Oc^2 / ((W^2 + Oc^2)(W^2 + Os^2))
    """
    if source not in SPECTRA:
        raise ConfigError(f"psd: source: expected one of {', '.join(SPECTRA)}, got {source!r}")
    if channel not in CHANNELS:
        raise ConfigError(f"psd: channel: expected one of {', '.join(CHANNELS)}, got {channel!r}")
    w2 = np.asarray(omega, dtype=np.float64) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        if source in GERMAN:
            p = GERMAN[source]
            oc2, or2, os2 = GERMAN_OMEGA_C**2, GERMAN_OMEGA_R**2, GERMAN_OMEGA_S**2
            base = oc2 / ((w2 + or2) * (w2 + oc2))
            if channel == "vertical":
                return p["A_v"] * base
            if channel == "alignment":
                return p["A_a"] * base
            high_pass = w2 / (w2 + os2)
            if channel == "cross_level":
                return p["A_v"] / GERMAN_B**2 * base * high_pass
            return p["A_g"] * base * high_pass
        p = FRA[int(source.split("-")[1])]
        oc2, os2 = p["Omega_c"] ** 2, p["Omega_s"] ** 2
        if channel in ("vertical", "alignment"):
            a = p["A_v"] if channel == "vertical" else p["A_a"]
            return FRA_K * a * _CM2 * oc2 / (w2 * (w2 + oc2))
        return 4.0 * FRA_K * p["A_v"] * _CM2 * oc2 / ((w2 + oc2) * (w2 + os2))


def band_variance(source: str, channel: str, omega_min: float, omega_max: float, n: int = 20001) -> float:
    """Integral of :func:`psd` over [omega_min, omega_max] [m^2] (Simpson's rule on a log grid)."""
    from scipy.integrate import simpson

    u = np.linspace(math.log(omega_min), math.log(omega_max), n)
    w = np.exp(u)
    return float(simpson(psd(source, channel, w) * w, x=u))


# -------------------------------------------------------------------------------------- generation


def _generation_size(length_m: float, ds: float, wavelength_max_m: float) -> int:
    need = max(length_m, _LONG_WAVE_FACTOR * wavelength_max_m) / ds + 1.0
    return 1 << int(math.ceil(math.log2(need)))


def generate_channels(config: IrregularityConfig, length_m: float, seed: int | None = None):
    """Sample the four channels of ``config.source`` on s = 0, ds, ..., >= length_m.

    Returns ``(s, channels, dchannels_ds)``: s (N,), channels (N, 4) [v, a, c, g] in m and their
    exact s-derivatives (N, 4) (the derivative of the cosine sum, not a finite difference).
    ``seed`` overrides ``config.seed``. The sum is periodic over the generation length
    (a power of two of samples >= max(length, 10 wavelength_max_m) / ds), of which the first
    N = ceil(length_m / ds) + 1 samples are returned; a fade-in (``fade_start_m``, ``fade_in_m``) is
    applied last.
    """
    if config.source not in SPECTRA:
        raise ConfigError(f"generate_channels: source {config.source!r} is not a spectrum")
    length_m = _number("length_m", length_m, positive=True)
    ds = config.ds_m
    n_gen = _generation_size(length_m, ds, config.wavelength_max_m)
    n_out = int(math.ceil(length_m / ds - 1e-9)) + 1
    d_omega = 2.0 * math.pi / (n_gen * ds)
    k = np.arange(n_gen // 2 + 1)
    omega = k * d_omega
    lo, hi = config.band_rad_per_m
    in_band = (omega >= lo * (1.0 - 1e-12)) & (omega <= hi * (1.0 + 1e-12)) & (k > 0) & (k < n_gen // 2)
    rng = np.random.default_rng(config.seed if seed is None else seed)
    channels = np.empty((n_out, 4))
    derivs = np.empty((n_out, 4))
    for j, name in enumerate(CHANNELS):
        amp = np.zeros_like(omega)
        amp[in_band] = np.sqrt(2.0 * psd(config.source, name, omega[in_band]) * d_omega)
        phase = rng.uniform(0.0, 2.0 * math.pi, size=omega.size)
        # x(s_i) = sum_k amp_k cos(omega_k s_i + phase_k) = Re sum_k C_k e^{i 2 pi k i / n}
        coeff = amp * np.exp(1j * phase)
        # np.fft.irfft(X)[i] = (1/n)(X_0 + 2 Re sum_{k>=1} X_k e^{...}) for interior k
        x = np.fft.irfft(coeff * (n_gen / 2.0), n=n_gen)
        dx = np.fft.irfft(1j * omega * coeff * (n_gen / 2.0), n=n_gen)
        channels[:, j] = x[:n_out]
        derivs[:, j] = dx[:n_out]
    s = np.arange(n_out) * ds
    if config.fade_in_m > 0.0:
        u = np.clip((s - config.fade_start_m) / config.fade_in_m, 0.0, 1.0)
        ramp = 0.5 - 0.5 * np.cos(math.pi * u)
        inside = (u > 0.0) & (u < 1.0)
        dramp = np.where(inside, 0.5 * math.pi / config.fade_in_m * np.sin(math.pi * u), 0.0)
        derivs = derivs * ramp[:, None] + channels * dramp[:, None]
        channels = channels * ramp[:, None]
    elif config.fade_start_m > 0.0:
        ramp = (s >= config.fade_start_m).astype(np.float64)
        derivs = derivs * ramp[:, None]
        channels = channels * ramp[:, None]
    return s, channels, derivs


def channels_to_rails(channels) -> np.ndarray:
    """[v, a, c, g] (..., 4) -> [left dy, left dz, right dy, right dz] (..., 4) (module docstring)."""
    ch = np.asarray(channels, dtype=np.float64)
    v, a, c, g = ch[..., 0], ch[..., 1], ch[..., 2], ch[..., 3]
    return np.stack([a + 0.5 * g, v + 0.5 * c, a - 0.5 * g, v - 0.5 * c], axis=-1)


def rails_to_channels(rails) -> np.ndarray:
    """[left dy, left dz, right dy, right dz] (..., 4) -> [v, a, c, g] (..., 4)."""
    r = np.asarray(rails, dtype=np.float64)
    yl, zl, yr, zr = r[..., 0], r[..., 1], r[..., 2], r[..., 3]
    return np.stack([0.5 * (zl + zr), 0.5 * (yl + yr), zl - zr, yl - yr], axis=-1)


# ---------------------------------------------------------------------------------------- the table


@dataclass(frozen=True)
class Irregularity:
    """Rail irregularities as tables over distance, for one world or per world.

    Attributes:
        s0: distance of row 0 [m]. ds: row spacing [m].
        table: (n_tab, N, 4) rail displacements [left dy, left dz, right dy, right dz] [m];
            n_tab = 1 (shared by every world) or n_worlds (per world; index ``w % n_tab``).
        table_ds: (n_tab, N, 4) their derivatives d/ds [m/m]; the rail velocity of a vehicle at
            speed V is ``V * table_ds`` (linearly interpolated, like the values).
        source: the config's source ("none" gives a zero table of two rows).
        seeds: seed of each table row (empty for files and "none").
    """

    s0: float
    ds: float
    table: np.ndarray
    table_ds: np.ndarray
    source: str = "none"
    seeds: tuple = ()

    @property
    def n_tables(self) -> int:
        return int(self.table.shape[0])

    @property
    def s_end(self) -> float:
        return self.s0 + (self.table.shape[1] - 1) * self.ds

    def _lookup(self, data: np.ndarray, s, world):
        s = np.asarray(s, dtype=np.float64)
        w = np.asarray(world, dtype=np.int64) % self.n_tables
        s, w = np.broadcast_arrays(s, w)
        n = data.shape[1]
        u = (s - self.s0) / self.ds
        i = np.clip(np.floor(u).astype(np.int64), 0, n - 2)
        f = np.clip(u - i, 0.0, 1.0)[..., None]  # constant beyond both ends
        return data[w, i] * (1.0 - f) + data[w, i + 1] * f, s

    def sample(self, s, world=0) -> np.ndarray:
        """Rail displacements at distances s (any shape) -> (..., 4); linear interpolation, the end
        values held beyond both ends. ``world`` (int or array broadcast with s) picks the table."""
        out, _ = self._lookup(self.table, s, world)
        return out

    def sample_ds(self, s, world=0) -> np.ndarray:
        """d/ds of the rail displacements at s -> (..., 4); 0 beyond both ends (values held)."""
        out, s = self._lookup(self.table_ds, s, world)
        inside = (s >= self.s0) & (s <= self.s_end)
        return np.where(inside[..., None], out, 0.0)

    def channels(self, world: int = 0) -> np.ndarray:
        """The (N, 4) channels [v, a, c, g] of one table."""
        return rails_to_channels(self.table[world % self.n_tables])


def build_irregularity(
    config: IrregularityConfig | None = None,
    length_m: float | None = None,
    n_worlds: int = 1,
    base_dir=None,
) -> Irregularity:
    """The :class:`Irregularity` of a run.

    ``length_m``: table length from s = 0 when ``config.length_m`` is 0 (pass the route length).
    ``n_worlds``: batch size; with ``per_world`` one table per world (seeds seed .. seed + n - 1),
    else one shared table. ``base_dir``: folder that a relative ``file`` resolves against.
    """
    config = config if config is not None else IrregularityConfig()
    if isinstance(n_worlds, bool) or not isinstance(n_worlds, int) or n_worlds < 1:
        raise ConfigError(f"build_irregularity: n_worlds: expected an integer >= 1, got {n_worlds!r}")
    if config.source == "none":
        z = np.zeros((1, 2, 4))
        return Irregularity(0.0, config.ds_m, z, z.copy(), "none", ())
    if config.source == "file":
        path = Path(config.file)
        if base_dir is not None and not path.is_absolute():
            path = Path(base_dir) / path
        s, rails = read_irregularity_file(path)
        return resample_rails(s, rails * config.scale, config.ds_m, source="file")
    length = config.length_m if config.length_m > 0.0 else length_m
    if length is None or not length > 0.0:
        raise ConfigError(
            "irregularities.length_m: is 0 (= the route length) but no length was given to build_irregularity"
        )
    seeds = tuple(config.seed + w for w in range(n_worlds)) if config.per_world else (config.seed,)
    tables, derivs = [], []
    for seed in seeds:
        _, ch, dch = generate_channels(config, length, seed=seed)
        tables.append(channels_to_rails(ch) * config.scale)
        derivs.append(channels_to_rails(dch) * config.scale)
    return Irregularity(0.0, config.ds_m, np.stack(tables), np.stack(derivs), config.source, seeds)


def resample_rails(s, rails, ds: float, source: str = "file") -> Irregularity:
    """A one-table :class:`Irregularity` from rail displacements on an increasing, possibly uneven
    grid s (linear interpolation onto s0 + k ds; derivatives by central differences)."""
    s = np.asarray(s, dtype=np.float64)
    rails = np.asarray(rails, dtype=np.float64)
    n = int(math.floor((s[-1] - s[0]) / ds + 1e-9)) + 1
    if n < 2:
        raise ConfigError(f"resample_rails: the data cover {s[-1] - s[0]:g} m, less than one step ds = {ds:g} m")
    grid = s[0] + np.arange(n) * ds
    table = np.stack([np.interp(grid, s, rails[:, j]) for j in range(4)], axis=-1)
    dtable = np.gradient(table, ds, axis=0)
    return Irregularity(float(s[0]), float(ds), table[None], dtable[None], source, ())


# ------------------------------------------------------------------------------------ measured files

_FORMATS = {
    "channels": ("distance_m", "vertical_mm", "alignment_mm", "cross_level_mm", "gauge_mm"),
    "rails": ("distance_m", "left_vertical_mm", "left_lateral_mm", "right_vertical_mm", "right_lateral_mm"),
}


def read_irregularity_file(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a measured irregularity file -> ``(s [m] (N,), rails [m] (N, 4))`` in the table's columns.

    Text, UTF-8; fields separated by commas or by whitespace; blank lines and lines starting with
    ``#`` are skipped. The first other line is the header, with one of two column sets (names
    case-insensitive, any order, extra columns ignored):

    * ``distance_m, vertical_mm, alignment_mm, cross_level_mm, gauge_mm`` (the four channels, signs
      of the module docstring: up, left, left rail higher, wider), or
    * ``distance_m, left_vertical_mm, left_lateral_mm, right_vertical_mm, right_lateral_mm``
      (each rail's displacement: vertical +z up, lateral +y LEFT for both rails).

    Errors (:class:`ConfigError`, naming the file, the line and the column): missing file or
    columns, a row with the wrong number of fields, a non-numeric or non-finite value, distance
    not strictly increasing, |value| > 50 mm (a unit error, most likely), fewer than two rows.
    """
    p = Path(path)
    try:
        if not p.is_file():
            raise ConfigError(f"{p}: irregularity file not found")
        text = p.read_text(encoding="utf-8-sig")  # -sig: a byte-order mark is not part of the header
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: not a UTF-8 text file") from None
    except ConfigError:
        raise
    except (OSError, ValueError) as exc:  # e.g. a file name longer than the file system allows
        raise ConfigError(f"{p}: cannot read the file ({getattr(exc, 'strerror', None) or exc})") from None
    header, names, kind, cols, rows, lines = None, None, None, None, [], []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = [f.strip() for f in (line.split(",") if "," in line else re.split(r"\s+", line))]
        if header is None:
            header = lineno
            names = [f.lower() for f in fields]
            for k, wanted in _FORMATS.items():
                if all(w in names for w in wanted):
                    kind, cols = k, [names.index(w) for w in wanted]
                    break
            if kind is None:
                found = ", ".join(fields)
                options = " | ".join(", ".join(w) for w in _FORMATS.values())
                raise ConfigError(f"{p}:{lineno}: header has columns [{found}]; expected the columns {options}")
            continue
        if len(fields) != len(names):
            raise ConfigError(f"{p}:{lineno}: expected {len(names)} fields (as the header), got {len(fields)}")
        row = []
        for c in cols:
            value = parse_decimal(fields[c])  # strict: no "1_0", no non-ASCII digits
            if value is None:
                raise ConfigError(
                    f"{p}:{lineno}: column {names[c]!r} (field {c + 1}): not a number: {fields[c]!r}"
                )
            if not math.isfinite(value):
                raise ConfigError(f"{p}:{lineno}: column {names[c]!r} (field {c + 1}): not a finite number: {fields[c]!r}")
            if c == cols[0] and abs(value) > MAX_FILE_DISTANCE_M:
                raise ConfigError(
                    f"{p}:{lineno}: column {names[c]!r} (field {c + 1}): |{value:g}| m > {MAX_FILE_DISTANCE_M:g} m "
                    "(expected a distance along the track in m)"
                )
            if c != cols[0] and abs(value) > MAX_FILE_MAGNITUDE_MM:
                raise ConfigError(
                    f"{p}:{lineno}: column {names[c]!r} (field {c + 1}): |{value:g}| mm > {MAX_FILE_MAGNITUDE_MM:g} mm "
                    "(expected irregularities in mm)"
                )
            row.append(value)
        if rows and not row[0] > rows[-1][0]:
            raise ConfigError(
                f"{p}:{lineno}: column 'distance_m': {row[0]:g} after {rows[-1][0]:g} (line {lines[-1]}); "
                "expected strictly increasing distances"
            )
        rows.append(row)
        lines.append(lineno)
    if header is None:
        raise ConfigError(f"{p}: empty file; expected a header line and data rows")
    if len(rows) < 2:
        raise ConfigError(f"{p}: {len(rows)} data row(s) after the header (line {header}); expected at least 2")
    data = np.array(rows)
    s, values = data[:, 0], data[:, 1:] * 1e-3
    if kind == "channels":
        rails = channels_to_rails(values)
    else:  # left_vertical, left_lateral, right_vertical, right_lateral -> [yl, zl, yr, zr]
        rails = values[:, [1, 0, 3, 2]]
    return s, rails


def write_irregularity_file(path, s, rails, kind: str = "rails") -> None:
    """Write rail displacements in one of the two formats that :func:`read_irregularity_file` reads."""
    s = np.asarray(s, dtype=np.float64)
    rails = np.asarray(rails, dtype=np.float64)
    if kind == "channels":
        values = rails_to_channels(rails) * 1e3
    elif kind == "rails":
        values = rails[:, [1, 0, 3, 2]] * 1e3
    else:
        raise ConfigError(f"write_irregularity_file: kind: expected 'channels' or 'rails', got {kind!r}")
    lines = [",".join(_FORMATS[kind])]
    lines += [",".join([f"{si:.6f}"] + [f"{x:.6f}" for x in row]) for si, row in zip(s, values)]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


# ------------------------------------------------------------------------------------------- plots


def channel_psd(irregularity: Irregularity, world: int = 0, nperseg_m: float = 100.0):
    """Welch estimate of the four channels' PSD of one table: (Omega [rad/m], S (n, 4) [m^2/(rad/m)]),
    one-sided in Omega (the module's convention: S_Omega = S_f / (2 pi)); Hann windows of
    ``nperseg_m`` (or the whole table when shorter), 50 % overlap, linear detrend."""
    from scipy.signal import welch  # noqa: PLC0415

    ch = irregularity.channels(world)
    nper = int(min(ch.shape[0], max(16, round(nperseg_m / irregularity.ds))))
    f, p = welch(ch, fs=1.0 / irregularity.ds, window="hann", nperseg=nper, detrend="linear", axis=0)
    return 2.0 * math.pi * f, p / (2.0 * math.pi)


def plot_irregularity(irregularity: Irregularity, path, config: IrregularityConfig | None = None, *,
                      world: int = 0, title: str = ""):
    """PNG of one irregularity table: the four channels [mm] against distance, and their Welch PSD
    against the target spectrum (when ``config.source`` is a spectrum) over the generated band."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    ch = irregularity.channels(world)
    s = irregularity.s0 + irregularity.ds * np.arange(ch.shape[0])
    omega, est = channel_psd(irregularity, world)
    fig, axes = plt.subplots(2, 4, figsize=(15, 6.5))
    labels = ("vertical v", "alignment a", "cross level c", "gauge g")
    for j, name in enumerate(CHANNELS):
        ax = axes[0, j]
        ax.plot(s, ch[:, j] * 1e3, lw=0.6)
        ax.set_title(f"{labels[j]}: rms {np.sqrt(np.mean(ch[:, j] ** 2)) * 1e3:.2f} mm", fontsize=9)
        ax.set_xlabel("distance [m]")
        ax.set_ylabel("[mm]")
        ax.grid(alpha=0.3)
        ax = axes[1, j]
        sel = omega > 0
        ax.loglog(omega[sel], est[sel, j], lw=0.8, label="sample (Welch)")
        if config is not None and config.source in SPECTRA:
            lo, hi = config.band_rad_per_m
            w = np.geomspace(lo, hi, 200)
            target = psd(config.source, name, w) * config.scale**2
            ax.loglog(w, target, "k--", lw=1, label=f"target {config.source}")
            if target.max() > 0:  # the sample's leakage outside the band would stretch the axis
                ax.set_ylim(target.min() * 1e-2, target.max() * 10.0)
            ax.axvspan(omega[sel].min(), lo, color="0.9")
            ax.axvspan(hi, omega[sel].max(), color="0.9")
        ax.set_xlabel("Omega [rad/m]")
        ax.set_ylabel("S [m^2/(rad/m)]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    seeds = f", seed {irregularity.seeds[world % len(irregularity.seeds)]}" if irregularity.seeds else ""
    fig.suptitle(f"{title} irregularity input ({irregularity.source}{seeds}; table {world})".strip(), fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

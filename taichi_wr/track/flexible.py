"""Flexible ballasted track (Zhai's model, physics_reference 3.1-3.3): parameters, packed table, state layout.

Model in one paragraph (equations and signs: docs/track.md). Each rail is an Euler beam, simply
supported over a **section** of length L that moves with the vehicle. Its vertical bending,
lateral bending and torsion are expanded in the sine modes of the section, mass normalised
(physics_reference 3.2): Z_k(x) = sqrt(2 / (m_r L)) sin(k pi x / L) (bending) and
Phi_k(x) = sqrt(2 / (rho I0 L)) sin(k pi x / L) (torsion). Under the rails lie NS sleepers (rigid bodies:
vertical, lateral, roll) on two ballast blocks each (one under each rail seat, vertical), on the
subgrade; neighbouring ballast blocks under the same rail are coupled by shear springs. Rails and
sleepers are coupled by rail pads at each rail seat: vertical, lateral (at the rail foot, below
the roll pivot) and rotational (roll of the rail seat). The model is linear; displacements are from
the static equilibrium of the unloaded track (its own weight is not modelled).

Moving section: the section origin is at s_vehicle - L/2, so the car stays at the section centre
and the modal coordinates live in a frame translating with it. Sleepers are fixed to the GROUND:
they travel backwards through the section, sleeper slot i sits at x_i = (i + 1) l_s - d with the
support shift d = s mod l_s in [0, l_s), s the distance travelled by the section. When s crosses a
multiple of l_s the sleeper and ballast states are relabelled by one slot
(:func:`taichi_wr.track.reference.shift_supports_numpy`, ``shift_supports_ti``): the slot at x = 0
leaves the section, a sleeper at rest enters at x = L. Both ends are the rail's pinned ends, where
every mode shape vanishes, so the rail forces stay continuous through a relabelling. The vehicle
sees sleeper-passing excitation; the cost per step is O((NV + NL + NT) NS), independent of the
route length. Neglected: the convective terms of the rail in the moving frame (order
(V / v_cr)^2 = 0.1 % vertically at 100 km/h, docs/track.md).

State per world, one row of an array (W, N_TRACK) (the same layout for X, V and A):

* rail side r (0 = left, 1 = right), block of NR = NV + NL + NT modal coordinates at
  ``r * NR``: vertical bending (NV, z UP), lateral bending (NL, y LEFT), torsion (NT, roll
  right-hand about +x, about the rail's roll pivot: RAIL_ROLL_DEPTH below the rail top);
* sleeper slot i (NS of them) at ``2 NR + 3 i``: vertical z [m], lateral y [m], roll [rad];
* ballast block of sleeper slot i under rail r at ``2 NR + 3 NS + 2 i + r``: vertical z [m].

All values SI. Importing this module does not import Taichi.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from taichi_wr.errors import ConfigError
from taichi_wr.layout import RAIL_ROLL_DEPTH

# --------------------------------------------------------------------------------------------------
# Column indices of the packed table tp (V, N_TRACK_PARAMS), read as tp[w % V, T_*]

(
    T_NV, T_NL, T_NT, T_NS,  # layout (integers stored as floats)
    T_LENGTH, T_SPACING,  # section length L, sleeper spacing l_s [m]
    T_RAIL_MASS, T_EI_V, T_EI_L, T_GK, T_RHO_I0,  # rail [kg/m, N m^2, N m^2, N m^2/rad, kg m]
    T_ZETA,  # modal damping ratio of every rail mode
    T_PAD_DEPTH,  # depth of the pad (rail foot) below the rail's roll pivot [m]
    T_KPV, T_CPV, T_KPL, T_CPL, T_KPR, T_CPR,  # pad vertical, lateral, rotational
    T_MS, T_IS, T_SEAT,  # sleeper mass, roll inertia, half the distance between the rail seats
    T_KBV, T_CBV, T_KBL, T_CBL,  # sleeper-ballast vertical (per seat), sleeper lateral (per seat)
    T_MB, T_KF, T_CF, T_KW, T_CW,  # ballast block mass, subgrade, shear to the neighbouring blocks
    T_NORM_B, T_NORM_T,  # mode normalisation sqrt(2/(m_r L)), sqrt(2/(rho I0 L))
    T_WAVE, T_C_V, T_C_L, T_C_T,  # pi/L; sqrt(EI_v/m_r), sqrt(EI_l/m_r) [m^2/s], sqrt(GK/rho I0) [m/s]
    T_CREEP_RATE,  # factor of the rail velocities in the contact's creepages (coupling only)
) = range(38)  # fmt: skip
#: Number of columns of the packed track table.
N_TRACK_PARAMS = 38

#: Mode families (the order of the blocks of one rail).
FAMILY_VERTICAL, FAMILY_LATERAL, FAMILY_TORSION = range(3)
#: Sleeper degrees of freedom (per slot): vertical, lateral, roll.
SLEEPER_Z, SLEEPER_Y, SLEEPER_ROLL = range(3)
SLEEPER_NDOF = 3
#: Columns of the loads ON THE RAILS, last axis of ``loads`` (W, 4 wheelsets, 2 sides, 4): lateral
#: force F_y [N] (+ left), vertical force F_z [N] (+ up: a wheel pressing down gives F_z < 0), roll
#: moment about the rail's roll pivot [N m] (right-hand about +x), x of the contact in the section
#: frame [m] (0 <= x <= L). The contact call returns the force on the WHEEL: pass its negative.
LOAD_FY, LOAD_FZ, LOAD_MX, LOAD_X = range(4)
LOAD_NCOL = 4
#: Wheelsets per car (the loads' second axis).
N_WHEELSETS = 4


@dataclass(frozen=True)
class TrackParameters:
    """Zhai's ballasted track with 60 kg/m rail (physics_reference 3.1); per rail seat unless stated.

    Attributes (SI; each default's comment gives its source, "ASSUMED" where no source was opened):
        n_vertical, n_lateral, n_torsion: rail modes per family (the rule NM = L / l_s of
            physics_reference 3.3: the shortest mode's half-wavelength is one sleeper bay).
        section_length: L [m] of the moving section, a multiple of the sleeper spacing.
        n_sections: moving sections per car in the time loop: 1 (one section centred on the carbody
            under all four wheelsets) or 2 (one per bogie, centred on it, under its two wheelsets;
            the rail between the bogies is not modelled: the deflection decays over ~1 m, the
            bogies are 17.5 m apart). Only the coupling (taichi_wr.sim) reads it.
        sleeper_spacing: l_s [m]; NS = L / l_s sleeper slots.
        rail_modulus, rail_mass, rail_iy, rail_iz, rail_torsion_stiffness, rail_density,
            rail_polar_inertia: E [Pa], m_r [kg/m], I_y (vertical bending), I_z (lateral bending)
            [m^4], GK [N m^2/rad], rho [kg/m^3], I0 [m^4] of one rail.
        modal_damping: damping ratio zeta of every rail mode (2 zeta omega_k q_k').
        rail_height: height of the rail [m]; roll_pivot_depth: depth of the rail's roll pivot
            (shear centre, taken at the centroid) below the rail top [m], as the contact geometry
            uses (taichi_wr.layout.RAIL_ROLL_DEPTH). The pad acts at the rail foot, rail_height -
            roll_pivot_depth below the pivot.
        pad_kv, pad_cv, pad_kl, pad_cl: rail pad vertical and lateral stiffness [N/m], damping [N s/m].
        pad_width: rail foot width [m] over which pad_kv acts; the seat's roll stiffness is
            pad_kv w^2 / 12 and damping pad_cv w^2 / 12 (a uniform elastic pad).
        sleeper_mass, sleeper_length: whole sleeper [kg], length [m] (roll inertia m l^2 / 12).
        rail_seat_half_distance: lateral distance of a rail seat from the track centre [m].
        ballast_kv, ballast_cv: sleeper-ballast vertical stiffness/damping per rail seat.
        ballast_kl, ballast_cl: sleeper-ballast lateral stiffness/damping per rail seat (to ground).
        ballast_mass: one ballast block (one per rail seat) [kg].
        subgrade_k, subgrade_c: under each ballast block.
        shear_k, shear_c: shear coupling of a ballast block to each neighbour under the same rail.
        creep_rail_velocity: factor in [0, 1] of the rail's velocities (lateral, vertical, roll
            rate) in the contact's creepages (coupling only; the rail displacements always enter
            the contact geometry). 0 (default): neglected, because with them a creep force is a
            damper f22 / V between the wheel and the rail's local modal mass (~ m_r l_s = 36 kg),
            and the explicit step needs f22 dt / (V m) < 1: 28 at 1 m/s, 1.0 at 100 km/h for
            dt = 1e-4 s (docs/track.md "Coupling"); 1 with dt <~ 1e-5 s.
    """

    # Layout: one 12 m section per bogie (docs/track.md "Sections and cost"): 4.75 m of rail beyond
    # each outer axle of the bogie (the deflection decays as exp(-x / 0.87 m)); NM = L / l_s
    # (physics_reference 3.3: the shortest mode's half-wavelength is one sleeper bay). Torsion:
    # 1.5 L / l_s, because the roll under a point moment converges only like 1 / NT (a string, not a
    # beam). The groundwork's single 60 m section (100/100/150 modes) is n_sections = 1 with those
    # values; the convergence study of docs/track.md compares the two.
    n_vertical: int = 20
    n_lateral: int = 20
    n_torsion: int = 30
    section_length: float = 12.0
    n_sections: int = 2
    sleeper_spacing: float = 0.60  # physics_reference 3.1 (S3)
    # 60 kg/m rail: physics_reference 3.1
    rail_modulus: float = 2.059e11  # S3, S4, S5
    rail_mass: float = 60.64  # S3, S4
    rail_iy: float = 3.217e-5  # S3, S4, S6 (vertical bending)
    rail_iz: float = 5.24e-6  # S4 (lateral bending)
    rail_torsion_stiffness: float = 1.9587e5  # S5 (GK)
    rail_density: float = 7.8e3  # ASSUMED (physics_reference 3.1; S6 uses 7.86e3)
    rail_polar_inertia: float = 3.741e-5  # S4 (I0)
    modal_damping: float = 0.001  # physics_reference 3.2: TTB-2D (S3) uses 0.1 %
    rail_height: float = 0.176  # CHN60 rail height (taichi_wr.layout: "81 mm of 176 mm")
    roll_pivot_depth: float = RAIL_ROLL_DEPTH  # taichi_wr.layout (ASSUMED there: the centroid)
    # Rail pad / fastener
    pad_kv: float = 6.5e7  # S3 (Zhai, Wang & Lin 2004)
    pad_cv: float = 7.5e4  # S3
    pad_kl: float = 1.5e7  # ASSUMED (physics_reference 3.1, from the slab-track papers S4, S5)
    pad_cl: float = 5.0e4  # ASSUMED for ballasted track (S4, S5 are slab track)
    pad_width: float = 0.150  # ASSUMED: 60 kg/m rail foot width; sets the seat's roll stiffness
    # Sleeper
    sleeper_mass: float = 251.0  # S3 (whole sleeper; 125.5 kg per rail seat)
    sleeper_length: float = 2.6  # ASSUMED: type III concrete sleeper; only its roll inertia uses it
    rail_seat_half_distance: float = 0.75  # physics_reference 4: rail centres s0 = 1.5 m apart
    # Ballast and subgrade
    ballast_kv: float = 1.3775e8  # S3
    ballast_cv: float = 5.88e4  # S3
    ballast_kl: float = 5.0e7  # ASSUMED (physics_reference 3.1), per rail seat
    ballast_cl: float = 4.0e4  # ASSUMED (physics_reference 3.1), per rail seat
    ballast_mass: float = 531.4  # S3
    subgrade_k: float = 7.75e7  # S3
    subgrade_c: float = 3.115e4  # S3
    shear_k: float = 7.8e7  # physics_reference 3.1: STD (Zhai 2004), not opened
    shear_c: float = 8.0e4  # physics_reference 3.1: STD (Zhai 2004), not opened
    # Coupling
    creep_rail_velocity: float = 0.0  # explicit stability at dt = 1e-4 s (see the docstring)

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name.startswith("n_"):
                if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                    raise ConfigError(f"track.{f.name}: expected an integer >= 1, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"track.{f.name}: expected a finite number, got {value!r}")
        positive = (
            "section_length", "sleeper_spacing", "rail_modulus", "rail_mass", "rail_iy", "rail_iz",
            "rail_torsion_stiffness", "rail_density", "rail_polar_inertia", "rail_height",
            "roll_pivot_depth", "pad_width", "sleeper_mass", "sleeper_length",
            "rail_seat_half_distance", "ballast_mass",
        )  # fmt: skip
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigError(f"track.{name}: expected a number > 0, got {getattr(self, name)!r}")
        non_negative = (
            "modal_damping", "pad_kv", "pad_cv", "pad_kl", "pad_cl", "ballast_kv", "ballast_cv",
            "ballast_kl", "ballast_cl", "subgrade_k", "subgrade_c", "shear_k", "shear_c",
        )  # fmt: skip
        for name in non_negative:
            if not getattr(self, name) >= 0:
                raise ConfigError(f"track.{name}: expected a number >= 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.creep_rail_velocity <= 1.0:
            raise ConfigError(f"track.creep_rail_velocity: expected a factor in [0, 1], got {self.creep_rail_velocity!r}")
        if self.n_sections not in (1, 2):
            raise ConfigError(f"track.n_sections: expected 1 (one section per car) or 2 (one per bogie), "
                              f"got {self.n_sections!r}")
        ratio = self.section_length / self.sleeper_spacing
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 4:
            raise ConfigError(
                f"track.section_length: expected a multiple (>= 4) of sleeper_spacing = "
                f"{self.sleeper_spacing!r} m, got {self.section_length!r} m"
            )
        if self.roll_pivot_depth >= self.rail_height:
            raise ConfigError(
                f"track.roll_pivot_depth: expected less than rail_height = {self.rail_height!r} m, "
                f"got {self.roll_pivot_depth!r}"
            )

    @property
    def n_sleepers(self) -> int:
        """NS = L / l_s sleeper slots in the section."""
        return int(round(self.section_length / self.sleeper_spacing))

    @property
    def layout(self) -> TrackLayout:
        """The state layout of this track."""
        return TrackLayout(self.n_vertical, self.n_lateral, self.n_torsion, self.n_sleepers)

    @property
    def pad_depth(self) -> float:
        """Depth of the pad (rail foot) below the rail's roll pivot [m]."""
        return self.rail_height - self.roll_pivot_depth

    @property
    def sleeper_roll_inertia(self) -> float:
        """Roll inertia of the sleeper, a uniform bar: m l^2 / 12 [kg m^2] (ASSUMED)."""
        return self.sleeper_mass * self.sleeper_length**2 / 12.0

    def mode_frequencies(self, family: int) -> np.ndarray:
        """omega_k [rad/s], k = 1..n, of a family of the free (unsupported) pinned rail.

        Vertical/lateral: (k pi / L)^2 sqrt(EI / m_r); torsion: (k pi / L) sqrt(GK / (rho I0)).
        """
        n = (self.n_vertical, self.n_lateral, self.n_torsion)[family]
        kw = np.arange(1, n + 1) * (math.pi / self.section_length)
        if family == FAMILY_TORSION:
            return kw * math.sqrt(self.rail_torsion_stiffness / (self.rail_density * self.rail_polar_inertia))
        ei = self.rail_modulus * (self.rail_iy if family == FAMILY_VERTICAL else self.rail_iz)
        return kw**2 * math.sqrt(ei / self.rail_mass)


@dataclass(frozen=True)
class TrackLayout:
    """Index helpers of the per-world state row (W, n_dof); see the module docstring."""

    n_vertical: int
    n_lateral: int
    n_torsion: int
    n_sleepers: int

    @property
    def n_rail(self) -> int:
        """NR = NV + NL + NT modal coordinates per rail."""
        return self.n_vertical + self.n_lateral + self.n_torsion

    @property
    def sleeper_offset(self) -> int:
        return 2 * self.n_rail

    @property
    def ballast_offset(self) -> int:
        return 2 * self.n_rail + SLEEPER_NDOF * self.n_sleepers

    @property
    def n_dof(self) -> int:
        """N_TRACK = 2 NR + 5 NS."""
        return self.ballast_offset + 2 * self.n_sleepers

    def family_size(self, family: int) -> int:
        return (self.n_vertical, self.n_lateral, self.n_torsion)[family]

    def mode(self, side: int, family: int, k: int = 0):
        """Index of mode k (0-based: k = 0 is the sine with one half-wave) of a family of rail ``side``."""
        start = (0, self.n_vertical, self.n_vertical + self.n_lateral)[family]
        return side * self.n_rail + start + k

    def modes(self, side: int, family: int) -> slice:
        """Slice of all modes of a family of rail ``side``."""
        start = self.mode(side, family, 0)
        return slice(start, start + self.family_size(family))

    def sleeper(self, i, dof: int):
        """Index of DOF ``dof`` (SLEEPER_Z, _Y, _ROLL) of sleeper slot i (an int or an int array)."""
        return self.sleeper_offset + SLEEPER_NDOF * i + dof

    def ballast(self, i, side: int):
        """Index of the ballast block of sleeper slot i (an int or an int array) under rail ``side``."""
        return self.ballast_offset + 2 * i + side

    @property
    def n_modes_max(self) -> int:
        """NM = max(NV, NL, NT): the rows of the per-step sine table."""
        return max(self.n_vertical, self.n_lateral, self.n_torsion)

    @property
    def scratch_blocks(self) -> int:
        """vec4 elements of the per-section scratch row of the table evaluation of the track's
        right-hand side (``_flexible_kernels.track_accelerations_tab_ti``): the sine table of the 8
        wheel-load points and the NS sleeper slots, padded to blocks of four points and four modes,
        in both orders (2 x 4 ceil(NM / 4) (2 + ceil(NS / 4))), and the generalised loads
        (6 (1 + ceil(NS / 4)): 2 rails x 3 families, a block of the four wheels and the pads)."""
        nmb = (self.n_modes_max + 3) // 4
        ncb = 2 + (self.n_sleepers + 3) // 4
        return 8 * nmb * ncb + 6 * (ncb - 1)

    def mass_diagonal(self, params: TrackParameters) -> np.ndarray:
        """Diagonal of the mass matrix in these coordinates (1 for the mass-normalised modes)."""
        m = np.ones(self.n_dof)
        i = np.arange(self.n_sleepers)
        m[self.sleeper(i, SLEEPER_Z)] = params.sleeper_mass
        m[self.sleeper(i, SLEEPER_Y)] = params.sleeper_mass
        m[self.sleeper(i, SLEEPER_ROLL)] = params.sleeper_roll_inertia
        m[self.ballast_offset :] = params.ballast_mass
        return m


def pack_track(params: Sequence[TrackParameters] | TrackParameters) -> np.ndarray:
    """The (V, N_TRACK_PARAMS) float64 table of one or more parameter sets (columns ``T_*``).

    V is 1 (one track for every world: kernels read row ``w % 1``) or W. All sets must share one
    layout (mode counts and sleeper count), because all worlds share one state width.
    """
    if isinstance(params, TrackParameters):
        params = [params]
    params = list(params)
    if not params:
        raise ConfigError("track: expected at least one TrackParameters")
    rows = []
    for i, p in enumerate(params):
        if not isinstance(p, TrackParameters):
            raise ConfigError(f"track[{i}]: expected a TrackParameters, got {type(p).__name__}")
        if p.layout != params[0].layout:
            raise ConfigError(
                f"track[{i}]: every parameter set must share one layout (mode counts, sleeper count); "
                f"got {p.layout} and {params[0].layout}"
            )
        row = np.zeros(N_TRACK_PARAMS)
        row[T_NV], row[T_NL], row[T_NT], row[T_NS] = p.n_vertical, p.n_lateral, p.n_torsion, p.n_sleepers
        row[T_LENGTH] = p.section_length
        row[T_SPACING] = p.sleeper_spacing
        row[T_RAIL_MASS] = p.rail_mass
        row[T_EI_V] = p.rail_modulus * p.rail_iy
        row[T_EI_L] = p.rail_modulus * p.rail_iz
        row[T_GK] = p.rail_torsion_stiffness
        row[T_RHO_I0] = p.rail_density * p.rail_polar_inertia
        row[T_ZETA] = p.modal_damping
        row[T_PAD_DEPTH] = p.pad_depth
        row[T_KPV], row[T_CPV] = p.pad_kv, p.pad_cv
        row[T_KPL], row[T_CPL] = p.pad_kl, p.pad_cl
        row[T_KPR] = p.pad_kv * p.pad_width**2 / 12.0
        row[T_CPR] = p.pad_cv * p.pad_width**2 / 12.0
        row[T_MS], row[T_IS], row[T_SEAT] = p.sleeper_mass, p.sleeper_roll_inertia, p.rail_seat_half_distance
        row[T_KBV], row[T_CBV] = p.ballast_kv, p.ballast_cv
        row[T_KBL], row[T_CBL] = p.ballast_kl, p.ballast_cl
        row[T_MB], row[T_KF], row[T_CF] = p.ballast_mass, p.subgrade_k, p.subgrade_c
        row[T_KW], row[T_CW] = p.shear_k, p.shear_c
        row[T_NORM_B] = math.sqrt(2.0 / (p.rail_mass * p.section_length))
        row[T_NORM_T] = math.sqrt(2.0 / (row[T_RHO_I0] * p.section_length))
        row[T_WAVE] = math.pi / p.section_length
        row[T_C_V] = math.sqrt(row[T_EI_V] / p.rail_mass)
        row[T_C_L] = math.sqrt(row[T_EI_L] / p.rail_mass)
        row[T_C_T] = math.sqrt(p.rail_torsion_stiffness / row[T_RHO_I0])
        row[T_CREEP_RATE] = p.creep_rail_velocity
        rows.append(row)
    return np.asarray(rows, dtype=np.float64)


def layout_of(tp: np.ndarray) -> TrackLayout:
    """The state layout of a packed table (row 0; pack_track checks that all rows share it)."""
    tp = np.asarray(tp, dtype=np.float64)
    if tp.ndim != 2 or tp.shape[1] != N_TRACK_PARAMS:
        raise ConfigError(f"tp: expected shape (V, {N_TRACK_PARAMS}), got {tp.shape}")
    return TrackLayout(int(tp[0, T_NV]), int(tp[0, T_NL]), int(tp[0, T_NT]), int(tp[0, T_NS]))


def support_shift(s, spacing: float):
    """(d, n): support shift d = s - n l_s in [0, l_s) and bay count n = floor(s / l_s) of distance s."""
    s = np.asarray(s, dtype=np.float64)
    n = np.floor(s / spacing)
    d = s - n * spacing
    return d, n.astype(np.int64)


def section_positions(params: TrackParameters, wheelset_offsets) -> np.ndarray:
    """x in the section frame of wheelsets at the given offsets ahead of the section centre [m]."""
    return 0.5 * params.section_length + np.asarray(wheelset_offsets, dtype=np.float64)


__all__ = [
    "FAMILY_LATERAL",
    "FAMILY_TORSION",
    "FAMILY_VERTICAL",
    "LOAD_FY",
    "LOAD_FZ",
    "LOAD_MX",
    "LOAD_NCOL",
    "LOAD_X",
    "N_TRACK_PARAMS",
    "N_WHEELSETS",
    "SLEEPER_NDOF",
    "SLEEPER_ROLL",
    "SLEEPER_Y",
    "SLEEPER_Z",
    "TrackLayout",
    "TrackParameters",
    "layout_of",
    "pack_track",
    "section_positions",
    "support_shift",
]

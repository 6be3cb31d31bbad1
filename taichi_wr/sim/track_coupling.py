"""Vehicle-track coupling of the time loop (flexible track): geometry of the sections and the NumPy reference.

The Taichi twin is :mod:`taichi_wr.sim._track_coupling` (called from the fused kernel); this module
has no Taichi import. Conventions: docs/track.md (sections, loads, signs), docs/conventions.md.

Sections: each car runs on ``n_sections`` moving track sections (TrackParameters.n_sections): 1 =
one section centred on the carbody under all four wheelsets, 2 = one per bogie, centred on the
bogie, under its two wheelsets. Track row ``w * n_sections + j`` of the track arrays (T, N_TRACK)
is section j of world w; wheelset a belongs to section ``a // 2`` when there are two, else 0.

* :func:`section_centres` - station of each section's centre relative to the carbody [m];
* :func:`wheelset_section_x` - x of each wheelset in its section's frame [m];
* :func:`section_shifts` - support shift d and bay count of each section at a carbody station;
* :func:`rail_loads_numpy` - loads ON THE RAILS (flexible.LOAD_* columns) from the contacts of a
  forces-at-a-pose call: minus the contact forces, their moments about the displaced rail's roll
  pivot, at the normal-force weighted x of the wheel's contacts;
* :func:`coupled_rhs_numpy` - the whole coupled right-hand side of one world at one state
  (rail states -> forces at the poses -> loads -> track accelerations -> vehicle accelerations),
  the reference the fused kernel's ``kernel_accelerations`` is compared with.
"""

from __future__ import annotations

import numpy as np

from taichi_wr.track import flexible as F
from taichi_wr.track import reference as TR
from taichi_wr.types import (
    C_FORCE_Y,
    C_FORCE_Z,
    C_NORMAL_FORCE,
    C_X,
    C_Y,
    C_Z,
    MAX_CONTACTS,
    RAIL_DY,
    RAIL_DZ,
)
from taichi_wr.vehicle import dofs as D


def section_centres(n_sections: int, lc: float) -> np.ndarray:
    """Station of each section's centre relative to the carbody centre [m]: (0,) or (lc, -lc)."""
    return np.array([0.0]) if n_sections == 1 else np.array([lc, -lc])


def wheelset_section(n_sections: int) -> np.ndarray:
    """Section index of each of the 4 wheelsets."""
    return np.zeros(4, dtype=np.int64) if n_sections == 1 else np.array([0, 0, 1, 1])


def wheelset_section_x(params: F.TrackParameters, lc: float, lw: float, q_x=None) -> np.ndarray:
    """x [m] of the 4 wheelsets in their sections' frames: L / 2 + station - section centre + q_x.

    q_x: (4,) the wheelsets' longitudinal displacements (vehicle DOF WX), default 0.
    """
    stations = np.array(D.body_station_offsets(lc, lw)[3:7])
    centres = section_centres(params.n_sections, lc)[wheelset_section(params.n_sections)]
    qx = np.zeros(4) if q_x is None else np.asarray(q_x, dtype=np.float64)
    return 0.5 * params.section_length + (stations - centres) + qx


def section_shifts(params: F.TrackParameters, s: float, lc: float):
    """(d (n_sections,), bays (n_sections,)) of the sections when the carbody centre is at station s."""
    return F.support_shift(s + section_centres(params.n_sections, lc), params.sleeper_spacing)


def rail_loads_numpy(rail_grid: np.ndarray, contact: np.ndarray, n_contacts: np.ndarray, rails: np.ndarray,
                     x_wheelset: np.ndarray) -> np.ndarray:
    """Loads on the rails (B, 2, LOAD_NCOL) of B wheelsets from their contacts.

    rail_grid: (P, 2, GRID_NCOL) of the contact model (pivot columns), row b % P; contact (B, 2, C,
    C_NCOL_FORCES) and n_contacts (B, 2) of a forces-at-a-pose call; rails (B, 2, 6) the rail
    states it used (types.RAIL_*); x_wheelset (B,) the wheelsets' x in their section frames [m].
    F_y, F_z = -(sum of the contact forces on the wheel); M_x = sum over the contacts of
    (y_c - y_p) F_z,c - (z_c - z_p) F_y,c with the pivot (y_p, z_p) of the displaced rail; x = the
    wheelset's x plus the normal-force weighted mean of the contacts' x (relative to the wheelset).
    """
    from taichi_wr.layout import GRID_PIVOT_Q, GRID_PIVOT_Z  # noqa: PLC0415

    nb = contact.shape[0]
    out = np.zeros((nb, 2, F.LOAD_NCOL))
    for b in range(nb):
        p = b % rail_grid.shape[0]
        for k in range(2):
            sign = 1.0 - 2.0 * k
            pivot_y = sign * rail_grid[p, k, GRID_PIVOT_Q] + rails[b, k, RAIL_DY]
            pivot_z = rail_grid[p, k, GRID_PIVOT_Z] + rails[b, k, RAIL_DZ]
            fy = fz = mx = nsum = xsum = 0.0
            for c in range(min(int(n_contacts[b, k]), MAX_CONTACTS)):
                row = contact[b, k, c]
                gy, gz = -row[C_FORCE_Y], -row[C_FORCE_Z]
                fy += gy
                fz += gz
                mx += TR.rail_roll_moment(gy, gz, row[C_Y], row[C_Z], pivot_y, pivot_z)
                nsum += row[C_NORMAL_FORCE]
                xsum += row[C_NORMAL_FORCE] * row[C_X]
            x = x_wheelset[b] + (xsum / nsum if nsum > 0.0 else 0.0)
            out[b, k] = (fy, fz, mx, x)
    return out


def section_loads(params: F.TrackParameters, wheel_loads: np.ndarray) -> np.ndarray:
    """(n_sections, 4, 2, LOAD_NCOL) track loads of one world from its wheelsets' (4, 2, LOAD_NCOL):
    each section carries its own wheelsets' loads; the other slots are zero (at x = 0)."""
    out = np.zeros((params.n_sections, 4, 2, F.LOAD_NCOL))
    for a, j in enumerate(wheelset_section(params.n_sections)):
        out[j, a] = wheel_loads[a]
    return out


def coupled_rhs_numpy(params: F.TrackParameters, tp: np.ndarray, x: np.ndarray, xd: np.ndarray, shifts: np.ndarray,
                      wheelset_x: np.ndarray, forces_at_rails):
    """Track accelerations (n_sections, N_TRACK) and the intermediate arrays of one world, by NumPy.

    x, xd: (n_sections, N_TRACK) track state; shifts (n_sections,); wheelset_x (4,);
    ``forces_at_rails(rails (4, 2, 6)) -> (Contacts, rail_grid)`` evaluates the contacts with those
    rail states (forces_at_pose(backend="numpy") in the tests). Returns (track_acc, rails, loads,
    contacts).
    """
    sec = wheelset_section(params.n_sections)
    rails = np.zeros((4, 2, 6))
    for a in range(4):
        rs = TR.rail_state_at(tp, x[sec[a]:sec[a] + 1], xd[sec[a]:sec[a] + 1], np.full((1, 4), wheelset_x[a]))
        rails[a] = rs[0, 0]
        rails[a, :, 3:] *= params.creep_rail_velocity  # the rates enter only the creepages
    contacts, rail_grid = forces_at_rails(rails)
    wheel = rail_loads_numpy(rail_grid, contacts.contact, contacts.n_contacts, rails, wheelset_x)
    loads = section_loads(params, wheel)
    acc = TR.track_accelerations_numpy(tp, x, xd, loads, shifts)
    return acc, rails, loads, contacts


__all__ = [
    "coupled_rhs_numpy",
    "rail_loads_numpy",
    "section_centres",
    "section_loads",
    "section_shifts",
    "wheelset_section",
    "wheelset_section_x",
]

"""Shared definitions of the contact-geometry solvers (NumPy reference and Taichi kernels).

Both implementations write the same fixed-size outputs, laid out by the index constants below, so
that tests can compare them array by array and the dynamics kernel can reuse the layout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from taichi_wr.errors import ConfigError

# The column layouts and the status codes live in taichi_wr.types (one module for every
# container); the names below keep the geometry's own spelling.
from taichi_wr.types import (  # noqa: E402
    BIG,
    C_ANGLE,
    C_GAP,
    C_INDEX,
    C_NCOL,
    C_RADIUS,
    C_RAIL_CURV,
    C_RAIL_Q,
    C_RAIL_Z,
    C_WHEEL_CURV,
    C_WHEEL_SLOPE,
    C_WHEEL_U,
    C_X,
    C_Y,
    C_Z,
    CONTACT_FIELDS,
    MAX_CONTACTS,
    P_ITER,
    P_NCOL,
    P_RESID,
    P_RESOLVED,
    P_ROLL,
    P_STATUS,
    P_ZC,
    S_C1,
    S_DMIN,
    S_NCOL,
    S_NCONT,
    S_OVERFLOW,
    Status,
)

#: Solver status codes (``pose_out[:, P_STATUS]``), the geometry members of :class:`Status`.
STATUS_OK = int(Status.OK)
STATUS_NO_BRACKET = int(Status.NO_BRACKET)
STATUS_NOT_CONVERGED = int(Status.NOT_CONVERGED)
STATUS_NO_CONTACT = int(Status.NO_CONTACT)
STATUS_TEXT = {int(s): s.text for s in (Status.OK, Status.NO_BRACKET, Status.NOT_CONVERGED, Status.NO_CONTACT)}

#: How far below zero the gap of a static contact other than C1 can be [m] (docs/geometry.md,
#: "Refined minima"): each wheel's dmin is the lower of its discrete minimum and its lowest-parabola
#: local minimum, both polished by the gap of the interpolated wheel point; a third local minimum
#: whose interpolated point dips lower is not seen by the roll iteration. Measured: -4.6 nm at
#: worst on 7e5 random poses of the envelope's profile pairs (400 points per wheel);
#: tests/test_envelope.py::test_contact_gaps_are_not_below_zero.
GAP_TOLERANCE = 5.0e-7

#: G-law constants of the seed's eq 17 [m N^-2/3 with R in m].
G_LAW = {"conical": (4.57e-8, -0.149), "worn": (3.68e-8, -0.115)}


def static_penetration(wheel_load_n: float, radius_m: float, tread: str = "worn") -> float:
    """Elastic penetration of C1 under a static wheel load (seed eq 16-17) [m].

    delta_1 = G N^(2/3) with G = 4.57e-8 R^-0.149 (conical tread) or 3.68e-8 R^-0.115 (worn or
    concave tread). The paper's 6.89e-2 mm (14 t axle, R = 0.43 m) is the worn-tread law with
    N = 70 kN (g = 10 m/s^2).
    """
    if tread not in G_LAW:
        raise ConfigError(f"tread: expected one of {sorted(G_LAW)}, got {tread!r}")
    if not (math.isfinite(wheel_load_n) and wheel_load_n > 0):
        raise ConfigError(f"wheel-load: expected a positive force in N, got {wheel_load_n!r}")
    if not (math.isfinite(radius_m) and radius_m > 0):
        raise ConfigError(f"radius: expected a positive radius in m, got {radius_m!r}")
    coef, expo = G_LAW[tread]
    return coef * radius_m**expo * wheel_load_n ** (2.0 / 3.0)


#: ContactOptions.search values.
SEARCH_MODES = ("windowed", "exhaustive")


@dataclass(frozen=True)
class ContactOptions:
    """Options of the static contact search (SI units).

    Attributes:
        eps_t: first-contact tolerance |dmin_left - dmin_right| [m] (eq 6; 1e-9 m = 1e-6 mm).
        approach: eps_d of eq 12 [m], the elastic approach within which a further minimum of the
            distance function counts as a contact (static: the C1 penetration of eq 16).
        eps_s: wheel-slope difference that keeps two coplanar contacts apart (eq 19).
        single_point: report C1 only (the paper's single-point method).
        roll_bracket: the roll search stays within |theta| <= roll_bracket [rad] (0.05, about
            twice the roll of a wheelset hard on its flange); no sign change of
            dmin_l - dmin_r inside it is reported as "no bracket".
        max_iter: limit on residual evaluations of the roll iteration (bracketing included).
        roll: None (default) to find the roll by the iteration of eq 6; a number [rad] prescribes
            it (no iteration; the wheelset is lowered by the mean of the two dmin, so the residual
            |dmin_l - dmin_r| is reported, not driven to zero). Useful for zero-roll conventions.
        search: "windowed" (default): after the first roll evaluation each wheel's minimum is
            searched near where the last one was, the contact scan skips rail lookups that cannot
            change its result and checks that the iteration ended on the global minimum (else the
            pose is solved again exhaustively); "exhaustive": every wheel point at every roll
            evaluation. Same contacts; the roll may differ within the eps_t bound
            (docs/geometry.md, "Windowed search"). Single-point mode always searches exhaustively.
    """

    eps_t: float = 1.0e-9
    approach: float = 6.89e-5
    eps_s: float = 0.05
    single_point: bool = False
    roll_bracket: float = 0.05
    max_iter: int = 100
    roll: float | None = None
    search: str = "windowed"

    def __post_init__(self):
        if self.search not in SEARCH_MODES:
            raise ConfigError(f"search: expected one of {', '.join(SEARCH_MODES)}, got {self.search!r}")
        positive = {"eps_t": self.eps_t, "roll_bracket": self.roll_bracket}
        for key, value in positive.items():
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{key}: expected a positive number, got {value!r}")
        if not (math.isfinite(self.approach) and 0 <= self.approach < 0.01):
            raise ConfigError(f"approach: expected a penetration in [0, 0.01) m, got {self.approach!r}")
        if not (math.isfinite(self.eps_s) and self.eps_s >= 0):
            raise ConfigError(f"eps_s: expected a slope difference >= 0, got {self.eps_s!r}")
        if self.roll is not None and not (math.isfinite(self.roll) and abs(self.roll) < 0.2):
            raise ConfigError(f"roll: expected a prescribed roll |roll| < 0.2 rad or None, got {self.roll!r}")
        if not (1 <= int(self.max_iter) <= 10_000):
            raise ConfigError(f"max_iter: expected 1..10000, got {self.max_iter!r}")

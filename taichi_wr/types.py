"""Containers of the contact and time-loop stages: one module with every shape, unit and column.

The layout follows mujoco_warp's ``types.py``: enums, the device-resident model (built once, read by
every kernel), and the per-world data written by the kernels, each with its shape and SI unit.
Shapes use the batch vocabulary of the project:

* ``B`` wheelsets in one call (a fleet: ``B = 4 W`` for W vehicles, wheelset ``b = 4 w + axle``);
* ``P`` profile sets, 1 or B (a kernel reads profile set ``p = b % P``);
* ``R`` rail states, 1 or B (rail state ``b % R``); ``C = MAX_CONTACTS`` contact slots per wheel;
* side axis 2: 0 = left, 1 = right (docs/conventions.md).

Importing this module does not start Taichi: :class:`DeviceContactModel` allocates its Taichi
arrays on construction, through :mod:`taichi_wr._runtime`.

Why ndarrays in an argpack and not fields in a ``@ti.data_oriented`` class (architecture.md's
picture): a kernel compiled for an argpack of ndarrays serves every model of the same array ranks
(a sweep over wear states builds new models without recompiling), whereas each new field
container recompiles the kernels that take it as a template (about 75 ms here). The argpack
instance is built once per model and reused: building a fresh one costs about 0.4 ms per call.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from taichi_wr import _runtime

#: Maximum contacts reported per wheel; further separate contacts replace the shallowest one and
#: set the overflow flag.
MAX_CONTACTS = 4
#: At-pose batches up to this size run their kernel's loop serially: for a few wheelsets waking the
#: thread pool (~0.1 ms per launch) costs more than the second core gains (bench_forces.py).
SERIAL_MAX = 8
#: Stand-in for +infinity inside kernels (a gap where no rail lies below the wheel point).
BIG = 1.0e30


class Status(enum.IntEnum):
    """The one status code of every stage: geometry, conicity and the time loop.

    Geometry (per pose): OK, NO_BRACKET, NOT_CONVERGED, NO_CONTACT. Conicity (per amplitude): OK,
    NEUTRAL (Delta-r vanishes over the orbit: infinite wavelength, conicity 0), NO_OSCILLATION.
    Time loop (per world): OK, DERAILED (a wheel lifted beyond the limit or no rail below it),
    NON_FINITE (a state went NaN/inf: the run stops, nothing after it is trusted).
    """

    OK = 0
    NO_BRACKET = 1
    NOT_CONVERGED = 2
    NO_CONTACT = 3
    NEUTRAL = 4
    NO_OSCILLATION = 5
    DERAILED = 6
    NON_FINITE = 7

    @property
    def text(self) -> str:
        """Human-readable description (printed in summaries)."""
        return _STATUS_TEXT[self]

    @property
    def label(self) -> str:
        """Short machine label (conicity CSV ``status`` column, JSON)."""
        return self.name.lower()


_STATUS_TEXT = {
    Status.OK: "ok",
    Status.NO_BRACKET: "no bracket for the roll iteration",
    Status.NOT_CONVERGED: "roll iteration did not converge",
    Status.NO_CONTACT: "no rail below a wheel",
    Status.NEUTRAL: "neutral (Delta-r vanishes over the orbit)",
    Status.NO_OSCILLATION: "no oscillation",
    Status.DERAILED: "derailed",
    Status.NON_FINITE: "non-finite state",
}

# --------------------------------------------------------------------------------------------------
# Column layouts of the per-pose, per-side and per-contact arrays (shared by the NumPy references
# and the kernels, so tests compare them array by array).

#: Per-pose outputs of the static solve, last axis of ``pose`` (B, P_NCOL). P_RESOLVED: 1 where the
#: windowed search failed its global check and the pose was solved again exhaustively.
P_ROLL, P_ZC, P_STATUS, P_ITER, P_RESID, P_RESOLVED = range(6)
P_NCOL = 6
#: Per-side outputs, last axis of ``side`` (B, 2, S_NCOL): contact count, minimum of the distance
#: function dmin [m] (< 0: the wheel penetrates; BIG: no rail below), overflow flag, slot of C1.
S_NCONT, S_DMIN, S_OVERFLOW, S_C1 = range(4)
S_NCOL = 4
#: Per-contact geometry, last axis of ``contact`` (B, 2, C, >= C_NCOL): wheel profile coordinate u
#: [m], rail q (outward from the track centre) [m] and z [m] in the displaced rail's own frame,
#: contact point x, y, z [m] (x relative to the wheelset centre, y and z in the track frame),
#: rolling radius [m], contact angle [rad], gap above C1 [m], wheel and rail profile curvature
#: [1/m], wheel profile slope dh/du [-], fractional wheel-point index.
(
    C_WHEEL_U,
    C_RAIL_Q,
    C_RAIL_Z,
    C_X,
    C_Y,
    C_Z,
    C_RADIUS,
    C_ANGLE,
    C_GAP,
    C_WHEEL_CURV,
    C_RAIL_CURV,
    C_WHEEL_SLOPE,
    C_INDEX,
) = range(13)
#: Columns the static geometry writes (the static solve allocates exactly these).
C_NCOL = 13
#: At-pose columns: the VERTICAL overlap of the wheel point below the rail surface [m] (the
#: distance function's depth, -(dmin + gap)) and the NORMAL approach delta_n = overlap cos(delta)
#: [m] that the Hertz law takes (first order in the overlap; docs/mechanics.md).
C_VERTICAL_OVERLAP = 13
C_NORMAL_APPROACH = 14
#: Mechanics columns (forces at a pose): normal force N [N]; saturated creep forces F_1, F_2 on the
#: contact axes t1, t2 [N] and spin moment M_z [N m] (on the wheel); creepages xi_x, xi_y [-] and
#: spin phi [1/m]; Hertz semi-axes a (rolling), b (lateral) [m]; SHE factor epsilon [-]; the
#: conformal flag (0/1); the contact force on the wheel in track axes [N].
(
    C_NORMAL_FORCE,
    C_CREEP_FORCE_1,
    C_CREEP_FORCE_2,
    C_SPIN_MOMENT,
    C_CREEP_X,
    C_CREEP_Y,
    C_SPIN,
    C_SEMI_A,
    C_SEMI_B,
    C_SATURATION,
    C_CONFORMAL,
    C_FORCE_X,
    C_FORCE_Y,
    C_FORCE_Z,
) = range(15, 29)
#: At-pose column: the relative lateral curvature B [1/m] of the contact measured from the width of
#: its overlap region (the distance function's region below the rail around the contact;
#: geometry._kernels.overlap_curvature, docs/mechanics.md "Lateral curvature"): what Hertz takes
#: with ``lateral_curvature = "overlap"``; the point value (k_wheel + k_rail) / 2 where the region is
#: not measurable.
C_LATERAL_CURV = 29
#: Width of the per-contact array of the forces-at-a-pose call.
C_NCOL_FORCES = 30

#: Per-wheel resultants, last axis of ``wheel`` (B, 2, W_NCOL): force on the wheel from all its
#: contacts [N] and their moment about the wheelset centre [N m], track axes.
W_FX, W_FY, W_FZ, W_MX, W_MY, W_MZ = range(6)
W_NCOL = 6

#: Names of the per-contact fields and their columns (``Contacts.field``, StaticContactResult).
CONTACT_FIELDS = {
    "wheel_u": C_WHEEL_U,
    "rail_q": C_RAIL_Q,
    "rail_z": C_RAIL_Z,
    "x": C_X,
    "y": C_Y,
    "z": C_Z,
    "rolling_radius": C_RADIUS,
    "contact_angle": C_ANGLE,
    "gap": C_GAP,
    "wheel_curvature": C_WHEEL_CURV,
    "rail_curvature": C_RAIL_CURV,
    "wheel_slope": C_WHEEL_SLOPE,
    "point_index": C_INDEX,
}
#: The at-pose and mechanics fields of :class:`Contacts` beyond :data:`CONTACT_FIELDS`.
FORCE_FIELDS = {
    "vertical_overlap": C_VERTICAL_OVERLAP,
    "normal_approach": C_NORMAL_APPROACH,
    "lateral_curvature": C_LATERAL_CURV,
    "normal_force": C_NORMAL_FORCE,
    "creep_force_1": C_CREEP_FORCE_1,
    "creep_force_2": C_CREEP_FORCE_2,
    "spin_moment": C_SPIN_MOMENT,
    "creepage_x": C_CREEP_X,
    "creepage_y": C_CREEP_Y,
    "spin": C_SPIN,
    "semi_axis_a": C_SEMI_A,
    "semi_axis_b": C_SEMI_B,
    "saturation": C_SATURATION,
    "conformal": C_CONFORMAL,
    "force_x": C_FORCE_X,
    "force_y": C_FORCE_Y,
    "force_z": C_FORCE_Z,
}

# --------------------------------------------------------------------------------------------------
# Inputs of the forces-at-a-pose call (NumPy layouts; the kernels read them through structs).

#: Wheelset pose, last axis of ``pose`` (B, 4): lateral displacement y [m] (left +), height of the
#: wheelset centre above the track plane minus the mean nominal radius dz [m], roll, yaw [rad].
POSE_Y, POSE_DZ, POSE_ROLL, POSE_YAW = range(4)
POSE_NCOL = 4
#: Wheelset motion, last axis of ``motion`` (B, 8): forward speed V of the track frame [m/s] (sign
#: = running direction), lateral and vertical velocity [m/s], roll and yaw rate [rad/s] (relative
#: to the track frame), spin Omega about the axle [rad/s] (> 0 rolling forward), track curvature
#: kappa at the wheelset [1/m] (+ left curve), roll rate of the track frame (cant ramp) [rad/s].
MOT_SPEED, MOT_VY, MOT_VZ, MOT_ROLL_RATE, MOT_YAW_RATE, MOT_SPIN, MOT_CURVATURE, MOT_FRAME_ROLL_RATE = range(8)
MOT_NCOL = 8
#: Rail state per side, last axis of ``rails`` (R, 2, 6): lateral, vertical displacement [m] and
#: roll (torsion, right-hand about +x) [rad] of the rail, then their rates [m/s, m/s, rad/s].
RAIL_DY, RAIL_DZ, RAIL_ROLL, RAIL_VY, RAIL_VZ, RAIL_ROLL_RATE = range(6)
RAIL_STATE_NCOL = 6

#: Normal-contact laws (``MaterialParameters.normal_law``): Hertz N = C_H delta^1.5 from the
#: contact's curvatures (paper eq 23-24), or the paper's empirical G-law delta = G N^(2/3) (eq 16-17)
#: with the worn-tread or the conical-tread constants.
NORMAL_LAW_HERTZ, NORMAL_LAW_G_WORN, NORMAL_LAW_G_CONICAL = range(3)
NORMAL_LAWS = {"hertz": NORMAL_LAW_HERTZ, "g-worn": NORMAL_LAW_G_WORN, "g-conical": NORMAL_LAW_G_CONICAL}


class _UploadCounter:
    """Counts host-to-device uploads of contact models (tests pin "uploaded once")."""

    count = 0


#: Process-wide count of :meth:`DeviceContactModel.upload` calls.
UPLOADS = _UploadCounter()


@dataclass
class DeviceContactModel:
    """A :class:`taichi_wr.layout.ContactModel` uploaded once, with the mechanics tables.

    Attributes (Taichi ndarrays, f64):
        wheel: (P, 2, n, 6) wheel points (layout.WHEEL_*). rail: (P, 2, nt, 5) rail tables.
        grid: (P, 2, 6) rail grid [q0 m, dq m, nodes, highest point z m, roll pivot q m, pivot z m].
        hertz: (N_h, 3) Hertz shape table over s = ln(B/A) (mechanics.hertz.build_hertz_table).
        bounds: (P, 2, 4) bounds for the contact window's rescan rule (window_bounds).
        slope_near: (P, 2, nt) per rail node the steepest rail slope within WINDOW_LATERAL_REACH
            (window_slope_near), for the window's per-point rescan rule.
        yaw_sens: (P, 2, n) per wheel point the bound K of how fast its tracing point moves with
            yaw (window_yaw_sensitivity), for the same rule.
        blocks: (P, 2, nb + nc, BLOCK_NCOL) per block of wheel points, then per coarse block, the
            ranges of eta, R and |tan delta| (point_blocks), for the static search's block skipping.
        rail_max: (P, 2, 3, L, nt) range-maximum (sparse) tables of the rail cells' highest
            points and slopes (rail_range_max), for the same.
        kalker: (2, 4, 10, 3) Kalker's coefficient table (mechanics.kalker.KALKER_TABLE).
        hertz_s_min, hertz_step: the Hertz table's grid.
        pack: the argpack handed to every kernel (built once).
        uploads: how many times host tables were copied to the device (1 after construction).
    """

    host: object = field(repr=False)
    bounds: object = field(repr=False)
    slope_near: object = field(repr=False)
    yaw_sens: object = field(repr=False)
    blocks: object = field(repr=False)
    rail_max: object = field(repr=False)
    guess: object = field(repr=False)
    wheel: object = field(repr=False)
    rail: object = field(repr=False)
    grid: object = field(repr=False)
    hertz: object = field(repr=False)
    kalker: object = field(repr=False)
    hertz_s_min: float
    hertz_step: float
    pack: object = field(repr=False)
    uploads: int = 0
    _scratch: dict = field(default_factory=dict, repr=False)
    #: Kernel struct arguments built for this model, by options (building one costs ~0.1 ms).
    structs: dict = field(default_factory=dict, repr=False)
    #: forces.forces_at_pose's evaluators for this model, by (B, options): most recent last.
    evaluators: dict = field(default_factory=dict, repr=False)

    def scratch(self, n_wheelsets: int):
        """The at-pose search's scratch argpack (window state, gap buffer) for B wheelsets, allocated
        on first use and reused (geometry._kernels.ContactScratch)."""
        if n_wheelsets not in self._scratch:
            from taichi_wr.geometry import _kernels  # noqa: PLC0415
            ti = _runtime.ti()
            n = self.host.n_points
            self._scratch[n_wheelsets] = _kernels.ContactScratch(
                win=ti.ndarray(ti.f64, (n_wheelsets, 2, _kernels.WIN_NCOL)),
                gaps=ti.ndarray(ti.f64, (n_wheelsets, 2, n)),
            )
        return self._scratch[n_wheelsets]

    @classmethod
    def upload(cls, model) -> DeviceContactModel:
        """Copy the model's tables (and the default Hertz and Kalker tables) to the device."""
        _runtime.ensure_initialized()
        from taichi_wr.geometry import _kernels  # noqa: PLC0415 - Taichi is running now
        from taichi_wr.mechanics.creep import default_hertz_table  # noqa: PLC0415
        from taichi_wr.mechanics.kalker import KALKER_TABLE  # noqa: PLC0415

        table = default_hertz_table()
        arrays = {
            "wheel": model.wheel,
            "rail": model.rail,
            "grid": model.rail_grid,
            "hertz": np.asarray(table["values"], dtype=np.float64),
            "kalker": np.asarray(KALKER_TABLE, dtype=np.float64),
            "bounds": np.concatenate([window_bounds(model), trace_monotonicity(model)], axis=2),
            "slope_near": window_slope_near(model),
            "yaw_sens": window_yaw_sensitivity(model),
            "blocks": point_blocks(model),
            "rail_max": rail_range_max(model),
            "guess": first_minimum_guess(model),
        }
        dev = {name: _to_device(arr) for name, arr in arrays.items()}
        UPLOADS.count += 1
        pack = _kernels.ContactTables(**dev)
        return cls(
            host=model,
            hertz_s_min=float(table["s_min"]),
            hertz_step=float(table["step"]),
            pack=pack,
            uploads=1,
            **dev,
        )


#: Lateral reach [m] of the contact window's per-point rescan rule: the window is kept only while
#: every wheel point can have moved at most this far across the rail since the last full scan, so
#: that the steepest rail slope within this reach of a point bounds how fast its gap can change
#: (geometry._kernels.wheel_contacts_window). 2 mm: some hundred steps of lateral motion in a curve.
WINDOW_LATERAL_REACH = 2.0e-3


#: Roll and yaw limits [rad] of the window's per-point rescan rule (beyond them the window rescans
#: every step): |roll| <= WINDOW_ROLL_LIMIT; |yaw| <= the profile set's yaw limit (window_bounds,
#: column 4): WINDOW_YAW_LIMIT or less, so that every wheel point's tracing line stays well
#: defined (yaw^2 (1 + tan^2 delta) <= 1/2 for the steepest point).
WINDOW_ROLL_LIMIT = 0.02
WINDOW_YAW_LIMIT = 0.02


#: Roll limit [rad] of the table-range restriction of the static search (trace_monotonicity): the
#: roll iteration stays within ContactOptions.roll_bracket (default 0.05 rad).
MONOTONE_ROLL_LIMIT = 0.06
#: Yaw grid step [rad] of the restriction's check, and the largest yaw checked (the API's limit).
_MONOTONE_YAW_STEP = 0.0025
_MONOTONE_YAW_MAX = 0.2


def trace_monotonicity(model) -> np.ndarray:
    """(P, 2, 2) per profile set and side: direction (+1, -1; 0 none) in which the tracing points'
    lateral offset py (eq 4-5) grows with the wheel-point index, and the yaw limit [rad] up to which
    it does so at every |roll| <= MONOTONE_ROLL_LIMIT.

    Checked on a grid of 41 rolls and yaws 0, 0.0025, ... rad (py is even in the yaw), requiring
    every step dir (py_{i+1} - py_i) >= 0.1 |eta_{i+1} - eta_i|; the limit is the last yaw of the
    grid up to which every yaw passes. py is smooth in roll and yaw, and between grid nodes it
    moves by far less than that margin, so the order holds for every pose within the limits. Where
    it holds, the wheel points over the rail table are one index range, which the static search
    finds by bisection (geometry._kernels.table_range).
    """
    from taichi_wr.layout import WHEEL_ETA, WHEEL_R, WHEEL_TAND  # noqa: PLC0415

    n_sets = model.wheel.shape[0]
    out = np.zeros((n_sets, 2, 2))
    rolls = np.linspace(-MONOTONE_ROLL_LIMIT, MONOTONE_ROLL_LIMIT, 41)[:, None]
    for p in range(n_sets):
        for k in range(2):
            w = model.wheel[p, k]
            eta, radius, tand = w[:, WHEEL_ETA], w[:, WHEEL_R], w[:, WHEEL_TAND]
            need = 0.1 * np.abs(np.diff(eta))
            direction = 0.0
            limit = -1.0
            for j in range(int(round(_MONOTONE_YAW_MAX / _MONOTONE_YAW_STEP)) + 1):
                yaw = j * _MONOTONE_YAW_STEP
                lx = -np.cos(rolls) * np.sin(yaw)
                ly = np.cos(rolls) * np.cos(yaw)
                lz = np.sin(rolls)
                s2 = ly * ly + lz * lz
                arg = np.maximum(s2 - tand * tand * lx * lx, 0.0)
                py = ly * (eta - radius * tand * lx * lx / s2) + lz * radius * np.sqrt(arg) / s2
                step = np.diff(py, axis=1)
                if j == 0:
                    direction = 1.0 if np.median(step) > 0 else -1.0
                if not np.all(direction * step >= need):
                    break
                limit = yaw
            out[p, k] = (direction, limit) if limit >= 0.0 else (0.0, 0.0)
    return out


#: Columns of point_blocks (P, 2, nb, BLOCK_NCOL): the smallest and largest eta [m], radius R
#: [m] (Hermite overshoot included) and |tan delta| of a block's points and its neighbours, the
#: block size M (wheel points; the same in every row), the slope c of the segment's chord and the
#: range of R - c eta [m] over the segment (interpolated points included).
BLOCK_ETA_LO, BLOCK_ETA_HI, BLOCK_R_LO, BLOCK_R_HI, BLOCK_TAND, BLOCK_SIZE, BLOCK_CHORD, BLOCK_DEV_LO, BLOCK_DEV_HI = range(9)
BLOCK_NCOL = 9


def block_size(n_points: int) -> int:
    """Wheel points per block of the static search's block skipping: about sqrt(n) / 2, a power of
    two in 4..64 (8 at n = 300 and 400, 16 at n = 600 and 1200: the fastest windowed search measured,
    docs/geometry.md "Windowed search"; n = 300 was 4, n / 75, before)."""
    m = 2.0 ** round(np.log2(np.sqrt(max(n_points, 1)) / 2.0))
    return int(min(64, max(4, m)))


#: Fine blocks per coarse block of point_blocks (the static search first tests the coarse block).
COARSE_BLOCKS = 4


def point_blocks(model) -> np.ndarray:
    """(P, 2, nb + nc, BLOCK_NCOL): rows 0 .. nb - 1 per block b of wheel points (points bM .. bM +
    M - 1, M = block_size(n), nb = ceil(n / M)), then rows nb .. nb + nc - 1 per coarse block c of
    M_c = COARSE_BLOCKS M points (points c M_c .. c M_c + M_c - 1, nc = ceil(n / M_c)), each row
    with its own size in BLOCK_SIZE (the static search tests a coarse block first and skips it
    whole, else its fine blocks). Per row: the ranges of eta, R and |tan delta| over the extended
    segment of points bM - 2 .. bM + M + 1 (clamped to the profile), and everything between them:
    eta and tan delta of an interpolated point are convex combinations of two neighbours'; its
    radius (geometry._kernels.hermite_radius) h00 R_i + h01 R_j + d (h10 t_i + h11 t_j), with
    h00 + h01 = 1, h00, h01 in [0, 1] and |h10|, |h11| <= 4/27, lies within d (|t_i| + |t_j|) 4/27
    of [min R, max R] (d = eta_j - eta_i); that overshoot over every pair of the segment widens the
    R range, plus 1e-12 m for rounding. The chord slope c = (R_e - R_a) / (eta_e - eta_a) of the
    segment's end points a, e and the range of D = R - c eta: at the points, and between points i, j
    = i + 1 at the fraction s, D(s) = h00 D_i + h01 D_j + d s (1 - s) ((1 - s)(t_i - c) - s (t_j - c))
    (the h01 - s = -s (1 - s)(1 - 2 s) of the linear eta folded in), within d max(|t_i - c|, |t_j -
    c|) / 4 of [min D, max D]. geometry._kernels.block_bound and block_gap_bound turn a row into
    bounds of the tracing points and gaps at a pose."""
    n = model.wheel.shape[2]
    m = block_size(n)
    return np.concatenate([_point_block_rows(model, m), _point_block_rows(model, COARSE_BLOCKS * m)], axis=2)


def _point_block_rows(model, m: int) -> np.ndarray:
    """point_blocks' rows for blocks of m points."""
    from taichi_wr.layout import WHEEL_ETA, WHEEL_R, WHEEL_TAND  # noqa: PLC0415

    n_sets, _, n = model.wheel.shape[:3]
    nb = (n + m - 1) // m
    out = np.zeros((n_sets, 2, nb, BLOCK_NCOL))
    for p in range(n_sets):
        for k in range(2):
            w = model.wheel[p, k]
            eta, r, t = w[:, WHEEL_ETA], w[:, WHEEL_R], np.abs(w[:, WHEEL_TAND])
            pair = np.zeros(n)  # overshoot of the interpolation between points i and i + 1
            pair[:-1] = np.abs(np.diff(eta)) * (t[:-1] + t[1:]) * (4.0 / 27.0)
            ts = w[:, WHEEL_TAND]
            for b in range(nb):
                a, e = max(b * m - 2, 0), min(b * m + m + 1, n - 1)
                seg = slice(a, e + 1)
                over = float(pair[a:e].max()) if e > a else 0.0
                chord = (r[e] - r[a]) / (eta[e] - eta[a]) if eta[e] != eta[a] else 0.0
                dev = r[seg] - chord * eta[seg]
                mis = np.abs(ts[seg] - chord)
                dev_over = float((np.abs(np.diff(eta[seg])) * np.maximum(mis[:-1], mis[1:])).max()) / 4.0 if e > a else 0.0
                out[p, k, b] = (eta[seg].min(), eta[seg].max(), r[seg].min() - over - 1e-12,
                                r[seg].max() + over + 1e-12, t[seg].max(), m, chord,
                                dev.min() - dev_over - 1e-12, dev.max() + dev_over + 1e-12)
    return out


def rail_cell_max(model) -> np.ndarray:
    """(P, 2, nt) per rail-table cell j (nodes j, j + 1): the highest point of its cubic z_j + t (b
    + t (c2 + t c3)), b = dz/dq dq (geometry._kernels.rail_z), t in [0, 1]: the ends and the
    interior extrema, plus 1e-12 m for rounding. Cells beyond the used table repeat the last."""
    from taichi_wr.layout import GRID_DQ, GRID_N, RAIL_C2, RAIL_C3, RAIL_DZDQ, RAIL_Z  # noqa: PLC0415

    n_sets, _, nt = model.rail.shape[:3]
    out = np.zeros((n_sets, 2, nt))
    for p in range(n_sets):
        for k in range(2):
            nv = int(model.rail_grid[p, k, GRID_N])
            c = model.rail[p, k, : nv - 1]
            z0, c2, c3 = c[:, RAIL_Z], c[:, RAIL_C2], c[:, RAIL_C3]
            b = c[:, RAIL_DZDQ] * model.rail_grid[p, k, GRID_DQ]
            best = np.maximum(z0, z0 + b + c2 + c3)
            qa, qb, qc = 3.0 * c3, 2.0 * c2, b
            disc = qb * qb - 4.0 * qa * qc
            with np.errstate(divide="ignore", invalid="ignore"):
                root = np.sqrt(np.where(disc >= 0, disc, 0.0))
                for sgn in (1.0, -1.0):
                    tt = np.where(np.abs(qa) > 1e-300, (-qb + sgn * root) / (2.0 * qa), -qc / np.where(qb != 0, qb, 1.0))
                    ok = (disc >= 0) & np.isfinite(tt) & (tt > 0.0) & (tt < 1.0)
                    tt = np.where(ok, tt, 0.0)
                    best = np.where(ok, np.maximum(best, z0 + tt * (b + tt * (c2 + tt * c3))), best)
            out[p, k, : nv - 1] = best + 1e-12
            out[p, k, nv - 1 :] = out[p, k, nv - 2]
    return out


def rail_cell_slopes(model) -> np.ndarray:
    """(P, 2, 2, nt) per rail-table cell j: the largest and the negated smallest slope dz/dq of its
    cubic, (b + t (2 c2 + 3 c3 t)) / dq for t in [0, 1] (the ends and the vertex), widened by 1e-9
    for rounding. Cells beyond the used table repeat the last."""
    from taichi_wr.layout import GRID_DQ, GRID_N, RAIL_C2, RAIL_C3, RAIL_DZDQ  # noqa: PLC0415

    n_sets, _, nt = model.rail.shape[:3]
    out = np.zeros((n_sets, 2, 2, nt))
    for p in range(n_sets):
        for k in range(2):
            nv = int(model.rail_grid[p, k, GRID_N])
            dq = model.rail_grid[p, k, GRID_DQ]
            c = model.rail[p, k, : nv - 1]
            b, c2, c3 = c[:, RAIL_DZDQ] * dq, c[:, RAIL_C2], c[:, RAIL_C3]
            ends = np.stack([b, b + 2.0 * c2 + 3.0 * c3])
            with np.errstate(divide="ignore", invalid="ignore"):
                tv = np.where(c3 != 0.0, -c2 / (3.0 * np.where(c3 != 0.0, c3, 1.0)), -1.0)
            inside = (tv > 0.0) & (tv < 1.0)
            tv = np.where(inside, tv, 0.0)
            vertex = np.where(inside, b + tv * (2.0 * c2 + 3.0 * c3 * tv), ends[0])
            hi = np.maximum(ends.max(axis=0), vertex) / dq + 1e-9
            lo = np.minimum(ends.min(axis=0), vertex) / dq - 1e-9
            out[p, k, 0, : nv - 1] = hi
            out[p, k, 1, : nv - 1] = -lo
            out[p, k, :, nv - 1 :] = out[p, k, :, nv - 2 : nv - 1]
    return out


def rail_range_max(model) -> np.ndarray:
    """(P, 2, 3, L, nt) sparse tables of three per-cell quantities q: the cell's highest point
    (rail_cell_max), its largest slope and its negated smallest slope (rail_cell_slopes). Entry
    (q, l, j) is the largest of cells j .. j + 2^l - 1 (l = 0 .. L - 1, 2^(L-1) <= nt < 2^L; entries
    reaching past the table repeat the last cells), so that the largest over cells j0 .. j1 is the
    larger of entries (q, l, j0) and (q, l, j1 - 2^l + 1), 2^l <= j1 - j0 + 1 < 2^(l+1)
    (geometry._kernels.rail_max_over, rail_slopes_over)."""
    cell = np.concatenate([rail_cell_max(model)[:, :, None], rail_cell_slopes(model)], axis=2)
    nt = cell.shape[3]
    levels = max(1, int(np.floor(np.log2(nt))) + 1)
    out = np.zeros(cell.shape[:3] + (levels, nt))
    out[:, :, :, 0] = cell
    for lv in range(1, levels):
        h = 1 << (lv - 1)
        prev = out[:, :, :, lv - 1]
        shifted = np.concatenate([prev[..., h:], np.repeat(prev[..., -1:], h, axis=-1)], axis=-1)
        out[:, :, :, lv] = np.maximum(prev, shifted)
    return out


def window_yaw_sensitivity(model) -> np.ndarray:
    """(P, 2, n) per wheel point: K such that its tracing point (eq 4-5) moves by at most
    K max(|yaw_0|, |yaw_1|) |yaw_1 - yaw_0| (|dpy| + |dpz|, m) when the yaw changes from yaw_0 to
    yaw_1 within the yaw limit at |roll| <= WINDOW_ROLL_LIMIT.

    With l = (-cos(roll) sin(yaw), cos(roll) cos(yaw), sin(roll)), u = l_x^2, s2 = 1 - u, t = tan
    delta: py = l_y a0 + l_z b0, pz = l_z a0 - l_y b0, a0 = eta - r t u / s2,
    b0 = r sqrt(1 - u (1 + t^2)) / s2; every yaw derivative carries sin(yaw) (|d l_y / d yaw| <=
    |yaw|, |du / d yaw| <= 2 |yaw|), and with u <= u_max = sin^2(yaw limit), A = 1 - u (1 + t^2)
    >= 1/2: |da0/du| <= r |t| / s2^2, |db0/du| <= r ((1 + t^2) / (2 sqrt(1/2) s2) + 1 / s2^2),
    so |dpy/dyaw| + |dpz/dyaw| <= |yaw| K with
    K = |eta| + r |t| u_max / s2 + r / s2 + 2 (1 + sin(roll limit)) (r |t| / s2^2 + |db0/du|).
    """
    return _yaw_sensitivity(model, window_bounds(model))


def _yaw_sensitivity(model, bounds) -> np.ndarray:
    from taichi_wr.layout import WHEEL_ETA, WHEEL_R, WHEEL_TAND  # noqa: PLC0415

    out = np.zeros(model.wheel.shape[:3])
    for p in range(model.wheel.shape[0]):
        for k in range(2):
            w = model.wheel[p, k]
            eta, r, t = np.abs(w[:, WHEEL_ETA]), w[:, WHEEL_R], np.abs(w[:, WHEEL_TAND])
            u_max = np.sin(bounds[p, k, 4]) ** 2
            s2 = 1.0 - u_max
            db0 = r * ((1.0 + t * t) / (2.0 * np.sqrt(0.5) * s2) + 1.0 / s2 ** 2)
            da0 = r * t / s2 ** 2
            out[p, k] = eta + r * t * u_max / s2 + r / s2 + 2.0 * (1.0 + np.sin(WINDOW_ROLL_LIMIT)) * (da0 + db0)
    return out


def window_slope_near(model, reach: float = WINDOW_LATERAL_REACH) -> np.ndarray:
    """(P, 2, nt) per rail-table node j: the steepest |dz/dq| of the nodes within reach + one cell
    of node j (node values x 1.1 + 0.1, the margin of window_bounds for the Hermite cells), so that
    for any q within ``reach`` of a point of cell j (or j's left neighbour cell) the rail slope is
    below it. Nodes beyond the table's used length repeat the last used node's value."""
    from taichi_wr.layout import GRID_DQ, GRID_N, RAIL_DZDQ  # noqa: PLC0415

    n_sets, _, nt = model.rail.shape[:3]
    out = np.zeros((n_sets, 2, nt))
    for p in range(n_sets):
        for k in range(2):
            g = model.rail_grid[p, k]
            nv = int(g[GRID_N])
            slope = 1.1 * np.abs(model.rail[p, k, :nv, RAIL_DZDQ]) + 0.1
            m = int(np.ceil(reach / g[GRID_DQ])) + 2
            padded = np.concatenate([np.full(m, slope[0]), slope, np.full(m, slope[-1])])
            windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * m + 1)
            out[p, k, :nv] = windows.max(axis=1)
            out[p, k, nv:] = out[p, k, nv - 1]
    return out


def window_bounds(model) -> np.ndarray:
    """(P, 2, 8) per profile set and side: steepest rail slope |dz/dq| (node values x 1.1 + 0.1, a
    margin for the Hermite cells between nodes), steepest wheel |tan delta|, farthest wheel point
    from the wheelset centre [m], farthest rail-table point from the rail's roll pivot [m], the
    yaw limit of the window rule [rad] (WINDOW_YAW_LIMIT, or less so that
    yaw^2 (1 + tan^2 delta) <= 1/2 for the steepest point) and the largest yaw sensitivity K
    (window_yaw_sensitivity), and the highest rail point within WINDOW_LATERAL_REACH (plus two
    cells) of the table's first and last node [m] (geometry._kernels.BOUND_* columns)."""
    from taichi_wr.layout import GRID_N, GRID_PIVOT_Q, GRID_PIVOT_Z, GRID_DQ, GRID_Q0, RAIL_DZDQ, RAIL_Z  # noqa: PLC0415
    from taichi_wr.layout import WHEEL_ETA, WHEEL_R, WHEEL_TAND  # noqa: PLC0415

    n_sets = model.wheel.shape[0]
    out = np.zeros((n_sets, 2, 8))
    for p in range(n_sets):
        for k in range(2):
            g = model.rail_grid[p, k]
            nv = int(g[GRID_N])
            table = model.rail[p, k, :nv]
            q = g[GRID_Q0] + g[GRID_DQ] * np.arange(nv)
            wheel = model.wheel[p, k]
            out[p, k, 0] = 1.1 * float(np.abs(table[:, RAIL_DZDQ]).max()) + 0.1
            out[p, k, 1] = float(np.abs(wheel[:, WHEEL_TAND]).max())
            out[p, k, 2] = float(np.hypot(wheel[:, WHEEL_ETA], wheel[:, WHEEL_R]).max())
            out[p, k, 3] = float(np.hypot(q - g[GRID_PIVOT_Q], table[:, RAIL_Z] - g[GRID_PIVOT_Z]).max())
            # The highest rail point within the window's lateral reach of each end of the table: a
            # wheel point beyond an end that moves onto the rail meets nothing higher.
            m = int(np.ceil(WINDOW_LATERAL_REACH / g[GRID_DQ])) + 2
            out[p, k, 6] = float(table[:m, RAIL_Z].max()) + 1e-9
            out[p, k, 7] = float(table[-m:, RAIL_Z].max()) + 1e-9
            tmax = float(np.abs(wheel[:, WHEEL_TAND]).max())
            out[p, k, 4] = min(WINDOW_YAW_LIMIT, float(np.arcsin(min(1.0, np.sqrt(0.5 / (1.0 + tmax * tmax))))))
    sens = _yaw_sensitivity(model, out)
    out[:, :, 5] = sens.max(axis=2)
    return out


#: Lateral grid of :func:`first_minimum_guess` [m]: wheelset positions -Y..Y in steps of dY.
GUESS_Y_HALF_RANGE = 0.025
GUESS_Y_STEP = 1.0e-4
#: A jump of the guessed minimum: the wheel point moves by more than this [m of eta] from one grid
#: position to the next (the tread-to-flange-root jump, two near-equal minima); no guess within
#: GUESS_JUMP_BAND [m of y] of one, where the pose's yaw and the grid step can put the minimum in
#: the other basin.
GUESS_JUMP_ETA = 1.0e-3
GUESS_JUMP_BAND = 4.0e-4
#: The guess is used for poses with |yaw| up to this [rad] (the grid is at yaw 0; beyond, the first
#: evaluation searches every point, as without a guess: at 40-70 mrad a guessed first window ended
#: some iterations on rolls 5e-10 rad from the unguessed ones).
GUESS_YAW_LIMIT = 0.025
#: Columns before the guessed indices in each (p, k) row: first y [m], step [m], count.
GUESS_Y0, GUESS_DY, GUESS_N = range(3)
GUESS_HEADER = 3


def first_minimum_guess(model) -> np.ndarray:
    """(P, 2, GUESS_HEADER + G) per profile set and side, the wheel point of the smallest gap at roll
    0 and yaw 0 on a grid of wheelset positions y (GUESS_Y_HALF_RANGE, GUESS_Y_STEP), or -1: no
    point with a rail below it, or within GUESS_JUMP_BAND of a jump of that point (GUESS_JUMP_ETA).
    The windowed static search centres the windows of its first roll evaluation there
    (geometry._kernels.solve_roll; a -1 side searches every point, as before). Only a guess: the
    search widens a window whose minimum reaches its edge, and the global check solves a pose again
    exhaustively when the iteration ends on another minimum than the discrete minimum over every
    point, so a wrong guess costs time, never exactness (docs/geometry.md, "Windowed search"). The
    minimum is that of the distance function (geometry.reference.distance_function), whose argmin
    does not depend on the centre height."""
    from taichi_wr.geometry.reference import distance_function  # noqa: PLC0415 - no import cycle at module load
    from taichi_wr.layout import SIDE_SIGNS, WHEEL_ETA  # noqa: PLC0415

    n_y = int(round(2.0 * GUESS_Y_HALF_RANGE / GUESS_Y_STEP)) + 1
    y = -GUESS_Y_HALF_RANGE + GUESS_Y_STEP * np.arange(n_y)
    zero = np.zeros(n_y)
    n_sets = model.wheel.shape[0]
    band = int(np.ceil(GUESS_JUMP_BAND / GUESS_Y_STEP))
    out = np.zeros((n_sets, 2, GUESS_HEADER + n_y))
    out[:, :, GUESS_Y0] = y[0]
    out[:, :, GUESS_DY] = GUESS_Y_STEP
    out[:, :, GUESS_N] = n_y
    n = model.wheel.shape[2]
    # The minimum over every stride-th point, then over the points around it: a guess need not be
    # exact, and the full (G, n) evaluation took 0.1-0.35 s per model at n = 1200-2400.
    stride = max(1, n // 300)
    near_coarse = np.arange(-stride, stride + 1)
    rows = np.arange(n_y)
    for p in range(n_sets):
        for k in range(2):
            wheel, rail, grid, sign = model.wheel[p, k], model.rail[p, k], model.rail_grid[p, k], SIDE_SIGNS[k]
            coarse, _ = distance_function(wheel[::stride], rail, grid, sign, y, zero, zero, zero)
            centre = np.argmin(coarse, axis=1) * stride
            cand = np.clip(centre[:, None] + near_coarse[None, :], 0, n - 1)
            fine, _ = distance_function(wheel[cand], rail, grid, sign, y, zero, zero, zero)
            pick = np.argmin(fine, axis=1)
            idx = cand[rows, pick]
            valid = fine[rows, pick] < BIG
            eta = wheel[idx, WHEEL_ETA]
            jump = (np.abs(np.diff(eta)) > GUESS_JUMP_ETA) | (valid[1:] != valid[:-1])
            near = np.zeros(n_y, dtype=bool)
            for j in np.flatnonzero(jump):
                near[max(j + 1 - band, 0):j + 1 + band] = True
            out[p, k, GUESS_HEADER:] = np.where(valid & ~near, idx, -1)
    return out


def _to_device(array: np.ndarray):
    ti = _runtime.ti()
    arr = np.ascontiguousarray(array, dtype=np.float64)
    out = ti.ndarray(ti.f64, arr.shape)
    out.from_numpy(arr)
    return out


def device_model(model) -> DeviceContactModel:
    """The device copy of a host ContactModel, uploaded on first use and cached on the model.

    Every later call (static solves, at-pose calls, chunks of a study) reuses it; a model whose
    tables are replaced gets a new upload (the cache is keyed by the identity of the arrays).
    """
    key = (id(model.wheel), id(model.rail), id(model.rail_grid))
    cached = getattr(model, "_device", None)
    if cached is None or cached[0] != key:
        cached = (key, DeviceContactModel.upload(model))
        model._device = cached
    return cached[1]


@dataclass
class Contacts:
    """Per-contact and per-wheel results of B wheelsets (host copies, SI units).

    Attributes:
        contact: (B, 2, C, C_NCOL_FORCES) geometry columns C_* written by the contact search, the
            at-pose columns (vertical overlap, normal approach) and the mechanics columns written by
            the force evaluation in place.
        side: (B, 2, S_NCOL) count, dmin, overflow, slot of C1 per wheel.
        wheel: (B, 2, W_NCOL) resultant force on each wheel [N] and its moment about the wheelset
            centre [N m], track axes.
        wheelset: (B, 6) the sum of both wheels: force [N], moment [N m].
    """

    contact: np.ndarray
    side: np.ndarray
    wheel: np.ndarray
    wheelset: np.ndarray

    @property
    def n_contacts(self) -> np.ndarray:
        """(B, 2) contacts per wheel."""
        return self.side[:, :, S_NCONT].astype(np.int64)

    @property
    def valid(self) -> np.ndarray:
        """(B, 2, C) which slots hold a contact."""
        return np.arange(MAX_CONTACTS)[None, None, :] < self.n_contacts[:, :, None]

    def field(self, name: str) -> np.ndarray:
        """(B, 2, C) one named per-contact field (0 in empty slots)."""
        col = CONTACT_FIELDS.get(name, FORCE_FIELDS.get(name))
        if col is None:
            raise KeyError(f"unknown contact field {name!r}; known: {sorted(CONTACT_FIELDS) + sorted(FORCE_FIELDS)}")
        return np.where(self.valid, self.contact[..., col], 0.0)

    @classmethod
    def empty(cls, n_wheelsets: int) -> Contacts:
        return cls(
            contact=np.zeros((n_wheelsets, 2, MAX_CONTACTS, C_NCOL_FORCES)),
            side=np.zeros((n_wheelsets, 2, S_NCOL)),
            wheel=np.zeros((n_wheelsets, 2, W_NCOL)),
            wheelset=np.zeros((n_wheelsets, 6)),
        )

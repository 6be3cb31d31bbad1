"""Column layouts of the time loop's world record and log rows (no Taichi import).

World record, ``world`` (W, WORLD_NCOL), one row per world (vehicle), SI units:
    WORLD_TIME [s], WORLD_DISTANCE [m] (route station of the carbody centre), WORLD_SPEED [m/s],
    WORLD_END [m] (station where the run ends), WORLD_STATUS (types.Status), WORLD_STEPS (steps
    made), WORLD_ROWS (log rows written in the current launch), WORLD_EVENT_TIME [s],
    WORLD_EVENT_DISTANCE [m], WORLD_EVENT_WHEELSET (0-3), WORLD_EVENT_SIDE (0 left, 1 right) of the
    event that stopped the world (derailment), -1 when none; WORLD_SPIN_RADIUS [m]: the wheelsets
    spin at Omega = V / WORLD_SPIN_RADIUS, the rolling radius of the centred wheelset (r0 for new
    profiles), so that a centred wheelset rolls free of longitudinal creep; WORLD_EVENT_QUANTITY:
    for a NON_FINITE stop, the first quantity that left the finite range, i for displacement q[i]
    and N_DOF + i for velocity qd[i] (vehicle.dofs.DOF_NAMES[i]), 2 N_DOF for the flexible track's
    state, -1 when none.

Log row, ``log`` (W, rows, LOG_NCOL):
    LOG_TIME [s], LOG_DISTANCE [m];
    LOG_BODY + 6 j + d: displacement d (x, y, z, roll, pitch, yaw) [m, rad] of body j (0 carbody,
        1 front bogie, 2 rear bogie) relative to its track frame;
    LOG_WHEELSET + 5 a + d: wheelset a's (x, y, z, roll, yaw) [m, rad];
    LOG_WHEEL + LOGW_NCOL (2 a + k) + c: per wheel (a, side k): LOGW_Y lateral force ON THE WHEEL in
        track axes F_y [N] (+ left), LOGW_Q vertical force on the wheel F_z [N] (+ up = the wheel load
        on the rail), LOGW_NCONT contacts, LOGW_DMIN the distance function's minimum [m] (< 0 in
        contact; capped at 1 m where no rail is below);
    LOG_CONTACT + LOGC_NCOL ((2 a + k) C + c) + j: contact slot c of that wheel: normal force [N],
        position on the wheel profile (canonical u [m]), on the rail (outward q [m]), contact angle
        [rad], contact force on the wheel F_y, F_z in track axes [N], height on the rail (its own frame) [m],
        the wear number T gamma = |T_x xi_x + T_y xi_y| [N] (creep forces in the contact plane times
        the longitudinal and lateral creepages; spin left out, as in the usual T-gamma wear models);
        all 0 in an empty slot.
"""

from __future__ import annotations

from taichi_wr.types import MAX_CONTACTS

(
    WORLD_TIME,
    WORLD_DISTANCE,
    WORLD_SPEED,
    WORLD_END,
    WORLD_STATUS,
    WORLD_STEPS,
    WORLD_ROWS,
    WORLD_EVENT_TIME,
    WORLD_EVENT_DISTANCE,
    WORLD_EVENT_WHEELSET,
    WORLD_EVENT_SIDE,
    WORLD_SPIN_RADIUS,
    WORLD_EVENT_QUANTITY,
) = range(13)
WORLD_NCOL = 13

N_LOG_BODY_DOF = 6
LOGWS_NCOL = 5
LOGW_Y, LOGW_Q, LOGW_NCONT, LOGW_DMIN = range(4)
LOGW_NCOL = 4
LOGC_NORMAL_FORCE, LOGC_WHEEL_U, LOGC_RAIL_Q, LOGC_ANGLE, LOGC_FORCE_Y, LOGC_FORCE_Z, LOGC_RAIL_Z, LOGC_TGAMMA = range(8)
LOGC_NCOL = 8

LOG_TIME = 0
LOG_DISTANCE = 1
LOG_BODY = 2
LOG_WHEELSET = LOG_BODY + 3 * N_LOG_BODY_DOF
LOG_WHEEL = LOG_WHEELSET + 4 * LOGWS_NCOL
LOG_CONTACT = LOG_WHEEL + 8 * LOGW_NCOL
LOG_NCOL = LOG_CONTACT + 8 * MAX_CONTACTS * LOGC_NCOL

SIDE_LABELS = ("left", "right")
BODY_LABELS = ("carbody", "bogie1", "bogie2")
DOF_LABELS = ("x", "y", "z", "roll", "pitch", "yaw")
WHEELSET_DOF_LABELS = ("x", "y", "z", "roll", "yaw")
CONTACT_LABELS = ("normal_force_N", "wheel_u_m", "rail_q_m", "contact_angle_rad", "force_y_N", "force_z_N", "rail_z_m",
                  "tgamma_N")


def wheel_column(a: int, k: int, j: int) -> int:
    """Log column of quantity LOGW_* j of wheelset a (0-3), side k (0 left, 1 right)."""
    return LOG_WHEEL + LOGW_NCOL * (2 * a + k) + j


def contact_column(a: int, k: int, c: int, j: int) -> int:
    """Log column of quantity LOGC_* j of contact slot c of wheelset a, side k."""
    return LOG_CONTACT + LOGC_NCOL * ((2 * a + k) * MAX_CONTACTS + c) + j


def wheelset_column(a: int, d: int) -> int:
    """Log column of DOF d (x, y, z, roll, yaw) of wheelset a."""
    return LOG_WHEELSET + LOGWS_NCOL * a + d


def body_column(j: int, d: int) -> int:
    """Log column of DOF d (x, y, z, roll, pitch, yaw) of body j (0 carbody, 1, 2 bogies)."""
    return LOG_BODY + N_LOG_BODY_DOF * j + d

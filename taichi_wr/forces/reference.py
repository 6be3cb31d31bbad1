"""NumPy reference of the forces at a pose (mirror of :mod:`taichi_wr.forces._kernels`).

Geometry by :func:`taichi_wr.geometry.reference.contact_at_pose_numpy`, mechanics by
:func:`taichi_wr.mechanics.evaluate_contacts_numpy` (Hertz table, as the kernel), then the sums per
wheel. Independent of the Taichi code path except for the shared layouts.
"""

from __future__ import annotations

import numpy as np

from taichi_wr.geometry._common import ContactOptions
from taichi_wr.geometry.reference import contact_at_pose_numpy
from taichi_wr.layout import GRID_PIVOT_Q, GRID_PIVOT_Z, SIDE_SIGNS
from taichi_wr.mechanics import evaluate_contacts_numpy
from taichi_wr.mechanics.hertz import empirical_g_coefficient
from taichi_wr.types import (
    C_ANGLE,
    C_CONFORMAL,
    C_CREEP_FORCE_1,
    C_CREEP_FORCE_2,
    C_CREEP_X,
    C_CREEP_Y,
    C_FORCE_X,
    C_FORCE_Y,
    C_FORCE_Z,
    C_NORMAL_APPROACH,
    C_NORMAL_FORCE,
    C_RADIUS,
    C_RAIL_CURV,
    C_SATURATION,
    C_SEMI_A,
    C_SEMI_B,
    C_SPIN,
    C_SPIN_MOMENT,
    C_WHEEL_CURV,
    C_LATERAL_CURV,
    C_X,
    C_Y,
    C_Z,
    MOT_CURVATURE,
    MOT_FRAME_ROLL_RATE,
    MOT_ROLL_RATE,
    MOT_SPEED,
    MOT_SPIN,
    MOT_VY,
    MOT_VZ,
    MOT_YAW_RATE,
    NORMAL_LAW_G_CONICAL,
    NORMAL_LAW_HERTZ,
    POSE_DZ,
    POSE_ROLL,
    POSE_Y,
    POSE_YAW,
    RAIL_DY,
    RAIL_DZ,
    RAIL_ROLL_RATE,
    RAIL_VY,
    RAIL_VZ,
    S_NCONT,
    Contacts,
)


def wheelset_motion_numpy(pose, motion, zc):
    """(velocity (B, 3), omega (B, 3)) of the wheelset centres, track axes (see the kernel); zc (B,)
    the centres' heights above the track plane [m]."""
    y, roll, yaw = pose[:, POSE_Y], pose[:, POSE_ROLL], pose[:, POSE_YAW]
    speed, kappa = motion[:, MOT_SPEED], motion[:, MOT_CURVATURE]
    w_f = motion[:, MOT_FRAME_ROLL_RATE]
    velocity = np.stack([speed * (1.0 - kappa * y), motion[:, MOT_VY] - w_f * zc, motion[:, MOT_VZ] + w_f * y], axis=-1)
    cr = np.cos(roll)
    axle = np.stack([-cr * np.sin(yaw), cr * np.cos(yaw), np.sin(roll)], axis=-1)
    roll_axis = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=-1)
    omega = motion[:, MOT_SPIN, None] * axle + motion[:, MOT_ROLL_RATE, None] * roll_axis
    omega[:, 2] += speed * kappa + motion[:, MOT_YAW_RATE]
    omega[:, 0] += w_f
    return velocity, omega


def forces_at_pose_numpy(model, pose, motion, rails, params, *, eps_s=0.05, single_point=False, normal_law=NORMAL_LAW_HERTZ):
    """Contacts and forces of B wheelsets; arguments as :func:`taichi_wr.forces.forces_at_pose`
    (arrays already validated: pose (B, 4), motion (B, 8), rails (R, 2, 6)). Returns :class:`Contacts`."""
    nb = pose.shape[0]
    geo_pose = pose.copy()
    geo_pose[:, POSE_DZ] += model.layout.r0_mean
    geo = contact_at_pose_numpy(model, geo_pose, rails, ContactOptions(eps_s=eps_s, single_point=single_point))
    out = Contacts.empty(nb)
    out.contact[:] = geo["contact"]
    out.side[:] = geo["side"]
    velocity, omega = wheelset_motion_numpy(pose, motion, geo_pose[:, POSE_DZ])
    n_sets, n_rail = model.wheel.shape[0], rails.shape[0]
    idx = [(b, k, c) for b in range(nb) for k in range(2) for c in range(int(out.side[b, k, S_NCONT]))]
    if idx:
        bb, kk, cc = (np.array(v) for v in zip(*idx))
        rows = out.contact[bb, kk, cc]
        zc = geo_pose[bb, POSE_DZ]
        arm = np.stack([rows[:, C_X], rows[:, C_Y] - pose[bb, POSE_Y], rows[:, C_Z] - zc], axis=-1)
        rail = rails[bb % n_rail, kk]
        p = bb % n_sets
        sign = np.array(SIDE_SIGNS)[kk]
        pivot_y = sign * model.rail_grid[p, kk, GRID_PIVOT_Q] + rail[:, RAIL_DY]
        pivot_z = model.rail_grid[p, kk, GRID_PIVOT_Z] + rail[:, RAIL_DZ]
        rate = rail[:, RAIL_ROLL_RATE]
        w_f = motion[bb, MOT_FRAME_ROLL_RATE]  # the rails roll with the track frame (see the kernel)
        rail_velocity = np.stack(
            [np.zeros_like(rate), rail[:, RAIL_VY] - rate * (rows[:, C_Z] - pivot_z) - w_f * rows[:, C_Z],
             rail[:, RAIL_VZ] + rate * (rows[:, C_Y] - pivot_y) + w_f * rows[:, C_Y]],
            axis=-1,
        )
        rail_omega = np.stack([rate + w_f, np.zeros_like(rate), np.zeros_like(rate)], axis=-1)
        inputs = {
            "rolling_radius": rows[:, C_RADIUS],
            "contact_angle": rows[:, C_ANGLE],
            "wheel_curvature": (2.0 * rows[:, C_LATERAL_CURV] - rows[:, C_RAIL_CURV]
                                if params.lateral_curvature == "overlap" else rows[:, C_WHEEL_CURV]),
            "rail_curvature": rows[:, C_RAIL_CURV],
            "contact_point": arm,
            "wheel_velocity": velocity[bb],
            "wheel_angular_velocity": omega[bb],
            "reference_speed": motion[bb, MOT_SPEED],
            "rail_velocity": rail_velocity,
            "rail_angular_velocity": rail_omega,
        }
        approach = rows[:, C_NORMAL_APPROACH]
        if normal_law == NORMAL_LAW_HERTZ:
            inputs["normal_approach"] = approach
        else:
            tread = "conical" if normal_law == NORMAL_LAW_G_CONICAL else "worn"
            d = np.maximum(approach, 0.0) / empirical_g_coefficient(rows[:, C_RADIUS], tread)
            inputs["normal_force"] = d * np.sqrt(d)
        mech = evaluate_contacts_numpy(inputs, params)
        cols = {
            C_NORMAL_FORCE: mech["normal_force"],
            C_CREEP_FORCE_1: mech["force_contact"][:, 0],
            C_CREEP_FORCE_2: mech["force_contact"][:, 1],
            C_SPIN_MOMENT: mech["spin_moment"],
            C_CREEP_X: mech["creepage"][:, 0],
            C_CREEP_Y: mech["creepage"][:, 1],
            C_SPIN: mech["creepage"][:, 2],
            C_SEMI_A: mech["a"],
            C_SEMI_B: mech["b"],
            C_SATURATION: mech["saturation"],
            C_CONFORMAL: mech["conformal"].astype(np.float64),
            C_FORCE_X: mech["force_track"][:, 0],
            C_FORCE_Y: mech["force_track"][:, 1],
            C_FORCE_Z: mech["force_track"][:, 2],
        }
        for col, values in cols.items():
            out.contact[bb, kk, cc, col] = values
        moment = np.cross(arm, mech["force_track"]) + mech["moment_track"]
        np.add.at(out.wheel, (bb, kk, slice(0, 3)), mech["force_track"])
        np.add.at(out.wheel, (bb, kk, slice(3, 6)), moment)
    out.wheelset[:] = out.wheel.sum(axis=1)
    return out

"""Taichi kernel of the forces at a pose: geometry -> normal and creep forces -> wheelset resultants.

:func:`wheelset_forces` is the ``@ti.func`` a time-stepping kernel calls once per wheelset and
step: for each wheel it runs the at-pose contact search (multi- or single-point,
``geometry._kernels.wheel_contacts_window``), then for every contact the normal force from its
normal approach (Hertz, or the paper's G-law), the creepages from the wheelset and rail motion, the
Kalker/SHE creep forces (``mechanics._kernels.contact_mechanics_ti``), and sums the contact forces
and their moments about the wheelset centre per wheel, in track axes. Everything is written in
place into the output arrays (types.Contacts layout). It mirrors
:mod:`taichi_wr.forces.reference`; tests compare the two.

No ``from __future__ import annotations``: Taichi reads the annotations as objects.
"""

import taichi as ti

from taichi_wr.geometry._kernels import (
    ContactTables,
    WheelCtx,
    rail_frame,
    side_sign,
    ContactScratch,
    wheel_contacts_window,
)
from taichi_wr.mechanics._kernels import ContactModel as MaterialModel
from taichi_wr.mechanics._kernels import contact_mechanics_ti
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
    C_LATERAL_CURV,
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
    C_X,
    C_Y,
    C_Z,
    MAX_CONTACTS,
    MOT_CURVATURE,
    MOT_FRAME_ROLL_RATE,
    MOT_ROLL_RATE,
    MOT_SPEED,
    MOT_SPIN,
    MOT_VY,
    MOT_VZ,
    MOT_YAW_RATE,
    NORMAL_LAW_HERTZ,
    POSE_DZ,
    POSE_ROLL,
    POSE_Y,
    POSE_YAW,
    RAIL_DY,
    RAIL_DZ,
    RAIL_ROLL,
    RAIL_ROLL_RATE,
    RAIL_VY,
    RAIL_VZ,
    W_FX,
    W_MX,
)
from taichi_wr.layout import GRID_PIVOT_Q, GRID_PIVOT_Z

vec3 = ti.types.vector(3, ti.f64)
vec4 = ti.types.vector(4, ti.f64)
_NDF = ti.types.ndarray(dtype=ti.f64)

#: Options of the force evaluation: eq 19's eps_s, single_point (0/1), the normal law
#: (types.NORMAL_LAW_*), the G-law's G = g_coef R^g_expo [m N^-2/3] (used when normal_law != Hertz),
#: zc_offset = the mean nominal rolling radius [m] (pose dz -> centre height), and the contact
#: window's skin [m] (geometry._kernels.wheel_contacts_window; 0 = every step a full scan), and
#: overlap_curvature (1: Hertz takes the measured B of C_LATERAL_CURV, 0: the point curvatures), and
#: profile_set: the contact model's profile set this row's wheelsets use (-1: p = b % P, the
#: broadcast rule; >= 0: that set, so that the worlds of a fleet carry their own wear states while
#: the model holds each distinct profile set once).
ForceOptions = ti.types.struct(
    eps_s=ti.f64, single_point=ti.i32, normal_law=ti.i32, g_coef=ti.f64, g_expo=ti.f64, zc_offset=ti.f64,
    window_skin=ti.f64, overlap_curvature=ti.i32, profile_set=ti.i32,
)

# The outputs are three plain ndarrays. (Taichi 1.7.4 fails to compile a kernel taking two argpacks
# that share a member name, e.g. both with a ``wheel`` member: "'NoneType' object has no attribute
# 'shape'". Argpacks with distinct member names work; see taichi_wr/sim/_step.py.)


@ti.func
def wheelset_motion(pose: ti.template(), motion: ti.template(), zc: ti.f64):
    """Absolute velocity of the wheelset centre and its angular velocity, track axes (creep.wheelset_rigid_kinematics).

    v = (V (1 - kappa y), y' - w_f zc, z' + w_f y); omega = Omega l + roll' (cos psi, sin psi, 0)
    + (V kappa + psi') e_z + w_f e_x, with the axle direction l of eq 3 and w_f the roll rate of the
    track frame (cant ramp) about the track centre line; zc the centre's height above the track
    plane. The rail material is at rest, so the frame's roll cancels at a contact on the rail plane.
    """
    y = pose[POSE_Y]
    roll = pose[POSE_ROLL]
    yaw = pose[POSE_YAW]
    speed = motion[MOT_SPEED]
    kappa = motion[MOT_CURVATURE]
    w_f = motion[MOT_FRAME_ROLL_RATE]
    velocity = vec3(speed * (1.0 - kappa * y), motion[MOT_VY] - w_f * zc, motion[MOT_VZ] + w_f * y)
    cr = ti.cos(roll)
    axle = vec3(-cr * ti.sin(yaw), cr * ti.cos(yaw), ti.sin(roll))
    roll_axis = vec3(ti.cos(yaw), ti.sin(yaw), 0.0)
    omega = motion[MOT_SPIN] * axle + motion[MOT_ROLL_RATE] * roll_axis
    omega[2] += speed * kappa + motion[MOT_YAW_RATE]
    omega[0] += w_f
    return velocity, omega


@ti.func
def normal_input(opts: ti.template(), approach: ti.f64, radius: ti.f64):
    """(normal value, is_force) for contact_mechanics_ti: the normal approach (Hertz, eq 23-24) or
    the G-law force N = (delta / G)^1.5 with G = g_coef R^g_expo (eq 16-17, R the rolling radius)."""
    value = approach
    is_force = 0
    if opts.normal_law != NORMAL_LAW_HERTZ:
        g = opts.g_coef * ti.pow(radius, opts.g_expo)
        d = ti.max(approach, 0.0) / g
        value = d * ti.sqrt(d)
        is_force = 1
    return value, is_force


@ti.func
def wheelset_forces(
    # Model
    cm: ti.template(),
    mat: ti.template(),
    opts: ti.template(),
    # Data in
    b: ti.i32,
    pose: ti.template(),
    motion: ti.template(),
    rails: ti.template(),
    r: ti.i32,
    # Data out
    contact_out: ti.template(),
    side_out: ti.template(),
    wheel_out: ti.template(),
    window: ti.template(),
):
    """Contacts, contact forces and per-wheel resultants of wheelset b (see the module docstring).

    pose: vec4 (y, dz, roll, yaw); motion: the 8 values of types.MOT_*; rails: (R, 2, 6) rail
    states (types.RAIL_*), row r. window: an object with ``win`` (B, 2, WIN_NCOL) and ``gaps``
    (B, 2, n) arrays (geometry._kernels.ContactScratch, or the time loop's SimWork): the gap buffer
    and the contact window, used when opts.window_skin > 0 (the same results, fewer points).
    Returns the total force and moment on the wheelset (vec3, vec3).
    """
    p = b % cm.wheel.shape[0]
    if opts.profile_set >= 0:
        p = opts.profile_set
    zc = pose[POSE_DZ] + opts.zc_offset
    velocity, omega = wheelset_motion(pose, motion, zc)
    total_f = vec3(0.0)
    total_m = vec3(0.0)
    for k in range(2):
        rf = rail_frame(cm, p, k, rails[r, k, RAIL_DY], rails[r, k, RAIL_DZ], rails[r, k, RAIL_ROLL])
        w = WheelCtx(b=b, p=p, k=k, y=pose[POSE_Y], zc0=zc, zc=zc, roll=pose[POSE_ROLL], yaw=pose[POSE_YAW])
        dmin, count = wheel_contacts_window(cm, opts, contact_out, side_out, w, rf, window.win, window.gaps,
                                            opts.window_skin)
        # Rail material motion: translation plus the roll rate about the rail's pivot.
        roll_rate = rails[r, k, RAIL_ROLL_RATE]
        pivot_y = side_sign(k) * cm.grid[p, k, GRID_PIVOT_Q] + rf.dy
        pivot_z = cm.grid[p, k, GRID_PIVOT_Z] + rf.dz
        # The rails roll with the track frame (w_f): a cant ramp's longitudinal rail gradient is not
        # in the rail geometry, so its rise under the wheel is the frame's roll (docs/forces.md).
        w_f = motion[MOT_FRAME_ROLL_RATE]
        rail_omega = vec3(roll_rate + w_f, 0.0, 0.0)
        wheel_f = vec3(0.0)
        wheel_m = vec3(0.0)
        for c in range(MAX_CONTACTS):
            if c < count:
                radius = contact_out[b, k, c, C_RADIUS]
                rail_curv = contact_out[b, k, c, C_RAIL_CURV]
                wheel_curv = contact_out[b, k, c, C_WHEEL_CURV]
                if opts.overlap_curvature != 0:
                    # The wheel curvature that gives the measured B with the rail's: (k_w + k_r) / 2 = B.
                    wheel_curv = 2.0 * contact_out[b, k, c, C_LATERAL_CURV] - rail_curv
                profile = vec4(radius, contact_out[b, k, c, C_ANGLE], wheel_curv, rail_curv)
                yc = contact_out[b, k, c, C_Y]
                zcp = contact_out[b, k, c, C_Z]
                arm = vec3(contact_out[b, k, c, C_X], yc - pose[POSE_Y], zcp - zc)
                rail_velocity = vec3(0.0, rails[r, k, RAIL_VY] - roll_rate * (zcp - pivot_z) - w_f * zcp,
                                     rails[r, k, RAIL_VZ] + roll_rate * (yc - pivot_y) + w_f * yc)
                value, is_force = normal_input(opts, contact_out[b, k, c, C_NORMAL_APPROACH], radius)
                res = contact_mechanics_ti(mat, cm.hertz, cm.kalker, profile, value, is_force, arm, velocity, omega,
                                           rail_velocity, rail_omega, motion[MOT_SPEED])
                contact_out[b, k, c, C_NORMAL_FORCE] = res.normal_force
                contact_out[b, k, c, C_CREEP_FORCE_1] = res.force_contact[0]
                contact_out[b, k, c, C_CREEP_FORCE_2] = res.force_contact[1]
                contact_out[b, k, c, C_SPIN_MOMENT] = res.spin_moment
                contact_out[b, k, c, C_CREEP_X] = res.creepage[0]
                contact_out[b, k, c, C_CREEP_Y] = res.creepage[1]
                contact_out[b, k, c, C_SPIN] = res.creepage[2]
                contact_out[b, k, c, C_SEMI_A] = res.a
                contact_out[b, k, c, C_SEMI_B] = res.b
                contact_out[b, k, c, C_SATURATION] = res.saturation
                contact_out[b, k, c, C_CONFORMAL] = ti.cast(res.conformal, ti.f64)
                contact_out[b, k, c, C_FORCE_X] = res.force_track[0]
                contact_out[b, k, c, C_FORCE_Y] = res.force_track[1]
                contact_out[b, k, c, C_FORCE_Z] = res.force_track[2]
                wheel_f += res.force_track
                wheel_m += arm.cross(res.force_track) + res.moment_track
        for j in ti.static(range(3)):
            wheel_out[b, k, W_FX + j] = wheel_f[j]
            wheel_out[b, k, W_MX + j] = wheel_m[j]
        total_f += wheel_f
        total_m += wheel_m
    return total_f, total_m


#: Layout of the packed parameter vector of :func:`kernel_forces_at_pose` (one f64 ndarray instead
#: of two struct arguments: setting struct arguments from Python costs about 0.1-0.2 ms a launch).
(
    PAR_E_STAR,
    PAR_SHEAR_MODULUS,
    PAR_POISSON,
    PAR_FRICTION,
    PAR_KALKER_FACTOR,
    PAR_MIN_VREF,
    PAR_EFFECTIVE_RADIUS,
    PAR_HERTZ_S_MIN,
    PAR_HERTZ_STEP,
    PAR_EPS_S,
    PAR_SINGLE_POINT,
    PAR_NORMAL_LAW,
    PAR_G_COEF,
    PAR_G_EXPO,
    PAR_ZC_OFFSET,
    PAR_WINDOW_SKIN,
    PAR_LATERAL_CURV,
    PAR_PROFILE_SET,
) = range(18)
PAR_NCOL = 18


@ti.func
def unpack_parameters(par: ti.template(), row: ti.i32):
    """(MaterialModel, ForceOptions) from row ``row`` of the packed parameters (R, PAR_NCOL) (PAR_* layout)."""
    mat = MaterialModel(
        e_star=par[row, PAR_E_STAR],
        shear_modulus=par[row, PAR_SHEAR_MODULUS],
        poisson_ratio=par[row, PAR_POISSON],
        friction_coefficient=par[row, PAR_FRICTION],
        kalker_factor=par[row, PAR_KALKER_FACTOR],
        min_reference_speed=par[row, PAR_MIN_VREF],
        effective_radius=ti.cast(par[row, PAR_EFFECTIVE_RADIUS], ti.i32),
        hertz_s_min=par[row, PAR_HERTZ_S_MIN],
        hertz_step=par[row, PAR_HERTZ_STEP],
    )
    opts = ForceOptions(
        eps_s=par[row, PAR_EPS_S],
        single_point=ti.cast(par[row, PAR_SINGLE_POINT], ti.i32),
        normal_law=ti.cast(par[row, PAR_NORMAL_LAW], ti.i32),
        g_coef=par[row, PAR_G_COEF],
        g_expo=par[row, PAR_G_EXPO],
        zc_offset=par[row, PAR_ZC_OFFSET],
        window_skin=par[row, PAR_WINDOW_SKIN],
        overlap_curvature=ti.cast(par[row, PAR_LATERAL_CURV], ti.i32),
        profile_set=ti.cast(par[row, PAR_PROFILE_SET], ti.i32),
    )
    return mat, opts


@ti.kernel
def kernel_forces_at_pose(
    # Model
    cm: ContactTables,
    par: _NDF,  # (R, PAR_NCOL) material and options, PAR_* layout; row b % R
    # Data in
    pose_in: _NDF,  # (B, 4) types.POSE_*
    motion_in: _NDF,  # (B, 8) types.MOT_*
    rails_in: _NDF,  # (R, 2, 6) types.RAIL_*, row b % R
    # Data out
    contact_out: _NDF,  # (B, 2, C, C_NCOL_FORCES) types.C_*
    side_out: _NDF,  # (B, 2, S_NCOL)
    wheel_out: _NDF,  # (B, 2, W_NCOL)
    wheelset_out: _NDF,  # (B, 6) force [N], moment [N m] on each wheelset, track axes
    scratch: ContactScratch,  # contact-window state and gap buffer (geometry._kernels)
    serial: ti.template(),
):
    """Forces of B wheelsets. serial: compile the loop over wheelsets serial (small B: it saves the
    ~0.1 ms of waking the thread pool per launch) or parallel, one wheelset per task (block_dim=1,
    so that a few hundred wheelsets spread over the cores; _runtime.init)."""
    n_rail = rails_in.shape[0]
    ti.loop_config(serialize=serial, block_dim=1)
    for b in range(pose_in.shape[0]):
        mat, opts = unpack_parameters(par, b % par.shape[0])
        pose = vec4(pose_in[b, 0], pose_in[b, 1], pose_in[b, 2], pose_in[b, 3])
        motion = ti.Vector([motion_in[b, j] for j in ti.static(range(8))], dt=ti.f64)
        force, moment = wheelset_forces(cm, mat, opts, b, pose, motion, rails_in, b % n_rail, contact_out, side_out, wheel_out, scratch)
        for j in ti.static(range(3)):
            wheelset_out[b, j] = force[j]
            wheelset_out[b, 3 + j] = moment[j]

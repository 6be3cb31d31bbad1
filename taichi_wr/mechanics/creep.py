"""Creepages by the general vector method, Shen-Hedrick-Elkins saturation and force projections (NumPy).

Conventions (project-wide, docs/mechanics.md): track frame x forward, y left, z up. Contact frame of
a contact with contact angle delta (right-hand rotation about +x from +z to the rail's outward normal):

    t1 = s (1, 0, 0)                  rolling direction, s = sign(V_ref) (+1 forward, -1 backwards)
    t2 = n x t1 = s (0, cos d, sin d) lateral, in the tangent plane
    n  = (0, -sin d, cos d)           the rail's outward normal, pointing up into the wheel

t1 is the track's x axis (times the rolling direction), not the yawed wheel's: the wheelset yaw enters
the creepage (xi_y ~ -psi), as in Kalker's theory, and the contact plane is the rail's. The frame turns
with the rolling direction, so a wheelset turned by 180 deg about z and running backwards gets the
rotated forces (the lateral-spin coupling f23 keeps its meaning); for s = +1 it is the forward frame
bit for bit. Creepage = (wheel material velocity - rail material velocity at the contact point) / |V_ref|
on (t1, t2); spin phi = (omega_wheel - omega_rail).n / |V_ref| (1/m). The creep force ON THE WHEEL
opposes the creepage.

All velocities and angular velocities are absolute (inertial) but resolved on the track-frame axes
at the wheelset; :func:`wheelset_rigid_kinematics` builds them from the usual wheelset coordinates
measured relative to the (moving, in curves rotating) track frame. Shapes: leading batch axis (n,);
3-vectors are (n, 3).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from taichi_wr.errors import ConfigError
from taichi_wr.mechanics.hertz import (
    _solution_from_shape,
    build_hertz_table,
    check_material,
    composite_modulus,
    hertz_shape_AB,
    hertz_shape_from_table,
    relative_curvatures,
    shear_modulus,
)
from taichi_wr.mechanics.kalker import kalker_coefficients, linear_creep_forces


def rolling_direction(reference_speed):
    """s = -1 where the signed reference speed V_ref < 0 (running backwards), else +1 (also at 0)."""
    return np.where(np.asarray(reference_speed, dtype=np.float64) < 0.0, -1.0, 1.0)


def contact_frame(contact_angle, direction=1.0):
    """Unit vectors (t1, t2, n), each (n, 3), of contacts with contact angles delta (n,) rad.

    direction: the rolling direction s, +1 (default, forward) or -1 (backwards), scalar or (n,); only
    its sign counts. t1 = s e_x, t2 = n x t1 = s (0, cos d, sin d), n = (0, -sin d, cos d); t1 x t2 = n.
    """
    d = np.atleast_1d(np.asarray(contact_angle, dtype=np.float64))
    c, s = np.cos(d), np.sin(d)
    sgn = np.broadcast_to(rolling_direction(np.asarray(direction, dtype=np.float64)), d.shape)
    zero = np.zeros_like(d)
    t1 = np.stack([sgn, zero, zero], axis=-1)
    t2 = np.stack([zero, sgn * c, sgn * s], axis=-1)
    n = np.stack([zero, -s, c], axis=-1)
    return t1, t2, n


def wheelset_axes(yaw, roll):
    """Rotation matrices (n, 3, 3) from wheelset axes to track axes: R = Rz(yaw) Rx(roll).

    The axle direction R e_y = (-cos(roll) sin(yaw), cos(roll) cos(yaw), sin(roll)) matches the
    tracing-line direction cosines of method.md section 3 (eq 3).
    """
    psi = np.atleast_1d(np.asarray(yaw, dtype=np.float64))
    phi = np.broadcast_to(np.asarray(roll, dtype=np.float64), psi.shape)
    cp, sp, cr, sr = np.cos(psi), np.sin(psi), np.cos(phi), np.sin(phi)
    zero, one = np.zeros_like(psi), np.ones_like(psi)
    rz = np.stack(
        [np.stack([cp, -sp, zero], -1), np.stack([sp, cp, zero], -1), np.stack([zero, zero, one], -1)], -2
    )
    rx = np.stack(
        [np.stack([one, zero, zero], -1), np.stack([zero, cr, -sr], -1), np.stack([zero, sr, cr], -1)], -2
    )
    return rz @ rx


def wheelset_rigid_kinematics(
    forward_speed,
    lateral_velocity,
    vertical_velocity,
    yaw,
    yaw_rate,
    roll,
    roll_rate,
    spin_rate,
    lateral_position=0.0,
    track_curvature=0.0,
):
    """Absolute centre velocity and angular velocity (each (n, 3), track axes) of a rigid wheelset.

    forward_speed V (m/s) is the speed of the track frame along the centre line; lateral/vertical
    velocity, yaw psi, yaw rate, roll, roll rate are measured relative to the track frame (in a curve
    it rotates at V*kappa about z; kappa = +1/R for a left curve). spin_rate Omega (rad/s) is the
    rotation about the axle, > 0 rolling forward (about +y). The track frame's cant tilt of its
    rotation axis is neglected (an error ~ sin(cant) V kappa on the spin, ~1e-4 of Omega).

    v = (V (1 - kappa y), y', z') (a point at lateral offset y of a frame that turns at V kappa),
    omega = (V kappa + psi') e_z + roll' Rz(psi) e_x + Omega R e_y.
    """
    V = np.atleast_1d(np.asarray(forward_speed, dtype=np.float64))
    shape = V.shape

    def b(x):
        return np.broadcast_to(np.asarray(x, dtype=np.float64), shape)

    kappa = b(track_curvature)
    y_dot, z_dot, psi, psi_dot = b(lateral_velocity), b(vertical_velocity), b(yaw), b(yaw_rate)
    phi, phi_dot, omega_spin = b(roll), b(roll_rate), b(spin_rate)
    y = b(lateral_position)
    velocity = np.stack([V * (1.0 - kappa * y), y_dot, z_dot], axis=-1)
    axle = np.stack([-np.cos(phi) * np.sin(psi), np.cos(phi) * np.cos(psi), np.sin(phi)], axis=-1)
    roll_axis = np.stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)], axis=-1)
    omega = omega_spin[:, None] * axle + phi_dot[:, None] * roll_axis
    omega[:, 2] += V * kappa + psi_dot
    return velocity, omega


def creepages(
    contact_point,
    contact_angle,
    wheel_velocity,
    wheel_angular_velocity,
    reference_speed,
    rail_velocity=None,
    rail_angular_velocity=None,
):
    """Creepages (n, 3) [xi_x, xi_y (-), phi (1/m)] by the general vector method.

    contact_point: (n, 3) m, contact point relative to the wheelset centre, track axes.
    contact_angle: (n,) rad. wheel_velocity: (n, 3) absolute velocity of the wheelset centre, m/s.
    wheel_angular_velocity: (n, 3) absolute, rad/s. reference_speed: (n,) signed V_ref != 0, m/s:
    its sign is the rolling direction s of the contact frame (:func:`contact_frame`), its magnitude
    divides. rail_velocity / rail_angular_velocity: (n, 3) absolute velocity and angular velocity of
    the rail material at the contact point (rail vibration); default 0 (rigid track).

    v_rel = v_c + omega x r - v_rail;  xi_x = v_rel.t1/|V_ref|, xi_y = v_rel.t2/|V_ref|,
    phi = (omega - omega_rail).n / |V_ref|, with t1 = s e_x, t2 = s (0, cos d, sin d).
    """
    r = np.asarray(contact_point, dtype=np.float64)
    w = np.asarray(wheel_angular_velocity, dtype=np.float64)
    v = np.asarray(wheel_velocity, dtype=np.float64) + np.cross(w, r)
    if rail_velocity is not None:
        v = v - np.asarray(rail_velocity, dtype=np.float64)
    if rail_angular_velocity is not None:
        w = w - np.asarray(rail_angular_velocity, dtype=np.float64)
    speed = np.asarray(reference_speed, dtype=np.float64)
    t1, t2, n = contact_frame(contact_angle, rolling_direction(speed))
    vref = np.abs(speed)
    return np.stack([np.sum(v * t1, -1) / vref, np.sum(v * t2, -1) / vref, np.sum(w * n, -1) / vref], axis=-1)


def creepages_linearised(
    side,
    forward_speed,
    rolling_radius,
    nominal_radius,
    half_distance,
    contact_angle,
    lateral_velocity=0.0,
    yaw=0.0,
    yaw_rate=0.0,
    roll_rate=0.0,
    track_curvature=0.0,
):
    """Textbook closed forms (physics_reference.md 2.4) for a wheel on side +1 (left) or -1 (right).

    xi_x = 1 - r/r0 - side b0 (kappa + psi'/V);
    xi_y = [(y' + r phi')/V - (r/r0) psi] cos(delta) (the textbook -psi at r = r0; the lateral
    velocity projected on t2; the vertical relative velocity, whose sin(delta) share the vector
    method adds, is neglected here);
    phi  = (psi'/V + kappa) cos(delta) - sin(delta)/r0, with the signed contact angle of the project
    (delta > 0 at a left flange, < 0 at a right flange), so one formula serves both wheels.
    Returns (n, 3). Valid to first order in yaw and roll; used as a test of :func:`creepages`.
    """
    s = np.asarray(side, dtype=np.float64)
    V = np.asarray(forward_speed, dtype=np.float64)
    r = np.asarray(rolling_radius, dtype=np.float64)
    d = np.asarray(contact_angle, dtype=np.float64)
    turn = np.asarray(track_curvature) + np.asarray(yaw_rate) / V
    xi_x = 1.0 - r / nominal_radius - s * half_distance * turn
    xi_y = (
        (np.asarray(lateral_velocity) + r * np.asarray(roll_rate)) / V - np.asarray(yaw) * r / nominal_radius
    ) * np.cos(d)
    phi = turn * np.cos(d) - np.sin(d) / nominal_radius
    return np.stack(np.broadcast_arrays(xi_x, xi_y, phi), axis=-1)


def pure_rolling_radius_difference(nominal_radius, half_distance, curve_radius):
    """Delta r = r_outer - r_inner = 2 b0 r0 / R needed for pure rolling in a curve (m)."""
    return 2.0 * half_distance * nominal_radius / curve_radius


def she_saturation(u):
    """Shen-Hedrick-Elkins: F_R/(mu N) = u - u^2/3 + u^3/27 for u <= 3, else 1; u = F_lin/(mu N) >= 0."""
    u = np.asarray(u, dtype=np.float64)
    uc = np.minimum(u, 3.0)
    return np.where(u < 3.0, uc - uc * uc / 3.0 + uc**3 / 27.0, 1.0)


def saturate_forces(linear_forces, normal_force, friction_coefficient):
    """Scale linear creep forces (n, 3) [F_x, F_y, M_z] by SHE; returns (forces (n, 3), epsilon (n,)).

    F' = |(F_x, F_y)|, u = F'/(mu N), epsilon = F_R/F' (1 where F' = 0); F_x, F_y and M_z are all
    scaled by epsilon, so the direction is kept and |F| <= mu N. N <= 0 gives zero forces.
    """
    f = np.asarray(linear_forces, dtype=np.float64)
    limit = np.maximum(
        np.asarray(friction_coefficient, dtype=np.float64) * np.asarray(normal_force, dtype=np.float64), 0.0
    )
    resultant = np.hypot(f[:, 0], f[:, 1])
    positive = resultant > 0.0
    safe_res = np.where(positive, resultant, 1.0)
    safe_lim = np.where(limit > 0.0, limit, 1.0)
    eps = np.where(positive, limit * she_saturation(resultant / safe_lim) / safe_res, 1.0)
    eps = np.where(limit > 0.0, eps, 0.0)
    return f * eps[:, None], eps


def contact_to_track(contact_forces, spin_moment, contact_angle, direction=1.0):
    """Force (n, 3) and moment (n, 3) on the wheel in track axes from contact-frame [F_x, F_y, N] (n, 3)
    and the spin moment M_z (n,) about n (the moment acts about the contact point); direction: the
    rolling direction s of the frame (:func:`contact_frame`)."""
    t1, t2, n = contact_frame(contact_angle, direction)
    fc = np.asarray(contact_forces, dtype=np.float64)
    force = fc[:, 0:1] * t1 + fc[:, 1:2] * t2 + fc[:, 2:3] * n
    return force, np.asarray(spin_moment, dtype=np.float64)[:, None] * n


def moment_about_centre(contact_point, force, moment):
    """Moment (n, 3) about the wheelset centre: r x F + M (all track axes)."""
    return np.cross(np.asarray(contact_point), np.asarray(force)) + np.asarray(moment)


def track_to_wheelset(vectors, yaw, roll):
    """Resolve track-axis vectors (n, 3) on the wheelset axes: R^T v with R = Rz(yaw) Rx(roll)."""
    rot = wheelset_axes(yaw, roll)
    return np.einsum("nji,nj->ni", rot, np.asarray(vectors, dtype=np.float64))


def normal_approach_from_vertical_overlap(vertical_overlap, contact_angle):
    """Normal approach (m) of a contact from the geometry's vertical overlap (m): overlap * cos(delta).

    The geometry measures how far the undeformed wheel dips below the rail **vertically** (the
    minimum of the vertical distance function, the at-pose output of :mod:`taichi_wr.geometry`); Hertz
    (:data:`NORMAL_INPUTS`, ``normal_approach``) needs the approach **along the contact normal** n.
    Near the contact both surfaces are locally parallel to the tangent plane, tilted by the contact
    angle delta, and two parallel planes a vertical distance h apart are h cos(delta) apart along their
    normal. This is exact for a plane on a curved surface (a conical flange on the rail head) and
    **first order in the overlap** otherwise: with both profiles curved the point of least vertical
    distance is not the point of least normal distance, and the relative error is of the order of
    h (k_wheel + k_rail) (measured with two circles: 0.67 % at h = 0.1 mm, 13 mm rail and 20 mm wheel
    radius, delta = 65 deg; 1.6e-7 on a tread: 300 mm crown, 500 mm wheel, 3 deg), far below the
    modelling error of Hertz itself.

    vertical_overlap: m, any shape (<= 0: no contact, kept as it is, times cos(delta));
    contact_angle: rad, broadcastable, |delta| < pi/2. Returns a float64 array of the broadcast shape.
    Raises :class:`ConfigError` naming the key for non-finite values or |delta| >= pi/2.
    """
    h = np.asarray(vertical_overlap, dtype=np.float64)
    d = np.asarray(contact_angle, dtype=np.float64)
    if not np.all(np.isfinite(h)):
        raise ConfigError("vertical_overlap: expected finite values in m")
    if not np.all(np.isfinite(d)) or np.any(np.abs(d) >= 0.5 * np.pi):
        raise ConfigError("contact_angle: expected finite angles with |delta| < pi/2 rad")
    try:
        h, d = np.broadcast_arrays(h, d)
    except ValueError:
        raise ConfigError(
            f"vertical_overlap, contact_angle: shapes {h.shape} and {d.shape} do not broadcast"
        ) from None
    return h * np.cos(d)


# --------------------------------------------------------------------------------------------------
# Full per-contact evaluation (NumPy reference of the Taichi kernel)

#: Keys of the per-contact input mapping: name -> (trailing shape, default or None if required).
INPUT_SPEC: dict[str, tuple[tuple[int, ...], float | None]] = {
    "rolling_radius": ((), None),  # m, wheel radius at the contact
    "contact_angle": ((), None),  # rad, delta (track frame convention)
    "wheel_curvature": ((), None),  # 1/m, wheel profile curvature (+ convex, - concave)
    "rail_curvature": ((), None),  # 1/m, rail profile curvature (+ convex crown)
    "contact_point": ((3,), None),  # m, contact point relative to the wheelset centre, track axes
    "wheel_velocity": ((3,), None),  # m/s, absolute velocity of the wheelset centre, track axes
    "wheel_angular_velocity": ((3,), None),  # rad/s, absolute angular velocity of the wheelset
    # m/s, signed V_ref: its sign is the rolling direction (t1 = sign(V_ref) e_x; < 0 running backwards),
    # its magnitude is floored at ContactParameters.min_reference_speed
    "reference_speed": ((), None),
    "rail_velocity": ((3,), 0.0),  # m/s, rail material velocity at the contact (flexible track)
    "rail_angular_velocity": ((3,), 0.0),  # rad/s, rail angular velocity (torsion)
    "wheelset_yaw": ((), 0.0),  # rad, for the projection onto the wheelset axes
    "wheelset_roll": ((), 0.0),  # rad, idem
}
#: Exactly one of these gives the normal problem: the normal approach delta (m, along the contact
#: normal n; <= 0: no contact) or the normal force N. The geometry's vertical overlap is not the
#: normal approach: see :func:`normal_approach_from_vertical_overlap`.
NORMAL_INPUTS = ("normal_approach", "normal_force")


#: How the relative lateral curvature of a contact at a pose is taken (ContactParameters.lateral_curvature).
LATERAL_CURVATURES = ("overlap", "point")


@dataclass(frozen=True)
class ContactParameters:
    """Material and friction parameters shared by all contacts of one evaluation (runtime values).

    young_modulus E (Pa) and poisson_ratio nu of both bodies (identical steels: E* = E/(2(1-nu^2)),
    G = E/(2(1+nu))); friction_coefficient mu; kalker_factor multiplies C11..C33 (default 1);
    effective_rolling_radius: A from r/cos(delta) (True, default) or r (False, the seed/Zhai form);
    min_reference_speed (m/s): floor of |V_ref| so that creepages stay finite at standstill.
    lateral_curvature: the relative lateral curvature B that Hertz takes at a pose (forces at a pose
    and the time loop; the per-contact mechanics take the curvatures they are given): "overlap"
    (default: measured from the width of the contact's overlap region, so that B follows the
    profiles over the width the contact covers; docs/mechanics.md) or "point" ((k_w + k_r) / 2
    at the contact point).
    """

    young_modulus: float = 2.1e11
    poisson_ratio: float = 0.3
    friction_coefficient: float = 0.3
    kalker_factor: float = 1.0
    effective_rolling_radius: bool = True
    min_reference_speed: float = 0.1
    lateral_curvature: str = "overlap"

    def __post_init__(self):
        check_material(self.young_modulus, self.poisson_ratio)
        if self.lateral_curvature not in LATERAL_CURVATURES:
            raise ConfigError(
                f"lateral_curvature: expected one of {', '.join(LATERAL_CURVATURES)}, got {self.lateral_curvature!r}"
            )
        if not (np.isfinite(self.friction_coefficient) and self.friction_coefficient >= 0.0):
            raise ConfigError(
                f"friction_coefficient: expected a number >= 0, got {self.friction_coefficient!r}"
            )
        if not (np.isfinite(self.kalker_factor) and self.kalker_factor > 0.0):
            raise ConfigError(
                f"kalker_factor: expected a positive number (1 = Kalker), got {self.kalker_factor!r}"
            )
        if not (np.isfinite(self.min_reference_speed) and self.min_reference_speed > 0.0):
            raise ConfigError(
                f"min_reference_speed: expected a positive speed in m/s, got {self.min_reference_speed!r}"
            )

    @property
    def composite_modulus(self) -> float:
        return float(composite_modulus(self.young_modulus, self.poisson_ratio))

    @property
    def shear_modulus(self) -> float:
        return float(shear_modulus(self.young_modulus, self.poisson_ratio))


def prepare_inputs(inputs: Mapping[str, object]) -> tuple[dict[str, np.ndarray], bool]:
    """Validate and complete the per-contact inputs: (dict of float64 arrays, normal_is_force).

    Raises :class:`ConfigError` naming the key for a missing key, a wrong shape or a non-finite value.
    """
    given = [k for k in NORMAL_INPUTS if k in inputs]
    if len(given) != 1:
        raise ConfigError(
            f"inputs: expected exactly one of {' or '.join(NORMAL_INPUTS)}, got {given or 'none'}"
        )
    unknown = set(inputs) - set(INPUT_SPEC) - set(NORMAL_INPUTS)
    if unknown:
        raise ConfigError(f"inputs: unknown keys {sorted(unknown)}")
    normal = np.atleast_1d(np.asarray(inputs[given[0]], dtype=np.float64))
    if normal.ndim != 1:
        raise ConfigError(f"{given[0]}: expected shape (n,), got {normal.shape}")
    n = normal.shape[0]
    out = {"normal_value": normal}
    for key, (trail, default) in INPUT_SPEC.items():
        if key not in inputs:
            if default is None:
                raise ConfigError(f"inputs: missing required key {key!r}")
            out[key] = np.full((n,) + trail, default, dtype=np.float64)
            continue
        arr = np.asarray(inputs[key], dtype=np.float64)
        try:
            arr = np.broadcast_to(arr, (n,) + trail)
        except ValueError:
            raise ConfigError(f"{key}: expected shape {(n,) + trail}, got {arr.shape}") from None
        out[key] = np.ascontiguousarray(arr)
    for key, arr in out.items():
        if not np.all(np.isfinite(arr)):
            raise ConfigError(f"{key}: expected finite values")
    if np.any(out["rolling_radius"] <= 0.0):
        raise ConfigError("rolling_radius: expected positive radii in m")
    return out, given[0] == "normal_force"


#: Output keys with their trailing shapes (both implementations return exactly these).
OUTPUT_KEYS = {
    "A": (),
    "B": (),
    "conformal": (),
    "a": (),
    "b": (),
    "a_over_b": (),
    "normal_approach": (),
    "normal_force": (),
    "max_pressure": (),
    "hertz_stiffness": (),
    "spin_moment": (),
    "saturation": (),
    "kalker": (4,),
    "creepage": (3,),
    "force_contact": (3,),
    "force_track": (3,),
    "moment_track": (3,),
    "moment_centre_track": (3,),
    "force_wheelset": (3,),
    "moment_centre_wheelset": (3,),
}


def evaluate_contacts_numpy(
    inputs: Mapping[str, object], params: ContactParameters | None = None, *, hertz: str = "table"
) -> dict[str, np.ndarray]:
    """Full normal + tangential evaluation of n independent contacts (NumPy reference).

    inputs: mapping of (n,)/(n, 3) arrays, keys :data:`INPUT_SPEC` plus one of :data:`NORMAL_INPUTS`.
    hertz: ``"table"`` (the same interpolated table as the Taichi kernel; default) or ``"exact"``
    (elliptic integrals solved per contact).
    Returns a dict (keys :data:`OUTPUT_KEYS`): clamped curvatures ``A``, ``B`` (1/m), ``conformal``
    (bool), Hertz ``a``, ``b`` (m), ``a_over_b``, ``normal_approach`` (m), ``normal_force`` (N),
    ``max_pressure`` (Pa), ``hertz_stiffness`` C_H (N/m^1.5); ``kalker`` (n, 4) C11, C22, C23, C33
    (times kalker_factor); ``creepage`` (n, 3) xi_x, xi_y, phi (1/m); ``force_contact`` (n, 3) F_x, F_y,
    N on (t1, t2, n) (saturated, on the wheel); ``spin_moment`` M_z (N m); ``saturation`` SHE epsilon;
    ``force_track`` and ``moment_track`` (M_z n, about the contact point) in track axes;
    ``moment_centre_track`` about the wheelset centre; ``force_wheelset``, ``moment_centre_wheelset``
    on the wheelset axes Rz(yaw) Rx(roll).
    """
    params = params if params is not None else ContactParameters()
    if hertz not in ("table", "exact"):
        raise ConfigError(f"hertz: expected 'table' or 'exact', got {hertz!r}")
    x, normal_is_force = prepare_inputs(inputs)
    A, B, conformal = relative_curvatures(
        x["rolling_radius"],
        x["contact_angle"],
        x["wheel_curvature"],
        x["rail_curvature"],
        effective_radius=params.effective_rolling_radius,
    )
    if hertz == "table":
        a_q, b_q, r_delta = hertz_shape_from_table(A, B, default_hertz_table())
    else:
        a_q, b_q, r_delta = hertz_shape_AB(A, B)
    normal_key = "normal_force" if normal_is_force else "normal_approach"
    normal = {normal_key: x["normal_value"]}
    hz = _solution_from_shape(A, B, params.composite_modulus, a_q, b_q, r_delta, **normal)
    coeffs = kalker_coefficients(hz["a_over_b"], params.poisson_ratio, params.kalker_factor)
    direction = rolling_direction(x["reference_speed"])
    vref = np.maximum(np.abs(x["reference_speed"]), params.min_reference_speed)
    xi = creepages(
        x["contact_point"],
        x["contact_angle"],
        x["wheel_velocity"],
        x["wheel_angular_velocity"],
        direction * vref,
        x["rail_velocity"],
        x["rail_angular_velocity"],
    )
    linear = linear_creep_forces(xi, hz["a"], hz["b"], coeffs, params.shear_modulus)
    sat, eps = saturate_forces(linear, hz["normal_force"], params.friction_coefficient)
    fc = np.stack([sat[:, 0], sat[:, 1], hz["normal_force"]], axis=-1)
    force, moment = contact_to_track(fc, sat[:, 2], x["contact_angle"], direction)
    moment_c = moment_about_centre(x["contact_point"], force, moment)
    return {
        "A": A,
        "B": B,
        "conformal": conformal,
        "a": hz["a"],
        "b": hz["b"],
        "a_over_b": hz["a_over_b"],
        "normal_approach": hz["normal_approach"],
        "normal_force": hz["normal_force"],
        "max_pressure": hz["max_pressure"],
        "hertz_stiffness": hz["hertz_stiffness"],
        "spin_moment": sat[:, 2],
        "saturation": eps,
        "kalker": coeffs,
        "creepage": xi,
        "force_contact": fc,
        "force_track": force,
        "moment_track": moment,
        "moment_centre_track": moment_c,
        "force_wheelset": track_to_wheelset(force, x["wheelset_yaw"], x["wheelset_roll"]),
        "moment_centre_wheelset": track_to_wheelset(moment_c, x["wheelset_yaw"], x["wheelset_roll"]),
    }


_TABLE_CACHE: dict[str, object] = {}


def default_hertz_table() -> dict[str, object]:
    """The Hertz table with the default node count, built once per process (about 0.1 s)."""
    if "table" not in _TABLE_CACHE:
        _TABLE_CACHE["table"] = build_hertz_table()
    return _TABLE_CACHE["table"]  # type: ignore[return-value]

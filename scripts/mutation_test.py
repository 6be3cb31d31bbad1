"""Mutation testing of the suite: a curated list of small deliberate bugs, one at a time.

Each mutant is one or more exact source edits (file, snippet, replacement) with the test files
that should notice it. The committed tree (``git archive HEAD``, so nobody's uncommitted work and
never the working tree itself) is unpacked into a temporary copy; each mutant is applied there,
the selected tests run there (``PYTHONPATH`` = the copy, ``-x -q -p no:cacheprovider``), and the
file is restored. A mutant is *killed* when the tests fail (or time out), *survived* when they pass.

Not part of CI (about an hour on 2 cores: split the list over a few processes, each with its own
``--work``, for a faster wall time). Usage::

    python scripts/mutation_test.py                  # all mutants, report + JSON
    python scripts/mutation_test.py --list
    python scripts/mutation_test.py --only eq18_doubled,she_coefficient
    python scripts/mutation_test.py --without-new    # the suite before issue 15's tests (baseline)
    python scripts/mutation_test.py --only A,B --no-baseline --work /tmp/mut_b   # a parallel share

The last run's score is in docs/validation.md ("Mutation testing"). A geometry mutant edits the
Taichi kernel and the NumPy reference together: a bug both backends share, which the
Taichi-vs-NumPy comparisons cannot see.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

GK = "taichi_wr/geometry/_kernels.py"
GR = "taichi_wr/geometry/reference.py"
MK = "taichi_wr/mechanics/_kernels.py"
KAL = "taichi_wr/mechanics/kalker.py"
HZ = "taichi_wr/mechanics/hertz.py"
CR = "taichi_wr/mechanics/creep.py"
CON = "taichi_wr/conicity.py"
EN = "taichi_wr/en15302.py"
RD = "taichi_wr/profiles/readers.py"
VR = "taichi_wr/vehicle/reference.py"
VK = "taichi_wr/vehicle/_kernels.py"
FR = "taichi_wr/forces/reference.py"
FK = "taichi_wr/forces/_kernels.py"
RT = "taichi_wr/track/route.py"
IN = "taichi_wr/sim/integrators.py"
SK = "taichi_wr/sim/_kernels.py"
ST = "taichi_wr/sim/_step.py"
TR = "taichi_wr/track/reference.py"
TK = "taichi_wr/track/_flexible_kernels.py"
IR = "taichi_wr/track/irregularities.py"
AS = "taichi_wr/assess.py"

#: Test files added by issue 15 (left out by --without-new).
NEW_TESTS = (
    "tests/test_criteria_thresholds.py",
    "tests/test_mechanics_contact.py",
    "tests/test_kalker_transcription.py",
    "tests/test_conicity_branches.py",
    "tests/test_readers_values.py",
    "tests/test_cli_values.py",
    "tests/test_forces_kinematics.py",
    "tests/test_sim_step_rule.py",
    "tests/test_track_support_closed_forms.py",
    "tests/test_irregularities_closed_forms.py",
)

T_GEOM = ["tests/test_criteria_thresholds.py", "tests/test_geometry.py"]
T_MECH = ["tests/test_kalker_transcription.py", "tests/test_mechanics_contact.py", "tests/test_mechanics_kalker.py",
          "tests/test_mechanics_hertz.py", "tests/test_mechanics_creep.py", "tests/test_mechanics_kernels.py",
          "tests/test_mechanics_turn.py"]
T_CON = ["tests/test_conicity_branches.py", "tests/test_conicity.py"]
T_READ = ["tests/test_readers_values.py", "tests/test_profiles.py"]
T_FORCES = ["tests/test_forces_kinematics.py", "tests/test_forces.py"]
T_VEH = ["tests/test_vehicle.py"]
T_TRACK = ["tests/test_track_support_closed_forms.py", "tests/test_track_flexible.py"]
T_ZHAI = ["tests/test_integrators.py"]
# The fused loop: the step-rule tests first (cheap), then the time-loop tests that see a wrong
# right-hand side, distance or derailment rule (test_sim.py, selected: each mutant recompiles
# kernel_simulate, and the CLI scene runs would add minutes without seeing more).
T_STEP = ["tests/test_sim_step_rule.py", "tests/test_sim.py"]
K_STEP = ["-k", "step_rule or accelerations_match or derailment or klingel or pure_rolling or balance"]
T_IRR = ["tests/test_irregularities_closed_forms.py", "tests/test_irregularities.py"]
T_ASSESS = ["tests/test_assess.py"]


@dataclass
class Mutant:
    name: str
    edits: list  # [(file, old, new), ...]; each old must occur exactly once
    tests: list
    what: str
    extra: list = field(default_factory=list)  # extra pytest arguments (-k ...)


def m(name, what, tests, *edits, extra=None):
    return Mutant(name, list(edits), list(tests), what, extra or [])


MUTANTS = [
    # --- eq 18 / 19 / 12 in both backends (a shared bug) -----------------------------------
    m("eq18_doubled", "eq 18 hump threshold 2 eps_d", T_GEOM,
      (GK, "sep18 = hump > approach", "sep18 = hump > 2.0 * approach"),
      (GR, "sep18 = hump > options.approach", "sep18 = hump > 2.0 * options.approach")),
    m("eq18_halved", "eq 18 hump threshold eps_d / 2", T_GEOM,
      (GK, "sep18 = hump > approach", "sep18 = hump > 0.5 * approach"),
      (GR, "sep18 = hump > options.approach", "sep18 = hump > 0.5 * options.approach")),
    m("eq18_off", "eq 18 switched off", T_GEOM,
      (GK, "sep18 = hump > approach", "sep18 = hump > BIG"),
      (GR, "sep18 = hump > options.approach", "sep18 = hump > BIG")),
    m("eq19_doubled", "eq 19 eps_s doubled", T_GEOM,
      (GK, "sep19 = ti.abs(slope - rep_slope) >= eps_s", "sep19 = ti.abs(slope - rep_slope) >= 2.0 * eps_s"),
      (GR, "sep19 = abs(slope - current[3]) >= options.eps_s", "sep19 = abs(slope - current[3]) >= 2.0 * options.eps_s")),
    m("eq19_halved", "eq 19 eps_s halved", T_GEOM,
      (GK, "sep19 = ti.abs(slope - rep_slope) >= eps_s", "sep19 = ti.abs(slope - rep_slope) >= 0.5 * eps_s"),
      (GR, "sep19 = abs(slope - current[3]) >= options.eps_s", "sep19 = abs(slope - current[3]) >= 0.5 * options.eps_s")),
    m("eq19_off", "eq 19 switched off", T_GEOM,
      (GK, "sep19 = ti.abs(slope - rep_slope) >= eps_s", "sep19 = ti.abs(slope - rep_slope) >= BIG"),
      (GR, "sep19 = abs(slope - current[3]) >= options.eps_s", "sep19 = abs(slope - current[3]) >= BIG")),
    m("cluster_rep_shallowest", "merged cluster represented by its shallowest member", T_GEOM,
      (GK, "elif gref < rep_gap:", "elif gref > rep_gap:"),
      (GR, "elif gref < current[2]:", "elif gref > current[2]:")),
    m("eq12_doubled", "eq 12 candidate depth 2 eps_d", T_GEOM,
      (GK, "if gref <= approach:", "if gref <= 2.0 * approach:"),
      (GR, "if gref > options.approach:", "if gref > 2.0 * options.approach:")),
    m("roll_tolerance", "roll iteration stops at 1000 eps_t", ["tests/test_geometry.py"],
      (GK, "elif feasible and ti.abs(fv) <= eps_t:", "elif feasible and ti.abs(fv) <= 1000.0 * eps_t:"),
      (GR, "small = np.abs(fv) <= options.eps_t", "small = np.abs(fv) <= 1000.0 * options.eps_t")),
    m("contact_angle_sign", "contact angle sign flipped", ["tests/test_geometry.py"],
      (GK, "angle = ti.atan2(sign * dzdq, 1.0)\n", "angle = ti.atan2(-sign * dzdq, 1.0)\n"),
      (GR, "row[C_ANGLE] = np.arctan(side.sign * dzdq) + extra_angle", "row[C_ANGLE] = np.arctan(-side.sign * dzdq) + extra_angle")),
    m("axle_direction_yaw_sign", "axle direction: lx sign (eq 3)", ["tests/test_geometry.py"],
      (GK, "lx = -ti.cos(roll) * ti.sin(yaw)", "lx = ti.cos(roll) * ti.sin(yaw)"),
      (GR, "lx = -np.cos(roll) * np.sin(yaw)", "lx = np.cos(roll) * np.sin(yaw)")),
    # --- mechanics (NumPy and Taichi) ----------------------------------------------------------
    m("kalker_node_c11", "Kalker typo: C11 a/b = 0.5, nu = 0.5: 4.83 -> 4.93 (shared table)", T_MECH,
      (KAL, "[2.88, 3.62, 4.83]", "[2.88, 3.62, 4.93]")),
    m("kalker_node_c22_long", "Kalker typo: C22 b/a = 0.6, nu = 0.25: 4.5 -> 4.05", T_MECH,
      (KAL, "[4.06, 4.5, 5.04]", "[4.06, 4.05, 5.04]")),
    m("kalker_node_c23_typo", "Kalker: CONTACT usetab typo C23 = 1.15 at a/b = 0.8, nu = 0.25", T_MECH,
      (KAL, "[1.13, 1.25, 1.4]", "[1.13, 1.15, 1.4]")),
    m("kalker_node_c33", "Kalker typo: C33 a/b = 0.3, nu = 0.25: 2.96 -> 2.69", T_MECH,
      (KAL, "[2.49, 2.96, 3.72]", "[2.49, 2.69, 3.72]")),
    m("she_coefficient", "SHE u^2/3 -> u^2/4", T_MECH,
      (CR, "uc - uc * uc / 3.0 + uc**3 / 27.0", "uc - uc * uc / 4.0 + uc**3 / 27.0"),
      (MK, "(u - u * u / 3.0 + u * u * u / 27.0)", "(u - u * u / 4.0 + u * u * u / 27.0)")),
    m("hertz_exponent", "N = C_H delta^1.4 (not 1.5)", T_MECH,
      (HZ, "delta = np.cbrt((N / c_h) ** 2)", "delta = (N / c_h) ** (1.0 / 1.4)"),
      (HZ, "N = c_h * delta**1.5", "N = c_h * delta**1.4"),
      (MK, "delta = ti.pow(force / c_h, 2.0 / 3.0)", "delta = ti.pow(force / c_h, 1.0 / 1.4)"),
      (MK, "force = c_h * delta * ti.sqrt(delta)", "force = c_h * ti.pow(delta, 1.4)")),
    m("creepage_omega_r_sign", "creepage: v_c - omega x r", T_MECH,
      (CR, "v = np.asarray(wheel_velocity, dtype=np.float64) + np.cross(w, r)",
       "v = np.asarray(wheel_velocity, dtype=np.float64) - np.cross(w, r)"),
      (MK, "v_rel = wheel_velocity + wheel_omega.cross(contact_point) - rail_velocity",
       "v_rel = wheel_velocity - wheel_omega.cross(contact_point) - rail_velocity")),
    m("spin_coupling_sign", "F_y = -f22 xi_y + f23 phi (coupling sign)", T_MECH,
      (KAL, "fy = -f[:, 1] * xi[:, 1] - f[:, 2] * xi[:, 2]", "fy = -f[:, 1] * xi[:, 1] + f[:, 2] * xi[:, 2]"),
      (MK, "-f22 * xi[1] - f23 * xi[2],", "-f22 * xi[1] + f23 * xi[2],")),
    m("kalker_nu_weight", "Kalker nu interpolation weight of nu = 0.25 wrong", T_MECH,
      (KAL, "-16.0 * nu * (nu - 0.5)", "-15.0 * nu * (nu - 0.5)"),
      (MK, "w1 = -16.0 * nu * (nu - 0.5)", "w1 = -15.0 * nu * (nu - 0.5)")),
    # --- conicity --------------------------------------------------------------------------------
    m("conicity_atan_branch", "orbit integral, c < 0 piece: Qp uses r2 + h", T_CON,
      (CON, "Qp = 0.0 if last else max(r2 - h, 0.0)", "Qp = 0.0 if last else max(r2 + h, 0.0)")),
    m("conicity_log_b_negative", "orbit integral, c > 0, b < 0 form: sign in A0", T_CON,
      (CON, "A0 = (4.0 * c * f0 - b * b) / (2.0 * sc * s0 - b)", "A0 = (4.0 * c * f0 + b * b) / (2.0 * sc * s0 - b)")),
    m("conicity_reflect", "orbit integral, reflected log piece: b not negated", T_CON,
      (CON, "f0, fh, b = fh, f0, -(b + 2.0 * c * h)", "f0, fh, b = fh, f0, (b + 2.0 * c * h)")),
    m("conicity_linear_branch", "orbit integral, near-linear piece 2h -> 1.9h", T_CON,
      (CON, "return 2.0 * h / den if den > 0.0 else math.inf", "return 1.9 * h / den if den > 0.0 else math.inf")),
    m("conicity_last_root", "orbit integral: no turning-point root refinement", T_CON,
      (CON, "        if roots:\n            h = min(roots, key=lambda r: abs(r - h))",
       "        if False:\n            h = min(roots, key=lambda r: abs(r - h))")),
    m("conicity_log_branch", "orbit integral, c > 0 piece: log1p -> log1p * 1.001", T_CON,
      (CON, "return math.log1p(dA / A0) / sc", "return 1.001 * math.log1p(dA / A0) / sc")),
    m("en15302_diameters_swapped", "EN 15302 E5: 918 mm wheel on the right", T_CON + ["tests/test_en15302.py"],
      (EN, '"E5": ("A", "A", 920.0, 918.0)', '"E5": ("A", "A", 918.0, 920.0)')),
    m("en15302_e9_sides", "EN 15302 E9: wheels A and B swapped", T_CON + ["tests/test_en15302.py"],
      (EN, '"E9": ("A", "B", 920.0, 920.0)', '"E9": ("B", "A", 920.0, 920.0)')),
    # --- readers ---------------------------------------------------------------------------------
    m("reader_xy_units", "read_xy: m -> mm factor 100", T_READ,
      (RD, 'scale = 1000.0 if units == "m" else 1.0', 'scale = 100.0 if units == "m" else 1.0')),
    m("reader_xy_mirror", "read_xy: flange_side mirror ignored", T_READ,
      (RD, "y = lateral_sign * np.asarray(ys, dtype=np.float64) * scale", "y = np.asarray(ys, dtype=np.float64) * scale")),
    m("reader_xy_z_up", "read_xy: z_up ignored", T_READ,
      (RD, "    if z_up:\n        z = -z", "    if False:\n        z = -z")),
    m("reader_simpack_units", "SIMPACK units.len.f applied twice for non-mm files", T_READ,
      (RD, 'scale = 1000.0 / opts["units.len.f"]', 'scale = 1000.0 / opts["units.len.f"] ** 2 * 1000.0')),
    m("reader_miniprof_mirror", "MiniProf mirror_y ignored", T_READ,
      (RD, "y = -x if mirror_y else x", "y = x")),
    # --- forces at a pose ------------------------------------------------------------------------
    m("forces_arm_z", "forces: moment arm z sign", T_FORCES,
      (FR, "rows[:, C_Z] - zc], axis=-1)", "zc - rows[:, C_Z]], axis=-1)"),
      (FK, "arm = vec3(contact_out[b, k, c, C_X], yc - pose[POSE_Y], zcp - zc)",
       "arm = vec3(contact_out[b, k, c, C_X], yc - pose[POSE_Y], zc - zcp)")),
    m("forces_rail_roll_rate", "forces: rail roll-rate velocity sign", T_FORCES,
      (FR, "rail[:, RAIL_VY] - rate * (rows[:, C_Z] - pivot_z)", "rail[:, RAIL_VY] + rate * (rows[:, C_Z] - pivot_z)"),
      (FK, "rails[r, k, RAIL_VY] - roll_rate * (zcp - pivot_z)", "rails[r, k, RAIL_VY] + roll_rate * (zcp - pivot_z)")),
    m("forces_g_law_exponent", "forces: G-law N = (delta/G)^1.4", T_FORCES,
      (FR, 'inputs["normal_force"] = d * np.sqrt(d)', 'inputs["normal_force"] = d ** 1.4'),
      (FK, "value = d * ti.sqrt(d)", "value = ti.pow(d, 1.4)")),
    # --- vehicle ---------------------------------------------------------------------------------
    m("vehicle_gyro_sign", "vehicle: wheelset gyroscopic roll term sign", ["tests/test_vehicle.py"],
      (VR, "roll = (mom[:, 0] + spin_h * (yaw_dot + v * kappa * c))", "roll = (mom[:, 0] - spin_h * (yaw_dot + v * kappa * c))"),
      (VK, "(mx + spin_h * (yaw_dot + vel * kappa * c))", "(mx - spin_h * (yaw_dot + vel * kappa * c))")),
    m("vehicle_bump_stop", "vehicle: bump stop progressive term halved", ["tests/test_vehicle.py"],
      (VR, "f = k0 * pin + (k1 - k0) * pin * pin / (2.0 * d1) + k1 * (p - pin)",
       "f = k0 * pin + (k1 - k0) * pin * pin / (4.0 * d1) + k1 * (p - pin)"),
      (VK, "f = k0 * pin + (k1 - k0) * pin * pin / (2.0 * d1) + k1 * (p - pin)",
       "f = k0 * pin + (k1 - k0) * pin * pin / (4.0 * d1) + k1 * (p - pin)")),
    m("vehicle_yaw_damper_blowoff", "vehicle: yaw damper slope after blow-off c1 instead of c2", ["tests/test_vehicle.py"],
      (VR, "f = np.where(av <= vb, c1 * av, f_blow + c2 * (av - vb))", "f = np.where(av <= vb, c1 * av, f_blow + c1 * (av - vb))"),
      (VK, "f = f_blow + c2 * (av - vb)", "f = f_blow + c1 * (av - vb)")),
    m("vehicle_centripetal", "vehicle: centripetal term sign in a_y", ["tests/test_vehicle.py"],
      (VR, "ay = f[:, 1] / mass - g * s - v2 * kappa * c + alpha[:, 0] * h", "ay = f[:, 1] / mass - g * s + v2 * kappa * c + alpha[:, 0] * h"),
      (VK, "f[1] / mass - g * s - v2 * kappa * c + alpha[0] * h", "f[1] / mass - g * s + v2 * kappa * c + alpha[0] * h")),
    # --- route -----------------------------------------------------------------------------------
    m("route_cant_sign", "route: cant sign of a left curve", ["tests/test_route.py"],
      (RT, "cant = -c.sign * c.cant_angle_rad", "cant = c.sign * c.cant_angle_rad")),
    m("route_heading_clothoid", "route: heading of a clothoid without the 1/2", ["tests/test_route.py"],
      (RT, "psi[i + 1] = psi[i] + kappa_k[i] * d + 0.5 * kappa_rate[i] * d * d",
       "psi[i + 1] = psi[i] + kappa_k[i] * d + kappa_rate[i] * d * d")),
    m("route_cant_asin", "route: cant angle h / s0 instead of asin(h / s0)", ["tests/test_route.py"],
      (RT, "return math.asin(self.cant_mm / 1000.0 / self.rail_centre_distance_m)",
       "return self.cant_mm / 1000.0 / self.rail_centre_distance_m")),
    # --- Zhai integrator -------------------------------------------------------------------------
    m("zhai_x_half", "Zhai: x update (1/2 + psi) -> (1 + psi)", ["tests/test_integrators.py"],
      (IN, "x_new = x + v * dt + ((0.5 + psi) * dt2) * a - (psi * dt2) * a_prev",
       "x_new = x + v * dt + ((1.0 + psi) * dt2) * a - (psi * dt2) * a_prev")),
    m("zhai_v_phi", "Zhai: v update without the -phi A_{n-1} term", ["tests/test_integrators.py"],
      (IN, "v_new = v + ((1.0 + phi) * dt) * a - (phi * dt) * a_prev", "v_new = v + ((1.0 + phi) * dt) * a")),
    m("zhai_first_step", "Zhai: the first step keeps psi = phi = 1/2", ["tests/test_integrators.py"],
      (IN, "        psi = phi = 0.0\n", "        pass\n")),
    # --- Zhai in both backends (a shared bug: the bitwise Taichi-vs-NumPy tests cannot see it) -----
    m("zhai_shared_x_half", "Zhai x update (1/2 + psi) -> (1 + psi) in zhai_step and zhai_update", T_ZHAI,
      (IN, "x_new = x + v * dt + ((0.5 + psi) * dt2) * a - (psi * dt2) * a_prev",
       "x_new = x + v * dt + ((1.0 + psi) * dt2) * a - (psi * dt2) * a_prev"),
      (SK, "x_new = x + v * dt + ((0.5 + psi) * dt2) * a - (psi * dt2) * a_prev",
       "x_new = x + v * dt + ((1.0 + psi) * dt2) * a - (psi * dt2) * a_prev")),
    m("zhai_shared_phi_sign", "Zhai v update + phi A_{n-1} in zhai_step and zhai_update", T_ZHAI,
      (IN, "v_new = v + ((1.0 + phi) * dt) * a - (phi * dt) * a_prev", "v_new = v + ((1.0 + phi) * dt) * a + (phi * dt) * a_prev"),
      (SK, "v_new = v + ((1.0 + phi) * dt) * a - (phi * dt) * a_prev", "v_new = v + ((1.0 + phi) * dt) * a + (phi * dt) * a_prev")),
    # --- the fused time loop (sim/_step.py) ------------------------------------------------------
    m("step_first_psi", "fused loop: first step keeps psi = phi = 1/2 (A_{n-1} = A_n there)", T_STEP,
      (ST, "        if first:\n            psi = 0.0\n            phi = 0.0\n", "        if False:\n            psi = 0.0\n            phi = 0.0\n"),
      extra=K_STEP),
    m("step_first_rule", "fused loop: first step with psi = phi = 1/2 and A_{n-1} = 0 (the reset value)", T_STEP,
      (ST, "        if first:\n            psi = 0.0\n            phi = 0.0\n", "        if False:\n            psi = 0.0\n            phi = 0.0\n"),
      (ST, "            a_prev = a_now\n            if not first:", "            a_prev = state.qdd_prev[w, i]\n            if not first:"),
      extra=K_STEP),
    m("step_a_prev_kept", "fused loop: A_{n-1} not updated after a step", T_STEP,
      (ST, "            state.qdd_prev[w, i] = a_now\n", "            state.qdd_prev[w, i] = a_prev\n"), extra=K_STEP),
    m("step_distance", "fused loop: distance advanced by V dt / 2", T_STEP,
      (ST, "state.world[w, WORLD_DISTANCE] += state.world[w, WORLD_SPEED] * ctl.dt",
       "state.world[w, WORLD_DISTANCE] += 0.5 * state.world[w, WORLD_SPEED] * ctl.dt"), extra=K_STEP),
    m("step_spin", "fused loop: wheelset spin V / (1.001 r)", T_STEP,
      (ST, "spin = speed / state.world[w, WORLD_SPIN_RADIUS]", "spin = speed / (1.001 * state.world[w, WORLD_SPIN_RADIUS])"),
      extra=K_STEP),
    m("step_frame_roll_rate", "fused loop: frame roll rate d phi / ds instead of V d phi / ds", T_STEP,
      (ST, "            speed * work.body_track[w, body, 2],\n", "            work.body_track[w, body, 2],\n"), extra=K_STEP),
    m("step_lift_check", "fused loop: derailment check without the wheel-lift limit", T_STEP,
      (ST, "(dmin >= 0.5 * BIG or dmin > lift_limit)", "(dmin >= 0.5 * BIG)"), extra=K_STEP),
    m("step_non_finite", "fused loop: no blow-up / NaN check", T_STEP,
      (ST, "if not (ti.abs(x) < 1e3 and ti.abs(v) < 1e4):", "if False:"), extra=K_STEP),
    # --- vehicle (more) ----------------------------------------------------------------------------
    m("vehicle_chord_offset", "vehicle: frame offset e = d^2 (2 kA + kB) / 3", T_VEH,
      (VR, "e = d * d * (2.0 * ka + kb) / 6.0", "e = d * d * (2.0 * ka + kb) / 3.0"),
      (VK, "e = d * d * (2.0 * ka + kb) / 6.0", "e = d * d * (2.0 * ka + kb) / 3.0")),
    m("vehicle_cant_gravity", "vehicle: gravity component on the canted y axis sign", T_VEH,
      (VR, "ay = f[:, 1] / mass - g * s - v2", "ay = f[:, 1] / mass + g * s - v2"),
      (VK, "f[1] / mass - g * s - v2 * kappa * c", "f[1] / mass + g * s - v2 * kappa * c")),
    m("vehicle_displaced_arm", "vehicle: moment arms of the undisplaced attachment points", T_VEH,
      (VR, "load[:, body_a, 3:6] -= _cross(r_a + _cross(pose_a[1], r_a), force)", "load[:, body_a, 3:6] -= _cross(r_a, force)"),
      (VR, "load[:, body_b, 3:6] += _cross(r_b + _cross(pose_b[1], r_b), fb)", "load[:, body_b, 3:6] += _cross(r_b, fb)"),
      (VK, "-_cross_ti(r_a + _cross_ti(sa.th, r_a), force))", "-_cross_ti(r_a, force))"),
      (VK, "_cross_ti(r_b + _cross_ti(sb.th, r_b), fb))", "_cross_ti(r_b, fb))")),
    m("vehicle_gyro_yaw_sign", "vehicle: wheelset gyroscopic yaw term sign", T_VEH,
      (VR, "yaw = (mom[:, 2] - spin_h * (roll_dot + v * dphi))", "yaw = (mom[:, 2] + spin_h * (roll_dot + v * dphi))"),
      (VK, "(mz - spin_h * (roll_dot + vel * dphi))", "(mz + spin_h * (roll_dot + vel * dphi))")),
    m("vehicle_static_load", "vehicle: static wheel load without the wheelset's weight", T_VEH,
      (VR, "q = 2.0 * vp[..., P.P_PRELOAD_P] + vp[..., P.P_MW] * vp[..., P.P_G]", "q = 2.0 * vp[..., P.P_PRELOAD_P]")),
    m("vehicle_yaw_damper_knee", "vehicle: yaw damper blow-off velocity f_blow / c2", T_VEH,
      (VR, "vb = f_blow / c1", "vb = f_blow / c2"), (VK, "vb = f_blow / c1", "vb = f_blow / c2")),
    # --- flexible track (reference and Taichi twin together) -------------------------------------
    m("track_torsion_power", "track: torsion modes omega ~ k^2 (as bending)", T_TRACK,
      (TR, "(F.FAMILY_TORSION, F.T_NORM_T, F.T_C_T, 1,", "(F.FAMILY_TORSION, F.T_NORM_T, F.T_C_T, 2,"),
      (TK, "om = tp[v, F.T_C_T] * wave * ti.cast(k - nv - nl + 1, ti.f64)",
       "om = tp[v, F.T_C_T] * (wave * ti.cast(k - nv - nl + 1, ti.f64)) ** 2")),
    m("track_modal_damping", "track: modal damping zeta omega (not 2 zeta omega)", T_TRACK,
      (TR, "- (2.0 * col(F.T_ZETA) * omega) * qd", "- (col(F.T_ZETA) * omega) * qd"),
      (TK, "zeta2 = 2.0 * tp[v, F.T_ZETA]", "zeta2 = tp[v, F.T_ZETA]")),
    m("track_pad_torsion_arm", "track: pad lateral force's moment on the rail torsion, sign", T_TRACK,
      (TR, "pads[..., 2] + e[:, :, None] * pads[..., 0]", "pads[..., 2] - e[:, :, None] * pads[..., 0]"),
      (TK, "vec3(fy[r], fz[r], mx[r] + e * fy[r])", "vec3(fy[r], fz[r], mx[r] - e * fy[r])")),
    m("track_sleeper_lateral", "track: sleeper lateral ballast stiffness counted once (not per seat)", T_TRACK,
      (TR, "- 2.0 * (col(F.T_KBL) * ys + col(F.T_CBL) * vys)", "- 1.0 * (col(F.T_KBL) * ys + col(F.T_CBL) * vys)"),
      (TK, "fy_s -= 2.0 * (tp[v, F.T_KBL]", "fy_s -= 1.0 * (tp[v, F.T_KBL]")),
    m("track_sleeper_position", "track: sleeper slots at (i + 1) l_s + d (support shift sign)", T_TRACK,
      (TR, "return rows[:, F.T_SPACING, None] * i - shift[:, None]", "return rows[:, F.T_SPACING, None] * i + shift[:, None]"),
      (TK, "    xi = tp[v, F.T_SPACING] * ti.cast(i + 1, ti.f64) - shift\n    a = tp[v, F.T_WAVE] * xi",
       "    xi = tp[v, F.T_SPACING] * ti.cast(i + 1, ti.f64) + shift\n    a = tp[v, F.T_WAVE] * xi"),
      (TK, "        xi = tp[v, F.T_SPACING] * ti.cast(i + 1, ti.f64) - shift\n        ang = wave * xi",
       "        xi = tp[v, F.T_SPACING] * ti.cast(i + 1, ti.f64) + shift\n        ang = wave * xi")),
    m("track_ballast_shear_sign", "track: ballast shear between neighbours with the wrong sign", T_TRACK,
      (TR, "shear[:, :-1] += link\n    shear[:, 1:] -= link", "shear[:, :-1] -= link\n    shear[:, 1:] += link"),
      (TK, "fbal -= kw * (x[w, bo] - x[w, bo - 2])", "fbal += kw * (x[w, bo] - x[w, bo - 2])"),
      (TK, "fbal += kw * (x[w, bo + 2] - x[w, bo])", "fbal -= kw * (x[w, bo + 2] - x[w, bo])")),
    m("track_seat_moment_sign", "track: rail-seat loads' moment on the sleeper, sign", T_TRACK,
      (TR, "mx_s = (-(sigma * b * pads[..., 1]) - pads[..., 2]", "mx_s = ((sigma * b * pads[..., 1]) - pads[..., 2]"),
      (TK, "mx_s += -(sigma * b * fz[r]) - mx[r]", "mx_s += (sigma * b * fz[r]) - mx[r]")),
    # --- forces at a pose (more; both backends) --------------------------------------------------
    m("forces_curve_speed", "forces: wheelset centre speed V (1 + kappa y) on a curve", T_FORCES,
      (FR, "np.stack([speed * (1.0 - kappa * y),", "np.stack([speed * (1.0 + kappa * y),"),
      (FK, "vec3(speed * (1.0 - kappa * y),", "vec3(speed * (1.0 + kappa * y),")),
    m("forces_curve_yaw_rate", "forces: the frame's yaw rate V kappa left out of omega", T_FORCES,
      (FR, "omega[:, 2] += speed * kappa + motion[:, MOT_YAW_RATE]", "omega[:, 2] += motion[:, MOT_YAW_RATE]"),
      (FK, "omega[2] += speed * kappa + motion[MOT_YAW_RATE]", "omega[2] += motion[MOT_YAW_RATE]")),
    m("forces_spin_moment", "forces: the contacts' spin moments left out of the wheel moment", T_FORCES,
      (FR, 'moment = np.cross(arm, mech["force_track"]) + mech["moment_track"]', 'moment = np.cross(arm, mech["force_track"])'),
      (FK, "wheel_m += arm.cross(res.force_track) + res.moment_track", "wheel_m += arm.cross(res.force_track)")),
    m("forces_frame_roll_rail", "forces: rails' velocity from the frame roll rate, y sign", T_FORCES,
      (FR, "- w_f * rows[:, C_Z],\n", "+ w_f * rows[:, C_Z],\n"),
      (FK, "- w_f * zcp,", "+ w_f * zcp,")),
    # --- irregularities ----------------------------------------------------------------------------
    m("irr_amplitude", "irregularities: cosine amplitude sqrt(S dOmega) (not sqrt(2 S dOmega))", T_IRR,
      (IR, "np.sqrt(2.0 * psd(config.source, name, omega[in_band]) * d_omega)", "np.sqrt(psd(config.source, name, omega[in_band]) * d_omega)")),
    m("irr_german_cross_level", "irregularities: German cross level A_v / b (not / b^2)", T_IRR,
      (IR, 'return p["A_v"] / GERMAN_B**2 * base * high_pass', 'return p["A_v"] / GERMAN_B * base * high_pass')),
    m("irr_fra_cross_level", "irregularities: FRA cross level and gauge with 2 k (not 4 k)", T_IRR,
      (IR, 'return 4.0 * FRA_K * p["A_v"] * _CM2', 'return 2.0 * FRA_K * p["A_v"] * _CM2')),
    m("irr_gauge_split", "irregularities: gauge split g (not g / 2) to each rail, and back", T_IRR,
      (IR, "np.stack([a + 0.5 * g, v + 0.5 * c, a - 0.5 * g, v - 0.5 * c], axis=-1)", "np.stack([a + g, v + 0.5 * c, a - g, v - 0.5 * c], axis=-1)"),
      (IR, "zl - zr, yl - yr], axis=-1)", "zl - zr, 0.5 * (yl - yr)], axis=-1)")),
    m("irr_fade_derivative", "irregularities: fade-in ramp derivative without the 1/2", T_IRR,
      (IR, "dramp = np.where(inside, 0.5 * math.pi / config.fade_in_m", "dramp = np.where(inside, math.pi / config.fade_in_m")),
    m("irr_interpolation", "irregularities: table interpolation weights swapped", T_IRR,
      (IR, "return data[w, i] * (1.0 - f) + data[w, i + 1] * f, s", "return data[w, i] * f + data[w, i + 1] * (1.0 - f), s")),
    # --- assessment (EN 14363 style) -------------------------------------------------------------
    m("assess_prudhomme", "assess: Prud'homme limit 10 + Q0 / 3 kN (axle and wheel load confused)", T_ASSESS,
      (AS, "return alpha * (10e3 + 2.0 * q0_n / 3.0)", "return alpha * (10e3 + q0_n / 3.0)")),
    m("assess_stability_half", "assess: instability limit (SumY)_lim (not / 2)", T_ASSESS,
      (AS, "return 0.5 * prudhomme_limit_n(q0_n, alpha)", "return prudhomme_limit_n(q0_n, alpha)")),
    m("assess_window", "assess: Y/Q and SumY sliding window 1 m (not 2 m)", T_ASSESS,
      (AS, "SLIDING_WINDOW_M = 2.0", "SLIDING_WINDOW_M = 1.0")),
    m("assess_unloading_sign", "assess: wheel unloading (Q - Q0) / Q0", T_ASSESS,
      (AS, "dq = (q0 - q[side]) / q0", "dq = (q[side] - q0) / q0")),
    m("assess_filter_order", "assess: force low-pass of order 2 (not 4)", T_ASSESS,
      (AS, "FILTER_ORDER = 4", "FILTER_ORDER = 2")),
    m("assess_percentiles", "assess: percentiles 0.5 / 99.5 (not 0.15 / 99.85)", T_ASSESS,
      (AS, "PERCENTILES = (0.15, 99.85)", "PERCENTILES = (0.5, 99.5)")),
]


def _unpack_head(work: Path) -> None:
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", "HEAD"], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(work)], input=archive, check=True)


def _pytest(work: Path, tests, extra, timeout):
    env = dict(os.environ, PYTHONPATH=str(work), PYTHONDONTWRITEBYTECODE="1")
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *extra, *tests]
    t0 = time.time()
    try:
        proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.time() - t0, ""
    tail = (proc.stdout + proc.stderr).strip().splitlines()
    last = next((ln for ln in reversed(tail) if ("passed" in ln or "failed" in ln or "error" in ln)), "")
    return proc.returncode, time.time() - t0, last


def _apply(work: Path, mutant: Mutant):
    """Apply a mutant's edits in the copy; returns (original texts, error or None)."""
    originals = {}
    for rel, old, new in mutant.edits:
        path = work / rel
        text = path.read_text()
        originals.setdefault(rel, text)
        count = text.count(old)
        if count != 1:
            return originals, f"snippet found {count} times in {rel}: {old[:60]!r}"
        path.write_text(text.replace(old, new))
    return originals, None


def _restore(work: Path, originals):
    for rel, text in originals.items():
        (work / rel).write_text(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", default=os.path.join(tempfile.gettempdir(), "mut_work"), help="temporary copy (default /tmp/mut_work)")
    ap.add_argument("--only", help="comma-separated mutant names")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--without-new", action="store_true", help="leave out issue 15's test files (the earlier suite)")
    ap.add_argument("--timeout", type=float, default=1500.0, help="seconds per mutant (a timeout counts as killed)")
    ap.add_argument("--json", help="write the results here (default: WORK/mutation_results.json)")
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated run of every test file used")
    args = ap.parse_args(argv)
    mutants = MUTANTS
    if args.only:
        names = set(args.only.split(","))
        unknown = names - {mu.name for mu in MUTANTS}
        if unknown:
            ap.error(f"unknown mutants: {', '.join(sorted(unknown))}")
        mutants = [mu for mu in MUTANTS if mu.name in names]
    if args.list:
        for mu in mutants:
            print(f"{mu.name:28s} {mu.what}  [{', '.join(sorted({e[0] for e in mu.edits}))}]")
        return 0
    work = Path(args.work)
    _unpack_head(work)
    drop = set(NEW_TESTS) if args.without_new else set()
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    print(f"mutation run on HEAD {head} in {work}; {len(mutants)} mutants{' (without the new tests)' if drop else ''}", flush=True)
    # validate every mutant applies before spending time
    for mu in mutants:
        originals, err = _apply(work, mu)
        _restore(work, originals)
        if err:
            print(f"INVALID {mu.name}: {err}")
            return 2
    if not args.no_baseline:
        files = sorted({t for mu in mutants for t in mu.tests if t not in drop and (work / t).exists()})
        rc, secs, last = _pytest(work, files, [], args.timeout * 4)
        print(f"baseline (no mutant): rc={rc} {secs:.0f}s {last}", flush=True)
        if rc != 0:
            print("the unmutated suite does not pass: fix that first")
            return 2
    results = []
    for mu in mutants:
        tests = [t for t in mu.tests if t not in drop and (work / t).exists()]
        originals, _ = _apply(work, mu)
        try:
            rc, secs, last = _pytest(work, tests, mu.extra, args.timeout)
        finally:
            _restore(work, originals)
        status = "survived" if rc == 0 else "killed"
        results.append({"name": mu.name, "what": mu.what, "status": status, "rc": rc, "seconds": round(secs, 1),
                        "tests": tests, "summary": last})
        print(f"{status:8s} {mu.name:28s} {secs:6.0f}s  {last}", flush=True)
    killed = sum(r["status"] == "killed" for r in results)
    print(f"\nscore: {killed}/{len(results)} killed ({100.0 * killed / max(len(results), 1):.0f} %)")
    for r in results:
        if r["status"] == "survived":
            print(f"  survived: {r['name']}: {r['what']}")
    out = Path(args.json) if args.json else work / "mutation_results.json"
    out.write_text(json.dumps({"head": head, "without_new": bool(drop), "results": results}, indent=1))
    print(f"results: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Shared builders of the time-loop tests (tests/test_sim.py, scripts/check_dt_halving.py).

Contact models are cached per process (lru_cache), so the Simulation's device upload and the
static solves run once per model; the fused kernel compiles once per process for every model (the
tables are ndarray arguments of fixed ranks), so all tests share one compiled ``kernel_simulate``.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from taichi_wr.layout import TrackLayout, build_contact_model
from taichi_wr.mechanics import ContactParameters
from taichi_wr.track.route import Route, RouteConfig
from taichi_wr.vehicle import VehicleParameters
from taichi_wr.vehicle import dofs as D

import geometry_cases as gc

#: Wheel points of the LMA models in the tests (the scenes use 1200): contact positions to ~0.1 mm,
#: enough for force balances and bitwise comparisons (any n compiles the same kernel).
N_POINTS = 400
#: Wheel points of the cone on knife-edge rails (lateral spacing 105 mm / 600 = 0.18 mm on a
#: 1 mm crown: the normal forces vary by < 0.1 % from point to point, see test_sim.py).
CONE_POINTS = 600
#: Knife-edge rails: crown radius [m] (geometry_cases.knife_edge_rail default), crown centres at
#: +-RAIL_Y0 from the track centre.
KNIFE_RADIUS = 0.001
RAIL_Y0 = 0.75
#: CRH2 nominal rolling radius [m] (Table 1), also the layout's r0 (Simulation checks they agree).
R0 = 0.43
G = 9.81
PROFILES = Path(__file__).resolve().parent.parent / "profiles"


@functools.lru_cache(maxsize=None)
def lma(n_points: int = N_POINTS):
    """LMA on 60E1 at 1:40, CRH2 layout (r0 = 0.43 m): geometry_cases.lma_model."""
    return gc.lma_model(n_points)


@functools.lru_cache(maxsize=None)
def hollow_lma(n_points: int = N_POINTS):
    """The R400 scenes' wheel: hollow-worn LMA (profiles/LMA_hollow_worn.txt) on 60E1 at 1:40,
    CRH2 layout; two-point tread contact on the wheel shifted 0.5-1.25 mm toward its rail
    (test_geometry: test_hollow_worn_lma_gives_two_point_tread_contact)."""
    from taichi_wr.profiles import read_xy  # noqa: PLC0415

    worn = read_xy(PROFILES / "LMA_hollow_worn.txt", kind="wheel", z_up=False)
    rail = gc.profile("MBench_UIC60_v3.prr")
    return build_contact_model(worn, worn, rail, rail, gc.CHINESE, n_points=n_points)


@functools.lru_cache(maxsize=None)
def cone(conicity: float, n_points: int = CONE_POINTS):
    """Conical wheels (geometry_cases.cone_wheel) on knife-edge rails of crown radius 1 mm whose
    crown centres are at y = +-0.75 m, r0 = 0.43 m at the taping line (above the crown centre)."""
    w, r = gc.cone_wheel(conicity), gc.knife_edge_rail(KNIFE_RADIUS)
    layout = TrackLayout(rail_cant=0.0, rail_y0=RAIL_Y0, flange_back=1.36, tape_offset=0.07, r0_left=R0, r0_right=R0)
    return build_contact_model(w, w, r, r, layout, n_points=n_points, spacing="lateral")


def cone_contact_half_distance(conicity: float) -> float:
    """b0 of the cone on knife-edge rails: the contact sits on the crown where the crown's slope
    equals the cone's, rho sin(atan(lambda)) inside the crown centre."""
    return RAIL_Y0 - KNIFE_RADIUS * conicity / math.hypot(1.0, conicity)


def free_wheelset_vehicle(**extra) -> VehicleParameters:
    """CRH2 with the primary longitudinal and lateral stiffness cut to 1 kN/m (from 14.7 and 6.5
    MN/m): each wheelset is free in lateral and yaw. What is left, a yaw stiffness 2 kpx lp^2 =
    2 kN m/rad and a lateral one of 2 kN/m, is ~1e-5 of the creep terms it competes with (yaw: the
    creep moment 2 f11 b0^2 / r0 * lambda ~ 1e8 N m per rad of yaw-equivalent; lateral: 2 f22 ~ 1e8 N
    per unit creepage). The vertical primary (kpz, cpz) is kept: it carries the loads."""
    return VehicleParameters(kpx=1e3, kpy=1e3, b0=RAIL_Y0, **extra)


def tangent_route(length: float = 400.0) -> Route:
    """Straight track (a 400 m tangent; the curve behind it is never reached)."""
    return Route(RouteConfig(tangent_in_m=length, transition_m=5.0, arc_m=5.0, transition_out_m=5.0, tangent_out_m=5.0,
                             radius_m=1e4, cant_mm=0.0))


def arc_route(radius: float, cant_mm: float, length: float = 600.0, direction: str = "left",
              rail_centre_distance: float = 1.5) -> Route:
    """A route that starts on the arc and goes on as the arc (RouteConfig: tangent_in = transition
    = 0 and transition_out = tangent_out = 0)."""
    return Route(RouteConfig(direction=direction, radius_m=radius, cant_mm=cant_mm, tangent_in_m=0.0, transition_m=0.0,
                             arc_m=length, transition_out_m=0.0, tangent_out_m=0.0,
                             rail_centre_distance_m=rail_centre_distance))


def balance_cant_mm(speed: float, radius: float, rail_centre_distance: float = 1.5) -> float:
    """Cant [mm] at which g sin(phi_c) = V^2 / R (no lateral force needed in the track plane)."""
    return 1000.0 * rail_centre_distance * speed * speed / (G * radius)


def contact(**kw) -> ContactParameters:
    return ContactParameters(**kw)


def zero_crossings(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Times where x changes sign (linear interpolation between the samples)."""
    s = np.signbit(x)
    i = np.flatnonzero(s[1:] != s[:-1])
    return t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])


def place_wheelsets(sim, q: np.ndarray, y: float, world: int = 0) -> np.ndarray:
    """Move every wheelset of ``world`` in q (from sim.initial_state()) to lateral position y with
    the free roll of the static solve there and the same penetration as the settled centred state."""
    from taichi_wr.geometry import ContactOptions, solve_static  # noqa: PLC0415

    centred = solve_static(sim.model, np.zeros(1), 0.0, ContactOptions(roll=0.0))
    moved = solve_static(sim.model, np.array([y]), 0.0)
    q = q.copy()
    for a in range(4):
        q[world, D.wheelset_dof(a, D.WY)] = y
        q[world, D.wheelset_dof(a, D.WROLL)] = float(moved.roll[0])
        q[world, D.wheelset_dof(a, D.WZ)] += float(moved.dz[0] - centred.dz[0])
    return q


def on_arc(sim, q: np.ndarray) -> np.ndarray:
    """q with the carbody and bogies placed where the suspension is undeflected on a constant arc.

    Simulation.initial_state() centres every body in its own track frame, the static equilibrium on
    tangent track only. On an arc of curvature kappa a body's neighbour d along the route sits
    d^2 kappa / 2 (frame_offset: d^2 (2 kA + kB) / 6) to the inside of its tangent, so the bogies
    centred on their frames are that far inside the carbody's tangent line: centred bodies deflect the
    secondary by lc^2 kappa / 2 (96 mm at R = 400 m: the bump stops) and the primary by
    lw^2 kappa / 2 (2 mm). Here: bogies at lw^2 kappa / 2, carbody at (lc^2 + lw^2) kappa / 2 to
    the inside, resolved on the canted axes (y: e cos phi, z: -e sin phi, as frame_offset).
    """
    vp = sim.vp[0]
    from taichi_wr.vehicle import params as VP  # noqa: PLC0415

    lc, lw = float(vp[VP.P_LC]), float(vp[VP.P_LW])
    s = sim.start
    kappa, phi = float(sim.route.curvature(s)), float(sim.route.cant_angle(s))
    q = q.copy()
    e_bogie = 0.5 * lw * lw * kappa
    e_car = 0.5 * lc * lc * kappa + e_bogie
    for base, e in ((0, e_car), (D.BOGIE_BASE[0], e_bogie), (D.BOGIE_BASE[1], e_bogie)):
        q[:, base + D.DY] += e * math.cos(phi)
        q[:, base + D.DZ] -= e * math.sin(phi)
    return q


def on_launch(monkeypatch, launch_no: int, action):
    """Call ``action(simulation)`` before the ``launch_no``-th stepping launch (launches of 0 steps
    do not count)."""
    from taichi_wr.sim.simulate import Simulation  # noqa: PLC0415

    original = Simulation.launch
    calls = {"n": 0}

    def launch(self, n_steps):
        if n_steps > 0:
            calls["n"] += 1
            if calls["n"] == launch_no:
                action(self)
        return original(self, n_steps)

    monkeypatch.setattr(Simulation, "launch", launch)

"""Seeded builders of the contact models the geometry tests share (profiles from tests/data)."""

from __future__ import annotations

import functools

import numpy as np

from taichi_wr.layout import TrackLayout, build_contact_model
from taichi_wr.profiles import Profile, read_profile, read_xy

from conftest import DATA

#: Manchester benchmark A-2.2 layout: S1002 on UIC60 already canted 1:40 (CONTACT .inp files).
MANCHESTER = TrackLayout(gauge=1.435, gauge_depth=0.014, rail_cant=None, flange_back=1.360, tape_offset=0.070,
                         r0_left=0.460, r0_right=0.460)
#: Chinese EMU layout: LMA on 60E1 at 1:40, gauge at 16 mm, rolling circles 1493 mm apart.
CHINESE = TrackLayout(gauge=1.435, gauge_depth=0.016, rail_cant=None, flange_back=1.353, tape_offset=0.070,
                      r0_left=0.430, r0_right=0.430)


@functools.lru_cache(maxsize=None)
def profile(name: str) -> Profile:
    if name == "LMA":
        return read_xy(DATA / "LMA.txt", kind="wheel", units="mm", flange_side="negative", z_up=False)
    return read_profile(DATA / name)


@functools.lru_cache(maxsize=None)
def manchester_model(n_points: int = 2400):
    w, r = profile("MBench_S1002_v3.prw"), profile("MBench_UIC60_v3.prr")
    return build_contact_model(w, w, r, r, MANCHESTER, n_points=n_points)


@functools.lru_cache(maxsize=None)
def lma_model(n_points: int = 1500):
    # 60E1 (UIC60) at 1:40 stands in for CHN60 (paper); the Manchester file is already canted.
    w, r = profile("LMA"), profile("MBench_UIC60_v3.prr")
    return build_contact_model(w, w, r, r, CHINESE, n_points=n_points)


@functools.lru_cache(maxsize=None)
def worn_model(n_points: int = 1500):
    # The measured rail turns back at both ends (gauge-face undercut, field-side flank): cut them.
    # The worn wheel's origin is its flange back (tape offset 0).
    w, r = profile("worn_high_mileage.prw"), read_profile(DATA / "site_b_hr.prr", bounds=(-35.6, 35.4))
    return build_contact_model(w, w, r, r, TrackLayout(rail_cant=None, tape_offset=0.0), n_points=n_points)


def cone_wheel(conicity: float, name="cone") -> Profile:
    """A conical tread (h = -conicity * u, larger radius toward the flange) with a flange (canonical)."""
    u = np.linspace(-0.045, 0.060, 1051)
    h = -conicity * u + np.where(u < -0.030, 0.5 * 40.0 * (u + 0.030) ** 2, 0.0)
    return Profile(kind="wheel", u=u, h=h, source=name, lateral_sign=1.0, name=name)


def knife_edge_rail(radius: float = 0.001, name="knife") -> Profile:
    """A very narrow crowned rail: a circular crown of small radius (canonical, h up)."""
    u = np.linspace(-0.9 * radius, 0.9 * radius, 401)
    h = np.sqrt(radius**2 - u**2) - radius
    return Profile(kind="rail", u=u, h=h, source=name, lateral_sign=1.0, name=name)


def random_poses(n: int, seed: int = 0, y_max=0.010, yaw_max=0.020):
    rng = np.random.default_rng(seed)
    return rng.uniform(-y_max, y_max, n), rng.uniform(-yaw_max, yaw_max, n)

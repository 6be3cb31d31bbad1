"""Envelope test of the contact geometry and the at-pose forces (issue 13).

Random poses over (and beyond) the operating envelope, on random pairs of the shipped profiles
(new and worn wheels and rails, and left/right-asymmetric pairs):

* static solve: lateral shift up to +-60 mm (well beyond flange contact, which starts at about
  +-7 mm), yaw up to +-50 mrad;
* forces at a pose: (a) the operating envelope: the static contact pose at y up to +-12 mm with its
  roll changed by up to +-1 mrad, the wheelset lowered by up to 0.3 mm or lifted by up to 1 mm,
  the track displaced by up to +-5 mm (gauge and cross level by up to 0.5 / 0.1 mm, rail roll up
  to 2 mrad), any speed, creep and curving rates; (b) the inputs' limits: |y| up to 90 mm (no rail below), roll at +-0.19 rad, rails displaced at their limits.

Properties: no NaN/inf in any output; a failed static pose ("flange climb": no bracket for the roll
iteration; no rail below) is a status with no contact reported, not numbers; at a pose, a wheel
without contact has zero forces and a positive (or no-rail) distance; in the operating envelope
the forces stay physical (< 10 MN); the Taichi kernels and the NumPy references agree on a
subsample. CI: 2 400 static + 2 400 at-pose poses; TAICHI_WR_FUZZ=long: 1e5 of each.
"""

from __future__ import annotations

import functools
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest

from taichi_wr import types as T
from taichi_wr.forces import forces_at_pose
from taichi_wr.geometry import solve_static
from taichi_wr.layout import TrackLayout, build_contact_model
from taichi_wr.profiles import ProfileWarning, read_profile

from conftest import fuzz_long

pytestmark = pytest.mark.fuzz

PROFILES = Path(__file__).resolve().parent.parent / "profiles"
N_STATIC = 100_000 if fuzz_long() else 2_400
N_NUMPY = 2_000 if fuzz_long() else 140  # NumPy reference subsample (about 10 ms per pose)
#: Wheels: (file, reader options, tape offset [m]: where the file's origin sits from the flange back).
WHEELS = {
    "S1002": ("MBench_S1002_v3.prw", {}, 0.070),
    "LMA": ("LMA_reconstructed.txt", {"kind": "wheel", "z_up": False}, 0.070),
    "LMA_hollow_worn": ("LMA_hollow_worn.txt", {"kind": "wheel", "z_up": False}, 0.070),
    "worn_high_mileage": ("worn_high_mileage.prw", {}, 0.0),
}
#: Rails: (file, reader options, rail cant (None: canted in the file)).
RAILS = {
    "UIC60": ("MBench_UIC60_v3.prr", {}, None),
    "site_b_worn": ("site_b_hr.prr", {"bounds": (-35.6, 35.4)}, None),
    "uic60_true": ("uic60_true.prr", {"trim": True}, 1 / 40),
}
#: (wheel left, wheel right, rail left, rail right): every symmetric pair and two asymmetric ones.
PAIRS = [(w, w, r, r) for w in WHEELS for r in RAILS] + [
    ("LMA", "LMA_hollow_worn", "UIC60", "site_b_worn"),
    ("S1002", "LMA_hollow_worn", "site_b_worn", "UIC60"),
]
STATUSES = {int(T.Status.OK), int(T.Status.NO_BRACKET), int(T.Status.NOT_CONVERGED), int(T.Status.NO_CONTACT)}
BIG = T.BIG


@functools.lru_cache(maxsize=None)
def _profile(table: str, name: str):
    file, opts, _ = (WHEELS if table == "w" else RAILS)[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ProfileWarning)  # the trimmed rail says so
        return read_profile(PROFILES / file, **opts)


@functools.lru_cache(maxsize=None)
def _model(pair):
    wl, wr, rl, rr = pair
    if RAILS[rl][2] != RAILS[rr][2] or WHEELS[wl][2] != WHEELS[wr][2]:
        raise AssertionError("asymmetric pairs must share cant and tape offset")
    layout = TrackLayout(rail_cant=RAILS[rl][2], tape_offset=WHEELS[wl][2])
    return build_contact_model(_profile("w", wl), _profile("w", wr), _profile("r", rl), _profile("r", rr), layout,
                               n_points=400)


def _seed(pair) -> int:
    """A seed fixed per pair (not hash(): that changes from process to process)."""
    return zlib.crc32("-".join(pair).encode())


def _per_pair(n_total: int) -> int:
    return max(1, -(-n_total // len(PAIRS)))


def _assert_static_result(res, label):
    for name in ("roll", "dz", "residual", "iterations"):
        assert np.all(np.isfinite(getattr(res, name))), f"{label}: non-finite {name}"
    # dmin's documented "no rail below" sentinel is +inf (StaticContactResult): allowed on unsolved poses only
    inf = ~np.isfinite(res.dmin)
    assert np.all(res.dmin[inf] == np.inf), f"{label}: NaN or -inf dmin"
    assert np.all(res.status[inf.any(axis=1)] != int(T.Status.OK)), f"{label}: no rail below a solved pose"
    for name, arr in res.contact.items():
        assert np.all(np.isfinite(arr)), f"{label}: non-finite contact {name}"
    assert set(np.unique(res.status).tolist()) <= STATUSES, label
    failed = res.status != int(T.Status.OK)
    # a pose without a solution is a state in the output: no roll, dz or contact is written for it
    unsolved = {int(T.Status.NO_BRACKET), int(T.Status.NO_CONTACT)}
    for row in res.rows():
        if int(res.status[row["pose"]]) in unsolved:
            assert row["roll_rad"] == row["dz_mm"] == row["contact_angle_rad"] == "" and row["n_contacts"] == 0, row
    ok = ~failed
    assert np.all(res.n_contacts[ok] >= 1), f"{label}: a solved pose without contact on a side"
    angle = res.contact["contact_angle"][res.valid]
    assert np.all(np.abs(angle) < np.pi / 2), label
    assert np.all(res.contact["rolling_radius"][res.valid] > 0.3), label


@pytest.mark.parametrize("pair", PAIRS, ids=lambda p: "-".join(dict.fromkeys(p)))
def test_static_envelope(pair):
    n = _per_pair(N_STATIC)
    rng = np.random.default_rng(_seed(pair))
    y = rng.uniform(-0.060, 0.060, n)
    yaw = rng.uniform(-0.050, 0.050, n)
    model = _model(pair)
    res = solve_static(model, y, yaw)
    _assert_static_result(res, pair)
    # Beyond flange contact the roll iteration has no bracket: that is the flange-climb state.
    far = np.abs(y) > 0.045
    near = np.abs(y) < 0.005
    # near the centre the wheelset is solved; the roll iteration may stop short of eps_t on worn
    # pairs at large yaw ("did not converge": a state, the best roll kept; worn_high_mileage on
    # uic60_true at y = -2.8 mm, yaw = -49.5 mrad in the long profile): rare, never "no solution"
    assert np.all(np.isin(res.status[near], [int(T.Status.OK), int(T.Status.NOT_CONVERGED)])), pair
    assert np.mean(res.status[near] != int(T.Status.OK)) < 0.01, pair
    if far.any():
        share = np.mean(res.status[far] != int(T.Status.OK))
        print(f"{pair}: {n} poses, not solved (flange climb) at |y| > 45 mm: {share:.0%}, "
              f"flange contact (angle > 60 deg) at |y| < 45 mm: "
              f"{np.mean((res.c1_field('contact_angle')[~far] > np.radians(60)).any(axis=1)):.0%}")
    k = min(n, max(2, N_NUMPY // len(PAIRS)))
    ref = solve_static(model, y[:k], yaw[:k], backend="numpy")
    np.testing.assert_array_equal(ref.status, res.status[:k])
    np.testing.assert_array_equal(ref.n_contacts, res.n_contacts[:k])
    np.testing.assert_allclose(ref.roll, res.roll[:k], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref.dz, res.dz[:k], rtol=0, atol=1e-12)
    for name in ("wheel_u", "rail_q", "contact_angle", "rolling_radius"):
        np.testing.assert_allclose(ref.contact[name][ref.valid], res.contact[name][:k][res.valid[:k]], rtol=0,
                                   atol=1e-9, err_msg=name)


def _motion(rng, n):
    motion = np.zeros((n, T.MOT_NCOL))
    motion[:, T.MOT_SPEED] = rng.uniform(0.0, 100.0, n)
    motion[:, T.MOT_SPIN] = motion[:, T.MOT_SPEED] / 0.46 * rng.uniform(0.95, 1.05, n)
    for c in (T.MOT_VY, T.MOT_VZ, T.MOT_ROLL_RATE, T.MOT_YAW_RATE):
        motion[:, c] = rng.uniform(-1.0, 1.0, n)
    motion[:, T.MOT_CURVATURE] = rng.uniform(-1 / 150, 1 / 150, n)
    motion[:, T.MOT_FRAME_ROLL_RATE] = rng.uniform(-0.1, 0.1, n)
    return motion


def _envelope_inputs(model, rng, n):
    """Poses around the static contact pose: the operating envelope (a)."""
    y = rng.uniform(-0.012, 0.012, n)
    yaw = rng.uniform(-0.050, 0.050, n)
    st = solve_static(model, y, yaw)
    ok = st.status == int(T.Status.OK)
    if not ok.all():  # a state (e.g. "did not converge" on a worn pair): reported, and left out here
        print(f"static solve not ok at y = {y[~ok].tolist()} m, yaw = {yaw[~ok].tolist()} rad: {st.status[~ok].tolist()}")
    assert ok.mean() > 0.95
    y, yaw = y[ok], yaw[ok]
    st = solve_static(model, y, yaw)
    n = len(y)
    rails = np.zeros((n, 2, T.RAIL_STATE_NCOL))
    # the track under the wheelset moves by up to 5 mm, the two rails relative to each other by up to
    # 0.5 mm laterally (gauge) and 0.1 mm vertically (cross level), each rail rolls by up to 2 mrad
    rails[:, :, T.RAIL_DY] = rng.uniform(-0.005, 0.005, (n, 1)) + rng.uniform(-2.5e-4, 2.5e-4, (n, 2))
    rails[:, :, T.RAIL_DZ] = rng.uniform(-0.005, 0.005, (n, 1)) + rng.uniform(-5e-5, 5e-5, (n, 2))
    rails[:, :, T.RAIL_ROLL] = rng.uniform(-0.002, 0.002, (n, 2))
    rails[:, :, 3:] = rng.uniform(-0.5, 0.5, (n, 2, 3))
    # lowered by up to 0.3 mm into / lifted by up to 1 mm off the rails, which moved with their mean
    dz = st.dz + rails[:, :, T.RAIL_DZ].mean(axis=1) - rng.uniform(-1e-3, 3e-4, n)
    roll = st.roll + rng.uniform(-0.001, 0.001, n)
    pose = np.stack([y + rails[:, :, T.RAIL_DY].mean(axis=1), dz, roll, yaw], axis=1)
    return pose, _motion(rng, n), rails


def _limit_inputs(rng, n):
    """The inputs' limits (b): far lateral shifts, extreme roll, rails displaced at their limits."""
    pose = np.stack([rng.uniform(-0.09, 0.09, n), rng.uniform(-0.003, 0.003, n),
                     rng.choice([-0.19, 0.19], n) * rng.uniform(0.9, 1.0, n), rng.uniform(-0.05, 0.05, n)], axis=1)
    rails = np.zeros((n, 2, T.RAIL_STATE_NCOL))
    rails[:, :, T.RAIL_DY] = rng.uniform(-0.045, 0.045, (n, 2))
    rails[:, :, T.RAIL_DZ] = rng.uniform(-0.045, 0.045, (n, 2))
    rails[:, :, T.RAIL_ROLL] = rng.uniform(-0.095, 0.095, (n, 2))
    rails[:, :, 3:] = rng.uniform(-1.0, 1.0, (n, 2, 3))
    return pose, _motion(rng, n), rails


def _assert_forces(f, label, *, physical: bool):
    for name in ("contact", "side", "wheel", "wheelset"):
        assert np.all(np.isfinite(getattr(f, name))), f"{label}: non-finite {name}"
    ncont = f.side[:, :, T.S_NCONT]
    dmin = f.side[:, :, T.S_DMIN]
    none = ncont == 0
    # no contact: a state (lifted: dmin > 0; no rail below: dmin = BIG), with zero forces
    assert np.all(dmin[none] > 0.0), label
    assert np.all(f.wheel[none][:, [T.W_FY, T.W_FZ]] == 0.0), label
    assert np.all(dmin[~none] <= 0.0), label
    normal = f.contact[..., T.C_NORMAL_FORCE]
    slots = np.arange(T.MAX_CONTACTS)[None, None, :] < ncont[..., None]
    assert np.all(normal[slots] >= 0.0) and np.all(normal[~slots] == 0.0), label
    conformal = ((f.contact[..., T.C_CONFORMAL] != 0.0) & slots).any(axis=2)
    if physical:  # conformal contacts included (test_conformal_contact_force_is_physical)
        assert np.all(np.abs(f.wheel[:, :, [T.W_FY, T.W_FZ]]) < 1e7), f"{label}: a force above 10 MN in the envelope"
    return {"no_contact": float(np.mean(none)), "no_rail": float(np.mean(dmin >= 0.5 * BIG)),
            "conformal": float(np.mean(conformal)), "max_N": float(normal.max(initial=0.0))}


@pytest.mark.parametrize("pair", PAIRS, ids=lambda p: "-".join(dict.fromkeys(p)))
def test_forces_envelope(pair):
    n = _per_pair(N_STATIC)
    rng = np.random.default_rng(_seed(pair) + 1)
    model = _model(pair)
    env = _envelope_inputs(model, rng, n // 2)
    lim = _limit_inputs(rng, n - n // 2)
    stats = {}
    for label, (pose, motion, rails), physical in (("envelope", env, True), ("limits", lim, False)):
        f = forces_at_pose(model, pose, motion, rails)
        stats[label] = _assert_forces(f, f"{pair} {label}", physical=physical)
        k = min(len(pose), max(2, N_NUMPY // len(PAIRS) // 2))
        # no invalid operation on the way, at the inputs' limits too (test_reference_sqrt_at_the_limits)
        with np.errstate(invalid="raise"):
            ref = forces_at_pose(model, pose[:k], motion[:k], rails[:k], backend="numpy")
        np.testing.assert_array_equal(ref.side[:, :, T.S_NCONT], f.side[:k, :, T.S_NCONT])
        for name in ("side", "wheel", "wheelset"):
            a, b = getattr(f, name)[:k], getattr(ref, name)
            scale = max(1.0, float(np.abs(b[np.abs(b) < 0.5 * BIG]).max(initial=0.0)))
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * scale, err_msg=f"{pair} {label} {name}")
    assert stats["limits"]["no_rail"] > 0.0  # the far shifts do reach "no rail below"
    print(pair, stats)


def test_unsolved_static_pose_reports_no_contact_in_memory():
    """Was a strict xfail: a pose without a solution kept C1 valid in StaticContactResult."""
    model = _model(("S1002", "S1002", "UIC60", "UIC60"))
    for backend in ("taichi", "numpy"):
        res = solve_static(model, np.array([0.055]), 0.0, backend=backend)
        assert int(res.status[0]) == int(T.Status.NO_BRACKET)
        assert not res.valid[0].any() and np.all(res.n_contacts[0] == 0) and np.all(res.c1[0] == -1)
        assert np.all(res.c1_field("rolling_radius")[0] == 0.0) and not res.overflow[0].any()


def test_conformal_contact_force_is_physical():
    """Found by this test before main's 3d83cc5 (Hertz lateral curvature from the overlap region): the
    hollow-worn LMA tread on the worn site-B rail at a 0.41 mm normal approach was taken as conformal
    (wheel curvature -62 1/m against +9 1/m), with a 0.55 m long "ellipse" and 9.7 MN. Now 0.58 MN."""
    model = _model(("LMA_hollow_worn", "LMA_hollow_worn", "site_b_worn", "site_b_worn"))
    pose = np.array([[-0.013842425404009602, 0.0062229586146765915, -0.012430696667386547, 0.006283701586689706]])
    rails = np.array([[[-0.0019347278582947515, -0.0022226769005082234, 0.0018203781526627103, 0.2661628855517749,
                        0.2966833977446439, -0.0665874960689512],
                       [-0.001979858271267626, -0.0022430153714764135, 0.0017778199900039698, 0.03944876084904436,
                        0.33059597096565196, 0.4535434127495209]]])
    motion = np.zeros((1, T.MOT_NCOL))
    motion[0, T.MOT_SPEED], motion[0, T.MOT_SPIN] = 27.8, 27.8 / 0.46
    f = forces_at_pose(model, pose, motion, rails)
    assert f.contact[0, 0, 0, T.C_NORMAL_APPROACH] < 5e-4
    assert f.contact[0, 0, 0, T.C_NORMAL_FORCE] < 2e6  # 0.4 mm on a new profile gives about 1 MN by Hertz
    assert f.contact[0, 0, 0, T.C_SEMI_A] < 0.05  # a contact patch, not a 1 m "ellipse"


def test_reference_sqrt_at_the_limits():
    """Was a strict xfail: a contact angle past 90 deg on a rolled rail gave the overlap-curvature
    parabola a negative coefficient, whose width the reference took the square root of."""
    model = _model(("LMA", "LMA", "uic60_true", "uic60_true"))
    pose = np.array([[-0.040373163815852285, 0.002436925157820624, 0.17110138082940776, -0.0465030268439465]])
    motion = np.array([[3.174042556158674, -0.46853781533760763, 0.7555664290460253, -0.863802803705503,
                        -0.3648953351066444, 6.863906823555269, 0.0038355357969727588, -0.005894846302879106]])
    rails = np.array([[[0.031339546832580195, -0.03596375452388833, -0.06245545045141068, -0.7388095265308616,
                        0.21276330037058733, 0.19198648337429325],
                       [0.0433508702351236, 0.02692798787997369, 0.09494404821099023, -0.9471171764408277,
                        0.959112098837263, 0.8167910691200655]]])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        forces_at_pose(model, pose, motion, rails, backend="numpy")


# Issue 12's envelope defects. Each wheel's dmin was the parabola through its discrete minimum:
# where the minimum moved to the next wheel point on a steep flank that value jumped (by up to
# 13 um), the roll iteration's bracket closed on the jump ("did not converge"), and a second
# minimum's parabola could lie below it (a contact gap below zero). The vertex is now polished by
# the gap of the interpolated wheel point (the reported point) and the lowest-parabola minimum is
# polished too (docs/geometry.md, "Refined minima").

#: Poses that did not converge before (pair, y [m], yaw [rad]), with the residual they stopped at.
NOT_CONVERGED_BEFORE = [
    (("LMA",) * 2 + ("UIC60",) * 2, -0.014547029926244077, 0.0024369582935294468),  # 0.7 um
    (("LMA",) * 2 + ("site_b_worn",) * 2, -0.010490113705631306, -0.035974132859754586),  # 0.94 um
    (("LMA",) * 2 + ("uic60_true",) * 2, -0.011705402206799578, 0.026572118931978667),  # 0.36 um
    (("LMA_hollow_worn",) * 2 + ("UIC60",) * 2, 0.0008054442678347568, 0.006393644164504962),  # 7 nm
    (("LMA_hollow_worn",) * 2 + ("site_b_worn",) * 2, 0.010771109051554581, -0.007421531820549186),  # 0.16 um
    (("worn_high_mileage",) * 2 + ("UIC60",) * 2, -0.01172842489598886, -0.04077602466840366),  # 3.5 um
    (("worn_high_mileage",) * 2 + ("site_b_worn",) * 2, 0.012264830166290937, -0.04710838951671801),  # 4.5 um
    (("worn_high_mileage",) * 2 + ("uic60_true",) * 2, 0.026629625241770864, -0.03962559053329504),  # 3.6 um
    (("worn_high_mileage",) * 2 + ("uic60_true",) * 2, -0.007175869415139216, 0.047286261608389085),  # 0.84 um
]

#: Poses with a contact gap below zero before (pair, y [m], yaw [rad]), with that gap.
NEGATIVE_GAP_BEFORE = [
    (("worn_high_mileage",) * 2 + ("UIC60",) * 2, -0.00714697011430325, 0.043618141335400526),  # -7.4 um
    (("LMA",) * 2 + ("site_b_worn",) * 2, -0.006031839562235117, 0.003403488434307045),  # -1.45 um
    (("worn_high_mileage",) * 2 + ("uic60_true",) * 2, -0.006160185574860463, -0.005873985350574928),  # -0.36 um
]

N_FLANK = 6_000 if fuzz_long() else 400  # per pair


@pytest.mark.parametrize("backend", ["taichi", "numpy"])
def test_roll_iteration_converged_where_it_did_not(backend):
    for pair, y, yaw in NOT_CONVERGED_BEFORE:
        res = solve_static(_model(pair), np.array([y]), np.array([yaw]), backend=backend)
        assert int(res.status[0]) == int(T.Status.OK), (pair, y, yaw, res.residual[0])
        assert res.residual[0] <= 1e-9


@pytest.mark.parametrize("pair", PAIRS, ids=lambda p: "-".join(dict.fromkeys(p)))
def test_roll_iteration_converges_on_flanks(pair):
    """A seeded sample of the region where the adversarial try found its 22 poses (|y| 10-40 mm,
    every yaw): no pose stops short of eps_t, and the roll iteration stays short."""
    rng = np.random.default_rng(_seed(pair) + 2)
    y = rng.choice([-1.0, 1.0], N_FLANK) * rng.uniform(0.010, 0.040, N_FLANK)
    yaw = rng.uniform(-0.050, 0.050, N_FLANK)
    res = solve_static(_model(pair), y, yaw)
    assert not np.any(res.status == int(T.Status.NOT_CONVERGED)), (y[res.status == 2], yaw[res.status == 2])
    solved = res.status == int(T.Status.OK)
    assert np.all(res.residual[solved] <= 1e-9)


def _gaps_of_solved(res):
    solved = (res.status == int(T.Status.OK))[:, None, None] & res.valid
    return res.contact["gap"][solved], res.c1_field("gap")[res.status == int(T.Status.OK)]


def test_contact_gaps_are_not_below_zero():
    """Every static contact's gap is >= -GAP_TOLERANCE; C1 (the deepest) is at most zero (rounding)."""
    from taichi_wr.geometry._common import GAP_TOLERANCE  # noqa: PLC0415

    for pair, y, yaw in NEGATIVE_GAP_BEFORE:
        for backend in ("taichi", "numpy"):
            gaps, c1 = _gaps_of_solved(solve_static(_model(pair), np.array([y]), np.array([yaw]), backend=backend))
            assert gaps.min() >= -GAP_TOLERANCE and np.all(c1 < 1e-15), (pair, backend, gaps)
    worst = 0.0
    for pair in PAIRS:
        rng = np.random.default_rng(_seed(pair) + 3)
        res = solve_static(_model(pair), rng.uniform(-0.045, 0.045, N_FLANK), rng.uniform(-0.05, 0.05, N_FLANK))
        gaps, c1 = _gaps_of_solved(res)
        assert np.all(c1 < 1e-15), pair
        worst = min(worst, gaps.min())
        assert gaps.min() >= -GAP_TOLERANCE, (pair, gaps.min())
    print(f"least contact gap: {worst * 1e6:.3g} um (tolerance {GAP_TOLERANCE * 1e6:.3g} um)")


def _reported_point_overlap(model, res, rails):
    """(B, 2, C) the vertical overlap of each reported contact point [m], from its track-frame
    wheel point (C_Y, C_Z) and the rail below it evaluated again (NaN in empty slots)."""
    from taichi_wr.geometry.reference import RolledRail, _Side, rail_lookup  # noqa: PLC0415

    out = np.full(res.valid.shape, np.nan)
    for k in range(2):
        side = _Side(model, 0, k)
        for b, c in zip(*np.nonzero(res.valid[:, k])):
            dy, dz, roll = rails[b, k, T.RAIL_DY], rails[b, k, T.RAIL_DZ], rails[b, k, T.RAIL_ROLL]
            q = np.asarray(side.sign * (res.contact["y"][b, k, c] - dy))
            zw = np.asarray(res.contact["z"][b, k, c])
            if roll == 0.0:
                gap = zw - (rail_lookup(side.table, side.grid, q)[0] + dz)
            else:
                gap = RolledRail(side, dy, dz, roll).gap(side, q, zw - dz)[0]
            out[b, k, c] = -gap
    return out


@pytest.mark.parametrize("pair", PAIRS, ids=lambda p: "-".join(dict.fromkeys(p)))
def test_at_pose_overlap_is_that_of_the_reported_point(pair):
    """At a pose the penetration (dmin < 0) and every contact's vertical overlap are the overlap of
    the reported contact point itself (before: up to 0.25 mm apart at deep poses on steep flanks,
    0.055 mm in the operating envelope). Operating envelope and the inputs' limits."""
    from taichi_wr.geometry import solve_at_pose  # noqa: PLC0415

    model = _model(pair)
    rng = np.random.default_rng(_seed(pair) + 4)
    n = max(20, N_FLANK // 4)
    for label, (pose, _, rails) in (("envelope", _envelope_inputs(model, rng, n)), ("limits", _limit_inputs(rng, n))):
        for backend in ("taichi", "numpy") if label == "envelope" else ("taichi",):
            k = len(pose) if backend == "taichi" else min(len(pose), 10)
            res = solve_at_pose(model, pose[:k, 0], pose[:k, 1], pose[:k, 2], pose[:k, 3], rails[:k, :, T.RAIL_DY],
                                rails[:k, :, T.RAIL_DZ], rail_roll=rails[:k, :, T.RAIL_ROLL], backend=backend)
            point = _reported_point_overlap(model, res, rails[:k])
            err = np.abs(np.where(res.valid, point - res.vertical_overlap, 0.0))
            scale = np.maximum(1.0, np.abs(np.where(res.valid, point, 0.0)) / 1e-3)  # relative at overlaps > 1 mm
            assert np.all(err <= 1e-12 * scale), (label, backend, err.max())
            c1 = res.c1_field("gap")
            assert np.all(np.abs(c1[res.n_contacts > 0]) < 1e-15)
            touching = res.n_contacts > 0  # the wheel's penetration -dmin is C1's point overlap
            at_c1 = np.take_along_axis(point, np.clip(res.c1, 0, None)[..., None], axis=2)[..., 0]
            np.testing.assert_allclose(-res.dmin[touching], at_c1[touching], rtol=1e-12, atol=1e-15)

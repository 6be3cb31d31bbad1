"""Forces at a pose (geometry -> Hertz -> Kalker/SHE -> wheelset resultants): Taichi vs NumPy, physics.

Verification: the kernel against the NumPy reference on random poses including flange and two-point
contact; the model is uploaded once; the rail roll reproduces a rigidly rotated rail profile;
closed-form checks of the resultants (static equilibrium of the normal forces, pure rolling).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from taichi_wr.errors import ConfigError
from taichi_wr.forces import ForceEvaluator, forces_at_pose
from taichi_wr.geometry import ContactOptions, solve_at_pose, solve_static
from taichi_wr.layout import GRID_PIVOT_Q, GRID_PIVOT_Z, RailPlacement, _rail_table, _table_max_height
from taichi_wr.mechanics import ContactParameters
from taichi_wr import _runtime, types
from taichi_wr.types import (
    C_NCOL,
    FORCE_FIELDS,
    MOT_NCOL,
    MOT_SPEED,
    MOT_SPIN,
    RAIL_STATE_NCOL,
    W_FY,
    W_FZ,
)

from geometry_cases import lma_model, manchester_model, random_poses, worn_model

#: Same f64 operations in both backends, in the same order per contact; sums over contacts and
#: wheels in the same order. LLVM may contract a*b+c into an FMA, and the Hertz/Kalker steps amplify
#: last-bit differences of the contact angle and curvatures by at most ~1e3: 1e-10 relative is the
#: issue's bound, with a floor of 1e-6 N (or N m, or the creepage's 1e-12) for values that are zero.
_REL = 1e-10


def _random_case(model, n, seed, *, pen_max=1.2e-4, yaw_max=0.02, y_max=0.011):
    """Poses near contact (static solution lowered by a random approach), random motion and rails."""
    rng = np.random.default_rng(seed)
    y, yaw = random_poses(n, seed=seed, y_max=y_max, yaw_max=yaw_max)
    st = solve_static(model, y, yaw)
    pose = np.stack([y, st.dz - rng.uniform(1e-6, pen_max, n), st.roll + rng.normal(0, 2e-4, n), yaw], axis=1)
    speed = rng.choice([27.8, -22.2, 0.05], n)  # forward, backward, near standstill (V_ref floor)
    motion = np.zeros((n, MOT_NCOL))
    motion[:, MOT_SPEED] = speed
    motion[:, MOT_SPIN] = speed / model.layout.r0_mean * (1 + rng.normal(0, 1e-3, n))
    motion[:, 1:5] = rng.normal(0, [0.05, 0.01, 0.02, 0.02], (n, 4))
    motion[:, 6] = rng.choice([0.0, 1 / 400, -1 / 600], n)
    motion[:, 7] = rng.normal(0, 1e-3, n)
    rails = np.zeros((n, 2, RAIL_STATE_NCOL))
    rails[:, :, :2] = rng.normal(0, 2e-4, (n, 2, 2))
    rails[:, :, 2] = rng.normal(0, 2e-3, (n, 2))
    rails[:, :, 3:] = rng.normal(0, 0.02, (n, 2, 3))
    return pose, motion, rails


def _assert_same(a, b, label):
    np.testing.assert_array_equal(a.side[:, :, types.S_NCONT], b.side[:, :, types.S_NCONT], err_msg=f"{label}: counts")
    np.testing.assert_array_equal(a.side[:, :, types.S_C1], b.side[:, :, types.S_C1], err_msg=f"{label}: C1 slots")
    valid = a.valid
    for name, col in {**types.CONTACT_FIELDS, **FORCE_FIELDS}.items():
        x, y = a.contact[..., col][valid], b.contact[..., col][valid]
        floor = 1e-12 if name.startswith(("creepage", "spin")) or col < C_NCOL + 2 else 1e-6
        np.testing.assert_allclose(x, y, rtol=_REL, atol=floor, err_msg=f"{label}: contact field {name}")
    np.testing.assert_allclose(a.wheel, b.wheel, rtol=_REL, atol=1e-6, err_msg=f"{label}: per-wheel resultants")
    np.testing.assert_allclose(a.wheelset, b.wheelset, rtol=_REL, atol=1e-6, err_msg=f"{label}: wheelset resultants")


@pytest.mark.parametrize("single_point", [False, True])
@pytest.mark.parametrize("case", ["manchester", "lma", "worn"])
def test_forces_at_pose_taichi_matches_numpy(case, single_point):
    model = {"manchester": lambda: manchester_model(600), "lma": lambda: lma_model(600), "worn": lambda: worn_model()}[case]()
    pose, motion, rails = _random_case(model, 24, seed=11 + len(case), y_max=0.0135 if case == "lma" else 0.011)
    a = forces_at_pose(model, pose, motion, rails, single_point=single_point)
    b = forces_at_pose(model, pose, motion, rails, single_point=single_point, backend="numpy")
    _assert_same(a, b, f"{case} single_point={single_point}")
    assert a.n_contacts.sum() > 24, "the random poses must mostly be in contact"
    if not single_point and case == "worn":  # the new profiles are two-point only in narrow windows
        assert (a.n_contacts >= 2).any(), "some multi-point contact expected on the worn pair"
    flange = np.abs(a.field("contact_angle")) > 0.5
    assert flange.any(), "flange contacts must be among the random poses"
    for arr in (a.contact, a.wheel, a.wheelset):
        assert np.all(np.isfinite(arr))


def test_forces_two_point_flange_contact_and_g_law():
    """The S1002/UIC60 tread-to-flange-root transition (two contacts on one wheel) and both normal laws."""
    model = manchester_model(1200)
    y = np.array([0.0046, 0.0048, -0.0047, 0.0062])
    st = solve_static(model, y, 0.0)
    pose = np.stack([y, st.dz - 6e-5, st.roll, np.zeros(4)], axis=1)
    motion = np.zeros((4, MOT_NCOL))
    motion[:, MOT_SPEED] = 27.8
    motion[:, MOT_SPIN] = 27.8 / 0.46
    for law in ("hertz", "g-worn", "g-conical"):
        a = forces_at_pose(model, pose, motion, normal_law=law)
        b = forces_at_pose(model, pose, motion, normal_law=law, backend="numpy")
        _assert_same(a, b, law)
        assert (a.n_contacts >= 2).any(), "two-point contact expected at the flange-root transition"
        assert (a.field("normal_force")[a.valid] > 0).all()


def test_g_law_force_inverts_the_papers_penetration():
    """Eq 16-17: a contact at normal approach G N^(2/3) carries N (worn-tread constants)."""
    model = lma_model(600)
    st = solve_static(model, np.array([0.001]), 0.0)
    g = 3.68e-8 * 0.43 ** -0.115
    target = 70e3
    approach = g * target ** (2 / 3)
    c1 = st.c1_field("contact_angle")[0]
    pose = np.array([[0.001, st.dz[0] - approach / math.cos(c1[0]), st.roll[0], 0.0]])
    motion = np.zeros((1, MOT_NCOL))
    res = forces_at_pose(model, pose, motion, normal_law="g-worn")
    k = 0
    slot = int(res.side[0, k, types.S_C1])
    radius = res.contact[0, k, slot, types.C_RADIUS]
    expected = (res.contact[0, k, slot, types.C_NORMAL_APPROACH] / (3.68e-8 * radius ** -0.115)) ** 1.5
    # Closed form (eq 16-17 at the contact's own radius and approach): round-off only. Against the
    # 70 kN target: the pose's approach was set with r = 0.43 m and the static contact angle, so the
    # actual radius (a few mm off: N ~ r^0.17) and angle make a small difference; 2 % is judged, not
    # a physics bound.
    assert res.contact[0, k, slot, types.C_NORMAL_FORCE] == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(target, rel=0.02)  # radius 0.43 +- a few mm, roll 0


def test_wheel_resultants_are_the_sum_of_the_contact_forces_and_moments():
    model = worn_model()
    pose, motion, rails = _random_case(model, 8, seed=5)
    res = forces_at_pose(model, pose, motion, rails)
    f = res.field("force_x"), res.field("force_y"), res.field("force_z")
    for j, comp in enumerate(f):
        # Sums of the same numbers (order may differ): round-off, with a 1e-6 N floor for wheels
        # without contact.
        np.testing.assert_allclose(res.wheel[:, :, j], comp.sum(axis=2), rtol=1e-12, atol=1e-6)
    np.testing.assert_allclose(res.wheelset, res.wheel.sum(axis=1), rtol=1e-12, atol=1e-6)
    # Y and Q: the lateral and vertical force of each wheel; Q > 0 where a wheel touches.
    touching = res.n_contacts > 0
    assert (res.wheel[:, :, W_FZ][touching] > 0).all()
    assert np.isfinite(res.wheel[:, :, W_FY]).all()


def test_model_is_uploaded_once_for_many_calls():
    """1000 at-pose force calls on one model copy the profile tables to the device once."""
    model = lma_model(600)
    pose, motion, _ = _random_case(model, 4, seed=3)
    before = types.UPLOADS.count
    ev = ForceEvaluator(model, 4)
    first = ev(pose, motion).wheelset.copy()
    for _ in range(999):
        out = ev(pose, motion)
    assert types.UPLOADS.count - before <= 1, "at most the first use of this model uploads its tables"
    np.testing.assert_array_equal(out.wheelset, first)
    # The static solve and the at-pose geometry reuse the same device copy.
    mid = types.UPLOADS.count
    solve_static(model, np.array([0.001]), 0.0)
    solve_at_pose(model, np.array([0.001]), -1e-4, 0.0, 0.0)
    forces_at_pose(model, pose, motion)
    assert types.UPLOADS.count == mid


def test_evaluator_calls_with_new_inputs_match_fresh_calls():
    """A reused evaluator (a prepared launch from its second call on, _runtime.prepare_launch) gives
    bit for bit the one-off call's results as its inputs change, for both rails shapes (1 or B rows)."""
    model = lma_model(600)
    ev = ForceEvaluator(model, 6)
    for seed in range(8):
        pose, motion, rails = _random_case(model, 6, seed=40 + seed)
        if seed % 3 == 1:
            rails = rails[:1]
        got = ev(pose, motion, rails)
        ref = forces_at_pose(model, pose, motion, rails)
        np.testing.assert_array_equal(got.valid, ref.valid, err_msg=f"call {seed}: slots in use")
        # Slots beyond a wheel's contact count keep an earlier call's values (Contacts.valid).
        np.testing.assert_array_equal(got.contact[got.valid], ref.contact[ref.valid], err_msg=f"call {seed}: contacts")
        for name in ("side", "wheel", "wheelset"):
            np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=f"call {seed}: {name}")
    assert len(ev._launch) == 2, "one launch per rails shape"
    assert all(isinstance(launch.prepared, _runtime.PreparedLaunch) for launch in ev._launch.values())


def test_plain_calls_share_a_kept_evaluator_safely_across_threads():
    """forces_at_pose keeps an evaluator per model and options (forces.EVALUATOR_CACHE_SIZE of
    them); calls from several threads take turns on it and each gets its own result arrays."""
    from concurrent.futures import ThreadPoolExecutor

    import taichi_wr.forces as forces_module

    model = lma_model(600)
    cases = [_random_case(model, 4, seed=60 + i) for i in range(6)]
    expected = [forces_at_pose(model, *case).wheelset for case in cases]
    with ThreadPoolExecutor(3) as pool:
        got = list(pool.map(lambda case: forces_at_pose(model, *case).wheelset, cases * 4))
    for i, wheelset in enumerate(got):
        np.testing.assert_array_equal(wheelset, expected[i % len(cases)])
    for eps in np.linspace(0.01, 0.2, forces_module.EVALUATOR_CACHE_SIZE + 3):
        forces_at_pose(model, *cases[0], eps_s=float(eps))
    assert len(types.device_model(model).evaluators) == forces_module.EVALUATOR_CACHE_SIZE


def test_small_at_pose_geometry_calls_reuse_a_prepared_launch():
    """solve_at_pose at B <= SERIAL_MAX keeps buffers and, from the second call with the same
    shapes, a prepared launch: the results equal the large-batch path's (ordinary launches) bit for
    bit as the inputs change."""
    model = lma_model(600)
    y, yaw = random_poses(24, seed=5, y_max=0.011, yaw_max=0.02)
    st = solve_static(model, y, yaw)
    rng = np.random.default_rng(5)
    dz = st.dz - rng.uniform(1e-6, 1e-4, 24)
    dy = rng.normal(0, 5e-4, (24, 2))
    roll = rng.normal(0, 3e-3, (24, 2))
    big = solve_at_pose(model, y, dz, st.roll, yaw, dy, 0.0, rail_roll=roll)  # B = 24: ordinary launch
    for start in range(0, 24, 4):
        part = slice(start, start + 4)
        small = solve_at_pose(model, y[part], dz[part], st.roll[part], yaw[part], dy[part], 0.0, rail_roll=roll[part])
        np.testing.assert_array_equal(small.n_contacts, big.n_contacts[part])
        np.testing.assert_array_equal(small.dmin, big.dmin[part])
        for name in small.contact:
            np.testing.assert_array_equal(small.contact[name], big.contact[name][part], err_msg=name)
        np.testing.assert_array_equal(small.normal_approach, big.normal_approach[part])
    launches = [v for k, v in types.device_model(model).structs.items() if len(k) == 5 and k[0] == "at-pose"]
    assert any(isinstance(slot.launch.prepared, _runtime.PreparedLaunch) for slot in launches)


def test_scan_of_the_points_over_the_rail_table_matches_every_point():
    """At-pose scans evaluate only the wheel points over the (displaced, rolled) rail table
    (geometry._kernels.scan_range); the NumPy reference evaluates every point: the same contacts
    with rails displaced by up to 6 mm and rolled by up to 0.05 rad, flange contact included."""
    model = lma_model(600)
    pose, motion, rails = _random_case(model, 32, seed=77)
    rng = np.random.default_rng(77)
    rails[:, :, 0] = rng.uniform(-0.006, 0.006, (32, 2))
    rails[:, :, 2] = rng.uniform(-0.05, 0.05, (32, 2)) * (rng.uniform(size=(32, 2)) < 0.75)
    pose[:, 0] += rails[:, 0, 0]  # follow the left rail so that most wheels still touch
    a = forces_at_pose(model, pose, motion, rails)
    b = forces_at_pose(model, pose, motion, rails, backend="numpy")
    _assert_same(a, b, "displaced and rolled rails")
    assert a.n_contacts.sum() > 16
    assert (np.abs(a.field("contact_angle")) > 0.5).any(), "flange contacts expected"


def test_bad_inputs_name_the_input():
    model = lma_model(600)
    pose, motion, rails = _random_case(model, 2, seed=4)
    with pytest.raises(ConfigError, match="motion: expected shape"):
        forces_at_pose(model, pose, motion[:, :5])
    bad = pose.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ConfigError, match="pose: expected finite"):
        forces_at_pose(model, bad, motion)
    with pytest.raises(ConfigError, match="rails: expected shape"):
        forces_at_pose(model, pose, motion, rails[:, :1])
    with pytest.raises(ConfigError, match="normal_law"):
        forces_at_pose(model, pose, motion, normal_law="johnson")


# ----------------------------------------------------------------------------------------------
# Rail roll: the same as a rigidly rotated rail profile


def _rotated_model(model, k, angle_q):
    """A copy of ``model`` whose rail k is re-tabulated from its profile rotated by angle_q in the
    rail's (q, z) plane about the pivot (the placement's cant changes by angle_q, its shift so that
    the pivot stays put)."""
    import copy

    placed = model.rail_placements[k]
    pq, pz = model.rail_grid[0, k, GRID_PIVOT_Q], model.rail_grid[0, k, GRID_PIVOT_Z]
    c, s = math.cos(angle_q), math.sin(angle_q)
    tq, tz = placed.q_shift - pq, placed.z_shift - pz
    new = RailPlacement(placed.cant_angle + angle_q, c * tq - s * tz + pq, s * tq + c * tz + pz)
    step = model.rail_grid[0, k, 1]
    table, q0, dq = _rail_table(model.rail_splines[k], new, step)
    out = copy.copy(model)
    out.rail = model.rail.copy()
    out.rail_grid = model.rail_grid.copy()
    nt = min(len(table), out.rail.shape[2])
    out.rail[0, k, :nt] = table[:nt]
    out.rail[0, k, nt:] = table[nt - 1]
    out.rail_grid[0, k, :4] = (q0, dq, nt, _table_max_height(table[:nt]))
    out._device = None
    return out


@pytest.mark.parametrize("k", [0, 1])
@pytest.mark.parametrize("roll", [0.004, -0.006])
def test_rail_roll_equals_a_rigidly_rotated_rail(k, roll):
    model = lma_model(1500)
    y = np.array([-0.006, 0.0, 0.004, 0.0085])
    st = solve_static(model, y, 0.0)
    dz = st.dz - 2e-4
    rail_roll = np.zeros(2)
    rail_roll[k] = roll
    rolled = solve_at_pose(model, y, dz, st.roll, 0.0, rail_roll=rail_roll)
    sign = 1.0 if k == 0 else -1.0
    rotated = solve_at_pose(_rotated_model(model, k, sign * roll), y, dz, st.roll, 0.0)
    np.testing.assert_array_equal(rolled.n_contacts, rotated.n_contacts)
    # The rolled rail's gap is measured to the rail's tangent at the rotated point (exact for a
    # straight surface); the re-tabulated rail is exact. They differ by curvature x (lateral offset)^2
    # / 2 with an offset of ~gap x sin(roll): below 1e-9 m here. Positions and angles likewise.
    np.testing.assert_allclose(rolled.dmin, rotated.dmin, rtol=0, atol=2e-9)
    v = rolled.valid
    for name, tol in (("y", 2e-6), ("contact_angle", 2e-5), ("rolling_radius", 2e-6)):
        np.testing.assert_allclose(rolled.contact[name][v], rotated.contact[name][v], rtol=0, atol=tol, err_msg=name)
    np.testing.assert_allclose(rolled.vertical_overlap[v], rotated.vertical_overlap[v], rtol=0, atol=2e-9)
    # And the roll moves the contact: not a test that passes by doing nothing.
    still = solve_at_pose(model, y, dz, st.roll, 0.0)
    assert np.abs(still.dmin[:, k] - rolled.dmin[:, k]).max() > 1e-6


def test_rail_roll_taichi_matches_numpy():
    model = worn_model()
    y, yaw = random_poses(16, seed=8, y_max=0.012, yaw_max=0.02)
    st = solve_static(model, y, yaw)
    rng = np.random.default_rng(8)
    roll = rng.normal(0, 0.004, (16, 2))
    a = solve_at_pose(model, y, st.dz - 1e-4, st.roll, yaw, rail_roll=roll)
    b = solve_at_pose(model, y, st.dz - 1e-4, st.roll, yaw, rail_roll=roll, backend="numpy")
    np.testing.assert_array_equal(a.n_contacts, b.n_contacts)
    # Taichi vs NumPy, the same algorithm: round-off of lengths ~0.5 m (1e-12 m; 1e-11 for the
    # derived contact fields).
    np.testing.assert_allclose(a.dmin, b.dmin, rtol=0, atol=1e-12)
    for name in a.contact:
        np.testing.assert_allclose(a.contact[name], b.contact[name], rtol=0, atol=1e-11, err_msg=name)
    np.testing.assert_allclose(a.normal_approach, b.normal_approach, rtol=0, atol=1e-12)


def test_rolled_path_is_continuous_with_the_unrolled_one():
    """A vanishing rail roll (the rolled formulas) gives the unrolled result (exact branch) to rounding."""
    model = lma_model(1500)
    y, yaw = random_poses(16, seed=9, y_max=0.01, yaw_max=0.02)
    st = solve_static(model, y, yaw)
    a = solve_at_pose(model, y, st.dz - 1e-4, st.roll, yaw, rail_dy=1e-4)
    b = solve_at_pose(model, y, st.dz - 1e-4, st.roll, yaw, rail_dy=1e-4, rail_roll=1e-13)
    np.testing.assert_array_equal(a.n_contacts, b.n_contacts)
    # Continuity of the two branches at a roll of 1e-13 rad: they differ by ~1e-13 x 0.1 m plus
    # round-off (1e-11).
    for name in ("y", "z", "rolling_radius", "contact_angle", "gap"):
        np.testing.assert_allclose(a.contact[name], b.contact[name], rtol=0, atol=1e-11, err_msg=name)


def test_track_frame_roll_rate_alone_makes_no_creepage():
    """A wheelset at rest in a track frame that rolls (cant ramp) rolls with it, and so do the rails
    (the ramp's longitudinal gradient is not in the rail geometry): the frame's roll cancels in every
    creepage, to rounding (the terms are ~ w_f * 0.75 m / V = 7e-4 before they cancel)."""
    model = lma_model(600)
    st = solve_static(model, np.array([0.0]), 0.0)
    pose = np.array([[0.0, st.dz[0] - 6e-5, st.roll[0], 0.0]])
    motion = np.zeros((1, MOT_NCOL))
    motion[:, MOT_SPEED] = 27.8
    motion[:, MOT_SPIN] = 27.8 / float(st.c1_field("rolling_radius")[0].mean())
    still = forces_at_pose(model, pose, motion)
    motion[:, 7] = 0.0247  # the default route's cant ramp at 100 km/h [rad/s]
    rolling = forces_at_pose(model, pose, motion)
    v = rolling.valid
    for name in ("creepage_x", "creepage_y", "spin"):
        assert np.abs(rolling.field(name)[v] - still.field(name)[v]).max() < 1e-12, name
    assert np.abs(rolling.wheelset[0, 1] - still.wheelset[0, 1]) < 1e-3  # N; 4.1 kN when only the wheel rolled

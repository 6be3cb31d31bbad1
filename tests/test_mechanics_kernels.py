"""The Taichi contact-mechanics kernel against its NumPy reference (same inputs, same output dict)."""

import numpy as np
import pytest

from taichi_wr.errors import ConfigError
from taichi_wr.mechanics import (
    HERTZ_TABLE_MAX_REL_ERROR,
    OUTPUT_KEYS,
    ContactParameters,
    evaluate_contacts_numpy,
    evaluate_contacts_taichi,
    hertz_solution,
)

# Same algorithm and table in both: only the order of f64 operations and libm differ
_SAME_ALGORITHM_TOLERANCE = 1e-11  # relative to each output's largest magnitude
# Taichi table vs exact elliptic integrals: a, b, delta, N, p0, C_H are products of at most
# (table value)^(3/2) and 1/(a b): 3 x the table bound covers them
_TABLE_VS_EXACT_TOLERANCE = 3 * HERTZ_TABLE_MAX_REL_ERROR


def _random_contacts(n, seed, normal="normal_approach"):
    """Random contacts over tread, flange, extreme-ellipse and conformal cases."""
    rng = np.random.default_rng(seed)
    kind = rng.integers(0, 4, n)
    delta = np.where(
        kind == 1, rng.uniform(0.9, 1.25, n) * rng.choice([-1, 1], n), rng.uniform(-0.08, 0.08, n)
    )
    wheel_k = rng.uniform(-3.0, 3.0, n)
    rail_k = rng.choice([1 / 0.3, 1 / 0.08, 1 / 0.013], n) * rng.uniform(0.8, 1.2, n)
    # kind 2: extreme ellipses (ratio up to the clamp), kind 3: conformal (B <= 0 or nearly)
    rail_k = np.where(kind == 2, rng.choice([1e-3, 300.0, 1500.0], n), rail_k)
    wheel_k = np.where(kind == 3, -rail_k + rng.uniform(-2.0, 0.01, n), wheel_k)
    r = rng.uniform(0.40, 0.47, n)
    side = np.sign(rng.uniform(-1, 1, n))
    V = rng.uniform(0.0, 70.0, n)
    yaw = rng.normal(0, 5e-3, n)
    inputs = {
        "rolling_radius": r,
        "contact_angle": delta,
        "wheel_curvature": wheel_k,
        "rail_curvature": rail_k,
        "contact_point": np.stack([rng.normal(0, 0.01, n), side * rng.uniform(0.65, 0.8, n), -r], -1),
        "wheel_velocity": np.stack([V, rng.normal(0, 0.2, n), rng.normal(0, 0.02, n)], -1),
        "wheel_angular_velocity": np.stack(
            [rng.normal(0, 0.5, n), V / 0.43 * (1 + rng.normal(0, 0.01, n)), rng.normal(0, 0.2, n)], -1
        ),
        "rail_velocity": rng.normal(0, 0.01, (n, 3)),
        "rail_angular_velocity": rng.normal(0, 0.05, (n, 3)),
        "reference_speed": V,
        "wheelset_yaw": yaw,
        "wheelset_roll": rng.normal(0, 5e-3, n),
    }
    if normal == "normal_approach":
        inputs["normal_approach"] = rng.uniform(-2e-5, 2e-4, n)
    else:
        inputs["normal_force"] = rng.uniform(-1e3, 1.5e5, n)
    return inputs


def _compare(ref, got, rtol, keys=None):
    for key in keys or OUTPUT_KEYS:
        r = np.asarray(ref[key], dtype=np.float64)
        g = np.asarray(got[key], dtype=np.float64)
        assert g.shape == r.shape, key
        assert not np.any(np.isnan(g)), f"{key}: NaN in the Taichi output"
        scale = max(float(np.max(np.abs(r))), 1e-300)
        np.testing.assert_allclose(g, r, rtol=0, atol=rtol * scale, err_msg=f"{key}: Taichi vs NumPy")


@pytest.mark.parametrize("normal", ["normal_approach", "normal_force"])
def test_taichi_matches_numpy_on_random_contacts(normal):
    inputs = _random_contacts(3000, seed=21, normal=normal)
    ref = evaluate_contacts_numpy(inputs)
    got = evaluate_contacts_taichi(inputs)
    assert set(got) == set(OUTPUT_KEYS) == set(ref)
    np.testing.assert_array_equal(got["conformal"], ref["conformal"], err_msg="conformal flags")
    assert 0.1 < ref["conformal"].mean() < 0.5, "the random set must contain conformal contacts"
    ratio = ref["a_over_b"]
    assert ratio.min() < 0.05 and ratio.max() > 20.0, "the random set must reach slender ellipses"
    for out in (ref, got):
        for key, value in out.items():
            assert np.all(np.isfinite(np.asarray(value, dtype=np.float64))), key
    _compare(ref, got, _SAME_ALGORITHM_TOLERANCE)


def test_taichi_hertz_table_against_exact_solution():
    inputs = _random_contacts(2000, seed=5, normal="normal_force")
    got = evaluate_contacts_taichi(inputs)
    exact = evaluate_contacts_numpy(inputs, hertz="exact")
    _compare(
        exact,
        got,
        _TABLE_VS_EXACT_TOLERANCE,
        keys=["a", "b", "normal_approach", "normal_force", "max_pressure", "hertz_stiffness", "a_over_b"],
    )
    # and per contact (relative), for all contacts in contact
    on = exact["normal_force"] > 0
    for key in ("a", "b", "normal_approach", "hertz_stiffness"):
        np.testing.assert_allclose(
            got[key][on],
            exact[key][on],
            rtol=_TABLE_VS_EXACT_TOLERANCE,
            err_msg=f"{key}: per-contact table error",
        )


def test_taichi_table_error_over_whole_domain():
    """A = 1 (r = 0.5, delta = 0), B = e^s over the clamped domain: a, b, delta vs scipy's solution."""
    s = np.concatenate([np.linspace(-np.log(1000.0), np.log(1000.0), 4001), np.linspace(-1e-3, 1e-3, 51)])
    n = s.size
    B = np.exp(s)
    inputs = {
        "normal_force": np.full(n, 7e4),
        "rolling_radius": np.full(n, 0.5),
        "contact_angle": np.zeros(n),
        "wheel_curvature": 2.0 * B,
        "rail_curvature": np.zeros(n),
        "contact_point": np.zeros((n, 3)),
        "wheel_velocity": np.zeros((n, 3)),
        "wheel_angular_velocity": np.zeros((n, 3)),
        "reference_speed": np.full(n, 10.0),
    }
    params = ContactParameters()
    got = evaluate_contacts_taichi(inputs, params)
    exact = hertz_solution(np.ones(n), B, params.composite_modulus, normal_force=np.full(n, 7e4))
    for key in ("a", "b", "normal_approach"):
        err = np.max(np.abs(got[key] / exact[key] - 1.0))
        assert err <= HERTZ_TABLE_MAX_REL_ERROR, f"{key}: Taichi table error {err:.2e}"


def test_runtime_parameters_and_cases():
    inputs = _random_contacts(500, seed=8)
    for params in (
        ContactParameters(
            young_modulus=2.059e11,
            poisson_ratio=0.28,
            friction_coefficient=0.15,
            kalker_factor=0.6,
            effective_rolling_radius=False,
            min_reference_speed=1.0,
        ),
        ContactParameters(poisson_ratio=0.0),
        ContactParameters(poisson_ratio=0.5),
    ):
        _compare(
            evaluate_contacts_numpy(inputs, params),
            evaluate_contacts_taichi(inputs, params),
            _SAME_ALGORITHM_TOLERANCE,
        )


def test_physics_pins_through_kernel():
    """Tread contact at 70 kN, 80 km/h, small positive longitudinal creepage: F on the wheel opposes it."""
    V = 80 / 3.6
    n = 3
    inputs = {
        "normal_force": np.array([7e4, 7e4, 0.0]),
        "rolling_radius": np.full(n, 0.43),
        "contact_angle": np.zeros(n),
        "wheel_curvature": np.zeros(n),
        "rail_curvature": np.full(n, 1 / 0.3),
        "contact_point": np.tile([0.0, 0.7465, -0.43], (n, 1)),
        "wheel_velocity": np.tile([V, 0.0, 0.0], (n, 1)),
        "wheel_angular_velocity": np.array(
            [[0, V / 0.43 * (1 - 1e-4), 0], [0, V / 0.43 * 0.9, 0], [0, V / 0.43 * 0.9, 0]]
        ),
        "reference_speed": np.full(n, V),
    }
    out = evaluate_contacts_taichi(inputs, ContactParameters(friction_coefficient=0.3))
    assert out["creepage"][0, 0] > 0 and out["force_contact"][0, 0] < 0, "F_x opposes xi_x"
    np.testing.assert_allclose(
        # Closed forms (full slip: |F| = mu N; the normal force's vertical share at delta = 0 is N):
        # round-off only.
        abs(out["force_contact"][1, 0]), 0.3 * 7e4, rtol=1e-12, err_msg="full slip: mu N"
    )
    np.testing.assert_array_equal(out["force_contact"][2], 0.0, err_msg="no load: no force")
    np.testing.assert_allclose(out["force_track"][0, 2], 7e4, rtol=1e-12, err_msg="N upward on the wheel")


def test_taichi_wrapper_rejects_exact_and_bad_inputs():
    inputs = _random_contacts(4, seed=1)
    with pytest.raises(ConfigError, match="hertz"):
        evaluate_contacts_taichi(inputs, hertz="exact")
    with pytest.raises(ConfigError, match="wheel_velocity"):
        evaluate_contacts_taichi({**inputs, "wheel_velocity": np.zeros((4, 2))})


def test_contact_mechanics_ti_with_field_tables():
    """The one-contact ti.func called from another kernel with the tables in Taichi fields."""
    import taichi as ti

    from taichi_wr.mechanics import _kernels as K
    from taichi_wr.mechanics.creep import default_hertz_table, prepare_inputs
    from taichi_wr.mechanics.kalker import KALKER_TABLE

    table = default_hertz_table()
    hertz_field = ti.field(ti.f64, shape=table["values"].shape)
    hertz_field.from_numpy(np.ascontiguousarray(table["values"]))
    kalker_field = ti.field(ti.f64, shape=KALKER_TABLE.shape)
    kalker_field.from_numpy(KALKER_TABLE)
    params = ContactParameters(friction_coefficient=0.2, effective_rolling_radius=False)
    inputs = _random_contacts(600, seed=13)
    x, _ = prepare_inputs(inputs)
    n = x["normal_value"].shape[0]
    profile_keys = ("rolling_radius", "contact_angle", "wheel_curvature", "rail_curvature")
    profile = np.stack([x[k] for k in profile_keys], -1)
    scalar_in = np.ascontiguousarray(np.stack([x["normal_value"], x["reference_speed"]], -1))
    vector_keys = (
        "contact_point",
        "wheel_velocity",
        "wheel_angular_velocity",
        "rail_velocity",
        "rail_angular_velocity",
    )
    vector_in = np.ascontiguousarray(np.stack([x[k] for k in vector_keys], axis=1))
    out = np.zeros((n, 10))

    @ti.kernel
    def kernel(
        model: K.ContactModel,
        profile: ti.types.ndarray(dtype=ti.f64, ndim=2),
        scalar_in: ti.types.ndarray(dtype=ti.f64, ndim=2),
        vector_in: ti.types.ndarray(dtype=ti.f64, ndim=3),
        out: ti.types.ndarray(dtype=ti.f64, ndim=2),
    ):
        for i in range(profile.shape[0]):
            v = [
                K.vec3(vector_in[i, j, 0], vector_in[i, j, 1], vector_in[i, j, 2])
                for j in ti.static(range(5))
            ]
            res = K.contact_mechanics_ti(
                model,
                hertz_field,
                kalker_field,
                K.vec4(profile[i, 0], profile[i, 1], profile[i, 2], profile[i, 3]),
                scalar_in[i, 0],
                0,
                v[0],
                v[1],
                v[2],
                v[3],
                v[4],
                scalar_in[i, 1],
            )
            out[i, 0] = res.normal_force
            out[i, 1] = res.force_contact[0]
            out[i, 2] = res.force_contact[1]
            out[i, 3] = res.spin_moment
            for c in ti.static(range(3)):
                out[i, 4 + c] = res.force_track[c]
                out[i, 7 + c] = res.moment_track[c]

    kernel(K.contact_model(params), np.ascontiguousarray(profile), scalar_in, vector_in, out)
    ref = evaluate_contacts_numpy(inputs, params)
    got = {
        "normal_force": out[:, 0],
        "force_contact": np.stack([out[:, 1], out[:, 2], out[:, 0]], -1),
        "spin_moment": out[:, 3],
        "force_track": out[:, 4:7],
        "moment_track": out[:, 7:10],
    }
    _compare(ref, got, _SAME_ALGORITHM_TOLERANCE, keys=list(got))
    # and the ndarray kernel gives the same numbers as the field kernel
    nd = evaluate_contacts_taichi(inputs, params)
    _compare(nd, got, _SAME_ALGORITHM_TOLERANCE, keys=list(got))

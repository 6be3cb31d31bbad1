"""The windowed static search (ContactOptions.search = "windowed", the default) against the
exhaustive one and the NumPy reference, its table-range restriction, and the CSV writer.

docs/geometry.md, "Windowed search", states the bound these tests hold it to: statuses, contact
counts and overflow flags equal; every converged residual <= eps_t; roll within 1e-6 rad and contact
positions within 1e-5 m where the two iterations end on different rolls; every contact output
bit-identical where they end on the same roll. scripts/check_geometry_exactness.py runs the same
comparison on 1e5 poses.
"""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from taichi_wr.errors import ConfigError
from taichi_wr.geometry import ContactOptions, solve_static
from taichi_wr.geometry._common import STATUS_NO_CONTACT, STATUS_OK
from taichi_wr.geometry.api import CSV_COLUMNS
from taichi_wr.geometry.reference import tracing_line
from taichi_wr.layout import WHEEL_ETA, WHEEL_R, WHEEL_TAND
from taichi_wr.types import MONOTONE_ROLL_LIMIT, trace_monotonicity

from geometry_cases import lma_model, manchester_model, worn_model
from test_geometry import _compare

WINDOWED = ContactOptions()
EXHAUSTIVE = ContactOptions(search="exhaustive")


def _mixed_poses(n: int, seed: int):
    """Tread, tread-to-flange-root jump region (4-7 mm), flange (7-13 mm) and large yaw (30-70 mrad)."""
    rng = np.random.default_rng(seed)
    fam = np.arange(n) % 4
    side = rng.choice((-1.0, 1.0), n)
    y = np.select([fam == 0, fam == 1, fam == 2], [rng.uniform(-0.004, 0.004, n), side * rng.uniform(0.004, 0.007, n),
                                                   side * rng.uniform(0.007, 0.013, n)], rng.uniform(-0.012, 0.012, n))
    yaw = np.where(fam == 3, side * rng.uniform(0.03, 0.07, n), rng.uniform(-0.02, 0.02, n))
    return y, yaw


@pytest.fixture(scope="module")
def manchester_300():
    return manchester_model(n_points=300)


def _assert_within_bound(win, exh, eps_t):
    np.testing.assert_array_equal(win.status, exh.status)
    np.testing.assert_array_equal(win.n_contacts, exh.n_contacts)
    np.testing.assert_array_equal(win.overflow, exh.overflow)
    ok = win.status == STATUS_OK
    assert np.all(win.residual[ok] <= eps_t)
    assert np.max(np.abs(win.roll - exh.roll)) <= 1e-6
    for name in ("wheel_u", "rail_q", "y", "z", "rolling_radius"):
        diff = np.abs(np.where(win.valid, win.contact[name], 0.0) - np.where(exh.valid, exh.contact[name], 0.0))
        assert diff.max() <= 1e-5, name
    # Where both iterations end on the same roll every contact output is the same, bit for bit: the
    # candidate span and its pruned lookups change no contact.
    same = win.roll == exh.roll
    for name in win.contact:
        a = np.where(win.valid, win.contact[name], 0.0)[same]
        b = np.where(exh.valid, exh.contact[name], 0.0)[same]
        np.testing.assert_array_equal(a, b, err_msg=name)
    np.testing.assert_array_equal(win.dz[same], exh.dz[same])
    assert not np.any(exh.resolved)
    return float(np.mean(same))


def test_windowed_search_within_bound_of_exhaustive(manchester_300):
    y, yaw = _mixed_poses(4000, seed=5)
    win = solve_static(manchester_300, y, yaw, WINDOWED)
    exh = solve_static(manchester_300, y, yaw, EXHAUSTIVE)
    identical = _assert_within_bound(win, exh, WINDOWED.eps_t)
    assert identical > 0.99
    assert np.any(win.resolved)  # the sample reaches the jump region, where the global check fires
    assert np.mean(win.resolved) < 0.1


@pytest.mark.parametrize("case", ["lma", "worn"])
def test_windowed_search_within_bound_other_profiles(case):
    model = {"lma": lma_model, "worn": worn_model}[case](n_points=600)
    y, yaw = _mixed_poses(1000, seed=6)
    win = solve_static(model, y, yaw, WINDOWED)
    exh = solve_static(model, y, yaw, EXHAUSTIVE)
    _assert_within_bound(win, exh, WINDOWED.eps_t)


@pytest.mark.parametrize("search", ["windowed", "exhaustive"])
def test_both_searches_match_numpy_reference(search):
    model = worn_model(n_points=500)
    y, yaw = _mixed_poses(64, seed=7)
    opts = ContactOptions(search=search)
    res_ti = solve_static(model, y, yaw, opts)
    res_np = solve_static(model, y, yaw, opts, backend="numpy")
    _compare(res_ti, res_np, search)


def test_no_rail_below_and_prescribed_roll_agree(manchester_300):
    y = np.array([0.0, 0.003, 0.09, -0.09])
    for opts in (ContactOptions(), ContactOptions(roll=0.0)):
        win = solve_static(manchester_300, y, 0.0, opts)
        exh = solve_static(manchester_300, y, 0.0, ContactOptions(roll=opts.roll, search="exhaustive"))
        np.testing.assert_array_equal(win.status, exh.status)
        assert win.status[2] == STATUS_NO_CONTACT and win.status[3] == STATUS_NO_CONTACT
        np.testing.assert_array_equal(win.roll, exh.roll)
        np.testing.assert_array_equal(win.n_contacts, exh.n_contacts)


def test_search_option_is_validated():
    with pytest.raises(ConfigError, match="search"):
        ContactOptions(search="fast")


def test_trace_monotonicity_holds_between_its_grid_nodes(manchester_300):
    """The restriction's premise: within its roll and yaw limits the tracing points' lateral offset
    is strictly ordered along the wheel points at any pose, not only on the grid it was checked on."""
    mono = trace_monotonicity(manchester_300)
    rng = np.random.default_rng(8)
    for k in range(2):
        direction, yaw_limit = mono[0, k]
        assert direction != 0.0 and yaw_limit >= 0.02
        w = manchester_300.wheel[0, k]
        roll = rng.uniform(-MONOTONE_ROLL_LIMIT, MONOTONE_ROLL_LIMIT, (400, 1))
        yaw = rng.uniform(-yaw_limit, yaw_limit, (400, 1))
        _, py, _, _ = tracing_line(w[:, WHEEL_ETA], w[:, WHEEL_R], w[:, WHEEL_TAND], roll, yaw)
        assert np.all(direction * np.diff(py, axis=1) > 0.0)


def _dictwriter_bytes(res) -> str:
    buf = io.StringIO(newline="")
    writer = csv.DictWriter(buf, fieldnames=CSV_COLUMNS)
    writer.writeheader()
    writer.writerows(res.rows())
    return buf.getvalue()


def test_csv_writer_gives_the_bytes_of_the_row_writer(manchester_300, tmp_path):
    y = np.concatenate([np.linspace(-0.012, 0.012, 97), [0.09, -0.0]])  # multi-point, flange, no rail
    res = solve_static(manchester_300, y, np.linspace(-0.01, 0.01, len(y)), WINDOWED)
    assert np.any(res.n_contacts > 1) and np.any(res.status == STATUS_NO_CONTACT)
    path = res.write_csv(tmp_path / "out.csv")
    assert path.read_bytes().decode() == _dictwriter_bytes(res)


@pytest.mark.parametrize("case", ["manchester_300", "worn"])
def test_block_tables_bound_the_points_they_stand_for(case, manchester_300):
    """The block skipping's tables (types.point_blocks, rail_range_max): every point of a block's
    (fine or coarse) extended segment, interpolated ones included (eta, tan delta linear, R Hermite as
    hermite_radius), lies within its row's ranges; the sparse tables give the largest cell value
    over any cell range, and the cell values bound the rail's cubics and their slopes."""
    from taichi_wr.layout import GRID_DQ, GRID_N, RAIL_C2, RAIL_C3, RAIL_DZDQ, RAIL_Z
    from taichi_wr.types import (BLOCK_CHORD, BLOCK_DEV_HI, BLOCK_DEV_LO, BLOCK_ETA_HI, BLOCK_ETA_LO, BLOCK_R_HI,
                                 BLOCK_R_LO, BLOCK_SIZE, BLOCK_TAND, COARSE_BLOCKS, point_blocks, rail_cell_max, rail_cell_slopes,
                                 rail_range_max)

    model = manchester_300 if case == "manchester_300" else worn_model()
    blocks = point_blocks(model)
    s = np.linspace(0.0, 1.0, 65)[:, None]
    for k in range(2):
        w = model.wheel[0, k]
        eta, r, t = w[:, WHEEL_ETA], w[:, WHEEL_R], w[:, WHEEL_TAND]
        n = len(eta)
        m = int(blocks[0, k, 0, BLOCK_SIZE])
        d = eta[1:] - eta[:-1]
        h_eta = (1 - s) * eta[:-1] + s * eta[1:]
        h_t = (1 - s) * t[:-1] + s * t[1:]
        h_r = ((2 * s**3 - 3 * s**2 + 1) * r[:-1] + (s**3 - 2 * s**2 + s) * d * t[:-1]
               + (3 * s**2 - 2 * s**3) * r[1:] + (s**3 - s**2) * d * t[1:])
        nb = (n + m - 1) // m
        assert blocks.shape[2] == nb + (n + COARSE_BLOCKS * m - 1) // (COARSE_BLOCKS * m)
        for row_index in range(blocks.shape[2]):
            row = blocks[0, k, row_index]
            # the fine blocks of m points, then the coarse ones of COARSE_BLOCKS m
            b, mb = (row_index, m) if row_index < nb else (row_index - nb, COARSE_BLOCKS * m)
            assert int(row[BLOCK_SIZE]) == mb
            a, e = max(b * mb - 2, 0), min(b * mb + mb + 1, n - 1)
            pe, pr, pt = h_eta[:, a:e].ravel(), h_r[:, a:e].ravel(), h_t[:, a:e].ravel()
            assert row[BLOCK_ETA_LO] <= pe.min() + 1e-15 and pe.max() <= row[BLOCK_ETA_HI] + 1e-15
            assert row[BLOCK_R_LO] <= pr.min() and pr.max() <= row[BLOCK_R_HI]
            assert np.abs(pt).max() <= row[BLOCK_TAND] + 1e-15
            dev = pr - row[BLOCK_CHORD] * pe
            assert row[BLOCK_DEV_LO] <= dev.min() and dev.max() <= row[BLOCK_DEV_HI]
    cell, slopes, table = rail_cell_max(model), rail_cell_slopes(model), rail_range_max(model)
    rng = np.random.default_rng(3)
    for k in range(2):
        nv = int(model.rail_grid[0, k, GRID_N])
        c = model.rail[0, k, : nv - 1]
        dq = model.rail_grid[0, k, GRID_DQ]
        b_ = c[:, RAIL_DZDQ] * dq
        z = c[:, RAIL_Z] + s * (b_ + s * (c[:, RAIL_C2] + s * c[:, RAIL_C3]))
        dz = (b_ + s * (2 * c[:, RAIL_C2] + 3 * s * c[:, RAIL_C3])) / dq
        assert np.all(z <= cell[0, k, : nv - 1])
        assert np.all(dz <= slopes[0, k, 0, : nv - 1]) and np.all(-dz <= slopes[0, k, 1, : nv - 1])
        values = np.concatenate([cell[0, k][None], slopes[0, k]])
        for _ in range(300):
            j0 = int(rng.integers(0, nv - 1))
            j1 = int(rng.integers(j0, nv - 1))
            lv = int(np.floor(np.log2(j1 - j0 + 1)))
            got = np.maximum(table[0, k, :, lv, j0], table[0, k, :, lv, j1 - (1 << lv) + 1])
            np.testing.assert_array_equal(got, values[:, j0 : j1 + 1].max(axis=1))


# ------------------------------------------------------------------------------------------------
# The first evaluation's window guess (types.first_minimum_guess)


def _set_guess(model, fill=None, shift=0):
    """Replace the uploaded guess table of ``model`` (every entry ``fill``, or the entries moved by
    ``shift`` points); returns the original for restoring."""
    from taichi_wr.types import GUESS_HEADER, device_model  # noqa: PLC0415

    dev = device_model(model)
    original = dev.guess.to_numpy()
    table = original.copy()
    guesses = table[:, :, GUESS_HEADER:]
    if fill is not None:
        guesses[:] = fill
    else:
        guesses[guesses >= 0] = np.clip(guesses[guesses >= 0] + shift, 0, model.n_points - 1)
    dev.guess.from_numpy(table)
    return original


@pytest.mark.parametrize("make,n", [(lma_model, 300), (worn_model, 1200), (manchester_model, 300)])
def test_first_minimum_guess_is_the_discrete_minimum_at_zero_roll(make, n):
    """Every guessed entry is the argmin over every wheel point of the NumPy distance function at
    roll and yaw 0 (the stride search finds the same point); entries are missing only within the
    jump band of a jump of that point or where no rail lies below; most of the grid has a guess."""
    from taichi_wr.geometry.reference import distance_function  # noqa: PLC0415
    from taichi_wr.layout import SIDE_SIGNS  # noqa: PLC0415
    from taichi_wr.types import GUESS_DY, GUESS_HEADER, GUESS_JUMP_BAND, GUESS_JUMP_ETA, GUESS_N, GUESS_Y0, first_minimum_guess  # noqa: PLC0415

    model = make(n_points=n)
    table = first_minimum_guess(model)
    for k in range(2):
        row = table[0, k]
        y = row[GUESS_Y0] + row[GUESS_DY] * np.arange(int(row[GUESS_N]))
        zero = np.zeros_like(y)
        dz, _ = distance_function(model.wheel[0, k], model.rail[0, k], model.rail_grid[0, k], SIDE_SIGNS[k], y, zero,
                                  zero, zero)
        exact = np.argmin(dz, axis=1)
        guess = row[GUESS_HEADER:]
        has = guess >= 0
        np.testing.assert_array_equal(guess[has], exact[has])
        assert has.mean() > 0.9
        eta = model.wheel[0, k, exact, WHEEL_ETA]
        has_rail = dz[np.arange(len(y)), exact] < 1e29
        jumps = y[1:][(np.abs(np.diff(eta)) > GUESS_JUMP_ETA) | (has_rail[1:] != has_rail[:-1])]
        for y_missing in y[~has & has_rail]:
            assert np.min(np.abs(jumps - y_missing)) <= GUESS_JUMP_BAND + row[GUESS_DY], y_missing


def test_first_window_guess_changes_no_output():
    """The windowed search with the guessed first windows gives every output of the windowed search
    without them (every guess -1: the first evaluation over every point), bit for bit, on the mixed
    poses (tread, jump region, flange, large yaw) of two profile pairs."""
    for model in (lma_model(n_points=300), manchester_model(n_points=1200)):
        y, yaw = _mixed_poses(3000, seed=11)
        with_guess = solve_static(model, y, yaw, WINDOWED)
        original = _set_guess(model, fill=-1.0)
        try:
            without = solve_static(model, y, yaw, WINDOWED)
        finally:
            _set_guess_table(model, original)
        for name in ("roll", "dz", "status", "iterations", "residual", "n_contacts", "overflow", "resolved"):
            np.testing.assert_array_equal(getattr(with_guess, name), getattr(without, name), err_msg=name)
        for name in with_guess.contact:
            np.testing.assert_array_equal(with_guess.contact[name], without.contact[name], err_msg=name)


@pytest.mark.parametrize("shift", [15, 40, -60])
def test_a_wrong_first_window_guess_costs_time_not_exactness(manchester_300, shift):
    """Guesses moved ``shift`` points off (every first window beside or far from the minimum) still
    give results within the documented bound of the exhaustive search: a window whose minimum is on
    its edge widens, one without a rail below is searched in full, and the global check solves a
    pose again where the iteration ended on another minimum."""
    y, yaw = _mixed_poses(2000, seed=13)
    original = _set_guess(manchester_300, shift=shift)
    try:
        wrong = solve_static(manchester_300, y, yaw, WINDOWED)
    finally:
        _set_guess_table(manchester_300, original)
    exh = solve_static(manchester_300, y, yaw, EXHAUSTIVE)
    _assert_within_bound(wrong, exh, WINDOWED.eps_t)


def _set_guess_table(model, table):
    from taichi_wr.types import device_model  # noqa: PLC0415

    device_model(model).guess.from_numpy(table)

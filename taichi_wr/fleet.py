"""Fleets: many vehicles with their own parameters in one batched simulation (no Taichi import).

The fused time-loop kernel (:mod:`taichi_wr.sim._step`) steps W worlds; everything that may differ
from world to world is data, never a compile-time constant, so a fleet of W different vehicles runs
on the one compiled kernel (docs/sweeps.md):

* speed: the world record (W,);
* route (curve radius, cant, lengths): route tables (R, N, 4), route w % R
  (:func:`taichi_wr.track.route.route_tables`);
* friction, Kalker factor, elastic constants, single/multi-point: the forces' parameter rows
  (1 or W, PAR_NCOL), row w % rows;
* wheel and rail profiles (wear states) and the track layout: the contact model's profile-set axis
  P; world w's wheelsets use profile set ``profile_sets[w]`` (forces._kernels PAR_PROFILE_SET), so
  each distinct profile set is held once (:func:`stack_models`);
* suspension, masses (axle load), geometry: the vehicle parameter rows (1 or W).

Shared values broadcast (leading dimension 1).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from taichi_wr.errors import ConfigError

__all__ = ["model_set", "stack_models"]


def stack_models(models) -> object:
    """One :class:`~taichi_wr.layout.ContactModel` holding the profile sets of ``models`` (P = their number).

    All must have the same number of wheel points (the arrays share their shapes); rail tables of
    different lengths are padded with their last node, as :func:`~taichi_wr.layout.build_contact_model`
    pads the shorter side (the grid's node count keeps the valid length). The result's ``members``
    are the input models (profile set p is ``members[p]``: its layout, profiles and placements, for
    the outputs and the initial state). The layout, profiles and placements of the result itself are
    those of the first model.
    """
    models = list(models)
    if not models:
        raise ConfigError("stack_models: expected at least one contact model")
    if len(models) == 1:
        return models[0]
    n = {m.wheel.shape[2] for m in models}
    if len(n) != 1:
        raise ConfigError(f"stack_models: the models have different numbers of wheel points {sorted(n)}; "
                          "expected one (contact.n_points)")
    for m in models:
        if m.wheel.shape[0] != 1:
            raise ConfigError("stack_models: expected models of one profile set each")
    nt = max(m.rail.shape[2] for m in models)
    rails = []
    for m in models:
        r = m.rail
        if r.shape[2] < nt:
            pad = np.repeat(r[:, :, -1:, :], nt - r.shape[2], axis=2)
            r = np.concatenate([r, pad], axis=2)
        rails.append(r)
    first = models[0]
    stacked = dataclasses.replace(
        first,
        wheel=np.ascontiguousarray(np.concatenate([m.wheel for m in models])),
        rail=np.ascontiguousarray(np.concatenate(rails)),
        rail_grid=np.ascontiguousarray(np.concatenate([m.rail_grid for m in models])),
    )
    stacked.members = tuple(models)
    return stacked


def model_set(model, p: int):
    """The one-set model of profile set ``p`` of ``model`` (``members[p]`` of a stacked model)."""
    members = getattr(model, "members", None)
    if members is not None:
        return members[p]
    n_sets = model.wheel.shape[0]
    if n_sets == 1:
        return model
    return dataclasses.replace(model, wheel=model.wheel[p:p + 1].copy(), rail=model.rail[p:p + 1].copy(),
                               rail_grid=model.rail_grid[p:p + 1].copy())

"""Public entry point of the static contact geometry: :func:`solve_static` and its result."""

from __future__ import annotations

import csv
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from taichi_wr.errors import ConfigError
from taichi_wr.geometry import _common as ids
from taichi_wr.geometry._common import ContactOptions
from taichi_wr.layout import SIDE_NAMES, ContactModel
from taichi_wr.types import C_NCOL_FORCES, C_NORMAL_APPROACH, C_VERTICAL_OVERLAP, RAIL_STATE_NCOL, SERIAL_MAX, device_model

#: CSV columns of the static geometry output (a contract: other tools read these names).
CSV_COLUMNS = (
    "pose",
    "y_mm",
    "yaw_mrad",
    "roll_rad",
    "dz_mm",
    "side",
    "n_contacts",
    "contact",
    "wheel_y_mm",
    "rail_y_mm",
    "rolling_radius_mm",
    "contact_angle_rad",
    "gap_mm",
)

_CONTACT_FIELDS = ids.CONTACT_FIELDS
#: Poses per block of CSV lines built at once (bounds the memory of the string columns).
_CSV_BLOCK = 16384

#: The windowed roll iteration's window: +-3 % of the wheel points, at least 4 (window_half; 3 %
#: 2.7-5.3 % ran fastest at n = 1200 among 0.5, 1.3, 2.7, 5.3 and 10.7 %: fewer windows widened).
WINDOW_HALF_SHARE = 0.03
WINDOW_HALF_MIN = 4


@dataclass
class StaticContactResult:
    """Rigid contact geometry of B wheelset poses (SI units; side axis 0 = left, 1 = right).

    Attributes:
        y: (B,) lateral displacement [m], left positive. yaw: (B,) [rad], counter-clockwise from above.
        roll: (B,) roll angle [rad], right-hand about +x (left wheel up is positive).
        dz: (B,) wheelset-centre height above the track plane minus the mean nominal radius [m].
        status: (B,) solver status (0 ok; see ``STATUS_TEXT`` in _common). iterations: (B,) roll iterations.
        residual: (B,) final |dmin_left - dmin_right| [m].
        n_contacts: (B, 2) contacts per wheel. overflow: (B, 2) more than MAX_CONTACTS were found.
        c1: (B, 2) slot of the first (deepest) contact. dmin: (B, 2) minimum distance at the
            nominal centre height [m] (+inf where a wheel has no rail below it).
        contact: dict of (B, 2, MAX_CONTACTS) arrays (see ``_CONTACT_FIELDS``): wheel_u [m]
            (canonical wheel coordinate), rail_q [m] (outward distance from the track centre),
            rail_z [m] (height of the contact on the rail, in the displaced rail's own frame,
            like rail_q), x, y, z [m] (track frame), rolling_radius [m], contact_angle [rad], gap [m],
            wheel_curvature, rail_curvature [1/m], wheel_slope [-], point_index.
        valid: (B, 2, MAX_CONTACTS) which contact slots hold a contact.
        distance, distance_y: optional (B, 2, n) gap of every wheel point relative to dmin [m]
            (+inf where no rail lies below it) and its track y [m].
        vertical_overlap: only from :func:`solve_at_pose`: (B, 2, MAX_CONTACTS) VERTICAL overlap of
            each contact's wheel point below the rail at the given pose [m] (= -(dmin + gap) > 0;
            0 in empty slots). Not what Hertz takes: see ``normal_approach``.
        normal_approach: only from :func:`solve_at_pose`: (B, 2, MAX_CONTACTS) the approach along
            the contact normal, vertical_overlap * cos(contact_angle) [m] (first order in the
            overlap), the input of the mechanics (``normal_approach``).
        resolved: (B,) the windowed search (``ContactOptions.search``) failed its global check
            and the pose was solved again exhaustively (always False for the exhaustive search).
    """

    model: ContactModel = field(repr=False)
    y: np.ndarray
    yaw: np.ndarray
    roll: np.ndarray
    dz: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    n_contacts: np.ndarray
    overflow: np.ndarray
    c1: np.ndarray
    dmin: np.ndarray
    contact: dict
    valid: np.ndarray
    distance: np.ndarray | None = None
    distance_y: np.ndarray | None = None
    vertical_overlap: np.ndarray | None = None
    normal_approach: np.ndarray | None = None
    resolved: np.ndarray | None = None

    @property
    def n_poses(self) -> int:
        return len(self.y)

    def c1_field(self, name: str) -> np.ndarray:
        """(B, 2) value of a contact field at C1 of each wheel (0 where the wheel has no contact)."""
        slot = np.clip(self.c1, 0, ids.MAX_CONTACTS - 1)
        vals = np.take_along_axis(self.contact[name], slot[..., None], axis=2)[..., 0]
        return np.where(self.c1 >= 0, vals, 0.0)

    @property
    def delta_r(self) -> np.ndarray:
        """(B,) rolling radius difference r_left - r_right at C1 [m]."""
        r = self.c1_field("rolling_radius")
        return r[:, 0] - r[:, 1]

    def distance_slope(self) -> np.ndarray:
        """(B, 2, n) f' = d(gap)/dy of the distance function by central differences (eq 9)."""
        if self.distance is None:
            raise ConfigError("distance: solve_static(..., return_distance=True) is needed for f'")
        g = np.where(np.isfinite(self.distance), self.distance, np.nan)
        with np.errstate(invalid="ignore"):
            slope = np.gradient(g, axis=2) / np.gradient(self.distance_y, axis=2)
        return np.where(np.isfinite(slope), slope, 0.0)

    def wheel_lateral_mm(self) -> np.ndarray:
        """(B, 2, MAX_CONTACTS) contact position in each wheel file's own lateral coordinate [mm]."""
        out = np.zeros_like(self.contact["wheel_u"])
        for k in range(2):
            out[:, k] = self.model.wheel_lateral_mm(k, self.contact["wheel_u"][:, k])
        return np.where(self.valid, out, 0.0)

    def rail_lateral_mm(self) -> np.ndarray:
        """(B, 2, MAX_CONTACTS) contact position in each rail file's own lateral coordinate [mm]."""
        out = np.zeros_like(self.contact["rail_q"])
        for k in range(2):
            out[:, k] = self.model.rail_lateral_mm(k, self.contact["rail_q"][:, k], self.contact["rail_z"][:, k])
        return np.where(self.valid, out, 0.0)

    def rows(self):
        """Yield one dict per (pose, side, contact) with the :data:`CSV_COLUMNS` keys (units in names).

        A pose without a solution (status "no rail below a wheel" or "no bracket") gets one row per
        wheel with n_contacts = 0 and empty roll, dz and contact fields; a pose whose roll did not
        converge to eps_t keeps the best roll found (see ``status``).
        """
        wy, ry = self.wheel_lateral_mm(), self.rail_lateral_mm()

        def fmt(value, spec):
            return format(float(value) + 0.0, spec)  # + 0.0 turns -0.0 into 0.0

        for b in range(self.n_poses):
            solved = int(self.status[b]) not in (ids.STATUS_NO_BRACKET, ids.STATUS_NO_CONTACT)
            base = {
                "pose": b,
                "y_mm": fmt(self.y[b] * 1e3, ".6f"),
                "yaw_mrad": fmt(self.yaw[b] * 1e3, ".6f"),
                "roll_rad": fmt(self.roll[b], ".9e") if solved else "",
                "dz_mm": fmt(self.dz[b] * 1e3, ".6f") if solved else "",
            }
            for k in range(2):
                nc = int(self.n_contacts[b, k]) if solved else 0
                if nc == 0:
                    yield {**base, "side": SIDE_NAMES[k], "n_contacts": 0, "contact": "", "wheel_y_mm": "",
                           "rail_y_mm": "", "rolling_radius_mm": "", "contact_angle_rad": "", "gap_mm": ""}
                for c in range(nc):
                    yield {
                        **base,
                        "side": SIDE_NAMES[k],
                        "n_contacts": nc,
                        "contact": c,
                        "wheel_y_mm": fmt(wy[b, k, c], ".6f"),
                        "rail_y_mm": fmt(ry[b, k, c], ".6f"),
                        "rolling_radius_mm": fmt(self.contact["rolling_radius"][b, k, c] * 1e3, ".6f"),
                        "contact_angle_rad": fmt(self.contact["contact_angle"][b, k, c], ".9f"),
                        "gap_mm": fmt(max(self.contact["gap"][b, k, c], 0.0) * 1e3, ".9f"),
                    }

    def write_csv(self, path) -> Path:
        """Write :meth:`rows` as CSV (the :data:`CSV_COLUMNS` header, CRLF line ends as csv writes).

        The same bytes as ``csv.DictWriter(...).writerows(self.rows())`` (tested), built column by
        column: 6x faster on 32,000 poses (no dict per row; no field needs quoting).
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as fh:
            fh.write(",".join(CSV_COLUMNS) + "\r\n")
            for start in range(0, self.n_poses, _CSV_BLOCK):
                lines = self._csv_lines(slice(start, min(start + _CSV_BLOCK, self.n_poses)))
                if lines:
                    fh.write("\r\n".join(lines) + "\r\n")
        return path

    def _csv_lines(self, poses: slice) -> list[str]:
        """The CSV lines (no line ends) of poses ``poses``, in :meth:`rows` order."""
        b_idx = np.arange(self.n_poses)[poses]
        if b_idx.size == 0:
            return []
        status = self.status[b_idx].astype(np.int64)
        solved = ~np.isin(status, (ids.STATUS_NO_BRACKET, ids.STATUS_NO_CONTACT))
        nc = np.where(solved[:, None], self.n_contacts[b_idx].astype(np.int64), 0)  # (m, 2)
        per_side = np.maximum(nc, 1)
        # One entry per output row: pose b, side k, contact slot c (-1: the empty row of a wheel).
        rb = np.repeat(np.repeat(b_idx, 2), per_side.ravel())
        rk = np.repeat(np.tile([0, 1], len(b_idx)), per_side.ravel())
        starts = np.repeat(np.cumsum(per_side.ravel()) - per_side.ravel(), per_side.ravel())
        rc = np.arange(len(rb)) - starts
        rnc = np.repeat(nc.ravel(), per_side.ravel())
        rc = np.where(rnc == 0, -1, rc)
        rsolved = np.repeat(np.repeat(solved, 2), per_side.ravel())

        def col(values, spec, mask=None):
            vals = (np.asarray(values, dtype=np.float64) + 0.0).tolist()  # + 0.0 turns -0.0 into 0.0
            if mask is None:
                return [format(v, spec) for v in vals]
            return [format(v, spec) if m else "" for v, m in zip(vals, mask.tolist())]

        has = rc >= 0
        c = np.maximum(rc, 0)
        wy, ry = self.wheel_lateral_mm(), self.rail_lateral_mm()
        pick = lambda arr: arr[rb, rk, c]  # noqa: E731
        columns = [
            [str(v) for v in rb.tolist()],
            col(self.y[rb] * 1e3, ".6f"),
            col(self.yaw[rb] * 1e3, ".6f"),
            col(self.roll[rb], ".9e", rsolved),
            col(self.dz[rb] * 1e3, ".6f", rsolved),
            [SIDE_NAMES[k] for k in rk.tolist()],
            [str(v) for v in rnc.tolist()],
            [str(v) if v >= 0 else "" for v in rc.tolist()],
            col(pick(wy), ".6f", has),
            col(pick(ry), ".6f", has),
            col(pick(self.contact["rolling_radius"]) * 1e3, ".6f", has),
            col(pick(self.contact["contact_angle"]), ".9f", has),
            col(np.maximum(pick(self.contact["gap"]), 0.0) * 1e3, ".9f", has),
        ]
        return [",".join(fields) for fields in zip(*columns)]

    def status_summary(self) -> dict:
        """{status text: count} over all poses."""
        codes, counts = np.unique(self.status, return_counts=True)
        return {ids.STATUS_TEXT.get(int(c), str(c)): int(n) for c, n in zip(codes, counts)}


def _as_pose_arrays(y, yaw):
    y = np.atleast_1d(np.asarray(y, dtype=np.float64))
    yaw = np.atleast_1d(np.asarray(yaw, dtype=np.float64))
    if yaw.size == 1 and y.size > 1:
        yaw = np.full_like(y, yaw.item())
    if y.shape != yaw.shape or y.ndim != 1:
        raise ConfigError(f"poses: y and yaw must be 1-D arrays of equal length, got {y.shape} and {yaw.shape}")
    if y.size == 0:
        raise ConfigError("poses: at least one pose is needed")
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(yaw))):
        raise ConfigError("poses: y and yaw must be finite numbers")
    if np.any(np.abs(y) > 0.1):
        raise ConfigError("poses: |y| must be below 100 mm (lateral displacement is given in metres)")
    if np.any(np.abs(yaw) > 0.2):
        raise ConfigError("poses: |yaw| must be below 0.2 rad (200 mrad)")
    return np.ascontiguousarray(y), np.ascontiguousarray(yaw)


def window_half(n_points: int) -> int:
    """Half-width [wheel points] of the windowed roll iteration's search window: WINDOW_HALF_SHARE
    of n, at least WINDOW_HALF_MIN (a window whose minimum reaches its edge is widened)."""
    return max(WINDOW_HALF_MIN, int(round(WINDOW_HALF_SHARE * n_points)))


def solve_static_taichi(model: ContactModel, y, yaw, options: ContactOptions, *, return_distance=False) -> dict:
    """Run :func:`kernel_static_contact` (one launch for all poses); same dict as the reference.

    The model's tables are uploaded to the device on the first call and reused afterwards
    (:func:`taichi_wr.types.device_model`).
    """
    dev = device_model(model)
    from taichi_wr.geometry._kernels import StaticSearch, kernel_static_contact  # noqa: PLC0415 - after ti.init

    nb = len(y)
    n = model.n_points
    pose = np.zeros((nb, ids.P_NCOL))
    side = np.zeros((nb, 2, ids.S_NCOL))
    contact = np.zeros((nb, 2, ids.MAX_CONTACTS, ids.C_NCOL))
    dshape = (nb, 2, n) if return_distance else (1, 1, 1)
    dist = np.zeros(dshape)
    dist_y = np.zeros(dshape)
    approach = np.atleast_1d(np.asarray(options.approach, dtype=np.float64))
    key = ("static", options, float(model.layout.r0_mean), float(model.layout.tape_line_y), bool(return_distance))
    search = dev.structs.get(key)
    if search is None:  # building a struct argument costs ~0.1 ms: once per model and options
        search = dev.structs[key] = StaticSearch(
            zc0=float(model.layout.r0_mean),
            eps_t=float(options.eps_t),
            eps_s=float(options.eps_s),
            roll_slope=2.0 * float(model.layout.tape_line_y),
            roll_bracket=float(options.roll_bracket),
            max_iter=int(options.max_iter),
            single_point=int(bool(options.single_point)),
            store_distance=int(bool(return_distance)),
            prescribed_roll=int(options.roll is not None),
            roll_value=float(options.roll or 0.0),
            window_half=window_half(n) if options.search == "windowed" else 0,
        )
    kernel_static_contact(dev.pack, search, y, yaw, approach, pose, side, contact, dist, dist_y)
    out = {"pose": pose, "side": side, "contact": contact}
    if return_distance:
        out["distance"] = dist
        out["distance_y"] = dist_y
    return out


def solve_static(
    model: ContactModel,
    y,
    yaw,
    options: ContactOptions | None = None,
    *,
    backend: str = "taichi",
    return_distance: bool = False,
) -> StaticContactResult:
    """Rigid multi-point contact geometry for B poses (method.md sections 3-6).

    Args:
        model: from :func:`taichi_wr.layout.build_contact_model`.
        y: (B,) lateral displacements [m] (left positive). yaw: (B,) or scalar yaw [rad].
        options: :class:`ContactOptions` (defaults: eps_t 1e-9 m, approach 6.89e-5 m, eps_s 0.05).
        backend: "taichi" (one kernel launch) or "numpy" (the reference implementation).
        return_distance: also return the distance function of every wheel point.
    """
    options = options or ContactOptions()
    y, yaw = _as_pose_arrays(y, yaw)
    if model.wheel.shape[0] not in (1, len(y)):
        raise ConfigError(f"model: {model.wheel.shape[0]} profile sets cannot be broadcast over {len(y)} poses")
    if backend == "taichi":
        raw = solve_static_taichi(model, y, yaw, options, return_distance=return_distance)
    elif backend == "numpy":
        from taichi_wr.geometry.reference import solve_static_numpy  # noqa: PLC0415

        raw = solve_static_numpy(model, y, yaw, options, return_distance=return_distance)
    else:
        raise ConfigError(f"backend: expected 'taichi' or 'numpy', got {backend!r}")
    return result_from_raw(model, y, yaw, raw)


def result_from_raw(model, y, yaw, raw) -> StaticContactResult:
    pose, side, contact = raw["pose"], raw["side"], raw["contact"]
    status = pose[:, ids.P_STATUS].astype(np.int64)
    # A pose without a solution (no bracket for the roll iteration, no rail below a wheel) is a
    # state: no contact is reported for it in memory either (the kernels evaluate the contacts at
    # the best roll found, which is no first-contact pose), as in rows() and the CSV.
    unsolved = np.isin(status, (ids.STATUS_NO_BRACKET, ids.STATUS_NO_CONTACT))[:, None]
    n_contacts = np.where(unsolved, 0, side[:, :, ids.S_NCONT].astype(np.int64))
    valid = np.arange(ids.MAX_CONTACTS)[None, None, :] < n_contacts[:, :, None]
    fields = {name: np.where(valid, contact[..., col], 0.0) for name, col in _CONTACT_FIELDS.items()}
    distance = raw.get("distance")
    if distance is not None:
        distance = np.where(distance >= 0.5 * ids.BIG, np.inf, distance)
    return StaticContactResult(
        model=model,
        y=y,
        yaw=yaw,
        roll=pose[:, ids.P_ROLL],
        dz=pose[:, ids.P_ZC] - model.layout.r0_mean,
        status=status,
        iterations=pose[:, ids.P_ITER].astype(np.int64),
        residual=pose[:, ids.P_RESID],
        n_contacts=n_contacts,
        overflow=(side[:, :, ids.S_OVERFLOW] > 0.5) & ~unsolved,
        c1=np.where(unsolved, -1, side[:, :, ids.S_C1].astype(np.int64)),
        dmin=np.where(side[:, :, ids.S_DMIN] >= 0.5 * ids.BIG, np.inf, side[:, :, ids.S_DMIN]),
        contact=fields,
        valid=valid,
        distance=distance,
        distance_y=raw.get("distance_y"),
        resolved=pose[:, ids.P_RESOLVED] > 0.5,
    )


def ok_fraction(result: StaticContactResult) -> float:
    """Fraction of poses whose roll iteration converged."""
    return float(np.mean(result.status == ids.STATUS_OK))


def rail_state_array(n_poses: int, rail_dy=0.0, rail_dz=0.0, rail_roll=0.0) -> np.ndarray:
    """Rail states (R, 2, RAIL_STATE_NCOL) from per-quantity scalars, (2,) per side or (B, 2).

    Displacements in m (|value| < 50 mm), roll in rad (|value| < 0.1); rates are zero.
    """
    rails = np.zeros((1, 2, RAIL_STATE_NCOL))
    limits = {"rail_dy": 0.05, "rail_dz": 0.05, "rail_roll": 0.1}
    for j, (name, value) in enumerate((("rail_dy", rail_dy), ("rail_dz", rail_dz), ("rail_roll", rail_roll))):
        arr = np.asarray(value, dtype=np.float64)
        if arr.ndim == 0:
            arr = np.full((1, 2), float(arr))
        elif arr.shape == (2,):
            arr = arr[None, :]
        elif arr.shape != (n_poses, 2):
            raise ConfigError(f"rail displacements ({name}): expected a scalar, (2,) or ({n_poses}, 2), got shape {arr.shape}")
        if not np.all(np.isfinite(arr)) or np.any(np.abs(arr) > limits[name]):
            unit = "rad" if name == "rail_roll" else "m"
            raise ConfigError(f"rail displacements ({name}): expected finite values with |value| < {limits[name]} {unit}")
        if arr.shape[0] > rails.shape[0]:
            rails = np.broadcast_to(rails, (arr.shape[0], 2, RAIL_STATE_NCOL)).copy()
        rails[:, :, j] = arr  # (1, 2) broadcasts over the poses
    return np.ascontiguousarray(rails)


class _AtPoseLaunch:
    """Buffers and a prepared launch (_runtime.prepare_launch) of kernel_contact_at_pose for one
    small batch shape: Taichi's per-launch argument setting (~0.2 ms) is what a small call costs
    most. The lock lets threads take turns on the buffers."""

    def __init__(self, dev, search, nb: int, n_rail: int):
        self.pose = np.zeros((nb, 4))
        self.rails = np.zeros((n_rail, 2, RAIL_STATE_NCOL))
        self.side = np.zeros((nb, 2, ids.S_NCOL))
        self.contact = np.zeros((nb, 2, ids.MAX_CONTACTS, C_NCOL_FORCES))
        from taichi_wr import _runtime  # noqa: PLC0415
        from taichi_wr.geometry._kernels import kernel_contact_at_pose  # noqa: PLC0415

        args = (dev.pack, search, self.pose, self.rails, self.side, self.contact, dev.scratch(nb), True)
        self.launch = _runtime.LazyLaunch(kernel_contact_at_pose, args)
        self.lock = threading.Lock()


def _at_pose_small(dev, key, search, pose: np.ndarray, rails: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(side, contact) of kernel_contact_at_pose for B <= SERIAL_MAX poses, fresh arrays; the
    launch is prepared on the second call with the same shapes (_runtime.LazyLaunch)."""
    slot_key = (*key, pose.shape[0], rails.shape[0])
    slot = dev.structs.get(slot_key)
    if slot is None:
        slot = dev.structs[slot_key] = _AtPoseLaunch(dev, search, pose.shape[0], rails.shape[0])
    with slot.lock:
        np.copyto(slot.pose, pose)
        np.copyto(slot.rails, rails)
        slot.side.fill(0.0)
        slot.contact.fill(0.0)
        slot.launch()
        return slot.side.copy(), slot.contact.copy()


def solve_at_pose(
    model: ContactModel,
    y,
    dz,
    roll,
    yaw,
    rail_dy=0.0,
    rail_dz=0.0,
    *,
    rail_roll=0.0,
    eps_s: float = 0.05,
    single_point: bool = False,
    backend: str = "taichi",
) -> StaticContactResult:
    """Contacts of B wheelsets at given poses on given rail displacements (no roll iteration).

    This is the evaluation a vehicle-dynamics step makes: the wheelset pose comes from its
    equations of motion and the rails from the track model. Every minimum of the distance
    function that penetrates is a contact candidate (eq 12 with eps_d = -dmin, eq 14-15 evaluated
    directly at the pose), merged or kept apart by eq 18-19.

    Args:
        y: (B,) lateral displacement [m]. dz: (B,) wheelset-centre height above the track plane
            minus the mean nominal radius [m] (as ``StaticContactResult.dz``). roll, yaw: (B,) [rad].
        rail_dy, rail_dz: rail displacements [m], scalars, (2,) per side [left, right], or (B, 2).
        rail_roll: rail roll (torsion) [rad], right-hand about +x, about each rail's pivot
            (layout.GRID_PIVOT_Q/Z); same shapes.
        eps_s: eq 19 slope difference. single_point: C1 only.

    Returns:
        StaticContactResult with status 0, iterations 0, ``dmin`` (< 0: penetrating),
        ``vertical_overlap`` and ``normal_approach`` filled in.
    """
    y, yaw = _as_pose_arrays(y, yaw)
    if model.wheel.shape[0] not in (1, len(y)):
        raise ConfigError(f"model: {model.wheel.shape[0]} profile sets cannot be broadcast over {len(y)} poses")
    dz_a = np.broadcast_to(np.asarray(dz, dtype=np.float64), y.shape)
    roll_a = np.broadcast_to(np.asarray(roll, dtype=np.float64), y.shape)
    if not (np.all(np.isfinite(dz_a)) and np.all(np.isfinite(roll_a))):
        raise ConfigError("poses: dz and roll must be finite numbers")
    if np.any(np.abs(dz_a) > 0.1) or np.any(np.abs(roll_a) > 0.2):
        raise ConfigError("poses: expected |dz| < 0.1 m and |roll| < 0.2 rad")
    rails = rail_state_array(len(y), rail_dy, rail_dz, rail_roll)
    pose = np.ascontiguousarray(np.stack([y, dz_a + model.layout.r0_mean, roll_a, yaw], axis=1))
    nb = len(y)
    if backend == "taichi":
        dev = device_model(model)
        from taichi_wr.geometry._kernels import AtPoseSearch, kernel_contact_at_pose  # noqa: PLC0415

        key = ("at-pose", float(eps_s), bool(single_point))
        search = dev.structs.get(key)
        if search is None:
            search = dev.structs[key] = AtPoseSearch(eps_s=float(eps_s), single_point=int(bool(single_point)))
        if nb <= SERIAL_MAX:
            side, contact = _at_pose_small(dev, key, search, pose, rails)
        else:
            side = np.zeros((nb, 2, ids.S_NCOL))
            contact = np.zeros((nb, 2, ids.MAX_CONTACTS, C_NCOL_FORCES))
            kernel_contact_at_pose(dev.pack, search, pose, rails, side, contact, dev.scratch(nb), False)
    elif backend == "numpy":
        from taichi_wr.geometry.reference import contact_at_pose_numpy  # noqa: PLC0415

        out = contact_at_pose_numpy(model, pose, rails, ContactOptions(eps_s=eps_s, single_point=single_point))
        side, contact = out["side"], out["contact"]
    else:
        raise ConfigError(f"backend: expected 'taichi' or 'numpy', got {backend!r}")
    pose_out = np.zeros((nb, ids.P_NCOL))
    pose_out[:, ids.P_ROLL] = roll_a
    pose_out[:, ids.P_ZC] = pose[:, 1]
    pose_out[:, ids.P_RESID] = np.abs(side[:, 0, ids.S_DMIN] - side[:, 1, ids.S_DMIN])
    res = result_from_raw(model, y, yaw, {"pose": pose_out, "side": side, "contact": contact[..., : ids.C_NCOL]})
    res.vertical_overlap = np.where(res.valid, contact[..., C_VERTICAL_OVERLAP], 0.0)
    res.normal_approach = np.where(res.valid, contact[..., C_NORMAL_APPROACH], 0.0)
    with np.errstate(invalid="ignore"):  # inf - inf where both wheels have no rail below
        residual = np.abs(res.dmin[:, 0] - res.dmin[:, 1])
    res.residual = np.where(np.isfinite(res.dmin).all(axis=1), residual, np.inf)  # inf where a wheel has no rail below
    return res

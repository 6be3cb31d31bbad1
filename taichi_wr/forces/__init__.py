"""Forces at a pose: contacts found by the geometry turned into wheel-rail forces (paper section 5.3).

One call takes B wheelset poses and motions and the rail states under them, finds the contacts
(multi-point by eq 10-19, or single-point), and returns per contact the normal force from the
normal approach (Hertz N = C_H delta^1.5, paper eq 23-24; or the paper's G-law of eq 16-17), the
creepages, the Kalker/Shen-Hedrick-Elkins creep forces, and per wheel and per wheelset the resultant
force and moment about the wheelset centre in the track frame. :func:`forces_at_pose` is the plain
call; :class:`ForceEvaluator` keeps its buffers and kernel arguments for repeated calls (the model's
tables are uploaded to the device once per model in either case). The ``@ti.func`` core
(``_kernels.wheelset_forces``) is what the time-stepping kernel calls. docs/forces.md.

Importing this package does not start Taichi.
"""

from __future__ import annotations

import threading

import numpy as np

from taichi_wr.errors import ConfigError
from taichi_wr.mechanics import ContactParameters
from taichi_wr.mechanics.hertz import _G_LAW
from taichi_wr.types import (
    MOT_NCOL,
    NORMAL_LAW_G_CONICAL,
    NORMAL_LAW_HERTZ,
    NORMAL_LAWS,
    POSE_NCOL,
    RAIL_STATE_NCOL,
    SERIAL_MAX,
    Contacts,
    device_model,
)

__all__ = ["ForceEvaluator", "forces_at_pose", "normal_law_code"]




def normal_law_code(name: str) -> int:
    """types.NORMAL_LAW_* of a law name: "hertz" (default), "g-worn" or "g-conical"."""
    if name not in NORMAL_LAWS:
        raise ConfigError(f"normal_law: expected one of {', '.join(NORMAL_LAWS)}, got {name!r}")
    return NORMAL_LAWS[name]


def _g_law(code: int) -> tuple[float, float]:
    """(coefficient [m N^-2/3 at R = 1 m], exponent) of the G-law (mechanics.hertz._G_LAW)."""
    if code == NORMAL_LAW_HERTZ:
        return 0.0, 0.0
    coef, expo = _G_LAW["conical" if code == NORMAL_LAW_G_CONICAL else "worn"]
    return coef * 1e-8, expo


def _as_array(value, shape, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != shape:
        raise ConfigError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name}: expected finite values")
    return np.ascontiguousarray(arr)


def check_inputs(n_wheelsets: int, pose, motion, rails) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated (pose (B, 4), motion (B, 8), rails (R, 2, 6)) arrays; ConfigError naming the input."""
    pose = _as_array(pose, (n_wheelsets, POSE_NCOL), "pose")
    motion = _as_array(motion, (n_wheelsets, MOT_NCOL), "motion")
    if rails is None:
        rails = np.zeros((1, 2, RAIL_STATE_NCOL))
    rails = np.asarray(rails, dtype=np.float64)
    if rails.ndim != 3 or rails.shape[0] not in (1, n_wheelsets) or rails.shape[1:] != (2, RAIL_STATE_NCOL):
        raise ConfigError(f"rails: expected shape (1 or {n_wheelsets}, 2, {RAIL_STATE_NCOL}), got {rails.shape}")
    if not np.all(np.isfinite(rails)):
        raise ConfigError("rails: expected finite values")
    if np.any(np.abs(pose[:, :2]) > 0.1) or np.any(np.abs(pose[:, 2:]) > 0.2):
        raise ConfigError("pose: expected |y|, |dz| < 0.1 m and |roll|, |yaw| < 0.2 rad")
    if np.any(np.abs(rails[:, :, :2]) > 0.05) or np.any(np.abs(rails[:, :, 2]) > 0.1):
        raise ConfigError("rails: expected displacements below 50 mm and |roll| < 0.1 rad")
    return pose, motion, np.ascontiguousarray(rails)


def pack_parameters(params: ContactParameters, device, *, normal_law: int, single_point: bool, eps_s: float,
                    zc_offset: float, window_skin: float = 0.0, profile_set: int = -1) -> np.ndarray:
    """The kernel's parameter row (1, PAR_NCOL) (forces._kernels.PAR_* layout) [SI units].

    profile_set: -1 (default) = wheelset b uses profile set b % P; >= 0 = that profile set.
    """
    from taichi_wr.forces import _kernels as k  # noqa: PLC0415 - Taichi is running

    g_coef, g_expo = _g_law(normal_law)
    par = np.zeros(k.PAR_NCOL)
    par[k.PAR_E_STAR] = params.composite_modulus
    par[k.PAR_SHEAR_MODULUS] = params.shear_modulus
    par[k.PAR_POISSON] = params.poisson_ratio
    par[k.PAR_FRICTION] = params.friction_coefficient
    par[k.PAR_KALKER_FACTOR] = params.kalker_factor
    par[k.PAR_MIN_VREF] = params.min_reference_speed
    par[k.PAR_EFFECTIVE_RADIUS] = float(bool(params.effective_rolling_radius))
    par[k.PAR_HERTZ_S_MIN] = device.hertz_s_min
    par[k.PAR_HERTZ_STEP] = device.hertz_step
    par[k.PAR_EPS_S] = eps_s
    par[k.PAR_SINGLE_POINT] = float(bool(single_point))
    par[k.PAR_NORMAL_LAW] = float(normal_law)
    par[k.PAR_G_COEF] = g_coef
    par[k.PAR_G_EXPO] = g_expo
    par[k.PAR_ZC_OFFSET] = zc_offset
    par[k.PAR_WINDOW_SKIN] = window_skin
    par[k.PAR_LATERAL_CURV] = float(params.lateral_curvature == "overlap")
    par[k.PAR_PROFILE_SET] = float(int(profile_set))
    return par[None, :]


class ForceEvaluator:
    """Repeated forces-at-a-pose calls for B wheelsets on one contact model.

    Builds the device model (once per model), the kernel's option and material structs and the
    output buffers once; each call passes the three input arrays and returns a :class:`Contacts`
    whose arrays are overwritten by the next call (copy them to keep them); the slots beyond a
    wheel's contact count may hold an earlier call's values (``Contacts.valid``, ``Contacts.field``).

    Args:
        model: :class:`taichi_wr.layout.ContactModel` (P = 1 or B profile sets).
        n_wheelsets: B.
        params: :class:`ContactParameters` (material, friction, Kalker factor, rolling curvature).
        normal_law: "hertz" (default), "g-worn" or "g-conical". single_point: C1 only (the classic
        method). eps_s: eq 19 slope difference.
    """

    def __init__(self, model, n_wheelsets: int, *, params: ContactParameters | None = None,
                 normal_law: str = "hertz", single_point: bool = False, eps_s: float = 0.05):
        if not (isinstance(n_wheelsets, (int, np.integer)) and n_wheelsets >= 1):
            raise ConfigError(f"n_wheelsets: expected a positive integer, got {n_wheelsets!r}")
        if model.wheel.shape[0] not in (1, n_wheelsets):
            raise ConfigError(f"model: {model.wheel.shape[0]} profile sets cannot be broadcast over {n_wheelsets} wheelsets")
        if not (np.isfinite(eps_s) and eps_s >= 0):
            raise ConfigError(f"eps_s: expected a slope difference >= 0, got {eps_s!r}")
        self.model = model
        self.n_wheelsets = int(n_wheelsets)
        self.params = params if params is not None else ContactParameters()
        self.normal_law = normal_law_code(normal_law)
        self.single_point = bool(single_point)
        self.eps_s = float(eps_s)
        self.device = device_model(model)
        self._par = pack_parameters(self.params, self.device, normal_law=self.normal_law,
                                    single_point=self.single_point, eps_s=self.eps_s, zc_offset=model.layout.r0_mean)
        self.contacts = Contacts.empty(self.n_wheelsets)
        self._scratch = self.device.scratch(self.n_wheelsets)
        # The kernel reads its inputs from these buffers: from the second call on, a prepared launch
        # (_runtime.prepare_launch) is bound to them, so each call copies the inputs in and relaunches
        # without Taichi's per-call argument setting (~0.2 ms of a ~0.5 ms call at B = 4). One
        # buffer and launch per rails row count (1 or B).
        self._pose = np.zeros((self.n_wheelsets, POSE_NCOL))
        self._motion = np.zeros((self.n_wheelsets, MOT_NCOL))
        self._rails: dict[int, np.ndarray] = {}
        self._launch: dict[int, object] = {}
        #: Held by forces_at_pose around a call on a shared evaluator (the buffers are the call's).
        self.lock = threading.Lock()

    def _kernel_args(self, n_rail: int) -> tuple:
        c = self.contacts
        return (self.device.pack, self._par, self._pose, self._motion, self._rails[n_rail],
                c.contact, c.side, c.wheel, c.wheelset, self._scratch, self.n_wheelsets <= SERIAL_MAX)

    def __call__(self, pose, motion, rails=None, *, check: bool = True) -> Contacts:
        """Evaluate: pose (B, 4) types.POSE_*, motion (B, 8) types.MOT_*, rails (1 or B, 2, 6) types.RAIL_*.

        check=False skips the validation (the caller guarantees shapes (B, 4), (B, 8), (1 or B, 2, 6)
        and finite values within check_inputs' ranges).
        """
        if check:
            pose, motion, rails = check_inputs(self.n_wheelsets, pose, motion, rails)
        elif rails is None:
            rails = np.zeros((1, 2, RAIL_STATE_NCOL))
        n_rail = rails.shape[0]
        if n_rail not in self._launch:
            from taichi_wr import _runtime  # noqa: PLC0415
            from taichi_wr.forces._kernels import kernel_forces_at_pose  # noqa: PLC0415

            self._rails[n_rail] = np.zeros((n_rail, 2, RAIL_STATE_NCOL))
            self._launch[n_rail] = _runtime.LazyLaunch(kernel_forces_at_pose, self._kernel_args(n_rail))
        np.copyto(self._pose, pose)
        np.copyto(self._motion, motion)
        np.copyto(self._rails[n_rail], rails)
        self._launch[n_rail]()
        return self.contacts


#: How many evaluators forces_at_pose keeps per model (by batch size and options).
EVALUATOR_CACHE_SIZE = 8


def _evaluator(model, n_wheelsets, params, normal_law, single_point, eps_s) -> ForceEvaluator:
    """forces_at_pose's evaluator for these options, kept on the model's device copy so that
    repeated calls reuse its buffers and prepared launch (the least recently used one beyond
    EVALUATOR_CACHE_SIZE is dropped). Each has a lock: calls from several threads take turns."""
    cache = device_model(model).evaluators
    key = (int(n_wheelsets), params, normal_law, bool(single_point), float(eps_s))
    ev = cache.pop(key, None)
    if ev is None:
        ev = ForceEvaluator(model, n_wheelsets, params=params, normal_law=normal_law, single_point=single_point,
                            eps_s=eps_s)
    cache[key] = ev
    while len(cache) > EVALUATOR_CACHE_SIZE:
        cache.pop(next(iter(cache)))
    return ev


def forces_at_pose(model, pose, motion, rails=None, *, params: ContactParameters | None = None,
                   normal_law: str = "hertz", single_point: bool = False, eps_s: float = 0.05,
                   backend: str = "taichi") -> Contacts:
    """Contacts and wheel-rail forces of B wheelsets at given poses, motions and rail states.

    Args:
        model: :class:`taichi_wr.layout.ContactModel`.
        pose: (B, 4) [y m, dz m, roll rad, yaw rad] (types.POSE_*; dz as StaticContactResult.dz).
        motion: (B, 8) [V, y', z', roll', yaw', Omega, kappa, frame roll rate] (types.MOT_*).
        rails: None (rigid track) or (1 or B, 2, 6) [dy, dz, roll, dy', dz', roll'] per side.
        params, normal_law, single_point, eps_s: see :class:`ForceEvaluator`.
        backend: "taichi" (one kernel launch) or "numpy" (the reference).

    Returns:
        :class:`taichi_wr.types.Contacts` (fresh arrays; the slots beyond a wheel's contact count are 0).
    """
    pose = np.atleast_2d(np.asarray(pose, dtype=np.float64))
    nb = pose.shape[0]
    pose, motion, rails = check_inputs(nb, pose, motion, rails)
    params = params if params is not None else ContactParameters()
    if backend == "taichi":
        ev = _evaluator(model, nb, params, normal_law, single_point, eps_s)
        with ev.lock:
            res = ev(pose, motion, rails, check=False)
            contact = res.contact.copy()
            contact[~res.valid] = 0.0  # the slots beyond each wheel's count hold an earlier call's values
            return Contacts(contact, res.side.copy(), res.wheel.copy(), res.wheelset.copy())
    if backend == "numpy":
        from taichi_wr.forces.reference import forces_at_pose_numpy  # noqa: PLC0415

        return forces_at_pose_numpy(model, pose, motion, rails, params, eps_s=eps_s, single_point=single_point,
                                    normal_law=normal_law_code(normal_law))
    raise ConfigError(f"backend: expected 'taichi' or 'numpy', got {backend!r}")

"""Splines through profiles (:class:`ProfileSpline`) and wheel discretisation (:func:`discretise_wheel`).

Plain numpy/scipy; never imports Taichi.

Curvature sign
--------------
``curvature = -h'' / (1 + h'^2)^1.5`` for both kinds: positive where the surface is **convex**
(bulges toward the other body). A crowned wheel tread (h has a local maximum, toward the rail) and
a rail crown (h up, local maximum) both have positive curvature; a hollow-worn tread and a flange
root are negative. A circle of radius R bulging toward the other body has curvature +1/R.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline, make_smoothing_spline

from taichi_wr.errors import ConfigError
from taichi_wr.profiles.canonical import Profile

__all__ = ["ProfileSpline", "WheelPoints", "discretise_wheel"]


# ---------------------------------------------------------------------------------------------
# Splines
# ---------------------------------------------------------------------------------------------


#: Largest distance [m] a smoothing spline may depart from the profile's points (0.1 mm): measured
#: profiles are noisy by a few micrometres; a fit further off changes the contact geometry itself.
MAX_SMOOTHING_DEVIATION = 1e-4


class ProfileSpline:
    """A C2 cubic spline through a profile, with slope and curvature.

    Args:
        profile: the :class:`Profile`.
        smoothing: 0 (default) = interpolating cubic spline (``scipy.interpolate.CubicSpline``,
            not-a-knot ends), exact at the nodes. > 0 = smoothing spline
            (``scipy.interpolate.make_smoothing_spline`` with ``lam=smoothing``), fitted to the
            profile **in millimetres** (u_mm, h_mm), so the value is independent of our SI storage.
            A profile's ``suggested_smoothing`` is not applied automatically.

    Evaluation (``u`` in m, any shape): :meth:`height` [m], :meth:`slope` dh/du [-],
    :meth:`curvature` [1/m] (= ``-h''/(1+h'^2)^1.5``, positive convex; see the module docstring).
    Outside ``[u_min, u_max]`` the functions return the value at the nearest end (clamped; finite,
    but not geometry): callers must mask with :meth:`inside` (a wheel point beyond the rail has no
    rail below it).
    """

    def __init__(self, profile: Profile, *, smoothing: float = 0.0):
        if not isinstance(profile, Profile):
            raise ConfigError(f"ProfileSpline needs a Profile, got {type(profile).__name__}")
        smoothing = float(smoothing)
        if not math.isfinite(smoothing) or smoothing < 0.0:
            raise ConfigError(f"smoothing = {smoothing!r}: expected a finite value >= 0")
        self.profile = profile
        self.smoothing = smoothing
        self.kind = profile.kind
        u_mm = profile.u * 1000.0
        h_mm = profile.h * 1000.0
        if smoothing == 0.0:
            spl = CubicSpline(u_mm, h_mm, bc_type="not-a-knot")
            self._d = (spl, spl.derivative(1), spl.derivative(2))
            self._breaks_mm = np.asarray(spl.x)
        else:
            try:
                with np.errstate(all="ignore"):  # an overflow shows as non-finite values, checked next
                    bs = make_smoothing_spline(u_mm, h_mm, lam=smoothing)
                    fit = bs(u_mm)
                finite = bool(np.all(np.isfinite(fit)) and np.all(np.isfinite(bs.c)))
            except (ValueError, np.linalg.LinAlgError):  # SciPy's own overflow ("must not contain infs")
                finite = False
            if not finite:
                raise ConfigError(f"smoothing = {smoothing!r}: the smoothing spline of {profile.name or profile.source} "
                                  "overflows (non-finite values); use a smaller value")
            dev = np.abs(fit - h_mm)
            i = int(np.argmax(dev))
            if dev[i] > MAX_SMOOTHING_DEVIATION * 1e3:
                raise ConfigError(
                    f"smoothing = {smoothing!r}: the spline of {profile.name or profile.source} departs "
                    f"{dev[i]:.3g} mm from its points (at u = {u_mm[i]:.4g} mm); more than "
                    f"{MAX_SMOOTHING_DEVIATION * 1e3:g} mm flattens the profile (a flange toward a line): use a smaller value"
                )
            self._d = (bs, bs.derivative(1), bs.derivative(2))
            self._breaks_mm = np.unique(bs.t[3:-3])
        self.u_min = profile.u_min
        self.u_max = profile.u_max

    def inside(self, u):
        """Boolean mask (shape of ``u``): True where ``u_min <= u <= u_max``."""
        u = np.asarray(u, dtype=np.float64)
        return (u >= self.u_min) & (u <= self.u_max)

    def _eval(self, order: int, u):
        u_mm = np.clip(np.asarray(u, dtype=np.float64), self.u_min, self.u_max) * 1000.0
        return np.asarray(self._d[order](u_mm), dtype=np.float64)

    def height(self, u):
        """h(u) [m] (wheel: r - r0 outward; rail: up), same shape as ``u`` [m]."""
        return self._eval(0, u) / 1000.0

    def slope(self, u):
        """dh/du [-], same shape as ``u`` [m]."""
        return self._eval(1, u)

    def second_derivative(self, u):
        """d2h/du2 [1/m], same shape as ``u`` [m]."""
        return self._eval(2, u) * 1000.0

    def curvature(self, u):
        """Signed curvature [1/m], ``-h''/(1+h'^2)^1.5``: positive where convex toward the other body."""
        s = self.slope(u)
        return -self.second_derivative(u) / (1.0 + s * s) ** 1.5

    @property
    def breakpoints(self) -> np.ndarray:
        """Lateral positions [m] between which the spline is one cubic polynomial, shape ``(m,)``."""
        return self._breaks_mm / 1000.0


# ---------------------------------------------------------------------------------------------
# Discretisation of the wheel
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class WheelPoints:
    """The discretised wheel profile (the paper's points i = 1..n), all shape ``(n,)``.

    Attributes:
        u: lateral coordinate [m] (canonical, increasing).
        h: ``r - r0`` [m], positive outward.
        slope: dh/du [-] (tan of the profile slope angle).
        curvature: signed curvature [1/m], positive convex.
    """

    u: np.ndarray
    h: np.ndarray
    slope: np.ndarray
    curvature: np.ndarray


_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


def _arc_integral(spline: ProfileSpline, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Arc length [m] from a to b (arrays, each inside one polynomial piece), 16-point Gauss-Legendre."""
    half = 0.5 * (b - a)
    mid = 0.5 * (a + b)
    x = mid[:, None] + half[:, None] * _GL_X[None, :]
    s = spline.slope(x)
    return half * (np.sqrt(1.0 + s * s) @ _GL_W)


def discretise_wheel(profile_or_spline, n: int, *, spacing: str = "arc") -> WheelPoints:
    """Sample a profile at n points, uniformly in arc length (default) or in the lateral coordinate.

    Args:
        profile_or_spline: a :class:`Profile` (an interpolating spline is built) or a
            :class:`ProfileSpline`.
        n: number of points (>= 2); the first and last are the profile's ends.
        spacing: ``"arc"`` (uniform in arc length along the spline, to about 1e-12 relative) or
            ``"lateral"`` (uniform in u).

    Returns:
        :class:`WheelPoints` with arrays of shape ``(n,)``.

    Raises:
        ConfigError: bad ``n`` or ``spacing``.
    """
    spline = (
        profile_or_spline
        if isinstance(profile_or_spline, ProfileSpline)
        else ProfileSpline(profile_or_spline)
    )
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ConfigError(f"n = {n!r}: expected an integer >= 2")
    if spacing == "lateral":
        u = np.linspace(spline.u_min, spline.u_max, int(n))
    elif spacing == "arc":
        knots = spline.breakpoints
        knots = np.unique(
            np.r_[spline.u_min, knots[(knots > spline.u_min) & (knots < spline.u_max)], spline.u_max]
        )
        pieces = _arc_integral(spline, knots[:-1], knots[1:])
        s_knots = np.r_[0.0, np.cumsum(pieces)]
        total = s_knots[-1]
        targets = np.linspace(0.0, total, int(n))
        j = np.clip(np.searchsorted(s_knots, targets, side="right") - 1, 0, knots.size - 2)
        a, b = knots[j], knots[j + 1]
        frac = (targets - s_knots[j]) / np.where(pieces[j] > 0, pieces[j], 1.0)
        u = a + frac * (b - a)
        for _ in range(50):
            s = spline.slope(u)
            resid = s_knots[j] + _arc_integral(spline, a, u) - targets
            step = resid / np.sqrt(1.0 + s * s)
            u = np.clip(u - step, a, b)
            if np.max(np.abs(step)) <= 1e-15 * max(total, 1e-300):
                break
        u[0], u[-1] = spline.u_min, spline.u_max
    else:
        raise ConfigError(f"spacing = {spacing!r}: expected 'arc' or 'lateral'")
    return WheelPoints(u=u, h=spline.height(u), slope=spline.slope(u), curvature=spline.curvature(u))

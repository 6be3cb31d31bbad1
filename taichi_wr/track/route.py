"""The route: curvature and cant along the track centre line, as NumPy functions and a lookup table.

Layout (physics_reference 4): tangent -> entry clothoid with a linear cant ramp -> circular arc of
radius R with full cant -> exit clothoid with a linear cant ramp -> tangent. ``s`` is the distance
along the centre line from the start of the route [m]; beyond both ends curvature and cant are
extrapolated as constants (so a route that ends on the arc goes on as the arc).

Signs (docs/conventions.md): a **left** curve has curvature +1/R (centre at y = +R); its left rail is
the inner (low) rail, so the right rail is higher and the track frame is rolled **negatively** about
+x (roll is right-hand about +x, left end up positive). A right curve has curvature -1/R and a
positive cant angle. The cant angle is phi_c = asin(h / s0) with h the superelevation and s0 the
rail-centre distance.

Piecewise-linear in s are the curvature (clothoid) and the **cant angle** (the ramp is linear in the
angle). The superelevation ``h = s0 sin(phi)`` then deviates from a straight ramp by at most
``s0 phi_c^3 / (9 sqrt 3)`` = 0.05 mm for 120 mm on 1.5 m: far below track tolerances, and it makes
the Taichi table lookup exact (see :func:`route_table`).

No ``import taichi`` here: :func:`route_sample_taichi` imports the kernel module lazily.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from taichi_wr.errors import ConfigError

G = 9.81  # m/s^2, as in physics_reference 4 (h_eq[mm] = 11.8 V[km/h]^2 / R[m])

ROUTE_TABLE_DS = 0.05  # m; divides every default segment length, so all knots are table nodes

_DIRECTIONS = ("left", "right")
_SEGMENTS = ("tangent_in_m", "transition_m", "arc_m", "transition_out_m", "tangent_out_m")

# Gauss-Legendre rule for the position integral over a clothoid piece (heading quadratic in s; the
# heading change over a piece is L/(2R) ~ 0.1 rad, so 24 nodes are exact to rounding).
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(24)


def _number(key: str, value, *, minimum: float | None = None, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"route.{key}: expected a finite number, got {value!r}")
    if positive and not value > 0:
        raise ConfigError(f"route.{key}: expected a number > 0, got {value!r}")
    if minimum is not None and value < minimum:
        raise ConfigError(f"route.{key}: expected a number >= {minimum:g}, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class RouteConfig:
    """What a ``[route]`` scene table holds: one curve between two tangents (lengths in m, cant in mm).

    Attributes:
        direction: "left" (centre at y = +R, curvature +1/R, left rail inner/low) or "right".
        radius_m: arc radius R (400 m: the paper's curve).
        cant_mm: superelevation h of the arc over ``rail_centre_distance_m`` (120 mm, ASSUMED: the
            typical value of physics_reference 4; below the 150 mm cap of Chinese practice; at 80 km/h
            it leaves a cant deficiency of 69 mm and a_u = 0.45 m/s^2). 0 <= h < 1000 s0.
        tangent_in_m: straight track before the curve (20 m: room for the vehicle to settle).
        transition_m: entry clothoid with the linear cant ramp (90 m, ASSUMED: the ramp rule
            1:(9 V) of physics_reference 4 at V = 80 km/h asks 9 * 80 * 0.120 = 86.4 m; rounded up
            to 90 m, i.e. a gradient of 1.33 mm/m = 1:750). 0 only when tangent_in_m is 0.
        arc_m: circular arc (190 m, so that tangent + entry + arc = 300 m, the paper's run).
        transition_out_m: exit clothoid; -1 (default) = the same as transition_m. 0 only when
            tangent_out_m is 0 (the route then ends on the arc and goes on as the arc).
        tangent_out_m: straight track after the curve (20 m).
        rail_centre_distance_m: s0 in phi_c = asin(h / s0) (1.5 m for 1435 mm gauge).
    """

    direction: str = "left"
    radius_m: float = 400.0
    cant_mm: float = 120.0
    tangent_in_m: float = 20.0
    transition_m: float = 90.0
    arc_m: float = 190.0
    transition_out_m: float = -1.0
    tangent_out_m: float = 20.0
    rail_centre_distance_m: float = 1.5

    def __post_init__(self):
        if not isinstance(self.direction, str) or self.direction not in _DIRECTIONS:
            raise ConfigError(
                f"route.direction: expected one of {', '.join(_DIRECTIONS)}, got {self.direction!r}"
            )
        s0 = _number("rail_centre_distance_m", self.rail_centre_distance_m, positive=True)
        values = {
            "radius_m": _number("radius_m", self.radius_m, positive=True),
            "cant_mm": _number("cant_mm", self.cant_mm, minimum=0.0),
            "tangent_in_m": _number("tangent_in_m", self.tangent_in_m, minimum=0.0),
            "transition_m": _number("transition_m", self.transition_m, minimum=0.0),
            "arc_m": _number("arc_m", self.arc_m, minimum=0.0),
            "transition_out_m": _number("transition_out_m", self.transition_out_m),
            "tangent_out_m": _number("tangent_out_m", self.tangent_out_m, minimum=0.0),
            "rail_centre_distance_m": s0,
        }
        if not values["cant_mm"] < 1000.0 * s0:
            raise ConfigError(
                f"route.cant_mm: expected 0 <= cant_mm < 1000 * rail_centre_distance_m = {1000.0 * s0:g}, "
                f"got {self.cant_mm!r}"
            )
        if values["transition_out_m"] != -1.0 and values["transition_out_m"] < 0.0:
            raise ConfigError(
                "route.transition_out_m: expected a number >= 0 or -1 (= transition_m), "
                f"got {self.transition_out_m!r}"
            )
        if values["transition_m"] == 0.0 and values["tangent_in_m"] > 0.0:
            raise ConfigError(
                "route.transition_m: expected a number > 0 when tangent_in_m > 0 "
                "(a step in curvature and cant is not a track)"
            )
        inherit = values["transition_out_m"] == -1.0
        exit_len = values["transition_m"] if inherit else values["transition_out_m"]
        if exit_len == 0.0 and values["tangent_out_m"] > 0.0:
            inherited = " (the default -1 takes transition_m = 0)" if inherit else ""
            raise ConfigError(
                f"route.transition_out_m: expected a number > 0 when tangent_out_m > 0{inherited} "
                "(a step in curvature and cant is not a track)"
            )
        for key, value in values.items():
            object.__setattr__(self, key, value)
        if not sum(self.segment_lengths) > 0.0:
            raise ConfigError("route.arc_m: the route has zero length; expected some track")

    @property
    def sign(self) -> float:
        """+1 for a left curve, -1 for a right curve (the sign of the curvature)."""
        return 1.0 if self.direction == "left" else -1.0

    @property
    def exit_transition_m(self) -> float:
        return self.transition_m if self.transition_out_m == -1.0 else self.transition_out_m

    @property
    def segment_lengths(self) -> tuple[float, float, float, float, float]:
        """(tangent in, entry transition, arc, exit transition, tangent out) [m]."""
        return (self.tangent_in_m, self.transition_m, self.arc_m, self.exit_transition_m, self.tangent_out_m)

    @property
    def cant_angle_rad(self) -> float:
        """Magnitude of the arc's cant angle asin(h / s0) [rad]."""
        return math.asin(self.cant_mm / 1000.0 / self.rail_centre_distance_m)


class Route:
    """Curvature, cant, heading and position along one :class:`RouteConfig` (all vectorised over s).

    Every function accepts a float or an array of distances ``s`` [m] and returns the same shape.
    Rates (``dcant_ds``, ``dcurvature_ds``) are piecewise constant and right-continuous (at a
    segment boundary they take the value of the segment that starts there); 0 beyond both ends.
    """

    def __init__(self, config: RouteConfig | None = None):
        self.config = config if config is not None else RouteConfig()
        c = self.config
        lengths = np.array(c.segment_lengths)
        self.knots = np.concatenate([[0.0], np.cumsum(lengths)])  # (6,)
        kappa = c.sign / c.radius_m
        cant = -c.sign * c.cant_angle_rad  # left curve: right (outer) rail high -> negative roll
        kappa_k = np.array([0.0, 0.0, kappa, kappa, 0.0, 0.0])
        cant_k = np.array([0.0, 0.0, cant, cant, 0.0, 0.0])
        if c.tangent_in_m == 0.0 and c.transition_m == 0.0:  # starts on the arc
            kappa_k[:2] = kappa
            cant_k[:2] = cant
        if c.tangent_out_m == 0.0 and c.exit_transition_m == 0.0:  # ends on the arc
            kappa_k[4:] = kappa
            cant_k[4:] = cant
        safe = np.where(lengths > 0.0, lengths, 1.0)
        kappa_rate = np.where(lengths > 0.0, np.diff(kappa_k) / safe, 0.0)
        cant_rate = np.where(lengths > 0.0, np.diff(cant_k) / safe, 0.0)
        # Extended pieces: index 0 is s < 0, 1..5 the segments, 6 is s >= length (constant extrapolation)
        self._base_s = np.concatenate([[0.0], self.knots[:5], [self.knots[5]]])
        self._kappa0 = np.concatenate([[kappa_k[0]], kappa_k[:5], [kappa_k[5]]])
        self._cant0 = np.concatenate([[cant_k[0]], cant_k[:5], [cant_k[5]]])
        self._kappa_rate = np.concatenate([[0.0], kappa_rate, [0.0]])
        self._cant_rate = np.concatenate([[0.0], cant_rate, [0.0]])
        # heading and position at each piece's base, integrated segment by segment
        psi = np.zeros(6)
        xy = np.zeros((6, 2))
        for i in range(5):
            d = lengths[i]
            psi[i + 1] = psi[i] + kappa_k[i] * d + 0.5 * kappa_rate[i] * d * d
            xy[i + 1] = xy[i] + np.array(_piece_integral(psi[i], kappa_k[i], kappa_rate[i], d))
        self._psi0 = np.concatenate([[0.0], psi[:5], [psi[5]]])
        self._xy0 = np.concatenate([[xy[0]], xy[:5], [xy[5]]])

    @property
    def length(self) -> float:
        """Total length of the route [m]."""
        return float(self.knots[-1])

    def _piece(self, s):
        s = np.asarray(s, dtype=np.float64)
        j = np.searchsorted(self.knots, s, side="right")  # 0 for s < 0, 6 for s >= length
        return s, j, s - self._base_s[j]

    def curvature(self, s):
        """Signed curvature kappa(s) [1/m]: +1/R on a left arc, linear in s on the clothoids."""
        s, j, d = self._piece(s)
        return self._kappa0[j] + self._kappa_rate[j] * d

    def dcurvature_ds(self, s):
        """d kappa / ds [1/m^2]: +-1/(R L_t) on the clothoids, 0 elsewhere."""
        s, j, d = self._piece(s)
        return self._kappa_rate[j] + 0.0 * d

    def cant_angle(self, s):
        """Signed roll of the track frame about +x [rad]: negative in a left curve, positive in a right."""
        s, j, d = self._piece(s)
        return self._cant0[j] + self._cant_rate[j] * d

    def dcant_ds(self, s):
        """d(cant angle)/ds [rad/m]: constant on the ramps, 0 elsewhere."""
        s, j, d = self._piece(s)
        return self._cant_rate[j] + 0.0 * d

    def cant_height_m(self, s):
        """Superelevation h(s) = s0 sin|phi(s)| [m] (unsigned; 0.120 m on the default arc)."""
        return self.config.rail_centre_distance_m * np.sin(np.abs(self.cant_angle(s)))

    def heading(self, s):
        """Heading of the centre line [rad], counter-clockwise from +x: the integral of the curvature."""
        s, j, d = self._piece(s)
        return self._psi0[j] + self._kappa0[j] * d + 0.5 * self._kappa_rate[j] * d * d

    def position(self, s):
        """(x, y) of the centre line in the plane [m]; the route starts at (0, 0) heading along +x."""
        s, j, d = self._piece(s)
        dx, dy = _piece_integral(self._psi0[j], self._kappa0[j], self._kappa_rate[j], d)
        return self._xy0[j, 0] + dx, self._xy0[j, 1] + dy


def _piece_integral(psi0, kappa0, rate, d):
    """Integral of (cos, sin)(psi0 + kappa0 u + rate u^2 / 2) over u in [0, d] (d may be negative).

    Constant curvature: the exact chord 2 sin(kappa d / 2) / kappa along psi0 + kappa d / 2; a
    clothoid piece: 24-point Gauss-Legendre (exact to rounding for heading changes of order 1 rad).
    """
    arrays = (np.asarray(q, dtype=np.float64) for q in (psi0, kappa0, rate, d))
    psi0, kappa0, rate, d = np.broadcast_arrays(*arrays)
    chord = d * np.sinc(kappa0 * d / (2.0 * np.pi))  # np.sinc(x) = sin(pi x) / (pi x)
    mid = psi0 + 0.5 * kappa0 * d
    arc_x, arc_y = chord * np.cos(mid), chord * np.sin(mid)
    u = 0.5 * d[..., None] * (_GL_NODES + 1.0)
    ang = psi0[..., None] + kappa0[..., None] * u + 0.5 * rate[..., None] * u * u
    gl_x = 0.5 * d * (np.cos(ang) @ _GL_WEIGHTS)
    gl_y = 0.5 * d * (np.sin(ang) @ _GL_WEIGHTS)
    clothoid = rate != 0.0
    return np.where(clothoid, gl_x, arc_x), np.where(clothoid, gl_y, arc_y)


def route_table(route: Route, ds: float = ROUTE_TABLE_DS) -> tuple[np.ndarray, float]:
    """Lookup table for :func:`taichi_wr.track._kernels.route_sample`: ``(table, ds)``.

    ``table`` has shape (N, 4), N = length / ds + 1, rows at s_i = i ds with columns
    [curvature, cant angle, dcant/ds, dcurvature/ds]. Columns 0-1 are the values at the node; columns
    2-3 are the (constant) rates on the cell [s_i, s_{i+1}) (the last row: 0, the rate beyond the end).
    Every segment boundary must fall on a node (``ds`` must divide every segment length, to 1e-9 of a
    cell): then linear interpolation of columns 0-1 and the cell value of columns 2-3 reproduce the
    piecewise-linear route exactly (to rounding). The default 0.05 m does this for lengths given in
    multiples of 5 cm and costs 20 rows per metre (8201 x 4 f64 = 262 kB for the default 410 m).
    """
    if isinstance(ds, bool) or not isinstance(ds, (int, float)) or not math.isfinite(ds) or not ds > 0:
        raise ConfigError(f"route_table: ds: expected a number > 0, got {ds!r}")
    ds = float(ds)
    for knot in route.knots:
        q = knot / ds
        if abs(q - round(q)) > 1e-9 * max(1.0, q):
            raise ConfigError(
                f"route_table: ds = {ds:g} m does not put the segment boundary at s = {knot:g} m on a table "
                f"node; choose a ds that divides every segment length (e.g. {ROUTE_TABLE_DS:g} m)"
            )
    n = int(round(route.length / ds)) + 1
    s = np.arange(n, dtype=np.float64) * ds
    mid = s + 0.5 * ds  # inside cell i: the rate of that cell (beyond the end for the last row: 0)
    table = np.stack(
        [route.curvature(s), route.cant_angle(s), route.dcant_ds(mid), route.dcurvature_ds(mid)], axis=-1
    )
    return np.ascontiguousarray(table), ds


def route_tables(routes, ds: float = ROUTE_TABLE_DS) -> tuple[np.ndarray, float]:
    """Lookup tables of R routes stacked for the fleet kernel: ``(tables (R, N, 4), ds)``.

    Each is :func:`route_table`; a route shorter than the longest is padded with copies of its
    last row (values constant, rates 0): beyond a route's end the lookup then returns exactly the
    last node's values, which is what clamping at the end does (to the rounding of the last cell's
    interpolation at t = 1 for the unpadded table).
    """
    routes = [routes] if isinstance(routes, Route) else list(routes)
    if not routes:
        raise ConfigError("route_tables: expected at least one route")
    tables = [route_table(r, ds)[0] for r in routes]
    n = max(t.shape[0] for t in tables)
    out = np.empty((len(tables), n, 4))
    for i, t in enumerate(tables):
        out[i, : t.shape[0]] = t
        out[i, t.shape[0]:] = t[-1]
    return out, float(ds)


def route_sample_taichi(table: np.ndarray, ds: float, s, route=0) -> np.ndarray:
    """Evaluate ``route_sample`` (the Taichi lookup) at every s; returns (..., 4) like the table's columns.

    table: (N, 4) or (R, N, 4) (:func:`route_tables`); route: which of the R tables (scalar or like s).
    """
    from taichi_wr import _runtime

    _runtime.ensure_initialized()
    from taichi_wr.track import _kernels

    return _kernels.route_sample_array(table, ds, s, route)


def equilibrium_cant_mm(speed_kmh, radius_m, rail_centre_distance_m: float = 1.5, g: float = G):
    """Equilibrium cant h_eq = s0 V^2 / (g R) [mm] (= 11.8 V[km/h]^2 / R[m] for s0 = 1.5 m)."""
    v = np.asarray(speed_kmh, dtype=np.float64) / 3.6
    return 1000.0 * rail_centre_distance_m * v * v / (g * np.asarray(radius_m, dtype=np.float64))


def unbalanced_acceleration(speed_kmh, radius_m, cant_mm, rail_centre_distance_m: float = 1.5, g: float = G):
    """Unbalanced lateral acceleration a_u = V^2 / R - g h / s0 [m/s^2] in the track plane.

    The usual linearised form of physics_reference 4 (cos phi_c taken as 1: 0.3 % at 120 mm).
    Positive: the vehicle is pushed toward the outer rail (cant deficiency).
    """
    v = np.asarray(speed_kmh, dtype=np.float64) / 3.6
    h = np.asarray(cant_mm, dtype=np.float64) / 1000.0
    return v * v / np.asarray(radius_m, dtype=np.float64) - g * h / rail_centre_distance_m


def equilibrium_speed_kmh(cant_mm, radius_m, rail_centre_distance_m: float = 1.5, g: float = G):
    """Speed at which cant balances the centripetal acceleration: V_eq = sqrt(g R h / s0) [km/h]."""
    h = np.asarray(cant_mm, dtype=np.float64) / 1000.0
    return 3.6 * np.sqrt(g * np.asarray(radius_m, dtype=np.float64) * h / rail_centre_distance_m)

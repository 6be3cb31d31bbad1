"""EN 15302 Annex E benchmark (cases E1-E9): the reference files, and our geometry + conicity against them.

Reference data: :func:`read_en15302_reference` reads a case's Delta-r function ``dr_ce_<case>.dat``
(y grid :data:`EN15302_CASES`) and its conicity table ``ben_<case>.dat`` (:class:`EN15302Reference`,
Annex F tolerance :func:`annex_f_tolerance`).

Set-up (files and their provenance: tests/data/README.md; results: docs/validation.md, section 5):
wheels RUIC519{A,B,H,I} (z up, flange at -y, origin at the taping line), rail SUIC519A (a UIC60
head already inclined in a track-aligned frame, z up, gauge face at -y, origin under the taping
line of a centred wheelset). So the rail is placed absolutely (its origin 750 mm from the track
centre, file height 0 on the track plane), no further cant, and the wheels sit with their taping
lines 750 mm from the wheelset centre (flange-back 1360 + 2 x 70). Nominal radii 460 mm (920 mm
wheels), the left wheel 459 mm in E5-E8 (918 mm).

The EN files use y positive toward the right rail and Delta-r = r_right - r_left; the conicity
does not depend on that choice (see :mod:`taichi_wr.conicity`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from taichi_wr.conicity import en_to_project, equivalent_conicity, max_amplitude_m
from taichi_wr.errors import ConfigError
from taichi_wr.geometry import ContactOptions, solve_static
from taichi_wr.layout import TrackLayout, build_contact_model
from taichi_wr.profiles import read_xy

# --------------------------------------------------------------------------------------------------
# Annex E reference data: dr_ce_E*.dat, ben_E*.dat (provenance: tests/data/README.md)
# --------------------------------------------------------------------------------------------------
#: y grids (EN convention, mm; step 0.1) of the dr_ce_E*.dat files (values only in the files).
EN15302_CASES: dict[str, tuple[float, float]] = {
    "E1": (-6.8, 6.8),
    "E2": (-6.8, 6.8),
    "E3": (-6.8, 6.8),
    "E4": (-7.1, 7.1),
    "E5": (-6.8, 6.8),
    "E6": (-6.9, 6.8),
    "E7": (-6.8, 6.7),
    "E8": (-7.1, 7.0),
    "E9": (-6.8, 6.8),
}


def annex_f_tolerance(tan_gamma_e) -> np.ndarray:
    """EN 15302 Annex F tolerance ± min(0.05, 0.5 tan γe)."""
    return np.minimum(0.05, 0.5 * np.asarray(tan_gamma_e, dtype=float))


def _read_numbers(path: Path) -> list[list[float]]:
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read EN 15302 reference file ({exc.strerror})") from None
    rows = []
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            rows.append([float(v) for v in line.split()])
        except ValueError:
            raise ConfigError(f"{path}:{n}: not a number: {line.strip()!r}") from None
    return rows


def read_dr_ce(path, y_first_mm: float, y_last_mm: float, *, step_mm: float = 0.1):
    """Read a dr_ce_E*.dat file (one Δr [mm] per line, blank lines allowed, EN convention).

    Returns ``(y_en_mm, delta_r_en_mm)`` with the grid ``y_first_mm .. y_last_mm``.
    """
    rows = _read_numbers(Path(path))
    if any(len(r) != 1 for r in rows):
        raise ConfigError(f"{path}: expected one value per line")
    vals = np.array([r[0] for r in rows])
    n = int(round((y_last_mm - y_first_mm) / step_mm)) + 1
    if vals.size != n:
        raise ConfigError(
            f"{path}: {vals.size} values, but the y grid {y_first_mm}..{y_last_mm} mm step {step_mm} has {n}"
        )
    y = np.round(np.linspace(y_first_mm, y_last_mm, n), 10)
    return y, vals


def read_ben(path) -> np.ndarray:
    """Read a ben_E*.dat file: (m, 6) array [ŷ mm, tan γe, upper, lower, supp. max, supp. min]."""
    rows = _read_numbers(Path(path))
    if not rows or any(len(r) != 6 for r in rows):
        raise ConfigError(f"{path}: expected rows of 6 numbers")
    return np.array(rows)


@dataclass(frozen=True)
class EN15302Reference:
    """One EN 15302 Annex E benchmark case.

    ``y_m``/``delta_r_m`` are in the project convention (y left, Δr = r_left - r_right, m);
    ``y_en_mm``/``delta_r_en_mm`` are the file values (y right, Δr = r_right - r_left, mm).
    """

    case: str
    y_en_mm: np.ndarray
    delta_r_en_mm: np.ndarray
    y_m: np.ndarray
    delta_r_m: np.ndarray
    amplitude_mm: np.ndarray
    tan_gamma_e: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    supp_max: np.ndarray
    supp_min: np.ndarray

    @property
    def tolerance(self) -> np.ndarray:
        """Annex F tolerance ± min(0.05, 0.5 tan γe) of each reference value."""
        return annex_f_tolerance(self.tan_gamma_e)


def read_en15302_reference(case: str, data_dir) -> EN15302Reference:
    """Read ``dr_ce_<case>.dat`` and ``ben_<case>.dat`` from ``data_dir`` (case "E1".."E9")."""
    key = str(case).upper()
    if key not in EN15302_CASES:
        raise ConfigError(f"unknown EN 15302 case {case!r}; expected one of {', '.join(EN15302_CASES)}")
    data_dir = Path(data_dir)
    y0, y1 = EN15302_CASES[key]
    y_en, d_en = read_dr_ce(data_dir / f"dr_ce_{key}.dat", y0, y1)
    ben = read_ben(data_dir / f"ben_{key}.dat")
    y_m, d_m = en_to_project(y_en, d_en)
    return EN15302Reference(
        case=key,
        y_en_mm=y_en,
        delta_r_en_mm=d_en,
        y_m=y_m,
        delta_r_m=d_m,
        amplitude_mm=ben[:, 0],
        tan_gamma_e=ben[:, 1],
        upper=ben[:, 2],
        lower=ben[:, 3],
        supp_max=ben[:, 4],
        supp_min=ben[:, 5],
    )


# --------------------------------------------------------------------------------------------------
# Our geometry + conicity against the reference
# --------------------------------------------------------------------------------------------------
#: case -> (right wheel, left wheel, right diameter mm, left diameter mm)
CASES = {
    "E1": ("A", "A", 920.0, 920.0),
    "E2": ("B", "B", 920.0, 920.0),
    "E3": ("H", "H", 920.0, 920.0),
    "E4": ("I", "I", 920.0, 920.0),
    "E5": ("A", "A", 920.0, 918.0),
    "E6": ("B", "B", 920.0, 918.0),
    "E7": ("H", "H", 920.0, 918.0),
    "E8": ("I", "I", 920.0, 918.0),
    "E9": ("A", "B", 920.0, 920.0),
}
#: Half distance between the contact points used for the wavelength (tan gamma_e does not depend on it).
E_HALF = 0.75


@dataclass
class CaseResult:
    """Conicity of one case at the reference amplitudes our Delta-r range can hold."""

    case: str
    amplitude_mm: np.ndarray
    conicity: np.ndarray
    reference: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    y_m: np.ndarray
    delta_r_m: np.ndarray

    @property
    def passed(self) -> bool:
        return bool(np.all((self.conicity >= self.lower) & (self.conicity <= self.upper)))

    @property
    def max_deviation(self) -> float:
        return float(np.max(np.abs(self.conicity - self.reference)))


def find_data_dirs(refdata) -> tuple[Path, Path]:
    """(profile folder, reference folder) in a folder holding ``uic519_en15302_profiles/`` and
    ``en15302_annexE_benchmark/``, or laid out like ``tests/data`` (profiles, ``en15302/``)."""
    root = Path(refdata)
    layouts = [
        (root / "uic519_en15302_profiles", root / "en15302_annexE_benchmark"),
        (root, root / "en15302"),
        (root, root),
    ]
    for prof, ref in layouts:
        if (prof / "SUIC519A.dat").is_file() and (ref / "ben_E1.dat").is_file():
            return prof, ref
    raise ConfigError(
        f"--refdata {refdata}: expected uic519_en15302_profiles/ and en15302_annexE_benchmark/ "
        "(or SUIC519A.dat and en15302/ben_E1.dat) inside it"
    )


def case_model(case: str, profile_dir, *, n_points: int = 2000, **model_options):
    """The contact model of one Annex E case; ``model_options`` go to :func:`build_contact_model`
    (``spacing``, ``wheel_smoothing``, ``rail_smoothing``, ``rail_step``)."""
    right, left, d_right, d_left = CASES[case]
    profile_dir = Path(profile_dir)
    wheel = {name: read_xy(profile_dir / f"RUIC519{name}.dat", kind="wheel", z_up=True) for name in {right, left}}
    rail = read_xy(profile_dir / "SUIC519A.dat", kind="rail", z_up=True)
    layout = TrackLayout(gauge=1.435, rail_cant=None, flange_back=1.360, tape_offset=0.070,
                         r0_left=d_left / 2000.0, r0_right=d_right / 2000.0, rail_y0=0.750)
    return build_contact_model(wheel[left], wheel[right], rail, rail, layout, n_points=n_points, **model_options)


def contact_jump(model, y_from: float, y_to: float, *, side: int = 1, tol: float = 1e-9,
                 min_jump: float = 1e-3, samples: int = 33) -> float:
    """Wheelset displacement [m, project convention] where wheel ``side``'s contact jumps.

    Searches from ``y_from`` toward ``y_to`` (either order) for the first displacement at which the
    C1 contact of wheel ``side`` (0 left, 1 right) moves along the wheel profile by more than
    ``min_jump`` [m] between neighbouring samples (a tread-to-flange-root jump moves it by tens of
    mm; the continuous motion on a tread by about the displacement), then narrows that bracket
    to ``tol``. Roll held at zero, single point: the set-up of :func:`run_case`.

    The EN 15302 y of a right-wheel jump is ``-contact_jump(...)`` (the EN files count y toward
    the right rail). E3 (wheel H) jumps at EN y = 2.49583 mm, E2 (B) at 2.99893 mm, E4 (I) at
    1.72511 mm (docs/validation.md, section 5).

    Raises:
        ConfigError: no jump between ``y_from`` and ``y_to``, or the contact search failed.
    """
    if side not in (0, 1):
        raise ConfigError(f"side: expected 0 (left) or 1 (right), got {side!r}")
    a, b = float(y_from), float(y_to)
    options = ContactOptions(single_point=True, roll=0.0)
    while abs(b - a) > tol:
        ys = np.linspace(a, b, samples)
        res = solve_static(model, ys, 0.0, options)
        if np.any(res.status != 0):
            raise ConfigError(f"contact_jump: contact search failed: {res.status_summary()}")
        u = res.c1_field("wheel_u")[:, side]
        moved = np.flatnonzero(np.abs(np.diff(u)) > min_jump)
        if moved.size == 0:
            raise ConfigError(f"contact_jump: no contact jump of more than {min_jump * 1e3:g} mm on wheel {side} "
                              f"between y = {y_from * 1e3:.4f} and {y_to * 1e3:.4f} mm")
        a, b = ys[moved[0]], ys[moved[0] + 1]
    return 0.5 * (a + b)


def run_case(case: str, profile_dir, reference_dir, *, y_max=0.0095, y_step=0.00005, zero_roll=True,
             n_points: int = 2000) -> CaseResult:
    """Delta-r(y) by our contact search, then tan gamma_e at the reference amplitudes.

    ``zero_roll`` (default True): the Annex E reference Delta-r functions are reproduced with the
    wheelset roll held at zero (max |Delta-r - reference| 0.09 mm for |y| <= 5 mm in E1); with
    the free roll of eq 6 (Ren, Iwnicki & Xie 2011) Delta-r grows in flange contact and tan gamma_e at amplitudes above
    ~6 mm leaves the band (see docs/validation.md).
    """
    case = case.upper()
    if case not in CASES:
        raise ConfigError(f"case: expected one of {', '.join(CASES)}, got {case!r}")
    ref = read_en15302_reference(case, reference_dir)
    model = case_model(case, profile_dir, n_points=n_points)
    n = int(round(y_max / y_step))
    y = np.arange(-n, n + 1) * y_step
    res = solve_static(model, y, 0.0, ContactOptions(single_point=True, roll=0.0 if zero_roll else None))
    if np.any(res.status != 0):
        raise ConfigError(f"{case}: contact search failed: {res.status_summary()}")
    dr = res.delta_r
    amps = ref.amplitude_mm * 1e-3
    keep = amps <= max_amplitude_m(y, dr) + 1e-12
    con = equivalent_conicity(y, dr, amps[keep], e_m=E_HALF, r0_m=model.layout.r0_mean, strict=False)
    # The band of the benchmark table (Annex F: +-min(0.05, 0.5 tan gamma_e); 0..0.010 where the
    # reference is 0).
    return CaseResult(
        case=case,
        amplitude_mm=ref.amplitude_mm[keep],
        conicity=con.tan_gamma_e,
        reference=ref.tan_gamma_e[keep],
        lower=ref.lower[keep],
        upper=ref.upper[keep],
        y_m=y,
        delta_r_m=dr,
    )

"""Aerodynamic data of one aircraft/store configuration: the carriage and freestream tables.

Read once per configuration and checked on load (every error names the file,
the line and the column); the model that turns them into loads is in
``physics/aero.py``.  Angles are radians in code; the CSV tables use degrees for
angles and say the unit of every derivative in its column name
(``Cm_alpha_per_deg`` or ``Cm_alpha_per_rad``); they are converted to radians
once, on load (``core.units``).

CSV formats
-----------
Carriage table (one aircraft/store configuration, store at Z = 0), long
format, one row per grid point, ordered by Mach then by alpha_A, both strictly
increasing, every (Mach, alpha_A) pair present exactly once::

    mach, alpha_A_deg, CX, CY, CZ, Cl, Cm, Cn

Freestream table (isolated store), one row per Mach, strictly increasing::

    mach, CX0, CY0, CZ0, Cl0, Cm0, Cn0,
    CZ_alpha_per_deg|CZ_alpha_per_rad, Cm_alpha_per_deg|Cm_alpha_per_rad,
    CY_beta_per_deg|CY_beta_per_rad,   Cn_beta_per_deg|Cn_beta_per_rad,
    Cl_beta_per_deg|Cl_beta_per_rad,
    Cmq_per_rad, Cnr_per_rad, Clp_per_rad

The damping derivatives are per radian of the non-dimensional rate
(q d/(2V) etc.), the usual convention.  Reference area S (m^2) and length d (m)
are given to :func:`load_aero` by the case.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..core.errors import InputError
from ..core.files import read_text_file
from ..core.units import DEG_PER_RAD


# The six coefficients, in the order the model returns them.
COEFFICIENTS: tuple[str, ...] = ("CX", "CY", "CZ", "Cl", "Cm", "Cn")

# Freestream quantities held by AeroData (SI: derivatives per rad).
ZERO_ALPHA = ("CX0", "CY0", "CZ0", "Cl0", "Cm0", "Cn0")
STATIC_DERIVATIVES = ("CZ_alpha", "Cm_alpha", "CY_beta", "Cn_beta", "Cl_beta")
DAMPING_DERIVATIVES = ("Cmq", "Cnr", "Clp")
FREESTREAM_QUANTITIES = ZERO_ALPHA + STATIC_DERIVATIVES + DAMPING_DERIVATIVES

CARRIAGE_COLUMNS = ("mach", "alpha_A_deg") + COEFFICIENTS

_GRID_TOL = 1e-9  # tolerance on the table edges when checking Mach / alpha_A ranges


class AeroDataError(InputError):
    """An aerodynamic data table is malformed (names the file, column or row)."""


# ---------------------------------------------------------------------------
# Data
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class AeroData:
    """Carriage and freestream aerodynamic data of one aircraft/store configuration.

    carriage_mach       (nM,)  strictly increasing Mach numbers of the carriage grid
    carriage_alpha      (nA,)  strictly increasing aircraft angles of attack, rad
    carriage            coefficient name (COEFFICIENTS) -> (nM, nA) array, store at Z = 0
    freestream_mach     (nF,)  strictly increasing Mach numbers of the freestream data
    freestream          name (FREESTREAM_QUANTITIES) -> (nF,) array; slopes per rad,
                        damping per rad of the non-dimensional rate
    ref_area            reference area S, m^2
    ref_length          reference length d, m
    carriage_source, freestream_source  where the tables came from (for messages)
    """

    carriage_mach: np.ndarray
    carriage_alpha: np.ndarray
    carriage: Mapping[str, np.ndarray]
    freestream_mach: np.ndarray
    freestream: Mapping[str, np.ndarray]
    ref_area: float
    ref_length: float
    carriage_source: str = "<carriage data>"
    freestream_source: str = "<freestream data>"
    _carriage_interp: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    _at_cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # Normalise to float arrays (frozen dataclass: object.__setattr__).
        for name in ("carriage_mach", "carriage_alpha", "freestream_mach"):
            object.__setattr__(self, name, np.array(getattr(self, name), dtype=float))
        object.__setattr__(self, "carriage", {k: np.array(v, dtype=float) for k, v in self.carriage.items()})
        object.__setattr__(self, "freestream", {k: np.array(v, dtype=float) for k, v in self.freestream.items()})
        _check_axis(self.carriage_mach, self.carriage_source, "mach")
        _check_axis(self.carriage_alpha, self.carriage_source, "alpha_A")
        _check_axis(self.freestream_mach, self.freestream_source, "mach")
        shape = (len(self.carriage_mach), len(self.carriage_alpha))
        for name in COEFFICIENTS:
            if name not in self.carriage:
                raise AeroDataError(f"{self.carriage_source}: carriage coefficient {name!r} missing")
            arr = np.asarray(self.carriage[name], dtype=float)
            if arr.shape != shape:
                raise AeroDataError(
                    f"{self.carriage_source}: carriage {name!r} has shape {arr.shape}, "
                    f"expected (n_mach, n_alpha) = {shape}"
                )
            if not np.all(np.isfinite(arr)):
                raise AeroDataError(f"{self.carriage_source}: carriage {name!r} holds NaN or inf")
        for name in FREESTREAM_QUANTITIES:
            if name not in self.freestream:
                raise AeroDataError(f"{self.freestream_source}: freestream quantity {name!r} missing")
            arr = np.asarray(self.freestream[name], dtype=float)
            if arr.shape != (len(self.freestream_mach),):
                raise AeroDataError(
                    f"{self.freestream_source}: freestream {name!r} has shape {arr.shape}, "
                    f"expected ({len(self.freestream_mach)},)"
                )
            if not np.all(np.isfinite(arr)):
                raise AeroDataError(f"{self.freestream_source}: freestream {name!r} holds NaN or inf")
        for what, val in (("reference area (m^2)", self.ref_area), ("reference length (m)", self.ref_length)):
            try:
                ok = math.isfinite(float(val)) and float(val) > 0
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise AeroDataError(f"{what} must be a finite number > 0, got {val!r}")
        object.__setattr__(self, "ref_area", float(self.ref_area))
        object.__setattr__(self, "ref_length", float(self.ref_length))
        # the interpolators are built on the first carriage_at: a process that only checks the
        # tables (a campaign's parent) does not import scipy.interpolate

    def _interpolators(self) -> dict:
        if not self._carriage_interp:
            from scipy.interpolate import RegularGridInterpolator

            made = {name: RegularGridInterpolator(
                (self.carriage_mach, self.carriage_alpha), np.asarray(self.carriage[name], dtype=float),
                method="linear", bounds_error=True) for name in COEFFICIENTS}
            self._carriage_interp.update(made)  # all at once: another thread never sees half of them
        return self._carriage_interp

    # -- ranges ---------------------------------------------------------------

    @property
    def mach_range(self) -> tuple[float, float]:
        """Mach range covered by both tables."""
        return (
            max(float(self.carriage_mach[0]), float(self.freestream_mach[0])),
            min(float(self.carriage_mach[-1]), float(self.freestream_mach[-1])),
        )

    @property
    def alpha_range(self) -> tuple[float, float]:
        """alpha_A range of the carriage table, rad."""
        return float(self.carriage_alpha[0]), float(self.carriage_alpha[-1])

    def check_mach(self, mach: float) -> float:
        """Return ``mach`` as float, or raise ValueError naming the tables' Mach ranges."""
        m = float(mach)
        for src, grid in ((self.carriage_source, self.carriage_mach), (self.freestream_source, self.freestream_mach)):
            if not (math.isfinite(m) and grid[0] - _GRID_TOL <= m <= grid[-1] + _GRID_TOL):
                raise ValueError(
                    f"Mach {mach!r} is outside the aerodynamic data {src}: "
                    f"allowed {grid[0]:g} to {grid[-1]:g}"
                )
        return min(max(m, self.mach_range[0]), self.mach_range[1])

    def check_alpha(self, alpha_A_rad: float) -> float:
        """Return ``alpha_A_rad`` as float, or raise ValueError naming the carriage alpha range."""
        a = float(alpha_A_rad)
        lo, hi = self.alpha_range
        if not (math.isfinite(a) and lo - _GRID_TOL <= a <= hi + _GRID_TOL):
            raise ValueError(
                f"aircraft angle of attack {math.degrees(a):g} deg is outside the carriage data "
                f"{self.carriage_source}: allowed {math.degrees(lo):g} to {math.degrees(hi):g} deg"
            )
        return min(max(a, lo), hi)

    # -- interpolation ----------------------------------------------------------

    def carriage_at(self, mach: float, alpha_A_rad: float) -> dict[str, float]:
        """Carriage coefficients at Z = 0, bilinear in (Mach, alpha_A); range-checked.  Remembered
        per (Mach, alpha_A): a campaign asks for the same few points thousands of times, and one
        interpolation costs more than a whole communication step."""
        key = ("carriage", float(mach), float(alpha_A_rad))
        if key not in self._at_cache:
            pt = np.array([[self.check_mach(mach), self.check_alpha(alpha_A_rad)]])
            interp = self._interpolators()
            self._at_cache[key] = {name: float(interp[name](pt)[0]) for name in COEFFICIENTS}
        return dict(self._at_cache[key])

    def freestream_at(self, mach: float) -> dict[str, float]:
        """Freestream zero-alpha values and derivatives (per rad), linear in Mach; range-checked."""
        key = ("freestream", float(mach))
        if key not in self._at_cache:
            m = self.check_mach(mach)
            self._at_cache[key] = {
                name: float(np.interp(m, self.freestream_mach, np.asarray(self.freestream[name], dtype=float)))
                for name in FREESTREAM_QUANTITIES
            }
        return dict(self._at_cache[key])


def _check_axis(axis: np.ndarray, source: str, name: str) -> None:
    a = np.asarray(axis, dtype=float)
    if a.ndim != 1 or len(a) < 2:
        raise AeroDataError(f"{source}: the {name} grid needs at least 2 values, got {a.tolist()}")
    if not np.all(np.isfinite(a)):
        raise AeroDataError(f"{source}: the {name} grid holds NaN or inf")
    if not np.all(np.diff(a) > 0):
        raise AeroDataError(f"{source}: the {name} grid must be strictly increasing, got {a.tolist()}")


# ---------------------------------------------------------------------------
# CSV loading
# ---------------------------------------------------------------------------

# Freestream slope columns: accepted spellings and their factor to per-rad.
_SLOPE_UNITS = (("_per_deg", DEG_PER_RAD), ("_per_rad", 1.0))


def _read_csv(path: Path) -> tuple[list[str], list[tuple[int, dict[str, str]]]]:
    """Header and (line number, row) pairs; blank lines are skipped."""
    try:
        text = read_text_file(path, "aerodynamic table")
    except InputError as err:
        raise AeroDataError(str(err)) from None
    try:
        with io.StringIO(text, newline="") as fh:
            reader = csv.reader(fh)
            try:
                header = [h.strip() for h in next(reader)]
            except StopIteration:
                raise AeroDataError(f"{path}: empty file (expected a header row)") from None
            rows = []
            for row in reader:
                if not row or all(not c.strip() for c in row):
                    continue
                if len(row) != len(header):
                    raise AeroDataError(
                        f"{path}, line {reader.line_num}: {len(row)} fields, the header has {len(header)}"
                    )
                rows.append((reader.line_num, dict(zip(header, (c.strip() for c in row)))))
    except csv.Error as exc:
        raise AeroDataError(f"{path}: not a readable CSV table ({exc})") from None
    if len(set(header)) != len(header):
        dup = sorted({h for h in header if header.count(h) > 1})
        raise AeroDataError(f"{path}: duplicated column(s) {dup}")
    if not rows:
        raise AeroDataError(f"{path}: no data rows")
    return header, rows


def _number(path: Path, line: int, column: str, text: str) -> float:
    try:
        val = float(text)
    except ValueError:
        raise AeroDataError(f"{path}, line {line}, column {column!r}: {text!r} is not a number") from None
    if not math.isfinite(val):
        raise AeroDataError(f"{path}, line {line}, column {column!r}: {text!r} (NaN/inf not allowed)")
    return val


def _check_columns(path: Path, header: Sequence[str], required: Sequence[str], allowed: Sequence[str]) -> None:
    missing = [c for c in required if c not in header]
    if missing:
        raise AeroDataError(f"{path}: missing column(s) {missing}; required columns: {list(required)}")
    unknown = [c for c in header if c not in allowed]
    if unknown:
        raise AeroDataError(f"{path}: unknown column(s) {unknown}; allowed columns: {list(allowed)}")


def read_carriage_csv(path) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Read a carriage table: (mach (nM,), alpha_A rad (nA,), {coef: (nM, nA)}).

    Rows ordered by Mach then alpha_A, both strictly increasing, and every Mach
    holding the same alpha_A values (a rectangular grid).  Anything else raises
    AeroDataError naming the file and line.
    """
    path = Path(path)
    header, rows = _read_csv(path)
    _check_columns(path, header, CARRIAGE_COLUMNS, CARRIAGE_COLUMNS)
    machs: list[float] = []
    blocks: list[list[float]] = []  # alpha values (deg) per Mach
    values: list[list[list[float]]] = []  # per Mach, per alpha, the six coefficients
    for line, row in rows:
        vals = {c: _number(path, line, c, row[c]) for c in CARRIAGE_COLUMNS}
        m, a = vals["mach"], vals["alpha_A_deg"]
        if not machs or m != machs[-1]:
            if machs and m < machs[-1]:
                raise AeroDataError(
                    f"{path}, line {line}, column 'mach': {m:g} after {machs[-1]:g}; rows must be "
                    "ordered by strictly increasing Mach, then strictly increasing alpha_A_deg"
                )
            if m in machs:
                raise AeroDataError(f"{path}, line {line}, column 'mach': Mach {m:g} appears in two separate blocks")
            machs.append(m)
            blocks.append([])
            values.append([])
        elif a <= blocks[-1][-1]:
            what = "duplicated point" if a == blocks[-1][-1] else "alpha_A_deg not increasing"
            raise AeroDataError(
                f"{path}, line {line}, column 'alpha_A_deg': {what} (Mach {m:g}, alpha_A {a:g} deg after "
                f"{blocks[-1][-1]:g} deg); within a Mach, alpha_A_deg must be strictly increasing"
            )
        blocks[-1].append(a)
        values[-1].append([vals[c] for c in COEFFICIENTS])
    alphas = blocks[0]
    for m, blk in zip(machs, blocks):
        if blk != alphas:
            missing = sorted(set(alphas) - set(blk))
            extra = sorted(set(blk) - set(alphas))
            raise AeroDataError(
                f"{path}: non-rectangular grid at Mach {m:g}: alpha_A_deg values {blk} differ from "
                f"those at Mach {machs[0]:g} {alphas} (missing {missing}, extra {extra}); every Mach "
                "must hold the same alpha_A_deg values"
            )
    if len(machs) < 2 or len(alphas) < 2:
        raise AeroDataError(
            f"{path}: the grid needs at least 2 Mach and 2 alpha_A values, got {len(machs)} x {len(alphas)}"
        )
    arr = np.array(values)  # (nM, nA, 6)
    coeffs = {c: arr[:, :, i].copy() for i, c in enumerate(COEFFICIENTS)}
    return np.array(machs), np.radians(alphas), coeffs


def read_freestream_csv(path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Read a freestream table: (mach (nF,), {quantity: (nF,)}), slopes converted to per rad."""
    path = Path(path)
    header, rows = _read_csv(path)
    # Which spelling of each slope column does this file use?
    slope_cols: dict[str, tuple[str, float]] = {}
    for name in STATIC_DERIVATIVES:
        present = [(name + suf, k) for suf, k in _SLOPE_UNITS if name + suf in header]
        if len(present) > 1:
            raise AeroDataError(
                f"{path}: both {present[0][0]!r} and {present[1][0]!r} given; use one unit per derivative"
            )
        if not present:
            raise AeroDataError(
                f"{path}: missing column {name + '_per_deg'!r} (or {name + '_per_rad'!r}); required: "
                f"mach, {', '.join(ZERO_ALPHA)}, the slopes {', '.join(s + '_per_deg' for s in STATIC_DERIVATIVES)} "
                f"(or _per_rad), {', '.join(d + '_per_rad' for d in DAMPING_DERIVATIVES)}"
            )
        slope_cols[name] = present[0]
    required = ["mach", *ZERO_ALPHA, *(c for c, _ in slope_cols.values()), *(d + "_per_rad" for d in DAMPING_DERIVATIVES)]
    _check_columns(path, header, required, required)
    machs: list[float] = []
    out: dict[str, list[float]] = {q: [] for q in FREESTREAM_QUANTITIES}
    for line, row in rows:
        m = _number(path, line, "mach", row["mach"])
        if machs and m <= machs[-1]:
            what = "duplicated Mach" if m == machs[-1] else "Mach not increasing"
            raise AeroDataError(
                f"{path}, line {line}, column 'mach': {what} ({m:g} after {machs[-1]:g}); "
                "rows must have strictly increasing Mach"
            )
        machs.append(m)
        for q in ZERO_ALPHA:
            out[q].append(_number(path, line, q, row[q]))
        for q, (col, k) in slope_cols.items():
            out[q].append(_number(path, line, col, row[col]) * k)
        for q in DAMPING_DERIVATIVES:
            out[q].append(_number(path, line, q + "_per_rad", row[q + "_per_rad"]))
    if len(machs) < 2:
        raise AeroDataError(f"{path}: needs at least 2 Mach rows, got {len(machs)}")
    return np.array(machs), {q: np.array(v) for q, v in out.items()}


def load_aero(carriage_csv, freestream_csv, ref_area: float, ref_length: float) -> AeroData:
    """Load one configuration's carriage and freestream tables.

    ref_area  reference area S, m^2 (e.g. MK-84 body cross-section pi 0.457^2 / 4)
    ref_length reference length d, m (e.g. MK-84 body diameter 0.457 m)
    """
    cm, ca, cc = read_carriage_csv(carriage_csv)
    fm, ff = read_freestream_csv(freestream_csv)
    return AeroData(
        carriage_mach=cm, carriage_alpha=ca, carriage=cc,
        freestream_mach=fm, freestream=ff,
        ref_area=float(ref_area), ref_length=float(ref_length),
        carriage_source=str(carriage_csv), freestream_source=str(freestream_csv),
    )


def carriage_coefficients_vs_alpha(data: AeroData, mach: float, alpha_A_deg: Sequence[float] | None = None) -> dict[str, np.ndarray]:
    """Carriage coefficients at Z = 0 versus alpha_A at one Mach (paper Fig. 6).

    alpha_A_deg  angles to evaluate, deg (default: the table's own alpha_A grid)
    Returns {"alpha_A_deg": (n,), "CX": (n,), ..., "Cn": (n,)}, bilinear in (Mach, alpha_A).
    """
    m = data.check_mach(mach)
    alphas = np.degrees(data.carriage_alpha) if alpha_A_deg is None else np.asarray(alpha_A_deg, dtype=float)
    rad = np.array([data.check_alpha(math.radians(a)) for a in alphas])
    pts = np.column_stack([np.full(len(rad), m), rad])
    out = {"alpha_A_deg": np.array(alphas, dtype=float)}
    for c in COEFFICIENTS:
        out[c] = data._interpolators()[c](pts)
    return out

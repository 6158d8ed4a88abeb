"""The paper's tolerances: Table 1 (aerodynamic sign combinations A-E) and the inertial
tolerances of stage 2 (Table 2's tested values).

Paper, "Sensitivity Analysis": "Worst-case sensitivity combinations (A-E) are defined
for five proximity modes (Table 1)"; "Inertial Tolerances": ejection force 100 % /
70 % around the 90 % nominal, piston action point dX +-2 in and dY +-0.4 in, load
factor 0.9 and 2 g, moments of inertia +-5 %, aircraft weight +-3000 lb.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..case.loader import CaseError
from ..core.errors import InputError
from ..core.files import read_text_file
from ..core.units import INCH, POUND_MASS
from ..physics.aero_data import COEFFICIENTS

TOLERANCES_FILE = "table1_aero_tolerances.csv"


# -- Table 1: aerodynamic tolerance combinations -------------------------------------

@dataclass(frozen=True)
class AeroTolerances:
    """Table 1: per coefficient a tolerance and, per combination, its sign."""

    coefficients: tuple
    deltas: tuple
    combinations: dict  # letter -> tuple of signs (one per coefficient)
    source: str = ""

    def deltas_for(self, combination: str) -> dict:
        signs = self.combinations[combination]
        return {c: float(s) * d for c, d, s in zip(self.coefficients, self.deltas, signs) if s != 0}

    @property
    def names(self) -> list:
        return list(self.combinations)

    def to_dict(self) -> dict:
        return {"source": self.source, "coefficients": list(self.coefficients), "deltas": list(self.deltas),
                "combinations": {k: list(v) for k, v in self.combinations.items()}}


def read_aero_tolerances(path) -> AeroTolerances:
    """Read a Table 1 CSV: ``coefficient,delta,A,B,...`` with signs +1/-1/0 ('#' comments)."""

    path = Path(path)
    if not path.is_file():
        raise CaseError(f"{path}: aerodynamic tolerance table not found (Table 1: coefficient,delta,A,B,C,D,E)")
    try:
        text = read_text_file(path, "aerodynamic tolerance table")
        df = pd.read_csv(io.StringIO(text), comment="#", dtype=str, skipinitialspace=True)
    except InputError as err:
        raise CaseError(str(err)) from None
    except pd.errors.EmptyDataError:
        raise CaseError(f"{path}: the aerodynamic tolerance table is empty; it needs a header "
                        f"coefficient,delta,<combination>... and one row per coefficient") from None
    except pd.errors.ParserError as err:
        raise CaseError(f"{path}: not a readable CSV ({str(err).strip()})") from None
    df.columns = [c.strip() for c in df.columns]
    if list(df.columns[:2]) != ["coefficient", "delta"] or len(df.columns) < 3:
        raise CaseError(f"{path}: columns must be coefficient,delta,<combination>...; found {list(df.columns)}")
    combos = list(df.columns[2:])
    coefs, deltas, signs = [], [], {c: [] for c in combos}
    for i, row in df.iterrows():
        c = str(row["coefficient"]).strip()
        if c not in COEFFICIENTS:
            raise CaseError(f"{path}: data row {i + 1}: coefficient {c!r} unknown; allowed {list(COEFFICIENTS)}")
        if c in coefs:
            raise CaseError(f"{path}: data row {i + 1}: coefficient {c} appears twice")
        try:
            d = float(row["delta"])
        except (TypeError, ValueError):
            raise CaseError(f"{path}: data row {i + 1}, column 'delta': not a number ({row['delta']!r})") from None
        if not (math.isfinite(d) and 0 < d <= 5):
            raise CaseError(f"{path}: data row {i + 1}, column 'delta': must be in (0, 5], got {d}")
        coefs.append(c)
        deltas.append(d)
        for k in combos:
            v = str(row[k]).strip() if row[k] is not None else ""
            try:
                s = float(v)
            except ValueError:
                s = None
            if s not in (-1.0, 0.0, 1.0):
                raise CaseError(f"{path}: data row {i + 1} ({c}), column '{k}': sign must be +1, -1 or 0, got {v!r}")
            signs[k].append(int(s))
    if not coefs:
        raise CaseError(f"{path}: no coefficient rows")
    return AeroTolerances(tuple(coefs), tuple(deltas), {k: tuple(v) for k, v in signs.items()}, str(path))


def case_tolerances_path(case) -> Path:
    return Path(case.folder) / TOLERANCES_FILE


# -- Stage 2: the inertial tolerances (paper, "Inertial Tolerances"; Table 2) -----------

@dataclass(frozen=True)
class InertialTest:
    parameter: str  # key, e.g. "ejection_efficiency"
    name: str  # Table 2 row name
    tested: str  # Table 2 "tested value"
    value: float  # the tested value in `unit`
    unit: str
    changes: tuple  # ((condition field, value), ...)


def inertial_tests() -> list[InertialTest]:
    """The paper's tolerances, one run per tested value (Table 2)."""
    lb = 3000.0 * POUND_MASS
    T = InertialTest
    return [
        T("ejection_efficiency", "ejection force", "stiff wing (100 %)", 1.0, "-", (("ejection_efficiency", 1.0),)),
        T("ejection_efficiency", "ejection force", "elastic wing (70 %)", 0.7, "-", (("ejection_efficiency", 0.7),)),
        T("load_factor", "N, g", "0.9 g", 0.9, "g", (("load_factor", 0.9),)),
        T("load_factor", "N, g", "2 g", 2.0, "g", (("load_factor", 2.0),)),
        T("piston_dX", "piston action point X", "X-2 in (-5.1 cm)", -2.0, "in", (("piston_dX_m", -2.0 * INCH),)),
        T("piston_dX", "piston action point X", "X+2 in (+5.1 cm)", 2.0, "in", (("piston_dX_m", 2.0 * INCH),)),
        T("piston_dY", "piston action point Y", "Y-0.4 in (-1.0 cm)", -0.4, "in", (("piston_dY_m", -0.4 * INCH),)),
        T("piston_dY", "piston action point Y", "Y+0.4 in (+1.0 cm)", 0.4, "in", (("piston_dY_m", 0.4 * INCH),)),
        T("Ixx", "moment of inertia Ixx", "Ixx -5 %", 0.95, "x", (("inertia_scale_xx", 0.95),)),
        T("Ixx", "moment of inertia Ixx", "Ixx +5 %", 1.05, "x", (("inertia_scale_xx", 1.05),)),
        T("Iyy", "moment of inertia Iyy", "Iyy -5 %", 0.95, "x", (("inertia_scale_yy", 0.95),)),
        T("Iyy", "moment of inertia Iyy", "Iyy +5 %", 1.05, "x", (("inertia_scale_yy", 1.05),)),
        T("Izz", "moment of inertia Izz", "Izz -5 %", 0.95, "x", (("inertia_scale_zz", 0.95),)),
        T("Izz", "moment of inertia Izz", "Izz +5 %", 1.05, "x", (("inertia_scale_zz", 1.05),)),
        T("aircraft_weight", "alpha_A (A/C weight)", "weight -3000 lb", -3000.0, "lb",
          (("aircraft_weight_delta_kg", -lb),)),
        T("aircraft_weight", "alpha_A (A/C weight)", "weight +3000 lb", 3000.0, "lb",
          (("aircraft_weight_delta_kg", lb),)),
    ]

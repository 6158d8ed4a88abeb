"""The tolerances as probability distributions: a case's ``tolerances.toml``, validated, and the
map from a point of the unit hypercube to a release condition.

The paper ("F-16/SPICE Separation Analysis", Sensitivity Analysis and Inertial Tolerances)
gives each tolerance as a bound or a range and treats it one at a time.  A probabilistic
study needs a distribution for each; the file says which, with its bounds and *why*.

File layout (cases/f16_spice/tolerances.toml is the documented example)::

    [tolerances]
    description = "..."

    [parameters.piston_dX_in]
    distribution = "normal"      # "uniform" | "normal" | "triangular"
    mean = 0.0                   # normal: mean, sigma, optional low/high truncation
    sigma = 1.0                  # uniform: low, high; triangular: low, mode, high
    low = -2.0
    high = 2.0
    why = "bound +-2 in taken as 2 sigma; a part outside the drawing tolerance is rejected"

Parameter names are fixed (``PARAMETERS``) and carry the file's unit: aero deltas
``aero_delta_CX`` ... ``aero_delta_Cn`` (added to C_*0), ``ejection_efficiency`` and
``load_factor`` (the sampled value replaces the condition's), ``piston_dX_in`` and
``piston_dY_in`` (inches, added to the condition's offsets, frame A: X rearward, Y right),
``inertia_scale_xx/yy/zz`` (multiply the condition's scale), ``aircraft_weight_delta_lb``
(pounds, added; enters as its trimmed alpha_A).  Conversions go through core/units.py.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from scipy import stats

from ..core.errors import InputError
from ..core.files import read_text_file
from ..core.units import INCH, POUND_MASS

TOLERANCES_TOML = "tolerances.toml"

# u is clipped to [U_EPS, 1 - U_EPS] before an inverse CDF: a normal without truncation
# would map u = 0 or 1 to an infinite value (scrambled sequences never give them; a
# hand-made design might).
U_EPS = 1e-12


class ToleranceFileError(InputError):
    """A tolerances file that cannot be used; the message names the file and the field."""


@dataclass(frozen=True)
class ParameterSpec:
    """How a tolerance enters the release condition (case/schema.Condition)."""

    field: str  # condition field; "aero_deltas.<C>" for a coefficient delta
    how: str  # "add" (to the condition's value), "replace", "multiply"
    to_si: float  # file unit -> condition unit
    label: str
    stage2: str | None  # the parameter key of studies/tolerances.inertial_tests, if any


def _aero(c: str) -> ParameterSpec:
    return ParameterSpec(f"aero_deltas.{c}", "add", 1.0, f"aero delta {c} (on {c}0)", None)


PARAMETERS: dict[str, ParameterSpec] = {
    **{f"aero_delta_{c}": _aero(c) for c in ("CX", "CY", "CZ", "Cl", "Cm", "Cn")},
    "ejection_efficiency": ParameterSpec("ejection_efficiency", "replace", 1.0, "ejection efficiency",
                                         "ejection_efficiency"),
    "piston_dX_in": ParameterSpec("piston_dX_m", "add", INCH, "piston action point dX, in", "piston_dX"),
    "piston_dY_in": ParameterSpec("piston_dY_m", "add", INCH, "piston action point dY, in", "piston_dY"),
    "inertia_scale_xx": ParameterSpec("inertia_scale_xx", "multiply", 1.0, "Ixx scale", "Ixx"),
    "inertia_scale_yy": ParameterSpec("inertia_scale_yy", "multiply", 1.0, "Iyy scale", "Iyy"),
    "inertia_scale_zz": ParameterSpec("inertia_scale_zz", "multiply", 1.0, "Izz scale", "Izz"),
    "load_factor": ParameterSpec("load_factor", "replace", 1.0, "load factor N, g", "load_factor"),
    "aircraft_weight_delta_lb": ParameterSpec("aircraft_weight_delta_kg", "add", POUND_MASS,
                                              "aircraft weight change, lb", "aircraft_weight"),
}


def apply_parameter(cond: dict, name: str, value: float) -> dict:
    """Apply one tolerance's value (in its file unit) to a condition dict, in place."""
    p = PARAMETERS[name]
    x = float(value) * p.to_si
    if p.field.startswith("aero_deltas."):
        c = p.field.split(".", 1)[1]
        deltas = cond["aero_deltas"] = dict(cond.get("aero_deltas") or {})
        deltas[c] = deltas.get(c, 0.0) + x
    elif p.how == "replace":
        cond[p.field] = x
    elif p.how == "multiply":
        cond[p.field] = float(cond.get(p.field, 1.0)) * x
    else:
        cond[p.field] = float(cond.get(p.field) or 0.0) + x
    return cond


# -- the file -----------------------------------------------------------------------------

class Distribution(BaseModel):
    """One tolerance's distribution, in the unit of its parameter name."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    distribution: Literal["uniform", "normal", "triangular"]
    why: str = Field(min_length=8, description="where the distribution and its bounds come from")
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    sigma: float | None = Field(None, gt=0)
    mode: float | None = None

    @model_validator(mode="after")
    def _complete(self):
        need = {"uniform": ("low", "high"), "normal": ("mean", "sigma"), "triangular": ("low", "mode", "high")}
        allowed = {"uniform": {"low", "high"}, "normal": {"mean", "sigma", "low", "high"},
                   "triangular": {"low", "mode", "high"}}[self.distribution]
        missing = [k for k in need[self.distribution] if getattr(self, k) is None]
        if missing:
            raise ValueError(f"a {self.distribution} distribution needs {', '.join(need[self.distribution])}; "
                             f"missing {', '.join(missing)}")
        extra = [k for k in ("low", "high", "mean", "sigma", "mode") if getattr(self, k) is not None
                 and k not in allowed]
        if extra:
            raise ValueError(f"{', '.join(extra)} not used by a {self.distribution} distribution "
                             f"(allowed: {', '.join(sorted(allowed))}, why)")
        vals = [v for v in (self.low, self.high, self.mean, self.mode) if v is not None]
        if not all(math.isfinite(v) for v in vals):
            raise ValueError("every bound must be a finite number")
        if self.low is not None and self.high is not None and not self.low < self.high:
            raise ValueError(f"low ({self.low}) must be below high ({self.high})")
        if self.distribution == "triangular" and not self.low <= self.mode <= self.high:
            raise ValueError(f"mode ({self.mode}) must lie in [low, high] = [{self.low}, {self.high}]")
        if self.distribution == "normal":
            if (self.low is None) != (self.high is None):
                raise ValueError("a truncated normal needs both low and high")
            if self.low is not None and not self.low <= self.mean <= self.high:
                raise ValueError(f"mean ({self.mean}) must lie in the truncation [low, high]")
        return self

    def frozen(self):
        """The scipy.stats distribution."""
        if self.distribution == "uniform":
            return stats.uniform(loc=self.low, scale=self.high - self.low)
        if self.distribution == "triangular":
            w = self.high - self.low
            return stats.triang(c=(self.mode - self.low) / w, loc=self.low, scale=w)
        if self.low is None:
            return stats.norm(loc=self.mean, scale=self.sigma)
        return stats.truncnorm((self.low - self.mean) / self.sigma, (self.high - self.mean) / self.sigma,
                               loc=self.mean, scale=self.sigma)

    def support(self) -> tuple[float, float]:
        """[low, high]; a normal without truncation: mean +- 4 sigma (for plots)."""
        if self.low is not None:
            return float(self.low), float(self.high)
        return float(self.mean - 4 * self.sigma), float(self.mean + 4 * self.sigma)

    def shifted(self, by: float) -> "Distribution":
        upd = {k: getattr(self, k) + by for k in ("low", "high", "mean", "mode") if getattr(self, k) is not None}
        return self.model_copy(update=upd)


class ToleranceFile(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    tolerances: dict = Field(default_factory=dict, description="description, source: free text")
    parameters: dict[str, Distribution] = Field(min_length=1)

    @model_validator(mode="after")
    def _names(self):
        bad = [k for k in self.parameters if k not in PARAMETERS]
        if bad:
            raise ValueError(f"unknown parameter(s) {bad}; allowed {list(PARAMETERS)}")
        return self


# -- the set used by a study ---------------------------------------------------------------

@dataclass(frozen=True)
class ToleranceSet:
    """The tolerances of a study, in file order; ``source`` is the file they came from."""

    names: tuple
    distributions: tuple  # Distribution, one per name
    source: str
    shifts: tuple = ()  # ((name, shift in its unit), ...) applied on top of the file

    @property
    def dimension(self) -> int:
        return len(self.names)

    def spec(self, name: str) -> ParameterSpec:
        return PARAMETERS[name]

    def values(self, u) -> np.ndarray:
        """Parameter values (file units) from points of the unit hypercube, shape (n, d)."""
        u = np.clip(np.atleast_2d(np.asarray(u, dtype=float)), U_EPS, 1.0 - U_EPS)
        if u.shape[1] != self.dimension:
            raise ValueError(f"points have {u.shape[1]} coordinates, the tolerances {self.dimension}")
        return np.column_stack([d.frozen().ppf(u[:, i]) for i, d in enumerate(self.distributions)])

    def condition(self, base: dict, values) -> dict:
        """The release condition (Condition.model_dump() form) for one row of values."""
        out = {**base, "aero_deltas": dict(base.get("aero_deltas") or {})}
        for name, v in zip(self.names, values):
            apply_parameter(out, name, v)
        return out

    def with_shifts(self, shifts: dict) -> "ToleranceSet":
        """The same tolerances with some distributions moved by a constant (file units):
        the rare-event validation makes a probability of about 1e-2 this way."""
        bad = [k for k in shifts if k not in self.names]
        if bad:
            raise ToleranceFileError(f"--shift: {bad} not among the tolerances of {self.source} "
                                     f"({list(self.names)})")
        dists = tuple(d.shifted(shifts[n]) if n in shifts else d for n, d in zip(self.names, self.distributions))
        return ToleranceSet(self.names, dists, self.source, tuple(sorted({**dict(self.shifts), **shifts}.items())))

    def to_dict(self) -> dict:
        return {"source": self.source, "shifts": dict(self.shifts),
                "parameters": {n: d.model_dump(exclude_none=True) for n, d in zip(self.names, self.distributions)}}


def _message(path: Path, err: ValidationError) -> str:
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"])
        lines.append(f"{path}: field '{loc or '(file)'}': {e['msg']}")
    return "\n".join(lines)


def load_tolerances(path) -> ToleranceSet:
    """Read and validate a tolerances file; ToleranceFileError names the file and the field."""
    path = Path(path)
    if not path.is_file():
        raise ToleranceFileError(f"{path}: tolerances file not found (a case's {TOLERANCES_TOML}, or --tolerances)")
    try:
        raw = tomllib.loads(read_text_file(path, "tolerances file"))
    except InputError as err:
        raise ToleranceFileError(str(err)) from None
    except tomllib.TOMLDecodeError as err:
        raise ToleranceFileError(f"{path}: not valid TOML: {err}") from None
    try:
        spec = ToleranceFile(**raw)
    except ValidationError as err:
        raise ToleranceFileError(_message(path, err)) from None
    return ToleranceSet(tuple(spec.parameters), tuple(spec.parameters.values()), str(path))


def case_tolerances_file(case) -> Path:
    return Path(case.folder) / TOLERANCES_TOML


def parse_shifts(items) -> dict:
    """--shift NAME=VALUE (repeatable) -> {name: value}."""
    out = {}
    for it in items or []:
        if "=" not in it:
            raise ToleranceFileError(f"--shift expects NAME=VALUE (e.g. aero_delta_Cn=-0.2), got {it!r}")
        k, v = it.split("=", 1)
        try:
            out[k.strip()] = float(v)
        except ValueError:
            raise ToleranceFileError(f"--shift {it!r}: {v!r} is not a number") from None
        if not math.isfinite(out[k.strip()]):
            raise ToleranceFileError(f"--shift {it!r}: allowed a finite number")
    return out


def _file_range(name: str, base: dict) -> tuple[float, float]:
    """The values of tolerance ``name`` (its file unit) that keep the condition's field inside the
    range the schema allows (case/schema.Condition) from the base condition ``base``."""
    from ..case.schema import AERO_DELTA_MAX, condition_bounds

    p = PARAMETERS[name]
    if p.field.startswith("aero_deltas."):
        lo, hi = -AERO_DELTA_MAX, AERO_DELTA_MAX
        b = float((base.get("aero_deltas") or {}).get(p.field.split(".", 1)[1], 0.0))
    else:
        lo, hi = condition_bounds(p.field)[:2]
        b = float(base.get(p.field) or (1.0 if p.how == "multiply" else 0.0))
    if p.how == "add":
        return (lo - b) / p.to_si, (hi - b) / p.to_si
    if p.how == "multiply":
        return lo / b, hi / b
    return lo / p.to_si, hi / p.to_si


def _centre(d: Distribution) -> float:
    if d.distribution == "normal":
        return d.mean
    return d.mode if d.distribution == "triangular" else (d.low + d.high) / 2


def check_shifts(tol: ToleranceSet, base: dict) -> None:
    """Refuse a --shift that moves a distribution's centre (its mean, mode or mid-range) outside the
    values the condition allows: every release of the study would fail (a delta of C_l by 1e9)."""
    for name, by in tol.shifts:
        d = tol.distributions[tol.names.index(name)]
        lo, hi = _file_range(name, base)
        c = _centre(d)
        if not lo <= c <= hi:
            raise ToleranceFileError(f"--shift {name}={by:g}: moves its distribution's centre to {c:g}, outside "
                                     f"[{lo:g}, {hi:g}], the values of {name} a release condition allows")

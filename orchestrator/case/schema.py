"""The case file (case.toml) as typed, validated models: what a case may say, and in which units.

Nothing runs on an invalid case: ``load_case`` raises ``CaseError`` whose
message names the file, the field (or the CSV row and column) and what is
allowed.  Units are in the field names (``mass_kg``, ``altitude_ft``...); the
loader converts to SI once (orchestrator/frames.py).

Layout of case.toml (see cases/f16_spice/case.toml for a documented example):

    [case]        name, description
    [fmus]        store, ejector: FMU files ("project:Store6DOF" = fmus/Store6DOF.fmu)
    [store]       mass and inertia, piston points
    [ejector]     manufacturer's curve CSV, stroke, nominal efficiency, wing mode
    [aero]        carriage / freestream CSV templates ({configuration}, {span}, {canards}, {wing}),
                  reference area and length, blend
    [aircraft]    weight, wing area, lift slope: the trim angle of attack at a condition
    [geometry]    the geometry file and the variants it offers
    [configurations.NAME]  aircraft configurations: label, parts left out
    [nominal]     the default release condition
    [simulation]  end time, communication steps, stop distance, substeps
    [criteria]    success criteria, in inches (paper: 3 in nominal, 1 in sensitivity)
    [envelope]    the release envelope swept by campaigns
"""

from __future__ import annotations

import math
import string
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, StrictBool, field_validator, model_validator

from ..core.bounds import field_bounds
from ..physics.aero_data import COEFFICIENTS

AERO_DELTA_MAX = 5.0  # |aero delta| a condition allows (Condition.aero_deltas)


class _Strict(BaseModel):
    # no NaN or infinity in any number of a case: they pass every bound unseen (NaN compares false)
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class CaseInfo(_Strict):
    name: str
    description: str = ""
    allow_external_paths: StrictBool = Field(False, description="let paths of the case point outside its folder "
                                                          "(refused by default: a case is a self-contained folder)")


class FMUs(_Strict):
    store: str = "project:Store6DOF"
    ejector: str = "project:EjectorElasticWing"


class Store(_Strict):
    mass_kg: float = Field(gt=0, le=20000)
    Ixx_kgm2: float = Field(gt=0)
    Iyy_kgm2: float = Field(gt=0)
    Izz_kgm2: float = Field(gt=0)
    Ixy_kgm2: float = 0.0
    Ixz_kgm2: float = 0.0
    Iyz_kgm2: float = 0.0
    piston_fwd_x_m: float = Field(description="body x of the forward piston point (positive forward of the CG)")
    piston_aft_x_m: float = Field(description="body x of the aft piston point (negative: behind the CG)")
    piston_y_m: float = 0.0
    piston_z_m: float = Field(le=0, description="body z of the piston points (negative: above the CG)")

    @model_validator(mode="after")
    def _tensor(self):
        J = np.array([[self.Ixx_kgm2, -self.Ixy_kgm2, -self.Ixz_kgm2],
                      [-self.Ixy_kgm2, self.Iyy_kgm2, -self.Iyz_kgm2],
                      [-self.Ixz_kgm2, -self.Iyz_kgm2, self.Izz_kgm2]])
        ev = np.linalg.eigvalsh(J)
        if ev.min() <= 0:
            raise ValueError(f"the inertia tensor must be positive definite (eigenvalues {ev.round(3).tolist()})")
        a, b, c = sorted(ev)
        if c > a + b + 1e-9 * c:
            raise ValueError("principal moments of inertia violate the triangle inequality (not a physical body)")
        if self.piston_fwd_x_m <= self.piston_aft_x_m:
            raise ValueError("piston_fwd_x_m must be forward of (greater than) piston_aft_x_m")
        return self


class Ejector(_Strict):
    curve: str = Field(description="CSV with columns extension_m (or time_s), F_fwd_N, F_aft_N")
    stroke_m: float = Field(gt=0, le=0.5)
    nominal_efficiency: float = Field(0.9, gt=0.3, le=1.0)
    wing_modal_mass_kg: float = Field(250.0, gt=0)
    wing_damping_ratio: float = Field(0.05, ge=0, lt=1)
    stroke_end_band_m: float = Field(0.002, gt=0, le=0.02)


# The placeholders an aero table template may use: the condition's fields (case/loader.py aero_files)
AERO_PLACEHOLDERS = ("configuration", "span", "canards", "wing")


def _check_template(v: str) -> str:
    """A path template whose only replacement fields are {name} of AERO_PLACEHOLDERS."""
    allowed = ", ".join(f"{{{k}}}" for k in AERO_PLACEHOLDERS)
    try:
        fields = [(f, spec, conv) for _, f, spec, conv in string.Formatter().parse(v) if f is not None]
    except ValueError as err:  # an unmatched brace
        raise ValueError(f"not a valid path template ({err}); placeholders are {allowed}, a literal brace is "
                         f"written {{{{ or }}}}") from None
    for f, spec, conv in fields:
        if f not in AERO_PLACEHOLDERS or spec or conv:
            shown = "{" + f + (f"!{conv}" if conv else "") + (f":{spec}" if spec else "") + "}"
            raise ValueError(f"unknown placeholder {shown}; allowed {allowed} (no format spec or conversion)")
    return v


class Aero(_Strict):
    carriage: str = Field(description="CSV path template, may use {configuration}, {span}, {canards}, {wing}")
    freestream: str = Field(description="CSV path template, may use {span}, {canards} (and {configuration}, {wing})")
    ref_area_m2: float = Field(gt=0)
    ref_length_m: float = Field(gt=0)
    blend: Literal["linear", "step"] = "linear"
    blend_distance_m: float = Field(5.0, gt=0, le=50)
    incidence_deg: float = Field(0.0, ge=-10, le=10, description="store mounting pitch incidence; only 0 for now")

    @field_validator("carriage", "freestream")
    @classmethod
    def _templates(cls, v):
        return _check_template(v)

    @field_validator("incidence_deg")
    @classmethod
    def _no_incidence_yet(cls, v):
        # The store 6DOF starts at the carriage attitude b = F (core/frames.py) and the clearance
        # geometry is drawn in it; a mounting incidence would shift the carriage coefficients
        # (physics/aero.py) while the body still starts level: at 2 deg, Cm at t = 0 came out
        # -0.265 instead of the table's -0.455.  Refused until the initial attitude follows it.
        if v != 0.0:
            raise ValueError("a mounting incidence other than 0 is not supported: the store starts at the carriage "
                             "attitude (body = aircraft axes) and its geometry is drawn so, so the aerodynamic "
                             "model and the attitude would disagree; give the carriage table at the store's "
                             "own attitude and set 0")
        return v


class Aircraft(_Strict):
    name: str = ""
    weight_kg: float = Field(gt=0)
    wing_area_m2: float = Field(gt=0)
    lift_slope_per_deg: float = Field(gt=0, le=0.5)
    zero_lift_alpha_deg: float = Field(0.0, ge=-10, le=10)


class Geometry(_Strict):
    file: str = "geometry.toml"
    spans: list[str] = Field(min_length=1)
    canards: list[str] = Field(min_length=1)
    wing_variants: list[str] = Field(default_factory=lambda: ["baseline"], min_length=1)


class Configuration(_Strict):
    label: str
    without_parts: list[str] = Field(default_factory=list)


class Condition(_Strict):
    """A release condition: everything that can change from one release to the next."""

    mach: float = Field(gt=0.05, lt=3.0)
    altitude_ft: float = Field(ge=-1000, le=60000)
    load_factor: float = Field(ge=0.0, le=9.0)
    alpha_deg: float | None = Field(None, ge=-10, le=25, description="aircraft AoA; None: trimmed from [aircraft]")
    configuration: str
    span: str
    canards: str
    wing: str = "baseline"
    ejection_efficiency: float | None = Field(None, gt=0.3, le=1.0, description="None: [ejector] nominal")
    piston_dX_m: float = Field(0.0, ge=-0.2, le=0.2)
    piston_dY_m: float = Field(0.0, ge=-0.05, le=0.05)
    inertia_scale_xx: float = Field(1.0, gt=0.5, lt=1.5)
    inertia_scale_yy: float = Field(1.0, gt=0.5, lt=1.5)
    inertia_scale_zz: float = Field(1.0, gt=0.5, lt=1.5)
    aircraft_weight_delta_kg: float = Field(0.0, ge=-10000, le=10000)
    aero_deltas: dict[str, float] = Field(default_factory=dict)
    blend: Literal["linear", "step"] | None = None

    @field_validator("aero_deltas")
    @classmethod
    def _deltas(cls, v):
        bad = [k for k in v if k not in COEFFICIENTS]
        if bad:
            raise ValueError(f"unknown coefficient(s) {bad}; allowed {list(COEFFICIENTS)}")
        for k, x in v.items():
            if not math.isfinite(x) or abs(x) > AERO_DELTA_MAX:
                raise ValueError(f"delta for {k} must be finite and within +-{AERO_DELTA_MAX:g}, got {x}")
        return v


# Lower bounds of the steps, tolerances of a release's cost: each keeps the longest release
# (t_end_s = 10 s) bounded in time and memory, and none is near what the accuracy needs.  A
# communication step costs ~50 us and one row of the history: at most 2e5 steps while the
# ejector strokes, 1e5 after it.  An RK4 substep (C, fmi2DoStep) costs ~0.1-0.5 us: at most 1e7
# per FMU and release, 100 per tau_travel of the project's ejector (1e-4 s).  (1e-12 s ran for
# hours.)  The geometry's max_surface_error has its own (geometry/spec.py).
MIN_STEP_STROKE_S = 5e-5
MIN_STEP_FREE_S = 1e-4
MIN_SUBSTEP_S = 1e-6


class Simulation(_Strict):
    t_end_s: float = Field(1.0, gt=0, le=10)
    step_stroke_s: float = Field(2.5e-4, ge=MIN_STEP_STROKE_S, le=0.01,
                                 description="communication step while the ejector strokes")
    step_free_s: float = Field(2.0e-3, ge=MIN_STEP_FREE_S, le=0.05, description="communication step afterwards")
    clear_distance_m: float = Field(3.0, gt=0, description="stop once clear of every part by this")
    exact_clearance_within_m: float = Field(
        0.5, gt=0, description="parts farther than this (by a certified lower bound) are not sent to FCL; their "
        "recorded distance is that lower bound. d_min below it is always exact")
    store_max_substep_s: float = Field(5.0e-4, ge=MIN_SUBSTEP_S, le=0.01)
    ejector_max_substep_s: float = Field(5.0e-5, ge=MIN_SUBSTEP_S, le=0.001)

    @model_validator(mode="after")
    def _steps(self):
        if self.step_free_s < self.step_stroke_s:
            raise ValueError("step_free_s must be >= step_stroke_s")
        return self


class Criteria(_Strict):
    nominal_in: float = Field(3.0, gt=0)
    sensitivity_in: float = Field(1.0, gt=0)
    collision_in: float = Field(0.0, ge=0, description="distances at or below this count as a collision")
    monitored_only: list[str] = Field(
        default_factory=list,
        description="parts whose distance is recorded and checked for collision but not counted in d_min "
        "(the store's own pylon: it carries the store, so its carriage distance is no clearance)")


class Envelope(_Strict):
    mach: list[float] = Field(min_length=1)
    altitude_ft: list[float] = Field(min_length=1)
    load_factor: list[float] = Field(min_length=1)
    configurations: list[str] | None = None
    spans: list[str] | None = None


class CaseFile(_Strict):
    case: CaseInfo
    fmus: FMUs = FMUs()
    store: Store
    ejector: Ejector
    aero: Aero
    aircraft: Aircraft
    geometry: Geometry
    configurations: dict[str, Configuration] = Field(min_length=1)
    nominal: Condition
    simulation: Simulation = Simulation()
    criteria: Criteria = Criteria()
    envelope: Envelope | None = None


def condition_bounds(field: str) -> tuple[float, float, bool, bool]:
    """(low, high, low is excluded, high is excluded) of a numeric Condition field, from the schema
    itself: a command that checks a value before it builds a condition uses the same range."""
    lo, lo_open, hi, hi_open = field_bounds(Condition, field)
    return (-math.inf if lo is None else lo), (math.inf if hi is None else hi), lo_open, hi_open


def in_condition_bounds(field: str, value: float) -> bool:
    lo, hi, lo_open, hi_open = condition_bounds(field)
    return (math.isfinite(value) and (lo < value if lo_open else lo <= value)
            and (value < hi if hi_open else value <= hi))


def bounds_text(field: str) -> str:
    """The range of a Condition field as an interval: ``[-10, 25]``, ``(0.05, 3)``."""
    lo, hi, lo_open, hi_open = condition_bounds(field)
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"

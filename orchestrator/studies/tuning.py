"""Flight-test tuning: fit model parameters so that the simulated release matches a measured one.

Paper, "RR6DS": "The aerodynamic model is tuned using flight-test data";
docs/DESIGN.md, "Studies".  Chosen parameters -- aerodynamic coefficient deltas, the ejection
efficiency and other condition fields, any parameter of the store or ejector
FMU -- are adjusted by bounded nonlinear least squares over co-simulations
(scipy.optimize.least_squares, trust-region reflective):

    r_i = (x_sim(t_i; p) - x_meas(t_i)) / sigma_i

over every fitted channel and measured time t_i (the simulation is sampled on
the measured grid by linear interpolation; angle differences wrapped to
+-180 deg).  The Jacobian is by finite differences with one absolute step per
parameter (forward during the search, central at the solution).  The
parameter covariance is

    C = inv(J^T J)            when every sigma is a known measurement uncertainty,
    C = inv(J^T J) * s^2      s^2 = sum r^2 / (m - n), when only relative weights are known.

Frames and units: trajectory channels are in frame A of orchestrator/frames.py
(X rearward, Y right, Z up, origin at the store CG in carriage), metres; the
3-2-1 Euler angles in degrees; time in seconds from release.

Measured trajectory file (CSV, '#' comments):
    time_s, X_m, Y_m, Z_m, roll_deg, pitch_deg, yaw_deg       required
    sigma_<channel>   optional per-point standard deviation of a channel, in its unit
                      (e.g. sigma_X_m, sigma_yaw_deg)

Tuning spec (TOML; paths relative to the spec file)::

    [measured]
    file = "measured_release.csv"
    [condition]                  # the test's release condition: changes from the case's [nominal]
    mach = 0.9
    configuration = "clean"
    [channels]                   # fitted channels (default: all six); sigma (known, in the
    X_m = { sigma = 0.01 }       # channel's unit) or weight (relative only); a sigma_<channel>
    yaw_deg = { sigma = 0.3 }    # column of the measured file takes precedence
    [[parameter]]
    name = "aero:Cn"             # aero:<CX|CY|CZ|Cl|Cm|Cn>  delta on C_*0 (aero.py)
    bounds = [-0.3, 0.3]         # <condition field>          e.g. ejection_efficiency, inertia_scale_yy
    start = 0.0                  # store:<FMU parameter>      e.g. store:Iyy  (store_overrides)
    step = 0.005                 # ejector:<FMU parameter>    e.g. ejector:force_scale (ejector_overrides)
    [fit]
    max_evaluations = 40

Tuned parameter file (TOML, written by ``write_tuned_params``, read by
``load_params``): [aero_deltas], [condition], [store_overrides],
[ejector_overrides]; a [fit] table records the fit and is ignored on load.
``apply_params`` turns it into what ReleaseSimulator.run takes.
"""

from __future__ import annotations

import difflib
import logging
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from scipy.optimize import least_squares

from ..case.loader import Case, CaseError, validate_condition
from ..case.schema import Condition
from ..core.errors import InputError, SimulationError
from ..core.files import read_text_file, write_json
from ..cosim.parameters import tuning_range
from ..cosim.simulator import ReleaseSimulator
from ..physics.aero_data import COEFFICIENTS
from .cts import simulated_duration
from .progress import progress_bar
from .provenance import stamp, study_provenance
from .tuned_params import (TUNABLE_CONDITION, TunedParams, TuningError, apply_params, load_params,  # noqa: F401
                           rack_mass, write_tuned_params)
from .trajectory_files import (TRAJECTORY_CHANNELS, channel_difference, history_on_grid, read_trajectory_csv,
                               sample_trajectory, write_trajectory_csv)

logger = logging.getLogger(__name__)

# Paper tolerances scale these default finite-difference steps: aero tolerances
# are +-0.25 (Table 1), ejection 70-100 %, piston point +-2 in, inertia +-5 %.
DEFAULT_STEP = {"aero": 0.005, "ejection_efficiency": 0.005, "piston_dX_m": 0.002, "piston_dY_m": 0.0005,
                "inertia_scale_xx": 0.005, "inertia_scale_yy": 0.005, "inertia_scale_zz": 0.005,
                "load_factor": 0.01, "alpha_deg": 0.05, "aircraft_weight_delta_kg": 50.0}
FMU_RELATIVE_STEP = 0.005  # of |start| for FMU parameters (1e-3 absolute when start is 0)
AERO_DELTA_LIMIT = 5.0  # case.py Condition: |delta| <= 5
# Weights used when a channel has neither a sigma nor a weight: a typical
# photogrammetric accuracy (1 cm, 0.5 deg); the covariance is then rescaled by s^2.
DEFAULT_SCALE = {"X_m": 0.01, "Y_m": 0.01, "Z_m": 0.01, "roll_deg": 0.5, "pitch_deg": 0.5, "yaw_deg": 0.5}


# ---------------------------------------------------------------------------
# Spec
# ---------------------------------------------------------------------------


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class MeasuredSpec(_Strict):
    file: str


class ChannelSpec(_Strict):
    sigma: float | None = Field(None, gt=0, description="known 1-sigma measurement uncertainty, channel unit")
    weight: float | None = Field(None, gt=0, description="relative weight (1/unit) when sigma is unknown")

    @model_validator(mode="after")
    def _one(self):
        if self.sigma is not None and self.weight is not None:
            raise ValueError("give sigma or weight, not both")
        return self


class ParameterSpec(_Strict):
    name: str
    bounds: tuple[float, float]
    start: float | None = None
    step: float | None = Field(None, gt=0)


class FitSpec(_Strict):
    max_evaluations: int = Field(40, ge=1, le=2000, description="simulations for the search (Jacobians excluded)")
    xtol: float = Field(1e-6, gt=0, lt=1)
    ftol: float = Field(1e-8, gt=0, lt=1)


class TuningSpecFile(_Strict):
    measured: MeasuredSpec
    condition: dict = Field(default_factory=dict)
    channels: dict[str, ChannelSpec] | None = None
    parameter: list[ParameterSpec] = Field(min_length=1)
    fit: FitSpec = FitSpec()


@dataclass
class TuningSpec:
    """A loaded spec: the measured file resolved against the spec's folder."""

    file: Path | None
    measured_file: Path
    condition: dict
    channels: dict[str, ChannelSpec] | None
    parameters: list[ParameterSpec]
    fit: FitSpec


def load_tuning_spec(path) -> TuningSpec:
    """Read a tuning spec TOML (format in the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise TuningError(f"{path}: tuning spec not found")
    try:
        raw = tomllib.loads(read_text_file(path, "tuning spec"))
    except InputError as err:  # not text (a binary file, not UTF-8), unreadable
        raise TuningError(str(err)) from None
    except tomllib.TOMLDecodeError as err:
        raise TuningError(f"{path}: not valid TOML: {err}") from None
    try:
        spec = TuningSpecFile(**raw)
    except ValidationError as err:
        lines = [f"{path}: field '{'.'.join(str(p) for p in e['loc'])}': {e['msg']}" for e in err.errors()]
        raise TuningError("\n".join(lines)) from None
    return TuningSpec(file=path, measured_file=(path.parent / spec.measured.file).resolve(), condition=dict(spec.condition),
                      channels=dict(spec.channels) if spec.channels is not None else None,
                      parameters=list(spec.parameter), fit=spec.fit)


# ---------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------


@dataclass
class TunedParameter:
    """One fit parameter: kind aero | condition | store | ejector, the key inside it, start, bounds, step."""

    name: str
    kind: str
    key: str
    start: float
    lower: float
    upper: float
    step: float
    unit: str = ""


def _allowed_range(field_name: str) -> tuple[float, bool, float, bool, str]:
    """(lo, lo inclusive, hi, hi inclusive, text) of a Condition field, from its pydantic constraints."""
    lo, lo_in, hi, hi_in, parts = -math.inf, False, math.inf, False, []
    for m in Condition.model_fields[field_name].metadata:
        for attr, op in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
            v = getattr(m, attr, None)
            if v is not None:
                parts.append(f"{op} {v:g}")
                if attr in ("gt", "ge"):
                    lo, lo_in = float(v), attr == "ge"
                else:
                    hi, hi_in = float(v), attr == "le"
    return lo, lo_in, hi, hi_in, " and ".join(parts) or "any finite number"


def resolve_parameters(specs, case: Case, sim, cond: Condition, source: str = "tuning spec") -> list[TunedParameter]:
    """Check each parameter's name, bounds and start; fill in defaults.

    Errors name ``source``, the parameter (``parameter[i]``) and the allowed
    names or range.  Starts default to the value the case gives at ``cond``.
    """
    out: list[TunedParameter] = []
    seen = set()
    store_par = ej_par = None
    for i, ps in enumerate(specs):
        where = f"{source}: field 'parameter[{i}]' ({ps.name!r})"
        name = ps.name.strip()
        if name in seen:
            raise TuningError(f"{where}: parameter given twice")
        seen.add(name)
        kind, _, key = name.partition(":") if ":" in name else ("condition", "", name)
        unit = ""
        if kind == "aero":
            if key not in COEFFICIENTS:
                raise TuningError(f"{where}: unknown coefficient {key!r}; allowed aero:{'|'.join(COEFFICIENTS)}")
            lo, lo_in, hi, hi_in = -AERO_DELTA_LIMIT, True, AERO_DELTA_LIMIT, True
            txt = f"within +-{AERO_DELTA_LIMIT:g}"
            start = cond.aero_deltas.get(key, 0.0)
            step = DEFAULT_STEP["aero"]
        elif kind == "condition":
            if key not in TUNABLE_CONDITION:
                close = difflib.get_close_matches(key, TUNABLE_CONDITION, n=1)
                raise TuningError(
                    f"{where}: unknown parameter; allowed: aero:<{'|'.join(COEFFICIENTS)}>, one of {list(TUNABLE_CONDITION)}, "
                    f"store:<FMU parameter>, ejector:<FMU parameter>" + (f" (did you mean {close[0]!r}?)" if close else ""))
            lo, lo_in, hi, hi_in, txt = _allowed_range(key)
            start = getattr(cond, key)
            if start is None and key == "ejection_efficiency":
                start = case.spec.ejector.nominal_efficiency
            elif start is None and key == "alpha_deg":
                start = case.alpha_A_deg(cond)
            step = DEFAULT_STEP[key]
        elif kind in ("store", "ejector"):
            inst = sim.store if kind == "store" else sim.ejector
            if inst.causality.get(key) != "parameter" or key not in inst.vr:
                params = sorted(n for n, c in inst.causality.items() if c == "parameter")
                close = difflib.get_close_matches(key, params, n=3)
                raise TuningError(f"{where}: {inst.path.name} has no Real parameter {key!r}"
                                  + (f"; closest: {close}" if close else f"; its parameters: {params[:30]}"))
            mv = next(v for v in inst.md.modelVariables if v.name == key)
            lo = float(mv.min) if getattr(mv, "min", None) is not None else -math.inf
            hi = float(mv.max) if getattr(mv, "max", None) is not None else math.inf
            lo, lo_in, hi, hi_in, txt = tuning_range(kind, key, lo, hi)  # and the rule of the FMU parameter set
            unit = getattr(mv, "unit", None) or ""
            if store_par is None:
                store_par, ej_par, _ = sim.fmu_parameters(cond, math.radians(case.alpha_A_deg(cond)))
            start = (store_par if kind == "store" else ej_par).get(key, inst.start.get(key))
            step = FMU_RELATIVE_STEP * abs(start) if start else 1e-3
        else:
            raise TuningError(f"{where}: unknown kind {kind!r}; allowed aero:, store:, ejector: or a condition field "
                              f"{list(TUNABLE_CONDITION)}")
        b0, b1 = (float(b) for b in ps.bounds)
        if not (math.isfinite(b0) and math.isfinite(b1) and b0 < b1):
            raise TuningError(f"{where}: bounds [{b0:g}, {b1:g}] must be finite with lower < upper")
        inside = (b0 > lo or (lo_in and b0 == lo)) and (b1 < hi or (hi_in and b1 == hi))
        if not inside:
            raise TuningError(f"{where}: bounds [{b0:g}, {b1:g}] go outside the parameter's range ({txt})")
        if ps.start is not None:
            start = float(ps.start)
        if start is None or not math.isfinite(start):
            raise TuningError(f"{where}: no start value; give 'start'")
        if not b0 <= start <= b1:
            raise TuningError(f"{where}: start {start:g} is outside the bounds [{b0:g}, {b1:g}]")
        step = float(ps.step) if ps.step is not None else step
        if step >= 0.5 * (b1 - b0):
            raise TuningError(f"{where}: finite-difference step {step:g} must be below half the bounds' width {b1 - b0:g}")
        out.append(TunedParameter(name=name, kind=kind, key=key, start=float(start), lower=b0, upper=b1, step=step,
                                  unit=unit))
    return out


def split_values(case: Case, cond: Condition, params: list[TunedParameter], x) -> tuple[Condition, dict, dict]:
    """(condition, store_overrides, ejector_overrides) for parameter values ``x``."""
    data = cond.model_dump()
    deltas = dict(data.get("aero_deltas") or {})
    store, ej = {}, {}
    for p, v in zip(params, x):
        v = float(v)
        if p.kind == "aero":
            deltas[p.key] = v
        elif p.kind == "condition":
            data[p.key] = v
        elif p.kind == "store":
            store[p.key] = v
        else:
            ej[p.key] = v
    data["aero_deltas"] = deltas
    ej.update(rack_mass(store, ej))  # one store mass: the rack carries the tuned one too
    return validate_condition(case, data, "tuned condition"), store, ej


# ---------------------------------------------------------------------------
# Measured trajectory
# ---------------------------------------------------------------------------


@dataclass
class Measured:
    """A measured trajectory with the uncertainty of each fitted value."""

    path: Path
    data: object  # DataFrame
    channels: list[str]
    sigma: dict[str, np.ndarray]  # per channel, per point: the divisor of the residual
    sigma_known: bool
    condition: dict = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        return self.data["time_s"].to_numpy(dtype=float)


def read_measured(path, channels: Mapping[str, ChannelSpec] | None = None, source: str = "") -> Measured:
    """Read a measured trajectory and attach each fitted channel's sigma (or 1/weight).

    Per point: the file's ``sigma_<channel>`` column; else the spec's sigma; else
    1/weight (relative only); else DEFAULT_SCALE (relative only).
    """
    path = Path(path)
    sig_cols = tuple(f"sigma_{c}" for c in TRAJECTORY_CHANNELS)
    df, cond = read_trajectory_csv(path, optional=sig_cols, what="measured trajectory")
    chans = dict(channels) if channels is not None else {c: ChannelSpec() for c in TRAJECTORY_CHANNELS}
    bad = [c for c in chans if c not in TRAJECTORY_CHANNELS]
    if bad:
        raise TuningError(f"{source or path}: field 'channels': unknown channel(s) {bad}; allowed {list(TRAJECTORY_CHANNELS)}")
    if not chans:
        raise TuningError(f"{source or path}: field 'channels': no channel to fit")
    sigma, known = {}, True
    for c, cs in chans.items():
        col = f"sigma_{c}"
        if col in df:
            s = df[col].to_numpy(dtype=float)
            if (s <= 0).any():
                r = int(np.flatnonzero(s <= 0)[0])
                raise TuningError(f"{path}: data row {r + 1}, column '{col}': {s[r]:g}; a sigma must be > 0")
        elif cs.sigma is not None:
            s = np.full(len(df), cs.sigma)
        else:
            known = False
            s = np.full(len(df), 1.0 / cs.weight if cs.weight is not None else DEFAULT_SCALE[c])
        sigma[c] = s
    return Measured(path=path, data=df, channels=list(chans), sigma=sigma, sigma_known=known, condition=cond)


def write_measured_trajectory(path, history, step_s: float = 0.01, sigma: Mapping[str, float] | None = None,
                              seed: int = 0, t_end_s: float | None = None, sigma_columns: bool = True,
                              condition: Mapping | None = None, comment: str = "") -> Path:
    """Write a (synthetic) measured trajectory: the history sampled at ``step_s`` plus Gaussian noise.

    sigma          {channel: standard deviation} of the added noise (channel units); also
                   written as sigma_<channel> columns when ``sigma_columns``
    """
    df = sample_trajectory(history, step_s, t_end_s, noise=sigma, seed=seed)
    if sigma_columns:
        for c, s in (sigma or {}).items():
            df[f"sigma_{c}"] = float(s)
    return write_trajectory_csv(path, df, condition, comment)


# ---------------------------------------------------------------------------
# Fit
# ---------------------------------------------------------------------------


@dataclass
class TuningResult:
    case: Case
    condition: Condition  # the test condition with the start values
    parameters: list[TunedParameter]
    measured: Measured
    x0: np.ndarray
    x: np.ndarray
    sigma_x: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    cost0: float
    cost: float
    chi2_reduced: float
    n_residuals: int
    n_simulations: int
    residuals0: np.ndarray
    residuals: np.ndarray
    grid0: dict
    grid: dict
    tuned_condition: Condition
    store_overrides: dict
    ejector_overrides: dict
    status: str
    history0: object = None
    history: object = None
    summary0: object = None  # ReleaseSummary before tuning (core/results.py)
    summary: object = None  # ReleaseSummary after tuning
    spec_file: Path | None = None
    provenance: dict = field(default_factory=dict)  # of the tuning (core/provenance.py), with the command line

    @property
    def values(self) -> dict[str, float]:
        return {p.name: float(v) for p, v in zip(self.parameters, self.x)}

    @property
    def uncertainties(self) -> dict[str, float]:
        return {p.name: float(s) for p, s in zip(self.parameters, self.sigma_x)}


class _Model:
    """Residuals of one parameter vector, memoised (least_squares asks for fun and jac at the same x)."""

    def __init__(self, case, cond, params, measured, sim, duration: dict, bar=None):
        self.case, self.cond, self.params, self.meas, self.sim = case, cond, params, measured, sim
        self.duration = duration
        self.cache: dict = {}
        self.n_sim = 0
        self.bar = bar  # a progress bar of simulations (studies/progress.py), or None

    def simulate(self, x):
        cond, so, eo = split_values(self.case, self.cond, self.params, x)
        res = self.sim.run(cond, record=True, store_overrides=so, ejector_overrides=eo, simulation=self.duration)
        self.n_sim += 1
        if self.bar is not None:
            self.bar.update(1)
        if res.summary.status != "ok":
            vals = ", ".join(f"{p.name} = {v:g}" for p, v in zip(self.params, x))
            raise SimulationError(f"the release failed at {vals}: {res.summary.reason}")
        return res

    def grid_of(self, res):
        return history_on_grid(res.history, self.meas.t, [TRAJECTORY_CHANNELS[c] for c in self.meas.channels])

    def residuals_of(self, grid):
        r = [channel_difference(c, grid[TRAJECTORY_CHANNELS[c]], self.meas.data[c].to_numpy(dtype=float)) / self.meas.sigma[c]
             for c in self.meas.channels]
        return np.concatenate(r)

    def __call__(self, x):
        key = np.asarray(x, dtype=float).tobytes()
        if key not in self.cache:
            self.cache[key] = self.residuals_of(self.grid_of(self.simulate(x)))
        return self.cache[key]

    def jacobian(self, x, central: bool = False):
        """Finite differences with each parameter's own absolute step, kept inside the bounds."""
        x = np.asarray(x, dtype=float)
        r0 = self(x)
        J = np.empty((len(r0), len(x)))
        for j, p in enumerate(self.params):
            h = p.step
            up, dn = x[j] + h <= p.upper, x[j] - h >= p.lower
            xp, xm = x.copy(), x.copy()
            if central and up and dn:
                xp[j] += h
                xm[j] -= h
                J[:, j] = (self(xp) - self(xm)) / (2 * h)
            elif up:
                xp[j] += h
                J[:, j] = (self(xp) - r0) / h
            else:
                xm[j] -= h
                J[:, j] = (r0 - self(xm)) / h
        return J


def fit_flight_test(case: Case, cond: Condition, measured: Measured, parameter_specs, sim=None,
                    store_fmu=None, ejector_fmu=None, fit: FitSpec | None = None, source: str = "tuning spec",
                    spec_file=None, progress: bool = False) -> TuningResult:
    """Fit the parameters to the measured trajectory (see the module docstring).

    cond       the flight test's release condition (start values of condition fields come from it)
    measured   read_measured(...)
    parameter_specs  ParameterSpec list (names, bounds, optional start and step)
    sim        a ReleaseSimulator of this case to reuse; the simulation is run to the
               last measured time with the early stop switched off
    progress   a bar of the simulations on stderr (their number is open: the search's
               evaluations, each Jacobian's, the final Jacobian's)
    """
    fit = fit or FitSpec()
    duration = simulated_duration(float(measured.t[-1]))
    own = sim is None
    if own:
        sim = ReleaseSimulator(case, store_fmu=store_fmu, ejector_fmu=ejector_fmu)
    bar = progress_bar(desc="tuning", unit="simulation", enabled=progress)
    try:
        prov = study_provenance(stamp(sim))
        params = resolve_parameters(parameter_specs, case, sim, cond, source)
        model = _Model(case, cond, params, measured, sim, duration, bar)
        logger.info(f"{case.name}: tuning {', '.join(p.name for p in params)} to {Path(measured.path).name} "
                    f"({', '.join(measured.channels)}), at most {fit.max_evaluations} evaluations of the search")
        x0 = np.array([p.start for p in params])
        lb = np.array([p.lower for p in params])
        ub = np.array([p.upper for p in params])
        res0 = model.simulate(x0)
        grid0 = model.grid_of(res0)
        r0 = model.residuals_of(grid0)
        model.cache[x0.tobytes()] = r0
        sol = least_squares(model, x0, jac=lambda x: model.jacobian(x), bounds=(lb, ub), method="trf",
                            x_scale=np.array([p.step for p in params]) * 10, max_nfev=fit.max_evaluations,
                            xtol=fit.xtol, ftol=fit.ftol, gtol=1e-10)
        x = sol.x
        J = model.jacobian(x, central=True)
        res = model.simulate(x)
        grid = model.grid_of(res)
        r = model.residuals_of(grid)
    finally:
        bar.close()
        if own:
            sim.close()
    m, n = len(r), len(x)
    chi2 = float(r @ r)
    dof = max(m - n, 1)
    JtJ = J.T @ J
    cov = np.linalg.pinv(JtJ)
    if not measured.sigma_known:
        cov = cov * (chi2 / dof)
    sig = np.sqrt(np.clip(np.diag(cov), 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sig, sig)
    tuned_cond, so, eo = split_values(case, cond, params, x)
    return TuningResult(
        case=case, condition=cond, parameters=params, measured=measured, x0=x0, x=x, sigma_x=sig, covariance=cov,
        correlation=corr, cost0=0.5 * float(r0 @ r0), cost=0.5 * chi2, chi2_reduced=chi2 / dof, n_residuals=m,
        n_simulations=model.n_sim, residuals0=r0, residuals=r, grid0=grid0, grid=grid, tuned_condition=tuned_cond,
        store_overrides=so, ejector_overrides=eo, status=sol.message, history0=res0.history, history=res.history,
        summary0=res0.summary, summary=res.summary, spec_file=Path(spec_file) if spec_file else None,
        provenance=prov)


def tune(case: Case, spec: TuningSpec, cond: Condition | None = None, sim=None, store_fmu=None,
         ejector_fmu=None, progress: bool = False) -> TuningResult:
    """Run a tuning spec: the measured file, its condition ([condition] over the case's nominal), the fit."""
    measured = read_measured(spec.measured_file, spec.channels, source=str(spec.file or "tuning spec"))
    if cond is None:
        try:
            cond = case.condition(origin=f"{spec.file} ([condition], or the measured file's condition line)",
                                  **{**measured.condition, **spec.condition})
        except CaseError as err:
            raise TuningError(str(err)) from None
    return fit_flight_test(case, cond, measured, spec.parameters, sim=sim, store_fmu=store_fmu,
                           ejector_fmu=ejector_fmu, fit=spec.fit, source=str(spec.file or "tuning spec"),
                           spec_file=spec.file, progress=progress)


def tuning_summary(result: TuningResult) -> dict:
    return {
        "case": result.case.name,
        "measured": str(result.measured.path),
        "spec": str(result.spec_file) if result.spec_file else None,
        "condition": result.condition.model_dump(),
        "parameters": [{"name": p.name, "kind": p.kind, "start": p.start, "bounds": [p.lower, p.upper], "step": p.step,
                        "value": float(v), "sigma": float(s), "unit": p.unit}
                       for p, v, s in zip(result.parameters, result.x, result.sigma_x)],
        "correlation": result.correlation.tolist(),
        "covariance": result.covariance.tolist(),
        "sigma_known": result.measured.sigma_known,
        "covariance_formula": "inv(J^T J)" if result.measured.sigma_known else "inv(J^T J) * sum(r^2)/(m-n)",
        "channels": result.measured.channels,
        "n_residuals": result.n_residuals,
        "cost_before": result.cost0,
        "cost_after": result.cost,
        "chi2_reduced": result.chi2_reduced,
        "rms_normalised_residual_before": float(np.sqrt(np.mean(result.residuals0 ** 2))),
        "rms_normalised_residual_after": float(np.sqrt(np.mean(result.residuals ** 2))),
        "n_simulations": result.n_simulations,
        "status": result.status,
        "store_overrides": result.store_overrides,
        "ejector_overrides": result.ejector_overrides,
        "provenance": result.provenance,
        "runs": {"before": result.summary0.to_dict() if result.summary0 else None,
                 "after": result.summary.to_dict() if result.summary else None},
    }


def write_tuning_results(out, result: TuningResult) -> tuple[Path, Path]:
    """The tuning's data files: tuned_params.toml (for ``run-tuned``) and tuning_summary.json."""
    out = Path(out)
    return write_tuned_params(out / "tuned_params.toml", result), write_json(out / "tuning_summary.json",
                                                                            tuning_summary(result))

"""The tuned parameter file of a flight-test tuning (studies/tuning.py): written by
``write_tuned_params``, read by ``load_params``, applied by ``apply_params`` (``run-tuned --params``).

TOML: [aero_deltas], [condition], [store_overrides], [ejector_overrides]; a [fit] table records the
fit and is ignored on load.  ``apply_params`` turns it into what ReleaseSimulator.run takes.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..case.loader import Case, CaseError, validate_condition
from ..case.schema import Condition
from ..core.errors import InputError
from ..core.files import atomic_write_text, read_text_file
from ..physics.aero_data import COEFFICIENTS


class TuningError(InputError):
    """Bad tuning input; the message names the file, the field and what is allowed."""


# Condition fields that a flight test can tune (case.py Condition); the flight
# condition itself (Mach, altitude, configuration) is the test's, not a fit parameter.
TUNABLE_CONDITION = ("ejection_efficiency", "piston_dX_m", "piston_dY_m", "inertia_scale_xx", "inertia_scale_yy",
                     "inertia_scale_zz", "load_factor", "alpha_deg", "aircraft_weight_delta_kg")


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float, np.floating)):
        v = float(v)
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return json.dumps(str(v))


def rack_mass(store: dict, ejector: dict) -> dict:
    """{"m_store": m} when a tuned store mass ``m`` has no rack weight of its own: a tuned mass is
    the store's one mass, which the ejector's rack carries too (cosim/parameters.py refuses two)."""
    return {"m_store": store["m"]} if "m" in store and "m_store" not in ejector else {}


def write_tuned_params(path, result) -> Path:  # result: a tuning.TuningResult (duck-typed: no import cycle)
    """The tuned values as a parameter file for ``run-tuned --params`` (format: module docstring)."""
    tables = {"aero_deltas": {}, "condition": {}, "store_overrides": {}, "ejector_overrides": {}}
    for p, v in zip(result.parameters, result.x):
        tab = {"aero": "aero_deltas", "condition": "condition", "store": "store_overrides", "ejector": "ejector_overrides"}[p.kind]
        tables[tab][p.key] = float(v)
    tables["ejector_overrides"].update(rack_mass(tables["store_overrides"], tables["ejector_overrides"]))
    lines = [
        "# Tuned parameters from a flight-test fit (orchestrator/studies/tuning.py).",
        f"# case: {result.case.folder}",
        f"# measured: {result.measured.path}",
        f"# spec: {result.spec_file}" if result.spec_file else "# spec: (given in code)",
        "# Use: python -m orchestrator run-tuned CASE --params THIS_FILE [condition options]",
        "# [aero_deltas] add to any --delta; [condition] sets those fields; the overrides set FMU parameters.",
        "",
    ]
    for tab, vals in tables.items():
        lines.append(f"[{tab}]")
        lines += [f"{json.dumps(k) if not k.isidentifier() else k} = {_toml_value(v)}" for k, v in vals.items()]
        lines.append("")
    lines.append("# The fit that produced these values (information only: ignored by load_params).")
    lines.append("[fit]")
    lines.append(f"chi2_reduced = {_toml_value(result.chi2_reduced)}")
    lines.append(f"sigma_known = {_toml_value(result.measured.sigma_known)}")
    lines.append(f"n_residuals = {result.n_residuals}")
    lines.append(f"status = {_toml_value(result.status)}")
    lines.append("")
    lines.append("[fit.parameters]")
    for p, v, s in zip(result.parameters, result.x, result.sigma_x):
        lines.append(f"{json.dumps(p.name)} = " + _toml_value({"value": float(v), "sigma": float(s), "start": p.start,
                                                                  "bounds": [p.lower, p.upper]}))
    text = "\n".join(lines) + "\n"
    tomllib.loads(text)  # what we write must read back
    atomic_write_text(path, text)
    return Path(path)


@dataclass
class TunedParams:
    path: Path
    aero_deltas: dict
    condition: dict
    store_overrides: dict
    ejector_overrides: dict


def load_params(path) -> TunedParams:
    """Read a tuned parameter file; errors name the file, the table and the key."""
    path = Path(path)
    if not path.is_file():
        raise TuningError(f"{path}: parameter file not found")
    try:
        raw = tomllib.loads(read_text_file(path, "parameter file"))
    except InputError as err:  # not text (a binary file, not UTF-8), unreadable
        raise TuningError(str(err)) from None
    except tomllib.TOMLDecodeError as err:
        raise TuningError(f"{path}: not valid TOML: {err}") from None
    allowed = ("aero_deltas", "condition", "store_overrides", "ejector_overrides", "fit")
    bad = [k for k in raw if k not in allowed]
    if bad:
        raise TuningError(f"{path}: unknown table(s) {bad}; allowed {list(allowed)}")
    out = {}
    for tab in allowed[:-1]:
        vals = raw.get(tab, {})
        if not isinstance(vals, dict):
            raise TuningError(f"{path}: '{tab}' must be a table")
        for k, v in vals.items():
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise TuningError(f"{path}: field '{tab}.{k}': {v!r} is not a finite number")
        if tab == "aero_deltas":
            badk = [k for k in vals if k not in COEFFICIENTS]
            if badk:
                raise TuningError(f"{path}: field 'aero_deltas': unknown coefficient(s) {badk}; allowed {list(COEFFICIENTS)}")
        if tab == "condition":
            badk = [k for k in vals if k not in TUNABLE_CONDITION]
            if badk:
                raise TuningError(f"{path}: field 'condition': {badk} cannot be set by a parameter file; allowed "
                                  f"{list(TUNABLE_CONDITION)}")
        out[tab] = {k: float(v) for k, v in vals.items()}
    return TunedParams(path=path, **out)


def apply_params(case: Case, cond: Condition, params: TunedParams) -> tuple[Condition, dict, dict]:
    """(condition, store_overrides, ejector_overrides) of ``cond`` with a tuned parameter file applied.

    Tuned aero deltas add to the condition's own (a tolerance study on top of a
    tuned model); tuned condition fields replace the nominal ones, and it is an
    error for ``cond`` to set a different value for the same field (the
    command line and the file would disagree).
    """
    nominal = case.condition()
    data = cond.model_dump()
    for k, v in params.condition.items():
        if getattr(cond, k) != getattr(nominal, k) and getattr(cond, k) != v:
            raise TuningError(f"{params.path}: field 'condition.{k}' = {v:g}, but the condition sets {k} = "
                              f"{getattr(cond, k)}: give it in one place only")
        data[k] = v
    deltas = dict(cond.aero_deltas)
    for k, v in params.aero_deltas.items():
        deltas[k] = deltas.get(k, 0.0) + v
    data["aero_deltas"] = deltas
    try:
        ej = {**params.ejector_overrides, **rack_mass(params.store_overrides, params.ejector_overrides)}
        return validate_condition(case, data, "condition with tuned parameters"), dict(params.store_overrides), ej
    except CaseError as err:
        raise TuningError(f"{params.path}: {err}") from None

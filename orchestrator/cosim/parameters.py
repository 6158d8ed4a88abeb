"""The FMU parameters of a release, checked as a set before an FMU gets any of them.

The values come from the case (case/schema.py checked them there), from the condition (the
inertia scales of a tolerance), or are set last, whatever the case says: an SSP parameter set
(``run --ssv``), a tuned parameter file (``run-tuned``), a tuning's trial values.  Whatever
their source, the set the FMUs get obeys the same rules:

- every value is a finite number, inside the FMU's own min/max (modelDescription.xml);
- a quantity case.toml also gives is in the range case.toml allows for it (the store mass
  ``m``/``m_store`` as ``store.mass_kg``, a substep ``fmu_max_substep`` as
  ``simulation.store_max_substep_s`` / ``ejector_max_substep_s``, ``N_load`` as a load
  factor...): the bounds are read from the schema's models, not restated;
- the inertia tensor is positive definite, the forward piston point is forward of the aft one;
- the elastic wing is physical (stiffness > 0, damping >= 0), a piston force is >= 0, a
  switch is 0 or 1, and the ejector substep is short enough for its tau_travel (as the case's).

An error names where the offending value came from (the .ssv file, the tuned parameter file,
or the case file for what the case gave), the parameter as ``role.name`` and what is allowed.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from ..case.loader import CaseError
from ..case.schema import Condition, Ejector, Simulation, Store
from ..core.bounds import field_bounds

# The project's ejector records a piston's travel through a first-order lag of time constant
# tau_travel (modelica/EjectorElasticWing.mo).  RK4 substeps much longer than it lose impulse
# without a word: measured on the SPICE ejector at 90 % efficiency, 2e-4 s loses 1e-5 of the
# impulse, 5e-4 s 0.08 %, 1e-3 s 1.4 %.
MAX_SUBSTEP_PER_TAU = 2.0


class ParameterError(CaseError):
    """An FMU parameter set that breaks a rule; the message names the source of the value,
    the parameter and what is allowed.  (A CaseError: raised before any FMU is touched.)"""


@dataclass(frozen=True)
class Allowed:
    """What a parameter may be: a range (open or closed ends) or a few values; ``what`` it is."""

    what: str
    lo: float | None = None
    lo_open: bool = False
    hi: float | None = None
    hi_open: bool = False
    values: tuple = ()

    def admits(self, v: float) -> bool:
        if self.values:
            return v in self.values
        if self.lo is not None and (v <= self.lo if self.lo_open else v < self.lo):
            return False
        return self.hi is None or (v < self.hi if self.hi_open else v <= self.hi)

    def text(self) -> str:
        if self.values:
            return " or ".join(f"{x:g}" for x in self.values)
        ends = ([f"{'>' if self.lo_open else '>='} {self.lo:g}"] if self.lo is not None else []) + \
               ([f"{'<' if self.hi_open else '<='} {self.hi:g}"] if self.hi is not None else [])
        return " and ".join(ends) or "any finite number"


def _schema(model, name: str, section: str, what: str) -> Allowed:
    """The range case.toml allows for ``section.name`` (the pydantic field's bounds)."""
    lo, lo_open, hi, hi_open = field_bounds(model, name)
    return Allowed(f"{what}, as case.toml's '{section}.{name}'", lo=lo, lo_open=lo_open, hi=hi, hi_open=hi_open)


def _positive(what: str) -> Allowed:
    return Allowed(what, lo=0.0, lo_open=True)


SWITCH = (0.0, 1.0)
_MASS = _schema(Store, "mass_kg", "store", "the store mass, kg")
_LOAD = _schema(Condition, "load_factor", "nominal", "the load factor")
RULES: dict[str, dict[str, Allowed]] = {
    "store": {
        "m": _MASS,
        "Ixx": _positive("a moment of inertia, kg m2"),
        "Iyy": _positive("a moment of inertia, kg m2"),
        "Izz": _positive("a moment of inertia, kg m2"),
        "N_load": _LOAD,
        "zp": _schema(Store, "piston_z_m", "store", "the piston points' body z, m"),
        "dX_piston": _schema(Condition, "piston_dX_m", "nominal", "the piston offset along X_A, m"),
        "dY_piston": _schema(Condition, "piston_dY_m", "nominal", "the piston offset along Y_A, m"),
        "g0": _positive("standard gravity, m/s2"),
        "fmu_max_substep": _schema(Simulation, "store_max_substep_s", "simulation", "the RK4 substep, s"),
    },
    "ejector": {
        "m_store": _MASS,
        "N_load": _LOAD,
        "stroke": _schema(Ejector, "stroke_m", "ejector", "the piston stroke, m"),
        "stroke_end_band": _schema(Ejector, "stroke_end_band_m", "ejector", "the stroke-end band, m"),
        "m_wing": _schema(Ejector, "wing_modal_mass_kg", "ejector", "the wing's modal mass, kg"),
        "k_wing": _positive("the wing's modal stiffness, N/m"),
        "c_wing": Allowed("the wing's modal damping, N s/m", lo=0.0),
        "rigid_wing": Allowed("a switch (1: rigid rack)", values=SWITCH),
        "curve_vs_time": Allowed("a switch (1: force vs time)", values=SWITCH),
        "force_scale": _positive("the scale on both piston curves"),
        "tau_travel": _positive("the travel time constant, s"),
        "g0": _positive("standard gravity, m/s2"),
        "fmu_max_substep": _schema(Simulation, "ejector_max_substep_s", "simulation", "the RK4 substep, s"),
    },
}
_FORCE = Allowed("a piston force, N (a piston pushes)", lo=0.0)


def rule(role: str, name: str) -> Allowed | None:
    """The rule for one parameter of a role's FMU (None: finite is all that is asked)."""
    if role == "ejector" and name.startswith(("F_fwd_curve[", "F_aft_curve[")):
        return _FORCE
    return RULES.get(role, {}).get(name)


def _declared_range(var) -> Allowed | None:
    """The FMU's own min/max of a variable (modelDescription.xml), if it declares any."""
    try:
        lo = float(var.min) if getattr(var, "min", None) is not None else None
        hi = float(var.max) if getattr(var, "max", None) is not None else None
    except (TypeError, ValueError):
        return None
    return None if lo is None and hi is None else Allowed("the FMU's min/max", lo=lo, hi=hi)


def check_parameters(role: str, params: dict, fmu, sources: dict | None = None, default: str = "") -> None:
    """Refuse a parameter set ``params`` ({variable: value}) for the ``role`` FMU ``fmu`` (a
    cosim/fmu.FMUInstance: its declared min/max and start values) that breaks a rule of the
    module docstring.  ``sources``: {variable: where its value came from}; others: ``default``."""
    sources = sources or {}
    known = _verified(fmu)
    whole = (tuple(params), tuple(params.values()))
    if whole in known["sets"]:  # this very set passed before (most of a campaign's releases)
        return
    new = [(name, v) for name, v in params.items() if (name, v) not in known["values"]]

    def where(*names) -> str:
        given = sorted({sources[n] for n in names if n in sources})
        return ", ".join(given) if given else default

    for name, v in new:
        allowed = [a for a in (rule(role, name), _declared_range(known["variables"].get(name))) if a is not None]
        if not math.isfinite(v):
            rng = "".join(f"; allowed {a.text()} ({a.what})" for a in allowed)
            raise ParameterError(f"{where(name)}: parameter '{role}.{name}': {v!r}: must be a finite number{rng}")
        for a in allowed:
            if not a.admits(v):
                raise ParameterError(f"{where(name)}: parameter '{role}.{name}': {v:g}: allowed {a.text()} ({a.what})")
    if role == "store":
        _check_store(params, where, known["joint"])
    else:
        _check_ejector_substep(params, fmu, where, known["joint"])
    if len(known["values"]) > 100_000 or len(known["sets"]) > 10_000:  # a long study: start again
        for kept in ("values", "sets", "joint"):
            known[kept].clear()
    known["values"].update(new)
    known["sets"].add(whole)


# Per FMU instance: its variables by name, the whole parameter sets that passed every rule, their
# (name, value) pairs (a new set is checked for its new values only) and the value tuples that
# passed a rule joining several (the inertia tensor, the piston points, the substep against
# tau_travel: checked again for any new combination, even of values each seen before).
# 134 us per FMU and release before, ~10 after.
_VERIFIED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _verified(fmu) -> dict:
    got = _VERIFIED.get(fmu)
    if got is None:
        got = _VERIFIED[fmu] = {"variables": {v.name: v for v in fmu.md.modelVariables}, "values": set(),
                                "sets": set(), "joint": set()}
    return got


def check_same_store_mass(store: dict, ejector: dict, sources: dict | None, overrides: dict, default: str) -> None:
    """The store FMU's mass ``m`` and the ejector's ``m_store`` (the weight its rack carries in
    carriage, N m g0) are one mass: an SSV or a tuned file that changes one of them alone would
    release a store of one mass from a rack preloaded by another."""
    m, m_rack = store.get("m"), ejector.get("m_store")
    if m is None or m_rack is None or math.isclose(m, m_rack, rel_tol=1e-12, abs_tol=0.0):
        return
    named = [(sources or {}).get(role, {}).get(name) or (f"{role} override" if name in (overrides.get(role) or {})
                                                         else None) for role, name in (("store", "m"),
                                                                                       ("ejector", "m_store"))]
    where = ", ".join(sorted({n for n in named if n})) or default
    raise ParameterError(f"{where}: parameters 'store.m' = {m:g} kg and 'ejector.m_store' = {m_rack:g} kg: allowed "
                         f"the same mass in both (the store released and the weight its rack carries); set both")


def _check_store(params: dict, where, joint: set) -> None:
    """The rules that join several store values, for a combination not in ``joint`` (which gets it)."""
    names = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
    inertia = ("inertia", *(params.get(n, 0.0) for n in names))
    if all(n in params for n in names[:3]) and inertia not in joint:
        Ixx, Iyy, Izz, Ixy, Ixz, Iyz = inertia[1:]
        J = np.array([[Ixx, -Ixy, -Ixz], [-Ixy, Iyy, -Iyz], [-Ixz, -Iyz, Izz]])
        ev = np.linalg.eigvalsh(J)
        if ev.min() <= 0:
            given = ", ".join(f"{n} = {params[n]:g}" for n in names if n in params)
            raise ParameterError(f"{where(*names)}: parameters 'store.Ixx' ... 'store.Iyz' ({given} kg m2): the "
                                 f"inertia tensor must be positive definite, its eigenvalues are "
                                 f"{ev.round(3).tolist()}; allowed: every eigenvalue > 0 (e.g. Ixy^2 < Ixx Iyy)")
        joint.add(inertia)
    if "xp_fwd" in params and "xp_aft" in params and params["xp_fwd"] <= params["xp_aft"]:
        raise ParameterError(f"{where('xp_fwd', 'xp_aft')}: parameters 'store.xp_fwd' = {params['xp_fwd']:g} m, "
                             f"'store.xp_aft' = {params['xp_aft']:g} m: allowed xp_fwd > xp_aft (the forward "
                             f"piston point forward of the aft one, as case.toml's 'store.piston_fwd_x_m')")


def _check_ejector_substep(params: dict, fmu, where, joint: set) -> None:
    tau = params.get("tau_travel", fmu.start.get("tau_travel"))
    sub = params.get("fmu_max_substep")
    if ("substep", sub, tau) in joint:
        return
    if tau and sub is not None and sub > MAX_SUBSTEP_PER_TAU * tau:
        raise ParameterError(f"{where('fmu_max_substep', 'tau_travel')}: parameter 'ejector.fmu_max_substep': "
                             f"{sub:g} s: allowed up to {MAX_SUBSTEP_PER_TAU:g} x tau_travel = "
                             f"{MAX_SUBSTEP_PER_TAU * tau:g} s (the ejector would lose impulse without a word)")
    joint.add(("substep", sub, tau))


def tuning_range(role: str, name: str, lo: float, hi: float) -> tuple[float, bool, float, bool, str]:
    """(lo, lo included, hi, hi included, text) of a parameter a tuning may vary (studies/tuning.py):
    the FMU's min/max ``lo``, ``hi`` (+-inf: none), narrowed by the parameter's rule."""
    lo_in = hi_in = True
    txt = f"[{lo:g}, {hi:g}] (the FMU's min/max)" if math.isfinite(lo) or math.isfinite(hi) else "any finite number"
    r = rule(role, name)
    if r is None or r.values:
        return lo, lo_in, hi, hi_in, txt
    if r.lo is not None and r.lo >= lo:
        lo, lo_in = r.lo, not r.lo_open
    if r.hi is not None and r.hi <= hi:
        hi, hi_in = r.hi, not r.hi_open
    return lo, lo_in, hi, hi_in, f"{r.text()}: {r.what}" + ("" if txt == "any finite number" else f"; {txt}")

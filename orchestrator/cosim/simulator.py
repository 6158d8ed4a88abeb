"""Releases of one case: the FMUs instantiated once, set-ups built, the master run, a result out.

``ReleaseSimulator`` owns the two FMU instances (extracted and instantiated once, reset
between releases) and the caches that depend only on their keys (clearance models per
configuration and store variant, calibrated wings per ejection efficiency and load
factor).  ``run`` is: ``prepare`` (case + condition -> cosim/setup.ReleaseSetup),
``cosim.master.run_master`` with the observers, ``cosim.summary.summarize``.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..case.loader import Case, CaseError, check_condition_in_data
from ..case.schema import Condition
from ..core import cache
from ..core.provenance import provenance as build_provenance
from ..core.results import ReleaseSummary
from ..core.units import INCH
from ..geometry.clearance import ClearanceModel
from ..physics import ejection
from ..physics.aero_data import AeroData
from ..physics.ejection import curve_parameters
from .fmu import FMUInstance
from .master import ejector_output_names, run_master
from .observers import HISTORY_COLUMNS, BlowUpGuard, ClearanceObserver, HistoryRecorder
from .parameters import MAX_SUBSTEP_PER_TAU, check_parameters, check_same_store_mass
from .setup import (ReleaseSetup, StepPlan, StopRules, aero_model, apply_overrides, criterion_part_indices,
                    efficiency_notes, flight_condition, fmu_parameters, requested_efficiency)
from .summary import release_inputs, summarize

WING_FIELDS = ("rigid_wing", "m_wing", "k_wing", "c_wing", "impulse_rigid")  # what a calibration keeps

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class HistoryTable:
    """A time history as recorded: column names and an (n samples, n columns) float array
    (HISTORY_COLUMNS, then d_<part> and d_min, m).  Kept as an array so that writing a run
    folder needs no pandas (half the start-up of a command); ``frame()`` gives the DataFrame."""

    columns: tuple
    values: np.ndarray

    def frame(self):
        import pandas as pd

        return pd.DataFrame(self.values, columns=list(self.columns))


@dataclass
class ReleaseResult:
    condition: Condition
    summary: ReleaseSummary
    table: HistoryTable | None = None  # the time history, when recorded
    part_names: list = field(default_factory=list)
    # what the FMUs logged during the release, oldest first: "<role> <status> <message>" (run folder fmu.log)
    fmu_log: list = field(default_factory=list)
    _frame: object = field(default=None, repr=False, compare=False)

    @property
    def history(self):
        """The time history as a pandas DataFrame (HISTORY_COLUMNS + d_<part> (m) + d_min (m)), or None."""
        if self.table is None:
            return None
        if self._frame is None:
            self._frame = self.table.frame()
        return self._frame


class ReleaseSimulator:
    """Runs releases of one case (see the module docstring).  One simulator per thread."""

    def __init__(self, case: Case, store_fmu: str | Path | None = None, ejector_fmu: str | Path | None = None):
        self.case = case
        self.store_path = Path(store_fmu) if store_fmu else case.fmu_store
        self.ejector_path = Path(ejector_fmu) if ejector_fmu else case.fmu_ejector
        self.store = FMUInstance(self.store_path, "store", "store")
        try:
            self.ejector = FMUInstance(self.ejector_path, "ejector", "ejector")
        except BaseException:
            self.store.close()
            raise
        self._clearance_cache: dict = {}
        self._swing_cache: dict = {}  # the store's swing radius, m, per geometry key (_swing_radius)
        self._wing_cache: dict = {}
        self._rigid_impulse: dict = {}
        c = case.ejector_curve
        self.curve_params = curve_parameters(c.x, c.F_fwd, c.F_aft, c.abscissa)
        try:
            check_substeps(case, self.ejector)
        except BaseException:
            self.close()
            raise
        # the FMU files as loaded (core/provenance.py; hashed once per file and process); the case
        # fingerprint is the owner's to set (set_case_fingerprint: studies/tasks.py computes it)
        self.provenance = build_provenance({"store": self.store_path, "ejector": self.ejector_path})

    def set_case_fingerprint(self, fingerprint: str | None) -> None:
        """The case fingerprint (studies/tasks.case_fingerprint) every release summary's provenance carries."""
        self.provenance["case_fingerprint"] = fingerprint

    def close(self):
        self.store.close()
        if getattr(self, "ejector", None) is not None:
            self.ejector.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- what depends only on its key ------------------------------------------
    def geometry(self, cond: Condition):
        """(store pieces in b, aircraft parts in A) of the condition's configuration and store variant."""
        return self.case.geometry(cond)

    def clearance_model(self, cond: Condition) -> ClearanceModel:
        key = (cond.configuration, cond.span, cond.canards, cond.wing)
        if key not in self._clearance_cache:
            self._clearance_cache[key] = ClearanceModel(*self.geometry(cond))
        return self._clearance_cache[key]

    def _swing_radius(self, cond: Condition) -> float:
        """The largest distance from the store's CG to a point of the store (its pieces in b, whose
        origin is the CG), m: how far a rotation alone can bring the store back toward a part."""
        key = (cond.configuration, cond.span, cond.canards, cond.wing)
        if key not in self._swing_cache:
            pieces = self.geometry(cond)[0]
            self._swing_cache[key] = max(float(np.linalg.norm(p.vertices, axis=1).max()) for p in pieces)
        return self._swing_cache[key]

    def wing_parameters(self, efficiency: float, N: float) -> dict:
        """The ejector's wing parameters for an ejection efficiency at a load factor (physics/ejection.py)."""
        ej = self.case.spec.ejector
        key = (round(efficiency, 9), round(N, 9))
        if key not in self._wing_cache:
            base = {**self.curve_params, "stroke": ej.stroke_m, "stroke_end_band": ej.stroke_end_band_m,
                    "fmu_max_substep": self.case.spec.simulation.ejector_max_substep_s}
            try:
                w = self._calibrated_wing(efficiency, N, base)
            except ValueError as err:  # an efficiency this wing mode cannot reach: bad input, named
                raise CaseError(f"{self.case.file}: ejection efficiency {efficiency} at N = {N} g "
                                f"(fields 'ejector.wing_modal_mass_kg' = {ej.wing_modal_mass_kg}, "
                                f"condition 'ejection_efficiency'): {err}") from None
            self._wing_cache[key] = {k: w[k] for k in ("rigid_wing", "m_wing", "k_wing", "c_wing")}
            self._rigid_impulse[round(N, 9)] = w["impulse_rigid"]
        return self._wing_cache[key]

    def _calibrated_wing(self, efficiency: float, N: float, base: dict) -> dict:
        """``wing_for_efficiency`` through the disk cache (core/cache.py): its answer is a function
        of the ejector FMU's bytes, its inputs and physics/ejection.py alone."""
        ej = self.case.spec.ejector
        args = {"efficiency": efficiency, "N": N, "store_mass_kg": self.case.spec.store.mass_kg,
                "m_wing": ej.wing_modal_mass_kg, "damping_ratio": ej.wing_damping_ratio, "curves": base}
        key = cache.key("wing", args, files=[self.ejector_path], code=[ejection.__file__])
        hit = cache.load_json("wing", key)
        if isinstance(hit, dict) and all(isinstance(hit.get(k), (int, float)) for k in WING_FIELDS):
            return hit
        w = ejection.wing_for_efficiency(self.ejector, efficiency, self.case.spec.store.mass_kg, N_load=N,
                                         m_wing=ej.wing_modal_mass_kg, damping_ratio=ej.wing_damping_ratio,
                                         curves=base)
        cache.store_json("wing", key, {k: w[k] for k in WING_FIELDS})
        return w

    def rigid_wing_impulse(self, N: float) -> float | None:
        """The rigid-wing impulse (N s) on the translating test-stand store at load factor N, when calibrated."""
        return self._rigid_impulse.get(round(N, 9))

    def warm(self, conditions) -> None:
        """Build the clearance models and calibrated wings these conditions will use (a campaign
        worker does this while its parent prepares the tasks).  Caches are functions of their
        keys: results do not depend on it.  Conditions that cannot be prepared are skipped
        (their releases report why)."""
        for cond in conditions:
            try:
                self.clearance_model(cond)
                self.fmu_parameters(cond, math.radians(self.case.alpha_A_deg(cond)))
            except Exception:
                continue

    def fmu_parameters(self, cond: Condition, alpha_A_rad: float) -> tuple[dict, dict, float | None]:
        """(store parameters, ejector parameters, ejection efficiency used) of a condition."""
        return fmu_parameters(self.case, cond, alpha_A_rad, self.store.vr, self.ejector.vr, self.curve_params,
                              self.wing_parameters, ejector_name=self.ejector_path.name)

    # -- one release -------------------------------------------------------------
    def prepare(self, cond: Condition, *, steps_scale: float = 1.0, aero_on: bool = True, ejector_on: bool = True,
                aero_data: AeroData | None = None, store_overrides: dict | None = None,
                ejector_overrides: dict | None = None, simulation: dict | None = None,
                sources: dict | None = None) -> ReleaseSetup:
        """A case and a condition resolved into a release set-up (cosim/setup.py).

        simulation  changes to the case's [simulation] for this release only (e.g. t_end_s)
        the rest as in :meth:`run`
        """
        case = self.case if not simulation else self.case.with_simulation(**simulation)
        sp = case.spec
        sim = sp.simulation
        check_condition_in_data(case, cond)
        alpha_deg, atm, V = flight_condition(case, cond)
        alpha_A = math.radians(alpha_deg)
        aero = aero_model(case, cond, alpha_A, aero_data)
        store_par, ej_par, eff = self.fmu_parameters(cond, alpha_A)
        store_par = apply_overrides(store_par, store_overrides, self.store.vr, self.store.causality,
                                    self.store.path.name)
        ej_par = apply_overrides(ej_par, ejector_overrides, self.ejector.vr, self.ejector.causality,
                                 self.ejector.path.name)
        for role, par, inst, over in (("store", store_par, self.store, store_overrides),
                                      ("ejector", ej_par, self.ejector, ejector_overrides)):
            # the set as the FMU gets it (cosim/parameters.py); an override not named in sources
            # is blamed on the override, what the case gave on the case file
            named = {k: f"{inst.path.name} override" for k in over or {}}
            check_parameters(role, par, inst, {**named, **(sources or {}).get(role, {})}, str(case.file))
        check_same_store_mass(store_par, ej_par, sources, {"store": store_overrides, "ejector": ejector_overrides},
                              str(case.file))
        clear = self.clearance_model(cond)
        check_clear_distance(case, cond, self._swing_radius(cond))
        if aero_data is None:  # the files' paths as the tables carry them (str of case.aero_files)
            tables = case.aero_data(cond)
            aero_tables = [tables.carriage_source, tables.freestream_source]
        return ReleaseSetup(
            case_name=case.name, condition=cond, alpha_A_deg=alpha_deg, alpha_A_rad=alpha_A, atmosphere=atm,
            true_airspeed_mps=V, aero=aero if aero_on else None,
            aero_tables="custom" if aero_data is not None else aero_tables,
            aero_blend=cond.blend or sp.aero.blend, store_parameters=store_par, ejector_parameters=ej_par,
            ejection_efficiency=eff, rigid_impulse_Ns=self.rigid_wing_impulse(cond.load_factor) if eff else None,
            steps=StepPlan(sim.step_stroke_s * steps_scale, sim.step_free_s * steps_scale, sim.t_end_s),
            stop=StopRules(sim.clear_distance_m, sim.exact_clearance_within_m), clearance=clear,
            criterion_parts=criterion_part_indices(clear.part_names, sp.criteria.monitored_only),
            nominal_criterion_in=sp.criteria.nominal_in, collision_in=sp.criteria.collision_in,
            simulation=sim.model_dump(), ejector_on=ejector_on, store_overrides=dict(store_overrides or {}),
            ejector_overrides=dict(ejector_overrides or {}), ejection_efficiency_requested=requested_efficiency(case, cond),
            notes=efficiency_notes(case, cond, self.ejector.vr, self.ejector_path.name))

    def run(self, cond: Condition, record: bool = True, steps_scale: float = 1.0, aero_on: bool = True,
            ejector_on: bool = True, aero_data: AeroData | None = None, store_overrides: dict | None = None,
            ejector_overrides: dict | None = None, simulation: dict | None = None,
            sources: dict | None = None) -> ReleaseResult:
        """Simulate one release.

        record       keep the time history (a DataFrame in the result)
        steps_scale  multiplies both communication steps (convergence studies)
        aero_on, ejector_on  switch the aerodynamic loads / piston forces off
                     (verification against known answers)
        aero_data    an AeroData to use instead of the case's tables (e.g. built
                     from CTS-measured coefficients)
        store_overrides, ejector_overrides  {FMU variable: value} applied last,
                     for parameters the case does not expose (flight-test tuning)
        simulation   changes to the case's [simulation] for this release (t_end_s, clear_distance_m...)
        sources      {"store"|"ejector": {variable: where its override came from}} (a file), named
                     when the final parameter set is refused (cosim/parameters.py)
        """
        wall0 = time.perf_counter()
        setup = self.prepare(cond, steps_scale=steps_scale, aero_on=aero_on, ejector_on=ejector_on,
                             aero_data=aero_data, store_overrides=store_overrides,
                             ejector_overrides=ejector_overrides, simulation=simulation, sources=sources)
        return self.run_setup(setup, record=record, wall0=wall0)

    def run_setup(self, setup: ReleaseSetup, record: bool = True, wall0: float | None = None) -> ReleaseResult:
        """Run a prepared release."""
        wall0 = time.perf_counter() if wall0 is None else wall0
        clearance = ClearanceObserver(setup.clearance, setup.stop.exact_clearance_within_m,
                                      setup.stop.clear_distance_m)
        observers = [clearance]
        recorder = None
        if record:
            recorder = HistoryRecorder("w" in ejector_output_names(self.ejector))
            observers.append(recorder)
        observers.append(BlowUpGuard())
        outcome = run_master(self.store, self.ejector, setup, observers)
        summary = summarize(setup, outcome, clearance, release_inputs(setup, self.store_path, self.ejector_path))
        summary.wall_time_s = time.perf_counter() - wall0
        summary.provenance = {**self.provenance, "fmus": {r: dict(v) for r, v in self.provenance["fmus"].items()}}
        hist = _history(recorder, clearance, setup) if recorder is not None else None
        if logger.isEnabledFor(logging.DEBUG):
            logger.debug(f"release {setup.condition.configuration}/{setup.condition.span} M {setup.condition.mach:g} "
                         f"{setup.condition.altitude_ft:g} ft: {summary.status}, {summary.verdict}, "
                         f"{summary.n_steps} steps in {summary.wall_time_s:.3f} s")
        return ReleaseResult(condition=setup.condition, summary=summary, table=hist,
                             part_names=list(clearance.part_names), fmu_log=self.take_fmu_log())

    def take_fmu_log(self) -> list[str]:
        """What both FMUs logged since the last call (or since they were loaded), in the order they
        logged it: "<role> <status> <message>" (the lines of a multi-line message after its first indented)."""
        lines, dropped = [], {}
        for role, inst in (("store", self.store), ("ejector", self.ejector)):
            got, n = inst.take_log()
            # one entry per line of the file: a message's own line breaks continue indented
            lines += [(seq, f"{role} {status} " + text.rstrip("\n").replace("\n", "\n    ")) for seq, status, text in got]
            if n:
                dropped[role] = n
        out = [text for _, text in sorted(lines)]
        out += [f"{role} ... {n} more line(s) not kept" for role, n in dropped.items()]
        return out


def check_substeps(case: Case, ejector: FMUInstance) -> None:
    """Refuse an ejector substep that would silently lose accuracy (cosim/parameters.py MAX_SUBSTEP_PER_TAU)."""
    tau = ejector.start.get("tau_travel")
    sub = case.spec.simulation.ejector_max_substep_s
    if tau and sub > MAX_SUBSTEP_PER_TAU * tau:
        raise CaseError(f"{case.file}: field 'simulation.ejector_max_substep_s' = {sub:g} s is longer than "
                        f"{MAX_SUBSTEP_PER_TAU:g} x the piston travel time constant tau_travel = {tau:g} s of "
                        f"{ejector.path.name}: the ejector would lose impulse without a word (1.4 % at 1e-3 s); "
                        f"allowed up to {MAX_SUBSTEP_PER_TAU * tau:g} s")


def check_clear_distance(case: Case, cond: Condition, swing_radius_m: float) -> None:
    """Refuse a ``simulation.clear_distance_m`` at which the stop rule's premise fails.

    The release stops, its minimum taken as bracketed, once the store is clear of every part by
    the clear distance: the premise is that it cannot come back within the criterion.  A rotation
    about the CG alone brings a point of the store closer by up to its swing radius, so the clear
    distance must exceed that radius plus the nominal criterion; below it a store still beside
    its pylon is declared clear (0.1 m: a PASS at 4.6 in at t = 0, where the release reaches
    2.4 in, a FAIL, at 0.17 s)."""
    clear = case.spec.simulation.clear_distance_m
    need = swing_radius_m + case.spec.criteria.nominal_in * INCH
    if clear < need:
        raise CaseError(f"{case.file}: field 'simulation.clear_distance_m' = {clear:g} m is less than the store's "
                        f"swing radius {swing_radius_m:.3f} m (the farthest point of span {cond.span} from its CG) "
                        f"plus the nominal criterion {case.spec.criteria.nominal_in:g} in: a rotation alone could "
                        f"bring the store back within the criterion after the stop; allowed >= {need:.3f} m")


def _history(recorder: HistoryRecorder, clearance: ClearanceObserver, setup: ReleaseSetup) -> HistoryTable:
    D = clearance.sweep.distances_per_sample(setup.stop.exact_clearance_within_m)
    rows = np.array(recorder.rows, dtype=float).reshape(len(recorder.rows), len(HISTORY_COLUMNS))
    n = len(rows)
    D = D[:n]
    d_min = D[:, list(setup.criterion_parts)].min(axis=1) if n else np.empty(0)
    values = np.column_stack([rows, D, d_min]) if n else np.empty((0, len(HISTORY_COLUMNS) + D.shape[1] + 1))
    columns = (*HISTORY_COLUMNS, *(f"d_{name}" for name in clearance.part_names), "d_min")
    return HistoryTable(columns, values)

"""The probabilistic studies of a case, end to end: Monte Carlo (with the rare-event estimate,
the Sobol indices and the one-at-a-time ranking) and the envelope boundary.

``run_montecarlo_study`` and ``run_boundary_study`` make the executor, the evaluator and the
base condition, run the studies (studies/montecarlo.py, rare_event.py, sobol.py,
boundary_study.py) into the output folder and return their results; the reports
(reports/montecarlo.py, reports/boundary.py) read those.  The folder keeps every release in
``runs/`` (studies/store.py): the same command resumes an interrupted study, and a study
with more samples reuses the releases it shares with an earlier one.

Each data file holds the study's numbers and its inputs; how it ran (executor, wall time,
releases reused) is under the key "run", the only part that differs between two runs of
the same study on different executors.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from ..core.files import atomic_write, write_json
from .boundary import BoundarySettings
from .boundary_study import BoundaryStudy, check_criterion, domain_bounds, run_boundary, write_boundary
from .evaluation import ReleaseEvaluator
from .executors import make_executor
from .montecarlo import SAMPLERS, MonteCarloRun, point_label, run_samples, write_montecarlo
from .rare_event import SubsetResult, run_subset
from .sobol import SobolRun, compare_rankings, run_oat, run_sobol
from .tolerance_distributions import ToleranceSet, case_tolerances_file, check_shifts, load_tolerances

logger = logging.getLogger(__name__)


@dataclass
class MonteCarloStudy:
    out: Path
    case: object
    base: dict
    tolerances: ToleranceSet
    manifest: dict
    mc: MonteCarloRun
    subset: SubsetResult | None = None
    sobol: SobolRun | None = None
    oat: pd.DataFrame | None = None
    comparison: pd.DataFrame | None = None
    disagreements: list = field(default_factory=list)
    report: Path | None = None
    not_completed: dict = field(default_factory=dict)  # {reason: releases that could not be completed}


def _base(case, changes: dict | None) -> dict:
    from ..case.loader import validate_condition

    data = {**case.spec.nominal.model_dump(), **(changes or {})}
    return validate_condition(case, data, source="base condition").model_dump()


SEED_MAX = 2 ** 32 - 1  # the designs' seeds (numpy, SALib, scikit-learn's random_state)


def check_seed(seed: int) -> None:
    from ..core.errors import InputError

    if not 0 <= seed <= SEED_MAX:
        raise InputError(f"--seed {seed}: allowed an integer in [0, {SEED_MAX}]")


def _run_info(evaluator: ReleaseEvaluator, executor, t0: float) -> dict:
    st = evaluator.stats
    return {"executor": executor.describe(), "wall_s": time.perf_counter() - t0, "releases": st.total,
            "executed_this_session": st.executed, "reused_from_store": st.reused}


def run_montecarlo_study(case_path, out, *, base_changes: dict | None = None, samples: int = 1024, seed: int = 1,
                         sampler: str = "lhs", tolerances=None, shifts: dict | None = None, sobol_base: int = 0,
                         oat: bool = True, subset_per_level: int = 0, executor=None, workers=None, scheduler=None,
                         simulation: dict | None = None, progress: bool = True) -> MonteCarloStudy:
    """Monte Carlo of P(d_min < sensitivity criterion) around the base condition, optionally
    with subset simulation (``subset_per_level`` > 0), Sobol indices (``sobol_base`` > 0: N of
    Saltelli's design, N (d + 2) releases) and the one-at-a-time ranking (``oat``)."""
    if sampler not in SAMPLERS:
        raise ValueError(f"sampler must be one of {SAMPLERS}")
    check_seed(seed)
    t0 = time.perf_counter()
    out = Path(out)
    own = executor is None
    executor = make_executor(workers, scheduler) if own else executor
    ev = None
    try:
        ev = ReleaseEvaluator(case_path, out, executor, simulation, progress)
        case = ev.case
        base = _base(case, base_changes)
        tol = load_tolerances(tolerances or case_tolerances_file(case))
        tol = tol.with_shifts(shifts) if shifts else tol
        check_shifts(tol, base)
        out.mkdir(parents=True, exist_ok=True)  # every input checked: a refused study leaves no folder
        ev.start([base])
        crit = case.spec.criteria.sensitivity_in
        point = point_label(base)
        inputs = {"case": case.name, "case_path": ev.case_ref.path, "fingerprint": ev.fingerprint,
                  "base_condition": base, "tolerances": tol.to_dict(), "seed": seed, "sampler": sampler,
                  "criterion": "sensitivity", "simulation": case.spec.simulation.model_dump()}
        logger.info(f"{case.name}: {samples} Monte Carlo samples ({sampler}, seed {seed}) at {point}; "
                    f"executor: {executor.describe()}")
        res = MonteCarloStudy(out, case, base, tol, inputs, run_samples(ev, base, tol, samples, seed, sampler, crit))
        if subset_per_level:
            logger.info(f"subset simulation: {subset_per_level} releases per level")
            res.subset = run_subset(ev, base, tol, crit, subset_per_level, seed, point)
        if sobol_base:
            logger.info(f"Sobol indices: Saltelli design N = {sobol_base}, {sobol_base * (tol.dimension + 2)} releases")
            res.sobol = run_sobol(ev, base, tol, sobol_base, seed, point)
        if oat:
            res.oat = run_oat(ev, base, tol, point)
        if res.sobol is not None and res.oat is not None:
            res.comparison, res.disagreements = compare_rankings(res.sobol.indices, res.oat)
        res.not_completed = ev.not_completed()
        inputs["releases_not_completed"] = res.not_completed
        _write_montecarlo_study(res, inputs, _run_info(ev, executor, t0))
    finally:
        if ev is not None:
            ev.close()
        if own:
            executor.close()
    return res


def _write_montecarlo_study(res: MonteCarloStudy, inputs: dict, run: dict) -> None:
    out = res.out
    extra = {"run": run}
    if res.subset is not None:
        extra["subset_simulation"] = res.subset.to_dict()
        write_json(out / "subset.json", {**res.subset.to_dict(), **inputs})
    if res.sobol is not None:
        idx = res.sobol.indices
        atomic_write(out / "sobol.csv", lambda tmp: idx.to_csv(tmp, index=False))
        extra["sobol"] = {"n_base": res.sobol.n_base, "n_releases": res.sobol.n_releases,
                          "n_not_conclusive": res.sobol.n_not_conclusive, "d_min_in_var": res.sobol.d_min_in_var}
    if res.oat is not None:
        atomic_write(out / "oat.csv", lambda tmp: res.oat.to_csv(tmp, index=False))
    if res.comparison is not None:
        atomic_write(out / "ranking.csv", lambda tmp: res.comparison.to_csv(tmp, index=False))
        extra["ranking_disagreements"] = res.disagreements
    res.manifest = {**inputs, **extra}
    write_montecarlo(out, res.manifest, res.mc)


@dataclass
class BoundaryRun:
    out: Path
    case: object
    base: dict
    study: BoundaryStudy
    manifest: dict
    report: Path | None = None

    @property
    def not_completed(self) -> dict:
        return self.manifest.get("releases_not_completed") or {}


def run_boundary_study(case_path, out, *, configuration: str, span: str, criterion: str = "nominal",
                       base_changes: dict | None = None, mach_range=None, altitude_range=None,
                       settings: BoundarySettings | None = None, grid: int = 0, tolerances=None, executor=None,
                       workers=None, scheduler=None, simulation: dict | None = None, progress: bool = True,
                       ) -> BoundaryRun:
    """The Mach x altitude boundary where d_min equals the criterion (studies/boundary_study.py);
    ``grid`` > 0 also runs a grid x grid dense grid and compares the two boundaries."""
    t0 = time.perf_counter()
    out = Path(out)
    settings = settings or BoundarySettings()
    check_seed(settings.seed)
    own = executor is None
    executor = make_executor(workers, scheduler) if own else executor
    ev = None
    try:
        ev = ReleaseEvaluator(case_path, out, executor, simulation, progress)
        case = ev.case
        base = _base(case, {**(base_changes or {}), "configuration": configuration, "span": span})
        bounds = domain_bounds(case, mach_range, altitude_range, base)
        check_criterion(case, criterion, tolerances)
        out.mkdir(parents=True, exist_ok=True)  # every input checked: a refused study leaves no folder
        ev.start([base])
        logger.info(f"{case.name}: boundary of {configuration}/{span} ({criterion} criterion) over M {bounds[0][0]:g}-"
                    f"{bounds[0][1]:g} x {bounds[1][0]:g}-{bounds[1][1]:g} ft; executor: {executor.describe()}")
        study = run_boundary(ev, base, criterion, bounds, settings, tolerances, grid)
        inputs = {"case": case.name, "case_path": ev.case_ref.path, "fingerprint": ev.fingerprint,
                  "base_condition": base, "simulation": case.spec.simulation.model_dump(),
                  "envelope": case.spec.envelope.model_dump() if case.spec.envelope else None,
                  "run": _run_info(ev, executor, t0)}
        write_boundary(out, study, inputs)
    finally:
        if ev is not None:
            ev.close()
        if own:
            executor.close()
    return BoundaryRun(out, case, base, study, {**study.manifest, **inputs})

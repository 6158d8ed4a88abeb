"""The whole separation campaign of a case: envelope, stage 1, stage 2, superposition.

``run_campaign`` runs (or resumes) the paper's method (studies/sensitivity.py) on an
executor (studies/executors.py) into a campaign folder and returns its tables; it
writes the tables and the manifest, never HTML (reports/campaign.py draws the report
from the returned ``CampaignResult``).  The worst releases are re-run with their time
history here (``worst_histories``), so the report only reads.

Campaign folder: ``campaign.json`` (manifest: case, fingerprint, settings, status),
``campaign_table.parquet/.csv`` (every run), ``envelope_summary.csv``,
``problematic_points.csv``, ``sensitivity_<conf>_<span>.csv`` (Table 2 of each
problematic point), ``superposition.csv/.json``, ``runs/records.jsonl`` (every release's
record: studies/store.py), ``histories/`` (time histories of the worst runs).
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import pandas as pd

from ..case.loader import Case, validate_condition
from ..core.files import atomic_write, json_safe, write_json, write_table
from ..core.provenance import provenance
from .envelope import EnvelopePoint, envelope_axes, envelope_points, envelope_summary
from .executors import close_simulators, make_executor, worker_simulator
from .runner import RunStats, run_tasks
from .sensitivity import (StageTwoFeed, base_data, envelope_tasks, problematic_points, stage1_tasks,
                          stage2_tasks)
from .store import ResultStore
from .superposition import METHODS, sensitivity_table, superpose
from .table import build_table, table_rows
from .tasks import CaseRef, Task, case_fingerprint, file_digest, fmu_files
from .tolerances import case_tolerances_path, inertial_tests, read_aero_tolerances

logger = logging.getLogger(__name__)

UNTIL = ("envelope", "stage1", "stage2")


@dataclass
class CampaignResult:
    out: Path
    case: Case
    table: pd.DataFrame
    envelope: pd.DataFrame  # per-point summary
    problems: list
    superposition: list
    stats: RunStats
    tasks: list = field(default_factory=list)
    histories: list = field(default_factory=list)  # [(task, history DataFrame, summary dict)] of the worst runs
    report: Path | None = None
    notes: dict = field(default_factory=dict)  # {release note: number of releases} (ReleaseSummary.notes)
    provenance: dict = field(default_factory=dict)  # of this session (core/provenance.py), with the command line


def release_notes(records: dict) -> dict:
    """{note: number of releases} over a campaign's run records, in first-seen order."""
    notes: dict = {}
    for rec in records.values():
        for note in ((rec or {}).get("summary") or {}).get("notes") or []:
            notes[note] = notes.get(note, 0) + 1
    return notes


def warm_conditions(case, envelope=None, base=None) -> list[dict]:
    """The conditions whose clearance models and calibrated wings a campaign's releases will use:
    every configuration and span of the envelope, every (ejection efficiency, load factor) of
    stages 1 and 2.  A worker builds them while the parent prepares the tasks."""
    data = {**base_data(case, base), "aero_deltas": {}}
    pts = envelope_points(case, envelope)
    out = list({(p.configuration, p.span): {**data, **p.changes()} for p in pts}.values())
    eff0 = data.get("ejection_efficiency") or case.spec.ejector.nominal_efficiency
    changes = [dict(t.changes) for t in inertial_tests()]
    effs = {eff0} | {c["ejection_efficiency"] for c in changes if "ejection_efficiency" in c}
    pairs = ({(e, p.load_factor) for p in pts for e in effs}
             | {(eff0, c["load_factor"]) for c in changes if "load_factor" in c})
    first = out[0] if out else data
    out += [{**first, "ejection_efficiency": e, "load_factor": N} for e, N in sorted(pairs)]
    return out


def _manifest(case, case_ref, fingerprint, envelope, base, until, per_group, method, tol, tests) -> dict:
    return {
        "case": case.name, "case_path": case_ref.path, "fingerprint": fingerprint,
        "fmus": {role: {"path": str(p), "sha256": file_digest(p),
                        "swapped": bool(case_ref.store_fmu if role == "store" else case_ref.ejector_fmu)}
                 for role, p in fmu_files(case).items()},
        "simulation": case.spec.simulation.model_dump(), "envelope": envelope_axes(case, envelope),
        "base_changes": base or {}, "until": until, "problematic_per_group": per_group, "method": method,
        "criteria": case.spec.criteria.model_dump(), "tolerances": tol.to_dict() if tol else None,
        "inertial_tests": [asdict(t) for t in tests], "status": "running",
        # this session's program, code, FMUs and command; each release's own is in its record and the
        # table's prov_* columns (a resumed campaign may hold releases of an earlier commit)
        "provenance": provenance(fmu_files(case), fingerprint, with_command=True),
    }


def _run_stages(case, case_ref, fingerprint, points, tol, tests, base, until, per_group, store, executor,
                progress):
    """The envelope and stage 1, with each configuration and span's stage 2 joining the same run
    as soon as that group's stage 1 is in (StageTwoFeed): the workers never wait between stages."""
    records: dict = {}
    crit = case.spec.criteria
    phase1 = envelope_tasks(case, fingerprint, points, base)
    if tol is not None:
        phase1 += stage1_tasks(case, fingerprint, points, tol, base)
    rows: dict = {}  # table rows by run id, built once (table_rows)
    feed = (StageTwoFeed(case, fingerprint, phase1, points, records, per_group, tests, rows)
            if until == "stage2" and tol is not None else None)
    stages = "envelope" + (" + stage 1" if tol else "")
    logger.info(f"{case.name}: {len(points)} envelope point(s); {stages}: {len(phase1)} release(s)"
                f"{', then each configuration and span stage 2 as soon as its stage 1 is in' if feed else ''}; "
                f"executor: {executor.describe()}")
    stages += " + stage 2" if feed else ""
    records, stats = run_tasks(phase1, store, executor, case_ref, progress, stages, records, follow=feed)
    tasks = list(phase1)
    # the whole table's problematic points, in its order (the same as the groups' own), from its rows
    problems = problematic_points(table_rows(tasks, records, rows), per_group) if tol is not None else []
    if feed and problems:
        phase2 = stage2_tasks(case, fingerprint, problems, {t.run_id: t for t in tasks}, tests)
        logger.info(f"stage 2: {len(problems)} problematic point(s), {len(phase2)} release(s)")
        missing = [t for t in phase2 if t.run_id not in records]
        if missing:  # none unless a group's points differ from the table's: run them now, never skip them
            logger.warning(f"stage 2: {len(missing)} release(s) not run with their group; running them now")
            records, st = run_tasks(missing, store, executor, case_ref, progress, "stage 2", records)
            stats.add(st)
        tasks += phase2
    return tasks, records, build_table(tasks, records, crit.sensitivity_in, rows), problems, stats


def _write_superposition(out: Path, problems, table, tests, method, criterion_in) -> list:
    """Table 2 of every problematic point and its superposition; returns the superposition records."""
    sup_rows, sup_json = [], []
    for pr in problems:
        t2 = sensitivity_table(pr, table, tests)
        name = f"sensitivity_{pr['configuration']}_{pr['span']}" + (f"_{pr['rank']}" if pr["rank"] > 1 else "")
        atomic_write(out / f"{name}.csv", lambda tmp, t2=t2: t2.to_csv(tmp, index=False))
        res = superpose(t2, method=method, criterion_in=criterion_in)
        pr["sensitivity_csv"] = f"{name}.csv"
        row = {k: pr[k] for k in ("configuration", "span", "rank", "point", "mach", "altitude_ft", "load_factor",
                                  "worst_combination", "nominal_d_min_in")}
        row.update({k: res[k] for k in ("baseline_in", "rss_in", "sum_in", "combined_rss_in", "combined_sum_in",
                                         "method", "combined_in", "criterion_in", "verdict", "verdict_rss",
                                         "verdict_sum")})
        row["stage2_failed"] = int((t2["status"] != "ok").sum())
        row["sensitivity_csv"] = f"{name}.csv"
        sup_rows.append(row)
        sup_json.append({**row, "contributions": res["contributions"], "baseline_run_id": pr["baseline_run_id"]})
    sdf = pd.DataFrame(sup_rows)
    atomic_write(out / "superposition.csv", lambda tmp: sdf.to_csv(tmp, index=False))
    write_json(out / "superposition.json", {"method": method, "criterion_in": criterion_in, "points": sup_json})
    return sup_json


def run_campaign(case_path, out, *, executor=None, workers: int | None = None, scheduler=None,
                 envelope: dict | None = None, simulation: dict | None = None, base: dict | None = None,
                 tolerances=None, until: str = "stage2", per_group: int = 1, method: str = "rss",
                 progress: bool = True, histories: int = 6, store_fmu=None,
                 ejector_fmu=None) -> CampaignResult:
    """Run (or resume) the campaign of a case into ``out``; returns its tables.

    envelope    overrides of the [envelope] axes: mach, altitude_ft, load_factor,
                configurations, spans
    simulation  overrides of [simulation] (e.g. {"t_end_s": 0.3})
    base        changes to the [nominal] condition applied to every run (canards,
                wing, blend, ...); the envelope axes replace its Mach, altitude,
                load factor, configuration and span
    tolerances  a Table 1 CSV (default: the case's table1_aero_tolerances.csv)
    until       "envelope", "stage1" or "stage2" (each includes the ones before)
    per_group   problematic points per configuration and span for stage 2
    method      "rss" or "sum": the superposition
    histories   worst runs re-run with their time history (for the report; 0: none)
    store_fmu, ejector_fmu  FMU files used instead of the case's [fmus] (carried to every
                worker; their hashes are in the fingerprint and the manifest)
    """
    if until not in UNTIL:
        raise ValueError(f"until must be one of {UNTIL}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}")
    if per_group < 1:
        raise ValueError("per_group must be >= 1")
    t_start = time.perf_counter()
    out = Path(out)
    case_ref = CaseRef.make(case_path, simulation, store_fmu, ejector_fmu)
    own = executor is None
    executor = make_executor(workers, scheduler) if own else executor
    try:
        case = case_ref.load()
        # the workers start (load the case, instantiate the FMUs, build the clearance
        # models) while this process prepares the tasks
        executor.start(case_ref, warm=warm_conditions(case, envelope, base))
        crit = case.spec.criteria
        fingerprint = case_fingerprint(case)
        points = envelope_points(case, envelope)
        tol = read_aero_tolerances(tolerances or case_tolerances_path(case)) if until != "envelope" else None
        tests = inertial_tests()
        out.mkdir(parents=True, exist_ok=True)  # every input read: a refused campaign leaves no folder
        manifest = _manifest(case, case_ref, fingerprint, envelope, base, until, per_group, method, tol, tests)
        write_json(out / "campaign.json", manifest)
        manifest["executor"] = executor.describe()
        with ResultStore(out) as store:
            try:
                tasks, records, table, problems, stats = _run_stages(
                    case, case_ref, fingerprint, points, tol, tests, base, until, per_group, store, executor,
                    progress)
            except KeyboardInterrupt:
                manifest.update({"status": "interrupted", "stored_runs": len(store.stored_ids())})
                write_json(out / "campaign.json", manifest)
                raise
    finally:
        if own:
            executor.close()
    manifest["notes"] = release_notes(records)
    return _finish(out, case, case_ref, table, tasks, points, problems, stats, tests, method, until, crit,
                   manifest, histories, t_start)


def _finish(out, case, case_ref, table, tasks, points, problems, stats, tests, method, until, crit, manifest,
            histories, t_start) -> CampaignResult:
    """The campaign's tables, the histories of its worst runs and its final manifest."""
    write_table(table, out, "campaign_table")
    env = envelope_summary(table, points, crit)
    atomic_write(out / "envelope_summary.csv", lambda tmp: env.to_csv(tmp, index=False))
    if problems:
        pdf = pd.DataFrame(problems)
        atomic_write(out / "problematic_points.csv", lambda tmp: pdf.to_csv(tmp, index=False))
    sup_json = (_write_superposition(out, problems, table, tests, method, crit.sensitivity_in)
                if until == "stage2" else [])
    n_fail = int((table["status"] != "ok").sum()) if len(table) else 0
    manifest.update({"status": "complete", "runs": int(len(table)), "failed": n_fail,
                     "executed_this_session": stats.executed, "reused_from_store": stats.reused,
                     "run_wall_s_this_session": stats.wall_s, "problematic_points": problems})
    result = CampaignResult(out, case, table, env, problems, sup_json, stats, tasks, notes=manifest["notes"],
                            provenance=manifest["provenance"])
    if histories:
        t0 = time.perf_counter()
        try:
            result.histories = worst_histories(out, table, {t.run_id: t for t in tasks}, case_ref, histories)
        finally:
            close_simulators()
        manifest["histories_wall_s"] = time.perf_counter() - t0
    manifest["wall_s_this_session"] = time.perf_counter() - t_start
    write_json(out / "campaign.json", manifest)
    return result


def worst_runs(table, n: int = 6) -> list[str]:
    """The worst successful run (any stage) of every configuration and span, at most n."""
    ok = table[(table["status"] == "ok") & table["d_min_in"].notna()]
    if ok.empty or n <= 0:
        return []
    order = ok.sort_values(["d_min_in", "run_id"], kind="mergesort")
    per = order.groupby(["configuration", "span"], sort=False).head(1)
    return list(per.head(n)["run_id"])


def worst_histories(out: Path, table, tasks_by_id: dict, case_ref: CaseRef, n: int = 6) -> list:
    """[(task, history, summary dict)] of the worst runs: from <out>/histories, or re-run with
    record=True and stored there (a re-run reproduces the stored d_min exactly)."""
    hist_dir = Path(out) / "histories"
    got = []
    for rid in worst_runs(table, n):
        p = hist_dir / f"{rid}.parquet"
        sp = hist_dir / f"{rid}.summary.json"
        t: Task = tasks_by_id[rid]
        if p.is_file() and sp.is_file():
            got.append((t, pd.read_parquet(p), json.loads(sp.read_text())))
            continue
        sim = worker_simulator(case_ref)
        res = sim.run(validate_condition(sim.case, t.condition), record=True)
        atomic_write(p, lambda tmp: res.history.to_parquet(tmp, index=False))
        summary = res.summary.to_dict()
        write_json(sp, summary)
        got.append((t, res.history, json_safe(summary)))
    return got


__all__ = ["run_campaign", "CampaignResult", "EnvelopePoint", "worst_runs", "worst_histories", "warm_conditions"]

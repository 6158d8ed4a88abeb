"""Releases for the probabilistic studies: batches of conditions run as campaign tasks, and
what a stored record says about the criterion.

``ReleaseEvaluator`` turns a batch of condition dicts into campaign tasks of one stage
(studies/tasks.make_task) and runs them with studies/runner.run_tasks into the study's
result store: a study interrupted at any time resumes without repeating a release, and
its numbers do not depend on the executor or the number of workers (every release is a
function of its condition only; results are put back in the order of the batch).

``outcome`` reads one record.  A release is *conclusive* when it ran to the end
(status "ok"), has a finite d_min and no verdict "inconclusive" (a release that ended
before its minimum distance was bracketed).  A release that is not conclusive is never
treated as safe: every estimate counts it as a violation (and as a collision), and its
count and reasons are reported.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

from .runner import RunStats, run_tasks
from .store import ResultStore
from .tasks import CaseRef, case_fingerprint, make_task

# d_min given to a release that is not conclusive wherever a number is needed (a Sobol
# design, a surrogate, a limit state): a contact, below every criterion.
NOT_CONCLUSIVE_D_MIN_IN = 0.0


@dataclass(frozen=True)
class Outcome:
    run_id: str
    d_min_in: float  # NaN when not conclusive
    conclusive: bool
    collision: bool
    status: str
    reason: str
    closest_part: str

    def violates(self, criterion_in: float) -> bool:
        """Below the criterion, in contact, or not conclusive (counted as a violation)."""
        return (not self.conclusive) or self.collision or self.d_min_in < criterion_in

    def value_in(self) -> float:
        """d_min for estimators that need a number: a non-conclusive release counts as a contact."""
        return self.d_min_in if self.conclusive else NOT_CONCLUSIVE_D_MIN_IN


def outcome(record: dict) -> Outcome:
    s = record.get("summary") or {}
    d = s.get("d_min_in")
    d = float(d) if isinstance(d, (int, float)) else math.nan
    verdict = str(s.get("verdict") or "")
    status = str(record.get("status") or "missing")
    conclusive = status == "ok" and math.isfinite(d) and verdict != "inconclusive"
    reason = str(record.get("reason") or "")
    if status == "ok" and not conclusive:
        reason = reason or ("inconclusive: the minimum distance was not bracketed" if verdict == "inconclusive"
                            else "no d_min in the result")
    return Outcome(record.get("run_id", ""), d if conclusive else math.nan, conclusive,
                   bool(s.get("collision", False)), status if conclusive or status != "ok" else "inconclusive",
                   reason, str(s.get("closest_part") or ""))


class ReleaseEvaluator:
    """Runs batches of release conditions of one case as campaign tasks (see the module docstring)."""

    def __init__(self, case_path, out, executor, simulation: dict | None = None, progress: bool = True):
        self.case_ref = CaseRef.make(case_path, simulation)
        self.case = self.case_ref.load()
        self.fingerprint = case_fingerprint(self.case)
        self.out = out
        self._store: ResultStore | None = None  # made by the first batch: a refused study leaves no folder
        self.executor = executor
        self.progress = progress
        self.records: dict = {}
        self.tasks: list = []
        self.stats = RunStats()
        self._seq: dict = defaultdict(int)

    @property
    def store(self) -> ResultStore:
        if self._store is None:
            self._store = ResultStore(self.out)
        return self._store

    def close(self) -> None:
        """Close the record log (the executor is the caller's)."""
        if self._store is not None:
            self._store.close()

    def not_completed(self) -> dict:
        """{reason: number of releases} of the releases asked for that could not be completed (their
        record's status is not "ok"; an inconclusive release ran and is not counted)."""
        reasons: dict = {}
        for t in {t.run_id: t for t in self.tasks}.values():
            rec = self.records.get(t.run_id) or {}
            if rec.get("status") != "ok":
                reason = str(rec.get("reason") or "no record")
                reasons[reason] = reasons.get(reason, 0) + 1
        return reasons

    def start(self, warm: list[dict] | None = None):
        """Start the executor's workers (they load the case while the caller prepares)."""
        self.executor.start(self.case_ref, warm=warm)

    def run(self, stage: str, conditions: list[dict], point: str, labels=None, metas=None) -> list[Outcome]:
        """Run a batch of conditions (dicts) of one stage; outcomes in the batch's order."""
        n0 = self._seq[stage]
        tasks = []
        for i, cond in enumerate(conditions):
            label = labels[i] if labels is not None else f"{stage} {n0 + i}"
            meta = metas[i] if metas is not None else {}
            tasks.append(make_task(self.case, self.fingerprint, stage, label, point, cond, meta, seq=n0 + i))
        self._seq[stage] = n0 + len(conditions)
        self.tasks += tasks
        if not tasks:
            return []
        self.records, st = run_tasks(tasks, self.store, self.executor, self.case_ref, self.progress, stage,
                                     self.records)
        self.stats.add(st)
        return [outcome(self.records[t.run_id]) for t in tasks]

    def count(self, stage: str | None = None) -> int:
        """Releases asked for (a stage's, or all), repeated conditions counted once per request."""
        return sum(1 for t in self.tasks if stage is None or t.stage == stage)

"""Running a list of tasks: what is stored is reused, the rest runs on an executor, each
record is saved as it arrives (so a campaign interrupted at any time resumes)."""

from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass, field

from .progress import progress_bar
from .store import ResultStore, record_problem
from .tasks import CaseRef, Task

logger = logging.getLogger(__name__)


# -- running a list of tasks ------------------------------------------------------

@dataclass
class RunStats:
    total: int = 0
    reused: int = 0
    executed: int = 0
    failed: int = 0
    wall_s: float = 0.0
    executed_ids: list = field(default_factory=list)

    def add(self, other: "RunStats"):
        self.total += other.total
        self.reused += other.reused
        self.executed += other.executed
        self.failed += other.failed
        self.wall_s += other.wall_s
        self.executed_ids += other.executed_ids


def run_tasks(tasks: list[Task], store: ResultStore, executor, case_ref: CaseRef, progress: bool = True,
              desc: str = "releases", records: dict | None = None, follow=None) -> tuple[dict, RunStats]:
    """Run the tasks that are not stored yet; returns ({run_id: record}, stats).

    Records are saved as they arrive; the progress bar shows runs done (stored
    ones included), failures, and the time left at the current rate.

    ``follow(record)``: called with every record of the run (stored ones first, then each as it
    arrives), returns the tasks it makes possible (a campaign's stage 2 of a configuration and span
    once its stage 1 is in); they join the same run, behind the tasks waiting (the executor gets
    them while it works: no stage waits for the slowest release of the one before).
    """
    run = _Run(store, {} if records is None else records, follow)
    todo = run.admit(tasks)
    logger.debug(f"{desc}: {len(run.unique)} release(s), {run.stats.reused} from the store, {len(todo)} to run")
    run.bar = progress_bar(total=len(run.unique), initial=run.stats.reused, desc=desc, unit="run",
                           enabled=progress)
    run.bar.set_postfix(failed=run.failed, refresh=False)
    payloads = [t.payload() for t in todo]
    if not todo:
        gen = iter(())
    elif follow:
        gen = executor.map_unordered(case_ref, payloads, run.more)
    else:
        gen = executor.map_unordered(case_ref, payloads)
    try:
        for rec in gen:
            run.take(rec)
    except BaseException:
        if hasattr(gen, "close"):
            gen.close()  # the executor stops its workers and keeps what finished in .salvaged
        try:
            for rec in getattr(executor, "salvaged", None) or []:
                if rec.get("run_id") in run.unique and rec["run_id"] not in run.records:
                    run.take(rec, then=False)
        except Exception as exc:  # the store failing again (a full disk): the first error is the one to show
            logger.debug(f"finished releases not stored after the error: {type(exc).__name__}: {exc}")
        run.bar.close()
        raise
    run.bar.close()
    run.stats.total, run.stats.failed = len(run.unique), run.failed
    run.stats.wall_s = time.perf_counter() - run.t0
    return run.records, run.stats


class _Run:
    """One run_tasks call's bookkeeping: the tasks known, the records, the counts and the bar."""

    def __init__(self, store: ResultStore, records: dict, follow):
        self.t0 = time.perf_counter()
        self.store, self.records, self.follow = store, records, follow
        self.unique: dict = {}  # run id -> task, every task of the run
        self.stats = RunStats()
        self.failed = 0
        self.damaged = 0  # stored records that cannot be used (store.record_problem): run again
        self.more: deque = deque()  # payloads admitted while the executor runs
        self.bar = None

    def admit(self, new) -> list:
        """The new tasks to run: those neither known yet nor stored; a stored one is taken as
        done (counted, its failure too) and followed in turn."""
        run, found = [], []
        for t in new:
            if t.run_id in self.unique:
                continue
            self.unique[t.run_id] = t
            rec = self.records.get(t.run_id) or self.store.load(t.run_id)
            if rec is not None and rec.get("retry"):
                rec = None  # an infrastructure failure: try again
            elif rec is not None and (why := record_problem(rec)) is not None:
                self.damaged += 1
                if self.damaged == 1:
                    logger.warning(f"{self.store.log}: the stored record of run {t.run_id[:12]} is damaged ({why}): "
                                   f"it runs again, and so does every other damaged one")
                rec = None
            if rec is None:
                run.append(t)
                continue
            self.records[t.run_id] = rec
            self.stats.reused += 1
            self.failed += rec.get("status") != "ok"
            found.append(rec)
        for rec in found:  # what a stored record makes possible is admitted the same way
            run += self.admit(self.follow(rec)) if self.follow else []
        return run

    def take(self, rec: dict, then: bool = True) -> None:
        """A record that arrived: stored, counted, followed (``then``), shown."""
        self.store.save(rec)
        self.records[rec["run_id"]] = rec
        self.stats.executed += 1
        self.stats.executed_ids.append(rec["run_id"])
        was = self.failed
        self.failed += rec.get("status") != "ok"
        done = 1
        if then and self.follow:
            known, reused = len(self.unique), self.stats.reused
            self.more.extend(t.payload() for t in self.admit(self.follow(rec)))
            if len(self.unique) > known:  # more releases in this run, some of them already stored
                self.bar.total = len(self.unique)
                done += self.stats.reused - reused
        if self.failed != was:
            self.bar.set_postfix(failed=self.failed, refresh=False)
        self.bar.update(done)

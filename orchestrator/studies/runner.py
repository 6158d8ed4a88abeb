"""Running a list of tasks: what is stored is reused, the rest runs on an executor, each
record is saved as it arrives (so a campaign interrupted at any time resumes)."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

from .progress import progress_bar
from .store import ResultStore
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
              desc: str = "releases", records: dict | None = None) -> tuple[dict, RunStats]:
    """Run the tasks that are not stored yet; returns ({run_id: record}, stats).

    Records are saved as they arrive; the progress bar shows runs done (stored
    ones included), failures, and the time left at the current rate.
    """
    t0 = time.perf_counter()
    records = {} if records is None else records
    unique = {}
    for t in tasks:
        unique.setdefault(t.run_id, t)
    todo = []
    for rid, t in unique.items():
        rec = records.get(rid) or store.load(rid)
        if rec is not None and rec.get("retry"):
            rec = None  # an infrastructure failure: try again
        if rec is not None:
            records[rid] = rec
        else:
            todo.append(t)
    stats = RunStats(total=len(unique), reused=len(unique) - len(todo))
    logger.debug(f"{desc}: {len(unique)} release(s), {stats.reused} from the store, {len(todo)} to run")
    failed = sum(1 for rid in unique if rid in records and records[rid].get("status") != "ok")
    bar = progress_bar(total=len(unique), initial=stats.reused, desc=desc, unit="run", enabled=progress)
    bar.set_postfix(failed=failed, refresh=False)

    def take(rec):
        nonlocal failed
        store.save(rec)
        records[rec["run_id"]] = rec
        stats.executed += 1
        stats.executed_ids.append(rec["run_id"])
        if rec.get("status") != "ok":
            failed += 1
            bar.set_postfix(failed=failed, refresh=False)
        bar.update(1)

    gen = executor.map_unordered(case_ref, [t.payload() for t in todo]) if todo else iter(())
    try:
        for rec in gen:
            take(rec)
    except BaseException:
        if hasattr(gen, "close"):
            gen.close()  # the executor stops its workers and keeps what finished in .salvaged
        try:
            for rec in getattr(executor, "salvaged", None) or []:
                if rec.get("run_id") in unique and rec["run_id"] not in records:
                    take(rec)
        except Exception as exc:  # the store failing again (a full disk): the first error is the one to show
            logger.debug(f"finished releases not stored after the error: {type(exc).__name__}: {exc}")
        bar.close()
        raise
    bar.close()
    stats.failed = failed
    stats.wall_s = time.perf_counter() - t0
    return records, stats

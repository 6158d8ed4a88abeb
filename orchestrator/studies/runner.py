"""Running a list of tasks: what is stored is reused, the rest runs on an executor, each
record is saved as it arrives (so a campaign interrupted at any time resumes)."""

from __future__ import annotations

import logging
import time
from collections import deque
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
              desc: str = "releases", records: dict | None = None, follow=None) -> tuple[dict, RunStats]:
    """Run the tasks that are not stored yet; returns ({run_id: record}, stats).

    Records are saved as they arrive; the progress bar shows runs done (stored
    ones included), failures, and the time left at the current rate.

    ``follow(record)``: called with every record of the run (stored ones first, then each as it
    arrives), returns the tasks it makes possible (a campaign's stage 2 of a configuration and span
    once its stage 1 is in); they join the same run, behind the tasks waiting (the executor gets
    them while it works: no stage waits for the slowest release of the one before).
    """
    t0 = time.perf_counter()
    records = {} if records is None else records
    unique: dict = {}
    todo: list = []
    failed = 0
    stats = RunStats()

    def admit(new) -> list:
        """The new tasks to run: those neither known yet nor stored; stored ones are taken."""
        nonlocal failed
        run, found = [], []
        for t in new:
            if t.run_id in unique:
                continue
            unique[t.run_id] = t
            rec = records.get(t.run_id) or store.load(t.run_id)
            if rec is not None and rec.get("retry"):
                rec = None  # an infrastructure failure: try again
            if rec is None:
                run.append(t)
                continue
            records[t.run_id] = rec
            stats.reused += 1
            failed += rec.get("status") != "ok"
            found.append(rec)
        for rec in found:  # what a stored record makes possible is admitted the same way
            run += admit(follow(rec)) if follow else []
        return run

    todo = admit(tasks)
    logger.debug(f"{desc}: {len(unique)} release(s), {stats.reused} from the store, {len(todo)} to run")
    bar = progress_bar(total=len(unique), initial=stats.reused, desc=desc, unit="run", enabled=progress)
    bar.set_postfix(failed=failed, refresh=False)
    more: deque = deque()  # tasks admitted while the executor runs

    def take(rec, then: bool = True):
        nonlocal failed
        store.save(rec)
        records[rec["run_id"]] = rec
        stats.executed += 1
        stats.executed_ids.append(rec["run_id"])
        was = failed
        failed += rec.get("status") != "ok"
        done = 1
        if then and follow:
            known, reused = len(unique), stats.reused
            new = admit(follow(rec))  # counts the stored ones it finds, their failures too
            more.extend(t.payload() for t in new)
            if len(unique) > known:  # more releases in this run, some of them already stored
                bar.total = len(unique)
                done += stats.reused - reused
        if failed != was:
            bar.set_postfix(failed=failed, refresh=False)
        bar.update(done)

    payloads = [t.payload() for t in todo]
    if not todo:
        gen = iter(())
    elif follow:
        gen = executor.map_unordered(case_ref, payloads, more)
    else:
        gen = executor.map_unordered(case_ref, payloads)
    try:
        for rec in gen:
            take(rec)
    except BaseException:
        if hasattr(gen, "close"):
            gen.close()  # the executor stops its workers and keeps what finished in .salvaged
        try:
            for rec in getattr(executor, "salvaged", None) or []:
                if rec.get("run_id") in unique and rec["run_id"] not in records:
                    take(rec, then=False)
        except Exception as exc:  # the store failing again (a full disk): the first error is the one to show
            logger.debug(f"finished releases not stored after the error: {type(exc).__name__}: {exc}")
        bar.close()
        raise
    bar.close()
    stats.total = len(unique)
    stats.failed = failed
    stats.wall_s = time.perf_counter() - t0
    return records, stats

"""Where a campaign's releases run: in this process, on a local process pool, or on Dask.

All executors yield results in completion order; nothing downstream depends on that
order (tables are sorted by stage and generation order).

    ``SerialExecutor``     in this process (debugging, tiny campaigns)
    ``LocalPoolExecutor``  a process pool on this machine ("forkserver" where there is
                           one: a clean server process imports the release path once and
                           forks each worker, so no FMU library is ever forked; else
                           "spawn"; never "fork"); each worker loads the case and
                           instantiates ONE ReleaseSimulator in its initializer and reuses
                           it for all its runs.  A worker that dies (killed, segfault in
                           an FMU) breaks the pool: it is restarted, the runs that were in
                           flight are run again one at a time, and a run that kills its
                           worker twice on its own is recorded as failed.
    ``DaskExecutor``       the same tasks on Dask distributed (scheduler address); each
                           worker process keeps one simulator per thread.

A run that fails (FMU error, numerical blow-up, a point outside the data) is recorded
with status "failed" and its reason; the campaign goes on.  Failures of the
infrastructure rather than of the release (a worker that died, a worker that cannot
load the case, a worker whose case files or physics code differ from the client's:
every task carries the client's fingerprint and the worker checks it against its
own) are recorded with ``retry: true`` and run again when the campaign is resumed.
"""

from __future__ import annotations

import ctypes
import logging
import math
import multiprocessing.util as mp_util
import os
import select
import shutil
import signal
import socket
import sys
import threading
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, CancelledError, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from typing import TYPE_CHECKING

from ..core.errors import InputError, SimulationError
from ..core.files import json_safe, process_alive
from .forkserver import context as forkserver_context
from .forkserver import default_start_method
from .handback import (ChunkFailed, decode_records, encode_records, failed_record, make_spool, run_chunk,
                       spool_discard, spool_take)
from .tasks import FORMAT_VERSION, CaseRef, case_fingerprint

logger = logging.getLogger(__name__)

if TYPE_CHECKING:
    from ..cosim.simulator import ReleaseSimulator
# The case loader and the simulator (scipy, FCL, the FMUs) are imported in the functions that run
# releases: the parent can start its pool before it has imported them (cli/campaign.py).

# -- running one task (in a worker) --------------------------------------------

_SIMS: dict = {}
_SIMS_LOCK = threading.Lock()
_FINGERPRINTS: dict = {}  # case_ref key -> the fingerprint of the case as this process loaded it


def worker_simulator(case_ref: CaseRef) -> ReleaseSimulator:
    """This process's (and thread's) ReleaseSimulator for the case, created once."""
    key = (case_ref.key(), threading.get_ident())
    sim = _SIMS.get(key)
    if sim is None:
        from ..cosim.simulator import ReleaseSimulator

        case = case_ref.load()
        if case_ref.key() not in _FINGERPRINTS:
            _FINGERPRINTS[case_ref.key()] = case_fingerprint(case)
        sim = ReleaseSimulator(case)
        sim.set_case_fingerprint(_FINGERPRINTS[case_ref.key()])  # every summary's provenance carries it
        with _SIMS_LOCK:
            _SIMS[key] = sim
    return sim


def _drop_simulator(case_ref: CaseRef):
    key = (case_ref.key(), threading.get_ident())
    with _SIMS_LOCK:
        sim = _SIMS.pop(key, None)
    if sim is not None:
        try:
            sim.close()
        except Exception:
            pass


def close_simulators():
    with _SIMS_LOCK:
        sims = list(_SIMS.values())
        _SIMS.clear()
    for s in sims:
        try:
            s.close()
        except Exception:
            pass


def execute_task(case_ref: CaseRef, task: dict) -> dict:
    """Run one task; never raises.  Returns the record stored for the run."""
    from ..case.loader import CaseError, validate_condition

    t0 = time.perf_counter()
    started = time.time()
    summary = None
    try:
        sim = worker_simulator(case_ref)
    except Exception as exc:
        return failed_record(task, f"the worker could not load the case: {type(exc).__name__}: {exc}", retry=True)
    try:
        want, have = task.get("fingerprint"), _FINGERPRINTS.get(case_ref.key())
        if want and have != want:
            return failed_record(task, f"this worker's case files or physics code differ from the client's "
                                       f"(fingerprint {str(have)[:12]} != {want[:12]}): not run", retry=True)
        cond = validate_condition(sim.case, task["condition"], origin="the release's condition")
        res = sim.run(cond, record=False)
        summary = res.summary  # made plain with the record below, in one walk
        status, reason = res.summary.status, res.summary.reason
        if status != "ok":
            _drop_simulator(case_ref)  # an FMU that failed is not trusted for the next run
    except CaseError as exc:  # a point outside the data: the FMUs were not touched
        status, reason = "failed", f"CaseError: {exc}"
    except Exception as exc:
        status, reason = "failed", f"{type(exc).__name__}: {exc}"
        _drop_simulator(case_ref)
    return json_safe({
        "format": FORMAT_VERSION, **task, "status": status, "reason": reason, "summary": summary,
        "wall_time_s": time.perf_counter() - t0, "started_unix_s": started,  # the worker's clock
        "worker": {"host": socket.gethostname(), "pid": os.getpid()},
    })


def execute_tasks(case_ref: CaseRef, tasks: list[dict]) -> bytes:
    """Run several tasks in turn (one Dask task); never raises: each has its record
    (``encode_records``)."""
    return encode_records(tasks, [execute_task(case_ref, t) for t in tasks])


def _die_with_parent(parent: int) -> None:
    """A pool worker must not outlive the campaign process (pid ``parent``), even after kill -9.

    Spawned, the worker is its child: the kernel sends it SIGKILL when the parent dies (Linux prctl
    PR_SET_PDEATHSIG).  Forked by the fork server, the worker is the server's child, and the server
    outlives the campaign while any worker holds its pipe: a thread waits for the campaign's exit
    (a pidfd, else polling its pid every 0.5 s) and ends the worker.  A worker whose campaign
    died while it was starting exits at once."""
    if os.getppid() == parent:
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            PR_SET_PDEATHSIG = 1
            if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0:
                if os.getppid() != parent:  # the parent died before prctl took effect
                    os._exit(1)
                return
        except (OSError, AttributeError):
            pass
    if not process_alive(parent):
        os._exit(1)

    def watch():
        try:
            fd = os.pidfd_open(parent)
            select.select([fd], [], [])  # readable once the process has exited
        except (OSError, AttributeError):
            while process_alive(parent):
                time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="parent-watch").start()


def _init_worker(case_ref: CaseRef, warm=None, parent: int | None = None):
    """Pool worker: die with the parent, leave Ctrl-C to it, close its FMUs (and remove their
    extraction folders) when it exits, load the case and its simulator once, and optionally warm
    its caches: ``warm`` is a list of conditions (dicts) whose clearance models and calibrated
    wings the campaign will need, built while the parent is still preparing the tasks
    (ReleaseSimulator.warm)."""
    _die_with_parent(parent if parent is not None else os.getppid())
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    mp_util.Finalize(None, close_simulators, exitpriority=10)
    _warm_worker(case_ref, warm)


def _warm_worker(case_ref: CaseRef, warm=None):
    """Load the case and its simulator in this worker, and build the caches of ``warm``'s
    conditions; never raises (every task would then record the error as its reason)."""
    try:
        from ..case.loader import validate_condition

        sim = worker_simulator(case_ref)
        if warm:
            sim.warm([validate_condition(sim.case, c) for c in warm])
    except Exception:
        pass
    return os.getpid()


def _noop():
    return os.getpid()


DASK_PRELOAD = "orchestrator.studies.dask_preload"


def _warm_dask_worker(case_ref: CaseRef, warm=None) -> dict:
    """``_warm_worker`` on a Dask worker, and whether that worker was started with the project's
    preload (DASK_PRELOAD, imported by Dask before the worker's first task)."""
    preloaded = DASK_PRELOAD in sys.modules
    return {"pid": _warm_worker(case_ref, warm), "preloaded": preloaded}


# -- executors ----------------------------------------------------------------------

class SerialExecutor:
    """Runs the tasks in this process, one after the other."""

    workers = 1

    def __init__(self, fn=None):
        self.fn = fn or execute_task  # (case_ref, task dict) -> record, as LocalPoolExecutor's

    def start(self, case_ref: CaseRef, warm=None):
        pass

    def describe(self) -> str:
        return "in-process (serial)"

    def map_unordered(self, case_ref: CaseRef, tasks: list[dict], more: deque | None = None):
        """The records of ``tasks`` and of those the caller puts in ``more`` meanwhile (the same
        for every executor: studies/runner.py's ``follow``)."""
        pending = deque(tasks)
        while pending or more:
            if more:
                pending.extend(more)
                more.clear()
            yield self.fn(case_ref, pending.popleft())

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class LocalPoolExecutor:
    """A process pool on this machine; one ReleaseSimulator per worker process."""

    def __init__(self, workers: int | None = None, start_method: str | None = None, window_per_worker: int = 2,
                 max_isolated_crashes: int = 2, fn=None):
        start_method = start_method or default_start_method()
        if start_method == "fork":
            raise ValueError("the 'fork' start method is not allowed (FMU libraries are not fork-safe); "
                             "use 'spawn' or 'forkserver'")
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self.start_method = start_method
        self.window = max(1, window_per_worker) * self.workers
        self.max_isolated_crashes = max_isolated_crashes
        self.fn = fn or execute_task  # (case_ref, task dict) -> record; module-level, picklable
        self._warm = None
        self._pool = None
        self._pool_key = None
        self._starter = None  # the thread of start_in_background, until joined
        self._starting = False  # that thread has not finished (under _start_lock)
        self._pending: list = []  # (case_ref, warm) of each start() made meanwhile, for that thread
        self._spawn_failures = 0  # pool.submit that could not start a worker, in a row (_fill_window)
        self._start_lock = threading.Lock()
        self._spool = None  # make_spool's folder while a pool may write to it
        self.restarts = 0

    def describe(self) -> str:
        return f"local process pool, {self.workers} worker(s) ({self.start_method})"

    def _get_pool(self, case_ref: CaseRef):
        if self._pool is None or self._pool_key != case_ref.key():
            self._drop_pool()
            ctx = self.prestart()
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx, initializer=_init_worker,
                                             initargs=(case_ref, self._warm, os.getpid()))
            self._pool_key = case_ref.key()
        return self._pool

    def prestart(self):
        """Get ready to start the workers, without waiting: the numeric libraries single-threaded
        for them (core/threads.py), and with "forkserver" its server started, importing the release
        path while this process goes on (the first pool then forks from it at once).  Returns the
        multiprocessing context."""
        return forkserver_context(self.start_method)

    def start_in_background(self, case_ref: CaseRef):
        """``start(case_ref)`` from a thread.  With "forkserver" a pool's first fork waits until the
        server has imported the release path (about half a second; cli/campaign.py starts it
        first thing); the workers are forked the moment it is ready and load the case while this
        process spends that time on its own imports and the tasks.  A ``start`` (or another
        ``start_in_background``) made meanwhile does not wait: the thread does it after its own
        (``_pending``).  Every other method waits for the thread first; should it fail, the next
        ``start`` or ``map_unordered`` starts the pool again and raises there."""
        with self._start_lock:
            if self._starting:
                self._pending.append((case_ref, None))
                return
        self._join_starter()  # one that has finished (it no longer takes the lock)
        with self._start_lock:
            if self._starting:  # another thread started one meanwhile
                self._pending.append((case_ref, None))
                return
            t = threading.Thread(target=self._start_in_thread, args=(case_ref,), daemon=True,
                                 name="storesep-pool-start")
            self._starting, self._pending = True, []
            try:
                t.start()
            except BaseException:
                self._starting = False
                raise
            self._starter = t  # started: whoever joins it now can

    def _start_in_thread(self, case_ref: CaseRef):
        """The thread of start_in_background: the pool started, then each ``start`` asked for
        while it ran.  It never joins a thread and never waits for one (it takes ``_start_lock``
        only for its bookkeeping): ``close`` and every other method can wait for it."""
        warm = None
        done = False
        try:
            while True:
                self._start_now(case_ref, warm)
                with self._start_lock:
                    if not self._pending:
                        self._starting, done = False, True
                        return
                    case_ref, warm = self._pending.pop(0)
        except Exception as exc:
            logger.debug(f"the pool's early start failed ({type(exc).__name__}: {exc}); it starts again when used")
            self._drop_pool()
        finally:
            if not done:  # failed (or stopped by anything else): the pool starts again when used
                with self._start_lock:
                    if self._pending:  # and warms these in its workers' initializer
                        self._warm = self._pending[-1][1]
                    self._starting, self._pending = False, []

    def _join_starter(self):
        t = self._starter
        if t is not None and t is not threading.current_thread():
            t.join()
            with self._start_lock:
                if self._starter is t:  # not a newer one started meanwhile
                    self._starter = None

    def start(self, case_ref: CaseRef, warm=None):
        """Start every worker now (they load the case, instantiate the FMUs and warm
        their caches while the caller prepares the tasks).  While ``start_in_background``'s
        thread is still waiting for the fork server, this returns at once and the thread does it
        next (measured: the campaign process waited here 0.07-0.2 s for the server's imports
        before building its tasks)."""
        with self._start_lock:
            if self._starting:
                self._pending.append((case_ref, warm))
                return
        self._join_starter()
        self._start_now(case_ref, warm)

    def _start_now(self, case_ref: CaseRef, warm):
        self._warm = warm  # a pool restarted later warms its workers in their initializer
        if self._pool is not None and self._pool_key == case_ref.key():
            if warm:  # started early, before the caller knew the conditions: warm them now
                for _ in range(self.workers):
                    self._pool.submit(_warm_worker, case_ref, warm)
            return
        pool = self._get_pool(case_ref)
        for _ in range(self.workers):  # the pool spawns one process per submitted task while none is idle
            pool.submit(_noop)

    def _drop_pool(self):
        pool, self._pool = self._pool, None
        if pool is not None:
            try:
                pool.shutdown(wait=True, cancel_futures=True)
            except Exception:
                pass

    def _restart(self):
        self.restarts += 1
        self._drop_pool()

    # releases per pool task: ~0.07 s of work, so a Ctrl-C still ends in well under a second; the
    # pool's own cost, ~1.2 ms of a worker's time per task (measured), is then shared by 16
    MAX_CHUNK = 16

    def chunk_size(self, n: int) -> int:
        """Releases per pool task with ``n`` waiting: the parent's cost of one pool task (a future,
        two pipes, the pool's threads: ~1 ms of its CPU, measured, on the cores the workers need) is
        shared by a chunk; at least four chunks per worker keep the end of a stage balanced."""
        return max(1, min(self.MAX_CHUNK, math.ceil(n / (4 * self.workers))))

    def _next_chunk(self, pending: deque, isolate: set) -> list:
        """The tasks of the next pool task, taken from the front of ``pending``: a suspect alone."""
        if pending[0]["run_id"] in isolate:
            return [pending.popleft()]
        chunk = []
        size = self.chunk_size(len(pending))
        while pending and len(chunk) < size and pending[0]["run_id"] not in isolate:
            chunk.append(pending.popleft())
        return chunk

    def map_unordered(self, case_ref: CaseRef, tasks: list[dict], more: deque | None = None):
        self._join_starter()
        self.salvaged = []
        pending = deque(tasks)
        more = deque() if more is None else more  # tasks the caller adds while these run
        inflight: dict = {}  # future -> its tasks (run_chunk)
        ready: deque = deque()  # records of finished chunks not handed back yet
        isolate: set = set()  # run ids that were in flight when a worker died
        crashes: dict = {}
        try:
            while pending or inflight or more:
                pending.extend(more)
                more.clear()
                submit_broken = self._fill_window(self._get_pool(case_ref), case_ref, pending, inflight, isolate)
                if submit_broken and not inflight:
                    self._restart()
                    continue
                done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
                broken = []
                for fut in done:
                    res = None
                    try:
                        res = fut.result()
                        recs = decode_records(spool_take(res))
                    except (BrokenProcessPool, CancelledError):
                        broken += inflight.pop(fut)
                        continue
                    except Exception as exc:  # a chunk that cannot come back or be read: recorded, not raised
                        why = str(exc) if isinstance(exc, ChunkFailed) else f"{type(exc).__name__}: {exc}"
                        recs = [failed_record(t, why, retry=True) for t in inflight[fut]]
                    ready.extend(recs)  # before the future leaves inflight: an interrupt salvages them
                    spool_discard(res)  # after: an interrupt before this reads the file again
                    for t in inflight.pop(fut):
                        isolate.discard(t["run_id"])
                while ready:
                    yield ready.popleft()
                if broken:
                    # a dead worker breaks every future still in the pool
                    broken += [t for chunk in inflight.values() for t in chunk]
                    inflight.clear()
                    self._restart()
                    requeue = []
                    for t in broken:
                        rid = t["run_id"]
                        alone = len(broken) == 1 and rid in isolate
                        crashes[rid] = crashes.get(rid, 0) + (1 if alone else 0)
                        if crashes[rid] >= self.max_isolated_crashes:
                            yield failed_record(t, f"worker process died {crashes[rid]} times while running this "
                                                   f"release alone (FMU crash?)", retry=True)
                            isolate.discard(rid)
                            continue
                        isolate.add(rid)
                        requeue.append(t)
                    pending.extendleft(reversed(requeue))
        except BaseException:
            self._stop_and_salvage(ready, inflight)
            raise

    MAX_SPAWN_FAILURES = 3  # a pool that cannot start a worker so many times in a row is given up

    def _fill_window(self, pool, case_ref: CaseRef, pending: deque, inflight: dict, isolate: set) -> bool:
        """Submit chunks until the window is full; whether the pool refused one (its tasks stay first
        in line): a worker died (BrokenProcessPool: the futures in flight fail in the wait), or the
        pool could not start its replacement (the fork server killed mid-request: EOFError), then the
        chunks in flight go back in line too and the caller starts a new pool."""
        while pending and len(inflight) < self.window:
            if pending[0]["run_id"] in isolate and inflight:
                break  # a suspect runs alone
            chunk = self._next_chunk(pending, isolate)
            try:
                fut = pool.submit(run_chunk, self.fn, case_ref, chunk, self._spool_folder())
            except BrokenProcessPool:
                pending.extendleft(reversed(chunk))
                return True
            except (OSError, EOFError) as exc:
                self._spawn_failures += 1
                why = f"the local pool could not start a worker ({type(exc).__name__}: {exc})"
                if self._spawn_failures >= self.MAX_SPAWN_FAILURES:
                    raise SimulationError(f"{why} {self._spawn_failures} times in a row; every finished release "
                                          f"is stored: run the same command again to resume") from None
                logger.warning(f"{why}: starting a new pool")
                for running in [chunk, *reversed(list(inflight.values()))]:
                    pending.extendleft(reversed(running))
                inflight.clear()
                return True
            self._spawn_failures = 0
            inflight[fut] = chunk
            if chunk[0]["run_id"] in isolate:
                break
        return False

    def _stop_and_salvage(self, ready: deque, inflight: dict) -> None:
        """Ctrl-C or the consumer gave up: let the runs in flight finish (a worker ignores SIGINT
        and finishes its chunk, at most MAX_CHUNK releases, in well under a second), keep those
        that finished in ``salvaged``, then stop the pool."""
        self._drop_pool()
        self.salvaged = list(ready)  # finished, not handed back (a chunk's later records)
        seen = {r.get("run_id") for r in self.salvaged}
        for fut in inflight:
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                try:
                    recs = decode_records(spool_take(fut.result()))
                except Exception:  # not readable: those releases run again on resume
                    continue
                self.salvaged += [r for r in recs if r.get("run_id") not in seen]

    def _spool_folder(self) -> str:
        if self._spool is None or not os.path.isdir(self._spool):
            self._spool = make_spool()
        return self._spool

    def close(self):
        self._join_starter()
        self._drop_pool()
        if self._spool is not None:  # and the files of results that never came back
            shutil.rmtree(self._spool, ignore_errors=True)
            self._spool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class DaskExecutor:
    """The same tasks on Dask distributed.  ``scheduler``: an address
    (tcp://host:8786) or an existing ``distributed.Client``."""

    def __init__(self, scheduler):
        from distributed import Client

        if isinstance(scheduler, Client):
            self.client, self._own = scheduler, False
        else:
            self.client, self._own = Client(scheduler), True
        info = self.client.scheduler_info()
        self.workers = max(1, sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()))
        self.address = self.client.scheduler.address
        self._warming: list = []  # (worker address, future) of start's tasks

    def describe(self) -> str:
        return f"Dask distributed at {self.address}, {self.workers} worker thread(s)"

    def start(self, case_ref: CaseRef, warm=None):
        """One task per worker now, pinned to it: it loads the case and its simulator (the first
        task of a fresh worker imports the whole release path, about a second) and builds
        ``warm``'s caches, while this process prepares the tasks; the releases queue behind it.
        Never raises there (_warm_worker); a worker that joins later loads the case at its first
        task."""
        for addr in self.client.scheduler_info().get("workers", {}):
            fut = self.client.submit(_warm_dask_worker, case_ref, warm, workers=[addr], allow_other_workers=False,
                                     pure=False)
            self._warming.append((addr, fut))

    NOTES_WAIT_S = 2.0  # at most, for the results of start's finished tasks (notes)

    def notes(self) -> list[str]:
        """What the user can do about the workers, from start's tasks that have finished (before
        ``close``): workers started without the project's preload import the release path at
        their first campaign and run Dask's profiler and housekeeping at their defaults.  Waits
        NOTES_WAIT_S at most (a finished task's result still comes through the scheduler, and a
        worker that stopped answering would hold it); what did not come says nothing."""
        deadline = time.monotonic() + self.NOTES_WAIT_S
        fresh = set()
        for addr, fut in self._warming:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            if not fut.done():
                continue
            try:
                r = fut.result(timeout=left)  # distributed's TimeoutError is an Exception
            except Exception:
                continue
            if isinstance(r, dict) and not r.get("preloaded"):
                fresh.add(addr)  # by address: workers on other hosts may share a pid
        if not fresh:
            return []
        return [f"{len(fresh)} Dask worker(s) were started without the project's preload: each imports the "
                f"release path at its first campaign (about 0.5 s) and runs its releases with Dask's profiler "
                f"and housekeeping at their defaults (about 5 % slower, measured); start them with "
                f"`dask worker {self.address} --nthreads 1 --preload {DASK_PRELOAD}` (studies/dask_preload.py)"]

    def chunk_size(self, n: int) -> int:
        """Releases per Dask task: a scheduler round trip costs about a release, so releases go
        in chunks, at least four per worker thread for the balance, at most MAX_CHUNK."""
        return max(1, min(self.MAX_CHUNK, math.ceil(n / (4 * self.workers))))

    MAX_CHUNK = 32

    def map_unordered(self, case_ref: CaseRef, tasks: list[dict], more: deque | None = None):
        from distributed import as_completed

        by_key: dict = {}
        futures: list = []
        waiting = 0  # releases submitted whose records are not handed back yet

        def submit(batch: list) -> list:
            # chunks sized by all the releases waiting, not by this batch alone: a group's stage 2
            # arriving mid-campaign goes in a few large tasks, the last ones in small ones
            nonlocal waiting
            size = self.chunk_size(waiting + len(batch))
            waiting += len(batch)
            new = []
            for i in range(0, len(batch), size):
                chunk = batch[i:i + size]
                fut = self.client.submit(execute_tasks, case_ref, chunk,
                                         key=f"releases-{chunk[0]['run_id']}-{len(chunk)}", pure=False)
                by_key[fut.key] = chunk
                new.append(fut)
            futures.extend(new)
            return new

        done = as_completed(submit(list(tasks)))
        self.salvaged = []
        ready: deque = deque()  # records of a finished chunk not handed back yet (its future released)
        try:
            for fut in done:
                chunk = by_key[fut.key]
                try:
                    recs = decode_records(fut.result())
                except Exception as exc:  # KilledWorker after Dask's own retries, lost data...
                    recs = [failed_record(t, f"{type(exc).__name__}: {exc}", retry=True) for t in chunk]
                ready.extend(recs)  # before the release: a released future is "cancelled" to Dask
                fut.release()
                waiting -= len(chunk)
                while ready:
                    yield ready.popleft()
                if more:  # tasks the caller added meanwhile (studies/runner.py's follow)
                    batch = list(more)
                    more.clear()
                    for f in submit(batch):
                        done.add(f)
        except BaseException:
            # the consumer stopped (Ctrl-C, a store error): what finished is kept in .salvaged,
            # the rest of a chunk handed back in part included
            self.salvaged = list(ready)
            seen = {r.get("run_id") for r in self.salvaged}
            for f in futures:
                if f.status == "finished":
                    try:
                        self.salvaged += [r for r in decode_records(f.result(timeout=1)) if r.get("run_id") not in seen]
                    except Exception:
                        pass
            self.client.cancel([f for f in futures if not f.done()])
            raise

    def close(self):
        self._warming.clear()
        if self._own:
            self.client.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def dask_executor(scheduler) -> DaskExecutor:
    """DaskExecutor at ``scheduler`` (an address, or a Client); an address where no scheduler
    answers within DASK_CONNECT_S is an InputError naming the flag."""
    if not isinstance(scheduler, str):
        return DaskExecutor(scheduler)
    import dask
    import distributed  # noqa: F401  (before the config.set below: it adds its defaults to dask's config)

    try:
        with dask.config.set({"distributed.comm.timeouts.connect": f"{DASK_CONNECT_S}s"}):
            return DaskExecutor(scheduler)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise InputError(f"--scheduler {scheduler}: no Dask scheduler answered there ({type(exc).__name__}: {exc}); "
                         f"give the address a running scheduler prints, e.g. tcp://host:8786") from None


DASK_CONNECT_S = 10


def make_executor(workers: int | None = None, scheduler=None, serial: bool = False):
    if scheduler is not None:
        return dask_executor(scheduler)
    if serial:
        return SerialExecutor()
    return LocalPoolExecutor(workers)

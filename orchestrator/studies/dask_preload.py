"""A Dask worker preload: the release path imported when the worker starts, not at its first task.

    dask worker tcp://host:8786 --nthreads 1 --preload orchestrator.studies.dask_preload
    LocalCluster(..., preload=["orchestrator.studies.dask_preload"])

A fresh Dask worker imports scipy, FCL, fmpy, pydantic and the project (about half a second of
CPU) when its first campaign task arrives, inside that campaign's time; with this preload it does
so once, when the cluster starts, as the local pool's fork server does (studies/forkserver.py).
(Dask's nanny already starts its workers with OPENBLAS/OMP/MKL_NUM_THREADS=1, what
core/threads.py sets for the local pool.)

It also turns off that worker's statistical profiler (``distributed.worker.profile``: a sample
of every thread's stack each 10 ms, for the dashboard's profile page): the 960-release campaign
on two preloaded workers took 3.83 s against 4.00 s with it (median of 4 pairs, 2026-12-15).

And it spaces out the worker's housekeeping (HOUSEKEEPING_MS): each time the event loop wakes,
it takes the interpreter's lock from the release running in the worker's thread.  Dask's
defaults wake it every 20 ms to time the loop (``tick``), every 100 ms to read the process's
memory (``memory_monitor``, which pauses or spills a worker near its memory limit) and every
500 ms for the system monitor (``monitor``, the dashboard's system page).  At 500, 500 and
2000 ms, a worker's 960 releases took 0.955 of their time (median of 10 interleaved rounds,
2-worker LocalCluster, 2026-12-15).  What changes for an operator: the memory limit is checked
every 0.5 s (a release uses a few MB), the dashboard's system page and the ``tick-duration``
metric are coarser (a tick's duration is now about 0.5 s by construction; the "event loop was
unresponsive" warning still comes after 3 s).

A worker that should keep Dask's defaults is started without the preload.  Nothing else
changes: a worker without the preload gives the same records.
"""

from __future__ import annotations

import importlib

from .forkserver import FORKSERVER_PRELOAD

for _name in FORKSERVER_PRELOAD:
    importlib.import_module(_name)


PROFILER_CALLBACKS = ("profile", "profile-cycle")  # distributed.worker.Worker's, when profiling is on


# the worker's periodic callbacks spaced out (the module docstring says why): name -> at least, ms
HOUSEKEEPING_MS = {"tick": 500, "memory_monitor": 500, "monitor": 2000}


def dask_setup(worker) -> None:
    """Dask's preload hook, run before the worker starts its periodic callbacks: drop the
    profiler's, space out the housekeeping ones (never shortened: a longer interval a
    deployment configured stays)."""
    for name in PROFILER_CALLBACKS:
        pc = worker.periodic_callbacks.pop(name, None)
        if pc is not None:
            pc.stop()
    for name, ms in HOUSEKEEPING_MS.items():
        pc = worker.periodic_callbacks.get(name)
        if pc is not None and pc.callback_time < ms:
            running = pc.is_running()
            pc.stop()
            pc.callback_time = ms
            if running:
                pc.start()

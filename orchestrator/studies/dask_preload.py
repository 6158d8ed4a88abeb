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
on two preloaded workers took 3.83 s against 4.00 s with it (median of 4 pairs, 2026-12-15).  A
worker that should keep it is started without the preload.  Nothing else changes: a worker
without the preload gives the same records.
"""

from __future__ import annotations

import importlib

from .forkserver import FORKSERVER_PRELOAD

for _name in FORKSERVER_PRELOAD:
    importlib.import_module(_name)


PROFILER_CALLBACKS = ("profile", "profile-cycle")  # distributed.worker.Worker's, when profiling is on


def dask_setup(worker) -> None:
    """Dask's preload hook, run before the worker starts its periodic callbacks: drop the
    profiler's."""
    for name in PROFILER_CALLBACKS:
        pc = worker.periodic_callbacks.pop(name, None)
        if pc is not None:
            pc.stop()

"""The local pool's fork server, started before anything heavy is imported.

With the "forkserver" start method a clean server process imports the release path once and
forks every worker from it (studies/executors.py says why).  Its import takes about half a
second; a campaign starts it first thing (cli/campaign.py ``start_fork_server_early``, before
the command line is parsed), before this process imports numpy, pandas and the case loader for
itself, so the two import at the same time on two cores.  This
module imports the standard library only, for that reason.
"""

from __future__ import annotations

import multiprocessing as mp
import os

from ..core.errors import InputError
from ..core.threads import single_threaded_numerics

# What a fork server imports once, before it forks each worker: the release path, not the FMUs
# (each worker loads them after its fork, so no FMU library is ever forked).
FORKSERVER_PRELOAD = ["orchestrator.studies.executors", "orchestrator.cosim.simulator", "orchestrator.case.loader",
                      "scipy.interpolate"]  # the last one: a worker's first release interpolates the aero tables


# Imported by the fork server alone, after the release path: its exit skips the interpreter's
# teardown (forkserver_exit.py says why); not part of FORKSERVER_PRELOAD, which Dask workers import.
FORKSERVER_EXIT = "orchestrator.studies.forkserver_exit"


def default_start_method() -> str:
    """"forkserver" where there is one (Linux, macOS): a clean server process imports the release
    path once and each worker is forked from it, so the workers do not each import scipy, FCL,
    pydantic and fmpy again; else "spawn".  ``STORESEP_START_METHOD=spawn`` (or forkserver)
    chooses."""
    chosen = os.environ.get("STORESEP_START_METHOD", "").strip()
    if chosen:
        if chosen not in ("spawn", "forkserver") or chosen not in mp.get_all_start_methods():
            raise InputError(f"STORESEP_START_METHOD={chosen!r}: allowed 'spawn' or 'forkserver' "
                             f"(this platform: {', '.join(m for m in mp.get_all_start_methods() if m != 'fork')})")
        return chosen
    return "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"


def context(start_method: str):
    """The multiprocessing context of ``start_method``, with the numeric libraries single-threaded
    for the workers (core/threads.py) and, for "forkserver", its server started with the preload
    (it imports while the caller goes on; starting it again is free)."""
    single_threaded_numerics()  # the workers inherit it
    ctx = mp.get_context(start_method)
    if start_method == "forkserver":
        from multiprocessing import forkserver

        ctx.set_forkserver_preload(FORKSERVER_PRELOAD + [FORKSERVER_EXIT])
        forkserver.ensure_running()
    return ctx

"""The fork server's quick exit: imported by the local pool's fork server only, last in its
preload (studies/forkserver.py adds it there; nothing else imports it).

The server ends when the process that started it exits.  Its normal exit then frees every module
it imported for the workers (numpy, scipy, FCL, pydantic...) one by one: about 0.07 s, measured,
during which it still holds the standard streams it inherited, so a caller reading the command's
output through a pipe (a script, CI, the benchmarks) waits for it.  The server has nothing to
write or close (each worker is its own process and ends on its own), so at its exit it flushes
the standard streams and ends at once.

Only the server's own import counts: the handler is registered when the import runs inside
``multiprocessing.forkserver.main`` (the server's preload), so an import from anywhere else (a
documentation tool, ``pytest --doctest-modules``) leaves that process's exit alone.
"""

from __future__ import annotations

import atexit
import os
import sys
from multiprocessing import forkserver


def imported_by_fork_server() -> bool:
    """Whether this import runs inside the fork server's main loop (its preload)."""
    main = forkserver.main.__code__
    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_code is main:
            return True
        frame = frame.f_back
    return False


def _exit_now() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(0)


if imported_by_fork_server():
    atexit.register(_exit_now)  # the last registered runs first

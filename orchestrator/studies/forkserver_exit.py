"""The fork server's quick exit: imported by the local pool's fork server only, last in its
preload (studies/forkserver.py adds it there; nothing else imports it).

The server ends when the process that started it exits.  Its normal exit then frees every module
it imported for the workers (numpy, scipy, FCL, pydantic...) one by one: about 0.07 s, measured,
during which it still holds the standard streams it inherited, so a caller reading the command's
output through a pipe (a script, CI, the benchmarks) waits for it.  The server has nothing to
write or close (each worker is its own process and ends on its own), so at its exit it flushes
the standard streams and ends at once.  Imported anywhere else this would skip that process's
other exit handlers: do not.
"""

from __future__ import annotations

import atexit
import os
import sys


def _exit_now() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(0)


atexit.register(_exit_now)  # the last registered runs first

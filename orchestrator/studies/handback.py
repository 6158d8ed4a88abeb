"""How a worker's records come back to the campaign: encoded as record-log lines, and from a
local pool worker through a file of the pool's spool folder (studies/executors.py runs the pool).

A pool worker's result reaches the campaign as one message on the pool's result pipe.  CPython
writes a message above 16 KiB in two writes (Connection.send_bytes: its length, then its body),
and the kernel can cut one above PIPE_BUF (4 KiB) when the pipe is full.  A worker killed
between two writes leaves half a message: the pool's manager thread waits for the rest forever
and never notices the dead worker, and the campaign hangs (the killed-worker test did, once
in the test suite and once in about 45 runs on a loaded machine; a chunk's records are ~3 KB a
release).  So the records go through a file of the pool's spool folder, and the message is the
file's name: one write of a few hundred bytes, which POSIX makes atomic on a pipe.  A worker killed at any point leaves a whole
message or none, and the pool sees its death.  The folder is <tmp>/storesep_spool_<pid>-<scope>_* of
the campaign process (core/files.py owner_tag); a process removes those of dead campaigns of its
own host and pid namespace when it makes its own.
"""

from __future__ import annotations

import os
import socket
import tempfile

from ..core.files import json_line, json_safe, owner_tag, read_json_line, remove_dead_owners
from .tasks import FORMAT_VERSION, CaseRef


def run_chunk(fn, case_ref: CaseRef, tasks: list[dict], spool: str) -> str | tuple:
    """A local pool's task: ``fn(case_ref, task)`` for each task in turn (fn: execute_task, or a
    test's stand-in); never raises.  The name of the file of ``spool`` that holds the records
    (``encode_records``, ``spool_put``), or (SPOOL_ERROR, why)."""
    try:
        return spool_put(spool, encode_records(tasks, [fn(case_ref, t) for t in tasks]))
    except Exception as exc:  # a stand-in that raises, no memory: a short answer, not a traceback
        return _spool_error(f"{type(exc).__name__}: {exc}")


SPOOL_PREFIX = "storesep_spool_"
SPOOL_ERROR = "storesep-spool-error"  # a worker's answer when its chunk has no file to show
_SPOOLED = 0


class ChunkFailed(Exception):
    """A pool task that could not hand its records back (spool_take); str: the reason."""


def _spool_error(reason: str) -> tuple:
    """(SPOOL_ERROR, reason) with the reason cut to 1000 bytes of UTF-8: with the path of the
    longest temporary folder the message stays under PIPE_BUF."""
    return (SPOOL_ERROR, reason.encode("utf-8", "replace")[:1000].decode("utf-8", "ignore"))


def make_spool(base: str | None = None) -> str:
    """A new spool folder for this process's pool in ``base`` (default: the temporary folder),
    and the stale ones of dead processes there removed."""
    base = base or tempfile.gettempdir()
    remove_dead_owners(base, SPOOL_PREFIX, pid_field=0)
    return tempfile.mkdtemp(prefix=f"{SPOOL_PREFIX}{owner_tag()}_", dir=base)


def spool_put(spool: str, blob: bytes) -> str | tuple:
    """In a worker: ``blob`` written to a new file of ``spool``; its path.  When the file cannot
    be written (a full disk), (SPOOL_ERROR, why): short too, and the campaign records the chunk's
    releases as failed, to run again (never the blob itself through the pipe: that is the
    message a kill can cut)."""
    global _SPOOLED
    _SPOOLED += 1
    path = os.path.join(spool, f"{os.getpid()}-{_SPOOLED}")
    try:
        with open(path, "wb") as f:
            f.write(blob)
    except OSError as exc:
        try:
            os.unlink(path)
        except OSError:
            pass
        return _spool_error(f"the worker could not write its records to {path}: {type(exc).__name__}: {exc}")
    return path


def spool_take(result) -> bytes:
    """In the campaign: a pool task's result as the bytes of ``encode_records``, a spooled one
    read from its file (removed by ``spool_discard`` once the records are safe, or with the
    folder); raises ChunkFailed for a worker that could not write it."""
    if isinstance(result, tuple) and result and result[0] == SPOOL_ERROR:
        raise ChunkFailed(result[1])
    if not isinstance(result, str):
        return result
    with open(result, "rb") as f:
        return f.read()


def spool_discard(result) -> None:
    if isinstance(result, str):
        try:
            os.unlink(result)
        except OSError:
            pass


def encode_records(tasks: list[dict], records: list[dict]) -> bytes:
    """A chunk's records (one per task) for the way back to the campaign: their record-log lines
    (core/files.py json_line), one bytes object.  Cheaper than pickling the dicts at both ends
    (orjson 8 us a record, the pickle of a chunk of them 21 us in the worker and 26 us in the
    parent, measured), and Dask moves and sizes a bytes object without walking it.  The values
    are the records' (floats to the bit: the log's own format).  A record no JSON can hold (a
    stand-in's set or object) becomes its task's failed record, saying so, and not the chunk's."""
    lines = []
    for task, rec in zip(tasks, records):
        try:
            lines.append(json_line(rec))
        except (TypeError, ValueError) as exc:
            lines.append(json_line(failed_record(task, f"the release's record cannot be written as JSON "
                                                       f"({type(exc).__name__}: {exc})")))
    return b"".join(lines)


def decode_records(blob) -> list[dict]:
    """The records of an ``encode_records`` chunk (a worker of the version before, which sent the
    list itself: that list)."""
    if isinstance(blob, list):
        return blob
    return [read_json_line(line) for line in blob.split(b"\n") if line]


def failed_record(task: dict, reason: str, retry: bool = False) -> dict:
    """A run that produced no result.  ``retry``: an infrastructure failure (a dead
    worker, a worker with other code): stored, but run again on resume."""
    return json_safe({"format": FORMAT_VERSION, **task, "status": "failed", "reason": reason, "summary": None,
                       "wall_time_s": 0.0, "retry": bool(retry),
                       "worker": {"host": socket.gethostname(), "pid": os.getpid()}})

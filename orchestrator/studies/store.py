"""The result store of a campaign or a study: every release's record appended to one log as it
arrives, read back on resume."""

from __future__ import annotations

import json
import math
import os
import weakref
from pathlib import Path

from ..core.errors import InputError
from ..core.files import FILE_MODE, json_line, read_json_line
from ..core.results import READABLE_VERSIONS, SCHEMA

LOG_NAME = "records.jsonl"

_VERDICTS = ("pass", "fail", "inconclusive", "error")


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def record_problem(rec: dict) -> str | None:
    """What makes a stored record unusable, or None: a record edited or damaged by hand must run
    again, not count as a verdict (a d_min of "abc" was a PASS with d_min nan).  Checks what the
    tables and verdicts read: the status, and of a completed release its summary's schema,
    verdict, d_min, closest part, collision and bracketing."""
    status = rec.get("status")
    if status == "failed":
        return None if isinstance(rec.get("reason"), str) else "a failed release without its reason"
    if status != "ok":
        return f"status {status!r} (allowed 'ok', 'failed')"
    s = rec.get("summary")
    if not isinstance(s, dict):
        return "a completed release without its summary"
    if s.get("schema") != SCHEMA or s.get("schema_version") not in READABLE_VERSIONS:
        return f"summary schema {s.get('schema')!r} version {s.get('schema_version')!r}"
    if s.get("verdict") not in _VERDICTS or s.get("pass_nominal") is not (s.get("verdict") == "pass"):
        return f"verdict {s.get('verdict')!r} with pass_nominal {s.get('pass_nominal')!r}"
    d = s.get("d_min_in")
    if not (_number(d) and math.isfinite(d)) and s.get("verdict") != "error":
        return f"d_min_in {d!r} is not a finite number"
    if not isinstance(s.get("closest_part"), str):
        return f"closest_part {s.get('closest_part')!r}"
    for key in ("collision", "bracketed"):
        if not isinstance(s.get(key), bool):
            return f"{key} {s.get(key)!r} is not true or false"
    return None


class ResultStore:
    """The records of ``<folder>/runs/records.jsonl``: one JSON object per line, appended.

    ``save`` writes a record's whole line with one ``write`` on a descriptor opened with
    O_APPEND (no temporary, no rename: a release record cost the campaign's parent about 0.7 ms of
    system time through the one-file-per-record store, more than a fifth of a release).  On a
    local file system another process appending to the same log does not interleave with it (on
    NFS appends from several hosts can: one campaign per folder).  A line cut short (the process
    killed inside the write, a full disk) does not parse and is ignored, its release runs again;
    the next write first ends that line.  A later record of a run replaces an earlier one (a
    retried infrastructure failure, a damaged line run again).  Records are not fsynced (that
    cost more than a release): after a power cut the newest ones may be missing, and they are
    run again.  A log that cannot be read or written is an InputError naming it.

    Folders written before the log (one file per record, ``runs/<id[:2]>/<id>.json``) are read
    as they are: their records count, a record of the log replaces a file's.
    """

    def __init__(self, folder):
        self.folder = Path(folder)
        self.runs = self.folder / "runs"
        self.runs.mkdir(parents=True, exist_ok=True)
        self.log = self.runs / LOG_NAME
        self._records: dict | None = None  # read at the first question
        self._fd: int | None = None
        self._finalizer = None
        self._torn = False  # a write that failed part-way: the next one ends its line first

    # -- reading ------------------------------------------------------------------------------
    def _read(self) -> dict:
        records = {}
        for p in sorted(self.runs.glob("*/*.json")):  # the one-file-per-record layout
            try:
                rec = json.loads(p.read_text())
            except (OSError, ValueError):
                continue
            if isinstance(rec, dict) and rec.get("run_id") == p.stem:
                records[p.stem] = rec
        try:
            data = self.log.read_bytes()
        except FileNotFoundError:
            data = b""
        except OSError as exc:
            raise InputError(f"{self.log}: the record log cannot be read ({exc.strerror or exc})") from None
        for line in data.split(b"\n"):
            try:
                rec = read_json_line(line)  # orjson: 4 times json.loads for a 4 kB record, a resume reads them all
            except ValueError:  # a line cut short, or the empty piece after the last newline
                continue
            if isinstance(rec, dict) and isinstance(rec.get("run_id"), str):
                records[rec["run_id"]] = rec
        return records

    def records(self) -> dict:
        """{run_id: record} of every stored run (the latest record of each)."""
        if self._records is None:
            self._records = self._read()
        return self._records

    def load(self, run_id: str) -> dict | None:
        return self.records().get(run_id)

    def stored_ids(self) -> set[str]:
        return set(self.records())

    # -- writing ------------------------------------------------------------------------------
    def _open(self) -> int:
        fd = os.open(self.log, os.O_RDWR | os.O_APPEND | os.O_CREAT, FILE_MODE)  # read: its last byte
        try:
            size = os.fstat(fd).st_size
            self._torn = bool(size) and os.pread(fd, 1, size - 1) != b"\n"  # a killed writer's line
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        self._finalizer = weakref.finalize(self, os.close, fd)
        return fd

    def save(self, record: dict) -> Path:
        """Append the record (one line); returns the log's path."""
        line = json_line(record)
        try:
            fd = self._fd if self._fd is not None else self._open()
            view = memoryview(b"\n" + line if self._torn else line)
            self._torn = True  # until the whole line is in
            while view:  # a regular file takes it in one write; the loop is for a short one
                view = view[os.write(fd, view):]
            self._torn = False
        except OSError as exc:
            raise InputError(f"{self.log}: a release record cannot be written ({exc.strerror or exc}); the "
                             f"records written so far are kept: fix this, then run the same command again to "
                             f"resume") from None
        if self._records is not None:
            self._records[record["run_id"]] = record
        return self.log

    def close(self) -> None:
        if self._finalizer is not None:
            self._finalizer()  # closes the descriptor once
            self._fd = self._finalizer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

"""The result store of a campaign or a study: every release's record appended to one log as it
arrives, read back on resume."""

from __future__ import annotations

import json
import os
import weakref
from pathlib import Path

from ..core.files import FILE_MODE, json_text

LOG_NAME = "records.jsonl"


class ResultStore:
    """The records of ``<folder>/runs/records.jsonl``: one JSON object per line, appended.

    ``save`` writes a record's whole line with one ``write`` on a descriptor opened with
    O_APPEND (no temporary, no rename: a release record cost the campaign's parent about 0.7 ms of
    system time through the one-file-per-record store, more than a fifth of a release).  Another
    process appending to the same log does not interleave with it.  A line cut short (the
    process killed inside the write) does not parse and is ignored, its release runs again; the
    next writer first ends that line.  A later record of a run replaces an earlier one (a retried
    infrastructure failure, a damaged line run again).  Records are not fsynced (that cost more
    than a release): after a power cut the newest ones may be missing, and they are run again.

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
        for line in data.split(b"\n"):
            try:
                rec = json.loads(line)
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
            if size and os.pread(fd, 1, size - 1) != b"\n":
                os.write(fd, b"\n")  # end the line a killed writer left cut short
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        self._finalizer = weakref.finalize(self, os.close, fd)
        return fd

    def save(self, record: dict) -> Path:
        """Append the record (one line); returns the log's path."""
        line = (json_text(record, indent=None) + "\n").encode("utf-8")
        fd = self._fd if self._fd is not None else self._open()
        view = memoryview(line)
        while view:  # a regular file takes it in one write; the loop is for a short one
            view = view[os.write(fd, view):]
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

"""The one way the project writes a file: atomically, with one JSON policy.

Every result file (summary, tables, reports, built FMUs) goes
through :func:`atomic_write` (a campaign's release records are lines appended to one log:
studies/store.py): the content is written to a temporary file beside
the target, flushed to disk, made readable by everyone (0644, like any other
tool's output) and renamed over the target.  A reader therefore sees the old
file or the new one, never half of one; a writer that fails leaves nothing.

JSON policy (:func:`json_safe`): NaN and infinities are written as ``null``
(strict JSON, readable by every JSON parser), numpy scalars and arrays as plain
numbers and lists, paths as strings, tuples as lists.  Kept free of heavy
imports (no pandas, no matplotlib): campaign workers use it too.  A record log's
lines (:func:`json_line`) are written by orjson: the same values, compact.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import secrets
import shutil
import socket
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import orjson

from .errors import InputError

FILE_MODE = 0o644


def read_text_file(path: str | Path, what: str) -> str:
    """The text of an input file (UTF-8), or an InputError naming the file and what is wrong:
    not found, a folder, unreadable, or not text (NUL bytes or not UTF-8, e.g. a binary file)."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: {what} not found")
    if not path.is_file():
        raise InputError(f"{path}: {what} is not a file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: {what} cannot be read ({exc.strerror})") from None
    if b"\0" in data:
        raise InputError(f"{path}: {what} is not a text file (it holds NUL bytes: a binary file?)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: {what} is not UTF-8 text (byte {exc.start}: a binary file?)") from None


def _create_temporary(path: Path, names: list) -> int:
    """Create a new, empty temporary file beside ``path`` (a dot-file, mode 0600) and return its
    descriptor.  Its name is appended to ``names`` before the file exists, so an interrupt just
    after the creation (inside os.open, before it returned; CI saw one inside tempfile.mkstemp)
    still lets the caller remove it.  The folder is made when missing."""
    made_folder = False
    for _ in range(100):
        names.append(path.parent / f".{path.name}.{secrets.token_hex(6)}")
        try:
            return os.open(names[-1], os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            names.pop()
        except FileNotFoundError:
            names.pop()
            if made_folder:
                raise  # the folder went away again: not a name clash
            path.parent.mkdir(parents=True, exist_ok=True)
            made_folder = True
    raise FileExistsError(f"{path.parent}: no free temporary name for {path.name}")


def _remove(names: list) -> None:
    for tmp in names:
        Path(tmp).unlink(missing_ok=True)


def atomic_write(path: str | Path, writer, durable: bool = True) -> Path:
    """``writer(tmp)`` writes a temporary file beside ``path``; it is fsynced and
    renamed over ``path`` only once complete, and removed if the writer fails.

    ``durable=False`` skips the fsync: the file is still complete or absent for any reader
    and after any crash of the process, but after a power cut it may be missing or
    unreadable (for files whose reader checks them and makes them again)."""
    path = Path(path)
    names: list = []
    # Everything from the creation of the temporary to the rename is inside the try: a Ctrl-C
    # (KeyboardInterrupt) or SystemExit at any point removes the temporary and leaves the target
    # as it was (the old file or none; os.replace is atomic, so never half of one).
    try:
        os.close(_create_temporary(path, names))
        tmp = names[-1]
        writer(tmp)
        if durable:
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        _remove(names)
        raise
    return path


def atomic_write_bytes(path: str | Path, data: bytes, durable: bool = True) -> Path:
    """``data`` into ``path`` as ``atomic_write`` does, written through the temporary's own
    descriptor (one open instead of two: a campaign writes one record per release)."""
    path = Path(path)
    names: list = []
    try:
        fd = _create_temporary(path, names)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            if durable:
                os.fsync(fd)
            os.fchmod(fd, FILE_MODE)
        finally:
            os.close(fd)
        os.replace(names[-1], path)
    except BaseException:
        _remove(names)
        raise
    return path


def atomic_write_text(path: str | Path, text: str, durable: bool = True) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"), durable)


def json_safe(obj):
    """NaN/inf -> None, numpy -> Python, tuples -> lists, paths -> str, dataclasses -> dicts of
    their fields in order (strict JSON).  One walk: a worker's record is made plain in one pass."""
    t = type(obj)  # the plain types first: a release record is mostly floats, strings and dicts
    if t is float:
        return obj if math.isfinite(obj) else None
    if t is str or t is int or t is bool or obj is None:
        return obj
    if t is dict:
        return {str(k): json_safe(v) for k, v in obj.items()}
    if t is list:
        return [json_safe(v) for v in obj]
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: json_safe(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [json_safe(v) for v in obj.tolist()]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def json_text(obj, indent: int | None = 2) -> str:
    """The project's JSON text for ``obj`` (see the module's JSON policy)."""
    return json.dumps(json_safe(obj), indent=indent, allow_nan=False)


# dataclasses through json_safe (its fields, then sorted as every dict), not orjson's field order
_LINE = orjson.OPT_SORT_KEYS | orjson.OPT_APPEND_NEWLINE | orjson.OPT_PASSTHROUGH_DATACLASS


def json_line(obj) -> bytes:
    """``obj`` as one line of a record log (UTF-8, sorted keys, no spaces, ending in a newline);
    ``read_json_line`` reads it back.

    orjson, not json.dumps: a campaign's parent writes every record, and a release record costs
    it about 11 us against 110 (measured on 960 records): the parent's time per record bounds
    how many workers a campaign can keep busy.  The values are those of ``json.dumps``: floats
    written shortest-round-trip (``1e-05`` as ``0.00001``), read back to the same bits by json and
    orjson alike (tests/core/test_files.py); NaN and infinities orjson writes as null itself, as
    the policy does.  A record not plain yet (numpy values, paths, non-string keys, dataclasses)
    takes the policy's walk first.  What orjson refuses even then (an integer beyond 64 bits,
    which it would also read back as a float; a string with a lone surrogate, which a path of
    non-UTF-8 bytes becomes) json writes, exactly, behind one leading space (JSON allows it):
    the mark that tells ``read_json_line`` to read that line with json too."""
    try:
        return orjson.dumps(obj, option=_LINE)
    except TypeError:
        safe = json_safe(obj)
        try:
            return orjson.dumps(safe, option=_LINE)
        except TypeError:
            return b" " + (json.dumps(safe, sort_keys=True, separators=(",", ":"), allow_nan=False) + "\n").encode()


def read_json_line(line: bytes):
    """The value of one line ``json_line`` wrote, or one json.dumps wrote (record logs of before);
    ValueError when it is neither (a line cut short, an empty one)."""
    if line[:1] == b" ":
        return json.loads(line)
    try:
        return orjson.loads(line)
    except ValueError:  # json.dumps' escape of a lone surrogate, which orjson refuses to read
        return json.loads(line)


def write_json(path: str | Path, obj, indent: int | None = 2) -> Path:
    return atomic_write_text(path, json_text(obj, indent) + ("\n" if indent is not None else ""))


def canonical_json(obj) -> str:
    """Deterministic JSON for hashing: sorted keys, no whitespace, floats by repr, NaN refused."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False, default=_plain)


def _plain(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON-serialisable: {type(o).__name__}")


def write_table(df, folder: str | Path, name: str) -> tuple[Path, Path]:
    """A table as ``<name>.parquet`` and ``<name>.csv`` in ``folder``."""
    folder = Path(folder)
    atomic_write(folder / f"{name}.parquet", lambda tmp: df.to_parquet(tmp, index=False))
    atomic_write(folder / f"{name}.csv", lambda tmp: df.to_csv(tmp, index=False))
    return folder / f"{name}.parquet", folder / f"{name}.csv"


TEMP_MARK = ".partial-"  # temporary sibling folders: ".<name>.partial-<pid>-<random>"


@contextmanager
def output_folder(path: str | Path):
    """A folder written completely or not at all.

    Yields a temporary sibling folder to write into; when the block succeeds it is made
    readable (0755), an existing folder at ``path`` is replaced, and the temporary is renamed
    to ``path``.  When the block fails (or is interrupted), the temporary is removed and an
    existing ``path`` is left as it was: a reader never sees a mix of two runs.  Leftovers
    of a killed process (``.<name>.partial-*``) are removed by :func:`remove_stale_partials`.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}{TEMP_MARK}{os.getpid()}-", dir=path.parent))
    try:
        yield tmp
        os.chmod(tmp, 0o755)
        old = None
        if path.is_dir() and not path.is_symlink():
            old = path.parent / f".{path.name}{TEMP_MARK}old-{os.getpid()}"
            os.replace(path, old)
        elif path.exists() or path.is_symlink():
            path.unlink()
        os.replace(tmp, path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


_SCOPE: list = []


def _pid_scope() -> str:
    """Where this process's pid means this process: a short hash of the host name and, on Linux,
    of the pid namespace (two containers sharing a /tmp bind mount, or two hosts sharing a
    folder, each have their own pid 1234)."""
    if not _SCOPE:
        try:
            ns = str(os.stat("/proc/self/ns/pid").st_ino)
        except OSError:
            ns = ""
        _SCOPE.append(hashlib.sha256(f"{socket.gethostname()}\0{ns}".encode()).hexdigest()[:8])
    return _SCOPE[0]


def owner_tag() -> str:
    """The owner field of a folder ``remove_dead_owners`` may remove: ``<pid>-<scope>``, this
    process's pid and where that pid is its own (``_pid_scope``)."""
    return f"{os.getpid()}-{_pid_scope()}"


def remove_dead_owners(folder: str | Path, prefix: str, pid_field: int) -> int:
    """Remove the folders ``<folder>/<prefix><fields joined by _>`` whose owner, the ``owner_tag``
    in field ``pid_field``, is no longer running (a killed process leaves its own behind); returns
    how many.  An owner of another host or pid namespace is not judged: its pid is not one this
    process can look up (a folder named with a bare pid, before the tag, is judged by it).  For
    the FMU extraction folders and the pool's spool (cosim/fmu.py, studies/handback.py)."""
    n = 0
    for p in Path(folder).glob(f"{prefix}*"):
        parts = p.name[len(prefix):].split("_")
        if len(parts) <= pid_field or not p.is_dir():
            continue
        pid, _, scope = parts[pid_field].partition("-")
        if not pid.isdigit() or (scope and scope != _pid_scope()) or process_alive(int(pid)):
            continue
        shutil.rmtree(p, ignore_errors=True)
        n += 1
    return n


def remove_stale_partials(folder: str | Path) -> int:
    """Remove the temporary folders that killed writers left in ``folder``; returns how many.
    A temporary whose writer is still alive (its pid in the name) is kept."""
    n = 0
    folder = Path(folder)
    if not folder.is_dir():
        return 0
    for p in folder.iterdir():
        if p.name.startswith(".") and TEMP_MARK in p.name and p.is_dir():
            pid = p.name.split(TEMP_MARK, 1)[1].split("-", 1)[0]  # "old-<pid>" leaves "old": stale
            if pid.isdigit() and process_alive(int(pid)):
                continue
            shutil.rmtree(p, ignore_errors=True)
            n += 1
    return n


def process_alive(pid: int) -> bool:
    """Is process ``pid`` running?  A zombie is not (a fork server's worker that has exited stays
    one until the server reaps it).  For the owners of temporaries and extraction folders, and
    for a pool worker watching its campaign."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat.rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True  # no /proc: os.kill said it exists


def replace_symlink(link: str | Path, target: str | Path) -> None:
    """Point ``link`` at ``target`` (relative to the link's folder) atomically."""
    link = Path(link)
    tmp = link.parent / f".{link.name}.link-{os.getpid()}"
    tmp.unlink(missing_ok=True)
    os.symlink(os.path.relpath(Path(target), link.parent), tmp)
    if link.is_dir() and not link.is_symlink():
        shutil.rmtree(link)
    os.replace(tmp, link)

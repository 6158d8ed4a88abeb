"""Small C helpers compiled with gcc on first use and loaded with ctypes.

The project compiles C already (its FMUs); a few hot loops (the clearance kernel,
geometry/kernel; the FMU exchange, cosim/exchange.c) are C sources in the package,
compiled here into a library named after the hash of its sources, written
atomically: concurrent campaign workers and a changed source are both safe.  The
library goes to ``$STORESEP_CACHE``'s folder (core/cache.py) when the cache is on, else
to a folder of this process; a machine without gcc gets None, and each caller keeps a
Python path that gives the same answers (its tests compare the two).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from . import cache

_LOADED: dict[tuple, ctypes.CDLL | None] = {}
_PROCESS_DIR: list[Path] = []


class CompileError(RuntimeError):
    """gcc is missing or failed."""


def _build_dir() -> Path:
    d = cache.cache_dir()
    if d is not None:
        return d / "c"
    if not _PROCESS_DIR:
        _PROCESS_DIR.append(Path(tempfile.mkdtemp(prefix="storesep_c_")))
    return _PROCESS_DIR[0]


# -ffp-contract=off: no fused multiply-adds, so a C mirror of Python arithmetic gives its bits
# (cosim/exchange.c aero_update; gcc's ISO mode already does this, clang does not)
FLAGS = ("-O3", "-shared", "-fPIC", "-std=c99", "-ffp-contract=off")


def _compile(sources, target: Path) -> None:
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        raise CompileError("no C compiler (gcc) on this machine")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=target.parent)
    os.close(fd)
    try:
        proc = subprocess.run([gcc, *FLAGS, "-o", tmp, *map(str, sources), "-lm"], capture_output=True, text=True)
        if proc.returncode != 0:
            raise CompileError(f"gcc failed on {', '.join(map(str, sources))}: {proc.stderr[-2000:]}")
        os.chmod(tmp, 0o755)
        os.replace(tmp, target)
    finally:
        Path(tmp).unlink(missing_ok=True)


def load(name: str, sources) -> ctypes.CDLL | None:
    """The library built from ``sources`` (paths of C files), compiled if needed; None without
    a compiler or when the build fails (remembered for the process)."""
    sources = tuple(Path(s) for s in sources)
    key = (name, sources)
    if key not in _LOADED:
        try:
            blob = b"".join(s.read_bytes() for s in sources) + " ".join(FLAGS).encode()
            digest = hashlib.sha256(blob).hexdigest()[:16]
            path = _build_dir() / f"{name}-{digest}.so"
            if not path.is_file():
                _compile(sources, path)
            _LOADED[key] = ctypes.CDLL(str(path))
        except (CompileError, OSError):
            _LOADED[key] = None
    return _LOADED[key]

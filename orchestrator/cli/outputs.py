"""Every command's ``--out``, checked before anything is read or simulated.

Three kinds: a folder *replaced* as a whole (``run``, ``run-tuned``, ``geometry``: the old one
is removed once the new one is complete), a folder written *into* (campaigns, studies, reports:
their stores resume there), and a *file*.  Refused, each with exit 2 and the flag named:

- an empty value;
- a replaced folder that is the current folder, one of its parents or the root (it cannot be
  renamed away), or that holds an input of the command (the case folder, an FMU, an SSV, a
  parameter file): replacing it would delete that input;
- a folder that is an existing file, a file that is an existing folder;
- a place where nothing can be created: the first existing folder on the way is tried with a
  temporary file, removed at once (``os.access`` says yes to root everywhere, /proc included).

The worker count of a local pool is bounded too: more workers than four per CPU only share the
CPUs, and a mistyped 100000 forked processes until the machine stalled.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..core.errors import InputError
from .args import ROOT

OUT_KINDS = {"run": "replaced", "run-tuned": "replaced", "geometry": "replaced", "freedrop": "into",
             "campaign": "into", "montecarlo": "into", "boundary": "into", "cts": "into", "tune": "into",
             "fmu-contract": "file", "export-ssp": "file"}
WORKERS_PER_CPU = 4


def check_command_outputs(args) -> None:
    """Refuse the command's ``--out`` and ``--workers`` as the module docstring says."""
    workers = getattr(args, "workers", None)
    if isinstance(workers, int) and workers > max_workers():
        raise InputError(f"--workers {workers}: allowed 1 to {max_workers()} ({WORKERS_PER_CPU} per CPU of this "
                         f"machine; more workers only share the CPUs)")
    kind = OUT_KINDS.get(getattr(args, "command", None))
    out = getattr(args, "out", None)
    if kind is None or out is None:
        return
    if not str(out).strip():
        raise InputError("--out '': give a folder" if kind != "file" else "--out '': give a file")
    if kind == "file":
        check_file_out(out)
        return
    path = Path(out).expanduser().absolute()
    if path.exists() and not path.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder; give a folder")
    if kind == "replaced":
        _refuse_replacing_inputs(args, out, path)
    # a replaced folder is made beside it and renamed: its parent must take files
    _writable(out, path if kind == "into" and path.is_dir() else path.parent)


def check_file_out(value, flag: str = "--out") -> Path:
    """A file a command will write (``--out FILE``, superpose's ``--json``): not a folder, and
    somewhere a file can be made (module docstring); its absolute path."""
    path = Path(value).expanduser().absolute()
    if path.is_dir():
        raise InputError(f"{flag} {value}: is a folder; give a file")
    _writable(value, path.parent, flag)
    return path


def max_workers() -> int:
    return WORKERS_PER_CPU * max(1, os.cpu_count() or 1)


def _refuse_replacing_inputs(args, out, path: Path) -> None:
    real = Path(os.path.realpath(path))
    cwd = Path(os.path.realpath(os.getcwd()))
    if real == cwd or real in cwd.parents or real.parent == real:
        raise InputError(f"--out {out}: is the current folder, one of its parents or the root; the run folder "
                         f"is replaced as a whole: give a folder of its own")
    for flag, given in _input_paths(args):
        inside = Path(os.path.realpath(given))
        if inside == real or real in inside.parents:
            raise InputError(f"--out {out}: holds {flag} {given}; the run folder is replaced as a whole, which "
                             f"would delete it: give a folder that holds no input")


def _input_paths(args):
    """(flag, path) of every argument naming an existing file or folder (``ROLE=FILE`` values too),
    and the project's built FMUs, which a case's ``project:`` FMUs name."""
    yield "the project's FMUs", str(ROOT / "fmus")
    for name, value in vars(args).items():
        if name in ("out", "func", "command"):
            continue
        for v in value if isinstance(value, (list, tuple)) else [value]:
            if not isinstance(v, (str, Path)) or not str(v):
                continue
            flag = name if name == "case" else "--" + name.replace("_", "-")
            for candidate in (str(v), str(v).split("=", 1)[-1]):
                if os.path.exists(candidate):
                    yield flag, candidate
                    break


def _writable(out, folder: Path, flag: str = "--out") -> None:
    """A temporary file made and removed in the first existing folder from ``folder`` up."""
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        raise InputError(f"{flag} {out}: cannot be written ({folder} is not a folder)")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".storesep-check-", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise InputError(f"{flag} {out}: cannot be written ({folder}: {exc.strerror or exc})") from None

"""Helpers the bad-input tests share (importable: tests/conftest.py puts this folder on sys.path).

Every class of bad input through the command line must end with exit 2, one line that names the
file (and line or field) or the flag and what is allowed, no traceback, and nothing written."""

from __future__ import annotations

import shutil
from pathlib import Path

from orchestrator.cli.main import main

ROOT = Path(__file__).resolve().parent.parent
SPICE = ROOT / "cases" / "f16_spice"


def copy_spice(tmp_path: Path) -> Path:
    """A copy of the SPICE case to damage (its CTS and flight-test data left out)."""
    dst = tmp_path / "case"
    shutil.copytree(SPICE, dst, ignore=shutil.ignore_patterns("cts", "flight_test"))
    return dst


def edit(path: Path, old: str, new: str) -> None:
    """Replace the first ``old`` of a text file by ``new`` (``old`` must be there)."""
    text = path.read_text()
    assert old in text, (old, path)
    path.write_text(text.replace(old, new, 1))


def refused(capsys, argv, *expect, code: int = 2) -> str:
    """``main(argv)`` gives ``code`` with no traceback and every ``expect`` in its standard error."""
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == code, err
    assert "Traceback" not in err
    for e in expect:
        assert e in err, err
    return err


def refused_leaving_nothing(capsys, argv, out: Path, *expect) -> None:
    """``refused`` with ``--out out``, in one line starting "error: ", and no folder (or temporary
    beside it) left."""
    err = refused(capsys, [*argv, "--out", str(out)], *expect)
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert not out.exists(), sorted(out.rglob("*"))
    assert not list(out.parent.glob(f".{out.name}*")), "a temporary beside the output folder"

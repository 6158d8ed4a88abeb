"""Inputs that used to give a verdict they had no right to, or that destroyed what they were
given: refused with exit 2, the file and field (or the flag) and what is allowed named, nothing
written."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from orchestrator.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
SPICE = ROOT / "cases" / "f16_spice"


@pytest.fixture()
def case(tmp_path):
    dst = tmp_path / "case"
    shutil.copytree(SPICE, dst, ignore=shutil.ignore_patterns("cts", "flight_test"))
    return dst


def _edit(path: Path, old: str, new: str):
    text = path.read_text()
    assert old in text, (old, path)
    path.write_text(text.replace(old, new, 1))


def _refused(capsys, argv, *expect, code=2):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == code, err
    assert "Traceback" not in err
    for e in expect:
        assert e in err, err
    return err


def test_a_clear_distance_inside_the_stores_swing_is_refused(case, tmp_path, capsys, fmu_paths):
    """0.1 m: the store, still beside its pylon after the stroke, was "clear" at once, and the
    release of S2 passed at 4.6 in where it reaches 2.4 in (a FAIL) at 0.17 s."""
    _edit(case / "case.toml", "clear_distance_m = 2.0", "clear_distance_m = 0.1")
    out = tmp_path / "out"
    _refused(capsys, ["run", str(case), "--span", "S2", "--t-end", "0.3", "--out", str(out), "--no-report"],
             "case.toml: field 'simulation.clear_distance_m'", "swing radius", "allowed >= 1.8")
    assert not out.exists()
    assert main(["run", str(SPICE), "--span", "S2", "--t-end", "0.3", "--out", str(tmp_path / "ok"),
                 "--no-report", "-qq"]) == 1  # the case's own 2.0 m: its FAIL

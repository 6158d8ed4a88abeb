"""Bad geometry input through the command line: exit 2, one line naming the file (geometry.toml
or the STL file), the field and what is allowed, no traceback, nothing written."""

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


def _refused(capsys, case, tmp_path, *expect):
    out = tmp_path / "out"
    rc = main(["run", str(case), "--t-end", "0.3", "--out", str(out), "--no-report"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for e in expect:
        assert e in err, err
    assert not out.exists()
    return err


@pytest.mark.parametrize("cg", ["100", "4.0", "3.28"])
def test_a_cg_outside_the_store_body_is_refused(case, tmp_path, capsys, fmu_paths, cg):
    """The body is 0.95 + 1.60 + 0.73 = 3.28 m long; a CG at 100 m gave a PASS at 3690 in."""
    _edit(case / "geometry.toml", "cg_station = 1.55 ", f"cg_station = {cg} ")
    _refused(capsys, case, tmp_path, "geometry.toml: field 'store.cg_station'", f"{float(cg):g}:",
             "allowed > 0 and < 3.28 m")


def test_a_surface_error_too_fine_to_build_is_refused(case, tmp_path, capsys, fmu_paths):
    """1e-12 m grew the process to 24 GB (facets and profile points grow as 1/sqrt of it); 5e-6 m
    here, just below the bound (the code before it built and ran that in ~15 s)."""
    _edit(case / "geometry.toml", "max_surface_error = 0.00025", "max_surface_error = 5e-6")
    out = tmp_path / "out"
    rc = main(["run", str(case), "--t-end", "0.3", "--out", str(out), "--no-report"])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err and not out.exists(), err
    assert "geometry.toml: invalid geometry description" in err, err
    assert "field 'max_surface_error': Input should be greater than or equal to 0.00001; allowed >= 1e-05 and " \
           "<= 0.001 (got 5e-06)" in err, err


def test_a_geometry_nan_is_no_number(case, tmp_path, capsys, fmu_paths):
    _edit(case / "geometry.toml", "cg_station = 1.55 ", "cg_station = nan ")
    out = tmp_path / "out"
    assert main(["run", str(case), "--t-end", "0.3", "--out", str(out), "--no-report"]) == 2
    err = capsys.readouterr().err
    assert "field 'store.cg_station': must be a finite number, allowed > 0 (got nan)" in err, err

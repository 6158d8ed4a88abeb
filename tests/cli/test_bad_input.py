"""Every class of bad input, through the command line: exit code 2, one line that names the file
(and line or field) or the flag and what is allowed, no traceback, nothing written."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from orchestrator.cli.main import main

from support import ROOT
from support import edit as _edit
from support import refused as _refused



def _run(case, out, *extra):
    return ["run", str(case), "--out", str(out), "--no-report", *extra]


@pytest.mark.parametrize("content, expect", [
    ("# only a comment\n", "the ejector curve is empty"),
    ("extension_m,F_fwd_N,F_aft_N\n0,1,1\n0.01,1,1,1\n", "line 3: 4 fields, the header has 3"),
    ("extension_m,F_fwd_N,F_aft_N\n" + "".join(f"{i * 0.015},0,0\n" for i in range(8)), "never pushes"),
])
def test_bad_ejector_curves(case, tmp_path, capsys, fmu_paths, content, expect):
    (case / "ejector_curve.csv").write_text(content)
    out = tmp_path / "out"
    _refused(capsys, _run(case, out), "ejector_curve.csv", expect)
    assert not out.exists()


@pytest.mark.parametrize("name", ["ejector_curve.csv", "case.toml", "aero/carriage_tank_S0_X4.csv", "geometry.toml"])
def test_binary_files_are_named(case, tmp_path, capsys, fmu_paths, name):
    (case / name).write_bytes(bytes(range(256)) * 4)
    out = tmp_path / "out"
    _refused(capsys, _run(case, out), name, "not a text file")
    assert not out.exists()


@pytest.mark.parametrize("old, new, field", [
    ('curve = "ejector_curve.csv"', 'curve = "../ejector_curve.csv"', "ejector.curve"),
    ('carriage = "aero/carriage_{configuration}_{span}_{canards}.csv"',
     'carriage = "/tmp/carriage_{configuration}_{span}_{canards}.csv"', "aero.carriage"),
    ('file = "geometry.toml"', 'file = "../../geometry.toml"', "geometry.file"),
])
def test_paths_that_leave_the_case_are_refused_unless_allowed(case, tmp_path, capsys, fmu_paths, old, new, field):
    shutil.copy(case / "ejector_curve.csv", case.parent / "ejector_curve.csv")
    _edit(case / "case.toml", old, new)
    out = tmp_path / "out"
    _refused(capsys, _run(case, out), f"field '{field}'", "points outside the case folder", "allow_external_paths")
    assert not out.exists()
    if field == "ejector.curve":  # the documented opt-in
        _edit(case / "case.toml", 'name = "F-16', 'allow_external_paths = true\nname = "F-16')
        assert main(_run(case, out)) == 0


def test_fmu_without_a_binary_for_this_platform(case, tmp_path, capsys, fmu_paths):
    bad = tmp_path / "NoBinary.fmu"
    with zipfile.ZipFile(fmu_paths["ejector"]) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item))
    before = set(Path("/tmp").glob("storesep_fmu_*"))
    out = tmp_path / "out"
    _refused(capsys, _run(case, out, "--ejector-fmu", str(bad)), "NoBinary.fmu", "no binary for this platform",
             "linux64")
    assert not out.exists() and set(Path("/tmp").glob("storesep_fmu_*")) <= before  # no extraction folder left


def test_fmu_whose_library_does_not_load(case, tmp_path, capsys, fmu_paths):
    bad = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(fmu_paths["ejector"]) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = b"not an ELF file" if item.filename.endswith(".so") else src.read(item)
            dst.writestr(item, data)
    out = tmp_path / "out"
    _refused(capsys, _run(case, out, "--ejector-fmu", str(bad)), "Broken.fmu", "cannot be loaded on this machine")
    assert not out.exists()


def test_out_that_is_a_file_or_not_writable_is_refused_before_simulating(case, tmp_path, capsys, fmu_paths):
    f = tmp_path / "a_file"
    f.write_text("x")
    _refused(capsys, _run(case, f), "--out", "exists and is not a folder")
    assert f.read_text() == "x"
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.geteuid() != 0:  # root writes anywhere: only the file case applies then
            _refused(capsys, _run(case, locked / "run"), "cannot be written")
    finally:
        locked.chmod(0o700)
    _refused(capsys, _run(case, f / "sub"), "--out", "cannot be written")


def test_a_substep_that_silently_loses_accuracy_is_refused(case, tmp_path, capsys, fmu_paths):
    _edit(case / "case.toml", "ejector_max_substep_s = 0.00005", "ejector_max_substep_s = 0.001")
    out = tmp_path / "out"
    _refused(capsys, _run(case, out), "simulation.ejector_max_substep_s", "tau_travel", "lose impulse")
    assert not out.exists()


def test_a_mounting_incidence_is_refused(case, tmp_path, capsys, fmu_paths):
    _edit(case / "case.toml", "incidence_deg = 0.0", "incidence_deg = 2.0")
    _refused(capsys, _run(case, tmp_path / "out"), "aero.incidence_deg", "mounting incidence")


@pytest.mark.parametrize("t_end", ["0", "-1", "20"])
def test_non_positive_or_too_long_durations_are_usage_errors(case, tmp_path, capsys, fmu_paths, t_end):
    out = tmp_path / "out"
    _refused(capsys, _run(case, out, "--t-end", t_end), f"--t-end {float(t_end):g}", "must be > 0 s")
    assert not out.exists()


def test_flag_values_outside_the_data_blame_the_flag(case, tmp_path, capsys, fmu_paths):
    _refused(capsys, _run(case, tmp_path / "o", "--mach", "2.0"),
             "--mach 2: outside the aerodynamic data [0.6, 1.2]")
    _refused(capsys, _run(case, tmp_path / "o", "--load-factor", "9"), "--load-factor 9", "outside the carriage data")
    _refused(capsys, _run(case, tmp_path / "o", "--delta", "Cz=0.1"), "--delta", "unknown coefficient")


def test_no_traceback_from_a_fresh_process(case, tmp_path):
    """The same from a shell: python -m orchestrator with a binary case file."""
    (case / "case.toml").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    p = subprocess.run([sys.executable, "-m", "orchestrator", "run", str(case), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 2 and "Traceback" not in p.stderr and "case.toml" in p.stderr, p.stderr

"""montecarlo, boundary: bad input is refused before the output folder is made (exit 2,
the file or flag named, no traceback, no folder left, an existing folder left as it was); a study
whose releases could not be completed exits 3 and claims nothing it does not know."""

from __future__ import annotations


import pytest

from orchestrator.cli.main import main

from support import SPICE, edit
from support import refused_leaving_nothing as _refused

MONTECARLO = ["montecarlo", str(SPICE), "--samples", "8", "--sobol", "0", "--no-oat", "--t-end", "0.3", "--no-report",
              "--no-progress", "--serial"]
BOUNDARY = ["boundary", str(SPICE), "--configuration", "tank", "--span", "S2", "--t-end", "0.3", "--no-report",
            "--no-progress", "--serial", "--max-points", "6", "--initial", "4", "--batch", "2"]


@pytest.mark.parametrize("extra, expect", [
    (["--shift", "foo=1"], "--shift: ['foo'] not among the tolerances"),
    (["--shift", "aero_delta_Cl=nan"], "--shift 'aero_delta_Cl=nan': allowed a finite number"),
    (["--shift", "aero_delta_Cl=1e9"], "--shift aero_delta_Cl=1e+09: moves its distribution's centre to 1e+09, "
                                       "outside [-5, 5]"),
    (["--shift", "ejection_efficiency=5"], "outside [0.3, 1]"),
    (["--seed", "-1"], "--seed -1: allowed an integer in [0, 4294967295]"),
    (["--tolerances", "/nonexist.toml"], "/nonexist.toml: tolerances file not found"),
    (["--t-end", "-1"], "--t-end -1"),
])
def test_montecarlo_bad_input_leaves_no_folder(tmp_path, capsys, extra, expect):
    _refused(capsys, [*MONTECARLO, *extra], tmp_path / "m", expect)


@pytest.mark.parametrize("old, new, content, expect", [
    ("sigma = 0.06\n", "sigma = -0.06\n", None, "field 'parameters.aero_delta_Cl.sigma'"),
    (None, None, b"\xe9\xe9", "tolerances file is not UTF-8 text"),
])
def test_montecarlo_bad_tolerance_files_leave_no_folder(tmp_path, capsys, old, new, content, expect):
    p = tmp_path / "tol.toml"
    if content is not None:
        p.write_bytes(content)
    else:
        text = (SPICE / "tolerances.toml").read_text()
        assert text.count(old) == 1
        p.write_text(text.replace(old, new))
    _refused(capsys, [*MONTECARLO, "--tolerances", str(p)], tmp_path / "m", str(p), expect)


@pytest.mark.parametrize("extra, expect", [
    (["--mach-range", "1.0", "0.8"], "--mach-range: LOW must be below HIGH"),
    (["--mach-range", "nan", "1.0"], "--mach-range: LOW must be below HIGH"),
    (["--mach-range", "0.9", "0.9"], "--mach-range: LOW must be below HIGH"),
    (["--mach-range", "0.1", "3.0"], "--mach-range 0.1 3: allowed within the aerodynamic data [0.6, 1.2]"),
    (["--altitude-range", "0", "1e9"], "--altitude-range 0 1e+09: allowed within [-1000, 60000] ft"),
    (["--mach-range", "0.8", "1.0", "--seed", "-1"], "--seed -1: allowed an integer in [0, 4294967295]"),
    (["--criterion", "sensitivity", "--tolerances", "/nonexist.csv"], "/nonexist.csv"),
])
def test_boundary_bad_input_leaves_no_folder(tmp_path, capsys, extra, expect):
    _refused(capsys, [*BOUNDARY, *extra], tmp_path / "b", expect)


def test_a_montecarlo_whose_releases_all_failed_exits_3(tmp_path, capsys):
    """sigma 1e6 for the C_l delta: every sample outside the +-5 a condition allows (it exited 0)."""
    text = (SPICE / "tolerances.toml").read_text()
    p = tmp_path / "tol.toml"
    p.write_text(text.replace("sigma = 0.06\n", "sigma = 1e6\n"))
    out = tmp_path / "m"
    assert main([*MONTECARLO, "--samples", "2", "--tolerances", str(p), "--out", str(out)]) == 3
    cap = capsys.readouterr()
    assert "2 release(s) could not be completed" in cap.out and "delta for Cl must be" in cap.out
    assert (out / "montecarlo.json").is_file()


def test_a_boundary_whose_releases_failed_exits_3_and_is_not_converged(tmp_path, capsys, monkeypatch):
    """Releases that all fail are d_min = 0 everywhere: "no boundary in the domain", converged, exit 0
    before; the boundary is not known there."""
    import json

    from orchestrator.studies import executors
    from orchestrator.studies.handback import failed_record

    monkeypatch.setattr(executors, "execute_task", lambda ref, task: failed_record(task, "FMU error: boom"))
    out = tmp_path / "b"
    assert main([*BOUNDARY, "--mach-range", "0.8", "1.0", "--out", str(out)]) == 3
    cap = capsys.readouterr()
    assert "could not be completed" in cap.out and "FMU error: boom" in cap.out
    m = json.loads((out / "boundary.json").read_text())
    assert m["converged"] is False and "could not be completed" in m["stop_reason"]
    assert sum(m["releases_not_completed"].values()) == m["n_releases"] > 0


def test_a_boundary_domain_from_an_envelope_outside_the_aero_data_is_refused(case, tmp_path, capsys):
    """Without --mach-range the domain is the case's [envelope]: checked against the aerodynamic
    data as a given range is (an envelope to Mach 1.5 made a study of failed releases)."""
    edit(case / "case.toml", "mach = [0.8, 0.9, 0.95]", "mach = [0.8, 0.9, 1.5]")
    _refused(capsys, [BOUNDARY[0], str(case), *BOUNDARY[2:]], tmp_path / "b", "field 'envelope.mach'",
             "allowed within the aerodynamic data [0.6, 1.2]")

"""Fields of case.toml that were accepted and then failed, misled or ran away, through the command
line: exit 2, one line naming the file and the field (or the flag) and what is allowed, no
traceback, nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.cli.main import main




def _set(path: Path, key: str, value: str):
    """Replace the line ``key = ...`` of a TOML file."""
    lines = path.read_text().splitlines()
    hits = [i for i, line in enumerate(lines) if line.split("=")[0].strip() == key]
    assert len(hits) == 1, (key, path)
    lines[hits[0]] = f"{key} = {value}"
    path.write_text("\n".join(lines) + "\n")


def _refused(capsys, case, tmp_path, *expect, flags=()):
    out = tmp_path / "out"
    rc = main(["run", str(case), "--t-end", "0.3", "--out", str(out), "--no-report", *flags])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for e in expect:
        assert e in err, err
    assert not out.exists()
    return err


ALLOWED = "allowed {configuration}, {span}, {canards}, {wing}"


@pytest.mark.parametrize("key, template, expect", [
    ("carriage", '"aero/carriage_{configuration}_{bogus}.csv"', f"unknown placeholder {{bogus}}; {ALLOWED}"),
    ("carriage", '"aero/carriage_{configuration}_{span.x}.csv"', f"unknown placeholder {{span.x}}; {ALLOWED}"),
    ("carriage", '"aero/carriage_{configuration}_{span"', "not a valid path template (expected '}' before end"),
    ("freestream", '"aero/freestream_{0}.csv"', f"unknown placeholder {{0}}; {ALLOWED}"),
    ("freestream", '"aero/freestream_{span!r}.csv"', f"unknown placeholder {{span!r}}; {ALLOWED}"),
])
def test_bad_aero_table_placeholders(case, tmp_path, capsys, fmu_paths, key, template, expect):
    _set(case / "case.toml", key, template)
    _refused(capsys, case, tmp_path, "case.toml: field 'aero." + key + "'", expect)


@pytest.mark.parametrize("key, value, expect", [
    ("mass_kg", "nan", "field 'store.mass_kg': must be a finite number, allowed > 0 and <= 20000"),
    ("mass_kg", "inf", "field 'store.mass_kg': must be a finite number, allowed > 0 and <= 20000"),
    ("mass_kg", "30000.0", "field 'store.mass_kg': Input should be less than or equal to 20000; allowed > 0 and <= 20000"),
    ("Ixy_kgm2", "nan", "field 'store.Ixy_kgm2': must be a finite number"),  # unbounded: NaN passed every check
    ("mach", "nan", "field 'nominal.mach': must be a finite number, allowed > 0.05 and < 3"),
    ("allow_external_paths", '"yes"', "field 'case.allow_external_paths': allowed true or false"),
    ("allow_external_paths", "1", "field 'case.allow_external_paths': allowed true or false"),
])
def test_non_numbers_and_non_booleans_are_named_with_the_whole_range(case, tmp_path, capsys, fmu_paths, key, value,
                                                                    expect):
    if key == "allow_external_paths":
        _edit_first(case / "case.toml", "[case]\n", f"[case]\n{key} = {value}\n")
    elif key == "mach":  # [nominal]'s (the envelope has a list)
        _edit_first(case / "case.toml", "mach = 0.95\n", f"mach = {value}\n")
    else:
        _set(case / "case.toml", key, value)
    _refused(capsys, case, tmp_path, "case.toml: ", expect)


@pytest.mark.parametrize("flag, value, expect", [
    ("--mach", "nan", "--mach nan: must be a finite number, allowed > 0.05 and < 3"),
    ("--load-factor", "inf", "--load-factor inf: must be a finite number, allowed >= 0 and <= 9"),
    ("--mach", "5", "--mach 5.0: Input should be less than 3; allowed > 0.05 and < 3"),
])
def test_flags_that_are_no_number_or_out_of_range_give_the_whole_range(case, tmp_path, capsys, fmu_paths, flag,
                                                                       value, expect):
    _refused(capsys, case, tmp_path, expect, flags=(flag, value))


def _edit_first(path: Path, old: str, new: str):
    text = path.read_text()
    assert old in text, (old, path)
    path.write_text(text.replace(old, new, 1))


@pytest.mark.parametrize("key, value, expect", [
    ("store_max_substep_s", "1e-7", "allowed >= 1e-06 and <= 0.01 (got 1e-07)"),
    ("ejector_max_substep_s", "5e-7", "allowed >= 1e-06 and <= 0.001 (got 5e-07)"),
    ("step_stroke_s", "2e-5", "allowed >= 5e-05 and <= 0.01 (got 2e-05)"),
    ("step_free_s", "5e-5", "allowed >= 0.0001 and <= 0.05 (got 5e-05)"),
])
def test_steps_too_short_to_finish_are_refused(case, tmp_path, capsys, fmu_paths, key, value, expect):
    """store_max_substep_s = 1e-12 ran for hours (1e12 RK4 substeps per simulated second); values
    just below the bounds here (the code before the bounds simulates them in seconds)."""
    _set(case / "case.toml", key, value)
    _refused(capsys, case, tmp_path, f"case.toml: field 'simulation.{key}'", expect)

"""Flag values outside their range are refused (exit 2, the flag and the range named, no traceback,
nothing written), never silently replaced by another value."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
SPICE = str(ROOT / "cases" / "f16_spice")
TUNING = str(ROOT / "cases" / "f16_spice" / "flight_test" / "tuning.toml")


def _refused(capsys, argv, *expect):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err
    for e in expect:
        assert e in err, err


@pytest.mark.parametrize("k", ["0", "-2"])
def test_campaign_problematic_per_group_below_one_is_refused(tmp_path, capsys, k):
    out = tmp_path / "c"
    _refused(capsys, ["campaign", SPICE, "--problematic-per-group", k, "--serial", "--no-report", "--no-progress",
                      "--env-mach", "0.95", "--env-altitude-ft", "8000", "--env-configurations", "tank",
                      "--env-spans", "S0", "--until", "envelope", "--t-end", "0.3", "--out", str(out)],
             f"--problematic-per-group {k}", "allowed an integer >= 1")
    assert not out.exists()


def test_campaign_negative_histories_are_refused(tmp_path, capsys):
    out = tmp_path / "c"
    _refused(capsys, ["campaign", SPICE, "--histories", "-1", "--serial", "--no-progress", "--env-mach", "0.95",
                      "--env-altitude-ft", "8000", "--until", "envelope", "--out", str(out)],
             "--histories -1", "allowed an integer >= 0")
    assert not out.exists()


@pytest.mark.parametrize("n", ["0", "-4", "2001"])
def test_tune_max_evaluations_outside_its_range_is_refused(tmp_path, capsys, fmu_paths, n):
    out = tmp_path / "tu"
    _refused(capsys, ["tune", SPICE, "--spec", TUNING, "--max-evaluations", n, "--no-progress", "--out", str(out)],
             f"--max-evaluations {n}", "allowed an integer in [1, 2000]")
    assert not out.exists()


@pytest.mark.parametrize("flag, value, expect", [
    ("--alpha", "1e9", "--alpha 1e+09: allowed [-10, 25] deg"),
    ("--alpha", "nan", "--alpha nan: allowed [-10, 25] deg"),
    ("--load-factor", "nan", "--load-factor nan: allowed [0, 9] g"),
    ("--load-factor", "-1", "--load-factor -1: allowed [0, 9] g"),
])
def test_freedrop_uses_the_bounds_of_run(tmp_path, capsys, fmu_paths, flag, value, expect):
    out = tmp_path / "fd"
    _refused(capsys, ["freedrop", "--fmu", str(fmu_paths["store"]), flag, value, "--t-end", "0.05",
                      "--out", str(out)], expect)
    assert not out.exists()
    # the same values are refused by run (its flags, the same range)
    _refused(capsys, ["run", SPICE, flag, value, "--out", str(out), "--no-report"], flag)

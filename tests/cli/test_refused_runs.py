"""Inputs that used to give a verdict they had no right to, or that destroyed what they were
given: refused with exit 2, the file and field (or the flag) and what is allowed named, nothing
written."""

from __future__ import annotations

import shutil

import pytest

from orchestrator.cli.main import main

from support import ROOT, SPICE
from support import edit as _edit
from support import refused as _refused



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


def test_a_run_folder_that_holds_the_case_or_an_fmu_is_refused(case, tmp_path, capsys, fmu_paths, monkeypatch):
    """The run folder is replaced as a whole: with the case inside it, the case was deleted."""
    before = sorted(p.name for p in case.iterdir())
    _refused(capsys, ["run", str(case), "--t-end", "0.3", "--out", str(case), "--no-report"],
             f"--out {case}: holds case {case}", "would delete it")
    _refused(capsys, ["run", str(case), "--t-end", "0.3", "--out", str(tmp_path), "--no-report"], "holds case")
    fmu = tmp_path / "mine" / "Store6DOF.fmu"
    fmu.parent.mkdir()
    shutil.copy(fmu_paths["store"], fmu)
    _refused(capsys, ["run", str(case), "--t-end", "0.3", "--store-fmu", str(fmu), "--out", str(fmu.parent),
                      "--no-report"], "holds --store-fmu")
    _refused(capsys, ["run", str(case), "--t-end", "0.3", "--out", str(ROOT / "fmus"), "--no-report"],
             "holds the project's FMUs")
    assert sorted(p.name for p in case.iterdir()) == before and fmu.is_file()
    assert main(["run", str(case), "--t-end", "0.3", "--out", str(case / "runs" / "one"), "--no-report", "-qq"]) == 0


@pytest.mark.parametrize("out, expect", [("", "--out '': give a folder"), (".", "is the current folder"),
                                         ("/", "the root"), ("/proc/storesep-x", "cannot be written")])
def test_a_run_folder_that_cannot_be_replaced_is_refused_before_simulating(case, tmp_path, capsys, monkeypatch,
                                                                          out, expect):
    monkeypatch.chdir(tmp_path)
    _refused(capsys, ["run", str(case), "--t-end", "0.3", "--out", out, "--no-report"], expect)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case"]


def test_every_command_refuses_an_out_of_the_wrong_kind(tmp_path, capsys):
    """A folder where a file is wanted, a file where a folder is, a place nothing can be made in:
    exit 2 before anything runs (these were tracebacks after the work, or half-written folders)."""
    afile = tmp_path / "afile"
    afile.write_text("hello")
    cts = SPICE / "cts"
    folder_commands = [["campaign", "--until", "envelope"], ["montecarlo", "--samples", "8"],
                       ["boundary", "--configuration", "tank", "--span", "S2"], ["freedrop"],
                       ["cts", "--trajectory", str(cts / "cts_tank_S1_M095_8000ft.csv"), "--carriage",
                        str(cts / "carriage_cts_tank_S1_X4.csv")],
                       ["tune", "--spec", str(SPICE / "flight_test" / "tuning.toml")], ["geometry"]]
    for cmd in folder_commands:
        _refused(capsys, [*cmd, "--out", str(afile)], f"--out {afile}: exists and is not a folder")
        _refused(capsys, [*cmd, "--out", "/proc/storesep-x/y"], "--out /proc/storesep-x/y: cannot be written")
    for cmd in (["export-ssp"], ["fmu-contract"]):
        _refused(capsys, [*cmd, "--out", str(tmp_path)], f"--out {tmp_path}: is a folder; give a file")
        _refused(capsys, [*cmd, "--out", "/proc/storesep-x.ssp"], "cannot be written")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"] and afile.read_text() == "hello"


def test_a_worker_count_beyond_four_per_cpu_is_refused(tmp_path, capsys):
    """--workers 100000 forked processes until the machine stalled (a campaign of one release)."""
    import os

    n = 4 * (os.cpu_count() or 1)
    for cmd in (["campaign"], ["montecarlo"], ["boundary", "--configuration", "tank", "--span", "S2"]):
        _refused(capsys, [*cmd, "--workers", str(n + 1), "--out", str(tmp_path / "o")],
                 f"--workers {n + 1}: allowed 1 to {n}")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("damage", ["d_min_in", "summary"])
def test_a_damaged_stored_record_runs_again_on_resume(tmp_path, capsys, fmu_paths, damage):
    """A record edited by hand (its d_min "abc") was reused as a PASS with d_min nan; one cut to
    its status counted as not completed for ever.  Both run again, with a warning naming the log."""
    import json

    out = tmp_path / "c"
    argv = ["campaign", str(SPICE), "--env-mach", "0.95", "--env-altitude-ft", "8000", "--env-configurations",
            "tank", "--env-spans", "S0", "--until", "envelope", "--t-end", "0.3", "--serial", "--no-report",
            "--no-progress", "--out", str(out)]
    assert main(argv) == 0
    first = capsys.readouterr().out
    log = out / "runs" / "records.jsonl"
    lines = log.read_text().splitlines()
    rec = json.loads(lines[0])
    if damage == "d_min_in":
        rec["summary"]["d_min_in"] = "abc"
    else:
        rec = {"run_id": rec["run_id"], "status": "ok"}
    log.write_text("\n".join([json.dumps(rec), *lines[1:]]) + "\n")
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "1 run now" in captured.out and "is damaged" in captured.err and str(log) in captured.err
    assert first.split("campaign table")[0].split("from the store):")[1] == \
        captured.out.split("campaign table")[0].split("from the store):")[1]  # the same verdict counts


def test_a_bad_condition_names_where_it_came_from_not_case_toml(tmp_path, capsys, fmu_paths):
    """A CTS file's '# condition:' line with Mach 5 was blamed on case.toml; a release task's bad
    condition named case.toml and its run id, so a study's reasons never grouped."""
    from orchestrator.case.loader import load_case
    from orchestrator.studies.executors import execute_task
    from orchestrator.studies.tasks import CaseRef

    cts = SPICE / "cts"
    traj = tmp_path / "t.csv"
    traj.write_text((cts / "cts_tank_S1_M095_8000ft.csv").read_text().replace("mach=0.95", "mach=5", 1))
    err = _refused(capsys, ["cts", "--trajectory", str(traj), "--carriage", str(cts / "carriage_cts_tank_S1_X4.csv"),
                            "--t-end", "0.3", "--out", str(tmp_path / "o")], f"{traj} ('# condition:' line)",
                   "field 'condition.mach'")
    assert "case.toml" not in err and not (tmp_path / "o").exists()
    case = load_case(SPICE)
    bad = {**case.spec.nominal.model_dump(), "altitude_ft": 1e9}
    recs = [execute_task(CaseRef.make(SPICE), {"run_id": f"{i:064x}", "condition": bad}) for i in range(2)]
    assert recs[0]["status"] == "failed" and recs[0]["reason"] == recs[1]["reason"]
    assert recs[0]["reason"].startswith("CaseError: the release's condition: field 'condition.altitude_ft'")

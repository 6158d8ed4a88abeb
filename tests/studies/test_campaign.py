"""Campaign machinery: identifiers, the result store, executors (serial, local pool,
Dask), determinism, resuming after Ctrl-C / a killed worker / a killed campaign,
failed runs, the outputs and the report.

Every campaign here is the same small one on a copy of the F-16/SPICE case
(the lead tunes the original in parallel): Mach 0.95 and 1.5 (outside the aero
data: every run there fails), 8000 and 25,000 ft, both configurations, span S0,
0.3 s per release; 48 runs in stage 1 (24 fail), 2 x 16 in stage 2: 80 runs.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from orchestrator.case.loader import load_case
from orchestrator.studies.campaign import run_campaign
from orchestrator.studies.executors import LocalPoolExecutor, SerialExecutor, execute_task
from orchestrator.core.errors import InputError
from orchestrator.core.files import owner_tag
from orchestrator.studies.store import LOG_NAME, ResultStore
from orchestrator.studies.table import build_table
from orchestrator.studies.superposition import superpose
from orchestrator.studies.tasks import CaseRef, case_files, case_fingerprint, run_identifier

ROOT = Path(__file__).resolve().parents[2]
SPICE = ROOT / "cases" / "f16_spice"
ENVELOPE = {"mach": [0.95, 1.5], "altitude_ft": [8000.0, 25000.0], "load_factor": [1.0],
            "configurations": ["tank", "clean"], "spans": ["S0"]}
SIMULATION = {"t_end_s": 0.3}
N_RUNS = 8 * 6 + 2 * 16
CLI_ARGS = ["--env-mach", "0.95", "1.5", "--env-altitude-ft", "8000", "25000", "--env-configurations", "tank",
            "clean", "--env-spans", "S0", "--t-end", "0.3"]


@pytest.fixture(scope="session")
def small_case(tmp_path_factory, fmu_paths):
    dst = tmp_path_factory.mktemp("case") / "f16_spice"
    shutil.copytree(SPICE, dst, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


@pytest.fixture(scope="session")
def reference(small_case, tmp_path_factory):
    """The small campaign, uninterrupted, in this process (the serial executor)."""
    out = tmp_path_factory.mktemp("ref") / "campaign"
    res = run_campaign(small_case, out, executor=SerialExecutor(), envelope=ENVELOPE, simulation=SIMULATION,
                       progress=False, histories=0)
    return res


def _csv(out):
    return (Path(out) / "campaign_table.csv").read_bytes()


def _assert_same_fingerprint(out, reference):
    fp = [json.loads((Path(o) / "campaign.json").read_text())["fingerprint"] for o in (out, reference.out)]
    assert fp[0] == fp[1], ("the case data or the physics code changed on disk during the test session "
                            "(run identifiers follow them): run the tests again")


def _assert_same_table(out, reference):
    _assert_same_fingerprint(out, reference)
    assert _csv(out) == _csv(reference.out)
    pd.testing.assert_frame_equal(pd.read_parquet(Path(out) / "campaign_table.parquet"),
                                  pd.read_parquet(Path(reference.out) / "campaign_table.parquet"), check_exact=True)


def _snapshot(out):
    """{run_id: its line in the record log}; a run stored twice fails it (a re-run appends a line)."""
    ids, lines = [], []
    for line in (Path(out) / "runs" / LOG_NAME).read_text().split("\n"):
        try:
            ids.append(json.loads(line)["run_id"])
        except ValueError:  # the empty piece after the last newline (or a line cut short: not stored)
            continue
        lines.append(line)
    assert len(ids) == len(set(ids)), "a release was stored twice"
    return dict(zip(ids, lines))


def _stored(out) -> dict:
    """{run_id: record} of a folder's store."""
    with ResultStore(out) as store:
        return store.records()


# -- identifiers and the store ----------------------------------------------------------------

def test_run_identifier_is_canonical_and_depends_on_every_input():
    cond = {"mach": 0.95, "span": "S0", "aero_deltas": {"Cn": -0.25, "CX": 0.1}}
    a = run_identifier("c", "f", {"t_end_s": 1.0}, "stage1", cond)
    same = run_identifier("c", "f", {"t_end_s": 1.0}, "stage1",
                          {"aero_deltas": {"CX": 0.1, "Cn": -0.25}, "span": "S0", "mach": 0.95})
    assert a == same and len(a) == 64
    others = [run_identifier("d", "f", {"t_end_s": 1.0}, "stage1", cond),
              run_identifier("c", "g", {"t_end_s": 1.0}, "stage1", cond),
              run_identifier("c", "f", {"t_end_s": 0.5}, "stage1", cond),
              run_identifier("c", "f", {"t_end_s": 1.0}, "stage2", cond),
              run_identifier("c", "f", {"t_end_s": 1.0}, "stage1", {**cond, "mach": 0.9500000000000001})]
    assert len({a, *others}) == 6


def test_fingerprint_follows_the_case_data(small_case, tmp_path):
    fp = case_fingerprint(load_case(small_case))
    copy = tmp_path / "c"
    shutil.copytree(small_case, copy)
    assert case_fingerprint(load_case(copy)) == fp  # the folder's location does not matter
    (copy / "README.md").write_text("docs only")
    assert case_fingerprint(load_case(copy)) == fp  # files the physics does not read do not count
    table = copy / "aero" / "carriage_tank_S0_X4.csv"
    table.write_text(table.read_text() + "\n")
    assert case_fingerprint(load_case(copy)) != fp


STL_FACET = "facet normal 0 0 1\n outer loop\n  vertex {0} 0 0\n  vertex 0 1 0\n  vertex 0 0 1\n endloop\nendfacet\n"


def test_fingerprint_follows_the_stl_files_the_geometry_names(small_case, tmp_path):
    """An aircraft part made of an STL file: editing the STL is a change of the case's data, so
    every stored run of the old file is a different run (the STL is read for the geometry)."""
    copy = tmp_path / "c"
    shutil.copytree(small_case, copy)
    stl = copy / "parts" / "fairing.stl"
    stl.parent.mkdir()
    stl.write_text("solid f\n" + STL_FACET.format(5.0) + "endsolid f\n")
    geometry = copy / "geometry.toml"
    geometry.write_text(geometry.read_text() + '\n[[aircraft.parts.shapes]]\nkind = "stl"\nname = "fairing"\n'
                        'path = "parts/fairing.stl"\n')
    case = load_case(copy)
    assert stl in case_files(case)
    fp = case_fingerprint(case)
    stl.write_text("solid f\n" + STL_FACET.format(6.0) + "endsolid f\n")
    assert case_fingerprint(load_case(copy)) != fp


def test_result_store_reads_a_log_written_by_json_dumps(tmp_path):
    """Logs written before the lines came from orjson (json.dumps' spaces and float spelling) are
    read to the same records, and new lines are appended after them."""
    old = {"run_id": "ab" + "0" * 62, "status": "ok", "x": 1e-05, "y": [5e-05, 1e16, -0.0], "z": None}
    log = tmp_path / "runs" / LOG_NAME
    log.parent.mkdir()
    log.write_text(json.dumps(old, sort_keys=True) + "\n")
    new = {**old, "run_id": "cd" + "0" * 62}
    with ResultStore(tmp_path) as store:
        assert store.load(old["run_id"]) == old
        store.save(new)
    with ResultStore(tmp_path) as store:
        assert store.records() == {old["run_id"]: old, new["run_id"]: new}
    assert [math.copysign(1, r["y"][2]) for r in _stored(tmp_path).values()] == [-1, -1]  # -0.0 kept


def test_result_store_appends_and_ignores_damaged_lines(tmp_path):
    rec = {"run_id": "ab" + "0" * 62, "status": "ok", "x": 1.5}
    other = {"run_id": "cd" + "0" * 62, "status": "ok", "x": 2.5}
    with ResultStore(tmp_path) as store:
        p = store.save(rec)
        assert p == tmp_path / "runs" / LOG_NAME
        assert store.load(rec["run_id"]) == rec
    assert [q.name for q in p.parent.iterdir()] == [LOG_NAME]  # one file, no temporary
    assert p.read_text() == json.dumps(rec, sort_keys=True, separators=(",", ":")) + "\n"  # one line per record
    with ResultStore(tmp_path) as store:  # a new store reads the log
        assert store.load(rec["run_id"]) == rec and store.load(other["run_id"]) is None
        store.save(other)
    # a writer killed inside its write leaves a line cut short: ignored, and the next writer ends it
    p.write_bytes(p.read_bytes() + json.dumps({**rec, "x": 9.0}).encode()[:20])
    with ResultStore(tmp_path) as store:
        assert store.records() == {rec["run_id"]: rec, other["run_id"]: other}
        store.save({**other, "x": 3.5})  # a later record of a run replaces the earlier one
    lines = p.read_text().split("\n")
    assert len(lines) == 5 and lines[-1] == "" and json.loads(lines[3])["x"] == 3.5
    with ResultStore(tmp_path) as store:
        assert store.load(other["run_id"])["x"] == 3.5 and store.load(rec["run_id"]) == rec
    # a line that is not a record, or of another layout, counts for nothing
    p.write_text(p.read_text() + "[1, 2]\n" + json.dumps({"status": "ok"}) + "\n")
    assert ResultStore(tmp_path).stored_ids() == {rec["run_id"], other["run_id"]}


def test_result_store_write_errors_are_named_and_a_cut_line_does_not_take_the_next(tmp_path, monkeypatch):
    """A write that fails part-way (a full disk) is an InputError naming the log; the next record
    starts on a line of its own and the store counts only what is on disk."""
    import errno

    import orchestrator.studies.store as st

    recs = [{"run_id": f"{i:02d}" + "0" * 62, "status": "ok", "note": f"line{i}"} for i in range(3)]
    real_write = os.write
    calls = []

    def full_disk(fd, data):
        calls.append(len(data))
        if len(calls) == 1:  # the second record: 15 bytes, then the disk is full
            real_write(fd, bytes(data[:15]))
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    with ResultStore(tmp_path) as store:
        store.records()  # the index read first: a failed save must not enter it
        store.save(recs[0])
        monkeypatch.setattr(st.os, "write", full_disk)
        with pytest.raises(InputError, match=r"records\.jsonl: a release record cannot be written \(No space"):
            store.save(recs[1])
        store.save(recs[2])
        monkeypatch.undo()
        assert store.stored_ids() == {recs[0]["run_id"], recs[2]["run_id"]}
    assert ResultStore(tmp_path).stored_ids() == {recs[0]["run_id"], recs[2]["run_id"]}
    # a log that cannot be read: named, not a traceback
    log = tmp_path / "runs" / LOG_NAME
    log.unlink()
    log.mkdir()
    with pytest.raises(InputError, match=r"records\.jsonl: the record log cannot be read"):
        ResultStore(tmp_path).load(recs[0]["run_id"])


def test_result_store_reads_the_one_file_per_record_layout(tmp_path):
    """Folders written before the log: runs/<id[:2]>/<id>.json; a damaged or misnamed file is absent,
    a record of the log replaces a file's."""
    recs = [{"run_id": f"{i:02d}" + "0" * 62, "status": "ok", "x": float(i)} for i in range(4)]
    for r in recs:
        f = tmp_path / "runs" / r["run_id"][:2] / f"{r['run_id']}.json"
        f.parent.mkdir(parents=True)
        f.write_text(json.dumps(r))
    f1 = tmp_path / "runs" / "01" / f"{recs[1]['run_id']}.json"
    f1.write_text(f1.read_text()[:10])  # half-written
    f2 = tmp_path / "runs" / "02" / f"{recs[2]['run_id']}.json"
    f2.write_text(json.dumps({**recs[2], "run_id": "other"}))  # not its name
    with ResultStore(tmp_path) as store:
        assert store.stored_ids() == {recs[0]["run_id"], recs[3]["run_id"]}
        store.save({**recs[3], "x": 30.0})
    assert ResultStore(tmp_path).load(recs[3]["run_id"])["x"] == 30.0


# -- the campaign and its outputs ------------------------------------------------------------------

def test_small_campaign_tables(reference):
    t = reference.table
    assert len(t) == N_RUNS and t["run_id"].is_unique
    assert t["stage"].value_counts().to_dict() == {"envelope": 8, "stage1": 40, "stage2": 32}
    for col in ("run_id", "stage", "mach", "altitude_ft", "load_factor", "configuration", "span", "aero_delta_Cn",
                "ejection_efficiency", "piston_dX_m", "inertia_scale_zz", "aircraft_weight_delta_kg", "d_min_in",
                "d_min_m", "closest_part", "t_dmin_s", "collision", "status", "reason", "pass_nominal",
                "pass_sensitivity"):
        assert col in t.columns, col
    # the points outside the aero data failed with their reason; the campaign went on
    bad = t[t["mach"] == 1.5]
    assert len(bad) == 24 and (bad["status"] == "failed").all()
    assert bad["reason"].str.contains("outside the aerodynamic data").all()
    good = t[t["mach"] == 0.95]
    assert (good["status"] == "ok").all() and good["d_min_in"].notna().all()
    assert (good["d_min_m"] == good["d_min_in"] * 0.0254).all() or \
        ((good["d_min_m"] - good["d_min_in"] * 0.0254).abs() < 1e-15).all()
    # one problematic point per configuration (one span): the smallest stage-1 d_min there
    s1 = t[(t["stage"] == "stage1") & (t["status"] == "ok")]
    assert [(p["configuration"], p["span"]) for p in reference.problems] == [("tank", "S0"), ("clean", "S0")]
    for p in reference.problems:
        g = s1[s1["configuration"] == p["configuration"]]
        k = g["d_min_in"].idxmin()
        assert p["baseline_run_id"] == g.loc[k, "run_id"] and p["worst_combination"] == g.loc[k, "combination"]
        s2 = t[(t["stage"] == "stage2") & (t["baseline_run_id"] == p["baseline_run_id"])]
        assert len(s2) == 16 and (s2["point"] == p["point"]).all()
        base_row = t[t["run_id"] == p["baseline_run_id"]].iloc[0]
        assert (s2["aero_delta_Cn"] == base_row["aero_delta_Cn"]).all()
    # the Table 2 of each point, and the superposition recomputed from the campaign table
    out = Path(reference.out)
    for s in reference.superposition:
        t2 = pd.read_csv(out / s["sensitivity_csv"])
        assert t2["parameter"].iloc[0] == "baseline" and len(t2) == 17
        assert superpose(out / s["sensitivity_csv"])["combined_rss_in"] == pytest.approx(s["combined_rss_in"],
                                                                                        abs=1e-12)
        s2 = t[(t["stage"] == "stage2") & (t["baseline_run_id"] == s["baseline_run_id"])]
        adverse = (s2["d_min_in"] - s["baseline_in"]).groupby(s2["parameter"]).min().clip(upper=0.0)
        assert len(adverse) == 8
        assert s["combined_rss_in"] == pytest.approx(s["baseline_in"] - (adverse ** 2).sum() ** 0.5, abs=1e-12)
        assert s["combined_sum_in"] == pytest.approx(s["baseline_in"] + adverse.sum(), abs=1e-12)
        assert s["verdict"] == ("pass" if s["combined_rss_in"] >= 1.0 else "fail")
    sup = pd.read_csv(out / "superposition.csv")
    assert list(sup["configuration"]) == ["tank", "clean"] and "verdict" in sup.columns
    assert json.loads((out / "superposition.json").read_text())["points"][0]["contributions"]
    env = pd.read_csv(out / "envelope_summary.csv")
    assert len(env) == 8 and env["stage1_worst_combination"].notna().sum() == 4


def test_the_table_keeps_rows_of_unchanged_records(reference):
    """build_table with the campaign's row cache: the same table as without; a replaced record
    gets its new row."""
    tasks = reference.tasks
    with ResultStore(reference.out) as store:
        records = dict(store.records())
    plain = build_table(tasks, records, 1.0)
    rows: dict = {}
    build_table(tasks[: len(tasks) // 2], records, 1.0, rows)
    pd.testing.assert_frame_equal(build_table(tasks, records, 1.0, rows), plain, check_exact=True)
    rid = plain["run_id"].iloc[5]
    records[rid] = {**records[rid], "status": "failed", "reason": "replaced", "summary": None}
    again = build_table(tasks, records, 1.0, rows)
    assert again.set_index("run_id").loc[rid, "reason"] == "replaced"
    assert again.drop(index=5).equals(plain.drop(index=5))


def test_resume_runs_nothing_twice(reference):
    before = _snapshot(reference.out)
    csv = _csv(reference.out)
    case_path = json.loads((reference.out / "campaign.json").read_text())["case_path"]
    res = run_campaign(case_path, reference.out, executor=SerialExecutor(), envelope=ENVELOPE,
                       simulation=SIMULATION, progress=False, histories=0)
    assert res.stats.executed == 0 and res.stats.reused == N_RUNS
    assert _snapshot(reference.out) == before
    assert _csv(reference.out) == csv


def test_a_damaged_result_is_run_again(reference, tmp_path):
    out = tmp_path / "c"
    shutil.copytree(reference.out, out)
    victim = reference.table["run_id"].iloc[3]
    log = out / "runs" / LOG_NAME
    lines = log.read_text().split("\n")
    k = next(i for i, line in enumerate(lines) if line and json.loads(line)["run_id"] == victim)
    lines[k] = lines[k][: len(lines[k]) // 2]  # its record damaged in the middle of the log
    log.write_text("\n".join(lines))
    case_path = json.loads((out / "campaign.json").read_text())["case_path"]
    res = run_campaign(case_path, out, executor=SerialExecutor(), envelope=ENVELOPE, simulation=SIMULATION,
                       progress=False, histories=0)
    assert res.stats.executed_ids == [victim]
    _assert_same_table(out, reference)


def test_a_worker_with_other_code_or_data_runs_nothing_and_is_retried(reference, tmp_path):
    out = tmp_path / "m"
    shutil.copytree(reference.out, out)
    case_path = json.loads((out / "campaign.json").read_text())["case_path"]
    ref = CaseRef.make(case_path, SIMULATION)
    task = reference.tasks[0].payload()
    assert task["fingerprint"] == json.loads((out / "campaign.json").read_text())["fingerprint"]
    rec = execute_task(ref, {**task, "fingerprint": "0" * 64})
    assert rec["status"] == "failed" and rec["retry"] and rec["summary"] is None
    assert "differ from the client's" in rec["reason"]
    before = time.time()
    good = execute_task(ref, task)
    # the worker's clock at the start: the benchmark's timeline (to the first release, after the last)
    assert before <= good["started_unix_s"] <= good["started_unix_s"] + good["wall_time_s"] <= time.time()
    row = reference.table.set_index("run_id").loc[task["run_id"]]
    assert good["status"] == "ok" and not good.get("retry")
    assert good["summary"]["d_min_in"] == row["d_min_in"]  # the same release, in this process
    ResultStore(out).save(rec)  # as if a mismatched worker had stored it: resuming runs it again
    res = run_campaign(case_path, out, executor=SerialExecutor(), envelope=ENVELOPE, simulation=SIMULATION,
                       progress=False, histories=0)
    assert res.stats.executed_ids == [task["run_id"]]
    _assert_same_table(out, reference)


# -- executors: same table everywhere ------------------------------------------------------------------

@pytest.mark.parametrize("start_method", ["forkserver", "spawn"])
def test_local_pool_gives_the_bit_identical_table(small_case, reference, tmp_path, start_method):
    with LocalPoolExecutor(2, start_method=start_method) as ex:
        res = run_campaign(small_case, tmp_path / "pool", executor=ex, envelope=ENVELOPE, simulation=SIMULATION,
                           progress=False, histories=0)
        workers = {r["worker"]["pid"] for r in _stored(tmp_path / "pool").values()}
    assert res.stats.executed == N_RUNS
    # releases ran in the pool, not here; which worker took which is the pool's business (a fast
    # worker can take them all while the other still starts)
    assert 1 <= len(workers) <= 2 and os.getpid() not in workers
    assert start_method in json.loads((tmp_path / "pool" / "campaign.json").read_text())["executor"]
    _assert_same_table(tmp_path / "pool", reference)


def test_the_start_method_is_chosen_or_refused_by_name(monkeypatch):
    from orchestrator.studies.executors import default_start_method

    monkeypatch.setenv("STORESEP_START_METHOD", "spawn")
    assert default_start_method() == "spawn"
    monkeypatch.setenv("STORESEP_START_METHOD", "fork")  # FMU libraries must never be forked
    with pytest.raises(ValueError, match="STORESEP_START_METHOD='fork': allowed 'spawn' or 'forkserver'"):
        default_start_method()
    monkeypatch.delenv("STORESEP_START_METHOD")
    assert default_start_method() == "forkserver"  # on Linux


def _stand_in_tasks(n: int) -> list[dict]:
    """n tasks for the stand-in releases (no case behind them)."""
    return [{"run_id": f"{i:064d}", "stage": "x", "label": "l", "point": "p", "condition": {}, "meta": {}}
            for i in range(n)]


def _in_a_thread(fn, timeout=60.0):
    """fn() in a daemon thread; its result, or an AssertionError if it has not returned in time
    (a deadlock fails the test instead of hanging the suite)."""
    out = []
    t = threading.Thread(target=lambda: out.append(fn()), daemon=True)
    t.start()
    t.join(timeout)
    assert not t.is_alive(), f"still running after {timeout} s: a deadlock"
    return out[0] if out else None


def _gated(ex):
    """Make ``ex``'s fork server "import" until the gate opens (its prestart waits for it)."""
    gate, proceeded = threading.Event(), []
    real = ex.prestart

    def slow_prestart():
        gate.wait(30)
        proceeded.append(True)
        return real()

    ex.prestart = slow_prestart
    return gate, proceeded


def test_the_pool_started_in_the_background_does_not_hold_up_the_caller():
    """While start_in_background's thread waits for the fork server, ``start`` (with the
    conditions to warm) returns at once and that thread does it next, each start in turn; the
    first chunk goes after them, and the warm list is the pool's for a restart."""
    ex = LocalPoolExecutor(1, fn=_ok)
    gate, proceeded = _gated(ex)
    ref = CaseRef("/nonexistent-case")
    tasks = _stand_in_tasks(3)
    try:
        ex.start_in_background(ref)
        ex.start(ref, warm=[{"mach": 0.8}])
        ex.start(ref, warm=[{"mach": 0.9}])
        returned_first = not proceeded  # both came back while the server was still "importing"
        queued = [w for _, w in ex._pending]  # for the start thread, the only one
        starters = [t for t in threading.enumerate() if t.name.startswith("storesep-pool")]
        gate.set()
        got = _in_a_thread(lambda: list(ex.map_unordered(ref, tasks)))
    finally:
        gate.set()
        _in_a_thread(ex.close)
    assert returned_first and proceeded
    assert queued == [[{"mach": 0.8}], [{"mach": 0.9}]] and len(starters) == 1
    assert sorted(r["run_id"] for r in got) == [t["run_id"] for t in tasks] and ex._warm == [{"mach": 0.9}]


def test_a_pool_whose_early_start_failed_starts_again_when_used():
    """The fork server failing while a start waits for it (here: its prestart raises) leaves no
    thread waiting for another: the campaign's tasks start the pool again and run; close()
    returns."""
    ex = LocalPoolExecutor(1, fn=_ok)
    gate, calls = threading.Event(), []

    def failing_once():
        calls.append(True)
        if len(calls) == 1:
            gate.wait(30)
            raise EOFError("the fork server went away")
        return LocalPoolExecutor.prestart(ex)

    ex.prestart = failing_once
    ref = CaseRef("/nonexistent-case")
    tasks = _stand_in_tasks(2)
    try:
        ex.start_in_background(ref)
        ex.start(ref, warm=[{"mach": 0.9}])
        gate.set()
        got = _in_a_thread(lambda: list(ex.map_unordered(ref, tasks)))
    finally:
        gate.set()
        _in_a_thread(ex.close)
    assert len(calls) >= 2 and sorted(r["run_id"] for r in got) == [t["run_id"] for t in tasks]
    assert ex._warm == [{"mach": 0.9}]  # what the failed start was asked to warm, for the new pool


@pytest.mark.parametrize("argv, starts", [
    (["campaign", "cases/f16_spice", "--workers", "2"], True),
    (["campaign"], True),
    (["-v", "campaign", "x"], True),
    (["campaign", "x", "--store-fmu", "s.fmu"], True),
    (["campaign", "--serial"], False),
    (["campaign", "--ser"], False),  # argparse's abbreviation
    (["campaign", "x", "--scheduler", "tcp://h:8786"], False),
    (["campaign", "x", "--sched=tcp://h:8786"], False),
    (["campaign", "-h"], False),
    (["campaign", "--hel"], False),
    (["run", "cases/f16_spice"], False),
    ([], False),
])
def test_a_campaign_starts_its_fork_server_before_its_command_line_is_parsed(monkeypatch, argv, starts):
    """... and ends it with the command, only if it started it and multiprocessing still uses it."""
    import multiprocessing.forkserver as mp_forkserver
    import types

    from orchestrator.cli import campaign as cli_campaign
    from orchestrator.studies import forkserver

    monkeypatch.delenv("STORESEP_START_METHOD", raising=False)
    stopped, killed = [], []
    fake = types.SimpleNamespace(_forkserver_pid=None, _lock=threading.Lock(),
                                 _stop_unlocked=lambda: stopped.append(fake._forkserver_pid))
    monkeypatch.setattr(mp_forkserver, "_forkserver", fake)
    monkeypatch.setattr(cli_campaign, "_EARLY_SERVER", [])
    monkeypatch.setattr(os, "kill", lambda pid, sig: killed.append((pid, sig)))
    calls = []

    def context(method):
        calls.append(method)
        fake._forkserver_pid = fake._forkserver_pid or 4242  # "started" once

    monkeypatch.setattr(forkserver, "context", context)
    cli_campaign.start_fork_server_early(argv)
    assert calls == (["forkserver"] if starts else [])
    assert cli_campaign._EARLY_SERVER == ([4242] if starts else [])
    cli_campaign.stop_early_fork_server()
    assert killed == ([(4242, signal.SIGTERM)] if starts else []) and stopped == ([4242] if starts else [])

    fake._forkserver_pid = 777  # a server someone else started: not this command's to end
    cli_campaign.start_fork_server_early(["campaign"])
    assert cli_campaign._EARLY_SERVER == []
    cli_campaign._EARLY_SERVER[:] = [4242]  # ours, but multiprocessing now uses another: left alone
    cli_campaign.stop_early_fork_server()
    assert len(killed) == (1 if starts else 0) and not cli_campaign._EARLY_SERVER
    monkeypatch.setenv("STORESEP_START_METHOD", "bogus")  # named later by the command, not here
    n = len(calls)
    cli_campaign.start_fork_server_early(["campaign"])
    assert len(calls) == n


def test_a_wrong_campaign_command_line_does_not_wait_for_the_early_fork_server(tmp_path):
    """The fork server starts before the command line is read; a command line argparse refuses
    ends it with the command, so a reader of the output (a pipe) sees the end at once, not when
    the server has finished importing."""
    cmd = [sys.executable, "-m", "orchestrator", "campaign", str(tmp_path), "--workers", "zz"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
    took = time.perf_counter() - t0  # capture_output: until the last holder of the pipes closes them
    assert proc.returncode == 2 and "--workers" in proc.stderr and "Traceback" not in proc.stderr
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import orchestrator.studies.executors, orchestrator.cosim.simulator, "
                    "orchestrator.case.loader, scipy.interpolate"], cwd=ROOT, env=env, check=True, timeout=60)
    server_imports = time.perf_counter() - t0
    assert took < 0.6 * server_imports, (took, server_imports)  # ~0.15 measured; ~1.1 before the stop


def test_the_fork_server_alone_takes_the_quick_exit(tmp_path):
    """The fork server's preload ends with forkserver_exit: at the server's exit it flushes and
    ends at once, before the exit handlers registered earlier (its teardown kept a caller's pipes
    open ~0.1 s after the command).  Dask workers import FORKSERVER_PRELOAD, which does not hold
    it; imported anywhere but in the server's preload it leaves the process's exit alone."""
    import multiprocessing.forkserver as mpf

    from orchestrator.studies import forkserver as fs

    fs.context("forkserver")
    assert mpf._forkserver._preload_modules[-1] == fs.FORKSERVER_EXIT
    assert fs.FORKSERVER_EXIT not in fs.FORKSERVER_PRELOAD
    (tmp_path / "mark_at_exit.py").write_text(
        "import atexit, os, pathlib\natexit.register(pathlib.Path(os.environ['MARK']).touch)\n")
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{tmp_path}"}
    server = ("import multiprocessing as mp, os\n"
              "if __name__ == '__main__':\n"
              "    ctx = mp.get_context('forkserver')\n"
              f"    ctx.set_forkserver_preload(['mark_at_exit', {fs.FORKSERVER_EXIT!r}])\n"
              "    p = ctx.Process(target=os.getpid)\n"
              "    p.start()\n"
              "    p.join()\n")
    for quick in (True, False):  # the server's preload with it, then a plain import of it
        mark = tmp_path / f"handler_ran_{quick}"
        code = server if quick else (f"import mark_at_exit, {fs.FORKSERVER_EXIT}, sys; sys.stdout.write('out'); "
                                     f"raise SystemExit(5)")
        proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                              timeout=120, env={**env, "MARK": str(mark)})  # returns once the server is gone too
        assert proc.returncode == (0 if quick else 5), proc.stderr
        assert mark.exists() is not quick  # the server skipped the earlier handler; a plain process did not
        assert quick or proc.stdout == "out"


def _release_path_imported():
    return "orchestrator.cosim.simulator" in sys.modules


def _profiler_callbacks(dask_worker):
    return sorted(n for n in dask_worker.periodic_callbacks if n.startswith("profile"))


def _housekeeping_ms(dask_worker):
    from orchestrator.studies.dask_preload import HOUSEKEEPING_MS

    pcs = dask_worker.periodic_callbacks
    return {n: (pcs[n].callback_time, pcs[n].is_running()) for n in HOUSEKEEPING_MS if n in pcs}


def test_dask_preload_spaces_out_the_housekeeping_and_never_shortens_it():
    """dask_setup raises each HOUSEKEEPING_MS callback to its interval, keeps a longer one a
    deployment configured, leaves a stopped one stopped and drops the profiler's."""
    from types import SimpleNamespace

    from tornado.ioloop import PeriodicCallback

    from orchestrator.studies.dask_preload import HOUSEKEEPING_MS, dask_setup

    pcs = {"tick": PeriodicCallback(lambda: None, 20), "memory_monitor": PeriodicCallback(lambda: None, 5000),
           "profile": PeriodicCallback(lambda: None, 10), "heartbeat": PeriodicCallback(lambda: None, 1000)}
    dask_setup(SimpleNamespace(periodic_callbacks=pcs))
    assert set(pcs) == {"tick", "memory_monitor", "heartbeat"}  # the profiler's dropped, "monitor" absent: fine
    assert pcs["tick"].callback_time == HOUSEKEEPING_MS["tick"] == 500
    assert pcs["memory_monitor"].callback_time == 5000  # longer already: kept
    assert pcs["heartbeat"].callback_time == 1000  # not housekeeping: untouched
    assert not any(pc.is_running() for pc in pcs.values())  # none started that was not running


def test_dask_cluster_gives_the_bit_identical_table(small_case, reference, tmp_path):
    """With the workers' preload (studies/dask_preload.py: the release path imported at their start,
    Dask's profiler off; tests/studies/test_probabilistic_studies.py runs a cluster without it)."""
    from distributed import Client, LocalCluster

    env = {"PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      env=env, preload=["orchestrator.studies.dask_preload"]) as cluster:
        with Client(cluster) as client:
            assert set(client.run(_release_path_imported).values()) == {True}  # before any task
            assert list(client.run(_profiler_callbacks).values()) == [[], []]  # the profiler off
            # the housekeeping spaced out, still running (memory_monitor: LocalCluster sets a memory limit)
            for got in client.run(_housekeeping_ms).values():
                assert got == {"tick": (500, True), "memory_monitor": (500, True), "monitor": (2000, True)}
        # as from the command line: --scheduler ADDRESS (run_campaign makes the executor)
        res = run_campaign(small_case, tmp_path / "dask", scheduler=cluster.scheduler_address, envelope=ENVELOPE,
                           simulation=SIMULATION, progress=False, histories=0)
        manifest = json.loads((tmp_path / "dask" / "campaign.json").read_text())
        assert manifest["executor"].startswith("Dask distributed at tcp://") and "2 worker thread" in manifest["executor"]
    assert res.stats.executed == N_RUNS
    pids = {r["worker"]["pid"] for r in _stored(tmp_path / "dask").values()}
    assert os.getpid() not in pids
    _assert_same_table(tmp_path / "dask", reference)


def test_dask_workers_without_the_preload_get_a_note_saying_how_to_start_them(small_case):
    """Fresh workers (no --preload) are named in the executor's notes, with the command that
    starts them preloaded; preloaded ones are not.  Nothing changes in what they run."""
    from distributed import Client, LocalCluster

    from orchestrator.studies.executors import DASK_PRELOAD, DaskExecutor

    env = {"PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    ref = CaseRef.make(small_case, SIMULATION, None, None)
    notes = {}
    for name, preload in (("fresh", []), ("preloaded", [DASK_PRELOAD])):
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None, env=env,
                          preload=preload) as cluster, Client(cluster) as client:
            ex = DaskExecutor(client)
            ex.start(ref)
            client.gather([f for _, f in ex._warming])  # what a campaign's first releases wait for anyway
            notes[name] = ex.notes()
            ex.close()
            assert ex.notes() == []  # after close: nothing to say, no error
    assert notes["preloaded"] == []
    assert len(notes["fresh"]) == 1 and "1 Dask worker(s)" in notes["fresh"][0]
    assert f"--preload {DASK_PRELOAD}" in notes["fresh"][0]


def test_dask_closing_the_stream_mid_chunk_hands_back_the_rest_of_that_chunk(small_case, reference):
    """On Dask too, a consumer that stops after the first record of a chunk (Ctrl-C, a store
    error) finds the chunk's other records in ``salvaged``: its future is released before its
    records are handed back, and Dask calls a released future cancelled."""
    from distributed import Client, LocalCluster

    from orchestrator.studies.executors import DaskExecutor

    tasks = [t.payload() for t in reference.tasks[:8]]
    ref = CaseRef.make(small_case, SIMULATION, None, None)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        ex = DaskExecutor(client)
        assert ex.chunk_size(len(tasks)) == 2
        gen = ex.map_unordered(ref, tasks)
        first = next(gen)
        gen.close()
        ids = [r["run_id"] for r in [first] + ex.salvaged]
    i = [t["run_id"] for t in tasks].index(first["run_id"])
    assert tasks[i ^ 1]["run_id"] in ids[1:]  # the other release of the first record's chunk
    assert len(ids) == len(set(ids)) and set(ids) <= {t["run_id"] for t in tasks}


# -- a worker that dies ------------------------------------------------------------------------------------

def _crashy(case_ref, task):
    """A stand-in release for the pool: 'boom' kills its worker process, as an FMU segfault would."""
    if task["label"] == "boom":
        os._exit(3)
    time.sleep(0.02)
    return {"run_id": task["run_id"], "status": "ok", "reason": "", "pid": os.getpid()}


def test_a_task_that_kills_its_worker_is_isolated_and_recorded_failed():
    tasks = [{"run_id": f"{i:064d}", "label": "boom" if i == 5 else "fine", "stage": "x", "point": "p",
              "condition": {}, "meta": {}} for i in range(12)]
    with LocalPoolExecutor(2, fn=_crashy) as ex:
        recs = list(ex.map_unordered(CaseRef("/nonexistent-case"), tasks))
        assert ex.restarts >= 2
    by_id = {}
    for r in recs:
        assert r["run_id"] not in by_id  # every task handed back exactly once
        by_id[r["run_id"]] = r
    assert set(by_id) == {t["run_id"] for t in tasks}
    boom = by_id[tasks[5]["run_id"]]
    assert boom["status"] == "failed" and "worker process died 2 times" in boom["reason"]
    assert all(r["status"] == "ok" for k, r in by_id.items() if k != tasks[5]["run_id"])


def _quick(case_ref, task):
    """A stand-in release that takes 10 ms and leaves a marker file when it has finished."""
    time.sleep(0.01)
    Path(task["condition"]["markers"], task["run_id"]).touch()
    return {"run_id": task["run_id"], "status": "ok", "reason": "", "pid": os.getpid()}


def test_closing_the_stream_mid_chunk_hands_back_every_finished_release(tmp_path):
    """Releases go to the pool in chunks: when the consumer stops (Ctrl-C closes the stream) after
    the first record of a chunk, the chunk's other records and every other finished chunk are in
    ``salvaged``, each once: exactly the releases that finished."""
    tasks = [{"run_id": f"{i:064d}", "label": "fine", "stage": "x", "point": "p",
              "condition": {"markers": str(tmp_path)}, "meta": {}} for i in range(16)]
    with LocalPoolExecutor(1, fn=_quick) as ex:
        assert ex.chunk_size(len(tasks)) == 4
        gen = ex.map_unordered(CaseRef("/nonexistent-case"), tasks)
        got = [next(gen)]
        time.sleep(0.5)  # the other chunk in flight finishes meanwhile
        gen.close()
        ids = [r["run_id"] for r in got + ex.salvaged]
    finished = {p.name for p in tmp_path.iterdir()}
    assert len(ids) == len(set(ids)) and set(ids) == finished
    assert len(finished) >= 5  # the first chunk of four and more: records beyond the one taken


def test_a_chunk_of_records_comes_back_as_it_was_sent():
    """Workers hand a chunk back as record-log lines (executors.encode_records): the parent gets
    the same records, floats to the bit and signed zero included, failed records too; the
    line of a record is the one the store writes."""
    from orchestrator.core.files import json_line
    from orchestrator.studies.handback import decode_records, encode_records, failed_record

    task = {"run_id": "ab" + "0" * 62, "stage": "x", "label": "l", "point": "p", "condition": {"mach": 0.95}, "meta": {}}
    recs = [{**task, "status": "ok", "summary": {"d_min_in": 5.809069160742305, "t": 1e-05, "z": -0.0,
                                                  "text": "line\nbreak \u00e9", "per_part": {"wing": 11.0324395846095}}},
            failed_record(task, "FMU error: a reason\nwith a newline")]
    blob = encode_records([task, task], recs)
    assert isinstance(blob, bytes) and blob == b"".join(json_line(r) for r in recs)
    back = decode_records(blob)
    assert back == recs and math.copysign(1, back[0]["summary"]["z"]) == -1
    assert decode_records(encode_records([], [])) == []
    assert decode_records(recs) == recs  # a worker of the version before sent the list itself


def _big(case_ref, task):
    """A stand-in release whose record is ~20 KB (a real one is ~3 KB)."""
    return {**task, "status": "ok", "reason": "", "summary": {"pad": "x" * 20000}, "pid": os.getpid()}


def _raises_long(case_ref, task):
    raise ValueError("é" * 5000)  # 10 kB of UTF-8


def test_a_chunk_comes_back_through_the_spool_in_one_atomic_message(tmp_path):
    """A pool task's records go through a file of the spool folder, and the pipe carries only its
    name: a message far under PIPE_BUF, one write the kernel cannot cut, so a worker killed while
    sending leaves a whole message or none (studies/handback.py).  The records come back
    as sent; each file is removed once its records are in, the folder at close, and a dead
    campaign's folder when a new one is made (a live one's is kept).  A worker that cannot write
    its file answers with a short error, never with the records through the pipe."""
    import pickle
    import select

    from concurrent.futures.process import _ResultItem

    from orchestrator.studies import handback as ex

    tasks = _stand_in_tasks(16)
    spool = ex.make_spool(str(tmp_path))
    res = ex.run_chunk(_big, CaseRef("/nonexistent-case"), tasks, spool)
    assert isinstance(res, str) and Path(res).parent == Path(spool)
    blob = Path(res).read_bytes()
    assert len(blob) > 16 * 20000 and len(pickle.dumps(_ResultItem(1, result=res))) < select.PIPE_BUF
    assert ex.decode_records(ex.spool_take(res)) == [_big(None, t) for t in tasks]
    ex.spool_discard(res)
    assert not Path(res).exists()
    assert ex.spool_take(blob) is blob  # a result without a spool: the bytes themselves

    err = ex.run_chunk(_big, CaseRef("/nonexistent-case"), tasks, str(tmp_path / "gone"))
    assert isinstance(err, tuple) and len(pickle.dumps(_ResultItem(1, result=err))) < select.PIPE_BUF
    with pytest.raises(ex.ChunkFailed, match="could not write its records"):
        ex.spool_take(err)
    boom = ex.run_chunk(_raises_long, CaseRef("/nonexistent-case"), tasks, spool)  # no traceback back
    assert isinstance(boom, tuple) and len(pickle.dumps(_ResultItem(1, result=boom))) < select.PIPE_BUF
    with pytest.raises(ex.ChunkFailed, match="^ValueError: é+$"):
        ex.spool_take(boom)

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    (tmp_path / f"{ex.SPOOL_PREFIX}{dead}_abc").mkdir()  # a bare pid: named before the owner tag
    (tmp_path / f"{ex.SPOOL_PREFIX}{dead}-{owner_tag().split('-')[1]}_abc").mkdir()
    elsewhere = tmp_path / f"{ex.SPOOL_PREFIX}{dead}-0badc0de_abc"  # another host or container's
    elsewhere.mkdir()
    ex.make_spool(str(tmp_path))
    assert sorted(p.name for p in tmp_path.glob(f"{ex.SPOOL_PREFIX}{dead}*")) == [elsewhere.name]
    assert Path(spool).is_dir() and Path(spool).name.startswith(f"{ex.SPOOL_PREFIX}{owner_tag()}_")  # ours: alive

    pool = LocalPoolExecutor(2, fn=_big)
    folder = None
    try:
        got = list(pool.map_unordered(CaseRef("/nonexistent-case"), tasks))
        folder = Path(pool._spool)
        assert sorted(r["run_id"] for r in got) == [t["run_id"] for t in tasks]
        assert all(r["summary"]["pad"] == "x" * 20000 for r in got) and not list(folder.iterdir())
    finally:
        pool.close()
    assert folder is not None and not folder.exists()


def _raises_for_bad(case_ref, task):
    if task["label"] == "bad":
        raise ValueError("a stand-in that raises")
    return _ok(case_ref, task)


def test_a_chunk_that_raises_in_its_worker_is_recorded_failed_and_the_rest_runs():
    """A pool task whose release raises (a stand-in: execute_task itself never does) answers with
    the short (SPOOL_ERROR, reason): its chunk's releases are recorded failed, to run again, with
    that reason, and every other chunk comes back."""
    tasks = _stand_in_tasks(40)
    tasks[7]["label"] = "bad"
    ex = LocalPoolExecutor(2, fn=_raises_for_bad)
    try:
        got = {r["run_id"]: r for r in _in_a_thread(lambda: list(ex.map_unordered(CaseRef("/nonexistent-case"),
                                                                                   tasks)))}
    finally:
        _in_a_thread(ex.close)
    assert set(got) == {t["run_id"] for t in tasks}
    failed = [r for r in got.values() if r["status"] == "failed"]
    assert tasks[7]["run_id"] in {r["run_id"] for r in failed} and len(failed) == ex.chunk_size(40)
    assert all(r["retry"] and r["reason"] == "ValueError: a stand-in that raises" for r in failed)
    assert sum(r["status"] == "ok" for r in got.values()) == 40 - len(failed)


_STANDIN_KILL = """
import os
import signal
from multiprocessing import connection


def dies_after_its_next_write(case_ref, task):
    if task["label"] == "killer":  # its worker dies right after the first write of its result
        send = connection.Connection._send

        def send_then_die(self, buf, *args):
            send(self, buf, *args)
            os.kill(os.getpid(), signal.SIGKILL)

        connection.Connection._send = send_then_die
    return {**task, "status": "ok", "reason": "", "summary": {"pad": "x" * 20000}, "pid": os.getpid()}
"""

_RUN_KILL = """
import json
from standin_kill import dies_after_its_next_write
from orchestrator.studies.executors import LocalPoolExecutor
from orchestrator.studies.tasks import CaseRef
if __name__ == "__main__":
    tasks = [{"run_id": f"{i:064d}", "stage": "x", "label": "killer" if i == 5 else "l", "point": "p",
              "condition": {}, "meta": {}} for i in range(12)]
    pool = LocalPoolExecutor(2, fn=dies_after_its_next_write)
    try:
        recs = list(pool.map_unordered(CaseRef("/nonexistent-case"), tasks))
    finally:
        pool.close()
    print(json.dumps({"ids": sorted(r["run_id"] for r in recs), "status": sorted({r["status"] for r in recs}),
                      "restarts": pool.restarts}))
"""


def test_a_worker_killed_in_the_middle_of_sending_does_not_hang_the_campaign(tmp_path):
    """The worker of one release dies right after the first write of its ~20 KB result.  Sent
    through the pipe, that write was the message's length alone: the pool's manager thread then
    waited for the body forever and the campaign hung (this test timed out on the code before the
    spool; the killed-worker test below hung so, now and then).  Through the spool the first
    write is the whole message: the result arrives, the pool sees the death and is restarted, and
    every release comes back once."""
    (tmp_path / "standin_kill.py").write_text(_STANDIN_KILL)
    (tmp_path / "run_kill.py").write_text(_RUN_KILL)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    proc = subprocess.Popen([sys.executable, str(tmp_path / "run_kill.py")], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise AssertionError("the pool hung after a worker died in the middle of sending its result")
    assert proc.returncode == 0, err
    got = json.loads(out)
    assert got["ids"] == [f"{i:064d}" for i in range(12)] and got["status"] == ["ok"]
    assert got["restarts"] >= 1


def test_a_record_no_json_can_hold_fails_alone_and_odd_strings_come_back():
    """A stand-in's record that JSON cannot hold (a set) becomes its task's failed record, not the
    chunk's; a path of non-UTF-8 bytes (a lone surrogate) and an integer beyond 64 bits come back
    exactly (json writes them, marked), and so does the store's copy."""
    from orchestrator.studies.handback import decode_records, encode_records

    tasks = _stand_in_tasks(3)
    recs = [{**tasks[0], "status": "ok", "summary": {"path": "/data/caf\udce9/Store6DOF.fmu"}},
            {**tasks[1], "status": "ok", "summary": {"odd": {1, 2}}},
            {**tasks[2], "status": "ok", "summary": {"n": 2 ** 70 + 1}}]
    back = decode_records(encode_records(tasks, recs))
    assert back[0] == recs[0] and back[2] == recs[2] and type(back[2]["summary"]["n"]) is int
    assert back[1]["run_id"] == tasks[1]["run_id"] and back[1]["status"] == "failed"
    assert "cannot be written as JSON" in back[1]["reason"] and back[1]["retry"] is False


def test_the_store_keeps_records_orjson_cannot_write(tmp_path):
    odd = {"run_id": "ab" + "0" * 62, "status": "ok", "path": "caf\udce9", "n": 2 ** 70 + 1}
    plain = {"run_id": "cd" + "0" * 62, "status": "ok", "x": 0.1}
    with ResultStore(tmp_path) as store:
        store.save(odd)
        store.save(plain)
    (tmp_path / "runs" / LOG_NAME).open("ab").write(json.dumps({**plain, "run_id": "ef" + "0" * 62, "path": "\udce9"}).encode() + b"\n")
    got = _stored(tmp_path)
    assert got[odd["run_id"]] == odd and got[plain["run_id"]] == plain
    assert got["ef" + "0" * 62]["path"] == "\udce9"  # a line json.dumps wrote before, with its escape


def _ok(case_ref, task):
    """A stand-in release that takes 5 ms and succeeds."""
    time.sleep(0.005)
    return {**task, "status": "ok", "reason": "", "summary": None, "pid": os.getpid()}


def test_a_pool_that_cannot_start_a_worker_is_started_again_and_nothing_is_lost(monkeypatch):
    """pool.submit starts a worker to replace a dead one through the fork server; with the server
    killed in the middle of that request it raised EOFError out of the campaign (a traceback, seen
    once in a loaded full suite).  Now the pool is started again and every task runs once; a pool
    that never starts a worker is given up with a named error after three tries."""
    from concurrent.futures import ProcessPoolExecutor

    from orchestrator.core.errors import SimulationError

    real = ProcessPoolExecutor.submit
    calls = {"n": 0}

    def flaky(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            raise EOFError("unexpected EOF")
        return real(self, *a, **k)

    monkeypatch.setattr(ProcessPoolExecutor, "submit", flaky)
    tasks = [{"run_id": f"{i:064x}", "label": f"t{i}"} for i in range(40)]
    ex = LocalPoolExecutor(2, fn=_ok)
    try:
        got = [r["run_id"] for r in ex.map_unordered(CaseRef("/nonexistent-case"), tasks)]
        assert sorted(got) == [t["run_id"] for t in tasks] and ex.restarts == 1
    finally:
        ex.close()

    def never(self, *a, **k):
        raise EOFError("unexpected EOF")

    monkeypatch.setattr(ProcessPoolExecutor, "submit", never)
    ex = LocalPoolExecutor(2, fn=_ok)
    try:
        with pytest.raises(SimulationError, match=r"could not start a worker \(EOFError: [^)]*\) 3 times in a row"):
            list(ex.map_unordered(CaseRef("/nonexistent-case"), tasks))
    finally:
        ex.close()


@pytest.mark.parametrize("pool", [False, True])
def test_tasks_a_record_makes_possible_join_the_same_run_once_each(tmp_path, pool, ok_summary):
    """run_tasks' ``follow``: the tasks it returns for a record (a stage 2 once its group is in) run
    in the same stream on the pool, each once; a stored record is followed too and a task already
    known or stored is not run again."""
    from orchestrator.studies.runner import run_tasks
    from orchestrator.studies.tasks import Task

    def task(name):
        return Task(name.encode().hex().ljust(64, "0"), "x", name, "p", {})

    first = [task(f"a{i}") for i in range(12)]
    then = {"a3": ["b0", "b1", "a1"], "b0": ["c0"], "a9": ["d0", "b1"], "d0": ["e0"]}
    followed = []

    def follow(rec):
        followed.append(rec["label"])
        return [task(n) for n in then.get(rec["label"], [])]

    with ResultStore(tmp_path) as store:
        store.save({**task("a9").payload(), "status": "ok", "reason": "", "summary": ok_summary})
        store.save({**task("e0").payload(), "status": "ok", "reason": "", "summary": ok_summary})
        ex = LocalPoolExecutor(2, fn=_ok) if pool else SerialExecutor(fn=_ok)
        try:
            records, stats = run_tasks(first, store, ex, CaseRef("/nonexistent-case"), False, "x", follow=follow)
        finally:
            ex.close()
    names = {r["label"] for r in records.values()}
    assert names == {f"a{i}" for i in range(12)} | {"b0", "b1", "c0", "d0", "e0"}
    assert sorted(followed) == sorted(names)  # every record followed once, stored ones included
    assert (stats.total, stats.reused, stats.executed) == (17, 2, 15)
    assert len(stats.executed_ids) == len(set(stats.executed_ids)) == 15


# -- interrupting a real campaign (a subprocess, as from the shell) ---------------------------------------------

def _start(case, out, *extra):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "orchestrator", "campaign", str(case), "--out", str(out),
                             "--workers", "2", *CLI_ARGS, *extra], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_stored(out, n, proc, timeout=60.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        k = len(_stored(out))
        if k >= n:
            return k
        if proc.poll() is not None:
            raise AssertionError(f"campaign ended early: {proc.communicate()}")
        time.sleep(0.01)
    raise AssertionError("timeout waiting for stored runs")


def _children(pid):
    kids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
                ppid = int(stat.rsplit(")", 1)[1].split()[1])
                if ppid == pid:
                    kids.append((int(d.name), (d / "cmdline").read_bytes().replace(b"\0", b" ").decode()))
            except (OSError, ValueError, IndexError):
                pass
    return kids


def _pool_workers(pid):
    """The campaign's pool workers: spawned, children of the campaign process; with the fork
    server (the default on Linux, studies/executors.py), children of that server, itself a child
    of the campaign process."""
    kids = _children(pid)
    spawned = [k for k, cmd in kids if "spawn_main" in cmd]
    if spawned:
        return spawned
    return [w for k, cmd in kids if "forkserver import main" in cmd for w, _ in _children(k)]


def _finish(proc, timeout=120):
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def _resume_and_check(small_case, out, reference, before, extra=("--no-report",)):
    proc = _start(small_case, out, *extra)
    rc, so, se = _finish(proc)
    # every release ran; the 24 outside the aero data could not be completed: exit 3, with the counts
    assert rc == 3, se
    assert "24 not completed" in so
    _assert_same_fingerprint(out, reference)
    after = _snapshot(out)
    assert all(after[k] == v for k, v in before.items())  # no finished run was repeated ...
    assert set(after) == set(reference.table["run_id"])  # ... and none is lost
    manifest = json.loads((out / "campaign.json").read_text())
    assert manifest["executed_this_session"] == N_RUNS - len(before)
    assert manifest["reused_from_store"] == len(before)
    _assert_same_table(out, reference)
    return so, se


def test_ctrl_c_then_resume_with_report(small_case, reference, tmp_path):
    out = tmp_path / "c"
    proc = _start(small_case, out, "--no-report")
    _wait_stored(out, 3, proc)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C in a terminal reaches the whole process group
    rc, so, se = _finish(proc)
    assert rc == 130, se
    # the message; no progress bar: stderr is a pipe here (tests/cli/test_logging.py checks the bar on a terminal)
    assert "interrupted" in se and "failed=" not in se
    before = _snapshot(out)
    assert 3 <= len(before) < N_RUNS
    assert not [p for p in out.rglob(".*") if p.is_file()]  # no temporary left: every file complete
    so, se = _resume_and_check(small_case, out, reference, before, extra=("--histories", "2"))
    assert "report" in so
    for name in ("report.html", "envelope_nominal.png", "envelope_stage1.png", "tornado_tank_S0.png",
                 "tornado_clean_S0.png", "worst_trajectories.png", "superposition.csv", "superposition.json",
                 "sensitivity_tank_S0.csv", "sensitivity_clean_S0.csv", "problematic_points.csv",
                 "envelope_summary.csv"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    page = (out / "report.html").read_text()
    assert "tornado_tank_S0.png" in page and "Releases not completed (24)" in page
    assert "reproduces its stored d_min exactly" in page  # the history re-runs matched the table
    assert len(list((out / "histories").glob("*.parquet"))) == 2


def test_a_killed_worker_is_replaced_and_nothing_is_lost(small_case, reference, tmp_path):
    out = tmp_path / "k"
    proc = _start(small_case, out, "--no-report")
    _wait_stored(out, 3, proc)
    workers = _pool_workers(proc.pid)
    assert len(workers) == 2, _children(proc.pid)
    os.kill(workers[0], signal.SIGKILL)
    rc, so, se = _finish(proc)
    assert rc == 3 and "24 not completed" in so, se  # the pool was restarted and the campaign finished by itself
    manifest = json.loads((out / "campaign.json").read_text())
    assert manifest["executed_this_session"] == N_RUNS  # every run stored exactly once
    _assert_same_table(out, reference)


def test_a_killed_fork_server_and_worker_are_replaced_and_nothing_is_lost(small_case, reference, tmp_path):
    """The pool forks a worker's replacement from its fork server: with the server killed too, a
    new server is started for it (multiprocessing's ensure_running) and the campaign finishes."""
    out = tmp_path / "kfs"
    proc = _start(small_case, out, "--no-report")
    _wait_stored(out, 3, proc)
    servers = [k for k, cmd in _children(proc.pid) if "forkserver import main" in cmd]
    if not servers:
        pytest.skip("this pool has no fork server (STORESEP_START_METHOD=spawn)")
    workers = _pool_workers(proc.pid)
    assert len(workers) == 2, _children(proc.pid)
    os.kill(servers[0], signal.SIGKILL)
    os.kill(workers[0], signal.SIGKILL)
    rc, so, se = _finish(proc)
    assert rc == 3 and "24 not completed" in so, se
    manifest = json.loads((out / "campaign.json").read_text())
    assert manifest["executed_this_session"] == N_RUNS
    _assert_same_table(out, reference)


def test_a_killed_campaign_resumes(small_case, reference, tmp_path):
    out = tmp_path / "kk"
    proc = _start(small_case, out, "--no-report")
    _wait_stored(out, 3, proc)
    os.killpg(proc.pid, signal.SIGKILL)  # the parent and its workers, with no chance to clean up
    proc.communicate()
    before = _snapshot(out)
    assert 3 <= len(before) < N_RUNS
    _resume_and_check(small_case, out, reference, before)


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat").read_text() if Path(f"/proc/{pid}/stat").exists() else ""
    return " Z " not in stat  # a zombie is dead


def test_workers_die_with_a_killed_campaign_and_leave_no_extraction_folders(small_case, tmp_path):
    import tempfile

    out = tmp_path / "orphans"
    proc = _start(small_case, out, "--no-report")
    _wait_stored(out, 3, proc)
    workers = _pool_workers(proc.pid)
    assert len(workers) == 2
    os.kill(proc.pid, signal.SIGKILL)  # the parent only, as `kill -9 PID` would
    proc.communicate()
    t0 = time.time()
    while any(_alive(w) for w in workers) and time.time() - t0 < 10:
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), "pool workers outlived their campaign"
    # their FMU extraction folders are left behind by SIGKILL; the next run removes them,
    # and a campaign that finishes removes its own
    rc, so, se = _finish(_start(small_case, out, "--no-report"))
    assert rc == 3, se
    left = [p for p in Path(tempfile.gettempdir()).glob("storesep_fmu_*")
            if any(f"_{w}-" in p.name for w in workers) or f"_{proc.pid}-" in p.name]
    assert not left, left


def test_a_task_of_a_nan_condition_is_made_and_its_release_fails_with_the_reason(small_case):
    """A library caller's NaN Mach was a JSON ValueError out of make_task; the task is kept (the
    NaN as null, its identifier canonical) and its release is recorded as failed, with why."""
    from orchestrator.studies.tasks import make_task

    case = load_case(small_case)
    task = make_task(case, case_fingerprint(case), "envelope", "x", "p",
                     {**case.spec.nominal.model_dump(), "mach": math.nan})
    assert task.condition["mach"] is None and len(task.run_id) == 64
    rec = execute_task(CaseRef.make(small_case), task.payload())
    assert rec["status"] == "failed" and "mach" in rec["reason"]

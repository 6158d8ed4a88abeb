"""The probabilistic studies on real releases: the same seed gives the same numbers in this
process, on a 2-worker local pool and on a 2-worker Dask cluster; a study resumes from its
store; montecarlo.json holds what the issue names.

A small Monte Carlo (12 samples) on a copy of the F-16/SPICE case (the lead tunes the
original in parallel), 0.3 s per release.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pandas as pd
import pytest

from orchestrator.studies.executors import LocalPoolExecutor, SerialExecutor
from orchestrator.studies.probabilistic import run_montecarlo_study
from orchestrator.studies.store import ResultStore

ROOT = Path(__file__).resolve().parents[2]
SPICE = ROOT / "cases" / "f16_spice"
SIMULATION = {"t_end_s": 0.3}
STUDY = dict(samples=12, seed=5, sampler="lhs", base_changes={"span": "S2"}, sobol_base=0, oat=False,
             simulation=SIMULATION, progress=False)


@pytest.fixture(scope="module")
def small_case(tmp_path_factory, fmu_paths):
    dst = tmp_path_factory.mktemp("case") / "f16_spice"
    shutil.copytree(SPICE, dst, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


@pytest.fixture(scope="module")
def reference(small_case, tmp_path_factory):
    out = tmp_path_factory.mktemp("mc") / "serial"
    return run_montecarlo_study(small_case, out, executor=SerialExecutor(), **STUDY)


def _numbers(out):
    m = json.loads((Path(out) / "montecarlo.json").read_text())
    m.pop("run")
    m.pop("case_path")
    return m, pd.read_parquet(Path(out) / "samples.parquet")


def _assert_same(out, ref_out):
    m, s = _numbers(out)
    m0, s0 = _numbers(ref_out)
    assert m == m0
    pd.testing.assert_frame_equal(s, s0, check_exact=True)


def test_montecarlo_json_holds_the_estimate_and_its_inputs(reference):
    m = json.loads((reference.out / "montecarlo.json").read_text())
    for k in ("n_samples", "p_dmin_below_criterion", "ci95_low", "ci95_high", "p_collision", "base_condition",
              "tolerances", "seed", "sampler", "fingerprint", "n_not_conclusive"):
        assert k in m, k
    s = pd.read_parquet(reference.out / "samples.parquet")
    assert m["n_samples"] == len(s) == 12 and m["criterion_in"] == 1.0
    assert m["p_dmin_below_criterion"] == s["violation"].mean()
    assert m["ci95_low"] <= m["p_dmin_below_criterion"] <= m["ci95_high"]
    # every input of every sample, in the units of its name, and the release behind it
    assert {"aero_delta_Cl", "piston_dY_in", "aircraft_weight_delta_lb", "d_min_in", "run_id"} <= set(s.columns)
    assert s["piston_dY_in"].abs().max() <= 0.4 and s["ejection_efficiency"].between(0.7, 1.0).all()
    assert m["base_condition"]["span"] == "S2" and s["d_min_in"].notna().all()
    assert (s["violation"] == (s["d_min_in"] < 1.0) | s["collision"]).all()


def test_a_second_run_resumes_from_the_store(small_case, reference):
    res = run_montecarlo_study(small_case, reference.out, executor=SerialExecutor(), **STUDY)
    assert res.manifest["run"]["executed_this_session"] == 0 and res.manifest["run"]["reused_from_store"] == 12
    m, _ = _numbers(reference.out)
    assert m["p_dmin_below_criterion"] == reference.mc.summary["p_dmin_below_criterion"]


def test_a_local_pool_gives_the_same_numbers(small_case, reference, tmp_path):
    with LocalPoolExecutor(2) as ex:
        res = run_montecarlo_study(small_case, tmp_path / "pool", executor=ex, **STUDY)
    pids = {r["worker"]["pid"] for r in ResultStore(tmp_path / "pool").records().values()}
    # which worker takes which task is the pool's business: a fast release can leave one worker idle
    assert 1 <= len(pids) <= 2 and os.getpid() not in pids and res.manifest["run"]["executed_this_session"] == 12
    _assert_same(tmp_path / "pool", reference.out)


def test_a_dask_cluster_gives_the_same_numbers(small_case, reference, tmp_path):
    from distributed import LocalCluster

    env = {"PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", env=env) as cl:
        res = run_montecarlo_study(small_case, tmp_path / "dask", scheduler=cl.scheduler_address, **STUDY)
    assert res.manifest["run"]["executor"].startswith("Dask distributed")
    _assert_same(tmp_path / "dask", reference.out)


def test_another_seed_gives_other_samples(small_case, reference, tmp_path):
    res = run_montecarlo_study(small_case, tmp_path / "s6", executor=SerialExecutor(), **{**STUDY, "seed": 6,
                                                                                         "samples": 4})
    assert not res.mc.samples["aero_delta_Cl"].isin(reference.mc.samples["aero_delta_Cl"]).any()

"""The sensitivity method: Table 1 combinations, task generation, problematic points,
Table 2 and the superposition (no FMU runs here: fast)."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from orchestrator.case.loader import CaseError, load_case
from orchestrator.core.units import INCH, POUND_MASS
from orchestrator.studies.envelope import envelope_points
from orchestrator.studies.sensitivity import envelope_tasks, problematic_points, stage1_tasks, stage2_tasks
from orchestrator.studies.superposition import read_table2, superpose
from orchestrator.studies.tolerances import inertial_tests, read_aero_tolerances

ROOT = Path(__file__).resolve().parents[2]
SPICE = ROOT / "cases" / "f16_spice"
PAPER_TABLE2 = SPICE / "paper_table2.csv"


@pytest.fixture(scope="module")
def case():
    return load_case(SPICE)


# -- the paper's Table 2 and the superposition ---------------------------------------------

def test_paper_table2_superposes_to_the_papers_1p2_in():
    """The shipped Table 2 keeps the paper's rows as its parameters: piston action
    point X and Y are two parameters, and so are Ixx, Iyy and Izz.  RSS of the most
    adverse changes (1.00, 0.25, 0.15, 0.10, 0, 0.05, 0.15, 0.05) = 1.0595 in, so
    2.25 - 1.06 = 1.19 in: the paper's 1.2 in.  Their plain sum is 1.75 in: 0.50 in."""
    rss = superpose(PAPER_TABLE2)
    assert rss["baseline_in"] == 2.25
    assert rss["rss_in"] == pytest.approx(math.sqrt(1.1225), abs=1e-12)
    assert rss["combined_rss_in"] == pytest.approx(1.1905, abs=5e-4)
    assert round(rss["combined_rss_in"], 1) == 1.2
    assert rss["verdict"] == "pass"  # >= 1 in
    assert rss["combined_sum_in"] == pytest.approx(0.50, abs=1e-9)
    assert rss["verdict_sum"] == "fail"
    worst = {c["parameter"]: c["most_adverse_in"] for c in rss["contributions"]}
    assert worst["ejection force"] == pytest.approx(-1.0)
    assert worst["moment of inertia Ixx"] == 0.0  # no adverse change: contributes nothing
    assert worst["N, g"] == pytest.approx(-0.25)  # 0.9 g; 2 g's +1.80 does not offset it
    total = superpose(PAPER_TABLE2, method="sum")
    assert total["combined_in"] == pytest.approx(0.50) and total["verdict"] == "fail"


def test_grouping_the_piston_point_and_the_inertias_as_one_parameter_each():
    """Piston X+Y as one "piston action point" (worst -0.15) and the three moments as
    one "moments of inertia" (worst -0.15): RSS 1.0536 -> 1.196 in; sum 1.60 -> 0.65 in."""
    groups = {"piston action point": ["piston action point X", "piston action point Y"],
              "moments of inertia": ["moment of inertia Ixx", "moment of inertia Iyy", "moment of inertia Izz"]}
    r = superpose(PAPER_TABLE2, groups=groups)
    assert [c["parameter"] for c in r["contributions"]] == ["ejection force", "N, g", "piston action point",
                                                             "moments of inertia", "alpha_A (A/C weight variation)"]
    assert r["combined_rss_in"] == pytest.approx(2.25 - math.sqrt(1.11), abs=1e-12)
    assert 1.19 <= r["combined_rss_in"] <= 1.20
    assert r["combined_sum_in"] == pytest.approx(0.65)
    with pytest.raises(CaseError, match="not parameters"):
        superpose(PAPER_TABLE2, groups={"x": ["no such parameter"]})


def test_most_adverse_change_and_the_two_methods_on_a_synthetic_table():
    t = pd.DataFrame({"parameter": ["baseline", "a", "a", "b", "b", "c"],
                      "tested_value": ["-", "lo", "hi", "lo", "hi", "only"],
                      "d_min_in": [5.0, 4.7, 6.0, 4.6, 4.9, 7.0]})
    r = superpose(t, criterion_in=4.6)
    adv = {c["parameter"]: c["most_adverse_in"] for c in r["contributions"]}
    assert adv == pytest.approx({"a": -0.3, "b": -0.4, "c": 0.0})  # min(0, min(d - baseline))
    assert r["rss_in"] == pytest.approx(0.5)  # 3-4-5
    assert r["combined_rss_in"] == pytest.approx(4.5) and r["verdict"] == "fail"  # 4.5 < 4.6
    assert r["sum_in"] == pytest.approx(0.7) and r["combined_sum_in"] == pytest.approx(4.3)
    assert superpose(t, criterion_in=4.5)["verdict"] == "pass"
    # a tested value without a d_min (failed run): its change is unknown
    t.loc[4, "d_min_in"] = float("nan")
    r = superpose(t, criterion_in=1.0)
    assert r["verdict"] == "incomplete" and r["incomplete"]
    with pytest.raises(ValueError):
        superpose(t, method="max")


def test_the_worst_tested_value_ties_groups_and_missing_runs():
    """The first of equal most adverse values is named; a group names its member; a parameter
    with no d_min at all has no change and is counted missing."""
    nan = float("nan")
    t = pd.DataFrame({"parameter": ["baseline", "a", "a", "b", "c", "d", "d"],
                      "tested_value": ["-", "lo", "hi", "only", "only", "lo", "hi"],
                      "d_min_in": [5.0, 4.7, 4.7, 4.9, 4.2, nan, nan]})
    r = superpose(t, groups={"g": ["b", "c"]})
    c = {x["parameter"]: x for x in r["contributions"]}
    assert list(c) == ["a", "g", "d"]
    assert c["a"]["worst_tested_value"] == "lo" and c["a"]["worst_delta_in"] == pytest.approx(-0.3)
    assert c["g"]["worst_tested_value"] == "c: only" and c["g"]["members"] == ["b", "c"] and c["g"]["n_tested"] == 2
    assert c["g"]["most_adverse_in"] == pytest.approx(-0.8)
    assert math.isnan(c["d"]["worst_delta_in"]) and c["d"]["worst_tested_value"] == ""
    assert (c["d"]["n_missing"], c["d"]["most_adverse_in"]) == (2, 0.0) and r["verdict"] == "incomplete"
    # an infinite d_min (a hand-written table) is no distance: refused, its row named (it gave a silent PASS)
    t = pd.DataFrame({"parameter": ["baseline", "a", "a"], "tested_value": ["-", "lo", "hi"],
                      "d_min_in": [5.0, nan, float("inf")]})
    with pytest.raises(CaseError, match=r"data row 3 \(a, hi\), column 'd_min_in': inf: allowed a finite"):
        superpose(t)


def test_read_table2_checks_its_input(tmp_path):
    df = read_table2(PAPER_TABLE2)
    assert len(df) == 14 and (df["parameter"] == "baseline").sum() == 1
    bad = {
        "nobase.csv": "parameter,tested_value,d_min_in\na,x,1\n",
        "twobase.csv": "parameter,tested_value,d_min_in\nbaseline,x,1\nbaseline,y,2\n",
        "nocol.csv": "parameter,d_min_in\nbaseline,1\n",
        "delta.csv": "parameter,tested_value,d_min_in,delta_in\nbaseline,-,2\na,x,1.5,-0.4\n",
    }
    msgs = {"nobase.csv": "exactly one baseline", "twobase.csv": "exactly one baseline",
            "nocol.csv": "missing column", "delta.csv": "is not d_min_in - baseline"}
    for name, text in bad.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(CaseError, match=msgs[name]):
            read_table2(tmp_path / name)
    # the header may be written as in the paper
    (tmp_path / "loose.csv").write_text("Parameter,Tested value,\"d_min, in.\"\nBaseline,dA,2.0\nN,0.9,1.5\n")
    assert superpose(tmp_path / "loose.csv")["combined_rss_in"] == pytest.approx(1.5)


def test_superpose_command(capsys):
    from orchestrator.cli.main import main

    assert main(["superpose", str(PAPER_TABLE2)]) == 0
    out = capsys.readouterr().out
    assert "combined 1.191 in [PASS]" in out and "combined 0.500 in [FAIL]" in out
    assert main(["superpose", str(PAPER_TABLE2), "--method", "sum"]) == 1  # fails the 1 in criterion
    capsys.readouterr()
    assert main(["superpose", str(PAPER_TABLE2), "--group",
                 "piston action point=piston action point X,piston action point Y"]) == 0
    assert "piston action point  " in capsys.readouterr().out


# -- Table 1 ------------------------------------------------------------------------------

def test_table1_csv_is_the_papers_print_with_the_documented_assignment():
    tol = read_aero_tolerances(SPICE / "table1_aero_tolerances.csv")
    assert tol.coefficients == ("CX", "CY", "Cm", "Cn", "CZ", "Cl")  # printed rows 1..6
    assert tol.deltas == (0.10, 0.25, 0.25, 0.25, 0.50, 0.12)
    printed = ["--+++", "--+++", "+++-+", "--+++", "+--++", "++--"]
    for k, row in enumerate(printed):
        for letter, sign in zip("ABCDE", row):
            assert tol.combinations[letter][k] == (1 if sign == "+" else -1)
    assert tol.combinations["E"][5] == -1  # the unreadable E / C_l: chosen as A's mirror
    A, E = tol.deltas_for("A"), tol.deltas_for("E")
    # left wing: A is nose-out (C_n < 0, tail toward the tank), E nose-in (toward the AIM-9L)
    assert A["Cn"] == -0.25 and E["Cn"] == +0.25
    assert A["CZ"] == E["CZ"] == 0.5 and A["Cm"] == E["Cm"] == 0.25  # toward the wing in both
    assert E["Cl"] == -A["Cl"] == -0.12


def test_read_aero_tolerances_rejects_bad_tables(tmp_path):
    cases = {
        "coef.csv": ("coefficient,delta,A\nCQ,0.1,1\n", "unknown"),
        "sign.csv": ("coefficient,delta,A\nCX,0.1,2\n", "sign must be"),
        "delta.csv": ("coefficient,delta,A\nCX,-0.1,1\n", "must be in"),
        "dup.csv": ("coefficient,delta,A\nCX,0.1,1\nCX,0.2,1\n", "twice"),
        "cols.csv": ("coef,delta,A\nCX,0.1,1\n", "columns must be"),
    }
    for name, (text, msg) in cases.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(CaseError, match=msg):
            read_aero_tolerances(tmp_path / name)
    (tmp_path / "ok.csv").write_text("# comment\ncoefficient,delta,P,Q\nCn,0.3,1,0\nCm,0.2,-1,1\n")
    t = read_aero_tolerances(tmp_path / "ok.csv")
    assert t.deltas_for("P") == {"Cn": 0.3, "Cm": -0.2} and t.deltas_for("Q") == {"Cm": 0.2}


# -- the envelope and the tasks ---------------------------------------------------------------

def test_envelope_points_are_every_combination_of_the_case_envelope(case):
    pts = envelope_points(case)
    env = case.spec.envelope
    assert len(pts) == len(env.mach) * len(env.altitude_ft) * len(env.load_factor) * 2 * 3 == 54
    assert len({p.id for p in pts}) == 54
    assert {(p.configuration, p.span) for p in pts} == {(c, s) for c in ("tank", "clean") for s in ("S0", "S1", "S2")}
    assert {p.mach for p in pts} == set(env.mach) and {p.altitude_ft for p in pts} == set(env.altitude_ft)
    few = envelope_points(case, {"mach": [0.9], "spans": ["S1"], "configurations": ["clean"]})
    assert [p.id for p in few] == [f"clean/S1/M0.9/H{h:g}/N1" for h in env.altitude_ft]
    with pytest.raises(CaseError):
        envelope_points(case, {"machs": [0.9]})


def test_stage1_and_stage2_tasks(case):
    fp = "f" * 64
    pts = envelope_points(case, {"mach": [0.95], "altitude_ft": [8000.0], "spans": ["S0"], "configurations": ["tank"]})
    tol = read_aero_tolerances(SPICE / "table1_aero_tolerances.csv")
    env = envelope_tasks(case, fp, pts)
    s1 = stage1_tasks(case, fp, pts, tol)
    assert len(env) == 1 and len(s1) == 5
    assert env[0].condition["aero_deltas"] == {}
    assert [t.condition["aero_deltas"] for t in s1] == [tol.deltas_for(c) for c in "ABCDE"]
    assert len({t.run_id for t in env + s1}) == 6
    # identifiers are a function of the inputs only
    assert [t.run_id for t in stage1_tasks(case, fp, pts, tol)] == [t.run_id for t in s1]
    assert stage1_tasks(case, "0" * 64, pts, tol)[0].run_id != s1[0].run_id
    # a base change reaches every run; aero deltas add up
    based = stage1_tasks(case, fp, pts, tol, base={"canards": "H2", "aero_deltas": {"Cn": 0.05}})
    assert all(t.condition["canards"] == "H2" for t in based)
    assert based[0].condition["aero_deltas"]["Cn"] == pytest.approx(-0.25 + 0.05)

    base = s1[0]  # as if A were the worst combination there
    problem = {"baseline_run_id": base.run_id, "worst_combination": "A"}
    s2 = stage2_tasks(case, fp, [problem], {base.run_id: base})
    assert len(s2) == 16 == len(inertial_tests())
    expected = {
        ("ejection_efficiency", 1.0): {"ejection_efficiency": 1.0},
        ("ejection_efficiency", 0.7): {"ejection_efficiency": 0.7},
        ("load_factor", 0.9): {"load_factor": 0.9}, ("load_factor", 2.0): {"load_factor": 2.0},
        ("piston_dX", -2.0): {"piston_dX_m": -2 * INCH}, ("piston_dX", 2.0): {"piston_dX_m": 2 * INCH},
        ("piston_dY", -0.4): {"piston_dY_m": -0.4 * INCH}, ("piston_dY", 0.4): {"piston_dY_m": 0.4 * INCH},
        ("aircraft_weight", -3000.0): {"aircraft_weight_delta_kg": -3000 * POUND_MASS},
        ("aircraft_weight", 3000.0): {"aircraft_weight_delta_kg": 3000 * POUND_MASS},
    }
    for ax in ("xx", "yy", "zz"):
        for v in (0.95, 1.05):
            expected[(f"I{ax}", v)] = {f"inertia_scale_{ax}": v}
    got = {}
    for t in s2:
        diff = {k: v for k, v in t.condition.items() if base.condition[k] != v}
        got[(t.meta["parameter"], t.meta["value"])] = diff
        assert t.meta["baseline_run_id"] == base.run_id and t.point == base.point
        assert t.condition["aero_deltas"] == base.condition["aero_deltas"]  # on the aero worst case
    assert got.keys() == expected.keys()
    for k, v in expected.items():
        assert got[k] == pytest.approx(v), k


def test_invalid_condition_becomes_a_task_that_will_fail(case):
    from orchestrator.studies.tasks import make_task

    t = make_task(case, "f" * 64, "envelope", "nominal", "p", {**case.spec.nominal.model_dump(), "mach": 3.5})
    assert t.condition["mach"] == 3.5 and len(t.run_id) == 64


def _synthetic_table():
    rows = []

    def add(stage, conf, span, M, combo, d, status="ok", rid=None):
        point = f"{conf}/{span}/M{M:g}/H8000/N1"
        rows.append({"run_id": rid or f"{stage}-{point}-{combo}", "stage": stage, "point": point,
                     "configuration": conf, "span": span, "mach": M, "altitude_ft": 8000.0, "load_factor": 1.0,
                     "combination": combo, "d_min_in": d, "status": status, "closest_part": "tank600",
                     "collision": False, "pass_nominal": d >= 3})
    for conf in ("tank", "clean"):
        for M, base in ((0.9, 5.0), (0.95, 4.0)):
            add("envelope", conf, "S0", M, "nominal", base)
    # tank: the worst point is M 0.95 (A 1.5); a failed run at M 0.9 with no d_min is ignored
    add("stage1", "tank", "S0", 0.9, "A", 3.0)
    add("stage1", "tank", "S0", 0.9, "B", float("nan"), "failed")
    add("stage1", "tank", "S0", 0.95, "A", 1.5)
    add("stage1", "tank", "S0", 0.95, "E", 2.5)
    # clean: E at M 0.9 is the worst; ties broken by generation order
    add("stage1", "clean", "S0", 0.9, "A", 3.5)
    add("stage1", "clean", "S0", 0.9, "E", 2.0)
    add("stage1", "clean", "S0", 0.95, "D", 2.0)
    return pd.DataFrame(rows)


def test_problematic_points_are_the_smallest_stage1_dmin_per_configuration_and_span():
    t = _synthetic_table()
    pr = problematic_points(t)
    assert [(p["configuration"], p["point"], p["worst_combination"], p["baseline_d_min_in"]) for p in pr] == [
        ("tank", "tank/S0/M0.95/H8000/N1", "A", 1.5), ("clean", "clean/S0/M0.9/H8000/N1", "E", 2.0)]
    assert pr[0]["nominal_d_min_in"] == 4.0 and pr[1]["nominal_d_min_in"] == 5.0
    two = problematic_points(t, per_group=2)
    assert [(p["configuration"], p["rank"], p["point"]) for p in two] == [
        ("tank", 1, "tank/S0/M0.95/H8000/N1"), ("tank", 2, "tank/S0/M0.9/H8000/N1"),
        ("clean", 1, "clean/S0/M0.9/H8000/N1"), ("clean", 2, "clean/S0/M0.95/H8000/N1")]
    assert two[1]["stage1_failed_at_point"] == 1


def test_a_groups_own_rows_give_its_problematic_points_as_the_whole_table_does():
    """StageTwoFeed finds a configuration and span's points from its rows alone, while the other
    groups still run: the same points, ranks, worst combinations and failure counts as the whole
    table, for one and for two points per group."""
    t = _synthetic_table()
    rows = t.to_dict("records")
    for per_group in (1, 2, 3):
        whole = problematic_points(t, per_group)
        by_group = []
        for conf in ("tank", "clean"):
            by_group += problematic_points([r for r in rows if r["configuration"] == conf], per_group)
        assert by_group == whole and problematic_points(rows, per_group) == whole
    # a group whose stage-1 runs all failed has no problematic point; the others keep theirs
    failed = [{**r, "status": "failed", "d_min_in": float("nan")} if r["configuration"] == "tank" and
              r["stage"] == "stage1" else r for r in rows]
    assert [p["configuration"] for p in problematic_points(failed)] == ["clean"]


@pytest.mark.parametrize("per_group", [1, 2])
def test_stage_two_feed_gives_each_groups_stage_2_at_its_last_record_the_same_as_the_whole_table(case, per_group):
    """StageTwoFeed, fed the envelope and stage-1 records in a shuffled order (as they come back
    from workers), returns a configuration and span's stage-2 tasks at that group's last record
    and nothing before; over all groups exactly the stage 2 of the whole table's problematic
    points (the same run ids, baselines and points), with a failed run and ties among them."""
    import random

    from orchestrator.studies.sensitivity import StageTwoFeed
    from orchestrator.studies.table import table_rows
    from orchestrator.studies.tasks import case_fingerprint
    from orchestrator.studies.tolerances import case_tolerances_path

    fp = case_fingerprint(case)
    pts = envelope_points(case, {"mach": [0.9, 0.95], "altitude_ft": [8000.0, 25000.0], "spans": ["S0", "S1"]})
    tol = read_aero_tolerances(case_tolerances_path(case))
    phase1 = envelope_tasks(case, fp, pts) + stage1_tasks(case, fp, pts, tol)
    rng = random.Random(7)
    made = {}
    for n, t in enumerate(phase1):
        d = round(rng.uniform(0.5, 6.0), 1)  # one decimal: ties between combinations and points
        failed = n % 17 == 5
        made[t.run_id] = {"run_id": t.run_id, "status": "failed" if failed else "ok", "reason": "x" if failed else "",
                          "summary": None if failed else {"d_min_in": d, "closest_part": "wing", "verdict": "pass"}}
    records: dict = {}
    tests = inertial_tests()
    feed = StageTwoFeed(case, fp, phase1, pts, records, per_group, tests)
    order = list(phase1)
    rng.shuffle(order)
    group = {p.id: (p.configuration, p.span) for p in pts}
    last = {}
    for t in order:
        last[group[t.point]] = t.run_id
    fed = []
    for t in order:
        records[t.run_id] = made[t.run_id]  # run_tasks stores it before it follows it
        got = feed(made[t.run_id])
        assert bool(got) == (t.run_id in last.values()), t.point
        fed += got
    whole = problematic_points(table_rows(phase1, records), per_group)
    assert len(whole) == 4 * per_group
    expect = stage2_tasks(case, fp, whole, {t.run_id: t for t in phase1}, tests)
    assert sorted(t.run_id for t in fed) == sorted(t.run_id for t in expect)
    assert {(t.run_id, t.point, t.meta["baseline_run_id"]) for t in fed} == \
        {(t.run_id, t.point, t.meta["baseline_run_id"]) for t in expect}

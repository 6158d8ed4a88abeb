"""The paper's two-stage sensitivity analysis as campaign tasks.

Paper, "Sensitivity Analysis", "Success Criteria", Tables 1 and 2:

1. Envelope sweep ("envelope"): every envelope point (studies/envelope.py), nominal
   aerodynamics; d_min against the nominal criterion ([criteria] nominal_in, 3 in).
2. Stage 1, aerodynamic sensitivity ("stage1"): at every envelope point, each
   worst-case combination of Table 1 (studies/tolerances.py) applied as additive
   deltas on C_*0.  The *problematic points* are, per configuration and span, the
   envelope point(s) with the smallest stage-1 d_min; the combination that gives it
   is the *worst combination* there.
3. Stage 2, inertial sensitivity ("stage2"): at each problematic point, from the
   worst combination as baseline, one run per tested value of the inertial
   tolerances (Table 2).
The superposition of stage 2 on its baseline is in studies/superposition.py.
"""

from __future__ import annotations

import math

import numpy as np

from .tasks import Task, make_task
from .tolerances import AeroTolerances, inertial_tests


def base_data(case, base: dict | None) -> dict:
    data = case.spec.nominal.model_dump()
    data.update(base or {})
    return data


def _merge_deltas(a: dict | None, b: dict | None) -> dict:
    out = dict(a or {})
    for k, v in (b or {}).items():
        out[k] = out.get(k, 0.0) + v
    return out


def envelope_tasks(case, fingerprint, points, base=None) -> list[Task]:
    tasks = []
    for i, p in enumerate(points):
        data = {**base_data(case, base), **p.changes()}
        tasks.append(make_task(case, fingerprint, "envelope", "nominal", p.id, data,
                               {"combination": "nominal"}, seq=i))
    return tasks


def stage1_tasks(case, fingerprint, points, tolerances: AeroTolerances, base=None) -> list[Task]:
    tasks = []
    n = len(tolerances.names)
    for i, p in enumerate(points):
        for j, combo in enumerate(tolerances.names):
            data = {**base_data(case, base), **p.changes()}
            data["aero_deltas"] = _merge_deltas(data.get("aero_deltas"), tolerances.deltas_for(combo))
            tasks.append(make_task(case, fingerprint, "stage1", combo, p.id, data, {"combination": combo},
                                   seq=i * n + j))
    return tasks


PROBLEM_COLUMNS = ["run_id", "stage", "status", "point", "configuration", "span", "mach", "altitude_ft", "load_factor",
                   "combination", "d_min_in", "closest_part"]


def problematic_points(table, per_group: int = 1) -> list[dict]:
    """Per configuration and span, the envelope point(s) with the smallest stage-1
    d_min over the combinations (successful runs only), with the worst combination."""
    # the columns read here only: every filter then takes a dozen columns, not the table's ~60
    table = table[PROBLEM_COLUMNS]
    s1 = table[(table["stage"] == "stage1")]
    out = []
    if s1.empty:
        return out
    s1 = s1.reset_index(drop=True)
    s1["_row"] = np.arange(len(s1))
    ok = s1[(s1["status"] == "ok") & s1["d_min_in"].notna()]
    env = table[table["stage"] == "envelope"].set_index("point")
    groups = []
    for key in dict.fromkeys(zip(s1["configuration"], s1["span"])):
        groups.append(key)
    for conf, span in groups:
        g = ok[(ok["configuration"] == conf) & (ok["span"] == span)]
        if g.empty:
            continue
        # worst combination at every point: smallest d_min, ties by generation order
        worst = g.sort_values(["d_min_in", "_row"], kind="mergesort").groupby("point", sort=False).head(1)
        worst = worst.sort_values(["d_min_in", "_row"], kind="mergesort").head(max(1, per_group))
        for rank, (_, r) in enumerate(worst.iterrows(), start=1):
            at = s1[s1["point"] == r["point"]]
            nom = env.loc[r["point"]] if r["point"] in env.index else None
            out.append({
                "configuration": conf, "span": span, "rank": rank, "point": r["point"],
                "mach": float(r["mach"]), "altitude_ft": float(r["altitude_ft"]),
                "load_factor": float(r["load_factor"]), "worst_combination": r["combination"],
                "baseline_run_id": r["run_id"], "baseline_d_min_in": float(r["d_min_in"]),
                "baseline_closest_part": r["closest_part"],
                "nominal_d_min_in": float(nom["d_min_in"]) if nom is not None else math.nan,
                "nominal_run_id": nom["run_id"] if nom is not None else "",
                "stage1_failed_at_point": int((at["status"] != "ok").sum()),
            })
    return out


def stage2_tasks(case, fingerprint, problems: list[dict], tasks_by_id: dict, tests=None) -> list[Task]:
    tests = inertial_tests() if tests is None else tests
    out = []
    for i, pr in enumerate(problems):
        base = tasks_by_id[pr["baseline_run_id"]]
        for j, t in enumerate(tests):
            data = {**base.condition, **dict(t.changes)}
            meta = {"combination": pr["worst_combination"], "parameter": t.parameter, "tested_value": t.tested,
                    "value": t.value, "baseline_run_id": pr["baseline_run_id"]}
            out.append(make_task(case, fingerprint, "stage2", f"{t.parameter}={t.value:g}", base.point, data, meta,
                                 seq=i * len(tests) + j))
    return out

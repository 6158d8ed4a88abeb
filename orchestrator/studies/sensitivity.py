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

from .table import table_rows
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
    d_min over the combinations (successful runs only), with the worst combination.

    ``table``: the campaign table, or its rows as dicts in table order (a configuration and span's
    rows alone give that group's points, the same as the whole table: StageTwoFeed)."""
    if isinstance(table, list):
        rows = table
    else:  # the columns read here only, as plain rows: one pass, not a filter per group
        rows = table[PROBLEM_COLUMNS].to_dict("records")
    s1 = [r for r in rows if r["stage"] == "stage1"]
    env: dict = {}
    for r in rows:
        if r["stage"] == "envelope":
            env.setdefault(r["point"], r)
    failed_at: dict = {}
    groups: dict = {}  # (configuration, span) -> [(d_min, row number, row)] of its successful runs
    for n, r in enumerate(s1):
        failed_at[r["point"]] = failed_at.get(r["point"], 0) + (r["status"] != "ok")
        ok = groups.setdefault((r["configuration"], r["span"]), [])
        if r["status"] == "ok" and not _missing(r["d_min_in"]):
            ok.append((float(r["d_min_in"]), n, r))
    out = []
    for (conf, span), runs in groups.items():
        # worst combination at every point: smallest d_min, ties by generation order
        worst: dict = {}
        for key in sorted(runs, key=lambda x: x[:2]):
            worst.setdefault(key[2]["point"], key)
        for rank, (d, _, r) in enumerate(sorted(worst.values(), key=lambda x: x[:2])[:max(1, per_group)], start=1):
            nom = env.get(r["point"])
            out.append({
                "configuration": conf, "span": span, "rank": rank, "point": r["point"],
                "mach": float(r["mach"]), "altitude_ft": float(r["altitude_ft"]),
                "load_factor": float(r["load_factor"]), "worst_combination": r["combination"],
                "baseline_run_id": r["run_id"], "baseline_d_min_in": d,
                "baseline_closest_part": r["closest_part"],
                "nominal_d_min_in": math.nan if nom is None or _missing(nom["d_min_in"]) else float(nom["d_min_in"]),
                "nominal_run_id": nom["run_id"] if nom is not None else "",
                "stage1_failed_at_point": failed_at[r["point"]],
            })
    return out


def _missing(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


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


class StageTwoFeed:
    """Stage 2 of each configuration and span, the moment that group's envelope and stage-1
    records are in (studies/runner.py's ``follow``): while the other groups' stage 1 runs, so no
    worker waits at a barrier between the stages.  A group's problematic points depend on its own
    runs only, so they are the same as those of the whole table (``problematic_points``).

    ``phase1``: the envelope and stage-1 tasks; ``points``: their envelope points; ``records``: the
    run's {run_id: record} (filled by run_tasks before it calls this); ``rows``: table_rows' cache."""

    def __init__(self, case, fingerprint, phase1: list[Task], points, records: dict, per_group: int = 1,
                 tests=None, rows: dict | None = None):
        self.case, self.fingerprint, self.records = case, fingerprint, records
        self.per_group, self.tests = per_group, tests
        self.rows = {} if rows is None else rows
        group_of_point = {p.id: (p.configuration, p.span) for p in points}
        self.by_id = {t.run_id: t for t in phase1}
        self.members: dict = {}  # group -> its tasks
        self.group_of: dict = {}  # run id -> group
        for t in phase1:
            g = group_of_point[t.point]
            self.members.setdefault(g, []).append(t)
            self.group_of[t.run_id] = g
        self.waiting = {g: {t.run_id for t in ts} for g, ts in self.members.items()}
        self.problems: dict = {}  # group -> its problematic points, once known

    def __call__(self, record: dict) -> list[Task]:
        g = self.group_of.get(record.get("run_id"))
        left = self.waiting.get(g)
        if left is None:
            return []
        left.discard(record["run_id"])
        if left:
            return []
        del self.waiting[g]
        self.problems[g] = found = problematic_points(table_rows(self.members[g], self.records, self.rows),
                                                      self.per_group)
        return stage2_tasks(self.case, self.fingerprint, found, self.by_id, self.tests)

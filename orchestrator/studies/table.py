"""The campaign table: one row per release (its task's inputs and its result's columns),
sorted by stage then generation order; built from the stored records, never from memory
alone, so a resumed campaign gives the same table."""

from __future__ import annotations

import math

import pandas as pd

from ..core.results import release_columns
from ..physics.aero_data import COEFFICIENTS
from .tasks import Task


def _f(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


CONDITION_COLUMNS = ("mach", "altitude_ft", "load_factor", "alpha_deg", "configuration", "span", "canards", "wing",
                     "ejection_efficiency", "piston_dX_m", "piston_dY_m", "inertia_scale_xx", "inertia_scale_yy",
                     "inertia_scale_zz", "aircraft_weight_delta_kg", "blend")
META_COLUMNS = ("combination", "parameter", "tested_value", "value", "baseline_run_id")


def table_row(task: Task, rec: dict | None, coefficients) -> dict:
    cond = task.condition
    row = {"run_id": task.run_id, "stage": task.stage, "label": task.label, "point": task.point}
    for k in META_COLUMNS:
        v = task.meta.get(k)
        row[k] = _f(v) if k == "value" else ("" if v is None else str(v))
    for k in CONDITION_COLUMNS:
        v = cond.get(k)
        if k in ("configuration", "span", "canards", "wing", "blend"):
            row[k] = "" if v is None else str(v)
        else:
            row[k] = _f(v)
    deltas = cond.get("aero_deltas") or {}
    for c in coefficients:
        row[f"aero_delta_{c}"] = _f(deltas.get(c, 0.0))
    row["status"] = (rec or {}).get("status", "missing")
    row["reason"] = str((rec or {}).get("reason", "not run") or "")
    row.update(release_columns((rec or {}).get("summary")))
    return row


def table_rows(tasks: list[Task], records: dict, rows: dict | None = None) -> list[dict]:
    """The table's rows as dicts, in its order (stage, then generation order; one per run id).

    ``rows``: {run_id: (record, row)} kept by the caller between tables of the same campaign (a
    configuration and span's rows while stage 1 runs, then the whole table): a run whose record is
    the same object keeps its row."""
    seen = set()
    ordered = []
    for t in sorted(tasks, key=Task.sort_key):
        if t.run_id not in seen:
            seen.add(t.run_id)
            ordered.append(t)
    cache = {} if rows is None else rows
    out = []
    for t in ordered:
        rec = records.get(t.run_id)
        kept = cache.get(t.run_id)
        if kept is None or kept[0] is not rec:
            kept = cache[t.run_id] = (rec, table_row(t, rec, COEFFICIENTS))
        out.append(kept[1])
    return out


def build_table(tasks: list[Task], records: dict, sensitivity_in: float | None = None, rows: dict | None = None):
    """The campaign table: one row per run, sorted by stage then generation order (``rows``:
    table_rows' cache)."""
    df = pd.DataFrame(table_rows(tasks, records, rows))
    if df.empty:
        return df
    part_cols = sorted(c for c in df.columns if c.startswith("d_min_in_"))
    base = [c for c in df.columns if not c.startswith("d_min_in_")]
    df = df[base + part_cols]
    for c in part_cols:
        df[c] = df[c].astype(float)
    if sensitivity_in is not None:
        v = sensitivity_verdicts(df, sensitivity_in)
        at = df.columns.get_loc("pass_nominal") + 1
        df.insert(at, "verdict_sensitivity", v)
        df.insert(at + 1, "pass_sensitivity", (v == "pass").astype(bool))
    return df.reset_index(drop=True)


def sensitivity_verdicts(df: pd.DataFrame, criterion_in: float) -> pd.Series:
    """Each run's verdict against the sensitivity criterion (1 in), as cosim/summary.verdict does
    against the nominal one: fail when it touched or came below the criterion, pass only when its
    minimum is bracketed, inconclusive otherwise, error when it did not complete."""
    out = pd.Series("inconclusive", index=df.index, dtype=object)
    out[df["bracketed"]] = "pass"
    out[df["collision"] | (df["d_min_in"] < criterion_in)] = "fail"
    out[df["status"] != "ok"] = "error"
    return out


def verdict_counts(df: pd.DataFrame, column: str = "verdict") -> dict:
    """{pass, fail, inconclusive, error: number of runs}."""
    counts = df[column].value_counts().to_dict() if len(df) else {}
    return {k: int(counts.get(k, 0)) for k in ("pass", "fail", "inconclusive", "error")}

"""Table 2 of a problematic point and the superposition of its inertial changes.

Paper, "Success Criteria": "The weighted contributions of the inertial parameter
tolerances were superimposed on those of the aerodynamic tolerances."  Combined
d_min = baseline - RSS of the most adverse change of each inertial parameter
(default; reproduces the paper's 1.2 in from its own Table 2: 2.25 - 1.06 = 1.19), or
minus their plain sum (conservative); verdict against the sensitivity criterion
([criteria] sensitivity_in, 1 in).  A parameter's most adverse change is min(0, min
over its tested values of (d_min - baseline)).  ``superpose`` takes any Table 2 (a
DataFrame or a CSV: parameter, tested_value, d_min_in, one baseline row), so results
from anywhere can be superposed.
"""

from __future__ import annotations

import io
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from ..case.loader import CaseError
from ..core.files import read_text_file
from .tolerances import inertial_tests

METHODS = ("rss", "sum")


# the campaign table's columns a Table 2 reads (studies/table.py)
TABLE2_SOURCE_COLUMNS = ["run_id", "stage", "baseline_run_id", "parameter", "tested_value", "value", "d_min_in",
                         "alpha_A_deg", "closest_part", "collision", "status", "reason", "bracketed"]


def sensitivity_table(problem: dict, table, tests=None):
    """The Table 2 of a problematic point: baseline row, then one row per tested value.

    ``table``: the campaign table, or any frame with its TABLE2_SOURCE_COLUMNS (only those are
    filtered: a filter of the whole table costs a take of each of its ~60 columns)."""

    tests = inertial_tests() if tests is None else tests
    names = {t.parameter: t.name for t in tests}
    units = {t.parameter: t.unit for t in tests}
    if len(table.columns) > len(TABLE2_SOURCE_COLUMNS):
        table = table[TABLE2_SOURCE_COLUMNS]
    base = table[table["run_id"] == problem["baseline_run_id"]].iloc[0]
    b = float(base["d_min_in"])
    rows = [{"parameter": "baseline", "tested_value": f"aerodynamics: worst combination ({problem['worst_combination']})",
             "d_min_in": b, "delta_in": 0.0, "parameter_key": "baseline", "value": math.nan, "unit": "",
             "alpha_A_deg": float(base["alpha_A_deg"]), "closest_part": base["closest_part"],
             "collision": bool(base["collision"]), "status": base["status"], "reason": base["reason"],
             "bracketed": bool(base["bracketed"]), "run_id": base["run_id"]}]
    s2 = table[(table["stage"] == "stage2") & (table["baseline_run_id"] == problem["baseline_run_id"])]
    for r in s2.to_dict("records"):
        # a run that did not complete, or whose minimum was not bracketed, has no d_min to superpose
        d = float(r["d_min_in"]) if r["status"] == "ok" and r["bracketed"] else math.nan
        rows.append({"parameter": names.get(r["parameter"], r["parameter"]), "tested_value": r["tested_value"],
                     "d_min_in": d, "delta_in": d - b, "parameter_key": r["parameter"], "value": float(r["value"]),
                     "unit": units.get(r["parameter"], ""), "alpha_A_deg": float(r["alpha_A_deg"]),
                     "closest_part": r["closest_part"], "collision": bool(r["collision"]), "status": r["status"],
                     "reason": r["reason"] if r["bracketed"] else (r["reason"] or "minimum not bracketed"),
                     "bracketed": bool(r["bracketed"]), "run_id": r["run_id"]})
    return pd.DataFrame(rows)


def _norm_col(c: str) -> str:
    c = re.sub(r"[^a-z0-9]+", "_", str(c).strip().lower()).strip("_")
    return {"tested": "tested_value", "value_tested": "tested_value", "d_min": "d_min_in", "dmin_in": "d_min_in",
            "d_min_in_in": "d_min_in", "delta_d_min_in": "delta_in", "delta": "delta_in"}.get(c, c)


def _numbers(df, column: str, source: str) -> pd.Series:
    """A column of numbers; an empty cell (or NaN, NA: what pandas reads as missing) is missing (NaN),
    as a campaign writes a stage-2 run without d_min; any other text is refused, named."""
    out = []
    for i, v in enumerate(df[column].tolist()):
        if v is None or (isinstance(v, float) and math.isnan(v)):
            out.append(math.nan)
            continue
        try:
            out.append(float(v))
        except (TypeError, ValueError):
            raise CaseError(f"{source}: data row {i + 1} ({df['parameter'].iloc[i]}, {df['tested_value'].iloc[i]}), "
                            f"column '{column}': {str(v).strip()!r}: allowed a number of inches, or empty for a "
                            f"run without d_min") from None
    return pd.Series(out, index=df.index, dtype=float)


def read_table2(path):
    """A Table 2 from a CSV: columns parameter, tested_value (or 'tested value'),
    d_min_in (inches); one baseline row (parameter or tested value containing
    'baseline'); optional delta_in, checked against d_min_in - baseline.  An empty
    d_min_in (a run without d_min, as a campaign writes it) makes the superposition
    incomplete; text that is not a number, or an infinite d_min_in, is refused."""

    path = Path(path)
    text = read_text_file(path, "Table 2 CSV")
    try:
        df = pd.read_csv(io.StringIO(text), comment="#", dtype=str, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise CaseError(f"{path}: the Table 2 CSV is empty; it needs a header parameter,tested_value,d_min_in "
                        f"and one baseline row") from None
    except pd.errors.ParserError as err:
        raise CaseError(f"{path}: not a readable CSV ({str(err).strip()})") from None
    df.columns = [_norm_col(c) for c in df.columns]
    missing = [c for c in ("parameter", "tested_value", "d_min_in") if c not in df.columns]
    if missing:
        raise CaseError(f"{path}: missing column(s) {missing}; a Table 2 needs parameter, tested_value, d_min_in "
                        f"(found {list(df.columns)})")
    df["parameter"] = df["parameter"].astype(str).str.strip()
    df["tested_value"] = df["tested_value"].astype(str).str.strip()
    df["d_min_in"] = _numbers(df, "d_min_in", str(path))
    _check_finite(df, str(path))
    _baseline_index(df, str(path))
    if "delta_in" in df.columns:
        b = float(df.loc[_baseline_index(df, str(path)), "d_min_in"])
        delta = _numbers(df, "delta_in", str(path))
        chk = (df["d_min_in"] - b - delta).abs()
        bad = chk[(chk > 0.0051) & delta.notna()]
        if len(bad):
            i = bad.index[0]
            raise CaseError(f"{path}: data row {i + 1} ({df.loc[i, 'parameter']}, {df.loc[i, 'tested_value']}): "
                            f"delta_in {delta[i]} is not d_min_in - baseline = {df.loc[i, 'd_min_in'] - b:.3f}")
    return df


_MISSING = ("", "nan", "na", "null", "none")  # how a run without d_min may be written


def _check_finite(df, source: str) -> None:
    """An infinite d_min_in is no distance, nor is text (a missing one is an empty cell or NaN):
    from a CSV (read_table2) or a DataFrame a caller built alike."""
    raw = df["d_min_in"]
    d = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
    text = np.array([isinstance(v, str) and v.strip().lower() not in _MISSING for v in raw]) & np.isnan(d)
    for i in np.flatnonzero(np.isinf(d) | text):
        shown = d[i] if np.isinf(d[i]) else repr(raw.iloc[i])
        raise CaseError(f"{source}: data row {i + 1} ({df['parameter'].iloc[i]}, {df['tested_value'].iloc[i]}), "
                        f"column 'd_min_in': {shown}: allowed a finite number of inches, or empty for a run "
                        f"without d_min")


def _baseline_index(df, source: str = "Table 2"):
    is_base = (df["parameter"].astype(str).str.contains("baseline", case=False) |
               df["tested_value"].astype(str).str.contains("baseline", case=False))
    idx = list(df.index[is_base])
    if len(idx) != 1:
        raise CaseError(f"{source}: needs exactly one baseline row (parameter or tested value 'baseline'), "
                        f"found {len(idx)}")
    if not math.isfinite(float(df.loc[idx[0], "d_min_in"])):
        raise CaseError(f"{source}: the baseline d_min_in is not a number")
    return idx[0]


def superpose(table2, method: str = "rss", criterion_in: float = 1.0, groups: dict | None = None) -> dict:
    """Superpose the inertial changes of a Table 2 on its aerodynamic baseline.

    table2    DataFrame (columns parameter, tested_value, d_min_in, one baseline
              row) or the path of such a CSV
    method    "rss": baseline - sqrt(sum of squared most adverse changes) (paper);
              "sum": baseline - their plain sum (conservative)
    groups    {group name: [parameter, ...]}: treat several parameters as one
              (its most adverse change is the worst over all their tested values)

    A parameter's most adverse change is min(0, min over its tested values of
    (d_min - baseline)).  A tested value without a d_min (a failed run) makes
    the verdict "incomplete": its change is unknown.
    """

    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    df = read_table2(table2) if isinstance(table2, (str, Path)) else table2.copy()
    source = str(table2) if isinstance(table2, (str, Path)) else "Table 2"
    _check_finite(df, source)
    bi = _baseline_index(df, source)
    baseline = float(df.loc[bi, "d_min_in"])
    rest = df.drop(index=bi)
    member_of = {}
    for gname, members in (groups or {}).items():
        for m in members:
            member_of[m] = gname
    unknown = [m for m in member_of if m not in set(rest["parameter"])]
    if unknown:
        raise CaseError(f"{source}: group member(s) {unknown} are not parameters of the table "
                        f"({sorted(set(rest['parameter']))})")
    contributions = []
    # plain lists: a pandas filter per parameter cost ~1 ms, a campaign superposes every point
    params = rest["parameter"].tolist()
    tested = rest["tested_value"].tolist()
    d_all = pd.to_numeric(rest["d_min_in"], errors="coerce").to_numpy(dtype=float)
    order = list(dict.fromkeys(member_of.get(p, p) for p in params))
    for name in order:
        idx = [i for i, p in enumerate(params) if member_of.get(p, p) == name]
        known = [i for i in idx if not math.isnan(d_all[i])]
        n_missing = len(idx) - len(known)
        if known:
            k = min(known, key=lambda i: d_all[i] - baseline)  # the first of the smallest, as pandas idxmin
            worst_delta = float(d_all[k] - baseline)
            worst_tested = f"{params[k]}: {tested[k]}" if name != params[k] else str(tested[k])
        else:
            worst_delta, worst_tested = math.nan, ""
        adverse = min(0.0, worst_delta) if math.isfinite(worst_delta) else 0.0
        contributions.append({"parameter": name, "members": sorted({params[i] for i in idx}),
                              "n_tested": len(idx), "n_missing": n_missing,
                              "worst_tested_value": worst_tested, "worst_delta_in": worst_delta,
                              "most_adverse_in": adverse})
    adv = np.array([c["most_adverse_in"] for c in contributions], dtype=float)
    rss = float(np.sqrt(np.sum(adv ** 2)))
    total = float(-np.sum(adv))
    combined = {"rss": baseline - rss, "sum": baseline - total}
    incomplete = any(c["n_missing"] for c in contributions)
    if "bracketed" in df.columns and not bool(df.loc[bi, "bracketed"]):
        incomplete = True  # the baseline's d_min is only an upper bound

    def verdict(v):
        return "incomplete" if incomplete else ("pass" if v >= criterion_in else "fail")

    return {
        "baseline_in": baseline, "method": method, "criterion_in": float(criterion_in),
        "rss_in": rss, "sum_in": total,
        "combined_in": combined[method], "combined_rss_in": combined["rss"], "combined_sum_in": combined["sum"],
        "verdict": verdict(combined[method]), "verdict_rss": verdict(combined["rss"]),
        "verdict_sum": verdict(combined["sum"]), "incomplete": incomplete,
        "contributions": contributions,
    }


def format_superposition(res: dict) -> str:
    lines = [f"baseline (worst aerodynamic combination): {res['baseline_in']:.3f} in"]
    w = max([len(c["parameter"]) for c in res["contributions"]] + [9])
    for c in res["contributions"]:
        miss = f"  ({c['n_missing']} run(s) without d_min)" if c["n_missing"] else ""
        lines.append(f"  {c['parameter']:<{w}}  most adverse {c['most_adverse_in']:+.3f} in"
                     + (f"  ({c['worst_tested_value']})" if c["worst_tested_value"] else "") + miss)
    lines.append(f"root-sum-square {res['rss_in']:.3f} in -> combined {res['combined_rss_in']:.3f} in "
                 f"[{res['verdict_rss'].upper()}]")
    lines.append(f"plain sum       {res['sum_in']:.3f} in -> combined {res['combined_sum_in']:.3f} in "
                 f"[{res['verdict_sum'].upper()}]")
    lines.append(f"verdict ({res['method']}, criterion {res['criterion_in']:g} in): {res['verdict'].upper()}")
    return "\n".join(lines)

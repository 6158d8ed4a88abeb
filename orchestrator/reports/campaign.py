"""The campaign report: report.html with its PNG figures (reports/campaign_figures.py), in the
campaign folder.

It opens with the campaign's verdict ("cleared: ...; not cleared: ... and why"), the smallest
d_min against each criterion and the limiting case, then: the verdict of every configuration
and span, the envelope maps (nominal, 3 in; the worst Table 1 combination, 1 in; one colour
scale), Table 1, each problematic point's Table 2 as a tornado, the worst trajectories and
the runs that were not completed.  It reads a studies/campaign.CampaignResult (its tables,
the manifest campaign.json and the worst runs' histories); it never simulates.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..core.files import atomic_write_text
from ..studies.superposition import sensitivity_table
from ..studies.table import verdict_counts
from .campaign_figures import T_ZERO_S, map_norm, plot_envelope_map, plot_tornado, plot_worst_trajectories
from .provenance import provenance_html
from .style import Raw, figure, finite, num, page, summary_block, table, verdict_html

WORST = ("fail", "error", "inconclusive", "pass")


def _worst(verdicts) -> str:
    v = set(verdicts)
    return next((w for w in WORST if w in v), "error")


def _point_words(r) -> str:
    return f"M {r['mach']:g}, {r['altitude_ft']:,.0f} ft, N {r['load_factor']:g} g"


def with_times(env, table):
    """The envelope summary with each point's time of d_min and its stage-1 verdict (from the table)."""
    env = env.copy()
    t = table.set_index("run_id")["t_dmin_s"]
    for col, rid in (("nominal_t_dmin_s", "nominal_run_id"), ("stage1_worst_t_dmin_s", "stage1_worst_run_id")):
        if rid in env:
            env[col] = [float(t.get(r, math.nan)) if isinstance(r, str) and r else math.nan for r in env[rid]]
    s1 = table[table["stage"] == "stage1"]
    if len(s1) and "verdict_sensitivity" in s1:
        v = s1.groupby("point")["verdict_sensitivity"].agg(_worst)
        env["stage1_verdict"] = [v.get(p, "error") for p in env["point"]]
    return env


# -- the verdict of each configuration and span ---------------------------------------------

def group_verdicts(env, sup, crit, until: str) -> list[dict]:
    """Per configuration and span: cleared or not, and why (nominal 3 in everywhere, then the
    superposed d_min under tolerances against 1 in)."""
    out = []
    for (c, s), g in env.groupby(["configuration", "span"], sort=False):
        v = g["nominal_d_min_in"].to_numpy(dtype=float)
        k = int(np.nanargmin(v)) if np.isfinite(v).any() else None
        worst = g.iloc[k] if k is not None else None
        nom = _worst(g["nominal_verdict"]) if "nominal_verdict" in g else "error"
        rows = [r for r in sup if r["configuration"] == c and r["span"] == s]
        srow = min(rows, key=lambda r: r["combined_in"]) if rows else None
        why, verdict = _group_why(g, worst, nom, srow, crit, until)
        out.append({"configuration": c, "span": s, "group": f"{c}/{s}", "verdict": verdict, "why": why,
                    "nominal_min_in": worst["nominal_d_min_in"] if worst is not None else math.nan,
                    "nominal_point": _point_words(worst) if worst is not None else "n/a",
                    "nominal_part": worst["nominal_closest_part"] if worst is not None else "",
                    "nominal_t_s": worst.get("nominal_t_dmin_s", math.nan) if worst is not None else math.nan,
                    "nominal_verdict": nom, "counts": verdict_counts(g, "nominal_verdict"), "sup": srow})
    return out


def _group_why(g, worst, nom, srow, crit, until) -> tuple[str, str]:
    n = len(g)
    if nom == "error":
        k = int((g["nominal_verdict"] == "error").sum())
        return f"{k} of {n} nominal releases not completed", "error"
    if nom == "fail":
        k = int((g["nominal_verdict"] == "fail").sum())
        also = (f"; under tolerances {srow['combined_in']:.2f} in < {crit.sensitivity_in:g} in"
                if srow is not None and srow["verdict"] == "fail" else "")
        return (f"nominal d_min {worst['nominal_d_min_in']:.2f} in < {crit.nominal_in:g} in at {_point_words(worst)},"
                f" {k} of {n} points{also}"), "fail"
    if nom == "inconclusive":
        k = int((g["nominal_verdict"] == "inconclusive").sum())
        return f"{k} of {n} nominal releases inconclusive (minimum not found before the release ended)", "inconclusive"
    if until != "stage2" or srow is None:
        return (f"nominal d_min ≥ {crit.nominal_in:g} in at every point (smallest {worst['nominal_d_min_in']:.2f} in), "
                f"but the tolerances were not run", "inconclusive")
    comb = srow["combined_in"]
    if srow["verdict"] == "incomplete":
        return "under tolerances: a stage-2 run without a bracketed d_min (verdict incomplete)", "inconclusive"
    if srow["verdict"] == "fail":
        return (f"under tolerances {comb:.2f} in < {crit.sensitivity_in:g} in at {_point_words(srow)}: baseline "
                f"{srow['baseline_in']:.2f} in with combination {srow['worst_combination']} minus the "
                f"{srow['method'].upper()} {srow[srow['method'] + '_in']:.2f} in"), "fail"
    return (f"nominal ≥ {crit.nominal_in:g} in everywhere (smallest {worst['nominal_d_min_in']:.2f} in), under "
            f"tolerances {comb:.2f} in ≥ {crit.sensitivity_in:g} in"), "pass"


def campaign_sentence(groups, why: bool = True) -> str:
    """'cleared: ...; not cleared: ... (why)'; an inconclusive or incomplete group is not cleared."""
    ok = [g["group"] for g in groups if g["verdict"] == "pass"]
    bad = [g for g in groups if g["verdict"] != "pass"]
    s = "cleared: " + (", ".join(ok) if ok else "none")
    if bad:
        s += "; not cleared: " + "; ".join(f"{g['group']} ({g['why']})" if why else g["group"] for g in bad)
    return s


def _summary(result, groups, env, crit) -> str:
    verdict = _worst([g["verdict"] for g in groups]) if groups else "error"
    counts = verdict_counts(result.table)
    rows = [("verdict", Raw(verdict_html(verdict) + ": " + html.escape(campaign_sentence(groups))))]
    nom = [g for g in groups if finite(g["nominal_min_in"])]
    if nom:
        g = min(nom, key=lambda x: x["nominal_min_in"])
        rows.append(("d_min, nominal", f"{g['nominal_min_in']:.2f} in ({g['nominal_min_in'] - crit.nominal_in:+.2f} in "
                                       f"against {crit.nominal_in:g} in), {g['group']} at {g['nominal_point']}, "
                                       f"{g['nominal_part']} at t = {num(g['nominal_t_s'], 3, 's')}"))
    sups = [g for g in groups if g["sup"]]
    lim = None
    if sups:
        lim = min(sups, key=lambda x: x["sup"]["combined_in"])
        sp = lim["sup"]
        rows.append(("d_min under tolerances", f"{sp['combined_in']:.2f} in ({sp['combined_in'] - crit.sensitivity_in:+.2f} "
                                               f"in against {crit.sensitivity_in:g} in): baseline {sp['baseline_in']:.2f} in "
                                               f"(combination {sp['worst_combination']}) minus the {sp['method'].upper()} "
                                               f"{sp[sp['method'] + '_in']:.2f} in, {lim['group']} at {_point_words(sp)}"))
    rows.append(("criteria", f"d_min ≥ {crit.nominal_in:g} in with nominal aerodynamics at every envelope point; "
                             f"≥ {crit.sensitivity_in:g} in under tolerances (paper, Success Criteria)"))
    rows += _limiting_rows(result, groups, lim, crit)
    rows.append(("releases", f"{len(result.table)}: {counts['pass']} pass, {counts['fail']} fail, "
                             f"{counts['inconclusive']} inconclusive, {counts['error']} not completed (each against "
                             f"the nominal {crit.nominal_in:g} in criterion)"))
    head = campaign_sentence(groups, why=False)
    return summary_block(f"Separation campaign: {result.case.name}", verdict, head, rows)


def _limiting_rows(result, groups, lim, crit) -> list:
    """Margin, limiting part and time, limiting case: the smallest margin against either criterion."""
    cands = []
    for g in groups:
        if finite(g["nominal_min_in"]):
            cands.append((g["nominal_min_in"] - crit.nominal_in, g, "nominal"))
        if g["sup"]:
            cands.append((g["sup"]["combined_in"] - crit.sensitivity_in, g, "tolerances"))
    if not cands:
        return [("margin", "not established: no completed release")]
    m, g, kind = min(cands, key=lambda x: x[0])
    if kind == "nominal":
        part, t, case = g["nominal_part"], g["nominal_t_s"], f"{g['group']}, nominal aerodynamics, {g['nominal_point']}"
    else:
        sp = g["sup"]
        base = result.table[result.table["run_id"] == sp.get("baseline_run_id")]
        part = base["closest_part"].iloc[0] if len(base) else ""
        t = float(base["t_dmin_s"].iloc[0]) if len(base) else math.nan
        case = (f"{g['group']} at {_point_words(sp)}: combination {sp['worst_combination']} with the inertial "
                f"tolerances superposed")
    return [("margin", f"{m:+.2f} in (the smallest, {'nominal' if kind == 'nominal' else 'under tolerances'})"),
            ("limiting part and time", f"{part or 'n/a'} at t = {num(t, 3, 's')}"), ("limiting case", case)]


# -- sections --------------------------------------------------------------------------------

def _groups_section(groups, crit) -> str:
    rows = []
    for g in groups:
        sp = g["sup"] or {}
        c = g["counts"]
        word = {"pass": "CLEARED", "fail": "NOT CLEARED"}.get(g["verdict"])
        tol = (f"{sp['baseline_in']:.2f} - {sp[sp['method'] + '_in']:.2f} = {sp['combined_in']:.2f}"
               if sp else "not run")
        rows.append([g["group"], Raw(verdict_html(g["verdict"], word)), g["why"],
                     f"{c['pass']} / {c['fail']} / {c['inconclusive']} / {c['error']}", tol])
    return ("<h2>Verdict of each configuration and span</h2>"
            f"<p>Cleared: nominal d_min &ge; {crit.nominal_in:g} in at every envelope point, and the superposed d_min "
            f"under tolerances (worst Table 1 combination at the problematic point, minus the root-sum-square of "
            f"each inertial parameter's most adverse change, paper Table 2) &ge; {crit.sensitivity_in:g} in. An "
            f"inconclusive release (its minimum not found before it ended) is never counted as a pass.</p>"
            + table(["configuration/span", "verdict", "why", "nominal releases: pass / fail / inconclusive / "
                     "not completed", "under tolerances: baseline - RSS [in]"], rows, numeric=(4,)))


def _maps_section(result, env, crit) -> str:
    case = result.case
    has_s1 = "stage1_worst_d_min_in" in env.columns
    cols = [env["nominal_d_min_in"]] + ([env["stage1_worst_d_min_in"]] if has_s1 else [])
    norm = map_norm(*cols)
    out = Path(result.out)
    plot_envelope_map(env, "nominal_d_min_in", "nominal_verdict", "nominal_t_dmin_s", crit.nominal_in,
                      f"Nominal aerodynamics: d_min against the {crit.nominal_in:g} in criterion",
                      out / "envelope_nominal.png", norm)
    n0 = int((env.get("nominal_t_dmin_s", pd.Series(dtype=float)) <= T_ZERO_S).sum())
    html_ = (f"<h2>The envelope</h2><p>Both maps share one colour scale (d_min in inches); each has its own "
             f"criterion as the red contour: {crit.nominal_in:g} in for nominal aerodynamics, "
             f"{crit.sensitivity_in:g} in for the worst Table 1 combination (the sensitivity criterion). Mach and "
             f"altitude are drawn at their true spacing. A ringed point has its minimum at t = 0: the carriage gap, "
             f"the store only moved away from there ({n0} of {len(env)} points nominally).</p>"
             + figure("envelope_nominal.png", f"{case.name}: nominal d_min over the envelope"))
    if has_s1:
        plot_envelope_map(env, "stage1_worst_d_min_in", "stage1_verdict", "stage1_worst_t_dmin_s",
                          crit.sensitivity_in, f"Stage 1, worst Table 1 combination: d_min against the "
                          f"{crit.sensitivity_in:g} in criterion (letter: the combination)", out / "envelope_stage1.png",
                          norm, label_col="stage1_worst_combination")
        html_ += figure("envelope_stage1.png", "Stage 1: at each point the worst of the Table 1 combinations")
    return html_


def _table1_section(out: Path) -> str:
    """Table 1 as the campaign used it (campaign.json)."""
    try:
        tol = json.loads((Path(out) / "campaign.json").read_text()).get("tolerances")
    except (OSError, ValueError):
        tol = None
    if not tol:
        return ""
    combos = list(tol["combinations"])
    rows = [[c, f"{d:g}"] + [{1: "+", -1: "-", 0: "0"}[tol["combinations"][k][i]] for k in combos]
            for i, (c, d) in enumerate(zip(tol["coefficients"], tol["deltas"]))]
    return ("<h3>Table 1: the aerodynamic tolerance combinations</h3><p>Each combination adds &plusmn;&Delta; to the "
            "zero-incidence coefficients C_*0 along the whole trajectory (paper, Sensitivity Analysis); the letter "
            "on the stage-1 map is the combination that gave the smallest d_min there.</p>"
            + table(["coefficient", "tolerance Δ [1]"] + [f"combination {k}" for k in combos], rows, numeric=(1,)))


def _problems_section(problems) -> str:
    if not problems:
        return ""
    rows = [[p["configuration"], p["span"], p["rank"], _point_words(p), p["worst_combination"],
             num(p["baseline_d_min_in"]), p["baseline_closest_part"], num(p["nominal_d_min_in"])] for p in problems]
    return ("<h3>Problematic points (the smallest stage-1 d_min of each configuration and span)</h3>"
            + table(["configuration", "span", "rank", "point", "worst combination", "worst d_min [in]",
                     "closest part", "nominal d_min [in]"], rows, numeric=(5, 7)))


def _stage2_sections(out: Path, problems, superposition, table_) -> list[str]:
    sections = ["<h2>Stage 2: inertial tolerances at the problematic points (paper, Table 2)</h2>"
                "<p>One row per parameter: bars from the aerodynamic baseline (the worst Table 1 combination) to "
                "each tested value's d_min; the hatched bar is the parameter's most adverse change; on the right, "
                "that change and its share of the root-sum-square. The bottom rows superpose them.</p>"]
    for pr, sj in zip(problems, superposition):
        t2 = sensitivity_table(pr, table_)
        name = f"tornado_{pr['configuration']}_{pr['span']}" + (f"_{pr['rank']}" if pr["rank"] > 1 else "")
        title = (f"{pr['configuration']}, span {pr['span']}, {_point_words(pr)}, baseline: combination "
                 f"{pr['worst_combination']}")
        plot_tornado(t2, sj, title, out / f"{name}.png")
        rows = [[r["parameter"], r["tested_value"], num(r["d_min_in"]), num(r["delta_in"], sign=True),
                 num(r["alpha_A_deg"]), r["closest_part"],
                 "completed" if r["status"] == "ok" else f"not completed: {r['reason']}"] for _, r in t2.iterrows()]
        link = pr.get("sensitivity_csv", "")
        sections.append(
            f"<h3>{html.escape(title)}: {verdict_html(sj['verdict'])} (baseline {sj['baseline_in']:.2f} in minus "
            f"{sj['method'].upper()} {sj[sj['method'] + '_in']:.2f} in = {sj['combined_in']:.2f} in against "
            f"{sj['criterion_in']:g} in)</h3>" + figure(f"{name}.png")
            + f"<details><summary>Table 2 rows ({len(t2)}), <a href=\"{html.escape(link)}\">{html.escape(link)}</a>"
              f"</summary>"
            + table(["parameter", "tested value", "d_min [in]", "change [in]", "alpha_A [deg]", "closest part",
                     "run"], rows, numeric=(2, 3, 4)) + "</details>")
    return sections


def run_words(t, s) -> str:
    """A worst run's name with its units: configuration, span, what was changed, point, d_min."""
    c = t.condition
    comb = s.get("_combination") or t.meta.get("combination", "")
    what = {"envelope": "nominal aerodynamics", "stage1": f"combination {comb}",
            "stage2": f"combination {comb} + {t.meta.get('tested_value', t.label)}"}.get(t.stage, t.label)
    return (f"{c['configuration']}/{c['span']} {what}, M {c['mach']:g}, {c['altitude_ft']:,.0f} ft: "
            f"{num(s.get('d_min_in'))} in")


def _worst_section(out: Path, histories, table_, crit) -> str:
    runs, mism = [], []
    comb = _baseline_combinations(table_)
    for t, h, s in histories:
        row = table_[table_["run_id"] == t.run_id].iloc[0]
        s = {**s, "_combination": comb.get(t.run_id, row.get("combination", "")),
             "_verdict_s": row.get("verdict_sensitivity", "error")}
        runs.append((run_words(t, s), h, s))
        if not (s.get("d_min_in") == row["d_min_in"]):
            mism.append(f"{t.run_id[:12]}: stored {num(row['d_min_in'], 4)} in, re-run {num(s.get('d_min_in'), 4)} in")
    plot_worst_trajectories(runs, out / "worst_trajectories.png", crit.sensitivity_in)
    note = ("<p class=\"fail\">Re-runs differ from the stored results: " + html.escape("; ".join(mism)) + "</p>"
            if mism else "<p>Re-run with the time history recorded; each re-run reproduces its stored d_min "
                         "exactly.</p>")
    rows = [[label, t.stage, num(s.get("d_min_in")), s.get("closest_part") or "n/a",
             num(s.get("t_dmin_s"), 3), "yes" if s.get("collision") else "no", Raw(verdict_html(s["_verdict_s"]))]
            for (label, _h, s), (t, _h2, _s2) in zip(runs, histories)]
    return ("<h2>The worst trajectories</h2>" + note
            + table(["run", "stage", "d_min [in]", "closest part", "t of d_min [s]", "contact",
                     f"verdict against {crit.sensitivity_in:g} in"], rows, numeric=(2, 4))
            + figure("worst_trajectories.png"))


def _baseline_combinations(table_) -> dict:
    """{stage-2 run id: the Table 1 combination of its baseline}."""
    comb = table_.set_index("run_id")["combination"].to_dict()
    s2 = table_[table_["stage"] == "stage2"]
    return {r: comb.get(b, "") for r, b in zip(s2["run_id"], s2["baseline_run_id"])}


def _failed_section(table_) -> str:
    f = table_[table_["status"] != "ok"]
    if not len(f):
        return ""
    rows = [[r["run_id"][:12], r["stage"], r["point"], r["label"], r["reason"]] for _, r in f.iterrows()]
    return (f"<h2>Releases not completed ({len(f)})</h2><p>Recorded with their reason; the campaign went on.</p>"
            + table(["run", "stage", "point", "run label", "reason"], rows))


def _provenance_section(result, table_) -> str:
    """This session's provenance, and the commits that computed the table's releases when there were several."""
    commits = (table_["prov_git"].replace("", "unknown").value_counts(sort=False).to_dict()
               if "prov_git" in table_ and len(table_) else {})
    return ("<h2>Provenance</h2><p>The program, code and FMU files of this session; every release's own are in "
            "the <code>prov_*</code> columns of the campaign table.</p>" + provenance_html(result.provenance, commits))


def write_campaign_report(result) -> Path:
    """report.html and its figures in the campaign folder, from a CampaignResult."""
    out = Path(result.out)
    case = result.case
    table_, crit = result.table, case.spec.criteria
    env = with_times(result.envelope, table_)
    until = "stage2" if result.superposition else ("stage1" if "stage1_worst_d_min_in" in env else "envelope")
    groups = group_verdicts(env, result.superposition or [], crit, until)
    sections = [_groups_section(groups, crit), _maps_section(result, env, crit)]
    if "stage1_worst_d_min_in" in env:
        sections += [_table1_section(out), _problems_section(result.problems)]
    sections += _stage2_sections(out, result.problems, result.superposition, table_)
    if result.histories:
        sections.append(_worst_section(out, result.histories, table_, crit))
    sections.append(_failed_section(table_))
    sections.append(_provenance_section(result, table_))
    files = ["campaign_table.parquet", "campaign_table.csv", "envelope_summary.csv", "problematic_points.csv",
             "superposition.csv", "superposition.json", "campaign.json"]
    links = " ".join(f'<a href="{x}">{x}</a>' for x in files if (out / x).is_file())
    sections.append(f"<h2>Files</h2><p>{len(table_)} releases; stages: {', '.join(dict.fromkeys(table_['stage']))}; "
                    f"simulated time up to {case.spec.simulation.t_end_s:g} s per release. Run identifiers are "
                    f"SHA-256 of the case fingerprint, the simulation settings, the stage and the condition; the "
                    f"tables are rebuilt from the release records in <code>runs/records.jsonl</code>.</p><p>{links}</p>")
    summary = _summary(result, groups, env, crit)
    verdict = _worst([g["verdict"] for g in groups]) if groups else "error"
    atomic_write_text(out / "report.html", page(f"Campaign {verdict.upper()}: {case.name}", summary,
                                                "\n".join(s for s in sections if s)))
    return out / "report.html"

"""The release-envelope boundary of a case: where d_min equals the criterion over Mach x altitude.

One configuration and store span; the other condition fields from the case's [nominal] and
the command's flags.  Criterion (paper, "Success Criteria"):

    nominal      d_min at nominal aerodynamics against [criteria] nominal_in (3 in);
    sensitivity  the smallest d_min over the Table 1 combinations (stage 1 of the paper's
                 sensitivity analysis: one release per combination at each point) against
                 [criteria] sensitivity_in (1 in).

The search is studies/boundary.search_boundary (Gaussian-process active learning); every
release is a campaign task of stage "boundary" (resumable, the same on any executor).  A
release that is not conclusive (outside the aerodynamic data, failed, inconclusive) enters
with d_min = 0, so the region it lies in counts as unsafe (studies/evaluation.py).

``dense_grid`` runs an n x n grid of the same domain for validation (the issue's check: the
boundary within a quarter of the grid spacing with at most a quarter of its releases).

Files (``write_boundary``): ``boundary.csv`` (points on the boundary with their 95 %
half-width along the normal), ``boundary.json`` (n_releases, the method, the settings,
the domain, how the search stopped, the validation if any), ``evaluated.csv`` (every point
evaluated), ``surface.csv`` (the final mean and sd of d_min on a grid, for the map),
``grid.csv`` (the dense grid, if run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..case.loader import CaseError, validate_condition
from ..case.schema import bounds_text, in_condition_bounds
from ..core.files import atomic_write, write_json
from .boundary import (BoundaryResult, BoundarySettings, contour_distance, grid_contour, level_curves, normalise,
                       physical, search_boundary)
from .evaluation import ReleaseEvaluator
from .tolerances import case_tolerances_path, read_aero_tolerances

STAGE = "boundary"
CRITERIA = ("nominal", "sensitivity")
METHOD = ("Gaussian-process regression of d_min (scikit-learn, Matern 5/2) with batch active learning: "
          "straddle criterion, kriging-believer batches, stop when the 95 % band is within the tolerance")


@dataclass
class BoundaryStudy:
    result: BoundaryResult
    evaluated: pd.DataFrame
    boundary: pd.DataFrame
    surface: pd.DataFrame
    manifest: dict
    grid: pd.DataFrame | None = None


def domain_bounds(case, mach_range=None, altitude_range=None, base: dict | None = None) -> np.ndarray:
    """[[M_lo, M_hi], [H_lo_ft, H_hi_ft]]: the given ranges, else the case's [envelope] extent.  A
    given range must lie inside what a condition allows (the altitude bounds of case/schema.Condition)
    and, with the base condition ``base``, inside the Mach range of its aerodynamic data: a domain
    where no release can run is no boundary study."""
    env = case.spec.envelope
    m = list(mach_range) if mach_range else ([min(env.mach), max(env.mach)] if env else None)
    h = list(altitude_range) if altitude_range else ([min(env.altitude_ft), max(env.altitude_ft)] if env else None)
    if m is None or h is None:
        raise CaseError(f"{case.file}: no [envelope] to take the domain from; give --mach-range and --altitude-range")
    for name, (lo, hi) in (("--mach-range", m), ("--altitude-range", h)):
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise CaseError(f"{name}: LOW must be below HIGH, got {lo} {hi}")
    if altitude_range and not all(in_condition_bounds("altitude_ft", v) for v in h):
        raise CaseError(f"--altitude-range {h[0]:g} {h[1]:g}: allowed within {bounds_text('altitude_ft')} ft")
    if base is not None:  # a given range, or the [envelope]'s: the releases must be able to run
        data = case.aero_data(validate_condition(case, base, source="base condition"))
        lo, hi = data.mach_range
        if not lo <= m[0] < m[1] <= hi:
            given = f"--mach-range {m[0]:g} {m[1]:g}" if mach_range else \
                f"{case.file}: field 'envelope.mach' (the domain without --mach-range): {m[0]:g} to {m[1]:g}"
            raise CaseError(f"{given}: allowed within the aerodynamic data [{lo:g}, {hi:g}] "
                            f"({Path(data.carriage_source).name}, {Path(data.freestream_source).name})")
    return np.array([m, h], dtype=float)


def check_criterion(case, criterion: str, tolerances=None) -> None:
    """The criterion is known and, for "sensitivity", its Table 1 reads (before any folder is made)."""
    if criterion not in CRITERIA:
        raise CaseError(f"--criterion must be one of {CRITERIA}, got {criterion!r}")
    if criterion == "sensitivity":
        read_aero_tolerances(tolerances or case_tolerances_path(case))


class PointEvaluator:
    """d_min at (Mach, altitude) points: one release (nominal) or one per Table 1 combination
    (sensitivity, the smallest), run as one batch."""

    def __init__(self, evaluator: ReleaseEvaluator, base: dict, criterion: str, tolerances=None):
        if criterion not in CRITERIA:
            raise CaseError(f"--criterion must be one of {CRITERIA}, got {criterion!r}")
        self.ev, self.base, self.criterion = evaluator, dict(base), criterion
        crit = evaluator.case.spec.criteria
        self.level_in = crit.nominal_in if criterion == "nominal" else crit.sensitivity_in
        self.combos = {"nominal": {}}
        if criterion == "sensitivity":
            t1 = read_aero_tolerances(tolerances or case_tolerances_path(evaluator.case))
            self.combos = {c: t1.deltas_for(c) for c in t1.names}
        self.rows: list = []

    def conditions(self, P) -> tuple[list, list]:
        conds, labels = [], []
        for M, H in np.asarray(P, dtype=float):
            for name, deltas in self.combos.items():
                d = dict(self.base.get("aero_deltas") or {})
                for c, v in deltas.items():
                    d[c] = d.get(c, 0.0) + v
                conds.append({**self.base, "mach": float(M), "altitude_ft": float(H), "aero_deltas": d})
                labels.append(f"M{M:.6g}/H{H:.6g}/{name}")
        return conds, labels

    def __call__(self, P, stage: str = STAGE, iteration: int = -1) -> np.ndarray:
        P = np.asarray(P, dtype=float)
        conds, labels = self.conditions(P)
        outs = self.ev.run(stage, conds, f"{self.base['configuration']}/{self.base['span']}", labels=labels)
        k = len(self.combos)
        vals = []
        for i, (M, H) in enumerate(P):
            group = outs[i * k:(i + 1) * k]
            j = int(np.argmin([o.value_in() for o in group]))
            worst = group[j]
            vals.append(worst.value_in())
            self.rows.append({"stage": stage, "mach": M, "altitude_ft": H, "d_min_in": worst.value_in(),
                              "combination": list(self.combos)[j], "closest_part": worst.closest_part,
                              "conclusive": all(o.conclusive for o in group),
                              "not_conclusive": sum(not o.conclusive for o in group),
                              "reason": "; ".join(sorted({o.reason for o in group if not o.conclusive})),
                              "pass": bool(worst.value_in() >= self.level_in and all(o.conclusive for o in group))})
        return np.array(vals)


def boundary_table(res: BoundaryResult) -> pd.DataFrame:
    span = res.bounds[:, 1] - res.bounds[:, 0]
    h = res.halfwidth
    return pd.DataFrame({
        "mach": res.curve[:, 0] if len(res.curve) else [], "altitude_ft": res.curve[:, 1] if len(res.curve) else [],
        "d_min_sd_in": res.curve_sd, "halfwidth95_norm": h,
        "halfwidth95_mach": np.abs(h * res.normal[:, 0]) * span[0] if len(h) else [],
        "halfwidth95_ft": np.abs(h * res.normal[:, 1]) * span[1] if len(h) else []})


def surface_table(res: BoundaryResult, n: int = 61) -> pd.DataFrame:
    g = np.linspace(0.0, 1.0, n)
    gx, gy = np.meshgrid(g, g)
    P = physical(np.column_stack([gx.ravel(), gy.ravel()]), res.bounds)
    mu, sd = res.predict(P)
    return pd.DataFrame({"mach": P[:, 0], "altitude_ft": P[:, 1], "d_min_mean_in": mu, "d_min_sd_in": sd})


def dense_grid(points: PointEvaluator, bounds, n: int) -> pd.DataFrame:
    """An n x n grid of the domain (rows by altitude, then Mach), evaluated as one batch."""
    g = np.linspace(0.0, 1.0, n)
    gx, gy = np.meshgrid(g, g)
    P = physical(np.column_stack([gx.ravel(), gy.ravel()]), bounds)
    v = points(P, stage="boundary_grid")
    return pd.DataFrame({"i": np.tile(np.arange(n), n), "j": np.repeat(np.arange(n), n), "mach": P[:, 0],
                         "altitude_ft": P[:, 1], "d_min_in": v})


def validate(res: BoundaryResult, grid: pd.DataFrame, n: int, n_releases: int, grid_releases: int) -> dict:
    """The search's boundary against the dense grid's (normalised units; spacing 1/(n-1))."""
    V = grid.sort_values(["j", "i"])["d_min_in"].to_numpy().reshape(n, n)
    ref = grid_contour(V, res.level)
    fine = 201
    g = np.linspace(0.0, 1.0, fine)
    gx, gy = np.meshgrid(g, g)
    mu, _ = res.predict(physical(np.column_stack([gx.ravel(), gy.ravel()]), res.bounds))
    found = level_curves(mu.reshape(fine, fine), res.level)
    d = contour_distance(found, ref)
    h = 1.0 / (n - 1)
    ok_d = math.isfinite(d["hausdorff"]) and d["hausdorff"] <= 0.25 * h
    return {"grid_points_per_axis": n, "grid_spacing_norm": h, "grid_releases": grid_releases,
            "search_releases": n_releases, "release_ratio": n_releases / grid_releases, **d,
            "hausdorff_over_spacing": d["hausdorff"] / h if math.isfinite(d["hausdorff"]) else math.nan,
            "within_quarter_spacing": bool(ok_d), "at_most_quarter_releases": bool(n_releases <= grid_releases / 4),
            "grid_boundary_points": int(sum(len(s) for s in ref))}


def run_boundary(evaluator: ReleaseEvaluator, base: dict, criterion: str, bounds, settings: BoundarySettings,
                 tolerances=None, grid_n: int = 0) -> BoundaryStudy:
    points = PointEvaluator(evaluator, base, criterion, tolerances)
    res = search_boundary(lambda P: points(P), bounds, points.level_in, settings)
    n_rel = evaluator.count(STAGE)
    manifest = {
        "n_releases": n_rel, "n_points": int(len(res.X)), "releases_per_point": len(points.combos),
        "method": METHOD, "settings": settings.to_dict(), "criterion": criterion, "criterion_in": points.level_in,
        "combinations": list(points.combos), "domain": {"mach": list(bounds[0]), "altitude_ft": list(bounds[1])},
        "converged": res.converged, "stop_reason": res.stop_reason, "band_halfwidth_norm": res.band_halfwidth,
        "boundary_points": int(len(res.curve)), "history": res.history,
        "n_not_conclusive": int(sum(r["not_conclusive"] for r in points.rows)),
        "kernel": str(res.gp.kernel_), "uncertainty": "halfwidth95: 1.96 sd / |grad mean| along the normal",
    }
    grid = None
    if grid_n:
        grid = dense_grid(points, bounds, grid_n)
        manifest["validation"] = validate(res, grid, grid_n, n_rel, evaluator.count("boundary_grid"))
    _not_completed(manifest, evaluator.not_completed())
    ev = pd.DataFrame(points.rows)
    it = np.r_[res.iteration, np.full(max(0, len(ev) - len(res.iteration)), -1)]
    ev.insert(0, "iteration", it[:len(ev)])
    return BoundaryStudy(res, ev, boundary_table(res), surface_table(res), manifest, grid)


def _not_completed(manifest: dict, failed: dict) -> None:
    """Releases that could not be completed enter the search as contacts (d_min = 0): where they lie,
    d_min is not known, so neither is the boundary; the search is not converged whatever it found
    ("no boundary in the domain" from releases that all failed is no finding)."""
    manifest["releases_not_completed"] = failed
    if failed:
        n = sum(failed.values())
        reason, k = max(failed.items(), key=lambda kv: kv[1])
        manifest["converged"] = False
        manifest["stop_reason"] = (f"{n} release(s) could not be completed (e.g. {k}: {reason}); d_min is not "
                                   f"known there, so the boundary is not located (search: {manifest['stop_reason']})")


def write_boundary(out, study: BoundaryStudy, inputs: dict) -> None:
    write = [("boundary.csv", study.boundary), ("evaluated.csv", study.evaluated), ("surface.csv", study.surface)]
    if study.grid is not None:
        write.append(("grid.csv", study.grid))
    for name, df in write:
        atomic_write(out / name, lambda tmp, df=df: df.to_csv(tmp, index=False))
    write_json(out / "boundary.json", {**study.manifest, **inputs})


__all__ = ["run_boundary", "write_boundary", "domain_bounds", "BoundaryStudy", "PointEvaluator", "normalise"]

"""Commands of the probabilistic studies: montecarlo, boundary."""

from __future__ import annotations

from pathlib import Path

from ..case.loader import CaseError, load_case
from ..core.errors import EXIT_PASS, EXIT_SIMULATION
from ..studies.boundary import BoundarySettings
from ..studies.executors import SerialExecutor
from ..studies.probabilistic import run_boundary_study, run_montecarlo_study
from ..studies.tolerance_distributions import parse_shifts
from .common import check_t_end, condition_from_args
from .log import to_stderr


def _base_changes(args, swept=()) -> dict:
    """The condition fields the flags change from the case's [nominal]."""
    given = [f"--{f.replace('_', '-')}" for f in swept if getattr(args, f, None) is not None]
    if given:
        raise CaseError(f"{' and '.join(given)}: swept by this command; use --mach-range / --altitude-range")
    if getattr(args, "workers", None) is not None and args.workers < 1:
        raise CaseError("--workers must be >= 1")
    check_t_end(args.t_end)
    case = load_case(args.case)
    nominal = case.spec.nominal.model_dump()
    cond = condition_from_args(case, args).model_dump()
    return {k: v for k, v in cond.items() if nominal.get(k) != v}


def _simulation(args) -> dict | None:
    return {"t_end_s": args.t_end} if args.t_end is not None else None


def _interrupted(out) -> int:
    to_stderr(f"\ninterrupted: every finished release is stored in {Path(out) / 'runs'}; run the same command "
              f"again to resume", flush=True)
    return 130


def _print_montecarlo(res) -> None:
    e = res.mc.summary
    print(f"{e['n_samples']} samples: P(d_min < {e['criterion_in']:g} in) = {e['p_dmin_below_criterion']:.4g} "
          f"(95 % exact interval [{e['ci95_low']:.3g}, {e['ci95_high']:.3g}]), P(collision) = {e['p_collision']:.4g}; "
          f"{e['n_not_conclusive']} not conclusive (counted as violations)")
    print(f"  d_min: min {e['d_min_in_min']:.3f} in, mean {e['d_min_in_mean']:.3f} in, sd {e['d_min_in_std']:.3f} in")
    if res.subset is not None:
        s = res.subset
        print(f"  subset simulation: P = {s.probability:.3g} (95 % [{s.ci95_low:.3g}, {s.ci95_high:.3g}], "
              f"c.o.v. {s.cov:.2f}) from {s.n_releases} releases in {len(s.thresholds_in)} level(s)")
    if res.sobol is not None:
        top = res.sobol.indices.sort_values("ST", ascending=False).head(3)
        print("  largest total Sobol indices: " + ", ".join(f"{r.parameter} {r.ST:.2f}+-{r.ST_conf:.2f}"
                                                             for r in top.itertuples()))
    for note in res.disagreements:
        print(f"  Sobol vs OAT: {note}")
    run = res.manifest["run"]
    print(f"  {run['releases']} releases ({run['executed_this_session']} run now, {run['reused_from_store']} from "
          f"the store) in {run['wall_s']:.1f} s; {res.out / 'montecarlo.json'}")
    if res.report:
        print(f"report {res.report}")


def cmd_montecarlo(args) -> int:
    executor = SerialExecutor() if args.serial else None
    try:
        if args.samples < 1:
            raise CaseError("--samples must be >= 1")
        if args.sobol < 0 or args.subset < 0:
            raise CaseError("--sobol and --subset must be >= 0")
        res = run_montecarlo_study(
            args.case, args.out, base_changes=_base_changes(args), samples=args.samples, seed=args.seed,
            sampler=args.sampler, tolerances=args.tolerances, shifts=parse_shifts(args.shift),
            sobol_base=args.sobol, oat=not args.no_oat, subset_per_level=args.subset, executor=executor,
            workers=args.workers, scheduler=args.scheduler, simulation=_simulation(args),
            progress=not args.no_progress)
        if not args.no_report:
            from ..reports.montecarlo import write_montecarlo_report  # matplotlib only for the report

            res.report = write_montecarlo_report(res)
    except KeyboardInterrupt:
        return _interrupted(args.out)
    finally:
        if executor is not None:
            executor.close()
    _print_montecarlo(res)
    return _not_completed_code(res.not_completed)


def _print_boundary(res) -> None:
    m = res.manifest
    print(f"{m['n_releases']} releases at {m['n_points']} points: {m['stop_reason']}; "
          f"{m['boundary_points']} boundary points (95 % band half-width {m['band_halfwidth_norm']:.4f} of the domain)")
    v = m.get("validation")
    if v:
        print(f"  dense grid {v['grid_points_per_axis']}x{v['grid_points_per_axis']} ({v['grid_releases']} releases): "
              f"distance between the boundaries {v['hausdorff']:.4f} = {v['hausdorff_over_spacing']:.2f} grid spacing "
              f"(aim <= 0.25), releases {v['release_ratio']:.2f} of the grid's (aim <= 0.25)")
    report = f"; report {res.report}" if res.report else ""
    print(f"  {res.out / 'boundary.csv'}, {res.out / 'boundary.json'}{report}")


def cmd_boundary(args) -> int:
    executor = SerialExecutor() if args.serial else None
    try:
        changes = _base_changes(args, swept=("mach", "altitude_ft"))
        settings = BoundarySettings(initial=args.initial, batch=args.batch, max_evaluations=args.max_points,
                                    tolerance=args.tolerance, seed=args.seed)
        if min(args.initial, args.batch, args.max_points) < 1 or args.grid < 0 or not 0 < args.tolerance < 1:
            raise CaseError("--initial, --batch and --max-points must be >= 1, --grid >= 0, 0 < --tolerance < 1")
        case = load_case(args.case)
        conf = changes.pop("configuration", case.spec.nominal.configuration)
        span = changes.pop("span", case.spec.nominal.span)
        res = run_boundary_study(
            args.case, args.out, configuration=conf, span=span, criterion=args.criterion, base_changes=changes,
            mach_range=args.mach_range, altitude_range=args.altitude_range, settings=settings, grid=args.grid,
            tolerances=args.tolerances, executor=executor, workers=args.workers, scheduler=args.scheduler,
            simulation=_simulation(args), progress=not args.no_progress)
        if not args.no_report:
            from ..reports.boundary import write_boundary_report

            res.report = write_boundary_report(res)
    except KeyboardInterrupt:
        return _interrupted(args.out)
    finally:
        if executor is not None:
            executor.close()
    _print_boundary(res)
    return _not_completed_code(res.not_completed)


def _not_completed_code(failed: dict, shown: int = 3) -> int:
    """0 when every release ran (whatever its result); 3 when some could not be completed, with the
    most frequent reasons (README, exit codes)."""
    if not failed:
        return EXIT_PASS
    print(f"  {sum(failed.values())} release(s) could not be completed:")
    for reason, n in sorted(failed.items(), key=lambda kv: -kv[1])[:shown]:
        print(f"    ({n}) {reason}")
    return EXIT_SIMULATION

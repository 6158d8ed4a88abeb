"""Commands of the analysis capabilities: cts (CTS comparison), tune (flight-test tuning)."""

from __future__ import annotations

from pathlib import Path

from ..case.loader import CaseError, load_case
from ..cosim.contracts import FMUContractError
from ..reports.cts import write_cts_report
from ..reports.tuning import write_tuning_report
from ..studies.cts import compare_cts
from ..studies.trajectory_files import TrajectoryError, read_cts_trajectory
from ..studies.tuning import TuningError, load_tuning_spec, read_measured, tune, write_tuning_results
from .common import condition_from_args, error


def cmd_cts(args) -> int:
    try:
        case = load_case(args.case)
        traj = read_cts_trajectory(args.trajectory)
        # the CTS file's '# condition:' line is the base; command-line options change it
        cond = condition_from_args(case, args, base=traj.condition, origin=f"{args.trajectory} ('# condition:' line)")
        cmp = compare_cts(case, cond, traj, args.carriage, threshold_in=args.threshold_in,
                          store_fmu=args.store_fmu, ejector_fmu=args.ejector_fmu, t_end_s=args.t_end)
        write_cts_report(args.out, cmp)
    except (CaseError, TrajectoryError, FMUContractError) as err:
        return error(err)
    s = cmp.summary
    d = s["d_min"]
    print(f"{case.name}: CTS comparison at {cond.configuration}/{cond.span}/{cond.canards} M {cond.mach:g} "
          f"{cond.altitude_ft:g} ft, {s['cts_points_compared']} CTS points")
    print(f"  d_min: CTS trajectory {d['cts_trajectory_in']:.3f} in, simulation with CTS aero "
          f"{d['sim_cts_aero_in']:.3f} in, with wind-tunnel aero {d['sim_wt_in']:.3f} in")
    for key in ("CTS-aero", "WT"):
        e = s["errors"][key]
        print(f"  {key:8s} RMS error: " + ", ".join(f"{c} {v['rms']:.3g}" for c, v in e.items()))
    w = s["warnings"]
    print(f"  CTS warnings: {w['n']} ({w['confirmed']} confirmed, {w['erroneous']} erroneous, threshold "
          f"{args.threshold_in:g} in); report {Path(args.out) / 'report.html'}")
    return 0


def cmd_tune(args) -> int:
    try:
        case = load_case(args.case)
        spec = load_tuning_spec(args.spec)
        if args.measured:
            spec.measured_file = Path(args.measured)
        if args.max_evaluations is not None:
            if not 1 <= args.max_evaluations <= 2000:  # the spec's own range ([fit] max_evaluations)
                raise TuningError(f"--max-evaluations {args.max_evaluations}: allowed an integer in [1, 2000]")
            spec.fit = spec.fit.model_copy(update={"max_evaluations": args.max_evaluations})
        meas_cond = read_measured(spec.measured_file, spec.channels, source=str(spec.file)).condition
        # base: the measured file's header, then the spec's [condition]; the command line changes it
        cond = condition_from_args(case, args, base={**meas_cond, **spec.condition},
                                   origin=f"{args.spec} ([condition], or the measured file's condition line)")
        res = tune(case, spec, cond=cond, store_fmu=args.store_fmu, ejector_fmu=args.ejector_fmu,
                   progress=not args.no_progress)
        write_tuning_results(args.out, res)
        write_tuning_report(args.out, res)
    except (CaseError, TrajectoryError, TuningError, FMUContractError) as err:
        return error(err)
    print(f"{case.name}: flight-test tuning on {res.measured.path.name}, {res.n_residuals} residuals, "
          f"{res.n_simulations} simulations ({res.status})")
    for p, v, s in zip(res.parameters, res.x, res.sigma_x):
        unit = f" {p.unit}" if p.unit not in ("", "1") else ""  # the FMU's unit; none for a ratio or a coefficient
        print(f"  {p.name:24s} {p.start:>12.6g} -> {v:12.6g}{unit} +- {s:.3g}{unit} (1 sigma)")
    print(f"  reduced chi-square {res.chi2_reduced:.3f}; tuned parameters {Path(args.out) / 'tuned_params.toml'}, "
          f"report {Path(args.out) / 'report.html'}")
    return 0

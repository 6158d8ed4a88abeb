"""Commands on one release: run, run-tuned, geometry, freedrop."""

from __future__ import annotations

import logging
import math
from contextlib import ExitStack
from pathlib import Path

from ..case.loader import load_case
from ..case.schema import bounds_text, in_condition_bounds
from ..core.files import atomic_write, output_folder, remove_stale_partials, replace_symlink
from ..core.frames import body_to_aircraft_dcm
from ..core.units import G0, INCH
from ..core.errors import InputError
from ..geometry.clearance import ClearanceModel
from ..cosim.fmu import FMUInstance
from ..cosim.simulator import ReleaseSimulator
from ..geometry.stl import export_stl
from ..core.provenance import command
from ..reports.run_folder import write_run_folder
from ..studies.provenance import stamp
from .common import (case_and_condition, check_out_folder, check_t_end, condition_from_args, default_run_folder,
                     exit_code)
from .ssp import SSPInputs, check_overrides, print_ssp_inputs, ssp_inputs

logger = logging.getLogger(__name__)


def _write_outputs(out: Path, res, case, sim, cond, report: bool) -> None:
    """The run folder, complete or absent (core/files.output_folder): history, summary, report."""
    with output_folder(out) as tmp:
        write_run_folder(tmp, res)
        if report and res.history is not None:
            # imported here: matplotlib costs most of a command's start-up, and --no-report needs none of it
            from ..reports.release import write_release_report

            write_release_report(tmp, res, case, *sim.geometry(cond))


def _run_folder(args, case, cond) -> tuple[Path, bool]:
    """(the run folder, whether it is the default one under runs/ that runs/latest follows)."""
    if args.out is not None:
        return check_out_folder(Path(args.out)), False
    out = default_run_folder(case, cond)
    remove_stale_partials(out.parent)
    return check_out_folder(out), True


def _print_release(case, cond, s, out, report: bool) -> None:
    print(f"{case.name}: {cond.configuration}/{cond.span}/{cond.canards} M {cond.mach:g} {cond.altitude_ft:g} ft "
          f"N {cond.load_factor:g} alpha_A {s.inputs.alpha_A_deg:.2f} deg")
    if s.status != "ok":
        print(f"  release not completed: {s.reason}")
    else:
        print(f"  {s.verdict.upper()}: {s.verdict_reason}"
              + (f"; at t = {s.t_dmin_s:.4f} s" if s.verdict != "inconclusive" else ""))
        print(f"  {s.n_steps} steps, {s.t_final_s:.3f} s simulated in {s.wall_time_s:.3f} s")
    for note in s.notes:
        print(f"  note: {note}")
    print(f"  run folder {out}" + (f", report {out / 'report.html'}" if report else ""))


def sim_names(case, extra) -> str:
    return (f"store {Path(extra.store_fmu or case.fmu_store).name}, "
            f"ejector {Path(extra.ejector_fmu or case.fmu_ejector).name}")


def _simulate_and_write(args, case, cond, extra: SSPInputs | None = None, store_overrides=None,
                        ejector_overrides=None, overrides_file=None) -> int:
    """Simulate one release (with the FMUs and parameter sets of ``extra``: --system, --ssv), write
    its run folder, print it; the exit code is the verdict's.  ``overrides_file``: where the
    overrides came from (named if the parameter set is refused)."""
    extra = extra or SSPInputs(store_fmu=args.store_fmu, ejector_fmu=args.ejector_fmu)
    out, default = _run_folder(args, case, cond)
    logger.info(f"{case.name}: simulating the release with {sim_names(case, extra)}")
    sim = ReleaseSimulator(case, store_fmu=extra.store_fmu, ejector_fmu=extra.ejector_fmu)
    try:
        stamp(sim)
        check_overrides(extra, sim)
        sources = {role: {**{k: str(overrides_file) for k in over or {}}, **extra.sources()[role]}
                   for role, over in (("store", store_overrides), ("ejector", ejector_overrides))}
        res = sim.run(cond, record=True, store_overrides={**(store_overrides or {}), **extra.overrides["store"]},
                      ejector_overrides={**(ejector_overrides or {}), **extra.overrides["ejector"]}, sources=sources)
        extra.record(res.summary)
        res.summary.provenance["command"] = command()  # of this run (not of a campaign's releases)
        logger.info(f"writing the run folder{' and the report' if not args.no_report else ''}")
        _write_outputs(out, res, case, sim, cond, not args.no_report)
    finally:
        sim.close()
    if default:
        replace_symlink(out.parent / "latest", out)
    _print_release(case, cond, res.summary, out, not args.no_report)
    print_ssp_inputs(extra)
    return exit_code(res.summary)


def cmd_run(args) -> int:
    """One release of a case (optionally with an SSP parameter set or system), its run folder and
    report; the exit code is the verdict's."""
    check_t_end(args.t_end)
    case, cond = case_and_condition(args)
    if args.t_end is not None:
        case = case.with_simulation(t_end_s=args.t_end)
    with ExitStack() as stack:
        return _simulate_and_write(args, case, cond, extra=ssp_inputs(args, stack))


def cmd_run_tuned(args) -> int:
    """One release with a tuned parameter file applied; the exit code is the verdict's."""
    from ..studies.tuning import apply_params, load_params  # here: pandas and scipy's least squares

    check_t_end(args.t_end)
    case = load_case(args.case)
    if args.t_end is not None:
        case = case.with_simulation(t_end_s=args.t_end)
    params = load_params(args.params)
    cond, store_over, ej_over = apply_params(case, condition_from_args(case, args), params)
    return _simulate_and_write(args, case, cond, store_overrides=store_over, ejector_overrides=ej_over,
                               overrides_file=params.path)


def cmd_geometry(args) -> int:
    """The case's geometry for a configuration and store variant: STL files and carriage clearances."""
    case, cond = case_and_condition(args)
    out = check_out_folder(Path(args.out))
    store_pieces, parts = case.geometry(cond)
    carriage = body_to_aircraft_dcm((1.0, 0.0, 0.0, 0.0))  # b = F in carriage
    res = ClearanceModel(store_pieces, parts).evaluate(carriage, (0.0, 0.0, 0.0))
    with output_folder(out) as tmp:
        export_stl(tmp / "aircraft.stl", parts)
        export_stl(tmp / "store_carriage.stl", (), store_pieces, R_A_b=carriage)
        export_stl(tmp / "assembly_carriage.stl", parts, store_pieces, R_A_b=carriage)
    print(f"{case.name}: {cond.configuration}/{cond.span}/{cond.canards}/{cond.wing}: "
          f"{len(store_pieces)} store pieces, {sum(len(p.pieces) for p in parts)} aircraft pieces in {len(parts)} parts")
    for name, d in zip(res.part_names, res.distances):
        print(f"  carriage clearance to {name:16s} {d / INCH:8.3f} in")
    print(f"  STL (frame A, m): {out / 'aircraft.stl'}, {out / 'store_carriage.stl'}, {out / 'assembly_carriage.stl'}")
    return 0


def cmd_freedrop(args) -> int:
    """The store FMU alone, released with no aero and no ejector: a free drop
    under apparent gravity N g.  Writes its trajectory as CSV."""
    check_t_end(args.t_end)
    if not args.step > 0:
        raise InputError(f"--step {args.step:g}: must be > 0 s")
    for flag, field, value, unit in (("--load-factor", "load_factor", args.load_factor, " g"),
                                     ("--alpha", "alpha_deg", args.alpha, " deg")):
        if not in_condition_bounds(field, value):  # the bounds of run's flag (case/schema.Condition)
            raise InputError(f"{flag} {value:g}: allowed {bounds_text(field)}{unit}")
    inst = FMUInstance(args.fmu, "store")
    try:
        inst.setup({"N_load": args.load_factor, "alpha_A": math.radians(args.alpha)})
        names = ["X", "Y", "Z", "vX", "vY", "vZ", "phi", "theta", "psi"]
        port = inst.port(names)
        rows, t = [], 0.0
        rows.append([t, *port.get()])
        n = int(round(args.t_end / args.step))
        for _ in range(n):
            inst.do_step(t, args.step)
            t += args.step
            rows.append([t, *port.get()])
    finally:
        inst.close()
    import pandas as pd

    df = pd.DataFrame(rows, columns=["t", *names])
    out = Path(args.out)
    atomic_write(out / "freedrop.csv", lambda tmp: df.to_csv(tmp, index=False))
    zexp = -0.5 * args.load_factor * G0 * math.cos(math.radians(args.alpha)) * t * t
    print(f"free drop {t:.3f} s at N = {args.load_factor} g: Z = {df.Z.iloc[-1]:.6f} m "
          f"(1/2 N g cos(alpha) t^2 = {zexp:.6f} m); trajectory in {out / 'freedrop.csv'}")
    return 0

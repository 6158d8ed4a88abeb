"""The command line: one argparse tree, ``storesep COMMAND ...`` (the console script) or
``python -m orchestrator COMMAND ...``.

Each command's implementation lives in a module of this package (release.py,
campaign.py, probabilistic.py, analysis.py, fmu.py) and is imported when the command is chosen, so a
command pays only for what it uses (a release without a report never loads
matplotlib), and ``--help`` and ``--version`` load nothing of the package but this tree
(cli/args.py, cli/log.py, core/errors.py, core/provenance.py).
"""

from __future__ import annotations

import argparse
import atexit
import os
import sys
import threading

from ..core import provenance
from ..core.errors import EXIT_CODES, EXIT_PIPE, EXIT_SIMULATION, EXIT_USAGE, InputError, SimulationError
from .args import DEFAULT_CASE, ROOT, add_case_arg, add_condition_args, add_fmu_args
from .log import add_verbosity_args, configure, level_from_args, to_stderr
from .outputs import check_command_outputs


# -- dispatch: the command modules are imported when chosen (start-up time) --------------
def _run(args):
    from .release import cmd_run
    return cmd_run(args)


def _run_tuned(args):
    from .release import cmd_run_tuned
    return cmd_run_tuned(args)


def _geometry(args):
    from .release import cmd_geometry
    return cmd_geometry(args)


def _freedrop(args):
    from .release import cmd_freedrop
    return cmd_freedrop(args)


def _campaign(args):
    from .campaign import cmd_campaign
    return cmd_campaign(args)


def _superpose(args):
    from .campaign import cmd_superpose
    return cmd_superpose(args)


def _montecarlo(args):
    from .probabilistic import cmd_montecarlo
    return cmd_montecarlo(args)


def _boundary(args):
    from .probabilistic import cmd_boundary
    return cmd_boundary(args)


def _cts(args):
    from .analysis import cmd_cts
    return cmd_cts(args)


def _tune(args):
    from .analysis import cmd_tune
    return cmd_tune(args)


def _export_ssp(args):
    from .ssp import cmd_export_ssp
    return cmd_export_ssp(args)


def _fmu_contract(args):
    from .fmu import cmd_fmu_contract
    return cmd_fmu_contract(args)


def _fmu_check(args):
    from .fmu import cmd_fmu_check
    return cmd_fmu_check(args)


# -- the tree ------------------------------------------------------------------------------
def _release_commands(sub):
    rp = sub.add_parser("run", help="one release of a case: run folder + report")
    add_case_arg(rp)
    rp.add_argument("--out", help="run folder, replaced as a whole (default: a new runs/<case>-<condition>-<time>/, and runs/latest points at it)")
    rp.add_argument("--t-end", type=float, help="simulated time, s (default: the case's)")
    add_fmu_args(rp)
    rp.add_argument("--no-report", action="store_true", help="write the run folder only")
    rp.add_argument("--ssv", action="append", metavar="[COMPONENT=]FILE.ssv",
                    help="SSP 1.0 parameter set applied to the FMUs last, repeatable: names COMPONENT.VARIABLE "
                         "(store.m, ejector.k_wing), or bare names with COMPONENT= (store or ejector)")
    rp.add_argument("--system", metavar="FILE.ssp", help="SSP 1.0 system whose 'store' and 'ejector' FMUs replace "
                                                        "the case's (export-ssp writes one)")
    add_condition_args(rp)
    rp.set_defaults(func=_run)

    tp = sub.add_parser("run-tuned", help="one release with a tuned parameter file applied (run + --params)")
    add_case_arg(tp)
    tp.add_argument("--params", required=True, help="tuned parameter TOML written by `tune` (tuned_params.toml)")
    tp.add_argument("--out", help="run folder, replaced as a whole (default: a new runs/<case>-<condition>-<time>/, and runs/latest points at it)")
    tp.add_argument("--t-end", type=float, help="simulated time, s (default: the case's)")
    tp.add_argument("--no-report", action="store_true", help="write the run folder only")
    add_fmu_args(tp)
    add_condition_args(tp)
    tp.set_defaults(func=_run_tuned)

    gp = sub.add_parser("geometry", help="export a case's geometry to STL and print its carriage clearances")
    add_case_arg(gp)
    gp.add_argument("--out", default="runs/geometry")
    add_condition_args(gp)
    gp.set_defaults(func=_geometry)

    fd = sub.add_parser("freedrop", help="the store FMU alone on a free drop")
    fd.add_argument("--fmu", default=str(ROOT / "fmus" / "Store6DOF.fmu"))
    fd.add_argument("--load-factor", type=float, default=1.0)
    fd.add_argument("--alpha", type=float, default=0.0, help="aircraft angle of attack, deg")
    fd.add_argument("--t-end", type=float, default=1.0)
    fd.add_argument("--step", type=float, default=0.01)
    fd.add_argument("--out", default="runs/freedrop")
    fd.set_defaults(func=_freedrop)


def _campaign_command(sub):
    cp = sub.add_parser("campaign", help="envelope sweep + two-stage sensitivity + superposition, resumable",
                        description="Every envelope point at nominal aerodynamics, the Table 1 combinations at every "
                                    "point (stage 1), the inertial tolerances at the problematic points (stage 2), "
                                    "the superposed verdict, and a report.  Interrupt it at any time (Ctrl-C): the "
                                    "same command resumes without repeating or losing a finished run.")
    add_case_arg(cp)
    cp.add_argument("--out", default="runs/campaign", help="campaign folder (results store, tables, report)")
    ex = cp.add_argument_group("where the releases run")
    ex.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    ex.add_argument("--scheduler", metavar="ADDRESS", help="run on Dask distributed at this scheduler "
                                                           "(e.g. tcp://10.0.0.5:8786) instead of a local pool")
    ex.add_argument("--serial", action="store_true", help="run in this process (debugging)")
    en = cp.add_argument_group("envelope (default: the case's [envelope])")
    en.add_argument("--env-mach", type=float, nargs="+", metavar="M")
    en.add_argument("--env-altitude-ft", type=float, nargs="+", metavar="H")
    en.add_argument("--env-load-factor", type=float, nargs="+", metavar="N")
    en.add_argument("--env-configurations", nargs="+", metavar="NAME")
    en.add_argument("--env-spans", nargs="+", metavar="SPAN")
    me = cp.add_argument_group("method")
    me.add_argument("--until", choices=["envelope", "stage1", "stage2"], default="stage2",
                    help="last stage to run (default: stage2)")
    me.add_argument("--tolerances", help="Table 1 CSV (default: the case's table1_aero_tolerances.csv)")
    me.add_argument("--problematic-per-group", type=int, default=1, metavar="K",
                    help="stage-2 points per configuration and span (default 1: the smallest stage-1 d_min)")
    me.add_argument("--combine", choices=["rss", "sum"], default="rss",
                    help="superposition: root-sum-square (default, the paper's) or plain sum (conservative)")
    me.add_argument("--t-end", type=float, help="simulated time per release, s (default: the case's)")
    add_fmu_args(me)
    ou = cp.add_argument_group("output")
    ou.add_argument("--no-report", action="store_true", help="tables only, no HTML/PNG report")
    ou.add_argument("--histories", type=int, default=6, help="worst runs re-run with their time history for the "
                                                             "report (default 6)")
    ou.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_condition_args(cp)
    cp.set_defaults(func=_campaign)

    sp = sub.add_parser("superpose", help="superpose a Table 2 (CSV) and give the verdict",
                        description="Combined d_min = baseline - RSS (or sum) of each parameter's most adverse change "
                                    "min(0, min(d_min - baseline)).  CSV columns: parameter, tested_value, d_min_in "
                                    "(inches), one row whose parameter (or tested value) is 'baseline'.  A campaign's "
                                    "sensitivity_<configuration>_<span>.csv is such a table.")
    sp.add_argument("table2", help="Table 2 CSV (e.g. cases/f16_spice/paper_table2.csv)")
    sp.add_argument("--method", choices=["rss", "sum"], default="rss")
    sp.add_argument("--criterion-in", type=float, default=1.0, help="sensitivity criterion, in (default 1)")
    sp.add_argument("--group", action="append", metavar="NAME=PARAM1,PARAM2",
                    help="treat several parameters as one (repeatable), e.g. "
                         "'piston action point=piston action point X,piston action point Y'")
    sp.add_argument("--json", help="also write the result as JSON here")
    sp.set_defaults(func=_superpose)


def _executor_args(p):
    ex = p.add_argument_group("where the releases run")
    ex.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    ex.add_argument("--scheduler", metavar="ADDRESS", help="run on Dask distributed at this scheduler "
                                                           "(e.g. tcp://10.0.0.5:8786) instead of a local pool")
    ex.add_argument("--serial", action="store_true", help="run in this process (debugging)")


def _study_output_args(p, default_out):
    ou = p.add_argument_group("output")
    ou.add_argument("--out", default=default_out, help="study folder (results store, data files, report)")
    ou.add_argument("--no-report", action="store_true", help="data files only, no HTML/PNG report")
    ou.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--t-end", type=float, help="simulated time per release, s (default: the case's)")


def _probabilistic_commands(sub):
    mp = sub.add_parser("montecarlo", help="probability of d_min below the criterion, Sobol indices, rare events",
                        description="Every tolerance of the case's tolerances.toml drawn at once (seeded design), "
                                    "one release per sample: P(d_min < sensitivity criterion) with its exact 95 % "
                                    "interval and P(collision); optionally subset simulation for small "
                                    "probabilities, Sobol indices of d_min beside the paper's one-at-a-time "
                                    "ranking.  Resumable: the same command continues an interrupted study.")
    add_case_arg(mp)
    me = mp.add_argument_group("method")
    me.add_argument("--samples", type=int, default=1024, help="Monte Carlo samples (default 1024)")
    me.add_argument("--seed", type=int, default=1, help="seed of every design (default 1)")
    me.add_argument("--sampler", choices=["lhs", "sobol", "random"], default="lhs",
                    help="Latin hypercube (default), scrambled Sobol or independent uniforms")
    me.add_argument("--tolerances", help="tolerance distributions TOML (default: the case's tolerances.toml)")
    me.add_argument("--shift", action="append", metavar="NAME=VALUE",
                    help="move a tolerance's distribution by VALUE (its unit), repeatable, e.g. aero_delta_Cl=-0.1")
    me.add_argument("--sobol", type=int, default=128, metavar="N",
                    help="Saltelli base size N for the Sobol indices, N (d + 2) releases (default 128; 0: none)")
    me.add_argument("--no-oat", action="store_true", help="no one-at-a-time ranking")
    me.add_argument("--subset", type=int, default=0, metavar="N",
                    help="subset simulation with N releases per level (default 0: none)")
    _executor_args(mp)
    _study_output_args(mp, "runs/montecarlo")
    add_condition_args(mp)
    mp.set_defaults(func=_montecarlo)

    bp = sub.add_parser("boundary", help="the Mach x altitude boundary where d_min equals the criterion",
                        description="Gaussian-process active learning over Mach x altitude for one configuration "
                                    "and span (--configuration, --span): the curve where d_min equals the nominal "
                                    "criterion (nominal aerodynamics) or the sensitivity criterion (the smallest "
                                    "d_min over the Table 1 combinations), with its 95 % uncertainty.")
    add_case_arg(bp)
    me = bp.add_argument_group("method")
    me.add_argument("--criterion", choices=["nominal", "sensitivity"], default="nominal")
    me.add_argument("--mach-range", type=float, nargs=2, metavar=("LOW", "HIGH"),
                    help="Mach range (default: the case's [envelope])")
    me.add_argument("--altitude-range", type=float, nargs=2, metavar=("LOW", "HIGH"),
                    help="altitude range, ft (default: the case's [envelope])")
    me.add_argument("--max-points", type=int, default=64, help="most points evaluated (default 64)")
    me.add_argument("--initial", type=int, default=13, help="initial design points (default 13)")
    me.add_argument("--batch", type=int, default=4, help="points per iteration (default 4)")
    me.add_argument("--tolerance", type=float, default=1.0 / 64,
                    help="stop when the 95 %% band is within this fraction of the domain (default 1/64)")
    me.add_argument("--seed", type=int, default=0)
    me.add_argument("--grid", type=int, default=0, metavar="N",
                    help="also run an N x N dense grid and compare the boundaries (validation; default 0: none)")
    me.add_argument("--tolerances", help="Table 1 CSV for --criterion sensitivity (default: the case's)")
    _executor_args(bp)
    _study_output_args(bp, "runs/boundary")
    add_condition_args(bp)
    bp.set_defaults(func=_boundary)


def _analysis_commands(sub):
    cp = sub.add_parser("cts", help="CTS comparison (paper Figs. 6-9): trajectories, coefficients, collision warnings")
    add_case_arg(cp)
    cp.add_argument("--trajectory", required=True,
                    help="CTS trajectory CSV: time_s, X_m, Y_m, Z_m, roll_deg, pitch_deg, yaw_deg [, warning, CX..Cn, "
                         "d_min_in]; its '# condition:' line is the base condition")
    cp.add_argument("--carriage", required=True,
                    help="CTS-derived carriage coefficients CSV (the case's carriage format)")
    cp.add_argument("--threshold-in", type=float, default=1.0,
                    help="collision threshold for classifying the CTS warnings, in (default 1: paper)")
    cp.add_argument("--t-end", type=float, help="simulated time, s (default: the CTS file's last time)")
    cp.add_argument("--out", default="runs/cts", help="report folder")
    add_fmu_args(cp)
    add_condition_args(cp)
    cp.set_defaults(func=_cts)

    tp = sub.add_parser("tune", help="flight-test tuning: fit parameters to a measured trajectory")
    add_case_arg(tp)
    tp.add_argument("--spec", required=True, help="tuning spec TOML (measured file, condition, channels, parameters)")
    tp.add_argument("--measured", help="measured trajectory CSV instead of the spec's")
    tp.add_argument("--max-evaluations", type=int, help="simulations for the search (default: the spec's, 40)")
    tp.add_argument("--out", default="runs/tune", help="report folder (tuned_params.toml inside)")
    tp.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_fmu_args(tp)
    add_condition_args(tp)
    tp.set_defaults(func=_tune)


def _fmu_commands(sub):
    fc = sub.add_parser("fmu-contract", help="write docs/FMU_CONTRACT.md from the FMU contracts")
    fc.add_argument("--out", default=str(ROOT / "docs" / "FMU_CONTRACT.md"))
    fc.add_argument("--check", action="store_true", help="only check that the file is up to date (exit 1 if not)")
    fc.set_defaults(func=_fmu_contract)

    xp = sub.add_parser("export-ssp", help="a condition's release as an SSP 1.0 archive (both FMUs, connections, "
                                           "parameter sets) for libcosim, OMSimulator, FMPy")
    add_case_arg(xp)
    xp.add_argument("--out", required=True, metavar="FILE.ssp", help="the archive to write")
    xp.add_argument("--t-end", type=float, help="stop time of the default experiment, s (default: the case's)")
    add_fmu_args(xp)
    add_condition_args(xp)
    xp.set_defaults(func=_export_ssp)

    ck = sub.add_parser("fmu-check", help="check an FMU in the store or ejector role: contract, fmpy validation, "
                                          "a short release against the project's partner FMU")
    ck.add_argument("fmu")
    ck.add_argument("--role", choices=["store", "ejector"], required=True)
    ck.add_argument("--case", default=str(DEFAULT_CASE), help="case whose parameters and partner FMU the release "
                                                              "uses (default: cases/f16_spice)")
    ck.add_argument("--static", action="store_true", help="the variable contract only (no release)")
    ck.add_argument("--strict", action="store_true", help="fmpy validation problems fail the check (exit 2)")
    ck.set_defaults(func=_fmu_check)


class _Version(argparse.Action):
    """--version: printed and exit 0 (cli/version.py), before any command is required."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from .version import version_text

        print(version_text())
        parser.exit(0)


def build_parser() -> argparse.ArgumentParser:
    codes = "\n".join(f"  {k}  {v}" for k, v in EXIT_CODES.items())
    ap = argparse.ArgumentParser(prog="storesep", description="Store-separation analysis (RR6DS); also "
                                                              "`python -m orchestrator`",
                                 epilog=f"exit codes:\n{codes}", formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action=_Version,
                    help="the version, the git commit, and the GUID and SHA-256 of the default case's FMUs")
    add_verbosity_args(ap)
    sub = ap.add_subparsers(dest="command", required=True)
    _release_commands(sub)
    _campaign_command(sub)
    _probabilistic_commands(sub)
    _analysis_commands(sub)
    _fmu_commands(sub)
    for p in sub.choices.values():
        add_verbosity_args(p, after_command=True)
    return ap


def main(argv=None) -> int:
    """The console script ``storesep`` and ``python -m orchestrator``; returns the exit code."""
    provenance.set_command(provenance.process_command() if argv is None else ["storesep", *argv])
    args = build_parser().parse_args(argv)
    restore_logging = configure(level_from_args(args))
    try:
        check_command_outputs(args)  # --out and --workers, before anything is read (cli/outputs.py)
        return args.func(args)
    except InputError as err:  # bad input: named, never a traceback
        to_stderr(f"error: {err}")
        return EXIT_USAGE
    except SimulationError as err:
        to_stderr(f"error: the simulation could not be completed: {err}")
        return EXIT_SIMULATION
    finally:
        restore_logging()
        provenance.set_command([])  # a later library call in this process is not this command's


def threads_to_wait_for() -> list:
    """The threads a normal exit would wait for: alive, not daemons, not the main one."""
    return [t for t in threading.enumerate() if t.is_alive() and not t.daemon and t is not threading.main_thread()]


def _main_through_a_closed_pipe():
    """(main's code, whether its output was cut): a print that finds the standard output's reader
    gone (``storesep ... | head``) ends the command without a traceback, there or at the final
    flush (a buffered stdout fails only then); the rest of the output goes to /dev/null.
    argparse's exits (--help, --version, usage) are caught too, so that theirs are flushed here.
    What the command wrote to files is complete (they are written atomically)."""
    cut = False
    try:
        code = main()
    except SystemExit as exc:
        code = exc.code
    except BrokenPipeError:  # in the middle of the command's output: its code is not known
        code, cut = None, True
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        cut = True
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return code, cut


def console_main() -> None:
    """``storesep`` and ``python -m orchestrator``: ``main()``, then the process ends at once.

    Everything a command writes is complete when ``main`` returns (files are written whole and
    closed, pools and clients closed); what is left is the interpreter's teardown, which frees
    every module and object one by one: 0.1-0.2 s after a release, measured, for nothing.  So
    the exit handlers run (FMU instances closed, logging flushed, multiprocessing's clean-up),
    the standard streams are flushed, and the process exits with main's code.  With a thread
    still running that is not a daemon (none of the project's commands leaves one) the normal exit
    waits for it; daemon threads (tqdm's monitor, which every progress bar starts) do not hold a
    normal exit either."""
    from .campaign import start_fork_server_early, stop_early_fork_server

    start_fork_server_early(sys.argv[1:])
    try:
        code, cut = _main_through_a_closed_pipe()
    finally:
        stop_early_fork_server()
    if cut:  # the output's reader went away (``| head``): the code main gave, unless it gave none or 0
        code = code if isinstance(code, int) and code != 0 else EXIT_PIPE
    if threads_to_wait_for():
        sys.exit(code)
    atexit._run_exitfuncs()  # what the interpreter would run first at exit (CPython's atexit)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(0 if code is None else code if isinstance(code, int) else 1)


__all__ = ["main", "console_main", "build_parser", "DEFAULT_CASE"]

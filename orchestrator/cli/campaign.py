"""Commands of the campaign capability: campaign, superpose."""

from __future__ import annotations

import os
from pathlib import Path

from ..core.errors import EXIT_PASS, EXIT_SIMULATION, InputError
from ..core.lazy import defer
from ..core.threads import single_threaded_numerics
from .log import to_stderr

# The rest (numpy, the case loader, the studies, pandas) is imported in the commands, after
# cmd_campaign has started the pool: the workers' imports then overlap this process's.

ENVELOPE_FLAGS = {"mach": "--env-mach", "altitude_ft": "--env-altitude-ft", "load_factor": "--env-load-factor",
                  "configuration": "--env-configurations", "span": "--env-spans"}


def _campaign_inputs(args):
    """(base condition changes, envelope overrides, simulation overrides) from the flags."""
    from ..case.loader import CaseError, load_case
    from .common import check_t_end, condition_from_args

    given = [flag for f, flag in ENVELOPE_FLAGS.items() if getattr(args, f, None) is not None]
    if given:
        raise CaseError(f"the campaign sweeps Mach, altitude, load factor, configuration and span; use "
                        f"{', '.join(given)} to restrict the envelope")
    if args.workers is not None and args.workers < 1:
        raise CaseError("--workers must be >= 1")
    if args.problematic_per_group < 1:  # was run as 1, silently
        raise CaseError(f"--problematic-per-group {args.problematic_per_group}: allowed an integer >= 1")
    if args.histories < 0:  # was run as 0, silently
        raise CaseError(f"--histories {args.histories}: allowed an integer >= 0 (0: none)")
    for role, path in (("store", args.store_fmu), ("ejector", args.ejector_fmu)):
        if path:
            from ..cosim.contracts import check_contract  # here: fmpy and lxml cost the parent 0.05 s

            check_contract(path, role)  # named now (exit 2), not once per release in the workers
    check_t_end(args.t_end)
    case = load_case(args.case)
    nominal = case.spec.nominal.model_dump()
    cond = condition_from_args(case, args).model_dump()
    base = {k: v for k, v in cond.items() if nominal.get(k) != v}
    envelope = {"mach": args.env_mach, "altitude_ft": args.env_altitude_ft, "load_factor": args.env_load_factor,
                "configurations": args.env_configurations, "spans": args.env_spans}
    envelope = {k: v for k, v in envelope.items() if v is not None}
    _check_envelope(case, args)
    return base, envelope, _simulation(args)


def _check_envelope(case, args) -> None:
    """The --env-* values a condition allows (case/schema.Condition, the case's variants): a NaN
    Mach was a traceback, an unknown span a campaign of failed releases."""
    from ..case.loader import CaseError
    from ..case.schema import bounds_text, in_condition_bounds

    for field, flag in (("mach", "--env-mach"), ("altitude_ft", "--env-altitude-ft"),
                        ("load_factor", "--env-load-factor")):
        for v in getattr(args, f"env_{field}", None) or []:
            if not in_condition_bounds(field, v):
                raise CaseError(f"{flag} {v:g}: allowed {bounds_text(field)}")
    for flag, given, allowed in (("--env-configurations", args.env_configurations, list(case.spec.configurations)),
                                 ("--env-spans", args.env_spans, list(case.spec.geometry.spans))):
        for v in given or []:
            if v not in allowed:
                raise CaseError(f"{flag} {v!r}: unknown; allowed {allowed} (case {case.file})")


def _simulation(args) -> dict | None:
    return {"t_end_s": args.t_end} if args.t_end is not None else None


_EARLY_SERVER: list = []  # the pid of the fork server start_fork_server_early started


def _is_flag(word: str, flag: str) -> bool:
    """``word`` names ``flag`` as argparse reads it: the flag, an abbreviation of it (``--ser``),
    or either with ``=value``."""
    word = word.split("=", 1)[0]
    return len(word) > 2 and flag.startswith(word)


def start_fork_server_early(argv: list[str]) -> None:
    """``storesep campaign ...`` on the local pool: the fork server starts importing the release
    path before the command line is even parsed (the parser, with every command's flags, and
    this package's own imports take ~0.1 s; the first release of a campaign waits for the
    server's imports, measured).  Only a look at the words: ``--serial``, ``--scheduler``,
    ``-h``/``--help`` (or an abbreviation) and a start method that is not "forkserver" start
    nothing; ``_early_executor`` does the rest.  A command line that turns out wrong leaves an
    idle server, which ``stop_early_fork_server`` ends with the command (it would otherwise hold
    the command's output open until its imports end)."""
    words = [a for a in argv if not a.startswith("-")]
    if not words or words[0] != "campaign":  # the command, after any option of the program's own
        return
    for a in argv[argv.index("campaign") + 1:]:
        if a == "-h" or any(_is_flag(a, f) for f in ("--help", "--serial", "--scheduler")):
            return
    try:
        from multiprocessing import forkserver as mp_forkserver

        from ..studies import forkserver

        if forkserver.default_start_method() != "forkserver":
            return
        server = getattr(mp_forkserver, "_forkserver", None)
        before = getattr(server, "_forkserver_pid", None)
        forkserver.context("forkserver")
        pid = getattr(server, "_forkserver_pid", None)
        if pid and pid != before:  # this call started it: this command may end it
            _EARLY_SERVER.append(pid)
    except Exception:  # a bad STORESEP_START_METHOD: named by the command itself
        pass


def stop_early_fork_server() -> None:
    """At the command's end (its pools are closed by then): the fork server that
    ``start_fork_server_early`` started, if it is still the one multiprocessing uses, ended at
    once (not when it has finished importing), reaped, and forgotten by multiprocessing (a pool
    made later starts a new one)."""
    import signal
    from multiprocessing import forkserver as mp_forkserver

    server = getattr(mp_forkserver, "_forkserver", None)
    while _EARLY_SERVER:
        pid = _EARLY_SERVER.pop()
        try:
            with server._lock:
                if server._forkserver_pid != pid:  # another server now, or none: not ours to end
                    continue
                os.kill(pid, signal.SIGTERM)
                server._stop_unlocked()  # closes its pipe, reaps it, removes its socket
        except (OSError, AttributeError, ChildProcessError):
            pass


def _early_executor(args):
    """The executor, a local pool already starting or a Dask cluster already loading the case in
    its workers (they import and load the case while this process does the same and prepares the
    tasks)."""
    if not args.serial and not args.scheduler and (args.workers is None or args.workers >= 1):
        from ..studies import forkserver

        method = forkserver.default_start_method()
        if method == "forkserver":
            forkserver.context(method)  # the server imports the release path from now on, beside this process
    from ..studies.executors import LocalPoolExecutor, SerialExecutor, dask_executor
    from ..studies.tasks import CaseRef

    if args.serial:
        return SerialExecutor()
    if args.workers is not None and args.workers < 1:
        return None  # refused with its message by _campaign_inputs
    ref = CaseRef.make(args.case, _simulation(args), args.store_fmu, args.ejector_fmu)
    if args.scheduler:
        ex = dask_executor(args.scheduler)
        ex.start(ref)  # each worker loads the case while this process imports its own
        return ex
    ex = LocalPoolExecutor(args.workers)
    if ex.start_method == "forkserver":
        ex.prestart()  # the fork server imports the release path now
        ex.start_in_background(ref)  # and the workers are forked from it as soon as it has
    else:
        ex.start(ref)
    return ex


def _print_not_completed(t, shown: int = 3) -> None:
    """Why releases were not completed: the most frequent reasons, with their counts."""
    failed = t[t["status"] != "ok"]
    if failed.empty:
        return
    counts = failed.groupby("reason", sort=False).size().sort_values(ascending=False, kind="mergesort")
    for reason, n in counts.head(shown).items():
        print(f"  not completed ({n}): {reason}")
    if len(counts) > shown:
        print(f"  ... and {len(counts) - shown} other reason(s): column 'reason' of the campaign table")


def _print_campaign(res) -> int:
    from ..studies.table import verdict_counts

    t = res.table
    st = res.stats
    c = verdict_counts(t)
    print(f"{len(t)} releases ({st.executed} run now, {st.reused} from the store): against the nominal criterion "
          f"{c['pass']} pass, {c['fail']} fail, {c['inconclusive']} inconclusive, {c['error']} not completed; "
          f"campaign table {res.out / 'campaign_table.parquet'}")
    _print_not_completed(t)
    for pr in res.problems:
        rank = f" (rank {pr['rank']})" if pr["rank"] > 1 else ""
        print(f"  problematic{rank}: {pr['configuration']}/{pr['span']} at {pr['point']}: worst combination "
              f"{pr['worst_combination']}, d_min {pr['baseline_d_min_in']:.2f} in (nominal {pr['nominal_d_min_in']:.2f})")
    for s in res.superposition:
        print(f"  {s['point']}: baseline {s['baseline_in']:.2f} in, RSS {s['rss_in']:.2f} -> "
              f"{s['combined_rss_in']:.2f} in, sum {s['sum_in']:.2f} -> {s['combined_sum_in']:.2f} in: "
              f"{s['verdict'].upper()} ({s['method']}, criterion {s['criterion_in']:g} in)")
    if res.report:
        print(f"report {res.report}")
    for note, n in res.notes.items():
        print(f"  note ({n} release(s)): {note}")
    # every release ran: 0 whatever the verdicts; a release that could not be completed: 3
    return EXIT_SIMULATION if c["error"] else EXIT_PASS


def cmd_campaign(args) -> int:
    single_threaded_numerics()  # before numpy is imported here (core/threads.py says why)
    executor = _early_executor(args)
    defer("scipy.optimize")  # ambiance imports it; this process uses it only with --serial (core/lazy.py)
    try:
        from ..studies.campaign import run_campaign
        from .common import error

        base, envelope, simulation = _campaign_inputs(args)
        res = run_campaign(args.case, args.out, executor=executor, workers=args.workers, scheduler=args.scheduler,
                           envelope=envelope or None, simulation=simulation, base=base or None,
                           tolerances=args.tolerances, until=args.until, per_group=args.problematic_per_group,
                           method=args.combine, progress=not args.no_progress,
                           histories=0 if args.no_report else args.histories,
                           store_fmu=args.store_fmu,
                           ejector_fmu=args.ejector_fmu)
        if not args.no_report:
            # imported here: matplotlib is needed only for the report
            from ..reports.campaign import write_campaign_report

            res.report = write_campaign_report(res)
        advice = executor.notes() if hasattr(executor, "notes") else []  # before close (its tasks' results)
    except InputError as err:
        return error(err)
    except KeyboardInterrupt:
        to_stderr(f"\ninterrupted: every finished release is stored in {Path(args.out) / 'runs'}; run the same "
                  f"command again to resume", flush=True)
        return 130
    finally:
        if executor is not None:
            executor.close()
    code = _print_campaign(res)
    for note in advice:
        print(f"  note: {note}")
    return code


def _parse_groups(items):
    groups = {}
    for it in items or []:
        if "=" not in it:
            raise InputError(f"--group expects NAME=PARAM1,PARAM2, got {it!r}")
        name, members = it.split("=", 1)
        groups[name.strip()] = [m.strip() for m in members.split(",") if m.strip()]
    return groups


def _check_criterion(value: float) -> float:
    import math

    if not (math.isfinite(value) and value >= 0):
        raise InputError(f"--criterion-in {value:g}: allowed a finite distance >= 0 in")
    return value


def _check_json_path(path) -> Path:
    """--json: a file that can be written, checked before anything is computed (cli/outputs.py)."""
    from .outputs import check_file_out

    return check_file_out(path, "--json")


def cmd_superpose(args) -> int:
    """The superposed verdict of a Table 2: exit 0 pass, 1 fail, 4 incomplete (a tested value
    without d_min, or a baseline whose minimum was not bracketed: no verdict can be given)."""
    from ..core.errors import EXIT_FAIL, EXIT_INCONCLUSIVE
    from ..core.files import write_json
    from ..studies.superposition import format_superposition, superpose
    from .common import error

    try:
        json_path = _check_json_path(args.json) if args.json else None
        res = superpose(args.table2, method=args.method, criterion_in=_check_criterion(args.criterion_in),
                        groups=_parse_groups(args.group))
        if json_path is not None:
            try:
                write_json(json_path, res)
            except OSError as exc:
                raise InputError(f"--json {json_path}: cannot be written ({exc.strerror})") from None
    except InputError as err:
        return error(err)
    print(f"{args.table2}:")
    print(format_superposition(res))
    return {"pass": EXIT_PASS, "fail": EXIT_FAIL}.get(res["verdict"], EXIT_INCONCLUSIVE)

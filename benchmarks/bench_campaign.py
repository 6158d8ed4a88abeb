"""Campaigns from the command line, start-up included, on 1 and 2 local workers and on Dask.

Each run is the user's command in its own process (``python -m orchestrator campaign ...
--no-report --no-progress``), timed from its start to its exit: interpreter start-up, imports,
pool start, the three stages, the tables.  In the same run:

- the 960-release campaign (both configurations, three spans, M 0.8 0.85 0.9 0.95, six
  altitudes: envelope, stage 1, stage 2) on 1 worker (the baseline), on 2 workers (speed-up
  and parallel efficiency against it), and on a 2-worker Dask LocalCluster started here
  beforehand (``--scheduler``), twice: fresh workers, which import the release path at the
  campaign's first task, inside the timing, and workers started with the project's preload
  (studies/dask_preload.py, the deployment the README gives), which import it when they start;
  the case is loaded inside the timing in both;
- the 240-release campaign (M 0.9 0.95, 8000 and 25000 ft) on 2 workers, where start-up weighs;
- the in-process cost of one release of the 960 (a sample of 48, no campaign machinery): the
  floor a campaign of n releases on w workers cannot beat, n x that / w;
- for the 960 on 1 and 2 workers, the time the busiest worker spent inside releases (its
  records' own clocks) and the rest of the wall time, the serial part (start-up to the first
  release, the tables after the last, the pool): the efficiency of the releases alone, and the
  most the whole command's efficiency could reach with that serial part and the releases
  halved exactly;
- a worker's own start: a fresh interpreter that imports the release path and loads the case and
  its FMUs, nothing else (median of 3): the serial time no campaign on a fresh pool can go below,
  and the efficiency the command would reach if that were its only serial time.

Before them, start-up: ``storesep run --no-report`` on the SPICE nominal release and
``--version``, each its own process, interleaved with the bare interpreter (``python -c pass``,
the baseline) over 7 rounds; median, min and max wall time.

The campaign runs are repeated ``--rounds`` times (the host's speed drifts up to 2x within a
minute): each round's figures, then the median, min and max of each, the parallel efficiency
against the 1-worker run of the same round.

Aims (issue 14): one ``run --no-report`` under 1 s; 960 on 2 workers >= 250 releases/s with
efficiency >= 0.85; on Dask >= 200/s; 240 on 2 workers >= 100/s.  The campaign tables of the
three 960 runs must agree.

    python benchmarks/bench_campaign.py [--rounds 3] [--skip-dask] [--startup-only] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

BIG = ["--env-mach", "0.8", "0.85", "0.9", "0.95", "--env-altitude-ft", "5000", "8000", "15000", "25000", "35000",
       "40000"]
SMALL = ["--env-mach", "0.9", "0.95", "--env-altitude-ft", "8000", "25000"]


def release_times(out: Path) -> tuple[dict, float, float]:
    """Of a campaign folder's records: ({worker pid: seconds inside its releases}, the clock time
    the first release started, the clock time the last one ended).  The records' own clocks:
    ``wall_time_s`` (the release, not the pool around it) and ``started_unix_s``."""
    busy: dict = {}
    first, last = math.inf, -math.inf
    with open(out / "runs" / "records.jsonl", "rb") as f:
        for line in f:
            rec = json.loads(line)
            pid = (rec.get("worker") or {}).get("pid")
            wall = float(rec.get("wall_time_s") or 0.0)
            busy[pid] = busy.get(pid, 0.0) + wall
            if rec.get("started_unix_s") is not None:
                first = min(first, rec["started_unix_s"])
                last = max(last, rec["started_unix_s"] + wall)
    return busy, first, last


LAUNCHED: dict = {}  # campaign folder -> (clock time at the command's start, at its end)


def cli_campaign(case: Path, out: Path, envelope: list, where: list) -> tuple[float, int]:
    """(wall time of the whole command, releases in its table)."""
    import pandas as pd

    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "orchestrator", "campaign", str(case), "--out", str(out), "--no-report",
           "--no-progress", *envelope, *where]
    clock0 = time.time()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    LAUNCHED[out] = (clock0, time.time())
    if proc.returncode not in (0, 1, 4):  # 1 FAIL, 4 inconclusive: verdicts, not errors
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr[-2000:]}")
    return wall, len(pd.read_csv(out / "campaign_table.csv"))


def startup(case: Path, out: Path, rounds: int = 7) -> dict:
    """{name: (median, min, max) wall seconds} of the bare interpreter, --version and run --no-report,
    each command its own process, the three interleaved round by round (the host drifts)."""
    cmds = {"bare interpreter": [sys.executable, "-c", "pass"],
            "--version": [sys.executable, "-m", "orchestrator", "--version"],
            "run --no-report": [sys.executable, "-m", "orchestrator", "run", str(case), "--no-report", "--out",
                                str(out), "-qq"]}
    times: dict = {k: [] for k in cmds}
    for _ in range(rounds):
        for name, cmd in cmds.items():
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
            times[name].append(time.perf_counter() - t0)
            if proc.returncode != 0:
                raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr[-2000:]}")
    return {k: (statistics.median(v), min(v), max(v)) for k, v in times.items()}


def release_floor(case: Path, n: int = 48) -> float:
    """Seconds per release in this process (ReleaseSimulator.run) over a sample of the 960."""
    from orchestrator.case.loader import load_case
    from orchestrator.cosim.simulator import ReleaseSimulator
    from orchestrator.studies.envelope import envelope_points

    c = load_case(case)
    pts = envelope_points(c, {"mach": [0.8, 0.85, 0.9, 0.95], "altitude_ft": [5000, 8000, 15000, 25000, 35000, 40000]})
    conds = [c.condition(**p.changes()) for p in pts[:: max(1, len(pts) // n)]][:n]
    with ReleaseSimulator(c) as sim:
        for cond in conds:
            sim.run(cond, record=False)
        t0 = time.perf_counter()
        for cond in conds:
            sim.run(cond, record=False)
        return (time.perf_counter() - t0) / len(conds)


# A fresh interpreter doing only what a pool worker must before its first release: import the
# release path (the fork server's preload) and load the case and its simulator (the FMUs); it
# prints the seconds that took, after the interpreter's own start
WORKER_START = """
import importlib, sys, time
t0 = time.perf_counter()
from orchestrator.core.threads import single_threaded_numerics
single_threaded_numerics()
from orchestrator.studies.forkserver import FORKSERVER_PRELOAD
for m in FORKSERVER_PRELOAD:
    importlib.import_module(m)
from orchestrator.studies.executors import worker_simulator
from orchestrator.studies.tasks import CaseRef
worker_simulator(CaseRef.make(sys.argv[1]))
print(time.perf_counter() - t0, flush=True)
"""


def worker_start(case: Path, bare: float, rounds: int = 3) -> float:
    """Median seconds of WORKER_START's work plus the bare interpreter's start (``bare``): the
    serial time no campaign on a fresh pool can go below, whatever it does around its workers."""
    got = []
    for _ in range(rounds):
        proc = subprocess.run([sys.executable, "-c", WORKER_START, str(case)], cwd=ROOT, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"the worker start exited {proc.returncode}: {proc.stderr[-2000:]}")
        got.append(float(proc.stdout.split()[-1]))
    return bare + statistics.median(got)


def same_tables(a: Path, b: Path) -> bool:
    import pandas as pd

    key = ["stage", "label", "point"]
    ta, tb = (pd.read_csv(p / "campaign_table.csv").sort_values(key).reset_index(drop=True) for p in (a, b))
    cols = key + ["status", "d_min_in", "closest_part", "t_dmin_s", "collision"]
    return ta[cols].equals(tb[cols])


def campaign_round(case: Path, base: Path, dask: bool) -> dict:
    """One round of the campaign runs, in this order: {name: (wall s, releases)}; the tables of
    the 960s are checked against the 1-worker one."""
    got = {"960, 1 worker": cli_campaign(case, base / "w1", BIG, ["--workers", "1"]),
           "960, 2 workers": cli_campaign(case, base / "w2", BIG, ["--workers", "2"])}
    # the time inside releases of the busiest worker of each (the rest of the wall time is the
    # serial part: start-up, the tables, the pool; and the wait for the last chunk)
    got["busy"] = {}
    for w in (1, 2):
        busy, first, last = release_times(base / f"w{w}")
        if not busy or not math.isfinite(first):
            raise RuntimeError(f"{base / f'w{w}'}: no release in its record log carries its times")
        clock0, clock1 = LAUNCHED[base / f"w{w}"]
        got["busy"][w] = (max(busy.values()), first - clock0, clock1 - last)
    agree = [same_tables(base / "w1", base / "w2")]
    if dask:
        from dask.distributed import LocalCluster

        for preload, label in (([], "fresh workers"), (["orchestrator.studies.dask_preload"], "workers preloaded")):
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                              preload=preload) as cl:
                got[f"960, Dask 2 workers, {label}"] = cli_campaign(case, base / "dask", BIG,
                                                                    ["--scheduler", cl.scheduler_address])
            agree.append(same_tables(base / "w1", base / "dask"))
    got["240, 2 workers"] = cli_campaign(case, base / "small", SMALL, ["--workers", "2"])
    got["tables agree"] = all(agree)
    return got


def _print_round(k, got, rates, eff, phase_eff, bound, ceiling, w_start):
    """One round's figures (and each run's rate added to ``rates``)."""
    parts = []
    for name, v in got.items():
        if name in ("tables agree", "busy"):
            continue
        wall, n = v
        rates.setdefault(name, []).append(n / wall)
        parts.append(f"{name} {wall:.2f} s = {n / wall:.1f}/s")
    print(f"round {k}: " + "; ".join(parts) + f"; parallel efficiency {eff:.2f}; tables agree: "
          f"{got['tables agree']}", flush=True)
    w1, w2 = got["960, 1 worker"][0], got["960, 2 workers"][0]
    (b1, start1, tail1), (b2, start2, tail2) = got["busy"][1], got["busy"][2]
    print(f"  960: inside releases, busiest worker {b1:.2f} s (1 worker), {b2:.2f} s (2 workers): "
          f"efficiency of the releases {phase_eff:.2f}; outside them {w1 - b1:.2f} s and {w2 - b2:.2f} s "
          f"(the first release started at {start1:.2f} and {start2:.2f} s, the command ended {tail1:.2f} and "
          f"{tail2:.2f} s after the last one; the rest is the pool); with that outside time and the releases "
          f"halved exactly the command could reach {bound:.2f}; 0.85 needs it under {0.15 * b1 / 0.7:.2f} s; "
          f"with only the worker's own start ({w_start:.2f} s) outside them, {ceiling:.2f}", flush=True)


AIMS = {"960, 2 workers": 250, "960, Dask 2 workers, fresh workers": 200, "960, Dask 2 workers, workers preloaded": 200,
        "240, 2 workers": 100}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", default=str(ROOT / "cases" / "f16_spice"))
    ap.add_argument("--skip-dask", action="store_true")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of the campaign runs (the host drifts: default 3)")
    ap.add_argument("--startup-only", action="store_true", help="only the start-up of run --no-report")
    ap.add_argument("--keep", help="keep the campaign folders here")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    base = Path(args.keep) if args.keep else tmp
    case = tmp / "case"  # a copy: edits made meanwhile do not change the runs
    shutil.copytree(args.case, case, ignore=shutil.ignore_patterns("__pycache__"))
    try:
        st = startup(case, base / "run")
        bare = st["bare interpreter"][0]
        for name, (med, lo, hi) in st.items():
            aim = " (aim: under 1 s)" if name == "run --no-report" else ""
            print(f"start-up, {name}: median {med:.3f} s (min {lo:.3f}, max {hi:.3f}), x{med / bare:.1f} the bare "
                  f"interpreter{aim}")
        if args.startup_only:
            return
        floor = release_floor(case)
        print(f"one release in process (a sample of the 960, no campaign machinery): {floor * 1e3:.2f} ms; "
              f"floor for 960 on 2 workers {960 * floor / 2:.2f} s = {2 / floor:.0f} releases/s")
        w_start = worker_start(case, bare)
        print(f"a worker's own start (a fresh interpreter importing the release path and loading the case and "
              f"its FMUs, nothing else): {w_start:.2f} s", flush=True)
        rates: dict = {}
        effs, phase_effs, bounds, outside, ceilings = [], [], [], [], []
        for k in range(1, max(1, args.rounds) + 1):
            got = campaign_round(case, base, not args.skip_dask)
            w1 = got["960, 1 worker"][0]
            w2 = got["960, 2 workers"][0]
            effs.append(w1 / w2 / 2)
            (b1, start1, tail1), (b2, start2, tail2) = got["busy"][1], got["busy"][2]
            phase_effs.append(b1 / b2 / 2)
            outside.append((w1 - b1, w2 - b2, start1, start2, tail1, tail2))
            # the most the whole command could reach with its serial part as measured here and the
            # releases halved exactly: (S + W1) / (2 (S + W1 / 2)), S the 2-worker run's time outside
            bounds.append((w2 - b2 + b1) / (2 * (w2 - b2) + b1))
            # and with the worker's own start as the only serial time (no parent, no tables, no pool)
            ceilings.append((w_start + b1) / (2 * w_start + b1))
            _print_round(k, got, rates, effs[-1], phase_effs[-1], bounds[-1], ceilings[-1], w_start)
        for name, v in rates.items():
            aim = f" (aim {AIMS[name]}: met in {sum(x >= AIMS[name] for x in v)} of {len(v)})" if name in AIMS else \
                " (baseline)"
            med = statistics.median(v)
            # the median's time over this run's floor (its releases x one release in process / its
            # workers): the host's speed drifts between benchmarks, this ratio much less
            workers = 1 if "1 worker" in name else 2
            print(f"{name}: median {med:.1f} releases/s, min {min(v):.1f}, max {max(v):.1f}{aim}; "
                  f"x{workers / (med * floor):.2f} the floor")
        print(f"parallel efficiency (2 workers against 1 in the same round): median {statistics.median(effs):.2f}, "
              f"min {min(effs):.2f}, max {max(effs):.2f} (aim 0.85: met in {sum(e >= 0.85 for e in effs)} of "
              f"{len(effs)})")
        print(f"  of the releases alone (busiest worker's time inside them): median "
              f"{statistics.median(phase_effs):.2f}; time outside them, 1 worker median "
              f"{statistics.median(o[0] for o in outside):.2f} s, 2 workers "
              f"{statistics.median(o[1] for o in outside):.2f} s (to the first release "
              f"{statistics.median(o[2] for o in outside):.2f} and {statistics.median(o[3] for o in outside):.2f} s, "
              f"after the last {statistics.median(o[4] for o in outside):.2f} and "
              f"{statistics.median(o[5] for o in outside):.2f} s); bound with that time: median "
              f"{statistics.median(bounds):.2f}; with only the worker's own start outside the releases: median "
              f"{statistics.median(ceilings):.2f}")
    finally:
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()

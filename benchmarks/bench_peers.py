"""The whole master against FMPy's own SSP master, in one process.

FMPy's ``simulate_ssp`` steps the same two FMUs (the SSP archive ``export-ssp`` writes for the
SPICE nominal condition, bare: only the connectors its connections use, store <-> ejector
coupled, no aerodynamics, no clearance; FMPy reads and writes every declared connector with one
FMI call each per step, so the export's extra output connectors would inflate its cost) at 1 ms.
Its cost per communication step is the marginal one: two run lengths, the difference of times
over the difference of steps, so its set-up (extraction, instantiation) cancels.

The project's master runs the SPICE nominal release in full: coupling, aerodynamics, the
clearance of 6 parts, the d_min refinement, the summary; its cost per communication step is the
release's CPU time over its steps (set-up included, the FMUs already instantiated, as a campaign
worker runs them).  Best of several repeats, interleaved, CPU time of this process; and the
ratio of each round on its own (its median and range), since the host's speed drifts.

Prints both, the ratio master / FMPy-SSP (aim: below 1), and the releases per second of one
core with and without the time history (aims: 150 and 100).
Run: .venv/bin/python benchmarks/bench_peers.py
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fmpy.ssp.simulation import simulate_ssp  # noqa: E402

from orchestrator.case.loader import load_case  # noqa: E402
from orchestrator.cosim.simulator import ReleaseSimulator  # noqa: E402
from orchestrator.cosim.ssp import Component, write_ssp  # noqa: E402

REPEATS = 7


def bare(ssp: Path) -> Path:
    """The archive with only the connectors that its connections use (see the module docstring)."""
    import xml.etree.ElementTree as ET
    import zipfile

    from orchestrator.cosim.ssp import NS, SSD_NAME

    with zipfile.ZipFile(ssp) as z:
        files = {n: z.read(n) for n in z.namelist()}
    for prefix, uri in NS.items():
        ET.register_namespace(prefix, uri)
    root = ET.fromstring(files[SSD_NAME])
    ssd = "{" + NS["ssd"] + "}"
    used = {(c.get(e + "Element"), c.get(e + "Connector")) for c in root.iter(ssd + "Connection") for e in ("start", "end")}
    for comp in root.iter(ssd + "Component"):
        box = comp.find(ssd + "Connectors")
        for conn in list(box):
            if (comp.get("name"), conn.get("name")) not in used:
                box.remove(conn)
    files[SSD_NAME] = ET.tostring(root, xml_declaration=True, encoding="UTF-8")
    out = ssp.with_name("bare.ssp")
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for n, b in files.items():
            z.writestr(n, b)
    return out


def cpu(fn) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def main():
    case = load_case(ROOT / "cases" / "f16_spice")
    sim = ReleaseSimulator(case)
    cond = case.condition()
    setup = sim.prepare(cond)
    tmp = Path(tempfile.mkdtemp(prefix="bench_peers_"))
    ssp = write_ssp(tmp / "spice.ssp", [Component("store", sim.store_path, setup.store_parameters),
                                        Component("ejector", sim.ejector_path, setup.ejector_parameters)],
                    "SPICE nominal", "benchmark", 1.0, 1e-3)
    ssp = bare(ssp)
    h = 1e-3
    short, long = 0.1, 0.5
    sim.run(cond, record=False)
    sim.run(cond, record=True)
    best = {"ssp_short": 1e9, "ssp_long": 1e9, "master": 1e9, "master_hist": 1e9}
    n_steps = 0
    rounds = []  # (FMPy's marginal step, the master's step) of each round
    for _ in range(REPEATS):
        a = cpu(lambda: simulate_ssp(str(ssp), stop_time=short, step_size=h))
        b = cpu(lambda: simulate_ssp(str(ssp), stop_time=long, step_size=h))
        t0 = time.process_time()
        res = sim.run(cond, record=False)
        m = time.process_time() - t0
        n_steps = res.summary.n_steps
        rounds.append(((b - a) / ((long - short) / h), m / n_steps))
        best["ssp_short"], best["ssp_long"], best["master"] = (min(best["ssp_short"], a), min(best["ssp_long"], b),
                                                              min(best["master"], m))
        best["master_hist"] = min(best["master_hist"], cpu(lambda: sim.run(cond, record=True)))
    sim.close()
    per_round = sorted(m / f for f, m in rounds)
    ssp_step = (best["ssp_long"] - best["ssp_short"]) / ((long - short) / h)
    master_step = best["master"] / n_steps
    print(f"FMPy {__import__('fmpy').__version__} simulate_ssp, the two bare FMUs coupled at 1 ms: "
          f"{ssp_step * 1e6:7.1f} us per communication step (marginal, {REPEATS} repeats)")
    print(f"storesep master, SPICE nominal release ({n_steps} steps, aero + clearance + refinement): "
          f"{master_step * 1e6:7.1f} us per communication step")
    print(f"ratio master / FMPy-SSP: {master_step / ssp_step:5.2f}   (aim: below 1.0)")
    print(f"  the same ratio round by round (each round's three runs back to back, the host drifts): median "
          f"{per_round[len(per_round) // 2]:.2f}, from {per_round[0]:.2f} to {per_round[-1]:.2f}")
    print(f"one release without history: {best['master'] * 1e3:6.2f} ms = {1 / best['master']:6.1f} releases/s "
          f"on one core (aim 150)")
    print(f"one release with history:    {best['master_hist'] * 1e3:6.2f} ms = {1 / best['master_hist']:6.1f} "
          f"releases/s on one core (aim 100)")


if __name__ == "__main__":
    main()

"""Cost of the whole master per communication step, against the bare FMU stepping.

Measured in the same run, on the SPICE nominal release:
  baseline A: the two FMUs stepped through fmpy's own API (FMU2Slave.setReal /
              doStep / getReal with Python lists), one store + one ejector step
              per communication step, no coupling logic;
  baseline B: the same through prebuilt ctypes arrays (orchestrator.cosim.fmu.RealPort);
  master:     ReleaseSimulator.run (coupling + aero + clearance + d_min
              refinement), per communication step, and the wall time of one
              nominal release (without and with the time history);
  variants:   the same release with the step loop and the aerodynamic loads in Python (the
              path without gcc), with the loop in Python and the loads in C (a release that
              records its time history), and both in C (a campaign's release), interleaved.
Prints the ratios master / baseline.  Run: .venv/bin/python benchmarks/bench_release.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from orchestrator.case.loader import load_case  # noqa: E402
from orchestrator.cosim.connections import EJECTOR_INPUTS, EJECTOR_OUTPUTS, STORE_INPUTS, STORE_OUTPUTS  # noqa: E402
from orchestrator.cosim.simulator import ReleaseSimulator  # noqa: E402


def best(fn, repeat=7):
    b = float("inf")
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        b = min(b, time.perf_counter() - t0)
    return b, out


def loop_and_loads_variants(sim, cond, rounds: int = 7) -> dict:
    """Best time of one release: {"C loop": the step loop and the loads in C (a campaign's
    release), "Python loop": the loop in Python, the loads in C (a release with its time history),
    "Python loads": both in Python (no gcc)}, interleaved round by round."""
    from orchestrator.cosim import exchange, master

    attach, compiled = exchange.Exchange.attach_aero, master._compiled_loop
    variants = {"C loop": (attach, compiled), "Python loop": (attach, lambda *a, **k: None),
                "Python loads": (lambda self, *a, **k: False, lambda *a, **k: None)}
    best_of = {k: float("inf") for k in variants}
    for _ in range(rounds):
        for name, (a, c) in variants.items():
            exchange.Exchange.attach_aero, master._compiled_loop = a, c
            try:
                best_of[name] = min(best_of[name], best(lambda: sim.run(cond, record=False), 3)[0])
            finally:
                exchange.Exchange.attach_aero, master._compiled_loop = attach, compiled
    return best_of


def main():
    case = load_case(ROOT / "cases" / "f16_spice")
    sim = ReleaseSimulator(case)
    cond = case.condition()
    sim.run(cond, record=False)  # caches: wing stiffness for the efficiency, geometry
    t_rel, res = best(lambda: sim.run(cond, record=False))
    t_rec, _ = best(lambda: sim.run(cond, record=True))
    variants = loop_and_loads_variants(sim, cond)
    n = res.summary.n_steps
    h_stroke = case.spec.simulation.step_stroke_s

    # the same number of steps, bare FMUs (same parameters as the release)
    store_par, ej_par, _ = sim.fmu_parameters(cond, 0.02)
    S, E = sim.store, sim.ejector
    s_vr_in = [S.vr[k] for k in STORE_INPUTS]
    s_vr_out = [S.vr[k] for k in STORE_OUTPUTS]
    e_vr_in = [E.vr[k] for k in EJECTOR_INPUTS]
    e_vr_out = [E.vr[k] for k in EJECTOR_OUTPUTS]

    def bare_list_api():
        S.reset(), E.reset()
        S.setup(store_par), E.setup(ej_par)
        s, e = S.slave, E.slave
        t, h = 0.0, h_stroke
        su, eu = [0.0] * len(s_vr_in), [0.0] * len(e_vr_in)
        for _ in range(n):
            e.setReal(e_vr_in, eu)
            e.doStep(t, h)
            e.getReal(e_vr_out)
            s.setReal(s_vr_in, su)
            s.doStep(t, h)
            s.getReal(s_vr_out)
            t += h

    def bare_ports():
        S.reset(), E.reset()
        S.setup(store_par), E.setup(ej_par)
        si, so, ei, eo = S.port(list(STORE_INPUTS)), S.port(list(STORE_OUTPUTS)), E.port(list(EJECTOR_INPUTS)), E.port(list(EJECTOR_OUTPUTS))
        t, h = 0.0, h_stroke
        for _ in range(n):
            ei.set()
            E.do_step(t, h)
            eo.get()
            si.set()
            S.do_step(t, h)
            so.get()
            t += h

    t_a, _ = best(bare_list_api)
    t_b, _ = best(bare_ports)
    sim.close()
    per = t_rel / n
    print(f"SPICE nominal release: {n} communication steps, {res.summary.t_final_s:.3f} s simulated, "
          f"d_min {res.summary.d_min_in:.3f} in")
    print(f"  baseline A, two FMUs via fmpy list API : {t_a / n * 1e6:7.1f} us/step")
    print(f"  baseline B, two FMUs via prebuilt ports: {t_b / n * 1e6:7.1f} us/step")
    print(f"  master (coupling+aero+clearance)       : {per * 1e6:7.1f} us/step   "
          f"x{t_rel / t_a:4.2f} of A, x{t_rel / t_b:4.2f} of B")
    print(f"  one nominal release, no history        : {t_rel * 1e3:7.1f} ms")
    print(f"  one nominal release, with history      : {t_rec * 1e3:7.1f} ms")
    base = variants["Python loads"]
    for name, what in (("Python loads", "step loop and loads in Python (baseline)"),
                       ("Python loop", "step loop in Python, loads in C"), ("C loop", "step loop and loads in C")):
        print(f"  {what:39s}: {variants[name] * 1e3:7.2f} ms a release, x{variants[name] / base:4.2f}")


if __name__ == "__main__":
    main()

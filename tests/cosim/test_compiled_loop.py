"""The master's step loop in C (cosim/exchange.c loop_steps, driven by cosim/master.py
_run_chunked) against the Python loop (_run_python), the reference: the same release to the
last bit (summary, samples, end time and reason) over the conditions a campaign runs, with the
aerodynamics or the ejector off, with the steps halved, and when a release fails."""

from __future__ import annotations

import ctypes
import dataclasses
import json
import shutil

import pytest

from orchestrator.case.loader import load_case
from orchestrator.core.files import json_safe
from orchestrator.cosim import master
from orchestrator.cosim.simulator import ReleaseSimulator
from orchestrator.studies.envelope import envelope_points

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None,
                                reason="no C compiler: the Python loop is the only one")

CASE = "cases/f16_spice"


def _summary(res) -> str:
    d = json_safe(dataclasses.asdict(res.summary))
    d.pop("wall_time_s", None)
    return json.dumps(d, sort_keys=True)


def _both(sim, monkeypatch, cond, **kw):
    used = []
    real = master._compiled_loop

    def spy(*a, **k):
        used.append(real(*a, **k))
        return used[-1]

    monkeypatch.setattr(master, "_compiled_loop", spy)
    fast = sim.run(cond, record=False, **kw)
    monkeypatch.setattr(master, "_compiled_loop", lambda *a, **k: None)
    slow = sim.run(cond, record=False, **kw)
    monkeypatch.setattr(master, "_compiled_loop", real)
    assert used and used[-1] is not None  # the compiled loop ran
    return fast, slow


def _conditions(case):
    pts = envelope_points(case, {"mach": [0.8, 0.95], "altitude_ft": [5000, 25000, 40000]})
    conds = [case.condition(**p.changes()) for p in pts]
    nominal = case.condition()
    conds += [case.condition(aero_deltas={"Cn": 0.25, "Cm": -0.25, "Cl": 0.1}),
              case.condition(aero_deltas={"CY": -0.2, "CZ": 0.3}, load_factor=2.0),
              case.condition(ejection_efficiency=0.7), case.condition(aircraft_weight_delta_kg=-1360.0),
              case.condition(blend="step"), nominal]
    return conds


def test_the_compiled_loop_is_the_python_loop_over_a_campaigns_conditions(monkeypatch):
    case = load_case(CASE)
    with ReleaseSimulator(case) as sim:
        for cond in _conditions(case):
            fast, slow = _both(sim, monkeypatch, cond)
            assert _summary(fast) == _summary(slow), cond


@pytest.mark.parametrize("kw", [{"aero_on": False}, {"ejector_on": False}, {"steps_scale": 0.5},
                                {"simulation": {"t_end_s": 0.08}}])
def test_the_compiled_loop_is_the_python_loop_off_the_beaten_path(monkeypatch, kw):
    case = load_case(CASE)
    with ReleaseSimulator(case) as sim:
        fast, slow = _both(sim, monkeypatch, case.condition(), **kw)
        assert _summary(fast) == _summary(slow)
        assert fast.summary.status == "ok"


def test_a_blow_up_fails_both_loops_at_the_same_sample(monkeypatch):
    """A store of a milligram under the ejector's force leaves every sensible range at once: the
    blow-up guard refuses the same sample in both loops, with the same reason."""
    case = load_case(CASE)
    with ReleaseSimulator(case) as sim:
        fast, slow = _both(sim, monkeypatch, case.condition(), store_overrides={"m": 1e-6},
                           ejector_overrides={"m_store": 1e-6})  # one mass in both FMUs (cosim/parameters.py)
    assert fast.summary.status == slow.summary.status == "failed"
    assert fast.summary.reason == slow.summary.reason and "blow-up" in fast.summary.reason
    assert fast.summary.n_steps == slow.summary.n_steps and fast.summary.t_final_s == slow.summary.t_final_s
    assert _summary(fast) == _summary(slow)


def test_a_time_history_or_another_observer_takes_the_python_loop(monkeypatch):
    case = load_case(CASE)
    with ReleaseSimulator(case) as sim:
        used = []
        real = master._compiled_loop
        monkeypatch.setattr(master, "_compiled_loop", lambda *a, **k: used.append(real(*a, **k)) or used[-1])
        sim.run(case.condition(), record=True)
    assert used == [None]


@pytest.mark.parametrize("variant", ["PyConstantForceEjector", "PyEjectorInterp", "PyEjectorMisfire"])
def test_the_compiled_loop_is_the_python_loop_with_other_ejectors(monkeypatch, py_ejectors, variant):
    """pythonfmu ejectors: one of constant force, one that refuses input derivatives (held inputs),
    one whose fmi2DoStep fails (the release fails at the same sample with the FMU's message; a
    fresh simulator for each loop, since the FMU is unusable after its fatal error)."""
    case = load_case(CASE).with_simulation(t_end_s=0.15)
    real = master._compiled_loop
    out = []
    for loop in (real, lambda *a, **k: None):
        used = []
        monkeypatch.setattr(master, "_compiled_loop", lambda *a, **k: used.append(loop(*a, **k)) or used[-1])
        sim = ReleaseSimulator(case, ejector_fmu=py_ejectors[variant])
        try:
            out.append(sim.run(case.condition(), record=False))
        finally:
            sim.close()
        assert (used[-1] is None) == (loop is not real)
    monkeypatch.setattr(master, "_compiled_loop", real)
    fast, slow = out
    assert _summary(fast) == _summary(slow)
    if variant == "PyEjectorMisfire":
        assert fast.summary.status == "failed" and "misfire" in fast.summary.reason


DOSTEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)


@pytest.mark.parametrize("role, t_fail", [("ejector", 0.0), ("ejector", 0.0123), ("store", 0.0123), ("store", 0.2)])
def test_an_fmu_step_that_fails_fails_both_loops_at_the_same_sample(monkeypatch, role, t_fail):
    """fmi2DoStep returning fmi2Error from t_fail on (a wrapper around the FMU's own function),
    during the stroke and after the vent: the same failure, reason, sample and impulse."""
    keep = []
    real_open = master._open

    def failing_open(S, E, setup, notes):
        P = real_open(S, E, setup, notes)
        x = (P.store_exchange if role == "store" else P.ejector_exchange)._x
        real = DOSTEP(x.do_step)
        wrapped = DOSTEP(lambda c, t, h, flag: 2 if t >= t_fail else real(c, t, h, flag))
        keep.append((wrapped, real))
        x.do_step = ctypes.cast(wrapped, ctypes.c_void_p).value
        return P

    monkeypatch.setattr(master, "_open", failing_open)
    case = load_case(CASE)
    with ReleaseSimulator(case) as sim:
        fast, slow = _both(sim, monkeypatch, case.condition())
    assert fast.summary.status == "failed" and "fmi2DoStep" in fast.summary.reason
    assert _summary(fast) == _summary(slow)


def test_an_fmu_error_reading_the_ejector_at_release_is_the_releases_reason_not_raised(monkeypatch):
    """The Python loop (a time history) reads the ejector's outputs at t = 0 inside its error
    handling, as every later call: the release fails with the FMU's error as its reason."""
    from orchestrator.cosim import fmu

    case = load_case(CASE)
    real = fmu.RealPort.read

    def read(self):
        if "F_fwd" in self.names:  # the ejector's outputs
            raise fmu.FMUCallError("EjectorElasticWing.fmu (ejector): fmi2GetReal failed (test)")
        return real(self)

    with ReleaseSimulator(case) as sim:
        monkeypatch.setattr(fmu.RealPort, "read", read)
        res = sim.run(case.condition(), record=True)
    assert res.summary.status == "failed" and "fmi2GetReal failed (test)" in res.summary.reason


def test_a_release_does_not_depend_on_the_one_before_it(monkeypatch):
    """The ports and exchanges an FMU instance keeps from release to release (FMUInstance.
    release_ports) start every release as new ones: the same release, after others with the
    aerodynamics on, a time history, a failure and another condition, gives the bits it gives in
    a fresh simulator, with the aerodynamics or the ejector off and on either loop."""
    case = load_case(CASE)
    nominal = case.condition()
    loaded = case.condition(aero_deltas={"Cn": 0.25, "Cm": -0.25}, load_factor=2.0, configuration="clean")
    cases = [dict(aero_on=False), dict(ejector_on=False), dict()]
    for python_loop in (False, True):
        if python_loop:
            monkeypatch.setattr(master, "_compiled_loop", lambda *a, **k: None)
        for kw in cases:
            with ReleaseSimulator(case) as fresh:
                first = _summary(fresh.run(nominal, record=False, **kw))
            with ReleaseSimulator(case) as used:
                used.run(loaded, record=True)
                used.run(loaded, record=False, steps_scale=0.5)
                used.run(case.condition(mach=0.95, altitude_ft=40000.0), record=False, aero_on=False)
                assert _summary(used.run(nominal, record=False, **kw)) == first, (python_loop, kw)


def test_a_simulator_dropped_without_close_closes_its_fmus_at_once():
    """The ports and exchanges an instance keeps refer to it weakly: with the garbage collector
    off, dropping a simulator that ran releases (both loops) frees its FMU instances and removes
    their extraction folders at once, as before they were kept."""
    import gc
    import weakref
    from pathlib import Path

    from orchestrator.cosim import fmu

    case = load_case(CASE)
    with ReleaseSimulator(case) as warm:  # the wing calibration (scipy's brentq: cycles of its own) done
        warm.run(case.condition(), record=False)
    gc.collect()
    before = set(fmu._OPEN)
    gc.disable()
    try:
        sim = ReleaseSimulator(case)
        sim.run(case.condition(), record=False)
        sim.run(case.condition(), record=True)
        mine = [weakref.ref(i) for i in set(fmu._OPEN) - before]
        folders = [Path(r()._tmp) for r in mine]
        assert len(mine) == 2 and all(f.is_dir() for f in folders)
        del sim
        assert [r() for r in mine] == [None, None] and not any(f.exists() for f in folders)
        assert set(fmu._OPEN) - before == set()
    finally:
        gc.enable()


def test_sample_many_checks_the_stop_rule_at_the_samples_sample_checks_it_at():
    """ClearanceObserver.sample_many (the compiled loop's samples, several per call) against
    sample (one at a time): the same samples kept, the rule checked after the same samples, the
    same stop, over random strokes, call sizes and stops."""
    import random

    from orchestrator.cosim.observers import ClearanceObserver, Stop

    def observer(stop_at_check):
        ob = object.__new__(ClearanceObserver)
        ob._n, ob._checked, ob.times, ob.stroking, ob.checks = 0, 0, [], [], []

        def check_stop():
            ob.checks.append(ob._n)
            ob._checked = ob._n
            return Stop("test", ob._n - 1) if len(ob.checks) == stop_at_check else None
        ob.check_stop = check_stop
        return ob

    rng = random.Random(3)
    for trial in range(300):
        n = rng.randrange(1, 120)
        vent = rng.randrange(0, n + 1)
        stroking = [1 if k < vent or rng.random() < 0.05 else 0 for k in range(n)]
        times = [k * 1e-3 for k in range(n)]
        stop_at = rng.randrange(1, 6)
        one, many = observer(stop_at), observer(stop_at)
        for k in range(n):
            why = one.sample(times[k], None, None, None, bool(stroking[k]))
            if why:
                break
        i, why_many = 0, None
        while i < n and not why_many:
            size = rng.randrange(1, 40)
            why_many, used = many.sample_many(times[i:i + size], stroking[i:i + size])
            i += used
        assert (many.times, many.stroking, many.checks, many._n) == (one.times, one.stroking, one.checks, one._n)
        assert why_many == why

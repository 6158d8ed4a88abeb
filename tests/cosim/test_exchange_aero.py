"""The store's aerodynamic loads computed in C inside its exchange (cosim/exchange.c aero_update)
against the Python reference (physics/aero.py AeroModel.loads on core/frames.py
relative_wind_body): the same bits on random states in both blends, at zero airspeed, and for
whole releases, whose time histories and d_min are identical with and without the C loads."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from orchestrator.case.loader import load_case
from orchestrator.core.frames import relative_wind_body
from orchestrator.cosim import exchange
from orchestrator.cosim.connections import STORE_OUTPUTS
from orchestrator.cosim.simulator import ReleaseSimulator
from orchestrator.physics.aero import AeroModel

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None,
                                reason="no C compiler: the Python loads are the only ones")

CASE = "cases/f16_spice"


def _python_loads(model, y, V, alpha_A, rho):
    s = dict(zip(STORE_OUTPUTS, y))
    u, v, w = relative_wind_body((s["vX"], s["vY"], s["vZ"]), (s["q0"], s["q1"], s["q2"], s["q3"]), V, alpha_A)
    return list(model.loads(s["Z"], u, v, w, s["p"], s["q"], s["r"], rho))


def _random_outputs(rng, V, alpha_A):
    y = rng.uniform(-1.0, 1.0, len(STORE_OUTPUTS))
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    s = dict(zip(STORE_OUTPUTS, y))
    s.update(Z=rng.uniform(-8.0, 0.5), q0=q[0], q1=q[1], q2=q[2], q3=q[3])
    s.update(vX=V * math.cos(alpha_A) + rng.uniform(-40, 40), vY=rng.uniform(-10, 10),
             vZ=V * math.sin(alpha_A) + rng.uniform(-40, 40))
    s.update(p=rng.uniform(-6, 6), q=rng.uniform(-3, 3), r=rng.uniform(-3, 3))
    return [float(s[n]) for n in STORE_OUTPUTS]


@pytest.mark.parametrize("blend", ["linear", "step"])
def test_c_loads_are_the_python_loads_to_the_bit(blend):
    case = load_case(CASE)
    cond = case.condition()
    data = case.aero_data(cond)
    model = AeroModel(data, 0.95, math.radians(1.3), blend=blend, blend_distance=4.0,
                      deltas={"Cn": 0.25, "Cm": -0.1, "CY": 0.05}, incidence_rad=0.01,
                      carriage_scales={"Cl": 1.2, "CZ": 0.8})
    V, alpha_A, rho = 300.0, math.radians(1.3), 1.06
    a = exchange.aero_struct(model, V, alpha_A, rho, STORE_OUTPUTS, ())
    rng = np.random.default_rng(7)
    for _ in range(500):
        y = _random_outputs(rng, V, alpha_A)
        assert exchange.c_loads(a, y) == _python_loads(model, y, V, alpha_A, rho)
    # the store moving with the air: no airspeed, no incidence, no load
    y = _random_outputs(rng, V, alpha_A)
    s = dict(zip(STORE_OUTPUTS, y), vX=V * math.cos(alpha_A), vY=0.0, vZ=V * math.sin(alpha_A))
    y = [s[n] for n in STORE_OUTPUTS]
    c = exchange.c_loads(a, y)
    assert c == _python_loads(model, y, V, alpha_A, rho)
    assert c[:6] == [0.0] * 6  # (-0.0 counts as 0.0)
    assert c[7] == 0.0  # beta_S


def test_c_loads_follow_python_on_non_finite_states():
    """An infinite or NaN velocity (a blown-up state, before the guard ends the release): the
    same values, NaN where Python has NaN (Python's clamp of v/V turns a NaN into 1.0)."""
    case = load_case(CASE)
    model = AeroModel(case.aero_data(case.condition()), 0.95, math.radians(1.3))
    V, alpha_A, rho = 300.0, math.radians(1.3), 1.06
    a = exchange.aero_struct(model, V, alpha_A, rho, STORE_OUTPUTS, ())
    base = {n: 0.0 for n in STORE_OUTPUTS}
    for changes in ({"q0": 1.0, "vX": -math.inf, "vY": math.inf}, {"q0": 1.0, "vX": 1e200, "vY": 1e200},
                    {"q0": 1.0, "vX": math.nan}, {"q0": 0.5, "q1": 0.5, "q2": 0.6, "q3": 0.3, "vX": -math.inf,
                                                 "vY": 1.0}):
        y = [{**base, **changes}[n] for n in STORE_OUTPUTS]
        c, py = exchange.c_loads(a, y), _python_loads(model, y, V, alpha_A, rho)
        assert np.array_equal(np.array(c), np.array(py), equal_nan=True), (changes, c, py)


def _release(monkeypatch, c_aero: bool, cond_changes: dict):
    if not c_aero:
        monkeypatch.setattr(exchange.Exchange, "attach_aero", lambda self, *a, **k: False)
    case = load_case(CASE)
    with ReleaseSimulator(case) as sim:
        res = sim.run(case.condition(**cond_changes), record=True)
    monkeypatch.undo()
    return res


@pytest.mark.parametrize("changes", [{}, {"configuration": "clean", "span": "S2", "mach": 0.8,
                                          "aero_deltas": {"Cn": 0.25, "Cl": -0.1}}])
def test_a_release_with_the_c_loads_is_the_python_release_to_the_bit(monkeypatch, changes):
    used = []
    attach = exchange.Exchange.attach_aero

    def spy(self, *a, **k):
        used.append(attach(self, *a, **k))
        return used[-1]

    monkeypatch.setattr(exchange.Exchange, "attach_aero", spy)
    case = load_case(CASE)
    with ReleaseSimulator(case) as sim:
        fast = sim.run(case.condition(**changes), record=True)
    monkeypatch.undo()
    assert used == [True]  # the C loads were on
    slow = _release(monkeypatch, False, changes)
    assert fast.summary.d_min_m == slow.summary.d_min_m and fast.summary.t_dmin_s == slow.summary.t_dmin_s
    assert fast.table.columns == slow.table.columns
    assert np.array_equal(fast.table.values, slow.table.values, equal_nan=True)

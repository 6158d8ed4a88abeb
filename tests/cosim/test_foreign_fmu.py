"""An ejector built with another tool (pythonfmu 0.7.0) from docs/FMU_CONTRACT.md alone:
fmu-check, a release against hand calculation, held inputs when input derivatives are
refused, what a release says about the efficiency, a small campaign, and a clean exit
every time.

The FMUs are built once per session from tests/models/PyConstantForceEjector.py
(tests/conftest.py, ``py_ejectors``): constant forces of 20 kN (forward) and 25 kN (aft)
over a 0.1 m stroke from a rigid rack, and variants that break one thing each.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.case.loader import CaseError, load_case
from orchestrator.cli.main import main
from orchestrator.core.units import G0
from orchestrator.cosim.simulator import ReleaseSimulator
from orchestrator.studies.store import ResultStore
from orchestrator.studies.tasks import CaseRef, case_fingerprint

ROOT = Path(__file__).resolve().parents[2]
CASE = ROOT / "cases" / "f16_spice"
F_FWD, F_AFT, STROKE = 20000.0, 25000.0, 0.1  # tests/models/PyConstantForceEjector.py defaults


@pytest.fixture(scope="module")
def case():
    return load_case(CASE).with_simulation(t_end_s=0.15)


@pytest.fixture(scope="module")
def py_sim(case, py_ejectors):
    sim = ReleaseSimulator(case, ejector_fmu=py_ejectors["PyConstantForceEjector"])
    yield sim
    sim.close()


# -- fmu-check -----------------------------------------------------------------------------------


def test_fmu_check_passes_and_reports_what_the_ejector_did(py_ejectors, capsys):
    assert main(["fmu-check", str(py_ejectors["PyConstantForceEjector"]), "--role", "ejector"]) == 0
    out = capsys.readouterr().out
    assert "PythonFMU 0.7.0" in out and "against Store6DOF.fmu" in out
    assert "PASS impulse is the integral of the forces" in out
    assert "F_fwd 20000 N, F_aft 25000 N" in out
    assert "WARN fmpy validate" in out and "InitialUnknowns" in out  # reported, not fatal ...
    assert main(["fmu-check", str(py_ejectors["PyConstantForceEjector"]), "--role", "ejector", "--strict"]) == 2


def test_fmu_check_catches_an_ejector_that_fails_at_run_time(py_ejectors, capsys):
    """Passes the static contract; its fmi2DoStep fails: exit 3 with the FMU's own message."""
    assert main(["fmu-check", str(py_ejectors["PyEjectorMisfire"]), "--role", "ejector", "--static"]) == 0
    assert main(["fmu-check", str(py_ejectors["PyEjectorMisfire"]), "--role", "ejector"]) == 3
    err = capsys.readouterr().err
    assert "fmi2DoStep failed" in err and "cartridge misfire at t = 0.0" in err


def test_fmu_check_catches_an_impulse_in_the_wrong_unit(py_ejectors, capsys):
    """kN s instead of N s (pythonfmu declares no unit, so the static check cannot see it): exit 1."""
    assert main(["fmu-check", str(py_ejectors["PyEjectorKiloImpulse"]), "--role", "ejector"]) == 1
    assert "FAIL impulse is the integral of the forces" in capsys.readouterr().out


# -- a release against hand calculation ------------------------------------------------------


def test_release_impulse_and_end_of_stroke_speed_by_hand(case, py_sim):
    """No aero, the forward piston at 0.5 m so that 20 kN x 0.5 m = 25 kN x 0.4 m: no pitching
    moment, both piston points move with the CG.  Under (F_fwd + F_aft)/m + N g cos(alpha_A)
    the stroke s is used up at t_s = sqrt(2 s / a), the impulse is (F_fwd + F_aft) t_s, and at
    the first sample after it vZ = -impulse/m - N g cos(alpha_A) t (frame A, Z up)."""
    cond = case.condition(ejection_efficiency=1.0)
    res = py_sim.run(cond, aero_on=False, store_overrides={"xp_fwd": 0.5})
    assert res.summary.status == "ok", res.summary.reason
    h = res.history
    m = case.spec.store.mass_kg
    g = cond.load_factor * G0 * math.cos(math.radians(res.summary.inputs.alpha_A_deg))
    t_s = math.sqrt(2 * STROKE / ((F_FWD + F_AFT) / m + g))
    impulse = h["impulse"].iloc[-1]
    assert impulse == pytest.approx((F_FWD + F_AFT) * t_s, rel=3e-4)
    k = int(((h["F_fwd"] == 0) & (h["F_aft"] == 0) & (h["t"] > 0)).idxmax())
    row = h.iloc[k]
    assert row["t"] - 0.001 < t_s <= row["t"]  # the first sample after the stroke ends
    assert row["vZ"] == pytest.approx(-impulse / m - g * row["t"], rel=1e-9)
    assert row["vZ"] == pytest.approx(-(F_FWD + F_AFT) / m * t_s - g * row["t"], rel=3e-4)
    assert h["pitch_deg"].abs().max() < 1e-9


def test_input_derivatives_refused_fall_back_to_held_inputs(case, py_sim, py_ejectors):
    """Declares canInterpolateInputs, refuses fmi2SetRealInputDerivatives: the release runs
    with held inputs, gives the same numbers as the FMU that does not declare it, and says so."""
    cond = case.condition(ejection_efficiency=1.0)
    sim = ReleaseSimulator(case, ejector_fmu=py_ejectors["PyEjectorInterp"])
    try:
        res = sim.run(cond, aero_on=False)
        again = sim.run(cond, aero_on=False)  # decided once per instance; said every time
    finally:
        sim.close()
    held = py_sim.run(cond, aero_on=False)
    assert res.summary.status == "ok", res.summary.reason
    note = [n for n in res.summary.notes if "canInterpolateInputs" in n]
    assert note and "FMI function not supported: fmi2SetRealInputDerivatives" in note[0]
    assert any("canInterpolateInputs" in n for n in again.summary.notes)
    assert res.history["impulse"].iloc[-1] == held.history["impulse"].iloc[-1]
    assert res.history["vZ"].iloc[-1] == held.history["vZ"].iloc[-1]


def test_an_ejector_without_wing_says_the_efficiency_was_not_applied(case, py_sim, py_ejectors, tmp_path, capsys):
    res = py_sim.run(case.condition(), record=False)  # the case's nominal 0.90
    inputs = res.summary.inputs
    assert inputs.ejection_efficiency is None and inputs.ejection_efficiency_requested == 0.9
    assert any("nominal ejection efficiency 0.9" in n and "not applied" in n for n in res.summary.notes)
    with pytest.raises(CaseError, match=r"PyConstantForceEjector\.fmu.*ejection efficiency of 0\.7 cannot be set"):
        py_sim.run(case.condition(ejection_efficiency=0.7), record=False)
    out = tmp_path / "run"
    assert main(["run", str(CASE), "--ejector-fmu", str(py_ejectors["PyConstantForceEjector"]), "--out", str(out),
                 "--no-report", "--t-end", "0.3"]) == 0
    assert "note: PyConstantForceEjector.fmu has no elastic-wing parameters" in capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert s["notes"] and s["inputs"]["ejection_efficiency_requested"] == 0.9


def test_two_python_fmus_of_one_module_name_each_run_their_own_code(py_ejectors, py_ejector_builder, tmp_path):
    """pythonfmu imports an FMU's module by name into the master's interpreter: a second FMU
    with the same name but other code must not run the first one's."""
    from orchestrator.cosim.fmu import FMUInstance

    kilo = py_ejector_builder("PyEjectorKiloImpulse", tmp_path, class_name="PyConstantForceEjector")
    got = []
    for path in (py_ejectors["PyConstantForceEjector"], kilo):
        inst = FMUInstance(path, "ejector")
        inst.setup({})
        inst.do_step(0.0, 0.001)
        got.append(inst.get(["impulse_fwd"])[0])
        inst.close()
    assert got == pytest.approx([F_FWD * 0.001, F_FWD * 0.001 / 1000], rel=1e-12)


# -- a small campaign -------------------------------------------------------------------------------


def test_campaign_takes_the_swap_to_its_workers_and_its_fingerprint(py_ejectors, tmp_path):
    fmu = py_ejectors["PyConstantForceEjector"]
    out = tmp_path / "campaign"
    assert main(["campaign", str(CASE), "--ejector-fmu", str(fmu), "--env-mach", "0.95", "--env-altitude-ft",
                 "8000", "--env-configurations", "tank", "--env-spans", "S0", "--until", "envelope",
                 "--workers", "1", "--no-report", "--no-progress", "--t-end", "0.3", "--out", str(out)]) == 0
    manifest = json.loads((out / "campaign.json").read_text())
    assert manifest["fmus"]["ejector"]["path"] == str(fmu) and manifest["fmus"]["ejector"]["swapped"]
    assert manifest["fingerprint"] == case_fingerprint(CaseRef.make(CASE, {"t_end_s": 0.3}, None, fmu).load())
    assert manifest["fingerprint"] != case_fingerprint(CaseRef.make(CASE, {"t_end_s": 0.3}).load())
    records = list(ResultStore(out).records().values())
    assert len(records) == 1 and records[0]["status"] == "ok"
    assert records[0]["summary"]["inputs"]["ejector_fmu"] == str(fmu)
    assert records[0]["worker"]["pid"] != os.getpid()  # it ran in a pool worker
    assert any("not applied" in n for n in manifest["notes"])


def test_campaign_names_a_swap_that_breaks_the_contract(py_ejectors, tmp_path, capsys):
    assert main(["campaign", str(CASE), "--store-fmu", str(py_ejectors["PyConstantForceEjector"]),
                 "--until", "envelope", "--serial", "--out", str(tmp_path / "c")]) == 2
    assert "role 'store'" in capsys.readouterr().err


# -- a clean exit, every time -----------------------------------------------------------------------

# An FMU with a log line pending when it is freed (pythonfmu 0.7.0 frees its logger before the
# slave that flushes the line through it: tests/models, cosim/fmu.py).  MALLOC_PERTURB_ makes
# glibc overwrite freed memory, so a use after free crashes every time instead of now and then.
LIFECYCLE = """
import sys
from orchestrator.cosim.fmu import FMUInstance
e = FMUInstance(sys.argv[1], "ejector")
mode = sys.argv[2]
if mode != "instantiated":
    e.setup({})
    e.do_step(0.0, 0.001)
if mode == "reset":
    e.reset()
if mode == "atexit":
    sys.exit(0)  # left open: closed by atexit, before the interpreter shuts down
e.close()
assert any("rigid rack" in line for line in e.log), e.log  # the pending line was delivered
"""


@pytest.mark.parametrize("mode", ["instantiated", "stepped", "reset", "atexit"])
def test_a_foreign_fmu_exits_cleanly_every_time(py_ejectors, mode):
    env = {**os.environ, "MALLOC_PERTURB_": "165", "PYTHONPATH": str(ROOT)}
    for _ in range(3):
        p = subprocess.run([sys.executable, "-c", LIFECYCLE, str(py_ejectors["PyEjectorChatty"]), mode], env=env,
                           capture_output=True, text=True, cwd=ROOT)
        assert p.returncode == 0, p.stderr[-2000:]


def test_the_command_line_exits_cleanly_with_a_foreign_fmu(py_ejectors, tmp_path):
    """A good release (exit 0) and a condition outside the data after the FMUs were loaded (exit 2)."""
    env = {**os.environ, "MALLOC_PERTURB_": "165"}
    base = [sys.executable, "-m", "orchestrator", "run", str(CASE), "--ejector-fmu", str(py_ejectors["PyEjectorChatty"]),
            "--no-report", "--t-end", "0.3", "--out", str(tmp_path / "run")]
    for extra, rc in (([], 0), (["--mach", "2.5"], 2), ([], 0)):
        p = subprocess.run(base + extra, env=env, capture_output=True, text=True, cwd=ROOT)
        assert p.returncode == rc, p.stdout[-1000:] + p.stderr[-2000:]

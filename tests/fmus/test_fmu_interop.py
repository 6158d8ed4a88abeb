"""What another FMI tool reads from the project's FMUs: model structure, units, serialized
state, sources that build on their own, and a build that refuses an invalid description."""

from __future__ import annotations

import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

import fmus.model_description as md_mod
from fmus.build import MODELICA_DIR, ModelicaBuildError, build_fmu, flatten
from fmus.hoist import hoist
from fmus.model_description import base_unit
from orchestrator.core.units import DEG_PER_RAD


def _by_name(md):
    return {v.name: v for v in md.modelVariables}


def _deps(md):
    """{output name: sorted names of the knowns it depends on} from <Outputs>."""
    return {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}


def test_ejector_forces_depend_on_their_own_piston_point_only(fmu_paths):
    deps = _deps(read_model_description(str(fmu_paths["ejector"])))
    assert deps["F_fwd"] == ["z_fwd"] and deps["e_fwd"] == ["z_fwd"]
    assert deps["F_aft"] == ["z_aft"] and deps["e_aft"] == ["z_aft"]
    # impulses and the wing are states (or sums of states): no direct feedthrough
    assert deps["impulse_fwd"] == deps["impulse_aft"] == deps["impulse"] == deps["w"] == []


def test_store_has_no_direct_feedthrough_so_no_algebraic_loop(fmu_paths):
    md = read_model_description(str(fmu_paths["store"]))
    deps = _deps(md)
    assert set(deps) == {v.name for v in md.modelVariables if v.causality == "output"}
    assert all(d == [] for d in deps.values())
    # the loop store.z -> ejector -> F -> store is broken by the store (its z are states' functions)
    ej = _deps(read_model_description(str(fmu_paths["ejector"])))
    assert ej["F_fwd"] == ["z_fwd"] and deps["z_fwd"] == []


def test_initial_unknowns_list_the_exact_knowns_they_depend_on(fmu_paths):
    md = read_model_description(str(fmu_paths["ejector"]))
    init = {u.variable.name: {d.name for d in u.dependencies} for u in md.initialUnknowns}
    assert {"z_aft", "w", "travel_aft", "stroke", "stroke_end_band", "force_scale", "rigid_wing",
            "curve_vs_time", "t_aft[3]", "s_aft[3]", "F_aft_curve[3]"} <= init["F_aft"]
    assert "z_fwd" not in init["F_aft"] and "fmu_max_substep" not in init["F_aft"]
    assert init["impulse"] == {"impulse_fwd", "impulse_aft"}


@pytest.mark.parametrize("role", ["store", "ejector"])
def test_every_unit_has_its_si_base_and_angles_display_in_degrees(fmu_paths, role):
    md = read_model_description(str(fmu_paths[role]))
    units = {u.name: u for u in md.unitDefinitions}
    assert units and all(u.baseUnit is not None for u in units.values())
    for v in md.modelVariables:
        assert v.unit, f"{v.name} has no unit"
        if v.unit in ("rad", "rad/s"):
            assert v.displayUnit == v.unit.replace("rad", "deg")
            disp = {d.name: d for d in units[v.unit].displayUnits}[v.displayUnit]
            assert disp.factor == pytest.approx(DEG_PER_RAD, rel=1e-15)
    if role == "store":
        n = units["N.m"].baseUnit
        assert (n.kg, n.m, n.s) == (1, 2, -2)
        assert _by_name(md)["theta"].displayUnit == "deg"


def test_curve_abscissas_carry_their_own_units(fmu_paths):
    v = _by_name(read_model_description(str(fmu_paths["ejector"])))
    assert all(v[f"s_{p}[{i}]"].unit == "m" and v[f"t_{p}[{i}]"].unit == "s"
               for p in ("fwd", "aft") for i in range(1, 17))


def test_unit_strings_to_si_base():
    assert base_unit("N.s/m") == ({"kg": 1, "s": -1}, 1.0)
    assert base_unit("kg.m2") == ({"kg": 1, "m": 2}, 1.0)
    assert base_unit("1/s") == ({"s": -1}, 1.0)
    assert base_unit("1") == ({}, 1.0)
    with pytest.raises(ValueError, match="furlong"):
        base_unit("furlong/s")


def _slave(fmu, name="s"):
    md = read_model_description(str(fmu))
    d = extract(str(fmu))
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate()
    return md, d, s


def test_serialized_state_replays_exactly_and_refuses_another_fmu(fmu_paths):
    md, d, s = _slave(fmu_paths["ejector"])
    md2, d2, other = _slave(fmu_paths["store"], "other")
    assert md.coSimulation.canSerializeFMUstate
    vr = {v.name: v.valueReference for v in md.modelVariables}
    out = [vr[n] for n in ("F_fwd", "F_aft", "impulse_fwd", "w", "e_aft")]
    try:
        s.setupExperiment(startTime=0.0)
        s.setReal([vr["k_wing"]], [8.0e5])
        s.enterInitializationMode()
        s.exitInitializationMode()
        z = [vr["z_fwd"], vr["z_aft"]]
        s.setReal(z, [-0.001, -0.002])
        s.doStep(0.0, 0.004)
        blob = s.serializeFMUstate(s.getFMUstate())
        s.setReal(z, [-0.01, -0.012])
        s.doStep(0.004, 0.004)
        first = s.getReal(out)
        s.setFMUstate(s.deSerializeFMUstate(blob))  # back to t = 0.004, inputs included
        s.setReal(z, [-0.01, -0.012])
        s.doStep(0.004, 0.004)
        assert s.getReal(out) == first and first[0] > 0
        with pytest.raises(Exception):
            other.deSerializeFMUstate(blob)  # the store refuses the ejector's state
        with pytest.raises(Exception):
            s.deSerializeFMUstate(blob[:-8])  # truncated
    finally:
        s.freeInstance(), other.freeInstance()
        shutil.rmtree(d, ignore_errors=True), shutil.rmtree(d2, ignore_errors=True)


@pytest.mark.parametrize("role, model", [("ejector", "EjectorElasticWing"), ("store", "Store6DOF")])
def test_sources_folder_builds_on_its_own_into_the_same_fmu(fmu_paths, tmp_path, role, model):
    """sources/ built with the plain command of the shell's header (-O2) gives every output of the
    shipped binary (built -O3 -fno-plt) to the bit, over 60 steps with moving inputs."""
    fmu = fmu_paths[role]
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(tmp_path / "fmu")
    src = tmp_path / "fmu" / "sources"
    so = tmp_path / "fmu" / "binaries" / "linux64" / f"{model}.so"
    so.unlink()
    # the command in the shell's header, in a folder holding nothing but sources/
    subprocess.run(["gcc", "-shared", "-fPIC", "-O2", "-std=c99", "-fvisibility=hidden", "-I.",
                    "fmi2_cs_shell.c", "-o", str(so), "-lm"], cwd=src, check=True, capture_output=True)
    md = read_model_description(str(fmu))
    inputs = [v.valueReference for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    results = []
    for d in (tmp_path / "fmu", extract(str(fmu))):
        s = FMU2Slave(guid=md.guid, unzipDirectory=str(d), modelIdentifier=model, instanceName="x")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        row = []
        for k in range(60):  # the ejector's piston points coming down, the store's loads growing
            s.setReal(inputs, [(-0.002 if role == "ejector" else 30.0) * k * (1 + 0.1 * i) for i in range(len(inputs))])
            s.doStep(0.001 * k, 0.001)
            row += s.getReal(outputs)
        s.freeInstance()
        results.append(row)
    assert results[0] == results[1] and max(abs(x) for x in results[0]) > 0


def test_hoisted_parameter_expressions_give_the_same_bits():
    rng = np.random.default_rng(3)
    for model in ("Store6DOF", "EjectorElasticWing"):
        flat = flatten(MODELICA_DIR / f"{model}.mo")
        H = hoist(*flat.sym, flat.xdot_expr, flat.y_expr)
        assert H.n > 0
        p0 = np.array([v.start for v in flat.params])
        for _ in range(20):
            t, x = rng.uniform(0, 0.1), rng.normal(size=len(flat.states)) * 0.05
            u, p = rng.normal(size=len(flat.inputs)) * 0.05, p0 * (1 + 0.01 * rng.normal(size=p0.size))
            h = H.pre(p)
            assert np.array_equal(np.array(flat.ode(t, x, u, p)), np.array(H.ode(t, x, u, p, h)))
            assert np.array_equal(np.array(flat.out(t, x, u, p)), np.array(H.out(t, x, u, p, h)))


def test_build_refuses_a_description_that_fails_fmpy_validate(tmp_path, monkeypatch):
    src = tmp_path / "Lag.mo"
    src.write_text('model Lag\n  input Real u(unit="1");\n  output Real x(start = 0, unit="1");\n'
                   "equation\n  der(x) = u - x;\nend Lag;\n")
    monkeypatch.setattr(md_mod, "model_structure", lambda flat: "")  # drop <Outputs>
    with pytest.raises(ModelicaBuildError, match="model Lag: the generated modelDescription.xml fails fmpy "
                                                 "validate: .*ModelStructure/Outputs"):
        build_fmu(src, tmp_path / "out", force=True, quiet=True)
    assert not (tmp_path / "out" / "Lag.fmu").exists()


def test_unknown_unit_is_a_named_build_error(tmp_path):
    src = tmp_path / "Odd.mo"
    src.write_text('model Odd\n  parameter Real k(unit="furlong") = 1;\n  output Real x(start = 0, unit="m");\n'
                   "equation\n  der(x) = -x;\nend Odd;\n")
    with pytest.raises(ModelicaBuildError, match="model Odd: variable 'k': unit 'furlong'"):
        build_fmu(src, tmp_path / "out", force=True, quiet=True)

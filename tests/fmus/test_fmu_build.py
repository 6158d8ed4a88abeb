"""The Modelica -> FMU build and the generic FMI 2.0 co-simulation shell."""

from __future__ import annotations

import ctypes
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from fmus.build import ModelicaBuildError, build_fmu, flatten
from orchestrator.cosim.contracts import FMUContractError, check_contract
from orchestrator.cosim.fmu import FMUCallError, FMUInstance


@pytest.mark.parametrize("role", ["store", "ejector"])
def test_fmus_pass_fmpy_validate(fmu_paths, role):
    assert validate_fmu(str(fmu_paths[role])) == []


@pytest.mark.parametrize("role", ["store", "ejector"])
def test_fmus_honour_their_contract(fmu_paths, role):
    md = check_contract(fmu_paths[role], role)
    assert md.fmiVersion == "2.0" and md.coSimulation.canGetAndSetFMUstate
    assert md.coSimulation.canInterpolateInputs


def test_fmu_zip_has_binary_sources_and_description(fmu_paths):
    with zipfile.ZipFile(fmu_paths["store"]) as zf:
        names = set(zf.namelist())
    assert {"modelDescription.xml", "binaries/linux64/Store6DOF.so", "sources/fmi2_cs_shell.c",
            "sources/model_fns.c", "sources/model_config.h", "sources/Store6DOF.mo"} <= names


def test_simulate_fmu_free_drop(fmu_paths):
    # fmpy's own master steps a CS FMU at output_interval (docs/DESIGN.md, "The FMU build").
    res = simulate_fmu(str(fmu_paths["store"]), stop_time=1.0, output_interval=0.01,
                       start_values={"N_load": 1.0}, output=["Z", "vZ"])
    assert res["Z"][-1] == pytest.approx(-0.5 * 9.80665, rel=1e-12)
    assert res["vZ"][-1] == pytest.approx(-9.80665, rel=1e-12)


def test_up_to_date_build_is_skipped_and_changed_source_rebuilt(tmp_path, fmu_paths):
    src = tmp_path / "Decay.mo"
    src.write_text('model Decay\n  parameter Real k(unit="1/s") = 2;\n  output Real x(start = 1);\n'
                   "equation\n  der(x) = -k*x;\nend Decay;\n")
    out = tmp_path / "out"
    p1 = build_fmu(src, out, quiet=True)
    m1 = p1.stat().st_mtime_ns
    p2 = build_fmu(src, out, quiet=True)
    assert p2.stat().st_mtime_ns == m1  # nothing rebuilt
    src.write_text(src.read_text().replace("= 2;", "= 3;"))
    p3 = build_fmu(src, out, quiet=True)
    assert p3.stat().st_mtime_ns != m1
    res = simulate_fmu(str(p3), stop_time=1.0, output_interval=0.01, output=["x"])
    assert res["x"][-1] == pytest.approx(np.exp(-3.0), rel=1e-9)
    # a build into another folder does not make the first folder's FMU look up to date: each
    # FMU says by its GUID which sources it was built from
    src.write_text(src.read_text().replace("= 3;", "= 4;"))
    other = build_fmu(src, tmp_path / "other", quiet=True)
    assert other.parent.name == "other"
    m3 = p3.stat().st_mtime_ns
    p4 = build_fmu(src, out, quiet=True)
    assert p4.stat().st_mtime_ns != m3
    res = simulate_fmu(str(p4), stop_time=1.0, output_interval=0.01, output=["x"])
    assert res["x"][-1] == pytest.approx(np.exp(-4.0), rel=1e-9)


@pytest.mark.parametrize(
    "body, construct, line",
    [
        ("equation\n  der(x) = -x;\n  when x < 0.5 then\n    reinit(x, 1);\n  end when;\n", "when", 5),
        ("initial equation\n  x = 2;\nequation\n  der(x) = -x;\n", "initial equation", 3),
        ("equation\n  der(x) = -foo(x);\n", "function 'foo'", 4),
        ("equation\n  der(x) = -pre(x);\n", "pre()", 4),
    ],
)
def test_unsupported_construct_names_model_line_and_construct(tmp_path, body, construct, line):
    src = tmp_path / "Bad.mo"
    src.write_text("model Bad\n  Real x(start = 1);\n" + body + "end Bad;\n")
    with pytest.raises(ModelicaBuildError) as err:
        flatten(src)
    msg = str(err.value)
    assert "model Bad" in msg and construct in msg and f"Bad.mo:{line}" in msg


def test_nonlinear_block_is_refused_with_a_clear_error(tmp_path):
    src = tmp_path / "Implicit.mo"
    src.write_text("model Implicit\n  Real x(start = 1);\n  Real y;\nequation\n  der(x) = -y;\n  y*y*y + y = x;\nend Implicit;\n")
    with pytest.raises(ModelicaBuildError, match="nonlinear"):
        flatten(src)


def test_unknown_value_reference_is_fmi2Error_with_logged_message(store_fmu):
    store_fmu.setup({})
    bad = (ctypes.c_uint * 1)(10_000)
    val = (ctypes.c_double * 1)()
    status = store_fmu._fn["fmi2GetReal"](store_fmu._comp, bad, 1, val)
    assert status == 3  # fmi2Error
    assert "unknown value reference 10000" in store_fmu.log[-1]


def test_wrong_state_calls_are_errors_not_crashes(store_fmu):
    with pytest.raises(FMUCallError, match="not allowed in the current state"):
        store_fmu.do_step(0.0, 0.01)  # before initialisation
    store_fmu.setup({})
    with pytest.raises(FMUCallError, match="only be set before"):
        port = store_fmu.port(["m"])
        port.values[0] = 1.0
        port.set()  # a parameter after initialisation
    with pytest.raises(FMUCallError, match="differs from the FMU time"):
        store_fmu.do_step(0.5, 0.01)
    with pytest.raises(FMUContractError, match="unknown variable"):
        FMUInstance.setup(store_fmu, {"no_such_parameter": 1.0})


def test_parameters_and_start_values_before_initialisation(store_fmu):
    store_fmu.setup({"N_load": 2.0, "Z": 0.3, "vX": 1.5})
    assert store_fmu.get(["Z", "vX", "N_load"]) == [0.3, 1.5, 2.0]
    store_fmu.do_step(0.0, 0.5)
    Z, X = store_fmu.get(["Z", "X"])
    assert Z == pytest.approx(0.3 - 0.5 * 2 * 9.80665 * 0.25, rel=1e-12)
    assert X == pytest.approx(0.75, rel=1e-12)


def test_reset_restores_start_values(store_fmu):
    store_fmu.setup({"N_load": 3.0})
    store_fmu.do_step(0.0, 0.2)
    assert store_fmu.get(["Z"])[0] < 0
    store_fmu.reset()
    assert store_fmu.get(["Z", "N_load"]) == [0.0, 1.0]
    store_fmu.setup({})
    store_fmu.do_step(0.0, 0.2)
    assert store_fmu.get(["Z"])[0] == pytest.approx(-0.5 * 9.80665 * 0.04, rel=1e-12)


def test_get_set_fmu_state_replays_exactly(store_fmu):
    store_fmu.setup({"p": 0.3, "q": -0.2, "r": 0.5, "Ixz": 3.0})
    inp = store_fmu.port(["M_aero", "N_aero"])
    inp.values[0], inp.values[1] = 100.0, -50.0
    inp.set()
    store_fmu.do_step(0.0, 0.1)
    saved = store_fmu.get_state()
    store_fmu.do_step(0.1, 0.1)
    first = store_fmu.get(["X", "Z", "q0", "q1", "q2", "q3", "p", "q", "r"])
    store_fmu.set_state(saved)
    store_fmu.do_step(0.1, 0.1)
    again = store_fmu.get(["X", "Z", "q0", "q1", "q2", "q3", "p", "q", "r"])
    store_fmu.free_state(saved)
    assert again == first


def test_several_instances_in_one_process_are_independent(fmu_paths):
    a = FMUInstance(fmu_paths["store"], "store", "a")
    b = FMUInstance(fmu_paths["store"], "store", "b")
    e = FMUInstance(fmu_paths["ejector"], "ejector", "e")
    try:
        a.setup({"N_load": 1.0})
        b.setup({"N_load": 2.0})
        e.setup({"rigid_wing": 1.0})
        a.do_step(0.0, 1.0)
        b.do_step(0.0, 1.0)
        e.do_step(0.0, 0.01)
        assert a.get(["Z"])[0] == pytest.approx(-4.903325, rel=1e-12)
        assert b.get(["Z"])[0] == pytest.approx(-9.80665, rel=1e-12)
        assert e.get(["impulse_fwd"])[0] > 0
    finally:
        a.close(), b.close(), e.close()


def test_max_substep_is_a_parameter_and_controls_accuracy(store_fmu):
    # Torque-free rotation of an asymmetric body: RK4 error falls as h^4.
    def run(hmax):
        store_fmu.reset()
        store_fmu.setup({"Ixx": 30.0, "Iyy": 400.0, "Izz": 450.0, "p": 2.0, "q": 0.5, "r": 0.3,
                         "fmu_max_substep": hmax})
        store_fmu.do_step(0.0, 2.0)
        return np.array(store_fmu.get(["p", "q", "r"]))

    ref = run(1e-4)
    e1 = np.abs(run(0.04) - ref).max()
    e2 = np.abs(run(0.02) - ref).max()
    assert e1 > 0 and 8 < e1 / e2 < 32  # fourth order


def test_input_derivatives_extrapolate_inputs_linearly(ejector_fmu):
    # A rigid-wing piston with a force-vs-stroke curve sees z(t) = -v t:
    # given only z(0) = 0 and dz/dt = -v, its extension must grow over the step.
    ejector_fmu.setup({"rigid_wing": 1.0, "fmu_max_substep": 1e-5})
    zin = ejector_fmu.port(["z_fwd", "z_aft"])
    zin.values[0] = zin.values[1] = 0.0
    zin.derivs[0] = zin.derivs[1] = -2.0
    zin.set()
    zin.set_derivatives()
    ejector_fmu.do_step(0.0, 0.01)
    e_fwd, i_fwd = ejector_fmu.get(["e_fwd", "impulse_fwd"])
    assert e_fwd == pytest.approx(0.02, rel=1e-12)
    assert i_fwd == pytest.approx(10676.0 * 0.01, rel=1e-9)  # constant curve, stroke not reached


# -- casadi's fmax/fmin inlined (fmus/build.py CASADI_MIN_MAX) ------------------------------------

_MIN_MAX_CHECK = r"""
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
static double tmax(double x, double y) { %(max)s }
static double tmin(double x, double y) { %(min)s }
static uint64_t bits(double d) { uint64_t u; memcpy(&u, &d, 8); return u; }
static double from(uint64_t u) { double d; memcpy(&d, &u, 8); return d; }
int main(void) {
  /* libm through pointers: a direct fmax is a builtin gcc may fold, or call with swapped operands */
  double (*volatile lmax)(double, double) = fmax;
  double (*volatile lmin)(double, double) = fmin;
  double v[] = {0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, -1e-300, 5e-324, -5e-324, 1.7976931348623157e308,
                INFINITY, -INFINITY, NAN, -NAN, from(0x7ff8000000000123ull), from(0xfff8000000000456ull)};
  int n = sizeof v / sizeof *v, bad = 0;
  for (int i = 0; i < n; i++)
    for (int j = 0; j < n; j++) {  /* every bit, NaN payloads and signs included */
      bad += bits(lmax(v[i], v[j])) != bits(tmax(v[i], v[j]));
      bad += bits(lmin(v[i], v[j])) != bits(tmin(v[i], v[j]));
    }
  printf("%%d\n", bad);
  return 0;
}
"""


def test_the_inlined_min_max_give_libm_fmax_fmin_to_the_bit(tmp_path):
    """Every pair of special doubles (signed zeros in both orders, subnormals, infinities, quiet
    NaNs of both signs and other payloads): the replacement gives libm's result bit for bit,
    compiled with the FMUs' own flags."""
    import subprocess

    from fmus.build import CASADI_MIN_MAX

    (mx, mn) = (CASADI_MIN_MAX["  return fmax(x, y);\n"], CASADI_MIN_MAX["  return fmin(x, y);\n"])
    c = tmp_path / "check.c"
    c.write_text(_MIN_MAX_CHECK % {"max": mx.strip(), "min": mn.strip()})
    exe = tmp_path / "check"
    subprocess.run(["gcc", "-O3", "-fno-plt", "-std=c99", str(c), "-o", str(exe), "-lm"], check=True)
    assert subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.strip() == "0"


def test_the_shipped_fmus_call_no_libm_fmax_or_fmin(fmu_paths):
    for role in ("store", "ejector"):
        with zipfile.ZipFile(fmu_paths[role]) as zf:
            src = zf.read("sources/model_fns.c").decode()
        assert "return fmax(x, y);" not in src and "return fmin(x, y);" not in src
        assert src.count("to the bit, inlined") == 2


def test_inline_min_max_refuses_an_unknown_casadi_form_and_leaves_a_file_without_them(tmp_path):
    from fmus.build import inline_min_max

    plain = tmp_path / "plain.c"
    plain.write_text("double f(double x) { return x; }\n")
    inline_min_max(plain, tmp_path / "M.mo", "M")
    assert plain.read_text() == "double f(double x) { return x; }\n"
    odd = tmp_path / "odd.c"
    odd.write_text("casadi_real casadi_fmax(casadi_real x, casadi_real y) {\n  return __builtin_fmax(x, y);\n}\n")
    with pytest.raises(ModelicaBuildError, match="casadi_fmax is not in the form"):
        inline_min_max(odd, tmp_path / "M.mo", "M")
    other = tmp_path / "other.c"  # called, but defined in another form (a casadi upgrade): not left slow
    other.write_text("static double casadi_fmin(double a, double b) { return fmin(a, b); }\n"
                     "double g(double x) { return casadi_fmin(x, 1.0); }\n")
    with pytest.raises(ModelicaBuildError, match="casadi_fmin is not in the form"):
        inline_min_max(other, tmp_path / "M.mo", "M")

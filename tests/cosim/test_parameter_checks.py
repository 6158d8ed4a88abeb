"""The FMU parameter set of a release is checked as a whole (cosim/parameters.py), whatever sets
its values: a parameter set (run --ssv) or a tuned parameter file (run-tuned) gets the checks
case.toml's values get, and the refusal names the file, the parameter and what is allowed
(exit 2, nothing simulated, nothing written)."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.cli.main import main
from orchestrator.cosim.ssp import parameter_set_xml

ROOT = Path(__file__).resolve().parents[2]
SPICE = ROOT / "cases" / "f16_spice"


def _refused(capsys, argv, *expect):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 2, err  # the log line, the error
    for e in expect:
        assert e in err, err
    return err


BAD = [  # (component, variable, value, what the message says)
    ("store", "m", -1050.0, "allowed > 0 and <= 20000 (the store mass, kg, as case.toml's 'store.mass_kg')"),
    ("store", "m", float("nan"), "nan: must be a finite number; allowed > 0 and <= 20000"),
    ("store", "m", float("inf"), "inf: must be a finite number"),
    ("store", "Ixx", 0.0, "'store.Ixx': 0: allowed > 0"),
    ("store", "Ixy", 5000.0, "the inertia tensor must be positive definite"),
    ("store", "fmu_max_substep", 0.0, "'store.fmu_max_substep': 0: allowed"),
    ("ejector", "k_wing", -1e6, "'ejector.k_wing': -1e+06: allowed > 0 (the wing's modal stiffness, N/m)"),
    ("ejector", "c_wing", -5.0, "'ejector.c_wing': -5: allowed >= 0"),
    ("ejector", "F_aft_curve[3]", -10.0, "'ejector.F_aft_curve[3]': -10: allowed >= 0"),
    ("ejector", "fmu_max_substep", 0.001, "allowed up to 2 x tau_travel"),
]


@pytest.mark.parametrize("component, name, value, expect", BAD, ids=[f"{c}.{n}={v}" for c, n, v, _ in BAD])
def test_a_parameter_set_gets_the_checks_of_the_case(tmp_path, capsys, fmu_paths, component, name, value, expect):
    ssv = tmp_path / "bad.ssv"
    xml = parameter_set_xml("bad", {name: value})  # xs:double spells the non-finite NaN and INF
    ssv.write_text(xml.replace('value="nan"', 'value="NaN"').replace('value="inf"', 'value="INF"'))
    out = tmp_path / "out"
    _refused(capsys, ["run", str(SPICE), "--ssv", f"{component}={ssv}", "--t-end", "0.3", "--out", str(out),
                      "--no-report"], f"{ssv}: parameter", expect)
    assert not out.exists()


@pytest.mark.parametrize("table, name, value, expect", [
    ("store_overrides", "m", -1050.0, "'store.m': -1050: allowed > 0 and <= 20000"),
    ("store_overrides", "Ixy", 5000.0, "the inertia tensor must be positive definite"),
    ("ejector_overrides", "k_wing", -1e6, "'ejector.k_wing': -1e+06: allowed > 0"),
])
def test_a_tuned_parameter_file_gets_the_checks_of_the_case(tmp_path, capsys, fmu_paths, table, name, value, expect):
    params = tmp_path / "tuned_params.toml"
    params.write_text(f"[{table}]\n{name} = {value!r}\n")
    out = tmp_path / "out"
    _refused(capsys, ["run-tuned", str(SPICE), "--params", str(params), "--t-end", "0.3", "--out", str(out),
                      "--no-report"], f"{params}: parameter", expect)
    assert not out.exists()


def test_valid_values_from_a_parameter_set_still_run(tmp_path, capsys, fmu_paths):
    ssv = tmp_path / "ok.ssv"
    ssv.write_text(parameter_set_xml("ok", {"Iyy": 1071.0, "Ixy": 1.0}))
    assert main(["run", str(SPICE), "--ssv", f"store={ssv}", "--t-end", "0.3", "--out", str(tmp_path / "o"),
                 "--no-report"]) in (0, 4)


def test_a_store_mass_changed_in_one_fmu_only_is_refused(tmp_path, capsys, fmu_paths):
    """The store FMU's m and the ejector's m_store (the weight its rack carries) are one mass: a
    set that changes one alone released a store of one mass from a rack preloaded by another."""
    ssv = tmp_path / "heavy.ssv"
    ssv.write_text(parameter_set_xml("heavy", {"m": 1200.0}))
    out = tmp_path / "out"
    _refused(capsys, ["run", str(SPICE), "--ssv", f"store={ssv}", "--t-end", "0.3", "--out", str(out),
                      "--no-report"], f"{ssv}: parameters 'store.m' = 1200 kg and 'ejector.m_store'",
             "the same mass in both")
    both = tmp_path / "rack.ssv"
    both.write_text(parameter_set_xml("rack", {"m_store": 1200.0}))
    assert main(["run", str(SPICE), "--ssv", f"store={ssv}", "--ssv", f"ejector={both}", "--t-end", "0.3",
                 "--out", str(out), "--no-report", "-qq"]) in (0, 1, 4)
    assert out.is_dir()  # both changed: the release runs


def test_a_new_combination_of_values_each_seen_before_is_checked_again():
    """The checks remember what passed, per FMU instance: a non-positive-definite inertia tensor
    made of an Ixx of one passed set and an Ixy of another must still be refused."""
    from types import SimpleNamespace

    from orchestrator.cosim.parameters import ParameterError, check_parameters

    class Fmu:  # an FMUInstance's modelDescription and start values, nothing declared
        md = SimpleNamespace(modelVariables=[])
        start: dict = {}

    fmu = Fmu()
    base = {"m": 1050.0, "Iyy": 1020.0, "Izz": 1020.0, "Ixz": 0.0, "Iyz": 0.0}
    check_parameters("store", {**base, "Ixx": 36.0, "Ixy": 100.0}, fmu, default="a")   # 36 x 1020 > 100^2
    check_parameters("store", {**base, "Ixx": 1.0, "Ixy": 0.0}, fmu, default="b")
    with pytest.raises(ParameterError, match="positive definite"):
        check_parameters("store", {**base, "Ixx": 1.0, "Ixy": 100.0}, fmu, default="c")  # 1 x 1020 < 100^2

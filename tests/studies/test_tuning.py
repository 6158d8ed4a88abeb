"""Flight-test tuning: trajectories simulated with known parameters plus seeded noise are fitted back.

Short releases (0.4 s) keep it fast; the expected values come from the
simulations made here, never from a hard-coded d_min.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from orchestrator.reports.tuning import write_tuning_report
from orchestrator.studies import cts, trajectory_files, tuning
from orchestrator.case.loader import load_case
from orchestrator.cosim.simulator import ReleaseSimulator

CASE = Path(__file__).resolve().parents[2] / "cases" / "f16_spice"
T_END = 0.4
SIGMA = {"X_m": 0.005, "Y_m": 0.005, "Z_m": 0.005, "roll_deg": 0.2, "pitch_deg": 0.2, "yaw_deg": 0.2}
TRUTH = {"aero:Cn": 0.05, "aero:Cm": -0.04, "ejection_efficiency": 0.85}


@pytest.fixture(scope="module")
def spice(fmu_paths):
    case = load_case(CASE)
    sim = ReleaseSimulator(case)
    yield case, sim
    sim.close()


def _measured(case, sim, cond, path, seed, ejector_overrides=None):
    res = sim.run(cond, ejector_overrides=ejector_overrides, simulation=cts.simulated_duration(T_END))
    return tuning.write_measured_trajectory(path, res.history, step_s=0.01, sigma=SIGMA, seed=seed)


def _spec(path, measured, params, condition=None, channels=True):
    lines = ["[measured]", f'file = "{measured.name}"', ""]
    if condition:
        lines += ["[condition]"] + [f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"'
                                     for k, v in condition.items()] + [""]
    if channels:
        lines += ["[channels]"] + [f"{c} = {{ sigma = {s} }}" for c, s in SIGMA.items()] + [""]
    for name, lo, hi, extra in params:
        lines += ["[[parameter]]", f'name = "{name}"', f"bounds = [{lo}, {hi}]"] + list(extra) + [""]
    path.write_text("\n".join(lines))
    return path


@pytest.fixture(scope="module")
def fitted(spice, tmp_path_factory):
    """Cn delta, Cm delta and ejection efficiency fitted to a noisy trajectory of known truth."""
    case, sim = spice
    d = tmp_path_factory.mktemp("tune")
    truth = case.condition(aero_deltas={"Cn": TRUTH["aero:Cn"], "Cm": TRUTH["aero:Cm"]},
                           ejection_efficiency=TRUTH["ejection_efficiency"])
    meas = _measured(case, sim, truth, d / "measured.csv", seed=4)
    spec = _spec(d / "tuning.toml", meas, [("aero:Cn", -0.3, 0.3, []), ("aero:Cm", -0.3, 0.3, []),
                                           ("ejection_efficiency", 0.7, 1.0, ["start = 0.95"])])
    res = tuning.tune(case, tuning.load_tuning_spec(spec), sim=sim)
    return case, sim, res, d


def test_fit_recovers_the_true_parameters_within_three_sigma(fitted):
    case, sim, res, _ = fitted
    assert res.measured.sigma_known  # the file has sigma_ columns: covariance = inv(J^T J)
    assert [p.name for p in res.parameters] == list(TRUTH)
    for name, true in TRUTH.items():
        fit, s = res.values[name], res.uncertainties[name]
        assert abs(fit - true) < 3 * s, (name, fit, true, s)
    # the uncertainties are informative (not a vacuous pass): small against the bounds
    assert res.uncertainties["aero:Cn"] < 0.02 and res.uncertainties["aero:Cm"] < 0.02
    assert res.uncertainties["ejection_efficiency"] < 0.01
    assert res.x0.tolist() == [0.0, 0.0, 0.95]
    assert res.cost < 0.1 * res.cost0
    # white noise of the stated sigma: reduced chi-square near 1
    assert 0.6 < res.chi2_reduced < 1.5
    assert res.residuals.shape == (6 * 41,)


def test_tuned_parameter_file_reproduces_the_fit(fitted):
    """tuned_params.toml -> load_params -> apply_params -> run gives the fitted trajectory."""
    case, sim, res, d = fitted
    out = d / "report"
    tuning.write_tuning_results(out, res)
    write_tuning_report(out, res)
    for f in ("report.html", "fit.png", "residuals.png", "fit.csv", "tuning_summary.json", "tuned_params.toml"):
        assert (out / f).stat().st_size > 0, f
    raw = tomllib.loads((out / "tuned_params.toml").read_text())
    assert raw["aero_deltas"]["Cn"] == pytest.approx(res.values["aero:Cn"])
    assert raw["condition"]["ejection_efficiency"] == pytest.approx(res.values["ejection_efficiency"])
    params = tuning.load_params(out / "tuned_params.toml")
    cond, so, eo = tuning.apply_params(case, case.condition(), params)
    assert cond.aero_deltas == {"Cn": res.values["aero:Cn"], "Cm": res.values["aero:Cm"]}
    h = sim.run(cond, store_overrides=so, ejector_overrides=eo, simulation=cts.simulated_duration(T_END)).history
    g = trajectory_files.history_on_grid(h, res.measured.t)
    np.testing.assert_allclose(g["yaw_deg"], res.grid["yaw_deg"], atol=1e-9)
    np.testing.assert_allclose(g["Z"], res.grid["Z"], atol=1e-9)
    # tuned deltas add to a tolerance given on top of them; a conflicting efficiency is refused
    cond2, _, _ = tuning.apply_params(case, case.condition(aero_deltas={"Cn": 0.25}), params)
    assert cond2.aero_deltas["Cn"] == pytest.approx(0.25 + res.values["aero:Cn"])
    with pytest.raises(tuning.TuningError, match=r"tuned_params\.toml: field 'condition\.ejection_efficiency'.*one place"):
        tuning.apply_params(case, case.condition(ejection_efficiency=0.75), params)
    s = json.loads((out / "tuning_summary.json").read_text())
    assert s["covariance_formula"] == "inv(J^T J)"


def test_fmu_parameter_tuned_through_the_command_line(spice, tmp_path, monkeypatch, capsys):
    """An ejector FMU parameter (ejector:force_scale, via ejector_overrides) fitted with
    `python -m orchestrator tune`, then used by `run-tuned --params`; on a terminal the tuning
    shows a bar of its simulations."""
    from orchestrator.cli.main import main
    from orchestrator.studies import progress

    monkeypatch.setattr(progress, "_stderr_is_terminal", lambda: True)  # capsys' stderr is no terminal

    case, sim = spice
    cond = case.condition(configuration="clean", mach=0.9, altitude_ft=25000.0)
    meas = _measured(case, sim, cond, tmp_path / "measured.csv", seed=3, ejector_overrides={"force_scale": 1.06})
    spec = _spec(tmp_path / "tuning.toml", meas, [("ejector:force_scale", 0.8, 1.2, [])],
                 condition={"configuration": "clean", "mach": 0.9, "altitude_ft": 25000.0})
    out = tmp_path / "tune"
    assert main(["tune", str(CASE), "--spec", str(spec), "--out", str(out)]) == 0
    s = json.loads((out / "tuning_summary.json").read_text())
    assert s["condition"]["configuration"] == "clean" and s["condition"]["mach"] == 0.9
    p = s["parameters"][0]
    assert p["name"] == "ejector:force_scale" and p["start"] == 1.0 and p["sigma"] < 0.02
    assert abs(p["value"] - 1.06) < 3 * p["sigma"]
    captured = capsys.readouterr()
    err = captured.err
    assert f"tuning: {s['n_simulations']}simulation" in err  # the bar counted every simulation
    line = next(ln for ln in captured.out.splitlines() if "ejector:force_scale" in ln)
    assert p["unit"] == "1" and line.endswith(f"+- {p['sigma']:.3g} (1 sigma)")  # a ratio: no unit printed
    assert s["provenance"]["command"].startswith("storesep tune") and s["provenance"]["case_fingerprint"]
    assert s["runs"]["after"]["provenance"]["fmus"]["ejector"]["sha256"] == s["provenance"]["fmus"]["ejector"]["sha256"]
    run = tmp_path / "run"
    assert main(["run-tuned", str(CASE), "--params", str(out / "tuned_params.toml"), "--out", str(run),
                 "--no-report", "--t-end", "0.3", "--configuration", "clean", "--mach", "0.9",
                 "--altitude-ft", "25000"]) == 0
    rs = json.loads((run / "summary.json").read_text())
    assert rs["inputs"]["ejector_overrides"] == {"force_scale": pytest.approx(p["value"])}


# -- bad input: the file, the field and what is allowed ----------------------------------


@pytest.fixture()
def meas_file(spice, tmp_path):
    case, sim = spice
    return _measured(case, sim, case.condition(), tmp_path / "measured.csv", seed=1)


@pytest.mark.parametrize("name, lo, hi, message", [
    ("aero:Cq", -0.1, 0.1, r"'aero:Cq'\): unknown coefficient 'Cq'; allowed aero:CX\|CY\|CZ\|Cl\|Cm\|Cn"),
    ("ejection_eficiency", 0.7, 1.0, r"unknown parameter; allowed.*did you mean 'ejection_efficiency'"),
    ("ejection_efficiency", 0.2, 1.0, r"bounds \[0\.2, 1\] go outside the parameter's range \(> 0\.3 and <= 1\)"),
    ("inertia_scale_yy", 0.9, 1.5, r"bounds \[0\.9, 1\.5\] go outside the parameter's range \(> 0\.5 and < 1\.5\)"),
    ("aero:Cn", -6.0, 0.5, r"bounds \[-6, 0\.5\] go outside the parameter's range \(within \+-5\)"),
    ("aero:Cn", 0.5, -0.5, r"bounds \[0\.5, -0\.5\] must be finite with lower < upper"),
    ("aero:Cn", 0.1, 0.5, r"start 0 is outside the bounds \[0\.1, 0\.5\]"),
    ("store:Iyyy", 900.0, 1100.0, r"Store6DOF\.fmu has no Real parameter 'Iyyy'; closest: \['Iyy'"),
    ("ejector:z_fwd", -1.0, 1.0, r"EjectorElasticWing\.fmu has no Real parameter 'z_fwd'"),
    ("store:m", -100.0, 2000.0, r"bounds \[-100, 2000\] go outside the parameter's range \(> 0 and <= 20000: the store mass"),
    ("ejector:k_wing", -1e6, 1e7, r"bounds \[-1e\+06, 1e\+07\] go outside the parameter's range \(> 0: the wing's"),
])
def test_bad_parameters_are_named(spice, meas_file, tmp_path, name, lo, hi, message):
    case, sim = spice
    spec = _spec(tmp_path / "bad.toml", meas_file, [(name, lo, hi, [])])
    with pytest.raises(tuning.TuningError, match=r"bad\.toml: field 'parameter\[0\]'.*" + message):
        tuning.tune(case, tuning.load_tuning_spec(spec), sim=sim)


def test_bad_spec_and_measured_files(spice, meas_file, tmp_path):
    case, sim = spice
    f = tmp_path / "s.toml"
    f.write_text('[measured]\nfile = "m.csv"\n[[parameter]]\nname = "aero:Cn"\nbounds = [0, 1]\nstep = -1\n')
    with pytest.raises(tuning.TuningError, match=r"s\.toml: field 'parameter\.0\.step': Input should be greater than 0"):
        tuning.load_tuning_spec(f)
    f.write_text('[measured]\nfile = "m.csv"\n[channels]\nZ = { sigma = 0.01 }\n[[parameter]]\nname = "aero:Cn"\n'
                 'bounds = [-1, 1]\n')
    (tmp_path / "m.csv").write_text(meas_file.read_text())
    with pytest.raises(tuning.TuningError, match=r"s\.toml: field 'channels': unknown channel\(s\) \['Z'\]"):
        tuning.tune(case, tuning.load_tuning_spec(f), sim=sim)
    (tmp_path / "m.csv").write_text("time_s,X_m,Y_m,Z_m,roll_deg,pitch_deg\n0,0,0,0,0,0\n0.01,0,0,0,0,0\n")
    with pytest.raises(trajectory_files.TrajectoryError, match=r"m\.csv: missing column\(s\) \['yaw_deg'\]"):
        tuning.tune(case, tuning.load_tuning_spec(f), sim=sim)


def test_bad_parameter_file(spice, tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[aero_deltas]\nCq = 0.1\n")
    with pytest.raises(tuning.TuningError, match=r"p\.toml: field 'aero_deltas': unknown coefficient\(s\) \['Cq'\]"):
        tuning.load_params(f)
    f.write_text("[condition]\nmach = 0.9\n")
    with pytest.raises(tuning.TuningError, match=r"p\.toml: field 'condition': \['mach'\] cannot be set"):
        tuning.load_params(f)
    f.write_text("[ejector_override]\nforce_scale = 1.1\n")
    with pytest.raises(tuning.TuningError, match=r"p\.toml: unknown table\(s\) \['ejector_override'\]"):
        tuning.load_params(f)


def test_a_tuned_store_mass_is_the_racks_too(spice, tmp_path):
    """The store FMU's m and the ejector's m_store are one mass (cosim/parameters.py refuses two):
    a tuning of store:m gives both FMUs the trial mass, and a tuned file with m alone runs with
    its rack carrying that mass (an SSV that changes one of them alone is refused)."""
    case, sim = spice
    spec = tuning.ParameterSpec(name="store:m", bounds=[1000.0, 1100.0])
    params = tuning.resolve_parameters([spec], case, sim, case.condition())
    cond, so, eo = tuning.split_values(case, case.condition(), params, [1080.0])
    assert so == {"m": 1080.0} and eo == {"m_store": 1080.0}
    f = tmp_path / "p.toml"
    f.write_text("[store_overrides]\nm = 1080.0\n")
    cond, so, eo = tuning.apply_params(case, case.condition(), tuning.load_params(f))
    assert so == {"m": 1080.0} and eo == {"m_store": 1080.0}
    res = sim.run(cond, record=False, store_overrides=so, ejector_overrides=eo, simulation={"t_end_s": 0.3})
    assert res.summary.status == "ok"

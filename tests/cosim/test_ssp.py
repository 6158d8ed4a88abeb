"""SSP 1.0 in and out: the exported archive runs in libcosim with its parameter sets, agrees with the
project's master to the derived tolerance, and comes back through run --ssv / run --system."""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver

from orchestrator.case.loader import load_case
from orchestrator.cli.main import main
from orchestrator.cosim.simulator import ReleaseSimulator
from orchestrator.cosim.ssp import check_archive, parameter_set_xml, read_parameter_set

ROOT = Path(__file__).resolve().parents[2]
CASE = ROOT / "cases" / "f16_spice"
T_END = 0.2


@pytest.fixture(scope="module")
def exported(tmp_path_factory, fmu_paths):
    out = tmp_path_factory.mktemp("ssp") / "spice.ssp"
    assert main(["export-ssp", str(CASE), "--t-end", str(T_END), "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def project(fmu_paths):
    case = load_case(CASE)
    sim = ReleaseSimulator(case)
    yield case, sim
    sim.close()


def _rewrite(src: Path, dst: Path, member: str, edit) -> Path:
    """A copy of an archive with one member's text edited."""
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for name in zi.namelist():
            data = zi.read(name)
            zo.writestr(name, edit(data.decode()).encode() if name == member else data)
    return dst


def _libcosim(path: Path, h: float, t_end: float = T_END) -> dict:
    """Store Z, theta (and its mass) against time from libcosim's fixed-step master."""
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(path), step_size=int(round(h * 1e9)))
    obs = CosimObserver.create_time_series()
    ex.add_observer(obs)
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    ref = {v.name.decode(): v.reference for v in ex.slave_variables(idx["store"])}
    for k in ("Z", "theta", "m"):
        obs.start_time_series(idx["store"], ref[k], CosimVariableType.REAL)
    ex.simulate_until(int(round(t_end * 1e9)))
    n = int(round(t_end / h)) + 1
    out = {}
    for k in ("Z", "theta", "m"):
        t_ns, _, v = obs.time_series_real_samples(idx["store"], ref[k], from_step=0, sample_count=n)
        out["t"], out[k] = np.asarray(t_ns) * 1e-9, np.asarray(v)
    return out


def test_archive_is_valid_ssp_and_holds_exactly_the_release_parameters(exported, project, tmp_path):
    case, sim = project
    check_archive(exported)  # SSP 1.0 schema (FMPy's copy) for the .ssd and every bound .ssv
    setup = sim.prepare(case.condition())
    with zipfile.ZipFile(exported) as zf:
        names = set(zf.namelist())
        zf.extractall(tmp_path)
        ssd = zf.read("SystemStructure.ssd").decode()
    assert {"SystemStructure.ssd", "resources/Store6DOF.fmu", "resources/EjectorElasticWing.fmu",
            "resources/store.ssv", "resources/ejector.ssv"} <= names
    for comp, expected in (("store", setup.store_parameters), ("ejector", setup.ejector_parameters)):
        _, values = read_parameter_set(tmp_path / "resources" / f"{comp}.ssv", comp)
        assert values == {comp: expected}  # every value, to the last bit
    assert {"m", "Ixx", "alpha_A", "xp_fwd", "dX_piston"} <= set(setup.store_parameters)
    assert {"k_wing", "m_store", "s_fwd[1]", "F_aft_curve[16]", "curve_vs_time"} <= set(setup.ejector_parameters)
    for a, b in (("store.z_fwd", "ejector.z_fwd"), ("ejector.F_aft", "store.F_aft")):
        (ea, ca), (eb, cb) = a.split("."), b.split(".")
        assert (f'startElement="{ea}" startConnector="{ca}" endElement="{eb}" endConnector="{cb}"') in ssd


def test_libcosim_applies_the_parameter_set_and_a_changed_mass_changes_the_trajectory(exported, project, tmp_path):
    case, _ = project
    m = case.spec.store.mass_kg
    base = _libcosim(exported, 1e-3)
    assert base["m"][-1] == m  # the FMU's own default is the Eglin store's 907.185 kg
    heavy = _rewrite(exported, tmp_path / "heavy.ssp", "resources/store.ssv",
                     lambda s: s.replace(f'name="m"><ssv:Real value="{m!r}"', f'name="m"><ssv:Real value="{1.2 * m!r}"'))
    h = _libcosim(heavy, 1e-3)
    assert h["m"][-1] == pytest.approx(1.2 * m)
    # same pistons, 20 % more mass: a smaller ejection velocity, so the store has fallen less at T_END
    assert h["Z"][-1] - base["Z"][-1] > 0.02


def _differences(project, exported, scale):
    case, sim = project
    res = sim.run(case.condition(), aero_on=False, steps_scale=scale, simulation={"t_end_s": T_END})
    hist = res.history
    h = case.spec.simulation.step_stroke_s * scale
    lc = _libcosim(exported, h)
    t = hist["t"].to_numpy()
    dZ = np.abs(np.interp(t, lc["t"], lc["Z"]) - hist["Z"].to_numpy())
    dth = np.abs(np.interp(t, lc["t"], lc["theta"]) - np.radians(hist["pitch_deg"].to_numpy()))
    return t, dZ, dth, h


def test_libcosim_agrees_with_the_project_master_without_aero_to_the_derived_tolerance(exported, project):
    """The two masters move the piston force differently.  The project's store receives the mean force
    over each step (the ejector's impulse difference) and its ejector extrapolates z with its rate;
    libcosim's fixed-step master (Jacobi) passes values at the communication points, held.  Each
    transfer delays the loop: the force held instead of its step mean, h/2; the ejector's input held
    instead of extrapolated, h/2; the force read at t_k was computed with the input of the step before
    (F depends on z directly), h.  A loop delay of 2h moves the stroke end, where the total piston force
    F_end is cut, 2h later: the store gets about 2 h F_end more impulse and 2 h M_end more angular
    impulse (M_end = F_fwd,end x_fwd + F_aft,end x_aft), so after the stroke |dvZ| = 2 h F_end / m,
    |dZ(t)| <= |dvZ| t and |dtheta(t)| <= 2 h |M_end| / Iyy t.  The tolerance is 1.5 times that
    (second-order terms, the wing's motion: the velocity difference after the stroke is 1.2 times the
    estimate at h = 1 ms), and the difference in Z must be first order: halving h halves it."""
    case, _ = project
    st, cv = case.spec.store, case.ejector_curve
    F_end = cv.F_fwd[-1] + cv.F_aft[-1]
    M_end = abs(cv.F_fwd[-1] * st.piston_fwd_x_m + cv.F_aft[-1] * st.piston_aft_x_m)
    maxima = []
    for scale in (1.0, 0.5):
        t, dZ, dth, h = _differences(project, exported, scale)
        tol_Z = 1.5 * 2 * h * F_end / st.mass_kg * t
        tol_th = 1.5 * 2 * h * M_end / st.Iyy_kgm2 * t
        assert np.all(dZ <= tol_Z + 1e-9), f"h = {h}: dZ {dZ.max():.4g} m over {tol_Z[dZ.argmax()]:.4g}"
        assert np.all(dth <= tol_th + 1e-9), f"h = {h}: dtheta {dth.max():.4g} rad"
        maxima.append(dZ.max())
        assert dZ.max() > 0.2 * tol_Z[-1]  # the estimate is of the right size, not merely a loose bound
    assert 1.6 < maxima[0] / maxima[1] < 2.4  # first order in h: the transfer, not a modelling difference


def test_run_with_a_parameter_set_applies_and_records_it(exported, tmp_path, fmu_paths):
    with zipfile.ZipFile(exported) as zf:
        store_ssv = zf.read("resources/store.ssv").decode()
    m = float(re.search(r'name="m"><ssv:Real value="([^"]+)"', store_ssv).group(1))
    heavy = tmp_path / "heavy_store.ssv"
    heavy.write_text(store_ssv.replace(f'value="{m!r}"', f'value="{1.3 * m!r}"', 1))
    both = tmp_path / "system_set.ssv"
    both.write_text(parameter_set_xml("mass", {"store.m": 1.3 * m, "ejector.m_store": 1.3 * m}))
    rack = tmp_path / "heavy_rack.ssv"  # the store's mass is also the weight its rack carries
    rack.write_text(parameter_set_xml("rack", {"m_store": 1.3 * m}))
    runs = {}
    for label, extra in (("nominal", []), ("heavy", ["--ssv", f"store={heavy}", "--ssv", f"ejector={rack}"]),
                         ("both", ["--ssv", str(both)])):
        out = tmp_path / label
        assert main(["run", str(CASE), "--out", str(out), "--no-report", *extra]) in (0, 1)
        runs[label] = json.loads((out / "summary.json").read_text())
    applied = runs["heavy"]["inputs"]["parameter_sets"]
    assert len(applied) == 2 and applied[0]["values"]["store.m"] == 1.3 * m
    assert len(applied[0]["values"]) == len(re.findall("<ssv:Parameter ", store_ssv))
    assert runs["both"]["inputs"]["parameter_sets"][0]["values"] == {"store.m": 1.3 * m, "ejector.m_store": 1.3 * m}
    assert runs["nominal"]["inputs"]["parameter_sets"] == [] and runs["nominal"]["inputs"]["system"] is None
    assert runs["heavy"]["d_min_in"] == runs["both"]["d_min_in"] != runs["nominal"]["d_min_in"]
    # the store's mass alone, its rack left at the case's: refused (cosim/parameters.py)
    assert main(["run", str(CASE), "--out", str(tmp_path / "alone"), "--no-report", "--ssv", f"store={heavy}"]) == 2


@pytest.mark.parametrize("content, needle", [
    ({"wing.k": 1.0}, "'wing.k'"),  # unknown component
    ({"store.mass": 1.0}, "'store.mass'"),  # unknown parameter
])
def test_unknown_component_or_parameter_is_a_named_error(tmp_path, capsys, fmu_paths, content, needle):
    f = tmp_path / "bad.ssv"
    f.write_text(parameter_set_xml("bad", content))
    assert main(["run", str(CASE), "--out", str(tmp_path / "r"), "--no-report", "--ssv", str(f)]) == 2
    err = capsys.readouterr().err
    assert str(f) in err and needle in err
    assert main(["run", str(CASE), "--out", str(tmp_path / "r"), "--ssv", f"pylon={f}"]) == 2
    assert "unknown component 'pylon'" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_run_with_a_system_uses_its_fmus(exported, tmp_path, fmu_paths):
    a, b = tmp_path / "plain", tmp_path / "system"
    assert main(["run", str(CASE), "--out", str(a), "--no-report", "--t-end", str(T_END)]) in (0, 1)
    assert main(["run", str(CASE), "--out", str(b), "--no-report", "--t-end", str(T_END), "--system", str(exported)]) in (0, 1)
    sa, sb = (json.loads((p / "summary.json").read_text()) for p in (a, b))
    assert sb["inputs"]["system"] == str(exported) and sb["d_min_in"] == sa["d_min_in"]


def test_a_system_without_what_the_master_needs_is_a_named_error(exported, tmp_path, capsys, fmu_paths):
    conn = ('<ssd:Connection startElement="ejector" startConnector="F_aft" endElement="store" '
            'endConnector="F_aft"/>')
    cases = [
        (_rewrite(exported, tmp_path / "a.ssp", "SystemStructure.ssd", lambda s: s.replace(conn, "")),
         "lacks the connection(s) the master needs: ejector.F_aft -> store.F_aft"),
        (_rewrite(exported, tmp_path / "b.ssp", "SystemStructure.ssd",
                  lambda s: s.replace('name="ejector"', 'name="pistons"').replace('Element="ejector"', 'Element="pistons"')),
         "no component 'ejector'"),
        (_rewrite(exported, tmp_path / "c.ssp", "SystemStructure.ssd",
                  lambda s: s.replace('source="resources/EjectorElasticWing.fmu"', 'source="resources/Store6DOF.fmu"')),
         "breaks the ejector contract"),
    ]
    for path, needle in cases:
        assert main(["run", str(CASE), "--out", str(tmp_path / "r"), "--system", str(path)]) == 2
        assert needle in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_fmpy_simulate_ssp_reads_the_bindings_but_applies_only_an_explicit_set(exported):
    """What README says of FMPy 0.3.32: read_ssd parses the component bindings, simulate_ssp does not
    apply them (the FMUs keep their start values: the ejector's default Eglin curve, 10676 N forward);
    a ParameterSet given to it with hierarchical names (store.m) is applied."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

    ssd = read_ssd(str(exported))
    explicit = ParameterSet(name="explicit")
    for comp in ssd.system.elements:
        for p in (p for b in comp.parameterBindings for s in b.parameterValues for p in s.parameters):
            explicit.parameters.append(Parameter(name=f"{comp.name}.{p.name}", type=p.type, value=p.value))
    assert len(explicit.parameters) > 80
    plain = simulate_ssp(str(exported), stop_time=0.01, step_size=1e-3)
    given = simulate_ssp(str(exported), stop_time=0.01, step_size=1e-3, parameter_set=explicit)
    assert plain["ejector.F_fwd"][0] == 10676.0  # the FMU default, not the case
    assert given["ejector.F_fwd"][0] > 30000.0  # the SPICE curve starts at 30 kN and rises

"""Case loading: the F-16/SPICE and Eglin cases load; every kind of bad input is named."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from orchestrator.case.loader import CaseError, load_case
from orchestrator.core.units import POUND_MASS

CASES = Path(__file__).resolve().parents[2] / "cases"


@pytest.fixture()
def spice_copy(tmp_path):
    dst = tmp_path / "f16_spice"
    shutil.copytree(CASES / "f16_spice", dst)
    return dst


def _edit(folder: Path, old: str, new: str, name: str = "case.toml"):
    p = folder / name
    text = p.read_text()
    assert old in text, f"{old!r} not in {p}"
    p.write_text(text.replace(old, new, 1))


def test_both_cases_load():
    spice = load_case(CASES / "f16_spice")
    assert set(spice.spec.configurations) == {"tank", "clean"}
    assert spice.spec.geometry.spans == ["S0", "S1", "S2"]
    eglin = load_case(CASES / "eglin_wpfs")
    assert eglin.spec.store.mass_kg == pytest.approx(907.185)


def test_trimmed_alpha_and_the_weight_tolerance_match_the_paper():
    # Paper Table 2 (M 0.95, 8000 ft): alpha_A 1.2 / 1.4 deg for A/C weight -+3000 lb.
    case = load_case(CASES / "f16_spice")
    nominal = case.alpha_A_deg(case.condition())
    lo = case.alpha_A_deg(case.condition(aircraft_weight_delta_kg=-3000 * POUND_MASS))
    hi = case.alpha_A_deg(case.condition(aircraft_weight_delta_kg=+3000 * POUND_MASS))
    assert 1.2 < nominal < 1.4
    assert lo == pytest.approx(1.2, abs=0.05) and hi == pytest.approx(1.4, abs=0.05)
    # load factor scales the lift coefficient: alpha doubles at 2 g
    assert case.alpha_A_deg(case.condition(load_factor=2.0)) == pytest.approx(2 * nominal, rel=1e-9)


@pytest.mark.parametrize(
    "old, new, expect",
    [
        ("mass_kg = 1050.0", "mass_kg = -5.0", ["case.toml", "store.mass_kg", "greater than 0", "-5.0"]),
        ("Iyy_kgm2 = 1020.0\n", "", ["store.Iyy_kgm2", "Field required"]),
        ("stroke_m = 0.100", "strok_m = 0.100", ["ejector.strok_m", "Extra inputs"]),
        ('configuration = "tank"', 'configuration = "tanker"', ["nominal.configuration", "'tanker'", "allowed", "clean"]),
        ("mach = 0.95", "mach = 1.9", ["nominal.mach", "outside the aerodynamic data"]),
        ('without_parts = ["tank600"]', 'without_parts = ["tank6000"]', ["configurations.clean.without_parts", "tank6000"]),
        ('blend = "linear"', 'blend = "cubic"', ["aero.blend", "'linear' or 'step'"]),
        ("Ixx_kgm2 = 36.0", "Ixx_kgm2 = 5000.0", ["triangle inequality"]),
    ],
)
def test_bad_case_fields_are_named(spice_copy, old, new, expect):
    _edit(spice_copy, old, new)
    with pytest.raises(CaseError) as err:
        load_case(spice_copy)
    msg = str(err.value)
    for e in expect:
        assert e in msg, msg


def test_alpha_outside_the_carriage_data_is_refused(spice_copy):
    case = load_case(spice_copy)
    from orchestrator.case.loader import check_condition_in_data

    with pytest.raises(CaseError, match="outside the carriage data"):
        check_condition_in_data(case, case.condition(alpha_deg=15.0))
    with pytest.raises(CaseError, match="nominal.alpha_deg|condition.alpha_deg"):
        case.condition(alpha_deg=40.0)


def test_bad_ejector_curve_rows_are_named(spice_copy):
    p = spice_copy / "ejector_curve.csv"
    lines = p.read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith("0.025"))
    lines[i] = lines[i].replace("0.025", "0.004")  # not increasing
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(CaseError, match=r"ejector_curve.csv: line \d+, column 'extension_m': must be strictly increasing"):
        load_case(spice_copy)
    lines[i] = lines[i].replace("0.004", "0.025").replace("52000", "nan")
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(CaseError, match=r"column 'F_fwd_N': not a finite number"):
        load_case(spice_copy)


def test_nan_in_an_aero_table_names_file_and_column(spice_copy):
    p = spice_copy / "aero" / "carriage_clean_S1_X4.csv"
    lines = p.read_text().splitlines()
    cells = lines[5].split(",")
    cells[7] = "nan"
    lines[5] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(CaseError) as err:
        load_case(spice_copy)
    assert "carriage_clean_S1_X4.csv" in str(err.value) and "Cn" in str(err.value)


def test_missing_aero_file_is_named(spice_copy):
    (spice_copy / "aero" / "freestream_S2_H2.csv").unlink()
    with pytest.raises(CaseError, match="freestream_S2_H2.csv not found"):
        load_case(spice_copy)


def test_invalid_toml_is_reported(spice_copy):
    (spice_copy / "case.toml").write_text("[case\nname = 1\n")
    with pytest.raises(CaseError, match="not valid TOML"):
        load_case(spice_copy)


def test_the_aero_tables_follow_the_files_the_condition_and_the_case_name():
    """Case.aero_data is looked up by what names its files: another configuration gets its own
    tables, and a copy of the case (dataclasses.replace shares its caches) whose pattern names
    other files gets those, not the original's."""
    import dataclasses

    case = load_case(CASES / "f16_spice")
    tank, clean = case.condition(configuration="tank"), case.condition(configuration="clean")
    assert case.aero_data(tank) is case.aero_data(tank)  # loaded once
    assert [case.aero_data(c).carriage_source for c in (tank, clean)] == [str(case.aero_files(c)[0])
                                                                         for c in (tank, clean)]
    aero = case.spec.aero.model_copy(update={"carriage": "aero/carriage_clean_S0_H2.csv"})
    other = dataclasses.replace(case, spec=case.spec.model_copy(update={"aero": aero}))
    assert other._aero_by_fields is case._aero_by_fields  # shared, yet:
    assert other.aero_data(tank).carriage_source == str(CASES / "f16_spice" / "aero" / "carriage_clean_S0_H2.csv")
    assert case.aero_data(tank).carriage_source == str(case.aero_files(tank)[0])  # the original keeps its own

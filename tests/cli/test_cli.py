"""The command line: a release of each case writes its run folder and report; bad input is an error, not a traceback."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from orchestrator.cli.main import main

ROOT = Path(__file__).resolve().parents[2]


def test_run_spice_nominal_writes_run_folder_and_report(tmp_path, fmu_paths):
    out = tmp_path / "run"
    assert main(["run", str(ROOT / "cases" / "f16_spice"), "--out", str(out)]) == 0
    for f in ("history.parquet", "history.csv", "history.units.csv", "summary.json", "summary.units.json",
              "report.html", "distances.png", "trajectory.png", "aero_vs_alpha.png", "store_views.png",
              "view3d.html", "plotly.min.js", "fmu.log"):
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    s = json.loads((out / "summary.json").read_text())
    h = pd.read_parquet(out / "history.parquet")
    assert s["d_min_in"] == pytest.approx(s["d_min_m"] / 0.0254)
    assert s["d_min_in"] <= h["d_min"].min() / 0.0254 + 1e-9
    for col in ("t", "X", "Y", "Z", "roll_deg", "pitch_deg", "yaw_deg", "p_dps", "alpha_S_deg", "beta_S_deg",
                "CX", "Cn", "F_fwd", "F_aft", "wing_deflection", "d_tank600", "d_aim9l"):
        assert col in h.columns, col
    # every input that produced the result is in the summary
    assert s["schema"] == "storesep.release" and s["schema_version"] == 4
    assert s["inputs"]["condition"]["mach"] == 0.95 and s["inputs"]["alpha_A_deg"] > 0
    html = (out / "report.html").read_text()
    assert "d_min" in html and "tank600" in html and "distances.png" in html
    # the Provenance table: the FMU files' SHA-256 and GUID, the case fingerprint, the command; fmu.log linked
    prov = html.split("<h2>Provenance</h2>", 1)[1].split("</table>", 1)[0]
    for role in ("store", "ejector"):
        assert s["provenance"]["fmus"][role]["sha256"] in prov and s["provenance"]["fmus"][role]["guid"] in prov
    assert s["provenance"]["case_fingerprint"] in prov and "storesep run" in prov
    assert 'href="fmu.log"' in html and (out / "fmu.log").is_file()


def test_run_eglin_at_another_condition(tmp_path, fmu_paths):
    out = tmp_path / "eglin"
    assert main(["run", str(ROOT / "cases" / "eglin_wpfs"), "--out", str(out), "--mach", "0.9",
                 "--delta", "Cm=-0.1", "--no-report"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and s["inputs"]["condition"]["mach"] == 0.9 and s["inputs"]["condition"]["aero_deltas"] == {"Cm": -0.1}
    # the store only moves away from the wing: its minimum is the carriage gap (GEOMETRY.md: 10.26 in)
    assert s["closest_part"] == "wing" and s["t_dmin_s"] == 0.0 and s["d_min_in"] == pytest.approx(10.26, abs=0.01)
    h = pd.read_parquet(out / "history.parquet")
    # right wing (AERO.md): the inboard side force drifts the store to -Y, the yawing moment
    # turns the nose outboard (right, yaw > 0)
    assert h["Y"].iloc[-1] < -0.05 and h["yaw_deg"].iloc[-1] > 1.0


def test_bad_condition_is_a_named_error(tmp_path, capsys, fmu_paths):
    assert main(["run", str(ROOT / "cases" / "f16_spice"), "--out", str(tmp_path), "--span", "S9"]) == 2
    err = capsys.readouterr().err
    assert "--span 'S9'" in err and "S0" in err  # blamed on the flag, not on case.toml
    assert main(["run", str(ROOT / "cases" / "f16_spice"), "--out", str(tmp_path), "--mach", "2.5"]) == 2
    assert "--mach 2.5: outside the aerodynamic data [0.6, 1.2]" in capsys.readouterr().err


def test_geometry_export(tmp_path, fmu_paths):
    assert main(["geometry", str(ROOT / "cases" / "f16_spice"), "--out", str(tmp_path), "--span", "S2"]) == 0
    import trimesh

    mesh = trimesh.load(tmp_path / "assembly_carriage.stl")
    assert len(mesh.faces) > 1000


def test_bad_fmu_and_unreachable_efficiency_are_named_errors(tmp_path, capsys, fmu_paths):
    spice = str(ROOT / "cases" / "f16_spice")
    assert main(["run", spice, "--out", str(tmp_path), "--ejector-fmu", str(tmp_path / "missing.fmu")]) == 2
    assert "missing.fmu: FMU file not found" in capsys.readouterr().err
    # the case's 800 kg wing mode delivers at least about 66 % of the stiff-wing impulse
    assert main(["run", spice, "--out", str(tmp_path), "--efficiency", "0.35", "--no-report"]) == 2
    err = capsys.readouterr().err
    assert "ejection efficiency 0.35" in err and "wing_modal_mass_kg" in err and "outside what a wing" in err


def test_a_scheduler_that_does_not_answer_is_a_named_error(tmp_path, capsys, monkeypatch):
    """--scheduler with a malformed address, or one where nothing listens: exit 2 naming the flag
    (a traceback after Dask's 30 s connect timeout before)."""
    import orchestrator.studies.executors as ex

    monkeypatch.setattr(ex, "DASK_CONNECT_S", 1)
    for address in ("bogus", "tcp://127.0.0.1:9"):
        code = main(["campaign", str(ROOT / "cases" / "f16_spice"), "--out", str(tmp_path / "c"), "--no-report", "--scheduler", address])
        err = capsys.readouterr().err
        # "in", not "startswith": a warning another test's Dask client left to be logged may come first
        assert code == 2 and f"error: --scheduler {address}: no Dask scheduler answered there" in err, err
        assert "Traceback" not in err, err
    assert not (tmp_path / "c").exists()  # nothing written

"""campaign: bad input (a Table 1 CSV, the --env-* flags, --t-end) is refused before the campaign
folder is made (exit 2, the file or flag named, no traceback, no folder left, an existing folder
left as it was)."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.cli.main import main

from support import SPICE
from support import refused_leaving_nothing as _refused

CAMPAIGN = ["campaign", str(SPICE), "--env-mach", "0.95", "--env-altitude-ft", "8000", "--env-configurations", "tank",
            "--env-spans", "S0", "--t-end", "0.3", "--no-report", "--no-progress", "--serial"]


def _table1(tmp_path, row: str | None = None, text: bytes | None = None) -> Path:
    p = tmp_path / "t1.csv"
    if text is not None:
        p.write_bytes(text)
    else:
        p.write_text("coefficient,delta,A,B\nCX,0.10,-1,1\nCl,0.12,1,-1\n" + (row or ""))
    return p


@pytest.mark.parametrize("row, expect", [
    ("Cm,nan,1,1\n", "column 'delta': must be in (0, 5]"),
    ("Cm,-0.1,1,1\n", "column 'delta': must be in (0, 5]"),
    ("Cm,100,1,1\n", "column 'delta': must be in (0, 5]"),
    ("Cm,0.1,2,1\n", "sign must be +1, -1 or 0"),
    ("CQ,0.1,1,1\n", "coefficient 'CQ' unknown"),
    ("CX,0.1,1,1\n", "coefficient CX appears twice"),
])
def test_campaign_bad_table1_leaves_no_folder(tmp_path, capsys, row, expect):
    t1 = _table1(tmp_path, row)
    _refused(capsys, [*CAMPAIGN, "--until", "stage1", "--tolerances", str(t1)], tmp_path / "c", str(t1), expect)


@pytest.mark.parametrize("text, expect", [(b"", "the aerodynamic tolerance table is empty"),
                                          (b"\xff\xfe", "not UTF-8 text")])
def test_campaign_empty_or_binary_table1_is_named(tmp_path, capsys, text, expect):
    t1 = _table1(tmp_path, text=text)
    _refused(capsys, [*CAMPAIGN, "--until", "stage1", "--tolerances", str(t1)], tmp_path / "c", str(t1), expect)


@pytest.mark.parametrize("extra, expect", [
    (["--tolerances", "/nonexist.csv"], "/nonexist.csv: aerodynamic tolerance table not found"),
    (["--t-end", "-1"], "--t-end -1: the simulated time must be > 0 s"),
    (["--env-mach", "nan"], "--env-mach nan: allowed (0.05, 3)"),
    (["--env-altitude-ft", "1e9"], "--env-altitude-ft 1e+09: allowed [-1000, 60000]"),
    (["--env-spans", "S9"], "--env-spans 'S9': unknown; allowed ['S0', 'S1', 'S2']"),
])
def test_campaign_bad_flags_leave_no_folder(tmp_path, capsys, extra, expect):
    _refused(capsys, [*CAMPAIGN, "--until", "stage1", *extra], tmp_path / "c", expect)


def test_a_refused_campaign_leaves_an_existing_folder_as_it_was(tmp_path, capsys):
    out = tmp_path / "c"
    out.mkdir()
    (out / "mine.txt").write_text("kept")
    assert main([*CAMPAIGN, "--until", "stage1", "--tolerances", "/nonexist.csv", "--out", str(out)]) == 2
    assert "Traceback" not in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["mine.txt"] and (out / "mine.txt").read_text() == "kept"

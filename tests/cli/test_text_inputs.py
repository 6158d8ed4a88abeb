"""Input files that are not text (a binary file, not UTF-8) are named, never a UnicodeDecodeError
traceback: exit 2, the file named, nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
SPICE = ROOT / "cases" / "f16_spice"


@pytest.mark.parametrize("command, what", [
    (["cts", str(SPICE), "--carriage", str(SPICE / "cts" / "carriage_cts_tank_S1_X4.csv"), "--t-end", "0.3",
      "--trajectory"], "CTS trajectory file"),
    (["run-tuned", str(SPICE), "--no-report", "--t-end", "0.3", "--params"], "parameter file"),
    (["tune", str(SPICE), "--no-progress", "--spec"], "tuning spec"),
])
@pytest.mark.parametrize("content", [b"\xff\xfe", b"\xe9\xe9"])
def test_a_file_that_is_not_utf8_is_named(tmp_path, capsys, command, what, content):
    bad = tmp_path / "bad.txt"
    bad.write_bytes(content)
    out = tmp_path / "out"
    rc = main([*command, str(bad), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and f"{bad}: {what} is not UTF-8 text" in err, err
    assert not out.exists()

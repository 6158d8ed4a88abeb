"""superpose: bad Table 2 files and flags are refused (exit 2, named, no traceback, nothing written);
an incomplete superposition is inconclusive (exit 4), not a fail."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "cases" / "f16_spice" / "paper_table2.csv"
ROW = "ejection force,elastic wing,1.25,-1.00"


def _table(tmp_path, cell: str | None = None) -> Path:
    """The paper's Table 2 with the elastic-wing row's d_min_in replaced by ``cell`` (and no delta)."""
    text = "".join(line for line in PAPER.read_text().splitlines(keepends=True) if not line.startswith("#"))
    if cell is not None:
        assert ROW in text
        text = text.replace(ROW, f"ejection force,elastic wing,{cell},")
    p = tmp_path / "t2.csv"
    p.write_text(text)
    return p


def _refused(capsys, argv, *expect):
    rc = main(["superpose", *argv])
    cap = capsys.readouterr()
    assert rc == 2, cap
    assert "Traceback" not in cap.err and cap.out == ""
    for e in expect:
        assert e in cap.err, cap.err
    return cap.err


@pytest.mark.parametrize("cell", ["inf", "-inf", "abc"])
def test_a_d_min_that_is_not_a_finite_number_is_refused(tmp_path, capsys, cell):
    t = _table(tmp_path, cell)
    for method in ("sum", "rss"):  # inf gave PASS (sum), -inf FAIL, abc was read as missing
        _refused(capsys, [str(t), "--method", method], str(t), "data row 3 (ejection force, elastic wing)",
                 "column 'd_min_in'", "allowed a finite number" if "inf" in cell else "allowed a number")


def test_an_empty_d_min_is_a_run_without_d_min_and_exits_inconclusive(tmp_path, capsys):
    t = _table(tmp_path, "")
    assert main(["superpose", str(t)]) == 4  # was 1, the code of a FAIL verdict
    out = capsys.readouterr().out
    assert "verdict (rss, criterion 1 in): INCOMPLETE" in out and "1 run(s) without d_min" in out


@pytest.mark.parametrize("content, expect", [(b"", "the Table 2 CSV is empty"), (b"\xff\xfe", "not UTF-8 text")])
def test_empty_or_binary_tables_are_named(tmp_path, capsys, content, expect):
    p = tmp_path / "t.csv"
    p.write_bytes(content)
    _refused(capsys, [str(p)], str(p), expect)


@pytest.mark.parametrize("value", ["-1", "nan", "inf"])
def test_a_criterion_that_is_negative_or_not_finite_is_refused(capsys, value):
    _refused(capsys, [str(PAPER), "--criterion-in", value], f"--criterion-in {float(value):g}",
             "allowed a finite distance >= 0 in")


def test_a_json_path_that_cannot_be_written_is_refused_before_computing(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    _refused(capsys, [str(PAPER), "--json", str(tmp_path)], f"--json {tmp_path}", "is a folder")
    _refused(capsys, [str(PAPER), "--json", "/proc/x.json"], "--json /proc/x.json", "cannot be written")
    _refused(capsys, [str(PAPER), "--json", str(f / "x.json")], "cannot be written", "is not a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"] and f.read_text() == "x"
    out = tmp_path / "new" / "r.json"
    assert main(["superpose", str(PAPER), "--json", str(out)]) == 0 and out.is_file()


def test_a_dataframe_with_text_or_inf_in_d_min_is_refused_like_the_csv():
    """superpose() called with a DataFrame read text in d_min_in as a run without d_min (the CSV
    path refused it); NaN and None stay runs without d_min."""
    import math

    from orchestrator.case.loader import CaseError
    from orchestrator.studies.superposition import read_table2, superpose

    t2 = read_table2(PAPER)
    for bad in ("abc", math.inf):
        df = t2.copy()
        df["d_min_in"] = df["d_min_in"].astype(object)
        df.loc[df.index[1], "d_min_in"] = bad
        with pytest.raises(CaseError, match="column 'd_min_in'"):
            superpose(df)
    for missing in (math.nan, None, ""):
        df = t2.copy()
        df["d_min_in"] = df["d_min_in"].astype(object)
        df.loc[df.index[1], "d_min_in"] = missing
        assert superpose(df)["verdict"] == "incomplete"

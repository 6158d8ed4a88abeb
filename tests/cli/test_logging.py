"""Messages on stderr through logging (-v / -q), results on stdout whatever the level; the library
never prints; the one progress bar shows only on a terminal and not with -q."""

from __future__ import annotations

import ast
import io
import logging
from pathlib import Path

import pytest

from orchestrator.cli.log import level_for
from orchestrator.cli.main import main
from orchestrator.studies import progress

ROOT = Path(__file__).resolve().parents[2]
CASE = str(ROOT / "cases" / "f16_spice")


def test_levels_of_the_flags():
    assert level_for(0, 0) == logging.INFO
    assert level_for(1, 0) == logging.DEBUG and level_for(2, 0) == logging.DEBUG
    assert level_for(0, 1) == logging.WARNING and level_for(0, 2) == logging.ERROR and level_for(0, 5) == logging.ERROR
    assert level_for(1, 1) == logging.INFO  # each -v cancels one -q


def _run(capsys, tmp_path, *flags, after=()):
    out = tmp_path / f"run{len(list(tmp_path.iterdir()))}"
    code = main([*flags, "run", CASE, "--out", str(out), "--no-report", "--t-end", "0.05", *after])
    got = capsys.readouterr()
    return code, got.out, got.err


def test_quiet_silences_the_progress_lines_verbose_adds_debug_and_results_stay_on_stdout(capsys, tmp_path, fmu_paths):
    code, out, err = _run(capsys, tmp_path)
    assert code == 4  # --t-end 0.05 ends during the stroke: inconclusive, whatever the flags
    assert "simulating the release" in err and "debug [" not in err
    assert "INCONCLUSIVE" in out and "run folder" in out and "simulating" not in out

    for flags, after in ((["-q"], ()), ([], ["-q"]), (["-qq"], ())):
        code_q, out_q, err_q = _run(capsys, tmp_path, *flags, after=after)
        assert code_q == 4 and err_q == ""
        # the same verdict and numbers on stdout (all but the wall time)
        assert out_q.splitlines()[1] == out.splitlines()[1]
        assert out_q.splitlines()[2].split(" in ")[0] == out.splitlines()[2].split(" in ")[0]

    code_v, out_v, err_v = _run(capsys, tmp_path, "-v")
    assert code_v == 4 and "simulating the release" in err_v
    assert "debug [orchestrator.cosim.simulator]: release tank/S0 M 0.95 8000 ft: ok, inconclusive" in err_v
    assert "debug" not in out_v
    # the command leaves logging as it found it (a second command, a test, starts clean)
    lg = logging.getLogger("orchestrator")
    assert lg.level == logging.NOTSET and not lg.handlers


def test_errors_show_even_with_qq_and_keep_exit_code_2(capsys, tmp_path, fmu_paths):
    assert main(["-qq", "run", CASE, "--out", str(tmp_path / "x"), "--span", "S9"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "--span 'S9'" in err and len(err.strip().splitlines()) == 1


def test_a_campaign_phase_line_is_a_log_record_not_a_print(tmp_path, caplog, fmu_paths):
    from orchestrator.studies.campaign import run_campaign
    from orchestrator.studies.executors import SerialExecutor

    ex = SerialExecutor()
    try:
        with caplog.at_level(logging.INFO, logger="orchestrator"):
            run_campaign(CASE, tmp_path / "c", executor=ex, envelope={"mach": [0.95], "altitude_ft": [8000.0],
                                                                     "configurations": ["tank"], "spans": ["S0"]},
                         simulation={"t_end_s": 0.05}, until="envelope", progress=False, histories=0)
    finally:
        ex.close()
    phase = [r for r in caplog.records if "envelope point(s); envelope: 1 release(s)" in r.getMessage()]
    assert phase and phase[0].name == "orchestrator.studies.campaign" and phase[0].levelno == logging.INFO


def test_the_library_never_prints():
    """print() only in cli/ (the commands' results); every other module logs."""
    offenders = []
    for path in (ROOT / "orchestrator").rglob("*.py"):
        if path.relative_to(ROOT / "orchestrator").parts[0] == "cli":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print":
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert offenders == []


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_the_progress_bar_shows_on_a_terminal_only_and_not_when_quiet(monkeypatch):
    term = _Terminal()
    monkeypatch.setattr("sys.stderr", term)
    bar = progress.progress_bar(total=3, desc="releases")
    bar.update(3)
    bar.close()
    assert "releases: 100%" in term.getvalue() and "3/3" in term.getvalue()
    assert progress.progress_bar(enabled=False).disable  # --no-progress
    monkeypatch.setattr("sys.stderr", io.StringIO())  # a log file, a pipe
    assert progress.progress_bar(total=3).disable
    monkeypatch.setattr("sys.stderr", _Terminal())
    lg = logging.getLogger("orchestrator")
    monkeypatch.setattr(lg, "level", logging.WARNING)  # -q
    assert progress.progress_bar(total=3).disable
    monkeypatch.setattr(lg, "level", logging.DEBUG)  # -v: the bar and the debug lines
    assert not progress.progress_bar(total=3).disable


def test_a_log_line_goes_above_a_progress_bar(monkeypatch):
    from orchestrator.cli.log import configure

    term = _Terminal()
    monkeypatch.setattr("sys.stderr", term)
    restore = configure(logging.INFO)
    try:
        bar = progress.progress_bar(total=2, desc="releases")
        logging.getLogger("orchestrator.studies.campaign").info("phase 2 (stage 2): 1 problematic point(s)")
        bar.update(2)
        bar.close()
    finally:
        restore()
    text = term.getvalue()
    assert "\nphase 2 (stage 2): 1 problematic point(s)\n" in text.replace("\r", "\n")
    assert text.index("phase 2") < text.rindex("2/2")


@pytest.mark.parametrize("argv", [["-v", "--version"], ["--version", "-q"]])
def test_version_with_the_message_flags(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0 and capsys.readouterr().out.startswith("storesep ")


def test_the_campaign_bar_counts_stored_runs_and_failures_on_a_terminal(tmp_path, monkeypatch, ok_summary):
    from orchestrator.studies.runner import run_tasks
    from orchestrator.studies.store import ResultStore
    from orchestrator.studies.tasks import Task

    class Executor:  # completes each task at once; the second one fails
        def map_unordered(self, case_ref, payloads):
            for p in payloads:
                yield {**p, "status": "failed" if p["label"] == "b" else "ok", "reason": "", "summary": ok_summary}

    store = ResultStore(tmp_path)
    tasks = [Task(f"{i:064x}", "envelope", label, "p", {}) for i, label in enumerate("abc")]
    store.save({**tasks[2].payload(), "status": "ok", "reason": "", "summary": ok_summary})  # one already stored
    term = _Terminal()
    monkeypatch.setattr("sys.stderr", term)
    records, stats = run_tasks(tasks, store, Executor(), None, True, "envelope")
    assert (stats.total, stats.reused, stats.executed, stats.failed) == (3, 1, 2, 1)
    last = term.getvalue().replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith("envelope: 100%") and "3/3" in last and "failed=1" in last


def test_the_bar_counts_stored_releases_a_finished_one_makes_possible(tmp_path, monkeypatch, ok_summary):
    """run_tasks' follow: when a release that just ran makes others possible and some of those are
    stored already (a resumed campaign whose stage 2 was run), the bar's total grows by all of
    them, the stored ones count as done and their failures in failed=."""
    from orchestrator.studies.runner import run_tasks
    from orchestrator.studies.store import ResultStore
    from orchestrator.studies.tasks import Task

    class Executor:
        def map_unordered(self, case_ref, payloads, more=None):
            pending = list(payloads)
            while pending or more:
                pending += list(more)
                more.clear()
                p = pending.pop(0)
                yield {**p, "status": "ok", "reason": "", "summary": ok_summary}

    def task(label):
        return Task(label.encode().hex().ljust(64, "0"), "envelope", label, "p", {})

    store = ResultStore(tmp_path)
    store.save({**task("s1").payload(), "status": "ok", "reason": "", "summary": ok_summary})
    store.save({**task("s2").payload(), "status": "failed", "reason": "x", "summary": None})
    then = {"a": ["s1", "s2", "n"]}
    term = _Terminal()
    monkeypatch.setattr("sys.stderr", term)
    records, stats = run_tasks([task("a"), task("b")], store, Executor(), None, True, "stages",
                               follow=lambda rec: [task(n) for n in then.get(rec["label"], [])])
    assert (stats.total, stats.reused, stats.executed, stats.failed) == (5, 2, 3, 1)
    last = term.getvalue().replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith("stages: 100%") and "5/5" in last and "failed=1" in last, last

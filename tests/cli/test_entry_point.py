"""The console script ``storesep``: its entry in pyproject.toml, one version, --version's provenance,
and a start-up that loads nothing heavy for --help and --version."""

from __future__ import annotations

import hashlib
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest

import orchestrator
from orchestrator.cli.main import main
from orchestrator.cli.version import default_fmus, version_text
from orchestrator.core import provenance

ROOT = Path(__file__).resolve().parents[2]


def test_pyproject_declares_the_console_script_and_takes_the_version_from_the_package():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert meta["project"]["scripts"]["storesep"] == "orchestrator.cli.main:console_main"
    module, func = meta["project"]["scripts"]["storesep"].split(":")
    assert callable(getattr(sys.modules[module], func))
    # one source of the version: orchestrator.__version__
    assert "version" not in meta["project"] and "version" in meta["project"]["dynamic"]
    assert meta["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "orchestrator.__version__"}


def test_the_console_exit_skips_the_teardown_but_not_the_exit_handlers_nor_the_output(tmp_path, fmu_paths):
    """console_main ends the process with os._exit after the exit handlers: the whole output
    arrives through a pipe, the exit code is main's, and the FMUs' extraction folders (removed by
    an exit handler, cosim/fmu.py) are gone."""
    import os

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    cmd = [sys.executable, "-m", "orchestrator", "run", str(ROOT / "cases" / "f16_spice"), "--no-report",
           "--out", str(tmp_path / "run")]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "d_min" in proc.stdout and proc.stdout.rstrip().endswith(str(tmp_path / "run"))
    assert (tmp_path / "run" / "summary.json").is_file()
    assert list(tmp.iterdir()) == []  # no extraction folder left behind
    bad = subprocess.run([*cmd[:4], str(tmp_path / "no_such_case")], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 2 and bad.stderr.startswith("error:"), (bad.returncode, bad.stderr)


def test_dependencies_are_ranges_except_the_fmu_toolchain_and_constraints_pin_the_tested_set():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    deps = meta["project"]["dependencies"] + meta["project"]["optional-dependencies"]["test"]
    pinned = sorted(d.split("==")[0] for d in deps if "==" in d)
    assert pinned == ["casadi", "pymoca"]  # the FMU build's toolchain, for the reasons in the comments
    lines = [ln for ln in (ROOT / "constraints.txt").read_text().splitlines() if ln and not ln.startswith("#")]
    names = {ln.split("==")[0].lower() for ln in lines}
    assert all("==" in ln for ln in lines) and "storesep" not in names
    for d in deps:  # every dependency of the project has its tested version there
        name = d.split(";")[0].replace(" ", "")
        for sep in ("==", ">=", "<", "~=", "["):
            name = name.split(sep)[0]
        assert name.lower() in names, name


def _md(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as z:
        return ElementTree.fromstring(z.read("modelDescription.xml")).get("guid")


def test_version_prints_version_commit_guids_and_sha256(capsys, fmu_paths):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == f"storesep {orchestrator.__version__}"
    for role in ("store", "ejector"):
        p = default_fmus()[role]
        assert p == Path(fmu_paths[role])
        assert _md(p) in out and hashlib.sha256(p.read_bytes()).hexdigest() in out
    commit = provenance.git_commit()
    assert (f"git commit {commit}" in out) if commit else ("git commit" not in out)


def test_version_says_not_built_for_a_missing_fmu(tmp_path):
    (tmp_path / "case.toml").write_text('[fmus]\nstore = "Nothing.fmu"\nejector = "project:EjectorElasticWing"\n')
    text = version_text(tmp_path)
    assert f"{tmp_path / 'Nothing.fmu'}: not built (make fmus)" in text
    assert "SHA-256" in text.split("ejector", 1)[1]


def test_git_commit_short_sha_dirty_and_nothing_outside_a_checkout(tmp_path, monkeypatch):
    assert provenance._git_lookup(tmp_path) is None  # not a checkout: no error, nothing
    repo = tmp_path / "repo"
    repo.mkdir()
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    (repo / "a.txt").write_text("1")
    subprocess.run([*git, "add", "a.txt"], check=True)
    subprocess.run([*git, "commit", "-qm", "one"], check=True)
    sha = subprocess.run([*git, "rev-parse", "--short", "HEAD"], check=True, capture_output=True,
                         text=True).stdout.strip()
    assert provenance._git_lookup(repo) == sha
    (repo / "a.txt").write_text("2")
    assert provenance._git_lookup(repo) == sha + "+dirty"
    (repo / "sub").mkdir()
    assert provenance._git_lookup(repo / "sub") is None  # a folder inside a checkout is not its top
    monkeypatch.setenv("PATH", str(tmp_path / "no-such-bin"))  # git missing: nothing, no error
    assert provenance._git_lookup(repo) is None


def test_help_and_version_load_nothing_heavy():
    code = ("import sys; from orchestrator.cli.main import build_parser; build_parser();"
            "from orchestrator.cli.version import version_text; version_text();"
            "heavy = ('numpy', 'pandas', 'scipy', 'pydantic', 'fmpy', 'matplotlib', 'orchestrator.case',"
            " 'orchestrator.cosim', 'orchestrator.studies');"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in heavy or m.startswith(heavy)))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=ROOT,
                         env={**__import__("os").environ, "PYTHONPATH": str(ROOT)}).stdout
    assert out.strip() == "[]"


def test_help_lists_the_commands_and_the_message_flags(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: storesep") and "campaign" in out and "--quiet" in out and "exit codes" in out


def test_the_console_exit_waits_for_a_thread_only_when_a_normal_exit_would():
    """A daemon thread (tqdm's monitor, started by every progress bar, a campaign's too) does not
    hold a normal exit, so it does not send console_main to the slow one; any other thread does."""
    import threading

    from orchestrator.cli.main import threads_to_wait_for

    stop = threading.Event()
    daemon = threading.Thread(target=stop.wait, daemon=True)
    other = threading.Thread(target=stop.wait, daemon=False)
    daemon.start()
    try:
        assert daemon not in threads_to_wait_for()
        other.start()
        assert other in threads_to_wait_for() and daemon not in threads_to_wait_for()
    finally:
        stop.set()
        daemon.join()
        other.join()
    assert other not in threads_to_wait_for()


_RUN = ["run", "cases/f16_spice", "--no-report", "--out", "{tmp}/run"]


# an unbuffered --help is not here: argparse's own print ignores the error (OSError) and exits 0
@pytest.mark.parametrize("args, buffered", [(["--version"], True), (["--version"], False), (["--help"], True),
                                            (_RUN, True), (_RUN, False)])
def test_a_closed_output_pipe_ends_the_command_quietly_with_141(args, buffered, tmp_path, fmu_paths):
    """``storesep ... | head``: the reader gone before the first line; no traceback, the documented
    code 141, and what the command writes is complete (the run folder).  A buffered stdout (the
    default when it is a pipe) fails only at the last flush, an unbuffered one at the first print;
    argparse's own exits (--help, --version) too."""
    import os

    from orchestrator.core.errors import EXIT_CODES, EXIT_PIPE

    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    env["PYTHONPATH"] = str(ROOT)
    if not buffered:
        env["PYTHONUNBUFFERED"] = "1"
    p = subprocess.Popen([sys.executable, "-m", "orchestrator", *args], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, env=env)
    p.stdout.close()  # the only reader: the command's output finds the pipe closed
    err = p.stderr.read().decode()
    p.wait(timeout=120)
    assert p.returncode == EXIT_PIPE == 141 and EXIT_PIPE in EXIT_CODES, err
    assert "Traceback" not in err and "BrokenPipe" not in err and "Exception ignored" not in err
    if args[0] == "run":
        assert (tmp_path / "run" / "summary.json").is_file()


def test_a_closed_error_stream_keeps_the_commands_own_exit_code(tmp_path):
    """Bad input with the standard error closed (``2>&1 | head`` after the reader left): still
    exit 2, not 141, and no traceback anywhere (the message has nowhere to go)."""
    import os

    p = subprocess.Popen([sys.executable, "-m", "orchestrator", "run", str(tmp_path / "no_such_case")], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ, "PYTHONPATH": str(ROOT)})
    p.stderr.close()
    out = p.stdout.read().decode()
    p.wait(timeout=120)
    assert p.returncode == 2 and "Traceback" not in out

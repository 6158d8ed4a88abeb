"""Shared fixtures: the project's FMUs, built (or found up to date) once per session."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))  # tests/support.py: `from support import ...`


# -- the end of the session: the same quick exit as the command line (cli/main.py console_main) --
# The suite loads pythonfmu FMUs into this process (tests/cosim/test_foreign_fmu.py and
# test_compiled_loop.py).  Their libraries cannot be unloaded (C++ unique symbols: NODELETE), and
# what they still hold is freed by the C library's exit after the interpreter has finalised:
# about one full run in ten (2026-12-24: 1 of ~10) ended, after "N passed", in glibc's
# "corrupted double-linked list" and exit 134, a crash of no test.  So once pytest has said
# everything (trylast: after every other plugin's unconfigure), the exit handlers run (FMU
# instances closed, folders removed) while the interpreter is whole, the streams are flushed,
# and the process ends with the session's status.

_SESSION_STATUS: list = []


def pytest_sessionfinish(session, exitstatus):
    _SESSION_STATUS.append(int(exitstatus))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    import atexit
    import os
    import sys

    if not _SESSION_STATUS or hasattr(config, "workerinput"):  # no session (a usage error), or an xdist worker
        return
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(_SESSION_STATUS[-1])


@pytest.fixture(scope="session", autouse=True)
def _own_disk_cache(tmp_path_factory):
    """The tests start from an empty disk cache of their own (core/cache.py), inherited by the
    commands they run, and never touch the user's."""
    import os

    old = os.environ.get("STORESEP_CACHE")
    os.environ["STORESEP_CACHE"] = str(tmp_path_factory.mktemp("storesep-cache"))
    yield
    if old is None:
        os.environ.pop("STORESEP_CACHE", None)
    else:
        os.environ["STORESEP_CACHE"] = old


@pytest.fixture(scope="session")
def fmu_paths():
    from fmus.build import MODELICA_DIR, build_fmu

    return {
        "store": build_fmu(MODELICA_DIR / "Store6DOF.mo", quiet=True),
        "ejector": build_fmu(MODELICA_DIR / "EjectorElasticWing.mo", quiet=True),
    }


@pytest.fixture()
def store_fmu(fmu_paths):
    from orchestrator.cosim.fmu import FMUInstance

    inst = FMUInstance(fmu_paths["store"], "store")
    yield inst
    inst.close()


@pytest.fixture()
def ejector_fmu(fmu_paths):
    from orchestrator.cosim.fmu import FMUInstance

    inst = FMUInstance(fmu_paths["ejector"], "ejector")
    yield inst
    inst.close()


# -- FMUs built with another tool (pythonfmu), from tests/models/PyConstantForceEjector.py --------------
PY_EJECTOR = ROOT / "tests" / "models" / "PyConstantForceEjector.py"

# Variants made by editing the source: (class and module name, [(old, new), ...], pythonfmu options).
# Each has its own name: pythonfmu imports an FMU's module by name, and a process keeps the first.
PY_EJECTOR_VARIANTS = {
    "PyConstantForceEjector": ([], []),
    # declares canInterpolateInputs; pythonfmu 0.7.0 has no fmi2SetRealInputDerivatives
    "PyEjectorInterp": ([], ["--interpolate-inputs"]),
    # fails at run time, with its reason in its log
    "PyEjectorMisfire": ([("        e = (-self.z_fwd, -self.z_aft)\n",
                           "        e = (-self.z_fwd, -self.z_aft)\n"
                           "        if current_time > 0.01:\n"
                           "            raise RuntimeError('cartridge misfire at t = %.3f s' % current_time)\n")], []),
    # impulse in kN s: passes the static contract (pythonfmu declares no units), breaks the behaviour
    "PyEjectorKiloImpulse": ([("        self.impulse_fwd += dj_f\n        self.impulse_aft += dj_a\n",
                               "        self.impulse_fwd += dj_f / 1000\n        self.impulse_aft += dj_a / 1000\n")],
                             []),
    # logs when it is created: a line pending at fmi2FreeInstance if nothing follows (cosim/fmu.py)
    "PyEjectorChatty": ([("        self._vented = [False, False]\n",
                          "        self._vented = [False, False]\n        self.log('rigid rack, constant forces')\n")],
                        []),
}


def build_py_ejector(name: str, out: Path, class_name: str | None = None) -> Path:
    """Build one variant with pythonfmu's own command line (in a subprocess, as a user would);
    ``class_name`` (default: the variant's name) names its class, module and FMU."""
    import subprocess
    import sys

    edits, options = PY_EJECTOR_VARIANTS[name]
    src = PY_EJECTOR.read_text().replace("class PyConstantForceEjector(", f"class {class_name or name}(")
    for old, new in edits:
        assert old in src, old
        src = src.replace(old, new)
    folder = out / f"{name}-{class_name}" if class_name else out / name
    folder.mkdir(parents=True, exist_ok=True)
    script = folder / f"{class_name or name}.py"
    script.write_text(src)
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "--dest", str(folder), *options],
                   check=True, capture_output=True, cwd=folder)
    return folder / f"{class_name or name}.fmu"


@pytest.fixture(scope="session")
def py_ejectors(tmp_path_factory):
    """{variant: FMU path}, built once per test session."""
    out = tmp_path_factory.mktemp("pythonfmu")
    return {name: build_py_ejector(name, out) for name in PY_EJECTOR_VARIANTS}


@pytest.fixture(scope="session")
def py_ejector_builder():
    """``build_py_ejector`` for tests that need a variant of their own."""
    return build_py_ejector



@pytest.fixture()
def ok_summary():
    """The summary of a stand-in record of a completed release: what a stored record must hold to
    be reused on resume (studies/store.py record_problem), for tests that drive the runner with
    stand-ins instead of releases."""
    return {"schema": "storesep.release", "schema_version": 4, "verdict": "pass", "pass_nominal": True,
            "d_min_in": 5.0, "closest_part": "tank600", "collision": False, "bracketed": True}


@pytest.fixture()
def case(tmp_path):
    """A copy of the SPICE case to damage (tests/support.py copy_spice)."""
    from support import copy_spice

    return copy_spice(tmp_path)

"""core/lazy.defer: an import statement binds the stand-in and loads nothing; the first read loads
the real module, which then answers through the stand-in and stands in sys.modules; from-imports
and submodule imports work after it.  In a fresh interpreter each (sys.modules is process-wide)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _run(code: str) -> str:
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


def test_an_import_binds_the_stand_in_and_the_first_read_loads_the_module():
    out = _run("""
        import sys
        from orchestrator.core.lazy import defer, is_deferred
        defer("scipy.optimize")
        import ambiance                      # runs `import scipy.optimize as opt`
        import scipy.optimize as opt
        assert is_deferred("scipy.optimize") and "scipy.optimize._optimize" not in sys.modules
        root = opt.brentq(lambda x: x * x - 2.0, 0.0, 2.0)   # the first read
        assert not is_deferred("scipy.optimize") and "scipy.optimize._optimize" in sys.modules
        assert type(sys.modules["scipy.optimize"]).__name__ == "module"
        from scipy.optimize import minimize_scalar
        import scipy.optimize._optimize
        import scipy
        assert scipy.optimize is sys.modules["scipy.optimize"]
        print(round(root, 12), round(minimize_scalar(lambda x: (x - 3.0) ** 2).x, 6))
        # ambiance's own inverse function goes through the stand-in it bound
        print(round(float(ambiance.Atmosphere.from_pressure(101325.0).h[0]), 3))
    """)
    assert out.splitlines() == ["1.414213562373 3.0", "0.0"]


def test_a_from_import_after_defer_loads_at_once():
    out = _run("""
        from orchestrator.core.lazy import defer, is_deferred
        defer("scipy.optimize")
        from scipy.optimize import minimize_scalar
        print(is_deferred("scipy.optimize"), round(minimize_scalar(lambda x: (x + 1.0) ** 2).x, 6))
    """)
    assert out == "False -1.0"


def test_defer_leaves_an_imported_module_alone():
    out = _run("""
        import sys, scipy.optimize
        from orchestrator.core.lazy import defer, is_deferred
        defer("scipy.optimize"); defer("no_such_module_here")
        print(is_deferred("scipy.optimize"), "no_such_module_here" in sys.modules)
    """)
    assert out == "False False"

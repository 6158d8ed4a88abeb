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


def test_numpy_submodules_scipy_does_not_need_stay_unimported_and_load_when_read():
    """numpy's own __getattr__ imports a submodule with ``import numpy.testing as testing``: the
    stand-in is the package's attribute, so that finds it (no recursion); scipy's ``from numpy
    import *`` binds the stand-ins; the first read loads the real module everywhere."""
    out = _run("""
        import sys
        from orchestrator.core.lazy import NUMPY_UNUSED, defer_numpy_unused, is_deferred
        defer_numpy_unused()
        import numpy as np, scipy.optimize, scipy.interpolate, scipy.stats
        assert all(is_deferred(n) for n in NUMPY_UNUSED), [n for n in NUMPY_UNUSED if not is_deferred(n)]
        assert "numpy.f2py.crackfortran" not in sys.modules and "numpy.testing._private" not in sys.modules
        from numpy.testing import assert_allclose       # the first read
        assert_allclose(np.array([1.0]), np.array([1.0]))
        assert not is_deferred("numpy.testing") and np.testing is sys.modules["numpy.testing"]
        assert np.testing.assert_allclose is assert_allclose
        import numpy.f2py
        reads = callable(np.f2py.main)  # the first read of numpy.f2py
        print(is_deferred("numpy.f2py"), type(np.f2py).__name__, reads)
    """)
    assert out == "False module True"


def test_the_release_path_does_not_import_numpys_unused_submodules():
    """What the fork server preloads for the workers, and what ``run`` imports."""
    out = _run("""
        import sys
        import orchestrator.studies.executors, orchestrator.cosim.simulator, orchestrator.case.loader
        import orchestrator.cli.release, orchestrator.geometry.trajectory
        from orchestrator.core.lazy import NUMPY_UNUSED, is_deferred
        print([n for n in NUMPY_UNUSED if not is_deferred(n)], "scipy.optimize._optimize" in sys.modules)
    """)
    assert out == "[] True"


def test_the_stand_in_pickles_patches_and_loads_once_under_threads():
    """Pickled, a stand-in is its module (cloudpickle and pickle alike); an attribute written or
    deleted through it lands on the real module (monkeypatch, mock.patch); eight threads reading
    at once load the module once and all see the real attribute."""
    out = _run("""
        import pickle, sys, threading
        import cloudpickle
        from orchestrator.core.lazy import defer, is_deferred
        import numpy as np
        defer("numpy.testing")
        import numpy.testing as npt
        assert is_deferred("numpy.testing")
        got = []
        ts = [threading.Thread(target=lambda: got.append(npt.assert_equal)) for _ in range(8)]
        [t.start() for t in ts]; [t.join() for t in ts]
        real = sys.modules["numpy.testing"]
        assert len(got) == 8 and all(g is real.assert_equal for g in got) and np.testing is real
        assert pickle.loads(pickle.dumps(npt)) is real and pickle.loads(cloudpickle.dumps(npt)) is real
        npt.patched_here = 1
        assert real.patched_here == 1 and "patched_here" not in vars(npt)
        del npt.patched_here
        print(hasattr(real, "patched_here"))
    """)
    assert out == "False"

"""A module imported only when something is read from it.

A campaign's parent reads the case, builds the tasks and writes the tables; it never minimises or
finds a root, yet ``ambiance`` (the standard atmosphere it needs to trim every condition) runs
``import scipy.optimize`` when it is imported, for inverse functions this project does not call:
0.15-0.3 s of the parent's start-up, on the cores the pool's workers are starting on.

``defer("scipy.optimize")`` puts a stand-in in ``sys.modules``.  An ``import`` statement that finds
it binds it and reads nothing from it (Python 3.11's import reads the stand-in's own ``__spec__``,
which is why the standard library's LazyLoader, whose module loads on any attribute read, does not
serve here); the first other attribute read imports the real module, puts it in ``sys.modules`` in
the stand-in's place and answers from it, and so does every later read through the stand-in.  A
process that does use the module (the parent running releases itself, ``--serial``) pays what it
paid before, at first use.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import threading
import types


class _Deferred(types.ModuleType):
    """The stand-in (see the module docstring).  Reads, writes and deletions of attributes it does
    not hold itself go to the real module (a test's ``monkeypatch.setattr(np.testing, ...)``
    patches the real one); pickled, it is the real module's name."""

    _OWN = frozenset({"__spec__", "__loader__", "__name__", "__doc__", "__package__"})

    def __init__(self, name: str, spec):
        super().__init__(name)
        self.__spec__ = spec
        self.__loader__ = spec.loader
        self.__dict__["_lock"] = threading.Lock()
        self.__dict__["_real"] = None

    def _load(self) -> types.ModuleType:
        real = self.__dict__["_real"]
        if real is not None:
            return real
        parent, _, child = self.__name__.rpartition(".")
        package = sys.modules.get(parent) if parent else None
        with self.__dict__["_lock"]:  # only the bookkeeping: the import below must not hold it
            if sys.modules.get(self.__name__) is self:
                del sys.modules[self.__name__]
            if package is not None and vars(package).get(child) is self:
                delattr(package, child)  # while the real one loads, the package finds it, not this
        # outside the lock: importlib's own per-module lock makes a second thread wait for this
        # import, and holding ours too could deadlock with a thread importing a submodule
        real = importlib.import_module(self.__name__)
        with self.__dict__["_lock"]:
            self.__dict__["_real"] = real
            if package is not None:
                setattr(package, child, real)
        return real

    def __getattr__(self, attr: str):  # only for what the stand-in does not hold itself
        return getattr(self._load(), attr)

    def __setattr__(self, attr: str, value) -> None:
        if attr in self._OWN:
            super().__setattr__(attr, value)
        else:
            setattr(self._load(), attr, value)

    def __delattr__(self, attr: str) -> None:
        if attr in self._OWN:
            super().__delattr__(attr)
        else:
            delattr(self._load(), attr)

    def __dir__(self):
        return dir(self._load())

    def __reduce__(self):
        return importlib.import_module, (self.__name__,)


def defer(name: str) -> None:
    """Make ``import name`` cost nothing until something is read from the module (see the module
    docstring); nothing when it is imported already or cannot be found (the real import then
    says why)."""
    if name in sys.modules:
        return
    spec = importlib.util.find_spec(name)
    if spec is None:
        return
    stand_in = sys.modules[name] = _Deferred(name, spec)
    parent, _, child = name.rpartition(".")
    if parent and parent in sys.modules and child not in vars(sys.modules[parent]):
        # the stand-in is also the package's attribute, as the real module would be: a package
        # whose __getattr__ imports the submodule (numpy's: ``import numpy.testing as testing``)
        # would otherwise ask itself again, the import system finding the stand-in and setting
        # nothing, without end
        setattr(sys.modules[parent], child, stand_in)


# numpy submodules that nothing here uses and scipy imports all the same: its vendored
# array_api_compat runs ``from numpy import *``, and numpy's __all__ names its lazily imported
# submodules, so every process that imports scipy.optimize, .interpolate or .stats also imported
# numpy.f2py and numpy.testing (0.08 s together, measured): in ``run``, in the fork server's
# preload, in every fresh Dask worker.  Deferred, they are imported by whoever reads from them.
NUMPY_UNUSED = ("numpy.f2py", "numpy.testing")


def defer_numpy_unused() -> None:
    """``defer`` each of NUMPY_UNUSED (see there); before the first scipy import."""
    for name in NUMPY_UNUSED:
        defer(name)


def is_deferred(name: str) -> bool:
    """Whether ``name`` is still the stand-in, its real module not imported (for the tests)."""
    m = sys.modules.get(name)
    return isinstance(m, _Deferred) and m.__dict__["_real"] is None

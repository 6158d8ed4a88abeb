"""One instantiated FMI 2.0 co-simulation FMU, kept for many releases, stepped fast.

Hot loop: fmpy's high-level ``getReal``/``setReal`` build ctypes arrays on every
call; ``RealPort`` prebuilds them once and calls the C functions directly,
checking the returned status.  ``FMUInstance`` extracts and instantiates an FMU
once and resets it between releases (fmi2Reset).

Logging is on (fmi2Instantiate loggingOn, fmi2SetDebugLogging): an FMU error is
reported with the FMU's own last log lines, whatever tool built it.

Teardown (``close``), in the order FMI 2.0 and other tools' FMUs need it:

1. fmi2Terminate if the instance was initialised, then a zero-length fmi2GetReal
   (neither after an fmi2Error; nothing at all after an fmi2Fatal, as FMI 2.0 says):
   an FMU that queues its log lines delivers them now.  pythonfmu 0.7.0 frees its
   logger before its slave inside fmi2FreeInstance, and the slave's destructor then
   flushes the queued lines through the freed logger (a use after free: a crash,
   or heap corruption such as "corrupted double-linked list" at exit);
2. fmi2FreeInstance, then the library is unloaded (fmpy's freeInstance does both);
   a library that cannot be unloaded (C++ libraries with unique symbols, such as
   pythonfmu's, are marked NODELETE by the loader) stays mapped until the process ends;
3. the extraction folder is removed, and with it the entry an FMU that embeds
   Python put first on ``sys.path`` (pythonfmu adds its resources folder).

An instance is closed before the interpreter starts to shut down (atexit), never
from ``__del__`` while it finalises: a pythonfmu FMU runs Python code inside
fmi2FreeInstance.  The log callback holds no reference to its instance, so a
dropped instance is closed at once rather than by a later garbage collection.
"""

from __future__ import annotations

import atexit
import ctypes
import itertools
import os
import shutil
import sys
import tempfile
import threading
import weakref
from collections import deque
from pathlib import Path

from fmpy import calloc, extract, free, read_model_description, sharedLibraryExtension
from fmpy import platform as fmpy_platform
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2StepFinishedTYPE,
)

from ..core.errors import SimulationError
from ..core.files import owner_tag, remove_dead_owners
from .contracts import FMUContractError, check_contract


class FMUCallError(SimulationError):
    """An FMI call returned an error; the message carries the FMU's own log lines."""


class RealPort:
    """Prebuilt ctypes arrays for a fixed list of Real variables of one instance."""

    def __init__(self, inst: "FMUInstance", names: list[str]):
        self.names = list(names)
        self.n = len(names)
        self.vr = (ctypes.c_uint * self.n)(*[inst.vr[n] for n in names])
        self.values = (ctypes.c_double * self.n)()
        self._inst = weakref.proxy(inst)  # for its errors; the instance keeps its ports (release_ports), not back
        self._get = inst._fn["fmi2GetReal"]
        self._set = inst._fn["fmi2SetReal"]
        self._setder = inst._fn["fmi2SetRealInputDerivatives"]
        self._order = (ctypes.c_int * self.n)(*([1] * self.n))
        self.derivs = (ctypes.c_double * self.n)()
        self._comp = inst.slave.component

    def get(self):
        """Read the variables into ``self.values`` (and return it)."""
        st = self._get(self._comp, self.vr, self.n, self.values)
        if st > 1:
            self._inst.raise_error("fmi2GetReal", self.names, st)
        return self.values

    def read(self) -> list:
        """Read the variables and return them as a list of floats (a slice of the ctypes array:
        iterating one element by element costs ten times more)."""
        if self._get(self._comp, self.vr, self.n, self.values) > 1:
            self._inst.raise_error("fmi2GetReal", self.names)
        return self.values[:]

    def set(self):
        """Write ``self.values`` to the FMU."""
        st = self._set(self._comp, self.vr, self.n, self.values)
        if st > 1:
            self._inst.raise_error("fmi2SetReal", self.names, st)

    def set_derivatives(self):
        """Write ``self.derivs`` as first input derivatives (linear extrapolation over the step)."""
        st = self._setder(self._comp, self.vr, self.n, self._order, self.derivs)
        if st > 1:
            self._inst.raise_error("fmi2SetRealInputDerivatives", self.names, st)


FMI2_ERROR, FMI2_FATAL = 3, 4  # fmi2Status values (FMI 2.0, fmi2FunctionTypes.h)
_LOG_LINES = 50  # the FMU's last log lines kept for error messages
_ERROR_LINES = 5  # of which an error message shows


_CAPTURE_LINES = 10_000  # kept for a release's fmu.log; a chattier FMU's further lines are counted
_STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}  # fmi2Status
_SEQUENCE = itertools.count()  # one order over every FMU of the process: the two FMUs' lines interleave


class FMULog:
    """An FMU's last log lines, and every line since the last ``take`` (a release's fmu.log); the C
    logger callback calls it.  Kept apart from the FMUInstance so the callback holds no reference
    to the instance (no cycle)."""

    def __init__(self):
        self.lines: deque[str] = deque(maxlen=_LOG_LINES)
        self._captured: list = []  # (sequence, status word, text)
        self._dropped = 0
        self._lock = threading.Lock()

    def __call__(self, env, instance, status, category, message):
        try:
            text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
            text = text.replace("%%", "%")  # the message is a format string: the project's shell escapes %
            cat = category.decode("utf-8", "replace") if isinstance(category, bytes) else (category or "")
            if cat and cat not in text:
                text = f"[{cat}] {text}"
        except Exception:  # pragma: no cover - never let a log line raise into C
            text = "<undecodable message>"
        with self._lock:
            self.lines.append(text)
            if len(self._captured) < _CAPTURE_LINES:
                self._captured.append((next(_SEQUENCE), _STATUS.get(status, str(status)), text))
            else:
                self._dropped += 1

    def last(self, n: int = _ERROR_LINES) -> list[str]:
        with self._lock:
            return list(self.lines)[-n:]

    def take(self) -> tuple[list, int]:
        """([(sequence, status, text)] logged since the last take, how many more were not kept); starts anew."""
        with self._lock:
            got, dropped = self._captured, self._dropped
            self._captured, self._dropped = [], 0
        return got, dropped


def _forget_embedded_module(unzipdir: Path) -> None:
    """An FMU that embeds Python (pythonfmu: resources/slavemodule.txt names its module) imports
    its module by name into this interpreter, and a module already imported under that name
    would be used instead of the FMU's own: another FMU's code.  Forget it first (instances
    that exist keep their class)."""
    name_file = unzipdir / "resources" / "slavemodule.txt"
    if name_file.is_file():
        sys.modules.pop(name_file.read_text().strip(), None)


_OPEN: "weakref.WeakSet[FMUInstance]" = weakref.WeakSet()


@atexit.register
def close_open_instances():
    """Close every instance still open, while the interpreter is whole (see the module docstring)."""
    for inst in list(_OPEN):
        try:
            inst.close()
        except Exception:
            pass


# Extraction folders: <tmp>/storesep_fmu_<role>_<owner tag: pid-scope>_<random>; a process removes those of dead
# processes (a killed campaign worker leaves its own behind) when it loads its first FMU.
EXTRACT_PREFIX = "storesep_fmu_"
_STALE_CHECKED = False


def _remove_stale_extractions() -> int:
    global _STALE_CHECKED
    if _STALE_CHECKED:
        return 0
    _STALE_CHECKED = True
    return remove_dead_owners(tempfile.gettempdir(), EXTRACT_PREFIX, pid_field=1)


class FMUInstance:
    """One instantiated FMI 2.0 co-simulation FMU, kept for many runs.

    ``reset()`` returns it to its start values between runs (fmi2Reset); the
    extracted folder and the loaded library live until ``close()`` (or the end of the
    program: atexit).
    """

    def __init__(self, path: str | Path, role: str, instance_name: str | None = None, check: bool = True):
        self.path = Path(path)
        self.role = role
        self.md = check_contract(self.path, role) if check else read_model_description(str(self.path), validate=False)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables if v.type == "Real"}
        self.start = {v.name: (float(v.start) if v.start is not None else None) for v in self.md.modelVariables if v.type == "Real"}
        self.causality = {v.name: v.causality for v in self.md.modelVariables}
        self._log = FMULog()
        self.slave = None
        self._release_ports: dict = {}  # (input names, output names) -> (ports, exchange): release_ports
        self._setup_ports: dict = {}  # parameter names -> the port setup() writes them with
        _remove_stale_extractions()
        self._tmp = tempfile.mkdtemp(prefix=f"{EXTRACT_PREFIX}{role}_{owner_tag()}_")
        try:
            self._load(instance_name or role)
        except BaseException as exc:
            self._unload()
            if isinstance(exc, (FMUContractError, KeyboardInterrupt, SystemExit)):
                raise
            raise FMUContractError(f"{self.path} (role '{role}'): the FMU cannot be loaded on this machine: "
                                   f"{type(exc).__name__}: {exc}; the FMU's log: {self._last_lines()}") from None
        self._fn = self.slave._functions
        self._do_step = self._fn["fmi2DoStep"]
        self._comp = self.slave.component
        self.time = 0.0
        self.initialized = False
        self.fmi_status = 0  # the worst status returned since the last reset: FMI2_ERROR, FMI2_FATAL
        self.input_derivatives_refused: str | None = None  # the master's answer (cosim/master.py), once
        _OPEN.add(self)
        # some FMUs (pythonfmu's) honour only fmi2SetDebugLogging; categories: all
        self._fn["fmi2SetDebugLogging"](self._comp, 1, 0, None)

    def _load(self, instance_name: str) -> None:
        """Extract the FMU, check it has a binary for this platform, load it and instantiate it
        (logging on)."""
        self.unzipdir = extract(str(self.path), unzipdir=self._tmp)
        ident = self.md.coSimulation.modelIdentifier
        binaries = Path(self.unzipdir) / "binaries"
        lib = binaries / fmpy_platform / f"{ident}{sharedLibraryExtension}"
        if not lib.is_file():
            have = sorted(p.name for p in binaries.iterdir()) if binaries.is_dir() else []
            raise FMUContractError(f"{self.path} (role '{self.role}'): no binary for this platform: "
                                   f"binaries/{fmpy_platform}/{ident}{sharedLibraryExtension} is missing (the FMU has "
                                   f"binaries for {have or 'no platform'})")
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = self._logger
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks.stepFinished = fmi2StepFinishedTYPE()
        cwd = os.getcwd()
        try:
            self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir, modelIdentifier=ident,
                                   instanceName=instance_name)
            _forget_embedded_module(Path(self.unzipdir))
            self.slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        finally:
            os.chdir(cwd)  # fmpy changes into the binaries folder and, when the library fails to load, stays there

    # -- logging -------------------------------------------------------------
    @property
    def log(self) -> list[str]:
        """The FMU's last log lines, oldest first."""
        return list(self._log.lines)

    def take_log(self) -> tuple[list, int]:
        """Every line the FMU logged since the last call (or since it was loaded), as
        [(sequence, status, text)], and how many more were not kept (FMULog.take)."""
        return self._log.take()

    def _last_lines(self) -> str:
        lines = self._log.last()
        return " | ".join(lines) if lines else "the FMU logged nothing (its log was on)"

    def _check(self, call: str, status: int):
        if status > 1:
            self.raise_error(call, (), status)

    def raise_error(self, call: str, names=(), status: int = FMI2_ERROR):
        """Raise FMUCallError with the FMU's last log lines; remember an error or fatal status
        (FMI 2.0: after fmi2Error only reset or free, after fmi2Fatal nothing at all)."""
        if status in (FMI2_ERROR, FMI2_FATAL):
            self.fmi_status = max(self.fmi_status, status)
        what = f" for {list(names)[:6]}" if names else ""
        raise FMUCallError(f"{self.path.name} ({self.role}): {call} failed{what}; the FMU's log: {self._last_lines()}")

    # -- set-up --------------------------------------------------------------
    def port(self, names: list[str]) -> RealPort:
        missing = [n for n in names if n not in self.vr]
        if missing:
            raise FMUContractError(f"{self.path} (role '{self.role}'): no Real variable(s) {missing}")
        return RealPort(self, names)

    def release_ports(self, inputs: list[str] | None, outputs: list[str]) -> tuple:
        """(input port, output port, their exchange) for one release: built once per pair of name
        lists and kept on the instance (their ctypes arrays and the exchange's bound calls cost
        more than the rest of a release's set-up), then returned as new ones would be: every value
        and derivative 0 and the exchange's record and loads detached (Exchange.detach)."""
        key = (None if inputs is None else tuple(inputs), tuple(outputs))
        got = self._release_ports.get(key)
        if got is None:
            i = None if inputs is None else self.port(list(inputs))
            o = self.port(list(outputs))
            got = self._release_ports[key] = (i, o, self.exchange(i, o))
        i, o, x = got
        for port in (i, o):
            if port is not None:
                ctypes.memset(port.values, 0, ctypes.sizeof(port.values))
                ctypes.memset(port.derivs, 0, ctypes.sizeof(port.derivs))
        x.detach()
        return got

    def exchange(self, inputs: RealPort | None, outputs: RealPort):
        """A one-call step of this instance: inputs (and derivatives) in, step, outputs out
        (cosim/exchange.py)."""
        from .exchange import Exchange

        return Exchange(self, inputs, outputs)

    def setup(self, values: dict[str, float] | None = None, t0: float = 0.0):
        """Set parameters and start values, then initialise at time t0."""
        values = values or {}
        unknown = [k for k in values if k not in self.vr]
        if unknown:
            raise FMUContractError(f"{self.path} (role '{self.role}'): unknown variable(s) {unknown}")
        self._check("fmi2SetupExperiment", self._fn["fmi2SetupExperiment"](self._comp, 0, 0.0, t0, 0, 0.0))
        if values:
            names = tuple(values)
            port = self._setup_ports.get(names)  # every value is written below: a kept port is as new
            if port is None:
                port = self._setup_ports[names] = RealPort(self, list(names))
            for i, n in enumerate(names):
                port.values[i] = float(values[n])
            port.set()
        self._check("fmi2EnterInitializationMode", self._fn["fmi2EnterInitializationMode"](self._comp))
        self._check("fmi2ExitInitializationMode", self._fn["fmi2ExitInitializationMode"](self._comp))
        self.time = t0
        self.initialized = True

    def reset(self):
        if self.fmi_status >= FMI2_FATAL:
            raise FMUCallError(f"{self.path.name} ({self.role}): unusable after fmi2Fatal; the FMU's log: "
                               f"{self._last_lines()}")
        self._check("fmi2Reset", self._fn["fmi2Reset"](self._comp))
        self.fmi_status = 0
        self.time = 0.0
        self.initialized = False

    def do_step(self, t: float, h: float):
        st = self._do_step(self._comp, t, h, 1)
        if st > 1:
            self.raise_error("fmi2DoStep", (), st)

    def get(self, names: list[str]) -> list[float]:
        return list(self.port(names).get())

    # -- state ---------------------------------------------------------------
    def get_state(self):
        return self.slave.getFMUState()

    def set_state(self, state):
        self.slave.setFMUState(state)

    def free_state(self, state):
        self.slave.freeFMUState(state)

    def close(self):
        """Terminate, free the instance, unload the library, remove the extraction folder
        (the module docstring says why in this order)."""
        if getattr(self, "slave", None) is None:
            return
        _OPEN.discard(self)
        self._release_ports.clear()
        self._setup_ports.clear()
        if self.fmi_status >= FMI2_FATAL:
            # FMI 2.0: no function may be called after fmi2Fatal, not even fmi2FreeInstance
            # (pythonfmu has already dropped its Python objects): the instance is left
            # as it is, its library stays loaded, only the folder goes.
            self.slave = None
            shutil.rmtree(self._tmp, ignore_errors=True)
            return
        try:
            if self.fmi_status < FMI2_ERROR:  # after fmi2Error only fmi2FreeInstance (or fmi2Reset)
                if self.initialized:
                    self._fn["fmi2Terminate"](self._comp)
                self._fn["fmi2GetReal"](self._comp, (ctypes.c_uint * 1)(), 0, (ctypes.c_double * 1)())
            self._fn["fmi2FreeInstance"](self._comp)
        finally:
            self.initialized = False
            self._unload()

    def _unload(self):
        slave, self.slave = self.slave, None
        try:
            if slave is not None:
                slave.freeLibrary()
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)
            sys.path[:] = [p for p in sys.path if not str(p).startswith(self._tmp)]

    def __del__(self):  # pragma: no cover - depends on when the instance is dropped
        try:
            finalizing = sys.is_finalizing()
        except AttributeError:  # sys is None: this module's globals are gone, late in the teardown
            return
        if finalizing:
            return  # never call into an FMU while the interpreter finalises (atexit closed the rest)
        try:
            self.close()
        except Exception:
            pass

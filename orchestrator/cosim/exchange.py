"""One FMU's communication step as one call: inputs (and their derivatives) in, step, outputs out.

``Exchange(inst, inputs, outputs)`` binds an instance's input port and output port
(cosim/fmu.py RealPort); ``step(t, h, set_inputs)`` writes ``inputs.values`` (and, with
``set_inputs == 2``, ``inputs.derivs`` as first derivatives), steps the FMU from t over h,
and returns the outputs as a list of floats.  With gcc it is one C call (cosim/exchange.c):
the four FMI calls from Python cost more than the FMU's own step; without gcc the same four
calls are made from Python.  Errors are the instance's (FMUCallError with the FMU's log).
"""

from __future__ import annotations

import ctypes
import weakref
from pathlib import Path
from typing import TYPE_CHECKING

from ..core import cbuild

if TYPE_CHECKING:
    import numpy as np

SOURCE = Path(__file__).resolve().parent / "exchange.c"
_CALLS = ("fmi2SetReal", "fmi2SetRealInputDerivatives", "fmi2DoStep", "fmi2GetReal")


class _Aero(ctypes.Structure):
    """exchange.c aero_t."""

    _fields_ = [("f0", ctypes.c_double * 6), ("c0", ctypes.c_double * 6)] + [
        (n, ctypes.c_double) for n in ("CZa", "Cma", "CYb", "Cnb", "Clb", "Cmq", "Cnr", "Clp", "S", "d", "dist",
                                       "inv_dist")] + [
        ("step", ctypes.c_int), ("V_cos", ctypes.c_double), ("V_sin", ctypes.c_double), ("rho", ctypes.c_double),
        ("iy", ctypes.c_int * 11), ("n_wire", ctypes.c_int), ("wire_u", ctypes.c_int * 14),
        ("wire_l", ctypes.c_int * 14), ("L", ctypes.c_double * 14), ("L_prev", ctypes.c_double * 14),
        ("h_prev", ctypes.c_double)]


# the store outputs aero_update reads, in its order
AERO_STATE = ("Z", "vX", "vY", "vZ", "q0", "q1", "q2", "q3", "p", "q", "r")


class Loop(ctypes.Structure):
    """exchange.c loop_t: cosim/master.py's step loop run in C (see there)."""

    _fields_ = [("st", ctypes.c_void_p), ("ej", ctypes.c_void_p),
                ("n_ej_in", ctypes.c_int), ("ej_u", ctypes.c_int * 4), ("ej_src", ctypes.c_int * 4),
                ("ej_rate", ctypes.c_int * 4),
                ("n_pist", ctypes.c_int), ("pist_u", ctypes.c_int * 4), ("pist_imp", ctypes.c_int * 4),
                ("impulse_prev", ctypes.c_double * 4), ("forces", ctypes.c_double * 4),
                ("i_F_fwd", ctypes.c_int), ("i_F_aft", ctypes.c_int), ("iy_X", ctypes.c_int), ("iy_Y", ctypes.c_int),
                ("iy_Z", ctypes.c_int),
                ("h", ctypes.c_double), ("h_stroke", ctypes.c_double), ("h_free", ctypes.c_double),
                ("t_end", ctypes.c_double), ("t", ctypes.c_double),
                ("stroking", ctypes.c_int), ("ejector_on", ctypes.c_int), ("ej_mode", ctypes.c_int),
                ("st_interp", ctypes.c_int), ("has_prev", ctypes.c_int), ("n_steps", ctypes.c_int),
                ("times", ctypes.c_void_p), ("strokes", ctypes.c_void_p), ("cap", ctypes.c_size_t),
                ("fail", ctypes.c_int), ("fail_code", ctypes.c_int), ("blowup", ctypes.c_int)]

    def start(self, store_x: "Exchange", ejector_x: "Exchange", capacity: int) -> None:
        """Bind the two exchanges; sample 0 (t = 0, a piston pushing) recorded."""
        self._keep = (store_x, ejector_x)
        self.st, self.ej = store_x._addr, ejector_x._addr
        self.time_buf = (ctypes.c_double * capacity)()
        self.stroke_buf = (ctypes.c_ubyte * capacity)()
        self.times, self.strokes, self.cap = ctypes.addressof(self.time_buf), ctypes.addressof(self.stroke_buf), capacity
        self.stroking = self.stroke_buf[0] = 1
        self._steps = _library().loop_steps
        self._addr = ctypes.addressof(self)

    def steps(self, n: int, stop_on_vent: bool) -> int:
        return self._steps(self._addr, n, int(stop_on_vent))


def aero_struct(model, V: float, alpha_A: float, rho: float, output_names, wires) -> _Aero:
    """exchange.c's parameters of the AeroModel ``model`` at airspeed V (m/s), alpha_A (rad) and
    density rho (kg/m^3), for store outputs named ``output_names`` and ``wires`` (store input
    index, loads index)."""
    import math

    a = _Aero()
    a.f0[:], a.c0[:] = model._f0, model._c0
    (a.CZa, a.Cma, a.CYb, a.Cnb, a.Clb, a.Cmq, a.Cnr, a.Clp) = (
        model._CZa, model._Cma, model._CYb, model._Cnb, model._Clb, model._Cmq, model._Cnr, model._Clp)
    a.S, a.d, a.dist, a.inv_dist, a.step = model._S, model._d, model._dist, model._inv_dist, int(model._step)
    a.V_cos, a.V_sin, a.rho = V * math.cos(alpha_A), V * math.sin(alpha_A), rho
    a.iy[:] = [list(output_names).index(n) for n in AERO_STATE]
    a.n_wire = len(wires)
    a.wire_u[:len(wires)] = [j for j, _ in wires]
    a.wire_l[:len(wires)] = [k for _, k in wires]
    return a


def c_loads(a: _Aero, y) -> list | None:
    """exchange.c aero_update on store outputs ``y`` (a sequence of floats): the loads, or None
    without the compiled library (for the tests)."""
    lib = _library()
    if lib is None:
        return None
    buf = (ctypes.c_double * len(y))(*y)
    lib.aero_update(ctypes.addressof(a), ctypes.addressof(buf))
    return a.L[:]


class _Exchange(ctypes.Structure):
    _fields_ = [("comp", ctypes.c_void_p), ("set_real", ctypes.c_void_p), ("set_der", ctypes.c_void_p),
                ("do_step", ctypes.c_void_p), ("get_real", ctypes.c_void_p), ("n_in", ctypes.c_size_t),
                ("vr_in", ctypes.c_void_p), ("u", ctypes.c_void_p), ("order", ctypes.c_void_p),
                ("du", ctypes.c_void_p), ("n_out", ctypes.c_size_t), ("vr_out", ctypes.c_void_p),
                ("y", ctypes.c_void_p), ("status", ctypes.c_int), ("rec", ctypes.c_void_p),
                ("rec_cap", ctypes.c_size_t), ("rec_n", ctypes.c_size_t), ("aero", ctypes.c_void_p)]


_LIB: list = []


def _library():
    if not _LIB:
        lib = cbuild.load("exchange", [SOURCE])
        if lib is not None:
            lib.exchange_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
            lib.exchange_step.restype = ctypes.c_int
            lib.aero_update.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
            lib.aero_update.restype = None
            lib.loop_steps.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int]
            lib.loop_steps.restype = ctypes.c_int
        _LIB.append(lib)
    return _LIB[0]


def _address(fn) -> int:
    return ctypes.cast(fn, ctypes.c_void_p).value


class Exchange:
    """A bound (instance, input port, output port); see the module docstring."""

    def __init__(self, inst, inputs, outputs, compiled: bool = True):
        # the instance weakly: it keeps its exchanges (FMUInstance.release_ports), and a dropped
        # instance must close at once, not at a later garbage collection (cosim/fmu.py)
        self.inst, self.inputs, self.outputs = weakref.proxy(inst), inputs, outputs
        self.record: "np.ndarray | None" = None  # see start_record
        self._rec_n = 0
        lib = _library() if compiled else None
        fn = inst._fn
        self.compiled = lib is not None and all(_address(fn[c]) for c in _CALLS)
        if not self.compiled:
            self.step = self._step_python
            return
        x = _Exchange()
        x.comp = inst._comp
        x.set_real, x.set_der, x.do_step, x.get_real = (_address(fn[c]) for c in _CALLS)
        if inputs is not None:
            x.n_in, x.vr_in, x.u = inputs.n, ctypes.addressof(inputs.vr), ctypes.addressof(inputs.values)
            x.order, x.du = ctypes.addressof(inputs._order), ctypes.addressof(inputs.derivs)
        x.n_out, x.vr_out, x.y = outputs.n, ctypes.addressof(outputs.vr), ctypes.addressof(outputs.values)
        self._x = x  # kept alive with the ports it points into
        self._addr = ctypes.addressof(x)
        self._call = lib.exchange_step
        self._y = outputs.values

    def detach(self) -> None:
        """What one release attached, gone (a kept exchange starting the next release is then a new
        one): no record, no loads in C, no status."""
        self.record, self._rec_n = None, 0
        self._aero = self._loads = None
        if self.compiled:
            x = self._x
            x.rec, x.rec_cap, x.rec_n, x.aero, x.status = None, 0, 0, None, 0

    def start_record(self, rows: int):
        """Keep the outputs of every step from now on, in the rows of ``self.record`` (rows x
        outputs, float64), the current outputs first; the compiled step copies them in C."""
        import numpy as np

        self.record = np.empty((rows, self.outputs.n))
        self.record[0] = self.outputs.read()
        self._rec_n = 1
        if self.compiled:
            self._x.rec, self._x.rec_cap, self._x.rec_n = self.record.ctypes.data, rows, 1
        return self.record

    def attach_aero(self, model, V: float, alpha_A: float, rho: float, wires) -> bool:
        """Compute the store's aerodynamic loads in C from now on (exchange.c aero_update): after
        every step from its new outputs, and into its inputs before the next (``wires``: (store
        input index, loads index) pairs; with ``set_inputs == 2`` their backward difference over
        the last step as derivatives).  ``model`` an AeroModel (physics/aero.py), V the aircraft's
        true airspeed m/s, alpha_A rad, rho kg/m^3.  The loads at the current outputs are computed
        now: ``loads()``.  False (nothing attached) without the compiled step, or for a model of
        another class: the master then computes them in Python."""
        from ..physics.aero import AeroModel

        if not self.compiled or type(model) is not AeroModel:
            return False
        a = aero_struct(model, V, alpha_A, rho, self.outputs.names, wires)
        self._aero = a
        self._x.aero = ctypes.addressof(a)
        self._loads = a.L
        _library().aero_update(ctypes.addressof(a), ctypes.addressof(self.outputs.values))
        return True

    def loads(self, _outputs=None) -> list:
        """The loads at the current outputs (AeroModel.LOADS_FIELDS), once attach_aero is on (the
        argument, the outputs, is ignored: the master calls it as it calls the Python loads)."""
        return self._loads[:]

    def step(self, t: float, h: float, set_inputs: int) -> list:
        """(replaced per instance by the compiled or the Python step)"""
        fail = self._call(self._addr, t, h, set_inputs)
        if fail:
            self._raise(fail)
        return self._y[:]

    def _raise(self, fail: int):
        names = self.outputs.names if fail == 4 else () if fail == 3 else self.inputs.names
        self.inst.raise_error(_CALLS[fail - 1], names, self._x.status)

    def _step_python(self, t: float, h: float, set_inputs: int) -> list:
        if set_inputs > 0 and self.inputs is not None:
            self.inputs.set()
            if set_inputs > 1:
                self.inputs.set_derivatives()
        self.inst.do_step(t, h)
        y = self.outputs.read()
        if self.record is not None and self._rec_n < len(self.record):
            self.record[self._rec_n] = y
            self._rec_n += 1
        return y

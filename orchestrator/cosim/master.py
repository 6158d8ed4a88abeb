"""The co-simulation master: one release, stepped from t = 0 to its end.

Per communication step t -> t + h, Gauss-Seidel with input extrapolation
(docs/DESIGN.md, "Coupling"; the connections are data, cosim/connections.py):

 1. read the store outputs at t; the aerodynamic loads at t from them (physics/aero.py;
    with gcc computed in C by the store's exchange at the end of its step, cosim/exchange.c,
    the same numbers);
 2. every observer sees the sample (clearance, history, blow-up guard:
    cosim/observers.py); the release ends at ``t_end_s`` or when an observer asks;
 3. ejector: the store's piston-point heights at t, with their rates as first input
    derivatives (it extrapolates them over the step), then it integrates to t + h; the
    mean piston force over the step is the increase of its impulse outputs divided by
    h, so the store receives exactly the impulse the ejector delivered;
 4. store: the mean piston forces held, the aerodynamic loads with their
    backward-difference slope as input derivatives (second-order hold); it integrates
    to t + h.

The step is ``steps.stroke_s`` while either piston pushes and ``steps.free_s`` once
both have stopped (after at least two steps, both piston forces exactly 0); a vented
ejector is not stepped again.

A campaign's release runs this loop in C (cosim/exchange.c loop_steps, several steps per call,
the observers handed the samples after each call; run_master says when); every other release
runs it here in Python, the reference.

Input derivatives are decided once, before the loop: an FMU that declares
``canInterpolateInputs`` but refuses fmi2SetRealInputDerivatives (pythonfmu 0.7.0
does) is reset, initialised again and given held inputs, and the release says so
in its notes.
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass, field

from ..core.frames import relative_wind_body
from .exchange import Loop
from .connections import (AERO_INPUTS, CONNECTIONS, EJECTOR_INPUTS, EJECTOR_OPTIONAL_OUTPUTS, EJECTOR_OUTPUTS,
                          MEAN_OVER_STEP, STORE_INPUTS, STORE_OUTPUTS, VALUE_WITH_DERIVATIVE)
from .fmu import FMUCallError
from .observers import BlowUpGuard, ClearanceObserver, ReleaseError, Stop, StoreOutputs
from .setup import ReleaseSetup

logger = logging.getLogger(__name__)

# The aerodynamic loads with aero switched off: no force, no moment, no coefficients.
ZERO_LOADS = (0.0,) * 6 + (math.nan,) * 8


@dataclass
class MasterOutcome:
    status: str  # "ok", or "failed" with the reason
    reason: str
    n_steps: int
    t_final_s: float
    impulse_Ns: float = 0.0  # impulse the pistons delivered to the store (sum of the mean-force transfers)
    stroking: bool = False  # a piston was still pushing when the release ended
    notes: list = field(default_factory=list)  # what the reader must know (a fallback taken)


def ejector_output_names(ejector) -> list[str]:
    """The ejector outputs the master reads: the contract's, and the optional ones it declares."""
    return list(EJECTOR_OUTPUTS) + [n for n in EJECTOR_OPTIONAL_OUTPUTS if n in ejector.vr]


@dataclass(frozen=True)
class _Wiring:
    """CONNECTIONS resolved to port indices once per release."""

    ejector_in: tuple  # per ejector input: (its index, store output index of the value, of its rate)
    pistons: tuple  # per piston input of the store: (its index, store input index, ejector output index of the impulse)
    aero: tuple  # per aerodynamic input of the store: (store input index, loads index)


@functools.lru_cache(maxsize=8)
def _wire(ejector_outputs: tuple) -> _Wiring:
    ej_in, pistons, aero = [], [], []
    for c in CONNECTIONS:
        if c.target_fmu == "ejector" and c.transfer == VALUE_WITH_DERIVATIVE:
            i = EJECTOR_INPUTS.index(c.target_variable)
            ej_in.append((i, STORE_OUTPUTS.index(c.source_variable), STORE_OUTPUTS.index(c.rate.split(".", 1)[1])))
        elif c.target_fmu == "store" and c.transfer == MEAN_OVER_STEP:
            pistons.append((len(pistons), STORE_INPUTS.index(c.target_variable),
                            ejector_outputs.index(c.source_variable)))
        elif c.source_fmu == "master":
            aero.append((STORE_INPUTS.index(c.target_variable), AERO_INPUTS.index(c.target_variable)))
    return _Wiring(tuple(sorted(ej_in)), tuple(pistons), tuple(aero))


@dataclass
class _Ports:
    """The prebuilt ports of one release and what the loop needs to know about the FMUs."""

    so: object  # store outputs
    si: object  # store inputs
    ei: object  # ejector inputs
    eo: object  # ejector outputs
    wiring: _Wiring
    has_w: bool
    i_F_fwd: int
    i_F_aft: int
    st_interp: bool
    ej_interp: bool
    n_ej_out: int
    store_exchange: object = None  # cosim/exchange.Exchange(store, si, so)
    ejector_exchange: object = None  # cosim/exchange.Exchange(ejector, ei, eo)


def takes_input_derivatives(fmu, port, parameters: dict, notes: list) -> bool:
    """Whether ``fmu`` receives first input derivatives on ``port`` in this release.

    Declared (canInterpolateInputs) and accepted: the first release of an instance
    sets zero derivatives (a held input) once after initialisation; an FMU that
    refuses is reset and initialised again (its failed call may have left it in its
    error state) and gets held inputs from then on, with a note.  The answer is kept
    on the instance, so later releases make no extra call.
    """
    if not fmu.md.coSimulation.canInterpolateInputs:
        return False
    if fmu.input_derivatives_refused is None:
        try:
            port.set_derivatives()
            fmu.input_derivatives_refused = ""
        except FMUCallError as err:
            fmu.input_derivatives_refused = str(err)
            fmu.reset()
            fmu.setup(parameters)
    if fmu.input_derivatives_refused:
        notes.append(f"{fmu.path.name} ({fmu.role}) declares canInterpolateInputs but refused "
                     f"fmi2SetRealInputDerivatives, so its inputs were held over each step ({fmu.input_derivatives_refused})")
        return False
    return True


def _open(S, E, setup: ReleaseSetup, notes: list) -> _Ports:
    """Reset both FMUs, set their parameters, initialise them and build the ports."""
    S.reset()
    E.reset()
    S.setup(setup.store_parameters)
    E.setup(setup.ejector_parameters)
    ej_names = ejector_output_names(E)
    si, so, store_exchange = S.release_ports(STORE_INPUTS, STORE_OUTPUTS)  # kept per instance, as new
    ei, eo, ejector_exchange = E.release_ports(EJECTOR_INPUTS, ej_names)
    return _Ports(so=so, si=si, ei=ei, eo=eo, wiring=_wire(tuple(ej_names)),
                  has_w=len(ej_names) > len(EJECTOR_OUTPUTS), i_F_fwd=ej_names.index("F_fwd"),
                  i_F_aft=ej_names.index("F_aft"),
                  st_interp=takes_input_derivatives(S, si, setup.store_parameters, notes),
                  ej_interp=takes_input_derivatives(E, ei, setup.ejector_parameters, notes), n_ej_out=len(ej_names),
                  store_exchange=store_exchange, ejector_exchange=ejector_exchange)


def run_master(store, ejector, setup: ReleaseSetup, observers) -> MasterOutcome:
    """Step one release (see the module docstring).  ``store``, ``ejector``: FMUInstance
    objects; they are reset and set up here.  An FMU error or a refusal by an observer
    ends the release with status "failed" and its reason; it is not raised.

    The loop runs in C for the common release (both exchanges compiled, the loads computed in
    C or none, the observers the clearance observer and the blow-up guard: _run_chunked); any
    other release, a time history among them, runs the Python loop (_run_python), the
    reference: the tests compare the two to the last bit."""
    notes: list = []
    P = _open(store, ejector, setup, notes)
    s = _start_record(P, setup, observers)
    try:
        loads_at, aero_wires = _loads_source(P, setup, P.wiring.aero)
    except Exception as exc:  # as inside the loop: recorded, not raised
        return MasterOutcome("failed", f"{type(exc).__name__}: {exc}", 0, 0.0, 0.0, True, notes)
    try:
        loop = _compiled_loop(P, setup, observers, aero_wires)
    except Exception as exc:  # the compiled loop could not be set up: the Python loop runs the release
        logger.debug(f"the compiled step loop was not set up ({type(exc).__name__}: {exc}); the Python loop runs")
        loop = None
    if loop is not None:
        return MasterOutcome(*_run_chunked(P, setup, observers, loop, s), notes)
    return MasterOutcome(*_run_python(P, setup, observers, s, loads_at, aero_wires), notes)


def _run_python(P: _Ports, setup: ReleaseSetup, observers, s, loads_at, aero_wires) -> tuple:
    """The step loop (the module docstring): (status, reason, steps, end time, impulse delivered,
    still stroking)."""
    ej_wires, piston_wires = P.wiring.ejector_in, P.wiring.pistons
    ej_values, ej_derivs, st_values, st_derivs = P.ei.values, P.ei.derivs, P.si.values, P.si.derivs
    store_step, ejector_step = P.store_exchange.step, P.ejector_exchange.step
    ejector_on = setup.ejector_on
    h_stroke, h_free, t_end = setup.steps.stroke_s, setup.steps.free_s, setup.steps.t_end_s
    ej_mode = 2 if P.ej_interp else 1  # exchange: set the inputs, and their derivatives too
    samplers = [ob.sample for ob in observers]
    times = [0.0]  # of every sample: an observer may end the release at an earlier one (observers.Stop)
    t, h, prev_h, stroking, prev_loads = 0.0, h_stroke, h_stroke, True, None
    impulse_prev = [0.0] * len(piston_wires)
    forces = [0.0] * len(piston_wires)
    zero_ej = (0.0,) * P.n_ej_out
    status, reason, n_steps = "ok", "", 0
    try:
        e = P.eo.read() if ejector_on else zero_ej  # an FMU error here too is the release's reason, not raised
        while True:
            # 1. aerodynamic loads at t
            L = loads_at(s)
            # 2. observers, then the end of the release
            asked = None
            for sample in samplers:
                why = sample(t, s, e, L, stroking)
                if why and not asked:
                    asked = why
            at_end = t >= t_end - 1e-12
            if at_end:
                asked = asked or _finish(observers)
            if asked:
                reason, t, n_steps = _stop(asked, observers, times, n_steps)
                break
            if at_end:
                break
            h = min(h, t_end - t)
            # 3. ejector over [t, t + h]: the piston points' heights in, the impulses out
            if stroking:
                for i, src, rate in ej_wires:
                    ej_values[i] = s[src]
                    ej_derivs[i] = s[rate]
                e = ejector_step(t, h, ej_mode)
                if not ejector_on:
                    e = zero_ej
                for i, _, k in piston_wires:
                    forces[i] = (e[k] - impulse_prev[i]) / h
                    impulse_prev[i] = e[k]
            # 4. store over [t, t + h]: loads at t (and their rate over the last step: in C, or by the
            # wires left here), mean piston forces
            for j, k in aero_wires:
                st_values[j] = L[k]
            for i, j, _ in piston_wires:
                st_values[j] = forces[i]
            mode = 1
            if prev_loads is not None and P.st_interp:
                inv = 1.0 / prev_h
                for j, k in aero_wires:
                    st_derivs[j] = (L[k] - prev_loads[k]) * inv
                mode = 2
            prev_loads, prev_h = L, h
            s = StoreOutputs._make(store_step(t, h, mode))
            t += h
            n_steps += 1
            times.append(t)
            # (steps 3 and 4 and this test are mirrored in cosim/exchange.c loop_steps: change both)
            if stroking and t > 2 * h_stroke and _vented(e, forces, P):
                stroking = False  # both pistons vented: the ejector delivers nothing more
                h = h_free
                forces = [0.0] * len(piston_wires)
                e = (*e[:2], 0.0, 0.0) + ((math.nan,) if P.has_w else ())
    except Exception as exc:  # FMU error or blow-up: recorded, not raised, for campaigns
        status = "failed"
        reason = f"{type(exc).__name__}: {exc}"
    return status, reason, n_steps, t, float(sum(impulse_prev)), stroking


def _compiled_loop(P: _Ports, setup: ReleaseSetup, observers, aero_wires):
    """exchange.Loop set up for this release, or None when the release needs the Python loop
    (see run_master)."""
    if not (len(observers) == 2 and type(observers[0]) is ClearanceObserver and type(observers[1]) is BlowUpGuard
            and P.store_exchange.compiled and P.ejector_exchange.compiled
            and (setup.aero is None or not aero_wires)  # the loads in C, or none (inputs left at 0)
            and len(P.wiring.ejector_in) <= 4 and len(P.wiring.pistons) <= 4):
        return None
    L = Loop()
    w = P.wiring
    L.n_ej_in = len(w.ejector_in)
    for n, (i, src, rate) in enumerate(w.ejector_in):
        L.ej_u[n], L.ej_src[n], L.ej_rate[n] = i, src, rate
    L.n_pist = len(w.pistons)
    for n, (i, j, k) in enumerate(w.pistons):
        assert i == n  # forces[i] of the Python loop
        L.pist_u[n], L.pist_imp[n] = j, k
    L.i_F_fwd, L.i_F_aft = P.i_F_fwd, P.i_F_aft
    L.iy_X, L.iy_Y, L.iy_Z = (STORE_OUTPUTS.index(n) for n in ("X", "Y", "Z"))
    L.h = L.h_stroke = setup.steps.stroke_s
    L.h_free, L.t_end, L.t = setup.steps.free_s, setup.steps.t_end_s, 0.0
    L.ejector_on, L.ej_mode, L.st_interp = int(setup.ejector_on), 2 if P.ej_interp else 1, int(P.st_interp)
    L.start(P.store_exchange, P.ejector_exchange, _max_samples(setup) + 1)
    return L


def _run_chunked(P: _Ports, setup: ReleaseSetup, observers, L, s) -> tuple:
    """_run_python's loop stepped in C (exchange.c loop_steps), several steps per call: the
    clearance observer is handed the samples in order and checks its stop rule at the same
    samples as in the Python loop; a chunk ends where that check falls, at the vent, or at
    t_end, so no step is taken past a stop; the blow-up guard's test is made in C after each
    step (and here on sample 0).  Same return as _run_python."""
    clearance, guard = observers
    t_end = setup.steps.t_end_s
    status, reason = "ok", ""
    try:
        n = clearance.sample_many([0.0], [1])[1]  # n: samples handed to the observers
        guard.sample(0.0, s, None, None, True)
        while True:
            m = L.n_steps + 1
            asked, used = clearance.sample_many(L.time_buf[n:m], L.stroke_buf[n:m])
            n += used
            if L.blowup and n == m:  # the guard, after the clearance observer, at the last sample
                raise ReleaseError(f"numerical blow-up at t = {L.time_buf[m - 1]:.4f} s")
            at_end = L.time_buf[n - 1] >= t_end - 1e-12
            if at_end and not asked:
                asked = _finish(observers)
            if asked:
                reason, t, k = _stop(asked, observers, L.time_buf[:m], n - 1)
                return status, reason, k, t, float(sum(L.impulse_prev[:L.n_pist])), bool(L.stroking)
            if at_end:
                break
            if L.fail:
                exchange = P.ejector_exchange if L.fail == 1 else P.store_exchange
                exchange._raise(L.fail_code)
            if L.stroking:
                taken = L.steps(1 << 30, True)
            else:
                taken = L.steps(max(1, clearance.samples_to_next_check()), False)
            if not taken and not L.fail:
                raise ReleaseError(f"the compiled step loop stopped at t = {L.t:.4f} s before t_end")
    except Exception as exc:  # FMU error or blow-up: recorded, not raised, for campaigns
        status = "failed"
        reason = f"{type(exc).__name__}: {exc}"
    k = max(clearance.n_samples - 1, 0)  # the sample the release failed at, as in the Python loop
    return status, reason, k, L.time_buf[k], float(sum(L.impulse_prev[:L.n_pist])), bool(L.stroking)


def _loads_source(P: _Ports, setup: ReleaseSetup, wires: tuple):
    """(the loads at a sample: a function of the store outputs, the aerodynamic wires the loop
    still sets).  Computed in C inside the store's exchange where it can (cosim/exchange.c: the
    loop then sets no aerodynamic input); else here from physics/aero.py; zero without aero."""
    aero = setup.aero
    if aero is None:
        return (lambda s: ZERO_LOADS), wires
    V, alpha_A, rho = setup.true_airspeed_mps, setup.alpha_A_rad, setup.atmosphere.density
    if P.store_exchange.attach_aero(aero, V, alpha_A, rho, wires):
        return P.store_exchange.loads, ()

    def loads_at(s):
        u, v, w = relative_wind_body((s.vX, s.vY, s.vZ), (s.q0, s.q1, s.q2, s.q3), V, alpha_A)
        return aero.loads(s.Z, u, v, w, s.p, s.q, s.r, rho)

    return loads_at, wires


def _start_record(P: _Ports, setup: ReleaseSetup, observers) -> StoreOutputs:
    """The store outputs go into one array, sample by sample, as the exchange reads them; the
    observers get it.  Returns the first sample (t = 0)."""
    record = P.store_exchange.start_record(_max_samples(setup) + 1)
    for ob in observers:
        ob.start(record)
    return StoreOutputs._make(record[0].tolist())


def _max_samples(setup: ReleaseSetup) -> int:
    """The most communication steps a release can take (every step at the shorter step size)."""
    return int(math.ceil(setup.steps.t_end_s / min(setup.steps.stroke_s, setup.steps.free_s))) + 2


def _vented(e, forces, P) -> bool:
    """Both piston forces exactly 0 at the end of the step, and no force transferred over it."""
    return e[P.i_F_fwd] == 0.0 and e[P.i_F_aft] == 0.0 and not any(forces)


def _finish(observers):
    for ob in observers:
        why = ob.finish()
        if why:
            return why
    return None


def _stop(asked, observers, times, n_steps) -> tuple[str, float, int]:
    """(reason, end time, steps) of a release an observer ends; samples after it are dropped."""
    if isinstance(asked, Stop) and asked.sample < n_steps:
        for ob in observers:
            ob.truncate(asked.sample + 1)
        return asked.reason, times[asked.sample], asked.sample
    return (asked.reason if isinstance(asked, Stop) else asked), times[n_steps], n_steps

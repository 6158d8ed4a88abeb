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

Input derivatives are decided once, before the loop: an FMU that declares
``canInterpolateInputs`` but refuses fmi2SetRealInputDerivatives (pythonfmu 0.7.0
does) is reset, initialised again and given held inputs, and the release says so
in its notes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..core.frames import relative_wind_body
from .connections import (AERO_INPUTS, CONNECTIONS, EJECTOR_INPUTS, EJECTOR_OPTIONAL_OUTPUTS, EJECTOR_OUTPUTS,
                          MEAN_OVER_STEP, STORE_INPUTS, STORE_OUTPUTS, VALUE_WITH_DERIVATIVE)
from .fmu import FMUCallError
from .observers import Stop, StoreOutputs
from .setup import ReleaseSetup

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


def _wire(ejector_outputs: list[str]) -> _Wiring:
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
    si, ei = S.port(list(STORE_INPUTS)), E.port(list(EJECTOR_INPUTS))
    so, eo = S.port(list(STORE_OUTPUTS)), E.port(ej_names)
    return _Ports(so=so, si=si, ei=ei, eo=eo, wiring=_wire(ej_names), has_w=len(ej_names) > len(EJECTOR_OUTPUTS),
                  i_F_fwd=ej_names.index("F_fwd"), i_F_aft=ej_names.index("F_aft"),
                  st_interp=takes_input_derivatives(S, si, setup.store_parameters, notes),
                  ej_interp=takes_input_derivatives(E, ei, setup.ejector_parameters, notes), n_ej_out=len(ej_names),
                  store_exchange=S.exchange(si, so), ejector_exchange=E.exchange(ei, eo))


def run_master(store, ejector, setup: ReleaseSetup, observers) -> MasterOutcome:
    """Step one release (see the module docstring).  ``store``, ``ejector``: FMUInstance
    objects; they are reset and set up here.  An FMU error or a refusal by an observer
    ends the release with status "failed" and its reason; it is not raised."""
    notes: list = []
    P = _open(store, ejector, setup, notes)
    ej_wires, piston_wires, aero_wires = P.wiring.ejector_in, P.wiring.pistons, P.wiring.aero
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
    s = _start_record(P, setup, observers)
    e = P.eo.read() if ejector_on else zero_ej
    status, reason, n_steps = "ok", "", 0
    try:
        loads_at, aero_wires = _loads_source(P, setup, aero_wires)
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
            if stroking and t > 2 * h_stroke and _vented(e, forces, P):
                stroking = False  # both pistons vented: the ejector delivers nothing more
                h = h_free
                forces = [0.0] * len(piston_wires)
                e = (*e[:2], 0.0, 0.0) + ((math.nan,) if P.has_w else ())
    except Exception as exc:  # FMU error or blow-up: recorded, not raised, for campaigns
        status = "failed"
        reason = f"{type(exc).__name__}: {exc}"
    return MasterOutcome(status, reason, n_steps, t, float(sum(impulse_prev)), stroking, notes)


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

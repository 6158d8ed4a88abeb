"""What watches a release without changing it: clearance, the time history, the blow-up guard.

The master (cosim/master.py) only steps the FMUs and transfers signals; at every
communication point it hands each observer the sample, the way libcosim separates
its step algorithm from its observers.  An observer never feeds back into the
dynamics; it may ask the master to stop (returning a reason) or refuse the release
(raising ``ReleaseError``).

A sample is: time t (s); the store outputs as ``StoreOutputs`` (names of
cosim/connections.STORE_OUTPUTS; frame A, m, m/s, quaternion b -> F, body rates in
rad/s, Euler angles in rad); the ejector outputs (impulses in N s, piston forces in
N, wing deflection in m when the FMU has one); the aerodynamic loads and
coefficients (physics/aero.LOADS_FIELDS); and whether a piston is still pushing.
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from ..core.errors import SimulationError
from ..core.units import DEG_PER_RAD
from ..geometry.clearance import ClearanceModel
from ..geometry.sweep import TrajectorySweep
from .connections import STORE_OUTPUTS

StoreOutputs = namedtuple("StoreOutputs", STORE_OUTPUTS)

# Time-history columns (SI; angles in deg for reading, rates in deg/s).
HISTORY_COLUMNS = (
    ["t", "X", "Y", "Z", "roll_deg", "pitch_deg", "yaw_deg", "p_dps", "q_dps", "r_dps",
     "vX", "vY", "vZ", "q0", "q1", "q2", "q3",
     "alpha_S_deg", "beta_S_deg", "CX", "CY", "CZ", "Cl", "Cm", "Cn",
     "F_fwd", "F_aft", "impulse", "wing_deflection"]
)


class ReleaseError(SimulationError):
    """A release that could not be completed (FMU error, numerical blow-up)."""


class Observer:
    """Base observer: sees every sample, asks for nothing.

    ``sample`` returns None, a reason (str) to end the release at this sample, or a ``Stop`` to end
    it at an earlier one; ``finish`` is called once the loop has ended and may return a ``Stop``
    too; ``truncate(n)`` drops every sample after the first n (the release ended earlier)."""

    def start(self, record) -> None:
        """Called once before the first sample: ``record`` is the (rows, STORE_OUTPUTS) float array
        into which the master writes the store outputs of every sample (row k: sample k), kept
        for observers that read the poses in bulk rather than one sample at a time."""

    def sample(self, t: float, s: StoreOutputs, e, loads, stroking: bool):
        """Called at every communication point."""
        return None

    def finish(self):
        return None

    def truncate(self, n: int) -> None:
        pass


@dataclass(frozen=True)
class Stop:
    """An observer's request to end the release at an earlier sample than the current one."""

    reason: str
    sample: int  # index of the last sample of the release (sample 0 is t = 0)


class ClearanceObserver(Observer):
    """The store's pose at every sample, and the stop once the store is certifiably clear of every
    part by ``clear_distance_m`` after the stroke; the distances themselves are computed from the
    poses afterwards, all at once (geometry/sweep.py, cosim/summary.py): clearance feeds nothing
    back into the dynamics, so it need not run in the step loop.

    The stop rule is checked every ``CHECK_EVERY`` samples over the samples since the last check
    (one compiled call for all of them): the release ends at the first sample after the stroke
    whose certified lower bound to every part exceeds the clear distance, whichever check finds
    it, and the master drops the samples it made beyond that one.
    """

    CHECK_EVERY = 16

    def __init__(self, model: ClearanceModel, exact_within_m: float, clear_distance_m: float):
        self.model = model
        self.part_names = list(model.part_names)
        self.exact_within_m = exact_within_m
        self.clear_distance_m = clear_distance_m
        self._sweep = TrajectorySweep(model)
        self._fed = 0  # samples handed to the sweep
        self._record = None  # the master's record of the store outputs (start)
        self._n = 0  # samples seen
        self.times: list[float] = []
        self.stroking: list[bool] = []
        self.cleared = False  # the store got clear of every part by clear_distance_m after the stroke
        self._checked = 0

    def start(self, record) -> None:
        self._record = record

    def sample(self, t, s, e, loads, stroking):
        # the same rule in sample_many (the compiled loop's samples): change both
        self.times.append(t)
        self.stroking.append(stroking)
        self._n += 1
        if stroking or self._n - self._checked < self.CHECK_EVERY:
            return None
        return self.check_stop()

    def sample_many(self, times, stroking) -> tuple:
        """``sample`` for several samples in order (the master's compiled loop, cosim/master.py
        _run_chunked): (what the first sample that asks for something asked, the samples taken,
        that one included), or (None, all of them).  The stop rule is checked at exactly the
        samples ``sample`` would check it at."""
        for i, (t, f) in enumerate(zip(times, stroking)):
            f = bool(f)
            self.times.append(t)
            self.stroking.append(f)
            self._n += 1
            if f or self._n - self._checked < self.CHECK_EVERY:
                continue
            why = self.check_stop()
            if why:
                return why, i + 1
        return None, len(times)

    @property
    def n_samples(self) -> int:
        return self._n

    def samples_to_next_check(self) -> int:
        """Samples after the stroke until the stop rule is checked next (at least 1)."""
        return max(1, self._checked + self.CHECK_EVERY - self._n)

    @property
    def sweep(self) -> TrajectorySweep:
        """The sweep of every sample so far (geometry/sweep.py)."""
        self._feed()
        return self._sweep

    def _feed(self) -> None:
        if self._fed < self._n:
            S = self._record[self._fed:self._n]  # (new samples, store outputs): a view, no copy
            self._sweep.extend(S[:, _Q], S[:, _R])
            self._fed = self._n

    @property
    def poses(self) -> "Poses":
        """Per sample: (t, X, Y, Z, vX, vY, vZ, q0, q1, q2, q3, p, q, r)."""
        return Poses(self.times, self._record[:self._n])

    def check_stop(self):
        """Stop at the first unchecked sample after the stroke that is clear of every part, if any."""
        first = self._checked
        self._feed()
        P = self._sweep.part_bounds_since(first)
        self._checked = self._n
        clear = P.min(axis=1) > self.clear_distance_m
        for i in np.flatnonzero(clear).tolist():
            if not self.stroking[first + i]:
                self.cleared = True
                return Stop(f"clear of every part by {self.clear_distance_m} m", first + i)
        return None

    def finish(self):
        """The end of the release: the stop rule on the samples not yet checked."""
        return self.check_stop() if self._checked < self._n else None

    def truncate(self, n: int) -> None:
        self._feed()
        del self.times[n:], self.stroking[n:]
        self._sweep.truncate(n)
        self._n = min(self._n, n)
        self._checked = min(self._checked, n)
        self._fed = self._n


_Q = slice(STORE_OUTPUTS.index("q0"), STORE_OUTPUTS.index("q3") + 1)
_R = slice(STORE_OUTPUTS.index("X"), STORE_OUTPUTS.index("Z") + 1)
assert _Q.stop - _Q.start == 4 and _R.stop - _R.start == 3


class Poses:
    """The samples of a ClearanceObserver as pose tuples, made when asked for."""

    FIELDS = ("X", "Y", "Z", "vX", "vY", "vZ", "q0", "q1", "q2", "q3", "p", "q", "r")

    def __init__(self, times, record):
        self._times, self._record = times, record

    def __len__(self) -> int:
        return len(self._times)

    def __getitem__(self, k: int) -> tuple:
        return (self._times[k], *self._record[k, :13].tolist())


assert STORE_OUTPUTS[:13] == Poses.FIELDS  # the tuple layout above


class HistoryRecorder(Observer):
    """The time history, one row per sample (``HISTORY_COLUMNS``)."""

    def __init__(self, has_wing_output: bool):
        self.has_w = has_wing_output
        self.rows: list[tuple] = []

    def truncate(self, n: int) -> None:
        del self.rows[n:]

    def sample(self, t, s, e, loads, stroking):
        deg = DEG_PER_RAD
        L = loads
        self.rows.append((t, s.X, s.Y, s.Z, s.phi * deg, s.theta * deg, s.psi * deg, s.p * deg, s.q * deg,
                          s.r * deg, s.vX, s.vY, s.vZ, s.q0, s.q1, s.q2, s.q3, L[6] * deg, L[7] * deg, *L[8:14],
                          e[2], e[3], e[0] + e[1], e[4] if self.has_w else math.nan))
        return None


class BlowUpGuard(Observer):
    """Refuses a release whose state is no longer finite or has left any sensible range (10 km)."""

    def sample(self, t, s, e, loads, stroking):
        # mirrored in cosim/exchange.c loop_steps (the compiled loop tests every sample it makes): change both
        if not (math.isfinite(s.X) and math.isfinite(s.Z) and abs(s.X) + abs(s.Y) + abs(s.Z) < 1e4):
            raise ReleaseError(f"numerical blow-up at t = {t:.4f} s")
        return None

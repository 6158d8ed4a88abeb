"""Clearance between communication steps: the store's pose interpolated in time, and the
minimum distance refined on it, so that d_min does not miss a minimum that falls between
two samples.

Frames and units as in ``clearance.py``: frame A, metres, seconds; attitude as the
quaternion b -> F (core/frames.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..core.lazy import defer_numpy_unused

defer_numpy_unused()  # before the first scipy import (core/lazy.py says why)

from scipy.optimize import minimize_scalar  # noqa: E402

from ..core.frames import body_to_aircraft_dcm  # noqa: E402
from .clearance import ClearanceModel, ClearanceResult  # noqa: E402

# --------------------------------------------------------------------------------------
# Between communication steps
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StoreState:
    """Store state at one communication step, as the 6DOF model reports it.

    t (s); r_A: CG position in A (m); v_A: CG velocity relative to A, in A
    (m/s); q: attitude quaternion b -> F, scalar first; omega_b: body rates
    (p, q, r) relative to A, in b (rad/s).
    """

    t: float
    r_A: np.ndarray
    v_A: np.ndarray
    q: np.ndarray
    omega_b: np.ndarray

    @classmethod
    def make(cls, t, r_A, v_A, q, omega_b=(0.0, 0.0, 0.0)) -> "StoreState":
        return cls(float(t), np.asarray(r_A, float), np.asarray(v_A, float), np.asarray(q, float), np.asarray(omega_b, float))


def slerp(q0: Sequence[float], q1: Sequence[float], tau: float) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions (shortest arc), tau in [0, 1]."""
    q0 = np.asarray(q0, float)
    q1 = np.asarray(q1, float)
    c = float(np.dot(q0, q1))
    if c < 0.0:  # q and -q are the same attitude: take the short way
        q1 = -q1
        c = -c
    if c > 0.9995:  # nearly equal: linear, then normalise (slerp's sin ratio is 0/0 here)
        q = q0 + tau * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = math.acos(min(1.0, c))
    s = math.sin(theta)
    return (math.sin((1.0 - tau) * theta) / s) * q0 + (math.sin(tau * theta) / s) * q1


def interpolate_pose(s0: StoreState, s1: StoreState, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Store pose (R_A_b, r_A) at time t between two steps.

    Position: cubic Hermite from the end positions and velocities (frame A is
    treated as inertial, so v_A = dr_A/dt).  Attitude: slerp of the quaternions
    (the angular rates are not used; over one communication step the rotation
    is small and nearly uniform).
    """
    h = s1.t - s0.t
    if h <= 0:
        raise ValueError(f"steps must advance in time: t0={s0.t}, t1={s1.t}")
    tau = (t - s0.t) / h
    tau2 = tau * tau
    tau3 = tau2 * tau
    h00 = 2 * tau3 - 3 * tau2 + 1
    h10 = tau3 - 2 * tau2 + tau
    h01 = -2 * tau3 + 3 * tau2
    h11 = tau3 - tau2
    r = h00 * s0.r_A + (h10 * h) * s0.v_A + h01 * s1.r_A + (h11 * h) * s1.v_A
    return body_to_aircraft_dcm(slerp(s0.q, s1.q, tau)), r


@dataclass(frozen=True)
class MinimumOnInterval:
    """Smallest distance found on [t0, t1]: at time t, to ``part`` (None = any part)."""

    t: float
    distance: float
    part: str | None
    result: ClearanceResult


def minimum_on_interval(
    model: ClearanceModel,
    pose: Callable[[float], tuple[np.ndarray, np.ndarray]],
    t0: float,
    t1: float,
    part: str | None = None,
    samples: int = 3,
    xatol: float | None = None,
    part_only: bool = False,
    first: int | None = None,
    at_rest_start: bool = False,
) -> MinimumOnInterval:
    """Minimise the clearance over [t0, t1] for a pose function of time.

    ``pose(t)`` returns (R_A_b, r_A).  The objective is the distance to
    ``part``, or the smallest over all parts when None.  The interval is
    sampled at the ends and ``samples`` interior points; bounded Brent
    (scipy ``minimize_scalar``) then searches between the neighbours of the
    best sample, so a minimum strictly inside the interval is found even when
    both ends are larger.  ``xatol`` defaults to 1e-4 of the interval.  ``at_rest_start``: t0
    is the release, the store at rest relative to the aircraft; when the smallest sample is t0
    and the distance grows over the first ``xatol``, t0 is the answer.

    ``part_only``: with a part, compute that part's distance alone (ClearanceModel.part_distance:
    the same value, the other parts left out); the result is then its PairDistance; ``first``: the
    pair to try first at every time (the closest one at a sample).
    """
    j = None if part is None else model.part_names.index(part)

    def clearance(t: float) -> tuple[float, ClearanceResult]:
        if part_only and j is not None:
            at = model.part_distance(*pose(t), j, first)
            return at.distance, at
        res = model.evaluate(*pose(t))
        return (res.min_distance if j is None else res.distances[j]), res

    ts = np.linspace(t0, t1, samples + 2)
    evals = [clearance(float(t)) for t in ts]
    i_best = min(range(len(ts)), key=lambda i: evals[i][0])
    best_t, (best_d, best_res) = float(ts[i_best]), evals[i_best]
    lo = float(ts[max(i_best - 1, 0)])
    hi = float(ts[min(i_best + 1, len(ts) - 1)])
    xatol = xatol if xatol is not None else 1e-4 * (t1 - t0)
    if at_rest_start and i_best == 0:
        # the smallest sample is the start, where the store is at rest in its carriage (its
        # distance does not change to first order): the distance one Brent tolerance later tells
        # whether it falls.  Growing there, bounded Brent would only close in on the start in
        # ~16 evaluations and keep its value; falling, it searches as before.
        if clearance(best_t + xatol)[0] >= best_d:
            return MinimumOnInterval(best_t, best_d, part, best_res)
    opt = minimize_scalar(
        lambda t: clearance(t)[0],
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": xatol},
    )
    if opt.fun < best_d:
        best_t = float(opt.x)
        best_d, best_res = clearance(best_t)
    return MinimumOnInterval(best_t, best_d, part, best_res)


def refine_minimum_between(
    model: ClearanceModel, s0: StoreState, s1: StoreState, part: str | None = None, **kw
) -> MinimumOnInterval:
    """``minimum_on_interval`` on the interpolated motion between two steps."""
    return minimum_on_interval(model, lambda t: interpolate_pose(s0, s1, t), s0.t, s1.t, part=part, **kw)


def minimum_around_sample(
    model: ClearanceModel, s_prev: StoreState, s_k: StoreState, s_next: StoreState, j: int, d_k: float,
    first: int | None = None,
) -> MinimumOnInterval | None:
    """Part j's minimum on the motion through three samples whose middle one is the closest,
    d_k its certified distance there, the interpolated pose piecewise on the two steps.

    The pose between samples is interpolated step by step (cubic Hermite position, slerp
    attitude), so the position's acceleration and the attitude's rate jump at t_k: the distance
    can dip on both sides of t_k, a local minimum each (seen on the SPICE campaign: one Brent search over (t_prev, t_k, t_next)
    found the shallower one and missed d_min by up to 3.6e-4 in).  Each side is searched on
    its own: the distance one thousandth of a step from t_k tells whether that side falls from
    t_k; a side that falls is a bracket (t_k, probe, its end) for Brent's method (scipy); the
    smaller of the sides' minima is the answer, t_k's when neither falls.  t_k's distance is not
    recomputed.  None when the samples do not bracket (a tie with a neighbour, or a contact,
    d_k <= 0): ``minimum_on_interval`` on each side then.
    """
    if d_k <= 0.0:
        return None
    t_k = s_k.t
    known: dict[float, tuple[float, object]] = {t_k: (d_k, None)}

    def distance(t: float) -> float:
        t = float(t)
        if t not in known:
            pose = interpolate_pose(s_prev, s_k, t) if t <= t_k else interpolate_pose(s_k, s_next, t)
            at = model.part_distance(*pose, j, first)
            known[t] = (at.distance, at)
        return known[t][0]

    if not (distance(s_prev.t) > d_k and distance(s_next.t) > d_k):
        return None
    step = min(t_k - s_prev.t, s_next.t - t_k)
    # relative tolerance on t: 1e-4 of a step (the minimum is flat there: far below 1e-9 m)
    xtol = 1e-4 * step / max(abs(t_k), 1e-12)
    t_best, d_best = t_k, d_k
    for lo, probe, hi in ((s_prev.t, t_k - 1e-3 * step, t_k), (t_k, t_k + 1e-3 * step, s_next.t)):
        if not distance(probe) < d_k:
            continue  # this side rises from t_k
        opt = minimize_scalar(distance, bracket=(lo, probe, hi), method="brent", options={"xtol": xtol})
        t = float(opt.x)
        if lo <= t <= hi and distance(t) < d_best:
            t_best, d_best = t, distance(t)
    if t_best == t_k:
        return MinimumOnInterval(t_k, d_k, model.part_names[j], None)
    return MinimumOnInterval(t_best, d_best, model.part_names[j], known[t_best][1])


def _distance_rate(res: ClearanceResult, j: int, state: StoreState, R_A_b: np.ndarray) -> float:
    """d(distance)/dt for part j (m/s): the store witness point's velocity along the separation direction."""
    ps = res.witness_store[j]
    pa = res.witness_part[j]
    sep = ps - pa
    n = float(np.linalg.norm(sep))
    if n <= 0.0 or res.distances[j] <= 0.0:
        return 0.0
    omega_A = R_A_b @ state.omega_b
    v_point = state.v_A + np.cross(omega_A, ps - state.r_A)
    return float(np.dot(sep, v_point)) / n


class TrajectoryClearance:
    """Running minimum distance per part along a trajectory, refined between steps.

    Feed the store state at every communication step with ``add``.  For each
    part, the interval since the previous step is refined with
    ``refine_minimum_between`` when a cubic fitted to the distances and their
    rates at both ends dips more than ``tolerance`` (m) below the smaller end
    *and* a speed bound says the interval could hold a new minimum for that
    part.  The speed bound uses the end-point speeds times ``speed_margin``.
    """

    def __init__(self, model: ClearanceModel, tolerance: float = 1e-5, speed_margin: float = 1.25, refine: bool = True):
        self.model = model
        self.tolerance = tolerance
        self.speed_margin = speed_margin
        self.refine = refine
        n = len(model.part_names)
        self.min_distance = [math.inf] * n
        self.min_time = [math.nan] * n
        self.min_result: list[ClearanceResult | None] = [None] * n
        self.refinements = 0
        self._prev: tuple[StoreState, ClearanceResult, list[float], float] | None = None

    def add(self, state: StoreState) -> ClearanceResult:
        R = body_to_aircraft_dcm(state.q)
        res = self.model.evaluate(R, state.r_A)
        n = len(self.model.part_names)
        rates = [_distance_rate(res, j, state, R) for j in range(n)]
        speed = float(np.linalg.norm(state.v_A)) + float(np.linalg.norm(state.omega_b)) * self.model.store_reach
        for j in range(n):
            if res.distances[j] < self.min_distance[j]:
                self.min_distance[j], self.min_time[j], self.min_result[j] = res.distances[j], state.t, res
        if self.refine and self._prev is not None:
            s0, res0, rates0, speed0 = self._prev
            h = state.t - s0.t
            bound_speed = self.speed_margin * max(speed0, speed)
            for j in range(n):
                d0, d1 = res0.distances[j], res.distances[j]
                if min(d0, d1) <= 0.0:
                    continue  # already a collision at a step: reported as such
                # Rigorous lower bound on the interval from the speed bound.
                if 0.5 * (d0 + d1 - bound_speed * h) >= self.min_distance[j]:
                    continue
                if _hermite_minimum(d0, d1, rates0[j] * h, rates[j] * h) >= min(d0, d1) - self.tolerance:
                    continue
                m = refine_minimum_between(self.model, s0, state, part=self.model.part_names[j])
                self.refinements += 1
                if m.distance < self.min_distance[j]:
                    self.min_distance[j], self.min_time[j], self.min_result[j] = m.distance, m.t, m.result
        self._prev = (state, res, rates, speed)
        return res

    @property
    def closest_part(self) -> str:
        j = self.min_distance.index(min(self.min_distance))
        return self.model.part_names[j]

    @property
    def minimum(self) -> tuple[float, float, str]:
        """(d_min in m, time in s, part) over all parts so far."""
        j = self.min_distance.index(min(self.min_distance))
        return self.min_distance[j], self.min_time[j], self.model.part_names[j]


def _hermite_minimum(d0: float, d1: float, m0: float, m1: float) -> float:
    """Minimum on [0, 1] of the cubic with values d0, d1 and slopes m0, m1 (per unit tau)."""
    # p(tau) = a tau^3 + b tau^2 + m0 tau + d0
    a = 2 * d0 + m0 - 2 * d1 + m1
    b = -3 * d0 - 2 * m0 + 3 * d1 - m1
    candidates = [0.0, 1.0]
    if abs(a) > 1e-300:
        disc = b * b - 3 * a * m0
        if disc >= 0:
            sq = math.sqrt(disc)
            candidates += [(-b + sq) / (3 * a), (-b - sq) / (3 * a)]
    elif abs(b) > 1e-300:
        candidates.append(-m0 / (2 * b))
    return min(((a * t + b) * t + m0) * t + d0 for t in candidates if 0.0 <= t <= 1.0)

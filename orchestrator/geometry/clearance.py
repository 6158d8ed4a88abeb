"""Minimum distance from the store to every aircraft part, with FCL.

Frames and units (``core/frames.py``): aircraft parts are fixed in frame A (X
rearward, Y right, Z up, origin at the store CG in carriage); the store's
pieces are in its body frame b (x forward, y right, z down, origin at the CG)
and are placed in A by the pose (R_A_b, r_A): v_A = r_A + R_A_b @ v_b.  All
distances and points are in metres, in frame A.

Sign of the distance: positive = clearance; zero = contact; negative = overlap,
and then -distance is the penetration depth (the smallest translation that
separates the two pieces).  ``collision`` is ``distance <= 0``.  A distance is
never clamped at zero.

What python-fcl 0.7.0.11 does (measured on this machine, see the tests)
-----------------------------------------------------------------------
- ``fcl.distance`` on two overlapping (or exactly touching) convex shapes
  returns -1.0 and zero nearest points when ``enable_signed_distance`` is off:
  a sentinel, not a depth.  With ``enable_signed_distance=True`` it returns the
  negative penetration depth (EPA) and its witness points, exact for boxes;
  exact touching gives -0.0.
- For separated shapes it can *over-estimate* the distance, grossly, when
  faces are parallel or nearly so (FCL issue #508, the libccd GJK stops when a
  new support vertex is not nearer than the current simplex): two unit boxes 3 m
  apart along Y give 3.162; about 6 % of face-aligned cube pairs are wrong, and
  1-8 % of the SPICE piece pairs near carriage are off by up to 3.4 mm.  Asking
  for GST_INDEP does not help: this binding's 3-argument DistanceRequest
  constructor does not reach the solver choice, so libccd is always used.
- ``fcl.collide`` contacts: the libccd penetration depth is MPR's estimate, not
  the minimal one (0.548 instead of 0.5 for two boxes overlapping by 0.5).

So the model asks for signed distance (one call gives clearance, contact and
depth) and never uses ``collide``; every positive FCL distance is *certified*:
the witness direction n = (p_store - p_part)/d gives a separating-plane lower
bound g = min over the store piece of n.x - max over the part piece of n.x.
When g falls short of d by more than ``CERTIFY_TOL`` (1 um) and the pair
matters for the part's minimum, the distance is recomputed by an exact GJK
(``polytope_distance``) started from FCL's answer.  Any negative value is a
collision, so even a -1.0 sentinel could not pass as clearance.

Speed
-----
FCL objects are built once; per call only the store pieces that reach FCL are
moved (``setTransform``).  Every (store piece, part piece) pair has a lower
bound of its distance: the gap between the store piece's box (its body-frame
box rotated into A and enclosed) and the part piece's box, or, tighter, the
certified bound the pair had at the previous call minus how far the store
piece can have moved since (the box bounds are recomputed after 1 cm of such
motion).  Each part is seeded with the pair that was closest last time; then
only the pairs whose bound is below that part's best distance are queried, in
increasing bound.  Along a release this is about one FCL query per part.
The bounds only prune: the answer does not depend on the call history, which
the tests check against ``cull=False`` (every pair queried).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Sequence

import fcl
import numpy as np

from ..core.frames import body_to_aircraft_dcm
from .distance import polytope_distance
from .many import ManyPoses, piece_digest
from .shapes import ConvexPiece, Part

__all__ = ["CERTIFY_TOL", "ClearanceResult", "ClearanceModel", "PairDistance"]

_ORDER_SLACK = 1.0e-12  # m; a pair whose bound is within this of the best is still queried
CERTIFY_TOL = 1.0e-6  # m; an FCL distance is accepted when a separating plane proves it to this
BOX_REFRESH = 0.01  # m; carried pair bounds are re-tightened with box bounds after this much motion
_SMALL_PIECE = 32  # vertices; up to this, support values are computed in plain Python


# FCL's convex of every piece seen in this thread, by content (geometry/many.piece_digest): the
# models of one case share most pieces.  FCL only reads a geometry during a distance query; one
# cache per thread all the same, since a Dask worker runs a simulator per thread.
_CONVEX = threading.local()


def _fcl_convex(piece: ConvexPiece) -> fcl.Convex:
    cache = _CONVEX.__dict__.setdefault("by_digest", {})
    key = piece_digest([piece])
    geom = cache.get(key)
    if geom is None:
        faces = np.hstack([np.full((len(piece.faces), 1), 3, dtype=np.int64), piece.faces]).ravel()
        geom = cache[key] = fcl.Convex(piece.vertices, len(piece.faces), faces.tolist())
    return geom


def _tuples(vertices: np.ndarray) -> list[tuple[float, float, float]] | None:
    """Vertices as float tuples for pieces up to ``_SMALL_PIECE`` vertices, else None."""
    return [tuple(v) for v in vertices.tolist()] if len(vertices) <= _SMALL_PIECE else None


def _first(entry):
    return entry[0]


def _value_then_pair(entry):
    return (entry[0], entry[1])


@dataclass(frozen=True)
class PairDistance:
    """Certified distance of one (store piece, part piece) pair at one pose, frame A, m:
    ``distance`` (negative: penetration), ``pair`` (flattened index), the witness points on the
    store and on the part, and a certified lower bound (the separating-plane gap)."""

    distance: float
    pair: int
    witness_store: np.ndarray
    witness_part: np.ndarray
    lower_bound: float


_NAN3 = np.full(3, np.nan)
_NAN3.flags.writeable = False


class ClearanceResult:
    """Clearance of the store at one pose, per aircraft part (all in frame A, m).

    ``distances[j]``: signed distance to part ``part_names[j]`` (negative =
    penetration depth); ``witness_store[j]`` / ``witness_part[j]``: the closest
    points (or, in penetration, the penetration witnesses) on the store and on
    the part; ``store_piece[j]`` / ``part_piece[j]``: the names of the two
    pieces that realise it; ``fcl_calls``: narrow-phase queries made.
    """

    __slots__ = ("part_names", "distances", "witness_store", "witness_part", "store_piece", "part_piece", "fcl_calls",
                 "exact")

    def __init__(self, part_names, distances, witness_store, witness_part, store_piece, part_piece, fcl_calls,
                 exact=None):
        self.part_names: tuple[str, ...] = part_names
        self.distances: tuple[float, ...] = distances
        self.witness_store: tuple[np.ndarray, ...] = witness_store
        self.witness_part: tuple[np.ndarray, ...] = witness_part
        self.store_piece: tuple[str, ...] = store_piece
        self.part_piece: tuple[str, ...] = part_piece
        self.fcl_calls: int = fcl_calls
        #: per part: True when the distance is exact, False when it is only a
        #: certified lower bound (the part was beyond ``exact_within``)
        self.exact: tuple[bool, ...] = tuple(exact) if exact is not None else (True,) * len(distances)

    @property
    def collisions(self) -> tuple[bool, ...]:
        """Per part: contact or overlap (distance <= 0)."""
        return tuple(d <= 0.0 for d in self.distances)

    @property
    def penetration_depths(self) -> tuple[float, ...]:
        """Per part: penetration depth in m (0 when clear)."""
        return tuple(-d if d < 0.0 else 0.0 for d in self.distances)

    @property
    def min_distance(self) -> float:
        return min(self.distances)

    @property
    def closest_index(self) -> int:
        d = self.distances
        return d.index(min(d))

    @property
    def closest_part(self) -> str:
        return self.part_names[self.closest_index]

    @property
    def any_collision(self) -> bool:
        return min(self.distances) <= 0.0

    def index(self, part: str) -> int:
        try:
            return self.part_names.index(part)
        except ValueError:
            raise KeyError(f"no part named {part!r}; parts are {', '.join(self.part_names)}") from None

    def distance(self, part: str) -> float:
        return self.distances[self.index(part)]

    def as_dict(self) -> dict[str, dict]:
        """{part: {distance, collision, penetration_depth, witness_store, witness_part, store_piece, part_piece}}."""
        out = {}
        for j, name in enumerate(self.part_names):
            d = self.distances[j]
            out[name] = {
                "distance": d,
                "collision": d <= 0.0,
                "penetration_depth": -d if d < 0.0 else 0.0,
                "witness_store": self.witness_store[j],
                "witness_part": self.witness_part[j],
                "store_piece": self.store_piece[j],
                "part_piece": self.part_piece[j],
            }
        return out

    def __repr__(self) -> str:
        body = ", ".join(f"{n}={d:.4f}" for n, d in zip(self.part_names, self.distances))
        return f"ClearanceResult({body})"


class ClearanceModel(ManyPoses):
    """Distances from a store (pieces in frame b) to aircraft parts (pieces in frame A).

    Built once per configuration; ``evaluate`` is the per-step call.  With
    ``cull=False`` every piece pair goes to FCL (reference and benchmark).
    The model keeps the last call's pair bounds to prune the next one, so one
    model must not be shared between threads (one per worker process).
    """

    def __init__(self, store_pieces: Sequence[ConvexPiece], aircraft_parts: Sequence[Part], *, cull: bool = True) -> None:
        store_pieces = list(store_pieces)
        aircraft_parts = list(aircraft_parts)
        if not store_pieces or not aircraft_parts:
            raise ValueError("ClearanceModel needs at least one store piece and one aircraft part")
        names = [p.name for p in aircraft_parts]
        if len(set(names)) != len(names):
            raise ValueError(f"aircraft part names must be unique: {names}")
        self.part_names: tuple[str, ...] = tuple(names)
        self.store_piece_names: tuple[str, ...] = tuple(p.name for p in store_pieces)
        self.cull = cull

        self._store_objs = [fcl.CollisionObject(_fcl_convex(p), fcl.Transform()) for p in store_pieces]
        lo = np.array([p.bounds[0] for p in store_pieces])
        hi = np.array([p.bounds[1] for p in store_pieces])
        self._store_center_b = 0.5 * (lo + hi)  # (ns, 3) box centres in b
        self._store_half_b = 0.5 * (hi - lo)  # (ns, 3) box half-sizes in b
        #: largest distance of a store point from the CG, m (speed bounds)
        self.store_reach = max(float(np.linalg.norm(p.vertices, axis=1).max()) for p in store_pieces)

        air_pieces = [(j, piece) for j, part in enumerate(aircraft_parts) for piece in part.pieces]
        self._air_objs = [fcl.CollisionObject(_fcl_convex(p), fcl.Transform()) for _, p in air_pieces]
        self._air_piece_names = [p.name for _, p in air_pieces]
        alo = np.array([p.bounds[0] for _, p in air_pieces])
        ahi = np.array([p.bounds[1] for _, p in air_pieces])

        ns, na = len(store_pieces), len(air_pieces)
        self._ns = ns
        # Pairs flattened aircraft-piece-major: k = a * ns + s, so each part's
        # pairs are contiguous.  Per-pair copies of the aircraft boxes make the
        # per-step arithmetic plain (P, 3) array operations: broadcasting over
        # a trailing axis of 3 costs several times more in numpy.
        self._pair_store = [k % ns for k in range(na * ns)]
        self._pair_air = [k // ns for k in range(na * ns)]
        self._pair_store_index = np.tile(np.arange(ns), na)
        self._pair_air_center = np.repeat(0.5 * (alo + ahi), ns, axis=0)  # (P, 3)
        self._pair_air_half = np.repeat(0.5 * (ahi - alo), ns, axis=0)
        part_of_air = np.array([j for j, _ in air_pieces])
        self._pair_part = np.repeat(part_of_air, ns).tolist()  # part index of every pair
        self._pair_part_index = np.repeat(part_of_air, ns)
        seg = []
        for j in range(len(aircraft_parts)):
            idx = np.nonzero(part_of_air == j)[0]
            seg.append((int(idx[0]) * ns, (int(idx[-1]) + 1) * ns))
        self._segments = seg
        self._segment_starts = np.array([a for a, _ in seg], dtype=np.intp)
        self._air_piece_of_part = [(a // ns, b // ns) for a, b in seg]  # air pieces [a0, a1) of each part
        self._setup_kernel(store_pieces, [p for _, p in air_pieces], alo, ahi)
        # Vertex data for certifying FCL's answers (support values along the
        # witness direction).
        self._store_vb = [p.vertices for p in store_pieces]
        self._air_v = [p.vertices for _, p in air_pieces]
        # Small pieces as tuples of floats: their support value is cheaper in
        # plain Python than through numpy's per-call overhead.
        self._store_vt = [_tuples(v) for v in self._store_vb]
        self._air_vt = [_tuples(v) for v in self._air_v]
        # Pair bounds carried between calls: a lower bound of every pair's
        # distance at the last pose stays a lower bound at a new pose after
        # subtracting how far any point of the store piece can have moved,
        # |r - r_c| + |R - R_c|_F * reach (the Frobenius norm bounds the
        # rotation's effect on a point at distance reach from the CG).
        piece_reach = np.array([float(np.linalg.norm(v, axis=1).max()) for v in self._store_vb])
        self._pair_reach = piece_reach[self._pair_store_index]
        self._max_reach = float(piece_reach.max())
        self._decay = 0.0
        self._cache_bound: np.ndarray | None = None
        self._seeds: list[int] | None = None
        self._direction = np.zeros(3)  # scratch for support values of large pieces
        self._cache_R = np.zeros((3, 3))
        self._cache_r = np.zeros(3)

        # Reused FCL request/result objects (python-fcl builds a new result per
        # call otherwise).  No solver choice: it does not reach FCL (see above).
        self._request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
        self._result = fcl.DistanceResult()
        self._tf = fcl.Transform()
        self._moved = [False] * ns  # store pieces already placed at this call's pose
        #: pairs whose FCL distance failed certification and were recomputed (diagnostic)
        self.fallbacks = 0

    def reset_bounds(self) -> None:
        """Forget the pair bounds and seeds carried from the last call.

        Never needed for exact distances (carried bounds are valid at any pose),
        but the lower bounds that stand for parts beyond ``exact_within`` depend
        on what was carried: the master resets at the start of every release so
        that a release never depends on the one before it.  Also makes the next
        call cost what a first call costs (benchmarks).
        """
        self._cache_bound = None
        self._seeds = None

    def pair_lower_bounds(self, R_A_b: np.ndarray, r_A: Sequence[float]) -> np.ndarray:
        """Lower bound (m) of the distance of every (part piece, store piece) pair, flattened k = a * ns + s.

        The store piece's box in b, rotated into A, is enclosed in an
        axis-aligned box; the Euclidean gap between that box and the aircraft
        piece's box never exceeds the distance between the pieces.
        """
        R = np.asarray(R_A_b, dtype=float)
        center = self._store_center_b @ R.T
        center += r_A
        half = self._store_half_b @ np.abs(R).T
        idx = self._pair_store_index
        gap = center.take(idx, axis=0)
        gap -= self._pair_air_center
        np.abs(gap, out=gap)
        gap -= half.take(idx, axis=0)
        gap -= self._pair_air_half
        np.maximum(gap, 0.0, out=gap)
        np.square(gap, out=gap)
        return np.sqrt(gap.sum(axis=1))

    def evaluate(self, R_A_b: np.ndarray, r_A: Sequence[float], exact_within: float = math.inf) -> ClearanceResult:
        """Clearance of the store at one pose.

        ``R_A_b``: rotation b -> A (``frames.body_to_aircraft_dcm(q)``);
        ``r_A``: CG position in A, m.  Returns the signed distance to every
        part with its witness points and pieces (``ClearanceResult``).

        ``exact_within`` (m): a part whose pair lower bounds all exceed it is
        not sent to FCL; its distance is then that certified lower bound (the
        true distance is at least this), its witness points are NaN and its
        ``exact`` flag is False.  Parts nearer than ``exact_within``, and the
        part with the smallest bound, are always exact, so the minimum over all
        parts is exact and a distance below ``exact_within`` is never affected.
        """
        R = np.asarray(R_A_b, dtype=float)
        r = np.asarray(r_A, dtype=float)
        self._tf.setRotation(R)
        self._tf.setTranslation(r)
        self._moved = [False] * self._ns
        Rl = R.ravel().tolist()
        rl = r.tolist()
        n_parts = len(self._segments)
        evaluated: list[list] = [[] for _ in range(n_parts)]
        best = [math.inf] * n_parts
        if not self.cull:
            lower, far, seeds = None, [None] * n_parts, None
            for j, (start, end) in enumerate(self._segments):
                for k in range(start, end):
                    best[j] = min(best[j], self._query(k, evaluated[j]))
        else:
            lower = self._pair_bounds(R, r, Rl, rl)
            far, seeds = self._query_culled(lower, exact_within, evaluated, best)
        return self._collect(evaluated, best, lower, far, seeds, Rl, rl, R, r)

    def _query_culled(self, lower, exact_within, evaluated, best):
        """FCL on the pairs the bounds cannot rule out; returns (far, seeds)."""
        n_parts = len(self._segments)
        # 0. Parts out of exact range: their smallest pair bound stands for them.
        if exact_within < math.inf:
            far = np.minimum.reduceat(lower, self._segment_starts).tolist()
            # the part with the smallest bound is always exact: the minimum over
            # all parts (a trajectory's d_min history) stays exact and smooth
            nearest = min(range(n_parts), key=far.__getitem__)
            far = [b if (b > exact_within and j != nearest) else None for j, b in enumerate(far)]
        else:
            far = [None] * n_parts
        # 1. Each part's seed: the pair that was closest last time (or has
        #    the smallest bound): it gives an upper bound of the part's distance.
        seeds = self._seeds or [start + int(lower[start:end].argmin()) for start, end in self._segments]
        for j, k in enumerate(seeds):
            if far[j] is None:
                best[j] = self._query(k, evaluated[j])
        # 2. Every other pair whose lower bound is below that: in increasing
        #    bound, stopping once the bound reaches the part's best.  While a
        #    part overlaps (best <= 0) every pair whose bound is 0 is queried,
        #    so that the deepest penetration is found.
        threshold = np.array([b + _ORDER_SLACK if b > 0.0 else 1e-300 for b in best])
        candidates = np.flatnonzero(lower < threshold[self._pair_part_index])
        queue: list[list] = [[] for _ in range(n_parts)]
        part_of = self._pair_part
        for k, b in zip(candidates.tolist(), lower[candidates].tolist()):
            j = part_of[k]
            if k != seeds[j] and far[j] is None:
                queue[j].append((b, k))
        for j in range(n_parts):
            if queue[j]:
                queue[j].sort()
                for b, k in queue[j]:
                    if b > 0.0 and b >= best[j] + _ORDER_SLACK:
                        break
                    best[j] = min(best[j], self._query(k, evaluated[j]))
        return far, seeds

    def _collect(self, evaluated, best, lower, far, seeds, Rl, rl, R, r) -> ClearanceResult:
        """Certify each part's answers, keep the bounds for the next call, build the result."""
        n_parts = len(evaluated)
        dist, w_store, w_part, pick = [], [], [], []
        calls = 0
        exact = [True] * n_parts
        for j in range(n_parts):
            ev = evaluated[j]
            calls += len(ev)
            if lower is not None and far[j] is not None:
                exact[j] = False
                dist.append(far[j])
                w_store.append(_NAN3)
                w_part.append(_NAN3)
                pick.append(seeds[j])
                continue
            if best[j] > 0.0:
                self._certify_part(ev, lower, Rl, rl, R, r)
            top = min(ev, key=_value_then_pair)  # ties go to the lowest pair index: history-free
            dist.append(top[0])
            w_store.append(top[2][0])
            w_part.append(top[2][1])
            pick.append(top[1])
        if lower is not None:
            for ev in evaluated:  # keep the certified pair bounds for the next call
                for entry in ev:
                    if entry[3] > lower[entry[1]]:
                        lower[entry[1]] = entry[3]
            self._cache_bound = lower
            self._cache_R[:] = R
            self._cache_r[:] = r
            self._seeds = pick
        return ClearanceResult(
            self.part_names,
            tuple(dist),
            tuple(w_store),
            tuple(w_part),
            tuple([self.store_piece_names[self._pair_store[k]] for k in pick]),
            tuple([self._air_piece_names[self._pair_air[k]] for k in pick]),
            calls,
            tuple(exact),
        )

    def _pair_bounds(self, R: np.ndarray, r: np.ndarray, Rl: list, rl: list) -> np.ndarray:
        """Lower bounds of all pair distances at this pose: last call's bounds
        carried over by the motion bound, re-tightened with box bounds when they
        have lost ``BOX_REFRESH`` (and on the first call)."""
        if self._cache_bound is None:
            self._decay = 0.0
            return self.pair_lower_bounds(R, r)
        rot = math.sqrt(sum([(x - y) * (x - y) for x, y in zip(Rl, self._cache_R.ravel().tolist())]))
        shift = math.dist(rl, self._cache_r.tolist())
        lower = self._cache_bound - (shift + rot * self._pair_reach)
        self._decay += shift + rot * self._max_reach
        if self._decay > BOX_REFRESH:
            np.maximum(lower, self.pair_lower_bounds(R, r), out=lower)
            self._decay = 0.0
        return lower

    def _query(self, k: int, evaluated: list) -> float:
        """FCL signed distance of pair k, appended to ``evaluated`` with its own
        witness points (a fresh result each call: certification needs them)."""
        s = self._pair_store[k]
        if not self._moved[s]:
            self._store_objs[s].setTransform(self._tf)
            self._moved[s] = True
        result = self._result
        result.min_distance = math.inf
        d = fcl.distance(self._store_objs[s], self._air_objs[self._pair_air[k]], self._request, result)
        evaluated.append([d, k, result.nearest_points, -math.inf])
        return d

    def _gap(self, s: int, a: int, p, q, Rl: list, rl: list) -> float:
        """Separating-plane lower bound of the distance between store piece s (at the pose
        R = Rl, r = rl) and aircraft piece a, along the witness direction n = (p - q)/|p - q|:
        g = min over the store piece of n.x - max over the part piece of n.x."""
        p0, p1, p2 = p.tolist()
        q0, q1, q2 = q.tolist()
        sep = math.sqrt((p0 - q0) ** 2 + (p1 - q1) ** 2 + (p2 - q2) ** 2)
        if sep > 0.0:
            n0, n1, n2 = (p0 - q0) / sep, (p1 - q1) / sep, (p2 - q2) / sep
        else:
            n0, n1, n2 = 1.0, 0.0, 0.0  # no direction from FCL: any plane gives a valid (weak) bound
        # The direction in the store frame b: R^T n.
        m0 = Rl[0] * n0 + Rl[3] * n1 + Rl[6] * n2
        m1 = Rl[1] * n0 + Rl[4] * n1 + Rl[7] * n2
        m2 = Rl[2] * n0 + Rl[5] * n1 + Rl[8] * n2
        sv = self._store_vt[s]
        if sv is not None:
            store_min = min([m0 * x + m1 * y + m2 * z for x, y, z in sv])
        else:
            u = self._direction
            u[0], u[1], u[2] = m0, m1, m2
            store_min = float(self._store_vb[s].dot(u).min())
        av = self._air_vt[a]
        if av is not None:
            part_max = max([n0 * x + n1 * y + n2 * z for x, y, z in av])
        else:
            u = self._direction
            u[0], u[1], u[2] = n0, n1, n2
            part_max = float(self._air_v[a].dot(u).max())
        return store_min + n0 * rl[0] + n1 * rl[1] + n2 * rl[2] - part_max

    def _certify_part(self, evaluated: list, lower, Rl, rl, R, r) -> float:
        """Prove or correct a part's FCL distances; returns the part's minimum.

        ``evaluated``: [distance, pair index, (p_store, p_part), lower bound]
        for every pair FCL was asked about (updated in place; the lower bound,
        kept for the next call, is the separating-plane gap or the exact
        distance).  With n = (p - q)/|p - q|, g = min_store n.x - max_part n.x
        bounds the pair's distance from below (a plane normal to n separates
        the pieces by g).  A pair's value is FCL's d if g >= d - CERTIFY_TOL,
        else the exact ``polytope_distance``: a function of the pose alone, so
        the part's minimum does not depend on which pairs the cull let through
        or on earlier calls.  Pairs that provably cannot reach the minimum
        found so far (bound or g above it) are left as they are.
        """
        evaluated.sort(key=_first)
        found = math.inf
        for entry in evaluated:
            d, k, (p, q), _ = entry
            if lower is not None and lower[k] > found:
                continue  # its value is >= its bound > the minimum already found
            # (FCL's d itself is no such bound: it may be an over-estimate.)
            s = self._pair_store[k]
            a = self._pair_air[k]
            gap = self._gap(s, a, p, q, Rl, rl)
            entry[3] = gap
            if gap > found:
                continue  # not certified, but it cannot be the minimum either
            if gap >= d - CERTIFY_TOL:
                found = min(found, d)
                continue
            self.fallbacks += 1
            exact = polytope_distance(self._store_vb[s] @ R.T + r, self._air_v[a], start=(p, q))
            if exact.overlap:
                # FCL missed an overlap: report the separating-plane gap (<= 0),
                # whose magnitude bounds the penetration depth from above.
                entry[0] = min(gap, -0.0)
            else:
                entry[0] = exact.distance
                entry[2] = (exact.point_a, exact.point_b)
                entry[3] = exact.lower_bound
            found = min(found, entry[0])
        return found

    # -- one pair, one part (the trajectory sweep of geometry/sweep.py builds on these) ----------
    def part_pairs(self, j: int) -> range:
        """The flattened pair indices of part j (k = air piece * n_store_pieces + store piece)."""
        start, end = self._segments[j]
        return range(start, end)

    def pair_distance(self, R_A_b, r_A, k: int) -> PairDistance:
        """Certified signed distance of pair k at the pose (R_A_b, r_A): FCL's answer when a
        separating plane proves it (to CERTIFY_TOL), else the exact GJK (geometry/distance.py)."""
        R = np.asarray(R_A_b, dtype=float)
        r = np.asarray(r_A, dtype=float)
        self._tf.setRotation(R)
        self._tf.setTranslation(r)
        s, a = self._pair_store[k], self._pair_air[k]
        self._store_objs[s].setTransform(self._tf)
        self._moved[s] = False  # the evaluate() bookkeeping must place it again
        result = self._result
        result.min_distance = math.inf
        d = fcl.distance(self._store_objs[s], self._air_objs[a], self._request, result)
        p, q = result.nearest_points
        if d <= 0.0:
            return PairDistance(d, k, p, q, -math.inf)
        Rl, rl = R.ravel().tolist(), r.tolist()
        gap = self._gap(s, a, p, q, Rl, rl)
        if gap >= d - CERTIFY_TOL:
            return PairDistance(d, k, p, q, gap)
        self.fallbacks += 1
        exact = polytope_distance(self._store_vb[s] @ R.T + r, self._air_v[a], start=(p, q))
        if exact.overlap:  # FCL missed an overlap: the plane gap (<= 0) bounds the depth
            return PairDistance(min(gap, -0.0), k, p, q, -math.inf)
        return PairDistance(exact.distance, k, exact.point_a, exact.point_b, exact.lower_bound)

    def part_distance(self, R_A_b, r_A, j: int, first: int | None = None) -> PairDistance:
        """Certified signed distance of part j at one pose (the pair that realises it), the same
        value ``evaluate(R_A_b, r_A).distances[j]`` gives: the pairs whose box bound is below the
        best found, in increasing bound (every zero-bound pair while overlapping).  ``first``: a
        pair to try first (the closest one at a neighbouring pose): it usually settles the rest."""
        start = self._segments[j][0]
        bounds = self.part_box_bounds(R_A_b, r_A, j)
        best = None
        if first is None:
            first = start + int(np.argmin(bounds))
        best = self.pair_distance(R_A_b, r_A, first)
        examined = {first}
        while True:
            limit = best.distance + _ORDER_SLACK if best.distance > 0.0 else 0.0
            cand = np.flatnonzero(bounds < limit) if best.distance > 0.0 else np.flatnonzero(bounds <= limit)
            cand = [start + c for c in cand.tolist() if start + c not in examined]
            if not cand:
                return best
            k = min(cand, key=lambda c: (bounds[c - start], c))
            examined.add(k)
            pd = self.pair_distance(R_A_b, r_A, k)
            if (pd.distance, pd.pair) < (best.distance, best.pair):
                best = pd

    def pair_pieces(self, k: int) -> tuple[str, str]:
        """(store piece name, aircraft piece name) of pair k."""
        return self.store_piece_names[self._pair_store[k]], self._air_piece_names[self._pair_air[k]]

    def evaluate_quaternion(self, q: Sequence[float], r_A: Sequence[float]) -> ClearanceResult:
        """``evaluate`` from the attitude quaternion q (b -> F, scalar first)."""
        return self.evaluate(body_to_aircraft_dcm(q), r_A)

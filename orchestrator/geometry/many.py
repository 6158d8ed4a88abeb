"""The clearance model's questions about many poses at once: what the trajectory sweep
(geometry/sweep.py) asks, answered by the compiled kernel (geometry/kernel) when it is there and
by numpy otherwise (the numpy versions are the kernel's reference in the tests).

Conventions of geometry/clearance.py: frame A for the aircraft, b for the store, a pose is
(R_A_b, r_A) with x_A = R x_b + r, metres; pairs are flattened k = a * n_store_pieces + s.
"""

from __future__ import annotations

import hashlib

import numpy as np

from ..core.frames import body_to_aircraft_dcm_many
from . import kernel

# hull_graphs of a list of pieces, by their content: a campaign worker builds one clearance model
# per configuration and span, and they share their pieces (the aircraft's across spans, the
# store's across configurations).  The arrays are read-only for the kernel except the warm-start
# vertices, which every model gets its own copy of.
_GRAPHS: dict = {}


def piece_digest(pieces) -> bytes:
    """SHA-1 of the pieces' vertices and triangles (their identity for the caches of this process)."""
    h = hashlib.sha1()
    for p in pieces:
        v, f = np.ascontiguousarray(p.vertices, dtype=float), np.ascontiguousarray(p.faces, dtype=np.int64)
        h.update(f"{len(v)},{len(f)};".encode())  # the sizes first: the bytes then parse one way only
        h.update(v.tobytes())
        h.update(f.tobytes())
    return h.digest()


def _hull_graphs(pieces) -> list:
    key = piece_digest(pieces)
    g = _GRAPHS.get(key)
    if g is None:
        g = _GRAPHS[key] = kernel.hull_graphs([(p.vertices, p.faces) for p in pieces])
    return [*g[:-1], g[-1].copy()]


class ManyPoses:
    """Mixin of ClearanceModel (which sets the piece tables these methods read)."""

    def _setup_kernel(self, store_pieces, air_pieces, alo, ahi) -> None:
        """Contiguous copies and constant addresses of everything the kernel reads."""
        # contiguous copies for the compiled kernel (geometry/kernel)
        self._k_store_center = np.ascontiguousarray(self._store_center_b)
        self._k_store_half = np.ascontiguousarray(self._store_half_b)
        self._k_air_center = np.ascontiguousarray(0.5 * (alo + ahi))
        self._k_air_half = np.ascontiguousarray(0.5 * (ahi - alo))
        self._k_seg_start = np.array([a for a, _ in self._segments], dtype=np.int32)
        self._k_seg_end = np.array([b for _, b in self._segments], dtype=np.int32)
        self._k_scratch = np.empty(6 * self._ns)
        # one-pose buffers and every constant address, computed once (a numpy address costs
        # microseconds to get, as much as the kernel's work for one pose)
        self._k_R1 = np.empty((1, 3, 3))
        self._k_r1 = np.empty((1, 3))
        self._k_out1 = np.empty((1, len(self._pair_store)))
        self._k_addr = {name: getattr(self, f"_k_{name}").ctypes.data for name in
                        ("store_center", "store_half", "air_center", "air_half", "seg_start", "seg_end", "scratch",
                         "R1", "r1", "out1")}
        # every piece's vertices packed in one array per side, for the kernel's GJK (gjk.c)
        self._k_store_graph = _hull_graphs(store_pieces)
        self._k_air_graph = _hull_graphs(air_pieces)
        self._k_graph_addr = [kernel.addr(a) for a in self._k_store_graph + self._k_air_graph]

    def part_screen(self, j: int, lb: np.ndarray, screened: np.ndarray, limit: float, inclusive: bool,
                    Rs: np.ndarray, rs: np.ndarray) -> int | None:
        """The kernel's branch and bound of part j's minimum between two FCL answers (gjk.c
        part_screen): ``lb`` (n, pairs of j) certified bounds, tightened in place with GJK planes;
        ``screened`` (n, pairs of j) uint8, the entries already tightened.  Returns the flat index
        of the next entry FCL must answer, -1 when none can be below ``limit`` (``inclusive``: at
        or below it), or None without the kernel."""
        lib = kernel.library()
        if lib is None:
            return None
        n, npj = lb.shape
        return lib.part_screen(n, npj, kernel.addr(lb), kernel.addr(screened), float(limit), int(inclusive),
                               kernel.addr(Rs), kernel.addr(rs), self._segments[j][0], self._ns, *self._k_graph_addr)

    def pair_lower_bounds_many(self, Rs: np.ndarray, rs: np.ndarray, part: int | None = None) -> np.ndarray:
        """``pair_lower_bounds`` at n poses at once: (n, n_pairs) box gaps, m; with ``part``, only
        that part's pairs (n, its pairs).  Compiled (geometry/kernel) when gcc is there."""
        lib = kernel.library()
        Rs = kernel.c_double_array(Rs)
        rs = kernel.c_double_array(rs)
        if lib is not None:
            ad = self._k_addr
            a0, a1 = (0, len(self._k_air_center)) if part is None else self._air_piece_of_part[part]
            out = np.empty((len(Rs), (a1 - a0) * self._ns))
            lib.box_bounds(len(Rs), kernel.addr(Rs), kernel.addr(rs), self._ns, ad["store_center"], ad["store_half"],
                           a1 - a0, ad["air_center"] + 24 * a0, ad["air_half"] + 24 * a0, kernel.addr(out),
                           ad["scratch"])
            return out
        out = self._pair_lower_bounds_many_numpy(Rs, rs)
        if part is None:
            return out
        start, end = self._segments[part]
        return out[:, start:end]

    def pose_bounds_many(self, qs: np.ndarray, rs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """From n attitude quaternions (b -> F, (n, 4)) and CG positions ((n, 3), A): the rotations
        R_A_b (n, 3, 3), the pair box bounds (n, n_pairs) and the part bounds (n, n_parts), in one
        kernel call when it is there (the same bits as core/frames.py body_to_aircraft_dcm_many,
        ``pair_lower_bounds_many`` and ``part_lower_bounds_many``, which answer without it)."""
        qs = kernel.c_double_array(qs)
        rs = kernel.c_double_array(rs)
        lib = kernel.library()
        if lib is None:
            Rs = body_to_aircraft_dcm_many(qs)
            B = self.pair_lower_bounds_many(Rs, rs)
            return Rs, B, self.part_lower_bounds_many(B)
        n = len(qs)
        Rs = np.empty((n, 3, 3))
        B = np.empty((n, len(self._pair_store)))
        P = np.empty((n, len(self._segments)))
        ad = self._k_addr
        lib.pose_bounds(n, kernel.addr(qs), kernel.addr(rs), kernel.addr(Rs), self._ns, ad["store_center"],
                        ad["store_half"], len(self._k_air_center), ad["air_center"], ad["air_half"], kernel.addr(B),
                        ad["scratch"], len(self._segments), ad["seg_start"], ad["seg_end"], kernel.addr(P))
        return Rs, B, P

    def part_lower_bounds_many(self, pair_bounds: np.ndarray) -> np.ndarray:
        """The smallest pair bound of every part at every pose: (n, n_parts), m."""
        lib = kernel.library()
        if lib is None:
            return np.minimum.reduceat(pair_bounds, self._segment_starts, axis=1)
        B = kernel.c_double_array(pair_bounds)
        out = np.empty((len(B), len(self._segments)))
        lib.segment_min(len(B), B.shape[1], kernel.addr(B), len(self._segments), self._k_addr["seg_start"],
                        self._k_addr["seg_end"], kernel.addr(out))
        return out

    def part_box_bounds(self, R_A_b, r_A, j: int) -> np.ndarray:
        """Box bounds of part j's pairs at one pose (a view into a buffer: use it before the next call)."""
        lib = kernel.library()
        if lib is None:
            start, end = self._segments[j]
            return self.pair_lower_bounds(R_A_b, r_A)[start:end]
        self._k_R1[0] = R_A_b
        self._k_r1[0] = r_A
        ad = self._k_addr
        a0, a1 = self._air_piece_of_part[j]
        lib.box_bounds(1, ad["R1"], ad["r1"], self._ns, ad["store_center"], ad["store_half"], a1 - a0,
                       ad["air_center"] + 24 * a0, ad["air_half"] + 24 * a0, ad["out1"], ad["scratch"])
        return self._k_out1[0, :(a1 - a0) * self._ns]

    def part_distances_many(self, Rs: np.ndarray, rs: np.ndarray, B: np.ndarray, j: int, samples,
                            directions: np.ndarray, hint: int | None = None):
        """Part j's exact distance at each of ``samples`` (indices into the poses Rs, rs, whose
        pair box bounds are B) from the kernel's certified GJK (geometry/kernel/gjk.c), or None
        without the kernel.  Returns (distances, pairs, flags): flag 0 answered (to 1e-9 m, its
        separating plane within that of the distance), 1 an overlap or touch, 2 not certified;
        a flagged sample's distance is NaN (ask FCL).  ``directions``: (n_pairs, 3) separating
        directions carried from sample to sample (zeros at first; updated in place)."""
        lib = kernel.library()
        if lib is None:
            return None
        ks = np.ascontiguousarray(samples, dtype=np.int32)
        m = len(ks)
        d, pair, flag = np.empty(m), np.empty(m, dtype=np.int32), np.empty(m, dtype=np.int32)
        p0, p1 = self._segments[j]
        seen = np.empty(p1 - p0, dtype=np.int8)
        lib.part_distances(m, kernel.addr(ks), kernel.addr(Rs), kernel.addr(rs), kernel.addr(B), B.shape[1], p0, p1,
                           self._ns, *self._k_graph_addr, kernel.addr(directions),
                           -1 if hint is None else hint, kernel.addr(d), kernel.addr(pair), kernel.addr(flag),
                           kernel.addr(seen))
        return d, pair, flag

    def _pair_lower_bounds_many_numpy(self, Rs: np.ndarray, rs: np.ndarray) -> np.ndarray:
        center = np.einsum("kij,sj->ksi", Rs, self._store_center_b) + rs[:, None, :]  # (n, ns, 3)
        half = np.einsum("kij,sj->ksi", np.abs(Rs), self._store_half_b)
        idx = self._pair_store_index
        gap = np.abs(center[:, idx, :] - self._pair_air_center)
        gap -= half[:, idx, :]
        gap -= self._pair_air_half
        np.maximum(gap, 0.0, out=gap)
        return np.sqrt(np.einsum("kpi,kpi->kp", gap, gap))

    def plane_bounds_many(self, k: int, n_A, Rs: np.ndarray, rs: np.ndarray, start: int = 0,
                          stop: int | None = None) -> np.ndarray:
        """Lower bounds of pair k's distance at the poses [start, stop) from one separating
        direction n_A (unit, frame A, store side positive): min over the store piece of n.x - max
        over the part piece.  ``Rs``, ``rs``: (n, 3, 3) and (n, 3) C-contiguous float64 arrays."""
        n = np.ascontiguousarray(n_A, dtype=float)
        stop = len(rs) if stop is None else min(stop, len(rs))
        m_poses = stop - start
        if m_poses <= 0:
            return np.empty(0)
        lib = kernel.library()
        if lib is not None and Rs.flags.c_contiguous and rs.flags.c_contiguous and Rs.dtype == np.float64:
            out = np.empty(m_poses)
            lib.pair_plane_bounds(m_poses, kernel.addr(Rs) + 72 * start, kernel.addr(rs) + 24 * start, k, self._ns,
                                  *self._k_graph_addr, kernel.addr(n), kernel.addr(out))
            return out
        return self._plane_bounds_many_numpy(k, n, Rs[start:stop], rs[start:stop])

    def _plane_bounds_many_numpy(self, k: int, n: np.ndarray, Rs: np.ndarray, rs: np.ndarray) -> np.ndarray:
        """``plane_bounds_many`` in numpy, every vertex scanned (the kernel's reference)."""
        s, a = self._pair_store[k], self._pair_air[k]
        part_max = float((self._air_v[a] @ n).max())
        m = np.einsum("kij,i->kj", Rs, n)  # R^T n per pose
        store_min = (m @ self._store_vb[s].T).min(axis=1)
        return store_min + rs @ n - part_max

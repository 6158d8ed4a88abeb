"""A compiled kernel for the clearance bounds (bounds.c) and the time history's exact
distances (gjk.c), loaded with ctypes.

The bounds of every piece pair at every sample of a release are plain arithmetic over a few
tens of thousands of pairs, where numpy's per-call cost dominates; bounds.c does them in one
call.  gjk.c answers the few hundred exact distances of a time history in one call, each with
its separating-plane certificate (flagged samples go back to FCL).  Both are compiled with gcc
the first time they are needed (core/cbuild.py).  The numpy versions (geometry/many.py) stay
the reference (tests/geometry compare them); without gcc they are used instead.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from ...core import cbuild

HERE = Path(__file__).resolve().parent
SOURCES = (HERE / "bounds.c", HERE / "gjk.c")
_LIB = None
_TRIED = False


class KernelUnavailable(RuntimeError):
    """The kernel could not be compiled or loaded (no gcc): the numpy path is used."""


def library():
    """The loaded kernel (compiled if needed, core/cbuild.py), or None when it cannot be had."""
    global _LIB, _TRIED
    if _LIB is not None or _TRIED:
        return _LIB
    _TRIED = True
    lib = cbuild.load("kernel", SOURCES)
    if lib is None:
        return None
    # addresses are passed as plain integers (addr below, or numpy's ``.ctypes.data``): far cheaper per call
    # than ctypes pointer objects, which matters for the one-pose calls
    i, vp = ctypes.c_int, ctypes.c_void_p
    lib.box_bounds.argtypes = [i, vp, vp, i, vp, vp, i, vp, vp, vp, vp]
    lib.segment_min.argtypes = [i, i, vp, i, vp, vp, vp]
    lib.pose_bounds.argtypes = [i, vp, vp, vp, i, vp, vp, i, vp, vp, vp, vp, i, vp, vp, vp]
    for f in (lib.box_bounds, lib.segment_min, lib.pose_bounds):
        f.restype = None
    lib.pair_gjk.argtypes = [vp, vp, vp, i, vp, i, vp, vp]
    lib.pair_gjk.restype = i
    lib.part_distances.argtypes = [i, vp, vp, vp, vp, i, i, i, i] + [vp] * 13 + [i, vp, vp, vp, vp]
    lib.part_distances.restype = i
    lib.pair_plane_bounds.argtypes = [i, vp, vp, i, i] + [vp] * 14
    lib.pair_plane_bounds.restype = None
    lib.part_screen.argtypes = [i, i, vp, vp, ctypes.c_double, i, vp, vp, i, i] + [vp] * 12
    lib.part_screen.restype = i
    _LIB = lib
    return lib


CLIMB_FROM = 32  # vertices: a piece this large is searched by climbing its hull's edge graph


def hull_graphs(pieces):
    """The packed vertices of ``pieces`` for gjk.c: (vertices, offsets, edge-graph starts, edges,
    climb flags, warm-start vertices).  A piece is (vertices (n, 3), hull triangles (m, 3) or
    None): one of CLIMB_FROM vertices or more whose triangles touch every vertex (a ConvexPiece
    keeps only its hull's vertices, so its do) gets the triangles' edge graph; the others are
    scanned."""
    verts = [np.asarray(v, dtype=float) for v, _ in pieces]
    v = np.ascontiguousarray(np.concatenate(verts), dtype=float)
    off = np.cumsum([0] + [len(p) for p in verts]).astype(np.int64)
    climb = np.zeros(len(pieces), dtype=np.int8)
    pairs = [np.empty((0, 2), dtype=np.int64)]
    for i, (p, faces) in enumerate(pieces):
        if faces is None or len(p) < CLIMB_FROM:
            continue
        tri = np.asarray(faces, dtype=np.int64)
        if len(np.unique(tri)) != len(p):
            continue  # a vertex off the hull's triangles: climbing could miss it
        e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]) + off[i]
        pairs.append(np.concatenate([e, e[:, ::-1]]))
        climb[i] = 1
    e = np.concatenate(pairs)
    code = np.unique(e[:, 0] * len(v) + e[:, 1])  # sorted by (vertex, neighbour), no repeats
    starts = np.searchsorted(code // max(len(v), 1), np.arange(len(v) + 1)).astype(np.int32)
    edges = (code % max(len(v), 1)).astype(np.int32) if len(code) else np.zeros(1, dtype=np.int32)
    return v, off.astype(np.int32), starts, edges, climb, off[:-1].astype(np.int32)


_CHAR_AT = ctypes.c_char.from_buffer


def addr(a: np.ndarray) -> int:
    """The address of a numpy array's data, what ``a.ctypes.data`` gives, in about a third of its
    time (0.3 against 1.2 us: a ctypes view of the array's buffer; a campaign release makes ~100
    kernel calls' worth of them); a read-only, empty or non-contiguous array takes
    ``.ctypes.data``.  Keep the array alive during the call."""
    try:
        return ctypes.addressof(_CHAR_AT(a))
    except (TypeError, ValueError, BufferError):
        return a.ctypes.data


def c_double_array(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def pair_gjk(R, r, store_vertices_b, part_vertices_A, direction=None):
    """One store piece against one part piece at one pose, with gjk.c (the vertex sets scanned):
    (status, distance, plane lower bound, witness on the store, witness on the part), frame A, m.
    status 0: certified to 1e-9 m; 1: overlap or touch; 2: not certified.  For the tests."""
    lib = library()
    if lib is None:
        raise KernelUnavailable("no compiled kernel")
    R = c_double_array(R)
    r = c_double_array(r)
    vb = c_double_array(store_vertices_b)
    va = c_double_array(part_vertices_A)
    d = c_double_array(np.zeros(3) if direction is None else direction)
    out = np.zeros(8)
    status = lib.pair_gjk(R.ctypes.data, r.ctypes.data, vb.ctypes.data, len(vb), va.ctypes.data, len(va),
                          d.ctypes.data, out.ctypes.data)
    return status, float(out[0]), float(out[1]), out[2:5].copy(), out[5:8].copy()

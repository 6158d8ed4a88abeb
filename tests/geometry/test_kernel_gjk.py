"""The kernel's GJK (geometry/kernel/gjk.c), which gives a time history its exact distances,
against the project's reference GJK (geometry/distance.py) and known answers: random convex
polytopes at random poses, parallel faces (where FCL alone over-estimates), overlaps, and the
hull-graph climbing used for large pieces against plain scanning."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from orchestrator.core.frames import body_to_aircraft_dcm, quat_from_euler
from orchestrator.geometry import kernel
from orchestrator.geometry.clearance import ClearanceModel
from orchestrator.geometry.distance import polytope_distance
from orchestrator.geometry.shapes import ConvexPiece, Part, box_piece

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None,
                                reason="no C compiler: the kernel is not built")


def test_the_kernel_is_built_where_there_is_a_compiler():
    assert kernel.library() is not None  # a silent fallback would hide a broken kernel


def _hull_points(rng, n, scale):
    p = rng.normal(size=(n, 3)) * scale
    return p[ConvexHull(p).vertices]


@pytest.mark.parametrize("seed", range(4))
def test_random_polytopes_match_the_reference_gjk(seed):
    rng = np.random.default_rng(seed)
    for _ in range(40):
        vb = _hull_points(rng, rng.integers(5, 60), rng.uniform(0.05, 0.3, 3))
        va = _hull_points(rng, rng.integers(5, 60), rng.uniform(0.05, 0.3, 3)) + rng.uniform(-0.8, 0.8, 3)
        R = body_to_aircraft_dcm(quat_from_euler(*rng.uniform(-math.pi, math.pi, 3)))
        r = rng.uniform(-0.2, 0.2, 3)
        ref = polytope_distance(vb @ R.T + r, va)
        status, d, lower, pa, pb = kernel.pair_gjk(R, r, vb, va)
        if ref.overlap:
            assert status == 1
            continue
        assert status == 0
        assert d == pytest.approx(ref.distance, abs=1e-9)
        assert lower <= d and d - lower <= 1e-9  # the certificate
        assert np.linalg.norm(pa - pb) == pytest.approx(d, abs=1e-12)
        # warm start from another direction: the same answer
        assert kernel.pair_gjk(R, r, vb, va, rng.normal(size=3))[1] == pytest.approx(d, abs=1e-9)


def test_parallel_faces_at_two_millimetres():
    top = box_piece("top", (0.0, 0.0, 0.0), (1.0, 1.0, 0.796)).vertices
    slab = box_piece("slab", (0.0, 0.0, 0.5), (2.0, 2.0, 0.2)).vertices
    for x in np.linspace(-1.4, 1.4, 15):
        status, d, lower, _, _ = kernel.pair_gjk(np.eye(3), [x, 0.3, 0.0], top, slab)
        assert status == 0 and d == pytest.approx(0.002, abs=1e-12) and d - lower <= 1e-9


def test_an_overlap_is_flagged_not_measured():
    cube = box_piece("c", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)).vertices
    assert kernel.pair_gjk(np.eye(3), [0.3, 0.2, 0.1], cube, cube)[0] == 1
    assert kernel.pair_gjk(np.eye(3), [1.0, 0.0, 0.0], cube, cube)[0] == 1  # touching faces


def _ellipsoid(n_around, n_along, half):
    u = np.linspace(0.0, 2.0 * math.pi, n_around, endpoint=False)
    w = np.linspace(-0.95, 0.95, n_along)
    pts = [(half[0] * z, half[1] * math.sqrt(1 - z * z) * math.cos(a), half[2] * math.sqrt(1 - z * z) * math.sin(a))
           for z in w for a in u]
    return np.array(pts + [(-half[0], 0, 0), (half[0], 0, 0)])


def test_climbing_a_large_hull_finds_what_scanning_finds():
    rng = np.random.default_rng(3)
    body = _ellipsoid(36, 30, (1.5, 0.2, 0.2))  # 1082 vertices, all on the hull: climbed
    fin = _ellipsoid(24, 20, (0.4, 0.3, 0.02)) + [0.0, 0.0, 0.6]  # 482, flat-ish: climbed too
    pb, pf, box = ConvexPiece("body", body), ConvexPiece("fin", fin), box_piece("b", (0, 0, 0), (1, 1, 1))
    assert len(pb.vertices) == len(body) and len(pf.vertices) == len(fin)  # every point is a hull vertex
    v, off, starts, edges, climb, warm = kernel.hull_graphs([(p.vertices, p.faces) for p in (pb, pf, box)])
    assert climb.tolist() == [1, 1, 0]  # the box (8 vertices) is scanned
    # the graph: each vertex's neighbours are the hull's edges from it, both ways, no repeats
    e0 = set(edges[starts[0]:starts[1]].tolist())
    assert e0 == {int(b) for f in pb.faces.tolist() if 0 in f for b in f if b != 0}
    with_inside = np.vstack([pb.vertices, [[0.0, 0.0, 0.0]]])  # a point off the triangles: scanned
    assert kernel.hull_graphs([(with_inside, pb.faces)])[4].tolist() == [0]
    assert kernel.hull_graphs([(pb.vertices, None)])[4].tolist() == [0]
    store = [pb]
    part = Part("fin", (pf,))
    model = ClearanceModel(store, [part])
    n = 60
    Rs = np.array([body_to_aircraft_dcm(quat_from_euler(*rng.uniform(-0.5, 0.5, 3))) for _ in range(n)])
    rs = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-0.5, -0.1, n)])
    B = np.ascontiguousarray(model.pair_lower_bounds_many(Rs, rs))
    d, pair, flag = model.part_distances_many(Rs, rs, B, 0, np.arange(n), np.zeros((B.shape[1], 3)))
    for k in range(n):
        status, ds, *_ = kernel.pair_gjk(Rs[k], rs[k], body, fin)
        if status == 1:
            assert flag[k] == 1
        else:
            assert flag[k] == 0 and d[k] == pytest.approx(ds, abs=1e-9), k


def test_climbed_plane_bounds_are_the_scanned_ones_on_the_spice_pieces():
    from pathlib import Path

    from orchestrator.geometry.spec import build_geometry

    store, parts = build_geometry(Path(__file__).resolve().parents[2] / "cases" / "f16_spice" / "geometry.toml",
                                  span="S2")
    model = ClearanceModel(store, parts)
    assert model._k_store_graph[4].any() and model._k_air_graph[4].any()  # large pieces are climbed
    rng = np.random.default_rng(8)
    n = 50
    Rs = np.array([body_to_aircraft_dcm(quat_from_euler(*rng.uniform(-0.6, 0.6, 3))) for _ in range(n)])
    rs = rng.uniform(-0.4, 0.4, (n, 3))
    big = [k for k in range(len(model._pair_store))
           if len(model._store_vb[model._pair_store[k]]) >= kernel.CLIMB_FROM
           or len(model._air_v[model._pair_air[k]]) >= kernel.CLIMB_FROM]
    for k in rng.choice(big, 25, replace=False).tolist() + [0]:
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        np.testing.assert_allclose(model.plane_bounds_many(k, u, Rs, rs),
                                   model._plane_bounds_many_numpy(k, u, Rs, rs), rtol=0, atol=1e-12)
        np.testing.assert_allclose(model.plane_bounds_many(k, u, Rs, rs, 10, 20),
                                   model._plane_bounds_many_numpy(k, u, Rs[10:20], rs[10:20]), rtol=0, atol=1e-12)


def test_addr_is_the_address_ctypes_gives_for_every_kind_of_array():
    """kernel.addr, the cheap address of an array's data the kernel calls take: the same integer
    as ``.ctypes.data`` for a contiguous array, a view into one, a read-only one, an empty one
    and a strided view (these two take ``.ctypes.data`` itself)."""
    from orchestrator.geometry import kernel

    base = np.arange(60, dtype=float).reshape(20, 3)
    frozen = base.copy()
    frozen.flags.writeable = False
    for a in (base, base[5:], base[3], frozen, frozen[2:], np.empty((0, 3)), base[::2], base[:, 1]):
        assert kernel.addr(a) == a.ctypes.data

"""Clearance geometry: parametric shapes turned into convex pieces for FCL.

Everything here is geometry only: the pieces; the geometry file (TOML) is read in
``spec.py``, STL in ``stl.py``, distances are computed in ``clearance.py``.

Frames and units (see ``core/frames.py``)
------------------------------------
All lengths in metres, angles in radians in the Python API (the TOML files use
degrees, in fields whose names end in ``_deg``).

- Aircraft parts live in frame A: X rearward, Y right, Z up, origin at the
  store CG in carriage.  They never move.
- The store lives in its body frame b: x forward, y right, z down, origin at
  the store CG.  ``clearance.ClearanceModel`` places it in A with
  ``r_A + R_A_b @ v_b``.
- "Stations" along a store or missile are distances aft of its nose (the usual
  drawing convention); the store's frame b origin is at ``cg_station``.
- Roll angles of surfaces on a body (canards, wings, fins) are measured about
  the body's forward axis from its right side toward its underside (the same
  sense as a positive roll in ``frames.py``): 0 deg = right, 90 deg = down,
  180 deg = left, 270 deg = up.  A cruciform "X" is 45/135/225/315 deg, a "+"
  is 0/90/180/270 deg.

Why convex pieces
-----------------
FCL's GJK/EPA distance between two convex polytopes is exact to round-off and
costs about a microsecond, while mesh-to-mesh (BVH) distance costs 0.5-2 ms per
step.  Every part is therefore a union of convex pieces; the distance from the
store to a part is the minimum over piece pairs.

Conservative modelling (documented approximations)
--------------------------------------------------
- Bodies of revolution are polyhedra *circumscribed* about the true surface:
  the polygon faces are tangent to each station circle, and the ogive profile
  is a chain of tangent lines.  The model surface lies outside the true one by
  at most ``max_surface_error`` for the facets plus the same for the profile
  (default 0.25 mm each, 0.5 mm total), so distances are under-estimated by at
  most that much and never over-estimated.
- Lifting surfaces are flat slabs of their maximum thickness (no airfoil
  section): again the model is a superset of the real panel.
- A part loaded from STL becomes the convex hull of each connected component:
  exact for convex components, conservative (larger) for non-convex ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

from ..core.errors import InputError


DEFAULT_MAX_SURFACE_ERROR = 2.5e-4  # m; facet and profile tolerance each (0.5 mm total, ~0.02 in)


class GeometryError(InputError):
    """Bad geometry input.  The message names the file, the field and what is allowed."""


# --------------------------------------------------------------------------------------
# Convex pieces and parts
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ConvexPiece:
    """One convex polytope: the convex hull of ``vertices``.

    ``vertices``: (n, 3) float array in the owner's frame (A for aircraft parts,
    b for the store), m.  Only the hull's vertices are kept.  ``faces``: (m, 3)
    int array of hull triangles, wound counter-clockwise seen from outside.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        pts = np.asarray(self.vertices, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 4 or not np.all(np.isfinite(pts)):
            raise GeometryError(f"piece {self.name!r}: needs at least 4 finite 3-D points, got shape {pts.shape}")
        from scipy.spatial import ConvexHull, QhullError  # here: a cached geometry needs no Qhull

        try:
            hull = ConvexHull(pts)
        except QhullError as exc:  # flat or degenerate: zero thickness, collinear points
            # Qhull's first line says what (its dozens of further lines are its options and state)
            what = next((line.strip() for line in str(exc).splitlines() if line.strip()), "")
            raise GeometryError(f"piece {self.name!r}: {len(pts)} points span no volume (flat or degenerate: no "
                                f"3-D hull; zero thickness?): {what}") from None
        keep = hull.vertices
        remap = np.full(len(pts), -1, dtype=np.int64)
        remap[keep] = np.arange(len(keep))
        tri = remap[hull.simplices]
        verts = pts[keep]
        # Qhull does not orient its simplices; flip those whose normal points inward.
        a, b, c = verts[tri[:, 0]], verts[tri[:, 1]], verts[tri[:, 2]]
        inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), hull.equations[:, :3]) < 0
        tri[inward] = tri[inward][:, [0, 2, 1]]
        verts.setflags(write=False)
        tri.setflags(write=False)
        object.__setattr__(self, "vertices", verts)
        object.__setattr__(self, "faces", tri)

    @classmethod
    def from_hull(cls, name: str, vertices: np.ndarray, faces: np.ndarray) -> "ConvexPiece":
        """A piece from a hull computed before (its vertices and outward triangles, as a
        ConvexPiece made them: a geometry read back from the cache, core/cache.py)."""
        piece = object.__new__(cls)
        verts = np.array(vertices, dtype=float)
        tri = np.array(faces, dtype=np.int64)
        if verts.ndim != 2 or verts.shape[1] != 3 or tri.ndim != 2 or tri.shape[1] != 3 or tri.size == 0 \
                or tri.min() < 0 or tri.max() >= len(verts):
            raise ValueError(f"piece {name!r}: not a hull ({verts.shape} vertices, {tri.shape} faces)")
        verts.setflags(write=False)
        tri.setflags(write=False)
        object.__setattr__(piece, "name", name)
        object.__setattr__(piece, "vertices", verts)
        object.__setattr__(piece, "faces", tri)
        return piece

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box (min corner, max corner) in the owner's frame, m."""
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def transformed(self, R: np.ndarray, t: Sequence[float], name: str | None = None) -> "ConvexPiece":
        """The piece moved rigidly: v' = R @ v + t (R a rotation, t in m)."""
        return ConvexPiece(self.name if name is None else name, self.vertices @ np.asarray(R, float).T + np.asarray(t, float))


@dataclass(frozen=True, eq=False)
class Part:
    """A named aircraft part (or store) made of convex pieces in one frame."""

    name: str
    pieces: tuple[ConvexPiece, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "pieces", tuple(self.pieces))
        if not self.pieces:
            raise GeometryError(f"part {self.name!r} has no pieces")

    def transformed(self, R: np.ndarray, t: Sequence[float]) -> "Part":
        return Part(self.name, tuple(p.transformed(R, t) for p in self.pieces))


# --------------------------------------------------------------------------------------
# Bodies of revolution
# --------------------------------------------------------------------------------------


def facet_count(radius: float, max_error: float = DEFAULT_MAX_SURFACE_ERROR, multiple: int = 8) -> int:
    """Facets n of a circumscribed polygon whose corners stand off a circle of
    ``radius`` by at most ``max_error``: r (1/cos(pi/n) - 1) <= max_error.

    Rounded up to a multiple of ``multiple`` (8 puts a flat face, i.e. the exact
    radius, at 0, 45, 90, ... deg: top, sides and cruciform diagonals).
    """
    if radius <= 0:
        return multiple
    n = math.ceil(math.pi / math.acos(1.0 / (1.0 + max_error / radius)))
    return max(multiple, multiple * math.ceil(n / multiple))


def circumscribed_excess(radius: float, n_facets: int) -> float:
    """Largest outward stand-off (m) of an n-gon circumscribed about a circle of ``radius``."""
    return radius * (1.0 / math.cos(math.pi / n_facets) - 1.0)


def tangent_ogive_profile(
    length: float,
    radius: float,
    tip_radius: float = 0.0,
    x_start: float = 0.0,
    reverse: bool = False,
    max_error: float = DEFAULT_MAX_SURFACE_ERROR,
) -> tuple[np.ndarray, np.ndarray]:
    """Circumscribed profile (x, r) of a tangent ogive, m.

    The ogive is the circular arc tangent to the cylinder of ``radius`` at its
    shoulder, passing through ``tip_radius`` (0 for a sharp tip, > 0 for a
    truncated/blunted ogive or an ogive boat-tail ending at a base radius).
    Arc radius rho = (L^2 + h^2) / (2 h) with h = radius - tip_radius.

    With ``reverse=False`` it is a nose: x runs from the tip (x_start) to the
    shoulder (x_start + length) and r grows.  ``reverse=True`` mirrors it: a
    tail ogive from the shoulder at x_start down to ``tip_radius``.

    The polyline is built from tangent lines to the arc (not chords), so it lies
    outside the arc; its corners stand off the arc by at most ``max_error``.
    """
    if not (length > 0 and radius > 0 and 0 <= tip_radius < radius):
        raise GeometryError(f"tangent ogive needs length > 0 and 0 <= tip_radius < radius, got {length=}, {radius=}, {tip_radius=}")
    h = radius - tip_radius
    rho = (length * length + h * h) / (2.0 * h)
    psi_max = math.asin(min(1.0, length / rho))  # arc angle from the shoulder to the tip
    dpsi_allowed = 2.0 * math.acos(rho / (rho + max_error))
    m = max(1, math.ceil(psi_max / dpsi_allowed))
    dpsi = psi_max / m
    # Arc centre in local coordinates (xi from the tip): (length, radius - rho).
    # Corner j (between tangent points psi_j and psi_j+1) sits on the bisector
    # at rho / cos(dpsi / 2) from the centre.
    psi_mid = (np.arange(m)[::-1] + 0.5) * dpsi
    reach = rho / math.cos(dpsi / 2.0)
    xi = np.concatenate([[0.0], length - reach * np.sin(psi_mid), [length]])
    r = np.concatenate([[tip_radius], radius - rho + reach * np.cos(psi_mid), [radius]])
    r = np.minimum(r, radius)  # the last corner is exactly at the shoulder radius; clip round-off
    if reverse:
        return x_start + (length - xi[::-1]), r[::-1].copy()
    return x_start + xi, r


def cylinder_profile(length: float, radius: float, x_start: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Profile (x, r) of a cylinder of ``radius`` from x_start to x_start + length, m."""
    return np.array([x_start, x_start + length]), np.array([radius, radius])


def cone_profile(length: float, start_radius: float, end_radius: float, x_start: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Profile (x, r) of a conical frustum (cone, boat-tail, flare), m."""
    return np.array([x_start, x_start + length]), np.array([start_radius, end_radius])


def join_profiles(*profiles: tuple[np.ndarray, np.ndarray], tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate profiles end to start; a repeated join point is kept once.

    A join where the radius changes at the same station (a step) is kept as two
    points at that station; ``body_of_revolution`` splits the body there.
    """
    xs: list[float] = []
    rs: list[float] = []
    for x, r in profiles:
        for xi, ri in zip(np.asarray(x, float), np.asarray(r, float)):
            if xs and abs(xi - xs[-1]) <= tol and abs(ri - rs[-1]) <= tol:
                continue
            if xs and xi < xs[-1] - tol:
                raise GeometryError(f"profile stations must not decrease: {xi} after {xs[-1]}")
            xs.append(float(xi))
            rs.append(float(ri))
    return np.array(xs), np.array(rs)


def concave_runs(x: Sequence[float], r: Sequence[float], tol: float = 1e-9) -> list[tuple[int, int]]:
    """Split a profile into the fewest runs on which r(x) is concave.

    A solid of revolution is convex exactly when its profile r(x) is concave
    (slopes never increase).  Returns index ranges (i0, i1), inclusive, that
    share their end stations.  A vertical step (two radii at one station) counts
    as slope +/- infinity.
    """
    x = np.asarray(x, float)
    r = np.asarray(r, float)
    dx = np.diff(x)
    dr = np.diff(r)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(dx > 0, dr / np.where(dx > 0, dx, 1.0), np.sign(dr) * np.inf)
    runs = []
    start = 0
    for i in range(1, len(slope)):
        # A slope increase at station i (a convex kink, e.g. the cylinder after
        # a boat-tail, or a step) ends a convex piece there.
        if slope[i] > slope[i - 1] + tol:
            runs.append((start, i))
            start = i
    runs.append((start, len(x) - 1))
    return runs


def _perpendicular_basis(axis: np.ndarray, right: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    if right is None:
        right = np.array([0.0, 1.0, 0.0]) if abs(axis[1]) < 0.9 else np.array([0.0, 0.0, 1.0])
    e1 = np.asarray(right, float) - np.dot(right, axis) * axis
    n1 = np.linalg.norm(e1)
    if n1 < 1e-9:
        raise GeometryError("the roll reference direction is parallel to the body axis")
    e1 /= n1
    return e1, np.cross(axis, e1)


def body_of_revolution(
    name: str,
    x: Sequence[float],
    r: Sequence[float],
    origin: Sequence[float] = (0.0, 0.0, 0.0),
    axis: Sequence[float] = (1.0, 0.0, 0.0),
    n_facets: int | None = None,
    max_surface_error: float = DEFAULT_MAX_SURFACE_ERROR,
    right: Sequence[float] | None = None,
    split_stations: Iterable[float] = (),
) -> list[ConvexPiece]:
    """Convex pieces of a body of revolution, in the owner's frame.

    The point at axial coordinate x (m) is ``origin + x * axis``; ``axis`` is
    a unit vector of the owner's frame (e.g. nose -> tail) and r(x) >= 0 the
    radius in m.  The cross-section is an n-gon *circumscribed* about each
    station circle (faces tangent to the circle, one face centred on
    ``right`` and, n being a multiple of 8, on every 45 deg from it); n is chosen
    from ``max_surface_error`` at the largest radius unless given.

    If r(x) is concave (ogive-cylinder-cone) the body is one convex piece named
    ``name``; otherwise it is split at each convex kink into pieces
    ``name_0, name_1, ...`` (see ``concave_runs``).  ``split_stations`` (values
    of x that are profile stations) split it further, e.g. a long tank into
    nose, centre body and tail: more, smaller pieces let the clearance cull
    send only the nearby ones to FCL, whose support search grows with the
    vertex count.
    """
    x = np.asarray(x, float)
    r = np.asarray(r, float)
    if x.ndim != 1 or x.shape != r.shape or len(x) < 2:
        raise GeometryError(f"body {name!r}: x and r must be 1-D of equal length >= 2")
    if np.any(r < 0) or np.any(np.diff(x) < 0) or x[-1] <= x[0] or r.max() <= 0:
        raise GeometryError(f"body {name!r}: need r >= 0, non-decreasing x, positive length and radius")
    ax = np.asarray(axis, float)
    ax = ax / np.linalg.norm(ax)
    e1, e2 = _perpendicular_basis(ax, None if right is None else np.asarray(right, float))
    n = n_facets if n_facets is not None else facet_count(float(r.max()), max_surface_error)
    # Corners at half-facet angles so that a flat face is centred on e1.
    theta = (np.arange(n) + 0.5) * (2.0 * math.pi / n)
    ring = np.outer(np.cos(theta), e1) + np.outer(np.sin(theta), e2)  # (n, 3) unit directions
    stretch = 1.0 / math.cos(math.pi / n)
    o = np.asarray(origin, float)

    def station_points(i: int) -> np.ndarray:
        c = o + x[i] * ax
        if r[i] <= 0:
            return c[None, :]
        return c + (r[i] * stretch) * ring

    runs = concave_runs(x, r)
    cuts = set()
    for xs in split_stations:
        hits = np.nonzero(np.abs(x - xs) <= 1e-9 * max(1.0, abs(xs)))[0]
        if len(hits) == 0:
            raise GeometryError(f"body {name!r}: split station {xs} is not a profile station")
        cuts.update(int(i) for i in hits)
    if cuts:
        runs = [
            (a, b)
            for i0, i1 in runs
            for a, b in zip([i0] + sorted(c for c in cuts if i0 < c < i1), sorted(c for c in cuts if i0 < c < i1) + [i1])
        ]
    pieces = []
    for k, (i0, i1) in enumerate(runs):
        pts = np.vstack([station_points(i) for i in range(i0, i1 + 1)])
        pieces.append(ConvexPiece(name if len(runs) == 1 else f"{name}_{k}", pts))
    return pieces


# --------------------------------------------------------------------------------------
# Thin lifting surfaces, slabs and boxes
# --------------------------------------------------------------------------------------


def lifting_surface_panel(
    name: str,
    *,
    root_le: Sequence[float],
    chord_direction: Sequence[float],
    span_direction: Sequence[float],
    root_chord: float,
    tip_chord: float,
    semispan: float,
    le_sweep: float,
    thickness: float,
    tip_thickness: float | None = None,
    tip_trim_chord: float = 0.0,
    tip_trim_span: float = 0.0,
    shift_forward: float = 0.0,
) -> ConvexPiece:
    """A trapezoidal panel (wing, fin, canard, pylon plate, wing slab) as one convex prism.

    Frame: the owner's.  ``root_le`` is the root leading edge on the panel's
    mid-plane (m); ``chord_direction`` points downstream along the root chord;
    ``span_direction`` points from root to tip (its component along the chord
    is removed).  Planform: root chord along the chord direction, tip leading
    edge at ``semispan`` outboard and ``semispan * tan(le_sweep)`` downstream
    (le_sweep in rad), tip chord parallel to the root chord.

    Thickness (m) is the full slab thickness normal to the planform, tapering
    linearly to ``tip_thickness`` (default: constant).  The rear tip corner can
    be trimmed off: the cut runs from ``tip_trim_chord`` ahead of the tip
    trailing edge to the trailing edge ``tip_trim_span`` inboard of the tip (a
    corner cut keeps the planform convex).  ``shift_forward`` moves the whole
    panel upstream (m).
    """
    for label, value in (("root_chord", root_chord), ("semispan", semispan), ("thickness", thickness)):
        if not value > 0:
            raise GeometryError(f"panel {name!r}: {label} must be > 0, got {value}")
    if tip_chord < 0:
        raise GeometryError(f"panel {name!r}: tip_chord must be >= 0, got {tip_chord}")
    if abs(le_sweep) >= math.radians(85):
        raise GeometryError(f"panel {name!r}: |le_sweep| must be < 85 deg, got {math.degrees(le_sweep):.1f} deg")
    t_tip = thickness if tip_thickness is None else tip_thickness
    if not t_tip > 0:
        raise GeometryError(f"panel {name!r}: tip_thickness must be > 0, got {t_tip}")
    trimmed = tip_trim_chord > 0 or tip_trim_span > 0
    if trimmed and not (0 < tip_trim_chord <= tip_chord and 0 < tip_trim_span < semispan):
        raise GeometryError(
            f"panel {name!r}: a rear-tip trim needs 0 < tip_trim_chord <= tip_chord ({tip_chord}) "
            f"and 0 < tip_trim_span < semispan ({semispan}), got {tip_trim_chord}, {tip_trim_span}"
        )
    c = np.asarray(chord_direction, float)
    c = c / np.linalg.norm(c)
    s = np.asarray(span_direction, float)
    s = s - np.dot(s, c) * c
    if np.linalg.norm(s) < 1e-9:
        raise GeometryError(f"panel {name!r}: span_direction is parallel to chord_direction")
    s = s / np.linalg.norm(s)
    nrm = np.cross(c, s)
    tip_le = semispan * math.tan(le_sweep)
    # Planform corners (xi downstream, eta outboard), convex, in order.
    xi_te_tip = tip_le + tip_chord
    corners = [(0.0, 0.0), (root_chord, 0.0)]
    if trimmed:
        eta_cut = semispan - tip_trim_span
        corners += [(root_chord + (xi_te_tip - root_chord) * eta_cut / semispan, eta_cut), (xi_te_tip - tip_trim_chord, semispan)]
    else:
        corners += [(xi_te_tip, semispan)]
    corners += [(tip_le, semispan)]
    o = np.asarray(root_le, float) - shift_forward * c
    pts = []
    for xi, eta in corners:
        half_t = 0.5 * (thickness + (t_tip - thickness) * eta / semispan)
        p = o + xi * c + eta * s
        pts += [p + half_t * nrm, p - half_t * nrm]
    return ConvexPiece(name, np.array(pts))


def carrier_surface_panels(
    name: str,
    *,
    nose: Sequence[float],
    axis: Sequence[float],
    right: Sequence[float],
    le_station: float,
    root_radius: float,
    roll_angles: Iterable[float],
    **panel: Any,
) -> list[ConvexPiece]:
    """Panels of one surface set (canards, wings or fins) around a body.

    ``nose`` is the body nose in the owner's frame, ``axis`` the unit vector
    nose -> tail, ``right`` the body's right side (roll 0); "down" completes the
    right-handed body frame (forward = -axis, right, down = forward x right).
    Each panel's root leading edge is at ``le_station`` aft of
    the nose and ``root_radius`` off the axis, at roll angle phi (rad) measured
    from right toward down.  Other keywords go to ``lifting_surface_panel``.
    Pieces are named ``f"{name}_{deg:g}"``.
    """
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    e_right, _ = _perpendicular_basis(a, np.asarray(right, float))
    e_down = np.cross(-a, e_right)  # forward x right = down
    pieces = []
    for phi in roll_angles:
        span_dir = math.cos(phi) * e_right + math.sin(phi) * e_down
        root_le = np.asarray(nose, float) + le_station * a + root_radius * span_dir
        deg = math.degrees(phi) % 360.0
        pieces.append(
            lifting_surface_panel(
                f"{name}_{round(deg, 6):g}", root_le=root_le, chord_direction=a, span_direction=span_dir, **panel
            )
        )
    return pieces


def box_piece(name: str, center: Sequence[float], size: Sequence[float], rotation: np.ndarray | None = None) -> ConvexPiece:
    """A rectangular box of edge lengths ``size`` (m) centred on ``center``,
    edges along the owner's axes or along the columns of ``rotation``."""
    size = np.asarray(size, float)
    if size.shape != (3,) or np.any(size <= 0):
        raise GeometryError(f"box {name!r}: size must be three lengths > 0, got {size}")
    corners = np.array([[sx, sy, sz] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5) for sz in (-0.5, 0.5)]) * size
    if rotation is not None:
        corners = corners @ np.asarray(rotation, float).T
    return ConvexPiece(name, corners + np.asarray(center, float))

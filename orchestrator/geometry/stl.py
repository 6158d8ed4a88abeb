"""STL in and out: aircraft parts from STL files, the whole scene to STL for viewing.

Frames and units as in ``shapes.py``: metres, aircraft parts in frame A, the store
in its body frame b placed in A by its pose.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from ..core.frames import C_A_F
from .shapes import ConvexPiece, GeometryError, Part

# --------------------------------------------------------------------------------------
# STL in and out
# --------------------------------------------------------------------------------------


def load_stl_part(
    path: str | Path,
    name: str | None = None,
    scale: float = 1.0,
    translation: Sequence[float] = (0.0, 0.0, 0.0),
) -> Part:
    """A part from an STL file: each connected component becomes its convex hull.

    Frame: the file's coordinates times ``scale`` (e.g. 0.0254 for a file in
    inches) plus ``translation`` (m) must be the owner's frame (A for aircraft
    parts).  Components are found by shared vertices (trimesh merges
    coincident vertices on load), so two solids that touch at a vertex fuse
    into one hull.  A non-convex component is replaced by its (larger) hull:
    distances to it are conservative.  Pieces are named ``f"{name}_{k}"``.
    """

    path = Path(path)
    mesh = _read_mesh(path)
    name = name or path.stem
    off = np.asarray(translation, float)
    pieces = []
    for k, comp in enumerate(mesh.split(only_watertight=False)):
        try:
            pieces.append(ConvexPiece(f"{name}_{k}", np.asarray(comp.vertices, float) * scale + off))
        except GeometryError as exc:  # flat or degenerate: a hull needs a volume
            raise GeometryError(f"{path}: component {k} ({len(comp.vertices)} vertices): {exc}") from None
    return Part(name, tuple(pieces))


def _stl_bytes(path: Path) -> bytes:
    """The file's bytes as trimesh can read them without guessing a text encoding (it would need
    charset_normalizer for anything but UTF-8): a binary STL's free-text header blanked, an ASCII
    STL as UTF-8 (Latin-1 names re-encoded); anything else is no STL (named)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise GeometryError(f"{path}: cannot read the STL file: {exc.strerror or exc}") from None
    n = int.from_bytes(data[80:84], "little") if len(data) >= 84 else None
    if n is not None and len(data) == 84 + 50 * n:
        return bytes(80) + data[80:]  # binary: 80-byte header, count, 50 bytes per triangle
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    if not text.lstrip().lower().startswith("solid") or "\x00" in text:
        size = f"its size, {len(data)} bytes, is not 84 + 50 x the {n} triangles its header counts" if n is not None \
            else f"{len(data)} bytes are shorter than its 84-byte header"
        raise GeometryError(f"{path}: not a valid STL file: neither a binary STL ({size}) nor an ASCII STL "
                            f"(text that starts with 'solid')")
    return text.encode("utf-8")


def _read_mesh(path: Path):
    import trimesh  # here: half a second to import, and only STL shapes need it

    data = _stl_bytes(path)
    try:
        mesh = trimesh.load(io.BytesIO(data), file_type="stl", force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise GeometryError(f"{path}: not a valid STL file: {type(exc).__name__}: {exc}") from None
    if mesh.is_empty:
        raise GeometryError(f"{path}: STL holds no triangles")
    return mesh


def place_store(store_pieces: Iterable[ConvexPiece], R_A_b: np.ndarray, r_A: Sequence[float]) -> Part:
    """The store as a part in frame A at pose (R_A_b, r_A): v_A = r_A + R_A_b @ v_b."""
    return Part("store", tuple(p.transformed(R_A_b, r_A) for p in store_pieces))


def export_stl(
    path: str | Path,
    parts: Iterable[Part] = (),
    store_pieces: Iterable[ConvexPiece] = (),
    R_A_b: np.ndarray | None = None,
    r_A: Sequence[float] = (0.0, 0.0, 0.0),
) -> Path:
    """Write the pieces of ``parts`` (frame A) and of the store (frame b, placed
    at ``R_A_b``, ``r_A``; None = the carriage attitude C_A_F) into one STL
    file in frame A, m, for viewing."""
    import trimesh

    meshes = []
    all_parts = list(parts)
    store_pieces = list(store_pieces)
    if store_pieces:
        # None: the carriage attitude, b = F, i.e. R_A_b = C_A_F (frames.py), not the identity
        all_parts.append(place_store(store_pieces, C_A_F if R_A_b is None else R_A_b, r_A))
    for part in all_parts:
        for piece in part.pieces:
            meshes.append(trimesh.Trimesh(piece.vertices, piece.faces, process=False))
    if not meshes:
        raise GeometryError("export_stl: nothing to export")
    path = Path(path)
    trimesh.util.concatenate(meshes).export(path)
    return path
